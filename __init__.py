"""coordsim: declarative block-diagram co-simulation for the hierarchical coordination of systems.

The public API (names load on first use, so ``import coordsim`` stays instant)::

    import coordsim
    d = coordsim.load("diagrams/ch7_thermal_pi.yaml", {"pi.kp": 1.5})   # a frozen Diagram
    problems = coordsim.validate("diagrams/ch7_thermal_pi.yaml")         # [] when valid
    res = coordsim.simulate(d)                  # Results: res["boiler.y"], res.metrics
    res.to_pandas(); res.plot()
    sim = coordsim.compile(d); res = sim.run(seed=3)                     # compile once, run often

Blocks are :class:`Block` subclasses with :class:`Param` and :class:`Port` declarations, made
available to diagrams by :func:`register` (or, from another package, by an entry point in the
``coordsim.blocks`` group naming the module that registers them). Errors:
:class:`DiagramError` (invalid diagram, with located :class:`Problem` entries),
:class:`ParameterError`, :class:`SimulationError`, :class:`DivergenceError`, all
:class:`CoordsimError`.
"""
from __future__ import annotations

__version__ = "0.1.0"

# public name -> (module under coordsim, attribute)
_API = {
    "load": ("engine.validate", "load"),
    "Diagram": ("engine.diagram.reader", "Diagram"),
    "validate": ("engine.validate", "validate"),
    "simulate": ("engine.simulate", "simulate"),
    "compile": ("engine.simulate", "compile_diagram"),
    "CompiledSystem": ("engine.simulate", "CompiledSystem"),
    "Results": ("engine.results", "Results"),
    "Block": ("engine.block", "Block"),
    "Param": ("engine.block", "Param"),
    "Port": ("engine.block", "Port"),
    "Context": ("engine.block", "Context"),
    "register": ("engine.block", "register"),
    "block_types": ("engine.plugins", "block_types"),
    "CoordsimError": ("engine.errors", "CoordsimError"),
    "DiagramError": ("engine.errors", "DiagramError"),
    "ParameterError": ("engine.errors", "ParameterError"),
    "SimulationError": ("engine.errors", "SimulationError"),
    "DivergenceError": ("engine.errors", "DivergenceError"),
    "Problem": ("engine.errors", "Problem"),
    "SourceLocation": ("engine.errors", "SourceLocation"),
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    try:
        module, attr = _API[name]
    except KeyError:
        raise AttributeError(f"module 'coordsim' has no attribute {name!r}") from None
    import importlib

    value = getattr(importlib.import_module(f"{__name__}.{module}"), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
