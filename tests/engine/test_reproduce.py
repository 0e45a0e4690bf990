"""The reproduction report: cases run, figures picked, reductions against other cases, the seed's
claims tested on the figures, and the plots drawn into the Markdown report."""
from __future__ import annotations

import re

import numpy as np
import pytest
from coordsim.engine.errors import DiagramError
from coordsim.engine.reproduce.reproduce import check_section, format_table, reproduce, write_markdown

TEXT = """
simulation: {duration: 1.0}
blocks:
  r: {type: ramp, slope: 2.0, sample_time: 0.1}
connections: []
metrics:
  - {name: m, kind: max_abs, signal: r.y, windows: [[0, 0.5], [0, 1.1]]}
reproduce:
  experiment: ramps
  cases:
    - label: base
      figures: [{metric: m, index: 1, seed: 2.5, source: "Table 0"}]
    - label: half
      set: {r.slope: 1.0}
      figures: [{metric: m, index: 1, relative_to: base, seed: 40, label: peak reduction}]
    - label: broken
      set: {r.slope: fast}
      figures: [{metric: m, index: 0}]
    - label: steep
      set: {r.slope: 1.0e+13}
      figures: [{metric: m, label: "m, whole run", index: 1}]
  claims:
    - claim: "halving the slope halves the peak"
      source: "Sec. 0"
      case: half
      holds_if:
        - [peak reduction, ">", 49.0]
        - [peak reduction, "<", 51.0]
    - claim: "the base peak is below the steep one"
      holds_if: [[{case: base, figure: "m[1]"}, "<", {case: steep, figure: "m, whole run"}]]
    - claim: "a steep ramp leaves the divergence bound"
      diverges: [steep]
      runs_through: [base]
    - claim: "the half ramp peaks above 60 %"
      case: half
      holds_if: [[peak reduction, ">", 60]]
      expected: fails
      note: "it cannot"
    - claim: "the broken case is quick"
      holds_if: [[{case: broken, figure: "m[0]"}, "<", 1]]
  plots:
    - {title: "ramps", seed_figure: "Fig. 0.1", cases: [base, half], panels: [r.y, [r.y]], window: [0, 0.5]}
    - {title: "not logged", panels: [r.z]}
"""


def test_cases_figures_and_reductions(write_text, tmp_path):
    rep = reproduce([write_text(TEXT)])
    by_case = {r.case: r for r in rep.rows}
    assert by_case["base"].ours == pytest.approx(2.0) and by_case["base"].ratio == pytest.approx(0.8)
    assert by_case["half"].ours == pytest.approx(50.0)
    assert by_case["broken"].status.startswith("failed") and "slope" in by_case["broken"].status
    assert by_case["steep"].diverged
    table = format_table(rep)
    assert "ramps" in table and "Table 0" not in table.splitlines()[0]
    out = tmp_path / "r.md"
    write_markdown(rep, out)
    assert "| base | m[1] | 2 | 2.5 | 0.8 |" in out.read_text()


def test_claims_are_tested_on_the_figures(write_text, tmp_path):
    rep = reproduce([write_text(TEXT)])
    got = {c.claim: c for c in rep.claims}
    assert got["halving the slope halves the peak"].holds is True
    assert "peak reduction = 50 > 49" in got["halving the slope halves the peak"].evidence
    # the steep run diverged: a metric of the samples before the divergence proves nothing
    assert got["the base peak is below the steep one"].holds is None
    assert "m, whole run (steep): the run diverged at t = " in got["the base peak is below the steep one"].evidence
    assert got["a steep ramp leaves the divergence bound"].holds is True
    assert got["the half ramp peaks above 60 %"].holds is False
    assert "(fails)" in got["the half ramp peaks above 60 %"].evidence
    assert got["the broken case is quick"].holds is None  # a failed run proves nothing
    table = format_table(rep)
    assert "The seed's claims: 2 of 5 hold in our runs, 1 does not, 2 could not be evaluated." in table
    assert "1 is recorded in the diagrams as not holding" in table
    assert "2 verdict(s) differ from what the diagrams record" in table  # the two not evaluated
    assert got["the half ramp peaks above 60 %"].as_recorded and not got["the broken case is quick"].as_recorded
    assert "does not hold: the half ramp peaks above 60 % (ramps) -- it cannot" in table
    out = tmp_path / "r.md"
    write_markdown(rep, out)
    text = out.read_text()
    assert "| ramps | the half ramp peaks above 60 % |  | **NO** |" in text
    assert "| ramps | halving the slope halves the peak | Sec. 0 | yes |" in text


def test_plots_are_drawn_into_the_report(write_text, tmp_path):
    rep = reproduce([write_text(TEXT)])
    assert [p.title for p in rep.plots] == ["ramps", "not logged"]
    ramps = rep.plots[0]
    labels = [line[0] for line in ramps.panels[0]]
    assert labels == ["r.y (base)", "r.y (half)"]
    np.testing.assert_allclose(ramps.panels[0][1][2][:, 0], np.arange(11) * 0.1)  # slope 1 ramp, logged
    out = tmp_path / "r.md"
    written = write_markdown(rep, out)
    assert [p.name for p in written] == ["d_1.png", "d_2.png"] and all(p.stat().st_size > 1000 for p in written)
    text = out.read_text()
    assert "![ramps (corresponds to seed Fig. 0.1)](r_figures/d_1.png)" in text
    assert "'r.z': not logged by the run." in text  # one case: signals are not labelled with it
    # a later report with fewer plots removes the stale pictures
    rep.plots = rep.plots[:1]
    write_markdown(rep, out)
    assert not (tmp_path / "r_figures" / "d_2.png").exists()


def test_only_keeps_the_claims_and_plots_whose_cases_ran(write_text):
    rep = reproduce([write_text(TEXT)], only="half")
    assert {r.case for r in rep.rows} == {"half"}
    assert [c.claim for c in rep.claims] == ["halving the slope halves the peak", "the half ramp peaks above 60 %"]
    assert rep.plots == []


@pytest.mark.parametrize("old,new,phrase", [
    ("[peak reduction, \">\", 49.0]", "[peak reduction, \"~\", 49.0]", "each 'holds_if' entry is [figure, op, figure or number]"),
    ("[peak reduction, \">\", 49.0]", "[\"m[1]\", \">\", 49.0]",
     "case 'half' has no figure 'm[1]' (figures: peak reduction)"),
    ("case: half\n      holds_if:\n        - [peak reduction", "holds_if:\n        - [peak reduction",
     "figure 'peak reduction' names no case"),
    ("diverges: [steep]", "diverges: [stee]", "'diverges' names no case 'stee'"),
    ("expected: fails\n      note: \"it cannot\"", "expected: fails", "recorded as failing needs a 'note'"),
    ("expected: fails\n", "expected: no\n", "'expected' is 'holds' (default) or 'fails'"),
    ("cases: [base, half], panels: [r.y, [r.y]]", "cases: [base, hal], panels: [r.y]", "no case 'hal'"),
    ("panels: [r.z]", "panels: [rz]", "a panel is a signal 'block.port'"),
    ("window: [0, 0.5]", "window: [0.5, 0]", "'window' is [start, stop]"),
    ("  plots:", "  plotz:", "unknown key 'plotz' in the reproduce section (did you mean 'plots'?)"),
    ("figures: [{metric: m, index: 0}]", "figures: [{metric: m}]", "the metric has 2 windows; give 'index' (0 to 1)"),
    ("figures: [{metric: m, index: 0}]", "figures: [{metric: m, index: 2}]", "'index: 2' is out of range (the metric has 2"),
    ("figures: [{metric: m, index: 0}]", "figures: [{metric: mm, index: 0}]", "has no metric 'mm' (metrics: m)"),
    ("set: {r.slope: fast}", "set: {rr.slope: fast}", "reproduce case 'broken': its diagram or 'set' is invalid"),
])
def test_bad_claims_and_plots_are_located(write_text, old, new, phrase):
    assert old in TEXT
    path = write_text(TEXT.replace(old, new, 1))
    with pytest.raises(DiagramError) as info:
        reproduce([path])
    assert phrase in str(info.value) and "d.yaml:" in str(info.value)


def test_bad_reproduce_section_is_located(write_text):
    path = write_text(TEXT.replace("figures: [{metric: m, index: 1, seed: 2.5, source: \"Table 0\"}]", "figurez: []"))
    with pytest.raises(DiagramError, match=r"d.yaml:12:7: unknown key 'figurez' in a reproduce case \(did you mean 'figures'\?\)"):
        reproduce([path])


def test_an_element_of_a_number_is_an_error_not_the_number(write_text):
    rep = reproduce([write_text(TEXT.replace("figures: [{metric: m, index: 1, seed: 2.5, source: \"Table 0\"}]",
                                             "figures: [{metric: m, index: 1}, {metric: m, index: 1, element: 0}]"))])
    row = next(r for r in rep.rows if r.case == "base" and r.key == "m[1][0]")
    assert row.ours is None and row.status == "metric 'm' is of a signal of size 1: 'element: 0' does not apply"


def test_validation_builds_every_case_and_checks_the_plotted_signals(write_text):
    """What 'coordsim validate' checks before any run: every problem of the section at once."""
    with pytest.raises(DiagramError) as info:
        check_section(write_text(TEXT))
    text = str(info.value)
    assert "2 problems" in text
    assert re.search(r"d.yaml:\d+:\d+: block 'r': reproduce case 'broken': parameter 'slope' expects", text)
    assert "plot 'not logged': signal 'r.z' is not logged by case 'base' (add it to 'log:')" in text
    fixed = TEXT.replace("set: {r.slope: fast}", "set: {r.slope: 3.0}").replace("panels: [r.z]", "panels: [\"r.y[0]\"]")
    assert check_section(write_text(fixed)) == 4
    element = fixed.replace("figures: [{metric: m, index: 0}]", "figures: [{metric: m, index: 0}, "
                                                                 "{metric: m, index: 0, element: 0}]")
    with pytest.raises(DiagramError, match=r"figure 'm\[0\]\[0\]' of case 'broken': metric 'm' is of a signal of "
                                           r"size 1; 'element' does not apply"):
        check_section(write_text(element))


def test_a_key_means_the_absolute_figure_and_a_name_one_figure(write_text):
    """A case listing a metric plainly and as a reduction: the key names the plain value, the
    reduction is named by its label; two figures of one name are an error."""
    text = TEXT.replace("figures: [{metric: m, index: 1, relative_to: base, seed: 40, label: peak reduction}]",
                        "figures: [{metric: m, index: 1, relative_to: base, label: peak reduction}, "
                        "{metric: m, index: 1}]").replace(
        "  plots:", "    - claim: the half peak is lower\n      case: half\n"
                    "      holds_if: [[\"m[1]\", \"<\", {case: base, figure: \"m[1]\"}]]\n  plots:")
    rep = reproduce([write_text(text)])
    got = next(c for c in rep.claims if c.claim == "the half peak is lower")
    assert got.holds is True and got.evidence.startswith("m[1] = 1 < m[1] = 2 (base)")
    twice = TEXT.replace("label: peak reduction}]", "label: peak reduction}, {metric: m, index: 1, label: peak reduction}]")
    with pytest.raises(DiagramError, match="reproduce case 'half': two figures are named 'peak reduction'"):
        reproduce([write_text(twice)])


def test_index_is_a_window_and_element_an_element(write_text):
    text = TEXT.replace("figures: [{metric: m, index: 0}]", "figures: [{metric: m1, index: 0}]").replace(
        "metrics:\n", "metrics:\n  - {name: m1, kind: max_abs, signal: r.y}\n")
    with pytest.raises(DiagramError, match="the metric has one window, so 'index' \\(a window\\) does not apply"):
        reproduce([write_text(text)])


def test_json_file_holds_every_figure_and_claim(write_text, tmp_path, capsys):
    import json

    from coordsim.cli import main

    path = write_text(TEXT)
    out = tmp_path / "rep" / "r.json"
    code = main(["reproduce", str(path), "-o", str(tmp_path / "r.md"), "--json", str(out), "-q"])
    assert code == 2                                   # the 'broken' case's figure is not computed
    data = json.loads(out.read_text())
    assert data["format"] == "coordsim-reproduction/1"
    rep = reproduce([path])
    assert len(data["figures"]) == len(rep.rows) and len(data["claims"]) == len(rep.claims)
    fig = {(f["case"], f["figure"]): f for f in data["figures"]}
    base = fig[("base", "m[1]")]
    assert base["ours"] == pytest.approx(2.0) and base["seed"] == 2.5 and base["ratio"] == pytest.approx(0.8)
    assert base["experiment"] == "ramps" and base["key"] == "m[1]" and base["status"] == "ok"
    assert base["source"] == "Table 0" and base["diagram"] == path.name
    assert fig[("broken", "m[0]")]["ours"] is None and fig[("broken", "m[0]")]["status"].startswith("failed")
    assert fig[("half", "peak reduction")]["ours"] == pytest.approx(50.0)
    claims = {c["claim"]: c for c in data["claims"]}
    sixty = claims["the half ramp peaks above 60 %"]
    assert sixty["holds"] is False and sixty["recorded"] == "fails" and sixty["as_recorded"] is True
    assert sixty["reason"] == "it cannot" and sixty["verdict"] == "NO" and "(fails)" in sixty["evidence"]
    assert claims["halving the slope halves the peak"]["holds"] is True
    assert claims["halving the slope halves the peak"]["source"] == "Sec. 0"
    assert claims["the broken case is quick"]["holds"] is None
    s = data["summary"]
    assert (s["claims"], s["claims_hold"], s["claims_fail"], s["claims_not_evaluated"]) == (5, 2, 1, 2)
    assert s["claims_recorded_as_failing"] == 1 and s["claims_not_as_recorded"] == 2
    assert s["figures"] == len(rep.rows) and s["figures_failed"] == len(rep.failed)
    assert "figures and claims as JSON" in capsys.readouterr().out


def test_json_option_refuses_a_folder(write_text, tmp_path):
    from coordsim.cli import main

    assert main(["reproduce", str(write_text(TEXT)), "-o", str(tmp_path / "r.md"), "--json", str(tmp_path),
                 "-q"]) == 1


def test_a_figure_against_a_parameter(write_text, tmp_path):
    text = TEXT.replace('''  plots:
''', '''  plots:
    - title: "peak against the slope"
      figure: "m[1]"
      x_label: "slope"
      curves:
        - {label: "ramps", cases: [base, steep], x: [2.0, 1.0e+13]}
''').replace('''      figures: [{metric: m, index: 1, relative_to: base, seed: 40, label: peak reduction}]''',
             '''      figures: [{metric: m, index: 1, relative_to: base, seed: 40, label: peak reduction}, {metric: m, index: 1}]''')
    rep = reproduce([write_text(text)])
    plot = rep.plots[0]
    assert plot.title == "peak against the slope" and not plot.panels
    (label, xs, ys, out), = plot.curves
    # the steep run diverged: its figure proves nothing and is left out, with the reason
    assert label == "ramps" and xs == [2.0] and ys == [pytest.approx(2.0)]
    assert len(out) == 1 and out[0].startswith("ramps at 1e+13: diverged")
    md = tmp_path / "r.md"
    written = write_markdown(rep, md)
    assert written[0].name.endswith("_1.png") and written[0].stat().st_size > 1000
    assert "ramps at 1e+13: diverged" in md.read_text()


@pytest.mark.parametrize("curve, phrase", [
    ('{label: a, cases: [base], x: [1, 2]}', "same length"),
    ('{label: a, cases: [nope], x: [1]}', "no case 'nope'"),
    ('{label: a, cases: [base], x: [one]}', "'x' must be numbers"),
])
def test_bad_curves_are_located(write_text, curve, phrase):
    text = TEXT.replace('''  plots:
''', f'''  plots:
    - title: "c"
      figure: "m[1]"
      curves: [{curve}]
''')
    with pytest.raises(DiagramError) as err:
        reproduce([write_text(text)])
    assert phrase in str(err.value) and ":" in str(err.value).splitlines()[-1]
