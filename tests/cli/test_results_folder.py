"""What a run leaves on disk: files a script can trust, never a mix of two runs, refused
concurrent writers, a full disk named by its file."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from coordsim.engine.results import results_lock

ROOT = Path(__file__).resolve().parents[2]
LOOP = """
name: lock_loop
simulation: {duration: 40.0, seed: 1}
blocks:
  setpoint: {type: square, amplitude: 1.0, period: 4.0, sample_time: 0.01}
  ctrl: {type: pid, sample_time: 0.01, kp: 2.0, ki: 1.0}
  plant: {type: transfer_function, num: [1.0], den: [1.0, 1.0]}
connections:
  - setpoint.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
metrics:
  - {name: e, kind: rmse, signal: plant.y, reference: setpoint.y}
  - {name: undefined, kind: rmse, signal: plant.y, reference: setpoint.y, windows: [[100000, 100001]]}
"""


def _cli(*args, **kw):
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), *map(str, args)], capture_output=True,
                          text=True, **kw)


@pytest.fixture
def loop(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text(LOOP)
    return path


def test_run_json_says_how_the_run_was_asked_for_and_json_has_null_for_nan(loop, tmp_path):
    out = tmp_path / "res"
    r = _cli("run", loop, "-o", out, "--set", "ctrl.kp=3", "--no-plot")
    assert r.returncode == 0, r.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "ok"
    assert run["diagram"] == str(loop.resolve())
    assert run["overrides"] == ["ctrl.kp=3"] and run["command"][:2] == ["coordsim", "run"]
    assert "written_at" in run
    metrics = {r["column"]: r["value"] for r in json.loads((out / "metrics.json").read_text())}
    assert metrics["undefined"] is None  # an empty window: NaN, written as JSON null
    assert not (out / "signals.png").exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_second_writer_into_the_same_folder_is_refused(loop, tmp_path):
    out = tmp_path / "res"
    with results_lock(out):  # as a concurrent run holds it
        r = _cli("run", loop, "-o", out)
    assert r.returncode == 1
    assert "another coordsim process is writing results into" in r.stderr
    assert not (out / "run.json").exists()
    assert _cli("run", loop, "-o", out, "--no-plot").returncode == 0  # free again


def _consistent(out: Path) -> str:
    """'ok' (one complete run, all files of it), 'interrupted' (the samples of one run up to the
    signal, all files of that run, status interrupted), 'incomplete', or raise on a mix."""
    run = json.loads((out / "run.json").read_text())
    if run["status"] == "incomplete":
        return "incomplete"
    assert run["status"] in ("ok", "interrupted"), run
    amplitude = float(run["overrides"][0].split("=")[1])
    npz = np.load(out / "signals.npz")
    csv = np.genfromtxt(out / "signals.csv", delimiter=",", names=True, ndmin=1)
    assert len(npz["t"]) == len(csv) == run["ticks"]
    if run["ticks"]:  # the square wave starts at +amplitude
        assert np.max(npz["setpoint.y"]) == amplitude == np.max(csv["setpointy"])
    resolved = yaml.safe_load((out / "diagram.resolved.yaml").read_text())
    assert resolved["blocks"]["setpoint"]["amplitude"] == amplitude
    if run["status"] == "interrupted":  # by the SIGTERM: written without the plot, an earlier one removed
        assert run["signal"] == "SIGTERM" and not (out / "signals.png").exists(), run
        return "interrupted"
    assert (out / "signals.png").stat().st_mtime >= (out / "signals.csv").stat().st_mtime - 1
    return "ok"


def test_sigterm_at_a_random_point_never_leaves_a_mix(loop, tmp_path):
    out = tmp_path / "res"
    t0 = time.perf_counter()
    assert _cli("run", loop, "-o", out, "--set", "setpoint.amplitude=1").returncode == 0
    full = time.perf_counter() - t0
    rng = random.Random(7)
    seen = {"ok": 0, "interrupted": 0, "incomplete": 0, "killed before writing": 0}
    for trial in range(2, 22):  # 20 trials, each run distinguishable by its amplitude
        before = (out / "run.json").read_text()
        p = subprocess.Popen([sys.executable, str(ROOT / "cli.py"), "run", str(loop), "-o", str(out),
                              "--set", f"setpoint.amplitude={trial}"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
        time.sleep(rng.uniform(0.3, 1.1) * full)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
        state = _consistent(out)
        if state == "ok" and (out / "run.json").read_text() == before:
            state = "killed before writing"
        seen[state] += 1
        assert not [q for q in out.iterdir() if q.name.endswith(".tmp")], "temporary files left behind"
        if p.returncode not in (0,):
            assert p.returncode == 128 + signal.SIGTERM and "terminated" in err, (p.returncode, err)
    print(f"20 SIGTERMs at random points: {seen}")
    assert sum(seen.values()) == 20, seen


def test_a_full_disk_names_the_file_and_leaves_the_folder_marked(loop, tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root and mount permission)")
    try:
        r = _cli("run", loop, "-o", mnt / "res")
        assert r.returncode == 2
        assert "No space left on device" in r.stderr and str(mnt / "res") in r.stderr
        run = json.loads((mnt / "res" / "run.json").read_text())
        assert run["status"] == "incomplete"
        assert not [q for q in (mnt / "res").iterdir() if q.name.endswith(".tmp")]
    finally:
        subprocess.run(["umount", str(mnt)], check=False)
