"""Batched runs: one diagram compiled once, evaluated for many parameter sets and seeds in one call.

The parameters named as *tunable* (``block.param``, float/vector/matrix kinds) become CasADi
symbols inside their blocks and an input ``P`` of the tick function; seeds change only the
noise input ``W``. The native driver then runs all N runs in one C call, in parallel over the
runs with OpenMP when the compiler supports it. A block whose ``setup()`` needs the number
itself (e.g. a size derived from it) cannot take a symbolic value: it is refused with a clear
message, and such parameters must be swept by recompiling (one compilation per value).
Parameters declared ``tunable`` (:class:`~coordsim.engine.block.Param`) are read by their block
only in its equations; the block keeps its numeric setup and only the value becomes a symbol.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import symbolic
from .build import System, build_system
from .compiler import TickBuilder, SymbolicAlgebra, draw_noise, initial_state, make_layout
from .diagram.reader import Diagram
from .errors import DiagramError, Problem, SimulationError
from .metrics import compute_metrics
from .timebase import tick_count
from .native import build_native, compiler
from .results import Results

_KINDS = ("float", "vector", "matrix")


@dataclass(frozen=True)
class Tunable:
    """One tunable parameter: ``block.param`` with its shape and its slice of the P vector."""

    block: str
    param: str
    kind: str
    shape: tuple
    offset: int

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def key(self) -> str:
        return f"{self.block}.{self.param}"


@dataclass
class RunOutcome:
    """Metrics and status of one run of a batch."""

    index: int
    seed: int
    params: dict
    metrics: dict = field(default_factory=dict)
    status: str = "ok"  # ok | diverged | error
    message: str = ""
    wall_time_s: float = 0.0
    diverged_at_s: float | None = None


def symbolic_block(system: System, name: str, names: list[str], offset: int):
    """Rebuild block ``name`` with SX symbols for ``names``; check it behaves like the numeric one.

    Returns ``(symbolic block, [Tunable], [symbol per parameter], offset after them)``."""
    block = system.blocks[name]
    loc = system.diagram.block(name).loc
    try:
        sym_block, sps = symbolic.with_symbolic_parameters(block, names)
    except symbolic.SymbolicParameterError as exc:
        if exc.reason == "not_numeric":
            msg = f"tunable '{name}.{exc.param}': only numeric (float, vector, matrix) parameters with a value can be tunable"
        elif exc.reason == "unknown":
            msg = f"tunable '{name}.{exc.param}': {exc}"
        elif exc.reason == "setup":
            msg = (f"parameter(s) {', '.join(names)} cannot be tunable: the block's setup needs their numeric value "
                   f"({exc.detail}); sweep them by recompiling")
        else:
            msg = f"parameter(s) {', '.join(names)} cannot be tunable: {exc}"
        raise DiagramError(Problem(loc, msg, name)) from None
    tunables, syms = [], []
    for sp in sps:
        tunables.append(Tunable(name, sp.name, sp.kind, sp.shape, offset))
        syms.append(sp.symbol)
        offset += sp.size
    _check_same_numbers(system, block, sym_block, ca.vertcat(*syms), tunables)
    return sym_block, tunables, syms, offset


def _check_same_numbers(system, block, sym_block, P, tunables):
    """The symbolic rebuild must give the numeric block's results at the nominal values.

    (CasADi turns a symbol into NaN where a block calls float() on it: that is caught here.)"""
    rng = np.random.default_rng(0)
    t, k = 0.37, 3.0
    x = rng.standard_normal(block.n_cstate) * 0.1
    z = np.asarray(block.initial_dstate(), dtype=float) + rng.standard_normal(block.n_dstate) * 0.01
    w = rng.standard_normal(block.n_noise)
    u = {p.name: rng.standard_normal(p.size) * 0.1 for p in block.input_ports()}
    nominal = np.concatenate([np.asarray(block.p[tn.param], dtype=float).ravel() for tn in tunables])
    try:
        a = symbolic.evaluate_all(block, t, k, x, z, w, u)
        b = symbolic.evaluate_all(sym_block, t, k, x, z, w, u, subst=(P, nominal))
    except Exception:  # noqa: BLE001 - the block's equations cannot take the symbols at all
        a, b = np.zeros(0), np.full(1, np.nan)
    if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=False):
        names = ", ".join(tn.param for tn in tunables)
        raise DiagramError(Problem(system.diagram.block(block.name).loc,
                                   f"parameter(s) {names} cannot be tunable: the block uses their numeric value "
                                   f"in a way a symbol cannot follow; sweep them by recompiling", block.name))


class BatchSystem:
    """A diagram compiled once with tunable parameters; :meth:`run_many` evaluates N runs in one call."""

    def __init__(self, diagram: Diagram, tunable: list[str]):
        t0 = time.perf_counter()
        self.diagram = diagram
        numeric = build_system(diagram)
        self.numeric = numeric
        by_block: dict[str, list[str]] = {}
        for key in tunable:
            bname, _, pname = key.rpartition(".")
            if bname not in numeric.blocks:
                raise DiagramError(Problem(None, f"tunable '{key}': no block '{bname}' in {diagram.path}"))
            by_block.setdefault(bname, []).append(pname)
        blocks = dict(numeric.blocks)
        self.tunables: list[Tunable] = []
        syms = []
        offset = 0
        for bname, names in by_block.items():
            sym_block, tns, ss, offset = symbolic_block(numeric, bname, names, offset)
            blocks[bname] = sym_block
            self.tunables += tns
            syms += ss
        self.n_param = offset
        self.system = System(numeric.diagram, blocks, numeric.source, numeric.order, numeric.feedthrough,
                             numeric.log)
        if not self.system.symbolic or any(b.HOLDS_RUN_STATE for b in blocks.values()):
            raise DiagramError(Problem(None, "batched runs need a diagram of symbolic blocks (no 'python'/'fmu' blocks)"))
        self.layout = make_layout(numeric)
        P = ca.vertcat(*syms) if syms else ca.SX(0, 1)
        sim = diagram.sim
        self.builder = TickBuilder(self.system, self.layout, SymbolicAlgebra(), sim.solver, sim.max_step, params=P)
        tick = self.builder.symbolic_tick()
        if compiler() is None:
            raise SimulationError("batched runs need a C compiler (gcc/cc)")
        self.native = build_native(tick)
        self.compile_time = time.perf_counter() - t0
        self.nominal = np.concatenate([np.asarray(numeric.blocks[t.block].p[t.param], dtype=float).ravel()
                                       for t in self.tunables]) if self.tunables else np.zeros(0)
        self.n_ticks = tick_count(sim.duration, self.layout.h)

    def param_vector(self, values: dict) -> np.ndarray:
        """P for a mapping ``{"block.param": value}`` (missing ones at their nominal values)."""
        p = self.nominal.copy()
        keys = {t.key: t for t in self.tunables}
        for key, value in values.items():
            if key not in keys:
                raise DiagramError(Problem(None, f"'{key}' is not a tunable parameter of this batch "
                                                 f"(tunable: {', '.join(keys) or 'none'})"))
            t = keys[key]
            arr = np.asarray(value, dtype=float).ravel()
            if arr.size != t.size:
                raise DiagramError(Problem(None, f"'{key}' expects {t.size} value(s), got {arr.size}"))
            p[t.offset:t.offset + t.size] = arr
        return p

    def _initial(self, values: dict) -> np.ndarray:
        """Initial state for one run: blocks owning tunables are instantiated with the run's values."""
        if not values:
            return initial_state(self.numeric, self.layout)
        blocks = dict(self.numeric.blocks)
        per_block: dict[str, dict] = {}
        for key, value in values.items():
            bname, _, pname = key.rpartition(".")
            per_block.setdefault(bname, {})[pname] = value
        for bname, upd in per_block.items():
            b = self.numeric.blocks[bname]
            specs = {p.name: p for p in type(b).PARAMS}
            raw = dict(b.p)
            raw.update({k: specs[k].coerce(v) for k, v in upd.items()})
            blocks[bname] = type(b)(bname, raw, b.sample_time)
        fake = System(self.numeric.diagram, blocks, self.numeric.source, self.numeric.order,
                      self.numeric.feedthrough, self.numeric.log)
        return initial_state(fake, self.layout)

    def run_many(self, param_sets: list[dict], seeds: list[int], keep_results: bool = False):
        """Run len(seeds) runs (param_sets[i] with seeds[i]) in one native call; a list of outcomes.

        With ``keep_results`` each outcome also carries ``results`` (a :class:`Results`)."""
        if len(param_sets) != len(seeds):
            raise ValueError("param_sets and seeds must have the same length")
        N, n, lay = len(seeds), self.n_ticks, self.layout
        t0 = time.perf_counter()
        S0 = np.stack([self._initial(v) for v in param_sets]) if N else np.zeros((0, lay.n_state))
        P = np.stack([self.param_vector(v) for v in param_sets]) if N else np.zeros((0, self.n_param))
        W = np.stack([draw_noise(self.numeric, lay, n, s) for s in seeds]) if lay.n_w else np.zeros((N, 0, n))
        finals, logs, flags = self.native.run_batch(S0, P, W, n)
        wall = (time.perf_counter() - t0) / max(N, 1)
        bound = self.diagram.sim.divergence_bound
        outcomes = []
        for r in range(N):
            out = RunOutcome(r, int(seeds[r]), dict(param_sets[r]), wall_time_s=wall)
            lg = logs[r]
            bad = ~np.isfinite(lg) | (np.abs(lg) > bound)
            n_ok = n
            if flags[r]:
                out.status, out.message = "error", f"tick function failed (code {int(flags[r])})"
            elif bad.any():
                rows, cols = np.nonzero(bad)
                j = int(cols.min())
                row = int(rows[cols == j].min())
                ref = next(ref for ref, sl in lay.log if sl.start <= row < sl.stop)
                out.status = "diverged"
                out.message = (f"diverged at t = {j * lay.h:.6g} s: block '{ref.block}', signal '{ref.port}' "
                               f"= {float(lg[row, j])!r}")
                out.diverged_at_s = j * lay.h
                n_ok = j
            elif not (np.all(np.isfinite(finals[r])) and np.all(np.abs(finals[r]) <= bound)):
                # a state left the bound without any logged signal showing it
                row = int(np.nonzero(~np.isfinite(finals[r]) | (np.abs(finals[r]) > bound))[0][0])
                block, what = lay.names[row]
                out.status = "diverged"
                out.message = (f"diverged by t = {(n - 1) * lay.h:.6g} s: block '{block}', state {what} "
                               f"= {float(finals[r][row])!r} (not logged: rerun it alone for the exact time)")
                out.diverged_at_s = (n - 1) * lay.h
            res = Results.from_logs(self.numeric, lay, lg[:, :n_ok], {"base_tick_s": lay.h, "seed": out.seed})
            try:
                out.metrics = compute_metrics(self.diagram, res)
            except SimulationError as exc:
                out.status, out.message = "error", str(exc)
            if keep_results:
                out.results = res
            outcomes.append(out)
        return outcomes
