"""Delay margins of feedback loops under a computing time delay (seed Ch. 8).

Two kinds of loop are analysed, and every figure returned says which it belongs to:

* **continuous**: the open loop L(s) = L0(s) e^{-s xi} with rational L0 in unity negative
  feedback, characteristic quasi-polynomial d(s) + n(s) e^{-s xi} = 0 (L0 = n/d). For the
  computed-torque loop of one joint (seed Eq. 8.13-8.14 with the delay of §8.3.2)
  L0 = (KD s + Kp)/s^2, i.e. s^2 + (KD s + Kp) e^{-s xi} = 0;
* **sampled-data**: a continuous plant, a discrete controller at Ts behind a zero-order hold,
  and the controller output applied xi after the sampling instant (xi >= 0 may exceed Ts,
  xi = m Ts + tau, 0 <= tau < Ts). The exact discrete model (seed Eq. 8.6, 8.7) is

      x(k+1) = Phi x(k) + Gamma0 u(k-m) + Gamma1 u(k-m-1),
      Gamma0 = int_0^{Ts-tau} e^{As} ds B,   Gamma1 = int_{Ts-tau}^{Ts} e^{As} ds B,

  computed with matrix exponentials of augmented matrices (no quadrature, no rounding of
  xi to a substep). The loop is stable iff the spectral radius of the augmented closed-loop
  matrix is below 1.

Also here: Padé approximations of the delayed loop, closed-loop poles versus xi (Padé or
exact roots of the quasi-polynomial), and the exact counterpart of the seed's
pole-displacement bound (Eq. 8.20/8.21).

Units: time in seconds, frequency in rad/s. Transfer functions and state-space models are
python-control objects; continuous ones have ``dt = 0``, discrete ones ``dt = Ts``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import control
import numpy as np
import scipy.signal as ssig
from scipy import optimize

from ..errors import ParameterError

__all__ = [
    "AnalysisFigure",
    "DelayedCharacteristic",
    "PadeLoop",
    "FractionalDelayModel",
    "computed_torque_loop",
    "computed_torque_sampled_loop",
    "delayed_characteristic",
    "pade_loop",
    "gain_crossovers",
    "continuous_delay_margin",
    "pade_delay_margin",
    "continuous_poles",
    "track_roots",
    "exact_pole_displacement_bound",
    "fractional_delay_c2d",
    "sampled_closed_loop",
    "sampled_spectral_radius",
    "sampled_delay_margin",
    "sampled_poles",
]


# --------------------------------------------------------------------------- figures


@dataclass(frozen=True)
class AnalysisFigure:
    """One computed figure and what it is.

    ``value`` in ``unit`` (seconds for delays; ``inf`` when no delay destabilises the loop);
    ``exact`` is False for approximations (first-order Taylor, Padé); ``domain`` is
    ``"continuous"`` or ``"sampled-data"``; ``source`` names the seed equation it implements
    or checks; ``method`` says how it was computed; ``detail`` holds intermediate results
    (crossover frequencies, per-joint values, the critical eigenvalue, ...).
    """

    name: str
    value: float
    exact: bool
    domain: str
    method: str
    source: str = ""
    unit: str = "s"
    detail: Mapping[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        """``"exact, continuous"``, ``"approximation, sampled-data"``, ..."""
        return f"{'exact' if self.exact else 'approximation'}, {self.domain}"

    def describe(self) -> str:
        if math.isinf(self.value):
            searched = self.detail.get("searched_up_to")
            shown = "inf" if searched is None else f"> {searched:.6g} {self.unit} (none found up to there)"
        elif self.unit == "s":
            shown = f"{self.value * 1e3:.4g} ms"
        else:
            shown = f"{self.value:.6g} {self.unit}"
        src = f" [{self.source}]" if self.source else ""
        note = f" -- {self.detail['note']}" if self.value == 0 and self.detail.get("note") else ""
        return f"{self.name}: {shown}{note} ({self.kind}; {self.method}){src}"


# --------------------------------------------------------------------------- helpers


def _siso_tf(L, name: str = "L0") -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of a continuous SISO rational loop, highest power first, den monic-free."""
    if isinstance(L, tuple) and len(L) == 2:
        num, den = (np.atleast_1d(np.asarray(c, dtype=float)) for c in L)
    else:
        if isinstance(L, control.StateSpace):
            if L.ninputs != 1 or L.noutputs != 1:
                raise ParameterError(f"{name} must be SISO, got {L.noutputs}x{L.ninputs}", name)
            L = control.ss2tf(L)
        if not isinstance(L, control.TransferFunction):
            raise ParameterError(
                f"{name} must be a python-control TransferFunction/StateSpace or (num, den), "
                f"got {type(L).__name__}", name)
        if L.ninputs != 1 or L.noutputs != 1:
            raise ParameterError(f"{name} must be SISO, got {L.noutputs}x{L.ninputs}", name)
        if not L.isctime(strict=True):
            raise ParameterError(f"{name} must be continuous-time (dt = 0), got dt = {L.dt}", name)
        num = np.asarray(L.num[0][0], dtype=float)
        den = np.asarray(L.den[0][0], dtype=float)
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    if den.size == 0:
        raise ParameterError(f"{name} has a zero denominator", name)
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise ParameterError(f"{name} must be proper (deg num <= deg den)", name)
    return num, den


def _as_tf(num: np.ndarray, den: np.ndarray) -> control.TransferFunction:
    return control.tf(num, den)


def positive_array(value, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ParameterError(f"{name} must be a positive number or a 1-D array of positive numbers, "
                             f"got {value!r}", name)
    return arr


def _nonneg(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}", name) from None
    if not math.isfinite(v) or v < 0:
        raise ParameterError(f"{name} must be a finite number >= 0, got {value!r}", name)
    return v


def positive_scalar(value, name: str) -> float:
    v = _nonneg(value, name)
    if v <= 0:
        raise ParameterError(f"{name} must be > 0, got {value!r}", name)
    return v


# --------------------------------------------------------------------------- loops


def computed_torque_loop(kp: float, kd: float) -> control.TransferFunction:
    """Open loop L0(s) = (KD s + Kp)/s^2 of one joint of the computed-torque loop.

    With exact model cancellation (seed Eq. 8.11, 8.12) each joint's error obeys the double
    integrator s^2 driven by u = -KD e' - Kp e; the loop closes through e^{-s xi} when the
    control is delayed (seed §8.3.2). Continuous, exact (no approximation).
    """
    kp = positive_scalar(kp, "kp")
    kd = positive_scalar(kd, "kd")
    return control.tf([kd, kp], [1.0, 0.0, 0.0])


def computed_torque_sampled_loop(kp: float, kd: float, Ts: float):
    """(plant, controller) of one computed-torque joint as a sampled-data loop.

    plant: double integrator, states/outputs (q [rad], qdot [rad/s]), input u [rad/s^2],
    continuous. controller: u(k) = -(Kp q(k) + KD qdot(k)) acting on the sampled state,
    a static discrete StateSpace with dt = Ts (use with the default negative feedback).
    """
    kp = positive_scalar(kp, "kp")
    kd = positive_scalar(kd, "kd")
    Ts = positive_scalar(Ts, "Ts")
    plant = control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1)),
                       states=["q", "qdot"], inputs=["u"], outputs=["q", "qdot"])
    controller = control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[kp, kd]],
                            dt=Ts, inputs=["q", "qdot"], outputs=["u"])
    return plant, controller


@dataclass(frozen=True)
class DelayedCharacteristic:
    """Delta(s, xi) = d(s) + n(s) e^{-s xi}: the exact characteristic quasi-polynomial of
    L0(s) e^{-s xi} = n(s)/d(s) e^{-s xi} in unity negative feedback (continuous, exact).

    The closed loop is stable iff every root of Delta(., xi) has a negative real part.
    """

    num: np.ndarray
    den: np.ndarray

    def __call__(self, s, xi: float):
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.den, s) + np.polyval(self.num, s) * np.exp(-s * xi)

    def ds(self, s, xi: float):
        """d Delta / d s."""
        s = np.asarray(s, dtype=complex)
        e = np.exp(-s * xi)
        return (np.polyval(np.polyder(self.den), s)
                + (np.polyval(np.polyder(self.num), s) - xi * np.polyval(self.num, s)) * e)

    def dxi(self, s, xi: float):
        """d Delta / d xi."""
        s = np.asarray(s, dtype=complex)
        return -s * np.polyval(self.num, s) * np.exp(-s * xi)

    def newton(self, s0: complex, xi: float, maxiter: int = 60, tol: float = 1e-13):
        """Newton iteration for a root near ``s0``; returns (root, converged)."""
        s = complex(s0)
        for _ in range(maxiter):
            d = complex(self.ds(s, xi))
            if d == 0:
                return s, False
            step = complex(self(s, xi)) / d
            s -= step
            if not np.isfinite(s):
                return s, False
            if abs(step) <= tol * max(1.0, abs(s)):
                return s, True
        return s, False


def delayed_characteristic(L0) -> DelayedCharacteristic:
    """The delayed characteristic equation of a loop (see :class:`DelayedCharacteristic`)."""
    num, den = _siso_tf(L0)
    return DelayedCharacteristic(num, den)


@dataclass(frozen=True)
class PadeLoop:
    """A loop with its delay replaced by the Padé approximant of ``order`` (approximation,
    continuous): ``delay`` ~ e^{-s xi}, ``open_loop`` = L0 * delay, ``closed_loop`` =
    open_loop / (1 + open_loop), ``characteristic`` = d(s) Q(s) + n(s) P(s) (coefficients,
    highest power first) with delay = P/Q."""

    xi: float
    order: int
    delay: control.TransferFunction
    open_loop: control.TransferFunction
    closed_loop: control.TransferFunction
    characteristic: np.ndarray

    def poles(self) -> np.ndarray:
        return np.roots(self.characteristic)


def pade_loop(L0, xi: float, order: int) -> PadeLoop:
    """Padé approximation (``control.pade``) of order ``order`` of the delayed loop
    L0(s) e^{-s xi}; see :class:`PadeLoop`. Approximation, continuous."""
    num, den = _siso_tf(L0)
    xi = _nonneg(xi, "xi")
    order = _order(order)
    pn, pd = control.pade(xi, order)
    pn, pd = np.asarray(pn, float), np.asarray(pd, float)
    delay = control.tf(pn, pd)
    open_loop = _as_tf(num, den) * delay
    closed_loop = control.feedback(open_loop, 1)
    char = np.polyadd(np.polymul(den, pd), np.polymul(num, pn))
    return PadeLoop(xi, order, delay, open_loop, closed_loop, char)


def _order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise ParameterError(f"order must be an integer >= 0, got {order!r}", "order")
    return int(order)


# ------------------------------------------------------ continuous: exact margin


def _self_conjugate_in_x(p: np.ndarray) -> np.ndarray:
    """|p(j w)|^2 as a polynomial in x = w^2 (highest power first)."""
    deg = p.size - 1
    p_minus = p * (-1.0) ** (deg - np.arange(p.size))        # p(-s)
    q = np.polymul(p, p_minus)                               # even in s, degree 2 deg
    even = q[::-1][0::2]                                     # coefficients of s^0, s^2, ...
    in_x = even * (-1.0) ** np.arange(even.size)             # s^2 = -x
    return in_x[::-1]


def gain_crossovers(L0) -> np.ndarray:
    """All frequencies w > 0 [rad/s] where |L0(j w)| = 1, ascending (exact up to round-off).

    Found as the positive real roots of |n(j w)|^2 - |d(j w)|^2, a polynomial in w^2,
    polished by Newton's method and verified on |L0(j w)|.
    """
    num, den = _siso_tf(L0)
    g = np.polysub(_self_conjugate_in_x(num), _self_conjugate_in_x(den))
    g = np.trim_zeros(g, "f")
    if g.size <= 1:
        return np.zeros(0)
    dg = np.polyder(g)
    out = []
    for r in np.roots(g):
        x = r.real
        if x <= 0 or abs(r.imag) > 1e-6 * max(1.0, abs(r)):
            continue
        for _ in range(8):
            d = np.polyval(dg, x)
            if d == 0:
                break
            x_new = x - np.polyval(g, x) / d
            if x_new <= 0:
                break
            x = x_new
        w = math.sqrt(x)
        mag = abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w))
        if abs(mag - 1.0) < 1e-6:
            out.append(w)
    out.sort()
    dedup: list[float] = []
    for w in out:
        if not dedup or w - dedup[-1] > 1e-9 * w:
            dedup.append(w)
    return np.array(dedup)


def _stable_poly(p: np.ndarray) -> bool:
    p = np.trim_zeros(p, "f")
    return p.size <= 1 or bool(np.all(np.roots(p).real < 0))


def continuous_delay_margin(L0) -> AnalysisFigure:
    """Exact continuous-time delay margin of L0(s) e^{-s xi} in unity negative feedback.

    The smallest xi > 0 at which a root of d(s) + n(s) e^{-s xi} reaches the imaginary axis:
    at each gain crossover w_c (|L0(j w_c)| = 1) with phase margin PM = (pi + arg L0(j w_c))
    mod 2 pi the candidate is PM / w_c; the margin is the smallest candidate. ``inf`` when
    |L0(j w)| != 1 for every w > 0 (no delay destabilises the loop); 0 when the loop is
    unstable without delay, or when |L0(j inf)| >= 1 (a neutral loop that an arbitrarily
    small delay destabilises). Exact, continuous.
    """
    num, den = _siso_tf(L0)
    name = "exact continuous delay margin"
    method = "gain crossovers of L0(jw): xi = PM / w_c, smallest over crossovers"
    if not _stable_poly(np.polyadd(den, num)):
        return AnalysisFigure(name, 0.0, True, "continuous", method,
                              detail={"note": "closed loop unstable without delay"})
    if num.size == den.size and abs(num[0] / den[0]) >= 1.0:
        return AnalysisFigure(name, 0.0, True, "continuous", method,
                              detail={"note": "|L0(j inf)| >= 1: neutral loop, any delay destabilises"})
    ws = gain_crossovers((num, den))
    crossings = []
    for w in ws:
        L = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        pm = (math.pi + math.atan2(L.imag, L.real)) % (2 * math.pi)
        crossings.append({"w_c": float(w), "phase_margin": float(pm), "xi": float(pm / w)})
    if not crossings:
        return AnalysisFigure(name, math.inf, True, "continuous", method,
                              detail={"note": "no gain crossover: |L0(jw)| < 1 for all w > 0",
                                      "crossovers": []})
    best = min(crossings, key=lambda c: c["xi"])
    return AnalysisFigure(name, best["xi"], True, "continuous", method,
                          detail={"crossovers": crossings, "w_c": best["w_c"],
                                  "phase_margin": best["phase_margin"]})


# ------------------------------------------------------ continuous: Padé and poles


def _pade_closed_loop_matrix(num, den, xi: float, order: int) -> np.ndarray:
    """State matrix of L0 in series with the Padé approximant, unity negative feedback.

    The approximant of e^{-p} (p = s xi) is realised once and scaled by 1/xi, which keeps
    the realisation well conditioned for high orders and small delays.
    """
    A1, B1, C1, D1 = ssig.tf2ss(num, den)
    if xi == 0 or order == 0:
        Ap = np.zeros((0, 0)); Bp = np.zeros((0, 1)); Cp = np.zeros((1, 0)); Dp = np.ones((1, 1))
    else:
        pn, pd = control.pade(1.0, order)
        Ap, Bp, Cp, Dp = ssig.tf2ss(pn, pd)
        Ap = Ap / xi
        Bp = Bp / xi
    n1, n2 = A1.shape[0], Ap.shape[0]
    gain = 1.0 + float((D1 @ Dp)[0, 0])
    if gain == 0:
        raise ParameterError("algebraic loop: 1 + L0(inf) P(inf) = 0", "L0")
    Ku = -np.hstack([C1, D1 @ Cp]) / gain
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[:n1, n1:] = B1 @ Cp
    A[n1:, n1:] = Ap
    Bu = np.vstack([B1 @ Dp, Bp])
    return A + Bu @ Ku


def _spectral_abscissa(A: np.ndarray) -> float:
    if A.size == 0:
        return -math.inf
    return float(np.max(np.linalg.eigvals(A).real))


def pade_delay_margin(L0, order: int, xi_max: float | None = None,
                      step: float | None = None) -> AnalysisFigure:
    """Delay margin of the loop with e^{-s xi} replaced by its Padé approximant of ``order``
    (approximation, continuous): the smallest xi at which a pole of the rational closed
    loop reaches the imaginary axis, found from the closed-loop poles (grid scan of the
    spectral abscissa, then Brent's method). Converges to :func:`continuous_delay_margin`
    as the order grows. The scan covers [0, xi_max] with ``step``; by default 3 times and
    1/200 of the exact margin.
    """
    num, den = _siso_tf(L0)
    order = _order(order)
    name = f"Padé({order}) delay margin"
    method = "poles of the Padé-approximated closed loop"
    f = lambda xi: _spectral_abscissa(_pade_closed_loop_matrix(num, den, xi, order))
    if f(0.0) >= 0:
        return AnalysisFigure(name, 0.0, False, "continuous", method,
                              detail={"note": "closed loop unstable without delay"})
    if xi_max is None or step is None:
        exact = continuous_delay_margin((num, den)).value
        if math.isinf(exact):
            return AnalysisFigure(name, math.inf, False, "continuous", method,
                                  detail={"note": "no gain crossover; the Padé approximant is all-pass"})
        xi_max = 3 * exact if xi_max is None else xi_max
        step = exact / 200 if step is None else step
    xi_max = positive_scalar(xi_max, "xi_max")
    step = positive_scalar(step, "step")
    root = first_crossing(f, 0.0, xi_max, step, level=0.0)
    if root is None:
        return AnalysisFigure(name, math.inf, False, "continuous", method,
                              detail={"searched_up_to": xi_max})
    return AnalysisFigure(name, root, False, "continuous", method, detail={"order": order})


def first_crossing(f: Callable[[float], float], lo: float, hi: float, step: float,
                    level: float, xtol: float = 1e-14) -> float | None:
    """Smallest x in (lo, hi] where f(x) - level changes sign from negative, or None."""
    prev_x = lo
    n = max(1, int(math.ceil((hi - lo) / step - 1e-9)))
    for i in range(1, n + 1):
        x = min(hi, lo + i * step)
        v = f(x) - level
        if v >= 0:
            if v == 0:
                return x
            return optimize.brentq(lambda t: f(t) - level, prev_x, x, xtol=xtol, rtol=4 * np.finfo(float).eps,
                                   maxiter=200)
        prev_x = x
    return None


def _exact_roots(num, den, xi: float, order: int) -> np.ndarray:
    """Roots of d(s) + n(s) e^{-s xi}: Padé closed-loop poles polished by Newton on the exact
    quasi-polynomial, deduplicated, sorted by decreasing real part."""
    cand = np.linalg.eigvals(_pade_closed_loop_matrix(num, den, float(xi), order))
    if xi > 0:
        char = DelayedCharacteristic(num, den)
        roots: list[complex] = []
        for s0 in cand:
            s, ok = char.newton(s0, float(xi))
            scale = abs(np.polyval(den, s)) + abs(np.polyval(num, s) * np.exp(-s * xi))
            if not ok or abs(char(s, float(xi))) > 1e-8 * max(scale, 1e-300):
                continue
            if all(abs(s - r) > 1e-7 * max(1.0, abs(s)) for r in roots):
                roots.append(s)
        cand = np.array(roots, dtype=complex)
    return cand[np.argsort(-cand.real, kind="stable")]


def continuous_poles(L0, xis, order: int = 12, refine: bool = True,
                     count: int | None = None) -> np.ndarray:
    """Closed-loop poles of L0(s) e^{-s xi} versus xi (for plotting), continuous.

    Returns a complex array of shape (len(xis), count), each row the ``count`` rightmost
    roots sorted by decreasing real part (NaN where fewer were found); ``count`` defaults
    to deg d. With ``refine=False`` these are the poles of the Padé approximation of
    ``order`` (approximation). With ``refine=True`` each Padé pole is polished by Newton's
    method on the exact quasi-polynomial d(s) + n(s) e^{-s xi}, so the returned values are
    exact roots (to round-off); the rightmost ones are complete as long as the Padé order is
    large against |s| xi of the roots of interest.
    """
    num, den = _siso_tf(L0)
    order = _order(order)
    xis = np.atleast_1d(np.asarray(xis, dtype=float))
    count = den.size - 1 if count is None else int(count)
    out = np.full((xis.size, count), np.nan + 1j * np.nan)
    for i, xi in enumerate(xis):
        if refine:
            cand = _exact_roots(num, den, float(xi), order)
        else:
            cand = np.linalg.eigvals(_pade_closed_loop_matrix(num, den, float(xi), order))
            cand = cand[np.argsort(-cand.real, kind="stable")]
        cand = cand[:count]
        out[i, :cand.size] = cand
    return out


def track_roots(L0, xis, roots0=None, order: int = 16) -> np.ndarray:
    """Follow roots of the exact quasi-polynomial d(s) + n(s) e^{-s xi} along ``xis``
    (ascending). ``roots0`` defaults to the closed-loop poles at xis[0] (exact for
    xis[0] = 0). Each step predicts with ds/dxi = -(dDelta/dxi)/(dDelta/ds) and corrects by
    Newton; where that fails or two roots merge (near a double root, e.g. a critically damped
    design) the step takes the complete root set of :func:`continuous_poles` and assigns it
    to the predictions by minimal total distance. Returns shape (len(xis), len(roots0));
    exact, continuous. Roots entering from Re s = -inf as xi grows are not followed.
    """
    num, den = _siso_tf(L0)
    char = DelayedCharacteristic(num, den)
    xis = np.atleast_1d(np.asarray(xis, dtype=float))
    if np.any(np.diff(xis) < 0):
        raise ParameterError("xis must be ascending", "xis")
    if roots0 is None:
        roots0 = (np.roots(np.polyadd(den, num)) if xis[0] == 0
                  else continuous_poles((num, den), xis[:1], order)[0])
    s = np.array(roots0, dtype=complex)
    out = np.empty((xis.size, s.size), dtype=complex)
    if xis[0] > 0:
        s = np.array([char.newton(r, xis[0])[0] for r in s])
    out[0] = s
    for i in range(1, xis.size):
        prev, xi = xis[i - 1], xis[i]
        pred = np.empty_like(s)
        for j, r in enumerate(s):
            d = complex(char.ds(r, prev))
            pred[j] = r - (xi - prev) * complex(char.dxi(r, prev)) / d if d != 0 else r
        new = np.empty_like(s)
        ok_all = True
        for j, p in enumerate(pred):
            new[j], ok = char.newton(p, xi)
            ok_all &= ok
        scale = max(1.0, float(np.max(np.abs(new)))) if new.size else 1.0
        merged = new.size > 1 and min(abs(a - b) for k, a in enumerate(new) for b in new[k + 1:]) \
            < 1e-6 * scale
        if not ok_all or merged:
            cand = _exact_roots(num, den, xi, order)
            if cand.size >= s.size:
                cost = np.abs(pred[:, None] - cand[None, :])
                rows, cols = optimize.linear_sum_assignment(cost)
                new[rows] = cand[cols]
        s = new
        out[i] = s
    return out


def exact_pole_displacement_bound(L0, alpha: float, xi_max: float | None = None,
                                  steps: int = 400) -> AnalysisFigure:
    """Exact counterpart of the seed's Eq. 8.21 (exact, continuous).

    The smallest xi at which a closed-loop pole of L0(s) e^{-s xi}, followed continuously
    from its design position s_d (xi = 0), has moved by the relative amount
    alpha = | |s_a| - |s_d| | / |s_d| (the seed's Eq. 8.20 with the exact quasi-polynomial in
    place of its first-order Taylor form 8.16). Searched on [0, xi_max] with ``steps``
    continuation steps, then Brent's method. By default xi_max is the exact continuous delay
    margin, and the result is that margin when the loop turns unstable before its poles have
    moved by alpha; with an explicit xi_max the result is ``inf`` in that case.
    """
    alpha = positive_scalar(alpha, "alpha")
    num, den = _siso_tf(L0)
    name = f"exact pole-displacement bound (alpha = {alpha:g})"
    method = "continuation of the design poles on the exact quasi-polynomial"
    margin_default = xi_max is None
    if xi_max is None:
        xi_max = continuous_delay_margin((num, den)).value
        if math.isinf(xi_max) or xi_max == 0:
            raise ParameterError("give xi_max: the loop has no finite continuous delay margin", "xi_max")
    xi_max = positive_scalar(xi_max, "xi_max")
    roots0 = np.roots(np.polyadd(den, num))
    mag0 = np.abs(roots0)
    grid = np.linspace(0.0, xi_max, int(steps) + 1)
    tr = track_roots((num, den), grid, roots0)
    disp = np.max(np.abs(np.abs(tr) - mag0) / mag0, axis=1)
    above = np.nonzero(disp >= alpha)[0]
    if above.size == 0:
        if margin_default:
            return AnalysisFigure(
                name, xi_max, True, "continuous", method,
                detail={"note": "the loop reaches instability (the exact continuous delay margin) "
                                "before its poles move by alpha", "max_displacement": float(disp.max())})
        return AnalysisFigure(name, math.inf, True, "continuous", method,
                              detail={"searched_up_to": xi_max, "max_displacement": float(disp.max())})
    i = int(above[0])
    if disp[i] == alpha or i == 0:
        return AnalysisFigure(name, float(grid[i]), True, "continuous", method)
    lo, hi, s_lo = grid[i - 1], grid[i], tr[i - 1]

    def g(x):
        r = track_roots((num, den), np.linspace(lo, x, 9), s_lo)[-1]
        return float(np.max(np.abs(np.abs(r) - mag0) / mag0)) - alpha

    xi = optimize.brentq(g, lo, hi, xtol=1e-14)
    return AnalysisFigure(name, xi, True, "continuous", method,
                          detail={"alpha": alpha})


# ------------------------------------------------------ sampled-data


@dataclass(frozen=True)
class FractionalDelayModel:
    """Exact ZOH discretisation of a continuous plant whose input is delayed by ``delay``.

    delay = whole * Ts + frac, 0 <= frac < Ts. The plant state obeys
    x(k+1) = Phi x(k) + Gamma0 u(k - whole) + Gamma1 u(k - whole - 1) (seed Eq. 8.6, 8.7),
    y(k) = C x(k) (+ D u(k) when delay = 0). ``system`` is the augmented python-control
    StateSpace (dt = Ts) with states [x, u(k-1), ..., u(k-whole-1)] (the last block only
    when frac > 0), input u(k) and output y(k). Exact, sampled-data.
    """

    Ts: float
    delay: float
    whole: int
    frac: float
    Phi: np.ndarray
    Gamma0: np.ndarray
    Gamma1: np.ndarray
    C: np.ndarray
    D: np.ndarray
    system: control.StateSpace


from .matrix_exp import PADE8, expm, zoh_integral as _zoh_integral  # noqa: E402,F401  (re-exported)


def _split_delay(delay: float, Ts: float) -> tuple[int, float]:
    r = delay / Ts
    k = round(r)
    if abs(r - k) <= 1e-9 * max(1.0, abs(r)):
        return int(k), 0.0
    m = int(math.floor(r))
    return m, delay - m * Ts


def _gammas(A, B, Ts, frac):
    E0, G0 = _zoh_integral(A, B, Ts - frac)
    if frac > 0:
        Et, Gt = _zoh_integral(A, B, frac)
        return E0 @ Et, G0, E0 @ Gt           # e^{A Ts} = e^{A (Ts - tau)} e^{A tau}
    return E0, G0, np.zeros_like(G0)


def _plant_matrices(plant, name="plant"):
    if isinstance(plant, control.TransferFunction):
        plant = control.ss(plant)
    if not isinstance(plant, control.StateSpace):
        raise ParameterError(f"{name} must be a python-control StateSpace or TransferFunction, "
                             f"got {type(plant).__name__}", name)
    if not plant.isctime(strict=True):
        raise ParameterError(f"{name} must be continuous-time (dt = 0), got dt = {plant.dt}", name)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (plant.A, plant.B, plant.C, plant.D))
    return A, B, C, D


def _augmented(A, B, C, D, Ts, delay):
    """Augmented matrices (Aa, Ba, Ca, Da, whole, frac, Phi, G0, G1)."""
    n, nu = B.shape
    whole, frac = _split_delay(delay, Ts)
    Phi, G0, G1 = _gammas(A, B, Ts, frac)
    nd = whole + (1 if frac > 0 else 0)
    N = n + nd * nu
    Aa = np.zeros((N, N))
    Ba = np.zeros((N, nu))
    Aa[:n, :n] = Phi
    blk = lambda i: slice(n + (i - 1) * nu, n + i * nu)       # block holding u(k - i)
    if whole == 0:
        Ba[:n] = G0
    else:
        Aa[:n, blk(whole)] = G0
    if frac > 0:
        Aa[:n, blk(whole + 1)] = G1
    if nd >= 1:
        Ba[blk(1)] = np.eye(nu)
        for i in range(1, nd):
            Aa[blk(i + 1), blk(i)] = np.eye(nu)
    Ca = np.hstack([C, np.zeros((C.shape[0], nd * nu))])
    Da = D.copy() if nd == 0 else np.zeros_like(D)
    return Aa, Ba, Ca, Da, whole, frac, Phi, G0, G1


def fractional_delay_c2d(plant, Ts: float, delay: float = 0.0) -> FractionalDelayModel:
    """Exact ZOH discretisation of ``plant`` (continuous) with an input delay ``delay`` >= 0
    (any real value, also beyond Ts). See :class:`FractionalDelayModel`. With delay = 0 it
    equals ``control.c2d(plant, Ts, 'zoh')``; with delay = Ts that model with one sample of
    input delay. For G(s) = e^{-1.5 s}/(1 + s), Ts = 1, pass delay = 1.5 + xi to obtain the
    seed's Eq. 8.6 (xi = 0.6) and 8.7 (xi = 0.3). Exact, sampled-data.
    """
    Ts = positive_scalar(Ts, "Ts")
    delay = _nonneg(delay, "delay")
    A, B, C, D = _plant_matrices(plant)
    if delay > 0 and np.any(D != 0):
        raise ParameterError("plant must be strictly proper (D = 0) when its input is delayed: "
                             "the sampled output would see the input switch at the sample", "plant")
    Aa, Ba, Ca, Da, whole, frac, Phi, G0, G1 = _augmented(A, B, C, D, Ts, delay)
    nu = B.shape[1]
    names = {}
    if isinstance(plant, control.StateSpace):
        nd = (Aa.shape[0] - A.shape[0]) // max(nu, 1)
        states = list(plant.state_labels) + [f"{u}[k-{i}]" for i in range(1, nd + 1)
                                             for u in plant.input_labels]
        names = dict(states=states, inputs=list(plant.input_labels), outputs=list(plant.output_labels))
    system = control.ss(Aa, Ba, Ca, Da, dt=Ts, **names)
    return FractionalDelayModel(Ts, delay, whole, frac, Phi, G0, G1, C, D, system)


def _controller_matrices(controller, Ts: float | None, ny: int, nu: int):
    """(Ac, Bc, Cc, Dc, Ts) of a discrete controller (StateSpace/TF with dt) or a static gain."""
    if isinstance(controller, control.TransferFunction):
        controller = control.ss(controller)
    if isinstance(controller, control.StateSpace):
        if controller.isctime(strict=True):
            raise ParameterError("controller must be discrete-time (dt = Ts), got a continuous system",
                                 "controller")
        dt = controller.dt
        if dt is True or dt is None:
            if Ts is None:
                raise ParameterError("Ts is required: the controller's sample time is unspecified", "Ts")
        else:
            if Ts is not None and abs(float(dt) - Ts) > 1e-12 * Ts:
                raise ParameterError(f"controller dt = {dt} differs from Ts = {Ts}", "Ts")
            Ts = float(dt)
        Ac, Bc, Cc, Dc = (np.asarray(M, dtype=float) for M in
                          (controller.A, controller.B, controller.C, controller.D))
    else:
        Dc = np.atleast_2d(np.asarray(controller, dtype=float))
        if Ts is None:
            raise ParameterError("Ts is required with a static-gain controller", "Ts")
        Ac = np.zeros((0, 0)); Bc = np.zeros((0, Dc.shape[1])); Cc = np.zeros((Dc.shape[0], 0))
    if Dc.shape != (nu, ny):
        raise ParameterError(f"controller must map the plant's {ny} outputs to its {nu} inputs, "
                             f"got {Dc.shape[1]} inputs and {Dc.shape[0]} outputs", "controller")
    return Ac, Bc, Cc, Dc, positive_scalar(Ts, "Ts")


class _SampledLoop:
    """Plant + discrete controller; builds the closed-loop matrix for any delay."""

    def __init__(self, plant, controller, Ts, sign):
        self.A, self.B, self.C, self.D = _plant_matrices(plant)
        if np.any(self.D != 0):
            raise ParameterError("plant must be strictly proper (D = 0) for a sampled loop", "plant")
        ny, nu = self.C.shape[0], self.B.shape[1]
        self.Ac, self.Bc, self.Cc, self.Dc, self.Ts = _controller_matrices(controller, Ts, ny, nu)
        if sign not in (1, -1):
            raise ParameterError(f"sign must be -1 (negative feedback) or +1, got {sign!r}", "sign")
        self.sign = float(sign)

    def matrices(self, delay: float):
        Aa, Ba, Ca, _, whole, frac, *_ = _augmented(self.A, self.B, self.C, self.D, self.Ts, delay)
        s = self.sign
        N, nc = Aa.shape[0], self.Ac.shape[0]
        # u(k) = s (Cc xc + Dc y(k)), y(k) = Ca z(k); xc(k+1) = Ac xc + Bc y(k)
        Acl = np.zeros((N + nc, N + nc))
        Acl[:N, :N] = Aa + s * Ba @ self.Dc @ Ca
        Acl[:N, N:] = s * Ba @ self.Cc
        Acl[N:, :N] = self.Bc @ Ca
        Acl[N:, N:] = self.Ac
        Bcl = np.vstack([Ba, np.zeros((nc, Ba.shape[1]))])
        Ccl = np.hstack([Ca, np.zeros((Ca.shape[0], nc))])
        return Acl, Bcl, Ccl, whole, frac

    def rho(self, delay: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.matrices(delay)[0]))))


def sampled_closed_loop(plant, controller, delay: float, Ts: float | None = None,
                        sign: int = -1) -> control.StateSpace:
    """Exact sampled-data closed loop (dt = Ts) at computing delay ``delay`` >= 0.

    ``plant`` continuous (D = 0), ``controller`` discrete (StateSpace/TF with dt = Ts, or a
    static gain matrix with ``Ts`` given), connected as u(k) = sign * controller(y(k)) with
    y(k) = C x(kTs); u(k) reaches the plant at kTs + delay through a zero-order hold.
    Returned StateSpace: states [plant x, delayed inputs, controller xc], input v added to
    u(k), output y(k). Exact, sampled-data.
    """
    loop = _SampledLoop(plant, controller, Ts, sign)
    Acl, Bcl, Ccl, _, _ = loop.matrices(_nonneg(delay, "delay"))
    return control.ss(Acl, Bcl, Ccl, np.zeros((Ccl.shape[0], Bcl.shape[1])), dt=loop.Ts)


def sampled_spectral_radius(plant, controller, delay: float, Ts: float | None = None,
                            sign: int = -1) -> float:
    """Spectral radius of :func:`sampled_closed_loop` (stable iff < 1). Exact, sampled-data."""
    return _SampledLoop(plant, controller, Ts, sign).rho(_nonneg(delay, "delay"))


def sampled_delay_margin(plant, controller, Ts: float | None = None, xi_max: float | None = None,
                         step: float | None = None, sign: int = -1) -> AnalysisFigure:
    """Exact sampled-data delay margin: the smallest computing delay xi >= 0 at which the
    spectral radius of the exact augmented closed loop (:func:`sampled_closed_loop`) reaches 1.

    xi is scanned on [0, xi_max] (default 20 Ts) with ``step`` (default Ts/25) to find the
    first crossing, which Brent's method then locates; beyond Ts the model carries extra
    delay states (loss of whole samples). ``inf`` (with ``searched_up_to``) when the loop is
    stable on the whole range, 0 when it is unstable without delay. Exact, sampled-data
    (a crossing that enters and leaves between two grid points would be missed).
    """
    loop = _SampledLoop(plant, controller, Ts, sign)
    Ts = loop.Ts
    name = "exact sampled-data delay margin"
    method = f"spectral radius of the exact ZOH model with fractional delay, Ts = {Ts:g} s"
    xi_max = 20 * Ts if xi_max is None else positive_scalar(xi_max, "xi_max")
    step = Ts / 25 if step is None else positive_scalar(step, "step")
    rho0 = loop.rho(0.0)
    if rho0 >= 1:
        return AnalysisFigure(name, 0.0, True, "sampled-data", method,
                              detail={"note": "closed loop unstable without delay", "rho0": rho0, "Ts": Ts})
    xi = first_crossing(loop.rho, 0.0, xi_max, step, level=1.0, xtol=1e-13 * max(Ts, 1e-300))
    if xi is None:
        return AnalysisFigure(name, math.inf, True, "sampled-data", method,
                              detail={"searched_up_to": xi_max, "Ts": Ts, "rho0": rho0})
    Acl, _, _, whole, frac = loop.matrices(xi)
    eig = np.linalg.eigvals(Acl)
    z = complex(eig[np.argmax(np.abs(eig))])
    return AnalysisFigure(name, float(xi), True, "sampled-data", method,
                          detail={"Ts": Ts, "whole_samples": whole, "fraction": frac,
                                  "samples": xi / Ts, "critical_eigenvalue": z,
                                  "critical_frequency": abs(math.atan2(z.imag, z.real)) / Ts,
                                  "rho0": rho0})


def sampled_poles(plant, controller, xis, Ts: float | None = None, sign: int = -1) -> np.ndarray:
    """Eigenvalues (z-plane) of the exact sampled-data closed loop versus delay, for plotting.

    Shape (len(xis), N) with N the largest state dimension over ``xis`` (it grows by the
    input size per whole sample of delay); each row sorted by decreasing modulus, padded with
    NaN. Exact, sampled-data.
    """
    loop = _SampledLoop(plant, controller, Ts, sign)
    xis = np.atleast_1d(np.asarray(xis, dtype=float))
    rows = []
    for xi in xis:
        e = np.linalg.eigvals(loop.matrices(_nonneg(xi, "xis"))[0])
        rows.append(e[np.argsort(-np.abs(e), kind="stable")])
    width = max(r.size for r in rows) if rows else 0
    out = np.full((xis.size, width), np.nan + 1j * np.nan)
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out
