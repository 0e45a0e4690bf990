"""The block contract: what a block declares and how the engine calls it.

A block is *constant*: it holds its validated parameters and answers questions about its
ports and equations. All state (continuous ``x``, discrete ``z``) lives in the simulation,
which hands it to the block through a :class:`Context`.

Two kinds of blocks share this contract:

* symbolic blocks (the default, ``SYMBOLIC = True``) write their equations with CasADi
  operations on the ``SX`` values in the context; the engine fuses them into one compiled
  step function per base tick;
* plain-Python blocks (``SYMBOLIC = False``) receive ``numpy`` arrays and return arrays;
  a diagram that contains one runs on the slower interpreted path.

Equations of a block (all vectors are column vectors, ``u[name]`` has the port's size):

* ``outputs(ctx) -> {port: y}``           y = g(t, x, z, u, w)
* ``derivatives(ctx) -> xdot``             continuous state, size ``n_cstate``
* ``update(ctx) -> z_next``                discrete state at the block's sample hits, size ``n_dstate``

Timing: a block with ``sample_time = Ts`` is *discrete*: at t = k*Ts (k = 0, 1, ...) the engine
evaluates ``outputs`` with the inputs at that instant, holds them until the next hit (exact
zero-order hold), then applies ``update``. A block without a sample time is *continuous*: its
outputs are evaluated whenever needed (at every tick and inside every integration stage).
``TIME_DOMAIN`` says which a block type accepts: ``"continuous"``, ``"discrete"`` or ``"any"``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

import numpy as np

from .errors import ParameterError

REQUIRED = object()  # sentinel: the parameter has no default

# Caps of the integers that give sizes (``Param(maximum=...)``): ten times and more the largest
# value of any diagram of the project, low enough that ``validate`` of a block with one of them
# at its cap takes seconds, not minutes (a symbolic tick grows with them, often as a square or
# as the product of loops nested in one another). The product of several is bounded by the
# build's port and state limits.
MAX_SIZE = 10_000
"""A port size or a number of channels (the build's port-size limit)."""
MAX_NETWORK = 200
"""Taps, nodes and node sizes of a neural network; prediction horizons in samples."""
MAX_ORDER = 100
"""The order of a polynomial (a regressor of na + nb + nc + 1 terms, its covariance squared)."""
MAX_DELAY_SAMPLES = 100_000
"""A delay in samples held as discrete state (one state per sample and channel)."""
MAX_LINEAR_ORDER = 1_000
"""The order of a linear model held as dense matrices (n x n): a state space's states, inputs
and outputs, the degree of a transfer function's or an ARMAX model's polynomials (``max_length``
of their matrices and coefficient vectors: order 10,000 took gigabytes and aborted validate)."""
MAX_ITERATIONS = 1_000
"""Iterations or bound expansions of a search unrolled into the tick (also bounded by the
search's own iteration bound)."""
MAX_UNROLL = 20
"""Rounds, RK4 substeps and horizons unrolled inside every iteration of a search or rollout
(their cost multiplies that of the loop around them)."""


@dataclass(frozen=True)
class Port:
    """A block port: name, size (a column vector of ``size`` elements) and unit.

    ``default`` (inputs only): ``size`` numbers an unwired input takes (e.g. an FMU input's
    start value); an input without one must be connected."""

    name: str
    size: int = 1
    unit: str = ""
    doc: str = ""
    default: tuple | None = None


@dataclass(frozen=True)
class Param:
    """A block parameter declaration.

    ``kind`` is one of ``float``, ``int``, ``bool``, ``str``, ``path`` (a file name; the loader
    resolves a relative one against the diagram file's folder), ``vector`` (1-D float array),
    ``matrix`` (2-D float array), ``any`` (a YAML value passed through), ``expr`` (a string
    or list of strings holding arithmetic expressions). ``shape`` optionally fixes the
    shape of vectors/matrices (``None`` entries are free). ``choices`` restricts ``str``.
    ``tunable`` promises that the block reads the value from ``self.p`` in its equations only
    (not in ``setup``), so batched runs may replace it by a symbol without recompiling.
    ``minimum`` / ``maximum`` bound an ``int`` or ``float`` (both ends included); on an ``any``
    value, ``maximum`` bounds every number in it (the sizes in a list or mapping); ``max_length``
    bounds the length of a ``vector`` and each dimension of a ``matrix``. Every integer
    that gives a size -- a port size, a count of taps or nodes, an order, a delay or a horizon in
    samples, an iteration count unrolled into the tick -- declares a ``maximum``, one of the caps
    below, so a huge value is refused where it is written before anything is built from it
    (``tests/blocks/test_size_caps.py`` holds every block type to that).
    """

    name: str
    kind: str = "float"
    default: Any = REQUIRED
    doc: str = ""
    unit: str = ""
    shape: tuple | None = None
    choices: tuple | None = None
    minimum: float | None = None
    maximum: float | None = None
    max_length: int | None = None  # vector / matrix: at most this many elements along each dimension
    tunable: bool = False  # the block reads it only in its equations: batched runs may make it a symbol
    allow_inf: bool = False  # an infinity is a meaningful value here ("no limit"); NaN never is

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def default_value(self) -> Any:
        """The default, coerced like a given value (``None`` stays ``None``: "not given")."""
        if self.default is None or self.required:
            return self.default
        return self.coerce(self.default)

    def coerce(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's kind, or raise :class:`ParameterError`."""
        kind = self.kind
        try:
            if kind == "float":
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise TypeError
                out = float(value)
            elif kind == "int":
                if isinstance(value, bool) or not isinstance(value, int):
                    if isinstance(value, float) and value.is_integer():
                        value = int(value)
                    else:
                        raise TypeError
                out = int(value)
            elif kind == "bool":
                if not isinstance(value, bool):
                    raise TypeError
                out = value
            elif kind in ("str", "path"):
                if not isinstance(value, str):
                    raise TypeError
                out = value
            elif kind == "vector":
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    value = [value]
                out = _float_array(value, ndim=1)
            elif kind == "matrix":
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    value = [[value]]
                elif isinstance(value, list) and value and not isinstance(value[0], list):
                    value = [value]
                out = _float_array(value, ndim=2)
            elif kind == "expr":
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    value = str(value)
                if isinstance(value, str):
                    out = value
                elif isinstance(value, list) and all(isinstance(v, (str, int, float)) for v in value):
                    out = tuple(str(v) for v in value)
                else:
                    raise TypeError
            elif kind == "any":
                out = value
            else:  # pragma: no cover - a programming error in a block declaration
                raise AssertionError(f"unknown parameter kind {kind!r}")
        except (TypeError, ValueError):
            raise ParameterError(
                f"parameter '{self.name}' expects {self.describe()}, got {_show(value)}", self.name
            ) from None
        if kind in ("float", "vector", "matrix"):
            self._check_finite(out, value)
        if self.shape is not None and isinstance(out, np.ndarray):
            if len(self.shape) != out.ndim or any(
                s is not None and s != n for s, n in zip(self.shape, out.shape)
            ):
                want = "x".join("n" if s is None else str(s) for s in self.shape)
                got = "x".join(str(n) for n in out.shape)
                raise ParameterError(
                    f"parameter '{self.name}' expects shape {want}, got {got}", self.name
                )
        if self.max_length is not None and isinstance(out, np.ndarray) and max(out.shape, default=0) > self.max_length:
            where = " along each dimension" if out.ndim > 1 else ""
            raise ParameterError(
                f"parameter '{self.name}' may have at most {self.max_length} elements{where}, got "
                f"{'x'.join(str(n) for n in out.shape)}", self.name
            )
        if self.choices is not None and out not in self.choices:
            raise ParameterError(
                f"parameter '{self.name}' expects one of {', '.join(map(str, self.choices))}; got {out!r}",
                self.name,
            )
        if self.minimum is not None and kind in ("float", "int") and out < self.minimum:
            raise ParameterError(
                f"parameter '{self.name}' must be >= {self.minimum}, got {out}", self.name
            )
        if self.maximum is not None and kind in ("float", "int") and out > self.maximum:
            raise ParameterError(
                f"parameter '{self.name}' must be <= {self.maximum:g}, got {_show(out)}", self.name
            )
        if self.maximum is not None and kind == "any":  # sizes inside a list or mapping (a mux's sizes)
            big = _first_above(out, self.maximum)
            if big is not None:
                raise ParameterError(
                    f"parameter '{self.name}': every size must be <= {self.maximum:g}, got {_show(big)}", self.name
                )
        return out

    def _check_finite(self, out, given) -> None:
        """NaN is never a parameter value; an infinity only where the declaration allows it
        (``allow_inf``, or an infinite default: "no limit"), so a stray ``.inf`` or ``.nan`` in a
        file is refused where it is."""
        values = np.asarray(out, dtype=float)
        if np.isnan(values).any():
            raise ParameterError(f"parameter '{self.name}' expects {self.describe()}, got NaN", self.name)
        if np.isinf(values).any() and not (self.allow_inf or self._infinite_default()):
            raise ParameterError(f"parameter '{self.name}' expects finite numbers, got {_show(given)}", self.name)

    def _infinite_default(self) -> bool:
        if self.required or self.default is None or isinstance(self.default, (str, bool)):
            return False
        try:
            return bool(np.isinf(np.asarray(self.default, dtype=float)).any())
        except (TypeError, ValueError):
            return False

    def describe(self) -> str:
        return {
            "float": "a number",
            "int": "an integer",
            "bool": "true or false",
            "str": "a string",
            "path": "a file path",
            "vector": "a list of numbers",
            "matrix": "a list of rows of numbers",
            "expr": "an expression string or a list of them",
            "any": "a value",
        }[self.kind]


def _float_array(value: Any, ndim: int) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise TypeError
    arr = np.array(value, dtype=float)
    if arr.ndim != ndim or arr.dtype == object:
        raise TypeError
    return arr


def _first_above(value: Any, maximum: float):
    """The first number (not a bool) in ``value`` -- a number, or lists and mappings of them, at
    any depth (their values, not their keys) -- that exceeds ``maximum``; None if there is none."""
    todo = [value]
    while todo:
        v = todo.pop()
        if isinstance(v, bool):
            continue
        if isinstance(v, (int, float)):
            if v > maximum:
                return v
        elif isinstance(v, Mapping):
            todo.extend(v.values())
        elif isinstance(v, (list, tuple)):
            todo.extend(v)
    return None


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."


@dataclass
class Context:
    """What a block sees when the engine evaluates it.

    ``t``: time in s (scalar); ``k``: index of the base tick (scalar, float-valued);
    ``x``: continuous state (``n_cstate`` column); ``z``: discrete state (``n_dstate`` column);
    ``u``: input port name -> column of the port's size; ``w``: standard-normal draws for
    this tick (``n_noise`` column); ``dt``: the block's sample time (None if continuous).
    Symbolic blocks receive CasADi ``SX``; Python blocks receive 1-D numpy float arrays
    (and return 1-D arrays). The engine calls a Python block's ``outputs`` then ``update``
    exactly once per sample hit, in that order.
    """

    t: Any
    k: Any
    x: Any
    z: Any
    u: Mapping[str, Any]
    w: Any
    dt: float | None


class Block:
    """Base class of every block type. Subclasses declare, the engine computes.

    Subclass contract: set ``TYPE`` (the YAML name), ``PARAMS``, ``TIME_DOMAIN`` and a
    docstring stating ports, equations (with the seed's equation numbers), units and sample
    time; override :meth:`setup` to derive sizes from parameters (raise
    :class:`ParameterError` for bad values), and the equation methods that apply.
    """

    TYPE: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[Param, ...]] = ()
    TIME_DOMAIN: ClassVar[str] = "any"  # "continuous" | "discrete" | "any"
    SYMBOLIC: ClassVar[bool] = True

    # -- capabilities: what the engine may assume of a block type (defaults: none) ------
    HOLDS_RUN_STATE: ClassVar[bool] = False
    """The block holds run state outside the engine (a loaded FMU instance): one run at a
    time, never batched, never compiled into an exported FMU."""
    OUTPUTS_REEVALUABLE: ClassVar[bool] = False
    """A plain-Python block whose ``outputs`` may be called again at the same instant with only
    the inputs known so far (it only sets inputs and reads outputs); the tick evaluates it early."""
    NUMERIC_METHODS: ClassVar[bool] = False
    """A symbolic block whose ``outputs``/``update`` take numbers on the interpreted path (an
    FMU block with a compiled runner); may be set per instance in ``setup``."""
    LOOP_BREAK: ClassVar[bool] = False
    """A computing-delay element (input ``u``, output ``y``, a sample time): loop analysis breaks
    a feedback loop at its output, and refuses one that runs through it (its switching hold has no
    Jacobian)."""
    UNIT_PRESERVING: ClassVar[bool] = False
    """The output ``y`` is a delayed, limited, summed or re-arranged copy of the inputs, in their
    unit: results carry a unit through it when ``y`` declares none."""
    CONSTANT_OUTPUT: ClassVar[bool] = False
    """A source whose outputs change at no time of a run (results draw it as steps)."""
    IS_DIAGRAM: ClassVar[bool] = False
    """The block stands for a whole (sub-)diagram (an FMU export names its kind ``diagram``)."""
    GRID_ONLY: ClassVar[bool] = False
    """An exported FMU of the block refuses communication points off t0 + k*Ts; may be set per
    instance."""
    description: str = ""
    """A one-line description for an exported FMU ("" : the class docstring's first line)."""
    stop_time: float | None = None
    """The default experiment's stop time in s of an exported FMU of the block (None: none)."""
    fmu_parameters: tuple = ()
    """Parameters an exported FMU of the block carries: ``(name, ..., shape, start values)`` specs."""
    native_reason: str | None = None
    """Why a block that could run compiled runs interpreted instead (None: no such reason)."""

    def __init__(self, name: str, params: Mapping[str, Any], sample_time: float | None = None):
        self.name = name
        self.sample_time = sample_time
        self.p = dict(params)
        # Sizes a subclass sets in setup(); instance attributes, never class-level mutables.
        self.n_cstate = 0
        self.n_dstate = 0
        self.n_noise = 0
        self.setup()

    # -- declaration -------------------------------------------------------------
    @classmethod
    def from_params(cls, name: str, raw: Mapping[str, Any], sample_time: float | None = None) -> "Block":
        """Validate ``raw`` against ``PARAMS`` (defaults filled) and build the block."""
        params = {}
        for spec in cls.PARAMS:
            if spec.name in raw:
                params[spec.name] = spec.coerce(raw[spec.name])
            elif spec.required:
                raise ParameterError(f"missing required parameter '{spec.name}'", spec.name)
            else:
                params[spec.name] = spec.default_value()
        unknown = set(raw) - {s.name for s in cls.PARAMS}
        if unknown:
            raise ParameterError(f"unknown parameter '{sorted(unknown)[0]}'", sorted(unknown)[0])
        return cls(name, params, sample_time)

    def setup(self) -> None:
        """Derive port sizes and state sizes from ``self.p``."""

    def input_ports(self) -> tuple[Port, ...]:
        return ()

    def output_ports(self) -> tuple[Port, ...]:
        return ()

    def feedthrough(self) -> set[tuple[str, str]] | None:
        """Pairs (input, output) where the output depends on the input at the same instant.

        ``None`` (the default for symbolic blocks) lets the engine derive the pairs exactly
        from the symbolic output expressions. Python blocks must declare them (default: all).
        """
        if self.SYMBOLIC:
            return None
        return {(i.name, o.name) for i in self.input_ports() for o in self.output_ports()}

    def initial_cstate(self) -> np.ndarray:
        return np.zeros(self.n_cstate)

    def initial_dstate(self) -> np.ndarray:
        return np.zeros(self.n_dstate)

    def state_names(self) -> list[str]:
        """Names of the continuous then discrete state elements (for messages and logs)."""
        return [f"x[{i}]" for i in range(self.n_cstate)] + [f"z[{i}]" for i in range(self.n_dstate)]

    # -- equations ---------------------------------------------------------------
    def outputs(self, ctx: Context) -> dict[str, Any]:
        return {}

    def derivatives(self, ctx: Context) -> Any:
        raise NotImplementedError(f"{type(self).__name__} declares continuous state but no derivatives")

    def update(self, ctx: Context) -> Any:
        raise NotImplementedError(f"{type(self).__name__} declares discrete state but no update")

    def needs_split(self) -> bool:
        """True if the block's held output must be split from its input within a tick (a
        computing delay whose delay is not a whole number of base ticks); default False."""
        return False

    def native_outcome(self) -> tuple | None:
        """After a compiled run (or chunk): None, or ``(t_k, exception)`` when the block's compiled
        part ended (a :class:`RunEnded`) or failed the run at ``t_k`` s; default None."""
        return None

    # -- introspection for reports (None: the block has none) ---------------------------
    def search_iterations(self) -> dict | None:
        """The iterative root searches the block runs per sample, for worst-case iteration
        counts: ``{"searches": ((label, a0, b0, c0, note), ...), "K", "delta", "unrolled_per_search",
        "per_sample", "max_iter"}`` (a0, b0 the initial bounds, c0 the root); default None."""
        return None

    def network_structure(self) -> tuple | None:
        """The block's neural network, for operation counts: ``(label, N, N1, N2, input node
        sizes, hidden node size, output node size, coupling)``; default None."""
        return None

    # -- Python blocks only: run lifecycle ----------------------------------------
    def start(self, t0: float) -> None:
        """Called once before a run starts, on every path (e.g. instantiate an FMU)."""

    def stop(self) -> None:
        """Called once after a run, also when it failed."""

    # -- helpers -----------------------------------------------------------------
    def port(self, name: str, inputs: bool = True) -> Port | None:
        for p in self.input_ports() if inputs else self.output_ports():
            if p.name == name:
                return p
        return None

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}>"


REGISTRY: dict[str, type[Block]] = {}


def register(cls: type[Block]) -> type[Block]:
    """Class decorator: make a block type available to diagrams under ``cls.TYPE``."""
    if not cls.TYPE:
        raise TypeError(f"{cls.__name__} has no TYPE")
    if cls.TYPE in REGISTRY and REGISTRY[cls.TYPE] is not cls:
        raise TypeError(f"block type {cls.TYPE!r} registered twice")
    REGISTRY[cls.TYPE] = cls
    return cls


@dataclass(frozen=True)
class BlockInfo:
    """A block type's documentation, for schemas and ``coordsim blocks``."""

    type: str
    doc: str
    params: tuple[Param, ...] = field(default_factory=tuple)
    time_domain: str = "any"
