"""Batched runs: one compilation, many seeds and tunable values, same numbers as single runs."""
from __future__ import annotations

import numpy as np
import pytest

from coordsim.engine.batch import BatchSystem
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.errors import DiagramError
from coordsim.engine.simulate import simulate



@pytest.fixture
def diagram(write_text, delay_loop_text):
    return load_diagram(write_text(delay_loop_text))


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
    # computing_delay checks loss_probability <= 1 in its setup: a symbol has no truth value
    with pytest.raises(DiagramError) as info:
        BatchSystem(diagram, ["delay.loss_probability"])
    assert "cannot be tunable" in str(info.value) and "recompiling" in str(info.value)
    with pytest.raises(DiagramError, match="no block 'ctl'"):
        BatchSystem(diagram, ["ctl.kp"])
    with pytest.raises(DiagramError, match="has no parameter 'hi'"):
        BatchSystem(diagram, ["delay.hi"])


def test_diverging_run_is_marked_and_others_go_on(write_text, delay_loop_text):
    d = load_diagram(write_text(delay_loop_text.replace("kp: 4.0", "kp: 15.0").replace("duration: 3.0", "duration: 20.0")))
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
