"""Parameter sweeps: points, executors, one row per run, failures recorded, names checked first."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from coordsim.cli import main as cli_main
from coordsim.engine import simulate as simulate_mod
from coordsim.engine import sweep as sw
from coordsim.engine.errors import DiagramError
from coordsim.engine.simulate import simulate

# A sampled P controller on a first-order plant x' = -x + u, with noise on the reference. The
# closed-loop pole is a - (1 - a) kp, a = e^-Ts: stable for kp < (1 + a)/(1 - a) = 20 at Ts = 0.1 s.
LOOP = """
name: sweep_loop
simulation: {duration: 4.0, max_step: 0.01, divergence_bound: 1000000.0}
blocks:
  ref: {type: constant, value: 1.0}
  noise: {type: white_noise, sample_time: 0.1, variance: 0.01}
  r: {type: sum, signs: "++"}
  ctrl: {type: pid, sample_time: 0.1, kp: 2.0}
  plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}
connections:
  - ref.y -> r.u1
  - noise.y -> r.u2
  - r.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
metrics:
  - {name: rmse, kind: rmse, signal: plant.y, reference: ref.y}
  - {name: final, kind: final, signal: plant.y}
"""


@pytest.fixture
def loop(write_text):
    return write_text(LOOP, "loop.yaml")


def test_grid_and_product_shapes():
    pts = sw.grid({"a.x": [1, 2], "b.y": [0, 5, 7]})
    assert len(pts) == 6 and pts[0] == {"a.x": 1, "b.y": 0} and pts[-1] == {"a.x": 2, "b.y": 7}
    assert sw.grid({}) == [{}]
    assert len(sw.combine(pts, [{"c.z": 1}, {"c.z": 2}])) == 12
    with pytest.raises(DiagramError, match="non-empty list"):
        sw.grid({"a.x": []})


def test_parse_values_and_distributions():
    assert sw.parse_values("0,0.5,1") == [0, 0.5, 1]
    assert sw.parse_values("0:1:5") == pytest.approx([0, 0.25, 0.5, 0.75, 1.0])
    assert sw.parse_values("[1, 2],[3, 4]") == [[1, 2], [3, 4]]
    assert sw.parse_values("[[1, 2], [3, 4]]") == [[1, 2], [3, 4]]
    assert sw.parse_values("on,off") == [True, False]  # YAML scalars
    d = sw.parse_distribution("uniform(0.01, 0.02)")
    assert d.kind == "uniform" and d.args == (0.01, 0.02)
    with pytest.raises(DiagramError, match="did you mean 'uniform'"):
        sw.parse_distribution("unifrom(0, 1)")
    with pytest.raises(DiagramError, match="low <= high"):
        sw.parse_distribution("uniform(2, 1)")


def test_random_points_are_reproducible_and_in_range():
    dists = {"a.k": sw.Distribution("uniform", (1.0, 2.0)), "a.n": sw.Distribution("randint", (0, 3)),
             "a.s": sw.Distribution("choice", ("x", "y")), "a.l": sw.Distribution("loguniform", (1e-3, 1e-1))}
    p1 = sw.random_points(dists, 200, seed=3)
    p2 = sw.random_points(dists, 200, seed=3)
    p3 = sw.random_points(dists, 200, seed=4)
    assert p1 == p2 and p1 != p3 and len(p1) == 200
    k = np.array([p["a.k"] for p in p1])
    n = np.array([p["a.n"] for p in p1])
    lg = np.log10([p["a.l"] for p in p1])
    assert np.all((k >= 1) & (k <= 2)) and set(n) == {0, 1, 2, 3}
    assert {p["a.s"] for p in p1} == {"x", "y"}
    assert np.all((lg >= -3) & (lg <= -1)) and lg.std() > 0.4  # spread over the decades


def test_grid_sweep_gives_one_row_per_point_with_the_metrics_of_single_runs(loop):
    pts = sw.grid({"ctrl.kp": [0.5, 1.0, 2.0], "noise.variance": [0.0, 0.04]})
    res = sw.sweep(loop, pts, executor=sw.InlineExecutor())
    assert len(res.rows) == 6 and [r["index"] for r in res.rows] == list(range(6))
    assert res.params == ["ctrl.kp", "noise.variance"] and res.values == ["rmse", "final"]
    assert all(r["status"] == "ok" and r["wall_time_s"] >= 0 for r in res.rows)
    for r, p in zip(res.rows, pts):
        assert r["ctrl.kp"] == p["ctrl.kp"] and r["noise.variance"] == p["noise.variance"]
        direct = simulate(loop, p).metrics
        assert r["rmse"] == direct["rmse"] and r["final"] == direct["final"]
    # a larger gain tracks better without noise: the table is the simulations', not a copy
    no_noise = [r["rmse"] for r in res.rows if r["noise.variance"] == 0.0]
    assert no_noise[0] > no_noise[1] > no_noise[2]


def test_seeds_repeat_each_point_and_compile_once_per_configuration(loop, monkeypatch):
    calls = []
    real = simulate_mod.compile_system

    def counting(system, jit=None):
        calls.append(jit)
        return real(system, jit)

    monkeypatch.setattr(simulate_mod, "compile_system", counting)
    sw._CACHE.clear()
    res = sw.sweep(loop, [{"ctrl.kp": 1.0}, {"ctrl.kp": 1.5}], seeds=[0, 1, 2, 3],
                   executor=sw.InlineExecutor(), jit="off")
    assert len(res.rows) == 8
    assert [(r["index"], r["seed"]) for r in res.rows] == [(i, s) for i in (0, 1) for s in range(4)]
    assert len(calls) == 2  # two configurations, each compiled once for its four seeds
    by_seed = {r["seed"]: r["rmse"] for r in res.rows if r["index"] == 0}
    assert len(set(by_seed.values())) == 4  # the seed changes the noise
    assert by_seed[2] == simulate(loop, {"ctrl.kp": 1.0}, seed=2).metrics["rmse"]
    # a point's own simulation.seed wins over the seeds list
    res2 = sw.sweep(loop, [{"ctrl.kp": 1.0, "simulation.seed": 2}], seeds=[0, 1], executor=sw.InlineExecutor())
    assert len(res2.rows) == 1 and res2.rows[0]["seed"] == 2 and res2.rows[0]["rmse"] == by_seed[2]


def test_a_diverging_run_is_recorded_and_the_sweep_goes_on(loop):
    pts = [{"ctrl.kp": 1.0}, {"ctrl.kp": 80.0}, {"ctrl.kp": 1.5}]
    seen = []
    res = sw.sweep(loop, pts, executor=sw.InlineExecutor(), progress=lambda d, n, row: seen.append((d, n)))
    status = [r["status"] for r in res.rows]
    assert status == ["ok", "diverged", "ok"]
    bad = res.rows[1]
    assert "diverged at t =" in bad["message"] and 0 < bad["diverged_at_s"] < 4.0
    assert bad["rmse"] is None and math.isfinite(res.rows[2]["rmse"])
    assert seen[-1] == (3, 3)
    assert res.counts() == {"ok": 2, "diverged": 1, "error": 0}


def test_unknown_parameter_stops_the_sweep_before_any_run(loop):
    ran = []
    with pytest.raises(DiagramError) as err:
        sw.sweep(loop, [{"ctrl.kp": 1.0}, {"ctrl.kq": 2.0}, {"plnt.A": [[-2.0]]}, {"simulation.sed": 1}],
                 executor=sw.InlineExecutor(), progress=lambda *a: ran.append(a))
    text = str(err.value)
    assert "block 'ctrl' (pid) has no parameter 'kq' (did you mean 'ctrl.kp'?)" in text
    assert "no block 'plnt' (did you mean 'plant'?)" in text
    assert "no simulation key 'sed' (did you mean 'simulation.seed'?)" in text
    assert ran == []


def test_a_first_configuration_that_does_not_build_stops_the_sweep(loop):
    ran = []
    with pytest.raises(DiagramError, match="loss_probability|variance"):
        sw.sweep(loop, [{"noise.variance": -1.0}], executor=sw.InlineExecutor(),
                 progress=lambda *a: ran.append(a))
    assert ran == []


def test_later_bad_values_become_error_rows(loop):
    res = sw.sweep(loop, [{"noise.variance": 0.0}, {"noise.variance": -1.0}, {"noise.variance": 0.01}],
                   executor=sw.InlineExecutor())
    assert [r["status"] for r in res.rows] == ["ok", "error", "ok"]
    assert "variance" in res.rows[1]["message"]


class _FlakyExecutor(sw.Executor):
    """An executor of our own: the seam a distributed engine plugs into. Item 1 is lost."""

    workers = 3

    def __init__(self):
        self.items = []

    def map(self, fn, items):
        self.items = list(items)
        for i in reversed(range(len(self.items))):  # any completion order
            if i == 1:
                yield sw.Completed(i, error=ConnectionError("worker lost"))
            else:
                yield sw.Completed(i, fn(self.items[i]))


def test_custom_executor_and_transport_failures(loop):
    ex = _FlakyExecutor()
    res = sw.sweep(loop, sw.grid({"ctrl.kp": [0.5, 1.0, 1.5]}), executor=ex)
    assert len(ex.items) == 3 and all(isinstance(b, sw.Batch) for b in ex.items)
    assert [r["index"] for r in res.rows] == [0, 1, 2]
    assert [r["status"] for r in res.rows] == ["ok", "error", "ok"]
    assert "worker lost" in res.rows[1]["message"]


def test_process_executor_matches_inline(loop):
    pts = sw.grid({"ctrl.kp": [0.5, 1.0, 80.0, 2.0]})
    inline = sw.sweep(loop, pts, seeds=[0, 1], executor=sw.InlineExecutor())
    with sw.ProcessExecutor(2) as ex:
        par = sw.sweep(loop, pts, seeds=[0, 1], executor=ex)
        again = sw.sweep(loop, pts[:1], executor=ex)  # the pool is reused
    assert par.info["workers"] == 2 and par.info["batches"] >= 4
    strip = lambda rows: [{k: v for k, v in r.items() if k not in ("wall_time_s", "compile_time_s")} for r in rows]
    assert strip(par.rows) == strip(inline.rows)
    assert again.rows[0]["rmse"] == inline.rows[0]["rmse"]


def test_csv_table(loop, tmp_path):
    res = sw.sweep(loop, sw.grid({"ctrl.kp": [1.0, 80.0], "plant.A": [[[-1.0]]]}), executor=sw.InlineExecutor(),
                   csv_path=tmp_path / "t.csv")
    with open(tmp_path / "t.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == res.columns
    assert rows[0]["status"] == "ok" and float(rows[0]["rmse"]) == res.rows[0]["rmse"]
    assert rows[1]["status"] == "diverged" and rows[1]["rmse"] == "" and rows[1]["plant.A"] == "[[-1.0]]"


def test_cli_sweep(loop, tmp_path, capsys):
    out = tmp_path / "s.csv"
    rc = cli_main(["sweep", str(loop), "--grid", "ctrl.kp=0.5,1.0", "--random", "noise.variance=uniform(0, 0.02)",
                   "-n", "2", "--seeds", "0:2", "--executor", "inline", "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == 0 and "8 runs (4 configurations" in text and "8 ok, 0 diverged, 0 error" in text
    with open(out, newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 8
    rc = cli_main(["sweep", str(loop), "--grid", "ctrl.kpp=1,2", "--executor", "inline", "-o", str(out)])
    assert rc == 1 and "did you mean 'ctrl.kp'" in capsys.readouterr().err
    rc = cli_main(["sweep", str(loop), "--grid", "noise.variance=0,-1", "--executor", "inline", "-o", str(out)])
    assert rc == 2 and "1 error" in capsys.readouterr().out
