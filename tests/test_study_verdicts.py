"""Study verdicts need evidence (issue 15, item 4) and quantities carry their labels (item 5)."""

from __future__ import annotations

import math

import numpy as np

from sourceseek.core.readings import Reading
from sourceseek.studies import averaging_error as A
from sourceseek.studies import drive as D
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import get_field

W = [10.0, 20.0, 40.0, 80.0, 160.0, 320.0]


def test_clean_power_law_tends_to_zero_and_ci_contains_order():
    e = [3.0 * w ** -1.0 * (1 + 0.01 * (-1) ** i) for i, w in enumerate(W)]
    ev = A.tail_evidence(W, e)
    assert ev["word"] == "tends to zero"
    assert ev["n_tail"] >= A.TAIL_MIN_POINTS
    lo, hi = ev["ci"]
    assert lo <= ev["order"] <= hi
    assert lo <= 1.0 <= hi
    assert A.verdict(W, e).startswith("tends to zero")


def test_ci_contains_fitted_order_all_points():
    rng = np.random.default_rng(0)
    e = [w ** -0.7 * math.exp(0.05 * rng.standard_normal()) for w in W]
    fit = A.fit_order_ci(W, e)
    assert fit["ci"][0] <= fit["order"] <= fit["ci"][1]
    assert math.isclose(fit["order"], A.fit_order(W, e))
    assert fit["residual_rms"] > 0


def test_too_few_points_is_undetermined():
    w = [20.0, 60.0, 180.0]
    e = [1.0, 0.3, 0.1]
    ev = A.tail_evidence(w, e)
    assert ev["word"] == "undetermined"
    assert "at least" in ev["reason"]
    assert A.verdict(w, e).startswith("undetermined")


def test_non_monotone_tail_is_undetermined_with_scatter():
    e = [1.0, 0.5, 0.2, 0.25, 0.1, 0.12]
    ev = A.tail_evidence(W, e)
    assert ev["word"] == "undetermined"
    assert "not monotone" in ev["reason"]
    assert ev["residual_rms"] is not None


def test_ci_straddling_threshold_is_undetermined():
    # decreasing, but so scattered in log-log that the interval contains TAIL_ORDER_MIN
    e = [1.0, 0.999, 0.5, 0.49]
    ev = A.tail_evidence(W[:4], e)
    assert ev["ci"][0] < A.TAIL_ORDER_MIN < ev["ci"][1]
    assert ev["word"] == "undetermined"


def test_failed_points_are_not_counted():
    e = [1.0, None, 0.25, None, 0.0625, float("nan")]
    assert A.tail_evidence(W, e)["word"] == "undetermined"


def test_small_perturbation_parameter_is_computed():
    fld = get_field("quadratic")
    params = {"a": 0.2, "C_z1": 0.5, "C_z2": 0.25}
    rd = Reading(washout_init="rest").resolved("esc")
    info = A.small_perturbation(fld, (-7.0, 6.0, 90.0), params, rd, [3.0, 300.0])
    J0 = float(fld.J.subs({S.z1: -7.0, S.z2: 6.0, **dict(fld.parameters)}))
    assert math.isclose(info["Delta"], abs(J0))
    assert math.isclose(info["eps"][0], 0.5 * abs(J0) / (0.2 * 3.0))
    assert info["small"] is (max(info["eps"]) <= A.SMALL_PERTURBATION_MAX)


def test_drive_linearization_names_the_gradient_law():
    lin = D.gradient_law_at_source("quadratic", k1=1.0, k2=20.0).to_dict()
    assert lin["law"] == "gradient"
    assert lin["reading"] == {"grad_perp": "minus90"}
    assert lin["params"]["k1"] == 1.0 and lin["params"]["k2"] == 20.0
