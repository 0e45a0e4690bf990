"""Two arms holding an object under the NN-based coordinator, against a hand-written numpy
loop measured in the same run (issue 4).

    python bench/two_robot_bench.py [--repeat 5] [--numpy-repeat 1]

Workload: diagrams/ch7_two_robots_nnbc.yaml as it stands (5 kg object, NNBC with 15 HIDDEN
nodes of size 4, direction matrix (internal-force directions at the current configuration, with the push term)): 30 s at Ts = 10 ms, samples t = 0 .. 30 s, the
closed chain integrated by RK4 with 1 ms substeps. Target: the whole 30 s experiment in under
1 s of wall time after compilation (compile time printed separately).

The numpy loop is written here from the block documentation (no engine code): the cycloidal
back-and-forth move, force sharing (Eq. 7.26), inverse kinematics and Jacobians (Appendix A1),
the two computed-torque servos (Eq. 7.25), the NNBC network, its stored-activation update and
its direction matrix (internal-force directions at the current configuration, with the push term), and the closed chain solved as the 10 x 10 system A X = B of
Appendix A2 (np.linalg.solve) at every RK4 stage; parameter values are read from the diagram
as built. Scalar trigonometry uses the math module, 2 x 2 solves Cramer's rule. The engine
time is the best of --repeat compiled runs after one warm-up, the numpy time the best of
--numpy-repeat runs. Both runs are compared sample by sample with the tolerance
max |engine - numpy| <= 1e-8 max |value| per signal: not machine precision, because the
chain's A X = B amplifies rounding differences and the learning loop carries them over 3,000
samples (observed: about 1e-12 relative on forces and joints, 5e-11 on tau_c). Exits 0
whatever the outcome.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from _common import ROOT, best_of, compile_diagram, print_table, time_engine, time_tick_loop

TARGET_WALL_S = 1.0
SWITCH_RTOL = 1e-9   # the move source's switching tolerance on the half-period index (its docstring)
#: agreement check, engine vs numpy: max |engine - numpy| <= RTOL * max |numpy| over the run, per signal
RTOL = 1e-8
COMPARED = (("servo/chain.f_int", "N"), ("servo/chain.f_ext", "N"), ("servo/chain.p", "m"),
            ("servo/chain.q1", "rad"), ("servo/chain.q2", "rad"), ("nnbc.tau_c", "N m"))


# ---------------------------------------------------------------------------------------
# one 2-link arm (Appendix A1), scalar math
# ---------------------------------------------------------------------------------------
class Arm:
    """Kinematics and dynamics of a 2-link arm; ``P`` holds L1 L2 Lc1 Lc2 m1 m2 I1 I2 g."""

    def __init__(self, P: dict):
        self.__dict__.update(P)
        self.hB = self.m2 * self.L1 * self.Lc2

    def terms(self, q1, q2, dq1, dq2):
        """(H, J, J' q', C q' + G) at the joint state (numpy 2x2, 2x2, 2-vector, 2-vector)."""
        L1, L2, m2, Lc2, g = self.L1, self.L2, self.m2, self.Lc2, self.g
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        s2, c2 = math.sin(q2), math.cos(q2)
        h22 = m2 * Lc2**2 + self.I2
        h12 = self.hB * c2 + m2 * Lc2**2 + self.I2
        h11 = self.m1 * self.Lc1**2 + m2 * (L1**2 + Lc2**2 + 2 * L1 * Lc2 * c2) + self.I1 + self.I2
        H = np.array([[h11, h12], [h12, h22]])
        J = np.array([[-(L1 * s1 + L2 * s12), -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
        w = dq1 + dq2
        jd = np.array([(-L1 * c1 * dq1 - L2 * c12 * w) * dq1 - L2 * c12 * w * dq2,
                       (-L1 * s1 * dq1 - L2 * s12 * w) * dq1 - L2 * s12 * w * dq2])
        h = self.hB * s2
        cg = np.array([-h * (2 * dq1 * dq2 + dq2 * dq2)
                       + self.m1 * self.Lc1 * g * c1 + m2 * g * (Lc2 * c12 + L1 * c1),
                       h * dq1 * dq1 + m2 * Lc2 * g * c12])
        return H, J, jd, cg

    def position(self, q1, q2):
        return (self.L1 * math.cos(q1) + self.L2 * math.cos(q1 + q2),
                self.L1 * math.sin(q1) + self.L2 * math.sin(q1 + q2))

    def ik(self, px, py, elbow):
        """Joint angles reaching (px, py) on the elbow branch (sign of q2), atan2 form."""
        L1, L2 = self.L1, self.L2
        D = (px * px + py * py - L1 * L1 - L2 * L2) / (2 * L1 * L2)
        s2 = math.sqrt(1 - D * D)
        theta1 = math.atan2(L2 * s2, L1 + L2 * D)
        return math.atan2(py, px) - elbow * theta1, elbow * math.atan2(s2, D)


def solve2(M, b):
    """2 x 2 solve by Cramer's rule."""
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return np.array([(b[0] * M[1, 1] - M[0, 1] * b[1]) / det, (M[0, 0] * b[1] - b[0] * M[1, 0]) / det])


# ---------------------------------------------------------------------------------------
# the closed chain (Appendix A2)
# ---------------------------------------------------------------------------------------
class Chain:
    """Two arms holding a point object: solve A X = B for X = [v', q1'', q2'', f1, f2]."""

    def __init__(self, arm1: Arm, arm2: Arm, mass, g, base_distance, alpha=0.0, beta=0.0):
        self.a1, self.a2, self.m, self.g, self.bx = arm1, arm2, mass, g, base_distance
        self.alpha, self.beta = alpha, beta
        A0 = np.zeros((10, 10))
        I2 = np.eye(2)
        A0[0:2, 0:2] = mass * I2
        A0[0:2, 6:8] = -I2
        A0[0:2, 8:10] = -I2
        A0[6:8, 0:2] = -I2
        A0[8:10, 0:2] = -I2
        self.A0 = A0
        self.B = np.zeros(10)
        self.B[1] = -mass * g

    def matrices(self, x, tau1, tau2):
        H1, J1, jd1, cg1 = self.a1.terms(x[0], x[1], x[4], x[5])
        H2, J2, jd2, cg2 = self.a2.terms(x[2], x[3], x[6], x[7])
        A = self.A0.copy()
        A[2:4, 2:4] = H1
        A[2:4, 6:8] = J1.T
        A[4:6, 4:6] = H2
        A[4:6, 8:10] = J2.T
        A[6:8, 2:4] = J1
        A[8:10, 4:6] = J2
        B = self.B.copy()
        B[2:4] = tau1 - cg1
        B[4:6] = tau2 - cg2
        r1, r2 = -jd1, -jd2
        if self.alpha or self.beta:
            e1, e2 = self.ends(x)
            ve = J1 @ x[4:6] - J2 @ x[6:8]
            stab = (2 * self.alpha * ve + self.beta**2 * (e1 - e2)) / 2
            r1, r2 = r1 - stab, r2 + stab
        B[6:8] = r1
        B[8:10] = r2
        return A, B, J1, J2

    def solve(self, x, tau1, tau2):
        A, B, J1, J2 = self.matrices(x, tau1, tau2)
        return np.linalg.solve(A, B), J1, J2

    def ends(self, x):
        e1 = np.array(self.a1.position(x[0], x[1]))
        e2 = np.array(self.a2.position(x[2], x[3])) + (self.bx, 0.0)
        return e1, e2

    def deriv(self, x, tau1, tau2):
        X = np.linalg.solve(*self.matrices(x, tau1, tau2)[:2])
        return np.concatenate((x[4:8], X[2:6]))

    def force_sensitivity(self, x):
        """dF/dtau (4 x 4), F = [f1; f2]: B is tau minus terms, so dX/dtau = A^-1[:, 2:6]."""
        A = self.matrices(x, np.zeros(2), np.zeros(2))[0]
        return np.linalg.inv(A)[6:10, 2:6]


# ---------------------------------------------------------------------------------------
# configuration from the built diagram
# ---------------------------------------------------------------------------------------
_ARM_FIELDS = ("L1", "L2", "Lc1", "Lc2", "m1", "m2", "I1", "I2", "g")


def _arm_dict(params) -> dict:
    return {k: float(getattr(params, k)) for k in _ARM_FIELDS}


def config(compiled) -> dict:
    b = compiled.system.blocks
    chain, ik, nn, fs, tr = b["servo/chain"], b["servo/ik"], b["nnbc"], b["forces"], b["trajectory"]
    s1, s2 = b["servo/servo1"], b["servo/servo2"]
    cp, np_ = chain.p, nn.p
    if cp["jdot"] != "corrected" or ik.p["jdot"] != "corrected" or ik.p["ik"] != "atan2":
        raise SystemExit("two_robot_bench: the numpy loop covers jdot: corrected and ik: atan2")
    if ik.p["acceleration_inputs"] != "per_arm" or not np_["enabled"] or np_["init_output_layer"] != "random":
        raise SystemExit("two_robot_bench: the numpy loop covers the diagram's NNBC wiring (per-arm accelerations, "
                         "enabled, random output layer)")
    if nn.D is None and np_["direction"] != "internal":
        raise SystemExit("two_robot_bench: the numpy loop covers a constant direction matrix or direction: internal")
    for s in (s1, s2):
        if s.p["inertia_model"] != "exact":
            raise SystemExit("two_robot_bench: the numpy servos use the exact model inertia")
    if np_["direction"] in ("derived_fixed", "internal") and (np_["arm1"] != cp["arm1"] or np_["arm2"] != cp["arm2"]):
        raise SystemExit("two_robot_bench: the derived D is computed with the plant's arms")
    Ts = nn.sample_time
    return dict(
        Ts=Ts, substeps=compiled.builder.substeps, n=compiled.n_ticks,
        arm1=_arm_dict(chain.arm1), arm2=_arm_dict(chain.arm2), mass=cp["mass"], g=cp["g"],
        base=cp["base_distance"], p0=np.asarray(cp["p0"], float), v0=np.asarray(cp["v0"], float),
        elbow=(cp["elbow1"], cp["elbow2"]), alpha=cp["baumgarte_alpha"], beta=cp["baumgarte_beta"],
        ik_base=ik.p["base_distance"], ik_elbow=(ik.p["elbow1"], ik.p["elbow2"]),
        ik_arm1=_arm_dict(ik.arm1), ik_arm2=_arm_dict(ik.arm2),
        servo=[dict(Kp=np.asarray(s.Kp, float), Kd=np.asarray(s.Kd, float), model=_arm_dict(s.model))
               for s in (s1, s2)],
        move=dict(start=np.broadcast_to(np.asarray(tr.p["start"], float), (2,)),
                  end=np.broadcast_to(np.asarray(tr.p["end"], float), (2,)), t0=tr.p["t0"], t1=tr.p["t1"],
                  profile=tr.p["profile"], P=tr.p["repeat_period"]),
        fs=dict(mass=fs.p["mass"], g=fs.p["g"], sigma=np.broadcast_to(np.asarray(fs.p["sigma"], float), (2,)),
                f_b=np.broadcast_to(np.asarray(fs.p["f_b"], float), (2,))),
        nn=dict(direction=np_["direction"], block_D=None if nn.D is None else np.asarray(nn.D, float),
                push_penalty=np_["push_penalty"], op=np.asarray(np_["operating_point"], float),
                mass=np_["mass"], g=np_["g"], base=np_["base_distance"], elbow=(np_["elbow1"], np_["elbow2"]),
                n_h=np_["hidden"] * np_["hidden_size"],
                tau_max=np.broadcast_to(np.asarray(np_["tau_max"], float).ravel(), (4,)),
                q_range=np.broadcast_to(np.asarray(np_["q_range"], float), (4, 2)),
                f_range=np.broadcast_to(np.asarray(np_["force_range"], float), (4, 2)),
                t_range=np.broadcast_to(np.asarray(np_["tau_range"], float), (4, 2)),
                eta=np_["eta"], eta1=np_["eta1"], eta_theta=np_["eta_theta"], eta1_theta=np_["eta1_theta"],
                bp_updated=np_["backprop_weights"] == "updated", seed=np_["seed"], spread=np_["init_spread"]),
    )


# ---------------------------------------------------------------------------------------
# the numpy loop
# ---------------------------------------------------------------------------------------
def move(t, m):
    """Back-and-forth point-to-point move: (position, velocity, acceleration)."""
    T, P = m["t1"] - m["t0"], m["P"]
    D = m["end"] - m["start"]
    tau = max(t - m["t0"], 0.0)
    back = 0
    if P is not None:
        r = tau / (P / 2)
        half = math.floor(r + SWITCH_RTOL * max(abs(r), 1.0))
        back = half % 2
        tau = max(tau - half * (P / 2), 0.0)
    s = min(tau / T, 1.0)
    w = 2 * math.pi
    if m["profile"] == "cycloidal":
        p, dp, ddp = s - math.sin(w * s) / w, 1 - math.cos(w * s), w * math.sin(w * s)
    else:
        p, dp, ddp = s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s)**2, 60 * s * (1 - 3 * s + 2 * s**2)
    if s >= 1:
        dp = ddp = 0.0
    sign = 1 - 2 * back
    return m["start"] + D * (back + sign * p), D * (sign * dp / T), D * (sign * ddp / T**2)


def derived_direction(c) -> np.ndarray:
    """sign(dF/dtau_c) of the chain at rest with the object at the operating point."""
    nn = c["nn"]
    ch = Chain(Arm(c["arm1"]), Arm(c["arm2"]), nn["mass"], nn["g"], nn["base"])
    op = nn["op"]
    q1 = ch.a1.ik(op[0], op[1], nn["elbow"][0])
    q2 = ch.a2.ik(op[0] - nn["base"], op[1], nn["elbow"][1])
    M = ch.force_sensitivity(np.array([q1[0], q1[1], q2[0], q2[1], 0, 0, 0, 0]))
    tol = 1e-9 * np.max(np.abs(M))
    return np.where(np.abs(M) <= tol, 0.0, np.sign(M))


def numpy_two_robots(c: dict, D: np.ndarray) -> dict:
    """The diagram's tick loop: outputs at t_k, NNBC update, RK4 over [t_k, t_k+1] with torques held."""
    n, Ts, nsub = c["n"], c["Ts"], c["substeps"]
    h = Ts / nsub
    arm1, arm2 = Arm(c["arm1"]), Arm(c["arm2"])
    chain = Chain(arm1, arm2, c["mass"], c["g"], c["base"], c["alpha"], c["beta"])
    ik_arms = (Arm(c["ik_arm1"]), Arm(c["ik_arm2"]))
    models = [Arm(s["model"]) for s in c["servo"]]
    Kp = [s["Kp"] for s in c["servo"]]
    Kd = [s["Kd"] for s in c["servo"]]
    # initial state: inverse kinematics of p0, q' = J^-1 v0
    x = np.zeros(8)
    for i, (arm, bx) in enumerate(((arm1, 0.0), (arm2, c["base"]))):
        q = arm.ik(c["p0"][0] - bx, c["p0"][1], c["elbow"][i])
        J = arm.terms(q[0], q[1], 0.0, 0.0)[1]
        x[2 * i:2 * i + 2] = q
        x[4 + 2 * i:6 + 2 * i] = solve2(J, c["v0"])
    # NNBC: ThreeLayerNet(16, n_h, 4), weights W, theta1, W1, theta2 drawn in that order
    nn = c["nn"]
    rng = np.random.default_rng(nn["seed"])
    s = nn["spread"]
    n_h = nn["n_h"]
    W = rng.uniform(-s, s, (n_h, 16))
    th1 = rng.uniform(-s, s, n_h)
    W1 = rng.uniform(-s, s, (4, n_h))
    th2 = rng.uniform(-s, s, 4)
    act_x, act_h, act_o = np.zeros(16), np.zeros(n_h), np.full(4, 0.5)
    Dt = None if D is None else D.T
    ell = (arm1.L1 + arm1.L2 + arm2.L1 + arm2.L2) / 4
    kappa = nn["push_penalty"]
    tm = nn["tau_max"]
    rng_lo = np.concatenate([nn["q_range"][:, 0], nn["f_range"][:, 0], nn["f_range"][:, 0], nn["t_range"][:, 0]])
    rng_sp = np.concatenate([np.diff(nn["q_range"]).ravel(), np.diff(nn["f_range"]).ravel(),
                             np.diff(nn["f_range"]).ravel(), np.diff(nn["t_range"]).ravel()])
    eta, eta1, eta_th, eta1_th = nn["eta"], nn["eta1"], nn["eta_theta"], nn["eta1_theta"]
    fs = c["fs"]
    grav = np.array([0.0, fs["g"]])
    base_ik = np.array([c["ik_base"], 0.0])
    log = {k: np.zeros((n, 2)) for k in ("servo/chain.f_int", "servo/chain.f_ext", "servo/chain.p", "servo/chain.q1", "servo/chain.q2")}
    log["nnbc.tau_c"] = np.zeros((n, 4))
    inp = np.zeros(16)
    for k in range(n):
        t = k * Ts
        pd, vd, ad = move(t, c["move"])
        # desired end forces (Eq. 7.26)
        f_d = fs["mass"] * (ad + grav)
        f1d = fs["sigma"] * f_d + fs["f_b"]
        f2d = (1 - fs["sigma"]) * f_d - fs["f_b"]
        # coordinator output: the pass stored at k - 1
        tau_c = act_o * (2 * tm) - tm
        # inverse kinematics + computed-torque servos; applied torques tau_i = tau_ip + tau_ic
        taus = []
        for i in (0, 1):
            rel = pd - base_ik if i else pd
            arm = ik_arms[i]
            qd = arm.ik(rel[0], rel[1], c["ik_elbow"][i])
            J = arm.terms(qd[0], qd[1], 0.0, 0.0)[1]
            dqd = solve2(J, vd)
            jd = arm.terms(qd[0], qd[1], dqd[0], dqd[1])[2]
            ddqd = solve2(J, ad - jd)
            q, dq = x[2 * i:2 * i + 2], x[4 + 2 * i:6 + 2 * i]
            u = ddqd - Kd[i] @ (dq - dqd) - Kp[i] @ (q - np.array(qd))
            Hm, _, _, cgm = models[i].terms(q[0], q[1], dq[0], dq[1])
            taus.append(Hm @ u + cgm + tau_c[2 * i:2 * i + 2])
        tau1, tau2 = taus
        # plant outputs at t_k
        X, _, _ = chain.solve(x, tau1, tau2)
        f1, f2 = X[6:8], X[8:10]
        e1, e2 = chain.ends(x)
        log["servo/chain.f_int"][k] = (f1 - f2) / 2
        log["servo/chain.f_ext"][k] = f1 + f2
        log["servo/chain.p"][k] = (e1 + e2) / 2
        log["servo/chain.q1"][k] = x[0:2]
        log["servo/chain.q2"][k] = x[2:4]
        log["nnbc.tau_c"][k] = tau_c
        # NNBC update: train with e(k) and the stored pass (not at k = 0), then a new forward pass
        if k > 0:
            # T_I = [J1^T; -J2^T] at q(k): the torques that change the internal force alone
            T = np.vstack([arm1.terms(x[0], x[1], 0.0, 0.0)[1].T, -arm2.terms(x[2], x[3], 0.0, 0.0)[1].T])
            if Dt is None:  # direction: internal, D = [[J1, -J2], [-J1, J2]] / l
                sig = np.hstack([T, -T]) @ (np.concatenate((f1d, f2d)) - X[6:10]) / ell
            else:
                sig = Dt @ (np.concatenate((f1d, f2d)) - X[6:10])
            if kappa:  # push term: - kappa (I - P_I) tau_c, P_I the orthogonal projector on T_I
                sig = sig - kappa * (tau_c - T @ np.linalg.solve(T.T @ T, T.T @ tau_c))
            d1 = sig * act_o * (1 - act_o)
            W1_new = W1 + eta1 * np.multiply.outer(d1, act_h)
            dh = ((W1_new if nn["bp_updated"] else W1).T @ d1) * act_h * (1 - act_h)
            W += eta * np.multiply.outer(dh, act_x)
            th1 += eta_th * dh
            th2 += eta1_th * d1
            W1 = W1_new
        inp[0:4] = x[0:4]
        inp[4:8] = X[6:10]
        inp[8:10], inp[10:12] = f1d, f2d
        inp[12:14], inp[14:16] = tau1, tau2
        act_x = (inp - rng_lo) / rng_sp
        act_h = 1.0 / (1.0 + np.exp(-(W @ act_x + th1)))
        act_o = 1.0 / (1.0 + np.exp(-(W1 @ act_h + th2)))
        # RK4 over [t_k, t_k+1], torques held
        for _ in range(nsub):
            k1 = chain.deriv(x, tau1, tau2)
            k2 = chain.deriv(x + h / 2 * k1, tau1, tau2)
            k3 = chain.deriv(x + h / 2 * k2, tau1, tau2)
            k4 = chain.deriv(x + h * k3, tau1, tau2)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return log


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--numpy-repeat", type=int, default=1)
    args = ap.parse_args(argv)
    path = ROOT / "diagrams" / "ch7_two_robots_nnbc.yaml"
    compiled, compile_s = compile_diagram(path)
    run_s, res = time_engine(compiled, args.repeat)
    loop_s = time_tick_loop(compiled, args.repeat)
    c = config(compiled)
    if c["nn"]["direction"] == "internal":
        D = None
        d_note = "internal (J-based, at the current joint angles), push_penalty " + f"{c['nn']['push_penalty']:g}"
    elif c["nn"]["direction"] == "derived_fixed":
        D = derived_direction(c)
        d_note = "derived by the numpy chain: " + ("equals the block's" if np.array_equal(D, c["nn"]["block_D"])
                                                  else "DIFFERS from the block's")
    else:
        D = c["nn"]["block_D"]
        d_note = f"'{c['nn']['direction']}' as the block holds it"
    np_s, log = best_of(lambda: numpy_two_robots(c, D), max(1, args.numpy_repeat))
    dur = compiled.system.diagram.sim.duration
    n = c["n"]
    print(f"Two-robot NNBC: {path.relative_to(ROOT)}, {n:,} samples (t = 0 .. {dur:g} s, Ts = {c['Ts'] * 1e3:g} ms), "
          f"RK4 {c['substeps']} substeps per sample [{compiled.path}]")
    print(f"engine best of {args.repeat} after compilation, numpy best of {max(1, args.numpy_repeat)}; "
          f"direction matrix {d_note}")
    print_table(["", "wall [ms]", "samples/s", "sim s per wall s"],
                [["compile (once)", f"{compile_s * 1e3:,.0f}", "", ""],
                 ["engine run", f"{run_s * 1e3:,.1f}", f"{n / run_s:,.0f}", f"{dur / run_s:,.1f}"],
                 *([["  C tick loop alone (diagnostic)", f"{loop_s * 1e3:,.1f}", f"{n / loop_s:,.0f}",
                     f"{dur / loop_s:,.1f}"]] if loop_s is not None else []),
                 ["numpy loop", f"{np_s * 1e3:,.0f}", f"{n / np_s:,.0f}", f"{dur / np_s:,.2f}"],
                 ["speed-up vs numpy", f"{np_s / run_s:,.1f}x", "", ""]])
    print()
    rows, agree = [], True
    for sig, unit in COMPARED:
        diff = float(np.max(np.abs(res[sig] - log[sig])))
        scale = float(np.max(np.abs(log[sig])))
        tol = RTOL * scale
        ok = diff <= tol
        agree &= ok
        rows.append([sig, unit, f"{scale:.3g}", f"{diff:.1e}", f"{tol:.1e}", "ok" if ok else "DISAGREE"])
    print(f"engine vs numpy, max over the run (tolerance {RTOL:g} x max |value|):")
    print_table(["signal", "unit", "max |value|", "max |engine - numpy|", "tolerance", ""], rows, aligns="llrrrl")
    print()
    print(f"numpy transcription {'agrees with' if agree else 'DISAGREES with'} the engine within the stated tolerances")
    met = run_s < TARGET_WALL_S
    print(f"whole {dur:g} s experiment in {run_s:.3f} s of wall time after compilation "
          f"(target < {TARGET_WALL_S:g} s): {'target met' if met else 'TARGET MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
