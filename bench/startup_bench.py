"""Start-up: how long a user waits for the first sign of life.

    python bench/startup_bench.py [--repeat 5]

Measures, warm (one untimed run first, so the byte-code and compile caches are filled):

* ``coordsim --version``: the wall time of the whole command;
* ``coordsim run diagrams/ch7_thermal_pi.yaml``: the wall time to the first line it prints
  on a terminal (stdout and stderr on a pseudo-terminal, as a user sees them: the status line
  ``loading ...``), and for information the time to its first line of stdout when not on a
  terminal (the run summary, printed once the results are written) and its whole wall time.

Target: each of the two first figures under 1 s (median of ``--repeat`` runs).
"""
from __future__ import annotations

import argparse
import os
import pty
import select
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 1.0


def coordsim_command() -> list[str]:
    """The installed ``coordsim`` script next to this Python, else ``python cli.py``."""
    script = Path(sys.executable).with_name("coordsim")
    return [str(script)] if script.exists() else [sys.executable, str(ROOT / "cli.py")]


def time_whole(args: list[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({proc.returncode}): {proc.stderr}")
    return wall


def time_first_line_on_terminal(args: list[str], cwd: str) -> tuple[float, str, float]:
    """(seconds to the first complete line on the terminal, that line, seconds to the exit)."""
    master, slave = pty.openpty()
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=slave, stderr=slave, cwd=cwd, close_fds=True)
    os.close(slave)
    buf, first, first_t = b"", None, None
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            proc.kill()
            raise SystemExit(f"{' '.join(args)}: no output for 60 s")
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            chunk = b""
        if not chunk:
            break
        buf += chunk
        if first is None and b"\n" in buf:
            first_t = time.perf_counter() - t0
            first = buf.split(b"\n", 1)[0].decode(errors="replace").strip()
    rc = proc.wait()
    wall = time.perf_counter() - t0
    os.close(master)
    if rc != 0:
        raise SystemExit(f"{' '.join(args)} failed ({rc}): {buf.decode(errors='replace')}")
    return first_t, first, wall


def time_first_stdout_line(args: list[str], cwd: str) -> float:
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            cwd=cwd)
    proc.stdout.readline()
    first = time.perf_counter() - t0
    proc.stdout.read()
    proc.wait()
    return first


def verdict(value: float) -> str:
    return "target met" if value < TARGET_S else "TARGET MISSED"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cmd = coordsim_command()
    diagram = str(ROOT / "diagrams" / "ch7_thermal_pi.yaml")
    work = tempfile.mkdtemp(prefix="coordsim-startup-")
    try:
        run = [*cmd, "run", diagram, "-o", str(Path(work) / "out")]
        time_whole([*cmd, "--version"])  # warm: byte-code, page cache
        time_first_line_on_terminal(run, work)  # warm: compile cache
        version = [time_whole([*cmd, "--version"]) for _ in range(args.repeat)]
        terminal = [time_first_line_on_terminal(run, work) for _ in range(args.repeat)]
        piped = [time_first_stdout_line(run, work) for _ in range(args.repeat)]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    v = statistics.median(version)
    first = statistics.median(t for t, _, _ in terminal)
    wall = statistics.median(w for _, _, w in terminal)
    print(f"command: {' '.join(cmd)}; median of {args.repeat} warm runs; load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"coordsim --version                       {v:6.3f} s   (target < {TARGET_S:g} s: {verdict(v)})")
    print(f"coordsim run ch7_thermal_pi, first line  {first:6.3f} s   (target < {TARGET_S:g} s: {verdict(first)})"
          f"   first line: {terminal[0][1]!r}")
    print(f"  first line of stdout when piped        {statistics.median(piped):6.3f} s   (the summary, after writing)")
    print(f"  whole run                              {wall:6.3f} s")
    return 0 if v < TARGET_S and first < TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
