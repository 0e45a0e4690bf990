"""Transport delay: a signal delayed by a constant or variable time of any length.

A delay line sampled at the block's own sample time h; see :class:`TransportDelay`.
"""
from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import numpy as np

from ..engine.block import MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError

INTERPOLATIONS = ("hold", "linear")
_EPS = 1e-9  # delays within 1e-9 samples of a whole number of samples are that whole number


def _common_step(a: float, b: float) -> float:
    """The largest step dividing both a and b (numbers given to ~1e-9 s), e.g. 0.01 for 0.06, 0.05."""
    fa, fb = Fraction(a).limit_denominator(10 ** 9), Fraction(b).limit_denominator(10 ** 9)
    den = fa.denominator * fb.denominator // math.gcd(fa.denominator, fb.denominator)
    num = math.gcd(int(fa * den), int(fb * den))
    return num / den


@register
class TransportDelay(Block):
    """Transport delay y(t) = u(t - D) for a constant or a variable delay D of any length (s).

    Ports: in ``u`` (size ``size``), in ``d`` (size 1, the delay in s; only with
    ``variable: true``); out ``y`` (size ``size``, same unit as ``u``). Discrete: the block
    samples ``u`` at its ``sample_time`` h (a continuous or a discrete signal, seen at the
    sample instants t_k = k h like any discrete block) and its output is held between samples
    (exact zero-order hold), so h is the time resolution of the delayed signal.

    State: the delay line [u_{k-1}; u_{k-2}; ...; u_{k-N}] (N = ceil(D_max / h) samples of
    ``size`` elements), shifted by one sample at every hit. (Not a ring buffer with an index:
    the engine's discrete state is a function z_next = F(z, u) returning the whole vector each
    hit, and CasADi has no symbolic indexing, so writing at a moving index costs N selects and
    reading at a moving index N more; the shift is N plain copies and a constant delay reads a
    fixed element.) Before the start the input is taken as ``initial``: y = ``initial`` until
    the delayed signal arrives.

    Semantics at the sample t_k, with the delay in samples q = D / h (``delay``, or the input
    ``d`` at t_k clamped to [``min_delay``, ``max_delay``]) and s_j = u(t_{k-j}) (s_0 = u(t_k),
    the current input):

    * ``interpolation: hold`` (default): y(t_k) = s_j with j = ceil(q), i.e. the value at
      t_k - D of the zero-order-hold reconstruction of the samples. Exact -- y(t) = u(t - D)
      at every t -- for an input that is piecewise constant between sample instants of the
      block (any discrete signal whose sample time is a multiple of h) and a delay that is a
      whole number of samples. A constant ``delay`` that is not a whole number of samples is
      refused (it would be rounded up to the next sample): give a sample time dividing the
      delay and the input's sample time (e.g. h = 10 ms for 60 ms behind a 50 ms loop).
    * ``interpolation: linear``: y(t_k) = (1 - f) s_m + f s_{m+1}, m = floor(q), f = q - m:
      linear interpolation between the two samples around t_k - D. Exact for an input linear
      in time; for a smooth input the error at the sample instants is at most
      h^2 / 8 * max|u''| (the output is then held over [t_k, t_k + h)).

    A whole-sample delay (q = n) gives y(t_k) = u(t_{k-n}) in both modes. The output depends
    on the current input (direct feedthrough) only when the delay can be below one sample
    (``hold``: q = 0; ``linear``: q < 1); a delay of at least one sample can close a loop.
    """

    TYPE = "transport_delay"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("size", "int", 1, minimum=1, maximum=MAX_SIZE, doc="size of u and y"),
        Param("delay", "float", None, unit="s", minimum=0.0,
              doc="constant delay D (s); leave out with variable: true"),
        Param("variable", "bool", False, doc="read the delay from the input port 'd' (s) at every sample"),
        Param("max_delay", "float", None, unit="s", minimum=0.0,
              doc="variable delay: the largest delay (the length of the delay line); larger d is clamped"),
        Param("min_delay", "float", 0.0, unit="s", minimum=0.0,
              doc="variable delay: smaller d is clamped to it (>= one sample: no direct feedthrough)"),
        Param("interpolation", "str", "hold", choices=INTERPOLATIONS,
              doc="hold: the ZOH value at t - D (exact for piecewise-constant inputs); linear: "
                  "linear interpolation between the samples around t - D"),
        Param("initial", "vector", 0.0, doc="the input before t = 0 (output until the delayed signal arrives)"),
    )

    def setup(self):
        p = self.p
        n = p["size"]
        h = self.sample_time
        init = np.atleast_1d(p["initial"])
        if init.size not in (1, n):
            raise ParameterError(f"parameter 'initial' needs 1 or {n} values, got {init.size}", "initial")
        self._init = np.broadcast_to(init, (n,)).astype(float)
        self.n = n
        if p["variable"]:
            if p["delay"] is not None:
                raise ParameterError("give either 'delay' (constant) or 'variable: true' with the input 'd', "
                                     "not both", "delay")
            if p["max_delay"] is None:
                raise ParameterError("a variable delay needs 'max_delay' (s): the length of the delay line",
                                     "max_delay")
            if p["min_delay"] > p["max_delay"]:
                raise ParameterError(f"'min_delay' {p['min_delay']:g} s exceeds 'max_delay' "
                                     f"{p['max_delay']:g} s", "min_delay")
            d_max = p["max_delay"]
        else:
            if p["delay"] is None:
                raise ParameterError("give the constant 'delay' (s), or 'variable: true' to read it from "
                                     "the input 'd'", "delay")
            for name in ("max_delay",):
                if p[name] is not None:
                    raise ParameterError(f"'{name}' applies to a variable delay (variable: true)", name)
            d_max = p["delay"]
        if h is None:  # TIME_DOMAIN discrete: the loader reports the missing sample time itself
            self._q_const, self.N = None, 0
            return
        q = d_max / h
        whole = round(q)
        is_whole = abs(q - whole) <= _EPS * max(1.0, q)
        if not p["variable"]:
            if p["interpolation"] == "hold" and not is_whole:
                step = _common_step(p["delay"], h)
                raise ParameterError(
                    f"delay {p['delay']:g} s is not a whole number of samples of sample_time {h:g} s: with "
                    f"interpolation: hold it would be rounded up to {math.ceil(q) * h:g} s. For an input held "
                    f"at a sample time T give the block a sample_time dividing both the delay and T (here at "
                    f"most {step:g} s divides {p['delay']:g} s and {h:g} s), or interpolation: linear",
                    "delay")
            self._q_const = float(whole) if is_whole else q
        else:
            self._q_const = None
        self.N = int(whole) if is_whole else int(math.ceil(q))
        self.n_dstate = self.N * n

    def input_ports(self):
        ports = (Port("u", self.n),)
        if self.p["variable"]:
            ports += (Port("d", 1, "s", doc="the delay at this sample"),)
        return ports

    def output_ports(self):
        return (Port("y", self.n),)

    def state_names(self):
        return [f"u[k-{j + 1}][{i}]" for j in range(self.N) for i in range(self.n)]

    def initial_dstate(self):
        return np.tile(self._init, self.N)

    # -- equations ----------------------------------------------------------------------
    def _sample(self, ctx, j):
        """s_j = u(t_{k-j}): the current input for j = 0, else element j - 1 of the delay line."""
        if j == 0:
            return ctx.u["u"]
        n = self.n
        return ctx.z[(j - 1) * n:j * n]

    def outputs(self, ctx):
        p, h = self.p, ctx.dt
        if self._q_const is not None:  # constant delay: fixed elements of the delay line
            q = self._q_const
            m = int(math.floor(q + _EPS))
            f = q - m
            if f <= _EPS:
                return {"y": self._sample(ctx, m)}
            return {"y": (1 - f) * self._sample(ctx, m) + f * self._sample(ctx, m + 1)}
        q = ca.fmin(ca.fmax(ctx.u["d"][0], p["min_delay"]), p["max_delay"]) / h
        q_min = p["min_delay"] / h
        if p["interpolation"] == "hold":
            # y = s_ceil(q): s_j is taken while q > j - 1 (+ the whole-sample tolerance)
            first = 1 if q_min > _EPS else 0
            y = self._sample(ctx, first)
            for j in range(first + 1, self.N + 1):
                y = ca.if_else(q > j - 1 + _EPS, self._sample(ctx, j), y)
            return {"y": y}
        # linear: hat weights max(0, 1 - |q - j|) sum to 1 for 0 <= q <= N; a q within the
        # whole-sample tolerance of an integer is that integer (exactly one weight is 1)
        nearest = ca.floor(q + 0.5)
        q = ca.if_else(ca.fabs(q - nearest) <= _EPS * ca.fmax(1, q), nearest, q)
        first = 1 if q_min >= 1 - _EPS else 0
        y = 0
        for j in range(first, self.N + 1):
            y = y + ca.fmax(0, 1 - ca.fabs(q - j)) * self._sample(ctx, j)
        return {"y": y}

    def update(self, ctx):
        n = self.n
        if self.N == 1:
            return ctx.u["u"]
        return ca.vertcat(ctx.u["u"], ctx.z[:(self.N - 1) * n])
