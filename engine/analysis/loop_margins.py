"""Stability margins of a linearised loop (:class:`~.linearize.LinearLoop`).

Every figure is an :class:`~.delay_margins.AnalysisFigure` saying whether it is exact or an
approximation, continuous or sampled-data, and how it was computed:

* ``sampled``: exact sampled-data delay margin -- the smallest delay xi of the break element at
  which the spectral radius of the exact closed loop (exact ZOH of the continuous part over the
  base tick, the delayed signal switching at xi inside the tick: the modified z-transform,
  Eq. 8.6/8.7 generalised; multirate through the period's monodromy matrix) reaches 1. For a
  MIMO element all channels carry the same delay and the whole closed loop is tested (the
  determinant condition det(I + L) = 0, not loop-at-a-time);
* ``continuous``: delay margin of the continuous open loop L(s) = -G_c(s) (discrete blocks by
  their Tustin equivalents; exact for static discrete blocks, an approximation otherwise):
  SISO by the exact gain-crossover method, MIMO by the determinant condition on the
  characteristic loci of L(jw) (unit-modulus eigenvalues; exact up to the frequency grid);
* ``gain_margin``, ``phase_margin``: ``control.stability_margins`` of the discrete open loop
  -G(z) without delay (SISO; MIMO loop-at-a-time, each channel with the others closed, the
  smallest reported);
* ``pade2``: Padé(2) margin of the continuous loop (SISO and decoupled loops; approximation);
* ``first_order``, ``displacement``, ``displacement_literal``, ``displacement_exact``: the seed's
  bounds Eq. 8.17/8.21 (approximations) and the exact pole-displacement bound, only when their
  assumption holds: the continuous open loop is a set of decoupled double integrators under PD,
  L(s) = diag((KD_i s + Kp_i)/s^2) (tested numerically on the linearised loop). Otherwise they
  are absent and ``detail['seed_bounds']`` of ``continuous`` says why.
"""
from __future__ import annotations

import math

import control
import numpy as np

from .delay_margins import (
    AnalysisFigure,
    first_crossing,
    continuous_delay_margin,
    exact_pole_displacement_bound,
    pade_delay_margin,
)

__all__ = ["loop_figures", "sampled_margin", "continuous_margin", "gain_phase_margins",
           "computed_torque_gains", "frequency_response"]


def frequency_response(G: control.StateSpace, s: complex) -> np.ndarray:
    """G(s) = C (sI - A)^{-1} B + D as a complex matrix (continuous G)."""
    A, B, C, D = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C, G.D))
    if A.size == 0:
        return D.astype(complex)
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


def sampled_margin(loop, xi_max: float | None = None, step: float | None = None) -> AnalysisFigure:
    """Exact sampled-data delay margin of ``loop`` (see the module docstring)."""
    Ts = loop.Ts
    name = "exact sampled-data delay margin"
    mimo = loop.nv > 1
    method = (f"spectral radius of the exact ZOH model (base tick {loop.h * 1e3:g} ms, fractional delay"
              + (f", period {loop.P} ticks, monodromy matrix" if loop.P > 1 else "")
              + (", all channels delayed together: determinant condition" if mimo else "") + ")")
    xi_max = 20 * Ts if xi_max is None else float(xi_max)
    step = Ts / 25 if step is None else float(step)
    rho0 = loop.rho(0.0)
    if rho0 >= 1:
        return AnalysisFigure(name, 0.0, True, "sampled-data", method,
                              detail={"note": "closed loop unstable without delay", "rho0": rho0, "Ts": Ts})
    xi = first_crossing(loop.rho, 0.0, xi_max, step, level=1.0, xtol=1e-13 * Ts)
    if xi is None:
        return AnalysisFigure(name, math.inf, True, "sampled-data", method,
                              detail={"searched_up_to": xi_max, "Ts": Ts, "rho0": rho0})
    ev = loop.poles(xi)
    z = complex(ev[np.argmax(np.abs(ev))])
    whole = int(math.floor(xi / Ts + 1e-12))
    return AnalysisFigure(name, float(xi), True, "sampled-data", method,
                          detail={"Ts": Ts, "whole_samples": whole, "fraction": xi - whole * Ts,
                                  "samples": xi / Ts, "critical_eigenvalue": z,
                                  "critical_frequency": abs(math.atan2(z.imag, z.real)) / Ts, "rho0": rho0})


def tf_coeffs(L: control.StateSpace):
    """(num, den) of a SISO continuous system without its fixed (uncontrollable or
    unobservable) modes, which would cancel between them."""
    from .linearize import fixed_modes

    fixed = fixed_modes(L.A, L.B, L.C) if L.nstates else np.zeros(0)
    tf = control.ss2tf(L)
    num = np.asarray(tf.num[0][0], float)
    den = np.asarray(tf.den[0][0], float)
    for f in fixed:
        root = [1.0, -f.real] if abs(f.imag) < 1e-9 * max(1.0, abs(f)) else None
        if root is None:
            if f.imag < 0:
                continue            # the pair is divided out with its conjugate
            root = [1.0, -2 * f.real, abs(f) ** 2]
        qd, rd = np.polydiv(den, root)
        qn, rn = np.polydiv(num, root)
        if np.max(np.abs(rd), initial=0) <= 1e-8 * np.max(np.abs(den)) and \
                np.max(np.abs(rn), initial=0) <= 1e-8 * max(np.max(np.abs(num)), 1e-300):
            den, num = qd, qn
    for c in (num, den):
        c[np.abs(c) < 1e-12 * max(np.max(np.abs(c)), 1e-300)] = 0.0
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    return (num if num.size else np.zeros(1)), den


def computed_torque_gains(Lc: control.StateSpace, tol: float = 1e-7):
    """(kp, kd) per channel when the continuous open loop is L(s) = diag((kd s + kp)/s^2) with
    kp, kd > 0 (the seed's computed-torque assumption), else None."""
    if Lc is None or Lc.ninputs != Lc.noutputs:
        return None
    m = Lc.ninputs
    pts = [0.37 + 1.1j, 1.9 + 0.3j, 0.7 + 4.2j, 3.1 + 2.5j]
    try:
        Ms = [s ** 2 * frequency_response(Lc, s) for s in pts]
    except np.linalg.LinAlgError:
        return None
    kp, kd = np.zeros(m), np.zeros(m)
    for i in range(m):
        a, b = Ms[0][i, i], Ms[1][i, i]
        kd_i = (a - b) / (pts[0] - pts[1])
        kp_i = a - kd_i * pts[0]
        scale = abs(kp_i) + abs(kd_i)
        if scale == 0 or abs(kd_i.imag) > tol * scale or abs(kp_i.imag) > tol * scale:
            return None
        kp[i], kd[i] = kp_i.real, kd_i.real
    for s, M in zip(pts, Ms):
        ref = np.diag(kd * s + kp)
        if np.max(np.abs(M - ref)) > tol * (1 + np.max(np.abs(ref))):
            return None
    if np.any(kp <= 0) or np.any(kd <= 0):
        return None
    return kp, kd


def _char_loci_margin(L: control.StateSpace) -> AnalysisFigure:
    """Continuous delay margin of a MIMO loop with one delay on all channels: the smallest
    xi = ((pi + arg lambda) mod 2 pi)/w over the frequencies where an eigenvalue lambda of L(jw)
    has modulus 1 (det(I + L(jw) e^{-jw xi}) = 0)."""
    name = "continuous delay margin"
    method = "determinant condition: characteristic loci of L(jw) on a log grid, crossings refined"
    from .linearize import fixed_modes, remove_modes

    A = np.asarray(L.A, float)
    cl = control.feedback(L, np.eye(L.ninputs))
    ev = remove_modes(np.linalg.eigvals(np.asarray(cl.A, float)), fixed_modes(L.A, L.B, L.C)) if cl.nstates \
        else np.zeros(0)
    if ev.size and np.max(ev.real) >= 0:
        return AnalysisFigure(name, 0.0, True, "continuous", method, detail={"note": "closed loop unstable without delay"})
    mags = np.abs(np.linalg.eigvals(A)) if A.size else np.zeros(0)
    mags = mags[mags > 0]
    lo = 1e-3 * (mags.min() if mags.size else 1.0)
    hi = 1e3 * (mags.max() if mags.size else 1.0)
    ws = np.logspace(math.log10(lo), math.log10(hi), 4000)

    def count(w):
        return int(np.sum(np.abs(np.linalg.eigvals(frequency_response(L, 1j * w))) > 1.0))

    c = [count(w) for w in ws]
    cands = []
    for i in range(1, ws.size):
        if c[i] != c[i - 1]:
            a, b = ws[i - 1], ws[i]
            ca_ = c[i - 1]
            for _ in range(60):
                mid = math.sqrt(a * b)
                if count(mid) == ca_:
                    a = mid
                else:
                    b = mid
            w = math.sqrt(a * b)
            lam = np.linalg.eigvals(frequency_response(L, 1j * w))
            j = int(np.argmin(np.abs(np.abs(lam) - 1)))
            pm = (math.pi + math.atan2(lam[j].imag, lam[j].real)) % (2 * math.pi)
            cands.append({"w_c": w, "phase_margin": pm, "xi": pm / w})
    if not cands:
        return AnalysisFigure(name, math.inf, True, "continuous", method,
                              detail={"note": "no eigenvalue of L(jw) reaches modulus 1", "searched": [lo, hi]})
    best = min(cands, key=lambda d: d["xi"])
    return AnalysisFigure(name, best["xi"], True, "continuous", method, detail={"crossovers": cands, **best})


def continuous_margin(loop):
    """(figure, L_c, seed gains): the continuous delay margin of the loop (see the module
    docstring), the continuous open loop L_c = -G_c (None without a Tustin equivalent) and
    the computed-torque gains (kp, kd) when the seed's assumption holds (else None)."""
    Gc, exact = loop.continuous_open_loop()
    if Gc is None:
        return (AnalysisFigure("continuous delay margin", math.nan, False, "continuous",
                               "no continuous equivalent: a discrete block has a pole at z = -1"), None, None)
    Lc = -Gc
    ct = computed_torque_gains(Lc)
    how = ("discrete blocks static: the sampling ignored" if exact else
           "discrete blocks by their Tustin equivalents")
    if ct is not None:
        kp, kd = ct
        figs = [continuous_delay_margin(control.tf([b, a], [1.0, 0.0, 0.0])) for a, b in zip(kp, kd)]
        i = int(np.argmin([f.value for f in figs]))
        f = figs[i]
        detail = dict(f.detail, per_channel=[g.value for g in figs], critical_channel=i)
        fig = AnalysisFigure("exact continuous delay margin" if exact else "continuous delay margin", f.value, exact,
                             "continuous", f"{f.method}; decoupled channels (L diagonal), min over channels; {how}",
                             detail=detail)
        return fig, Lc, ct
    if Lc.ninputs == 1:
        num, den = tf_coeffs(Lc)
        f = continuous_delay_margin((num, den))
        fig = AnalysisFigure("exact continuous delay margin" if exact else "continuous delay margin", f.value, exact,
                             "continuous", f"{f.method}; {how}", detail=dict(f.detail))
        return fig, Lc, None
    f = _char_loci_margin(Lc)
    return (AnalysisFigure(f.name, f.value, exact, "continuous", f"{f.method}; {how}", detail=dict(f.detail)),
            Lc, None)


def _siso_margins(L):
    """(upper gain margin, phase margin, its phase crossover, gain crossover, lower gain margin):
    the upper gain margin is the smallest factor > 1 and the lower one the largest factor < 1
    at a phase crossover (a conditionally stable loop has both); inf / 0 when there is none."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gms, pms, sms, wpcs, wgcs, wms = control.stability_margins(L, returnall=True)
    gms, wpcs = list(np.atleast_1d(gms).astype(float)), list(np.atleast_1d(wpcs).astype(float))
    pms, wgcs = np.atleast_1d(pms).astype(float), np.atleast_1d(wgcs).astype(float)
    if L.isdtime(strict=True):
        # python-control misses phase crossovers at z = 1 and at the Nyquist frequency z = -1
        for zz, w in ((-1.0, math.pi / L.dt), (1.0, 0.0)):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    v = complex(L(zz))
            except (ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError):
                continue
            if np.isfinite(v) and v.real < 0 and abs(v.imag) <= 1e-9 * abs(v) and \
                    not any(abs(g - (-1 / v.real)) <= 1e-9 * abs(g) for g in gms):
                gms.append(-1.0 / v.real)
                wpcs.append(w)
    up = [(g, w) for g, w in zip(gms, wpcs) if g > 1]
    low = [(g, w) for g, w in zip(gms, wpcs) if g < 1]
    gu, wu = min(up) if up else (math.inf, math.nan)
    gl = max(low)[0] if low else 0.0
    if pms.size:
        j = int(np.argmin(np.abs(pms)))
        pm, wg = float(pms[j]), float(wgcs[j])
    else:
        pm, wg = math.inf, math.nan
    return float(gu), pm, float(wu), wg, float(gl)


def gain_phase_margins(loop) -> tuple[AnalysisFigure, AnalysisFigure] | None:
    """Gain and phase margins of the discrete open loop -G(z) without delay
    (``control.stability_margins``); None for a periodic loop with several element samples
    per period (lifted, no single loop transfer function)."""
    G = loop.discrete_open_loop()
    if G.ninputs != loop.nv:
        return None
    L = -G
    Ts = G.dt
    if L.ninputs == 1:
        rows = [(0,) + _siso_margins(L)]
        how = "control.stability_margins of the discrete open loop -G(z)"
    else:
        rows = []
        m = L.ninputs
        for i in range(m):
            K = np.eye(m)
            K[i, i] = 0.0
            closed = control.feedback(G, K, sign=1)     # the other channels closed (v = u_c)
            Li = -closed[i, i]
            rows.append((i,) + _siso_margins(Li))
        how = "loop-at-a-time: each channel of -G(z) with the other channels closed, smallest over channels"
    gi = min(rows, key=lambda r: r[1] if np.isfinite(r[1]) else math.inf)
    pi_ = min(rows, key=lambda r: r[2] if np.isfinite(r[2]) else math.inf)
    gm = AnalysisFigure("gain margin", gi[1], True, "sampled-data", how + "; the smallest gain increase that "
                        "destabilises (lower margin in detail)", unit="",
                        detail={"phase_crossover": gi[3], "channel": gi[0], "per_channel": [r[1] for r in rows],
                                "lower": gi[5], "dt": Ts})
    pm = AnalysisFigure("phase margin", pi_[2], True, "sampled-data", how, unit="deg",
                        detail={"gain_crossover": pi_[4], "channel": pi_[0], "per_channel": [r[2] for r in rows],
                                "dt": Ts})
    return gm, pm


def loop_figures(loop, alpha: float | None = None, xi_max: float | None = None,
                 step: float | None = None) -> dict:
    """Every margin of ``loop`` (keys in the module docstring)."""
    from .computing_delay import min_over_joints, first_order_bound, pole_displacement_bound

    out: dict = {"sampled": sampled_margin(loop, xi_max, step)}
    cont, Lc, ct = continuous_margin(loop)
    out["continuous"] = cont
    gp = gain_phase_margins(loop)
    if gp is not None:
        out["gain_margin"], out["phase_margin"] = gp
    if ct is not None:
        kp, kd = ct
        pairs = list(dict.fromkeys(zip(np.round(kp, 12).tolist(), np.round(kd, 12).tolist())))
        kp_u = np.array([a for a, _ in pairs]); kd_u = np.array([b for _, b in pairs])
        out["first_order"] = first_order_bound(kp_u, kd_u)
        out["pade2"] = min_over_joints([pade_delay_margin(control.tf([b, a], [1.0, 0.0, 0.0]), 2)
                                         for a, b in pairs])
        if alpha is not None:
            out["displacement"] = pole_displacement_bound(kp_u, kd_u, alpha, "corrected")
            out["displacement_literal"] = pole_displacement_bound(kp_u, kd_u, alpha, "literal")
            out["displacement_exact"] = min_over_joints(
                [exact_pole_displacement_bound(control.tf([b, a], [1.0, 0.0, 0.0]), alpha) for a, b in pairs])
        loop.seed_model = {"kp": kp, "kd": kd, "holds": True}
    else:
        if Lc is not None and Lc.ninputs == 1:
            try:
                out["pade2"] = pade_delay_margin(tf_coeffs(Lc), 2)
            except Exception:  # noqa: BLE001 - a loop the Padé scan cannot handle: no figure
                pass
        loop.seed_model = {"holds": False,
                             "why": "the linearised loop is not a set of decoupled double integrators under PD "
                                    "(L(s) = diag((KD s + Kp)/s^2)), which Eq. 8.17 and 8.21 assume"}
    return out
