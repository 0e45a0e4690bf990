"""`coordsim validate` wall time of every bundled diagram, each in a fresh Python process.

    python bench/validate_bench.py [--repeat 2] [--cli PATH] [--pythonpath DIR] [DIAGRAM ...]

For each diagram in diagrams/*.yaml and diagrams/examples/*.yaml (or the ones given) it runs
``python cli.py validate DIAGRAM`` as a subprocess ``--repeat`` times and prints, per run, the
wall time (interpreter start, imports, reading, building, the tick's set-up and the sections'
checks: everything the user waits for) and the CPU time of the process (user + system; on a
machine shared with other work the wall time is larger by the wait for a core), the exit code
and whether the wall time is under the target. Target: every diagram under 2 s wall, cold and warm.

Each diagram gets its own new, empty cache folder (``COORDSIM_CACHE_DIR``): its first run is
what a new user waits for ("cold": every block's symbolic functions built, and written to the
folder); the later runs of the same diagram read them there ("warm": a second ``validate``,
``run`` after ``validate``). Both are printed: "first" the cold run, "again" the best of the
warm ones. The machine's load average is printed before and after (on a shared machine the
wall time includes the wait for a core; the CPU time does not). With ``PYTHONDONTWRITEBYTECODE``
set, every process also compiles the project's Python sources (no ``__pycache__``), and the
output says so. ``--cli``/``--pythonpath`` time another checkout of the tool (e.g. an older
commit unpacked with ``git archive``) to compare; ``--workers 1`` times validate without its
worker processes (the sections' checks and a reproduction's cases are otherwise shared among
one forked worker per core).
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import ROOT, print_table

TARGET_S = 2.0


def bundled() -> list[Path]:
    """The bundled diagrams: diagrams/*.yaml, then diagrams/examples/*.yaml."""
    return sorted((ROOT / "diagrams").glob("*.yaml")) + sorted((ROOT / "diagrams" / "examples").glob("*.yaml"))


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def time_validate(diagram: Path, cli: Path, env: dict) -> tuple[float, float, int, str]:
    """(wall s, CPU s, exit code, last line of stderr) of one ``cli validate diagram`` process."""
    c0, t0 = _children_cpu(), time.perf_counter()
    proc = subprocess.run([sys.executable, str(cli), "validate", str(diagram)], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    err = (proc.stderr.strip().splitlines() or [""])[-1]
    return wall, cpu, proc.returncode, err


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("diagrams", nargs="*", type=Path, help="default: every bundled diagram")
    ap.add_argument("--repeat", type=int, default=2, help="runs per diagram, each a new process (>= 1)")
    ap.add_argument("--cli", type=Path, default=ROOT / "cli.py", help="the cli.py to run (default: this checkout's)")
    ap.add_argument("--pythonpath", default=None, help="PYTHONPATH for the runs (to time another checkout)")
    ap.add_argument("--workers", type=int, default=None,
                    help="COORDSIM_WORKERS for the runs (1: every check in the validating process itself)")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    if args.workers is not None:
        env["COORDSIM_WORKERS"] = str(args.workers)
    if args.pythonpath:
        env["PYTHONPATH"] = args.pythonpath
    diagrams = [d.resolve() for d in args.diagrams] or bundled()
    rows, over, failed = [], [0, 0], 0
    t_all = time.perf_counter()
    load0 = os.getloadavg()
    for d in diagrams:
        folder = tempfile.mkdtemp(prefix="coordsim-validate-bench-")  # empty: the first run is cold
        try:
            runs = [time_validate(d, args.cli, {**env, "COORDSIM_CACHE_DIR": folder})
                    for _ in range(max(1, args.repeat))]
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        first, again = runs[0], (min(runs[1:]) if len(runs) > 1 else None)
        code, err = runs[-1][2], runs[-1][3]
        failed += code != 0
        name = str(d.relative_to(ROOT)) if d.is_relative_to(ROOT) else str(d)
        row = [name, f"{first[0]:.2f}", f"{first[1]:.2f}"]
        over[0] += first[0] >= TARGET_S
        if again is not None:
            row += [f"{again[0]:.2f}", f"{again[1]:.2f}"]
            over[1] += again[0] >= TARGET_S
        marks = ["under" if r[0] < TARGET_S else "OVER" for r in ([first] + ([again] if again else []))]
        rows.append(row + [code, " / ".join(marks), err[:50] if code else ""])
        print(f"  {name}: " + ", ".join(f"{r[0]:.2f} s ({r[1]:.2f} s CPU)" for r in runs), file=sys.stderr, flush=True)
    print(f"coordsim validate, one new Python process per run ({args.cli}); target < {TARGET_S:g} s wall")
    load1 = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load average (1/5/15 min) {'/'.join(f'{v:.1f}' for v in load0)} at the "
          f"start, {'/'.join(f'{v:.1f}' for v in load1)} at the end (the wall time of a run includes its wait for a "
          f"core; CPU is user + system time)")
    print(f"worker processes for the sections' checks: {env.get('COORDSIM_WORKERS') or 'one per core'} "
          f"(COORDSIM_WORKERS); CPU counts the workers too")
    if env.get("PYTHONDONTWRITEBYTECODE"):
        print("PYTHONDONTWRITEBYTECODE is set: every run also compiles the project's Python sources")
    heads = ["diagram", "first (cold) wall s", "first CPU s"] + (["again (warm) wall s", "again CPU s"]
                                                                  if args.repeat > 1 else [])
    print_table(heads + ["exit", f"< {TARGET_S:g} s", "error"], rows, "l" + "r" * (len(heads) - 1) + "rll")
    print(f"{len(rows)} diagrams in {time.perf_counter() - t_all:.1f} s; over the target: {over[0]} on the first run"
          + (f", {over[1]} on the runs again" if args.repeat > 1 else "") + f"; {failed} exited non-zero")
    met = over[0] == 0 and over[1] == 0  # the cold run counts: it is what a new user sees
    print("target met" if met else "TARGET MISSED")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
