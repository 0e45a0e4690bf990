"""The compile cache cannot lie or be planted: entries are checked by checksum before they are
loaded, and a folder other users can write into is never used."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LOOP = """
name: cache_{name}
simulation: {{duration: 2.0}}
blocks:
  ref: {{type: constant, value: {value}}}
  ctrl: {{type: pid, sample_time: 0.1, kp: 1.0, ki: 0.5}}
  plant: {{type: transfer_function, num: [1.0], den: [1.0, 1.0]}}
connections: [ref.y -> ctrl.r, plant.y -> ctrl.y, ctrl.u -> plant.u]
metrics: [{{name: y_end, kind: final, signal: plant.y}}]
"""

pytestmark = pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="needs a C compiler")


def _metric(proc, name: str):
    """The value of metric ``name`` in the JSON line that ``run --json`` prints last."""
    return next(r["value"] for r in json.loads(proc.stdout.splitlines()[-1]) if r["column"] == name)


def _run(diagram: Path, out: Path, cache: Path):
    env = {**os.environ, "COORDSIM_CACHE_DIR": str(cache)}
    proc = subprocess.run([sys.executable, str(ROOT / "cli.py"), "run", str(diagram), "-o", str(out), "--no-plot",
                           "--json"], capture_output=True, text=True, env=env)
    run = json.loads((out / "run.json").read_text()) if (out / "run.json").exists() else {}
    return proc, run


@pytest.fixture
def diagrams(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text(LOOP.format(name="a", value=1.0))
    b.write_text(LOOP.format(name="b", value=-3.0))  # same structure, other constant: another library
    return a, b


def _libs(cache: Path) -> list[Path]:
    return sorted(cache.glob("tick_*.so"), key=lambda p: p.stat().st_mtime)


def test_a_swapped_or_cut_entry_is_rebuilt_and_said(diagrams, tmp_path):
    a, b = diagrams
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    proc_a, run_a = _run(a, tmp_path / "ra", cache)
    lib_a = _libs(cache)[-1]
    proc_b, run_b = _run(b, tmp_path / "rb", cache)
    lib_b = [p for p in _libs(cache) if p != lib_a][-1]
    assert run_a["path"] == run_b["path"] == "native"
    y_a = _metric(proc_a, "y_end")
    # swap: a's entry now holds b's library
    lib_a.write_bytes(lib_b.read_bytes())
    proc, run = _run(a, tmp_path / "ra2", cache)
    assert proc.returncode == 0 and run["path"] == "native"
    assert _metric(proc, "y_end") == y_a  # a's numbers, not b's
    assert any("does not match its checksum" in n for n in run["notes"]), run["notes"]
    # truncated, then empty: rebuilt each time, never a crash
    for cut in (lib_a.read_bytes()[:4096], b""):
        lib_a.write_bytes(cut)
        proc, run = _run(a, tmp_path / "ra3", cache)
        assert proc.returncode == 0 and run["path"] == "native", proc.stderr
        assert _metric(proc, "y_end") == y_a
        assert any("rebuilt" in n for n in run["notes"])
    # and a good entry is used silently
    proc, run = _run(a, tmp_path / "ra4", cache)
    assert not any("rebuilt" in n for n in run["notes"])


def test_a_planted_library_in_a_world_writable_cache_is_never_loaded(diagrams, tmp_path):
    a, _ = diagrams
    cache = tmp_path / "open"
    cache.mkdir()
    os.chmod(cache, 0o777)
    marker = tmp_path / "planted-ran"
    src = tmp_path / "planted.c"
    src.write_text(f'#include <stdio.h>\n__attribute__((constructor)) static void ran(void) {{'
                   f' FILE* f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
    # plant it under every name the run could look for (any tick_*.so): build the real one first
    good = tmp_path / "good"
    good.mkdir(mode=0o700)
    _run(a, tmp_path / "r0", good)
    for lib in good.glob("tick_*.so*"):
        subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(cache / lib.name.replace(".sha256", "")), str(src)],
                       check=True)
    for lib in good.glob("tick_*.so.sha256"):  # even with a matching-looking checksum file
        (cache / lib.name).write_text(lib.read_text())
    proc, run = _run(a, tmp_path / "r1", cache)
    assert not marker.exists(), "a library from a world-writable folder was loaded"
    assert "not a safe compile cache" in (proc.stderr + " ".join(run.get("notes", [])))
