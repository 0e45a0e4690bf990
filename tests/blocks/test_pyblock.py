"""The python block: validation runs none of the user's code; user code that exits or fails
is the block's failure, located, and never ends the process silently."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DIAGRAM = """
simulation: {{duration: 1.0}}
blocks:
  ref: {{type: constant, value: 1.0, sample_time: 0.1}}
  p: {{type: python, sample_time: 0.1, module: user.py, outputs_fn: {fn}, inputs: {{u: 1}}, outputs: {{y: 1}}}}
connections: [ref.y -> p.u]
"""


def _cli(*args, cwd):
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "user.py").write_text(textwrap.dedent("""
        import os, sys
        open(os.path.join(os.path.dirname(__file__), "imported"), "w").close()
        if os.environ.get("EXIT_AT_IMPORT"):
            sys.exit(0)

        def out(t, z, u):
            return {"y": 2 * u["u"]}

        def leave(t, z, u):
            if t > 0.45:
                sys.exit(0)
            return {"y": u["u"]}
    """))
    return tmp_path


def test_validate_runs_no_user_code(folder):
    (folder / "d.yaml").write_text(DIAGRAM.format(fn="out"))
    proc = _cli("validate", "d.yaml", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert not (folder / "imported").exists()
    assert _cli("run", "d.yaml", "-o", "res", "--no-plot", cwd=folder).returncode == 0
    assert (folder / "imported").exists()


def test_validate_finds_a_missing_function_and_a_syntax_error_without_importing(folder):
    (folder / "d.yaml").write_text(DIAGRAM.format(fn="nope"))
    proc = _cli("validate", "d.yaml", cwd=folder)
    assert proc.returncode == 1 and "module 'user.py' has no function 'nope'" in proc.stderr.replace(str(folder) + "/", "")
    (folder / "user.py").write_text("def out(t, z, u)\n    return {}\n")
    (folder / "d.yaml").write_text(DIAGRAM.format(fn="out"))
    proc = _cli("validate", "d.yaml", cwd=folder)
    assert proc.returncode == 1 and "line 1" in proc.stderr and "d.yaml:5" in proc.stderr
    assert not (folder / "imported").exists()


def test_sys_exit_in_user_code_is_a_block_failure(folder):
    (folder / "d.yaml").write_text(DIAGRAM.format(fn="leave"))
    proc = _cli("run", "d.yaml", "-o", "res", "--no-plot", cwd=folder)
    assert proc.returncode == 2
    assert "block 'p'" in proc.stderr and "SystemExit" in proc.stderr and "t = 0.5" in proc.stderr
    assert "partial results up to t = 0.4 s" in proc.stderr


def test_sys_exit_at_import_is_a_block_failure(folder, monkeypatch):
    (folder / "d.yaml").write_text(DIAGRAM.format(fn="out"))
    monkeypatch.setenv("EXIT_AT_IMPORT", "1")
    proc = _cli("run", "d.yaml", "-o", "res", cwd=folder)
    assert proc.returncode == 2 and "block 'p'" in proc.stderr and "SystemExit" in proc.stderr
