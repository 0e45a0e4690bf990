"""Knowledge-based controller (seed Ch. 3.2-3.4) and its worst-case iteration count (Eq. 8.23).

The masked, unrolled CasADi search is compared with a plain-Python reading of the rules,
with bisection, with the analytic correction of a linear predictor, and with the bound.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.blocks.kbc import (BOUND_HIT, CONVERGED, INACTIVE, RESOLUTION, SEARCH_LIMIT, UNROLL_END,
                                 eq_8_23, search_iteration_bound, tree_search)
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError


def reference_search(pred, target, a0, b0, c0, K, eps, delta, max_iter, direction=1.0, expand=0.0, max_exp=0):
    """The production rules of Ch. 3.3 read step by step with Python control flow."""
    a, b, c = a0, b0, c0
    lo, hi = a0, b0
    lo_end = hi_end = True
    e = pred(c, 0) - target
    best = (abs(e), c, e)
    trace = []
    n = n_exp = 0
    if abs(e) <= eps:
        return dict(c=c, e=e, iterations=0, status=CONVERGED, trace=trace)
    while True:
        if direction * e < 0:       # predicted output too low: increase c, keep [c, b]
            a, c_new = c, b - (b - c) * K
            lo_end = False
        else:                       # too high: decrease c, keep [a, c]
            b, c_new = c, a + (c - a) * K
            hi_end = False
        step = abs(c_new - c)
        c = c_new
        n += 1
        e = pred(c, n) - target
        trace.append(c)
        if abs(e) < best[0]:
            best = (abs(e), c, e)
        if abs(e) <= eps:
            return dict(c=c, e=e, iterations=n, status=CONVERGED, trace=trace)
        pushing_up = direction * e < 0
        bound_hit = step <= delta and ((pushing_up and hi_end) or (not pushing_up and lo_end))
        if bound_hit and n_exp < max_exp:
            if n >= max_iter:       # an expansion is due but no iteration is left
                return dict(c=best[1], e=best[2], iterations=n, status=SEARCH_LIMIT, trace=trace)
            n_exp += 1
            if pushing_up:
                hi += expand * (b0 - a0)
                b = hi
            else:
                lo -= expand * (b0 - a0)
                a = lo
            continue
        if bound_hit:
            return dict(c=best[1], e=best[2], iterations=n, status=BOUND_HIT, trace=trace)
        if step <= delta:
            return dict(c=best[1], e=best[2], iterations=n, status=RESOLUTION, trace=trace)
        if n >= max_iter:
            return dict(c=best[1], e=best[2], iterations=n, status=SEARCH_LIMIT, trace=trace)


def run_tree(pred, target, **kw):
    n_unroll = kw.pop("n_unroll")
    r = tree_search(pred, ca.DM(target), n_unroll=n_unroll, **kw)
    trace = [float(c) for c, active in r["trace"] if float(active)]
    return dict(c=float(r["c"]), e=float(r["e"]), iterations=int(float(r["iterations"])),
                status=int(float(r["status"])), trace=trace)


def kbc_block(**params):
    base = dict(a0=-5.0, b0=5.0, epsilon=1e-3, delta=1e-4)
    base.update(params)
    return REGISTRY["kbc"].from_params("kbc", base, 0.01)


def compile_block(blk):
    z = ca.SX.sym("z", blk.n_dstate)
    t = ca.SX.sym("t")
    u = {p.name: ca.SX.sym(p.name, p.size) for p in blk.input_ports()}
    ctx = Context(t, t, ca.SX(0, 1), z, u, ca.SX(0, 1), blk.sample_time)
    out = blk.outputs(ctx)
    outs = [ca.SX(out[p.name]) for p in blk.output_ports()]
    zn = ca.SX(blk.update(ctx)) if blk.n_dstate else ca.SX(0, 1)
    F = ca.Function("kbc", [z, t] + [u[p.name] for p in blk.input_ports()], outs + [zn])
    # called without a state when the block has none; returns outputs (+ next state if any)
    return lambda zz, tt, *ins: F(zz, tt, *ins)[:len(outs) + (1 if blk.n_dstate else 0)]


# ---------------------------------------------------------------------------------------
# Eq. 8.23


def test_eq_8_23_seed_example():
    """Ch. 8: a0 = -5, b0 = 5, c0 = 0, K = 0.5, delta = 0.001 -> 13 iterations."""
    assert eq_8_23(-5.0, 5.0, 0.001) == 13
    assert search_iteration_bound(-5.0, 5.0, 0.0, 0.5, 0.001) == 13


@settings(max_examples=200, deadline=None)
@given(w=st.floats(0.01, 1e3), ratio=st.floats(4.0, 1e7))
def test_general_bound_reduces_to_eq_8_23_for_bisection(w, ratio):
    delta = w / ratio
    assume(abs(math.log2(ratio) - round(math.log2(ratio))) > 1e-9)   # not on a power of two
    assert search_iteration_bound(-w / 2, w / 2, 0.0, 0.5, delta) == eq_8_23(-w / 2, w / 2, delta)


@pytest.mark.parametrize("target_c", [1.2345678, -3.3333, 4.99, 7.5, -12.0])
def test_bisection_worst_case_takes_exactly_eq_8_23_iterations(target_c):
    """With an unreachable tolerance the K = 0.5 search stops exactly at the Eq. 8.23 count."""
    a0, b0, delta = -5.0, 5.0, 1e-3
    n = eq_8_23(a0, b0, delta)
    r = run_tree(lambda c, i: 2.0 * c, 2.0 * target_c, a0=a0, b0=b0, c0=0.0, K=0.5, epsilon=1e-15,
                 delta=delta, max_iter=100, n_unroll=n)
    assert r["iterations"] == n
    inside = a0 < target_c < b0
    assert r["status"] == (RESOLUTION if inside else BOUND_HIT)
    if inside:
        assert abs(r["c"] - target_c) <= 2 * delta
    else:
        assert abs(r["c"] - np.clip(target_c, a0, b0)) <= 2 * delta


def test_k_half_is_bisection():
    a0, b0, cstar = -5.0, 5.0, 1.7
    r = run_tree(lambda c, i: 3.0 * c - 1.0, 3.0 * cstar - 1.0, a0=a0, b0=b0, c0=0.0, K=0.5, epsilon=1e-12,
                 delta=1e-4, max_iter=100, n_unroll=30)
    lo, hi, mids = a0, b0, []
    c = 0.0
    for _ in range(len(r["trace"])):
        if c < cstar:
            lo = c
        else:
            hi = c
        c = 0.5 * (lo + hi)
        mids.append(c)
    np.testing.assert_allclose(r["trace"], mids, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------
# the rules, step by step

linear_case = dict(
    g=st.floats(0.05, 20.0) | st.floats(-20.0, -0.05),
    cstar=st.floats(-30.0, 30.0),
    width=st.floats(0.5, 40.0),
    lam=st.floats(0.05, 0.95),
    K=st.floats(0.1, 0.9),
    eps=st.floats(1e-6, 1.0),
    delta=st.floats(1e-4, 0.1),
)


@settings(max_examples=150, deadline=None)
@given(max_iter=st.integers(1, 80), expand=st.floats(0.2, 2.0), max_exp=st.integers(0, 2), **linear_case)
def test_search_follows_the_rules_step_by_step(g, cstar, width, lam, K, eps, delta, max_iter, expand, max_exp):
    a0 = -lam * width
    b0 = a0 + width
    pred = lambda c, i: 1.0 + g * (c - cstar)        # noqa: E731
    direction = 1.0 if g > 0 else -1.0
    bound = search_iteration_bound(a0, b0, 0.0, K, delta, expand, max_exp)
    kw = dict(a0=a0, b0=b0, c0=0.0, K=K, epsilon=eps, delta=delta, max_iter=max_iter, direction=direction)
    ref = reference_search(pred, 1.0, a0, b0, 0.0, K, eps, delta, max_iter, direction, expand, max_exp)
    got = run_tree(pred, 1.0, n_unroll=min(max_iter, bound), expand=expand, max_expansions=max_exp, **kw)
    assert got["status"] == ref["status"]
    assert got["iterations"] == ref["iterations"]
    np.testing.assert_allclose(got["trace"], ref["trace"], rtol=0, atol=1e-12)
    assert got["c"] == pytest.approx(ref["c"], abs=1e-12)
    assert got["iterations"] <= min(max_iter, bound)
    assert got["status"] != UNROLL_END


@settings(max_examples=60, deadline=None)
@given(g=linear_case["g"], frac=st.floats(0.001, 0.999), width=linear_case["width"], lam=linear_case["lam"],
       K=linear_case["K"], delta=linear_case["delta"], slack=st.floats(1.0, 100.0))
def test_search_finds_the_analytic_correction_within_bound(g, frac, width, lam, K, delta, slack):
    """A linear predictor y^(c) = y0 + g c: the correction is c* = (y_d(k+d) - y0) / g."""
    a0 = -lam * width
    b0 = a0 + width
    cstar = a0 + frac * width
    eps = slack * abs(g) * delta / (1.0 - K)     # reachable before the resolution rule fires
    y0, target = 0.7, 0.7 + g * cstar
    bound = search_iteration_bound(a0, b0, 0.0, K, delta)
    r = run_tree(lambda c, i: y0 + g * c, target, a0=a0, b0=b0, c0=0.0, K=K, epsilon=eps, delta=delta,
                 max_iter=10 ** 6, n_unroll=bound, direction=1.0 if g > 0 else -1.0)
    assert r["status"] == CONVERGED
    assert abs(r["e"]) <= eps
    assert abs(r["c"] - cstar) <= eps / abs(g) * (1 + 1e-9)
    assert r["iterations"] <= bound


@settings(max_examples=60, deadline=None)
@given(**linear_case)
def test_iterations_never_exceed_the_bound(g, cstar, width, lam, K, eps, delta):
    a0 = -lam * width
    b0 = a0 + width
    bound = search_iteration_bound(a0, b0, 0.0, K, delta)
    r = run_tree(lambda c, i: g * (c - cstar), 0.0, a0=a0, b0=b0, c0=0.0, K=K, epsilon=eps, delta=delta,
                 max_iter=10 ** 6, n_unroll=bound + 3, direction=1.0 if g > 0 else -1.0)
    assert r["iterations"] <= bound
    assert r["status"] in (CONVERGED, BOUND_HIT, RESOLUTION)


@settings(max_examples=60, deadline=None)
@given(g=linear_case["g"], cstar=linear_case["cstar"], half=st.floats(0.1, 50.0), eps=linear_case["eps"],
       ratio=st.floats(4.0, 1e6))
def test_bisection_never_exceeds_eq_8_23(g, cstar, half, eps, ratio):
    delta = 2 * half / ratio
    n = eq_8_23(-half, half, delta)
    r = run_tree(lambda c, i: g * (c - cstar), 0.0, a0=-half, b0=half, c0=0.0, K=0.5, epsilon=eps,
                 delta=delta, max_iter=10 ** 6, n_unroll=n + 3, direction=1.0 if g > 0 else -1.0)
    assert r["iterations"] <= n


def test_bound_hit_expands_or_stops():
    pred = lambda c, i: c      # noqa: E731
    stop = run_tree(pred, 7.0, a0=-5.0, b0=5.0, c0=0.0, K=0.5, epsilon=1e-3, delta=1e-4, max_iter=200,
                    n_unroll=search_iteration_bound(-5, 5, 0, 0.5, 1e-4))
    assert stop["status"] == BOUND_HIT and stop["c"] == pytest.approx(5.0, abs=1e-3)
    n = search_iteration_bound(-5, 5, 0, 0.5, 1e-4, expand=1.0, max_expansions=1)
    grow = run_tree(pred, 7.0, a0=-5.0, b0=5.0, c0=0.0, K=0.5, epsilon=1e-3, delta=1e-4, max_iter=200,
                    n_unroll=n, expand=1.0, max_expansions=1)
    assert grow["status"] == CONVERGED and grow["c"] == pytest.approx(7.0, abs=1e-3)
    assert grow["iterations"] <= n


# ---------------------------------------------------------------------------------------
# the block


def test_block_affine_correction_and_outputs():
    blk = kbc_block(prediction="affine", epsilon=1e-4, delta=1e-6)
    F = compile_block(blk)
    y_d, y_d_ahead, y0, g = 2.0, 3.0, 2.2, 0.8          # c* = (3 - 2.2) / 0.8 = 1
    y_r, c, it, status, e_hat = F(ca.DM(0, 1), 1.0, y_d, y_d_ahead, y0, g)
    assert float(c) == pytest.approx(1.0, abs=1e-4 / 0.8)
    assert float(y_r) == pytest.approx(y_d + float(c))
    assert int(status) == CONVERGED and abs(float(e_hat)) <= 1e-4
    assert 0 < int(it) <= blk.iteration_bound


def test_block_ratio_prediction_eq_3_14():
    """y^i = y^0 (y_d + c) / y_d K_m: the fixed point is c = y_d (y_d(k+d) / (y^0 K_m) - 1)."""
    blk = kbc_block(prediction="ratio", K_m=0.9, epsilon=1e-5, delta=1e-7)
    F = compile_block(blk)
    y_d, y_d_ahead, y0 = 4.0, 4.5, 4.2
    y_r, c, it, status, e_hat = F(ca.DM(0, 1), 0.0, y_d, y_d_ahead, y0)
    cstar = y_d * (y_d_ahead / (y0 * 0.9) - 1.0)
    assert int(status) == CONVERGED
    assert float(c) == pytest.approx(cstar, abs=1e-5 * y_d / (y0 * 0.9) * 1.01)


def test_block_search_limit_adapts_K_towards_half():
    blk = kbc_block(prediction="affine", K=0.9, max_iter=3, k_adapt=0.5)
    assert blk.n_dstate == 1 and blk.n_unroll == 3
    F = compile_block(blk)
    y_r, c, it, status, e_hat, K_next = F(0.9, 0.0, 0.0, 1.0, 0.0, 0.3)
    assert int(status) == SEARCH_LIMIT and int(it) == 3
    assert float(K_next) == pytest.approx(0.7)
    *_, K_same = F(0.9, 0.0, 0.0, 0.0, 0.0, 0.3)         # already on target: K unchanged
    assert float(K_same) == pytest.approx(0.9)


def test_block_direction_decreasing():
    blk = kbc_block(prediction="affine", direction="decreasing", epsilon=1e-4, delta=1e-6)
    F = compile_block(blk)
    y_r, c, it, status, e_hat = F(ca.DM(0, 1), 0.0, 0.0, 1.0, 0.0, -0.5)
    assert int(status) == CONVERGED and float(c) == pytest.approx(-2.0, abs=1e-3)


@pytest.mark.parametrize("g", [0.8, -0.5, -0.393])
def test_block_direction_from_gain_follows_the_sign_of_the_sensitivity(g):
    """With the gain's sign taken at each sample the search reaches c* = (target - y0) / g for
    either sign; a fixed 'increasing' runs to a bound when g < 0."""
    blk = kbc_block(prediction="affine", direction="from_gain", epsilon=1e-4, delta=1e-6)
    F = compile_block(blk)
    y0, target = 0.0, 1.0
    _, c, _, status, _ = F(ca.DM(0, 1), 0.0, 0.0, target, y0, g)
    assert int(status) == CONVERGED and float(c) == pytest.approx((target - y0) / g, abs=1e-3)
    if g < 0:
        fixed = compile_block(kbc_block(prediction="affine", epsilon=1e-4, delta=1e-6))
        _, c_fixed, _, status_fixed, _ = fixed(ca.DM(0, 1), 0.0, 0.0, target, y0, g)
        # it searched c > 0, the wrong way, and kept its best: the root, far from c*
        assert int(status_fixed) != CONVERGED and abs(float(c_fixed) - (target - y0) / g) > 1.0


def test_direction_from_gain_needs_the_affine_prediction():
    with pytest.raises(ParameterError, match="'from_gain' needs prediction: affine"):
        kbc_block(prediction="ratio", direction="from_gain")


def test_block_start_time_and_channels():
    blk = kbc_block(prediction="affine", size=2, start_time=1.0)
    F = compile_block(blk)
    y_r, c, it, status, e_hat = F(ca.DM(0, 1), 0.5, [1.0, 2.0], [1.5, 2.5], [1.0, 2.0], [1.0, 1.0])
    np.testing.assert_array_equal(np.array(c).ravel(), [0.0, 0.0])
    np.testing.assert_array_equal(np.array(status).ravel(), [INACTIVE] * 2)
    np.testing.assert_allclose(np.array(e_hat).ravel(), [-0.5, -0.5])
    y_r, c, it, status, e_hat = F(ca.DM(0, 1), 1.0, [1.0, 2.0], [1.5, 1.0], [1.0, 2.0], [1.0, 2.0])
    np.testing.assert_allclose(np.array(c).ravel(), [0.5, -0.5], atol=1e-3)


@settings(max_examples=60, deadline=None)
@given(y0=st.floats(-10, 10), target=st.floats(-10, 10), g=st.floats(-5, 5), yd=st.floats(-10, 10))
def test_compiled_block_iterations_within_bound(y0, target, g, yd):
    F, blk = _compiled_affine()
    for args in ((yd, target, y0, g),):
        y_r, c, it, status, e_hat = F(ca.DM(0, 1), 0.0, *args)
        assert int(it) <= blk.iteration_bound
        assert int(status) != UNROLL_END
        assert blk.p["a0"] <= float(c) <= blk.p["b0"]


_CACHE = {}


def _compiled_affine():
    if "affine" not in _CACHE:
        blk = kbc_block(prediction="affine", K=0.3, delta=1e-3, max_iter=100)
        _CACHE["affine"] = (compile_block(blk), blk)
    return _CACHE["affine"]


def test_block_parameter_errors():
    with pytest.raises(ParameterError, match="'K'"):
        kbc_block(K=1.0)
    with pytest.raises(ParameterError, match="'b0'"):
        kbc_block(a0=1.0, b0=0.5)
    with pytest.raises(ParameterError, match="'c0'"):
        kbc_block(c0=6.0)
    with pytest.raises(ParameterError, match="'epsilon'"):
        kbc_block(epsilon=0.0)
    with pytest.raises(ParameterError, match="'k_adapt'"):
        kbc_block(k_adapt=2.0)
    with pytest.raises(ParameterError, match="'prediction'"):
        kbc_block(prediction="quadratic")
