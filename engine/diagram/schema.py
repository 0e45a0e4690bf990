"""JSON Schema (draft 2020-12) of the diagram format, generated from the diagram grammar and the block
registry."""
from __future__ import annotations

from ..block import REGISTRY, Param
from . import grammar
from .grammar import diagram_grammar, to_schema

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


def any_block_schema() -> dict:
    """A block of any registered type (or a sub-diagram): ``{$ref}`` to its type's schema."""
    types = sorted(REGISTRY) + ["diagram"]
    return {"allOf": [{"type": "object", "required": ["type"], "properties": {"type": {"enum": types}}}] + [
        {"if": {"properties": {"type": {"const": t}}}, "then": {"$ref": f"#/$defs/block_{t}"}} for t in types]}


def diagram_schema() -> dict:
    """The JSON Schema of a diagram file, generated from the diagram grammar
    (:mod:`.grammar`: every section, with those the applications register) and the block
    registry (the parameters of every block type)."""
    from ..plugins import load_plugins

    load_plugins()  # the bundled block types and those of installed plugins

    block_defs = {f"block_{t}": block_schema(t) for t in sorted(REGISTRY)}
    block_defs["block_diagram"] = to_schema(grammar.SUBDIAGRAM)
    block_defs["any_block"] = any_block_schema()
    body = to_schema(diagram_grammar(), refs={"block": lambda: {"$ref": "#/$defs/any_block"}})
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://coordsim.invalid/schema/diagram.json",
        "title": "coordsim diagram",
        **body,
        "$defs": block_defs,
    }
