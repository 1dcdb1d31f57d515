"""Interval arithmetic (interval.py) and the bridge (codegen_interval.py): enclosures,
endpoint exactness, NaN and infinities."""

import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from sourceseek.codegen.generate import numpy_function
from sourceseek.codegen.interval import (
    Interval,
    ball,
    exact_ball,
    interval_function,
    working_precision,
)
from sourceseek.numeric.certify import lower, upper
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS

z1, z2 = S.z1, S.z2


def frac(a):
    """The exact value of an exact arb."""
    m, e = a.man_exp()
    return Fraction(int(m)) * Fraction(2) ** int(e)


def ends(iv):
    return float(iv.lower()), float(iv.upper())


def test_products_and_even_powers_use_endpoints():
    f = interval_function([z1**2, z1 * z1, (z1 - 1) * (z1 + 2), -z1**2 - z2**4, z1**3], [z1, z2])
    sq, prod, p2, neg, cube = f(ball(1, 3), ball(-1, 2))
    assert ends(sq) == (1.0, 9.0)
    assert ends(cube) == (1.0, 27.0)
    assert ends(p2) == (0.0, 10.0)  # [0, 2] * [3, 5], exactly
    lo, hi = ends(neg)
    assert hi == -1.0 and lo == -25.0
    # an even power of an interval straddling 0 starts exactly at 0
    (sq0,) = interval_function([z1**2], [z1])(ball(-1, 2))
    assert ends(sq0) == (0.0, 4.0)
    assert sq0 >= 0 and not sq0 > 0


def test_a_square_times_a_negative_constant_is_provably_nonpositive():
    # the structure of dV/dt: -k1 <grad J, v>^2 touches 0 and must be <= 0 exactly
    th = S.theta
    expr = -4 * (z1 * sp.cos(th) + z2 * sp.sin(th)) ** 2
    (v,) = interval_function([expr], [z1, z2, th])(ball(-5, 5), ball(-5, 5), ball(-3.2, 3.2))
    assert v <= 0
    assert float(v.upper()) == 0.0


def test_poles_give_nan_or_infinite_endpoints():
    f = interval_function([1 / z1, sp.log(z1), sp.sqrt(z1), sp.log(z1) + 1 / z1], [z1])
    inv, lg, sq, both = f(ball(-1, 1))
    assert inv.is_nan() and lg.is_nan() and both.is_nan()  # NaN propagates
    assert ends(sq) == (0.0, 1.0)  # sqrt on the part where it is defined
    assert f(ball(-2, -1))[2].is_nan()  # sqrt nowhere defined
    inv0, lg0, _, _ = f(ball(0, 2))
    assert ends(inv0) == (0.5, math.inf)
    assert lg0.is_nan()  # log reaches -inf at 0: a pole
    (g,) = interval_function([sp.exp(-1 / z1**2)], [z1])(ball(0, 0.1))
    lo, hi = ends(g)
    assert lo == 0.0 and 0 < hi < 1e-40


def test_nan_never_compares_true():
    nan = Interval(None, None)
    assert not (nan > 0) and not (nan >= 0) and not (nan < 0) and not (nan <= 0)
    assert nan.contains(0)


def test_rationals_and_floats_are_enclosed_exactly():
    f = interval_function([sp.Rational(1, 3) * z1, sp.Float(0.1) * z1, sp.pi + 0 * z1], [z1])
    third, tenth, pi = f.at_point([3.0])
    assert third.contains(1) and float(third.upper()) - float(third.lower()) < 1e-60
    exact = Fraction(0.1) * 3  # a Float is its binary value, not 1/10
    assert frac(tenth.lower()) <= exact <= frac(tenth.upper())
    assert not frac(tenth.lower()) <= Fraction(3, 10) <= frac(tenth.upper())
    assert pi.contains(exact_ball(3.141592653589793)) is False
    assert float(pi.lower()) <= math.pi <= float(pi.upper())


def test_unknown_symbol_and_function_are_refused():
    with pytest.raises(KeyError):
        interval_function([z1 + S.k1], [z1])
    with pytest.raises(TypeError):
        interval_function([sp.gamma(z1)], [z1])


def test_higher_precision_is_tighter():
    f = interval_function([sp.exp(z1) * sp.sin(z1)], [z1])
    with working_precision(53):
        (a,) = f(exact_ball(0.7))
    with working_precision(256):
        (b,) = f(exact_ball(0.7))
    wa = float(a.upper()) - float(a.lower())
    wb = float(b.upper()) - float(b.lower())
    assert wb < wa * 1e-30


def test_paper_fields_symbolic_vs_interval_at_seeded_points(rng):
    for name in ("quadratic", "cubic_valley", "parabolic_valley", "fan"):
        J = FIELDS[name].J
        exprs = [J, sp.diff(J, z1), sp.diff(J, z2, 2)]
        fi = interval_function(exprs, [z1, z2])
        fn = numpy_function(exprs, [z1, z2])
        for _ in range(20):
            p = rng.uniform(0.6, 3.0, 2) * rng.choice([-1, 1], 2)
            iv = fi.at_point(list(p), precision=128)
            num = fn(*p)
            for v, x in zip(iv, num, strict=True):
                tol = 1e-9 * (1 + abs(x))
                assert float(v.lower()) - tol <= x <= float(v.upper()) + tol


_polys = st.lists(st.tuples(st.integers(-3, 3), st.integers(0, 3), st.integers(0, 3)),
                  min_size=1, max_size=6)


@given(_polys, st.floats(-3, 3), st.floats(0, 2), st.floats(-3, 3), st.floats(0, 2),
       st.floats(0, 1), st.floats(0, 1))
def test_enclosure_property_random_polynomials(terms, a, wa, b, wb, s, t):
    """Every exact value at a point of the box lies in the box's interval."""
    expr = sum(c * z1**i * z2**j for c, i, j in terms) + sp.Integer(0)
    f = interval_function([expr, sp.exp(expr / 10), sp.sin(expr)], [z1, z2])
    box = f(ball(a, a + wa), ball(b, b + wb))
    x = Fraction(a) + Fraction(s) * (Fraction(a + wa) - Fraction(a))
    y = Fraction(b) + Fraction(t) * (Fraction(b + wb) - Fraction(b))
    exact = expr.subs({z1: sp.Rational(x.numerator, x.denominator),
                       z2: sp.Rational(y.numerator, y.denominator)})
    vals = [exact, sp.exp(exact / 10), sp.sin(exact)]
    for iv, v in zip(box, vals, strict=True):
        lo, hi = sp.Rational(lower(iv)), sp.Rational(upper(iv))  # directed-rounded floats
        if v.is_Rational:
            assert lo <= v <= hi
        else:  # 60 significant digits, far below the interval's rounding
            vv = sp.N(v, 60)
            assert lo - sp.Rational(1, 10**50) <= vv <= hi + sp.Rational(1, 10**50)


@given(st.floats(-10, 10), st.floats(0, 5))
def test_interval_of_box_is_exact(lo, w):
    hi = lo + w
    iv = ball(lo, hi)
    assert float(iv.lower()) == lo and float(iv.upper()) == hi
    assert iv.contains(lo) and iv.contains(hi)


def test_numpy_and_interval_agree_on_grids():
    J = FIELDS["cubic_valley"].J
    g = [sp.diff(J, z1), sp.diff(J, z2)]
    fn = numpy_function(g, [z1, z2])
    fi = interval_function(g, [z1, z2])
    xs = np.linspace(-2, 2, 7)
    for x in xs:
        for y in xs:
            vi = fi.at_point([float(x), float(y)], precision=128)
            vn = fn(x, y)
            for a, b in zip(vi, vn, strict=True):
                assert a.contains(float(b)) or abs(float(a.mid()) - b) < 1e-9 * (1 + abs(b))
