"""`coordsim report`: the analysis section, growth estimates, and the report on the ch8 arm."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from coordsim.cli import main as cli_main
from coordsim.engine import report as rp
from coordsim.engine.analysis import computed_torque_margins
from coordsim.engine.errors import DiagramError
from coordsim.engine.simulate import simulate
from coordsim.engine.sweep import InlineExecutor, ProcessExecutor

ROOT = Path(__file__).resolve().parents[1]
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
    # gains and Ts read from the servo block with the loop's overrides applied
    assert g1.kp.tolist() == [157.90, 157.90] and g1.kd.tolist() == [18.85, 18.85] and g1.Ts == 0.01
    assert spec.loops[2].kp.tolist() == [3947.84, 3947.84]
    assert spec.delay == {"fraction": "cdelay.delay", "samples": "hold.n", "Ts": 0.01}
    assert [o.stable for o in g1.observations] == [True, False]


def test_analysis_section_errors_are_located(tmp_path):
    p = _variant(tmp_path, "a.yaml", loops=[{"name": "x", "block": "servo", "gain": 1}])
    with pytest.raises(DiagramError, match=r"a\.yaml:\d+:\d+: unknown key 'gain' in analysis loop 1"):
        rp.read_analysis(p)
    p = _variant(tmp_path, "b.yaml", delay={"fraction": "hold.n"})
    with pytest.raises(DiagramError, match="fraction must name the 'delay' parameter of a computing_delay block"):
        rp.read_analysis(p)
    p = _variant(tmp_path, "c.yaml", loops=[{"name": "x", "block": "arm"}])
    with pytest.raises(DiagramError, match="'arm' is not a discrete computed_torque block"):
        rp.read_analysis(p)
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
    assert (tmp_path / "out" / "report.html").is_file() and (tmp_path / "out" / "poles.png").is_file()
    md = (tmp_path / "out" / "report.md").read_text()
    # Table 8.1's bounds, computed (Eq. 8.17), beside the seed's printed ones
    assert "| Eq. 8.17 first-order bound | approximation, continuous (Eq. 8.17) | 53.05 ms | 21.22 ms | 10.61 ms |" in md
    assert "| seed's printed bound (Table 8.1) | reference, not computed | 53 ms | 21.2 ms | 10.6 ms |" in md
    for (kp, kd), col in zip(((157.90, 18.85), (986.96, 47.12), (3947.84, 94.25)), range(3)):
        ref = computed_torque_margins(kp, kd, 0.01, alpha=0.1)
        for key, label in (("continuous", "exact continuous margin"), ("sampled", "exact sampled-data margin")):
            line = next(ln for ln in md.splitlines() if ln.startswith(f"| {label} |"))
            assert line.split(" | ")[2 + col].strip(" |") == f"{ref[key].value * 1e3:.4g} ms"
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
