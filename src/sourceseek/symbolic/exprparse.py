"""A whitelist parser for user-given potential fields ``J(z1, z2)``.

User text is **parsed, never evaluated**: it is checked character by character,
parsed into a Python syntax tree (:func:`ast.parse`, which builds a tree and
runs nothing), and every node of the tree is checked against a whitelist
before a SymPy expression is built from it node by node. Neither ``eval``,
``exec``, ``sympify`` of raw text, nor anything else that can run code ever
sees the text. Anything outside the whitelist is refused with a message naming
the refused token and its column.

Accepted: decimal numbers, the coordinates ``z1`` and ``z2``, the named
parameters of the quadratic map (``c1``, ``c2``, ``J_star``, ``z1_star``,
``z2_star``), the constants ``pi`` and ``E``, the operators ``+ - * / **`` and
parentheses, and the functions in :data:`FUNCTIONS`.

Size limits are enforced *before* any symbolic work, so that no input can make
the symbolic engine or the memory blow up: at most :data:`MAX_CHARS`
characters, :data:`MAX_NODES` syntax nodes, nesting depth :data:`MAX_DEPTH`,
exponents that are numbers of magnitude at most :data:`MAX_EXPONENT`, and a
polynomial-degree bound of :data:`MAX_DEGREE`.
"""

from __future__ import annotations

import ast
import math
from fractions import Fraction

import sympy as sp

from sourceseek.core.errors import ExpressionError
from sourceseek.core.params import FIELD_PARAMETERS
from sourceseek.symbolic import symbols as S

__all__ = [
    "CONSTANTS",
    "as_expr",
    "FUNCTIONS",
    "MAX_CHARS",
    "MAX_DEGREE",
    "MAX_DEPTH",
    "MAX_EXPONENT",
    "MAX_MAGNITUDE",
    "MAX_NODES",
    "VARIABLES",
    "parse_expression",
]

MAX_CHARS = 500
MAX_NODES = 400
MAX_DEPTH = 200
MAX_EXPONENT = 32
MAX_DEGREE = 64
MAX_LITERAL = 1e15
#: Decimal orders of magnitude any number the expression computes may span (|log10| bound):
#: ``(9**32)**32`` is refused before the power is formed, not after hours of big-integer work.
MAX_MAGNITUDE = 300

#: Names a field expression may use, and the symbols they stand for.
#: The position (eq:unicycle_model) and the parameters of the quadratic map
#: ([1] eq:quadratic_J, :data:`sourceseek.core.params.FIELD_PARAMETERS`).
VARIABLES: dict[str, sp.Symbol] = {
    "z1": S.z1,
    "z2": S.z2,
    **{name: S.by_name(name) for name in FIELD_PARAMETERS},
}
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "E": sp.E}
#: Elementary functions a field expression may call (one argument each).
FUNCTIONS: dict[str, type[sp.Function] | sp.FunctionClass] = {
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "exp": sp.exp,
    "log": sp.log,
    "sqrt": sp.sqrt,
    "sinh": sp.sinh,
    "cosh": sp.cosh,
    "tanh": sp.tanh,
    "atan": sp.atan,
    "abs": sp.Abs,
}

_ALLOWED_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_+-*/(). ,\t")
_CHAR_HINTS = {
    "^": "write powers with **",
    ";": "one expression only",
    "`": "backticks are not allowed",
    "'": "strings are not allowed",
    '"': "strings are not allowed",
    "=": "an expression, not an assignment or comparison",
    "<": "comparisons are not allowed",
    ">": "comparisons are not allowed",
    ":": "lambdas, slices and annotations are not allowed",
    "[": "indexing and lists are not allowed",
    "]": "indexing and lists are not allowed",
    "{": "sets and dictionaries are not allowed",
    "}": "sets and dictionaries are not allowed",
    "@": "matrix products and decorators are not allowed",
    "%": "the modulo operator is not allowed",
    "&": "bitwise operators are not allowed",
    "|": "bitwise operators are not allowed",
    "~": "bitwise operators are not allowed",
    "!": "not an operator here",
    "\\": "backslashes are not allowed",
    "#": "comments are not allowed",
    "$": "not an operator here",
    "?": "not an operator here",
}
_NODE_NAMES = {
    ast.Attribute: "attribute access",
    ast.Lambda: "lambda",
    ast.Subscript: "indexing",
    ast.Compare: "comparison",
    ast.BoolOp: "boolean operator",
    ast.IfExp: "conditional expression",
    ast.ListComp: "comprehension",
    ast.GeneratorExp: "comprehension",
    ast.Starred: "starred argument",
    ast.NamedExpr: "assignment expression",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.JoinedStr: "f-string",
    ast.Tuple: "tuple",
    ast.List: "list",
    ast.Dict: "dictionary",
    ast.Set: "set",
}


def _refuse(text: str, node: ast.AST | None, what: str, why: str) -> ExpressionError:
    col = getattr(node, "col_offset", None)
    where = f" at column {col + 1}" if col is not None else ""
    return ExpressionError(f"refused token {what!r}{where}: {why}")


def _token(text: str, node: ast.AST) -> str:
    seg = ast.get_source_segment(text, node)
    if seg is None:
        return type(node).__name__
    return seg if len(seg) <= 40 else seg[:37] + "..."


class _Builder:
    """Walk a checked syntax tree and build the SymPy expression."""

    def __init__(self, text: str, variables: dict[str, sp.Symbol]):
        self.text = text
        self.variables = variables
        self.nodes = 0

    def build(self, node: ast.AST, depth: int) -> tuple[sp.Expr, int]:
        """Return (expression, degree bound) for `node`."""
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise ExpressionError(f"expression too large: more than {MAX_NODES} syntax nodes")
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression nested too deeply: more than {MAX_DEPTH} levels")
        if isinstance(node, ast.Expression):
            return self.build(node.body, depth + 1)
        if isinstance(node, ast.Constant):
            return self._number(node), 0
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, (ast.USub, ast.UAdd)):
                x, deg = self.build(node.operand, depth + 1)
                return (-x if isinstance(node.op, ast.USub) else x), deg
            raise _refuse(self.text, node, _token(self.text, node), "operator not allowed")
        if isinstance(node, ast.BinOp):
            return self._binop(node, depth)
        if isinstance(node, ast.Call):
            return self._call(node, depth)
        what = _NODE_NAMES.get(type(node), type(node).__name__)
        raise _refuse(self.text, node, _token(self.text, node), f"{what} is not allowed")

    def _number(self, node: ast.Constant) -> sp.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _refuse(self.text, node, _token(self.text, node), "only real numbers allowed")
        literal = ast.get_source_segment(self.text, node) or repr(value)
        if literal[:2].lower() in ("0x", "0o", "0b") or "_" in literal:
            raise _refuse(self.text, node, literal,
                          "only decimal numbers are allowed (like 16, 1.5 or 2e-3), as in --set")
        if len(literal) > 30 or abs(float(value)) > MAX_LITERAL:
            raise _refuse(self.text, node, literal, f"numbers are limited to {MAX_LITERAL:g}")
        frac = Fraction(literal) if not isinstance(value, int) else Fraction(value)
        return sp.Rational(frac.numerator, frac.denominator)

    def _name(self, node: ast.Name) -> tuple[sp.Expr, int]:
        name = node.id
        if "__" in name:
            raise _refuse(self.text, node, name, "names with double underscores are not allowed")
        if name in self.variables:
            return self.variables[name], 1 if name in ("z1", "z2") else 0
        if name in CONSTANTS:
            return CONSTANTS[name], 0
        if name in FUNCTIONS:
            raise _refuse(self.text, node, name, "a function must be called, e.g. sin(z1)")
        allowed = ", ".join([*self.variables, *CONSTANTS])
        raise _refuse(self.text, node, name, f"unknown name (allowed: {allowed})")

    def _binop(self, node: ast.BinOp, depth: int) -> tuple[sp.Expr, int]:
        if isinstance(node.op, ast.Pow):
            return self._pow(node, depth)
        ops = {ast.Add: sp.Add, ast.Sub: None, ast.Mult: sp.Mul, ast.Div: None}
        if type(node.op) not in ops:
            raise _refuse(self.text, node, _token(self.text, node), "operator not allowed")
        x, dx = self.build(node.left, depth + 1)
        y, dy = self.build(node.right, depth + 1)
        if isinstance(node.op, ast.Add):
            return x + y, max(dx, dy)
        if isinstance(node.op, ast.Sub):
            return x - y, max(dx, dy)
        if isinstance(node.op, ast.Mult):
            return self._degree_checked(x * y, dx + dy)
        if y == 0:
            raise _refuse(self.text, node, _token(self.text, node), "division by zero")
        return self._degree_checked(x / y, dx + dy)

    def _pow(self, node: ast.BinOp, depth: int) -> tuple[sp.Expr, int]:
        base, dbase = self.build(node.left, depth + 1)
        expo, dexp = self.build(node.right, depth + 1)
        if expo.free_symbols:
            raise _refuse(
                self.text, node.right, _token(self.text, node.right), "exponents must be numbers"
            )
        if not expo.is_real or not expo.is_number:
            raise _refuse(
                self.text, node.right, _token(self.text, node.right), "exponents must be real"
            )
        if abs(float(expo)) > MAX_EXPONENT:
            raise _refuse(
                self.text,
                node.right,
                _token(self.text, node.right),
                f"exponent exceeds the limit {MAX_EXPONENT}",
            )
        if base == 0 and float(expo) <= 0:
            raise _refuse(self.text, node, _token(self.text, node), "0 to a non-positive power")
        if base.is_number and base != 0:
            lb = _log10_abs(base)
            if lb is None or abs(float(expo)) * abs(lb) > MAX_MAGNITUDE:
                raise _refuse(
                    self.text,
                    node,
                    _token(self.text, node),
                    f"the number this power makes exceeds 10^{MAX_MAGNITUDE} in magnitude",
                )
        power = sp.Pow(base, expo)
        if base.is_number and not sp.Abs(power).is_finite:
            raise _refuse(self.text, node, _token(self.text, node), "not a finite number")
        degree = dbase * max(1, int(abs(float(expo)) + 0.999))
        return self._degree_checked(power, degree)

    def _degree_checked(self, x: sp.Expr, degree: int) -> tuple[sp.Expr, int]:
        if degree > MAX_DEGREE:
            raise ExpressionError(f"expression degree exceeds the limit {MAX_DEGREE}")
        if x.is_number and (x.has(sp.zoo, sp.oo, -sp.oo, sp.nan)):
            raise ExpressionError("expression is not a finite number")
        for c in ([x] if x.is_number else x.atoms(sp.Number)):
            lc = _log10_abs(c) if c != 0 else 0.0
            if lc is None or abs(lc) > MAX_MAGNITUDE:
                raise ExpressionError(
                    f"a number in the expression exceeds 10^{MAX_MAGNITUDE} in magnitude"
                )
        return x, degree

    def _call(self, node: ast.Call, depth: int) -> tuple[sp.Expr, int]:
        if not isinstance(node.func, ast.Name):
            raise _refuse(
                self.text, node.func, _token(self.text, node.func), "only named functions"
            )
        name = node.func.id
        if "__" in name:
            raise _refuse(self.text, node.func, name,
                          "names with double underscores are not allowed")
        if name not in FUNCTIONS:
            raise _refuse(
                self.text, node.func, name, f"unknown function (allowed: {', '.join(FUNCTIONS)})"
            )
        if node.keywords or len(node.args) != 1:
            raise _refuse(self.text, node, _token(self.text, node), f"{name} takes one argument")
        x, deg = self.build(node.args[0], depth + 1)
        return self._degree_checked(FUNCTIONS[name](x), deg)


def parse_expression(text: str, *, variables: dict[str, sp.Symbol] | None = None) -> sp.Expr:
    """Parse a potential field ``J(z1, z2)`` from user text, safely.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"-z1**2-(z2-z1**2)**2"``.
    variables : dict of str to sympy.Symbol, optional
        Names allowed besides the constants (default: :data:`VARIABLES`).

    Returns
    -------
    sympy.Expr
        The expression, built node by node from the checked syntax tree.

    Raises
    ------
    ExpressionError
        If the text is empty, too large, not a formula, or holds anything
        outside the whitelist; the message names the refused token.

    Examples
    --------
    >>> parse_expression("-z1**2 - z2**2")
    -z1**2 - z2**2
    """
    if not isinstance(text, str):
        raise ExpressionError("the expression must be text")
    if len(text) > MAX_CHARS:
        raise ExpressionError(f"expression too long: {len(text)} characters (limit {MAX_CHARS})")
    if not text.strip():
        raise ExpressionError("empty expression")
    for i, ch in enumerate(text):
        if ch not in _ALLOWED_CHARS:
            hint = _CHAR_HINTS.get(ch, "character not allowed")
            raise ExpressionError(f"refused character {ch!r} at column {i + 1}: {hint}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        raise ExpressionError(f"not a formula{col}: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError("expression nested too deeply to parse") from None
    builder = _Builder(text.strip(), dict(VARIABLES if variables is None else variables))
    expr, _ = builder.build(tree, 0)
    _check_canonical(expr)
    return expr


def _check_canonical(expr: sp.Expr) -> None:
    """Limits checked on the expression SymPy made, after its own folding.

    SymPy folds while it builds (``exp(690)*exp(690)`` becomes ``exp(1380)``), so the
    bounds on numbers are checked again on every constant subexpression of the final
    expression; and a field must be real: a subexpression that SymPy knows to be
    non-real for every real ``z1, z2`` (``log(-1)``, ``(-1)**0.5``,
    ``sqrt(-z1**2 - 1)``) is refused.

    Raises
    ------
    ExpressionError
        If a constant exceeds 10^MAX_MAGNITUDE in magnitude, or the expression is
        complex-valued.
    """
    for node in sp.preorder_traversal(expr):
        if not isinstance(node, sp.Expr):
            continue
        if node.is_extended_real is False:
            raise ExpressionError(
                f"the field is complex-valued: {sp.sstr(node)} is not real for real z1, z2 "
                "(a potential field J must be real)")
        if node.is_number and not node.is_Rational and node != 0:
            lc = _log10_abs(node)
            if lc is None or abs(lc) > MAX_MAGNITUDE:
                raise ExpressionError(
                    f"a number in the expression exceeds 10^{MAX_MAGNITUDE} in magnitude "
                    f"({sp.sstr(node)[:40]})")


def as_expr(value) -> sp.Basic:
    """A SymPy object for `value`, which must already be one (or a number), never text.

    Internal code converts numbers and expressions with this instead of
    ``sympify``, so that no text can reach SymPy's own parser: text from a user
    goes through :func:`parse_expression`.

    Parameters
    ----------
    value : sympy.Basic, int, float or fractions.Fraction
        The value.

    Returns
    -------
    sympy.Basic

    Raises
    ------
    TypeError
        If `value` is text (or anything else that is not a number or a SymPy object).
    """
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, bool) or isinstance(value, str):
        raise TypeError("text must go through parse_expression, never sympify")
    if isinstance(value, int):
        return sp.Integer(value)
    if isinstance(value, Fraction):
        return sp.Rational(value.numerator, value.denominator)
    if isinstance(value, float):
        return sp.Float(value)
    import numpy as np

    if isinstance(value, np.generic):
        return as_expr(value.item())
    raise TypeError(f"not a number or a SymPy object: {type(value).__name__}")


def _log10_abs(x: sp.Expr) -> float | None:
    """log10 of |x| for a non-zero number, computed without forming huge floats (None: unknown)."""
    if x.is_Rational:
        return math.log10(abs(int(x.p))) - math.log10(int(x.q))
    try:
        v = float(sp.log(sp.Abs(x), 10).evalf(15))
    except (TypeError, ValueError, OverflowError):
        return None
    return v if math.isfinite(v) else None
