"""Blocks whose equations are written in the diagram as expression strings.

``ode`` is a continuous plant x' = f(t, x, u, p), y = h(t, x, u, p); ``expression`` is a
source y = r(t) with, on request, its first and second time derivatives taken symbolically.
The expression language is :mod:`coordsim.engine.expressions` (no ``eval``): numbers, the
declared names, ``+ - * / **``, comparisons, ``sin cos tan exp log sqrt abs atan2 tanh min
max if_else ...`` and ``pi``. ``t`` is the time in s.
"""
from __future__ import annotations

from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..engine.block import MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError
from ..engine.expressions import ExpressionError, check_symbol_name, parse_expression

_TIME = "t"


def _name_list(value: Any, param: str, what: str) -> list[str]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, (list, tuple)) or not value:
        raise ParameterError(f"parameter '{param}' expects a non-empty list of {what} names", param)
    names = []
    for v in value:
        _check_name(v, param)
        names.append(v)
    return names


def _check_name(name: Any, param: str) -> None:
    why = check_symbol_name(name)
    if why is None and name == _TIME:
        why = "'t' is reserved for time"
    if why is not None:
        raise ParameterError(f"parameter '{param}': {why}", param)


def _claim(taken: dict[str, str], name: str, kind: str, param: str) -> None:
    if name in taken:
        raise ParameterError(
            f"parameter '{param}': name '{name}' is already declared as {taken[name]}", param)
    taken[name] = kind


def _parameters(value: Any, taken: dict[str, str]) -> dict[str, ca.DM]:
    """``parameters``: mapping name -> number or list of numbers (then index it, p[0])."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ParameterError("parameter 'parameters' expects a mapping name -> number", "parameters")
    out = {}
    for name, v in value.items():
        _check_name(name, "parameters")
        _claim(taken, name, "a parameter", "parameters")
        try:
            if isinstance(v, bool):
                raise TypeError
            arr = np.asarray(v, dtype=float)
            if arr.ndim > 1 or arr.size == 0:
                raise TypeError
        except (TypeError, ValueError):
            raise ParameterError(
                f"parameter 'parameters': '{name}' expects a number or a list of numbers, got {v!r}",
                "parameters") from None
        out[name] = ca.DM(arr.reshape(-1))
    return out


def _expr_list(value: Any, param: str, port: str) -> list[str]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = str(value)
    if isinstance(value, str):
        return [value]
    if (isinstance(value, (list, tuple)) and value
            and all(isinstance(v, (str, int, float)) and not isinstance(v, bool) for v in value)):
        return [str(v) for v in value]
    raise ParameterError(
        f"parameter '{param}': port '{port}' expects an expression or a list of expressions, "
        f"got {value!r}", param)


def _parse_all(texts: list[str], symbols: Mapping[str, Any], param: str, label) -> list:
    out = []
    for i, text in enumerate(texts):
        try:
            out.append(parse_expression(text, symbols))
        except ExpressionError as exc:
            raise ParameterError(f"parameter '{param}' ({label(i)}): {exc}", param) from None
    return out


def _output_map(value: Any, param: str) -> dict[str, list[str]]:
    """Mapping port -> expression(s); a bare expression or list means one port ``y``."""
    if isinstance(value, (str, list, tuple)):
        value = {"y": value}
    if not isinstance(value, Mapping) or not value:
        raise ParameterError(
            f"parameter '{param}' expects a mapping port name -> expression or list of expressions",
            param)
    out = {}
    for port, exprs in value.items():
        if not isinstance(port, str) or not port.isidentifier():
            raise ParameterError(f"parameter '{param}': {port!r} is not a valid port name", param)
        out[port] = _expr_list(exprs, param, port)
    return out


def _units(value: Any, ports: set[str]) -> dict[str, str]:
    if value is None:
        return {}
    if not isinstance(value, Mapping) or not all(isinstance(u, str) for u in value.values()):
        raise ParameterError("parameter 'units' expects a mapping port name -> unit string", "units")
    for port in value:
        if port not in ports:
            raise ParameterError(
                f"parameter 'units': no port '{port}' (ports: {', '.join(sorted(ports))})", "units")
    return dict(value)


def _column(items: list) -> Any:
    return ca.vertcat(*items) if items else ca.SX(0, 1)


@register
class Ode(Block):
    """A continuous plant given by expressions:  x' = f(t, x, u, p),  y = h(t, x, u, p).

    Parameters: ``states`` (list of names; x = [states...], initial ``x0``, default 0);
    ``rhs`` (one expression per state, its time derivative); ``inputs`` (a list of scalar
    input names, or a mapping name -> size; an input of size n > 1 is used as u[0] ... u[n-1]);
    ``parameters`` (mapping name -> number, or list of numbers used as p[i]); ``outputs``
    (mapping port -> expression or list of expressions; default one port ``x`` with the whole
    state); ``units`` (mapping port -> unit string, optional).
    Ports: every declared input is its own input port; one output port per ``outputs`` entry,
    sized by its list. ``t`` is the time in s. An output that uses an input feeds it through.
    Continuous only.
    """

    TYPE = "ode"
    TIME_DOMAIN = "continuous"
    PARAMS = (
        Param("states", "any", doc="list of state names"),
        Param("rhs", "expr", doc="one expression per state: its time derivative"),
        Param("inputs", "any", None, doc="list of scalar input names, or mapping name -> size", maximum=MAX_SIZE),
        Param("parameters", "any", None, doc="mapping name -> number (or list of numbers)"),
        Param("outputs", "any", None, doc="mapping port -> expression(s); default port x = state"),
        Param("x0", "vector", None, doc="initial state, one number per state (default 0)"),
        Param("units", "any", None, doc="mapping port name -> unit"),
    )

    def setup(self):
        p = self.p
        taken: dict[str, str] = {_TIME: "time"}
        self.states = _name_list(p["states"], "states", "state")
        for s in self.states:
            _claim(taken, s, "a state", "states")
        self.n_cstate = len(self.states)

        self.input_sizes = self._inputs(p["inputs"], taken)
        params = _parameters(p["parameters"], taken)

        t = ca.SX.sym("t")
        x = ca.SX.sym("x", self.n_cstate)
        u = {name: ca.SX.sym(name, n) for name, n in self.input_sizes.items()}
        symbols: dict[str, Any] = {_TIME: t, **params, **u}
        symbols.update({s: x[i] for i, s in enumerate(self.states)})

        rhs = list(p["rhs"]) if isinstance(p["rhs"], tuple) else [p["rhs"]]
        if len(rhs) != self.n_cstate:
            raise ParameterError(
                f"parameter 'rhs' expects {self.n_cstate} expression{'s' * (self.n_cstate != 1)} "
                f"(one per state {', '.join(self.states)}), got {len(rhs)}", "rhs")
        f = _parse_all(rhs, symbols, "rhs", lambda i: f"d{self.states[i]}/dt")

        if p["outputs"] is None:
            out_exprs = {"x": [x]}
            self.output_sizes = {"x": self.n_cstate}
        else:
            texts = _output_map(p["outputs"], "outputs")
            out_exprs = {
                port: _parse_all(ex, symbols, "outputs", lambda i, port=port: f"port '{port}', element {i}")
                for port, ex in texts.items()
            }
            self.output_sizes = {port: len(ex) for port, ex in texts.items()}
        self.units = _units(p["units"], set(self.input_sizes) | set(self.output_sizes))

        x0 = p["x0"]
        self.x0 = np.zeros(self.n_cstate) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if self.x0.size != self.n_cstate:
            raise ParameterError(
                f"parameter 'x0' expects {self.n_cstate} numbers (one per state), got {self.x0.size}", "x0")

        # Inlined when called on SX; fixed names since block and user names need not be C identifiers.
        args = [t, x, *u.values()]
        self._rhs = ca.Function("ode_rhs", args, [_column(f)])
        self._out = ca.Function("ode_outputs", args, [_column(out_exprs[k]) for k in self.output_sizes])

    @staticmethod
    def _inputs(value: Any, taken: dict[str, str]) -> dict[str, int]:
        if value is None:
            return {}
        if isinstance(value, (list, tuple, str)):
            value = {n: 1 for n in _name_list(value, "inputs", "input")}
        if not isinstance(value, Mapping):
            raise ParameterError("parameter 'inputs' expects a list of names or a mapping name -> size",
                                 "inputs")
        sizes = {}
        for name, n in value.items():
            _check_name(name, "inputs")
            _claim(taken, name, "an input", "inputs")
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ParameterError(
                    f"parameter 'inputs': size of '{name}' must be a positive integer, got {n!r}", "inputs")
            sizes[name] = n
        return sizes

    def input_ports(self):
        return tuple(Port(n, k, self.units.get(n, "")) for n, k in self.input_sizes.items())

    def output_ports(self):
        return tuple(Port(n, k, self.units.get(n, "")) for n, k in self.output_sizes.items())

    def initial_cstate(self):
        return self.x0.copy()

    def state_names(self):
        return list(self.states)

    def _args(self, ctx):
        return [ctx.t, ctx.x, *[ctx.u[n] for n in self.input_sizes]]

    def outputs(self, ctx):
        values = self._out.call(self._args(ctx))
        return dict(zip(self.output_sizes, values))

    def derivatives(self, ctx):
        return self._rhs.call(self._args(ctx))[0]


@register
class Expression(Block):
    """A source y(t) given by expressions in the time ``t`` (s).

    Ports: no inputs; outputs named by the user. ``outputs``: mapping port -> expression or
    list of expressions (a bare expression or list means one port ``y``); ``parameters``: mapping name -> number usable in them;
    ``derivatives``: 0, 1 or 2 adds, for every port ``name``, ``name_dot`` = dy/dt and with 2
    also ``name_ddot`` = d2y/dt2, differentiated symbolically (so a desired trajectory
    q_d(t) also gives q_d' and q_d'' to a computed-torque servo). ``units``: mapping port ->
    unit; derivative ports get ``unit/s`` and ``unit/s^2``. No inputs, no state; continuous,
    or with a sample time the values at the hits t = k Ts, held in between.
    """

    TYPE = "expression"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("outputs", "any", doc="mapping port -> expression(s) in t"),
        Param("derivatives", "int", 0, doc="0, 1 or 2: add <port>_dot and <port>_ddot", minimum=0),
        Param("parameters", "any", None, doc="mapping name -> number (or list of numbers)"),
        Param("units", "any", None, doc="mapping port name -> unit of the value"),
    )

    def setup(self):
        p = self.p
        order = p["derivatives"]
        if order > 2:
            raise ParameterError(f"parameter 'derivatives' expects 0, 1 or 2, got {order}", "derivatives")
        taken: dict[str, str] = {_TIME: "time"}
        params = _parameters(p["parameters"], taken)
        t = ca.SX.sym("t")
        symbols = {_TIME: t, **params}
        texts = _output_map(p["outputs"], "outputs")
        self.units = _units(p["units"], set(texts))

        values: dict[str, Any] = {}
        self.port_info: dict[str, tuple[int, str]] = {}
        for port, ex in texts.items():
            y = _column(_parse_all(ex, symbols, "outputs", lambda i, port=port: f"port '{port}', element {i}"))
            unit = self.units.get(port, "")
            values[port] = y
            self.port_info[port] = (len(ex), unit)
            for k, suffix in enumerate(("_dot", "_ddot")[:order]):
                name = port + suffix
                if name in texts:
                    raise ParameterError(
                        f"parameter 'outputs': port '{name}' clashes with the derivative of '{port}'",
                        "outputs")
                y = ca.jacobian(y, t)
                values[name] = y
                self.port_info[name] = (len(ex), unit + ("/s", "/s^2")[k] if unit else "")
        ports = list(values)
        self._f = ca.Function("expression_outputs", [t], [values[k] for k in ports])

    def output_ports(self):
        return tuple(Port(n, size, unit) for n, (size, unit) in self.port_info.items())

    def outputs(self, ctx):
        return dict(zip(self.port_info, self._f.call([ctx.t])))
