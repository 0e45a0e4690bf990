"""Safe YAML loading that remembers where every value came from.

:func:`load_marked` parses with a ``yaml.SafeLoader`` subclass (no arbitrary objects) and returns
plain dicts/lists/scalars; mappings are :class:`MarkedDict` and sequences :class:`MarkedList`,
which carry the :class:`~coordsim.engine.errors.SourceLocation` of themselves and of each key/item.
"""
from __future__ import annotations

import re
from pathlib import Path

import yaml

from ..errors import DiagramError, Problem, SourceLocation


class MarkedDict(dict):
    """A dict with ``loc`` (where the mapping starts) and ``key_locs`` / ``value_locs``."""

    loc: SourceLocation
    key_locs: dict
    value_locs: dict

    def loc_of(self, key) -> SourceLocation:
        return self.key_locs.get(key, self.loc)

    def value_loc(self, key) -> SourceLocation:
        return self.value_locs.get(key, self.loc_of(key))


class MarkedList(list):
    """A list with ``loc`` and ``item_locs``."""

    loc: SourceLocation
    item_locs: list


def _location(file: str, node: yaml.Node) -> SourceLocation:
    return SourceLocation(file, node.start_mark.line + 1, node.start_mark.column + 1)


_FLOAT_12 = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
    |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?)$""", re.X)


def _make_loader(file: str, base=yaml.SafeLoader):
    class _Loader(base):
        pass

    def construct_mapping(loader, node, deep=False):
        explicit = sum(1 for k, _ in node.value if k.tag != "tag:yaml.org,2002:merge")
        loader.flatten_mapping(node)  # merge keys (<<: *anchor) come first, explicit keys override them
        merged = len(node.value) - explicit
        out = MarkedDict()
        out.loc = _location(file, node)
        out.key_locs, out.value_locs = {}, {}
        from_merge = set()
        for i, (key_node, value_node) in enumerate(node.value):
            key = loader.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise DiagramError(Problem(_location(file, key_node), "mapping keys must be scalars")) from None
            if i < merged:
                from_merge.add(key)
            elif key in from_merge:
                from_merge.discard(key)
                del out[key]
            if key in out:
                raise DiagramError(Problem(_location(file, key_node), f"duplicate key '{key}'"))
            out[key] = loader.construct_object(value_node, deep=True)
            out.key_locs[key] = _location(file, key_node)
            out.value_locs[key] = _location(file, value_node)
        return out

    def construct_sequence(loader, node, deep=False):
        out = MarkedList(loader.construct_object(child, deep=True) for child in node.value)
        out.loc = _location(file, node)
        out.item_locs = [_location(file, child) for child in node.value]
        return out

    # YAML 1.2 floats: 1e-3, 1E6 and 2.5e+3 are numbers (YAML 1.1 would read strings)
    _Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))
    _Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)
    _Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, construct_sequence)
    return _Loader


_CLoader = getattr(yaml, "CSafeLoader", None)


def load_marked(path: str | Path, text: str | None = None):
    """Parse the YAML file at ``path`` (or ``text``, reported as ``path``) keeping locations.

    Raises :class:`DiagramError` with the line and column of a syntax error or a missing file.
    """
    name = str(path)
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise DiagramError(Problem(SourceLocation(name), "file not found")) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise DiagramError(Problem(SourceLocation(name), f"cannot read file: {exc}")) from None
    if _CLoader is not None:  # libyaml's parser: the same nodes and marks, 7x faster
        try:
            return yaml.load(text, Loader=_make_loader(name, _CLoader))  # noqa: S506 - SafeLoader subclass
        except yaml.YAMLError:
            pass  # the pure-Python parser below words the error as always
    try:
        return yaml.load(text, Loader=_make_loader(name))  # noqa: S506 - SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        loc = SourceLocation(name, mark.line + 1, mark.column + 1) if mark else SourceLocation(name)
        raise DiagramError(Problem(loc, f"YAML syntax error: {exc.problem or exc}")) from None
    except yaml.YAMLError as exc:
        raise DiagramError(Problem(SourceLocation(name), f"YAML error: {exc}")) from None


def load_value(text: str, name: str = "--set"):
    """One YAML value from a command-line string (same number rules as diagram files)."""
    return yaml.load(text, Loader=_make_loader(name))  # noqa: S506 - SafeLoader subclass
