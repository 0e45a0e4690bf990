"""A symbolic block's equations as CasADi functions, built once per block and shared.

Every consumer of a block's equations -- the output check and the feedthrough derivation of
:func:`~coordsim.engine.build.build_system`, the tick of :mod:`~coordsim.engine.compiler`
(symbolic and interpreted), batched runs with symbolic parameters, FMU export and the report's
step timing -- asks this module instead of calling ``block.outputs(ctx)`` on its own symbols:

* :func:`symbols` -- a fresh symbolic :class:`~coordsim.engine.block.Context` of a block:
  ``t`` (s, scalar), ``k`` (base-tick index, scalar), ``x`` (``n_cstate`` column), ``z``
  (``n_dstate`` column), ``w`` (``n_noise`` column) and ``u[port]`` (the port's size), all
  ``ca.SX`` symbols, with ``dt`` the block's sample time (None if continuous);
* :func:`functions` -- the block's :class:`BlockFunctions`: ``outputs`` (one result per output
  port, in port order), ``update`` (``n_dstate`` column; discrete state only) and
  ``derivatives`` (``n_cstate`` column; continuous blocks with state only), each a
  ``ca.Function`` of the arguments ``(t, k, x, z, w, *u)`` (inputs in port order). Each is
  built at most once per block instance (the block calls its own equation method once), and
  kept on the instance; :data:`COUNTS` counts the constructions. Calling a function on the
  engine's SX values writes the block's expression graph into the caller's graph (the same
  operations as calling the equation method on those values, at C++ speed);
* :func:`with_symbolic_parameters` -- the block rebuilt with ``ca.SX`` symbols in place of
  some of its numeric parameters (batched runs, FMU parameters).

The functions allow free symbols: a block whose equations hold symbols other than its
arguments (a symbolic parameter, an exposed input of an exported sub-diagram) keeps them in
every expression it is called into; such a function can only be called on ``SX`` values.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import re
import sys
import time
import uuid
import warnings
import weakref
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from .block import Block, Context

#: how many functions were built, by kind ("outputs", "update", "derivatives"); tests use it to
#: prove that a build evaluates each block's equations once
COUNTS: Counter = Counter()

_KINDS = ("float", "vector", "matrix")
_OPTS = {"allow_free": True}


def symbols(block: Block) -> tuple[Context, list]:
    """A fresh symbolic context of ``block`` and the argument list ``[t, k, x, z, w, *u]``."""
    t, k = ca.SX.sym("t"), ca.SX.sym("k")
    x, z = ca.SX.sym("x", block.n_cstate), ca.SX.sym("z", block.n_dstate)
    w = ca.SX.sym("w", block.n_noise)
    u = {p.name: ca.SX.sym(p.name, p.size) for p in block.input_ports()}
    return Context(t, k, x, z, u, w, block.sample_time), [t, k, x, z, w, *u.values()]


def identifier(name: str) -> str:
    """A C identifier made from a block name ('sub/inner' is no C name)."""
    return "b_" + re.sub(r"_+", "_", re.sub(r"\W", "_", name)).strip("_")


class BlockEquationError(Exception):
    """A block's equation method failed or returned the wrong shape; ``param`` names the
    parameter at fault when the block said so (a :class:`ParameterError`)."""

    def __init__(self, message: str, param: str | None = None):
        super().__init__(message)
        self.param = param


class BlockFunctions:
    """The CasADi functions of one symbolic block (see the module docstring).

    Attributes built on first use: :attr:`outputs` (``ca.Function``), :attr:`update` and
    :attr:`derivatives` (``ca.Function`` or None when the block has no such state),
    :attr:`feedthrough` (the (input, output) pairs whose output depends on the input at the same
    instant, exactly, from the output expressions' structure) and :attr:`output_problem` (why
    the outputs do not match the declared ports, or None).
    """

    def __init__(self, block: Block):
        self._owner = weakref.ref(block)
        self.name = block.name
        self.inputs = tuple(p.name for p in block.input_ports())
        self._sizes = tuple(p.size for p in block.input_ports())
        self.output_ports = tuple(block.output_ports())
        self.ctx, self.args = symbols(block)
        self._ident = identifier(block.name)
        self._built: dict = {}
        self._serialized: dict = {}  # functions of a disk cache entry not read yet
        self.build_seconds = 0.0  # CPU time spent writing the block's equations here
        self.restored = False  # from a disk cache entry: checked when it was written

    @property
    def block(self) -> Block:
        return self._owner()

    # -- the three functions -------------------------------------------------------
    def _outputs(self):
        if "outputs" in self._serialized:
            self._read("outputs")
        if "outputs" not in self._built:
            t0 = time.process_time()
            block = self.block
            outs = block.outputs(self.ctx)
            problem = None
            exprs = []
            for o in self.output_ports:
                if o.name not in outs:
                    problem = problem or f"block implementation returns no value for output '{o.name}'"
                    exprs.append(ca.SX(o.size, 1))
                    continue
                e = ca.SX(outs[o.name])
                if e.shape != (o.size, 1) and problem is None:
                    problem = (f"block implementation returns shape {e.shape} for output '{o.name}', "
                               f"declared size {o.size}")
                exprs.append(e)
            COUNTS["outputs"] += 1
            fn = ca.Function(f"{self._ident}_out", self.args, exprs, _OPTS)
            self._built["outputs"] = (fn, exprs, problem)
            self.build_seconds += time.process_time() - t0
        return self._built["outputs"]

    @property
    def outputs(self) -> ca.Function:
        """outputs(t, k, x, z, w, *u) -> one value per output port, in port order."""
        return self._outputs()[0]

    @property
    def output_exprs(self) -> list:
        """The output expressions in the symbols of :attr:`args` (port order)."""
        fn, exprs, problem = self._outputs()
        if exprs is None:  # restored from the disk cache: written into this object's symbols
            exprs = list(fn.call(self.args))
            self._built["outputs"] = (fn, exprs, problem)
        return exprs

    @property
    def output_problem(self) -> str | None:
        if self.restored:
            return None  # entries are written for checked blocks only
        return self._outputs()[2]

    def _state_fn(self, kind: str, size: int) -> ca.Function | None:
        if kind in self._serialized:
            self._read(kind)
        if kind not in self._built:
            t0 = time.process_time()
            block = self.block
            method = block.update if kind == "update" else block.derivatives
            e = ca.SX(method(self.ctx))
            if e.shape != (size, 1):
                what = "update returns" if kind == "update" else "derivatives have"
                n = "n_dstate" if kind == "update" else "n_cstate"
                raise BlockEquationError(f"block implementation: {what} shape {e.shape}, expected ({size}, 1) "
                                         f"({n} = {size})")
            COUNTS[kind] += 1
            suffix = "upd" if kind == "update" else "der"
            self._built[kind] = ca.Function(f"{self._ident}_{suffix}", self.args, [e], _OPTS)
            self.build_seconds += time.process_time() - t0
        return self._built[kind]

    @property
    def update(self) -> ca.Function | None:
        """update(t, k, x, z, w, *u) -> z_next (n_dstate column); None without discrete state."""
        b = self.block
        return self._state_fn("update", b.n_dstate) if b.n_dstate else None

    @property
    def derivatives(self) -> ca.Function | None:
        """derivatives(t, k, x, z, w, *u) -> xdot (n_cstate column); None unless continuous with state."""
        b = self.block
        return self._state_fn("derivatives", b.n_cstate) if (b.n_cstate and b.sample_time is None) else None

    @property
    def feedthrough(self) -> set[tuple[str, str]]:
        """(input, output) pairs where the output depends structurally on the input."""
        if "feedthrough" not in self._built:
            exprs = self.output_exprs
            us = self.args[5:]
            pairs = set()
            sizes_u = [int(s.numel()) for s in us]
            if exprs and sum(sizes_u):
                Y = ca.vertcat(*[ca.reshape(e, e.numel(), 1) for e in exprs])
                U = ca.vertcat(*[s for s in us if s.numel()])
                rows, cols = self._triplet(ca.jacobian_sparsity(Y, U))
                row_port = np.repeat(np.arange(len(exprs)), [int(e.numel()) for e in exprs])
                col_port = np.repeat([i for i, n in enumerate(sizes_u) if n], [n for n in sizes_u if n])
                for r, c in set(zip(row_port[rows].tolist(), col_port[cols].tolist())):
                    pairs.add((self.inputs[c], self.output_ports[r].name))
            self._built["feedthrough"] = pairs
        return set(self._built["feedthrough"])

    @staticmethod
    def _triplet(sp: ca.Sparsity):
        r, c = sp.get_triplet()
        return np.asarray(r, dtype=int), np.asarray(c, dtype=int)

    # -- calls on a context ----------------------------------------------------------
    def arguments(self, ctx: Context) -> list:
        """The argument list of the functions from a context (an input missing from ``ctx.u``
        is zero: the caller knows the outputs it reads do not depend on it)."""
        return [ctx.t, ctx.k, ctx.x, ctx.z, ctx.w,
                *[ctx.u[n] if n in ctx.u else ca.DM.zeros(s, 1) for n, s in zip(self.inputs, self._sizes)]]

    def call_outputs(self, ctx: Context) -> dict:
        """``{port: value}`` of the outputs on the values of ``ctx`` (SX or numbers)."""
        res = self.outputs.call(self.arguments(ctx))
        return {p.name: r for p, r in zip(self.output_ports, res)}

    def call_update(self, ctx: Context):
        return self.update.call(self.arguments(ctx))[0]

    def call_derivatives(self, ctx: Context):
        return self.derivatives.call(self.arguments(ctx))[0]


    # -- the disk cache -------------------------------------------------------------
    def _persistable(self, with_functions: bool = True) -> dict | None:
        """The built functions as text (None if one holds free symbols, which only this
        process knows, or the block has not been checked). Without ``with_functions`` the
        entry only records that the block was checked, and its feedthrough ("kept": false)."""
        if "outputs" not in self._built or self._built["outputs"][2] is not None:
            return None
        b = self.block
        fns = {"outputs": self.outputs, "update": self.update, "derivatives": self.derivatives}
        if any(f is not None and f.has_free() for f in fns.values()):
            return None
        return {"format": _FORMAT, "block": b.name, "kept": with_functions,
                **{k: (f.serialize() if f is not None and with_functions else None) for k, f in fns.items()},
                "feedthrough": sorted(self.feedthrough)}

    def _restore(self, entry: dict) -> None:
        """Take the functions of a disk cache entry; each is read (deserialised) on first use,
        so a build that needs only the feedthrough and the checks reads none."""
        b = self.block
        kept = entry.get("kept", True)
        if kept and ((entry["update"] is None) != (not b.n_dstate) or
                     (entry["derivatives"] is None) != (not (b.n_cstate and b.sample_time is None))):
            raise ValueError("the entry's functions do not match the block's state sizes")
        # without the functions (not worth keeping) they are built again when a tick needs them
        self._serialized = {k: entry[k] for k in ("outputs", "update", "derivatives") if entry[k] is not None}
        self._built["feedthrough"] = {tuple(p) for p in entry["feedthrough"]}
        self.restored = True

    def _read(self, kind: str):
        text = self._serialized.pop(kind)
        fn = ca.Function.deserialize(text)
        self._built[kind] = (fn, None, None) if kind == "outputs" else fn


def functions(block: Block) -> BlockFunctions:
    """The :class:`BlockFunctions` of a symbolic block, built on first use and kept on it.

    A copy of a block (``copy.copy``, e.g. with other parameter values) gets its own."""
    fns = block.__dict__.get("_symbolic_functions")
    if fns is None or fns.block is not block:
        fns = BlockFunctions(block)
        block.__dict__["_symbolic_functions"] = fns
    return fns


def check(block: Block) -> None:
    """Build every function the engine will call for ``block`` and check their shapes.

    Raises :class:`BlockEquationError` (with the parameter at fault when the block names one)
    when an equation method fails or returns another shape than declared."""
    from .errors import ParameterError

    fns = functions(block)
    if fns.restored:
        return  # a disk cache entry is written for a checked block only
    try:
        if fns.output_problem:
            raise BlockEquationError(fns.output_problem)
        fns.update
        fns.derivatives
    except BlockEquationError:
        raise
    except ParameterError as exc:
        raise BlockEquationError(str(exc), exc.param) from None
    except Exception as exc:  # noqa: BLE001 - a block's own code failed on symbols
        text = (str(exc).strip().splitlines() or [""])[-1]
        raise BlockEquationError(f"the block's equations cannot be written symbolically "
                                 f"({type(exc).__name__}: {text})") from None


# --------------------------------------------------------------------------------------------
# the disk cache: a block built again in another process (validate, then run; every reproduce
# case) reads its functions instead of writing them anew

_FORMAT = 1
_FINGERPRINTS: dict = {}


def disk_cache_enabled() -> bool:
    """Whether built functions are kept in the compile cache folder (``COORDSIM_SYMBOLIC_CACHE``
    = ``off`` turns it off)."""
    return os.environ.get("COORDSIM_SYMBOLIC_CACHE", "on").lower() not in ("0", "off", "no", "false")


_IMPORT = re.compile(r"^[ \t]*from[ \t]+(\.+|coordsim\.|coordsim\b)([\w.]*)[ \t]+import[ \t]+\(?([\w, \t]+)", re.M)


def _resolve(base: Path, parts: list[str], names: list[str]) -> list[Path]:
    """The source files that ``from <base/parts> import names`` reads."""
    target = base.joinpath(*parts) if parts else base
    if target.with_suffix(".py").is_file() and parts:
        return [target.with_suffix(".py")]
    out = []
    if (target / "__init__.py").is_file():
        out.append(target / "__init__.py")
        for n in names:  # a submodule imported by name
            for cand in (target / f"{n}.py", target / n / "__init__.py"):
                if cand.is_file():
                    out.append(cand)
    return out


def _import_closure(root: Path, start: Path) -> list[Path]:
    """The files of the package at ``root`` that ``start`` imports, transitively (relative
    imports and ``coordsim.*`` imports, also those inside functions), ``start`` included."""
    seen = {start: None}
    todo = [start]
    while todo:
        f = todo.pop()
        try:
            text = f.read_text(encoding="utf-8")
        except OSError:
            continue
        for dots, mod, names in _IMPORT.findall(text):
            parts = [p for p in mod.split(".") if p]
            if dots.startswith("coordsim"):
                base = root
            else:
                base = f.parent
                for _ in range(len(dots) - 1):
                    base = base.parent
            if root not in (base, *base.parents):
                continue
            for dep in _resolve(base, parts, [n.strip() for n in names.split(",") if n.strip()]):
                if dep not in seen:
                    seen[dep] = None
                    todo.append(dep)
    return sorted(seen)


def _sources(cls) -> tuple[Path, ...]:
    """The files whose Python source can change what a block of type ``cls`` computes: for our
    own types its module and every module of the package it imports (transitively), and this
    module; for a type from another package, every file of its top-level package (or its
    module file)."""
    here = Path(__file__).resolve()
    module = sys.modules.get(cls.__module__)
    path = getattr(module, "__file__", None)
    if path is None:
        return ()
    path = Path(path).resolve()
    if cls.__module__.split(".")[0] == __name__.split(".")[0]:
        return tuple(dict.fromkeys(_import_closure(here.parents[1], path) + [here]))
    top = sys.modules.get(cls.__module__.split(".")[0])
    top_path = Path(getattr(top, "__file__", None) or path).resolve()
    if top_path.name == "__init__.py":
        return tuple(sorted(top_path.parent.rglob("*.py")))
    return (top_path,)


def _fingerprint(cls) -> str | None:
    """A digest of the source behind ``cls`` (see :func:`_sources`) and the CasADi version;
    None when the source cannot be read (nothing is cached then)."""
    if cls.__module__ not in _FINGERPRINTS:
        files = _sources(cls)
        h = hashlib.sha256(f"{_FORMAT} casadi {ca.__version__}".encode())
        try:
            for f in files:
                h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
        except OSError:
            files = ()
        _FINGERPRINTS[cls.__module__] = h.hexdigest() if files else None
    return _FINGERPRINTS[cls.__module__]


def _entry_path(block: Block, key) -> Path | None:
    from .toolchain import cache_dir

    fp = _fingerprint(type(block))
    if fp is None:
        return None
    cls = type(block)
    text = repr((f"{cls.__module__}.{cls.__qualname__}",) + tuple(key[1:]))
    digest = hashlib.sha256((fp + "\n" + text).encode()).hexdigest()[:32]
    folder = cache_dir() / "symbolic"
    folder.mkdir(mode=0o700, exist_ok=True)
    return folder / f"block_{digest}.json"


def restore(block: Block, key) -> bool:
    """Fill ``block``'s functions from the disk cache entry of ``key`` (the block's type, name,
    sample time and parameter values, as :func:`~coordsim.engine.build.instantiate` makes it):
    True if there was a valid entry. Entries are checksummed like compiled libraries."""
    if not disk_cache_enabled():
        return False
    from .toolchain import cached_library

    try:
        path = _entry_path(block, key)
        if path is None or not cached_library(path)[0]:
            return False
        entry = json.loads(path.read_text())
        if entry.get("format") != _FORMAT or entry.get("block") != block.name:
            return False
        os.utime(path)  # the time of last use, for pruning
        fns = functions(block)
        fns._restore(entry)
    except Exception:  # noqa: BLE001 - an unreadable entry is rebuilt, never fatal
        block.__dict__.pop("_symbolic_functions", None)
        return False
    COUNTS["restored"] += 1
    return True


#: CPU seconds to read back one instruction of a kept function (deserialising it and parsing
#: the entry, measured on the bundled blocks: about 2.5e-6 s); both this and the time to
#: write a block's equations scale with the machine, so their ratio decides
READ_SECONDS_PER_INSTRUCTION = 2.5e-6


def worth_keeping(fns: "BlockFunctions") -> bool:
    """Whether reading ``fns`` back from the disk cache would take less than half the time
    their building took (a large unrolled search is written about as fast as it is read)."""
    built = [f for f in (fns._built.get("outputs", (None,))[0], fns._built.get("update"),
                         fns._built.get("derivatives")) if f is not None]
    n = sum(f.n_instructions() for f in built)
    return fns.build_seconds >= 2.0 * READ_SECONDS_PER_INSTRUCTION * n


def persist(block: Block, key) -> None:
    """Write ``block``'s checked functions to the disk cache entry of ``key`` (if not there);
    for a block whose functions are not worth keeping (:func:`worth_keeping`) the entry only
    records that it was checked and its feedthrough, so that a later build skips the check."""
    if not disk_cache_enabled():
        return
    from .toolchain import cached_library, store_library

    try:
        path = _entry_path(block, key)
        if path is None or cached_library(path)[0]:
            return
        fns = functions(block)
        entry = fns._persistable(with_functions=worth_keeping(fns))  # else: only "checked"
        if entry is None:
            return
        _prune(path.parent)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.new")
        tmp.write_text(json.dumps(entry))
        store_library(tmp, path)
    except Exception:  # noqa: BLE001 - a cache that cannot be written only costs time
        return


#: the disk cache's size bound: when a process first writes to a folder holding more than
#: this, the entries used longest ago go until half of it is left
DISK_CACHE_BYTES = 512 * 2**20
_PRUNED: set = set()


def _prune(folder: Path) -> None:
    if folder in _PRUNED:
        return
    _PRUNED.add(folder)
    entries = []
    for f in folder.glob("block_*.json"):
        try:
            st = f.stat()
        except OSError:
            continue
        entries.append((st.st_mtime, st.st_size, f))
    total = sum(e[1] for e in entries)
    if total <= DISK_CACHE_BYTES:
        return
    for _, size, f in sorted(entries):
        for victim in (f, f.with_name(f.name + ".sha256")):
            try:
                victim.unlink()
            except OSError:
                pass
        total -= size
        if total <= DISK_CACHE_BYTES // 2:
            break


# --------------------------------------------------------------------------------------------
# a block with symbolic parameters


@dataclass(frozen=True)
class SymbolicParameter:
    """One parameter made a symbol: its kind, the value's shape (floats: (1,)), the nominal value
    (row-major flattened) and ``symbol``, a column of ``size`` elements holding the value in
    row-major order (for a matrix ``M``: ``symbol[i * ncol + j] = M[i, j]``)."""

    name: str
    kind: str
    shape: tuple
    nominal: tuple
    symbol: ca.SX

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))


class SymbolicParameterError(Exception):
    """The parameters cannot be symbols for this block. ``reason``: ``"unknown"`` (no such
    parameter), ``"not_numeric"`` (not float/vector/matrix, or no value), ``"setup"`` (the
    block's setup needs the number; ``detail`` holds the error) or ``"sizes"`` (ports or state
    sizes change); ``param``: the parameter at fault (first two reasons). The message is a
    sentence fragment the caller may put into its own."""

    def __init__(self, message: str, reason: str, param: str | None = None, detail: str = ""):
        super().__init__(message)
        self.reason, self.param, self.detail = reason, param, detail


def symbolic_value(name: str, kind: str, value, symbol_name: str | None = None) -> tuple[object, SymbolicParameter]:
    """A symbol (named ``symbol_name``, default ``name``) standing for the numeric parameter
    ``name`` of ``kind`` (float, vector, matrix) whose value is ``value``: ``(what the block
    receives as the parameter, the SymbolicParameter)``."""
    arr = np.asarray(value, dtype=float)
    shape = (1,) if kind == "float" else tuple(arr.shape)
    n = int(np.prod(shape))
    sym = ca.SX.sym(symbol_name or name, n)
    if kind == "float":
        given = sym[0]
    elif kind == "vector":
        given = sym
    else:  # row-major flattening, like numpy
        given = ca.reshape(sym, shape[1], shape[0]).T
    return given, SymbolicParameter(name, kind, shape, tuple(float(v) for v in arr.ravel()), sym)


def with_symbolic_parameters(block: Block, names, keep_setup: bool | None = None):
    """``block`` rebuilt with ``ca.SX`` symbols for the numeric parameters ``names``.

    Returns ``(symbolic block, [SymbolicParameter per name])``. ``keep_setup``: copy the block
    and replace only the values in ``p`` (valid when the block reads these parameters only in
    its equations; default: when every one is declared ``tunable``), else instantiate the
    block type anew with the symbols (its ``setup`` sees them). Raises
    :class:`SymbolicParameterError` when a parameter is not numeric or has no value, when the
    block's setup needs the number, or when its ports or state sizes change."""
    cls = type(block)
    declared = {p.name: p for p in cls.PARAMS}
    raw = dict(block.p)
    out = []
    for pname in names:
        spec = declared.get(pname)
        if spec is None:
            raise SymbolicParameterError(f"block type '{cls.TYPE}' has no parameter '{pname}'", "unknown", pname)
        if spec.kind not in _KINDS or raw[pname] is None:
            raise SymbolicParameterError("only numeric (float, vector, matrix) parameters with a value can be symbols",
                                         "not_numeric", pname)
        raw[pname], sp = symbolic_value(pname, spec.kind, raw[pname], f"{block.name}.{pname}")
        out.append(sp)
    if keep_setup is None:
        keep_setup = all(declared[n].tunable for n in names)
    try:
        if keep_setup:
            sym_block = copy.copy(block)
            sym_block.__dict__.pop("_symbolic_functions", None)
            sym_block.p = {**block.p, **{n: raw[n] for n in names}}
        else:
            with warnings.catch_warnings():  # casadi warns when numpy code meets a symbol: treat as failure
                warnings.simplefilter("error", FutureWarning)
                sym_block = cls(block.name, raw, block.sample_time)
    except Exception as exc:  # noqa: BLE001 - the block's setup needs the numbers
        detail = f"{type(exc).__name__}: {(str(exc).strip().splitlines() or [''])[0]}"
        raise SymbolicParameterError(f"the block's setup needs their numeric value ({detail})", "setup",
                                     detail=detail) from None

    def sizes(b):
        return ([(p.name, p.size) for p in b.input_ports()], [(p.name, p.size) for p in b.output_ports()],
                (b.n_cstate, b.n_dstate, b.n_noise))

    if sizes(sym_block) != sizes(block):
        raise SymbolicParameterError("they change the block's ports or state size", "sizes")
    return sym_block, out


def evaluate_all(block: Block, t: float, k: float, x, z, w, u: dict, subst=None) -> np.ndarray:
    """Outputs (port order), then derivatives and update (where the engine calls them) of
    ``block`` at the given numbers, stacked into one 1-D array. ``subst``: ``(symbols, values)``
    put in for the free symbols (a block with symbolic parameters)."""
    fns = functions(block)
    ctx = Context(ca.SX(t), ca.SX(k), ca.SX(ca.DM(x)), ca.SX(ca.DM(z)), {n: ca.SX(ca.DM(v)) for n, v in u.items()},
                  ca.SX(ca.DM(w)), block.sample_time)
    parts = [ca.SX(v) for v in fns.call_outputs(ctx).values()]
    if fns.derivatives is not None:
        parts.append(fns.call_derivatives(ctx))
    if fns.update is not None:
        parts.append(fns.call_update(ctx))
    expr = ca.vertcat(*parts) if parts else ca.SX(0, 1)
    if subst is not None:
        expr = ca.substitute(expr, subst[0], ca.DM(subst[1]))
    return np.asarray(ca.evalf(expr), dtype=float).ravel()
