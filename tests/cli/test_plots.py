"""signals.png: what each panel shows (Results.panels) and how the figure draws it."""
from __future__ import annotations

import numpy as np
import pytest

from coordsim.engine.results import describe_signals

LOOP = """
name: plot_check
simulation: {duration: 2.0, max_step: 0.01}
blocks:
  ref: {type: step, step_time: 0.5, final: 1.0, unit: m}
  ctrl: {type: pid, sample_time: 0.1, kp: 3.0, ki: 2.0}
  plant: {type: transfer_function, num: [1.0], den: [0.5, 1.0]}
  offset: {type: constant, value: 2.5, unit: m}
  flag: {type: step, step_time: 1.0, sample_time: 0.1}
  held: {type: unit_delay, sample_time: 0.1}
  shifted: {type: sum, signs: "++"}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
  - ref.y -> held.u
  - held.y -> shifted.u1
  - offset.y -> shifted.u2
log: [ref.y, plant.y, ctrl.u, offset.y, flag.y, held.y, shifted.y]
metrics:
  - {name: rmse, kind: rmse, signal: plant.y, reference: ref.y}
"""


@pytest.fixture(scope="module")
def res(tmp_path_factory):
    from coordsim.engine.simulate import simulate

    path = tmp_path_factory.mktemp("plots") / "loop.yaml"
    path.write_text(LOOP)
    return simulate(path)


def test_units_and_time_domains_of_the_logged_signals(res):
    info = res.signal_info
    assert info["ref.y"] == {"unit": "m", "domain": "continuous", "steps": False}  # a function of t
    assert info["plant.y"]["domain"] == "continuous" and not info["plant.y"]["steps"]
    assert info["ctrl.u"]["domain"] == "discrete" and info["ctrl.u"]["steps"]
    assert info["held.y"] == {"unit": "m", "domain": "discrete", "steps": True}  # the unit of its input
    # stateless, fed by a held and a constant signal: inherited, piecewise constant, in m
    assert info["shifted.y"] == {"unit": "m", "domain": "inherited", "steps": True}
    assert res.unit("plant.y") == "" and res.unit("held.y[0]") == "m"


def test_a_reference_is_drawn_over_its_signal_with_the_error_below(res):
    panels, constant, same = res.panels()
    first, errors = panels[0], panels[1]
    assert [ln.label for ln in first.lines] == ["ref.y (reference)", "plant.y"]
    assert first.lines[0].reference and first.ylabel == "y [m]"
    np.testing.assert_array_equal(first.lines[1].values, res["plant.y"])
    # the error panel: signal - reference, labelled with its RMS, which is the metric's value
    (err,) = errors.lines
    np.testing.assert_allclose(err.values[:, 0], res["plant.y"][:, 0] - res["ref.y"][:, 0], rtol=0, atol=0)
    rms = np.sqrt(np.mean((res["plant.y"] - res["ref.y"]) ** 2))
    assert rms == pytest.approx(res.metrics["rmse"], rel=1e-12)
    assert f"RMS {rms:.3g}" in err.label and errors.ylabel == "y - reference [m]"
    drawn = [ln.label for p in panels[2:] for ln in p.lines]
    assert "plant.y" not in drawn and "ref.y" not in drawn  # not drawn twice


def test_flat_and_flag_signals_are_not_given_a_panel_each(res):
    panels, constant, same = res.panels()
    assert constant == {"offset.y": 2.5}
    flags = [p for p in panels if p.flags]
    assert len(flags) == 1 and [ln.label for ln in flags[0].lines] == ["flag.y"]
    names = [p.name for p in panels[2:] if not p.flags]
    assert names == ["ctrl.u", "held.y", "shifted.y"]
    assert same == {}


def test_a_signal_equal_to_another_is_named_not_drawn(res):
    from dataclasses import replace

    twin = replace(res, signals={**res.signals, "copy.y": res.signals["ctrl.u"].copy()})
    panels, _, same = twin.panels()
    assert same == {"copy.y": "ctrl.u"} and "copy.y" not in [p.name for p in panels]


def test_figure_draws_steps_only_for_discrete_signals_and_legends_beside_the_axes(res, tmp_path):
    fig = res.plot(tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 10_000
    fig.canvas.draw()
    styles = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            styles[line.get_label()] = line.get_drawstyle()
        legend = ax.get_legend()
        if legend is not None:  # off the data: entirely right of the axes or above them
            box, frame = legend.get_window_extent(), ax.get_window_extent()
            assert box.x0 >= frame.x1 or box.y0 >= frame.y1, ax.get_ylabel()
    assert styles["plant.y"] == "default" and styles["ref.y (reference)"] == "default"
    assert styles["ctrl.u"] == "steps-post" and styles["held.y"] == "steps-post"
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[:2] == ["y [m]", "y - reference [m]"] and "held.y [m]" in labels and "ctrl.u" in labels
    # the comparison and its errors share the first row, side by side; the other panels are full width
    first, errors, third = (ax.get_position() for ax in fig.axes[:3])
    assert first.y0 == pytest.approx(errors.y0) and first.x1 < errors.x0
    assert third.y1 < first.y0 and third.width > 1.5 * first.width
    footer = " ".join(t.get_text() for t in fig.texts)
    assert "constant: offset.y = 2.5" in footer


def test_describe_signals_of_a_vector_reference_by_element(tmp_path):
    from coordsim.engine.build import build_system
    from coordsim.engine.diagram.reader import load_diagram
    from coordsim.engine.simulate import simulate

    path = tmp_path / "arm.yaml"
    path.write_text("""
name: vec
simulation: {duration: 1.0}
blocks:
  traj: {type: move, start: [0.0, 0.0], end: [1.0, -1.0], t1: 1.0, unit: rad}
  late: {type: unit_delay, sample_time: 0.1, size: 2}
connections:
  - traj.y -> late.u
log: [traj.y, late.y]
metrics:
  - {name: e0, kind: rmse, signal: "late.y[0]", reference: "traj.y[0]"}
""")
    assert describe_signals(build_system(load_diagram(path)))["late.y"]["unit"] == "rad"
    res = simulate(path)
    panels, _, _ = res.panels()
    assert [ln.label for ln in panels[0].lines] == ["traj.y[0] (reference)", "late.y[0]"]
    assert panels[0].ylabel == "y [rad]"
    rest = {p.name: [ln.label for ln in p.lines] for p in panels[2:]}
    assert rest == {"traj.y": ["[1]"], "late.y": ["[1]"]}  # element 0 is in the comparison
