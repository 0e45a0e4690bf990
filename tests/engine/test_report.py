"""`coordsim report`: the analysis section, growth estimates, and the report on the ch8 arm."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from coordsim.cli import main as cli_main
from coordsim.engine.report import report as rp
from coordsim.engine.analysis.computing_delay import computed_torque_margins
from coordsim.engine.errors import DiagramError
from coordsim.engine.simulate import simulate
from coordsim.engine.sweep.sweep import InlineExecutor, ProcessExecutor

ROOT = Path(__file__).resolve().parents[2]
CH8 = ROOT / "diagrams" / "ch8_delay_margins.yaml"


def _variant(tmp_path, name="ch8.yaml", **analysis):
    """The bundled ch8 diagram with its analysis section changed (None removes a key)."""
    data = yaml.safe_load(CH8.read_text())
    data.pop("reproduce", None)
    for k, v in analysis.items():
        if v is None:
            data["analysis"].pop(k, None)
        else:
            data["analysis"][k] = v
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# --------------------------------------------------------------------------- pieces


@pytest.mark.parametrize("rho", [0.97, 0.995, 1.004, 1.03])
def test_estimate_growth_recovers_a_known_factor(rho):
    Ts, h = 0.01, 0.001
    t = np.arange(0, 8.0, h)
    k = t / Ts
    e = 1e-4 * rho ** k * np.cos(2 * np.pi * 3.0 * t + 0.3)
    e = np.column_stack([e, 0.5 * e]) + 1e-18 * np.random.default_rng(0).standard_normal((t.size, 2))
    g = rp.estimate_growth(t, e, Ts, window=1 / 3.0)
    assert g["windows"] >= 3
    assert g["rho"] == pytest.approx(rho, abs=2e-4)
    assert rp.sim_verdict({"status": "ok", "rho_sim": g["rho"]}) is (rho < 1)


def test_growth_verdict_without_a_fit():
    assert rp.sim_verdict({"status": "diverged", "rho_sim": None}) is False
    assert rp.sim_verdict({"status": "ok", "rho_sim": None, "env_first": 1.0, "env_last": 1e-6}) is True
    assert rp.sim_verdict({"status": "error"}) is None


def test_delay_overrides_split_whole_samples_and_fraction():
    d = {"fraction": "cd.delay", "samples": "hold.n", "Ts": 0.01}
    assert rp.delay_overrides(0.0, d) == {"hold.n": 0, "cd.delay": 0.0}
    o = rp.delay_overrides(0.053, d)
    assert o["hold.n"] == 5 and o["cd.delay"] == pytest.approx(0.003, abs=1e-15)
    assert rp.delay_overrides(0.06, d) == {"hold.n": 6, "cd.delay": 0.0}
    assert rp.delay_overrides(0.007, {"fraction": "cd.delay", "Ts": 0.01}) == {"cd.delay": 0.007}
    with pytest.raises(DiagramError, match="needs 'samples'"):
        rp.delay_overrides(0.012, {"fraction": "cd.delay", "Ts": 0.01})


def test_delay_grid():
    assert rp.delay_grid([0.0, 0.02, 0.01], 0.05, 0.01, [0.01, 0.03]) == [0.0, 0.01, 0.02, 0.03]
    g = rp.delay_grid({"up_to_margin": 1.2, "points": 4}, 0.05, 0.01)
    assert g == pytest.approx([0.0, 0.02, 0.04, 0.06])
    assert rp.delay_grid({"from": 0.0, "to": 0.01, "step": 0.005}, 1.0, 0.01) == pytest.approx([0, 0.005, 0.01])


def test_read_analysis_of_the_bundled_diagram():
    spec = rp.read_analysis(CH8)
    assert [lp.name for lp in spec.loops] == ["group 1", "group 2", "group 3"]
    g1 = spec.loops[0]
    # each loop linearised from the diagram with its overrides (and gravity off at the operating point)
    lin = g1.linear
    assert lin.break_at == ("cdelay", "y") and lin.source == ("hold", "y") and g1.Ts == 0.01
    assert set(lin.continuous_blocks()) == {"arm"} and set(lin.discrete_blocks()) == {"servo", "hold"}
    assert g1.op_set == {"hold.n": 0, "cdelay.delay": 0.0, "arm.g": 0.0, "servo.g": 0.0}
    assert g1.set == {"servo.kp": 157.90, "servo.kd": 18.85}
    assert "servo.kp = 157.9" in lin.describe() and "arm.g = 0.0" in lin.describe()
    assert spec.delay == {"fraction": "cdelay.delay", "samples": "hold.n", "Ts": 0.01}
    assert [o.stable for o in g1.observations] == [True, False]


def test_analysis_section_errors_are_located(tmp_path):
    p = _variant(tmp_path, "a.yaml", loops=[{"name": "x", "break_at": "cdelay", "gain": 1}])
    with pytest.raises(DiagramError, match=r"a\.yaml:\d+:\d+: unknown key 'gain' in an analysis loop"):
        rp.read_analysis(p)
    p = _variant(tmp_path, "b.yaml", delay={"fraction": "hold.n"})
    with pytest.raises(DiagramError, match="fraction must name the 'delay' parameter of a computing_delay block"):
        rp.read_analysis(p)
    p = _variant(tmp_path, "c.yaml", loops=[{"name": "x", "break_at": "arm"}])
    with pytest.raises(DiagramError, match=r"c\.yaml:\d+:\d+: analysis loop: 'break_at' must be a computing_delay "
                                           r"block or an output of a discrete block; 'arm' \(two_link_arm\) is continuous"):
        rp.read_analysis(p)
    p = _variant(tmp_path, "e.yaml", loops=[{"name": "x", "operating_point": "sometime"}])
    with pytest.raises(DiagramError, match=r"e\.yaml:\d+:\d+: analysis loop 1: 'operating_point' must be initial"):
        rp.read_analysis(p)
    # the arm off gravity-free regulation: gravity at q = 0 is no kink, the loop linearises
    p = _variant(tmp_path, "f.yaml", operating_point="initial")
    assert [lp.name for lp in rp.read_analysis(p).loops] == ["group 1", "group 2", "group 3"]
    assert rp.check_analysis(p) == [] and rp.check_analysis(tmp_path / "e.yaml") != []
    data = yaml.safe_load(CH8.read_text())
    del data["analysis"], data["reproduce"]
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(DiagramError, match="no 'analysis' section"):
        rp.read_analysis(tmp_path / "d.yaml")


def test_margins_table_matches_the_analysis_library(tmp_path, capsys):
    p = _variant(tmp_path, cost=None, cross_check=None)
    rc = cli_main(["report", str(p), "-o", str(tmp_path / "out"), "--executor", "inline"])
    out = capsys.readouterr().out
    assert rc == 0 and "exact sampled-data delay margin: 53.02 ms" in out
    assert "model: loop broken at cdelay.y" in out and "arm (two_link_arm)" in out
    assert (tmp_path / "out" / "report.html").is_file() and (tmp_path / "out" / "poles.png").is_file()
    md = (tmp_path / "out" / "report.md").read_text()
    # Table 8.1's bounds, computed (Eq. 8.17) from the linearised loop, beside the seed's printed ones
    assert "| Eq. 8.17 first-order bound | approximation, continuous (Eq. 8.17) | 53.05 ms | 21.22 ms | 10.61 ms |" in md
    assert "| seed's printed bound (Table 8.1) | reference, not computed | 53 ms | 21.2 ms | 10.6 ms |" in md
    # the library's computed-torque figures (the double integrator under PD) equal the linearised loop's
    for (kp, kd), col in zip(((157.90, 18.85), (986.96, 47.12), (3947.84, 94.25)), range(3)):
        ref = computed_torque_margins(kp, kd, 0.01, alpha=0.1)
        for key, label in (("continuous", "continuous delay margin"), ("sampled", "exact sampled-data delay margin"),
                           ("displacement", "Eq. 8.21 pole-displacement bound, corrected")):
            line = next(ln for ln in md.splitlines() if ln.startswith(f"| {label} |"))
            assert line.split(" | ")[2 + col].strip(" |").split(" (alpha")[0] == f"{ref[key].value * 1e3:.4g} ms"
    assert "Cross-check" not in md


def test_losses_table_equals_direct_runs(tmp_path):
    cases = [{"label": "no loss"},
             {"label": "10 lost at 12.5 s", "set": {"cdelay.loss_start": 12.5, "cdelay.loss_count": 10}}]
    variants = [{"label": "group 1"}, {"label": "group 2", "set": {"servo.kp": 986.96, "servo.kd": 47.12}}]
    p = _variant(tmp_path, loops=[], cost=None, cross_check=None, delay=None,
                 losses={"metric": "J", "variants": variants, "cases": cases})
    rep = rp.report(p, tmp_path / "out", executor=InlineExecutor())
    lost = {"cdelay.loss_start": 12.5, "cdelay.loss_count": 10}
    g2 = {"servo.kp": 986.96, "servo.kd": 47.12}
    direct = [simulate(p).metrics["J"], simulate(p, g2).metrics["J"],
              simulate(p, lost).metrics["J"], simulate(p, {**g2, **lost}).metrics["J"]]
    assert [r["J"] for r in rep.losses] == direct and direct[2] != direct[0]
    assert [(r["case"], r["variant"]) for r in rep.losses][1:3] == [("no loss", "group 2"), ("10 lost at 12.5 s", "group 1")]
    assert rep.losses[3]["change_percent"] == pytest.approx((direct[3] / direct[1] - 1) * 100)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Lost outputs" in md and "| case | group 1 | change | group 2 | change |" in md


# --------------------------------------------------------------------------- the whole report


@pytest.fixture(scope="module")
def ch8_report(tmp_path_factory):
    """The report on the ch8 computed-torque arm with two gain groups and a short delay grid."""
    tmp = tmp_path_factory.mktemp("ch8")
    data = yaml.safe_load(CH8.read_text())
    loops = data["analysis"]["loops"]
    cost = dict(data["analysis"]["cost"], delays={"up_to_margin": 1.2, "points": 4})
    p = _variant(tmp, loops=[loops[0], loops[2]], cost=cost)
    with ProcessExecutor(2) as ex:
        return rp.report(p, tmp / "report", executor=ex)


def test_report_files_are_written(ch8_report):
    f = ch8_report.files
    for key in ("markdown", "html", "poles", "cost_plot", "cost_csv", "cross_check_csv"):
        assert Path(f[key]).is_file() and Path(f[key]).stat().st_size > 0, key
    assert Path(f["poles"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = Path(f["html"]).read_text()
    assert html.startswith("<!DOCTYPE html>") and '<img src="poles.png"' in html and "<table>" in html
    md = Path(f["markdown"]).read_text()
    for heading in ("## Delay margins", "## Poles versus delay", "## Cost versus delay",
                    "## Cross-check: simulation against analysis"):
        assert heading in md


def test_cross_check_agrees_for_the_computed_torque_loop(ch8_report):
    checks = ch8_report.checks
    assert ch8_report.agree is True
    kinds = [(c.loop, c.kind) for c in checks]
    assert kinds.count(("group 1", "below margin")) == 1 and kinds.count(("group 3", "above margin")) == 1
    for c in checks:
        m = ch8_report.margins[c.loop]["sampled"].value
        assert c.predicted_stable == (c.delay < m)
        assert c.rho_sim is not None and c.rho_sim == pytest.approx(c.rho_analysis, abs=2e-3)
    # the seed's observations: group 1 stable with 5 Ts, unstable with 6 Ts; group 3 unstable at 7 ms
    obs = {(c.loop, round(c.delay, 6)): (c.seed_stable, c.sim_stable) for c in checks if c.kind == "observation"}
    assert obs == {("group 1", 0.05): (True, True), ("group 1", 0.06): (False, False),
                   ("group 3", 0.007): (False, False)}
    md = Path(ch8_report.files["markdown"]).read_text()
    assert "Simulation and analysis agree on 7 of 7 checks." in md
    assert "predict 3 of 3 of the seed's observations" in md


def test_cost_versus_delay_rises_and_diverges_beyond_the_margin(ch8_report):
    rows = [r for r in ch8_report.cost if r["loop"] == "group 3"]
    m = ch8_report.margins["group 3"]["sampled"].value
    below = [r for r in rows if r["delay"] < 0.99 * m]
    assert len(below) >= 2 and all(r["status"] == "ok" for r in below)
    js = [r["J"] for r in sorted(below, key=lambda r: r["delay"])]
    assert js == sorted(js)  # more delay, more cost
    assert all(r["status"] == "diverged" for r in rows if r["delay"] > 1.01 * m)


def test_cli_report_rejects_a_bad_section(tmp_path, capsys):
    bad = _variant(tmp_path, "bad.yaml", cost={"metric": "J", "delays": "many"})
    assert cli_main(["report", str(bad), "-o", str(tmp_path / "r2"), "--executor", "inline"]) == 1
    assert "cost.delays" in capsys.readouterr().err


# --------------------------------------------------------------------------- real-time section


def _md_rows(md: str, first_cell: str) -> list[list[str]]:
    return [[c.strip() for c in ln.strip().strip("|").split(" | ")] for ln in md.splitlines()
            if ln.startswith(f"| {first_cell} |")]


@pytest.fixture(scope="module")
def margins_only_report(tmp_path_factory):
    """The ch8 report with one loop, no simulations: margins, poles and the real-time section."""
    tmp = tmp_path_factory.mktemp("rt")
    data = yaml.safe_load(CH8.read_text())
    p = _variant(tmp, loops=[data["analysis"]["loops"][0]], cost=None, cross_check=None)
    return rp.report(p, tmp / "out", executor=InlineExecutor())


def _analytic_fractional(xi, system_delay=1.5, Ts=1.0):
    """ZOH of 1/(1 + s) with input delay m Ts + tau, from the definition (independent of
    delay_margins): G(z) = (g0 z + g1) / (z^(m+1) (z - e^-Ts)), g0 = 1 - e^-(Ts - tau),
    g1 = e^-(Ts - tau) - e^-Ts; with tau = 0 G(z) = (1 - e^-Ts) / (z^m (z - e^-Ts))."""
    total = system_delay + xi
    m = int(np.floor(total / Ts + 1e-12))
    tau = total - m * Ts
    a = np.exp(-Ts)
    if tau < 1e-12:
        return 1 - a, [], [0.0] * m + [a]
    g0, g1 = 1 - np.exp(-(Ts - tau)), np.exp(-(Ts - tau)) - a
    return g0, [-g1 / g0], [0.0] * (m + 1) + [a]


def test_report_shows_eq_8_6_and_8_7_computed_beside_the_seed(margins_only_report):
    md = Path(margins_only_report.files["markdown"]).read_text()
    assert "## Real-time requirements (Sec. 8.2.3, 8.4, 8.5)" in md
    # the seed's printed pulse transfer functions (Sec. 8.2.3), typed here as the expected values
    seed = {"Eq. 8.6": ("0.5934", "-0.0652", "0, 0, 0, 0.3679"), "Eq. 8.7": ("0.1813", "-2.4872", "0, 0, 0.3679")}
    for eq, (gain, zero, poles) in seed.items():
        (row,) = _md_rows(md, eq)
        # columns: equation, xi, delay, gain ours, gain seed, zeros ours, zeros seed, poles ours, poles seed, match
        assert (row[3], row[5], row[7]) == (gain, zero, poles), row
        assert (row[4], row[6], row[8]) == (gain, zero, poles), row
        assert row[9] == "yes"
    assert "Eq. 8.6: G(z) = 0.5934 (z + 0.0652) / (z^3 (z - 0.3679))" in md
    assert "Eq. 8.7: G(z) = 0.1813 (z + 2.4872) / (z^2 (z - 0.3679))" in md
    # the figures behind the table are the analysis library's, equal to the analytic ZOH
    for case in margins_only_report.realtime["examples"]["fractional_delay"]:
        g, zs, ps = _analytic_fractional(case["xi"])
        ours = case["ours"]
        assert ours["gain"] == pytest.approx(g, abs=1e-12)
        assert np.allclose(np.sort(np.real(ours["zeros"])), np.sort(zs), atol=1e-9)
        assert np.allclose(np.sort(np.real(ours["poles"])), np.sort(ps), atol=1e-9)


def test_report_shows_eq_8_23_and_table_8_3(margins_only_report):
    md = Path(margins_only_report.files["markdown"]).read_text()
    assert "| -5 | 5 | 0 | 0.5 | 0.001 | 13 | 13 | 13 |" in md
    assert "| total (ours) | 451 | 272 | 16 | 16 |" in md
    assert "| total (seed; reference) | 451 | 272 | 16 | 16 |" in md
    ex = margins_only_report.realtime["examples"]
    assert ex["kbc_iterations"]["seed_form"] == 13 and ex["kbc_iterations"]["general"] == 13
    c = ex["perceptron"]["count"]
    assert (c.multiplications, c.additions, c.divisions, c.exponentials) == (451, 272, 16, 16)
    # the ch8 arm has no coordinator: said so, nothing timed
    assert "The diagram has no coordinator block" in md
    assert margins_only_report.realtime["timing"] == []


@pytest.mark.parametrize("xi", [0.0, 0.25, 0.5, 0.6, 0.3, 0.999, 1.0, 1.7])
def test_pulse_transfer_function_of_the_fractional_delay_model(xi):
    import control
    from coordsim.engine.analysis.delay_margins import fractional_delay_c2d
    got = rp.pulse_transfer_function(fractional_delay_c2d(control.tf([1.0], [1.0, 1.0]), 1.0, delay=1.5 + xi))
    g, zs, ps = _analytic_fractional(xi)
    assert got["gain"] == pytest.approx(g, rel=1e-10)
    assert np.allclose(np.sort(np.real(got["zeros"])), np.sort(zs), atol=1e-9) and len(got["zeros"]) == len(zs)
    assert np.allclose(np.sort(np.real(got["poles"])), np.sort(ps), atol=1e-9) and len(got["poles"]) == len(ps)


def test_zpk_text():
    assert rp.zpk_text(0.5, [-0.25], [0, 0, 0.5]) == "0.5000 (z + 0.2500) / (z^2 (z - 0.5000))"
    assert rp.zpk_text(2.0, [], [0, 1.0]) == "2.0000 1 / (z (z - 1.0000))"


def _formula_8_3(N, N1, N2):
    """Table 8.3's closed-form totals (M, A, D, E), independent of analysis.py."""
    return (5 * N * N1 + 5 * N1 * N2 + N * N1 * N2 + N1 + N2, 2 * N * N1 + 2 * N1 + 2 * N2 + 4 * N1 * N2 + N * N1 * N2,
            N1 + N2, N1 + N2)


def test_nn_block_counts_of_an_nnbc_and_an_nn_controller():
    import coordsim.blocks  # noqa: F401  (registers the block types)
    from coordsim.engine.block import REGISTRY
    nnbc = REGISTRY["nnbc"].from_params("nnbc", {"hidden": 15, "hidden_size": 4}, 0.01)
    c = rp.nn_block_counts(nnbc)
    assert c.nodes == (4, 15, 1)
    tot = [(oc.multiplications, oc.additions, oc.divisions, oc.exponentials) for _, _, oc in c.counts]
    # nodes as scalars: the seed's example; vector nodes of dimension 4: four times it; scalar network 16-60-4
    assert tot == [_formula_8_3(4, 15, 1), tuple(4 * x for x in _formula_8_3(4, 15, 1)), _formula_8_3(16, 60, 4)]
    nc = REGISTRY["nn_controller"].from_params("nc", {"u_min": 0.0, "u_max": 1.0, "hidden": 3, "taps_yd": 3,
                                                      "taps_e": 3}, 8.0)
    c = rp.nn_block_counts(nc)
    assert c.nodes == (6, 3, 1) and len(c.counts) == 1 and c.counts[0][1] == "exact"
    oc = c.counts[0][2]
    assert (oc.multiplications, oc.additions, oc.divisions, oc.exponentials) == _formula_8_3(6, 3, 1)
    assert rp.nn_block_counts(REGISTRY["gain"].from_params("g", {"k": 1.0})) is None


def test_kbc_block_iterations():
    import coordsim.blocks  # noqa: F401
    from coordsim.engine.block import REGISTRY
    kbc = REGISTRY["kbc"].from_params("k", {"a0": -5.0, "b0": 5.0, "epsilon": 0.01, "delta": 0.001, "size": 2}, 1.0)
    r = rp.kbc_block_iterations(kbc)
    (s,) = r.searches
    # Eq. 8.23 by hand: ceil((ln 10 - ln 0.001)/ln 2 - 1) = ceil(12.29) = 13
    assert s[6] == 13 and s[7] == 13 and r.unrolled_per_search == 13 and r.per_sample == 26
    skew = REGISTRY["kbc"].from_params("k", {"a0": -5.0, "b0": 5.0, "K": 0.3, "epsilon": 0.01, "delta": 0.001}, 1.0)
    (s,) = rp.kbc_block_iterations(skew).searches
    # K = 0.3: steps 5 * 0.7 * 0.7^(n-1) <= 0.001 first at n = 1 + ceil(ln(3500)/ln(1/0.7)) = 24
    assert s[6] is None and s[7] == 24 and "K = 0.5 only" in s[8]


def test_block_step_function_is_the_blocks_outputs_then_update():
    import casadi as ca
    import coordsim.blocks  # noqa: F401
    from coordsim.engine.block import REGISTRY, Context
    nc = REGISTRY["nn_controller"].from_params("nc", {"u_min": 0.0, "u_max": 1.0}, 8.0)
    f = rp.block_step_function(nc)
    z0 = np.asarray(nc.initial_dstate(), float)
    u = {"yd": ca.DM([0.7]), "y": ca.DM([0.2])}
    ctx = Context(ca.DM(16.0), ca.DM(2.0), ca.DM.zeros(0, 1), ca.DM(z0), u, ca.DM.zeros(0, 1), 8.0)
    want_y = np.asarray(nc.outputs(ctx)["u"], float).ravel()
    want_z = np.asarray(nc.update(ctx), float).ravel()
    zn, y = f(z0, 2.0, ca.DM.zeros(0, 1), [0.7, 0.2])
    assert np.allclose(np.asarray(y).ravel(), want_y, atol=1e-14)
    assert np.allclose(np.asarray(zn).ravel(), want_z, atol=1e-14)


def test_realtime_section_for_the_kbc_blocks_of_a_diagram(tmp_path):
    data = yaml.safe_load((ROOT / "diagrams" / "ch3_linear_kbc.yaml").read_text())
    data.pop("reproduce", None)
    data["analysis"] = {"realtime": {"examples": False, "repeat": 20, "batch": 10}}
    p = tmp_path / "kbc.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    rep = rp.report(p, tmp_path / "out")
    md = Path(rep.files["markdown"]).read_text()
    assert "Eq. 8.6" not in md and "### Eq. 8.23 for the diagram's KBC blocks" in md
    for name in ("kbc_ratio", "kbc_affine"):
        (row,) = _md_rows(md, name + " | kbc | each channel")
        assert row[6:11] == ["13", "13", "50", "13", "13"], row
    rt = rep.realtime
    assert rt["operating_point"].startswith("inputs: the diagram's own signals at t = 0 s")
    paths = {(t.block, t.path, t.how.split(",")[0]) for t in rt["timing"]}
    from coordsim.engine.native import compiler
    impl = ["CasADi VM"] + (["native C"] if compiler() else [])
    for name in ("kbc_ratio", "kbc_affine"):
        assert {x[1] for x in paths if x[0] == name} == set(impl)
    for t in rt["timing"]:
        assert len(t.time.samples) == 20 and 0 < t.time.median <= t.time.worst < 1.0
    lines = [ln for ln in md.splitlines() if ln.startswith("| kbc_ratio |") and "sample time Ts of kbc_ratio" in ln]
    assert len(lines) == 1 and lines[0].endswith("| met |") and "| 1000 ms |" in lines[0]
    assert Path(rep.files["timing_csv"]).read_text().count("\n") == len(rt["timing"]) + 1


def test_realtime_option(tmp_path):
    p = _variant(tmp_path, "off.yaml", loops=[], cost=None, cross_check=None, delay=None, realtime=False)
    rep = rp.report(p, tmp_path / "out")
    assert "Real-time" not in Path(rep.files["markdown"]).read_text() and rep.realtime == {}
    p = _variant(tmp_path, "bad.yaml", realtime={"jit": "maybe", "repeat": 0})
    with pytest.raises(DiagramError) as exc:
        rp.read_analysis(p)
    text = str(exc.value)
    assert "'jit' must be auto, on or off" in text and "'repeat' must be an integer >= 1" in text
    p = _variant(tmp_path, "bad2.yaml", realtime={"jit": "on", "extra": 1})
    with pytest.raises(DiagramError, match="unknown key 'extra' in analysis 'realtime'"):
        rp.read_analysis(p)


def test_loops_at_instants_of_a_trajectory_and_at_the_steady_state(tmp_path):
    """An operating point per instant (one loop each, the later ones from a run) and the steady
    state of a run: the mass-spring-damper loop is linear, so every point gives one margin."""
    msd = ROOT / "diagrams" / "examples" / "msd_pi_delay.yaml"
    data = yaml.safe_load(msd.read_text())
    data["analysis"] = {"loops": [{"name": "msd", "operating_point": [0.0, 1.0], "block": "pi"},
                                  {"name": "msd steady", "operating_point": {"at": "steady_state"}}],
                        "realtime": False}
    p = tmp_path / "msd.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    rep = rp.report(p, tmp_path / "out", executor=InlineExecutor())
    assert list(rep.margins) == ["msd (t = 0 s)", "msd (t = 1 s)", "msd steady"]
    vals = [f["sampled"].value for f in rep.margins.values()]
    assert vals[1] == pytest.approx(vals[0], rel=1e-9) and vals[2] == pytest.approx(vals[0], rel=1e-9)
    assert "run at t = 1 s" in rep.models["msd (t = 1 s)"] and "steady state" in rep.models["msd steady"]
    data["analysis"]["loops"][0]["block"] = "setpoint"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(DiagramError, match="block 'setpoint' is not on the loop"):
        rp.read_analysis(p)
