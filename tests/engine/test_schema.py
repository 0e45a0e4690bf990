"""The JSON Schema and the reader's key checks come from one grammar: the schema accepts every
bundled diagram and every diagram.resolved.yaml that `coordsim run` writes, and a misspelt key
in any section is rejected by both the schema and the reader (with a did-you-mean)."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from coordsim.cli import main
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.diagram.schema import diagram_schema
from coordsim.engine.diagram.yamlsrc import load_marked
from coordsim.engine.errors import DiagramError

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = sorted((ROOT / "diagrams").rglob("*.yaml"))


@pytest.fixture(scope="module")
def validator():
    schema = diagram_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _plain(path: Path):
    return json.loads(json.dumps(load_marked(path)))


@pytest.mark.parametrize("path", BUNDLED, ids=[str(p.relative_to(ROOT / "diagrams")) for p in BUNDLED])
def test_the_schema_accepts_every_bundled_diagram(validator, path):
    errors = list(validator.iter_errors(_plain(path)))
    assert not errors, f"{path}: {errors[0].message} at {list(errors[0].path)}"


@pytest.mark.parametrize("name", ["examples/pi_first_order", "examples/subdiagram", "examples/multirate",
                                  "ch7_thermal_pi"])
def test_the_schema_accepts_the_resolved_diagram_a_run_writes(validator, tmp_path, capsys, name):
    out = tmp_path / "out"
    source = ROOT / "diagrams" / f"{name}.yaml"
    d = load_diagram(source)
    ticks = 3 * max(b.sample_time or 0 for b in d.blocks) or 3 * (d.sim.dt or 0.01)
    assert main(["run", str(source), "-o", str(out), "--no-plot", "--jit", "off",
                 "--set", f"simulation.duration={ticks}"]) == 0, capsys.readouterr().err
    resolved = out / "diagram.resolved.yaml"
    doc = _plain(resolved)
    assert doc["coordsim"] == {"flattened": True}
    errors = list(validator.iter_errors(doc))
    assert not errors, f"{resolved}: {errors[0].message} at {list(errors[0].path)}"


GOOD = """\
simulation: {duration: 1.0}
blocks:
  ref: {type: step, step_time: 0.1, final: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 2.0, ki: 0.5}
  plant: {type: discrete_tf, sample_time: 0.1, num: [0, 0.5], den: [1, -0.5]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
metrics:
  - {name: e, kind: rmse, signal: plant.y, reference: ref.y}
analysis:
  loops:
    - {name: a, break_at: ctrl.u, alpha: 0.1}
reproduce:
  experiment: t
  cases:
    - {label: base, figures: [{metric: e}]}
"""

# (where, the key as written, the misspelling, the key the reader suggests)
MISSPELT = [
    ("top level", "simulation:", "simulaton:", "simulation"),
    ("simulation", "duration: 1.0", "durtion: 1.0", "duration"),
    ("a metric", "reference: ref.y", "refrence: ref.y", "reference"),
    ("the analysis section", "  loops:", "  loopz:", "loops"),
    ("an analysis loop", "alpha: 0.1}", "alpah: 0.1}", "alpha"),
    ("the reproduce section", "  experiment: t", "  experimnt: t", "experiment"),
    ("a reproduce case", "{label: base,", "{lable: base,", "label"),
    ("a reproduce figure", "{metric: e}", "{metrc: e}", "metric"),
]


def test_the_good_diagram_passes_both(validator, tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    assert not list(validator.iter_errors(_plain(path)))
    load_diagram(path)


@pytest.mark.parametrize("where,old,new,hint", MISSPELT, ids=[m[0] for m in MISSPELT])
def test_a_misspelt_key_is_rejected_by_the_schema_and_the_reader(validator, tmp_path, where, old, new, hint):
    assert old in GOOD
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace(old, new, 1))
    assert list(validator.iter_errors(_plain(path))), "the schema accepts the misspelling"
    with pytest.raises(DiagramError) as info:
        load_diagram(path)
    line = next(i for i, t in enumerate(path.read_text().splitlines(), 1) if new in t)
    bad = new.strip(" {").split(":")[0]
    [p] = [p for p in info.value.problems if f"unknown key '{bad}'" in p.message]
    assert p.location.line == line and f"did you mean '{hint}'?" in p.message, str(p)


def test_the_schema_command_writes_the_generated_schema(tmp_path, capsys):
    out = tmp_path / "schema.json"
    assert main(["schema", "-o", str(out)]) == 0
    assert json.loads(out.read_text()) == json.loads(json.dumps(diagram_schema()))
