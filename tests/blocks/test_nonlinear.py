"""Unit and property tests of the nonlinear elements (coordsim.blocks.nonlinear)."""
import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.engine.block import Context
from coordsim.engine.blocktest import evaluate, make
from coordsim.engine.errors import ParameterError

FAST = settings(max_examples=50, deadline=None)
num = st.floats(-100, 100)


@pytest.fixture(params=[False, True], ids=["DM", "SX"])
def symbolic(request):
    return request.param


def compiled(block):
    """The block's y(u) as a ca.Function of an SX input (one build, many evaluations)."""
    u = ca.SX.sym("u", block.input_ports()[0].size)
    y = block.outputs(Context(0, 0, None, None, {"u": u}, None, None))["y"]
    f = ca.Function("f", [u], [y])
    return lambda v: np.array(f(np.atleast_1d(np.asarray(v, dtype=float)))).ravel()


# -- saturation ------------------------------------------------------------------------------------
def test_saturation_vector_bounds(symbolic):
    b = make("saturation", lower=[-1.0, 0.0, -np.inf], upper=[1.0, 2.0, 3.0])
    u = np.array([[-5.0, 5.0, -1e9], [0.3, 1.0, 2.9], [1.0, -0.0, 4.0]])
    for row in u:
        expect = np.clip(row, [-1.0, 0.0, -np.inf], [1.0, 2.0, 3.0])
        np.testing.assert_array_equal(evaluate(b, u={"u": row}, symbolic=symbolic)["y"], expect)
    assert make("saturation", lower=-2, upper=2, size=4).input_ports()[0].size == 4


@FAST
@given(lo=num, width=st.floats(0, 50), u=st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3))
def test_saturation_within_bounds_and_idempotent(lo, width, u):
    hi = lo + width
    f = compiled(make("saturation", lower=lo, upper=hi, size=3))
    y = f(u)
    assert np.all(y >= lo) and np.all(y <= hi)
    np.testing.assert_array_equal(f(y), y)
    np.testing.assert_array_equal(y, np.clip(u, lo, hi))


# -- dead zone -------------------------------------------------------------------------------------
def test_dead_zone_pass_and_shift(symbolic):
    u = np.array([-3.0, -2.0, -1.0, 0.0, 0.5, 1.0, 2.0])
    passed = make("dead_zone", lower=-2.0, upper=1.0)
    shifted = make("dead_zone", lower=-2.0, upper=1.0, mode="shift")
    for x in u:
        inside = -2.0 < x < 1.0
        assert evaluate(passed, u={"u": x}, symbolic=symbolic)["y"][0] == (0.0 if inside else x)
        ref = x - 1.0 if x >= 1.0 else (x + 2.0 if x <= -2.0 else 0.0)
        assert evaluate(shifted, u={"u": x}, symbolic=symbolic)["y"][0] == ref


def test_dead_zone_width_vector(symbolic):
    b = make("dead_zone", width=[1.0, 0.0, 2.0])
    y = evaluate(b, u={"u": [0.999, 0.0, -2.0]}, symbolic=symbolic)["y"]
    np.testing.assert_array_equal(y, [0.0, 0.0, -2.0])  # edge -2 passes (|u| >= width)
    y = evaluate(make("dead_zone", width=[1.0, 0.0, 2.0], mode="shift"), u={"u": [1.5, -0.3, -2.5]},
                 symbolic=symbolic)["y"]
    np.testing.assert_allclose(y, [0.5, -0.3, -0.5])


@st.composite
def bands(draw):
    lo = draw(st.floats(-20, 20))
    return lo, lo + draw(st.floats(0, 20))


@FAST
@given(band=bands(), u=num, mode=st.sampled_from(["pass", "shift"]))
def test_dead_zone_properties(band, u, mode):
    lo, hi = band
    f = compiled(make("dead_zone", lower=lo, upper=hi, mode=mode))
    y = f(u)[0]
    if lo < u < hi:
        assert y == 0.0
    elif mode == "pass":
        assert y == u
    else:
        assert y == pytest.approx(u - (hi if u >= hi else lo), abs=1e-12)
        # shift mode is continuous: no jump at the edges
        for edge in (lo, hi):
            assert abs(f(edge)[0]) <= 1e-12


# -- dead zone and saturation, seed Eq. (7.22) -----------------------------------------------------
def eq_7_22(u, dead_zone, u_min, u_max):
    """Eq. (7.22) transcribed case by case, in the printed order."""
    big = np.abs(u) >= dead_zone
    return np.select(
        [big & (u_min > u), np.abs(u) < dead_zone, big & (u_min <= u) & (u <= u_max), big & (u > u_max)],
        [u_min, 0.0, u, u_max],
    )


def test_eq_7_22_seed_values(symbolic):
    b = make("dead_zone_saturation", dead_zone=5.0, u_min=-10.0, u_max=10.0)
    for x in (-20.0, -10.0, -7.0, -5.0, -4.999, 0.0, 3.0, 4.999, 5.0, 6.0, 10.0, 10.5):
        expect = eq_7_22(np.array([x]), 5.0, -10.0, 10.0)
        np.testing.assert_array_equal(evaluate(b, u={"u": x}, symbolic=symbolic)["y"], expect)
    # at |u| = dead_zone the input passes; just inside it is zeroed
    assert evaluate(b, u={"u": 5.0}, symbolic=symbolic)["y"][0] == 5.0
    assert evaluate(b, u={"u": -5.0}, symbolic=symbolic)["y"][0] == -5.0
    assert evaluate(b, u={"u": np.nextafter(5.0, 0)}, symbolic=symbolic)["y"][0] == 0.0


@st.composite
def actuators(draw):
    u_min = draw(st.floats(-50, 50))
    u_max = u_min + draw(st.floats(0, 50))
    return draw(st.floats(0, 60)), u_min, u_max


@FAST
@given(act=actuators(), u=st.lists(st.floats(-200, 200), min_size=2, max_size=2))
def test_eq_7_22_matches_transcription(act, u):
    dz, lo, hi = act
    y = compiled(make("dead_zone_saturation", dead_zone=dz, u_min=lo, u_max=hi, size=2))(u)
    np.testing.assert_array_equal(y, eq_7_22(np.array(u), dz, lo, hi))


@FAST
@given(act=actuators(), u=st.floats(-200, 200))
def test_eq_7_22_is_dead_zone_then_saturation(act, u):
    dz, lo, hi = act
    assume(lo <= 0 <= hi)  # sat(0) = 0 is what makes the composition exact
    seed = compiled(make("dead_zone_saturation", dead_zone=dz, u_min=lo, u_max=hi))(u)
    dead = compiled(make("dead_zone", width=dz, mode="pass"))(u)
    composed = compiled(make("saturation", lower=lo, upper=hi))(dead)
    np.testing.assert_array_equal(seed, composed)


def test_eq_7_22_differs_from_composition_when_zero_is_outside_the_limits():
    seed = compiled(make("dead_zone_saturation", dead_zone=0.5, u_min=1.0, u_max=2.0))(0.2)
    composed = compiled(make("saturation", lower=1.0, upper=2.0))(compiled(make("dead_zone", width=0.5))(0.2))
    assert seed[0] == 0.0 and composed[0] == 1.0


# -- bad parameters --------------------------------------------------------------------------------
@pytest.mark.parametrize("type_,params,name", [
    ("saturation", {"upper": 1.0}, "lower"),
    ("saturation", {"lower": [0.0, 2.0], "upper": [1.0, 1.0]}, "upper"),
    ("saturation", {"lower": [0.0, 0.0], "upper": [1.0, 1.0, 1.0]}, "lower"),
    ("saturation", {"lower": float("nan"), "upper": 1.0}, "lower"),
    ("saturation", {"lower": 0.0, "upper": [1.0, 2.0], "size": 3}, "upper"),
    ("dead_zone", {}, "lower"),
    ("dead_zone", {"lower": -1.0}, "upper"),
    ("dead_zone", {"width": 1.0, "upper": 1.0}, "width"),
    ("dead_zone", {"width": -1.0}, "width"),
    ("dead_zone", {"lower": 1.0, "upper": -1.0}, "upper"),
    ("dead_zone", {"width": 1.0, "mode": "simulink"}, "mode"),
    ("dead_zone_saturation", {"dead_zone": -5.0, "u_min": -10.0, "u_max": 10.0}, "dead_zone"),
    ("dead_zone_saturation", {"dead_zone": 5.0, "u_min": 10.0, "u_max": -10.0}, "u_max"),
    ("dead_zone_saturation", {"dead_zone": 5.0, "u_min": -10.0}, "u_max"),
    ("dead_zone_saturation", {"dead_zone": "five", "u_min": -10.0, "u_max": 10.0}, "dead_zone"),
])
def test_bad_parameters(type_, params, name):
    with pytest.raises(ParameterError) as err:
        make(type_, **params)
    assert err.value.param == name
    assert f"'{name}'" in str(err.value)
