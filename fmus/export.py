"""Export a discrete symbolic block as a native FMI co-simulation FMU.

Pipeline: :func:`block_tick_function` turns the block into one sample tick (a CasADi
``Function``); :func:`export_fmu` generates C for it with ``casadi.CodeGenerator``, adds the
generic FMI layer of ``fmus/c`` (parametrised by a generated header ``csfmu_model.h``), compiles
everything with the system C compiler (``-O2 -shared -fPIC -fvisibility=hidden``: only the
``fmi2*``/``fmi3*`` symbols are exported) and zips it with a ``modelDescription.xml`` built by
:mod:`coordsim.fmus.model_description`. The FMU needs no Python on the importing side.

Sample-tick semantics (the engine's, design.md §2): at t_k = t0 + k*Ts, y_k = g(z_k, u(t_k)),
then z_{k+1} = F(z_k, u(t_k)); y_k is held until t_{k+1}. The FMU state holds z and the held
outputs, ``z_aug = [z; y_held]``; the tick is

    tick(z_aug, u_1, ..., u_m, t[, p]) -> (z_aug_next, y_1, ..., y_n),   z_aug_next = [F; g]

with ``ctx.k = t / Ts`` and ``ctx.dt = Ts``; ``p`` (present only when parameters are exposed)
stacks the exposed parameters, each flattened row-major.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from .. import __version__
from ..engine.block import Block, Context, Port
from .errors import FmuError, FmuNotExportable

C_DIR = Path(__file__).parent / "c"
SUPPORTED_VERSIONS = ("2.0", "3.0")
_GUID_NAMESPACE = uuid.UUID("6f1c6a52-64c4-4e53-9d4c-3c1d4e0f8a11")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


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
    """What an FMU needs to know about a block's sample tick (sizes, names, start values).

    ``dependencies[i]`` lists the indices (into the stacked inputs) of the scalar inputs the
    i-th scalar output depends on at the same instant; ``feedthrough`` the same per port.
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
    state_units: tuple[str, ...] = field(default=())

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
# the sample tick


def _check_exportable(block: Block) -> float:
    who = f"block '{block.name}' (type '{block.TYPE}')"
    if not isinstance(block, Block):
        raise FmuNotExportable(f"expected a Block, got {type(block).__name__}")
    if not block.SYMBOLIC:
        raise FmuNotExportable(f"{who} is a Python block; only symbolic (CasADi) blocks can be exported as FMUs")
    if block.n_cstate:
        raise FmuNotExportable(
            f"{who} has {block.n_cstate} continuous state(s); only discrete blocks can be exported "
            "(sample the block or export a discretised variant)"
        )
    if block.n_noise:
        raise FmuNotExportable(
            f"{who} draws {block.n_noise} noise value(s) per tick; noise blocks are not exportable "
            "(the engine draws noise up front, an FMU has no such input)"
        )
    ts = block.sample_time
    if ts is None or not np.isfinite(ts) or ts <= 0:
        raise FmuNotExportable(f"{who} needs a positive sample time to be exported, got {ts!r}")
    return float(ts)


def _parameter_specs(block: Block, parameters) -> list[tuple[str, str]]:
    if not parameters:
        return []
    if isinstance(parameters, Mapping):
        items = list(parameters.items())
    elif isinstance(parameters, str):
        items = [(parameters, "tunable")]
    else:
        items = [(name, "tunable") for name in parameters]
    declared = {p.name: p for p in type(block).PARAMS}
    out = []
    for name, variability in items:
        if name not in declared:
            raise FmuNotExportable(
                f"block '{block.name}' (type '{block.TYPE}') has no parameter '{name}' "
                f"(parameters: {', '.join(sorted(declared)) or 'none'})"
            )
        if declared[name].kind not in ("float", "vector", "matrix"):
            raise FmuNotExportable(
                f"parameter '{name}' of block '{block.name}' is of kind '{declared[name].kind}'; "
                "only float, vector and matrix parameters can be FMU parameters"
            )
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
        flats.append(ca.vec(sym_t))
        params.append(FmuParameter(
            name=name, kind=kind, shape=(int(shape[0]), int(shape[1])),
            values=tuple(float(v) for v in np.reshape(value, shape).ravel(order="C")),
            variability=variability, unit=declared[name].unit, doc=declared[name].doc,
        ))
    try:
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
        and sym_block.n_dstate == block.n_dstate
    )
    if not same:
        raise FmuError(f"block '{block.name}': ports or state size change when parameters are symbolic")
    return sym_block, params, ca.vertcat(*flats) if flats else ca.SX(0, 1)


def _column(value: Any, size: int, what: str) -> ca.SX:
    try:
        expr = ca.SX(value)
    except Exception as exc:
        raise FmuError(f"{what}: not a CasADi expression ({type(exc).__name__}: {exc})") from exc
    if expr.numel() != size or (expr.size2() != 1 and expr.size1() != 1):
        raise FmuError(f"{what}: expected a column of {size} elements, got shape {expr.shape}")
    return ca.densify(ca.reshape(expr, size, 1))


def _symbolic_tick(block: Block, ts: float, p_sym: ca.SX, p_given: bool):
    who = f"block '{block.name}' (type '{block.TYPE}')"
    ins, outs = tuple(block.input_ports()), tuple(block.output_ports())
    z = ca.SX.sym("z", block.n_dstate)
    u = {p.name: ca.SX.sym("u_" + p.name, p.size) for p in ins}
    t = ca.SX.sym("t")
    ctx = Context(t=t, k=t / ts, x=ca.SX(0, 1), z=z, u=u, w=ca.SX(0, 1), dt=ts)
    try:
        y = block.outputs(ctx)
        z_next = block.update(ctx) if block.n_dstate else ca.SX(0, 1)
    except FmuError:
        raise
    except Exception as exc:
        raise FmuError(f"{who}: symbolic evaluation failed ({type(exc).__name__}: {exc})") from exc
    missing = [p.name for p in outs if p.name not in y]
    if missing:
        raise FmuError(f"{who}: outputs() returned no value for port(s) {', '.join(missing)}")
    ys = [_column(y[p.name], p.size, f"{who}, output '{p.name}'") for p in outs]
    z_next = _column(z_next, block.n_dstate, f"{who}, update()")
    y_held = ca.SX.sym("y_held", sum(p.size for p in outs))
    z_aug = ca.vertcat(z, y_held)
    z_aug_next = ca.vertcat(z_next, *ys) if ys else z_next
    args = [z_aug, *u.values(), t] + ([p_sym] if p_given else [])
    names_in = ["z_aug", *("u_" + p.name for p in ins), "t"] + (["p"] if p_given else [])
    names_out = ["z_aug_next", *("y_" + p.name for p in outs)]
    try:
        tick = ca.Function(f"tick_{_identifier(block.name)}", args, [z_aug_next, *ys], names_in, names_out)
    except RuntimeError as exc:
        free = "free variables" in str(exc)
        raise FmuError(
            f"{who}: its equations use symbols other than t, z, u"
            + (" (free variables)" if free else "") + f": {str(exc).splitlines()[-1]}"
        ) from exc
    return tick, z_aug, u, t, ys


def block_tick_function(block: Block, parameters=None, input_start: Mapping[str, Any] | None = None):
    """One sample tick of a discrete symbolic block, and what an FMU needs to know about it.

    ``parameters``: names of float/vector/matrix parameters to expose (tunable), or a mapping
    name -> ``"fixed"`` | ``"tunable"``; the block is then rebuilt with CasADi symbols for them
    (its ``setup()`` must accept symbols). ``input_start``: start values of inputs (port ->
    number or list; default 0). Returns ``(tick, metadata)``:
    ``tick(z_aug, u_1..u_m, t[, p]) -> (z_aug_next, y_1..y_n)`` (see module docstring) and a
    :class:`TickMetadata`. Raises :class:`FmuError` for blocks that cannot be exported
    (Python blocks, continuous state, noise, no sample time, non-symbolic equations).
    """
    ts = _check_exportable(block)
    specs = _parameter_specs(block, parameters)
    if specs:
        sym_block, params, p_sym = _symbolic_parameters(block, specs)
    else:
        sym_block, params, p_sym = block, [], ca.SX(0, 1)
    tick, z_aug, u, t, ys = _symbolic_tick(sym_block, ts, p_sym, bool(specs))
    ins, outs = tuple(block.input_ports()), tuple(block.output_ports())

    # feedthrough from the structural Jacobian of the outputs with respect to the inputs
    u_all = ca.vertcat(*u.values()) if u else ca.SX(0, 1)
    y_all = ca.vertcat(*ys) if ys else ca.SX(0, 1)
    sp = ca.jacobian_sparsity(y_all, u_all) if u and ys else None
    deps = [() for _ in range(y_all.numel())]
    if sp is not None:
        rows, cols = sp.get_triplet()
        per_row: dict[int, list[int]] = {}
        for r, c in zip(rows, cols):
            per_row.setdefault(int(r), []).append(int(c))
        deps = [tuple(sorted(per_row.get(i, []))) for i in range(y_all.numel())]
    in_of = [p.name for p in ins for _ in range(p.size)]
    out_of = [p.name for p in outs for _ in range(p.size)]
    feedthrough = frozenset((in_of[c], out_of[r]) for r, cs in enumerate(deps) for c in cs)

    z0 = np.asarray(block.initial_dstate(), dtype=float).reshape(-1)
    if z0.size != block.n_dstate:
        raise FmuError(f"block '{block.name}': initial_dstate() has {z0.size} elements, n_dstate = {block.n_dstate}")
    u_start = _input_start(ins, input_start, block.name)
    p_start = np.array([v for p in params for v in p.values], dtype=float)

    # outputs at t = 0 for the start values: the FMU's outputs after a default initialisation
    y_held0 = np.zeros(sum(p.size for p in outs))
    args = [np.concatenate([z0, y_held0])]
    off = 0
    for p in ins:
        args.append(u_start[off:off + p.size])
        off += p.size
    args.append(0.0)
    if specs:
        args.append(p_start)
    res = tick.call([ca.DM(a) for a in args])
    y_start = np.concatenate([np.asarray(r, dtype=float).reshape(-1) for r in res[1:]]) if outs else np.zeros(0)

    if specs:  # the symbolic-parameter block must reproduce the numeric one
        _check_parameter_block(block, ts, tick, args)

    meta = TickMetadata(
        block_name=block.name,
        block_type=block.TYPE,
        description=getattr(block, "description", "") or _first_line(type(block).__doc__),
        sample_time=ts,
        inputs=ins,
        outputs=outs,
        n_dstate=block.n_dstate,
        state_names=_state_names(block, ins, outs, params),
        z0=z0,
        u_start=u_start,
        y_start=y_start,
        parameters=tuple(params),
        feedthrough=feedthrough,
        dependencies=tuple(deps),
    )
    return tick, meta


def _check_parameter_block(block: Block, ts: float, tick: ca.Function, args) -> None:
    ref, *_ = _symbolic_tick(block, ts, ca.SX(0, 1), False)
    rng = np.random.default_rng(0)
    trial = [np.asarray(a, dtype=float) + 0.1 * rng.standard_normal(np.shape(a)) for a in args[:-1]]
    trial[-1] = np.asarray(0.37 * ts)  # t
    got = tick.call([ca.DM(a) for a in trial] + [ca.DM(args[-1])])
    want = ref.call([ca.DM(a) for a in trial])
    for g, w in zip(got, want):
        g, w = np.asarray(g, dtype=float), np.asarray(w, dtype=float)
        if not np.allclose(g, w, rtol=1e-12, atol=1e-12, equal_nan=True):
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


def _state_names(block: Block, ins, outs, params) -> tuple[str, ...]:
    n = block.n_dstate
    if type(block).state_names is not Block.state_names:
        names = list(block.state_names())[block.n_cstate:]
    else:
        names = ["z"] if n == 1 else [f"z[{i + 1}]" for i in range(n)]
    taken = {p.name for p in (*ins, *outs)} | {p.name for p in params}
    base = {re.split(r"[\[.]", s)[0] for s in names}
    if len(set(names)) != len(names) or base & taken:
        names = [f"state.{s}" for s in names]
    return tuple(names)


def _identifier(name: str) -> str:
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


def _c_string(text: str) -> str:
    out = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ")
    out = re.sub(r"[^\x20-\x7e]", "?", out)
    return '"' + out + '"'


def _c_double(x: float) -> str:
    x = float(x)
    if np.isnan(x):
        return "(0.0/0.0)"
    if np.isinf(x):
        return "(1.0/0.0)" if x > 0 else "(-1.0/0.0)"
    return repr(x)


def element_names(meta: TickMetadata) -> list[str]:
    """FMI 2 scalar names of the elements: outputs | inputs | states | parameters."""
    from .model_description import port_element_names, parameter_element_names

    names = []
    for p in meta.outputs:
        names += port_element_names(p.name, p.size)
    for p in meta.inputs:
        names += port_element_names(p.name, p.size)
    names += list(meta.state_names)
    for p in meta.parameters:
        names += parameter_element_names(p)
    return names


def _model_header(meta: TickMetadata, model_identifier: str, guid: str, extra: str = "") -> str:
    start = np.concatenate([meta.y_start, meta.u_start, meta.z0, meta.p_start])
    names = element_names(meta)
    tunable = [1 if p.variability == "tunable" else 0 for p in meta.parameters for _ in range(p.size)]

    def arr(items):
        return "{" + ", ".join(items) + "}" if items else "{0}"

    lines = [
        "/* Generated by coordsim " + __version__ + " for block " + _c_string(meta.block_name)[1:-1] + ". */",
        "#ifndef CSFMU_MODEL_H",
        "#define CSFMU_MODEL_H",
        f"#define CS_MODEL_IDENTIFIER {_c_string(model_identifier)}",
        f"#define CS_GUID {_c_string(guid)}",
        f"#define CS_NY {meta.ny}",
        f"#define CS_NU {meta.nu}",
        f"#define CS_NZ {meta.n_dstate}",
        f"#define CS_NAUG {meta.n_aug}",
        f"#define CS_NP {meta.np}",
        f"#define CS_SAMPLE_TIME {_c_double(meta.sample_time)}",
        "#if defined(__GNUC__)",
        "#define CS_UNUSED __attribute__((unused))",
        "#else",
        "#define CS_UNUSED",
        "#endif",
        f"static const double CS_START[] CS_UNUSED = {arr([_c_double(v) for v in start])};",
        f"static const char CS_TUNABLE[] CS_UNUSED = {arr([str(v) for v in tunable])};",
        f"static const char *const CS_NAMES[] CS_UNUSED = {arr([_c_string(n) for n in names])};",
        extra,
        "#endif",
        "",
    ]
    return "\n".join(lines)


def _compiler(compiler: str | None) -> str:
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


def _platform(fmi_version: str) -> tuple[str, str]:
    if not sys.platform.startswith("linux"):
        raise FmuError(f"FMU export builds Linux binaries only (this is {sys.platform})")
    import fmpy

    return (fmpy.platform, ".so") if fmi_version == "2.0" else (fmpy.platform_tuple, ".so")


def _compile(cc: str, work: Path, sources: list[Path], out: Path) -> None:
    cmd = [cc, "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=",
           "-I", str(work), "-I", str(C_DIR), "-I", str(fmi_headers_dir()),
           *map(str, sources), "-o", str(out), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise FmuError(f"C compiler {cc!r} failed to run: {exc}", file=str(out)) from exc
    if proc.returncode != 0:
        raise FmuError(
            f"compiling {out.name} failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}", file=str(out)
        )


def _write_zip(path: Path, files: dict[str, bytes]) -> None:
    tmp = path.with_name(path.name + ".part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (stat.S_IFREG | (0o755 if name.endswith(".so") else 0o644)) << 16
            zf.writestr(info, files[name])
    os.replace(tmp, path)


def export_fmu(block: Block, path, fmi_version: str = "2.0", *, parameters=None,
               input_start: Mapping[str, Any] | None = None, model_identifier: str | None = None,
               validate: bool = True, compiler: str | None = None) -> Path:
    """Write ``block`` as a co-simulation FMU (FMI ``"2.0"`` or ``"3.0"``) to ``path``.

    ``parameters``/``input_start``: see :func:`block_tick_function`. ``model_identifier``
    defaults to the block name made a C identifier. With ``validate`` the archive is checked
    with fmpy's validator (problems raise :class:`FmuError`). Returns the path written.
    """
    from . import model_description as md

    fmi_version = str(fmi_version)
    if fmi_version not in SUPPORTED_VERSIONS:
        raise FmuError(f"FMI version {fmi_version!r} is not supported for export (use 2.0 or 3.0)")
    path = Path(path)
    tick, meta = block_tick_function(block, parameters, input_start)
    mid = model_identifier or _identifier(block.name)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", mid):
        raise FmuError(f"model identifier {mid!r} must be a C identifier")
    platform_dir, ext = _platform(fmi_version)
    packed = _packed_tick(tick, meta)
    cc = _compiler(compiler)
    wrapper = "fmi2_cs.c" if fmi_version == "2.0" else "fmi3_cs.c"

    with tempfile.TemporaryDirectory(prefix="coordsim-fmu-") as tmp:
        work = Path(tmp)
        gen = ca.CodeGenerator("csfmu_tick.c", {"with_header": True})
        gen.add(packed)
        gen.generate(str(work) + os.sep)
        tick_c = (work / "csfmu_tick.c").read_bytes()
        build_xml = md.fmi2_model_description if fmi_version == "2.0" else md.fmi3_model_description
        xml_template = build_xml(meta, mid, "@GUID@")
        digest = hashlib.sha256()
        for part in (xml_template.encode(), tick_c, (C_DIR / "csfmu_core.c").read_bytes(),
                     (C_DIR / "csfmu_core.h").read_bytes(), (C_DIR / wrapper).read_bytes(),
                     repr(meta.z0.tolist()).encode(), __version__.encode()):
            digest.update(part)
        guid = "{" + str(uuid.uuid5(_GUID_NAMESPACE, digest.hexdigest())) + "}"
        xml = xml_template.replace("@GUID@", guid)
        extra = md.fmi3_variable_table(meta) if fmi_version == "3.0" else ""
        (work / "csfmu_model.h").write_text(_model_header(meta, mid, guid, extra))
        so = work / (mid + ext)
        _compile(cc, work, [C_DIR / wrapper, C_DIR / "csfmu_core.c", work / "csfmu_tick.c"], so)
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_zip(path, {
            "modelDescription.xml": xml.encode("utf-8"),
            f"binaries/{platform_dir}/{mid}{ext}": so.read_bytes(),
        })

    if validate:
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(path))
        if problems:
            path.unlink(missing_ok=True)
            raise FmuError(f"{path}: the exported FMU fails validation:\n  " + "\n  ".join(problems),
                           file=str(path))
    return path


def export_block(diagram_path_or_block, block_name: str | None, output_path, fmi_version: str = "2.0",
                 **options) -> Path:
    """Export one block as an FMU: the single entry point of ``coordsim export-fmu``.

    ``diagram_path_or_block`` is a diagram file (the block ``block_name`` is built as the
    diagram configures it: parameters, sample time, paths) or a
    :class:`~coordsim.engine.block.Block` (its name must equal ``block_name`` when given);
    ``options`` go to :func:`export_fmu`.
    """
    if isinstance(diagram_path_or_block, Block):
        block = diagram_path_or_block
        if block_name is not None and block.name != block_name:
            raise FmuError(f"block is named '{block.name}', not '{block_name}'")
        return export_fmu(block, output_path, fmi_version, **options)
    if not isinstance(diagram_path_or_block, (str, os.PathLike)):
        raise TypeError(f"export_block expects a diagram path or a Block, got {type(diagram_path_or_block).__name__}")
    from ..engine.build import build_system
    from ..engine.diagram.reader import load_diagram

    system = build_system(load_diagram(diagram_path_or_block))
    if block_name not in system.blocks:
        from difflib import get_close_matches

        from ..engine.errors import DiagramError, Problem, SourceLocation

        hint = get_close_matches(str(block_name), list(system.blocks), n=1)
        raise DiagramError(Problem(
            SourceLocation(str(diagram_path_or_block)),
            f"--block: no block '{block_name}'" + (f" (did you mean '{hint[0]}'?)" if hint else "")
            + f"; blocks: {', '.join(sorted(system.blocks))}"))
    return export_fmu(system.blocks[block_name], output_path, fmi_version, **options)


def export_subsystem(diagram_path, name: str, output_path, fmi_version: str = "2.0",
                     overrides: Mapping[str, Any] | None = None, **options) -> Path:
    """Export sub-diagram block ``name`` of a diagram file as one FMU (``export-fmu --subsystem``).

    The sub-diagram becomes a :class:`~coordsim.fmus.subsystem.SubsystemBlock` (its exposed
    inputs and outputs are the FMU's ports, its sample time the sub-diagram's base tick; see
    :mod:`coordsim.fmus.subsystem`); ``options`` go to :func:`export_fmu`. Continuous
    sub-diagrams are rejected with :class:`FmuError`.
    """
    from .subsystem import subsystem_block

    return export_fmu(subsystem_block(diagram_path, name, overrides), output_path, fmi_version, **options)
