"""Parameter declarations refuse non-numbers where numbers are meant: NaN always, an infinity
unless the declared default is one ("no limit")."""
from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from coordsim.engine.block import Param
from coordsim.engine.errors import ParameterError
from coordsim.engine.plugins import block_types


@pytest.mark.parametrize("kind,value", [("float", math.nan), ("vector", [1.0, math.nan]), ("matrix", [[math.nan]]),
                                        ("float", math.inf), ("vector", [-math.inf]), ("matrix", [[1.0, math.inf]])])
def test_nan_and_infinity_are_refused_by_the_declaration(kind, value):
    with pytest.raises(ParameterError, match="parameter 'k' expects"):
        Param("k", kind).coerce(value)


def test_an_infinity_is_allowed_where_the_default_is_one():
    assert Param("limit", "float", math.inf).coerce(math.inf) == math.inf
    with pytest.raises(ParameterError, match="got NaN"):
        Param("limit", "float", math.inf).coerce(math.nan)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_every_finite_number_passes(x):
    assert Param("k", "float").coerce(x) == x


def test_no_numeric_parameter_of_a_bundled_block_accepts_nan():
    """Every float/vector/matrix parameter of every registered block type refuses NaN."""
    for name, cls in block_types().items():
        for p in cls.PARAMS:
            if p.kind in ("float", "vector", "matrix"):
                with pytest.raises(ParameterError):
                    p.coerce(math.nan)


def test_a_nan_in_a_diagram_is_a_located_problem(write_text):
    from coordsim.engine.validate import validate

    path = write_text("simulation: {duration: 1.0}\nblocks:\n  ref: {type: constant, value: 1.0, sample_time: 0.1}\n"
                      "  g: {type: gain, k: .nan}\nconnections: [ref.y -> g.u]\n")
    problems = validate(path)
    assert any("d.yaml:4" in str(p) and "got NaN" in str(p) for p in problems), problems


def test_limits_may_be_infinite_where_the_declaration_says_so():
    lower = block_types()["saturation"].PARAMS[0]
    assert lower.allow_inf and list(lower.coerce([-1.0, -math.inf])) == [-1.0, -math.inf]
    with pytest.raises(ParameterError, match="got NaN"):
        lower.coerce([math.nan])
