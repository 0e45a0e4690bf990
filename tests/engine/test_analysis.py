"""Tests of the Ch. 8 analysis library against independent references.

References used: analytic margins, the quasi-polynomial solved with scipy on the imaginary
axis, numerical quadrature of the seed's Gamma0/Gamma1 formulas, control.c2d, time-domain
simulation of the sampled loops with closed-form segment solutions (no matrix exponential),
brute-force enumeration of the KBC decision tree, and the seed's printed figures.
"""
from __future__ import annotations

import math

import casadi as ca
import control
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings, strategies as st
from scipy import integrate, optimize

from coordsim.engine.analysis import computing_delay as an
from coordsim.engine.errors import ParameterError

TS = 0.01
TABLE_8_1 = [(157.90, 18.85), (986.96, 47.12), (3947.84, 94.25)]
CH3_GAINS = (986.96, 62.83)


# ----------------------------------------------------------------- continuous margins


@pytest.mark.parametrize("K", [0.3, 1.0, 7.5, 120.0])
def test_integrator_margin_is_pi_over_2k(K):
    fig = an.continuous_delay_margin(control.tf([K], [1, 0]))
    assert fig.exact and fig.domain == "continuous"
    assert fig.value == pytest.approx(math.pi / (2 * K), rel=1e-12)


@pytest.mark.parametrize("K,a", [(2.0, 1.0), (10.0, 0.5), (3.0, 2.9)])
def test_first_order_plant_analytic_margin(K, a):
    # L = K/(s + a): |L(jw)| = 1 at w = sqrt(K^2 - a^2); PM = pi - atan(w/a)
    w = math.sqrt(K * K - a * a)
    expected = (math.pi - math.atan2(w, a)) / w
    fig = an.continuous_delay_margin(control.tf([K], [1, a]))
    assert fig.value == pytest.approx(expected, rel=1e-12)
    assert fig.detail["w_c"] == pytest.approx(w, rel=1e-12)


def test_margin_infinite_when_gain_below_one_and_zero_when_unstable():
    assert math.isinf(an.continuous_delay_margin(control.tf([0.5], [1, 1])).value)
    assert an.continuous_delay_margin(control.tf([1], [1, -2, 1])).value == 0.0
    # neutral loop: |L(j inf)| = 2 > 1
    assert an.continuous_delay_margin(control.tf([2, 1], [1, 10])).value == 0.0


def test_multiple_crossovers_take_the_smallest():
    # |L| crosses 1 three times; the margin must be the minimum of PM_i / w_i
    # (a lightly damped resonance lifts |L| above 1 again: the last crossover is critical)
    L = control.tf([2.0], [1, 1]) * control.tf([100.0], [1, 2.0, 100.0])
    fig = an.continuous_delay_margin(L)
    ws = np.logspace(-2, 4, 400001)
    mag = np.abs(L(1j * ws))
    sign_changes = np.nonzero(np.diff(np.sign(mag - 1)))[0]
    assert len(fig.detail["crossovers"]) == len(sign_changes) == 3
    assert fig.detail["w_c"] == max(c["w_c"] for c in fig.detail["crossovers"])
    cands = []
    for i in sign_changes:
        w = optimize.brentq(lambda x: abs(L(1j * x)) - 1, ws[i], ws[i + 1], xtol=1e-14)
        cands.append(((math.pi + np.angle(L(1j * w))) % (2 * math.pi)) / w)
    assert fig.value == pytest.approx(min(cands), rel=1e-9)
    # and the closed loop really is on the boundary there
    roots = an.continuous_poles(L, [fig.value * (1 - 1e-4), fig.value * (1 + 1e-4)], order=14)
    assert roots[0, 0].real < 0 < roots[1, 0].real


@pytest.mark.parametrize("kp,kd", TABLE_8_1 + [CH3_GAINS])
def test_pd_double_integrator_margin_vs_quasi_polynomial(kp, kd):
    fig = an.continuous_delay_margin(an.computed_torque_loop(kp, kd))
    # crossing frequency: w^4 = KD^2 w^2 + Kp^2
    r = np.roots([1, 0, -kd ** 2, 0, -kp ** 2])
    w = max(x.real for x in r if abs(x.imag) < 1e-9 and x.real > 0)
    xi_phase = math.atan2(kd * w, kp) / w

    # the quasi-polynomial -w^2 + (j KD w + Kp) e^{-j w xi} = 0 solved directly
    def F(v):
        om, xi = v
        d = -om ** 2 + (1j * kd * om + kp) * np.exp(-1j * om * xi)
        return [d.real / kp, d.imag / kp]

    om, xi_root = optimize.fsolve(F, [1.1 * w, 0.9 / kd], xtol=1e-12)
    assert om == pytest.approx(w, rel=1e-9)
    assert fig.value == pytest.approx(xi_phase, rel=1e-12)
    assert fig.value == pytest.approx(xi_root, rel=1e-9)
    assert fig.detail["w_c"] == pytest.approx(w, rel=1e-12)


@pytest.mark.parametrize("kp,kd", TABLE_8_1)
def test_pade_margins_converge_to_exact(kp, kd):
    L = an.computed_torque_loop(kp, kd)
    exact = an.continuous_delay_margin(L).value
    errs = []
    for order in (1, 2, 3, 4, 6):
        fig = an.pade_delay_margin(L, order)
        assert not fig.exact
        errs.append(abs(fig.value - exact) / exact)
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert errs[0] > 1e-2 and errs[-1] < 1e-8


def test_pade_loop_objects():
    kp, kd = TABLE_8_1[0]
    L = an.computed_torque_loop(kp, kd)
    pl = an.pade_loop(L, 0.02, 5)
    assert isinstance(pl.closed_loop, control.TransferFunction)
    # the Padé approximant matches e^{-j w xi} at low frequency and is all-pass
    for w in (1.0, 10.0, 40.0):
        p = complex(pl.delay(1j * w))
        assert abs(p) == pytest.approx(1.0, abs=1e-12)
        assert abs(p - np.exp(-1j * w * 0.02)) < 1e-6 * (w * 0.02) ** 11 + 1e-13
    # closed-loop poles = roots of the characteristic polynomial
    cl = np.sort_complex(control.poles(pl.closed_loop))
    assert np.allclose(cl, np.sort_complex(pl.poles()), rtol=1e-7)
    # without delay the loop is s^2 + KD s + Kp
    p0 = an.pade_loop(L, 0.0, 5)
    assert np.allclose(p0.characteristic, [1, kd, kp])
    # the delayed characteristic equation vanishes at its crossing
    dc = an.delayed_characteristic(L)
    m = an.continuous_delay_margin(L)
    assert abs(dc(1j * m.detail["w_c"], m.value)) < 1e-9 * kp


def test_continuous_poles_exact_and_tracking():
    kp, kd = TABLE_8_1[0]
    L = an.computed_torque_loop(kp, kd)
    m = an.continuous_delay_margin(L)
    xis = np.linspace(0, 1.2 * m.value, 25)
    poles = an.continuous_poles(L, xis, order=12)
    assert np.allclose(np.sort_complex(poles[0]), np.sort_complex(np.roots([1, kd, kp])))
    dc = an.delayed_characteristic(L)
    for xi, row in zip(xis, poles):
        assert np.all(np.abs(dc(row, xi)) < 1e-8 * kp)
    # rightmost real part changes sign at the exact margin
    ab = poles[:, 0].real
    assert np.all(ab[xis < m.value * 0.999] < 0) and np.all(ab[xis > m.value * 1.001] > 0)
    at = an.continuous_poles(L, [m.value])[0, 0]
    assert abs(at.real) < 1e-7 * m.detail["w_c"]
    assert abs(abs(at.imag) - m.detail["w_c"]) < 1e-7 * m.detail["w_c"]
    # continuation of the design poles gives the same dominant pair
    tr = an.track_roots(L, xis)
    for i in range(len(xis)):
        assert np.allclose(np.sort_complex(tr[i]), np.sort_complex(poles[i, :2]), rtol=1e-8)
    # Padé-only poles are close but not exact
    approx = an.continuous_poles(L, xis[5:6], order=3, refine=False)
    assert 0 < np.max(np.abs(approx - poles[5:6])) < 1.0


# ----------------------------------------------------------------- Eq. 8.17 / 8.21


def test_table_8_1_gains_and_first_order_bounds():
    seed_ms = [53.0, 21.2, 10.6]            # printed "upper bound of xi (ms)"
    kp, kd = an.gains_from_damping(0.75, 2 * math.pi * np.array([2.0, 5.0, 10.0]))
    for (kp_s, kd_s), kpi, kdi, ms in zip(TABLE_8_1, kp, kd, seed_ms):
        assert round(kpi, 2) == pytest.approx(kp_s, abs=0.011)
        assert round(kdi, 2) == pytest.approx(kd_s, abs=0.011)
        fig = an.first_order_bound(kp_s, kd_s)
        assert not fig.exact and fig.source == "Eq. 8.17"
        # the seed truncates to 0.1 ms (1/18.85 = 53.05 ms is printed 53.0)
        assert math.floor(fig.value * 1e4) / 10 == ms
        assert fig.detail["binding_term"] == ["1/KD"]
    # several joints: the infimum over joints
    fig = an.first_order_bound([157.9, 986.96], [18.85, 47.12])
    assert fig.value == pytest.approx(1 / 47.12)


def test_eq_8_16_stability_boundary_is_the_first_order_bound():
    # independent: Hurwitz test of the Taylor polynomial 8.16 by its roots
    for kp, kd in TABLE_8_1 + [(100.0, 5.0)]:
        b = an.first_order_bound(kp, kd).value
        below = np.roots([1 - kd * b * 0.999, kd - kp * b * 0.999, kp])
        above = np.roots([1 - kd * b * 1.001, kd - kp * b * 1.001, kp])
        assert np.all(below.real < 0) and np.any(above.real > 0)


@pytest.mark.parametrize("alpha", [0.01, 0.1, 0.3, 1.0, 2.0])
def test_eq_8_21_corrected_matches_pole_modulus_of_8_16(alpha):
    for kp, kd in TABLE_8_1:
        xi = an.pole_displacement_bound(kp, kd, alpha).value
        r = np.roots([1 - kd * xi, kd - kp * xi, kp])
        geo = math.sqrt(abs(np.prod(r)))
        assert geo / math.sqrt(kp) - 1 == pytest.approx(alpha, rel=1e-9)


def test_eq_8_21_literal_reading():
    kp, kd = TABLE_8_1[0]
    lit1 = an.pole_displacement_bound(kp, kd, 1.0, "literal").value
    cor1 = an.pole_displacement_bound(kp, kd, 1.0, "corrected").value
    assert lit1 == pytest.approx(cor1)                     # the printed alpha = 1 case
    assert lit1 == pytest.approx(3 / (8 * 0.75 * 4 * math.pi), rel=1e-3)
    lit = an.pole_displacement_bound(kp, kd, 0.1, "literal").value
    cor = an.pole_displacement_bound(kp, kd, 0.1, "corrected").value
    assert lit == pytest.approx(abs(1 - 1 / 0.81) / kd) and lit > cor
    # literal takes max over joints, corrected min
    two = an.pole_displacement_bound([157.9, 986.96], [18.85, 47.12], 0.1, "literal")
    assert two.value == pytest.approx(abs(1 - 1 / 0.81) / 18.85)
    with pytest.raises(ParameterError) as e:
        an.pole_displacement_bound(kp, kd, 0.1, "other")
    assert e.value.param == "reading"


def test_exact_pole_displacement_agrees_to_first_order():
    kp, kd = TABLE_8_1[1]
    L = an.computed_torque_loop(kp, kd)
    rel = []
    for alpha in (0.01, 0.03, 0.1):
        ex = an.exact_pole_displacement_bound(L, alpha)
        assert ex.exact
        approx = an.pole_displacement_bound(kp, kd, alpha).value
        rel.append(abs(ex.value - approx) / approx)
        # at the returned delay the dominant exact pole has moved by alpha
        s = an.continuous_poles(L, [ex.value])[0, 0]
        assert abs(s) / math.sqrt(kp) - 1 == pytest.approx(alpha, rel=1e-6)
    assert rel[0] < rel[1] < rel[2] and rel[0] < 0.01
    # large alpha: the loop turns unstable first -> the stability margin
    big = an.exact_pole_displacement_bound(L, 1.0)
    assert big.value == pytest.approx(an.continuous_delay_margin(L).value)


@pytest.mark.parametrize("kp,kd", [(100.0, 20.0), CH3_GAINS, (100.0, 30.0)])
def test_exact_pole_displacement_through_double_roots(kp, kd):
    # critically damped / overdamped designs: the poles split, each modulus moves on its own
    L = an.computed_torque_loop(kp, kd)
    ex = an.exact_pole_displacement_bound(L, 0.1)
    design = np.sort(np.abs(np.roots([1, kd, kp])))
    for xi, expect in ((ex.value, 0.1), (0.5 * ex.value, None)):
        moved = np.sort(np.abs(an.continuous_poles(L, [xi], order=16)[0]))
        disp = np.max(np.abs(moved - design) / design)
        if expect is None:
            assert disp < 0.1
        else:
            assert disp == pytest.approx(expect, rel=1e-6)


# ----------------------------------------------------------------- fractional-delay ZOH


def _random_plant(seed, n=3, nu=2, ny=2):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, nu))
    C = rng.normal(size=(ny, n))
    return control.ss(A, B, C, np.zeros((ny, nu)))


def _quad(A, B, a, b):
    val, _ = integrate.quad_vec(lambda s: sla.expm(A * s) @ B, a, b, epsabs=1e-13, epsrel=1e-12)
    return val


@pytest.mark.parametrize("seed,Ts,delay", [(0, 0.1, 0.037), (1, 0.5, 0.3), (2, 0.2, 0.47), (3, 1.0, 2.6)])
def test_fractional_c2d_matches_seed_integrals(seed, Ts, delay):
    P = _random_plant(seed)
    A, B = np.asarray(P.A), np.asarray(P.B)
    mdl = an.fractional_delay_c2d(P, Ts, delay)
    m = int(math.floor(delay / Ts))
    tau = delay - m * Ts
    assert mdl.whole == m and mdl.frac == pytest.approx(tau)
    assert np.allclose(mdl.Phi, sla.expm(A * Ts), rtol=1e-12, atol=1e-12)
    assert np.allclose(mdl.Gamma0, _quad(A, B, 0, Ts - tau), rtol=1e-10, atol=1e-12)
    assert np.allclose(mdl.Gamma1, _quad(A, B, Ts - tau, Ts), rtol=1e-10, atol=1e-12)
    # state count: plant + (m + 1) delayed input blocks
    assert mdl.system.nstates == 3 + (m + 1) * 2 and mdl.system.dt == Ts


def _freq(sys, zs):
    return np.array([np.asarray(sys(z)) for z in zs])


def test_fractional_c2d_equals_c2d_at_zero_and_one_sample():
    P = _random_plant(4)
    Ts = 0.25
    ref = control.c2d(P, Ts, "zoh")
    m0 = an.fractional_delay_c2d(P, Ts, 0.0)
    assert m0.system.nstates == 3
    assert np.allclose(m0.system.A, ref.A) and np.allclose(m0.system.B, ref.B)
    assert np.allclose(m0.system.C, ref.C)
    zs = np.exp(1j * np.linspace(0.1, 3.0, 7))
    delayed = ref * control.tf([1], [1, 0], dt=Ts)
    m1 = an.fractional_delay_c2d(P, Ts, Ts)
    assert m1.whole == 1 and m1.frac == 0.0
    assert np.allclose(_freq(m1.system, zs), _freq(delayed, zs), rtol=1e-10, atol=1e-12)
    # continuity across the sample boundary (the model size changes there)
    just_below = an.fractional_delay_c2d(P, Ts, Ts * (1 - 1e-7))
    assert just_below.whole == 0 and np.allclose(_freq(just_below.system, zs), _freq(delayed, zs), atol=1e-7)


def _zpk(sys):
    tf = control.ss2tf(sys)
    num = np.trim_zeros(np.asarray(tf.num[0][0], float), "f")
    num = num[np.argmax(np.abs(num) > 1e-12 * np.max(np.abs(num))):]
    den = np.asarray(tf.den[0][0], float)
    return num[0] / den[0], np.roots(num), np.roots(den)


def test_seed_example_eq_8_6_and_8_7():
    G = control.ss(control.tf([1], [1, 1]))          # e^{-1.5 s}/(1 + s) without its delay
    for xi, gain, zero, n_origin in ((0.6, 0.5934, -0.0652, 3), (0.3, 0.1813, -2.4872, 2)):
        k, zeros, poles = _zpk(an.fractional_delay_c2d(G, 1.0, 1.5 + xi).system)
        assert round(k, 4) == gain
        assert len(zeros) == 1 and round(zeros[0].real, 4) == zero
        assert np.sum(np.abs(poles) < 1e-6) == n_origin
        assert round(max(poles.real), 4) == round(math.exp(-1), 4)


# ----------------------------------------------------------------- sampled-data margins


def _simulate_pd(kp, kd, Ts, xi, periods, q0=1.0):
    """Sampled PD on a double integrator with u(k) applied from k Ts + xi; closed-form
    segments (q += v h + u h^2/2, v += u h). Returns |state| per period."""
    q, v, u_now, t = q0, 0.0, 0.0, 0.0
    pending = []                          # (activation time, value), in order
    out = np.empty(periods)
    for k in range(periods):
        t = k * Ts
        pending.append((t + xi, -kp * q - kd * v))
        t_end = t + Ts
        while True:
            if pending and pending[0][0] < t_end - 1e-15:
                ta, val = pending.pop(0)
                h = max(0.0, ta - t)
                q, v = q + v * h + 0.5 * u_now * h * h, v + u_now * h
                t, u_now = max(t, ta), val
            else:
                h = t_end - t
                q, v = q + v * h + 0.5 * u_now * h * h, v + u_now * h
                t = t_end
                break
        out[k] = math.hypot(q, v / math.sqrt(kp))
        if out[k] > 1e60:
            return out[:k + 1]
    return out


def _grows(traj):
    if not np.all(np.isfinite(traj)) or traj[-1] > 1e50:
        return True
    n = len(traj) // 8
    return traj[-n:].max() > traj[n:2 * n].max()


@pytest.mark.parametrize("kp,kd", TABLE_8_1)
def test_sampled_margin_vs_simulation_bisection(kp, kd):
    fig = an.sampled_delay_margin(*an.computed_torque_sampled_loop(kp, kd, TS))
    assert fig.exact and fig.domain == "sampled-data"
    lo, hi = 0.0, 2.0 * fig.value
    assert _grows(_simulate_pd(kp, kd, TS, hi, 4000)) and not _grows(_simulate_pd(kp, kd, TS, lo, 4000))
    while hi - lo > 0.01 * fig.value:
        mid = 0.5 * (lo + hi)
        if _grows(_simulate_pd(kp, kd, TS, mid, 4000)):
            hi = mid
        else:
            lo = mid
    assert lo - 0.01 * fig.value <= fig.value <= hi + 0.01 * fig.value


@pytest.mark.parametrize("kp,kd", TABLE_8_1)
def test_spectral_radius_either_side_of_margin(kp, kd):
    P, K = an.computed_torque_sampled_loop(kp, kd, TS)
    m = an.sampled_delay_margin(P, K).value
    assert an.sampled_spectral_radius(P, K, m * (1 - 1e-6)) < 1 < an.sampled_spectral_radius(P, K, m * (1 + 1e-6))
    assert an.sampled_spectral_radius(P, K, m) == pytest.approx(1.0, abs=1e-9)


def _simulate_dynamic(a, kp, kd, Ts, xi, periods):
    """Plant 1/(s (s + a)) (closed form), controller u(k) = -Kp y - Kd (y(k) - y(k-1))/Ts."""
    x1, x2, u_now, yprev = 1.0, 0.0, 0.0, 1.0
    pending = []
    out = np.empty(periods)

    def adv(x1, x2, u, h):
        e = math.exp(-a * h)
        return (x1 + x2 * (1 - e) / a + u * (h / a - (1 - e) / a ** 2), x2 * e + u * (1 - e) / a)

    for k in range(periods):
        t = k * Ts
        y = x1
        pending.append((t + xi, -kp * y - kd * (y - yprev) / Ts))
        yprev = y
        t_end = t + Ts
        while pending and pending[0][0] < t_end - 1e-15:
            ta, val = pending.pop(0)
            x1, x2 = adv(x1, x2, u_now, max(0.0, ta - t))
            t, u_now = max(t, ta), val
        x1, x2 = adv(x1, x2, u_now, t_end - t)
        out[k] = math.hypot(x1, x2)
        if out[k] > 1e60:
            return out[:k + 1]
    return out


def test_sampled_margin_dynamic_controller_and_delay_beyond_ts():
    a, kp, kd, Ts = 1.0, 4.0, 1.0, 0.05
    plant = control.ss(control.tf([1], [1, a, 0]))
    # u = -(Cc xc + Dc y), xc(k+1) = y(k): a discrete controller with state
    ctrl = control.ss([[0.0]], [[1.0]], [[-kd / Ts]], [[kp + kd / Ts]], dt=Ts)
    fig = an.sampled_delay_margin(plant, ctrl)
    assert fig.detail["whole_samples"] >= 1          # the margin lies beyond one sample
    for factor, grows in ((0.97, False), (1.03, True)):
        assert _grows(_simulate_dynamic(a, kp, kd, Ts, factor * fig.value, 6000)) == grows
    # the same loop written as a transfer function gives the same margin
    tf = control.ss2tf(ctrl)
    assert an.sampled_delay_margin(plant, tf).value == pytest.approx(fig.value, rel=1e-9)
    # and sampled_closed_loop's state matrix has the same spectral radius
    cl = an.sampled_closed_loop(plant, ctrl, 0.8 * fig.value)
    assert max(abs(np.linalg.eigvals(cl.A))) == pytest.approx(
        an.sampled_spectral_radius(plant, ctrl, 0.8 * fig.value))


def test_sampled_margin_tends_to_continuous_as_ts_shrinks():
    kp, kd = TABLE_8_1[2]
    cont = an.continuous_delay_margin(an.computed_torque_loop(kp, kd)).value
    gaps = []
    for Ts in (0.01, 0.004, 0.001, 0.0004):
        fig = an.sampled_delay_margin(*an.computed_torque_sampled_loop(kp, kd, Ts),
                                      xi_max=1.5 * cont, step=min(Ts / 10, cont / 60))
        gaps.append((cont - fig.value) / Ts)
        assert 0 < cont - fig.value
    # the zero-order hold costs about half a sample of delay, less and less in absolute terms
    assert all(0.3 < g < 0.7 for g in gaps)
    assert abs(gaps[-1] - 0.5) < abs(gaps[0] - 0.5)


def test_sampled_poles_and_infinite_margin():
    P, K = an.computed_torque_sampled_loop(*TABLE_8_1[0], TS)
    xis = np.linspace(0, 0.03, 7)
    poles = an.sampled_poles(P, K, xis)
    assert poles.shape == (7, 2 + 3)          # 3 whole samples at 0.03 s, no fraction
    for xi, row in zip(xis, poles):
        assert np.nanmax(np.abs(row)) == pytest.approx(an.sampled_spectral_radius(P, K, xi))
    # a weak loop stays stable over the searched range
    weak = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    fig = an.sampled_delay_margin(weak, [[0.5]], Ts=0.1, xi_max=1.0)
    assert math.isinf(fig.value) and fig.detail["searched_up_to"] == 1.0
    assert "none found" in fig.describe()


# ----------------------------------------------------------------- the seed's gain groups


def test_gain_groups_margin_ordering_and_seed_observations(capsys):
    rows = []
    for kp, kd in [CH3_GAINS] + TABLE_8_1:
        f = an.computed_torque_margins(kp, kd, TS, alpha=0.1)
        fo, cont, samp = f["first_order"].value, f["continuous"].value, f["sampled"].value
        # exact sampled-data < exact continuous (the hold costs ~Ts/2); the Taylor bound
        # underestimates the continuous margin
        assert samp < cont and fo < cont
        assert 0.3 * TS < cont - samp < 0.7 * TS
        # performance bounds lie below stability margins
        assert f["displacement"].value < fo and f["displacement_exact"].value < cont
        assert [x.exact for x in (f["first_order"], f["continuous"], f["sampled"])] == [False, True, True]
        rows.append((kp, kd, fo, f["displacement"].value, f["displacement_literal"].value,
                     f["displacement_exact"].value, cont, samp))
    with capsys.disabled():
        print("\n  Kp       KD     Eq8.17  Eq8.21c Eq8.21l ex.disp  exact-c  exact-sd   [ms, alpha=0.1, Ts=10 ms]")
        for r in rows:
            print("  " + "  ".join(f"{v:7.2f}" if i < 2 else f"{1e3 * v:7.3f}" for i, v in enumerate(r)))
    # the seed's simulations: group 1 stable at 5 Ts, unstable at 6 Ts; group 2 unstable at
    # 2 Ts; group 3 unstable at xi = 7 ms; each must be predicted by the sampled margins
    g1, g2, g3 = (r[-1] for r in rows[1:])
    assert 5 * TS < g1 < 6 * TS
    assert g2 < 2 * TS
    assert g3 < 0.007


def test_multi_joint_margins_take_the_weakest_joint():
    f = an.computed_torque_margins([157.90, 986.96], [18.85, 47.12], TS)
    one = an.computed_torque_margins(986.96, 47.12, TS)
    assert f["sampled"].value == pytest.approx(one["sampled"].value)
    assert f["sampled"].detail["critical_joint"] == 1
    assert f["continuous"].value == pytest.approx(one["continuous"].value)


# ----------------------------------------------------------------- Eq. 8.23


def _tree_worst_case(a0, b0, c0, K, delta, limit=22):
    """Longest search over every path of the decision tree (Fig. 3.2 / Eq. 5.3)."""
    worst = 0
    stack = [(a0, b0, c0, 0)]
    while stack:
        a, b, c, n = stack.pop()
        for lo, hi, new in ((a, c, a + (c - a) * K), (c, b, b - (b - c) * K)):
            if abs(new - c) <= delta or n + 1 >= limit:
                worst = max(worst, n + 1)
            else:
                stack.append((lo, hi, new, n + 1))
    return worst


def test_eq_8_23_seed_example():
    assert an.kbc_worst_case_iterations(-5, 5, 0.001) == 13
    assert an.kbc_worst_case_iterations(-5, 5, 0.001, form="general") == 13
    assert _tree_worst_case(-5.0, 5.0, 0.0, 0.5, 0.001) == 13


@settings(max_examples=25, deadline=None)
@given(K=st.floats(0.15, 0.85), width=st.floats(0.5, 20.0), frac=st.floats(0.05, 0.95),
       delta_exp=st.floats(-3.0, -0.5))
def test_eq_8_23_general_form_vs_tree_enumeration(K, width, frac, delta_exp):
    a0, b0 = -width * frac, width * (1 - frac)
    delta = width * 10 ** delta_exp
    n = an.kbc_worst_case_iterations(a0, b0, delta, K=K, c0=0.0, form="general")
    if n < 18:
        assert n == _tree_worst_case(a0, b0, 0.0, K, delta)


@settings(max_examples=40, deadline=None)
@given(width=st.floats(0.01, 1e3), delta=st.floats(1e-6, 1.0))
def test_eq_8_23_forms_agree_for_half_weighting(width, delta):
    if width / delta < 8:                    # the printed formula needs at least one halving
        return
    assert an.kbc_worst_case_iterations(0, width, delta) == \
        an.kbc_worst_case_iterations(0, width, delta, form="general")


def test_eq_8_23_errors():
    with pytest.raises(ParameterError) as e:
        an.kbc_worst_case_iterations(-5, 5, 0.001, K=0.3)
    assert e.value.param == "K"
    with pytest.raises(ParameterError):
        an.kbc_worst_case_iterations(5, -5, 0.001)
    with pytest.raises(ParameterError):
        an.kbc_worst_case_iterations(-5, 5, 0.0)


# ----------------------------------------------------------------- Table 8.3


def test_table_8_3_seed_example():
    c = an.perceptron_operation_count(4, 15, 1)
    assert (c.multiplications, c.additions, c.divisions, c.exponentials) == (451, 272, 16, 16)
    assert c.sigmoids == 16
    v = an.perceptron_operation_count(4, 15, 1, vector_dim=4)
    assert (v.multiplications, v.additions) == (4 * 451, 4 * 272)


@given(N=st.integers(1, 40), N1=st.integers(1, 60), N2=st.integers(1, 20))
def test_table_8_3_rows_sum_to_printed_totals(N, N1, N2):
    c = an.perceptron_operation_count(N, N1, N2)
    assert c.multiplications == 5 * N * N1 + 5 * N1 * N2 + N * N1 * N2 + N1 + N2
    assert c.additions == 2 * N * N1 + 2 * N1 + 2 * N2 + 4 * N1 * N2 + N * N1 * N2
    assert c.divisions == c.exponentials == N1 + N2


def test_table_8_3_errors():
    with pytest.raises(ParameterError) as e:
        an.perceptron_operation_count(4, 0, 1)
    assert e.value.param == "N1"


# ----------------------------------------------------------------- Eq. 8.24


def test_cost_j_window_and_two_robot_form():
    rng = np.random.default_rng(7)
    e = rng.normal(size=(3000, 3))
    assert an.cost_j(e) == pytest.approx(np.mean([e[k] @ e[k] for k in range(1000, 2000)]))
    assert an.cost_j(e[:, 0], 0, None) == pytest.approx(np.mean(e[:, 0] ** 2))
    f1, f2, f1d, f2d = (rng.normal(size=(2500, 2)) for _ in range(4))
    J = an.cost_j_two_robots(f1, f2, f1d, f2d)
    ref = 0.0
    for k in range(1000, 2000):
        EI = 0.5 * (f1[k] - f2[k])
        Ee = (f1d[k] - f1[k]) + (f2d[k] - f2[k])
        ref += EI @ EI + Ee @ Ee
    assert J == pytest.approx(ref / 1000)
    with pytest.raises(ParameterError) as err:
        an.cost_j(e[:1500])
    assert err.value.param == "stop"


# ----------------------------------------------------------------- linearisation, timing, errors


def test_linearize_pendulum_with_names():
    g_l = 9.81 / 0.5
    f = lambda x, u: ca.vertcat(x[1], -g_l * ca.sin(x[0]) - 0.2 * x[1] + u[0])
    sys = an.linearize(f, [0, 0], [0], states=["q", "qd"], inputs=["tau"], outputs=["q", "qd"])
    assert np.allclose(sys.A, [[0, 1], [-g_l, -0.2]]) and np.allclose(sys.B, [[0], [1]])
    assert sys.input_labels == ["tau"] and sys.state_labels == ["q", "qd"]
    up = an.linearize(f, [math.pi, 0], [0], g=lambda x, u: x[0])
    assert np.allclose(up.A, [[0, 1], [g_l, -0.2]]) and np.allclose(up.C, [[1, 0]])
    with pytest.raises(ParameterError) as e:
        an.linearize(f, [0.3, 0], [0])
    assert e.value.param == "x0"


def test_measure_execution_time_against_deadline():
    x = ca.SX.sym("x")
    fn = ca.Function("f", [x], [ca.sin(x) + 1])
    t = an.measure_execution_time(lambda: sum(range(100)), repeat=50, name="sum")
    assert t.samples.shape == (50,) and 0 < t.median <= t.worst
    r = t.against(1.0)
    assert r["meets_deadline"] and 0 < r["worst_fraction"] < 1
    assert "met" in t.describe(1.0)
    assert not an.measure_execution_time(fn, 0.0, repeat=5).against(1e-12)["meets_deadline"]


def test_parameter_errors_name_the_parameter():
    cases = [
        (lambda: an.computed_torque_loop(-1, 2), "kp"),
        (lambda: an.first_order_bound([1, 2], [1]), "kd"),
        (lambda: an.continuous_delay_margin(control.tf([1, 0, 0], [1, 1])), "L0"),
        (lambda: an.continuous_delay_margin(control.tf([1], [1, 1], dt=0.1)), "L0"),
        (lambda: an.pade_loop(control.tf([1], [1, 0]), 0.1, -1), "order"),
        (lambda: an.fractional_delay_c2d(control.ss([[0]], [[1]], [[1]], [[1]]), 0.1, 0.05), "plant"),
        (lambda: an.fractional_delay_c2d(control.tf([1], [1, 1]), 0.0, 0.05), "Ts"),
        (lambda: an.sampled_delay_margin(control.tf([1], [1, 0]), control.tf([1], [1, 1])), "controller"),
        (lambda: an.sampled_delay_margin(control.tf([1], [1, 0]), [[1.0]]), "Ts"),
        (lambda: an.sampled_delay_margin(control.tf([1], [1, 0]), [[1.0, 2.0]], Ts=0.1), "controller"),
        (lambda: an.sampled_spectral_radius(*an.computed_torque_sampled_loop(1, 1, 0.1), -0.1), "delay"),
    ]
    for fn, param in cases:
        with pytest.raises(ParameterError) as e:
            fn()
        assert e.value.param == param, (param, str(e.value))


@pytest.mark.parametrize("n,scale", [(1, 1e-3), (2, 1.0), (5, 30.0), (12, 400.0)])
def test_numpy_expm_equals_scipy(n, scale):
    """The analysis's own matrix exponential (scaling and squaring, Padé 8) against scipy's."""
    from coordsim.engine.analysis.delay_margins import expm

    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n)) * scale / math.sqrt(n)
    ref = sla.expm(A)
    assert np.max(np.abs(expm(A) - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))
