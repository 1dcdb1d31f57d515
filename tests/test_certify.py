"""The certification engine (certify.py): regions, statuses, branch-and-bound, Krawczyk, roots."""

import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from sourceseek.codegen.generate import numpy_function
from sourceseek.codegen.interval import interval_function
from sourceseek.core.errors import ParameterError
from sourceseek.numeric import certify as C
from sourceseek.symbolic import symbols as S

z1, z2, th = S.z1, S.z2, S.theta
BOX = C.Region(-2.0, 2.0, -2.0, 2.0)


def system(exprs, variables=(z1, z2), strict=None, ranges=None, name="test"):
    exprs = list(exprs)
    strict = strict or (False,) * len(exprs)
    return C.InequalitySystem(name, tuple(v.name for v in variables),
                              tuple(f"g{i}" for i in range(len(exprs))), tuple(strict),
                              interval_function(exprs, list(variables)),
                              numpy_function(exprs, list(variables)), ranges or {})


def test_certify_and_interval_never_import_sympy():
    code = ("import sys, sourceseek.numeric.certify, sourceseek.numeric.interval; "
            "print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("bounds", [(0, 0, 0, 1), (1, 0, 0, 1), (0, 1, 2, 2), (0, math.nan, 0, 1),
                                    (0, 1, -math.inf, 1)])
def test_bad_regions_are_refused(bounds):
    with pytest.raises(ParameterError):
        C.Region(*bounds)


def test_region_with_excluded_disk():
    r = C.Region(-1.0, 1.0, -1.0, 1.0, exclude_center=(0.0, 0.0), exclude_radius=0.5)
    assert not r.contains(0.25, 0.25) and r.contains(0.5, 0.0) and r.contains(0.9, 0.9)
    assert r.box_excluded((-0.3, -0.3), (0.3, 0.3))
    assert not r.box_excluded((-0.4, -0.4), (0.4, 0.4))  # corners at d = 0.566
    with pytest.raises(ParameterError):
        C.Region(-1.0, 1.0, -1.0, 1.0, exclude_center=(0.0, 0.0), exclude_radius=-1.0)


def test_grid_result_can_never_hold():
    with pytest.raises(ValueError, match="grid never proves"):
        C.CheckResult("x", BOX, "grid", "holds", 0.0, None, "")
    with pytest.raises(ValueError, match="witness"):
        C.CheckResult("x", BOX, "interval", "fails", 0.0, None, "")
    with pytest.raises(ValueError):
        C.CheckResult("x", BOX, "interval", "maybe", 0.0, None, "")


def test_interval_proves_a_true_claim_and_grid_does_not():
    s = system([z1**2 + z2**2 + 1], strict=(True,))
    r = C.interval_inequalities(s, BOX)
    assert r.status == "holds" and r.margin >= 1.0 and r.boxes == 1
    g = C.grid_inequalities(s, BOX, n=21)
    assert g.status == "no_violation_found" and g.margin == pytest.approx(1.0)


def test_interval_refutes_with_a_true_witness():
    s = system([1 - z1**2 - z2**2])  # claim: >= 0 on [-2, 2]^2 (false near the corners)
    for r in (C.interval_inequalities(s, BOX), C.grid_inequalities(s, BOX, n=21)):
        assert r.status == "fails"
        w = r.witness
        exact = 1 - sp.Rational(w["z1"]) ** 2 - sp.Rational(w["z2"]) ** 2
        assert exact < 0
        assert w["enclosure"][1] < 0 and r.margin < 0


def test_budget_spent_is_undecided_never_holds():
    # (z1 - z2)^2 expanded: >= 0 but touching 0 on the diagonal; the natural
    # interval extension cannot prove it on boxes that meet the diagonal
    s = system([sp.expand((z1 - z2) ** 2)])
    r = C.interval_inequalities(s, BOX, max_boxes=200)
    assert r.status == "undecided"
    assert r.info["undecided_count"] > 0 and len(r.info["undecided_boxes"]) <= C.MAX_LISTED
    assert r.boxes == 200
    # the same quantity in factored form is proved at once
    assert C.interval_inequalities(system([(z1 - z2) ** 2]), BOX).status == "holds"


def test_strict_claim_touching_zero_fails_exactly():
    # det-like quantity z2^2 > 0 fails at z2 = 0 exactly: the witness value is exactly 0
    r = C.interval_inequalities(system([z2**2], strict=(True,)), BOX)
    assert r.status == "fails" and r.witness["z2"] == 0.0 and r.witness["value"] == 0.0


def test_extra_variables_use_their_ranges():
    s = system([-(z1 * sp.cos(th)) ** 2], (z1, z2, th), ranges={"theta": C.THETA_RANGE})
    lo, hi = s.root_box(BOX)
    assert lo[2] < -math.pi and hi[2] > math.pi
    assert C.interval_inequalities(s, BOX).status == "fails"
    with pytest.raises(KeyError):
        system([th], (z1, z2, th)).root_box(BOX)


def test_witness_respects_the_excluded_disk():
    r = C.Region(-1.0, 1.0, -1.0, 1.0, exclude_center=(0.0, 0.0), exclude_radius=0.5)
    # violated only inside the disk d < 0.4: not a violation of the claim on the region
    s = system([z1**2 + z2**2 - sp.Rational(4, 25)])
    assert C.interval_inequalities(s, r).status == "holds"
    assert C.grid_inequalities(s, r, n=41).status == "no_violation_found"


def test_krawczyk_unique_none_unknown():
    J = -(z1 - sp.Rational(1, 3)) ** 2 - 2 * (z2 + 1) ** 2 + z1 * z2 / 4
    g = interval_function([sp.diff(J, z1), sp.diff(J, z2)], [z1, z2])
    h = interval_function([sp.diff(J, z1, 2), sp.diff(J, z1, z2), sp.diff(J, z2, 2)], [z1, z2])
    sol = sp.solve([sp.diff(J, z1), sp.diff(J, z2)], [z1, z2])
    x, y = float(sol[z1]), float(sol[z2])
    verdict, enc = C.krawczyk(g, h, (x - 0.1, y - 0.1), (x + 0.1, y + 0.1))
    assert verdict == "unique"
    assert enc[0][0] <= x <= enc[0][1] and enc[1][0] <= y <= enc[1][1]
    assert enc[0][1] - enc[0][0] < 1e-12
    assert C.krawczyk(g, h, (x + 1, y + 1), (x + 1.1, y + 1.1))[0] == "none"
    # a degenerate zero (z1^3) defeats Krawczyk: unknown, not a wrong answer
    g3 = interval_function([z1**3, z2], [z1, z2])
    h3 = interval_function([3 * z1**2, 0 * z1, 1 + 0 * z1], [z1, z2])
    assert C.krawczyk(g3, h3, (-0.1, -0.1), (0.1, 0.1))[0] == "unknown"


def test_classify_hessian():
    h = interval_function([-2 + 0 * z1, 0 * z1, -1 + 0 * z1], [z1, z2])
    assert C.classify_hessian(h, ((0, 0), (0, 0))) == "maximum"
    h = interval_function([2 + 0 * z1, 0 * z1, -1 + 0 * z1], [z1, z2])
    assert C.classify_hessian(h, ((0, 0), (0, 0))) == "saddle"
    h = interval_function([z1, 0 * z1, -1 + 0 * z1], [z1, z2])
    assert C.classify_hessian(h, ((-1, 1), (0, 0))) == "degenerate"


def test_critical_points_interval_two_maxima_and_a_saddle():
    J = -(z1**2 - 1) ** 2 - z2**2
    g = interval_function([sp.diff(J, z1), sp.diff(J, z2)], [z1, z2])
    h = interval_function([sp.diff(J, z1, 2), sp.diff(J, z1, z2), sp.diff(J, z2, 2)], [z1, z2])
    cs = C.critical_points_interval(g, h, BOX, max_boxes=5000)
    assert cs.complete
    kinds = sorted((round(p.point[0], 9), p.kind) for p in cs.points)
    assert kinds == [(-1.0, "maximum"), (0.0, "saddle"), (1.0, "maximum")]


def test_critical_points_grid_finds_and_certifies():
    J = -(z1**2 - 1) ** 2 - z2**2
    gn = numpy_function([sp.diff(J, z1), sp.diff(J, z2)], [z1, z2])
    hn = numpy_function([sp.diff(J, z1, 2), sp.diff(J, z1, z2), sp.diff(J, z2, 2)], [z1, z2])
    g = interval_function([sp.diff(J, z1), sp.diff(J, z2)], [z1, z2])
    h = interval_function([sp.diff(J, z1, 2), sp.diff(J, z1, z2), sp.diff(J, z2, 2)], [z1, z2])
    cs = C.critical_points_grid(gn, hn, g, h, BOX, n=41)
    assert not cs.complete
    assert sorted(round(p.point[0], 9) for p in cs.points if p.certified) == [-1.0, 0.0, 1.0]


def test_roots_1d_interval_and_grid():
    d = sp.Symbol("d")
    f = (d - sp.Rational(1, 3)) * (d - 2) * (d + 5)
    fi = interval_function([f], [d])
    dfi = interval_function([sp.diff(f, d)], [d])
    roots, und = C.roots_1d_interval(fi, dfi, 0.0, 3.0)
    assert not und and len(roots) == 2
    assert roots[0][0] <= 1 / 3 <= roots[0][1] and roots[0][1] - roots[0][0] < 1e-11
    assert roots[1][0] <= 2 <= roots[1][1]
    grid = C.roots_1d_grid(numpy_function([f], [d]), fi, 0.0, 3.0, n=101)
    assert len(grid) == 2
    # a double root has no sign change: the grid cannot certify it, the interval method
    # leaves it undecided rather than inventing one
    f2 = (d - 1) ** 2
    r2, u2 = C.roots_1d_interval(interval_function([f2], [d]),
                                 interval_function([sp.diff(f2, d)], [d]), 0.0, 3.0,
                                 max_boxes=300)
    assert not r2 and u2


def test_grid_reports_rounding_not_violations():
    # -(z1 - z2)^2 * 0 + tiny float noise: exact 0 everywhere; numpy may give -0.0
    s = system([(z1 * sp.Rational(1, 10) - z1 / 10)])
    r = C.grid_inequalities(s, BOX, n=11)
    assert r.status == "no_violation_found"


def test_grid_skips_points_where_undefined():
    s = system([1 / (z1**2 + z2**2)], strict=(True,))
    r = C.grid_inequalities(s, C.Region(-1.0, 1.0, -1.0, 1.0), n=21)  # (0, 0) is a grid point
    assert r.status == "no_violation_found" and r.info["nonfinite_points"] == 1
    assert np.isfinite(r.margin)


def test_grid_slabs_give_the_same_verdict(monkeypatch):
    s = system([1 - z1**2 - z2**2 + sp.cos(th) / 10], (z1, z2, th),
               ranges={"theta": C.THETA_RANGE})
    whole = C.grid_inequalities(s, BOX, n=31, n_extra=8)
    monkeypatch.setattr(C, "GRID_CHUNK", 100)  # slabs of one z1 value
    slabs = C.grid_inequalities(s, BOX, n=31, n_extra=8)
    assert whole.status == slabs.status == "fails"
    assert whole.margin == slabs.margin
    assert whole.witness["value"] == slabs.witness["value"]
    assert whole.info["grid_points"] == slabs.info["grid_points"] == 31 * 31 * 8
