"""Cylindrical robot of seed Ch. 6 (Sec. 6.3.4): joints 1 (rotation) and 3 (extension) of a
Stanford/JPL arm with the other joints at zero."""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..engine.block import Block, Param, Port, register
from ..engine.errors import ParameterError


@register
class CylindricalRobot(Block):
    """Open-loop simplified model of seed Sec. 6.3.4 (unnumbered equations there):

        phi'' = k_phi tau1,        P'' = k_P tau3 + a_P,

    with the printed k_phi = 0.7027, k_P = 0.1379, a_P = 8.7555. These are the plant alone:
    the PD servo of Sec. 6.3.4 (tau1 = 37.7 e_phi + 14.7 e_phi', tau3 = 192.2 e_P + 74.7 e_P' - 63.5)
    is a separate block; its -63.5 N offset cancels a_P / k_P = 63.49 N up to 0.0012 m/s^2.

    State (continuous, 4): [phi, P, phi', P'] (rad, m, rad/s, m/s); initial values ``phi0``,
    ``P0``, ``dphi0``, ``dP0``.
    Inputs: ``tau1`` (1, N m) joint-1 torque, ``tau3`` (1, N) joint-3 force.
    Outputs: ``phi`` (1, rad), ``P`` (1, m), ``dphi`` (1, rad/s), ``dP`` (1, m/s) and ``pos``
    (2, m), the gripper's Cartesian position in the world plane,
    pos = base + P [cos(base_angle + phi), sin(base_angle + phi)]: phi is measured
    counter-clockwise from the X axis of the robot's base frame, rotated by ``base_angle`` from
    the world X axis. No direct feedthrough. Continuous-time block.
    """

    TYPE = "cylindrical_robot"
    TIME_DOMAIN = "continuous"
    PARAMS = (
        Param("k_phi", "float", 0.7027, "phi'' per unit torque (Sec. 6.3.4: 0.7027)", unit="1/(kg m^2)"),
        Param("k_P", "float", 0.1379, "P'' per unit force (Sec. 6.3.4: 0.1379)", unit="1/kg"),
        Param("a_P", "float", 8.7555, "constant term of P'' (Sec. 6.3.4: 8.7555)", unit="m/s^2"),
        Param("phi0", "float", 0.0, "initial joint-1 angle", unit="rad"),
        Param("P0", "float", 0.0, "initial joint-3 position", unit="m"),
        Param("dphi0", "float", 0.0, "initial joint-1 rate", unit="rad/s"),
        Param("dP0", "float", 0.0, "initial joint-3 velocity", unit="m/s"),
        Param("base", "vector", (0.0, 0.0), "base position in the world plane", unit="m", shape=(2,)),
        Param("base_angle", "float", 0.0, "angle of the base frame's X axis from the world X axis",
              unit="rad"),
    )

    def setup(self):
        for spec in self.PARAMS:
            value = np.asarray(self.p[spec.name], dtype=float)
            if not np.all(np.isfinite(value)):
                raise ParameterError(f"parameter '{spec.name}' must be finite, got {self.p[spec.name]}",
                                     spec.name)
        self.n_cstate = 4

    def initial_cstate(self):
        p = self.p
        return np.array([p["phi0"], p["P0"], p["dphi0"], p["dP0"]], dtype=float)

    def state_names(self):
        return ["phi", "P", "dphi", "dP"]

    def input_ports(self):
        return (Port("tau1", 1, "N m", "joint-1 torque"), Port("tau3", 1, "N", "joint-3 force"))

    def output_ports(self):
        return (Port("phi", 1, "rad"), Port("P", 1, "m"), Port("dphi", 1, "rad/s"), Port("dP", 1, "m/s"),
                Port("pos", 2, "m", "gripper position in the world plane"))

    def derivatives(self, ctx):
        x, p = ctx.x, self.p
        return ca.vertcat(x[2], x[3], p["k_phi"] * ctx.u["tau1"], p["k_P"] * ctx.u["tau3"] + p["a_P"])

    def outputs(self, ctx):
        x = ctx.x
        ang = x[0] + self.p["base_angle"]
        base = np.asarray(self.p["base"], dtype=float)
        pos = ca.vertcat(base[0] + x[1] * ca.cos(ang), base[1] + x[1] * ca.sin(ang))
        return {"phi": x[0], "P": x[1], "dphi": x[2], "dP": x[3], "pos": pos}
