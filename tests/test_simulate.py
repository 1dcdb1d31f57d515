import math

import numpy as np
import pytest

from sourceseek.api import resolve_setup, simulate
from sourceseek.core.errors import IntegrationError, ParameterError
from sourceseek.numeric.simulate import integrate

QUAD_ICS = [(4, 3, 30), (-3, 3, 45), (-2, -4, 60), (3, -2, 90)]


@pytest.mark.parametrize("grad_perp", ["minus90", "plus90"])
@pytest.mark.parametrize("ic", QUAD_ICS)
def test_gradient_law_converges_on_the_quadratic_map(ic, grad_perp):
    tr = simulate("gradient", "quadratic", ic, params="grad_quadratic_b",
                  reading={"grad_perp": grad_perp}, samples=201)
    d = tr.distance_to((0, 0))
    assert d[-1] < 1e-6 * d[0]
    assert tr.reading["grad_perp"] == grad_perp


def test_minus90_drives_backwards_plus90_forwards():
    """Under -90 degrees the heading turns away from grad J and u < 0; under +90, u > 0."""
    for rd, sign in (("minus90", -1), ("plus90", 1)):
        setup = resolve_setup("gradient", "quadratic", params="grad_quadratic_b",
                              reading={"grad_perp": rd})
        tr = simulate("gradient", "quadratic", (4, 3, 30), params="grad_quadratic_b",
                      reading={"grad_perp": rd}, T=2.0, samples=50)
        p = setup.compiled.parameter_vector(setup.params.values)
        u = [float(setup.compiled.signals(0.0, x, p)[0]) for x in tr.x[10:]]
        assert all(sign * ui > 0 for ui in u)


def test_exact_sample_count_and_grid():
    tr = simulate("esc", "quadratic", (-7, 6, 90), reading={"washout_init": "steady"},
                  T=5.0, samples=37)
    assert tr.t.shape == (37,) and tr.x.shape == (37, 4)
    assert tr.t[0] == 0 and tr.t[-1] == 5.0
    assert np.allclose(np.diff(tr.t), 5.0 / 36)
    assert dict(tr.params)["omega0"] == 10.0


def test_blow_up_is_reported_with_time_and_state():
    # Sec. V ESC parameters, washout at rest: Delta(0) = J(z0) = -85 drives a finite-time escape
    with pytest.raises(IntegrationError) as exc:
        simulate("esc", "quadratic", (-7, 6, 90), T=5.0, samples=11)
    err = exc.value
    assert err.cause == "blow-up"
    assert 0.2 < err.time < 0.3
    assert max(abs(v) for v in err.state[:2]) > 1e3
    assert "t = 0.29" in str(err)


@pytest.mark.parametrize("field", ["-log(z1) - z2**2", "1/z1 - z2**2", "-sqrt(z1) - z2**2"])
def test_gradient_blow_up_or_singularity_is_reported(field):
    # grad J is unbounded at z1 = 0, and the ascent drives the robot there
    with pytest.raises(IntegrationError) as exc:
        simulate("gradient", field, (1, 0.5, 0), T=50, samples=101)
    causes = ("too-much-work", "singularity", "blow-up", "nan", "step-size-collapse")
    assert exc.value.cause in causes
    assert exc.value.time is not None and 0 <= exc.value.time < 50
    assert exc.value.state[0] > 0


@pytest.mark.parametrize("kw, msg", [
    (dict(T=0.0), "horizon"), (dict(T=float("nan")), "horizon"), (dict(samples=1), "samples"),
    (dict(samples=2.5), "samples"), (dict(rtol=-1), "rtol"),
])
def test_bad_integration_arguments(kw, msg):
    setup = resolve_setup("gradient", "quadratic")
    args = dict(T=1.0, samples=10) | kw
    with pytest.raises(ParameterError, match=msg):
        integrate(setup.compiled, (1, 1, 0), setup.params.values, args.pop("T"), **args)


def test_bad_initial_condition():
    with pytest.raises(ParameterError, match="initial condition"):
        simulate("gradient", "quadratic", (1, math.nan, 0), T=1.0)


def test_warnings_travel_with_results():
    tr = simulate("esc", "parabolic_valley", (-1, 2, -60), T=1.0, samples=5,
                  reading={"washout_init": "steady"})
    assert any("not quadratic" in w for w in tr.warnings)
    tr = simulate("gradient", "quadratic", (1, 1, 0), T=1.0, samples=5, set_values={"k1": -1.0})
    assert any("k1" in w for w in tr.warnings)


def test_integrate_keeps_cvodes_as_its_default():
    setup = resolve_setup("gradient", "quadratic")
    tr = integrate(setup.compiled, (1, 1, 0), setup.params.values, 1.0, samples=5)
    assert tr.solver["method"] == "cvodes" and "error_estimate" not in tr.solver


@pytest.mark.parametrize("method", ["dop853", "rk4-fixed", "cvodes", "rk4"])
def test_every_method_can_report_an_error_estimate(method):
    setup = resolve_setup("esc", "quadratic", reading={"washout_init": "steady"})
    tr = integrate(setup.compiled, (-3, 2, 45), setup.params.values, 5.0, samples=51,
                   method=method, rtol=1e-6, atol=1e-8, error_estimate=True)
    ref = integrate(setup.compiled, (-3, 2, 45), setup.params.values, 5.0, samples=51,
                    method="cvodes", rtol=1e-12, atol=1e-12, max_steps=10**7)
    true = float(np.hypot(*(tr.x[:, :2] - ref.x[:, :2]).T).max())
    est = tr.solver["error_estimate_position_m"]
    assert est is not None and tr.solver["error_estimate"] is not None
    assert 0.2 * true <= est <= 5 * true + 1e-12


def test_cli_simulate_reports_the_error_estimate(capsys):
    import json

    from sourceseek.cli import main

    assert main(["simulate", "--law", "esc", "--ic", "-3", "2", "45", "--T", "5",
                 "--samples", "11", "--reading", "washout_init=steady", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["solver"]["method"] == "dop853"
    assert d["solver"]["error_estimate"] > 0 and d["solver"]["error_estimate_position_m"] > 0
    assert main(["simulate", "--law", "esc", "--ic", "-3", "2", "45", "--T", "5",
                 "--samples", "11", "--reading", "washout_init=steady", "--json",
                 "--no-error-estimate", "--method", "cvodes"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["solver"]["method"] == "cvodes" and "error_estimate" not in d["solver"]


# --------------------------------------------------------------------------
# integrate_batch with a stop disk (status 6, "escaped", on the compiled DOP853)
# --------------------------------------------------------------------------

#: Starts of the ESC loop with the washout at rest: (-7, 6, 90) escapes, (1, 1, 0) does not.
_STOP_ICS = np.array([(-7.0, 6.0, 90.0), (-3.0, 2.0, 45.0), (1.0, 1.0, 0.0), (60.0, 0.0, 0.0)])
_STOP_KEYS = ("n_steps", "n_rhs", "n_rejected")


@pytest.fixture(scope="module")
def esc_rest():
    return resolve_setup("esc", "quadratic", reading={"washout_init": "rest"})


def _batch(setup, ics, **kw):
    from sourceseek.numeric.simulate import integrate_batch

    return integrate_batch(setup.compiled, ics, setup.params.values, kw.pop("T", 5.0),
                           samples=kw.pop("samples", 51), **kw)


def test_a_start_beyond_the_stop_disk_is_escaped_at_t0(esc_rest):
    from sourceseek.numeric.integrators import status_code
    from sourceseek.numeric.simulate import initial_states

    ics = _STOP_ICS[2:]  # (1, 1, 0) and (60, 0, 0)
    X0 = initial_states(esc_rest.compiled, ics, np.repeat(
        esc_rest.compiled.parameter_vector(esc_rest.params.values)[None], 2, axis=0))
    plain = _batch(esc_rest, ics[:1], T=2.0, samples=21)  # (60, 0, 0) fails without a stop
    assert not plain.failures
    # about the origin the second start is beyond 50 m; about (60, 0) the first is beyond 5 m
    for center, R, out in (((0.0, 0.0), 50.0, 1), ((60.0, 0.0), 5.0, 0)):
        b = _batch(esc_rest, ics, T=2.0, samples=21, stop_radius=R, stop_center=center)
        err = b.failures[out]
        assert err.cause == "escaped" and status_code(err.cause) == 6
        assert err.time == 0.0 and np.array_equal(err.state, X0[out])
        assert "stop radius" in str(err)
        assert np.array_equal(b.x[out, 0], X0[out]) and np.isnan(b.x[out, 1:]).all()
        assert np.asarray(b.solver["n_steps"])[out] == 0
        assert b.solver["stop"] == {"radius_m": R, "center": list(center)}
    # the member inside the disk (the first, about the origin) is that of the run without it
    b0 = _batch(esc_rest, ics, T=2.0, samples=21, stop_radius=50.0, stop_center=(0.0, 0.0))
    assert sorted(b0.failures) == [1]
    assert np.array_equal(b0.x[0], plain.x[0])
    for key in _STOP_KEYS:
        assert np.asarray(b0.solver[key])[0] == np.asarray(plain.solver[key])[0], key
    assert "stop" not in plain.solver


def test_a_stop_disk_never_reached_changes_no_array(esc_rest):
    plain = _batch(esc_rest, _STOP_ICS[:3], error_estimate=True)
    assert plain.failures, "(-7, 6, 90) at rest should fail (escape) within 5 s"
    never = _batch(esc_rest, _STOP_ICS[:3], error_estimate=True, stop_radius=1e12,
                   stop_center=(0.0, 0.0))
    assert np.array_equal(plain.x, never.x, equal_nan=True)
    for key in _STOP_KEYS:
        assert np.array_equal(plain.solver[key], never.solver[key]), key
    assert np.array_equal(plain.error_estimate, never.error_estimate, equal_nan=True)
    assert {i: (e.cause, e.time) for i, e in plain.failures.items()} == \
        {i: (e.cause, e.time) for i, e in never.failures.items()}


def test_an_escape_is_stopped_at_the_disk_and_the_samples_before_are_kept(esc_rest):
    R = 20.0
    plain = _batch(esc_rest, _STOP_ICS[:3])
    b = _batch(esc_rest, _STOP_ICS[:3], stop_radius=R, stop_center=(0.0, 0.0))
    err = b.failures[0]
    assert err.cause == "escaped" and np.hypot(*err.state[:2]) > R
    kept = b.t <= err.time
    assert np.array_equal(b.x[0, kept], plain.x[0, kept]) and np.isnan(b.x[0, ~kept]).all()
    assert np.all(np.hypot(b.x[0, kept, 0], b.x[0, kept, 1]) <= R)
    assert np.asarray(b.solver["n_rhs"])[0] < np.asarray(plain.solver["n_rhs"])[0]


@pytest.mark.parametrize("kw", [
    {"stop_radius": -1.0, "stop_center": (0, 0)}, {"stop_radius": 0.0, "stop_center": (0, 0)},
    {"stop_radius": float("nan"), "stop_center": (0, 0)},
    {"stop_radius": math.inf, "stop_center": (0, 0)},
    {"stop_radius": True, "stop_center": (0, 0)}, {"stop_radius": "5", "stop_center": (0, 0)},
    {"stop_radius": 5.0}, {"stop_center": (0, 0)},
    {"stop_radius": 5.0, "stop_center": (0, 0, 0)},
    {"stop_radius": 5.0, "stop_center": (0, math.nan)},
])
def test_a_bad_stop_disk_is_refused(esc_rest, kw):
    with pytest.raises(ParameterError, match="stop_"):
        _batch(esc_rest, _STOP_ICS[:1], T=1.0, samples=3, **kw)


@pytest.mark.parametrize("method", ["rk4", "rk4-fixed", "cvodes"])
def test_a_stop_disk_with_a_method_that_cannot_honour_it_is_refused(esc_rest, method):
    with pytest.raises(ParameterError, match="dop853"):
        _batch(esc_rest, _STOP_ICS[:1], T=1.0, samples=3, method=method, stop_radius=5.0,
               stop_center=(0.0, 0.0))


def test_a_stop_disk_without_a_c_compiler_is_refused_not_ignored(esc_rest, monkeypatch):
    import warnings

    from sourceseek.numeric import integrators

    monkeypatch.setattr(integrators, "kernel_for", lambda *a, **k: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback warning: the run does not start
        with pytest.raises(ParameterError, match="C compiler"):
            _batch(esc_rest, _STOP_ICS[:1], T=1.0, samples=3, stop_radius=5.0,
                   stop_center=(0.0, 0.0))
