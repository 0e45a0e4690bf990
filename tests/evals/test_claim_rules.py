"""Rules that keep the bundled claims honest (engine/reproduce/, the diagrams' ``claims:``):

* a claim whose sentence compares two cases (two runs) compares figures of both: it declares
  them in ``compares:`` and at least one ``holds_if`` entry sets a figure of one against a
  figure of the other (a reduction ``relative_to`` another case reads both). A claim that
  compares figures of one case only must say so (``compares: [that case]``: the seed's
  sentence is about one run, e.g. two predictors side by side in it, or two windows of it);
* the numbers a claim's reason states are the run's own (``{{figure}}`` in its note);
* the figures that are not metrics (a block's state trajectory, the linearised loop) are
  checked against independent computations.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coordsim.engine.errors import DiagramError
from coordsim.engine.reproduce.reproduce import (FigureRef, _section, loop_figure, reproduce, seed_diagrams,
                                                 settling_sample, state_history)
from coordsim.engine.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"


def _claims():
    for path in seed_diagrams(ROOT):
        sec = _section(path)
        for claim in sec.claims:
            yield path.name, claim


def _same_case_figure_comparisons(claim) -> set:
    """The cases of comparisons that set a figure against another figure of the same case."""
    return {lhs.case for lhs, _, rhs in claim.comparisons
            if isinstance(lhs, FigureRef) and isinstance(rhs, FigureRef) and lhs.case == rhs.case}


def test_every_bundled_claim_compares_what_its_sentence_compares():
    n, one_run, two = 0, [], []
    for name, claim in _claims():
        n += 1
        declared = set(claim.compares)
        assert declared <= claim.reached, (name, claim.claim, declared - claim.reached)
        if len(declared) >= 2:
            assert claim.crossing, (name, claim.claim, "compares several cases but each test reads one")
            two.append(claim.claim)
        if len(claim.reached) == 1 and _same_case_figure_comparisons(claim):
            # figures of one case set against each other: only for a sentence about one run
            assert declared == claim.reached, (
                f"{name}: claim '{claim.claim}' compares figures of case {sorted(claim.reached)} only; if the "
                f"seed's sentence compares two cases, compare a figure of each and list them in 'compares:', "
                f"else declare 'compares: [that case]' (a sentence about one run)")
            one_run.append(claim.claim)
    assert n >= 80
    assert one_run and two


def test_the_ch5_y_force_claim_compares_the_coordinated_and_the_uncoordinated_run():
    sec = _section(DIAGRAMS / "ch5_two_robots_kbc.yaml")
    (claim,) = [c for c in sec.claims if c.claim.startswith("with no motion in Y the internal force in Y")]
    assert set(claim.compares) == {"without KBC", "KBC, neural predictor of Sec. 5.5 (3 s warm-up)"}
    assert claim.crossing
    sides = {(x.case, x.figure) for lhs, _, rhs in claim.comparisons for x in (lhs, rhs)}
    assert ("KBC, neural predictor of Sec. 5.5 (3 s warm-up)", "f_I,x RMS 2001-3000 (N)") in sides
    assert not claim.expected  # recorded as failing, with the reason
    assert "{{" in claim.note  # ... whose numbers the run supplies


def test_every_ch77_claim_is_also_tested_on_the_printed_d_with_rows_3_4_negated():
    sec = _section(DIAGRAMS / "ch7_two_robots_nnbc.yaml")
    closest = {"5 kg, NNBC 15 hidden, D printed with rows 3-4 negated",
               "10 kg, NNBC 20 hidden, D printed with rows 3-4 negated"}
    ours = {"5 kg, NNBC 15 hidden, internal D (default)", "10 kg, NNBC 20 hidden, internal D (default)"}

    def tests(claim):  # the figures and bounds a claim tests, whichever case they come from
        return sorted((lhs.figure, op, rhs) for lhs, op, rhs in claim.comparisons)

    on_ours = [c for c in sec.claims if c.case in ours]
    on_closest = [c for c in sec.claims if c.case in closest]
    assert len(on_ours) == 4
    for c in on_ours:
        twin = [d for d in on_closest if tests(d) == tests(c) and d.claim.split(":")[0] == c.claim.split(":")[0]]
        assert len(twin) == 1, c.claim


def _section_text(claims: str) -> str:
    return f"""
simulation: {{duration: 1.0}}
blocks:
  r: {{type: ramp, slope: 2.0, sample_time: 0.1}}
connections: []
metrics:
  - {{name: peak, kind: max_abs, signal: r.y}}
  - {{name: end, kind: final, signal: r.y}}
reproduce:
  experiment: ramps
  cases:
    - label: steep
      figures: [{{metric: peak}}, {{metric: end}}]
    - label: flat
      set: {{r.slope: 1.0}}
      figures: [{{metric: peak}}, {{metric: end}}]
  claims:
{claims}
"""


def test_a_claim_that_declares_two_cases_but_compares_one_is_refused(write_text):
    # each entry reads one case (the bent form: the other run is only tested against a number)
    text = _section_text("""    - claim: "the steep ramp peaks higher than the flat one"
      compares: [steep, flat]
      holds_if:
        - [{case: steep, figure: peak}, ">=", {case: steep, figure: end}]
        - [{case: flat, figure: peak}, ">", 0.0]""")
    with pytest.raises(DiagramError) as err:
        _section(write_text(text))
    msg = str(err.value)
    assert "d.yaml:18:" in msg and "'compares'" in msg and "figure of one against a figure of another" in msg
    fixed = text.replace("{case: steep, figure: end}", "{case: flat, figure: peak}")
    assert _section(write_text(fixed)).claims[0].crossing
    with pytest.raises(DiagramError, match="compares case 'flat' .* no test of the claim reads"):
        _section(write_text(text.replace('        - [{case: flat, figure: peak}, ">", 0.0]', "")))
    with pytest.raises(DiagramError, match="'compares' names no case 'nowhere'"):
        _section(write_text(text.replace("compares: [steep, flat]", "compares: [steep, nowhere]")))


def test_the_numbers_of_a_reason_are_the_runs(write_text):
    text = _section_text("""    - claim: "the flat ramp peaks higher than the steep one"
      expected: fails
      compares: [steep, flat]
      holds_if: [[{case: flat, figure: peak}, ">", {case: steep, figure: peak}]]
      note: "it peaks at {{flat | peak}}, the steep one at {{steep | peak}}" """)
    rep = reproduce([write_text(text)])
    (claim,) = rep.claims
    assert claim.holds is False and claim.as_recorded
    # the ramp's last sample is t = 1 s (duration 1 s): slope 1 peaks at 1, slope 2 at 2
    assert claim.note == "it peaks at 1, the steep one at 2"
    with pytest.raises(DiagramError, match="has no figure 'peek'"):
        _section(write_text(text.replace("{{flat | peak}}", "{{flat | peek}}")))


def test_settling_sample_is_the_first_sample_from_which_the_trajectory_stays_in_the_band():
    # distances to the end 4, 3, 0.1, 0.3, 0.05, 0: with band 0.1 (0.4) sample 2 on stays inside
    h = np.array([[4.0, 0.0], [3.0, 0.0], [0.1, 0.0], [0.0, 0.3], [0.05, 0.0], [0.0, 0.0]])
    assert settling_sample(h, 0.1) == 2
    assert settling_sample(h, 0.05) == 4  # 0.2: 0.3 at sample 3 is outside
    assert settling_sample(np.ones((5, 3)), 0.05) == 0


DELAY = """
simulation: {duration: 2.0, seed: 3}
blocks:
  w: {type: sine, amplitude: 1.0, frequency: 0.7, sample_time: 0.05}
  hold: {type: delay, sample_time: 0.1, n: 2, initial: [0.25]}
connections:
  - w.y -> hold.u
log: [w.y, hold.y]
"""


def test_a_state_history_is_the_state_the_block_holds_at_each_of_its_samples(write_text):
    path = write_text(DELAY)
    names, hist = state_history(path, {}, "hold", ["z["])
    res = simulate(path)
    t, u, y = np.asarray(res.t), np.asarray(res["w.y"]).ravel(), np.asarray(res["hold.y"]).ravel()
    hits = np.arange(0, len(t), 2)  # the delay's samples on the 0.05 s base tick
    assert hist.shape == (len(hits) + 1, len(names)) == (22, 2)  # t = 0 ... 2 s: 21 samples, then the end
    past1 = np.r_[0.25, u[hits][:-1]]            # u(j-1) at sample j, the initial value before
    past2 = np.r_[0.25, 0.25, u[hits][:-2]]      # u(j-2): the delay's output
    np.testing.assert_array_equal(y[hits], past2)
    assert any(np.array_equal(hist[:-1, c], past2) for c in range(2))
    assert any(np.array_equal(hist[:-1, c], past1) for c in range(2))
    with pytest.raises(ValueError, match="no state element named 'W\\["):
        state_history(path, {}, "hold", ["W["])


def test_the_spectral_radius_of_the_linear_pi_loop_is_that_of_its_characteristic_polynomial():
    # The boiler A(z^-1) y = z^-18 (b1 z^-1 + b2 z^-2) u (ARMAX block docstring) under
    # u = Kp e + KI sum_{j<=k} e(j), e = y - r (pid, sign -1, backward integrator, sample gains):
    # the closed loop's poles are the roots of A(z)(1 - z^-1) - B(z) z^-18 (Kp (1 - z^-1) + KI).
    a, b, d, kp, ki = [1.0, -0.45181, -0.47546], [-0.04560, -0.00404], 18, 2.2, 0.3
    n = 2 + 1 + d + 2  # powers of z^-1 in the polynomial
    poly = np.zeros(n + 1)
    poly[:3] += a
    poly[1:4] -= a
    for j, bj in enumerate(b):
        poly[d + 1 + j] -= bj * (kp + ki)
        poly[d + 2 + j] += bj * kp
    want = max(abs(np.roots(poly)))
    linear = {"actuator.dead_zone": 0.0, "actuator.u_min": float("-inf"), "actuator.u_max": float("inf")}
    got = loop_figure(DIAGRAMS / "ch7_thermal_pi.yaml", linear, "spectral_radius", "pi.u")
    assert got == pytest.approx(want, rel=1e-9)
    assert got > 1.0  # the linear loop is unstable at the seed's gains


def test_a_state_or_analysis_figure_with_wrong_keys_is_a_located_error(write_text):
    base = _section_text('    - claim: "x"\n      holds_if: [[{case: steep, figure: peak}, ">", 0]]')
    bad = base.replace("figures: [{metric: peak}, {metric: end}]\n    - label: flat",
                       "figures: [{metric: peak}, {metric: end}, {state: r, measure: settling_sample}]\n"
                       "    - label: flat")
    with pytest.raises(DiagramError, match="'elements' is a non-empty list"):
        _section(write_text(bad))
    bad = base.replace("figures: [{metric: peak}, {metric: end}]\n    - label: flat",
                       "figures: [{metric: peak}, {analysis: spectral_radius, break_at: r.y, index: 1}]\n"
                       "    - label: flat")
    with pytest.raises(DiagramError, match="'index' applies only to a metric figure"):
        _section(write_text(bad))
