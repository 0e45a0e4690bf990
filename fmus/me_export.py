"""Export a diagram (or one block of it) as an FMI 2.0 or 3.0 model-exchange FMU.

The importer integrates; the FMU gives the right-hand side and the outputs, all from the
engine's own CasADi expressions (:class:`~coordsim.engine.compiler.TickBuilder`):

* derivatives: xdot = f(t, x, D, u), every continuous block's ``derivatives()`` with the
  stateless blocks evaluated at t and every discrete output held (D: the discrete part of the
  engine's state vector, discrete states and held outputs);
* outputs: the logged signals (or the exposed ``outputs:``; for a block: its output ports)
  at t, discrete outputs held;
* time events at t0 + k*h (h the diagram's base tick) when the diagram has discrete blocks:
  at each, every discrete block at its hit computes its outputs from the inputs at that
  instant and updates its state (``fmi2NewDiscreteStates``) -- the engine's tick without the
  integration. The inner blocks see the time counted from the start time;
* ``fmi2GetDirectionalDerivative``: exact forward derivatives (CasADi's algorithmic
  differentiation, ``jtimes``) of derivatives and outputs with respect to continuous states
  and inputs (``providesDirectionalDerivative="true"``);
* ``ModelStructure``: the dependencies of outputs and derivatives on states and inputs from
  the structural Jacobians; outputs and derivatives ``initial="calculated"`` with their
  InitialUnknowns dependencies.

Refused (:class:`~coordsim.fmus.errors.FmuNotExportable`): plain-Python and FMU blocks, noise
that reaches the equations, a computing-delay block whose hold switches inside a tick (the
switch would need state events). FMI 2.0 (fmus/c/fmi2_me.c) and FMI 3.0 (fmus/c/fmi3_me.c, with
``fmi3GetDirectionalDerivative``) over one core (fmus/c/me_core.h).
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import uuid
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping

import casadi as ca
import numpy as np

from .. import __version__
from . import model_description as md
from .errors import FmuNotExportable
from .export import (C_DIR, TickMetadata, GUID_NAMESPACE, c_double_literal, c_string_literal, compile_sources, find_compiler,
                     c_identifier, platform_folder, sparsity_rows, check_with_fmpy, write_fmu_zip)
from .subsystem import Inport, layout_state_names, prepare_diagram


class _NoHits:
    """Mixin for an algebra in which no discrete block is at a hit (outputs between events)."""

    def hit(self, k, n):
        return False


def model_exchange_functions(system, placeholders, n_in: int, where: str):
    """The five CasADi functions of the ME FMU (see fmus/c/fmi2_me.c) and the layout."""
    from ..engine.compiler import TickBuilder, SymbolicAlgebra, make_layout

    python = sorted(n for n, b in system.blocks.items()
                    if not b.SYMBOLIC or b.HOLDS_RUN_STATE)  # an fmu block calls a loaded FMU
    if python:
        raise FmuNotExportable(f"{where} holds plain-Python or FMU block(s) {', '.join(python)}; only symbolic "
                               "(CasADi) blocks can be exported")
    U = ca.SX.sym("u", n_in)
    for ph, off, size, unit in placeholders:
        system.blocks[ph] = Inport(ph, U[off:off + size], unit)
    lay = make_layout(system)
    builder = TickBuilder(system, lay, SymbolicAlgebra(), "rk4", None, params=U)
    if builder.split is not None:
        raise FmuNotExportable(f"{where}: the computing delay of block '{builder.split}' switches its held output "
                               "inside a tick; a model-exchange FMU does not carry that switch (export it as a "
                               "co-simulation FMU)")
    nohit = TickBuilder(system, lay, type("_NoHitAlgebra", (_NoHits, SymbolicAlgebra), {})(), "rk4", None, params=U)
    S = ca.SX.sym("S", lay.n_state)
    t, k = ca.SX.sym("t"), ca.SX.sym("k")
    W = ca.SX.sym("W", lay.n_w)
    x = S[:lay.n_x] if lay.n_x else ca.SX(0, 1)
    xdot = builder._continuous_rhs(t, x, S) if lay.n_x else ca.SX(0, 1)
    vals, _ = nohit.outputs_at(S, t / lay.h, W)
    y = ca.SX(nohit.log_vector(vals))
    vals_k, hits = builder.outputs_at(S, k, W)
    y_k = ca.SX(builder.log_vector(vals_k))
    z_parts, held = builder.updates(S, k, W, vals_k, hits)
    D = ca.vertcat(*z_parts, *held) if (z_parts or held) else ca.SX(0, 1)
    every = ca.vertcat(xdot, y, y_k, D)
    if lay.n_w and ca.depends_on(every, W):
        noisy = sorted(n for n, sl in lay.w.items() if ca.depends_on(every, W[sl.start:sl.stop]))
        raise FmuNotExportable(f"{where}: the noise of block(s) {', '.join(noisy)} reaches the equations; only "
                               "noise-free stochastic blocks are exportable: set their noise variance to 0")
    zero_w = ca.SX.zeros(lay.n_w)
    xdot, y, y_k, D = (ca.substitute(e, W, zero_w) if lay.n_w else e for e in (xdot, y, y_k, D))
    dx, du = ca.SX.sym("dx", lay.n_x), ca.SX.sym("du", n_in)
    known = ca.vertcat(x, U)
    seed = ca.vertcat(dx, du)
    f_all = ca.vertcat(xdot, y)
    fwd = ca.jtimes(f_all, known, seed) if known.numel() and f_all.numel() else ca.SX.zeros(f_all.numel())
    opts = {"cse": True}
    fns = [
        ca.Function("me_deriv", [t, S, U], [ca.densify(xdot)], ["t", "S", "u"], ["xdot"], opts),
        ca.Function("me_out", [t, S, U], [ca.densify(y)], ["t", "S", "u"], ["y"], opts),
        ca.Function("me_pending", [k, S, U], [ca.densify(y_k)], ["k", "S", "u"], ["y"], opts),
        ca.Function("me_event", [k, S, U], [ca.densify(D)], ["k", "S", "u"], ["D"], opts),
        ca.Function("me_fwd", [t, S, U, dx, du], [ca.densify(fwd[:lay.n_x]), ca.densify(fwd[lay.n_x:])],
                    ["t", "S", "u", "dx", "du"], ["dxdot", "dy"], opts),
    ]
    exprs = {"xdot": xdot, "y": y, "y_k": y_k, "S": S, "x": x, "U": U, "t": t, "k": k}
    return fns, lay, exprs


def export_model_exchange(diagram_path, output_path, fmi_version: str = "2.0", block: str | None = None,
                          overrides: Mapping[str, Any] | None = None, model_identifier: str | None = None,
                          validate: bool = True, compiler: str | None = None) -> Path:
    """Write a diagram file (or its block ``block``) as an FMI 2.0 or 3.0 model-exchange FMU.

    Ports: see :func:`coordsim.fmus.subsystem.prepare_diagram`. The DefaultExperiment holds
    the diagram's duration and base tick. Returns the path written.
    """
    from ..engine.compiler import initial_state

    fmi_version = str(fmi_version)
    if fmi_version not in ("2.0", "3.0"):
        raise FmuNotExportable(f"FMI version {fmi_version!r} is not supported for export (use 2.0 or 3.0)")
    path = Path(diagram_path)
    system, placeholders, n_in, inputs, outputs, diagram = prepare_diagram(path, overrides, block)
    where = f"{path}" + (f": block '{block}'" if block else "")
    fns, lay, ex = model_exchange_functions(system, placeholders, n_in, where)
    n_x = lay.n_x
    names = layout_state_names(system, lay)
    s0 = initial_state(system, lay)

    # structure from the structural Jacobians
    y, xdot, U, S, x = ex["y"], ex["xdot"], ex["U"], ex["S"], ex["x"]
    y0 = ca.substitute(ex["y_k"], ex["k"], ca.SX(0))
    meta = TickMetadata(
        block_name=block or diagram.name,
        block_type=system.blocks[block].TYPE if block else "diagram",
        description=(f"model exchange of {path.name}" + (f", block '{block}'" if block else "")
                     + (": " + " ".join(diagram.description.split()) if diagram.description and not block else "")),
        sample_time=lay.h,
        inputs=inputs, outputs=outputs,
        n_dstate=lay.n_state, state_names=tuple(names), z0=s0,
        u_start=np.zeros(n_in), y_start=np.zeros(sum(p.size for p in outputs)),
        parameters=(), feedthrough=frozenset(),
        dependencies=tuple(sparsity_rows(y, U)),
        initial_dependencies=tuple(sparsity_rows(y0, ca.vertcat(U, S))),
        initial_time=tuple(False for _ in range(y.numel())),
        kind="diagram", sampled=True, grid_only=False,
        stop_time=float(diagram.sim.duration), n_cstate=n_x,
        state_dependencies=tuple(sparsity_rows(y, x)),
        der_input_dependencies=tuple(sparsity_rows(xdot, U)),
        der_state_dependencies=tuple(sparsity_rows(xdot, x)),
        der_initial_dependencies=tuple(sparsity_rows(xdot, ca.vertcat(U, S))),
    )
    exact = md.output_initial(meta)
    if any(exact):  # outputs that are constants at t0: their start values
        f0 = ca.Function("y0", [U, S], [y0])
        meta = replace(meta, y_start=np.asarray(f0(np.zeros(n_in), s0), float).ravel())

    mid = model_identifier or c_identifier(block or diagram.name)
    platform_dir, ext = platform_folder(fmi_version)
    cc = find_compiler(compiler)
    wrapper = "fmi2_me.c" if fmi_version == "2.0" else "fmi3_me.c"
    c_files = [wrapper, "me_funcs.c"]
    has_events = bool(lay.ticks)
    with tempfile.TemporaryDirectory(prefix="coordsim-fmu-") as tmp:
        work = Path(tmp)
        gen = ca.CodeGenerator("me_funcs.c", {"with_header": True})
        for f in fns:
            gen.add(f)
        gen.generate(str(work) + os.sep)
        funcs_c = (work / "me_funcs.c").read_bytes()
        if fmi_version == "2.0":
            xml_template = md.fmi2_model_description(meta, mid, "@GUID@", sources=c_files, interface="me")
        else:
            xml_template = md.fmi3_me_model_description(meta, mid, "@GUID@")
        digest = hashlib.sha256()
        for part in (xml_template.encode(), funcs_c, (C_DIR / wrapper).read_bytes(),
                     (C_DIR / "me_core.h").read_bytes(), __version__.encode(),
                     repr(s0.tolist()).encode()):
            digest.update(part)
        guid = "{" + str(uuid.uuid5(GUID_NAMESPACE, digest.hexdigest())) + "}"
        xml = xml_template.replace("@GUID@", guid)
        all_names = md.element_names(meta) + [f"der({names[i]})" for i in range(n_x)]
        start = np.concatenate([meta.y_start, meta.u_start, s0])
        sz = [max(int(getattr(f, a)()) for f in fns) for a in ("sz_arg", "sz_res", "sz_iw", "sz_w")]
        header = "\n".join([
            f"/* Generated by coordsim {__version__}: model exchange of {c_string_literal(str(meta.block_name))[1:-1]}. */",
            "#ifndef ME_MODEL_H", "#define ME_MODEL_H",
            f"#define ME_GUID {c_string_literal(guid)}",
            f"#define ME_NY {meta.ny}", f"#define ME_NU {n_in}", f"#define ME_NX {n_x}", f"#define ME_NS {lay.n_state}",
            f"#define ME_H {c_double_literal(lay.h)}", f"#define ME_HAS_EVENTS {1 if has_events else 0}",
            f"#define ME_SZ_ARG {sz[0]}", f"#define ME_SZ_RES {sz[1]}", f"#define ME_SZ_IW {sz[2]}",
            f"#define ME_SZ_W {sz[3]}",
            "static const double ME_START[] = {" + (", ".join(c_double_literal(v) for v in start) or "0") + "};",
            "static const char *const ME_NAMES[] = {" + (", ".join(c_string_literal(n) for n in all_names) or "0") + "};",
            md.fmi3_me_variable_table(meta) if fmi_version == "3.0" else "",
            "#endif", ""])
        (work / "me_model.h").write_text(header)
        so = work / (mid + ext)
        compile_sources(cc, work, [C_DIR / wrapper, work / "me_funcs.c"], so)
        files = {
            "modelDescription.xml": xml.encode("utf-8"),
            f"binaries/{platform_dir}/{mid}{ext}": so.read_bytes(),
            f"sources/{wrapper}": (C_DIR / wrapper).read_bytes(),
            "sources/me_core.h": (C_DIR / "me_core.h").read_bytes(),
            "sources/me_funcs.c": funcs_c,
            "sources/me_funcs.h": (work / "me_funcs.h").read_bytes(),
            "sources/me_model.h": header.encode(),
        }
        files["sources/README.txt"] = (
            f"Sources of this model-exchange FMU (generated by coordsim {__version__}). Build {mid}{ext} from "
            f"{' '.join(c_files)} with this folder and the FMI {fmi_version} headers on the include path and "
            f"libm, e.g. cc -O2 -shared -fPIC -DCASADI_SYMBOL_EXPORT= -I . -I <fmi-headers> {' '.join(c_files)} "
            f"-o {mid}{ext} -lm\n").encode()
        if fmi_version == "3.0":
            files["sources/buildDescription.xml"] = md.build_description(mid, c_files).encode()
        out = Path(output_path)
        out.parent.mkdir(parents=True, exist_ok=True)
        write_fmu_zip(out, files)
    if validate:
        check_with_fmpy(out)
    return out
