"""The escape hatch: a discrete block whose equations are plain Python (numpy) functions.

A diagram that uses one runs on the interpreted path (slower; the run says so).
"""
from __future__ import annotations

import ast
import importlib
import importlib.util
import sys
from pathlib import Path

import numpy as np

from ..engine.block import MAX_SIZE, Block, Context, Param, Port, register
from ..engine.errors import ParameterError, SimulationError
from ..engine.isolation import IsolatedBlock, user_interrupt


def check_callable(module: str, attr: str, param: str) -> None:
    """Check, without running any of its code, that ``module`` (a ``.py`` file or a dotted
    name) exists and, for a file, parses and binds ``attr`` at its top level; else
    :class:`ParameterError`. (Validation promises to run nothing: the module is imported only
    when a run starts, :func:`load_callable`.)"""
    if not module.endswith(".py"):
        try:
            found = importlib.util.find_spec(module)
        except (ImportError, ValueError) as exc:
            raise ParameterError(f"parameter 'module': cannot find '{module}': {exc}", "module") from None
        if found is None:
            raise ParameterError(f"parameter 'module': no module named '{module}'", "module")
        return
    path = Path(module)
    if not path.is_file():
        raise ParameterError(f"parameter 'module': file '{module}' not found", "module")
    try:
        tree = ast.parse(path.read_bytes(), str(path))
    except SyntaxError as exc:
        raise ParameterError(f"parameter 'module': '{module}' line {exc.lineno}: {exc.msg}", "module") from None
    except (OSError, ValueError) as exc:
        raise ParameterError(f"parameter 'module': cannot read '{module}': {exc}", "module") from None
    if attr not in _top_level_names(tree):
        raise ParameterError(f"parameter '{param}': module '{module}' has no function '{attr}'", param)


def _top_level_names(tree: ast.Module) -> set[str]:
    """Names a module binds at its top level (functions, classes, assignments, imports)."""
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, (ast.If, ast.Try, ast.With)):  # conditional definitions count
            names |= _top_level_names(ast.Module(body=[n for n in ast.walk(node) if isinstance(n, ast.stmt)
                                                       and n is not node], type_ignores=[]))
    return names


def load_callable(module: str, attr: str, param: str):
    """``module`` (a dotted module name or a ``.py`` file path) and a function name -> the callable."""
    mod_name = module
    try:
        if mod_name.endswith(".py"):
            path = Path(mod_name).resolve()
            if not path.is_file():
                raise ParameterError(f"parameter 'module': file '{mod_name}' not found", "module")
            key = f"coordsim_user_{abs(hash(str(path)))}"
            module = sys.modules.get(key)
            if module is None:
                spec_ = importlib.util.spec_from_file_location(key, path)
                module = importlib.util.module_from_spec(spec_)
                spec_.loader.exec_module(module)
                sys.modules[key] = module
        else:
            module = importlib.import_module(mod_name)
    except ParameterError:
        raise
    except (Exception, SystemExit) as exc:  # the module's own code failed, or tried to end the process
        raise ParameterError(f"parameter 'module': cannot import '{mod_name}': {type(exc).__name__}: {exc}",
                             "module") from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ParameterError(f"parameter '{param}': module '{mod_name}' has no function '{attr}'", param)
    return fn


@register
class PythonBlock(Block):
    """A discrete block computed by Python functions (interpreted path).

    ``module`` is a ``.py`` file (relative to the diagram) or an importable module name; in it,
    ``outputs_fn(t, z, u) -> {port: array}`` gives the outputs at a sample hit from the state
    ``z`` (1-D array) and the inputs ``u`` (dict of 1-D arrays); ``update_fn(t, z, u) -> z_next``
    (optional) advances the state. Ports and their sizes are declared by ``inputs`` and
    ``outputs`` (name -> size); ``feedthrough: false`` declares that no output depends on the
    inputs at the same instant (then ``outputs_fn`` receives an empty ``u``).

    ``isolate: true`` runs the module in a child process (:mod:`coordsim.engine.isolation`):
    a segmentation fault, ``abort()``, ``os._exit`` or a call that takes longer than
    ``timeout`` seconds of wall time (0: no limit) becomes this block's failure at its
    simulated time, with the samples before it kept; Ctrl-C still interrupts the run. Each
    call then costs a round trip between the processes (tens of microseconds). In either mode
    a ``SystemExit`` or a ``KeyboardInterrupt`` raised by the functions (not by a real Ctrl-C)
    is the block's failure, not the end of the process.
    """

    TYPE = "python"
    TIME_DOMAIN = "discrete"
    SYMBOLIC = False
    PARAMS = (
        Param("module", "path", doc="a .py file (relative to the diagram) or a dotted module name"),
        Param("outputs_fn", "str", doc="name of the function giving the outputs"),
        Param("update_fn", "str", None, doc="name of the function giving the next state (optional)"),
        Param("inputs", "any", None, doc="mapping input port -> size", maximum=MAX_SIZE),
        Param("outputs", "any", doc="mapping output port -> size", maximum=MAX_SIZE),
        Param("state0", "vector", None, doc="initial discrete state"),
        Param("feedthrough", "bool", True, doc="outputs depend on the inputs at the same instant"),
        Param("isolate", "bool", False, doc="run the module in a child process: a crash or hang of its code "
              "becomes this block's failure instead of the end of the run"),
        Param("timeout", "float", 60.0, doc="with isolate: longest wall time of one call of a function "
              "(0: no limit)", unit="s", minimum=0.0),
    )

    def setup(self):
        self._ins = self._ports("inputs", self.p["inputs"] or {})
        self._outs = self._ports("outputs", self.p["outputs"])
        if not self._outs:
            raise ParameterError("parameter 'outputs' must declare at least one port", "outputs")
        module = self.p["module"]
        if not module.endswith(".py"):
            module = Path(module).name  # a dotted name was resolved as a path by the loader
        self._module = module
        check_callable(module, self.p["outputs_fn"], "outputs_fn")
        if self.p["update_fn"]:
            check_callable(module, self.p["update_fn"], "update_fn")
        self._out_fn = self._upd_fn = None  # imported when a run starts
        self._child: IsolatedBlock | None = None
        z0 = self.p["state0"]
        self._z0 = np.zeros(0) if z0 is None else np.asarray(z0, dtype=float)
        if self._z0.size and not self.p["update_fn"]:
            raise ParameterError("a state needs 'update_fn'", "state0")
        self.n_dstate = self._z0.size

    @staticmethod
    def _ports(param, mapping):
        if not isinstance(mapping, dict) or not all(
                isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool) and v > 0 for k, v in mapping.items()):
            raise ParameterError(f"parameter '{param}' must map port names to positive sizes", param)
        return tuple(Port(k, v) for k, v in mapping.items())

    def input_ports(self):
        return self._ins

    def output_ports(self):
        return self._outs

    def feedthrough(self):
        if not self.p["feedthrough"]:
            return set()
        return {(i.name, o.name) for i in self._ins for o in self._outs}

    def initial_dstate(self):
        return self._z0.copy()

    def start(self, t0: float) -> None:
        """Import the module (its top-level code runs here, not at validation; with
        ``isolate``, in a new child process)."""
        if self.p["isolate"]:
            self.stop()
            self._child = IsolatedBlock(type(self), self.name, {**self.p, "isolate": False}, self.sample_time,
                                        self.p["timeout"])
            self._child.start(t0)
            return
        try:
            self._out_fn = load_callable(self._module, self.p["outputs_fn"], "outputs_fn")
            self._upd_fn = (load_callable(self._module, self.p["update_fn"], "update_fn")
                            if self.p["update_fn"] else None)
        except ParameterError as exc:
            raise SimulationError(f"block '{self.name}': {exc}") from None

    def stop(self) -> None:
        """End the child process of an isolated block (its temporary folder removed)."""
        child, self._child = getattr(self, "_child", None), None
        if child is not None:
            child.close()

    def _loaded(self):
        if self._out_fn is None and self._child is None:
            self.start(0.0)

    def _fail(self, fn: str, t, what: str):
        return SimulationError(f"block '{self.name}' ({self.p['module']}:{self.p[fn]}) at t = {float(t):.6g} s: {what}")

    def outputs(self, ctx: Context):
        self._loaded()
        if self._child is not None:
            return self._child.outputs(ctx)
        u = ctx.u if self.p["feedthrough"] else {}
        try:
            out = self._out_fn(float(ctx.t), np.array(ctx.z, dtype=float), dict(u))
        except (Exception, SystemExit, KeyboardInterrupt) as exc:  # sys.exit in user code is the block's failure
            if isinstance(exc, KeyboardInterrupt) and not user_interrupt(exc):
                raise  # the user's Ctrl-C
            raise self._fail("outputs_fn", ctx.t, f"raised {type(exc).__name__}: {exc}") from exc
        if not isinstance(out, dict):
            raise self._fail("outputs_fn", ctx.t, f"must return a dict port -> values, got {type(out).__name__}")
        res = {}
        for p in self._outs:
            if p.name not in out:
                raise self._fail("outputs_fn", ctx.t, f"returned no value for output '{p.name}'")
            try:
                v = np.atleast_1d(np.asarray(out[p.name], dtype=float)).ravel()
            except (TypeError, ValueError):
                raise self._fail("outputs_fn", ctx.t, f"output '{p.name}' is not numeric: {out[p.name]!r}") from None
            if v.size != p.size:
                raise self._fail("outputs_fn", ctx.t, f"returned {v.size} values for '{p.name}', declared {p.size}")
            res[p.name] = v
        return res

    def update(self, ctx: Context):
        self._loaded()
        if self._child is not None:
            return self._child.update(ctx)
        if self._upd_fn is None:
            return np.zeros(0)
        try:
            raw = self._upd_fn(float(ctx.t), np.array(ctx.z, dtype=float), dict(ctx.u))
            z = np.atleast_1d(np.asarray(raw, dtype=float)).ravel()
        except (Exception, SystemExit, KeyboardInterrupt) as exc:
            if isinstance(exc, KeyboardInterrupt) and not user_interrupt(exc):
                raise
            raise self._fail("update_fn", ctx.t, f"raised {type(exc).__name__}: {exc}") from exc
        if z.size != self.n_dstate:
            raise self._fail("update_fn", ctx.t, f"returned {z.size} values, the state has {self.n_dstate}")
        return z
