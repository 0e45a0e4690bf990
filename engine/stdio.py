"""Silencing what native solvers print on the C-level stderr (file descriptor 2).

SUNDIALS writes its warnings straight to fd 2, CasADi its dumps of a failed call's inputs
through Python's ``sys.stderr``; the engine reports such failures itself, so both are dropped.
"""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile


@contextlib.contextmanager
def quiet_stderr(enabled: bool = True):
    """Within the block, fd 2 goes to a scratch file and ``sys.stderr`` to the null device
    (both discarded); a no-op when not ``enabled`` or when fd 2 cannot be duplicated."""
    if not enabled:
        yield
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    python_stderr = sys.stderr
    with tempfile.TemporaryFile() as sink, open(os.devnull, "w") as null:
        os.dup2(sink.fileno(), 2)
        sys.stderr = null
        try:
            yield
        finally:
            sys.stderr = python_stderr
            os.dup2(saved, 2)
            os.close(saved)
