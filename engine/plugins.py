"""Block types: the bundled ones and those other packages contribute through entry points.

A package adds block types by declaring, in its ``pyproject.toml``::

    [project.entry-points."coordsim.blocks"]
    mypkg = "mypkg.coordsim_blocks"

where ``mypkg.coordsim_blocks`` defines :class:`~coordsim.engine.block.Block` subclasses
decorated with :func:`~coordsim.engine.block.register`. An entry point may also name a
callable (``"mypkg.blocks:register_all"``), which is called once with no argument.
"""
from __future__ import annotations

import warnings

from .block import REGISTRY

ENTRY_POINT_GROUP = "coordsim.blocks"
_loaded = False


def load_plugins() -> list[str]:
    """Import the bundled block modules and every ``coordsim.blocks`` entry point (once per
    process); return the names of the entry points loaded. A plugin that fails to import is
    reported by a warning naming it and the error; its block types stay unknown, so a diagram
    using them gets the usual located 'unknown block type' error."""
    global _loaded
    from .. import blocks  # noqa: F401  (registers the bundled block types)

    if _loaded:
        return []
    _loaded = True
    from importlib.metadata import entry_points

    loaded = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
            if callable(obj) and not isinstance(obj, type):
                obj()
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not stop every run
            warnings.warn(f"coordsim block plugin '{ep.name}' ({ep.value}) failed to load: "
                          f"{type(exc).__name__}: {exc}", RuntimeWarning, stacklevel=2)
            continue
        loaded.append(ep.name)
    return loaded


def block_types() -> dict:
    """Every registered block type (bundled and plugins): type name -> Block class."""
    load_plugins()
    return dict(REGISTRY)
