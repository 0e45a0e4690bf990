"""Whole diagrams exported as FMUs: the ch7 thermal PI loop and the ch3 computed-torque arm as
co-simulation FMUs (the engine's tick with its RK4 inside), the arm as a model-exchange FMU
(fmpy's CVODE integrates the CasADi right-hand side), each run by fmpy against ``coordsim run``
of the same diagram; the ME FMU's directional derivatives against finite differences.
"""
from __future__ import annotations

import ctypes
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

import coordsim
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.simulate import simulate
from coordsim.fmus.errors import FmuNotExportable
from coordsim.fmus.export import export_diagram
from coordsim.fmus.me_export import export_model_exchange

DIAGRAMS = Path(coordsim.__file__).parent / "diagrams"
THERMAL, ARM = DIAGRAMS / "ch7_thermal_pi.yaml", DIAGRAMS / "ch3_robot_computed_torque.yaml"
THERMAL_S, ARM_S = 4000.0, 2.0  # simulated durations (500 and 200 samples)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    d = tmp_path_factory.mktemp("diagram_fmus")
    return {
        "thermal2": export_diagram(THERMAL, d / "thermal2.fmu", "2.0", {"simulation.duration": THERMAL_S}),
        "thermal3": export_diagram(THERMAL, d / "thermal3.fmu", "3.0", {"simulation.duration": THERMAL_S}),
        "arm2": export_diagram(ARM, d / "arm2.fmu", "2.0", {"simulation.duration": ARM_S}),
        "arm_me": export_model_exchange(ARM, d / "arm_me.fmu", overrides={"simulation.duration": ARM_S}),
        "plant_me": export_model_exchange(ARM, d / "plant_me.fmu", block="arm_exact"),
        "arm_me3": export_model_exchange(ARM, d / "arm_me3.fmu", "3.0", overrides={"simulation.duration": ARM_S}),
        "plant_me3": export_model_exchange(ARM, d / "plant_me3.fmu", "3.0", block="arm_exact"),
    }


def engine_run(path, duration):
    return simulate(load_diagram(path, {"simulation.duration": duration}))


def columns(res, name, size):
    """A signal of an fmpy result (FMI 2 scalar names name[1].., or an FMI 3 array) as (n, size)."""
    names = res.dtype.names
    if name in names:
        return np.reshape(res[name], (len(res), -1))
    return np.column_stack([res[f"{name}[{i + 1}]"] for i in range(size)])


@pytest.mark.parametrize("key, diagram, duration", [("thermal2", THERMAL, THERMAL_S), ("thermal3", THERMAL, THERMAL_S),
                                                    ("arm2", ARM, ARM_S)])
def test_co_simulation_fmu_equals_coordsim_run(built, key, diagram, duration):
    import fmpy
    from fmpy.validation import validate_fmu

    path = built[key]
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    ref = engine_run(diagram, duration)
    h = ref.info["base_tick_s"]
    assert md.defaultExperiment.stepSize == f"{h:g}" or float(md.defaultExperiment.stepSize) == h
    assert float(md.defaultExperiment.stopTime) == duration
    res = fmpy.simulate_fmu(str(path), stop_time=duration, output_interval=h)
    assert len(res) == len(ref.t)
    np.testing.assert_allclose(res["time"], ref.t, rtol=0, atol=1e-9 * duration)
    worst = 0.0
    for name, values in ref.signals.items():
        want = np.reshape(values, (len(ref.t), -1))
        got = columns(res, name, want.shape[1])
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=name)
        worst = max(worst, float(np.abs(got - want).max()))
        assert np.abs(want).max() > 0.1, name  # the loop does something
    print(f"{key}: {len(ref.t)} samples, largest |fmpy - coordsim run| = {worst:.3g}")


def test_co_simulation_diagram_refuses_off_grid_steps(built, tmp_path):
    import fmpy
    from fmpy import calloc, free
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    path = built["arm2"]
    md = fmpy.read_model_description(str(path))
    messages = []
    cb = fmi2CallbackFunctions()  # kept alive for the instance's lifetime
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append(msg.decode()))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path), str(tmp_path / "x")),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="off")
    s.instantiate(callbacks=cb)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.03)
    with pytest.raises(FMICallException):
        s.doStep(0.03, 0.005)
    assert "fmi2DoStep: communicationStepSize = 0.005" in messages[-1] and "not on the grid startTime + k*0.01" in messages[-1]
    s.freeInstance()
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    assert "communication points must lie on the grid" in root.get("description")


@pytest.mark.parametrize("key", ["arm_me", "arm_me3"])
def test_model_exchange_fmu_equals_coordsim_run_to_integrator_tolerance(built, key):
    """CVODE (rtol 1e-10) on the CasADi right-hand side with the servo's sample events against
    the engine's RK4 (1 ms substeps): equal to the integrators' accuracy."""
    import fmpy
    from fmpy.validation import validate_fmu

    path = built[key]
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    assert md.coSimulation is None
    me = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml")).find("ModelExchange")
    # (fmpy reads only FMI 2's spelling, providesDirectionalDerivative)
    assert me.get("providesDirectionalDerivatives" if key.endswith("3") else "providesDirectionalDerivative") == "true"
    assert len(md.derivatives) == 8  # two arms, (q, dq) each
    ref = engine_run(ARM, ARM_S)
    res = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=ARM_S, output_interval=0.01,
                            record_events=False, relative_tolerance=1e-10)
    assert len(res) == len(ref.t)
    # the engine itself with 10x smaller RK4 substeps: how far its 1 ms solution is from exact
    fine = simulate(load_diagram(ARM, {"simulation.duration": ARM_S, "simulation.max_step": 1e-4}))
    for name in ("arm_exact.q", "arm_inexact.q", "servo_exact.tau", "servo_inexact.tau"):
        want = np.asarray(ref[name])
        got = columns(res, name, 2)
        scale = np.abs(want).max()
        err = np.abs(got - want).max() / scale
        rk4_err = np.abs(np.asarray(fine[name]) - want).max() / scale
        print(f"{name}: |ME - run| / max = {err:.2e} (run at 1e-4 s vs run: {rk4_err:.2e})")
        assert err < 1e-6, name


def _me_instance(path, tmp_path, name):
    import fmpy
    from fmpy.fmi2 import FMU2Model

    md = fmpy.read_model_description(str(path))
    m = FMU2Model(guid=md.guid, unzipDirectory=fmpy.extract(str(path), str(tmp_path / name)),
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.newDiscreteStates()
    m.enterContinuousTimeMode()
    return md, m


@pytest.mark.parametrize("key", ["arm_me", "plant_me"])
def test_directional_derivatives_equal_finite_differences(built, tmp_path, key):
    md, m = _me_instance(built[key], tmp_path, key)
    states = [d.variable.derivative for d in md.derivatives]
    ders = [d.variable for d in md.derivatives]
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    nx = len(states)
    rng = np.random.default_rng(5)
    x = np.array(m.getReal([s.valueReference for s in states])) + 0.1 * rng.standard_normal(nx)
    u = rng.uniform(-20, 20, len(inputs))
    m.setTime(0.004)  # before the next sample event (t = 0.01)
    put = lambda xv: m.setContinuousStates((ctypes.c_double * nx)(*xv), nx)  # noqa: E731
    put(x)
    if inputs:
        m.setReal([v.valueReference for v in inputs], u)
    unknowns = [v.valueReference for v in ders + outputs]

    def f(xv, uv):
        put(xv)
        if inputs:
            m.setReal([v.valueReference for v in inputs], uv)
        return np.array(m.getReal(unknowns))

    knowns = [(s.valueReference, "x", i) for i, s in enumerate(states)] + \
             [(v.valueReference, "u", i) for i, v in enumerate(inputs)]
    worst = 0.0
    for ref, kind, i in knowns:
        ad = np.array(m.getDirectionalDerivative(unknowns, [ref], [1.0]))
        eps = 1e-6 * max(1.0, abs(x[i] if kind == "x" else u[i]))
        xp, xm, up, um = x.copy(), x.copy(), u.copy(), u.copy()
        if kind == "x":
            xp[i] += eps
            xm[i] -= eps
        else:
            up[i] += eps
            um[i] -= eps
        fd = (f(xp, up) - f(xm, um)) / (2 * eps)
        f(x, u)
        np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(fd).max()))
        worst = max(worst, float(np.abs(ad - fd).max()))
    # a seed combining several knowns is the sum of the single-direction derivatives
    seed = rng.standard_normal(len(knowns))
    combined = np.array(m.getDirectionalDerivative(unknowns, [k[0] for k in knowns], list(seed)))
    single = sum(s * np.array(m.getDirectionalDerivative(unknowns, [k[0]], [1.0])) for s, k in zip(seed, knowns))
    np.testing.assert_allclose(combined, single, rtol=1e-12, atol=1e-12)
    print(f"{key}: {len(unknowns)} unknowns x {len(knowns)} knowns, largest |AD - FD| = {worst:.2e}")
    assert key != "plant_me" or inputs  # the plant alone has the torque input


@pytest.mark.parametrize("key", ["arm_me3", "plant_me3"])
def test_fmi3_directional_derivatives_equal_finite_differences(built, tmp_path, key):
    """fmi3GetDirectionalDerivative (array variables: a seed per element) against central
    differences of fmi3GetContinuousStateDerivatives / fmi3GetFloat64."""
    import fmpy
    from fmpy.fmi3 import FMU3Model

    path = built[key]
    md = fmpy.read_model_description(str(path))
    m = FMU3Model(guid=md.guid, unzipDirectory=fmpy.extract(str(path), str(tmp_path / key)),
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName=key)
    m.instantiate()
    m.enterInitializationMode(startTime=0.0)
    m.exitInitializationMode()
    m.updateDiscreteStates()
    m.enterContinuousTimeMode()
    size = lambda v: int(np.prod([int(d.start) for d in v.dimensions])) if v.dimensions else 1  # noqa: E731
    ders = [d.variable for d in md.derivatives]
    states = [d.derivative for d in ders]
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    unknowns = [v.valueReference for v in ders + outputs]
    n_unknown = sum(size(v) for v in ders + outputs)
    nx, nu = len(states), sum(size(v) for v in inputs)
    rng = np.random.default_rng(9)
    x = np.array(m.getFloat64([s.valueReference for s in states])) + 0.1 * rng.standard_normal(nx)
    u = rng.uniform(-20, 20, nu)
    m.setTime(0.004)

    def f(xv, uv):
        m.setContinuousStates((ctypes.c_double * nx)(*xv), nx)
        if inputs:
            m.setFloat64([v.valueReference for v in inputs], list(uv))
        return np.array(m.getFloat64(unknowns, nValues=n_unknown))

    f(x, u)
    worst = 0.0
    directions = [([s.valueReference], "x", i) for i, s in enumerate(states)]
    directions += [([v.valueReference for v in inputs], "u", i) for i in range(nu)]
    for knowns, kind, i in directions:
        seed = [1.0] if kind == "x" else list(np.eye(nu)[i])
        ad = np.array(m.getDirectionalDerivative(unknowns, knowns, seed, n_unknown))
        eps = 1e-6 * max(1.0, abs(x[i] if kind == "x" else u[i]))
        dx, du = np.zeros(nx), np.zeros(nu)
        (dx if kind == "x" else du)[i] = eps
        fd = (f(x + dx, u + du) - f(x - dx, u - du)) / (2 * eps)
        f(x, u)
        np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(fd).max()))
        worst = max(worst, float(np.abs(ad - fd).max()))
    print(f"{key}: {n_unknown} unknown elements x {len(directions)} directions, largest |AD - FD| = {worst:.2e}")
    assert (nu > 0) == (key == "plant_me3")


def test_model_exchange_structure_of_the_plant(built):
    """The arm alone: q' = dq depends on dq only, dq' on q, dq and the torque; q and dq are
    the outputs (no feedthrough from the torque)."""
    import fmpy

    md = fmpy.read_model_description(str(built["plant_me"]))
    deps = {d.variable.derivative.name: {v.name for v in d.dependencies} for d in md.derivatives}
    assert deps == {"arm_exact.q1": {"arm_exact.dq1"}, "arm_exact.q2": {"arm_exact.dq2"},
                    "arm_exact.dq1": {"arm_exact.q1", "arm_exact.q2", "arm_exact.dq1", "arm_exact.dq2",
                                      "tau[1]", "tau[2]"},
                    "arm_exact.dq2": {"arm_exact.q1", "arm_exact.q2", "arm_exact.dq1", "arm_exact.dq2",
                                      "tau[1]", "tau[2]"}}
    outs = {u.variable.name: {v.name for v in u.dependencies} for u in md.outputs}
    assert outs["q[1]"] == {"arm_exact.q1"} and outs["dq[2]"] == {"arm_exact.dq2"}
    assert not any(v.causality == "input" for u in md.outputs for v in u.dependencies)


def test_noisy_or_variable_step_diagrams_refused(tmp_path):
    with pytest.raises(FmuNotExportable, match="noise of block\\(s\\) boiler reaches the equations"):
        export_diagram(THERMAL, tmp_path / "x.fmu", overrides={"boiler.noise_variance": 0.5})
    with pytest.raises(FmuNotExportable, match="simulation.solver is 'cvodes'"):
        export_diagram(ARM, tmp_path / "x.fmu", overrides={"simulation.solver": "cvodes"})
    assert not (tmp_path / "x.fmu").exists()


def test_cli_exports_whole_diagram_and_model_exchange(tmp_path, capsys):
    import fmpy
    from coordsim.cli import main

    out = tmp_path / "loop.fmu"
    assert main(["export-fmu", str(THERMAL), "--set", "simulation.duration=80", "-o", str(out)]) == 0
    assert "co-simulation, diagram 'ch7_thermal_pi'" in capsys.readouterr().out
    assert float(fmpy.read_model_description(str(out)).defaultExperiment.stopTime) == 80
    out = tmp_path / "plant.fmu"
    assert main(["export-fmu", str(ARM), "--block", "arm_exact", "--me", "-o", str(out)]) == 0
    assert "model exchange, block 'arm_exact'" in capsys.readouterr().out
    assert fmpy.read_model_description(str(out)).modelExchange is not None


def test_every_binary_loads_on_glibc_2_17(built, tmp_path):
    """No GLIBC_2.18+ symbol version (exp/log/pow are bound to their GLIBC_2.2.5 versions)."""
    import re
    import shutil
    import subprocess

    if not shutil.which("objdump"):
        pytest.skip("objdump not installed")
    for key, path in built.items():
        with zipfile.ZipFile(path) as zf:
            (so,) = [n for n in zf.namelist() if n.startswith("binaries/") and n.endswith(".so")]
            zf.extract(so, tmp_path / key)
        dump = subprocess.run(["objdump", "-T", str(tmp_path / key / so)], capture_output=True, text=True,
                              check=True).stdout
        versions = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBC_([0-9.]+)", dump)}
        assert versions and max(versions) <= (2, 17), (key, sorted(versions))


def test_computing_delay_split_inside_the_co_simulation_fmu(tmp_path):
    """ch8: the controller's output reaches the arm 4 ms after each 10 ms sample (the hold
    interval split inside the RK4 integration): the FMU equals coordsim run."""
    import fmpy

    from coordsim.engine.build import build_system

    diagram = DIAGRAMS / "ch8_delay_margins.yaml"
    overrides = {"simulation.duration": 1.0, "cdelay.delay": 0.004}
    system = build_system(load_diagram(diagram, overrides))
    assert system.blocks["cdelay"].needs_split() and system.blocks["arm"].n_cstate
    path = export_diagram(diagram, tmp_path / "delay.fmu", overrides=overrides)
    ref = simulate(load_diagram(diagram, overrides))
    res = fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=ref.info["base_tick_s"])
    no_delay = simulate(load_diagram(diagram, {**overrides, "cdelay.delay": 0.0}))
    moved = False
    for name, values in ref.signals.items():
        want = np.reshape(values, (len(ref.t), -1))
        np.testing.assert_allclose(columns(res, name, want.shape[1]), want, rtol=1e-9, atol=1e-9, err_msg=name)
        moved |= bool(np.abs(want - np.reshape(no_delay[name], want.shape)).max() > 1e-6)
    assert moved  # the delay changes the run


def test_diagram_parameters_change_the_run_as_set_does(tmp_path, capsys):
    """export-fmu --parameter pi.kp: the FMU's start value of pi.kp gives coordsim run --set pi.kp=..."""
    import fmpy
    from coordsim.cli import main

    out = tmp_path / "loop.fmu"
    assert main(["export-fmu", str(THERMAL), "--set", "simulation.duration=800", "--parameter", "pi.kp",
                 "-o", str(out)]) == 0
    md = fmpy.read_model_description(str(out))
    (kp,) = [v for v in md.modelVariables if v.causality == "parameter"]
    assert (kp.name, kp.variability, float(kp.start)) == ("pi.kp", "fixed", 2.2)
    res = fmpy.simulate_fmu(str(out), stop_time=800, output_interval=8.0, start_values={"pi.kp": 1.5})
    ref = simulate(load_diagram(THERMAL, {"simulation.duration": 800, "pi.kp": 1.5}))
    nominal = simulate(load_diagram(THERMAL, {"simulation.duration": 800}))
    np.testing.assert_allclose(res["boiler.y"], np.ravel(ref["boiler.y"]), rtol=1e-12, atol=1e-12)
    assert np.abs(np.ravel(nominal["boiler.y"]) - np.ravel(ref["boiler.y"])).max() > 0.1
    assert main(["export-fmu", str(THERMAL), "--parameter", "nope.kp", "-o", str(out)]) == 1
    assert "--parameter 'nope.kp': no block 'nope'" in capsys.readouterr().err
