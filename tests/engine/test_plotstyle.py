"""The shared figure style: legends off the data, one set of font sizes, y labels, every figure
of run / reproduce / report through it."""
from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coordsim.engine import plotstyle  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_save_moves_legends_off_the_data_and_sets_the_sizes(tmp_path):
    fig, axes = plt.subplots(2, 1)
    t = np.linspace(0, 1, 50)
    axes[0].plot(t, np.sin(t), label="arm.q[0] (exact)")
    axes[0].plot(t, np.cos(t), label="arm.q[1] (exact)")
    axes[0].legend(loc="upper right", fontsize=12)  # on the data, as drawn
    axes[1].plot(t, t, label="ctrl.u")
    axes[1].legend()
    axes[1].set_title("big", fontsize=20)
    out = plotstyle.save(fig, tmp_path / "f.png")
    assert out.is_file() and out.stat().st_size > 0
    renderer = fig.canvas.get_renderer()
    for ax in axes:
        legend = ax.get_legend()
        assert legend is not None and not legend.get_frame_on()
        assert not _overlap(legend.get_window_extent(renderer), ax.get_window_extent(renderer))
        assert {t.get_fontsize() for t in legend.get_texts()} == {plotstyle.FONT["legend"]}
        assert ax.yaxis.label.get_fontsize() == plotstyle.FONT["label"]
        assert ax.yaxis.get_offset_text().get_fontsize() == plotstyle.FONT["tick"]
    assert axes[1].title.get_fontsize() == plotstyle.FONT["title"]
    # an unlabelled axis showing one signal is labelled with it
    assert axes[0].get_ylabel() == "arm.q" and axes[1].get_ylabel() == "ctrl.u"
    plt.close(fig)


def test_legends_of_side_by_side_axes_go_under_them(tmp_path):
    fig, axes = plt.subplots(1, 2, figsize=(8, 3))
    for ax in axes:
        ax.plot([0, 1], [0, 1], label="a long label of a margin 12.3 ms")
        ax.legend()
    plotstyle.save(fig, tmp_path / "g.png")
    renderer = fig.canvas.get_renderer()
    boxes = [ax.get_window_extent(renderer) for ax in axes]
    for ax, box in zip(axes, boxes):
        lb = ax.get_legend().get_window_extent(renderer)
        assert lb.y1 <= box.y0 and not any(_overlap(lb, b) for b in boxes)
    plt.close(fig)


def test_axis_labels_carry_units():
    assert plotstyle.axis_label("arm.q", "rad") == "arm.q [rad]" and plotstyle.axis_label("flag") == "flag"


def test_every_figure_writer_goes_through_the_style():
    """reproduce's and report's figures are saved by plotstyle.save; no savefig of their own."""
    for rel in ("engine/reproduce/reproduce.py", "engine/report/report.py"):
        text = (ROOT / rel).read_text()
        assert "plotstyle.save(fig" in text, rel
        assert not re.search(r"\bfig\.savefig\(", text), rel
