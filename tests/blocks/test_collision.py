"""Tests of the collision-avoidance blocks of seed Ch. 6 (blocks/collision.py).

Geometry against hand computations; the printed rules' blind band and the unsafe refined test
shown on chosen configurations; block numerics; and the two Ch. 6 diagrams run as a system
(CasADi VM path to keep compilation short): without the coordinator the plans collide, the
corrected rules avoid the collision, the printed rules as they behave.
"""
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import coordsim.blocks  # noqa: F401
from coordsim.blocks import collision as col
from coordsim.engine.block import REGISTRY, Context
from coordsim.engine.errors import ParameterError
from coordsim.engine.simulate import simulate

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
PI = math.pi


def f(x):
    return float(np.asarray(ca.DM(x)).ravel()[0])


def dm(*v):
    return ca.DM(list(v))


def ctx(block, u, z=None, t=0.0, dt=0.01):
    zz = ca.DM(block.initial_dstate() if z is None else z)
    return Context(t, 0, ca.DM.zeros(0, 1), zz, {k: ca.DM(v) for k, v in u.items()}, ca.DM.zeros(0, 1), dt)


# ------------------------------------------------------------------------------ geometry
def test_cylindrical_colliding_robot_by_hand():
    # Robot 1's end at 0.9 m, 30 deg; base 2 at (1.2, 0): the vector from base 2 to the end is
    # (0.9 cos30 - 1.2, 0.9 sin30) = (-0.42058, 0.45); its length and elevation seen from base 2.
    Pc, phic = col.colliding_robot_cylindrical(0.9, math.radians(30), 1.2)
    x, y = 0.9 * math.cos(math.radians(30)) - 1.2, 0.45
    assert f(Pc) == pytest.approx(math.hypot(x, y), abs=1e-12)
    assert f(phic) == pytest.approx(math.atan2(y, -x), abs=1e-12)
    assert f(phic) == pytest.approx(0.81918, abs=1e-5)


def test_printed_arctan_flips_when_the_end_is_beyond_base_2():
    # End at (1.5, 0.3): beyond base 2 (x > d12). Elevation seen from base 2 is pi - atan(0.3/0.3).
    P1, phi1 = math.hypot(1.5, 0.3), math.atan2(0.3, 1.5)
    _, printed = col.colliding_robot_cylindrical(P1, phi1, 1.2, "printed")
    _, corrected = col.colliding_robot_cylindrical(P1, phi1, 1.2, "corrected")
    assert f(corrected) == pytest.approx(PI - PI / 4, abs=1e-12)
    assert f(printed) == pytest.approx(-PI / 4, abs=1e-12)


def test_angular_margin_eq_6_3():
    assert f(col.angular_margin(0.4, 0.25)) == pytest.approx(0.15)
    assert f(col.angular_margin(0.0, 0.25)) == pytest.approx(-0.25)
    assert f(col.angular_margin(-0.1, 0.25)) == pytest.approx(0.15)
    assert f(col.angular_margin(-0.4, 0.25)) == pytest.approx(-0.15)


def test_revolute_colliding_robots_and_the_eq_6_5_slip():
    # Robot 1 at q = (0, 90 deg): elbow (1, 0), tip (1, 1); base 2 at (2, 0).
    c = col.colliding_robots_revolute(dm(0.0, PI / 2), 2.0, 1.0, 1.0, "corrected")
    assert f(c["P10"]) == pytest.approx(math.sqrt(2))
    assert f(c["phi10"]) == pytest.approx(PI / 4)
    assert f(c["Pc0"]) == pytest.approx(math.sqrt(2))       # |(1, 1) - (2, 0)|
    assert f(c["phic0"]) == pytest.approx(PI / 4)           # atan2(1, 2 - 1)
    assert f(c["Pc1"]) == pytest.approx(1.0)                # |(1, 0) - (2, 0)|
    assert f(c["phic1"]) == pytest.approx(0.0, abs=1e-12)
    assert f(c["Pc"]) == pytest.approx(1.0)                 # Eq. 6.7
    p = col.colliding_robots_revolute(dm(0.0, PI / 2), 2.0, 1.0, 1.0, "printed")
    # Printed Eq. 6.5: atan(P10 sin phi10 / (d12 - cos phi10)) = atan(1 / (2 - 0.7071)).
    assert f(p["phic0"]) == pytest.approx(math.atan(1 / (2 - math.sqrt(0.5))), abs=1e-12)
    assert abs(f(p["phic0"]) - PI / 4) > 0.1


def test_robot2_angles_printed_versus_corrected():
    # Robot 2 at q = (180 deg, -90 deg): elbow (1, 0), tip (1, 1); tip vector from base 2 (-1, 1).
    r = col.robot2_revolute(dm(PI, -PI / 2), 1.0, 1.0, "corrected")
    assert f(r["P2"]) == pytest.approx(math.sqrt(2))        # Eq. 6.8: max(P20, L21)
    assert f(r["phi20"]) == pytest.approx(3 * PI / 4)       # world angle of the tip vector
    assert f(r["phi21"]) == pytest.approx(PI)
    p = col.robot2_revolute(dm(PI, -PI / 2), 1.0, 1.0, "printed")
    assert f(p["phi20"]) == pytest.approx(PI / 4)           # arcsin(1 / sqrt 2): an elevation, not an angle


@pytest.mark.parametrize("p1, p2, q1, q2, expected", [
    ((0, 0), (1, 0), (0, 1), (1, 1), 1.0),                  # parallel, 1 apart
    ((0, 0), (2, 2), (0, 2), (2, 0), 0.0),                  # crossing
    ((0, 0), (2, 0), (1, 0.5), (1, 3), 0.5),                # T: endpoint above the middle
    ((0, 0), (1, 0), (3, 0), (4, 0), 2.0),                  # collinear, apart
    ((0, 0), (1, 0), (4, 4), (4, 4), 5.0),                  # degenerate segment (a point)
    ((0, 0), (1, 1), (2, 0), (3, -1), math.sqrt(2)),        # closest: end (1, 1) to start (2, 0)
])
def test_segment_distance_by_hand(p1, p2, q1, q2, expected):
    d = col.segment_distance(dm(*p1), dm(*p2), dm(*q1), dm(*q2))
    assert f(d) == pytest.approx(expected, abs=1e-12)


def test_robot_distances_by_hand():
    up = dm(PI / 2, 0.0)
    assert f(col.robots_distance("revolute", up, up, (0, 0), (2, 0))) == pytest.approx(2.0)
    # Table 6.1 middle point: both arms on (1, 0)-(1, 1).
    assert f(col.robots_distance("revolute", dm(0.0, PI / 2), dm(PI, -PI / 2), (0, 0), (2, 0))) == 0.0
    # Cylindrical: robot 1 along +x to 0.5 m, robot 2 pointing up at x = 1.2 (0.7 apart).
    assert f(col.robots_distance("cylindrical", dm(0.0, 0.5), dm(PI / 2, 0.9), (0, 0), (1.2, 0))) == \
        pytest.approx(0.7)


# ------------------------------------------------------------------------------ rules
def _robot2_at(dphi, phic, P2=2.0):
    """Robot 2's prediction [phi2, P2] with dphi = (pi - phi2) - phi_c."""
    return dm(PI - (phic + dphi), P2)


def _detect(y1, y2, reading, phi_s=0.25, length_test="conservative"):
    return f(col.cylindrical_rules(y1, y2, 1.2, 0.2, phi_s, reading, length_test)["detect"])


@pytest.mark.parametrize("phi1", [math.radians(40), math.radians(-40)])
def test_printed_rules_have_a_blind_band_the_corrected_do_not(phi1):
    phi_s = 0.25
    y1 = dm(phi1, 0.9)
    phic = f(col.colliding_robot_cylindrical(0.9, phi1, 1.2)[1])
    for dphi in np.linspace(-abs(phic) - 0.5, abs(phic) + 0.5, 161) + 1.234e-4:  # off the boundaries
        y2 = _robot2_at(dphi, phic)
        # Hand sets: printed R3-1 (phi_c >= 0) detects [max(0, phi_s - phi_c), phi_s] and
        # [-phi_c - phi_s, -phi_s]; R3-2 (phi_c < 0) detects (phi_s, phi_s + |phi_c|] and
        # (-phi_s, min(0, |phi_c| - phi_s)]; the corrected band is
        # [min(0, -phi_c) - phi_s, max(0, -phi_c) + phi_s].
        if phic >= 0:
            printed = (max(0, phi_s - phic) <= dphi <= phi_s) or (-phic - phi_s <= dphi <= -phi_s)
            blind = -phi_s < dphi < 0
        else:
            printed = (phi_s < dphi <= phi_s - phic) or (-phi_s < dphi <= min(0, -phic - phi_s))
            blind = 0 <= dphi <= phi_s
        corrected = min(0, -phic) - phi_s <= dphi <= max(0, -phic) + phi_s
        assert _detect(y1, y2, "printed") == float(printed), dphi
        assert _detect(y1, y2, "corrected") == float(corrected), dphi
        if blind:
            assert corrected and not printed
            # ...and robot 2 really is in robot 1's way there (its elevation lies between the
            # base line and robot 1's end): the geometric distance is 0.
            if abs(dphi + phic) < abs(phic) and abs(dphi) < abs(phic):
                assert f(col.robots_distance("cylindrical", y1, y2, (0, 0), (1.2, 0))) == 0.0


def test_refined_test_of_eq_6_4_misses_a_crossing_for_phi_c_negative():
    # Robot 1 below the base line; robot 2's link crosses it (geometric distance 0).
    y1, y2 = dm(-0.95, 0.6), dm(PI + 0.5, 1.0)
    r = col.cylindrical_rules(y1, y2, 1.2, 0.2, 0.25, "corrected", "refined")
    assert f(r["phic"]) < 0
    assert f(col.robots_distance("cylindrical", y1, y2, (0, 0), (1.2, 0))) == 0.0
    assert _detect(y1, y2, "corrected", length_test="conservative") == 1.0
    assert f(r["detect"]) == 0.0 and f(r["D"]) > 1.0       # D of Eq. 6.4 exceeds P2 = 1.0


def test_refined_D_by_hand():
    # Eq. 6.4: beta = |phi_c| - |dphi_s|; D = d12 |sin phi1 / sin(phi1 + beta)| - P_s.
    phi1, phic, dphi_s = 0.5, 0.7, -0.2
    D = col.refined_length_D(phi1, 0.9, phic, dphi_s, 1.2, 0.2)
    assert f(D) == pytest.approx(1.2 * abs(math.sin(0.5) / math.sin(0.5 + 0.5)) - 0.2)
    D0 = col.refined_length_D(PI / 2, 0.9, PI / 2, 0.0, 1.2, 0.2)        # sin(phi1 + beta) = 0
    assert f(D0) == pytest.approx(1.2 - 0.9 - 0.2)


def test_revolute_simplified_rules_blind_band():
    # Robot 1 at the Table 6.1 middle point; robot 2 straight, its link at elevation e.
    q1 = dm(0.0, PI / 2)
    phi_s = 0.2
    c = col.colliding_robots_revolute(q1, 2.0, 1.0, 1.0, "corrected")
    phic = max(f(c["phic0"]), f(c["phic1"]))
    for dphi in (-phic - 0.1, -0.15, -0.05, 0.05, 0.15, 0.3):
        e = phic + dphi
        q2 = dm(PI - e, 0.0)
        corr = f(col.revolute_rules(q1, q2, 2.0, 1, 1, 1, 1, 0.05, phi_s, "corrected")["detect"])
        assert corr == float(-phic - phi_s <= dphi <= phi_s)
    # Blind band of the printed R4-7, seen with the corrected geometry: -phi_s < dphi < 0.
    dphi = -0.1
    q2 = dm(PI - (phic + dphi), 0.0)
    r = col.revolute_rules(q1, q2, 2.0, 1, 1, 1, 1, 0.05, phi_s, "corrected")
    assert f(r["detect"]) == 1.0
    s = f(col.angular_margin(dphi, phi_s))
    assert s > 0          # R4-7 needs dphi_s <= 0: not detected as printed


def test_revolute_general_rules_robot_2_folded_into_the_way():
    # Robot 1 at the middle point ((0, 0)-(1, 0)-(1, 1)); robot 2's link 1 high (elevation 1.2
    # from base 2), its link 2 folded down across robot 1's link 2 (they cross at x = 1).
    q1, q2 = dm(0.0, PI / 2), dm(PI - 1.2, 1.54)
    assert f(col.robots_distance("revolute", q1, q2, (0, 0), (2, 0))) == 0.0
    args = (2.0, 1, 1, 1, 1, 0.05, 0.2)
    assert f(col.revolute_rules(q1, q2, *args, "corrected", "general")["detect"]) == 1.0
    assert f(col.revolute_rules(q1, q2, *args, "corrected", "simplified")["detect"]) == 1.0
    # each rule set names its own rule: R4-1 (case 1, first test) against R4-7
    assert f(col.revolute_rules(q1, q2, *args, "corrected", "general")["rule"]) == 1.0
    assert f(col.revolute_rules(q1, q2, *args, "corrected", "simplified")["rule"]) == 7.0
    # Printed: phi20 = arcsin(y/P20) ~ 0.43 is compared with q21 = 1.94 as if both were angles,
    # max() picks q21, i.e. the link at elevation 1.2 above the colliding robot: missed.
    assert f(col.revolute_rules(q1, q2, *args, "printed", "general")["detect"]) == 0.0
    assert f(col.revolute_rules(q1, q2, *args, "printed", "simplified")["detect"]) == 0.0


# ------------------------------------------------------------------------------ one switch per erratum
def test_the_eq_6_5_denominator_alone_changes_the_detection():
    # Robot 1 at the Table 6.1 middle point: tip (1, 1), P10 = sqrt 2, phi10 = pi/4; from base 2
    # at (2, 0) the tip is at elevation atan2(1, 2 - 1) = pi/4. Printed: atan(1 / (2 - cos pi/4)).
    q1, phi_s = dm(0.0, PI / 2), 0.2
    for errata, phic in ((col.Errata(), PI / 4), (col.Errata(denominator=True), math.atan(1 / (2 - math.sqrt(0.5))))):
        c = col.colliding_robots_revolute(q1, 2.0, 1.0, 1.0, errata)
        assert f(c["phic0"]) == pytest.approx(phic, abs=1e-12)
    # Robot 2 straight, its link at elevation 0.92: inside the safety band above robot 1's tip,
    # [-phi_s, pi/4 + phi_s] = [-0.2, 0.985], outside the printed [-0.2, 0.658 + 0.2].
    e = 0.92
    q2 = dm(PI - e, 0.0)
    assert PI / 4 < e <= PI / 4 + phi_s and e > math.atan(1 / (2 - math.sqrt(0.5))) + phi_s
    args = (q1, q2, 2.0, 1, 1, 1, 1, 0.05, phi_s)
    for rule_set in ("simplified", "general"):
        assert f(col.revolute_rules(*args, col.Errata(), rule_set)["detect"]) == 1.0
        assert f(col.revolute_rules(*args, col.Errata(denominator=True), rule_set)["detect"]) == 0.0
        # the other switches alone do not change it here
        assert f(col.revolute_rules(*args, col.Errata(angle_function=True), rule_set)["detect"]) == 1.0
        assert f(col.revolute_rules(*args, col.Errata(angular_test=True), rule_set)["detect"]) == 1.0


def test_the_angle_function_alone_changes_the_detection():
    # Robot 1's end beyond base 2, at (1.55, 0.31); robot 2 points at it (elevation 3 pi/4 ...).
    end = np.array([1.55, 0.31])
    y1 = dm(math.atan2(end[1], end[0]), float(np.hypot(*end)))
    v = end - np.array([1.2, 0.0])
    y2 = dm(math.atan2(v[1], v[0]), 1.0)
    assert f(col.robots_distance("cylindrical", y1, y2, (0, 0), (1.2, 0))) == 0.0
    assert f(col.cylindrical_rules(y1, y2, 1.2, 0.2, 0.25, col.Errata())["detect"]) == 1.0
    assert f(col.cylindrical_rules(y1, y2, 1.2, 0.2, 0.25, col.Errata(angle_function=True))["detect"]) == 0.0
    assert f(col.cylindrical_rules(y1, y2, 1.2, 0.2, 0.25, col.Errata(angular_test=True))["detect"]) == 1.0


@pytest.mark.parametrize("phi1", [math.radians(40), math.radians(-40)])
def test_the_angular_test_alone_is_the_blind_band(phi1):
    # Where the angle functions agree (robot 1's end short of base 2), the printed detection
    # sets are the angular-test switch alone, and each other switch alone is the corrected rule.
    y1 = dm(phi1, 0.9)
    phic = f(col.colliding_robot_cylindrical(0.9, phi1, 1.2)[1])
    for dphi in np.linspace(-abs(phic) - 0.5, abs(phic) + 0.5, 81) + 1.234e-4:
        y2 = _robot2_at(dphi, phic)
        assert _detect(y1, y2, col.Errata(angular_test=True)) == _detect(y1, y2, "printed"), dphi
        assert _detect(y1, y2, col.Errata(angle_function=True)) == _detect(y1, y2, "corrected"), dphi
        assert _detect(y1, y2, col.Errata(denominator=True)) == _detect(y1, y2, "corrected"), dphi
    assert any(_detect(y1, _robot2_at(d, phic), "printed") != _detect(y1, _robot2_at(d, phic), "corrected")
               for d in np.linspace(-0.24, 0.24, 9))


def test_rule_blocks_take_one_switch_per_erratum():
    blk = REGISTRY["revolute_collision_rules"].from_params("r", dict(d12=2.0, P_s=0.05, phi_s=0.2, rules="printed",
                                                                      denominator="corrected"))
    assert col.Errata.from_params(blk.p) == col.Errata(angle_function=True, angular_test=True, denominator=False)
    q1, q2 = dm(0.0, PI / 2), dm(PI - 0.92, 0.0)
    for rules, den, expected in (("corrected", None, 1.0), ("corrected", "printed", 0.0), ("printed", None, 0.0)):
        params = dict(d12=2.0, P_s=0.05, phi_s=0.2, rules=rules) | ({} if den is None else {"denominator": den})
        b = REGISTRY["revolute_collision_rules"].from_params("r", params)
        assert f(b.outputs(ctx(b, {"q1": q1, "q2": q2}))["detect"][0]) == expected, (rules, den)
    cyl = REGISTRY["cylindrical_collision_rules"].from_params("r", dict(d12=1.2, P_s=0.2, phi_s=0.25,
                                                                         angular_test="printed"))
    assert col.Errata.from_params(cyl.p) == col.Errata(angular_test=True)
    with pytest.raises(ParameterError):
        REGISTRY["cylindrical_collision_rules"].from_params("r", dict(d12=1.2, P_s=0.2, phi_s=0.25,
                                                                       angular_test="literal"))


# ------------------------------------------------------------------------------ position-reference KBC
def test_servo_rollout_against_the_exact_solution():
    # The input is held over a sample and the plant is a double integrator, so the solution is
    # quadratic in t and RK4 is exact: q+ = q + v Ts + a Ts^2 / 2, v+ = v + a Ts.
    kp, kd, bias, Ts = np.array([37.7, 192.2]), np.array([14.7, 74.7]), np.array([0.0, -63.5]), 0.01
    k = np.array([0.7027, 0.1379])
    x = np.array([0.3, 0.7, 0.5, -0.2])
    refs = [np.array([0.35, 0.65]), np.array([0.4, 0.6]), np.array([0.42, 0.5])]
    e_prev = np.array([0.01, -0.02])
    got = col.cylindrical_servo_rollout(ca.DM(x), [ca.DM(r) for r in refs], ca.DM(e_prev), kp, kd, bias, Ts, 3,
                                        *k, 8.7555)
    q, v = x[:2].copy(), x[2:].copy()
    for r, g in zip(refs, got):
        e = r - q
        u = kp * e + kd * (e - e_prev) / Ts + bias
        a = k * u + np.array([0.0, 8.7555])
        q, v, e_prev = q + v * Ts + a * Ts ** 2 / 2, v + a * Ts, e
        np.testing.assert_allclose(np.array(g).ravel(), q, atol=1e-12)


def _kbc(**params):
    base = dict(d12=1.2, P_s=0.2, phi_s=0.25)
    return REGISTRY["cylindrical_position_kbc"].from_params("kbc2", base | params)


def _kbc_out(blk, y1, r2, x2, z=None):
    preview = ca.vertcat(*([ca.DM(r2)] * blk.H))
    return blk.outputs(ctx(blk, {"y1": ca.DM(y1), "r": ca.DM(r2), "preview": preview, "x": ca.DM(x2)}, z=z))


def test_position_kbc_leaves_the_plan_when_no_collision_is_predicted():
    blk = _kbc()
    # robot 1 pointing up, robot 2 pointing up: no collision predicted
    out = _kbc_out(blk, [PI / 2, 0.8], [PI / 2, 0.8], [PI / 2, 0.8, 0, 0], z=[PI / 2, 0.8, PI / 2, 0.8])
    assert f(out["detect0"]) == 0 and f(out["c"]) == 0
    np.testing.assert_allclose(np.array(out["r_mod"]).ravel(), [PI / 2, 0.8])


@pytest.mark.parametrize("phi1_deg, P2, reachable", [(60, 0.9, True), (20, 0.8, False)])
def test_position_kbc_retracts_just_out_of_the_length_test(phi1_deg, P2, reachable):
    # Robot 1 at 0.8 m; robot 2 pointing at robot 1's end, at rest: a predicted collision.
    P1, phi1 = 0.8, math.radians(phi1_deg)
    end = np.array([P1 * math.cos(phi1), P1 * math.sin(phi1)])
    v = end - np.array([1.2, 0.0])
    phi2 = math.atan2(v[1], v[0])
    blk = _kbc(epsilon=0.002, delta=0.0005)
    x2, r2 = [phi2, P2, 0.0, 0.0], [phi2, P2]
    z = [phi2, P2, phi2, P2]
    out = _kbc_out(blk, [phi1, P1], r2, x2, z=z)
    assert f(out["detect0"]) == 1
    c = f(out["c"])
    assert -1.0 <= c < 0 and P2 + c >= 0            # a0 = -1 m, P_min = 0
    # the chosen prediction, recomputed with the model on the modified references, is just
    # inside the length threshold P_c - P_s (within epsilon) and no collision is predicted; or,
    # where 2 samples cannot retract that far, c is on its bound (P_min here)
    threshold = float(np.linalg.norm(v)) - 0.2
    refs = [ca.DM([phi2, P2 + c])] * 2
    y = col.cylindrical_servo_rollout(ca.DM(x2), refs, ca.DM([0.0, 0.0]), blk.kp, blk.kd, blk.bias, 0.01, 2,
                                      0.7027, 0.1379, 8.7555)[-1]
    assert f(out["y2_hat"][1]) == pytest.approx(float(y[1]), abs=1e-12)
    if reachable:
        assert -0.002 <= float(y[1]) - threshold <= 0.002 and f(out["iterations"]) >= 1
    else:
        assert c == pytest.approx(-P2) and float(y[1]) > threshold
    assert f(out["detect"]) == float(float(y[1]) >= threshold)
    # enabled: false passes the plan through even though a collision is predicted
    off = _kbc_out(_kbc(enabled=False), [phi1, P1], r2, x2, z=z)
    assert f(off["detect0"]) == 1 and f(off["c"]) == 0
    # the printed angular test misses the same configuration when robot 2 is in the blind band
    phic = f(col.colliding_robot_cylindrical(P1, phi1, 1.2)[1])
    a2 = f(_robot2_at(-0.1, phic)[0])
    blind = _kbc_out(_kbc(rules="printed"), [phi1, P1], [a2, 1.0], [a2, 1.0, 0, 0], z=[a2, 1.0, a2, 1.0])
    seen = _kbc_out(_kbc(rules="printed", angular_test="corrected"), [phi1, P1], [a2, 1.0], [a2, 1.0, 0, 0],
                    z=[a2, 1.0, a2, 1.0])
    assert f(blind["detect0"]) == 0 and f(seen["detect0"]) == 1 and f(seen["c"]) < 0


# ------------------------------------------------------------------------------ blocks
def test_rule_blocks_mirror_the_roles():
    blk = REGISTRY["cylindrical_collision_rules"].from_params("r", dict(d12=1.2, P_s=0.2, phi_s=0.25))
    y1, y2 = dm(0.3, 0.9), dm(PI - 0.6, 0.9)
    out = blk.outputs(ctx(blk, {"y1": y1, "y2": y2}))
    m1, m2 = col.mirror_cylindrical(y1, y2)
    assert f(out["detect"][0]) == f(col.cylindrical_rules(y1, y2, 1.2, 0.2, 0.25)["detect"])
    assert f(out["detect"][1]) == f(col.cylindrical_rules(m1, m2, 1.2, 0.2, 0.25)["detect"])
    # Mirroring twice is the identity.
    b1, b2 = col.mirror_cylindrical(m1, m2)
    np.testing.assert_allclose(np.array(ca.vertcat(b1, b2)).ravel(), np.array(ca.vertcat(y1, y2)).ravel())
    rb = REGISTRY["revolute_collision_rules"].from_params("r", dict(d12=2.0, P_s=0.05, phi_s=0.2))
    q1, q2 = dm(0.0, PI / 2), dm(PI, -PI / 2)
    o = rb.outputs(ctx(rb, {"q1": q1, "q2": q2}))
    assert f(o["detect"][0]) == 1.0 and f(o["detect"][1]) == 1.0


def test_time_scaled_plan():
    blk = REGISTRY["time_scaled_plan"].from_params(
        "p", dict(initial=[1.0, 0.0], moves=[[0, -2.0, 0.0, 2.0], [1, 1.0, 1.0, 2.0]], horizon=2), 0.01)
    T = 2.0
    for s in (0.0, 0.37, 1.0, 1.5, 2.5):
        out = blk.outputs(ctx(blk, {"rate": 0.5}, z=[s], t=3.0))
        u = min(max(s / T, 0), 1)
        y0 = 1.0 - 2.0 * (u - math.sin(2 * PI * u) / (2 * PI))
        v = min(max((s - 1.0) / 1.0, 0), 1)
        y1 = v - math.sin(2 * PI * v) / (2 * PI)
        np.testing.assert_allclose(np.array(out["y"]).ravel(), [y0, y1], atol=1e-12)
        dy0 = -2.0 * (1 - math.cos(2 * PI * u)) / T if 0 < s < T else 0.0
        assert f(out["dy"][0]) == pytest.approx(0.5 * dy0, abs=1e-12)       # scaled by the rate
        assert f(out["delay"]) == pytest.approx(3.0 - s)
        u2 = min((s + 0.02) / T, 1)
        assert f(out["preview"][2]) == pytest.approx(1.0 - 2.0 * (u2 - math.sin(2 * PI * u2) / (2 * PI)))
    for rate, expected in ((0.5, 1.005), (0.0, 1.0), (3.0, 1.01), (-1.0, 1.0)):
        assert f(blk.update(ctx(blk, {"rate": rate}, z=[1.0]))) == pytest.approx(expected)


def test_time_scaled_plan_parameter_errors():
    T = REGISTRY["time_scaled_plan"]
    with pytest.raises(ParameterError, match="moves"):
        T.from_params("p", dict(initial=[0.0], moves=[[1, 1.0, 0.0, 1.0]]), 0.01)
    with pytest.raises(ParameterError, match="t1 > t0"):
        T.from_params("p", dict(initial=[0.0], moves=[[0, 1.0, 2.0, 1.0]]), 0.01)


def test_coordinator_holds_the_slave_and_switches_roles():
    C = REGISTRY["master_slave_coordinator"]
    blk = C.from_params("c", dict(max_delay=0.5), 0.01)
    z = blk.initial_dstate()
    o = blk.outputs(ctx(blk, {"detect": [1, 0], "delay": [0, 0]}, z))
    np.testing.assert_allclose(np.array(o["rate"]).ravel(), [1, 0])
    o = blk.outputs(ctx(blk, {"detect": [0, 1], "delay": [0, 0]}, z))
    np.testing.assert_allclose(np.array(o["rate"]).ravel(), [1, 1])
    # The slave's delay reached max_delay: switch where neither assignment predicts a collision.
    assert f(blk.update(ctx(blk, {"detect": [1, 0], "delay": [0, 0.6]}, z))[0]) == 1.0
    assert f(blk.update(ctx(blk, {"detect": [0, 0], "delay": [0, 0.4]}, z))[0]) == 1.0
    z2 = np.array(blk.update(ctx(blk, {"detect": [0, 0], "delay": [0, 0.6]}, z))).ravel()
    assert z2[0] == 2.0
    o = blk.outputs(ctx(blk, {"detect": [0, 1], "delay": [0, 0.6]}, z2))
    np.testing.assert_allclose(np.array(o["rate"]).ravel(), [0, 1])       # robot 1 now yields
    # The new master may not switch back while its own delay is at the limit too.
    assert f(blk.update(ctx(blk, {"detect": [0, 0], "delay": [0.6, 0.6]}, z2))[0]) == 2.0
    off = C.from_params("c", dict(enabled=False), 0.01)
    o = off.outputs(ctx(off, {"detect": [1, 1], "delay": [0, 0]}))
    np.testing.assert_allclose(np.array(o["rate"]).ravel(), [1, 1])
    slow = C.from_params("c", dict(resume_slope=10.0), 0.01)
    o = slow.outputs(ctx(slow, {"detect": [0, 0], "delay": [0, 0]}, [1.0, 1.0, 0.0]))
    assert f(o["rate"][1]) == pytest.approx(0.1)


def test_collision_distance_running_min_and_count():
    blk = REGISTRY["collision_distance"].from_params(
        "d", dict(robots="revolute", base2=[2.0, 0.0], radius1=0.05, radius2=0.05), 0.01)
    z = blk.initial_dstate()
    seq = [((PI / 2, 0), (PI / 2, 0), 1.9), ((0, PI / 2), (PI, -PI / 2), -0.1), ((PI / 2, 0), (PI / 2, 0), 1.9)]
    mins, counts = [], []
    for q1, q2, d in seq:
        c = ctx(blk, {"q1": list(q1), "q2": list(q2)}, z)
        out = blk.outputs(c)
        assert f(out["distance"]) == pytest.approx(d)
        mins.append(f(out["min_distance"]))
        counts.append(f(out["collisions"]))
        z = np.array(blk.update(c)).ravel()
    assert mins == pytest.approx([1.9, -0.1, -0.1]) and counts == [0, 1, 1]


def test_closed_loop_predictor_matches_the_diagram_exactly(tmp_path):
    # A cylindrical robot under the pid servo; the perfect predictor's y^(k+d|k) against q(k+d).
    text = """
name: twin_check
simulation: {duration: 3.0, max_step: 0.005, jit: off}
blocks:
  plan: {type: time_scaled_plan, sample_time: 0.01, initial: [0.2, 0.6],
         moves: [[0, 1.0, 0.2, 1.7], [1, 0.3, 0.5, 2.0]]}
  one: {type: constant, value: 1.0}
  servo: {type: pid, sample_time: 0.01, size: 2, kp: [37.7, 192.2], kd: [14.7, 74.7]}
  offset: {type: constant, value: [0.0, -63.5]}
  torque: {type: sum, signs: "++", size: 2}
  split: {type: demux, sizes: 2}
  robot: {type: cylindrical_robot, phi0: 0.2, P0: 0.6}
  q: {type: mux, sizes: 2}
  x: {type: mux, sizes: 4}
  twin: {type: closed_loop_predictor, sample_time: 0.01, robot: cylindrical, kp: [37.7, 192.2],
         kd: [14.7, 74.7], bias: [0.0, -63.5], horizon: 3, substeps: 2}
connections:
  - one.y -> plan.rate
  - plan.y -> servo.r, twin.r
  - plan.preview -> twin.preview
  - q.y -> servo.y
  - servo.u -> torque.u1
  - offset.y -> torque.u2
  - torque.y -> split.u
  - split.y1 -> robot.tau1
  - split.y2 -> robot.tau3
  - robot.phi -> q.u1, x.u1
  - robot.P -> q.u2, x.u2
  - robot.dphi -> x.u3
  - robot.dP -> x.u4
  - x.y -> twin.x
log: [q.y, twin.y_hat]
"""
    path = tmp_path / "twin.yaml"
    path.write_text(text)
    r = simulate(path)
    q, yh = r["q.y"], r["twin.y_hat"]
    n = q.shape[0]
    for d in (1, 2, 3):
        np.testing.assert_allclose(yh[:n - d, 2 * (d - 1):2 * d], q[d:], atol=1e-9)
    assert np.ptp(q[:, 0]) > 0.9       # the robot did move


# ------------------------------------------------------------------------------ system runs
def _run(name, **overrides):
    return simulate(DIAGRAMS / name, overrides, jit="off").metrics


HOLD = {"kbc2.enabled": False, "coord.enabled": True}


def test_cylindrical_plans_collide_without_coordinator_and_not_with_it():
    assert _run("ch6_cylindrical_collision.yaml", **{"kbc2.enabled": False})["min_distance"] <= 0
    # The seed's strategy: robot 2's position reference retracted (corrected rules, NN predictor).
    m = _run("ch6_cylindrical_collision.yaml")
    assert m["min_distance"] > 0 and m["samples_in_collision"] == 0 and m["retraction_max"] > 0.2
    assert abs(m["master_delay"]) < 1e-9 and abs(m["slave_delay"]) < 1e-9   # nobody's plan is held
    # As printed, the blind band of the angular test releases the retraction: they collide.
    p = _run("ch6_cylindrical_collision.yaml", **{"kbc2.rules": "printed"})
    assert p["min_distance"] <= 0
    # The hold variant: the printed R3-1/R3-2 also avoid it (the slave is stopped before its
    # prediction reaches the blind band).
    h = _run("ch6_cylindrical_collision.yaml", **HOLD, **{"rules.rules": "printed"})
    assert h["min_distance"] > 0 and h["slave_delay"] > 0.2


def test_revolute_corrected_rules_avoid_the_collision_printed_rules_do_not():
    assert _run("ch6_revolute_collision.yaml", **{"coord.enabled": False})["min_distance"] <= 0
    m = _run("ch6_revolute_collision.yaml", **{"pick1.indices": [2, 3], "pick2.indices": [2, 3]})
    assert m["min_distance"] > 0 and m["samples_in_collision"] == 0 and m["slave_delay"] > 0.2
    p = _run("ch6_revolute_collision.yaml", **{"rules.rules": "printed", "pick1.indices": [2, 3],
                                               "pick2.indices": [2, 3]})
    assert p["min_distance"] <= 0 and p["samples_in_collision"] > 0


def _avoided(name, **overrides):
    """The seed's claim on a run: without the coordinator the robots collide, with it they do not."""
    return _run(name, **overrides)["min_distance"] > 0


def test_revolute_the_printed_claim_fails_by_the_eq_6_5_denominator_alone():
    # The claim "R4-7/R4-8 as printed avoid the collision" fails (ch6_revolute_collision's
    # recorded verdict); flipping the denominator switch alone flips it, both ways.
    assert _run("ch6_revolute_collision.yaml", **{"coord.enabled": False})["min_distance"] <= 0
    assert _avoided("ch6_revolute_collision.yaml", **{"rules.rules": "printed", "rules.denominator": "corrected"})
    assert not _avoided("ch6_revolute_collision.yaml", **{"rules.denominator": "printed"})


@pytest.mark.slow
@pytest.mark.parametrize("rule_set", ["simplified", "general"])
def test_revolute_each_erratum_switch_alone(rule_set):
    # From the printed rules, correcting one erratum at a time; from the corrected rules,
    # restoring one printed erratum at a time: only the denominator changes the claim.
    base = {"rules.rule_set": rule_set}
    assert not _avoided("ch6_revolute_collision.yaml", **base, **{"rules.rules": "printed"})
    assert _avoided("ch6_revolute_collision.yaml", **base)
    for switch in ("angle_function", "angular_test", "denominator"):
        fixed = _avoided("ch6_revolute_collision.yaml", **base, **{"rules.rules": "printed", f"rules.{switch}": "corrected"})
        broken = not _avoided("ch6_revolute_collision.yaml", **base, **{f"rules.{switch}": "printed"})
        assert fixed == broken == (switch == "denominator"), switch


@pytest.mark.slow
def test_cylindrical_held_slave_run_switch_by_switch():
    # With the slave held (time scaling) the printed angle function and angular test, each
    # alone, give the same run as the corrected rules (the slave is stopped before it enters the
    # blind band or the region where arctan and atan2 differ); the refined length test of
    # Eq. 6.4 (looser than P_c - P_s) releases it earlier: a closer pass.
    ref = _run("ch6_cylindrical_collision.yaml", **HOLD)
    for switch in ("angle_function", "angular_test"):
        m = _run("ch6_cylindrical_collision.yaml", **HOLD, **{f"rules.{switch}": "printed"})
        assert m["min_distance"] == ref["min_distance"] and m["slave_delay"] == ref["slave_delay"], switch
    m = _run("ch6_cylindrical_collision.yaml", **HOLD, **{"rules.length_test": "refined"})
    assert 0 < m["min_distance"] < ref["min_distance"]


@pytest.mark.slow
def test_cylindrical_position_kbc_each_erratum_switch_alone():
    # The seed's strategy: only the angular test (the blind band) changes the claim "the KBC
    # avoids the collision", from either side; the refined D of Eq. 6.4 alone breaks it too.
    assert _run("ch6_cylindrical_collision.yaml", **{"kbc2.enabled": False})["min_distance"] <= 0
    assert not _avoided("ch6_cylindrical_collision.yaml", **{"kbc2.rules": "printed"})
    assert _avoided("ch6_cylindrical_collision.yaml")
    for switch in ("angle_function", "angular_test"):
        fixed = _avoided("ch6_cylindrical_collision.yaml", **{"kbc2.rules": "printed", f"kbc2.{switch}": "corrected"})
        broken = not _avoided("ch6_cylindrical_collision.yaml", **{f"kbc2.{switch}": "printed"})
        assert fixed == broken == (switch == "angular_test"), switch
    assert not _avoided("ch6_cylindrical_collision.yaml", **{"kbc2.length_test": "refined"})


def test_segment_distance_against_dense_sampling():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    coord = st.floats(-2, 2, allow_nan=False, allow_infinity=False)

    @settings(max_examples=60, deadline=None)
    @given(st.tuples(*[coord] * 8))
    def check(v):
        p1, p2, q1, q2 = (np.array(v[i:i + 2]) for i in range(0, 8, 2))
        s = np.linspace(0, 1, 401)[:, None]
        a = p1 + s * (p2 - p1)
        b = q1 + s * (q2 - q1)
        brute = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))
        d = f(col.segment_distance(*(ca.DM(x) for x in (p1, p2, q1, q2))))
        d_sym = f(col.segment_distance(*(ca.DM(x) for x in (q1, q2, p1, p2))))
        assert d == pytest.approx(d_sym, abs=1e-12)
        # brute force on a grid overestimates by at most half a grid step of either segment
        tol = 0.5 * (np.linalg.norm(p2 - p1) + np.linalg.norm(q2 - q1)) / 400 + 1e-12
        assert d <= brute + 1e-12 and brute - d <= tol

    check()
