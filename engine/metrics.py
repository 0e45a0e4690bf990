"""Metrics over sample windows, like the seed's tables.

Kinds (e = signal - reference, or the signal itself without a reference):
``rmse`` sqrt(mean e^2), ``mean_square`` mean e^2 (the cost J of Eq. 8.24 over a window),
``max_abs`` max |e|, ``mean`` mean e, ``final`` e at the last sample of the window.
Windows are half-open [start, stop) in seconds (``unit: s``) or in samples (``unit: samples``)
counted at the metric's ``sample_time`` (default: the base tick). A vector signal gives one
value per element.
"""
from __future__ import annotations

import numpy as np

from .errors import SimulationError


def window_mask(t: np.ndarray, h: float, start, stop, unit: str, sample_time: float | None) -> np.ndarray:
    ts = sample_time or h
    idx = np.rint(t / ts)
    on_grid = np.abs(t - idx * ts) <= 1e-9 * max(1.0, ts)
    if unit == "samples":
        lo = -np.inf if start is None else start
        hi = np.inf if stop is None else stop
        return on_grid & (idx >= lo) & (idx < hi)
    eps = 1e-9 * max(1.0, h)
    lo = -np.inf if start is None else start - eps
    hi = np.inf if stop is None else stop - eps
    return on_grid & (t >= lo) & (t < hi)


def metric_value(kind: str, e: np.ndarray):
    if e.shape[0] == 0:
        return float("nan")
    if kind == "rmse":
        v = np.sqrt(np.mean(e ** 2, axis=0))
    elif kind == "mean_square":
        v = np.mean(e ** 2, axis=0)
    elif kind == "max_abs":
        v = np.max(np.abs(e), axis=0)
    elif kind == "mean":
        v = np.mean(e, axis=0)
    elif kind == "final":
        v = e[-1]
    else:  # pragma: no cover - rejected by the loader
        raise ValueError(kind)
    v = np.atleast_1d(v).astype(float)
    return float(v[0]) if v.size == 1 else v.tolist()


def compute_metrics(diagram, results) -> dict:
    """``{metric name: value or [value per window]}`` for every metric of the diagram."""
    out = {}
    h = results.info.get("base_tick_s", results.t[1] - results.t[0] if results.t.size > 1 else 1.0)
    for m in diagram.metrics:
        try:
            s = results[str(m.signal)]
            r = results[str(m.reference)] if m.reference is not None else 0.0
        except KeyError as exc:
            raise SimulationError(f"metric '{m.name}': {exc.args[0]}") from None
        if m.reference is not None and np.shape(r)[1] != s.shape[1]:
            if np.shape(r)[1] == 1 or s.shape[1] == 1:
                pass  # broadcast a scalar against a vector
            else:
                raise SimulationError(f"metric '{m.name}': signal and reference sizes differ")
        e = s - r
        values = []
        for start, stop in m.windows:
            mask = window_mask(results.t, h, start, stop, m.unit, m.sample_time)
            if not mask.any():
                where = "" if start is None else f" window [{start:g}, {stop:g}) {m.unit}"
                results.info.setdefault("notes", []).append(
                    f"metric '{m.name}'{where} holds no sample of this run: its value is nan")
            values.append(metric_value(m.kind, e[mask]))
        out[m.name] = values[0] if len(values) == 1 else values
    return out
