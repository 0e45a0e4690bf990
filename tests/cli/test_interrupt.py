"""Ctrl-C (SIGINT) stops a run within a second on the native, CasADi VM and interpreted paths:
exit 130, the samples computed so far written, run.json ``status: interrupted``.

Each path gets 20 trials at random times inside one driver process that calls
``coordsim.cli.main(["run", ...])`` again after each interrupted run (the step function is
compiled once, so a trial costs a fraction of a second), and one trial on a ``cli.py run``
process of its own, which must exit with status 130. The reaction time is measured from the
moment the test sends SIGINT to the wall-clock time the run recorded when it stopped
(run.json ``interrupted_at``); the whole way out (results written) is measured too.
"""
from __future__ import annotations

import csv
import json
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TRIALS = 20

# small diagrams, long durations: still running when the signal comes
DIAGRAMS = {
    # 100 RK4 substeps per 0.1 s tick: native C chunks that take a while, little to compile
    "native": """
        name: nat
        simulation: {duration: 1.0e6, max_step: 0.001}
        blocks:
          ref: {type: sine, amplitude: 1.0, frequency: 0.1, sample_time: 0.1}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]], D: [[0.0]]}
        connections: [ref.y -> plant.u]
        log: [plant.y]
    """,
    "vm": """
        name: vm
        simulation: {duration: 1.0e6, max_step: 0.001, jit: "off"}
        blocks:
          ref: {type: sine, amplitude: 1.0, frequency: 0.1, sample_time: 0.1}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]], D: [[0.0]]}
        connections: [ref.y -> plant.u]
        log: [plant.y]
    """,
    # a python block and a continuous plant: the interpreted path, CasADi calls inside every tick
    "interpreted": """
        name: interp
        simulation: {duration: 1.0e6, max_step: 0.01}
        blocks:
          ref: {type: sine, amplitude: 1.0, frequency: 0.1, sample_time: 0.1}
          p: {type: python, sample_time: 0.1, module: user.py, outputs_fn: out, inputs: {u: 1}, outputs: {y: 1}}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]], D: [[0.0]]}
        connections: [ref.y -> p.u, p.y -> plant.u]
        log: [p.y, plant.y]
    """,
}

DRIVER = """
import sys, time
from coordsim.cli import main
diagram, n = sys.argv[1], int(sys.argv[2])
for i in range(n):
    sys.stdin.readline()  # the test is ready for this trial
    rc = main(["run", diagram, "-o", f"r{i}", "--no-plot", "--progress"])
    print(f"EXIT {i} {rc} {time.time():.6f}", flush=True)
"""


def _folder(tmp_path: Path, path: str) -> Path:
    d = tmp_path / path
    d.mkdir()
    (d / "d.yaml").write_text(textwrap.dedent(DIAGRAMS[path]))
    (d / "user.py").write_text("def out(t, z, u):\n    return {'y': 2.0 * u['u']}\n")
    return d


def _wait_running(proc) -> None:
    """Read the process's merged output up to the status line of a started run."""
    buf = ""
    while True:
        ch = proc.stdout.read(1)
        if not ch:
            raise AssertionError("the run ended before it was interrupted: " + buf[-2000:])
        buf += ch
        if buf.endswith("\n"):
            if buf.rsplit("\n", 2)[-2].startswith("running "):
                return
            if "EXIT" in buf.rsplit("\n", 2)[-2]:
                raise AssertionError("a run ended by itself: " + buf[-2000:])


def _check_folder(folder: Path, path: str) -> int:
    run = json.loads((folder / "run.json").read_text())
    assert run["status"] == "interrupted", run
    assert run["path"] == path
    with open(folder / "signals.csv") as f:
        rows = list(csv.reader(f))[1:]
    assert len(rows) == run["ticks"]  # every sample computed before the signal (none if before the first chunk)
    h = run["base_tick_s"]
    assert [float(r[0]) for r in rows] == pytest.approx([k * h for k in range(len(rows))])
    return run


@pytest.mark.parametrize("path", ["native", "vm", "interpreted"])
def test_ctrl_c_stops_a_run_within_a_second(tmp_path, path):
    rng = random.Random(hash(path) % 1000)
    d = _folder(tmp_path, path)
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, "d.yaml", str(TRIALS)], cwd=d, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, bufsize=0)
    reactions, exits, samples = [], [], []
    t_start = time.monotonic()
    try:
        for i in range(TRIALS):
            proc.stdin.write("go\n")
            proc.stdin.flush()
            _wait_running(proc)
            time.sleep(rng.uniform(0.02, 0.25))
            sent = time.time()
            proc.send_signal(signal.SIGINT)
            line, said = "", []
            while not line.startswith("EXIT"):
                line = proc.stdout.readline()
                assert line, "the driver ended"
                said.append(line)
            _, k, rc, at = line.split()
            assert (int(k), int(rc)) == (i, 130), "".join(said)
            run = _check_folder(d / f"r{i}", path)
            reactions.append(run["interrupted_at"] - sent)
            exits.append(float(at) - sent)
            samples.append(run["ticks"])
    finally:
        proc.kill()
        proc.wait()
    print(f"{path}: {TRIALS} trials, reaction max {max(reactions):.3f} s mean {sum(reactions) / TRIALS:.3f} s; "
          f"results written and main returned: max {max(exits):.3f} s; samples written {min(samples)}..{max(samples)}; "
          f"{time.monotonic() - t_start:.1f} s for the {TRIALS} trials")
    assert max(reactions) < 1.0, reactions
    # and a `coordsim run` process of its own exits with 130
    one = subprocess.Popen([sys.executable, str(ROOT / "cli.py"), "run", "d.yaml", "-o", "alone", "--no-plot",
                            "--progress"], cwd=d, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, bufsize=0)
    _wait_running(one)
    time.sleep(0.2)
    sent = time.time()
    one.send_signal(signal.SIGINT)
    out = one.stdout.read()
    assert one.wait(timeout=30) == 130, out
    assert "interrupted" in out and "Traceback" not in out and "SystemError" not in out, out
    run = _check_folder(d / "alone", path)
    assert run["interrupted_at"] - sent < 1.0
