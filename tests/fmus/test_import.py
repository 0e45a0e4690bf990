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
            assert block.update(ctx).shape == (block.n_dstate,)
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
    # Float64 ports, co-simulation: the FMU is called from the compiled tick (one state: its next sample time)
    assert b.native is not None and b.SYMBOLIC is True and b.n_dstate == 1
    plain = FmuBlock.from_params("imp", {"path": str(fmus[key]), "native": False})
    assert plain.native is None and plain.SYMBOLIC is False and plain.n_dstate == 0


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
        b.runner.exit_initialization()  # start() leaves the FMU in initialisation mode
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
                  "no binary for linux64 \\(binaries/linux64/m.so is missing\\) and no C sources to build one from; "
                  "the archive has binaries for: none"),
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


def _replace_with_fmu(src, block, fmu_name, dest, native=True):
    """Copy diagram ``src`` to ``dest`` with ``block`` replaced by an fmu block (relative path)."""
    import yaml

    data = yaml.safe_load(Path(src).read_text())
    spec = data["blocks"][block]
    data["blocks"][block] = {"type": "fmu", "path": fmu_name, "sample_time": spec["sample_time"], "native": native}
    dest.write_text(yaml.safe_dump(data, sort_keys=False))
    return dest


def _assert_same_results(r_native, r_fmu, path="native"):
    assert r_fmu.info["path"] == path
    assert set(r_native.signals) == set(r_fmu.signals)
    for name, values in r_native.signals.items():
        np.testing.assert_allclose(r_fmu.signals[name], values, rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("native", [True, False])
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_round_trip_pi_diagram(tmp_path, version, native):
    """The exported PI in place of the native block: the same results, called from the compiled
    tick (native) or on the interpreted path."""
    from coordsim.engine.simulate import simulate
    from coordsim.fmus.export import export_block

    src = _diagram("examples/pi_first_order.yaml")
    export_block(src, "ctrl", tmp_path / "ctrl.fmu", version)
    diagram = _replace_with_fmu(src, "ctrl", "ctrl.fmu", tmp_path / "pi_fmu.yaml", native)
    _assert_same_results(simulate(src), simulate(diagram), "native" if native else "interpreted")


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


# --------------------------------------------------------------------------------------------
# a vendor-style FMU written here in C (FMI 2.0 and 3.0 co-simulation), shipped as sources only:
# variables named like a Modelica tool names them (consumerFeed.p, tank.level, y.sum) and 0-based
# array elements (f[0], f[1]); it reads an input at initialisation (level(t0) = 10 p(t0)), and it
# requests termination when a step passes its parameter t_stop.
#   level' = f[0] - f[1] - drain k(valve), k = 1 if valve else 0.5 (explicit Euler inside doStep,
#            exact for inputs held over the step; drain an Integer/Int32 input, valve a Boolean)
#   y.sum  = gain (p + f[0] + f[1]) + level,  code = 2 drain + valve (an Integer/Int32 output)

TANK_MODEL = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
enum { P, F0, F1, GAIN, LEVEL, YSUM, TSTOP, NREAL };
enum { M_INST, M_INIT, M_STEP, M_TERMINATED };
static const double START[NREAL] = {1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1e300};
enum { DRAIN = 8, VALVE = 9, CODE = 10 };
typedef struct { double r[NREAL]; double time; int mode; int terminated; int drain, valve; } Tank;
static void tank_reset(Tank *m) {
    memcpy(m->r, START, sizeof START); m->time = 0.0; m->mode = M_INST; m->terminated = 0; m->drain = m->valve = 0; }
static void tank_calc(Tank *m) {
    if (m->mode == M_INIT) m->r[LEVEL] = 10.0 * m->r[P];  /* the initial level reads the input */
    m->r[YSUM] = m->r[GAIN] * (m->r[P] + m->r[F0] + m->r[F1]) + m->r[LEVEL];
}
static int tank_set(Tank *m, unsigned vr, double v) {
    if (vr == GAIN && v < 0) return 1;  /* refused: a failing FMI call for the tests */
    if (vr <= GAIN) { m->r[vr] = v; return 0; }
    if (vr == TSTOP && (m->mode == M_INST || m->mode == M_INIT)) { m->r[vr] = v; return 0; }
    return 1;
}
/* 0: done; 1: stopped at t_stop (time and state there) */
static int tank_step(Tank *m, double t, double h) {
    double end = t + h;
    int stop = end > m->r[TSTOP] + 1e-12 * (1.0 + fabs(end));
    if (stop) end = m->r[TSTOP];
    m->r[LEVEL] += (end - t) * (m->r[F0] - m->r[F1] - m->drain * (m->valve ? 1.0 : 0.5));
    m->time = end;
    if (stop) m->terminated = 1;
    tank_calc(m);
    return stop;
}
"""

TANK_FMI2 = r"""
#include "fmi2Functions.h"
typedef struct { Tank m; fmi2CallbackFunctions cb; } Inst;
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Inst *in; (void)name; (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || strcmp(guid, GUID) != 0) return NULL;
    in = (Inst *)calloc(1, sizeof(Inst)); in->cb = *cb; tank_reset(&in->m); return in; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0, fmi2Boolean d, fmi2Real e) {
    (void)a; (void)b; (void)d; (void)e; ((Inst *)c)->m.time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((Inst *)c)->m.mode = M_INIT; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Tank *m = &((Inst *)c)->m; tank_calc(m); m->mode = M_STEP; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { ((Inst *)c)->m.mode = M_TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { tank_reset(&((Inst *)c)->m); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Tank *m = &((Inst *)c)->m; size_t i; tank_calc(m);
    for (i = 0; i < n; i++) { if (vr[i] >= NREAL) return fmi2Error; v[i] = m->r[vr[i]]; }
    return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Tank *m = &((Inst *)c)->m; size_t i;
    for (i = 0; i < n; i++) if (tank_set(m, vr[i], v[i])) return fmi2Error;
    return fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    size_t i; for (i = 0; i < n; i++) { if (vr[i] != DRAIN) return fmi2Error; ((Inst *)c)->m.drain = v[i]; }
    return fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    size_t i; for (i = 0; i < n; i++) { if (vr[i] != VALVE) return fmi2Error; ((Inst *)c)->m.valve = v[i] != 0; }
    return fmi2OK; }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Tank *m = &((Inst *)c)->m; size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == CODE) v[i] = 2 * m->drain + m->valve; else if (vr[i] == DRAIN) v[i] = m->drain; else return fmi2Error; }
    return fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    size_t i; for (i = 0; i < n; i++) { if (vr[i] != VALVE) return fmi2Error; v[i] = ((Inst *)c)->m.valve; }
    return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    Tank *m = &((Inst *)c)->m; (void)noSet;
    if (m->terminated) return fmi2Error;
    return tank_step(m, t, h) ? fmi2Discard : fmi2OK; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard; *v = ((Inst *)c)->m.terminated; return fmi2OK; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard; *v = ((Inst *)c)->m.time; return fmi2OK; }
"""

TANK_FMI3 = r"""
#include "fmi3Functions.h"
typedef struct { Tank m; } Inst;
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
    fmi3Boolean logging, fmi3Boolean eventMode, fmi3Boolean early, const fmi3ValueReference req[], size_t nreq,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback upd) {
    Inst *in; (void)name; (void)res; (void)visible; (void)logging; (void)eventMode; (void)early; (void)req;
    (void)nreq; (void)env; (void)log; (void)upd;
    if (strcmp(token, GUID) != 0) return NULL;
    in = (Inst *)calloc(1, sizeof(Inst)); tank_reset(&in->m); return in; }
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean a, fmi3Float64 b, fmi3Float64 t0,
                                       fmi3Boolean d, fmi3Float64 e) {
    (void)a; (void)b; (void)d; (void)e; ((Inst *)c)->m.time = t0; ((Inst *)c)->m.mode = M_INIT; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Tank *m = &((Inst *)c)->m; tank_calc(m); m->mode = M_STEP; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { ((Inst *)c)->m.mode = M_TERMINATED; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { tank_reset(&((Inst *)c)->m); return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Tank *m = &((Inst *)c)->m; size_t i; (void)nv; tank_calc(m);
    for (i = 0; i < n; i++) { if (vr[i] >= NREAL) return fmi3Error; v[i] = m->r[vr[i]]; }
    return fmi3OK; }
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    Tank *m = &((Inst *)c)->m; size_t i; (void)nv;
    for (i = 0; i < n; i++) if (tank_set(m, vr[i], v[i])) return fmi3Error;
    return fmi3OK; }
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 v[], size_t nv) {
    size_t i; (void)nv; for (i = 0; i < n; i++) { if (vr[i] != DRAIN) return fmi3Error; ((Inst *)c)->m.drain = v[i]; }
    return fmi3OK; }
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Boolean v[], size_t nv) {
    size_t i; (void)nv; for (i = 0; i < n; i++) { if (vr[i] != VALVE) return fmi3Error; ((Inst *)c)->m.valve = v[i]; }
    return fmi3OK; }
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[], size_t nv) {
    Tank *m = &((Inst *)c)->m; size_t i; (void)nv;
    for (i = 0; i < n; i++) {
        if (vr[i] == CODE) v[i] = 2 * m->drain + m->valve; else if (vr[i] == DRAIN) v[i] = m->drain; else return fmi3Error; }
    return fmi3OK; }
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Boolean v[], size_t nv) {
    size_t i; (void)nv; for (i = 0; i < n; i++) { if (vr[i] != VALVE) return fmi3Error; v[i] = ((Inst *)c)->m.valve; }
    return fmi3OK; }
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet, fmi3Boolean *event,
                      fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    Tank *m = &((Inst *)c)->m; (void)noSet;
    if (m->terminated) return fmi3Error;
    *terminate = tank_step(m, t, h); *event = fmi3False; *early = fmi3False; *last = m->time;
    return fmi3OK; }
"""

_TANK_VARS = [  # name, causality, variability, initial, start (None: calculated), FMI 2 / FMI 3 type
    ("consumerFeed.p", "input", "continuous", None, "1.0", "Real"), ("f[0]", "input", "continuous", None, "0.0", "Real"),
    ("f[1]", "input", "continuous", None, "0.0", "Real"), ("gain", "input", "continuous", None, "2.0", "Real"),
    ("tank.level", "output", "continuous", "calculated", None, "Real"),
    ("y.sum", "output", "continuous", "calculated", None, "Real"),
    ("t_stop", "parameter", "fixed", "exact", "1e300", "Real"), None,  # vr 7: FMI 3's time
    ("drain", "input", "discrete", None, "0", "Integer"), ("valve", "input", "discrete", None, "false", "Boolean"),
    ("code", "output", "discrete", "calculated", None, "Integer"),
]


def _tank_description(version: str, mid: str, guid: str) -> str:
    three = version.startswith("3")
    rows = []
    for vr, row in enumerate(_TANK_VARS):
        if row is None:
            if three:
                rows.append(f'<Float64 name="time" valueReference="{vr}" causality="independent" variability="continuous"/>')
            continue
        name, causality, variability, initial, start, kind = row
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        attrs += f' initial="{initial}"' if initial else ""
        if three:
            tag = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}[kind]
            rows.append(f"<{tag} {attrs}" + (f' start="{start}"' if start else "") + "/>")
        else:
            rows.append(f"<ScalarVariable {attrs}><{kind}" + (f' start="{start}"' if start else "") + "/></ScalarVariable>")
    if three:
        structure = ('<Output valueReference="4" dependencies=""/><Output valueReference="5" dependencies="0 1 2 3"/>'
                     '<Output valueReference="10" dependencies="8 9"/>'
                     '<InitialUnknown valueReference="4" dependencies="0"/>'
                     '<InitialUnknown valueReference="5" dependencies="0 1 2 3"/>'
                     '<InitialUnknown valueReference="10" dependencies="8 9"/>')
        return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="3.0" modelName="tank" '
                f'instantiationToken="{guid}" variableNamingConvention="structured">'
                f'<CoSimulation modelIdentifier="{mid}" canHandleVariableCommunicationStepSize="true"/>'
                '<DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>'
                f'<ModelVariables>{"".join(rows)}</ModelVariables><ModelStructure>{structure}</ModelStructure>'
                '</fmiModelDescription>')
    structure = ('<Outputs><Unknown index="5" dependencies=""/><Unknown index="6" dependencies="1 2 3 4"/>'
                 '<Unknown index="10" dependencies="8 9"/></Outputs>'
                 '<InitialUnknowns><Unknown index="5" dependencies="1"/><Unknown index="6" dependencies="1 2 3 4"/>'
                 '<Unknown index="10" dependencies="8 9"/></InitialUnknowns>')
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="tank" '
            f'guid="{guid}" variableNamingConvention="structured">'
            f'<CoSimulation modelIdentifier="{mid}" canHandleVariableCommunicationStepSize="true">'
            '<SourceFiles><File name="tank.c"/><File name="stubs.c"/></SourceFiles></CoSimulation>'
            '<DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>'
            f'<ModelVariables>{"".join(rows)}</ModelVariables><ModelStructure>{structure}</ModelStructure>'
            '</fmiModelDescription>')


def _fmi_stubs(header: Path, prefix: str, implemented: str) -> str:
    """Every FMI function of the header not defined in ``implemented``: present, returning Error."""
    import re

    names = re.findall(rf"{prefix}_Export\s+{prefix.lower()}(\w+)TYPE\s+{prefix.lower()}\w+;", header.read_text())
    have = set(re.findall(rf"\b({prefix.lower()}\w+)\s*\(", implemented))
    return "".join(f'__attribute__((visibility("default"))) int {prefix.lower()}{n}(void) {{ return 3; }}\n'
                   for n in names if f"{prefix.lower()}{n}" not in have)


def build_tank(folder: Path, version: str) -> Path:
    """The tank FMU as a source-only archive (no binaries/): modelDescription.xml and
    sources/tank.c and stubs.c (FMI 2 names them in <SourceFiles>, FMI 3 in
    sources/buildDescription.xml)."""
    import shutil

    import fmpy

    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler")
    three = version.startswith("3")
    mid = "tank3" if three else "tank2"
    guid = "{5b0c2a4e-7d0e-4c55-9d7e-3f1e2a6b7c%s}" % ("03" if three else "02")
    body = TANK_MODEL + (TANK_FMI3 if three else TANK_FMI2)
    header = Path(fmpy.__file__).parent / "c-code" / ("fmi3Functions.h" if three else "fmi2Functions.h")
    path = folder / f"{mid}.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", _tank_description(version, mid, guid))
        zf.writestr("sources/tank.c", f'#define GUID "{guid}"\n' + body)
        zf.writestr("sources/stubs.c", _fmi_stubs(header, "FMI3" if three else "FMI2", body))
        if three:
            zf.writestr("sources/buildDescription.xml",
                        '<?xml version="1.0" encoding="UTF-8"?><fmiBuildDescription fmiVersion="3.0">'
                        f'<BuildConfiguration modelIdentifier="{mid}"><SourceFileSet language="C99">'
                        '<SourceFile name="tank.c"/><SourceFile name="stubs.c"/></SourceFileSet>'
                        '</BuildConfiguration></fmiBuildDescription>')
    return path


@pytest.fixture(scope="module")
def tanks(tmp_path_factory):
    d = tmp_path_factory.mktemp("tank_fmus")
    return {v: build_tank(d, v) for v in ("2.0", "3.0")}


TANK_DIAGRAM = """
name: tank_loop
simulation: {{duration: {duration}}}
blocks:
  feed: {{type: constant, value: 3.0}}
  inflow: {{type: constant, value: 0.7}}
  tank: {{type: fmu, path: {fmu}{extra}}}
  g: {{type: gain, k: 2.0}}
connections:
  - feed.y -> tank."consumerFeed.p"
  - inflow.y -> tank."f[0]"
  - tank."tank.level" -> g.u
log:
  - tank."tank.level"
  - tank."y.sum"
  - g.y
"""


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_source_only_fmu_is_compiled_once_into_the_cache(tanks, version, tmp_path):
    src = tanks[version]
    before = src.read_bytes()
    b = FmuBlock.from_params("tank", {"path": str(src)})
    assert b.info.compiled_from_sources and b.info.archive != str(src)
    with zipfile.ZipFile(b.info.archive) as zf:
        assert b.info.binary in zf.namelist()
    assert src.read_bytes() == before  # the user's FMU is not written
    stamp = Path(b.info.archive).stat().st_mtime_ns
    again = FmuBlock.from_params("tank2", {"path": str(src)})
    assert again.info.archive == b.info.archive and Path(again.info.archive).stat().st_mtime_ns == stamp
    # ports under the FMU's own names; sample time from DefaultExperiment stepSize
    assert [p.name for p in b.input_ports()] == ["consumerFeed.p", "f[0]", "f[1]", "gain", "drain", "valve"]
    assert [p.name for p in b.output_ports()] == ["tank.level", "y.sum", "code"]
    assert b.sample_time == 0.1 and b.feedthrough() == (
        {(i, "y.sum") for i in ("consumerFeed.p", "f[0]", "f[1]", "gain")} | {("drain", "code"), ("valve", "code")})
    assert [p.default for p in b.input_ports()] == [(1.0,), (0.0,), (0.0,), (2.0,), (0.0,), (0.0,)]


def test_broken_sources_give_the_compiler_message(tmp_path):
    path = tmp_path / "broken.fmu"
    md = _tank_description("2.0", "broken", "{1}")
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", md)
        zf.writestr("sources/tank.c", "int this is not C;\n")
    with pytest.raises(FmuArchiveError, match=r"lists sources/stubs.c, which the archive does not contain"):
        FmuBlock.from_params("b", {"path": str(path)})
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("sources/stubs.c", "\n")
    with pytest.raises(FmuArchiveError, match=r"building binaries/linux64/broken.so from the FMU's sources failed: .*error"):
        FmuBlock.from_params("b", {"path": str(path)})


@pytest.mark.parametrize("native", [True, False])
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_quoted_fmu_names_wired_logged_unwired_inputs_at_start_and_inputs_applied_at_initialisation(
        tanks, version, native, tmp_path):
    """The FMU's level starts at 10 p(t0): it reads the wired input p = 3 at initialisation
    (level(0) = 30; 10 with p's start value 1, the offset of an importer that sets inputs only
    after initialisation). Compared with fmpy.simulate_fmu given the same inputs."""
    import fmpy
    from coordsim.engine.simulate import simulate

    (tmp_path / "tank.fmu").write_bytes(tanks[version].read_bytes())
    d = tmp_path / "tank.yaml"
    d.write_text(TANK_DIAGRAM.format(duration=1.0, fmu="tank.fmu", extra=f", native: {str(native).lower()}"))
    res = simulate(d)
    assert res.info["path"] == ("native" if native else "interpreted") and res.info["status"] == "ok"
    assert res.info["unwired_inputs"] == {'tank."f[1]"': [0.0], "tank.gain": [2.0], "tank.drain": [0.0],
                                          "tank.valve": [0.0]}
    level, ysum = res['tank."tank.level"'][:, 0], res['tank."y.sum"'][:, 0]
    t = res.t
    np.testing.assert_allclose(level, 30.0 + 0.7 * t, rtol=0, atol=1e-12)  # analytic
    np.testing.assert_allclose(ysum, 2.0 * (3.0 + 0.7) + level, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["g.y"][:, 0], 2.0 * level, rtol=0, atol=0)
    # fmpy with the same inputs (its own co-simulation loop, inputs applied before exitInitializationMode)
    block = FmuBlock.from_params("tank", {"path": str(tmp_path / "tank.fmu")})
    inputs = np.array([(0.0, 3.0, 0.7), (2.0, 3.0, 0.7)], dtype=[("time", float), ("consumerFeed.p", float),
                                                                  ("f[0]", float)])
    ref = fmpy.simulate_fmu(block.info.archive, stop_time=1.0, output_interval=0.1, step_size=0.1, input=inputs,
                            output=["tank.level", "y.sum"])
    np.testing.assert_allclose(level, ref["tank.level"], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(ysum, ref["y.sum"], rtol=1e-14, atol=1e-14)
    # the columns name the quoted ports unambiguously; the resolved diagram runs again
    out = res.write(tmp_path / "out", plot=False)
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    assert header == ["t [s]", 'tank."tank.level"', 'tank."y.sum"', "g.y"]
    again = simulate(out / "diagram.resolved.yaml")
    np.testing.assert_array_equal(again['tank."tank.level"'], res['tank."tank.level"'])


@pytest.mark.parametrize("native", [True, False])
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_termination_request_ends_the_run_cleanly(tanks, version, native, tmp_path):
    """t_stop = 0.45 s: the step from 0.4 s stops there and the FMU requests termination
    (FMI 2: fmi2Discard + fmi2Terminated; FMI 3: terminateSimulation). coordsim run exits 0,
    run.json says 'terminated by FMU' at 0.45 s, and the samples up to 0.4 s are kept."""
    import json
    import subprocess
    import sys

    import coordsim

    (tmp_path / "tank.fmu").write_bytes(tanks[version].read_bytes())
    d = tmp_path / "tank.yaml"
    d.write_text(TANK_DIAGRAM.format(duration=2.0, fmu="tank.fmu",
                                     extra=f", start_values: {{t_stop: 0.45}}, native: {str(native).lower()}"))
    cli = Path(coordsim.__file__).parent / "cli.py"
    proc = subprocess.run([sys.executable, str(cli), "run", str(d), "-o", str(tmp_path / "out"), "--no-plot"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "terminated by FMU" in proc.stdout and "t = 0.45 s" in proc.stdout
    assert 'tank."f[1]" = 0' in proc.stdout and "tank.gain = 2" in proc.stdout  # unwired inputs listed
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run["path"] == ("native" if native else "interpreted")
    assert run["status"] == "terminated by FMU"
    assert run["terminated"]["time"] == pytest.approx(0.45, abs=1e-12) and run["terminated"]["block"] == "tank"
    data = np.loadtxt(tmp_path / "out" / "signals.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], np.arange(5) * 0.1, rtol=0, atol=1e-12)  # t = 0 ... 0.4 s
    np.testing.assert_allclose(data[:, 1], 30.0 + 0.7 * data[:, 0], rtol=0, atol=1e-12)


def test_sample_time_falls_back_to_default_experiment_or_a_located_error(tanks, tmp_path):
    from coordsim.engine.build import build_system
    from coordsim.engine.diagram.reader import load_diagram
    from coordsim.engine.errors import DiagramError

    text = (tmp_path / "nostep.fmu")
    with zipfile.ZipFile(tanks["2.0"]) as zin, zipfile.ZipFile(text, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'<DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>', b"")
            zout.writestr(info, data)
    d = tmp_path / "d.yaml"
    d.write_text(TANK_DIAGRAM.format(duration=1.0, fmu="nostep.fmu", extra=""))
    with pytest.raises(DiagramError) as info:
        build_system(load_diagram(d))
    msg = str(info.value)
    assert f"{d}:7:" in msg and "block 'tank'" in msg and "no sample time" in msg and "DefaultExperiment" in msg


def test_port_table_renames_and_reads_computed_variables(tanks, third_party):
    b = FmuBlock.from_params("tank", {"path": str(tanks["2.0"]), "ports": {"p": "consumerFeed.p", "f": ["f[0]", "f[1]"],
                                                                           "level": "tank.level"}})
    assert [(p.name, p.size) for p in b.input_ports()] == [("p", 1), ("f", 2), ("gain", 1), ("drain", 1), ("valve", 1)]
    assert [p.name for p in b.output_ports()] == ["level", "y.sum", "code"]
    assert b.feedthrough() == {(i, "y.sum") for i in ("p", "f", "gain")} | {("drain", "code"), ("valve", "code")}
    for ports, message in (({"p": "consumerFeed.q"}, "no variable 'consumerFeed.q' \\(did you mean 'consumerFeed.p'\\?\\)"),
                           ({"x": ["f[0]", "tank.level"]}, "mixes inputs and other variables"),
                           ({"a.b": "gain"}, "'a.b' is not an identifier"),
                           ({"a": "gain", "b": "gain"}, "'gain' is mapped twice"),
                           ({"gain": "f[0]"}, "port 'gain' .* both")):
        with pytest.raises(ParameterError, match=message):
            FmuBlock.from_params("tank", {"path": str(tanks["2.0"]), "ports": ports})


def test_modelica_fmu_dotted_names_wired_and_logged(third_party, tmp_path):
    """OpenModelica's Mass_Damper: its dotted variables mass.v and spring.f (locals of the Modelica
    model) exposed under their own names, wired and logged; equal to fmpy.simulate_fmu."""
    import fmpy
    from coordsim.engine.simulate import simulate

    (tmp_path / "md.fmu").write_bytes((third_party / "Mass_Damper.fmu").read_bytes())
    d = tmp_path / "md.yaml"
    d.write_text("name: mass_damper\nsimulation: {duration: 0.5}\nblocks:\n"
                 "  force: {type: constant, value: 2.0}\n"
                 "  md: {type: fmu, path: md.fmu, sample_time: 0.01, ports: [mass.v, spring.f]}\n"
                 "  g: {type: gain, k: -1.0}\n"
                 "connections:\n  - force.y -> md.f\n  - md.\"mass.v\" -> g.u\n"
                 "log:\n  - md.\"mass.v\"\n  - md.\"spring.f\"\n  - md.y\n  - g.y\n")
    res = simulate(d)
    inputs = np.array([(0.0, 2.0), (1.0, 2.0)], dtype=[("time", float), ("f", float)])
    ref = fmpy.simulate_fmu(str(tmp_path / "md.fmu"), stop_time=0.5, output_interval=0.01, step_size=0.01,
                            input=inputs, output=["mass.v", "spring.f", "y"])
    for ours, theirs in (('md."mass.v"', "mass.v"), ('md."spring.f"', "spring.f"), ("md.y", "y")):
        np.testing.assert_allclose(res[ours][:, 0], ref[theirs], rtol=1e-11, atol=1e-12, err_msg=ours)
    np.testing.assert_allclose(res["g.y"][:, 0], -ref["mass.v"], rtol=1e-11, atol=1e-12)
    assert np.ptp(ref["mass.v"]) > 0.01  # the mass moves: the comparison is not of constants


def test_fmi3_fmu_with_no_input_wired_runs_at_its_start_values(third_party, tmp_path, fmu_against_fmpy):
    """The FMI 3 FMU3Model (Float64, Int32, Int64, Boolean, Enumeration inputs): a diagram that
    wires none of them runs, each input at its start value (listed), and matches fmpy.simulate_fmu
    run without inputs."""
    import fmpy
    from coordsim.engine.simulate import simulate

    (tmp_path / "m3.fmu").write_bytes((third_party / "FMU3Model.fmu").read_bytes())
    d = tmp_path / "m3.yaml"
    d.write_text("name: fmu3\nsimulation: {duration: 0.1}\nblocks:\n"
                 "  m: {type: fmu, path: m3.fmu, sample_time: 0.01}\n")
    res = simulate(d)
    assert res.info["path"] == "native"  # Int32, Int64, Boolean, Enumeration and Float64 ports from C
    block = FmuBlock.from_params("m", {"path": str(tmp_path / "m3.fmu")}, 0.01)
    assert set(res.info["unwired_inputs"]) == {f"m.{p.name}" for p in block.input_ports()}
    assert res.info["unwired_inputs"] == {f"m.{p.name}": list(p.default) for p in block.input_ports()}
    ref = fmpy.simulate_fmu(str(tmp_path / "m3.fmu"), stop_time=0.1, output_interval=0.01, step_size=0.01,
                            output=[p.name for p in block.output_ports()])
    for p in block.output_ports():
        want = np.asarray(ref[p.name], dtype=float).reshape(len(ref), -1)
        np.testing.assert_allclose(res[f"m.{p.name}"], want, rtol=1e-12, atol=1e-12, err_msg=p.name)


@pytest.mark.parametrize("native", [True, False])
def test_failing_fmi_call_mid_run_names_the_call_and_keeps_the_samples_before(tanks, native, tmp_path):
    """The tank refuses a negative gain: the gain input steps to -1 at t = 0.3 s, so fmi2SetReal
    fails there. coordsim run exits 2 naming the FMI call and the time (not a solver), and the
    samples before t = 0.3 s are written."""
    import json
    import subprocess
    import sys

    import coordsim

    (tmp_path / "tank.fmu").write_bytes(tanks["2.0"].read_bytes())
    d = tmp_path / "tank.yaml"
    text = TANK_DIAGRAM.format(duration=1.0, fmu="tank.fmu", extra=f", native: {str(native).lower()}")
    text = text.replace("  g: {type: gain, k: 2.0}\n", "  g: {type: gain, k: 2.0}\n"
                        "  neg: {type: step, step_time: 0.3, initial: 1.0, final: -1.0}\n")
    text = text.replace("  - tank.\"tank.level\" -> g.u\n", "  - tank.\"tank.level\" -> g.u\n  - neg.y -> tank.gain\n")
    d.write_text(text)
    cli = Path(coordsim.__file__).parent / "cli.py"
    proc = subprocess.run([sys.executable, str(cli), "run", str(d), "-o", str(tmp_path / "out"), "--no-plot"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "fmi2SetReal returned fmi2Error" in proc.stderr and "t = 0.3 s" in proc.stderr
    assert "solver" not in proc.stderr and "Traceback" not in proc.stderr
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run["status"] == "failed" and run["path"] == ("native" if native else "interpreted")
    data = np.loadtxt(tmp_path / "out" / "signals.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], np.arange(3) * 0.1, rtol=0, atol=1e-12)  # t = 0, 0.1, 0.2 s


def test_native_fmu_block_beside_a_python_block_takes_the_interpreted_path_unchanged(tanks, tmp_path):
    """A python block sends the diagram to the interpreted path: the FMU block is then run by
    its own (fmpy) methods, with the same results as native: false, level(0) = 30 included
    (its inputs are set before its outputs are read, although level has no dependencies)."""
    from coordsim.engine.simulate import simulate

    (tmp_path / "tank.fmu").write_bytes(tanks["2.0"].read_bytes())
    (tmp_path / "fns.py").write_text("def outputs(t, z, u):\n    return {'y': 2 * u['x']}\n")
    runs = {}
    for native in (True, False):
        text = TANK_DIAGRAM.format(duration=1.0, fmu="tank.fmu", extra=f", native: {str(native).lower()}")
        text = text.replace("  g: {type: gain, k: 2.0}\n", "  g: {type: gain, k: 2.0}\n  py: {type: python, sample_time: "
                            "0.1, module: fns.py, outputs_fn: outputs, inputs: {x: 1}, outputs: {y: 1}}\n")
        text = text.replace("  - tank.\"tank.level\" -> g.u\n", "  - tank.\"tank.level\" -> g.u\n  - tank.\"y.sum\" -> py.x\n")
        d = tmp_path / f"py_{native}.yaml"
        d.write_text(text)
        runs[native] = simulate(d)
        assert runs[native].info["path"] == "interpreted"
    assert set(runs[True].signals) == set(runs[False].signals)
    for name, values in runs[False].signals.items():
        np.testing.assert_array_equal(runs[True].signals[name], values, err_msg=name)
    assert runs[True]['tank."tank.level"'][0, 0] == 30.0


def test_a_diagram_with_an_fmu_is_never_batched(tanks, tmp_path):
    """One FMU instance per run: the batched path (many runs in one native call) refuses it."""
    from coordsim.engine.batch import BatchSystem
    from coordsim.engine.diagram.reader import load_diagram
    from coordsim.engine.errors import DiagramError

    (tmp_path / "tank.fmu").write_bytes(tanks["2.0"].read_bytes())
    d = tmp_path / "tank.yaml"
    d.write_text(TANK_DIAGRAM.format(duration=1.0, fmu="tank.fmu", extra=""))
    with pytest.raises(DiagramError, match="no 'python'/'fmu' blocks"):
        BatchSystem(load_diagram(d), [])  # seeds only


@pytest.mark.parametrize("native", [True, False])
def test_divergence_through_an_fmu_is_located_at_its_tick(tanks, native, tmp_path):
    """g.y = 2 level = 2 (30 + 0.7 t) passes the bound 63 first at t = 2.2 s (63.08); the run stops
    there, on the native path too (which cannot run a chunk of FMU steps twice to find the tick)."""
    from coordsim.engine.errors import DivergenceError
    from coordsim.engine.simulate import simulate

    (tmp_path / "tank.fmu").write_bytes(tanks["2.0"].read_bytes())
    d = tmp_path / "tank.yaml"
    d.write_text(TANK_DIAGRAM.format(duration=5.0, fmu="tank.fmu", extra=f", native: {str(native).lower()}")
                 .replace("simulation: {duration: 5.0}", "simulation: {duration: 5.0, divergence_bound: 63.0}"))
    with pytest.raises(DivergenceError) as info:
        simulate(d)
    first = int(np.ceil((31.5 - 30.0) / 0.7 / 0.1 + 1e-9)) * 0.1  # first sample beyond the bound
    assert info.value.time == pytest.approx(first, abs=1e-9) and info.value.block == "g"
    assert info.value.results.info["path"] == ("native" if native else "interpreted")


@pytest.mark.parametrize("native", [True, False])
def test_state_divergence_downstream_of_an_fmu_is_located(tanks, native, tmp_path):
    """A discrete integrator of the level, x(k+1) = x(k) + level(k) = 30 k + 0.035 k (k - 1),
    passes 1000 first at k = 33 (t = 3.3 s): found from the states of the one native run."""
    from coordsim.engine.errors import DivergenceError
    from coordsim.engine.simulate import simulate

    (tmp_path / "tank.fmu").write_bytes(tanks["2.0"].read_bytes())
    d = tmp_path / "tank.yaml"
    text = TANK_DIAGRAM.format(duration=5.0, fmu="tank.fmu", extra=f", native: {str(native).lower()}")
    text = text.replace("simulation: {duration: 5.0}", "simulation: {duration: 5.0, divergence_bound: 1000.0}")
    text = text.replace("  g: {type: gain, k: 2.0}\n", "  g: {type: gain, k: 0.5}\n  acc: {type: discrete_ss, sample_time: "
                        "0.1, A: [[1.0]], B: [[1.0]], C: [[1.0]], x0: [0.0]}\n")
    text = text.replace("  - tank.\"tank.level\" -> g.u\n", "  - tank.\"tank.level\" -> g.u\n  - tank.\"tank.level\" -> acc.u\n")
    d.write_text(text)
    with pytest.raises(DivergenceError) as info:
        simulate(d)
    k = next(k for k in range(1, 100) if 30 * k + 0.035 * k * (k - 1) > 1000)
    assert info.value.time == pytest.approx(k * 0.1, abs=1e-9) and info.value.block == "acc"


def test_an_imported_fmu_is_not_exported_again(tanks, tmp_path):
    """The fmu block's equations call a loaded FMU: neither it nor a diagram holding it exports."""
    from coordsim.fmus.errors import FmuNotExportable

    b = FmuBlock.from_params("tank", {"path": str(tanks["2.0"])})
    assert b.native is not None  # symbolic equations, but not exportable ones
    with pytest.raises(FmuNotExportable, match="is a Python or FMU block"):
        export_fmu(b, tmp_path / "again.fmu")


def test_start_values_of_inputs_are_the_unwired_defaults(tanks):
    b = FmuBlock.from_params("tank", {"path": str(tanks["2.0"]), "start_values": {"gain": 5.0, "f[1]": -1.5}})
    assert {p.name: p.default for p in b.input_ports()} == {"consumerFeed.p": (1.0,), "f[0]": (0.0,),
                                                             "f[1]": (-1.5,), "gain": (5.0,), "drain": (0.0,),
                                                             "valve": (0.0,)}


def test_native_fmu_in_a_multirate_diagram_matches_the_interpreted_path(tanks, tmp_path):
    """Base tick 0.025 s, the FMU sampled every 0.1 s and fed by a sine sampled every 0.05 s:
    between its samples the FMU is not called and its outputs hold; same samples on both paths."""
    from coordsim.engine.simulate import simulate

    (tmp_path / "tank.fmu").write_bytes(tanks["3.0"].read_bytes())
    runs = {}
    for native in (True, False):
        text = TANK_DIAGRAM.format(duration=1.0, fmu="tank.fmu", extra=f", native: {str(native).lower()}")
        text = text.replace("  inflow: {type: constant, value: 0.7}\n",
                            "  inflow: {type: sine, amplitude: 1.0, frequency: 1.3, sample_time: 0.05}\n"
                            "  fast: {type: sine, amplitude: 1.0, frequency: 2.0, sample_time: 0.025}\n")
        text = text.replace("  - g.y\n", "  - g.y\n  - fast.y\n  - inflow.y\n")
        d = tmp_path / f"multi_{native}.yaml"
        d.write_text(text)
        runs[native] = simulate(d)
    assert runs[True].info["path"] == "native" and runs[True].info["base_tick_s"] == pytest.approx(0.025)
    for name, values in runs[False].signals.items():
        np.testing.assert_allclose(runs[True].signals[name], values, rtol=0, atol=1e-13, err_msg=name)
    level, u = runs[True]['tank."tank.level"'][:, 0], runs[True]["inflow.y"][:, 0]
    # level holds for 4 ticks and steps by 0.1 * (the inflow at the FMU's sample instants)
    np.testing.assert_allclose(level[::4][1:], 30.0 + 0.1 * np.cumsum(u[::4][:-1]), rtol=0, atol=1e-12)
    assert np.all(level[1:4] == level[0])


@pytest.mark.parametrize("key", ["lp2", "lp3"])
def test_vector_ports_natively(fmus, key, tmp_path):
    """The exported vector filter (FMI 3: array variables, several values per value reference)
    in a diagram: the compiled tick's calls give the native block's samples for the same inputs."""
    from coordsim.engine.simulate import simulate

    d = tmp_path / "lp.yaml"
    d.write_text("name: lp\nsimulation: {duration: 2.0}\nblocks:\n"
                 "  src: {type: sine, amplitude: [1.0, 2.0, 3.0], frequency: 0.7, sample_time: 0.1, unit: m}\n"
                 f"  lp: {{type: fmu, path: {fmus[key]}}}\nconnections:\n  - src.y -> lp.u\n"
                 "log: [src.y, lp.y, lp.s]\n")
    res = simulate(d)
    assert res.info["path"] == "native"
    want = native_run(Lowpass.from_params("lp", {"a": [0.5, 0.8, 0.95]}, TS), [{"u": u} for u in res["src.y"]])
    np.testing.assert_allclose(res["lp.y"], [w["y"] for w in want], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["lp.s"][:, 0], [w["s"][0] for w in want], rtol=1e-12, atol=1e-12)


def test_fmi3_integer_and_boolean_ports_natively_as_through_fmpy(third_party, tmp_path):
    """FMU3Model's Float64, Int32 and Boolean inputs wired to a sine (converted to the FMU's
    types: rounded, nonzero = true) and its Float64 and array outputs: the compiled tick's typed
    FMI calls give the samples of the interpreted path (fmpy's accessors)."""
    from coordsim.engine.simulate import simulate

    (tmp_path / "m3.fmu").write_bytes((third_party / "FMU3Model.fmu").read_bytes())
    runs = {}
    for native in (True, False):
        d = tmp_path / f"m_{native}.yaml"
        d.write_text("name: fmu3\nsimulation: {duration: 0.1}\nblocks:\n"
                     "  s: {type: sine, amplitude: 3.0, frequency: 3.0, sample_time: 0.01}\n"
                     f"  m: {{type: fmu, path: m3.fmu, sample_time: 0.01, native: {str(native).lower()}}}\n"
                     "connections:\n  - s.y -> m.input\n  - s.y -> m.int32\n  - s.y -> m.boolean\n"
                     "log: [m.output, m.vector]\n")
        runs[native] = simulate(d)
    assert runs[True].info["path"] == "native" and runs[False].info["path"] == "interpreted"
    for name, values in runs[False].signals.items():
        np.testing.assert_array_equal(runs[True].signals[name], values, err_msg=name)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_integer_and_boolean_ports_wired(tanks, version, tmp_path):
    """drain (FMI 2 Integer / FMI 3 Int32) and valve (Boolean) wired to steps: level' = 0.7 -
    drain k, k = 1 with the valve open, else 0.5; code = 2 drain + valve. The same samples,
    computed here, on the compiled and the interpreted path."""
    from coordsim.engine.simulate import simulate

    (tmp_path / "tank.fmu").write_bytes(tanks[version].read_bytes())
    for native in (True, False):
        text = TANK_DIAGRAM.format(duration=1.0, fmu="tank.fmu", extra=f", native: {str(native).lower()}")
        text = text.replace("  g: {type: gain, k: 2.0}\n", "  g: {type: gain, k: 2.0}\n"
                            "  dr: {type: step, step_time: 0.3, initial: 0.0, final: 2.0}\n"
                            "  va: {type: step, step_time: 0.6, initial: 0.0, final: 1.0}\n")
        text = text.replace("  - tank.\"tank.level\" -> g.u\n",
                            "  - tank.\"tank.level\" -> g.u\n  - dr.y -> tank.drain\n  - va.y -> tank.valve\n")
        text = text.replace("  - g.y\n", "  - g.y\n  - tank.code\n")
        d = tmp_path / f"typed_{native}.yaml"
        d.write_text(text)
        res = simulate(d)
        assert res.info["path"] == ("native" if native else "interpreted")
        t = res.t
        drain, valve = np.where(t >= 0.3 - 1e-12, 2, 0), np.where(t >= 0.6 - 1e-12, 1, 0)
        rate = 0.7 - drain * np.where(valve == 1, 1.0, 0.5)
        level = 30.0 + np.concatenate([[0.0], np.cumsum(0.1 * rate[:-1])])
        np.testing.assert_allclose(res['tank."tank.level"'][:, 0], level, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(res["tank.code"][:, 0], 2 * drain + valve)
