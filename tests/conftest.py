"""Shared fixtures: write a diagram text to a temporary file and run it."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from coordsim.engine.simulate import simulate


@pytest.fixture
def run_text(tmp_path):
    """run_text(yaml_text, **simulate_kwargs) -> Results; the file is bad.yaml-style temporary."""
    counter = [0]

    def _run(text: str, overrides=None, **kwargs):
        counter[0] += 1
        path = tmp_path / f"diagram{counter[0]}.yaml"
        path.write_text(textwrap.dedent(text))
        return simulate(path, overrides, **kwargs)

    return _run


DELAY_LOOP_FILE = Path(__file__).parent / "data" / "delay_loop.yaml"


@pytest.fixture
def delay_loop_text() -> str:
    """A sampled PI loop with a random computing delay (tests/data/delay_loop.yaml)."""
    return DELAY_LOOP_FILE.read_text()


@pytest.fixture
def write_text(tmp_path):
    def _write(text: str, name: str = "d.yaml"):
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return _write
