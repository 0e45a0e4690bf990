"""The reproduction report: cases run, figures picked, reductions against other cases."""
from __future__ import annotations

import pytest

from coordsim.engine.errors import DiagramError
from coordsim.engine.reproduce import format_table, reproduce, write_markdown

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
      figures: [{metric: m, index: 1, relative_to: base, seed: 40}]
    - label: broken
      set: {r.slope: fast}
      figures: [{metric: m, index: 0}]
"""


def test_cases_figures_and_reductions(write_text, tmp_path):
    rows = reproduce([write_text(TEXT)])
    by_case = {r.case: r for r in rows}
    assert by_case["base"].ours == pytest.approx(2.0) and by_case["base"].ratio == pytest.approx(0.8)
    assert by_case["half"].ours == pytest.approx(50.0)
    assert by_case["broken"].status.startswith("failed") and "slope" in by_case["broken"].status
    table = format_table(rows)
    assert "ramps" in table and "Table 0" not in table.splitlines()[0]
    out = tmp_path / "r.md"
    write_markdown(rows, out)
    assert "| base | m[1] | 2 | 2.5 | 0.8 |" in out.read_text()


def test_bad_reproduce_section_is_located(write_text):
    path = write_text(TEXT.replace("figures: [{metric: m, index: 1, seed: 2.5, source: \"Table 0\"}]", "figurez: []"))
    with pytest.raises(DiagramError, match=r"d.yaml:11:7: a reproduce case needs 'label' and a list of 'figures'"):
        reproduce([path])
