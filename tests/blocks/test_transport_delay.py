"""The transport_delay block: exact delays of held signals, variable delays, interpolation of
continuous signals, and the delay line itself (a property test on the block's own equations)."""
from __future__ import annotations

import functools

import casadi as ca
import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coordsim.engine.analysis.delay_margins import fractional_delay_c2d
from coordsim.engine.block import Context
from coordsim.engine.blocktest import make
from coordsim.engine.errors import DiagramError, ParameterError
from coordsim.engine.simulate import simulate


def test_60ms_behind_a_50ms_sample_is_the_analytic_delayed_ramp(run_text):
    """A step held at Ts = 50 ms, delayed 60 ms, into an integrator: x(t) = max(t - 0.1 - 0.06, 0)."""
    res = run_text("""
        simulation: {duration: 1.0}
        blocks:
          s: {type: step, step_time: 0.1, final: 1.0, sample_time: 0.05}
          td: {type: transport_delay, sample_time: 0.01, delay: 0.06}
          integ: {type: ode, states: [x], inputs: [u], rhs: ["u"], x0: [0.0]}
        connections:
          - s.y -> td.u
          - td.y -> integ.u
        """)
    t = res.t
    expected = np.maximum(t - 0.16, 0.0)
    err = np.max(np.abs(res["integ.x"][:, 0] - expected))
    print(f"delayed step into an integrator: max |x - max(t - 0.16, 0)| = {err:.3e}")
    assert err <= 1e-9
    np.testing.assert_array_equal(res["td.y"][:, 0], (t >= 0.16 - 1e-9).astype(float))


def test_60ms_transport_delay_in_a_50ms_pi_loop_equals_the_exact_sampled_model(run_text):
    """Discrete PI (Ts = 50 ms) on 1/(s^2 + 2 s + 4) with 60 ms of transport delay, against the
    exact ZOH model with an input delay of 1 Ts + 10 ms (modified z-transform; no Pade)."""
    ts, kp, ki, delay, n = 0.05, 4.0, 4.0, 0.06, 80
    res = run_text(f"""
        simulation: {{duration: {(n - 1) * ts}, max_step: 0.0025}}
        blocks:
          ref: {{type: constant, value: 1.0}}
          ctrl: {{type: pid, sample_time: {ts}, kp: {kp}, ki: {ki}}}
          td: {{type: transport_delay, sample_time: 0.01, delay: {delay}}}
          plant: {{type: transfer_function, num: [1.0], den: [1.0, 2.0, 4.0]}}
        connections:
          - ref.y -> ctrl.r
          - plant.y -> ctrl.y
          - ctrl.u -> td.u
          - td.y -> plant.u
        """)
    model = fractional_delay_c2d(control.tf2ss(control.tf([1.0], [1.0, 2.0, 4.0])), ts, delay).system
    A, B, C = model.A, model.B, model.C
    x, integ, ys = np.zeros(A.shape[0]), 0.0, []
    for _ in range(n):
        y = float((C @ x)[0])
        ys.append(y)
        e = 1.0 - y
        integ += ts * e
        x = A @ x + B[:, 0] * (kp * e + ki * integ)
    on_ts = np.isclose(res.t / ts, np.round(res.t / ts), atol=1e-9)
    err = np.max(np.abs(res["plant.y"][on_ts, 0] - np.array(ys)))
    print(f"PI loop with 60 ms transport delay: max |engine - exact sampled model| = {err:.3e}, "
          f"peak y = {max(ys):.4f}")
    assert err <= 1e-9
    assert max(ys) > 1.05  # the delay shows: an overshooting response


def test_variable_delay_of_a_ramp(run_text):
    """u(t) = t, d(t) = 0.05 + 0.03 sin(2 pi t) clamped to [0.03, 0.07] s: linear interpolation gives
    t - d exactly; hold gives the held ramp at t - d, i.e. t - h ceil(d / h)."""
    h = 0.01
    res = run_text(f"""
        simulation: {{duration: 2.0}}
        blocks:
          u: {{type: ramp, slope: 1.0}}
          d: {{type: sine, bias: 0.05, amplitude: 0.03, frequency: 1.0}}
          lin: {{type: transport_delay, sample_time: {h}, variable: true, min_delay: 0.03, max_delay: 0.07,
                interpolation: linear}}
          hold: {{type: transport_delay, sample_time: {h}, variable: true, max_delay: 0.08}}
        connections:
          - u.y -> lin.u, hold.u
          - d.y -> lin.d, hold.d
        """)
    t = res.t
    d = 0.05 + 0.03 * np.sin(2 * np.pi * t)
    late = t >= 0.1
    lin = t - np.clip(d, 0.03, 0.07)
    hold = t - h * np.ceil(d / h - 1e-9)
    e_lin = np.max(np.abs(res["lin.y"][late, 0] - lin[late]))
    e_hold = np.max(np.abs(res["hold.y"][late, 0] - hold[late]))
    print(f"variable delay: linear max error {e_lin:.2e}, hold max error {e_hold:.2e}")
    assert e_lin <= 1e-12 and e_hold <= 1e-12
    assert np.ptp(np.round((t - res["lin.y"][:, 0])[late], 9)) == pytest.approx(0.04)  # the clamps bite


def test_continuous_signal_is_interpolated_linearly(run_text):
    """u = sin(w t) continuous, D = 2.5 samples: y(t_k) = (u(t_k - 2h) + u(t_k - 3h)) / 2, within
    h^2 w^2 / 8 of sin(w (t_k - D))."""
    h, delay, w = 0.01, 0.025, 2 * np.pi * 2.0
    res = run_text(f"""
        simulation: {{duration: 1.0}}
        blocks:
          u: {{type: sine, frequency: 2.0}}
          td: {{type: transport_delay, sample_time: {h}, delay: {delay}, interpolation: linear}}
        connections:
          - u.y -> td.u
        """)
    t = res.t
    y = res["td.y"][:, 0]
    late = t >= 0.03 - 1e-9
    documented = 0.5 * np.sin(w * (t - 2 * h)) + 0.5 * np.sin(w * (t - 3 * h))
    exact = np.sin(w * (t - delay))
    e_doc = np.max(np.abs(y[late] - documented[late]))
    e_exact = np.max(np.abs(y[late] - exact[late]))
    print(f"continuous input: |y - documented interpolation| = {e_doc:.2e}, |y - u(t - D)| = {e_exact:.2e} "
          f"(bound h^2 w^2 / 8 = {h ** 2 * w ** 2 / 8:.2e})")
    assert e_doc <= 1e-12
    assert e_exact <= h ** 2 * w ** 2 / 8
    assert np.all(y[t < 0.02] == 0.0)  # 'initial' before the delayed signal arrives


def test_a_hold_delay_off_the_grid_is_refused_with_the_step_that_fits(write_text):
    path = write_text("""
        simulation: {duration: 1.0}
        blocks:
          s: {type: step, step_time: 0.1, sample_time: 0.05}
          td: {type: transport_delay, sample_time: 0.05, delay: 0.06}
        connections:
          - s.y -> td.u
        """)
    with pytest.raises(DiagramError) as err:
        simulate(path)
    text = str(err.value)
    assert "d.yaml:5:" in text and "block 'td'" in text
    assert "not a whole number of samples" in text and "rounded up to 0.1 s" in text and "0.01 s" in text


def test_variable_delay_of_at_least_one_sample_closes_a_loop(write_text):
    """min_delay >= h: no direct feedthrough, so a feedback loop through the block is not algebraic."""
    loop = """
        simulation: {{duration: 0.5}}
        blocks:
          ref: {{type: constant, value: 1.0}}
          err: {{type: sum, signs: "+-"}}
          d: {{type: constant, value: 0.03}}
          td: {{type: transport_delay, sample_time: 0.01, variable: true, min_delay: {m}, max_delay: 0.05}}
        connections:
          - ref.y -> err.u1
          - td.y -> err.u2
          - err.y -> td.u
          - d.y -> td.d
        """
    res = simulate(write_text(loop.format(m=0.01)))
    k = np.arange(res.t.size)
    np.testing.assert_array_equal(res["td.y"][:, 0], (k // 3) % 2)  # y(k) = 1 - y(k - 3), 3 samples of 0 first
    with pytest.raises(DiagramError, match="algebraic loop"):
        simulate(write_text(loop.format(m=0.0), "d2.yaml"))


def test_parameter_problems():
    with pytest.raises(ParameterError, match="needs 'max_delay'"):
        make("transport_delay", 0.01, variable=True)
    with pytest.raises(ParameterError, match="give the constant 'delay'"):
        make("transport_delay", 0.01)
    with pytest.raises(ParameterError, match="not both"):
        make("transport_delay", 0.01, delay=0.02, variable=True, max_delay=0.05)
    with pytest.raises(ParameterError, match="exceeds 'max_delay'"):
        make("transport_delay", 0.01, variable=True, min_delay=0.06, max_delay=0.05)
    b = make("transport_delay", 0.01, delay=0.05, size=3)
    assert b.n_dstate == 15 and [p.name for p in b.input_ports()] == ["u"]


# -- the delay line on its own: the block's equations stepped on numbers --------------------------
@functools.lru_cache(maxsize=None)
def _step_function(n_delay: int, size: int, interpolation: str, variable: bool):
    h = 0.1
    params = dict(size=size, interpolation=interpolation)
    if variable:
        params.update(variable=True, max_delay=(n_delay + 2) * h)
    else:
        params.update(delay=n_delay * h)
    b = make("transport_delay", h, **params)
    z, u, d = ca.SX.sym("z", b.n_dstate), ca.SX.sym("u", size), ca.SX.sym("d")
    ins = {"u": u, "d": d} if variable else {"u": u}
    ctx = Context(ca.SX.sym("t"), ca.SX.sym("k"), ca.SX.zeros(0), z, ins, ca.SX.zeros(0), h)
    y = b.outputs(ctx)["y"]
    z_next = b.update(ctx) if b.n_dstate else z
    return ca.Function("step", [z, u, d], [y, z_next]), b.initial_dstate(), h


@settings(max_examples=60, deadline=None)
@given(n_delay=st.integers(0, 7), size=st.integers(1, 2),
       interpolation=st.sampled_from(["hold", "linear"]), variable=st.booleans(),
       pieces=st.lists(st.tuples(st.integers(1, 5), st.floats(-1e3, 1e3, allow_nan=False)),
                       min_size=1, max_size=12))
def test_whole_sample_delay_shifts_a_piecewise_constant_sequence_exactly(n_delay, size, interpolation,
                                                                         variable, pieces):
    """For a piecewise-constant input and a delay of n whole samples (constant, or given on the input
    'd'), y(k) = u(k - n) exactly (0 before), in both interpolation modes."""
    f, z, h = _step_function(n_delay, size, interpolation, variable)
    u = np.concatenate([np.full(length, value) for length, value in pieces])
    u = np.stack([u * (j + 1) for j in range(size)], axis=1)
    ys = []
    for k in range(u.shape[0]):
        y, z = f(z, u[k], n_delay * h)
        ys.append(np.array(y, dtype=float).ravel())
    expected = np.vstack([np.zeros((n_delay, size)), u])[:u.shape[0]]
    np.testing.assert_array_equal(np.array(ys), expected)
