"""Exported FMUs describe what they do: t0 dependencies, parameters, DefaultExperiment, units,
non-finite outputs, step sizes, sources, glibc symbol versions.

The PI and NN controllers of the seed's Ch. 7 boiler diagrams are exported from their
diagrams (FMI 2 and 3, one module-scoped build each) and checked against the engine: the
dependencies the modelDescription declares against the engine's own feedthrough, their
behaviour against the engine's run of the diagram (also with a parameter overridden).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import coordsim
from coordsim.engine.block import Block, Param, Port
from coordsim.engine.build import build_system
from coordsim.engine.diagram.reader import SignalRef, load_diagram
from coordsim.engine.simulate import simulate
from coordsim.fmus.errors import FmuNotExportable
from coordsim.fmus.export import export_block, export_fmu
from coordsim.fmus.model_description import base_unit

DIAGRAMS = Path(coordsim.__file__).parent / "diagrams"
PI_DIAGRAM, NN_DIAGRAM = DIAGRAMS / "ch7_thermal_pi.yaml", DIAGRAMS / "ch7_thermal_nn.yaml"


@pytest.fixture(scope="module")
def controllers(tmp_path_factory):
    d = tmp_path_factory.mktemp("controllers")
    out = {}
    for key, diagram, block in (("pi", PI_DIAGRAM, "pi"), ("nn", NN_DIAGRAM, "nn")):
        for v in ("2.0", "3.0"):
            out[f"{key}{v[0]}"] = export_block(diagram, block, d / f"{key}{v[0]}.fmu", v)
    return out


def read_md(path):
    with zipfile.ZipFile(path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


class Master:
    """A minimal co-simulation master (fmpy's FMI wrappers), log messages collected."""

    def __init__(self, path, tmp_path, name="m"):
        from fmpy import extract, read_model_description

        self.md = read_model_description(str(path))
        self.three = self.md.fmiVersion.startswith("3")
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages = []
        kwargs = dict(guid=self.md.guid, unzipDirectory=extract(str(path), str(tmp_path / f"x_{name}")),
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if self.three:
            from fmpy.fmi3 import FMU3Slave

            self.s = FMU3Slave(**kwargs)
            self.s.instantiate(logMessage=lambda env, status, cat, msg: self.messages.append(msg.decode()))
        else:
            from fmpy import calloc, free
            from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                                   fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.messages.append(msg.decode()))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.cb = cb
            self.s = FMU2Slave(**kwargs)
            self.s.instantiate(callbacks=cb)

    def size(self, name):
        v = self.var[name]
        return int(np.prod([int(d.start) for d in v.dimensions])) if self.three and v.dimensions else 1

    def get(self, names):
        vrs = [self.var[n].valueReference for n in names]
        if self.three:
            return list(self.s.getFloat64(vrs, nValues=sum(self.size(n) for n in names)))
        return list(self.s.getReal(vrs))

    def set(self, names, values):
        vrs = [self.var[n].valueReference for n in names]
        values = [float(v) for v in np.ravel(values)]
        return self.s.setFloat64(vrs, values) if self.three else self.s.setReal(vrs, values)

    def enter(self, t0=0.0):
        if self.three:
            self.s.enterInitializationMode(startTime=t0)
        else:
            self.s.setupExperiment(startTime=t0)
            self.s.enterInitializationMode()
        return self

    def init(self, t0=0.0):
        self.enter(t0)
        self.s.exitInitializationMode()
        return self


def status_error(fn):
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException) as info:
        fn()
    assert info.value.status == 3
    return info.value


def scalar_names(ports, three):
    if three:
        return [p.name for p in ports]
    return [n for p in ports for n in ([p.name] if p.size == 1 else [f"{p.name}[{i + 1}]" for i in range(p.size)])]


def engine_samples(diagram_path, block, duration, overrides=None):
    """(block, inputs U, outputs Y) at each of the block's samples in the engine's run."""
    d = load_diagram(diagram_path, {"simulation.duration": duration, **(overrides or {})})
    system = build_system(d)
    b = system.blocks[block]
    ins = [system.source[(block, p.name)] for p in b.input_ports()]
    outs = [(block, p.name) for p in b.output_ports()]
    res = simulate(replace(d, log=tuple(SignalRef(*s) for s in dict.fromkeys(ins + outs))), jit="off")
    every = int(round(b.sample_time / res.info["base_tick_s"])) if b.sample_time else 1
    U = np.hstack([np.reshape(res[f"{s[0]}.{s[1]}"], (len(res.t), -1)) for s in ins])[::every]
    Y = np.hstack([np.reshape(res[f"{s[0]}.{s[1]}"], (len(res.t), -1)) for s in outs])[::every]
    return b, U, Y


def drive(master, block, U, ts, params=None):
    """Outputs of the FMU at each sample when fed the inputs U (parameters set before init)."""
    ins, outs = scalar_names(block.input_ports(), master.three), scalar_names(block.output_ports(), master.three)
    master.enter()
    for name, value in (params or {}).items():
        master.set([name], [value])
    master.s.exitInitializationMode()
    Y, t = [], 0.0
    for k in range(len(U)):
        if ins:
            master.set(ins, U[k])
        Y.append(master.get(outs))
        master.s.doStep(t, ts)
        t += ts
    return np.array(Y)


# --------------------------------------------------------------------------------------------
# t0 dependencies, InitialUnknowns, DefaultExperiment: the PI and NN controllers


@pytest.mark.parametrize("key", ["pi2", "nn2", "pi3", "nn3"])
def test_declared_dependencies_match_engine_feedthrough(controllers, key):
    from fmpy.validation import validate_fmu

    diagram, block = (PI_DIAGRAM, "pi") if key.startswith("pi") else (NN_DIAGRAM, "nn")
    d = load_diagram(diagram)
    system = build_system(d)
    feed = system.feedthrough[block]
    b = system.blocks[block]
    assert feed, "the controllers read their inputs at the instant"
    path = controllers[key]
    assert validate_fmu(str(path)) == []
    root = read_md(path)
    three = key.endswith("3")
    if three:
        by_vr = {v.get("valueReference"): v for v in root.find("ModelVariables")}
        outputs = {o.get("valueReference"): o for o in root.find("ModelStructure").findall("Output")}
        initial = {o.get("valueReference"): o for o in root.find("ModelStructure").findall("InitialUnknown")}
        name_of = lambda ref: by_vr[ref].get("name")  # noqa: E731
    else:
        svs = root.find("ModelVariables").findall("ScalarVariable")
        by_vr = {str(i + 1): sv for i, sv in enumerate(svs)}
        outputs = {u.get("index"): u for u in root.find("ModelStructure/Outputs")}
        initial = {u.get("index"): u for u in root.find("ModelStructure/InitialUnknowns")}
        name_of = lambda ref: by_vr[ref].get("name")  # noqa: E731
    for ref, unknown in outputs.items():
        var = by_vr[ref]
        port = var.get("name").split("[")[0]
        declared = {name_of(r).split("[")[0] for r in unknown.get("dependencies").split()}
        assert declared == {i for i, o in feed if o == port}, var.get("name")
        # it depends on its inputs at t0: calculated, no promised start value, an InitialUnknown
        assert var.get("initial") == "calculated"
        start = var.get("start") if three else var.find("Real").get("start")
        assert start is None
        init_deps = {name_of(r).split("[")[0] for r in initial[ref].get("dependencies").split() if r != "0"}
        assert {i for i, o in feed if o == port} <= init_deps
    de = root.find("DefaultExperiment")
    assert float(de.get("startTime")) == 0.0
    assert float(de.get("stopTime")) == d.sim.duration
    assert float(de.get("stepSize")) == b.sample_time
    params = {v.get("name"): v for v in root.iter() if v.get("causality") == "parameter"}
    assert params and all(v.get("variability") == "fixed" for v in params.values())  # none declared tunable


@pytest.mark.parametrize("key", ["pi2", "pi3"])
def test_pi_output_at_t0_follows_its_inputs(controllers, tmp_path, key):
    """The issue's PI returned -10 after initialisation while promising 0: now the output at t0
    is whatever the inputs make it, kp (r - y) sign-adjusted, and nothing is promised."""
    b = build_system(load_diagram(PI_DIAGRAM)).blocks["pi"]
    r, y = ca.SX.sym("r"), ca.SX.sym("y")
    from coordsim.engine.block import Context

    ctx = Context(0, 0, ca.SX(0, 1), ca.SX(b.initial_dstate()), {"r": r, "y": y}, ca.SX(0, 1), b.sample_time)
    g = ca.Function("g", [r, y], [b.outputs(ctx)["u"]])
    for n, (rv, yv) in enumerate([(0.0, 0.0), (4.0, 1.0), (-4.0, 2.5)]):
        m = Master(controllers[key], tmp_path, name=f"t{n}").enter()
        m.set(["r", "y"], [rv, yv])
        m.s.exitInitializationMode()
        assert m.get(["u"]) == pytest.approx([float(g(rv, yv))], abs=1e-12)
    assert float(g(4.0, 1.0)) != float(g(0.0, 0.0))


@pytest.mark.parametrize("key, setting", [("pi2", ("kp", 1.5)), ("pi3", ("ki", 0.45)),
                                          ("nn2", ("eta", 0.05)), ("nn3", ("eta1", 0.03))])
def test_parameters_change_the_output_as_in_the_engine(controllers, tmp_path, key, setting):
    """An FMU parameter set before initialisation gives the engine's run with that --set."""
    diagram, name = (PI_DIAGRAM, "pi") if key.startswith("pi") else (NN_DIAGRAM, "nn")
    pname, value = setting
    duration = 800.0 if name == "pi" else 1600.0
    b, U, Y_nominal = engine_samples(diagram, name, duration)
    _, U_set, Y_set = engine_samples(diagram, name, duration, {f"{name}.{pname}": value})
    assert np.abs(Y_set - Y_nominal).max() > 1e-3  # the parameter matters in the loop
    m = Master(controllers[key], tmp_path, name="nominal")
    np.testing.assert_allclose(drive(m, b, U, b.sample_time), Y_nominal, rtol=1e-12, atol=1e-12)
    m = Master(controllers[key], tmp_path, name="set")
    np.testing.assert_allclose(drive(m, b, U_set, b.sample_time, {pname: value}), Y_set, rtol=1e-12, atol=1e-12)


def test_fixed_parameter_refused_after_init_tunable_accepted(tmp_path):
    """A parameter made tunable at export takes effect from the next sample; a fixed one is refused."""
    b = build_system(load_diagram(PI_DIAGRAM)).blocks["pi"]
    path = export_fmu(b, tmp_path / "pi_tunable.fmu", parameters={"kp": "tunable", "ki": "fixed"})
    root = read_md(path)
    var = {sv.get("name"): sv for sv in root.iter("ScalarVariable")}
    assert var["kp"].get("variability") == "tunable" and var["ki"].get("variability") == "fixed"
    m = Master(path, tmp_path).init()
    m.set(["r", "y"], [1.0, 0.0])
    u0 = m.get(["u"])[0]
    m.s.doStep(0.0, b.sample_time)
    m.set(["kp"], [2 * 2.2])
    u1 = m.get(["u"])[0]
    # the same as an instance that had the new kp from the start (kp enters the output only)
    m2 = Master(path, tmp_path, name="ref").enter()
    m2.set(["kp"], [2 * 2.2])
    m2.s.exitInitializationMode()
    m2.set(["r", "y"], [1.0, 0.0])
    m2.get(["u"])
    m2.s.doStep(0.0, b.sample_time)
    assert u1 == pytest.approx(m2.get(["u"])[0], abs=1e-12) and u1 != u0
    status_error(lambda: m.set(["ki"], [1.0]))
    assert "'ki' is fixed and cannot be set after initialisation" in m.messages[-1]


# --------------------------------------------------------------------------------------------
# non-finite outputs


class Reciprocal(Block):
    """y = 1 / u: infinite at the default input 0."""

    TYPE = "test_honest_reciprocal"
    TIME_DOMAIN = "discrete"
    PARAMS = (Param("gain", "float", 1.0),)

    def input_ports(self):
        return (Port("u", 1),)

    def output_ports(self):
        return (Port("y", 1),)

    def outputs(self, ctx):
        return {"y": self.p["gain"] / ctx.u["u"]}


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_non_finite_output_is_an_fmi_error_naming_the_output(tmp_path, version):
    path = export_fmu(Reciprocal.from_params("recip", {}, 0.5), tmp_path / "r.fmu", version)
    m = Master(path, tmp_path).init()
    status_error(lambda: m.get(["y"]))
    assert re.search(r"output 'y' is infinite at t = 0 \(inputs: u = 0\)", m.messages[-1]), m.messages
    m = Master(path, tmp_path, name="ok").enter()
    m.set(["u"], [4.0])
    m.s.exitInitializationMode()
    assert m.get(["y"]) == [0.25]
    m.s.doStep(0.0, 0.5)
    m.set(["u"], [0.0])
    status_error(lambda: m.get(["y"]))  # the next sample sees u = 0
    assert "output 'y' is infinite at t = 0.5" in m.messages[-1]


@pytest.mark.slow
@pytest.mark.parametrize("diagram, block", [("ch7_two_robots_nnbc.yaml", "nnbc"), ("ch5_two_robots_kbc.yaml", "kbc_p")])
def test_coordinators_at_default_inputs_are_an_error_not_nan(tmp_path, diagram, block):
    """The issue's cases: the NNBC and the perfect-predictor KBC at default inputs returned NaN
    with status OK; now an fmi2Error naming the output (~20 s and ~40 s of gcc)."""
    path = export_block(DIAGRAMS / diagram, block, tmp_path / f"{block}.fmu")
    m = Master(path, tmp_path).init()
    outs = [v.name for v in m.md.modelVariables if v.causality == "output"]
    try:
        values = m.get(outs)
    except Exception:
        assert re.search(r"fmi2GetReal: output '[^']+' is (NaN|infinite) at t = 0 \(inputs: ", m.messages[-1]), m.messages
    else:
        assert np.all(np.isfinite(values))


# --------------------------------------------------------------------------------------------
# units, stateless and noise-free blocks, step sizes


def test_base_units():
    assert base_unit("N.m") == ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0)
    assert base_unit("N m") == base_unit("N.m") == base_unit("kg*m^2/s^2")
    assert base_unit("m/s^2") == ({"m": 1, "s": -2}, 1.0, 0.0)
    assert base_unit("rad/s") == ({"rad": 1, "s": -1}, 1.0, 0.0)
    assert base_unit("1/s") == ({"s": -1}, 1.0, 0.0)
    assert base_unit("N/(N m)") == ({"m": -1}, 1.0, 0.0)
    exps, factor, offset = base_unit("deg")
    assert exps == {"rad": 1} and factor == pytest.approx(np.pi / 180)
    assert base_unit("km/h")[1] == pytest.approx(1000 / 3600)
    assert base_unit("degC") == ({"K": 1}, 1.0, 273.15)
    assert base_unit("MiB") is None and base_unit("joint torques") is None and base_unit("") is None


def test_units_declared_with_base_units(tmp_path):
    class Torque(Reciprocal):
        TYPE = "test_honest_torque"

        def input_ports(self):
            return (Port("u", 1, "rad"),)

        def output_ports(self):
            return (Port("y", 1, "N.m"), Port("w", 1, "furlong"))

        def outputs(self, ctx):
            return {"y": 2 * ctx.u["u"], "w": ctx.u["u"]}

    from fmpy.validation import validate_fmu

    path = export_fmu(Torque.from_params("torque", {}, 0.1), tmp_path / "t.fmu")
    assert validate_fmu(str(path)) == []
    units = {u.get("name"): u.find("BaseUnit") for u in read_md(path).find("UnitDefinitions")}
    assert units["N.m"].attrib == {"kg": "1", "m": "2", "s": "-2"}
    assert units["rad"].attrib == {"rad": "1"}
    assert units["furlong"] is None  # unknown: declared by name only


def test_stateless_block_without_sample_time(tmp_path):
    """The actuator (dead zone + saturation, no sample time) at every communication point."""
    path = export_block(PI_DIAGRAM, "actuator", tmp_path / "act.fmu")
    root = read_md(path)
    assert float(root.find("DefaultExperiment").get("stepSize")) == 8.0  # the diagram's base tick
    b = build_system(load_diagram(PI_DIAGRAM)).blocks["actuator"]
    from coordsim.engine.block import Context

    u_sym = ca.SX.sym("u")
    g = ca.Function("g", [u_sym], [b.outputs(Context(0, 0, ca.SX(0, 1), ca.SX(0, 1), {"u": u_sym}, ca.SX(0, 1),
                                                     None))["y"]])
    m = Master(path, tmp_path).init()
    t, seen = 0.0, set()
    for h, u in zip([0.3, 8.0, 2.5, 0.01, 11.0, 0.7, 3.3], [-20.0, -7.0, -2.0, 3.0, 8.5, 14.5, 0.5]):
        m.set(["u"], [u])
        want = float(g(u))
        seen.add("zero" if want == 0 else "saturated" if abs(want) == 10 else "linear")
        assert m.get(["y"]) == pytest.approx([want], abs=1e-12), u
        m.s.doStep(t, h)
        t += h
    assert b.sample_time is None and seen == {"zero", "saturated", "linear"}


def test_noise_free_armax_exported_noisy_refused(tmp_path):
    b, U, Y = engine_samples(PI_DIAGRAM, "boiler", 800.0)
    path = export_block(PI_DIAGRAM, "boiler", tmp_path / "boiler.fmu")
    m = Master(path, tmp_path)
    np.testing.assert_allclose(drive(m, b, U, b.sample_time), Y, rtol=1e-12, atol=1e-12)
    assert np.abs(Y[:, 0]).max() > 0.5
    with pytest.raises(FmuNotExportable, match="noise value\\(s\\) per tick that reach its equations"):
        export_block(PI_DIAGRAM, "boiler", tmp_path / "noisy.fmu", overrides={"boiler.noise_variance": 0.5})


def test_continuous_block_refuses_off_grid_steps(tmp_path):
    """A continuous plant (the 2-link arm) integrates with the engine's RK4 and the fixed step h:
    a step ending off the grid is refused with the reason logged; on the grid it equals the engine."""
    diagram = DIAGRAMS / "ch3_robot_computed_torque.yaml"
    path = export_block(diagram, "arm_exact", tmp_path / "arm.fmu")
    b, U, Y = engine_samples(diagram, "arm_exact", 1.0)
    m = Master(path, tmp_path)
    np.testing.assert_allclose(drive(m, b, U, 0.01), Y, rtol=1e-9, atol=1e-12)
    assert "grid" in read_md(path).get("description")
    m = Master(path, tmp_path, name="off").init()
    m.s.doStep(0.0, 0.02)
    status_error(lambda: m.s.doStep(0.02, 0.015))
    assert "not on the grid startTime + k*0.01" in m.messages[-1]


def test_discrete_steps_not_multiples_are_exact(controllers, tmp_path):
    """A discrete block's step that is not a multiple of Ts takes every sample inside it with
    the inputs held: two steps of 12 s give the samples at 0, 8, 16 as three steps would."""
    m = Master(controllers["pi2"], tmp_path, name="a").init()
    m.set(["r", "y"], [1.0, 0.5])
    m.s.doStep(0.0, 12.0)
    m.s.doStep(12.0, 12.0)  # samples at 16 (and 8 inside the first step)
    a = m.get(["u"])
    m2 = Master(controllers["pi2"], tmp_path, name="b").init()
    m2.set(["r", "y"], [1.0, 0.5])
    for k in range(2):
        m2.s.doStep(8.0 * k, 8.0)
    m2.s.doStep(16.0, 8.0)  # past 16: the sample at 16 is held
    assert a == m2.get(["u"])


def test_cli_set_overrides_before_export(tmp_path, capsys):
    from coordsim.cli import main

    out = tmp_path / "pi.fmu"
    assert main(["export-fmu", str(PI_DIAGRAM), "--block", "pi", "--set", "pi.kp=1.5", "-o", str(out)]) == 0
    assert "block 'pi'" in capsys.readouterr().out
    var = {sv.get("name"): sv for sv in read_md(out).iter("ScalarVariable")}
    assert float(var["kp"].find("Real").get("start")) == 1.5


# --------------------------------------------------------------------------------------------
# sources/ and the binary's glibc symbol versions


def _glibc_versions(so: Path) -> set[tuple[int, ...]]:
    out = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True, check=True).stdout
    return {tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBC_([0-9.]+)", out)}


@pytest.mark.skipif(not shutil.which("objdump"), reason="objdump not installed")
def test_binaries_need_glibc_2_17_at_most(controllers, tmp_path):
    for key, path in controllers.items():
        with zipfile.ZipFile(path) as zf:
            so = [n for n in zf.namelist() if n.startswith("binaries/") and n.endswith(".so")]
            assert len(so) == 1
            zf.extract(so[0], tmp_path / key)
        versions = _glibc_versions(tmp_path / key / so[0])
        assert versions and max(versions) <= (2, 17), (key, sorted(versions))


@pytest.mark.skipif(not shutil.which("cmake"), reason="cmake not installed")
@pytest.mark.parametrize("key", ["pi2", "pi3"])
def test_binary_rebuilt_from_sources_behaves_the_same(controllers, tmp_path, key):
    """fmpy builds the binary from sources/ (buildDescription.xml for FMI 3, SourceFiles for FMI 2)."""
    import fmpy
    from fmpy.build import build_platform_binary

    src = controllers[key]
    unzip = tmp_path / "unzipped"
    with zipfile.ZipFile(src) as zf:
        names = zf.namelist()
        assert "sources/csfmu_tick.c" in names and "sources/README.txt" in names
        assert ("sources/buildDescription.xml" in names) == key.endswith("3")
        zf.extractall(unzip)
    shutil.rmtree(unzip / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzip, build_dir=tmp_path / "build")
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for f in unzip.rglob("*"):
            if f.is_file():
                zf.write(f, f.relative_to(unzip).as_posix())
    b, U, Y = engine_samples(PI_DIAGRAM, "pi", 400.0)
    np.testing.assert_allclose(drive(Master(rebuilt, tmp_path, name="rb"), b, U, 8.0), Y, rtol=1e-12, atol=1e-12)
    assert fmpy.validation.validate_fmu(str(rebuilt)) == []
