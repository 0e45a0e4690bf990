"""Tests of the two-arm servo level: ``object_trajectory_ik``, ``force_sharing`` and the part
``diagrams/parts/two_arm_servo.yaml`` around the closed chain (seed Ch. 5.5, 7.6, Appendix A).

References are independent of the blocks: forward kinematics written out from the link geometry,
derivatives by central finite differences, the object's Newton law, and a quasi-static stiffness
model of the two servo-controlled arms for the height the object sags to.
"""
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coordsim.engine.blocktest import evaluate, make
from coordsim.engine.errors import ParameterError
from coordsim.engine.simulate import simulate

DIAGRAM = Path(__file__).resolve().parents[2] / "diagrams" / "ch7_two_robots_nnbc.yaml"
L1 = L2 = 1.0
BASE2 = np.array([2.0, 0.0])


def fk(q):
    """End-effector of a Table 3.1 arm in its base frame (link geometry)."""
    return np.array([L1 * np.cos(q[0]) + L2 * np.cos(q[0] + q[1]), L1 * np.sin(q[0]) + L2 * np.sin(q[0] + q[1])])


def ik_out(block, p, v=(0.0, 0.0), a=(0.0, 0.0), **acc):
    u = {"p": p, "v": v}
    u.update(acc or {"a": a})
    return evaluate(block, u=u)


def reachable(p):
    r1, r2 = np.hypot(*p), np.hypot(*(np.asarray(p) - BASE2))
    return 0.05 < r1 < 1.95 and 0.05 < r2 < 1.95


points = st.tuples(st.floats(0.05, 1.95), st.floats(-1.9, 1.95)).filter(reachable)


@settings(max_examples=60, deadline=None)
@given(p=points, elbow1=st.sampled_from([-1, 1]), elbow2=st.sampled_from([-1, 1]))
def test_ik_round_trips_forward_kinematics(p, elbow1, elbow2):
    block = make("object_trajectory_ik", elbow1=elbow1, elbow2=elbow2)
    out = ik_out(block, p)
    np.testing.assert_allclose(fk(out["qd1"]), p, atol=1e-9)
    np.testing.assert_allclose(fk(out["qd2"]) + BASE2, p, atol=1e-9)
    # the elbow parameter picks the sign of q_i2
    assert np.sign(out["qd1"][1]) == elbow1 and np.sign(out["qd2"][1]) == elbow2


def test_default_branches_respect_sec_7_7_joint_ranges_along_the_stroke():
    block = make("object_trajectory_ik")
    for x in np.linspace(0.5, 1.5, 11):
        out = ik_out(block, [x, 1.0])
        q11, q12 = np.degrees(out["qd1"])
        q21, q22 = np.degrees(out["qd2"])
        assert 0 < q11 < 180 and -180 < q12 < 0 and 0 < q21 < 180 and 0 < q22 < 180


def test_l_shape_at_mid_stroke():
    out = ik_out(make("object_trajectory_ik"), [1.0, 1.0])
    np.testing.assert_allclose(np.degrees(out["qd1"]), [90.0, -90.0], atol=1e-9)
    np.testing.assert_allclose(np.degrees(out["qd2"]), [90.0, 90.0], atol=1e-9)


def _trajectory(t):
    """A smooth test trajectory of the object with its exact derivatives."""
    p = np.array([1.0 + 0.3 * np.sin(t), 1.0 + 0.2 * np.cos(1.3 * t)])
    v = np.array([0.3 * np.cos(t), -0.26 * np.sin(1.3 * t)])
    a = np.array([-0.3 * np.sin(t), -0.338 * np.cos(1.3 * t)])
    return p, v, a


@pytest.mark.parametrize("t", [0.0, 0.7, 2.1, 4.0])
def test_joint_rates_and_accelerations_match_finite_differences(t):
    block = make("object_trajectory_ik")
    h = 1e-5
    at = {s: ik_out(block, *_trajectory(s)) for s in (t - h, t, t + h)}
    for i in (1, 2):
        dq_fd = (at[t + h][f"qd{i}"] - at[t - h][f"qd{i}"]) / (2 * h)
        ddq_fd = (at[t + h][f"dqd{i}"] - at[t - h][f"dqd{i}"]) / (2 * h)
        np.testing.assert_allclose(at[t][f"dqd{i}"], dq_fd, atol=1e-7)
        np.testing.assert_allclose(at[t][f"ddqd{i}"], ddq_fd, atol=1e-6)


def test_per_arm_accelerations_enter_each_arm_only():
    obj = make("object_trajectory_ik")
    per = make("object_trajectory_ik", acceleration_inputs="per_arm")
    p, v, a = _trajectory(1.0)
    base = ik_out(obj, p, v, a)
    same = ik_out(per, p, v, a1=a, a2=a)
    for k in base:
        np.testing.assert_allclose(same[k], base[k], atol=1e-12)
    bump = np.array([0.4, -0.2])
    moved = ik_out(per, p, v, a1=a + bump, a2=a)
    np.testing.assert_allclose(moved["ddqd2"], base["ddqd2"], atol=1e-12)
    # arm 1's end-effector acceleration changes by exactly the bump: J1 dddq1 = bump
    h = 1e-6
    q1 = base["qd1"]
    J1 = np.column_stack([(fk(q1 + h * e) - fk(q1 - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(J1 @ (moved["ddqd1"] - base["ddqd1"]), bump, atol=1e-6)


def test_printed_inverse_kinematics_misses_arm_2():
    """Appendix A1's arctan loses the quadrant: arm 2 (P_x < 0 in its base frame) is not reached."""
    out = ik_out(make("object_trajectory_ik", ik="printed"), [1.0, 1.0])
    assert np.linalg.norm(fk(out["qd2"]) + BASE2 - [1.0, 1.0]) > 0.5
    np.testing.assert_allclose(fk(out["qd1"]), [1.0, 1.0], atol=1e-9)  # the +1 branch of arm 1
    assert out["qd1"][1] > 0


def test_printed_jacobian_derivative_gives_other_accelerations():
    p, v, a = _trajectory(0.5)
    good = ik_out(make("object_trajectory_ik"), p, v, a)
    slip = ik_out(make("object_trajectory_ik", jdot="printed"), p, v, a)
    np.testing.assert_allclose(slip["qd1"], good["qd1"])
    assert np.max(np.abs(slip["ddqd1"] - good["ddqd1"])) > 1e-3


def test_ik_is_symbolic():
    block = make("object_trajectory_ik", acceleration_inputs="per_arm")
    num = evaluate(block, u={"p": [1.2, 0.9], "v": [0.1, 0.0], "a1": [0.0, 0.1], "a2": [0.2, 0.0]})
    sym = evaluate(block, u={"p": [1.2, 0.9], "v": [0.1, 0.0], "a1": [0.0, 0.1], "a2": [0.2, 0.0]},
                   symbolic=True)
    for k in num:
        np.testing.assert_allclose(sym[k], num[k], rtol=1e-12)


@settings(max_examples=40, deadline=None)
@given(a=st.tuples(st.floats(-5, 5), st.floats(-5, 5)), sx=st.floats(0, 1), sy=st.floats(0, 1),
       fb=st.tuples(st.floats(-10, 10), st.floats(-10, 10)), m=st.floats(0.5, 20))
def test_force_sharing_eq_7_26(a, sx, sy, fb, m):
    out = evaluate(make("force_sharing", mass=m, sigma=[sx, sy], f_b=list(fb)), u={"a": list(a)})
    f_d = m * (np.array(a) + [0.0, 9.81])
    np.testing.assert_allclose(out["f_d"], f_d, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["f1d"] + out["f2d"], f_d, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(out["f1d"], np.array([sx, sy]) * f_d + fb, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(out["f_Id"], np.array(fb) + (2 * np.array([sx, sy]) - 1) * f_d / 2, atol=1e-9)
    np.testing.assert_allclose(out["F_d"], np.concatenate([out["f1d"], out["f2d"]]))


@pytest.mark.parametrize("type_,params,name", [
    ("force_sharing", {"sigma": [0.5, 1.2]}, "sigma"),
    ("force_sharing", {"f_b": [1.0, 2.0, 3.0]}, "f_b"),
    ("object_trajectory_ik", {"arm1": {"L3": 1.0}}, "arm1"),
    ("object_trajectory_ik", {"arm2": {"L1": -1.0}}, "arm2"),
    ("object_trajectory_ik", {"base_distance": float("inf")}, "base_distance"),
])
def test_parameter_errors_name_the_parameter(type_, params, name):
    with pytest.raises(ParameterError) as info:
        make(type_, **params)
    assert info.value.param == name and name in str(info.value)


# -- the servo level alone, with the chain closed ----------------------------------------------

@pytest.fixture(scope="module")
def uncoordinated():
    """One 10 s cycle of the servo level without a coordinator (5 kg)."""
    return simulate(DIAGRAM, {"nnbc.enabled": False, "simulation.duration": 10.0, "simulation.jit": "off"})


def test_servo_level_tracks_the_object_trajectory(uncoordinated):
    r = uncoordinated
    err = r["servo/chain.p"] - r["trajectory.y"]
    # X follows to millimetres; Y sags under the object's weight, which the servos do not model
    assert np.sqrt(np.mean(err[:, 0] ** 2)) < 0.01
    assert np.max(np.abs(err[:, 1])) < 0.1
    assert np.max(np.abs(r["servo/chain.residual"])) < 1e-8


def test_newton_law_of_the_object_at_every_sample(uncoordinated):
    r = uncoordinated
    m, g = 5.0, 9.81
    f = r["servo/chain.f1"] + r["servo/chain.f2"]
    np.testing.assert_allclose(f, m * (r["servo/chain.a"] + [0.0, g]), rtol=1e-8, atol=1e-8 * m * g)
    np.testing.assert_allclose(r["servo/chain.f_ext"], f, rtol=1e-12, atol=1e-12)


def test_sag_matches_the_quasi_static_stiffness_of_the_two_servos(uncoordinated):
    """Each servo acts on the held object as a joint spring H Kp, i.e. a Cartesian stiffness
    K_i = J_i^-T H_i Kp J_i^-1; the two together carry the object's weight, (K1 + K2) dP = [0, -m g].
    At mid-stroke (t = 2.5 s and 7.5 s: desired acceleration zero, the L pose) the height error of
    the moving object is this static sag."""
    r = uncoordinated
    from coordsim.blocks.robots import ArmParams, inertia

    arm, kp, m, g = ArmParams(), 157.90, 5.0, 9.81
    for t in (2.5, 7.5):
        k = int(np.argmin(np.abs(r.t - t)))
        K = np.zeros((2, 2))
        for q in (r["servo/ik.qd1"][k], r["servo/ik.qd2"][k]):
            h = 1e-6
            J = np.column_stack([(fk(q + h * e) - fk(q - h * e)) / (2 * h) for e in np.eye(2)])
            Jinv = np.linalg.inv(J)
            K += Jinv.T @ (kp * inertia(arm, q)) @ Jinv
        sag = np.linalg.solve(K, [0.0, -m * g])
        err = r["servo/chain.p"][k] - r["trajectory.y"][k]
        assert err[1] == pytest.approx(sag[1], rel=0.02)
