"""Knowledge-based coordinator for several systems (seed Ch. 5.3-5.5): two arms holding one object.

The principal output is the internal force f_I = (f1 - f2)/2 on the held object (Sec. 5.5);
the coordinator changes only the desired end-effector accelerations of the two servo levels,
P_idm'' = P_id'' + P_idc'' (i = 1, 2), one subsystem at a time (steps 1-9 of Sec. 5.3), each
element by the decision tree of Ch. 3 (:func:`coordsim.blocks.kbc.tree_search`, Eq. 5.3).

Sign of each arm's effect on the internal force (the seed does not state it). With the servo
of Eq. 5.6, a correction c_i of arm i's desired end-effector acceleration changes its desired
joint acceleration by J_i(q_id)^-1 c_i (q_id'' = J_i^-1 (P_id'' - J_i' q_id')) and its torque
by dtau_i = H^_i(q_i) J_i(q_id)^-1 c_i. The chain (Appendix A2) is affine in the torques, so at
the current state dF = (dF/dtau) dtau exactly. In closed form, with each arm's Cartesian
inertia M_i = J_i^-T H_i J_i^-1 (exact servo model, J(q_id) = J(q_i)) and S = m I + M1 + M2:
f_i = J_i^-T (tau_i - h_i) + M_i J_i' q_i' - M_i a and m a = f1 + f2 - m g give

    df_I/dc_1 =  1/2 [M1 - (M1 - M2) S^-1 M1],     df_I/dc_2 = -1/2 [M2 + (M1 - M2) S^-1 M2],

which for M1 = M2 are +M/2 and -M/2: pushing arm 1's end harder along +X squeezes the object
against arm 2 (f_Ix rises), pushing arm 2's harder along +X pulls it away (f_Ix falls). The
block computes this matrix (2 x 4, ``sensitivity``) with CasADi from the ``two_arm_object``
equations at the configurations ``sign_points`` in :meth:`setup`, takes the sign of each
diagonal entry as the search direction of that element (the rules "e < 0 -> increase c" hold
for +1 and are mirrored for -1), and refuses points where a sign changes or vanishes.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..engine.block import MAX_ITERATIONS, MAX_NETWORK, MAX_UNROLL, Block, Context, Param, Port, register
from ..engine.errors import ParameterError
from .closed_chain import TwoArmObject
from .kbc import INACTIVE, search_iteration_bound, tree_search
from .predictors import NNPredictor
from .robots import ArmParams, arm_from_parameter, inertia, jacobian

ELEMENTS = ("arm 1 X", "arm 1 Y", "arm 2 X", "arm 2 Y")


def _per_element(name: str, value, n: int = 4) -> np.ndarray:
    v = np.asarray(value, dtype=float).ravel()
    if v.size == 1:
        v = np.repeat(v, n)
    if v.size != n or not np.all(np.isfinite(v)):
        raise ParameterError(f"parameter '{name}' expects 1 or {n} finite numbers "
                             f"({', '.join(ELEMENTS) if n == 4 else 'X, Y'}), got {np.asarray(value).tolist()}", name)
    return v


def force_map(chain: TwoArmObject, x):
    """The chain's end forces F = [f1; f2] as F0 + Jf tau, tau = [tau1; tau2] (exact: A X = B is
    affine in the torques at a given state ``x``). Returns (F0 (4x1), Jf (4x4))."""
    taus = ca.SX.sym("tau", 4)
    s = chain.solve_chain(x, taus[0:2], taus[2:4])
    F = ca.vertcat(s["f1"], s["f2"])
    Jf = ca.jacobian(F, taus)
    zero = ca.DM.zeros(4, 1)
    return ca.substitute(F, taus, zero), ca.substitute(Jf, taus, zero)


def accel_to_torque(arm: ArmParams, q, qd):
    """dtau/dc of a computed-torque servo (Eq. 5.6) for a change c of the desired end-effector
    acceleration: H^(q) J(q_d)^-1, 2x2."""
    H = inertia(arm, q)
    J = jacobian(arm, qd)
    return ca.solve(J.T, H.T).T


def force_sensitivity(chain: TwoArmObject, servo1: ArmParams, servo2: ArmParams, x, qd1, qd2):
    """dF/dc (4 x 4), F = [f1; f2], for c = [c1; c2], the corrections of both desired
    end-effector accelerations, at the chain state ``x`` with desired joint angles ``qd1``, ``qd2``."""
    _, Jf = force_map(chain, x)
    T1 = accel_to_torque(servo1, x[0:2], qd1)
    T2 = accel_to_torque(servo2, x[2:4], qd2)
    Z = ca.DM.zeros(2, 2)
    return ca.mtimes(Jf, ca.blockcat([[T1, Z], [Z, T2]]))


def internal_force_sensitivity(chain: TwoArmObject, servo1: ArmParams, servo2: ArmParams, x, qd1, qd2):
    """d f_I / d c (2 x 4), f_I = (f1 - f2)/2, as :func:`force_sensitivity`."""
    W = ca.horzcat(0.5 * ca.DM.eye(2), -0.5 * ca.DM.eye(2))
    return ca.mtimes(W, force_sensitivity(chain, servo1, servo2, x, qd1, qd2))


@register
class MultiSystemKBC(Block):
    """Knowledge-based coordinator for two arms holding an object (seed Ch. 5.3-5.5, Eq. 5.3, 8.23).

    Principal output: the internal force f_I = (f1 - f2)/2 (N), desired value ``f_int_desired``
    (Sec. 5.5: 0). Coordination commands: corrections c = [c1x, c1y, c2x, c2y] (m/s^2) of the
    desired end-effector accelerations, P_idm'' = P_id'' + c_i; positions and velocities are
    never touched (the block has no such outputs).

    Search (steps 1-9 of Sec. 5.3): for round = 1..``max_rounds``: for each arm in ``arm_order``:
    for each element of ``axes``: a decision-tree search (Ch. 3, Eq. 5.3; root c0 = the current
    correction, first round 0; interval [a0, b0]; weighting ``K``, 0.5 = bisection; tolerance
    ``epsilon`` on the predicted error e = f^_I,j(k+d|k) - f_Id,j; resolution ``delta``;
    bound-hit and resolution rules take the best c; ``max_iter`` is the search-time limit)
    whose candidates are evaluated by the predictor with the other corrections held at their
    current values; the direction of element (i, j) is the sign of d f_I,j / d c_i,j (module
    docstring). Each element is searched once per round (X then Y of one arm: steps 2-4, then
    the other arm: steps 6-8); a round never stops early, but a search whose root already
    meets epsilon makes no iteration, so later rounds (step 9) cost nothing once the prediction
    reaches its desired value. Unrolled lengths: Eq. 8.23 for a first-round search from
    c0 = 0 (``iteration_bound`` adds one for a later round's off-centre root).
    No K adaptation and no bound expansion (the bounds are the subsystems' constraints).

    Predictors (``predictor``) of the end forces F = [f1; f2] that the KBC queries per candidate
    (the predicted force at step d = ``use_horizon`` enters the rules; the seed uses d = 1):
      ``nn``: the network of Sec. 5.5 inside this block -- an ``nn_predictor`` (Ch. 4) with
          INPUT nodes [P_1d, P_2d, P_1dm'', P_2dm''] at k and k-1 (the seed's eight 2-vectors),
          ``nn_hidden`` HIDDEN nodes of size ``nn_hidden_size``, ``horizon`` OUTPUT nodes
          F^(k+d|k) (six 2-vectors for horizon 3), trained on line by Ch. 4's rules on the
          applied references and measured forces (``nn_*`` parameters). The network sits in
          this block because the search evaluates it at every candidate reference (step 3);
          a separate block would create an algebraic loop. Timing: our plant outputs the
          force just after the torque of tick k is applied; node d is trained on the force
          logged at tick k + d - 1, i.e. the force over the hold interval that the reference of
          tick k + d - 1 commands (node 1 is the interval commanded now, the seed's f(k+1|k)).
      ``perfect``: the exact force of this tick from the chain model: F(c) = F0(x) + Jf(x)
          (tau0 + T(q, q_d) c), tau0 the torques both servos apply for c = 0 (inputs
          ``tau0_1``, ``tau0_2``, e.g. from servos fed with the uncorrected accelerations),
          T = blockdiag(H^_i(q_i) J_i(q_id)^-1). Horizon 1.
      ``input``: root predictions F^0(k+d|k), d = 1..``horizon`` from input ``f_hat`` (any
          predictor fed with the uncorrected references) and the affine candidate model
          F^(c) = F^0 + Jf T c with the constant sensitivity of the first sign point
          (or ``sensitivity``).
    Excitation (warm-up of the network): while t < ``excitation_stop`` (default ``start_time``)
    an AR(1) signal s(k+1) = rho s(k) + sqrt(1 - rho^2) sigma w(k) (``excitation_std`` sigma,
    ``excitation_corr`` rho, w standard normal, one per element) is added to the applied
    accelerations. Before ``start_time`` c = 0.

    Ports (sizes in brackets; all modes): in ``a1_d``, ``a2_d`` [2] (m/s^2) desired end-effector
    accelerations; ``nn``: ``p1_d``, ``p2_d`` [2] (m) desired end-effector positions, ``f1``,
    ``f2`` [2] (N) measured end forces (used only by the update); ``perfect``: ``q1``, ``dq1``,
    ``q2``, ``dq2`` [2] (rad, rad/s) measured joints, ``qd1``, ``qd2`` [2] (rad) desired joints,
    ``tau0_1``, ``tau0_2`` [2] (N m) root torques; ``input``: ``f_hat`` [4 horizon] (N).
    Out ``a1_dm``, ``a2_dm`` [2] (m/s^2) modified accelerations (with excitation), ``c`` [4]
    (m/s^2), ``excitation`` [4] (m/s^2), ``f_int_hat0`` [2] / ``f_int_hat`` [2] (N) predicted
    internal force at d for c = 0 / for the chosen c, ``f_hat`` [4 D] (N) predicted F for the
    chosen c, d = 1..D, ``iterations`` [1] tree iterations this sample, ``iterations_max`` [1]
    the most of any single search, ``status`` [4] outcome of each element's last search
    (kbc codes: 0 converged, 1 bound hit, 2 search limit, 3 resolution, 5 inactive).
    Discrete; sample time = the block's ``sample_time`` (seed: 10 ms).

    Model parameters (the sign, the perfect predictor): ``mass``, ``base_distance``, ``g``,
    ``arm1``, ``arm2``, ``elbow1``, ``elbow2``, ``jdot`` as in ``two_arm_object``; the servos'
    model ``servo_arm1``/``servo_arm2`` (default: Table 3.1, the exact single-arm model);
    ``sign_points`` object positions (n x 2, m) where the sign is derived, or ``signs`` given.
    """

    TYPE = "kbc_multi"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("predictor", "str", "nn", doc="force predictor queried per candidate", choices=("nn", "perfect", "input")),
        Param("a0", "vector", (-4.0,), doc="lower bound of each correction (1 or 4 numbers), < 0", unit="m/s^2"),
        Param("b0", "vector", (4.0,), doc="upper bound of each correction (1 or 4 numbers), > 0", unit="m/s^2"),
        Param("K", "float", 0.5, doc="weighting factor of Eq. 5.3, 0 < K < 1 (0.5: bisection)"),
        Param("epsilon", "float", 0.05, doc="tolerance on the predicted internal-force error", unit="N"),
        Param("delta", "float", 0.005, doc="resolution of c (Eq. 8.23's delta)", unit="m/s^2"),
        Param("max_iter", "int", 50, doc="iterations allowed per search (T_max)", minimum=1, maximum=MAX_ITERATIONS),
        Param("max_rounds", "int", 2, doc="repetitions of steps 2-8 (step 9)", minimum=1, maximum=MAX_UNROLL),
        Param("axes", "str", "xy", doc="elements corrected: X and Y, or one", choices=("xy", "x", "y")),
        Param("arm_order", "str", "12", doc="subsystem modified first (steps 2-4) and second (6-8)",
              choices=("12", "21")),
        Param("f_int_desired", "vector", (0.0, 0.0), doc="desired internal force", unit="N", shape=(2,)),
        Param("use_horizon", "int", 1, doc="prediction step d whose force enters the rules", minimum=1, maximum=MAX_NETWORK),
        Param("horizon", "int", 3, doc="D: prediction steps of the nn / input predictor", minimum=1, maximum=MAX_NETWORK),
        Param("start_time", "float", 0.0, doc="no correction before this time", unit="s"),
        Param("excitation_std", "float", 0.0, doc="std of the warm-up excitation", unit="m/s^2", minimum=0.0),
        Param("excitation_corr", "float", 0.0, doc="AR(1) coefficient rho of the excitation, 0 <= rho < 1"),
        Param("excitation_stop", "float", None, doc="end of the excitation (default start_time)", unit="s"),
        Param("nn_hidden", "int", 5, doc="HIDDEN nodes of the network", minimum=1, maximum=MAX_NETWORK),
        Param("nn_hidden_size", "int", 2, doc="size of each HIDDEN node", minimum=1, maximum=MAX_NETWORK),
        Param("nn_u_min", "vector", (0.0, 0.0, 0.0, 0.0, -5.0, -5.0, -5.0, -5.0),
              doc="input range low end, [P_1d, P_2d, P_1dm'', P_2dm''] (1 or 8 numbers)"),
        Param("nn_u_max", "vector", (2.0, 2.0, 2.0, 2.0, 5.0, 5.0, 5.0, 5.0), doc="input range high end"),
        Param("nn_y_min", "vector", (-60.0,), doc="force range low end, [f1; f2] (1 or 4 numbers)", unit="N"),
        Param("nn_y_max", "vector", (60.0,), doc="force range high end", unit="N"),
        Param("nn_eta", "float", 0.5, doc="gain of the INPUT->HIDDEN weights and hidden thresholds", minimum=0.0),
        Param("nn_eta1", "float", 0.5, doc="gain of the HIDDEN->OUTPUT weights and output thresholds", minimum=0.0),
        Param("nn_mode", "str", "updating", doc="neural predictor trained online throughout, or only until nn_switch_time", choices=("updating", "training_operation")),
        Param("nn_switch_time", "float", None, doc="end of training with nn_mode training_operation", unit="s"),
        Param("nn_gradient", "str", "stored", doc="activations used by the update: stored with the prediction, or the literal current ones", choices=("stored", "literal")),
        Param("nn_seed", "int", 0, doc="seed of the initial weights"),
        Param("nn_init_scale", "float", 0.5, doc="initial weights uniform in (-s, s)", minimum=0.0),
        Param("mass", "float", 5.0, doc="object mass of the chain model", unit="kg", minimum=0.0),
        Param("base_distance", "float", 2.0, doc="X distance between the arms' bases", unit="m"),
        Param("g", "float", 9.81, doc="gravitational acceleration", unit="m/s^2"),
        Param("arm1", "any", None, doc="arm 1 of the chain model (two_arm_object's arm1)"),
        Param("arm2", "any", None, doc="arm 2 of the chain model"),
        Param("elbow1", "int", -1, doc="elbow branch of arm 1", choices=(-1, 1)),
        Param("elbow2", "int", 1, doc="elbow branch of arm 2", choices=(-1, 1)),
        Param("jdot", "str", "corrected", choices=("corrected", "printed")),
        Param("servo_arm1", "any", None, doc="arm model of servo 1 (H^), default Table 3.1"),
        Param("servo_arm2", "any", None, doc="arm model of servo 2 (H^), default Table 3.1"),
        Param("sign_points", "matrix", ((0.5, 1.0),), doc="object positions (rows [x, y]) where the signs "
              "are derived; the first also gives the input predictor's sensitivity", unit="m", shape=(None, 2)),
        Param("signs", "vector", None, doc="search directions of the 4 elements (+1/-1) instead of derived ones"),
        Param("sensitivity", "matrix", None, doc="input predictor: d f_I / d c (2 x 4) instead of the derived one",
              shape=(2, 4)),
    )

    # -- setup ------------------------------------------------------------------------
    def setup(self):
        p = self.p
        self.a0 = _per_element("a0", p["a0"])
        self.b0 = _per_element("b0", p["b0"])
        for e in range(4):
            if not self.a0[e] < 0.0 < self.b0[e]:
                raise ParameterError(
                    f"parameters 'a0'/'b0' must satisfy a0 < 0 < b0 (the root correction is 0) for {ELEMENTS[e]}, "
                    f"got [{self.a0[e]:g}, {self.b0[e]:g}]", "a0" if self.a0[e] >= 0 else "b0")
        if not 0.0 < p["K"] < 1.0:
            raise ParameterError(f"parameter 'K' must satisfy 0 < K < 1, got {p['K']}", "K")
        for key in ("epsilon", "delta"):
            if not p[key] > 0.0:
                raise ParameterError(f"parameter '{key}' must be > 0, got {p[key]}", key)
        if not 0.0 <= p["excitation_corr"] < 1.0:
            raise ParameterError(f"parameter 'excitation_corr' must satisfy 0 <= rho < 1, got {p['excitation_corr']}",
                                 "excitation_corr")
        self.mode = p["predictor"]
        self.D = 1 if self.mode == "perfect" else p["horizon"]
        if p["use_horizon"] > self.D:
            raise ParameterError(
                f"parameter 'use_horizon' must be <= {self.D} (the predictor's horizon"
                f"{'; the perfect predictor gives the force of this sample only' if self.mode == 'perfect' else ''}),"
                f" got {p['use_horizon']}", "use_horizon")
        self.stop_exc = p["start_time"] if p["excitation_stop"] is None else p["excitation_stop"]
        self.servo1 = arm_from_parameter(p["servo_arm1"], "servo_arm1", p["g"])
        self.servo2 = arm_from_parameter(p["servo_arm2"], "servo_arm2", p["g"])
        pts = np.asarray(p["sign_points"], dtype=float)
        if pts.shape[0] < 1:
            raise ParameterError("parameter 'sign_points' needs at least one row [x, y]", "sign_points")
        self.models = [self._chain_at(pt) for pt in pts]
        self.model = self.models[0]
        self.force_sensitivities = [self._sensitivity_at(m) for m in self.models]
        W = np.hstack([0.5 * np.eye(2), -0.5 * np.eye(2)])
        self.sensitivities = [W @ dF for dF in self.force_sensitivities]
        if p["sensitivity"] is not None:
            # Only d f_I/d c given: split it as +/- onto f1 and f2 (only f_I enters the rules).
            G = np.asarray(p["sensitivity"], dtype=float)
            self.input_force_sensitivity = np.vstack([G, -G])
        else:
            self.input_force_sensitivity = self.force_sensitivities[0]
        self.signs = self._signs(pts)
        els = {"xy": (0, 1), "x": (0,), "y": (1,)}[p["axes"]]
        arms = (0, 1) if p["arm_order"] == "12" else (1, 0)
        self.order = tuple(2 * a + j for a in arms for j in els)
        K, delta = p["K"], p["delta"]
        # Unrolled length per (round, element): the first round starts at c0 = 0, later ones anywhere in (a0, b0).
        self.n_unroll = [[min(p["max_iter"], search_iteration_bound(self.a0[e], self.b0[e],
                                                                    0.0 if r == 0 else self.a0[e], K, delta))
                          for e in range(4)] for r in range(p["max_rounds"])]
        self.iteration_bound = max(max(row) for row in self.n_unroll)
        self.iteration_bound_total = sum(row[e] for row in self.n_unroll for e in self.order)
        off = 0
        self._sl = {}
        if self.mode == "nn":
            self.nnp = self._network()
            self._sl["nn"] = (0, self.nnp.n_dstate)
            off = self.nnp.n_dstate
            self._sl["f_prev"] = (off, off + 4)
            off += 4
        self.n_exc = 4 if p["excitation_std"] > 0.0 else 0
        self._sl["exc"] = (off, off + self.n_exc)
        off += self.n_exc
        self.n_dstate = off
        self.n_noise = self.n_exc

    def _chain_at(self, point) -> TwoArmObject:
        p = self.p
        raw = dict(base_distance=p["base_distance"], mass=p["mass"], g=p["g"], arm1=p["arm1"], arm2=p["arm2"],
                   p0=[float(point[0]), float(point[1])], elbow1=p["elbow1"], elbow2=p["elbow2"], jdot=p["jdot"],
                   joint_range1=[[-360.0, 360.0], [-360.0, 360.0]], joint_range2=[[-360.0, 360.0], [-360.0, 360.0]])
        try:
            return TwoArmObject.from_params(f"{self.name}.model", raw)
        except ParameterError as exc:
            name = {"p0": "sign_points", "joint_range1": "sign_points", "joint_range2": "sign_points",
                    None: "sign_points"}.get(exc.param, exc.param)
            raise ParameterError(f"parameter '{name}' (chain model of the coordinator): {exc}", name) from None

    def _sensitivity_at(self, chain: TwoArmObject) -> np.ndarray:
        x = ca.DM(chain.initial_cstate())
        return np.array(ca.evalf(force_sensitivity(chain, self.servo1, self.servo2, x, x[0:2], x[2:4])))

    def _signs(self, pts) -> np.ndarray:
        if self.p["signs"] is not None:
            s = np.asarray(self.p["signs"], dtype=float).ravel()
            if s.size != 4 or not np.all(np.abs(s) == 1.0):
                raise ParameterError(f"parameter 'signs' expects 4 numbers, each +1 or -1 ({', '.join(ELEMENTS)}),"
                                     f" got {s.tolist()}", "signs")
            return s
        diag = np.array([[G[e % 2, e] for e in range(4)] for G in self.sensitivities])
        scale = np.max(np.abs(np.array(self.sensitivities)))
        for e in range(4):
            col = diag[:, e]
            if np.any(np.abs(col) <= 1e-9 * max(scale, 1.0)) or len(set(np.sign(col))) > 1:
                raise ParameterError(
                    f"parameter 'sign_points': the effect of {ELEMENTS[e]} on the internal force "
                    f"(d f_I/d c = {', '.join(f'{v:.4g}' for v in col)} at {pts.tolist()}) vanishes or changes sign; "
                    "give points where it does not, or 'signs'", "sign_points")
        return np.sign(diag[0])

    def _network(self) -> NNPredictor:
        p = self.p
        raw = dict(u_size=8, y_size=4, u_taps=[0, 1], y_taps=[], horizon=self.D, hidden=p["nn_hidden"],
                   hidden_size=p["nn_hidden_size"], u_min=p["nn_u_min"], u_max=p["nn_u_max"], y_min=p["nn_y_min"],
                   y_max=p["nn_y_max"], eta=p["nn_eta"], eta1=p["nn_eta1"], eta_theta=p["nn_eta"],
                   eta1_theta=p["nn_eta1"], mode=p["nn_mode"], gradient=p["nn_gradient"], seed=p["nn_seed"],
                   init_scale=p["nn_init_scale"])
        if p["nn_switch_time"] is not None:
            raw["switch_time"] = p["nn_switch_time"]
        try:
            return NNPredictor.from_params(f"{self.name}.nn", raw, self.sample_time)
        except ParameterError as exc:
            pname = exc.param or ""
            mine = {"u_min": "nn_u_min", "u_max": "nn_u_max", "y_min": "nn_y_min", "y_max": "nn_y_max",
                    "switch_time": "nn_switch_time"}.get(pname, "nn_" + pname if pname else "predictor")
            raise ParameterError(f"parameter '{mine}': {exc}", mine) from None

    # -- ports ------------------------------------------------------------------------
    def search_iterations(self):
        """One search per distinct element bound [a0, b0]: the first round's root at 0, a later
        round's anywhere (worst at a bound); ``per_sample`` sums every element and round."""
        p = self.p
        a0s, b0s = list(map(float, self.a0)), list(map(float, self.b0))
        names = ("c1x", "c1y", "c2x", "c2y")
        seen, searches = {}, []
        for e in self.order:
            seen.setdefault((a0s[e], b0s[e]), []).append(names[e])
        for (a0, b0), els in seen.items():
            searches.append((f"{', '.join(els)}: first round (root 0)", a0, b0, 0.0, ""))
            if p["max_rounds"] > 1:
                searches.append((f"{', '.join(els)}: later rounds (root anywhere)", a0, b0, a0,
                                 "worst root at a bound"))
        return {"searches": tuple(searches), "K": float(p["K"]), "delta": float(p["delta"]),
                "unrolled_per_search": int(self.iteration_bound), "per_sample": int(self.iteration_bound_total),
                "max_iter": int(p["max_iter"])}

    def network_structure(self):
        """Its force predictor's network (``mode: nn``), else None."""
        if self.mode != "nn":
            return None
        n = self.nnp.net
        return (f"{self.name} (its force predictor)", len(n.in_sizes), n.n_hidden, n.n_out, tuple(n.in_sizes),
                n.hidden_size, n.out_size, n.coupling)

    def input_ports(self):
        ports = [Port("a1_d", 2, "m/s^2", "desired acceleration of end-effector 1"),
                 Port("a2_d", 2, "m/s^2", "desired acceleration of end-effector 2")]
        if self.mode == "nn":
            ports += [Port("p1_d", 2, "m", "desired position of end-effector 1"),
                      Port("p2_d", 2, "m", "desired position of end-effector 2"),
                      Port("f1", 2, "N", "measured force of arm 1 on the object"),
                      Port("f2", 2, "N", "measured force of arm 2 on the object")]
        elif self.mode == "perfect":
            for i in (1, 2):
                ports += [Port(f"q{i}", 2, "rad"), Port(f"dq{i}", 2, "rad/s"), Port(f"qd{i}", 2, "rad")]
            ports += [Port("tau0_1", 2, "N m", "servo 1 torque for c = 0"),
                      Port("tau0_2", 2, "N m", "servo 2 torque for c = 0")]
        else:
            ports.append(Port("f_hat", 4 * self.D, "N", "root predictions [f1; f2](k+d|k), d = 1..D"))
        return tuple(ports)

    def output_ports(self):
        return (Port("a1_dm", 2, "m/s^2"), Port("a2_dm", 2, "m/s^2"), Port("c", 4, "m/s^2"),
                Port("excitation", 4, "m/s^2"), Port("f_int_hat0", 2, "N"), Port("f_int_hat", 2, "N"),
                Port("f_hat", 4 * self.D, "N"), Port("iterations", 1), Port("iterations_max", 1), Port("status", 4))

    def initial_dstate(self):
        z = np.zeros(self.n_dstate)
        if self.mode == "nn":
            a, b = self._sl["nn"]
            z[a:b] = self.nnp.initial_dstate()
        return z

    def _z(self, z, key):
        a, b = self._sl[key]
        return z[a:b]

    # -- equations --------------------------------------------------------------------
    def _excitation(self, ctx):
        if not self.n_exc:
            return ca.DM.zeros(4, 1)
        return ca.if_else(ctx.t < self.stop_exc, self._z(ctx.z, "exc"), ca.DM.zeros(4, 1))

    def _predictor(self, ctx, exc):
        """A function c (4x1) -> predicted F = [f1; f2] for d = 1..D (4 D x 1)."""
        u = ctx.u
        a_d = ca.vertcat(u["a1_d"], u["a2_d"])
        if self.mode == "nn":
            nn_z = self._z(ctx.z, "nn")
            f_prev = self._z(ctx.z, "f_prev")
            pos = ca.vertcat(u["p1_d"], u["p2_d"])
            net = self._network_function(ctx.dt)

            def predict(c):
                return net(ctx.t, ctx.k, nn_z, f_prev, ca.vertcat(pos, a_d + c + exc))
            return predict
        if self.mode == "perfect":
            x = ca.vertcat(u["q1"], u["q2"], u["dq1"], u["dq2"])
            F0, Jf = force_map(self.model, x)
            T1 = accel_to_torque(self.servo1, u["q1"], u["qd1"])
            T2 = accel_to_torque(self.servo2, u["q2"], u["qd2"])
            tau0 = ca.vertcat(u["tau0_1"], u["tau0_2"])
            base = F0 + ca.mtimes(Jf, tau0 + ca.vertcat(ca.mtimes(T1, exc[0:2]), ca.mtimes(T2, exc[2:4])))
            Z = ca.DM.zeros(2, 2)
            G = ca.mtimes(Jf, ca.blockcat([[T1, Z], [Z, T2]]))

            def predict(c):
                return base + ca.mtimes(G, c)
            return predict
        dF = ca.DM(self.input_force_sensitivity)

        def predict(c):
            return u["f_hat"] + ca.repmat(ca.mtimes(dF, c + exc), self.D, 1)
        return predict

    def _network_function(self, dt) -> ca.Function:
        """The network's prediction y_hat(t, k, z_nn, f_prev, u) as one CasADi function, built
        once per block: the search calls it at every candidate, which inlines the same
        expressions as writing the network out each time, at a fraction of the Python work."""
        fns = self.__dict__.setdefault("_network_fns", {})
        if dt not in fns:
            t, k = ca.SX.sym("t"), ca.SX.sym("k")
            z, y = ca.SX.sym("z", self.nnp.n_dstate), ca.SX.sym("y", 4)
            uin = ca.SX.sym("u", 8)
            nctx = Context(t, k, ca.SX(0, 1), z, {"u": uin, "y": y}, ca.SX(0, 1), dt)
            fns[dt] = ca.Function(f"{self.name}_nn", [t, k, z, y, uin], [self.nnp.outputs(nctx)["y_hat"]])
        return fns[dt]

    def _internal(self, F):
        d = self.p["use_horizon"]
        f = F[4 * (d - 1):4 * d]
        return (f[0:2] - f[2:4]) / 2

    def search(self, ctx):
        """Steps 1-9 of Sec. 5.3 for this sample. Returns a dict with ``c``, ``exc``, ``F0``, ``F``,
        ``iterations``, ``iterations_max``, ``status`` and ``searches`` (one dict per tree search:
        round, element, c, iterations, status)."""
        p = self.p
        exc = self._excitation(ctx)
        predict_F = self._predictor(ctx, exc)
        target = ca.DM(np.asarray(p["f_int_desired"], dtype=float))
        c = [ca.DM(0.0) for _ in range(4)]
        status = [ca.DM(INACTIVE) for _ in range(4)]
        total, most = ca.DM(0), ca.DM(0)
        searches = []
        for r in range(p["max_rounds"]):
            for e in self.order:
                j = e % 2

                def predict(cv, i, e=e, j=j, base=tuple(c)):
                    cc = list(base)
                    cc[e] = cv
                    return self._internal(predict_F(ca.vertcat(*cc)))[j]
                res = tree_search(predict, target[j], a0=float(self.a0[e]), b0=float(self.b0[e]),
                                  c0=0.0 if r == 0 else c[e], K=p["K"], epsilon=p["epsilon"], delta=p["delta"],
                                  n_unroll=self.n_unroll[r][e], max_iter=p["max_iter"],
                                  direction=float(self.signs[e]))
                c[e] = res["c"]
                status[e] = res["status"]
                total = total + res["iterations"]
                most = ca.fmax(most, res["iterations"])
                searches.append({"round": r, "element": e, "c": res["c"], "iterations": res["iterations"],
                                 "status": res["status"]})
        on = ctx.t >= p["start_time"]
        cvec = ca.if_else(on, ca.vertcat(*c), ca.DM.zeros(4, 1))
        return {"c": cvec, "exc": exc, "F0": predict_F(ca.DM.zeros(4, 1)), "F": predict_F(cvec),
                "iterations": ca.if_else(on, total, 0), "iterations_max": ca.if_else(on, most, 0),
                "status": ca.if_else(on, ca.vertcat(*status), ca.DM(np.full(4, float(INACTIVE)))),
                "searches": searches}

    _RESULTS = ("c", "exc", "F0", "F", "iterations", "iterations_max", "status")

    def _search_function(self) -> ca.Function:
        """:meth:`search` as one CasADi function of (t, k, z, w, inputs), built on first use.

        It depends on the parameters only (a derived constant, like the matrices of setup());
        calling it on the engine's symbols inlines it, so outputs and update share one graph
        instead of rebuilding the unrolled search in Python for every call.
        """
        fn = self.__dict__.get("_search_fn")
        if fn is None:
            t, k = ca.SX.sym("t"), ca.SX.sym("k")
            z, w = ca.SX.sym("z", self.n_dstate), ca.SX.sym("w", self.n_noise)
            u = {p.name: ca.SX.sym(p.name, p.size) for p in self.input_ports()}
            s = self.search(Context(t, k, ca.SX(0, 1), z, u, w, self.sample_time))
            fn = ca.Function(f"{self.name}_search", [t, k, z, w, *u.values()], [s[key] for key in self._RESULTS],
                             ["t", "k", "z", "w", *u], list(self._RESULTS))
            self.__dict__["_search_fn"] = fn
        return fn

    def _run_search(self, ctx) -> dict:
        fn = self._search_function()
        z = ctx.z if self.n_dstate else ca.DM.zeros(0, 1)
        w = ctx.w if self.n_noise else ca.DM.zeros(0, 1)
        out = fn(ctx.t, ctx.k, z, w, *[ctx.u[p.name] for p in self.input_ports()])
        return dict(zip(self._RESULTS, out))

    def outputs(self, ctx):
        s = self._run_search(ctx)
        c, exc = s["c"], s["exc"]
        return {"a1_dm": ctx.u["a1_d"] + c[0:2] + exc[0:2], "a2_dm": ctx.u["a2_d"] + c[2:4] + exc[2:4],
                "c": c, "excitation": exc, "f_int_hat0": self._internal(s["F0"]), "f_int_hat": self._internal(s["F"]),
                "f_hat": s["F"], "iterations": s["iterations"], "iterations_max": s["iterations_max"],
                "status": s["status"]}

    def update(self, ctx):
        parts = []
        if self.mode == "nn":
            s = self._run_search(ctx)
            u = ctx.u
            applied = ca.vertcat(u["p1_d"], u["p2_d"], u["a1_d"], u["a2_d"]) + ca.vertcat(ca.DM.zeros(4, 1),
                                                                                          s["c"] + s["exc"])
            nctx = Context(ctx.t, ctx.k, ca.DM.zeros(0, 1), self._z(ctx.z, "nn"),
                           {"u": applied, "y": self._z(ctx.z, "f_prev")}, ca.DM.zeros(0, 1), ctx.dt)
            parts += [self.nnp.update(nctx), ca.vertcat(u["f1"], u["f2"])]
        if self.n_exc:
            rho, sig = self.p["excitation_corr"], self.p["excitation_std"]
            parts.append(rho * self._z(ctx.z, "exc") + math.sqrt(1.0 - rho * rho) * sig * ctx.w[0:4])
        return ca.vertcat(*parts)
