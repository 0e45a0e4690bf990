"""SIGTERM in the middle of a run, and a crash of a block that runs inside the process.

SIGTERM: the run stops, the samples computed so far are written (run.json ``status:
interrupted``, ``signal: SIGTERM``; no plot, to be gone soon), the process exits 143 -- on the
native, CasADi VM and interpreted paths. Into a folder holding an earlier complete run, a SIGTERM
(or a Ctrl-C) at any point leaves the earlier run, this run's samples so far marked ``interrupted``, a folder
marked ``incomplete`` (a write cut short) or this run complete: never files of two runs under
one ``run.json``.

A segfault in a python block that runs in the process (no ``isolate: true``) ends the process
(that is the default, for speed): Python's fatal-error report says where it died, then the run
names the in-process blocks and says to set ``isolate: true``.
"""
from __future__ import annotations

import csv
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, str(ROOT / "cli.py")]

# 100 RK4 substeps per 0.1 s tick: native chunks that take a while; the duration is set per test
DIAGRAMS = {
    "native": """
        name: nat
        simulation: {duration: DURATION, max_step: 0.001}
        blocks:
          ref: {type: sine, amplitude: AMPLITUDE, frequency: 0.1, sample_time: 0.1}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]], D: [[0.0]]}
        connections: [ref.y -> plant.u]
        log: [ref.y, plant.y]
    """,
    "vm": """
        name: vm
        simulation: {duration: DURATION, max_step: 0.001, jit: "off"}
        blocks:
          ref: {type: sine, amplitude: AMPLITUDE, frequency: 0.1, sample_time: 0.1}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]], D: [[0.0]]}
        connections: [ref.y -> plant.u]
        log: [ref.y, plant.y]
    """,
    "interpreted": """
        name: interp
        simulation: {duration: DURATION, max_step: 0.01}
        blocks:
          ref: {type: sine, amplitude: AMPLITUDE, frequency: 0.1, sample_time: 0.1}
          p: {type: python, sample_time: 0.1, module: user.py, outputs_fn: out, inputs: {u: 1}, outputs: {y: 1}}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]], D: [[0.0]]}
        connections: [ref.y -> p.u, p.y -> plant.u]
        log: [ref.y, p.y, plant.y]
    """,
}
USER = "def out(t, z, u):\n    return {'y': 2.0 * u['u']}\n"


def _diagram(folder: Path, path: str, duration: float, amplitude: float = 1.0) -> Path:
    d = folder / f"{path}.yaml"
    d.write_text(textwrap.dedent(DIAGRAMS[path]).replace("DURATION", repr(duration))
                 .replace("AMPLITUDE", repr(amplitude)))
    (folder / "user.py").write_text(USER)
    return d


def _start(args, cwd: Path) -> subprocess.Popen:
    proc = subprocess.Popen([*CLI, *map(str, args)], cwd=cwd, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, bufsize=1)
    watchdog = threading.Timer(120, proc.kill)  # a run that never shows its marker fails the test, not hangs it
    watchdog.daemon = True
    watchdog.start()
    return proc


def _until(proc, marker: str) -> list[str]:
    said = []
    for line in proc.stdout:
        said.append(line)
        if line.startswith(marker):
            return said
    raise AssertionError("the run ended before '" + marker + "': " + "".join(said)[-2000:])


def _rows(folder: Path) -> list[list[str]]:
    with open(folder / "signals.csv") as f:
        return list(csv.reader(f))


@pytest.mark.parametrize("path", ["native", "vm", "interpreted"])
def test_sigterm_mid_run_writes_the_samples_so_far(tmp_path, path):
    d = _diagram(tmp_path, path, 1.0e6)
    proc = _start(["run", d, "-o", "res", "--progress"], tmp_path)
    said = _until(proc, "running ")
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    out = "".join(said) + proc.stdout.read()
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM, out
    assert "terminated" in out and "Traceback" not in out and "internal error" not in out, out
    run = json.loads((tmp_path / "res" / "run.json").read_text())
    assert run["status"] == "interrupted" and run["signal"] == "SIGTERM" and run["path"] == path, run
    assert run["error"].startswith("terminated (SIGTERM) after ") and run["ticks"] > 0, run
    rows = _rows(tmp_path / "res")[1:]
    assert len(rows) == run["ticks"]  # every sample computed before the signal, and no other
    h = run["base_tick_s"]
    assert [float(r[0]) for r in rows] == pytest.approx([k * h for k in range(len(rows))])
    t = np.array([float(r[0]) for r in rows])
    # the source's samples (its phase 2 pi f t is rounded to ~1e-16 of itself, up to ~1e5 rad here)
    np.testing.assert_allclose([float(r[1]) for r in rows], np.sin(2 * np.pi * 0.1 * t), rtol=0,
                               atol=1e-14 * max(1.0, 2 * np.pi * 0.1 * t[-1]))
    npz = np.load(tmp_path / "res" / "signals.npz")
    assert len(npz["t"]) == run["ticks"]
    assert not (tmp_path / "res" / "signals.png").exists()  # no plot after a SIGTERM
    assert not [q for q in (tmp_path / "res").iterdir() if q.name.endswith(".tmp")]


def _state(out: Path, before: str, sig: signal.Signals) -> str:
    """What a signal left in ``out``: 'earlier run' (untouched), 'interrupted' (this run's samples
    so far), 'incomplete' (a write cut short) or 'complete' (this run, finished); raise on a mix."""
    text = (out / "run.json").read_text()
    run = json.loads(text)
    if text == before:  # (which may be a write cut short by the trial before)
        return "earlier run"
    if run["status"] == "incomplete":
        return "incomplete"
    assert run["status"] in ("ok", "interrupted"), run
    amplitude = float(run["overrides"][0].split("=")[1])
    npz = np.load(out / "signals.npz")
    rows = _rows(out)[1:]
    assert len(npz["t"]) == len(rows) == run["ticks"], run
    ref = np.array([float(r[1]) for r in rows])
    t = np.array([float(r[0]) for r in rows])
    # every sample is this run's: the sine of this run's amplitude
    np.testing.assert_allclose(ref, amplitude * np.sin(2 * np.pi * 0.1 * t), rtol=0,
                               atol=1e-14 * amplitude * max(1.0, 2 * np.pi * 0.1 * t[-1]) if len(t) else 0)
    assert np.array_equal(npz["ref.y"], ref)
    assert yaml.safe_load((out / "diagram.resolved.yaml").read_text())["blocks"]["ref"]["amplitude"] == amplitude
    if run["status"] == "interrupted":
        assert run["signal"] == sig.name and 0 <= run["ticks"] < 100001, run
        return "interrupted"
    assert run["ticks"] == 100001
    return "complete"


def _signals_at_random_points(tmp_path: Path, sig: signal.Signals, trials: int, seed: int) -> dict:
    """``trials`` runs into one folder, each sent ``sig`` at a random time from its start to past
    its end (the run phase is a large part of it: 1e4 s at 100 substeps per tick)."""
    d = _diagram(tmp_path, "native", 1.0e4)
    t0 = time.perf_counter()
    first = subprocess.run([*CLI, "run", d, "-o", "res", "--no-plot", "--set", "ref.amplitude=1"], cwd=tmp_path,
                           capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    full = time.perf_counter() - t0
    rng = random.Random(seed)
    seen = {"earlier run": 0, "interrupted": 0, "incomplete": 0, "complete": 0}
    code = 128 + signal.SIGTERM if sig == signal.SIGTERM else 130
    for trial in range(2, trials + 2):
        before = (tmp_path / "res" / "run.json").read_text()
        p = subprocess.Popen([*CLI, "run", str(d), "-o", "res", "--no-plot", "--set", f"ref.amplitude={trial}"],
                             cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        time.sleep(rng.uniform(0.0, 1.2) * full)
        p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        state = _state(tmp_path / "res", before, sig)
        seen[state] += 1
        # the signal's exit code, or 0 after a complete run; a signal that comes before Python has
        # started the command line ends it Python's way (killed, or a KeyboardInterrupt traceback)
        if state != "earlier run":
            assert p.returncode in (0, code) and "Traceback" not in err, (p.returncode, state, err)
        assert not [q for q in (tmp_path / "res").iterdir() if q.name.endswith(".tmp")]
    print(f"{trials} {sig.name}s over {full:.2f} s runs: {seen}")
    assert sum(seen.values()) == trials
    return seen


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_at_random_points_never_leaves_a_mix(tmp_path, sig):
    _signals_at_random_points(tmp_path, sig, 5, seed=3)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_at_20_random_points_never_leaves_a_mix(tmp_path, sig):
    _signals_at_random_points(tmp_path, sig, 20, seed=11)


SEGV = """
import ctypes

def out(t, z, u):
    if t > 0.45:
        ctypes.string_at(0)  # a segmentation fault in the process that calls it
    return {"y": u["u"]}
"""


def test_a_segfault_in_process_says_where_and_advises_isolate(tmp_path):
    (tmp_path / "user.py").write_text(SEGV)
    (tmp_path / "d.yaml").write_text(textwrap.dedent("""
        simulation: {duration: 1.0}
        blocks:
          ref: {type: constant, value: 1.0, sample_time: 0.1}
          crashy: {type: python, sample_time: 0.1, module: user.py, outputs_fn: out, inputs: {u: 1}, outputs: {y: 1}}
          calm: {type: python, sample_time: 0.1, module: user.py, outputs_fn: out, inputs: {u: 1}, outputs: {y: 1},
                 isolate: true}
        connections: [ref.y -> crashy.u, ref.y -> calm.u]
    """))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    env.setdefault("COORDSIM_CACHE_DIR", str(Path(tempfile.gettempdir()) / f"coordsim-native-{os.getuid()}"))
    proc = subprocess.run([*CLI, "run", "d.yaml", "-o", "res", "--no-plot"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env=env)
    assert proc.returncode == -signal.SIGSEGV, proc.stderr  # the default: in the process, for speed
    err = proc.stderr
    assert "Fatal Python error: Segmentation fault" in err, err
    assert f'File "{tmp_path / "user.py"}", line 6 in out' in err, err  # where it died
    advice = err[err.index("error: the run crashed"):]
    assert "'crashy'" in advice and "'calm'" not in advice and "isolate: true" in advice, advice
    # the crashed process could not remove its isolated child's folder; the next isolated block does
    left = list(tmp.glob("coordsim-isolated-*"))
    assert len(left) == 1, left
    (tmp_path / "d.yaml").write_text((tmp_path / "d.yaml").read_text().replace("ref.y -> crashy.u, ", "")
                                     .replace("  crashy:", "  # crashy:"))
    again = subprocess.run([*CLI, "run", "d.yaml", "-o", "res2", "--no-plot"], cwd=tmp_path, capture_output=True,
                           text=True, timeout=120, env=env)
    assert again.returncode == 2 and "block 'calm'" in again.stderr, again.stderr  # it segfaults in its child
    assert list(tmp.iterdir()) == [], list(tmp.iterdir())


def test_a_run_that_does_not_crash_says_nothing_of_crashes(tmp_path):
    d = _diagram(tmp_path, "interpreted", 1.0)
    proc = subprocess.run([*CLI, "run", d, "-o", "res", "--no-plot"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "crashed" not in proc.stderr and "Fatal" not in proc.stderr, proc.stderr
