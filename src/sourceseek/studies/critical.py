"""Critical points of a field: located, certified and classified (SymPy side).

Every critical point (grad J = 0) of a field J in a region, for the claims
``unique_critical_point`` and ``lasalle_only_source`` of
:mod:`sourceseek.studies.claims`:

* **Polynomials** (rational coefficients): every common zero (x, y) of J_z1
  and J_z2 has x a root of R1 = res_z2(J_z1, J_z2) and y a root of
  R2 = res_z1(J_z1, J_z2). Their real roots are isolated exactly (SymPy's
  rational isolating intervals); each pair is one candidate, decided exactly
  (rational points, exact substitution) or by interval exclusion / Krawczyk in
  a box inside the pair's isolating intervals, where it is the only possible
  zero. Complete: no critical point is missed.
* **Radial fields** (checked symbolically: the derivative along circles about
  the center vanishes): the zeros of the radial profile j'(d), isolated by
  interval bisection (sign change and monotonicity), each a circle of critical
  points; the center is decided exactly.
* **Otherwise**: interval exclusion and Krawczyk over the region
  (:func:`sourceseek.numeric.certify.critical_points_interval`).

Degenerate critical points (singular Hessian) are classified by certifying
J(p) - J >= 0 on the region (a global maximum) or <= 0.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import sympy as sp

from sourceseek.codegen.generate import numpy_function
from sourceseek.codegen.interval import (
    IntervalFunction,
    ball,
    exact_ball,
    interval_function,
    working_precision,
)
from sourceseek.numeric import certify as C
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.exprparse import as_expr
from sourceseek.symbolic.fields import Field

__all__ = [
    "FieldData",
    "compile_both",
    "critical_points",
    "exact_rational",
    "field_data",
]

_DEG = sp.Symbol("d", positive=True)  # distance to a radial field's center


def exact_rational(expr: sp.Expr) -> sp.Expr:
    """Replace every Float by the exact rational of its binary value."""
    floats = {f: sp.Rational(f) for f in expr.atoms(sp.Float)}
    return expr.xreplace(floats) if floats else expr


def compile_both(exprs: Sequence[sp.Expr], variables: Sequence[sp.Symbol]
                 ) -> tuple[IntervalFunction, Callable]:
    """Interval and NumPy functions of `variables` computing `exprs` (Floats made exact).

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        What to compute.
    variables : sequence of sympy.Symbol
        Arguments, in order.

    Returns
    -------
    (IntervalFunction, callable)
    """
    exprs = [exact_rational(as_expr(e)) for e in exprs]
    ifn = interval_function(exprs, variables)
    nfn = numpy_function(list(exprs), variables)
    return ifn, nfn


@dataclass
class FieldData:
    """A field's J, gradient and Hessian, exact and compiled (interval and NumPy).

    Attributes
    ----------
    fld : Field
        The field.
    J : sympy.Expr
        J with Floats made exact.
    grad, hess : tuple of sympy.Expr
        ``(J_z1, J_z2)`` and ``(J_z1z1, J_z1z2, J_z2z2)``.
    J_i, grad_i, hess_i : IntervalFunction
        Their interval forms (functions of z1, z2).
    J_np, grad_np, hess_np : callable
        Their NumPy forms.
    cache : dict
        Results computed once per field (radial center, critical points).

    The compiled functions are None only until :func:`field_data` sets them.
    """

    fld: Field
    J: sp.Expr
    grad: tuple[sp.Expr, sp.Expr]
    hess: tuple[sp.Expr, sp.Expr, sp.Expr]
    J_i: IntervalFunction | None = None
    grad_i: IntervalFunction | None = None
    hess_i: IntervalFunction | None = None
    grad_np: Callable | None = None
    hess_np: Callable | None = None
    J_np: Callable | None = None
    cache: dict = field(default_factory=dict)


def field_data(fld: Field) -> FieldData:
    """Build :class:`FieldData` for `fld`."""
    J = exact_rational(fld.J)
    g = (sp.diff(J, S.z1), sp.diff(J, S.z2))
    h = (sp.diff(J, S.z1, 2), sp.diff(J, S.z1, S.z2), sp.diff(J, S.z2, 2))
    zz = [S.z1, S.z2]
    fd = FieldData(fld, J, g, h)
    fd.J_i, fd.J_np = compile_both([J], zz)
    fd.grad_i, fd.grad_np = compile_both(list(g), zz)
    fd.hess_i, fd.hess_np = compile_both(list(h), zz)
    return fd


def _exact_kind(fd: FieldData, point: tuple[sp.Rational, sp.Rational]) -> str:
    sub = {S.z1: point[0], S.z2: point[1]}
    h11, h12, h22 = (sp.nsimplify(sp.simplify(e.subs(sub))) for e in fd.hess)
    det = sp.simplify(h11 * h22 - h12**2)
    if det < 0:
        return "saddle"
    if det > 0:
        return "maximum" if h11 < 0 else "minimum"
    return "degenerate"


def _degenerate_kind(fd: FieldData, region: C.Region, point, Jp: sp.Expr,
                     max_boxes: int) -> str:
    """Decide a degenerate critical point by certifying J(p) - J >= 0 (or <= 0) on the region."""
    for sign, kind in ((1, "global maximum (degenerate)"), (-1, "global minimum (degenerate)")):
        ifn, nfn = compile_both([sign * (Jp - fd.J)], [S.z1, S.z2])
        sysm = C.InequalitySystem(kind, ("z1", "z2"), ("J(p) - J",), (False,), ifn, nfn)
        res = C.interval_inequalities(sysm, region, max_boxes=max_boxes)
        if res.status == "holds":
            return kind
        if res.status == "fails" and sign == 1:
            continue
    return "degenerate"


def _frac(x: sp.Rational) -> Fraction:
    x = sp.Rational(x)
    return Fraction(int(x.p), int(x.q))


def _float_out(a: Fraction, b: Fraction) -> tuple[float, float]:
    """Floats lo <= a and hi >= b."""
    lo, hi = float(a), float(b)
    if Fraction(lo) > a:
        lo = math.nextafter(lo, -math.inf)
    if Fraction(hi) < b:
        hi = math.nextafter(hi, math.inf)
    return lo, hi


def _float_in(a: Fraction, b: Fraction) -> tuple[float, float]:
    """Floats lo >= a and hi <= b (may cross for tiny intervals)."""
    lo, hi = float(a), float(b)
    if Fraction(lo) < a:
        lo = math.nextafter(lo, math.inf)
    if Fraction(hi) > b:
        hi = math.nextafter(hi, -math.inf)
    return lo, hi


@dataclass(frozen=True)
class _Root:
    """A real root of a univariate polynomial: a coarse isolating interval and a fine one."""

    coarse: tuple[Fraction, Fraction]
    fine: tuple[Fraction, Fraction]

    @property
    def exact(self) -> bool:
        return self.fine[0] == self.fine[1]


def _real_roots_in(poly: sp.Poly, lo: float, hi: float, eps: Fraction) -> list[_Root]:
    """The real roots of `poly` in [lo, hi], isolated exactly (rational intervals).

    Each root gets a fine interval (width <= eps, or a point for a rational
    root) and a coarse one that contains no other real root (for a rational
    root: half the gap to its neighbours).
    """
    if poly.degree() <= 0:
        return []
    gen = poly.gens[0]
    poly = sp.Poly(sp.sqf_part(poly.as_expr()), gen, domain="QQ")
    flo, fhi = Fraction(lo), Fraction(hi)
    pad = (fhi - flo) / 64 + 1
    reps = sp.Rational(eps.numerator, eps.denominator)
    found = []
    for (a, b), _m in poly.intervals(inf=sp.Rational(flo - pad), sup=sp.Rational(fhi + pad)):
        a, b = sp.Rational(a), sp.Rational(b)
        coarse = (_frac(a), _frac(b))
        for _ in range(400):
            fa, fb = _frac(a), _frac(b)
            straddles = fa < flo <= fb or fa <= fhi < fb
            if a == b or (b - a <= reps and not straddles):
                break
            if straddles and b - a <= reps:
                edge = flo if fa < flo <= fb else fhi
                if poly.eval(sp.Rational(edge.numerator, edge.denominator)) == 0:
                    a = b = sp.Rational(edge.numerator, edge.denominator)
                    break
            a, b = poly.refine_root(a, b, eps=reps / 4 if not straddles else (b - a) / 8)
            a, b = sp.Rational(a), sp.Rational(b)
        found.append([coarse, (_frac(a), _frac(b))])
    found.sort(key=lambda r: r[1][0])
    for i, r in enumerate(found):
        if r[1][0] == r[1][1]:  # a rational root: isolate it by its neighbours
            x = r[1][0]
            left = found[i - 1][1][1] if i > 0 else flo - pad
            right = found[i + 1][1][0] if i + 1 < len(found) else fhi + pad
            r[0] = ((x + left) / 2, (x + right) / 2)
    out = []
    for coarse, (fa, fb) in found:
        if fb < flo or fa > fhi:
            continue
        out.append(_Root(coarse, (fa, fb)))
    return out


def _critical_resultant(fd: FieldData, region: C.Region, max_boxes: int,
                        classify: Callable | None = None) -> C.CriticalSearch | None:
    """Critical points of a polynomial field by resultants (None if not applicable).

    Every common zero (x, y) of J_z1 and J_z2 has x a root of
    R1 = res_z2(J_z1, J_z2) and y a root of R2 = res_z1(J_z1, J_z2). The real
    roots in the region are isolated exactly; each pair is one candidate,
    decided exactly (rational) or by interval exclusion / Krawczyk in a box
    inside the pair's isolating intervals, where it is the only possible zero.
    ``classify(point, J(point))``, when given, decides a degenerate exact
    critical point instead of the certification of J(p) - J >= 0 on the region.
    """
    J = fd.J
    if not J.is_polynomial(S.z1, S.z2):
        return None
    try:
        P = sp.Poly(J, S.z1, S.z2, domain="QQ")
        g1, g2 = (sp.Poly(e, S.z1, S.z2, domain="QQ") for e in fd.grad)
    except (sp.PolificationFailed, sp.CoercionFailed, sp.GeneratorsNeeded):
        return None
    if P.total_degree() > 12 or g1.is_zero or g2.is_zero:
        return None
    R1 = sp.Poly(sp.resultant(g1.as_expr(), g2.as_expr(), S.z2), S.z1, domain="QQ")
    R2 = sp.Poly(sp.resultant(g1.as_expr(), g2.as_expr(), S.z1), S.z2, domain="QQ")
    if R1.is_zero or R2.is_zero:
        return None  # a common factor: curves of critical points
    scale = max(region.z1max - region.z1min, region.z2max - region.z2min)
    eps = Fraction(1, 2**44) * Fraction(scale)
    xs = _real_roots_in(R1, region.z1min, region.z1max, eps)
    ys = _real_roots_in(R2, region.z2min, region.z2max, eps)
    points, undecided = [], []
    for xr in xs:
        for yr in ys:
            cand = _decide_candidate(fd, region, xr, yr, max_boxes, classify)
            if cand == "none":
                continue
            if cand == "undecided":
                undecided.append([[float(xr.fine[0]), float(xr.fine[1])],
                                  [float(yr.fine[0]), float(yr.fine[1])]])
                continue
            points.append(cand)
    return C.CriticalSearch(tuple(points), complete=not undecided, undecided=tuple(undecided),
                            boxes=len(xs) * len(ys),
                            method=(f"resultants: {len(xs)} real root(s) in z1 x {len(ys)} in z2 "
                                    "(exact isolation), each candidate decided"))


def _decide_candidate(fd: FieldData, region: C.Region, xr: _Root, yr: _Root, max_boxes: int,
                      classify: Callable | None = None):
    """Decide whether the candidate (x, y) (x in xr, y in yr) is a critical point."""
    if xr.exact and yr.exact:
        p = (sp.Rational(xr.fine[0].numerator, xr.fine[0].denominator),
             sp.Rational(yr.fine[0].numerator, yr.fine[0].denominator))
        pf = (float(xr.fine[0]), float(yr.fine[0]))
        if region.exclude_radius is not None and not region.contains(*pf):
            return "undecided"
        sub = {S.z1: p[0], S.z2: p[1]}
        if any(sp.expand(g.subs(sub)) != 0 for g in fd.grad):
            return "none"
        kind = _exact_kind(fd, p)
        Jp = sp.expand(fd.J.subs(sub))
        if kind == "degenerate":
            kind = (classify(p, Jp) if classify is not None
                    else _degenerate_kind(fd, region, p, Jp, max_boxes))
        enc = None
        if Fraction(pf[0]) != xr.fine[0] or Fraction(pf[1]) != yr.fine[0]:
            enc = (_float_out(*xr.fine), _float_out(*yr.fine))
        return C.CriticalPoint(pf, enc, kind, "exact (resultants, exact substitution)",
                               float(Jp), exact=(sp.sstr(p[0]), sp.sstr(p[1])))
    bx, by = _float_out(*xr.fine), _float_out(*yr.fine)
    assert fd.grad_i is not None and fd.hess_i is not None  # set by field_data
    with working_precision(128):
        gb = fd.grad_i(ball(*bx), ball(*by))
    if all(v.is_finite() for v in gb) and (not gb[0].contains(0) or not gb[1].contains(0)):
        return "none"
    # Krawczyk in a box about the fine intervals but inside the coarse (isolating) ones
    cx, cy = _float_in(*xr.coarse), _float_in(*yr.coarse)
    for w in (1e-11, 1e-9, 1e-7):
        kx = (max(cx[0], min(bx[0], 0.5 * (bx[0] + bx[1]) - w)),
              min(cx[1], max(bx[1], 0.5 * (bx[0] + bx[1]) + w)))
        ky = (max(cy[0], min(by[0], 0.5 * (by[0] + by[1]) - w)),
              min(cy[1], max(by[1], 0.5 * (by[0] + by[1]) + w)))
        if not (kx[0] <= bx[0] and bx[1] <= kx[1] and ky[0] <= by[0] and by[1] <= ky[1]):
            return "undecided"
        verdict, enc = C.krawczyk(fd.grad_i, fd.hess_i, (kx[0], ky[0]), (kx[1], ky[1]))
        if verdict == "none":
            return "none"
        if verdict == "unique" and enc is not None:
            if C._enclosure_in_region(enc, region) is not True:
                return "undecided"
            pt = (0.5 * (enc[0][0] + enc[0][1]), 0.5 * (enc[1][0] + enc[1][1]))
            return C.CriticalPoint(pt, enc, C.classify_hessian(fd.hess_i, enc),
                                   "Krawczyk (in the resultants' isolating box)",
                                   C._value_at(fd.J_i, pt))
    return "undecided"


def _radial_center(fd: FieldData) -> tuple[float, float] | None:
    """The center about which J is radial (checked symbolically), or None."""
    if "radial" in fd.cache:
        return fd.cache["radial"]
    c = tuple(fd.fld.center)
    cx, cy = sp.Rational(c[0]), sp.Rational(c[1])
    # J radial about c <=> its derivative along the circles about c vanishes
    tang = (S.z2 - cy) * fd.grad[0] - (S.z1 - cx) * fd.grad[1]
    out = None
    if sp.count_ops(tang) < 3000:
        t = sp.expand(tang) if fd.J.is_polynomial(S.z1, S.z2) else sp.simplify(tang)
        if t == 0:
            out = (float(c[0]), float(c[1]))
    fd.cache["radial"] = out
    return out


def _distance_range(region: C.Region, c: tuple[float, float]) -> tuple[float, float]:
    dx = max(region.z1min - c[0], 0.0, c[0] - region.z1max)
    dy = max(region.z2min - c[1], 0.0, c[1] - region.z2max)
    near = math.hypot(dx, dy)
    far = max(math.hypot(x - c[0], y - c[1]) for x in (region.z1min, region.z1max)
              for y in (region.z2min, region.z2max))
    return near, far


def _circle_point(region: C.Region, c, r: float) -> tuple[float, float]:
    for k in range(64):
        ang = 2 * math.pi * k / 64
        p = (c[0] + r * math.cos(ang), c[1] + r * math.sin(ang))
        if region.z1min <= p[0] <= region.z1max and region.z2min <= p[1] <= region.z2max:
            return p
    return (c[0] + r, c[1])


def _critical_radial(fd: FieldData, region: C.Region, method: str, max_boxes: int
                     ) -> C.CriticalSearch | None:
    c = _radial_center(fd)
    if c is None:
        return None
    cx, cy = sp.Rational(c[0]), sp.Rational(c[1])
    prof = sp.simplify(fd.J.subs({S.z1: cx + _DEG, S.z2: cy}, simultaneous=True))
    dj, ddj = sp.diff(prof, _DEG), sp.diff(prof, _DEG, 2)
    dj_i, dj_np = compile_both([dj], [_DEG])
    ddj_i, _ = compile_both([ddj], [_DEG])
    prof_i, _ = compile_both([prof], [_DEG])
    near, far = _distance_range(region, c)
    lo = max(near, region.exclude_radius or 0.0)
    scale = max(region.z1max - region.z1min, region.z2max - region.z2min)
    lo_eff = max(lo, 1e-9 * scale)
    points: list[C.CriticalPoint] = []
    undecided: list = []
    if method == "interval":
        roots, und = C.roots_1d_interval(dj_i, ddj_i, lo_eff, far, max_boxes=max_boxes)
        undecided = [[list(u)] for u in und]
        how = "IVT and monotonicity of the radial profile (ball arithmetic)"
    else:
        roots = C.roots_1d_grid(dj_np, dj_i, lo_eff, far)
        how = "sign change of the radial profile on a grid, confirmed in arb (IVT)"
    for a, b in roots:
        with working_precision(128):
            dd = ddj_i(ball(a, b))[0]
            jv = prof_i(exact_ball(0.5 * (a + b)))[0]
        kind = "circle of maxima" if dd < 0 else "circle of minima" if dd > 0 else "circle"
        r = 0.5 * (a + b)
        points.append(C.CriticalPoint(_circle_point(region, c, r), None, kind,
                                      f"{how}: radius in [{a:.12g}, {b:.12g}] m", float(jv.mid()),
                                      radius=r, radius_bounds=(a, b)))
    # the center itself
    if lo == 0.0 and region.contains(*c):
        sub = {S.z1: cx, S.z2: cy}
        try:
            gvals = [sp.simplify(g.subs(sub)) for g in fd.grad]
        except (ZeroDivisionError, ValueError):
            gvals = [sp.nan, sp.nan]
        if all(v == 0 for v in gvals):
            kind = _exact_kind(fd, (cx, cy))
            Jc = sp.simplify(fd.J.subs(sub))
            if kind == "degenerate":
                kind = _degenerate_kind(fd, region, (cx, cy), Jc, max_boxes)
            points.insert(0, C.CriticalPoint(c, None, kind, "exact (center of a radial field)",
                                             float(Jc)))
        elif not all(v.is_finite for v in gvals):
            undecided.append([[c[0], c[0]], [c[1], c[1]]])
    return C.CriticalSearch(tuple(points), complete=(method == "interval" and not undecided),
                            undecided=tuple(undecided), boxes=0,
                            method=(f"radial field about ({c[0]:g}, {c[1]:g}) (checked "
                                    "symbolically): zeros of the radial profile j'(d) for d in "
                                    f"[{lo:g}, {far:.4g}] m"))


def critical_points(fld: Field, region: C.Region, method: str = "interval", *,
                    max_boxes: int = 20000, grid_n: int = 201,
                    _fd: FieldData | None = None) -> C.CriticalSearch:
    """Every critical point (grad J = 0) of `fld` in `region`, located and classified.

    Parameters
    ----------
    fld : Field
        The field.
    region : certify.Region
        Where to look.
    method : {"interval", "grid"}
        ``interval``: resultants for polynomials, the radial profile for
        radial fields, otherwise interval exclusion and Krawczyk; complete
        when it says so. ``grid``: grid search, Newton, Krawczyk (never
        complete).
    max_boxes : int
        Interval budget.
    grid_n : int
        Grid points per axis (grid method).

    Returns
    -------
    certify.CriticalSearch
    """
    fd = _fd or field_data(fld)
    key = ("crit", region, method, max_boxes, grid_n)
    if key in fd.cache:
        return fd.cache[key]
    assert fd.grad_i is not None and fd.hess_i is not None  # set by field_data
    assert fd.grad_np is not None and fd.hess_np is not None
    res = None
    if method == "interval":
        res = _critical_resultant(fd, region, max_boxes)
        if res is None:
            res = _critical_radial(fd, region, "interval", max_boxes)
        if res is None:
            res = C.critical_points_interval(fd.grad_i, fd.hess_i, region, J=fd.J_i,
                                             max_boxes=max_boxes)
    else:
        res = C.critical_points_grid(fd.grad_np, fd.hess_np, fd.grad_i, fd.hess_i, region,
                                     J=fd.J_i, n=grid_n)
        rad = None if fd.J.is_polynomial(S.z1, S.z2) else _critical_radial(fd, region, "grid",
                                                                             max_boxes)
        if rad is not None:
            keep = [p for p in res.points if p.certified and not _on_circles(p, rad)]
            res = C.CriticalSearch(tuple(list(rad.points) + keep), complete=False,
                                   boxes=res.boxes, method=res.method + "; " + rad.method)
    fd.cache[key] = res
    return res


def _on_circles(p: C.CriticalPoint, rad: C.CriticalSearch) -> bool:
    return any(q.radius is not None and abs(math.hypot(*p.point) - q.radius) < 1e-6
               for q in rad.points)
