"""The seed's qualitative claims as the reproduction report tests them on our runs
(engine/reproduce/, the diagrams' ``claims:``): a regression guard over every bundled
experiment.

Every claim must get the verdict its diagram records: it holds, or it is recorded as
failing (``expected: fails``, with the reason: the seed's literal readings, set-ups the seed
leaves open). The claims that issue 3 sets as the bar are named here and must hold.
"""
from __future__ import annotations

from pathlib import Path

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
    "ch7_thermal_nn.yaml": ["the NN controller tracks better than the PI controller (dead zone 5, R = 0)",
                            "the NN controller tracks better than the PI controller with process noise",
                            "training with -D(G) 'instantly results in the NN's divergence'"],
}


ALL = [p.name for p in seed_diagrams(DIAGRAMS.parent)]


def test_the_bar_names_bundled_diagrams():
    assert set(BAR) <= set(ALL) and len(ALL) == 12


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
    assert rep.plots and all(p.panels for p in rep.plots)
