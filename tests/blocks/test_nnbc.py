"""Tests of the NN-based coordinator ``nnbc`` (seed Ch. 7.6-7.7).

References: the direction matrices and the internal-force torques against finite differences
of the closed-chain plant ``two_arm_object`` (its end forces, object and joint accelerations,
end-effector positions); the update against the seed's steps A-E written out in numpy; the
learning rule on a static linear force map; and the whole coordinated system (the diagram,
30 s on the CasADi VM) against the issue's bars.
"""
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from coordsim.blocks.nnbc import PRINTED_D, force_sensitivity, sign_matrix
from coordsim.engine.block import Context
from coordsim.engine.blocktest import make
from coordsim.engine.errors import ParameterError
from coordsim.engine.simulate import simulate

DIAGRAM = Path(__file__).resolve().parents[2] / "diagrams" / "ch7_two_robots_nnbc.yaml"
INPUTS = ("q1", "q2", "f1", "f2", "f1d", "f2d", "tau1", "tau2")
TAU0 = np.array([30.0, -20.0, 10.0, 40.0])  # the force map is affine: any base torque


def _chain_response(chain, x, tau):
    """End forces, object acceleration and joint accelerations of the plant at state x, torques tau."""
    ctx = Context(ca.DM(0), ca.DM(0), ca.DM(x), ca.DM.zeros(0, 1),
                  {"tau1": ca.DM(tau[:2]), "tau2": ca.DM(tau[2:])}, ca.DM.zeros(0, 1), None)
    out = chain.outputs(ctx)
    ddq = np.array(chain.derivatives(ctx)).ravel()[4:]
    F = np.concatenate([np.array(out["f1"]).ravel(), np.array(out["f2"]).ravel()])
    return F, np.array(out["a"]).ravel(), ddq


def chain_forces_fd(p0=None, mass=5.0, h=1e-3, x=None):
    """dF/dtau of the plant ``two_arm_object`` (at rest at p0, or at the state x) by central differences."""
    chain = make("two_arm_object", p0=list(p0 or (1.0, 1.0)), mass=mass)
    x = chain.initial_cstate() if x is None else np.asarray(x, dtype=float)
    cols = [(_chain_response(chain, x, TAU0 + h * e)[0] - _chain_response(chain, x, TAU0 - h * e)[0]) / (2 * h)
            for e in np.eye(4)]
    return np.column_stack(cols)


def _jacobian_fd(chain, q, arm, h=1e-6):
    """d e_i / d q_i of arm i (1 or 2) by central differences of the plant's end-effector positions."""
    def pos(qq):
        e1, e2, _, _ = chain.kinematics(ca.DM(np.concatenate([qq, np.zeros(4)])))
        return np.array(e1 if arm == 1 else e2).ravel()
    off = 0 if arm == 1 else 2
    cols = []
    for j in range(2):
        d = np.zeros(4)
        d[off + j] = h
        cols.append((pos(q + d) - pos(q - d)) / (2 * h))
    return np.column_stack(cols)


def _inputs(q, **extra):
    q = np.asarray(q, dtype=float)
    u = {"q1": q[:2], "q2": q[2:], "f1": np.zeros(2), "f2": np.zeros(2), "f1d": np.zeros(2), "f2d": np.zeros(2),
         "tau1": np.zeros(2), "tau2": np.zeros(2), **extra}
    return {n: ca.DM(v) for n, v in u.items()}


@pytest.mark.parametrize("p0,v0,mass", [((1.0, 1.0), (0.0, 0.0), 5.0), ((0.5, 1.0), (0.2, 0.0), 5.0),
                                        ((1.3, 0.9), (-0.3, 0.1), 10.0), ((0.8, 1.2), (0.1, -0.2), 0.5)])
def test_internal_torques_change_the_internal_force_alone(p0, v0, mass):
    """tau_c = [J1^T; -J2^T] g adds g to f1 and -g to f2 and changes no acceleration (the plant's A X = B,
    also moving); J from the block, the response from the plant."""
    chain = make("two_arm_object", p0=list(p0), v0=list(v0), mass=mass)
    x = chain.initial_cstate()
    block = make("nnbc", 0.01, mass=mass)
    T = np.array(block.internal_basis(_inputs(x[:4])))
    F0, a0, ddq0 = _chain_response(chain, x, TAU0)
    for g in (np.array([3.0, 0.0]), np.array([-1.5, 2.5])):
        F, a, ddq = _chain_response(chain, x, TAU0 + T @ g)
        np.testing.assert_allclose(F - F0, np.concatenate([g, -g]), atol=1e-9)
        np.testing.assert_allclose(a, a0, atol=1e-9)
        np.testing.assert_allclose(ddq, ddq0, atol=1e-9)
    # and it is [J1^T; -J2^T] with the end-effectors' own Jacobians
    np.testing.assert_allclose(T, np.vstack([_jacobian_fd(chain, x[:4], 1).T, -_jacobian_fd(chain, x[:4], 2).T]),
                               atol=1e-7)


@pytest.mark.parametrize("p0,mass", [((1.0, 1.0), 5.0), ((0.5, 1.0), 5.0), ((1.3, 0.9), 10.0)])
def test_fixed_derived_direction_is_the_sign_of_the_chain_force_sensitivity(p0, mass):
    fd = chain_forces_fd(p0, mass)
    np.testing.assert_allclose(force_sensitivity(mass=mass, operating_point=p0), fd, atol=1e-7)
    block = make("nnbc", 0.01, direction="derived_fixed", mass=mass, operating_point=list(p0))
    expected = np.where(np.abs(fd) < 1e-6, 0.0, np.sign(fd))
    np.testing.assert_array_equal(block.D, expected)


@pytest.mark.parametrize("p0,mass", [((0.7, 1.1), 5.0), ((1.4, 0.95), 10.0)])
def test_state_dependent_directions_follow_the_current_configuration(p0, mass):
    """derived_current = sign(dF/dtau), sensitivity = l dF/dtau and internal = [[J1, -J2], [-J1, J2]] / l,
    all at the joint angles of the inputs (not at the operating point)."""
    chain = make("two_arm_object", p0=list(p0), mass=mass)
    q = chain.initial_cstate()[:4]
    fd = chain_forces_fd(p0, mass)
    u = _inputs(q)
    cur = make("nnbc", 0.01, direction="derived_current", mass=mass)
    assert cur.D is None
    np.testing.assert_array_equal(np.array(cur.direction(u)), np.where(np.abs(fd) < 1e-6, 0.0, np.sign(fd)))
    sens = make("nnbc", 0.01, direction="sensitivity", mass=mass)
    np.testing.assert_allclose(np.array(sens.direction(u)), fd * 1.0, atol=1e-7)  # l = 1 m (Table 3.1)
    J1, J2 = _jacobian_fd(chain, q, 1), _jacobian_fd(chain, q, 2)
    internal = np.array(make("nnbc", 0.01).direction(u))
    np.testing.assert_allclose(internal, np.block([[J1, -J2], [-J1, J2]]), atol=1e-7)
    # the signs at the current configuration differ from those at mid-stroke
    assert not np.array_equal(np.array(cur.direction(u)), make("nnbc", 0.01, direction="derived_fixed").D)


def test_internal_direction_sees_only_the_internal_force_error():
    """D^T e = (2 / l) T_I e_I for any configuration: the external error e_1 + e_2 does not train; the printed
    D sees only the external error."""
    rng = np.random.default_rng(5)
    block = make("nnbc", 0.01)
    for _ in range(5):
        u = _inputs(rng.uniform([0.3, -2.5, 0.3, 0.5], [2.8, -0.5, 2.8, 2.5]))
        D, T = np.array(block.direction(u)), np.array(block.internal_basis(u))
        e_ext = rng.normal(size=2)
        np.testing.assert_allclose(D.T @ np.concatenate([e_ext, e_ext]), 0.0, atol=1e-12)
        e1, e2 = rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(D.T @ np.concatenate([e1, e2]), 2.0 * T @ ((e1 - e2) / 2), atol=1e-12)
    internal = np.array([1.0, 0.3, -1.0, -0.3])
    external = np.array([1.0, 0.3, 1.0, 0.3])
    assert np.allclose(PRINTED_D.T @ internal, 0) and not np.allclose(PRINTED_D.T @ external, 0)


def test_direction_presets_and_matrix():
    printed = np.array([[-1, -1, 1, 1], [1, 1, 1, 1], [-1, -1, 1, 1], [1, 1, 1, 1]], dtype=float)  # Sec. 7.7
    np.testing.assert_array_equal(make("nnbc", 0.01, direction="printed").D, printed)
    neg = make("nnbc", 0.01, direction="printed_rows34_negated").D
    np.testing.assert_array_equal(neg[:2], printed[:2])
    np.testing.assert_array_equal(neg[2:], -printed[2:])
    M = np.arange(16.0).reshape(4, 4) - 7.5
    np.testing.assert_array_equal(make("nnbc", 0.01, direction="matrix", direction_matrix=M.tolist()).D, M)
    np.testing.assert_array_equal(sign_matrix([[1e-20, -2.0], [3.0, 0.0]]), [[0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_array_equal(np.array(sign_matrix(ca.DM([[1e-20, -2.0], [3.0, 0.0]]))),
                                  [[0.0, -1.0], [1.0, 0.0]])
    assert make("nnbc", 0.01).D is None  # the default depends on the configuration


@pytest.mark.parametrize("params,name", [
    ({"direction": "matrix"}, "direction_matrix"),
    ({"direction_matrix": np.eye(4).tolist()}, "direction_matrix"),
    ({"direction": "matrix", "direction_matrix": [[1, 0, 0, 0]] * 4}, "direction_matrix"),
    ({"direction": "derived"}, "direction"),
    ({"push_penalty": -0.1}, "push_penalty"),
    ({"tau_max": [10.0, 20.0]}, "tau_max"),
    ({"tau_max": -1.0}, "tau_max"),
    ({"force_range": [[5.0, -5.0]]}, "force_range"),
    ({"q_range": [[0, 1], [0, 1]]}, "q_range"),
    ({"operating_point": [3.0, 3.0]}, "operating_point"),
    ({"direction": "derived_fixed", "operating_point": [0.2, -1.0]}, "operating_point"),  # Sec. 7.7 ranges
    ({"arm1": {"L9": 1.0}}, "arm1"),
])
def test_parameter_errors_name_the_parameter(params, name):
    with pytest.raises(ParameterError) as info:
        make("nnbc", 0.01, **params)
    assert info.value.param == name


def _symbols(block):
    z, k = ca.SX.sym("z", block.n_dstate), ca.SX.sym("k")
    us = {p.name: ca.SX.sym(p.name, p.size) for p in block.input_ports()}
    return z, k, us, Context(k * 0.01, k, ca.SX(0, 1), z, us, ca.SX(0, 1), 0.01)


def test_outputs_do_not_feed_through_and_start_at_zero():
    block = make("nnbc", 0.01, hidden=3)
    z, k, us, ctx = _symbols(block)
    out = block.outputs(ctx)
    for name in ("tau_c", "tau_c1", "tau_c2"):
        assert not any(ca.depends_on(out[name], us[i]) for i in INPUTS)
    f = ca.Function("o", [z], [out["tau_c"], out["tau_c1"], out["tau_c2"]])
    tc, tc1, tc2 = (np.array(v).ravel() for v in f(block.initial_dstate()))
    np.testing.assert_allclose(tc, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.concatenate([tc1, tc2]), tc)


def test_disabled_coordinator_has_no_state_and_zero_output():
    block = make("nnbc", 0.01, enabled=False)
    assert block.n_dstate == 0
    z, k, us, ctx = _symbols(block)
    np.testing.assert_array_equal(np.array(ca.DM(block.outputs(ctx)["tau_c"])).ravel(), np.zeros(4))


def _sig(x):
    return 1.0 / (1.0 + np.exp(-x))


def _np_jacobian(q, L1=1.0, L2=1.0):
    s1, c1, s12, c12 = np.sin(q[0]), np.cos(q[0]), np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([[-(L1 * s1 + L2 * s12), -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])


def _reference_update(w, act, x_new, signal, n_in, n_h, gains, train=True):
    """Seed Sec. 7.6 steps C-E (W_1j1(t + dt) in step D) with the error signal given, then steps A-B."""
    eta, eta1, eta_th, eta1_th = gains
    a = n_h * n_in
    W = w[:a].reshape(n_h, n_in, order="F")
    th1 = w[a:a + n_h]
    W1 = w[a + n_h:a + n_h + 4 * n_h].reshape(4, n_h, order="F")
    th2 = w[a + n_h + 4 * n_h:]
    x, h, o = act[:n_in], act[n_in:n_in + n_h], act[n_in + n_h:]
    if train:
        d11 = signal * o * (1 - o)                        # step C: e_s^T diag(x(1 - x))
        W1 = W1 + eta1 * np.outer(d11, h)
        dj = (d11 @ W1) * h * (1 - h)                     # step D with the updated W_1j1
        W = W + eta * np.outer(dj, x)
        th2, th1 = th2 + eta1_th * d11, th1 + eta_th * dj  # step E
    h_new = _sig(W @ x_new + th1)
    o_new = _sig(W1 @ h_new + th2)
    w_new = np.concatenate([W.ravel(order="F"), th1, W1.ravel(order="F"), th2])
    return np.concatenate([w_new, x_new, h_new, o_new])


@pytest.mark.parametrize("k,direction,kappa", [(7, "derived_fixed", 0.0), (7, "printed", 0.0), (0, "derived_fixed", 0.0),
                                               (7, "internal", 0.3), (0, "internal", 0.3), (7, "derived_current", 0.2)])
def test_update_follows_the_seed_steps(k, direction, kappa):
    gains = (0.03, 0.02, 0.05, 0.04)
    tmax = np.array([10.0, 20.0, 30.0, 40.0])
    block = make("nnbc", 0.01, hidden=3, hidden_size=2, direction=direction, eta=gains[0], eta1=gains[1],
                 eta_theta=gains[2], eta1_theta=gains[3], tau_max=tmax.tolist(), push_penalty=kappa,
                 q_range=[[-4.0, 4.0]], force_range=[[-100.0, 100.0]], tau_range=[[-300.0, 300.0]], seed=3,
                 init_spread=0.8)
    rng = np.random.default_rng(11)
    n_in, n_h = 16, 6
    z0 = block.initial_dstate()
    z0[block.net.size:] = np.concatenate([rng.uniform(0, 1, n_in), rng.uniform(0.05, 0.95, n_h),
                                          rng.uniform(0.05, 0.95, 4)])
    u = {"q1": [1.4, -1.2], "q2": [1.7, 1.1], "f1": [8.0, 27.0], "f2": [-6.0, 22.0], "f1d": [1.0, 24.5],
         "f2d": [1.0, 24.5], "tau1": [120.0, 40.0], "tau2": [-90.0, -30.0]}
    ctx = Context(ca.DM(k * 0.01), ca.DM(k), ca.DM.zeros(0, 1), ca.DM(z0), {n: ca.DM(v) for n, v in u.items()},
                  ca.DM.zeros(0, 1), 0.01)
    got = np.array(block.update(ctx)).ravel()
    x_new = np.concatenate([(np.array(u["q1"] + u["q2"]) + 4.0) / 8.0,
                            (np.array(u["f1"] + u["f2"]) + 100.0) / 200.0,
                            (np.array(u["f1d"] + u["f2d"]) + 100.0) / 200.0,
                            (np.array(u["tau1"] + u["tau2"]) + 300.0) / 600.0])
    e = np.array(u["f1d"] + u["f2d"]) - np.array(u["f1"] + u["f2"])
    J1, J2 = _np_jacobian(u["q1"]), _np_jacobian(u["q2"])
    if direction == "internal":
        D = np.block([[J1, -J2], [-J1, J2]])
    elif direction == "derived_current":
        D = np.sign(chain_forces_fd(x=np.concatenate([u["q1"], u["q2"], np.zeros(4)])))
    else:
        D = block.D
    T = np.vstack([J1.T, -J2.T])
    tau_c = z0[-4:] * 2 * tmax - tmax                     # the torque acting now (stored output)
    push = tau_c - T @ np.linalg.solve(T.T @ T, T.T @ tau_c)
    signal = D.T @ e - kappa * push
    want = _reference_update(z0[:block.net.size], z0[block.net.size:], x_new, signal, n_in, n_h, gains,
                             train=k > 0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    # the output of the next hit is the stored output layer, scaled to (-tau_max, tau_max)
    ctx2 = Context(ca.DM(0), ca.DM(k + 1), ca.DM.zeros(0, 1), ca.DM(got), {}, ca.DM.zeros(0, 1), 0.01)
    tc = np.array(block.outputs(ctx2)["tau_c"]).ravel()
    np.testing.assert_allclose(tc, want[-4:] * 2 * tmax - tmax)


def _learn_static_map(block, S, F0, Fd, q, steps):
    """Close the loop over the static force map F = F0 + S tau_c at the joint angles q; returns
    |internal error| per step and the last tau_c."""
    z, k, us, ctx = _symbols(block)
    out = ca.Function("o", [z], [block.outputs(ctx)["tau_c"]])
    upd = ca.Function("u", [z, k, *us.values()], [block.update(ctx)])
    zz, errs = block.initial_dstate(), []
    for i in range(steps):
        tau_c = np.array(out(zz)).ravel()
        F = F0 + S @ tau_c
        e = Fd - F
        errs.append(np.linalg.norm((e[:2] - e[2:]) / 2))
        zz = upd(zz, i, q[:2], q[2:], F[:2], F[2:], Fd[:2], Fd[2:], [50.0, 50.0], [50.0, -50.0])
    return np.array(errs), tau_c


def _push_norm(tau_c, q):
    T = np.vstack([_np_jacobian(q[:2]).T, -_np_jacobian(q[2:]).T])
    return np.linalg.norm(tau_c - T @ np.linalg.lstsq(T, tau_c, rcond=None)[0])


def test_learning_rule_removes_an_internal_force_through_the_direction_matrix():
    """Theorem 7.2's premise: with the internal D (or sign(dF/dtau_c)) the training drives the internal force
    error of a static force map to zero; the printed D and -D drive it away. The push term removes the push
    that the random initial weights put into tau_c, and the internal error still vanishes."""
    q = make("two_arm_object", p0=[1.0, 1.0]).initial_cstate()[:4]
    S = force_sensitivity()
    F0, Fd = np.array([10.0, 25.0, -10.0, 25.0]), np.array([0.0, 25.0, 0.0, 25.0])
    for direction in ("internal", "derived_fixed"):
        err, _ = _learn_static_map(make("nnbc", 0.01, hidden=4, direction=direction, push_penalty=0.0),
                                   S, F0, Fd, q, 300)
        assert err[-1] < 1e-3 * err[0]
    plain, tau_plain = _learn_static_map(make("nnbc", 0.01, hidden=4, push_penalty=0.0), S, F0, Fd, q, 600)
    pen, tau_pen = _learn_static_map(make("nnbc", 0.01, hidden=4, push_penalty=0.1), S, F0, Fd, q, 600)
    assert pen[-1] < 5e-3 * pen[0]
    assert _push_norm(tau_pen, q) < 0.2 * _push_norm(tau_plain, q)
    assert _push_norm(tau_pen, q) < 0.1 * np.linalg.norm(tau_pen)
    printed, _ = _learn_static_map(make("nnbc", 0.01, hidden=4, direction="printed", push_penalty=0.0),
                                   S, F0, Fd, q, 300)
    assert printed[-1] > printed[0]
    wrong, _ = _learn_static_map(make("nnbc", 0.01, hidden=4, direction="matrix", push_penalty=0.0,
                                      direction_matrix=(-sign_matrix(S)).tolist()), S, F0, Fd, q, 300)
    assert wrong[-1] > wrong[0]


# -- the coordinated two-arm system (the diagram, 3,000 samples) --------------------------------

TEN_KG = {"servo/chain.mass": 10.0, "forces.mass": 10.0, "nnbc.mass": 10.0, "nnbc.hidden": 20}


def _run(**overrides):
    return simulate(DIAGRAM, {"simulation.jit": "off", **overrides})


@pytest.fixture(scope="module")
def runs():
    return {
        "none": _run(**{"nnbc.enabled": False}),
        "default": _run(),
        "small": _run(**{"nnbc.hidden": 5, "nnbc.seed": 1}),
        "none10": _run(**TEN_KG, **{"nnbc.enabled": False}),
        "default10": _run(**TEN_KG),
        "printed": _run(**{"nnbc.direction": "printed", "nnbc.push_penalty": 0.0}),
        "fixed_no_push_term": _run(**{"nnbc.direction": "derived_fixed", "nnbc.push_penalty": 0.0}),
    }


@pytest.mark.parametrize("case,base", [("default", "none"), ("small", "none"), ("default10", "none10")])
def test_default_coordinator_meets_both_bars(runs, case, base):
    """Issue bars, windows 2-3: RMS internal force in X at least 85 % lower, RMS object position error in X
    and Y at most 5 mm higher; at 5 kg (15 hidden nodes, and 5 with another weight seed) and 10 kg."""
    none, nn = runs[base].metrics, runs[case].metrics
    for w in (1, 2):
        assert nn["f_int_x"][w] <= 0.15 * none["f_int_x"][w]
        assert nn["f_int_y"][w] < 0.5 * none["f_int_y"][w]
        for pos in ("pos_x", "pos_y"):
            assert nn[pos][w] - none[pos][w] <= 0.005


def test_without_the_push_term_the_fixed_signs_make_the_object_sag(runs):
    """The previous default (signs at mid-stroke, the seed's step C): internal force down, Y error beyond the bar."""
    none, nn = runs["none"].metrics, runs["fixed_no_push_term"].metrics
    assert nn["f_int_x"][1] <= 0.15 * none["f_int_x"][1]
    assert nn["pos_y"][1] - none["pos_y"][1] > 0.005


def test_printed_direction_does_not_lower_the_internal_force(runs):
    none, pr = runs["none"].metrics, runs["printed"].metrics
    for w in (1, 2):
        assert pr["f_int_x"][w] > 0.8 * none["f_int_x"][w]


def test_default_coordinator_does_not_push(runs):
    """The learned tau_c stays among the internal-force torques: its push part (I - P_I) tau_c is small."""
    r = runs["default"]
    tau_c, q1, q2 = r["nnbc.tau_c"], r["servo/chain.q1"], r["servo/chain.q2"]
    push = [_push_norm(tau_c[k], np.concatenate([q1[k], q2[k]])) for k in range(1001, len(r.t))]
    assert np.sqrt(np.mean(np.square(push))) < 0.1 * np.sqrt(np.mean(np.sum(np.square(tau_c[1001:]), axis=1)))


def test_coordinated_chain_stays_physical(runs):
    r = runs["default"]
    m, g = 5.0, 9.81
    f = r["servo/chain.f1"] + r["servo/chain.f2"]
    np.testing.assert_allclose(f, m * (r["servo/chain.a"] + [0.0, g]), rtol=1e-8, atol=1e-8 * m * g)
    assert np.max(np.abs(r["servo/chain.residual"])) < 1e-8
    # tau_i = tau_ip + tau_ic: the coordinator's torque reaches the joints
    tau_c = r["nnbc.tau_c"]
    assert 1.0 < np.max(np.abs(tau_c)) < 50.0
    np.testing.assert_allclose(r["servo/tau1.y"], r["servo/servo1.tau"] + tau_c[:, :2], atol=1e-9)
    np.testing.assert_allclose(r["servo/tau2.y"], r["servo/servo2.tau"] + tau_c[:, 2:], atol=1e-9)
