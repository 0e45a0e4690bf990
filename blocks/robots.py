"""The planar 2-link robot arm (seed Fig. 3.6, Table 3.1, Appendix A1) and its computed-torque servo.

Module-level helpers give the arm's kinematics and dynamics as pure functions of an
:class:`ArmParams` and the joint variables. They accept CasADi values (``SX``/``MX``/``DM``,
then they return CasADi column vectors / matrices) or plain numbers and numpy arrays (then
they return numpy arrays of shape (2,) or (2, 2)). Conventions (Fig. 3.6): q1 is link 1's
angle from the x axis, q2 link 2's angle relative to link 1, both in rad, counter-clockwise
positive; gravity acts along -y; c1 = cos q1, s12 = sin(q1 + q2) etc.

Dynamics, Eq. (3.19) / (A.1):  H(q) q'' + C(q, q') q' + G(q) + J(q)^T f = tau,
where f is the force the end-effector exerts on its environment (Eq. A.1's sign: the
object of Appendix A2 receives +f), in N, and tau the joint torques in N m.

Blocks: ``two_link_arm`` (continuous plant) and ``computed_torque`` (discrete servo,
Eq. 8.11-8.12).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..engine.block import Block, Param, Port, register
from ..engine.errors import ParameterError


# --------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ArmParams:
    """Kinematic and dynamic parameters of the 2-link arm; defaults are Table 3.1.

    ``L1``, ``L2`` link lengths [m]; ``Lc1``, ``Lc2`` distance of each link's mass centre from
    its joint [m]; ``m1``, ``m2`` masses [kg]; ``I1``, ``I2`` moments of inertia about the mass
    centres [kg m^2] (Table 3.1 prints "kg m s^2", a slip); ``g`` gravity [m/s^2].
    """

    L1: float = 1.0
    L2: float = 1.0
    Lc1: float = 0.5
    Lc2: float = 0.5
    m1: float = 20.0
    m2: float = 10.0
    I1: float = 0.8
    I2: float = 0.2
    g: float = 9.81

    def __post_init__(self):
        for name in ("L1", "L2"):
            if not getattr(self, name) > 0:
                raise ArmParamsError(name, f"link length {name} must be > 0 m, got {getattr(self, name)}")
        for name in ("Lc1", "Lc2", "m1", "m2", "I1", "I2"):
            if not getattr(self, name) >= 0:
                raise ArmParamsError(name, f"{name} must be >= 0, got {getattr(self, name)}")
        # det H(q) is smallest where cos q2 = +-1 (the same value at both), so check q2 = 0.
        H = inertia(self, np.zeros(2))
        if not (H[1, 1] > 0 and np.linalg.det(H) > 0):
            raise ArmParamsError(
                "I2", "the inertia matrix H(q) is singular for these masses, lengths and inertias")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "ArmParams":
        """Build from a mapping holding (a subset of) the field names; other keys are ignored."""
        return cls(**{k: float(values[k]) for k in cls.field_names() if k in values})


class ArmParamsError(ValueError):
    """An :class:`ArmParams` value is physically invalid; ``field`` names it."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(message)


_ARM_UNITS = {"L1": "m", "L2": "m", "Lc1": "m", "Lc2": "m", "m1": "kg", "m2": "kg",
              "I1": "kg*m^2", "I2": "kg*m^2", "g": "m/s^2"}
_ARM_DOCS = {
    "L1": "length of link 1", "L2": "length of link 2",
    "Lc1": "joint 1 to mass centre of link 1", "Lc2": "joint 2 to mass centre of link 2",
    "m1": "mass of link 1", "m2": "mass of link 2",
    "I1": "moment of inertia of link 1 about its mass centre",
    "I2": "moment of inertia of link 2 about its mass centre",
    "g": "gravitational acceleration (along -y)",
}


def _arm_param_specs(prefix_doc: str = "") -> tuple[Param, ...]:
    defaults = ArmParams()
    return tuple(
        Param(name, "float", getattr(defaults, name), doc=prefix_doc + _ARM_DOCS[name],
              unit=_ARM_UNITS[name])
        for name in ArmParams.field_names()
    )


ARM_KEYS = ("L1", "L2", "Lc1", "Lc2", "m1", "m2", "I1", "I2")


def arm_from_parameter(value: Any, name: str, g: float = ArmParams.g) -> ArmParams:
    """An arm given as one block parameter (``arm1: {m2: 15.0}``): Table 3.1 overridden by the
    keys of ``value`` (a mapping, or None for Table 3.1), with gravity ``g``. Raises
    :class:`ParameterError` naming ``name`` for anything but finite numbers under known keys,
    or an arm that is not physical (lengths, masses, an inertia matrix singular at some q2)."""
    if value is None:
        return ArmParams(g=g)
    if not isinstance(value, Mapping):
        raise ParameterError(f"parameter '{name}' expects a mapping with some of the keys {', '.join(ARM_KEYS)}",
                             name)
    unknown = sorted(set(value) - set(ARM_KEYS))
    if unknown:
        raise ParameterError(f"parameter '{name}': unknown key '{unknown[0]}' (expected {', '.join(ARM_KEYS)})",
                             name)
    for key, v in value.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ParameterError(f"parameter '{name}': '{key}' must be a finite number, got {v!r}", name)
    try:
        return ArmParams.from_mapping({**value, "g": g})
    except ArmParamsError as exc:
        raise ParameterError(f"parameter '{name}': {exc}", name) from None


def _arm_from_block_params(p: Mapping[str, Any]) -> ArmParams:
    try:
        return ArmParams.from_mapping(p)
    except ArmParamsError as exc:
        raise ParameterError(f"parameter '{exc.field}': {exc}", exc.field) from None


# --------------------------------------------------------------------------------------
# Numeric / symbolic backend
# --------------------------------------------------------------------------------------
_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def _is_casadi(*args) -> bool:
    for a in args:
        if isinstance(a, _CASADI_TYPES):
            return True
        if isinstance(a, (list, tuple)) and any(isinstance(e, _CASADI_TYPES) for e in a):
            return True
    return False


class _Casadi:
    sin, cos, sqrt, atan, atan2 = ca.sin, ca.cos, ca.sqrt, ca.atan, ca.atan2

    @staticmethod
    def vec2(v, what):
        if isinstance(v, (list, tuple)):
            v = ca.vertcat(*v)
        elif not isinstance(v, _CASADI_TYPES):
            v = ca.DM(np.asarray(v, dtype=float).reshape(-1))
        if v.numel() != 2:
            raise ValueError(f"{what} must have 2 elements, got {v.numel()}")
        return ca.reshape(v, 2, 1)

    @staticmethod
    def col(*items):
        return ca.vertcat(*items)

    @staticmethod
    def mat(rows):
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    @staticmethod
    def matvec(A, v):
        return ca.mtimes(A, v)

    @staticmethod
    def T(A):
        return A.T

    @staticmethod
    def solve(A, b):
        return ca.solve(A, b)

    @staticmethod
    def dot(a, b):
        return ca.dot(a, b)


class _Numpy:
    sin, cos, sqrt, atan, atan2 = np.sin, np.cos, np.sqrt, np.arctan, np.arctan2

    @staticmethod
    def vec2(v, what):
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.size != 2:
            raise ValueError(f"{what} must have 2 elements, got {v.size}")
        return v

    @staticmethod
    def col(*items):
        return np.array(items, dtype=float)

    @staticmethod
    def mat(rows):
        return np.array(rows, dtype=float)

    @staticmethod
    def matvec(A, v):
        return A @ v

    @staticmethod
    def T(A):
        return A.T

    @staticmethod
    def solve(A, b):
        return np.linalg.solve(A, b)

    @staticmethod
    def dot(a, b):
        return float(np.dot(a, b))


def _ops(*args):
    return _Casadi if _is_casadi(*args) else _Numpy


# --------------------------------------------------------------------------------------
# Kinematics (Appendix A1)
# --------------------------------------------------------------------------------------
def forward_kinematics(p: ArmParams, q) -> Any:
    """End-effector position [Px, Py] in m: Px = L1 c1 + L2 c12, Py = L1 s1 + L2 s12."""
    o = _ops(q)
    q = o.vec2(q, "q")
    q1, q12 = q[0], q[0] + q[1]
    return o.col(p.L1 * o.cos(q1) + p.L2 * o.cos(q12), p.L1 * o.sin(q1) + p.L2 * o.sin(q12))


def link_positions(p: ArmParams, q) -> tuple[Any, Any]:
    """Positions of the elbow (end of link 1) and the end-effector, each [x, y] in m."""
    o = _ops(q)
    q = o.vec2(q, "q")
    elbow = o.col(p.L1 * o.cos(q[0]), p.L1 * o.sin(q[0]))
    return elbow, forward_kinematics(p, q)


def jacobian(p: ArmParams, q) -> Any:
    """J = d[Px, Py]/dq = [[-(L1 s1 + L2 s12), -L2 s12], [L1 c1 + L2 c12, L2 c12]]."""
    o = _ops(q)
    q = o.vec2(q, "q")
    s1, c1 = o.sin(q[0]), o.cos(q[0])
    s12, c12 = o.sin(q[0] + q[1]), o.cos(q[0] + q[1])
    return o.mat([[-(p.L1 * s1 + p.L2 * s12), -p.L2 * s12],
                  [p.L1 * c1 + p.L2 * c12, p.L2 * c12]])


def jacobian_inverse(p: ArmParams, q) -> Any:
    """J^-1 as printed in Appendix A1 (singular where s2 = 0, arm stretched or folded)."""
    o = _ops(q)
    q = o.vec2(q, "q")
    s1, c1 = o.sin(q[0]), o.cos(q[0])
    s12, c12 = o.sin(q[0] + q[1]), o.cos(q[0] + q[1])
    det = p.L1 * p.L2 * o.sin(q[1])
    return o.mat([[p.L2 * c12 / det, p.L2 * s12 / det],
                  [-(p.L1 * c1 + p.L2 * c12) / det, -(p.L1 * s1 + p.L2 * s12) / det]])


def jacobian_dot(p: ArmParams, q, dq, form: str = "corrected") -> Any:
    """Time derivative of J along (q, q').

    ``form="corrected"`` (the derivative of J): entry (2,1) is -L1 s1 q1' - L2 s12 (q1' + q2').
    ``form="printed"`` is Appendix A1 literally, whose entry (2,1) starts with +L1 s1 q1'
    (a sign slip).
    """
    if form not in ("corrected", "printed"):
        raise ValueError(f"form must be 'corrected' or 'printed', got {form!r}")
    o = _ops(q, dq)
    q, dq = o.vec2(q, "q"), o.vec2(dq, "dq")
    s1, c1 = o.sin(q[0]), o.cos(q[0])
    s12, c12 = o.sin(q[0] + q[1]), o.cos(q[0] + q[1])
    w12 = dq[0] + dq[1]
    sign = -1.0 if form == "corrected" else 1.0
    return o.mat([[-p.L1 * c1 * dq[0] - p.L2 * c12 * w12, -p.L2 * c12 * w12],
                  [sign * p.L1 * s1 * dq[0] - p.L2 * s12 * w12, -p.L2 * s12 * w12]])


def end_effector_velocity(p: ArmParams, q, dq) -> Any:
    """v = J(q) q' in m/s."""
    o = _ops(q, dq)
    return o.matvec(jacobian(p, q), o.vec2(dq, "dq"))


def inverse_kinematics(p: ArmParams, pos, elbow: int = 1, form: str = "atan2") -> Any:
    """Joint angles reaching ``pos`` = [Px, Py] (m); ``elbow`` = +1 or -1 picks the branch.

    elbow = +1 gives q2 = +acos(D) in [0, pi] with q1 = theta - theta1, the branch Appendix A1
    prints; elbow = -1 gives q2 = -acos(D), q1 = theta + theta1. Here r^2 = Px^2 + Py^2,
    D = (r^2 - L1^2 - L2^2) / (2 L1 L2), theta = atan2(Py, Px) and
    theta1 = atan2(L2 sin|q2|, L1 + L2 cos q2), the angle at joint 1 between link 1 and the
    line to the end-effector (equal to the printed arccos where that is defined). Numeric
    arguments out of reach (|D| > 1) raise ValueError; symbolic ones give NaN.

    ``form="printed"`` takes Appendix A1's theta = arctan(Py/Px) instead, which loses the
    quadrant (wrong by pi where Px < 0) and is undefined at Px = 0 (numeric: ValueError).
    """
    if elbow not in (1, -1):
        raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    if form not in ("atan2", "printed"):
        raise ValueError(f"form must be 'atan2' or 'printed', got {form!r}")
    o = _ops(pos)
    pos = o.vec2(pos, "pos")
    px, py = pos[0], pos[1]
    if form == "printed" and o is _Numpy and px == 0:
        raise ValueError("the printed arctan(Py/Px) is undefined at Px = 0")
    D = (px * px + py * py - p.L1**2 - p.L2**2) / (2 * p.L1 * p.L2)
    if o is _Numpy and not abs(D) <= 1 + 1e-12:
        r = float(np.hypot(px, py))
        raise ValueError(
            f"position ({px:g}, {py:g}) m is out of reach: distance {r:g} m not in "
            f"[{abs(p.L1 - p.L2):g}, {p.L1 + p.L2:g}] m"
        )
    if o is _Numpy:
        D = min(1.0, max(-1.0, D))
    s2_abs = o.sqrt(1 - D * D)  # NaN when out of reach (symbolic)
    q2_abs = o.atan2(s2_abs, D)
    theta = o.atan(py / px) if form == "printed" else o.atan2(py, px)
    theta1 = o.atan2(p.L2 * s2_abs, p.L1 + p.L2 * D)
    return o.col(theta - elbow * theta1, elbow * q2_abs)


# --------------------------------------------------------------------------------------
# Dynamics (Eq. 3.19 / A.1)
# --------------------------------------------------------------------------------------
def inertia(p: ArmParams, q) -> Any:
    """Inertia matrix H(q) (Appendix A1), symmetric positive definite, kg m^2."""
    o = _ops(q)
    q = o.vec2(q, "q")
    c2 = o.cos(q[1])
    h22 = p.m2 * p.Lc2**2 + p.I2
    # Summed left to right on purpose: two_arm_object's A X = B amplifies 1-ulp changes in H.
    h12 = p.m2 * p.L1 * p.Lc2 * c2 + p.m2 * p.Lc2**2 + p.I2
    h11 = p.m1 * p.Lc1**2 + p.m2 * (p.L1**2 + p.Lc2**2 + 2 * p.L1 * p.Lc2 * c2) + p.I1 + p.I2
    return o.mat([[h11, h12], [h12, h22]])


def coriolis_matrix(p: ArmParams, q, dq, form: str = "christoffel") -> Any:
    """A matrix C(q, q') with C q' the Coriolis and centrifugal torques.

    Both forms give the same product C q'. ``form="christoffel"`` (default) is built from the
    Christoffel symbols, C = h [[-q2', -(q1' + q2')], [q1', 0]] with h = m2 L1 Lc2 s2, so that
    H' - 2C is skew-symmetric (the property passivity-based analysis needs).
    ``form="printed"`` is Appendix A1's C = h [[-2 q2', -q2'], [q1', 0]], for which H' - 2C
    is not skew-symmetric.
    """
    if form not in ("christoffel", "printed"):
        raise ValueError(f"form must be 'christoffel' or 'printed', got {form!r}")
    o = _ops(q, dq)
    q, dq = o.vec2(q, "q"), o.vec2(dq, "dq")
    h = p.m2 * p.L1 * p.Lc2 * o.sin(q[1])
    if form == "christoffel":
        return o.mat([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0 * h]])
    return o.mat([[-2 * h * dq[1], -h * dq[1]], [h * dq[0], 0 * h]])


def coriolis(p: ArmParams, q, dq) -> Any:
    """Coriolis and centrifugal torques C(q, q') q' in N m."""
    o = _ops(q, dq)
    q, dq = o.vec2(q, "q"), o.vec2(dq, "dq")
    h = p.m2 * p.L1 * p.Lc2 * o.sin(q[1])
    return o.col(-h * (2 * dq[0] * dq[1] + dq[1] * dq[1]), h * dq[0] * dq[0])


def gravity(p: ArmParams, q) -> Any:
    """Gravity torques G(q) in N m (Appendix A1)."""
    o = _ops(q)
    q = o.vec2(q, "q")
    c1, c12 = o.cos(q[0]), o.cos(q[0] + q[1])
    return o.col(p.m1 * p.Lc1 * p.g * c1 + p.m2 * p.g * (p.Lc2 * c12 + p.L1 * c1),
                 p.m2 * p.Lc2 * p.g * c12)


def forward_dynamics(p: ArmParams, q, dq, tau, f=None) -> Any:
    """Joint accelerations q'' = H^-1 (tau - C q' - G - J^T f) in rad/s^2 (Eq. A.1)."""
    o = _ops(q, dq, tau, f)
    q, dq, tau = o.vec2(q, "q"), o.vec2(dq, "dq"), o.vec2(tau, "tau")
    rhs = tau - coriolis(p, q, dq) - gravity(p, q)
    if f is not None:
        rhs = rhs - o.matvec(o.T(jacobian(p, q)), o.vec2(f, "f"))
    return o.solve(inertia(p, q), rhs)


def inverse_dynamics(p: ArmParams, q, dq, ddq, f=None) -> Any:
    """Joint torques tau = H q'' + C q' + G + J^T f in N m (Eq. A.1)."""
    o = _ops(q, dq, ddq, f)
    q, dq, ddq = o.vec2(q, "q"), o.vec2(dq, "dq"), o.vec2(ddq, "ddq")
    tau = o.matvec(inertia(p, q), ddq) + coriolis(p, q, dq) + gravity(p, q)
    if f is not None:
        tau = tau + o.matvec(o.T(jacobian(p, q)), o.vec2(f, "f"))
    return tau


def kinetic_energy(p: ArmParams, q, dq) -> Any:
    """T = q'^T H(q) q' / 2 in J."""
    o = _ops(q, dq)
    dq = o.vec2(dq, "dq")
    return 0.5 * o.dot(dq, o.matvec(inertia(p, q), dq))


def potential_energy(p: ArmParams, q) -> Any:
    """V = g (m1 Lc1 s1 + m2 (L1 s1 + Lc2 s12)) in J (zero at the base height); G = dV/dq."""
    o = _ops(q)
    q = o.vec2(q, "q")
    s1, s12 = o.sin(q[0]), o.sin(q[0] + q[1])
    return p.g * (p.m1 * p.Lc1 * s1 + p.m2 * (p.L1 * s1 + p.Lc2 * s12))


# --------------------------------------------------------------------------------------
# Blocks
# --------------------------------------------------------------------------------------
def _vec2_param(p: Mapping[str, Any], name: str) -> np.ndarray:
    v = np.asarray(p[name], dtype=float).reshape(-1)
    if v.size != 2:
        raise ParameterError(f"parameter '{name}' expects 2 numbers (one per joint), got {v.size}", name)
    return v


@register
class TwoLinkArm(Block):
    """Planar 2-link arm, Eq. (3.19) / (A.1):  H(q) q'' + C(q, q') q' + G(q) + J^T f = tau.

    Continuous state x = [q1, q2, q1', q2'] (rad, rad/s), initial ``q0``, ``dq0``.
    Inputs: ``tau`` (2, N m) joint torques; ``f`` (2, N) force the end-effector exerts on
    its environment, present only with ``external_force: true``.
    Outputs: ``q`` (2, rad), ``dq`` (2, rad/s), ``p`` (2, m) end-effector position
    (L1 c1 + L2 c12, L1 s1 + L2 s12), ``v`` (2, m/s) end-effector velocity J q'.
    No output depends on an input at the same instant. H^-1 is applied with ``ca.solve``.
    Parameters ``L1 L2 Lc1 Lc2 m1 m2 I1 I2 g`` default to Table 3.1. Continuous only.
    """

    TYPE = "two_link_arm"
    TIME_DOMAIN = "continuous"
    PARAMS = _arm_param_specs() + (
        Param("q0", "vector", (0.0, 0.0), doc="initial joint angles", unit="rad", shape=(2,)),
        Param("dq0", "vector", (0.0, 0.0), doc="initial joint rates", unit="rad/s", shape=(2,)),
        Param("external_force", "bool", False, doc="add the input f and the term J^T f"),
    )

    def setup(self):
        self.arm = _arm_from_block_params(self.p)
        self.q0 = _vec2_param(self.p, "q0")
        self.dq0 = _vec2_param(self.p, "dq0")
        self.n_cstate = 4

    def input_ports(self):
        ports = (Port("tau", 2, "N m", "joint torques"),)
        if self.p["external_force"]:
            ports += (Port("f", 2, "N", "force exerted by the end-effector on its environment"),)
        return ports

    def output_ports(self):
        return (
            Port("q", 2, "rad", "joint angles"),
            Port("dq", 2, "rad/s", "joint rates"),
            Port("p", 2, "m", "end-effector position"),
            Port("v", 2, "m/s", "end-effector velocity"),
        )

    def initial_cstate(self):
        return np.concatenate([self.q0, self.dq0])

    def state_names(self):
        return ["q1", "q2", "dq1", "dq2"]

    def outputs(self, ctx):
        q, dq = ctx.x[0:2], ctx.x[2:4]
        return {
            "q": q,
            "dq": dq,
            "p": forward_kinematics(self.arm, q),
            "v": end_effector_velocity(self.arm, q, dq),
        }

    def derivatives(self, ctx):
        q, dq = ctx.x[0:2], ctx.x[2:4]
        f = ctx.u["f"] if self.p["external_force"] else None
        ddq = forward_dynamics(self.arm, q, dq, ctx.u["tau"], f)
        return ca.vertcat(dq, ddq)


def _gain_matrix(value: np.ndarray | None, name: str) -> np.ndarray | None:
    """Scalar -> k I; 2 numbers -> diag; 2x2 -> as given."""
    if value is None:
        return None
    v = np.asarray(value, dtype=float)
    if v.size == 1:
        return float(v.reshape(-1)[0]) * np.eye(2)
    if v.size == 2 and 1 in v.shape:
        return np.diag(v.reshape(-1))
    if v.shape == (2, 2):
        return v
    raise ParameterError(
        f"parameter '{name}' expects a number, 2 numbers (one per joint) or a 2x2 matrix, "
        f"got shape {'x'.join(map(str, v.shape))}", name)


@register
class ComputedTorque(Block):
    """Computed-torque servo for the 2-link arm, Eq. (8.11)-(8.12):

        tau = H^(q) u + C^(q, q') q' + G^(q),
        u   = q_d'' - KD (q' - q_d') - Kp (q - q_d).

    Inputs (each 2): ``q`` (rad), ``dq`` (rad/s) measured; ``qd`` (rad), ``dqd`` (rad/s),
    ``ddqd`` (rad/s^2) desired. Output: ``tau`` (2, N m). No state: discrete only, the
    torque computed at each sample hit is held until the next (ZOH).

    Gains: ``kp`` and ``kd`` (a number, 2 numbers for diagonal gains, or a 2x2 matrix; 1/s^2
    and 1/s), or instead ``omega_n`` and ``zeta``, giving Kp = omega_n^2, KD = 2 zeta omega_n
    per joint (the seed's Kp = 986.96, KD = 62.83 are omega_n = 10 pi rad/s, zeta = 1).

    Model: ``L1 L2 Lc1 Lc2 m1 m2 I1 I2 g`` are the controller's own estimate of the arm
    (default Table 3.1; set them apart from the plant's for a mismatched model). H^, C^, G^
    are Appendix A1's terms evaluated with them. ``inertia_model: scaled`` replaces H^ by
    H~ = ``inertia_scale`` * H^ while C^ and G^ keep the model values. The seed (Ch. 3.5)
    says only that an inaccurate inertia matrix H~ was used and not what it was; scaling the
    whole matrix is our choice: it keeps H~ symmetric positive definite and perturbs only the
    term the text names. With an exact model the closed loop is q'' = u (Eq. 8.14); with
    the scaled one and exact C, G it is q'' = inertia_scale * u.
    """

    TYPE = "computed_torque"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("kp", "matrix", None, doc="position gain Kp: number, per-joint pair or 2x2", unit="1/s^2"),
        Param("kd", "matrix", None, doc="rate gain KD: number, per-joint pair or 2x2", unit="1/s"),
        Param("omega_n", "vector", None, doc="instead of kp/kd: natural frequency (1 or 2 numbers)",
              unit="rad/s"),
        Param("zeta", "vector", None, doc="damping ratio with omega_n (1 or 2 numbers; default 1)"),
        Param("inertia_model", "str", "exact", choices=("exact", "scaled"),
              doc="H used by the controller: the model's H, or inertia_scale times it"),
        Param("inertia_scale", "float", 1.0, doc="factor s of H~ = s H with inertia_model: scaled"),
    ) + _arm_param_specs("model: ")

    def setup(self):
        p = self.p
        self.model = _arm_from_block_params(p)
        have_k = p["kp"] is not None or p["kd"] is not None
        if have_k and (p["omega_n"] is not None or p["zeta"] is not None):
            raise ParameterError("give either kp and kd, or omega_n (and zeta), not both", "omega_n")
        if have_k:
            for name in ("kp", "kd"):
                if p[name] is None:
                    raise ParameterError(f"parameter '{name}' is missing: kp and kd go together", name)
            self.Kp = _gain_matrix(p["kp"], "kp")
            self.Kd = _gain_matrix(p["kd"], "kd")
        elif p["omega_n"] is not None:
            wn = self._per_joint("omega_n", p["omega_n"])
            zeta = self._per_joint("zeta", p["zeta"] if p["zeta"] is not None else np.ones(1))
            self.Kp = np.diag(wn**2)
            self.Kd = np.diag(2 * zeta * wn)
        else:
            raise ParameterError("missing gains: give kp and kd, or omega_n (and zeta)", "kp")
        if p["inertia_model"] == "exact" and p["inertia_scale"] != 1.0:
            raise ParameterError("parameter 'inertia_scale' applies only with inertia_model: scaled",
                                 "inertia_scale")
        if not p["inertia_scale"] > 0:
            raise ParameterError(f"parameter 'inertia_scale' must be > 0, got {p['inertia_scale']}",
                                 "inertia_scale")

    @staticmethod
    def _per_joint(name: str, value) -> np.ndarray:
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.size == 1:
            v = np.repeat(v, 2)
        if v.size != 2:
            raise ParameterError(f"parameter '{name}' expects 1 or 2 numbers, got {v.size}", name)
        if not np.all(v > 0):
            raise ParameterError(f"parameter '{name}' must be > 0, got {v.tolist()}", name)
        return v

    def input_ports(self):
        return (
            Port("q", 2, "rad", "measured joint angles"),
            Port("dq", 2, "rad/s", "measured joint rates"),
            Port("qd", 2, "rad", "desired joint angles"),
            Port("dqd", 2, "rad/s", "desired joint rates"),
            Port("ddqd", 2, "rad/s^2", "desired joint accelerations"),
        )

    def output_ports(self):
        return (Port("tau", 2, "N m", "joint torques"),)

    def model_inertia(self, q):
        """H used by the controller: H^(q), or inertia_scale * H^(q) (``inertia_model: scaled``)."""
        H = inertia(self.model, q)
        return self.p["inertia_scale"] * H if self.p["inertia_model"] == "scaled" else H

    def outputs(self, ctx):
        u_in = ctx.u
        q, dq = u_in["q"], u_in["dq"]
        u = (u_in["ddqd"] - ca.mtimes(ca.DM(self.Kd), dq - u_in["dqd"])
             - ca.mtimes(ca.DM(self.Kp), q - u_in["qd"]))
        tau = ca.mtimes(self.model_inertia(q), u) + coriolis(self.model, q, dq) + gravity(self.model, q)
        return {"tau": tau}
