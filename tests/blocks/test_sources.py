"""Unit and property tests of the source blocks (coordsim.blocks.sources)."""
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.engine.block import Context
from coordsim.engine.blocktest import evaluate, make
from coordsim.engine.errors import ParameterError

FAST = settings(max_examples=40, deadline=None)


@pytest.fixture(params=[False, True], ids=["DM", "SX"])
def symbolic(request):
    return request.param


# -- constant, step, ramp, sine ------------------------------------------------------------------
def test_constant(symbolic):
    b = make("constant", value=[1.5, -2.0, 3.0])
    assert b.input_ports() == () and b.output_ports()[0].size == 3
    for t in (0.0, 7.3):
        np.testing.assert_array_equal(evaluate(b, t, symbolic=symbolic)["y"], [1.5, -2.0, 3.0])
    b = make("constant", value=4.0, size=2, unit="m")
    assert b.output_ports()[0].unit == "m"
    np.testing.assert_array_equal(evaluate(b, symbolic=symbolic)["y"], [4.0, 4.0])


def test_step_vector_and_switching_instant(symbolic):
    b = make("step", step_time=0.5, initial=[1.0, 2.0], final=-3.0)
    np.testing.assert_array_equal(evaluate(b, 0.49, symbolic=symbolic)["y"], [1.0, 2.0])
    np.testing.assert_array_equal(evaluate(b, 0.5, symbolic=symbolic)["y"], [-3.0, -3.0])  # right-continuous
    np.testing.assert_array_equal(evaluate(b, 10.0, symbolic=symbolic)["y"], [-3.0, -3.0])


def test_step_on_sample_grid_is_not_delayed_by_rounding():
    # t = k*Ts in floating point may fall a few ulps short of the decimal step_time.
    short = 0
    for Ts in (0.01, 0.1, 0.03, 0.001, 0.007):
        for k in range(1, 300):
            step_time = float(f"{k * Ts:.12g}")
            short += k * Ts < step_time
            b = make("step", step_time=step_time)
            assert evaluate(b, k * Ts)["y"][0] == 1.0, (Ts, k)
            assert evaluate(b, (k - 1) * Ts)["y"][0] == 0.0, (Ts, k)
    assert short > 0  # the grid does contain instants rounded below the step


@FAST
@given(t=st.floats(-5, 20), start=st.floats(-3, 3), slope=st.floats(-10, 10), init=st.floats(-10, 10))
def test_ramp_matches_formula(t, start, slope, init):
    b = make("ramp", slope=[slope, 2 * slope], start_time=start, initial=init)
    expect = init + np.array([slope, 2 * slope]) * (t - start if t > start else 0.0)
    np.testing.assert_allclose(evaluate(b, t)["y"], expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(evaluate(b, t, symbolic=True)["y"], expect, rtol=1e-12, atol=1e-12)


def test_sine_broadcast(symbolic):
    b = make("sine", amplitude=[1.0, 10.0], frequency=[10.0, 0.5], phase=0.3, bias=[0.0, -1.0])
    for t in np.linspace(0, 1.3, 7):
        expect = np.array([0.0, -1.0]) + np.array([1.0, 10.0]) * np.sin(
            2 * np.pi * np.array([10.0, 0.5]) * t + 0.3
        )
        np.testing.assert_allclose(evaluate(b, t, symbolic=symbolic)["y"], expect, atol=1e-12)


# -- square ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("Ts,N,duty", [(0.01, 10, 0.5), (0.1, 4, 0.5), (0.03, 7, 0.5), (0.001, 8, 0.25),
                                       (0.01, 10, 0.3), (0.07, 20, 0.65), (0.1, 2, 0.5)])
def test_square_on_sample_grid(Ts, N, duty):
    """Sampled at t = k*Ts with period = N*Ts, the wave is high for exactly the samples with
    (k mod N) < duty*N, whatever the float rounding of k*Ts / period."""
    period = float(f"{N * Ts:.12g}")
    b = make("square", amplitude=2.0, period=period, bias=0.5, duty=duty)
    ks = np.arange(6 * N)
    y = np.array(_time_function(b).map(ks.size)((ks * Ts).reshape(1, -1))).ravel()
    high = Fraction(duty).limit_denominator(1000) * N
    expect = np.where([Fraction(int(k % N)) < high for k in ks], 2.5, -1.5)
    np.testing.assert_array_equal(y, expect)
    dm = np.array([evaluate(b, k * Ts)["y"][0] for k in ks])
    np.testing.assert_array_equal(dm, expect)


def test_square_grid_cases_do_hit_rounding():
    # Proof that the cases above exercise the tolerance: a naive floor gets some of them wrong.
    naive_wrong = sum(
        np.floor(k * Ts / float(f"{N * Ts:.12g}")) != k // N
        for Ts, N in [(0.01, 10), (0.03, 7), (0.07, 20), (0.1, 4)]
        for k in range(60 * N)
    )
    assert naive_wrong > 0


def _time_function(b):
    t = ca.SX.sym("t")
    y = b.outputs(Context(t, 0, None, None, {}, None, b.sample_time))["y"]
    return ca.Function("f", [t], [y])


@FAST
@given(t=st.floats(0, 50), period=st.floats(0.1, 5), duty=st.floats(0.05, 0.95))
def test_square_away_from_switches(t, period, duty):
    phase = (t / period) % 1.0
    if min(phase, abs(phase - duty), 1 - phase) < 1e-6:
        return  # too close to a switching instant for an independent reference
    b = make("square", amplitude=[1.0, 3.0], period=period, duty=duty)
    expect = np.array([1.0, 3.0]) * (1 if phase < duty else -1)
    np.testing.assert_array_equal(evaluate(b, t)["y"], expect)
    np.testing.assert_array_equal(evaluate(b, t, symbolic=True)["y"], expect)


def test_square_starts_high_at_zero(symbolic):
    b = make("square", period=1.0)
    assert evaluate(b, 0.0, symbolic=symbolic)["y"][0] == 1.0
    assert evaluate(b, 0.5, symbolic=symbolic)["y"][0] == -1.0
    assert evaluate(b, 1.0, symbolic=symbolic)["y"][0] == 1.0


# -- table ----------------------------------------------------------------------------------------
def test_table_hits_breakpoints_and_holds(symbolic):
    times = [0.0, 1.0, 2.5, 4.0]
    values = [[0.0, 1.0], [2.0, -1.0], [2.0, 3.0], [-1.0, 0.5]]
    b = make("table", times=times, values=values)
    for ti, vi in zip(times, values):
        np.testing.assert_array_equal(evaluate(b, ti, symbolic=symbolic)["y"], vi)
    np.testing.assert_array_equal(evaluate(b, -3.0, symbolic=symbolic)["y"], values[0])
    np.testing.assert_array_equal(evaluate(b, 9.0, symbolic=symbolic)["y"], values[-1])
    np.testing.assert_allclose(evaluate(b, 0.25, symbolic=symbolic)["y"], [0.5, 0.5])


def test_table_repeated_time_is_a_right_continuous_jump(symbolic):
    b = make("table", times=[0, 1, 1, 2], values=[0, 1, 5, 6])
    np.testing.assert_allclose(evaluate(b, 1 - 1e-9, symbolic=symbolic)["y"], [1.0], atol=1e-8)
    assert evaluate(b, 1.0, symbolic=symbolic)["y"][0] == 5.0
    np.testing.assert_allclose(evaluate(b, 1.5, symbolic=symbolic)["y"], [5.5])


@st.composite
def tables(draw):
    n = draw(st.integers(2, 7))
    gaps = draw(st.lists(st.floats(0.01, 3), min_size=n - 1, max_size=n - 1))
    t0 = draw(st.floats(-5, 5))
    times = np.concatenate([[t0], t0 + np.cumsum(gaps)])
    values = draw(st.lists(st.floats(-100, 100), min_size=n, max_size=n))
    return times.tolist(), values


@FAST
@given(tab=tables(), frac=st.lists(st.floats(-0.2, 1.2), min_size=1, max_size=5))
def test_table_matches_numpy_interp(tab, frac):
    times, values = tab
    b = make("table", times=times, values=values)
    span = times[-1] - times[0]
    for f in frac:
        t = times[0] + f * span
        expect = np.interp(t, times, values)  # np.interp also holds beyond the ends
        np.testing.assert_allclose(evaluate(b, t)["y"], [expect], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(evaluate(b, t, symbolic=True)["y"], [expect], rtol=1e-9, atol=1e-9)
    for ti, vi in zip(times, values):
        assert evaluate(b, ti)["y"][0] == vi


# -- move -----------------------------------------------------------------------------------------
def _ref_profile(profile, s):
    """Independent reference: position, velocity, acceleration of the normalised profile."""
    if profile == "quintic":
        c = np.polynomial.Polynomial([0, 0, 0, 10, -15, 6])
        return c(s), c.deriv(1)(s), c.deriv(2)(s)
    return s - np.sin(2 * np.pi * s) / (2 * np.pi), 1 - np.cos(2 * np.pi * s), 2 * np.pi * np.sin(2 * np.pi * s)


@pytest.mark.parametrize("profile", ["cycloidal", "quintic"])
def test_move_matches_reference(profile, symbolic):
    start, end, t0, t1 = np.array([0.5, 1.0]), np.array([1.5, -2.0]), 1.0, 6.0
    b = make("move", start=start.tolist(), end=end.tolist(), t0=t0, t1=t1, profile=profile)
    T = t1 - t0
    for t in np.linspace(0, 8, 17):
        s = min(max((t - t0) / T, 0.0), 1.0)
        p, dp, ddp = _ref_profile(profile, s)
        inside = 0 < s < 1
        out = evaluate(b, t, symbolic=symbolic)
        np.testing.assert_allclose(out["y"], start + (end - start) * p, atol=1e-12)
        np.testing.assert_allclose(out["dy"], (end - start) * dp / T * inside, atol=1e-12)
        np.testing.assert_allclose(out["ddy"], (end - start) * ddp / T**2 * inside, atol=1e-12)


@pytest.mark.parametrize("profile", ["cycloidal", "quintic"])
def test_move_rests_at_both_ends(profile, symbolic):
    b = make("move", start=[0.5, 0.0], end=[1.5, 2.0], t0=0.0, t1=5.0, profile=profile)
    for t, pos in ((0.0, [0.5, 0.0]), (5.0, [1.5, 2.0]), (-1.0, [0.5, 0.0]), (7.0, [1.5, 2.0])):
        out = evaluate(b, t, symbolic=symbolic)
        np.testing.assert_allclose(out["y"], pos, atol=1e-15)
        np.testing.assert_allclose(out["dy"], [0, 0], atol=1e-15)
        np.testing.assert_allclose(out["ddy"], [0, 0], atol=1e-12)


@FAST
@given(profile=st.sampled_from(["cycloidal", "quintic"]), t=st.floats(-1, 25),
       T=st.floats(0.5, 4), extra=st.floats(0, 3), repeat=st.booleans())
def test_move_derivatives_are_numerical_derivatives(profile, t, T, extra, repeat):
    params = dict(start=[0.5, -1.0], end=[1.5, 2.0], t0=1.0, t1=1.0 + T, profile=profile)
    if repeat:
        params["repeat_period"] = 2 * T + extra
    b = make("move", **params)
    t_, h = ca.SX.sym("t"), 1e-5
    out = b.outputs(Context(t_, 0, None, None, {}, None, None))
    f = ca.Function("f", [t_], [out["y"], out["dy"], out["ddy"]])
    _, dy0, _ = (np.array(v).ravel() for v in f(t))
    yp, dyp, _ = (np.array(v).ravel() for v in f(t + h))
    ym, dym, _ = (np.array(v).ravel() for v in f(t - h))
    # Central differences. Across the ends of a move the jerk jumps (by at most 60 |D| / T^3),
    # which costs the difference of dy an error of order h times that jump.
    tol = 1e-6 + h * 100 * 3.0 / T**3
    np.testing.assert_allclose((yp - ym) / (2 * h), dy0, atol=tol)
    np.testing.assert_allclose((dyp - dym) / (2 * h), np.array(f(t)[2]).ravel(), atol=tol)


@pytest.mark.parametrize("profile", ["cycloidal", "quintic"])
def test_move_repeats_back_and_forth(profile, symbolic):
    start, end = np.array([0.5, 0.0]), np.array([1.5, 1.0])
    t0, T, P = 2.0, 3.0, 10.0
    b = make("move", start=start.tolist(), end=end.tolist(), t0=t0, t1=t0 + T, profile=profile, repeat_period=P)
    for tau in np.linspace(0, P, 21):
        s = min(tau / T, 1.0)
        s_back = min(max((tau - P / 2) / T, 0.0), 1.0)
        p, dp, _ = _ref_profile(profile, s if tau < P / 2 else s_back)
        if tau < P / 2:
            y, dy = start + (end - start) * p, (end - start) * dp / T * (s < 1)
        else:
            y, dy = end - (end - start) * p, -(end - start) * dp / T * (s_back < 1)
        for cycle in (0, 1, 2):
            out = evaluate(b, t0 + cycle * P + tau, symbolic=symbolic)
            np.testing.assert_allclose(out["y"], y, atol=1e-9)
            np.testing.assert_allclose(out["dy"], dy, atol=1e-9)
    np.testing.assert_allclose(evaluate(b, 0.0, symbolic=symbolic)["y"], start)  # before t0


def test_move_units():
    ports = {p.name: p.unit for p in make("move", start=0, end=1, t1=1, unit="m").output_ports()}
    assert ports == {"y": "m", "dy": "m/s", "ddy": "m/s^2"}


# -- white noise -----------------------------------------------------------------------------------
def test_white_noise_is_affine_in_the_draws(symbolic):
    b = make("white_noise", sample_time=8.0, mean=[1.0, -2.0, 0.0], variance=[0.5, 4.0, 0.0])
    assert type(b).TIME_DOMAIN == "discrete" and b.n_noise == 3
    w = np.array([0.3, -1.2, 2.0])
    expect = np.array([1.0, -2.0, 0.0]) + np.sqrt([0.5, 4.0, 0.0]) * w
    np.testing.assert_allclose(evaluate(b, 0.0, w=w, symbolic=symbolic)["y"], expect, rtol=1e-15)


def test_white_noise_statistics():
    b = make("white_noise", sample_time=1.0, mean=0.7, variance=0.5, size=2)
    w = ca.SX.sym("w", 2)
    f = ca.Function("f", [w], [b.outputs(Context(0, 0, None, None, {}, w, 1.0))["y"]]).map(20000)
    draws = np.random.default_rng(1).standard_normal((2, 20000))
    y = np.array(f(draws))
    np.testing.assert_allclose(y.mean(axis=1), 0.7, atol=0.02)
    np.testing.assert_allclose(y.var(axis=1), 0.5, rtol=0.05)


# -- bad parameters --------------------------------------------------------------------------------
@pytest.mark.parametrize("type_,params,name", [
    ("constant", {}, "value"),
    ("constant", {"value": [1.0, float("nan")]}, "value"),
    ("constant", {"value": [1.0, 2.0], "size": 3}, "value"),
    ("constant", {"value": 1.0, "size": 0}, "size"),
    ("constant", {"value": "one"}, "value"),
    ("constant", {"value": 1.0, "colour": 2}, "colour"),
    ("step", {"initial": [0, 0], "final": [1, 1, 1]}, "initial"),
    ("step", {"step_time": float("inf")}, "step_time"),
    ("ramp", {"slope": [], "initial": 0}, "slope"),
    ("sine", {"frequency": float("inf")}, "frequency"),
    ("square", {}, "period"),
    ("square", {"period": 0.0}, "period"),
    ("square", {"period": -1.0}, "period"),
    ("square", {"period": 1.0, "duty": 1.0}, "duty"),
    ("square", {"period": 1.0, "duty": 0.0}, "duty"),
    ("table", {"times": [0.0], "values": [1.0]}, "times"),
    ("table", {"times": [0.0, 2.0, 1.0], "values": [1, 2, 3]}, "times"),
    ("table", {"times": [0.0, 1.0, 1.0, 1.0], "values": [1, 2, 3, 4]}, "times"),
    ("table", {"times": [0.0, 1.0], "values": [1, 2, 3]}, "values"),
    ("table", {"times": [0.0, 1.0], "values": [[1, 2], [3]]}, "values"),
    ("table", {"times": [0.0, 1.0], "values": "x"}, "values"),
    ("table", {"times": [0.0, 1.0], "values": [0.0, float("inf")]}, "values"),
    ("move", {"start": 0, "end": 1, "t0": 1.0, "t1": 1.0}, "t1"),
    ("move", {"start": 0, "end": [1, 2, 3], "size": 2, "t1": 1.0}, "end"),
    ("move", {"start": 0, "end": 1, "t1": 1.0, "profile": "cubic"}, "profile"),
    ("move", {"start": 0, "end": 1, "t0": 0.0, "t1": 5.0, "repeat_period": 9.0}, "repeat_period"),
    ("move", {"start": 0, "end": 1}, "t1"),
    ("white_noise", {"variance": [1.0, -0.1]}, "variance"),
    ("white_noise", {"mean": [0.0, 0.0], "variance": [1.0, 1.0, 1.0]}, "mean"),
])
def test_bad_parameters(type_, params, name):
    with pytest.raises(ParameterError) as err:
        make(type_, **params)
    assert err.value.param == name
    assert f"'{name}'" in str(err.value)


def test_blocks_hold_no_shared_state():
    a = make("constant", value=[1.0, 2.0])
    b = make("constant", value=[3.0])
    assert a.v["value"] is not b.v["value"] and a.n == 2 and b.n == 1
