"""One look for every figure coordsim draws: a run's ``signals.png`` (:meth:`~.results.Results.plot`),
the figures of ``coordsim reproduce`` and the plots of ``coordsim report``.

The style is a set of sizes and colours (:data:`FONT`, :data:`LINE_WIDTH`, :data:`GRID_ALPHA`,
:data:`DPI`, :data:`REFERENCE`, :data:`COLOURMAP`, the matplotlib colour cycle ``C0``..``C9``)
and three rules:

* a y axis is labelled ``name [unit]`` (:func:`axis_label`); an axis drawn without a y label
  whose lines all show one signal is labelled with that signal's name;
* legends sit beside the axes, right of them (under them in a figure of several columns),
  without a frame (:func:`legend_beside`), never on the data;
* a light grid, titles at 9 pt, axis labels at 8 pt, ticks and legends at 7 pt, figures
  written at :data:`DPI` dots per inch with nothing cut off.

A figure built elsewhere takes the style with :func:`save` (or :func:`finish` and then its own
``savefig``): fonts, grid and legends are restyled on the finished figure, so the code that
draws needs no other change. Importing this module does not import matplotlib.
"""
from __future__ import annotations

import re
from pathlib import Path

FONT = {"title": 9, "label": 8, "tick": 7, "legend": 7}  # points
LINE_WIDTH = 1.0
GRID_ALPHA = 0.3
DPI = 110
REFERENCE = {"color": "black", "ls": "--", "lw": 1.3, "alpha": 0.8}  # a reference drawn under what follows it
COLOURMAP = "viridis"  # a colour standing for a parameter (a delay)


def colour(k: int) -> str:
    """The k-th colour of the cycle every figure uses (matplotlib's ``C0``..``C9``)."""
    return f"C{k % 10}"


def axis_label(name: str, unit: str = "") -> str:
    """``name [unit]``, or ``name`` when the unit is not known ("")."""
    return f"{name} [{unit}]" if unit else name


def legend_beside(ax, ncol: int = 1, above: bool = False, below: bool = False):
    """The legend of ``ax`` right of the axes (``above``: over them, ``below``: under the x
    label, for panels that share a row), frameless, at the legend size; None when nothing is
    labelled."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    if below:  # the pad (in legend font sizes) clears the tick labels and the x label
        return ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
                         fontsize=FONT["legend"], frameon=False, borderaxespad=4.2)
    if above:
        return ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.01), ncol=ncol,
                         fontsize=FONT["legend"], frameon=False, borderaxespad=0)
    return ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=ncol,
                     fontsize=FONT["legend"], frameon=False, borderaxespad=0)


def style_axes(ax) -> None:
    """Fonts and grid of one axes (its title, labels, ticks)."""
    ax.title.set_fontsize(FONT["title"])
    ax.xaxis.label.set_fontsize(FONT["label"])
    ax.yaxis.label.set_fontsize(FONT["label"])
    ax.tick_params(labelsize=FONT["tick"])
    for axis in (ax.xaxis, ax.yaxis):  # the "1e-8" of a scaled axis, at the tick size too
        axis.get_offset_text().set_fontsize(FONT["tick"])
    ax.grid(True, alpha=GRID_ALPHA, which="major")


_CASE = re.compile(r"^(.*?)(?:\[\d+\])?(?: \([^()]*\))?$")  # 'arm.q[1] (case)' -> 'arm.q'


def _signal_of(label: str) -> str:
    m = _CASE.match(label.strip())
    return m.group(1) if m else label


def _last_column(ax) -> bool:
    spec = ax.get_subplotspec() if hasattr(ax, "get_subplotspec") else None
    if spec is None:
        return True
    return spec.colspan.stop == spec.get_gridspec().ncols


def finish(fig) -> None:
    """Give a finished figure the style: fonts, grid, legends beside their axes (right of them;
    under them when a legend sits on an axes with another axes to its right), a y label from
    the one signal an unlabelled axis shows; the suptitle at the title size; then a layout in
    which labels and legends fit (an axes of equal aspect keeps it by its data limits, so that
    the layout can place its neighbours)."""
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    below = any(ax.get_legend() is not None and not _last_column(ax) for ax in axes)
    for ax in fig.axes:
        if ax not in axes:
            ax.tick_params(labelsize=FONT["tick"])
            ax.yaxis.label.set_fontsize(FONT["label"])
            continue
        style_axes(ax)
        if ax.get_aspect() == 1.0 and ax.get_adjustable() == "box":
            ax.set_adjustable("datalim")
        if ax.get_legend() is not None:
            legend = ax.get_legend()
            ncol = getattr(legend, "_ncols", 1)
            legend.remove()
            legend_beside(ax, ncol=ncol, below=below)
        if not ax.get_ylabel():
            names = {_signal_of(line.get_label()) for line in ax.get_lines()
                     if not line.get_label().startswith("_")}
            if len(names) == 1:
                ax.set_ylabel(names.pop(), fontsize=FONT["label"])
    if getattr(fig, "_suptitle", None) is not None:
        fig._suptitle.set_fontsize(FONT["title"])
    try:
        fig.tight_layout()
    except (ValueError, RuntimeError):  # a layout that cannot be solved: bbox_inches='tight' still saves it all
        pass


def save(fig, path: str | Path, **savefig_kw) -> Path:
    """:func:`finish` the figure and write it to ``path`` at :data:`DPI` (``bbox_inches='tight'``:
    legends beside the axes are kept); returns the path."""
    finish(fig)
    savefig_kw.setdefault("dpi", DPI)
    savefig_kw.setdefault("bbox_inches", "tight")
    fig.savefig(path, **savefig_kw)
    return Path(path) if not hasattr(path, "write") else path
