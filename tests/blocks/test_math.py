"""Unit and property tests of the arithmetic blocks (coordsim.blocks.math)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import coordsim.blocks  # noqa: F401  (registers the block types)
from coordsim.engine.blocktest import evaluate, make
from coordsim.engine.errors import ParameterError

FAST = settings(max_examples=40, deadline=None)
finite = st.floats(-1e3, 1e3)


@pytest.fixture(params=[False, True], ids=["DM", "SX"])
def symbolic(request):
    return request.param


def test_gain_and_sum(symbolic):
    K = np.array([[1.0, 2.0], [0.0, -1.0], [3.0, 0.5]])
    u = np.array([0.7, -1.1])
    np.testing.assert_allclose(evaluate(make("gain", k=K.tolist()), u={"u": u}, symbolic=symbolic)["y"], K @ u)
    np.testing.assert_allclose(
        evaluate(make("gain", k=2.5, size=2), u={"u": u}, symbolic=symbolic)["y"], 2.5 * u
    )
    out = evaluate(make("sum", signs="+-+", size=2), u={"u1": u, "u2": [1, 1], "u3": [0, 2]}, symbolic=symbolic)
    np.testing.assert_allclose(out["y"], u - 1 + [0, 2])


# -- product ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("ops", ["**", "*/", "/*", "/", "*", "***", "*//"])
def test_product_matches_numpy(ops, symbolic):
    rng = np.random.default_rng(len(ops) + ops.count("/"))
    ins = {f"u{i + 1}": rng.uniform(0.5, 2.0, 3) * rng.choice([-1, 1], 3) for i in range(len(ops))}
    b = make("product", ops=ops, size=3)
    assert [p.name for p in b.input_ports()] == list(ins) and b.output_ports()[0].size == 3
    expect = np.ones(3)
    for op, v in zip(ops, ins.values()):
        expect = expect * v if op == "*" else expect / v
    np.testing.assert_allclose(evaluate(b, u=ins, symbolic=symbolic)["y"], expect, rtol=1e-14)


@FAST
@given(a=st.lists(finite, min_size=2, max_size=2), b=st.lists(finite.filter(lambda x: abs(x) > 1e-3), min_size=2,
                                                               max_size=2))
def test_product_quotient_property(a, b):
    blk = make("product", ops="*/", size=2)
    y = evaluate(blk, u={"u1": a, "u2": b}, symbolic=True)["y"]
    np.testing.assert_allclose(y * np.array(b), a, rtol=1e-12, atol=1e-9)


# -- mux, demux, selector --------------------------------------------------------------------------
def test_mux_and_demux(symbolic):
    mux = make("mux", sizes=[2, 1, 3])
    assert [(p.name, p.size) for p in mux.input_ports()] == [("u1", 2), ("u2", 1), ("u3", 3)]
    y = evaluate(mux, u={"u1": [1, 2], "u2": [3], "u3": [4, 5, 6]}, symbolic=symbolic)["y"]
    np.testing.assert_array_equal(y, [1, 2, 3, 4, 5, 6])
    demux = make("demux", sizes=[3, 1, 2])
    assert demux.input_ports()[0].size == 6
    out = evaluate(demux, u={"u": [1, 2, 3, 4, 5, 6]}, symbolic=symbolic)
    assert [len(out[k]) for k in ("y1", "y2", "y3")] == [3, 1, 2]
    np.testing.assert_array_equal(np.concatenate([out["y1"], out["y2"], out["y3"]]), [1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(out["y2"], [4])
    assert [p.size for p in make("mux", sizes=3).input_ports()] == [1, 1, 1]


@FAST
@given(sizes=st.lists(st.integers(1, 4), min_size=1, max_size=5), seed=st.integers(0, 2**31))
def test_demux_inverts_mux(sizes, seed):
    u = np.random.default_rng(seed).normal(size=sum(sizes))
    pieces = np.split(u, np.cumsum(sizes)[:-1])
    y = evaluate(make("mux", sizes=sizes), u={f"u{i + 1}": p for i, p in enumerate(pieces)}, symbolic=True)["y"]
    np.testing.assert_array_equal(y, u)
    out = evaluate(make("demux", sizes=sizes), u={"u": y}, symbolic=True)
    for i, p in enumerate(pieces):
        np.testing.assert_array_equal(out[f"y{i + 1}"], p)


def test_selector(symbolic):
    b = make("selector", indices=[3, 0, 0, 2], size=5)
    assert b.input_ports()[0].size == 5 and b.output_ports()[0].size == 4
    u = np.array([10.0, 11.0, 12.0, 13.0, 14.0])
    np.testing.assert_array_equal(evaluate(b, u={"u": u}, symbolic=symbolic)["y"], u[[3, 0, 0, 2]])
    assert make("selector", indices=[1, 4]).input_ports()[0].size == 5  # default size: max + 1


@pytest.mark.parametrize("type_,params,name", [
    ("product", {"ops": "*+"}, "ops"),
    ("product", {"ops": ""}, "ops"),
    ("product", {"ops": "**", "size": 0}, "size"),
    ("mux", {}, "sizes"),
    ("mux", {"sizes": []}, "sizes"),
    ("mux", {"sizes": [2, 0]}, "sizes"),
    ("mux", {"sizes": [1.5]}, "sizes"),
    ("mux", {"sizes": [True, 1]}, "sizes"),
    ("mux", {"sizes": 0}, "sizes"),
    ("demux", {"sizes": "2,3"}, "sizes"),
    ("selector", {"indices": []}, "indices"),
    ("selector", {"indices": [-1]}, "indices"),
    ("selector", {"indices": [0, 1.0]}, "indices"),
    ("selector", {"indices": [0, 5], "size": 5}, "indices"),
    ("sum", {"signs": "+*"}, "signs"),
])
def test_bad_parameters(type_, params, name):
    with pytest.raises(ParameterError) as err:
        make(type_, **params)
    assert err.value.param == name
    assert f"'{name}'" in str(err.value)
