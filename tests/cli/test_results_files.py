"""A run's results folder read back as a script would: pandas for the CSV, numpy for the NPZ,
json for metrics and run information; and what `coordsim run` says while it works."""
from __future__ import annotations

import datetime
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]

DIAGRAM = """
name: files_check
simulation: {duration: 1.0}
blocks:
  traj: {type: move, start: [0.0, 0.0], end: [1.0, -1.0], t1: 1.0, unit: rad}
  late: {type: unit_delay, sample_time: 0.1, size: 2}
  gain: {type: gain, k: 2.0, size: 2}
connections:
  - traj.y -> late.u
  - late.y -> gain.u
log: [traj.y, late.y, gain.y]
metrics:
  - {name: e0, kind: rmse, signal: "late.y[0]", reference: "traj.y[0]", windows: [[0, 0.5], [5, 6]]}
  - {name: peak, kind: max_abs, signal: gain.y}
  - {name: energy, kind: ise, signal: "traj.y[1]", rule: hold, windows: [[0, 5], [20, 30]], unit: samples}
"""
UNITS = {"t": "s", "traj.y[0]": "rad", "traj.y[1]": "rad", "late.y[0]": "rad", "late.y[1]": "rad",
         "gain.y[0]": "", "gain.y[1]": ""}  # the gain declares no unit: none is made up


def cli(*args, cwd):
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    work = tmp_path_factory.mktemp("files")
    (work / "d.yaml").write_text(DIAGRAM)
    proc = cli("run", "d.yaml", "--set", "gain.k=3", cwd=work)
    assert proc.returncode == 0, proc.stderr
    return work, proc


def test_the_folder_is_named_by_the_diagrams_name(run):
    work, proc = run
    out = work / "results" / "files_check"  # the file is d.yaml: name: decides
    assert (out / "run.json").is_file() and not (work / "results" / "d").exists()
    assert "results: results/files_check/" in proc.stdout


def test_csv_and_npz_have_the_same_columns_with_their_units(run):
    work, _ = run
    out = work / "results" / "files_check"
    csv = pd.read_csv(out / "signals.csv")
    assert list(csv.columns) == [f"{n} [{u}]" if u else n for n, u in UNITS.items()]
    z = np.load(out / "signals.npz")
    assert list(z["columns"]) == list(UNITS) and dict(zip(z["columns"], z["units"])) == UNITS
    assert set(z.files) == set(UNITS) | {"columns", "units"}
    for header, name in zip(csv.columns, UNITS):
        np.testing.assert_array_equal(csv[header].to_numpy(), z[name])
    np.testing.assert_allclose(z["t"], np.arange(11) * 0.1, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(z["gain.y[0]"], 3.0 * z["late.y[0]"])  # the override was applied
    np.testing.assert_array_equal(z["late.y[1]"][1:], z["traj.y[1]"][:-1])  # held one sample


def test_metrics_json_holds_one_record_per_value_with_unit_window_and_element(run):
    work, _ = run
    out = work / "results" / "files_check"

    def no_nan(text):
        raise AssertionError(f"metrics.json holds {text}")

    records = json.loads((out / "metrics.json").read_text(), parse_constant=no_nan)
    keys = ["metric", "kind", "column", "value", "unit", "window", "window_unit", "element", "signal", "reference"]
    assert all(list(r) == keys for r in records)
    table = pd.DataFrame(records).set_index("column")  # a script's table of them
    assert list(table.index) == ["e0@0", "e0@1", "peak[0]", "peak[1]", "energy@0", "energy@1"]
    z = np.load(out / "signals.npz")
    t = z["t"]
    # rmse over [0, 0.5) s and an empty window [5, 6) s: NaN written as null
    e0 = table.loc[["e0@0", "e0@1"]]
    assert list(e0["unit"]) == ["rad", "rad"] and list(e0["window"]) == [[0.0, 0.5], [5.0, 6.0]]
    assert list(e0["window_unit"]) == ["s", "s"] and e0["element"].isna().all()
    assert e0.loc["e0@0", "reference"] == "traj.y[0]" and e0.loc["e0@0", "signal"] == "late.y[0]"
    inside = t < 0.5
    assert e0.loc["e0@0", "value"] == pytest.approx(
        np.sqrt(np.mean((z["late.y[0]"] - z["traj.y[0]"])[inside] ** 2)), rel=1e-12)
    assert records[1]["value"] is None
    # a vector signal: one record per element, the unit of a port that declares none is ""
    for i in (0, 1):
        r = table.loc[f"peak[{i}]"]
        assert r["element"] == i and r["window"] is None and r["unit"] == "" and r["kind"] == "max_abs"
        assert r["value"] == pytest.approx(np.max(np.abs(z[f"gain.y[{i}]"])), rel=1e-12)
    # an integral of a squared error in rad: rad^2*s, windows in samples
    en = table.loc["energy@0"]
    assert en["unit"] == "rad^2*s" and en["window"] == [0.0, 5.0] and en["window_unit"] == "samples"
    h = t[1] - t[0]
    assert en["value"] == pytest.approx(np.sum(z["traj.y[1]"][:5] ** 2) * h, rel=1e-12)
    assert records[-1]["column"] == "energy@1" and records[-1]["value"] is None  # 11 samples: none from 20 on


def test_run_json_says_how_the_run_was_asked_for(run):
    work, _ = run
    info = json.loads((work / "results" / "files_check" / "run.json").read_text())
    assert info["status"] == "ok" and info["overrides"] == ["gain.k=3"]
    assert info["command"] == ["coordsim", "run", "d.yaml", "--set", "gain.k=3"]
    assert info["diagram"] == str((work / "d.yaml").resolve())
    stamp = datetime.datetime.fromisoformat(info["written_at"])
    assert abs((datetime.datetime.now(datetime.timezone.utc) - stamp).total_seconds()) < 600


def test_status_lines_name_each_step_before_it_starts(tmp_path):
    (tmp_path / "d.yaml").write_text(DIAGRAM)
    proc = cli("run", "d.yaml", "-o", "out", "--progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    steps = [line.split()[0] for line in proc.stderr.replace("\r", "\n").splitlines() if line.endswith(" ...")]
    assert steps == ["loading", "compiling", "running", "writing"]
    assert "running 11 ticks, t = 0 to 1 s (native)" in proc.stderr or "(vm)" in proc.stderr
    # the line before compiling says what is made: C, or the CasADi VM and why
    native = "(native)" in proc.stderr
    assert ("compiling the step function of 3 blocks to C (gcc) ..." in proc.stderr) is native
    assert native or "compiling the step function of 3 blocks for the CasADi VM (" in proc.stderr
    vm = cli("run", "d.yaml", "-o", "out", "--progress", "--jit", "off", cwd=tmp_path)
    assert vm.returncode == 0 and "compiling the step function of 3 blocks for the CasADi VM (jit: off) ..." in vm.stderr
    assert "(vm)" in vm.stderr
    assert "t = " in proc.stderr and " of 1.1 s" in proc.stderr  # the bar counts simulated seconds
    quiet = cli("run", "d.yaml", "-o", "out", "-q", cwd=tmp_path)
    assert quiet.returncode == 0 and " ..." not in quiet.stderr and "files_check:" in quiet.stdout
