"""The seed's qualitative claims of Ch. 3, 4 and 7.5 that issue 3 sets as the bar, as the
reproduction report tests them on our runs (engine/reproduce.py, the diagrams' ``claims:``).

Every claim of these diagrams must be evaluated (no figure missing); the ones named here must
hold. Claims that the diagrams record as failing (the literal readings of the seed, the
trivial-predictor comparison, the scaled-input controller) are reported by
``coordsim reproduce`` and are not asserted either way here.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from coordsim.engine.reproduce import reproduce

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"

BAR = {
    "ch3_linear_kbc.yaml": ["the KBC lowers the RMS tracking error of the P-controlled linear plant"],
    "ch3_robot_kbc.yaml": ["the KBC lowers the RMS tracking error of joint 1 with an inexact inertia matrix",
                           "the KBC lowers the RMS tracking error of joint 1 with the exact inertia matrix"],
    "ch4_predictor_linear.yaml": ["after 4000 samples of training the relative RMS prediction error is below 5 %"],
    "ch4_predictor_robot.yaml": ["in updating mode the prediction error stays lower after the switch time",
                                 "in training-operation mode the prediction fails after the switch"],
    "ch7_thermal_nn.yaml": ["the NN controller tracks better than the PI controller (dead zone 5, R = 0)",
                            "the NN controller tracks better than the PI controller with process noise",
                            "training with -D(G) 'instantly results in the NN's divergence'"],
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BAR))
def test_the_seeds_claims_hold(name):
    rep = reproduce([DIAGRAMS / name])
    assert not rep.failed, [r.status for r in rep.failed]
    assert rep.claims and all(c.holds is not None for c in rep.claims), [c.evidence for c in rep.claims]
    for prefix in BAR[name]:
        match = [c for c in rep.claims if c.claim.startswith(prefix)]
        assert len(match) == 1, prefix
        assert match[0].holds is True, (match[0].claim, match[0].evidence)
    assert rep.plots and all(p.panels for p in rep.plots)
