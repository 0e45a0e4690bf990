"""The README's example diagram is a valid diagram, as written (its relative sub-diagram path
resolved from a folder laid out like the checkout), and runs."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_readme_example_diagram_validates_and_runs(tmp_path):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", text, re.S)
    assert blocks, "the README has no yaml example"
    example = tmp_path / "example.yaml"
    example.write_text(blocks[0])
    for part in re.findall(r"file: ([\w/.-]+\.yaml)", blocks[0]):
        (tmp_path / part).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / part, tmp_path / part)
    cli = [sys.executable, str(ROOT / "cli.py")]
    proc = subprocess.run([*cli, "validate", str(example)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run([*cli, "run", str(example), "-o", str(tmp_path / "res"), "--no-plot", "-q",
                           "--set", "simulation.duration=800"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "rmse_y" in proc.stdout
