"""Benchmarks W1 (thermal PI loop) and W2 (computed-torque arm), each against a hand-written
numpy loop and a hand-written C loop (gcc -O2, through ctypes) measured in the same run.
Prints throughput, compile time and ratios.

    python bench/run.py [--repeat 5]

Targets: W1 >= 1,000,000 samples/s after compilation; W2 >= 1,000 simulated s per wall-clock s,
compile time < 5 s; the engine >= 0.5 x the hand-written C loop, equal to it to 1e-9.

The time of ``coordsim validate`` on every bundled diagram (target < 2 s each) is measured by
bench/validate_bench.py.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

# Importing _common gives a fresh compile cache, so the one-off compile time is honest.
from _common import ROOT, best_of, compile_diagram, time_engine
from handwritten_c import HandwrittenC

C_RATIO_TARGET = 0.5


def numpy_thermal(n: int) -> np.ndarray:
    a1, a2, b1, b2, d = -0.45181, -0.47546, -0.04560, -0.00404, 18
    y = np.zeros(n)
    ua = np.zeros(n)
    integ = 0.0
    for k in range(n):
        t = 8.0 * k
        r = 10.0 if (t % 3200.0) < 1600.0 else -10.0
        yk = 0.0
        if k >= 1:
            yk -= a1 * y[k - 1]
        if k >= 2:
            yk -= a2 * y[k - 2]
        if k - 1 - d >= 0:
            yk += b1 * ua[k - 1 - d]
        if k - 2 - d >= 0:
            yk += b2 * ua[k - 2 - d]
        y[k] = yk
        e = yk - r
        integ += e
        u = 2.2 * e + 0.3 * integ
        ua[k] = 0.0 if abs(u) < 5.0 else min(max(u, -10.0), 10.0)
    return y


def numpy_robot(duration: float, Ts: float = 0.01, h: float = 0.001) -> np.ndarray:
    m1, m2, L1, lc1, lc2, I1, I2, g = 20.0, 10.0, 1.0, 0.5, 0.5, 0.8, 0.2, 9.81
    kp, kd = 986.96, 62.83

    def terms(x):
        q1, q2, dq1, dq2 = x
        c2, s2 = np.cos(q2), np.sin(q2)
        h11 = m1 * lc1 ** 2 + m2 * (L1 ** 2 + lc2 ** 2 + 2 * L1 * lc2 * c2) + I1 + I2
        h12 = m2 * (L1 * lc2 * c2 + lc2 ** 2) + I2
        h22 = m2 * lc2 ** 2 + I2
        hh = m2 * L1 * lc2 * s2
        cq = np.array([-hh * (2 * dq1 * dq2 + dq2 ** 2), hh * dq1 ** 2])
        G = np.array([m1 * lc1 * g * np.cos(q1) + m2 * g * (lc2 * np.cos(q1 + q2) + L1 * np.cos(q1)),
                      m2 * lc2 * g * np.cos(q1 + q2)])
        return np.array([[h11, h12], [h12, h22]]), cq, G

    def f(x, tau):
        H, cq, G = terms(x)
        return np.concatenate([x[2:], np.linalg.solve(H, tau - cq - G)])

    n = int(round(duration / Ts)) + 1
    sub = int(round(Ts / h))
    x = np.array([0.0, 0.3, 0.5, 0.0])
    qs = np.zeros((n, 2))
    for k in range(n):
        t = k * Ts
        qs[k] = x[:2]
        r = np.array([0.5 * np.sin(t), 0.3 * np.cos(t)])
        dr = np.array([0.5 * np.cos(t), -0.3 * np.sin(t)])
        ddr = -r
        H, cq, G = terms(x)
        tau = H @ (ddr - kd * (x[2:] - dr) - kp * (x[:2] - r)) + cq + G
        for _ in range(sub):
            k1 = f(x, tau)
            k2 = f(x + h / 2 * k1, tau)
            k3 = f(x + h / 2 * k2, tau)
            k4 = f(x + h * k3, tau)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return qs


def bench_w1(repeat: int, c: HandwrittenC) -> dict:
    n = 20000
    compiled, compile_s = compile_diagram(ROOT / "diagrams" / "ch7_thermal_pi.yaml", {
        "simulation.duration": 8.0 * (n - 1),  # W1: set-point +-10, period 400 samples
        "setpoint.amplitude": 10.0, "setpoint.period": 3200.0})
    run_s, res = time_engine(compiled, repeat)
    np_s, y_np = best_of(lambda: numpy_thermal(n), max(1, repeat // 2))
    err = float(np.max(np.abs(res["boiler.y"][:, 0] - y_np)))
    c_s, y_c = best_of(lambda: c.w1(n), 20 * repeat)
    c_err = float(np.max(np.abs(res["boiler.y"][:, 0] - y_c)))
    return {"name": "W1 thermal PI (20,000 samples)", "path": compiled.path, "compile_s": compile_s,
            "run_s": run_s, "rate": n / run_s, "rate_unit": "samples/s", "numpy_s": np_s,
            "numpy_rate": n / np_s, "ratio": np_s / run_s, "max_abs_diff": err, "target": 1e6,
            "c_s": c_s, "c_rate": n / c_s, "c_diff": c_err}


def bench_w2(repeat: int, c: HandwrittenC) -> dict:
    compiled, compile_s = compile_diagram(ROOT / "bench" / "w2_robot.yaml")
    run_s, res = time_engine(compiled, repeat)
    dur = compiled.system.diagram.sim.duration
    np_s, q_np = best_of(lambda: numpy_robot(dur), 1)
    err = float(np.max(np.abs(res["arm.q"] - q_np)))
    c_s, q_c = best_of(lambda: c.w2(dur), 5 * repeat)
    c_err = float(np.max(np.abs(res["arm.q"] - q_c)))
    return {"c_s": c_s, "c_rate": dur / c_s, "c_diff": c_err,"name": "W2 computed-torque arm (30 s, RK4 1 ms)", "path": compiled.path, "compile_s": compile_s,
            "run_s": run_s, "rate": dur / run_s, "rate_unit": "sim s/s", "numpy_s": np_s,
            "numpy_rate": dur / np_s, "ratio": np_s / run_s, "max_abs_diff": err, "target": 1e3,
            "compile_target": 5.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    ok = True
    c = HandwrittenC()
    for fn in (bench_w1, bench_w2):
        r = fn(args.repeat, c)
        c_ratio = r["c_s"] / r["run_s"]
        met = (r["rate"] >= r["target"] and r["compile_s"] < r.get("compile_target", float("inf"))
               and c_ratio >= C_RATIO_TARGET and r["c_diff"] <= 1e-9)
        ok &= met
        print(f"{r['name']}  [{r['path']}]")
        print(f"  compile          {r['compile_s']:.3f} s" + (f"  (target < {r['compile_target']:g} s)" if "compile_target" in r else ""))
        print(f"  engine           {r['run_s'] * 1e3:9.3f} ms   {r['rate']:14,.0f} {r['rate_unit']}  (target >= {r['target']:,.0f})")
        print(f"  numpy loop       {r['numpy_s'] * 1e3:9.3f} ms   {r['numpy_rate']:14,.0f} {r['rate_unit']}")
        print(f"  speed-up vs numpy {r['ratio']:,.1f}x   max |engine - numpy| = {r['max_abs_diff']:.2e}")
        print(f"  hand-written C   {r['c_s'] * 1e3:9.3f} ms   {r['c_rate']:14,.0f} {r['rate_unit']}")
        print(f"  engine / C       {c_ratio:.2f}  (target >= {C_RATIO_TARGET})   "
              f"max |engine - C| = {r['c_diff']:.2e}  (target <= 1e-9)")
        print(f"  {'target met' if met else 'TARGET MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
