"""End to end through the command line, as a user runs it."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from coordsim.engine.diagram.yamlsrc import load_marked

ROOT = Path(__file__).resolve().parents[2]


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def test_run_prints_metrics_and_writes_results(tmp_path):
    out = tmp_path / "res"
    proc = cli("run", ROOT / "diagrams" / "examples" / "pi_first_order.yaml", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "metrics:" in proc.stdout and "rmse" in proc.stdout
    for name in ("signals.csv", "signals.npz", "metrics.json", "run.json", "diagram.resolved.yaml", "signals.png"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert {r["metric"] for r in metrics} == {"rmse", "final_error"}
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "ok" and "casadi" in run["versions"]


def test_resolved_diagram_runs_again_with_same_result(tmp_path):
    out = tmp_path / "a"
    assert cli("run", ROOT / "diagrams" / "examples" / "pi_first_order.yaml", "-o", out, "--set", "ctrl.kp=2.5").returncode == 0
    again = tmp_path / "b"
    proc = cli("run", out / "diagram.resolved.yaml", "-o", again)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "metrics.json").read_text()) == json.loads((again / "metrics.json").read_text())


def test_set_override_changes_result(tmp_path):
    a = cli("run", ROOT / "diagrams" / "examples" / "pi_first_order.yaml", "-o", tmp_path / "a", "--json")
    b = cli("run", ROOT / "diagrams" / "examples" / "pi_first_order.yaml", "-o", tmp_path / "b", "--json",
            "--set", "ctrl.kp=1.0")
    ma = json.loads(a.stdout.strip().splitlines()[-1])
    mb = json.loads(b.stdout.strip().splitlines()[-1])
    assert ma == json.loads((tmp_path / "a" / "metrics.json").read_text())  # the records of the file
    rmse = [{r["column"]: r["value"] for r in m if r["metric"] == "rmse"} for m in (ma, mb)]
    assert rmse[0] and rmse[0] != rmse[1]


def test_invalid_diagram_exit_code_and_message(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("simulation: {duration: 1}\nblocks:\n  a: {type: gainn, k: 1}\nconnections: []\n")
    for cmd in ("run", "validate"):
        proc = cli(cmd, bad)
        assert proc.returncode == 1
        assert f"{bad}:3:" in proc.stderr and "did you mean 'gain'" in proc.stderr
        assert "Traceback" not in proc.stderr


def test_missing_file_is_a_clear_error(tmp_path):
    proc = cli("run", tmp_path / "nope.yaml")
    assert proc.returncode == 1 and "file not found" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_set_syntax(tmp_path):
    proc = cli("run", ROOT / "diagrams" / "examples" / "pi_first_order.yaml", "--set", "kp3")
    assert proc.returncode == 1 and "--set expects" in proc.stderr


def test_validate_all_bundled_diagrams():
    files = sorted((ROOT / "diagrams").glob("*.yaml")) + sorted((ROOT / "diagrams" / "examples").glob("*.yaml"))
    proc = cli("validate", *files)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count(": ok") == len(files)


def test_graph_writes_svg(tmp_path):
    out = tmp_path / "g.svg"
    proc = cli("graph", ROOT / "diagrams" / "ch7_thermal_pi.yaml", "-o", out)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert text.lstrip().startswith("<?xml") and "boiler" in text


def test_schema_is_valid_and_accepts_bundled_diagrams(tmp_path):
    out = tmp_path / "schema.json"
    assert cli("schema", "-o", out).returncode == 0
    schema = json.loads(out.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for f in sorted((ROOT / "diagrams").rglob("*.yaml")):
        errors = list(validator.iter_errors(json.loads(json.dumps(load_marked(f)))))
        assert not errors, f"{f}: {errors[0].message}"
    bad = {"blocks": {"a": {"type": "gain", "k": 1, "bogus": 2}}}
    assert list(validator.iter_errors(bad))


def test_blocks_lists_and_documents():
    proc = cli("blocks")
    assert proc.returncode == 0 and "computed_torque" in proc.stdout
    proc = cli("blocks", "pid")
    assert "parameters:" in proc.stdout and "kp" in proc.stdout


@pytest.mark.parametrize("entry", ["cli", "module"])
def test_entry_points(tmp_path, entry):
    args = ["run", str(ROOT / "diagrams" / "examples" / "multirate.yaml"), "-o", str(tmp_path / "r"), "--no-plot"]
    cmd = [sys.executable, str(ROOT / "cli.py"), *args] if entry == "cli" else [sys.executable, "-m", "coordsim.cli", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


PI_LOOP = """\
simulation: {duration: 1.0, max_step: 1e-2}
blocks:
  ref: {type: step, step_time: 0.2, final: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 2e0, ki: 1.0}
  plant: {type: transfer_function, num: [1.0], den: [0.5, 1.0]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
"""

USER_FNS = """\
import numpy as np
def ok(t, z, u):
    return {"y": np.array([2.0 * u["u"][0]])}
def boom(t, z, u):
    raise RuntimeError("sensor offline")
def wrong(t, z, u):
    return [1.0]
def late(t, z, u):
    if t > 0.45:
        raise RuntimeError("sensor lost")
    return {"y": np.array([2.0 * u["u"][0]])}
"""


def _python_diagram(tmp_path, fn):
    (tmp_path / "fns.py").write_text(USER_FNS)
    return PI_LOOP.replace("  plant:", f"  p: {{type: python, sample_time: 0.1, module: fns.py, outputs_fn: {fn}, "
                                       "inputs: {u: 1}, outputs: {y: 1}}\n  plant:") + "  - ctrl.u -> p.u\n"


@pytest.mark.parametrize("name,text,argv,code,phrases", [
    ("scientific notation is a number", PI_LOOP, [], 0, ["metrics:" if False else "results:"]),
    ("incommensurate sample times", PI_LOOP.replace("sample_time: 0.1, kp", "sample_time: 0.0314159265, kp").replace(
        "  plant:", "  watch: {type: gain, k: 1.0, sample_time: 0.1}\n  plant:") + "  - plant.y -> watch.u\n",
     [], 1, ["no common base tick"]),
    ("infinite duration", PI_LOOP, ["--set", "simulation.duration=.inf"], 1, ["finite number"]),
    ("a run too long to log", PI_LOOP, ["--set", "simulation.duration=1e12"], 1,
     ["ticks of 0.1 s; logging", "more than half of this machine's"]),
    ("too many RK4 substeps", PI_LOOP, ["--set", "simulation.max_step=1e-7"], 1,
     ["max_step 1e-07 s gives 1,000,000 RK4 substeps per base tick of 0.1 s", "solver: cvodes"]),
    ("duration under one sample", PI_LOOP, ["--set", "simulation.duration=0.05"], 1,
     ["duration 0.05 s is shorter than the base tick 0.1 s"]),
    ("duration between ticks", PI_LOOP, ["--set", "simulation.duration=1.05"], 0,
     ["duration 1.05 s is not a multiple of the base tick 0.1 s: the run ends at the last tick, t = 1 s"]),
    ("negative seed", PI_LOOP, ["--seed", "-5"], 1, ["non-negative integer"]),
    ("unwritable output", PI_LOOP, ["-o", "/dev/null/x"], 1, ["-o: '/dev/null' exists and is not a folder"]),
])
def test_bad_runs_are_clear(tmp_path, name, text, argv, code, phrases):
    path = tmp_path / "d.yaml"
    path.write_text(text)
    args = ["run", path, *argv] if "-o" in argv else ["run", path, "-o", tmp_path / "out", *argv]
    proc = cli(*args)
    assert proc.returncode == code, proc.stderr
    for phrase in phrases:
        assert phrase in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr


def test_validate_rejects_what_run_rejects(tmp_path):
    """Incommensurate sample times are found by 'validate' too, not only when a run compiles."""
    path = tmp_path / "d.yaml"
    path.write_text(PI_LOOP.replace("sample_time: 0.1, kp", "sample_time: 0.0314159265, kp").replace(
        "  plant:", "  watch: {type: gain, k: 1.0, sample_time: 0.1}\n  plant:") + "  - plant.y -> watch.u\n")
    proc = cli("validate", path)
    assert proc.returncode == 1 and "no common base tick" in proc.stdout + proc.stderr


@pytest.mark.parametrize("fn,code,phrase", [
    ("ok", 0, "interpreted path"),
    ("boom", 2, "fns.py:boom) at t = 0 s: raised RuntimeError: sensor offline"),
    ("wrong", 2, "must return a dict"),
    ("late", 2, "fns.py:late) at t = 0.5 s: raised RuntimeError: sensor lost"),
])
def test_python_block_without_update_and_user_errors(tmp_path, fn, code, phrase):
    path = tmp_path / "d.yaml"
    path.write_text(_python_diagram(tmp_path, fn))
    proc = cli("run", path, "-o", tmp_path / "out", "--no-plot")
    assert proc.returncode == code, proc.stderr
    assert phrase in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr


def test_usage_errors_and_unknown_block_type_exit_1():
    assert cli("run").returncode == 1
    assert cli("run", "x.yaml", "--jit", "maybe").returncode == 1
    proc = cli("blocks", "gian")
    assert proc.returncode == 1 and "did you mean 'gain'" in proc.stderr


def test_a_failing_run_keeps_the_samples_before_the_failure(tmp_path):
    """A block failing mid-run: the samples before it are written, marked failed, replacing an
    earlier run's results in the same folder."""
    path = tmp_path / "d.yaml"
    out = tmp_path / "out"
    path.write_text(_python_diagram(tmp_path, "ok"))
    assert cli("run", path, "-o", out, "--no-plot").returncode == 0
    path.write_text(_python_diagram(tmp_path, "late"))
    proc = cli("run", path, "-o", out, "--no-plot")
    assert proc.returncode == 2 and "partial results up to t = 0.4 s written" in proc.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "failed" and "sensor lost" in run["error"] and run["ticks"] == 5
    assert len((out / "signals.csv").read_text().splitlines()) == 1 + 5


@pytest.mark.parametrize("example", ["subdiagram.yaml", "python_block.yaml"])
def test_resolved_diagram_of_sub_diagrams_and_file_parameters_runs_again(tmp_path, example):
    """The flattened names (axis1/ctrl) and relative files (module: x.py) of the resolved file
    load again from the results folder, and give the same samples."""
    first, again = tmp_path / "first", tmp_path / "again"
    src = ROOT / "diagrams" / "examples" / example
    assert cli("run", src, "-o", first, "--no-plot", "--set", "simulation.duration=1").returncode == 0
    proc = cli("run", first / "diagram.resolved.yaml", "-o", again, "--no-plot")
    assert proc.returncode == 0, proc.stderr
    assert (first / "signals.csv").read_text() == (again / "signals.csv").read_text()


PART = """\
blocks:
  ctrl: {type: pid, sample_time: 0.1, kp: 3.0}
  plant: {type: transfer_function, num: [1.0], den: [0.5, 1.0]}
connections:
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
inputs: {r: [ctrl.r]}
outputs: {y: plant.y}
"""


def test_a_sub_diagram_file_validates_on_its_own_and_its_ports_are_checked(tmp_path):
    part = tmp_path / "part.yaml"
    part.write_text(PART)
    proc = cli("validate", part)
    assert proc.returncode == 0 and "ok, a sub-diagram (2 blocks, inputs: r; outputs: y)" in proc.stdout
    part.write_text(PART.replace("outputs: {y: plant.y}", "outputs: {y: plant.yy, z: nope.y}")
                    .replace("inputs: {r: [ctrl.r]}", "inputs: {r: [ctrl.rr]}"))
    err = cli("validate", part).stderr
    assert "part.yaml:7:10: exposed input 'r' -> 'ctrl.rr': block 'ctrl' has no input port 'rr'" in err
    assert "part.yaml:8:11: exposed output 'y' -> 'plant.yy'" in err and "8:24: exposed output 'z' -> 'nope.y'" in err
    # a parent that uses the part (but not its bad outputs) is told about them, at the part's line
    part.write_text(PART.replace("outputs: {y: plant.y}", "outputs: {y: plant.y, z: nope.y}"))
    top = tmp_path / "top.yaml"
    top.write_text("simulation: {duration: 1.0}\nblocks:\n  ref: {type: constant, value: 1.0}\n"
                   "  ax: {type: diagram, file: part.yaml}\nconnections:\n  - ref.y -> ax.r\n")
    proc = cli("validate", top)
    assert proc.returncode == 1 and "part.yaml:8:23: sub-diagram output 'ax.z' -> 'ax/nope.y': no block" in proc.stderr


@pytest.mark.parametrize("argv", [["reproduce", str(ROOT / "diagrams" / "ch3_linear_kbc.yaml")],
                                  ["sweep", str(ROOT / "diagrams" / "examples" / "pi_first_order.yaml"),
                                   "--grid", "ctrl.kp=1,2"]])
def test_an_output_under_a_file_is_refused_before_any_run(tmp_path, argv):
    blocker = tmp_path / "afile"
    blocker.write_text("")
    proc = cli(*argv, "-o", blocker / "out")
    assert proc.returncode == 1 and f"-o: '{blocker}' exists and is not a folder" in proc.stderr
    assert "running" not in proc.stderr


def test_a_flattened_name_cannot_shadow_a_sub_diagram_block(tmp_path):
    path = tmp_path / "flat.yaml"
    path.write_text("coordsim: {flattened: true}\nsimulation: {duration: 1.0}\nblocks:\n"
                    "  ax/ctrl: {type: constant, value: 1.0, sample_time: 0.1}\n"
                    f"  ax: {{type: diagram, file: {ROOT / 'diagrams' / 'examples' / 'parts' / 'servo_loop.yaml'}}}\n"
                    "  ref: {type: constant, value: 1.0}\nconnections:\n  - ref.y -> ax.r\n")
    proc = cli("validate", path)
    assert proc.returncode == 1 and "block 'ax/ctrl' is also the inner block 'ctrl' of sub-diagram 'ax'" in proc.stderr


def test_run_reports_reading_and_block_problems_together(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text("simulation: {duration: 1.0, solvr: rk4}\nblocks:\n"
                    "  ref: {type: constant, value: 1.0, sample_time: 0.1}\n  g: {type: gain, kk: 2.0}\n"
                    "connections: [ref.y -> g.u]\n")
    for command in ("validate", "run"):
        proc = cli(command, path)
        assert proc.returncode == 1
        assert "two.yaml:1:29: unknown key 'solvr' in simulation" in proc.stderr, command
        assert "two.yaml:4:19: block 'g': unknown parameter 'kk' (did you mean 'k'?)" in proc.stderr, command
