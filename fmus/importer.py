"""Run an FMU (FMI 2.0 / 3.0, co-simulation or model exchange) through fmpy: the machinery of
the ``fmu`` block.

:func:`inspect_fmu` checks the archive (:mod:`coordsim.fmus.archive`) and its model
description and derives the ports: scalar variables ``y[1]`` ... ``y[n]`` form a vector port
``y`` of size n, an FMI 3 array variable a port of its total size; feedthrough comes from
``ModelStructure/Outputs`` (no ``dependencies`` attribute means "depends on every input").
:class:`FmuRunner` extracts the archive into a private temporary folder, instantiates the
FMU, sets and reads all values of a step with one call per variable type, and turns every
failed FMI call into an :class:`~coordsim.fmus.errors.FmuError` naming the file, the FMI
function, its status and the FMU's last log messages.

A model-exchange FMU is integrated by the runner itself (:meth:`FmuRunner.do_step` has the
same meaning for both interfaces: advance from t to t + h with the inputs held). The loop is
fmpy's own ``simulateME`` loop, restricted to one communication step: integrate to the next
stop (the step's end or the FMU's next time event), with fmpy's CVode (``fmpy.sundials``,
BDF, root finding on the event indicators) or a fixed-step RK4 that locates sign changes of
the event indicators by bisection; call ``completedIntegratorStep`` when the FMU needs it; at
a time, state or step event enter event mode, iterate ``newDiscreteStates`` /
``updateDiscreteStates`` until no new discrete states are needed, return to continuous-time
mode and restart the integrator. A change of any input value is an input event: the inputs
are set in event mode, followed by the same event iteration.
"""
from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import subprocess
import zipfile
import xml.etree.ElementTree as ET
from collections import deque
from contextlib import contextmanager
from functools import lru_cache
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import archive
from .archive import ArchiveLimits
from ..engine.errors import ParameterError, did_you_mean
from .errors import FmuArchiveError, FmuError, status_name

_NUMERIC_2 = {"Real", "Integer", "Enumeration", "Boolean"}
CO_SIMULATION, MODEL_EXCHANGE = "co-simulation", "model-exchange"
INTERFACES = ("auto", CO_SIMULATION, MODEL_EXCHANGE)
SOLVERS = ("cvode", "rk4")
_NUMERIC_3 = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
              "UInt64", "Boolean", "Enumeration"}


class FmuTerminated(Exception):
    """The FMU requested the end of the simulation at ``time`` [s] (not an error): FMI 2
    ``fmi2Discard`` with ``fmi2Terminated``, FMI 3 ``terminateSimulation``, or model exchange's
    terminate flags. ``reason`` says which call said so."""

    def __init__(self, time: float, reason: str):
        self.time, self.reason = float(time), reason
        super().__init__(f"the FMU requested termination at t = {self.time:.17g} s ({reason})")


@dataclass(frozen=True)
class FmuSignal:
    """A port made of FMU variables: ``segments`` are (type, value reference, count)."""

    name: str
    size: int
    unit: str
    segments: tuple[tuple[str, int, int], ...]
    start: tuple[float, ...]
    variables: tuple[str, ...] = ()  # the FMU variables in element order


@dataclass(frozen=True)
class FmuInfo:
    """What a checked FMU offers: version, ports, feedthrough, default step, variables."""

    file: str
    fmi_version: str
    model_name: str
    guid: str
    model_identifier: str
    binary: str
    inputs: tuple[FmuSignal, ...]
    outputs: tuple[FmuSignal, ...]
    feedthrough: frozenset[tuple[str, str]]
    default_step: float | None
    settable: Mapping[str, tuple[str, int, int]] = field(repr=False)  # name -> (type, vr, count)
    model_description: Any = field(repr=False, compare=False, default=None)
    interface: str = CO_SIMULATION  # the interface used: co-simulation | model-exchange
    n_states: int = 0  # model exchange: continuous states
    n_event_indicators: int = 0  # model exchange: event indicators
    needs_completed_integrator_step: bool = False  # model exchange
    archive: str = ""  # the archive extracted at start: ``file``, or its cached copy with a compiled binary
    compiled_from_sources: bool = False  # the binary was built from the FMU's sources/ on import

    @property
    def major(self) -> int:
        return 3 if self.fmi_version.startswith("3") else 2


def _platform(major: int) -> str:
    import fmpy

    return fmpy.platform if major == 2 else fmpy.platform_tuple


def _group_ports(variables, file: str) -> list[tuple[str, list]]:
    """[(port name, [variables in element order])]: ``a[1]..a[n]`` grouped into port ``a``."""
    groups: dict[str, dict[int, Any]] = {}
    order: list[str] = []
    singles: dict[str, Any] = {}
    for v in variables:
        m = re.fullmatch(r"(.+)\[(\d+)\]", v.name)
        if m and not getattr(v, "dimensions", None):
            base, idx = m.group(1), int(m.group(2))
            if base not in groups:
                groups[base] = {}
                order.append(base)
            groups[base][idx] = v
        else:
            singles[v.name] = v
            order.append(v.name)
    out = []
    for name in order:
        if name in singles and name not in groups:
            out.append((name, [singles[name]]))
            continue
        members = groups[name]
        if sorted(members) == list(range(1, len(members) + 1)) and name not in singles:
            out.append((name, [members[i] for i in sorted(members)]))
        else:  # not a clean 1..n run: keep the scalars as they are
            out.extend((members[i].name, [members[i]]) for i in sorted(members))
            if name in singles:
                out.append((name, [singles[name]]))
    return out


def _start_values(v, count: int) -> list[float]:
    start = v.start
    if start is None:
        return [0.0] * count
    if isinstance(start, str):
        parts = start.split()
    elif isinstance(start, (list, tuple)):
        parts = list(start)
    else:
        parts = [start]
    vals = []
    for s in parts:
        if isinstance(s, str) and s.lower() in ("true", "false"):
            vals.append(1.0 if s.lower() == "true" else 0.0)
        else:
            try:
                vals.append(float(s))
            except (TypeError, ValueError):
                vals.append(0.0)
    if len(vals) == 1 and count > 1:
        vals = vals * count
    return (vals + [0.0] * count)[:count]


def _count(v) -> int:
    shape = getattr(v, "shape", None) or ()
    return int(np.prod(shape)) if shape else 1


def _signals(variables, major: int, file: str, causality: str) -> list[FmuSignal]:
    numeric = _NUMERIC_2 if major == 2 else _NUMERIC_3
    # String, Binary and Clock variables are not ports (inputs keep their start values, which
    # start_values may set)
    usable = [v for v in variables if v.type in numeric]
    out = []
    for name, vs in _group_ports(usable, file):
        out.append(_signal(name, vs))
    return out


def _signal(name: str, vs) -> FmuSignal:
    segs, start = [], []
    for v in vs:
        n = _count(v)
        segs.append((v.type, int(v.valueReference), n))
        start += _start_values(v, n)
    unit = next((v.unit for v in vs if v.unit), "") or ""
    return FmuSignal(name, sum(s[2] for s in segs), unit, tuple(segs), tuple(start), tuple(v.name for v in vs))


def _check_xml(data: bytes, file: str) -> None:
    archive.refuse_dtd(data, file)  # on the decoded document: any encoding, any position


def _choose_interface(md, interface: str, file: str) -> str:
    offered = [name for name, there in ((CO_SIMULATION, md.coSimulation), (MODEL_EXCHANGE, md.modelExchange))
               if there is not None]
    if interface not in INTERFACES:
        raise FmuArchiveError(f"{file}: interface must be one of {', '.join(INTERFACES)}, got {interface!r}",
                              file, param="interface")
    if not offered:
        raise FmuArchiveError(f"{file}: no CoSimulation or ModelExchange interface in modelDescription.xml", file)
    if interface == "auto":
        return offered[0]  # co-simulation when offered
    if interface not in offered:
        xml = {CO_SIMULATION: "CoSimulation", MODEL_EXCHANGE: "ModelExchange"}
        raise FmuArchiveError(f"{file}: the FMU has no {xml[interface]} interface (it offers "
                              f"{', '.join(xml[o] for o in offered)})", file, param="interface")
    return interface


def inspect_fmu(path: str | os.PathLike, limits: ArchiveLimits = ArchiveLimits(),
                interface: str = "auto", ports: Mapping[str, Any] | None = None) -> FmuInfo:
    """Check an FMU archive and its model description; return its :class:`FmuInfo`.

    ``interface``: ``"auto"`` (co-simulation when the FMU offers it, else model exchange),
    ``"co-simulation"`` or ``"model-exchange"``. ``ports``: port name -> FMU variable name (or
    a list of names, one vector port in that element order), see :func:`_mapped_ports`.
    A source-only FMU (no binary for this platform, C sources in ``sources/``) is compiled
    once, see :func:`compiled_archive`. Raises :class:`FmuArchiveError` for unsafe members, a
    missing or unparsable model description, unsupported FMI versions, a missing interface,
    missing or wrong-platform binaries without sources, and sources that do not compile;
    :class:`ParameterError` (parameter ``ports``) for a bad port table.
    """
    from fmpy import read_model_description

    file = str(path)
    infos = archive.check_members(file, limits)
    names = {i.orig_filename for i in infos}
    if "modelDescription.xml" not in names:
        raise FmuArchiveError(f"{file}: no modelDescription.xml in the archive; not an FMU", file)
    data = archive.read_member(file, "modelDescription.xml", limits)
    _check_xml(data, file)
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise FmuArchiveError(f"{file}: modelDescription.xml is not well-formed XML ({exc})", file) from exc
    version = str(root.get("fmiVersion"))
    if root.tag != "fmiModelDescription":
        raise FmuArchiveError(f"{file}: modelDescription.xml has root <{root.tag}>, not <fmiModelDescription>", file)
    if version != "2.0" and not version.startswith("3."):
        raise FmuArchiveError(f"{file}: unsupported FMI version {version}; supported: 2.0, 3.0", file)
    try:
        md = read_model_description(file, validate=False)
    except Exception as exc:
        raise FmuArchiveError(f"{file}: cannot read modelDescription.xml ({type(exc).__name__}: {exc})", file) from exc
    major = 3 if version.startswith("3.") else 2
    kind = _choose_interface(md, interface, file)
    mid = (md.coSimulation if kind == CO_SIMULATION else md.modelExchange).modelIdentifier or ""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", mid):
        raise FmuArchiveError(f"{file}: modelIdentifier {mid!r} is not a valid identifier", file)
    plat = _platform(major)
    binary = f"binaries/{plat}/{mid}.so"
    run_archive, compiled = file, False
    if binary not in names:
        if any(n.startswith("sources/") and n.endswith((".c", ".cpp", ".cc")) for n in names):
            run_archive, compiled = str(compiled_archive(file, md, mid, binary, limits)), True
        else:
            found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                            and not n.endswith("/")})
            raise FmuArchiveError(
                f"{file}: no binary for {plat} ({binary} is missing) and no C sources to build one from; "
                f"the archive has binaries for: {', '.join(found) if found else 'none'}", file)
    head = archive.read_head(run_archive, binary, 64)
    ok, what = archive.describe_binary(head)
    if not ok:
        raise FmuArchiveError(
            f"{file}: {binary} is a {what}, not a 64-bit shared library for {archive.host_machine()} Linux "
            "(wrong-platform binary)", file)

    variables = [v for v in md.modelVariables if getattr(v, "alias", None) is None]
    mapped_in, mapped_out, taken = _mapped_ports(md.modelVariables, ports or {}, major, file)
    inputs = mapped_in + [s for s in _signals([v for v in variables if v.causality == "input" and v.name not in taken],
                                               major, file, "input")]
    outputs = mapped_out + [s for s in _signals([v for v in variables if v.causality == "output"
                                                 and v.name not in taken], major, file, "output")]
    names_used: dict[str, str] = {}
    for sig in inputs + outputs:
        if sig.name in names_used:
            raise ParameterError(f"parameter 'ports': port '{sig.name}' of FMU {file} would be both "
                                 f"{names_used[sig.name]} and {', '.join(sig.variables)}: choose another name", "ports")
        names_used[sig.name] = ", ".join(sig.variables)
    # FMI 2 value references are unique per type only: key variables by (type, vr)
    in_port = {(t, vr): s.name for s in inputs for t, vr, _ in s.segments}
    out_port = {(t, vr): s.name for s in outputs for t, vr, _ in s.segments}
    feed = set()
    listed = set()
    for unknown in md.outputs:
        v = unknown.variable
        key = (v.type, int(v.valueReference)) if v is not None else None
        if key not in out_port:
            continue
        out = out_port[key]
        listed.add(key)
        if unknown.dependencies is None:
            feed |= {(s.name, out) for s in inputs}
        else:
            for d in unknown.dependencies:
                dkey = (d.type, int(d.valueReference))
                if dkey in in_port:
                    feed.add((in_port[dkey], out))
    for sig in outputs:  # outputs missing from ModelStructure: assume they depend on every input
        for t, vr, _ in sig.segments:
            if (t, vr) not in listed:
                feed |= {(s.name, sig.name) for s in inputs}

    settable = {}
    # continuous states (model exchange) may be outputs too; their initial values are settable
    states = {d.derivative.name for d in md.modelVariables if getattr(d, "derivative", None) is not None}
    for v in variables:
        if v.causality in ("independent", "calculatedParameter"):
            continue  # never set by the importer
        if v.causality == "output" and not (kind == MODEL_EXCHANGE and v.name in states):
            continue
        if v.causality in ("parameter", "structuralParameter", "input") or v.initial in ("exact", "approx"):
            if v.variability != "constant" and v.type in (_NUMERIC_2 | _NUMERIC_3 | {"String"}):
                settable[v.name] = (v.type, int(v.valueReference), _count(v))
    step = md.defaultExperiment.stepSize if md.defaultExperiment is not None else None
    return FmuInfo(
        file=file, fmi_version=version, model_name=md.modelName or mid, guid=md.guid or "",
        model_identifier=mid, binary=binary, inputs=tuple(inputs), outputs=tuple(outputs),
        feedthrough=frozenset(feed), default_step=float(step) if step else None,
        settable=settable, model_description=md, interface=kind,
        n_states=int(md.numberOfContinuousStates or 0) if kind == MODEL_EXCHANGE else 0,
        n_event_indicators=int(md.numberOfEventIndicators or 0) if kind == MODEL_EXCHANGE else 0,
        needs_completed_integrator_step=bool(kind == MODEL_EXCHANGE and md.modelExchange.needsCompletedIntegratorStep),
        archive=run_archive, compiled_from_sources=compiled,
    )


def _mapped_ports(all_variables, ports: Mapping[str, Any], major: int, file: str):
    """The ports of a ``ports:`` table: port name -> an FMU variable name, or a list of names
    (one vector port, elements in that order); or a list of variable names, each a port of
    its own name (``fmu."mass.v"`` in a diagram). Inputs make an input port; any other variable
    with a numeric value (an output, or a local, parameter or state the FMU computes) makes an
    output port, read like an output after every step. Returns (input ports, output ports,
    the names of the variables taken)."""
    if isinstance(ports, (list, tuple)) and all(isinstance(n, str) for n in ports):
        ports = {n: n for n in ports}  # exposed under the FMU's own names
    elif not isinstance(ports, Mapping):
        raise ParameterError("parameter 'ports' expects a mapping port name -> FMU variable name(s), or a list "
                             "of variable names exposed under their own names", "ports")
    own = {n for n, spec in ports.items() if spec == n}
    numeric = _NUMERIC_2 if major == 2 else _NUMERIC_3
    by_name = {v.name: v for v in all_variables}
    ins, outs, taken = [], [], set()
    for port, spec in ports.items():
        port = str(port)
        if port not in own and not re.fullmatch(r"[A-Za-z_]\w*", port):
            raise ParameterError(f"parameter 'ports': port name '{port}' is not an identifier (letters, digits, "
                                 "'_'); quote the FMU's own name in connections instead (fmu.\"a.b\")", "ports")
        names = [spec] if isinstance(spec, str) else list(spec) if isinstance(spec, (list, tuple)) else None
        if not names or not all(isinstance(n, str) for n in names):
            raise ParameterError(f"parameter 'ports': '{port}' must name an FMU variable or list of them, "
                                 f"got {spec!r}", "ports")
        vs = []
        for n in names:
            v = by_name.get(n)
            if v is None:

                raise ParameterError(f"parameter 'ports': FMU {file} has no variable '{n}'"
                                     + did_you_mean(n, list(by_name)), "ports")
            if v.type not in numeric:
                raise ParameterError(f"parameter 'ports': '{n}' is a {v.type} variable; ports carry numbers", "ports")
            if n in taken:
                raise ParameterError(f"parameter 'ports': variable '{n}' is mapped twice", "ports")
            taken.add(n)
            vs.append(v)
        kinds = {v.causality == "input" for v in vs}
        if len(kinds) > 1:
            raise ParameterError(f"parameter 'ports': '{port}' mixes inputs and other variables", "ports")
        (ins if kinds == {True} else outs).append(_signal(port, vs))
    return ins, outs, taken


def fmu_cache_dir() -> Path:
    """The compile cache (checked: this user's, writable by nobody else; engine/toolchain.py)."""
    from ..engine.toolchain import cache_dir

    return cache_dir()


def compiled_archive(file: str, md, mid: str, binary: str, limits: ArchiveLimits = ArchiveLimits()) -> Path:
    """A copy of a source-only FMU with a binary for this platform, built from its ``sources/``.

    The sources are those of the FMU's build description (FMI 3 ``sources/buildDescription.xml``,
    FMI 2 ``<SourceFiles>``; without one, every ``sources/*.c``), compiled with the system C
    compiler (``cc -O2 -shared -fPIC``, include folders ``sources/``, the build description's
    own and fmpy's FMI headers, its preprocessor definitions) into ``binary``. The user's file is
    never written: the copy lives in the compile cache (``$COORDSIM_CACHE_DIR``, else
    ``$TMPDIR/coordsim-native-<uid>``) under the hash of the FMU's bytes, the compiler and the
    flags, so a second import loads it without compiling. Raises :class:`FmuArchiveError` when no
    compiler is found or the sources do not compile (with the compiler's last messages).
    """
    import fmpy

    from ..engine.toolchain import cached_library, compiler, store_library

    cc = compiler()
    if not cc:
        raise FmuArchiveError(f"{file}: the FMU has sources only (no {binary}) and no C compiler (cc/gcc) was found "
                              "to build it", file)
    headers = Path(fmpy.__file__).parent / "c-code"
    flags = ["-O2", "-shared", "-fPIC"]
    digest = hashlib.sha256(Path(file).read_bytes() + f"|{cc}|{' '.join(flags)}|{binary}".encode()).hexdigest()[:24]
    cache = fmu_cache_dir()
    target = cache / f"fmu_{digest}.fmu"
    if cached_library(target)[0]:  # only an entry whose checksum still matches
        return target
    work = archive.private_tempdir("coordsim-fmu-build-")
    try:
        (work / "fmu").mkdir(mode=0o700)
        archive.extract(file, work / "fmu", limits)
        src = work / "fmu" / "sources"
        configs = [c for c in md.buildConfigurations if not c.modelIdentifier or c.modelIdentifier == mid]
        files, includes, defines = [], [src], []
        for fs in (configs[0].sourceFileSets if configs else []):
            files += [src / f for f in fs.sourceFiles if f.endswith((".c", ".cpp", ".cc"))]
            includes += [src / d for d in fs.includeDirectories]
            defines += [f"-D{d.name}" + (f"={d.value}" if d.value is not None else "") for d in fs.preprocessorDefinitions]
        if not files:
            files = sorted(src.glob("*.c"))
        for f in files:
            if not f.is_file():
                raise FmuArchiveError(f"{file}: the build description lists sources/{f.relative_to(src)}, which the "
                                      "archive does not contain", file)
        out = work / f"{mid}.so"
        cmd = [cc, *flags, *defines, *(f"-I{d}" for d in includes), f"-I{headers}",
               *map(str, files), "-o", str(out), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FmuArchiveError(f"{file}: building {binary} from the FMU's sources failed: "
                                  f"{proc.stderr.strip()[-1500:]}", file)
        copy = work / "compiled.fmu"
        shutil.copyfile(file, copy)
        with zipfile.ZipFile(copy, "a") as zf:
            zf.write(out, binary)
        store_library(copy, target)  # with its checksum; never half-written
        return target
    finally:
        archive.remove_tree(work)


def remove_stale_extractions(folder: str | os.PathLike | None = None) -> list[Path]:
    """Remove the FMU extraction folders (``coordsim-fmu-<pid>-*`` in ``folder``, default the
    temporary folder) of processes of this user that no longer exist: those of a run that
    crashed (a segmentation fault or SIGKILL runs no cleanup). Each run's own folder is removed
    at :meth:`FmuRunner.stop` on every other way out (an error, Ctrl-C, SIGTERM). Returns what
    was removed."""
    from ..engine.isolation import remove_orphan_folders

    return remove_orphan_folders("coordsim-fmu-", folder)


@lru_cache(maxsize=None)
def _fmi_call_exception():
    from fmpy.fmi1 import FMICallException

    return FMICallException


def value_kind(fmi_type: str, major: int) -> str:
    """The fmpy getter/setter suffix for a variable type."""
    if fmi_type == "Enumeration":
        return "Int64" if major == 3 else "Integer"
    return fmi_type


class _IO:
    """All values of a set of signals, grouped by type: one get/set call per type."""

    def __init__(self, signals, major: int):
        self.signals = signals
        self.major = major
        self.groups: dict[str, tuple[list[int], int]] = {}
        self.slices: dict[str, list[tuple[str, int, int]]] = {}
        offsets: dict[str, int] = {}
        for sig in signals:
            sl = []
            for t, vr, n in sig.segments:
                kind = value_kind(t, major)
                vrs, total = self.groups.get(kind, ([], 0))
                vrs.append(vr)
                self.groups[kind] = (vrs, total + n)
                sl.append((kind, offsets.get(kind, 0), n))
                offsets[kind] = offsets.get(kind, 0) + n
            self.slices[sig.name] = sl
        # positions, in the signals' values stacked in order, of each type's values in its call
        pos, where = 0, {k: np.zeros(total, dtype=int) for k, (_, total) in self.groups.items()}
        for sig in signals:
            for kind, off, n in self.slices[sig.name]:
                where[kind][off:off + n] = np.arange(pos, pos + n)
                pos += n
        self.take: dict[str, np.ndarray] = where


class FmuRunner:
    """One instance of an FMU during a run (extracted, instantiated, stepped, freed).

    Model exchange only: ``solver`` (``"cvode"`` or ``"rk4"``), ``rel_tol`` (CVode's relative
    tolerance; absolute tolerances are the states' nominal values times it) and ``max_step``
    [s] (CVode: largest internal step, None = unbounded; RK4: largest step, each integration
    interval split evenly, None = each interval in one step).
    """

    def __init__(self, info: FmuInfo, instance_name: str, limits: ArchiveLimits = ArchiveLimits(),
                 log_lines: int = 20, *, solver: str = "cvode", rel_tol: float = 1e-6,
                 max_step: float | None = None):
        if solver not in SOLVERS:
            raise FmuError(f"{info.file}: solver must be one of {', '.join(SOLVERS)}, got {solver!r}", file=info.file)
        self.solver_name, self.rel_tol, self.max_step = solver, float(rel_tol), max_step
        self.me = info.interface == MODEL_EXCHANGE
        self.integrator = None
        self.next_event_time: float | None = None
        self._pending_error: BaseException | None = None  # raised by an accessor the solver called
        self.info = info
        self.instance_name = instance_name or info.model_identifier
        self.limits = limits
        self.log: deque[str] = deque(maxlen=log_lines)
        self.dir: Path | None = None
        self.slave = None
        self.initialized = False
        self.in_initialization = False
        self.failed = False
        self.time = None
        self._in = _IO(info.inputs, info.major)
        self._last_inputs: dict[str, list] = {}  # values last set, per type (skip identical calls)
        self._last_flat: np.ndarray | None = None  # all input values last set, stacked
        self._in_names = [sig.name for sig in info.inputs]
        self._out = _IO(info.outputs, info.major)
        self._bufs: dict = {}  # (get|set, kind) -> value references, buffer, pointer, FMI function
        self._in_float = self._out_float = None  # see _prepare_fast_io
        self._last_key = None
        self._do_step = None
        self._major3 = info.major == 3

    # -- messages -----------------------------------------------------------------------------
    def _record(self, status: int, category, message) -> None:
        def text(x):
            return x.decode("utf-8", "replace") if isinstance(x, bytes) else str(x or "")

        self.log.append(f"[{status_name(status, self.info.fmi_version)}] {text(message)}")

    def _fail(self, function: str, status: int | None, detail: str = "") -> FmuError:
        self.failed = True
        st = status_name(status, self.info.fmi_version) if status is not None else None
        head = f"{self.info.file}: {function}"
        head += f" returned {st}" if st else " failed"
        if detail:
            head += f" ({detail})"
        if self.log:
            head += "; FMU log: " + " | ".join(self.log)
        return FmuError(head, file=self.info.file, function=function, status=st)

    def _call(self, method: str, *args, **kw):
        if self.slave is None:
            raise FmuError(f"{self.info.file}: FMU instance '{self.instance_name}' is not running", file=self.info.file)
        try:
            return getattr(self.slave, method)(*args, **kw)
        except _fmi_call_exception() as exc:
            raise self._fail(exc.function, exc.status) from None

    # -- lifecycle ----------------------------------------------------------------------------
    def start(self, t0: float, start_values: Mapping[str, Any] | None = None, *, initialize: bool = True) -> None:
        """Extract, load, instantiate, apply start values and enter initialisation at ``t0``;
        with ``initialize`` also leave it (:meth:`exit_initialization`). Without, the FMU stays in
        initialisation mode: inputs set there (:meth:`set_inputs`) are those it initialises
        with, outputs read there (:meth:`get_outputs`) are its initial values, and the first
        :meth:`do_step` or an explicit :meth:`exit_initialization` leaves it."""
        info = self.info
        remove_stale_extractions()
        self.dir = archive.private_tempdir(prefix=f"coordsim-fmu-{os.getpid()}-")
        try:
            archive.extract(info.archive or info.file, self.dir, self.limits)
            try:
                if info.major == 2:
                    from fmpy.fmi2 import FMU2Model, FMU2Slave

                    cls = FMU2Model if self.me else FMU2Slave
                else:
                    from fmpy.fmi3 import FMU3Model, FMU3Slave

                    cls = FMU3Model if self.me else FMU3Slave
                self.slave = cls(guid=info.guid, unzipDirectory=str(self.dir),
                                 modelIdentifier=info.model_identifier, instanceName=self.instance_name)
            except Exception as exc:
                raise FmuError(f"{info.file}: cannot load {info.binary} ({exc})", file=info.file) from exc
            self._instantiate()
            self._prepare_fast_io()
            if info.major == 2:
                self._call("setupExperiment", startTime=float(t0))
            self._apply_start_values(start_values or {})
            if info.major == 2:
                self._call("enterInitializationMode")
            else:
                self._call("enterInitializationMode", startTime=float(t0))
            self.time = float(t0)
            self.in_initialization = True
            if initialize:
                self.exit_initialization()
        except BaseException:
            self.stop()
            raise

    def exit_initialization(self) -> None:
        """Leave initialisation mode (model exchange: the event iteration, continuous-time
        mode, the integrator). Does nothing when already done."""
        if not self.in_initialization:
            return
        try:
            self._call("exitInitializationMode")
            self.in_initialization = False
            self.initialized = True
            if self.me:  # the model is in event mode now
                self._event_iteration(self.time)
                self._call("enterContinuousTimeMode")
                self.integrator = self._make_integrator(self.time)
        except FmuTerminated:
            raise
        except BaseException:
            self.stop()
            raise

    def _instantiate(self) -> None:
        info = self.info
        if info.major == 2:
            from ctypes import byref

            from fmpy import calloc, free
            from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                                   fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

            def logger(env, instance, status, category, message):
                self._record(status, category, message)

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(logger)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            try:
                from fmpy.logging import addLoggerProxy

                addLoggerProxy(byref(cb))  # formats printf-style messages natively
            except Exception:
                pass
            self._callbacks = (cb, logger)
            function = "fmi2Instantiate"
            try:
                self.slave.instantiate(callbacks=cb)
            except Exception:
                self.slave.component = None
                raise self._fail(function, None, "it returned NULL") from None
        else:
            def log_message(env, status, category, message):
                self._record(status, category, message)

            self._callbacks = (log_message,)
            try:
                self.slave.instantiate(logMessage=log_message)
            except Exception:
                self.slave.component = None
                function = "fmi3InstantiateModelExchange" if self.me else "fmi3InstantiateCoSimulation"
                raise self._fail(function, None, "it returned NULL") from None

    def _apply_start_values(self, values: Mapping[str, Any]) -> None:
        by_kind: dict[str, tuple[list[int], list]] = {}
        for name, value in values.items():
            t, vr, n = self.info.settable[name]
            vals = list(np.atleast_1d(np.asarray(value)).ravel()) if t != "String" else [str(value)]
            if len(vals) != n:
                raise FmuError(f"{self.info.file}: start value of '{name}' needs {n} value(s), got {len(vals)}",
                               file=self.info.file)
            kind = value_kind(t, self.info.major)
            vrs, vs = by_kind.setdefault(kind, ([], []))
            vrs.append(vr)
            vs.extend(_convert(kind, vals))
        for kind, (vrs, vs) in by_kind.items():
            self._call("set" + kind, vrs, vs)

    def set_inputs(self, u: Mapping[str, Any]) -> None:
        """Set every input (port name -> 1-D array) with one call per variable type."""
        if not self._in.groups:
            return
        try:
            parts = [u[name] for name in self._in_names]
        except KeyError:
            self._set_some_inputs(u)
            return
        if self._in_float is not None and self.slave is not None:  # one Float64 call, buffers built once
            flat = np.concatenate(parts) if len(parts) > 1 else np.ravel(parts[0])
            key = flat.tobytes()
            if key == self._last_key:
                return  # nothing changed since the last call
            refs, buf, ptr, fn, nvr, total = self._in_float
            if flat.size != total:
                self._check_sizes(parts)
            buf[:] = flat
            if self.me and self.initialized and self.integrator is not None:
                with self._input_event():  # an input event
                    status = fn(self.slave.component, refs, nvr, ptr, *self._nvalues(total))
            else:
                status = fn(self.slave.component, refs, nvr, ptr, *self._nvalues(total))
            if status > 1:
                raise self._fail(self._FLOAT_SET[self._in_kind], status)
            self._last_key = key
            return
        flat = np.concatenate([np.ravel(np.asarray(p, dtype=float)) for p in parts])
        if self._last_flat is not None and flat.size == self._last_flat.size and np.array_equal(flat, self._last_flat):
            return  # nothing changed since the last call
        self._check_sizes(parts)
        changed = []
        for kind, (vrs, _) in self._in.groups.items():
            values = _convert(kind, flat[self._in.take[kind]].tolist())
            if self._last_inputs.get(kind) != values:
                changed.append((kind, vrs, values))
        if not changed:
            self._last_flat = flat
            return
        with self._input_event():
            for kind, vrs, values in changed:
                self._set(kind, vrs, values)
                self._last_inputs[kind] = values
        self._last_flat = flat

    def _check_sizes(self, parts) -> None:
        for sig, p in zip(self.info.inputs, parts):
            if np.size(p) != sig.size:
                raise FmuError(f"{self.info.file}: input '{sig.name}' needs {sig.size} value(s), got {np.size(p)}",
                               file=self.info.file)

    def _nvalues(self, total: int) -> tuple:
        return (total,) if self._major3 else ()

    def _prepare_fast_io(self) -> None:
        """When all inputs (outputs) are Float64 variables: their value references, buffer and
        FMI function, so a step sets (reads) them with one call and no conversions."""
        self._in_float = self._out_float = None
        self._last_key = None
        if len(self._in.groups) == 1:
            (kind, (vrs, total)), = self._in.groups.items()
            if kind in self._FLOAT_SET and np.array_equal(self._in.take[kind], np.arange(total)):
                self._in_kind = kind
                self._in_float = (*self._buffers(("set", kind), vrs, total), len(vrs), total)
        if len(self._out.groups) == 1:
            (kind, (vrs, total)), = self._out.groups.items()
            if kind in self._FLOAT_GET:
                refs, buf, ptr, fn = self._buffers(("get", kind), vrs, total)
                slices = [(sig.name, off, off + n) for sig in self.info.outputs
                          for (_, off, n) in self._out.slices[sig.name]]
                if len(slices) == len(self.info.outputs):  # one segment per port
                    self._out_kind = kind
                    self._out_float = (refs, buf, ptr, fn, len(vrs), total, slices)

    def _set_some_inputs(self, u: Mapping[str, Any]) -> None:
        """Set the inputs present in ``u`` only (the others keep their values)."""
        per_kind: dict[str, tuple[list[int], list]] = {}
        for sig in self.info.inputs:
            if sig.name not in u:
                continue
            vals = np.asarray(u[sig.name], dtype=float).reshape(-1)
            if vals.size != sig.size:
                raise FmuError(f"{self.info.file}: input '{sig.name}' needs {sig.size} value(s), got {vals.size}",
                               file=self.info.file)
            pos = 0
            for (t, vr, n) in sig.segments:
                kind = value_kind(t, self.info.major)
                vrs, vs = per_kind.setdefault(kind, ([], []))
                vrs.append(vr)
                vs.extend(vals[pos:pos + n].tolist())
                pos += n
        if not per_kind:
            return
        with self._input_event():
            for kind, (vrs, vs) in per_kind.items():
                self._call("set" + kind, vrs, _convert(kind, vs))
        self._last_inputs.clear()
        self._last_flat = None
        self._last_key = None

    # Float64 values of the inputs and outputs go through the FMU's own fmi2GetReal/fmi2SetReal
    # (fmi3GetFloat64/...) with value-reference arrays and buffers built once per instance;
    # other types through fmpy's accessors.
    _FLOAT_GET = {"Real": "fmi2GetReal", "Float64": "fmi3GetFloat64"}
    _FLOAT_SET = {"Real": "fmi2SetReal", "Float64": "fmi3SetFloat64"}

    def _buffers(self, key, vrs, total):
        found = self._bufs.get(key)
        if found is None:
            from ctypes import POINTER, c_double, c_uint32

            buf = np.zeros(total)
            found = self._bufs[key] = ((c_uint32 * len(vrs))(*vrs), buf, buf.ctypes.data_as(POINTER(c_double)),
                                       getattr(self.slave.dll, (self._FLOAT_GET if key[0] == "get" else
                                                                self._FLOAT_SET)[key[1]]))
        return found

    def _get(self, kind: str, vrs: list[int], total: int) -> np.ndarray:
        if kind in self._FLOAT_GET and self.slave is not None:
            refs, buf, ptr, fn = self._buffers(("get", kind), vrs, total)
            args = (self.slave.component, refs, len(vrs), ptr) + ((total,) if self.info.major == 3 else ())
            status = fn(*args)
            if status > 1:  # worse than a warning
                raise self._fail(self._FLOAT_GET[kind], status)
            return buf.copy()
        vals = self._call("get" + kind, vrs) if self.info.major == 2 else self._call("get" + kind, vrs, nValues=total)
        return np.asarray(vals, dtype=float)

    def _set(self, kind: str, vrs: list[int], values: list) -> None:
        if kind in self._FLOAT_SET and self.slave is not None:
            refs, buf, ptr, fn = self._buffers(("set", kind), vrs, len(values))
            buf[:] = values
            args = (self.slave.component, refs, len(vrs), ptr) + ((len(values),) if self.info.major == 3 else ())
            status = fn(*args)
            if status > 1:
                raise self._fail(self._FLOAT_SET[kind], status)
            return
        self._call("set" + kind, vrs, values)

    def get_outputs(self) -> dict[str, np.ndarray]:
        """Read every output with one call per variable type: port name -> 1-D array."""
        if self._out_float is not None and self.slave is not None:
            refs, buf, ptr, fn, nvr, total, slices = self._out_float
            status = fn(self.slave.component, refs, nvr, ptr, *self._nvalues(total))
            if status > 1:
                raise self._fail(self._FLOAT_GET[self._out_kind], status)
            return {name: buf[a:b].copy() for name, a, b in slices}
        got = {kind: self._get(kind, vrs, total) for kind, (vrs, total) in self._out.groups.items()}
        out = {}
        for sig in self.info.outputs:
            parts = [got[kind][off:off + n] for kind, off, n in self._out.slices[sig.name]]
            out[sig.name] = np.concatenate(parts) if parts else np.zeros(0)
        return out

    def do_step(self, t: float, h: float) -> None:
        """Advance the FMU from ``t`` to ``t + h`` with the inputs held (``doStep``, or the
        model-exchange integration with its events)."""
        if self.me:
            if self.time is not None and abs(float(t) - self.time) > 1e-9 * max(abs(self.time), float(h)):
                raise FmuError(f"{self.info.file}: step from t = {float(t):.17g} s, but the model is at "
                               f"t = {self.time:.17g} s", file=self.info.file)
            self.exit_initialization()
            self._integrate(float(t), float(t) + float(h))
        else:
            self.exit_initialization()
            self._co_simulation_step(float(t), float(h))
        self.time = float(t) + float(h)

    def _co_simulation_step(self, t: float, h: float) -> None:
        """``doStep``; a termination request raises :class:`FmuTerminated` at the FMU's last
        successful time (FMI 2: ``fmi2Discard`` with ``fmi2Terminated`` true; FMI 3:
        ``terminateSimulation``)."""
        if self.info.major == 3:
            _, terminate, _, last = self._call("doStep", t, h)
            if terminate:
                self.time = float(last) if last and math.isfinite(last) and last >= t else t + h
                raise FmuTerminated(self.time, "fmi3DoStep returned terminateSimulation = true"
                                    + self._log_tail())
            return
        if self.slave is None:
            self._call("doStep", t, h)  # raises "not running"
        if self._do_step is None:
            self._do_step = self.slave.dll.fmi2DoStep  # fmpy declared its argument types
        status = self._do_step(self.slave.component, t, h, 1)
        if status > 1:
            if status != 2:  # not fmi2Discard
                raise self._fail("fmi2DoStep", status)
            try:
                terminated = self.slave.getBooleanStatus(3)  # fmi2Terminated
            except Exception:
                terminated = False
            if not terminated:
                raise self._fail("fmi2DoStep", status, "and fmi2GetBooleanStatus(fmi2Terminated) is not true: "
                                 "the step was discarded")
            try:
                last = float(self.slave.getRealStatus(2))  # fmi2LastSuccessfulTime
            except Exception:
                last = t
            self.time = last if math.isfinite(last) and t <= last <= t + h * (1 + 1e-12) else t
            raise FmuTerminated(self.time, "fmi2DoStep returned fmi2Discard and fmi2Terminated is true"
                                + self._log_tail())

    def _log_tail(self) -> str:
        return "; FMU log: " + " | ".join(self.log) if self.log else ""

    # -- model exchange -----------------------------------------------------------------------
    @contextmanager
    def _input_event(self):
        """Context for setting inputs: in continuous-time mode of a model-exchange FMU, an input
        change is an event (event mode, then the event iteration and an integrator restart)."""
        active = self.me and self.initialized and self.integrator is not None
        if active:
            self._call("enterEventMode")
        yield
        if active:
            self._event_iteration(self.time)
            self._call("enterContinuousTimeMode")
            self._reset_integrator(self.time)

    def _event_iteration(self, t: float, max_iterations: int = 1000) -> None:
        """In event mode: new discrete states until converged; records the next time event."""
        update, function = (("newDiscreteStates", "fmi2NewDiscreteStates") if self.info.major == 2
                            else ("updateDiscreteStates", "fmi3UpdateDiscreteStates"))
        for _ in range(max_iterations):
            needed, terminate, _, _, defined, next_time = self._call(update)
            if terminate:
                raise FmuTerminated(t, f"{function} returned terminateSimulation = true" + self._log_tail())
            if not needed:
                self.next_event_time = float(next_time) if defined else None
                return
        raise self._fail(function, None, f"the event iteration at t = {t:.17g} s did not converge in "
                                         f"{max_iterations} iterations")

    def _fmu_functions(self):
        """The model's state/derivative/indicator accessors, failures recorded for the solver."""
        s = self.slave
        get_dx = s.getDerivatives if self.info.major == 2 else s.getContinuousStateDerivatives
        runner = self

        def guard(fn, fill=False):
            def call(*args):
                if runner._pending_error is not None:
                    if fill:
                        _fill_nan(args)
                    return None
                try:
                    return fn(*args)
                except Exception as exc:  # the solver calls from C: keep the error, make it stop
                    runner._pending_error = exc
                    if fill:
                        _fill_nan(args)
                    return None
            return call

        return dict(get_x=guard(s.getContinuousStates), set_x=guard(s.setContinuousStates),
                    get_dx=guard(get_dx, True), get_z=guard(s.getEventIndicators, True),
                    get_nominals=guard(s.getNominalsOfContinuousStates), set_time=guard(s.setTime))

    def _make_integrator(self, t0: float):
        self._pending_error = None
        fns = self._fmu_functions()
        nx, nz = self.info.n_states, self.info.n_event_indicators
        if self.solver_name == "rk4":
            integ = _RK4(nx, nz, max_step=self.max_step, **fns)
        else:
            from fmpy.sundials import CVodeSolver

            integ = CVodeSolver(nx=nx, nz=nz, input=_HeldInputs(), startTime=t0,
                                maxStep=float(self.max_step) if self.max_step else float("inf"),
                                relativeTolerance=self.rel_tol, maxNumSteps=100000, **fns)
        self._raise_pending("creating the integrator", t0)
        return integ

    def _reset_integrator(self, t: float) -> None:
        self.integrator.reset(t)
        self._raise_pending("restarting the integrator", t)

    def _raise_pending(self, what: str, t: float) -> None:
        exc, self._pending_error = self._pending_error, None
        if exc is None:
            return
        from fmpy.fmi1 import FMICallException

        if isinstance(exc, FMICallException):
            raise self._fail(exc.function, exc.status, f"while {what} at t = {t:.17g} s") from None
        raise FmuError(f"{self.info.file}: {what} at t = {t:.17g} s failed ({type(exc).__name__}: {exc})",
                       file=self.info.file) from exc

    def _integrate(self, t_start: float, t_end: float, max_events: int = 100000) -> None:
        """fmpy's model-exchange loop over [t_start, t_end], inputs held."""
        if self.integrator is None:
            raise FmuError(f"{self.info.file}: FMU instance '{self.instance_name}' is not running",
                           file=self.info.file)
        scale = max(abs(t_start), abs(t_end), t_end - t_start)

        def close(a, b):
            return abs(a - b) <= 1e-9 * scale

        time = t_start
        events = 0
        while time < t_end and not close(time, t_end):
            t_next = t_end
            nxt = self.next_event_time
            time_event = False
            if nxt is not None and (nxt < t_next or close(nxt, t_next)):
                t_next, time_event = max(nxt, time), True
            state_event = False
            if t_next > time and not close(t_next, time):
                try:
                    state_event, _, reached = self.integrator.step(time, t_next)
                except Exception as exc:
                    self._raise_pending("integrating", time)
                    raise FmuError(f"{self.info.file}: the {self.solver_name} integration from t = {time:.17g} s "
                                   f"failed ({exc})", file=self.info.file) from exc
                self._raise_pending("integrating", time)
                if state_event and reached < t_next and not close(reached, t_next):
                    time_event = False  # the state event comes first
                    time = reached
                else:
                    time = t_next
            else:
                time = t_next
            self._call("setTime", time)
            step_event = False
            if self.info.needs_completed_integrator_step:
                step_event, terminate = self._call("completedIntegratorStep")
                if terminate:
                    self.time = time
                    raise FmuTerminated(time, "fmi%dCompletedIntegratorStep returned terminateSimulation = true"
                                        % self.info.major + self._log_tail())
            if time_event or state_event or step_event:
                events += 1
                if events > max_events:
                    raise FmuError(f"{self.info.file}: more than {max_events} events in one communication step "
                                   f"from t = {t_start:.17g} s (chattering?)", file=self.info.file)
                self._call("enterEventMode")
                self._event_iteration(time)
                self._call("enterContinuousTimeMode")
                self._reset_integrator(time)
        if time != t_end:
            self._call("setTime", t_end)

    def stop(self) -> None:
        """Terminate (if running cleanly) and free the instance; remove the temporary folder."""
        self.integrator = None  # CVode's memory is freed by its finaliser
        self._bufs = {}
        self._in_float = self._out_float = None
        self._do_step = None
        slave, self.slave = self.slave, None
        try:
            if slave is not None and getattr(slave, "component", None):
                if (self.initialized or self.in_initialization) and not self.failed:
                    try:
                        slave.terminate()
                    except Exception:
                        pass
                try:
                    slave.freeInstance()
                except Exception:
                    pass
            elif slave is not None:
                try:
                    slave.freeLibrary()
                except Exception:
                    pass
        finally:
            self.initialized = self.in_initialization = False
            archive.remove_tree(self.dir)
            self.dir = None


def _convert(kind: str, values) -> list:
    if kind in ("Real", "Float64", "Float32"):
        return [float(v) for v in values]
    if kind == "Boolean":
        return [bool(v) for v in values]
    if kind == "String":
        return [str(v) for v in values]
    return [int(round(float(v))) for v in values]


def _fill_nan(args) -> None:
    """Fill the output buffer (pointer, n) given to a failed accessor with NaN."""
    if len(args) == 2 and hasattr(args[0], "__getitem__"):
        try:
            for i in range(int(args[1])):
                args[0][i] = math.nan
        except Exception:
            pass


class _HeldInputs:
    """fmpy's solvers re-apply interpolated inputs; ours are held (set at the samples)."""

    def apply(self, *args, **kw) -> None:
        return None


class _RK4:
    """Fixed-step classical Runge-Kutta over an FMU's continuous states, with the event
    indicators checked after every step and a sign change located by bisection (each trial
    point is one RK4 step of the shortened length from the step's start, to 1e-12 relative).

    Same interface as fmpy's solvers: ``step(t, t_next) -> (state_event, roots, t_reached)``,
    ``reset(t)`` after an event. A root is a sign change from < 0 to >= 0 or from > 0 to <= 0
    (fmpy's rule).
    """

    def __init__(self, nx, nz, get_x, set_x, get_dx, get_z, get_nominals, set_time, max_step=None):
        from ctypes import POINTER, c_double

        self.nx, self.nz, self.max_step = nx, nz, max_step
        self.get_x, self.set_x, self.get_dx, self.get_z, self.set_time = get_x, set_x, get_dx, get_z, set_time
        self.x = np.zeros(nx)
        self.dx = np.zeros(nx)
        self.zbuf = np.zeros(nz)
        self._px = self.x.ctypes.data_as(POINTER(c_double))
        self._pdx = self.dx.ctypes.data_as(POINTER(c_double))
        self._pz = self.zbuf.ctypes.data_as(POINTER(c_double))
        self.z = self._indicators()

    def _indicators(self) -> np.ndarray:
        if self.nz:
            self.get_z(self._pz, self.nz)
        return self.zbuf.copy()

    def _put(self, t: float, x: np.ndarray) -> None:
        self.set_time(t)
        if self.nx:
            self.x[:] = x
            self.set_x(self._px, self.nx)

    def _f(self, t: float, x: np.ndarray) -> np.ndarray:
        self._put(t, x)
        self.get_dx(self._pdx, self.nx)
        return self.dx.copy()

    def _advance(self, t: float, x: np.ndarray, h: float) -> np.ndarray:
        if not self.nx:
            return x
        k1 = self._f(t, x)
        k2 = self._f(t + h / 2, x + h / 2 * k1)
        k3 = self._f(t + h / 2, x + h / 2 * k2)
        k4 = self._f(t + h, x + h * k3)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    @staticmethod
    def _roots(z0: np.ndarray, z1: np.ndarray) -> np.ndarray:
        up = (z0 < 0) & (z1 >= 0)
        down = (z0 > 0) & (z1 <= 0)
        return np.where(up, -1, np.where(down, 1, 0)).astype(np.int32)

    def step(self, t: float, t_next: float):
        if self.nx:
            self.get_x(self._px, self.nx)
        x = self.x.copy()
        span = t_next - t
        n = 1 if not self.max_step else max(1, int(math.ceil(span / self.max_step - 1e-9)))
        z_prev = self.z
        for i in range(n):
            ts = t + span * i / n
            te = t_next if i == n - 1 else t + span * (i + 1) / n
            x1 = self._advance(ts, x, te - ts)
            self._put(te, x1)
            z1 = self._indicators()
            if self.nz and self._roots(z_prev, z1).any():
                lo, hi, x_hi, z_hi = 0.0, te - ts, x1, z1
                tol = 1e-12 * max(1.0, abs(te))
                while hi - lo > tol:
                    mid = 0.5 * (lo + hi)
                    xm = self._advance(ts, x, mid)
                    self._put(ts + mid, xm)
                    zm = self._indicators()
                    if self._roots(z_prev, zm).any():
                        hi, x_hi, z_hi = mid, xm, zm
                    else:
                        lo = mid
                self._put(ts + hi, x_hi)
                self.z = z_hi
                return True, self._roots(z_prev, z_hi), ts + hi
            x, z_prev = x1, z1
        self.z = z_prev
        return False, np.zeros(self.nz, dtype=np.int32), t_next

    def reset(self, t: float) -> None:
        self.z = self._indicators()
