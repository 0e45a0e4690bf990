"""Running a system: the compiled path (one CasADi tick function advanced by ``mapaccum``, JIT
to C when a compiler is present) and the interpreted path (for plain-Python blocks).

The horizon is advanced in chunks of ticks; after each chunk the engine checks every logged
signal and state for NaN/Inf or a value beyond ``simulation.divergence_bound`` and stops at the
first bad tick with a :class:`DivergenceError` naming the time, block and signal. The results
up to that tick travel with the error.
"""
from __future__ import annotations

import math
import os
import re
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from .build import System, build_system
from .compiler import (
    Layout,
    TickBuilder,
    SymbolicAlgebra,
    NumericAlgebra,
    draw_noise,
    initial_state,
    make_layout,
    noise_blocks,
    tick_key,
)
from .diagram.reader import Diagram
from .errors import CoordsimError, DivergenceError, RunEnded, SimulationError
from .isolation import Terminated, sigint_count, stopped_run
from .native import BackgroundBuild, NativeTick, build_native, compiler, load_native
from .toolchain import cache_dir, cached_library, cached_record, store_library, store_record
from .results import Results, describe_signals
from .stdio import quiet_stderr
from .timebase import tick_count
from .validate import load as load_checked


@dataclass
class CompiledSystem:
    """A system compiled once; :meth:`run` may be called many times (e.g. with other seeds)."""

    system: System
    layout: Layout
    tick: ca.Function | None  # symbolic tick (compiled paths) or None (interpreted)
    builder: TickBuilder
    path: str  # "native" (C), "vm" (CasADi virtual machine) or "interpreted"
    compile_time: float
    notes: list = field(default_factory=list)
    native: NativeTick | None = None
    _chunks: dict = field(default_factory=dict)
    #: the blocks whose noise the tick reads (the others' draws are never used, so not drawn);
    #: None: every block's
    noise: tuple | None = None
    _described: tuple | None = None  # (describe_signals(system), the logged signals' names)
    _n_ticks: int | None = None
    _unwired: dict | None = None
    #: the C library still being compiled in the background (this system runs on the VM)
    pending: BackgroundBuild | None = None

    def wait_native(self) -> bool:
        """Wait for a library compiled in the background and run natively from now on: True if
        this system now runs in C. (Runs before and after may differ in the last bits: the VM
        and C round alike for most, not all, operations.)"""
        if self.pending is None:
            return self.native is not None
        build, self.pending = self.pending, None
        try:
            self.native = build.wait()
        except RuntimeError as exc:
            self.notes.append(f"compilation to C failed, CasADi VM used: {str(exc).strip()[:500]}")
            return False
        self.native.uses_noise = self.noise != ()
        self.path = "native"
        return True

    @property
    def n_ticks(self) -> int:
        if self._n_ticks is None:
            self._n_ticks = tick_count(self.system.diagram.sim.duration, self.layout.h)
        return self._n_ticks

    def chunk_size(self) -> int:
        sim = self.system.diagram.sim
        if sim.chunk:
            return min(sim.chunk, self.n_ticks)
        per = max(100, min(20000, int(2e6 / max(1, self.layout.n_state + self.layout.n_log))))
        if self.path == "vm":  # building mapaccum costs time proportional to its length
            per = min(per, 500)
        return min(per, self.n_ticks)

    def _chunk_fn(self, m: int) -> ca.Function:
        if m not in self._chunks:
            self._chunks[m] = self.tick.mapaccum("chunk", m, [0], [0])
        return self._chunks[m]

    def run(self, seed: int | None = None, progress: bool | None = None,
            initial: np.ndarray | None = None) -> Results:
        """Simulate the whole horizon; raise :class:`DivergenceError` (with partial results) on divergence."""
        sys_, lay = self.system, self.layout
        sim = sys_.diagram.sim
        seed = sim.seed if seed is None else seed
        n = self.n_ticks
        logs = np.empty((lay.n_log, n))
        bar = None
        t0 = time.perf_counter()
        done = 0
        failure = None
        stopped = None  # (tick, SimulationError) when a tick could not be computed
        ended = None  # RunEnded: a block ended the run normally before its duration
        interrupted, reached, sigints = False, 0, sigint_count()  # Ctrl-C; interpreted ticks completed
        try:  # from here on a Ctrl-C, however early, ends the run with the samples computed so far
            S = initial_state(sys_, lay) if initial is None else np.asarray(initial, dtype=float)
            W = draw_noise(sys_, lay, n, seed, self.noise)
            bar = _progress(n, progress, sys_.diagram.name, lay.h)
            for b in sys_.blocks.values():  # no-op but for blocks with a run lifecycle (FMUs), on every path;
                b.start(0.0)  # inside the try: a failing or interrupted start stops the blocks started
            m = self.chunk_size()
            while done < n:
                t_chunk = time.perf_counter()
                logs_ok = False  # whether this chunk's logs are known to be finite and within the bound
                if self.path == "interpreted":
                    states = np.empty((lay.n_state, min(m, n - done)))
                    for j in range(states.shape[1]):
                        k = done + j
                        try:
                            S_next, lg = self.builder.numeric_tick(S, k, W[:, k])
                        except RunEnded as exc:  # a normal end (an FMU's termination request)
                            ended = exc
                            if exc.log is not None:  # the outputs of tick k were computed
                                logs[:, k] = exc.log
                            states = states[:, :j]
                            count = j + (exc.log is not None)
                            break
                        except SimulationError as exc:
                            stopped = (k, exc)
                        except CoordsimError as exc:  # a block failed (e.g. an FMU's FMI call), not the solver
                            stopped = (k, _block_failure(k * lay.h, exc))
                        except RuntimeError as exc:  # the integrator gave up (CVODES, IDAS)
                            stopped = (k, self._solver_failure(k, S, exc))
                        if stopped is not None:
                            states = states[:, :j]
                            break
                        logs[:, k] = lg
                        states[:, j] = S_next
                        S = S_next
                        reached = k + 1
                        if sigint_count() != sigints:  # a Ctrl-C that a CasADi call swallowed
                            raise KeyboardInterrupt
                        if not (np.all(np.isfinite(lg)) and np.all(np.isfinite(S_next))):
                            states = states[:, :j + 1]
                            break
                    if ended is None:
                        count = states.shape[1]
                    chunk_logs = logs[:, done:done + count]
                elif self.path == "native":
                    count = min(m, n - done)
                    # a block holding run state (an FMU) cannot run a chunk twice: keep every state at once
                    once = any(b.HOLDS_RUN_STATE for b in sys_.blocks.values())
                    S_new, chunk_logs, kept, bad = self.native.run_checked(
                        S, done, count, W[:, done:done + count], keep_states=once, out=logs[:, done:done + count],
                        bound=sim.divergence_bound)
                    logs_ok = bad < 0 and 0 < sim.divergence_bound < math.inf  # checked in C
                    states = kept if once else S_new[:, None]
                    if not once and not _all_within(S_new, sim.divergence_bound):
                        # locate the first bad tick: run the chunk again, keeping every state
                        _, _, states = self.native.run(S, done, count, W[:, done:done + count])
                    elif not once:
                        states = None  # the final state is good: nothing to check in it again
                    if chunk_logs.base is not logs:  # not written in place
                        logs[:, done:done + count] = chunk_logs
                    S = S_new
                else:
                    count = min(m, n - done)
                    ks = np.arange(done, done + m, dtype=float)
                    w = np.zeros((lay.n_w, m))
                    w[:, :count] = W[:, done:done + count]
                    try:
                        with quiet_stderr(self.builder.method.prints):
                            out_S, out_log = self._chunk_fn(m)(S, ks.reshape(1, -1), w, np.zeros((0, m)))
                        states = np.asarray(out_S, dtype=float).reshape(lay.n_state, m)[:, :count]
                        chunk_logs = np.asarray(out_log, dtype=float).reshape(lay.n_log, m)[:, :count]
                        logs[:, done:done + count] = chunk_logs
                    except RuntimeError:  # the integrator gave up: find the tick, keep what came before
                        if sigint_count() != sigints:  # no: a Ctrl-C that CasADi turned into an error
                            raise KeyboardInterrupt from None
                        k_fail, err, states = self._locate_failure(S, done, count, W, logs)
                        if k_fail is not None:
                            stopped = (k_fail, err)
                        count = states.shape[1]
                        chunk_logs = logs[:, done:done + count]
                    if states.shape[1]:
                        S = states[:, -1].copy()
                if self.path != "interpreted":  # a block that ran inside the compiled tick (an FMU) ended it
                    outcome = _block_outcome(sys_.blocks, lay.h)
                    if outcome is not None:
                        k_end, exc = outcome
                        if isinstance(exc, RunEnded):
                            ended, count = exc, max(0, min(count, k_end + 1 - done))
                        else:
                            stopped, count = (k_end, _block_failure(k_end * lay.h, exc)), max(0, min(count, k_end - done))
                        chunk_logs, states = logs[:, done:done + count], np.zeros((lay.n_state, 0))
                if sigint_count() != sigints:  # a Ctrl-C swallowed (made a RuntimeError) by a CasADi call
                    raise KeyboardInterrupt
                # a divergence before a failing tick is the finding, not the failure it caused
                failure = self._check(chunk_logs, states, done, sim.divergence_bound, logs_ok)
                if failure is not None or stopped is not None:
                    break
                if ended is not None:
                    done += count
                    break
                done += count
                if self.path != "interpreted" and not sim.chunk:  # Ctrl-C is handled between chunks
                    m = _bounded_chunk(m, count, time.perf_counter() - t_chunk)
                if bar is not None:
                    bar.update(count)
        except (KeyboardInterrupt, Terminated):  # Ctrl-C, SIGTERM: the samples computed so far are the run's results
            interrupted = time.time()
        except (SystemError, RuntimeError, TypeError) as exc:  # a Ctrl-C inside a CasADi call or an import
            # comes out wrapped (SystemError, or RuntimeError from a class being created), the signal as its cause;
            # one during a call's argument conversion makes CasADi try its symbolic overload, whose SX result
            # then fails in numpy (TypeError)
            # (our own SimulationError is a RuntimeError too: a block's failure, even one its code
            # raised as KeyboardInterrupt, is not the user's Ctrl-C unless a SIGINT arrived)
            wrapped = (not isinstance(exc, CoordsimError)
                       and isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt))
            if not (wrapped or sigint_count() != sigints):
                raise
            interrupted = time.time()
        finally:
            if bar is not None:
                bar.close()
            for b in sys_.blocks.values():
                b.stop()
        wall = time.perf_counter() - t0
        info = {"path": self.path, "compile_time_s": self.compile_time, "run_time_s": wall,
                "base_tick_s": lay.h, "ticks": n, "seed": seed, "notes": list(self.notes),
                "substeps": self.builder.substeps, "solver": sim.solver}
        if self._unwired is None:
            self._unwired = sys_.unwired_inputs()
        unwired = {k: list(v) for k, v in self._unwired.items()}
        if unwired:
            info["unwired_inputs"] = unwired
        if interrupted:
            upto = max(done, reached)
            res = Results.from_logs(sys_, lay, logs[:, :upto], {**info, "ticks": upto}, final_state=None)
            res.info["interrupted_at"] = interrupted  # wall-clock time (Unix s) the run stopped
            raise stopped_run(res, upto, n)  # status interrupted; RunInterrupted, or RunTerminated for a SIGTERM
        if stopped is not None and failure is None:
            k_bad, err = stopped
            res = Results.from_logs(sys_, lay, logs[:, :k_bad], {**info, "ticks": k_bad}, final_state=None)
            res.info["status"] = "failed"
            res.info["error"] = str(err)
            err.results = res
            raise err
        if failure is not None:
            k_bad, block, signal, value = failure
            res = Results.from_logs(sys_, lay, logs[:, :k_bad], {**info, "ticks": k_bad}, final_state=None)
            res.info["status"] = "diverged"
            err = DivergenceError(k_bad * lay.h, block, signal, value, results=res)
            res.info["error"] = str(err)
            raise err
        if ended is not None:  # results up to the last sample before the end
            info.update(ticks=done, status=ended.status,
                        terminated={"time": ended.time, "block": ended.block, "reason": ended.reason})
            return Results.from_logs(sys_, lay, logs[:, :done], info, final_state=None)
        info["status"] = "ok"
        return self._results(logs, info, S)

    def _results(self, logs: np.ndarray, info: dict, final_state) -> Results:
        """What ``Results.from_logs`` gives for a whole run, built without copying: each
        one-element signal is a view of the run's own (C-ordered) logs, which nothing else
        holds; the signals' descriptions are worked out once per compiled system."""
        lay = self.layout
        if self._described is None:
            self._described = (describe_signals(self.system), [str(ref) for ref, _ in lay.log])
        about, names = self._described
        signals = {}
        for name, (_, sl) in zip(names, lay.log):
            part = logs[sl, :].T
            signals[name] = part if part.flags.c_contiguous else part.copy()
        t = np.arange(logs.shape[1], dtype=float)
        t *= lay.h  # in place: what np.arange(n) * h gives, one array fewer
        return Results(t, signals, dict(info), {}, self.system.diagram,
                       final_state, {k: dict(v) for k, v in about.items()})

    def _locate_failure(self, S, k0, count, W, logs):
        """Re-run a chunk that raised tick by tick: (failing tick or None, its SimulationError or
        None, the states after each tick that ran); the logs of those ticks are filled in."""
        S = np.asarray(S, dtype=float)
        P = np.zeros((0, 1))
        states = []
        for k in range(k0, k0 + count):
            try:
                with quiet_stderr(self.builder.method.prints):
                    S_next, lg = self.tick(S, float(k), W[:, k], P)
            except RuntimeError as exc:
                return k, self._solver_failure(k, S, exc), _columns(states, S.size)
            logs[:, k] = np.asarray(lg, dtype=float).ravel()
            S = np.asarray(S_next, dtype=float).ravel()
            states.append(S)
        return None, None, _columns(states, S.size)

    def _solver_failure(self, k, S, exc) -> SimulationError:
        """The error of a tick whose integration failed, naming the time and the largest state."""
        lay, h = self.layout, self.layout.h
        sim = self.system.diagram.sim
        text = str(exc)
        found = re.search(r'\w+ returned "?\w+"?', text)
        reason = found.group(0) if found else (text.strip().splitlines() or [type(exc).__name__])[-1]
        where = ""
        if lay.n_x:
            x = np.abs(np.asarray(S, dtype=float)[:lay.n_x])
            i = int(np.nanargmax(np.where(np.isfinite(x), x, np.inf)))
            block, what = lay.names[i] if i < len(lay.names) else ("?", f"x[{i}]")
            where = f"; the largest continuous state at t = {k * h:.6g} s is block '{block}', {what} = {S[i]:.6g}"
        return SimulationError(f"solver {sim.solver} failed on the tick from t = {k * h:.6g} s to "
                               f"{(k + 1) * h:.6g} s ({reason}){where}; the samples before t = {k * h:.6g} s are kept "
                               f"(a diverging model? with rk4 the divergence check names the signal)")

    def _check(self, logs, states, k0, bound, logs_ok: bool = False):
        """First bad (tick, block, signal, value) in this chunk, or None (``logs_ok``: the logs
        are known to be good, checked as the C loop wrote them)."""
        lay = self.layout
        best = None
        if (logs_ok or _all_within(logs, bound)) and (states is None or _all_within(states, bound)):
            return None
        states = np.zeros((lay.n_state, 0)) if states is None else states
        bad_log = ~np.isfinite(logs) | (np.abs(logs) > bound)
        if bad_log.any():
            rows, cols = np.nonzero(bad_log)
            j = int(cols.min())
            row = int(rows[cols == j].min())
            for ref, sl in lay.log:
                if sl.start <= row < sl.stop:
                    elem = "" if (sl.stop - sl.start == 1 and ref.index is None) else f"[{row - sl.start}]"
                    best = (k0 + j, ref.block, f"{ref.port}{elem}" if ref.index is None else f"{ref.port}[{ref.index}]",
                            float(logs[row, j]))
                    break
        bad_state = ~np.isfinite(states) | (np.abs(states) > bound)
        if bad_state.any():
            rows, cols = np.nonzero(bad_state)
            j = int(cols.min())
            # state after tick j belongs to time t_{j+1}
            if best is None or k0 + j + 1 < best[0]:
                row = int(rows[cols == j].min())
                block, what = lay.names[row]
                best = (k0 + j + 1, block, f"state {what}", float(states[row, j]))
        return best


O2_MAX_INSTRUCTIONS = 20_000  # gcc -O2 halves the run time of mid-sized ticks; on huge ones it compiles too slowly


def native_flags(tick: ca.Function) -> tuple[str, ...]:
    """Optimisation level for a tick: -O2 up to O2_MAX_INSTRUCTIONS instructions, -O1 beyond.

    -Og compiles the two-robot ticks (67k-190k instructions) in 20-40 % less gcc time with the
    same results bit for bit, but its run time was not reliably within 10 % of -O1's
    (ch5_two_robots_kbc up to 21 % slower in one measurement, 22 % faster in another), so -O1
    stays; compare with ``bench/compile_bench.py --jit on --runs 3 --large-flags=-Og``."""
    try:
        n = tick.n_instructions()
    except Exception:  # not an SX function
        return ("-O1",)
    return ("-O2",) if n <= O2_MAX_INSTRUCTIONS else ("-O1",)


CHUNK_WALL_S = 0.2  # a compiled chunk runs in C, where Ctrl-C waits: chunks are kept about this short


def _bounded_chunk(m: int, count: int, elapsed: float) -> int:
    """The next chunk length: ``m``, shortened when the chunk of ``count`` ticks just run took
    more than twice :data:`CHUNK_WALL_S` of wall time (so that Ctrl-C is seen within ~0.5 s)."""
    if elapsed <= 2 * CHUNK_WALL_S or count <= 1:
        return m
    return max(1, min(m, int(count * CHUNK_WALL_S / elapsed)))


def _block_failure(t: float, exc: Exception) -> SimulationError:
    """A block's own error during a run as the run's failure, with the time."""
    return exc if isinstance(exc, SimulationError) else SimulationError(f"at t = {t:.6g} s: {exc}")


def _block_outcome(blocks, h: float):
    """(tick, exception) of the first block whose compiled part ended or failed the run, or None."""
    found = []
    for b in blocks.values():
        got = b.native_outcome()
        if got is not None:
            found.append((int(round(got[0] / h)), got[1]))
    return min(found, key=lambda f: f[0]) if found else None


def _columns(vectors: list, n: int) -> np.ndarray:
    """The vectors as the columns of an n x len(vectors) array."""
    return np.stack(vectors, axis=1) if vectors else np.zeros((n, 0))


def _all_within(values: np.ndarray, bound: float) -> bool:
    """Whether every value is finite and within +-bound (two passes, no temporary arrays:
    a NaN makes the extremes NaN, an infinity makes one of them infinite)."""
    if not values.size:
        return True
    lo, hi = float(values.min()), float(values.max())
    return math.isfinite(lo) and math.isfinite(hi) and -bound <= lo and hi <= bound


def _progress(n: int, progress: bool | None, name: str, h: float = 1.0):
    """A progress bar in simulated seconds on stderr: shown from the start with ``progress``
    True, never with False, and with None on a terminal once the run has taken 2 s."""
    if progress is None:
        progress = sys.stderr.isatty() and n > 1
        delay = 2.0
    else:
        delay = 0.0
    if not progress:
        return None
    from tqdm import tqdm
    return tqdm(total=n, unit_scale=h, desc=name, file=sys.stderr, leave=False, smoothing=0.1,
                delay=delay, bar_format="{desc}: {percentage:3.0f}%|{bar}| t = {n:.6g} of {total:.6g} s "
                                        "[{elapsed}<{remaining}]")


def compile_system(system: System, jit: str | None = None) -> CompiledSystem:
    """Compile ``system``: symbolic tick, JIT-compiled to C when possible (``jit``: auto/on/off)."""
    sim = system.diagram.sim
    jit = jit or sim.jit
    t0 = time.perf_counter()
    lay = make_layout(system)
    notes = []
    end = (tick_count(sim.duration, lay.h) - 1) * lay.h
    if sim.duration - end > 1e-9 * max(1.0, sim.duration):
        notes.append(f"duration {sim.duration:g} s is not a multiple of the base tick {lay.h:g} s: "
                     f"the run ends at the last tick, t = {end:.12g} s")
    if not system.symbolic:
        py = [n for n, b in system.blocks.items() if not b.SYMBOLIC]
        builder = TickBuilder(system, lay, NumericAlgebra(system), sim.solver, sim.max_step)
        notes.append(f"interpreted path (slower): plain-Python block(s) {', '.join(py)}")
        for n, b in system.blocks.items():  # an fmu block says why it is not called from the compiled tick
            if not b.SYMBOLIC and b.native_reason:
                notes.append(f"block '{n}' runs through fmpy: {b.native_reason}")
        return CompiledSystem(system, lay, None, builder, "interpreted", time.perf_counter() - t0, notes)
    builder = TickBuilder(system, lay, SymbolicAlgebra(), sim.solver, sim.max_step)
    # the compile cache is looked up by the system's content first: a hit loads the library
    # (or, on the VM, the serialised tick) without building the tick (an SX tick only)
    key = tick_key(system, jit) if builder.method.unrolled else None
    if key is not None:
        warm = _warm_start(system, lay, builder, key, jit, notes, t0)
        if warm is not None:
            return warm
    try:
        # the split form (time-only outputs computed ahead) only serves the C loop
        tick, split = builder.symbolic_ticks(split=jit != "off" and compiler() is not None)
    except SimulationError:
        raise
    except Exception as exc:  # a block's equations failed to build symbolically
        raise SimulationError(f"could not build the step function: {exc}") from exc
    body = tick if split is None else split[0]  # the SX function (the same dependence on W)
    noise = noise_blocks(body, lay)
    path, native, pending = "vm", None, None
    if jit != "off" and builder.method.unrolled:  # an integrator runs on the VM only
        if compiler() is not None:
            # gcc takes long on a large tick: with jit auto it runs in the background, this
            # compiled system runs on the VM (all its runs: no switch in the middle of a run),
            # and a later compile of the same diagram loads the library (the warm start)
            background = jit == "auto" and _instructions(body) > BACKGROUND_MIN_INSTRUCTIONS
            try:
                native = build_native(tick, native_flags(body), split, key,
                                      {"noise": None if noise is None else list(noise)}, background=background)
                if isinstance(native, BackgroundBuild) or native is None:
                    pending, native = native, None
                    notes.append(f"the tick ({_instructions(body):,} instructions) is compiled to C in the background "
                                 + ("(gcc takes long on it)" if pending is not None else "once another such build ends")
                                 + "; these runs use the CasADi VM, a later compile of this diagram the C library")
                else:
                    path = "native"
                if native is not None and native.note:
                    notes.append(native.note)
            except Exception as exc:  # compiler present but failed: fall back, and say so
                if jit == "on":
                    raise SimulationError(f"compilation to C failed: {exc}") from exc
                # the reason goes into the run's notes (printed by `run`, kept in run.json)
                notes.append(f"compilation to C failed, CasADi VM used: {str(exc).strip()[:500]}")
        elif jit == "on":
            raise SimulationError("simulation.jit is 'on' but no C compiler (gcc/cc) was found")
        else:
            notes.append("no C compiler found; CasADi VM used (slower)")
    elif jit != "off":
        notes.append(f"solver {sim.solver} runs on the CasADi VM")
    elif key is not None:  # jit off: the VM runs the tick, kept serialised for the next start
        _store_vm_tick(tick, key)
        store_record(f"vm_{key}", {"format": VM_RECORD_FORMAT, "noise": None if noise is None else list(noise)})
    if native is not None:
        native.uses_noise = noise != ()
    compiled = CompiledSystem(system, lay, tick, builder, path, time.perf_counter() - t0, notes, native)
    compiled.noise = noise
    compiled.pending = pending
    return compiled


#: ticks larger than this compile in the background with jit auto (gcc takes seconds on them)
BACKGROUND_MIN_INSTRUCTIONS = 40_000


def _instructions(fn: ca.Function) -> int:
    try:
        return int(fn.n_instructions())
    except Exception:  # noqa: BLE001 - not an SX function
        return 0


VM_RECORD_FORMAT = 3


def _vm_tick_path(key: str) -> Path:
    return cache_dir() / f"vm_{key}.casadi"


def _store_vm_tick(tick: ca.Function, key: str) -> None:
    """The VM's tick in CasADi's binary form beside its record, checksummed like a library."""
    staged = _vm_tick_path(key).with_name(f".vm_{key}.{os.getpid()}.{uuid.uuid4().hex[:8]}.new")
    try:
        tick.save(str(staged))
        store_library(staged, _vm_tick_path(key))
    except Exception:  # noqa: BLE001 - a cache that cannot be written only costs time later
        staged.unlink(missing_ok=True)


def _warm_start(system, lay, builder, key, jit, notes, t0) -> CompiledSystem | None:
    """The compiled system from the compile cache's record of ``key`` (see
    :func:`~.compiler.tick_key`) without building the tick, or None (no usable record: the
    caller builds it; a damaged record adds a note saying so)."""
    if jit != "off":
        if compiler() is None:
            return None
        native, extra, note = load_native(key)
        if native is None:
            if note:
                notes.append(note)
            return None
        noise = extra.get("noise")
        noise = None if noise is None else tuple(noise)
        native.uses_noise = noise != ()
        compiled = CompiledSystem(system, lay, None, builder, "native", time.perf_counter() - t0, notes, native)
        compiled.noise = noise
        return compiled
    record, note = cached_record(f"vm_{key}")
    if record is None or record.get("format") != VM_RECORD_FORMAT:
        if note:
            notes.append(note)
        return None
    usable, note = cached_library(_vm_tick_path(key))
    if not usable:
        if note:
            notes.append(note)
        return None
    try:
        tick = ca.Function.load(str(_vm_tick_path(key)))
    except Exception:  # noqa: BLE001 - an unreadable entry is rebuilt
        notes.append(f"compile cache entry vm_{key}.casadi could not be read; rebuilt")
        return None
    noise = record.get("noise")
    compiled = CompiledSystem(system, lay, tick, builder, "vm", time.perf_counter() - t0, notes)
    compiled.noise = None if noise is None else tuple(noise)
    return compiled


def compile_target(system: System, jit: str | None = None) -> str:
    """What :func:`compile_system` will make of ``system``, in words for the status line before it
    starts: ``to C (gcc)``, ``for the CasADi VM (...why)`` or ``interpreted (plain-Python blocks)``;
    the same conditions as compile_system (which says after the fact, in ``path``)."""
    from . import solvers

    sim = system.diagram.sim
    jit = jit or sim.jit
    if not system.symbolic:
        return "interpreted (plain-Python blocks)"
    if jit == "off":
        return "for the CasADi VM (jit: off)"
    if not solvers.method(sim.solver).unrolled:
        return f"for the CasADi VM (solver {sim.solver})"
    if compiler() is None:
        return "for the CasADi VM (no C compiler found)"
    return "to C (gcc)"


def simulate(diagram: str | Path | Diagram, overrides: dict | None = None, *, seed: int | None = None,
             progress: bool | None = None, jit: str | None = None, status=None) -> Results:
    """Load (if a path), validate, compile and run a diagram; return its :class:`Results`.

    Metrics declared in the diagram are computed and stored in ``results.metrics``.
    ``status`` (a function of one str) is told of each step before it starts (compiling, running).
    """
    d = diagram if isinstance(diagram, Diagram) else load_checked(diagram, overrides)
    system = build_system(d)
    if status is not None:
        status(f"compiling the step function of {len(system.blocks)} blocks {compile_target(system, jit)}")
    compiled = compile_system(system, jit)
    if status is not None:
        h = compiled.layout.h
        status(f"running {compiled.n_ticks} ticks, t = 0 to {(compiled.n_ticks - 1) * h:g} s ({compiled.path})")
    from .metrics import compute_metrics
    try:
        res = compiled.run(seed=seed, progress=progress)
    except SimulationError as err:  # diverged or failed: the metrics of the samples before
        if err.results is not None:
            try:
                err.results.metrics = compute_metrics(d, err.results)
            except SimulationError:
                pass  # e.g. no sample at all: the results stay without metrics
        raise
    res.metrics = compute_metrics(d, res)
    return res


def compile_diagram(diagram: str | Path | Diagram, overrides: dict | None = None, *,
                    jit: str | None = None) -> CompiledSystem:
    """Load (if a path), build and compile a diagram once; run it as often as needed with
    :meth:`CompiledSystem.run` (each run gives :class:`Results`; metrics are not computed —
    :func:`simulate` does that)."""
    d = diagram if isinstance(diagram, Diagram) else load_checked(diagram, overrides)
    return compile_system(build_system(d), jit)
