"""Servo level of two 2-link arms holding one object (seed Ch. 5.5, Ch. 7.6-7.7, Appendix A).

``object_trajectory_ik`` turns the object's desired trajectory into each arm's desired joint
trajectory (Appendix A1 inverse kinematics and Jacobians); ``force_sharing`` gives the desired
end forces of Eq. (7.23)/(7.26) that the coordinators and the metrics compare with. The
computed-torque servos themselves are ``computed_torque`` blocks (Eq. 5.6 / 7.25), one per arm;
``diagrams/parts/two_arm_servo.yaml`` wires the whole servo level around the ``two_arm_object``
plant.

Frames: arm 1's base is the world origin, arm 2's base is at [base_distance, 0] (as in
``two_arm_object``); both end-effectors sit at the object's position (Appendix A2 step 3).
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..engine.block import Block, Param, Port, register
from ..engine.errors import ParameterError
from .robots import ArmParams, arm_from_parameter, inverse_kinematics, jacobian, jacobian_dot

def joint_trajectory(a: ArmParams, rel, vel, acc, elbow: int, ik: str = "atan2", jdot: str = "corrected"):
    """(q_d, q_d', q_d'') of one arm from its end-effector's desired (position in the arm's base
    frame, velocity, acceleration): q_d by inverse kinematics, q_d' = J^-1 v,
    q_d'' = J^-1 (a - J' q_d') (Appendix A1). CasADi in, CasADi columns out."""
    # Appendix A1 prints one branch only (q2 = +arccos), hence elbow +1 with the printed form.
    q = inverse_kinematics(a, rel, elbow) if ik == "atan2" else inverse_kinematics(a, rel, 1, form="printed")
    J = jacobian(a, q)
    dq = ca.solve(J, vel)
    ddq = ca.solve(J, acc - ca.mtimes(jacobian_dot(a, q, dq, jdot), dq))
    return q, dq, ddq


@register
class ObjectTrajectoryIK(Block):
    """Desired joint trajectories of both arms from the object's desired trajectory (App. A1).

    Inputs: ``p`` (2, m), ``v`` (2, m/s) desired object position and velocity (world frame,
    arm 1's base at the origin); desired accelerations either ``a`` (2, m/s^2, the object's,
    ``acceleration_inputs: object``) or ``a1``, ``a2`` (2 each, m/s^2, each end-effector's,
    ``acceleration_inputs: per_arm``; the Ch. 5 KBC modifies these: P_idm'' = P_idc'' + P_id'').
    Outputs (2 each): ``qd1``, ``dqd1``, ``ddqd1`` (rad, rad/s, rad/s^2) of arm 1 and ``qd2``,
    ``dqd2``, ``ddqd2`` of arm 2, for the computed-torque servos (Eq. 5.6 / 7.25).

    Arm i's end-effector is at the object: P_1 = P, P_2 = P - [base_distance, 0] in arm 2's base
    frame (App. A2 step 3). q_id by inverse kinematics with elbow branch ``elbow1``/``elbow2``
    (sign of q_i2; Sec. 7.7's joint ranges need -1 for arm 1 and +1 for arm 2) and atan2
    (``ik: atan2``; ``ik: printed`` is Appendix A1 literally, arctan and the branch q_i2 >= 0 for
    both arms, wrong by pi wherever P_x < 0 as for arm 2), q_id' = J_i^-1 P_i',
    q_id'' = J_i^-1 (P_i'' - J_i' q_id') with J' as derived (``jdot: corrected``) or as printed
    (``jdot: printed``, entry (2,1) with +L1 s1 q1'). Singular where an arm is stretched or
    folded (|P_i| = L1 + L2 or |L1 - L2|); out of reach gives NaN.
    No state; any time domain (in the servo level it runs at the servos' 10 ms).
    """

    TYPE = "object_trajectory_ik"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("base_distance", "float", 2.0, "X distance from arm 1's base to arm 2's base", unit="m"),
        Param("arm1", "any", None, "arm 1 parameters: mapping with keys L1 L2 Lc1 Lc2 m1 m2 I1 I2 "
              "(only L1, L2 matter here); missing keys (or null) take Table 3.1"),
        Param("arm2", "any", None, "arm 2 parameters, as arm1"),
        Param("elbow1", "int", -1, "elbow branch of arm 1: sign of q12 (Sec. 7.7: -1)", choices=(-1, 1)),
        Param("elbow2", "int", 1, "elbow branch of arm 2: sign of q22 (Sec. 7.7: +1)", choices=(-1, 1)),
        Param("acceleration_inputs", "str", "object", "'object': one input a; 'per_arm': inputs a1, a2",
              choices=("object", "per_arm")),
        Param("ik", "str", "atan2", "inverse kinematics: 'atan2' with the elbow branches, or Appendix A1 "
              "as 'printed'", choices=("atan2", "printed")),
        Param("jdot", "str", "corrected", "Jacobian derivative: 'corrected' or Appendix A1 as 'printed'",
              choices=("corrected", "printed")),
    )

    def setup(self):
        if not math.isfinite(self.p["base_distance"]):
            raise ParameterError(f"parameter 'base_distance' must be finite, got {self.p['base_distance']}",
                                 "base_distance")
        self.arm1 = arm_from_parameter(self.p["arm1"], "arm1")
        self.arm2 = arm_from_parameter(self.p["arm2"], "arm2")
        self.base2 = np.array([self.p["base_distance"], 0.0])

    def input_ports(self):
        ports = (Port("p", 2, "m", "desired object position"), Port("v", 2, "m/s", "desired object velocity"))
        if self.p["acceleration_inputs"] == "object":
            return ports + (Port("a", 2, "m/s^2", "desired object acceleration"),)
        return ports + (Port("a1", 2, "m/s^2", "desired acceleration of end-effector 1"),
                        Port("a2", 2, "m/s^2", "desired acceleration of end-effector 2"))

    def output_ports(self):
        out = ()
        for i in (1, 2):
            out += (Port(f"qd{i}", 2, "rad", f"desired joint angles of arm {i}"),
                    Port(f"dqd{i}", 2, "rad/s", f"desired joint rates of arm {i}"),
                    Port(f"ddqd{i}", 2, "rad/s^2", f"desired joint accelerations of arm {i}"))
        return out

    def outputs(self, ctx):
        u = ctx.u
        if self.p["acceleration_inputs"] == "object":
            a1 = a2 = u["a"]
        else:
            a1, a2 = u["a1"], u["a2"]
        ik, jd = self.p["ik"], self.p["jdot"]
        out = {}
        for i, arm, rel, acc, elbow in ((1, self.arm1, u["p"], a1, self.p["elbow1"]),
                                        (2, self.arm2, u["p"] - ca.DM(self.base2), a2, self.p["elbow2"])):
            q, dq, ddq = joint_trajectory(arm, rel, u["v"], acc, elbow, ik, jd)
            out.update({f"qd{i}": q, f"dqd{i}": dq, f"ddqd{i}": ddq})
        return out


def _vec2(p: Mapping[str, Any], name: str, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    v = np.asarray(p[name], dtype=float).reshape(-1)
    if v.size == 1:
        v = np.repeat(v, 2)
    if v.size != 2 or not np.all(np.isfinite(v)):
        raise ParameterError(f"parameter '{name}' expects 1 or 2 finite numbers (X, Y), got {p[name]!r}", name)
    if lo is not None and not np.all((v >= lo) & (v <= hi)):
        raise ParameterError(f"parameter '{name}' must lie in [{lo:g}, {hi:g}], got {v.tolist()}", name)
    return v


@register
class ForceSharing(Block):
    """Desired forces on the held object, Eq. (7.23) and (7.26) (Sec. 5.5: F_d of Eq. 5.7).

    f_d = m (P_d'' + [0, g]) (the object's Newton law, Eq. 5.5/7.23, for the desired acceleration),
    f_1d = sigma f_d + f_b, f_2d = (I_2 - sigma) f_d - f_b (Eq. 7.26; the seed's I_6 is a slip for
    I_2), f_Id = (f_1d - f_2d)/2 = f_b + (2 sigma - I_2) f_d / 2.

    Input: ``a`` (2, m/s^2) desired object acceleration. Outputs: ``f_d`` (2, N) desired external
    force, ``f1d``, ``f2d`` (2, N), ``F_d`` = [f_1d; f_2d] (4, N), ``f_Id`` (2, N) desired internal
    force. Params: ``mass`` (kg), ``g`` (m/s^2), ``sigma`` = diag(sigma_x, sigma_y) with entries in
    [0, 1] (Sec. 7.7: 0.5, 0.5), ``f_b`` (N; Sec. 7.7: 0). No state; any time domain.
    """

    TYPE = "force_sharing"
    TIME_DOMAIN = "any"
    PARAMS = (
        Param("mass", "float", 5.0, "object mass (Table 7.1: 5 kg, Table 7.2: 10 kg)", unit="kg", minimum=0.0),
        Param("g", "float", 9.81, "gravitational acceleration", unit="m/s^2"),
        Param("sigma", "vector", (0.5, 0.5), "selection matrix diagonal [sigma_x, sigma_y], each in [0, 1]"),
        Param("f_b", "vector", (0.0, 0.0), "bias force f_b", unit="N"),
    )

    def setup(self):
        if not math.isfinite(self.p["g"]):
            raise ParameterError(f"parameter 'g' must be finite, got {self.p['g']}", "g")
        self.sigma = _vec2(self.p, "sigma", 0.0, 1.0)
        self.f_b = _vec2(self.p, "f_b")

    def input_ports(self):
        return (Port("a", 2, "m/s^2", "desired object acceleration"),)

    def output_ports(self):
        return (Port("f_d", 2, "N", "desired external force"), Port("f1d", 2, "N"), Port("f2d", 2, "N"),
                Port("F_d", 4, "N", "[f1d; f2d]"), Port("f_Id", 2, "N", "desired internal force"))

    def outputs(self, ctx):
        m = self.p["mass"]
        f_d = m * (ctx.u["a"] + ca.DM([0.0, self.p["g"]]))
        sig, fb = ca.DM(self.sigma), ca.DM(self.f_b)
        f1d = sig * f_d + fb
        f2d = (1 - sig) * f_d - fb
        return {"f_d": f_d, "f1d": f1d, "f2d": f2d, "F_d": ca.vertcat(f1d, f2d), "f_Id": (f1d - f2d) / 2}
