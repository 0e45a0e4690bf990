"""Discrete PID block: against hand-written loops, its exact transfer function, the seed's PI
(Ch. 7.5) and P (Ch. 3.5) loops with the ARMAX plant."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError


def make(type_name, raw, sample_time):
    return REGISTRY[type_name].from_params("blk", raw, sample_time)


def step_function(block, dt):
    """CasADi Function (z, inputs..., w) -> (outputs..., z_next) of a discrete block."""
    z = ca.SX.sym("z", block.n_dstate)
    u = {p.name: ca.SX.sym(p.name, p.size) for p in block.input_ports()}
    w = ca.SX.sym("w", block.n_noise)
    ctx = Context(t=ca.SX.sym("t"), k=ca.SX.sym("k"), x=ca.SX(0, 1), z=z, u=u, w=w, dt=dt)
    y = block.outputs(ctx)
    outs = [y[p.name] for p in block.output_ports()]
    return ca.Function("step", [z, *u.values(), w], [*outs, block.update(ctx)])


def run_pid(block, dt, **inputs):
    """Iterate the pid block over input sequences (arrays (n,) or (n, size)); return u (n, size)."""
    f = step_function(block, dt)
    names = [p.name for p in block.input_ports()]
    n = len(next(iter(inputs.values())))
    seqs = {k: np.asarray(v, float).reshape(n, -1) for k, v in inputs.items()}
    z = block.initial_dstate()
    out = np.zeros((n, block.m))
    for k in range(n):
        u, z = f(z, *(seqs[name][k] for name in names), np.zeros(0))
        out[k] = np.asarray(u).ravel()
        z = np.asarray(z).ravel()
    return out


def pid_reference(e, kp, ki, kd, ts, integrator="backward", N=None, u_min=-np.inf, u_max=np.inf, anti_windup=True):
    """The documented equations, one scalar channel, written as a plain loop."""
    integral, e_prev, d_prev = 0.0, 0.0, 0.0
    out = []
    for ek in e:
        d = kd * (ek - e_prev) / ts if N is None else (d_prev + kd * N * (ek - e_prev)) / (1 + N * ts)
        inc = ts * (ek + e_prev) / 2 if integrator == "trapezoidal" else ts * ek
        now = integral if integrator == "forward" else integral + inc
        v = kp * ek + ki * now + d
        if anti_windup and ((v > u_max and ki * inc > 0) or (v < u_min and ki * inc < 0)):
            nxt = integral
            if integrator != "forward":
                now = integral
        else:
            nxt = integral + inc
        out.append(min(max(kp * ek + ki * now + d, u_min), u_max))
        integral, e_prev, d_prev = nxt, ek, d
    return np.array(out)


RNG = np.random.default_rng(2)


@pytest.mark.parametrize("integrator", ["forward", "backward", "trapezoidal"])
@pytest.mark.parametrize("N", [None, 20.0])
def test_pid_matches_hand_loop(integrator, N):
    ts = 0.05
    r, y = RNG.normal(size=60), RNG.normal(size=60)
    raw = {"kp": 1.7, "ki": 3.1, "kd": 0.2, "integrator": integrator}
    if N is not None:
        raw["N"] = N
    u = run_pid(make("pid", raw, ts), ts, r=r, y=y)[:, 0]
    np.testing.assert_allclose(u, pid_reference(r - y, 1.7, 3.1, 0.2, ts, integrator, N), atol=1e-12)


def test_pid_ts_comes_from_sample_time():
    r = RNG.normal(size=20)
    y = np.zeros(20)
    for ts in (0.01, 8.0):
        u = run_pid(make("pid", {"kp": 0.5, "ki": 2.0, "kd": 0.1}, ts), ts, r=r, y=y)[:, 0]
        np.testing.assert_allclose(u, pid_reference(r, 0.5, 2.0, 0.1, ts), atol=1e-10)


def _poly_add(p, q):
    n = max(len(p), len(q))
    return np.pad(p, (0, n - len(p))) + np.pad(q, (0, n - len(q)))


@settings(max_examples=30, deadline=None)
@given(kp=st.floats(-5, 5), ki=st.floats(-5, 5), kd=st.floats(-1, 1), ts=st.floats(0.01, 2.0),
       integrator=st.sampled_from(["forward", "backward", "trapezoidal"]),
       N=st.one_of(st.none(), st.floats(0.5, 100.0)), seed=st.integers(0, 1000))
def test_pid_is_its_discrete_transfer_function(kp, ki, kd, ts, integrator, N, seed):
    """Without limits the controller is C(z^-1) = kp + ki I(z^-1) + kd D(z^-1), applied from rest."""
    q1 = np.array([1.0, -1.0])  # 1 - z^-1
    integ_num = {"forward": [0.0, ts], "backward": [ts], "trapezoidal": [ts / 2, ts / 2]}[integrator]
    if N is None:
        d_num, d_den = kd / ts * q1, np.array([1.0])
    else:
        d_num, d_den = kd * N * q1, np.array([1.0 + N * ts, -1.0])
    # C = [kp q1 d_den + ki integ d_den + d_num q1] / (q1 d_den)
    num = _poly_add(_poly_add(kp * np.convolve(q1, d_den), ki * np.convolve(integ_num, d_den)), np.convolve(d_num, q1))
    den = np.convolve(q1, d_den)
    e = np.random.default_rng(seed).normal(size=25)
    raw = {"kp": kp, "ki": ki, "kd": kd, "integrator": integrator, "error_input": True}
    if N is not None:
        raw["N"] = N
    u = run_pid(make("pid", raw, ts), ts, e=e)[:, 0]
    np.testing.assert_allclose(u, scipy.signal.lfilter(num, den, e), rtol=1e-9, atol=1e-9)


def test_seed_pi_literal_form():
    """Seed Ch. 7.5: u(k) = -Kp (y_d(k) - y(k)) - K_I sum_{i=0..k} (y_d(i) - y(i)), no Ts."""
    ts, kp, ki = 8.0, 2.2, 0.3
    yd, y = RNG.normal(size=40), RNG.normal(size=40)
    blk = make("pid", {"kp": kp, "ki": ki, "sign": -1, "integrator": "backward", "gain_form": "sample"}, ts)
    u = run_pid(blk, ts, r=yd, y=y)[:, 0]
    np.testing.assert_allclose(u, -kp * (yd - y) - ki * np.cumsum(yd - y), atol=1e-12)


def test_gain_form_sample_derivative_is_plain_difference():
    ts = 0.5
    e = RNG.normal(size=15)
    blk = make("pid", {"kp": 0.0, "kd": 1.5, "gain_form": "sample", "error_input": True}, ts)
    u = run_pid(blk, ts, e=e)[:, 0]
    np.testing.assert_allclose(u, 1.5 * np.diff(e, prepend=0.0), atol=1e-12)


@pytest.mark.parametrize("integrator", ["forward", "backward", "trapezoidal"])
@pytest.mark.parametrize("anti_windup", [True, False])
def test_pid_limits_match_hand_loop(integrator, anti_windup):
    ts = 0.1
    e = np.concatenate([np.full(30, 2.0), np.full(30, -1.0), RNG.normal(size=30) * 3])
    raw = {"kp": 1.0, "ki": 4.0, "kd": 0.05, "integrator": integrator, "u_min": -1.5, "u_max": 2.5,
           "anti_windup": anti_windup, "error_input": True}
    u = run_pid(make("pid", raw, ts), ts, e=e)[:, 0]
    ref = pid_reference(e, 1.0, 4.0, 0.05, ts, integrator, None, -1.5, 2.5, anti_windup)
    np.testing.assert_allclose(u, ref, atol=1e-12)
    assert u.max() <= 2.5 and u.min() >= -1.5


def test_anti_windup_leaves_saturation_at_once():
    ts = 0.1
    e = np.concatenate([np.full(100, 1.0), np.full(10, -0.5)])
    base = {"kp": 1.0, "ki": 1.0, "u_max": 2.0, "u_min": -2.0, "error_input": True}
    with_aw = run_pid(make("pid", {**base, "anti_windup": True}, ts), ts, e=e)[:, 0]
    without = run_pid(make("pid", {**base, "anti_windup": False}, ts), ts, e=e)[:, 0]
    assert with_aw[100] < 2.0            # the integral stopped near the limit
    assert np.all(without[100:] == 2.0)  # the wound-up integral (~10) keeps it saturated


def test_pid_vector_channels_and_sign():
    ts = 0.02
    r, y = RNG.normal(size=(30, 2)), RNG.normal(size=(30, 2))
    blk = make("pid", {"kp": [1.0, 2.0], "ki": [0.5, 0.0], "kd": 0.1, "sign": -1, "size": 2}, ts)
    assert [p.name for p in blk.input_ports()] == ["r", "y"] and blk.output_ports()[0].size == 2
    u = run_pid(blk, ts, r=r, y=y)
    for ch, (kp, ki) in enumerate([(1.0, 0.5), (2.0, 0.0)]):
        np.testing.assert_allclose(u[:, ch], pid_reference(y[:, ch] - r[:, ch], kp, ki, 0.1, ts), atol=1e-12)


def test_forward_integrator_has_no_integral_at_first_sample():
    blk = make("pid", {"kp": 0.0, "ki": 1.0, "integrator": "forward", "error_input": True}, 0.5)
    u = run_pid(blk, 0.5, e=np.ones(4))[:, 0]
    np.testing.assert_allclose(u, [0.0, 0.5, 1.0, 1.5])


@pytest.mark.parametrize("raw,param", [
    ({"kp": [1.0, 2.0, 3.0], "size": 2}, "kp"),
    ({"kp": 1.0, "ki": [1.0, 2.0]}, "ki"),
    ({"kp": 1.0, "N": -3.0}, "N"),
    ({"kp": 1.0, "u_min": 2.0, "u_max": 1.0}, "u_min"),
    ({"kp": 1.0, "sign": 2}, "sign"),
    ({"kp": 1.0, "integrator": "euler"}, "integrator"),
    ({"ki": 1.0}, "kp"),
])
def test_pid_parameter_errors(raw, param):
    with pytest.raises(ParameterError) as exc:
        make("pid", raw, 0.1)
    assert exc.value.param == param


# -- the seed's loops with the ARMAX plant --------------------------------------------------
A_POLY = [1.0, -0.45181, -0.47546]  # seed §3.5 linear plant = Eq. 7.21's A and B
B_POLY = [-0.04560, -0.00404]


def closed_loop_spectral_radius(plant, ctrl, ts):
    """Spectral radius of the loop plant.y -> ctrl.y, ctrl.u -> plant.u (reference r = 0)."""
    zp, zc = ca.SX.sym("zp", plant.n_dstate), ca.SX.sym("zc", ctrl.n_dstate)
    dummy, r = ca.SX.sym("dummy"), ca.SX.zeros(1, 1)
    w = ca.SX.zeros(1, 1)
    pctx = Context(t=0, k=0, x=ca.SX(0, 1), z=zp, u={"u": dummy}, w=w, dt=ts)
    y = plant.outputs(pctx)["y"]
    assert not ca.depends_on(y, dummy)
    cctx = Context(t=0, k=0, x=ca.SX(0, 1), z=zc, u={"r": r, "y": y}, w=ca.SX(0, 1), dt=ts)
    u = ctrl.outputs(cctx)["u"]
    pctx.u["u"] = u
    Z = ca.vertcat(zp, zc)
    Znext = ca.vertcat(plant.update(pctx), ctrl.update(cctx))
    J = np.asarray(ca.Function("J", [Z], [ca.jacobian(Znext, Z)])(np.zeros(Z.numel())))
    return np.linalg.eigvals(J)


def test_seed_ch3_p_loop_sign_and_pole():
    """u = Kp (y - y_r), Kp = 20.9 (sign = -1) is stable; char. poly A - Kp B (in z^-1)."""
    ts = 1.0
    plant = make("armax", {"a": A_POLY, "b": B_POLY}, ts)
    ref = np.roots(_poly_add(A_POLY, -20.9 * np.concatenate([[0.0], B_POLY])))
    for sign, stable in ((-1, True), (1, False)):
        ctrl = make("pid", {"kp": 20.9, "sign": sign}, ts)
        eig = closed_loop_spectral_radius(plant, ctrl, ts)
        poles = np.roots(_poly_add(A_POLY, sign * 20.9 * np.concatenate([[0.0], B_POLY])))
        for p in poles:
            assert np.min(np.abs(eig - p)) < 1e-8
        assert (max(abs(poles)) < 1) == stable
    assert np.min(np.abs(ref - (-0.924))) < 1e-3  # the closed loop's oscillatory pole near -0.924


def test_seed_ch75_pi_loop_spectral_radius():
    """Boiler (Eq. 7.21, d0 = 18, Ts = 8 s) with the seed's PI, linear part only (no dead zone).

    Char. poly in z^-1: A (1 - z^-1) - z^-(d0) B (Kp (1 - z^-1) + K_I') with K_I' the integral
    gain per sample: 0.3 when K_I multiplies the plain sum (the seed's printed form), 0.3 * Ts
    when K_I is read as a gain in 1/s.
    """
    ts, kp, ki, d0 = 8.0, 2.2, 0.3, 18
    plant = make("armax", {"a": A_POLY, "b": B_POLY, "c": [1.0, -0.35740, -0.03392], "delay": d0}, ts)
    radii = {}
    for form, ki_per_sample in (("sample", ki), ("time", ki * ts)):
        ctrl = make("pid", {"kp": kp, "ki": ki, "sign": -1, "gain_form": form}, ts)
        rho = max(abs(closed_loop_spectral_radius(plant, ctrl, ts)))
        charpoly = _poly_add(np.convolve(A_POLY, [1.0, -1.0]),
                             -np.convolve(np.concatenate([np.zeros(d0 + 1), B_POLY]), [kp + ki_per_sample, -kp]))
        assert rho == pytest.approx(max(abs(np.roots(charpoly))), rel=1e-6)
        radii[form] = rho
    # the printed form gives a spectral radius of about 1.02 (unstable); the 1/s reading is far more unstable
    assert 1.01 < radii["sample"] < 1.03 < 1.05 < radii["time"]
