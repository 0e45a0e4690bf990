"""Output predictors of the seed: the self-tuning ARMAX predictor (Ch. 3.5) and the neural
MIMO predictor (Ch. 4). Both are discrete blocks whose learning state is their discrete state.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import MAX_NETWORK, MAX_ORDER, MAX_SIZE, Block, Param, Port, register
from ..engine.errors import ParameterError
from .nnet import Perceptron, scale, unscale


def _shift_in(new, buf, n):
    """[new; buf[0:n-1]] for a buffer of n blocks of size len(new) (newest first)."""
    size = new.shape[0]
    if n == 0:
        return ca.DM.zeros(0, 1)
    if n == 1:
        return new
    return ca.vertcat(new, buf[0:(n - 1) * size])


def _range_vector(name, value, size):
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size == 1:
        arr = np.full(size, float(arr[0]))
    if arr.size != size:
        raise ParameterError(f"parameter '{name}' must have 1 or {size} elements, got {arr.size}", name)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter '{name}' must be finite", name)
    return arr


def _taps(name, value):
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or not np.all(arr == np.round(arr)) or np.any(arr < 0):
        raise ParameterError(f"parameter '{name}' must be a list of non-negative integers (delays in samples)", name)
    taps = [int(v) for v in arr]
    if len(set(taps)) != len(taps):
        raise ParameterError(f"parameter '{name}' lists a delay twice: {taps}", name)
    return tuple(taps)


# ---------------------------------------------------------------------------------------
@register
class SelfTuningPredictor(Block):
    """Self-tuning d-step predictor of an ARMAX subsystem (seed Ch. 3.5, Eq. 3.9-3.13).

    Model (Eq. 3.9): A(z^-1) y(k) = B(z^-1) y_r(k - d0) + C(z^-1) xi(k), with
    A = 1 + a1 z^-1 + .. + a_na z^-na, B = b0 + .. + b_nb z^-nb, C = 1 + c1 z^-1 + .. + c_nc z^-nc.
    theta = [a1..a_na, b0..b_nb, c1..c_nc] is estimated on line by recursive (extended) least
    squares with forgetting factor lambda: regressor
    phi(k) = [-y(k-1)..-y(k-na), y_r(k-d0)..y_r(k-d0-nb), xi^(k-1)..xi^(k-nc)],
    eps = y(k) - phi^T theta, L = P phi / (lambda + phi^T P phi), theta += L eps,
    P = (P - L phi^T P) / lambda, and xi^(k) = y(k) - phi^T theta the a-posteriori residual.

    The d-step prediction (Eq. 3.12, the minimum-variance predictor of the estimated model)
    is computed by running the estimated model d steps ahead from the measured past with
    the future noise set to zero, which equals (B z^-d0 / A) y_r(k+d) + (F / (E0 A)) e_p(k)
    with C = E0 A + z^-d F (the seed prints z^-d0 in this identity; the predictor needs z^-d).
    The references from time k on are the uncorrected ones, y_r^0 = y_d (Eq. 3.14's i = 0):
    ``future_reference = "hold"``: y_r(k+j) = y_d(k) for j >= 0 (input ``y_d`` of size 1);
    ``"preview"``: y_r(k+j) = y_d(k+j), j = 0..d-d0 (input ``y_d`` of size d - d0 + 1).

    Ports (all unitless, in the subsystem's output units):
      in  ``y`` (1): subsystem output y(k);  ``y_r`` (1): reference applied at k (used only by
          the update, so no feedthrough: it may come from the KBC that reads this block);
          ``y_d`` (1 or d-d0+1): desired trajectory from k on, see above.
      out ``y_hat`` (1): y^0(k+d|k);  ``gain`` (1): d y^(k+d|k) / d c for a correction c added
          to y_r(k) (``hold``: to y_r(k..k+d-d0), the step response; ``preview``: to y_r(k)
          only, the impulse response) -- the KBC's ``affine`` prediction uses it;
          ``theta`` (n_theta): estimate after the data point k;  ``e_p`` (1): the prediction
          error y(k) - y^0(k|k-d) (Eq. 3.10) of the prediction this block made d samples ago
          for the uncorrected references y_r^0 = y_d; 0 until d predictions exist. With a KBC
          adding c to the reference this is the error of y^0, not of the final prediction
          y^f = y^0 + (effect of c), which the block does not know; it then mostly shows c.
    Discrete; sample time = the block's ``sample_time``. d0 >= 1 and d >= d0 are required.
    """

    TYPE = "self_tuning_predictor"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("na", "int", 2, doc="order of A(z^-1)", minimum=1, maximum=MAX_ORDER),
        Param("nb", "int", 1, doc="order of B(z^-1) (nb + 1 coefficients b0..b_nb)", minimum=0, maximum=MAX_ORDER),
        Param("nc", "int", 0, doc="order of C(z^-1) (0: plain RLS, >0: extended least squares)", minimum=0, maximum=MAX_ORDER),
        Param("d0", "int", 1, doc="delay index d0 of Eq. 3.9 in samples", minimum=1, maximum=MAX_NETWORK),
        Param("d", "int", 1, doc="prediction horizon d in samples", minimum=1, maximum=MAX_NETWORK),
        Param("forgetting", "float", 1.0, doc="RLS forgetting factor lambda, 0 < lambda <= 1"),
        Param("p0", "float", 1000.0, doc="initial covariance P(0) = p0 I", minimum=0.0),
        Param("theta0", "vector", None, doc="initial estimate [a1..a_na, b0..b_nb, c1..c_nc] (default zeros)"),
        Param("future_reference", "str", "hold", doc="references from k on: hold y_d(k) or preview y_d(k..k+d-d0)",
              choices=("hold", "preview")),
    )

    def setup(self):
        p = self.p
        self.na, self.nb, self.nc, self.d0, self.d = p["na"], p["nb"], p["nc"], p["d0"], p["d"]
        if self.d < self.d0:
            raise ParameterError(
                f"parameter 'd' must be >= d0 = {self.d0}: a shorter horizon does not depend on the "
                "reference decided now", "d")
        lam = p["forgetting"]
        if not 0.0 < lam <= 1.0:
            raise ParameterError(f"parameter 'forgetting' must satisfy 0 < lambda <= 1, got {lam}", "forgetting")
        self.n_theta = self.na + self.nb + 1 + self.nc
        if p["theta0"] is None:
            self.theta0 = np.zeros(self.n_theta)
        else:
            self.theta0 = np.asarray(p["theta0"], dtype=float).ravel()
            if self.theta0.size != self.n_theta:
                raise ParameterError(
                    f"parameter 'theta0' must have na + nb + 1 + nc = {self.n_theta} elements, "
                    f"got {self.theta0.size}", "theta0")
        self.n_r = self.d0 + self.nb          # y_r(k-1) .. y_r(k-d0-nb)
        self.n_yd = 1 if p["future_reference"] == "hold" else self.d - self.d0 + 1
        nt = self.n_theta
        self._sl = {}
        off = 0
        for key, n in (("theta", nt), ("P", nt * nt), ("y", self.na), ("r", self.n_r),
                       ("xi", self.nc), ("pred", self.d), ("count", 1)):
            self._sl[key] = (off, off + n)
            off += n
        self.n_dstate = off

    def input_ports(self):
        return (Port("y", 1), Port("y_r", 1), Port("y_d", self.n_yd))

    def output_ports(self):
        return (Port("y_hat", 1), Port("gain", 1), Port("theta", self.n_theta), Port("e_p", 1))

    def initial_dstate(self):
        z = np.zeros(self.n_dstate)
        a, b = self._sl["theta"]
        z[a:b] = self.theta0
        a, b = self._sl["P"]
        z[a:b] = (self.p["p0"] * np.eye(self.n_theta)).ravel(order="F")
        return z

    def state_names(self):
        names = [f"a{i}" for i in range(1, self.na + 1)] + [f"b{i}" for i in range(self.nb + 1)]
        names += [f"c{i}" for i in range(1, self.nc + 1)]
        names += [f"P[{i},{j}]" for j in range(self.n_theta) for i in range(self.n_theta)]
        names += [f"y(k-{i})" for i in range(1, self.na + 1)] + [f"y_r(k-{i})" for i in range(1, self.n_r + 1)]
        names += [f"xi(k-{i})" for i in range(1, self.nc + 1)]
        names += [f"y^(k+{self.d - i}|k-{i})" for i in range(1, self.d + 1)] + ["count"]
        return names

    def _z(self, z, key):
        a, b = self._sl[key]
        return z[a:b]

    def _compute(self, ctx):
        z, u = ctx.z, ctx.u
        na, nb, nc, d0, d = self.na, self.nb, self.nc, self.d0, self.d
        nt = self.n_theta
        theta = self._z(z, "theta")
        P = ca.reshape(self._z(z, "P"), nt, nt)
        ys, rs, xis = self._z(z, "y"), self._z(z, "r"), self._z(z, "xi")
        y = u["y"]
        parts = [-ys]
        parts.append(rs[d0 - 1:d0 + nb])
        if nc:
            parts.append(xis)
        phi = ca.vertcat(*parts)
        lam = self.p["forgetting"]
        eps = y - ca.dot(phi, theta)
        Pphi = ca.mtimes(P, phi)
        L = Pphi / (lam + ca.dot(phi, Pphi))
        theta_new = theta + L * eps
        P_new = (P - ca.mtimes(L, Pphi.T)) / lam
        P_new = 0.5 * (P_new + P_new.T)
        xi_now = y - ca.dot(phi, theta_new)

        a = theta_new[0:na]
        b = theta_new[na:na + nb + 1]
        c = theta_new[na + nb + 1:nt]
        yd = u["y_d"]
        hold = self.p["future_reference"] == "hold"

        # Known past (time offset q <= 0 relative to k), future predicted.
        def past_y(q):        # y(k+q), q <= 0
            return y if q == 0 else ys[-q - 1]

        def ref(q):           # y_r(k+q)
            if q < 0:
                return rs[-q - 1]
            return yd[0] if hold else yd[q]

        def xi(q):            # xi(k+q), q <= 0
            return xi_now if q == 0 else xis[-q - 1]

        yhat = {}
        sens = {}
        for j in range(1, d + 1):
            acc = 0
            sacc = 0
            for i in range(1, na + 1):
                q = j - i
                if q <= 0:
                    acc = acc - a[i - 1] * past_y(q)
                else:
                    acc = acc - a[i - 1] * yhat[q]
                    sacc = sacc - a[i - 1] * sens[q]
            for i in range(nb + 1):
                q = j - d0 - i
                acc = acc + b[i] * ref(q)
                if q >= 0 and (hold or q == 0):
                    sacc = sacc + b[i]
            for i in range(1, nc + 1):
                q = j - i
                if q <= 0:
                    acc = acc + c[i - 1] * xi(q)
            yhat[j] = acc
            sens[j] = sacc
        pred = self._z(z, "pred")
        count = self._z(z, "count")
        e_p = ca.if_else(count >= d, y - pred[d - 1], 0)
        return dict(theta=theta_new, P=P_new, xi=xi_now, y_hat=yhat[d], gain=sens[d], e_p=e_p,
                    ys=ys, rs=rs, xis=xis, pred=pred, count=count)

    def outputs(self, ctx):
        r = self._compute(ctx)
        return {"y_hat": r["y_hat"], "gain": r["gain"], "theta": r["theta"], "e_p": r["e_p"]}

    def update(self, ctx):
        r = self._compute(ctx)
        parts = [r["theta"], ca.vec(r["P"]), _shift_in(ctx.u["y"], r["ys"], self.na),
                 _shift_in(ctx.u["y_r"], r["rs"], self.n_r)]
        if self.nc:
            parts.append(_shift_in(r["xi"], r["xis"], self.nc))
        parts.append(_shift_in(r["y_hat"], r["pred"], self.d))
        parts.append(ca.fmin(r["count"] + 1, self.d))
        return ca.vertcat(*parts)


# ---------------------------------------------------------------------------------------
@register
class NNPredictor(Block):
    """Neural MIMO multi-step predictor (seed Ch. 4, Eq. 4.2, 4.5-4.14, 4.18-4.47).

    A three-layer perceptron with vector nodes (:mod:`coordsim.blocks.nnet`): INPUT nodes
    U(k - j) for j in ``u_taps`` (size ``u_size`` each) then Y(k - i) for i in ``y_taps``
    (size ``y_size``), all scaled to (0, 1) by Eq. 4.12 with the ranges ``u_min``/``u_max``,
    ``y_min``/``y_max``; ``hidden`` HIDDEN nodes of size ``hidden_size``; ``horizon`` = D
    OUTPUT nodes of size ``y_size``, node d being the scaled prediction Y^(k + d|k)
    (unscaled by Eq. 4.14). To feed future inputs (Eq. 4.2's U(k + i1)), wire a previewed
    signal to ``u``: delay j then stands for U(k + lead - j).

    Learning (Eq. 4.5-4.11 in the vector form 4.29-4.47), at every sample k while enabled:
    output node d is corrected with the a-posteriori error E_d = Y_s(k) - Y^_s(k|k-d), the
    prediction it made d samples ago, once that prediction was made from a full tap history.
    ``gradient`` selects the activations entering the deltas and outer products:
      ``stored``  -- those of the forward pass that produced Y^(k|k-d) (kept for D samples in
                     the state): the gradient of E(t) of Eq. 4.5, except that the hidden
                     deltas go back through the current W1 rather than the W1 of k - d (the
                     usual delayed-target approximation);
      ``literal`` -- the current ones (Eq. 4.8-4.11 as printed, using X_2k(t), X_1j(t), X_i(t)).
    ``mode = "updating"`` learns throughout; ``"training_operation"`` learns while
    t < ``switch_time`` and keeps the weights frozen afterwards.
    Gains: ``eta`` INPUT->HIDDEN weights, ``eta1`` HIDDEN->OUTPUT weights, ``eta_theta``
    HIDDEN thresholds, ``eta1_theta`` OUTPUT thresholds. Initial weights and thresholds are
    uniform in (-init_scale, init_scale) from ``numpy.random.default_rng(seed)``.

    Ports: in ``u`` (u_size), ``y`` (y_size, the measured output Y(k));
    out ``y_hat`` (D * y_size: [Y^(k+1|k); ..; Y^(k+D|k)]), ``e`` (D * y_size: the
    a-posteriori errors Y(k) - Y^(k|k-d), d = 1..D, 0 while not yet available), both in the
    units of y. Discrete; sample time = the block's ``sample_time`` (seed: 10 ms).
    State: weights, tap buffers, the D previous forward passes (``stored``) or predictions
    (``literal``), a sample counter.
    """

    TYPE = "nn_predictor"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("u_size", "int", doc="size of the input vector U", minimum=1, maximum=MAX_SIZE),
        Param("y_size", "int", doc="size of the output vector Y", minimum=1, maximum=MAX_SIZE),
        Param("u_taps", "vector", (0, 1, 2, 3, 4), doc="delays j of the INPUT nodes U(k-j)"),
        Param("y_taps", "vector", (1, 2, 3, 4, 5), doc="delays i of the INPUT nodes Y(k-i)"),
        Param("horizon", "int", 5, doc="D: number of OUTPUT nodes, predictions d = 1..D", minimum=1, maximum=MAX_NETWORK),
        Param("hidden", "int", 5, doc="N1: number of HIDDEN nodes", minimum=1, maximum=MAX_NETWORK),
        Param("hidden_size", "int", 0, doc="m: size of each HIDDEN node (0: y_size)", minimum=0, maximum=MAX_NETWORK),
        Param("coupling", "str", "full", doc="full weighting matrices or diagonal ones (uncoupled)",
              choices=("full", "diagonal")),
        Param("u_min", "vector", doc="lower end of the input range (Eq. 4.12), 1 or u_size numbers"),
        Param("u_max", "vector", doc="upper end of the input range"),
        Param("y_min", "vector", doc="lower end of the output range (Eq. 4.12), 1 or y_size numbers"),
        Param("y_max", "vector", doc="upper end of the output range"),
        Param("eta", "float", 0.5, doc="gain of the INPUT->HIDDEN weights (Eq. 4.39)", minimum=0.0),
        Param("eta1", "float", 0.5, doc="gain of the HIDDEN->OUTPUT weights (Eq. 4.31)", minimum=0.0),
        Param("eta_theta", "float", 0.5, doc="gain of the HIDDEN thresholds (Eq. 4.47)", minimum=0.0),
        Param("eta1_theta", "float", 0.5, doc="gain of the OUTPUT thresholds (Eq. 4.44)", minimum=0.0),
        Param("mode", "str", "updating", doc="trained online throughout, or only until switch_time", choices=("updating", "training_operation")),
        Param("switch_time", "float", None, doc="end of training in training_operation mode", unit="s"),
        Param("gradient", "str", "stored", doc="activations used by the update", choices=("stored", "literal")),
        Param("seed", "int", 0, doc="seed of the initial weights"),
        Param("init_scale", "float", 0.5, doc="initial weights uniform in (-init_scale, init_scale)", minimum=0.0),
    )

    def setup(self):
        p = self.p
        nu, ny = p["u_size"], p["y_size"]
        self.nu, self.ny = nu, ny
        self.u_taps = _taps("u_taps", p["u_taps"])
        self.y_taps = _taps("y_taps", p["y_taps"])
        if not self.u_taps and not self.y_taps:
            raise ParameterError("parameters 'u_taps' and 'y_taps' are both empty: the network has no input", "u_taps")
        self.D = p["horizon"]
        m = p["hidden_size"] or ny
        in_sizes = (nu,) * len(self.u_taps) + (ny,) * len(self.y_taps)
        try:
            self.net = Perceptron(in_sizes, p["hidden"], m, self.D, ny, p["coupling"])
        except ValueError as exc:
            raise ParameterError(f"parameter 'coupling': {exc}", "coupling") from None
        self.u_lo = _range_vector("u_min", p["u_min"], nu)
        self.u_hi = _range_vector("u_max", p["u_max"], nu)
        self.y_lo = _range_vector("y_min", p["y_min"], ny)
        self.y_hi = _range_vector("y_max", p["y_max"], ny)
        for lo, hi, name in ((self.u_lo, self.u_hi, "u_max"), (self.y_lo, self.y_hi, "y_max")):
            if np.any(hi <= lo):
                raise ParameterError(f"parameter '{name}' must exceed the matching minimum in every element", name)
        if p["mode"] == "training_operation" and p["switch_time"] is None:
            raise ParameterError("parameter 'switch_time' is required in mode 'training_operation'", "switch_time")
        self.Lu = max(self.u_taps, default=0)
        self.Ly = max(self.y_taps, default=0)
        self.L = max(self.Lu, self.Ly)
        net = self.net
        rec = net.n_in + net.n_h + net.n_o if p["gradient"] == "stored" else net.n_o
        self._rec = rec
        self._sl = {}
        off = 0
        for key, n in (("w", net.n_weights), ("u", self.Lu * nu), ("y", self.Ly * ny),
                       ("hist", self.D * rec), ("count", 1)):
            self._sl[key] = (off, off + n)
            off += n
        self.n_dstate = off

    def network_structure(self):
        """Its perceptron: vector input nodes of ``in_sizes``, ``hidden`` nodes, the output nodes."""
        n = self.net
        return (self.name, len(n.in_sizes), n.n_hidden, n.n_out, tuple(n.in_sizes), n.hidden_size, n.out_size,
                n.coupling)

    def input_ports(self):
        return (Port("u", self.nu), Port("y", self.ny))

    def output_ports(self):
        return (Port("y_hat", self.D * self.ny), Port("e", self.D * self.ny))

    def initial_dstate(self):
        z = np.zeros(self.n_dstate)
        a, b = self._sl["w"]
        z[a:b] = self.net.initial_weights(np.random.default_rng(self.p["seed"]), self.p["init_scale"])
        return z

    def state_names(self):
        """``w[i]`` the weights and thresholds (the perceptron's layout), ``u[i]``/``y[i]`` the
        tap buffers, ``hist[i]`` the stored forward passes (or predictions), ``count[0]``."""
        return [f"{key}[{i}]" for key, (a, b) in self._sl.items() for i in range(b - a)]

    def _z(self, z, key):
        a, b = self._sl[key]
        return z[a:b]

    def _forward(self, ctx):
        z, nu, ny = ctx.z, self.nu, self.ny
        w = self._z(z, "w")
        ub, yb = self._z(z, "u"), self._z(z, "y")
        u, y = ctx.u["u"], ctx.u["y"]
        nodes = []
        for j in self.u_taps:
            v = u if j == 0 else ub[(j - 1) * nu:j * nu]
            nodes.append(scale(v, self.u_lo, self.u_hi))
        for i in self.y_taps:
            v = y if i == 0 else yb[(i - 1) * ny:i * ny]
            nodes.append(scale(v, self.y_lo, self.y_hi))
        x = ca.vertcat(*nodes)
        h, o = self.net.forward(w, x)
        return w, x, h, o

    def _errors(self, ctx, hist, count):
        """Scaled a-posteriori errors of every OUTPUT node, zero where not yet valid."""
        ny, net, rec = self.ny, self.net, self._rec
        ys = scale(ctx.u["y"], self.y_lo, self.y_hi)
        errs = []
        for d in range(1, self.D + 1):
            r = hist[(d - 1) * rec:d * rec]
            o_old = r[rec - net.n_o:rec]
            pred = o_old[(d - 1) * ny:d * ny]
            valid = count >= d + self.L   # 0 or 1; a product, not if_else, which CasADi would
            errs.append(valid * (ys - pred))   # push into every later product of the update
        return errs

    def outputs(self, ctx):
        _, _, _, o = self._forward(ctx)
        hist = self._z(ctx.z, "hist")
        count = self._z(ctx.z, "count")
        errs = self._errors(ctx, hist, count)
        span = ca.DM(np.tile(self.y_hi - self.y_lo, self.D))
        y_hat = unscale(o, np.tile(self.y_lo, self.D), np.tile(self.y_hi, self.D))
        return {"y_hat": y_hat, "e": ca.vertcat(*errs) * span}

    def update(self, ctx):
        p, net, ny, rec = self.p, self.net, self.ny, self._rec
        w, x, h, o = self._forward(ctx)
        hist = self._z(ctx.z, "hist")
        count = self._z(ctx.z, "count")
        errs = self._errors(ctx, hist, count)
        gains = (p["eta"], p["eta1"], p["eta_theta"], p["eta1_theta"])
        if p["gradient"] == "literal":
            dw = net.increment(w, x, h, o, ca.vertcat(*errs), *gains)
        else:
            # The D stored passes as columns: one batched increment (column d-1 = pass at k-d).
            passes = ca.reshape(hist, rec, self.D)
            n_in, n_h = net.n_in, net.n_h
            E = ca.vertcat(*[ca.vertcat(ca.DM.zeros((d - 1) * ny, 1), errs[d - 1],
                                        ca.DM.zeros((self.D - d) * ny, 1)) for d in range(1, self.D + 1)])
            E = ca.reshape(E, net.n_o, self.D)
            dw = net.increment(w, passes[0:n_in, :], passes[n_in:n_in + n_h, :], passes[n_in + n_h:rec, :], E, *gains)
        if p["mode"] == "training_operation":
            dw = ca.if_else(ctx.t < p["switch_time"], dw, ca.DM.zeros(net.n_weights, 1))
        record = ca.vertcat(x, h, o) if p["gradient"] == "stored" else o
        parts = [w + dw]
        if self.Lu:
            parts.append(_shift_in(ctx.u["u"], self._z(ctx.z, "u"), self.Lu))
        if self.Ly:
            parts.append(_shift_in(ctx.u["y"], self._z(ctx.z, "y"), self.Ly))
        parts.append(_shift_in(record, hist, self.D))
        parts.append(ca.fmin(count + 1, self.D + self.L))
        return ca.vertcat(*parts)
