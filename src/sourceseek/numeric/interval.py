"""Outward-rounded interval arithmetic on exact endpoints, computed with arb.

The numeric kernel of certification (no SymPy). An :class:`Interval` has
*exact* endpoints; each operation computes its lower endpoint and its upper
endpoint in python-flint's ``arb`` ball arithmetic and keeps the ball's lower
(respectively upper) bound, so every result is rounded outward.

Endpoint arithmetic, rather than arb's midpoint-radius balls themselves, is
used because a ball's radius carries only 30 bits: the hull of [0, x] as a
ball has a lower bound slightly below 0, and a claim that touches zero
(dV/dt = -k1 <grad J, v>^2 <= 0) could never be proved. With endpoints, even
powers are never negative, ``[1, 3]**2 = [1, 9]`` and ``0 * x = 0`` exactly.
Endpoints may be infinite (``1/[0, 1] = [1, inf]``): an enclosure holds at every
point of the box where the expression is defined. Undefined combinations
(``inf - inf``, ``0 * inf``, a pole inside the box, a logarithm of a box
reaching 0) give NaN, which stays NaN and never proves anything. Comparisons
are *certain*: ``x > 0`` is True only if every point of ``x`` is > 0.

Why arb (python-flint) and not ``mpmath.iv``
--------------------------------------------
* **Rigour.** Arb rounds every operation and every elementary function outward,
  with documented containment guarantees (Johansson, "Arb: efficient
  arbitrary-precision midpoint-radius interval arithmetic", IEEE Trans.
  Comput. 66, 2017); its transcendental functions come with proved error
  bounds, whereas ``mpmath.iv`` implements several functions without such a
  guarantee.
* **Speed.** Arb is C; one operation costs about 0.1 us from Python, an
  ``mpmath.iv`` operation (pure-Python ``mpf`` pairs) several microseconds, so a
  branch-and-bound over tens of thousands of boxes stays within seconds.
* **Precision on demand.** The same program evaluates a witness point at 256
  bits (:func:`working_precision`), which is how a counterexample is confirmed.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from fractions import Fraction
from functools import reduce
from typing import TypeAlias, cast

from flint import arb, ctx, fmpq

__all__ = [
    "NAN",
    "Interval",
    "ball",
    "exact_ball",
    "iabs",
    "iacos",
    "iadd",
    "iasin",
    "iatan",
    "iatan2",
    "icos",
    "icosh",
    "iexp",
    "ilog",
    "imul",
    "ineg",
    "ipowi",
    "ipowq",
    "irecip",
    "isign",
    "isin",
    "isinh",
    "isqrt",
    "itan",
    "itanh",
    "working_precision",
]


@contextmanager
def working_precision(bits: int) -> Iterator[None]:
    """Evaluate arb operations at `bits` bits inside the ``with`` block.

    Parameters
    ----------
    bits : int
        Working precision (53 is IEEE double).
    """
    old = ctx.prec
    ctx.prec = int(bits)
    try:
        yield
    finally:
        ctx.prec = old


class Interval:
    """A closed interval [lo, hi] with exact arb endpoints (or NaN: undefined).

    Endpoints are exact binary numbers; every operation rounds its lower
    endpoint down and its upper endpoint up (by evaluating the endpoint
    formula in arb and taking the ball's lower or upper bound). Comparisons
    are *certain*: ``x > 0`` is True only if every point of ``x`` is > 0.

    Parameters
    ----------
    lo, hi : flint.arb or None
        Exact endpoints, ``lo <= hi``; both None for the NaN interval.

    Notes
    -----
    Invariant: ``lo is None`` exactly when ``hi is None``. The
    ``assert ... is not None`` lines below only tell the type checker so;
    they never fire on an interval that keeps the invariant.
    """

    __slots__ = ("hi", "lo")

    def __init__(self, lo: arb | None, hi: arb | None):
        self.lo = lo
        self.hi = hi

    # --- conversions ----------------------------------------------------------
    @staticmethod
    def of(x: object) -> Interval:
        """Coerce a number, a ball or an interval to an interval."""
        if isinstance(x, Interval):
            return x
        if isinstance(x, arb):
            return _from_ball(x)
        if isinstance(x, Fraction):
            return _from_ball(arb(fmpq(x.numerator, x.denominator)))
        if isinstance(x, (int, float)):
            if isinstance(x, float) and not math.isfinite(x):
                return NAN
            a = arb(x)
            return Interval(a, a)
        raise TypeError(f"cannot make an interval of {type(x).__name__}")

    def to_ball(self) -> arb:
        """A ball containing the interval (NaN ball for NaN)."""
        if self.lo is None:
            return arb.nan()
        assert self.hi is not None
        return self.lo if self.lo == self.hi else arb.union(self.lo, self.hi)

    # --- queries --------------------------------------------------------------
    def lower(self) -> arb:
        """The lower endpoint (exact; NaN ball if undefined)."""
        return self.lo if self.lo is not None else arb.nan()

    def upper(self) -> arb:
        """The upper endpoint (exact; NaN ball if undefined)."""
        return self.hi if self.hi is not None else arb.nan()

    def mid(self) -> arb:
        """The midpoint (a tight ball)."""
        if self.lo is None:
            return arb.nan()
        assert self.hi is not None
        return (self.lo + self.hi) / 2

    def is_finite(self) -> bool:
        """Whether both endpoints are finite numbers."""
        if self.lo is None:
            return False
        assert self.hi is not None
        return self.lo.is_finite() and self.hi.is_finite()

    def is_nan(self) -> bool:
        """Whether the interval is undefined (NaN)."""
        return self.lo is None

    def is_exact(self) -> bool:
        """Whether the interval is a single point."""
        return self.lo is not None and self.lo == self.hi

    def is_zero(self) -> bool:
        """Whether the interval is exactly {0}."""
        return self.lo is not None and self.lo == 0 and self.hi == 0

    def contains(self, x: object) -> bool:
        """Whether `x` (a number or interval) may lie in the interval (True for NaN)."""
        if self.lo is None:
            return True
        o = Interval.of(x)
        assert self.hi is not None
        # A NaN `x` raises TypeError here (arb <= None), as it always has.
        return bool(self.lo <= cast(arb, o.lo) and cast(arb, o.hi) <= self.hi)

    def overlaps(self, other: Interval) -> bool:
        """Whether the two intervals meet."""
        if self.lo is None or other.lo is None:
            return True
        assert self.hi is not None and other.hi is not None
        return bool(self.lo <= other.hi and other.lo <= self.hi)

    def intersection(self, other: Interval) -> Interval:
        """The intersection (assumes the intervals overlap)."""
        if self.lo is None:
            return other
        if other.lo is None:
            return self
        assert self.hi is not None and other.hi is not None
        lo = self.lo if self.lo >= other.lo else other.lo
        hi = self.hi if self.hi <= other.hi else other.hi
        return Interval(lo, hi)

    def __gt__(self, x: IntervalLike) -> bool:
        o = Interval.of(x)
        if self.lo is None or o.lo is None:
            return False
        assert o.hi is not None
        return bool(self.lo > o.hi)

    def __ge__(self, x: IntervalLike) -> bool:
        o = Interval.of(x)
        if self.lo is None or o.lo is None:
            return False
        assert o.hi is not None
        return bool(self.lo >= o.hi)

    def __lt__(self, x: IntervalLike) -> bool:
        o = Interval.of(x)
        if self.lo is None or o.lo is None:
            return False
        assert self.hi is not None
        return bool(self.hi < o.lo)

    def __le__(self, x: IntervalLike) -> bool:
        o = Interval.of(x)
        if self.lo is None or o.lo is None:
            return False
        assert self.hi is not None
        return bool(self.hi <= o.lo)

    __hash__ = None  # type: ignore[assignment]

    # --- arithmetic -----------------------------------------------------------
    def __add__(self, other: IntervalLike) -> Interval:
        return iadd(self, Interval.of(other))

    __radd__ = __add__

    def __neg__(self) -> Interval:
        return ineg(self)

    def __sub__(self, other: IntervalLike) -> Interval:
        return iadd(self, ineg(Interval.of(other)))

    def __rsub__(self, other: IntervalLike) -> Interval:
        return iadd(Interval.of(other), ineg(self))

    def __mul__(self, other: IntervalLike) -> Interval:
        return _mul2(self, Interval.of(other))

    __rmul__ = __mul__

    def __repr__(self) -> str:
        if self.lo is None:
            return "Interval(nan)"
        assert self.hi is not None
        return f"Interval([{float(self.lo)!r}, {float(self.hi)!r}])"


NAN = Interval(None, None)

#: What :meth:`Interval.of` (and so the arithmetic and comparisons) accepts.
IntervalLike: TypeAlias = Interval | arb | Fraction | float | int


def _from_ball(x: arb) -> Interval:
    if x.is_nan() or not x.is_finite():
        return NAN
    return Interval(x.lower(), x.upper())


def exact_ball(x: float | int | Fraction) -> Interval:
    """The interval of one number (a point when the number is a binary float or int).

    Parameters
    ----------
    x : float or int or fractions.Fraction
        A value; a float is taken as the binary number it is.

    Returns
    -------
    Interval
    """
    return Interval.of(x)


def ball(lo: float, hi: float) -> Interval:
    """The interval [lo, hi] (float endpoints, taken exactly).

    Parameters
    ----------
    lo, hi : float
        Endpoints, ``lo <= hi``.

    Returns
    -------
    Interval
    """
    a, b = arb(lo), arb(hi)
    return Interval(a, b)


def _ok(*xs: Interval) -> bool:
    """Whether no argument is NaN (infinite endpoints are allowed)."""
    return all(x.lo is not None for x in xs)


def _iv(lo_ball: arb, hi_ball: arb) -> Interval:
    """Interval from a ball enclosing the lower endpoint and one enclosing the upper."""
    if lo_ball.is_nan() or hi_ball.is_nan():
        return NAN
    lo, hi = lo_ball.lower(), hi_ball.upper()
    if lo.is_nan() or hi.is_nan() or lo > hi:
        return NAN
    return Interval(lo, hi)


def _add2(x: Interval, y: Interval) -> Interval:
    if not _ok(x, y):
        return NAN
    assert x.lo is not None and x.hi is not None and y.lo is not None and y.hi is not None
    return _iv(x.lo + y.lo, x.hi + y.hi)


def iadd(*xs: Interval) -> Interval:
    """Sum of intervals."""
    return reduce(_add2, xs)


def ineg(x: Interval) -> Interval:
    """Negation (exact)."""
    if not _ok(x):
        return NAN
    assert x.lo is not None and x.hi is not None
    return Interval(-x.hi, -x.lo)


def _mul2(x: Interval, y: Interval) -> Interval:
    if not _ok(x, y):
        return NAN
    a, b, c, d = x.lo, x.hi, y.lo, y.hi
    assert a is not None and b is not None and c is not None and d is not None
    if a >= 0:
        if c >= 0:
            return _iv(a * c, b * d)
        if d <= 0:
            return _iv(b * c, a * d)
        return _iv(b * c, b * d)
    if b <= 0:
        if c >= 0:
            return _iv(a * d, b * c)
        if d <= 0:
            return _iv(b * d, a * c)
        return _iv(a * d, a * c)
    if c >= 0:
        return _iv(a * d, b * d)
    if d <= 0:
        return _iv(b * c, a * c)
    p, q = a * d, b * c
    r, s = a * c, b * d
    lo = p if p.lower() <= q.lower() else q
    hi = r if r.upper() >= s.upper() else s
    return _iv(lo, hi)


def imul(*xs: Interval) -> Interval:
    """Product of intervals (by the signs of the endpoints)."""
    return reduce(_mul2, xs)


def irecip(x: Interval) -> Interval:
    """1/x; an endpoint at 0 gives an infinite endpoint, 0 inside gives NaN."""
    if not _ok(x):
        return NAN
    assert x.lo is not None and x.hi is not None
    if x.lo > 0 or x.hi < 0:
        return _iv(1 / x.hi, 1 / x.lo)
    if x.lo == 0 and x.hi > 0:
        return _iv(1 / x.hi, arb.pos_inf())
    if x.hi == 0 and x.lo < 0:
        return _iv(arb.neg_inf(), 1 / x.lo)
    return NAN


def _abs_ends(x: Interval) -> tuple[arb, arb]:
    assert x.lo is not None and x.hi is not None  # called on non-NaN x only
    if x.lo >= 0:
        return x.lo, x.hi
    if x.hi <= 0:
        return -x.hi, -x.lo
    return arb(0), (-x.lo if -x.lo >= x.hi else x.hi)


def ipowi(x: Interval, n: int) -> Interval:
    """x**n for an integer n (even powers are >= 0)."""
    if n == 0:
        return Interval(arb(1), arb(1))
    if not _ok(x):
        return NAN
    if n < 0:
        return irecip(ipowi(x, -n))
    if n == 1:
        return x
    if n % 2 == 0:
        al, au = _abs_ends(x)
        return _iv(al**n, au**n)
    assert x.lo is not None and x.hi is not None
    return _iv(x.lo**n, x.hi**n)


def ipowq(x: Interval, q: Fraction) -> Interval:
    """x**q for a non-integer rational q, on the part of x where x >= 0."""
    if not _ok(x):
        return NAN
    assert x.lo is not None and x.hi is not None
    if x.hi < 0:
        return NAN
    lo = x.lo if x.lo >= 0 else arb(0)
    e = fmpq(q.numerator, q.denominator)
    if q > 0:
        f_lo = arb(0) if lo == 0 else lo**e
        f_hi = x.hi if not x.hi.is_finite() else x.hi**e
        return _iv(f_lo, f_hi)
    if x.hi == 0:
        return NAN
    f_lo = arb(0) if not x.hi.is_finite() else x.hi**e
    return _iv(f_lo, arb.pos_inf() if lo == 0 else lo**e)


def isqrt(x: Interval) -> Interval:
    """Square root, on the part of x where x >= 0."""
    return ipowq(x, Fraction(1, 2))


def _increasing(f: Callable[[arb], arb], positive_domain: bool = False
                ) -> Callable[[Interval], Interval]:
    """An increasing function evaluated at the endpoints of its argument."""

    def g(x: Interval) -> Interval:
        if not _ok(x):
            return NAN
        assert x.lo is not None and x.hi is not None
        if positive_domain and x.lo <= 0:
            return NAN
        return _iv(f(x.lo), f(x.hi))

    return g


def _via_ball(f: Callable[[arb], arb], clip: bool = False) -> Callable[[Interval], Interval]:
    """A function evaluated on a ball containing the interval."""

    def g(x: Interval) -> Interval:
        if not _ok(x):
            return NAN
        y = _from_ball(f(x.to_ball()))
        if clip and y.is_finite():
            assert y.lo is not None and y.hi is not None
            lo = y.lo if y.lo >= -1 else arb(-1)
            hi = y.hi if y.hi <= 1 else arb(1)
            y = Interval(lo, hi)
        return y

    return g


def iabs(x: Interval) -> Interval:
    """Absolute value (exact endpoints)."""
    if not _ok(x):
        return NAN
    return Interval(*_abs_ends(x))


def icosh(x: Interval) -> Interval:
    """Hyperbolic cosine (even, increasing in |x|)."""
    if not _ok(x):
        return NAN
    al, au = _abs_ends(x)
    return _iv(al.cosh(), au.cosh())


def isign(x: Interval) -> Interval:
    """Sign function: {-1}, {0}, {1} or [-1, 1]."""
    if not _ok(x):
        return NAN
    assert x.lo is not None and x.hi is not None
    if x.lo > 0:
        return Interval(arb(1), arb(1))
    if x.hi < 0:
        return Interval(arb(-1), arb(-1))
    if x.is_zero():
        return Interval(arb(0), arb(0))
    return Interval(arb(-1), arb(1))


iexp = _increasing(lambda x: x.exp())
# log is defined for x > 0 only; a box touching 0 gives NaN (a pole).
ilog = _increasing(lambda x: x.log(), positive_domain=True)
isinh = _increasing(lambda x: x.sinh())
itanh = _increasing(lambda x: x.tanh())
iatan = _increasing(lambda x: x.atan())
isin = _via_ball(lambda x: x.sin(), clip=True)
icos = _via_ball(lambda x: x.cos(), clip=True)
itan = _via_ball(lambda x: x.tan())
iasin = _via_ball(lambda x: x.asin())
iacos = _via_ball(lambda x: x.acos())


def iatan2(y: Interval, x: Interval) -> Interval:
    """atan2(y, x) on a ball containing the box."""
    if not _ok(y, x):
        return NAN
    return _from_ball(arb.atan2(y.to_ball(), x.to_ball()))
