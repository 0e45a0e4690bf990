"""Tests of the closed-chain plant ``two_arm_object`` (seed Appendix A, Eq. 5.5, Sec. 7.7).

References are independent of the block: each arm's dynamics come from its Lagrangian
(kinetic and potential energy of the two links, differentiated by CasADi), its kinematics from
the link geometry, and integration from scipy's RK45.
"""
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import coordsim.blocks  # noqa: F401  (registers the built-in blocks)
from coordsim.blocks import closed_chain as cc
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError

TABLE_3_1 = dict(L1=1.0, L2=1.0, Lc1=0.5, Lc2=0.5, m1=20.0, m2=10.0, I1=0.8, I2=0.2)
G = 9.81
WIDE = [[-360.0, 360.0], [-360.0, 360.0]]


def make(**params):
    return REGISTRY["two_arm_object"].from_params("chain", params)


# -- independent references -----------------------------------------------------------------

def ref_arm(a, g=G):
    """Functions of (q, dq): H, C q' + G, end-effector position, J, Jdot q' from the Lagrangian."""
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    th1, th12 = q[0], q[0] + q[1]
    c1 = ca.vertcat(a["Lc1"] * ca.cos(th1), a["Lc1"] * ca.sin(th1))
    c2 = ca.vertcat(a["L1"] * ca.cos(th1) + a["Lc2"] * ca.cos(th12),
                    a["L1"] * ca.sin(th1) + a["Lc2"] * ca.sin(th12))
    ee = ca.vertcat(a["L1"] * ca.cos(th1) + a["L2"] * ca.cos(th12),
                    a["L1"] * ca.sin(th1) + a["L2"] * ca.sin(th12))
    v1, v2 = ca.jtimes(c1, q, dq), ca.jtimes(c2, q, dq)
    T = (0.5 * a["m1"] * ca.dot(v1, v1) + 0.5 * a["I1"] * dq[0] ** 2
         + 0.5 * a["m2"] * ca.dot(v2, v2) + 0.5 * a["I2"] * (dq[0] + dq[1]) ** 2)
    V = a["m1"] * g * c1[1] + a["m2"] * g * c2[1]
    H = ca.hessian(T, dq)[0]
    dTdq_dot = ca.gradient(T, dq)
    h = ca.jtimes(dTdq_dot, q, dq) - ca.gradient(T, q) + ca.gradient(V, q)
    J = ca.jacobian(ee, q)
    jdot_dq = ca.jtimes(ca.mtimes(J, dq), q, dq)
    return ca.Function("arm", [q, dq], [H, h, ee, J, jdot_dq])


REF = ref_arm(TABLE_3_1)


def evaluate(block, x, tau1, tau2):
    """Outputs, derivatives and A X = B unknowns of ``block`` at numeric arguments."""
    x, tau1, tau2 = ca.DM(x), ca.DM(tau1), ca.DM(tau2)
    ctx = Context(0.0, 0.0, x, ca.DM.zeros(0, 1), {"tau1": tau1, "tau2": tau2}, ca.DM.zeros(0, 1), None)
    out = {k: np.array(v, dtype=float).ravel() for k, v in block.outputs(ctx).items()}
    xdot = np.array(block.derivatives(ctx), dtype=float).ravel()
    sol = {k: np.array(v, dtype=float).ravel() for k, v in block.solve_chain(x, tau1, tau2).items()}
    return out, xdot, sol


def symbolic_functions(block, tau_fn):
    """(rhs(t, x), outputs(t, x)) as CasADi Functions, with torques tau_fn(t, x) -> (tau1, tau2)."""
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 8)
    tau1, tau2 = tau_fn(t, x)
    ctx = Context(t, 0, x, ca.SX(0, 1), {"tau1": tau1, "tau2": tau2}, ca.SX(0, 1), None)
    out = block.outputs(ctx)
    names = sorted(out)
    rhs = ca.Function("rhs", [t, x], [block.derivatives(ctx)])
    outs = ca.Function("outs", [t, x], [out[n] for n in names])
    return rhs, lambda tt, xx: {n: np.array(v).ravel() for n, v in zip(names, outs(tt, xx))}


def holding_torques(m, g=G, share=(0.5, 0.5)):
    """Torques that hold the chain still: each arm carries its links and a share of the object."""
    def fn(t, x):
        out = []
        for i, (q, s) in enumerate(((x[0:2], share[0]), (x[2:4], share[1]))):
            H, h, ee, J, _ = REF(q, ca.SX.zeros(2))
            out.append(h + ca.mtimes(J.T, ca.DM([0.0, s * m * g])))
        return out[0], out[1]
    return fn


def excited_torques(m, g=G):
    """Holding torques plus bounded sinusoids, so that the chain moves for the drift tests."""
    hold = holding_torques(m, g)

    def fn(t, x):
        t1, t2 = hold(t, x)
        return (t1 + 20 * ca.vertcat(ca.sin(3 * t), ca.cos(2 * t)),
                t2 - 20 * ca.vertcat(ca.sin(2 * t), 0))
    return fn


# -- consistent random states -------------------------------------------------------------------

reach = st.tuples(st.floats(-0.3, 2.3), st.floats(-1.5, 1.8))


@st.composite
def chain_states(draw):
    px, py = draw(reach)
    d = draw(st.floats(0.8, 2.5))
    for bx in (0.0, d):
        r = math.hypot(px - bx, py)
        assume(0.15 < r < 1.9)
    elbows = draw(st.tuples(st.sampled_from([-1, 1]), st.sampled_from([-1, 1])))
    v = draw(st.tuples(st.floats(-2, 2), st.floats(-2, 2)))
    mass = draw(st.floats(0.0, 20.0))
    block = make(base_distance=d, mass=mass, p0=[px, py], v0=list(v), elbow1=elbows[0], elbow2=elbows[1],
                 joint_range1=WIDE, joint_range2=WIDE)
    tau = draw(st.lists(st.floats(-300, 300), min_size=4, max_size=4))
    return block, block.initial_cstate(), np.array(tau[:2]), np.array(tau[2:])


SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])


@SETTINGS
@given(chain_states())
def test_newton_law_of_the_object(case):
    block, x, tau1, tau2 = case
    out, _, sol = evaluate(block, x, tau1, tau2)
    m = block.p["mass"]
    lhs = m * out["a"]
    rhs = out["f1"] + out["f2"] + m * np.array([0.0, -G])
    scale = 1.0 + np.abs(out["f1"]).max() + np.abs(out["f2"]).max() + m * G
    assert np.abs(lhs - rhs).max() <= 1e-11 * scale


@SETTINGS
@given(chain_states())
def test_each_arm_obeys_eq_a1_with_the_end_force(case):
    block, x, tau1, tau2 = case
    out, xdot, sol = evaluate(block, x, tau1, tau2)
    for q, dq, ddq, f, tau in ((x[0:2], x[4:6], xdot[4:6], out["f1"], tau1),
                               (x[2:4], x[6:8], xdot[6:8], out["f2"], tau2)):
        H, h, _, J, _ = (np.array(v) for v in REF(q, dq))
        lhs = H @ ddq + h.ravel() + J.T @ f
        scale = 1.0 + np.abs(tau).max() + np.abs(H @ ddq).max() + np.abs(J.T @ f).max()
        assert np.abs(lhs - tau).max() <= 1e-11 * scale
    np.testing.assert_array_equal(xdot[:4], x[4:])
    np.testing.assert_allclose(xdot[4:], np.concatenate([sol["ddq1"], sol["ddq2"]]), rtol=1e-12, atol=1e-12)


@SETTINGS
@given(chain_states())
def test_acceleration_level_constraint_holds(case):
    block, x, tau1, tau2 = case
    out, xdot, _ = evaluate(block, x, tau1, tau2)
    for q, dq, ddq in ((x[0:2], x[4:6], xdot[4:6]), (x[2:4], x[6:8], xdot[6:8])):
        _, _, _, J, jdot_dq = (np.array(v) for v in REF(q, dq))
        acc = J @ ddq + jdot_dq.ravel()
        scale = 1.0 + np.abs(J @ ddq).max() + np.abs(jdot_dq).max()
        assert np.abs(acc - out["a"]).max() <= 1e-11 * scale


@SETTINGS
@given(chain_states())
def test_consistent_initial_state_and_kinematic_outputs(case):
    block, x, tau1, tau2 = case
    out, _, _ = evaluate(block, x, tau1, tau2)
    d = block.p["base_distance"]
    _, _, e1, J1, _ = (np.array(v) for v in REF(x[0:2], x[4:6]))
    _, _, e2, J2, _ = (np.array(v) for v in REF(x[2:4], x[6:8]))
    np.testing.assert_allclose(e1.ravel(), block.p["p0"], atol=1e-12)
    np.testing.assert_allclose(e2.ravel() + [d, 0.0], block.p["p0"], atol=1e-12)
    np.testing.assert_allclose(J1 @ x[4:6], block.p["v0"], atol=1e-9)
    np.testing.assert_allclose(J2 @ x[6:8], block.p["v0"], atol=1e-9)
    np.testing.assert_allclose(out["p"], block.p["p0"], atol=1e-12)
    np.testing.assert_allclose(out["v"], block.p["v0"], atol=1e-9)
    assert np.abs(out["residual"]).max() < 1e-12 and np.abs(out["residual_v"]).max() < 1e-9
    assert np.sign(x[1]) == block.p["elbow1"] and np.sign(x[3]) == block.p["elbow2"]
    np.testing.assert_array_equal(out["q1"], x[0:2])
    np.testing.assert_array_equal(out["q2"], x[2:4])
    np.testing.assert_array_equal(out["dq1"], x[4:6])
    np.testing.assert_array_equal(out["dq2"], x[6:8])


@SETTINGS
@given(chain_states())
def test_internal_and_external_force_definitions(case):
    block, x, tau1, tau2 = case
    out, xdot, _ = evaluate(block, x, tau1, tau2)
    np.testing.assert_allclose(out["f_int"], (out["f1"] - out["f2"]) / 2, rtol=0, atol=1e-12 * (1 + np.abs(out["f1"]).max()))
    np.testing.assert_allclose(out["f_ext"], out["f1"] + out["f2"], rtol=0, atol=1e-12 * (1 + np.abs(out["f1"]).max()))
    # Squeezing with tau1 += J1^T s, tau2 -= J2^T s adds s to the internal force and changes
    # neither the motion nor the external force: the internal force lives in the null space of W.
    s = np.array([7.0, -3.0])
    J1 = np.array(REF(x[0:2], x[4:6])[3])
    J2 = np.array(REF(x[2:4], x[6:8])[3])
    out2, xdot2, _ = evaluate(block, x, tau1 + J1.T @ s, tau2 - J2.T @ s)
    scale = 1 + np.abs(out["f1"]).max() + np.abs(xdot).max()
    np.testing.assert_allclose(out2["f_int"] - out["f_int"], s, atol=1e-10 * scale)
    np.testing.assert_allclose(out2["f_ext"], out["f_ext"], atol=1e-10 * scale)
    np.testing.assert_allclose(xdot2, xdot, atol=1e-10 * scale)


def test_defaults_respect_the_joint_ranges_of_sec_7_7():
    x = make().initial_cstate()
    deg = np.degrees(x[:4])
    assert 0 < deg[0] < 180 and -180 < deg[1] < 0 and 0 < deg[2] < 180 and 0 < deg[3] < 180


def test_static_hold_nothing_moves():
    block = make(mass=10.0, p0=[1.0, 1.0])
    x0 = block.initial_cstate()
    rhs, outs = symbolic_functions(block, holding_torques(10.0))
    np.testing.assert_allclose(np.degrees(x0[:4]), [90, -90, 90, 90], atol=1e-12)  # the "L" at mid-stroke
    assert np.abs(np.array(rhs(0.0, x0))).max() < 1e-12
    o = outs(0.0, x0)
    np.testing.assert_allclose(o["f1"], [0.0, 5 * G], atol=1e-10)
    np.testing.assert_allclose(o["f2"], [0.0, 5 * G], atol=1e-10)
    np.testing.assert_allclose(o["f_int"], [0.0, 0.0], atol=1e-10)
    sol = solve_ivp(lambda t, x: np.array(rhs(t, x)).ravel(), (0.0, 2.0), x0, method="RK45",
                    rtol=1e-10, atol=1e-12)
    assert sol.success and np.abs(sol.y - x0[:, None]).max() < 1e-10


def run_drift(block, tau_fn, t_end=2.0):
    rhs, outs = symbolic_functions(block, tau_fn)
    sol = solve_ivp(lambda t, x: np.array(rhs(t, x)).ravel(), (0.0, t_end), block.initial_cstate(),
                    method="RK45", rtol=1e-10, atol=1e-12, t_eval=np.linspace(0.0, t_end, 201))
    assert sol.success
    o = [outs(t, x) for t, x in zip(sol.t, sol.y.T)]
    res = max(np.abs(v["residual"]).max() for v in o)
    res_v = max(np.abs(v["residual_v"]).max() for v in o)
    travel = np.ptp(np.array([v["p"] for v in o]), axis=0).max()
    return res, res_v, travel


# Residual bounds over 2 s (RK45, rtol 1e-10, atol 1e-12): measured 7.4e-11 m / 7.5e-10 m/s
# without stabilisation and 3.2e-12 m / 4.5e-11 m/s with alpha = beta = 10 1/s.
@pytest.mark.parametrize("alpha, bound_p, bound_v", [(0.0, 1e-9, 1e-8), (10.0, 2e-11, 2e-10)])
def test_constraint_residual_stays_small_while_the_chain_moves(alpha, bound_p, bound_v):
    block = make(baumgarte_alpha=alpha, baumgarte_beta=alpha)
    res, res_v, travel = run_drift(block, excited_torques(5.0))
    assert travel > 0.3  # the chain really moves
    assert res < bound_p and res_v < bound_v


def test_baumgarte_lowers_the_drift():
    plain = run_drift(make(), excited_torques(5.0))
    stab = run_drift(make(baumgarte_alpha=10.0, baumgarte_beta=10.0), excited_torques(5.0))
    assert stab[0] < plain[0] / 5


def test_baumgarte_error_dynamics_are_exact():
    """From a violated constraint the residual obeys e'' + 2 alpha e' + alpha^2 e = 0 exactly."""
    alpha = 4.0
    block = make(baumgarte_alpha=alpha, baumgarte_beta=alpha, mass=5.0, p0=[1.0, 1.0])
    rhs, outs = symbolic_functions(block, holding_torques(5.0))
    x0 = block.initial_cstate()
    x0[2:4] += [0.01, -0.02]  # arm 2 misses the grip, at rest
    e0 = outs(0.0, x0)["residual"]
    assert np.abs(e0).max() > 5e-3
    ts = np.linspace(0.0, 2.0, 21)
    sol = solve_ivp(lambda t, x: np.array(rhs(t, x)).ravel(), (0.0, 2.0), x0, method="RK45",
                    rtol=1e-11, atol=1e-13, t_eval=ts)
    for t, x in zip(sol.t, sol.y.T):
        expected = e0 * (1 + alpha * t) * np.exp(-alpha * t)
        np.testing.assert_allclose(outs(t, x)["residual"], expected, atol=1e-8)


def test_printed_jacobian_derivative_is_a_slip():
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    arm = cc._Arm()
    true_jdot = ca.jtimes(cc._jacobian(q, arm), q, dq)  # dJ/dt along q'
    diff_corr = ca.Function("d", [q, dq], [cc._jacobian_dot(q, dq, arm) - true_jdot])
    diff_print = ca.Function("d", [q, dq], [cc._jacobian_dot(q, dq, arm, printed=True) - true_jdot])
    rng = np.random.default_rng(1)
    for _ in range(20):
        qv, dqv = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        assert np.abs(np.array(diff_corr(qv, dqv))).max() < 1e-13
        d = np.array(diff_print(qv, dqv))
        expected = np.zeros((2, 2))
        expected[1, 0] = 2 * arm.L1 * math.sin(qv[0]) * dqv[0]  # only entry (2,1), by 2 L1 s1 q1'
        np.testing.assert_allclose(d, expected, atol=1e-13)
    # the block's corrected J-dot is also the independent reference's
    _, _, _, _, jd = REF([0.3, -1.1], [0.7, -0.4])
    np.testing.assert_allclose(np.array(cc._jacobian_dot(ca.DM([0.3, -1.1]), ca.DM([0.7, -0.4]), arm)
                                        @ ca.DM([0.7, -0.4])).ravel(), np.array(jd).ravel(), atol=1e-13)


def test_printed_jdot_drifts():
    printed = run_drift(make(jdot="printed"), excited_torques(5.0))
    corrected = run_drift(make(), excited_torques(5.0))
    assert printed[0] > 1e-4 > 1e3 * corrected[0]


def test_inverse_kinematics_branches_and_printed_slips():
    arm = cc._Arm()
    q = ca.SX.sym("q", 2)
    fk = ca.Function("fk", [q], [REF(q, ca.SX.zeros(2))[2]])
    for p in ([1.0, 1.0], [-1.0, 1.0], [-1.5, 1.0], [0.3, -1.2], [-0.4, -0.9]):
        for elbow in (1, -1):
            qs = np.array(cc._inverse_kinematics(ca.DM(p), arm, elbow)).ravel()
            np.testing.assert_allclose(np.array(fk(qs)).ravel(), p, atol=1e-12)
            assert np.sign(qs[1]) == elbow
    # printed arctan(Py/Px) loses the quadrant where Px < 0 (arm 2 of the chain sees Px < 0)
    qp = np.array(cc._inverse_kinematics(ca.DM([-1.0, 1.0]), arm, printed=True)).ravel()
    assert np.abs(np.array(fk(qp)).ravel() - [-1.0, 1.0]).max() > 1.0
    # the printed branch puts q12 >= 0, contradicting -180 < q12 < 0 of Sec. 7.7
    with pytest.raises(ParameterError, match="joint_range1"):
        make(ik="printed")
    with pytest.raises(ParameterError, match="joint_range1"):
        make(elbow1=1)


@pytest.mark.parametrize("params, name", [
    (dict(p0=[1.0, 2.5]), "p0"),
    (dict(p0=[0.0, 0.0]), "p0"),
    (dict(elbow2=-1), "joint_range2"),
    (dict(elbow1=0), "elbow1"),
    (dict(arm1={"L1": -1.0}), "arm1"),
    (dict(arm2={"mass": 3.0}), "arm2"),
    (dict(arm2="heavy"), "arm2"),
    (dict(arm1={"m2": 0.0, "I2": 0.0}), "arm1"),
    (dict(mass=-1.0), "mass"),
    (dict(jdot="literal"), "jdot"),
    (dict(baumgarte_alpha=-1.0), "baumgarte_alpha"),
    (dict(joint_range1=[0, 180]), "joint_range1"),
])
def test_parameter_errors_name_the_parameter(params, name):
    with pytest.raises(ParameterError) as err:
        make(**params)
    assert err.value.param == name and name in str(err.value)


def test_arm_parameters_override_table_3_1():
    heavy = make(arm2={"m2": 15.0, "I2": 0.3})
    assert heavy.arm1 == cc._Arm() and heavy.arm2.m2 == 15.0 and heavy.arm2.L1 == 1.0
    x = heavy.initial_cstate()
    out, xdot, _ = evaluate(heavy, x, [0.0, 0.0], [0.0, 0.0])
    a2 = dict(TABLE_3_1, m2=15.0, I2=0.3)
    H, h, _, J, _ = (np.array(v) for v in ref_arm(a2)(x[2:4], x[6:8]))
    np.testing.assert_allclose(H @ xdot[6:8] + h.ravel() + J.T @ out["f2"], [0.0, 0.0], atol=1e-10)


def test_ports_and_symbolic_feedthrough():
    block = make()
    assert block.n_cstate == 8 and block.TIME_DOMAIN == "continuous"
    assert {p.name: p.size for p in block.input_ports()} == {"tau1": 2, "tau2": 2}
    sizes = {p.name: p.size for p in block.output_ports()}
    assert sizes == {k: 2 for k in ("p", "v", "a", "q1", "dq1", "q2", "dq2", "f1", "f2", "f_int",
                                    "f_ext", "residual", "residual_v")}
    x, t1, t2 = ca.SX.sym("x", 8), ca.SX.sym("t1", 2), ca.SX.sym("t2", 2)
    out = block.outputs(Context(0, 0, x, ca.SX(0, 1), {"tau1": t1, "tau2": t2}, ca.SX(0, 1), None))
    for name, expr in out.items():
        assert expr.shape == (2, 1)
        direct = ca.depends_on(expr, ca.vertcat(t1, t2))
        assert direct == (name in ("a", "f1", "f2", "f_int", "f_ext")), name
