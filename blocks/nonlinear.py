"""Static nonlinear elements: saturation, dead_zone, dead_zone_saturation (seed Eq. 7.22).

All are memoryless, element-wise and symbolic, with direct feedthrough from ``u`` to ``y``
(both of size n). Vector parameters broadcast: a number applies to every element, a list of n
numbers sets each element; n is the common length of the vector parameters, or ``size``.
Bounds may be +-inf (YAML ``.inf``). With a ``sample_time`` they sample and hold; without one
they are evaluated continuously.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError
from .sources import broadcast_params

_SIZE = Param("size", "int", None, doc="port size when every vector parameter is a scalar", minimum=1, maximum=MAX_SIZE)


def _col(v: np.ndarray) -> ca.DM:
    return ca.DM(np.asarray(v, dtype=float).reshape(-1, 1))


def _ordered(v: dict, lo: str, hi: str, hi_param: str | None = None) -> None:
    bad = v[lo] > v[hi]
    if bad.any():
        i = int(np.argmax(bad))
        name = hi_param or hi
        raise ParameterError(
            f"parameter '{name}' must be >= {lo} element-wise; element {i}: {hi} = {v[hi][i]} < {lo} = {v[lo][i]}",
            name,
        )


class _Elementwise(Block):
    def input_ports(self):
        return (Port("u", self.n),)

    def output_ports(self):
        return (Port("y", self.n),)


@register
class Saturation(_Elementwise):
    """y = min(max(u, lower), upper), element-wise.

    Ports: in ``u``, out ``y`` (size n). Params: ``lower`` <= ``upper`` (vectors broadcast,
    +-inf allowed). Sample time: any.
    """

    TYPE = "saturation"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("lower", "vector", doc="lower limit (-.inf: none)", allow_inf=True),
        Param("upper", "vector", doc="upper limit (.inf: none)", allow_inf=True),
        _SIZE,
    )

    def setup(self):
        self.n, self.v = broadcast_params(self.p, ("lower", "upper"), self.p["size"], finite=False)
        _ordered(self.v, "lower", "upper")

    def outputs(self, ctx):
        return {"y": ca.fmin(ca.fmax(ctx.u["u"], _col(self.v["lower"])), _col(self.v["upper"]))}


@register
class DeadZone(_Elementwise):
    """Dead zone: y = 0 inside the band lower < u < upper, element-wise.

    The band is [-width, width] (``width`` >= 0) or [``lower``, ``upper``] (lower <= upper);
    give one or the other. Outside the band (boundaries included):

    * ``mode: pass`` (default; the seed's dead zone, Eq. 7.22): y = u. y jumps at the edges.
    * ``mode: shift`` (Simulink's Dead Zone): y = u - upper for u >= upper, u - lower for
      u <= lower; y is continuous.

    Ports: in ``u``, out ``y`` (size n). Sample time: any.
    """

    TYPE = "dead_zone"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("width", "vector", None, doc="half-width of a symmetric band [-width, width]"),
        Param("lower", "vector", None, doc="lower edge of the band"),
        Param("upper", "vector", None, doc="upper edge of the band"),
        Param("mode", "str", "pass", doc="pass: u passes outside the band; shift: u - edge", choices=("pass", "shift")),
        _SIZE,
    )

    def setup(self):
        p = self.p
        if p["width"] is not None:
            if p["lower"] is not None or p["upper"] is not None:
                raise ParameterError("parameter 'width' excludes 'lower' and 'upper': give one or the other", "width")
            self.n, v = broadcast_params(p, ("width",), p["size"], finite=False)
            if (v["width"] < 0).any():
                raise ParameterError(f"parameter 'width' must be >= 0, got {v['width'].tolist()}", "width")
            self.v = {"lower": -v["width"], "upper": v["width"]}
        else:
            for k in ("lower", "upper"):
                if p[k] is None:
                    raise ParameterError(f"missing parameter '{k}' (or give 'width' for a symmetric band)", k)
            self.n, self.v = broadcast_params(p, ("lower", "upper"), p["size"], finite=False)
            _ordered(self.v, "lower", "upper")

    def outputs(self, ctx):
        u, lo, hi = ctx.u["u"], _col(self.v["lower"]), _col(self.v["upper"])
        if self.p["mode"] == "pass":
            y = ca.if_else(ca.logic_and(u > lo, u < hi), 0, u)
        else:
            y = ca.if_else(u >= hi, u - hi, ca.if_else(u <= lo, u - lo, 0))
        return {"y": y}


@register
class DeadZoneSaturation(_Elementwise):
    """The seed's actuator of dead zone and saturation, Eq. (7.22), as printed:

        y = 0                     if |u| <  dead_zone
        y = u_min                 if |u| >= dead_zone and u < u_min
        y = u                     if |u| >= dead_zone and u_min <= u <= u_max
        y = u_max                 if |u| >= dead_zone and u > u_max

    At |u| = dead_zone exactly the input passes (saturated), it is not zeroed. Equal to
    saturation(dead_zone(u, mode=pass)) when u_min <= 0 <= u_max.

    Ports: in ``u``, out ``y`` (size n). Params: ``dead_zone`` (>= 0), ``u_min`` <= ``u_max``
    (vectors broadcast). Seed values (Sec. 7.5): dead_zone 5 or 7, U_min -10, U_max 10.
    Sample time: any.
    """

    TYPE = "dead_zone_saturation"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("dead_zone", "vector", doc="half-width of the dead band"),
        Param("u_min", "vector", doc="lower actuator limit U_min (-.inf: none)", allow_inf=True),
        Param("u_max", "vector", doc="upper actuator limit U_max (.inf: none)", allow_inf=True),
        _SIZE,
    )

    def setup(self):
        self.n, self.v = broadcast_params(self.p, ("dead_zone", "u_min", "u_max"), self.p["size"], finite=False)
        if (self.v["dead_zone"] < 0).any():
            raise ParameterError(
                f"parameter 'dead_zone' must be >= 0, got {self.v['dead_zone'].tolist()}", "dead_zone"
            )
        _ordered(self.v, "u_min", "u_max")

    def outputs(self, ctx):
        u, v = ctx.u["u"], self.v
        clipped = ca.fmin(ca.fmax(u, _col(v["u_min"])), _col(v["u_max"]))
        return {"y": ca.if_else(ca.fabs(u) < _col(v["dead_zone"]), 0, clipped)}
