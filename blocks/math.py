"""Static arithmetic blocks: gain, sum, product, mux, demux.

All are memoryless with direct feedthrough; with a ``sample_time`` they sample and hold,
without one they are evaluated continuously.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import Block, Param, Port, register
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
        Param("size", "int", 1, doc="port size when k is a scalar", minimum=1),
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
    PARAMS = (
        Param("signs", "str", "++", doc="one '+' or '-' per input"),
        Param("size", "int", 1, minimum=1),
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
