"""Exact algebra on polynomial fields over the whole plane (SymPy only).

The global certificates of ``sourceseek check`` for a polynomial J(z1, z2)
with rational coefficients, each exact (rational arithmetic, exact real-root
isolation), none restricted to a box:

* :func:`nonnegativity_certificate` -- a polynomial p >= 0 (or > 0) on the
  whole plane, by an exact structural test: a constant; a sum of terms
  c z1^(2a) z2^(2b) with c > 0; a product of a positive constant, even powers
  and such sums (from the factored form); a sum of positive multiples of
  squares; a quadratic whose Gram matrix is positive semidefinite (definite).
  None when no such test applies (nothing is claimed then).
* :func:`root_bound` -- a Cauchy bound on the real roots of a univariate
  polynomial (every real critical point lies in the box it gives).
* :func:`zero_directions` -- the real directions in which a binary form
  vanishes: the rational ones exactly, the number of irrational ones.
* :func:`affine_line` -- whether J is affine on some line of a rational
  direction (which refutes strict concavity with an exact midpoint witness),
  or provably on none.
* :func:`curve_points` -- real points of a curve h = 0 (the common factor of
  J_z1 and J_z2), with exact isolating intervals.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp

from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.exprparse import as_expr

__all__ = [
    "affine_line",
    "curve_points",
    "is_polynomial",
    "leading_form",
    "nonnegativity_certificate",
    "root_bound",
    "zero_directions",
]

_T = sp.Symbol("t", real=True)
_P1, _P2 = sp.symbols("p1 p2", real=True)
ZZ = (S.z1, S.z2)


def is_polynomial(expr: sp.Expr) -> bool:
    """Whether `expr` is a polynomial in z1, z2 with rational coefficients."""
    if not expr.is_polynomial(*ZZ) or expr.free_symbols - set(ZZ):
        return False
    try:
        sp.Poly(expr, *ZZ, domain="QQ")
    except (sp.PolificationFailed, sp.CoercionFailed, sp.GeneratorsNeeded):
        return False
    return True


def leading_form(expr: sp.Expr) -> tuple[sp.Expr, int]:
    """The homogeneous part of highest degree of a polynomial, and the degree."""
    P = sp.Poly(expr, *ZZ, domain="QQ")
    n = P.total_degree()
    L = sum((c * S.z1**i * S.z2**j for (i, j), c in P.terms() if i + j == n), sp.Integer(0))
    return sp.expand(L), n


def _even_positive_sum(p: sp.Expr) -> tuple[bool, bool]:
    """(p is a sum of c z1^2a z2^2b with c > 0, and it has a positive constant term)."""
    P = sp.Poly(p, *ZZ, domain="QQ")
    if P.is_zero:
        return False, False
    ok = all(i % 2 == 0 and j % 2 == 0 and c > 0 for (i, j), c in P.terms())
    return ok, ok and P.coeff_monomial(1) > 0


def _gram_quadratic(p: sp.Expr, strict: bool) -> bool:
    """A polynomial of degree <= 2: its Gram matrix on (z1, z2, 1) is PSD (PD)."""
    P = sp.Poly(p, *ZZ, domain="QQ")
    if P.total_degree() > 2:
        return False
    c = P.coeff_monomial
    M = sp.Matrix([[c(S.z1**2), c(S.z1 * S.z2) / 2, c(S.z1) / 2],
                   [c(S.z1 * S.z2) / 2, c(S.z2**2), c(S.z2) / 2],
                   [c(S.z1) / 2, c(S.z2) / 2, c(1)]])
    if strict:
        return bool(M.is_positive_definite)
    return bool(M.is_positive_semidefinite)


def nonnegativity_certificate(p: sp.Expr, strict: bool = False) -> str | None:
    """An exact proof that p >= 0 (strict: p > 0) at every point of the plane, or None.

    Parameters
    ----------
    p : sympy.Expr
        A polynomial in z1, z2 with rational coefficients.
    strict : bool
        Prove p > 0 instead of p >= 0.

    Returns
    -------
    str or None
        The certificate in words (None: no test applied; nothing is claimed).
    """
    p0 = as_expr(p)  # a SymPy object or a number, never text
    p = sp.expand(p0)
    if not is_polynomial(p):
        return None
    if not p.is_number and all(_is_positive_square(t) for t in sp.Add.make_args(p0)):
        if not strict:
            return f"{sp.sstr(p0)}: a sum of positive multiples of squares"
    if p.is_number:
        ok = p > 0 if strict else p >= 0
        return f"{sp.sstr(p)} is a constant {'> 0' if strict else '>= 0'}" if ok else None
    even, pos_const = _even_positive_sum(p)
    if even and (pos_const or not strict):
        return (f"{sp.sstr(p)} is a sum of positive multiples of even monomials"
                + (" with a positive constant term" if strict else ""))
    if _gram_quadratic(p, strict):
        return (f"{sp.sstr(p)} = [z1, z2, 1] G [z1, z2, 1]^T with G positive "
                f"{'definite' if strict else 'semidefinite'} (exact minors)")
    c0 = sp.Poly(p, *ZZ, domain="QQ").coeff_monomial(1)
    if strict and c0 > 0:
        rest = nonnegativity_certificate(p - c0)
        if rest is not None:
            return f"p - {sp.sstr(c0)} >= 0 ({rest}), so p >= {sp.sstr(c0)} > 0"
    if not strict:
        fac = sp.factor(p)
        coeff, factors = sp.factor_list(fac)
        if coeff > 0 and all(m % 2 == 0 or _even_positive_sum(f)[0] for f, m in factors):
            return f"{sp.sstr(p)} = {sp.sstr(fac)}: a positive constant times even powers"
        terms = sp.Add.make_args(fac)
        if all(_is_positive_square(t) for t in terms):
            return f"{sp.sstr(p)} = {sp.sstr(fac)}: a sum of positive multiples of squares"
    return None


def _is_positive_square(t: sp.Expr) -> bool:
    coeff, rest = t.as_coeff_Mul()
    if not coeff.is_positive:
        return False
    if rest == 1:
        return True
    for f in sp.Mul.make_args(rest):
        base, ex = f.as_base_exp()
        if not (ex.is_Integer and ex % 2 == 0 and ex > 0 and is_polynomial(base)):
            return False
    return True


def root_bound(poly: sp.Poly) -> Fraction:
    """Cauchy's bound: every complex root x of `poly` has |x| <= 1 + max |a_i / a_n|."""
    cs = [Fraction(int(sp.Rational(c).p), int(sp.Rational(c).q)) for c in poly.all_coeffs()]
    lead = cs[0]
    return 1 + max((abs(c / lead) for c in cs[1:]), default=Fraction(0))


def zero_directions(L: sp.Expr) -> tuple[list[tuple[sp.Rational, sp.Rational]], int] | None:
    """The real directions u != 0 with L(u) = 0, for a nonzero binary form L.

    Returns
    -------
    (rational, irrational) or None
        The rational directions (as (1, t) or (0, 1)) and the number of
        irrational ones; None when L is identically zero.
    """
    L = sp.expand(L)
    if L == 0:
        return None
    f = sp.Poly(L.subs({S.z1: 1, S.z2: _T}), _T, domain="QQ")
    out: list[tuple[sp.Rational, sp.Rational]] = []
    irr = 0
    if not f.is_zero and f.degree() > 0:
        for r in sp.Poly(sp.sqf_part(f.as_expr()), _T, domain="QQ").real_roots():
            if r.is_Rational:
                out.append((sp.Integer(1), sp.Rational(r)))
            else:
                irr += 1
    # the direction (0, 1) is not of the form (1, t): L(0, 1) = 0?
    if L.subs({S.z1: 0, S.z2: 1}) == 0:
        out.append((sp.Integer(0), sp.Integer(1)))
    return out, irr


def affine_line(J: sp.Expr, u: tuple[sp.Rational, sp.Rational]
                ) -> tuple[str, tuple[sp.Rational, sp.Rational] | None]:
    """Whether J is affine on a line p + t u (u rational).

    g(t) = d^2/dt^2 J(p + t u) is a polynomial in t whose coefficients are
    polynomials in p. J is affine on a segment in direction u iff they all
    vanish at some real p.

    Returns
    -------
    ("never", None)
        One coefficient is a nonzero constant: J is affine on no segment of
        direction u.
    ("line", p)
        All coefficients vanish at the rational point p: J is affine on the
        whole line p + t u.
    ("unknown", None)
        Neither shown.
    """
    g = sp.expand(sp.diff(J.subs({S.z1: _P1 + _T * u[0], S.z2: _P2 + _T * u[1]},
                                 simultaneous=True), _T, 2))
    coeffs = sp.Poly(g, _T).all_coeffs() if g != 0 else []
    if any(c.is_number and c != 0 for c in coeffs):
        return "never", None
    if not coeffs:
        return "line", (sp.Integer(0), sp.Integer(0))
    # try a few rational points (exact)
    cands = [(sp.Integer(a), sp.Integer(b)) for a in (0, 1, -1, 2) for b in (0, 1, -1, 2)]
    sol = None
    try:
        sols = sp.solve(coeffs, [_P1, _P2], dict=True)
    except (NotImplementedError, ValueError):
        sols = []
    for s in sols:
        a = s.get(_P1, sp.Integer(0)).subs({_P2: 0})
        b = s.get(_P2, sp.Integer(0)).subs({_P1: a})
        if a.is_Rational and b.is_Rational:
            cands.insert(0, (sp.Rational(a), sp.Rational(b)))
    for p in cands:
        if all(sp.expand(c.subs({_P1: p[0], _P2: p[1]})) == 0 for c in coeffs):
            sol = p
            break
    if sol is not None:
        return "line", sol
    return "unknown", None


def curve_points(h: sp.Expr, want: int = 2, tries: int = 7
                 ) -> list[tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]]:
    """Up to `want` distinct real points of h(z1, z2) = 0, with exact isolating boxes.

    On the lines z1 = a (a = 0, 1, -1, 2, ...) the real roots in z2 of
    h(a, z2) are isolated exactly (or, where h(a, z2) vanishes identically,
    z2 = 0 and 1 are taken); then likewise on the lines z2 = b. Each point is
    returned as two rational intervals (z1 first; a point interval for an
    exact coordinate). Points on distinct parallel lines are distinct.
    """
    avals = [0, 1, -1, 2, -2, 3, -3, 5, -5, 10, -10][:tries + 4]
    for fixed, free in ((S.z1, S.z2), (S.z2, S.z1)):
        out: list[tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]] = []
        for a in avals:
            ha = sp.expand(h.subs(fixed, a))
            fa = Fraction(a)
            found: list[tuple[Fraction, Fraction]] = []
            if ha == 0:
                found = [(Fraction(0), Fraction(0)), (Fraction(1), Fraction(1))]
            elif not ha.is_number:
                P = sp.Poly(ha, free, domain="QQ")
                for (lo, hi), _m in P.intervals():
                    lo, hi = sp.Rational(lo), sp.Rational(hi)
                    found.append((Fraction(int(lo.p), int(lo.q)), Fraction(int(hi.p), int(hi.q))))
                    break  # one point per line: distinct lines give distinct points
            for iv in found:
                out.append(((fa, fa), iv) if fixed == S.z1 else (iv, (fa, fa)))
            if len(out) >= want:
                return out[:want]
    return []
