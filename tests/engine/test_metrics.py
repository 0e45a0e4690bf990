"""Metric kinds: step-response figures against control.step_info, IAE/ISE against analytic integrals."""
from __future__ import annotations

import textwrap

import control
import numpy as np
import pytest

from coordsim.engine.errors import DiagramError
from coordsim.engine.metrics import METRIC_KINDS, METRIC_PARAMS, integral_value, step_value
from coordsim.engine.simulate import simulate

STEP_METRICS = """
  - {{name: os, kind: overshoot, signal: {y}, reference: ref.y, windows: [[{t0}, {t1}]]}}
  - {{name: ts, kind: settling_time, signal: {y}, reference: ref.y, windows: [[{t0}, {t1}]]}}
  - {{name: ts5, kind: settling_time, band: 0.05, signal: {y}, reference: ref.y, windows: [[{t0}, {t1}]]}}
  - {{name: tr, kind: rise_time, signal: {y}, reference: ref.y, windows: [[{t0}, {t1}]]}}
  - {{name: tr_595, kind: rise_time, rise: [0.05, 0.95], signal: {y}, reference: ref.y, windows: [[{t0}, {t1}]]}}
  - {{name: os_nofinal, kind: overshoot, signal: {y}, windows: [[{t0}, {t1}]]}}
"""


def _compare_with_step_info(res, t0, sys, dt):
    """The engine's figures against control.step_info of the python-control model on the same grid
    (from the step at t0 on); without a reference, against step_info of the engine's samples."""
    after = res.t >= t0 - 1e-9
    t = np.arange(np.count_nonzero(after)) * dt
    metrics = res.metrics
    info = control.step_info(sys, T=t)
    info5 = control.step_info(sys, T=t, SettlingTimeThreshold=0.05, RiseTimeLimits=(0.05, 0.95))
    print("engine:", {k: round(v, 6) for k, v in metrics.items()})
    print("step_info:", {k: round(info[k], 6) for k in ("Overshoot", "SettlingTime", "RiseTime")},
          "5 %:", round(info5["SettlingTime"], 6), "5-95 %:", round(info5["RiseTime"], 6))
    assert info["Overshoot"] > 1.0  # an underdamped loop: the figures are not trivial
    assert metrics["os"] == pytest.approx(info["Overshoot"], rel=1e-7)
    assert metrics["ts"] == pytest.approx(info["SettlingTime"], abs=1e-9)
    assert metrics["ts5"] == pytest.approx(info5["SettlingTime"], abs=1e-9)
    assert metrics["tr"] == pytest.approx(info["RiseTime"], abs=1e-9)
    assert metrics["tr_595"] == pytest.approx(info5["RiseTime"], abs=1e-9)
    assert metrics["ts5"] < metrics["ts"] and metrics["tr_595"] > metrics["tr"]
    # without a reference the final value is the window's last sample, as step_info takes it for data
    data = control.step_info(res["plant.y"][after, 0], T=t)
    assert metrics["os_nofinal"] == pytest.approx(data["Overshoot"], rel=1e-12)
    assert abs(data["Overshoot"] - info["Overshoot"]) > 1e-6  # (the last sample is not quite the DC gain)


def test_step_figures_of_a_continuous_loop_match_step_info(run_text):
    """k / (s (s + 2)) under unit feedback, k = 4: T(s) = 4 / (s^2 + 2 s + 4); the step at t = 1 s."""
    res = run_text(textwrap.dedent("""
        simulation: {duration: 16.0, dt: 0.01}
        blocks:
          ref: {type: step, step_time: 1.0, final: 1.0, sample_time: 0.01}  # held: the step exactly at 1 s
          err: {type: sum, signs: "+-"}
          k: {type: gain, k: 4.0}
          plant: {type: transfer_function, num: [1.0], den: [1.0, 2.0, 0.0]}
        connections:
          - ref.y -> err.u1
          - plant.y -> err.u2
          - err.y -> k.u
          - k.y -> plant.u
        metrics:""") + STEP_METRICS.format(y="plant.y", t0=1.0, t1=16.01)
        + "  - {name: ise, kind: ise, signal: plant.y, reference: ref.y, windows: [[1.0, 16.01]]}\n")
    _compare_with_step_info(res, 1.0, control.tf([4.0], [1.0, 2.0, 4.0]), 0.01)
    # the ISE of a standard second-order step response: (1 + 4 zeta^2) / (4 zeta w), zeta = 0.5, w = 2
    print(f"ise {res.metrics['ise']:.8f}, closed form 0.5")
    assert res.metrics["ise"] == pytest.approx(0.5, abs=1e-5)


def test_step_figures_of_a_sampled_data_pi_loop_match_step_info(run_text):
    """A discrete PI (Ts = 50 ms) on 1/(s^2 + 2 s + 4): the exact ZOH loop of python-control."""
    ts, kp, ki = 0.05, 4.0, 4.0
    # C(z) = kp + ki Ts / (1 - z^-1)
    num, den = [kp + ki * ts, -kp], [1.0, -1.0]
    res = run_text(textwrap.dedent(f"""
        simulation: {{duration: 20.0, max_step: 0.005}}
        blocks:
          ref: {{type: step, step_time: 0.5, final: 1.0, sample_time: {ts}}}
          err: {{type: sum, signs: "+-"}}
          pi: {{type: discrete_tf, sample_time: {ts}, num: {num}, den: {den}}}
          plant: {{type: transfer_function, num: [1.0], den: [1.0, 2.0, 4.0]}}
        connections:
          - ref.y -> err.u1
          - plant.y -> err.u2
          - err.y -> pi.u
          - pi.y -> plant.u
        metrics:""") + STEP_METRICS.format(y="plant.y", t0=0.5, t1=20.01))
    plant_d = control.c2d(control.tf([1.0], [1.0, 2.0, 4.0]), ts, "zoh")
    pi_d = control.tf([num[0], num[1]], [1.0, -1.0], ts)
    loop = control.feedback(pi_d * plant_d, 1)
    _compare_with_step_info(res, 0.5, loop, ts)


def test_first_order_iae_ise_are_the_analytic_integrals(run_text):
    """tau y' = u - y, unit step at 0: e = exp(-t/tau), IAE = tau (1 - e^{-T/tau}), ISE = tau/2 (1 - e^{-2T/tau});
    the trapezoid rule's error is within its bound T dt^2/12 max|f''|."""
    tau, dt, T = 0.8, 0.01, 5.0
    res = run_text(f"""
        simulation: {{duration: {T}, dt: {dt}}}
        blocks:
          ref: {{type: constant, value: 1.0}}
          plant: {{type: transfer_function, num: [1.0], den: [{tau}, 1.0]}}
        connections:
          - ref.y -> plant.u
        metrics:
          - {{name: iae, kind: iae, signal: plant.y, reference: ref.y}}
          - {{name: ise, kind: ise, signal: plant.y, reference: ref.y}}
          - {{name: iae_w, kind: iae, signal: plant.y, reference: ref.y, windows: [[1.0, 3.0]]}}
        """)
    iae = tau * (1 - np.exp(-T / tau))
    ise = tau / 2 * (1 - np.exp(-2 * T / tau))
    # the window's samples run from 1.0 to 2.99
    iae_w = tau * (np.exp(-1.0 / tau) - np.exp(-(3.0 - dt) / tau))
    m = res.metrics
    print(f"iae {m['iae']:.10f} analytic {iae:.10f}; ise {m['ise']:.10f} analytic {ise:.10f}; "
          f"window {m['iae_w']:.10f} analytic {iae_w:.10f}")
    assert abs(m["iae"] - iae) <= T * dt ** 2 / 12 / tau ** 2 + 1e-9
    assert abs(m["ise"] - ise) <= T * dt ** 2 / 12 * 4 / tau ** 2 + 1e-9
    assert abs(m["iae_w"] - iae_w) <= 2 * dt ** 2 / 12 / tau ** 2 + 1e-9
    assert m["iae"] > 0.99 * tau


def test_hold_rule_is_exact_for_a_discrete_first_order_system(run_text):
    """y(k+1) = a y(k) + (1 - a) u(k), unit step: e(k) = a^k, IAE = sum a^k Ts, ISE = sum a^2k Ts exactly."""
    a, ts, n = 0.9, 0.1, 50
    res = run_text(f"""
        simulation: {{duration: {n * ts - ts / 2}}}
        blocks:
          ref: {{type: constant, value: 1.0}}
          plant: {{type: discrete_tf, sample_time: {ts}, num: [0.0, {1 - a}], den: [1.0, {-a}]}}
        connections:
          - ref.y -> plant.u
        metrics:
          - {{name: iae, kind: iae, rule: hold, signal: plant.y, reference: ref.y}}
          - {{name: ise, kind: ise, rule: hold, signal: plant.y, reference: ref.y}}
        """)
    assert res.t.size == n
    k = np.arange(n)
    assert res.metrics["iae"] == pytest.approx(ts * (1 - a ** n) / (1 - a), abs=1e-12)
    assert res.metrics["ise"] == pytest.approx(ts * np.sum(a ** (2 * k)), abs=1e-12)


def test_step_value_definitions_on_hand_made_samples():
    """A falling step (negative step size, nonzero initial value) on a hand-made response."""
    t = np.arange(8) * 0.5
    y = np.array([3.0, 2.5, 1.5, 0.8, 0.9, 1.02, 0.99, 1.0])[:, None]  # from 3 to 1: D = -2
    assert step_value("overshoot", t, y) == pytest.approx(100 * 0.2 / 2)
    # |y - 1| = 2, 1.5, 0.5, 0.2, 0.1, 0.02, 0.01, 0: last outside 0.04 (2 %) at t = 2.0, outside 0.24 at 1.0
    assert step_value("settling_time", t, y, band=0.02) == pytest.approx(2.5)
    assert step_value("settling_time", t, y, band=0.12) == pytest.approx(1.5)
    # 10 %: y <= 2.8 first at t = 0.5; 90 %: y <= 1.2 first at t = 1.5
    assert step_value("rise_time", t, y) == pytest.approx(1.0)
    # the last sample outside the band: not settled within the window
    assert np.isnan(step_value("settling_time", t[:4], np.array([0.0, 1.5, 0.5, 1.3])[:, None], y_final=[1.0]))
    assert integral_value("iae", t, np.ones((8, 1)), "hold", 0.5) == pytest.approx(4.0)
    assert integral_value("iae", t, np.ones((8, 1))) == pytest.approx(3.5)


def test_metric_parameters_are_checked_with_their_location(write_text):
    path = write_text("""
        simulation: {duration: 1.0}
        blocks:
          ref: {type: constant, value: 1.0}
        metrics:
          - {name: a, kind: settling_time, signal: ref.y, band: 2}
          - {name: b, kind: rmse, signal: ref.y, band: 0.05}
          - {name: c, kind: rise_time, signal: ref.y, rise: [0.9, 0.1]}
          - {name: d, kind: iae, signal: ref.y, rule: simpson}
          - {name: e, kind: overshot, signal: ref.y}
        """)
    with pytest.raises(DiagramError) as err:
        simulate(path)
    text = str(err.value)
    print(text)
    assert "d.yaml:6:" in text and "'band' must be a fraction of the step in (0, 1), got 2" in text
    assert "d.yaml:7:" in text and "'band' applies to metrics of kind settling_time, not rmse" in text
    assert "d.yaml:8:" in text and "'rise' must be [low, high]" in text
    assert "d.yaml:9:" in text and "'rule' must be one of trapezoid, hold" in text
    assert "d.yaml:10:" in text and "overshoot" in text


def test_kinds_are_declared_once():
    from coordsim.engine.diagram import grammar, reader
    from coordsim.engine.diagram.schema import diagram_schema

    assert reader.METRIC_KINDS is METRIC_KINDS and grammar.METRIC_KINDS is METRIC_KINDS
    metric = diagram_schema()["properties"]["metrics"]["items"]
    assert metric["properties"]["kind"]["enum"] == list(METRIC_KINDS)
    assert set(METRIC_PARAMS) <= set(metric["properties"])


def test_resolved_diagram_keeps_the_metric_parameters(run_text, tmp_path):
    from coordsim.engine.diagram.writer import resolved_yaml

    res = run_text("""
        simulation: {duration: 4.0, dt: 0.01}
        blocks:
          ref: {type: step, step_time: 0.0, final: 1.0}
          plant: {type: transfer_function, num: [4.0], den: [1.0, 1.0, 4.0]}
        connections:
          - ref.y -> plant.u
        metrics:
          - {name: ts, kind: settling_time, band: 0.05, signal: plant.y, reference: ref.y}
        """)
    again = tmp_path / "again.yaml"
    again.write_text(resolved_yaml(res.diagram))
    assert simulate(again).metrics["ts"] == res.metrics["ts"]
    assert "band: 0.05" in again.read_text()
