"""Parameter sweeps: run one diagram over many parameter sets and seeds and collect one table.

A *point* is a mapping of overrides, the same keys ``--set`` takes: ``"block.param"``,
``"block.sample_time"``, ``"sub/inner.param"`` or ``"simulation.key"`` (``simulation.seed``
included). Points come from :func:`grid` (Cartesian product of value lists), from
:func:`random_points` (independent draws from :class:`Distribution` s with a seed) or from the
caller; each point may be repeated over a list of noise ``seeds``.

:func:`sweep` checks every parameter name against the diagram and builds and compiles the
first configuration *before any run*: an unknown name or a diagram that does not compile
stops the sweep with a :class:`~.errors.DiagramError` / :class:`~.errors.SimulationError`.
:func:`plan_sweep` then picks the path:

* **batched** (:class:`~.batch.BatchSystem`): when the parameters that vary are *tunable*
  (a block can take them as symbols, e.g. ``computing_delay``'s delay, low, high, mean, std)
  and the rest is fixed, the diagram is compiled once and the runs go through native calls
  of up to 256 runs each, parallel over runs (OpenMP). Varying parameters that are not
  tunable split the runs into one compilation per value set of them (batched when that
  leaves at least :data:`NATIVE_MIN_RUNS` runs per compilation).
* **compiled** (per configuration): each configuration (the point without
  ``simulation.seed``) is compiled once (:func:`~.simulate.compile_system`) and run for each
  of its seeds (:meth:`~.simulate.CompiledSystem.run`); used when a varying parameter
  changes the diagram's structure and nothing is left to batch, when ``jit`` is off, or for
  diagrams with plain-Python blocks.

``SweepResult.info["path"]`` and ``["path_detail"]`` say which path ran and why. A group of
runs, or a slice of one, is a :class:`Batch`, the unit of work handed to an :class:`Executor`:
:class:`InlineExecutor` (this process), :class:`ProcessExecutor` (local processes) or
:class:`~.dask_executor.DaskExecutor` (a Dask cluster). A batch carries the diagram's files
(:class:`DiagramSource`), and each worker process keeps what it compiled in a small cache keyed
by the diagram's content and the structural overrides (:func:`run_batch`).

Every run gives one row (a dict): ``run_id`` (``"<index>:<seed>"``), ``index`` (the point's
position), the point's parameters, ``seed``, the diagram's metrics (one column per value, named
as the ``column`` of a run's ``metrics.json`` records: ``name``, ``name[i]`` for element i of a
vector, ``name@k`` for window k of a metric with several windows; NaN as None), the optional probe's values, ``status`` (``ok`` / ``diverged`` /
``error``), ``message``, ``wall_time_s`` (this run; a batched run gets its share of the native
call), ``compile_time_s`` (its configuration, shared by the runs of a batch; 0 when the worker
had it compiled already), ``diverged_at_s`` and ``worker`` (host:pid). A run that diverges or
fails is recorded and the sweep goes on. With ``results_dir`` each finished batch is written
at once as a Parquet part (:mod:`.results_store`), so an interrupted sweep resumes without
redoing or duplicating runs. :func:`monte_carlo` and :func:`monte_carlo_summary` turn a sweep
over seeds into the probability of instability and quantiles of a cost per point.
"""
from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import math
import os
import re
import socket
import threading
import time
import traceback
import uuid
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..diagram.reader import split_assignment
from .executors import Completed, Executor, InlineExecutor, ProcessExecutor  # noqa: F401  (the sweep's API)
from ..errors import (
    CoordsimError,
    DiagramError,
    DivergenceError,
    Problem,
    SourceLocation,
    did_you_mean,
)

SEED_KEY = "simulation.seed"
STATUSES = ("ok", "diverged", "error")
_WHERE = SourceLocation("sweep")
MAX_RUNS = 1_000_000  # configurations x seeds of one sweep: grids, samples and seed lists beyond are refused before they are built


def _check_count(n: int, what: str) -> None:
    """Refuse ``n`` (a count of points or runs, computed before any list is built) above MAX_RUNS."""
    if n > MAX_RUNS:
        raise DiagramError(Problem(_WHERE, f"{what} gives {n:,} runs, more than the limit of {MAX_RUNS:,} per sweep: "
                                           f"use fewer values, or split the sweep"))
POINT_SOURCE = "sweep point (--set, --grid, --random)"  # where a configuration's values come from, in messages


# --------------------------------------------------------------------------- points


def grid(axes: Mapping[str, Sequence[Any]]) -> list[dict]:
    """Cartesian product of value lists, in the order given (the last key varies fastest).

    ``grid({"a.k": [1, 2], "b.x": [0, 5]})`` -> 4 points. An empty mapping gives one empty point.
    """
    keys = list(axes)
    for k in keys:
        if isinstance(axes[k], (str, bytes)) or not isinstance(axes[k], Sequence) or len(axes[k]) == 0:
            raise DiagramError(Problem(_WHERE, f"grid axis '{k}' needs a non-empty list of values"))
    _check_count(math.prod(len(axes[k]) for k in keys), f"the grid ({' x '.join(str(len(axes[k])) for k in keys)} values)")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(list(axes[k]) for k in keys))]


@dataclass(frozen=True)
class Distribution:
    """A distribution of one parameter for :func:`random_points`.

    ``kind``: ``uniform(low, high)``, ``loguniform(low, high)`` (0 < low), ``normal(mean, std)``,
    ``randint(low, high)`` (integers, both ends included), ``choice(v1, v2, ...)``.
    """

    kind: str
    args: tuple

    KINDS = ("uniform", "loguniform", "normal", "randint", "choice")

    def __post_init__(self):
        k, a = self.kind, self.args
        if k not in self.KINDS:
            raise DiagramError(Problem(_WHERE, f"unknown distribution '{k}'"
                                       + did_you_mean(k, self.KINDS, f"; allowed: {', '.join(self.KINDS)}")))
        if k == "choice":
            if len(a) == 0:
                raise DiagramError(Problem(_WHERE, "choice() needs at least one value"))
            return
        if len(a) != 2 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in a):
            raise DiagramError(Problem(_WHERE, f"{k}() needs two finite numbers, got {a!r}"))
        if k in ("uniform", "loguniform", "randint") and not a[0] <= a[1]:
            raise DiagramError(Problem(_WHERE, f"{k}({a[0]}, {a[1]}): need low <= high"))
        if k == "loguniform" and a[0] <= 0:
            raise DiagramError(Problem(_WHERE, f"loguniform({a[0]}, {a[1]}): need 0 < low"))
        if k == "normal" and a[1] < 0:
            raise DiagramError(Problem(_WHERE, f"normal({a[0]}, {a[1]}): need std >= 0"))

    def draw(self, rng: np.random.Generator, n: int) -> list:
        k, a = self.kind, self.args
        if k == "uniform":
            return rng.uniform(a[0], a[1], n).tolist()
        if k == "loguniform":
            return np.exp(rng.uniform(math.log(a[0]), math.log(a[1]), n)).tolist()
        if k == "normal":
            return rng.normal(a[0], a[1], n).tolist()
        if k == "randint":
            return rng.integers(int(a[0]), int(a[1]) + 1, n).tolist()
        return [a[i] for i in rng.integers(0, len(a), n)]

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(str(x) for x in self.args)})"


def random_points(dists: Mapping[str, Distribution], n: int, seed: int = 0) -> list[dict]:
    """``n`` points with every parameter drawn independently (numpy ``default_rng(seed)``;
    parameters drawn in the order given, so a fixed seed gives the same points)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise DiagramError(Problem(_WHERE, f"the number of random samples must be an integer >= 1, got {n!r}"))
    _check_count(int(n), f"{int(n):,} random samples")
    rng = np.random.default_rng(seed)
    cols = {k: d.draw(rng, int(n)) for k, d in dists.items()}
    return [{k: cols[k][i] for k in dists} for i in range(int(n))]


def combine(*point_lists: Sequence[Mapping]) -> list[dict]:
    """Product of point lists: every point of the first with every point of the next, ..."""
    lists = [list(pts) or [{}] for pts in point_lists]
    _check_count(math.prod(len(pts) for pts in lists), "the product of the point lists")
    out = [{}]
    for pts in lists:
        out = [{**a, **b} for a in out for b in pts]
    return out


_CALL = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$", re.DOTALL)


def _yaml_value(text: str):
    import yaml
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def parse_values(text: str) -> list:
    """Values of a grid axis from text: ``"0,0.005,0.01"`` (YAML scalars; ``[1, 2]`` lists are
    kept whole, as is a bare YAML list ``"[[1,2],[3,4]]"`` of values), or ``"start:stop:num"``
    (``num`` evenly spaced values, both ends included)."""
    s = text.strip()
    if s.startswith("[") and s.endswith("]"):
        v = _yaml_value(s)
        if isinstance(v, list) and v and all(isinstance(x, list) for x in v):
            return v
    m = re.fullmatch(r"\s*([^:,\[\]]+):([^:,\[\]]+):([^:,\[\]]+)\s*", s)
    if m:
        try:
            a, b, num = float(m.group(1)), float(m.group(2)), int(m.group(3))
        except ValueError:
            raise DiagramError(Problem(_WHERE, f"'{text}': start:stop:num needs two numbers and an integer")) from None
        if num < 1:
            raise DiagramError(Problem(_WHERE, f"'{text}': num must be >= 1"))
        _check_count(num, f"'{text}'")
        return np.linspace(a, b, num).tolist()
    parts, depth, cur = [], 0, ""
    for ch in s:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += ch in "[{"
        depth -= ch in "]}"
        cur += ch
    parts.append(cur)
    if len(parts) > 1 and any(p.strip() == "" for p in parts):
        raise DiagramError(Problem(_WHERE, f"'{text}': an empty value between commas"))
    values = [_yaml_value(p.strip()) for p in parts if p.strip() != ""]
    if not values:
        raise DiagramError(Problem(_WHERE, f"'{text}': no values"))
    return values


def parse_distribution(text: str) -> Distribution:
    """``"uniform(0, 0.01)"``, ``"normal(5e-3, 1e-3)"``, ``"randint(0, 6)"``, ``"choice(a, b)"``."""
    m = _CALL.match(text)
    if not m:
        raise DiagramError(Problem(_WHERE, f"'{text}' is not a distribution such as uniform(0, 1); "
                                           f"allowed: {', '.join(Distribution.KINDS)}"))
    args = tuple(parse_values(m.group(2))) if m.group(2).strip() else ()
    return Distribution(m.group(1), args)


def parse_assignment(text: str) -> tuple[str, str]:
    """``"block.param=rest"`` -> (key, rest)."""
    return split_assignment(text, "expected block.param=values", _WHERE)


# --------------------------------------------------------------------------- validation


def check_names(diagram_path: str | Path, keys: Iterable[str]) -> None:
    """Raise a :class:`DiagramError` listing every key that names no block parameter of the
    diagram (unknown block, unknown parameter, unknown simulation key), with suggestions."""
    from ..build import REGISTRY
    from ..diagram.reader import SIM_KEYS, load_diagram

    d = load_diagram(diagram_path)
    blocks = {b.name: b for b in d.blocks}
    problems = []
    for key in dict.fromkeys(keys):
        bname, _, pname = str(key).rpartition(".")
        if not bname or not pname:
            problems.append(Problem(_WHERE, f"parameter '{key}' is not of the form block.param"))
            continue
        if bname == "parameters":  # a diagram parameter ($name), as with run --set parameters.name=
            if pname not in d.parameters:
                problems.append(Problem(_WHERE, f"parameter '{key}': the diagram has no parameter '{pname}'"
                                        + did_you_mean(pname, list(d.parameters), f"; parameters: {', '.join(d.parameters) or 'none'}", form=f"'parameters.{{}}'")))
            continue
        if bname == "simulation":
            if pname not in SIM_KEYS:
                problems.append(Problem(_WHERE, f"parameter '{key}': no simulation key '{pname}'"
                                        + did_you_mean(pname, SIM_KEYS, f"; allowed: {', '.join(SIM_KEYS)}", form=f"'simulation.{{}}'")))
            continue
        if bname not in blocks:
            problems.append(Problem(_WHERE, f"parameter '{key}': no block '{bname}'"
                                    + did_you_mean(bname, list(blocks), f"; blocks: {', '.join(blocks)}")))
            continue
        if pname == "sample_time":
            continue
        cls = REGISTRY.get(blocks[bname].type)
        if cls is None:
            continue  # reported by the build of the first configuration
        names = [p.name for p in cls.PARAMS]
        if pname not in names:
            problems.append(Problem(_WHERE, f"parameter '{key}': block '{bname}' ({blocks[bname].type}) "
                                            f"has no parameter '{pname}'"
                                    + did_you_mean(pname, names, f"; parameters: {', '.join(names)}", form=f"'{bname}.{{}}'", cutoff=0.5)))
    if problems:
        raise DiagramError(problems)


# --------------------------------------------------------------------------- diagram sources


def _sha(files: Sequence[tuple[str, bytes]]) -> str:
    h = hashlib.sha256()
    for rel, data in files:
        h.update(rel.encode())
        h.update(b"\0")
        h.update(hashlib.sha256(data).digest())
    return h.hexdigest()


def _diagram_files(path: Path) -> list[Path]:
    """The diagram file, the sub-diagram files it includes and the files its blocks name."""
    from ..build import REGISTRY, resolve_path
    from ..diagram.reader import load_diagram

    files = [path.resolve()]
    try:
        d = load_diagram(path)
    except CoordsimError:
        return files
    for b in d.blocks:
        f = Path(b.loc.file).resolve() if b.loc is not None and b.loc.file else None
        if f is not None and f.is_file():
            files.append(f)
        cls = REGISTRY.get(b.type)
        for p in (cls.PARAMS if cls else ()):
            v = b.params.get(p.name)
            if p.kind == "path" and isinstance(v, str):
                q = Path(resolve_path(v, b))
                if q.is_file():
                    files.append(q)
    return list(dict.fromkeys(files))


@dataclass(frozen=True)
class DiagramSource:
    """A diagram's file and the files it uses (sub-diagrams, Python modules, FMUs), so a worker
    on another machine can rebuild it. ``path``: where the diagram was when the sweep was
    planned; ``main``: its name inside ``files`` ((relative path, bytes), ...); ``digest``:
    SHA-256 of them all, the key of the workers' compile caches."""

    path: str
    main: str
    files: tuple
    digest: str

    @classmethod
    def of(cls, path: str | Path) -> DiagramSource:
        path = Path(path)
        files = _diagram_files(path)
        root = Path(os.path.commonpath([str(f.parent) for f in files]))
        texts = tuple((str(f.relative_to(root)), f.read_bytes()) for f in files)
        return cls(str(path.resolve()), str(files[0].relative_to(root)), texts, _sha(texts))

    def local_path(self) -> str:
        """A path to this diagram on this machine: the original when its files are unchanged,
        else a copy written once under a cache folder named by the digest."""
        here = Path(self.path)
        if here.is_file():
            root = here
            for _ in Path(self.main).parts[:-1]:
                root = root.parent
            root = root.parent
            try:
                same = _sha(tuple((rel, (root / rel).read_bytes()) for rel, _ in self.files))
            except OSError:
                same = None
            if same == self.digest:
                return str(here)
        from ..toolchain import cache_dir

        folder = cache_dir() / "diagrams" / self.digest[:24]
        if not (folder / self.main).is_file():
            for rel, data in self.files:
                target = folder / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                tmp = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.tmp")
                tmp.write_bytes(data)
                os.replace(tmp, target)
        return str(folder / self.main)


# --------------------------------------------------------------------------- work units


def _freeze(value):
    """A hashable, JSON-stable form of an override value."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    return json.dumps(value, sort_keys=True, default=str)


def config_key(point: Mapping) -> str:
    """The configuration of a point: its overrides without ``simulation.seed``, as text."""
    return json.dumps({k: _freeze(v) for k, v in sorted(point.items()) if k != SEED_KEY})


@dataclass(frozen=True)
class Batch:
    """Runs of one configuration, the unit of work of an :class:`Executor`.

    ``runs`` = ((index, seed), ...); ``overrides`` apply to every run (``base`` merged with the
    point, seed removed). ``mode`` ``"compiled"``: the configuration is compiled once and run
    per seed. ``mode`` ``"batched"``: ``overrides`` are the structural ones, ``values[j]``
    holds run j's values of the ``tunable`` parameters, and all runs go through one
    :class:`~.batch.BatchSystem` call. ``source`` lets a worker without the diagram file
    rebuild it (and keys the worker's compile cache)."""

    diagram: str
    overrides: Mapping[str, Any]
    runs: tuple
    jit: str = "auto"
    probe: Callable | None = None
    mode: str = "compiled"
    tunable: tuple = ()
    values: tuple = ()
    source: DiagramSource | None = None


_CACHE: OrderedDict[tuple, Any] = OrderedDict()
_CACHE_SIZE = 8
_CACHE_LOCK = threading.RLock()  # a worker with several threads compiles a configuration once


def _where(diagram: str, source: DiagramSource | None) -> tuple[str, str]:
    """(local path to load, the part of the cache key naming the diagram's content)."""
    if source is not None:
        return source.local_path(), source.digest
    path = Path(diagram)
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        stamp = 0
    return str(path), f"{path.resolve()}@{stamp}"


def _cached(key: tuple):
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    return None


def _store(key: tuple, value) -> None:
    _CACHE[key] = value
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)


def _compiled(diagram: str, overrides: Mapping, jit: str, auto: str = "off", source: DiagramSource | None = None):
    """Load, build and compile a configuration, reusing this process's recent ones.

    ``jit="auto"`` takes the diagram's own ``simulation.jit`` when it says on or off, else ``auto``."""
    from ..build import build_system
    from ..diagram.reader import load_diagram
    from ..simulate import compile_system

    with _CACHE_LOCK:
        local, content = _where(diagram, source)
        base = (content, config_key(overrides))
        for j in ((jit,) if jit != "auto" else ("on", "off")):
            hit = _cached(base + (j,))  # any compiled form of this configuration will do under auto
            if hit is not None and (jit != "auto" or hit[0].sim.jit in ("auto", j)):
                return hit, 0.0
        t0 = time.perf_counter()
        d = load_diagram(local, dict(overrides), source=POINT_SOURCE)
        if jit == "auto":
            jit = d.sim.jit if d.sim is not None and d.sim.jit in ("on", "off") else auto
        compiled = compile_system(build_system(d), jit)
        dt = time.perf_counter() - t0
        _store(base + (jit,), (d, compiled))
        return (d, compiled), dt


def _batch_system(diagram: str, overrides: Mapping, tunable: Sequence[str], source: DiagramSource | None = None):
    """The :class:`~.batch.BatchSystem` of a structural configuration and tunable set, cached
    per process (keyed by the diagram's content, the overrides and the tunable names)."""
    from ..batch import BatchSystem
    from ..diagram.reader import load_diagram

    with _CACHE_LOCK:
        local, content = _where(diagram, source)
        key = (content, config_key(overrides), "batched", tuple(tunable))
        hit = _cached(key)
        if hit is not None:
            return hit, 0.0
        t0 = time.perf_counter()
        d = load_diagram(local, dict(overrides), source=POINT_SOURCE)
        bs = BatchSystem(d, list(tunable))
        dt = time.perf_counter() - t0
        _store(key, (d, bs))
        return (d, bs), dt


def _flat_metrics(specs, metrics: Mapping) -> dict:
    """A run's metrics as columns of its row, named as ``column`` in ``metrics.json``
    (:func:`~coordsim.engine.metrics.metric_columns`: ``name``, ``name[i]`` for element i,
    ``name@k`` for window k of several); NaN as None."""
    from ..metrics import metric_columns

    return metric_columns(specs, metrics)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if isinstance(exc, CoordsimError) else f"{type(exc).__name__}: {text}"


def _worker_id() -> str:
    """The ``worker`` column: the process that ran the row, ``pid 1234 on HOST`` (``HOST:1234``
    was read as an execution path when the host is called ``vm``)."""
    return f"pid {os.getpid()} on {socket.gethostname()}"


def run_batch(batch: Batch) -> list[dict]:
    """Run every run of ``batch`` (in this process) and return one row each, never raising.

    ``mode="batched"``: one :class:`~.batch.BatchSystem` per structural configuration (cached
    per process) runs the batch in one native call; a run whose tunable values its block
    refuses becomes an error row. ``mode="compiled"``: the configuration is compiled once per
    process (cached). ``jit="auto"`` follows the diagram's ``simulation.jit`` when that is on
    or off; otherwise it compiles to C when the batch has at least :data:`NATIVE_MIN_RUNS`
    runs and uses the CasADi VM for fewer (a C compilation costs about as much as ten VM
    runs of a small diagram). A ``probe(results, status) -> dict`` adds its values to each
    row; it also sees the partial results of a diverged run.
    """
    if batch.mode == "batched":
        return _run_batched(batch)
    return _run_compiled(batch)


def _run_compiled(batch: Batch) -> list[dict]:
    from ..metrics import compute_metrics

    rows = []
    auto = "on" if len(batch.runs) >= NATIVE_MIN_RUNS else "off"
    try:
        (d, compiled), compile_time = _compiled(batch.diagram, batch.overrides, batch.jit, auto, batch.source)
    except Exception as exc:  # noqa: BLE001 - a configuration that does not build: each run of it fails
        msg = _first_line(exc)
        return [_row(i, seed, {}, "error", msg, 0.0, 0.0, None) for i, seed in batch.runs]
    for i, seed in batch.runs:
        t0 = time.perf_counter()
        status, message, metrics, at, extra = "ok", "", {}, None, {}
        res = None
        try:
            res = compiled.run(seed=seed)
            res.metrics = compute_metrics(d, res)
            metrics = res.metrics
        except DivergenceError as exc:
            status, message, at = "diverged", str(exc), exc.time
            res = exc.results
        except Exception as exc:  # noqa: BLE001 - a failed run becomes a row; the sweep goes on
            status, message = "error", _first_line(exc)
            if not isinstance(exc, CoordsimError):
                message += " | " + traceback.format_exc(limit=3).strip().splitlines()[-1]
        status, message, extra = _probe(batch.probe, res, status, message)
        wall = time.perf_counter() - t0
        used_seed = seed if seed is not None else d.sim.seed if d.sim else None
        rows.append(_row(i, used_seed, {**_flat_metrics(d.metrics, metrics), **extra}, status, message, wall,
                         compile_time, at))
    return rows


def _probe(probe, res, status, message):
    extra = {}
    if probe is not None and res is not None:
        try:
            extra = dict(probe(res, status))
        except Exception as exc:  # noqa: BLE001 - a failed run becomes a row; the sweep goes on
            extra = {}
            if status == "ok":
                status, message = "error", f"probe failed: {_first_line(exc)}"
    return status, message, extra


_DIVERGED_AT = re.compile(r"diverged at t = ([-+0-9.eEinfa]+) s")


def _check_values(system, values: Mapping[str, Any]) -> str | None:
    """None when the blocks accept ``values`` (``{"block.param": value}``), else the message."""
    per_block: dict[str, dict] = {}
    for key, value in values.items():
        bname, _, pname = key.rpartition(".")
        per_block.setdefault(bname, {})[pname] = value
    for bname, upd in per_block.items():
        b = system.blocks[bname]
        specs = {p.name: p for p in type(b).PARAMS}
        try:
            raw = dict(b.p)
            raw.update({k: specs[k].coerce(v) for k, v in upd.items()})
            type(b)(bname, raw, b.sample_time)
        except CoordsimError as exc:
            return f"block '{bname}': {exc}"
        except Exception as exc:  # noqa: BLE001 - a block's setup failing on a value is that run's error
            return f"block '{bname}': {_first_line(exc)}"
    return None


def _run_batched(batch: Batch) -> list[dict]:
    try:
        (d, bs), compile_time = _batch_system(batch.diagram, batch.overrides, batch.tunable, batch.source)
    except DiagramError as exc:
        if "cannot be tunable" in str(exc):  # this configuration refuses a symbol: compile per value set
            return _run_values_compiled(batch)
        msg = _first_line(exc)
        return [_row(i, s, {}, "error", msg, 0.0, 0.0, None) for i, s in batch.runs]
    except Exception as exc:  # noqa: BLE001 - a configuration that does not build: each run of it fails
        msg = _first_line(exc)
        return [_row(i, s, {}, "error", msg, 0.0, 0.0, None) for i, s in batch.runs]
    rows: dict[int, dict] = {}
    checked: dict[str, str | None] = {}
    todo = []
    for j, ((i, seed), vals) in enumerate(zip(batch.runs, batch.values)):
        key = config_key(vals)
        if key not in checked:
            checked[key] = _check_values(bs.numeric, vals)
        if checked[key] is not None:
            rows[j] = _row(i, seed, {}, "error", checked[key], 0.0, 0.0, None)
        else:
            todo.append(j)
    if todo:
        seeds = [int(batch.runs[j][1]) for j in todo]
        try:
            outs = bs.run_many([dict(batch.values[j]) for j in todo], seeds, keep_results=batch.probe is not None)
        except Exception as exc:  # noqa: BLE001 - the whole native call failed: each of its runs is an error
            msg = _first_line(exc)
            outs = None
            for j in todo:
                rows[j] = _row(batch.runs[j][0], batch.runs[j][1], {}, "error", msg, 0.0, 0.0, None)
        for j, out in zip(todo, outs or ()):
            i, seed = batch.runs[j]
            at = None
            metrics = out.metrics if out.status == "ok" else {}  # like single runs: no metrics when diverged
            if out.status == "diverged":
                m = _DIVERGED_AT.search(out.message)
                at = float(m.group(1)) if m else None
                message = "simulation " + out.message
            else:
                message = out.message
            status, message, extra = _probe(batch.probe, getattr(out, "results", None), out.status, message)
            rows[j] = _row(i, seed, {**_flat_metrics(d.metrics, metrics), **extra}, status, message, out.wall_time_s,
                           compile_time, at)
    return [rows[j] for j in range(len(batch.runs))]


def _run_values_compiled(batch: Batch) -> list[dict]:
    """A batched unit run the per-configuration way (one compilation per distinct value set)."""
    groups: OrderedDict[str, list] = OrderedDict()
    for j, vals in enumerate(batch.values):
        groups.setdefault(config_key(vals), []).append(j)
    rows: dict[int, dict] = {}
    for js in groups.values():
        sub = Batch(batch.diagram, {**batch.overrides, **batch.values[js[0]]}, tuple(batch.runs[j] for j in js),
                    batch.jit, batch.probe, "compiled", source=batch.source)
        for j, r in zip(js, _run_compiled(sub)):
            rows[j] = r
    return [rows[j] for j in range(len(batch.runs))]


NATIVE_MIN_RUNS = 8


def _row(index, seed, values, status, message, wall, compile_time, at) -> dict:
    return {"index": index, "seed": seed, "values": values, "status": status, "message": message,
            "wall_time_s": wall, "compile_time_s": compile_time, "diverged_at_s": at, "worker": _worker_id()}


# --------------------------------------------------------------------------- planning


@dataclass
class Plan:
    """How a sweep runs: ``mode`` (``batched`` or ``compiled``), why (``reason``), the
    ``tunable`` parameters (batched) and ``groups``: structural configuration key ->
    (overrides, [(index, seed, tunable values), ...])."""

    mode: str
    reason: str
    tunable: tuple
    groups: OrderedDict
    structural: tuple = ()

    @property
    def runs(self) -> int:
        return sum(len(g[1]) for g in self.groups.values())

    def describe(self) -> str:
        n = len(self.groups)
        if self.mode == "batched":
            what = (f"tunable {', '.join(self.tunable)}" if self.tunable else "only seeds vary")
            comp = ("one compilation" if n == 1 else
                    f"{n} compilations (one per value of {', '.join(self.structural) or 'the fixed parameters'})")
            why = f" [not tunable: {self.reason}]" if self.reason else ""
            return f"batched: {what}; {comp}, runs in native batches{why}"
        return f"per-configuration compilation ({n} configuration{'s' if n != 1 else ''}): {self.reason}"


def _tunable_keys(system, keys: Sequence[str]) -> tuple[list[str], dict[str, str]]:
    """Which of ``keys`` (``block.param``) batched runs can take as symbols; reasons for the rest."""
    from ..batch import (
        symbolic_block,  # the check BatchSystem itself applies, without compiling
    )

    by_block: dict[str, list[str]] = {}
    for k in keys:
        b, _, p = k.rpartition(".")
        by_block.setdefault(b, []).append(p)
    ok, why = [], {}

    def tries(bname, names):
        try:
            symbolic_block(system, bname, list(names), 0)
            return None
        except DiagramError as exc:
            return "; ".join(p.message for p in exc.problems)
        except Exception as exc:  # noqa: BLE001 - a block that cannot take a symbol at all
            return _first_line(exc)

    for bname, names in by_block.items():
        if bname not in system.blocks:
            for n in names:
                why[f"{bname}.{n}"] = f"no block '{bname}'"
            continue
        if tries(bname, names) is None:
            ok += [f"{bname}.{n}" for n in names]
            continue
        good = []
        for n in names:
            msg = tries(bname, [n])
            if msg is None:
                good.append(n)
            else:
                why[f"{bname}.{n}"] = msg
        if len(good) > 1 and tries(bname, good) is not None:
            declared = {p.name for p in type(system.blocks[bname]).PARAMS if p.tunable}
            for n in [n for n in good if n not in declared]:
                why[f"{bname}.{n}"] = "not tunable together with the block's other swept parameters"
            good = [n for n in good if n in declared]
        ok += [f"{bname}.{n}" for n in good]
    return ok, why


def plan_sweep(path: str, pts: Sequence[Mapping], runs: Sequence[tuple[int, int]], jit: str = "auto",
               mode: str = "auto") -> Plan:
    """Choose the batched path when the parameters that vary across ``pts`` are tunable (and
    the diagram can be batched: symbolic blocks, RK4, a C compiler, ``jit`` not off), else
    per-configuration compilation. Parameters that vary but are not tunable split the runs
    into one batched group per configuration of them; ``auto`` batches when that leaves at
    least :data:`NATIVE_MIN_RUNS` runs per compilation (fewer run cheaper on the CasADi VM,
    which needs no C compilation). ``runs``: (point index, seed)."""
    from ..build import build_system
    from ..diagram.reader import load_diagram
    from ..native import compiler

    keys = list(dict.fromkeys(k for p in pts for k in p if k != SEED_KEY))
    varying = [k for k in keys if len({_freeze(p[k]) if k in p else "\0absent" for p in pts}) > 1]
    by_point: dict[int, list] = {}
    for i, s in runs:
        by_point.setdefault(i, []).append(s)

    def compiled_plan(reason):
        groups: OrderedDict[str, tuple] = OrderedDict()
        for i, p in enumerate(pts):
            if i not in by_point:
                continue
            key = config_key(p)
            g = groups.setdefault(key, ({k: v for k, v in p.items() if k != SEED_KEY}, []))
            g[1].extend((i, s, {}) for s in by_point[i])
        return Plan("compiled", reason, (), groups)

    if mode == "compiled":
        return compiled_plan("asked for")
    reason = None
    if jit == "off":
        reason = "jit is off (batched runs are compiled to C)"
    elif compiler() is None:
        reason = "no C compiler (gcc/cc) for batched runs"
    first = {k: v for k, v in pts[0].items() if k != SEED_KEY}
    system = None
    if reason is None:
        d0 = load_diagram(path, first, source=POINT_SOURCE)
        if d0.sim is not None and d0.sim.solver != "rk4":
            reason = f"solver {d0.sim.solver} (batched runs use RK4)"
        else:
            system = build_system(d0)
            if not system.symbolic:
                py = [n for n, b in system.blocks.items() if not b.SYMBOLIC]
                reason = f"plain-Python block(s) {', '.join(py)} (batched runs need symbolic blocks)"
            elif any(b.HOLDS_RUN_STATE for b in system.blocks.values()):  # an FMU instance
                held = [n for n, b in system.blocks.items() if b.HOLDS_RUN_STATE]
                reason = f"block(s) {', '.join(held)} hold run state outside the engine (one run at a time)"
    tunable: list[str] = []
    if reason is None:
        candidates = [k for k in varying if k.rpartition(".")[0] not in ("simulation", "parameters")
                      and k.rpartition(".")[2] != "sample_time" and "." in k]
        tunable, why = _tunable_keys(system, candidates)
        structural = [k for k in varying if k not in tunable]
        groups: OrderedDict[str, tuple] = OrderedDict()
        for i, p in enumerate(pts):
            if i not in by_point:
                continue
            fixed = {k: v for k, v in p.items() if k != SEED_KEY and k not in tunable}
            vals = {k: p[k] for k in tunable if k in p}
            g = groups.setdefault(config_key(fixed), (fixed, []))
            g[1].extend((i, s, vals) for s in by_point[i])
        n_runs = sum(len(g[1]) for g in groups.values())
        if mode == "batched" or n_runs >= NATIVE_MIN_RUNS * len(groups):
            plan = Plan("batched", "", tuple(tunable), groups, tuple(structural))
            if structural:
                plan.reason = "; ".join(f"{k}: {why.get(k, 'not a block parameter that can be a symbol')}"
                                        for k in structural)
            return plan
        untun = "; ".join(f"{k}: {why[k]}" for k in structural if k in why)
        reason = (f"fewer than {NATIVE_MIN_RUNS} runs per compilation, too few to batch"
                  + (f" (not tunable: {untun})" if untun else ""))
    if mode == "batched":
        raise DiagramError(Problem(_WHERE, f"the batched path cannot run this sweep: {reason}"))
    return compiled_plan(reason)


# --------------------------------------------------------------------------- executors


def make_executor(kind: str | None = None, workers: int | None = None, *, scheduler: str | None = None,
                  retries: int = 3) -> Executor:
    """``"inline"``, ``"process"`` or ``"dask"``; default: process with ``workers`` (or all
    cores) when more than one worker is asked for or available, inline otherwise. A
    ``scheduler`` address (``tcp://host:port``) means ``dask`` on that cluster; ``dask``
    without one starts a local cluster of ``workers`` processes. ``retries``: Dask's
    resubmissions of a failed task."""
    if scheduler is not None and kind not in (None, "dask"):
        raise DiagramError(Problem(_WHERE, f"a scheduler address needs the dask executor, not '{kind}'"))
    if scheduler is not None:
        kind = "dask"
    n = workers if workers is not None else (os.cpu_count() or 1)
    if kind is None:
        kind = "process" if n > 1 else "inline"
    if kind == "inline":
        return InlineExecutor()
    if kind == "process":
        return ProcessExecutor(n)
    if kind == "dask":
        from .dask_executor import DaskExecutor
        return DaskExecutor(scheduler, workers=workers, retries=retries)
    raise DiagramError(Problem(_WHERE, f"unknown executor '{kind}' (allowed: inline, process, dask)"))


# --------------------------------------------------------------------------- results


@dataclass
class SweepResult:
    """The table of a sweep: ``rows`` (one dict per run, ordered by point index then seed),
    ``params`` (parameter columns), ``values`` (metric and probe columns). ``info`` says how
    it ran: ``path`` (``batched`` / ``compiled``) and ``path_detail``, ``executor``,
    ``workers``, ``batches``, ``configurations``, ``runs``, ``resumed`` (runs found in the
    results folder), ``results_dir``."""

    diagram: str
    rows: list[dict]
    params: list[str]
    values: list[str]
    wall_time_s: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        return (["run_id", "index"] + self.params + ["seed"] + self.values
                + ["status", "message", "wall_time_s", "compile_time_s", "diverged_at_s", "worker"])

    def counts(self) -> dict:
        return {s: sum(r["status"] == s for r in self.rows) for s in STATUSES}

    def column(self, name: str) -> list:
        return [r.get(name) for r in self.rows]

    def where(self, **match) -> list[dict]:
        """Rows whose parameters equal the given ones (keys with '.' spelled with '__')."""
        want = {k.replace("__", "."): v for k, v in match.items()}
        return [r for r in self.rows if all(_same(r.get(k), v) for k, v in want.items())]

    def write_csv(self, path: str | Path) -> Path:
        """One line per run; lists as JSON, missing values empty."""
        return _write_csv(path, self.columns, self.rows)

    def write_parquet(self, path: str | Path) -> Path:
        """The whole table as one Parquet file (the columns of :mod:`.results_store`)."""
        import pyarrow.parquet as pq

        from .results_store import param_kind, rows_table
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        kinds = {k: param_kind(self.column(k)) for k in self.params}
        pq.write_table(rows_table(self.rows, self.params, kinds), path)
        return path

    def format_table(self, max_rows: int = 50) -> str:
        hidden = ("run_id", "message", "compile_time_s", "diverged_at_s", "worker")
        cols = [c for c in self.columns if c not in hidden]
        body = [[_short(r.get(c)) for c in cols] for r in self.rows[:max_rows]]
        widths = [max([len(c)] + [len(b[i]) for b in body]) for i, c in enumerate(cols)]
        line = lambda xs: "  ".join(x.ljust(w) for x, w in zip(xs, widths)).rstrip()
        out = [line(cols), line(["-" * w for w in widths])] + [line(b) for b in body]
        if len(self.rows) > max_rows:
            out.append(f"... {len(self.rows) - max_rows} more rows")
        return "\n".join(out)


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or (math.isfinite(a) and abs(a - b) <= 1e-12 * max(1.0, abs(a)))
    return _freeze(a) == _freeze(b)


def _write_csv(path: str | Path, columns: list[str], rows: list[dict]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in columns])
    return path


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple, dict, np.ndarray)):
        return json.dumps(np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
    return str(v)


def _short(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return json.dumps(v)
    return str(v)


# --------------------------------------------------------------------------- the sweep


class _Bar:
    """A tqdm progress bar over runs (rate and ETA), with the counts of each status."""

    def __init__(self, total: int, initial: int, name: str):
        import sys

        from tqdm import tqdm
        self.counts = {s: 0 for s in STATUSES}
        self.bar = tqdm(total=total, initial=initial, unit="run", desc=name, file=sys.stderr,
                        dynamic_ncols=True, smoothing=0.2, mininterval=0.25)

    def update(self, rows):
        for r in rows:
            self.counts[r["status"]] += 1
        self.bar.set_postfix(self.counts, refresh=False)
        self.bar.update(len(rows))

    def close(self):
        self.bar.close()


def _fingerprint(source: DiagramSource, pts: Sequence[Mapping], runs: Sequence[tuple]) -> str:
    h = hashlib.sha256(source.digest.encode())
    h.update(json.dumps([{k: _freeze(v) for k, v in sorted(p.items())} for p in pts]).encode())
    h.update(json.dumps([[i, s] for i, s in runs]).encode())
    return h.hexdigest()


def sweep(diagram: str | Path, points: Sequence[Mapping[str, Any]], *, seeds: Sequence[int] | None = None,
          base: Mapping[str, Any] | None = None, executor: Executor | None = None,
          workers: int | None = None, jit: str = "auto", probe: Callable | None = None,
          batch_size: int | None = None, progress: Callable[[int, int, dict], None] | bool | None = None,
          csv_path: str | Path | None = None, mode: str = "auto", results_dir: str | Path | None = None,
          resume: bool = False, overwrite: bool = False) -> SweepResult:
    """Run ``diagram`` once per point (and per seed of ``seeds``, when given) and collect a table.

    ``base``: overrides applied to every point (a point's own value wins). ``seeds``: noise
    seeds; a point with ``simulation.seed`` keeps its own; without either a run uses the
    diagram's ``simulation.seed``. ``mode``: ``auto`` takes the batched path
    (:class:`~.batch.BatchSystem`: one compilation, N runs per native call) when only
    tunable parameters and seeds vary (or, grouped, when the other varying parameters leave
    at least two runs per compilation), else compiles per configuration; ``batched`` or
    ``compiled`` force one (``batched`` raises when it cannot). ``executor``: where to run
    (default: in this process for the batched path, whose native calls are parallel
    already, else :func:`make_executor` with ``workers``; an executor passed in is not
    closed). ``jit``: ``auto`` (see :func:`run_batch`), ``on`` or ``off`` (``off`` rules out
    the batched path). ``probe(results, status)``: a picklable function whose dict is added
    to each row. ``batch_size``: the most runs per work unit (default 256 batched, 32
    compiled). ``progress``: ``True`` for a progress bar (tqdm, with rate and ETA) on
    stderr, or ``progress(done, total, row)`` called after each run. ``csv_path`` writes
    the table at the end.

    ``results_dir``: a folder where each finished work unit is written at once as a Parquet
    part (:mod:`.results_store`); with ``resume`` the runs already there (matched by their
    ``run_id``, from point index and seed) are not run again, and the table holds them
    all. A unit lost with its worker is not stored, so a later ``resume`` runs it again. The
    folder is locked for the whole sweep (another sweep or run into it is refused); a fresh
    sweep into a folder that holds an earlier sweep's results is refused unless ``overwrite``.

    Before any run: every parameter name is checked (:func:`check_names`) and the first
    configuration is built and compiled; failures raise (:class:`DiagramError`,
    :class:`~.errors.SimulationError`). Afterwards a run's failure is a row with status
    ``diverged`` or ``error`` and the sweep goes on.
    """
    from ..diagram.reader import load_diagram
    from .results_store import ResultsStore, param_kind, run_id

    t_start = time.perf_counter()
    if jit not in ("auto", "on", "off"):
        raise DiagramError(Problem(_WHERE, f"jit must be auto, on or off, got {jit!r}"))
    if mode not in ("auto", "batched", "compiled"):
        raise DiagramError(Problem(_WHERE, f"mode must be auto, batched or compiled, got {mode!r}"))
    if batch_size is not None and (isinstance(batch_size, bool) or int(batch_size) < 1):
        raise DiagramError(Problem(_WHERE, f"batch_size must be an integer >= 1, got {batch_size!r}"))
    path = str(Path(diagram))
    if not Path(path).is_file():
        raise DiagramError(Problem(_WHERE, f"diagram '{path}' not found"))
    base = dict(base or {})
    if seeds is not None:
        seeds = [int(s) for s in seeds]
        if not seeds:
            raise DiagramError(Problem(_WHERE, "seeds is empty"))
    _check_count(len(points) * (len(seeds) if seeds is not None else 1), "the points times the seeds")
    pts = [{**base, **dict(p)} for p in points] or [dict(base)]
    params = list(dict.fromkeys(k for p in pts for k in p if k != SEED_KEY))
    check_names(path, [k for p in pts for k in p])
    first = {k: v for k, v in pts[0].items() if k != SEED_KEY}
    d0 = load_diagram(path, first, source=POINT_SOURCE)
    default_seed = d0.sim.seed if d0.sim is not None else 0
    all_runs: list[tuple[int, int]] = []
    for i, p in enumerate(pts):
        own = p.get(SEED_KEY)
        for s in ([own] if own is not None else seeds if seeds is not None else [default_seed]):
            all_runs.append((i, int(s)))
    source = DiagramSource.of(path)

    plan = plan_sweep(path, pts, all_runs, jit, mode)
    # build and compile the first configuration here: a diagram that fails stops the sweep (the
    # compiled system stays in this process's cache for an inline executor)
    first_overrides = next(iter(plan.groups.values()))[0]
    if plan.mode == "batched":
        (_, first_built), _ = _batch_system(path, first_overrides, plan.tunable, source)
        first_system = first_built.system
    else:
        (_, first_built), _ = _compiled(path, first_overrides, "off" if jit == "auto" else jit, source=source)
        first_system = first_built.system

    store, stored = None, []
    held = contextlib.ExitStack()
    if results_dir is not None:
        from ..results import results_lock

        held.enter_context(results_lock(results_dir))
        store = ResultsStore(results_dir)
        meta = {"diagram": path, "fingerprint": _fingerprint(source, pts, all_runs), "total_runs": len(all_runs),
                "params": params, "param_kinds": {k: param_kind([p.get(k) for p in pts]) for k in params},
                "path": plan.mode, "seeds": seeds}
        try:
            stored = store.open(meta, resume, overwrite=overwrite)
        except BaseException:
            held.close()
            raise
    done_ids = {r["run_id"] for r in stored}

    per_cap = batch_size or (256 if plan.mode == "batched" else 32)
    ex = executor
    if ex is None:
        ex = InlineExecutor() if plan.mode == "batched" else make_executor(None, workers)
    total = len(all_runs)
    todo = sum(1 for g in plan.groups.values() for i, s, _ in g[1] if run_id(i, s) not in done_ids)
    # slice big groups so that every worker gets work, keeping each slice compiled once
    n_workers = ex.workers
    target = max(1, 2 * n_workers)
    per = max(1, min(per_cap, math.ceil(max(todo, 1) / target)))
    batches = []
    for overrides, rs in plan.groups.values():
        rs = [r for r in rs if run_id(r[0], r[1]) not in done_ids]
        for j in range(0, len(rs), per):
            chunk = rs[j:j + per]
            batches.append(Batch(path, overrides, tuple((i, s) for i, s, _ in chunk), jit, probe, plan.mode,
                                 plan.tunable, tuple(v for _, _, v in chunk) if plan.mode == "batched" else (),
                                 source))
    bar = _Bar(total, len(done_ids), d0.name) if progress is True else None
    callback = progress if callable(progress) else None
    rows_by_batch: dict[int, list] = {}
    done = len(done_ids)
    lost = 0
    try:
        for c in ex.map(run_batch, batches):
            if c.error is not None:
                msg = f"worker failed: {_first_line(c.error)}"
                rows = [_row(i, s, {}, "error", msg, 0.0, 0.0, None) for i, s in batches[c.index].runs]
                lost += len(rows)
            else:
                rows = c.result
            public = [_public_row(r, pts) for r in rows]
            rows_by_batch[c.index] = public
            if store is not None and c.error is None:
                store.write(public)
            if bar is not None:
                bar.update(public)
            for r in public:
                done += 1
                if callback is not None:
                    callback(done, total, r)
    finally:
        if bar is not None:
            bar.close()
        if executor is None:
            ex.close()
        held.close()
    table = [r for b in sorted(rows_by_batch) for r in rows_by_batch[b]]
    for r in stored:  # rows of earlier runs of this sweep: parameters as the points give them
        p = pts[r["index"]]
        r.update({k: v for k, v in p.items() if k != SEED_KEY})
    table = stored + table
    table.sort(key=lambda r: (r["index"], -1 if r["seed"] is None else r["seed"]))
    fixed = {"run_id", "index", "seed", "status", "message", "wall_time_s", "compile_time_s", "diverged_at_s",
             "worker", *params}
    values = list(dict.fromkeys(k for r in table for k in r if k not in fixed))
    for r in table:  # every row has every column (None where a run has no value)
        for k in params + values:
            r.setdefault(k, None)
    metric_info = _metric_columns(d0, first_system, values)
    if store is not None:
        from ..results import ResultsFolderBusy, results_lock

        # the parts are written; a description that cannot be (a full disk, the folder taken over) is no failure
        with contextlib.suppress(OSError, ResultsFolderBusy), results_lock(results_dir):
            store.update_meta(metrics=metric_info)
    out = SweepResult(path, table, params, values, time.perf_counter() - t_start,
                      {"workers": n_workers, "executor": type(ex).__name__, "batches": len(batches),
                       "configurations": len(plan.groups), "runs": total, "path": plan.mode,
                       "path_detail": plan.describe(), "tunable": list(plan.tunable), "resumed": len(stored),
                       "lost": lost, "results_dir": None if results_dir is None else str(results_dir),
                       "metric_columns": metric_info})
    if csv_path is not None:
        out.write_csv(csv_path)
    return out


def _metric_columns(diagram, system, columns: Sequence[str]) -> list[dict]:
    """What each metric column of the table holds (unit, window, element: the records of a run's
    ``metrics.json`` without the value), the units from the first configuration's ports."""
    from ..metrics import column_records
    from ..results import Results, describe_signals

    units = Results(np.zeros(0), {}, diagram=diagram, signal_info=describe_signals(system))
    return column_records(diagram.metrics, columns, units.unit)


def _public_row(r: dict, pts: Sequence[Mapping]) -> dict:
    from .results_store import run_id

    p = pts[r["index"]]
    row = {"run_id": run_id(r["index"], r["seed"]), "index": r["index"],
           **{k: v for k, v in p.items() if k != SEED_KEY}, "seed": r["seed"]}
    row.update(r["values"])
    row.update({k: r.get(k) for k in ("status", "message", "wall_time_s", "compile_time_s", "diverged_at_s",
                                      "worker")})
    return row


# --------------------------------------------------------------------------- Monte-Carlo


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n (95 % by default); (nan, nan) for n = 0."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (0.0 if k == 0 else max(0.0, mid - half)), (1.0 if k == n else min(1.0, mid + half))


@dataclass
class MonteCarloSummary:
    """Per point (one setting of the swept parameters, run over many seeds): ``runs``, ``ok``,
    ``diverged``, ``error``, ``p_unstable`` = diverged / (ok + diverged) with its 95 % Wilson
    interval (``p_unstable_lo``, ``p_unstable_hi``), and the mean and quantiles of ``metric``
    over the runs that stayed stable (``<metric>_mean``, ``<metric>_q05`` ...). Error runs
    count for neither."""

    metric: str
    quantiles: tuple
    params: list[str]
    rows: list[dict]
    notes: list[str] = field(default_factory=list)

    @property
    def columns(self) -> list[str]:
        return (self.params + ["runs", "ok", "diverged", "error", "p_unstable", "p_unstable_lo", "p_unstable_hi",
                               f"{self.metric}_mean"] + [_qname(self.metric, q) for q in self.quantiles])

    def format_table(self) -> str:
        cols = self.columns
        body = [[_short(r.get(c)) for c in cols] for r in self.rows]
        widths = [max([len(c)] + [len(b[i]) for b in body]) for i, c in enumerate(cols)]
        line = lambda xs: "  ".join(x.ljust(w) for x, w in zip(xs, widths)).rstrip()
        return "\n".join([line(cols), line(["-" * w for w in widths])] + [line(b) for b in body])

    def write_csv(self, path: str | Path) -> Path:
        """One line per point."""
        return _write_csv(path, self.columns, self.rows)


def _qname(metric: str, q: float) -> str:
    return f"{metric}_q{round(100 * q):02d}" if abs(100 * q - round(100 * q)) < 1e-9 else f"{metric}_q{q:g}"


def monte_carlo_summary(result: SweepResult, metric: str = "J",
                        quantiles: Sequence[float] = (0.05, 0.25, 0.5, 0.75, 0.95)) -> MonteCarloSummary:
    """Summarise a sweep over seeds: the probability of instability and the distribution of
    ``metric`` for each point (see :class:`MonteCarloSummary`)."""
    qs = tuple(float(q) for q in quantiles)
    if not all(0 <= q <= 1 for q in qs):
        raise DiagramError(Problem(_WHERE, f"quantiles must lie in [0, 1], got {list(qs)}"))
    if metric not in result.values and any(r["status"] == "ok" for r in result.rows):
        raise DiagramError(Problem(_WHERE, f"no metric '{metric}' in the sweep's table"
                                           + (f" (metrics: {', '.join(result.values)})" if result.values else "")))
    by_index: OrderedDict[int, list] = OrderedDict()
    for r in result.rows:
        by_index.setdefault(r["index"], []).append(r)
    rows, same = [], []
    for i, rs in by_index.items():
        ok = [r for r in rs if r["status"] == "ok"]
        nd = sum(r["status"] == "diverged" for r in rs)
        ne = sum(r["status"] == "error" for r in rs)
        vals = np.array([r[metric] for r in ok if r.get(metric) is not None], dtype=float).ravel()
        lo, hi = wilson_interval(nd, len(ok) + nd)
        row = {k: rs[0].get(k) for k in result.params}
        row.update({"runs": len(rs), "ok": len(ok), "diverged": nd, "error": ne,
                    "p_unstable": nd / (len(ok) + nd) if len(ok) + nd else math.nan,
                    "p_unstable_lo": lo, "p_unstable_hi": hi,
                    f"{metric}_mean": float(vals.mean()) if vals.size else None})
        for q in qs:
            row[_qname(metric, q)] = float(np.quantile(vals, q)) if vals.size else None
        if vals.size > 1 and np.all(vals == vals[0]):
            same.append(i)
        rows.append(row)
    notes = []
    if same and len(same) == len(rows):
        notes.append(f"every seed gives the same {metric} at each point: does the diagram draw anything at random?")
    return MonteCarloSummary(metric, qs, list(result.params), rows, notes)


def monte_carlo(diagram: str | Path, points: Sequence[Mapping[str, Any]], seeds: Sequence[int], *,
                metric: str = "J", quantiles: Sequence[float] = (0.05, 0.25, 0.5, 0.75, 0.95),
                **sweep_kwargs) -> tuple[SweepResult, MonteCarloSummary]:
    """Monte-Carlo over ``seeds`` at each point (e.g. the parameters of a computing delay's
    distribution: ``cdelay.high``, ``cdelay.mean``/``cdelay.std``): the sweep's table and its
    :func:`monte_carlo_summary`. The metric is checked against the diagram before any run."""
    from ..diagram.reader import load_diagram

    names = [m.name for m in load_diagram(diagram).metrics]
    if metric not in names:
        raise DiagramError(Problem(_WHERE, f"the diagram has no metric '{metric}'"
                                   + did_you_mean(metric, names, f"; metrics: {', '.join(names) or 'none'}")))
    if seeds is None or len(list(seeds)) < 2:
        raise DiagramError(Problem(_WHERE, "a Monte-Carlo sweep needs at least two seeds"))
    res = sweep(diagram, points, seeds=seeds, **sweep_kwargs)
    return res, monte_carlo_summary(res, metric, quantiles)
