"""`coordsim validate` wall time of every bundled diagram, each in a fresh Python process.

    python bench/validate_bench.py [--repeat 1] [--cli PATH] [--pythonpath DIR] [DIAGRAM ...]

For each diagram in diagrams/*.yaml and diagrams/examples/*.yaml (or the ones given) it runs
``python cli.py validate DIAGRAM`` as a subprocess, ``--repeat`` times, and prints the wall time
of each run (interpreter start, imports, reading, building, the tick's set-up and the sections'
checks: everything the user waits for), the exit code and whether the time is under the target.
Target: every diagram under 2 s wall.

``--cli``/``--pythonpath`` time another checkout of the tool (e.g. an older commit unpacked
with ``git archive``) to compare. The compile cache (``COORDSIM_CACHE_DIR``) starts empty, as
in every benchmark here; validate compiles no C.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from _common import ROOT, print_table

TARGET_S = 2.0


def bundled() -> list[Path]:
    """The bundled diagrams: diagrams/*.yaml, then diagrams/examples/*.yaml."""
    return sorted((ROOT / "diagrams").glob("*.yaml")) + sorted((ROOT / "diagrams" / "examples").glob("*.yaml"))


def time_validate(diagram: Path, cli: Path, env: dict) -> tuple[float, int, str]:
    """(wall time in s, exit code, last line of stderr) of one ``cli validate diagram`` process."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(cli), "validate", str(diagram)], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    err = (proc.stderr.strip().splitlines() or [""])[-1]
    return wall, proc.returncode, err


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("diagrams", nargs="*", type=Path, help="default: every bundled diagram")
    ap.add_argument("--repeat", type=int, default=1, help="runs per diagram (each a new process)")
    ap.add_argument("--cli", type=Path, default=ROOT / "cli.py", help="the cli.py to run (default: this checkout's)")
    ap.add_argument("--pythonpath", default=None, help="PYTHONPATH for the runs (to time another checkout)")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    if args.pythonpath:
        env["PYTHONPATH"] = args.pythonpath
    diagrams = [d.resolve() for d in args.diagrams] or bundled()
    rows, over, failed = [], 0, 0
    t_all = time.perf_counter()
    for d in diagrams:
        runs = [time_validate(d, args.cli, env) for _ in range(args.repeat)]
        walls = [r[0] for r in runs]
        code, err = runs[-1][1], runs[-1][2]
        best = min(walls)
        met = best < TARGET_S
        over += not met
        failed += code != 0
        name = str(d.relative_to(ROOT)) if d.is_relative_to(ROOT) else str(d)
        rows.append([name, " ".join(f"{w:.2f}" for w in walls), f"{best:.2f}", code,
                     "under" if met else "OVER", err[:60] if code else ""])
        print(f"  {name}: {best:.2f} s", file=sys.stderr, flush=True)
    print(f"coordsim validate, one new Python process per run ({args.cli}); target < {TARGET_S:g} s wall")
    try:
        load = os.getloadavg()[0]
        print(f"machine: {os.cpu_count()} cores, load average {load:.1f} at the end")
    except OSError:
        pass
    print_table(["diagram", "wall s (each run)", "best s", "exit", f"< {TARGET_S:g} s", "error"], rows, "lrrrll")
    print(f"{len(rows)} diagrams in {time.perf_counter() - t_all:.1f} s; {len(rows) - over} under the target, "
          f"{over} over; {failed} exited non-zero")
    print("target met" if over == 0 else "TARGET MISSED")
    return 0 if over == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
