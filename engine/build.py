"""Validation and assembly: from a :class:`Diagram` to a checked :class:`System`.

Everything is checked before anything runs, and every problem is reported at once: unknown
block types (with a close match), parameters (unknown, missing, wrong type or shape), sample
times against the block's time domain, ports (unknown, unconnected, wired twice, size
mismatch), logged and metric signals, and algebraic loops, found on a port-level graph
whose edges are the connections and each block's direct-feedthrough pairs.
"""
from __future__ import annotations

import os
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from . import symbolic
from .block import REGISTRY, Block
from .diagram.reader import Diagram, SignalRef
from .errors import DiagramError, ParameterError, Problem, SourceLocation, did_you_mean
from .plugins import load_plugins
from .timebase import common_tick, tick_count

load_plugins()  # the bundled block types and those of installed plugins


@dataclass
class System:
    """A validated diagram: block instances, wiring and evaluation order.

    ``source[(block, input)] = (block, output)``; ``order`` lists every output port
    ``(block, port)`` so that each comes after the outputs it depends on at the same instant;
    ``feedthrough[block]`` holds the (input, output) pairs with direct feedthrough.
    """

    diagram: Diagram
    blocks: dict[str, Block]
    source: dict[tuple[str, str], tuple[str, str]]
    order: list[tuple[str, str]]
    feedthrough: dict[str, set[tuple[str, str]]]
    log: list[SignalRef] = field(default_factory=list)

    @cached_property
    def graph(self):
        """The port-level ``networkx.DiGraph``: nodes ``(block, "in"|"out", port)``, edges the
        connections and each block's feedthrough pairs (built on first use)."""
        return _port_graph(self.blocks, self.feedthrough, self.source).to_networkx()

    @property
    def symbolic(self) -> bool:
        return all(b.SYMBOLIC for b in self.blocks.values())

    def out_size(self, block: str, port: str) -> int:
        return self.blocks[block].port(port, inputs=False).size

    def is_discrete(self, name: str) -> bool:
        return self.blocks[name].sample_time is not None

    def unwired_inputs(self) -> dict[str, list[float]]:
        """``"block.port"`` -> the default values of every input left unwired (see ``Port.default``)."""
        return {str(SignalRef(n, p.name)): [float(v) for v in p.default] for n, b in self.blocks.items()
                for p in b.input_ports() if (n, p.name) not in self.source and p.default is not None}


MAX_PORT_SIZE = 10_000
MAX_STATE_SIZE = 1_000_000


def resolve_path(value: str, spec) -> str:
    """A relative path in a diagram is relative to the file that wrote it (not the cwd)."""
    path = Path(value).expanduser()
    if path.is_absolute():
        return str(path)
    loc = spec.param_locs.get("__file__") or spec.loc
    if loc is None or not loc.file or loc.file.startswith("--"):
        return str(path.resolve())
    return str((Path(loc.file).parent / path).resolve())


def instantiate(spec, problems: list) -> Block | None:
    """Build one block from its spec, appending located problems instead of raising."""
    cls = REGISTRY.get(spec.type)
    if cls is None:
        tip = did_you_mean(spec.type, list(REGISTRY) + ["diagram"])
        problems.append(Problem(spec.type_loc or spec.loc, f"unknown block type '{spec.type}'{tip}", spec.name))
        return None
    ok = True
    params = {}
    declared = {p.name: p for p in cls.PARAMS}
    for key in spec.params:
        if key not in declared:
            tip = did_you_mean(key, list(declared) + ["sample_time"],
                               f"; '{spec.type}' takes: {', '.join(declared) or 'no parameters'}")
            problems.append(Problem(spec.param_locs.get(key, spec.loc), f"unknown parameter '{key}'{tip}", spec.name))
            ok = False
    for p in cls.PARAMS:
        if p.name in spec.params:
            try:
                params[p.name] = p.coerce(spec.params[p.name])
                if p.kind == "path" and params[p.name] is not None:
                    params[p.name] = resolve_path(params[p.name], spec)
            except ParameterError as exc:
                problems.append(Problem(spec.param_locs.get(p.name, spec.loc), str(exc), spec.name))
                ok = False
        elif p.required:
            problems.append(Problem(spec.loc, f"missing required parameter '{p.name}' ({p.describe()}"
                                              f"{', ' + p.doc if p.doc else ''})", spec.name))
            ok = False
        else:
            params[p.name] = p.default_value()
    if cls.TIME_DOMAIN == "discrete" and spec.sample_time is None:
        problems.append(Problem(spec.loc, f"block type '{spec.type}' is discrete: give it a 'sample_time' (s)", spec.name))
        ok = False
    if cls.TIME_DOMAIN == "continuous" and spec.sample_time is not None:
        problems.append(Problem(spec.loc, f"block type '{spec.type}' is continuous: remove 'sample_time'", spec.name))
        ok = False
    if not ok:
        return None
    key = _block_key(cls, spec, params)
    cached = _BLOCKS.get(key) if key is not None else None
    if cached is not None:
        try:
            _BLOCKS.move_to_end(key)
        except KeyError:  # dropped by another thread meanwhile
            pass
        return cached
    try:
        block = cls(spec.name, params, spec.sample_time)
    except ParameterError as exc:
        loc = spec.param_locs.get(exc.param, spec.loc) if exc.param else spec.loc
        problems.append(Problem(loc, str(exc), spec.name))
        return None
    except DiagramError:
        raise
    except (ValueError, IndexError, OverflowError, MemoryError) as exc:  # parameters the block's setup cannot use
        problems.append(Problem(spec.loc, f"block type '{spec.type}' cannot be set up from these parameters "
                                          f"({type(exc).__name__}: {exc})", spec.name))
        return None
    sizes = [p.size for p in tuple(block.input_ports()) + tuple(block.output_ports())]
    if max(sizes + [0]) > MAX_PORT_SIZE or max(block.n_cstate, block.n_dstate, block.n_noise) > MAX_STATE_SIZE:
        problems.append(Problem(spec.loc, f"block is too large (port sizes up to {max(sizes + [0])}, "
                                          f"{block.n_cstate} continuous / {block.n_dstate} discrete states; limits "
                                          f"{MAX_PORT_SIZE} and {MAX_STATE_SIZE}): check its parameters", spec.name))
        return None
    if block.SYMBOLIC:
        restored = key is not None and symbolic.restore(block, key)
        try:  # outputs, update and derivatives built once, here, and shared by all their users
            symbolic.check(block)
        except symbolic.BlockEquationError as exc:
            loc = spec.param_locs.get(exc.param, spec.loc) if exc.param else spec.loc
            problems.append(Problem(loc, str(exc), spec.name))
            return None
        if key is not None and not restored:
            symbolic.persist(block, key)
    if not block.SYMBOLIC and block.n_cstate:
        problems.append(Problem(spec.loc, "plain-Python blocks cannot have continuous state", spec.name))
        return None
    if key is not None:
        _BLOCKS[key] = block
        while len(_BLOCKS) > BLOCK_CACHE_SIZE:
            try:
                _BLOCKS.popitem(last=False)
            except KeyError:
                break
    return block


#: symbolic blocks built (and checked) before, by type, name, sample time and parameter values:
#: a block is constant, so a diagram read again (a reproduce case, a sweep point, ``validate``
#: after ``run``) reuses the instance and its symbolic functions instead of rebuilding them
_BLOCKS: OrderedDict = OrderedDict()
BLOCK_CACHE_SIZE = 512


def clear_block_cache() -> None:
    """Forget the blocks built so far (the next build instantiates and checks every block)."""
    _BLOCKS.clear()


def _block_key(cls, spec, params: dict):
    """A hashable key of a symbolic block's identity and parameter values, or None (not cached:
    a plain-Python block, which holds run state, or a parameter value of an unknown kind)."""
    if not cls.SYMBOLIC:
        return None
    kinds = {p.name: p.kind for p in cls.PARAMS}
    try:
        frozen = []
        for name, value in params.items():
            item = _freeze(value)
            if kinds.get(name) == "path" and isinstance(value, str):
                try:  # a file the block reads: its content may change between builds
                    st = os.stat(value)
                    item = (item, st.st_mtime_ns, st.st_size)
                except OSError:
                    pass
            frozen.append((name, item))
    except TypeError:
        return None
    return (cls, spec.name, _freeze(spec.sample_time), tuple(frozen))


def _freeze(v):
    if v is None or isinstance(v, (bool, int, str)):
        return (type(v).__name__, v)
    if isinstance(v, float):
        return ("float", repr(v))  # -0.0 and 0.0 are different parameters
    if isinstance(v, np.ndarray):
        if v.dtype == object:
            raise TypeError
        return ("ndarray", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, (list, tuple)):
        return (type(v).__name__, tuple(_freeze(i) for i in v))
    if isinstance(v, dict):
        return ("dict", tuple((_freeze(k), _freeze(i)) for k, i in v.items()))
    raise TypeError(type(v).__name__)


def build_system(diagram: Diagram, part: bool = False) -> System:
    """Validate ``diagram`` completely and return the assembled :class:`System`.

    With ``part``, the diagram is a sub-diagram file checked on its own: no simulation section
    is needed, the inputs its ``inputs:`` section drives count as connected, and its
    ``inputs:``/``outputs:`` must name real ports. Raises :class:`DiagramError` with every
    problem found.
    """
    problems: list[Problem] = []
    if diagram.sim is None and not part:
        problems.append(Problem(SourceLocation(diagram.path, 1, 1),
                                "missing 'simulation' section with at least 'duration' (s)"))
    blocks: dict[str, Block] = {}
    specs = {s.name: s for s in diagram.blocks}
    for spec in diagram.blocks:
        b = instantiate(spec, problems)
        if b is not None:
            blocks[spec.name] = b

    def port_problem(ref: SignalRef, want_input: bool, what: str) -> str | None:
        if ref.block not in specs:
            return f"{what} '{ref}': no block '{ref.block}'" + did_you_mean(ref.block, list(specs))
        if ref.block not in blocks:
            return "skip"  # the block itself is invalid and already reported
        b = blocks[ref.block]
        ports = b.input_ports() if want_input else b.output_ports()
        names = [p.name for p in ports]
        if ref.port not in names:
            kind = "input" if want_input else "output"
            tip = did_you_mean(ref.port, names, f"; its {kind}s: {', '.join(names) or 'none'}")
            return f"{what} '{ref}': block '{ref.block}' has no {kind} port '{ref.port}'{tip}"
        if ref.index is not None:
            size = b.port(ref.port, inputs=want_input).size
            if ref.index >= size:
                return f"{what} '{ref}': index {ref.index} out of range for port of size {size}"
        return None

    source: dict[tuple[str, str], tuple[str, str]] = {}
    source_loc: dict[tuple[str, str], SourceLocation] = {}
    rejected: set[tuple[str, str]] = set()  # inputs whose connection was reported already
    for c in diagram.connections:
        bad = False
        for ref, is_in in ((c.src, False), (c.dst, True)):
            msg = port_problem(ref, is_in, "connection")
            if msg == "skip":
                bad = True
            elif msg:
                problems.append(Problem(c.loc, msg, ref.block if ref.block in specs else None))
                bad = True
        if bad:
            rejected.add((c.dst.block, c.dst.port))
            continue
        key = (c.dst.block, c.dst.port)
        if key in source:
            first = source_loc[key]
            problems.append(Problem(c.loc, f"input '{c.dst}' is wired twice (already driven by "
                                           f"'{source[key][0]}.{source[key][1]}' at {first})", c.dst.block))
            continue
        s_size = blocks[c.src.block].port(c.src.port, inputs=False).size
        d_size = blocks[c.dst.block].port(c.dst.port, inputs=True).size
        if s_size != d_size:
            problems.append(Problem(c.loc, f"size mismatch in '{c}': output has size {s_size}, input expects {d_size}",
                                    c.dst.block))
            rejected.add(key)
            continue
        su = blocks[c.src.block].port(c.src.port, inputs=False).unit
        du = blocks[c.dst.block].port(c.dst.port, inputs=True).unit
        if su and du and su != du:
            problems.append(Problem(c.loc, f"unit mismatch in '{c}': output is in {su}, input expects {du}", c.dst.block))
            rejected.add(key)
            continue
        source[key] = (c.src.block, c.src.port)
        source_loc[key] = c.loc

    # the exposed ports of sub-diagrams (and of this file, validated as a part) name real ports
    for alias, ref in diagram.output_aliases.items():
        msg = port_problem(ref, False, f"sub-diagram output '{alias}' ->")
        if msg and msg != "skip":
            problems.append(Problem(ref.loc, msg))
    exposed_in = set()
    if part:
        for port, refs in diagram.exposed_inputs.items():
            for ref in refs:
                msg = port_problem(ref, True, f"exposed input '{port}' ->")
                if msg and msg != "skip":
                    problems.append(Problem(ref.loc, msg))
                exposed_in.add((ref.block, ref.port))
        for port, ref in diagram.exposed_outputs.items():
            msg = port_problem(ref, False, f"exposed output '{port}' ->")
            if msg and msg != "skip":
                problems.append(Problem(ref.loc, msg))
    for name, b in blocks.items():
        for p in b.input_ports():
            if (name, p.name) not in source and (name, p.name) not in rejected and (name, p.name) not in exposed_in \
                    and p.default is None:
                problems.append(Problem(specs[name].loc, f"input '{name}.{p.name}' is not connected", name))

    log: list[SignalRef] = []
    if diagram.log is not None:
        for ref in diagram.log:
            msg = port_problem(ref, False, "log entry")
            if msg and msg != "skip":
                problems.append(Problem(ref.loc, msg))
            elif not msg:
                log.append(ref)
    for m in diagram.metrics:
        for ref in (m.signal, m.reference):
            if ref is None:
                continue
            msg = port_problem(ref, False, f"metric '{m.name}'")
            if msg and msg != "skip":
                problems.append(Problem(ref.loc or m.loc, msg))

    _check_timebase(diagram, blocks, problems)
    _check_metrics(diagram, blocks, problems)

    feedthrough: dict[str, set[tuple[str, str]]] = {}
    for name, b in blocks.items():
        declared = b.feedthrough()
        feedthrough[name] = symbolic.functions(b).feedthrough if declared is None else set(declared)

    graph = _port_graph(blocks, feedthrough, source)
    order = graph.output_order()
    if order is None:
        order = []
        for cycle in _some_cycles(graph.to_networkx()):
            text = " -> ".join(f"{n[0]}.{n[2]}" for n in cycle + [cycle[0]])
            first = cycle[0][0]
            problems.append(Problem(specs[first].loc,
                                    f"algebraic loop: {text}. Every block on it passes its input straight "
                                    f"to its output; break the loop with a block that has state "
                                    f"(e.g. a 'unit_delay', a discrete controller without feedthrough, or a plant).",
                                    first))
    if problems:
        raise DiagramError(problems)
    if diagram.log is None:
        log = [SignalRef(n, p.name) for n, b in blocks.items() for p in b.output_ports()]
    else:  # metrics need their signals logged
        have = {(r.block, r.port, r.index) for r in log}
        for m in diagram.metrics:
            for ref in (m.signal, m.reference):
                if ref is not None and (ref.block, ref.port, None) not in have:
                    log.append(SignalRef(ref.block, ref.port, None, ref.loc))
                    have.add((ref.block, ref.port, None))
    if diagram.sim is not None:
        _check_log_memory(diagram, blocks, log)
    return System(diagram, blocks, source, order, feedthrough, log)


def _physical_memory() -> int | None:
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


LOG_PEAK_FACTOR = 24  # peak memory of a run / its logged float64 samples: 19.2-20.1 measured (1M and 2M ticks of
# ch7_thermal_pi, CSV, NPZ and plots written), with a margin; tests/engine/test_bounded_input.py measures it (slow)


def _check_log_memory(diagram: Diagram, blocks: dict, log: list) -> None:
    """The peak memory of the whole run -- LOG_PEAK_FACTOR times its logged samples (float64),
    which are held, converted and plotted at the end -- must fit in half the machine's memory."""
    h = common_tick(blocks, diagram.sim)
    ticks = tick_count(diagram.sim.duration, h)
    width = sum(1 if r.index is not None else blocks[r.block].port(r.port, inputs=False).size for r in log)
    need, have = LOG_PEAK_FACTOR * 8.0 * ticks * max(width, 1), _physical_memory()
    if have and need > 0.5 * have:
        raise DiagramError(Problem(diagram.sim.loc, f"simulation: duration {diagram.sim.duration:g} s is {ticks:,} "
                                                    f"ticks of {h:g} s; logging {width} values per tick needs "
                                                    f"{8.0 * ticks * max(width, 1) / 2**30:,.1f} GiB of samples, at the peak "
                                                    f"{need / 2**30:,.1f} GiB, more than half of this machine's "
                                                    f"{have / 2**30:,.1f} GiB: shorten the run or log fewer signals"))


def _check_timebase(diagram: Diagram, blocks: dict, problems: list) -> None:
    """The sample times have a common base tick, and the run lasts at least one of them."""
    sim = diagram.sim
    if sim is None or len(blocks) != len(diagram.blocks):
        return  # no simulation section, or blocks that failed to build (reported already)
    try:
        h = common_tick(blocks, sim)
    except DiagramError as exc:
        problems.extend(exc.problems)
        return
    if sim.duration < h * (1 - 1e-9):
        problems.append(Problem(sim.loc, f"simulation: duration {sim.duration:g} s is shorter than the base tick "
                                         f"{h:g} s; the run would hold the sample at t = 0 only"))


def _check_metrics(diagram: Diagram, blocks: dict, problems: list) -> None:
    """Metric signal/reference sizes agree; a metric's sample time is a multiple of the base tick."""
    sim = diagram.sim

    def size(ref):
        if ref is None or ref.block not in blocks:
            return None
        port = blocks[ref.block].port(ref.port, inputs=False)
        if port is None:
            return None
        return 1 if ref.index is not None else port.size

    for m in diagram.metrics:
        s, r = size(m.signal), size(m.reference)
        if s is not None and r is not None and s != r and 1 not in (s, r):
            problems.append(Problem(m.loc, f"metric '{m.name}': signal '{m.signal}' has size {s} but reference "
                                           f"'{m.reference}' has size {r}"))
        if sim is None or m.sample_time is None:
            continue
        try:
            h = common_tick(blocks, sim)
        except DiagramError:
            continue  # reported where the base tick is computed
        n = m.sample_time / h
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            problems.append(Problem(m.loc, f"metric '{m.name}': sample_time {m.sample_time:g} s is not a multiple "
                                           f"of the base tick {h:g} s"))


class _PortGraph:
    """The port-level graph of a system without networkx (whose import costs more than a
    build): nodes and successors in insertion order, as ``networkx.DiGraph`` keeps them."""

    def __init__(self):
        self.succ: dict = {}

    def add_node(self, n):
        self.succ.setdefault(n, {})

    def add_edge(self, a, b):
        self.add_node(a)
        self.add_node(b)
        self.succ[a][b] = None

    def output_order(self) -> list | None:
        """The output ports ``(block, port)`` in the order of ``networkx.topological_sort`` (Kahn's
        algorithm by generations), or None if the graph has a cycle."""
        indeg = dict.fromkeys(self.succ, 0)
        for a, bs in self.succ.items():
            for b in bs:
                indeg[b] += 1
        zero = [n for n, d in indeg.items() if d == 0]
        left = {n: d for n, d in indeg.items() if d > 0}
        order = []
        while zero:
            generation, zero = zero, []
            for n in generation:
                if n[1] == "out":
                    order.append((n[0], n[2]))
                for c in self.succ[n]:
                    left[c] -= 1
                    if left[c] == 0:
                        zero.append(c)
                        del left[c]
        return None if left else order

    def to_networkx(self):
        import networkx as nx

        g = nx.DiGraph()
        g.add_nodes_from(self.succ)
        g.add_edges_from((a, b) for a, bs in self.succ.items() for b in bs)
        return g


def _port_graph(blocks: dict, feedthrough: dict, source: dict) -> _PortGraph:
    graph = _PortGraph()
    for name, b in blocks.items():
        for p in b.output_ports():
            graph.add_node((name, "out", p.name))
        for p in b.input_ports():
            graph.add_node((name, "in", p.name))
        for i, o in sorted(feedthrough[name]):  # sorted: the same order in every process (a set's is not)
            graph.add_edge((name, "in", i), (name, "out", o))
    for (db, dp), (sb, sp) in source.items():
        graph.add_edge((sb, "out", sp), (db, "in", dp))
    return graph


def _some_cycles(graph) -> list[list]:
    """One cycle per strongly connected component (of a ``networkx.DiGraph``) that contains a
    loop, simplest first."""
    import networkx as nx

    cycles = []
    for comp in nx.strongly_connected_components(graph):
        if len(comp) < 2:
            continue
        sub = graph.subgraph(comp)
        cyc = nx.find_cycle(sub)
        nodes = [e[0] for e in cyc]
        start = min(range(len(nodes)), key=lambda i: (nodes[i][1] != "out", nodes[i]))
        nodes = nodes[start:] + nodes[:start]
        cycles.append([n for n in nodes if n[1] == "out"] or nodes)
    return cycles


def check_initial_state(block: Block) -> None:
    """Raise ParameterError if the block's initial states do not have the declared sizes."""
    x0 = np.asarray(block.initial_cstate(), dtype=float).ravel()
    z0 = np.asarray(block.initial_dstate(), dtype=float).ravel()
    if x0.size != block.n_cstate:
        raise ParameterError(f"initial continuous state has {x0.size} elements, expected {block.n_cstate}")
    if z0.size != block.n_dstate:
        raise ParameterError(f"initial discrete state has {z0.size} elements, expected {block.n_dstate}")
