"""The ESC loop in python-control (a test oracle) and the ESC loop through the drive."""

import math

import numpy as np
import pytest

from sourceseek import api
from sourceseek.core.errors import ParameterError
from sourceseek.core.readings import Reading
from sourceseek.studies import drive as D
from sourceseek.studies import drive_loop as L

STEADY = Reading(washout_init="steady")


def _tolerance_units(a, b, rtol, atol):
    return np.max(np.abs(a - b) / (atol + rtol * np.abs(b)))


@pytest.mark.parametrize(("reading", "T"), [
    (STEADY, 5.0),
    # with the filter at rest the loop escapes at t = 0.2956 s: stop before
    (Reading(), 0.25),
])
def test_interconnect_agrees_with_the_casadi_loop(reading, T):
    """Two implementations of the Sec. V ESC loop from (-7, 6, 90 deg): python-control
    interconnect + SciPy DOP853 vs CasADi + CVODES. Both at rtol 1e-10; the trajectories
    agree to 1e-6 in units of (1e-8 + 1e-6 |x|)."""
    setup = api.resolve_setup("esc", "quadratic", reading=reading)
    t, x = L.simulate_esc_interconnect(setup, (-7, 6, 90), T, samples=201)
    tr = api.simulate("esc", "quadratic", (-7, 6, 90), reading=reading, T=T, samples=201,
                      rtol=1e-10, atol=1e-12)
    assert np.allclose(t, tr.t)
    assert _tolerance_units(x, tr.x, rtol=1e-6, atol=1e-8) < 1.0
    assert np.abs(x[-1, :2]).max() > 0.1  # not trivially at rest


def test_the_oracle_can_fail():
    """A 1 % change of k2 in one implementation is caught."""
    ref = api.simulate("esc", "quadratic", (-7, 6, 90), reading=STEADY, T=5.0, samples=201,
                       rtol=1e-10, atol=1e-12)
    wrong = api.resolve_setup("esc", "quadratic", reading=STEADY, set_values={"k2": 20.2})
    _, x = L.simulate_esc_interconnect(wrong, (-7, 6, 90), 5.0, samples=201)
    assert _tolerance_units(x, ref.x, rtol=1e-6, atol=1e-8) > 1e3


def test_interconnect_structure():
    setup = api.resolve_setup("esc", "quadratic", reading=STEADY)
    sys = L.esc_interconnect(setup)
    assert [s.name for s in sys.syslist] == ["unicycle", "washout", "esc_law"]
    assert sys.nstates == 4 and sys.ninputs == 0
    assert sys.state_labels == ["unicycle_z1", "unicycle_z2", "unicycle_theta", "washout_eta"]
    with pytest.raises(ParameterError):
        L.esc_interconnect(api.resolve_setup("gradient", "quadratic"))


def _experiment(omega0, reading=STEADY):
    return api.resolve_setup("esc", "quadratic", params="esc_experiment",
                             set_values={"omega0": omega0}, reading=reading)


def test_drive_loop_starts_where_the_casadi_loop_starts():
    for rd in (STEADY, Reading()):
        setup = _experiment(0.6, rd)
        tr = L.simulate_through_drive(setup, (-2, 1.5, 90), 0.05)
        p = setup.compiled.parameter_vector(setup.params.values)
        assert np.allclose(tr.x[0, :4], setup.compiled.initial_state((-2, 1.5, math.pi / 2), p))
        assert np.all(tr.x[0, 4:] == 0)


def test_stiff_unsaturated_drive_reproduces_the_ideal_loop():
    """With a fast PI wheel loop (bandwidth ~ 0.4/T_s), no clamp and no deadband, the
    ESC loop through the drive approaches the ideal one as T_s -> 0, at first order."""
    setup = _experiment(0.4)
    T = 10.0
    ideal = api.simulate("esc", "quadratic", (-2, 1.5, 90), params=setup.params,
                         reading=STEADY, T=T, samples=10001)
    errs = []
    steps = [0.01, 0.003, 0.001]
    for Ts in steps:
        dv = D.NexusDrive(sample_time=Ts, Kp=0.5, Ki=0.3 / Ts, Kd=0.0, output_limit=1e9,
                          deadband=0.0, wheel_speed_no_load=255.0, motor_time_constant=Ts)
        tr = L.simulate_through_drive(setup, (-2, 1.5, 90), T, drive=dv, substeps=4)
        z = np.column_stack([np.interp(tr.t, ideal.t, ideal.z1),
                             np.interp(tr.t, ideal.t, ideal.z2)])
        errs.append(np.abs(np.column_stack([tr.state("z1"), tr.state("z2")]) - z).max())
    order = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert 0.6 < order < 1.4
    assert errs[-1] < 1e-2


def test_rk4_substeps_have_converged():
    setup = _experiment(0.6)
    a = L.simulate_through_drive(setup, (-2, 1.5, 90), 60.0, substeps=10)
    b = L.simulate_through_drive(setup, (-2, 1.5, 90), 60.0, substeps=40)
    assert np.abs(a.x[:, :3] - b.x[:, :3]).max() < 1e-6


def test_drive_respects_the_clamp_and_the_kinematics():
    setup = _experiment(1.5)
    tr = L.simulate_through_drive(setup, (-2, 1.5, 90), 60.0)
    dv = tr.drive
    assert np.abs(tr.pid_outputs).max() <= dv.output_limit + 1e-9
    assert np.abs(tr.wheel_speeds).max() <= dv.K_m * dv.output_limit * (1 + 1e-9)
    # the unicycle realization never asks for a lateral velocity, and none is realized
    F = np.array(D.forward_kinematics().subs({D.r: 0.05, D.d_W: 0.3, D.d_L: 0.3}), dtype=float)
    assert np.abs(tr.wheel_set_points @ F[1]).max() < 1e-9
    assert np.abs(tr.wheel_speeds @ F[1]).max() < 1e-9
    assert tr.saturated_fraction() > 0.9


def test_dither_demand_matches_the_compiled_signals_and_their_derivative():
    setup = _experiment(1.5)
    tr = api.simulate("esc", "quadratic", (-2, 1.5, 90), params=setup.params, reading=STEADY,
                      T=4.0, samples=40001)
    dem = L.dither_demand(setup, tr.t, tr.x)
    p = setup.compiled.parameter_vector(setup.params.values)
    sig = setup.compiled.signals
    names = sig.name_out()
    k = np.arange(0, len(tr.t), 997)
    for i in k:
        out = sig(tr.t[i], tr.x[i], p)
        assert float(out[names.index("u")]) == pytest.approx(dem["u"][i], rel=1e-12, abs=1e-12)
        assert float(out[names.index("omega")]) == pytest.approx(dem["omega"][i], rel=1e-12,
                                                                  abs=1e-12)
    M = np.array(D.inverse_kinematics().subs({D.r: 0.05, D.d_W: 0.3, D.d_L: 0.3}), dtype=float)
    assert np.allclose(dem["wheel_speed"], np.column_stack([dem["u"], 0 * dem["u"],
                                                            dem["omega"]]) @ M.T)
    fd = np.gradient(dem["wheel_speed"], tr.t, axis=0)
    inner = slice(10, -10)
    scale = np.abs(dem["wheel_acceleration"]).max()
    assert np.abs(fd[inner] - dem["wheel_acceleration"][inner]).max() < 1e-3 * scale


def test_convergence_criterion():
    t = np.linspace(0, 100, 2001)
    om = 0.5
    # approach to 0.3, then circle the source at radius 0.8 (mean position at the source)
    rad = np.where(t < 20, 3.0 - 0.135 * t, 0.8)
    z1, z2 = rad * np.cos(om * t), rad * np.sin(om * t)
    c = L.convergence(t, z1, z2, om)
    assert c["converges"] and c["averaged_final_distance"] < 0.05
    assert math.isfinite(c["T_s_first_entry"]) and math.isnan(c["T_s_settle"])
    stuck = L.convergence(t, 3 + 0 * t, 0 * t, om)
    assert not stuck["converges"] and math.isnan(stuck["T_s_first_entry"])
    with pytest.raises(ParameterError):
        L.convergence(t[:10], z1[:10], z2[:10], om)


def test_through_drive_the_loop_locks_only_below_the_yaw_rate_limit():
    """The phase-locked ESC heading turns at omega0; the clamped wheels turn the robot at
    most at r w_lim / (l_x + l_y) (1.30 rad/s with the assumed motor)."""
    dv = D.NexusDrive()
    res = {}
    for om in (0.6, 1.5):
        tr = L.simulate_through_drive(_experiment(om), (-2, 1.5, 90), 200.0, drive=dv)
        res[om] = L.convergence(tr.t, tr.state("z1"), tr.state("z2"), om)["converges"]
    assert 0.6 < dv.yaw_rate_limit < 1.5
    assert res == {0.6: True, 1.5: False}


def test_drive_study_contract():
    res = L.drive_study([0.6, 2.0], T=80.0)
    out = res.to_dict()
    # the attributes are keyed by omega0 itself; to_dict keys them by its formatted value
    assert res.omega0 == (0.6, 2.0) and list(res.washout) == [0.6, 2.0]
    assert out["converges_through_drive"] == {
        f"{w:g}": c for w, c in res.converges_through_drive.items()}
    assert list(out)[:8] == ["params", "field", "ic", "reading", "T", "source", "drive",
                             "omega0"]
    for key in ("washout", "controllability_rank", "linearization_at_source",
                "wheel_speed_peak", "converges_through_drive"):
        assert key in out
    assert set(out["washout"]) == {"0.6", "2"}
    assert out["washout"]["0.6"]["gain"] == pytest.approx(0.6 / math.hypot(0.6, 0.5))
    assert out["controllability_rank"]["mecanum"] == 3
    assert out["controllability_rank"]["at_rest"]["unicycle"] == 2
    ev = sorted(out["linearization_at_source"]["eigenvalues"])
    assert ev[0] == pytest.approx(-2.0) and np.allclose(ev[1:], 0)
    assert all(isinstance(v, bool) for v in out["converges_through_drive"].values())
    assert out["reading"]["washout_init"] == "steady"
    with pytest.raises(ParameterError):
        L.drive_study([0.0])
    with pytest.raises(ParameterError):
        L.drive_study([70.0])  # above the wheel loop's Nyquist frequency



@pytest.mark.parametrize("seed", range(3))
def test_drive_step_signals_match_the_symbolic_model_at_random_points(seed):
    """The staged CasADi sample map against SymPy evaluation of the same laws."""
    import sympy as sp

    from sourceseek.symbolic import model
    from sourceseek.symbolic import symbols as S

    rng = np.random.default_rng(seed)
    setup = _experiment(0.6)
    dv = D.NexusDrive()
    lp = L.compile_drive_loop(setup)
    x = rng.normal(0, 1, len(lp.state_names))
    x[16:20] = rng.normal(0, 60, 4)  # integrators, some beyond the clamp
    x[24:28] = rng.normal(0, 5, 4)  # previous commands, inside the deadband
    t = float(rng.uniform(0, 50))
    p = setup.compiled.parameter_vector(setup.params.values)
    x_next, sig = (np.asarray(v).ravel() for v in lp.step(x, t, p, L.drive_parameter_vector(dv)))
    env = dict(zip(setup.loop.parameters, p, strict=True))
    env.update({S.z1: x[0], S.z2: x[1], S.theta: x[2], S.eta: x[3], S.t: t})
    law = model.esc_law(setup.field.J, setup.reading)
    u, om = (float(law[k].subs(env)) for k in ("u", "omega"))
    vals = dv.values()
    refs = [float(e.subs({S.u: u, S.omega: om, **vals})) for e in D.unicycle_realization()]
    ys = [(x[8 + i] - x[12 + i]) / dv.sample_time for i in range(4)]
    rf, y, i0, yp = sp.symbols("ref y I y_prev", real=True)
    i_new, out = D.wheel_pid(rf, y, i0, yp)
    pid = [[float(e.subs({rf: refs[i], y: ys[i], i0: x[16 + i], yp: x[20 + i], **vals}))
            for e in (i_new, out)] for i in range(4)]
    outs = [o for _, o in pid]
    quiet = all(abs(o) < dv.deadband for o in outs)
    applied = x[24:28] if quiet else np.array(outs)
    assert np.allclose(sig, [u, om, *refs, *ys, *outs, *applied], rtol=1e-12, atol=1e-9)
    assert np.allclose(x_next[12:16], x[8:12])  # phi_prev <- phi(t_k)
    assert np.allclose(x_next[16:20], [i for i, _ in pid])
    assert np.allclose(x_next[20:24], ys) and np.allclose(x_next[24:28], applied)


def test_drive_step_holds_the_previous_commands_inside_the_deadband():
    setup = _experiment(0.6)
    dv = D.NexusDrive()
    lp = L.compile_drive_loop(setup)
    q = L.drive_parameter_vector(dv)
    p = setup.compiled.parameter_vector(setup.params.values)
    x = np.zeros(len(lp.state_names))
    x[:4] = [-2.0, 1.5, 1.0, 0.0]
    x[24:28] = [7.0, -3.0, 2.0, 5.0]  # commands applied so far
    _, sig = lp.step(x, 1.0, p, q)
    sig = np.asarray(sig).ravel()
    refs = sig[2:6]
    # wheels that track their set points exactly (no error, no derivative) and
    # integrators at 1 count: every PID output is 1 count, inside the deadband
    x[8:12] = refs * dv.sample_time
    x[20:24] = refs
    x[16:20] = 1.0
    x_next, sig = (np.asarray(v).ravel() for v in lp.step(x, 1.0, p, q))
    assert np.allclose(sig[6:10], refs)
    names = lp.signal_names
    outs = sig[names.index("pid_front_left"):names.index("pid_front_left") + 4]
    applied = sig[names.index("applied_front_left"):names.index("applied_front_left") + 4]
    assert np.allclose(outs, 1.0)
    assert np.allclose(applied, x[24:28]) and np.allclose(x_next[24:28], x[24:28])
    # one command at the deadband: all four are published
    x[16] = dv.deadband + 0.5
    _, sig = lp.step(x, 1.0, p, q)
    applied = np.asarray(sig).ravel()[names.index("applied_front_left"):][:4]
    assert np.allclose(applied, [dv.deadband + 0.5, 1.0, 1.0, 1.0])
