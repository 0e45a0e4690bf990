"""Run an FMU (FMI 2.0 / 3.0 co-simulation) through fmpy: the machinery of the ``fmu`` block.

:func:`inspect_fmu` checks the archive (:mod:`coordsim.fmus.archive`) and its model
description and derives the ports: scalar variables ``y[1]`` ... ``y[n]`` form a vector port
``y`` of size n, an FMI 3 array variable a port of its total size; feedthrough comes from
``ModelStructure/Outputs`` (no ``dependencies`` attribute means "depends on every input").
:class:`FmuRunner` extracts the archive into a private temporary folder, instantiates the
FMU, sets and reads all values of a step with one call per variable type, and turns every
failed FMI call into an :class:`~coordsim.fmus.errors.FmuError` naming the file, the FMI
function, its status and the FMU's last log messages.

Model-exchange FMUs are not supported yet (rejected with a clear message).
"""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import archive
from .archive import ArchiveLimits
from .errors import FmuArchiveError, FmuError, status_name

_NUMERIC_2 = {"Real", "Integer", "Enumeration", "Boolean"}
_NUMERIC_3 = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
              "UInt64", "Boolean", "Enumeration"}


@dataclass(frozen=True)
class FmuSignal:
    """A port made of FMU variables: ``segments`` are (type, value reference, count)."""

    name: str
    size: int
    unit: str
    segments: tuple[tuple[str, int, int], ...]
    start: tuple[float, ...]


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
        segs, start = [], []
        for v in vs:
            n = _count(v)
            segs.append((v.type, int(v.valueReference), n))
            start += _start_values(v, n)
        unit = next((v.unit for v in vs if v.unit), "") or ""
        out.append(FmuSignal(name, sum(s[2] for s in segs), unit, tuple(segs), tuple(start)))
    return out


def _check_xml(data: bytes, file: str) -> None:
    head = data[:4096].lower()
    if b"<!doctype" in head or b"<!entity" in data.lower():
        raise FmuArchiveError(f"{file}: modelDescription.xml declares a DOCTYPE/ENTITY; refusing to parse it", file)


def inspect_fmu(path: str | os.PathLike, limits: ArchiveLimits = ArchiveLimits()) -> FmuInfo:
    """Check an FMU archive and its model description; return its :class:`FmuInfo`.

    Raises :class:`FmuArchiveError` for unsafe members, a missing or unparsable model
    description, unsupported FMI versions or interface types, and missing or wrong-platform
    binaries.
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
    if binary not in names:
        found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                        and not n.endswith("/")})
        raise FmuArchiveError(
            f"{file}: no binary for {plat} ({binary} is missing); the archive has binaries for: "
            f"{', '.join(found) if found else 'none'}", file)
    head = archive.read_head(file, binary, 64)
    ok, what = archive.describe_binary(head)
    if not ok:
        raise FmuArchiveError(
            f"{file}: {binary} is a {what}, not a 64-bit shared library for {archive.host_machine()} Linux "
            "(wrong-platform binary)", file)

    variables = [v for v in md.modelVariables if getattr(v, "alias", None) is None]
    inputs = _signals([v for v in variables if v.causality == "input"], major, file, "input")
    outputs = _signals([v for v in variables if v.causality == "output"], major, file, "output")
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
    for v in variables:
        if v.causality in ("output", "independent", "calculatedParameter"):
            continue  # never set by the importer
        if v.causality in ("parameter", "structuralParameter", "input") or v.initial in ("exact", "approx"):
            if v.variability != "constant" and v.type in (_NUMERIC_2 | _NUMERIC_3 | {"String"}):
                settable[v.name] = (v.type, int(v.valueReference), _count(v))
    step = md.defaultExperiment.stepSize if md.defaultExperiment is not None else None
    return FmuInfo(
        file=file, fmi_version=version, model_name=md.modelName or mid, guid=md.guid or "",
        model_identifier=mid, binary=binary, inputs=tuple(inputs), outputs=tuple(outputs),
        feedthrough=frozenset(feed), default_step=float(step) if step else None,
        settable=settable, model_description=md,
    )


def _kind_of(fmi_type: str, major: int) -> str:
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
                kind = _kind_of(t, major)
                vrs, total = self.groups.get(kind, ([], 0))
                vrs.append(vr)
                self.groups[kind] = (vrs, total + n)
                sl.append((kind, offsets.get(kind, 0), n))
                offsets[kind] = offsets.get(kind, 0) + n
            self.slices[sig.name] = sl


class FmuRunner:
    """One instance of an FMU during a run (extracted, instantiated, stepped, freed)."""

    def __init__(self, info: FmuInfo, instance_name: str, limits: ArchiveLimits = ArchiveLimits(),
                 log_lines: int = 20):
        self.info = info
        self.instance_name = instance_name or info.model_identifier
        self.limits = limits
        self.log: deque[str] = deque(maxlen=log_lines)
        self.dir: Path | None = None
        self.slave = None
        self.initialized = False
        self.failed = False
        self.time = None
        self._in = _IO(info.inputs, info.major)
        self._last_inputs: dict[str, list] = {}  # values last set, per type (skip identical calls)
        self._out = _IO(info.outputs, info.major)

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
        from fmpy.fmi1 import FMICallException

        if self.slave is None:
            raise FmuError(f"{self.info.file}: FMU instance '{self.instance_name}' is not running", file=self.info.file)
        try:
            return getattr(self.slave, method)(*args, **kw)
        except FMICallException as exc:
            raise self._fail(exc.function, exc.status) from None

    # -- lifecycle ----------------------------------------------------------------------------
    def start(self, t0: float, start_values: Mapping[str, Any] | None = None) -> None:
        """Extract, load, instantiate, apply start values and initialise at ``t0``."""
        from fmpy.fmi1 import FMICallException

        info = self.info
        self.dir = archive.private_tempdir()
        try:
            archive.extract(info.file, self.dir, self.limits)
            try:
                if info.major == 2:
                    from fmpy.fmi2 import FMU2Slave

                    self.slave = FMU2Slave(guid=info.guid, unzipDirectory=str(self.dir),
                                           modelIdentifier=info.model_identifier, instanceName=self.instance_name)
                else:
                    from fmpy.fmi3 import FMU3Slave

                    self.slave = FMU3Slave(guid=info.guid, unzipDirectory=str(self.dir),
                                           modelIdentifier=info.model_identifier, instanceName=self.instance_name)
            except Exception as exc:
                raise FmuError(f"{info.file}: cannot load {info.binary} ({exc})", file=info.file) from exc
            self._instantiate()
            if info.major == 2:
                self._call("setupExperiment", startTime=float(t0))
            self._apply_start_values(start_values or {})
            if info.major == 2:
                self._call("enterInitializationMode")
            else:
                self._call("enterInitializationMode", startTime=float(t0))
            self._call("exitInitializationMode")
            self.initialized = True
            self.time = float(t0)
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
                raise self._fail("fmi3InstantiateCoSimulation", None, "it returned NULL") from None

    def _apply_start_values(self, values: Mapping[str, Any]) -> None:
        by_kind: dict[str, tuple[list[int], list]] = {}
        for name, value in values.items():
            t, vr, n = self.info.settable[name]
            vals = list(np.atleast_1d(np.asarray(value)).ravel()) if t != "String" else [str(value)]
            if len(vals) != n:
                raise FmuError(f"{self.info.file}: start value of '{name}' needs {n} value(s), got {len(vals)}",
                               file=self.info.file)
            kind = _kind_of(t, self.info.major)
            vrs, vs = by_kind.setdefault(kind, ([], []))
            vrs.append(vr)
            vs.extend(_convert(kind, vals))
        for kind, (vrs, vs) in by_kind.items():
            self._call("set" + kind, vrs, vs)

    def set_inputs(self, u: Mapping[str, Any]) -> None:
        """Set every input (port name -> 1-D array) with one call per variable type."""
        if not self._in.groups:
            return
        if any(sig.name not in u for sig in self.info.inputs):
            self._set_some_inputs(u)
            return
        buffers = {k: [0.0] * total for k, (_, total) in self._in.groups.items()}
        for sig in self.info.inputs:
            vals = np.asarray(u[sig.name], dtype=float).reshape(-1)
            if vals.size != sig.size:
                raise FmuError(f"{self.info.file}: input '{sig.name}' needs {sig.size} value(s), got {vals.size}",
                               file=self.info.file)
            pos = 0
            for kind, off, n in self._in.slices[sig.name]:
                buffers[kind][off:off + n] = vals[pos:pos + n].tolist()
                pos += n
        for kind, (vrs, _) in self._in.groups.items():
            values = _convert(kind, buffers[kind])
            if self._last_inputs.get(kind) == values:
                continue
            self._call("set" + kind, vrs, values)
            self._last_inputs[kind] = values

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
                kind = _kind_of(t, self.info.major)
                vrs, vs = per_kind.setdefault(kind, ([], []))
                vrs.append(vr)
                vs.extend(vals[pos:pos + n].tolist())
                pos += n
        for kind, (vrs, vs) in per_kind.items():
            self._call("set" + kind, vrs, _convert(kind, vs))
        self._last_inputs.clear()

    def get_outputs(self) -> dict[str, np.ndarray]:
        """Read every output with one call per variable type: port name -> 1-D array."""
        got = {}
        for kind, (vrs, total) in self._out.groups.items():
            getter = "get" + kind
            vals = self._call(getter, vrs) if self.info.major == 2 else self._call(getter, vrs, nValues=total)
            got[kind] = np.asarray(vals, dtype=float)
        out = {}
        for sig in self.info.outputs:
            parts = [got[kind][off:off + n] for kind, off, n in self._out.slices[sig.name]]
            out[sig.name] = np.concatenate(parts) if parts else np.zeros(0)
        return out

    def do_step(self, t: float, h: float) -> None:
        self._call("doStep", float(t), float(h))
        self.time = float(t) + float(h)

    def stop(self) -> None:
        """Terminate (if running cleanly) and free the instance; remove the temporary folder."""
        slave, self.slave = self.slave, None
        try:
            if slave is not None and getattr(slave, "component", None):
                if self.initialized and not self.failed:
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
            self.initialized = False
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
