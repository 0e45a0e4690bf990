"""Parameter sweeps: run one diagram over many parameter sets and collect one table.

A *point* is a mapping of overrides, the same keys ``--set`` takes: ``"block.param"``,
``"block.sample_time"``, ``"sub/inner.param"`` or ``"simulation.key"`` (``simulation.seed``
included). Points come from :func:`grid` (Cartesian product of value lists), from
:func:`random_points` (independent draws from :class:`Distribution` s with a seed) or from the
caller; each point may be repeated over a list of noise ``seeds``.

:func:`sweep` checks every parameter name against the diagram and builds and compiles the
first configuration *before any run*: an unknown name or a diagram that does not compile
stops the sweep with a :class:`~.errors.DiagramError` / :class:`~.errors.SimulationError`.
Runs are then grouped by *configuration* (the point without ``simulation.seed``): each
configuration is compiled once (:func:`~.simulate.compile_system`) and run for each of its
seeds (:meth:`~.simulate.CompiledSystem.run`). A group, or a slice of one, is a
:class:`Batch`, the unit of work handed to an :class:`Executor`.

Executors (the seam for distributed engines; a Dask executor implements the same
:meth:`Executor.map`): :class:`InlineExecutor` (in this process) and
:class:`ProcessExecutor` (local processes, :mod:`concurrent.futures`). A worker process keeps
the configurations it compiled in a small cache (:func:`run_batch`).

Every run gives one row (a dict): ``index`` (the point's position), the point's parameters,
``seed``, the diagram's metrics (a vector metric as ``name[i]`` columns), the optional
probe's values, ``status`` (``ok`` / ``diverged`` / ``error``), ``message``, ``wall_time_s``
(this run), ``compile_time_s`` (its configuration, shared by the runs of a batch) and
``diverged_at_s``. A run that diverges or fails is recorded and the sweep goes on.
:class:`SweepResult` holds the rows and writes them as CSV.
"""
from __future__ import annotations

import abc
import csv
import difflib
import itertools
import json
import math
import os
import re
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import (
    CoordsimError,
    DiagramError,
    DivergenceError,
    Problem,
    SourceLocation,
)

SEED_KEY = "simulation.seed"
STATUSES = ("ok", "diverged", "error")
_WHERE = SourceLocation("sweep")


# --------------------------------------------------------------------------- points


def grid(axes: Mapping[str, Sequence[Any]]) -> list[dict]:
    """Cartesian product of value lists, in the order given (the last key varies fastest).

    ``grid({"a.k": [1, 2], "b.x": [0, 5]})`` -> 4 points. An empty mapping gives one empty point.
    """
    keys = list(axes)
    for k in keys:
        if isinstance(axes[k], (str, bytes)) or not isinstance(axes[k], Sequence) or len(axes[k]) == 0:
            raise DiagramError(Problem(_WHERE, f"grid axis '{k}' needs a non-empty list of values"))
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
            hint = difflib.get_close_matches(k, self.KINDS, n=1)
            raise DiagramError(Problem(_WHERE, f"unknown distribution '{k}'"
                                       + (f" (did you mean '{hint[0]}'?)" if hint else
                                          f"; allowed: {', '.join(self.KINDS)}")))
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
    rng = np.random.default_rng(seed)
    cols = {k: d.draw(rng, int(n)) for k, d in dists.items()}
    return [{k: cols[k][i] for k in dists} for i in range(int(n))]


def combine(*point_lists: Sequence[Mapping]) -> list[dict]:
    """Product of point lists: every point of the first with every point of the next, ..."""
    out = [{}]
    for pts in point_lists:
        pts = list(pts) or [{}]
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
    if "=" not in text:
        raise DiagramError(Problem(_WHERE, f"expected block.param=values, got '{text}'"))
    key, rest = text.split("=", 1)
    key = key.strip()
    if "." not in key:
        raise DiagramError(Problem(_WHERE, f"expected block.param=values, got '{text}'"))
    return key, rest


# --------------------------------------------------------------------------- validation


def check_names(diagram_path: str | Path, keys: Iterable[str]) -> None:
    """Raise a :class:`DiagramError` listing every key that names no block parameter of the
    diagram (unknown block, unknown parameter, unknown simulation key), with suggestions."""
    from .build import REGISTRY
    from .diagram import SIM_KEYS, load_diagram

    d = load_diagram(diagram_path)
    blocks = {b.name: b for b in d.blocks}
    problems = []
    for key in dict.fromkeys(keys):
        bname, _, pname = str(key).rpartition(".")
        if not bname or not pname:
            problems.append(Problem(_WHERE, f"parameter '{key}' is not of the form block.param"))
            continue
        if bname == "simulation":
            if pname not in SIM_KEYS:
                hint = difflib.get_close_matches(pname, SIM_KEYS, n=1)
                problems.append(Problem(_WHERE, f"parameter '{key}': no simulation key '{pname}'"
                                        + (f" (did you mean 'simulation.{hint[0]}'?)" if hint else
                                           f"; allowed: {', '.join(SIM_KEYS)}")))
            continue
        if bname not in blocks:
            hint = difflib.get_close_matches(bname, list(blocks), n=1)
            problems.append(Problem(_WHERE, f"parameter '{key}': no block '{bname}'"
                                    + (f" (did you mean '{hint[0]}'?)" if hint else
                                       f"; blocks: {', '.join(blocks)}")))
            continue
        if pname == "sample_time":
            continue
        cls = REGISTRY.get(blocks[bname].type)
        if cls is None:
            continue  # reported by the build of the first configuration
        names = [p.name for p in cls.PARAMS]
        if pname not in names:
            hint = difflib.get_close_matches(pname, names, n=1, cutoff=0.5)
            problems.append(Problem(_WHERE, f"parameter '{key}': block '{bname}' ({blocks[bname].type}) "
                                            f"has no parameter '{pname}'"
                                    + (f" (did you mean '{bname}.{hint[0]}'?)" if hint else
                                       f"; parameters: {', '.join(names)}")))
    if problems:
        raise DiagramError(problems)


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
    """Runs sharing one configuration (compiled once): ``runs`` = ((index, seed), ...);
    ``overrides`` apply to every run (``base`` merged with the point, seed removed)."""

    diagram: str
    overrides: Mapping[str, Any]
    runs: tuple
    jit: str = "auto"
    probe: Callable | None = None


_CACHE: OrderedDict[tuple, Any] = OrderedDict()
_CACHE_SIZE = 8


def _compiled(diagram: str, overrides: Mapping, jit: str, auto: str = "off"):
    """Load, build and compile a configuration, reusing this process's recent ones.

    ``jit="auto"`` takes the diagram's own ``simulation.jit`` when it says on or off, else ``auto``."""
    from .build import build_system
    from .diagram import load_diagram
    from .simulate import compile_system

    path = Path(diagram)
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        stamp = 0
    base = (str(path.resolve()), stamp, config_key(overrides))
    for j in ((jit,) if jit != "auto" else ("on", "off")):
        if base + (j,) in _CACHE:  # any compiled form of this configuration will do under auto
            _CACHE.move_to_end(base + (j,))
            if jit != "auto" or _CACHE[base + (j,)][0].sim.jit in ("auto", j):
                return _CACHE[base + (j,)], 0.0
    t0 = time.perf_counter()
    d = load_diagram(path, dict(overrides))
    if jit == "auto":
        jit = d.sim.jit if d.sim is not None and d.sim.jit in ("on", "off") else auto
    key = base + (jit,)
    compiled = compile_system(build_system(d), jit)
    dt = time.perf_counter() - t0
    _CACHE[key] = (d, compiled)
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return (d, compiled), dt


def _flat_metrics(metrics: Mapping) -> dict:
    out = {}
    for name, v in metrics.items():
        if isinstance(v, (list, tuple, np.ndarray)):
            for i, x in enumerate(np.asarray(v, dtype=float).ravel()):
                out[f"{name}[{i}]"] = float(x)
        else:
            out[name] = None if v is None else float(v)
    return out


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if isinstance(exc, CoordsimError) else f"{type(exc).__name__}: {text}"


def run_batch(batch: Batch) -> list[dict]:
    """Run every run of ``batch`` (in this process) and return one row each, never raising.

    The configuration is compiled once per process (cached). ``jit="auto"`` follows the
    diagram's ``simulation.jit`` when that is on or off; otherwise it compiles to C when the
    batch has at least :data:`NATIVE_MIN_RUNS` runs and uses the CasADi VM for fewer (a C
    compilation costs about as much as ten VM runs of a small diagram).
    A ``probe(results, status) -> dict`` adds its values to each row; it also sees the
    partial results of a diverged run.
    """
    from .metrics import compute_metrics

    rows = []
    auto = "on" if len(batch.runs) >= NATIVE_MIN_RUNS else "off"
    try:
        (d, compiled), compile_time = _compiled(batch.diagram, batch.overrides, batch.jit, auto)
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
        if batch.probe is not None and res is not None:
            try:
                extra = dict(batch.probe(res, status))
            except Exception as exc:  # noqa: BLE001 - a failed run becomes a row; the sweep goes on
                extra = {}
                if status == "ok":
                    status, message = "error", f"probe failed: {_first_line(exc)}"
        wall = time.perf_counter() - t0
        used_seed = seed if seed is not None else d.sim.seed if d.sim else None
        rows.append(_row(i, used_seed, {**_flat_metrics(metrics), **extra}, status, message, wall,
                         compile_time, at))
    return rows


NATIVE_MIN_RUNS = 8


def _row(index, seed, values, status, message, wall, compile_time, at) -> dict:
    return {"index": index, "seed": seed, "values": values, "status": status, "message": message,
            "wall_time_s": wall, "compile_time_s": compile_time, "diverged_at_s": at}


# --------------------------------------------------------------------------- executors


@dataclass
class Completed:
    """One finished item of :meth:`Executor.map`: its position, and its result or the error."""

    index: int
    result: Any = None
    error: BaseException | None = None


class Executor(abc.ABC):
    """Where the work of a sweep runs. Implementations: :class:`InlineExecutor`,
    :class:`ProcessExecutor`; a distributed one (e.g. Dask's ``Client``) implements
    :meth:`map` alike.

    ``fn`` and the items must be picklable for executors outside this process (``fn`` is a
    module-level function such as :func:`run_batch`). ``workers`` is the parallelism the
    caller may plan for.
    """

    workers: int = 1

    @abc.abstractmethod
    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Completed]:
        """Apply ``fn`` to every item and yield a :class:`Completed` as each finishes, in any
        order. An exception of ``fn`` or of the transport (a lost worker) comes back in
        ``Completed.error``; it is never raised, so one failure does not stop the others."""

    def close(self) -> None:
        """Release workers (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class InlineExecutor(Executor):
    """Runs every item in this process, one after the other."""

    workers = 1

    def map(self, fn, items):
        for i, item in enumerate(items):
            try:
                yield Completed(i, fn(item))
            except Exception as exc:  # noqa: BLE001 - a failed run becomes a row; the sweep goes on
                yield Completed(i, error=exc)


class ProcessExecutor(Executor):
    """Runs items in ``workers`` local processes (:class:`concurrent.futures.ProcessPoolExecutor`).

    ``start_method``: default ``fork`` where available (workers inherit the loaded modules and
    need no ``if __name__ == "__main__"`` guard in the calling script), else ``spawn``. The
    pool starts on the first :meth:`map` and is reused until :meth:`close`."""

    def __init__(self, workers: int | None = None, start_method: str | None = None):
        import multiprocessing
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        if start_method is None:
            start_method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self.start_method = start_method
        self._pool = None

    def _ensure(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor
            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context(self.start_method))
        return self._pool

    def map(self, fn, items):
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        pool = self._ensure()
        futures = {}
        for i, item in enumerate(items):
            futures[pool.submit(fn, item)] = i
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                yield Completed(i, fut.result())
            except BrokenProcessPool as exc:
                self._pool = None  # a worker died: the pool is unusable; the next map starts a new one
                yield Completed(i, error=exc)
            except Exception as exc:  # noqa: BLE001 - a failed run becomes a row; the sweep goes on
                yield Completed(i, error=exc)

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def make_executor(kind: str | None = None, workers: int | None = None) -> Executor:
    """``"inline"`` or ``"process"``; default: process with ``workers`` (or all cores) when
    more than one worker is asked for or available, inline otherwise."""
    n = workers if workers is not None else (os.cpu_count() or 1)
    if kind is None:
        kind = "process" if n > 1 else "inline"
    if kind == "inline":
        return InlineExecutor()
    if kind == "process":
        return ProcessExecutor(n)
    raise DiagramError(Problem(_WHERE, f"unknown executor '{kind}' (allowed: inline, process)"))


# --------------------------------------------------------------------------- results


@dataclass
class SweepResult:
    """The table of a sweep: ``rows`` (one dict per run, ordered by point index then seed),
    ``params`` (parameter columns), ``values`` (metric and probe columns)."""

    diagram: str
    rows: list[dict]
    params: list[str]
    values: list[str]
    wall_time_s: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        return (["index"] + self.params + ["seed"] + self.values
                + ["status", "message", "wall_time_s", "compile_time_s", "diverged_at_s"])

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
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for r in self.rows:
                w.writerow([_cell(r.get(c)) for c in self.columns])
        return path

    def format_table(self, max_rows: int = 50) -> str:
        cols = [c for c in self.columns if c not in ("message", "compile_time_s", "diverged_at_s")]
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


def sweep(diagram: str | Path, points: Sequence[Mapping[str, Any]], *, seeds: Sequence[int] | None = None,
          base: Mapping[str, Any] | None = None, executor: Executor | None = None,
          workers: int | None = None, jit: str = "auto", probe: Callable | None = None,
          batch_size: int = 32, progress: Callable[[int, int, dict], None] | None = None,
          csv_path: str | Path | None = None) -> SweepResult:
    """Run ``diagram`` once per point (and per seed of ``seeds``, when given) and collect a table.

    ``base``: overrides applied to every point (a point's own value wins). ``seeds``: noise
    seeds; a point with ``simulation.seed`` keeps its own. ``executor``: where to run
    (default :func:`make_executor` with ``workers``; an executor passed in is not closed).
    ``jit``: ``auto`` (see :func:`run_batch`), ``on`` or ``off``. ``probe(results, status)``:
    a picklable function whose dict is added to each row. ``batch_size``: the most runs per
    work unit. ``progress(done, total, row)`` is called after each run; ``csv_path`` writes
    the table at the end.

    Before any run: every parameter name is checked (:func:`check_names`) and the first
    configuration is built and compiled; failures raise (:class:`DiagramError`,
    :class:`~.errors.SimulationError`). Afterwards a run's failure is a row with status
    ``diverged`` or ``error`` and the sweep goes on.
    """
    t_start = time.perf_counter()
    if jit not in ("auto", "on", "off"):
        raise DiagramError(Problem(_WHERE, f"jit must be auto, on or off, got {jit!r}"))
    path = str(Path(diagram))
    if not Path(path).is_file():
        raise DiagramError(Problem(_WHERE, f"diagram '{path}' not found"))
    base = dict(base or {})
    pts = [{**base, **dict(p)} for p in points] or [dict(base)]
    if seeds is not None:
        seeds = [int(s) for s in seeds]
        if not seeds:
            raise DiagramError(Problem(_WHERE, "seeds is empty"))
    params = list(dict.fromkeys(k for p in pts for k in p if k != SEED_KEY))
    check_names(path, [k for p in pts for k in p])
    # build and compile the first configuration here: a diagram that fails stops the sweep (the
    # compiled system stays in this process's cache for an inline executor)
    _compiled(path, {k: v for k, v in pts[0].items() if k != SEED_KEY}, "off" if jit == "auto" else jit)

    runs: OrderedDict[str, list] = OrderedDict()
    overrides_of: dict[str, dict] = {}
    for i, p in enumerate(pts):
        key = config_key(p)
        overrides_of.setdefault(key, {k: v for k, v in p.items() if k != SEED_KEY})
        own = p.get(SEED_KEY)
        for s in ([own] if own is not None or seeds is None else seeds):
            runs.setdefault(key, []).append((i, None if s is None else int(s)))
    ex = executor or make_executor(None, workers)
    total = sum(len(v) for v in runs.values())
    # slice big groups so that every worker gets work, keeping each slice compiled once
    target = max(1, 2 * ex.workers)
    per = max(1, min(batch_size, math.ceil(total / target)))
    batches = []
    for key, rs in runs.items():
        for j in range(0, len(rs), per):
            batches.append(Batch(path, overrides_of[key], tuple(rs[j:j + per]), jit, probe))
    rows_by_batch: dict[int, list] = {}
    done = 0
    try:
        for c in ex.map(run_batch, batches):
            if c.error is not None:
                msg = f"worker failed: {_first_line(c.error)}"
                rows = [_row(i, s, {}, "error", msg, 0.0, 0.0, None) for i, s in batches[c.index].runs]
            else:
                rows = c.result
            rows_by_batch[c.index] = rows
            for r in rows:
                done += 1
                if progress is not None:
                    progress(done, total, _public_row(r, pts))
    finally:
        if executor is None:
            ex.close()
    flat = [r for b in sorted(rows_by_batch) for r in rows_by_batch[b]]
    flat.sort(key=lambda r: (r["index"], -1 if r["seed"] is None else r["seed"]))
    values = list(dict.fromkeys(k for r in flat for k in r["values"]))
    table = [_public_row(r, pts) for r in flat]
    for r in table:  # every row has every column (None where a run has no value)
        for v in values:
            r.setdefault(v, None)
    out = SweepResult(path, table, params, values,
                      time.perf_counter() - t_start,
                      {"workers": ex.workers, "executor": type(ex).__name__, "batches": len(batches),
                       "configurations": len(runs), "runs": total})
    if csv_path is not None:
        out.write_csv(csv_path)
    return out


def _public_row(r: dict, pts: Sequence[Mapping]) -> dict:
    p = pts[r["index"]]
    row = {"index": r["index"], **{k: v for k, v in p.items() if k != SEED_KEY}, "seed": r["seed"]}
    row.update(r["values"])
    row.update({k: r[k] for k in ("status", "message", "wall_time_s", "compile_time_s", "diverged_at_s")})
    return row
