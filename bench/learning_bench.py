"""Learning blocks against hand-written numpy loops measured in the same run (issue 3).

    python bench/learning_bench.py [--repeat 5] [--samples 20000]

L1: the NN controller on the once-through boiler, diagrams/ch7_thermal_nn.yaml run for
    20,000 samples (set-point, nn_controller, dead zone + saturation, ARMAX plant).
L2: the neural MIMO predictor on the linear system of Eq. 4.48, diagrams/ch4_predictor_linear.yaml
    compiled to C (the diagram's jit: off is overridden), in updating mode so that the stored-
    activation update runs at every sample, for 20,000 samples of 10 ms (the diagram's own run
    is 5,000).

Each numpy loop is written here from the block documentation (no engine code): the same
network, input taps, scaling, update rule, initial weights (the documented draws from
numpy.random.default_rng(seed)) and plant, with the parameter values read from the diagram as
built. They use numpy arrays for the network (the predictor's D stored-activation increments
batched into matrix products) and precomputed matrices where the algebra allows (the
predictor's linear plant: RK4 substeps are exactly x <- M x + N u). The engine time is the
best of --repeat calls of the compiled run (after one warm-up); the numpy time the best of
max(1, repeat // 2) calls. Both runs are compared sample by sample and the largest difference
is printed. Target: the compiled blocks at least 20x faster than numpy. Exits 0 whatever the
outcome; the lines say "target met" or "TARGET MISSED".
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from _common import ROOT, best_of, compile_diagram, print_table, time_engine, time_tick_loop

TARGET_RATIO = 20.0


def _sigmoid(a):
    return 1.0 / (1.0 + np.exp(-a))


# ---------------------------------------------------------------------------------------
# L1: NN controller on the boiler (Ch. 7.2-7.5)
# ---------------------------------------------------------------------------------------
def boiler_config(system) -> dict:
    """Plain numbers of the blocks in ch7_thermal_nn.yaml, as built (no engine objects)."""
    b = system.blocks
    nn, plant, act, sp = b["nn"].p, b["boiler"].p, b["actuator"].p, b["setpoint"].p
    if np.shape(nn["direction"]) != (1, 1):
        raise SystemExit("learning_bench: the numpy loop is written for the SISO boiler (direction 1 x 1)")
    if nn["taps_y"] or nn["train_delay"] or nn["update_every"] != 1 or plant["noise_variance"]:
        raise SystemExit("learning_bench: the numpy loop covers taps_y = 0, train_delay = 0, update_every = 1, R = 0")
    if sp["duty"] != 0.5 or np.any(np.asarray(sp["bias"], float)):
        raise SystemExit("learning_bench: the numpy loop assumes a square set-point of duty 0.5 and no bias")
    for key in ("yd_range", "e_range"):
        if np.any(np.asarray(nn[key], float) != [[0.0, 1.0]]):
            raise SystemExit(f"learning_bench: the numpy loop assumes nn.{key} = [[0, 1]] (unscaled)")
    Ts = b["nn"].sample_time
    return dict(
        D=float(np.asarray(nn["direction"], float)[0, 0]), u_min=float(np.ravel(nn["u_min"])[0]),
        u_max=float(np.ravel(nn["u_max"])[0]), hidden=nn["hidden"], taps_yd=nn["taps_yd"], taps_e=nn["taps_e"],
        eta=nn["eta"], g_c=nn["eta"] if nn["variant"] == "literal" else nn["eta1"], eta_theta=nn["eta_theta"],
        eta1_theta=nn["eta1_theta"], bp_updated=nn["backprop_weights"] == "updated", seed=nn["seed"],
        spread=nn["init_spread"], a=np.asarray(plant["a"], float), b=np.asarray(plant["b"], float),
        delay=plant["delay"], dead_zone=float(np.ravel(act["dead_zone"])[0]),
        act_min=float(np.ravel(act["u_min"])[0]), act_max=float(np.ravel(act["u_max"])[0]),
        amp=float(np.ravel(sp["amplitude"])[0]), half=int(round(sp["period"] / Ts / 2)),
    )


def numpy_nn_boiler(n: int, c: dict):
    """Closed loop of Fig. 7.3 on Eq. 7.21-7.22, one sample at a time; returns (y, u).

    Per sample k: y(k) = -a1 y(k-1) - a2 y(k-2) + b1 ua(k-d-1) + b2 ua(k-d-2); yd(k) = +-amp
    (square wave, high in the first half of each period); network input
    x = [yd(k..k-taps_yd+1), e(k..k-taps_e+1)], e = yd - y (zeros before t = 0);
    X1 = s(W x + th1), X2 = s(w1 . X1 + th2) (one OUTPUT node: scalars), u = X2 (u_max - u_min)
    + u_min; actuator ua = 0 if |u| < dead zone else clip(u); then steps C-E with e_s = D e(k).
    """
    rng = np.random.default_rng(c["seed"])
    N1, N = c["hidden"], c["taps_yd"] + c["taps_e"]
    s = c["spread"]
    W = rng.uniform(-s, s, (N1, N))
    th1 = rng.uniform(-s, s, N1)
    w1 = rng.uniform(-s, s, (1, N1))[0]
    th2 = float(rng.uniform(-s, s, 1)[0])
    Dg = c["D"]
    a, b, dly = -c["a"][1:], c["b"], c["delay"]
    na, nb = len(a), len(b)
    span, lo = c["u_max"] - c["u_min"], c["u_min"]
    eta, g_c, eta_th, eta1_th = c["eta"], c["g_c"], c["eta_theta"], c["eta1_theta"]
    bp_updated = c["bp_updated"]
    dz, amin, amax, amp, half = c["dead_zone"], c["act_min"], c["act_max"], c["amp"], c["half"]
    n_yd, n_e = c["taps_yd"], c["taps_e"]
    yd_h = np.zeros(n_yd)   # yd(k), yd(k-1), ...
    e_h = np.zeros(n_e)
    x = np.zeros(N)
    y = np.zeros(n)
    u_log = np.zeros(n)
    ua = np.zeros(n)
    for k in range(n):
        yk = 0.0
        for i in range(na):
            if k - 1 - i >= 0:
                yk += a[i] * y[k - 1 - i]
        for j in range(nb):
            if k - dly - 1 - j >= 0:
                yk += b[j] * ua[k - dly - 1 - j]
        y[k] = yk
        ydk = amp if (k // half) % 2 == 0 else -amp
        ek = ydk - yk
        yd_h[1:] = yd_h[:-1]
        e_h[1:] = e_h[:-1]
        yd_h[0], e_h[0] = ydk, ek
        x[:n_yd] = yd_h
        x[n_yd:] = e_h
        X1 = 1.0 / (1.0 + np.exp(-(W @ x + th1)))
        X2 = 1.0 / (1.0 + math.exp(-(float(w1 @ X1) + th2)))
        u = X2 * span + lo
        u_log[k] = u
        ua[k] = 0.0 if abs(u) < dz else min(max(u, amin), amax)
        d1 = Dg * ek * X2 * (1.0 - X2)                         # Eq. 7.11 / 7.17
        w1_new = w1 + (g_c * d1) * X1
        dh = ((w1_new if bp_updated else w1) * d1) * X1 * (1.0 - X1)
        W += np.multiply.outer(eta * dh, x)
        th1 += eta_th * dh
        th2 += eta1_th * d1
        w1 = w1_new
    return y, u_log


def bench_nn_boiler(n: int, repeat: int) -> dict:
    Ts = 8.0
    compiled, compile_s = compile_diagram(ROOT / "diagrams" / "ch7_thermal_nn.yaml",
                                          {"simulation.duration": Ts * (n - 1)})
    assert compiled.n_ticks == n
    run_s, res = time_engine(compiled, repeat)
    loop_s = time_tick_loop(compiled, repeat)
    cfg = boiler_config(compiled.system)
    np_s, (y_np, u_np) = best_of(lambda: numpy_nn_boiler(n, cfg), max(1, repeat // 2))
    diff = max(float(np.max(np.abs(res["boiler.y"][:, 0] - y_np))),
               float(np.max(np.abs(res["nn.u"][:, 0] - u_np))))
    return dict(name=f"L1 NN controller, boiler ({n:,} samples)", path=compiled.path, compile_s=compile_s,
                run_s=run_s, loop_s=loop_s, numpy_s=np_s, n=n, diff=diff, tol=1e-9, compared="boiler.y, nn.u")


# ---------------------------------------------------------------------------------------
# L2: neural MIMO predictor on Eq. 4.48 (Ch. 4)
# ---------------------------------------------------------------------------------------
# Eq. 4.48: x1' = x2 + u1, x2' = -5 x1 - 3 x2 + u2, y = 22 x + 10 (the diagram's ode block).
EQ448_A = np.array([[0.0, 1.0], [-5.0, -3.0]])
EQ448_B = np.eye(2)
EQ448_C, EQ448_OFFSET = 22.0, 10.0


def rk4_linear(A, B, h, substeps):
    """(Phi, Gamma) with x(t + substeps h) = Phi x + Gamma u for ``substeps`` classical RK4 steps of
    x' = A x + B u, u held: one RK4 step is x <- M x + N u with M = sum_{i<=4} (hA)^i / i! and
    N = h sum_{i<=3} (hA)^i / (i+1)! B."""
    n = A.shape[0]
    hA = h * A
    M, N, P = np.eye(n), np.eye(n), np.eye(n)
    for i in range(1, 5):
        P = P @ hA
        M = M + P / math.factorial(i)
        if i <= 3:
            N = N + P / math.factorial(i + 1)
    N = h * N @ B
    Phi, Gam = np.eye(n), np.zeros_like(N)
    for _ in range(substeps):
        Phi, Gam = M @ Phi, M @ Gam + N
    return Phi, Gam


def predictor_config(compiled) -> dict:
    b = compiled.system.blocks
    nn, src, plant = b["nn"], b["u"].p, b["plant"]
    p = nn.p
    if p["coupling"] != "full" or p["gradient"] != "stored" or p["mode"] != "updating":
        raise SystemExit("learning_bench: the numpy predictor covers coupling full, gradient stored, mode updating")
    if np.any(np.asarray(src["phase"], float)) or np.any(np.asarray(src["bias"], float)):
        raise SystemExit("learning_bench: the numpy loop assumes the sine source has no phase or bias")
    if plant.n_cstate != 2 or compiled.system.diagram.sim.solver != "rk4":
        raise SystemExit("learning_bench: the numpy loop transcribes the two-state plant of Eq. 4.48 with RK4")
    Ts = nn.sample_time
    return dict(
        Ts=Ts, substeps=compiled.builder.substeps, nu=p["u_size"], ny=p["y_size"],
        u_taps=[int(j) for j in p["u_taps"]], y_taps=[int(i) for i in p["y_taps"]], D=p["horizon"],
        hidden=p["hidden"], m=p["hidden_size"] or p["y_size"],
        u_lo=np.broadcast_to(np.asarray(p["u_min"], float), (p["u_size"],)),
        u_hi=np.broadcast_to(np.asarray(p["u_max"], float), (p["u_size"],)),
        y_lo=np.broadcast_to(np.asarray(p["y_min"], float), (p["y_size"],)),
        y_hi=np.broadcast_to(np.asarray(p["y_max"], float), (p["y_size"],)),
        eta=p["eta"], eta1=p["eta1"], eta_theta=p["eta_theta"], eta1_theta=p["eta1_theta"],
        seed=p["seed"], init_scale=p["init_scale"],
        amp=np.broadcast_to(np.asarray(src["amplitude"], float), (p["u_size"],)),
        freq=np.broadcast_to(np.asarray(src["frequency"], float), (p["u_size"],)),
    )


def numpy_predictor(n: int, c: dict):
    """Eq. 4.48 plant + vector-node predictor (Eq. 4.12, 4.18-4.21, 4.29-4.47), stored
    activations; returns (y_hat, e), n x (D ny) each.

    Per sample k: u(k) = amp sin(2 pi f t_k), y(k) = 22 x(k) + 10; INPUT nodes U(k - j) for
    j in u_taps and Y(k - i) for i in y_taps scaled to (0, 1) (zeros before t = 0); h, o of the
    forward pass; y_hat = o unscaled; output node d is corrected with the error
    Y_s(k) - o_d(k - d) once the pass at k - d had a full tap history (k - d >= max tap), through
    the activations (x, h, o) of that pass stored for D samples: all D increments are rows of
    one matrix product. Then x(k+1) = Phi x(k) + Gamma u(k).
    """
    nu, ny, D, L = c["nu"], c["ny"], c["D"], max(max(c["u_taps"], default=0), max(c["y_taps"], default=0))
    n_in = nu * len(c["u_taps"]) + ny * len(c["y_taps"])
    n_h, n_o = c["hidden"] * c["m"], D * ny
    rng = np.random.default_rng(c["seed"])
    s = c["init_scale"]
    w = rng.uniform(-s, s, n_h * n_in + n_h + n_o * n_h + n_o)   # layout [vec W; th1; vec W1; th2], vec by columns
    i1, i2, i3 = n_h * n_in, n_h * n_in + n_h, n_h * n_in + n_h + n_o * n_h
    W = w[:i1].reshape((n_h, n_in), order="F").copy()
    th1 = w[i1:i2].copy()
    W1 = w[i2:i3].reshape((n_o, n_h), order="F").copy()
    th2 = w[i3:].copy()
    u_lo, u_sp = c["u_lo"], c["u_hi"] - c["u_lo"]
    y_lo, y_sp = c["y_lo"], c["y_hi"] - c["y_lo"]
    y_lo_t, y_sp_t = np.tile(y_lo, D), np.tile(y_sp, D)
    eta, eta1, eta_th, eta1_th = c["eta"], c["eta1"], c["eta_theta"], c["eta1_theta"]
    Phi, Gam = rk4_linear(EQ448_A, EQ448_B, c["Ts"] / c["substeps"], c["substeps"])
    Lu = max(c["u_taps"], default=0)
    Ly = max(c["y_taps"], default=0)
    u_buf = np.zeros((Lu + 1, nu))   # u(k), u(k-1), ..., u(k-Lu)
    y_buf = np.zeros((Ly + 1, ny))
    u_idx, y_idx = np.array(c["u_taps"], int), np.array(c["y_taps"], int)
    X_old = np.zeros((D, n_in))      # row d-1: the pass made at k - d
    H_old = np.zeros((D, n_h))
    O_old = np.zeros((D, n_o))
    node = np.kron(np.eye(D), np.ones(ny))   # row d-1 selects output node d
    x_plant = np.zeros(2)
    w_u = 2 * np.pi * c["freq"] * c["Ts"]
    y_hat = np.zeros((n, n_o))
    e_out = np.zeros((n, n_o))
    for k in range(n):
        uk = c["amp"] * np.sin(w_u * k)
        yk = EQ448_C * x_plant + EQ448_OFFSET
        u_buf[1:] = u_buf[:-1]
        y_buf[1:] = y_buf[:-1]
        u_buf[0], y_buf[0] = uk, yk
        xin = np.concatenate((((u_buf[u_idx] - u_lo) / u_sp).ravel(), ((y_buf[y_idx] - y_lo) / y_sp).ravel()))
        h = _sigmoid(W @ xin + th1)
        o = _sigmoid(W1 @ h + th2)
        y_hat[k] = o * y_sp_t + y_lo_t
        valid = (k >= np.arange(1, D + 1) + L)[:, None]
        E = np.where(valid, node * (np.tile((yk - y_lo) / y_sp, D) - O_old), 0.0)   # D x n_o
        e_out[k] = E.sum(axis=0) * y_sp_t
        delta1 = E * O_old * (1.0 - O_old)                   # Eq. 4.29, one row per horizon
        delta = (delta1 @ W1) * H_old * (1.0 - H_old)       # Eq. 4.37
        W += eta * (delta.T @ X_old)                          # Eq. 4.39
        W1 += eta1 * (delta1.T @ H_old)                       # Eq. 4.31
        th1 += eta_th * delta.sum(axis=0)                     # Eq. 4.47
        th2 += eta1_th * delta1.sum(axis=0)                   # Eq. 4.44
        X_old[1:], H_old[1:], O_old[1:] = X_old[:-1], H_old[:-1], O_old[:-1]
        X_old[0], H_old[0], O_old[0] = xin, h, o
        x_plant = Phi @ x_plant + Gam @ uk
    return y_hat, e_out


def bench_predictor(n: int, repeat: int) -> dict:
    Ts = 0.01
    compiled, compile_s = compile_diagram(ROOT / "diagrams" / "ch4_predictor_linear.yaml", {
        "simulation.duration": Ts * (n - 1), "simulation.jit": "auto", "nn.mode": "updating"})
    assert compiled.n_ticks == n
    run_s, res = time_engine(compiled, repeat)
    loop_s = time_tick_loop(compiled, repeat)
    cfg = predictor_config(compiled)
    np_s, (yh_np, e_np) = best_of(lambda: numpy_predictor(n, cfg), max(1, repeat // 2))
    diff = max(float(np.max(np.abs(res["nn.y_hat"] - yh_np))), float(np.max(np.abs(res["nn.e"] - e_np))))
    return dict(name=f"L2 neural predictor, Eq. 4.48 ({n:,} samples)", path=compiled.path, compile_s=compile_s,
                run_s=run_s, loop_s=loop_s, numpy_s=np_s, n=n, diff=diff, tol=1e-9, compared="nn.y_hat, nn.e")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--samples", type=int, default=20000)
    args = ap.parse_args(argv)
    results = [bench_nn_boiler(args.samples, args.repeat), bench_predictor(args.samples, args.repeat)]
    print(f"Learning blocks: compiled engine vs hand-written numpy, same run "
          f"(engine best of {args.repeat}, numpy best of {max(1, args.repeat // 2)})")
    print_table(
        ["workload", "path", "compile [s]", "engine [ms]", "engine [samples/s]", "numpy [ms]",
         "numpy [samples/s]", "speed-up", "max |engine - numpy|"],
        [[r["name"], r["path"], f"{r['compile_s']:.2f}", f"{r['run_s'] * 1e3:.1f}", f"{r['n'] / r['run_s']:,.0f}",
          f"{r['numpy_s'] * 1e3:.1f}", f"{r['n'] / r['numpy_s']:,.0f}", f"{r['numpy_s'] / r['run_s']:.1f}x",
          f"{r['diff']:.1e}"] for r in results],
        aligns="llrrrrrrr")
    print()
    for r in results:
        ratio = r["numpy_s"] / r["run_s"]
        agree = "agree" if r["diff"] <= r["tol"] else "DISAGREE"
        print(f"{r['name']}: {r['compared']} {agree} (max difference {r['diff']:.1e}, tolerance {r['tol']:.0e})")
        if r["loop_s"] is not None:
            print(f"{r['name']}: diagnostic: the C tick loop alone takes {r['loop_s'] * 1e3:.1f} ms "
                  f"({r['loop_s'] / r['run_s']:.0%} of run(); {r['numpy_s'] / r['loop_s']:.1f}x numpy)")
        print(f"{r['name']}: compiled {ratio:.1f}x numpy (target >= {TARGET_RATIO:g}x): "
              f"{'target met' if ratio >= TARGET_RATIO else 'TARGET MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
