"""FMU export: tick function, modelDescription, native FMI 2/3 co-simulation binaries.

The exported FMUs are simulated with fmpy in a subprocess that cannot import casadi or
coordsim (an isolated interpreter whose path holds only fmpy and its dependencies) and
compared with the blocks evaluated directly (CasADi functions of their own equations).
"""
from __future__ import annotations

import ctypes
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from coordsim.engine.block import Block, Context, Param, Port
from coordsim.engine.errors import DiagramError
from coordsim.fmus import FmuError
from coordsim.fmus.export import block_tick_function, export_block, export_fmu


# --------------------------------------------------------------------------------------------
# test blocks (written with the block contract; not registered)


class PI(Block):
    """Discrete PI controller: u(k) = kp e(k) + z(k), z(k+1) = z(k) + ki Ts e(k)."""

    TYPE = "test_export_pi"
    TIME_DOMAIN = "discrete"
    PARAMS = (Param("kp", "float", 2.2), Param("ki", "float", 0.3), Param("z0", "float", 0.0))

    def setup(self):
        self.n_dstate = 1

    def input_ports(self):
        return (Port("e", 1, "rad"),)

    def output_ports(self):
        return (Port("u", 1, "N.m"),)

    def initial_dstate(self):
        return np.array([self.p["z0"]])

    def outputs(self, ctx):
        return {"u": self.p["kp"] * ctx.u["e"] + ctx.z[0]}

    def update(self, ctx):
        return ctx.z + self.p["ki"] * ctx.dt * ctx.u["e"]


class DSS(Block):
    """x(k+1) = A x + B u, y = C x (no feedthrough), v = d u[2] + sin(k) + 0.1 t."""

    TYPE = "test_export_dss"
    TIME_DOMAIN = "discrete"
    PARAMS = (Param("A", "matrix"), Param("B", "matrix"), Param("C", "matrix"), Param("d", "float", 0.5))

    def setup(self):
        self.n_dstate = self.p["A"].shape[0]

    def input_ports(self):
        return (Port("u", self.p["B"].shape[1]),)

    def output_ports(self):
        return (Port("y", self.p["C"].shape[0]), Port("v", 1))

    def initial_dstate(self):
        return np.arange(1.0, self.n_dstate + 1)

    def outputs(self, ctx):
        return {"y": ca.mtimes(self.p["C"], ctx.z),
                "v": self.p["d"] * ctx.u["u"][1] + ca.sin(ctx.k) + 0.1 * ctx.t}

    def update(self, ctx):
        return ca.mtimes(ca.DM(self.p["A"]), ctx.z) + ca.mtimes(ca.DM(self.p["B"]), ctx.u["u"])


class Noisy(PI):
    """A PI whose output carries its noise draw: not exportable (the FMU has no noise input)."""

    TYPE = "test_export_noisy"

    def setup(self):
        self.n_dstate = 1
        self.n_noise = 1

    def outputs(self, ctx):
        return {"u": self.p["kp"] * ctx.u["e"] + ctx.z[0] + 0.1 * ctx.w[0]}


class Continuous(Block):
    TYPE = "test_export_cont"

    def setup(self):
        self.n_cstate = 1


class PyBlock(PI):
    TYPE = "test_export_py"
    SYMBOLIC = False


class NumericSetup(PI):
    """setup() turns kp into a numpy matrix: kp cannot become an FMU parameter."""

    TYPE = "test_export_numeric"

    def setup(self):
        self.n_dstate = 1
        self.K = np.array([[float(self.p["kp"])]])

    def outputs(self, ctx):
        return {"u": ca.mtimes(ca.DM(self.K), ctx.u["e"]) + ctx.z[0]}


TS = 0.25
DSS_PARAMS = {"A": [[0.9, 0.1], [-0.2, 0.8]], "B": [[1.0, 0.0, 0.5], [0.0, 1.0, 1.0]],
              "C": [[1.0, 0.0], [0.5, 2.0]]}


def make_pi(**kw):
    return PI.from_params("pi", {"kp": 2.0, "ki": 0.5, **kw}, TS)


def make_dss():
    return DSS.from_params("dss", DSS_PARAMS, TS)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmus")
    return {
        "pi2": export_fmu(make_pi(), d / "pi2.fmu", parameters={"kp": "tunable", "ki": "fixed"}),
        "dss2": export_fmu(make_dss(), d / "dss2.fmu"),
        "pi3": export_fmu(make_pi(), d / "pi3.fmu", "3.0", parameters={"kp": "tunable", "ki": "fixed"}),
        "dss3": export_fmu(make_dss(), d / "dss3.fmu", "3.0"),
    }


# --------------------------------------------------------------------------------------------
# reference: the block's own equations as CasADi functions, stepped like an FMI master


def block_functions(block):
    z = ca.SX.sym("z", block.n_dstate)
    u = {p.name: ca.SX.sym(p.name, p.size) for p in block.input_ports()}
    t = ca.SX.sym("t")
    ctx = Context(t=t, k=t / block.sample_time, x=ca.SX(0, 1), z=z, u=u, w=ca.SX(0, 1), dt=block.sample_time)
    y = block.outputs(ctx)
    u_all = ca.vertcat(*u.values())
    g = ca.Function("g", [z, u_all, t], [ca.vertcat(*[y[p.name] for p in block.output_ports()])])
    f = ca.Function("f", [z, u_all, t], [block.update(ctx) if block.n_dstate else ca.SX(0, 1)])
    return g, f


def reference_run(block, steps, inputs, t0=0.0):
    """Outputs at each communication point t_n (after the inputs of t_n are set).

    Samples at t0 + k Ts inside [t_n, t_n + h_n) use the inputs of t_n; a communication point
    that is itself a sample instant shows g(z_k, u(t_n)); otherwise the last sample is held.
    """
    g, f = block_functions(block)
    ts = block.sample_time
    z = np.asarray(block.initial_dstate(), float)
    k, t, held, out = 0, t0, None, []
    for n in range(len(steps) + 1):
        u = np.asarray(inputs[n], float)
        tol = 1e-9 * ts + 8 * np.finfo(float).eps * abs(t)
        tk = t0 + k * ts
        out.append(np.asarray(g(z, u, tk)).ravel() if tk <= t + tol else held)
        if n == len(steps):
            break
        tend = t + steps[n]
        while t0 + k * ts < tend - tol:
            tk = t0 + k * ts
            held = np.asarray(g(z, u, tk)).ravel()
            z = np.asarray(f(z, u, tk)).ravel()
            k += 1
        t = tend
    return np.array(out)


# --------------------------------------------------------------------------------------------
# an fmpy-only interpreter: neither casadi nor coordsim importable

MASTER = textwrap.dedent('''
    import json, sys
    sys.path.insert(0, sys.argv[1])
    job = json.load(open(sys.argv[2]))
    isolated = {}
    for name in ("casadi", "coordsim"):
        try:
            __import__(name)
            isolated[name] = False
        except ImportError:
            isolated[name] = True
    import fmpy
    from fmpy import read_model_description, extract
    from fmpy.validation import validate_fmu
    md = read_model_description(job["fmu"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(job["fmu"])
    three = md.fmiVersion.startswith("3")
    if three:
        from fmpy.fmi3 import FMU3Slave as Slave
    else:
        from fmpy.fmi2 import FMU2Slave as Slave
    s = Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="isolated")
    s.instantiate()
    ins = [vr[n] for n in job["inputs"]]
    outs = [vr[n] for n in job["outputs"]]
    if three:
        s.enterInitializationMode(startTime=job["t0"])
        get = lambda: s.getFloat64(outs, nValues=job["ny"])
        put = lambda u: s.setFloat64(ins, u)
    else:
        s.setupExperiment(startTime=job["t0"])
        s.enterInitializationMode()
        get = lambda: s.getReal(outs)
        put = lambda u: s.setReal(ins, u)
    s.exitInitializationMode()
    t, ys = job["t0"], []
    for n, u in enumerate(job["u"]):
        put(u)
        ys.append(get())
        if n < len(job["steps"]):
            s.doStep(t, job["steps"][n])
            t += job["steps"][n]
    s.terminate()
    s.freeInstance()
    plain = [] if job["plain_stop"] is None else fmpy.simulate_fmu(
        job["fmu"], stop_time=job["plain_stop"], output_interval=job["plain_interval"], output=job["plain_outputs"])
    def flat(row):
        out = []
        for x in row:
            x = x.tolist() if hasattr(x, "tolist") else x
            out.extend(flat(x) if isinstance(x, (list, tuple)) else [float(x)])
        return out
    json.dump({"isolated": isolated, "fmpy": fmpy.__file__, "y": ys,
               "validate": validate_fmu(job["fmu"]),
               "plain": [flat(row) for row in (plain.tolist() if len(plain) else [])]}, open(sys.argv[3], "w"))
''')


@pytest.fixture(scope="module")
def fmpy_only_path(tmp_path_factory):
    """A folder holding only fmpy and its dependencies (links to the installed packages)."""
    d = tmp_path_factory.mktemp("fmpy_only")
    for mod in ("fmpy", "numpy", "attr", "attrs", "lxml", "lark"):
        spec = importlib.util.find_spec(mod)
        if spec is None or not spec.submodule_search_locations:
            pytest.skip(f"{mod} is not installed")
        pkg = Path(list(spec.submodule_search_locations)[0])
        (d / pkg.name).symlink_to(pkg, target_is_directory=True)
        libs = pkg.parent / f"{pkg.name}.libs"
        if libs.is_dir():
            (d / libs.name).symlink_to(libs, target_is_directory=True)
    return d


def run_isolated(fmpy_dir, tmp_path, job):
    script, jobfile, result = tmp_path / "master.py", tmp_path / "job.json", tmp_path / "result.json"
    script.write_text(MASTER)
    jobfile.write_text(json.dumps(job))
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-I", "-S", str(script), str(fmpy_dir), str(jobfile), str(result)],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(result.read_text())


STEPS_MULTIPLE = [TS] * 12
STEPS_MIXED = [0.1, 0.15, 0.25, 0.6, 0.05, 0.35, 0.5, 0.125, 0.375, 1.0, 0.07, 0.18]


@pytest.mark.parametrize("steps", [STEPS_MULTIPLE, STEPS_MIXED], ids=["multiples", "non-multiples"])
@pytest.mark.parametrize("version", ["2", "3"])
def test_isolated_fmpy_matches_block(fmus, fmpy_only_path, tmp_path, steps, version):
    rng = np.random.default_rng(7)
    block = make_dss()
    inputs = rng.uniform(-1, 1, (len(steps) + 1, 3))
    if version == "2":
        names_in, names_out = ["u[1]", "u[2]", "u[3]"], ["y[1]", "y[2]", "v"]
    else:
        names_in, names_out = ["u"], ["y", "v"]
    job = {"fmu": str(fmus["dss" + version]), "t0": 0.0, "steps": steps, "u": inputs.tolist(),
           "inputs": names_in, "outputs": names_out, "ny": 3,
           "plain_stop": 10 * TS, "plain_interval": TS,
           "plain_outputs": ["y[1]", "y[2]", "v"] if version == "2" else ["y", "v"]}
    res = run_isolated(fmpy_only_path, tmp_path, job)
    assert res["isolated"] == {"casadi": True, "coordsim": True}
    assert str(fmpy_only_path) in res["fmpy"]
    assert res["validate"] == []
    want = reference_run(block, steps, inputs)
    np.testing.assert_allclose(np.array(res["y"]), want, rtol=1e-12, atol=1e-12)

    # fmpy's own simulate_fmu with zero inputs, against y = C A^k z0, v = sin(k) + 0.1 t
    plain = np.array(res["plain"])
    A, C = np.array(DSS_PARAMS["A"]), np.array(DSS_PARAMS["C"])
    z = block.initial_dstate()
    for k in range(11):
        assert plain[k, 0] == pytest.approx(k * TS, abs=1e-12)
        y = C @ np.linalg.matrix_power(A, k) @ z
        np.testing.assert_allclose(plain[k, 1:], [*y, np.sin(k) + 0.1 * k * TS], rtol=1e-12, atol=1e-12)


def test_isolated_pi_with_parameters_matches_closed_form(fmus, fmpy_only_path, tmp_path):
    e = np.sin(np.arange(13) * 0.7)
    job = {"fmu": str(fmus["pi2"]), "t0": 0.0, "steps": STEPS_MULTIPLE, "u": e[:, None].tolist(),
           "inputs": ["e"], "outputs": ["u"], "ny": 1, "plain_stop": TS, "plain_interval": TS,
           "plain_outputs": ["u"]}
    res = run_isolated(fmpy_only_path, tmp_path, job)
    kp, ki = 2.0, 0.5
    want = [kp * e[k] + ki * TS * e[:k].sum() for k in range(13)]  # u(k) = kp e(k) + ki Ts sum_{j<k} e(j)
    np.testing.assert_allclose(np.array(res["y"]).ravel(), want, rtol=1e-12, atol=1e-12)


def scalar_names(ports):
    return [n for p in ports for n in ([p.name] if p.size == 1 else [f"{p.name}[{i + 1}]" for i in range(p.size)])]


def library_coordinators():
    """The NN controller of the seed's Ch. 7 boiler diagram and a KBC (Ch. 3 tree search)."""
    import coordsim
    import coordsim.blocks  # noqa: F401  (registers the library)
    from coordsim.engine.block import REGISTRY
    from coordsim.engine.build import build_system
    from coordsim.engine.diagram.reader import load_diagram

    diagram = Path(coordsim.__file__).parent / "diagrams" / "ch7_thermal_nn.yaml"
    nn = build_system(load_diagram(diagram)).blocks["nn"]
    kbc = REGISTRY["kbc"].from_params("kbc", dict(a0=-5.0, b0=5.0, epsilon=1e-3, delta=1e-4), 0.01)
    return {"nn": nn, "kbc": kbc}


@pytest.mark.parametrize("which", ["nn", "kbc"])
def test_isolated_fmpy_matches_library_coordinator(fmpy_only_path, tmp_path, which):
    block = library_coordinators()[which]
    path = export_fmu(block, tmp_path / f"{which}.fmu")
    ts = block.sample_time
    steps = [ts] * 40 + [0.3 * ts, 0.7 * ts, 2.5 * ts, 0.5 * ts] * 5
    nu = sum(p.size for p in block.input_ports())
    rng = np.random.default_rng(11)
    inputs = rng.uniform(-3, 3, (len(steps) + 1, nu))
    outs = scalar_names(block.output_ports())
    job = {"fmu": str(path), "t0": 0.0, "steps": steps, "u": inputs.tolist(),
           "inputs": scalar_names(block.input_ports()), "outputs": outs, "ny": len(outs),
           "plain_stop": 2 * ts, "plain_interval": ts, "plain_outputs": outs[:1]}
    res = run_isolated(fmpy_only_path, tmp_path, job)
    assert res["isolated"] == {"casadi": True, "coordsim": True} and res["validate"] == []
    np.testing.assert_allclose(np.array(res["y"]), reference_run(block, steps, inputs), rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------------------------
# tick function and metadata


def test_tick_function_matches_block_equations():
    block = make_dss()
    tick, meta = block_tick_function(block, parameters=())
    g, f = block_functions(block)
    rng = np.random.default_rng(1)
    for _ in range(5):
        z, yh, u, t = rng.normal(size=2), rng.normal(size=3), rng.normal(size=3), rng.uniform(0, 3)
        z_next, y, v = tick(np.concatenate([z, yh]), u, t)
        np.testing.assert_allclose(np.asarray(z_next).ravel(),
                                   np.concatenate([np.asarray(f(z, u, t)).ravel(), np.asarray(g(z, u, t)).ravel()]),
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.concatenate([np.asarray(y).ravel(), np.asarray(v).ravel()]),
                                   np.asarray(g(z, u, t)).ravel(), rtol=0, atol=1e-15)
    assert meta.n_aug == 2 + 3 and meta.sample_time == TS
    assert meta.feedthrough == {("u", "v")}  # y = C z has no feedthrough; v reads u[2] only
    assert meta.dependencies == ((), (), (1,))
    np.testing.assert_allclose(meta.y_start, [*np.array(DSS_PARAMS["C"]) @ [1.0, 2.0], 0.0])


def test_feedthrough_of_pi_and_parameter_vector():
    tick, meta = block_tick_function(make_pi(), parameters={"kp": "tunable", "ki": "fixed"})
    assert meta.feedthrough == {("e", "u")}
    assert [(p.name, p.variability, p.values) for p in meta.parameters] == [("kp", "tunable", (2.0,)),
                                                                             ("ki", "fixed", (0.5,))]
    # p = [kp, ki] really drives the equations
    z_next, y = tick([1.0, 0.0], 2.0, 0.0, [3.0, 4.0])
    assert float(y) == 3.0 * 2.0 + 1.0 and float(z_next[0]) == 1.0 + 4.0 * TS * 2.0


def test_matrix_parameter_is_row_major():
    block = make_dss()
    tick, meta = block_tick_function(block, parameters=["C"])
    (param,) = meta.parameters
    assert param.shape == (2, 2) and param.values == (1.0, 0.0, 0.5, 2.0)
    C2 = np.array([[1.0, 2.0], [3.0, 4.0]])
    _, y, _ = tick([1.0, -1.0, 0, 0, 0], [0, 0, 0], 0.0, C2.ravel())
    np.testing.assert_allclose(np.asarray(y).ravel(), C2 @ [1.0, -1.0])


@pytest.mark.parametrize("block, message", [
    (PyBlock("py", {"kp": 1.0, "ki": 1.0, "z0": 0.0}, TS), "is a Python or FMU block"),
    (Noisy("noisy", {"kp": 1.0, "ki": 1.0, "z0": 0.0}, TS), "noise value\\(s\\) per tick that reach its equations"),
    (Continuous("c", {}, None), "continuous state: it needs a communication step"),
    (PI("nots", {"kp": 1.0, "ki": 1.0, "z0": 0.0}, None), "has discrete state but no sample time"),
    (PI("negts", {"kp": 1.0, "ki": 1.0, "z0": 0.0}, -1.0), "needs a positive sample time"),
])
def test_unexportable_blocks_rejected(block, message, tmp_path):
    with pytest.raises(FmuError, match=message):
        export_fmu(block, tmp_path / "x.fmu")


def test_bad_parameters_rejected():
    with pytest.raises(FmuError, match="has no parameter 'kq'"):
        block_tick_function(make_pi(), parameters=["kq"])
    with pytest.raises(FmuError, match="variability must be"):
        block_tick_function(make_pi(), parameters={"kp": "sometimes"})
    numeric = NumericSetup.from_params("num", {"kp": 2.0}, TS)
    # casadi turns symbols silently into NaN in float()/DM(): caught by comparing with the numeric block
    with pytest.raises(FmuError, match="differ from the numeric block"):
        block_tick_function(numeric, parameters=["kp"])

    class NeedsNumber(PI):
        TYPE = "test_export_needs_number"

        def setup(self):
            self.n_dstate = 1
            if self.p["kp"] < 0:
                raise ValueError("kp < 0")

    with pytest.raises(FmuError, match="setup\\(\\) needs numeric values"):
        block_tick_function(NeedsNumber.from_params("nn", {"kp": 1.0}, TS), parameters=["kp"])


# --------------------------------------------------------------------------------------------
# the archive and its model description


def model_description(path):
    with zipfile.ZipFile(path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def test_fmi2_model_description(fmus):
    from fmpy.validation import validate_fmu

    for path in fmus.values():
        assert validate_fmu(str(path)) == []
    root = model_description(fmus["dss2"])
    assert root.get("fmiVersion") == "2.0"
    cs = root.find("CoSimulation")
    for flag in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate", "canSerializeFMUstate"):
        assert cs.get(flag) == "true"
    assert float(root.find("DefaultExperiment").get("stepSize")) == TS
    svs = root.find("ModelVariables").findall("ScalarVariable")
    by_name = {sv.get("name"): sv for sv in svs}
    # C (used in a CasADi product) and d become parameters; A and B (numeric DM() in update) do not
    assert list(by_name) == ["y[1]", "y[2]", "v", "u[1]", "u[2]", "u[3]", "z[1]", "z[2]",
                             "C[1,1]", "C[1,2]", "C[2,1]", "C[2,2]", "d"]
    for name in ("z[1]", "z[2]"):
        assert (by_name[name].get("variability"), by_name[name].get("initial")) == ("discrete", "exact")
        assert by_name[name].find("Real").get("start") is not None
    # every output at t0 depends on something settable (states, C, d, u): calculated, no start value
    for name in ("y[1]", "y[2]", "v"):
        assert (by_name[name].get("variability"), by_name[name].get("initial")) == ("discrete", "calculated")
        assert by_name[name].find("Real").get("start") is None
    assert (by_name["d"].get("causality"), by_name["d"].get("variability")) == ("parameter", "fixed")
    unknowns = root.find("ModelStructure/Outputs").findall("Unknown")
    assert [(u.get("index"), u.get("dependencies")) for u in unknowns] == [("1", ""), ("2", ""), ("3", "5")]
    # y = C z at t0: y[1] = C11 z1 + C12 z2 (structurally), y[2] = C21 z1 + C22 z2, v = d u[2] (+ t)
    init = {u.get("index"): u.get("dependencies") for u in root.find("ModelStructure/InitialUnknowns")}
    assert init == {"1": "7 8 9 10", "2": "7 8 11 12", "3": "5 13"}

    pi = {sv.get("name"): sv for sv in model_description(fmus["pi2"]).iter("ScalarVariable")}
    assert (pi["kp"].get("causality"), pi["kp"].get("variability")) == ("parameter", "tunable")
    assert (pi["ki"].get("causality"), pi["ki"].get("variability")) == ("parameter", "fixed")
    assert pi["u"].find("Real").get("unit") == "N.m"


def test_fmi3_model_description_uses_arrays(fmus):
    root = model_description(fmus["dss3"])
    assert root.get("fmiVersion") == "3.0" and root.get("instantiationToken")
    vars_ = {v.get("name"): v for v in root.find("ModelVariables")}
    assert vars_["time"].get("causality") == "independent"
    assert [d.get("start") for d in vars_["y"].findall("Dimension")] == ["2"]
    assert [d.get("start") for d in vars_["u"].findall("Dimension")] == ["3"]
    assert vars_["z"].get("start") == "1 2"
    outs = {o.get("valueReference"): o.get("dependencies") for o in root.find("ModelStructure").findall("Output")}
    assert outs == {vars_["y"].get("valueReference"): "", vars_["v"].get("valueReference"): vars_["u"].get("valueReference")}


def test_only_fmi_symbols_exported(fmus, tmp_path):
    with zipfile.ZipFile(fmus["dss2"]) as zf:
        zf.extract("binaries/linux64/dss.so", tmp_path)
    so = tmp_path / "binaries/linux64/dss.so"
    lib = ctypes.CDLL(str(so))
    assert hasattr(lib, "fmi2DoStep") and hasattr(lib, "fmi2Instantiate")
    for hidden in ("csfmu_tick", "cs_do_step", "cs_reset", "csfmu_tick_work"):
        assert not hasattr(lib, hidden), hidden
    if shutil.which("nm"):
        out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True).stdout
        names = [line.split()[-1] for line in out.splitlines() if line.strip()]
        assert names and all(n.startswith("fmi2") for n in names), names


def test_export_block_entry_point(tmp_path):
    path = export_block(make_pi(), "pi", tmp_path / "out" / "pi.fmu", "2.0")
    assert path.is_file() and zipfile.is_zipfile(path)
    with pytest.raises(FmuError, match="not 'other'"):
        export_block(make_pi(), "other", tmp_path / "o.fmu")
    with pytest.raises(TypeError, match="expects a diagram path or a Block"):
        export_block(3.0, "pi", tmp_path / "o.fmu")
    with pytest.raises(FmuError, match="not supported"):
        export_fmu(make_pi(), tmp_path / "o.fmu", fmi_version="1.0")


def test_export_is_deterministic(tmp_path):
    a = export_fmu(make_pi(), tmp_path / "a.fmu")
    b = export_fmu(make_pi(), tmp_path / "b.fmu")
    c = export_fmu(make_pi(kp=3.0), tmp_path / "c.fmu")
    guid = lambda p: model_description(p).get("guid")  # noqa: E731
    assert guid(a) == guid(b) != guid(c)


# --------------------------------------------------------------------------------------------
# FMI calls: state round trip, illegal calls (fmpy in this process, log messages captured)


class Slave:
    """An fmpy slave of an exported FMU with its log messages collected."""

    def __init__(self, path, tmp_path, guid=None, name="inst"):
        from fmpy import extract, read_model_description

        self.md = read_model_description(str(path))
        self.three = self.md.fmiVersion.startswith("3")
        self.messages = []
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        unzip = extract(str(path), str(tmp_path / f"x_{name}"))
        kwargs = dict(guid=guid or self.md.guid, unzipDirectory=unzip,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if self.three:
            from fmpy.fmi3 import FMU3Slave

            self.s = FMU3Slave(**kwargs)
            self.s.instantiate(logMessage=lambda env, status, cat, msg: self.messages.append(msg.decode()))
        else:
            from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
            from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
            from fmpy import calloc, free

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.messages.append(msg.decode()))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.cb = cb
            self.s = FMU2Slave(**kwargs)
            self.s.instantiate(callbacks=cb)

    def init(self, t0=0.0):
        if self.three:
            self.s.enterInitializationMode(startTime=t0)
        else:
            self.s.setupExperiment(startTime=t0)
            self.s.enterInitializationMode()
        self.s.exitInitializationMode()
        return self

    def get(self, names):
        vrs = [self.vr[n] for n in names]
        return self.s.getFloat64(vrs) if self.three else self.s.getReal(vrs)

    def set(self, names, values):
        vrs = [self.vr[n] for n in names]
        return self.s.setFloat64(vrs, values) if self.three else self.s.setReal(vrs, values)

    def step(self, t, h):
        self.s.doStep(t, h)


def status_error(fn):
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException) as info:
        fn()
    assert info.value.status == 3  # fmi2Error / fmi3Error
    return info.value


@pytest.mark.parametrize("key", ["pi2", "pi3"])
def test_fmu_state_round_trip(fmus, tmp_path, key):
    a = Slave(fmus[key], tmp_path, name="a").init()
    e = np.cos(np.arange(20))
    t = 0.0
    for k in range(5):
        a.set(["e"], [e[k]])
        a.step(t, 0.1)
        t += 0.1
    state = a.s.getFMUState()
    blob = a.s.serializeFMUState(state)

    def run_on(slave, t):
        ys = []
        for k in range(5, 15):
            slave.set(["e"], [e[k]])
            ys.append(slave.get(["u", "z"]))
            slave.step(t, 0.1)
            t += 0.1
        return ys

    first = run_on(a, t)
    a.s.setFMUState(state)
    assert run_on(a, t) == first  # the same doubles after restoring

    b = Slave(fmus[key], tmp_path, name="b").init()
    b.s.setFMUState(b.s.deserializeFMUState(blob))
    assert run_on(b, t) == first
    a.s.freeFMUState(state)

    # a corrupt serialization is refused with a message
    bad = bytearray(blob)
    bad[0] ^= 0xFF
    status_error(lambda: b.s.deserializeFMUState(bytes(bad)))
    assert any("bad header" in m for m in b.messages)
    status_error(lambda: b.s.deserializeFMUState(blob[:-8]))
    assert any("bytes, expected" in m for m in b.messages)


def test_state_of_another_model_refused(fmus, tmp_path):
    dss = Slave(fmus["dss2"], tmp_path, name="d").init()
    blob = dss.s.serializeFMUState(dss.s.getFMUState())
    pi = Slave(fmus["pi2"], tmp_path, name="p").init()
    status_error(lambda: pi.s.deserializeFMUState(blob))
    assert pi.messages and ("expected" in pi.messages[-1] or "another model" in pi.messages[-1])


@pytest.mark.parametrize("key", ["pi2", "pi3"])
def test_illegal_calls_rejected_with_logged_message(fmus, tmp_path, key):
    fn = "fmi3" if key.endswith("3") else "fmi2"

    # wrong GUID / instantiation token
    with pytest.raises(Exception):
        Slave(fmus[key], tmp_path, guid="{00000000-0000-0000-0000-000000000000}", name="g")

    s = Slave(fmus[key], tmp_path, name="i1")
    status_error(lambda: s.get(["u"]))  # outputs cannot be read before initialisation
    assert "not allowed in Instantiated" in s.messages[-1]

    s = Slave(fmus[key], tmp_path, name="i2")
    s.set(["ki"], [0.25])  # a fixed parameter before initialisation: fine
    s.init()
    status_error(lambda: s.set(["ki"], [1.0]))
    assert f"{fn}Set" in s.messages[-1] and "'ki' is fixed and cannot be set after initialisation" in s.messages[-1]
    status_error(lambda: s.step(0.0, 0.1))  # the instance is now in the error state
    assert "Error" in s.messages[-1]
    s.s.reset()
    s.init()
    s.set(["e"], [1.0])
    assert s.get(["u"]) == [2.0]
    s.set(["kp"], [5.0])  # tunable: allowed between steps, effective at once at a sample instant
    assert s.get(["u"]) == [5.0]
    s.step(0.0, 0.3)
    status_error(lambda: s.step(0.2, 0.1))
    assert "stepping from the wrong time" in s.messages[-1] and f"{fn}DoStep" in s.messages[-1]

    s = Slave(fmus[key], tmp_path, name="i3").init()
    status_error(lambda: s.set(["u"], [1.0]))
    assert "is an output" in s.messages[-1]
    s = Slave(fmus[key], tmp_path, name="i4").init()
    status_error(lambda: s.step(0.0, -0.1))
    assert "must be > 0" in s.messages[-1]
    s = Slave(fmus[key], tmp_path, name="i5").init()
    if fn == "fmi2":
        status_error(lambda: s.s.getRealOutputDerivatives([s.vr["u"]], [1]))
    else:
        status_error(lambda: s.s.getOutputDerivatives([s.vr["u"]], [1]))
    assert "maxOutputDerivativeOrder" in s.messages[-1]


def test_wrong_guid_and_interface_type_logged(fmus, tmp_path):
    from ctypes import byref

    s = Slave(fmus["pi2"], tmp_path, name="ok")
    comp = s.s.fmi2Instantiate(b"x", 0, s.md.guid.encode(), b"", byref(s.cb), 0, 0)  # model exchange
    assert not comp and "fmi2CoSimulation only" in s.messages[-1]
    comp = s.s.fmi2Instantiate(b"x", 1, b"{wrong}", b"", byref(s.cb), 0, 0)
    assert not comp and "GUID mismatch" in s.messages[-1]


def test_held_outputs_between_samples(fmus, tmp_path):
    s = Slave(fmus["pi2"], tmp_path, name="h").init()
    s.set(["e"], [1.0])
    assert s.get(["u"]) == [2.0]  # sample at t = 0: u = kp e + z0
    s.step(0.0, 0.1)
    s.set(["e"], [100.0])  # between samples the output is held, whatever the input
    assert s.get(["u"]) == [2.0]
    s.step(0.1, 0.15)  # t = 0.25 is a sample: u = kp e + z(1), z(1) = ki Ts e(0)
    assert s.get(["u"]) == pytest.approx([2.0 * 100.0 + 0.5 * TS * 1.0], abs=1e-15)


# --------------------------------------------------------------------------------------------
# the seed's coordinators and sub-diagrams, exported from their diagrams and driven in the
# isolated interpreter with the inputs they see in the engine's own run of the diagram


def _diagram(name):
    import coordsim

    return Path(coordsim.__file__).parent / "diagrams" / name


def engine_io(path, name, duration, subsystem=False):
    """(input ports, output ports, U, Y): block ``name``'s inputs and outputs at each of its
    samples in the engine's run of diagram ``path`` (for a sub-diagram: its exposed ports)."""
    import yaml
    from dataclasses import replace

    from coordsim.engine.build import build_system
    from coordsim.engine.diagram.reader import SignalRef, load_diagram
    from coordsim.engine.simulate import simulate

    d = load_diagram(path, {"simulation.duration": duration})
    system = build_system(d)
    if subsystem:
        raw = yaml.safe_load(Path(path).read_text())["blocks"][name]
        sub = load_diagram((Path(path).parent / raw["file"]).resolve())
        ins, outs = [], []
        for port, targets in sub.exposed_inputs.items():
            inner = (f"{name}/{targets[0].block}", targets[0].port)
            ins.append((Port(port, system.blocks[inner[0]].port(inner[1]).size), system.source[inner]))
        for port, ref in sub.exposed_outputs.items():
            inner = (f"{name}/{ref.block}", ref.port)
            outs.append((Port(port, system.out_size(*inner)), inner))
        ts = min(system.blocks[n].sample_time for n in system.blocks if n.startswith(name + "/")
                 and system.blocks[n].sample_time)
    else:
        b = system.blocks[name]
        ins = [(p, system.source[(name, p.name)]) for p in b.input_ports()]
        outs = [(p, (name, p.name)) for p in b.output_ports()]
        ts = b.sample_time
    signals = list(dict.fromkeys([src for _, src in ins] + [o for _, o in outs]))
    res = simulate(replace(d, log=tuple(SignalRef(b, p) for b, p in signals)), jit="off")
    every = int(round(ts / res.info["base_tick_s"]))
    U = np.hstack([res[f"{b}.{p}"] for _, (b, p) in ins])[::every]
    Y = np.hstack([res[f"{b}.{p}"] for _, (b, p) in outs])[::every]
    return [p for p, _ in ins], [p for p, _ in outs], U, Y, ts


def check_isolated_against_engine(fmpy_only_path, tmp_path, fmu, ins, outs, U, Y, ts, plain=True):
    out_names = scalar_names(outs)
    job = {"fmu": str(fmu), "t0": 0.0, "steps": [ts] * (len(U) - 1), "u": U.tolist(),
           "inputs": scalar_names(ins), "outputs": out_names, "ny": len(out_names),
           "plain_stop": 2 * ts if plain else None, "plain_interval": ts, "plain_outputs": out_names[:1]}
    res = run_isolated(fmpy_only_path, tmp_path, job)
    assert res["isolated"] == {"casadi": True, "coordsim": True}
    assert res["validate"] == []
    np.testing.assert_allclose(np.array(res["y"]), Y, rtol=1e-12, atol=1e-12)


def test_kbc_of_ch3_linear_kbc_matches_engine(fmpy_only_path, tmp_path):
    path = _diagram("ch3_linear_kbc.yaml")
    fmu = export_block(path, "kbc_ratio", tmp_path / "kbc_ratio.fmu")
    ins, outs, U, Y, ts = engine_io(path, "kbc_ratio", 999.0)
    assert np.abs(Y[:, [p.name for p in outs].index("c")]).max() > 0.1  # the KBC corrects
    check_isolated_against_engine(fmpy_only_path, tmp_path, fmu, ins, outs, U, Y, ts)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_kbc_subsystem_of_ch3_robot_kbc_matches_engine(fmpy_only_path, tmp_path, version):
    """--subsystem: the two-joint KBC sub-diagram (predictors, KBC, mux/demux) as one FMU."""
    from coordsim.fmus.export import export_subsystem

    path = _diagram("ch3_robot_kbc.yaml")
    fmu = export_subsystem(path, "kbc_exact", tmp_path / "kbc_exact.fmu", version)
    ins, outs, U, Y, ts = engine_io(path, "kbc_exact", 1.5, subsystem=True)
    assert [p.name for p in ins] == ["q", "qd", "qd_ahead"] and [p.name for p in outs] == ["qr", "c", "status"]
    assert np.abs(Y[:, 2:4]).max() > 1e-3  # c: the KBC acts after its settling period
    if version == "3.0":
        names_in, names_out = [p.name for p in ins], [p.name for p in outs]
        job = {"fmu": str(fmu), "t0": 0.0, "steps": [ts] * (len(U) - 1), "u": U.tolist(), "inputs": names_in,
               "outputs": names_out, "ny": Y.shape[1], "plain_stop": 2 * ts, "plain_interval": ts,
               "plain_outputs": names_out[:1]}
        res = run_isolated(fmpy_only_path, tmp_path, job)
        assert res["isolated"] == {"casadi": True, "coordsim": True} and res["validate"] == []
        np.testing.assert_allclose(np.array(res["y"]), Y, rtol=1e-12, atol=1e-12)
    else:
        check_isolated_against_engine(fmpy_only_path, tmp_path, fmu, ins, outs, U, Y, ts)
    root = model_description(fmu)
    assert float(root.find("DefaultExperiment").get("stepSize")) == ts
    assert "ch3_joint_kbc_ratio.yaml" in root.get("description")


@pytest.mark.slow
def test_nnbc_of_ch7_two_robots_matches_engine(fmpy_only_path, tmp_path):
    """The NNBC (perceptron with online learning, Ch. 7.7): ~20 s of gcc -O2."""
    path = _diagram("ch7_two_robots_nnbc.yaml")
    fmu = export_block(path, "nnbc", tmp_path / "nnbc.fmu")
    ins, outs, U, Y, ts = engine_io(path, "nnbc", 2.0)
    # no run at default inputs: at zero inputs the NNBC's outputs are not finite (an fmi2Error,
    # see test_export_honest.py::test_nnbc_at_default_inputs_is_an_error_not_nan)
    check_isolated_against_engine(fmpy_only_path, tmp_path, fmu, ins, outs, U, Y, ts, plain=False)


KBC_LOOP = """
name: kbc_loop
simulation: {{duration: 1.5, jit: "off"}}
blocks:
  traj:
    type: expression
    sample_time: 0.01
    outputs:
      qd: ["1.0 - 0.5*(1 - 2*fmod(floor(2*t + 1e-9), 2))", "0.8 + 0.4*(1 - 2*fmod(floor(2*t + 1e-9), 2))"]
      qd_ahead: ["1.0 - 0.5*(1 - 2*fmod(floor(2*(t + 0.03) + 1e-9), 2))",
                 "0.8 + 0.4*(1 - 2*fmod(floor(2*(t + 0.03) + 1e-9), 2))"]
  kbc: {{type: diagram, file: {parts}/ch3_joint_kbc_ratio.yaml}}
  plant: {{type: discrete_ss, sample_time: 0.01, A: [[0.8, 0.05], [-0.05, 0.7]], B: [[0.2, 0.0], [0.0, 0.3]],
          C: [[1.0, 0.0], [0.0, 1.0]]}}
connections:
  - traj.qd -> kbc.qd
  - traj.qd_ahead -> kbc.qd_ahead
  - kbc.qr -> plant.u
  - plant.y -> kbc.q
log: [traj.qd, plant.y, kbc.qr, kbc.c, kbc.status]
"""


def test_subsystem_round_trip_in_a_loop(tmp_path):
    """The exported sub-diagram re-imported as an ``fmu`` block in place of the sub-diagram."""
    from coordsim.engine.simulate import simulate
    from coordsim.fmus.export import export_subsystem

    src = tmp_path / "loop.yaml"
    src.write_text(KBC_LOOP.format(parts=_diagram("parts")))
    export_subsystem(src, "kbc", tmp_path / "kbc.fmu")
    fmu = tmp_path / "loop_fmu.yaml"
    fmu.write_text(src.read_text().replace(f"{{type: diagram, file: {_diagram('parts')}/ch3_joint_kbc_ratio.yaml}}",
                                           "{type: fmu, path: kbc.fmu, sample_time: 0.01}"))
    native, imported = simulate(src), simulate(fmu)
    for (a, va), (b, vb) in zip(native.signals.items(), imported.signals.items()):
        assert a.replace("kbc/kbc.y_r", "kbc.qr").replace("kbc/kbc.", "kbc.") == b
        np.testing.assert_allclose(vb, va, rtol=1e-12, atol=1e-12, err_msg=b)
    assert np.abs(native.signals["kbc/kbc.c"]).max() > 0.05


def test_subsystem_block_ports_state_and_sample_time():
    from coordsim.fmus.subsystem import subsystem_block

    b = subsystem_block(_diagram("ch3_robot_kbc.yaml"), "kbc_inexact")
    assert b.sample_time == 0.01 and not b.n_cstate and not b.n_noise
    assert [(p.name, p.size) for p in b.input_ports()] == [("q", 2), ("qd", 2), ("qd_ahead", 2)]
    names = b.state_names()
    assert names[-1] == "tick" and len(names) == b.n_dstate == b.initial_dstate().size
    assert any(n.startswith("kbc_inexact/stp1.") for n in names)
    tick, meta = block_tick_function(b)
    # qr = qd + c: the reference passes straight through; q feeds the estimates only
    assert ("qd", "qr") in meta.feedthrough and ("q", "qr") in meta.feedthrough


def test_subsystem_errors(tmp_path):
    from coordsim.fmus.export import export_subsystem

    path = _diagram("ch3_robot_kbc.yaml")
    with pytest.raises(FmuError, match="simulation.solver is 'cvodes'; an FMU integrates the continuous states of "
                                       "arm_exact/arm with the engine's fixed-step RK4 only"):
        export_subsystem(path, "arm_exact", tmp_path / "x.fmu", overrides={"simulation.solver": "cvodes"})
    with pytest.raises(DiagramError, match="block 'traj' is not a sub-diagram .*kbc_exact.*use --block"):
        export_subsystem(path, "traj", tmp_path / "x.fmu")
    with pytest.raises(DiagramError, match="block 'nope' does not exist"):
        export_subsystem(path, "nope", tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


def test_cli_export_fmu_block_or_subsystem(tmp_path, capsys):
    from coordsim.cli import main

    path = _diagram("ch3_robot_kbc.yaml")
    out = tmp_path / "k.fmu"
    assert main(["export-fmu", str(path), "--subsystem", "kbc_exact", "-o", str(out)]) == 0
    assert "sub-diagram 'kbc_exact'" in capsys.readouterr().out and zipfile.is_zipfile(out)
    assert main(["export-fmu", str(path), "--subsystem", "arm_exact", "--set", "simulation.solver=cvodes",
                 "-o", str(out)]) == 1  # not exportable: invalid request
    assert "an FMU integrates the continuous states" in capsys.readouterr().err
    for argv, msg in ((["--subsystem", "nope"], "--subsystem: block 'nope' does not exist"),
                      (["--block", "trj"], "--block: no block 'trj' (did you mean 'traj'?)")):
        assert main(["export-fmu", str(path), *argv, "-o", str(out)]) == 1  # a name not in the diagram
        err = capsys.readouterr().err
        assert msg in err and str(path) in err
    with pytest.raises(SystemExit) as info:
        main(["export-fmu", str(path), "--block", "traj", "--subsystem", "kbc_exact"])
    assert info.value.code == 1  # usage errors are invalid arguments
    assert "not allowed with argument" in capsys.readouterr().err
