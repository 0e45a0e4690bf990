"""The invariant of `validate`: a diagram it passes runs without a diagram error.

Over the bundled diagrams and mutated copies of them (a connection dropped, duplicated or
rewired, a key misspelt, a block parameter or sample time given a wrong type or an odd value,
simulation keys set to odd values), if :func:`~coordsim.engine.validate.validate` returns no
problem, then a run of the same file with the same overrides (a duration of a few base ticks)
raises no :class:`DiagramError` -- and no error other than a runtime :class:`SimulationError`.
Examples are drawn reproducibly (``derandomize``); the default suite takes the cheap diagrams,
``-m slow`` all of them.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st

from coordsim.engine.compiler import base_tick
from coordsim.engine.diagram.yamlsrc import load_marked
from coordsim.engine.errors import DiagramError, SimulationError
from coordsim.engine.simulate import simulate
from coordsim.engine.validate import check, validate

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"
ALL = sorted(p.relative_to(DIAGRAMS).as_posix() for p in
             list(DIAGRAMS.glob("*.yaml")) + list((DIAGRAMS / "examples").glob("*.yaml")))
CHEAP = ["examples/pi_first_order.yaml", "examples/multirate.yaml", "examples/subdiagram.yaml",
         "examples/noisy_armax.yaml", "examples/pendulum_ode.yaml", "ch7_thermal_pi.yaml"]
TICKS = 4  # the runs last this many base ticks (of the mutant, else of the original)
# a counterexample is reported as drawn (its message names the mutation): shrinking would rerun
# validate and the run hundreds of times
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)

ODD_VALUES = ["x", -1, 0, 0.0, 1.0e9, -1.0e-9, True, None, [], [[1.0, 2.0], [3.0]], {"a": 1}, [0.5, "y"], 1.5, 7]
ODD_SIMULATION = {"duration": [0, -1, "long", 1.0e-9], "dt": [0.0123, 1.0e-7, -0.1, "fast", 3.0],
                  "solver": ["cvodes", "idas", "euler", 3], "max_step": [1.0e-7, 1.0e-3, 0, "x"],
                  "seed": [-1, 1.5, "s", 2**40], "divergence_bound": [0, -1.0, 1.0e-30, "big"],
                  "jit": ["maybe", "off", False, 1], "chunk": [-1, 1, 2.5, 10**9]}


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """A copy of diagrams/ (mutants sit beside the originals so that relative files resolve)."""
    dst = tmp_path_factory.mktemp("diagrams") / "diagrams"
    shutil.copytree(DIAGRAMS, dst)
    return dst


_duration: dict[str, float] = {}


def _short_duration(path: Path) -> float:
    """TICKS base ticks of the unmutated diagram at ``path``."""
    key = str(path)
    if key not in _duration:
        v = check(path, with_sections=False)
        assert v.ok, v.problems  # the bundled diagram itself is valid
        _duration[key] = TICKS * base_tick(v.system)
    return _duration[key]


def _plain(path: Path):
    return json.loads(json.dumps(load_marked(path)))


def _mutate(doc: dict, data) -> str:
    """Apply one drawn mutation to ``doc`` (in place); return what was done."""
    conns = doc.get("connections") or []
    blocks = doc.get("blocks") or {}
    kinds = ["none", "simulation", "rename key"]
    if conns:
        kinds += ["drop connection", "duplicate connection", "rewire"]
    if blocks:
        kinds += ["parameter", "sample_time", "drop block"]
    kind = data.draw(st.sampled_from(kinds), label="mutation")
    if kind == "none":
        return kind
    if kind == "simulation":
        key = data.draw(st.sampled_from(sorted(ODD_SIMULATION)), label="key")
        value = data.draw(st.sampled_from(ODD_SIMULATION[key]), label="value")
        doc.setdefault("simulation", {})[key] = value
        return f"simulation.{key} = {value!r}"
    if kind == "rename key":
        holders = [("", doc)] + [(f"blocks.{n}", b) for n, b in blocks.items() if isinstance(b, dict)]
        holders += [(f"simulation", doc["simulation"])] if isinstance(doc.get("simulation"), dict) else []
        holders += [(f"metrics[{i}]", m) for i, m in enumerate(doc.get("metrics") or []) if isinstance(m, dict)]
        if isinstance(doc.get("analysis"), dict):
            holders.append(("analysis", doc["analysis"]))
        if isinstance(doc.get("reproduce"), dict):
            holders.append(("reproduce", doc["reproduce"]))
        where, holder = data.draw(st.sampled_from(holders), label="holder")
        if not holder:
            return "none"
        key = data.draw(st.sampled_from(sorted(holder, key=str)), label="key")
        new = data.draw(st.sampled_from([f"{key}x", str(key)[:-1] or "k", str(key).upper(), f"_{key}"]), label="new")
        if new in holder:
            return "none"
        holder[new] = holder.pop(key)
        return f"{where}: key '{key}' -> '{new}'"
    if kind == "drop connection":
        i = data.draw(st.integers(0, len(conns) - 1), label="index")
        return f"dropped connection {conns.pop(i)!r}"
    if kind == "duplicate connection":
        i = data.draw(st.integers(0, len(conns) - 1), label="index")
        conns.append(conns[i])
        return f"duplicated connection {conns[i]!r}"
    if kind == "rewire":
        i, j = (data.draw(st.integers(0, len(conns) - 1), label=n) for n in ("i", "j"))
        a, b = conns[i], conns[j]
        if not (isinstance(a, str) and isinstance(b, str) and "->" in a and "->" in b):
            return "none"
        conns[i] = a.split("->")[0] + "->" + b.split("->")[1]
        return f"rewired {a!r} to {conns[i]!r}"
    name = data.draw(st.sampled_from(sorted(blocks)), label="block")
    body = blocks[name]
    if kind == "drop block":
        del blocks[name]
        return f"dropped block {name}"
    if not isinstance(body, dict):
        return "none"
    if kind == "sample_time":
        value = data.draw(st.sampled_from([0.0123, 1.0e-6, 0, -1, "x", 1.0e6]), label="value")
        body["sample_time"] = value
        return f"{name}.sample_time = {value!r}"
    params = sorted(k for k in body if k not in ("type", "doc", "sample_time", "file"))
    if not params:
        return "none"
    key = data.draw(st.sampled_from(params), label="param")
    value = data.draw(st.sampled_from(ODD_VALUES), label="value")
    body[key] = value
    return f"{name}.{key} = {value!r}"


def _check_invariant(tree: Path, rel: str, data) -> None:
    original = tree / rel
    doc = _plain(original)
    what = _mutate(doc, data)
    path = original.with_name(f"{original.stem}__mutant.yaml")
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    overrides = {"simulation.duration": _short_duration(original)}
    first = check(path, overrides)
    if not first.ok:
        event("validate found a problem")
        return  # nothing to run
    if first.diagram.sim is not None:  # a mutated sample time or dt: a few ticks of the mutant's own
        overrides = {"simulation.duration": TICKS * base_tick(first.system)}
        if validate(path, overrides):
            event("validate found a problem")
            return
    event("valid: run")
    try:
        simulate(path, overrides, jit="off")
    except DiagramError as exc:
        pytest.fail(f"{rel} with {what}: validate found no problem, the run raised\n{exc}")
    except SimulationError:
        pass  # a runtime failure (divergence, a solver), not an invalid diagram


@settings(max_examples=100, derandomize=True, deadline=None, database=None, phases=NO_SHRINK,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_validate_ok_means_the_run_raises_no_diagram_error(tree, data):
    rel = data.draw(st.sampled_from(CHEAP), label="diagram")
    _check_invariant(tree, rel, data)


@pytest.mark.slow
@settings(max_examples=150, derandomize=True, deadline=None, database=None, phases=NO_SHRINK,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_validate_ok_means_the_run_raises_no_diagram_error_on_every_bundled_diagram(tree, data):
    rel = data.draw(st.sampled_from(ALL), label="diagram")
    _check_invariant(tree, rel, data)


@pytest.mark.parametrize("rel", CHEAP)
def test_the_unmutated_cheap_diagrams_validate_and_run(tree, rel):
    """The property is not vacuous: the originals pass validate and run their few ticks."""
    path = tree / rel
    overrides = {"simulation.duration": _short_duration(path)}
    assert validate(path, overrides) == []
    res = simulate(path, overrides, jit="off")
    assert res.t.size == TICKS + 1 or res.t.size == TICKS
