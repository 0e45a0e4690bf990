"""coordsim report writes into results/<name>/report, named by the diagram's name: like a run."""
from __future__ import annotations

from pathlib import Path

from coordsim.cli import main as cli_main

ROOT = Path(__file__).resolve().parents[2]


def test_the_default_report_folder_is_named_by_the_diagrams_name(tmp_path, monkeypatch, capsys):
    text = (ROOT / "diagrams" / "examples" / "msd_pi_delay.yaml").read_text()
    head, _, analysis = text.partition("\nanalysis:\n")
    keep = [line for line in analysis.splitlines() if line.startswith("  loops:") or line.startswith("    - ")
            or line.startswith("  delay:")]  # the margins only: no simulation
    (tmp_path / "copy.yaml").write_text(head + "\nanalysis:\n" + "\n".join(keep) + "\n  realtime: false\n")
    monkeypatch.chdir(tmp_path)
    assert cli_main(["report", "copy.yaml", "--executor", "inline", "-q"]) == 0
    out = capsys.readouterr().out
    folder = tmp_path / "results" / "msd_pi_delay" / "report"
    assert (folder / "report.md").is_file() and (folder / "poles.png").is_file()
    assert "report: results/msd_pi_delay/report/report.md" in out
    assert not (tmp_path / "results" / "copy").exists()
