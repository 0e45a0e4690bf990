"""Shared fixtures: write a diagram text to a temporary file and run it."""
from __future__ import annotations

import textwrap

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


@pytest.fixture
def write_text(tmp_path):
    def _write(text: str, name: str = "d.yaml"):
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return _write
