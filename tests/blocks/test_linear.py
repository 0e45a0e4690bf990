"""Linear blocks: discrete_tf, discrete_ss, armax, unit_delay, delay, state_space, transfer_function.

Discrete blocks are run without the engine: their outputs and update are compiled into CasADi
Functions of SX symbols and iterated in Python (outputs at hit k, then the state update), and
compared with independent references (scipy, python-control, hand-written recursions).
"""
from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError


def make(type_name, raw, sample_time=None):
    return REGISTRY[type_name].from_params("blk", raw, sample_time)


class DiscreteRunner:
    """Iterate a discrete block: y(k) = g(z(k), u(k), w(k)); z(k+1) = F(z(k), u(k), w(k))."""

    def __init__(self, block, dt=1.0):
        self.block = block
        self.ins = block.input_ports()
        self.outs = block.output_ports()
        z = ca.SX.sym("z", block.n_dstate)
        u = {p.name: ca.SX.sym(p.name, p.size) for p in self.ins}
        w = ca.SX.sym("w", block.n_noise)
        ctx = Context(t=ca.SX.sym("t"), k=ca.SX.sym("k"), x=ca.SX(0, 1), z=z, u=u, w=w, dt=dt)
        y = block.outputs(ctx)
        znext = block.update(ctx) if block.n_dstate else ca.SX(0, 1)
        self.u_sym = u
        self.y_expr = y
        self.f = ca.Function("step", [z, *u.values(), w], [*(y[p.name] for p in self.outs), znext])

    def feedthrough(self, inp, out):
        return bool(ca.depends_on(self.y_expr[out], self.u_sym[inp]))

    def run(self, inputs, n_steps, w=None, z0=None):
        """inputs: port -> array (n_steps, size) or (n_steps,); returns port -> (n_steps, size)."""
        z = self.block.initial_dstate() if z0 is None else np.asarray(z0, float)
        w = np.zeros((n_steps, self.block.n_noise)) if w is None else np.asarray(w, float).reshape(n_steps, -1)
        seqs = {p.name: np.asarray(inputs[p.name], float).reshape(n_steps, p.size) for p in self.ins}
        res = {p.name: np.zeros((n_steps, p.size)) for p in self.outs}
        for k in range(n_steps):
            out = self.f(z, *(seqs[p.name][k] for p in self.ins), w[k])
            for p, v in zip(self.outs, out[:-1]):
                res[p.name][k] = np.asarray(v).ravel()
            z = np.asarray(out[-1]).ravel()
        return res


def realisation(block):
    """(A, B, C, D) of a continuous linear block, from Jacobians of its symbolic equations."""
    x = ca.SX.sym("x", block.n_cstate)
    u = ca.SX.sym("u", block.input_ports()[0].size)
    ctx = Context(t=0, k=0, x=x, z=ca.SX(0, 1), u={"u": u}, w=ca.SX(0, 1), dt=None)
    xdot = block.derivatives(ctx)
    y = block.outputs(ctx)["y"]
    f = ca.Function("lin", [x, u], [ca.jacobian(xdot, x), ca.jacobian(xdot, u), ca.jacobian(y, x), ca.jacobian(y, u)])
    n, m, q = block.n_cstate, u.numel(), block.output_ports()[0].size
    return [np.asarray(v).reshape(s) for v, s in zip(
        f(np.zeros(n), np.zeros(m)), [(n, n), (n, m), (q, n), (q, m)])]


def freq_resp_ss(A, B, C, D, s):
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D if A.size else D


RNG = np.random.default_rng(7)


# -- discrete_tf ----------------------------------------------------------------------------
TF_CASES = [
    ([0.0, 0.5], [1.0, -0.8]),                      # strictly proper first order
    ([1.0, -0.3, 0.2], [1.0, -1.2, 0.5]),           # biproper, direct feedthrough
    ([0.0, 0.1, 0.2, 0.05], [2.0, -0.6]),           # numerator longer than denominator; den[0] != 1
    ([3.0], [1.0]),                                 # static gain
    ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),             # two-sample delay (trailing zeros in den)
]


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # leading zeros of num in z
@pytest.mark.parametrize("num,den", TF_CASES)
def test_discrete_tf_matches_dlsim(num, den):
    n = max(len(num), len(den))
    # coefficient lists in z^-1 of equal length are the coefficient lists in z of the same degree
    num_z = np.pad(num, (0, n - len(num)))
    den_z = np.pad(den, (0, n - len(den)))
    u = RNG.normal(size=40)
    _, y_ref = scipy.signal.dlsim((num_z, den_z, 1.0), u)
    y = DiscreteRunner(make("discrete_tf", {"num": num, "den": den}, 1.0)).run({"u": u}, 40)["y"]
    np.testing.assert_allclose(y[:, 0], y_ref[:, 0], atol=1e-12)


def test_discrete_tf_feedthrough_only_when_num0_nonzero():
    assert not DiscreteRunner(make("discrete_tf", {"num": [0, 1], "den": [1, -0.5]}, 1.0)).feedthrough("u", "y")
    assert DiscreteRunner(make("discrete_tf", {"num": [0.2, 1], "den": [1, -0.5]}, 1.0)).feedthrough("u", "y")


def test_discrete_tf_initial_input_is_equilibrium():
    num, den = [0.0, 0.4, 0.1], [1.0, -1.1, 0.3]
    blk = make("discrete_tf", {"num": num, "den": den, "initial_input": 2.5}, 1.0)
    y = DiscreteRunner(blk).run({"u": np.full(15, 2.5)}, 15)["y"][:, 0]
    np.testing.assert_allclose(y, np.sum(num) / np.sum(den) * 2.5, rtol=1e-12)


def test_discrete_tf_rejects_bad_parameters():
    with pytest.raises(ParameterError) as exc:
        make("discrete_tf", {"num": [1], "den": [0, 1]}, 1.0)
    assert exc.value.param == "den"
    with pytest.raises(ParameterError) as exc:
        make("discrete_tf", {"num": [0, 1], "den": [1, -1], "initial_input": 1.0}, 1.0)
    assert exc.value.param == "initial_input"
    with pytest.raises(ParameterError) as exc:
        make("discrete_tf", {"num": "abc", "den": [1]}, 1.0)
    assert exc.value.param == "num"


# -- discrete_ss ----------------------------------------------------------------------------
def _stable_matrix(rng, n, radius=0.9):
    A = rng.normal(size=(n, n))
    return A * radius / max(abs(np.linalg.eigvals(A)))


def test_discrete_ss_matches_control_forced_response():
    rng = np.random.default_rng(3)
    A = _stable_matrix(rng, 3)
    B, C, D = rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), rng.normal(size=(2, 2))
    x0 = rng.normal(size=3)
    U = rng.normal(size=(2, 30))
    ref = control.forced_response(control.ss(A, B, C, D, 1.0), T=np.arange(30), U=U, X0=x0)
    blk = make("discrete_ss", {"A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(),
                               "x0": x0.tolist()}, 0.5)
    assert blk.input_ports()[0].size == 2 and blk.output_ports()[0].size == 2
    y = DiscreteRunner(blk).run({"u": U.T}, 30)["y"]
    np.testing.assert_allclose(y, np.asarray(ref.outputs).T, atol=1e-10)


def test_discrete_ss_default_D_is_zero_and_no_feedthrough():
    blk = make("discrete_ss", {"A": [[0.5, 0.1], [0, 0.3]], "B": [[1], [1]], "C": [[1, 0], [0, 1], [1, 1]]}, 1.0)
    r = DiscreteRunner(blk)
    assert blk.output_ports()[0].size == 3 and not r.feedthrough("u", "y")


@pytest.mark.parametrize("raw,param", [
    ({"A": [[1, 2, 3], [4, 5, 6]], "B": [[1], [1]], "C": [[1, 1]]}, "A"),
    ({"A": [[1, 0], [0, 1]], "B": [1, 1], "C": [[1, 1]]}, "B"),
    ({"A": [[1, 0], [0, 1]], "B": [[1], [1]], "C": [[1, 1, 1]]}, "C"),
    ({"A": [[1, 0], [0, 1]], "B": [[1], [1]], "C": [[1, 1]], "D": [[1, 2]]}, "D"),
    ({"A": [[1, 0], [0, 1]], "B": [[1], [1]], "C": [[1, 1]], "x0": [1, 2, 3]}, "x0"),
    ({"A": [[float("nan")]], "B": [[1]], "C": [[1]]}, "A"),
])
@pytest.mark.parametrize("type_name", ["discrete_ss", "state_space"])
def test_state_space_shape_errors_name_the_parameter(raw, param, type_name):
    with pytest.raises(ParameterError) as exc:
        make(type_name, raw, 1.0 if type_name == "discrete_ss" else None)
    assert exc.value.param == param
    assert f"'{param}'" in str(exc.value)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), alpha=st.floats(-3, 3), beta=st.floats(-3, 3))
def test_discrete_ss_output_is_linear_in_u(seed, alpha, beta):
    rng = np.random.default_rng(seed)
    A = _stable_matrix(rng, 2, 0.95)
    blk = make("discrete_ss", {"A": A.tolist(), "B": rng.normal(size=(2, 2)).tolist(),
                               "C": rng.normal(size=(1, 2)).tolist(), "D": rng.normal(size=(1, 2)).tolist()}, 1.0)
    r = DiscreteRunner(blk)
    u1, u2 = rng.normal(size=(12, 2)), rng.normal(size=(12, 2))
    y1, y2 = r.run({"u": u1}, 12)["y"], r.run({"u": u2}, 12)["y"]
    y12 = r.run({"u": alpha * u1 + beta * u2}, 12)["y"]
    np.testing.assert_allclose(y12, alpha * y1 + beta * y2, atol=1e-9)


# -- armax ----------------------------------------------------------------------------------
BOILER = {"a": [1.0, -0.45181, -0.47546], "b": [-0.04560, -0.00404], "c": [1.0, -0.35740, -0.03392], "delay": 18}


def armax_reference(a, b, c, d, u, xi):
    """Eq. 7.21 written out: sum_i a_i y(k-i) = sum_j b_j u(k-d-j) + sum_i c_i xi(k-i), zero past."""
    n = len(u)
    y = np.zeros(n)
    noise = np.zeros(n)
    past = lambda s, k: s[k] if k >= 0 else 0.0  # noqa: E731
    for k in range(n):
        noise[k] = sum(c[i] * past(xi, k - i) for i in range(len(c)))
        y[k] = (-sum(a[i] * past(y, k - i) for i in range(1, len(a)))
                + sum(b[j - 1] * past(u, k - d - j) for j in range(1, len(b) + 1)) + noise[k])
    return y, noise


@pytest.mark.parametrize("params", [BOILER, {"a": [1.0, -0.45181, -0.47546], "b": [-0.04560, -0.00404]},
                                    {"a": [1.0, -0.5], "b": [1.0], "c": [1.0, 0.2, 0.1, 0.05], "delay": 3}])
def test_armax_noise_free_matches_recursion(params):
    n = 80
    u = RNG.normal(size=n) * 5
    blk = make("armax", dict(params), 8.0)
    r = DiscreteRunner(blk, 8.0)
    assert not r.feedthrough("u", "y")
    # nonzero draws with R = 0 must not reach the output
    out = r.run({"u": u}, n, w=RNG.normal(size=n))
    y_ref, _ = armax_reference(params["a"], params["b"], params.get("c", [1.0]), params.get("delay", 0), u, np.zeros(n))
    np.testing.assert_allclose(out["y"][:, 0], y_ref, atol=1e-12)
    np.testing.assert_allclose(out["noise"][:, 0], 0.0, atol=0)


def test_armax_delay_is_d_plus_one_samples():
    # B starts at z^-1: a unit impulse at k = 0 first shows at k = d + 1, with weight b[0]
    blk = make("armax", BOILER, 8.0)
    u = np.zeros(30)
    u[0] = 1.0
    y = DiscreteRunner(blk, 8.0).run({"u": u}, 30)["y"][:, 0]
    assert np.all(y[:19] == 0.0) and y[19] == pytest.approx(BOILER["b"][0], abs=1e-15)


def test_armax_noise_port_is_coloured_xi():
    n, R = 200, 0.5
    w = np.random.default_rng(11).normal(size=n)
    u = RNG.normal(size=n)
    blk = make("armax", {**BOILER, "noise_variance": R}, 8.0)
    assert blk.n_noise == 1
    out = DiscreteRunner(blk, 8.0).run({"u": u}, n, w=w)
    xi = np.sqrt(R) * w
    c = BOILER["c"]
    n_ref = scipy.signal.lfilter(c, [1.0], xi)  # n(k) = C(z^-1) xi(k)
    np.testing.assert_allclose(out["noise"][:, 0], n_ref, atol=1e-12)
    y_ref, _ = armax_reference(BOILER["a"], BOILER["b"], c, BOILER["delay"], u, xi)
    np.testing.assert_allclose(out["y"][:, 0], y_ref, atol=1e-11)


def test_armax_initial_input_is_equilibrium_and_validation():
    blk = make("armax", {**BOILER, "initial_input": 3.0}, 8.0)
    y = DiscreteRunner(blk, 8.0).run({"u": np.full(50, 3.0)}, 50)["y"][:, 0]
    np.testing.assert_allclose(y, sum(BOILER["b"]) / sum(BOILER["a"]) * 3.0, rtol=1e-12)
    for raw, param in [({"a": [2.0, 0.1], "b": [1.0]}, "a"), ({"a": [1.0], "b": [1.0], "c": [0.5]}, "c"),
                       ({"a": [1.0], "b": [1.0], "delay": -1}, "delay"),
                       ({"a": [1.0], "b": [1.0], "noise_variance": -0.1}, "noise_variance")]:
        with pytest.raises(ParameterError) as exc:
            make("armax", raw, 1.0)
        assert exc.value.param == param


# -- unit_delay, delay ----------------------------------------------------------------------
def test_unit_delay_vector_and_initial():
    blk = make("unit_delay", {"initial": [1.0, -2.0]}, 0.1)
    u = RNG.normal(size=(6, 2))
    y = DiscreteRunner(blk).run({"u": u}, 6)["y"]
    np.testing.assert_array_equal(y[0], [1.0, -2.0])
    np.testing.assert_array_equal(y[1:], u[:-1])
    blk3 = make("unit_delay", {"initial": 4.0, "size": 3}, 0.1)
    assert blk3.input_ports()[0].size == 3
    np.testing.assert_array_equal(blk3.initial_dstate(), [4.0, 4.0, 4.0])
    with pytest.raises(ParameterError) as exc:
        make("unit_delay", {"initial": [1.0, 2.0], "size": 3}, 0.1)
    assert exc.value.param == "initial"


@settings(max_examples=30, deadline=None)
@given(n=st.integers(0, 6), size=st.integers(1, 3), init=st.floats(-5, 5), seed=st.integers(0, 1000))
def test_delay_shifts_exactly(n, size, init, seed):
    steps = 15
    u = np.random.default_rng(seed).normal(size=(steps, size))
    r = DiscreteRunner(make("delay", {"n": n, "initial": init, "size": size}, 1.0))
    y = r.run({"u": u}, steps)["y"]
    expected = np.vstack([np.full((n, size), init), u])[:steps]
    np.testing.assert_array_equal(y, expected)
    assert r.feedthrough("u", "y") == (n == 0)


# -- state_space, transfer_function ---------------------------------------------------------
def test_state_space_derivatives_and_frequency_response():
    rng = np.random.default_rng(5)
    A, B, C, D = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), rng.normal(size=(2, 2))
    blk = make("state_space", {"A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(), "x0": [1, 2, 3]})
    assert blk.n_cstate == 3 and blk.TIME_DOMAIN == "continuous"
    np.testing.assert_array_equal(blk.initial_cstate(), [1, 2, 3])
    x, u = rng.normal(size=3), rng.normal(size=2)
    ctx = Context(t=0.0, k=0, x=ca.DM(x), z=ca.DM.zeros(0, 1), u={"u": ca.DM(u)}, w=ca.DM.zeros(0, 1), dt=None)
    np.testing.assert_allclose(np.asarray(blk.derivatives(ctx)).ravel(), A @ x + B @ u, atol=1e-12)
    np.testing.assert_allclose(np.asarray(blk.outputs(ctx)["y"]).ravel(), C @ x + D @ u, atol=1e-12)
    sys = control.ss(A, B, C, D)
    Ar, Br, Cr, Dr = realisation(blk)
    for s in [0.3j, 1.0j, 2.0 + 5.0j]:
        np.testing.assert_allclose(freq_resp_ss(Ar, Br, Cr, Dr, s), sys(s), atol=1e-10)


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # leading zeros of num
@pytest.mark.parametrize("num,den", [
    ([1.0], [1.0, 2.0]),
    ([2.0, 3.0], [1.0, 0.4, 4.0]),
    ([1.0, 0.0, 1.0], [2.0, 3.0, 1.0]),          # biproper, den not monic
    ([0.0, 0.0, 5.0], [1.0, 1.0, 2.0, 3.0]),      # leading zeros in num
    ([4.0], [2.0]),                              # static gain
])
def test_transfer_function_realisation(num, den):
    blk = make("transfer_function", {"num": num, "den": den})
    Ar, Br, Cr, Dr = realisation(blk)
    H = control.tf(num, den)
    for s in [0.1j, 1.0j, 3.0j, 1.0 + 1.0j]:
        np.testing.assert_allclose(freq_resp_ss(Ar, Br, Cr, Dr, s)[0, 0], complex(H(s)), rtol=1e-10, atol=1e-12)
    if len(den) > 1:  # same controllable canonical form as scipy.signal.tf2ss
        A2, B2, C2, D2 = scipy.signal.tf2ss(num, den)
        np.testing.assert_allclose(Ar, A2, atol=1e-12)
        np.testing.assert_allclose(Br, B2, atol=1e-12)
        np.testing.assert_allclose(Cr, C2, atol=1e-12)
        np.testing.assert_allclose(Dr, D2, atol=1e-12)


def test_transfer_function_initial_input_and_errors():
    num, den = [1.0, 2.0], [1.0, 3.0, 2.0]
    blk = make("transfer_function", {"num": num, "den": den, "initial_input": 1.5})
    x0 = blk.initial_cstate()
    ctx = Context(t=0.0, k=0, x=ca.DM(x0), z=ca.DM.zeros(0, 1), u={"u": ca.DM(1.5)}, w=ca.DM.zeros(0, 1), dt=None)
    np.testing.assert_allclose(np.asarray(blk.derivatives(ctx)).ravel(), 0.0, atol=1e-14)
    assert float(blk.outputs(ctx)["y"]) == pytest.approx(num[-1] / den[-1] * 1.5)
    with pytest.raises(ParameterError) as exc:
        make("transfer_function", {"num": [1.0, 0.0, 0.0], "den": [1.0, 1.0]})
    assert exc.value.param == "num" and "improper" in str(exc.value)
    with pytest.raises(ParameterError) as exc:
        make("transfer_function", {"num": [1.0], "den": [0.0, 0.0]})
    assert exc.value.param == "den"
    with pytest.raises(ParameterError) as exc:
        make("transfer_function", {"num": [1.0], "den": [1.0, 0.0], "initial_input": 1.0})
    assert exc.value.param == "initial_input"
