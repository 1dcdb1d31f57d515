"""Global verdicts: each hypothesis of the propositions over the whole plane.

:func:`sourceseek.studies.claims.check_field` first decides every claim on a
box (the default region); this module turns those box verdicts into verdicts
about the whole plane (for the fan: its whole active area d >= d_min) and
every heading, as the propositions state them. A result has ``scope="global"``;
``holds`` is then a proof over the whole plane, ``fails`` carries a witness
(a witness anywhere in the plane refutes a statement about the whole plane),
and ``undecided`` says what is missing.

How the proof reaches infinity
------------------------------
*Polynomial fields* (rational coefficients): exact algebra
(:mod:`sourceseek.symbolic.polynomial`). Critical points: the resultants'
real roots are isolated exactly over the whole line (a Cauchy bound gives the
box that holds them all), each candidate decided exactly or by Krawczyk; a
common factor of J_z1 and J_z2 is a curve of critical points, whose real
points are isolated exactly. Nonnegativity of a polynomial: exact structural
certificates, else the box proof combined with the compactified exterior.

*Any field*: compactification. With z = (cos phi, sin phi) / s, the exterior
r >= R of the box's inscribed disk is s in (0, 1/R], phi in a full turn. A
quantity g (times s^k, chosen so that it stays bounded as s -> 0; for a
polynomial of degree m, k = m makes it a polynomial in s, cos phi, sin phi)
is proved positive there by the same interval branch-and-bound. The
enclosures hold wherever the expression is defined, so s = 0 itself (no
point of the plane) does no harm; where the transformed expression is not
bounded the proof fails and the verdict is ``undecided``.

Tests for ``strictly_concave`` (by its definition: J(m) > (J(a) + J(b)) / 2 at
the midpoint m of any a != b):

* ``hessian_negative_definite``: -J_z1z1 > 0 and det H > 0 everywhere
  (sufficient);
* ``hessian_nsd_no_affine_segment`` (polynomials): H negative semidefinite
  everywhere and J affine on no segment. Along p + t u, d^2/dt^2 J is a
  polynomial in t whose top coefficient is n (n - 1) L(u), L the leading form
  of J; so J can be affine on a segment only in a direction where L vanishes,
  and those directions are checked one by one;
* refutations: a point where H is not negative semidefinite (J_z1z1 > 0,
  J_z2z2 > 0 or det H < 0, exact for polynomials), or a line on which J is
  affine (an exact midpoint equality).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
from dataclasses import replace
from fractions import Fraction

import sympy as sp

from sourceseek.numeric import certify as C
from sourceseek.studies.critical import FieldData, _critical_resultant, compile_both
from sourceseek.symbolic import polynomial as PL
from sourceseek.symbolic import symbols as S

__all__ = ["EXTERIOR_BUDGET", "exterior_positive", "globalize"]

_s = sp.Symbol("s", positive=True)
_phi = sp.Symbol("phi", real=True)
#: Boxes per exterior (compactified) proof.
EXTERIOR_BUDGET = 4000
_POWERS = (2, 0, 1)


def _polar(expr: sp.Expr) -> sp.Expr:
    return expr.subs({S.z1: sp.cos(_phi) / _s, S.z2: sp.sin(_phi) / _s}, simultaneous=True)


def _forms(expr: sp.Expr, k: int | sp.Rational) -> list[sp.Expr]:
    """Candidate forms of s^k expr(cos phi / s, sin phi / s), each tried in turn."""
    q = _s**k * _polar(expr)
    out = []
    for f in (lambda e: sp.expand(sp.powsimp(e)), lambda e: sp.cancel(sp.together(e)),
              lambda e: sp.expand(sp.powsimp(sp.cancel(sp.together(sp.expand(e)))))):
        try:
            e = f(q)
        except (TypeError, ValueError, NotImplementedError, sp.PolynomialError):
            continue
        if sp.count_ops(e) <= 3000 and e not in out:
            out.append(e)
    return out


def exterior_positive(expr: sp.Expr, R: float, *, strict: bool, label: str,
                      powers: tuple = _POWERS, budget: int = EXTERIOR_BUDGET,
                      multipliers: bool = True) -> tuple[bool, str]:
    """Prove expr > 0 (>= 0) at every point with |z| >= R, by compactification.

    Proving s^k expr > 0 on the closed box s in [0, 1/R] x phi (finitely many
    boxes, each with a positive lower bound) gives s^k expr >= m > 0, i.e.
    expr >= m |z|^k there. With `multipliers` (non-polynomials), the sign
    alone is also tried through the positive factors (1 + |z|^2)^(m/2), which
    proves the sign but no such growth bound.

    Returns
    -------
    (proved, how) : (bool, str)
    """
    s_hi = math.nextafter(1.0 / R, math.inf)
    dummy = C.Region(-1.0, 1.0, -1.0, 1.0)
    if PL.is_polynomial(expr):
        powers = (sp.Poly(sp.expand(expr), S.z1, S.z2).total_degree(),)
    tried = []
    for k in powers:
        for q in _forms(expr, k):
            try:
                ifn, nfn = compile_both([q], [_s, _phi])
            except (TypeError, KeyError, ValueError, NotImplementedError):
                continue
            system = C.InequalitySystem(label, ("s", "phi"), (f"s^{k} ({label})",), (strict,),
                                        ifn, nfn, {"s": (0.0, s_hi), "phi": C.THETA_RANGE})
            res = C.interval_inequalities(system, dummy, max_boxes=budget)
            if res.status == "holds":
                return True, (f"{label} {'>' if strict else '>='} 0 for |z| >= {R:g}: with z = "
                              f"(cos phi, sin phi)/s, s^{k} ({label}) = {sp.sstr(q)[:160]} "
                              f"proved {'>' if strict else '>='} 0 on s in [0, 1/{R:g}], "
                              f"phi in a full turn ({res.boxes} boxes)")
            tried.append(k)
    if multipliers and not PL.is_polynomial(expr):
        # the sign is that of (1 + |z|^2)^(m/2) expr: a positive factor that can cancel a decay
        for m in (1, 2, 3, 4):
            e = sp.expand(expr * (1 + S.z1**2 + S.z2**2) ** sp.Rational(m, 2))
            for q in _forms(e, 0):
                try:
                    ifn, nfn = compile_both([q], [_s, _phi])
                except (TypeError, KeyError, ValueError, NotImplementedError):
                    continue
                lab = f"(1 + |z|^2)^({m}/2) ({label})"
                system = C.InequalitySystem(label, ("s", "phi"), (lab,), (strict,), ifn, nfn,
                                            {"s": (0.0, s_hi), "phi": C.THETA_RANGE})
                res = C.interval_inequalities(system, dummy, max_boxes=budget // 4)
                if res.status == "holds":
                    return True, (f"{label} {'>' if strict else '>='} 0 for |z| >= {R:g}: with "
                                  f"z = (cos phi, sin phi)/s, {lab} = {sp.sstr(q)[:160]} proved "
                                  f"{'>' if strict else '>='} 0 on s in [0, 1/{R:g}], phi in a "
                                  f"full turn ({res.boxes} boxes)")
    return False, (f"{label}: no exterior proof for |z| >= {R:g} (compactified with s^k, "
                   f"k in {sorted(set(tried)) or list(powers)}, and with the factors "
                   "(1 + |z|^2)^(m/2), m = 1..4, for a non-polynomial: not proved or not "
                   "bounded as s -> 0)")


def _exterior_lower_bound(expr: sp.Expr, R: float, n_s: int = 16, n_phi: int = 128
                          ) -> float | None:
    """A rigorous lower bound of expr on |z| >= R (enclosures on a cover), or None."""
    s_hi = math.nextafter(1.0 / R, math.inf)
    for q in _forms(expr, 0):
        try:
            ifn, _ = compile_both([q], [_s, _phi])
        except (TypeError, KeyError, ValueError, NotImplementedError):
            continue
        lo_all = math.inf
        a0, b0 = C.THETA_RANGE
        for i in range(n_s):
            for j in range(n_phi):
                lo = [s_hi * i / n_s, a0 + (b0 - a0) * j / n_phi]
                hi = [s_hi * (i + 1) / n_s if i + 1 < n_s else s_hi,
                      a0 + (b0 - a0) * (j + 1) / n_phi if j + 1 < n_phi else b0]
                v = ifn.on_box(lo, hi)[0]
                lo_all = min(lo_all, C.lower(v))
                if not math.isfinite(lo_all):
                    break
            if not math.isfinite(lo_all):
                break
        if math.isfinite(lo_all):
            return lo_all
    return None


def _radius(region: C.Region) -> float:
    """Radius of the largest disk about the origin inside the region's box."""
    return min(-region.z1min, region.z1max, -region.z2min, region.z2max)


# --- global positivity ----------------------------------------------------------------


def _global_positive(expr: sp.Expr, strict: bool, box_ok: bool, region: C.Region,
                     label: str) -> tuple[bool, str]:
    """Expr > 0 (>= 0) on the whole plane: exact certificate, or box proof + exterior."""
    if PL.is_polynomial(expr):
        cert = PL.nonnegativity_certificate(expr, strict=strict)
        if cert is not None:
            return True, f"{label}: exact: {cert}"
    else:
        cert = _structural_positive(expr)
        if cert is not None:
            return True, f"{label}: exact: {cert}"
    R = _radius(region)
    if not box_ok:
        return False, f"{label}: not proved on the box"
    if R <= 0:
        return False, f"{label}: the box holds no disk about the origin"
    ok, how = exterior_positive(expr, R, strict=strict, label=label)
    return ok, (f"{label}: proved on the box and {how}" if ok else how)


def _structural_positive(expr: sp.Expr) -> str | None:
    """Whether expr > 0 wherever defined, exactly: a product of positive factors.

    Factors: positive constants; exp of anything real; powers of polynomials with an exact
    proof of positivity (:func:`polynomial.nonnegativity_certificate`, strict).
    """
    try:
        f = sp.factor(sp.cancel(sp.together(expr)))
    except (sp.PolynomialError, TypeError, ValueError, NotImplementedError):
        return None
    if sp.count_ops(f) > 2000:
        return None
    for a in sp.Mul.make_args(f):
        if a.is_number:
            if not (a.is_real and a > 0):
                return None
            continue
        base, ex = a.as_base_exp()
        if base == sp.E:
            if ex.is_extended_real is False:
                return None
            continue
        if not (ex.is_Rational and PL.is_polynomial(base)
                and PL.nonnegativity_certificate(base, strict=True) is not None):
            return None
    return (f"= {sp.sstr(f)[:200]}: a product of positive constants, exponentials and powers of "
            "polynomials proved positive")


def _rat(x: float) -> sp.Rational:
    return sp.Rational(x)


def _exact_hessian_refutes(fd: FieldData, w: dict) -> bool | None:
    """For a polynomial: whether H at the witness (exact binary point) is not NSD, exactly."""
    if not PL.is_polynomial(fd.J):
        return None
    sub = {S.z1: _rat(w["z1"]), S.z2: _rat(w["z2"])}
    h11, h12, h22 = (sp.expand(h.subs(sub)) for h in fd.hess)
    return bool(h11 > 0 or h22 > 0 or h11 * h22 - h12**2 < 0)


def far_hessian_witness(fd: FieldData, region: C.Region) -> dict | None:
    """A point outside the box where the Hessian is not negative semidefinite, confirmed.

    Searched on circles of radius 2^k R (k = 0..24, 720 angles each) in floats;
    a candidate is confirmed exactly (polynomials: rational arithmetic at the
    binary point) or in ball arithmetic at :data:`certify.WITNESS_PRECISION` bits.
    """
    import numpy as np

    assert fd.hess_np is not None and fd.hess_i is not None
    R = max(_radius(region), 1.0)
    ang = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    poly = PL.is_polynomial(fd.J)
    for k in range(25):
        r = R * 2.0**k
        x, y = r * np.cos(ang), r * np.sin(ang)
        with np.errstate(all="ignore"):
            h = [np.broadcast_to(np.asarray(v, dtype=float), x.shape) for v in fd.hess_np(x, y)]
            det = h[0] * h[2] - h[1] ** 2
            bad = (h[0] > 0) | (h[2] > 0) | (det < 0)
        for i in np.flatnonzero(bad)[:8]:
            p = (float(x[i]), float(y[i]))
            w: dict[str, object] = {"z1": p[0], "z2": p[1]}
            if poly:
                if not _exact_hessian_refutes(fd, w):
                    continue
                how = "exact rational arithmetic at this binary point"
            else:
                from sourceseek.codegen.interval import exact_ball, working_precision
                with working_precision(C.WITNESS_PRECISION):
                    H = fd.hess_i(exact_ball(p[0]), exact_ball(p[1]))
                    dd = H[0] * H[2] - H[1] * H[1]
                if not bool(H[0] > 0 or H[2] > 0 or dd < 0):
                    continue
                how = f"ball arithmetic at {C.WITNESS_PRECISION} bits"
            hf = [float(v) for v in (h[0][i], h[1][i], h[2][i])]
            w.update({"quantity": "Hessian", "value": float(det[i]),
                      "hessian": [[hf[0], hf[1]], [hf[1], hf[2]]], "refutes_concavity": True,
                      "radius": None, "certified": f"{how}: J_z1z1 > 0, J_z2z2 > 0 or det H < 0",
                      "found": f"on the circle |z| = {r:g}, outside the box"})
            return w
    return None


def _nd_box_ok(box_sc: C.CheckResult) -> bool:
    return box_sc.status == "holds"


def _nsd_on_box(fd: FieldData, region: C.Region, budget: int) -> C.CheckResult:
    h11, h12, h22 = fd.hess
    ifn, nfn = compile_both([-h11, -h22, h11 * h22 - h12**2], [S.z1, S.z2])
    nsd = C.InequalitySystem("concave", ("z1", "z2"), ("-J_z1z1", "-J_z2z2", "det H"),
                             (False, False, False), ifn, nfn)
    return C.interval_inequalities(nsd, region, max_boxes=budget)


def _concavity(fd: FieldData, box_sc: C.CheckResult, region: C.Region, budget: int
               ) -> tuple[C.CheckResult, C.CheckResult]:
    """(strictly_concave, hessian_negative_definite), both global."""
    h11, h12, h22 = fd.hess
    det = sp.expand(h11 * h22 - h12**2) if PL.is_polynomial(fd.J) else h11 * h22 - h12**2
    poly = PL.is_polynomial(fd.J)
    base = dict(box_sc.info)
    w = box_sc.witness

    def res(claim, status, detail, test, witness=None, margin=None, **more):
        info = {**base, "decided_by": test, "box_verdict": box_sc.status, **more}
        return C.CheckResult(claim, region, "interval", status, margin, witness, detail,
                             boxes=box_sc.boxes, info=info, scope="global")

    # Hessian negative definite, globally
    if box_sc.status == "fails" and w is not None:
        hnd = res("hessian_negative_definite", "fails",
                  f"the Hessian is not negative definite at the witness ({box_sc.detail})",
                  "witness", witness=w, margin=box_sc.margin)
        nd_ok, nd_how = False, "refuted"
    else:
        ok1, how1 = _global_positive(-h11, True, _nd_box_ok(box_sc), region, "-J_z1z1")
        ok2, how2 = (_global_positive(det, True, _nd_box_ok(box_sc), region, "det H")
                     if ok1 else (False, ""))
        nd_ok = ok1 and ok2
        nd_how = "; ".join(h for h in (how1, how2) if h)
        hnd = (res("hessian_negative_definite", "holds",
                   f"-J_z1z1 > 0 and det H > 0 on the whole plane: {nd_how}", "global proof",
                   margin=box_sc.margin)
               if nd_ok else
               res("hessian_negative_definite", "undecided",
                   f"not proved on the whole plane: {nd_how} (box verdict: {box_sc.status})",
                   "none"))
    # strict concavity, by its definition
    if w is not None and w.get("refutes_concavity"):
        exact = _exact_hessian_refutes(fd, w)
        if exact is not False:
            how = ("exact rational arithmetic" if exact else
                   f"ball arithmetic at {C.WITNESS_PRECISION} bits")
            return res("strictly_concave", "fails",
                       f"not concave: the Hessian at the witness is not negative semidefinite "
                       f"(J_z1z1 > 0, J_z2z2 > 0 or det H < 0; {how}), so J is not concave "
                       "near it", "hessian_not_nsd_witness", witness=w,
                       margin=box_sc.margin), hnd
    if not nd_ok and (w is None or not w.get("refutes_concavity")):
        fw = far_hessian_witness(fd, region)
        if fw is not None:
            if hnd.status != "fails":
                hnd = res("hessian_negative_definite", "fails",
                          "the Hessian is not negative definite at the witness, found outside "
                          "the box", "far witness", witness=fw)
            return res("strictly_concave", "fails",
                       "not concave: the Hessian at the witness (outside the box) is not "
                       f"negative semidefinite ({fw['certified']})", "hessian_not_nsd_witness",
                       witness=fw), hnd
    if nd_ok:
        return res("strictly_concave", "holds",
                   f"strictly concave: the Hessian is negative definite on the whole plane "
                   f"({nd_how})", "hessian_negative_definite", margin=box_sc.margin), hnd
    if not poly:
        return res("strictly_concave", "undecided",
                   "neither test decided: the Hessian is not proved negative definite on the "
                   f"whole plane ({nd_how}); the semidefinite-and-no-affine-segment test needs "
                   "a polynomial field; no witness refuting concavity found on the box",
                   "none"), hnd
    # polynomial: H NSD everywhere and J affine on no segment
    L, n = PL.leading_form(fd.J)
    if n <= 1:
        return _affine_witness(fd, region, (sp.Integer(1), sp.Integer(0)),
                               (sp.Integer(0), sp.Integer(0)), base, box_sc), hnd
    nsd_box = _nsd_on_box(fd, region, budget)
    if nsd_box.status == "fails" and nsd_box.witness is not None:
        ww = dict(nsd_box.witness)
        if _exact_hessian_refutes(fd, ww):
            ww["refutes_concavity"] = True
            return res("strictly_concave", "fails",
                       "not concave: the Hessian at the witness is not negative semidefinite "
                       "(exact rational arithmetic)", "hessian_not_nsd_witness", witness=ww,
                       margin=nsd_box.margin), hnd
    hows = []
    for lab, e in (("-J_z1z1", -h11), ("-J_z2z2", -h22), ("det H", det)):
        ok, how = _global_positive(e, False, nsd_box.status == "holds", region, lab)
        hows.append(how)
        if not ok:
            return res("strictly_concave", "undecided",
                       f"the Hessian is not proved negative definite ({nd_how}) nor negative "
                       f"semidefinite on the whole plane ({how})", "none"), hnd
    dirs = PL.zero_directions(L)
    assert dirs is not None  # L != 0 for n >= 2
    rational, irrational = dirs
    for u in rational:
        verdict, p = PL.affine_line(fd.J, u)
        if verdict == "line":
            assert p is not None
            return _affine_witness(fd, region, u, p, base, box_sc), hnd
        if verdict == "unknown":
            return res("strictly_concave", "undecided",
                       f"H is negative semidefinite everywhere ({'; '.join(hows)}), but whether "
                       f"J is affine on a segment of direction {tuple(map(str, u))} (where the "
                       f"leading form {sp.sstr(L)} vanishes) is not decided", "none"), hnd
    if irrational:
        return res("strictly_concave", "undecided",
                   f"H is negative semidefinite everywhere, but the leading form {sp.sstr(L)} "
                   f"vanishes in {irrational} irrational direction(s), where an affine segment "
                   "is not ruled out", "none"), hnd
    why = ("the leading form of J, " + sp.sstr(L) + ", vanishes in no real direction"
           if not rational else
           "in each real direction where the leading form " + sp.sstr(L) + " vanishes ("
           + ", ".join(f"({u[0]}, {u[1]})" for u in rational) + "), d^2/dt^2 J(p + t u) has a "
           "nonzero constant coefficient")
    return res("strictly_concave", "holds",
               f"strictly concave: H is negative semidefinite on the whole plane ("
               f"{'; '.join(hows)}) and J is affine on no segment: {why}",
               "hessian_nsd_no_affine_segment"), hnd


def _affine_witness(fd, region, u, p, base, box_sc) -> C.CheckResult:
    a = (p[0], p[1])
    b = (p[0] + 2 * u[0], p[1] + 2 * u[1])
    m = (p[0] + u[0], p[1] + u[1])
    Jv = [sp.expand(fd.J.subs({S.z1: x, S.z2: y})) for x, y in (a, b, m)]
    gap = sp.expand(Jv[2] - (Jv[0] + Jv[1]) / 2)
    assert gap == 0  # J is affine on the line: equality at the midpoint, exactly
    H = [sp.expand(h.subs({S.z1: m[0], S.z2: m[1]})) for h in fd.hess]
    pts = [[float(a[0]), float(a[1])], [float(b[0]), float(b[1])]]
    w = {"z1": float(m[0]), "z2": float(m[1]), "points": pts,
         "exact": [sp.sstr(m[0]), sp.sstr(m[1])], "quantity": "J(m) - (J(a) + J(b))/2",
         "value": 0.0, "hessian": [[float(H[0]), float(H[1])], [float(H[1]), float(H[2])]],
         "refutes_concavity": False, "refutes_strict_concavity": True,
         "certified": "exact rational arithmetic: J(m) = (J(a) + J(b))/2 at the midpoint m"}
    return C.CheckResult("strictly_concave", region, "interval", "fails", 0.0, w,
                         f"not strictly concave: J is affine on the line through "
                         f"({sp.sstr(p[0])}, {sp.sstr(p[1])}) in direction ({u[0]}, {u[1]}); at "
                         f"a = {pts[0]}, b = {pts[1]} the midpoint gives "
                         "J(m) = (J(a) + J(b))/2 exactly",
                         boxes=box_sc.boxes,
                         info={**base, "decided_by": "affine_segment_midpoint",
                               "box_verdict": box_sc.status}, scope="global")


# --- critical points over the whole plane ------------------------------------------------


def _degenerate_global(fd: FieldData):
    def classify(p, Jp):
        if PL.nonnegativity_certificate(Jp - fd.J) is not None:
            return "global maximum (degenerate)"
        if PL.nonnegativity_certificate(fd.J - Jp) is not None:
            return "global minimum (degenerate)"
        return "degenerate"
    return classify


def _out(x: Fraction) -> float:
    v = float(x)
    return math.nextafter(v, math.inf) if Fraction(v) < x else v


def global_critical_polynomial(fd: FieldData, budget: int) -> dict:
    """Every real critical point of a polynomial field, over the whole plane.

    Returns
    -------
    dict
        ``search`` (CriticalSearch or None), ``curve`` (list of exact boxes of
        real points of a curve of critical points, or None), ``why`` (when
        undecided), ``how``.
    """
    g1, g2 = (sp.Poly(e, S.z1, S.z2, domain="QQ") for e in fd.grad)
    h = None
    if g1.is_zero and g2.is_zero:
        h = sp.Integer(0)
    elif g1.is_zero or g2.is_zero:
        h = (g2 if g1.is_zero else g1).as_expr()
    else:
        gg = sp.gcd(g1, g2)
        if gg.total_degree() > 0:
            h = gg.as_expr()
    if h is not None and h.is_number and h != 0:  # J_z1 or J_z2 a nonzero constant
        empty = C.CriticalSearch((), complete=True, undecided=(), boxes=0,
                                 method=f"a component of grad J is the nonzero constant {h}")
        return {"search": empty, "curve": None, "how": empty.method}
    if h is not None:
        pts = PL.curve_points(h) if h != 0 else [((Fraction(0),) * 2, (Fraction(0),) * 2),
                                                 ((Fraction(1),) * 2, (Fraction(0),) * 2)]
        if len(pts) >= 2:
            return {"search": None, "curve": pts, "how": f"J_z1 and J_z2 share the factor "
                    f"{sp.sstr(h)}: its real zeros are critical points (isolated exactly on "
                    "lines z1 = const)"}
        return {"search": None, "curve": None,
                "why": f"J_z1 and J_z2 share the factor {sp.sstr(h)}, and fewer than two of its "
                       "real points were found"}
    R1 = sp.Poly(sp.resultant(g1.as_expr(), g2.as_expr(), S.z2), S.z1, domain="QQ")
    R2 = sp.Poly(sp.resultant(g1.as_expr(), g2.as_expr(), S.z1), S.z2, domain="QQ")
    if R1.is_zero or R2.is_zero:
        return {"search": None, "curve": None, "why": "a resultant vanishes identically"}
    B = max(PL.root_bound(R1) if R1.degree() > 0 else Fraction(1),
            PL.root_bound(R2) if R2.degree() > 0 else Fraction(1)) + 1
    b = _out(B)
    big = C.Region(-b, b, -b, b)
    cs = _critical_resultant(fd, big, budget, classify=_degenerate_global(fd))
    if cs is None:
        return {"search": None, "curve": None,
                "why": "the resultant method does not apply (degree above 12)"}
    return {"search": cs, "curve": None,
            "how": f"{cs.method}, over the whole plane (every real root of the resultants lies "
                   f"in |x| <= {float(B):.6g}, Cauchy's bound)"}


# --- the claims ------------------------------------------------------------------------


def _structural_nonpositive(expr: sp.Expr) -> str | None:
    """Expr <= 0 identically: a negative constant times even powers (from the factored form)."""
    f = sp.factor(expr)
    sign = 1
    for a in sp.Mul.make_args(f):
        if a.is_number:
            if not a.is_real or a == 0:
                return None
            sign *= 1 if a > 0 else -1
            continue
        base, ex = a.as_base_exp()
        if base == sp.E and ex.is_extended_real is not False:
            continue  # exp(real) > 0
        if not (ex.is_Integer and (ex % 2 == 0 or base.is_nonnegative)):
            return None
        if not base.is_extended_real and base.is_extended_real is not None:
            return None
    if sign < 0:
        return (f"{sp.sstr(f)}: a negative constant times even powers of real expressions and "
                "powers of nonnegative ones (wherever J is defined)")
    return None


def _global_from_structure(box: C.CheckResult, core: sp.Expr, what: str) -> C.CheckResult:
    why = _structural_nonpositive(core)
    if why is not None:
        return replace(box, status="holds", witness=None, scope="global",
                       detail=f"{what} <= 0 at every point and heading (and for all gains > 0): "
                              f"{why}; box check: {box.detail}",
                       info={**box.info, "decided_by": "exact factorization"})
    if box.status == "fails":
        return replace(box, scope="global")
    return replace(box, status="undecided", witness=None, scope="global",
                   detail=f"no certificate outside the box (box verdict: {box.status}; "
                          f"{box.detail})", info={**box.info, "box_verdict": box.status})


def globalize(fd: FieldData, box: dict[str, C.CheckResult], region: C.Region, budget: int,
              extra: dict) -> dict[str, C.CheckResult]:
    """Global verdicts from the box verdicts `box` (on `region`).

    Parameters
    ----------
    fd : FieldData
        The field.
    box : dict of str to CheckResult
        The verdicts on the box.
    region : Region
        The box.
    budget : int
        Interval budget.
    extra : dict
        ``vdot_core`` (the <= 0 quantity of dV/dt), ``averaged_core``,
        ``lasalle_nonzero`` (rho != 0), ``rho``.

    Returns
    -------
    dict of str to CheckResult
        Every claim of `box` (same keys, same order), with
        ``hessian_negative_definite`` after ``strictly_concave``.
    """
    out: dict[str, C.CheckResult] = {}
    poly = PL.is_polynomial(fd.J)
    crit_cache: dict = {}
    sc_cache: dict = {}

    def concavity():
        if not sc_cache:
            b = box.get("strictly_concave")
            if b is None:
                from sourceseek.studies.claims import _check_concave
                b = _check_concave(fd, region, "interval", budget, 202)
            sc_cache["v"] = _concavity(fd, b, region, budget)
        return sc_cache["v"]

    def crit():
        if not crit_cache:
            crit_cache["v"] = _global_critical(fd, box, region, budget, poly, concavity)
        return crit_cache["v"]

    for name, r in box.items():
        if name == "vdot_nonpositive" and extra.get("vdot_core") is not None:
            out[name] = _global_from_structure(r, extra["vdot_core"], "dV/dt")
        elif name == "averaged_vdot_nonpositive" and extra.get("averaged_core") is not None:
            out[name] = _global_from_structure(r, extra["averaged_core"], "dV/dtau")
        elif name == "strictly_concave":
            sc, hnd = concavity()
            out[name] = replace(sc, time_s=r.time_s)
            out["hessian_negative_definite"] = replace(hnd, time_s=r.time_s)
        elif name == "unique_critical_point":
            out[name] = _global_unique(r, crit(), region)
        elif name == "lasalle_only_source":
            out[name] = _global_lasalle(r, crit(), region, extra)
        elif name == "radially_unbounded":
            out[name] = _global_radial(fd, r, region, poly)
        elif name == "quadratic_hypothesis":
            # an exact identity (holds) or a witness (fails): both are about the whole plane
            out[name] = (replace(r, scope="global", info={**r.info, "decided_by": (
                "exact identity" if r.status == "holds" else "witness")})
                if r.status in ("holds", "fails") else replace(r, scope="global"))
        else:
            out[name] = r
    return out


def _global_critical(fd, box, region, budget, poly, concavity) -> dict:
    """The critical set over the whole plane: points, complete?, how, and a curve if any."""
    if poly:
        g = global_critical_polynomial(fd, budget)
        if g.get("curve"):
            return {"points": [], "curve": g["curve"], "complete": False, "how": g["how"],
                    "test": "exact algebra (common factor of the gradient)"}
        if g["search"] is None:
            return {"points": [], "curve": None, "complete": False, "why": g["why"]}
        cs = g["search"]
        return {"points": [p for p in cs.points if p.certified], "all": list(cs.points),
                "curve": None, "complete": cs.complete, "how": g["how"],
                "test": "exact algebra (resultants, real-root isolation)",
                "undecided": len(cs.undecided)}
    from sourceseek.studies.critical import critical_points
    cs = critical_points(fd.fld, region, "interval", max_boxes=budget, _fd=fd)
    cert = [p for p in cs.points if p.certified]
    base = {"points": cert, "all": list(cs.points), "curve": None,
            "undecided": len(cs.undecided)}
    if any(p.radius is not None for p in cert) or len(cert) >= 2:
        return {**base, "complete": False, "how": f"on the box: {cs.method}"}
    if not cs.complete:
        return {**base, "complete": False, "why": f"the search on the box is incomplete "
                f"({len(cs.undecided)} undecided); {cs.method}"}
    sc, _ = concavity()
    if sc.status == "holds" and len(cert) == 1:
        return {**base, "complete": True, "test": "box search + strict concavity",
                "how": f"on the box: {cs.method}; outside it none, since J is strictly concave "
                       f"on the whole plane ({sc.info.get('decided_by')}), so it has at most "
                       "one critical point"}
    R = _radius(region)
    radial = sp.expand(S.z1 * fd.grad[0] + S.z2 * fd.grad[1])
    ok, how = exterior_positive(-radial, R, strict=True, label="-<grad J, z>")
    if ok:
        return {**base, "complete": True, "test": "box search + compactified exterior",
                "how": f"on the box: {cs.method}; outside |z| >= {R:g}, none: {how}"}
    # look further out: a larger box may hold a second critical point (a refutation)
    from sourceseek.studies.claims import make_region
    big = make_region(fd.fld, [8.0 * b for b in region.bounds])
    cs2 = critical_points(fd.fld, big, "interval", max_boxes=budget, _fd=fd)
    cert2 = [p for p in cs2.points if p.certified]
    if any(p.radius is not None for p in cert2) or len(cert2) >= 2:
        return {"points": cert2, "all": list(cs2.points), "curve": None, "complete": False,
                "undecided": len(cs2.undecided), "test": "search on a larger box",
                "how": f"on the box {big.describe()}: {cs2.method}"}
    return {**base, "complete": False, "why": f"no critical point excluded outside the box: "
            f"{how}; a search on {big.describe()} found {len(cert2)} certified critical "
            "point(s)"}


def _pt_list(ps):
    return [p.to_dict() for p in ps]


def _global_unique(box: C.CheckResult, g: dict, region: C.Region) -> C.CheckResult:
    from sourceseek.studies.claims import _point_witness
    info = {**box.info, "box_verdict": box.status, "decided_by": g.get("test", "none")}
    if box.status == "fails" and box.witness is not None:
        # two or more critical points, or a circle, in the box: false on the plane too
        return replace(box, scope="global", info={**info, "decided_by": "witness in the box"})
    if g.get("curve"):
        (x0, x1), (y0, y1) = g["curve"][0]
        w = {"z1": float(x0), "z2": 0.5 * (float(y0) + float(y1)), "theta": 0.0,
             "kind": "curve of critical points", "enclosure": [[_lo(x0), _out(x1)],
                                                                [_lo(y0), _out(y1)]],
             "points": [[[float(a), float(b)], [float(c), float(d)]]
                        for (a, b), (c, d) in g["curve"]],
             "certified": "exact real-root isolation on the common factor of J_z1, J_z2"}
        return C.CheckResult("unique_critical_point", region, "interval", "fails", None, w,
                             f"infinitely many critical points: {g['how']}",
                             time_s=box.time_s, boxes=box.boxes,
                             info={**info, "critical_set": "curve"}, scope="global")
    pts = g["points"]
    circles = [p for p in pts if p.radius is not None]
    if circles or len(pts) >= 2:
        non_max = [p for p in pts if not p.is_maximizer]
        w = circles[0] if circles else (non_max[0] if non_max else pts[1])
        return C.CheckResult("unique_critical_point", region, "interval", "fails", None,
                             _point_witness(w),
                             f"{len(pts)} certified critical points"
                             + (" (circles: not isolated)" if circles else "")
                             + f"; {g.get('how', '')}", time_s=box.time_s, boxes=box.boxes,
                             info={**info, "critical_points": _pt_list(g.get("all", pts))},
                             scope="global")
    if g["complete"]:
        if len(pts) == 1:
            p = pts[0]
            return C.CheckResult("unique_critical_point", region, "interval", "holds", None,
                                 None, f"exactly one critical point on the whole plane, at "
                                 f"({p.point[0]:.6g}, {p.point[1]:.6g}) ({p.kind}); {g['how']}",
                                 time_s=box.time_s, boxes=box.boxes,
                                 info={**info, "critical_points": _pt_list(g["all"]),
                                       "complete": True}, scope="global")
        return C.CheckResult("unique_critical_point", region, "interval", "fails", None, None,
                             f"no critical point on the whole plane; {g['how']}",
                             time_s=box.time_s, boxes=box.boxes, info={**info, "no_point": True,
                                                      "critical_points": [], "complete": True},
                             scope="global")
    return C.CheckResult("unique_critical_point", region, "interval", "undecided", None, None,
                         f"{len(pts)} certified critical point(s) found; not decided on the "
                         f"whole plane: {g.get('why', 'search incomplete')}",
                         time_s=box.time_s, boxes=box.boxes,
                         info={**info, "critical_points": _pt_list(g.get("all", pts)),
                               "complete": False}, scope="global")


def _lo(x: Fraction) -> float:
    v = float(x)
    return math.nextafter(v, -math.inf) if Fraction(v) > x else v


_ISOLATED_MAX = ("maximum", "global maximum (degenerate)")


def _global_lasalle(box: C.CheckResult, g: dict, region: C.Region, extra: dict
                    ) -> C.CheckResult:
    from sourceseek.studies.claims import _point_witness
    info = {**box.info, "box_verdict": box.status, "decided_by": g.get("test", "none")}
    red = box.detail.split(";")[0]
    if box.status == "fails" and box.witness is not None:
        # a critical point that is not an isolated maximizer: false on the plane too
        return replace(box, scope="global", info={**info, "decided_by": "witness in the box"})
    if g.get("curve"):
        (x0, x1), (y0, y1) = g["curve"][0]
        w = {"z1": float(x0), "z2": 0.5 * (float(y0) + float(y1)), "theta": 0.0,
             "kind": "curve of critical points", "M": 0.0, "Mdot": 0.0,
             "enclosure": [[_lo(x0), _out(x1)], [_lo(y0), _out(y1)]],
             "certified": "exact real-root isolation on the common factor of J_z1, J_z2"}
        return C.CheckResult("lasalle_only_source", region, "interval", "fails", None, w,
                             f"{red}; but J has a curve of critical points (not isolated "
                             f"maximizers): {g['how']}", time_s=box.time_s, boxes=box.boxes,
                             info=info, scope="global")
    pts = g["points"]
    others = [p for p in pts if p.kind not in _ISOLATED_MAX and p.kind != "degenerate"]
    if others:
        w = others[0]
        return C.CheckResult("lasalle_only_source", region, "interval", "fails", None,
                             _point_witness(w, M=0.0, Mdot=0.0),
                             f"{red}; but J has critical points that are not isolated "
                             "maximizers: " + ", ".join(
                                 f"{p.kind} at ({p.point[0]:.6g}, {p.point[1]:.6g})"
                                 for p in others) + f"; {g.get('how', '')}",
                             time_s=box.time_s, boxes=box.boxes,
                             info={**info, "critical_points": _pt_list(g.get("all", pts))},
                             scope="global")
    unknown = [p for p in pts if p.kind == "degenerate"]
    if g["complete"] and pts and not unknown and extra.get("lasalle_nonzero"):
        return C.CheckResult("lasalle_only_source", region, "interval", "holds", None, None,
                             f"{red}; every critical point on the whole plane is an isolated "
                             "maximizer: " + ", ".join(
                                 f"{p.kind} at ({p.point[0]:.6g}, {p.point[1]:.6g})"
                                 for p in pts) + f"; {g['how']}", time_s=box.time_s,
                             boxes=box.boxes,
                             info={**info, "critical_points": _pt_list(g["all"]),
                                   "complete": True}, scope="global")
    if g["complete"] and not pts:
        return C.CheckResult("lasalle_only_source", region, "interval", "fails", None, None,
                             f"{red}; but J has no critical point on the whole plane: there is "
                             f"no source to converge to; {g['how']}", time_s=box.time_s,
                             boxes=box.boxes, info={**info, "no_point": True,
                                                    "critical_points": []}, scope="global")
    why = []
    if not g["complete"]:
        why.append(g.get("why", "critical-point search incomplete"))
    if unknown:
        why.append(f"{len(unknown)} degenerate critical point(s) of undecided type")
    if not extra.get("lasalle_nonzero"):
        why.append("rho not shown nonzero")
    if g["complete"] and not pts:
        why.append("no critical point on the whole plane (no source to converge to)")
    return C.CheckResult("lasalle_only_source", region, "interval", "undecided", None, None,
                         f"{red}; " + "; ".join(why), time_s=box.time_s, boxes=box.boxes,
                         info={**info, "critical_points": _pt_list(g.get("all", pts))},
                         scope="global")


def _global_radial(fd: FieldData, box: C.CheckResult, region: C.Region, poly: bool
                   ) -> C.CheckResult:
    """Radial unboundedness over the whole plane.

    It is a statement at infinity: the box check already is global where it
    decided (leading forms, sums of squares, a ray certified at s = 0).
    """
    if box.status in ("holds", "fails"):
        d = box.detail
        test = ("sum-of-squares properness" if "sum of c_i q_i^2" in d else
                "leading form positive definite" if "positive definite" in d else
                "leading form negative in a direction" if "negative along" in d else
                "bounded ray (ball arithmetic at s = 0)" if "along the whole ray" in d else
                "J constant" if "constant" in d else "leading form")
        return replace(box, scope="global", info={**box.info, "decided_by": test})
    negJ = -fd.J
    r2 = S.z1**2 + S.z2**2
    for k in (sp.Integer(1), sp.Rational(1, 4), sp.Rational(1, 100)):
        D = sp.expand(negJ - k * r2)
        if poly:
            c0 = sp.Poly(D, S.z1, S.z2, domain="QQ").coeff_monomial(1)
            cert = PL.nonnegativity_certificate(D - c0)
            if cert is not None:
                return replace(box, status="holds", scope="global",
                               detail=f"-J >= {sp.sstr(k)} |z|^2 + {sp.sstr(c0)} on the whole "
                                      f"plane: -J - {sp.sstr(k)} |z|^2 - ({sp.sstr(c0)}) = "
                                      f"{sp.sstr(D - c0)} >= 0 ({cert})",
                               info={**box.info, "decided_by": "one-line bound (exact)"})
        else:
            R = _radius(region)
            lb = _exterior_lower_bound(D, R) if R > 0 else None
            if lb is not None:
                return replace(box, status="holds", scope="global",
                               detail=f"-J >= {sp.sstr(k)} |z|^2 + ({lb:.6g}) for |z| >= {R:g} "
                                      "(compactified, z = (cos phi, sin phi)/s; rigorous "
                                      "enclosures of -J - k |z|^2 on a cover of s in [0, 1/R] "
                                      "x a full turn), so -J -> infinity",
                               info={**box.info, "decided_by": "one-line bound (compactified)",
                                     "lower_bound": lb})
    if not poly:
        R = _radius(region)
        for p in (2, 1, sp.Rational(1, 2)):
            ok, how = exterior_positive(negJ, R, strict=True, label="-J", powers=(p,),
                                        budget=3000, multipliers=False) if R > 0 else (
                False, "")
            if ok:
                return replace(box, status="holds", scope="global",
                               detail=f"-J >= c |z|^{p} with c > 0 for |z| >= {R:g}: {how}",
                               info={**box.info, "decided_by": "compactified growth bound"})
    if poly:
        L, n = PL.leading_form(negJ)
        dirs = PL.zero_directions(L)
        for u in [v for d in (dirs[0] if dirs else []) for v in (d, (-d[0], -d[1]))]:
            t = sp.Symbol("t", real=True)
            ray = sp.Poly(sp.expand(negJ.subs({S.z1: t * u[0], S.z2: t * u[1]},
                                              simultaneous=True)), t)
            if ray.degree() <= 0 or ray.LC() < 0:
                T = 10**6
                val = ray.as_expr().subs(t, T)
                w = {"z1": float(T * u[0]), "z2": float(T * u[1]), "direction": [
                    float(u[0]), float(u[1])], "quantity": "-J", "value": float(val),
                     "ray": sp.sstr(ray.as_expr()),
                     "certified": f"exact: -J(t u) = {sp.sstr(ray.as_expr())} along u = "
                                  f"({u[0]}, {u[1]}), bounded above as t -> infinity"}
                return replace(box, status="fails", scope="global", witness=w,
                               margin=None,
                               detail=f"-J does not tend to infinity along the ray t "
                                      f"({u[0]}, {u[1]}): -J(t u) = {sp.sstr(ray.as_expr())}",
                               info={**box.info, "decided_by": "exact ray"})
    return replace(box, scope="global",
                   detail=f"{box.detail}; no global bound found (tried -J >= k |z|^2 - c, "
                          "k = 1, 1/4, 1/100, and growth bounds -J >= c |z|^p)")


def concavity_on_region(fd: FieldData, box_sc: C.CheckResult
                        ) -> tuple[C.CheckResult, C.CheckResult]:
    """(strictly_concave, hessian_negative_definite) on the box itself (scope ``region``).

    ``hessian_negative_definite`` is the box check as it is. ``strictly_concave``
    is decided by its definition: ``holds`` (on the box) when the Hessian is
    negative definite there; ``fails`` only with a witness that refutes
    concavity (a Hessian that is not negative semidefinite) or, for a
    polynomial, an exact affine line; otherwise ``undecided`` (interval) or
    ``no_violation_found`` (grid): a Hessian that is merely singular somewhere
    does not refute strict concavity.
    """
    hnd = replace(box_sc, claim="hessian_negative_definite")
    w = box_sc.witness
    if box_sc.status != "fails" or (w is not None and w.get("refutes_concavity")):
        return replace(box_sc, info={**box_sc.info, "decided_by": (
            "hessian_negative_definite" if box_sc.status == "holds" else
            "hessian_not_nsd_witness" if box_sc.status == "fails" else "none")}), hnd
    if PL.is_polynomial(fd.J):
        L, n = PL.leading_form(fd.J)
        dirs = [(sp.Integer(1), sp.Integer(0))] if n <= 1 else (PL.zero_directions(L) or
                                                                 ([], 0))[0]
        for u in dirs:
            verdict, p = PL.affine_line(fd.J, u) if n > 1 else ("line", (sp.Integer(0),) * 2)
            if verdict == "line" and p is not None:
                r = _affine_witness(fd, box_sc.region, u, p, dict(box_sc.info), box_sc)
                return replace(r, method=box_sc.method, scope="region", grid=box_sc.grid), hnd
    status = "undecided" if box_sc.method == "interval" else "no_violation_found"
    assert w is not None  # a fails carries a witness
    return replace(box_sc, status=status, witness=None, margin=None,
                   detail=f"the Hessian is not negative definite at ({w['z1']:.6g}, "
                          f"{w['z2']:.6g}) (so hessian_negative_definite fails), but it is "
                          "negative semidefinite there, which does not refute strict "
                          "concavity; no refuting witness found",
                   info={**box_sc.info, "decided_by": "none", "nd_witness": w}), hnd
