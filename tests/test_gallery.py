"""An adversarial gallery: fields whose global truth is known on paper.

For each field, the truth of each hypothesis of Proposition 1 over the whole
plane is stated with its reason. The certifier (``check_field``, global scope,
the default) must never say ``holds`` on a false claim nor ``fails`` on a true
one; ``undecided`` is allowed and counted. Property tests compare the verdicts
on random quadratic fields with the exact algebra of their Hessian.
"""

import math

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from sourceseek.studies import claims
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import get_field

z1, z2 = S.z1, S.z2
T, F = True, False
#: (expression, {claim: truth}, reason). Claims: SC strictly_concave, HND
#: hessian_negative_definite, RU radially_unbounded, UC unique_critical_point,
#: LS lasalle_only_source (every critical point an isolated maximizer, and one
#: exists). dV/dt = -k1 <grad J, v>^2 <= 0 holds for every field.
GALLERY = [
    ("-z1**2 - z2**2", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "the quadratic map: H = -2 I"),
    ("-z1**4 - z2**4", dict(SC=T, HND=F, RU=T, UC=T, LS=T),
     "degenerate maximum: H = diag(-12 z1^2, -12 z2^2) is singular on the axes, yet J is a sum "
     "of strictly concave functions of separate variables; grad J = 0 only at 0"),
    ("-z1**4 - z2**2", dict(SC=T, HND=F, RU=T, UC=T, LS=T),
     "degenerate maximum: H singular on z1 = 0; strictly concave (sum of -z1^4 and -z2^2)"),
    ("-(z1 + z2)**2 - (z1 - z2)**4", dict(SC=T, HND=F, RU=T, UC=T, LS=T),
     "u = z1 + z2, v = z1 - z2: J = -u^2 - v^4, strictly concave; det H = 0 on the line v = 0"),
    ("-z1**2/(1 + z1**2) - z2**2", dict(SC=F, HND=F, RU=F, UC=T, LS=T),
     "saturates: -J -> 1 along the z1 axis; d2J/dz1^2 > 0 for |z1| > 1/sqrt(3); grad J = 0 "
     "only at 0, a nondegenerate maximum"),
    ("-(z1**2 + z2**2)/(1 + z1**2 + z2**2)", dict(SC=F, HND=F, RU=F, UC=T, LS=T),
     "saturates radially at -1; convex for |z| > 1/sqrt(3); only critical point 0 (a maximum)"),
    ("-z1**2 - z2**2 + z1**3/30", dict(SC=F, HND=F, RU=F, UC=F, LS=F),
     "a saddle at (20, 0), outside any default box; J_z1z1 = -2 + z1/5 > 0 for z1 > 10; "
     "J -> +infinity along +z1"),
    ("-(z1**2 + z2**2) + z2**3/60", dict(SC=F, HND=F, RU=F, UC=F, LS=F),
     "a saddle at (0, 40) (large radius); J_z2z2 > 0 for z2 > 20"),
    ("-(z1 - 7)**2 - z2**2", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "the maximum at (7, 0) lies outside the default box: the box alone has no critical point"),
    ("-2*(z1 - 6)**2 - (z2 + 7)**2/2 + 3", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "eq:quadratic_J with c1 = 2, c2 = 1/2, z* = (6, -7) outside the default box"),
    ("-z1**2 - z2**2 - z1**4", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "H = diag(-2 - 12 z1^2, -2), negative definite everywhere"),
    ("-z1**2 - (z2 - z1**2)**2", dict(SC=F, HND=F, RU=T, UC=T, LS=T),
     "the parabolic valley of Sec. V.B: J_z1z1 = -2 + 4 z2 - 12 z1^2 > 0 at (0, 1); -J is a "
     "sum of squares with z1 alone and z2 - z1^2; grad J = 0 only at 0, H(0) = -2 I"),
    ("-z1**2 - (z2**2 - z1**3)**2", dict(SC=F, HND=F, RU=T, UC=T, LS=T),
     "the cubic valley of Sec. V.A: J_z2z2 = 1/2 at (1/2, 0); 0 is a degenerate strict global "
     "maximum (-J = z1^2 + (z2^2 - z1^3)^2 > 0 elsewhere) and the only critical point"),
    ("-z1**2 - z2**2 + 3*z1*z2", dict(SC=F, HND=F, RU=F, UC=T, LS=F),
     "det H = 4 - 9 < 0: the only critical point is a saddle; -J < 0 along z1 = z2"),
    ("-(z1**2 - 1)**2 - z2**2", dict(SC=F, HND=F, RU=T, UC=F, LS=F),
     "two maxima (+-1, 0) and a saddle at 0"),
    ("-(z1**2 - 1)**2 - z2**2 + z1/10**4", dict(SC=F, HND=F, RU=T, UC=F, LS=F),
     "near-tie: two maxima of heights differing by about 2e-4, and a saddle"),
    ("-z1**2 - z2**2/10**6", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "near-tie with zero: H = diag(-2, -2e-6) is negative definite with a tiny margin"),
    ("-(z1**2 + z2**2)*((z1 - 8)**2 + z2**2)", dict(SC=F, HND=F, RU=T, UC=F, LS=F),
     "a second maximum at (8, 0), outside the default box, and a saddle between"),
    ("-z1**2 - z2**2 + (z1**2 + z2**2)**2/2000", dict(SC=F, HND=F, RU=F, UC=F, LS=F),
     "a circle of critical points (minima) at |z|^2 = 1000, far outside the box; J -> +inf"),
    ("-z1**2", dict(SC=F, HND=F, RU=F, UC=F, LS=F),
     "affine along z2: a line of non-isolated maxima; -J = 0 on the z2 axis"),
    ("-(z1 - z2)**2", dict(SC=F, HND=F, RU=F, UC=F, LS=F),
     "a line of maxima z1 = z2"),
    ("-z1**2 - z2**2 - z1**2*z2**2", dict(SC=F, HND=F, RU=T, UC=T, LS=T),
     "det H = 4 + 4 z1^2 + 4 z2^2 - 12 z1^2 z2^2 < 0 at (2, 2); -J >= |z|^2; grad J = 0 only "
     "at 0"),
    ("-z1**2 - z2**2 + sin(z1)", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "non-polynomial: H = diag(-2 - sin z1, -2) negative definite; -J >= |z|^2 - 1; strictly "
     "concave and coercive: exactly one critical point, the maximum"),
    ("-sqrt(1 + z1**2 + z2**2)", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "non-polynomial, linear growth: eigenvalues -1/(1+r^2)^(3/2) and -1/sqrt(1+r^2)"),
    ("-log(1 + z1**2 + z2**2)", dict(SC=F, HND=F, RU=T, UC=T, LS=T),
     "logarithmic growth: the radial second derivative -2(1 - r^2)/(1 + r^2)^2 > 0 for r > 1; "
     "only critical point 0 (H = -2 I)"),
    ("-exp(z1**2 + z2**2)", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "exponential growth: H = -exp(r^2)(2 I + 4 z z^T), negative definite"),
    ("-z1**2 - z2**2 + exp(z1/5)", dict(SC=F, HND=F, RU=F, UC=F, LS=F),
     "non-polynomial growth beats the quadratic: a saddle near (28, 0), far outside the box "
     "(-2 z1 + exp(z1/5)/5 = 0 has a root in (25, 30)); J_z1z1 = -2 + exp(z1/5)/25 > 0 for "
     "z1 > 5 ln 50; J -> +infinity along +z1"),
    ("-cosh(z1) - z2**2 - z1*z2/4", dict(SC=T, HND=T, RU=T, UC=T, LS=T),
     "det H = 2 cosh z1 - 1/16 > 0 and J_z1z1 = -cosh z1 < 0: negative definite; coercive"),
]

NAMES = dict(SC="strictly_concave", HND="hessian_negative_definite", RU="radially_unbounded",
             UC="unique_critical_point", LS="lasalle_only_source")


@pytest.fixture(scope="module")
def verdicts():  # about 80 s on 2 cores: the tests that use it are marked slow
    out = {}
    for expr, truth, _ in GALLERY:
        c = claims.check_field(get_field(expr)).checks
        out[expr] = {k: c[NAMES[k]] for k in truth} | {"vdot": c["vdot_nonpositive"]}
    return out


def test_gallery_has_twenty_fields():
    assert len(GALLERY) >= 20
    assert len({e for e, _, _ in GALLERY}) == len(GALLERY)


@pytest.mark.slow
def test_gallery_never_wrong(verdicts):
    """holds only on true claims, fails only on false ones; every verdict is global."""
    wrong, tally = [], {"holds": 0, "fails": 0, "undecided": 0}
    for expr, truth, _ in GALLERY:
        for k, true in truth.items():
            r = verdicts[expr][k]
            assert r.scope == "global", (expr, k)
            tally[r.status] += 1
            if (r.status == "holds" and not true) or (r.status == "fails" and true):
                wrong.append((expr, k, r.status, r.detail[:200]))
            if r.status == "undecided":
                assert r.detail, (expr, k)  # says what is missing
        v = verdicts[expr]["vdot"]
        assert v.status != "fails" and v.scope == "global", expr
        tally[v.status] += 1
    print("gallery verdicts:", tally)
    assert not wrong, wrong
    # the certifier decides most of the gallery (undecided is counted, not hidden)
    assert tally["holds"] + tally["fails"] >= 0.8 * sum(tally.values()), tally


@pytest.mark.slow
def test_gallery_witnesses_are_true(verdicts):
    """A fails on strict concavity refutes concavity or strict concavity itself."""
    for expr, _truth, _ in GALLERY:
        r = verdicts[expr]["SC"]
        if r.status != "fails":
            continue
        J = get_field(expr).J
        w = r.witness
        if w.get("refutes_concavity"):
            H = sp.hessian(J, (z1, z2)).subs({z1: sp.Rational(w["z1"]), z2: sp.Rational(w["z2"])})
            a, b, d = (sp.N(H[0, 0], 50), sp.N(H[0, 1], 50), sp.N(H[1, 1], 50))
            assert a > 0 or d > 0 or a * d - b * b < 0, expr
        else:
            (ax, ay), (bx, by) = w["points"]
            A, B = (sp.Rational(ax), sp.Rational(ay)), (sp.Rational(bx), sp.Rational(by))
            M = ((A[0] + B[0]) / 2, (A[1] + B[1]) / 2)
            val = [J.subs({z1: p[0], z2: p[1]}) for p in (A, B, M)]
            assert sp.simplify(val[2] - (val[0] + val[1]) / 2) <= 0, expr
            assert A != B


# --- property tests against exact algebra ----------------------------------------------

_c = st.integers(-4, 4)


@settings(max_examples=30)
@given(_c, _c, _c, _c, _c, st.integers(-3, 3))
def test_random_quadratics_against_exact_algebra(a, b, c, d, e, f0):
    """J = a z1^2 + b z1 z2 + c z2^2 + d z1 + e z2 + f0: every truth is exact algebra.

    With H = [[2a, b], [b, 2c]] and D = 4ac - b^2: strictly concave <=> H negative
    definite <=> a < 0 and D > 0 (a negative semidefinite singular H leaves J affine along its
    kernel); radially unbounded <=> a < 0 and D > 0; unique critical point <=> D != 0, or
    D = 0 is impossible to reach as a single point; the LaSalle condition <=> a < 0, D > 0.
    """
    J = a * z1**2 + b * z1 * z2 + c * z2**2 + d * z1 + e * z2 + f0
    if not J.free_symbols:
        J = J + 0 * z1
    D = 4 * a * c - b * b
    nd = a < 0 and D > 0
    if D != 0:
        unique = True
    else:
        # H singular: grad J = 0 is a linear system of rank <= 1, so no point or a line
        unique = False
    truth = {"strictly_concave": nd, "hessian_negative_definite": nd,
             "radially_unbounded": nd, "unique_critical_point": unique,
             "lasalle_only_source": nd}
    f = get_field(sp.sstr(J) if J.free_symbols else "0*z1")
    checks = claims.check_field(f, claims=list(truth)).checks
    for k, true in truth.items():
        r = checks[k]
        assert r.scope == "global"
        assert not (r.status == "holds" and not true), (J, k, r.detail)
        assert not (r.status == "fails" and true), (J, k, r.detail)
        # quadratics are decided exactly: never undecided
        assert r.status in ("holds", "fails"), (J, k, r.status, r.detail)


@settings(max_examples=15)
@given(st.integers(1, 4), st.integers(1, 4), st.integers(-6, 6), st.integers(-6, 6),
       st.sampled_from([2, 4, 6]), st.sampled_from([2, 4, 6]))
def test_random_separable_fields_against_exact_algebra(p, q, x0, y0, m, n):
    """J = -p (z1 - x0)^m - q (z2 - y0)^n: strictly concave, one critical point (x0, y0)."""
    J = -p * (z1 - x0) ** m - q * (z2 - y0) ** n
    f = get_field(sp.sstr(J))
    c = claims.check_field(f, claims=["strictly_concave", "unique_critical_point",
                                      "radially_unbounded", "lasalle_only_source"]).checks
    for k in ("strictly_concave", "unique_critical_point", "radially_unbounded",
              "lasalle_only_source"):
        assert c[k].status != "fails", (J, k, c[k].detail)
    u = c["unique_critical_point"]
    if u.status == "holds":
        (pt,) = u.info["critical_points"]
        assert math.isclose(pt["z1"], x0) and math.isclose(pt["z2"], y0)
    hnd = c["hessian_negative_definite"]
    assert hnd.status != ("holds" if (m > 2 or n > 2) else "fails"), (J, hnd.detail)


_terms = st.lists(st.tuples(st.integers(-3, 3), st.integers(0, 3), st.integers(0, 3)),
                  min_size=1, max_size=4)


@settings(max_examples=15)
@given(_terms, st.sampled_from([0, 1]))
def test_random_polynomials_global_verdicts_are_never_contradicted(terms, quartic):
    """Random J = p(z) - z1^2 - z2^2 - q (z1^4 + z2^4), p of degree <= 3 per variable.

    Independent checks, in exact rational arithmetic: a strict-concavity `holds` is never
    contradicted at random midpoints (J(m) > (J(a) + J(b))/2) nor by the Hessian at random
    points of a large box; a `fails` witness is true; a unique-critical-point `holds` point
    is a zero of grad J, and multi-start Newton over [-20, 20]^2 finds no other zero.
    """
    import random

    import numpy as np
    from scipy.optimize import fsolve

    J = sp.expand(sum(c * z1**i * z2**j for c, i, j in terms) - z1**2 - z2**2
                  - quartic * (z1**4 + z2**4))
    f = get_field(sp.sstr(J))
    c = claims.check_field(f, claims=["strictly_concave", "unique_critical_point"]).checks
    rnd = random.Random(7)
    H = sp.hessian(J, (z1, z2))
    sc = c["strictly_concave"]
    if sc.status == "holds":
        for _ in range(20):
            a = (sp.Rational(rnd.randint(-80, 80), 4), sp.Rational(rnd.randint(-80, 80), 4))
            b = (sp.Rational(rnd.randint(-80, 80), 4), sp.Rational(rnd.randint(-80, 80), 4))
            if a == b:
                continue
            m = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
            v = [J.subs({z1: p[0], z2: p[1]}) for p in (a, b, m)]
            assert v[2] > (v[0] + v[1]) / 2, (J, a, b)
            h = H.subs({z1: a[0], z2: a[1]})
            assert h[0, 0] <= 0 and h[1, 1] <= 0 and h.det() >= 0, (J, a)
    elif sc.status == "fails":
        w = sc.witness
        if w.get("refutes_concavity"):
            h = H.subs({z1: sp.Rational(w["z1"]), z2: sp.Rational(w["z2"])})
            assert h[0, 0] > 0 or h[1, 1] > 0 or h.det() < 0, J
        else:
            (ax, ay), (bx, by) = w["points"]
            a, b = (sp.Rational(ax), sp.Rational(ay)), (sp.Rational(bx), sp.Rational(by))
            m = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
            v = [J.subs({z1: p[0], z2: p[1]}) for p in (a, b, m)]
            assert a != b and v[2] <= (v[0] + v[1]) / 2, J
    u = c["unique_critical_point"]
    g = [sp.diff(J, z1), sp.diff(J, z2)]
    if u.status == "holds":
        (p,) = u.info["critical_points"]
        gf = sp.lambdify([(z1, z2)], g)
        jf = sp.lambdify([(z1, z2)], sp.Matrix(g).jacobian([z1, z2]))
        with np.errstate(all="ignore"):
            for x0 in np.linspace(-20, 20, 9):
                for y0 in np.linspace(-20, 20, 9):
                    sol, _, ok, _ = fsolve(gf, [x0, y0], fprime=jf, full_output=True,
                                           xtol=1e-14)
                    if ok != 1 or max(abs(r) for r in gf(sol)) > 1e-9:
                        continue
                    assert math.hypot(sol[0] - p["z1"], sol[1] - p["z2"]) < 1e-5, (J, sol)
