"""The OpenMP probe of the native path (does gcc accept -fopenmp?) runs once per compiler and
cache folder, not in every process: its answer is kept in the compile cache."""
from __future__ import annotations

import shutil

import pytest

from coordsim.engine import native

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")


@pytest.fixture
def probes(monkeypatch, tmp_path):
    """A fresh cache folder and no answer in memory; counts the real compiler runs of the probe."""
    monkeypatch.setenv("COORDSIM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_OPENMP", {})
    calls = []
    real = native.subprocess.run

    def counted(cmd, *a, **kw):
        calls.append(cmd)
        return real(cmd, *a, **kw)

    monkeypatch.setattr(native.subprocess, "run", counted)
    return calls, tmp_path / "cache"


def _record(cache):
    found = list(cache.glob("openmp_*.txt"))
    assert len(found) == 1, found
    return found[0]


def test_the_answer_is_kept_and_a_new_process_does_not_probe_again(probes):
    calls, cache = probes
    cc = native.compiler()
    first = native._openmp_flags(cc)
    assert len(calls) == 1 and "-fopenmp" in calls[0]
    assert first in (("-fopenmp",), ())
    assert _record(cache).read_text().strip() == ("yes" if first else "no")
    native._OPENMP.clear()  # what a new process starts with
    assert native._openmp_flags(cc) == first
    assert len(calls) == 1  # read from the cache folder, gcc not run again


def test_an_unreadable_record_is_probed_again_and_rewritten(probes):
    calls, cache = probes
    cc = native.compiler()
    first = native._openmp_flags(cc)
    _record(cache).write_text("garbage\n")
    native._OPENMP.clear()
    assert native._openmp_flags(cc) == first
    assert len(calls) == 2
    assert _record(cache).read_text().strip() == ("yes" if first else "no")
