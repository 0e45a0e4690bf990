"""coordsim sweep says when --seeds could not change anything."""
from __future__ import annotations

from pathlib import Path

import pytest

from coordsim.cli import main as cli_main

ROOT = Path(__file__).resolve().parents[2]
NOTE = "seeds gave the same metrics"


@pytest.mark.parametrize("diagram, grid, noted", [
    ("ch7_thermal_pi.yaml", ["--grid", "pi.kp=2.0,2.2"], True),  # no noise: every seed runs the same
    ("examples/noisy_armax.yaml", [], False),  # white noise: the seeds differ
])
def test_a_note_when_the_seeds_only_repeat_runs(diagram, grid, noted, tmp_path, capsys):
    rc = cli_main(["sweep", str(ROOT / "diagrams" / diagram), *grid, "--seeds", "0,1,2", "--executor", "inline",
                   "-o", str(tmp_path / "sw"), "-q"])
    assert rc == 0
    out = capsys.readouterr().out
    assert (NOTE in out) is noted, out
    if noted:
        assert "all 3 seeds" in out


def test_seed_and_grid_ranges_both_include_their_ends():
    from coordsim.cli import _parse_seeds
    from coordsim.engine.errors import DiagramError
    from coordsim.engine.sweep.sweep import parse_values

    assert _parse_seeds("0:3") == [0, 1, 2, 3] and _parse_seeds("5:5") == [5]
    values = parse_values("0:1:5")
    assert values[0] == 0.0 and values[-1] == 1.0 and len(values) == 5
    with pytest.raises(DiagramError, match="both included"):
        _parse_seeds("3:1")
