"""Tests of ``cylindrical_robot`` (seed Sec. 6.3.4) against closed-form solutions."""
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import coordsim.blocks  # noqa: F401
import coordsim.blocks.cylindrical  # noqa: F401  (registers cylindrical_robot)
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError


def make(**params):
    return REGISTRY["cylindrical_robot"].from_params("robot", params)


def functions(block):
    x, t1, t3 = ca.SX.sym("x", 4), ca.SX.sym("t1"), ca.SX.sym("t3")
    ctx = Context(0, 0, x, ca.SX(0, 1), {"tau1": t1, "tau3": t3}, ca.SX(0, 1), None)
    out = block.outputs(ctx)
    rhs = ca.Function("rhs", [x, t1, t3], [block.derivatives(ctx)])
    pos = ca.Function("pos", [x], [out["pos"]])
    return rhs, pos, out, (x, t1, t3)


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=30, deadline=None)
@given(st.floats(-5, 5, **finite), st.floats(-100, 100, **finite), st.floats(-1, 1, **finite),
       st.floats(0, 1.5, **finite), st.floats(-1, 1, **finite), st.floats(-1, 1, **finite))
def test_constant_inputs_match_the_analytic_solution(tau1, tau3, phi0, P0, dphi0, dP0):
    block = make(phi0=phi0, P0=P0, dphi0=dphi0, dP0=dP0)
    rhs, _, _, _ = functions(block)
    T = 1.7
    sol = solve_ivp(lambda t, x: np.array(rhs(x, tau1, tau3)).ravel(), (0.0, T), block.initial_cstate(),
                    method="RK45", rtol=1e-11, atol=1e-12)
    a_phi = 0.7027 * tau1               # Sec. 6.3.4: phi'' = 0.7027 tau1
    a_P = 0.1379 * tau3 + 8.7555        # Sec. 6.3.4: P'' = 0.1379 tau3 + 8.7555
    expected = [phi0 + dphi0 * T + a_phi * T**2 / 2, P0 + dP0 * T + a_P * T**2 / 2,
                dphi0 + a_phi * T, dP0 + a_P * T]
    np.testing.assert_allclose(sol.y[:, -1], expected, rtol=1e-8, atol=1e-8)


def test_coefficients_are_parameters():
    block = make(k_phi=2.0, k_P=0.5, a_P=-1.0)
    rhs, _, _, _ = functions(block)
    np.testing.assert_allclose(np.array(rhs([0.1, 0.2, 0.3, 0.4], 3.0, 4.0)).ravel(), [0.3, 0.4, 6.0, 1.0])


@pytest.mark.parametrize("base, base_angle", [((0.0, 0.0), 0.0), ((1.3, 0.0), 0.0), ((1.3, -0.4), math.pi)])
def test_cartesian_position_of_the_gripper(base, base_angle):
    block = make(base=list(base), base_angle=base_angle)
    _, pos, _, _ = functions(block)
    for phi, P in ((0.0, 0.5), (0.7, 1.1), (-2.0, 0.3)):
        ang = base_angle + phi
        expected = np.array(base) + P * np.array([math.cos(ang), math.sin(ang)])
        np.testing.assert_allclose(np.array(pos([phi, P, 0.0, 0.0])).ravel(), expected, atol=1e-14)


def test_ports_outputs_and_no_feedthrough():
    block = make(phi0=0.2, P0=0.8, dphi0=-0.1, dP0=0.05)
    assert block.n_cstate == 4 and block.TIME_DOMAIN == "continuous"
    np.testing.assert_array_equal(block.initial_cstate(), [0.2, 0.8, -0.1, 0.05])
    assert [(p.name, p.size) for p in block.input_ports()] == [("tau1", 1), ("tau3", 1)]
    assert [(p.name, p.size) for p in block.output_ports()] == [
        ("phi", 1), ("P", 1), ("dphi", 1), ("dP", 1), ("pos", 2)]
    _, _, out, (x, t1, t3) = functions(block)
    f = ca.Function("o", [x], [out["phi"], out["P"], out["dphi"], out["dP"]])
    np.testing.assert_allclose([float(v) for v in f([1.0, 2.0, 3.0, 4.0])], [1.0, 2.0, 3.0, 4.0])
    for expr in out.values():
        assert not ca.depends_on(expr, ca.vertcat(t1, t3))


def test_seed_pd_offset_nearly_cancels_the_constant_acceleration():
    """With the servo of Sec. 6.3.4 the -63.5 N offset leaves P'' = 0.1379(-63.5) + 8.7555 at rest."""
    block = make(P0=0.5)
    rhs, _, _, _ = functions(block)
    xdot = np.array(rhs(block.initial_cstate(), 0.0, -63.5)).ravel()
    assert abs(xdot[3]) < 2e-3 and xdot[3] != 0.0


@pytest.mark.parametrize("params, name", [
    (dict(k_phi=float("nan")), "k_phi"),
    (dict(base=[0.0, 0.0, 1.0]), "base"),
    (dict(P0="far"), "P0"),
    (dict(gain=1.0), "gain"),
])
def test_parameter_errors(params, name):
    with pytest.raises(ParameterError) as err:
        make(**params)
    assert err.value.param == name
