"""End to end through the command line, as a user runs it."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from coordsim.engine.yamlsrc import load_marked

ROOT = Path(__file__).resolve().parents[1]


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
    assert set(metrics) == {"rmse", "final_error"}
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
    assert ma["rmse"] != mb["rmse"]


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
