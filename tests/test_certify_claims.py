"""The claims of the propositions on the paper's fields and on fields built to violate them.

Every ``fails`` must come with a TRUE witness: each witness is re-checked here
independently, with SymPy in exact rational arithmetic (or 50-digit floats for
non-polynomial fields), from the field's own expression.
"""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from sourceseek.numeric import certify as C
from sourceseek.studies import claims
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS, get_field

z1, z2 = S.z1, S.z2
PAPER_MAPS = ("quadratic", "cubic_valley", "parabolic_valley")


def R(x):
    return sp.Rational(x)  # exact binary value of a float


def hessian_at(J, w):
    H = sp.hessian(J, (z1, z2)).subs({z1: R(w["z1"]), z2: R(w["z2"])})
    return [[sp.N(H[i, j], 50) for j in range(2)] for i in range(2)]


def assert_true_concavity_witness(J, res):
    assert res.status == "fails"
    (a, b), (_, d) = hessian_at(J, res.witness)
    det = a * d - b * b
    assert a >= 0 or det <= 0  # the Hessian is not negative definite there
    if res.witness.get("refutes_concavity"):
        assert a > 0 or d > 0 or det < 0  # and J is not concave there


def assert_true_critical_witness(J, w):
    """The witness is (in) a critical point of J that is not a local maximizer."""
    g = [sp.diff(J, z1), sp.diff(J, z2)]
    if w.get("radius") is not None:  # a circle: the radial profile changes sign
        d = sp.Symbol("d", positive=True)
        prof = sp.diff(J.subs({z1: d, z2: 0}), d)
        lo, hi = w["radius_bounds"]
        assert lo <= w["radius"] <= hi
        assert sp.N(prof.subs(d, R(lo)), 50) * sp.N(prof.subs(d, R(hi)), 50) < 0
        return
    if w.get("enclosure") is None:  # exact point
        assert all(gi.subs({z1: R(w["z1"]), z2: R(w["z2"])}) == 0 for gi in g)
    else:
        sol = sp.nsolve(g, [z1, z2], [w["z1"], w["z2"]], prec=40)
        (x0, x1), (y0, y1) = w["enclosure"]
        assert x0 <= sol[0] <= x1 and y0 <= sol[1] <= y1
    (a, b), (_, d) = hessian_at(J, w)
    assert not (a < 0 and a * d - b * b > 0)  # not a strict local maximum


# --- the paper's fields ----------------------------------------------------------


@pytest.fixture(scope="module")
def interval_checks():
    return {name: claims.check_field(name, method="interval") for name in (*PAPER_MAPS, "fan")}


@pytest.fixture(scope="module")
def grid_checks():
    return {name: claims.check_field(name, method="grid", grid_n=41)
            for name in (*PAPER_MAPS, "fan")}


@pytest.mark.parametrize("name", [*PAPER_MAPS, "fan"])
def test_vdot_nonpositive_is_proved_for_every_paper_field(interval_checks, grid_checks, name):
    r = interval_checks[name].checks["vdot_nonpositive"]
    assert r.status == "holds" and r.margin == 0.0
    assert "k1 treated as a positive parameter" in r.detail
    g = grid_checks[name].checks["vdot_nonpositive"]
    assert g.status == "no_violation_found" and g.margin >= 0


@pytest.mark.parametrize("name", PAPER_MAPS)
def test_lasalle_holds_for_the_maps_of_sec5(interval_checks, grid_checks, name):
    r = interval_checks[name].checks["lasalle_only_source"]
    assert r.status == "holds"
    assert r.info["rho"] == ["-k2", "-k2"] and r.info["reduction_exact"]
    pts = r.info["critical_points"]
    assert len(pts) == 1 and (pts[0]["z1"], pts[0]["z2"]) == (0.0, 0.0)
    g = grid_checks[name].checks["lasalle_only_source"]
    assert g.status == "no_violation_found"
    # the numeric cross-check of the reduction on the grid: dM/dt / |grad J|^2 = -k2
    gr = g.info["grid_ratio"]
    assert gr["points"] > 100
    assert gr["ratio_min"] == pytest.approx(-gr["k2"], rel=1e-6)
    assert gr["ratio_max"] == pytest.approx(-gr["k2"], rel=1e-6)


def test_quadratic_map_every_claim_holds(interval_checks):
    checks = interval_checks["quadratic"].checks
    for name in (*C.CLAIMS, "quadratic_hypothesis", "averaged_vdot_nonpositive"):
        assert checks[name].status == "holds", name
    q = checks["quadratic_hypothesis"].info
    assert q["c1"] == 1.0 and q["c2"] == 1.0 and q["z_star"] == [0.0, 0.0]


def test_cubic_valley_is_not_strictly_concave(interval_checks, grid_checks):
    """The paper says it is (Sec. V.A); its Hessian is indefinite, e.g. at (0.5, 0)."""
    J = FIELDS["cubic_valley"].J
    for checks in (interval_checks, grid_checks):
        r = checks["cubic_valley"].checks["strictly_concave"]
        assert_true_concavity_witness(J, r)
        assert r.witness["refutes_concavity"] is True
    # the example of the issue, from the field's own Hessian: J_z2z2 = 4 z1^3 - 12 z2^2
    H = sp.hessian(J, (z1, z2))
    assert sp.expand(H[1, 1] - (4 * z1**3 - 12 * z2**2)) == 0
    assert H[1, 1].subs({z1: sp.Rational(1, 2), z2: 0}) == sp.Rational(1, 2)


def test_cubic_valley_unique_degenerate_maximum(interval_checks):
    c = interval_checks["cubic_valley"].checks
    u = c["unique_critical_point"]
    assert u.status == "holds"
    (p,) = u.info["critical_points"]
    assert (p["z1"], p["z2"]) == (0.0, 0.0) and p["kind"] == "global maximum (degenerate)"
    assert c["radially_unbounded"].status == "holds"
    assert "semidefinite" in c["radially_unbounded"].detail


def test_parabolic_valley(interval_checks):
    c = interval_checks["parabolic_valley"].checks
    assert_true_concavity_witness(FIELDS["parabolic_valley"].J, c["strictly_concave"])
    assert c["unique_critical_point"].status == "holds"
    assert c["radially_unbounded"].status == "holds"
    assert c["quadratic_hypothesis"].status == "fails"


def test_fan_field_has_circles_of_critical_points(interval_checks, grid_checks):
    """Radial, with a ring of minima and a ring of maxima in d >= 0.5 m."""
    fan = FIELDS["fan"]
    # independent: v'(R) = 0 with R = r_f / d
    p4, p3, p2, p1, _ = (68.54, -102.80, 36.13, 6.41, -0.34)
    Rs = [r.real for r in np.roots([4 * p4, 3 * p3, 2 * p2, p1]) if abs(r.imag) < 1e-12]
    radii = sorted(0.45 / r for r in Rs if r > 0 and 0.45 / r >= 0.5)
    assert len(radii) == 2
    for checks, tol in ((interval_checks, 1e-9), (grid_checks, 5e-3)):
        c = checks["fan"].checks
        u = c["unique_critical_point"]
        assert u.status == "fails"
        circles = [p for p in u.info["critical_points"] if p["radius"] is not None]
        assert [p["radius"] for p in circles] == pytest.approx(radii, rel=tol)
        assert [p["kind"] for p in circles] == ["circle of minima", "circle of maxima"]
        la = c["lasalle_only_source"]
        assert la.status == "fails" and la.witness["kind"] == "circle of minima"
        assert_true_critical_witness(fan.J, la.witness)
        assert_true_concavity_witness(fan.J, c["strictly_concave"])
        w = c["strictly_concave"].witness
        assert math.hypot(w["z1"], w["z2"]) >= 0.5  # in the active area
        ru = c["radially_unbounded"]
        assert ru.status == "fails"
        far = ru.witness
        assert -sp.N(fan.J.subs({z1: R(far["z1"]), z2: R(far["z2"])}), 30) < 1  # -J bounded


def test_averaged_system_vdot(interval_checks):
    r = interval_checks["quadratic"].checks["averaged_vdot_nonpositive"]
    assert r.status == "holds" and r.info["same_for_derived_system"]
    assert set(r.info["positive_factors"]) >= {"a", "k1"}


# --- fields built to violate the claims ----------------------------------------------

SADDLE = "z1**2 - z2**2"
TWO_MAXIMA = "-(z1**2 - 1)**2 - z2**2"
BUMP = "exp(-z1**2 - z2**2)"


@pytest.mark.parametrize("method", ["interval", "grid"])
def test_saddle(method):
    f = get_field(SADDLE)
    c = claims.check_field(f, method=method, grid_n=41).checks
    for name in ("strictly_concave", "radially_unbounded", "lasalle_only_source",
                 "quadratic_hypothesis"):
        assert c[name].status == "fails", name
    assert_true_concavity_witness(f.J, c["strictly_concave"])
    assert_true_critical_witness(f.J, c["lasalle_only_source"].witness)
    w = c["radially_unbounded"].witness
    assert -f.J.subs({z1: R(w["z1"]), z2: R(w["z2"])}) < 0  # -J -> -inf along the ray
    assert all(r.status != "holds" for k, r in c.items() if k in ("strictly_concave",
                                                                     "lasalle_only_source"))


@pytest.mark.parametrize("method", ["interval", "grid"])
def test_two_maxima(method):
    f = get_field(TWO_MAXIMA)
    c = claims.check_field(f, method=method, grid_n=41).checks
    for name in ("strictly_concave", "lasalle_only_source", "unique_critical_point"):
        assert c[name].status == "fails", name
    assert_true_concavity_witness(f.J, c["strictly_concave"])
    assert_true_critical_witness(f.J, c["lasalle_only_source"].witness)
    assert c["lasalle_only_source"].witness["kind"] == "saddle"
    kinds = sorted(p["kind"] for p in c["unique_critical_point"].info["critical_points"])
    assert kinds == ["maximum", "maximum", "saddle"]


@pytest.mark.parametrize("method", ["interval", "grid"])
def test_non_concave_bump(method):
    f = get_field(BUMP)
    c = claims.check_field(f, method=method, grid_n=41).checks
    assert_true_concavity_witness(f.J, c["strictly_concave"])
    assert c["strictly_concave"].witness["refutes_concavity"]
    ru = c["radially_unbounded"]
    assert ru.status == "fails"  # J -> 0: -J is bounded on a ray
    lo, hi = ru.witness["bound"]
    assert hi <= 1e-300
    assert c["vdot_nonpositive"].status in ("holds", "no_violation_found")


def test_a_wrong_vdot_is_refuted():
    """Mutation: the certifier must not prove a positive quantity <= 0."""
    expr = (z1 * sp.cos(S.theta) + z2 * sp.sin(S.theta)) ** 2 + sp.Rational(1, 10**6)
    system, _ = claims.expression_claim(expr, [z1, z2, S.theta], {"theta": C.THETA_RANGE})
    r = C.interval_inequalities(system, claims.default_region(FIELDS["quadratic"]))
    assert r.status == "fails" and r.witness["value"] < 0  # the quantity is -(expr) >= 0
    w = r.witness
    exact = expr.subs({z1: R(w["z1"]), z2: R(w["z2"]), S.theta: R(w["theta"])})
    assert sp.N(exact, 50) > 0


def test_expression_claim_splits_positive_factors_and_needs_values():
    a, k = S.a, S.k1
    system, info = claims.expression_claim(-a * k * z1**2, [z1, z2], positive=(a, k))
    assert sorted(info["positive_factors"]) == ["a", "k1"]
    assert C.interval_inequalities(system, claims.default_region(FIELDS["quadratic"])
                                   ).status == "holds"
    from sourceseek.core.errors import ParameterError

    with pytest.raises(ParameterError):
        claims.expression_claim(-S.c1 * z1**2 + S.c2, [z1, z2])
    with pytest.raises(ParameterError):
        claims.expression_claim(z1, [z1], relation="==0")


def test_ring_of_maxima_polynomial():
    """-(d^2 - 1)^2: resultants vanish (a common factor), the radial route finds the circle."""
    f = get_field("-(z1**2 + z2**2 - 1)**2")
    c = claims.check_field(f, method="interval",
                           claims=["unique_critical_point", "lasalle_only_source"]).checks
    u = c["unique_critical_point"]
    assert u.status == "fails"
    kinds = {p["kind"] for p in u.info["critical_points"]}
    assert kinds == {"minimum", "circle of maxima"}
    la = c["lasalle_only_source"]
    assert la.status == "fails" and la.witness["kind"] == "minimum"
    assert_true_critical_witness(f.J, la.witness)


def test_default_region_of_the_fan_excludes_the_inactive_disk():
    r = claims.default_region(FIELDS["fan"])
    assert r.exclude_radius == 0.5 and r.bounds == [-5.0, 5.0, -5.0, 5.0]
    assert claims.default_region(FIELDS["quadratic"]).exclude_radius is None


# --- property tests --------------------------------------------------------------------

_coef = st.integers(-4, 4)


@settings(max_examples=25)
@given(st.integers(1, 6), st.integers(1, 6), st.integers(-3, 3), st.integers(-3, 3),
       st.integers(-2, 2), st.integers(-2, 2))
def test_random_negative_definite_quadratics_hold(p, q, r, x0, y0, sgn):
    """J = -(z - z0)^T A (z - z0) with A > 0 (A = [[p, r/2], [r/2, q]], 4pq > r^2)."""
    if 4 * p * q <= r * r:
        r = 0
    J = -(p * (z1 - x0) ** 2 + r * (z1 - x0) * (z2 - y0) + q * (z2 - y0) ** 2) + sgn
    f = get_field(sp.sstr(J))
    c = claims.check_field(f, method="interval").checks
    for name in C.CLAIMS:
        assert c[name].status == "holds", (name, J)
    (pt,) = c["unique_critical_point"].info["critical_points"]
    assert (pt["z1"], pt["z2"]) == (x0, y0)
    assert c["quadratic_hypothesis"].status == ("holds" if r == 0 else "fails")


@settings(max_examples=25)
@given(_coef, _coef, _coef, _coef, _coef)
def test_random_indefinite_quadratics_never_hold(p, q, r, s, t):
    """An indefinite or semidefinite Hessian: strictly_concave fails with a true witness."""
    if 4 * p * q - r * r > 0 and p < 0:
        p = -p  # make it not negative definite
    J = p * z1**2 + r * z1 * z2 + q * z2**2 + s * z1 + t * z2
    f = get_field(sp.sstr(J) if J != 0 else "0*z1")
    for method in ("interval", "grid"):
        res = claims.check_field(f, method=method, grid_n=21, claims=["strictly_concave"]
                                 ).checks["strictly_concave"]
        assert res.status == "fails"
        assert_true_concavity_witness(f.J, res)


_terms = st.lists(st.tuples(st.integers(-3, 3), st.integers(0, 4), st.integers(0, 4)),
                  min_size=1, max_size=5)


@settings(max_examples=15)
@given(_terms)
def test_random_polynomials_verdicts_are_consistent(terms):
    """Whatever the verdict, a `fails` witness is true and `holds` is never contradicted."""
    J = sp.expand(sum(c * z1**i * z2**j for c, i, j in terms if i + j <= 4) - z1**2 - z2**2)
    f = get_field(sp.sstr(J))
    region = claims.make_region(f, (-2.0, 2.0, -2.0, 2.0))
    c = claims.check_field(f, region, method="interval", max_boxes=3000,
                           claims=["strictly_concave", "unique_critical_point",
                                   "vdot_nonpositive"]).checks
    assert c["vdot_nonpositive"].status == "holds"
    sc = c["strictly_concave"]
    if sc.status == "fails":
        assert_true_concavity_witness(f.J, sc)
    elif sc.status == "holds":
        H = sp.lambdify((z1, z2), sp.hessian(f.J, (z1, z2)))
        for x in np.linspace(-2, 2, 9):
            for y in np.linspace(-2, 2, 9):
                h = np.array(H(x, y), dtype=float)
                assert h[0, 0] < 0 and np.linalg.det(h) > 0
    u = c["unique_critical_point"]
    if u.status in ("holds", "fails") and u.info["complete"]:
        # (1) every reported critical point is a zero of grad J
        g = [sp.diff(f.J, z1), sp.diff(f.J, z2)]
        for p in u.info["critical_points"]:
            assert_zero_of_gradient(g, p)
        # (2) every zero a multi-start Newton (scipy, independent) finds is reported
        from scipy.optimize import fsolve

        gf = sp.lambdify([(z1, z2)], g)
        jf = sp.lambdify([(z1, z2)], sp.Matrix(g).jacobian([z1, z2]))
        for x0 in np.linspace(-1.9, 1.9, 6):
            for y0 in np.linspace(-1.9, 1.9, 6):
                sol, _, ok, _ = fsolve(gf, [x0, y0], fprime=jf, full_output=True, xtol=1e-14)
                if ok != 1 or not (-2 <= sol[0] <= 2 and -2 <= sol[1] <= 2):
                    continue
                if max(abs(r) for r in gf(sol)) > 1e-10:
                    continue  # not converged to a zero (e.g. a degenerate one)
                assert any(math.hypot(sol[0] - p["z1"], sol[1] - p["z2"]) < 1e-4
                           for p in u.info["critical_points"]), (J, sol)


def assert_zero_of_gradient(g, p):
    if p["exact"] is not None:
        x, y = (sp.Rational(v) for v in p["exact"])
        assert all(gi.subs({z1: x, z2: y}) == 0 for gi in g)
        assert abs(float(x) - p["z1"]) < 1e-15 and abs(float(y) - p["z2"]) < 1e-15
    elif p["enclosure"] is None:
        assert all(gi.subs({z1: R(p["z1"]), z2: R(p["z2"])}) == 0 for gi in g)
    else:
        sol = sp.nsolve(g, [z1, z2], [p["z1"], p["z2"]], prec=40)
        (x0, x1), (y0, y1) = p["enclosure"]
        assert x0 <= sol[0] <= x1 and y0 <= sol[1] <= y1


# --- the report section (analysis/certification_table.py, reduced mode) -------------------


def _nums(blocks):
    from sourceseek.report.document import Bullets, Figure, Num, Para, Table

    def walk(x):
        if isinstance(x, Num):
            yield x
        elif isinstance(x, (list, tuple)):
            for y in x:
                yield from walk(y)

    for b in blocks:
        if isinstance(b, Para):
            yield from walk(b.parts)
        elif isinstance(b, Table):
            yield from walk(b.rows)
        elif isinstance(b, Bullets):
            yield from walk(b.items)
        elif isinstance(b, Figure):
            yield from walk(b.caption)


@pytest.mark.slow
def test_certification_section_quick(tmp_path):
    import json

    from sourceseek.report.build import SectionContext
    from sourceseek.report.sections import certification_table

    mod = certification_table
    (tmp_path / "figures").mkdir()
    sec = mod.report_section(SectionContext(True, tmp_path, tmp_path / "figures"))
    assert sec.order == 30 and sec.id == "certification"
    json.dumps(sec.results)
    for ext in ("png", "pdf"):
        assert (tmp_path / "figures" / f"certification_map.{ext}").stat().st_size > 1000
    # every quoted number is the value stored under its key in results
    nums = list(_nums(sec.blocks))
    assert len(nums) > 20
    for n in nums:
        head, *path = n.key.split(".")
        assert head == sec.id
        v = sec.results
        for p in path:
            v = v[int(p)] if isinstance(v, list) else v[p]
        assert v == n.value, n.key
    paper = {(p["field"], p["check"]): p["status"] for p in sec.results["paper"]}
    assert paper[("cubic_valley", "strictly_concave")] == "fails"
    assert paper[("fan", "strictly_concave")] == "fails"
    assert paper[("quadratic", "quadratic_hypothesis")] == "holds"
    w = sec.results["fields"]["cubic_valley"]["window"]["strictly_concave"]["witness"]
    assert_true_concavity_witness(FIELDS["cubic_valley"].J,
                                  C.CheckResult("strictly_concave", C.Region(-1, 1, -1, 1),
                                                "interval", "fails", w["value"], w, ""))
