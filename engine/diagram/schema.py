"""JSON Schema (draft 2020-12) of the diagram format, generated from the block registry."""
from __future__ import annotations

from ..block import REGISTRY, Param
from .reader import METRIC_KINDS, SOLVERS

_SIGNAL = {"type": "string", "pattern": r"^[A-Za-z_][\w/]*\.[A-Za-z_]\w*(\[\d+\])?$"}
_NUMBER = {"type": "number"}


def _param_schema(p: Param) -> dict:
    kind = {
        "float": {"type": "number"},
        "int": {"type": "integer"},
        "bool": {"type": "boolean"},
        "str": {"type": "string", **({"enum": list(p.choices)} if p.choices else {})},
        "path": {"type": "string"},
        "vector": {"oneOf": [_NUMBER, {"type": "array", "items": _NUMBER}]},
        "matrix": {"oneOf": [_NUMBER, {"type": "array", "items": _NUMBER},
                             {"type": "array", "items": {"type": "array", "items": _NUMBER}}]},
        "expr": {"oneOf": [{"type": ["string", "number"]}, {"type": "array", "items": {"type": ["string", "number"]}}]},
        "any": {},
    }[p.kind]
    if p.doc or p.unit:
        kind = {**kind, "description": (p.doc + (f" [{p.unit}]" if p.unit else "")).strip()}
    return kind


def block_schema(type_name: str) -> dict:
    cls = REGISTRY[type_name]
    props = {"type": {"const": type_name}, "doc": {"type": "string"}}
    if cls.TIME_DOMAIN != "continuous":
        props["sample_time"] = {"type": "number", "exclusiveMinimum": 0, "description": "sample time [s]"}
    for p in cls.PARAMS:
        props[p.name] = _param_schema(p)
    required = ["type"] + [p.name for p in cls.PARAMS if p.required]
    if cls.TIME_DOMAIN == "discrete":
        required.append("sample_time")
    doc = (cls.__doc__ or "").strip().splitlines()
    return {"type": "object", "description": doc[0] if doc else type_name, "properties": props,
            "required": required, "additionalProperties": False}


def diagram_schema() -> dict:
    from ..plugins import load_plugins

    load_plugins()  # the bundled block types and those of installed plugins

    block_defs = {f"block_{t}": block_schema(t) for t in sorted(REGISTRY)}
    block_defs["block_diagram"] = {
        "type": "object", "description": "a sub-diagram flattened into this one",
        "properties": {"type": {"const": "diagram"}, "file": {"type": "string"},
                       "set": {"type": "object"}, "doc": {"type": "string"}},
        "required": ["type", "file"], "additionalProperties": False}
    any_block = {"allOf": [{"type": "object", "required": ["type"],
                            "properties": {"type": {"enum": sorted(REGISTRY) + ["diagram"]}}}] + [
        {"if": {"properties": {"type": {"const": t}}}, "then": {"$ref": f"#/$defs/block_{t}"}}
        for t in sorted(list(REGISTRY) + ["diagram"])]}
    connection = {"oneOf": [
        {"type": "string", "pattern": r"^\s*\S+\.\S+\s*->\s*\S+"},
        {"type": "object", "properties": {"from": _SIGNAL, "to": {"oneOf": [_SIGNAL, {"type": "array", "items": _SIGNAL}]}},
         "required": ["from", "to"], "additionalProperties": False}]}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://coordsim.invalid/schema/diagram.json",
        "title": "coordsim diagram",
        "type": "object",
        "properties": {
            "coordsim": {"type": "integer"},
            "name": {"type": "string"},
            "description": {"type": "string"},
            "parameters": {"type": "object", "propertyNames": {"pattern": r"^[A-Za-z_]\w*$"},
                           "description": "diagram parameters, referenced in block parameters as \"$name\""},
            "simulation": {"type": "object", "properties": {
                "duration": {"type": "number", "exclusiveMinimum": 0, "description": "simulated time [s]"},
                "dt": {"type": "number", "exclusiveMinimum": 0, "description": "base tick [s]"},
                "solver": {"enum": list(SOLVERS)},
                "max_step": {"type": "number", "exclusiveMinimum": 0, "description": "largest RK4 substep [s]"},
                "seed": {"type": "integer", "minimum": 0},
                "divergence_bound": {"type": "number", "exclusiveMinimum": 0},
                "jit": {"oneOf": [{"enum": ["auto", "on", "off"]}, {"type": "boolean"}]},
                "chunk": {"type": "integer", "minimum": 0}},
                "required": ["duration"], "additionalProperties": False},
            "blocks": {"type": "object", "minProperties": 1,
                       "propertyNames": {"pattern": r"^[A-Za-z_]\w*$"},
                       "additionalProperties": {"$ref": "#/$defs/any_block"}},
            "connections": {"type": "array", "items": connection},
            "inputs": {"type": "object", "additionalProperties": {"oneOf": [_SIGNAL, {"type": "array", "items": _SIGNAL}]}},
            "outputs": {"type": "object", "additionalProperties": _SIGNAL},
            "log": {"type": "array", "items": _SIGNAL},
            "metrics": {"type": "array", "items": {"type": "object", "properties": {
                "name": {"type": "string"}, "kind": {"enum": list(METRIC_KINDS)}, "signal": _SIGNAL,
                "reference": _SIGNAL, "unit": {"enum": ["s", "samples"]},
                "sample_time": {"type": "number", "exclusiveMinimum": 0}, "doc": {"type": "string"},
                "windows": {"type": "array", "items": {"type": "array", "items": _NUMBER, "minItems": 2, "maxItems": 2}}},
                "required": ["name", "signal"], "additionalProperties": False}},
            "analysis": {"type": "object"},
            "reproduce": {"type": "object"},
        },
        "required": ["blocks"],
        "additionalProperties": False,
        "$defs": {"any_block": any_block, **block_defs},
    }
