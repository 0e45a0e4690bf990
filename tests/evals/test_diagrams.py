"""Every bundled diagram validates and runs (sub-diagram parts are run through their parents)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coordsim.engine.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = sorted((ROOT / "diagrams").glob("*.yaml")) + sorted((ROOT / "diagrams" / "examples").glob("*.yaml"))


@pytest.mark.parametrize("path", DIAGRAMS, ids=[p.stem for p in DIAGRAMS])
def test_bundled_diagram_runs(path):
    res = simulate(path)
    assert res.info["status"] == "ok"
    assert res.t[0] == 0.0 and res.t.size > 1
    for name, arr in res.signals.items():
        assert np.all(np.isfinite(arr)), name
    for name, value in res.metrics.items():
        assert np.all(np.isfinite(np.asarray(value, dtype=float))), name
