"""engine/symbolic.py: each block's equations built once per build and shared by the checks,
the feedthrough, the tick and batched runs; the same numbers as writing them anew each time."""
from __future__ import annotations

import json
import textwrap
from pathlib import Path

import casadi as ca
import networkx as nx
import numpy as np
import pytest

from coordsim.engine import build, symbolic
from coordsim.engine.block import REGISTRY, Block, Context, Param, Port
from coordsim.engine.build import build_system
from coordsim.engine.compiler import TickBuilder, SymbolicAlgebra, draw_noise, initial_state, make_layout
from coordsim.engine.diagram.reader import load_diagram
from coordsim.engine.errors import DiagramError
from coordsim.engine.simulate import compile_system
from coordsim.engine.timebase import tick_count

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
# discrete and continuous blocks, a computing delay (split hold), a sub-diagram, noise, a KBC search
SMALL = ["ch8_kbc_delay.yaml", "examples/subdiagram.yaml", "examples/noisy_armax.yaml",
         "examples/multirate.yaml", "ch3_robot_kbc.yaml"]


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """No block kept from an earlier build, a disk cache of this test's own, counts from zero."""
    monkeypatch.setenv("COORDSIM_CACHE_DIR", str(tmp_path / "cache"))
    build.clear_block_cache()
    symbolic.COUNTS.clear()
    yield
    build.clear_block_cache()


@pytest.fixture
def no_disk_cache(monkeypatch, fresh):
    monkeypatch.setenv("COORDSIM_SYMBOLIC_CACHE", "off")


def expected_counts(system) -> dict:
    blocks = [b for b in system.blocks.values() if b.SYMBOLIC]
    return {"outputs": len(blocks),
            "update": sum(1 for b in blocks if b.n_dstate),
            "derivatives": sum(1 for b in blocks if b.n_cstate and b.sample_time is None)}


def counts() -> dict:
    return {k: symbolic.COUNTS[k] for k in ("outputs", "update", "derivatives")}


@pytest.mark.parametrize("name", ["ch8_kbc_delay.yaml", "examples/subdiagram.yaml"])
def test_each_equation_is_built_once_per_build_and_shared_by_the_tick(no_disk_cache, name):
    d = load_diagram(DIAGRAMS / name)
    system = build_system(d)
    want = expected_counts(system)
    assert want["outputs"] == len(system.blocks) and want["update"] > 0
    assert counts() == want  # the output check and the feedthrough share one construction
    lay = make_layout(system)
    builder = TickBuilder(system, lay, SymbolicAlgebra(), d.sim.solver, d.sim.max_step)
    builder.symbolic_tick()
    assert counts() == want  # the tick calls the same functions
    # the diagram read again: the same block instances, nothing built anew
    again = build_system(load_diagram(DIAGRAMS / name))
    assert all(again.blocks[n] is b for n, b in system.blocks.items())
    assert counts() == want


def test_a_changed_parameter_rebuilds_that_block_only(no_disk_cache):
    path = DIAGRAMS / "ch8_kbc_delay.yaml"
    first = build_system(load_diagram(path))
    built = counts()["outputs"]
    assert first.blocks["servo"].p["kp"] != 160.0
    second = build_system(load_diagram(path, {"servo.kp": 160.0}))
    assert counts()["outputs"] == built + 1
    assert second.blocks["servo"] is not first.blocks["servo"] and second.blocks["servo"].p["kp"] == 160.0
    assert all(second.blocks[n] is b for n, b in first.blocks.items() if n != "servo")


def reference_feedthrough(block) -> set:
    """The pairs as found by ca.depends_on on fresh symbols, port pair by port pair."""
    ins = {p.name: ca.SX.sym(p.name, p.size) for p in block.input_ports()}
    ctx = Context(ca.SX.sym("t"), ca.SX.sym("k"), ca.SX.sym("x", block.n_cstate), ca.SX.sym("z", block.n_dstate),
                  ins, ca.SX.sym("w", block.n_noise), block.sample_time)
    outs = block.outputs(ctx)
    return {(i, o.name) for o in block.output_ports() for i, s in ins.items()
            if s.numel() and ca.depends_on(ca.SX(outs[o.name]), s)}


@pytest.mark.parametrize("name", SMALL + ["ch6_revolute_collision.yaml", "ch7_two_robots_nnbc.yaml"])
def test_feedthrough_equals_depends_on_port_by_port(no_disk_cache, name):
    system = build_system(load_diagram(DIAGRAMS / name))
    checked = 0
    for n, b in system.blocks.items():
        if b.SYMBOLIC and b.feedthrough() is None:
            assert system.feedthrough[n] == reference_feedthrough(b), n
            checked += 1
    assert checked == len(system.blocks)


@pytest.mark.parametrize("name", SMALL + ["ch7_two_robots_nnbc.yaml"])
def test_evaluation_order_is_networkx_topological_order(no_disk_cache, name):
    system = build_system(load_diagram(DIAGRAMS / name))
    assert isinstance(system.graph, nx.DiGraph)
    want = [(n[0], n[2]) for n in nx.topological_sort(system.graph) if n[1] == "out"]
    assert system.order == want


def test_an_algebraic_loop_is_still_reported_with_its_cycle(no_disk_cache, tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text(textwrap.dedent("""\
        simulation: {duration: 1.0}
        blocks:
          a: {type: gain, k: 2.0}
          b: {type: gain, k: 0.5}
        connections:
          - a.y -> b.u
          - b.y -> a.u
        """))
    with pytest.raises(DiagramError, match=r"algebraic loop: (a\.y -> b\.y -> a\.y|b\.y -> a\.y -> b\.y)"):
        build_system(load_diagram(path))


class _DirectAlgebra(SymbolicAlgebra):
    """The tick as written before the shared functions: every block method called on the tick's
    own values each time it is needed."""

    def outputs(self, block, ctx):
        return block.outputs(ctx)

    def update(self, block, ctx):
        return block.update(ctx)

    def derivatives(self, block, ctx):
        return block.derivatives(ctx)


def run_vm(system, alg, n):
    """n ticks of the symbolic tick built with ``alg``, on the CasADi VM: (states, logs)."""
    sim = system.diagram.sim
    lay = make_layout(system)
    tick = TickBuilder(system, lay, alg, sim.solver, sim.max_step).symbolic_tick()
    S = initial_state(system, lay)
    W = draw_noise(system, lay, n, sim.seed)
    states, logs = [], []
    for k in range(n):
        S, lg = tick(S, float(k), W[:, k], np.zeros((0, 1)))
        S = np.asarray(S, dtype=float).ravel()
        states.append(S)
        logs.append(np.asarray(lg, dtype=float).ravel())
    return np.array(states), np.array(logs)


@pytest.mark.parametrize("name", ["ch8_kbc_delay.yaml", "examples/subdiagram.yaml", "examples/noisy_armax.yaml",
                                  "examples/multirate.yaml", "examples/pendulum_ode.yaml"])
def test_tick_from_shared_functions_equals_tick_written_directly(no_disk_cache, name):
    system = build_system(load_diagram(DIAGRAMS / name))
    n = min(150, tick_count(system.diagram.sim.duration, make_layout(system).h))
    s1, l1 = run_vm(system, SymbolicAlgebra(), n)
    s2, l2 = run_vm(system, _DirectAlgebra(), n)
    assert np.isfinite(s1).all() and np.abs(l1).max() > 0
    np.testing.assert_array_equal(s1, s2)  # bit for bit
    np.testing.assert_array_equal(l1, l2)


@pytest.fixture
def keep_all(monkeypatch, fresh):
    """Every checked block kept in the disk cache, however cheap its equations are to write."""
    monkeypatch.setattr(symbolic, "READ_SECONDS_PER_INSTRUCTION", 0.0)


def test_disk_cache_round_trip_gives_the_same_numbers(keep_all):
    path = DIAGRAMS / "ch8_kbc_delay.yaml"
    first = build_system(load_diagram(path))
    want = expected_counts(first)
    assert counts() == want and symbolic.COUNTS["restored"] == 0
    res1 = compile_system(first, jit="off").run()
    build.clear_block_cache()  # as in a new process: only the disk cache is left
    second = build_system(load_diagram(path))
    assert counts() == want  # nothing written anew ...
    assert symbolic.COUNTS["restored"] == want["outputs"]  # ... every block read back
    assert second.feedthrough == first.feedthrough and second.order == first.order
    res2 = compile_system(second, jit="off").run()
    assert res1.signals.keys() == res2.signals.keys()
    for key in res1.signals:
        np.testing.assert_array_equal(res1.signals[key], res2.signals[key])


def test_only_blocks_slower_to_write_than_to_read_are_kept(fresh, tmp_path, monkeypatch):
    """A block whose equations take long to write is kept; the same block is not kept when
    reading it back is taken to cost more than writing it again."""
    path = DIAGRAMS / "examples" / "multirate.yaml"
    folder = tmp_path / "cache" / "symbolic"
    monkeypatch.setattr(symbolic, "READ_SECONDS_PER_INSTRUCTION", 1.0)  # reading: far slower
    first = build_system(load_diagram(path))
    entries = [json.loads(e.read_text()) for e in folder.glob("block_*.json")]
    assert entries and all(not e["kept"] and e["outputs"] is None for e in entries)  # checked, no functions
    build.clear_block_cache()
    symbolic.COUNTS.clear()
    again = build_system(load_diagram(path))  # a new process: the check is not made again
    assert symbolic.COUNTS["restored"] == len(entries) and not symbolic.COUNTS["outputs"]
    assert again.feedthrough == first.feedthrough
    res = compile_system(again, jit="off").run()  # the tick builds what it needs
    assert symbolic.COUNTS["outputs"] == len(entries) and res.t.size > 1
    build.clear_block_cache()
    for e in folder.glob("block_*.json"):
        e.unlink()
    monkeypatch.setattr(symbolic, "READ_SECONDS_PER_INSTRUCTION", 0.0)
    system = build_system(load_diagram(path))
    kept = [json.loads(e.read_text()) for e in folder.glob("block_*.json")]
    assert len(kept) == sum(1 for b in system.blocks.values() if b.SYMBOLIC) > 0
    assert all(e["kept"] and e["outputs"] for e in kept)
    fns = symbolic.functions(next(b for b in system.blocks.values() if b.SYMBOLIC))
    assert fns.build_seconds > 0.0


def test_a_damaged_disk_cache_entry_is_rebuilt(keep_all, tmp_path):
    path = DIAGRAMS / "examples" / "multirate.yaml"
    first = build_system(load_diagram(path))
    built = counts()["outputs"]
    entries = sorted((tmp_path / "cache" / "symbolic").glob("block_*.json"))
    assert len(entries) == built
    entries[0].write_text(entries[0].read_text()[:-10])  # cut short: its checksum no longer matches
    build.clear_block_cache()
    second = build_system(load_diagram(path))
    assert counts()["outputs"] == built + 1 and symbolic.COUNTS["restored"] == built - 1
    assert second.feedthrough == first.feedthrough


class _BadUpdate(Block):
    """Test block: one discrete state, but update() returns two values."""

    TYPE = "test_bad_update"
    TIME_DOMAIN = "discrete"
    PARAMS = (Param("gain", "float", 1.0),)

    def setup(self):
        self.n_dstate = 1

    def input_ports(self):
        return (Port("u"),)

    def output_ports(self):
        return (Port("y"),)

    def outputs(self, ctx):
        return {"y": self.p["gain"] * ctx.z}

    def update(self, ctx):
        return ca.vertcat(ctx.z, ctx.u["u"])


def test_an_update_of_the_wrong_shape_is_a_located_problem(no_disk_cache, monkeypatch, tmp_path):
    monkeypatch.setitem(REGISTRY, _BadUpdate.TYPE, _BadUpdate)
    path = tmp_path / "bad.yaml"
    path.write_text(textwrap.dedent("""\
        simulation: {duration: 1.0}
        blocks:
          src: {type: constant, value: 1.0}
          bad: {type: test_bad_update, sample_time: 0.1}
        connections:
          - src.y -> bad.u
        """))
    with pytest.raises(DiagramError) as info:
        build_system(load_diagram(path))
    (problem,) = info.value.problems
    assert problem.block == "bad" and problem.location.line == 4
    assert "update returns shape (2, 1), expected (1, 1)" in problem.message


class _MatrixGain(Block):
    """Test block: y = K u with a matrix parameter K read only in the equations."""

    TYPE = "test_matrix_gain"
    PARAMS = (Param("K", "matrix", tunable=True),)

    def input_ports(self):
        return (Port("u", self.p["K"].shape[1]),)

    def output_ports(self):
        return (Port("y", self.p["K"].shape[0]),)

    def outputs(self, ctx):
        return {"y": ca.mtimes(ca.SX(self.p["K"]) if isinstance(self.p["K"], np.ndarray) else self.p["K"],
                               ctx.u["u"])}


def test_symbolic_parameters_are_row_major_and_give_the_numeric_block():
    K = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    block = _MatrixGain("g", {"K": K})
    sym_block, (sp,) = symbolic.with_symbolic_parameters(block, ["K"])
    assert sp.shape == (2, 3) and sp.nominal == tuple(K.ravel())
    u = np.array([0.3, -1.0, 2.0])
    y = symbolic.evaluate_all(sym_block, 0.0, 0.0, np.zeros(0), np.zeros(0), np.zeros(0), {"u": u},
                              subst=(sp.symbol, np.array(sp.nominal)))
    np.testing.assert_array_equal(y, K @ u)
    np.testing.assert_array_equal(symbolic.evaluate_all(block, 0.0, 0.0, np.zeros(0), np.zeros(0), np.zeros(0),
                                                        {"u": u}), K @ u)
    # one element of the symbol moves exactly the element of K it stands for (row-major)
    other = np.array(sp.nominal)
    other[1 * 3 + 2] += 10.0  # K[1, 2]
    y2 = symbolic.evaluate_all(sym_block, 0.0, 0.0, np.zeros(0), np.zeros(0), np.zeros(0), {"u": u},
                               subst=(sp.symbol, other))
    np.testing.assert_allclose(y2 - y, [0.0, 10.0 * u[2]], rtol=0, atol=1e-12)
    with pytest.raises(symbolic.SymbolicParameterError) as info:
        symbolic.with_symbolic_parameters(block, ["L"])
    assert info.value.reason == "unknown" and info.value.param == "L"
