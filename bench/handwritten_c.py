"""Hand-written C loops of W1 and W2 (the same arithmetic as the numpy loops of ``run.py``),
built with gcc -O2 and called through ctypes in the benchmark's own process: the real limit a
compiled tick is measured against."""
from __future__ import annotations

import ctypes
import subprocess
import tempfile
from pathlib import Path

import numpy as np

SOURCE = r"""
#include <math.h>

/* W1: ARMAX boiler (d = 18) under PI with dead zone and saturation, set-point +-10 every 1600 s. */
void w1(long n, double* y) {
    const double a1 = -0.45181, a2 = -0.47546, b1 = -0.04560, b2 = -0.00404;
    const long d = 18;
    static double ua[1 << 22];
    double integ = 0.0;
    for (long k = 0; k < n; ++k) {
        double t = 8.0 * k;
        double r = fmod(t, 3200.0) < 1600.0 ? 10.0 : -10.0;
        double yk = 0.0;
        if (k >= 1) yk -= a1 * y[k - 1];
        if (k >= 2) yk -= a2 * y[k - 2];
        if (k - 1 - d >= 0) yk += b1 * ua[k - 1 - d];
        if (k - 2 - d >= 0) yk += b2 * ua[k - 2 - d];
        y[k] = yk;
        double e = yk - r;
        integ += e;
        double u = 2.2 * e + 0.3 * integ;
        ua[k] = fabs(u) < 5.0 ? 0.0 : fmin(fmax(u, -10.0), 10.0);
    }
}

/* W2: the 2-link arm (Table 3.1) under computed torque, RK4 with `sub` substeps per sample. */
static void terms(const double* x, double H[4], double cq[2], double G[2]) {
    const double m1 = 20.0, m2 = 10.0, L1 = 1.0, lc1 = 0.5, lc2 = 0.5, I1 = 0.8, I2 = 0.2, g = 9.81;
    double c2 = cos(x[1]), s2 = sin(x[1]);
    double h11 = m1 * lc1 * lc1 + m2 * (L1 * L1 + lc2 * lc2 + 2 * L1 * lc2 * c2) + I1 + I2;
    double h12 = m2 * (L1 * lc2 * c2 + lc2 * lc2) + I2;
    double h22 = m2 * lc2 * lc2 + I2;
    double hh = m2 * L1 * lc2 * s2;
    H[0] = h11; H[1] = h12; H[2] = h12; H[3] = h22;
    cq[0] = -hh * (2 * x[2] * x[3] + x[3] * x[3]); cq[1] = hh * x[2] * x[2];
    G[0] = m1 * lc1 * g * cos(x[0]) + m2 * g * (lc2 * cos(x[0] + x[1]) + L1 * cos(x[0]));
    G[1] = m2 * lc2 * g * cos(x[0] + x[1]);
}

static void f(const double* x, const double* tau, double* dx) {
    double H[4], cq[2], G[2];
    terms(x, H, cq, G);
    double b0 = tau[0] - cq[0] - G[0], b1 = tau[1] - cq[1] - G[1];
    double det = H[0] * H[3] - H[1] * H[2];
    dx[0] = x[2]; dx[1] = x[3];
    dx[2] = (H[3] * b0 - H[1] * b1) / det;
    dx[3] = (H[0] * b1 - H[2] * b0) / det;
}

void w2(long n, long sub, double Ts, double* qs) {
    const double kp = 986.96, kd = 62.83, h = Ts / sub;
    double x[4] = {0.0, 0.3, 0.5, 0.0};
    for (long k = 0; k < n; ++k) {
        double t = k * Ts;
        qs[2 * k] = x[0]; qs[2 * k + 1] = x[1];
        double r[2] = {0.5 * sin(t), 0.3 * cos(t)}, dr[2] = {0.5 * cos(t), -0.3 * sin(t)};
        double H[4], cq[2], G[2], v[2], tau[2];
        terms(x, H, cq, G);
        for (int i = 0; i < 2; ++i) v[i] = -r[i] - kd * (x[2 + i] - dr[i]) - kp * (x[i] - r[i]);
        tau[0] = H[0] * v[0] + H[1] * v[1] + cq[0] + G[0];
        tau[1] = H[2] * v[0] + H[3] * v[1] + cq[1] + G[1];
        for (long j = 0; j < sub; ++j) {
            double k1[4], k2[4], k3[4], k4[4], xs[4];
            f(x, tau, k1);
            for (int i = 0; i < 4; ++i) xs[i] = x[i] + h / 2 * k1[i];
            f(xs, tau, k2);
            for (int i = 0; i < 4; ++i) xs[i] = x[i] + h / 2 * k2[i];
            f(xs, tau, k3);
            for (int i = 0; i < 4; ++i) xs[i] = x[i] + h * k3[i];
            f(xs, tau, k4);
            for (int i = 0; i < 4; ++i) x[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
        }
    }
}
"""


class HandwrittenC:
    """The two loops, compiled once (gcc -O2) into a temporary library."""

    def __init__(self):
        self._dir = tempfile.mkdtemp(prefix="coordsim-handwritten-")
        src = Path(self._dir) / "loops.c"
        src.write_text(SOURCE)
        lib = Path(self._dir) / "loops.so"
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src), "-lm"], check=True)
        self._lib = ctypes.CDLL(str(lib))
        dp = ctypes.POINTER(ctypes.c_double)
        self._lib.w1.argtypes = [ctypes.c_long, dp]
        self._lib.w2.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_double, dp]

    def w1(self, n: int) -> np.ndarray:
        if n > 1 << 22:
            raise ValueError("W1's hand-written loop holds at most 2^22 samples")
        y = np.zeros(n)
        self._lib.w1(n, y.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        return y

    def w2(self, duration: float, Ts: float = 0.01, h: float = 0.001) -> np.ndarray:
        n = int(round(duration / Ts)) + 1
        qs = np.zeros((n, 2))
        self._lib.w2(n, int(round(Ts / h)), Ts, qs.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        return qs
