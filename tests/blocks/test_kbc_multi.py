"""The knowledge-based coordinator for two arms holding an object (``kbc_multi``, seed Ch. 5.3-5.5).

References are independent of the block: the sign of each arm's effect on the internal force
from the closed form with the arms' Cartesian inertias, and from finite differences through a
numpy computed-torque servo, the inverse kinematics and the chain plant; the search bound from
Eq. 8.23; the embedded network against a stand-alone ``nn_predictor``; closed loops through the
engine.
"""
from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import coordsim.blocks  # noqa: F401  (registers the built-in blocks)
from coordsim.blocks import robots
from coordsim.blocks.kbc import BOUND_HIT, CONVERGED, INACTIVE, eq_8_23
from coordsim.blocks.kbc_multi import internal_force_sensitivity
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError

ROOT = Path(__file__).resolve().parents[2]
SERVO_PART = ROOT / "diagrams" / "parts" / "two_arm_servo.yaml"
ARM = robots.ArmParams()
KP, KD = 157.90, 18.85
MASS, BASE = 5.0, 2.0
POINTS = [[0.5, 1.0], [1.0, 1.0], [1.5, 1.0]]


def make(**params):
    params.setdefault("sign_points", POINTS)
    return REGISTRY["kbc_multi"].from_params("kbc", params, 0.01)


_SHARED = {}


def shared_perfect():
    """One perfect-predictor block for the property tests (its compiled search is reused)."""
    if "perfect" not in _SHARED:
        _SHARED["perfect"] = make(predictor="perfect", epsilon=0.05, delta=0.001, a0=-5.0, b0=5.0)
    return _SHARED["perfect"]


def chain_block(p0):
    return REGISTRY["two_arm_object"].from_params("chain", dict(mass=MASS, base_distance=BASE, p0=list(p0)))


# -- independent references ------------------------------------------------------------------

def cartesian_inertia(q):
    J = robots.jacobian(ARM, np.asarray(q, dtype=float))
    Ji = np.linalg.inv(J)
    return Ji.T @ robots.inertia(ARM, np.asarray(q, dtype=float)) @ Ji


def closed_form_sensitivity(q1, q2, m=MASS):
    """d f_I / d [c1; c2] from f_i = J^-T (tau_i - h_i) + M_i J' q' - M_i a and m a = f1 + f2 - m g."""
    M1, M2 = cartesian_inertia(q1), cartesian_inertia(q2)
    S = m * np.eye(2) + M1 + M2
    G1 = 0.5 * (M1 - (M1 - M2) @ np.linalg.solve(S, M1))
    G2 = -0.5 * (M2 + (M1 - M2) @ np.linalg.solve(S, M2))
    return np.hstack([G1, G2])


def servo_torque(q, dq, qd, dqd, ddqd):
    """Computed torque (Eq. 5.6) with the exact arm model, numpy."""
    u = ddqd - KD * (dq - dqd) - KP * (q - qd)
    return robots.inertia(ARM, q) @ u + robots.coriolis(ARM, q, dq) + robots.gravity(ARM, q)


def desired_joints(p, v, a, base, elbow):
    """q_d, q_d', q_d'' of one arm for the end-effector's desired (p, v, a), numpy."""
    qd = np.asarray(robots.inverse_kinematics(ARM, np.asarray(p) - base, elbow), dtype=float).ravel()
    J = robots.jacobian(ARM, qd)
    dqd = np.linalg.solve(J, v)
    ddqd = np.linalg.solve(J, a - robots.jacobian_dot(ARM, qd, dqd) @ dqd)
    return qd, dqd, ddqd


def plant_internal_force(chain, x, tau1, tau2):
    s = chain.solve_chain(ca.DM(x), ca.DM(tau1), ca.DM(tau2))
    return (np.array(s["f1"]).ravel() - np.array(s["f2"]).ravel()) / 2


def physical_fI(chain, x, p, v, a1, a2):
    """f_I of the chain at state x when both servos track (p, v) with accelerations a1, a2."""
    q1, q2, dq1, dq2 = x[0:2], x[2:4], x[4:6], x[6:8]
    j1 = desired_joints(p, v, a1, np.zeros(2), -1)
    j2 = desired_joints(p, v, a2, np.array([BASE, 0.0]), 1)
    return plant_internal_force(chain, x, servo_torque(q1, dq1, *j1), servo_torque(q2, dq2, *j2))


def ctx_for(block, t=5.0, z=None, w=None, **u):
    z = block.initial_dstate() if z is None else z
    w = np.zeros(block.n_noise) if w is None else w
    return Context(ca.DM(t), ca.DM(round(t / 0.01)), ca.DM.zeros(0, 1), ca.DM(z),
                   {k: ca.DM(np.asarray(v, dtype=float)) for k, v in u.items()}, ca.DM(w), 0.01)


def num(v):
    return np.array(ca.evalf(v) if isinstance(v, ca.SX) else v, dtype=float).ravel()


def perfect_inputs(x, p, v, a):
    """Inputs of the perfect predictor for chain state x on the desired (p, v, a)."""
    q1, q2, dq1, dq2 = x[0:2], x[2:4], x[4:6], x[6:8]
    j1 = desired_joints(p, v, a, np.zeros(2), -1)
    j2 = desired_joints(p, v, a, np.array([BASE, 0.0]), 1)
    return dict(a1_d=a, a2_d=a, q1=q1, dq1=dq1, q2=q2, dq2=dq2, qd1=j1[0], qd2=j2[0],
                tau0_1=servo_torque(q1, dq1, *j1), tau0_2=servo_torque(q2, dq2, *j2))


# -- the sign of each arm's effect (the seed omits it) -----------------------------------------

@pytest.mark.parametrize("point", POINTS + [[0.8, 1.2], [1.2, 0.8]])
def test_sensitivity_matches_the_cartesian_inertia_closed_form(point):
    b = make(predictor="perfect", sign_points=[point])
    x = chain_block(point).initial_cstate()
    np.testing.assert_allclose(b.sensitivities[0], closed_form_sensitivity(x[0:2], x[2:4]), rtol=1e-9, atol=1e-9)


def test_derived_signs_arm1_positive_arm2_negative():
    b = make(predictor="perfect")
    np.testing.assert_array_equal(b.signs, [1.0, 1.0, -1.0, -1.0])
    # At the symmetric L pose (x = 1 m) the coupling vanishes: diag(M)/2 with M = diag(15.8, 2.7) kg.
    np.testing.assert_allclose(b.sensitivities[1], [[7.9, 0, -7.9, 0], [0, 1.35, 0, -1.35]], atol=1e-9)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.55, 1.45), st.floats(0.85, 1.15), st.floats(-0.3, 0.3), st.floats(-0.1, 0.1),
       st.floats(-0.2, 0.2))
def test_sensitivity_is_the_physical_response_of_servo_and_chain(px, py, vx, vy, ax):
    """Finite differences through the IK, the computed-torque servo and A X = B (all numpy/plant)."""
    chain = chain_block([px, py])
    x = chain.initial_cstate()
    x[4:6] = np.linalg.solve(robots.jacobian(ARM, x[0:2]), [vx, vy])
    x[6:8] = np.linalg.solve(robots.jacobian(ARM, x[2:4]), [vx, vy])
    x[0:4] += 0.003          # off the desired path: the servo's feedback terms are active
    p, v, a = np.array([px, py]), np.array([vx, vy]), np.array([ax, 0.0])
    b = make(predictor="perfect")
    qd1 = desired_joints(p, v, a, np.zeros(2), -1)[0]
    qd2 = desired_joints(p, v, a, np.array([BASE, 0.0]), 1)[0]
    G_block = np.array(ca.evalf(internal_force_sensitivity(b.model, b.servo1, b.servo2, ca.DM(x), ca.DM(qd1),
                                                           ca.DM(qd2))))
    h = 1e-3
    G_fd = np.zeros((2, 4))
    for e in range(4):
        d = np.zeros(4)
        d[e] = h
        plus = physical_fI(chain, x, p, v, a + d[0:2], a + d[2:4])
        minus = physical_fI(chain, x, p, v, a - d[0:2], a - d[2:4])
        G_fd[:, e] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(G_block, G_fd, rtol=1e-6, atol=1e-6)
    assert np.all(np.sign(np.diag(G_fd[:, [0, 1]])) == 1) and np.all(np.sign(np.diag(G_fd[:, [2, 3]])) == -1)


# -- the search ---------------------------------------------------------------------------------

def random_state(rng, px):
    chain = chain_block([px, 1.0])
    x = chain.initial_cstate()
    x[0:4] += rng.uniform(-0.01, 0.01, 4)
    x[4:8] = rng.uniform(-0.05, 0.05, 4)
    return chain, x


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.55, 1.45), st.floats(-0.25, 0.25), st.integers(0, 10**6))
@example(px=1.45, ax=0.25, seed=919567)  # arm 1 Y alone would need -6.1 m/s^2, beyond a0 = -5
def test_perfect_predictor_is_exact_and_meets_the_tolerance(px, ax, seed):
    rng = np.random.default_rng(seed)
    chain, x = random_state(rng, px)
    p, v, a = np.array([px, 1.0]), np.array([0.1, 0.0]), np.array([ax, 0.0])
    b = shared_perfect()
    out = b.outputs(ctx_for(b, **perfect_inputs(x, p, v, a)))
    c = num(out["c"])
    # What the plant does with the corrected accelerations is what the KBC predicted ...
    actual = physical_fI(chain, x, p, v, a + c[0:2], a + c[2:4])
    np.testing.assert_allclose(num(out["f_int_hat"]), actual, atol=1e-8)
    np.testing.assert_allclose(num(out["f_int_hat0"]), physical_fI(chain, x, p, v, a, a), atol=1e-8)
    # ... and it meets the tolerance in X and Y.
    assert np.all(np.abs(actual) <= 0.05 + 1e-9)
    # Each element's last search converged -- unless that element alone cannot reach the target
    # within its bounds: then its search stops at the bound (the bound-hit rule, c within delta
    # of a0/b0) and the arm searched after it takes the rest, so the tolerance above still holds.
    status, d = num(out["status"]), b.p["delta"]
    at_bound = (np.abs(c - b.a0) <= d) | (np.abs(c - b.b0) <= d)
    assert np.all(status[~at_bound] == CONVERGED)
    assert np.all(np.isin(status[at_bound], [CONVERGED, BOUND_HIT]))
    np.testing.assert_allclose(num(out["a1_dm"]) - a, c[0:2], atol=1e-12)
    np.testing.assert_allclose(num(out["a2_dm"]) - a, c[2:4], atol=1e-12)


@pytest.mark.parametrize("mode", ["perfect", "nn"])
@pytest.mark.parametrize("a0,b0,delta", [(-5.0, 5.0, 0.001), (-4.0, 4.0, 0.01), (-2.0, 2.0, 0.002)])
def test_every_search_respects_the_eq_8_23_bound(mode, a0, b0, delta):
    rng = np.random.default_rng(3)
    b = make(predictor=mode, a0=a0, b0=b0, delta=delta, epsilon=1e-6, max_rounds=3,
             nn_init_scale=2.0)
    n823 = eq_8_23(a0, b0, delta)
    assert b.iteration_bound == n823 + 1          # a later round's root may sit anywhere in (a0, b0)
    worst_first, worst = 0, 0
    for _ in range(6):
        px = rng.uniform(0.55, 1.45)
        _, x = random_state(rng, px)
        p, v, a = np.array([px, 1.0]), np.zeros(2), np.array([rng.uniform(-0.3, 0.3), 0.0])
        if mode == "perfect":
            u = perfect_inputs(x, p, v, a)
            z = None
        else:
            u = dict(a1_d=a, a2_d=a, p1_d=p, p2_d=p, f1=np.zeros(2), f2=np.zeros(2))
            z = b.initial_dstate()
            z[:b.nnp.net.n_weights] = rng.uniform(-2, 2, b.nnp.net.n_weights)
        # target far off so that the searches run to their resolution/bound rules
        s = b.search(ctx_for(b, z=z, **u))
        for r in s["searches"]:
            it = int(num(r["iterations"])[0])
            worst = max(worst, it)
            if r["round"] == 0:
                worst_first = max(worst_first, it)
                assert it <= n823
            assert it <= b.iteration_bound
    assert worst_first >= n823 - 1   # the bound is nearly attained with a tolerance this tight


def test_steps_1_to_9_arm_1_first_then_arm_2_then_repeat():
    b = make(predictor="perfect", max_rounds=2)
    assert [(r, e) for r in range(2) for e in b.order] == [(0, 0), (0, 1), (0, 2), (0, 3),
                                                           (1, 0), (1, 1), (1, 2), (1, 3)]
    assert make(predictor="perfect", arm_order="21", axes="x").order == (2, 0)
    # X only: arm 1 alone reaches the tolerance inside its bounds, so arm 2's search stops at the
    # root and the second round (step 9) has nothing left to do.
    bx = make(predictor="perfect", max_rounds=2, axes="x")
    rng = np.random.default_rng(0)
    _, x = random_state(rng, 0.8)
    u = perfect_inputs(x, np.array([0.8, 1.0]), np.zeros(2), np.zeros(2))
    s = bx.search(ctx_for(bx, **u))
    its = {(r["round"], r["element"]): int(num(r["iterations"])[0]) for r in s["searches"]}
    assert its == {(0, 0): its[(0, 0)], (0, 2): 0, (1, 0): 0, (1, 2): 0} and its[(0, 0)] > 0
    np.testing.assert_allclose(num(s["c"])[2:4], 0.0)
    # X and Y: arm 1's Y correction moves f_I,x again (the arms' Cartesian inertias couple X and
    # Y away from the symmetric pose), which arm 2 then corrects: the final prediction meets epsilon.
    s = b.search(ctx_for(b, **u))
    f = num(b._internal(s["F"]))
    assert np.all(np.abs(f) <= 0.05 + 1e-12)


def test_narrow_bounds_hand_the_rest_to_arm_2():
    rng = np.random.default_rng(1)
    chain, x = random_state(rng, 0.7)
    p, v, a = np.array([0.7, 1.0]), np.zeros(2), np.zeros(2)
    x[0] += 0.02                                    # a large internal force to remove
    u = perfect_inputs(x, p, v, a)
    wide = make(predictor="perfect")
    need = num(wide.outputs(ctx_for(wide, **u))["c"])[0]
    lim = abs(need) / 2
    b = make(predictor="perfect", a0=[-lim, -5, -5, -5], b0=[lim, 5, 5, 5])
    out = b.outputs(ctx_for(b, **u))
    c = num(out["c"])
    assert abs(c[0]) < lim and abs(c[0]) > 0.9 * lim     # arm 1 at its constraint (bound hit) ...
    assert abs(c[2]) > 1e-3                              # ... arm 2 takes over (steps 6-8)
    assert np.all(np.abs(physical_fI(chain, x, p, v, a + c[0:2], a + c[2:4])) <= 0.05 + 1e-9)


# -- only the accelerations are touched --------------------------------------------------------

def test_ports_have_no_position_or_velocity_command():
    for mode in ("nn", "perfect", "input"):
        b = make(predictor=mode)
        outs = {p.name: p for p in b.output_ports()}
        assert {"a1_dm", "a2_dm"} <= set(outs)
        assert all(p.unit in ("m/s^2", "N", "") for p in outs.values())


def test_inactive_before_start_and_excitation_is_ar1():
    b = make(predictor="input", start_time=2.0, excitation_std=0.3, excitation_corr=0.8, horizon=1)
    u = dict(a1_d=[0.1, 0.0], a2_d=[0.1, 0.0], f_hat=[20.0, 25.0, -20.0, 25.0])
    z = np.array([0.1, -0.2, 0.3, 0.05])
    out = b.outputs(ctx_for(b, t=1.0, z=z, **u))
    np.testing.assert_allclose(num(out["c"]), 0.0)
    np.testing.assert_allclose(num(out["status"]), INACTIVE)
    np.testing.assert_allclose(num(out["a1_dm"]), [0.2, -0.2])
    np.testing.assert_allclose(num(out["a2_dm"]), [0.4, 0.05])
    w = np.array([1.0, -1.0, 0.5, 2.0])
    znew = num(b.update(ctx_for(b, t=1.0, z=z, w=w, **u)))
    np.testing.assert_allclose(znew, 0.8 * z + math.sqrt(1 - 0.64) * 0.3 * w)
    after = b.outputs(ctx_for(b, t=2.5, z=z, **u))
    np.testing.assert_allclose(num(after["excitation"]), 0.0)
    assert np.all(num(after["status"]) != INACTIVE)


def test_input_predictor_is_affine_in_the_corrections():
    b = make(predictor="input", horizon=2, use_horizon=2)
    fh = np.array([1.0, 20.0, -1.0, 20.0, 9.0, 24.0, -3.0, 26.0])
    out = b.outputs(ctx_for(b, a1_d=[0.0, 0.0], a2_d=[0.0, 0.0], f_hat=fh))
    c = num(out["c"])
    F = fh[4:8] + b.force_sensitivities[0] @ c
    np.testing.assert_allclose(num(out["f_int_hat"]), (F[0:2] - F[2:4]) / 2, atol=1e-12)
    assert np.all(np.abs((F[0:2] - F[2:4]) / 2) <= 0.05 + 1e-12)


# -- the embedded network of Sec. 5.5 ---------------------------------------------------------

def test_embedded_network_is_an_nn_predictor_trained_one_sample_later():
    """The block's network equals a stand-alone nn_predictor fed with the applied references and
    the force of the previous sample (node 1 = the force commanded at this sample)."""
    kw = dict(nn_eta=0.7, nn_eta1=0.4, nn_seed=5)
    b = make(predictor="nn", start_time=100.0, excitation_std=0.5, horizon=3, **kw)
    ref = REGISTRY["nn_predictor"].from_params("ref", dict(
        u_size=8, y_size=4, u_taps=[0, 1], y_taps=[], horizon=3, hidden=5, hidden_size=2,
        u_min=b.p["nn_u_min"], u_max=b.p["nn_u_max"], y_min=b.p["nn_y_min"], y_max=b.p["nn_y_max"],
        eta=0.7, eta1=0.4, eta_theta=0.7, eta1_theta=0.4, seed=5), 0.01)
    rng = np.random.default_rng(2)
    z, zr, f_prev = b.initial_dstate(), ref.initial_dstate(), np.zeros(4)
    nn = slice(0, ref.n_dstate)
    for k in range(8):
        t = 0.01 * k
        p = np.array([0.5 + 0.01 * k, 1.0])
        a = rng.uniform(-0.3, 0.3, 2)
        f1, f2 = rng.uniform(-20, 20, 2), rng.uniform(-20, 20, 2)
        w = rng.standard_normal(4)
        u = dict(a1_d=a, a2_d=a, p1_d=p, p2_d=p, f1=f1, f2=f2)
        ctx = ctx_for(b, t=t, z=z, w=w, **u)
        out = b.outputs(ctx)
        exc = num(out["excitation"])
        applied = np.concatenate([p, p, a + exc[0:2], a + exc[2:4]])
        rctx = Context(ca.DM(t), ca.DM(k), ca.DM.zeros(0, 1), ca.DM(zr), {"u": ca.DM(applied), "y": ca.DM(f_prev)},
                       ca.DM.zeros(0, 1), 0.01)
        np.testing.assert_allclose(num(out["f_hat"]), num(ref.outputs(rctx)["y_hat"]), rtol=1e-12, atol=1e-12)
        zr = num(ref.update(rctx))
        z = num(b.update(ctx))
        np.testing.assert_allclose(z[nn], zr, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(z[ref.n_dstate:ref.n_dstate + 4], np.concatenate([f1, f2]))
        f_prev = np.concatenate([f1, f2])


def test_outputs_do_not_feed_through_the_measured_forces():
    """f1, f2 reach only the update: no algebraic loop through servo and plant."""
    b = make(predictor="nn")
    us = {p.name: ca.SX.sym(p.name, p.size) for p in b.input_ports()}
    z, w, t = ca.SX.sym("z", b.n_dstate), ca.SX.sym("w", b.n_noise), ca.SX.sym("t")
    out = b.outputs(Context(t, t, ca.SX(0, 1), z, us, w, 0.01))
    for name, expr in out.items():
        for f in ("f1", "f2"):
            assert not ca.depends_on(expr, us[f]), (name, f)


# -- parameters --------------------------------------------------------------------------------

@pytest.mark.parametrize("params,name", [
    (dict(a0=1.0), "a0"),
    (dict(b0=[5, 5, -1, 5]), "b0"),
    (dict(a0=[1, 2]), "a0"),
    (dict(K=1.0), "K"),
    (dict(epsilon=0.0), "epsilon"),
    (dict(predictor="perfect", use_horizon=2), "use_horizon"),
    (dict(horizon=2, use_horizon=3), "use_horizon"),
    (dict(signs=[1, -1, 0, 1]), "signs"),
    (dict(sign_points=[[3.0, 3.0]]), "sign_points"),
    (dict(servo_arm1={"L3": 1.0}), "servo_arm1"),
    (dict(excitation_corr=1.0), "excitation_corr"),
    (dict(nn_u_min=[0, 1, 2]), "nn_u_min"),
    (dict(nn_mode="training_operation"), "nn_switch_time"),
])
def test_parameter_errors_name_the_parameter(params, name):
    with pytest.raises(ParameterError) as err:
        make(**params)
    assert err.value.param == name
    assert name in str(err.value)


def test_given_signs_replace_the_derived_ones():
    b = make(predictor="perfect", signs=[-1, 1, 1, -1])
    np.testing.assert_array_equal(b.signs, [-1, 1, 1, -1])


# -- closed loops through the engine ------------------------------------------------------------

CLOSED_LOOP = """
name: kbc_multi_closed_loop
simulation: {{duration: {duration}, max_step: 0.001, jit: "off"}}
blocks:
  traj: {{type: move, start: [0.5, 1.0], end: [1.5, 1.0], t0: 0.0, t1: 5.0, repeat_period: 10.0,
         sample_time: 0.01, unit: m}}
  zero: {{type: constant, value: [0.0, 0.0]}}
  plain: {{type: diagram, file: "{part}"}}
  arms: {{type: diagram, file: "{part}"}}
{kbc}
connections:
  - traj.y -> plain.p_d, arms.p_d
  - traj.dy -> plain.v_d, arms.v_d
  - traj.ddy -> plain.a1_d, plain.a2_d, kbc.a1_d, kbc.a2_d
  - zero.y -> plain.tau_c1, plain.tau_c2, arms.tau_c1, arms.tau_c2
  - kbc.a1_dm -> arms.a1_d
  - kbc.a2_dm -> arms.a2_d
{extra}
log: [plain.f_int, arms.f_int, plain.p, arms.p, plain.qd1, arms.qd1, plain.qd2, arms.qd2, kbc.c,
      kbc.iterations_max, traj.ddy, kbc.a1_dm, kbc.a2_dm, traj.y]
"""

PERFECT = """
  kbc: {type: kbc_multi, sample_time: 0.01, predictor: perfect, a0: -5.0, b0: 5.0, delta: 0.001}
  ik0: {type: object_trajectory_ik, sample_time: 0.01, base_distance: 2.0}
  root1: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
  root2: {type: computed_torque, sample_time: 0.01, kp: 157.90, kd: 18.85}
"""
PERFECT_WIRES = """
  - traj.y -> ik0.p
  - traj.dy -> ik0.v
  - traj.ddy -> ik0.a
  - ik0.qd1 -> root1.qd, kbc.qd1
  - ik0.dqd1 -> root1.dqd
  - ik0.ddqd1 -> root1.ddqd
  - ik0.qd2 -> root2.qd, kbc.qd2
  - ik0.dqd2 -> root2.dqd
  - ik0.ddqd2 -> root2.ddqd
  - arms.q1 -> root1.q, kbc.q1
  - arms.dq1 -> root1.dq, kbc.dq1
  - arms.q2 -> root2.q, kbc.q2
  - arms.dq2 -> root2.dq, kbc.dq2
  - root1.tau -> kbc.tau0_1
  - root2.tau -> kbc.tau0_2
"""
NN = """
  kbc: {type: kbc_multi, sample_time: 0.01, predictor: nn, a0: -5.0, b0: 5.0, delta: 0.001,
        start_time: 2.0, excitation_std: 0.5, nn_eta: 1.0, nn_eta1: 1.0, max_rounds: 1,
        nn_y_min: [-40, -10, -40, -10], nn_y_max: [40, 60, 40, 60]}
"""
NN_WIRES = """
  - traj.y -> kbc.p1_d, kbc.p2_d
  - arms.f1 -> kbc.f1
  - arms.f2 -> kbc.f2
"""


def rms(a):
    return float(np.sqrt(np.mean(np.asarray(a) ** 2)))


@pytest.fixture(scope="module")
def perfect_run(tmp_path_factory):
    from coordsim.engine.simulate import simulate
    path = tmp_path_factory.mktemp("kbcm") / "perfect.yaml"
    path.write_text(CLOSED_LOOP.format(duration=3.0, part=SERVO_PART, kbc=PERFECT, extra=PERFECT_WIRES))
    return simulate(path)


def test_perfect_predictor_removes_the_internal_force(perfect_run):
    r = perfect_run
    plain, kbc = r["plain/chain.f_int"], r["arms/chain.f_int"]
    late = r.t >= 0.5
    assert rms(plain[late, 0]) > 5.0                       # the uncoordinated chain squeezes the object
    assert rms(kbc[late, 0]) < 0.02 * rms(plain[late, 0])  # > 98 % lower
    assert rms(kbc[late, 1]) < 0.1 * rms(plain[late, 1])
    # ... adding at most a few millimetres of position error
    err = lambda s: rms(np.linalg.norm(r[s] - r["traj.y"], axis=1))
    assert err("arms/chain.p") - err("plain/chain.p") < 0.005
    assert r["kbc.iterations_max"].max() <= eq_8_23(-5.0, 5.0, 0.001)


def test_closed_loop_correction_touches_only_the_accelerations(perfect_run):
    r = perfect_run
    # desired joint positions of both servo levels are identical: positions and velocities untouched
    np.testing.assert_array_equal(r["plain/ik.qd1"], r["arms/ik.qd1"])
    np.testing.assert_array_equal(r["plain/ik.qd2"], r["arms/ik.qd2"])
    c = r["kbc.c"]
    np.testing.assert_allclose(r["kbc.a1_dm"] - r["traj.ddy"], c[:, 0:2], atol=1e-12)
    np.testing.assert_allclose(r["kbc.a2_dm"] - r["traj.ddy"], c[:, 2:4], atol=1e-12)
    assert rms(c) > 0.1


def test_neural_predictor_kbc_lowers_the_internal_force(tmp_path):
    from coordsim.engine.simulate import simulate
    path = tmp_path / "nn.yaml"
    path.write_text(CLOSED_LOOP.format(duration=8.0, part=SERVO_PART, kbc=NN, extra=NN_WIRES))
    r = simulate(path)
    late = r.t >= 5.0
    plain, kbc = r["plain/chain.f_int"][late, 0], r["arms/chain.f_int"][late, 0]
    assert rms(kbc) < 0.5 * rms(plain), (rms(kbc), rms(plain))
    assert r["kbc.iterations_max"].max() <= eq_8_23(-5.0, 5.0, 0.001)
