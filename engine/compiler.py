"""From a validated :class:`System` to one step function per base tick.

Time is an integer tick count ``k``; the base tick ``h`` is the greatest common divisor of all
sample times (and ``simulation.dt`` if given), so t_k = k h exactly in integers. A discrete block
with sample time Ts = N h has its hits at k = 0, N, 2N, ...

One tick, from t_k to t_{k+1} (the order the engine guarantees)::

    1. outputs at t_k, in the topological order of output ports:
         continuous block: y = g(t_k, x(t_k), u)
         discrete block:   at a hit  y = g(z, u(t_k)), held;  otherwise the held value
       (so a discrete block sees its inputs at that instant, after their producers ran)
    2. log the outputs at t_k
    3. discrete updates at hits:  z <- F(z, u(t_k))
    4. continuous states integrated over [t_k, t_{k+1}] (RK4 with fixed substeps, or CVODES/IDAS:
       engine/solvers/)
       with every discrete output held (exact zero-order hold)

The state vector S = [x (continuous) ; z (discrete) ; held discrete outputs]. Noise is an
input: ``W[:, k]`` holds the standard-normal draws for tick k, drawn up front from a seeded
generator (one stream per block, keyed by the block name).
"""
from __future__ import annotations

import hashlib
import math
import os
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from . import solvers, symbolic
from .block import Block, Context
from .build import System, check_initial_state
from .timebase import common_tick
from .errors import DiagramError, ParameterError, Problem, RunEnded, SimulationError
from .stdio import quiet_stderr


def base_tick(system: System) -> float:
    """Greatest common divisor of the sample times (and ``simulation.dt``), in seconds."""
    return common_tick(system.blocks, system.diagram.sim)


@dataclass
class Layout:
    """Where each block's pieces live in the state vector ``S`` and the noise vector ``W``."""

    h: float
    ticks: dict[str, int]  # discrete block -> ticks per sample
    x: dict[str, slice] = field(default_factory=dict)
    z: dict[str, slice] = field(default_factory=dict)
    held: dict[tuple[str, str], slice] = field(default_factory=dict)
    w: dict[str, slice] = field(default_factory=dict)
    n_x: int = 0
    n_z: int = 0
    n_held: int = 0
    n_w: int = 0
    log: list = field(default_factory=list)  # [(SignalRef, slice in log vector)]
    n_log: int = 0
    names: list = field(default_factory=list)  # S element -> (block, description)

    @property
    def n_state(self) -> int:
        return self.n_x + self.n_z + self.n_held


def make_layout(system: System) -> Layout:
    h = base_tick(system)
    ticks = {}
    problems = []
    for name, b in system.blocks.items():
        if b.sample_time is not None:
            n = b.sample_time / h
            if abs(n - round(n)) > 1e-6 * max(1.0, n):
                problems.append(Problem(system.diagram.block(name).loc,
                                        f"sample time {b.sample_time} is not a multiple of the base tick {h}", name))
            ticks[name] = max(1, int(round(n)))
        elif b.n_noise:
            problems.append(Problem(system.diagram.block(name).loc,
                                    "a block that draws noise must have a sample_time", name))
    if problems:
        raise DiagramError(problems)
    lay = Layout(h, ticks)
    names_x, names_z, names_h = [], [], []
    for name, b in system.blocks.items():
        try:
            check_initial_state(b)
        except ParameterError as exc:
            raise DiagramError(Problem(system.diagram.block(name).loc, str(exc), name)) from None
        sn = b.state_names()
        if b.n_cstate:
            lay.x[name] = slice(lay.n_x, lay.n_x + b.n_cstate)
            lay.n_x += b.n_cstate
            names_x += [(name, sn[i] if i < len(sn) else f"x[{i}]") for i in range(b.n_cstate)]
        if b.n_dstate:
            lay.z[name] = slice(lay.n_z, lay.n_z + b.n_dstate)
            lay.n_z += b.n_dstate
            names_z += [(name, sn[b.n_cstate + i] if b.n_cstate + i < len(sn) else f"z[{i}]")
                        for i in range(b.n_dstate)]
        if b.n_noise:
            lay.w[name] = slice(lay.n_w, lay.n_w + b.n_noise)
            lay.n_w += b.n_noise
        if b.sample_time is not None:
            for p in b.output_ports():
                lay.held[(name, p.name)] = slice(lay.n_held, lay.n_held + p.size)
                lay.n_held += p.size
                names_h += [(name, f"{p.name}[{i}] (held output)") for i in range(p.size)]
    # Absolute offsets in S.
    lay.z = {k: slice(s.start + lay.n_x, s.stop + lay.n_x) for k, s in lay.z.items()}
    off = lay.n_x + lay.n_z
    lay.held = {k: slice(s.start + off, s.stop + off) for k, s in lay.held.items()}
    lay.names = names_x + names_z + names_h
    n = 0
    for ref in system.log:
        size = 1 if ref.index is not None else system.out_size(ref.block, ref.port)
        lay.log.append((ref, slice(n, n + size)))
        n += size
    lay.n_log = n
    return lay


def initial_state(system: System, lay: Layout) -> np.ndarray:
    s = np.zeros(lay.n_state)
    for name, b in system.blocks.items():
        if name in lay.x:
            s[lay.x[name]] = np.asarray(b.initial_cstate(), dtype=float).ravel()
        if name in lay.z:
            s[lay.z[name]] = np.asarray(b.initial_dstate(), dtype=float).ravel()
    return s


def draw_noise(system: System, lay: Layout, n_ticks: int, seed: int, blocks=None) -> np.ndarray:
    """Standard-normal draws, shape (n_w, n_ticks): one reproducible stream per block.

    ``blocks``: only these blocks' streams are drawn (the rows of the others stay 0), e.g. the
    blocks whose noise the compiled tick depends on (:func:`noise_blocks`); None: every block.
    A block's stream does not depend on which others are drawn."""
    w = np.zeros((lay.n_w, n_ticks))
    for name, sl in lay.w.items():
        if blocks is not None and name not in blocks:
            continue
        rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))
        w[sl, :] = rng.standard_normal((sl.stop - sl.start, n_ticks))
    return w


def noise_blocks(tick: ca.Function, lay: Layout) -> tuple[str, ...] | None:
    """The blocks whose noise input enters ``tick(S, k, W, P)`` at all (structurally: a block
    with ``noise_variance: 0`` has its draws multiplied by an exact 0, which CasADi removes),
    or None when that cannot be told (then every stream is drawn)."""
    if not lay.n_w:
        return ()
    try:
        used = tick.which_depends(tick.name_in(2), [tick.name_out(i) for i in range(tick.n_out())], 1, False)
    except Exception:  # noqa: BLE001 - a function that cannot say: draw everything
        return None
    return tuple(name for name, sl in lay.w.items() if any(used[sl]))


# -- the content key of a compiled tick ------------------------------------------------------

#: bump when what the key covers changes meaning
TICK_KEY_FORMAT = 1
_SOURCE_DIGESTS: dict = {}


#: parts of this package that never take part in building a tick: the command line and the
#: applications on top of the kernel (tests/engine/test_architecture.py keeps the kernel from
#: importing them; no block module imports them either)
_NOT_IN_TICK = ("cli.py", "__main__.py", "tests", "bench", "engine/analysis", "engine/report",
                "engine/reproduce", "engine/sweep")


def _package_files(root: Path) -> list[Path]:
    """The Python files of the package at ``root`` (its top-level modules and subpackages),
    for this package without :data:`_NOT_IN_TICK`."""
    skip = {root / part for part in _NOT_IN_TICK} if root == Path(__file__).resolve().parents[1] else set()
    files = [f for f in sorted(root.glob("*.py")) if f not in skip]
    for sub in sorted(root.iterdir()):
        if sub.is_dir() and (sub / "__init__.py").is_file() and sub not in skip and sub.name not in ("tests", "bench"):
            files += [f for f in sorted(sub.rglob("*.py")) if not any(d in skip for d in f.parents)]
    return files


def _source_digest(root: Path) -> str:
    """SHA-256 over the content of every Python file of the package at ``root``: the code that
    builds a tick (engine, blocks, solvers, code generation, the C driver and its flags). Files
    are read again only when their size or modification time changed since the last call."""
    files = _package_files(root)
    stamp = tuple((str(f), *_stat(f)) for f in files)
    hit = _SOURCE_DIGESTS.get(root)
    if hit is not None and hit[0] == stamp:
        return hit[1]
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    _SOURCE_DIGESTS[root] = (stamp, h.hexdigest())
    return h.hexdigest()


def _stat(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_size, st.st_mtime_ns


def _canonical(value, kind: str | None = None) -> str:
    """A text that is equal for two parameter values exactly when they are (floats by repr, so
    -0.0 and 0.0 differ; arrays by dtype, shape and bytes; a ``path`` parameter also by the
    content of the file it names). TypeError for a value of an unknown type."""
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        text = f"{type(value).__name__}:{value!r}"
        if kind == "path" and isinstance(value, str) and os.path.isfile(value):
            with open(value, "rb") as fh:
                text += ":" + hashlib.sha256(fh.read()).hexdigest()
        return text
    if isinstance(value, float):
        return f"float:{value!r}"
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return _canonical(value.item())
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            return "list[" + ",".join(_canonical(v) for v in value.ravel().tolist()) + f"]{value.shape}"
        return f"ndarray:{value.dtype.str}:{value.shape}:{np.ascontiguousarray(value).tobytes().hex()}"
    if isinstance(value, (list, tuple)):
        return f"{type(value).__name__}[" + ",".join(_canonical(v, kind) for v in value) + "]"
    if isinstance(value, dict):
        return "dict{" + ",".join(f"{_canonical(k)}={_canonical(v, kind)}" for k, v in value.items()) + "}"
    raise TypeError(type(value).__name__)


def tick_key(system: System, jit: str) -> str | None:
    """A digest of everything that determines the compiled tick of ``system``: every block's
    type, name, sample time and parameter values (and the content of the files named by its
    ``path`` parameters), the wiring, evaluation order and logged signals, the simulation's
    ``dt``, ``solver``, ``max_step`` and whether ``jit`` is off, the source of every module of
    this package that can take part in a tick (kernel, blocks, FMU layer: not the command line
    or the applications) and of the packages defining the blocks, the CasADi and numpy versions and
    the C compiler (path, size, modification time). Not the duration, seed or divergence
    bound (the tick does not depend on them). None when some block cannot be keyed (a Python
    block, one holding run state such as an FMU, a parameter value of an unknown type): such
    a system is always built."""
    from .toolchain import compiler as find_compiler

    sim = system.diagram.sim
    here = Path(__file__).resolve().parents[1]
    roots = {here}
    parts = [f"format {TICK_KEY_FORMAT}", f"casadi {ca.__version__}", f"numpy {np.__version__}"]
    try:
        for name, b in system.blocks.items():
            cls = type(b)
            if not b.SYMBOLIC or b.HOLDS_RUN_STATE:
                return None
            module = sys.modules.get(cls.__module__)
            path = getattr(module, "__file__", None)
            if path is None:
                return None
            path = Path(path).resolve()
            if here not in path.parents:  # a plugin: its whole top-level package
                top = sys.modules.get(cls.__module__.split(".")[0])
                top_path = Path(getattr(top, "__file__", None) or path).resolve()
                roots.add(top_path.parent if top_path.name == "__init__.py" else top_path)
            kinds = {p.name: p.kind for p in cls.PARAMS}
            params = ";".join(f"{k}={_canonical(v, kinds.get(k))}" for k, v in sorted(b.p.items()))
            parts.append(f"block {name} {cls.__module__}.{cls.__qualname__} {b.sample_time!r} {params}")
        cc = find_compiler()
        parts.append(f"cc {cc} {_stat(Path(cc)) if cc else None}")
        for root in sorted(roots):
            parts.append(f"source {root.name} " + (_source_digest(root) if root.is_dir()
                                                   else hashlib.sha256(root.read_bytes()).hexdigest()))
    except (TypeError, OSError):
        return None
    parts.append("source-of " + repr(sorted(system.source.items())))
    parts.append("order " + repr(list(system.order)))
    parts.append("log " + repr([str(r) for r in system.log]))
    parts.append(f"sim {sim.dt!r} {sim.solver} {sim.max_step!r} {jit == 'off'}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:32]


MAX_RK4_SUBSTEPS = 1000  # substeps per base tick; each is unrolled into the symbolic tick


class SymbolicAlgebra:
    """How one tick is evaluated: symbolically (CasADi SX) or numerically (interpreted path)."""

    symbolic = True

    def hit(self, k, n):
        return True if n == 1 else (ca.fmod(k, n) == 0)

    def where(self, cond, a, b):
        if cond is True:
            return a
        if cond is False:
            return b
        return ca.if_else(cond, a, b)

    def zeros(self, n):
        return ca.DM.zeros(n, 1)

    def concat(self, parts):
        return ca.vertcat(*parts) if parts else ca.DM.zeros(0, 1)

    def outputs(self, block: Block, ctx: Context) -> dict:
        if block.SYMBOLIC:  # the block's expression graph, built once (engine/symbolic.py)
            return symbolic.functions(block).call_outputs(ctx)
        return block.outputs(ctx)

    def update(self, block: Block, ctx: Context):
        if block.SYMBOLIC:
            return symbolic.functions(block).call_update(ctx)
        return block.update(ctx)

    def derivatives(self, block: Block, ctx: Context):
        if block.SYMBOLIC:
            return symbolic.functions(block).call_derivatives(ctx)
        return block.derivatives(ctx)


class NumericAlgebra(SymbolicAlgebra):
    """Numeric evaluation: symbolic blocks through their CasADi functions (engine/symbolic.py)
    on numbers, Python blocks called directly."""

    symbolic = False

    def __init__(self, system: System):
        pass

    def hit(self, k, n):
        return int(round(float(k))) % n == 0

    def where(self, cond, a, b):
        return a if cond else b

    def zeros(self, n):
        return np.zeros(n)

    def concat(self, parts):
        return np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts]) if parts else np.zeros(0)

    @staticmethod
    def _numeric(ctx):
        u = {n: np.asarray(v, dtype=float).ravel() for n, v in ctx.u.items()}
        return Context(float(ctx.t), float(ctx.k), ctx.x, ctx.z, u, ctx.w, ctx.dt)

    def outputs(self, block, ctx):
        if not block.SYMBOLIC or block.NUMERIC_METHODS:  # its own methods take numbers
            out = block.outputs(ctx)
            return {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}
        out = symbolic.functions(block).call_outputs(self._numeric(ctx))
        return {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}

    def update(self, block, ctx):
        if not block.SYMBOLIC or block.NUMERIC_METHODS:
            return np.asarray(block.update(ctx), dtype=float).ravel()
        return np.asarray(symbolic.functions(block).call_update(self._numeric(ctx)), dtype=float).ravel()


def inputs_first(system: System) -> list[tuple[str, str]]:
    """``system.order`` re-sorted so that the outputs of a block that may be read with only
    some inputs known (``OUTPUTS_REEVALUABLE``, an FMU) come after that block's input sources
    whenever no loop through the block requires otherwise: Kahn's algorithm on the output
    ports, taking such outputs only when no other port is ready. An FMU then reads its
    outputs, also at t0 in initialisation mode, with the inputs of the instant set."""
    late = {(n, p.name) for n, b in system.blocks.items() if b.OUTPUTS_REEVALUABLE
            for p in b.output_ports()}
    if not late:
        return list(system.order)
    feeds: dict = {}  # output port -> the output ports it is computed from at the same instant
    for n, b in system.blocks.items():
        for p in b.output_ports():
            feeds[(n, p.name)] = {system.source[(n, i)] for i, o in system.feedthrough[n]
                                  if o == p.name and (n, i) in system.source}
    users: dict = {key: [] for key in feeds}
    need = {key: len(srcs) for key, srcs in feeds.items()}
    for key, srcs in feeds.items():
        for src in srcs:
            users[src].append(key)
    rank = {key: i for i, key in enumerate(system.order)}
    ready = sorted((k for k, d in need.items() if d == 0), key=rank.get)
    out = []
    while ready:
        pick = next((k for k in ready if k not in late), ready[0])
        ready.remove(pick)
        out.append(pick)
        for user in users[pick]:
            need[user] -= 1
            if need[user] == 0:
                ready.append(user)
        ready.sort(key=rank.get)
    return out if len(out) == len(system.order) else list(system.order)


class TickBuilder:
    """Evaluates one tick of a system with a given algebra (see the module docstring)."""

    def __init__(self, system: System, lay: Layout, alg: SymbolicAlgebra, solver: str, max_step: float | None,
                 params: ca.SX | None = None):
        self.sys, self.lay, self.alg = system, lay, alg
        # tunable parameters: symbols inside the blocks, an input P of the tick (empty if none)
        self.P = params if params is not None else ca.SX(0, 1)
        self.solver = solver
        self.method = solvers.method(solver)
        self.substeps = max(1, int(math.ceil(lay.h / max_step - 1e-9))) if max_step else 1
        problems = []  # every problem of the set-up at once
        if lay.n_x and self.method.unrolled and self.substeps > MAX_RK4_SUBSTEPS:
            sim = system.diagram.sim
            problems.append(Problem(sim.loc, f"simulation: max_step {max_step:g} s gives {self.substeps:,} RK4 "
                                             f"substeps per base tick of {lay.h:g} s, each written out in the "
                                             f"compiled step (at most {MAX_RK4_SUBSTEPS:,}); use max_step >= "
                                             f"{lay.h / MAX_RK4_SUBSTEPS:g} s or solver: cvodes"))
        self.continuous = [n for n, b in system.blocks.items() if b.sample_time is None]
        self.order = inputs_first(system)
        try:
            self.split = self._split_block()
        except DiagramError as exc:
            problems.extend(exc.problems)
        if problems:
            raise DiagramError(problems)
        self._flow = None

    @property
    def flow(self) -> ca.Function | None:
        """flow(t_k, S, P) -> x(t_{k+1}), built on first use (None without continuous state)."""
        if self._flow is None and self.lay.n_x:
            self._flow = self._flow_function()
        return self._flow

    def _split_block(self):
        """The block whose held output switches inside a tick (a computing delay), if any."""
        names = [n for n, b in self.sys.blocks.items()
                 if b.needs_split()]
        if not names:
            return None
        locs = [self.sys.diagram.block(n).loc for n in names]
        problems = []
        if len(names) > 1:
            problems.append(Problem(locs[1], f"at most one computing-delay block per diagram (found "
                                             f"{', '.join(names)}): mux the delayed signals through one", names[1]))
        if not self.method.unrolled:
            problems.append(Problem(locs[0], "a computing-delay block needs simulation.solver: rk4 "
                                             "(the hold interval is split inside the fixed-step integration)", names[0]))
        if problems:
            raise DiagramError(problems)
        return names[0]

    def _split_values(self, S):
        """(held slice, value before the switch, after, absolute switch time) from the state S."""
        b = self.sys.blocks[self.split]
        port, before, after, t_sw = b.held_values(S[self.lay.z[self.split]])
        return self.lay.held[(self.split, port)], port, before, after, t_sw

    # -- helpers shared by the tick and the continuous right-hand side ------------
    def _inputs(self, name: str, vals: dict) -> dict:
        out = {}
        for p in self.sys.blocks[name].input_ports():
            src = self.sys.source.get((name, p.name))
            if src is None:  # an unwired input with a default (validated in build_system)
                out[p.name] = self.alg.concat([np.asarray(p.default, dtype=float)])
            elif src in vals:
                out[p.name] = vals[src]
        return out

    def _ctx(self, name, t, k, S, W, u):
        b = self.sys.blocks[name]
        lay = self.lay
        x = S[lay.x[name]] if name in lay.x else self.alg.zeros(0)
        z = S[lay.z[name]] if name in lay.z else self.alg.zeros(0)
        w = W[lay.w[name]] if (name in lay.w and W is not None) else self.alg.zeros(b.n_noise)
        return Context(t, k, x, z, u, w, b.sample_time)

    def _port(self, name, port, t, k, S, W, vals, cache):
        """Value of one output port; evaluates the block once when all its inputs are known."""
        if name in cache:
            return cache[name][port]
        b = self.sys.blocks[name]
        u = self._inputs(name, vals)
        complete = len(u) == len(b.input_ports())
        if not complete and b.SYMBOLIC and not b.OUTPUTS_REEVALUABLE:
            # zeros stand for inputs not known yet (this port does not depend on them); evaluate
            # once per set of known inputs, not once per port
            key = (name, frozenset(u))
            if key not in cache:
                full = {p.name: u.get(p.name, self.alg.zeros(p.size)) for p in b.input_ports()}
                cache[key] = self.alg.outputs(b, self._ctx(name, t, k, S, W, full))
            return cache[key][port]
        outs = self.alg.outputs(b, self._ctx(name, t, k, S, W, u))
        # a Python block is evaluated once per instant, unless it says its outputs may be read again
        # as more of its inputs become known (an FMU with per-output dependencies)
        if complete or (not b.SYMBOLIC and not b.OUTPUTS_REEVALUABLE):
            cache[name] = outs
        return outs[port]

    def _continuous_rhs(self, t, x, S_held):
        """xdot of all continuous states at time t, discrete outputs held (symbolic)."""
        vals = {key: S_held[sl] for key, sl in self.lay.held.items()}
        S = S_held
        S = ca.vertcat(x, S[self.lay.n_x:])
        cache = {}
        for name, port in self.order:
            if self.sys.blocks[name].sample_time is None:
                vals[(name, port)] = self._port(name, port, t, t / self.lay.h, S, None, vals, cache)
        parts = []
        for name in self.continuous:
            b = self.sys.blocks[name]
            if b.n_cstate:
                u = self._inputs(name, vals)
                u = {p.name: u.get(p.name, ca.DM.zeros(p.size)) for p in b.input_ports()}
                xd = ca.SX(b.derivatives(self._ctx(name, t, t / self.lay.h, S, None, u)))
                if xd.shape != (b.n_cstate, 1):
                    raise SimulationError(f"block '{name}': derivatives have shape {xd.shape}, "
                                          f"expected ({b.n_cstate}, 1)")
                parts.append(xd)
        return ca.vertcat(*parts)

    def _flow_function(self) -> ca.Function:
        """flow(t_k, S_after_update, P) -> x(t_{k+1}): integrate continuous states over one tick
        with the diagram's method (engine/solvers/)."""
        if self.P.numel() and not self.method.unrolled:
            raise SimulationError(f"tunable parameters need simulation.solver: rk4, not {self.solver}")
        return self.method.flow(self._continuous_rhs, self.lay.n_x, self.lay.n_state, self.lay.h, self._segments,
                                self.substeps, self.P)

    def _segments(self, tk, S):
        """The hold intervals of the tick from t_k: [(start, length, S held over it)]; two exact
        segments around a computing delay's switch ([t_k, t_k + s] holding the old value, then
        the new one)."""
        h = self.lay.h
        if self.split is None:
            return [(tk, ca.SX(h), S)]
        sl, _, before, after, t_sw = self._split_values(S)
        s_len = ca.fmin(ca.fmax(t_sw - tk, 0), h)
        S_before = ca.vertcat(S[:sl.start], before, S[sl.stop:])
        S_after = ca.vertcat(S[:sl.start], after, S[sl.stop:])
        return [(tk, s_len, S_before), (tk + s_len, h - s_len, S_after)]

    # -- one tick ------------------------------------------------------------------
    def outputs_at(self, S, k, W, known: dict | None = None):
        """Step 1: every output port's value at t_k, and each discrete block's hit flag.
        ``known``: blocks whose outputs are given (block -> {port: value}) instead of evaluated."""
        t = k * self.lay.h
        vals, cache, hits = {}, dict(known or {}), {}
        for name, n in self.lay.ticks.items():
            hits[name] = self.alg.hit(k, n)
        for name, port in self.order:
            b = self.sys.blocks[name]
            if b.sample_time is None:
                vals[(name, port)] = self._port(name, port, t, k, S, W, vals, cache)
            else:
                held = S[self.lay.held[(name, port)]]
                if name == self.split:
                    _, sport, before, after, t_sw = self._split_values(S)
                    if port == sport:  # between hits the switch may fall at any tick
                        held = self.alg.where(t >= t_sw, after, before)
                hit = hits[name]
                if hit is False:
                    vals[(name, port)] = held
                else:
                    vals[(name, port)] = self.alg.where(hit, self._port(name, port, t, k, S, W, vals, cache), held)
        return vals, hits

    def log_vector(self, vals):
        parts = []
        for ref, _ in self.lay.log:
            v = vals[(ref.block, ref.port)]
            parts.append(v[ref.index] if ref.index is not None else v)
        return self.alg.concat(parts)

    def updates(self, S, k, W, vals, hits):
        """Step 3: the discrete part of the next state: [z_next ; held_next]."""
        t = k * self.lay.h
        z_parts = []
        for name in self.lay.z:
            b = self.sys.blocks[name]
            z = S[self.lay.z[name]]
            if hits[name] is False:
                z_parts.append(z)
                continue
            u = self._inputs(name, vals)
            znew = self.alg.update(b, self._ctx(name, t, k, S, W, u))
            if self.alg.symbolic:
                znew = ca.SX(znew)
                if znew.shape != (b.n_dstate, 1):
                    raise SimulationError(f"block '{name}': update returns shape {znew.shape}, "
                                          f"expected ({b.n_dstate}, 1)")
            z_parts.append(self.alg.where(hits[name], znew, z))
        for name, b in self.sys.blocks.items():  # Python blocks without state still advance at their hits
            if not b.SYMBOLIC and not b.n_dstate and hits.get(name) is True:
                self.alg.update(b, self._ctx(name, t, k, S, W, self._inputs(name, vals)))
        held = [vals[key] for key in self.lay.held]
        return z_parts, held

    def time_sources(self, k) -> dict:
        """The blocks whose outputs at t_k are functions of the tick k alone (no inputs, no
        state, no noise, no tunable parameter: sources such as a square wave), evaluated at
        the symbol ``k``: block -> {port: SX}. Blocks with constant outputs are left out."""
        out = {}
        for name, b in self.sys.blocks.items():
            if (not b.SYMBOLIC or b.HOLDS_RUN_STATE or b.input_ports() or b.n_cstate or b.n_dstate
                    or b.n_noise or name == self.split or b.CONSTANT_OUTPUT):
                continue
            ports = self.alg.outputs(b, self._ctx(name, k * self.lay.h, k, None, None, {}))
            exprs = [ca.SX(v) for v in ports.values()]
            if any(not e.is_column() for e in exprs):
                continue
            joined = ca.vertcat(*exprs)
            if joined.is_constant() or any(not ca.is_equal(v, k) for v in ca.symvar(joined)):
                continue
            out[name] = {p: ca.SX(v) for p, v in ports.items()}
        return out

    def symbolic_tick(self) -> ca.Function:
        """tick(S, k, W, P) -> (S_next, log(t_k)) as one CasADi function (P: tunable parameters)."""
        return self.symbolic_ticks(split=False)[0]

    def symbolic_ticks(self, split: bool = True):
        """(tick, split form or None). ``tick(S, k, W, P) -> (S_next, log(t_k))`` as one CasADi
        function (P: tunable parameters). With ``split``, and when some blocks' outputs are
        functions of k alone (:meth:`time_sources`), also ``(tick_T, source)``: ``source(k) -> T``
        those outputs, and ``tick_T(S, k, W, P, T)`` the same tick reading them from T instead
        of computing them, the same expressions otherwise (the C loop computes T for many ticks
        ahead, a loop without a dependency between its iterations, then the ticks); ``tick`` is
        then an MX function calling the two (its instruction count is not the tick's: count
        ``tick_T``'s)."""
        lay = self.lay
        P = self.P
        S = ca.SX.sym("S", lay.n_state)
        k = ca.SX.sym("k")
        W = ca.SX.sym("W", lay.n_w)
        known, T, T_exprs = {}, ca.SX(0, 1), ca.SX(0, 1)
        if split and self.method.unrolled and self.alg.symbolic:
            sources = self.time_sources(k)
            if sources:
                exprs = [v for ports in sources.values() for v in ports.values()]
                T_exprs = ca.vertcat(*exprs)
                T = ca.SX.sym("T", T_exprs.numel())
                i = 0
                for name, ports in sources.items():
                    known[name] = {}
                    for p, v in ports.items():
                        known[name][p] = T[i:i + v.numel()]
                        i += v.numel()
        vals, hits = self.outputs_at(S, k, W, known)
        log = self.log_vector(vals)
        z_parts, held = self.updates(S, k, W, vals, hits)
        disc = ca.vertcat(*z_parts, *held) if (z_parts or held) else ca.SX.zeros(0, 1)
        if not lay.n_x or self.method.unrolled:
            if lay.n_x:
                disc = ca.vertcat(self.flow(k * lay.h, ca.vertcat(S[:lay.n_x], disc), P), disc)
            if not T.numel():
                return ca.Function("tick", [S, k, W, P], [disc, log], {"cse": True}), None
            tick_T = ca.Function("tick", [S, k, W, P, T], [disc, log], {"cse": True})
            source = ca.Function("source", [k], [T_exprs], {"cse": True})
            # the whole tick as a call of the two (built in no time, unlike substituting T in
            # the graph); the same operations, so the same numbers, on the VM
            Sm, km, Wm, Pm = ca.MX.sym("S", lay.n_state), ca.MX.sym("k"), ca.MX.sym("W", lay.n_w), ca.MX.sym("P", P.shape)
            tick = ca.Function("tick", [Sm, km, Wm, Pm], tick_T(Sm, km, Wm, Pm, source(km)))
            return tick, (tick_T, source)
        pre = ca.Function("pre", [S, k, W, P], [disc, log], {"cse": True})
        Sm, km, Wm = ca.MX.sym("S", lay.n_state), ca.MX.sym("k"), ca.MX.sym("W", lay.n_w)
        Pm = ca.MX.sym("P", 0, 1)
        d, lg = pre(Sm, km, Wm, Pm)
        x_next = self.flow(km * lay.h, ca.vertcat(Sm[:lay.n_x], d), Pm)
        return ca.Function("tick", [Sm, km, Wm, Pm], [ca.vertcat(x_next, d), lg]), None

    def numeric_tick(self, S: np.ndarray, k: int, W: np.ndarray):
        """The same tick evaluated numerically (interpreted path); returns (S_next, log)."""
        vals, hits = self.outputs_at(S, k, W)
        log = self.log_vector(vals)
        try:
            z_parts, held = self.updates(S, k, W, vals, hits)
        except RunEnded as end:  # a block ended the run in its update: the outputs of t_k stand
            end.log = log
            raise
        disc = self.alg.concat(z_parts + held)
        if self.lay.n_x:
            with quiet_stderr(self.method.prints):
                x_next = np.asarray(self.flow(k * self.lay.h, np.concatenate([S[:self.lay.n_x], disc]),
                                              np.zeros(0)), dtype=float).ravel()
            return np.concatenate([x_next, disc]), log
        return disc, log
