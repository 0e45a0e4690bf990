"""The expression-defined ``ode`` plant and ``expression`` source against analytic solutions."""
import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError


def ctx_for(x, u, t=0.0):
    return Context(t=t, k=0, x=x, z=ca.SX(0, 1), u=u, w=ca.SX(0, 1), dt=None)


def np1(v):
    return np.asarray(v, dtype=float).reshape(-1)


def ode(raw):
    return REGISTRY["ode"].from_params("plant", raw)


def oscillator(**extra):
    raw = {
        "states": ["x", "v"],
        "inputs": ["u"],
        "parameters": {"m": 2.0, "c": 0.8, "k": 18.0},
        "rhs": ["v", "(u - c*v - k*x) / m"],
        "outputs": {"pos": "x", "state_and_force": ["x", "v", "k*x + u"]},
        "x0": [1.0, 0.0],
    }
    raw.update(extra)
    return ode(raw)


def functions(block):
    t, x = ca.SX.sym("t"), ca.SX.sym("x", block.n_cstate)
    u = {p.name: ca.SX.sym(p.name, p.size) for p in block.input_ports()}
    c = ctx_for(x, u, t)
    ys = block.outputs(c)
    f = ca.Function("f", [t, x, *u.values()], [block.derivatives(c)])
    g = {k: ca.Function(k, [t, x, *u.values()], [y]) for k, y in ys.items()}
    return f, g, u


def test_damped_oscillator_matches_analytic_solution():
    b = oscillator()
    f, g, _ = functions(b)
    u0 = 4.5
    sol = solve_ivp(lambda t, x: np1(f(t, x, u0)), (0, 6), b.initial_cstate(), rtol=1e-11, atol=1e-12,
                    t_eval=np.linspace(0, 6, 61))
    m, c, k = 2.0, 0.8, 18.0
    # x'' + 2 zeta wn x' + wn^2 x = u/m, x(0) = 1, x'(0) = 0
    wn, zeta = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    wd, xs = wn * np.sqrt(1 - zeta**2), u0 / k
    A = 1.0 - xs
    B = zeta * wn * A / wd
    t = sol.t
    x_ref = xs + np.exp(-zeta * wn * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))
    np.testing.assert_allclose(sol.y[0], x_ref, atol=1e-8)
    pos = [float(g["pos"](ti, xi, u0)) for ti, xi in zip(t, sol.y.T)]
    np.testing.assert_allclose(pos, x_ref, atol=1e-8)
    y = np1(g["state_and_force"](0.0, [0.5, -1.0], u0))
    np.testing.assert_allclose(y, [0.5, -1.0, 18.0 * 0.5 + u0])


def test_ports_feedthrough_and_state():
    b = oscillator(units={"u": "N", "pos": "m"})
    assert [(p.name, p.size, p.unit) for p in b.input_ports()] == [("u", 1, "N")]
    assert [(p.name, p.size, p.unit) for p in b.output_ports()] == [("pos", 1, "m"), ("state_and_force", 3, "")]
    assert b.n_cstate == 2 and b.state_names() == ["x", "v"]
    np.testing.assert_array_equal(b.initial_cstate(), [1.0, 0.0])
    _, _, u = functions(b)
    x = ca.SX.sym("x", 2)
    ys = b.outputs(ctx_for(x, u))
    assert not ca.depends_on(ys["pos"], u["u"])
    assert ca.depends_on(ys["state_and_force"], u["u"])


def test_time_varying_rhs_vector_input_and_default_output():
    b = ode({"states": ["y", "z"], "inputs": {"w": 2}, "rhs": ["cos(t) + w[0]", "-y*w[1]"],
             "parameters": {"gain": [1.0, 3.0]}, "x0": [0.0, 1.0]})
    assert [(p.name, p.size) for p in b.input_ports()] == [("w", 2)]
    assert [(p.name, p.size) for p in b.output_ports()] == [("x", 2)]
    f, g, _ = functions(b)
    sol = solve_ivp(lambda t, x: np1(f(t, x, [0.0, 0.0])), (0, 2), b.initial_cstate(), rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(sol.y[0, -1], np.sin(2.0), atol=1e-9)
    np.testing.assert_allclose(np1(g["x"](0.3, [1.0, 2.0], [0, 0])), [1.0, 2.0])
    # numeric DM context works directly too
    d = b.derivatives(ctx_for(ca.DM([2.0, 1.0]), {"w": ca.DM([1.0, 0.5])}, 0.0))
    np.testing.assert_allclose(np1(d), [2.0, -1.0])


def test_vector_parameters_are_indexed():
    b = ode({"states": ["x"], "parameters": {"a": [2.0, -3.0]}, "rhs": ["a[0]*x + a[1]"]})
    np.testing.assert_allclose(np1(b.derivatives(ctx_for(ca.DM([1.0]), {}))), [-1.0])
    assert b.input_ports() == ()


@settings(max_examples=25, deadline=None)
@given(a=st.floats(-2, 2), x0=st.floats(-3, 3), tf=st.floats(0.1, 2.0))
def test_linear_scalar_ode_matches_exponential(a, x0, tf):
    b = ode({"states": ["x"], "parameters": {"a": a}, "rhs": ["a*x"], "x0": [x0]})
    f, _, _ = functions(b)
    sol = solve_ivp(lambda t, x: np1(f(t, x)), (0, tf), b.initial_cstate(), rtol=1e-11, atol=1e-12)
    assert sol.y[0, -1] == pytest.approx(x0 * np.exp(a * tf), rel=1e-7, abs=1e-9)


@pytest.mark.parametrize(
    "raw, param, fragment",
    [
        ({"states": [], "rhs": []}, "states", "non-empty list"),
        ({"states": ["x", "x"], "rhs": ["1", "1"]}, "states", "'x' is already declared as a state"),
        ({"states": ["t"], "rhs": ["1"]}, "states", "reserved for time"),
        ({"states": ["cos"], "rhs": ["1"]}, "states", "reserved"),
        ({"states": ["1x"], "rhs": ["1"]}, "states", "not a valid name"),
        ({"states": ["x"], "rhs": ["1", "2"]}, "rhs", "expects 1 expression"),
        ({"states": ["x"], "rhs": ["xx + 1"]}, "rhs", "unknown name 'xx' — did you mean 'x'?"),
        ({"states": ["x"], "rhs": ["x.real"]}, "rhs", "attribute access"),
        ({"states": ["x"], "rhs": ["__import__('os')"]}, "rhs", "unknown function '__import__'"),
        ({"states": ["x"], "rhs": ["u"], "inputs": {"u": 0}}, "inputs", "positive integer"),
        ({"states": ["x"], "rhs": ["u"], "inputs": {"x": 1}}, "inputs", "already declared as a state"),
        ({"states": ["x"], "rhs": ["u"], "inputs": 5}, "inputs", "list of names or a mapping"),
        ({"states": ["x"], "rhs": ["k"], "parameters": {"k": "big"}}, "parameters", "a number"),
        ({"states": ["x"], "rhs": ["k"], "parameters": [1]}, "parameters", "mapping"),
        ({"states": ["x"], "rhs": ["1"], "outputs": {"y": "x[1]"}}, "outputs", "port 'y', element 0"),
        ({"states": ["x"], "rhs": ["1"], "outputs": {"y": None}}, "outputs", "expression or a list"),
        ({"states": ["x"], "rhs": ["1"], "outputs": {"bad name": "x"}}, "outputs", "not a valid port"),
        ({"states": ["x"], "rhs": ["1"], "x0": [1.0, 2.0]}, "x0", "expects 1 numbers"),
        ({"states": ["x"], "rhs": ["1"], "units": {"nope": "m"}}, "units", "no port 'nope'"),
    ],
)
def test_ode_parameter_errors(raw, param, fragment):
    with pytest.raises(ParameterError) as err:
        ode(raw)
    assert fragment in str(err.value)
    assert err.value.param == param


def test_rhs_error_names_the_state_and_column():
    with pytest.raises(ParameterError) as err:
        ode({"states": ["pos", "vel"], "rhs": ["vel", "-k*pos"], "parameters": {"kk": 1.0}})
    assert str(err.value) == ("parameter 'rhs' (dvel/dt): expression '-k*pos', column 2: "
                              "unknown name 'k' — did you mean 'kk'?")


# ---------------------------------------------------------------------------------------------
# expression source
# ---------------------------------------------------------------------------------------------
def source(raw):
    return REGISTRY["expression"].from_params("src", raw)


def evaluate(block, t):
    return {k: np1(v) for k, v in block.outputs(ctx_for(ca.SX(0, 1), {}, ca.DM(t))).items()}


def test_joint_trajectory_and_its_derivatives():
    b = source({"outputs": {"qd": ["0.5*sin(t)", "0.3*cos(t)"]}, "derivatives": 2, "units": {"qd": "rad"}})
    assert [(p.name, p.size, p.unit) for p in b.output_ports()] == [
        ("qd", 2, "rad"), ("qd_dot", 2, "rad/s"), ("qd_ddot", 2, "rad/s^2")]
    assert b.input_ports() == () and b.n_cstate == 0 and b.n_dstate == 0
    for t in (0.0, 0.7, 2.5):
        y = evaluate(b, t)
        np.testing.assert_allclose(y["qd"], [0.5 * np.sin(t), 0.3 * np.cos(t)], atol=1e-15)
        np.testing.assert_allclose(y["qd_dot"], [0.5 * np.cos(t), -0.3 * np.sin(t)], atol=1e-15)
        np.testing.assert_allclose(y["qd_ddot"], [-0.5 * np.sin(t), -0.3 * np.cos(t)], atol=1e-15)


@settings(max_examples=30, deadline=None)
@given(coeffs=st.lists(st.floats(-3, 3), min_size=1, max_size=5), t=st.floats(-2, 2))
def test_polynomial_derivatives_match_numpy(coeffs, t):
    text = " + ".join(f"({c!r})*t**{len(coeffs) - 1 - i}" for i, c in enumerate(coeffs))
    b = source({"outputs": {"r": text}, "derivatives": 2})
    y = evaluate(b, t)
    poly = np.poly1d(coeffs)
    assert y["r"][0] == pytest.approx(poly(t), abs=1e-9)
    assert y["r_dot"][0] == pytest.approx(poly.deriv(1)(t), abs=1e-9)
    assert y["r_ddot"][0] == pytest.approx(poly.deriv(2)(t), abs=1e-9)


def test_symbolic_time_and_parameters_and_first_derivative_only():
    b = source({"outputs": "A*exp(-t/tau)", "parameters": {"A": 2.0, "tau": 0.5}, "derivatives": 1})
    assert [p.name for p in b.output_ports()] == ["y", "y_dot"]
    t = ca.SX.sym("time")
    y = b.outputs(ctx_for(ca.SX(0, 1), {}, t))
    f = ca.Function("f", [t], [y["y"], y["y_dot"]])
    v, d = f(0.25)
    assert float(v) == pytest.approx(2.0 * np.exp(-0.5))
    assert float(d) == pytest.approx(-4.0 * np.exp(-0.5))
    assert [p.name for p in source({"outputs": {"a": "1", "b": ["t", "2*t"]}}).output_ports()] == ["a", "b"]
    assert np1(evaluate(source({"outputs": {"c": "3"}, "derivatives": 2}), 1.0)["c_ddot"]) == [0.0]


@pytest.mark.parametrize(
    "raw, param, fragment",
    [
        ({"outputs": {"y": "sin(tt)"}}, "outputs", "unknown name 'tt' — did you mean 't'?"),
        ({"outputs": {"y": "t", "y_dot": "1"}, "derivatives": 1}, "outputs", "clashes"),
        ({"outputs": {"y": "t"}, "derivatives": 3}, "derivatives", "0, 1 or 2"),
        ({"outputs": {}}, "outputs", "mapping port name"),
        ({"outputs": {"y": "t"}, "parameters": {"t": 1.0}}, "parameters", "reserved for time"),
    ],
)
def test_expression_parameter_errors(raw, param, fragment):
    with pytest.raises(ParameterError) as err:
        source(raw)
    assert fragment in str(err.value)
    assert err.value.param == param


def test_any_block_and_signal_names_work():
    b = REGISTRY["ode"].from_params("robot-1 plant", {"states": ["a__b"], "inputs": ["x"], "rhs": ["x"],
                                                      "outputs": {"t_out": "a__b + x"}})
    np.testing.assert_allclose(np1(b.derivatives(ctx_for(ca.DM([0.0]), {"x": ca.DM(2.0)}))), [2.0])
    s = REGISTRY["expression"].from_params("ref.1", {"outputs": {"x": "t"}, "derivatives": 1})
    y = evaluate(s, 2.0)
    assert list(y) == ["x", "x_dot"] and y["x"][0] == 2.0 and y["x_dot"][0] == 1.0
