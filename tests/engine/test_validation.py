"""Bad diagrams: each problem is reported with the right file, line and block, all at once."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from coordsim.engine.build import build_system
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.errors import DiagramError
from coordsim.engine.validate import load, validate

GOOD = """\
name: good
simulation: {duration: 1.0}
blocks:
  ref: {type: step, step_time: 0.1, final: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 2.0, ki: 0.5}
  plant: {type: discrete_tf, sample_time: 0.1, num: [0, 0.5], den: [1, -0.5]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
"""

# (name, text, marker on the expected line, expected block, phrase in the message)
CASES = [
    ("unknown block type", GOOD.replace("type: pid,", "type: pidd,"), "type: pidd", "ctrl", "did you mean 'pid'"),
    ("unknown parameter", GOOD.replace("ki: 0.5}", "ki: 0.5, kx: 1}"), "kx: 1", "ctrl", "unknown parameter 'kx'"),
    ("missing parameter", GOOD.replace("kp: 2.0, ", ""), "ctrl:", "ctrl", "missing required parameter 'kp'"),
    ("wrong parameter type", GOOD.replace("kp: 2.0", "kp: fast"), "kp: fast", "ctrl", "parameter 'kp' expects"),
    ("wrong parameter shape", GOOD.replace("num: [0, 0.5]", "num: [[0, 0.5], [1, 2]]"), "num: [[0", "plant", "parameter 'num'"),
    ("unknown port", GOOD.replace("ref.y -> ctrl.r", "ref.y -> ctrl.rr"), "ctrl.rr", "ctrl", "no input port 'rr'"),
    ("duplicate metric name", GOOD + "metrics:\n  - {name: e, kind: rmse, signal: plant.y, reference: ref.y}\n"
     "  - {name: e, kind: max_abs, signal: ctrl.u}\n", "kind: max_abs", None, "metric name 'e' is used twice (first at"),
    ("malformed connection", GOOD.replace("ref.y -> ctrl.r", "ref.y[-1] -> ctrl.r"), "ref.y[-1]", None,
     "connection source 'ref.y[-1]' is not of the form 'block.port'"),
    ("unknown block in connection", GOOD.replace("ref.y -> ctrl.r", "reff.y -> ctrl.r"), "reff.y", None, "no block 'reff'"),
    ("unconnected input", GOOD.replace("  - plant.y -> ctrl.y\n", ""), "ctrl:", "ctrl", "input 'ctrl.y' is not connected"),
    ("input wired twice", GOOD + "  - ref.y -> ctrl.y\n", "- ref.y -> ctrl.y", "ctrl", "wired twice"),
    ("size mismatch", GOOD.replace("ref: {type: step,", "ref: {type: step, size: 2,"), "- ref.y -> ctrl.r", "ctrl", "size mismatch"),
    ("discrete block without sample time", GOOD.replace("ctrl: {type: pid, sample_time: 0.1,", "ctrl: {type: pid,"), "ctrl:", "ctrl", "give it a 'sample_time'"),
    ("missing sub-diagram file", GOOD.replace("  plant: {type: discrete_tf, sample_time: 0.1, num: [0, 0.5], den: [1, -0.5]}",
                                              "  plant: {type: diagram, file: nowhere.yaml}"), "file: nowhere.yaml", "plant", "not found"),
    ("algebraic loop", GOOD.replace("num: [0, 0.5]", "num: [0.5, 0.5]"), "ctrl:", "ctrl", "algebraic loop"),
    ("unknown top-level key", GOOD.replace("name: good", "nmae: good"), "nmae:", None, "did you mean 'name'"),
    ("missing simulation", GOOD.replace("simulation: {duration: 1.0}\n", ""), None, None, "missing 'simulation'"),
    ("bad simulation value", GOOD.replace("duration: 1.0", "duration: -1"), "duration: -1", None, "must be > 0"),
    ("yaml syntax", GOOD.replace("ki: 0.5}", "ki: 0.5"), None, None, "YAML syntax error"),
    ("bad log signal", GOOD + "log: [plant.yy]\n", "log:", "plant", "no output port 'yy'"),
    ("unknown metric kind", GOOD + "metrics:\n  - {name: m, kind: rms, signal: plant.y}\n", "kind: rms", None, "kind must be one of"),
]


def _line_of(text: str, marker: str) -> int:
    for i, line in enumerate(text.splitlines(), 1):
        if marker in line:
            return i
    raise AssertionError(marker)


@pytest.mark.parametrize("name,text,marker,block,phrase", CASES, ids=[c[0] for c in CASES])
def test_bad_diagram_is_located(tmp_path, name, text, marker, block, phrase):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(DiagramError) as info:
        build_system(load_diagram(path))
    matching = [p for p in info.value.problems if phrase in p.message]
    assert matching, f"no problem mentions {phrase!r}: {info.value}"
    prob = matching[0]
    assert prob.location is not None and prob.location.file == str(path)
    if marker is not None:
        assert prob.location.line == _line_of(text, marker), str(prob)
    if block is not None:
        assert prob.block == block or f"'{block}" in prob.message, str(prob)
    assert str(path) in str(info.value)


def test_good_diagram_validates(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    system = build_system(load_diagram(path))
    assert set(system.blocks) == {"ref", "ctrl", "plant"}


def test_all_problems_reported_at_once(tmp_path):
    text = GOOD.replace("type: pid,", "type: pidd,").replace("num: [0, 0.5]", "num: oops") + "  - ref.y -> ref.v\n"
    path = tmp_path / "many.yaml"
    path.write_text(text)
    with pytest.raises(DiagramError) as info:
        build_system(load_diagram(path))
    messages = " | ".join(p.message for p in info.value.problems)
    assert "unknown block type 'pidd'" in messages
    assert "parameter 'num'" in messages
    assert "no input port 'v'" in messages


def test_algebraic_loop_prints_whole_cycle(tmp_path):
    text = textwrap.dedent("""\
        simulation: {duration: 1, dt: 0.1}
        blocks:
          a: {type: gain, k: 1.0}
          b: {type: gain, k: 2.0}
          c: {type: sum, signs: "++"}
          one: {type: constant, value: 1.0}
        connections:
          - a.y -> b.u
          - b.y -> c.u1
          - one.y -> c.u2
          - c.y -> a.u
        """)
    path = tmp_path / "loop.yaml"
    path.write_text(text)
    with pytest.raises(DiagramError) as info:
        build_system(load_diagram(path))
    msg = next(p.message for p in info.value.problems if "algebraic loop" in p.message)
    for port in ("a.y", "b.y", "c.y"):
        assert port in msg


def test_loop_through_stateful_block_is_fine(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(GOOD)
    system = build_system(load_diagram(path))
    assert ("plant", "y") in system.order


def test_override_of_unknown_block_is_reported(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    with pytest.raises(DiagramError) as info:
        load_diagram(path, {"ctrll.kp": 3})
    assert "did you mean 'ctrl'" in str(info.value)


def test_override_value_is_type_checked(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    with pytest.raises(DiagramError) as info:
        build_system(load_diagram(path, {"ctrl.kp": "abc"}))
    assert "--set" in str(info.value) and "kp" in str(info.value)


def test_yaml_merge_keys_and_overrides(tmp_path):
    text = textwrap.dedent("""\
        simulation: {duration: 1.0}
        blocks:
          ref: {type: step, step_time: 0.1, final: 1.0}
          ctrl1: &pi {type: pid, sample_time: 0.1, kp: 2.0, ki: 0.5}
          ctrl2: {<<: *pi, kp: 3.0}
          plant: {type: discrete_tf, sample_time: 0.1, num: [0, 0.5], den: [1, -0.5]}
        connections:
          - ref.y -> ctrl1.r, ctrl2.r
          - plant.y -> ctrl1.y, ctrl2.y
          - ctrl2.u -> plant.u
        """)
    path = tmp_path / "merge.yaml"
    path.write_text(text)
    d = load_diagram(path)
    assert d.block("ctrl2").params == {"kp": 3.0, "ki": 0.5}
    assert d.block("ctrl1").params == {"kp": 2.0, "ki": 0.5}
    path.write_text(text.replace("ctrl2: {<<: *pi, kp: 3.0}", "ctrl2: {<<: *pi, kp: 3.0, kp: 4.0}"))
    with pytest.raises(DiagramError, match="duplicate key 'kp'"):
        load_diagram(path)


def test_block_problems_are_reported_with_the_diagram_problems(tmp_path):
    """A bad parameter value is not hidden behind a wiring or sub-diagram problem of the same file."""
    path = tmp_path / "d.yaml"
    path.write_text(GOOD.replace("kp: 2.0", "kp: fast").replace("ref.y -> ctrl.r", "ref.y[x] -> ctrl.r"))
    with pytest.raises(DiagramError) as info:
        build_system(load(path))
    text = str(info.value)
    assert "2 problems" in text and "parameter 'kp' expects" in text and "'ref.y[x]' is not of the form" in text
    assert {p.message for p in info.value.problems} == {p.message for p in validate(path)}


def test_every_problem_of_the_ticks_set_up_at_once(tmp_path):
    """Too many RK4 substeps and a second computing delay: both located, in one validate."""
    from coordsim.engine.validate import validate

    text = (Path(__file__).resolve().parents[2] / "diagrams" / "examples" / "msd_pi_delay.yaml").read_text()
    text = text.replace("max_step: 0.005", "max_step: 0.00001")
    text = text.replace("  plant: {type: transfer_function",
                        "  cdelay2: {type: computing_delay, sample_time: 0.05, delay: 0.01}\n"
                        "  plant: {type: transfer_function")
    text = text.replace("  - cdelay.y -> plant.u\n", "  - cdelay.y -> plant.u\n  - plant.y -> cdelay2.u\n")
    path = tmp_path / "two_problems.yaml"
    path.write_text(text)
    problems = validate(path, with_sections=False)
    messages = " | ".join(p.message for p in problems)
    assert len(problems) == 2, messages
    assert "RK4 substeps" in messages and "at most one computing-delay block" in messages
    assert all(p.location is not None and p.location.line for p in problems)
