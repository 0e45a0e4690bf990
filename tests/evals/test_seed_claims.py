"""The seed's qualitative claims as the reproduction report tests them on our runs
(engine/reproduce/, the diagrams' ``claims:``): a regression guard over every bundled
experiment.

Every claim must get the verdict its diagram records: it holds, or it is recorded as
failing (``expected: fails``, with the reason: the seed's literal readings, set-ups the seed
leaves open). The claims named here are the bar and must hold (issue 3; for Ch. 6 and 8
the corrected readings, the single corrected erratum, the coordinated cost of Tables 8.2/8.4).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coordsim.engine.reproduce.reproduce import reproduce, seed_diagrams

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"

BAR = {
    "ch3_linear_kbc.yaml": ["the KBC lowers the RMS tracking error of the P-controlled linear plant"],
    "ch3_robot_kbc.yaml": ["the KBC lowers the RMS tracking error of joint 1 with an inexact inertia matrix",
                           "the KBC lowers the RMS tracking error of joint 1 with the exact inertia matrix"],
    "ch4_predictor_linear.yaml": ["after 4000 samples of training the relative RMS prediction error is below 5 %"],
    "ch4_predictor_robot.yaml": ["in updating mode the prediction error stays lower after the switch time",
                                 "in training-operation mode the prediction fails after the switch"],
    "ch6_cylindrical_collision.yaml": ["the same with the corrected rules (atan2",
                                       "the same with R3-1/R3-2 as printed except the angular test"],
    "ch6_revolute_collision.yaml": ["the same with R4-7/R4-8 as printed except the Eq. 6.5/6.6 denominator"],
    "ch8_two_robots.yaml": ["the KBC lowers the cost J", "the NNBC lowers the cost J",
                            "(variant: the KBC's rules read the force predicted"],
    "ch7_thermal_nn.yaml": ["the NN controller tracks better than the PI controller (dead zone 5, R = 0)",
                            "the NN controller tracks better than the PI controller with process noise",
                            "training with -D(G) 'instantly results in the NN's divergence'"],
}


ALL = [p.name for p in seed_diagrams(DIAGRAMS.parent)]


def test_the_bar_names_bundled_diagrams():
    assert set(BAR) <= set(ALL) and len(ALL) == 14


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_every_claim_gets_its_recorded_verdict(name):
    rep = reproduce([DIAGRAMS / name])
    assert not rep.failed, [r.status for r in rep.failed]
    assert rep.claims
    off = [(c.claim, c.verdict, c.evidence) for c in rep.claims if not c.as_recorded]
    assert not off, off
    for prefix in BAR.get(name, []):
        match = [c for c in rep.claims if c.claim.startswith(prefix)]
        assert len(match) == 1, prefix
        assert match[0].holds is True, (match[0].claim, match[0].evidence)
    assert rep.plots and all(p.panels or p.curves for p in rep.plots)  # signals, or a figure against a parameter


@pytest.mark.slow
def test_ch8_two_robots_delays_the_whole_torque_as_the_uncoordinated_diagram_does():
    # ch8_two_robots feeds the servo level the delayed total torque through its tau_c inputs
    # (delayed total minus the servos' own torque); without a coordinator this must be the
    # plant of ch8_output_loss, where the delay element drives the arms directly.
    from coordsim.engine.simulate import simulate

    off = {"kbc.start_time": 1e9, "kbc.excitation_std": 0.0}
    loss = {"cdelay.loss_start": 12.5, "cdelay.loss_count": 10, "hold.n": 1}
    ours = simulate(DIAGRAMS / "ch8_two_robots.yaml", {**off, **loss})
    ref = simulate(DIAGRAMS / "ch8_output_loss.yaml", {"cdelay.loss_start": 12.5, "cdelay.loss_count": 10})
    # one whole sample of delay shifts the torque by a sample: not the reference's run
    assert ours.metrics["J"] != pytest.approx(ref.metrics["J"], rel=1e-9)
    same = simulate(DIAGRAMS / "ch8_two_robots.yaml", {**off, "cdelay.loss_start": 12.5, "cdelay.loss_count": 10})
    assert same.metrics["J"] == pytest.approx(ref.metrics["J"], rel=1e-9)
    np.testing.assert_allclose(same["servo.f_int"], ref["object.f_int"], rtol=1e-7, atol=1e-7)
    # A delay inside the sample: the part file's discrete torque sums would pass the switch at
    # t_k + xi on only at the next sample; run at 1 ms they pass it on at t_k + xi.
    frac = {**off, "cdelay.delay": 0.004}
    want = simulate(DIAGRAMS / "ch8_output_loss.yaml", {"cdelay.delay": 0.004}).metrics["J"]
    late = simulate(DIAGRAMS / "ch8_two_robots.yaml", frac).metrics["J"]
    fast = simulate(DIAGRAMS / "ch8_two_robots.yaml", {**frac, "servo/tau1.sample_time": 0.001,
                                                       "servo/tau2.sample_time": 0.001}).metrics["J"]
    assert abs(fast - want) < 0.1 * abs(late - want)
    assert fast == pytest.approx(want, rel=1e-4)
