"""2-link arm helpers and blocks against an independent Lagrangian derivation and analytic loops."""
import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.blocks import robots as R
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError

angle = st.floats(min_value=-np.pi, max_value=np.pi, allow_nan=False)
rate = st.floats(min_value=-5, max_value=5, allow_nan=False)
pairs = st.tuples(angle, angle)
rates = st.tuples(rate, rate)
arm_params = st.builds(
    R.ArmParams,
    L1=st.floats(0.2, 2.0), L2=st.floats(0.2, 2.0), Lc1=st.floats(0.05, 1.0), Lc2=st.floats(0.05, 1.0),
    m1=st.floats(0.5, 30.0), m2=st.floats(0.5, 30.0), I1=st.floats(0.01, 2.0), I2=st.floats(0.01, 2.0),
)


# ---------------------------------------------------------------------------------------------
# Independent reference: Lagrange's equations from the mass-centre positions, by casadi AD.
# ---------------------------------------------------------------------------------------------
def lagrangian_model(p: R.ArmParams):
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    a1, a12 = q[0], q[0] + q[1]
    c1 = ca.vertcat(p.Lc1 * ca.cos(a1), p.Lc1 * ca.sin(a1))
    c2 = ca.vertcat(p.L1 * ca.cos(a1) + p.Lc2 * ca.cos(a12), p.L1 * ca.sin(a1) + p.Lc2 * ca.sin(a12))
    v1, v2 = ca.jtimes(c1, q, dq), ca.jtimes(c2, q, dq)
    T = 0.5 * p.m1 * ca.dot(v1, v1) + 0.5 * p.m2 * ca.dot(v2, v2) \
        + 0.5 * p.I1 * dq[0] ** 2 + 0.5 * p.I2 * (dq[0] + dq[1]) ** 2
    V = p.g * (p.m1 * c1[1] + p.m2 * c2[1])
    H = ca.hessian(T, dq)[0]
    dT_ddq = ca.gradient(T, dq)
    # d/dt (dT/dq') = H q'' + (d/dq dT/dq') q'  ->  C q' = (d/dq dT/dq') q' - dT/dq
    Cdq = ca.jtimes(dT_ddq, q, dq) - ca.gradient(T, q)
    G = ca.gradient(V, q)
    tip = ca.vertcat(p.L1 * ca.cos(a1) + p.L2 * ca.cos(a12), p.L1 * ca.sin(a1) + p.L2 * ca.sin(a12))
    return {
        "H": ca.Function("H", [q], [H]),
        "Cdq": ca.Function("Cdq", [q, dq], [Cdq]),
        "G": ca.Function("G", [q], [G]),
        "E": ca.Function("E", [q, dq], [T + V]),
        "T": ca.Function("T", [q, dq], [T]),
        "tip": ca.Function("tip", [q], [tip]),
    }


def np2(x):
    return np.asarray(x, dtype=float).reshape(-1)


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------
def test_defaults_are_table_3_1():
    p = R.ArmParams()
    assert (p.L1, p.L2, p.Lc1, p.Lc2, p.m1, p.m2, p.I1, p.I2) == (1, 1, 0.5, 0.5, 20, 10, 0.8, 0.2)
    assert p.g == pytest.approx(9.81)


def test_arm_params_reject_unphysical_values():
    with pytest.raises(R.ArmParamsError, match="L2 must be > 0"):
        R.ArmParams(L2=0.0)
    with pytest.raises(R.ArmParamsError, match="m1 must be >= 0"):
        R.ArmParams(m1=-1.0)
    with pytest.raises(R.ArmParamsError, match="singular"):
        R.ArmParams(m2=0.0, I2=0.0)


@settings(max_examples=60, deadline=None)
@given(p=arm_params, q=pairs, dq=rates)
def test_dynamics_terms_match_lagrangian_derivation(p, q, dq):
    ref = lagrangian_model(p)
    np.testing.assert_allclose(R.inertia(p, q), np.array(ref["H"](q)), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(R.coriolis(p, q, dq), np2(ref["Cdq"](q, dq)), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(R.gravity(p, q), np2(ref["G"](q)), rtol=1e-12, atol=1e-10)
    assert R.kinetic_energy(p, q, dq) == pytest.approx(float(ref["T"](q, dq)), rel=1e-12, abs=1e-12)
    assert R.kinetic_energy(p, q, dq) + R.potential_energy(p, q) == pytest.approx(
        float(ref["E"](q, dq)), rel=1e-12, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(p=arm_params, q=pairs)
def test_inertia_is_symmetric_positive_definite(p, q):
    H = R.inertia(p, q)
    np.testing.assert_array_equal(H, H.T)
    assert np.all(np.linalg.eigvalsh(H) > 0)


@settings(max_examples=60, deadline=None)
@given(p=arm_params, q=pairs, dq=rates)
def test_christoffel_form_makes_hdot_minus_2c_skew(p, q, dq):
    qs, dqs = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    Hdot = ca.Function("Hdot", [qs, dqs], [ca.jtimes(R.inertia(p, qs), qs, dqs)])
    N = np.array(Hdot(q, dq)) - 2 * R.coriolis_matrix(p, q, dq)
    np.testing.assert_allclose(N, -N.T, atol=1e-10)
    # both factorisations give the same torque C q'
    for form in ("christoffel", "printed"):
        np.testing.assert_allclose(R.coriolis_matrix(p, q, dq, form) @ np2(dq),
                                   R.coriolis(p, q, dq), atol=1e-10)


def test_printed_coriolis_matrix_is_not_skew():
    p, q, dq = R.ArmParams(), [0.3, 0.7], [1.0, -0.5]
    qs, dqs = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    Hdot = np.array(ca.Function("Hdot", [qs, dqs], [ca.jtimes(R.inertia(p, qs), qs, dqs)])(q, dq))
    N = Hdot - 2 * R.coriolis_matrix(p, q, dq, "printed")
    assert np.max(np.abs(N + N.T)) > 1.0


@settings(max_examples=40, deadline=None)
@given(p=arm_params, q=pairs, dq=rates)
def test_kinematics_jacobian_and_its_derivative(p, q, dq):
    ref = lagrangian_model(p)
    np.testing.assert_allclose(R.forward_kinematics(p, q), np2(ref["tip"](q)), atol=1e-12)
    qs, dqs = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    J_ad = ca.jacobian(R.forward_kinematics(p, qs), qs)
    Jdot_ad = ca.jtimes(J_ad, qs, dqs)  # dJ/dt = sum_i dJ/dq_i q_i'
    J_ref = np.array(ca.Function("J", [qs], [J_ad])(q))
    Jdot_ref = np.array(ca.Function("Jd", [qs, dqs], [Jdot_ad])(q, dq))
    np.testing.assert_allclose(R.jacobian(p, q), J_ref, atol=1e-12)
    np.testing.assert_allclose(R.jacobian_dot(p, q, dq), Jdot_ref, atol=1e-10)
    # the printed entry (2,1) has +L1 s1 q1' instead of -L1 s1 q1'
    diff = R.jacobian_dot(p, q, dq, form="printed") - Jdot_ref
    expected = np.zeros((2, 2))
    expected[1, 0] = 2 * p.L1 * np.sin(q[0]) * dq[0]
    np.testing.assert_allclose(diff, expected, atol=1e-10)
    np.testing.assert_allclose(R.end_effector_velocity(p, q, dq), J_ref @ np2(dq), atol=1e-10)
    if abs(np.sin(q[1])) > 0.05:
        np.testing.assert_allclose(R.jacobian_inverse(p, q) @ J_ref, np.eye(2), atol=1e-8)


def test_printed_jdot_differs_from_derivative():
    p, q, dq = R.ArmParams(), [0.4, 0.2], [1.0, 0.0]
    assert not np.allclose(R.jacobian_dot(p, q, dq, "printed"), R.jacobian_dot(p, q, dq))
    with pytest.raises(ValueError, match="form"):
        R.jacobian_dot(p, q, dq, "other")


@settings(max_examples=100, deadline=None)
@given(p=arm_params, q=pairs, elbow=st.sampled_from([1, -1]))
def test_inverse_kinematics_round_trips_both_branches(p, q, elbow):
    q2 = elbow * abs(q[1])
    if abs(np.sin(q2)) < 1e-3:
        q2 = elbow * 0.5  # away from the stretched/folded singularity where branches merge
    qa = np.array([q[0], q2])
    pos = R.forward_kinematics(p, qa)
    qi = R.inverse_kinematics(p, pos, elbow)
    np.testing.assert_allclose(R.forward_kinematics(p, qi), pos, atol=1e-9)
    assert np.sign(qi[1]) == elbow
    wrap = (qi - qa + np.pi) % (2 * np.pi) - np.pi  # same angles modulo 2 pi
    np.testing.assert_allclose(wrap, 0, atol=1e-6)


def test_inverse_kinematics_all_quadrants_and_errors():
    p = R.ArmParams()
    for target in ([-1.2, 0.5], [-0.3, -1.5], [0.8, -0.9], [1.1, 1.1]):
        for elbow in (1, -1):
            np.testing.assert_allclose(R.forward_kinematics(p, R.inverse_kinematics(p, target, elbow)),
                                       target, atol=1e-12)
    with pytest.raises(ValueError, match="out of reach"):
        R.inverse_kinematics(p, [2.5, 0.0])
    with pytest.raises(ValueError, match="elbow"):
        R.inverse_kinematics(p, [1.0, 0.5], elbow=0)
    # symbolic use: same result as numeric
    pos = ca.SX.sym("pos", 2)
    f = ca.Function("ik", [pos], [R.inverse_kinematics(p, pos, -1)])
    np.testing.assert_allclose(np2(f([-0.3, -1.5])), R.inverse_kinematics(p, [-0.3, -1.5], -1), atol=1e-12)


def test_helpers_accept_casadi_and_return_casadi():
    p = R.ArmParams()
    q = ca.SX.sym("q", 2)
    assert isinstance(R.inertia(p, q), ca.SX) and R.inertia(p, q).shape == (2, 2)
    assert R.gravity(p, ca.DM([0.1, 0.2])).shape == (2, 1)
    assert isinstance(R.gravity(p, ca.DM([0.1, 0.2])), ca.DM)
    assert R.forward_kinematics(p, [ca.SX.sym("a"), 0.3]).shape == (2, 1)
    with pytest.raises(ValueError, match="2 elements"):
        R.inertia(p, [1.0, 2.0, 3.0])


# ---------------------------------------------------------------------------------------------
# two_link_arm block
# ---------------------------------------------------------------------------------------------
def ctx_for(x, u, t=0.0):
    return Context(t=t, k=0, x=x, z=ca.SX(0, 1), u=u, w=ca.SX(0, 1), dt=None)


def arm_rhs(block, with_force=False):
    """The block's derivatives as a casadi Function f(x, tau[, f])."""
    x, tau, f = ca.SX.sym("x", 4), ca.SX.sym("tau", 2), ca.SX.sym("f", 2)
    u = {"tau": tau, "f": f} if with_force else {"tau": tau}
    args = [x, tau, f] if with_force else [x, tau]
    return ca.Function("arm", args, [block.derivatives(ctx_for(x, u))])


def test_arm_ports_state_and_outputs():
    b = REGISTRY["two_link_arm"].from_params("arm", {"q0": [0.1, -0.2], "dq0": [0.3, 0.4]})
    assert [(p.name, p.size, p.unit) for p in b.input_ports()] == [("tau", 2, "N m")]
    assert [p.name for p in b.output_ports()] == ["q", "dq", "p", "v"]
    assert b.n_cstate == 4 and b.state_names() == ["q1", "q2", "dq1", "dq2"]
    np.testing.assert_array_equal(b.initial_cstate(), [0.1, -0.2, 0.3, 0.4])
    x = ca.DM(b.initial_cstate())
    y = b.outputs(ctx_for(x, {"tau": ca.DM.zeros(2)}))
    np.testing.assert_allclose(np2(y["p"]), R.forward_kinematics(R.ArmParams(), [0.1, -0.2]))
    np.testing.assert_allclose(np2(y["dq"]), [0.3, 0.4])
    f = REGISTRY["two_link_arm"].from_params("arm", {"external_force": True})
    assert [p.name for p in f.input_ports()] == ["tau", "f"]


def test_arm_parameter_errors():
    cls = REGISTRY["two_link_arm"]
    with pytest.raises(ParameterError, match="parameter 'L1'") as err:
        cls.from_params("arm", {"L1": -1.0})
    assert err.value.param == "L1"
    with pytest.raises(ParameterError, match="q0"):
        cls.from_params("arm", {"q0": [0.0, 0.0, 0.0]})


def test_arm_static_equilibrium_and_force_term():
    """tau = G(q) + J^T f holds the arm still; J^T f is checked by virtual work."""
    p = R.ArmParams()
    b = REGISTRY["two_link_arm"].from_params("arm", {"external_force": True})
    rhs = arm_rhs(b, with_force=True)
    q, f = np.array([0.4, 1.1]), np.array([3.0, -7.0])
    qs = ca.SX.sym("q", 2)
    work = ca.dot(ca.DM(f), lagrangian_model(p)["tip"](qs))  # f . p(q)
    jtf = np2(ca.Function("w", [qs], [ca.gradient(work, qs)])(q))
    tau = np2(lagrangian_model(p)["G"](q)) + jtf
    xdot = np2(rhs(np.r_[q, 0, 0], tau, f))
    np.testing.assert_allclose(xdot, 0, atol=1e-12)
    # without the force term the same torque accelerates the arm
    assert np.max(np.abs(np2(rhs(np.r_[q, 0, 0], tau, [0, 0])))) > 1e-3


@pytest.mark.parametrize("g", [0.0, 9.81])
def test_arm_conserves_energy_with_zero_torque(g):
    p = R.ArmParams(g=g)
    b = REGISTRY["two_link_arm"].from_params("arm", {"g": g, "q0": [0.3, -0.8], "dq0": [1.5, -2.0]})
    rhs = arm_rhs(b)
    energy = lagrangian_model(p)["E"]
    sol = solve_ivp(lambda t, x: np2(rhs(x, [0, 0])), (0, 3), b.initial_cstate(),
                    method="DOP853", rtol=1e-11, atol=1e-11, dense_output=True)
    assert sol.success
    E = [float(energy(x[:2], x[2:])) for x in sol.y.T]
    assert np.ptp(E) < 1e-6 * max(1.0, abs(E[0]))
    assert np.ptp(sol.y[0]) > 0.5  # it really moved


# ---------------------------------------------------------------------------------------------
# computed_torque block
# ---------------------------------------------------------------------------------------------
def ct(raw):
    return REGISTRY["computed_torque"].from_params("servo", raw, 0.01)


def servo_and_plant(ctl, plant_params: R.ArmParams):
    """Closed-loop accelerations q'' of the plant under the servo, at given signals."""
    q, dq, qd, dqd, ddqd = (ca.SX.sym(n, 2) for n in ("q", "dq", "qd", "dqd", "ddqd"))
    tau = ctl.outputs(ctx_for(ca.SX(0, 1), {"q": q, "dq": dq, "qd": qd, "dqd": dqd, "ddqd": ddqd}))["tau"]
    ref = lagrangian_model(plant_params)
    ddq = ca.solve(ref["H"](q), tau - ref["Cdq"](q, dq) - ref["G"](q))
    return ca.Function("loop", [q, dq, qd, dqd, ddqd], [ddq, tau])


signals = st.tuples(pairs, rates, pairs, rates, rates)


@settings(max_examples=60, deadline=None)
@given(s=signals)
def test_exact_model_linearises_the_loop(s):
    ctl = ct({"kp": [986.96, 400.0], "kd": 62.83})
    loop = servo_and_plant(ctl, R.ArmParams())
    q, dq, qd, dqd, ddqd = (np.array(v) for v in s)
    ddq, _ = loop(q, dq, qd, dqd, ddqd)
    Kp, Kd = np.diag([986.96, 400.0]), 62.83 * np.eye(2)
    np.testing.assert_allclose(np2(ddq), ddqd - Kd @ (dq - dqd) - Kp @ (q - qd), rtol=1e-9, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(s=signals, scale=st.floats(0.3, 3.0))
def test_scaled_inertia_model_scales_the_commanded_acceleration(s, scale):
    ctl = ct({"omega_n": 10 * np.pi, "inertia_model": "scaled", "inertia_scale": scale})
    loop = servo_and_plant(ctl, R.ArmParams())
    q, dq, qd, dqd, ddqd = (np.array(v) for v in s)
    wn = 10 * np.pi
    u = ddqd - 2 * wn * (dq - dqd) - wn**2 * (q - qd)
    np.testing.assert_allclose(np2(loop(q, dq, qd, dqd, ddqd)[0]), scale * u, rtol=1e-9, atol=1e-7)


def test_mismatched_model_masses_break_linearity():
    ctl = ct({"kp": 100.0, "kd": 20.0, "m2": 12.0, "I1": 1.0})
    loop = servo_and_plant(ctl, R.ArmParams())
    q, dq, qd, dqd, ddqd = [0.3, 0.9], [0.5, -1.0], [0.0, 0.5], [0.0, 0.0], [1.0, 2.0]
    u = np.array(ddqd) - 20 * (np.array(dq) - dqd) - 100 * (np.array(q) - qd)
    assert np.max(np.abs(np2(loop(q, dq, qd, dqd, ddqd)[0]) - u)) > 0.1
    # and the torque is the model's inverse dynamics at u
    model = R.ArmParams(m2=12.0, I1=1.0)
    np.testing.assert_allclose(np2(loop(q, dq, qd, dqd, ddqd)[1]), R.inverse_dynamics(model, q, dq, u),
                               rtol=1e-12)


def test_continuous_loop_follows_critically_damped_error():
    """Evaluated continuously with an exact model, e = q - q_d obeys e'' + 2 wn e' + wn^2 e = 0."""
    wn = 8.0
    ctl = REGISTRY["computed_torque"].from_params("servo", {"omega_n": wn, "zeta": 1.0}, 0.01)
    arm = REGISTRY["two_link_arm"].from_params("arm", {"q0": [0.2, 0.1]})
    traj = REGISTRY["expression"].from_params(
        "traj", {"outputs": {"qd": ["0.5*sin(t)", "0.3*cos(t)"]}, "derivatives": 2})
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 4)
    r = traj.outputs(ctx_for(ca.SX(0, 1), {}, t))
    tau = ctl.outputs(ctx_for(ca.SX(0, 1), {"q": x[:2], "dq": x[2:], "qd": r["qd"], "dqd": r["qd_dot"],
                                            "ddqd": r["qd_ddot"]}))["tau"]
    xdot = arm.derivatives(ctx_for(x, {"tau": tau}, t))
    f = ca.Function("f", [t, x], [xdot])
    sol = solve_ivp(lambda tt, xx: np2(f(tt, xx)), (0, 1.5), arm.initial_cstate(), rtol=1e-10, atol=1e-10,
                    t_eval=np.linspace(0, 1.5, 16))
    ts = sol.t
    e0 = np.array([0.2 - 0.0, 0.1 - 0.3])
    de0 = np.array([0.0 - 0.5, 0.0 - 0.0])
    expected = (e0[:, None] + (de0 + wn * e0)[:, None] * ts) * np.exp(-wn * ts)
    e = sol.y[:2] - np.vstack([0.5 * np.sin(ts), 0.3 * np.cos(ts)])
    np.testing.assert_allclose(e, expected, atol=1e-7)


def test_gain_forms():
    a = ct({"kp": 986.96, "kd": 62.83})
    np.testing.assert_array_equal(a.Kp, 986.96 * np.eye(2))
    b = ct({"kp": [[1, 2], [3, 4]], "kd": [5, 6]})
    np.testing.assert_array_equal(b.Kp, [[1, 2], [3, 4]])
    np.testing.assert_array_equal(b.Kd, np.diag([5, 6]))
    c = ct({"omega_n": [10.0, 5.0], "zeta": 0.7})
    np.testing.assert_allclose(c.Kp, np.diag([100.0, 25.0]))
    np.testing.assert_allclose(c.Kd, np.diag([14.0, 7.0]))
    seed = ct({"omega_n": 10 * np.pi})
    np.testing.assert_allclose(np.diag(seed.Kp), 986.96, atol=0.01)
    np.testing.assert_allclose(np.diag(seed.Kd), 62.83, atol=0.01)
    assert [p.name for p in a.input_ports()] == ["q", "dq", "qd", "dqd", "ddqd"]
    assert [(p.name, p.size) for p in a.output_ports()] == [("tau", 2)]
    assert a.n_dstate == 0 and a.n_cstate == 0


@pytest.mark.parametrize(
    "raw, param, fragment",
    [
        ({}, "kp", "missing gains"),
        ({"kp": 1.0}, "kd", "kp and kd go together"),
        ({"kp": 1.0, "kd": 1.0, "omega_n": 3.0}, "omega_n", "not both"),
        ({"kp": [1, 2, 3], "kd": 1.0}, "kp", "2x2 matrix"),
        ({"omega_n": [1, 2, 3]}, "omega_n", "1 or 2 numbers"),
        ({"omega_n": -1.0}, "omega_n", "> 0"),
        ({"omega_n": 1.0, "inertia_scale": 0.5}, "inertia_scale", "only with inertia_model: scaled"),
        ({"omega_n": 1.0, "inertia_model": "scaled", "inertia_scale": 0.0}, "inertia_scale", "> 0"),
        ({"omega_n": 1.0, "inertia_model": "guess"}, "inertia_model", "one of exact, scaled"),
        ({"omega_n": 1.0, "m2": 0.0, "I2": 0.0}, "I2", "singular"),
    ],
)
def test_computed_torque_parameter_errors(raw, param, fragment):
    with pytest.raises(ParameterError, match=fragment) as err:
        ct(raw)
    assert err.value.param == param
