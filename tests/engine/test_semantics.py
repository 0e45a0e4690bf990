"""Sampled-data semantics of the engine, pinned against the mistakes other tools make."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from coordsim.engine.errors import DivergenceError

LOOP = """
simulation: {duration: 2.0, max_step: 0.01}
blocks:
  ref: {type: step, step_time: 0.0, final: 1.0}
  ctrl: {type: pid, sample_time: 0.1, kp: 3.0, ki: 1.0}
  plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}
connections:
  - ref.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> plant.u
"""


@pytest.mark.parametrize("jit", ["on", "off"])
def test_first_sample_is_taken_at_t0(run_text, jit):
    res = run_text(LOOP, jit=jit)
    u = res["ctrl.u"][:, 0]
    # e(0) = 1: u(0) = kp*e + ki*Ts*e, and it is held (not zero) over the first period
    assert u[0] == pytest.approx(3.0 + 1.0 * 0.1 * 1.0)
    assert res.t[0] == 0.0
    assert res["plant.y"][10, 0] > 0.0  # the plant moved during the first period


def test_discrete_block_sees_inputs_at_the_instant(run_text):
    res = run_text("""
        simulation: {duration: 1.0}
        blocks:
          s: {type: step, step_time: 0.5, final: 1.0}
          g: {type: gain, k: 2.0, sample_time: 0.1}
          ramp: {type: ramp, slope: 1.0}
          clock: {type: ode, states: [x], rhs: ["1"], x0: [0.0]}
          sample: {type: gain, k: 1.0, sample_time: 0.1}
        connections:
          - s.y -> g.u
          - clock.x -> sample.u
        """)
    t = res.t
    g = res["g.y"][:, 0]
    assert np.all(g[t >= 0.5 - 1e-12] == 2.0) and np.all(g[t < 0.5 - 1e-12] == 0.0)
    # a discrete block sampling a continuous plant sees x(t_k), not x(t_{k-1})
    np.testing.assert_allclose(res["sample.y"][:, 0], t, atol=1e-12)


def test_multirate_hits_and_hold(run_text):
    res = run_text("""
        simulation: {duration: 1.0}
        blocks:
          r: {type: ramp, slope: 1.0}
          fast: {type: gain, k: 1.0, sample_time: 0.1}
          slow: {type: gain, k: 1.0, sample_time: 0.3}
        connections:
          - r.y -> fast.u
          - r.y -> slow.u
        """)
    assert res.info["base_tick_s"] == pytest.approx(0.1)
    slow = res["slow.y"][:, 0]
    expected = np.floor(res.t / 0.3 + 1e-9) * 0.3
    np.testing.assert_allclose(slow, expected, atol=1e-12)


def test_stable_discrete_loop_stays_stable(run_text):
    # x(k+1) = 0.5 x(k) + u, u = -0.9 x: closed loop pole -0.4
    res = run_text("""
        simulation: {duration: 10.0}
        blocks:
          plant: {type: discrete_ss, sample_time: 0.1, A: [[0.5]], B: [[1.0]], C: [[1.0]], x0: [1.0]}
          k: {type: gain, k: -0.9}
        connections:
          - plant.y -> k.u
          - k.y -> plant.u
        """)
    y = res["plant.y"][:, 0]
    np.testing.assert_allclose(y, (-0.4) ** np.arange(y.size), atol=1e-14)


def test_noise_is_seeded_and_per_block(run_text):
    text = """
        simulation: {duration: 1.0, seed: 7}
        blocks:
          n1: {type: white_noise, sample_time: 0.01, variance: 2.0}
          n2: {type: white_noise, sample_time: 0.01}
        connections: []
        """
    a = run_text(text)
    b = run_text(text)
    c = run_text(text, seed=8)
    np.testing.assert_array_equal(a["n1.y"], b["n1.y"])
    assert not np.array_equal(a["n1.y"], c["n1.y"])
    only = run_text("""
        simulation: {duration: 1.0, seed: 7}
        blocks:
          n1: {type: white_noise, sample_time: 0.01, variance: 2.0}
        connections: []
        """)
    np.testing.assert_array_equal(a["n1.y"], only["n1.y"])  # other blocks do not shift the stream
    assert np.var(a["n1.y"]) == pytest.approx(2.0, rel=0.3)


UNSTABLE = """
simulation: {duration: 10.0, divergence_bound: 1.0e+6}
blocks:
  plant: {type: discrete_ss, sample_time: 0.1, A: [[2.0]], B: [[1.0]], C: [[1.0]], x0: [1.0]}
  zero: {type: constant, value: 0.0}
connections:
  - zero.y -> plant.u
"""


def test_divergence_names_time_block_signal(run_text):
    with pytest.raises(DivergenceError) as info:
        run_text(UNSTABLE)
    err = info.value
    # 2^k > 1e6 first at k = 20 (output), t = 2.0 s
    assert err.time == pytest.approx(2.0)
    assert err.block == "plant"
    assert "y" in err.signal or "state" in err.signal
    assert err.results is not None and err.results.t.size == 20
    np.testing.assert_allclose(err.results["plant.y"][:, 0], 2.0 ** np.arange(20))


def test_divergence_from_the_cli_writes_partial_results(write_text, tmp_path):
    import subprocess
    path = write_text(UNSTABLE)
    out = tmp_path / "res"
    proc = subprocess.run([sys.executable, "-m", "coordsim.cli", "run", str(path), "-o", str(out), "--no-plot"],
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert "diverged at t = 2 s" in proc.stderr and "'plant'" in proc.stderr
    assert "Traceback" not in proc.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "diverged"
    assert (out / "signals.csv").read_text().count("\n") == 21  # header + 20 rows


def test_compiled_and_interpreted_paths_agree(run_text, tmp_path):
    mod = tmp_path / "userblock.py"
    mod.write_text("import numpy as np\n"
                   "def out(t, z, u):\n    return {'y': 3.0 * u['u'] + z}\n"
                   "def upd(t, z, u):\n    return 0.5 * z + u['u']\n")
    native = """
        simulation: {duration: 2.0, max_step: 0.01}
        blocks:
          ref: {type: sine, amplitude: 1.0, frequency: 0.5}
          ctrl: {type: discrete_ss, sample_time: 0.1, A: [[0.5]], B: [[1.0]], C: [[1.0]], D: [[3.0]]}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}
          err: {type: sum, signs: "+-"}
        connections:
          - ref.y -> err.u1
          - plant.y -> err.u2
          - err.y -> ctrl.u
          - ctrl.y -> plant.u
        """
    python = native.replace("ctrl: {type: discrete_ss, sample_time: 0.1, A: [[0.5]], B: [[1.0]], C: [[1.0]], D: [[3.0]]}",
                            f"ctrl: {{type: python, sample_time: 0.1, module: '{mod}', outputs_fn: out, update_fn: upd, "
                            "inputs: {u: 1}, outputs: {y: 1}, state0: [0.0]}")
    a = run_text(native)
    b = run_text(python)
    assert a.info["path"] in ("native", "vm") and b.info["path"] == "interpreted"
    assert any("interpreted" in n for n in b.info["notes"])
    np.testing.assert_allclose(b["plant.y"], a["plant.y"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(b["ctrl.y"], a["ctrl.y"], rtol=0, atol=1e-13)


def test_vm_and_native_paths_agree(run_text):
    a = run_text(LOOP, jit="on")
    b = run_text(LOOP, jit="off")
    assert a.info["path"] == "native" and b.info["path"] == "vm"
    np.testing.assert_allclose(a["plant.y"], b["plant.y"], rtol=0, atol=1e-13)


def test_cvodes_matches_rk4(run_text):
    a = run_text(LOOP.replace("max_step: 0.01", "max_step: 0.001"))
    b = run_text(LOOP.replace("max_step: 0.01", "solver: cvodes"))
    np.testing.assert_allclose(a["plant.y"], b["plant.y"], atol=1e-8)


def test_overrides_change_parameters(run_text):
    a = run_text(LOOP)
    b = run_text(LOOP, {"ctrl.kp": 1.0, "simulation.duration": 1.0})
    assert b.t[-1] == pytest.approx(1.0)
    assert b["ctrl.u"][0, 0] == pytest.approx(1.0 + 0.1)
    assert a["ctrl.u"][0, 0] != b["ctrl.u"][0, 0]


def test_subdiagram_is_flattened(write_text, tmp_path):
    write_text("""
        blocks:
          ctrl: {type: pid, sample_time: 0.1, kp: 3.0, ki: 1.0}
          plant: {type: state_space, A: [[-1.0]], B: [[1.0]], C: [[1.0]]}
        connections:
          - plant.y -> ctrl.y
          - ctrl.u -> plant.u
        inputs: {r: [ctrl.r]}
        outputs: {y: plant.y}
        """, "servo.yaml")
    top = write_text("""
        simulation: {duration: 2.0, max_step: 0.01}
        blocks:
          ref: {type: step, step_time: 0.0, final: 1.0}
          loop: {type: diagram, file: servo.yaml, set: {ctrl.kp: 3.0}}
          watch: {type: gain, k: 1.0}
        connections:
          - ref.y -> loop.r
          - loop.y -> watch.u
        metrics:
          - {name: final_y, kind: final, signal: loop.y}
        """, "top.yaml")
    from coordsim.engine.simulate import simulate
    res = simulate(top)
    flat = simulate(write_text(LOOP, "flat.yaml"))
    np.testing.assert_allclose(res["loop/plant.y"], flat["plant.y"], atol=1e-14)
    np.testing.assert_allclose(res["watch.y"], flat["plant.y"], atol=1e-14)
    assert res.metrics["final_y"] == pytest.approx(flat["plant.y"][-1, 0])
    # the sub-diagram's exposed output names the inner signal in the results, as in the file
    np.testing.assert_array_equal(res["loop.y"], res["loop/plant.y"])
    np.testing.assert_array_equal(res["loop.y[0]"], res["loop/plant.y"])
    with pytest.raises(KeyError, match="index 1 is outside 'loop/plant.y' of size 1"):
        res["loop.y[1]"]


def test_metrics_windows(run_text):
    res = run_text("""
        simulation: {duration: 1.99, dt: 0.01}
        blocks:
          r: {type: ramp, slope: 1.0}
        connections: []
        metrics:
          - {name: ms, kind: mean_square, signal: r.y, unit: samples, windows: [[0, 100], [100, 200]]}
          - {name: rmse_s, kind: rmse, signal: r.y, windows: [[1.0, 2.0]]}
        """)
    t = np.arange(200) * 0.01
    assert res.metrics["ms"][0] == pytest.approx(np.mean(t[:100] ** 2))
    assert res.metrics["ms"][1] == pytest.approx(np.mean(t[100:] ** 2))
    assert res.metrics["rmse_s"] == pytest.approx(np.sqrt(np.mean(t[100:] ** 2)))


def test_diagram_parameters_and_their_overrides(run_text, write_text):
    text = LOOP.replace("simulation:", "parameters: {gain: 5.0, ref: 2.0}\nsimulation:").replace(
        "kp: 3.0", "kp: $gain").replace("final: 1.0", "final: $ref")
    a = run_text(text)
    assert a["ctrl.u"][0, 0] == pytest.approx(2.0 * (5.0 + 0.1))
    b = run_text(text, {"parameters.gain": 1.0})
    assert b["ctrl.u"][0, 0] == pytest.approx(2.0 * (1.0 + 0.1))
    from coordsim.engine.diagram.reader import load_diagram
    from coordsim.engine.errors import DiagramError
    with pytest.raises(DiagramError, match=r"refers to no diagram parameter \(did you mean '\$gain'"):
        load_diagram(write_text(text.replace("kp: $gain", "kp: $gian")))
    with pytest.raises(DiagramError, match="no parameter 'gian'"):
        load_diagram(write_text(text), {"parameters.gian": 1.0})


@pytest.mark.parametrize("solver", ["cvodes", "idas"])
def test_continuous_only_diagram_with_an_adaptive_solver(run_text, solver):
    """No discrete block at all: the integrator's parameter vector is the time alone."""
    res = run_text(f"""
        simulation: {{duration: 1.0, dt: 0.1, solver: {solver}}}
        blocks:
          c: {{type: constant, value: 1.0}}
          p: {{type: transfer_function, num: [1.0], den: [1.0, 1.0]}}
        connections:
          - c.y -> p.u
        """)
    np.testing.assert_allclose(res["p.y"][:, 0], 1.0 - np.exp(-res.t), atol=1e-8)


def test_adaptive_solver_failure_names_the_tick_and_keeps_the_samples_before(run_text, capfd):
    """x' = x^2 from x(0) = 1 escapes to infinity at t = 1: CVODES gives up on the tick that
    contains it; the error names that tick and the state, without the solver's own dumps."""
    from coordsim.engine.errors import SimulationError

    with pytest.raises(SimulationError) as info:
        run_text("""
            simulation: {duration: 3.0, dt: 0.1, solver: cvodes}
            blocks:
              c: {type: constant, value: 0.0, sample_time: 0.1}
              p: {type: ode, states: [x], inputs: [u], rhs: ["x**2 + u"], x0: [1.0]}
            connections:
              - c.y -> p.u
            """)
    text = str(info.value)
    assert "solver cvodes failed on the tick from t = 0.9 s to 1 s (CVode returned" in text
    assert "block 'p', x = 10" in text  # x(0.9) = 1 / (1 - 0.9)
    res = info.value.results
    assert res.info["status"] == "failed" and res.t[-1] == pytest.approx(0.8)
    np.testing.assert_allclose(res["p.x"][:, 0], 1.0 / (1.0 - res.t), rtol=1e-7)
    assert "Input 0" not in capfd.readouterr().err


def test_a_divergence_before_a_solver_failure_is_reported_as_the_divergence(run_text):
    """x = 1 / (1 - t) passes the bound 3 at t = 0.7, before CVODES gives up on (0.9, 1.0]."""
    from coordsim.engine.errors import DivergenceError

    with pytest.raises(DivergenceError) as info:
        run_text("""
            simulation: {duration: 3.0, dt: 0.1, solver: cvodes, divergence_bound: 3.0}
            blocks:
              c: {type: constant, value: 0.0, sample_time: 0.1}
              p: {type: ode, states: [x], inputs: [u], rhs: ["x**2 + u"], x0: [1.0], outputs: {y: ["x"]}}
            connections:
              - c.y -> p.u
            metrics:
              - {name: peak, kind: max_abs, signal: p.y}
            """)
    assert info.value.time == pytest.approx(0.7) and info.value.block == "p"
    assert info.value.results.metrics["peak"] == pytest.approx(1.0 / (1.0 - 0.6), rel=1e-7)


def test_an_exposed_element_is_a_signal_of_size_one(write_text):
    """outputs: {y: "c.y[1]"}: the sub-diagram's y is that element in metrics, logs and results."""
    from coordsim.engine.errors import DiagramError
    from coordsim.engine.simulate import simulate

    write_text("""
        blocks:
          c: {type: constant, value: [1.0, 2.0], sample_time: 0.1}
        connections: []
        outputs: {y: "c.y[1]"}
        """, "sub.yaml")
    top = """
        simulation: {duration: 0.2}
        blocks:
          s: {type: diagram, file: sub.yaml}
        connections: []
        log: [s/c.y]
        metrics:
          - {name: m, kind: final, signal: s.y}
        """
    res = simulate(write_text(top, "top.yaml"))
    assert res.metrics["m"] == 2.0
    np.testing.assert_array_equal(res["s.y"], res["s/c.y"][:, 1:2])
    np.testing.assert_array_equal(res["s.y[0]"], res["s/c.y"][:, 1:2])
    with pytest.raises(KeyError, match="'s.y' is the single element 's/c.y\\[1\\]'"):
        res["s.y[1]"]
    with pytest.raises(DiagramError, match=r"'s.y\[1\]': sub-diagram output 's.y' is the single element 'c.y\[1\]'"):
        simulate(write_text(top.replace("signal: s.y}", "signal: \"s.y[1]\"}"), "top2.yaml"))
