"""Run results: logged signals on the tick grid, metrics, run information, and how they are written.

A results folder holds ``signals.csv`` and ``signals.npz`` (time ``t`` in s and one column per
logged signal element), ``metrics.json``, ``run.json`` (paths, timings, status, versions),
``diagram.resolved.yaml`` (the diagram as run, overrides applied) and ``signals.png``.
"""
from __future__ import annotations

import contextlib
import datetime
import fcntl
import json
import os
import platform
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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

            put("signals.csv", lambda fh: np.savetxt(fh, data, delimiter=",", header=",".join(names),
                                                    comments="", fmt="%.17g"))
            put("signals.npz", lambda fh: np.savez_compressed(fh, t=self.t, **self.signals))
            put("metrics.json", json.dumps(_jsonable(self.metrics), indent=2) + "\n")
            if self.diagram is not None:
                from .diagram.writer import resolved_yaml
                put("diagram.resolved.yaml", resolved_yaml(self.diagram, run["versions"]))
            if plot and self.signals:
                fig = self._figure(pyplot=False)
                put("signals.png", lambda fh: fig.savefig(fh, dpi=110, format="png"))
            for name in RESULT_FILES - written:  # never leave a file of another run
                (folder / name).unlink(missing_ok=True)
            _write_atomic(folder / "run.json", json.dumps(run, indent=2) + "\n")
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
        fig = self._figure(pyplot=path is None, max_panels=max_panels)
        if path is not None:
            fig.savefig(path, dpi=110)
        return fig

    def _figure(self, pyplot: bool, max_panels: int = 8):
        names = list(self.signals)[:max_panels]
        size = (9, 1.9 * max(len(names), 1) + 0.6)
        if pyplot:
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
        return fig


RESULT_FILES = frozenset({"signals.csv", "signals.npz", "metrics.json", "run.json",
                          "diagram.resolved.yaml", "signals.png"})
LOCK_NAME = ".coordsim.lock"
_held_locks: set[str] = set()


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
