"""Sweep benchmark: a 10,000-run Monte-Carlo of the Ch. 8 computed-torque loop with a random
computing delay (diagrams/ch8_monte_carlo.yaml, xi ~ U(0, high) drawn at every sample), runs per
second of

  (a) a Python loop over single runs, ``simulate()`` per run (a few hundred runs measured);
  (c) the per-configuration compiled path (compiled once per configuration, a Python loop over
      ``CompiledSystem.run`` for its seeds; a subset, for reference);
  (b) the batched path of ``sweep()`` (one compilation, native batches of runs, OpenMP),

all measured in this run, with the ratio (b)/(a) (target >= 20) and the Monte-Carlo summary of
the sweep (probability of instability and quantiles of J against ``high``).

    python bench/sweep_bench.py [--runs 10000] [--loop 200] [--points 10]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# Measure compilation honestly: no compiled library from an earlier run.
os.environ["COORDSIM_CACHE_DIR"] = tempfile.mkdtemp(prefix="coordsim-bench-")

from coordsim.engine.sweep import sweep as sw
from coordsim.engine.errors import DivergenceError
from coordsim.engine.simulate import simulate

DIAGRAM = ROOT / "diagrams" / "ch8_monte_carlo.yaml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000, help="runs of the batched sweep (default %(default)s)")
    ap.add_argument("--loop", type=int, default=200, help="runs of the simulate() loop (default %(default)s)")
    ap.add_argument("--compiled", type=int, default=500,
                    help="runs of the per-configuration path (default %(default)s)")
    ap.add_argument("--points", type=int, default=10, help="values of cdelay.high (default %(default)s)")
    args = ap.parse_args(argv)

    highs = np.round(np.linspace(0.004, 0.013, args.points), 6).tolist()
    n_seeds = max(1, args.runs // args.points)
    points = sw.grid({"cdelay.high": highs})
    total = n_seeds * len(points)
    print(f"diagram: {DIAGRAM.relative_to(ROOT)}; cdelay.high in {highs[0]:g}..{highs[-1]:g} s "
          f"({len(highs)} values) x {n_seeds} seeds = {total} runs; {os.cpu_count()} cores")

    # (a) simulate() per run: load, build, compile (the C library is cached after the first) and run
    t0 = time.perf_counter()
    loop_metrics = {}
    for k in range(args.loop):
        high, seed = highs[k % len(highs)], k // len(highs)
        try:
            loop_metrics[(k % len(highs), seed)] = simulate(DIAGRAM, {"cdelay.high": high}, seed=seed).metrics["J"]
        except DivergenceError:
            loop_metrics[(k % len(highs), seed)] = None
    t_loop = time.perf_counter() - t0
    rate_a = args.loop / t_loop

    # (c) per-configuration compilation: each configuration compiled once, then a loop over its seeds
    n_c = max(1, args.compiled // 2)
    t0 = time.perf_counter()
    res_c = sw.sweep(DIAGRAM, sw.grid({"cdelay.high": highs[:2]}), seeds=range(n_c), mode="compiled",
                     executor=sw.InlineExecutor(), batch_size=n_c)
    t_c = time.perf_counter() - t0
    rate_c = len(res_c.rows) / t_c

    # (b) the batched path, as sweep() chooses it
    t0 = time.perf_counter()
    res = sw.sweep(DIAGRAM, points, seeds=range(n_seeds))
    t_b = time.perf_counter() - t0
    rate_b = total / t_b
    if res.info["path"] != "batched":
        print(f"error: the sweep did not take the batched path: {res.info['path_detail']}", file=sys.stderr)
        return 1

    # the three paths give the same numbers
    by = {(r["index"], r["seed"]): r for r in res.rows}
    mismatch = 0
    for key, J in loop_metrics.items():
        r = by[key]
        if (J is None) != (r["status"] != "ok") or (J is not None and abs(r["J"] - J) > 1e-12 * max(1e-30, abs(J))):
            mismatch += 1
    for r in res_c.rows:
        b = by[(r["index"], r["seed"])]
        if r["status"] != b["status"] or (r["J"] is not None and abs(r["J"] - b["J"]) > 1e-12 * abs(r["J"])):
            mismatch += 1

    print(f"\n{'path':<44} {'runs':>6} {'seconds':>8} {'runs/s':>9} {'vs (a)':>7}")
    print(f"{'(a) Python loop, simulate() per run':<44} {args.loop:>6} {t_loop:>8.2f} {rate_a:>9.1f} {1:>7.1f}")
    print(f"{'(c) per-configuration compiled path':<44} {len(res_c.rows):>6} {t_c:>8.2f} {rate_c:>9.1f} "
          f"{rate_c / rate_a:>7.1f}")
    print(f"{'(b) batched path (sweep, auto)':<44} {total:>6} {t_b:>8.2f} {rate_b:>9.1f} {rate_b / rate_a:>7.1f}")
    print(f"\n(b) path: {res.info['path_detail']}; {res.info['batches']} native batches")
    print(f"ratio (b)/(a) = {rate_b / rate_a:.1f}x (target >= 20x: {'met' if rate_b / rate_a >= 20 else 'NOT met'}); "
          f"(b)/(c) = {rate_b / rate_c:.1f}x")
    print(f"same numbers on all paths: {'yes' if mismatch == 0 else f'NO ({mismatch} runs differ)'}")
    counts = res.counts()
    print(f"statuses: {counts['ok']} ok, {counts['diverged']} diverged, {counts['error']} error")

    mc = sw.monte_carlo_summary(res, "J", (0.05, 0.5, 0.95))
    print("\nMonte-Carlo: P(unstable) and J [rad^2] over the stable runs, per upper end of xi ~ U(0, high)")
    print(mc.format_table())
    return 0 if mismatch == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
