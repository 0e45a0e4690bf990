"""Discrete servo controllers: the PID family."""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError


def _gain(name: str, value, size: int) -> np.ndarray:
    if isinstance(value, ca.SX):  # a symbol (an exported FMU's parameter): a column of `size`
        v = ca.vec(value)
        if v.numel() not in (1, size):
            raise ParameterError(f"parameter '{name}' must be a number or a list of {size} numbers", name)
        return ca.repmat(v, size, 1) if v.numel() == 1 else v
    v = np.asarray(value, dtype=float).ravel()
    if v.size == 1:
        v = np.full(size, float(v[0]))
    elif v.size != size:
        raise ParameterError(
            f"parameter '{name}' must be a number or a list of {size} numbers (one per channel), got {v.size}",
            name,
        )
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"parameter '{name}' must contain finite numbers only", name)
    return v


@register
class PID(Block):
    """Discrete PID controller, ideal parallel form, element-wise on ``size`` channels.

    Error: e(k) = sign * (r(k) - y(k)) on inputs ``r`` and ``y``, or e(k) = sign * e_in(k) on the
    single input ``e`` when ``error_input`` is true. ``sign`` = -1 gives u = Kp (y - r), the
    stable sign for plants with negative DC gain (seed Ch. 3.5 linear plant, Ch. 7.5 boiler).

        u(k) = sat( kp e(k) + ki I(k) + D(k) ),    Ts = the block's sample time,

    integral I by ``integrator`` (all at rest before k = 0: I(-1) = 0, e(-1) = 0):
        forward:     I(k) = I(k-1) + Ts e(k-1)              (u(k) uses past errors only)
        backward:    I(k) = I(k-1) + Ts e(k)                (I(k) = Ts sum_{j=0..k} e(j))
        trapezoidal: I(k) = I(k-1) + Ts (e(k) + e(k-1)) / 2
    derivative by backward difference, optionally filtered (``N`` in 1/s, the bandwidth of
    kd N s / (s + N) discretised by backward Euler; no filter when N is omitted):
        D(k) = kd (e(k) - e(k-1)) / Ts                      (no filter)
        D(k) = (D(k-1) + kd N (e(k) - e(k-1))) / (1 + N Ts)  (filter N)
    With e(-1) = 0 a nonzero e(0) gives a derivative kick at k = 0 (the controller is the
    exact discrete transfer function from rest).

    ``gain_form``: "time" (default) means ki is in 1/s and kd in s as written above;
    "sample" means the gains act on plain sums and differences of samples,
    u = kp e + ki sum e + kd (e(k) - e(k-1)), i.e. ki_time = ki / Ts and kd_time = kd Ts. The
    seed's Ch. 7.5 PI, u(k) = -Kp (y_d(k) - y(k)) - K_I sum_{i=0..k} (y_d(i) - y(i)) (no Ts), is
    kp = 2.2, ki = 0.3, sign = -1, integrator = backward, gain_form = sample.

    Output limits ``u_min``/``u_max`` (numbers or per channel) saturate u. With
    ``anti_windup`` (clamping, default on) the integral is not advanced at a sample where the
    unsaturated output lies beyond a limit and the integral increment pushes it further out.

    Ports: in ``r``, ``y`` (or ``e``), out ``u``; all of size ``size``. State: [I(k-1) (or I(k)
    for forward), e(k-1), D(k-1)] per channel. Discrete; Ts = the block's ``sample_time``.
    """

    TYPE = "pid"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("kp", "vector", doc="proportional gain (number or one per channel)"),
        Param("ki", "vector", 0.0, doc="integral gain (1/s with gain_form time)"),
        Param("kd", "vector", 0.0, doc="derivative gain (s with gain_form time)"),
        Param("sign", "int", 1, doc="+1: e = r - y; -1: e = y - r", choices=(1, -1)),
        Param("error_input", "bool", False, doc="take the error on one input 'e' instead of 'r' and 'y'"),
        Param("integrator", "str", "backward", choices=("forward", "backward", "trapezoidal")),
        Param("gain_form", "str", "time", doc="time: ki*Ts*sum, kd*diff/Ts; sample: ki*sum, kd*diff",
              choices=("time", "sample")),
        Param("N", "float", None, doc="derivative filter bandwidth in 1/s (default: no filter)", unit="1/s"),
        Param("u_min", "vector", None, doc="lower output limit (default: none)", allow_inf=True),
        Param("u_max", "vector", None, doc="upper output limit (default: none)", allow_inf=True),
        Param("anti_windup", "bool", True, doc="clamp the integral while the output saturates"),
        Param("size", "int", 1, doc="number of channels", minimum=1, maximum=MAX_SIZE),
    )

    def setup(self):
        m = self.m = self.p["size"]
        self.kp = _gain("kp", self.p["kp"], m)
        self.ki = _gain("ki", self.p["ki"], m)
        self.kd = _gain("kd", self.p["kd"], m)
        if self.p["N"] is not None and not (np.isfinite(self.p["N"]) and self.p["N"] > 0):
            raise ParameterError(f"parameter 'N' must be a positive number (1/s), got {self.p['N']}", "N")
        self.u_min = None if self.p["u_min"] is None else _gain("u_min", self.p["u_min"], m)
        self.u_max = None if self.p["u_max"] is None else _gain("u_max", self.p["u_max"], m)
        if self.u_min is not None and self.u_max is not None and np.any(self.u_min > self.u_max):
            raise ParameterError("parameter 'u_min' must not exceed 'u_max'", "u_min")
        if self.sample_time is not None and not self.sample_time > 0:
            raise ParameterError(f"the sample time must be positive, got {self.sample_time}", "sample_time")
        self.n_dstate = 3 * m

    def input_ports(self):
        if self.p["error_input"]:
            return (Port("e", self.m),)
        return (Port("r", self.m), Port("y", self.m))

    def output_ports(self):
        return (Port("u", self.m),)

    def _ts(self, ctx) -> float:
        ts = ctx.dt if ctx.dt is not None else self.sample_time
        if ts is None:
            raise ParameterError(f"block '{self.name}' (pid) needs a sample_time", "sample_time")
        return float(ts)

    def _compute(self, ctx):
        m, ts = self.m, self._ts(ctx)
        if self.p["gain_form"] == "sample":
            ki, kd = self.ki / ts, self.kd * ts
        else:
            ki, kd = self.ki, self.kd
        Ki, Kd, Kp = (v if isinstance(v, ca.SX) else ca.DM(v) for v in (ki, kd, self.kp))
        z = ctx.z
        z_int, e_prev, d_prev = z[0:m], z[m:2 * m], z[2 * m:3 * m]
        if self.p["error_input"]:
            e = self.p["sign"] * ctx.u["e"]
        else:
            e = self.p["sign"] * (ctx.u["r"] - ctx.u["y"])

        N = self.p["N"]
        if N is None:
            d = Kd * (e - e_prev) / ts
        else:
            d = (d_prev + Kd * N * (e - e_prev)) / (1.0 + N * ts)
        p = Kp * e

        method = self.p["integrator"]
        if method == "forward":
            i_used, increment = z_int, ts * e  # the new error enters the next sample's integral
        elif method == "backward":
            increment = ts * e
            i_used = z_int + increment
        else:
            increment = ts * (e + e_prev) / 2.0
            i_used = z_int + increment

        limited = self.u_min is not None or self.u_max is not None
        if limited and self.p["anti_windup"]:
            v = p + Ki * i_used + d
            push = Ki * increment
            hold = ca.DM.zeros(m, 1)
            if self.u_max is not None:
                hold = ca.logic_or(hold, ca.logic_and(v > ca.DM(self.u_max), push > 0))
            if self.u_min is not None:
                hold = ca.logic_or(hold, ca.logic_and(v < ca.DM(self.u_min), push < 0))
            if method == "forward":
                i_next = ca.if_else(hold, z_int, z_int + increment)
            else:
                i_used = ca.if_else(hold, z_int, i_used)
                i_next = i_used
        else:
            i_next = z_int + increment if method == "forward" else i_used

        u = p + Ki * i_used + d
        if self.u_max is not None:
            u = ca.fmin(u, ca.DM(self.u_max))
        if self.u_min is not None:
            u = ca.fmax(u, ca.DM(self.u_min))
        return u, ca.vertcat(i_next, e, d)

    def outputs(self, ctx):
        return {"u": self._compute(ctx)[0]}

    def update(self, ctx):
        return self._compute(ctx)[1]
