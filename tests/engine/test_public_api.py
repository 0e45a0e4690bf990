"""The public API at the package top: load, validate, simulate, compile, Results, block types
from entry points, ``python -m coordsim``."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import coordsim

LOOP = """
name: first_order_p
simulation: {duration: 1.0, dt: 0.01}
blocks:
  ref: {type: constant, value: 1.0}
  ctrl: {type: gain, k: 2.0}
  plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]], D: [[0.0]]}
connections:
  - ref.y -> ctrl.u
  - ctrl.y -> plant.u
metrics:
  - {name: y_final, kind: final, signal: plant.y}
"""


@pytest.fixture
def loop_file(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text(LOOP)
    return path


def test_import_is_cheap_and_lists_its_api():
    out = subprocess.run([sys.executable, "-c", "import sys, coordsim; print('casadi' in sys.modules)"],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    for name in ("load", "validate", "simulate", "compile", "Results", "Block", "Param", "Port",
                 "register", "DiagramError", "SimulationError"):
        assert name in dir(coordsim)
    with pytest.raises(AttributeError):
        coordsim.no_such_thing  # noqa: B018


def test_load_simulate_and_compile_agree_with_the_analytic_response(loop_file):
    d = coordsim.load(loop_file, {"ctrl.k": 3.0})
    res = coordsim.simulate(d)
    # dx/dt = -x + 3, x(0) = 0: x(t) = 3 (1 - e^-t); RK4 on the base tick is accurate to ~1e-8
    y = res["plant.y"][:, 0]
    np.testing.assert_allclose(y, 3 * (1 - np.exp(-res.t)), atol=1e-6)
    assert res.metrics["y_final"] == pytest.approx(y[-1])
    again = coordsim.compile(d).run()
    np.testing.assert_array_equal(again["plant.y"], res["plant.y"])


def test_results_to_pandas_and_plot(loop_file):
    res = coordsim.simulate(loop_file)
    frame = res.to_pandas()
    assert list(frame.columns) == res.columns()[0][1:]
    np.testing.assert_array_equal(frame.index.to_numpy(), res.t)
    np.testing.assert_array_equal(frame["plant.y"].to_numpy(), res["plant.y"][:, 0])
    fig = res.plot()
    assert len(fig.axes) == len(res.panels()[0])  # constant signals are named under the figure


def test_an_invalid_diagram_raises_a_located_diagram_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(LOOP.replace("type: gain", "type: gian"))
    with pytest.raises(coordsim.DiagramError) as info:
        coordsim.simulate(path)
    assert "bad.yaml:6" in str(info.value) and "gain" in str(info.value)


def test_python_dash_m_runs_the_command_line():
    out = subprocess.run([sys.executable, "-m", "coordsim", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"coordsim {coordsim.__version__}"


def test_block_types_from_an_entry_point(tmp_path):
    """A package declaring a ``coordsim.blocks`` entry point contributes block types: a real
    installed distribution (its .dist-info on sys.path), found by importlib.metadata."""
    (tmp_path / "extra_blocks.py").write_text(textwrap.dedent('''
        from coordsim import Block, Port, register

        @register
        class Doubler(Block):
            """Twice its input. Ports: ``u`` (1) in, ``y`` (1) out."""
            TYPE = "doubler"
            def input_ports(self):
                return (Port("u", 1),)
            def output_ports(self):
                return (Port("y", 1),)
            def outputs(self, ctx):
                return {"y": 2 * ctx.u["u"]}
    '''))
    dist = tmp_path / "extra_blocks-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: extra-blocks\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[coordsim.blocks]\nextra = extra_blocks\n")
    (tmp_path / "d.yaml").write_text(textwrap.dedent("""
        name: plugin
        simulation: {duration: 0.3}
        blocks:
          c: {type: constant, value: 1.5, sample_time: 0.1}
          two: {type: doubler}
        connections: [c.y -> two.u]
        metrics: [{name: y, kind: final, signal: two.y}]
    """))
    code = ("import coordsim, json; r = coordsim.simulate('d.yaml'); "
            "print(json.dumps([r.metrics['y'], 'doubler' in coordsim.block_types()]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[3.0, true]"
