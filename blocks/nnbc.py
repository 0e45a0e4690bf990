"""NN-based coordinator (NNBC) of two arms holding an object (seed Ch. 7.6-7.7, Fig. 7.12).

The coordinator adds torques tau_c = [tau_1c; tau_2c] to the two servos' torques
(tau_i = tau_ip + tau_ic, Sec. 7.6) and is trained on line by the force errors F_d - F
through a direction matrix D (Definition 3). Its network is the three-layer perceptron of
Sec. 7.6 steps A-E with vector-valued nodes and full weighting matrices, i.e.
:class:`~coordsim.blocks.nncontrol.ThreeLayerNet` with N1 * m scalar hidden units.

Physics used for D (the closed chain of :class:`~coordsim.blocks.closed_chain.TwoArmObject`):
torques tau_c = T_I g with T_I = [J1^T; -J2^T] change f1 by +g and f2 by -g and nothing else
(A X = B holds with the increment X = [0, 0, 0, g, -g]: no acceleration of the object or of
any joint, for every mass, velocity and configuration). They are the torques that act on the
internal force f_I = (f1 - f2)/2 alone, with d f_I / d g = I.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..engine.block import MAX_NETWORK, Block, Param, Port, register
from ..engine.errors import ParameterError
from .closed_chain import TwoArmObject
from .nncontrol import Activations, ThreeLayerNet
from .robots import jacobian

#: D as printed in Sec. 7.7 (rows f1x, f1y, f2x, f2y; columns tau11c, tau12c, tau21c, tau22c).
#: Rows 3-4 repeat rows 1-2, so D^T e only sees e_1 + e_2, the external-force error.
PRINTED_D = np.array([[-1.0, -1.0, 1.0, 1.0],
                      [1.0, 1.0, 1.0, 1.0],
                      [-1.0, -1.0, 1.0, 1.0],
                      [1.0, 1.0, 1.0, 1.0]])

DIRECTIONS = ("internal", "derived_fixed", "derived_current", "sensitivity", "printed",
              "printed_rows34_negated", "matrix")


def _chain(base_distance=2.0, mass=5.0, g=9.81, arm1=None, arm2=None, elbow1=-1, elbow2=1,
           operating_point=(1.0, 1.0)) -> TwoArmObject:
    return TwoArmObject.from_params("direction", {
        "base_distance": base_distance, "mass": mass, "g": g, "arm1": arm1, "arm2": arm2,
        "elbow1": elbow1, "elbow2": elbow2, "p0": list(operating_point), "v0": [0.0, 0.0]})


def sensitivity_function(chain: TwoArmObject) -> ca.Function:
    """CasADi function q (4: q11 q12 q21 q22) -> dF/dtau_c (4 x 4) of ``chain``'s A X = B.

    F = [f1; f2] is affine in the torques with a coefficient that depends on the joint angles
    only (A does not contain the velocities), so the joint rates are set to zero here.
    """
    q = ca.SX.sym("q", 4)
    tau = ca.SX.sym("tau", 4)
    s = chain.solve_chain(ca.vertcat(q, ca.SX.zeros(4)), tau[0:2], tau[2:4])
    jac = ca.substitute(ca.jacobian(ca.vertcat(s["f1"], s["f2"]), tau), tau, ca.SX.zeros(4))
    return ca.Function("dF_dtau", [q], [jac])


def force_sensitivity(base_distance: float = 2.0, mass: float = 5.0, g: float = 9.81, arm1=None, arm2=None,
                      elbow1: int = -1, elbow2: int = 1, operating_point=(1.0, 1.0)) -> np.ndarray:
    """dF/dtau_c (4 x 4) of the closed chain ``two_arm_object`` at ``operating_point``.

    The chain is built with the given parameters and the object at ``operating_point``
    (inverse kinematics with the elbow branches); the plant's own checks (reach, Sec. 7.7
    joint ranges) apply.
    """
    chain = _chain(base_distance, mass, g, arm1, arm2, elbow1, elbow2, operating_point)
    return np.array(sensitivity_function(chain)(chain.initial_cstate()[:4]), dtype=float)


def internal_torque_basis(arm1, arm2, q1, q2):
    """T_I = [J1^T; -J2^T] (4 x 2): tau_c = T_I g changes f1 by g, f2 by -g, moves nothing."""
    return ca.vertcat(jacobian(arm1, q1).T, -jacobian(arm2, q2).T)


def push_part(T, tau):
    """(I - P) tau, P = T (T^T T)^-1 T^T the orthogonal projector on the columns of T."""
    return tau - ca.mtimes(T, ca.solve(ca.mtimes(T.T, T), ca.mtimes(T.T, tau)))


def sign_matrix(M, rtol: float = 1e-9):
    """sign(M) elementwise (Definition 3); entries below rtol * max|M| count as exact zeros.
    NumPy in, NumPy out; CasADi in, CasADi out."""
    if isinstance(M, (ca.SX, ca.MX, ca.DM)):
        tol = rtol * ca.mmax(ca.fabs(M))
        return ca.sign(M) * (ca.fabs(M) > tol)
    M = np.asarray(M, dtype=float)
    tol = rtol * float(np.max(np.abs(M))) if M.size else 0.0
    return np.where(np.abs(M) <= tol, 0.0, np.sign(M))


def _range_rows(value, name: str, n: int) -> np.ndarray:
    r = np.asarray(value, dtype=float)
    if r.ndim != 2 or r.shape[1] != 2:
        raise ParameterError(f"parameter '{name}' expects rows [lo, hi]", name)
    if r.shape[0] == 1:
        r = np.repeat(r, n, axis=0)
    if r.shape[0] != n:
        raise ParameterError(f"parameter '{name}' expects 1 or {n} rows [lo, hi], got {r.shape[0]}", name)
    if not np.all(np.isfinite(r)) or np.any(r[:, 1] <= r[:, 0]):
        raise ParameterError(f"parameter '{name}' expects finite rows [lo, hi] with lo < hi", name)
    return r


@register
class NNBC(Block):
    """NN-based coordinator of two arms holding an object, seed Sec. 7.6-7.7 (Fig. 7.12).

    Inputs (2 each): ``q1``, ``q2`` (rad) joint positions; ``f1``, ``f2`` (N) measured end forces;
    ``f1d``, ``f2d`` (N) desired end forces (Eq. 7.26, from ``force_sharing``); ``tau1``,
    ``tau2`` (N m) the torques actually applied to the joints (tau_ip + tau_ic).
    Outputs: ``tau_c`` (4, N m) = [tau_11c, tau_12c, tau_21c, tau_22c] and its halves
    ``tau_c1``, ``tau_c2`` (2 each), to be added to the servo torques.

    Network (Sec. 7.7): four INPUT nodes of size 4, X_1 = q, X_2 = F = [f1; f2], X_3 = F_d,
    X_4 = tau, each scaled to (0, 1) by Eq. 4.12 with ``q_range``, ``force_range``,
    ``tau_range``; ``hidden`` HIDDEN nodes of size ``hidden_size`` (the seed: 15 nodes for 5 kg,
    20 for 10 kg, size not given); one OUTPUT node of size 4, tau_c = X_21 (2 tau_max) - tau_max
    with ``tau_max`` (Sec. 7.4's output scaling), so tau_c = 0 at X_21 = 0.5.
    Steps A-B: X_1j = f(sum_i W_ij X_i + Theta_1j), X_21 = f(sum_j W_1j1 X_1j + Theta_21).
    Steps C-E with the training signal e_s: delta_11 = e_s^T diag(x_21 (1 - x_21)),
    Delta W_1j1 = eta1 delta_11^T X_1j^T, delta_j = delta_11 W_1j1' diag(x_1j (1 - x_1j)),
    Delta W_ij = eta delta_j^T X_i^T, Delta Theta_21 = eta1_theta delta_11^T,
    Delta Theta_1j = eta_theta delta_j^T; W_1j1' is W_1j1(t + dt) as printed
    (``backprop_weights: updated``) or W_1j1(t) (``current``).

    Training signal (N): e_s = D^T (F_d - F) - push_penalty (I - P_I) tau_c, with D,
    T_I = [J1^T; -J2^T] (the torques that change the internal force alone: tau_c = T_I g adds
    g to f1 and -g to f2 and accelerates nothing, see the module docstring) and
    P_I = T_I (T_I^T T_I)^-1 T_I^T at the current joint angles, tau_c the torque acting now.
    The seed's step C is the first term alone (``push_penalty: 0``). The second treats the
    coordinator's push (I - P_I) tau_c (the part of its torque outside the internal-force
    torques T_I, which moves the object) as one more plant output with desired value 0 and
    exact direction d/dtau_c = I - P_I (Theorem 7.2's form): the force errors cannot see a
    push, because the servos absorb it by deflecting (the sag changes, f1 + f2 = m (P'' + g)
    does not), so without this term whatever push the initial weights or the network's
    generalisation over the stroke put into tau_c stays or drifts, and with it the object's
    position error. ``push_penalty`` is in N per N m.

    Direction matrix D (4 x 4, rows f1x f1y f2x f2y, columns tau11c tau12c tau21c tau22c),
    ``direction``:

    - ``internal`` (default): D = [[J1, -J2], [-J1, J2]] / l at the current joint angles
      (l = mean link length, so D is dimensionless like a sign matrix), i.e.
      D^T (F_d - F) = (2 / l) T_I e_I with e_I = f_Id - f_I: the Newton step for the
      internal-force error within the torques that change the internal force alone (module
      docstring). It never pushes the object, does not depend on the mass, and has rows
      3-4 = -(rows 1-2), so the external-force error (e_1 + e_2 = m (P_d'' - P'')) does not train.
    - ``derived_fixed``: sign(dF/dtau_c) of the chain at rest with the object at
      ``operating_point`` (entries below 1e-9 of the largest are zeros, as four are at the L
      pose of mid-stroke), computed once by CasADi. Wrong on part of the stroke: those four
      entries change sign at mid-stroke.
    - ``derived_current``: sign(dF/dtau_c) at the current joint angles, every sample (CasADi
      derivative of the chain's A X = B, evaluated symbolically in the update).
    - ``sensitivity``: l dF/dtau_c at the current joint angles (the gradient of |F_d - F|^2 / 2
      through the instantaneous force map).
    - ``printed``: Sec. 7.7 as printed (rows 3-4 repeat rows 1-2: D^T e only sees the
      external-force error e_1 + e_2, never the internal force); ``printed_rows34_negated``
      (rows 3-4 with the opposite sign, a possible print slip); ``matrix`` = ``direction_matrix``.

    The chain parameters ``base_distance``, ``mass``, ``g``, ``arm1``, ``arm2``, ``elbow1``,
    ``elbow2`` must be the plant's; ``internal`` and the push term use the arms' link lengths
    only, ``derived_*`` and ``sensitivity`` the whole chain. The chain is checked with the
    object at ``operating_point`` (reach, joint ranges of Sec. 7.7) for every direction.

    Sampling (discrete, the servos' Ts): the output at hit k is the forward pass made at hit
    k - 1 on the inputs of k - 1 (state), so it does not depend on the forces and torques of
    the same instant, which depend on it through the plant. The update at hit k first trains
    with e(k) = F_d(k) - F(k), D and T_I at q(k), and the stored activations that produced the
    output acting now (the exact gradient through the output of this instant; no training at
    k = 0), then makes the forward pass on the inputs of k for the next output.

    ``enabled: false`` gives tau_c = 0 and no state (the uncoordinated servo level).
    Discrete state: weights [vec W, Theta_1, vec W_1, Theta_2] (ThreeLayerNet layout), then
    the stored activations (input 16, hidden N1 m, output 4). Initial weights Uniform(-spread,
    spread) from ``numpy.random.default_rng(seed)`` (``init_output_layer: zero`` zeroes the
    HIDDEN -> OUTPUT weights and OUTPUT thresholds); initial stored output 0.5 (tau_c = 0).
    The seed gives no gains, ranges, initial weights or hidden node size; ours are parameters.
    """

    TYPE = "nnbc"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("enabled", "bool", True, "false: tau_c = 0 (no coordinator)"),
        Param("hidden", "int", 15, "number of HIDDEN nodes N1 (Sec. 7.7: 15 for 5 kg, 20 for 10 kg)", minimum=1, maximum=MAX_NETWORK),
        Param("hidden_size", "int", 4, "size m of each HIDDEN node vector (the seed gives none)", minimum=1, maximum=MAX_NETWORK),
        Param("direction", "str", "internal", "direction matrix: " + " | ".join(DIRECTIONS), choices=DIRECTIONS),
        Param("direction_matrix", "matrix", None, "D with direction: matrix (4 x 4)", shape=(4, 4)),
        Param("push_penalty", "float", 0.1, "weight of the coordinator's own push (I - P_I) tau_c in the "
              "training signal (0: the seed's D^T e alone)", unit="N/(N m)", minimum=0.0),
        Param("operating_point", "vector", (1.0, 1.0), "object position at which direction: derived_fixed is "
              "derived and the chain parameters are checked", unit="m", shape=(2,)),
        Param("base_distance", "float", 2.0, "chain parameter for D (as the plant's)", unit="m"),
        Param("mass", "float", 5.0, "object mass for D (as the plant's)", unit="kg", minimum=0.0),
        Param("g", "float", 9.81, "gravity for D (as the plant's)", unit="m/s^2"),
        Param("arm1", "any", None, "arm 1 parameters for D (as the plant's arm1)"),
        Param("arm2", "any", None, "arm 2 parameters for D (as the plant's arm2)"),
        Param("elbow1", "int", -1, "elbow branch of arm 1 for D", choices=(-1, 1)),
        Param("elbow2", "int", 1, "elbow branch of arm 2 for D", choices=(-1, 1)),
        Param("tau_max", "vector", (50.0,), "output range: tau_c in (-tau_max, tau_max), 1 or 4 values",
              unit="N m"),
        Param("q_range", "matrix", ((-math.pi, math.pi),), "input scaling rows [lo, hi] of q (1 or 4 rows)",
              unit="rad", shape=(None, 2)),
        Param("force_range", "matrix", ((-200.0, 200.0),), "input scaling of F and F_d (1 or 4 rows)",
              unit="N", shape=(None, 2)),
        Param("tau_range", "matrix", ((-400.0, 400.0),), "input scaling of tau (1 or 4 rows)", unit="N m",
              shape=(None, 2)),
        Param("eta", "float", 0.001, "gain eta of step D (INPUT -> HIDDEN weights), per N of force error",
              minimum=0.0),
        Param("eta1", "float", 0.001, "gain eta_1 of step C (HIDDEN -> OUTPUT weights)", minimum=0.0),
        Param("eta_theta", "float", 0.001, "gain eta_theta of the HIDDEN thresholds", minimum=0.0),
        Param("eta1_theta", "float", 0.001, "gain eta_1theta of the OUTPUT thresholds", minimum=0.0),
        Param("backprop_weights", "str", "updated", "W_1j1 in step D: 'updated' (as printed) or 'current'",
              choices=("updated", "current")),
        Param("seed", "int", 0, "seed of numpy.random.default_rng for the initial weights"),
        Param("init_spread", "float", 0.1, "initial weights ~ Uniform(-spread, spread)", minimum=0.0),
        Param("init_output_layer", "str", "random", "initial HIDDEN -> OUTPUT weights and OUTPUT thresholds: "
              "'random' as the others, or 'zero' (tau_c = 0 until training moves it)", choices=("random", "zero")),
    )

    def setup(self):
        p = self.p
        self._build_chain()
        self.D = self._constant_direction()
        tm = np.asarray(p["tau_max"], dtype=float).ravel()
        if tm.size == 1:
            tm = np.repeat(tm, 4)
        if tm.size != 4 or not np.all(np.isfinite(tm)) or np.any(tm <= 0):
            raise ParameterError(f"parameter 'tau_max' expects 1 or 4 positive numbers, got {p['tau_max']!r}",
                                 "tau_max")
        self.tau_max = tm
        self.ranges = {"q": _range_rows(p["q_range"], "q_range", 4),
                       "F": _range_rows(p["force_range"], "force_range", 4),
                       "tau": _range_rows(p["tau_range"], "tau_range", 4)}
        self.net = ThreeLayerNet(16, p["hidden"] * p["hidden_size"], 4)
        self.o_act = self.net.size
        self.n_dstate = self.net.size + self.net.activation_size if p["enabled"] else 0

    def _build_chain(self):
        p = self.p
        for key in ("base_distance", "g"):
            if not math.isfinite(p[key]):
                raise ParameterError(f"parameter '{key}' must be finite, got {p[key]}", key)
        try:
            chain = _chain(p["base_distance"], p["mass"], p["g"], p["arm1"], p["arm2"], p["elbow1"], p["elbow2"],
                           p["operating_point"])
        except ParameterError as exc:
            # the chain's p0 / joint ranges are this block's operating point; other names agree
            if exc.param in {s.name for s in self.PARAMS}:
                raise ParameterError(f"direction matrix: {exc}", exc.param) from None
            raise ParameterError(f"parameter 'operating_point': the chain is checked at rest there (its p0), "
                                 f"but: {exc}", "operating_point") from None
        self.chain = chain
        self.length = (chain.arm1.L1 + chain.arm1.L2 + chain.arm2.L1 + chain.arm2.L2) / 4
        self._sensitivity = (sensitivity_function(chain)
                             if p["direction"] in ("derived_fixed", "derived_current", "sensitivity") else None)

    def _constant_direction(self) -> np.ndarray | None:
        """D for the directions that do not depend on the configuration, else None."""
        p = self.p
        kind = p["direction"]
        if kind != "matrix" and p["direction_matrix"] is not None:
            raise ParameterError("parameter 'direction_matrix' applies only with direction: matrix",
                                 "direction_matrix")
        if kind == "printed":
            return PRINTED_D.copy()
        if kind == "printed_rows34_negated":
            return np.vstack([PRINTED_D[:2], -PRINTED_D[2:]])
        if kind == "matrix":
            D = p["direction_matrix"]
            if D is None:
                raise ParameterError("direction: matrix needs 'direction_matrix' (4 x 4)", "direction_matrix")
            if not np.all(np.isfinite(D)):
                raise ParameterError("parameter 'direction_matrix' must hold finite numbers", "direction_matrix")
            if not np.any(D, axis=0).all():
                raise ParameterError("parameter 'direction_matrix' has an all-zero column: that torque "
                                     "would never be trained", "direction_matrix")
            return np.array(D, dtype=float)
        if kind == "derived_fixed":
            return sign_matrix(np.array(self._sensitivity(self.chain.initial_cstate()[:4]), dtype=float))
        return None

    # -- ports -------------------------------------------------------------------------
    def network_structure(self):
        """Its network: 4 vector input nodes of size 4, ``hidden`` nodes of ``hidden_size``, one output node of 4."""
        p = self.p
        return (self.name, 4, int(p["hidden"]), 1, (4, 4, 4, 4), int(p["hidden_size"]), 4, "full")

    def input_ports(self):
        return (Port("q1", 2, "rad"), Port("q2", 2, "rad"),
                Port("f1", 2, "N", "force of arm 1 on the object"), Port("f2", 2, "N", "force of arm 2 on the object"),
                Port("f1d", 2, "N", "desired f1"), Port("f2d", 2, "N", "desired f2"),
                Port("tau1", 2, "N m", "torques applied to arm 1"), Port("tau2", 2, "N m", "torques applied to arm 2"))

    def output_ports(self):
        return (Port("tau_c", 4, "N m", "coordinating torques [tau_1c; tau_2c]"),
                Port("tau_c1", 2, "N m", "coordinating torques of arm 1"),
                Port("tau_c2", 2, "N m", "coordinating torques of arm 2"))

    def initial_dstate(self):
        z = np.zeros(self.n_dstate)
        if self.n_dstate:
            rng = np.random.default_rng(self.p["seed"])
            w = self.net.initial(rng, self.p["init_spread"])
            if self.p["init_output_layer"] == "zero":
                n = self.net
                w[n.n_hidden * n.n_in + n.n_hidden:] = 0.0
            z[: self.net.size] = w
            z[self.o_act + self.net.n_in + self.net.n_hidden:] = 0.5
        return z

    def state_names(self):
        if not self.n_dstate:
            return []
        a = self.net
        return (a.names() + [f"act.x[{i}]" for i in range(a.n_in)] + [f"act.X1[{j}]" for j in range(a.n_hidden)]
                + [f"act.X2[{k}]" for k in range(a.n_out)])

    # -- equations ---------------------------------------------------------------------
    def network_input(self, u):
        """The INPUT-layer vector [q; F; F_d; tau], each scaled to (0, 1) by Eq. 4.12."""
        parts = []
        for key, sig in (("q", ca.vertcat(u["q1"], u["q2"])), ("F", ca.vertcat(u["f1"], u["f2"])),
                         ("F", ca.vertcat(u["f1d"], u["f2d"])), ("tau", ca.vertcat(u["tau1"], u["tau2"]))):
            r = self.ranges[key]
            parts.append((sig - ca.DM(r[:, 0])) / ca.DM(r[:, 1] - r[:, 0]))
        return ca.vertcat(*parts)

    def _stored(self, z) -> Activations:
        a, b = self.net.n_in, self.net.n_hidden
        act = z[self.o_act:]
        return Activations(act[:a], act[a:a + b], act[a + b:])

    def _tau_c(self, z):
        tm = ca.DM(self.tau_max)
        return self._stored(z).X2 * (2 * tm) - tm

    def outputs(self, ctx):
        tau_c = self._tau_c(ctx.z) if self.n_dstate else ca.DM.zeros(4, 1)
        return {"tau_c": tau_c, "tau_c1": tau_c[0:2], "tau_c2": tau_c[2:4]}

    def internal_basis(self, u):
        """T_I = [J1^T; -J2^T] (4 x 2, m) at the joint angles of the inputs."""
        return internal_torque_basis(self.chain.arm1, self.chain.arm2, u["q1"], u["q2"])

    def direction(self, u):
        """D (4 x 4) at the joint angles of the inputs ``u`` (a constant for the fixed kinds)."""
        if self.D is not None:
            return ca.DM(self.D)
        kind = self.p["direction"]
        if kind == "internal":
            T = self.internal_basis(u)
            return ca.horzcat(T, -T).T / self.length
        S = self._sensitivity(ca.vertcat(u["q1"], u["q2"]))
        return S * self.length if kind == "sensitivity" else sign_matrix(S)

    def training_signal(self, u, tau_c):
        """e_s = D^T (F_d - F) - push_penalty (I - P_I) tau_c (N): step C's error signal."""
        e = ca.vertcat(u["f1d"], u["f2d"]) - ca.vertcat(u["f1"], u["f2"])
        signal = ca.mtimes(self.direction(u).T, e)
        kappa = self.p["push_penalty"]
        if kappa:
            signal = signal - kappa * push_part(self.internal_basis(u), tau_c)
        return signal

    def update(self, ctx):
        p = self.p
        z = ctx.z
        w = z[: self.net.size]
        params = self.net.unpack(w)
        gains = (p["eta1"], p["eta"], p["eta1_theta"], p["eta_theta"])
        signal = self.training_signal(ctx.u, self._tau_c(z))
        trained = ThreeLayerNet.pack(self.net.backprop(params, self._stored(z), signal, gains, p["backprop_weights"]))
        w_new = ca.if_else(ctx.k > 0.5, trained, w)
        act = self.net.forward(self.net.unpack(w_new), self.network_input(ctx.u))
        return ca.vertcat(w_new, act.x, act.X1, act.X2)
