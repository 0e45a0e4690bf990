"""Run results: logged signals on the tick grid, metrics, run information, and how they are written.

A results folder holds ``signals.csv`` and ``signals.npz`` (time ``t`` in s and one column per
logged signal element), ``metrics.json``, ``run.json`` (paths, timings, status, versions),
``diagram.resolved.yaml`` (the diagram as run, overrides applied) and ``signals.png``.
"""
from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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

    @classmethod
    def from_logs(cls, system, lay, logs, info, final_state=None) -> "Results":
        n = logs.shape[1]
        t = np.arange(n) * lay.h
        signals = {}
        for ref, sl in lay.log:
            signals[str(ref)] = logs[sl, :].T.copy()
        return cls(t, signals, dict(info), {}, system.diagram, final_state)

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
        names, cols = ["t"], [self.t[:, None]]
        for name, arr in self.signals.items():
            if arr.shape[1] == 1:
                names.append(name)
            else:
                names += [f"{name}[{i}]" for i in range(arr.shape[1])]
            cols.append(arr)
        return names, np.hstack(cols) if cols else np.zeros((0, 0))

    def write(self, folder: str | Path, plot: bool = True) -> Path:
        """Write the results folder (see the module docstring) and return its path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        names, data = self.columns()
        np.savetxt(folder / "signals.csv", data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
        np.savez_compressed(folder / "signals.npz", t=self.t, **self.signals)
        (folder / "metrics.json").write_text(json.dumps(_jsonable(self.metrics), indent=2) + "\n")
        run = {**_jsonable(self.info), "versions": versions()}
        if self.diagram is not None:
            run["diagram"] = self.diagram.path
        (folder / "run.json").write_text(json.dumps(run, indent=2) + "\n")
        if self.diagram is not None:
            from .diagram.writer import resolved_yaml
            (folder / "diagram.resolved.yaml").write_text(resolved_yaml(self.diagram, run["versions"]))
        if plot and self.signals:
            self.plot(folder / "signals.png")
        elif (folder / "signals.png").exists():  # never leave a picture of another run
            (folder / "signals.png").unlink()
        return folder

    def to_pandas(self):
        """The logged signals as a :class:`pandas.DataFrame` indexed by ``t`` [s], one column
        per signal element (names as in ``signals.csv``). Needs pandas (``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError:  # pandas is optional: say how to get it
            raise ImportError("Results.to_pandas() needs pandas: pip install 'coordsim[pandas]'") from None
        names, data = self.columns()
        frame = pd.DataFrame(data[:, 1:], columns=names[1:], index=pd.Index(self.t, name="t"))
        frame.attrs["metrics"] = dict(self.metrics)
        return frame

    def plot(self, path: str | Path | None = None, max_panels: int = 8):
        """One panel per logged signal (the first ``max_panels``) against t [s]; return the
        matplotlib Figure. With ``path`` the figure is written there (no window is opened and
        the user's matplotlib backend is left alone); without, it is a pyplot figure to show."""
        names = list(self.signals)[:max_panels]
        size = (9, 1.9 * max(len(names), 1) + 0.6)
        if path is None:
            import matplotlib.pyplot as plt
            fig = plt.figure(figsize=size)
        else:
            from matplotlib.figure import Figure
            fig = Figure(figsize=size)
        axes = fig.subplots(max(len(names), 1), 1, sharex=True, squeeze=False)
        for ax, name in zip(axes[:, 0], names):
            arr = self.signals[name]
            step = arr.shape[0] > 1 and arr.shape[0] < 2000
            for i in range(arr.shape[1]):
                label = name if arr.shape[1] == 1 else f"{name}[{i}]"
                if step:
                    ax.step(self.t, arr[:, i], where="post", label=label, lw=1)
                else:
                    ax.plot(self.t, arr[:, i], label=label, lw=1)
            ax.legend(loc="upper right", fontsize=7)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t [s]")
        title = getattr(self.diagram, "name", "")
        fig.suptitle(title + ("" if len(self.signals) <= max_panels else f" (first {max_panels} signals)"), fontsize=9)
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
        return fig


def _jsonable(obj):
    return to_plain(obj, json_safe=True)
