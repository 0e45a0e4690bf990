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


def test_the_default_sweep_folder_is_named_by_the_diagrams_name(tmp_path, monkeypatch, capsys):
    text = (ROOT / "diagrams" / "ch7_thermal_pi.yaml").read_text()
    (tmp_path / "copy.yaml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert cli_main(["sweep", "copy.yaml", "--grid", "pi.kp=2.0,2.2", "--executor", "inline", "-q"]) == 0
    assert "table: results/ch7_thermal_pi/sweep/" in capsys.readouterr().out
    assert any((tmp_path / "results" / "ch7_thermal_pi" / "sweep").iterdir())
    assert not (tmp_path / "results" / "copy").exists()
