"""The drive module: kinematics, wheel model, washout filter, linearizations."""

import math

import control as ct
import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from sourceseek.codegen.generate import compile_closed_loop, numpy_function
from sourceseek.core.errors import ParameterError
from sourceseek.core.params import NEXUS, NexusRobot
from sourceseek.core.readings import Reading
from sourceseek.studies import drive as D
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import get_field

GEO = {D.r: NEXUS.r, D.d_W: NEXUS.d_W, D.d_L: NEXUS.d_L}
finite = st.floats(-5, 5, allow_nan=False, allow_infinity=False)
positive = st.floats(0.01, 2.0, allow_nan=False, allow_infinity=False)


# --- kinematics ---------------------------------------------------------------


def test_forward_after_inverse_is_the_identity_symbolically():
    F, M = D.forward_kinematics(), D.inverse_kinematics()
    assert sp.simplify(F * M - sp.eye(3)) == sp.zeros(3, 3)
    # the fourth wheel combination (roller slip) moves nothing
    assert sp.simplify(F * sp.Matrix([1, 1, -1, -1])) == sp.zeros(3, 1)


@given(vx=finite, vy=finite, wz=finite, r=positive, dw=positive, dl=positive)
def test_kinematics_round_trip_numerically(vx, vy, wz, r, dw, dl):
    args = [D.r, D.d_W, D.d_L]
    M = np.array(numpy_function(D.inverse_kinematics(), args)(r, dw, dl), dtype=float)
    F = np.array(numpy_function(D.forward_kinematics(), args)(r, dw, dl), dtype=float)
    twist = np.array([vx, vy, wz])
    back = F @ (M @ twist)
    assert np.allclose(back, twist, rtol=1e-12, atol=1e-12 * (1 + np.abs(twist).max()))


def test_inverse_kinematics_of_table_I_by_hand():
    M = np.array(D.inverse_kinematics().subs(GEO), dtype=float)
    # w = (v_x -+ v_y -+ 0.3 omega_z) / 0.05
    expected = np.array([[1, -1, -0.3], [1, 1, 0.3], [1, 1, -0.3], [1, -1, 0.3]]) / 0.05
    assert np.allclose(M, expected, rtol=1e-14)


@given(vx=finite, vy=finite, wz=finite)
def test_nexus_base_controller_is_a_signed_relabeling(vx, vy, wz):
    """nexus_base_controller.cpp's motor-frame map, typed from the source, vs ours."""
    r, L = 0.05, 0.15 + 0.15
    lf = -(1 / r) * (-vx - vy - L * wz)
    lr = -(1 / r) * (-vx + vy - L * wz)
    rr = (1 / r) * (-vx - vy + L * wz)
    rf = (1 / r) * (-vx + vy + L * wz)
    M = np.array(D.inverse_kinematics().subs(GEO), dtype=float)
    fl, fr, rl, rr_ = M @ np.array([vx, -vy, -wz])
    assert np.allclose([lf, -rf, lr, -rr], [fl, fr, rl, rr_], atol=1e-9)


def test_unicycle_realization_reproduces_the_unicycle():
    wheels = D.unicycle_realization(S.u, S.omega)
    assert sp.simplify(D.forward_kinematics() * wheels - sp.Matrix([S.u, 0, S.omega])) \
        == sp.zeros(3, 1)
    moved = D.mecanum_platform(list(wheels), S.theta)
    assert sp.simplify(moved - model.unicycle(S.u, S.omega, S.theta)) == sp.zeros(3, 1)


def test_planar_motion_rotates_the_body_velocity():
    f = numpy_function(list(D.planar_motion(D.v_x, D.v_y, D.omega_z)),
                       [D.v_x, D.v_y, D.omega_z, S.theta])
    assert np.allclose(f(1.0, 0.0, 0.3, math.pi / 2), [0.0, 1.0, 0.3], atol=1e-15)
    assert np.allclose(f(0.0, 1.0, 0.0, math.pi / 2), [-1.0, 0.0, 0.0], atol=1e-15)


# --- wheel model ----------------------------------------------------------------


def _pid_reference(e_seq, y_seq, kp=4.0, ki=25.0, kd=0.75, ts=0.05, lim=150.0):
    """PIDCompute of the PIDControl class, typed from its source (the reference)."""
    clamp = lambda x: min(max(x, -lim), lim)  # noqa: E731
    i_term, last, outs = 0.0, 0.0, []
    for e, y in zip(e_seq, y_seq, strict=True):
        i_term = clamp(i_term + ki * ts * e)
        out = clamp(kp * e + i_term - kd / ts * (y - last))
        last = y
        outs.append(out)
    return outs


def test_wheel_pid_matches_the_c_source(rng):
    ref, y, i0, yp = sp.symbols("ref y I y_prev", real=True)
    i_new, out = D.wheel_pid(ref, y, i0, yp)
    f = numpy_function([i_new, out], [ref, y, i0, yp, D.Kp, D.Ki, D.Kd, D.T_s, D.u_lim])
    ys = rng.normal(0, 20, 200)
    refs = rng.normal(0, 20, 200)
    expected = _pid_reference(refs - ys, ys)
    integ, last, got = 0.0, 0.0, []
    for rf, yy in zip(refs, ys, strict=True):
        integ, o = (float(v) for v in f(rf, yy, integ, last, 4.0, 25.0, 0.75, 0.05, 150.0))
        last = yy
        got.append(o)
    assert np.allclose(got, expected, rtol=0, atol=1e-9)
    assert max(abs(np.array(got))) == pytest.approx(150.0)  # the clamp was exercised


def test_deadband_holds_the_previous_commands_when_all_are_small():
    cs, ps = sp.symbols("c0:4", real=True), sp.symbols("p0:4", real=True)
    f = numpy_function(D.deadband_hold(cs, ps, 10), [*cs, *ps])
    prev = [1.0, 2.0, 3.0, 4.0]
    assert np.allclose(f(9.0, -9.9, 0.0, 5.0, *prev), prev)
    assert np.allclose(f(9.0, -10.5, 0.0, 5.0, *prev), [9.0, -10.5, 0.0, 5.0])


def test_saturate_is_a_clamp():
    x = sp.Symbol("x", real=True)
    f = numpy_function(D.saturate(x, 3), [x])
    assert np.allclose(f(np.array([-7.0, -3.0, 0.5, 2.9, 10.0])), [-3, -3, 0.5, 2.9, 3])


def test_drive_defaults_and_validation():
    dv = D.NexusDrive()
    assert dv.robot == NexusRobot(0.05, 0.3, 0.3)
    assert (dv.sample_time, dv.Kp, dv.Ki, dv.Kd) == (0.05, 4.0, 25.0, 0.75)
    assert (dv.output_limit, dv.deadband) == (150.0, 10.0)
    assert dv.encoder_resolution == pytest.approx(2 * math.pi / (0.05 * 12 * 64))
    # limits follow from the kinematics: v_max = r w_lim, yaw_max = r w_lim / (l_x + l_y)
    assert dv.forward_speed_limit == pytest.approx(0.05 * dv.wheel_speed_limit)
    assert dv.yaw_rate_limit == pytest.approx(0.05 * dv.wheel_speed_limit / 0.3)
    assert "ASSUMPTION" in dv.sources["wheel_speed_no_load"]
    for bad in ({"sample_time": 0.0}, {"Kp": -1.0}, {"motor_time_constant": float("nan")},
                {"deadband": 200.0}):
        with pytest.raises(ParameterError):
            D.NexusDrive(**bad)


# --- washout filter -----------------------------------------------------------------


@pytest.mark.parametrize("h", [0.5, 2.0, 3.0])
def test_washout_state_space_is_the_models_filter(h):
    ss = D.washout_ss(h)
    # same transfer function as s/(s+h)
    tf = ct.ss2tf(ss)
    num, den = np.ravel(tf.num[0][0]), np.ravel(tf.den[0][0])
    assert np.allclose(num / den[0], [1.0, 0.0]) and np.allclose(den / den[0], [1.0, h])
    om = np.logspace(-2, 2, 50)
    assert np.allclose(ct.frequency_response(ss, om).frdata,
                       ct.frequency_response(D.washout_tf(h), om).frdata, rtol=1e-12)
    # same matrices as the washout the ESC closed loop integrates: differentiate its
    # eta equation and its Delta signal
    loop = model.esc_closed_loop(get_field("quadratic"), Reading())
    eta_dot, delta = loop.rhs[3], loop.signals["Delta"]
    J = loop.signals["J"]
    sub = {S.h: h}
    A = sp.diff(eta_dot, S.eta).subs(sub)
    B = sp.simplify(sp.diff(eta_dot, S.z1) / sp.diff(J, S.z1)).subs(sub)
    C = sp.diff(delta, S.eta)
    Dm = sp.simplify(sp.diff(delta, S.z1) / sp.diff(J, S.z1))
    assert np.allclose([ss.A[0, 0], ss.B[0, 0], ss.C[0, 0], ss.D[0, 0]],
                       [float(A), float(B), float(C), float(Dm)])


@pytest.mark.parametrize("h", [0.5, 3.0])
def test_washout_gain_and_phase_are_the_closed_form(h):
    om = np.array([0.2, 0.6, 1.5, 10.0, 100.0])
    g, ph = D.washout_response(h, om)
    assert np.allclose(g, om / np.sqrt(om**2 + h**2), rtol=1e-12)
    assert np.allclose(ph, np.degrees(np.arctan2(h, om)), rtol=1e-12)
    bode = D.washout_bode(h)
    assert bode["gain_db"][0] < -55 and abs(bode["gain_db"][-1]) < 1e-5


def test_washout_step_response_decays_like_exp_minus_h_t():
    t = np.linspace(0, 4, 81)
    resp = D.washout_step(0.5, t)
    assert np.allclose(np.ravel(resp.outputs), np.exp(-0.5 * t), atol=1e-10)


def test_tustin_is_exact_on_the_warped_frequency():
    h, Ts = 3.0, 0.05
    Hd = D.washout_discrete(h, Ts, "tustin")
    for om in (0.5, 10.0, 40.0):
        warped = 2 / Ts * math.tan(om * Ts / 2)
        assert complex(Hd(np.exp(1j * om * Ts))) == pytest.approx(1j * warped / (1j * warped + h),
                                                                  rel=1e-12)


def _slope(x, y):
    return np.polyfit(np.log(x), np.log(y), 1)[0]


@pytest.mark.parametrize(("h", "omega0"), [(3.0, 10.0), (0.5, 1.5)])
def test_discretization_errors_have_the_theoretical_orders(h, omega0):
    """Tustin: phase and gain errors O(Ts^2); ZOH: gain O(Ts) (the real factor 1 + h Ts/2),
    phase O(Ts^2) (the first-order term of the ZOH error is real for this filter)."""
    Ts = np.logspace(-4, -2, 7)
    tustin = [abs(D.discrete_phase_error(h, omega0, T, "tustin")) for T in Ts]
    zoh = [abs(D.discrete_phase_error(h, omega0, T, "zoh")) for T in Ts]
    zoh_gain = []
    for T in Ts:
        Hd = D.washout_discrete(h, T, "zoh")
        zoh_gain.append(abs(abs(complex(Hd(np.exp(1j * omega0 * T))))
                            / abs(complex(D.washout_tf(h)(1j * omega0))) - 1))
    assert 1.9 < _slope(Ts, tustin) < 2.1
    assert 1.9 < _slope(Ts, zoh) < 2.1
    assert 0.9 < _slope(Ts, zoh_gain) < 1.1
    assert zoh_gain[0] == pytest.approx(h * Ts[0] / 2, rel=1e-2)


def test_discretization_refuses_bad_input():
    with pytest.raises(ParameterError):
        D.discrete_phase_error(3.0, 100.0, 0.05)  # above Nyquist (62.8 rad/s)
    with pytest.raises(ParameterError):
        D.washout_discrete(3.0, 0.05, "euler")
    with pytest.raises(ParameterError):
        D.washout_tf(0.0)
    with pytest.raises(ParameterError):
        D.washout_response(1.0, [-1.0])


def test_washout_table_covers_every_esc_setting():
    rows = D.washout_table()
    sets = {r["set"] for r in rows}
    assert {"esc_quadratic", "esc_parabolic", "esc_box_w", "esc_experiment",
            "esc_experiment_omega0"} <= sets
    exp = [r for r in rows if r["set"] == "esc_experiment_omega0"]
    assert [r["omega0"] for r in exp] == [0.2, 0.4, 0.6, 1.5]
    for r in rows:
        assert r["gain"] == pytest.approx(r["omega0"] / math.hypot(r["omega0"], r["h"]))


# --- linearization --------------------------------------------------------------------


def _fd_jacobian(f, x0, u0, eps=1e-6):
    n, m = len(x0), len(u0)
    A, B = np.zeros((n, n)), np.zeros((n, m))
    for i in range(n):
        dx = np.zeros(n)
        dx[i] = eps
        A[:, i] = (f(x0 + dx, u0) - f(x0 - dx, u0)) / (2 * eps)
    for j in range(m):
        du = np.zeros(m)
        du[j] = eps
        B[:, j] = (f(x0, u0 + du) - f(x0, u0 - du)) / (2 * eps)
    return A, B


@pytest.mark.parametrize("seed", range(4))
def test_symbolic_jacobians_agree_with_finite_differences(seed):
    rng = np.random.default_rng(seed)
    theta0, v0 = rng.uniform(-math.pi, math.pi), rng.uniform(-0.5, 0.5)
    # platform: inputs the wheel speeds
    fp = numpy_function(list(D.mecanum_platform(D.w, S.theta).subs(GEO)),
                        [S.z1, S.z2, S.theta, *D.w])
    plat = D.mecanum_linearization(theta0, v0)
    M = np.array(D.inverse_kinematics().subs(GEO), dtype=float)
    A, B = _fd_jacobian(lambda x, u: np.asarray(fp(*x, *u), dtype=float).ravel(),
                        np.array([0.3, -0.2, theta0]), M @ np.array([v0, 0, 0]))
    assert np.allclose(plat.A, A, atol=1e-8) and np.allclose(plat.B, B, atol=1e-8)
    # unicycle
    fu = numpy_function(list(model.unicycle(S.u, S.omega, S.theta)), [S.z1, S.z2, S.theta,
                                                                      S.u, S.omega])
    uni = D.unicycle_linearization(theta0, v0)
    A, B = _fd_jacobian(lambda x, u: np.asarray(fu(*x, *u), dtype=float).ravel(),
                        np.array([0.0, 0.0, theta0]), np.array([v0, 0.0]))
    assert np.allclose(uni.A, A, atol=1e-8) and np.allclose(uni.B, B, atol=1e-8)
    # gradient law at the source, against the CasADi right-hand side
    k1, k2 = rng.uniform(0.1, 2), rng.uniform(0.1, 20)
    fld = get_field("quadratic_general", {"c1": rng.uniform(0.2, 3), "c2": rng.uniform(0.2, 3)})
    lin = D.gradient_law_at_source(fld, k1=k1, k2=k2, theta_star=theta0)
    comp = compile_closed_loop(model.gradient_closed_loop(fld))
    p = comp.parameter_vector({"k1": k1, "k2": k2})
    A, _ = _fd_jacobian(lambda x, u: comp.rhs(0.0, x, p), np.array([0.0, 0.0, theta0]),
                        np.zeros(0))
    assert np.allclose(lin.A, A, atol=1e-7)


def test_finite_differences_can_tell_a_wrong_jacobian():
    fu = numpy_function(list(model.unicycle(S.u, S.omega, S.theta)), [S.z1, S.z2, S.theta,
                                                                      S.u, S.omega])
    A, _ = _fd_jacobian(lambda x, u: np.asarray(fu(*x, *u), dtype=float).ravel(),
                        np.array([0.0, 0.0, 0.4]), np.array([0.3, 0.0]))
    wrong = D.unicycle_linearization(0.4, -0.3)  # sign of v0 flipped
    assert not np.allclose(wrong.A, A, atol=1e-8)


@given(theta0=st.floats(-math.pi, math.pi), v0=st.floats(0.05, 1.0))
def test_controllability_ranks(theta0, v0):
    assert D.controllability_rank(D.mecanum_linearization(theta0, v0)) == 3
    assert D.controllability_rank(D.mecanum_linearization(theta0, 0.0)) == 3
    assert D.controllability_rank(D.unicycle_linearization(theta0, v0)) == 3
    assert D.controllability_rank(D.unicycle_linearization(theta0, 0.0)) == 2


def test_platform_with_motors_is_controllable():
    sys = D.platform_with_motors(0.2, 0.1)
    assert sys.A.shape == (7, 7) and sys.B.shape == (7, 4)
    assert D.controllability_rank(sys) == 7


@given(theta=st.floats(-math.pi, math.pi), k1=st.floats(0.1, 5), k2=st.floats(0.1, 30),
       c1=st.floats(0.2, 4), c2=st.floats(0.2, 4))
def test_gradient_law_at_source_has_eigenvalues_k1_vHv_0_0(theta, k1, k2, c1, c2):
    fld = get_field("quadratic_general", {"c1": c1, "c2": c2})
    lin = D.gradient_law_at_source(fld, k1=k1, k2=k2, theta_star=theta)
    expected = -2 * k1 * (c1 * math.cos(theta) ** 2 + c2 * math.sin(theta) ** 2)
    assert lin.expected_nonzero == pytest.approx(expected, rel=1e-12)
    ev = np.sort_complex(lin.eigenvalues)
    assert ev[0].real == pytest.approx(expected, rel=1e-9)
    assert np.allclose(ev[1:], 0, atol=1e-7 * (1 + abs(expected) + k2))
    # the double zero is one Jordan block: only the heading direction is an eigenvector
    assert (lin.rank_A, lin.rank_A2) == (2, 1)
    assert np.allclose(np.abs(lin.null_vector), [0, 0, 1])


@pytest.mark.parametrize("grad_perp", ["minus90", "plus90"])
def test_gradient_law_at_source_symbolic_structure(grad_perp):
    res = D.gradient_law_at_source_symbolic(Reading(grad_perp=grad_perp))
    assert res["residual"] == 0
    assert res["A"][:, 2] == sp.zeros(3, 1)  # the heading column vanishes at the source


# --- wheel loop ----------------------------------------------------------------------


def _simulate_wheel_loop_directly(ref, dv, substeps=200):
    """Step the symbolic laws one sample at a time (RK4 on motor_lag)."""
    w_, d_ = sp.symbols("w d", real=True)
    vals = dv.values()
    lag = numpy_function(D.motor_lag(w_, d_).subs(vals), [w_, d_])
    a, b = sp.symbols("a b", real=True)
    enc = numpy_function(D.encoder_speed(a, b).subs(vals), [a, b])
    rf, y, i0, yp = sp.symbols("ref y I y_prev", real=True)
    pid = numpy_function([e.subs(vals) for e in D.wheel_pid(rf, y, i0, yp)], [rf, y, i0, yp])
    w, phi, phi_prev, integ, y_prev, out = 0.0, 0.0, 0.0, 0.0, 0.0, []
    h = dv.sample_time / substeps
    for rk in ref:
        out.append(w)
        yk = float(enc(phi, phi_prev))
        integ, d = (float(v) for v in pid(rk, yk, integ, y_prev))
        y_prev, phi_prev = yk, phi
        for _ in range(substeps):
            k1 = np.array([lag(w, d), w])
            k2 = np.array([lag(w + h / 2 * k1[0], d), w + h / 2 * k1[0]])
            k3 = np.array([lag(w + h / 2 * k2[0], d), w + h / 2 * k2[0]])
            k4 = np.array([lag(w + h * k3[0], d), w + h * k3[0]])
            w, phi = np.array([w, phi]) + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(out)


def test_wheel_loop_lti_matches_stepping_the_symbolic_laws():
    dv = D.NexusDrive()
    n = 120
    ref = 2.0 * np.sin(0.9 * np.arange(n) * dv.sample_time) + 1.0  # inside the clamps
    loop = D.wheel_loop(dv)
    resp = ct.forced_response(loop, np.arange(n) * dv.sample_time, ref)
    direct = _simulate_wheel_loop_directly(ref, dv)
    assert np.allclose(np.ravel(resp.outputs[0]), direct, atol=1e-7)


def test_wheel_loop_has_unit_dc_gain_and_is_stable():
    loop = D.wheel_loop()
    tw = ct.minreal(ct.ss2tf(loop[0, 0]), verbose=False)
    assert abs(complex(tw(1.0)) - 1) < 1e-9  # integral action: no steady error
    assert (np.abs(tw.poles()) < 1 - 1e-6).all()
    g, ph = D.wheel_loop_response([0.2, 2.0])
    assert g[0] > g[1] and ph[1] < ph[0] < 0
    bw = D.wheel_loop_bandwidth()
    gb, _ = D.wheel_loop_response([bw])
    assert gb[0] == pytest.approx(1 / math.sqrt(2), rel=1e-3)


def test_body_velocity_loop_is_the_wheel_loop_on_each_axis():
    bv = D.body_velocity_loop()
    wl = D.wheel_loop()
    om = np.array([0.1, 1.0, 5.0])
    fb = ct.frequency_response(bv, om).frdata  # (3, 3, K)
    fw = ct.frequency_response(wl[0, 0], om).frdata[0, 0]
    for i in range(3):
        assert np.allclose(fb[i, i], fw, rtol=1e-9)
        for j in range(3):
            if i != j:
                assert np.allclose(fb[i, j], 0, atol=1e-9)
