"""A sub-diagram or a whole diagram as one block, for FMU export (``coordsim export-fmu``).

:func:`subsystem_block` takes a block of type ``diagram`` of a diagram file (``--subsystem``),
:func:`diagram_block` a whole diagram file (no ``--block``/``--subsystem``). Either is built
with the engine (:func:`~coordsim.engine.build.build_system`, the inner blocks configured
exactly as the diagram configures them: ``set:`` overrides and ``--set`` overrides included)
with each exposed input driven from outside, and the engine's own symbolic tick
(:class:`~coordsim.engine.compiler.TickBuilder`: outputs in topological order, discrete
updates at their hits, continuous states integrated by fixed-step RK4 with
``ceil(h / max_step)`` substeps, the computing-delay split included) is wrapped into a
:class:`SubsystemBlock`: a discrete block whose ports are the exposed ``inputs``/``outputs``
(for a whole diagram without exposed outputs: every logged signal, named ``block.port``) and
whose state is the diagram's state vector plus a tick counter.

Semantics (the engine's): the block's sample time is the diagram's base tick h (the greatest
common divisor of its sample times and ``simulation.dt``). At its k-th hit, t_k = t0 + k h,
the inner blocks see the tick index k and the time k h counted from the start (as in a run of
the diagram from t = 0); each inner discrete block acts at its own hits, stateless blocks
without a sample time are evaluated at every tick, the exposed inputs are held over the tick,
and the exposed outputs are the inner outputs at t_k, held until t_{k+1}. With continuous
state inside, communication points must lie on the grid t0 + k h (others are refused by the
FMU). Blocks drawing noise are accepted only when their noise does not reach the equations
(zero variance); plain-Python and ``fmu`` blocks are refused, and so are the variable-step
solvers (an FMU carries the fixed-step RK4 only).
"""
from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..engine.block import Block, Port
from ..engine.errors import DiagramError, Problem, SourceLocation
from .errors import FmuNotExportable


def changes_initial_state(block: Block, name: str) -> bool:
    """Whether parameter ``name`` enters the block's initial state (not followed by an FMU
    parameter: the initial state is computed at export). Unknown (rebuild fails) counts as yes."""
    value = np.asarray(block.p[name], dtype=float)
    other = dict(block.p)
    other[name] = (value * 1.37 + 0.29).tolist() if value.ndim else float(value * 1.37 + 0.29)
    try:
        b2 = type(block)(block.name, other, block.sample_time)
        a = np.concatenate([np.ravel(block.initial_cstate()), np.ravel(block.initial_dstate())]).astype(float)
        b = np.concatenate([np.ravel(b2.initial_cstate()), np.ravel(b2.initial_dstate())]).astype(float)
    except Exception:
        return True
    return a.shape != b.shape or not np.array_equal(a, b)



class Inport(Block):
    """An exposed input of the sub-diagram: outputs a slice of the tick's input vector."""

    TYPE = "subsystem_input"
    TIME_DOMAIN = "any"

    def __init__(self, name: str, value: ca.SX, unit: str):
        self._value, self._unit = value, unit
        super().__init__(name, {}, None)

    def output_ports(self):
        return (Port("y", int(self._value.numel()), self._unit),)

    def outputs(self, ctx):
        return {"y": self._value}


class SubsystemBlock(Block):
    """A discrete sub-diagram exported as one block (ports: its exposed inputs and outputs)."""

    TYPE = "diagram"
    TIME_DOMAIN = "discrete"
    IS_DIAGRAM = True

    def __init__(self, name: str, tick: ca.Function, inputs: tuple[Port, ...], outputs: tuple[Port, ...],
                 s0: np.ndarray, state_names: list[str], sample_time: float, description: str = "",
                 n_w: int = 0, grid_only: bool = False, stop_time: float | None = None,
                 fmu_parameters: tuple = (), p_value=None):
        self._tick, self._in, self._out = tick, inputs, outputs
        # FmuParameter fields (name, kind, shape, values, variability, unit, doc) of the diagram's
        # exposed parameters, and their value in the tick: the numbers, or the FMU's symbol
        self.fmu_parameters = tuple(fmu_parameters)
        n_p = sum(int(np.prod(spec[2])) for spec in self.fmu_parameters)
        self._p_value = p_value if p_value is not None else ca.DM(
            [v for spec in self.fmu_parameters for v in spec[3]] if n_p else ca.DM.zeros(0, 1))
        self._s0, self._names, self.description = np.asarray(s0, float), list(state_names), description
        self._n_w, self.GRID_ONLY, self.stop_time = n_w, grid_only, stop_time
        super().__init__(name, {}, sample_time)

    def setup(self):
        self.n_dstate = self._s0.size + 1  # the sub-diagram's state vector and the tick counter

    def input_ports(self):
        return self._in

    def output_ports(self):
        return self._out

    def initial_dstate(self):
        return np.concatenate([self._s0, [0.0]])

    def state_names(self):
        return self._names + ["tick"]

    def with_parameters(self, p_value) -> "SubsystemBlock":
        """The same block with its parameters' value in the tick replaced (the FMU's symbol)."""
        import copy

        other = copy.copy(self)
        other._p_value = p_value
        return other

    def _eval(self, ctx):
        n = self._s0.size
        u = [ctx.u[p.name] for p in self._in]
        P = ca.vertcat(*u, self._p_value) if (u or self.fmu_parameters) else ca.DM.zeros(0, 1)
        S, k = ctx.z[:n], ctx.z[n]
        return self._tick(S, k, ca.DM.zeros(self._n_w, 1), P)  # noise-free: checked at build

    def outputs(self, ctx):
        _, log = self._eval(ctx)
        out, off = {}, 0
        for p in self._out:
            out[p.name] = log[off:off + p.size]
            off += p.size
        return out

    def update(self, ctx):
        S_next, _ = self._eval(ctx)
        return ca.vertcat(S_next, ctx.z[self._s0.size] + 1)


def _subdiagram_file(diagram_path: Path, name: str) -> Path:
    """The file of sub-diagram block ``name`` in ``diagram_path`` (read from the YAML)."""
    import yaml

    raw = yaml.safe_load(diagram_path.read_text()) or {}
    blocks = raw.get("blocks") or {}
    subs = sorted(n for n, b in blocks.items() if isinstance(b, dict) and b.get("type") == "diagram")
    spec = blocks.get(name)
    if not isinstance(spec, dict) or spec.get("type") != "diagram":
        what = "is not a sub-diagram (type 'diagram')" if spec is not None else "does not exist"
        raise DiagramError(Problem(SourceLocation(str(diagram_path)),
                                   f"--subsystem: block '{name}' {what}; sub-diagram blocks: {', '.join(subs) or 'none'}"
                                   + (" (use --block for a single block)" if spec is not None else "")))
    return (diagram_path.parent / spec["file"]).resolve()


def subsystem_block(diagram_path: str | os.PathLike, name: str,
                    overrides: Mapping[str, Any] | None = None) -> SubsystemBlock:
    """Sub-diagram block ``name`` of the diagram file as one :class:`SubsystemBlock`.

    Raises :class:`~coordsim.engine.errors.DiagramError` when ``name`` is not a sub-diagram
    or the sub-diagram is invalid, and :class:`FmuNotExportable` when it holds what an FMU
    cannot carry (see the module docstring). Continuous states are integrated with the
    enclosing diagram's ``max_step``.
    """
    from ..engine.build import build_system
    from ..engine.diagram.reader import Connection, SignalRef, SimSpec, load_diagram

    path = Path(diagram_path)
    parent = load_diagram(path, dict(overrides or {}))
    sub_file = _subdiagram_file(path, name)
    sub = load_diagram(sub_file)
    where = f"{path}: sub-diagram '{name}' ({sub_file.name})"
    if not sub.exposed_outputs:
        raise FmuNotExportable(f"{where} exposes no outputs ('outputs:' section); nothing to export", file=str(path))
    prefix = name + "/"
    specs = [b for b in parent.blocks if b.name.startswith(prefix)]
    inner = {b.name for b in specs}
    conns = [c for c in parent.connections if c.src.block in inner and c.dst.block in inner]

    def port_of(block_name: str, port: str, is_input: bool) -> Port:
        return _exposed_port(specs, block_name, port, is_input, where, path)

    inputs, placeholders, offset = [], [], 0
    for port, targets in sub.exposed_inputs.items():
        refs = [replace(r, block=prefix + r.block) for r in targets]
        ports = [port_of(r.block, r.port, True) for r in refs]
        size = ports[0].size
        unit = next((p.unit for p in ports if p.unit), "")
        ph = f"__input__{port}"
        placeholders.append((ph, offset, size, unit))
        inputs.append(Port(port, size, unit))
        specs.append(replace(specs[0], name=ph, type="constant", params={"value": [0.0] * size},
                             sample_time=None, param_locs={}))
        conns += [Connection(SignalRef(ph, "y"), r, r.loc or specs[0].loc) for r in refs]
        offset += size
    outputs, log = [], []
    for port, ref in sub.exposed_outputs.items():
        ref = replace(ref, block=prefix + ref.block)
        p = port_of(ref.block, ref.port, False)
        outputs.append(Port(port, 1 if ref.index is not None else p.size, p.unit))
        log.append(ref)
    diagram = replace(parent, path=str(sub_file), name=f"{parent.name}/{name}", description=sub.description,
                      sim=SimSpec(duration=1.0, solver=parent.sim.solver, max_step=parent.sim.max_step), blocks=tuple(specs), connections=tuple(conns),
                      log=tuple(log), metrics=(), exposed_inputs={}, exposed_outputs={}, extras={},
                      output_aliases={k: v for k, v in parent.output_aliases.items() if k.startswith(prefix)})
    system = build_system(diagram)

    description = " ".join(sub.description.split())
    return _wrap(system, name, where, str(path), placeholders, offset, tuple(inputs), tuple(outputs),
                 f"sub-diagram {sub_file.name}" + (f": {description}" if description else ""),
                 stop_time=None)


def expose_parameters(system, keys, where: str):
    """Make the parameters ``keys`` (``block.param``) of ``system`` symbols in its blocks.

    Returns ``(specs, symbol)``: FmuParameter fields per parameter (variability ``tunable``
    where the block declares it, ``fixed`` otherwise) and the stacked symbols. The blocks are
    rebuilt as batched runs rebuild them (:mod:`coordsim.engine.batch`: the equations must give
    the numeric block's numbers); a parameter that enters the initial state is refused.
    """
    from ..engine.batch import symbolic_block

    by_block: dict[str, list[str]] = {}
    for key in keys:
        bname, _, pname = str(key).rpartition(".")
        if bname not in system.blocks:
            raise DiagramError(Problem(SourceLocation(where), f"--parameter '{key}': no block '{bname}' "
                                       f"(blocks: {', '.join(sorted(system.blocks))})"))
        by_block.setdefault(bname, []).append(pname)
    specs, syms, offset = [], [], 0
    for bname, names in by_block.items():
        block = system.blocks[bname]
        declared = {p.name: p for p in type(block).PARAMS}
        for pname in names:
            if pname in declared and block.p.get(pname) is not None and changes_initial_state(block, pname):
                raise FmuNotExportable(f"{where}: parameter '{bname}.{pname}' sets the block's initial state, "
                                       "which the FMU computes at export: it cannot be an FMU parameter")
        sym_block, tunables, ss, offset = symbolic_block(system, bname, names, offset)
        system.blocks[bname] = sym_block
        for tn in tunables:
            value = np.asarray(block.p[tn.param], dtype=float)
            shape = (1, 1) if tn.kind == "float" else ((value.size, 1) if tn.kind == "vector" else value.shape)
            d = declared[tn.param]
            specs.append((tn.key, tn.kind, (int(shape[0]), int(shape[1])), tuple(float(v) for v in value.ravel()),
                          "tunable" if d.tunable else "fixed", d.unit, d.doc))
        syms += ss
    return tuple(specs), (ca.vertcat(*syms) if syms else ca.SX(0, 1))


def _wrap(system, name: str, where: str, file: str, placeholders, n_in: int, inputs, outputs,
          description: str, stop_time, parameters=()) -> SubsystemBlock:
    """The engine's tick of ``system`` (inputs from placeholders) as one :class:`SubsystemBlock`."""
    from ..engine.compiler import TickBuilder, SymbolicAlgebra, initial_state, make_layout

    python = sorted(n for n, b in system.blocks.items()
                    if not b.SYMBOLIC or b.HOLDS_RUN_STATE)  # an fmu block calls a loaded FMU
    if python:
        raise FmuNotExportable(f"{where} holds plain-Python or FMU block(s) {', '.join(python)}; only symbolic "
                               "(CasADi) blocks can be exported", file=file)
    sim = system.diagram.sim
    cont = sorted(n for n, b in system.blocks.items() if b.n_cstate)
    if cont and sim.solver != "rk4":
        raise FmuNotExportable(f"{where}: simulation.solver is '{sim.solver}'; an FMU integrates the continuous "
                               f"states of {', '.join(cont)} with the engine's fixed-step RK4 only (solver: rk4, "
                               "max_step for the substeps)", file=file)
    specs, p_sym = expose_parameters(system, parameters, where) if parameters else ((), ca.SX(0, 1))
    U = ca.SX.sym("u", n_in)
    P = ca.vertcat(U, p_sym)
    for ph, off, size, unit in placeholders:
        system.blocks[ph] = Inport(ph, U[off:off + size], unit)
    lay = make_layout(system)
    builder = TickBuilder(system, lay, SymbolicAlgebra(), "rk4", sim.max_step, params=P)
    tick = builder.symbolic_tick()
    if lay.n_w:
        S, k, W = ca.SX.sym("S", lay.n_state), ca.SX.sym("k"), ca.SX.sym("W", lay.n_w)
        S_next, log = tick(S, k, W, P)
        if ca.depends_on(ca.vertcat(S_next, log), W):
            noisy = sorted(n for n, sl in lay.w.items()
                           if ca.depends_on(ca.vertcat(S_next, log), W[sl.start:sl.stop]))
            raise FmuNotExportable(f"{where}: the noise of block(s) {', '.join(noisy)} reaches the equations; "
                                   "only noise-free stochastic blocks are exportable (the engine draws noise up "
                                   "front, an FMU has no such input): set their noise variance to 0", file=file)
    names = layout_state_names(system, lay)
    s0 = initial_state(system, lay)
    return SubsystemBlock(name, tick, inputs, outputs, s0, names, lay.h, description,
                          n_w=lay.n_w, grid_only=lay.n_x > 0, stop_time=stop_time, fmu_parameters=specs)




def _exposed_port(specs, block_name: str, port: str, is_input: bool, where: str, path) -> Port:
    """The port ``block_name.port`` of one of ``specs`` (an exported input or output), built as a
    run would build it; a missing block problem or port is a located error."""
    from ..engine.build import instantiate

    problems: list = []
    spec = next(b for b in specs if b.name == block_name)
    blk = instantiate(spec, problems)
    if blk is None:
        raise DiagramError(problems)
    p = blk.port(port, inputs=is_input)
    if p is None:
        raise FmuNotExportable(f"{where}: block '{block_name}' has no {'input' if is_input else 'output'} "
                               f"'{port}'", file=str(path))
    return p

def layout_state_names(system, lay) -> list[str]:
    """A name for every element of the tick's state vector: ``block.state`` for continuous and
    discrete states, ``block.port.held[i]`` for held outputs (FMU variable names)."""
    names = [""] * lay.n_state
    for bname, sl in lay.x.items():
        sn = system.blocks[bname].state_names()
        for i in range(sl.stop - sl.start):
            names[sl.start + i] = f"{bname}.{sn[i] if i < len(sn) else f'x[{i}]'}"
    for bname, sl in lay.z.items():
        b = system.blocks[bname]
        sn = b.state_names()[b.n_cstate:]
        for i in range(sl.stop - sl.start):
            names[sl.start + i] = f"{bname}.{sn[i] if i < len(sn) else f'z[{i}]'}"
    for (bname, port), sl in lay.held.items():
        for i in range(sl.stop - sl.start):
            names[sl.start + i] = f"{bname}.{port}.held[{i + 1}]"
    return names


def prepare_diagram(diagram_path: str | os.PathLike, overrides: Mapping[str, Any] | None = None,
                    block: str | None = None):
    """Build a diagram file for export with its exposed inputs driven from outside.

    Returns ``(system, placeholders, n_in, inputs, outputs, diagram)``: the built system (the
    placeholders are ``constant`` blocks to be replaced by the input symbols), the
    placeholders ``(name, offset, size, unit)``, the number of input elements, the input and
    output :class:`Port` s. Whole diagram (``block=None``): inputs are the file's exposed
    ``inputs:``, outputs its exposed ``outputs:`` or else its logged signals (named
    ``block.port``, ``block.port[i]`` for one element, 1-based). With ``block``: that block
    alone, each of its input ports an input, each output port an output (same names).
    """
    from ..engine.build import build_system, instantiate
    from ..engine.diagram.reader import Connection, SignalRef, load_diagram

    path = Path(diagram_path)
    diagram = load_diagram(path, dict(overrides or {}))
    where = f"{path}"
    if block is not None:
        spec = next((b for b in diagram.blocks if b.name == block), None)
        if spec is None:
            from ..engine.errors import did_you_mean

            raise DiagramError(Problem(SourceLocation(str(path)), f"--block: no block '{block}'"
                                       + did_you_mean(block, [b.name for b in diagram.blocks])))
        problems: list = []
        blk = instantiate(spec, problems)
        if blk is None:
            raise DiagramError(problems)
        specs, conns = [spec], []
        exposed_in = {p.name: [SignalRef(block, p.name, loc=spec.loc)] for p in blk.input_ports()}
        exposed_out = {p.name: SignalRef(block, p.name, loc=spec.loc) for p in blk.output_ports()}
    else:
        specs, conns = list(diagram.blocks), list(diagram.connections)
        exposed_in, exposed_out = dict(diagram.exposed_inputs), dict(diagram.exposed_outputs)

    def port_of(block_name: str, port: str, is_input: bool) -> Port:
        return _exposed_port(specs, block_name, port, is_input, where, path)

    inputs, placeholders, offset = [], [], 0
    for port, targets in exposed_in.items():
        ports = [port_of(r.block, r.port, True) for r in targets]
        size, unit = ports[0].size, next((p.unit for p in ports if p.unit), "")
        ph = f"__input__{port}"
        placeholders.append((ph, offset, size, unit))
        inputs.append(Port(port, size, unit))
        specs.append(replace(specs[0], name=ph, type="constant", params={"value": [0.0] * size},
                             sample_time=None, param_locs={}))
        conns += [Connection(SignalRef(ph, "y"), r, r.loc or specs[0].loc) for r in targets]
        offset += size
    base = replace(diagram, blocks=tuple(specs), connections=tuple(conns), exposed_inputs={},
                   exposed_outputs={}, metrics=())
    if block is not None and spec.sample_time is None and diagram.sim.dt is None:
        from ..engine.compiler import base_tick

        # a block without a sample time on the grid of the diagram it comes from
        base = replace(base, sim=replace(diagram.sim, dt=base_tick(build_system(diagram))))
    if exposed_out:
        refs = list(exposed_out.items())
    else:
        refs = []
        for ref in build_system(base).log:
            label = f"{ref.block}.{ref.port}" + (f"[{ref.index + 1}]" if ref.index is not None else "")
            refs.append((label, ref))
    outputs, log = [], []
    for label, ref in refs:
        p = port_of(ref.block, ref.port, False)
        outputs.append(Port(label, 1 if ref.index is not None else p.size, p.unit, p.doc))
        log.append(ref)
    system = build_system(replace(base, log=tuple(log)))
    return system, placeholders, offset, tuple(inputs), tuple(outputs), diagram


def diagram_block(diagram_path: str | os.PathLike, overrides: Mapping[str, Any] | None = None,
                  parameters=()) -> SubsystemBlock:
    """A whole diagram file as one :class:`SubsystemBlock` (see the module docstring).

    Inputs: the file's exposed ``inputs:`` (none for a closed loop); outputs: its exposed
    ``outputs:`` if it declares any, else its logged signals (``log:``, default every output
    port), each an output port named ``block.port`` (``block.port[i]`` for one element, 1-based).
    ``parameters``: ``block.param`` names to expose as FMU parameters (:func:`expose_parameters`).
    Raises :class:`~coordsim.engine.errors.DiagramError` for an invalid diagram and
    :class:`FmuNotExportable` for what an FMU cannot carry (see the module docstring).
    """
    path = Path(diagram_path)
    system, placeholders, n_in, inputs, outputs, diagram = prepare_diagram(path, overrides)
    description = " ".join(diagram.description.split())
    return _wrap(system, diagram.name, str(path), str(path), placeholders, n_in, inputs, outputs,
                 f"diagram {path.name}" + (f": {description}" if description else ""),
                 stop_time=float(diagram.sim.duration), parameters=tuple(parameters or ()))
