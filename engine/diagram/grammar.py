"""The grammar of a diagram file: every section, its keys and the types of their values, declared
once. Two things are generated from it:

* the key checks of the reader (:func:`check_keys`): every unknown key of every section, with
  its file:line:col and the closest known key ("did you mean");
* the JSON Schema of the format (:func:`to_schema`, used by ``coordsim schema``).

Values are checked by the readers that interpret them (the diagram reader, the block
parameters of each block type, the section readers); the grammar names the keys and states
the types for the schema.

Sections beyond the core ones (``analysis:``, ``reproduce:``) are declared by the applications
that read them, with :func:`register_section`: a :class:`Section` carries the section's grammar
and the function that checks its content (``coordsim validate`` calls it). The bundled
applications are found through :data:`BUILTIN_SECTIONS` (module names, imported on first use,
so that this module imports no application); other packages may declare an entry point in the
``coordsim.sections`` group naming a :class:`Section`.
"""
from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Union

from ..errors import Problem, did_you_mean
from ..metrics import METRIC_KINDS, METRIC_PARAMS  # the metric kinds and their extra keys

# --------------------------------------------------------------------------- nodes


@dataclass(frozen=True)
class Value:
    """A leaf: any value its reader accepts; ``schema`` is its JSON Schema."""

    schema: dict = field(default_factory=dict)
    doc: str = ""


@dataclass(frozen=True)
class Key:
    """A known key of a :class:`Mapping`: the grammar of its value."""

    node: "Node"
    required: bool = False
    doc: str = ""


@dataclass(frozen=True)
class Mapping:
    """A mapping. ``keys`` are its known keys; a mapping of free names (block names, diagram
    parameters) gives the grammar of each value as ``values`` (and ``names``, a regular
    expression the names match, for the schema); ``open`` mappings accept any other key (their
    reader checks them). ``where`` names the mapping in messages ("simulation", "a metric"; empty:
    the name its parent gives it); ``item_where`` names a value of a free name ("block '{}'")."""

    keys: dict = field(default_factory=dict)
    where: str = ""
    values: "Node | None" = None
    names: str | None = None
    open: bool = False
    item_where: str = ""
    doc: str = ""


@dataclass(frozen=True)
class Items:
    """A list whose every item has the grammar ``item``."""

    item: "Node"
    doc: str = ""


@dataclass(frozen=True)
class Either:
    """One of several forms; keys are checked against the first form of the value's kind
    (a mapping against the first :class:`Mapping`, a list against the first :class:`Items`)."""

    options: tuple
    doc: str = ""


@dataclass(frozen=True)
class ByKey:
    """A mapping whose grammar depends on the value of one of its keys (a block on its
    ``type``): ``cases[value]``, else ``default``. :func:`to_schema` asks its ``refs`` for the
    schema of a node with a ``ref`` name (the blocks' schema, from the block registry)."""

    key: str
    cases: dict
    default: "Node"
    ref: str = ""
    doc: str = ""


Node = Union[Value, Mapping, Items, Either, ByKey]


# --------------------------------------------------------------------------- key checks


def check_keys(value: Any, node: Node, problems: list, where: str = "the diagram") -> None:
    """Append a located problem for every unknown key in ``value`` (a parsed, located YAML
    document or part of one) against ``node``; values of other types than the grammar expects
    are left to the readers, which say what was expected."""
    if isinstance(node, Mapping):
        if not isinstance(value, dict):
            return
        here = node.where or where
        for key, item in value.items():
            if key in node.keys:
                check_keys(item, node.keys[key].node, problems, f"{here} '{key}'")
            elif node.values is not None:
                check_keys(item, node.values, problems, node.item_where.format(key) if node.item_where else here)
            elif not node.open:
                allowed = list(node.keys)
                loc = value.loc_of(key) if hasattr(value, "loc_of") else getattr(value, "loc", None)
                problems.append(Problem(loc, f"unknown key '{key}' in {here}"
                                        + did_you_mean(key, allowed, f"; allowed: {', '.join(allowed)}")))
    elif isinstance(node, Items):
        if isinstance(value, list):
            for item in value:
                check_keys(item, node.item, problems, where)
    elif isinstance(node, Either):
        kinds = (Mapping, ByKey) if isinstance(value, dict) else (Items,) if isinstance(value, list) else ()
        for option in node.options:
            if kinds and isinstance(option, kinds):
                check_keys(value, option, problems, where)
                return
    elif isinstance(node, ByKey):
        if isinstance(value, dict):
            case = value.get(node.key)
            chosen = node.cases.get(case, node.default) if isinstance(case, str) else node.default
            check_keys(value, chosen, problems, where)


def known_keys(node: Node) -> tuple:
    """The known keys of a mapping grammar (for messages and the override checks)."""
    return tuple(node.keys) if isinstance(node, Mapping) else ()


# --------------------------------------------------------------------------- JSON Schema


def to_schema(node: Node, refs: dict | None = None) -> dict:
    """The JSON Schema (draft 2020-12) fragment of ``node``; ``refs`` maps the ``ref`` name of a
    :class:`ByKey` node to a function giving its schema (the blocks' schema comes from the block
    registry, which this module does not import)."""
    refs = refs or {}
    if isinstance(node, Value):
        out = dict(node.schema)
    elif isinstance(node, Mapping):
        out = {"type": "object"}
        if node.keys:
            out["properties"] = {}
            for k, v in node.keys.items():
                sub = to_schema(v.node, refs)
                out["properties"][k] = {**sub, "description": v.doc} if v.doc else sub
            required = [k for k, v in node.keys.items() if v.required]
            if required:
                out["required"] = required
        if node.names:
            out["propertyNames"] = {"pattern": node.names}
        if node.values is not None:
            out["additionalProperties"] = to_schema(node.values, refs)
        elif not node.open:
            out["additionalProperties"] = False
    elif isinstance(node, Items):
        out = {"type": "array", "items": to_schema(node.item, refs)}
    elif isinstance(node, Either):
        out = {"anyOf": [to_schema(o, refs) for o in node.options]}
    elif isinstance(node, ByKey):
        if node.ref in refs:
            out = refs[node.ref]()
        else:
            out = {"type": "object", "allOf": [
                {"if": {"properties": {node.key: {"const": v}}, "required": [node.key]},
                 "then": to_schema(n, refs)} for v, n in node.cases.items()]}
    else:  # pragma: no cover - a node type without a schema rule is a bug here
        raise TypeError(f"no schema for grammar node {node!r}")
    if node.doc and "description" not in out:
        out["description"] = node.doc
    return out


# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class Section:
    """A top-level section that an application reads (``analysis:``, ``reproduce:``).

    ``grammar`` declares its keys (checked whenever a diagram is read, and in the schema);
    ``check(path)`` checks its content in full for the diagram file at ``path`` and raises
    :class:`~coordsim.engine.errors.DiagramError` listing every problem (``coordsim validate``
    calls it; it may load and build the diagram). ``parts(path)``, when given, is the same
    check as independent tasks: ``(tasks, combine)`` with ``combine([task() for task in
    tasks])`` equal to ``check(path)``; validate then shares the tasks of every section among
    worker processes."""

    name: str
    grammar: Node
    check: Callable[[Any], Any] | None = None
    doc: str = ""
    parts: Callable[[Any], tuple[list, Callable[[list], Any]]] | None = None


# section name -> module that registers it when imported (the bundled applications)
BUILTIN_SECTIONS = {"analysis": "coordsim.engine.report.report",
                    "reproduce": "coordsim.engine.reproduce.reproduce"}
ENTRY_POINT_GROUP = "coordsim.sections"
_SECTIONS: dict[str, Section] = {}
_discovered = False


def register_section(section: Section) -> Section:
    """Declare a top-level section (called by the module that reads it, at import)."""
    _SECTIONS[section.name] = section
    return section


def sections() -> dict[str, Section]:
    """Every declared section: the bundled applications' and those of ``coordsim.sections``
    entry points (imported once per process)."""
    global _discovered
    if not _discovered:
        _discovered = True
        for name, module in BUILTIN_SECTIONS.items():
            if name not in _SECTIONS:
                importlib.import_module(module)
        try:
            from importlib.metadata import entry_points

            eps = list(entry_points(group=ENTRY_POINT_GROUP))
        except Exception:  # noqa: BLE001 - no metadata (a checkout run as `python cli.py`)
            eps = []
        for ep in eps:
            try:
                obj = ep.load()
                if isinstance(obj, Section):
                    register_section(obj)
            except Exception as exc:  # noqa: BLE001 - a broken plugin must not stop every run
                warnings.warn(f"coordsim section plugin '{ep.name}' ({ep.value}) failed to load: "
                              f"{type(exc).__name__}: {exc}", RuntimeWarning, stacklevel=2)
    return dict(_SECTIONS)


# --------------------------------------------------------------------------- the diagram

NAME = r"^[A-Za-z_]\w*$"
SIGNAL = Value({"type": "string", "pattern": r"^\s*[A-Za-z_][\w/]*\.[A-Za-z_]\w*\s*(\[\s*\d+\s*\])?\s*$"},
               "a signal 'block.port' or 'block.port[i]' (0-based element)")
NUMBER = {"type": "number"}
POSITIVE = {"type": "number", "exclusiveMinimum": 0}

SOLVERS = ("rk4", "cvodes", "idas")

SIMULATION = Mapping({
    "duration": Key(Value(POSITIVE), required=True, doc="simulated time [s]"),
    "dt": Key(Value(POSITIVE), doc="base tick [s] (default: the gcd of the sample times)"),
    "solver": Key(Value({"enum": list(SOLVERS)}), doc="integration of continuous states"),
    "max_step": Key(Value(POSITIVE), doc="largest RK4 substep [s]"),
    "seed": Key(Value({"type": "integer", "minimum": 0}), doc="noise seed"),
    "divergence_bound": Key(Value(POSITIVE), doc="a logged value beyond this stops the run"),
    "jit": Key(Value({"oneOf": [{"enum": ["auto", "on", "off"]}, {"type": "boolean"}]}),
               doc="compile the step function to C"),
    "chunk": Key(Value({"type": "integer", "minimum": 0}), doc="ticks per compiled call; 0: automatic"),
}, where="simulation", doc="how the diagram is simulated")

SUBDIAGRAM = Mapping({
    "type": Key(Value({"const": "diagram"}), required=True),
    "file": Key(Value({"type": "string"}), required=True, doc="the sub-diagram's file, relative to this one"),
    "set": Key(Value({"type": "object"}), doc="overrides of the sub-diagram: inner_block.param: value"),
    "doc": Key(Value({"type": "string"})),
}, doc="a sub-diagram flattened into this one")

# keys every (non-sub-diagram) block may have besides its type's parameters
BLOCK_RESERVED = ("type", "sample_time", "doc")


BLOCK = ByKey("type", {"diagram": SUBDIAGRAM}, Mapping(open=True), ref="block",
              doc="a block: its type, its sample_time when discrete, and its type's parameters")

CONNECTION = Either((
    Value({"type": "string", "pattern": r"^\s*\S+\.\S+\s*->\s*\S+"}, "'src.port -> dst.port[, dst2.port]'"),
    Mapping({"from": Key(SIGNAL, required=True), "to": Key(Either((SIGNAL, Items(SIGNAL))), required=True)},
            where="a connection"),
))

METRIC = Mapping({
    "name": Key(Value({"type": "string"}), required=True),
    "kind": Key(Value({"enum": list(METRIC_KINDS)}), doc="default rmse"),
    "signal": Key(SIGNAL, required=True),
    "reference": Key(SIGNAL, doc="the metric is of signal - reference"),
    "windows": Key(Value({"type": "array", "items": {"type": "array", "items": NUMBER, "minItems": 2,
                                                     "maxItems": 2}}), doc="[start, stop) pairs in 'unit'"),
    "unit": Key(Value({"enum": ["s", "samples"]}), doc="unit of the windows (default s)"),
    "sample_time": Key(Value(POSITIVE), doc="evaluate the metric every sample_time [s]"),
    **{k: Key(Value(p.schema), doc=p.doc) for k, p in METRIC_PARAMS.items()},
    "doc": Key(Value({"type": "string"})),
}, where="a metric")

MARKER = Mapping({"flattened": Key(Value({"type": "boolean"}),
                                   doc="a resolved file: block names keep their 'sub/' prefixes")},
                 where="the 'coordsim' marker", doc="written by the tool in diagram.resolved.yaml")

CORE = {
    "coordsim": Key(MARKER),
    "name": Key(Value({"type": "string"})),
    "description": Key(Value({"type": "string"})),
    "parameters": Key(Mapping(values=Value(), names=NAME, where="parameters",
                              doc='diagram parameters, used in block parameters as "$name"')),
    "simulation": Key(SIMULATION),
    "blocks": Key(Mapping(values=BLOCK, names=r"^[A-Za-z_]\w*(/[A-Za-z_]\w*)*$", where="blocks", item_where="sub-diagram block '{}'"),
                  required=True,
                  doc="block name -> {type: ..., parameters}"),
    "connections": Key(Items(CONNECTION)),
    "inputs": Key(Mapping(values=Either((SIGNAL, Items(SIGNAL))), where="inputs",
                          doc="a sub-diagram's exposed inputs: name -> inner input port(s)")),
    "outputs": Key(Mapping(values=SIGNAL, where="outputs",
                           doc="a sub-diagram's exposed outputs: name -> inner output port")),
    "log": Key(Items(SIGNAL), doc="logged signals (default: every output port)"),
    "metrics": Key(Items(METRIC)),
}


def diagram_grammar() -> Mapping:
    """The grammar of a whole diagram file: the core sections and every registered one."""
    keys = dict(CORE)
    for name, sec in sections().items():
        keys[name] = Key(sec.grammar, doc=sec.doc)
    return Mapping(keys, where="the diagram", doc="a coordsim block diagram")
