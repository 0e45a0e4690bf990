"""Closed kinematic chain: two 2-link arms rigidly holding one object (seed Appendix A).

Each arm's kinematics and dynamics (Appendix A1) are the shared helpers of :mod:`.robots`.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..engine.block import Block, Param, Port, register
from ..engine.errors import ParameterError
from .robots import (ArmParams, arm_from_parameter, coriolis, end_effector_velocity, forward_kinematics,
                     gravity, inertia, inverse_kinematics, jacobian, jacobian_dot)

_ARM_KEYS = ("L1", "L2", "Lc1", "Lc2", "m1", "m2", "I1", "I2")
_Arm = ArmParams  # Table 3.1 defaults


# (q, arm)-ordered views of the robots helpers, used by this block's tests.
def _jacobian(q, a: ArmParams):
    """J = d[Px, Py]/dq, 2x2 (Appendix A1)."""
    return jacobian(a, q)


def _jacobian_dot(q, dq, a: ArmParams, printed: bool = False):
    """dJ/dt, 2x2; ``printed=True`` is Appendix A1's entry (2,1) sign slip."""
    return jacobian_dot(a, q, dq, form="printed" if printed else "corrected")


def _inverse_kinematics(p, a: ArmParams, elbow: int = 1, printed: bool = False):
    """Joint angles reaching the base-frame point ``p`` = [Px, Py].

    ``elbow`` = +1 gives q2 in [0, pi] (the printed branch q1 = theta - theta1), -1 gives
    q2 in [-pi, 0] (q1 = theta + theta1). ``printed=True`` follows Appendix A1 literally:
    theta = arctan(Py/Px), which is wrong by pi for Px < 0, and always the +1 branch.
    The caller checks reachability (the point must lie in the arm's annulus).
    """
    return inverse_kinematics(a, p, 1 if printed else elbow, form="printed" if printed else "atan2")


def _wrap_deg(angle_rad: float) -> float:
    """Angle in degrees wrapped to (-180, 180]."""
    d = math.degrees(angle_rad) % 360.0
    return d - 360.0 if d > 180.0 else d


@register
class TwoArmObject(Block):
    """Two 2-link arms (Table 3.1) rigidly holding a point object of mass m (seed App. A, Eq. 5.5).

    Arm 1's base is the world origin, arm 2's base is at [base_distance, 0]; the Y axis points up.
    Each arm obeys Eq. A.1, H_i q_i'' + C_i q_i' + G_i + J_i^T f_i = tau_i, the object obeys
    m v' - f1 - f2 = [0, -m g] (Eq. 5.5), and both end-effectors move with the object. At every
    evaluation the linear system A X = B of Appendix A2 (step 7) is solved (``ca.solve``) for
    X = [v', q1'', q2'', f1, f2]; f_i is the force robot i exerts on the object.

    State (continuous, 8): [q11, q12, q21, q22, q11', q12', q21', q22'] in rad, rad/s. The object
    is not carried as a state: its position is a function of the joints, and extra states would
    only add constraints to drift. Its position is the mean of the two end-effectors,
    p = (e1 + e2)/2, v = (J1 q1' + J2 q2')/2 (the seed takes p = e1; equal while the chain is closed).

    Constraint drift: with e = e1 - e2 (world frame) the acceleration rows of A X = B impose
    e'' = -(2 alpha e' + beta^2 e) (Baumgarte; alpha = beta = 0 gives the seed's e'' = 0).

    Inputs: ``tau1``, ``tau2`` (2 each, N m) joint torques of arm 1 and arm 2.
    Outputs: ``p`` (2, m), ``v`` (2, m/s), ``a`` (2, m/s^2) object position/velocity/acceleration;
    ``q1``, ``q2`` (2, rad), ``dq1``, ``dq2`` (2, rad/s); ``f1``, ``f2`` (2, N) end forces;
    ``f_int`` = (f1 - f2)/2 internal force and ``f_ext`` = f1 + f2 external force (2, N);
    ``residual`` = e1 - e2 (2, m) and ``residual_v`` = J1 q1' - J2 q2' (2, m/s).
    ``a``, ``f*`` depend directly on the torques. Continuous-time block.

    Initial state: the joints reach ``p0`` by inverse kinematics with the elbow branch
    ``elbow1``/``elbow2`` (sign of q_i2) and move with object velocity ``v0`` (q_i' = J_i^-1 v0).
    The configuration must lie inside ``joint_range1``/``joint_range2`` (degrees; defaults are the
    ranges of seed Sec. 7.7: 0 < q11 < 180, -180 < q12 < 0, 0 < q21 < 180, 0 < q22 < 180; the
    printed inverse kinematics' branch q12 >= 0 contradicts them, hence elbow1 = -1).
    ``jdot`` = "printed" and ``ik`` = "printed" reproduce Appendix A1's slips literally.
    """

    TYPE = "two_arm_object"
    TIME_DOMAIN = "continuous"
    PARAMS = (
        Param("base_distance", "float", 2.0, "X distance from arm 1's base to arm 2's base "
              "(the seed gives none)", unit="m"),
        Param("mass", "float", 5.0, "object mass (Table 7.1: 5 kg, Table 7.2: 10 kg)", unit="kg", minimum=0.0),
        Param("g", "float", 9.81, "gravitational acceleration (the seed gives no value)", unit="m/s^2"),
        Param("arm1", "any", None, "arm 1 parameters: mapping with keys L1 L2 Lc1 Lc2 m1 m2 I1 I2; "
              "missing keys (or null) take Table 3.1"),
        Param("arm2", "any", None, "arm 2 parameters, as arm1"),
        Param("p0", "vector", (0.5, 1.0), "initial object position in arm 1's base frame", unit="m", shape=(2,)),
        Param("v0", "vector", (0.0, 0.0), "initial object velocity", unit="m/s", shape=(2,)),
        Param("elbow1", "int", -1, "elbow branch of arm 1: sign of q12 (Sec. 7.7: -1)", choices=(-1, 1)),
        Param("elbow2", "int", 1, "elbow branch of arm 2: sign of q22 (Sec. 7.7: +1)", choices=(-1, 1)),
        Param("joint_range1", "matrix", ((0.0, 180.0), (-180.0, 0.0)),
              "open ranges [[lo, hi], [lo, hi]] of q11, q12 checked at the initial state", unit="deg",
              shape=(2, 2)),
        Param("joint_range2", "matrix", ((0.0, 180.0), (0.0, 180.0)),
              "open ranges of q21, q22 checked at the initial state", unit="deg", shape=(2, 2)),
        Param("baumgarte_alpha", "float", 0.0, "Baumgarte velocity gain alpha (e'' + 2 alpha e' + "
              "beta^2 e = 0)", unit="1/s", minimum=0.0),
        Param("baumgarte_beta", "float", 0.0, "Baumgarte position gain beta", unit="1/s", minimum=0.0),
        Param("jdot", "str", "corrected", "Jacobian derivative: 'corrected' or Appendix A1 as 'printed'",
              choices=("corrected", "printed")),
        Param("ik", "str", "atan2", "initial inverse kinematics: 'atan2' with the elbow branches, or "
              "Appendix A1 as 'printed' (arctan, branch q2 >= 0 for both arms)", choices=("atan2", "printed")),
    )

    def setup(self):
        p = self.p
        for key in ("base_distance", "g"):
            if not math.isfinite(p[key]):
                raise ParameterError(f"parameter '{key}' must be finite, got {p[key]}", key)
        self.arm1 = arm_from_parameter(p["arm1"], "arm1", p["g"])
        self.arm2 = arm_from_parameter(p["arm2"], "arm2", p["g"])
        self.base2 = np.array([p["base_distance"], 0.0])
        self.n_cstate = 8
        self._x0 = self._initial_configuration()

    # -- initial configuration ------------------------------------------------------
    def _initial_configuration(self) -> np.ndarray:
        p0 = np.asarray(self.p["p0"], dtype=float)
        v0 = np.asarray(self.p["v0"], dtype=float)
        printed = self.p["ik"] == "printed"
        qs, dqs = [], []
        for i, (arm, base, elbow) in enumerate(
                ((self.arm1, np.zeros(2), self.p["elbow1"]), (self.arm2, self.base2, self.p["elbow2"])), 1):
            rel = p0 - base
            r = float(np.hypot(*rel))
            if not (abs(arm.L1 - arm.L2) < r < arm.L1 + arm.L2):
                raise ParameterError(
                    f"parameter 'p0': {p0.tolist()} is {r:.6g} m from arm {i}'s base, outside the open "
                    f"annulus ({abs(arm.L1 - arm.L2):.6g}, {arm.L1 + arm.L2:.6g}) m it can reach without "
                    "a singular Jacobian", "p0")
            if printed and rel[0] == 0.0:
                raise ParameterError(
                    f"parameter 'ik': the printed arctan(Py/Px) is undefined for arm {i} at Px = 0", "ik")
            q = _inverse_kinematics(rel, arm, elbow, printed)
            dq = np.linalg.solve(jacobian(arm, q), v0)
            rng = self.p[f"joint_range{i}"]
            for j in range(2):
                deg = _wrap_deg(q[j])
                lo, hi = rng[j]
                if not lo < deg < hi:
                    raise ParameterError(
                        f"parameter 'joint_range{i}': the initial q{i}{j + 1} = {deg:.4g} deg (from p0 by "
                        f"inverse kinematics, elbow{i} = {elbow}, ik = {self.p['ik']}) is outside "
                        f"({lo:g}, {hi:g}) deg; choose the other elbow branch, another p0 or widen the range",
                        f"joint_range{i}")
            qs.append(q)
            dqs.append(dq)
        return np.concatenate(qs + dqs)

    def initial_cstate(self):
        return self._x0.copy()

    def state_names(self):
        return ["q11", "q12", "q21", "q22", "dq11", "dq12", "dq21", "dq22"]

    # -- ports ------------------------------------------------------------------------
    def input_ports(self):
        return (Port("tau1", 2, "N m", "joint torques of arm 1"),
                Port("tau2", 2, "N m", "joint torques of arm 2"))

    def output_ports(self):
        return (
            Port("p", 2, "m", "object position"), Port("v", 2, "m/s", "object velocity"),
            Port("a", 2, "m/s^2", "object acceleration"),
            Port("q1", 2, "rad"), Port("dq1", 2, "rad/s"), Port("q2", 2, "rad"), Port("dq2", 2, "rad/s"),
            Port("f1", 2, "N", "force of arm 1 on the object"), Port("f2", 2, "N", "force of arm 2 on the object"),
            Port("f_int", 2, "N", "internal force (f1 - f2)/2"), Port("f_ext", 2, "N", "external force f1 + f2"),
            Port("residual", 2, "m", "position constraint residual e1 - e2"),
            Port("residual_v", 2, "m/s", "velocity constraint residual J1 q1' - J2 q2'"),
        )

    # -- equations --------------------------------------------------------------------
    def kinematics(self, x):
        """End-effector positions e1, e2 (world frame) and velocities of the state ``x``."""
        q1, q2, dq1, dq2 = x[0:2], x[2:4], x[4:6], x[6:8]
        e1 = forward_kinematics(self.arm1, q1)
        e2 = forward_kinematics(self.arm2, q2) + ca.DM(self.base2)
        ve1 = end_effector_velocity(self.arm1, q1, dq1)
        ve2 = end_effector_velocity(self.arm2, q2, dq2)
        return e1, e2, ve1, ve2

    def solve_chain(self, x, tau1, tau2):
        """Solve Appendix A2's A X = B: returns dict a, ddq1, ddq2, f1, f2 (columns)."""
        g, m = self.p["g"], self.p["mass"]  # the arms carry the same g (setup)
        jdot = self.p["jdot"]
        q1, q2, dq1, dq2 = x[0:2], x[2:4], x[4:6], x[6:8]
        a1, a2 = self.arm1, self.arm2
        H1, H2 = inertia(a1, q1), inertia(a2, q2)
        J1, J2 = jacobian(a1, q1), jacobian(a2, q2)
        K1 = tau1 - coriolis(a1, q1, dq1) - gravity(a1, q1)
        K2 = tau2 - coriolis(a2, q2, dq2) - gravity(a2, q2)
        r1 = -ca.mtimes(jacobian_dot(a1, q1, dq1, jdot), dq1)
        r2 = -ca.mtimes(jacobian_dot(a2, q2, dq2, jdot), dq2)
        alpha, beta = self.p["baumgarte_alpha"], self.p["baumgarte_beta"]
        if alpha or beta:
            e1, e2, ve1, ve2 = self.kinematics(x)
            stab = (2 * alpha * (ve1 - ve2) + beta**2 * (e1 - e2)) / 2
            r1, r2 = r1 - stab, r2 + stab
        I2, Z = ca.DM.eye(2), ca.DM.zeros(2, 2)
        A = ca.blockcat([
            [m * I2, Z, Z, -I2, -I2],
            [Z, H1, Z, J1.T, Z],
            [Z, Z, H2, Z, J2.T],
            [-I2, J1, Z, Z, Z],
            [-I2, Z, J2, Z, Z],
        ])
        B = ca.vertcat(ca.DM([0.0, -m * g]), K1, K2, r1, r2)
        X = ca.solve(A, B)
        return {"a": X[0:2], "ddq1": X[2:4], "ddq2": X[4:6], "f1": X[6:8], "f2": X[8:10]}

    def derivatives(self, ctx):
        s = self.solve_chain(ctx.x, ctx.u["tau1"], ctx.u["tau2"])
        return ca.vertcat(ctx.x[4:8], s["ddq1"], s["ddq2"])

    def outputs(self, ctx):
        x = ctx.x
        s = self.solve_chain(x, ctx.u["tau1"], ctx.u["tau2"])
        e1, e2, ve1, ve2 = self.kinematics(x)
        f1, f2 = s["f1"], s["f2"]
        return {
            "p": (e1 + e2) / 2, "v": (ve1 + ve2) / 2, "a": s["a"],
            "q1": x[0:2], "dq1": x[4:6], "q2": x[2:4], "dq2": x[6:8],
            "f1": f1, "f2": f2, "f_int": (f1 - f2) / 2, "f_ext": f1 + f2,
            "residual": e1 - e2, "residual_v": ve1 - ve2,
        }
