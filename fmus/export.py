"""Export a symbolic block, a sub-diagram or a whole diagram as a native FMI co-simulation FMU.

Pipeline: :func:`block_tick_function` turns the block into one sample tick (a CasADi
``Function``); :func:`export_fmu` generates C for it with ``casadi.CodeGenerator``, adds the
generic FMI layer of ``fmus/c`` (parametrised by a generated header ``csfmu_model.h``), compiles
everything with the system C compiler (``-O2 -shared -fPIC -fvisibility=hidden``: only the
``fmi2*``/``fmi3*`` symbols are exported; math symbols bound to their glibc 2.2.5 versions so the
binary loads on glibc >= 2.17) and zips it with a ``modelDescription.xml`` built by
:mod:`coordsim.fmus.model_description` and the C sources under ``sources/`` (with
``buildDescription.xml`` for FMI 3) so that other platforms can build the binary. The FMU
needs no Python on the importing side.

What can be exported (:func:`block_tick_function`):

* a discrete block (sample time Ts): at t_k = t0 + k*Ts, y_k = g(z_k, u(t_k)), then
  z_{k+1} = F(z_k, u(t_k)); y_k is held until t_{k+1}. A communication step that is not a
  multiple of Ts is *integrated exactly*: every sample instant inside it is taken with the
  inputs held from the step's start, and the outputs at the step's end are the last sample's;
* a stateless block without a sample time (``step`` gives the DefaultExperiment step): its
  outputs are g(t, u(t)) at every communication point, any step size;
* a continuous block (no discrete state) on the grid t_k = t0 + k*h (``step`` = h): y_k =
  g(t_k, x_k, u(t_k)) and x over [t_k, t_k + h] by the engine's fixed-step RK4 with
  ``ceil(h / max_step)`` substeps and the inputs held. A step whose end is not on the grid is
  *rejected* (fmi2Error / fmi3Error with a logged reason), as is any noise-free stochastic
  block whose noise does reach its equations;
* a block drawing noise whose equations do not depend on the draws (``armax`` with
  ``noise_variance: 0``): the draws are zero.

The FMU state holds z (or x) and the held outputs, ``z_aug = [z; y_held]``; the tick is

    tick(z_aug, u_1, ..., u_m, t[, p]) -> (z_aug_next, y_1, ..., y_n),   z_aug_next = [F; g]

with ``ctx.k = t / Ts`` and ``ctx.dt = Ts``; ``p`` (present only when parameters are exposed)
stacks the exposed parameters, each flattened row-major. Whole diagrams and sub-diagrams
(:mod:`coordsim.fmus.subsystem`) are wrapped into such a block around the engine's own tick.
"""
from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import uuid
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from .. import __version__
from ..engine.block import Block, Context, Port
from . import model_description as md
from .errors import FmuError, FmuNotExportable
from .subsystem import changes_initial_state as _changes_initial_state

C_DIR = Path(__file__).parent / "c"
SUPPORTED_VERSIONS = ("2.0", "3.0")
GUID_NAMESPACE = uuid.UUID("6f1c6a52-64c4-4e53-9d4c-3c1d4e0f8a11")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_NUMERIC_KINDS = ("float", "vector", "matrix")


@dataclass(frozen=True)
class FmuParameter:
    """A block parameter exposed as an FMU parameter.

    ``shape`` is (rows, cols) of the value seen by the block ((1, 1) for a float, (n, 1) for a
    vector); ``values`` are its start values flattened row-major; ``variability`` is
    ``"fixed"`` (settable before the end of initialisation) or ``"tunable"`` (also between
    steps, effective from the next sample).
    """

    name: str
    kind: str
    shape: tuple[int, int]
    values: tuple[float, ...]
    variability: str
    unit: str = ""
    doc: str = ""

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]


@dataclass(frozen=True)
class TickMetadata:
    """What an FMU needs to know about a model's sample tick (sizes, names, start values).

    ``dependencies[i]`` lists the indices (into the stacked inputs) of the scalar inputs the
    i-th scalar output depends on at the same instant; ``feedthrough`` the same per port.
    ``initial_dependencies[i]`` lists the indices into the stacked ``[inputs; states;
    parameters]`` the i-th output's value at t0 depends on, ``initial_time[i]`` whether it
    depends on the start time. ``sampled``: outputs held between sample instants (False: a
    stateless model evaluated at every communication point); ``grid_only``: communication
    points off the grid t0 + k*Ts are refused (continuous state inside).
    """

    block_name: str
    block_type: str
    description: str
    sample_time: float
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    n_dstate: int
    state_names: tuple[str, ...]
    z0: np.ndarray
    u_start: np.ndarray
    y_start: np.ndarray
    parameters: tuple[FmuParameter, ...]
    feedthrough: frozenset[tuple[str, str]]
    dependencies: tuple[tuple[int, ...], ...]
    initial_dependencies: tuple[tuple[int, ...], ...] = ()
    initial_time: tuple[bool, ...] = ()
    state_units: tuple[str, ...] = field(default=())
    kind: str = "block"  # "block" | "diagram"
    sampled: bool = True
    grid_only: bool = False
    start_time: float = 0.0
    stop_time: float | None = None
    n_cstate: int = 0  # model exchange only: the first n_cstate states are continuous
    # model exchange only (indices as above; states: into the continuous states)
    state_dependencies: tuple[tuple[int, ...], ...] = ()  # output i on continuous states
    der_input_dependencies: tuple[tuple[int, ...], ...] = ()  # derivative i on inputs
    der_state_dependencies: tuple[tuple[int, ...], ...] = ()  # derivative i on continuous states
    der_initial_dependencies: tuple[tuple[int, ...], ...] = ()  # derivative i at t0 on [u; S; p]

    @property
    def nu(self) -> int:
        return sum(p.size for p in self.inputs)

    @property
    def ny(self) -> int:
        return sum(p.size for p in self.outputs)

    @property
    def np(self) -> int:
        return sum(p.size for p in self.parameters)

    @property
    def n_aug(self) -> int:
        return self.n_dstate + self.ny

    @property
    def p_start(self) -> np.ndarray:
        return np.array([v for p in self.parameters for v in p.values], dtype=float)


# --------------------------------------------------------------------------------------------
# what can be exported


def _check_exportable(block: Block, step: float | None) -> tuple[float, str]:
    """(tick length, mode) of an exportable block; mode is ``discrete``, ``stateless`` or
    ``continuous``. Raises :class:`FmuNotExportable` otherwise."""
    if not isinstance(block, Block):
        raise FmuNotExportable(f"expected a Block, got {type(block).__name__}")
    who = f"block '{block.name}' (type '{block.TYPE}')"
    if not block.SYMBOLIC or block.HOLDS_RUN_STATE:  # an fmu block calls a loaded FMU
        raise FmuNotExportable(f"{who} is a Python or FMU block; only symbolic (CasADi) blocks can be exported as FMUs")
    ts = block.sample_time
    if ts is not None:
        if not np.isfinite(ts) or ts <= 0:
            raise FmuNotExportable(f"{who} needs a positive sample time to be exported, got {ts!r}")
        if block.n_cstate:
            raise FmuNotExportable(f"{who} has a sample time and {block.n_cstate} continuous state(s)")
        return float(ts), "discrete"
    if block.n_dstate:
        raise FmuNotExportable(f"{who} has discrete state but no sample time")
    if step is None or not np.isfinite(step) or step <= 0:
        what = "continuous state" if block.n_cstate else "no sample time"
        raise FmuNotExportable(
            f"{who} has {what}: it needs a communication step to be exported (export it from a diagram, "
            f"whose base tick is used, or give step=...), got {step!r}")
    return float(step), "continuous" if block.n_cstate else "stateless"


def _parameter_specs(block: Block, parameters) -> list[tuple[str, str]]:
    if isinstance(parameters, Mapping):
        items = list(parameters.items())
    elif isinstance(parameters, str):
        items = [(parameters, None)]
    else:
        items = [(name, None) for name in parameters]
    declared = {p.name: p for p in type(block).PARAMS}
    out = []
    for name, variability in items:
        if name not in declared:
            raise FmuNotExportable(
                f"block '{block.name}' (type '{block.TYPE}') has no parameter '{name}' "
                f"(parameters: {', '.join(sorted(declared)) or 'none'})"
            )
        if declared[name].kind not in _NUMERIC_KINDS or block.p.get(name) is None:
            raise FmuNotExportable(
                f"parameter '{name}' of block '{block.name}' is of kind '{declared[name].kind}'; "
                "only float, vector and matrix parameters with a value can be FMU parameters"
            )
        if variability is None:
            variability = "tunable" if declared[name].tunable else "fixed"
        if variability not in ("fixed", "tunable"):
            raise FmuNotExportable(f"parameter '{name}': variability must be 'fixed' or 'tunable', got {variability!r}")
        out.append((name, variability))
    return out


def _symbolic_parameters(block: Block, specs) -> tuple[Block, list[FmuParameter], ca.SX]:
    """Rebuild the block with CasADi symbols in place of the exposed parameters."""
    declared = {p.name: p for p in type(block).PARAMS}
    raw = dict(block.p)
    params, flats = [], []
    for name, variability in specs:
        value = np.asarray(block.p[name], dtype=float)
        kind = declared[name].kind
        if kind == "float":
            shape = (1, 1)
        elif kind == "vector":
            shape = (value.size, 1)
        else:
            shape = value.shape
        # a transposed symbol: vec() of it is the row-major flattening of the block's value
        sym_t = ca.SX.sym(name, shape[1], shape[0])
        raw[name] = sym_t.T
        if kind == "float":
            raw[name] = sym_t[0]
        flats.append(ca.vec(sym_t))
        params.append(FmuParameter(
            name=name, kind=kind, shape=(int(shape[0]), int(shape[1])),
            values=tuple(float(v) for v in np.reshape(value, shape).ravel(order="C")),
            variability=variability, unit=declared[name].unit, doc=declared[name].doc,
        ))
    try:
        with warnings.catch_warnings():  # casadi warns when numpy code meets a symbol: a failure
            warnings.simplefilter("error", FutureWarning)
            sym_block = type(block)(block.name, raw, block.sample_time)
    except Exception as exc:  # the block's setup() needs numbers for these parameters
        names = ", ".join(n for n, _ in specs)
        raise FmuError(
            f"parameter(s) {names} of block '{block.name}' (type '{block.TYPE}') cannot be FMU "
            f"parameters: the block's setup() needs numeric values ({type(exc).__name__}: {exc})"
        ) from exc
    same = (
        [(p.name, p.size) for p in sym_block.input_ports()] == [(p.name, p.size) for p in block.input_ports()]
        and [(p.name, p.size) for p in sym_block.output_ports()] == [(p.name, p.size) for p in block.output_ports()]
        and (sym_block.n_dstate, sym_block.n_cstate, sym_block.n_noise) == (block.n_dstate, block.n_cstate, block.n_noise)
    )
    if not same:
        raise FmuError(f"block '{block.name}': ports or state size change when parameters are symbolic")
    return sym_block, params, ca.vertcat(*flats) if flats else ca.SX(0, 1)


def exposable_parameters(block: Block) -> dict[str, str]:
    """The block's parameters an FMU can expose: float/vector/matrix parameters with a value
    that the block's equations follow symbolically and that do not enter its initial state;
    ``"tunable"`` where the block declares the parameter tunable, ``"fixed"`` otherwise."""
    out = {}
    for p in type(block).PARAMS:
        if p.kind in _NUMERIC_KINDS and block.p.get(p.name) is not None and not _changes_initial_state(block, p.name):
            out[p.name] = "tunable" if p.tunable else "fixed"
    return out


def _column(value: Any, size: int, what: str) -> ca.SX:
    try:
        expr = ca.SX(value)
    except Exception as exc:
        raise FmuError(f"{what}: not a CasADi expression ({type(exc).__name__}: {exc})") from exc
    if expr.numel() != size or (expr.size2() != 1 and expr.size1() != 1):
        raise FmuError(f"{what}: expected a column of {size} elements, got shape {expr.shape}")
    return ca.densify(ca.reshape(expr, size, 1))


def _rk4(block: Block, x, u, t, h: float, substeps: int):
    """The engine's fixed-step RK4 over [t, t + h] with the inputs held (``substeps`` steps)."""
    def f(ts, xs):
        ctx = Context(t=ts, k=ts / h, x=xs, z=ca.SX(0, 1), u=u, w=ca.SX.zeros(block.n_noise), dt=None)
        return _column(block.derivatives(ctx), block.n_cstate, f"block '{block.name}', derivatives()")

    dt = h / substeps
    for i in range(substeps):
        ti = t + i * dt
        k1 = f(ti, x)
        k2 = f(ti + dt / 2, x + dt / 2 * k1)
        k3 = f(ti + dt / 2, x + dt / 2 * k2)
        k4 = f(ti + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _symbolic_tick(block: Block, ts: float, mode: str, p_sym: ca.SX, p_given: bool, substeps: int = 1):
    who = f"block '{block.name}' (type '{block.TYPE}')"
    ins, outs = tuple(block.input_ports()), tuple(block.output_ports())
    n_state = block.n_cstate if mode == "continuous" else block.n_dstate
    z = ca.SX.sym("z", n_state)
    u = {p.name: ca.SX.sym("u_" + p.name, p.size) for p in ins}
    t = ca.SX.sym("t")
    w = ca.SX.sym("w", block.n_noise)
    if mode == "continuous":
        ctx = Context(t=t, k=t / ts, x=z, z=ca.SX(0, 1), u=u, w=w, dt=None)
    else:
        ctx = Context(t=t, k=t / ts, x=ca.SX(0, 1), z=z, u=u, w=w, dt=ts if mode == "discrete" else None)
    try:
        y = block.outputs(ctx)
        if mode == "continuous":
            z_next = _rk4(block, z, u, t, ts, substeps)
        else:
            z_next = block.update(ctx) if block.n_dstate else ca.SX(0, 1)
    except FmuError:
        raise
    except Exception as exc:
        raise FmuError(f"{who}: symbolic evaluation failed ({type(exc).__name__}: {exc})") from exc
    missing = [p.name for p in outs if p.name not in y]
    if missing:
        raise FmuError(f"{who}: outputs() returned no value for port(s) {', '.join(missing)}")
    ys = [_column(y[p.name], p.size, f"{who}, output '{p.name}'") for p in outs]
    z_next = _column(z_next, n_state, f"{who}, update()")
    if block.n_noise:
        every = ca.vertcat(z_next, *ys)
        if ca.depends_on(every, w):
            raise FmuNotExportable(
                f"{who} draws {block.n_noise} noise value(s) per tick that reach its equations; only "
                "noise-free stochastic blocks are exportable (the engine draws noise up front, an FMU "
                "has no such input): set its noise variance to 0")
        ys = [ca.substitute(e, w, ca.SX.zeros(block.n_noise)) for e in ys]
        z_next = ca.substitute(z_next, w, ca.SX.zeros(block.n_noise))
    y_held = ca.SX.sym("y_held", sum(p.size for p in outs))
    z_aug = ca.vertcat(z, y_held)
    z_aug_next = ca.vertcat(z_next, *ys) if ys else z_next
    args = [z_aug, *u.values(), t] + ([p_sym] if p_given else [])
    names_in = ["z_aug", *("u_" + p.name for p in ins), "t"] + (["p"] if p_given else [])
    names_out = ["z_aug_next", *("y_" + p.name for p in outs)]
    try:
        tick = ca.Function(f"tick_{c_identifier(block.name)}", args, [z_aug_next, *ys], names_in, names_out)
    except RuntimeError as exc:
        free = "free variables" in str(exc)
        raise FmuError(
            f"{who}: its equations use symbols other than t, z, u"
            + (" (free variables)" if free else "") + f": {str(exc).splitlines()[-1]}"
        ) from exc
    return tick, z_aug, u, t, ys


def sparsity_rows(expr: ca.SX, wrt: ca.SX) -> list[tuple[int, ...]]:
    n = expr.numel()
    if not n or not wrt.numel():
        return [() for _ in range(n)]
    rows, cols = ca.jacobian_sparsity(expr, wrt).get_triplet()
    per_row: dict[int, set[int]] = {}
    for r, c in zip(rows, cols):
        per_row.setdefault(int(r), set()).add(int(c))
    return [tuple(sorted(per_row.get(i, ()))) for i in range(n)]


def _select_parameters(block: Block, parameters, ts: float, mode: str, substeps: int):
    """(symbolic block, FmuParameters, p symbol): ``parameters=None`` exposes every
    :func:`exposable_parameters` entry the equations follow (others are left compiled in)."""
    if parameters is None:
        auto = exposable_parameters(block)
        if not auto:
            return block, [], ca.SX(0, 1)
        try:
            return _try_parameters(block, list(auto.items()), ts, mode, substeps)
        except FmuError:
            good = []
            for item in auto.items():
                try:
                    _try_parameters(block, [item], ts, mode, substeps)
                    good.append(item)
                except FmuError:
                    pass
            if not good:
                return block, [], ca.SX(0, 1)
            return _try_parameters(block, good, ts, mode, substeps)
    specs = _parameter_specs(block, parameters)
    if not specs:
        return block, [], ca.SX(0, 1)
    for name, _ in specs:
        if _changes_initial_state(block, name):
            raise FmuNotExportable(f"parameter '{name}' of block '{block.name}' sets the block's initial state, "
                                   "which the FMU computes at export: it cannot be an FMU parameter")
    return _try_parameters(block, specs, ts, mode, substeps)


def _try_parameters(block, specs, ts, mode, substeps):
    sym_block, params, p_sym = _symbolic_parameters(block, specs)
    tick, *_ = _symbolic_tick(sym_block, ts, mode, p_sym, True, substeps)
    _check_parameter_block(block, ts, mode, substeps, tick, np.array([v for p in params for v in p.values]))
    return sym_block, params, p_sym


def block_tick_function(block: Block, parameters=None, input_start: Mapping[str, Any] | None = None,
                        step: float | None = None, max_step: float | None = None):
    """One sample tick of a symbolic block, and what an FMU needs to know about it.

    ``parameters``: ``None`` (default) exposes every parameter the FMU can follow
    (:func:`exposable_parameters`; variability ``tunable`` where the block declares it,
    ``fixed`` otherwise); a list of names or a mapping name -> ``"fixed"`` | ``"tunable"``
    exposes those (``()``: none). ``input_start``: start values of inputs (port -> number or
    list; default 0). ``step``: tick length of a block without a sample time (s);
    ``max_step``: RK4 substep bound of a continuous block (s; default one substep).
    Returns ``(tick, metadata)``: ``tick(z_aug, u_1..u_m, t[, p]) -> (z_aug_next, y_1..y_n)``
    (see module docstring) and a :class:`TickMetadata`. Raises :class:`FmuNotExportable` for
    blocks that cannot be exported (Python blocks, noise that reaches the equations, hybrid
    blocks, no tick length) and :class:`FmuError` for non-symbolic equations.
    """
    ts, mode = _check_exportable(block, step)
    substeps = max(1, int(math.ceil(ts / max_step - 1e-9))) if (max_step and mode == "continuous") else 1
    carried = tuple(block.fmu_parameters or ())
    if carried:  # a diagram's parameters, made symbols inside its tick (checked there)
        params = [FmuParameter(*spec) for spec in carried]
        p_sym = ca.SX.sym("p", sum(p.size for p in params))
        sym_block = block.with_parameters(p_sym)
    else:
        sym_block, params, p_sym = _select_parameters(block, parameters, ts, mode, substeps)
    given = bool(params)
    tick, z_aug, u, t, ys = _symbolic_tick(sym_block, ts, mode, p_sym, given, substeps)
    ins, outs = tuple(block.input_ports()), tuple(block.output_ports())
    n_state = block.n_cstate if mode == "continuous" else block.n_dstate

    # feedthrough and t0 dependencies from the structural Jacobian of the output expressions
    u_all = ca.vertcat(*u.values()) if u else ca.SX(0, 1)
    y_all = ca.vertcat(*ys) if ys else ca.SX(0, 1)
    deps = sparsity_rows(y_all, u_all)
    # (x[:0] of a column is 1 x 0, which vertcat would turn into a structural zero row)
    known = ca.vertcat(u_all, z_aug[:n_state] if n_state else ca.SX(0, 1), p_sym if given else ca.SX(0, 1))
    init_deps = sparsity_rows(y_all, known)
    init_t = [bool(ca.depends_on(y_all[i], t)) for i in range(y_all.numel())]
    in_of = [p.name for p in ins for _ in range(p.size)]
    out_of = [p.name for p in outs for _ in range(p.size)]
    feedthrough = frozenset((in_of[c], out_of[r]) for r, cs in enumerate(deps) for c in cs)

    init = block.initial_cstate() if mode == "continuous" else block.initial_dstate()
    z0 = np.asarray(init, dtype=float).reshape(-1)
    if z0.size != n_state:
        raise FmuError(f"block '{block.name}': initial state has {z0.size} elements, expected {n_state}")
    u_start = _input_start(ins, input_start, block.name)
    p_start = np.array([v for p in params for v in p.values], dtype=float)

    # outputs at t = 0 for the start values (declared as start values where they are constants)
    args = [np.concatenate([z0, np.zeros(sum(p.size for p in outs))])]
    off = 0
    for p in ins:
        args.append(u_start[off:off + p.size])
        off += p.size
    args.append(0.0)
    if given:
        args.append(p_start)
    res = tick.call([ca.DM(a) for a in args])
    y_start = np.concatenate([np.asarray(r, dtype=float).reshape(-1) for r in res[1:]]) if outs else np.zeros(0)
    for i, name in enumerate(md.element_names_of(outs)):
        if not init_deps[i] and not init_t[i] and not np.isfinite(y_start[i]):
            raise FmuError(f"block '{block.name}': output '{name}' is {y_start[i]} at t0 whatever the inputs")

    meta = TickMetadata(
        block_name=block.name,
        block_type=block.TYPE,
        description=block.description or _first_line(type(block).__doc__),
        sample_time=ts,
        inputs=ins,
        outputs=outs,
        n_dstate=n_state,
        state_names=_state_names(block, ins, outs, params, mode),
        z0=z0,
        u_start=u_start,
        y_start=y_start,
        parameters=tuple(params),
        feedthrough=feedthrough,
        dependencies=tuple(deps),
        initial_dependencies=tuple(init_deps),
        initial_time=tuple(init_t),
        kind="diagram" if block.IS_DIAGRAM else "block",
        sampled=mode != "stateless",
        grid_only=mode == "continuous" or bool(block.GRID_ONLY),
        start_time=0.0,
        stop_time=block.stop_time,
    )
    return tick, meta


def _check_parameter_block(block: Block, ts: float, mode: str, substeps: int, tick: ca.Function,
                           p_start: np.ndarray) -> None:
    """The tick with symbolic parameters must reproduce the numeric block's tick."""
    ref, *_ = _symbolic_tick(block, ts, mode, ca.SX(0, 1), False, substeps)
    rng = np.random.default_rng(0)
    n_state = block.n_cstate if mode == "continuous" else block.n_dstate
    z0 = np.asarray(block.initial_cstate() if mode == "continuous" else block.initial_dstate(), float).ravel()
    n_out = sum(p.size for p in block.output_ports())
    trial = [np.concatenate([z0 + 0.01 * rng.standard_normal(n_state), 0.1 * rng.standard_normal(n_out)])]
    trial += [0.1 * rng.standard_normal(p.size) for p in block.input_ports()]
    trial.append(np.asarray(0.37 * ts))  # t
    got = tick.call([ca.DM(a) for a in trial] + [ca.DM(p_start)])
    want = ref.call([ca.DM(a) for a in trial])
    for g, w in zip(got, want):
        g, w = np.asarray(g, dtype=float), np.asarray(w, dtype=float)
        if not np.allclose(g, w, rtol=1e-9, atol=1e-12, equal_nan=True):
            raise FmuError(
                f"block '{block.name}': with symbolic parameters its equations differ from the "
                "numeric block (its setup() or equations use a parameter value outside CasADi)"
            )


def _input_start(ins: Sequence[Port], given: Mapping[str, Any] | None, name: str) -> np.ndarray:
    given = dict(given or {})
    parts = []
    for p in ins:
        v = np.asarray(given.pop(p.name, np.zeros(p.size)), dtype=float).reshape(-1)
        if v.size == 1 and p.size > 1:
            v = np.full(p.size, float(v[0]))
        if v.size != p.size:
            raise FmuError(f"block '{name}': start value of input '{p.name}' needs {p.size} values, got {v.size}")
        parts.append(v)
    if given:
        raise FmuError(f"block '{name}': input_start names unknown input(s) {', '.join(sorted(given))}")
    return np.concatenate(parts) if parts else np.zeros(0)


def _first_line(doc: str | None) -> str:
    for line in (doc or "").strip().splitlines():
        if line.strip():
            return line.strip()
    return ""


def _state_names(block: Block, ins, outs, params, mode: str = "discrete") -> tuple[str, ...]:
    cont = mode == "continuous"
    n = block.n_cstate if cont else block.n_dstate
    if type(block).state_names is not Block.state_names:
        all_names = list(block.state_names())
        names = all_names[:block.n_cstate] if cont else all_names[block.n_cstate:]
    else:
        letter = "x" if cont else "z"
        names = [letter] if n == 1 else [f"{letter}[{i + 1}]" for i in range(n)]
    taken = {p.name for p in (*ins, *outs)} | {p.name for p in params}
    base = {re.split(r"[\[.]", s)[0] for s in names}
    if len(set(names)) != len(names) or base & taken:
        names = [f"state.{s}" for s in names]
    return tuple(names)


def c_identifier(name: str) -> str:
    ident = re.sub(r"\W", "_", name, flags=re.ASCII)
    if not ident or not (ident[0].isalpha() or ident[0] == "_"):
        ident = "m_" + ident
    return ident


# --------------------------------------------------------------------------------------------
# code generation and build


def _packed_tick(tick: ca.Function, meta: TickMetadata) -> ca.Function:
    """csfmu_tick(z_aug, u, t, p) -> (z_aug_next, y) with stacked inputs and outputs."""
    z_aug = ca.SX.sym("z_aug", meta.n_aug)
    u_ports = [ca.SX.sym("u_" + p.name, p.size) for p in meta.inputs]
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", meta.np)
    args = [z_aug, *u_ports, t] + ([p] if meta.parameters else [])
    res = tick.call(args)
    y = ca.vertcat(*res[1:]) if meta.outputs else ca.SX(0, 1)
    u = ca.vertcat(*u_ports) if u_ports else ca.SX.sym("u", 0)
    # common subexpressions merged: a sub-diagram's outputs and update share one evaluation
    return ca.Function("csfmu_tick", [z_aug, u, t, p], [ca.densify(res[0]), ca.densify(y)],
                       ["z_aug", "u", "t", "p"], ["z_aug_next", "y"], {"cse": True})


def c_string_literal(text: str) -> str:
    out = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ")
    out = re.sub(r"[^\x20-\x7e]", "?", out)
    return '"' + out + '"'


def c_double_literal(x: float) -> str:
    x = float(x)
    if np.isnan(x):
        return "(0.0/0.0)"
    if np.isinf(x):
        return "(1.0/0.0)" if x > 0 else "(-1.0/0.0)"
    return repr(x)


def element_names(meta: TickMetadata) -> list[str]:
    """FMI 2 scalar names of the elements: outputs | inputs | states | parameters."""
    return md.element_names(meta)


def _model_header(meta: TickMetadata, model_identifier: str, guid: str, extra: str = "") -> str:
    start = np.concatenate([meta.y_start, meta.u_start, meta.z0, meta.p_start])
    names = element_names(meta)
    tunable = [1 if p.variability == "tunable" else 0 for p in meta.parameters for _ in range(p.size)]

    def arr(items):
        return "{" + ", ".join(items) + "}" if items else "{0}"

    lines = [
        "/* Generated by coordsim " + __version__ + " for " + c_string_literal(meta.block_name)[1:-1] + ". */",
        "#ifndef CSFMU_MODEL_H",
        "#define CSFMU_MODEL_H",
        f"#define CS_MODEL_IDENTIFIER {c_string_literal(model_identifier)}",
        f"#define CS_GUID {c_string_literal(guid)}",
        f"#define CS_NY {meta.ny}",
        f"#define CS_NU {meta.nu}",
        f"#define CS_NZ {meta.n_dstate}",
        f"#define CS_NAUG {meta.n_aug}",
        f"#define CS_NP {meta.np}",
        f"#define CS_SAMPLE_TIME {c_double_literal(meta.sample_time)}",
        f"#define CS_DIRECT {0 if meta.sampled else 1} /* stateless: outputs at every communication point */",
        f"#define CS_GRID_ONLY {1 if meta.grid_only else 0} /* refuse communication points off t0 + k*Ts */",
        "#if defined(__GNUC__)",
        "#define CS_UNUSED __attribute__((unused))",
        "#else",
        "#define CS_UNUSED",
        "#endif",
        f"static const double CS_START[] CS_UNUSED = {arr([c_double_literal(v) for v in start])};",
        f"static const char CS_TUNABLE[] CS_UNUSED = {arr([str(v) for v in tunable])};",
        f"static const char *const CS_NAMES[] CS_UNUSED = {arr([c_string_literal(n) for n in names])};",
        extra,
        "#endif",
        "",
    ]
    return "\n".join(lines)


def find_compiler(compiler: str | None) -> str:
    cc = compiler or os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise FmuError("no C compiler found (install gcc or set CC); FMU export compiles native code")
    return cc


def fmi_headers_dir() -> Path:
    """The FMI 2/3 headers (BSD-2) shipped in fmpy's wheel."""
    import fmpy

    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise FmuError(f"FMI headers not found in {path} (fmpy installation incomplete)")
    return path


def platform_folder(fmi_version: str) -> tuple[str, str]:
    if not sys.platform.startswith("linux"):
        raise FmuError(f"FMU export builds Linux binaries only (this is {sys.platform}); the FMU's sources/ "
                       "folder builds on other platforms")
    import fmpy

    return (fmpy.platform, ".so") if fmi_version == "2.0" else (fmpy.platform_tuple, ".so")


def compile_sources(cc: str, work: Path, sources: list[Path], out: Path) -> None:
    # cs_glibc_compat.h binds exp/log/pow/... to their oldest glibc versions (glibc >= 2.17 loads it)
    cmd = [cc, "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=",
           "-include", str(C_DIR / "cs_glibc_compat.h"),
           "-I", str(work), "-I", str(C_DIR), "-I", str(fmi_headers_dir()),
           *map(str, sources), "-o", str(out), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise FmuError(f"C compiler {cc!r} failed to run: {exc}", file=str(out)) from exc
    if proc.returncode != 0:
        raise FmuError(
            f"compiling {out.name} failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}", file=str(out)
        )


def write_fmu_zip(path: Path, files: dict[str, bytes]) -> None:
    tmp = path.with_name(path.name + ".part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (stat.S_IFREG | (0o755 if name.endswith(".so") else 0o644)) << 16
            zf.writestr(info, files[name])
    os.replace(tmp, path)


SOURCES_README = """Sources of this FMU (generated by coordsim {version}).

Build the shared library {mid}{ext} from the C files listed in {listing}, with this folder
and the FMI {fmi} headers (fmi{v}Functions.h, fmi{v}FunctionTypes.h, fmi{v}TypeDefinitions.h{plat})
on the include path, and link the C math library, e.g. on Linux:

    cc -O2 -shared -fPIC -DCASADI_SYMBOL_EXPORT= -I . -I <fmi-headers> {files} -o {mid}{ext} -lm

or with fmpy: `python -c "import fmpy.build as b; b.build_platform_binary('<unzipped fmu>')"`
(fmpy ships the headers). csfmu_tick.c is the model's tick generated by CasADi; csfmu_model.h
holds its sizes, start values and names; csfmu_core.c/.h the sample-tick semantics;
{wrapper} the FMI {fmi} interface. Plain C99, no dependency beyond libm.
"""


def check_with_fmpy(path: Path) -> None:
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(path))
    if problems:
        path.unlink(missing_ok=True)
        raise FmuError(f"{path}: the exported FMU fails validation:\n  " + "\n  ".join(problems), file=str(path))


def export_fmu(block: Block, path, fmi_version: str = "2.0", *, parameters=None,
               input_start: Mapping[str, Any] | None = None, model_identifier: str | None = None,
               validate: bool = True, compiler: str | None = None, step: float | None = None,
               max_step: float | None = None, stop_time: float | None = None) -> Path:
    """Write ``block`` as a co-simulation FMU (FMI ``"2.0"`` or ``"3.0"``) to ``path``.

    ``parameters``/``input_start``/``step``/``max_step``: see :func:`block_tick_function`;
    ``stop_time``: the DefaultExperiment's stop time (s; none if not given).
    ``model_identifier`` defaults to the block name made a C identifier. With ``validate``
    the archive is checked with fmpy's validator (problems raise :class:`FmuError`).
    The archive holds ``modelDescription.xml``, ``binaries/<platform>/<id>.so`` and
    ``sources/`` (the C sources, with ``buildDescription.xml`` for FMI 3). Returns the path.
    """
    fmi_version = str(fmi_version)
    if fmi_version not in SUPPORTED_VERSIONS:
        raise FmuError(f"FMI version {fmi_version!r} is not supported for export (use 2.0 or 3.0)")
    path = Path(path)
    tick, meta = block_tick_function(block, parameters, input_start, step=step, max_step=max_step)
    if stop_time is not None:
        from dataclasses import replace

        meta = replace(meta, stop_time=float(stop_time))
    mid = model_identifier or c_identifier(block.name)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", mid):
        raise FmuError(f"model identifier {mid!r} must be a C identifier")
    platform_dir, ext = platform_folder(fmi_version)
    packed = _packed_tick(tick, meta)
    cc = find_compiler(compiler)
    wrapper = "fmi2_cs.c" if fmi_version == "2.0" else "fmi3_cs.c"
    c_files = [wrapper, "csfmu_core.c", "csfmu_tick.c"]

    with tempfile.TemporaryDirectory(prefix="coordsim-fmu-") as tmp:
        work = Path(tmp)
        gen = ca.CodeGenerator("csfmu_tick.c", {"with_header": True})
        gen.add(packed)
        gen.generate(str(work) + os.sep)
        tick_c = (work / "csfmu_tick.c").read_bytes()
        if fmi_version == "2.0":
            xml_template = md.fmi2_model_description(meta, mid, "@GUID@", sources=c_files)
        else:
            xml_template = md.fmi3_model_description(meta, mid, "@GUID@")
        digest = hashlib.sha256()
        for part in (xml_template.encode(), tick_c, (C_DIR / "csfmu_core.c").read_bytes(),
                     (C_DIR / "csfmu_core.h").read_bytes(), (C_DIR / wrapper).read_bytes(),
                     repr(meta.z0.tolist()).encode(), __version__.encode()):
            digest.update(part)
        guid = "{" + str(uuid.uuid5(GUID_NAMESPACE, digest.hexdigest())) + "}"
        xml = xml_template.replace("@GUID@", guid)
        extra = md.fmi3_variable_table(meta) if fmi_version == "3.0" else ""
        header = _model_header(meta, mid, guid, extra)
        (work / "csfmu_model.h").write_text(header)
        so = work / (mid + ext)
        compile_sources(cc, work, [C_DIR / wrapper, C_DIR / "csfmu_core.c", work / "csfmu_tick.c"], so)
        v = fmi_version[0]
        files = {
            "modelDescription.xml": xml.encode("utf-8"),
            f"binaries/{platform_dir}/{mid}{ext}": so.read_bytes(),
            "sources/csfmu_model.h": header.encode(),
            "sources/csfmu_tick.c": tick_c,
            "sources/csfmu_tick.h": (work / "csfmu_tick.h").read_bytes(),
            "sources/csfmu_core.c": (C_DIR / "csfmu_core.c").read_bytes(),
            "sources/csfmu_core.h": (C_DIR / "csfmu_core.h").read_bytes(),
            f"sources/{wrapper}": (C_DIR / wrapper).read_bytes(),
            "sources/README.txt": SOURCES_README.format(
                version=__version__, mid=mid, ext=ext, fmi=fmi_version, v=v, wrapper=wrapper,
                listing="modelDescription.xml (SourceFiles)" if v == "2" else "buildDescription.xml",
                plat=", fmi3PlatformTypes.h" if v == "3" else "", files=" ".join(c_files)).encode(),
        }
        if v == "3":
            files["sources/buildDescription.xml"] = md.build_description(mid, c_files).encode()
        path.parent.mkdir(parents=True, exist_ok=True)
        write_fmu_zip(path, files)

    if validate:
        check_with_fmpy(path)
    return path


def _load_system(diagram_path, overrides: Mapping[str, Any] | None):
    from ..engine.build import build_system
    from ..engine.diagram.reader import load_diagram

    diagram = load_diagram(diagram_path, dict(overrides or {}))
    return diagram, build_system(diagram)


def export_block(diagram_path_or_block, block_name: str | None, output_path, fmi_version: str = "2.0",
                 overrides: Mapping[str, Any] | None = None, **options) -> Path:
    """Export one block as an FMU: the single entry point of ``coordsim export-fmu --block``.

    ``diagram_path_or_block`` is a diagram file (the block ``block_name`` is built as the
    diagram configures it: parameters, sample time, paths, ``overrides`` such as
    ``{"pi.kp": 1.5}``; a block without a sample time gets the diagram's base tick as its
    step, a continuous block also the diagram's ``max_step``, and the DefaultExperiment the
    diagram's duration) or a :class:`~coordsim.engine.block.Block` (its name must equal
    ``block_name`` when given); ``options`` go to :func:`export_fmu`.
    """
    if isinstance(diagram_path_or_block, Block):
        block = diagram_path_or_block
        if block_name is not None and block.name != block_name:
            raise FmuError(f"block is named '{block.name}', not '{block_name}'")
        return export_fmu(block, output_path, fmi_version, **options)
    if not isinstance(diagram_path_or_block, (str, os.PathLike)):
        raise TypeError(f"export_block expects a diagram path or a Block, got {type(diagram_path_or_block).__name__}")
    diagram, system = _load_system(diagram_path_or_block, overrides)
    if block_name not in system.blocks:
        from ..engine.errors import DiagramError, Problem, SourceLocation, did_you_mean

        raise DiagramError(Problem(
            SourceLocation(str(diagram_path_or_block)),
            f"--block: no block '{block_name}'" + did_you_mean(block_name, list(system.blocks))
            + f"; blocks: {', '.join(sorted(system.blocks))}"))
    block = system.blocks[block_name]
    if block.sample_time is None:
        from ..engine.compiler import base_tick

        options.setdefault("step", base_tick(system))
        options.setdefault("max_step", diagram.sim.max_step)
    options.setdefault("stop_time", diagram.sim.duration)
    return export_fmu(block, output_path, fmi_version, **options)


def export_subsystem(diagram_path, name: str, output_path, fmi_version: str = "2.0",
                     overrides: Mapping[str, Any] | None = None, **options) -> Path:
    """Export sub-diagram block ``name`` of a diagram file as one FMU (``export-fmu --subsystem``).

    The sub-diagram becomes a :class:`~coordsim.fmus.subsystem.SubsystemBlock` (its exposed
    inputs and outputs are the FMU's ports, its sample time the sub-diagram's base tick; the
    engine's own tick inside, continuous states integrated by its RK4; see
    :mod:`coordsim.fmus.subsystem`); ``options`` go to :func:`export_fmu`.
    """
    from .subsystem import subsystem_block

    options.setdefault("parameters", ())
    return export_fmu(subsystem_block(diagram_path, name, overrides), output_path, fmi_version, **options)


def export_diagram(diagram_path, output_path, fmi_version: str = "2.0",
                   overrides: Mapping[str, Any] | None = None, **options) -> Path:
    """Export a whole diagram (``export-fmu DIAGRAM`` without ``--block``/``--subsystem``) as one
    co-simulation FMU: the engine's tick of the diagram (RK4 with substeps, computing-delay
    split, every block) inside; its outputs the diagram's logged signals (or its exposed
    ``outputs:``), its inputs the diagram's exposed ``inputs:`` (none for a closed loop);
    the DefaultExperiment its duration and base tick; ``parameters`` (``["pi.kp", ...]``) become
    FMU parameters. See :func:`coordsim.fmus.subsystem.diagram_block`.
    """
    from .subsystem import diagram_block

    block = diagram_block(diagram_path, overrides, options.pop("parameters", None) or ())
    options["parameters"] = ()
    options.setdefault("stop_time", block.stop_time)
    return export_fmu(block, output_path, fmi_version, **options)
