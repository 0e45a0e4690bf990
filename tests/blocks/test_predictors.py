"""Self-tuning and neural predictors (seed Ch. 3.5 and Ch. 4) and the vector-node perceptron.

Blocks are run without the engine: outputs and update are compiled once into a CasADi
Function over SX symbols and iterated. References are computed independently with numpy /
scipy (Diophantine predictor, forward simulation, automatic differentiation).
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings, strategies as st
from scipy.signal import lfilter

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.blocks.nnet import Perceptron, scale, sigmoid, unscale
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError


def compile_block(blk, dt=1.0):
    """F(z, t, *inputs) -> (*outputs, z_next) over SX, inputs/outputs in port order."""
    z = ca.SX.sym("z", blk.n_dstate)
    t = ca.SX.sym("t")
    u = {p.name: ca.SX.sym(p.name, p.size) for p in blk.input_ports()}
    ctx = Context(t, t / dt, ca.SX(0, 1), z, u, ca.SX(0, 1), dt)
    out = blk.outputs(ctx)
    outs = [ca.SX(out[p.name]) for p in blk.output_ports()]
    zn = ca.SX(blk.update(ctx)) if blk.n_dstate else ca.SX(0, 1)
    ins = [u[p.name] for p in blk.input_ports()]
    return ca.Function(blk.name, [z, t] + ins, outs + [zn])


# ---------------------------------------------------------------------------------------
# vector-node perceptron


def _numpy_forward_nodes(net, w, X):
    """Eq. 4.18-4.21 node by node: X is a list of input node vectors."""
    W, th1, W1, th2 = (np.array(v) for v in net.unpack(ca.DM(w)))
    th1, th2 = th1.ravel(), th2.ravel()
    m, p = net.hidden_size, net.out_size
    offs = np.cumsum((0,) + net.in_sizes)
    H = []
    for j in range(net.n_hidden):
        O = sum(W[j * m:(j + 1) * m, offs[i]:offs[i + 1]] @ X[i] for i in range(len(X)))
        H.append(1.0 / (1.0 + np.exp(-O - th1[j * m:(j + 1) * m])))
    Y = []
    for k in range(net.n_out):
        O = sum(W1[k * p:(k + 1) * p, j * m:(j + 1) * m] @ H[j] for j in range(net.n_hidden))
        Y.append(1.0 / (1.0 + np.exp(-O - th2[k * p:(k + 1) * p])))
    return np.concatenate(H), np.concatenate(Y)


@pytest.mark.parametrize("coupling,in_sizes,m,p", [("full", (2, 2, 3), 4, 2), ("diagonal", (2, 2, 2), 2, 2)])
def test_perceptron_forward_matches_node_equations(coupling, in_sizes, m, p):
    net = Perceptron(in_sizes, 3, m, 2, p, coupling)
    rng = np.random.default_rng(1)
    w = net.initial_weights(rng, 1.0)
    X = [rng.uniform(0, 1, n) for n in in_sizes]
    h, o = net.forward(ca.DM(w), ca.DM(np.concatenate(X)))
    h_ref, o_ref = _numpy_forward_nodes(net, w, X)
    np.testing.assert_allclose(np.array(h).ravel(), h_ref, rtol=1e-12)
    np.testing.assert_allclose(np.array(o).ravel(), o_ref, rtol=1e-12)


@pytest.mark.parametrize("coupling,in_sizes,m,p", [("full", (2, 3), 3, 2), ("diagonal", (2, 2, 2), 2, 2)])
def test_bp_increment_is_minus_gain_times_autodiff_gradient(coupling, in_sizes, m, p):
    """Eq. 4.31/4.39/4.44/4.47 with the activations of the same forward pass = -eta grad E (Eq. 4.22)."""
    net = Perceptron(in_sizes, 3, m, 2, p, coupling)
    rng = np.random.default_rng(7)
    w0 = net.initial_weights(rng, 1.0)
    x0 = rng.uniform(0, 1, net.n_in)
    tgt = rng.uniform(0, 1, net.n_o)
    w = ca.SX.sym("w", net.n_weights)
    grad = ca.Function("g", [w], [ca.gradient(net.cost(w, x0, tgt), w)])(w0)
    grad = np.array(grad).ravel() * net.structure()
    h, o = net.forward(ca.DM(w0), ca.DM(x0))
    eta, eta1, eta_t, eta1_t = 0.3, 0.7, 0.11, 0.05
    dw = np.array(net.increment(ca.DM(w0), ca.DM(x0), h, o, ca.DM(tgt) - o, eta, eta1, eta_t, eta1_t)).ravel()
    a, b, c, e = net._offsets()
    gains = np.concatenate([np.full(a, eta), np.full(b - a, eta_t), np.full(c - b, eta1), np.full(e - c, eta1_t)])
    np.testing.assert_allclose(dw, -gains * grad, rtol=1e-10, atol=1e-14)
    if coupling == "diagonal":
        assert np.all(dw[net.structure() == 0] == 0)


@settings(max_examples=25, deadline=None)
@given(batch=st.integers(1, 5), seed=st.integers(0, 2**16), coupling=st.sampled_from(["full", "diagonal"]))
def test_batched_increment_is_the_sum_of_single_increments(batch, seed, coupling):
    """B activation sets as columns give the sum of the B one-set increments (the stored-gradient
    predictor uses this to apply its D increments in one product)."""
    net = Perceptron((2, 2), 3, 2, 2, 2, coupling)
    rng = np.random.default_rng(seed)
    w = ca.DM(net.initial_weights(rng, 1.0))
    X = rng.uniform(0, 1, (net.n_in, batch))
    H = rng.uniform(0, 1, (net.n_h, batch))
    O = rng.uniform(0, 1, (net.n_o, batch))
    E = rng.uniform(-1, 1, (net.n_o, batch))
    gains = (0.3, 0.7, 0.11, 0.05)
    together = np.array(net.increment(w, ca.DM(X), ca.DM(H), ca.DM(O), ca.DM(E), *gains)).ravel()
    one_by_one = sum(np.array(net.increment(w, ca.DM(X[:, b]), ca.DM(H[:, b]), ca.DM(O[:, b]), ca.DM(E[:, b]),
                                            *gains)).ravel() for b in range(batch))
    np.testing.assert_allclose(together, one_by_one, rtol=1e-12, atol=1e-15)

def test_scaling_round_trip_and_relative_error_invariance():
    lo, hi = np.array([-3.0, 10.0]), np.array([5.0, 30.0])
    y = np.array([1.0, 12.0])
    ys = np.array(scale(ca.DM(y), lo, hi)).ravel()
    np.testing.assert_allclose(ys, (y - lo) / (hi - lo))
    np.testing.assert_allclose(np.array(unscale(ca.DM(ys), lo, hi)).ravel(), y)
    # Eq. 4.17: the relative error is the same scaled and unscaled.
    yhat = np.array([2.0, 11.0])
    rel = np.abs(y - yhat) / (hi - lo)
    rel_s = np.abs(ys - np.array(scale(ca.DM(yhat), lo, hi)).ravel())
    np.testing.assert_allclose(rel, rel_s)
    assert float(sigmoid(ca.DM(0.0))) == 0.5


def test_perceptron_rejects_inconsistent_sizes():
    with pytest.raises(ValueError, match="diagonal"):
        Perceptron((2, 3), 2, 2, 1, 2, "diagonal")
    with pytest.raises(ValueError):
        Perceptron((), 2, 2, 1, 2)


# ---------------------------------------------------------------------------------------
# self-tuning predictor

A_TRUE = np.array([1.0, -0.5, 0.3])       # A(z^-1) = 1 - 0.5 z^-1 + 0.3 z^-2
B_TRUE = np.array([0.8, 0.25])            # B(z^-1) = 0.8 + 0.25 z^-1
C_TRUE = np.array([1.0, 0.4])             # C(z^-1) = 1 + 0.4 z^-1


def simulate_armax(r, xi, a, b, c, d0):
    """A y(k) = B r(k - d0) + C xi(k) from rest (all signals zero before k = 0)."""
    N = len(r)
    rd = np.concatenate([np.zeros(d0), r[:N - d0]])
    return lfilter(b, a, rd) + lfilter(c, a, xi)


def theta_of(a, b, c):
    return np.concatenate([a[1:], b, c[1:]])


def run_stp(params, y, r, yd_rows):
    blk = REGISTRY["self_tuning_predictor"].from_params("stp", params, 1.0)
    F = compile_block(blk)
    z = ca.DM(blk.initial_dstate())
    rec = {p.name: [] for p in blk.output_ports()}
    for k in range(len(y)):
        res = F(z, k, y[k], r[k], yd_rows[k])
        for p, v in zip(blk.output_ports(), res[:-1]):
            rec[p.name].append(np.array(v).ravel())
        z = res[-1]
    return blk, {n: np.array(v) for n, v in rec.items()}


def test_rls_recovers_noise_free_armax_parameters():
    rng = np.random.default_rng(3)
    N = 150
    r = rng.normal(size=N)
    y = simulate_armax(r, np.zeros(N), A_TRUE, B_TRUE, [1.0], 1)
    _, out = run_stp(dict(na=2, nb=1, nc=0, d0=1, d=1, p0=1e8), y, r, r[:, None])
    truth = theta_of(A_TRUE, B_TRUE, [1.0])
    np.testing.assert_allclose(out["theta"][-1], truth, atol=1e-6)
    assert np.max(np.abs(out["theta"][1] - truth)) > 1e-2  # it did have to learn


def test_rls_forgetting_tracks_a_parameter_change():
    rng = np.random.default_rng(4)
    N = 1200
    r = rng.normal(size=N)
    a2 = np.array([1.0, -0.2, 0.1])
    y = np.concatenate([simulate_armax(r, np.zeros(N), A_TRUE, B_TRUE, [1.0], 1)[:600],
                        np.zeros(N - 600)])
    # second half: new A, continue the difference equation from the first half's data
    for k in range(600, N):
        y[k] = -a2[1] * y[k - 1] - a2[2] * y[k - 2] + B_TRUE[0] * r[k - 1] + B_TRUE[1] * r[k - 2]
    _, lam = run_stp(dict(na=2, nb=1, d0=1, d=1, p0=1e4, forgetting=0.95), y, r, r[:, None])
    _, nolam = run_stp(dict(na=2, nb=1, d0=1, d=1, p0=1e4), y, r, r[:, None])
    new = theta_of(a2, B_TRUE, [1.0])
    assert np.max(np.abs(lam["theta"][-1] - new)) < 1e-6
    assert np.max(np.abs(nolam["theta"][-1] - new)) > 1e-2   # without forgetting it lags


def test_extended_least_squares_estimates_coloured_noise_model():
    rng = np.random.default_rng(5)
    N = 2500
    r = rng.normal(size=N)
    xi = 0.3 * rng.normal(size=N)
    y = simulate_armax(r, xi, A_TRUE, B_TRUE, C_TRUE, 1)
    _, out = run_stp(dict(na=2, nb=1, nc=1, d0=1, d=1, p0=1e3), y, r, r[:, None])
    np.testing.assert_allclose(out["theta"][-1], theta_of(A_TRUE, B_TRUE, C_TRUE), atol=0.06)


def diophantine(a, c, d):
    """C = E0 A + z^-d G: E0 (degree d-1) and G."""
    n = max(len(a), len(c)) + d
    cc = np.zeros(n)
    cc[:len(c)] = c
    e0 = np.zeros(d)
    rem = cc.copy()
    for i in range(d):
        e0[i] = rem[i]
        rem[i:i + len(a)] -= e0[i] * a
    g = rem[d:]
    return e0, np.trim_zeros(g, "b") if np.any(g) else np.zeros(1)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_d_step_prediction_equals_optimal_predictor_with_exact_parameters(d):
    """Eq. 3.12/3.13: with the true theta the block's y^(k+d|k) is the minimum-variance predictor."""
    rng = np.random.default_rng(10 + d)
    N, d0 = 120, 1
    r = rng.normal(size=N + d)
    xi = rng.normal(size=N + d)
    y = simulate_armax(r, xi, A_TRUE, B_TRUE, C_TRUE, d0)
    nyd = d - d0 + 1
    yd_rows = np.array([r[k:k + nyd] for k in range(N)])
    params = dict(na=2, nb=1, nc=1, d0=d0, d=d, p0=0.0, theta0=list(theta_of(A_TRUE, B_TRUE, C_TRUE)),
                  future_reference="preview")
    _, out = run_stp(params, y[:N], r[:N], yd_rows)
    yhat = out["y_hat"].ravel()
    e0, g = diophantine(A_TRUE, C_TRUE, d)
    # C yhat(k+d|k) = G y(k) + B E0 r(k + d - d0)
    rhs = lfilter(g, [1.0], y[:N]) + lfilter(np.convolve(B_TRUE, e0), [1.0], r[d - d0:d - d0 + N])
    ref = lfilter([1.0], C_TRUE, rhs)
    # filtering the shifted sequences from rest is exact only once the C-filter transient
    # (pole -0.4) has died out
    np.testing.assert_allclose(yhat[40:], ref[40:], atol=1e-9)
    # ... and equals y(k+d) - E0 xi(k+d) (Eq. 3.13: the error is E0 xi).
    np.testing.assert_allclose(yhat, y[d:N + d] - lfilter(e0, [1.0], xi)[d:N + d], atol=1e-9)
    ep = out["e_p"].ravel()
    np.testing.assert_allclose(ep[d:], lfilter(e0, [1.0], xi)[d:N], atol=1e-9)
    assert np.all(ep[:d] == 0)


@pytest.mark.parametrize("d", [1, 3])
def test_hold_prediction_and_gain_match_forward_simulation(d):
    """'hold': y_r(k+j) = y_d(k); gain = response of y^(k+d|k) to a held correction c."""
    rng = np.random.default_rng(20 + d)
    N, d0 = 60, 1
    a, b, c = A_TRUE, B_TRUE, C_TRUE
    r = rng.normal(size=N)
    xi = rng.normal(size=N)
    y = simulate_armax(r, xi, a, b, c, d0)
    ydk = rng.normal(size=N)
    params = dict(na=2, nb=1, nc=1, d0=d0, d=d, p0=0.0, theta0=list(theta_of(a, b, c)))
    _, out = run_stp(params, y, r, ydk[:, None])

    def forward(k, corr):
        # simulate the model from the actual past with future noise 0 and y_r = y_d(k) + corr
        yy = {t: y[t] for t in range(max(0, k - 5), k + 1)}
        rr = {t: r[t] for t in range(max(0, k - 5), k)}
        for j in range(0, d + 1):
            rr[k + j] = ydk[k] + corr
        xx = {t: xi[t] for t in range(max(0, k - 5), k + 1)}
        get = lambda dct, t: dct.get(t, 0.0) if t >= 0 else 0.0
        for j in range(1, d + 1):
            t = k + j
            yy[t] = (-a[1] * get(yy, t - 1) - a[2] * get(yy, t - 2) + b[0] * get(rr, t - d0)
                     + b[1] * get(rr, t - d0 - 1) + c[1] * (get(xx, t - 1) if t - 1 <= k else 0.0))
        return yy[k + d]

    for k in range(5, N):
        assert out["y_hat"][k, 0] == pytest.approx(forward(k, 0.0), abs=1e-9)
        assert out["gain"][k, 0] == pytest.approx(forward(k, 1.0) - forward(k, 0.0), abs=1e-9)


def test_preview_gain_is_the_impulse_response_coefficient():
    d, d0 = 3, 1
    y = np.zeros(5)
    params = dict(na=2, nb=1, d0=d0, d=d, p0=0.0, theta0=list(theta_of(A_TRUE, B_TRUE, [1.0])),
                  future_reference="preview")
    _, out = run_stp(params, y, y, np.zeros((5, d - d0 + 1)))
    imp = lfilter(np.concatenate([np.zeros(d0), B_TRUE]), A_TRUE, np.eye(1, 10, 0).ravel())
    assert out["gain"][0, 0] == pytest.approx(imp[d])


def test_stp_reference_input_has_no_feedthrough():
    blk = REGISTRY["self_tuning_predictor"].from_params("stp", dict(d=2), 1.0)
    z = ca.SX.sym("z", blk.n_dstate)
    u = {p.name: ca.SX.sym(p.name, p.size) for p in blk.input_ports()}
    out = blk.outputs(Context(0, 0, ca.SX(0, 1), z, u, ca.SX(0, 1), 1.0))
    for v in out.values():
        assert not ca.depends_on(v, u["y_r"])
    assert ca.depends_on(out["y_hat"], u["y"])


def test_stp_parameter_errors():
    cls = REGISTRY["self_tuning_predictor"]
    with pytest.raises(ParameterError, match="'d'"):
        cls.from_params("p", dict(d0=2, d=1))
    with pytest.raises(ParameterError, match="'forgetting'"):
        cls.from_params("p", dict(forgetting=1.5))
    with pytest.raises(ParameterError, match="'theta0'"):
        cls.from_params("p", dict(theta0=[1.0, 2.0]))


# ---------------------------------------------------------------------------------------
# neural predictor on the seed's Eq. 4.48


def eq_4_48_data(N, Ts=0.01):
    """x1' = x2 + u1, x2' = -5 x1 - 3 x2 + u2, y = 22 x + 10; u = 10 sin(2 pi 10 t), held over Ts."""
    A = np.array([[0.0, 1.0], [-5.0, -3.0]])
    M = sla.expm(np.block([[A, np.eye(2)], [np.zeros((2, 4))]]) * Ts)
    Ad, Bd = M[:2, :2], M[:2, 2:]
    t = np.arange(N) * Ts
    U = 10.0 * np.stack([np.sin(2 * np.pi * 10 * t)] * 2, axis=1)
    X = np.zeros((N, 2))
    x = np.zeros(2)
    for k in range(N):
        X[k] = x
        x = Ad @ x + Bd @ U[k]
    return t, U, 22.0 * X + 10.0


def nn_params(Y, **kw):
    p = dict(u_size=2, y_size=2, u_min=-10.0, u_max=10.0, y_min=list(Y.min(0)), y_max=list(Y.max(0)),
             eta=0.5, eta1=0.5, eta_theta=0.5, eta1_theta=0.5, seed=0)
    p.update(kw)
    return p


def run_nn(params, t, U, Y):
    blk = REGISTRY["nn_predictor"].from_params("nn", params, 0.01)
    F = compile_block(blk, 0.01)
    z = ca.DM(blk.initial_dstate())
    E = np.zeros((len(t), blk.D * blk.ny))
    Z = []
    for k in range(len(t)):
        yhat, e, z = F(z, t[k], U[k], Y[k])
        E[k] = np.array(e).ravel()
        Z.append(z)
    return blk, E, Z


def relative_rms(E, Y, w0, w1):
    """Relative RMS prediction error (Eq. 4.16) in % for each horizon (rows) and output (cols)."""
    span = Y.max(0) - Y.min(0)
    D = E.shape[1] // 2
    return np.array([np.sqrt(np.mean((E[w0:w1, 2 * d:2 * d + 2] / span) ** 2, axis=0)) * 100 for d in range(D)])


@pytest.fixture(scope="module")
def eq448():
    return eq_4_48_data(4000)


def test_nn_predictor_stored_gradient_learns_eq_4_48(eq448):
    """Table 4.1 setting: 10 input nodes, 5 hidden, 5 outputs; window 3500-4000."""
    t, U, Y = eq448
    _, E_stored, _ = run_nn(nn_params(Y, gradient="stored"), t, U, Y)
    _, E_literal, _ = run_nn(nn_params(Y, gradient="literal"), t, U, Y)
    stored = relative_rms(E_stored, Y, 3500, 4000)
    literal = relative_rms(E_literal, Y, 3500, 4000)
    first = relative_rms(E_stored, Y, 0, 500)
    print("\nEq. 4.48 relative RMS prediction error % (rows d = 1..5, cols y1 y2), samples 3500-4000")
    print("stored:\n", np.round(stored, 2), "\nliteral:\n", np.round(literal, 2))
    print("stored, samples 0-500:\n", np.round(first, 2))
    assert stored.max() < 5.0            # the seed's claim: below 5 % after 4000 samples
    assert stored.max() < first.max()    # it learned
    assert literal.mean() > 3 * stored.mean()   # Eq. 4.8-4.11 read literally do not


def test_nn_predictor_first_update_is_gradient_of_a_posteriori_cost(eq448):
    """The first learning step (d = 1, weights unchanged since the stored pass) is -eta grad E (Eq. 4.5)."""
    t, U, Y = eq448
    params = nn_params(Y, horizon=2, gradient="stored", eta=0.2, eta1=0.2, eta_theta=0.2, eta1_theta=0.2)
    blk, _, Z = run_nn(params, t[:8], U[:8], Y[:8])
    L = max(blk.u_taps + blk.y_taps)      # first valid d = 1 error at k = L + 1
    net = blk.net
    nw = net.n_weights
    w0 = np.array(Z[0][:nw]).ravel()
    # Z[k] is the state after the update at sample k
    assert np.array_equal(np.array(Z[L][:nw]).ravel(), w0)      # no learning before
    w_after = np.array(Z[L + 1][:nw]).ravel()
    # network input at k = L (prediction Y^(L+1|L)), built independently from the data
    ys = (Y - Y.min(0)) / (Y.max(0) - Y.min(0))
    us = (U + 10.0) / 20.0
    x = np.concatenate([us[L - j] for j in blk.u_taps] + [ys[L - i] for i in blk.y_taps])
    w = ca.SX.sym("w", nw)
    _, o = net.forward(w, x)
    err = ys[L + 1] - o[0:2]
    grad = np.array(ca.Function("g", [w], [ca.gradient(0.5 * ca.dot(err, err), w)])(w0)).ravel()
    np.testing.assert_allclose(w_after - w0, -0.2 * grad, rtol=1e-9, atol=1e-13)
    assert np.max(np.abs(w_after - w0)) > 0


def test_training_operation_freezes_weights_after_switch(eq448):
    t, U, Y = eq448
    n = 120
    params = nn_params(Y, mode="training_operation", switch_time=float(t[60]))
    blk, E, Z = run_nn(params, t[:n], U[:n], Y[:n])
    nw = blk.net.n_weights
    W = np.array([np.array(z[:nw]).ravel() for z in Z])
    assert np.max(np.abs(W[58] - W[20])) > 0               # learning before the switch
    assert np.all(W[60:] == W[59])                          # frozen from the switch time on
    _, _, Zu = run_nn(nn_params(Y), t[:n], U[:n], Y[:n])
    assert np.max(np.abs(np.array(Zu[-1][:nw]).ravel() - W[-1])) > 0   # updating mode keeps going


def test_nn_predictor_seeded_initial_weights_and_errors_port():
    Y = np.array([[0.0, 0.0], [1.0, 1.0]])
    a = REGISTRY["nn_predictor"].from_params("a", nn_params(Y, seed=3), 0.01).initial_dstate()
    b = REGISTRY["nn_predictor"].from_params("b", nn_params(Y, seed=3), 0.01).initial_dstate()
    c = REGISTRY["nn_predictor"].from_params("c", nn_params(Y, seed=4), 0.01).initial_dstate()
    assert np.array_equal(a, b) and not np.array_equal(a, c)


@settings(max_examples=15, deadline=None)
@given(u_taps=st.lists(st.integers(0, 3), min_size=0, max_size=3, unique=True),
       y_taps=st.lists(st.integers(0, 3), min_size=1, max_size=3, unique=True),
       D=st.integers(1, 3), grad=st.sampled_from(["stored", "literal"]))
def test_nn_predictor_sizes_for_any_taps(u_taps, y_taps, D, grad):
    p = dict(u_size=1, y_size=2, u_taps=u_taps, y_taps=y_taps, horizon=D, hidden=2, u_min=0, u_max=1,
             y_min=0, y_max=1, gradient=grad)
    blk = REGISTRY["nn_predictor"].from_params("nn", p, 0.1)
    F = compile_block(blk, 0.1)
    z = ca.DM(blk.initial_dstate())
    for k in range(D + 5):
        yhat, e, z = F(z, 0.1 * k, 0.5, [0.2, 0.7])
    assert yhat.shape == (2 * D, 1) and e.shape == (2 * D, 1)
    assert np.all(np.isfinite(np.array(z)))
    assert z.shape[0] == blk.n_dstate


def test_nn_predictor_parameter_errors():
    cls = REGISTRY["nn_predictor"]
    base = dict(u_size=2, y_size=2, u_min=-1, u_max=1, y_min=0, y_max=1)
    with pytest.raises(ParameterError, match="'y_max'"):
        cls.from_params("p", {**base, "y_max": 0})
    with pytest.raises(ParameterError, match="'u_min'"):
        cls.from_params("p", {**base, "u_min": [0, 0, 0]})
    with pytest.raises(ParameterError, match="'u_taps'"):
        cls.from_params("p", {**base, "u_taps": [0, 1.5]})
    with pytest.raises(ParameterError, match="'y_taps'"):
        cls.from_params("p", {**base, "y_taps": [1, 1]})
    with pytest.raises(ParameterError, match="'switch_time'"):
        cls.from_params("p", {**base, "mode": "training_operation"})
    with pytest.raises(ParameterError, match="'coupling'"):
        cls.from_params("p", {**base, "u_size": 3, "coupling": "diagonal"})
    with pytest.raises(ParameterError, match="'gradient'"):
        cls.from_params("p", {**base, "gradient": "exact"})
