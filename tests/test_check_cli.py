"""`sourceseek check`: the JSON contract, exit statuses, bad input, the grid never proves."""

import json
import subprocess
import sys
import time

import pytest

from sourceseek.cli import main
from sourceseek.numeric.certify import CLAIMS, STATUSES


def check_json(capsys, *args):
    assert main(["check", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_contract_quadratic_interval(capsys):
    d = check_json(capsys, "--field", "quadratic", "--method", "interval")
    assert {"field", "region", "method", "checks"} <= set(d)
    assert d["field"] == "quadratic" and d["method"] == "interval"
    assert d["region"] == [-5.0, 5.0, -5.0, 5.0]
    assert set(CLAIMS) <= set(d["checks"])
    for name, c in d["checks"].items():
        assert {"status", "margin", "witness", "detail"} <= set(c), name
        assert c["status"] in STATUSES
    # Done means: the claims that hold for the quadratic map are proved
    for name in CLAIMS:
        assert d["checks"][name]["status"] == "holds", name
    assert d["checks"]["quadratic_hypothesis"]["status"] == "holds"


def test_quadratic_interval_runs_in_seconds():
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", "check", "--field", "quadratic",
                        "--method", "interval", "--json"], capture_output=True, text=True,
                       timeout=120)
    dt = time.perf_counter() - t0
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["checks"]["vdot_nonpositive"]["status"] == "holds"
    assert dt < 30  # seconds, with the interpreter start-up, on a loaded 2-core machine


def test_grid_never_reports_holds(capsys):
    for field in ("quadratic", "cubic_valley", "z1**2 - z2**2"):
        d = check_json(capsys, "--field", field, "--method", "grid", "--grid-points", "21")
        statuses = {c["status"] for c in d["checks"].values()}
        assert "holds" not in statuses and "undecided" not in statuses
        assert statuses <= {"fails", "no_violation_found"}


def test_fails_carry_witness_points(capsys):
    d = check_json(capsys, "--field", "cubic_valley")
    sc = d["checks"]["strictly_concave"]
    assert sc["status"] == "fails"
    w = sc["witness"]
    assert isinstance(w["z1"], float) and isinstance(w["z2"], float)
    for name, c in d["checks"].items():
        if c["status"] != "fails":
            assert c["witness"] is None, name


def test_fan_region_excludes_the_inactive_disk(capsys):
    d = check_json(capsys, "--field", "fan", "--region", "0", "3", "-1", "1")
    assert d["region"] == [0.0, 3.0, -1.0, 1.0]
    assert d["region_detail"]["excluded_disk"] == {"center": [0.0, 0.0], "radius": 0.5}
    assert d["checks"]["unique_critical_point"]["status"] == "fails"


def test_region_is_rounded_outward(capsys):
    d = check_json(capsys, "--field", "quadratic", "--region", "-0.1", "0.1", "-0.3", "0.3",
                   "--method", "grid", "--grid-points", "5")
    z1min, z1max, z2min, z2max = d["region"]
    from fractions import Fraction

    assert Fraction(z1min) <= Fraction("-0.1") and Fraction(z1max) >= Fraction("0.1")
    assert Fraction(z2min) <= Fraction("-0.3") and Fraction(z2max) >= Fraction("0.3")


def test_undecided_when_the_budget_is_tiny(capsys):
    """A spent budget says undecided, never holds; a larger one proves the claim."""
    field = "-cosh(z1) - z2**2 - z1*z2/4"  # not a polynomial, not radial: interval search
    small = check_json(capsys, "--field", field, "--max-boxes", "5")["checks"]
    u = small["unique_critical_point"]
    assert u["status"] == "undecided" and u["boxes"] == 5 and u["undecided_count"] > 0
    assert small["lasalle_only_source"]["status"] == "undecided"
    big = check_json(capsys, "--field", field)["checks"]
    assert big["unique_critical_point"]["status"] == "holds"
    assert big["lasalle_only_source"]["status"] == "holds"


@pytest.mark.parametrize("args", [
    ["--field", "quadratic", "--region", "1", "0", "0", "1"],
    ["--field", "quadratic", "--region", "0", "1", "2", "2"],
    ["--field", "quadratic", "--region", "0", "nan", "0", "1"],
    ["--field", "quadratic", "--region", "0", "inf", "0", "1"],
    ["--field", "quadratic", "--region", "0", "1", "0"],
    ["--field", "quadratic", "--method", "newton"],
    ["--field", "__import__('os').system('true')"],
    ["--field", "no_such_field"],
    ["--field", "fan", "--region", "-0.1", "0.1", "-0.1", "0.1"],
    ["--field", "quadratic", "--max-boxes", "0"],
    ["--field", "quadratic", "--grid-points", "2", "--method", "grid"],
])
def test_bad_input_exits_2_and_prints_nothing(args, capsys):
    with pytest.raises(SystemExit) as exc:
        rc = main(["check", *args, "--json"])
        raise SystemExit(rc)
    assert exc.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.strip() and "\n" not in captured.err.strip()


def test_text_output(capsys):
    assert main(["check", "--field", "z1**2 - z2**2"]) == 0
    out = capsys.readouterr().out
    assert "fails" in out and "lasalle_only_source" in out and "witness:" in out


def test_reading_changes_rho_not_the_verdict(capsys):
    minus = check_json(capsys, "--field", "quadratic")["checks"]["lasalle_only_source"]
    plus = check_json(capsys, "--field", "quadratic", "--reading", "grad_perp=plus90")[
        "checks"]["lasalle_only_source"]
    assert minus["rho"] == ["-k2", "-k2"] and plus["rho"] == ["k2", "k2"]
    assert minus["status"] == plus["status"] == "holds"
