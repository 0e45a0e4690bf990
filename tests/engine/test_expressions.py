"""The safe expression parser: values against Python's math, and every error it reports."""
import math

import casadi as ca
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coordsim.engine.errors import CoordsimError
from coordsim.engine.expressions import (
    FUNCTIONS,
    RESERVED,
    ExpressionError,
    check_symbol_name,
    parse_expression,
    parse_expressions,
)


def value(text, **symbols):
    out = parse_expression(text, {k: ca.DM(v) for k, v in symbols.items()})
    return float(ca.evalf(out))


finite = st.floats(min_value=-5, max_value=5, allow_nan=False)
positive = st.floats(min_value=0.05, max_value=5)


@settings(max_examples=60, deadline=None)
@given(a=finite, b=finite, c=positive)
def test_arithmetic_matches_python(a, b, c):
    assert value("a + b*c - a/c", a=a, b=b, c=c) == pytest.approx(a + b * c - a / c)
    assert value("-a**2 + c**0.5", a=a, c=c) == pytest.approx(-(a**2) + c**0.5)
    assert value("-(a - b) * +c", a=a, b=b, c=c) == pytest.approx(-(a - b) * c)
    assert value("sin(a)*cos(b) + tan(a/10) + exp(b/5) + log(c) + sqrt(c) + abs(a)",
                 a=a, b=b, c=c) == pytest.approx(
        math.sin(a) * math.cos(b) + math.tan(a / 10) + math.exp(b / 5) + math.log(c)
        + math.sqrt(c) + abs(a))
    assert value("atan2(a, b) + tanh(a)", a=a, b=b) == pytest.approx(math.atan2(a, b) + math.tanh(a))
    assert value("min(a, b, c) + max(a, b)", a=a, b=b, c=c) == pytest.approx(min(a, b, c) + max(a, b))
    assert value("if_else(a > b, a - b, 2*pi)", a=a, b=b) == pytest.approx(
        a - b if a > b else 2 * math.pi)


def test_comparisons_and_logic_give_zero_or_one():
    assert value("1 < a <= 3", a=2.0) == 1.0
    assert value("1 < a <= 3", a=3.5) == 0.0
    assert value("a == 2", a=2.0) == 1.0 and value("a != 2", a=2.0) == 0.0
    assert value("a >= 2 and not (a > 5) or 0", a=2.0) == 1.0
    assert value("a < 0 or a > 1", a=0.5) == 0.0


def test_vector_elements_and_negative_index():
    x = ca.DM([1.0, 2.0, 4.0])
    out = parse_expression("x[0] + 10*x[2] - x[-2]", {"x": x})
    assert float(out) == 1 + 40 - 2


def test_symbolic_result_is_sx_and_constant_folds_parameters():
    a = ca.SX.sym("a")
    out = parse_expression("k*a + 1", {"a": a, "k": 3.0})
    assert isinstance(out, ca.SX) and out.shape == (1, 1)
    f = ca.Function("f", [a], [out])
    assert float(f(2.0)) == 7.0
    assert ca.depends_on(out, a)


def test_scalar_can_be_indexed_as_element_zero_and_parse_expressions_list():
    assert value("a[0] * 2", a=1.5) == 3.0
    outs = parse_expressions(["a", "2*a"], {"a": ca.DM(2)})
    assert [float(o) for o in outs] == [2.0, 4.0]
    assert len(parse_expressions("a", {"a": ca.DM(2)})) == 1


def test_division_by_zero_is_inf_not_an_exception():
    assert value("1/0") == math.inf


def test_multiline_and_leading_spaces_keep_columns():
    with pytest.raises(ExpressionError) as err:
        parse_expression("  a +\n bb", {"a": 1.0, "b": 2.0})
    assert err.value.column == 8  # "  a + | bb": the second b-name starts at column 8
    assert str(err.value).startswith("expression '  a +  bb', column 8: unknown name 'bb'")


def errors(text, symbols=None):
    with pytest.raises(ExpressionError) as err:
        parse_expression(text, symbols if symbols is not None else {"x": ca.DM([1, 2]), "a": 1.0})
    return err.value


def test_error_is_a_value_error_with_expression_column_and_reason():
    e = errors("a + xx", {"a": 1.0, "x": 2.0})
    assert isinstance(e, ValueError) and isinstance(e, CoordsimError)
    assert e.expression == "a + xx" and e.column == 5
    assert str(e) == "expression 'a + xx', column 5: unknown name 'xx' — did you mean 'x'?"


def test_unknown_name_without_close_match_has_no_suggestion():
    e = errors("a + zzzz")
    assert "unknown name 'zzzz'" in str(e) and "did you mean" not in str(e)


@pytest.mark.parametrize(
    "text, column, fragment",
    [
        ("__import__('os')", 1, "unknown function '__import__'"),
        ("__import__('os').system('ls')", 1, "attribute access '.system'"),
        ("a.real", 1, "attribute access '.real'"),
        ("().__class__", 1, "attribute access '.__class__'"),
        ("(lambda: 0)()", 1, "only named functions can be called"),
        ("lambda: 1", 1, "lambda is not allowed"),
        ("'text'", 1, "str literal"),
        ("True + a", 1, "bool literal"),
        ("[a, a]", 1, "a list is not allowed"),
        ("a if a else 1", 1, "use if_else(c, a, b)"),
        ("a ^ 2", 3, "use '**' for powers"),
        ("a // 2", 3, "operator '//' is not allowed"),
        ("a in x", 3, "comparison 'in' is not allowed"),
        ("sin(x=1)", 5, "keyword arguments are not allowed"),
        ("max(*x)", 1, "'*' arguments are not allowed"),
        ("sin(a, 2)", 1, "sin() takes 1 argument, got 2"),
        ("max(a)", 1, "max() takes at least 2 arguments, got 1"),
        ("if_else(a, 1)", 1, "if_else() takes 3 arguments, got 2"),
        ("sinn(a)", 1, "did you mean 'sin'?"),
        ("a(1)", 1, "'a' is a signal, not a function"),
        ("cos + 1", 1, "'cos' is a function; call it as cos(...)"),
        ("x + 1", 1, "'x' has 2 elements; index it as x[0] ... x[1]"),
        ("x[2]", 3, "index 2 out of range for 'x' with 2 elements"),
        ("x[a]", 3, "must be a constant integer"),
        ("x[0:1]", 3, "must be a constant integer"),
        ("sin(a)[0]", 1, "only names can be indexed"),
        ("a +* 1", 4, "syntax error"),
        ("(a + 1", 1, "syntax error"),
        ("a = 1", 3, "syntax error"),
    ],
)
def test_rejected_constructs(text, column, fragment):
    e = errors(text)
    assert fragment in str(e)
    assert e.column == column
    assert str(e).startswith(f"expression '{text}', column {column}: ")


def test_empty_and_non_string():
    assert "empty expression" in str(errors("   "))
    assert "expected an expression string" in str(errors(3))


def test_deep_nesting_is_an_expression_error():
    e = errors("-" * 100000 + "a")
    assert "too deeply nested" in str(e) or "syntax error" in str(e)


def test_symbol_name_rules():
    assert check_symbol_name("q1") is None
    assert "reserved" in check_symbol_name("sin")
    assert "reserved" in check_symbol_name("pi")
    assert "not a valid name" in check_symbol_name("1x")
    assert "'__'" in check_symbol_name("__x")
    assert set(FUNCTIONS) <= RESERVED
