"""Linearisation of a diagram's loop from its CasADi equations (engine/analysis/linearize.py):
block Jacobians against finite differences and control.linearize, operating points from runs,
the tick-level sampled-data model against python-control, and loops that cannot be linearised."""
from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal as ssig

from coordsim.engine.analysis.linearize import linearize_block, linearize_loop, operating_point, tustin_d2c
from coordsim.engine.build import build_system
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.validate import validate

PENDULUM = """
name: pendulum_delay
simulation: {duration: 12.0, max_step: 0.002}
blocks:
  ref: {type: constant, value: 1.0}
  ctrl: {type: pid, sample_time: 0.02, kp: 40.0, kd: 8.0}
  cdelay: {type: computing_delay, sample_time: 0.02, delay: 0.004}
  pendulum:
    type: ode
    states: [theta, omega]
    inputs: [torque]
    parameters: {g: 9.81, l: 1.0, b: 0.2}
    rhs: ["omega", "-g/l*sin(theta) - b*omega + torque"]
    outputs: {angle: theta}
    x0: [0.3, 0.0]
connections:
  - ref.y -> ctrl.r
  - pendulum.angle -> ctrl.y
  - ctrl.u -> cdelay.u
  - cdelay.y -> pendulum.torque
"""


def _pendulum_io(g=9.81, l=1.0, b=0.2):
    """The pendulum as python-control's NonlinearIOSystem (written here, independently)."""
    return control.NonlinearIOSystem(
        lambda t, x, u, p: np.array([x[1], -g / l * np.sin(x[0]) - b * x[1] + u[0]]),
        lambda t, x, u, p: np.array([x[0]]), inputs=1, outputs=1, states=2, name="pendulum")


def test_block_jacobians_equal_control_linearize_and_finite_differences(write_text):
    path = write_text(PENDULUM)
    system = build_system(load_diagram(path))
    blk = system.blocks["pendulum"]
    x0, u0 = np.array([0.7, -0.4]), np.array([1.3])
    lin = linearize_block(blk, 0.0, x0, {"torque": u0}, 0.02)
    ref = control.linearize(_pendulum_io(), x0, u0)
    for a, b in ((lin.A, ref.A), (lin.B, ref.B), (lin.C, ref.C), (lin.D, ref.D)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)
    # the two-link arm's Jacobians against central differences of its own equations
    arm = build_system(load_diagram("diagrams/ch8_delay_margins.yaml")).blocks["arm"]
    x, tau = np.array([0.3, -0.6, 0.2, 0.5]), np.array([2.0, -1.0])
    lin = linearize_block(arm, 0.0, x, {"tau": tau}, 0.01)
    f = lambda xx, uu: linearize_block(arm, 0.0, xx, {"tau": uu}, 0.01, check=False).n0
    eps = 1e-6
    A_fd = np.column_stack([(f(x + eps * e, tau) - f(x - eps * e, tau)) / (2 * eps) for e in np.eye(4)])
    B_fd = np.column_stack([(f(x, tau + eps * e) - f(x, tau - eps * e)) / (2 * eps) for e in np.eye(2)])
    np.testing.assert_allclose(lin.A, A_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(lin.B, B_fd, rtol=1e-6, atol=1e-6)


def test_operating_point_of_a_run_and_the_loops_plant(write_text):
    """At t = 1 s of a run the loop's pendulum is the NonlinearIOSystem linearised at the run's
    state; the steady state has no residual."""
    path = write_text(PENDULUM)
    system, lay, op = operating_point(path, at=1.0)
    assert op.t == pytest.approx(1.0) and "run at t = 1 s" in op.description
    loop = linearize_loop(system, lay, op)
    x_op = op.S[lay.x["pendulum"]]
    assert abs(x_op[0] - 0.3) > 1e-3                      # the run moved the pendulum
    ref = control.linearize(_pendulum_io(), x_op, op.values[("cdelay", "y")])
    np.testing.assert_allclose(loop.blocks["pendulum"].A, ref.A, rtol=1e-5, atol=1e-6)  # control: differences
    assert set(loop.blocks) == {"pendulum", "ctrl"} and loop.break_at == ("cdelay", "y")
    system, lay, ss = operating_point(path, at="steady_state")
    loop = linearize_loop(system, lay, ss)
    assert loop.blocks["pendulum"].residual() < 1e-6      # the pendulum at rest
    x_ss = ss.S[lay.x["pendulum"]]
    # equilibrium of the PD loop: theta = 1 rad held by kp (1 - theta) = g sin(theta)
    assert 40.0 * (1 - x_ss[0]) == pytest.approx(9.81 * np.sin(x_ss[0]), rel=1e-3)


def test_sampled_model_equals_python_control_c2d(write_text):
    """Without delay the loop's discrete open loop equals control.c2d of the linearised plant
    times the PD's pulse transfer function, and the closed loop's spectral radius agrees."""
    path = write_text(PENDULUM)
    system, lay, op = operating_point(path)
    loop = linearize_loop(system, lay, op)
    x0 = op.S[lay.x["pendulum"]]
    g, l, b = 9.81, 1.0, 0.2                               # the Jacobian by hand
    P = control.ss([[0, 1], [-g / l * np.cos(x0[0]), -b]], [[0], [1]], [[1, 0]], [[0]])
    Ts = 0.02
    Pd = control.c2d(control.ss2tf(P), Ts, "zoh")
    z = control.tf([1, 0], [1], Ts)
    C = 40.0 + 8.0 * (1 - z ** -1) / Ts                   # the pid block's u = kp e + kd (e(k) - e(k-1))/Ts
    L_ref = C * Pd
    G = loop.discrete_open_loop()
    for w in (0.3, 2.0, 20.0, 100.0):
        zz = np.exp(1j * w * Ts)
        np.testing.assert_allclose(complex((-G)(zz)), complex(L_ref(zz)), rtol=1e-8)
    rho_ref = np.max(np.abs(control.poles(control.feedback(L_ref, 1))))
    assert loop.rho(0.0) == pytest.approx(rho_ref, rel=1e-9)


def test_tustin_d2c_inverts_scipy_bilinear():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((3, 3)) - 2 * np.eye(3)
    B, C, D = rng.standard_normal((3, 2)), rng.standard_normal((1, 3)), rng.standard_normal((1, 2))
    Ad, Bd, Cd, Dd, _ = ssig.cont2discrete((A, B, C, D), 0.1, method="bilinear")
    for got, want in zip(tustin_d2c(Ad, Bd, Cd, Dd, 0.1), (A, B, C, D)):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-10)
    assert tustin_d2c([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1) is None


DEAD_ZONE = """
name: dead_zone_loop
simulation: {duration: 2.0, max_step: 0.005}
blocks:
  setpoint: {type: constant, value: 0.0}
  pi: {type: pid, sample_time: 0.05, kp: 2.0, ki: 1.0}
  cdelay: {type: computing_delay, sample_time: 0.05, delay: 0.01}
  dz: {type: dead_zone, lower: 0.0, upper: 0.5, mode: shift}
  plant: {type: transfer_function, num: [1.0], den: [1.0, 1.0]}
connections:
  - setpoint.y -> pi.r
  - plant.y -> pi.y
  - pi.u -> cdelay.u
  - cdelay.y -> dz.u
  - dz.y -> plant.u
analysis:
  loops:
    - {name: "through a dead zone", break_at: cdelay}
  realtime: false
"""


def test_a_dead_zone_at_the_operating_point_is_rejected_by_validate(write_text):
    path = write_text(DEAD_ZONE)
    problems = validate(path)
    assert len(problems) == 1, problems
    p = problems[0]
    line = next(i for i, ln in enumerate(DEAD_ZONE.splitlines(), 1) if ln.strip().startswith("dz:"))
    assert p.block == "dz" and p.location.line == line and str(p.location.file).endswith("d.yaml")
    assert "not differentiable at the operating point" in p.message and "input u = 0" in p.message
    # with the band away from the operating point (u = 0 above it: slope 1) the loop linearises
    shifted = DEAD_ZONE.replace("{type: dead_zone, lower: 0.0, upper: 0.5, mode: shift}",
                                "{type: dead_zone, lower: -1.0, upper: -0.5, mode: shift}")
    assert validate(write_text(shifted, "ok.yaml")) == []


def test_a_loop_that_does_not_close_or_a_bad_break_is_located(write_text):
    text = DEAD_ZONE.replace("break_at: cdelay", "break_at: plant")
    problems = validate(write_text(text, "b.yaml"))
    assert any("'plant' (transfer_function) is continuous" in p.message for p in problems)
    text = DEAD_ZONE.replace("  - plant.y -> pi.y\n", "  - setpoint.y -> pi.y\n")
    problems = validate(write_text(text, "c.yaml"))
    assert any("no feedback loop through 'cdelay'" in p.message for p in problems), problems


def test_fixed_modes_are_left_out_of_the_loop():
    """Modes the loop cannot move (uncontrollable or unobservable) are eigenvalues for every
    delay: a Kalman decomposition finds them; the closed chain of two arms holding an object has
    its constraint e'' = 0 (e = e1 - e2, two axes) as four modes at z = 1."""
    from coordsim.engine.analysis.linearize import fixed_modes

    A = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.2, -0.3]])
    B = np.array([[0.0], [1.0], [1.0]])              # the first mode is not driven
    C = np.array([[1.0, 1.0, 0.0]])                  # the third is not seen
    np.testing.assert_allclose(np.sort_complex(fixed_modes(A, B, C)), [-0.3, 1.0], atol=1e-12)
    ov = {"object.g": 0.0, "servo1.g": 0.0, "servo2.g": 0.0}
    system, lay, op = operating_point("diagrams/ch8_output_loss.yaml", ov)
    loop = linearize_loop(system, lay, op)
    near_one = [f for f in loop.fixed_modes() if abs(f - 1) < 1e-6]
    assert len(near_one) == 4
    assert np.max(np.abs(np.linalg.eigvals(loop.monodromy(0.0)))) >= 1 - 1e-9 > loop.rho(0.0)


def test_a_kink_whose_branch_at_the_point_has_slope_zero_is_still_found(write_text):
    """y = if_else(u >= 0, 0, u) at u = 0: CasADi's Jacobian there is 0 (the loop would look
    open), the slope below is 1; the block is named, not an 'open loop'."""
    text = DEAD_ZONE.replace("  dz: {type: dead_zone, lower: 0.0, upper: 0.5, mode: shift}\n",
                             "  dz: {type: ode, states: [x], rhs: ['-x'], inputs: [u], outputs: {y: 'if_else(u >= 0, 0, u)'}}\n")
    problems = validate(write_text(text, "k.yaml"))
    assert len(problems) == 1 and problems[0].block == "dz", problems
    assert "not differentiable" in problems[0].message and "0 above" in problems[0].message
