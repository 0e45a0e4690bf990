"""The computing-delay / output-loss element of the seed's Chapter 8.

Placed on a discrete controller's output, it models the time xi the controller needs to compute
its output: the sample taken at t_k = k Ts produces a new value that reaches the plant only at
t_k + xi. The engine splits the hold interval exactly at t_k + xi inside the continuous
integration (no rounding to a substep).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError

DISTRIBUTIONS = ("constant", "uniform", "normal", "histogram")
OVERRUN = ("lose", "error")


def _phi(w):
    """Standard normal CDF (maps a standard-normal draw to a uniform one)."""
    return 0.5 * (1 + ca.erf(w / np.sqrt(2.0)))


@register
class ComputingDelay(Block):
    """Computing time delay and output loss, seed Ch. 8 (delay problem 0 < xi < Ts; loss problem xi >= Ts).

    Ports: in ``u`` (size n, the controller's output), optional in ``trigger`` (size 1, with
    ``loss_trigger``); out ``y`` (size n, what the plant receives), ``xi`` (the delay drawn at
    this sample, s), ``lost`` (1 if this sample's output was lost, else 0). Discrete, at the
    controller's sample time Ts.

    At each sample t_k the delay xi_k is ``delay`` (``distribution: constant``), drawn from
    U(low, high), a normal N(mean, std^2) truncated at 0, or an empirical ``histogram``
    (bin ``edges`` and ``weights``), from the engine's seeded noise. The output is *lost* when
    xi_k >= Ts, or by an explicit pattern: ``loss_count`` consecutive losses starting at
    ``loss_start`` (s) or at the first sample where ``trigger >= loss_threshold``, or
    independently with probability ``loss_probability``. A lost output is not updated: the
    previous value is held (the seed's loss problem). Otherwise y switches from its previous
    value to u(t_k) exactly at t_k + xi_k (with xi_k = 0, at t_k itself).

    ``on_overrun`` says what a delay xi >= Ts means. ``lose``: the output is lost (above).
    ``error``: refused when the block is built (``coordsim validate``): a constant delay
    >= Ts, a uniform ``high`` >= Ts, a histogram reaching Ts, or any normal delay (unbounded).
    Not given: a constant delay >= Ts is refused -- a controller that is never heard is almost
    never what a constant delay that long means; that is a transport delay (the
    ``transport_delay`` block) -- while random draws >= Ts are lost, per draw.
    """

    TYPE = "computing_delay"
    UNIT_PRESERVING = True  # y is in the unit of its inputs
    TIME_DOMAIN = "discrete"
    LOOP_BREAK = True  # loop analysis breaks a feedback loop at its output
    PARAMS = (
        Param("size", "int", 1, minimum=1, maximum=MAX_SIZE, doc="size of u and y"),
        Param("delay", "float", 0.0, unit="s", minimum=0.0, tunable=True, doc="constant computing delay xi"),
        Param("distribution", "str", "constant", choices=DISTRIBUTIONS, doc="how xi is drawn at each sample"),
        Param("low", "float", 0.0, unit="s", tunable=True, doc="uniform: lower end"),
        Param("high", "float", 0.0, unit="s", tunable=True, doc="uniform: upper end"),
        Param("mean", "float", 0.0, unit="s", tunable=True, doc="normal: mean"),
        Param("std", "float", 0.0, unit="s", minimum=0.0, tunable=True, doc="normal: standard deviation (truncated at 0)"),
        Param("edges", "vector", None, unit="s", doc="histogram: bin edges (increasing)"),
        Param("weights", "vector", None, doc="histogram: bin weights (one per bin)"),
        Param("loss_start", "float", None, unit="s", doc="start time of a run of loss_count lost outputs"),
        Param("loss_count", "int", 0, minimum=0, doc="number of consecutive lost outputs"),
        Param("loss_trigger", "bool", False, doc="start the run of losses when the input 'trigger' >= loss_threshold"),
        Param("loss_threshold", "float", 0.0, doc="threshold of the trigger input"),
        Param("loss_probability", "float", 0.0, minimum=0.0, doc="independent loss probability per sample"),
        Param("initial", "vector", 0.0, doc="output before the first value arrives"),
        Param("on_overrun", "str", None, choices=OVERRUN,
              doc="xi >= Ts: lose the output, or refuse it (not given: refuse a constant xi >= Ts, lose random draws)"),
    )

    def setup(self):
        p = self.p
        n = p["size"]
        init = np.atleast_1d(p["initial"])
        if init.size not in (1, n):
            raise ParameterError(f"parameter 'initial' needs 1 or {n} values, got {init.size}", "initial")
        self._init = np.broadcast_to(init, (n,)).astype(float)
        if p["loss_probability"] > 1:
            raise ParameterError("parameter 'loss_probability' must be in [0, 1]", "loss_probability")
        dist = p["distribution"]
        if dist == "uniform" and not p["high"] >= p["low"] >= 0:
            raise ParameterError("uniform delay needs 0 <= low <= high", "high")
        if dist == "histogram":
            edges, weights = p["edges"], p["weights"]
            if edges is None or weights is None:
                raise ParameterError("histogram delay needs 'edges' and 'weights'", "edges")
            if edges.size != weights.size + 1 or np.any(np.diff(edges) <= 0) or edges[0] < 0:
                raise ParameterError("'edges' must be increasing, >= 0, one more than 'weights'", "edges")
            if np.any(weights < 0) or weights.sum() <= 0:
                raise ParameterError("'weights' must be >= 0 and not all zero", "weights")
        self._check_overrun()
        if p["loss_trigger"] and p["loss_start"] is not None:
            raise ParameterError("give either 'loss_start' or 'loss_trigger', not both", "loss_trigger")
        self.n = n
        # z = [before (n), after (n), t_switch, losses_left, run_started]
        self.n_dstate = 2 * n + 3
        self.n_noise = 2  # one draw for xi, one for independent losses

    def _check_overrun(self):
        """Refuse a delay that reaches the sample time unless loss was asked for (``on_overrun``)."""
        p, ts = self.p, self.sample_time
        mode = p["on_overrun"]
        if mode == "lose" or ts is None:
            return
        dist = p["distribution"]
        if dist == "constant":
            d = p["delay"]
            if not isinstance(d, (int, float)) or d < ts:  # (a symbol: a batched, tunable delay)
                return
            what, param = f"the constant delay {d:g} s is >= the sample time {ts:g} s", "delay"
        elif mode is None:
            return  # random draws >= Ts: the loss problem, per draw
        elif dist == "uniform" and p["high"] >= ts:
            what, param = f"the uniform delay reaches {p['high']:g} s >= the sample time {ts:g} s", "high"
        elif dist == "histogram" and p["edges"][-1] > ts:
            what, param = f"the histogram delay reaches {p['edges'][-1]:g} s > the sample time {ts:g} s", "edges"
        elif dist == "normal":
            what, param = "a normal delay exceeds any sample time with some probability", "on_overrun"
        else:
            return
        raise ParameterError(
            f"{what}: every such output would be lost (the plant would keep the previous value). "
            f"For a delay longer than a sample use a transport_delay block (type: transport_delay, "
            f"a sample_time dividing the delay); to model lost outputs say on_overrun: lose",
            param)

    def input_ports(self):
        ports = (Port("u", self.n),)
        if self.p["loss_trigger"]:
            ports += (Port("trigger", 1),)
        return ports

    def output_ports(self):
        return (Port("y", self.n), Port("xi", 1, "s"), Port("lost", 1))

    def state_names(self):
        n = self.n
        return ([f"y_before[{i}]" for i in range(n)] + [f"y_after[{i}]" for i in range(n)]
                + ["t_switch", "losses_left", "run_started"])

    def initial_dstate(self):
        return np.concatenate([self._init, self._init, [0.0, 0.0, 0.0]])

    # -- the engine's split-hold interface ---------------------------------------------
    def needs_split(self) -> bool:
        """False when every switch falls on a sample instant (a constant, numeric zero delay)."""
        d = self.p["delay"]
        return not (self.p["distribution"] == "constant" and isinstance(d, (int, float)) and d == 0)

    def held_values(self, z):
        """(port, value before the switch, value after, absolute switch time) from the state."""
        n = self.n
        return "y", z[:n], z[n:2 * n], z[2 * n]

    # -- equations ----------------------------------------------------------------------
    def _xi(self, w0):
        p = self.p
        dist = p["distribution"]
        if dist == "constant":
            d = p["delay"]
            if isinstance(d, ca.SX):  # a tunable (batched) delay: keep the symbol
                return d
            return ca.SX(d) if isinstance(w0, ca.SX) else ca.DM(d)
        if dist == "uniform":
            return p["low"] + (p["high"] - p["low"]) * _phi(w0)
        if dist == "normal":
            return ca.fmax(0, p["mean"] + p["std"] * w0)
        edges, weights = p["edges"], p["weights"] / p["weights"].sum()
        cdf = np.concatenate([[0.0], np.cumsum(weights)])
        uu = _phi(w0)
        xi = edges[0]
        for i in range(weights.size):  # inverse CDF, linear inside each bin
            if weights[i] <= 0:
                continue
            inside = edges[i] + (uu - cdf[i]) / weights[i] * (edges[i + 1] - edges[i])
            xi = ca.if_else(uu >= cdf[i], inside, xi)
        return ca.fmin(xi, edges[-1])

    def _decide(self, ctx):
        p, n = self.p, self.n
        z, t = ctx.z, ctx.t
        before, after, t_sw = z[:n], z[n:2 * n], z[2 * n]
        left, started = z[2 * n + 1], z[2 * n + 2]
        effective = ca.if_else(t >= t_sw, after, before)
        xi = self._xi(ctx.w[0])
        if p["loss_trigger"]:
            start_now = ca.logic_and(started == 0, ctx.u["trigger"][0] >= p["loss_threshold"])
        elif p["loss_start"] is not None:
            start_now = ca.logic_and(started == 0, t >= p["loss_start"] - 1e-9 * max(1.0, ctx.dt))
        else:
            start_now = ca.SX(0) if isinstance(t, ca.SX) else ca.DM(0)
        left = ca.if_else(start_now, p["loss_count"], left)
        started = ca.if_else(start_now, 1, started)
        by_pattern = left > 0
        by_chance = _phi(ctx.w[1]) < p["loss_probability"] if p["loss_probability"] > 0 else 0
        lost = ca.logic_or(ca.logic_or(xi >= ctx.dt, by_pattern), by_chance)
        left = ca.if_else(by_pattern, left - 1, left)
        return xi, lost, effective, left, started

    def outputs(self, ctx):
        xi, lost, effective, _, _ = self._decide(ctx)
        now = ca.logic_and(ca.logic_not(lost), xi <= 0)
        return {"y": ca.if_else(now, ctx.u["u"], effective), "xi": xi, "lost": ca.if_else(lost, 1, 0)}

    def update(self, ctx):
        xi, lost, effective, left, started = self._decide(ctx)
        after = ca.if_else(lost, effective, ctx.u["u"])
        t_sw = ca.if_else(lost, ctx.t, ctx.t + xi)
        return ca.vertcat(effective, after, t_sw, left, started)
