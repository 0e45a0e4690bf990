"""A discrete sub-diagram as one block, for FMU export (``coordsim export-fmu --subsystem``).

:func:`subsystem_block` takes a block of type ``diagram`` of a diagram file, builds the
sub-diagram with the engine (:func:`~coordsim.engine.build.build_system`, the inner blocks
configured exactly as the enclosing diagram configures them: its ``set:`` overrides and
``--set`` overrides included) with each exposed input driven from outside, and wraps the
engine's own symbolic tick (:class:`~coordsim.engine.compiler.TickBuilder`) into a
:class:`SubsystemBlock`: a discrete block whose ports are the sub-diagram's exposed
``inputs``/``outputs`` and whose state is the sub-diagram's state vector plus a tick counter.

Semantics (the engine's, design.md §2): the block's sample time is the sub-diagram's base tick
h (the greatest common divisor of its sample times). At its k-th hit, t_k = t0 + k h, the inner
blocks see the tick index k and the time k h counted from the start (as in a run of the
diagram from t = 0); each inner discrete block acts at its own hits (k a multiple of Ts/h),
stateless blocks without a sample time are evaluated at every tick, and the exposed outputs
are the inner outputs at t_k for the exposed inputs at t_k, held until t_{k+1}. Only
sub-diagrams without continuous state, noise and plain-Python blocks can be exported.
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
from .errors import FmuError, FmuNotExportable


class _Inport(Block):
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

    def __init__(self, name: str, tick: ca.Function, inputs: tuple[Port, ...], outputs: tuple[Port, ...],
                 s0: np.ndarray, state_names: list[str], sample_time: float, description: str = ""):
        self._tick, self._in, self._out = tick, inputs, outputs
        self._s0, self._names, self.description = np.asarray(s0, float), list(state_names), description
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

    def _eval(self, ctx):
        n = self._s0.size
        u = [ctx.u[p.name] for p in self._in]
        P = ca.vertcat(*u) if u else ca.DM.zeros(0, 1)
        S, k = ctx.z[:n], ctx.z[n]
        return self._tick(S, k, ca.DM.zeros(0, 1), P)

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
    or the sub-diagram is invalid, and :class:`FmuError` when the sub-diagram has continuous
    state, draws noise or holds plain-Python blocks.
    """
    from ..engine.build import build_system, instantiate
    from ..engine.compiler import TickBuilder, _Algebra, initial_state, make_layout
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
        problems: list = []
        spec = next(b for b in specs if b.name == block_name)
        blk = instantiate(spec, problems)
        if blk is None:
            raise DiagramError(problems)
        p = blk.port(port, inputs=is_input)
        if p is None:
            kind = "input" if is_input else "output"
            raise FmuNotExportable(f"{where}: block '{block_name}' has no {kind} '{port}'", file=str(path))
        return p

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
                      sim=SimSpec(duration=1.0), blocks=tuple(specs), connections=tuple(conns),
                      log=tuple(log), metrics=(), exposed_inputs={}, exposed_outputs={}, extras={},
                      output_aliases={k: v for k, v in parent.output_aliases.items() if k.startswith(prefix)})
    system = build_system(diagram)

    python = sorted(n for n, b in system.blocks.items() if not b.SYMBOLIC)
    if python:
        raise FmuNotExportable(f"{where} holds plain-Python block(s) {', '.join(python)}; only symbolic (CasADi) "
                       "blocks can be exported", file=str(path))
    cont = sorted(n for n, b in system.blocks.items() if b.n_cstate)
    if cont:
        raise FmuNotExportable(f"{where} is continuous: block(s) {', '.join(cont)} have continuous state; only discrete "
                       "sub-diagrams (no continuous state) can be exported as an FMU -- export the discrete part, "
                       "or discretise the plant", file=str(path))
    noisy = sorted(n for n, b in system.blocks.items() if b.n_noise)
    if noisy:
        raise FmuNotExportable(f"{where}: block(s) {', '.join(noisy)} draw noise; noise blocks are not exportable "
                       "(the engine draws noise up front, an FMU has no such input)", file=str(path))

    P = ca.SX.sym("u", offset)
    for ph, off, size, unit in placeholders:
        system.blocks[ph] = _Inport(ph, P[off:off + size], unit)
    lay = make_layout(system)
    builder = TickBuilder(system, lay, _Algebra(), "rk4", None, params=P)
    tick = builder.symbolic_tick()
    names = [""] * (lay.n_z + lay.n_held)
    for bname, sl in lay.z.items():
        b = system.blocks[bname]
        sn = b.state_names()[b.n_cstate:]
        for i in range(sl.stop - sl.start):
            names[sl.start + i] = f"{bname}.{sn[i] if i < len(sn) else f'z[{i}]'}"
    for (bname, port), sl in lay.held.items():
        for i in range(sl.stop - sl.start):
            names[sl.start + i] = f"{bname}.{port}.held[{i + 1}]"
    s0 = initial_state(system, lay)
    description = " ".join(sub.description.split())
    return SubsystemBlock(name, tick, tuple(inputs), tuple(outputs), s0, names, lay.h,
                          f"sub-diagram {sub_file.name}" + (f": {description}" if description else ""))
