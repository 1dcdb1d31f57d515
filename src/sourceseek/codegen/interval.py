"""The interval bridge: SymPy expressions to outward-rounded interval arithmetic.

:func:`interval_function` walks a SymPy expression tree (after common
subexpression elimination) and builds a small program of operations of
:mod:`sourceseek.numeric.interval` (exact-endpoint intervals rounded outward with
python-flint's arb; see that module for the arithmetic and for why arb rather
than ``mpmath.iv``). It never goes through strings or ``eval``. The generated
callable maps intervals to intervals: for every point of the input box at
which the expression is defined, its value lies in the output interval. This
enclosure property is what the certifier (:mod:`sourceseek.numeric.certify`) relies
on.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any, TypeAlias

import sympy as sp
from flint import arb, ctx

from sourceseek.numeric.interval import (
    NAN,
    Interval,
    _from_ball,
    ball,
    exact_ball,
    iabs,
    iacos,
    iadd,
    iasin,
    iatan,
    iatan2,
    icos,
    icosh,
    iexp,
    ilog,
    imul,
    ipowi,
    ipowq,
    irecip,
    isign,
    isin,
    isinh,
    isqrt,
    itan,
    itanh,
    working_precision,
)
from sourceseek.symbolic.exprparse import as_expr

__all__ = [
    "NAN",
    "Interval",
    "IntervalFunction",
    "ball",
    "exact_ball",
    "interval_function",
    "working_precision",
]

_UNARY: dict[type, Callable[[Interval], Interval]] = {
    sp.sin: isin,
    sp.cos: icos,
    sp.tan: itan,
    sp.exp: iexp,
    sp.log: ilog,
    sp.sinh: isinh,
    sp.cosh: icosh,
    sp.tanh: itanh,
    sp.atan: iatan,
    sp.asin: iasin,
    sp.acos: iacos,
    sp.Abs: iabs,
    sp.sign: isign,
}


class IntervalFunction:
    """A compiled SymPy expression list evaluated in interval arithmetic.

    Call it with one :class:`Interval` (or number, or arb ball) per argument,
    in :attr:`args` order; it returns a list with one :class:`Interval` per
    expression. :meth:`at_point` evaluates at an exact point at a chosen
    precision, :meth:`on_box` on a box given by its corners.

    Attributes
    ----------
    args : tuple of str
        Argument names, in order.
    n_out : int
        Number of outputs.
    """

    def __init__(self, program: list, n_args: int, outputs: list[int], args: tuple[str, ...],
                 constants: list[object]):
        self._program = program
        self._n_args = n_args
        self._outputs = outputs
        self._constants = constants
        self._const_cache: dict[int, list[Interval]] = {}
        self.args = args
        self.n_out = len(outputs)

    def _consts(self) -> list[Interval]:
        prec = ctx.prec
        vals = self._const_cache.get(prec)
        if vals is None:
            vals = [_make_constant(c) for c in self._constants]
            self._const_cache[prec] = vals
        return vals

    def __call__(self, *xs: object) -> list[Interval]:
        """Evaluate on intervals (one per argument); returns one interval per output."""
        if len(xs) != self._n_args:
            raise TypeError(f"expected {self._n_args} arguments ({', '.join(self.args)})")
        regs: list[Interval] = [Interval.of(x) for x in xs]
        regs.extend(self._consts())
        for fn, idx in self._program:
            regs.append(fn(*[regs[i] for i in idx]))
        return [regs[i] for i in self._outputs]

    def at_point(self, values: Sequence[float | int | Fraction], precision: int = 256
                 ) -> list[Interval]:
        """Evaluate at an exact point (floats taken exactly) at `precision` bits.

        Parameters
        ----------
        values : sequence of float or int or Fraction
            One value per argument.
        precision : int
            Working precision in bits.

        Returns
        -------
        list of Interval
            Rigorous enclosures of the exact values.
        """
        with working_precision(precision):
            return self(*[exact_ball(v) for v in values])

    def on_box(self, lo: Sequence[float], hi: Sequence[float]) -> list[Interval]:
        """Evaluate on the box ``[lo[i], hi[i]]`` (float endpoints, taken exactly)."""
        return self(*[ball(a, b) for a, b in zip(lo, hi, strict=True)])


def _make_constant(c: object) -> Interval:
    if isinstance(c, Fraction):
        return Interval.of(c)
    if c == "pi":
        return _from_ball(arb.pi())
    if c == "E":
        return _from_ball(arb.const_e())
    raise TypeError(f"unknown constant {c!r}")


#: A node of the compiled graph: ``("arg", i)``, ``("const", i)`` or
#: ``("op", fn, [child nodes])``.
_Node: TypeAlias = tuple[Any, ...]


class _Compiler:
    def __init__(self, args: Sequence[sp.Symbol]):
        self.index: dict[sp.Basic, int] = {a: i for i, a in enumerate(args)}
        self.n_args = len(args)
        self.constants: list[tuple[sp.Basic, object]] = []

    # Registers: [args..., constants..., program results...]; constants are
    # collected first, so programs are assembled after the walk.
    def walk(self, expr: sp.Basic, env: dict[sp.Basic, _Node]) -> _Node:
        if expr in env:
            return env[expr]
        node: _Node
        if expr in self.index:
            node = ("arg", self.index[expr])
        elif expr.is_Rational:
            node = self._const(expr, Fraction(int(expr.p), int(expr.q)))
        elif expr.is_Float:
            node = self._const(expr, Fraction(sp.Rational(expr).p, sp.Rational(expr).q))
        elif expr is sp.pi:
            node = self._const(expr, "pi")
        elif expr is sp.E:
            node = self._const(expr, "E")
        elif expr.is_Symbol:
            raise KeyError(f"no interval value for symbol {expr}")
        elif isinstance(expr, sp.Add):
            node = ("op", iadd, [self.walk(a, env) for a in expr.args])
        elif isinstance(expr, sp.Mul):
            node = self._mul(expr, env)
        elif isinstance(expr, sp.Pow):
            node = self._pow(expr, env)
        elif type(expr) in _UNARY:
            node = ("op", _UNARY[type(expr)], [self.walk(expr.args[0], env)])
        elif isinstance(expr, sp.atan2):
            node = ("op", iatan2,
                    [self.walk(expr.args[0], env), self.walk(expr.args[1], env)])
        else:
            raise TypeError(f"cannot translate {type(expr).__name__} to interval arithmetic: "
                            f"{expr}")
        env[expr] = node
        return node

    def _const(self, expr: sp.Basic, value: object) -> _Node:
        self.constants.append((expr, value))
        return ("const", len(self.constants) - 1)

    def _mul(self, expr: sp.Mul, env: dict[sp.Basic, _Node]) -> _Node:
        num: list[_Node] = []
        den: list[_Node] = []
        for a in expr.args:
            if isinstance(a, sp.Pow) and a.exp.is_Integer and a.exp < 0:
                den.append(self.walk(a.base ** (-a.exp), env))
            else:
                num.append(self.walk(a, env))
        if not num:
            num.append(self.walk(sp.Integer(1), env))
        node = ("op", imul, num) if len(num) > 1 else num[0]
        if den:
            dnode = ("op", imul, den) if len(den) > 1 else den[0]
            node = ("op", imul, [node, ("op", irecip, [dnode])])
        return node

    def _pow(self, expr: sp.Pow, env: dict[sp.Basic, _Node]) -> _Node:
        base, ex = expr.base, expr.exp
        b = self.walk(base, env)
        if ex.is_Integer:
            n = int(ex)
            return ("op", lambda x, n=n: ipowi(x, n), [b])
        if ex.is_Rational:
            q = Fraction(int(ex.p), int(ex.q))
            if q == Fraction(1, 2):
                return ("op", isqrt, [b])
            return ("op", lambda x, q=q: ipowq(x, q), [b])
        # b**e = exp(e log b) on b > 0
        e = self.walk(ex, env)
        log_b = ("op", _UNARY[sp.log], [b])
        return ("op", _UNARY[sp.exp], [("op", imul, [e, log_b])])

    def assemble(self, roots: list[_Node]) -> tuple[list, list[int]]:
        """Linearize the node graph into a register program."""
        base = self.n_args + len(self.constants)
        reg_of: dict[int, int] = {}
        program: list = []

        def emit(node) -> int:
            kind = node[0]
            if kind == "arg":
                return node[1]
            if kind == "const":
                return self.n_args + node[1]
            key = id(node)
            if key in reg_of:
                return reg_of[key]
            idx = [emit(c) for c in node[2]]
            program.append((node[1], idx))
            reg_of[key] = base + len(program) - 1
            return reg_of[key]

        outputs = [emit(r) for r in roots]
        return program, outputs


def interval_function(exprs: Sequence[sp.Expr] | sp.Expr, args: Sequence[sp.Symbol]
                      ) -> IntervalFunction:
    """Compile SymPy expressions into an interval function of `args`.

    Parameters
    ----------
    exprs : sympy.Expr or sequence of sympy.Expr
        What to compute; every free symbol must be in `args`.
    args : sequence of sympy.Symbol
        The arguments of the generated function, in order.

    Returns
    -------
    IntervalFunction
        ``f(*intervals) -> list of intervals``, one per expression.

    Raises
    ------
    KeyError
        A free symbol that is not an argument.
    TypeError
        A function the interval arithmetic does not support.
    """
    if isinstance(exprs, sp.Basic):
        exprs = [exprs]
    exprs = [as_expr(e) for e in exprs]
    reps, reduced = sp.cse(exprs, optimizations="basic")
    comp = _Compiler(args)
    env: dict[sp.Basic, _Node] = {}
    for sym, sub in reps:
        env[sym] = comp.walk(sub, env)
    roots = [comp.walk(e, env) for e in reduced]
    program, outputs = comp.assemble(roots)
    return IntervalFunction(program, len(args), outputs, tuple(str(a) for a in args),
                            [c for _, c in comp.constants])
