"""Signal sources: constant, step, ramp, sine, square, table, move, white_noise.

Sources have no inputs and one output ``y`` (``move`` also gives ``dy`` and ``ddy``), a
column of ``n`` elements. Vector parameters broadcast: a number (or a one-element list)
applies to every element; a list of ``n`` numbers sets each element; ``n`` is the common
length of the vector parameters, or ``size`` when given. ``unit`` labels the output port.

All sources are written in time ``t`` [s] and are symbolic. Without a ``sample_time`` they are
evaluated continuously; with one they are sampled at t = k*Ts and held. ``white_noise`` is
discrete only (one draw per sample).

Switching instants: the discontinuous sources (``step``, ``square``) are right-continuous:
at a switching instant they already give the new value. Because t = k*Ts is computed in
floating point, an instant that should fall exactly on a switch may land a few ulps before it;
instants within a relative tolerance ``SWITCH_RTOL`` (1e-9) of a switch are treated as the
switch itself.
"""
from __future__ import annotations

from typing import Mapping

import casadi as ca
import numpy as np

from ..engine.block import MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError

#: Relative tolerance with which t (or t/period) is taken to sit on a switching instant.
SWITCH_RTOL = 1e-9


def broadcast_params(
    p: Mapping, names: tuple[str, ...], size: int | None = None, finite: bool = True
) -> tuple[int, dict]:
    """Broadcast the vector parameters ``names`` of ``p`` to one common length.

    Returns ``(n, {name: 1-D float array of length n})``; parameters whose value is ``None``
    are left out. ``n`` is ``size`` if given, else the length of the longest parameter
    (1 if all are scalars). Raises :class:`ParameterError` naming the parameter that is empty,
    contains NaN (or +-inf when ``finite``) or has a length other than 1 and ``n``.
    """
    given = {k: np.asarray(p[k], dtype=float).ravel() for k in names if p.get(k) is not None}
    for k, v in given.items():
        if v.size == 0:
            raise ParameterError(f"parameter '{k}' must not be empty", k)
        if np.isnan(v).any() or (finite and np.isinf(v).any()):
            what = "finite numbers" if finite else "numbers (not NaN)"
            raise ParameterError(f"parameter '{k}' must hold {what}, got {v.tolist()}", k)
    longest = max(given, key=lambda k: given[k].size, default=None)
    n = size if size is not None else (given[longest].size if longest else 1)
    out = {}
    for k, v in given.items():
        if v.size not in (1, n):
            why = f"size = {size}" if size is not None else f"'{longest}' has {n}"
            raise ParameterError(
                f"parameter '{k}' has {v.size} elements; expected 1 or {n} ({why})", k
            )
        out[k] = np.broadcast_to(v, (n,)).copy()
    return n, out


def cycle_floor(r):
    """floor(r), with r within SWITCH_RTOL*max(|r|, 1) below an integer rounded up to it."""
    return ca.floor(r + SWITCH_RTOL * ca.fmax(ca.fabs(r), 1))


def _col(v: np.ndarray) -> ca.DM:
    return ca.DM(np.asarray(v, dtype=float).reshape(-1, 1))


def _finite(p: Mapping, name: str) -> float:
    value = p[name]
    if value is not None and not np.isfinite(value):
        raise ParameterError(f"parameter '{name}' must be a finite number, got {value}", name)
    return value


_SIZE = Param("size", "int", None, doc="output size when every vector parameter is a scalar", minimum=1, maximum=MAX_SIZE)
_UNIT = Param("unit", "str", "", doc="unit of the output y")


class _Source(Block):
    """Common part of the sources: vector parameters broadcast to one output ``y``."""

    VECTORS: tuple[str, ...] = ()

    def setup(self):
        self.n, self.v = broadcast_params(self.p, self.VECTORS, self.p.get("size"))

    def output_ports(self):
        return (Port("y", self.n, self.p["unit"]),)


@register
class Constant(_Source):
    """y = value.

    Ports: out ``y`` (size len(value), or ``size``). Params: ``value`` (vector, unit ``unit``).
    Sample time: any.
    """

    TYPE = "constant"
    TIME_DOMAIN = "any"
    CONSTANT_OUTPUT = True  # changes at no time of a run
    PARAMS = (Param("value", "vector", doc="the constant output"), _SIZE, _UNIT)
    VECTORS = ("value",)

    def outputs(self, ctx):
        return {"y": _col(self.v["value"])}


@register
class Step(_Source):
    """y = initial for t < step_time, final for t >= step_time.

    Ports: out ``y`` (size n). Params: ``step_time`` [s], ``initial``, ``final`` (vectors,
    broadcast). Right-continuous: at t = step_time (within a relative SWITCH_RTOL) y = final.
    Sample time: any.
    """

    TYPE = "step"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("step_time", "float", 0.0, doc="switching time", unit="s"),
        Param("initial", "vector", 0.0, doc="value before the step"),
        Param("final", "vector", 1.0, doc="value from the step on"),
        _SIZE,
        _UNIT,
    )
    VECTORS = ("initial", "final")

    def setup(self):
        super().setup()
        ts = _finite(self.p, "step_time")
        self.threshold = ts - SWITCH_RTOL * abs(ts)

    def outputs(self, ctx):
        return {"y": ca.if_else(ctx.t >= self.threshold, _col(self.v["final"]), _col(self.v["initial"]))}


@register
class Ramp(_Source):
    """y = initial + slope * max(t - start_time, 0).

    Ports: out ``y`` (size n). Params: ``slope`` [unit/s], ``start_time`` [s], ``initial``
    (vectors broadcast). Continuous in t. Sample time: any.
    """

    TYPE = "ramp"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("slope", "vector", 1.0, doc="rate of change from start_time on (unit/s)"),
        Param("start_time", "float", 0.0, unit="s"),
        Param("initial", "vector", 0.0, doc="value up to start_time"),
        _SIZE,
        _UNIT,
    )
    VECTORS = ("slope", "initial")

    def setup(self):
        super().setup()
        _finite(self.p, "start_time")

    def outputs(self, ctx):
        return {"y": _col(self.v["initial"]) + _col(self.v["slope"]) * ca.fmax(ctx.t - self.p["start_time"], 0)}


@register
class Sine(_Source):
    """y = bias + amplitude * sin(2*pi*frequency*t + phase), element-wise.

    Ports: out ``y`` (size n). Params (vectors broadcast): ``amplitude``, ``frequency`` [Hz],
    ``phase`` [rad], ``bias``. Sample time: any.
    """

    TYPE = "sine"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("amplitude", "vector", 1.0),
        Param("frequency", "vector", 1.0, unit="Hz"),
        Param("phase", "vector", 0.0, unit="rad"),
        Param("bias", "vector", 0.0),
        _SIZE,
        _UNIT,
    )
    VECTORS = ("amplitude", "frequency", "phase", "bias")

    def outputs(self, ctx):
        v = self.v
        arg = 2 * np.pi * _col(v["frequency"]) * ctx.t + _col(v["phase"])
        return {"y": _col(v["bias"]) + _col(v["amplitude"]) * ca.sin(arg)}


@register
class Square(_Source):
    """Square wave: y = bias + amplitude for the first ``duty`` fraction of each period, else
    y = bias - amplitude; the first period starts at t = 0 with +amplitude.

    With r = t/period, n = floor(r) and phase = r - n in [0, 1): y is high iff phase < duty.
    Right-continuous: at t = k*period it is already high, at t = (k + duty)*period already low.
    Both the floor and the comparison use a relative tolerance SWITCH_RTOL*max(|r|, 1), so that
    sampling at t = k*Ts with period an exact multiple of Ts switches exactly on the sample the
    arithmetic says, whatever the float rounding of k*Ts/period.

    Ports: out ``y`` (size n). Params: ``amplitude``, ``bias`` (vectors broadcast),
    ``period`` [s] (> 0), ``duty`` (0 < duty < 1, default 0.5). Sample time: any.
    """

    TYPE = "square"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("amplitude", "vector", 1.0),
        Param("period", "float", doc="period of the wave", unit="s"),
        Param("bias", "vector", 0.0),
        Param("duty", "float", 0.5, doc="fraction of the period spent high"),
        _SIZE,
        _UNIT,
    )
    VECTORS = ("amplitude", "bias")

    def setup(self):
        super().setup()
        period = _finite(self.p, "period")
        if not period > 0:
            raise ParameterError(f"parameter 'period' must be > 0, got {period}", "period")
        duty = self.p["duty"]
        if not 0 < duty < 1:
            raise ParameterError(f"parameter 'duty' must lie strictly between 0 and 1, got {duty}", "duty")

    def outputs(self, ctx):
        r = ctx.t / self.p["period"]
        phase = r - cycle_floor(r)
        high = phase < self.p["duty"] - SWITCH_RTOL * ca.fmax(ca.fabs(r), 1)
        sign = ca.if_else(high, 1, -1)
        return {"y": _col(self.v["bias"]) + _col(self.v["amplitude"]) * sign}


@register
class Table(Block):
    """Piecewise-linear function of time through breakpoints (times[i], values[i]).

    y(t) = values[0] for t < times[0]; linear interpolation between neighbouring breakpoints;
    values[-1] for t >= times[-1] (held beyond both ends). ``times`` is non-decreasing [s]; a
    time repeated twice makes a jump, and the table is right-continuous there (y = the second
    value). At a breakpoint y equals its value exactly.

    Ports: out ``y`` (size m). Params: ``times`` (N >= 2 numbers), ``values``: N numbers (m = 1)
    or N rows of m numbers. Written as an if_else chain (works on SX and DM). Sample time: any.
    """

    TYPE = "table"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("times", "vector", doc="breakpoint times, non-decreasing", unit="s"),
        Param("values", "any", doc="N values or N rows of m values"),
        _UNIT,
    )

    def setup(self):
        times = self.p["times"]
        if times.size < 2:
            raise ParameterError(f"parameter 'times' needs at least 2 breakpoints, got {times.size}", "times")
        if not np.isfinite(times).all():
            raise ParameterError("parameter 'times' must be finite", "times")
        dt = np.diff(times)
        if (dt < 0).any():
            i = int(np.argmax(dt < 0))
            raise ParameterError(
                f"parameter 'times' must be non-decreasing; times[{i + 1}] = {times[i + 1]} < times[{i}] = {times[i]}",
                "times",
            )
        if ((dt[1:] == 0) & (dt[:-1] == 0)).any():
            raise ParameterError("parameter 'times' repeats a time more than twice", "times")
        try:
            values = np.array(self.p["values"], dtype=float)
        except (TypeError, ValueError):
            raise ParameterError("parameter 'values' expects N numbers or N rows of numbers", "values") from None
        if values.ndim == 1:
            values = values.reshape(-1, 1)
        if values.ndim != 2 or values.shape[0] != times.size or values.shape[1] == 0:
            raise ParameterError(
                f"parameter 'values' must have one entry (or row) per breakpoint: {times.size} expected, "
                f"got shape {'x'.join(map(str, values.shape))}",
                "values",
            )
        if not np.isfinite(values).all():
            raise ParameterError("parameter 'values' must be finite", "values")
        self.times, self.values = times, values
        self.m = values.shape[1]

    def output_ports(self):
        return (Port("y", self.m, self.p["unit"]),)

    def outputs(self, ctx):
        t, T, V = ctx.t, self.times, self.values
        y = _col(V[0])
        for i in range(T.size - 1):
            if T[i + 1] > T[i]:
                slope = (V[i + 1] - V[i]) / (T[i + 1] - T[i])
                y = ca.if_else(t >= T[i], _col(V[i]) + _col(slope) * (t - T[i]), y)
        y = ca.if_else(t >= T[-1], _col(V[-1]), y)
        return {"y": y}


def _profile(kind: str, s):
    """Normalised move profile p(s), p'(s), p''(s) on s in [0, 1]: p(0) = 0, p(1) = 1 and
    p' = p'' = 0 at both ends."""
    if kind == "cycloidal":
        w = 2 * np.pi
        return s - ca.sin(w * s) / w, 1 - ca.cos(w * s), w * ca.sin(w * s)
    # quintic: 10 s^3 - 15 s^4 + 6 s^5
    return (
        s**3 * (10 - 15 * s + 6 * s**2),
        30 * s**2 * (1 - s) ** 2,
        60 * s * (1 - 3 * s + 2 * s**2),
    )


@register
class Move(Block):
    """Smooth point-to-point move from ``start`` to ``end`` between t0 and t1, with exact
    velocity and acceleration.

    With T = t1 - t0, s = clip((t - t0)/T, 0, 1), D = end - start:
    y = start + D p(s), dy = D p'(s)/T, ddy = D p''(s)/T^2, where
    cycloidal: p = s - sin(2 pi s)/(2 pi);  quintic: p = 10 s^3 - 15 s^4 + 6 s^5.
    Both have zero velocity and acceleration at s = 0 and s = 1 (outside the move dy = ddy = 0
    exactly). With ``repeat_period`` P (>= 2T) the motion goes back and forth: in each period
    starting at t0 + j P, start -> end during the first T, hold end until P/2, end -> start
    during the T after P/2, hold start until the period ends. Before t0, y = start.

    Ports: out ``y``, ``dy``, ``ddy`` (size n; units ``unit``, ``unit``/s, ``unit``/s^2).
    Params: ``start``, ``end`` (vectors broadcast), ``t0``, ``t1`` [s], ``profile``
    ("cycloidal" | "quintic"), ``repeat_period`` [s] (optional). Sample time: any.
    """

    TYPE = "move"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("start", "vector", doc="position before and at t0"),
        Param("end", "vector", doc="position at and after t1"),
        Param("t0", "float", 0.0, doc="start of the move", unit="s"),
        Param("t1", "float", doc="end of the move", unit="s"),
        Param("profile", "str", "cycloidal", choices=("cycloidal", "quintic")),
        Param("repeat_period", "float", None, doc="period of the back-and-forth cycle", unit="s"),
        _SIZE,
        _UNIT,
    )

    def setup(self):
        self.n, self.v = broadcast_params(self.p, ("start", "end"), self.p.get("size"))
        t0, t1 = _finite(self.p, "t0"), _finite(self.p, "t1")
        if not t1 > t0:
            raise ParameterError(f"parameter 't1' must be later than t0 = {t0}, got {t1}", "t1")
        P = _finite(self.p, "repeat_period")
        if P is not None and not P >= 2 * (t1 - t0) * (1 - SWITCH_RTOL):
            raise ParameterError(
                f"parameter 'repeat_period' must be at least 2*(t1 - t0) = {2 * (t1 - t0)}, got {P}",
                "repeat_period",
            )

    def output_ports(self):
        u = self.p["unit"]
        return (
            Port("y", self.n, u),
            Port("dy", self.n, f"{u}/s" if u else "1/s"),
            Port("ddy", self.n, f"{u}/s^2" if u else "1/s^2"),
        )

    def outputs(self, ctx):
        t0, T, P = self.p["t0"], self.p["t1"] - self.p["t0"], self.p["repeat_period"]
        start, D = _col(self.v["start"]), _col(self.v["end"] - self.v["start"])
        tau = ca.fmax(ctx.t - t0, 0)
        if P is None:
            back = 0
        else:
            half = cycle_floor(tau / (P / 2))  # index of the half period
            back = half - 2 * ca.floor(half / 2)  # 1 in the returning half
            tau = ca.fmax(tau - half * (P / 2), 0)
        s = ca.fmin(tau / T, 1)
        p, dp, ddp = _profile(self.p["profile"], s)
        inside = s < 1
        dp, ddp = ca.if_else(inside, dp, 0), ca.if_else(inside, ddp, 0)
        direction = 1 - 2 * back
        # returning half: y = end - D p(s) = start + D (1 - p(s))
        pos = back + direction * p
        return {"y": start + D * pos, "dy": D * (direction * dp / T), "ddy": D * (direction * ddp / T**2)}


@register
class WhiteNoise(Block):
    """Gaussian white noise: y(k) = mean + sqrt(variance) * w(k), element-wise.

    w(k) are independent standard-normal draws, one per element and sample (``ctx.w``,
    n_noise = n), taken from the engine's seeded generator, so runs are reproducible for a
    given seed. This is the seed's process noise xi(k) "with zero mean and variance R"
    (Eq. 7.21). Discrete only: one draw per sample hit, held in between.

    Ports: out ``y`` (size n). Params: ``mean``, ``variance`` (>= 0; vectors broadcast).
    Sample time: required (discrete).
    """

    TYPE = "white_noise"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("mean", "vector", 0.0),
        Param("variance", "vector", 1.0, doc="variance of each element (unit^2)"),
        _SIZE,
        _UNIT,
    )

    def setup(self):
        self.n, self.v = broadcast_params(self.p, ("mean", "variance"), self.p.get("size"))
        var = self.v["variance"]
        if (var < 0).any():
            raise ParameterError(f"parameter 'variance' must be >= 0, got {var.tolist()}", "variance")
        self.n_noise = self.n

    def output_ports(self):
        return (Port("y", self.n, self.p["unit"]),)

    def outputs(self, ctx):
        return {"y": _col(self.v["mean"]) + _col(np.sqrt(self.v["variance"])) * ctx.w}
