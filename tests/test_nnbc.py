"""Tests of the NN-based coordinator ``nnbc`` (seed Ch. 7.6-7.7).

References: the direction matrix against finite differences of the closed-chain plant's end
forces; the update against the seed's steps A-E written out in numpy; the learning rule on a
static linear force map; and the whole coordinated system (the diagram, 30 s on the CasADi VM).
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

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "ch7_two_robots_nnbc.yaml"
INPUTS = ("q1", "q2", "f1", "f2", "f1d", "f2d", "tau1", "tau2")


def chain_forces_fd(p0, mass=5.0, h=1e-3):
    """dF/dtau of the plant ``two_arm_object`` at rest at p0, by central differences of its outputs."""
    chain = make("two_arm_object", p0=list(p0), mass=mass)
    x = ca.DM(chain.initial_cstate())

    def forces(tau):
        ctx = Context(ca.DM(0), ca.DM(0), x, ca.DM.zeros(0, 1),
                      {"tau1": ca.DM(tau[:2]), "tau2": ca.DM(tau[2:])}, ca.DM.zeros(0, 1), None)
        out = chain.outputs(ctx)
        return np.concatenate([np.array(out["f1"]).ravel(), np.array(out["f2"]).ravel()])

    tau0 = np.array([30.0, -20.0, 10.0, 40.0])  # affine map: any base torque
    return np.column_stack([(forces(tau0 + h * e) - forces(tau0 - h * e)) / (2 * h) for e in np.eye(4)])


@pytest.mark.parametrize("p0,mass", [((1.0, 1.0), 5.0), ((0.5, 1.0), 5.0), ((1.3, 0.9), 10.0)])
def test_derived_direction_is_the_sign_of_the_chain_force_sensitivity(p0, mass):
    fd = chain_forces_fd(p0, mass)
    np.testing.assert_allclose(force_sensitivity(mass=mass, operating_point=p0), fd, atol=1e-7)
    block = make("nnbc", 0.01, mass=mass, operating_point=list(p0))
    expected = np.where(np.abs(fd) < 1e-6, 0.0, np.sign(fd))
    np.testing.assert_array_equal(block.D, expected)


def test_derived_direction_at_mid_stroke_sees_only_the_internal_force():
    """At the L pose the end forces respond to tau_c in opposite directions (rows 3-4 = -rows 1-2), so
    D^T e depends on e_1 - e_2 only; the printed D depends on e_1 + e_2 only."""
    D = make("nnbc", 0.01).D
    np.testing.assert_array_equal(D[2:], -D[:2])
    assert np.all(np.any(D != 0, axis=0))
    internal = np.array([1.0, 0.3, -1.0, -0.3])
    external = np.array([1.0, 0.3, 1.0, 0.3])
    assert np.allclose(D.T @ external, 0) and not np.allclose(D.T @ internal, 0)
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


@pytest.mark.parametrize("params,name", [
    ({"direction": "matrix"}, "direction_matrix"),
    ({"direction_matrix": np.eye(4).tolist()}, "direction_matrix"),
    ({"direction": "matrix", "direction_matrix": [[1, 0, 0, 0]] * 4}, "direction_matrix"),
    ({"tau_max": [10.0, 20.0]}, "tau_max"),
    ({"tau_max": -1.0}, "tau_max"),
    ({"force_range": [[5.0, -5.0]]}, "force_range"),
    ({"q_range": [[0, 1], [0, 1]]}, "q_range"),
    ({"operating_point": [3.0, 3.0]}, "operating_point"),
    ({"operating_point": [0.2, -1.0]}, "operating_point"),  # outside the joint ranges of Sec. 7.7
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


def _reference_update(w, act, x_new, e, D, n_in, n_h, gains, train=True):
    """Seed Sec. 7.6 steps C-E (W_1j1(t + dt) in step D), then steps A-B on the new input."""
    eta, eta1, eta_th, eta1_th = gains
    a = n_h * n_in
    W = w[:a].reshape(n_h, n_in, order="F")
    th1 = w[a:a + n_h]
    W1 = w[a + n_h:a + n_h + 4 * n_h].reshape(4, n_h, order="F")
    th2 = w[a + n_h + 4 * n_h:]
    x, h, o = act[:n_in], act[n_in:n_in + n_h], act[n_in + n_h:]
    if train:
        d11 = (e @ D) * o * (1 - o)                       # step C: [X^d - X]^T D diag(x(1 - x))
        W1 = W1 + eta1 * np.outer(d11, h)
        dj = (d11 @ W1) * h * (1 - h)                     # step D with the updated W_1j1
        W = W + eta * np.outer(dj, x)
        th2, th1 = th2 + eta1_th * d11, th1 + eta_th * dj  # step E
    h_new = _sig(W @ x_new + th1)
    o_new = _sig(W1 @ h_new + th2)
    w_new = np.concatenate([W.ravel(order="F"), th1, W1.ravel(order="F"), th2])
    return np.concatenate([w_new, x_new, h_new, o_new])


@pytest.mark.parametrize("k,direction", [(7, "derived"), (7, "printed"), (0, "derived")])
def test_update_follows_the_seed_steps(k, direction):
    gains = (0.03, 0.02, 0.05, 0.04)
    block = make("nnbc", 0.01, hidden=3, hidden_size=2, direction=direction, eta=gains[0], eta1=gains[1],
                 eta_theta=gains[2], eta1_theta=gains[3], tau_max=[10.0, 20.0, 30.0, 40.0],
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
    want = _reference_update(z0[:block.net.size], z0[block.net.size:], x_new, e, block.D, n_in, n_h,
                             gains, train=k > 0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    # the output of the next hit is the stored output layer, scaled to (-tau_max, tau_max)
    ctx2 = Context(ca.DM(0), ca.DM(k + 1), ca.DM.zeros(0, 1), ca.DM(got), {}, ca.DM.zeros(0, 1), 0.01)
    tc = np.array(block.outputs(ctx2)["tau_c"]).ravel()
    np.testing.assert_allclose(tc, want[-4:] * 2 * np.array([10.0, 20.0, 30.0, 40.0]) - [10.0, 20.0, 30.0, 40.0])


def _learn_static_map(block, S, F0, Fd, steps):
    """Close the loop over the static force map F = F0 + S tau_c; returns |internal error| per step."""
    z, k, us, ctx = _symbols(block)
    out = ca.Function("o", [z], [block.outputs(ctx)["tau_c"]])
    upd = ca.Function("u", [z, k, *us.values()], [block.update(ctx)])
    zz, errs = block.initial_dstate(), []
    for i in range(steps):
        F = F0 + S @ np.array(out(zz)).ravel()
        e = Fd - F
        errs.append(np.linalg.norm((e[:2] - e[2:]) / 2))
        zz = upd(zz, i, [1.57, -1.57], [1.57, 1.57], F[:2], F[2:], Fd[:2], Fd[2:], [50.0, 50.0], [50.0, -50.0])
    return np.array(errs)


def test_learning_rule_removes_an_internal_force_through_the_direction_matrix():
    """Theorem 7.2's premise: with D = sign(dF/dtau_c) the training drives the internal force error
    of a static force map to zero; the printed D and -D drive it away."""
    S = force_sensitivity()
    F0, Fd = np.array([10.0, 25.0, -10.0, 25.0]), np.array([0.0, 25.0, 0.0, 25.0])
    good = _learn_static_map(make("nnbc", 0.01, hidden=4), S, F0, Fd, 300)
    assert good[-1] < 1e-3 * good[0]
    printed = _learn_static_map(make("nnbc", 0.01, hidden=4, direction="printed"), S, F0, Fd, 300)
    assert printed[-1] > printed[0]
    wrong = _learn_static_map(make("nnbc", 0.01, hidden=4, direction="matrix",
                                   direction_matrix=(-sign_matrix(S)).tolist()), S, F0, Fd, 300)
    assert wrong[-1] > wrong[0]


# -- the coordinated two-arm system (the diagram, 3,000 samples) --------------------------------

def _run(**overrides):
    return simulate(DIAGRAM, {"simulation.jit": "off", **overrides})


@pytest.fixture(scope="module")
def runs():
    return {"none": _run(**{"nnbc.enabled": False}), "derived": _run(), "printed": _run(**{"nnbc.direction": "printed"})}


def test_derived_direction_lowers_the_internal_force_clearly(runs):
    none, nn = runs["none"].metrics, runs["derived"].metrics
    for w in (1, 2):  # the windows after the first cycle
        assert nn["f_int_x"][w] < 0.15 * none["f_int_x"][w]
        assert nn["f_int_y"][w] < 0.5 * none["f_int_y"][w]
        # the servos keep tracking X: well under the 5 mm bound
        assert nn["pos_x"][w] - none["pos_x"][w] < 0.005


def test_printed_direction_does_not_lower_the_internal_force(runs):
    none, pr = runs["none"].metrics, runs["printed"].metrics
    for w in (1, 2):
        assert pr["f_int_x"][w] > 0.8 * none["f_int_x"][w]


def test_coordinated_chain_stays_physical(runs):
    r = runs["derived"]
    m, g = 5.0, 9.81
    f = r["servo/chain.f1"] + r["servo/chain.f2"]
    np.testing.assert_allclose(f, m * (r["servo/chain.a"] + [0.0, g]), rtol=1e-8, atol=1e-8 * m * g)
    assert np.max(np.abs(r["servo/chain.residual"])) < 1e-8
    # tau_i = tau_ip + tau_ic: the coordinator's torque reaches the joints
    tau_c = r["nnbc.tau_c"]
    assert 1.0 < np.max(np.abs(tau_c)) < 50.0
    np.testing.assert_allclose(r["servo/tau1.y"], r["servo/servo1.tau"] + tau_c[:, :2], atol=1e-9)
    np.testing.assert_allclose(r["servo/tau2.y"], r["servo/servo2.tau"] + tau_c[:, 2:], atol=1e-9)
