"""The default results folder of a diagram: named by its ``name:`` (run, graph and report alike)."""
from __future__ import annotations

from pathlib import Path

import pytest

from coordsim.engine.results import default_folder

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"


@pytest.mark.parametrize("name, expected", [("thermal PI", "thermal_PI"), ("a/b:c", "a_b_c"),
                                             ("ok-name_1.2", "ok-name_1.2"), ("..", "stem"), ("", "stem")])
def test_the_name_is_one_folder(name, expected):
    assert default_folder(name, "x/stem.yaml") == Path("results") / expected


def test_report_without_a_folder_writes_under_the_diagrams_name(tmp_path, monkeypatch):
    from coordsim.engine.report.report import report

    text = (DIAGRAMS / "examples" / "msd_pi_delay.yaml").read_text()
    path = tmp_path / "file_stem.yaml"  # the file's stem differs from the diagram's name
    path.write_text(text.replace("name: msd_pi_delay", "name: PI loop, spring", 1))
    monkeypatch.chdir(tmp_path)
    rep = report(path, workers=1)
    folder = tmp_path / "results" / "PI_loop__spring" / "report"
    assert folder.is_dir() and any(folder.iterdir())
    assert Path(rep.folder).resolve() == folder.resolve()
    assert not (tmp_path / "results" / "file_stem").exists()
