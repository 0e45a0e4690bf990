"""Metrics over sample windows, like the seed's tables, and step-response figures.

This module is the single source of the metric kinds (:data:`METRIC_KINDS`) and of the extra
keys some kinds take (:data:`METRIC_PARAMS`); the diagram reader and the schema take them from
here.

A metric reads the logged samples of ``signal`` (and of ``reference``, when given) in each
window. Windows are half-open [start, stop) in seconds (``unit: s``) or in samples
(``unit: samples``) counted at the metric's ``sample_time`` (default: the base tick h); no
window: the whole run. A vector signal gives one value per element.

Kinds over the error e = signal - reference (or the signal itself without a reference):

* ``rmse`` sqrt(mean e^2); ``mean_square`` mean e^2 (the cost J of Eq. 8.24 over a window);
  ``max_abs`` max |e|; ``mean`` mean e; ``final`` e at the last sample of the window.
* ``iae`` integral of |e| dt, ``ise`` integral of e^2 dt [unit of e (squared) times s], over
  the window's samples t_0 < ... < t_N by the ``rule``: ``trapezoid`` (default) integrates the
  piecewise-linear interpolation of the samples over [t_0, t_N] (error <= (t_N - t_0) dt^2 / 12
  max|f''| for a smooth integrand f); ``hold`` sums f(t_i) ts with ts the sample spacing, each
  sample held for one sample interval, i.e. the integral over [t_0, t_N + ts) -- exact for a
  signal held between samples (a discrete block's output).

Step-response kinds: the window is the step response, starting at its first sample t_0 (the
instant of the step: give the window's start as the step time). The initial value y_0 is the
signal at t_0; the final value y_f is the reference at the window's last sample when a
``reference`` is given (the set-point), else the signal at the window's last sample. With the
step size D = y_f - y_0 and s = sign(D), all on the logged samples (no interpolation between
them, so times are resolved to the sample spacing):

* ``overshoot`` [%]: 100 max(0, max_t s (y(t) - y_f)) / |D|;
* ``settling_time`` [s]: t_s - t_0, t_s the first sample after which every sample of the window
  satisfies |y - y_f| < ``band`` |D| (default band 0.02, i.e. 2 %); 0 if all do, nan if the last
  sample does not;
* ``rise_time`` [s]: from the first sample with s (y - y_0 - r_lo D) >= 0 to the first with
  s (y - y_0 - r_hi D) >= 0, ``rise: [r_lo, r_hi]`` (default [0.1, 0.9]); nan if never reached.

With y_0 = 0 these are the definitions of ``control.step_info`` (python-control), which takes
the initial value as 0 and the final value as the DC gain or the last sample.

How metrics are written (``metrics.json`` of a run, and the metric columns of a sweep's table):
one *record* per value, see :func:`metric_records`::

    {"metric": "rmse_y", "kind": "rmse", "column": "rmse_y@1", "value": 0.12, "unit": "degC",
     "window": [1000, 2000], "window_unit": "samples", "element": null,
     "signal": "boiler.y", "reference": "setpoint.y"}

``value`` is a number or ``null`` (NaN: e.g. a window holding no sample); ``unit`` is the
value's unit (:func:`value_unit`: the error's unit, squared for ``mean_square``, times s for
the integrals, ``%`` and ``s`` for the step-response kinds; "" when the signal declares none);
``window`` is ``[start, stop)`` in ``window_unit`` or ``null`` for the whole run; ``element``
is the 0-based element of a vector signal or ``null`` for a signal of size 1. ``column``
names the value as a table column (:func:`metric_column`): ``name``, ``name[i]`` for element
i, ``name@k`` for window k of a metric with several windows, ``name@k[i]`` for both.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SimulationError

WINDOW_KINDS = ("rmse", "mean_square", "max_abs", "mean", "final")
INTEGRAL_KINDS = ("iae", "ise")
STEP_KINDS = ("overshoot", "settling_time", "rise_time")
METRIC_KINDS = WINDOW_KINDS + INTEGRAL_KINDS + STEP_KINDS
RULES = ("trapezoid", "hold")


@dataclass(frozen=True)
class MetricParam:
    """An extra key of a metric entry: the kinds that take it, its default, a JSON Schema of its
    value (for ``coordsim schema``) and its documentation."""

    name: str
    kinds: tuple
    default: Any
    schema: dict
    doc: str


METRIC_PARAMS: dict[str, MetricParam] = {p.name: p for p in (
    MetricParam("band", ("settling_time",), 0.02,
                {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1},
                "settling_time: the band, a fraction of the step size (default 0.02: 2 %)"),
    MetricParam("rise", ("rise_time",), (0.1, 0.9),
                {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
                "rise_time: the two fractions of the step between which the rise is timed (default [0.1, 0.9])"),
    MetricParam("rule", INTEGRAL_KINDS, "trapezoid", {"enum": list(RULES)},
                "iae/ise: trapezoid (samples joined linearly) or hold (each sample held for one sample interval)"),
)}


def read_params(kind: str, given: dict) -> tuple[dict, list[tuple[str, str]]]:
    """Check the extra keys ``given`` of a metric of ``kind``: (values with the defaults of the
    kind's parameters filled in, problems as (key, message))."""
    values, problems = {}, []
    for key, value in given.items():
        spec = METRIC_PARAMS[key]
        if kind not in spec.kinds:
            problems.append((key, f"'{key}' applies to metrics of kind {', '.join(spec.kinds)}, not {kind}"))
            continue
        if key == "band":
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
                problems.append((key, f"'band' must be a fraction of the step in (0, 1), got {value!r}"))
                continue
            value = float(value)
        elif key == "rise":
            ok = (isinstance(value, (list, tuple)) and len(value) == 2
                  and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
                  and 0 <= value[0] < value[1] <= 1)
            if not ok:
                problems.append((key, f"'rise' must be [low, high] with 0 <= low < high <= 1, got {value!r}"))
                continue
            value = (float(value[0]), float(value[1]))
        elif key == "rule" and value not in RULES:
            problems.append((key, f"'rule' must be one of {', '.join(RULES)}, got {value!r}"))
            continue
        values[key] = value
    for spec in METRIC_PARAMS.values():
        if kind in spec.kinds:
            values.setdefault(spec.name, spec.default)
    return values, problems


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


def _scalar_or_list(v):
    v = np.atleast_1d(v).astype(float)
    return float(v[0]) if v.size == 1 else v.tolist()


def metric_value(kind: str, e: np.ndarray):
    """A window kind (:data:`WINDOW_KINDS`) of the errors ``e`` (samples x elements)."""
    if e.shape[0] == 0:  # a window without samples: nan for each element
        return _scalar_or_list(np.full(e.shape[1], np.nan))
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
    return _scalar_or_list(v)


def integral_value(kind: str, t: np.ndarray, e: np.ndarray, rule: str = "trapezoid", ts: float | None = None):
    """``iae`` or ``ise`` of the errors ``e`` (samples x elements) at the times ``t`` [s]."""
    if e.shape[0] == 0:
        return _scalar_or_list(np.full(e.shape[1], np.nan))
    f = np.abs(e) if kind == "iae" else e ** 2
    if rule == "hold":
        if ts is None:
            ts = float(t[1] - t[0]) if t.size > 1 else 0.0
        dt = np.append(np.diff(t), ts)
        v = np.sum(f * dt[:, None], axis=0)
    else:
        v = np.trapezoid(f, t, axis=0) if hasattr(np, "trapezoid") else np.trapz(f, t, axis=0)
    return _scalar_or_list(v)


def step_value(kind: str, t: np.ndarray, y: np.ndarray, y_final: np.ndarray | None = None,
               band: float = 0.02, rise: tuple = (0.1, 0.9)):
    """A step-response kind (:data:`STEP_KINDS`) of the signal ``y`` (samples x elements) at
    times ``t`` [s], the step at t[0]; ``y_final`` (per element) or the last sample."""
    if y.shape[0] == 0:
        return _scalar_or_list(np.full(y.shape[1], np.nan))
    y0 = y[0]
    yf = y[-1] if y_final is None else np.broadcast_to(np.asarray(y_final, dtype=float), y0.shape)
    out = []
    for j in range(y.shape[1]):
        yj, step = y[:, j], yf[j] - y0[j]
        if step == 0 or not np.isfinite(step):
            out.append(float("nan"))  # no step: none of these is defined
            continue
        s = np.sign(step)
        if kind == "overshoot":
            out.append(100.0 * max(0.0, float(np.max(s * (yj - yf[j])))) / abs(step))
        elif kind == "settling_time":
            outside = np.nonzero(np.abs(yj - yf[j]) >= band * abs(step))[0]
            first_in = 0 if outside.size == 0 else outside[-1] + 1
            out.append(float(t[first_in] - t[0]) if first_in < t.size else float("nan"))
        else:  # rise_time
            lo = np.nonzero(s * (yj - y0[j] - rise[0] * step) >= 0)[0]
            hi = np.nonzero(s * (yj - y0[j] - rise[1] * step) >= 0)[0]
            out.append(float(t[hi[0]] - t[lo[0]]) if hi.size and lo.size else float("nan"))
    return _scalar_or_list(np.array(out))


def compute_metrics(diagram, results) -> dict:
    """``{metric name: value or [value per window]}`` for every metric of the diagram (a vector
    signal: a list of element values, per window when there are several windows).
    :func:`metric_records` turns it into the written form."""
    out = {}
    h = results.info.get("base_tick_s", results.t[1] - results.t[0] if results.t.size > 1 else 1.0)
    for m in diagram.metrics:
        params = {k: spec.default for k, spec in METRIC_PARAMS.items() if m.kind in spec.kinds}
        params.update(dict(getattr(m, "params", ()) or ()))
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
            if m.kind in INTEGRAL_KINDS:
                values.append(integral_value(m.kind, results.t[mask], e[mask], params["rule"],
                                             m.sample_time or h))
            elif m.kind in STEP_KINDS:
                y = np.broadcast_to(s, e.shape)[mask]
                yf = None
                if m.reference is not None and mask.any():
                    yf = np.broadcast_to(r, e.shape)[mask][-1]
                values.append(step_value(m.kind, results.t[mask], y, yf, params.get("band", METRIC_PARAMS["band"].default),
                                         params.get("rise", METRIC_PARAMS["rise"].default)))
            else:
                values.append(metric_value(m.kind, e[mask]))
        out[m.name] = values[0] if len(values) == 1 else values
    return out


# --------------------------------------------------------------------------- written form

RECORD_KEYS = ("metric", "kind", "column", "value", "unit", "window", "window_unit", "element", "signal",
               "reference")


def _unit_term(unit: str, power: bool = False) -> str:
    """A unit as a base of a power (anything but a plain name in parentheses: ``(m/s)^2``) or
    as the first factor of a product (a quotient in parentheses: ``(m/s)*s``)."""
    plain = unit.replace("_", "").isalnum() if power else "/" not in unit
    return unit if plain else f"({unit})"


def value_unit(kind: str, unit: str) -> str:
    """The unit of a metric of ``kind`` over a signal (or error) in ``unit`` ("" unknown): the
    unit itself for rmse, max_abs, mean and final; ``unit^2`` for mean_square; ``unit*s`` for
    iae and ``unit^2*s`` for ise (``s`` for a unitless signal); ``%`` for overshoot; ``s`` for
    settling_time and rise_time."""
    if kind == "overshoot":
        return "%"
    if kind in ("settling_time", "rise_time"):
        return "s"
    squared = f"{_unit_term(unit, power=True)}^2" if unit else ""
    if kind == "mean_square":
        return squared
    if kind == "ise":
        return f"{squared}*s" if unit else "s"
    if kind == "iae":
        return f"{_unit_term(unit)}*s" if unit else "s"
    return unit


def metric_column(name: str, window: int | None, element: int | None) -> str:
    """The table column of one metric value: ``name``, ``name[i]`` (element i), ``name@k``
    (window k, when the metric has several), ``name@k[i]``."""
    return name + (f"@{window}" if window is not None else "") + (f"[{element}]" if element is not None else "")


def _per_window(spec, value) -> list:
    """The value of each window of ``spec`` from a :func:`compute_metrics` value."""
    if len(spec.windows) > 1:
        if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != len(spec.windows):
            raise ValueError(f"metric '{spec.name}': expected one value per window ({len(spec.windows)}), "
                             f"got {value!r}")
        return list(value)
    return [value]


def _finite_or_none(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if np.isfinite(x) else None


def metric_records(specs, values: dict, unit_of=None) -> list[dict]:
    """The written form of metric values (see the module docstring): one record per window and
    element of every metric of ``specs`` (a diagram's metric declarations, in their order) that
    ``values`` (from :func:`compute_metrics`) holds. ``unit_of(signal name) -> unit`` gives the
    units of the signals ("" when not known; without it every unit is ""): the error's unit is
    the signal's, or the reference's when the signal declares none. NaN and inf become None."""
    records = []
    for spec in specs:
        if spec.name not in values:
            continue
        signal = str(spec.signal)
        reference = None if spec.reference is None else str(spec.reference)
        unit = ""
        if unit_of is not None:
            unit = unit_of(signal) or (unit_of(reference) if reference is not None else "") or ""
        several = len(spec.windows) > 1
        for k, (window, value) in enumerate(zip(spec.windows, _per_window(spec, values[spec.name]))):
            start, stop = window
            elements = value if isinstance(value, (list, tuple, np.ndarray)) else None
            for i, v in enumerate(elements if elements is not None else [value]):
                w, e = (k if several else None), (i if elements is not None else None)
                records.append({
                    "metric": spec.name, "kind": spec.kind, "column": metric_column(spec.name, w, e),
                    "value": _finite_or_none(v), "unit": value_unit(spec.kind, unit),
                    "window": None if start is None else [float(start), float(stop)],
                    "window_unit": spec.unit, "element": e, "signal": signal, "reference": reference})
    declared = {spec.name for spec in specs}
    for name, value in values.items():  # values without a declaration (results built by hand)
        if name in declared:
            continue
        flat = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        for i, v in enumerate(flat):
            e = None if np.ndim(value) == 0 else i
            records.append({"metric": name, "kind": None, "column": metric_column(name, None, e),
                            "value": _finite_or_none(v), "unit": "", "window": None, "window_unit": None,
                            "element": e, "signal": None, "reference": None})
    return records


def metric_columns(specs, values: dict) -> dict:
    """``{column: value}``: the metric values as table columns (a sweep's row), named by
    :func:`metric_column`, NaN as None."""
    return {r["column"]: r["value"] for r in metric_records(specs, values)}


def column_records(specs, columns, unit_of=None) -> list[dict]:
    """What each metric column of a table holds (a sweep's ``_sweep.json``): the record of
    :func:`metric_records` without ``value`` for every name of ``columns`` that is a metric
    column of ``specs`` (``name``, ``name[i]``, ``name@k``, ``name@k[i]``), in the order of
    ``columns``; other columns are left out."""
    import re

    by_name = {spec.name: spec for spec in specs}
    out = []
    for column in columns:
        m = re.fullmatch(r"(.*?)(?:@(\d+))?(?:\[(\d+)\])?", column)
        spec = by_name.get(m.group(1)) if m else None
        if spec is None:
            continue
        k = int(m.group(2)) if m.group(2) is not None else None
        several = len(spec.windows) > 1
        if (k is not None) != several or (k is not None and k >= len(spec.windows)):
            continue
        start, stop = spec.windows[k or 0] if spec.windows else (None, None)
        signal = str(spec.signal)
        reference = None if spec.reference is None else str(spec.reference)
        unit = ""
        if unit_of is not None:
            unit = unit_of(signal) or (unit_of(reference) if reference is not None else "") or ""
        out.append({"metric": spec.name, "kind": spec.kind, "column": column, "unit": value_unit(spec.kind, unit),
                    "window": None if start is None else [float(start), float(stop)], "window_unit": spec.unit,
                    "element": int(m.group(3)) if m.group(3) is not None else None, "signal": signal,
                    "reference": reference})
    return out
