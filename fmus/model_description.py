"""modelDescription.xml of an exported model (FMI 2.0 and FMI 3.0; co-simulation or model exchange).

Variables, in value-reference order: outputs | inputs | states | parameters (FMI 3 adds the
independent variable ``time`` with value reference 0 first). What each declares is derived
from the model's symbolic equations (:class:`coordsim.fmus.export.TickMetadata`), never assumed:

* outputs: ``variability="discrete"`` (co-simulation; ``continuous`` for model exchange).
  ``initial="exact"`` with a start value only when the output at t0 depends on nothing the
  importer can set (no input, state start value or parameter, and not on the start time);
  otherwise ``initial="calculated"`` (no start value) and the output is listed in
  ``ModelStructure/InitialUnknowns`` with exactly the inputs, states and parameters its value
  at t0 depends on (the structural Jacobian of the output expressions);
* inputs: ``variability="continuous"`` with start values;
* states: ``causality="local"``, ``initial="exact"`` with their start values (settable before
  the end of initialisation);
* parameters: ``causality="parameter"``, ``fixed`` or ``tunable``, ``initial="exact"``;
* ``ModelStructure/Outputs`` lists every output with its direct feedthrough
  (``dependencies=""`` when it has none: omitting the attribute would mean "depends on all");
* ``DefaultExperiment``: start time, stop time (the diagram's duration when exported from a
  diagram) and ``stepSize`` = the sample time;
* ``UnitDefinitions``: every unit used, with ``<BaseUnit>`` SI exponents (kg, m, s, A, K, mol,
  cd, rad), factor and offset when the unit is recognised (:func:`base_unit`).

FMI 2 has no arrays: a port ``y`` of size n > 1 becomes ``y[1]`` ... ``y[n]``, a matrix
parameter ``K`` becomes ``K[i,j]`` (row-major). FMI 3 uses arrays with ``<Dimension>``.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np

from .. import __version__

_STRUCTURED = re.compile(
    r"[A-Za-z_][A-Za-z0-9_]*(\[\d+(,\d+)*\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+(,\d+)*\])?)*"
)
LOG_CATEGORIES = (
    ("logStatusError", "errors: illegal calls, wrong GUID, failed or non-finite evaluations"),
    ("logCalls", "one line per successful step (debug logging)"),
)


# --------------------------------------------------------------------------------------------
# names


def port_element_names(name: str, size: int) -> list[str]:
    return [name] if size == 1 else [f"{name}[{i + 1}]" for i in range(size)]


def parameter_element_names(p) -> list[str]:
    rows, cols = p.shape
    if p.kind == "float" or (p.kind == "vector" and rows == 1):
        return [p.name]
    if p.kind == "vector":
        return [f"{p.name}[{i + 1}]" for i in range(rows)]
    return [f"{p.name}[{i + 1},{j + 1}]" for i in range(rows) for j in range(cols)]


def element_names(meta) -> list[str]:
    """FMI 2 scalar names of the elements: outputs | inputs | states | parameters."""
    names = []
    for p in meta.outputs:
        names += port_element_names(p.name, p.size)
    for p in meta.inputs:
        names += port_element_names(p.name, p.size)
    names += list(meta.state_names)
    for p in meta.parameters:
        names += parameter_element_names(p)
    return names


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


# --------------------------------------------------------------------------------------------
# units

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# name -> (exponents, factor, offset); value in SI = factor * value + offset
_UNITS = {
    "1": ({}, 1.0, 0.0), "kg": ({"kg": 1}, 1.0, 0.0), "g": ({"kg": 1}, 1e-3, 0.0),
    "m": ({"m": 1}, 1.0, 0.0), "s": ({"s": 1}, 1.0, 0.0), "A": ({"A": 1}, 1.0, 0.0),
    "K": ({"K": 1}, 1.0, 0.0), "mol": ({"mol": 1}, 1.0, 0.0), "cd": ({"cd": 1}, 1.0, 0.0),
    "rad": ({"rad": 1}, 1.0, 0.0), "deg": ({"rad": 1}, math.pi / 180.0, 0.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0, 0.0), "J": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0, 0.0), "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0, 0.0),
    "Hz": ({"s": -1}, 1.0, 0.0), "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0, 0.0),
    "min": ({"s": 1}, 60.0, 0.0), "h": ({"s": 1}, 3600.0, 0.0), "bar": ({"kg": 1, "m": -1, "s": -2}, 1e5, 0.0),
    "degC": ({"K": 1}, 1.0, 273.15),
}
_PREFIX = {"m": 1e-3, "k": 1e3, "c": 1e-2, "u": 1e-6, "M": 1e6, "n": 1e-9, "G": 1e9}


def _atom(token: str):
    m = re.fullmatch(r"([A-Za-z]+|1)(?:\^?(-?\d+))?", token)
    if not m:
        return None
    name, power = m.group(1), int(m.group(2)) if m.group(2) else 1
    if name in _UNITS:
        exps, factor, offset = _UNITS[name]
    elif len(name) > 1 and name[0] in _PREFIX and name[1:] in _UNITS and name[1:] not in ("degC", "1"):
        exps, factor, offset = _UNITS[name[1:]]
        factor *= _PREFIX[name[0]]
    else:
        return None
    return {k: v * power for k, v in exps.items()}, factor ** power, offset


def _product(text: str):
    """Exponents, factor and offset of a product ``a.b c*d`` (None if a factor is unknown)."""
    exps: dict[str, int] = {}
    factor, offsets = 1.0, []
    for token in re.split(r"[.*\s]+", text.strip()):
        if not token:
            continue
        atom = _atom(token)
        if atom is None:
            return None
        e, f, o = atom
        for k, v in e.items():
            exps[k] = exps.get(k, 0) + v
        factor *= f
        offsets.append(o)
    return exps, factor, offsets


def base_unit(unit: str):
    """``(exponents, factor, offset)`` of ``unit`` in SI base units, or ``None`` if unknown.

    Accepts products (``N.m``, ``N m``, ``kg*m^2``), one division (``m/s^2``, ``N/(N m)``),
    exponents written ``^2`` or ``2``, and the prefixes m, k, c, u, M, n, G. An offset
    (``degC``) is kept only for a unit that is that single unit.
    """
    text = (unit or "").strip()
    if not text:
        return None
    num_text, _, den_text = text.partition("/")
    if "/" in den_text:
        return None
    den_text = den_text.strip()
    if den_text.startswith("(") and den_text.endswith(")"):
        den_text = den_text[1:-1]
    if "(" in num_text or "(" in den_text:
        return None
    top = _product(num_text)
    bottom = _product(den_text) if den_text else ({}, 1.0, [])
    if top is None or bottom is None:
        return None
    exps = dict(top[0])
    for k, v in bottom[0].items():
        exps[k] = exps.get(k, 0) - v
    offsets = top[2] + bottom[2]
    offset = offsets[0] if len(offsets) == 1 and not den_text else 0.0
    if any(offsets) and offset == 0.0:
        return None  # an offset unit inside a product (degC/s) is ambiguous
    return {k: v for k, v in exps.items() if v}, top[1] / bottom[1], offset


def _unit_definitions(root: ET.Element, units) -> None:
    if not units:
        return
    ud = ET.SubElement(root, "UnitDefinitions")
    for u in units:
        el = ET.SubElement(ud, "Unit", {"name": u})
        base = base_unit(u)
        if base is None:
            continue
        exps, factor, offset = base
        attrs = {k: str(exps[k]) for k in _BASE if exps.get(k)}
        if factor != 1.0:
            attrs["factor"] = num(factor)
        if offset:
            attrs["offset"] = num(offset)
        ET.SubElement(el, "BaseUnit", attrs)


def _units(meta) -> list[str]:
    units = [p.unit for p in (*meta.outputs, *meta.inputs)] + [p.unit for p in meta.parameters]
    units += list(getattr(meta, "state_units", ()) or ())
    return sorted({u for u in units if u})


# --------------------------------------------------------------------------------------------
# common pieces


def _root(tag_attrs: dict) -> ET.Element:
    return ET.Element("fmiModelDescription", {k: v for k, v in tag_attrs.items() if v is not None})


def _common_tail(root: ET.Element, meta) -> None:
    _unit_definitions(root, _units(meta))
    lc = ET.SubElement(root, "LogCategories")
    for name, doc in LOG_CATEGORIES:
        ET.SubElement(lc, "Category", {"name": name, "description": doc})
    de = {"startTime": num(meta.start_time)}
    if meta.stop_time is not None:
        de["stopTime"] = num(meta.stop_time)
    de["stepSize"] = num(meta.sample_time)
    ET.SubElement(root, "DefaultExperiment", de)


def _text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _description(meta) -> str:
    if meta.kind == "diagram":
        text = f"coordsim diagram '{meta.block_name}', base tick {num(meta.sample_time)} s"
    elif meta.sampled:
        text = (f"coordsim block '{meta.block_name}' (type '{meta.block_type}'), sampled every "
                f"{num(meta.sample_time)} s")
    else:
        text = f"coordsim block '{meta.block_name}' (type '{meta.block_type}'), stateless: outputs at every instant"
    if meta.grid_only:
        text += "; communication points must lie on the grid startTime + k*stepSize (others are refused)"
    return text + (f": {meta.description}" if meta.description else "")


def output_initial(meta) -> list[bool]:
    """Per scalar output: True when its value at t0 is a constant (``initial="exact"``)."""
    return [not deps and not t_dep for deps, t_dep in zip(meta.initial_dependencies, meta.initial_time)]


def _source_files(parent: ET.Element, files) -> None:
    sf = ET.SubElement(parent, "SourceFiles")
    for f in files:
        ET.SubElement(sf, "File", {"name": f})


def build_description(model_identifier: str, files) -> str:
    """``sources/buildDescription.xml`` (FMI 3): the C sources that make the binary."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    sfs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for f in files:
        ET.SubElement(sfs, "SourceFile", {"name": f})
    ET.SubElement(sfs, "PreprocessorDefinition", {"name": "CASADI_SYMBOL_EXPORT", "value": ""})
    ET.SubElement(bc, "Library", {"name": "m"})
    return _text(root)


# --------------------------------------------------------------------------------------------
# FMI 2.0


def fmi2_model_description(meta, model_identifier: str, guid: str, sources=(), interface: str = "cs") -> str:
    """The FMI 2.0 modelDescription.xml (co-simulation, or model exchange with ``interface="me"``)."""
    names = element_names(meta)
    me = interface == "me"
    root = _root({
        "fmiVersion": "2.0",
        "modelName": meta.block_name,
        "guid": guid,
        "description": _description(meta),
        "generationTool": f"coordsim {__version__}",
        "variableNamingConvention": _naming(names + [f"der({n})" for n in meta.state_names] if me else names),
        "numberOfEventIndicators": "0",
    })
    if me:
        it = ET.SubElement(root, "ModelExchange", {
            "modelIdentifier": model_identifier,
            "needsExecutionTool": "false",
            "completedIntegratorStepNotNeeded": "true",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "false",
            "canSerializeFMUstate": "false",
            "providesDirectionalDerivative": "true",
        })
    else:
        it = ET.SubElement(root, "CoSimulation", {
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
    if sources:
        _source_files(it, sources)
    _common_tail(root, meta)
    mv = ET.SubElement(root, "ModelVariables")
    vr = 0

    def scalar(name, causality, variability, initial, start, unit="", description="", derivative=None):
        nonlocal vr
        attrs = {"name": name, "valueReference": str(vr)}
        if description:
            attrs["description"] = description
        attrs.update({"causality": causality, "variability": variability})
        if initial:
            attrs["initial"] = initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {}
        if derivative is not None:
            real["derivative"] = str(derivative)
        if start is not None:
            real["start"] = num(start)
        if unit:
            real["unit"] = unit
        ET.SubElement(sv, "Real", real)
        vr += 1
        return vr  # 1-based index into ModelVariables

    exact = output_initial(meta)
    out_var = "continuous" if me else "discrete"
    k = 0
    output_index = []
    for p in meta.outputs:
        for n in port_element_names(p.name, p.size):
            if exact[k]:
                output_index.append(scalar(n, "output", out_var, "exact", meta.y_start[k], p.unit,
                                           p.doc or f"output port {p.name}"))
            else:
                output_index.append(scalar(n, "output", out_var, "calculated", None, p.unit,
                                           p.doc or f"output port {p.name}"))
            k += 1
    k = 0
    input_index = []
    for p in meta.inputs:
        for n in port_element_names(p.name, p.size):
            input_index.append(scalar(n, "input", "continuous", None, meta.u_start[k], p.unit,
                                      p.doc or f"input port {p.name}"))
            k += 1
    state_index = []
    units = list(getattr(meta, "state_units", ()) or ())
    for i, n in enumerate(meta.state_names):
        cont = me and i < meta.n_cstate
        state_index.append(scalar(n, "local", "continuous" if cont else "discrete", "exact", meta.z0[i],
                                  units[i] if i < len(units) else "",
                                  "continuous state" if cont else "discrete state of the model"))
    param_index = []
    for p in meta.parameters:
        for n, v in zip(parameter_element_names(p), p.values):
            param_index.append(scalar(n, "parameter", p.variability, "exact", v, p.unit, p.doc or f"parameter {p.name}"))
    der_index = []
    if me:
        for i in range(meta.n_cstate):
            der_index.append(scalar(f"der({meta.state_names[i]})", "local", "continuous", "calculated", None,
                                    "", f"time derivative of {meta.state_names[i]}", derivative=state_index[i]))

    known = input_index + state_index + param_index  # columns of the initial dependencies
    ms = ET.SubElement(root, "ModelStructure")
    if meta.dependencies:
        outs = ET.SubElement(ms, "Outputs")
        for i, deps in enumerate(meta.dependencies):
            deps = sorted(set(input_index[j] for j in deps) | (
                {state_index[j] for j in meta.state_dependencies[i]} if me else set()))
            ET.SubElement(outs, "Unknown", {"index": str(output_index[i]), "dependencies": " ".join(map(str, deps))})
    if me and der_index:
        ders = ET.SubElement(ms, "Derivatives")
        for i in range(meta.n_cstate):
            deps = sorted({input_index[j] for j in meta.der_input_dependencies[i]}
                          | {state_index[j] for j in meta.der_state_dependencies[i]})
            ET.SubElement(ders, "Unknown", {"index": str(der_index[i]), "dependencies": " ".join(map(str, deps))})
    initial = [(output_index[i], meta.initial_dependencies[i]) for i in range(len(output_index)) if not exact[i]]
    if me:
        initial += [(der_index[i], meta.der_initial_dependencies[i]) for i in range(meta.n_cstate)]
    if initial:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for index, deps in sorted(initial):
            ET.SubElement(iu, "Unknown", {"index": str(index),
                                          "dependencies": " ".join(str(known[j]) for j in sorted(deps))})
    return _text(root)


# --------------------------------------------------------------------------------------------
# FMI 3.0


def group_elements(names) -> list[tuple[str, int]]:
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
    for name, count in group_elements(meta.state_names):
        out.append((name, "local", "state", e, count, [count] if count > 1 else [], "", ""))
        e += count
    for p in meta.parameters:
        dims = [] if p.kind == "float" or (p.kind == "vector" and p.size == 1) else (
            [p.shape[0]] if p.kind == "vector" else list(p.shape))
        out.append((p.name, "parameter", p.variability, e, p.size, dims, p.unit, p.doc))
        e += p.size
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
    })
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
    exact = output_initial(meta)
    vr_of_element = {}
    output_rows = []
    for vr, (name, causality, kind, first, count, dims, unit, doc) in enumerate(rows, start=1):
        attrs = {"name": name, "valueReference": str(vr)}
        if doc:
            attrs["description"] = doc
        attrs["causality"] = causality
        with_start = True
        if causality == "output":
            is_exact = all(exact[first:first + count])
            attrs.update(variability="discrete", initial="exact" if is_exact else "calculated")
            with_start = is_exact
            output_rows.append((vr, first, count, is_exact))
        elif causality == "local":
            attrs.update(variability="discrete", initial="exact")
        elif causality == "input":
            attrs["variability"] = "continuous"
        else:
            attrs.update(variability=kind, initial="exact")
        if with_start:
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
    for vr, first, count, _ in output_rows:
        deps = set()
        for i in range(first, first + count):
            deps |= {vr_of_element[u0 + j] for j in meta.dependencies[i]}
        ET.SubElement(ms, "Output", {"valueReference": str(vr),
                                     "dependencies": " ".join(str(d) for d in sorted(deps))})
    for vr, first, count, is_exact in output_rows:
        if is_exact:
            continue
        deps = set()
        for i in range(first, first + count):
            deps |= {vr_of_element[u0 + j] for j in meta.initial_dependencies[i]}
            if meta.initial_time[i]:
                deps.add(0)
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr),
                                             "dependencies": " ".join(str(d) for d in sorted(deps))})
    return _text(root)


def element_names_of(ports) -> list[str]:
    """FMI 2 scalar names of the elements of ``ports`` (in order)."""
    return [n for p in ports for n in port_element_names(p.name, p.size)]


# --------------------------------------------------------------------------------------------
# FMI 3.0 model exchange


def _fmi3_me_variables(meta):
    """Rows (name, kind, first element, count, dims, unit, doc) of an FMI 3 ME FMU; elements
    outputs | inputs | states (continuous ones scalar, first) | derivatives."""
    rows, e = [], 0
    for p in meta.outputs:
        rows.append((p.name, "output", e, p.size, [p.size] if p.size > 1 else [], p.unit, p.doc))
        e += p.size
    for p in meta.inputs:
        rows.append((p.name, "input", e, p.size, [p.size] if p.size > 1 else [], p.unit, p.doc))
        e += p.size
    for i in range(meta.n_cstate):
        rows.append((meta.state_names[i], "cstate", e, 1, [], "", "continuous state"))
        e += 1
    for name, count in group_elements(meta.state_names[meta.n_cstate:]):
        rows.append((name, "dstate", e, count, [count] if count > 1 else [], "", "discrete state"))
        e += count
    for i in range(meta.n_cstate):
        rows.append((f"der({meta.state_names[i]})", "der", e, 1, [], "", f"time derivative of {meta.state_names[i]}"))
        e += 1
    return rows


def fmi3_me_variable_table(meta) -> str:
    """C tables mapping FMI 3 value references (1..N; 0 is time) to ME core elements."""
    rows = _fmi3_me_variables(meta)
    return "\n".join([
        f"#define ME3_NVARS {len(rows)}",
        "static const unsigned int ME3_FIRST[] = {" + (", ".join(str(r[2]) for r in rows) or "0") + "};",
        "static const unsigned int ME3_COUNT[] = {" + (", ".join(str(r[3]) for r in rows) or "0") + "};",
    ])


def fmi3_me_model_description(meta, model_identifier: str, token: str) -> str:
    """The FMI 3.0 model-exchange modelDescription.xml (see :mod:`coordsim.fmus.me_export`)."""
    rows = _fmi3_me_variables(meta)
    root = _root({
        "fmiVersion": "3.0",
        "modelName": meta.block_name,
        "instantiationToken": token,
        "description": _description(meta),
        "generationTool": f"coordsim {__version__}",
        "variableNamingConvention": _naming([r[0] for r in rows]),
    })
    ET.SubElement(root, "ModelExchange", {
        "modelIdentifier": model_identifier,
        "canGetAndSetFMUState": "false",
        "canSerializeFMUState": "false",
        "providesDirectionalDerivatives": "true",
        "providesAdjointDerivatives": "false",
        "needsCompletedIntegratorStep": "false",
    })
    _common_tail(root, meta)
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": "0", "causality": "independent",
                                  "variability": "continuous", "description": "simulation time"})
    exact = output_initial(meta)
    start = np.concatenate([meta.y_start, meta.u_start, meta.z0])
    vr_of_element, out_rows, der_rows, state_vr = {}, [], [], []
    for vr, (name, kind, first, count, dims, unit, doc) in enumerate(rows, start=1):
        attrs = {"name": name, "valueReference": str(vr)}
        if doc:
            attrs["description"] = doc
        with_start = True
        if kind == "output":
            is_exact = all(exact[first:first + count])
            attrs.update(causality="output", variability="continuous", initial="exact" if is_exact else "calculated")
            with_start = is_exact
            out_rows.append((vr, first, count, is_exact))
        elif kind == "input":
            attrs.update(causality="input", variability="continuous")
        elif kind == "cstate":
            attrs.update(causality="local", variability="continuous", initial="exact")
            state_vr.append(vr)
        elif kind == "dstate":
            attrs.update(causality="local", variability="discrete", initial="exact")
        else:
            i = len(der_rows)
            attrs.update(causality="local", variability="continuous", initial="calculated",
                         derivative=str(state_vr[i]))
            with_start = False
            der_rows.append((vr, i))
        if with_start:
            attrs["start"] = " ".join(num(v) for v in start[first:first + count])
        if unit:
            attrs["unit"] = unit
        var = ET.SubElement(mv, "Float64", attrs)
        for d in dims:
            ET.SubElement(var, "Dimension", {"start": str(d)})
        for j in range(first, first + count):
            vr_of_element[j] = vr
    u0, s0 = meta.ny, meta.ny + meta.nu
    ms = ET.SubElement(root, "ModelStructure")

    def deps_text(deps):
        return " ".join(str(d) for d in sorted(deps))

    for vr, first, count, _ in out_rows:
        deps = set()
        for i in range(first, first + count):
            deps |= {vr_of_element[u0 + j] for j in meta.dependencies[i]}
            deps |= {vr_of_element[s0 + j] for j in meta.state_dependencies[i]}
        ET.SubElement(ms, "Output", {"valueReference": str(vr), "dependencies": deps_text(deps)})
    for vr, i in der_rows:
        deps = {vr_of_element[u0 + j] for j in meta.der_input_dependencies[i]}
        deps |= {vr_of_element[s0 + j] for j in meta.der_state_dependencies[i]}
        ET.SubElement(ms, "ContinuousStateDerivative", {"valueReference": str(vr), "dependencies": deps_text(deps)})
    for vr, first, count, is_exact in out_rows:
        if not is_exact:
            deps = set()
            for i in range(first, first + count):
                deps |= {vr_of_element[u0 + j] for j in meta.initial_dependencies[i]}
            ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr), "dependencies": deps_text(deps)})
    for vr, i in der_rows:
        deps = {vr_of_element[u0 + j] for j in meta.der_initial_dependencies[i]}
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr), "dependencies": deps_text(deps)})
    return _text(root)
