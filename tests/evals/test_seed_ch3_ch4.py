"""The seed's Ch. 3 and Ch. 4 experiments (diagrams/ch3_*_kbc.yaml, ch4_predictor_*.yaml).

Qualitative claims that must hold whatever the exact figures: the KBC lowers the RMS tracking
error on the linear plant (odd horizons) and on the arm (exact and inexact inertia); the
neural predictor with the stored-activation gradient predicts Eq. 4.48/4.49 within 5 % after
4000 samples and clearly beats Eq. 4.8-4.11 read literally; on the arm, updating mode beats
training-operation mode after the switch. Plus consistency checks of the diagrams' choices.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.reproduce.reproduce import _cases
from coordsim.engine.simulate import simulate

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
LINEAR_KBC = DIAGRAMS / "ch3_linear_kbc.yaml"
ROBOT_KBC = DIAGRAMS / "ch3_robot_kbc.yaml"
PRED_LINEAR = DIAGRAMS / "ch4_predictor_linear.yaml"
PRED_NONLINEAR = DIAGRAMS / "ch4_predictor_nonlinear.yaml"
PRED_ROBOT = DIAGRAMS / "ch4_predictor_robot.yaml"
ALL = (LINEAR_KBC, ROBOT_KBC, PRED_LINEAR, PRED_NONLINEAR, PRED_ROBOT)

# Table 4.1's windows as metric indices: 0-500, 1000-1500, 2500-3000, 3500-4000, 4500-5000
W_FIRST, W_4000, W_FROZEN = 0, 3, 4
REL = [f"rel_y{j}_d{d}" for d in range(1, 6) for j in (1, 2)]


def linear_horizon(d: int) -> dict:
    return {"traj.parameters": {"d": d}, "stp_ratio.d": d, "stp_affine.d": d}


@pytest.fixture(scope="module")
def linear_kbc():
    return simulate(LINEAR_KBC)


@pytest.fixture(scope="module")
def robot_kbc():
    return simulate(ROBOT_KBC)


@pytest.fixture(scope="module")
def pred_linear():
    return simulate(PRED_LINEAR)


@pytest.fixture(scope="module")
def pred_robot():
    return simulate(PRED_ROBOT)


# ---------------------------------------------------------------------------------------
# Ch. 3: knowledge-based controller


def test_linear_p_loop_is_stable_with_the_oscillatory_pole():
    """u = Kp (y - y_r) on A y = B u: characteristic polynomial A - Kp B (B starts at z^-1)."""
    d = load_diagram(LINEAR_KBC)
    plant, servo = d.block("plant_none").params, d.block("servo_none").params
    a = np.asarray(plant["a"], float)
    b = np.concatenate([[0.0], np.asarray(plant["b"], float)])
    kp = -float(servo["sign"]) * float(servo["kp"])       # u = -sign*kp*y + ...
    poles = np.roots(a - kp * b)
    assert np.all(np.abs(poles) < 1.0)
    assert np.min(poles.real) < -0.9                      # the lightly damped mode near -0.924


def test_linear_kbc_lowers_the_rmse_with_horizon_1(linear_kbc):
    m = linear_kbc.metrics
    assert m["rmse_kbc"] < 0.8 * m["rmse_no_kbc"]
    assert m["rmse_kbc_affine"] < 0.8 * m["rmse_no_kbc"]
    # before start_time the KBC passes y_d through: the loops coincide
    t = linear_kbc.t
    early = t < load_diagram(LINEAR_KBC).block("kbc_ratio").params["start_time"]
    assert np.all(linear_kbc["kbc_ratio.c"][early] == 0.0)
    np.testing.assert_array_equal(linear_kbc["plant_ratio.y"][early], linear_kbc["plant_none.y"][early])


def test_linear_kbc_odd_horizon_works_even_horizon_does_not():
    m3 = simulate(LINEAR_KBC, linear_horizon(3)).metrics
    assert m3["rmse_kbc"] < m3["rmse_no_kbc"]
    m2 = simulate(LINEAR_KBC, linear_horizon(2)).metrics
    assert m2["rmse_kbc"] > 2.0 * m2["rmse_no_kbc"]


def test_robot_kbc_lowers_the_rmse_with_exact_and_inexact_inertia(robot_kbc):
    m = robot_kbc.metrics
    for case in ("exact", "inexact"):
        for joint in ("q1", "q2"):
            plain = m[f"rmse_{joint}_{case}"]
            assert m[f"rmse_{joint}_{case}_kbc"] < 0.8 * plain
            assert m[f"rmse_{joint}_{case}_kbca"] < 0.8 * plain
    assert m["rmse_q1_inexact"] > m["rmse_q1_exact"]      # the inexact H~ degrades the servo
    # the chosen step trajectory makes the servo error of the seed's order (not ~1e-5)
    assert 0.1 < m["rmse_q1_exact"] < 0.3


def _stp_horizons(diagram):
    return {b.name: b.params.get("d", 1) for b in diagram.blocks if b.type == "self_tuning_predictor"}


@pytest.mark.parametrize("path", [LINEAR_KBC, ROBOT_KBC], ids=["linear", "robot"])
def test_kbc_horizon_is_the_same_in_trajectory_and_predictors(path):
    """y_d(k+d) must match the predictors' d in the default run and in every reproduce case."""
    _, cases = _cases(path)
    for overrides in [{}] + [c.overrides for c in cases]:
        d = load_diagram(path, overrides)
        lead = d.block("traj").params["parameters"]["d"]
        horizons = _stp_horizons(d)
        assert horizons and set(horizons.values()) == {lead}, (overrides, horizons)


# ---------------------------------------------------------------------------------------
# Ch. 4: neural predictor


def test_predictor_learns_eq_4_48_and_the_frozen_network_keeps_working(pred_linear):
    m = pred_linear.metrics
    after = np.array([m[k][W_4000] for k in REL])
    first = np.array([m[k][W_FIRST] for k in REL])
    frozen = np.array([m[k][W_FROZEN] for k in REL])
    assert after.max() < 5.0                  # below 5 % after 4000 samples
    assert np.all(after < 0.5 * first)        # it learned
    assert frozen.max() < 5.0                 # time-invariant: training-operation works


def test_stored_gradient_beats_the_literal_update_rule(pred_linear):
    stored = np.array([pred_linear.metrics[k][W_4000] for k in REL])
    literal = simulate(PRED_LINEAR, {"nn.gradient": "literal"}).metrics
    literal = np.array([literal[k][W_4000] for k in REL])
    assert literal.mean() > 3.0 * stored.mean()


def test_predictor_learns_eq_4_49():
    res = simulate(PRED_NONLINEAR)
    after = np.array([res.metrics[k][W_4000] for k in REL])
    frozen = np.array([res.metrics[k][W_FROZEN] for k in REL])
    assert after.max() < 5.0 and frozen.max() < 5.0
    _inside_range(res, load_diagram(PRED_NONLINEAR), "plant.y", "nn")


def test_updating_beats_training_operation_on_the_arm(pred_robot):
    m = pred_robot.metrics
    for joint in ("q1", "q2"):
        for d in (1, 5):
            upd, frozen = np.array(m[f"updating_{joint}_d{d}"]), np.array(m[f"trained_{joint}_d{d}"])
            np.testing.assert_allclose(frozen[:2], upd[:2], rtol=1e-12)   # the same until the switch
            assert np.all(frozen[2:] > 1.5 * upd[2:])                     # after it, frozen fails


def _inside_range(res, diagram, signal, predictor):
    p = diagram.block(predictor).params
    y = res[signal]
    assert np.all(y >= np.asarray(p["y_min"], float)) and np.all(y <= np.asarray(p["y_max"], float))


def test_scaling_ranges_cover_the_outputs(pred_linear, pred_robot):
    _inside_range(pred_linear, load_diagram(PRED_LINEAR), "plant.y", "nn")
    _inside_range(pred_robot, load_diagram(PRED_ROBOT), "arm.q", "nn_updating")


@pytest.mark.parametrize("path,predictors", [(PRED_LINEAR, ["nn"]), (PRED_NONLINEAR, ["nn"]),
                                             (PRED_ROBOT, ["nn_updating", "nn_trained"])],
                         ids=["linear", "nonlinear", "robot"])
def test_relative_error_span_is_the_predictor_range(path, predictors):
    """rel = 100 e / span is Eq. 4.16-4.17 only if span = y_max - y_min of the predictor."""
    d = load_diagram(path)
    span = np.asarray(d.block("span").params["value"], float)
    for name in predictors:
        p = d.block(name).params
        width = np.asarray(p["y_max"], float) - np.asarray(p["y_min"], float)
        np.testing.assert_allclose(span, np.tile(width, p["horizon"]))
    if path == PRED_ROBOT:
        np.testing.assert_allclose(np.asarray(d.block("span2").params["value"], float), width)


# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", ALL, ids=[p.stem for p in ALL])
def test_reproduce_figures_name_existing_metrics(path):
    d = load_diagram(path)
    windows = {m.name: len(m.windows) for m in d.metrics}
    _, cases = _cases(path)
    assert cases
    for case in cases:
        load_diagram(case.diagram, case.overrides)         # the overrides are valid
        for fig in case.figures:
            if "metric" not in fig:  # a figure of a state trajectory or of the linearised loop
                assert "state" in fig or "analysis" in fig, fig
                continue
            assert fig["metric"] in windows, fig
            if "index" in fig:
                assert 0 <= int(fig["index"]) < windows[fig["metric"]], fig
