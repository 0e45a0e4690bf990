"""Parameter sweeps: points, executors, one row per run, failures recorded, names checked first."""
from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest
from coordsim.cli import main as cli_main
from coordsim.engine import simulate as simulate_mod
from coordsim.engine.sweep import sweep as sw
from coordsim.engine.errors import DiagramError, DivergenceError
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


def test_diagram_parameters_are_swept_like_run_set(write_text):
    path = write_text(LOOP.replace("name: sweep_loop\n", "name: sweep_loop\nparameters: {gain: 2.0}\n")
                      .replace("kp: 2.0", "kp: $gain"), "params.yaml")
    res = sw.sweep(path, sw.grid({"parameters.gain": [0.5, 1.5]}), executor=sw.InlineExecutor())
    assert [r["status"] for r in res.rows] == ["ok", "ok"]
    for r in res.rows:
        assert r["rmse"] == simulate(path, {"parameters.gain": r["parameters.gain"]}).metrics["rmse"]
    assert res.rows[0]["rmse"] != res.rows[1]["rmse"]
    with pytest.raises(DiagramError, match="the diagram has no parameter 'gian' \\(did you mean 'parameters.gain'"):
        sw.sweep(path, [{"parameters.gian": 1.0}], executor=sw.InlineExecutor())
    # a bad value names where it came from: the sweep point, and the parameter's use
    with pytest.raises(DiagramError, match=r"sweep point \(--set, --grid, --random\) parameters.gain \(used by "
                                           r"ctrl.kp\): block 'ctrl': parameter 'kp' expects"):
        sw.sweep(path, [{"parameters.gain": "fast"}], executor=sw.InlineExecutor())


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
    strip = lambda rows: [{k: v for k, v in r.items() if k not in ("wall_time_s", "compile_time_s", "worker")} for r in rows]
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
    out, table = tmp_path / "s", tmp_path / "s.csv"
    rc = cli_main(["sweep", str(loop), "--grid", "ctrl.kp=0.5,1.0", "--random", "noise.variance=uniform(0, 0.02)",
                   "-n", "2", "--seeds", "0:1", "--executor", "inline", "-o", str(out), "--csv", str(table)])
    text = capsys.readouterr().out
    assert rc == 0 and "8 runs (4 configurations" in text and "8 ok, 0 diverged, 0 error" in text
    with open(table, newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 8
    assert f"table: {out}/ (Parquet parts), {table}" in text
    assert any(p.suffix == ".parquet" for p in out.rglob("*"))  # the parts are where -o says
    assert not (tmp_path / "s.csv").is_dir()
    rc = cli_main(["sweep", str(loop), "--grid", "ctrl.kpp=1,2", "--executor", "inline", "-o", str(out)])
    assert rc == 1 and "did you mean 'ctrl.kp'" in capsys.readouterr().err
    rc = cli_main(["sweep", str(loop), "--grid", "noise.variance=0,-1", "--executor", "inline", "-o", str(out)])
    assert rc == 1 and "holds the results of an earlier sweep" in capsys.readouterr().err  # nothing lost
    rc = cli_main(["sweep", str(loop), "--grid", "noise.variance=0,-1", "--executor", "inline", "-o", str(out),
                   "--overwrite"])
    assert rc == 2 and "1 error" in capsys.readouterr().out
    for argv, msg in ((["--grid", "ctrl.kp=1,2", "--random", "ctrl.kp=uniform(5, 6)"], "'ctrl.kp' is given by more "
                       "than one --grid/--random axis"),
                      (["--grid", "ctrl.kp=1", "--grid", "ctrl.kp=2"], "'ctrl.kp' is given by more than one"),
                      (["--grid", "ctrl.kp=0,,1"], "'0,,1': an empty value between commas")):
        rc = cli_main(["sweep", str(loop), *argv, "--executor", "inline", "-o", str(out)])
        assert rc == 1 and msg in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        cli_main(["sweep", str(loop), "--grid", "ctrl.kp=1", "--workers", "0", "-o", str(out)])
    assert info.value.code == 1 and "expected a positive integer, got 0" in capsys.readouterr().err
    for seeds in ("-1,2", "3:1", "a,b"):
        rc = cli_main(["sweep", str(loop), "--grid", "ctrl.kp=0.5", f"--seeds={seeds}", "--executor", "inline",
                       "-o", str(out)])
        assert rc == 1 and (f"--seeds expects non-negative integers '0,1,2' or a range 'first:last' (both included), "
                            f"got '{seeds}'") in capsys.readouterr().err


# --------------------------------------------------------------------------- the batched path



@pytest.fixture
def delay_loop(write_text, delay_loop_text):
    return write_text(delay_loop_text, "delay_loop.yaml")


def test_cli_sweep_output_names_the_folder_not_a_csv(loop, tmp_path, capsys):
    rc = cli_main(["sweep", str(loop), "--grid", "ctrl.kp=0.5", "--executor", "inline", "-o", str(tmp_path / "s.csv")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "-o names the sweep's results folder" in err and f"--csv {tmp_path / 's.csv'}" in err
    assert [p.name for p in tmp_path.iterdir()] == [loop.name]  # refused before anything is written


def _strip(rows, drop=("wall_time_s", "compile_time_s", "worker", "message")):
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def test_tunable_parameters_and_seeds_take_the_batched_path_with_the_numbers_of_single_runs(delay_loop):
    pts = sw.grid({"delay.high": [0.0, 0.03, 0.06, 0.09]})
    res = sw.sweep(delay_loop, pts, seeds=[0, 1, 2])
    assert res.info["path"] == "batched" and res.info["tunable"] == ["delay.high"]
    assert res.info["configurations"] == 1 and res.info["executor"] == "InlineExecutor"
    assert "batched: tunable delay.high; one compilation" in res.info["path_detail"]
    ref = sw.sweep(delay_loop, pts, seeds=[0, 1, 2], mode="compiled", executor=sw.InlineExecutor(), jit="on")
    assert ref.info["path"] == "compiled" and ref.info["configurations"] == 4
    assert _strip(res.rows) == _strip(ref.rows)
    for r in res.rows[::5]:  # and the numbers of a plain single run
        single = simulate(delay_loop, {"delay.high": r["delay.high"]}, seed=r["seed"]).metrics
        assert r["rmse"] == single["rmse"] and r["J"] == single["J"]
    assert len({r["rmse"] for r in res.rows if r["delay.high"] == 0.09}) == 3  # seeds change the delays drawn


def test_the_batched_path_compiles_once_for_many_units(delay_loop, monkeypatch):
    from coordsim.engine import batch as batch_mod

    made = []

    class Counting(batch_mod.BatchSystem):
        def __init__(self, diagram, tunable):
            made.append(list(tunable))
            super().__init__(diagram, tunable)

    monkeypatch.setattr(batch_mod, "BatchSystem", Counting)
    sw._CACHE.clear()
    res = sw.sweep(delay_loop, sw.grid({"delay.high": [0.02, 0.05]}), seeds=range(12), batch_size=5)
    assert res.info["batches"] == 5 and len(res.rows) == 24
    assert made == [["delay.high"]]  # planned and run from one compiled system
    assert sum(r["compile_time_s"] > 0 for r in res.rows) <= 5  # only the first unit's runs paid for it


def test_untunable_parameters_group_the_batches_or_fall_back(delay_loop):
    # delay.loss_probability is not tunable (computing_delay checks it <= 1 in its setup): one
    # compilation per value, each batched over delay.high and seeds
    pts = sw.grid({"delay.loss_probability": [0.0, 0.2], "delay.high": [0.02, 0.08]})
    res = sw.sweep(delay_loop, pts, seeds=range(4))
    assert res.info["path"] == "batched" and res.info["configurations"] == 2
    assert "2 compilations (one per value of delay.loss_probability)" in res.info["path_detail"]
    assert "delay.loss_probability" in res.info["path_detail"] and "cannot be tunable" in res.info["path_detail"]
    ref = sw.sweep(delay_loop, pts, seeds=range(4), mode="compiled", executor=sw.InlineExecutor())
    assert [r["rmse"] for r in res.rows] == pytest.approx([r["rmse"] for r in ref.rows], rel=1e-12, abs=0)
    # one run per configuration: nothing to batch, and the table says why
    few = sw.sweep(delay_loop, sw.grid({"delay.loss_probability": [0.0, 0.1, 0.2]}), executor=sw.InlineExecutor())
    assert few.info["path"] == "compiled" and "too few to batch" in few.info["path_detail"]
    # jit off rules the batched path out; asking for it then is an error before any run
    off = sw.sweep(delay_loop, sw.grid({"delay.high": [0.02, 0.08]}), seeds=range(4), jit="off",
                   executor=sw.InlineExecutor())
    assert off.info["path"] == "compiled" and "jit is off" in off.info["path_detail"]
    with pytest.raises(DiagramError, match="batched path cannot run this sweep: jit is off"):
        sw.sweep(delay_loop, [{}], seeds=range(4), jit="off", mode="batched")


def test_batched_runs_that_diverge_or_have_bad_values_are_rows_and_the_sweep_goes_on(write_text, delay_loop_text):
    path = write_text(delay_loop_text.replace("kp: 4.0", "kp: 15.0").replace("duration: 3.0", "duration: 20.0"))
    pts = [{"delay.low": 0.0, "delay.high": 0.0}, {"delay.low": 0.09, "delay.high": 0.09},
           {"delay.low": 0.05, "delay.high": 0.01}, {"delay.low": 0.0, "delay.high": 0.0}]
    res = sw.sweep(path, pts, seeds=[0, 1, 2, 3])
    assert res.info["path"] == "batched"
    by = {i: [r for r in res.rows if r["index"] == i] for i in range(4)}
    assert all(r["status"] == "ok" and math.isfinite(r["rmse"]) for r in by[0] + by[3])
    for r in by[1]:
        assert r["status"] == "diverged" and r["rmse"] is None and 0 < r["diverged_at_s"] < 20.0
        assert r["message"].startswith("simulation diverged at t =")
    for r in by[2]:  # low > high: the block refuses that value; only these runs fail
        assert r["status"] == "error" and "0 <= low <= high" in r["message"]
    with pytest.raises(DivergenceError) as err:  # a single run diverges at the same instant
        simulate(path, pts[1], seed=0)
    assert by[1][0]["diverged_at_s"] == pytest.approx(err.value.time)


def test_a_worker_without_the_diagram_file_rebuilds_it_from_the_batch(tmp_path):
    src_dir = tmp_path / "proj"
    (src_dir / "parts").mkdir(parents=True)
    (src_dir / "parts" / "plant.yaml").write_text(
        "blocks:\n  p: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}\n"
        "connections: []\ninputs: {u: [p.u]}\noutputs: {y: p.y}\n")
    (src_dir / "top.yaml").write_text(
        "simulation: {duration: 2.0, max_step: 0.01}\nblocks:\n  ref: {type: constant, value: 1.0}\n"
        "  noise: {type: white_noise, sample_time: 0.1, variance: 0.01}\n  r: {type: sum, signs: '++'}\n"
        "  ctrl: {type: pid, sample_time: 0.1, kp: 2.0}\n  plant: {type: diagram, file: parts/plant.yaml}\n"
        "connections:\n  - ref.y -> r.u1\n  - noise.y -> r.u2\n  - r.y -> ctrl.r\n  - plant.y -> ctrl.y\n"
        "  - ctrl.u -> plant.u\nmetrics:\n  - {name: final, kind: final, signal: plant.y}\n")
    source = sw.DiagramSource.of(src_dir / "top.yaml")
    assert sorted(rel for rel, _ in source.files) == ["parts/plant.yaml", "top.yaml"]
    here = sw.run_batch(sw.Batch(str(src_dir / "top.yaml"), {}, ((0, 3),), "off", source=source))
    moved = tmp_path / "elsewhere"
    (src_dir).rename(moved)  # the planning machine's path no longer exists here
    sw._CACHE.clear()
    there = sw.run_batch(sw.Batch(str(src_dir / "top.yaml"), {}, ((0, 3),), "off", source=source))
    assert there[0]["status"] == "ok" and there[0]["values"] == here[0]["values"]
    # the content is the identity: a changed sub-diagram is another digest
    (moved / "parts" / "plant.yaml").write_text((moved / "parts" / "plant.yaml").read_text().replace("-1.0", "-2.0"))
    assert sw.DiagramSource.of(moved / "top.yaml").digest != source.digest


# --------------------------------------------------------------------------- results folder


def test_results_folder_holds_one_part_per_batch_and_reads_back_as_the_table(delay_loop, tmp_path):
    import pyarrow.parquet as pq
    from coordsim.engine.sweep import results_store as rs

    out = tmp_path / "res"
    res = sw.sweep(delay_loop, sw.grid({"delay.high": [0.0, 0.05], "plant.A": [[[0.0, 1.0], [-2.0, -0.5]]]}),
                   seeds=range(6), batch_size=4, results_dir=out)
    parts = sorted(out.glob("part-*.parquet"))
    assert len(parts) == res.info["batches"] == 3
    table = pq.read_table(out)  # the folder is one Parquet dataset
    assert table.num_rows == 12 and sorted(table.column("run_id").to_pylist()) == sorted(r["run_id"] for r in res.rows)
    rows = rs.read_rows(out)
    assert [r["run_id"] for r in rows] == [r["run_id"] for r in res.rows]
    for a, b in zip(rows, res.rows):
        assert a["plant.A"] == b["plant.A"] == [[0.0, 1.0], [-2.0, -0.5]]  # lists stored as JSON, decoded again
        assert a["rmse"] == b["rmse"] and a["status"] == b["status"] and a["seed"] == b["seed"]
    assert rs.folder_status(out) == {"total": 12, "done": 12, "parts": 3}
    one = pq.read_table(res.write_parquet(tmp_path / "one.parquet"))  # or the whole table as one file
    assert one.to_pylist() == rs.read_table(out).to_pylist()


def test_an_interrupted_sweep_resumes_without_redoing_or_duplicating_runs(delay_loop, tmp_path):
    from coordsim.engine.sweep import results_store as rs

    pts = sw.grid({"delay.high": [0.0, 0.03, 0.06]})
    full = sw.sweep(delay_loop, pts, seeds=range(8), batch_size=4)
    out = tmp_path / "res"

    def stop_after(n):
        def progress(done, total, row):
            if done >= n:
                raise KeyboardInterrupt
        return progress

    with pytest.raises(KeyboardInterrupt):
        sw.sweep(delay_loop, pts, seeds=range(8), batch_size=4, results_dir=out, progress=stop_after(9))
    stored = rs.read_rows(out)
    assert len(stored) == 12  # three whole units: a unit is stored before its runs are reported
    res = sw.sweep(delay_loop, pts, seeds=range(8), batch_size=4, results_dir=out, resume=True)
    assert res.info["resumed"] == 12 and res.info["batches"] == 3  # only the 12 missing runs ran
    assert _strip(res.rows) == _strip(full.rows)
    again = rs.read_rows(out)
    assert len(again) == 24 and len({r["run_id"] for r in again}) == 24
    # resuming a finished sweep runs nothing; another sweep in the same folder is refused
    done = sw.sweep(delay_loop, pts, seeds=range(8), results_dir=out, resume=True)
    assert done.info["resumed"] == 24 and done.info["batches"] == 0 and len(done.rows) == 24
    with pytest.raises(DiagramError, match="holds another sweep"):
        sw.sweep(delay_loop, pts, seeds=range(9), results_dir=out, resume=True)
    # a fresh sweep into it is refused (its rows would be lost); with overwrite it starts over
    with pytest.raises(DiagramError, match="holds the results of an earlier sweep .*24 runs.*--overwrite"):
        sw.sweep(delay_loop, pts[:1], seeds=[0], results_dir=out)
    assert len(rs.read_rows(out)) == 24
    fresh = sw.sweep(delay_loop, pts[:1], seeds=[0], results_dir=out, overwrite=True)
    assert len(rs.read_rows(out)) == 1 and fresh.info["resumed"] == 0


def test_a_sweep_into_a_folder_in_use_is_refused(delay_loop, tmp_path):
    from coordsim.engine.results import ResultsFolderBusy, results_lock

    out = tmp_path / "res"
    with results_lock(out):  # as another sweep or run holds it
        script = (f"from coordsim.engine.sweep import sweep as sw\n"
                  f"sw.sweep({str(delay_loop)!r}, [{{}}], seeds=[0], results_dir={str(out)!r})\n")
        r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert r.returncode != 0 and "ResultsFolderBusy" in r.stderr and "another coordsim process" in r.stderr
    assert not (out / "_sweep.json").exists()  # refused before it touched the folder
    assert ResultsFolderBusy.__name__ in r.stderr


def test_progress_bar_shows_rate_and_eta(delay_loop, capsys):
    sw.sweep(delay_loop, sw.grid({"delay.high": [0.01, 0.02]}), seeds=range(8), progress=True, batch_size=4)
    err = capsys.readouterr().err
    assert "16/16" in err and "run/s" in err and "ok=16" in err and "<" in err  # tqdm: elapsed<remaining


# --------------------------------------------------------------------------- Monte-Carlo


def test_wilson_interval_reference_values():
    # textbook values (Wilson 1927; e.g. Newcombe 1998, Table I): 0/10, 5/10, 10/10 at 95 %
    assert sw.wilson_interval(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))
    assert sw.wilson_interval(5, 10) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    assert sw.wilson_interval(10, 10) == (pytest.approx(0.7225, abs=1e-4), 1.0)
    assert all(math.isnan(x) for x in sw.wilson_interval(0, 0))


def test_monte_carlo_summary_counts_instability_and_quantiles_of_the_cost(write_text, delay_loop_text):
    path = write_text(delay_loop_text.replace("kp: 4.0", "kp: 12.0").replace("duration: 3.0", "duration: 20.0")
                      .replace("1.0e+6", "1.0e+3"))
    pts = sw.grid({"delay.high": [0.0, 0.099]})
    res, mc = sw.monte_carlo(path, pts, range(24), metric="J", quantiles=(0.1, 0.5, 0.9))
    assert [r["delay.high"] for r in mc.rows] == [0.0, 0.099]
    for row, high in zip(mc.rows, [0.0, 0.099]):
        mine = [r for r in res.rows if r["delay.high"] == high]
        ok = [r["J"] for r in mine if r["status"] == "ok"]
        nd = sum(r["status"] == "diverged" for r in mine)
        assert row["runs"] == 24 and row["ok"] == len(ok) and row["diverged"] == nd
        assert row["p_unstable"] == nd / 24
        if ok:
            assert row["J_q50"] == float(np.quantile(ok, 0.5)) and row["J_q10"] <= row["J_q50"] <= row["J_q90"]
        assert row["p_unstable_lo"] <= row["p_unstable"] <= row["p_unstable_hi"]
    p = [r["p_unstable"] for r in mc.rows]
    assert p == [0.0, 1.0]  # no delay is stable; delays up to nearly Ts destabilise this gain
    assert mc.rows[1]["J_q50"] is None and mc.rows[1]["p_unstable_lo"] > 0.8
    assert "p_unstable" in mc.format_table()
    with pytest.raises(DiagramError, match="no metric 'cost'"):
        sw.monte_carlo(path, pts, range(4), metric="cost")
    with pytest.raises(DiagramError, match="at least two seeds"):
        sw.monte_carlo(path, pts, [0])


def test_ch8_monte_carlo_diagram_instability_grows_with_the_delay_range():
    from pathlib import Path

    import coordsim

    path = Path(coordsim.__file__).parent / "diagrams" / "ch8_monte_carlo.yaml"
    res, mc = sw.monte_carlo(path, sw.grid({"cdelay.high": [0.006, 0.016]}), range(10), metric="J")
    assert res.info["path"] == "batched" and res.info["tunable"] == ["cdelay.high"]
    low, high = mc.rows
    # delays below the constant-delay margin (6-7 ms) everywhere: stable for every seed; drawn up
    # to 16 ms (losses included): unstable for every seed
    assert low["p_unstable"] == 0.0 and low["ok"] == 10 and 0 < low["J_q50"] < 1e-6
    assert high["p_unstable"] == 1.0


def test_cli_monte_carlo_and_csv(delay_loop, tmp_path, capsys):
    out = tmp_path / "mc"
    rc = cli_main(["sweep", str(delay_loop), "--monte-carlo", "--grid", "delay.high=0.0,0.09", "--seeds", "0:5",
                   "-o", str(out), "--csv", "-q"])
    text = capsys.readouterr().out
    assert rc == 0 and "path: batched: tunable delay.high" in text and "p_unstable" in text
    with open(out / "monte_carlo.csv", newline="") as fh:
        mc = list(csv.DictReader(fh))
    assert len(mc) == 2 and mc[0]["runs"] == "6" and "J_q50" in mc[0]
    with open(out / "sweep.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 12
    rc = cli_main(["sweep", str(delay_loop), "--monte-carlo", "--grid", "delay.high=0.0", "-q", "-o", str(out)])
    assert rc == 1 and "--monte-carlo needs --seeds" in capsys.readouterr().err
    rc = cli_main(["sweep", str(delay_loop), "--monte-carlo", "--metric", "JJ", "--seeds", "0:2", "-q", "-o", str(out)])
    assert rc == 1 and "no metric 'JJ'" in capsys.readouterr().err
