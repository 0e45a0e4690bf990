"""Neural-network controller trained on line by the plant-output error (seed Ch. 7.2-7.5).

:class:`ThreeLayerNet` is the three-layer sigmoid perceptron of Fig. 7.2 (scalar nodes,
fully connected); :class:`NNController` (YAML type ``nn_controller``) is the direct NN
controller of Fig. 7.1/7.3 whose weights, thresholds and input-tap buffers are its
discrete state.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..engine.block import MAX_NETWORK, Block, Param, Port, register
from ..engine.errors import ParameterError


def sigmoid(a):
    """1 / (1 + exp(-a)), elementwise, on CasADi values."""
    return 1.0 / (1.0 + ca.exp(-a))


@dataclass(frozen=True)
class NetParams:
    """Weights of a :class:`ThreeLayerNet`: ``W`` (n_hidden x n_in, INPUT -> HIDDEN),
    ``theta1`` (n_hidden x 1), ``W1`` (n_out x n_hidden, HIDDEN -> OUTPUT), ``theta2`` (n_out x 1)."""

    W: object
    theta1: object
    W1: object
    theta2: object


@dataclass(frozen=True)
class Activations:
    """One forward pass: input ``x`` (n_in), hidden ``X1`` (n_hidden), output ``X2`` (n_out)."""

    x: object
    X1: object
    X2: object


@dataclass(frozen=True)
class ThreeLayerNet:
    """Three-layer perceptron of the seed's Fig. 7.2 with sigmoid HIDDEN and OUTPUT nodes.

    Forward pass (Ch. 7.2 steps 1-2, Ch. 7.4 steps A-B):
    ``X1 = s(W x + theta1)``, ``X2 = s(W1 X1 + theta2)``, s(a) = 1/(1 + exp(-a)).

    The parameter vector is ``[vec(W), theta1, vec(W1), theta2]`` with ``vec`` stacking
    columns (CasADi's reshape order). A network of vector-valued nodes with full weighting
    matrices (Ch. 4.4, Ch. 7.6) is this network with n_hidden = (hidden nodes) x (node size)
    and the same updates, so one class serves SISO and MIMO controllers.
    """

    n_in: int
    n_hidden: int
    n_out: int

    @property
    def size(self) -> int:
        return self.n_hidden * self.n_in + self.n_hidden + self.n_out * self.n_hidden + self.n_out

    @property
    def activation_size(self) -> int:
        return self.n_in + self.n_hidden + self.n_out

    def unpack(self, v) -> NetParams:
        """Split a parameter column (CasADi SX/DM) of length :attr:`size`."""
        a, b = self.n_in, self.n_hidden
        i = 0
        W = ca.reshape(v[i:i + b * a], b, a)
        i += b * a
        theta1 = v[i:i + b]
        i += b
        W1 = ca.reshape(v[i:i + self.n_out * b], self.n_out, b)
        i += self.n_out * b
        theta2 = v[i:i + self.n_out]
        return NetParams(W, theta1, W1, theta2)

    @staticmethod
    def pack(p: NetParams):
        return ca.vertcat(ca.vec(p.W), p.theta1, ca.vec(p.W1), p.theta2)

    def forward(self, p: NetParams, x) -> Activations:
        X1 = sigmoid(ca.mtimes(p.W, x) + p.theta1)
        X2 = sigmoid(ca.mtimes(p.W1, X1) + p.theta2)
        return Activations(x, X1, X2)

    def backprop(self, p: NetParams, act: Activations, signal, gains, backprop_weights: str = "updated") -> NetParams:
        """One BP step (Ch. 7.2 steps 3-5, Ch. 7.4 steps C-E, Ch. 7.6 steps C-E).

        ``signal`` (n_out) replaces the network-output error X2^d - X2 of Eq. 7.3; for the
        controller it is e_s = D^T (y_d - y) of Eq. 7.13 with dy/du replaced by its sign.
        ``gains = (g_out, g_hidden, g_theta_out, g_theta_hidden)``.
        ``backprop_weights``: ``"updated"`` propagates the hidden delta through W1(t + dt)
        as the seed prints it (Ch. 7.2 step 4, Ch. 7.6 step D); ``"current"`` through
        W1(t), the exact gradient.
        """
        g_out, g_hid, g_th_out, g_th_hid = gains
        delta1 = signal * act.X2 * (1.0 - act.X2)                    # Eq. 7.11 / 7.17
        W1_new = p.W1 + g_out * ca.mtimes(delta1, act.X1.T)          # Eq. 7.10 / 7.17
        W1_bp = W1_new if backprop_weights == "updated" else p.W1
        delta_h = ca.mtimes(W1_bp.T, delta1) * act.X1 * (1.0 - act.X1)
        W_new = p.W + g_hid * ca.mtimes(delta_h, act.x.T)
        return NetParams(
            W=W_new,
            theta1=p.theta1 + g_th_hid * delta_h,
            W1=W1_new,
            theta2=p.theta2 + g_th_out * delta1,
        )

    def initial(self, rng: np.random.Generator, spread: float) -> np.ndarray:
        """Uniform(-spread, spread) weights drawn in the order W, theta1, W1, theta2 (W and W1
        drawn row by row), returned as a packed parameter vector."""
        W = rng.uniform(-spread, spread, (self.n_hidden, self.n_in))
        theta1 = rng.uniform(-spread, spread, self.n_hidden)
        W1 = rng.uniform(-spread, spread, (self.n_out, self.n_hidden))
        theta2 = rng.uniform(-spread, spread, self.n_out)
        return np.concatenate([W.flatten(order="F"), theta1, W1.flatten(order="F"), theta2])

    def names(self) -> list[str]:
        a, b, c = self.n_in, self.n_hidden, self.n_out
        return (
            [f"W[{j},{i}]" for i in range(a) for j in range(b)]
            + [f"theta1[{j}]" for j in range(b)]
            + [f"W1[{k},{j}]" for j in range(b) for k in range(c)]
            + [f"theta2[{k}]" for k in range(c)]
        )


_RANGE_DOC = (
    "input scaling (Eq. 4.12) x_s = (x - lo)/(hi - lo): one row [lo, hi] for all channels "
    "or one row per channel; the default [0, 1] leaves the signal unscaled"
)


@register
class NNController(Block):
    """Direct NN controller trained by the system-output error with the system direction D(G).

    Ports: in ``yd`` (size m, desired plant output, unit ``y_unit``), in ``y`` (size m,
    measured plant output), out ``u`` (size n, control command, unit ``u_unit``); m x n is the
    shape of ``direction``. Discrete; sample time = the block's ``sample_time`` (Ts = 8 s in
    the seed's boiler, Ch. 7.5).

    Network input at hit k (Ch. 7.4, Ch. 7.5), each group an m-vector per tap, scaled by
    Eq. 4.12 with ``yd_range`` / ``y_range`` / ``e_range``:
    ``yd(k) .. yd(k - taps_yd + 1), y(k) .. y(k - taps_y + 1), e(k) .. e(k - taps_e + 1)``,
    e = yd - y. Samples before t = 0 are 0. The seed's boiler: taps_yd = taps_e = 3, N = 6.

    Output (Ch. 7.4 steps A-B and the scaling formula): ``u = X2 (u_max - u_min) + u_min``,
    so u lies in (u_min, u_max).

    Update at the hit (after the output), every ``update_every`` hits starting at k = 0:
    ``e_s = D^T e(k)``, ``delta1 = e_s X2 (1 - X2)`` (Eq. 7.11, 7.17; §7.6 step C with the
    direction matrix), ``W1 += g_C delta1 X1^T``, ``delta_h = (W1'^T delta1) X1 (1 - X1)``,
    ``W += eta delta_h x^T``, ``theta2 += eta1_theta delta1``, ``theta1 += eta_theta delta_h``
    (steps C-E). The gain of step C, g_C, depends on ``variant``: the seed's §7.4 summary
    prints step C with eta^y, the gain of step D, and defines eta_1^y without using it
    (``literal``: g_C = ``eta``, ``eta1`` ignored); Theorem 7.2 (Eq. 7.17) and §7.6 step C
    use eta_1^y (``corrected``: g_C = ``eta1``). W1' is W1(t + dt) as the seed prints it
    (``backprop_weights: updated``) or W1(t) (``current``, the exact gradient).

    ``train_delay`` = d > 0 (not in the seed, whose update ignores the plant's response
    delay): the update at k pairs e(k) with the activations of hit k - d, stored in the
    state, i.e. the gradient of (1/2)|e(k)|^2 through u(k - d) for a plant that answers
    after d samples. With d = 0 it is the seed's rule.

    Discrete state: network weights (:class:`ThreeLayerNet` layout), past yd and y samples,
    the hit counter modulo ``update_every`` (only when > 1), d stored activations (newest
    first). Initial weights: Uniform(-init_spread, init_spread) from
    ``numpy.random.default_rng(seed)``.

    The seed gives no learning gains, initial weights or input ranges; the defaults are ours
    (gains 0.003: on the boiler 0.003-0.01 tracks, >= 0.03 hunts, >= 0.1 acts bang-bang).
    """

    TYPE = "nn_controller"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("direction", "matrix", ((1.0,),),
              doc="direction matrix D(G) = sign(dy/du), m x n (Def. 2/3); -1 for a negative-responded SISO plant"),
        Param("u_min", "vector", doc="actuator range lower end U_min (one value or n)"),
        Param("u_max", "vector", doc="actuator range upper end U_max (one value or n)"),
        Param("hidden", "int", 3, doc="number of HIDDEN nodes N1", minimum=1, maximum=MAX_NETWORK),
        Param("taps_yd", "int", 3, doc="samples of yd fed to the INPUT layer (m1 + 1)", minimum=0, maximum=MAX_NETWORK),
        Param("taps_y", "int", 0, doc="samples of y fed to the INPUT layer (m2 + 1)", minimum=0, maximum=MAX_NETWORK),
        Param("taps_e", "int", 3, doc="samples of e = yd - y fed to the INPUT layer (m3 + 1)", minimum=0, maximum=MAX_NETWORK),
        Param("eta", "float", 0.003, doc="eta^y, gain of step D (INPUT -> HIDDEN weights)", minimum=0.0),
        Param("eta1", "float", 0.003, doc="eta_1^y, gain of step C (HIDDEN -> OUTPUT weights), variant corrected", minimum=0.0),
        Param("eta_theta", "float", 0.003, doc="eta_theta^y, gain of the HIDDEN thresholds", minimum=0.0),
        Param("eta1_theta", "float", 0.003, doc="eta_1theta^y, gain of the OUTPUT thresholds", minimum=0.0),
        Param("variant", "str", "corrected", choices=("literal", "corrected"),
              doc="step C's gain: literal = eta (as printed in §7.4), corrected = eta1 (Eq. 7.17)"),
        Param("backprop_weights", "str", "updated", choices=("updated", "current"),
              doc="W1 used in step D's delta: updated W1(t+dt) as printed, or current W1(t)"),
        Param("update_every", "int", 1, doc="update the weights at every n-th hit (k = 0, n, 2n, ...)", minimum=1),
        Param("train_delay", "int", 0, doc="pair e(k) with the activations of hit k - d (0: the seed)", minimum=0, maximum=MAX_NETWORK),
        Param("seed", "int", 0, doc="seed of numpy.random.default_rng for the initial weights"),
        Param("init_spread", "float", 0.5, doc="initial weights ~ Uniform(-spread, spread)", minimum=0.0),
        Param("yd_range", "matrix", ((0.0, 1.0),), shape=(None, 2), doc=_RANGE_DOC),
        Param("y_range", "matrix", ((0.0, 1.0),), shape=(None, 2), doc=_RANGE_DOC),
        Param("e_range", "matrix", ((0.0, 1.0),), shape=(None, 2), doc=_RANGE_DOC),
        Param("y_unit", "str", "", doc="unit of yd and y"),
        Param("u_unit", "str", "", doc="unit of u"),
    )

    def setup(self):
        p = self.p
        D = np.asarray(p["direction"], dtype=float)
        if not np.all(np.isfinite(D)):
            raise ParameterError("parameter 'direction' must hold finite numbers", "direction")
        self.m, self.n = D.shape
        zero_cols = [k for k in range(self.n) if not np.any(D[:, k])]
        if zero_cols:
            raise ParameterError(
                f"parameter 'direction' has an all-zero column {zero_cols[0]}: output u[{zero_cols[0]}] "
                "would never be trained; expected a sign (or weight) for every output", "direction")
        self.D = D
        self.u_lo = self._per_channel("u_min", self.n)
        self.u_hi = self._per_channel("u_max", self.n)
        if np.any(self.u_hi <= self.u_lo):
            raise ParameterError("parameters 'u_min'/'u_max' must satisfy u_min < u_max for every output", "u_max")
        self.taps = {"yd": p["taps_yd"], "y": p["taps_y"], "e": p["taps_e"]}
        if sum(self.taps.values()) == 0:
            raise ParameterError("parameters 'taps_yd', 'taps_y', 'taps_e' are all 0: the network has no input", "taps_e")
        self.ranges = {key: self._range(f"{key}_range") for key in ("yd", "y", "e")}
        # Past samples kept: yd feeds its own taps and e's, y likewise.
        self.hist_yd = max(self.taps["yd"], self.taps["e"], 1) - 1
        self.hist_y = max(self.taps["y"], self.taps["e"], 1) - 1
        n_in = self.m * sum(self.taps.values())
        self.net = ThreeLayerNet(n_in, p["hidden"], self.n)
        self.has_counter = p["update_every"] > 1
        d = p["train_delay"]
        # state layout offsets
        self.o_yd = self.net.size
        self.o_y = self.o_yd + self.m * self.hist_yd
        self.o_cnt = self.o_y + self.m * self.hist_y
        self.o_act = self.o_cnt + (1 if self.has_counter else 0)
        self.n_dstate = self.o_act + d * self.net.activation_size

    def _per_channel(self, name, size):
        v = np.asarray(self.p[name], dtype=float).ravel()
        if v.size == 1:
            v = np.full(size, v[0])
        if v.size != size or not np.all(np.isfinite(v)):
            raise ParameterError(f"parameter '{name}' expects 1 or {size} finite numbers, got {v.size}", name)
        return v

    def _range(self, name):
        r = np.asarray(self.p[name], dtype=float)
        if r.shape[0] == 1:
            r = np.repeat(r, self.m, axis=0)
        if r.shape[0] != self.m:
            raise ParameterError(f"parameter '{name}' expects 1 or {self.m} rows [lo, hi], got {r.shape[0]}", name)
        if np.any(r[:, 1] <= r[:, 0]) or not np.all(np.isfinite(r)):
            raise ParameterError(f"parameter '{name}' expects rows [lo, hi] with lo < hi", name)
        return r

    def network_structure(self):
        """Its three-layer network of scalar nodes, fully coupled."""
        n = self.net
        return (self.name, n.n_in, n.n_hidden, n.n_out, (1,) * n.n_in, 1, 1, "full")

    def input_ports(self):
        return (Port("yd", self.m, self.p["y_unit"]), Port("y", self.m, self.p["y_unit"]))

    def output_ports(self):
        return (Port("u", self.n, self.p["u_unit"]),)

    def initial_dstate(self):
        z = np.zeros(self.n_dstate)
        rng = np.random.default_rng(self.p["seed"])
        z[: self.net.size] = self.net.initial(rng, self.p["init_spread"])
        return z

    def state_names(self):
        names = self.net.names()
        names += [f"yd[k-{l + 1}][{i}]" for l in range(self.hist_yd) for i in range(self.m)]
        names += [f"y[k-{l + 1}][{i}]" for l in range(self.hist_y) for i in range(self.m)]
        if self.has_counter:
            names.append("update_counter")
        a = self.net
        for l in range(self.p["train_delay"]):
            names += [f"act[k-{l + 1}].x[{i}]" for i in range(a.n_in)]
            names += [f"act[k-{l + 1}].X1[{j}]" for j in range(a.n_hidden)]
            names += [f"act[k-{l + 1}].X2[{q}]" for q in range(a.n_out)]
        return names

    # -- pieces --------------------------------------------------------------------
    def _history(self, z, key):
        """Columns [s(k-1), s(k-2), ...] of signal ``key`` ('yd' or 'y') from the state."""
        off, n_hist = (self.o_yd, self.hist_yd) if key == "yd" else (self.o_y, self.hist_y)
        return [z[off + l * self.m: off + (l + 1) * self.m] for l in range(n_hist)]

    def network_input(self, ctx):
        """INPUT-layer vector x(k) (Ch. 7.5), scaled by Eq. 4.12."""
        seq = {"yd": [ctx.u["yd"]] + self._history(ctx.z, "yd"),
               "y": [ctx.u["y"]] + self._history(ctx.z, "y")}
        seq["e"] = [a - b for a, b in zip(seq["yd"], seq["y"])]
        parts = []
        for key in ("yd", "y", "e"):
            lo = ca.DM(self.ranges[key][:, 0])
            span = ca.DM(self.ranges[key][:, 1] - self.ranges[key][:, 0])
            for s in seq[key][: self.taps[key]]:
                parts.append((s - lo) / span)
        return ca.vertcat(*parts)

    def _forward(self, ctx):
        params = self.net.unpack(ctx.z[: self.net.size])
        return params, self.net.forward(params, self.network_input(ctx))

    def outputs(self, ctx):
        _, act = self._forward(ctx)
        lo, hi = ca.DM(self.u_lo), ca.DM(self.u_hi)
        return {"u": act.X2 * (hi - lo) + lo}

    def update(self, ctx):
        p = self.p
        z = ctx.z
        params, act = self._forward(ctx)
        d = p["train_delay"]
        A = self.net.activation_size
        if d > 0:
            old = z[self.o_act + (d - 1) * A: self.o_act + d * A]
            a, b = self.net.n_in, self.net.n_hidden
            train_act = Activations(old[:a], old[a:a + b], old[a + b:])
        else:
            train_act = act
        e = ctx.u["yd"] - ctx.u["y"]
        signal = ca.mtimes(ca.DM(self.D).T, e)                      # Eq. 7.13 with sign(dy/du)
        g_c = p["eta"] if p["variant"] == "literal" else p["eta1"]
        gains = (g_c, p["eta"], p["eta1_theta"], p["eta_theta"])
        trained = ThreeLayerNet.pack(self.net.backprop(params, train_act, signal, gains, p["backprop_weights"]))
        w_old = z[: self.net.size]
        parts = []
        if self.has_counter:
            cnt = z[self.o_cnt]
            w_new = ca.if_else(cnt == 0, trained, w_old)
        else:
            w_new = trained
        parts.append(w_new)
        for key, n_hist in (("yd", self.hist_yd), ("y", self.hist_y)):
            if n_hist:
                parts += ([ctx.u[key]] + self._history(z, key))[:n_hist]
        if self.has_counter:
            parts.append(ca.if_else(cnt + 1 >= p["update_every"], 0, cnt + 1))
        if d > 0:
            parts.append(ca.vertcat(act.x, act.X1, act.X2))
            parts.append(z[self.o_act: self.o_act + (d - 1) * A])
        return ca.vertcat(*parts)
