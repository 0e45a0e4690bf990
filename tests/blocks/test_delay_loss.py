"""The computing-delay / output-loss element (seed Ch. 8) inside the engine's integration."""
from __future__ import annotations

import control
import numpy as np
import pytest

from coordsim.engine.analysis.delay_margins import fractional_delay_c2d
from coordsim.engine.errors import DiagramError

LOOP = """
simulation: {{duration: {duration}, max_step: 0.005}}
blocks:
  ref: {{type: constant, value: 1.0}}
  ctrl: {{type: pid, sample_time: 0.1, kp: {kp}, ki: 1.0}}
  delay: {{type: computing_delay, sample_time: 0.1, {delay}}}
  plant: {{type: state_space, A: [[0.0, 1.0], [-2.0, -0.5]], B: [[0.0], [1.0]], C: [[1.0, 0.0]]}}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> delay.u
  - delay.y -> plant.u
"""


def _reference(xi, kp=4.0, ki=1.0, n=40, Ts=0.1, lost=()):
    """Exact sampled-data loop with the fractional-delay ZOH model of the analysis library."""
    plant = control.ss([[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]], [[1.0, 0.0]], 0)
    m = fractional_delay_c2d(plant, Ts, xi)
    x = np.zeros(2)
    u_prev_applied, integ, ys = 0.0, 0.0, []
    for k in range(n):
        y = float((m.C @ x)[0])
        ys.append(y)
        e = 1.0 - y
        integ += Ts * e
        u = kp * e + ki * integ
        if k in lost:
            u = u_prev_applied
        x = m.Phi @ x + m.Gamma0[:, 0] * u + m.Gamma1[:, 0] * u_prev_applied
        u_prev_applied = u
    return np.array(ys)


@pytest.mark.parametrize("xi", [0.0, 0.013, 0.05, 0.0999])
def test_constant_delay_equals_fractional_zoh(run_text, xi):
    res = run_text(LOOP.format(duration=3.9, kp=4.0, delay=f"delay: {xi}"))
    np.testing.assert_allclose(res["plant.y"][:, 0], _reference(xi), rtol=0, atol=1e-9)
    assert np.all(res["delay.lost"] == 0)


def test_delay_beyond_sample_time_loses_every_output_when_asked(run_text):
    res = run_text(LOOP.format(duration=1.0, kp=4.0, delay="delay: 0.1, on_overrun: lose"))
    assert np.all(res["delay.lost"] == 1)
    np.testing.assert_array_equal(res["delay.y"], 0.0)  # nothing ever arrives
    np.testing.assert_allclose(res["plant.y"], 0.0)


@pytest.mark.parametrize("delay", ["delay: 0.1", "delay: 0.25", "delay: 0.1, on_overrun: error"])
def test_constant_delay_beyond_sample_time_is_refused_naming_transport_delay(write_text, capsys, delay):
    """Through validate and through run: a located parameter problem pointing at transport_delay."""
    from coordsim.cli import main as cli_main
    from coordsim.engine.simulate import simulate

    path = write_text(LOOP.format(duration=1.0, kp=4.0, delay=delay))
    assert cli_main(["validate", str(path)]) == 1
    text = capsys.readouterr()
    text = text.out + text.err
    print(text)
    assert "d.yaml:6:" in text and "block 'delay'" in text
    assert ">= the sample time 0.1 s" in text and "transport_delay" in text and "on_overrun: lose" in text
    with pytest.raises(DiagramError, match="transport_delay") as err:
        simulate(path)
    assert "d.yaml:6:" in str(err.value)
    assert cli_main(["run", str(path), "-o", str(path.parent / "out")]) == 1
    assert "transport_delay" in "".join(capsys.readouterr())


@pytest.mark.parametrize("delay, message", [
    ("distribution: uniform, low: 0.0, high: 0.1, on_overrun: error", "uniform delay reaches 0.1 s"),
    ("distribution: normal, mean: 0.01, std: 0.001, on_overrun: error", "normal delay exceeds"),
    ("distribution: histogram, edges: [0.0, 0.05, 0.2], weights: [1, 1], on_overrun: error", "histogram delay reaches 0.2 s"),
])
def test_on_overrun_error_refuses_random_delays_that_can_reach_the_sample_time(write_text, delay, message):
    from coordsim.engine.simulate import simulate

    with pytest.raises(DiagramError, match=message):
        simulate(write_text(LOOP.format(duration=1.0, kp=4.0, delay=delay)))


def test_on_overrun_error_accepts_delays_below_the_sample_time(run_text):
    res = run_text(LOOP.format(duration=1.0, kp=4.0,
                               delay="distribution: uniform, low: 0.0, high: 0.09, on_overrun: error"))
    assert np.all(res["delay.lost"] == 0)
    res = run_text(LOOP.format(duration=3.9, kp=4.0, delay="delay: 0.05, on_overrun: error"))
    np.testing.assert_allclose(res["plant.y"][:, 0], _reference(0.05), rtol=0, atol=1e-9)


def test_run_of_lost_outputs_holds_the_previous_value(run_text):
    res = run_text(LOOP.format(duration=3.9, kp=4.0, delay="delay: 0.02, loss_start: 1.0, loss_count: 10"))
    lost = res["delay.lost"][:, 0]
    t = res.t
    assert np.array_equal(np.nonzero(lost)[0], np.arange(10, 20))
    ref = _reference(0.02, lost=set(range(10, 20)))
    np.testing.assert_allclose(res["plant.y"][:, 0], ref, atol=1e-9)
    # the applied output is frozen through the losses
    y = res["delay.y"][:, 0]
    assert np.all(y[(t > 1.0) & (t < 2.0 + 1e-9)] == y[10])


def test_triggered_losses_start_at_the_crossing(run_text):
    text = LOOP.format(duration=2.0, kp=4.0, delay="delay: 0.0, loss_trigger: true, loss_threshold: 0.5, loss_count: 3")
    text += "  - plant.y -> delay.trigger\n"
    res = run_text(text)
    y = res["plant.y"][:, 0]
    first = int(np.argmax(y >= 0.5))
    assert np.array_equal(np.nonzero(res["delay.lost"][:, 0])[0], np.arange(first, first + 3))


def test_random_delay_is_reproducible_and_in_range(run_text):
    text = LOOP.format(duration=5.0, kp=4.0, delay="distribution: uniform, low: 0.01, high: 0.09")
    a, b = run_text(text), run_text(text)
    c = run_text(text, seed=5)
    xi = a["delay.xi"][:, 0]
    assert np.all((xi >= 0.01) & (xi <= 0.09)) and xi.std() > 0.01
    np.testing.assert_array_equal(a["plant.y"], b["plant.y"])
    assert not np.array_equal(a["delay.xi"], c["delay.xi"])


def test_histogram_and_probability_losses(run_text):
    text = LOOP.format(duration=300.0, kp=4.0,
                       delay="distribution: histogram, edges: [0.0, 0.02, 0.2], weights: [3, 1], loss_probability: 0.2")
    res = run_text(text)
    xi = res["delay.xi"][:, 0]
    # P(xi >= Ts = 0.1) = 1/4 * (0.1 / 0.18); independent losses 0.2
    p_lost = 1 - (1 - 0.25 * 0.1 / 0.18) * (1 - 0.2)
    assert res["delay.lost"].mean() == pytest.approx(p_lost, abs=0.03)
    assert np.mean(xi < 0.02) == pytest.approx(0.75, abs=0.03)


def test_switch_inside_a_multi_tick_period(run_text):
    """Sample time 0.1 s on a 0.02 s base tick: a 0.05 s delay switches at the third tick."""
    text = LOOP.format(duration=1.0, kp=4.0, delay="delay: 0.05").replace(
        "ref: {type: constant, value: 1.0}", "ref: {type: constant, value: 1.0}\n  fast: {type: gain, k: 1.0, sample_time: 0.02}")
    text += "  - delay.y -> fast.u\n"
    res = run_text(text)
    t, y = res.t, res["delay.y"][:, 0]
    u = res["ctrl.u"][:, 0]
    k = np.searchsorted(t, 0.3 - 1e-9)
    assert y[k] == u[np.searchsorted(t, 0.2 - 1e-9)]          # at 0.30 the 0.2 sample is still applied
    assert y[np.searchsorted(t, 0.36 - 1e-9)] == u[k]          # from 0.35 on the 0.3 sample is
    np.testing.assert_allclose(res["plant.y"][::5, 0], _reference(0.05, n=11), atol=1e-9)


def test_two_delay_blocks_are_rejected(write_text):
    from coordsim.engine.simulate import simulate
    text = LOOP.format(duration=1.0, kp=4.0, delay="delay: 0.01").replace(
        "  plant:", "  delay2: {type: computing_delay, sample_time: 0.1, delay: 0.02}\n  plant:") + "  - ctrl.u -> delay2.u\n"
    with pytest.raises(DiagramError, match="at most one computing-delay block"):
        simulate(write_text(text))


@pytest.mark.parametrize("xi", [0.0123, 0.0371, 0.0999, 0.05])
def test_delayed_step_into_integrator_is_the_analytic_ramp(run_text, xi):
    """xi is not a multiple of the 1 ms substep: the switch must still fall exactly at t = 0.2 + xi."""
    res = run_text(f"""
        simulation: {{duration: 1.0, max_step: 0.001}}
        blocks:
          s: {{type: step, step_time: 0.2, final: 1.0, sample_time: 0.1}}
          delay: {{type: computing_delay, sample_time: 0.1, delay: {xi}}}
          integ: {{type: ode, states: [x], inputs: [u], rhs: ["u"], x0: [0.0]}}
        connections:
          - s.y -> delay.u
          - delay.y -> integ.u
        """)
    t = res.t
    expected = np.maximum(t - (0.2 + xi), 0.0)
    np.testing.assert_allclose(res["integ.x"][:, 0], expected, rtol=0, atol=1e-12)
