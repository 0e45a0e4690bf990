"""Tests of the NN controller block (seed Ch. 7.2-7.5).

References are written here independently of the block: a scalar-loop numpy network, CasADi
automatic differentiation of the squared output error through a known linear plant, and a
closed-loop simulation of the seed's once-through boiler (Eq. 7.21, 7.22).
"""
from __future__ import annotations

from collections import deque

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, HealthCheck
from hypothesis import strategies as st

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError

TYPE = "nn_controller"


def build(**raw):
    raw.setdefault("u_min", [-10.0])
    raw.setdefault("u_max", [10.0])
    return REGISTRY[TYPE].from_params("nn", raw, 8.0)


def functions(block):
    """(u, z_next) = f(z, yd, y) as one CasADi Function built from SX symbols."""
    z = ca.SX.sym("z", block.n_dstate)
    yd = ca.SX.sym("yd", block.m)
    y = ca.SX.sym("y", block.m)
    ctx = Context(t=0.0, k=0.0, x=ca.SX(0, 1), z=z, u={"yd": yd, "y": y}, w=ca.SX(0, 1), dt=block.sample_time)
    return ca.Function("nn", [z, yd, y], [block.outputs(ctx)["u"], block.update(ctx)])


def unpack_weights(z, N, N1, n):
    """The documented state layout: [vec(W), theta1, vec(W1), theta2], vec stacking columns."""
    z = np.asarray(z, dtype=float).ravel()
    i = 0
    W = z[i:i + N1 * N].reshape((N1, N), order="F"); i += N1 * N
    th1 = z[i:i + N1]; i += N1
    W1 = z[i:i + n * N1].reshape((n, N1), order="F"); i += n * N1
    th2 = z[i:i + n]
    return W, th1, W1, th2


class Reference:
    """The seed's steps A-E written as scalar loops (Ch. 7.4, §7.6 for the direction matrix)."""

    def __init__(self, direction, u_min, u_max, hidden=3, taps_yd=3, taps_y=0, taps_e=3, eta=0.003, eta1=0.003,
                 eta_theta=0.003, eta1_theta=0.003, variant="corrected", backprop_weights="updated",
                 update_every=1, train_delay=0, seed=0, init_spread=0.5, yd_range=((0.0, 1.0),),
                 y_range=((0.0, 1.0),), e_range=((0.0, 1.0),)):
        self.D = np.array(direction, float)
        self.m, self.n = self.D.shape
        self.lo = np.broadcast_to(np.array(u_min, float), (self.n,))
        self.hi = np.broadcast_to(np.array(u_max, float), (self.n,))
        self.taps = (("yd", taps_yd), ("y", taps_y), ("e", taps_e))
        self.rng_ = {k: np.broadcast_to(np.array(r, float), (self.m, 2)) for k, r in
                     (("yd", yd_range), ("y", y_range), ("e", e_range))}
        self.N = self.m * (taps_yd + taps_y + taps_e)
        self.N1 = hidden
        rng = np.random.default_rng(seed)
        a = init_spread
        self.W = rng.uniform(-a, a, (self.N1, self.N))
        self.th1 = rng.uniform(-a, a, self.N1)
        self.W1 = rng.uniform(-a, a, (self.n, self.N1))
        self.th2 = rng.uniform(-a, a, self.n)
        self.gC = eta if variant == "literal" else eta1
        self.eta, self.eta_th, self.eta1_th = eta, eta_theta, eta1_theta
        self.bp = backprop_weights
        self.every = update_every
        self.k = 0
        self.hist = {"yd": [], "y": []}
        self.delayed = deque([(np.zeros(self.N), np.zeros(self.N1), np.zeros(self.n))] * train_delay)

    def signal(self, key, lag):
        if key == "e":
            return self.signal("yd", lag) - self.signal("y", lag)
        h = self.hist[key]
        return h[-1 - lag] if lag < len(h) else np.zeros(self.m)

    def step(self, yd, y):
        self.hist["yd"].append(np.array(yd, float))
        self.hist["y"].append(np.array(y, float))
        x = []
        for key, taps in self.taps:
            for lag in range(taps):
                s = self.signal(key, lag)
                for c in range(self.m):
                    lo, hi = self.rng_[key][c]
                    x.append((s[c] - lo) / (hi - lo))
        x = np.array(x)
        X1 = np.array([1.0 / (1.0 + np.exp(-sum(self.W[j, i] * x[i] for i in range(self.N)) - self.th1[j]))
                       for j in range(self.N1)])
        X2 = np.array([1.0 / (1.0 + np.exp(-sum(self.W1[q, j] * X1[j] for j in range(self.N1)) - self.th2[q]))
                       for q in range(self.n)])
        u = X2 * (self.hi - self.lo) + self.lo
        self.delayed.append((x, X1, X2))
        xt, X1t, X2t = self.delayed.popleft()
        if self.k % self.every == 0:
            e = np.array(yd, float) - np.array(y, float)
            d1 = np.array([sum(e[l] * self.D[l, q] for l in range(self.m)) * X2t[q] * (1 - X2t[q])
                           for q in range(self.n)])
            W1_new = self.W1.copy()
            for q in range(self.n):
                for j in range(self.N1):
                    W1_new[q, j] += self.gC * d1[q] * X1t[j]
            W1b = W1_new if self.bp == "updated" else self.W1
            dh = np.array([sum(d1[q] * W1b[q, j] for q in range(self.n)) * X1t[j] * (1 - X1t[j])
                           for j in range(self.N1)])
            for j in range(self.N1):
                for i in range(self.N):
                    self.W[j, i] += self.eta * dh[j] * xt[i]
            self.W1 = W1_new
            self.th2 = self.th2 + self.eta1_th * d1
            self.th1 = self.th1 + self.eta_th * dh
        self.k += 1
        return u


CONFIGS = [
    dict(direction=[[-1.0]], u_min=[-10.0], u_max=[10.0], eta=0.05, eta1=0.2, eta_theta=0.03, eta1_theta=0.07),
    dict(direction=[[-1.0]], u_min=[-10.0], u_max=[10.0], eta=0.05, eta1=0.2, variant="literal", seed=3),
    dict(direction=[[1.0]], u_min=[-2.0], u_max=[5.0], backprop_weights="current", hidden=6, taps_y=2,
         taps_e=1, eta=0.3, eta1=0.4, yd_range=[[-5, 5]], y_range=[[-4, 6]], e_range=[[-10, 10]], seed=7),
    dict(direction=[[1.0, -1.0, 0.5], [1.0, 1.0, -2.0]], u_min=[-1.0, 0.0, -3.0], u_max=[1.0, 2.0, 5.0],
         hidden=4, taps_yd=2, taps_y=1, taps_e=2, eta=0.2, eta1=0.3, eta_theta=0.1, eta1_theta=0.25,
         update_every=3, train_delay=2, e_range=[[-3, 3], [-1, 2]], seed=11),
    dict(direction=[[-1.0]], u_min=[-10.0], u_max=[10.0], taps_yd=0, taps_e=4, train_delay=1, update_every=2,
         eta=0.1, eta1=0.1, init_spread=1.5, seed=5),
]


@pytest.mark.parametrize("cfg", CONFIGS)
def test_matches_scalar_loop_reference(cfg):
    block = build(**cfg)
    ref = Reference(**cfg)
    assert block.net.n_in == ref.N
    f = functions(block)
    z = block.initial_dstate()
    np.testing.assert_array_equal(unpack_weights(z, ref.N, ref.N1, ref.n)[0], ref.W)
    rng = np.random.default_rng(42)
    for _ in range(9):
        yd = rng.uniform(-3, 3, block.m)
        y = rng.uniform(-3, 3, block.m)
        u, z_next = f(z, yd, y)
        u_ref = ref.step(yd, y)
        np.testing.assert_allclose(np.asarray(u).ravel(), u_ref, rtol=0, atol=1e-12)
        z = np.asarray(z_next).ravel()
        for got, want in zip(unpack_weights(z, ref.N, ref.N1, ref.n), (ref.W, ref.th1, ref.W1, ref.th2)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_block_evaluates_on_numbers_as_on_symbols():
    block = build(**CONFIGS[3])
    f = functions(block)
    z = ca.DM(block.initial_dstate())
    ctx = Context(t=0.0, k=0.0, x=ca.DM(0, 1), z=z, u={"yd": ca.DM([0.3, -0.2]), "y": ca.DM([0.1, 0.4])},
                  w=ca.DM(0, 1), dt=8.0)
    u_sym, z_sym = f(z, ctx.u["yd"], ctx.u["y"])
    np.testing.assert_allclose(np.asarray(block.outputs(ctx)["u"]), np.asarray(u_sym), atol=1e-15)
    np.testing.assert_allclose(np.asarray(block.update(ctx)), np.asarray(z_sym), atol=1e-15)
    assert len(block.state_names()) == block.n_dstate == z.numel()


def test_step_c_gain_literal_versus_corrected():
    """Printed §7.4 step C uses eta^y; Eq. 7.17 uses eta_1^y. With eta1 = 0 only 'literal' moves W1."""
    for variant, moves in (("literal", True), ("corrected", False)):
        block = build(direction=[[-1.0]], eta=0.1, eta1=0.0, variant=variant)
        z0 = block.initial_dstate()
        _, z1 = functions(block)(z0, 2.0, -1.0)
        W1_0 = unpack_weights(z0, 6, 3, 1)[2]
        W1_1 = unpack_weights(np.asarray(z1), 6, 3, 1)[2]
        assert (not np.allclose(W1_0, W1_1)) is moves


def test_update_every_holds_weights_between_updates():
    block = build(direction=[[-1.0]], eta=0.1, eta1=0.1, update_every=4)
    f = functions(block)
    z = block.initial_dstate()
    size = block.net.size
    changed = []
    for k in range(9):
        _, z_next = f(z, 1.0 + k, -1.0)
        z_next = np.asarray(z_next).ravel()
        changed.append(not np.array_equal(z_next[:size], z[:size]))
        z = z_next
    assert changed == [k % 4 == 0 for k in range(9)]


def _ad_network(net_x, N, N1, n, lo, hi):
    """Symbolic u(v) of a three-layer sigmoid network for a fixed input, v = [vec W, th1, vec W1, th2]."""
    v = ca.SX.sym("v", N1 * N + N1 + n * N1 + n)
    W = ca.reshape(v[:N1 * N], N1, N)
    th1 = v[N1 * N:N1 * N + N1]
    o = N1 * N + N1
    W1 = ca.reshape(v[o:o + n * N1], n, N1)
    th2 = v[o + n * N1:]
    X1 = 1 / (1 + ca.exp(-ca.mtimes(W, ca.DM(net_x)) - th1))
    X2 = 1 / (1 + ca.exp(-ca.mtimes(W1, X1) - th2))
    return v, X2 * ca.DM(hi - lo) + ca.DM(lo)


def _gain_groups(block):
    """The block's gain for each element of the parameter vector (layout W, theta1, W1, theta2)."""
    p, net = block.p, block.net
    return np.concatenate([np.full(net.n_hidden * net.n_in, p["eta"]), np.full(net.n_hidden, p["eta_theta"]),
                           np.full(net.n_out * net.n_hidden, p["eta1"]), np.full(net.n_out, p["eta1_theta"])])


def _network_input(block, yd_seq, y_seq):
    """x(k) from the sequences up to k (Ch. 7.5 taps, Eq. 4.12 scaling), zeros before t = 0."""
    def sig(key, lag):
        seq = {"yd": yd_seq, "y": y_seq}
        if key == "e":
            return sig("yd", lag) - sig("y", lag)
        return seq[key][-1 - lag] if lag < len(seq[key]) else np.zeros(block.m)
    x = []
    for key in ("yd", "y", "e"):
        r = block.ranges[key]
        for lag in range(block.taps[key]):
            x.extend((sig(key, lag) - r[:, 0]) / (r[:, 1] - r[:, 0]))
    return np.array(x)


PLANTS = [  # direction D, actuator range
    ([[-1.0]], [-10.0], [10.0]),
    ([[1.0]], [-2.0], [5.0]),
    ([[1.0, -1.0], [1.0, 1.0]], [-1.0, 0.0], [1.0, 4.0]),
    ([[-1.0, 1.0, 1.0], [1.0, 1.0, -1.0]], [0.0, -2.0, -3.0], [1.0, 2.0, 1.0]),
]


@pytest.mark.parametrize("backprop", ["current", "updated"])
@pytest.mark.parametrize("D,u_min,u_max", PLANTS)
@pytest.mark.parametrize("delay", [0, 3])
def test_update_follows_minus_gradient_through_known_linear_plant(D, u_min, u_max, backprop, delay):
    """Theorem 7.2 / §7.6: the update descends E = |yd - y|^2 / 2 for y = G u(k - d) + c, sign(G) = D.

    G = c D diag(1/span) makes dE/dX2 = -c D^T e exactly, so with backprop 'current' the update
    equals -gain/c times the AD gradient; with 'updated' (as the seed prints) its signs agree.
    With delay d the update pairs e(k) with the activations of k - d (train_delay = d);
    the activations are recorded by the same network with its weights frozen (zero gains).
    """
    D = np.array(D)
    lo, hi = np.array(u_min), np.array(u_max)
    cgain = 0.37
    G = cgain * D @ np.diag(1.0 / (hi - lo))
    common = dict(direction=D.tolist(), u_min=u_min, u_max=u_max, hidden=4, taps_y=1, train_delay=delay,
                  seed=19, init_spread=1.0, backprop_weights=backprop, e_range=[[-2, 2]])
    gains = dict(eta=1e-3, eta1=2e-3, eta_theta=3e-3, eta1_theta=4e-3)
    frozen = build(**common, eta=0.0, eta1=0.0, eta_theta=0.0, eta1_theta=0.0)
    learner = build(**common, **gains)
    f_frozen, f_learn = functions(frozen), functions(learner)
    rng = np.random.default_rng(5)
    m, n, net = frozen.m, frozen.n, frozen.net
    yd_seq, y_seq = [], []
    z = frozen.initial_dstate()
    for k in range(delay + 4):
        yd_seq.append(rng.uniform(-1, 1, m))
        y_seq.append(rng.uniform(-1, 1, m))
        if k < delay + 3:
            z = np.asarray(f_frozen(z, yd_seq[-1], y_seq[-1])[1]).ravel()
    k = len(yd_seq) - 1
    x_then = _network_input(frozen, yd_seq[:k - delay + 1], y_seq[:k - delay + 1])
    v, u_of_v = _ad_network(x_then, net.n_in, net.n_hidden, n, lo, hi)
    v0 = z[:net.size]
    u0 = np.asarray(ca.Function("u", [v], [u_of_v])(v0)).ravel()
    c = y_seq[k] - G @ u0                      # the plant's other terms, so that y(k) is what was measured
    E = 0.5 * ca.sumsqr(ca.DM(yd_seq[k]) - (ca.mtimes(ca.DM(G), u_of_v) + ca.DM(c)))
    grad = np.asarray(ca.Function("g", [v], [ca.gradient(E, v)])(v0)).ravel()
    step = np.asarray(f_learn(z, yd_seq[k], y_seq[k])[1]).ravel()[:net.size] - v0
    assert np.abs(grad).max() > 1e-6
    if backprop == "current":
        np.testing.assert_allclose(step, -_gain_groups(learner) / cgain * grad, rtol=1e-9, atol=1e-15)
    else:
        big = np.abs(grad) > 1e-9 * np.abs(grad).max()
        assert np.all(np.sign(step[big]) == -np.sign(grad[big]))
    assert step @ grad < 0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    hidden=st.integers(1, 5),
    spread=st.floats(0.0, 5.0),
    lo=st.floats(-50.0, 50.0),
    span=st.floats(0.1, 100.0),
    D=st.sampled_from([-1.0, 1.0]),
    signals=st.lists(st.tuples(st.floats(-100, 100), st.floats(-100, 100)), min_size=1, max_size=6),
)
def test_output_stays_in_actuator_range(seed, hidden, spread, lo, span, D, signals):
    """u = X21 (U_max - U_min) + U_min lies in (U_min, U_max) (§7.4 scaling formula).

    Strictly inside while |O21 + theta21| < 30 (guaranteed here: |W1|, |theta2| <= 5, hidden <= 5,
    no learning); inside the closed range for any weights (sigmoid rounding to 0 or 1)."""
    hi = lo + span
    frozen = build(direction=[[D]], u_min=[lo], u_max=[hi], hidden=hidden, seed=seed, init_spread=spread,
                   eta=0.0, eta1=0.0, eta_theta=0.0, eta1_theta=0.0)
    learner = build(direction=[[D]], u_min=[lo], u_max=[hi], hidden=hidden, seed=seed, init_spread=spread,
                    eta=5.0, eta1=5.0, eta_theta=5.0, eta1_theta=5.0)
    for block, strict in ((frozen, True), (learner, False)):
        f = functions(block)
        z = block.initial_dstate()
        for yd, y in signals:
            u, z = f(z, yd, y)
            u = float(u)
            assert np.all(np.isfinite(np.asarray(z)))
            if strict:
                assert lo < u < hi
            else:
                assert lo <= u <= hi


# ---- closed loop: the seed's once-through boiler (Eq. 7.21, 7.22) ---------------------------
A = (0.45181, 0.47546)          # A(z^-1) = 1 - 0.45181 z^-1 - 0.47546 z^-2
B = (-0.04560, -0.00404)        # B(z^-1) = -0.04560 z^-1 - 0.00404 z^-2
C = (-0.35740, -0.03392)
D0 = 18
K_SAMPLES, HALF_PERIOD, AMPLITUDE = 4000, 500, 4.0   # Ts = 8 s: half period 4000 s


def actuator(u, dead_zone, u_min=-10.0, u_max=10.0):
    """Eq. 7.22 as printed: zero inside the dead zone, the command itself outside, then saturation."""
    if abs(u) < dead_zone:
        return 0.0
    return min(max(u, u_min), u_max)


def boiler_loop(controller, dead_zone=5.0, R=0.0, noise_seed=1):
    """A y(k) = B u_a(k - d0) + C xi(k); returns (yd, y, u)."""
    rng = np.random.default_rng(noise_seed)
    xi = rng.normal(0.0, np.sqrt(R), K_SAMPLES) if R > 0 else np.zeros(K_SAMPLES)
    yd = np.where((np.arange(K_SAMPLES) // HALF_PERIOD) % 2 == 0, AMPLITUDE, -AMPLITUDE)
    y, u, ua = np.zeros(K_SAMPLES), np.zeros(K_SAMPLES), np.zeros(K_SAMPLES)
    past = lambda s, j: s[j] if j >= 0 else 0.0  # noqa: E731
    for k in range(K_SAMPLES):
        y[k] = (A[0] * past(y, k - 1) + A[1] * past(y, k - 2)
                + B[0] * past(ua, k - D0 - 1) + B[1] * past(ua, k - D0 - 2)
                + xi[k] + C[0] * past(xi, k - 1) + C[1] * past(xi, k - 2))
        u[k] = controller(yd[k], y[k])
        ua[k] = actuator(u[k], dead_zone)
    return yd, y, u


def nn_controller(**raw):
    block = build(**raw)
    f = functions(block)
    state = {"z": ca.DM(block.initial_dstate())}

    def step(yd, y):
        u, state["z"] = f(state["z"], yd, y)
        return float(u)
    return step


def pi_controller(kp=2.2, ki=0.3):
    """The seed's PI as printed (§7.5), position form: u(k) = -Kp e(k) - KI sum_{i=0..k} e(i)."""
    acc = {"s": 0.0}

    def step(yd, y):
        e = yd - y
        acc["s"] += e
        return -kp * e - ki * acc["s"]
    return step


def rmse(yd, y, start=0):
    return float(np.sqrt(np.mean((yd[start:] - y[start:]) ** 2)))


@pytest.fixture(scope="module")
def boiler_runs():
    runs = {
        "nn": boiler_loop(nn_controller(direction=[[-1.0]])),
        "nn_minus_D": boiler_loop(nn_controller(direction=[[1.0]])),
        "pi": boiler_loop(pi_controller()),
    }
    return runs


def test_boiler_nn_controller_tracks_and_beats_pi(boiler_runs):
    yd, y, u = boiler_runs["nn"]
    late = K_SAMPLES // 2
    ref_rms = float(np.sqrt(np.mean(yd ** 2)))
    nn_late = rmse(yd, y, late)
    pi_late = rmse(*boiler_runs["pi"][:2], late)
    assert nn_late < 0.6 * ref_rms
    assert nn_late < 0.8 * pi_late
    assert np.all((u > -10.0) & (u < 10.0))
    # after each setpoint change the output settles on the setpoint (within 5 % of the step)
    for start in range(late, K_SAMPLES, HALF_PERIOD):
        tail = slice(start + HALF_PERIOD - 100, start + HALF_PERIOD)
        assert np.max(np.abs(yd[tail] - y[tail])) < 0.05 * 2 * AMPLITUDE


def test_boiler_minus_direction_diverges(boiler_runs):
    """The seed's -D(G) run: training pushes the command to one actuator limit, where the sigmoid
    saturates and the network stops responding to the setpoint; the error exceeds the setpoint."""
    yd, y, u = boiler_runs["nn_minus_D"]
    late = K_SAMPLES // 2
    assert rmse(yd, y, late) > 1.5 * float(np.sqrt(np.mean(yd ** 2)))
    assert rmse(yd, y, late) > 2.0 * rmse(*boiler_runs["nn"][:2], late)
    assert np.all(np.abs(u[late:]) > 9.0)                        # pinned near a rail (X21 -> 0 or 1)
    assert np.ptp(u[late:]) < 1.0                                # whatever the setpoint does


# ---- parameter validation -------------------------------------------------------------------
@pytest.mark.parametrize("raw,param", [
    (dict(u_min=[1.0], u_max=[1.0]), "u_max"),
    (dict(u_min=[0.0, 1.0, 2.0], u_max=[5.0]), "u_min"),
    (dict(direction=[[1.0, 0.0]]), "direction"),
    (dict(taps_yd=0, taps_e=0), "taps_e"),
    (dict(e_range=[[1.0, -1.0]]), "e_range"),
    (dict(yd_range=[[0, 1], [0, 2]]), "yd_range"),
    (dict(variant="printed"), "variant"),
    (dict(update_every=0), "update_every"),
    (dict(hidden=0), "hidden"),
    (dict(eta=-0.1), "eta"),
])
def test_bad_parameters_name_the_parameter(raw, param):
    with pytest.raises(ParameterError) as info:
        build(**raw)
    assert info.value.param == param
    assert param in str(info.value)


def test_ports_and_sizes_follow_direction_matrix():
    block = build(direction=[[1, -1, 1], [1, 1, 1]], u_min=[-1.0], u_max=[1.0], taps_y=2, hidden=5,
                  train_delay=2, update_every=2)
    assert [(p.name, p.size) for p in block.input_ports()] == [("yd", 2), ("y", 2)]
    assert [(p.name, p.size) for p in block.output_ports()] == [("u", 3)]
    assert block.net.n_in == 2 * (3 + 2 + 3)
    hist = 2 * 2 + 2 * 2                       # yd(k-1), yd(k-2) and y(k-1), y(k-2), m = 2 each
    assert block.n_dstate == block.net.size + hist + 1 + 2 * (block.net.n_in + 5 + 3)
    np.testing.assert_array_equal(block.initial_dstate(), build(**{**block.p}).initial_dstate())
