"""`coordsim sweep --resume` after the command was killed in the middle of a sweep.

The CLI runs as a separate process and is killed with SIGKILL once some Parquet parts exist;
`--resume` then finishes the sweep, and every run is in the table exactly once, with the
numbers of single runs.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import coordsim
import pytest
from coordsim.engine.sweep import results_store as rs
from coordsim.engine.simulate import simulate

MC = Path(coordsim.__file__).parent / "diagrams" / "ch8_monte_carlo.yaml"


def _sweep_cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "coordsim.cli", "sweep", str(MC), "--grid", "cdelay.high=0.006,0.012",
            "--seeds", "0:399", "--batch-size", "16", "-o", str(out), "-q", *extra]


def test_resume_after_the_cli_was_killed_mid_sweep(tmp_path):
    out = tmp_path / "res"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(_sweep_cmd(out), cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    t0 = time.monotonic()
    try:
        while len(list(out.glob("part-*.parquet"))) < 5:
            assert proc.poll() is None, "the sweep ended before it could be interrupted:\n" + proc.stdout.read().decode()
            assert time.monotonic() - t0 < 120, "no part files appeared"
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    before = rs.read_rows(out)
    print(f"killed after {time.monotonic() - t0:.1f} s with {len(before)} of 800 runs stored")
    assert 5 * 16 <= len(before) < 800 and len(before) % 16 == 0  # whole units only, and not all of them

    done = subprocess.run(_sweep_cmd(out, "--resume", "--csv"), check=False, cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{len(before)} from an earlier run" in done.stdout
    rows = rs.read_rows(out)
    ids = [r["run_id"] for r in rows]
    assert len(ids) == 800 and len(set(ids)) == 800
    assert sorted(ids) == sorted(f"{i}:{s}" for i in range(2) for s in range(400))
    assert {r["run_id"]: r["J"] for r in rows if r["run_id"] in {b["run_id"] for b in before}} == {
        b["run_id"]: b["J"] for b in before}  # what was stored before the kill is kept as it was
    # the CSV of the whole table, and the numbers of single runs
    assert len((out / "sweep.csv").read_text().splitlines()) == 801
    by_id = {r["run_id"]: r for r in rows}
    resumed = sorted(set(ids) - {b["run_id"] for b in before})
    for rid in ("0:0", "0:399", "1:7", "1:398", resumed[0], resumed[-1]):
        r = by_id[rid]
        i, seed = (int(x) for x in rid.split(":"))
        high = (0.006, 0.012)[i]
        assert r["cdelay.high"] == high
        try:
            single = simulate(MC, {"cdelay.high": high}, seed=seed)
            assert r["status"] == "ok" and r["J"] == pytest.approx(single.metrics["J"], rel=1e-12)
        except coordsim.engine.errors.DivergenceError as exc:
            assert r["status"] == "diverged" and r["diverged_at_s"] == pytest.approx(exc.time)


def test_resume_refuses_another_sweep_in_the_folder(tmp_path):
    out = tmp_path / "res"
    def cmd(seeds, *extra):
        return [sys.executable, "-m", "coordsim.cli", "sweep", str(MC), "--grid", "cdelay.high=0.006",
                "--seeds", seeds, "-o", str(out), "-q", *extra]

    assert subprocess.run(cmd("0:2"), check=False, cwd=tmp_path, capture_output=True, timeout=300).returncode == 0
    other = subprocess.run(cmd("0:3", "--resume"), check=False, cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)
    assert other.returncode == 1 and "holds another sweep" in other.stderr
    assert len(rs.read_rows(out)) == 3
