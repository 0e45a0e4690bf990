"""Safe arithmetic expressions: text -> CasADi expression, without ``eval``.

Diagrams write equations as strings (``"-k*x - c*v + u"``). :func:`parse_expression` reads
one with Python's :mod:`ast` and builds the CasADi expression node by node from a whitelist;
anything else (attribute access, strings, lambdas, keyword arguments, ``__import__`` ...) is
rejected with an :class:`ExpressionError` naming the expression, the column of the
offending token and what was expected.

Grammar accepted:

* numbers (``2``, ``1.5e-3``); names from the symbol table; the constant ``pi``;
* vector elements ``x[i]`` with a constant integer index (negative counts from the end);
* ``+ - * / **``, unary ``+``/``-``, parentheses;
* comparisons ``< <= > >= == !=`` (chains allowed) and ``and``/``or``/``not``, giving 0 or 1;
* functions: see :data:`FUNCTIONS` (``sin cos tan asin acos atan sinh cosh tanh exp log
  sqrt abs sign floor ceil atan2 fmod min max if_else``); ``if_else(c, a, b)`` is ``a`` where
  ``c`` is nonzero, else ``b``; ``min``/``max`` take two or more arguments.

Every expression is scalar. Symbol values are CasADi ``SX``/``DM`` (or numbers): a 1x1
value can be used bare or as ``x[0]``; a longer column must be indexed.
"""
from __future__ import annotations

import ast
import difflib
import math
from typing import Any, Callable, Mapping

import casadi as ca

from .errors import CoordsimError


class ExpressionError(CoordsimError, ValueError):
    """An expression string is malformed or uses something not allowed.

    ``expression`` is the text, ``column`` the 1-based column of the bad token (``None``
    when the whole expression is at fault), ``reason`` what went wrong and what was expected.
    """

    def __init__(self, expression: str, reason: str, column: int | None = None):
        self.expression = expression
        self.reason = reason
        self.column = column
        where = f", column {column}" if column else ""
        shown = _flatten(expression)
        super().__init__(f"expression '{shown}'{where}: {reason}")


def _flatten(text: str) -> str:
    """The expression on one line, same length, so columns still point at the right place."""
    return text.replace("\r", " ").replace("\n", " ").replace("\t", " ")


def _variadic(op: Callable) -> Callable:
    def fold(*args):
        out = args[0]
        for a in args[1:]:
            out = op(out, a)
        return out

    return fold


# name -> (minimum arity, maximum arity or None, implementation)
FUNCTIONS: dict[str, tuple[int, int | None, Callable]] = {
    "sin": (1, 1, ca.sin),
    "cos": (1, 1, ca.cos),
    "tan": (1, 1, ca.tan),
    "asin": (1, 1, ca.asin),
    "acos": (1, 1, ca.acos),
    "atan": (1, 1, ca.atan),
    "sinh": (1, 1, ca.sinh),
    "cosh": (1, 1, ca.cosh),
    "tanh": (1, 1, ca.tanh),
    "exp": (1, 1, ca.exp),
    "log": (1, 1, ca.log),
    "sqrt": (1, 1, ca.sqrt),
    "abs": (1, 1, ca.fabs),
    "sign": (1, 1, ca.sign),
    "floor": (1, 1, ca.floor),
    "ceil": (1, 1, ca.ceil),
    "atan2": (2, 2, ca.atan2),
    "fmod": (2, 2, ca.fmod),
    "min": (2, None, _variadic(ca.fmin)),
    "max": (2, None, _variadic(ca.fmax)),
    "if_else": (3, 3, lambda c, a, b: ca.if_else(c, a, b)),
}

CONSTANTS: dict[str, float] = {"pi": math.pi}

#: Names a symbol table may not use (they would shadow a function or constant).
RESERVED: frozenset[str] = frozenset(FUNCTIONS) | frozenset(CONSTANTS)

_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}
_CMPOPS = {
    ast.Lt: ca.lt,
    ast.LtE: ca.le,
    ast.Gt: ca.gt,
    ast.GtE: ca.ge,
    ast.Eq: ca.eq,
    ast.NotEq: ca.ne,
}
_EXPECTED = "a number, a name, an operator (+ - * / ** comparisons) or a function call"


def check_symbol_name(name: Any) -> str | None:
    """Return why ``name`` cannot be a symbol in expressions, or ``None`` if it can."""
    if not isinstance(name, str) or not name.isidentifier():
        return f"{name!r} is not a valid name (letters, digits and '_', not starting with a digit)"
    if name.startswith("__"):
        return f"'{name}' may not start with '__'"
    if name in RESERVED:
        return f"'{name}' is reserved (a function or constant of the expression language)"
    return None


def parse_expression(text: str, symbols: Mapping[str, Any]) -> Any:
    """Parse ``text`` into a scalar CasADi expression using ``symbols`` (name -> value).

    Values may be ``ca.SX``/``ca.DM`` columns or Python numbers. The result is a 1x1 ``SX``
    when any symbol used is ``SX``, else a 1x1 ``DM``. Raises :class:`ExpressionError`.
    """
    if not isinstance(text, str):
        raise ExpressionError(str(text), "expected an expression string")
    # One logical line: YAML block scalars may contain newlines; keep columns unchanged.
    flat = _flatten(text)
    body = flat.lstrip()
    lead = len(flat) - len(body)
    if not body.strip():
        raise ExpressionError(text, "empty expression; " + f"expected {_EXPECTED}")
    try:
        tree = ast.parse(body, mode="eval")
    except SyntaxError as exc:
        col = _char_col(body, exc.offset - 1) + lead + 1 if exc.offset else None
        raise ExpressionError(text, f"syntax error ({exc.msg}); expected {_EXPECTED}", col) from None
    except (RecursionError, MemoryError):
        raise ExpressionError(text, "expression is too deeply nested") from None
    walker = _Builder(text, body, lead, symbols)
    try:
        out = walker.build(tree.body)
    except RecursionError:
        raise ExpressionError(text, "expression is too deeply nested") from None
    return out


def parse_expressions(texts, symbols: Mapping[str, Any]) -> list:
    """Parse a string or a sequence of strings; always returns a list of scalar expressions."""
    if isinstance(texts, str):
        texts = [texts]
    return [parse_expression(t, symbols) for t in texts]


def _char_col(body: str, byte_offset: int) -> int:
    """0-based character column of a 0-based UTF-8 byte offset into ``body``."""
    return len(body.encode("utf-8")[: max(byte_offset, 0)].decode("utf-8", errors="ignore"))


def _suggest(name: str, candidates) -> str:
    close = difflib.get_close_matches(name, sorted(candidates), n=1, cutoff=0.6)
    return f" — did you mean '{close[0]}'?" if close else ""


class _Builder:
    def __init__(self, text: str, body: str, lead: int, symbols: Mapping[str, Any]):
        self.text, self.body, self.lead = text, body, lead
        self.symbols = symbols

    # -- errors -------------------------------------------------------------
    def fail(self, node: ast.AST | int, reason: str):
        """Raise for ``node`` (or a 0-based byte offset into the parsed body)."""
        offset = node if isinstance(node, int) else getattr(node, "col_offset", None)
        col = None if offset is None else _char_col(self.body, offset) + self.lead + 1
        raise ExpressionError(self.text, reason, col)

    def operator_offset(self, left: ast.AST, right: ast.AST) -> int:
        """Byte offset of the operator between two operands (ast does not record it)."""
        raw = self.body.encode("utf-8")
        i = getattr(left, "end_col_offset", None)
        if i is None:
            return left.col_offset
        while i < right.col_offset and raw[i:i + 1] in (b" ", b")"):
            i += 1
        return i

    def known_names(self):
        return set(self.symbols) | set(CONSTANTS)

    # -- nodes --------------------------------------------------------------
    def build(self, node: ast.AST) -> Any:
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                self.fail(node, f"{type(v).__name__} literal {v!r} is not allowed; expected a number")
            return ca.DM(float(v))
        if isinstance(node, ast.Name):
            return self.scalar(node, node.id, self.lookup(node))
        if isinstance(node, ast.Subscript):
            return self.subscript(node)
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                hint = "; use '**' for powers" if isinstance(node.op, ast.BitXor) else ""
                self.fail(self.operator_offset(node.left, node.right),
                          f"operator '{_op_symbol(node.op)}' is not allowed{hint}; "
                                "expected + - * / **")
            return op(self.build(node.left), self.build(node.right))
        if isinstance(node, ast.UnaryOp):
            arg = self.build(node.operand)
            if isinstance(node.op, ast.USub):
                return -arg
            if isinstance(node.op, ast.UAdd):
                return arg
            if isinstance(node.op, ast.Not):
                return ca.logic_not(arg)
            self.fail(node, f"operator '{_op_symbol(node.op)}' is not allowed; expected unary - or not")
        if isinstance(node, ast.Compare):
            left = self.build(node.left)
            out = None
            left_node = node.left
            for op, right_node in zip(node.ops, node.comparators):
                fn = _CMPOPS.get(type(op))
                if fn is None:
                    self.fail(self.operator_offset(left_node, right_node), f"comparison '{_op_symbol(op)}' is not allowed; "
                                    "expected < <= > >= == !=")
                right = self.build(right_node)
                term = fn(left, right)
                out = term if out is None else ca.logic_and(out, term)
                left, left_node = right, right_node
            return out
        if isinstance(node, ast.BoolOp):
            fn = ca.logic_and if isinstance(node.op, ast.And) else ca.logic_or
            vals = [self.build(v) for v in node.values]
            out = vals[0]
            for v in vals[1:]:
                out = fn(out, v)
            return out
        if isinstance(node, ast.Call):
            return self.call(node)
        if isinstance(node, ast.IfExp):
            self.fail(node, "'a if c else b' is not allowed; use if_else(c, a, b)")
        if isinstance(node, ast.Attribute):
            self.fail(node, f"attribute access '.{node.attr}' is not allowed; expected {_EXPECTED}")
        self.fail(node, f"{_describe(node)} is not allowed; expected {_EXPECTED}")

    def lookup(self, node: ast.Name) -> Any:
        name = node.id
        if name in self.symbols:
            return self.symbols[name]
        if name in CONSTANTS:
            return ca.DM(CONSTANTS[name])
        if name in FUNCTIONS:
            self.fail(node, f"'{name}' is a function; call it as {name}(...)")
        self.fail(node, f"unknown name '{name}'{_suggest(name, self.known_names())}")

    def scalar(self, node: ast.AST, name: str, value: Any) -> Any:
        value = _as_casadi(value)
        if value.numel() != 1:
            n = value.numel()
            self.fail(node, f"'{name}' has {n} elements; index it as {name}[0] ... {name}[{n - 1}]")
        return value

    def subscript(self, node: ast.Subscript) -> Any:
        if not isinstance(node.value, ast.Name):
            self.fail(node, "only names can be indexed, as in x[0]")
        name = node.value.id
        value = _as_casadi(self.lookup(node.value))
        index = node.slice
        if isinstance(index, ast.Index):  # pragma: no cover - Python < 3.9
            index = index.value
        i = _const_int(index)
        if i is None:
            self.fail(index, f"index of '{name}' must be a constant integer, as in {name}[0]")
        n = value.numel()
        if not -n <= i < n:
            self.fail(index, f"index {i} out of range for '{name}' with {n} element{'s' * (n != 1)} "
                             f"(expected 0 ... {n - 1})")
        return value[i % n]

    def call(self, node: ast.Call) -> Any:
        if not isinstance(node.func, ast.Name):
            if isinstance(node.func, ast.Attribute):
                self.fail(node.func, f"attribute access '.{node.func.attr}' is not allowed; "
                                     "expected a function name such as sin")
            self.fail(node, "only named functions can be called, e.g. sin(x)")
        name = node.func.id
        spec = FUNCTIONS.get(name)
        if spec is None:
            if name in self.symbols:
                self.fail(node.func, f"'{name}' is a signal, not a function")
            self.fail(node.func, f"unknown function '{name}'{_suggest(name, FUNCTIONS)} "
                                 f"(expected one of {', '.join(sorted(FUNCTIONS))})")
        if node.keywords:
            self.fail(node.keywords[0], f"keyword arguments are not allowed in {name}(...)")
        if any(isinstance(a, ast.Starred) for a in node.args):
            self.fail(node, f"'*' arguments are not allowed in {name}(...)")
        lo, hi, fn = spec
        n = len(node.args)
        if n < lo or (hi is not None and n > hi):
            want = f"{lo}" if lo == hi else (f"at least {lo}" if hi is None else f"{lo} to {hi}")
            self.fail(node, f"{name}() takes {want} argument{'s' * (want != '1')}, got {n}")
        return fn(*[self.build(a) for a in node.args])


def _as_casadi(value: Any) -> Any:
    if isinstance(value, (ca.SX, ca.DM, ca.MX)):
        return value
    return ca.DM(value)


def _const_int(node: ast.AST) -> int | None:
    sign = 1
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        sign, node = -1, node.operand
    if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
        return sign * node.value
    return None


_OP_SYMBOLS = {
    ast.BitXor: "^", ast.BitAnd: "&", ast.BitOr: "|", ast.FloorDiv: "//", ast.Mod: "%",
    ast.LShift: "<<", ast.RShift: ">>", ast.MatMult: "@", ast.Invert: "~", ast.Is: "is",
    ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in",
}


def _op_symbol(op: ast.AST) -> str:
    return _OP_SYMBOLS.get(type(op), type(op).__name__)


def _describe(node: ast.AST) -> str:
    names = {
        ast.Lambda: "lambda", ast.List: "a list", ast.Tuple: "a tuple", ast.Dict: "a dict",
        ast.Set: "a set", ast.ListComp: "a comprehension", ast.SetComp: "a comprehension",
        ast.DictComp: "a comprehension", ast.GeneratorExp: "a generator", ast.Starred: "'*'",
        ast.JoinedStr: "an f-string", ast.NamedExpr: "':='", ast.Await: "await",
        ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "a slice",
    }
    return names.get(type(node), f"'{type(node).__name__}'")
