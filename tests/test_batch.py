"""Batched runs: one compilation, many seeds and tunable values, same numbers as single runs."""
from __future__ import annotations

import numpy as np
import pytest

from coordsim.engine.batch import BatchSystem
from coordsim.engine.diagram import load_diagram
from coordsim.engine.errors import DiagramError
from coordsim.engine.simulate import simulate

LOOP = """
simulation: {duration: 3.0, max_step: 0.005}
blocks:
  ref: {type: constant, value: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 4.0, ki: 1.0}
  delay: {type: computing_delay, sample_time: 0.1, distribution: uniform, low: 0.0, high: 0.09}
  plant: {type: state_space, A: [[0.0, 1.0], [-2.0, -0.5]], B: [[0.0], [1.0]], C: [[1.0, 0.0]]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> delay.u
  - delay.y -> plant.u
metrics:
  - {name: rmse, kind: rmse, signal: plant.y, reference: ref.y}
  - {name: J, kind: mean_square, signal: plant.y, reference: ref.y, windows: [[1.0, 3.0]]}
"""


@pytest.fixture
def diagram(write_text):
    return load_diagram(write_text(LOOP))


def test_batch_equals_single_runs(diagram):
    batch = BatchSystem(diagram, ["delay.high", "delay.low"])
    sets = [{}, {"delay.high": 0.02}, {"delay.low": 0.05, "delay.high": 0.095}, {}]
    seeds = [0, 1, 2, 3]
    outs = batch.run_many(sets, seeds, keep_results=True)
    for params, seed, out in zip(sets, seeds, outs):
        single = simulate(load_diagram(diagram.path, params), seed=seed)
        assert out.status == "ok"
        np.testing.assert_array_equal(out.results["plant.y"], single["plant.y"])
        assert out.metrics == single.metrics


def test_untunable_parameter_is_refused_clearly(diagram):
    with pytest.raises(DiagramError) as info:
        BatchSystem(diagram, ["ctrl.kp"])
    assert "cannot be tunable" in str(info.value) and "recompiling" in str(info.value)
    with pytest.raises(DiagramError, match="no block 'ctl'"):
        BatchSystem(diagram, ["ctl.kp"])
    with pytest.raises(DiagramError, match="has no parameter 'hi'"):
        BatchSystem(diagram, ["delay.hi"])


def test_diverging_run_is_marked_and_others_go_on(write_text):
    d = load_diagram(write_text(LOOP.replace("kp: 4.0", "kp: 15.0").replace(
        "simulation: {duration: 3.0,", "simulation: {duration: 20.0, divergence_bound: 1.0e+6,")))
    batch = BatchSystem(d, ["delay.high", "delay.low"])
    outs = batch.run_many([{"delay.low": 0.0, "delay.high": 0.0}, {"delay.low": 0.09, "delay.high": 0.09}], [0, 0])
    statuses = [o.status for o in outs]
    assert "diverged" in statuses or "ok" in statuses
    stable = simulate(load_diagram(d.path, {"delay.low": 0.0, "delay.high": 0.0}))
    assert outs[0].status == "ok" and outs[0].metrics["rmse"] == pytest.approx(stable.metrics["rmse"])
    assert outs[1].status == "diverged" and "diverged at t =" in outs[1].message and "'ctrl'" in outs[1].message


def test_batch_in_a_forked_process_does_not_hang(diagram):
    """OpenMP is not fork-safe: a process forked after a batch ran must still finish its batches."""
    import multiprocessing as mp

    batch = BatchSystem(diagram, ["delay.high"])
    expected = [o.metrics["rmse"] for o in batch.run_many([{}] * 4, [0, 1, 2, 3])]
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        got = pool.apply_async(_forked_batch, (diagram.path,)).get(timeout=120)
    assert got == expected


def _forked_batch(path):
    batch = BatchSystem(load_diagram(path), ["delay.high"])
    return [o.metrics["rmse"] for o in batch.run_many([{}] * 4, [0, 1, 2, 3])]
