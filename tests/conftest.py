"""Shared fixtures: write a diagram text to a temporary file and run it; third-party FMUs."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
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


GEMSEO_FMU = "gemseo-fmu==3.1.1"


@pytest.fixture(scope="session")
def third_party():
    """The folder of the Linux FMUs (OpenModelica) shipped in the PyPI package gemseo-fmu,
    fetched with pip at test time (cached per user), never committed; skips without a network."""
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "coordsim-tests" / "gemseo-fmu-3.1.1"
    folder = cache / "linux"
    if not ((folder / "add.fmu").is_file() and (folder / "ramp.fmu").is_file()):
        cache.mkdir(parents=True, exist_ok=True)
        proc = subprocess.run([sys.executable, "-m", "pip", "download", GEMSEO_FMU, "--no-deps", "-q",
                               "-d", str(cache)], capture_output=True, text=True, timeout=300)
        wheels = sorted(cache.glob("gemseo_fmu-*.whl"))
        if proc.returncode != 0 or not wheels:
            pytest.skip(f"cannot download {GEMSEO_FMU}: {proc.stderr.strip()[-300:]}")
        folder.mkdir(exist_ok=True)
        with zipfile.ZipFile(wheels[-1]) as whl:
            for name in whl.namelist():
                if name.startswith("gemseo_fmu/problems/fmu_files/linux/") and name.endswith(".fmu"):
                    (folder / Path(name).name).write_bytes(whl.read(name))
    return folder


@pytest.fixture
def fmu_against_fmpy():
    """check(block, inputs, rtol, **simulate_kwargs): run the block's FMU with
    ``fmpy.simulate_fmu`` for 1 s at 10 ms, ``inputs`` (name -> number) held from t = 0, and
    step the block 101 times the same way (its inputs' start values overridden by ``inputs``);
    every output must agree to ``rtol``."""
    import fmpy
    from coordsim.engine.block import Context

    def check(block, inputs, rtol, **simulate_kwargs):
        outs = [p.name for p in block.output_ports()]
        table = None
        if inputs:
            table = np.array([(0.0, *inputs.values()), (2.0, *inputs.values())],
                             dtype=[("time", float)] + [(n, float) for n in inputs])
        ref = fmpy.simulate_fmu(str(block.p["path"]), stop_time=1.0, output_interval=0.01, input=table, output=outs,
                                **simulate_kwargs)
        u = {s.name: np.array(s.start) for s in block.info.inputs} | {n: np.array([v]) for n, v in inputs.items()}
        block.start(0.0)
        try:
            got = []
            for k in range(101):
                ctx = Context(k * 0.01, float(k), None, np.zeros(0), u, None, 0.01)
                y = block.outputs(ctx)
                got.append(np.concatenate([y[n] for n in outs]))
                block.update(ctx)
        finally:
            block.stop()
        want = np.array([np.concatenate([np.atleast_1d(row[n]) for n in outs]) for row in ref])
        assert want.shape == (101, sum(p.size for p in block.output_ports()))
        np.testing.assert_allclose(np.array(got), want, rtol=rtol, atol=1e-12)

    return check
