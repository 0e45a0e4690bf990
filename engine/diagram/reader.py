"""The diagram model (frozen dataclasses) and its YAML reader.

A diagram file::

    name: ch7_thermal_pi
    description: free text
    parameters: {mass: 5.0}            # diagram parameters, used as "$mass"; --set parameters.mass=10
    simulation: {duration: 16000, dt: 8, solver: rk4, max_step: 0.001, seed: 0,
                 divergence_bound: 1.0e+12, jit: auto}
    blocks:
      plant: {type: armax, sample_time: 8, a: [1, -0.45181, -0.47546], ...}
      inner: {type: diagram, file: servo.yaml, set: {ctrl.kp: 2.0}}
    connections:
      - ctrl.u -> plant.u
    inputs:  {r: [ctrl.r]}          # only in a file used as a sub-diagram
    outputs: {y: plant.y}
    log: [plant.y, ctrl.u]           # default: every output port
    metrics:
      - {name: rmse, kind: rmse, signal: plant.y, reference: sp.y, windows: [[0, 800]], unit: s}

Reading resolves sub-diagrams (blocks of type ``diagram``) by flattening them: an inner block
``ctrl`` of sub-diagram block ``servo`` becomes ``servo/ctrl``. Every entity keeps the
:class:`SourceLocation` it came from so that later checks can point at the right line.
"""
from __future__ import annotations

import hashlib
import math
import re
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from ..errors import DiagramError, Problem, SourceLocation, did_you_mean
from ..metrics import METRIC_PARAMS
from ..metrics import read_params as read_metric_params
from ..plain import to_plain
from ..timebase import time_range_problem
from . import grammar
from .grammar import BLOCK_RESERVED, METRIC_KINDS, SOLVERS, check_keys, diagram_grammar, known_keys
from .yamlsrc import MarkedDict, MarkedList, load_marked, load_value

# the keys of the sections, as the grammar declares them (engine/diagram/grammar.py)
SIM_KEYS = known_keys(grammar.SIMULATION)
SUBDIAGRAM_KEYS = known_keys(grammar.SUBDIAGRAM)
METRIC_KEYS = known_keys(grammar.METRIC)
RESERVED_BLOCK_NAMES = ("simulation", "parameters")
_REF_RE = re.compile(r"^\$([A-Za-z_]\w*)$")
__all__ = ["BLOCK_RESERVED", "METRIC_KINDS", "SOLVERS", "SIM_KEYS", "Diagram", "BlockSpec", "Connection",
           "MetricSpec", "SimSpec", "SignalRef", "load_diagram", "read_diagram", "parse_overrides",
           "parse_signal", "split_assignment"]

# block.port, block.port[i], or block."any port name" (an FMU's own variable names: consumerFeed.p, f[0])
_SIGNAL_RE = re.compile(r'^\s*([A-Za-z_][\w/]*)\.(?:([A-Za-z_]\w*)|"([^"]+)")\s*(?:\[\s*(\d+)\s*\])?\s*$')
_NAME_RE = re.compile(r"^[A-Za-z_]\w*$")
_FLAT_NAME_RE = re.compile(r"^[A-Za-z_]\w*(?:/[A-Za-z_]\w*)*$")  # names in a flattened (resolved) file


@dataclass(frozen=True)
class SignalRef:
    """``block.port`` or ``block.port[i]`` (0-based element); a port name that is not an
    identifier (an FMU variable such as ``consumerFeed.p`` or ``f[0]``) is written quoted,
    ``block."consumerFeed.p"``, in diagrams, messages and result columns."""

    block: str
    port: str
    index: int | None = None
    loc: SourceLocation | None = field(default=None, compare=False)

    def __str__(self) -> str:
        port = self.port if _NAME_RE.match(self.port) else f'"{self.port}"'
        return f"{self.block}.{port}" + ("" if self.index is None else f"[{self.index}]")


@dataclass(frozen=True)
class BlockSpec:
    name: str
    type: str
    params: dict
    sample_time: float | None
    loc: SourceLocation
    param_locs: dict = field(default_factory=dict, compare=False)
    type_loc: SourceLocation | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Connection:
    src: SignalRef
    dst: SignalRef
    loc: SourceLocation

    def __str__(self) -> str:
        return f"{self.src} -> {self.dst}"


@dataclass(frozen=True)
class MetricSpec:
    name: str
    kind: str
    signal: SignalRef
    reference: SignalRef | None
    windows: tuple  # ((start, stop), ...) half-open, in `unit`
    unit: str  # "s" or "samples"
    sample_time: float | None
    loc: SourceLocation
    params: tuple = ()  # ((key, value), ...): the kind's extra keys (engine/metrics.py METRIC_PARAMS)


@dataclass(frozen=True)
class SimSpec:
    duration: float
    dt: float | None = None
    solver: str = "rk4"
    max_step: float | None = None
    seed: int = 0
    divergence_bound: float = 1e12
    jit: str = "auto"  # auto | on | off
    chunk: int = 0  # ticks per compiled call; 0 = automatic
    loc: SourceLocation | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Diagram:
    """A flattened, located diagram ready for validation and compilation."""

    path: str
    name: str
    description: str
    sim: SimSpec | None
    blocks: tuple[BlockSpec, ...]
    connections: tuple[Connection, ...]
    log: tuple[SignalRef, ...] | None
    metrics: tuple[MetricSpec, ...]
    exposed_inputs: dict = field(default_factory=dict)
    exposed_outputs: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)  # 'analysis', 'reproduce' sections, passed through
    parameters: dict = field(default_factory=dict)  # diagram parameters, referenced as "$name"
    # "sub.port" of every sub-diagram's exposed output -> the inner SignalRef "sub/block.port"
    # (located in the sub-diagram's file)
    output_aliases: dict = field(default_factory=dict)

    def block(self, name: str) -> BlockSpec:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)


def parse_signal(text: Any, loc: SourceLocation, problems: list, what: str = "signal",
                 element: bool = True) -> SignalRef | None:
    """``block.port`` (or ``block.port[i]`` where ``element``) as a :class:`SignalRef`; None and a
    problem if malformed."""
    forms = ("'block.port', 'block.port[i]' or 'block.\"port name\"'" if element
             else "'block.port' or 'block.\"port name\"' (whole ports)")
    if not isinstance(text, str):
        problems.append(Problem(loc, f"{what} must be a string {forms}, got {text!r}"))
        return None
    m = _SIGNAL_RE.match(text)
    if not m:
        problems.append(Problem(loc, f"{what} '{text}' is not of the form {forms}"))
        return None
    return SignalRef(m.group(1), m.group(2) or m.group(3), None if m.group(4) is None else int(m.group(4)), loc)


def _unknown_key(key: str, allowed, loc: SourceLocation, where: str) -> Problem:
    return Problem(loc, f"unknown key '{key}' in {where}" + did_you_mean(key, allowed, f"; allowed: {', '.join(allowed)}"))


def _number(value, loc, problems, what, positive=False, allow_none=False, seconds=False):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        problems.append(Problem(loc, f"{what} must be a number, got {value!r}"))
        return None
    if not math.isfinite(value):
        problems.append(Problem(loc, f"{what} must be a finite number, got {value!r}"))
        return None
    if positive and not value > 0:
        problems.append(Problem(loc, f"{what} must be > 0, got {value!r}"))
        return None
    if seconds and (msg := time_range_problem(value, what)):  # a time [s]: bounded before any use
        problems.append(Problem(loc, msg))
        return None
    return float(value)


def _read_sim(raw, problems) -> SimSpec | None:
    if raw is None:
        return None
    if not isinstance(raw, MarkedDict):
        problems.append(Problem(getattr(raw, "loc", None), "'simulation' must be a mapping"))
        return None
    if "duration" not in raw:
        problems.append(Problem(raw.loc, "simulation: missing 'duration' (simulated time in s)"))
        duration = None
    else:
        duration = _number(raw["duration"], raw.value_loc("duration"), problems, "simulation.duration", positive=True, seconds=True)
    dt = _number(raw.get("dt"), raw.value_loc("dt"), problems, "simulation.dt", positive=True, allow_none=True, seconds=True)
    max_step = _number(raw.get("max_step"), raw.value_loc("max_step"), problems,
                       "simulation.max_step", positive=True, allow_none=True, seconds=True)
    bound = _number(raw.get("divergence_bound", 1e12), raw.value_loc("divergence_bound"), problems,
                    "simulation.divergence_bound", positive=True)
    solver = raw.get("solver", "rk4")
    if solver not in SOLVERS:
        problems.append(Problem(raw.value_loc("solver"), f"simulation.solver must be one of {', '.join(SOLVERS)}, got {solver!r}"))
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(Problem(raw.value_loc("seed"), f"simulation.seed must be a non-negative integer, got {seed!r}"))
        seed = 0
    jit = raw.get("jit", "auto")
    jit = {True: "on", False: "off"}.get(jit, jit)
    if jit not in ("auto", "on", "off"):
        problems.append(Problem(raw.value_loc("jit"), f"simulation.jit must be auto, on or off, got {jit!r}"))
    chunk = raw.get("chunk", 0)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 0:
        problems.append(Problem(raw.value_loc("chunk"), f"simulation.chunk must be a non-negative integer, got {chunk!r}"))
        chunk = 0
    if duration is None:
        return None
    return SimSpec(duration, dt, solver, max_step, seed, bound or 1e12, jit, chunk, raw.loc)


def _parse_connection(item, loc, problems) -> list[Connection]:
    """``'a.y -> b.u'``, ``'a.y -> b.u, c.u'`` or ``{from: a.y, to: [b.u, c.u]}``."""
    if isinstance(item, str):
        if "->" not in item:
            problems.append(Problem(loc, f"connection '{item}' must read 'src.port -> dst.port'"))
            return []
        src_text, dst_text = item.split("->", 1)
        dsts = re.split(r',(?=(?:[^"]*"[^"]*")*[^"]*$)', dst_text)  # commas outside quoted port names
    elif isinstance(item, MarkedDict) and set(item) <= {"from", "to"} and "from" in item and "to" in item:
        src_text = item["from"]
        dsts = item["to"] if isinstance(item["to"], list) else [item["to"]]
    else:
        problems.append(Problem(loc, "a connection is 'src.port -> dst.port' or {from: src.port, to: [dst.port, ...]}"))
        return []
    src = parse_signal(src_text.strip() if isinstance(src_text, str) else src_text, loc, problems, "connection source",
                       element=False)
    out = []
    for d in dsts:
        dst = parse_signal(d.strip() if isinstance(d, str) else d, loc, problems, "connection destination",
                           element=False)
        if src is not None and dst is not None:
            if src.index is not None or dst.index is not None:
                problems.append(Problem(loc, f"connections join whole ports; use a 'selector' or 'demux' block instead of '[i]' in '{src} -> {dst}'"))
                continue
            out.append(Connection(src, dst, loc))
    return out


def _coerce_override(text: str) -> Any:
    try:
        value = load_value(text)
    except (yaml.YAMLError, DiagramError):
        return text
    return to_plain(value)


def split_assignment(text: str, what: str = "--set expects block.param=value",
                     loc: SourceLocation | None = None) -> tuple[str, str]:
    """``"block.param=rest"`` -> ("block.param", "rest"); DiagramError saying ``what`` otherwise."""
    key, eq, rest = text.partition("=")
    key = key.strip()
    if not eq or "." not in key:
        raise DiagramError(Problem(loc, f"{what}, got '{text}'"))
    return key, rest


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """Turn CLI ``--set block.param=value`` strings into ``{"block.param": value}`` (values as YAML)."""
    out = {}
    for item in items:
        key, value = split_assignment(item)
        out[key] = _coerce_override(value)
    return out


def read_diagram(path: str | Path, overrides: dict[str, Any] | None = None,
                 source: str = "--set") -> tuple[Diagram | None, list[Problem]]:
    """Read, locate and flatten the diagram at ``path``: the diagram (None when it could not be
    read at all) and every problem the reader found, without raising. A diagram returned with
    problems is only good for further checks (e.g. of its blocks' parameters), not for a run.
    ``overrides`` and ``source`` as in :func:`load_diagram`."""
    problems: list[Problem] = []
    diagram = _read_top(Path(path), problems)
    if diagram is not None and overrides:
        diagram = _apply_overrides(diagram, overrides, problems, source)
    if diagram is not None:
        overridden = {k.split(".", 1)[1] for k in (overrides or {}) if k.startswith("parameters.")}
        diagram = _resolve_parameters(diagram, problems, overridden, source)
    return diagram, problems


def load_diagram(path: str | Path, overrides: dict[str, Any] | None = None, source: str = "--set") -> Diagram:
    """Read, locate and flatten the diagram at ``path``; raise :class:`DiagramError` listing every
    problem the reader finds (the file's structure, keys of every section, signals, overrides,
    diagram parameters; block types and parameters are the build's:
    :func:`coordsim.engine.validate.load` reports both at once).

    ``overrides`` maps ``"block.param"`` (or ``"simulation.key"``) to a value; inner blocks of
    sub-diagrams are addressed as ``"sub/inner.param"``. ``source`` names where the overrides
    came from in messages (``--set``, a sweep point, ...), or is the :class:`SourceLocation` of
    the mapping that holds them in a file (a reproduce case's ``set``).
    """
    diagram, problems = read_diagram(path, overrides, source)
    if problems:
        raise DiagramError(problems)
    assert diagram is not None
    return diagram


def _apply_overrides(d: Diagram, overrides: dict, problems: list, source: str = "--set") -> Diagram:
    blocks = {b.name: b for b in d.blocks}
    sim = d.sim
    cli = source if isinstance(source, SourceLocation) else SourceLocation(source)
    parameters = dict(d.parameters)
    for key, value in overrides.items():
        bname, _, pname = key.rpartition(".")
        if bname == "parameters":
            if pname not in parameters:
                problems.append(Problem(cli, f"{key}: the diagram has no parameter '{pname}'"
                                        + did_you_mean(pname, parameters,
                                                       f"; its parameters: {', '.join(parameters) or 'none'}")))
                continue
            parameters[pname] = value
            continue
        if bname == "simulation":
            if pname not in SIM_KEYS:
                problems.append(_unknown_key(pname, SIM_KEYS, cli, "simulation"))
                continue
            fake = MarkedDict({pname: value})
            fake.loc, fake.key_locs, fake.value_locs = cli, {}, {}
            base = {k: getattr(sim, k) for k in SIM_KEYS} if sim else {}
            base = {k: v for k, v in base.items() if v is not None}
            base[pname] = {"on": True, "off": False}.get(value, value) if pname == "jit" else value
            merged = MarkedDict(base)  # problems of the file's keys stay located in the file
            merged.loc = sim.loc if sim is not None and sim.loc is not None else cli
            merged.key_locs, merged.value_locs = {pname: cli}, {pname: cli}
            new = _read_sim(merged, problems)
            sim = new or sim
            continue
        if bname not in blocks:
            problems.append(Problem(cli, f"{key}: no block '{bname}'" + did_you_mean(bname, blocks)))
            continue
        b = blocks[bname]
        if pname == "sample_time":
            ts = _number(value, cli, problems, key, positive=True, seconds=True)
            blocks[bname] = replace(b, sample_time=ts)
        else:
            params = dict(b.params)
            params[pname] = value
            locs = dict(b.param_locs)
            locs[pname] = cli
            blocks[bname] = replace(b, params=params, param_locs=locs)
    return replace(d, blocks=tuple(blocks[b.name] for b in d.blocks), sim=sim, parameters=parameters)


def _resolve_value(value, params: dict, loc, problems: list, block: str | None):
    if isinstance(value, str):
        m = _REF_RE.match(value)
        if not m:
            return value
        name = m.group(1)
        if name not in params:
            problems.append(Problem(loc, f"'{value}' refers to no diagram parameter" + did_you_mean(
                name, params, f"; declared: {', '.join(params) or 'none'}", form="'${}'"), block))
            return value
        return params[name]
    if isinstance(value, list):
        return [_resolve_value(v, params, loc, problems, block) for v in value]
    if isinstance(value, dict):
        return {k: _resolve_value(v, params, loc, problems, block) for k, v in value.items()}
    return value


def _resolve_parameters(d: Diagram, problems: list, overridden=(), source: str = "--set") -> Diagram:
    """Replace every "$name" in block parameters by the diagram parameter's value. A parameter
    whose value was overridden (``overridden``) is located at its override in later messages."""
    blocks = []
    for b in d.blocks:
        params = {k: _resolve_value(v, d.parameters, b.param_locs.get(k, b.loc), problems, b.name)
                  for k, v in b.params.items()}
        locs = dict(b.param_locs)
        for k, v in b.params.items():
            m = _REF_RE.match(v) if isinstance(v, str) else None
            if m and m.group(1) in overridden:
                locs[k] = SourceLocation(f"{source} parameters.{m.group(1)} (used by {b.name}.{k})")
        blocks.append(replace(b, params=params, param_locs=locs) if params != b.params else b)
    return replace(d, blocks=tuple(blocks))


# A file read without problems is kept per process and reused while none of the files its read
# opened (it and its sub-diagrams) changed (their bytes): reproduce and report read one diagram per case and
# check, with the case's overrides applied to a copy (Diagram and BlockSpec are frozen).
_READ_CACHE: dict = {}
_READ_FILES = threading.local()  # .files: the files the current top-level read opened


def _stamps(files) -> tuple:
    """(file, size, digest of its bytes) per file: reading is cheap beside parsing, and unlike
    the modification time it sees a rewrite within the clock's resolution."""
    return tuple((f, len(b), hashlib.blake2b(b, digest_size=16).digest()) for f, b in
                 ((f, Path(f).read_bytes()) for f in files))


def _read_top(path: Path, problems: list) -> Diagram | None:
    """:func:`_read` of a top-level file, from the per-process cache when it is still valid."""
    try:
        # the spelling too: the Diagram (its path, every location) keeps the one it was read by
        key = (str(path), str(path.resolve()), tuple(grammar.sections()))
        hit = _READ_CACHE.get(key)
        if hit is not None and _stamps(f for f, _, _ in hit[0]) == hit[0]:
            return hit[1]
    except OSError:
        key = None  # no such file: _read says so
    outer = getattr(_READ_FILES, "files", None)
    _READ_FILES.files = files = []
    try:
        n = len(problems)
        diagram = _read(path, problems, stack=())
    finally:
        _READ_FILES.files = outer
    if key is not None and diagram is not None and len(problems) == n:
        try:
            _READ_CACHE[key] = (_stamps(dict.fromkeys(files)), diagram)
        except OSError:
            pass
    return diagram


def _read(path: Path, problems: list, stack: tuple) -> Diagram | None:
    fname = str(path)
    if getattr(_READ_FILES, "files", None) is not None:
        _READ_FILES.files.append(str(path.resolve()))
    try:
        raw = load_marked(path)
    except DiagramError as exc:
        problems.extend(exc.problems)
        return None
    if not isinstance(raw, MarkedDict):
        problems.append(Problem(SourceLocation(fname, 1, 1), "a diagram file must be a YAML mapping with 'blocks' and 'connections'"))
        return None
    grammar_ = diagram_grammar()
    if raw and not any(isinstance(k, str) and k in grammar_.keys for k in raw):  # quote nothing of a foreign file
        problems.append(Problem(SourceLocation(fname, 1, 1), f"not a diagram: none of its {len(raw):,} top-level keys is a "
                                                             f"diagram section ({', '.join(grammar_.keys)})"))
        return None
    check_keys(raw, grammar_, problems)  # every section's keys, by the grammar
    sim = _read_sim(raw.get("simulation"), problems)
    parameters = {}
    if "parameters" in raw:
        if not isinstance(raw["parameters"], MarkedDict):
            problems.append(Problem(raw.value_loc("parameters"), "'parameters' must map names to values"))
        else:
            for pname, value in raw["parameters"].items():
                if not isinstance(pname, str) or not _NAME_RE.match(pname):
                    problems.append(Problem(raw["parameters"].loc_of(pname), f"parameter name {pname!r} must be an identifier"))
                    continue
                parameters[pname] = value

    blocks: list[BlockSpec] = []
    connections: list[Connection] = []
    # sub-diagram name -> (Diagram, BlockSpec-like location)
    subs: dict[str, tuple[Diagram, SourceLocation]] = {}
    raw_blocks = raw.get("blocks")
    if not isinstance(raw_blocks, MarkedDict) or not raw_blocks:
        problems.append(Problem(raw.value_loc("blocks") if "blocks" in raw else raw.loc,
                                "'blocks' must be a non-empty mapping of block name -> {type: ..., parameters}"))
        raw_blocks = MarkedDict()
        raw_blocks.loc, raw_blocks.key_locs, raw_blocks.value_locs = raw.loc, {}, {}
    marker = raw.get("coordsim")
    flattened = isinstance(marker, dict) and marker.get("flattened") is True
    name_re = _FLAT_NAME_RE if flattened else _NAME_RE
    for bname, body in raw_blocks.items():
        bloc = raw_blocks.loc_of(bname)
        if not isinstance(bname, str) or not name_re.match(bname):
            problems.append(Problem(bloc, f"block name {bname!r} must be an identifier (letters, digits, _)"))
            continue
        if bname in RESERVED_BLOCK_NAMES:
            problems.append(Problem(bloc, f"'{bname}' is reserved (it addresses --set {bname}.KEY); rename the block"))
            continue
        if not isinstance(body, MarkedDict):
            problems.append(Problem(bloc, "a block is a mapping with at least 'type'", bname))
            continue
        if "type" not in body:
            problems.append(Problem(body.loc, "missing 'type'", bname))
            continue
        btype = body["type"]
        if btype == "diagram":
            sub = _read_subdiagram(path, bname, body, problems, stack)
            if sub is not None:
                subs[bname] = (sub, body.loc)
            continue
        ts = None
        if "sample_time" in body:
            ts = _number(body["sample_time"], body.value_loc("sample_time"), problems,
                         f"block '{bname}': sample_time", positive=True, seconds=True)
        params = {k: v for k, v in body.items() if k not in BLOCK_RESERVED}
        blocks.append(BlockSpec(bname, str(btype), params, ts, body.loc,
                                {k: body.loc_of(k) for k in params}, body.value_loc("type")))

    raw_conns = raw.get("connections", MarkedList())
    if not isinstance(raw_conns, MarkedList):
        problems.append(Problem(raw.value_loc("connections"), "'connections' must be a list"))
        raw_conns = MarkedList()
        raw_conns.loc, raw_conns.item_locs = raw.loc, []
    for item, loc in zip(raw_conns, getattr(raw_conns, "item_locs", [])):
        connections.extend(_parse_connection(item, loc, problems))

    exposed_in, exposed_out = _read_exposed(raw, problems)

    # Flatten sub-diagrams: prefix inner names, rewire connections through exposed ports.
    for sname, (sub, sloc) in subs.items():
        taken = {b.name: b.loc for b in blocks}
        for b in sub.blocks:
            name = f"{sname}/{b.name}"
            if name in taken:  # only a flattened file can name a block this way
                problems.append(Problem(taken[name], f"block '{name}' is also the inner block '{b.name}' of "
                                                     f"sub-diagram '{sname}'", name))
                continue
            blocks.append(replace(b, name=name))
        for c in sub.connections:
            connections.append(Connection(replace(c.src, block=f"{sname}/{c.src.block}"),
                                          replace(c.dst, block=f"{sname}/{c.dst.block}"), c.loc))
    flat: list[Connection] = []
    for c in connections:
        srcs = [c.src]
        if c.src.block in subs:
            sub = subs[c.src.block][0]
            inner = sub.exposed_outputs.get(c.src.port)
            if inner is None:
                problems.append(Problem(c.loc, f"sub-diagram '{c.src.block}' exposes no output '{c.src.port}' "
                                               f"(it has: {', '.join(sub.exposed_outputs) or 'none'})"))
                continue
            srcs = [replace(inner, block=f"{c.src.block}/{inner.block}", loc=c.loc)]
        dsts = [c.dst]
        if c.dst.block in subs:
            sub = subs[c.dst.block][0]
            inner = sub.exposed_inputs.get(c.dst.port)
            if inner is None:
                problems.append(Problem(c.loc, f"sub-diagram '{c.dst.block}' exposes no input '{c.dst.port}' "
                                               f"(it has: {', '.join(sub.exposed_inputs) or 'none'})"))
                continue
            dsts = [replace(r, block=f"{c.dst.block}/{r.block}", loc=c.loc) for r in inner]
        flat.extend(Connection(s, d, c.loc) for s in srcs for d in dsts)

    def resolve_out(ref: SignalRef) -> SignalRef:
        if ref.block in subs:
            exposed = subs[ref.block][0].exposed_outputs
            inner = exposed.get(ref.port)
            if inner is not None:
                index = ref.index
                if inner.index is not None:  # the sub-diagram exposes one element: a signal of size 1
                    if ref.index not in (None, 0):
                        problems.append(Problem(ref.loc, f"'{ref}': sub-diagram output '{ref.block}.{ref.port}' is "
                                                         f"the single element '{inner}'; only [0] exists"))
                    index = inner.index
                return replace(inner, block=f"{ref.block}/{inner.block}", index=index, loc=ref.loc)
            problems.append(Problem(ref.loc, f"'{ref}': sub-diagram '{ref.block}' exposes no output '{ref.port}' "
                                             f"(it has: {', '.join(exposed) or 'none'}; inner signals are "
                                             f"'{ref.block}/<block>.<port>')"))
        return ref

    log = None
    if "log" in raw:
        raw_log = raw["log"]
        if not isinstance(raw_log, MarkedList):
            problems.append(Problem(raw.value_loc("log"), "'log' must be a list of 'block.port'"))
        else:
            refs = [parse_signal(s, loc, problems, "log entry") for s, loc in zip(raw_log, raw_log.item_locs)]
            log = tuple(resolve_out(r) for r in refs if r is not None)

    metrics = []
    raw_metrics = raw.get("metrics", [])
    if not isinstance(raw_metrics, list):
        problems.append(Problem(raw.value_loc("metrics"), "'metrics' must be a list"))
        raw_metrics = []
    first_at: dict[str, SourceLocation] = {}
    for m in raw_metrics:
        spec = _read_metric(m, problems)
        if spec is not None and spec.name in first_at:
            problems.append(Problem(spec.loc, f"metric name '{spec.name}' is used twice (first at "
                                              f"{first_at[spec.name]}); each metric needs its own name"))
            continue
        if spec is not None:
            first_at[spec.name] = spec.loc
            metrics.append(replace(spec, signal=resolve_out(spec.signal),
                                   reference=resolve_out(spec.reference) if spec.reference else None))

    # Exposed ports of this file, if it is itself used as a sub-diagram.
    inner_subs_in = {}
    for port, refs in exposed_in.items():
        resolved = []
        for r in refs:
            if r.block in subs:
                inner = subs[r.block][0].exposed_inputs.get(r.port)
                if inner is None:
                    problems.append(Problem(r.loc, f"sub-diagram '{r.block}' exposes no input '{r.port}'"))
                    continue
                resolved.extend(replace(x, block=f"{r.block}/{x.block}", loc=r.loc) for x in inner)
            else:
                resolved.append(r)
        inner_subs_in[port] = tuple(resolved)
    exposed_out = {k: resolve_out(v) for k, v in exposed_out.items()}

    extras = {k: raw[k] for k in grammar.sections() if k in raw}  # every registered section
    name = raw.get("name", path.stem)
    aliases = {}
    for sub_name, (sub, *_) in subs.items():
        aliases.update({f"{sub_name}/{k}": replace(v, block=f"{sub_name}/{v.block}")
                        for k, v in sub.output_aliases.items()})
        aliases.update({f"{sub_name}.{port}": replace(inner, block=f"{sub_name}/{inner.block}")
                        for port, inner in sub.exposed_outputs.items()})
    return Diagram(fname, str(name), str(raw.get("description", "")), sim, tuple(blocks), tuple(flat),
                   log, tuple(metrics), inner_subs_in, exposed_out, extras, parameters, aliases)


def _read_exposed(raw: MarkedDict, problems: list):
    exposed_in: dict[str, tuple[SignalRef, ...]] = {}
    exposed_out: dict[str, SignalRef] = {}
    for section, target in (("inputs", exposed_in), ("outputs", exposed_out)):
        if section not in raw:
            continue
        body = raw[section]
        if not isinstance(body, MarkedDict):
            problems.append(Problem(raw.value_loc(section), f"'{section}' must map exposed port names to inner ports"))
            continue
        for port, refs in body.items():
            loc = body.loc_of(port)
            if section == "inputs":
                items = refs if isinstance(refs, list) else [refs]
                parsed = [parse_signal(r, loc, problems, "exposed input target") for r in items]
                target[port] = tuple(p for p in parsed if p is not None)
            else:
                ref = parse_signal(refs, loc, problems, "exposed output source")
                if ref is not None:
                    target[port] = ref
    return exposed_in, exposed_out


def _read_subdiagram(path: Path, bname: str, body: MarkedDict, problems: list, stack: tuple) -> Diagram | None:
    if "file" not in body or not isinstance(body["file"], str):
        problems.append(Problem(body.loc, "a block of type 'diagram' needs 'file: path/to/sub.yaml'", bname))
        return None
    sub_path = (path.parent / body["file"]).resolve()
    if not sub_path.is_file():
        problems.append(Problem(body.value_loc("file"), f"sub-diagram file '{body['file']}' not found (looked for {sub_path})", bname))
        return None
    if sub_path in stack or sub_path == path.resolve():
        problems.append(Problem(body.value_loc("file"), f"sub-diagram '{body['file']}' includes itself", bname))
        return None
    sub = _read(sub_path, problems, stack + (path.resolve(),))
    if sub is None:
        return None
    overrides = body.get("set", {})
    if overrides:
        if not isinstance(overrides, MarkedDict):
            problems.append(Problem(body.value_loc("set"), "'set' must map 'inner_block.param' to values", bname))
        else:
            blocks = {b.name: b for b in sub.blocks}
            sub_params = dict(sub.parameters)
            for key, value in overrides.items():
                inner, _, pname = str(key).rpartition(".")
                if inner == "parameters":
                    if pname not in sub_params:
                        problems.append(Problem(overrides.loc_of(key), f"'set': sub-diagram has no parameter '{pname}'", bname))
                    sub_params[pname] = value
                    continue
                if inner not in blocks:
                    problems.append(Problem(overrides.loc_of(key), f"'set': sub-diagram has no block '{inner}'", bname))
                    continue
                b = blocks[inner]
                if pname == "sample_time":
                    blocks[inner] = replace(b, sample_time=_number(value, overrides.loc_of(key), problems, "sample_time", positive=True, seconds=True))
                else:
                    blocks[inner] = replace(b, params={**b.params, pname: value},
                                            param_locs={**b.param_locs, pname: overrides.loc_of(key)})
            sub = replace(sub, blocks=tuple(blocks[b.name] for b in sub.blocks), parameters=sub_params)
    return _resolve_parameters(sub, problems)


def _read_metric(m, problems) -> MetricSpec | None:
    if not isinstance(m, MarkedDict):
        problems.append(Problem(getattr(m, "loc", None), "a metric is a mapping {name, kind, signal, ...}"))
        return None
    name = m.get("name")
    if not isinstance(name, str):
        problems.append(Problem(m.loc, "metric needs a 'name'"))
        return None
    kind = m.get("kind", "rmse")
    if kind not in METRIC_KINDS:
        problems.append(Problem(m.value_loc("kind"), f"metric '{name}': kind must be one of {', '.join(METRIC_KINDS)}, got {kind!r}"))
        return None
    if "signal" not in m:
        problems.append(Problem(m.loc, f"metric '{name}': missing 'signal'"))
        return None
    signal = parse_signal(m["signal"], m.value_loc("signal"), problems)
    reference = parse_signal(m["reference"], m.value_loc("reference"), problems, "reference") if "reference" in m else None
    unit = m.get("unit", "s")
    if unit not in ("s", "samples"):
        problems.append(Problem(m.value_loc("unit"), f"metric '{name}': unit must be 's' or 'samples', got {unit!r}"))
    windows = m.get("windows")
    parsed = []
    if windows is None:
        parsed = [(None, None)]
    elif not isinstance(windows, list) or not all(
        isinstance(w, list) and len(w) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in w)
        for w in windows
    ):
        problems.append(Problem(m.value_loc("windows"), f"metric '{name}': windows must be a list of [start, stop] pairs"))
    else:
        for w in windows:
            if w[1] <= w[0]:
                problems.append(Problem(m.value_loc("windows"), f"metric '{name}': window {list(w)} must have stop > start"))
            parsed.append((float(w[0]), float(w[1])))
    ts = m.get("sample_time")
    if ts is not None:
        ts = _number(ts, m.value_loc("sample_time"), problems, f"metric '{name}': sample_time", positive=True, seconds=True)
    params, bad = read_metric_params(kind, {k: m[k] for k in METRIC_PARAMS if k in m})
    for key, message in bad:
        problems.append(Problem(m.value_loc(key), f"metric '{name}': {message}"))
    if signal is None:
        return None
    return MetricSpec(name, kind, signal, reference, tuple(parsed), unit, ts, m.loc, tuple(sorted(params.items())))
