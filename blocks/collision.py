"""Collision avoidance of two robots in a shared planar workspace (seed Ch. 6).

Conventions (both robot pairs): robot 1's base is at the world origin, robot 2's at (d12, 0),
and every angle is measured counter-clockwise from the world X axis (``base_angle`` = 0 for
both robots). This is the seed's phi01 = 0, phi02 = pi: robot 2's angle phi2 is a world angle,
and pi - phi2 is its *elevation* seen from base 2 towards base 1 (positive above the line of
the bases). Joint vectors: cylindrical robot [phi, P] (rad, m); revolute robot [q1, q2] (rad).

Pieces:

* the fictitious permanent colliding robot: Eq. 6.1-6.2 (cylindrical), 6.5-6.7 (revolute);
* the angular and length margins, Eq. 6.3 and 6.9;
* the detection rules R3-1..R3-4 (``cylindrical_collision_rules``) and R4-1..R4-6, R4-7/R4-8
  (``revolute_collision_rules``), each with ``rules: printed | corrected``;
* the master/slave coordinator (``master_slave_coordinator``) that slows the slave down by
  time-scaling its whole planned trajectory (``time_scaled_plan``) and switches the roles
  when the slave cannot be delayed any further;
* a perfect (model-based) predictor of a PD-servoed robot (``closed_loop_predictor``);
* the geometric collision distance of the two robots, links as thick segments
  (``collision_distance``), with its running minimum and count of samples in collision.

Where the printed rules are wrong (see the ``rules`` parameter of the rule blocks):

1. Eq. 6.3/6.9 with R3-1/R3-2, R4-7/R4-8 detect the angular margin on two disjoint pieces
   and leave a blind band (-phi_s < dphi < 0 for phi_c >= 0, 0 <= dphi <= phi_s mirrored):
   the corrected test is one interval around the colliding robot's angular range,
   min(0, -phi_c) - phi_s <= dphi <= max(0, -phi_c) + phi_s;
2. Eq. 6.5 prints the denominator d12 - cos phi10 for d12 - P10 cos phi10 (and 6.6 d12 - cos q11
   for d12 - L11 cos q11); arctan must be atan2, and the arcsin of phi20 (and of phi10) loses
   the side of the base the tip is on, so the corrected reading takes both from atan2 of the
   tip coordinates and compares robot 2's angles as elevations;
3. the refined length test of Eq. 6.4 (R3-3/R3-4) is derived for phi_c >= 0 only and is not a
   safe refinement; it is kept as ``length_test: refined``, the default is the conservative test;
   Items 1-3 are one switch each in the rule blocks -- ``angular_test`` (1), ``denominator``
   and ``angle_function`` (2), ``length_test`` (3); see :class:`Errata` -- with ``rules``
   giving the default of all of them, so a claim that fails under the printed reading can be
   traced to the one erratum that makes it fail (flip that switch alone).
4. P_c measures from robot 2's base to robot 1's end only, so it is no collision criterion:
   the collision metric is geometric (``collision_distance``);
5. a changed reference moves a 2-step prediction only slightly through the ~5 rad/s servos, so
   a search over the reference ends on its bound; "the slave slows down" is implemented as
   time-scaling of the slave's planned trajectory, with the rate set to 0 while a collision is
   predicted (detect and hold).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..engine.block import MAX_ITERATIONS, MAX_NETWORK, MAX_UNROLL, Block, Context, Param, Port, register
from ..engine.errors import ParameterError
from .kbc import CONVERGED, INACTIVE, search_iteration_bound, tree_search
from .robots import ArmParams, ArmParamsError, forward_dynamics

PI = math.pi
_TINY = 1e-12


# --------------------------------------------------------------------------------------
# Geometry and rule functions (CasADi SX or DM in, same out)
# --------------------------------------------------------------------------------------
def wrap_angle(a):
    """a mapped to (-pi, pi]."""
    return ca.atan2(ca.sin(a), ca.cos(a))


def _atan(num, den, atan2: bool):
    return ca.atan2(num, den) if atan2 else ca.atan(num / den)


ERRATA = ("angle_function", "angular_test", "denominator")


@dataclass(frozen=True)
class Errata:
    """Which of the seed's printed readings a rule evaluation uses, one switch per erratum
    (True: as printed, False: corrected):

    * ``angle_function``: arctan in Eq. 6.2/6.5/6.6 and arcsin for phi10/phi20 (and robot 2's
      angles used raw) -- corrected: atan2 of the coordinates, elevations wrapped to (-pi, pi];
    * ``angular_test``: the two-piece margin test of R3-1/R3-2, R4-1..R4-8 (Eq. 6.3/6.9 with
      the sign conditions), which leaves a blind band -- corrected: one angular interval;
    * ``denominator``: Eq. 6.5/6.6's d12 - cos phi10 and d12 - cos q11 -- corrected:
      d12 - P10 cos phi10 and d12 - L11 cos q11 (revolute robots only; Eq. 6.2 is printed right).

    The refined length test of Eq. 6.4 (R3-3/R3-4) is the rule blocks' ``length_test``.
    """

    angle_function: bool = False
    angular_test: bool = False
    denominator: bool = False

    @classmethod
    def of(cls, reading) -> "Errata":
        """An :class:`Errata` from ``"printed"`` (every erratum as printed), ``"corrected"``
        (none) or an :class:`Errata` itself."""
        if isinstance(reading, Errata):
            return reading
        if reading not in ("printed", "corrected"):
            raise ValueError(f"reading must be 'printed', 'corrected' or an Errata, got {reading!r}")
        flag = reading == "printed"
        return cls(flag, flag, flag)

    @classmethod
    def from_params(cls, p) -> "Errata":
        """From a rule block's parameters: each switch, or ``rules`` where a switch is not given."""
        default = p["rules"] == "printed"
        return cls(*((default if p.get(k) is None else p[k] == "printed") for k in ERRATA))


def colliding_robot_cylindrical(P1, phi1, d12, reading: str = "corrected"):
    """Eq. 6.1-6.2 with phi01 = 0: (P_c, phi_c) of the fictitious robot at base 2 reaching
    robot 1's end. P_c = sqrt(d12^2 + P1^2 - 2 d12 P1 cos phi1);
    phi_c = arctan(P1 sin phi1 / (d12 - P1 cos phi1)), atan2 in the corrected reading."""
    Pc = ca.sqrt(ca.fmax(d12 ** 2 + P1 ** 2 - 2 * d12 * P1 * ca.cos(phi1), 0))
    phic = _atan(P1 * ca.sin(phi1), d12 - P1 * ca.cos(phi1), not Errata.of(reading).angle_function)
    return Pc, phic


def angular_margin(dphi, phi_s):
    """Eq. 6.3 / 6.9: dphi - phi_s if dphi >= 0, dphi + phi_s otherwise."""
    return ca.if_else(dphi >= 0, dphi - phi_s, dphi + phi_s)


def angular_band(dphi, phic, phi_s):
    """Corrected angular test: the colliding robot spans the elevations between 0 (robot 1's
    base) and phi_c, i.e. dphi = elev2 - phi_c in [-phi_c, 0] (phi_c >= 0) or [0, -phi_c];
    widened by phi_s on both sides."""
    lo = ca.fmin(0, -phic) - phi_s
    hi = ca.fmax(0, -phic) + phi_s
    return ca.logic_and(dphi >= lo, dphi <= hi)


def refined_length_D(phi1, P1, phic, dphi_s, d12, P_s):
    """Eq. 6.4: D = d12 |sin phi1 / sin(phi1 + beta)| - P_s with beta = |phi_c| - |dphi_s|,
    or d12 - P1 - P_s where sin(phi1 + beta) = 0."""
    beta = ca.fabs(phic) - ca.fabs(dphi_s)
    s = ca.sin(phi1 + beta)
    return ca.if_else(ca.fabs(s) > _TINY, d12 * ca.fabs(ca.sin(phi1) / s) - P_s, d12 - P1 - P_s)


def cylindrical_rules(y1, y2, d12, P_s, phi_s, reading="corrected", length_test="conservative"):
    """Collision test of two cylindrical robots, robot 1 the master (rules R3-1..R3-4).

    ``y1`` = [phi1, P1], ``y2`` = [phi2, P2] are the d-step predictions (world angles);
    ``reading``: ``"printed"``, ``"corrected"`` or an :class:`Errata` (one switch per erratum).
    Returns a dict: ``detect`` (0/1), ``rule`` (number n of the rule R3-n that fired, 0: none),
    ``Pc``, ``phic``, ``dphi``, ``dphi_s``, ``D``.
    """
    err = Errata.of(reading)
    phi1, P1, phi2, P2 = y1[0], y1[1], y2[0], y2[1]
    Pc, phic = colliding_robot_cylindrical(P1, phi1, d12, err)
    elev2 = PI - phi2 if err.angle_function else wrap_angle(PI - phi2)
    dphi = elev2 - phic
    dphi_s = angular_margin(dphi, phi_s)
    D = refined_length_D(phi1, P1, phic, dphi_s, d12, P_s)
    if length_test == "refined":
        length = P2 >= D                       # R3-3 / R3-4
        first = 3
    else:
        length = P2 >= Pc - P_s                # R3-1 / R3-2
        first = 1
    pos = phic >= 0
    if err.angular_test:
        small = ca.fabs(dphi_s) <= ca.fabs(phic)
        ang_pos = ca.logic_and(dphi_s <= 0, small)
        ang_neg = ca.logic_and(dphi_s > 0, small)
        ang = ca.if_else(pos, ang_pos, ang_neg)
    else:
        ang = angular_band(dphi, phic, phi_s)
    detect = ca.logic_and(ang, length)
    rule = ca.if_else(detect, ca.if_else(pos, first, first + 1), 0)
    return dict(detect=detect, rule=rule, Pc=Pc, phic=phic, dphi=dphi, dphi_s=dphi_s, D=D)


def mirror_cylindrical(y1, y2):
    """Swap the roles: robot 2 seen as robot 1 in the mirrored frame (x -> d12 - x)."""
    return ca.vertcat(PI - y2[0], y2[1]), ca.vertcat(PI - y1[0], y1[1])


def mirror_revolute(q1, q2):
    """Swap the roles of two revolute robots (mirror x -> d12 - x flips relative angles)."""
    return ca.vertcat(PI - q2[0], -q2[1]), ca.vertcat(PI - q1[0], -q1[1])


def colliding_robots_revolute(q1, d12, L11, L12, reading="corrected"):
    """Eq. 6.5-6.7: the fictitious robots reaching robot 1's tip (P_c0, phi_c0) and elbow
    (P_c1, phi_c1) from base 2; P_c = min(P_c0, P_c1). Also returns P10, phi10. ``reading``:
    a string or an :class:`Errata` (its ``angle_function`` and ``denominator`` switches)."""
    err = Errata.of(reading)
    q11, q12 = q1[0], q1[1]
    P10 = ca.sqrt(ca.fmax(L11 ** 2 + L12 ** 2 + 2 * L11 * L12 * ca.cos(q12), 0))
    ytip = L11 * ca.sin(q11) + L12 * ca.sin(q11 + q12)
    xtip = L11 * ca.cos(q11) + L12 * ca.cos(q11 + q12)
    if err.angle_function:
        phi10 = ca.asin(ca.fmin(ca.fmax(ytip / ca.fmax(P10, _TINY), -1), 1))
    else:
        phi10 = ca.atan2(ytip, xtip)
    den0 = d12 - ca.cos(phi10) if err.denominator else d12 - P10 * ca.cos(phi10)
    den1 = d12 - ca.cos(q11) if err.denominator else d12 - L11 * ca.cos(q11)
    phic0 = _atan(P10 * ca.sin(phi10), den0, not err.angle_function)
    phic1 = _atan(L11 * ca.sin(q11), den1, not err.angle_function)
    Pc0 = ca.sqrt(ca.fmax(P10 ** 2 + d12 ** 2 - 2 * P10 * d12 * ca.cos(phi10), 0))
    Pc1 = ca.sqrt(ca.fmax(L11 ** 2 + d12 ** 2 - 2 * L11 * d12 * ca.cos(q11), 0))
    return dict(P10=P10, phi10=phi10, Pc0=Pc0, phic0=phic0, Pc1=Pc1, phic1=phic1, Pc=ca.fmin(Pc0, Pc1))


def robot2_revolute(q2, L21, L22, reading="corrected"):
    """Robot 2's predicted reach P2 = max(P20, L21) (Eq. 6.8) and its two angles phi20 (tip)
    and phi21 = q21 (link 1). Printed: phi20 = arcsin(y_tip / P20), q21 as it is; corrected:
    both as world angles on the branch pi - (-pi, pi], so that pi - angle is the elevation."""
    q21, q22 = q2[0], q2[1]
    P20 = ca.sqrt(ca.fmax(L21 ** 2 + L22 ** 2 + 2 * L21 * L22 * ca.cos(q22), 0))
    ytip = L21 * ca.sin(q21) + L22 * ca.sin(q21 + q22)
    xtip = L21 * ca.cos(q21) + L22 * ca.cos(q21 + q22)
    if Errata.of(reading).angle_function:
        phi20 = ca.asin(ca.fmin(ca.fmax(ytip / ca.fmax(P20, _TINY), -1), 1))
        phi21 = q21
    else:
        phi20 = PI - ca.atan2(ytip, -xtip)
        phi21 = PI - wrap_angle(PI - q21)
    return dict(P20=P20, P2=ca.fmax(P20, L21), phi20=phi20, phi21=phi21)


def revolute_rules(q1, q2, d12, L11, L12, L21, L22, P_s, phi_s, reading="corrected",
                   rule_set="simplified"):
    """Collision test of two revolute robots, robot 1 the master (R4-1..R4-6 or R4-7/R4-8).

    ``q1``, ``q2``: d-step joint predictions; ``reading``: ``"printed"``, ``"corrected"`` or an
    :class:`Errata` (one switch per erratum). ``rule_set``: ``general`` (R4-1..R4-6, the three
    cases by the signs of phi_c0, phi_c1, each with its own first and second test) or
    ``simplified`` (R4-7/R4-8). Returns a dict with ``detect`` (0/1), ``rule`` (n of the rule
    R4-n that fired, 0: none), ``Pc``, ``phic``, ``phi2``, ``dphi_s``, ``dP_s``.
    """
    err = Errata.of(reading)
    c = colliding_robots_revolute(q1, d12, L11, L12, err)
    r = robot2_revolute(q2, L21, L22, err)
    phic0, phic1, Pc = c["phic0"], c["phic1"], c["Pc"]
    dP_s = Pc - (r["P2"] + P_s)                               # Eq. 6.9
    length = dP_s <= 0
    hi2 = ca.fmax(r["phi20"], r["phi21"])
    lo2 = ca.fmin(r["phi20"], r["phi21"])

    def margins(phi2, phic):
        dphi = (PI - phi2) - phic
        return dphi, angular_margin(dphi, phi_s)

    if rule_set == "simplified":
        phic = ca.fmax(phic0, phic1)
        phi2 = hi2
        dphi, dphi_s = margins(phi2, phic)
        pos = phic >= 0
        if err.angular_test:
            small = ca.fabs(dphi_s) <= ca.fabs(phic)
            ang = ca.if_else(pos, ca.logic_and(dphi_s <= 0, small), ca.logic_and(dphi_s >= 0, small))
        else:
            ang = angular_band(dphi, phic, phi_s)
        detect = ca.logic_and(ang, length)
        rule = ca.if_else(detect, ca.if_else(pos, 7, 8), 0)
        return dict(detect=detect, rule=rule, Pc=Pc, phic=phic, phi2=phi2, dphi_s=dphi_s, dP_s=dP_s)

    case1 = ca.logic_and(phic0 >= 0, phic1 >= 0)
    case2 = ca.logic_and(phic0 < 0, phic1 < 0)
    # Each case: phi_c, the first robot-2 angle tested and the other one (R4-2/4/6), the width
    # of the printed angular test (|phi_c|, or |2 phi_c| in case 3) and its sign condition.
    pc1, pc2 = ca.fmax(phic0, phic1), ca.fmin(phic0, phic1)
    pc3 = ca.fmax(ca.fabs(phic0), ca.fabs(phic1))
    if err.angular_test:
        def pair(first, other, pc, width, sign):
            _, s = margins(first, pc)
            _, s2 = margins(other, pc)
            side = s <= 0 if sign < 0 else s >= 0
            one = ca.logic_and(ca.logic_and(side, ca.fabs(s) <= width), length)
            two = ca.logic_and(ca.logic_and(side, ca.fabs(s) > width), ca.logic_and(ca.fabs(s2) <= width, length))
            return one, two, s
    else:
        # Corrected: robot 2 spans the elevations between its link 1 and its tip, the colliding
        # robot those between robot 1's base (0), elbow (phi_c1) and tip (phi_c0), widened by phi_s.
        a = ca.fmin(0, ca.fmin(phic0, phic1)) - phi_s
        b = ca.fmax(0, ca.fmax(phic0, phic1)) + phi_s

        def pair(first, other, pc, width, sign):
            e1, e2 = PI - first, PI - other
            _, s = margins(first, pc)
            inside1 = ca.logic_and(e1 >= a, e1 <= b)
            inside2 = ca.logic_and(e2 >= a, e2 <= b)
            straddle = ca.logic_and(ca.fmin(e1, e2) < a, ca.fmax(e1, e2) > b)
            one = ca.logic_and(inside1, length)
            two = ca.logic_and(ca.logic_and(ca.logic_not(inside1), ca.logic_or(inside2, straddle)), length)
            return one, two, s

    r41, r42, s1 = pair(hi2, lo2, pc1, ca.fabs(pc1), -1)
    r43, r44, s2 = pair(lo2, hi2, pc2, ca.fabs(pc2), +1)
    r45, r46, s3 = pair(hi2, lo2, pc3, ca.fabs(2 * pc3), -1)
    rule = ca.if_else(case1, ca.if_else(r41, 1, ca.if_else(r42, 2, 0)),
                      ca.if_else(case2, ca.if_else(r43, 3, ca.if_else(r44, 4, 0)),
                                 ca.if_else(r45, 5, ca.if_else(r46, 6, 0))))
    phic = ca.if_else(case1, pc1, ca.if_else(case2, pc2, pc3))
    phi2 = ca.if_else(case2, lo2, hi2)
    dphi_s = ca.if_else(case1, s1, ca.if_else(case2, s2, s3))
    return dict(detect=rule > 0, rule=rule, Pc=Pc, phic=phic, phi2=phi2, dphi_s=dphi_s, dP_s=dP_s)


def point_segment_distance(p, a, b):
    """Distance from point p to the segment [a, b] (2-vectors); a == b is a point."""
    ab = b - a
    L2 = ca.dot(ab, ab)
    t = ca.fmin(ca.fmax(ca.dot(p - a, ab) / ca.fmax(L2, _TINY), 0), 1)
    d = p - a - t * ab
    return ca.sqrt(ca.dot(d, d))


def _cross(u, v):
    return u[0] * v[1] - u[1] * v[0]


def segment_distance(p1, p2, q1, q2):
    """Minimum distance between the segments [p1, p2] and [q1, q2] in the plane (0 if they cross)."""
    d = ca.fmin(ca.fmin(point_segment_distance(p1, q1, q2), point_segment_distance(p2, q1, q2)),
                ca.fmin(point_segment_distance(q1, p1, p2), point_segment_distance(q2, p1, p2)))
    o1 = _cross(p2 - p1, q1 - p1)
    o2 = _cross(p2 - p1, q2 - p1)
    o3 = _cross(q2 - q1, p1 - q1)
    o4 = _cross(q2 - q1, p2 - q1)
    crossing = ca.logic_and(o1 * o2 < 0, o3 * o4 < 0)
    return ca.if_else(crossing, 0, d)


def robot_segments(kind, q, base, L1=1.0, L2=1.0):
    """The links of a robot as segments (list of (start, end) 2-vectors) in world coordinates.
    Cylindrical: one segment from the base to the gripper, q = [phi, P]. Revolute: base ->
    elbow -> tip, q = [q1, q2]."""
    b = ca.DM(np.asarray(base, dtype=float).reshape(2, 1))
    if kind == "cylindrical":
        tip = b + q[1] * ca.vertcat(ca.cos(q[0]), ca.sin(q[0]))
        return [(b, tip)]
    elbow = b + L1 * ca.vertcat(ca.cos(q[0]), ca.sin(q[0]))
    tip = elbow + L2 * ca.vertcat(ca.cos(q[0] + q[1]), ca.sin(q[0] + q[1]))
    return [(b, elbow), (elbow, tip)]


def robots_distance(kind, q1, q2, base1, base2, lengths=(1.0, 1.0, 1.0, 1.0)):
    """Minimum distance between the links' centre lines of the two robots."""
    s1 = robot_segments(kind, q1, base1, lengths[0], lengths[1])
    s2 = robot_segments(kind, q2, base2, lengths[2], lengths[3])
    d = None
    for a in s1:
        for b in s2:
            e = segment_distance(a[0], a[1], b[0], b[1])
            d = e if d is None else ca.fmin(d, e)
    return d


# --------------------------------------------------------------------------------------
# Parameter helpers
# --------------------------------------------------------------------------------------
def _positive(p, name, allow_zero=False):
    v = p[name]
    ok = np.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        raise ParameterError(f"parameter '{name}' must be a finite number {'>= 0' if allow_zero else '> 0'}, "
                             f"got {v}", name)
    return float(v)


def _vec(p, name, n):
    v = np.asarray(p[name], dtype=float).reshape(-1)
    if v.size == 1:
        v = np.full(n, float(v[0]))
    if v.size != n or not np.all(np.isfinite(v)):
        raise ParameterError(f"parameter '{name}' expects 1 or {n} finite numbers, got {p[name]!r}", name)
    return v


_RULES = Param("rules", "str", "corrected", doc="printed: the seed's rules as printed; corrected: see module doc "
               "(the default of each erratum switch below)", choices=("printed", "corrected"))
_ANGLE_FN = Param("angle_function", "str", None, choices=("printed", "corrected"),
                  doc="erratum switch: arctan/arcsin and raw angles as printed, or atan2 and wrapped elevations "
                      "(default: as 'rules')")
_ANGULAR_TEST = Param("angular_test", "str", None, choices=("printed", "corrected"),
                      doc="erratum switch: the printed two-piece angular margin test (blind band), or one "
                          "interval (default: as 'rules')")
_DENOMINATOR = Param("denominator", "str", None, choices=("printed", "corrected"),
                     doc="erratum switch: Eq. 6.5/6.6 denominators d12 - cos phi10, d12 - cos q11 as printed, or "
                         "d12 - P10 cos phi10, d12 - L11 cos q11 (default: as 'rules')")
_PS = Param("P_s", "float", doc="length safety margin P_s >= 0", unit="m", minimum=0.0)
_PHIS = Param("phi_s", "float", doc="angular safety margin phi_s >= 0", unit="rad", minimum=0.0)
_D12 = Param("d12", "float", doc="distance of the two bases (robot 2 at (d12, 0))", unit="m")


# --------------------------------------------------------------------------------------
# Blocks
# --------------------------------------------------------------------------------------
@register
class CylindricalCollisionRules(Block):
    """Collision detection for two cylindrical robots (seed Sec. 6.3.1-6.3.2).

    Fictitious permanent colliding robot (Eq. 6.1-6.2), angular margin (Eq. 6.3),
    rules R3-1/R3-2 (``length_test: conservative``: P2^ >= P_c - P_s) or R3-3/R3-4
    (``refined``: P2^ >= D of Eq. 6.4). ``rules: printed`` evaluates them as printed
    (arctan, raw angles, the two-piece margin test with its blind band); ``corrected`` uses
    atan2, wrapped elevations and one angular interval around the colliding robot. Each erratum
    is also its own switch (``angle_function``, ``angular_test``, ``length_test``; see
    :class:`Errata`), defaulting to ``rules``, so one may be flipped alone.

    Ports: in ``y1`` (2: [phi1^, P1^] of robot 1 at k+d, rad and m), ``y2`` (2: robot 2's);
    out ``detect`` (2: collision predicted [robot 1 master, robot 2 master], 0/1), ``rule``
    (1: n of the rule R3-n that fired with robot 1 master, 0 none), ``Pc`` (m), ``phic`` (rad),
    ``dphi`` (rad), ``dphi_s`` (rad), ``D`` (m), all for robot 1 master. Memoryless, direct
    feedthrough; any sample time.
    """

    TYPE = "cylindrical_collision_rules"
    PARAMS = (_D12, _PS, _PHIS, _RULES, _ANGLE_FN, _ANGULAR_TEST,
              Param("length_test", "str", "conservative", doc="erratum switch: conservative (R3-1/2) or the "
                    "refined D of Eq. 6.4 (R3-3/4, unsafe for phi_c < 0)", choices=("conservative", "refined")))

    def setup(self):
        _positive(self.p, "d12")

    def input_ports(self):
        return (Port("y1", 2, "", "robot 1 prediction [phi, P]"), Port("y2", 2, "", "robot 2 prediction [phi, P]"))

    def output_ports(self):
        return (Port("detect", 2), Port("rule", 1), Port("Pc", 1, "m"), Port("phic", 1, "rad"),
                Port("dphi", 1, "rad"), Port("dphi_s", 1, "rad"), Port("D", 1, "m"))

    def _test(self, y1, y2):
        p = self.p
        return cylindrical_rules(y1, y2, p["d12"], p["P_s"], p["phi_s"], Errata.from_params(p), p["length_test"])

    def outputs(self, ctx):
        y1, y2 = ctx.u["y1"], ctx.u["y2"]
        r = self._test(y1, y2)
        m = self._test(*mirror_cylindrical(y1, y2))
        return {"detect": ca.vertcat(r["detect"], m["detect"]), "rule": r["rule"], "Pc": r["Pc"],
                "phic": r["phic"], "dphi": r["dphi"], "dphi_s": r["dphi_s"], "D": r["D"]}


@register
class RevoluteCollisionRules(Block):
    """Collision detection for two revolute 2-link robots (seed Sec. 6.4.1-6.4.2, 6.4.4).

    Fictitious colliding robots (Eq. 6.5-6.7), robot 2's reach (Eq. 6.8), margins (Eq. 6.9);
    ``rule_set: general`` applies R4-1..R4-6 (cases 1-3 by the signs of phi_c0, phi_c1),
    ``simplified`` R4-7/R4-8 with phi_c = max(phi_c0, phi_c1), phi2^ = max(phi20^, q21^).
    ``rules: printed`` is Eq. 6.5 as printed (d12 - cos phi10, arctan, arcsin angles compared
    with q21); ``corrected``: d12 - P10 cos phi10, atan2, elevations, one angular interval (the
    general set's first and second tests then ask whether robot 2's elevations overlap the
    colliding robot's). Each erratum is also its own switch (``angle_function``,
    ``angular_test``, ``denominator``; see :class:`Errata`), defaulting to ``rules``.

    Ports: in ``q1`` (2: robot 1's predicted joints at k+d, rad), ``q2`` (2: robot 2's);
    out ``detect`` (2: [robot 1 master, robot 2 master], 0/1), ``rule`` (1: n of R4-n, 0 none),
    ``Pc`` (m), ``phic`` (rad), ``phi2`` (rad), ``dphi_s`` (rad), ``dP_s`` (m), for robot 1
    master. Memoryless, direct feedthrough; any sample time.
    """

    TYPE = "revolute_collision_rules"
    PARAMS = (_D12, _PS, _PHIS, _RULES, _ANGLE_FN, _ANGULAR_TEST, _DENOMINATOR,
              Param("rule_set", "str", "simplified", doc="general (R4-1..R4-6) or simplified (R4-7/R4-8)",
                    choices=("general", "simplified")),
              Param("L11", "float", 1.0, doc="robot 1 link 1 length", unit="m"),
              Param("L12", "float", 1.0, doc="robot 1 link 2 length", unit="m"),
              Param("L21", "float", 1.0, doc="robot 2 link 1 length", unit="m"),
              Param("L22", "float", 1.0, doc="robot 2 link 2 length", unit="m"))

    def setup(self):
        for name in ("d12", "L11", "L12", "L21", "L22"):
            _positive(self.p, name)

    def input_ports(self):
        return (Port("q1", 2, "rad"), Port("q2", 2, "rad"))

    def output_ports(self):
        return (Port("detect", 2), Port("rule", 1), Port("Pc", 1, "m"), Port("phic", 1, "rad"),
                Port("phi2", 1, "rad"), Port("dphi_s", 1, "rad"), Port("dP_s", 1, "m"))

    def _test(self, q1, q2, swapped=False):
        p = self.p
        L11, L12, L21, L22 = p["L11"], p["L12"], p["L21"], p["L22"]
        if swapped:
            L11, L12, L21, L22 = L21, L22, L11, L12
        return revolute_rules(q1, q2, p["d12"], L11, L12, L21, L22, p["P_s"], p["phi_s"],
                              Errata.from_params(p), p["rule_set"])

    def outputs(self, ctx):
        q1, q2 = ctx.u["q1"], ctx.u["q2"]
        r = self._test(q1, q2)
        m = self._test(*mirror_revolute(q1, q2), swapped=True)
        return {"detect": ca.vertcat(r["detect"], m["detect"]), "rule": r["rule"], "Pc": r["Pc"],
                "phic": r["phic"], "phi2": r["phi2"], "dphi_s": r["dphi_s"], "dP_s": r["dP_s"]}


@register
class TimeScaledPlan(Block):
    """A planned trajectory evaluated at a scaled plan time s (seed Sec. 6.4.3: the slave
    "slows down").

    Plan: y(s) = initial + sum_i delta_i p((s - t0_i)/(t1_i - t0_i)) e_{channel_i} over the rows
    [channel, delta, t0, t1] of ``moves`` (0-based channel; p the smooth unit move of
    ``profile``, cycloidal p = u - sin(2 pi u)/(2 pi) or quintic, clipped to [0, 1]; zero
    velocity and acceleration at both ends of every move).
    Time scaling: s(0) = 0, s(k+1) = s(k) + r(k) Ts with the rate r = clip(``rate``, 0, 1).
    Outputs at k: ``y`` (n) = y(s(k)); ``dy`` = y'(s) r; ``ddy`` = y''(s) r^2 (the reference
    rates of the scaled plan, r held over the sample); ``preview`` (n * horizon):
    [y(s + Ts); ..; y(s + horizon Ts)] -- the plan if it went on at full speed; ``s`` (s);
    ``delay`` (s) = t - s, how far the plan has been held back. Discrete; Ts = sample time.
    """

    TYPE = "time_scaled_plan"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("initial", "vector", doc="y at s = 0 (one value per channel)"),
        Param("moves", "matrix", None, doc="rows [channel, delta, t0, t1] (t in plan time, s)"),
        Param("profile", "str", "cycloidal", choices=("cycloidal", "quintic")),
        Param("horizon", "int", 3, doc="number of previewed samples", minimum=1, maximum=MAX_NETWORK),
        Param("unit", "str", "", doc="unit of the planned signal, for logs and plots"),
    )

    def setup(self):
        self.y0 = np.asarray(self.p["initial"], dtype=float).reshape(-1)
        self.n = self.y0.size
        if self.n == 0 or not np.all(np.isfinite(self.y0)):
            raise ParameterError("parameter 'initial' expects one finite number per channel", "initial")
        moves = self.p["moves"]
        if moves is None:
            moves = np.zeros((0, 4))
        if moves.size and moves.shape[1] != 4:
            raise ParameterError(f"parameter 'moves' expects rows [channel, delta, t0, t1], got rows of "
                                 f"{moves.shape[1]} numbers", "moves")
        rows = []
        for i, (ch, delta, t0, t1) in enumerate(moves.reshape(-1, 4)):
            if not (float(ch).is_integer() and 0 <= ch < self.n):
                raise ParameterError(f"parameter 'moves': row {i} has channel {ch}, expected an integer in "
                                     f"0..{self.n - 1}", "moves")
            if not (np.isfinite([delta, t0, t1]).all() and t1 > t0):
                raise ParameterError(f"parameter 'moves': row {i} needs finite numbers and t1 > t0, got "
                                     f"t0 = {t0}, t1 = {t1}", "moves")
            rows.append((int(ch), float(delta), float(t0), float(t1)))
        self.moves = rows
        self.H = self.p["horizon"]
        self.n_dstate = 1

    def input_ports(self):
        return (Port("rate", 1, "", "plan-time rate in [0, 1]"),)

    def output_ports(self):
        u = self.p["unit"]
        return (Port("y", self.n, u), Port("dy", self.n, f"{u}/s" if u else "1/s"),
                Port("ddy", self.n, f"{u}/s^2" if u else "1/s^2"), Port("preview", self.n * self.H, u),
                Port("s", 1, "s"), Port("delay", 1, "s"))

    def plan(self, s):
        """y(s), y'(s), y''(s) as columns (CasADi)."""
        y = [float(v) for v in self.y0]
        dy = [0.0] * self.n
        ddy = [0.0] * self.n
        w = 2 * PI
        for ch, delta, t0, t1 in self.moves:
            T = t1 - t0
            u = ca.fmin(ca.fmax((s - t0) / T, 0), 1)
            inside = ca.logic_and(s > t0, s < t1)
            if self.p["profile"] == "cycloidal":
                p, dp, ddp = u - ca.sin(w * u) / w, 1 - ca.cos(w * u), w * ca.sin(w * u)
            else:
                p, dp, ddp = u ** 3 * (10 - 15 * u + 6 * u ** 2), 30 * u ** 2 * (1 - u) ** 2, \
                    60 * u * (1 - 3 * u + 2 * u ** 2)
            y[ch] = y[ch] + delta * p
            dy[ch] = dy[ch] + ca.if_else(inside, delta * dp / T, 0)
            ddy[ch] = ddy[ch] + ca.if_else(inside, delta * ddp / T ** 2, 0)
        return ca.vertcat(*y), ca.vertcat(*dy), ca.vertcat(*ddy)

    def _rate(self, ctx):
        return ca.fmin(ca.fmax(ctx.u["rate"], 0), 1)

    def outputs(self, ctx):
        s = ctx.z[0]
        r = self._rate(ctx)
        y, dy, ddy = self.plan(s)
        prev = [self.plan(s + j * ctx.dt)[0] for j in range(1, self.H + 1)]
        return {"y": y, "dy": dy * r, "ddy": ddy * r ** 2, "preview": ca.vertcat(*prev),
                "s": s, "delay": ctx.t - s}

    def update(self, ctx):
        return ctx.z[0] + self._rate(ctx) * ctx.dt


@register
class MasterSlaveCoordinator(Block):
    """Master/slave coordination by slowing the slave down (seed Sec. 6.2, 6.3.3, 6.4.3).

    The master (state ``master`` in {1, 2}) follows its plan at full speed; the slave's plan
    rate is 0 while a collision is predicted with the current roles (input ``detect``
    [robot 1 master, robot 2 master]) and otherwise returns towards 1 at ``resume_slope``
    (1/s; with the default, at once). Role switch (Sec. 6.2: "IF the trajectory of the slave
    robot cannot be changed ... THEN switch the designation of master and slave robots"): the
    slave cannot be delayed further once its delay reaches ``max_delay``; then, if the master's
    own delay is below ``max_delay``, the roles switch at the first sample where neither
    assignment predicts a collision (``detect`` = [0, 0]) -- switching inside an encounter
    would leave the new slave held in the new master's way.
    ``enabled: false`` gives both robots rate 1 (no coordinator).

    Ports: in ``detect`` (2, 0/1), ``delay`` (2, s: each plan's t - s); out ``rate`` (2: plan
    rates of robots 1 and 2), ``master`` (1: 1 or 2), ``hold`` (1: 1 while the slave is held).
    State: [master, rate1, rate2]. Discrete; Ts = sample time.
    """

    TYPE = "master_slave_coordinator"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("enabled", "bool", True, doc="false: never hold a slave (the uncoordinated case)"),
        Param("master", "int", 1, doc="initial master robot", choices=(1, 2)),
        Param("resume_slope", "float", math.inf, doc="rate recovery slope", unit="1/s", minimum=0.0),
        Param("max_delay", "float", math.inf, doc="largest delay a slave may take", unit="s", minimum=0.0),
    )

    def setup(self):
        self.n_dstate = 3

    def initial_dstate(self):
        return np.array([float(self.p["master"]), 1.0, 1.0])

    def state_names(self):
        return ["master", "rate1", "rate2"]

    def input_ports(self):
        return (Port("detect", 2), Port("delay", 2, "s"))

    def output_ports(self):
        return (Port("rate", 2), Port("master", 1), Port("hold", 1))

    def _compute(self, ctx):
        z, dt = ctx.z, ctx.dt
        master = z[0]
        one_master = master < 1.5
        det = ca.if_else(one_master, ctx.u["detect"][0], ctx.u["detect"][1]) > 0.5
        slope = self.p["resume_slope"]
        up1 = 1 if math.isinf(slope) else ca.fmin(1, z[1] + slope * dt)
        up2 = 1 if math.isinf(slope) else ca.fmin(1, z[2] + slope * dt)
        r1 = ca.if_else(ca.logic_and(det, ca.logic_not(one_master)), 0, up1)
        r2 = ca.if_else(ca.logic_and(det, one_master), 0, up2)
        if not self.p["enabled"]:
            r1, r2, det = ca.DM(1.0), ca.DM(1.0), ca.DM(0.0)
        return master, one_master, det, r1, r2

    def outputs(self, ctx):
        master, _, det, r1, r2 = self._compute(ctx)
        return {"rate": ca.vertcat(r1, r2), "master": master, "hold": ca.if_else(det, 1, 0)}

    def update(self, ctx):
        master, one_master, det, r1, r2 = self._compute(ctx)
        delay = ctx.u["delay"]
        d_slave = ca.if_else(one_master, delay[1], delay[0])
        d_master = ca.if_else(one_master, delay[0], delay[1])
        tol = 1e-9 * max(1.0, ctx.dt)
        limit = self.p["max_delay"]
        clear = ca.logic_and(ctx.u["detect"][0] < 0.5, ctx.u["detect"][1] < 0.5)
        switch = ca.logic_and(ca.logic_and(d_slave >= limit - tol, d_master < limit - tol), clear)
        if not self.p["enabled"]:
            switch = ca.DM(0)
        return ca.vertcat(ca.if_else(switch, 3 - master, master), r1, r2)


@register
class ClosedLoopPredictor(Block):
    """Perfect (model-based) d-step predictor of a robot under the discrete PD servo.

    Replicates the loop exactly (without its noise): servo u(j) = kp e(j) + kd (e(j) - e(j-1))/Ts
    + ``bias``, e = r - y (the ``pid`` block with ``kd`` and no filter, plus a constant), held over
    each sample; plant ``robot``: ``cylindrical`` (phi'' = k_phi u1, P'' = k_P u2 + a_P, seed
    Sec. 6.3.4) or ``revolute`` (2-link arm, Eq. 3.19 with Table 3.1 defaults, ``g`` as given);
    RK4 with ``substeps`` steps per sample (use the engine's count for round-off agreement).
    The references from k on are r(k) (input ``r``) and the first horizon - 1 samples of
    ``preview`` (r(k+1), r(k+2), ...).

    Ports: in ``x`` (4: [q; q'] measured at k), ``r`` (2), ``preview`` (2 * horizon);
    out ``y_hat`` (2 * horizon: [q^(k+1|k); ..; q^(k+horizon|k)], the layout of
    ``nn_predictor``). State: [r(k-1); q(k-1)] for the servo's difference. Discrete.
    """

    TYPE = "closed_loop_predictor"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("robot", "str", doc="plant model", choices=("cylindrical", "revolute")),
        Param("kp", "vector", doc="proportional gains (1 or 2 numbers)"),
        Param("kd", "vector", doc="derivative gains in s (1 or 2 numbers)"),
        Param("bias", "vector", 0.0, doc="constant added to the servo output (1 or 2 numbers)"),
        Param("horizon", "int", 3, doc="prediction horizon d in samples", minimum=1, maximum=MAX_NETWORK),
        Param("substeps", "int", 1, doc="RK4 steps per sample", minimum=1, maximum=MAX_UNROLL),
        Param("k_phi", "float", 0.7027, doc="cylindrical: phi'' per unit torque"),
        Param("k_P", "float", 0.1379, doc="cylindrical: P'' per unit force"),
        Param("a_P", "float", 8.7555, doc="cylindrical: constant term of P''", unit="m/s^2"),
    ) + tuple(Param(n, "float", getattr(ArmParams(), n), doc=f"revolute: {n} (Table 3.1)")
              for n in ArmParams.field_names())

    def setup(self):
        p = self.p
        self.kp, self.kd, self.bias = _vec(p, "kp", 2), _vec(p, "kd", 2), _vec(p, "bias", 2)
        if p["robot"] == "revolute":
            try:
                self.arm = ArmParams.from_mapping(p)
            except ArmParamsError as exc:
                raise ParameterError(f"parameter '{exc.field}': {exc}", exc.field) from None
        self.H = p["horizon"]
        self.n_dstate = 4

    def input_ports(self):
        return (Port("x", 4), Port("r", 2), Port("preview", 2 * self.H))

    def output_ports(self):
        return (Port("y_hat", 2 * self.H),)

    def _f(self, x, u):
        p = self.p
        if p["robot"] == "cylindrical":
            return ca.vertcat(x[2], x[3], p["k_phi"] * u[0], p["k_P"] * u[1] + p["a_P"])
        return ca.vertcat(x[2:4], forward_dynamics(self.arm, x[0:2], x[2:4], u))

    def outputs(self, ctx):
        Ts, n = ctx.dt, self.p["substeps"]
        h = Ts / n
        x = ctx.u["x"]
        refs = [ctx.u["r"]] + [ctx.u["preview"][2 * j:2 * j + 2] for j in range(self.H - 1)]
        e_prev = ctx.z[0:2] - ctx.z[2:4]
        kp, kd, bias = ca.DM(self.kp), ca.DM(self.kd), ca.DM(self.bias)
        out = []
        for j in range(self.H):
            e = refs[j] - x[0:2]
            u = kp * e + kd * (e - e_prev) / Ts + bias
            for _ in range(n):
                k1 = self._f(x, u)
                k2 = self._f(x + h / 2 * k1, u)
                k3 = self._f(x + h / 2 * k2, u)
                k4 = self._f(x + h * k3, u)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            e_prev = e
            out.append(x[0:2])
        return {"y_hat": ca.vertcat(*out)}

    def update(self, ctx):
        return ca.vertcat(ctx.u["r"], ctx.u["x"][0:2])


@register
class CollisionDistance(Block):
    """Geometric collision metric: the links as thick segments (capsules).

    distance(k) = min over link pairs of the distance between their centre lines minus
    ``radius1 + radius2`` (the links' half-thicknesses); <= 0 is a collision. ``robots``:
    ``cylindrical`` (one link from the base to the gripper, q = [phi, P]) or ``revolute``
    (base -> elbow -> tip, q = [q1, q2], link lengths L11, L12, L21, L22). Angles are world
    angles; bases ``base1``, ``base2``.

    Ports: in ``q1``, ``q2`` (2 each, the robots' actual joints); out ``distance`` (m),
    ``min_distance`` (m, the minimum up to and including k), ``collisions`` (samples with
    distance <= 0 up to and including k), ``in_collision`` (0/1). Metrics: ``final`` of
    ``min_distance`` / ``collisions`` over a run. State: [running min, count]. Discrete.
    """

    TYPE = "collision_distance"
    TIME_DOMAIN = "discrete"
    PARAMS = (
        Param("robots", "str", doc="kind of both robots", choices=("cylindrical", "revolute")),
        Param("base1", "vector", (0.0, 0.0), doc="robot 1's base", unit="m", shape=(2,)),
        Param("base2", "vector", doc="robot 2's base, (d12, 0) in the seed's arrangement", unit="m", shape=(2,)),
        Param("radius1", "float", 0.0, doc="half-thickness of robot 1's links", unit="m", minimum=0.0),
        Param("radius2", "float", 0.0, doc="half-thickness of robot 2's links", unit="m", minimum=0.0),
        Param("L11", "float", 1.0, doc="robot 1 link 1 length", unit="m"),
        Param("L12", "float", 1.0, doc="robot 1 link 2 length", unit="m"),
        Param("L21", "float", 1.0, doc="robot 2 link 1 length", unit="m"),
        Param("L22", "float", 1.0, doc="robot 2 link 2 length", unit="m"),
    )

    def setup(self):
        for name in ("L11", "L12", "L21", "L22"):
            _positive(self.p, name)
        self.n_dstate = 2

    def initial_dstate(self):
        return np.array([1e9, 0.0])

    def input_ports(self):
        return (Port("q1", 2), Port("q2", 2))

    def output_ports(self):
        return (Port("distance", 1, "m"), Port("min_distance", 1, "m"), Port("collisions", 1),
                Port("in_collision", 1))

    def _compute(self, ctx):
        p = self.p
        d = robots_distance(p["robots"], ctx.u["q1"], ctx.u["q2"], p["base1"], p["base2"],
                            (p["L11"], p["L12"], p["L21"], p["L22"])) - (p["radius1"] + p["radius2"])
        hit = ca.if_else(d <= 0, 1, 0)
        return d, ca.fmin(ctx.z[0], d), ctx.z[1] + hit, hit

    def outputs(self, ctx):
        d, m, c, hit = self._compute(ctx)
        return {"distance": d, "min_distance": m, "collisions": c, "in_collision": hit}

    def update(self, ctx):
        _, m, c, _ = self._compute(ctx)
        return ca.vertcat(m, c)


def cylindrical_servo_rollout(x, refs, e_prev, kp, kd, bias, Ts, substeps, k_phi, k_P, a_P):
    """The PD-servoed cylindrical robot of Sec. 6.3.4 rolled forward over len(refs) samples
    (the ``closed_loop_predictor`` equations): u(j) = kp e(j) + kd (e(j) - e(j-1))/Ts + bias,
    e = r(j) - q(j), held over the sample; RK4 with ``substeps`` steps. ``x`` = [phi, P,
    phi', P'] at k; returns the list of q(k+1), .., q(k+len(refs)) (2-vectors). One sample is
    one CasADi function (:func:`_servo_sample`), called once per reference."""
    sample = _servo_sample(tuple(np.asarray(kp, float).ravel()), tuple(np.asarray(kd, float).ravel()),
                           tuple(np.asarray(bias, float).ravel()), float(Ts), int(substeps), float(k_phi),
                           float(k_P), float(a_P))
    out = []
    for r in refs:
        x, e_prev = sample(x, r, e_prev)
        out.append(x[0:2])
    return out


@functools.lru_cache(maxsize=64)
def _servo_sample(kp, kd, bias, Ts, substeps, k_phi, k_P, a_P) -> ca.Function:
    """(x, r, e_prev) -> (x at the next sample, e = r - q): one sample of
    :func:`cylindrical_servo_rollout`, built once per parameter set."""
    h = Ts / substeps
    kp, kd, bias = ca.DM(kp), ca.DM(kd), ca.DM(bias)
    x0, r, e_prev = ca.SX.sym("x", 4), ca.SX.sym("r", 2), ca.SX.sym("e_prev", 2)

    def f(x, u):
        return ca.vertcat(x[2], x[3], k_phi * u[0], k_P * u[1] + a_P)

    x = x0
    e = r - x[0:2]
    u = kp * e + kd * (e - e_prev) / Ts + bias
    for _ in range(substeps):
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("cylindrical_servo_sample", [x0, r, e_prev], [x, e])


@register
class CylindricalPositionKBC(Block):
    """The KBC of seed Sec. 6.3.3 for two cylindrical robots: robot 2's *position reference*
    modified by the decision-tree search so that robot 1 (master) keeps its plan and robot 2
    retracts out of its way (Sec. 6.3.4: "only the position reference input of robot 2 is
    modified").

    At every sample k (steps 1-7 of Sec. 6.3.3): the d-step predictions of robot 1 (input
    ``y1``) and of robot 2 for its planned reference (root, c = 0) go through the rules R3-1/R3-2
    (or R3-3/R3-4 with ``length_test: refined``; ``rules`` and the erratum switches as in
    ``cylindrical_collision_rules``). No collision predicted: c = 0. Otherwise the correction c
    of robot 2's position reference, P_2r = P_2d + c, is searched in [a0, 0] (the reference is
    modified in one direction, Sec. 6.4.3) by :func:`coordsim.blocks.kbc.tree_search` (root
    c0 = 0, weighting ``K``, tolerance ``epsilon``, resolution ``delta``, at most
    ``max_iter`` iterations) on the predicted error e = P2^(k+d|k; c) - (L - ``clearance``),
    with L the rules' length threshold (P_c - P_s, or D of Eq. 6.4) for the root: the
    smallest retraction whose predicted position leaves the length test. The phi prediction
    does not depend on c (the joints are decoupled), so the angular test is that of the root.
    P_2r is kept >= ``P_min``.
    Candidates are predicted with robot 2's closed-loop model (the ``closed_loop_predictor``
    equations, servo ``kp``, ``kd``, ``bias``, plant ``k_phi``, ``k_P``, ``a_P``), the
    correction held over the d samples (r(k) + c, r(k+1) + c, ..: the retraction is kept while
    a collision is predicted); the seed queries its NN predictor instead.
    ``enabled: false`` passes the plan through (c = 0).

    Ports: in ``y1`` (2: robot 1's [phi, P] at k+d), ``r`` (2: robot 2's planned [phi, P] at
    k), ``preview`` (2 d: its plan at k+1..k+d), ``x`` (4: robot 2's [phi, P, phi', P'] at k);
    out ``r_mod`` (2: the reference fed to robot 2), ``c`` (1, m), ``detect0`` (1: collision
    predicted for the plan), ``detect`` (1: for the chosen c), ``y2_hat`` (2: robot 2's
    prediction at k+d for the chosen c), ``iterations`` (1), ``status`` (1, codes of
    ``kbc``). State: [r_mod(k-1); q(k-1)] (the servo's difference). Discrete; Ts = sample time.
    """

    TYPE = "cylindrical_position_kbc"
    TIME_DOMAIN = "discrete"
    PARAMS = (_D12, _PS, _PHIS, _RULES, _ANGLE_FN, _ANGULAR_TEST,
              Param("length_test", "str", "conservative", doc="conservative (R3-1/2) or the refined D of Eq. 6.4 "
                    "(R3-3/4)", choices=("conservative", "refined")),
              Param("enabled", "bool", True, doc="false: pass robot 2's plan through (no coordinator)"),
              Param("horizon", "int", 2, doc="d: the prediction step the rules read (the seed: 2)", minimum=1, maximum=MAX_UNROLL),
              Param("a0", "float", -1.0, doc="largest retraction of the position reference (c >= a0 < 0)", unit="m"),
              Param("K", "float", 0.5, doc="weighting factor of the split, 0 < K < 1"),
              Param("epsilon", "float", 0.002, doc="tolerance on the predicted length error", unit="m"),
              Param("delta", "float", 0.001, doc="resolution of c", unit="m"),
              Param("max_iter", "int", 30, doc="iterations allowed per sample", minimum=1, maximum=MAX_ITERATIONS),
              Param("clearance", "float", 0.0, doc="target: P2^ this far inside the length threshold", unit="m",
                    minimum=0.0),
              Param("P_min", "float", 0.0, doc="smallest position reference", unit="m"),
              Param("kp", "vector", (37.7, 192.2), doc="robot 2's servo proportional gains [phi, P]"),
              Param("kd", "vector", (14.7, 74.7), doc="robot 2's servo derivative gains [phi, P]", unit="s"),
              Param("bias", "vector", (0.0, -63.5), doc="constant added to the servo output [phi, P]"),
              Param("substeps", "int", 2, doc="RK4 steps per sample of the model", minimum=1, maximum=MAX_UNROLL),
              Param("k_phi", "float", 0.7027, doc="phi'' per unit torque"),
              Param("k_P", "float", 0.1379, doc="P'' per unit force"),
              Param("a_P", "float", 8.7555, doc="constant term of P''", unit="m/s^2"))

    def setup(self):
        p = self.p
        _positive(p, "d12")
        if not p["a0"] < 0:
            raise ParameterError(f"parameter 'a0' must be < 0 (the reference is retracted), got {p['a0']}", "a0")
        if not 0.0 < p["K"] < 1.0:
            raise ParameterError(f"parameter 'K' must satisfy 0 < K < 1, got {p['K']}", "K")
        _positive(p, "epsilon")
        _positive(p, "delta")
        self.kp, self.kd, self.bias = _vec(p, "kp", 2), _vec(p, "kd", 2), _vec(p, "bias", 2)
        self.H = p["horizon"]
        self.iteration_bound = search_iteration_bound(p["a0"], 0.0, 0.0, p["K"], p["delta"])
        self.n_unroll = min(p["max_iter"], self.iteration_bound)
        self.n_dstate = 4

    def state_names(self):
        return ["r_phi_prev", "r_P_prev", "phi_prev", "P_prev"]

    def input_ports(self):
        return (Port("y1", 2, "", "robot 1 prediction [phi, P] at k+d"), Port("r", 2, "", "robot 2's plan at k"),
                Port("preview", 2 * self.H, "", "robot 2's plan at k+1..k+d"), Port("x", 4, "", "robot 2's state"))

    def output_ports(self):
        return (Port("r_mod", 2), Port("c", 1, "m"), Port("detect0", 1), Port("detect", 1), Port("y2_hat", 2),
                Port("iterations", 1), Port("status", 1))

    def _rules(self, y1, y2):
        p = self.p
        return cylindrical_rules(y1, y2, p["d12"], p["P_s"], p["phi_s"], Errata.from_params(p), p["length_test"])

    def _compute(self, ctx):
        p, u = self.p, ctx.u
        r, x, y1 = u["r"], u["x"], u["y1"]
        plan = [r] + [u["preview"][2 * j:2 * j + 2] for j in range(self.H - 1)]
        e_prev = ctx.z[0:2] - ctx.z[2:4]

        def predict_q(c):
            shift = ca.vertcat(0, c)
            return cylindrical_servo_rollout(x, [rj + shift for rj in plan], e_prev, self.kp, self.kd, self.bias,
                                             ctx.dt, p["substeps"], p["k_phi"], p["k_P"], p["a_P"])[-1]

        y0 = predict_q(ca.DM(0.0))
        root = self._rules(y1, y0)
        detect0 = root["detect"]
        threshold = root["D"] if p["length_test"] == "refined" else root["Pc"] - p["P_s"]
        target = threshold - p["clearance"]
        s = tree_search(lambda c, i: predict_q(c)[1], target, a0=p["a0"], b0=0.0, c0=0.0, K=p["K"],
                        epsilon=p["epsilon"], delta=p["delta"], n_unroll=self.n_unroll, max_iter=p["max_iter"])
        active = ca.logic_and(detect0, 1 if p["enabled"] else 0)
        c = ca.if_else(active, s["c"], 0)
        c = ca.fmax(c, ca.fmin(0, p["P_min"] - r[1]))
        y2 = predict_q(c)
        detect = self._rules(y1, y2)["detect"]
        iters = ca.if_else(active, s["iterations"], 0)
        status = ca.if_else(active, s["status"], ca.if_else(p["enabled"], CONVERGED, INACTIVE))
        return r + ca.vertcat(0, c), c, detect0, detect, y2, iters, status

    def _computed(self, ctx) -> list:
        """:meth:`_compute` through one CasADi function of (z, inputs), built on first use per
        sample time: outputs and update call it instead of writing the search twice."""
        fns = self.__dict__.setdefault("_compute_fns", {})
        if ctx.dt not in fns:
            z = ca.SX.sym("z", self.n_dstate)
            u = {p.name: ca.SX.sym(p.name, p.size) for p in self.input_ports()}
            sym = Context(ca.SX.sym("t"), ca.SX.sym("k"), ca.SX(0, 1), z, u, ca.SX(0, 1), ctx.dt)
            fns[ctx.dt] = ca.Function(f"{self.name}_search", [z, *u.values()], list(self._compute(sym)))
        return fns[ctx.dt](ctx.z, *[ctx.u[p.name] for p in self.input_ports()])

    def outputs(self, ctx):
        r_mod, c, detect0, detect, y2, iters, status = self._computed(ctx)
        return {"r_mod": r_mod, "c": c, "detect0": ca.if_else(detect0, 1, 0), "detect": ca.if_else(detect, 1, 0),
                "y2_hat": y2, "iterations": iters, "status": status}

    def update(self, ctx):
        r_mod = self._computed(ctx)[0]
        return ca.vertcat(r_mod, ctx.u["x"][0:2])
