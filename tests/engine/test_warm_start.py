"""The compile cache looked up by content: a warm start loads the library (or, with jit off, the
VM's serialised tick) without building the symbolic tick, the key changes with everything that
determines the tick (block code included) and nothing else, a damaged record is rebuilt and said
so; and the leaner C loop gives the numbers of the CasADi VM."""
from __future__ import annotations

import shutil
import sys
import textwrap
import uuid

import numpy as np
import pytest

from coordsim.engine import native
from coordsim.engine.block import REGISTRY
from coordsim.engine.build import build_system
from coordsim.engine.compiler import TickBuilder, tick_key
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.simulate import compile_system

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")

LOOP = """
name: warm
simulation: {duration: 20.0, seed: 3}
blocks:
  ref: {type: square, amplitude: 2.0, period: 4.0, sample_time: 0.1}
  ctrl: {type: pid, sample_time: 0.1, kp: 1.5, ki: 0.5, u_min: -1.0, u_max: 1.0}
  plant: {type: transfer_function, num: [1.0], den: [1.0, 1.0]}
  noisy: {type: armax, sample_time: 0.1, a: [1.0, -0.5], b: [0.3], delay: 2, noise_variance: 0.25}
connections: [ref.y -> ctrl.r, plant.y -> ctrl.y, ctrl.u -> plant.u, ctrl.u -> noisy.u]
"""


@pytest.fixture
def cache(monkeypatch, tmp_path):
    """A fresh, empty compile cache folder and no library loaded in this process yet."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("COORDSIM_CACHE_DIR", str(folder))
    monkeypatch.setattr(native, "_CACHE", {})
    return folder


@pytest.fixture
def built(monkeypatch):
    """Counts the symbolic tick constructions."""
    calls = []
    real = TickBuilder.symbolic_ticks

    def counted(self, *a, **kw):
        calls.append(1)
        return real(self, *a, **kw)

    monkeypatch.setattr(TickBuilder, "symbolic_ticks", counted)
    return calls


def _system(tmp_path, text=LOOP, overrides=None, name="d.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return build_system(load_diagram(path, overrides or {}))


def _logs(res):
    return res.columns()[1]


def test_a_warm_start_loads_the_library_without_building_the_tick(cache, built, tmp_path, monkeypatch):
    first = compile_system(_system(tmp_path))
    assert first.path == "native" and len(built) == 1
    expected = _logs(first.run())
    monkeypatch.setattr(native, "_CACHE", {})  # what a new process starts with
    warm = compile_system(_system(tmp_path))
    assert warm.path == "native" and len(built) == 1, "the tick was built again"
    assert warm.tick is None and not warm.notes
    assert np.array_equal(_logs(warm.run()), expected)  # the same numbers bit for bit
    assert np.array_equal(_logs(warm.run(seed=9)), _logs(first.run(seed=9)))  # noise drawn alike


def test_with_jit_off_the_serialised_tick_is_read_instead_of_built(cache, built, tmp_path):
    first = compile_system(_system(tmp_path), jit="off")
    assert first.path == "vm" and len(built) == 1
    warm = compile_system(_system(tmp_path), jit="off")
    assert warm.path == "vm" and len(built) == 1
    assert np.array_equal(_logs(warm.run()), _logs(first.run()))
    entry = next(cache.glob("vm_*.casadi"))
    entry.write_bytes(entry.read_bytes()[:1000])  # cut: rebuilt, and said so
    cut = compile_system(_system(tmp_path), jit="off")
    assert len(built) == 2 and any("does not match its checksum" in n for n in cut.notes), cut.notes
    assert np.array_equal(_logs(cut.run()), _logs(first.run()))


def test_the_key_follows_what_determines_the_tick_and_nothing_else(cache, tmp_path):
    base = tick_key(_system(tmp_path), "auto")
    assert base is not None
    assert tick_key(_system(tmp_path, overrides={"simulation.duration": 7.0}), "auto") == base
    assert tick_key(_system(tmp_path, overrides={"simulation.seed": 11}), "auto") == base
    for change in ({"ctrl.kp": 1.25}, {"noisy.noise_variance": 0.0}, {"ref.sample_time": 0.2},
                   {"simulation.max_step": 0.01}, {"ctrl.u_max": 2.0}):
        assert tick_key(_system(tmp_path, overrides=change), "auto") != base, change
    assert tick_key(_system(tmp_path), "off") != base
    rewired = LOOP.replace("ctrl.u -> noisy.u", "ref.y -> noisy.u")
    assert tick_key(_system(tmp_path, rewired), "auto") != base


def test_a_change_of_a_blocks_code_changes_the_key(cache, tmp_path, monkeypatch):
    """A block type defined outside the package: its module's source is part of the key, so
    a library built from the old code is never loaded for the new one."""
    name = f"warm_plugin_{uuid.uuid4().hex[:8]}"
    module = tmp_path / f"{name}.py"
    source = textwrap.dedent(f'''
        from coordsim.engine.block import Block, Port

        class Doubler(Block):
            """y = 2 u. Ports: in ``u`` (size 1), out ``y`` (size 1)."""
            TYPE = "{name}"
            PARAMS = ()
            def input_ports(self):
                return (Port("u", 1),)
            def output_ports(self):
                return (Port("y", 1),)
            def outputs(self, ctx):
                return {{"y": 2.0 * ctx.u["u"]}}
        ''')
    module.write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)  # gone again after the test
    mod = __import__(name)
    monkeypatch.setitem(REGISTRY, name, mod.Doubler)
    text = LOOP.replace("connections: [", f"  dbl: {{type: {name}}}\nconnections: [ctrl.u -> dbl.u, ")
    before = tick_key(_system(tmp_path, text), "auto")
    assert before is not None and tick_key(_system(tmp_path, text), "auto") == before
    module.write_text(source.replace("2.0 * ctx", "3.0 * ctx"))
    assert tick_key(_system(tmp_path, text), "auto") != before


def test_a_damaged_record_is_rebuilt_and_said(cache, built, tmp_path, monkeypatch):
    first = compile_system(_system(tmp_path))
    expected = _logs(first.run())
    record = next(cache.glob("native_*.json"))
    record.write_text('{"format": 1, "digest": "0123456789abcdef0123", "sizes": [1, 1, 1, 0]}')
    monkeypatch.setattr(native, "_CACHE", {})
    again = compile_system(_system(tmp_path))
    assert len(built) == 2 and again.path == "native"
    assert any("does not match its checksum" in n for n in again.notes), again.notes
    assert np.array_equal(_logs(again.run()), expected)
    monkeypatch.setattr(native, "_CACHE", {})
    third = compile_system(_system(tmp_path))  # the record was written anew: a plain hit
    assert len(built) == 2 and not third.notes
    assert np.array_equal(_logs(third.run()), expected)


def test_a_library_gone_from_the_cache_is_rebuilt(cache, built, tmp_path, monkeypatch):
    first = compile_system(_system(tmp_path))
    expected = _logs(first.run())
    for lib in cache.glob("tick_*.so*"):
        lib.unlink()
    monkeypatch.setattr(native, "_CACHE", {})
    again = compile_system(_system(tmp_path))
    assert len(built) == 2 and again.path == "native"
    assert np.array_equal(_logs(again.run()), expected)


def test_the_c_loop_gives_the_vm_numbers(cache, tmp_path):
    """Split time-only sources, inlined fmin/fmax, no null checks, two state buffers, the logs
    written row by row, noise passed only when read: the same numbers as the CasADi VM."""
    text = LOOP.replace("connections: [", "  calm: {type: armax, sample_time: 0.1, a: [1.0, -0.2], b: [0.5], "
                                          "noise_variance: 0.0}\nconnections: [ctrl.u -> calm.u, ")
    c = compile_system(_system(tmp_path, text))
    vm = compile_system(_system(tmp_path, text, name="e.yaml"), jit="off")
    assert c.native is not None and vm.path == "vm"
    assert np.array_equal(_logs(c.run()), _logs(vm.run()))
    assert c.layout.n_w == 2 and c.noise == ("noisy",)  # calm's draws are multiplied by an exact 0
    drawn = _logs(c.run(seed=5))
    c.noise = None  # every block's stream drawn: the same numbers
    assert np.array_equal(_logs(c.run(seed=5)), drawn)
    quiet = compile_system(_system(tmp_path, overrides={"noisy.noise_variance": 0.0}, name="f.yaml"))
    assert quiet.noise == () and not quiet.native.uses_noise


def test_inlined_fmin_fmax_equal_libm_bit_for_bit(cache):
    """fmin/fmax of every pair of +-0, +-1, +-inf, NaN and subnormals in the C loop, against
    the CasADi VM (which calls libm)."""
    import casadi as ca

    vals = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324])
    n = vals.size
    S, k, W, P = ca.SX.sym("S", n), ca.SX.sym("k"), ca.SX.sym("W", 0), ca.SX.sym("P", 0)
    outs = [f(S[i], S[j]) for i in range(n) for j in range(n) for f in (ca.fmax, ca.fmin)]
    tick = ca.Function("tick", [S, k, W, P], [S, ca.vertcat(*outs)])
    nat = native.build_native(tick, ("-O2",))
    _, logs, _ = nat.run(vals, 0, 1, np.zeros((0, 1)), keep_states=False)
    ref = np.asarray(tick(vals, 0, np.zeros(0), np.zeros(0))[1], dtype=float).ravel()
    got = logs[:, 0]
    same = (got.view(np.int64) == ref.view(np.int64)) | (np.isnan(got) & np.isnan(ref))
    assert same.all(), [(vals[i // 2 // n], vals[i // 2 % n], got[i], ref[i]) for i in np.nonzero(~same)[0]]


def test_a_large_tick_compiles_in_the_background_and_the_next_compile_loads_it(cache, built, tmp_path, monkeypatch):
    from coordsim.engine import simulate

    monkeypatch.setattr(simulate, "BACKGROUND_MIN_INSTRUCTIONS", 0)  # every tick counts as large
    monkeypatch.setattr(native.BackgroundBuild, "_running", None)
    c = compile_system(_system(tmp_path))
    assert c.path == "vm" and c.pending is not None
    assert any("compiled to C in the background" in n for n in c.notes), c.notes
    on_vm = c.run()
    assert on_vm.info["path"] == "vm"
    assert c.wait_native() and c.path == "native" and c.pending is None
    assert np.array_equal(_logs(c.run()), _logs(on_vm))  # this loop rounds alike on both paths
    monkeypatch.setattr(native, "_CACHE", {})  # a new process: the library is in the cache
    warm = compile_system(_system(tmp_path))
    assert warm.path == "native" and len(built) == 1
    assert np.array_equal(_logs(warm.run()), _logs(on_vm))


def test_a_failing_background_build_leaves_the_vm_and_says_why(cache, tmp_path, monkeypatch):
    from coordsim.engine import simulate

    monkeypatch.setattr(simulate, "BACKGROUND_MIN_INSTRUCTIONS", 0)
    monkeypatch.setattr(native.BackgroundBuild, "_running", None)
    monkeypatch.setattr(simulate, "native_flags", lambda tick: ("-fno-such-option-for-coordsim",))
    c = compile_system(_system(tmp_path))
    assert c.path == "vm" and c.pending is not None
    assert not c.wait_native() and c.path == "vm"
    assert any("compilation to C failed" in n and "no-such-option" in n for n in c.notes), c.notes
    assert c.run().info["path"] == "vm"


def test_one_background_build_at_a_time_per_cache_folder(cache, tmp_path, monkeypatch):
    """While another process holds the cache folder's build lock, a large tick is not sent to
    gcc as well: its runs use the VM and the note says so."""
    import os

    from coordsim.engine import simulate

    monkeypatch.setattr(simulate, "BACKGROUND_MIN_INSTRUCTIONS", 0)
    monkeypatch.setattr(native.BackgroundBuild, "_running", None)
    held = native._build_lock()
    assert isinstance(held, int)
    try:
        c = compile_system(_system(tmp_path))
        assert c.path == "vm" and c.pending is None
        assert any("once another such build ends" in n for n in c.notes), c.notes
    finally:
        os.close(held)
    d = compile_system(_system(tmp_path, name="g.yaml"))
    assert d.pending is not None and d.wait_native()
