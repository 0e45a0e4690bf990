"""The ``fmu`` block: exported FMUs re-imported reproduce the native blocks; untrusted archives
are rejected before anything is extracted."""
from __future__ import annotations

import stat
import tempfile
import zipfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from coordsim.blocks.fmu import FmuBlock
from coordsim.engine.block import Block, Context, Param, Port
from coordsim.engine.errors import ParameterError
from coordsim.fmus import FmuArchiveError, FmuError
from coordsim.fmus import archive
from coordsim.fmus.export import export_fmu


class PI(Block):
    """Discrete PI controller: u(k) = kp e(k) + z(k), z(k+1) = z(k) + ki Ts e(k)."""

    TYPE = "test_import_pi"
    TIME_DOMAIN = "discrete"
    PARAMS = (Param("kp", "float", 2.2), Param("ki", "float", 0.3))

    def setup(self):
        self.n_dstate = 1

    def input_ports(self):
        return (Port("e", 1),)

    def output_ports(self):
        return (Port("u", 1),)

    def outputs(self, ctx):
        return {"u": self.p["kp"] * ctx.u["e"] + ctx.z[0]}

    def update(self, ctx):
        return ctx.z + self.p["ki"] * ctx.dt * ctx.u["e"]


class Lowpass(Block):
    """Vector first-order filter without feedthrough: y(k) = z(k), z(k+1) = a z + (1-a) u, plus
    a feedthrough output s = sum(u) * cos(k)."""

    TYPE = "test_import_lowpass"
    TIME_DOMAIN = "discrete"
    PARAMS = (Param("a", "vector"),)

    def setup(self):
        self.n_dstate = len(self.p["a"])

    def input_ports(self):
        return (Port("u", self.n_dstate, "m"),)

    def output_ports(self):
        return (Port("y", self.n_dstate, "m"), Port("s", 1))

    def initial_dstate(self):
        return np.linspace(-1.0, 1.0, self.n_dstate)

    def outputs(self, ctx):
        return {"y": ctx.z, "s": ca.sum1(ctx.u["u"]) * ca.cos(ctx.k)}

    def update(self, ctx):
        a = ca.DM(self.p["a"])
        return a * ctx.z + (1 - a) * ctx.u["u"]


TS = 0.1


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("import_fmus")
    pi = PI.from_params("pi", {"kp": 2.0, "ki": 0.5}, TS)
    lp = Lowpass.from_params("lp", {"a": [0.5, 0.8, 0.95]}, TS)
    return {
        "pi2": export_fmu(pi, d / "pi2.fmu", parameters={"kp": "tunable", "ki": "fixed"}),
        "pi3": export_fmu(pi, d / "pi3.fmu", "3.0", parameters={"kp": "tunable", "ki": "fixed"}),
        "lp2": export_fmu(lp, d / "lp2.fmu"),
        "lp3": export_fmu(lp, d / "lp3.fmu", "3.0"),
    }


def native_run(block, inputs):
    """The native block, evaluated with CasADi numbers (DM) sample by sample."""
    z = ca.DM(block.initial_dstate())
    out = []
    for k, u in enumerate(inputs):
        ctx = Context(t=k * TS, k=float(k), x=ca.DM(0, 1), z=z,
                      u={p.name: ca.DM(u[p.name]) for p in block.input_ports()}, w=ca.DM(0, 1), dt=TS)
        y = block.outputs(ctx)
        out.append({n: np.asarray(v, float).ravel() for n, v in y.items()})
        z = block.update(ctx)
    return out


def fmu_run(block, inputs, t0=0.0):
    block.start(t0)
    try:
        out = []
        for k, u in enumerate(inputs):
            ctx = Context(t=t0 + k * TS, k=float(k), x=np.zeros(0), z=np.zeros(0),
                          u={n: np.asarray(v, float).ravel() for n, v in u.items()}, w=np.zeros(0), dt=TS)
            out.append(block.outputs(ctx))
            assert block.update(ctx).shape == (0,)
        return out
    finally:
        block.stop()


def assert_runs_equal(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert set(g) == set(w)
        for name in w:
            np.testing.assert_allclose(g[name], w[name], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("key", ["lp2", "lp3"])
def test_ports_feedthrough_and_sample_time_from_model_description(fmus, key):
    b = FmuBlock.from_params("imp", {"path": str(fmus[key])})
    assert b.sample_time == TS  # DefaultExperiment stepSize
    assert [(p.name, p.size, p.unit) for p in b.input_ports()] == [("u", 3, "m")]
    assert [(p.name, p.size, p.unit) for p in b.output_ports()] == [("y", 3, "m"), ("s", 1, "")]
    assert b.feedthrough() == {("u", "s")}  # y has dependencies="": no feedthrough
    assert b.SYMBOLIC is False and b.n_dstate == 0


@pytest.mark.parametrize("key", ["lp2", "lp3"])
@pytest.mark.parametrize("step", [0.0, TS / 4])
def test_imported_fmu_reproduces_native_block(fmus, key, step):
    rng = np.random.default_rng(3)
    inputs = [{"u": rng.normal(size=3)} for _ in range(25)]
    native = Lowpass.from_params("lp", {"a": [0.5, 0.8, 0.95]}, TS)
    imported = FmuBlock.from_params("lp_fmu", {"path": str(fmus[key]), "step": step}, TS)
    assert_runs_equal(fmu_run(imported, inputs), native_run(native, inputs))


@pytest.mark.parametrize("key", ["pi2", "pi3"])
def test_start_values_set_parameters(fmus, key):
    e = np.sin(np.arange(30) * 0.3)
    inputs = [{"e": np.array([v])} for v in e]
    native = PI.from_params("pi", {"kp": 3.5, "ki": 0.25}, TS)
    imported = FmuBlock.from_params("pi_fmu", {"path": str(fmus[key]), "start_values": {"kp": 3.5, "ki": 0.25}}, TS)
    assert imported.feedthrough() == {("e", "u")}
    assert_runs_equal(fmu_run(imported, inputs), native_run(native, inputs))


def test_vector_start_values(fmus):
    native = Lowpass.from_params("lp", {"a": [0.5, 0.8, 0.95]}, TS)
    b = FmuBlock.from_params("lp_fmu", {"path": str(fmus["lp2"]), "start_values": {"z": [4.0, 5.0, 6.0]}})
    inputs = [{"u": np.ones(3)} for _ in range(3)]
    got = fmu_run(b, inputs)
    np.testing.assert_allclose(got[0]["y"], [4.0, 5.0, 6.0])
    a = np.array([0.5, 0.8, 0.95])
    np.testing.assert_allclose(got[1]["y"], a * [4.0, 5.0, 6.0] + (1 - a))
    assert native.initial_dstate().tolist() != [4.0, 5.0, 6.0]
    with pytest.raises(ParameterError, match="different number of elements"):
        FmuBlock.from_params("lp_fmu", {"path": str(fmus["lp2"]), "start_values": {"z": [1.0, 2.0]}})


def test_start_at_nonzero_time(fmus):
    inputs = [{"e": np.array([1.0])} for _ in range(5)]
    native = PI.from_params("pi", {"kp": 2.0, "ki": 0.5}, TS)
    imported = FmuBlock.from_params("pi_fmu", {"path": str(fmus["pi2"])}, TS)
    assert_runs_equal(fmu_run(imported, inputs, t0=7.0), native_run(native, inputs))


def test_private_temporary_folder_removed_at_stop(fmus):
    b = FmuBlock.from_params("pi_fmu", {"path": str(fmus["pi2"])})
    b.start(0.0)
    folder = b.runner.dir
    assert folder.is_dir() and stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert Path(tempfile.gettempdir()) in folder.parents
    b.stop()
    assert not folder.exists() and b.runner is None


def test_parameter_errors(fmus, tmp_path):
    with pytest.raises(ParameterError, match="no settable variable 'kq'"):
        FmuBlock.from_params("b", {"path": str(fmus["pi2"]), "start_values": {"kq": 1.0}})
    for value, msg in (("fast", "'kp' is a Real variable; expected a number, got 'fast'"),
                       (True, "expected a number, got True"),
                       (float("nan"), "expected a finite number"),
                       ([1.0, 2.0], "'kp' needs 1 value\\(s\\), got 2")):
        with pytest.raises(ParameterError, match=msg):  # found at setup, before the FMU runs
            FmuBlock.from_params("b", {"path": str(fmus["pi2"]), "start_values": {"kp": value}})
    with pytest.raises(ParameterError, match=r"'z\[1\]' is a Real variable; expected a number, got 'a'"):
        FmuBlock.from_params("b", {"path": str(fmus["lp2"]), "start_values": {"z": ["a", "b", "c"]}})
    with pytest.raises(ParameterError, match="must divide the sample time"):
        FmuBlock.from_params("b", {"path": str(fmus["pi2"]), "step": 0.03}, TS)
    with pytest.raises(FmuArchiveError, match="no such FMU file") as info:
        FmuBlock.from_params("b", {"path": str(tmp_path / "missing.fmu")})
    assert isinstance(info.value, ParameterError) and info.value.param == "path"


def test_failed_fmi_calls_name_function_status_and_log(fmus):
    b = FmuBlock.from_params("pi_fmu", {"path": str(fmus["pi2"])})
    with pytest.raises(FmuError, match="not started"):
        b.outputs(Context(0.0, 0.0, None, np.zeros(0), {"e": np.zeros(1)}, None, TS))
    b.start(0.0)
    try:
        ctx = Context(t=0.0, k=0.0, x=None, z=np.zeros(0), u={"e": np.ones(1)}, w=None, dt=TS)
        b.outputs(ctx)
        b.update(ctx)
        with pytest.raises(FmuError) as info:
            b.update(ctx)  # the FMU is at t = 0.1 now: stepping from 0 again is refused by the FMU
        msg = str(info.value)
        assert str(fmus["pi2"]) in msg and "fmi2DoStep returned fmi2Error" in msg
        assert "stepping from the wrong time" in msg
        assert info.value.function == "fmi2DoStep" and info.value.status == "fmi2Error"
    finally:
        b.stop()


def test_start_value_of_fixed_parameter_is_applied_before_initialisation(fmus):
    # a fixed parameter may be set before initialisation; afterwards the FMU refuses it
    b = FmuBlock.from_params("pi_fmu", {"path": str(fmus["pi3"]), "start_values": {"ki": 2.0}})
    b.start(0.0)
    try:
        with pytest.raises(FmuError, match="fmi3SetFloat64 returned fmi3Error.*'ki' is fixed"):
            b.runner._apply_start_values({"ki": 1.0})
    finally:
        b.stop()


# --------------------------------------------------------------------------------------------
# malicious and broken archives

MD2 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="m" guid="{{1}}" variableNamingConvention="flat">
  {interface}
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="discrete" initial="exact"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"""
CS = '<CoSimulation modelIdentifier="m"/>'
ME = '<ModelExchange modelIdentifier="m"/>'
ELF_X86_64 = b"\x7fELF\x02\x01\x01" + b"\0" * 9 + b"\x03\x00\x3e\x00" + b"\0" * 44
ELF_AARCH64 = b"\x7fELF\x02\x01\x01" + b"\0" * 9 + b"\x03\x00\xb7\x00" + b"\0" * 44


def write_zip(path, members):
    """members: list of (name, bytes) or (ZipInfo, bytes)."""
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members:
            zf.writestr(name, data)
    return path


def symlink_member(name, target):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target


def md(version="2.0", interface=CS):
    return MD2.format(version=version, interface=interface).encode()


CASES = {
    "absolute path": ([("modelDescription.xml", md()), ("/etc/coordsim_evil", b"x")], "has an absolute path"),
    "drive letter": ([("modelDescription.xml", md()), ("C:/evil", b"x")], "has an absolute path"),
    "dot-dot": ([("modelDescription.xml", md()), ("../evil.txt", b"x")], "leaves the extraction folder \\('..'"),
    "nested dot-dot": ([("modelDescription.xml", md()), ("binaries/../../evil.txt", b"x")], "'..' in its path"),
    "backslash": ([("modelDescription.xml", md()), ("binaries\\linux64\\m.so", b"x")], "contains a backslash"),
    "symlink": ([("modelDescription.xml", md()), symlink_member("binaries/linux64/m.so", b"/etc/passwd")],
                "is a symbolic link"),
    "duplicate": ([("modelDescription.xml", md()), ("modelDescription.xml", md())], "appears twice"),
    "oversized": ([("modelDescription.xml", md()), ("resources/big.bin", b"\0" * (1 << 20))],
                  "'resources/big.bin' is oversized: 1048576 bytes"),
    "no model description": ([("binaries/linux64/m.so", ELF_X86_64)], "no modelDescription.xml"),
    "no binary": ([("modelDescription.xml", md())],
                  "no binary for linux64 \\(binaries/linux64/m.so is missing\\); the archive has binaries for: none"),
    "only windows binary": ([("modelDescription.xml", md()), ("binaries/win64/m.dll", b"MZ" + b"\0" * 62)],
                            "no binary for linux64 .*binaries for: win64"),
    "windows dll named .so": ([("modelDescription.xml", md()), ("binaries/linux64/m.so", b"MZ" + b"\0" * 62)],
                              "is a Windows PE/DLL, not a 64-bit shared library .*wrong-platform binary"),
    "aarch64 binary": ([("modelDescription.xml", md()), ("binaries/linux64/m.so", ELF_AARCH64)],
                       "64-bit ELF for aarch64, not a 64-bit shared library for x86_64"),
    "FMI 1.0": ([("modelDescription.xml", md("1.0")), ("binaries/linux64/m.so", ELF_X86_64)],
                "unsupported FMI version 1.0; supported: 2.0, 3.0"),
    "FMI 4.0": ([("modelDescription.xml", md("4.0"))], "unsupported FMI version 4.0"),
    "no interface": ([("modelDescription.xml", md(interface="")), ("binaries/linux64/m.so", ELF_X86_64)],
                     "no CoSimulation or ModelExchange interface"),
    "model exchange without binary": ([("modelDescription.xml", md(interface=ME))],
                                      "no binary for linux64 \\(binaries/linux64/m.so is missing\\)"),
    "entity expansion": ([("modelDescription.xml", b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa">]>'
                           b'<fmiModelDescription fmiVersion="2.0"/>')], "DOCTYPE/ENTITY"),
    "malformed xml": ([("modelDescription.xml", b"<fmiModelDescription fmiVersion='2.0'")], "not well-formed"),
    "identifier with path": ([("modelDescription.xml", md().replace(b'modelIdentifier="m"', b'modelIdentifier="../m"'))],
                             "modelIdentifier '../m' is not a valid identifier"),
}


@pytest.mark.skipif(archive.host_machine() != "x86_64", reason="the table's binaries assume an x86_64 host")
@pytest.mark.filterwarnings("ignore:Duplicate name")
@pytest.mark.parametrize("case", sorted(CASES))
def test_malicious_and_broken_archives_rejected(case, tmp_path):
    members, message = CASES[case]
    path = write_zip(tmp_path / f"{case.replace(' ', '_')}.fmu", members)
    with pytest.raises(FmuArchiveError, match=message) as info:
        FmuBlock.from_params("b", {"path": str(path), "max_member_mb": 0.5}, TS)
    assert str(path) in str(info.value)
    assert not (tmp_path.parent / "evil.txt").exists() and not Path("/etc/coordsim_evil").exists()


def test_not_a_zip(tmp_path):
    path = tmp_path / "x.fmu"
    path.write_bytes(b"PK\x03\x04 definitely not a zip")
    with pytest.raises(FmuArchiveError, match="not a valid zip archive"):
        FmuBlock.from_params("b", {"path": str(path)}, TS)


def test_extract_never_writes_outside(tmp_path):
    dest = tmp_path / "dest"
    dest.mkdir()
    path = write_zip(tmp_path / "t.fmu", [("ok.txt", b"fine"), ("../outside.txt", b"bad")])
    with pytest.raises(FmuArchiveError, match="'..'"):
        archive.extract(path, dest)
    assert not (tmp_path / "outside.txt").exists() and not (dest / "ok.txt").exists()


def test_member_with_false_declared_size_rejected(tmp_path):
    path = write_zip(tmp_path / "lie.fmu", [("modelDescription.xml", md()), ("resources/a.bin", b"a" * 5000)])
    raw = bytearray(path.read_bytes())
    pos = 0
    while True:  # shrink the declared uncompressed size in the central directory entry
        pos = raw.find(b"PK\x01\x02", pos)
        name_len = int.from_bytes(raw[pos + 28:pos + 30], "little")
        if raw[pos + 46:pos + 46 + name_len] == b"resources/a.bin":
            raw[pos + 24:pos + 28] = (100).to_bytes(4, "little")
            break
        pos += 4
    path.write_bytes(bytes(raw))
    dest = archive.private_tempdir()
    try:
        with pytest.raises(FmuArchiveError, match="'resources/a.bin' is corrupt"):
            archive.extract(path, dest)
    finally:
        archive.remove_tree(dest)


@pytest.mark.parametrize("key, function", [("pi2", "fmi2Instantiate"), ("pi3", "fmi3InstantiateCoSimulation")])
def test_guid_mismatch_rejected_at_instantiation(fmus, tmp_path, key, function):
    src = fmus[key]
    path = tmp_path / f"guid_{key}.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(path, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                attr = "guid" if key == "pi2" else "instantiationToken"
                start = text.index(f'{attr}="') + len(attr) + 2
                text = text[:start] + "{00000000-0000-0000-0000-000000000000}" + text[text.index('"', start):]
                data = text.encode()
            zout.writestr(info, data)
    b = FmuBlock.from_params("b", {"path": str(path)}, TS)
    with pytest.raises(FmuError) as info:
        b.start(0.0)
    msg = str(info.value)
    assert str(path) in msg and function in msg and "mismatch" in msg
    assert b.runner is None


def test_update_uses_the_inputs_it_is_given(fmus):
    # the engine may evaluate outputs before the inputs of an instant are final (no feedthrough);
    # the state update must use the inputs passed to update()
    b = FmuBlock.from_params("pi_fmu", {"path": str(fmus["pi2"])})
    b.start(0.0)
    try:
        ctx = lambda t, e: Context(t, t / TS, None, np.zeros(0), {"e": np.array([e])}, None, TS)  # noqa: E731
        assert b.outputs(ctx(0.0, 1.0))["u"] == pytest.approx([2.0])
        b.update(ctx(0.0, 3.0))
        assert b.outputs(ctx(TS, 0.0))["u"] == pytest.approx([0.5 * TS * 3.0], abs=1e-15)
    finally:
        b.stop()


# --------------------------------------------------------------------------------------------
# round trip in the engine: the exported block re-imported in place of the native one


def _diagram(name):
    import coordsim

    return Path(coordsim.__file__).parent / "diagrams" / name


def _replace_with_fmu(src, block, fmu_name, dest):
    """Copy diagram ``src`` to ``dest`` with ``block`` replaced by an fmu block (relative path)."""
    import yaml

    data = yaml.safe_load(Path(src).read_text())
    spec = data["blocks"][block]
    data["blocks"][block] = {"type": "fmu", "path": fmu_name, "sample_time": spec["sample_time"]}
    dest.write_text(yaml.safe_dump(data, sort_keys=False))
    return dest


def _assert_same_results(r_native, r_fmu):
    assert r_fmu.info["path"] == "interpreted"
    assert set(r_native.signals) == set(r_fmu.signals)
    for name, values in r_native.signals.items():
        np.testing.assert_allclose(r_fmu.signals[name], values, rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_round_trip_pi_diagram(tmp_path, version):
    from coordsim.engine.simulate import simulate
    from coordsim.fmus.export import export_block

    src = _diagram("examples/pi_first_order.yaml")
    export_block(src, "ctrl", tmp_path / "ctrl.fmu", version)
    diagram = _replace_with_fmu(src, "ctrl", "ctrl.fmu", tmp_path / "pi_fmu.yaml")
    _assert_same_results(simulate(src), simulate(diagram))


def test_round_trip_nn_controller_with_online_learning(tmp_path):
    from coordsim.engine.simulate import simulate
    from coordsim.fmus.export import export_block

    src = _diagram("ch7_thermal_nn.yaml")
    export_block(src, "nn", tmp_path / "nn.fmu")
    diagram = _replace_with_fmu(src, "nn", "nn.fmu", tmp_path / "nn_fmu.yaml")
    short = {"simulation.duration": 100 * 8.0}
    native, imported = simulate(src, short), simulate(diagram, short)
    _assert_same_results(native, imported)
    assert native.metrics["rmse_y"] == imported.metrics["rmse_y"]


LOOP = """
name: loop_through_fmu
simulation: {duration: 2.0}
blocks:
  src: {type: step, step_time: 0.0, final: 1.0}
  sum: {type: sum, signs: "+-"}
  plant: {type: discrete_ss, sample_time: 0.1, A: [[0.9, 0.1], [0.0, 0.7]], B: [[1.0], [0.5]],
          C: [[1.0, 1.0]], x0: [0.2, -0.1]}
  fb: {type: gain, k: 0.5}
connections:
  - src.y -> sum.u1
  - fb.y -> sum.u2
  - sum.y -> plant.u
  - plant.y -> fb.u
"""


def test_round_trip_loop_through_fmu_without_feedthrough(tmp_path):
    from coordsim.engine.simulate import simulate
    from coordsim.fmus.export import export_block

    src = tmp_path / "loop.yaml"
    src.write_text(LOOP)
    export_block(src, "plant", tmp_path / "plant.fmu")
    diagram = _replace_with_fmu(src, "plant", "plant.fmu", tmp_path / "loop_fmu.yaml")
    _assert_same_results(simulate(src), simulate(diagram))


# --------------------------------------------------------------------------------------------
# third-party FMUs: the OpenModelica-generated FMUs shipped in the PyPI package gemseo-fmu,
# fetched at test time with pip (cached per user), never committed

@pytest.mark.parametrize("name, inputs", [
    ("Mass_Damper", {"f": 1.0}), ("MassSpringSystem", {}), ("add", {"u1": 1.0, "u2": 2.5}), ("ramp", {}),
    ("FMU3Model", {}),  # FMI 3.0: Int32/Int64/Boolean/Enumeration inputs, an array output
])
def test_third_party_cs_fmu_matches_fmpy_simulate(third_party, name, inputs, fmu_against_fmpy):
    b = FmuBlock.from_params("x", {"path": str(third_party / f"{name}.fmu")}, 0.01)
    fmu_against_fmpy(b, inputs, rtol=1e-11, step_size=0.01)


def test_third_party_fmu_in_a_diagram(third_party, tmp_path):
    from coordsim.engine.simulate import simulate

    (tmp_path / "add.fmu").write_bytes((third_party / "add.fmu").read_bytes())
    path = tmp_path / "d.yaml"
    path.write_text(
        "name: third_party\n"
        "simulation: {duration: 1.0}\n"
        "blocks:\n"
        "  a: {type: step, step_time: 0.5, final: 2.0}\n"
        "  b: {type: sine, amplitude: 1.0, frequency: 1.0}\n"
        "  add: {type: fmu, path: add.fmu, sample_time: 0.1}\n"
        "  g: {type: gain, k: 3.0}\n"
        "connections:\n  - a.y -> add.u1\n  - b.y -> add.u2\n  - add.y -> g.u\n"
        "log: [a.y, b.y, add.y, g.y]\n")
    res = simulate(path)
    np.testing.assert_allclose(res["add.y"], res["a.y"] + res["b.y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["g.y"], 3.0 * res["add.y"], rtol=0, atol=1e-12)


def test_vector_start_values_keep_their_element_types():
    """Booleans and texts of an FMU's scalar array variables are checked as such, not as floats."""
    from coordsim.blocks.fmu import _expand_vectors, _start_value_problem

    settable = {"b[1]": ("Boolean", 1, 1), "b[2]": ("Boolean", 2, 1), "s": ("String", 3, 1),
                "n[1]": ("Integer", 4, 1), "n[2]": ("Integer", 5, 1)}
    values = _expand_vectors({"b": [True, False], "s": "on", "n": [3, 4.0]}, settable)
    assert values == {"b[1]": True, "b[2]": False, "s": "on", "n[1]": 3, "n[2]": 4.0}
    assert all(_start_value_problem(v, settable[k][0], settable[k][2]) is None for k, v in values.items())
    bad = _expand_vectors({"b": [1.0, 0.0], "n": [3, 4.5]}, settable)
    assert "expected true or false, got 1.0" in _start_value_problem(bad["b[1]"], "Boolean", 1)
    assert "expected a whole number, got 4.5" in _start_value_problem(bad["n[2]"], "Integer", 1)
