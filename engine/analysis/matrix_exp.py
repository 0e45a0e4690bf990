"""The matrix exponential and the zero-order-hold integrals of the analysis, in numpy only.

Kept apart from :mod:`.delay_margins` (python-control, scipy) so that linearising a loop --
which ``coordsim validate`` does for every ``analysis:`` loop -- imports neither.
"""
from __future__ import annotations

import math

import numpy as np

PADE8 = [math.factorial(16 - k) * math.factorial(8) / (math.factorial(16) * math.factorial(k) * math.factorial(8 - k))
          for k in range(9)]


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with the (8, 8) Padé approximant (scaled to
    norm <= 1/2: relative truncation error below 1e-19), in numpy only -- scipy's expm is slow
    for the small matrices of the analysis when its BLAS threads compete for the cores."""
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    norm = np.max(np.sum(np.abs(M), axis=0))
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = M / (2.0 ** s)
    I = np.eye(n)
    N = PADE8[0] * I
    D = PADE8[0] * I
    P = I
    for k in range(1, 9):
        P = P @ X
        N = N + PADE8[k] * P
        D = D + ((-1) ** k) * PADE8[k] * P
    E = np.linalg.solve(D, N)
    for _ in range(s):
        E = E @ E
    return E


def zoh_integral(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A t}, int_0^t e^{A s} ds B), exactly, from one matrix exponential (Van Loan)."""
    n, nu = B.shape
    M = np.zeros((n + nu, n + nu))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * t)
    return E[:n, :n], E[:n, n:]
