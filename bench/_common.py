"""Shared helpers of the benchmark scripts in bench/ (not a benchmark itself).

Importing this module points COORDSIM_CACHE_DIR at a fresh temporary directory, so every
compile time measured afterwards includes the C compilation (no library from an earlier run).
Import it before anything is compiled.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ["COORDSIM_CACHE_DIR"] = tempfile.mkdtemp(prefix="coordsim-bench-")

from coordsim.engine.build import build_system  # noqa: E402
from coordsim.engine.diagram.reader import load_diagram  # noqa: E402
from coordsim.engine.simulate import compile_system  # noqa: E402


def best_of(fn, repeat):
    """(shortest wall time of ``repeat`` calls of ``fn``, the last call's result)."""
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def compile_diagram(path, overrides=None):
    """Load, build and compile a diagram: (compiled system, compile wall time in s).

    The compile time covers building the system, the symbolic tick and the C library (also one
    that ``compile_system`` left building in the background)."""
    d = load_diagram(path, overrides or {})
    t0 = time.perf_counter()
    compiled = compile_system(build_system(d))
    compiled.wait_native()  # a large tick's C library built in the background: the benchmarks time C
    return compiled, time.perf_counter() - t0


def time_engine(compiled, repeat):
    """Best-of-``repeat`` wall time of ``compiled.run()`` after one warm-up run: (s, results)."""
    compiled.run()  # warm-up: the first call loads the library
    return best_of(compiled.run, repeat)


def print_table(headers, rows, aligns=None):
    """Print a plain-text table; ``aligns`` is a string of 'l'/'r' per column (default: l then r)."""
    cells = [[str(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(headers)]
    aligns = aligns or "l" + "r" * (len(headers) - 1)

    def fmt(row):
        return "  ".join(c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(row, widths, aligns))

    print(fmt(headers))
    print("  ".join("-" * w for w in widths))
    for r in cells:
        print(fmt(r))


def time_tick_loop(compiled, repeat):
    """Diagnostic: best-of-``repeat`` wall time of the native C tick loop alone over the whole
    horizon (no per-chunk divergence check, state copies or results assembly), or None off the
    native path. Not what a user gets from ``run()``; it shows where ``run()`` spends its time."""
    if compiled.path != "native":
        return None
    from coordsim.engine.compiler import draw_noise, initial_state
    sys_, lay = compiled.system, compiled.layout
    n = compiled.n_ticks
    S = initial_state(sys_, lay)
    W = draw_noise(sys_, lay, n, sys_.diagram.sim.seed)
    compiled.native.run(S, 0, n, W, keep_states=False)
    return best_of(lambda: compiled.native.run(S, 0, n, W, keep_states=False), repeat)[0]
