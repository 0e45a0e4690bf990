"""`coordsim validate` and the command that does the work agree on invalid diagrams: for each
diagram of the table, validate exits 1 naming the problem at its file:line:col, and the
command (run; report for an analysis-only problem; reproduce for a reproduce case) exits 1
with a problem that validate printed too, before any work is done."""
from __future__ import annotations

import re

import pytest

from coordsim.cli import main

BASE = """\
name: base
simulation: {duration: 0.5}
blocks:
  ref: {type: step, step_time: 0.1, final: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 2.0, ki: 0.5}
  plant: {type: transfer_function, num: [1.0], den: [1.0, 1.0]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
metrics:
  - {name: e, kind: rmse, signal: plant.y, reference: ref.y}
"""

DELAYED = BASE.replace("  - ctrl.u -> plant.u\n", "  - ctrl.u -> cd.u\n  - cd.y -> plant.u\n").replace(
    "blocks:\n", "blocks:\n  cd: {type: computing_delay, sample_time: 0.1, delay: 0.02}\n")

ANALYSIS = "analysis:\n  loops:\n    - {name: a, break_at: ctrl.u}\n"
REPRODUCE = ('reproduce:\n  experiment: "t"\n  cases:\n    - label: "base"\n      set: {ctrl.kp: 3.0}\n'
             '      figures: [{metric: e}]\n')


def _sub(old: str, new: str, text: str = BASE) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# (name, diagram text, marker on the problem's line (None: the file), phrase of the message, the command
# that does the work). `reproduce` reports a case that cannot be built as a failed row of its table (the
# other cases still run) and exits 2; every other command refuses the diagram (exit 1) before any work.
CASES = [
    ("max_step beyond the RK4 substep limit", _sub("duration: 0.5}", "duration: 0.5, max_step: 0.00001}"),
     "simulation:", "RK4 substeps per base tick", "run"),
    ("computing delay under cvodes", _sub("duration: 0.5}", "duration: 0.5, solver: cvodes}", DELAYED),
     "cd: {type: computing_delay", "a computing-delay block needs simulation.solver: rk4", "run"),
    ("misspelt analysis key", BASE + ANALYSIS.replace("loops:", "loop:"), "loop:",
     "unknown key 'loop' in the analysis section (did you mean 'loops'?)", "run"),
    ("unknown key in simulation", _sub("duration: 0.5}", "duration: 0.5, solvr: rk4}"), "simulation:",
     "unknown key 'solvr' in simulation (did you mean 'solver'?)", "run"),
    ("bad metric kind", _sub("kind: rmse", "kind: rmsd"), "kind: rmsd", "kind must be one of", "run"),
    ("unknown block type", _sub("type: pid,", "type: pidd,"), "type: pidd", "did you mean 'pid'", "run"),
    ("unknown block parameter", _sub("ki: 0.5}", "ki: 0.5, kx: 1}"), "kx: 1", "unknown parameter 'kx'", "run"),
    ("unconnected input", _sub("  - plant.y -> ctrl.y\n", ""), "ctrl: {type: pid", "input 'ctrl.y' is not connected",
     "run"),
    ("algebraic loop", _sub("plant: {type: transfer_function, num: [1.0], den: [1.0, 1.0]}",
                            "plant: {type: gain, k: 0.5}"), "ctrl: {type: pid", "algebraic loop", "run"),
    ("bad log signal", BASE + "log: [plant.yy]\n", "log:", "no output port 'yy'", "run"),
    ("misspelt metric key", _sub("reference: ref.y}", "refrence: ref.y}"), "refrence",
     "unknown key 'refrence' in a metric (did you mean 'reference'?)", "run"),
    ("incommensurate sample times", _sub("ref: {type: step,", "ref: {type: step, sample_time: 0.0333333337,"),
     "simulation:", "common base tick", "run"),
    ("two computing delays", _sub("  - cd.y -> plant.u\n", "  - cd.y -> cd2.u\n  - cd2.y -> plant.u\n",
                                  DELAYED.replace("blocks:\n", "blocks:\n  cd2: {type: computing_delay, "
                                                               "sample_time: 0.1, delay: 0.01}\n")),
     "cd: {type: computing_delay", "at most one computing-delay block per diagram", "run"),
    ("logs beyond the machine's memory", _sub("duration: 0.5}", "duration: 1.0e+13}"), "simulation:",
     "more than half of this machine's", "run"),
    ("misspelt reproduce key", BASE + REPRODUCE.replace("  cases:", "  casess:"), "casess:",
     "unknown key 'casess' in the reproduce section (did you mean 'cases'?)", "run"),
    ("reproduce case overriding an unknown parameter", BASE + REPRODUCE.replace("ctrl.kp: 3.0", "ctrl.kpp: 3.0"),
     None, "reproduce case 'base': unknown parameter 'kpp'", "reproduce"),
    ("analysis loop broken at a continuous block", BASE + ANALYSIS.replace(
        "{name: a, break_at: ctrl.u}", "{name: a, break_at: plant}"), "break_at: plant",
     "'plant' (transfer_function) is continuous", "report"),
]


def _problems(stderr: str) -> list[str]:
    """The problem lines of an error message (each '  file:line:col: ...' or '  --set: ...')."""
    return [line.strip() for line in stderr.splitlines() if line.startswith("  ")]


@pytest.mark.parametrize("name,text,marker,phrase,command", CASES, ids=[c[0] for c in CASES])
def test_validate_and_the_command_agree(tmp_path, capsys, name, text, marker, phrase, command):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 1
    found = _problems(capsys.readouterr().err)
    mine = [p for p in found if phrase in p]
    assert mine, f"validate does not say {phrase!r}: {found}"
    if marker is not None:
        line = next(i for i, t in enumerate(text.splitlines(), 1) if marker in t)
        assert any(re.match(rf"{re.escape(str(path))}:{line}:\d+: ", p) for p in mine), (line, mine)
    else:
        assert all(p.startswith(f"{path}:") for p in mine), mine

    out = tmp_path / "out"
    args = {"run": ["run", str(path), "-o", str(out), "--no-plot", "--jit", "off"],
            "report": ["report", str(path), "-o", str(out), "-q"],
            "reproduce": ["reproduce", str(path), "-o", str(out / "r.md"), "-q"]}[command]
    if command == "reproduce":
        assert main(args) == 2
        said = capsys.readouterr()
        rows = (out / "r.md").read_text() + said.out
        for p in mine:  # the row names the same place and problem (its case is the row's)
            where, what = p.split(": ", 1)
            what = what.replace("reproduce case 'base': ", "")
            assert f"failed: {where}: {what}" in rows, f"reproduce does not say {p!r}: {rows}"
        return
    assert main(args) == 1
    theirs = _problems(capsys.readouterr().err)
    assert any(phrase in p for p in theirs), f"{command} does not say {phrase!r}: {theirs}"
    assert set(theirs) <= set(found), f"{command} found problems validate did not: {set(theirs) - set(found)}"
    assert not out.exists() or not any(out.rglob("signals.csv")), "the command ran before failing"


def test_the_valid_base_passes_both(tmp_path, capsys):
    """The table's diagrams are the base with one defect each: the base itself is valid."""
    path = tmp_path / "good.yaml"
    path.write_text(BASE + ANALYSIS + REPRODUCE)
    assert main(["validate", str(path)]) == 0, capsys.readouterr().err
    assert main(["run", str(path), "-o", str(tmp_path / "out"), "--no-plot", "--jit", "off"]) == 0
