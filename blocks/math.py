"""Static arithmetic blocks: gain, sum, product, mux, demux, selector.

All are memoryless with direct feedthrough; with a ``sample_time`` they sample and hold,
without one they are evaluated continuously.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError


@register
class Gain(Block):
    """y = K u.

    Ports: in ``u`` (size n), out ``y`` (size m). ``k`` is a number (then m = n = ``size``)
    or an m x n matrix.
    """

    TYPE = "gain"
    PARAMS = (
        Param("k", "matrix", doc="scalar or m x n gain matrix"),
        Param("size", "int", 1, doc="port size when k is a scalar", minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        k = self.p["k"]
        if k.shape == (1, 1):
            self.K = float(k[0, 0]) * np.eye(self.p["size"])
        else:
            self.K = k
        self.m, self.n = self.K.shape

    def input_ports(self):
        return (Port("u", self.n),)

    def output_ports(self):
        return (Port("y", self.m),)

    def outputs(self, ctx):
        return {"y": ca.mtimes(ca.DM(self.K), ctx.u["u"])}


@register
class Sum(Block):
    """y = sum_i s_i u_i with signs s_i from ``signs`` (e.g. "+-" gives y = u1 - u2).

    Ports: in ``u1`` .. ``uN`` (N = len(signs)), out ``y``; all of size ``size``.
    """

    TYPE = "sum"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    PARAMS = (
        Param("signs", "str", "++", doc="one '+' or '-' per input"),
        Param("size", "int", 1, minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        signs = self.p["signs"]
        if not signs or set(signs) - {"+", "-"}:
            raise ParameterError("parameter 'signs' must be a string of '+' and '-', e.g. '+-'", "signs")

    def input_ports(self):
        return tuple(Port(f"u{i + 1}", self.p["size"]) for i in range(len(self.p["signs"])))

    def output_ports(self):
        return (Port("y", self.p["size"]),)

    def outputs(self, ctx):
        y = 0
        for i, s in enumerate(self.p["signs"]):
            y = y + ctx.u[f"u{i + 1}"] if s == "+" else y - ctx.u[f"u{i + 1}"]
        return {"y": y}


def _sizes(value, name: str) -> list[int]:
    """A list of positive port sizes from ``value`` (a list of integers, or N for N scalars)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [1] * int(value) if float(value).is_integer() and value >= 1 else None
    ok = isinstance(value, (list, tuple)) and len(value) > 0 and all(
        isinstance(s, (int, float)) and not isinstance(s, bool) and float(s).is_integer() and s >= 1
        for s in value
    )
    if not ok:
        raise ParameterError(
            f"parameter '{name}' expects a non-empty list of positive integers (or a number of scalar ports)",
            name,
        )
    return [int(s) for s in value]


@register
class Product(Block):
    """Element-wise product and quotient: y = u1 op2 u2 op3 u3 ..., ops from ``ops``.

    ``ops`` holds one '*' or '/' per input, applied left to right starting from 1: "**" gives
    y = u1*u2, "*/" gives y = u1/u2, "/" gives y = 1/u1. Division by zero follows IEEE
    arithmetic (inf or nan), it is not trapped.

    Ports: in ``u1`` .. ``uN`` (N = len(ops)), out ``y``; all of size ``size``.
    """

    TYPE = "product"
    PARAMS = (
        Param("ops", "str", "**", doc="one '*' or '/' per input"),
        Param("size", "int", 1, minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        ops = self.p["ops"]
        if not ops or set(ops) - {"*", "/"}:
            raise ParameterError("parameter 'ops' must be a string of '*' and '/', e.g. '*/'", "ops")

    def input_ports(self):
        return tuple(Port(f"u{i + 1}", self.p["size"]) for i in range(len(self.p["ops"])))

    def output_ports(self):
        return (Port("y", self.p["size"]),)

    def outputs(self, ctx):
        y = None
        for i, op in enumerate(self.p["ops"]):
            u = ctx.u[f"u{i + 1}"]
            if op == "*":
                y = u if y is None else y * u
            else:
                y = 1 / u if y is None else y / u
        return {"y": y}


@register
class Mux(Block):
    """Concatenation: y = [u1; u2; ...; uN].

    Ports: in ``u1`` .. ``uN`` of sizes ``sizes`` (a list, or N meaning N scalars), out ``y``
    of size sum(sizes).
    """

    TYPE = "mux"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    PARAMS = (Param("sizes", "any", doc="sizes of the inputs u1..uN, or N scalar inputs", maximum=MAX_SIZE),)

    def setup(self):
        self.sizes = _sizes(self.p["sizes"], "sizes")

    def input_ports(self):
        return tuple(Port(f"u{i + 1}", s) for i, s in enumerate(self.sizes))

    def output_ports(self):
        return (Port("y", sum(self.sizes)),)

    def outputs(self, ctx):
        return {"y": ca.vertcat(*(ctx.u[f"u{i + 1}"] for i in range(len(self.sizes))))}


@register
class Demux(Block):
    """Split: [y1; y2; ...; yN] = u.

    Ports: in ``u`` of size sum(sizes), out ``y1`` .. ``yN`` of sizes ``sizes`` (a list, or N
    meaning N scalars).
    """

    TYPE = "demux"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    PARAMS = (Param("sizes", "any", doc="sizes of the outputs y1..yN, or N scalar outputs", maximum=MAX_SIZE),)

    def setup(self):
        self.sizes = _sizes(self.p["sizes"], "sizes")

    def input_ports(self):
        return (Port("u", sum(self.sizes)),)

    def output_ports(self):
        return tuple(Port(f"y{i + 1}", s) for i, s in enumerate(self.sizes))

    def outputs(self, ctx):
        u, out, at = ctx.u["u"], {}, 0
        for i, s in enumerate(self.sizes):
            out[f"y{i + 1}"] = u[at:at + s]
            at += s
        return out


@register
class Selector(Block):
    """Pick elements: y[j] = u[indices[j]] (0-based indices; repeats allowed).

    Ports: in ``u`` of size ``size`` (default max(indices) + 1), out ``y`` of size
    len(indices).
    """

    TYPE = "selector"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    PARAMS = (
        Param("indices", "any", doc="0-based indices into u"),
        Param("size", "int", None, doc="size of the input u", minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        idx = self.p["indices"]
        if isinstance(idx, int) and not isinstance(idx, bool):
            idx = [idx]
        if not (
            isinstance(idx, (list, tuple)) and idx
            and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in idx)
        ):
            raise ParameterError("parameter 'indices' expects a non-empty list of integers >= 0", "indices")
        self.indices = list(idx)
        self.n = self.p["size"] if self.p["size"] is not None else max(idx) + 1
        if max(idx) >= self.n:
            raise ParameterError(
                f"parameter 'indices' holds {max(idx)}, out of range for an input of size {self.n}", "indices"
            )

    def input_ports(self):
        return (Port("u", self.n),)

    def output_ports(self):
        return (Port("y", len(self.indices)),)

    def outputs(self, ctx):
        u = ctx.u["u"]
        return {"y": ca.vertcat(*(u[i] for i in self.indices))}
