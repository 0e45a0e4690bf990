"""The written form of metrics: one record per value (metrics.json) and the same values as a
sweep's columns, named alike; units of the values from the kinds."""
from __future__ import annotations

import json

import numpy as np
import pytest

from coordsim.engine.metrics import metric_column, value_unit
from coordsim.engine.simulate import simulate
from coordsim.engine.sweep import sweep as sw

# a vector signal (2 elements, in rad) under several windows, and a scalar in m/s
DIAGRAM = """
name: records
simulation: {duration: 2.0}
blocks:
  q: {type: move, start: [0.0, 1.0], end: [1.0, -1.0], t1: 2.0, unit: rad}
  v: {type: constant, value: 3.0}
  late: {type: unit_delay, sample_time: 0.1, size: 2}
connections:
  - q.y -> late.u
log: [q.y, late.y, v.y]
metrics:
  - {name: lag, kind: max_abs, signal: late.y, reference: q.y, windows: [[0, 1], [1, 2.05]]}
  - {name: ms, kind: mean_square, signal: late.y, reference: q.y}
  - {name: iae, kind: iae, signal: "late.y[1]", reference: "q.y[1]", windows: [[0, 1], [1, 2.05]]}
  - {name: over, kind: overshoot, signal: "q.y[0]", windows: [[0, 2.05]]}
"""


def test_units_of_the_kinds():
    assert [value_unit(k, "rad") for k in ("rmse", "mean_square", "iae", "ise", "overshoot", "rise_time")] == [
        "rad", "rad^2", "rad*s", "rad^2*s", "%", "s"]
    assert value_unit("mean_square", "m/s") == "(m/s)^2" and value_unit("iae", "m/s") == "(m/s)*s"
    assert value_unit("ise", "") == "s" and value_unit("rmse", "") == ""
    assert [metric_column("J", w, e) for w, e in ((None, None), (None, 1), (2, None), (2, 1))] == [
        "J", "J[1]", "J@2", "J@2[1]"]


def test_records_of_windows_and_elements_and_the_sweep_columns_agree(write_text, tmp_path):
    path = write_text(DIAGRAM, "records.yaml")
    res = simulate(path)
    res.write(tmp_path / "out", plot=False)
    records = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert records == res.metric_records()
    by = {r["column"]: r for r in records}
    assert list(by) == ["lag@0[0]", "lag@0[1]", "lag@1[0]", "lag@1[1]", "ms[0]", "ms[1]", "iae@0", "iae@1", "over"]
    t, q, late = res.t, res["q.y"], res["late.y"]
    for k, (lo, hi) in enumerate(((0, 1), (1, 2.05))):
        inside = (t >= lo - 1e-9) & (t < hi - 1e-9)
        for i in (0, 1):
            r = by[f"lag@{k}[{i}]"]
            assert (r["window"], r["element"], r["unit"]) == ([lo, hi], i, "rad")
            assert r["value"] == pytest.approx(np.max(np.abs(late[inside, i] - q[inside, i])), rel=1e-12)
    assert by["ms[1]"]["window"] is None and by["ms[1]"]["unit"] == "rad^2"
    assert by["ms[1]"]["value"] == pytest.approx(np.mean((late[:, 1] - q[:, 1]) ** 2), rel=1e-12)
    assert by["iae@1"]["unit"] == "rad*s" and by["iae@1"]["element"] is None
    assert by["over"]["unit"] == "%" and by["over"]["window"] == [0.0, 2.05]

    table = sw.sweep(path, [{}], executor=sw.InlineExecutor(), results_dir=tmp_path / "sweep")
    row = table.rows[0]
    assert row["status"] == "ok"
    for column, r in by.items():  # the sweep's row: the same values under the same names
        assert row[column] == pytest.approx(r["value"], rel=1e-12, abs=0), column
    # and what each column holds, as the run's records without the value, in the folder's _sweep.json
    described = json.loads((tmp_path / "sweep" / "_sweep.json").read_text())["metrics"]
    assert described == table.info["metric_columns"]
    assert described == [{k: v for k, v in r.items() if k != "value"} for r in records]
