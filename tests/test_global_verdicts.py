"""Global verdicts of `sourceseek check`: scope, definitions, proofs that reach infinity."""

import json
import subprocess
import sys
import time

import pytest
import sympy as sp

from sourceseek.cli import main
from sourceseek.numeric import certify as C
from sourceseek.studies import claims
from sourceseek.symbolic import polynomial as PL
from sourceseek.symbolic import symbols as S

z1, z2 = S.z1, S.z2
PROP1 = ("vdot_nonpositive", "lasalle_only_source", "strictly_concave", "radially_unbounded",
         "unique_critical_point")

#: The paper's fields: the verdict each hypothesis must get over the whole plane.
PAPER = {
    "quadratic": dict.fromkeys((*PROP1, "hessian_negative_definite", "quadratic_hypothesis",
                                "averaged_vdot_nonpositive"), "holds"),
    "quadratic_general": dict.fromkeys((*PROP1, "hessian_negative_definite",
                                        "quadratic_hypothesis", "averaged_vdot_nonpositive"),
                                       "holds"),
    # Sec. V.A: J_z2z2 = 1/2 at (1/2, 0); the origin is a degenerate strict global maximum
    "cubic_valley": {"vdot_nonpositive": "holds", "lasalle_only_source": "holds",
                     "strictly_concave": "fails", "hessian_negative_definite": "fails",
                     "radially_unbounded": "holds", "unique_critical_point": "holds",
                     "quadratic_hypothesis": "fails"},
    "parabolic_valley": {"vdot_nonpositive": "holds", "lasalle_only_source": "holds",
                         "strictly_concave": "fails", "hessian_negative_definite": "fails",
                         "radially_unbounded": "holds", "unique_critical_point": "holds",
                         "quadratic_hypothesis": "fails"},
    # circles of critical points, -J bounded on rays, a Hessian that is not NSD
    "fan": {"vdot_nonpositive": "holds", "lasalle_only_source": "fails",
            "strictly_concave": "fails", "hessian_negative_definite": "fails",
            "radially_unbounded": "fails", "unique_critical_point": "fails",
            "quadratic_hypothesis": "fails"},
}


@pytest.mark.parametrize("name", list(PAPER))
def test_paper_fields_are_decided_globally(name):
    res = claims.check_field(name)
    assert res.scope == "global"
    d = res.to_dict()
    assert d["scope"] == "global"
    for check, want in PAPER[name].items():
        r = res.checks[check]
        assert r.scope == "global", check
        assert r.status == want, (name, check, r.status, r.detail)
        assert d["checks"][check]["scope"] == "global"
    if name == "fan":
        assert "active area" in d["scope_detail"]


def test_quadratic_proves_proposition_1_globally_in_seconds():
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", "check", "--field", "quadratic",
                        "--json"], capture_output=True, text=True, timeout=120)
    dt = time.perf_counter() - t0
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for name in PROP1:
        c = d["checks"][name]
        assert c["status"] == "holds" and c["scope"] == "global", name
        # every existing key is kept
        assert {"status", "margin", "witness", "detail", "region", "method"} <= set(c)
    assert dt < 30


def test_region_verdicts_say_so(capsys):
    assert main(["check", "--field", "quadratic", "--region", "-1", "1", "-1", "1"]) == 0
    out = capsys.readouterr().out
    assert "scope region" in out and "holds on [-1, 1] x [-1, 1]" in out
    assert main(["check", "--field", "quadratic", "--region", "-1", "1", "-1", "1",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["scope"] == "region"
    assert {c["scope"] for c in d["checks"].values()} == {"region"}


def test_global_text_output(capsys):
    assert main(["check", "--field", "-z1**4 - z2**4"]) == 0
    out = capsys.readouterr().out
    assert "scope global" in out and " on [" not in out
    assert "hessian_nsd_no_affine_segment" in out


def test_help_explains_verdicts_and_scope(capsys):
    with pytest.raises(SystemExit):
        main(["check", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for word in ("holds", "fails", "undecided", "no_violation_found", "scope", "global",
                 "region", "holds on [box]"):
        assert word in out, word


def test_degenerate_maximum_is_strictly_concave_by_definition():
    c = claims.check_field("-z1**4 - z2**4").checks
    sc, hnd = c["strictly_concave"], c["hessian_negative_definite"]
    assert sc.status == "holds" and sc.info["decided_by"] == "hessian_nsd_no_affine_segment"
    assert hnd.status == "fails"  # the sufficient test fails, with its own witness
    # on a box, a singular Hessian alone is no refutation of strict concavity
    r = claims.check_field("-z1**4 - z2**4", (-1, 1, -1, 1)).checks
    assert r["strictly_concave"].status in ("holds", "undecided")
    assert r["hessian_negative_definite"].status == "fails"


def test_affine_line_refutes_strict_concavity_exactly():
    J = -(z1 - 2 * z2) ** 2
    r = claims.check_field(sp.sstr(J), claims=["strictly_concave"]).checks["strictly_concave"]
    assert r.status == "fails" and r.info["decided_by"] == "affine_segment_midpoint"
    (ax, ay), (bx, by) = r.witness["points"]
    a, b = (sp.Rational(ax), sp.Rational(ay)), (sp.Rational(bx), sp.Rational(by))
    m = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    v = [J.subs({z1: p[0], z2: p[1]}) for p in (a, b, m)]
    assert a != b and v[2] == (v[0] + v[1]) / 2


def test_radially_unbounded_by_a_one_line_bound():
    r = claims.check_field("-z1**2 - z2**2 - z1**2*z2**2 + 3",
                           claims=["radially_unbounded"]).checks["radially_unbounded"]
    assert r.status == "holds" and r.scope == "global"
    r = claims.check_field("-z1**2 - z2**2 - sin(z1)**2",
                           claims=["radially_unbounded"]).checks["radially_unbounded"]
    assert r.status == "holds" and "compactified" in r.info["decided_by"]


def test_extra_critical_point_outside_the_box_is_found():
    """On the box everything holds; on the plane a saddle at (20, 0) refutes three claims."""
    f = "-z1**2 - z2**2 + z1**3/30"
    box = claims.check_field(f, (-5, 5, -5, 5)).checks
    assert box["unique_critical_point"].status == "holds"
    assert box["unique_critical_point"].scope == "region"
    glob = claims.check_field(f).checks
    for name in ("unique_critical_point", "lasalle_only_source", "strictly_concave"):
        assert glob[name].status == "fails", name
    w = glob["lasalle_only_source"].witness
    assert w["kind"] == "saddle" and abs(w["z1"] - 20) < 1e-9


def test_maximum_outside_the_box():
    c = claims.check_field("-(z1 - 7)**2 - z2**2").checks
    u = c["unique_critical_point"]
    assert u.status == "holds" and u.info["critical_points"][0]["z1"] == 7.0


def test_exterior_proof_compactified():
    ok, how = __import__("sourceseek.studies.global_checks", fromlist=["x"]).exterior_positive(
        2 + sp.sin(z1), 5.0, strict=True, label="g")
    assert ok and "s in [0, 1/5]" in how
    ok, _ = __import__("sourceseek.studies.global_checks", fromlist=["x"]).exterior_positive(
        1 - z1**2 / 100, 5.0, strict=True, label="g")
    assert not ok  # false for |z| >= 10


def test_nonnegativity_certificates_are_exact():
    assert PL.nonnegativity_certificate(z1**2 + (z2**2 - z1**3) ** 2) is not None
    assert PL.nonnegativity_certificate(12 * (z1 - z2) ** 2 + 2, strict=True) is not None
    assert PL.nonnegativity_certificate(z1**2 - z2**2) is None
    assert PL.nonnegativity_certificate(z1**2 * z2**2, strict=True) is None


def test_scope_is_validated():
    with pytest.raises(ValueError):
        C.CheckResult("x", C.Region(-1, 1, -1, 1), "interval", "holds", None, None, "",
                      scope="plane")
    from sourceseek.core.errors import ParameterError

    with pytest.raises(ParameterError):
        claims.check_field("quadratic", method="grid", scope="global")
