"""Safe YAML loading that remembers where every value came from.

:func:`load_marked` parses with a ``yaml.SafeLoader`` subclass (no arbitrary objects) and returns
plain dicts/lists/scalars; mappings are :class:`MarkedDict` and sequences :class:`MarkedList`,
which carry the :class:`~coordsim.engine.errors.SourceLocation` of themselves and of each key/item.

Before anything is built, one pass over the parser's events bounds what a file can make the
reader do (the limits are module constants, documented in the README):

- nesting: at most :data:`MAX_DEPTH` collections (mappings and sequences) inside one another;
  deeper is refused at the collection that exceeds it (flow brackets from the text itself,
  before parsing), so no Python recursion limit is reachable from a file;
- alias expansion: the aliases of a document (``*name``, merge keys ``<<: *name`` included) may
  stand for at most :data:`MAX_ALIAS_NODES` nodes in total, counted with nested aliases expanded
  ("billion laughs" files are refused at the alias that exceeds it, in time proportional to the
  file's length).
"""
from __future__ import annotations

import re
from pathlib import Path

import yaml

from ..errors import DiagramError, Problem, SourceLocation


MAX_DEPTH = 100  # collections nested inside one another
MAX_ALIAS_NODES = 100_000  # nodes that the aliases of one document expand to, in total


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

    def construct_int(loader, node):
        try:
            return base.construct_yaml_int(loader, node)
        except ValueError as exc:  # more digits than Python converts (sys.get_int_max_str_digits)
            raise DiagramError(Problem(_location(file, node), f"integer too long to read ({exc})")) from None

    _Loader.add_constructor("tag:yaml.org,2002:int", construct_int)
    # YAML 1.2 floats: 1e-3, 1E6 and 2.5e+3 are numbers (YAML 1.1 would read strings)
    _Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))
    _Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)
    _Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, construct_sequence)
    return _Loader


_CLoader = getattr(yaml, "CSafeLoader", None)


def _syntax_problem(name: str, exc: yaml.YAMLError) -> Problem:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    loc = SourceLocation(name, mark.line + 1, mark.column + 1) if mark else SourceLocation(name)
    if isinstance(exc, yaml.MarkedYAMLError):
        return Problem(loc, f"YAML syntax error: {exc.problem or exc}")
    return Problem(loc, f"YAML error: {exc}")


def _bound_events(name: str, text: str, loader_class) -> None:
    """Walk the parser's events of ``text`` (no nodes are built) and raise :class:`DiagramError`
    at the first collection nested deeper than :data:`MAX_DEPTH` or the first alias that takes
    the document's alias expansion beyond :data:`MAX_ALIAS_NODES` nodes. Syntax errors are left
    to the loader (raised as :class:`yaml.YAMLError`)."""
    loader = loader_class(text)
    try:
        sizes: dict = {}  # anchor -> nodes it stands for (aliases inside expanded)
        open_: list = []  # (anchor, node count when the collection started) of the open collections
        total = expanded = 0
        while loader.check_event():
            ev = loader.get_event()
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                total += 1
                open_.append((ev.anchor, total))
                if len(open_) > MAX_DEPTH:
                    raise DiagramError(Problem(_mark_loc(name, ev.start_mark), _DEPTH_MESSAGE))
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                anchor, start = open_.pop()
                if anchor is not None:
                    sizes[anchor] = total - start + 1
            elif isinstance(ev, yaml.ScalarEvent):
                total += 1
                if ev.anchor is not None:
                    sizes[ev.anchor] = 1
            elif isinstance(ev, yaml.AliasEvent):
                n = sizes.get(ev.anchor)
                if n is None:
                    continue  # an undefined alias (or one to a collection still open): the loader words it
                total += n
                expanded += n
                if expanded > MAX_ALIAS_NODES:
                    raise DiagramError(Problem(_mark_loc(name, ev.start_mark),
                                               f"alias '*{ev.anchor}' takes the document's alias expansion to "
                                               f"{expanded:,} nodes, more than the limit of {MAX_ALIAS_NODES:,} "
                                               f"(anchors and aliases that expand into one another?)"))
            elif isinstance(ev, yaml.DocumentEndEvent):
                sizes.clear()
                total = expanded = 0
    finally:
        loader.dispose()


_FLOW_TOKENS = re.compile(r"""[\[\]{}\n#'"]""")


def _flow_depth_check(name: str, text: str) -> None:
    """Refuse flow collections (``[...]``, ``{...}``) nested deeper than :data:`MAX_DEPTH` from
    the text alone, before any parser sees it: the YAML scanners take time quadratic in the
    flow depth (20,000 ``[`` take seconds). Brackets in quoted scalars and comments are skipped;
    a bracket in a plain or block scalar counts (a file would need more than
    :data:`MAX_DEPTH` of them open at once to be refused)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    depth, i, n = 0, 0, len(text)
    while True:
        m = _FLOW_TOKENS.search(text, i)
        if m is None:
            return
        c, i = m.group(), m.end()
        if c in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                line = text.count("\n", 0, m.start()) + 1
                col = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
                raise DiagramError(Problem(SourceLocation(name, line, col), _DEPTH_MESSAGE))
        elif c in "]}":
            depth = max(depth - 1, 0)
        elif c == "#":
            if m.start() == 0 or text[m.start() - 1] in " \t\n":
                j = text.find("\n", i)
                i = n if j < 0 else j
        elif c in "'\"":
            before = text[m.start() - 1] if m.start() else "\n"
            if before not in " \t\n[{,:-":
                continue  # an apostrophe inside a plain scalar
            while True:  # to the closing quote ('' and \" escape one)
                j = text.find(c, i)
                if j < 0:
                    return  # unterminated: the parser reports it
                if c == "'" and text.startswith("''", j):
                    i = j + 2
                elif c == '"' and _escaped(text, j):
                    i = j + 1
                else:
                    i = j + 1
                    break


def _escaped(text: str, j: int) -> bool:
    k = j
    while k > 0 and text[k - 1] == "\\":
        k -= 1
    return (j - k) % 2 == 1


_DEPTH_MESSAGE = f"more than {MAX_DEPTH} mappings and lists nested inside one another (the limit of a diagram file)"


def _mark_loc(name: str, mark) -> SourceLocation:
    return SourceLocation(name, mark.line + 1, mark.column + 1) if mark is not None else SourceLocation(name)


def _load(name: str, text: str):
    """The bounded, located load shared by :func:`load_marked` and :func:`load_value`."""
    _flow_depth_check(name, text)
    try:
        _bound_events(name, text, _CLoader or yaml.SafeLoader)
    except yaml.YAMLError:
        try:  # the pure-Python parser words syntax errors as always (and bounds what precedes them)
            _bound_events(name, text, yaml.SafeLoader)
        except yaml.YAMLError as exc:
            raise DiagramError(_syntax_problem(name, exc)) from None
    if _CLoader is not None:  # libyaml's parser: the same nodes and marks, 7x faster
        try:
            return yaml.load(text, Loader=_make_loader(name, _CLoader))  # noqa: S506 - SafeLoader subclass
        except yaml.YAMLError:
            pass  # the pure-Python parser below words the error as always
    try:
        return yaml.load(text, Loader=_make_loader(name))  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        raise DiagramError(_syntax_problem(name, exc)) from None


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
    return _load(name, text)


def load_value(text: str, name: str = "--set"):
    """One YAML value from a command-line string (same number rules and limits as diagram
    files); a syntax error or an exceeded limit raises :class:`DiagramError` located in ``name``."""
    return _load(name, text)
