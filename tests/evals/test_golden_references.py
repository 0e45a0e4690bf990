"""Whole diagrams against independent references: python-control, scipy, hand-written loops."""
from __future__ import annotations

from pathlib import Path

import control
import numpy as np
from scipy.integrate import solve_ivp

from coordsim.engine.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]


def test_discrete_lti_equals_forced_response(run_text):
    A = [[0.9, 0.1], [-0.2, 0.7]]
    B = [[1.0, 0.0], [0.5, 1.0]]
    C = [[1.0, 0.0], [1.0, -1.0]]
    D = [[0.0, 0.1], [0.2, 0.0]]
    res = run_text(f"""
        simulation: {{duration: 5.0}}
        blocks:
          u1: {{type: sine, amplitude: 1.0, frequency: 0.7, sample_time: 0.05}}
          u2: {{type: square, amplitude: 2.0, period: 1.0, sample_time: 0.05}}
          u: {{type: mux, sizes: [1, 1]}}
          sys: {{type: discrete_ss, sample_time: 0.05, A: {A}, B: {B}, C: {C}, D: {D}, x0: [0.3, -0.1]}}
        connections:
          - u1.y -> u.u1
          - u2.y -> u.u2
          - u.y -> sys.u
        """)
    U = res["u.y"].T
    ref = control.forced_response(control.ss(A, B, C, D, 0.05), T=res.t, U=U, X0=[0.3, -0.1])
    np.testing.assert_allclose(res["sys.y"].T, ref.outputs, rtol=0, atol=1e-12)


def test_continuous_plant_under_sampled_controller_equals_c2d(run_text):
    Ac = np.array([[0.0, 1.0], [-2.0, -0.5]])
    Bc = np.array([[0.0], [1.0]])
    Cc = np.array([[1.0, 0.0]])
    Ts, kp, ki = 0.1, 4.0, 2.0
    res = run_text(f"""
        simulation: {{duration: 6.0, max_step: 0.001}}
        blocks:
          ref: {{type: constant, value: 1.0}}
          ctrl: {{type: pid, sample_time: {Ts}, kp: {kp}, ki: {ki}}}
          plant: {{type: state_space, A: {Ac.tolist()}, B: {Bc.tolist()}, C: {Cc.tolist()}}}
        connections:
          - ref.y -> ctrl.r
          - plant.y -> ctrl.y
          - ctrl.u -> plant.u
        """)
    pd = control.c2d(control.ss(Ac, Bc, Cc, 0), Ts, method="zoh")
    x = np.zeros(2)
    integ = 0.0
    ys = []
    for _ in range(res.t.size):
        y = float((Cc @ x)[0])
        e = 1.0 - y
        integ += Ts * e
        u = kp * e + ki * integ
        ys.append(y)
        x = pd.A @ x + pd.B[:, 0] * u
    np.testing.assert_allclose(res["plant.y"][:, 0], ys, rtol=0, atol=1e-8)


def _arm_terms(q, dq, m1=20.0, m2=10.0, L1=1.0, lc1=0.5, lc2=0.5, I1=0.8, I2=0.2, g=9.81):
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    h11 = m1 * lc1 ** 2 + m2 * (L1 ** 2 + lc2 ** 2 + 2 * L1 * lc2 * c2) + I1 + I2
    h12 = m2 * (L1 * lc2 * c2 + lc2 ** 2) + I2
    h22 = m2 * lc2 ** 2 + I2
    H = np.array([[h11, h12], [h12, h22]])
    hh = m2 * L1 * lc2 * s2
    cq = np.array([-hh * (2 * dq[0] * dq[1] + dq[1] ** 2), hh * dq[0] ** 2])
    G = np.array([m1 * lc1 * g * np.cos(q[0]) + m2 * g * (lc2 * np.cos(q[0] + q[1]) + L1 * np.cos(q[0])),
                  m2 * lc2 * g * np.cos(q[0] + q[1])])
    return H, cq, G


def test_computed_torque_loop_matches_solve_ivp_with_exact_zoh():
    """The bundled ch3 diagram (exact inertia) against DOP853 integration of each held interval."""
    res = simulate(ROOT / "diagrams" / "ch3_robot_computed_torque.yaml",
                   {"simulation.duration": 3.0, "simulation.max_step": 0.0005})
    kp, kd, Ts = 986.96, 62.83, 0.01

    def qd(t):
        return (np.array([0.5 * np.sin(t), 0.3 * np.cos(t)]), np.array([0.5 * np.cos(t), -0.3 * np.sin(t)]),
                np.array([-0.5 * np.sin(t), -0.3 * np.cos(t)]))

    def rhs(_t, x, tau):
        H, cq, G = _arm_terms(x[:2], x[2:])
        return np.concatenate([x[2:], np.linalg.solve(H, tau - cq - G)])

    x = np.array([0.0, 0.3, 0.5, 0.0])
    qs = []
    for k in range(res.t.size):
        t = k * Ts
        qs.append(x[:2].copy())
        r, dr, ddr = qd(t)
        H, cq, G = _arm_terms(x[:2], x[2:])
        tau = H @ (ddr - kd * (x[2:] - dr) - kp * (x[:2] - r)) + cq + G
        sol = solve_ivp(rhs, (t, t + Ts), x, method="DOP853", rtol=1e-13, atol=1e-13, args=(tau,))
        x = sol.y[:, -1]
    np.testing.assert_allclose(res["arm_exact.q"], np.array(qs), rtol=0, atol=1e-8)


def test_thermal_pi_equals_numpy_loop():
    res = simulate(ROOT / "diagrams" / "ch7_thermal_pi.yaml", {"simulation.duration": 8.0 * 599})
    n = res.t.size
    a1, a2 = -0.45181, -0.47546
    b1, b2 = -0.04560, -0.00404
    d = 18
    y = np.zeros(n + 2)  # y[k + 2] holds y(k); two zeros of history before k = 0
    ua = np.zeros(n)
    u_hist, integ = [], 0.0
    ys = []
    for k in range(n):
        t = 8.0 * k
        r = 4.0 if (t % 8000.0) < 4000.0 else -4.0
        # y(k) = -a1 y(k-1) - a2 y(k-2) + b1 ua(k-1-d) + b2 ua(k-2-d)
        yk = (-a1 * y[k + 1] - a2 * y[k]
              + b1 * (ua[k - 1 - d] if k - 1 - d >= 0 else 0.0)
              + b2 * (ua[k - 2 - d] if k - 2 - d >= 0 else 0.0))
        y[k + 2] = yk
        e = yk - r  # sign -1: the plant's gain is negative
        integ += e
        u = 2.2 * e + 0.3 * integ
        u_act = 0.0 if abs(u) < 5.0 else min(max(u, -10.0), 10.0)
        ua[k] = u_act
        ys.append(yk)
        u_hist.append(u)
    np.testing.assert_allclose(res["boiler.y"][:, 0], ys, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["pi.u"][:, 0], u_hist, rtol=1e-12, atol=1e-12)
