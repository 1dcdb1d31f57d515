"""The fitted fan field: critical circles, monotonicity, non-physical zones, release outcomes."""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from sourceseek.core.errors import ParameterError
from sourceseek.core.params import FAN_FIT, FanFit
from sourceseek.studies.fan import (
    airflow_field,
    analyze_fan,
    fan_functions,
    radial_rate_identity,
    release_outcomes,
    sign_relation_on_grid,
    simulate_releases,
    v_of_d,
    v_of_R,
)
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS
from sourceseek.symbolic.model import inner, v_theta

AN = analyze_fan()


def test_critical_circles_are_roots_of_v_prime_with_their_kind():
    vR = v_of_R()
    dv, d2v = sp.diff(vR, S.R), sp.diff(vR, S.R, 2)
    active = AN.active_critical
    assert len(active) == 2
    for c in active:
        assert abs(float(dv.subs(S.R, c.R))) < 1e-10
        assert c.kind == ("maximum" if float(d2v.subs(S.R, c.R)) < 0 else "minimum")
        assert math.isclose(c.d, FAN_FIT.r_f / c.R, rel_tol=1e-12)
    assert [c.kind for c in active] == ["minimum", "maximum"]
    # every positive root of v' is found (compare with numpy's roots of the cubic)
    coeffs = np.polyder(np.asarray(FAN_FIT.coefficients))
    roots = np.roots(coeffs)
    pos = sorted(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    assert np.allclose(sorted(c.R for c in AN.critical), pos, rtol=1e-9)


def test_generated_gradient_vanishes_on_the_critical_circles(rng):
    """Cross-check with the field's own gradient (fields.Field.gradient via codegen)."""
    fns = fan_functions()
    for c in AN.active_critical:
        for phi in rng.uniform(0, 2 * np.pi, 5):
            g = np.asarray(fns["grad"](c.d * np.cos(phi), c.d * np.sin(phi)), dtype=float)
            assert np.hypot(*g) < 1e-9
            # and grad J changes direction across the circle (radial component changes sign)
            r_hat = np.array([np.cos(phi), np.sin(phi)])
            gin = np.asarray(fns["grad"](*((c.d - 1e-3) * r_hat)), dtype=float)
            gout = np.asarray(fns["grad"](*((c.d + 1e-3) * r_hat)), dtype=float)
            assert (gin @ r_hat) * (gout @ r_hat) < 0


def test_generated_functions_match_symbolic_at_random_points(rng):
    fns = fan_functions()
    J = FIELDS["fan"].J
    g = FIELDS["fan"].gradient()
    w = airflow_field()
    for _ in range(10):
        d, phi = rng.uniform(0.5, 8.0), rng.uniform(0, 2 * np.pi)
        pt = {S.z1: d * math.cos(phi), S.z2: d * math.sin(phi)}
        assert math.isclose(float(fns["J"](*pt.values())), float(J.subs(pt)), rel_tol=1e-12)
        gn = np.asarray(fns["grad"](*pt.values()), dtype=float)
        assert np.allclose(gn, [float(g[0].subs(pt)), float(g[1].subs(pt))], rtol=1e-10)
        wn = np.asarray(fns["airflow"](*pt.values()), dtype=float)
        assert np.allclose(wn, [float(w[0].subs(pt)), float(w[1].subs(pt))], rtol=1e-10)
        assert math.isclose(float(fns["v"](d)), float(v_of_d().subs(S.d, d)), rel_tol=1e-12)


def test_airflow_points_away_from_the_fan_with_magnitude_v(rng):
    fns = fan_functions()
    d = rng.uniform(0.5, 10.0, 50)
    phi = rng.uniform(0, 2 * np.pi, 50)
    z1, z2 = d * np.cos(phi), d * np.sin(phi)
    w = np.asarray(fns["airflow"](z1, z2), dtype=float)
    v = np.asarray(fns["J"](z1, z2), dtype=float)
    assert np.allclose(np.hypot(*w), np.abs(v))
    assert np.all((w[0] * z1 + w[1] * z2) * np.sign(v) > 0)


def test_zero_of_the_fit_and_far_limit():
    fns = fan_functions()
    assert AN.d_zero is not None and 10 < AN.d_zero < 11
    assert abs(float(fns["v"](AN.d_zero))) < 1e-12
    assert float(fns["v"](AN.d_zero * 1.01)) < 0 < float(fns["v"](AN.d_zero * 0.99))
    assert AN.v_far == FAN_FIT.coefficients[-1]
    assert float(fns["v"](1e6)) == pytest.approx(AN.v_far, abs=1e-4)
    # the fit grows without bound inside d_min
    assert float(fns["v"](0.1)) > 10 * AN.v_at_d_min


@given(st.floats(0.5, 15.0))
def test_interval_trend_matches_the_derivative(d):
    fns = fan_functions()
    for iv in AN.intervals:
        if iv.d_lo + 1e-6 < d < iv.d_hi - 1e-6:
            slope = float(fns["v_d"](d))
            assert (slope > 0) == (iv.trend == "increasing")
            assert iv.upwind_is_gradient == bool(slope < 0 and float(fns["v"](d)) > 0)


def test_radial_rate_identity_and_a_wrong_one_fails():
    d_dot, claimed, residual = radial_rate_identity()
    assert residual == 0
    dist = sp.sqrt(S.z1**2 + S.z2**2)
    r_hat = sp.Matrix([S.z1 / dist, S.z2 / dist])
    v_d = sp.diff(v_of_d(), S.d).subs(S.d, dist)
    wrong = S.k1 * v_d * inner(r_hat, v_theta(S.theta))  # not squared
    pt = {S.z1: 1.3, S.z2: -0.4, S.theta: 2.0, S.k1: 1.0, S.k2: 20.0}
    assert abs(float((d_dot - wrong).subs(pt))) > 1e-3


@given(st.floats(0.5, 10.0))
def test_release_outcome_follows_the_sign_of_v_d(d0):
    (r,) = release_outcomes([d0])
    slope = float(fan_functions()["v_d"](d0))
    ridge, valley = AN.ridge().d, [c.d for c in AN.active_critical if c.kind == "minimum"][0]
    if slope < 0 and d0 > ridge:
        assert r.direction == "inwards" and r.d_final == ridge
    elif slope > 0:
        assert r.direction == "outwards" and r.d_final == ridge and valley < d0 < ridge
    elif slope < 0:
        assert r.d_final is None and d0 < valley


def test_release_outside_the_active_area_is_refused():
    with pytest.raises(ParameterError, match="inside d_min"):
        release_outcomes([0.3])


def test_simulated_releases_agree_with_the_prediction():
    d0s = (0.6, 0.8, 2.0)
    sims = [s.to_dict() for s in simulate_releases(d0s, (0.0, 150.0), T=60.0)]
    pred = {r.d0: r for r in release_outcomes(d0s)}
    for s in sims:
        p = pred[s["d0"]]
        if p.d_final is None:
            assert s["left_active_area"]
        else:
            assert not s["left_active_area"] and abs(s["d_final"] - p.d_final) < 1e-3


def test_sign_relation_is_plus_outside_and_minus_inside_the_ring():
    valley = [c.d for c in AN.active_critical if c.kind == "minimum"][0]
    ridge = AN.ridge().d
    d = np.array([0.55, 0.5 * (valley + ridge), 2.0, 5.0, 11.0])
    c = sign_relation_on_grid(d * np.cos(0.3), d * np.sin(0.3))
    assert np.allclose(c, [1, -1, 1, 1, -1])


def test_analysis_is_computed_not_typed():
    """A different fit gives different answers: a monotone field has no critical circle."""
    mono = FanFit(coefficients=(0.0, 0.0, 0.0, 2.0, 0.5))  # v = 2 R + 0.5 > 0, decreasing in d
    an = analyze_fan(mono)
    assert an.critical == () and an.d_zero is None
    assert [i.trend for i in an.intervals] == ["decreasing"]
    (r,) = release_outcomes([3.0], mono)
    assert r.d_final is None and r.direction == "inwards"
