"""Run results: logged signals on the tick grid, metrics, run information, and how they are written.

A results folder holds ``signals.csv`` and ``signals.npz`` (time ``t`` in s and one column per
logged signal element, named alike: ``block.port`` or ``block.port[i]``; the CSV header adds
each unit, ``arm.q[0] [rad]``, the NPZ holds the string arrays ``columns`` and ``units``; see
:meth:`Results.columns`), ``metrics.json`` (a list of records, one per metric value, with its
unit, window and element: :meth:`Results.metric_records`), ``run.json`` (paths, timings, status, versions),
``diagram.resolved.yaml`` (the diagram as run, overrides applied) and ``signals.png``.
"""
from __future__ import annotations

import contextlib
import datetime
import fcntl
import json
import os
import platform
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import plotstyle
from .errors import CoordsimError
from .plain import to_plain


def versions() -> dict:
    """Versions of Python and the packages a run depends on, read from their installed
    metadata (importing python-control and SciPy only for their version took seconds)."""
    from importlib.metadata import PackageNotFoundError, version

    from .. import __version__

    def installed(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return {"coordsim": __version__, "python": platform.python_version(),
            **{key: installed(dist) for key, dist in (("casadi", "casadi"), ("numpy", "numpy"),
                                                      ("scipy", "scipy"), ("networkx", "networkx"),
                                                      ("control", "control"), ("pyyaml", "PyYAML"))}}


def time_domains(system) -> dict[str, tuple[str, bool]]:
    """``block -> (domain, steps)`` for every block of a built system.

    ``domain`` is ``"discrete"`` (a sample time: outputs held between hits), ``"continuous"``
    (continuous state, or a stateless source that is a function of t), or ``"inherited"`` (a
    stateless block with inputs and no sample time: it takes the timing of what feeds it).
    ``steps`` is True when the block's outputs are piecewise constant between the base ticks
    at which they change: discrete blocks, noise sources, and inherited blocks all of whose
    wired inputs come from such blocks."""
    blocks = system.blocks
    feeds: dict[str, set] = {name: set() for name in blocks}
    for (dst, _), (src, _) in system.source.items():
        feeds[dst].add(src)
    domain, steps = {}, {}
    for name, b in blocks.items():
        if b.sample_time is not None:
            domain[name], steps[name] = "discrete", True
        elif b.n_cstate > 0:
            domain[name], steps[name] = "continuous", False
        elif not feeds[name]:  # a source: a function of t; noise and constants change at no t
            domain[name], steps[name] = "continuous", b.n_noise > 0 or b.CONSTANT_OUTPUT
        else:
            domain[name], steps[name] = "inherited", True  # refined below
    changed = True
    while changed:  # greatest fixed point: inherited blocks fed by anything smooth are smooth
        changed = False
        for name in blocks:
            if domain[name] == "inherited" and steps[name] and not all(steps[s] for s in feeds[name]):
                steps[name], changed = False, True
    return {name: (domain[name], steps[name]) for name in blocks}


def port_units(system) -> dict[tuple[str, str], str]:
    """``(block, output port) -> unit``: the port's declared unit, or, for an output ``y`` of a
    :attr:`~coordsim.engine.block.Block.UNIT_PRESERVING` block that declares none, the unit all its wired inputs share
    ("" when they disagree or none is known)."""
    units = {(n, p.name): p.unit for n, b in system.blocks.items() for p in b.output_ports()}
    inputs: dict[str, list] = {}
    for (dst, _), src in system.source.items():
        inputs.setdefault(dst, []).append(src)
    for _ in range(len(system.blocks)):  # propagate along chains of such blocks
        changed = False
        for name, b in system.blocks.items():
            key = (name, "y")
            if not b.UNIT_PRESERVING or key not in units or units[key] or b.port("y", False).unit:
                continue
            found = {units.get(src, "") for src in inputs.get(name, [])}
            if len(found) == 1 and "" not in found:
                units[key], changed = found.pop(), True
        if not changed:
            break
    return units


def describe_signals(system) -> dict[str, dict]:
    """``name -> {"unit", "domain", "steps"}`` for every logged signal of a built system (names
    as in :attr:`Results.signals`; see :func:`port_units` and :func:`time_domains`)."""
    domains, units = time_domains(system), port_units(system)
    out = {}
    for ref in system.log:
        domain, steps = domains[ref.block]
        out[str(ref)] = {"unit": units.get((ref.block, ref.port), ""), "domain": domain, "steps": steps}
    return out


@dataclass
class Results:
    """Signals sampled at every base tick t_k = k h (outputs at t_k, before the updates of t_k).

    ``signals[name]`` has shape (n_ticks, size); names are ``block.port`` or ``block.port[i]``.
    """

    t: np.ndarray
    signals: dict
    info: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    diagram: object = None
    final_state: np.ndarray | None = None
    signal_info: dict = field(default_factory=dict)  # name -> {"unit", "domain", "steps"}

    @classmethod
    def from_logs(cls, system, lay, logs, info, final_state=None) -> "Results":
        n = logs.shape[1]
        t = np.arange(n) * lay.h
        signals = {}
        for ref, sl in lay.log:
            signals[str(ref)] = logs[sl, :].T.copy()
        return cls(t, signals, dict(info), {}, system.diagram, final_state, describe_signals(system))

    def unit(self, name: str) -> str:
        """The unit of a signal (``block.port``, ``block.port[i]`` or an exposed ``sub.port``):
        see :func:`describe_signals`; "" when not known."""
        return self._about(name).get("unit", "")

    def steps(self, name: str) -> bool:
        """True when the signal is piecewise constant between sample hits (a discrete block's
        output, or a stateless block's fed only by such outputs): plotted as a staircase."""
        return bool(self._about(name).get("steps", False))

    def _about(self, name: str) -> dict:
        info = self.signal_info
        if name in info:
            return info[name]
        base = name[:-1].split("[", 1)[0] if name.endswith("]") and "[" in name else name
        alias = getattr(self.diagram, "output_aliases", {}).get(base)
        if alias is not None:
            base = str(type(alias)(alias.block, alias.port))
            return info.get(base, info.get(str(alias), {}))
        return info.get(base, {})

    def __getitem__(self, name: str) -> np.ndarray:
        """A signal by name; ``block.port[i]`` selects one element of a logged vector port, and
        a sub-diagram's exposed output ``sub.port`` names the inner signal it exposes."""
        if name in self.signals:
            return self.signals[name]
        base, idx = name, None
        if name.endswith("]") and "[" in name:
            base, idx = name[:-1].split("[", 1)
        alias = getattr(self.diagram, "output_aliases", {}).get(base)
        if alias is not None:
            base = f"{alias.block}.{alias.port}"
            if alias.index is not None:  # an exposed element: a signal of size 1
                if idx not in (None, "0"):
                    raise KeyError(f"signal '{name}': '{name.split('[')[0]}' is the single element '{alias}'")
                idx = str(alias.index)
        if base in self.signals:
            arr = self.signals[base]
            if idx is None:
                return arr
            if idx.isdigit() and int(idx) < arr.shape[1]:
                return arr[:, int(idx)][:, None]
            raise KeyError(f"signal '{name}': index {idx} is outside '{base}' of size {arr.shape[1]}")
        if idx is not None and f"{base}[{idx}]" in self.signals:
            return self.signals[f"{base}[{idx}]"]
        raise KeyError(f"signal '{name}' was not logged; logged: {', '.join(self.signals)}")

    def columns(self) -> tuple[list[str], np.ndarray]:
        """(column names, data of shape (n_ticks, 1 + elements)): ``t`` [s], then one column per
        logged signal element, ``block.port`` for a signal of size 1 and ``block.port[i]`` for
        the elements of a vector. These are the names of ``signals.npz``, of :meth:`to_pandas`
        and, with their units, of ``signals.csv``."""
        names, cols = ["t"], [self.t[:, None]]
        for name, arr in self.signals.items():
            if arr.shape[1] == 1:
                names.append(name)
            else:
                names += [f"{name}[{i}]" for i in range(arr.shape[1])]
            cols.append(arr)
        return names, np.hstack(cols) if cols else np.zeros((0, 0))

    def column_units(self) -> list[str]:
        """The unit of each of :meth:`columns` ("s" for t, "" where the port declares none)."""
        return ["s"] + [self.unit(name) for name in self.columns()[0][1:]]

    def csv_header(self) -> list[str]:
        """The header of ``signals.csv``: each column name with its unit, ``name [unit]``
        (``t [s]``, ``arm.q[0] [rad]``), or the bare name where no unit is known."""
        names = self.columns()[0]
        return [f"{n} [{u}]" if u else n for n, u in zip(names, self.column_units())]

    def npz_arrays(self) -> dict[str, np.ndarray]:
        """What ``signals.npz`` holds: one 1-D array per column of :meth:`columns` under the
        same name, and ``columns`` and ``units``, string arrays of the names and their units
        (``dict(zip(z["columns"], z["units"]))``)."""
        names, data = self.columns()
        arrays = {name: data[:, i].copy() for i, name in enumerate(names)}
        arrays["columns"] = np.array(names, dtype=str)
        arrays["units"] = np.array(self.column_units(), dtype=str)
        return arrays

    def write(self, folder: str | Path, plot: bool = True) -> Path:
        """Write the results folder (see the module docstring) and return its path.

        Safe against interruption and concurrent writers: the folder is locked for the write
        (another process writing into it is refused, :class:`ResultsFolderBusy`); ``run.json``
        is first replaced by one with ``status: incomplete``, every file is written to a
        temporary name and renamed into place, files of an earlier run that this one does not
        write are removed, and the final ``run.json`` comes last. An interrupted write thus
        leaves a folder whose ``run.json`` says ``incomplete``, never a mix that says ``ok``.
        An error writing a file (a full disk) names the file."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        with results_lock(folder):
            run = {**_jsonable(self.info), "versions": versions()}
            if self.diagram is not None:
                run["diagram"] = str(Path(self.diagram.path).resolve()) if self.diagram.path else None
            run["written_at"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
            _write_atomic(folder / "run.json", json.dumps(
                {"status": "incomplete", "reason": "the results are being written (an interrupted write "
                 "leaves this)", "written_at": run["written_at"]}, indent=2) + "\n")
            names, data = self.columns()
            written = {"run.json"}

            def put(name, write):
                _write_atomic(folder / name, write)
                written.add(name)

            put("signals.csv", lambda fh: np.savetxt(fh, data, delimiter=",", header=",".join(self.csv_header()),
                                                    comments="", fmt="%.17g"))
            put("signals.npz", lambda fh: np.savez_compressed(fh, **self.npz_arrays()))
            put("metrics.json", json.dumps(_jsonable(self.metric_records()), indent=2) + "\n")
            if self.diagram is not None:
                from .diagram.writer import resolved_yaml
                put("diagram.resolved.yaml", resolved_yaml(self.diagram, run["versions"]))
            if plot and self.signals:
                fig = self._figure(pyplot=False)
                put("signals.png", lambda fh: fig.savefig(fh, dpi=plotstyle.DPI, format="png"))
            for name in RESULT_FILES - written:  # never leave a file of another run
                (folder / name).unlink(missing_ok=True)
            _write_atomic(folder / "run.json", json.dumps(run, indent=2) + "\n")
        return folder

    def metric_records(self) -> list[dict]:
        """The metrics as written to ``metrics.json``: one record per value, ``{metric, kind,
        column, value, unit, window, window_unit, element, signal, reference}`` (see
        :func:`~coordsim.engine.metrics.metric_records`; NaN as None), in the diagram's order;
        ``pandas.DataFrame(records)`` makes a table of them."""
        from .metrics import metric_records

        return metric_records(getattr(self.diagram, "metrics", ()), self.metrics, self.unit)

    def to_pandas(self):
        """The logged signals as a :class:`pandas.DataFrame` indexed by ``t`` [s], one column
        per signal element (names as in ``signals.npz``; ``attrs["units"]`` their units). Needs pandas (``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError:  # pandas is optional: say how to get it
            raise ImportError("Results.to_pandas() needs pandas: pip install 'coordsim[pandas]'") from None
        names, data = self.columns()
        frame = pd.DataFrame(data[:, 1:], columns=names[1:], index=pd.Index(self.t, name="t"))
        frame.attrs["metrics"] = dict(self.metrics)
        frame.attrs["units"] = dict(zip(names, self.column_units()))
        return frame

    def plot(self, path: str | Path | None = None, max_panels: int = 10):
        """The logged signals against t [s] (see :meth:`panels`; at most ``max_panels`` rows, a
        comparison and its errors side by side in one row); return
        the matplotlib Figure. With ``path`` the figure is written there (no window is opened
        and the user's matplotlib backend is left alone); without, it is a pyplot figure to show."""
        fig = self._figure(pyplot=path is None, max_panels=max_panels)
        if path is not None:
            fig.savefig(path, dpi=plotstyle.DPI)
        return fig

    def panels(self) -> tuple[list["Panel"], dict, dict]:
        """What :meth:`plot` draws: (panels, constant signals ``{column: value}``, repeated
        signals ``{signal: the earlier signal it equals}``); the last two are not drawn but
        named under the figure.

        For every metric with a ``reference``, the reference (dashed) and each signal compared
        to it share a panel, followed by a panel of the errors signal - reference (with their
        RMS); those signals are not drawn again. The other logged signals get one panel per
        port, y label ``block.port [unit]``. Elements that never change are listed, not drawn;
        unitless signals taking only the values 0 and 1 (flags) share one panel. Discrete signals (see
        :meth:`steps`) are drawn as staircases, the others as lines."""
        comparisons: dict[str, list[str]] = {}
        for m in getattr(self.diagram, "metrics", ()):
            if m.reference is None:
                continue
            sig, ref = str(m.signal), str(m.reference)
            try:
                if self[sig].shape != self[ref].shape or self[sig].shape[0] != self.t.size:
                    continue
            except KeyError:
                continue
            if sig != ref and sig not in comparisons.setdefault(ref, []):
                comparisons[ref].append(sig)
        covered: set[tuple[str, int]] = set()  # (logged signal, element) drawn in a comparison

        def cover(name):
            base, idx = _split(name)
            if base not in self.signals:
                alias = getattr(self.diagram, "output_aliases", {}).get(base)
                if alias is None:
                    return
                base, idx = str(type(alias)(alias.block, alias.port)), alias.index if alias.index is not None else idx
                if base not in self.signals:
                    return
            n = self.signals[base].shape[1]
            covered.update((base, i) for i in (range(n) if idx is None else [idx]))

        panels: list[Panel] = []
        for ref, sigs in comparisons.items():
            unit = self.unit(ref) or next((self.unit(s) for s in sigs if self.unit(s)), "")
            r = self[ref]
            lines = [Line(f"{ref} (reference)", r, self.steps(ref), reference=True)]
            errors = []
            for sig in sigs:
                v = self[sig]
                lines.append(Line(sig, v, self.steps(sig)))
                e = v - r
                for i in range(e.shape[1]):
                    label = sig if e.shape[1] == 1 else f"{sig}[{i}]"
                    rms = float(np.sqrt(np.nanmean(e[:, i] ** 2))) if e.shape[0] else float("nan")
                    errors.append(Line(f"{label} (RMS {rms:.3g})", e[:, i:i + 1], self.steps(sig)))
                cover(sig)
            cover(ref)
            panels.append(Panel(_port(ref), unit, lines))
            panels.append(Panel(f"{_port(ref)} - reference", unit, errors, error=True))
        constant: dict[str, float] = {}
        same: dict[str, str] = {}  # a signal -> the earlier one it equals exactly
        flags: list[Line] = []
        drawn: list[tuple[str, np.ndarray]] = []
        for name, arr in self.signals.items():
            twin = next((other for other, a in drawn if a.shape == arr.shape and np.array_equal(a, arr)), None)
            if twin is not None and not any((name, i) in covered for i in range(arr.shape[1])):
                same[name] = twin
                continue
            keep = []
            for i in range(arr.shape[1]):
                if (name, i) in covered:
                    continue
                col = arr[:, i]
                label = name if arr.shape[1] == 1 else f"{name}[{i}]"
                finite = col[np.isfinite(col)]
                if finite.size == col.size and col.size and np.all(col == col[0]):
                    constant[label] = float(col[0])
                elif (not self.unit(name) and finite.size == col.size and col.size
                      and np.all((col == 0) | (col == 1))):
                    flags.append(Line(label, col[:, None], True))
                else:
                    keep.append(i)
            if keep:
                drawn.append((name, arr))
                sub = arr[:, keep]
                labels = [name] if arr.shape[1] == 1 else [f"[{i}]" for i in keep]
                lines = [Line(lab, sub[:, j:j + 1], self.steps(name)) for j, lab in enumerate(labels)]
                panels.append(Panel(name, self.unit(name), lines))
        if flags:
            panels.append(Panel("flags (0/1)", "", flags, flags=True))
        return panels, constant, same

    def _figure(self, pyplot: bool, max_panels: int = 10):
        panels, constant, same = self.panels()
        rows: list[list[Panel]] = []  # a comparison and its errors side by side, the others full width
        for panel in panels:
            if panel.error and rows and len(rows[-1]) == 1 and not rows[-1][0].error:
                rows[-1].append(panel)
            else:
                rows.append([panel])
        shown = rows[:max_panels]
        notes = []
        if constant:
            notes.append("constant: " + ", ".join(f"{k} = {v:.6g}" for k, v in constant.items()))
        if same:
            notes.append("identical: " + ", ".join(f"{k} = {v}" for k, v in same.items()))
        # the layout in inches, computed here (matplotlib's constrained layout took seconds)
        char, handle = 0.056, 0.45  # width of a legend character at 7 pt, and of a legend's line sample
        full = [row[0] for row in shown if len(row) == 1 and not row[0].flags]
        longest = max((len(ln.label) for p in full for ln in p.lines), default=0)
        width, left, gap = 10.0, 0.85, 0.85
        right = min(max(1.0, handle + char * longest + 0.15), 4.0) if full else 0.3
        half = (width - left - gap - 0.3) / 2
        heights, pads = [], []
        for row in shown:
            if len(row) == 2:  # room above for the two legends
                ncols = [2 if 2 * (handle + char * max(len(ln.label) for ln in p.lines)) < half else 1 for p in row]
                lines = max(-(-len(p.lines) // n) for p, n in zip(row, ncols))
                pads.append((0.1 + 0.16 * lines, ncols))
            else:
                pads.append((0.12, None))
            heights.append((0.9 if row[0].flags else 1.45) + pads[-1][0])
        top, bottom = 0.4, 0.5 + (0.25 if notes else 0.0)
        height = top + sum(heights) + bottom
        if pyplot:
            import matplotlib.pyplot as plt
            fig = plt.figure(figsize=(width, height))
        else:
            from matplotlib.figure import Figure
            fig = Figure(figsize=(width, height))
        y = height - top
        first = None
        for r, (row, h, (pad, ncols)) in enumerate(zip(shown, heights, pads)):
            y -= h
            box_h = h - pad - 0.12
            if len(row) == 2:
                boxes = [(left, half), (left + half + gap, half)]
            else:
                boxes = [(left, width - left - right)]
            for k, ((x, w), panel) in enumerate(zip(boxes, row)):
                ax = fig.add_axes((x / width, (y + 0.12) / height, w / width, box_h / height), sharex=first)
                first = first or ax
                self._draw_panel(ax, panel, ncols[k] if ncols else None)
                if r < len(shown) - 1:
                    ax.tick_params(labelbottom=False)
                else:
                    ax.set_xlabel(plotstyle.axis_label("t", "s"), fontsize=plotstyle.FONT["label"])
        if first is None:
            fig.add_axes((left / width, bottom / height, (width - left - right) / width, 0.5))
        title = getattr(self.diagram, "name", "") or ""
        if len(rows) > max_panels:
            title += f" (first {max_panels} of {len(rows)} rows of panels)"
        fig.suptitle(title, fontsize=plotstyle.FONT["title"], y=1 - 0.12 / height, va="top")
        if notes:
            text = "; ".join(notes)
            fig.text(0.1 / width, 0.08 / height, text if len(text) < 160 else text[:157] + "...",
                     fontsize=plotstyle.FONT["legend"], ha="left", va="bottom")
        return fig

    def _draw_panel(self, ax, panel: "Panel", above: int | None) -> None:
        """Draw one panel; its legend goes right of the axes, or, when the panel shares its row
        (a comparison beside its errors), above them in ``above`` columns."""
        colour = 0
        for k, line in enumerate(panel.lines):
            y = line.values[:, 0]
            if panel.flags:  # one row per flag, 0/1 drawn inside its row
                y = y * 0.8 + k
            style = dict(lw=plotstyle.LINE_WIDTH, label=line.label)
            if line.reference:
                style.update(plotstyle.REFERENCE)
            else:
                style.update(color=plotstyle.colour(colour))
                colour += 1
            if line.steps and y.size > 1:
                ax.step(self.t, y, where="post", **style)
            else:
                ax.plot(self.t, y, **style)
        ax.set_ylabel(panel.ylabel)
        if panel.flags:
            ax.set_yticks([k + 0.4 for k in range(len(panel.lines))], [ln.label for ln in panel.lines])
            ax.set_ylim(-0.2, len(panel.lines))
        elif above:
            plotstyle.legend_beside(ax, ncol=min(above, len(panel.lines)), above=True)
        else:
            plotstyle.legend_beside(ax)
        plotstyle.style_axes(ax)


@dataclass
class Line:
    """One drawn signal element: label, values (n_ticks, 1), staircase or not, reference or not."""

    label: str
    values: np.ndarray
    steps: bool
    reference: bool = False


@dataclass
class Panel:
    """One axes of :meth:`Results.plot`: a title-like name (the port), the unit, its lines."""

    name: str
    unit: str
    lines: list
    flags: bool = False
    error: bool = False  # the errors signal - reference of the comparison before it

    @property
    def ylabel(self) -> str:
        return plotstyle.axis_label(self.name, self.unit)


def _split(name: str) -> tuple[str, int | None]:
    """``block.port[i]`` -> (``block.port``, i); ``block.port`` -> (``block.port``, None)."""
    if name.endswith("]") and "[" in name:
        base, idx = name[:-1].rsplit("[", 1)
        if idx.isdigit():
            return base, int(idx)
    return name, None


def _port(name: str) -> str:
    """The port part of a signal name, without an element index (``arm.q[0]`` -> ``q``)."""
    base, _ = _split(name)
    if base.endswith('"') and '."' in base:  # a quoted port: block."tank.level"
        return base[base.index('."') + 2:-1]
    return base.rsplit(".", 1)[-1] if "." in base else base


RESULT_FILES = frozenset({"signals.csv", "signals.npz", "metrics.json", "run.json",
                          "diagram.resolved.yaml", "signals.png"})
LOCK_NAME = ".coordsim.lock"
_held_locks: set[str] = set()


def default_folder(name: str, path: str | Path) -> Path:
    """``results/<name>``: the default results folder of a diagram named ``name`` (its
    ``name:``; the stem of ``path`` without one). Characters other than letters, digits, ``-``,
    ``_`` and ``.`` become ``_``, so that a name is always one folder."""
    clean = re.sub(r"[^\w.-]", "_", str(name or "")).strip(".")
    return Path("results") / (clean or Path(path).stem)


class ResultsFolderBusy(CoordsimError, ValueError):
    """Another process is writing results into the same folder."""


@contextlib.contextmanager
def results_lock(folder: str | Path):
    """Hold the results folder's lock (``folder/.coordsim.lock``, an advisory ``flock``) for
    the block; re-entrant within a process. Another process holding it: :class:`ResultsFolderBusy`."""
    folder = Path(folder)
    key = str(folder.resolve())
    if key in _held_locks:
        yield
        return
    folder.mkdir(parents=True, exist_ok=True)
    fh = open(folder / LOCK_NAME, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ResultsFolderBusy(f"another coordsim process is writing results into '{folder}'; "
                                    f"wait for it or choose another folder with -o") from None
        _held_locks.add(key)
        try:
            yield
        finally:
            _held_locks.discard(key)
            fcntl.flock(fh, fcntl.LOCK_UN)
    finally:
        fh.close()


def _write_atomic(path: Path, content) -> None:
    """Write ``content`` (text, or a function writing to a binary file handle) to a temporary
    sibling and rename it over ``path``; an OSError (e.g. a full disk) names ``path``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            if callable(content):
                content(fh)
            else:
                fh.write(content.encode())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _jsonable(obj):
    return to_plain(obj, json_safe=True)
