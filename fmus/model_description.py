"""modelDescription.xml of an exported block (FMI 2.0 and FMI 3.0 co-simulation).

Variables, in value-reference order: outputs | inputs | states | parameters (FMI 3 adds the
independent variable ``time`` with value reference 0 first).

* outputs and states: ``variability="discrete" initial="exact"`` with start values (the
  outputs' start values are g(z0, u_start) at t = 0; when inputs, states or parameters are
  changed before initialisation, the outputs at t0 follow them);
* inputs: ``variability="continuous"`` (any signal; the FMU samples it) with start values;
* parameters: ``fixed`` or ``tunable``, ``initial="exact"`` with start values;
* ``ModelStructure/Outputs`` lists every output, with ``dependencies=""`` when it has no
  direct feedthrough (omitting the attribute would mean "depends on every input");
* ``DefaultExperiment stepSize`` is the block's sample time.

FMI 2 has no arrays: a port ``y`` of size n > 1 becomes ``y[1]`` ... ``y[n]``, a matrix
parameter ``K`` becomes ``K[i,j]`` (row-major). FMI 3 uses arrays with ``<Dimension>``.
"""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np

from .. import __version__

_STRUCTURED = re.compile(
    r"[A-Za-z_][A-Za-z0-9_]*(\[\d+(,\d+)*\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+(,\d+)*\])?)*"
)
LOG_CATEGORIES = (
    ("logStatusError", "errors: illegal calls, wrong GUID, failed evaluations"),
    ("logCalls", "one line per successful step (debug logging)"),
)


def port_element_names(name: str, size: int) -> list[str]:
    return [name] if size == 1 else [f"{name}[{i + 1}]" for i in range(size)]


def parameter_element_names(p) -> list[str]:
    rows, cols = p.shape
    if p.kind == "float":
        return [p.name]
    if p.kind == "vector":
        return [f"{p.name}[{i + 1}]" for i in range(rows)]
    return [f"{p.name}[{i + 1},{j + 1}]" for i in range(rows) for j in range(cols)]


def num(x: float) -> str:
    """xs:double text of a number (shortest round-trip representation)."""
    x = float(x)
    if np.isnan(x):
        return "NaN"
    if np.isinf(x):
        return "INF" if x > 0 else "-INF"
    text = repr(x)
    return text[:-2] if text.endswith(".0") else text


def _naming(names) -> str:
    return "structured" if all(_STRUCTURED.fullmatch(n) for n in names) else "flat"


def _units(meta) -> list[str]:
    units = [p.unit for p in (*meta.outputs, *meta.inputs)] + [p.unit for p in meta.parameters]
    return sorted({u for u in units if u})


def _root(tag_attrs: dict, meta) -> ET.Element:
    root = ET.Element("fmiModelDescription", {k: v for k, v in tag_attrs.items() if v is not None})
    return root


def _common_tail(root: ET.Element, meta) -> None:
    units = _units(meta)
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(ud, "Unit", {"name": u})
    lc = ET.SubElement(root, "LogCategories")
    for name, doc in LOG_CATEGORIES:
        ET.SubElement(lc, "Category", {"name": name, "description": doc})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0", "stepSize": num(meta.sample_time)})


def _text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _description(meta) -> str:
    text = f"coordsim block '{meta.block_name}' (type '{meta.block_type}'), sampled every {num(meta.sample_time)} s"
    return text + (f": {meta.description}" if meta.description else "")


def fmi2_model_description(meta, model_identifier: str, guid: str) -> str:
    """The FMI 2.0 co-simulation modelDescription.xml of a block's tick (see module doc)."""
    from .export import element_names

    names = element_names(meta)
    root = _root({
        "fmiVersion": "2.0",
        "modelName": meta.block_name,
        "guid": guid,
        "description": _description(meta),
        "generationTool": f"coordsim {__version__}",
        "variableNamingConvention": _naming(names),
        "numberOfEventIndicators": "0",
    }, meta)
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    _common_tail(root, meta)
    mv = ET.SubElement(root, "ModelVariables")
    vr = 0

    def scalar(name, causality, variability, initial, start, unit="", description=""):
        nonlocal vr
        attrs = {"name": name, "valueReference": str(vr)}
        if description:
            attrs["description"] = description
        attrs.update({"causality": causality, "variability": variability})
        if initial:
            attrs["initial"] = initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {"start": num(start)}
        if unit:
            real["unit"] = unit
        ET.SubElement(sv, "Real", real)
        vr += 1

    k = 0
    for p in meta.outputs:
        for n in port_element_names(p.name, p.size):
            scalar(n, "output", "discrete", "exact", meta.y_start[k], p.unit, p.doc or f"output port {p.name}")
            k += 1
    k = 0
    input_index = []
    for p in meta.inputs:
        for n in port_element_names(p.name, p.size):
            input_index.append(vr + 1)  # 1-based index into ModelVariables
            scalar(n, "input", "continuous", None, meta.u_start[k], p.unit, p.doc or f"input port {p.name}")
            k += 1
    for i, n in enumerate(meta.state_names):
        scalar(n, "local", "discrete", "exact", meta.z0[i], "", "discrete state of the block")
    for p in meta.parameters:
        for n, v in zip(parameter_element_names(p), p.values):
            scalar(n, "parameter", p.variability, "exact", v, p.unit, p.doc or f"block parameter {p.name}")

    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs") if meta.dependencies else None
    for i, deps in enumerate(meta.dependencies):
        ET.SubElement(outs, "Unknown", {
            "index": str(i + 1),
            "dependencies": " ".join(str(input_index[j]) for j in deps),
        })
    return _text(root)


def _fmi3_variables(meta):
    """(name, causality, kind, first element, count, dims, unit, doc) of the FMI 3 variables."""
    out = []
    e = 0
    for p in meta.outputs:
        out.append((p.name, "output", "port", e, p.size, [p.size] if p.size > 1 else [], p.unit, p.doc))
        e += p.size
    for p in meta.inputs:
        out.append((p.name, "input", "port", e, p.size, [p.size] if p.size > 1 else [], p.unit, p.doc))
        e += p.size
    for name, count in _group_elements(meta.state_names):
        out.append((name, "local", "state", e, count, [count] if count > 1 else [], "", ""))
        e += count
    for p in meta.parameters:
        dims = [] if p.kind == "float" else ([p.shape[0]] if p.kind == "vector" else list(p.shape))
        out.append((p.name, "parameter", p.variability, e, p.size, dims, p.unit, p.doc))
        e += p.size
    return out


def _group_elements(names) -> list[tuple[str, int]]:
    """Runs ``a[1]..a[n]`` of consecutive scalar names -> (``a``, n); others -> (name, 1)."""
    out: list[tuple[str, int]] = []
    for name in names:
        m = re.fullmatch(r"(.+)\[(\d+)\]", name)
        if m and out and out[-1][0] == m.group(1) and int(m.group(2)) == out[-1][1] + 1 and out[-1][1] > 0:
            out[-1] = (m.group(1), out[-1][1] + 1)
        elif m and int(m.group(2)) == 1:
            out.append((m.group(1), 1))
        else:
            out.append((name, 1))
    return out


def fmi3_variable_table(meta) -> str:
    """C tables mapping FMI 3 value references (1..N; 0 is time) to element ranges."""
    rows = _fmi3_variables(meta)
    first = ", ".join(str(r[3]) for r in rows) or "0"
    count = ", ".join(str(r[4]) for r in rows) or "0"
    return "\n".join([
        f"#define CS3_NVARS {len(rows)}",
        f"static const unsigned int CS3_FIRST[] CS_UNUSED = {{{first}}};",
        f"static const unsigned int CS3_COUNT[] CS_UNUSED = {{{count}}};",
    ])


def fmi3_model_description(meta, model_identifier: str, token: str) -> str:
    """The FMI 3.0 co-simulation modelDescription.xml (arrays via ``<Dimension>``)."""
    rows = _fmi3_variables(meta)
    root = _root({
        "fmiVersion": "3.0",
        "modelName": meta.block_name,
        "instantiationToken": token,
        "description": _description(meta),
        "generationTool": f"coordsim {__version__}",
        "variableNamingConvention": _naming([r[0] for r in rows]),
    }, meta)
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "canHandleVariableCommunicationStepSize": "true",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
        "hasEventMode": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "providesIntermediateUpdate": "false",
    })
    _common_tail(root, meta)
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": "0", "causality": "independent",
                                  "variability": "continuous", "description": "simulation time"})
    start = np.concatenate([meta.y_start, meta.u_start, meta.z0, meta.p_start])
    vr_of_element = {}
    for vr, (name, causality, kind, first, count, dims, unit, doc) in enumerate(rows, start=1):
        attrs = {"name": name, "valueReference": str(vr)}
        if doc:
            attrs["description"] = doc
        attrs["causality"] = causality
        if causality == "output" or causality == "local":
            attrs.update(variability="discrete", initial="exact")
        elif causality == "input":
            attrs["variability"] = "continuous"
        else:
            attrs.update(variability=kind, initial="exact")
        attrs["start"] = " ".join(num(v) for v in start[first:first + count])
        if unit:
            attrs["unit"] = unit
        var = ET.SubElement(mv, "Float64", attrs)
        for d in dims:
            ET.SubElement(var, "Dimension", {"start": str(d)})
        for j in range(first, first + count):
            vr_of_element[j] = vr

    ms = ET.SubElement(root, "ModelStructure")
    u0 = meta.ny
    y_first = 0
    for vr, row in enumerate(rows, start=1):
        if row[1] != "output":
            continue
        deps = set()
        for i in range(row[3], row[3] + row[4]):
            deps |= {vr_of_element[u0 + j] for j in meta.dependencies[i]}
        ET.SubElement(ms, "Output", {"valueReference": str(vr),
                                     "dependencies": " ".join(str(d) for d in sorted(deps))})
        y_first += row[4]
    return _text(root)
