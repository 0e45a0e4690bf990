"""Meta-tests over the block registry: every block type documents itself (summary, ports,
parameters), so `coordsim blocks TYPE` and the schema never show an undocumented name."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from coordsim.engine.build import instantiate
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.plugins import block_types

ROOT = Path(__file__).resolve().parents[2]
TYPES = block_types()
# block types whose port names the user chooses (expressions, ODEs, Python code, an FMU's variables)
USER_NAMED_PORTS = {"expression", "ode", "python", "fmu"}


@pytest.mark.parametrize("name", sorted(TYPES))
def test_every_block_type_has_a_summary_and_documents_its_parameters(name):
    cls = TYPES[name]
    doc = cls.__doc__ or ""
    assert doc.strip().splitlines()[0].strip(), f"{name}: no one-line summary"
    assert re.search(r"\b(Ports?|Inputs?|Outputs?|in ``|out ``)", doc), f"{name}: its docstring names no ports"
    undocumented = [p.name for p in cls.PARAMS if not p.doc and f"``{p.name}``" not in doc]
    assert not undocumented, f"{name}: parameters with no doc= and not named in the docstring: {undocumented}"


def _instances():
    """The blocks of every bundled diagram, instantiated as a run would (no symbolic build)."""
    out = []
    for path in sorted((ROOT / "diagrams").glob("*.yaml")) + sorted((ROOT / "diagrams" / "examples").glob("*.yaml")):
        for spec in load_diagram(path).blocks:
            problems: list = []
            block = instantiate(spec, problems)
            if block is not None:
                out.append((spec.type, block))
    return out


def test_every_port_of_a_bundled_block_is_named_in_its_type_docstring():
    missing = {}
    for type_, block in _instances():
        if type_ in USER_NAMED_PORTS:
            continue
        doc = TYPES[type_].__doc__
        for port in [*block.input_ports(), *block.output_ports()]:
            # numbered families (u1, u2, ...) are documented by their first member or as ``uN``
            family = re.sub(r"\d+$", "", port.name)
            if (f"``{port.name}``" not in doc and f"``{family}1``" not in doc
                    and not re.search(rf"``{re.escape(family)}(i|k|n|N|_i)``", doc)):
                missing.setdefault(type_, set()).add(port.name)
    assert not missing, f"ports not named in their block type's docstring: {missing}"
