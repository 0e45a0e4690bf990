"""Analysis of computing time delay (seed Ch. 8), independent of the simulation engine.

Figures of the seed, each computed (never typed in) and labelled with what it is:

* :func:`first_order_bound` — Eq. 8.17, approximation (first-order Taylor), continuous;
* :func:`pole_displacement_bound` — Eq. 8.21, approximation, continuous (literal and
  corrected readings);
* exact margins from :mod:`.delay_margins` (re-exported here): the continuous delay margin,
  the Padé margins, the exact sampled-data margin with ZOH and fractional delay, the
  fractional-delay discretisation of Eq. 8.6/8.7, poles versus delay;
* :func:`computed_torque_margins` — all of the above for the computed-torque loop (Table 8.1);
* :func:`kbc_worst_case_iterations` — Eq. 8.23; :func:`perceptron_operation_count` — Table 8.3;
* :func:`cost_j` / :func:`cost_j_two_robots` — Eq. 8.24;
* :func:`linearize` — CasADi Jacobians at an operating point -> python-control StateSpace;
* :func:`measure_execution_time` — measured time per call, set against a hard deadline.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import control
import numpy as np

from .delay_margins import (  # noqa: F401  (re-exported API)
    AnalysisFigure,
    DelayedCharacteristic,
    FractionalDelayModel,
    PadeLoop,
    computed_torque_loop,
    computed_torque_sampled_loop,
    continuous_delay_margin,
    continuous_poles,
    delayed_characteristic,
    exact_pole_displacement_bound,
    fractional_delay_c2d,
    gain_crossovers,
    pade_delay_margin,
    pade_loop,
    sampled_closed_loop,
    sampled_delay_margin,
    sampled_poles,
    sampled_spectral_radius,
    track_roots,
    positive_scalar,
    positive_array,
)
from ..errors import ParameterError


# --------------------------------------------------------------------------- Eq. 8.17-8.21


def _gain_arrays(kp, kd) -> tuple[np.ndarray, np.ndarray]:
    kp = positive_array(kp, "kp")
    kd = positive_array(kd, "kd")
    if kp.shape != kd.shape:
        raise ParameterError(f"kp and kd must have one value per joint each, got {kp.size} and {kd.size}", "kd")
    return kp, kd


def gains_from_damping(zeta, wn) -> tuple[np.ndarray, np.ndarray]:
    """(Kp, KD) = (wn^2, 2 zeta wn) of the computed-torque loop, seed Eq. 8.19 (per joint)."""
    zeta = positive_array(zeta, "zeta")
    wn = positive_array(wn, "wn")
    return wn ** 2, 2 * zeta * wn


def first_order_bound(kp, kd) -> AnalysisFigure:
    """Seed Eq. 8.17: xi < inf_i min(KD_i/Kp_i, 1/KD_i) for the computed-torque loop.

    With e^{-s xi} ~ 1 - xi s the per-joint characteristic equation becomes Eq. 8.16,
    s^2 (1 - KD xi) + s (KD - Kp xi) + Kp = 0, which is Hurwitz iff both leading
    coefficients are positive. ``kp``, ``kd``: one value or one per joint [1/s^2, 1/s].
    Approximation (first-order Taylor in xi), continuous; value in seconds.
    """
    kp, kd = _gain_arrays(kp, kd)
    per_joint = np.minimum(kd / kp, 1.0 / kd)
    binding = ["KD/Kp" if a <= b else "1/KD" for a, b in zip(kd / kp, 1.0 / kd)]
    return AnalysisFigure(
        "first-order stability bound", float(per_joint.min()), False, "continuous",
        "Taylor approximation e^{-s xi} ~ 1 - xi s (Eq. 8.16)", source="Eq. 8.17",
        detail={"per_joint": per_joint.tolist(), "binding_term": binding})


def pole_displacement_bound(kp, kd, alpha: float, reading: str = "corrected") -> AnalysisFigure:
    """Seed Eq. 8.21: the delay below which the closed-loop poles move by less than the
    relative tolerance alpha (Eq. 8.20, |s_a| = sqrt(Kp/(1 - KD xi)) from Eq. 8.16).

    ``reading="corrected"``: alpha(xi) = 1/sqrt(1 - KD xi) - 1 <= alpha gives
    xi < min_i (1 - 1/(1 + alpha)^2) / KD_i, for every alpha > 0. ``reading="literal"``: the
    printed formula, xi < max_i |1 - 1/(1 - alpha)^2| / (2 zeta_i wn_i) for alpha != 1 and
    max_i 3/(8 zeta_i wn_i) for alpha = 1 (2 zeta wn = KD by Eq. 8.19). The printed
    (1 - alpha) contradicts sigma_a >= sigma_d and its own alpha = 1 case (which equals the
    corrected formula), and max_i must be min_i for the tolerance to hold on every joint.
    |s_a| is the geometric mean of the poles (exact modulus while they stay complex); for a
    (nearly) critically damped design the individual poles split and move much faster —
    see :func:`exact_pole_displacement_bound`. Approximation (first-order Taylor),
    continuous; value in seconds.
    """
    kp, kd = _gain_arrays(kp, kd)
    alpha = positive_scalar(alpha, "alpha")
    if reading == "corrected":
        per_joint = (1.0 - 1.0 / (1.0 + alpha) ** 2) / kd
        value = per_joint.min()
        method = "first-order pole displacement, (1 + alpha) reading, min over joints"
    elif reading == "literal":
        if alpha == 1.0:
            per_joint = 3.0 / (4.0 * kd)
        else:
            per_joint = abs(1.0 - 1.0 / (1.0 - alpha) ** 2) / kd
        value = per_joint.max()
        method = "first-order pole displacement, formula as printed (max over joints)"
    else:
        raise ParameterError(f"reading must be 'corrected' or 'literal', got {reading!r}", "reading")
    return AnalysisFigure(
        f"pole-displacement bound (alpha = {alpha:g}, {reading})", float(value), False, "continuous",
        method, source="Eq. 8.21", detail={"per_joint": per_joint.tolist(), "alpha": alpha})


def computed_torque_margins(kp, kd, Ts: float, alpha: float | None = None,
                            xi_max: float | None = None, step: float | None = None
                            ) -> dict[str, AnalysisFigure]:
    """Every delay figure of the computed-torque loop with gains ``kp``, ``kd`` (one value or
    one per joint; the joints decouple, so each figure is the minimum over joints) and
    controller sample time ``Ts`` [s].

    Keys: ``first_order`` (Eq. 8.17, approx.), ``continuous`` (exact continuous margin),
    ``sampled`` (exact sampled-data margin, state sampled at Ts, ZOH, fractional delay);
    with ``alpha`` also ``displacement`` (Eq. 8.21 corrected), ``displacement_literal``
    (Eq. 8.21 as printed) and ``displacement_exact`` (exact continuous counterpart).
    ``xi_max``/``step`` are passed to :func:`sampled_delay_margin`.
    """
    kp, kd = _gain_arrays(kp, kd)
    Ts = positive_scalar(Ts, "Ts")
    out: dict[str, AnalysisFigure] = {"first_order": first_order_bound(kp, kd)}
    cont = [continuous_delay_margin(computed_torque_loop(a, b)) for a, b in zip(kp, kd)]
    samp = [sampled_delay_margin(*computed_torque_sampled_loop(a, b, Ts), xi_max=xi_max, step=step)
            for a, b in zip(kp, kd)]
    out["continuous"] = min_over_joints(cont)
    out["sampled"] = min_over_joints(samp)
    if alpha is not None:
        out["displacement"] = pole_displacement_bound(kp, kd, alpha, "corrected")
        out["displacement_literal"] = pole_displacement_bound(kp, kd, alpha, "literal")
        out["displacement_exact"] = min_over_joints(
            [exact_pole_displacement_bound(computed_torque_loop(a, b), alpha) for a, b in zip(kp, kd)])
    return out


def min_over_joints(figs: Sequence[AnalysisFigure]) -> AnalysisFigure:
    if len(figs) == 1:
        return figs[0]
    i = int(np.argmin([f.value for f in figs]))
    f = figs[i]
    detail = dict(f.detail)
    detail["per_joint"] = [g.value for g in figs]
    detail["critical_joint"] = i
    return AnalysisFigure(f.name, f.value, f.exact, f.domain, f.method + ", min over joints",
                          f.source, f.unit, detail)


# --------------------------------------------------------------------------- Eq. 8.23


def kbc_worst_case_iterations(a0: float, b0: float, delta: float, K: float = 0.5,
                              c0: float | None = None, form: str = "seed") -> int:
    """Worst-case number of iterations of the KBC's decision-tree search (seed Eq. 8.23).

    The search starts at node ([a0, b0], c0) and splits intervals with the weighting K
    (§3.3, Eq. 5.3); it ends when the change of the correction |c^n - c^{n-1}| <= ``delta``
    (the seed's delta of Eq. 8.23, not the error tolerance epsilon of the production rules).

    ``form="seed"``: Eq. 8.23 as printed, n = ceil((ln|a0 - b0| - ln delta)/ln 2 - 1), valid
    for the "average search speed" K = 0.5 with c0 at the middle of [a0, b0].
    ``form="general"``: any 0 < K < 1 and a0 <= c0 <= b0 (default: the middle). A node's
    interval of length l has children of lengths K l and (1 - K) l, and the step into a child
    is (1 - K) times the child's length, so the slowest path gives the step
    l1 (1 - K) max(K, 1 - K)^{n-1} at iteration n, l1 = max(c0 - a0, b0 - c0).
    Both forms agree for K = 0.5 and a centred c0.
    """
    try:
        a0, b0, delta, K = float(a0), float(b0), float(delta), float(K)
    except (TypeError, ValueError):
        raise ParameterError("a0, b0, delta and K must be numbers", "a0") from None
    if not (math.isfinite(a0) and math.isfinite(b0)) or not a0 < b0:
        raise ParameterError(f"need finite a0 < b0, got a0 = {a0}, b0 = {b0}", "b0")
    if not (math.isfinite(delta) and delta > 0):
        raise ParameterError(f"delta must be > 0, got {delta}", "delta")
    if not 0 < K < 1:
        raise ParameterError(f"K must lie in (0, 1), got {K}", "K")
    c0 = 0.5 * (a0 + b0) if c0 is None else float(c0)
    if not a0 <= c0 <= b0:
        raise ParameterError(f"c0 must lie in [a0, b0], got {c0}", "c0")
    if form == "seed":
        if K != 0.5:
            raise ParameterError("Eq. 8.23 as printed holds for K = 0.5; use form='general'", "K")
        return int(math.ceil((math.log(abs(a0 - b0)) - math.log(delta)) / math.log(2.0) - 1.0))
    if form != "general":
        raise ParameterError(f"form must be 'seed' or 'general', got {form!r}", "form")
    l1 = max(c0 - a0, b0 - c0)
    q = max(K, 1.0 - K)
    first = l1 * (1.0 - K)
    if first <= delta:
        return 1
    n = 1 + int(math.ceil(math.log(first / delta) / math.log(1.0 / q)))
    # guard the ceiling against round-off: n is the first iteration whose step is <= delta
    step = lambda k: first * q ** (k - 1)
    while n > 1 and step(n - 1) <= delta:
        n -= 1
    while step(n) > delta:
        n += 1
    return n


# --------------------------------------------------------------------------- Table 8.3


@dataclass(frozen=True)
class OperationCount:
    """Arithmetic operations of one forward pass plus one back-propagation update of a
    three-layer perceptron (seed Table 8.3). ``rows`` maps each row of the table to its
    (multiplications, additions, divisions, exponentials); a sigmoid costs one exponential
    and one division. Exact count of the seed's algorithm (a formula, not a measurement)."""

    N: int
    N1: int
    N2: int
    vector_dim: int
    multiplications: int
    additions: int
    divisions: int
    exponentials: int
    rows: Mapping[str, tuple[int, int, int, int]] = field(default_factory=dict)

    @property
    def sigmoids(self) -> int:
        return self.exponentials

    def describe(self) -> str:
        v = f", vector nodes of dimension {self.vector_dim}" if self.vector_dim != 1 else ""
        return (f"perceptron {self.N}-{self.N1}-{self.N2}{v}: {self.multiplications} M, "
                f"{self.additions} A, {self.divisions} D, {self.exponentials} E per step (Table 8.3)")


def perceptron_operation_count(N: int, N1: int, N2: int, vector_dim: int = 1) -> OperationCount:
    """Seed Table 8.3 for N input, N1 hidden and N2 output nodes.

    Rows (scalar nodes): HIDDEN layer (N1 N, N1 (N+1), N1, N1); OUTPUT layer (N2 N1,
    N2 (N1+1), N2, N2); weights HIDDEN->OUTPUT (4 N1 N2, 3 N1 N2, 0, 0); weights
    INPUT->HIDDEN ((4+N2) N N1, (1+N2) N N1, 0, 0); thresholds (N1+N2, N1+N2, 0, 0). The
    totals are the row sums (the table's closed forms). With vector-valued nodes of dimension
    ``vector_dim`` and uncoupled (diagonal) weight matrices every operation is done per
    component, so each count is multiplied by ``vector_dim`` — the seed's "at least four
    times" for dimension four, a lower bound for coupled weights.
    """
    vals = []
    for name, v in (("N", N), ("N1", N1), ("N2", N2), ("vector_dim", vector_dim)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ParameterError(f"{name} must be an integer >= 1, got {v!r}", name)
        vals.append(int(v))
    N, N1, N2, v = vals
    rows = {
        "HIDDEN layer": (N1 * N, N1 * (N + 1), N1, N1),
        "OUTPUT layer": (N2 * N1, N2 * (N1 + 1), N2, N2),
        "weights from HIDDEN to OUTPUT layer": (4 * N1 * N2, 3 * N1 * N2, 0, 0),
        "weights from INPUT to HIDDEN layer": ((4 + N2) * N * N1, (1 + N2) * N * N1, 0, 0),
        "thresholds": (N1 + N2, N1 + N2, 0, 0),
    }
    rows = {k: tuple(v * x for x in r) for k, r in rows.items()}
    tot = [sum(r[i] for r in rows.values()) for i in range(4)]
    return OperationCount(N, N1, N2, v, *tot, rows=rows)


# --------------------------------------------------------------------------- Eq. 8.24


def cost_j(errors, start: int = 1000, stop: int | None = 2000) -> float:
    """J = (1/N) sum_k e(k)^T e(k) over samples ``start`` <= k < ``stop`` (0-based; seed
    Eq. 8.24 with N = stop - start). ``errors``: shape (n_samples,) or (n_samples, dim), the
    stacked error vector per sample (for Eq. 8.24 [E_I; E_e]). The seed's tables use samples
    1000-1999 (the second 10 s at Ts = 10 ms). ``stop=None`` runs to the end."""
    e = np.asarray(errors, dtype=float)
    if e.ndim == 1:
        e = e[:, None]
    if e.ndim != 2:
        raise ParameterError(f"errors must have shape (n_samples,) or (n_samples, dim), got {e.shape}", "errors")
    n = e.shape[0]
    stop = n if stop is None else stop
    for name, k in (("start", start), ("stop", stop)):
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise ParameterError(f"{name} must be an integer sample index, got {k!r}", name)
    if not 0 <= start < stop <= n:
        raise ParameterError(f"need 0 <= start < stop <= {n} (number of samples), got start = {start}, "
                             f"stop = {stop}", "stop")
    w = e[start:stop]
    return float(np.mean(np.sum(w * w, axis=1)))


def cost_j_two_robots(f1, f2, f1d, f2d, start: int = 1000, stop: int | None = 2000) -> float:
    """Seed Eq. 8.24 for two robots holding an object: E_I = (f1 - f2)/2 (internal force),
    E_e = (f1d - f1) + (f2d - f2) (external-force error), J = mean of E_I^T E_I + E_e^T E_e
    over the sample window (see :func:`cost_j`). Forces: arrays (n_samples, dim) [N]."""
    arrs = []
    for name, a in (("f1", f1), ("f2", f2), ("f1d", f1d), ("f2d", f2d)):
        a = np.asarray(a, dtype=float)
        arrs.append(a[:, None] if a.ndim == 1 else a)
    shapes = {a.shape for a in arrs}
    if len(shapes) != 1:
        raise ParameterError(f"f1, f2, f1d, f2d must have one shape, got {sorted(shapes)}", "f2")
    f1, f2, f1d, f2d = arrs
    return cost_j(np.hstack([0.5 * (f1 - f2), (f1d - f1) + (f2d - f2)]), start, stop)


# --------------------------------------------------------------------------- linearisation


def linearize(f, x0, u0, g=None, *, states: Sequence[str] | None = None,
              inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None,
              require_equilibrium: bool = True, tol: float = 1e-8) -> control.StateSpace:
    """Continuous StateSpace of xdot = f(x, u), y = g(x, u) (default y = x) linearised at
    (x0, u0) with CasADi's exact Jacobians (A = df/dx, B = df/du, C = dg/dx, D = dg/du).

    ``f``/``g`` are CasADi Functions or Python callables built from CasADi operations
    (evaluated on SX symbols). Signal names go to the StateSpace. With
    ``require_equilibrium`` the point must satisfy |f(x0, u0)| <= tol (1 + |x0|).
    """
    x0 = np.atleast_1d(np.asarray(x0, dtype=float)).ravel()
    u0 = np.atleast_1d(np.asarray(u0, dtype=float)).ravel()
    x = ca.SX.sym("x", x0.size)
    u = ca.SX.sym("u", u0.size)
    fx = ca.vec(ca.SX(f(x, u)))
    if fx.shape[0] != x0.size:
        raise ParameterError(f"f must return {x0.size} derivatives, got {fx.shape[0]}", "f")
    gx = x if g is None else ca.vec(ca.SX(g(x, u)))
    jac = ca.Function("linearization", [x, u], [fx, ca.jacobian(fx, x), ca.jacobian(fx, u),
                                      ca.jacobian(gx, x), ca.jacobian(gx, u)])
    f0, A, B, C, D = (np.array(m, dtype=float) for m in jac(x0, u0))
    if require_equilibrium and np.linalg.norm(f0) > tol * (1.0 + np.linalg.norm(x0)):
        raise ParameterError(f"(x0, u0) is not an operating point: |f(x0, u0)| = {np.linalg.norm(f0):.3g}; "
                             "pass require_equilibrium=False to linearise anyway", "x0")
    names = {k: list(v) for k, v in (("states", states), ("inputs", inputs), ("outputs", outputs))
             if v is not None}
    return control.ss(A, B.reshape(x0.size, u0.size), C.reshape(-1, x0.size),
                      D.reshape(-1, u0.size), **names)


# --------------------------------------------------------------------------- execution time


@dataclass(frozen=True)
class ExecutionTime:
    """Measured wall-clock time per call [s] on this machine (a measurement, not a bound)."""

    name: str
    samples: np.ndarray

    @property
    def median(self) -> float:
        return float(np.median(self.samples))

    @property
    def worst(self) -> float:
        return float(np.max(self.samples))

    def quantile(self, q: float) -> float:
        return float(np.quantile(self.samples, q))

    def against(self, deadline: float) -> dict[str, Any]:
        """Median and worst time as fractions of a hard deadline [s] and whether it is met."""
        deadline = positive_scalar(deadline, "deadline")
        return {"deadline": deadline, "median": self.median, "worst": self.worst,
                "median_fraction": self.median / deadline, "worst_fraction": self.worst / deadline,
                "meets_deadline": self.worst < deadline}

    def describe(self, deadline: float | None = None) -> str:
        s = f"{self.name or 'step'}: median {self.median * 1e6:.3g} us, worst {self.worst * 1e6:.3g} us"
        if deadline is not None:
            r = self.against(deadline)
            s += (f" against a deadline of {deadline * 1e3:.4g} ms "
                  f"({'met' if r['meets_deadline'] else 'MISSED'}, worst {100 * r['worst_fraction']:.3g} %)")
        return s


def measure_execution_time(fn: Callable[..., Any], *args, repeat: int = 200, warmup: int = 5,
                           name: str = "") -> ExecutionTime:
    """Call ``fn(*args)`` ``warmup`` times untimed, then ``repeat`` times, timing each call
    with ``time.perf_counter_ns``."""
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ParameterError(f"repeat must be an integer >= 1, got {repeat!r}", "repeat")
    for _ in range(max(0, int(warmup))):
        fn(*args)
    out = np.empty(repeat)
    clock = time.perf_counter_ns
    for i in range(repeat):
        t0 = clock()
        fn(*args)
        out[i] = (clock() - t0) * 1e-9
    return ExecutionTime(name, out)
