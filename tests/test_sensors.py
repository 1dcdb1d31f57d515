"""The sensor chain and the gradient estimate of Sec. IV.B."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sourceseek.core.errors import ParameterError
from sourceseek.numeric.sensors import (
    GradientEstimator,
    PrandtlIshlinskii,
    SensorArray,
    SensorConfig,
    argmax_pairing,
    bridge_inverse,
    bridge_voltage,
    normalized_direction,
    total_strength,
)
from sourceseek.studies.fan import analyze_fan, fan_functions
from sourceseek.studies.lab import controllers

FNS = controllers()
FAN = fan_functions()
AN = analyze_fan()
VALLEY = [c.d for c in AN.active_critical if c.kind == "minimum"][0]
_RIDGE = AN.ridge()
assert _RIDGE is not None  # the fan field has a ridge (a circle of maxima)
RIDGE = _RIDGE.d


def _estimate_world(cfg, d, phi, theta, step=1e-2):
    """Read the chain at a pose and after a step along the heading; the world-frame estimate."""
    z0 = np.array([[d * math.cos(phi), d * math.sin(phi)]])
    z1 = z0 + step * np.array([[math.cos(theta), math.sin(theta)]])
    arr, est = SensorArray(1, cfg), GradientEstimator(1, cfg)
    for z in (z0, z1):
        w_r = np.array([[float(a) for a in FNS["airflow_robot"](z[0, 0], z[0, 1], theta)]])
        e = est.update(arr.read(w_r), z)
    g = np.array([float(a) for a in FNS["estimate_world"](e.grad_r[0, 0], e.grad_r[0, 1],
                                                           theta)])
    gt = np.array([float(a) for a in FAN["grad"](z1[0, 0], z1[0, 1])])
    return g, gt, e


@given(st.floats(0.5, 8.0), st.floats(0, 2 * math.pi), st.floats(0, 2 * math.pi))
def test_ideal_estimate_is_the_true_gradient_direction(d, phi, theta):
    """Noise, hysteresis, nonlinearity and quantization off: +grad J outside the ring."""
    g, gt, _ = _estimate_world(SensorConfig.ideal(), d, phi, theta)
    dd = math.hypot(d * math.cos(phi) + 1e-2 * math.cos(theta),
                    d * math.sin(phi) + 1e-2 * math.sin(theta))
    if np.hypot(*g) < 1e-9:  # moving exactly tangentially: |Delta J| = 0
        return
    cos = g @ gt / (np.hypot(*g) * np.hypot(*gt))
    expected = -1.0 if VALLEY < dd < RIDGE else 1.0
    assert cos == pytest.approx(expected, abs=1e-9)


def test_ideal_estimate_magnitude_is_the_directional_derivative():
    """|Delta J| -> |<grad J, m>| as the step shrinks, with order 1 (forward difference)."""
    d, phi, theta = 2.0, 0.4, 2.5
    steps = np.array([4e-2, 2e-2, 1e-2, 5e-3])
    errs = []
    for h in steps:
        g, gt, _ = _estimate_world(SensorConfig.ideal(), d, phi, theta, step=h)
        z1 = np.array([d * math.cos(phi), d * math.sin(phi)]) + h * np.array(
            [math.cos(theta), math.sin(theta)])
        gm = np.array([float(a) for a in FAN["grad"](*(z1 - 0.5 * h * np.array(
            [math.cos(theta), math.sin(theta)])))])
        errs.append(abs(np.hypot(*g) - abs(gm @ [math.cos(theta), math.sin(theta)])))
    # the midpoint is the forward difference's natural point: second order there
    slope = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert 1.7 < slope < 2.3


def test_nonlinear_response_biases_the_direction():
    """With the saturating response on, the direction is no longer exact (off-axis wind)."""
    cfg = SensorConfig(hysteresis=False, quantization=False, noise=False)
    g, gt, _ = _estimate_world(cfg, 0.95, 0.0, math.pi / 8 + math.pi)
    ang = math.degrees(math.acos(g @ gt / (np.hypot(*g) * np.hypot(*gt))))
    assert ang > 1.0
    g, gt, _ = _estimate_world(cfg, 2.0, 0.0, math.pi)  # wind along the axis: exact
    assert g @ gt / (np.hypot(*g) * np.hypot(*gt)) == pytest.approx(1.0, abs=1e-12)


def test_direction_must_be_rotated_with_theta():
    """Taking the robot-frame estimate as a world vector is wrong unless theta = 0."""
    d, phi, theta = 2.0, 0.3, 1.2
    g, gt, e = _estimate_world(SensorConfig.ideal(), d, phi, theta)
    unrotated = e.grad_r[0]
    c_rot = g @ gt / (np.hypot(*g) * np.hypot(*gt))
    c_raw = unrotated @ gt / (np.hypot(*unrotated) * np.hypot(*gt))
    assert c_rot == pytest.approx(1.0, abs=1e-9)
    assert c_raw < 0.9


QUADRANTS = [(0.0, 0.5 * math.pi), (0.5 * math.pi, math.pi), (math.pi, 1.5 * math.pi),
             (1.5 * math.pi, 2 * math.pi)]


@pytest.mark.parametrize("quadrant", range(4))
@given(frac=st.floats(0.05, 0.95), speed=st.floats(0.5, 4.5))
def test_argmax_pairing_picks_the_upwind_pair_in_every_quadrant(quadrant, frac, speed):
    """The exposed sensors are those facing the wind (ideal chain; realistic chain without
    noise wherever both components exceed 0.2 m/s: below, the play operators' dead zone and one
    ADC code can make the two sensors of an axis read alike)."""
    lo, hi = QUADRANTS[quadrant]
    alpha = lo + frac * (hi - lo)  # direction the airflow goes, robot frame
    w_r = speed * np.array([[math.cos(alpha), math.sin(alpha)]])
    chains = [SensorConfig.ideal()]
    if np.abs(w_r).min() >= 0.2:
        chains.append(SensorConfig(noise=False))
    for cfg in chains:
        S = SensorArray(1, cfg).read(w_r)
        S_z, pair = argmax_pairing(S)
        # the wind comes from alpha + pi: front (0) if cos(alpha) < 0, back (2) otherwise
        assert pair[0, 0] == (0 if math.cos(alpha) < 0 else 2)
        assert pair[0, 1] == (1 if math.sin(alpha) < 0 else 3)
        if not cfg.nonlinear:
            assert np.allclose(S_z[0], w_r[0], atol=1e-12)  # the airflow velocity itself
        else:
            assert np.all(np.sign(S_z[0]) == np.sign(w_r[0]))


def test_pairing_without_shielding_still_gives_the_airflow():
    cfg = SensorConfig.ideal(shielding=1.0)
    w_r = np.array([[-1.2, 0.7], [0.3, -2.0]])
    S_z, _ = argmax_pairing(SensorArray(2, cfg).read(w_r))
    assert np.allclose(S_z, w_r)
    assert np.allclose(total_strength(S_z), np.hypot(*w_r.T))


def test_normalized_direction_guard():
    out = normalized_direction(np.array([[0.0, 0.0], [3.0, 4.0]]))
    assert np.array_equal(out[0], [0.0, 0.0]) and np.allclose(out[1], [0.6, 0.8])


positions = st.lists(st.tuples(st.sampled_from([0.0, 1e-12, 1e-4, 5e-4, 2e-3, 0.05]),
                               st.floats(0, 2 * math.pi)), min_size=2, max_size=25)


@given(positions, st.lists(st.floats(-5, 5), min_size=25, max_size=25))
def test_dirty_derivative_never_divides_by_zero(moves, readings):
    cfg = SensorConfig.ideal(min_step=1e-3, delta_j_init=0.7)
    est = GradientEstimator(1, cfg)
    z = np.zeros((1, 2))
    prev_dj = None
    for k, (step, ang) in enumerate(moves):
        z = z + step * np.array([[math.cos(ang), math.sin(ang)]])
        dj, moved = est.dirty_derivative(np.array([readings[k]]), z)
        assert np.isfinite(dj).all()
        assert abs(dj[0]) <= 10.0 / cfg.min_step + 1e-9  # never divided by less than min_step
        if k == 0:
            assert dj[0] == 0.7 and not moved[0]
        elif not moved[0]:
            assert dj[0] == prev_dj
        prev_dj = dj[0]


def test_dirty_derivative_accumulates_small_moves():
    est = GradientEstimator(1, SensorConfig.ideal(min_step=1e-3))
    est.dirty_derivative(np.array([1.0]), np.zeros((1, 2)))
    dj, moved = est.dirty_derivative(np.array([1.5]), np.array([[4e-4, 0.0]]))
    assert not moved[0] and dj[0] == 1.0  # held (delta_j_init)
    dj, moved = est.dirty_derivative(np.array([2.0]), np.array([[1.0e-3, 0.0]]))
    assert moved[0] and dj[0] == pytest.approx(1.0 / 1e-3)  # over the whole 1 mm


def test_prandtl_ishlinskii_is_monotone_rate_independent_and_hysteretic(rng):
    op = PrandtlIshlinskii()
    x = np.cumsum(rng.normal(0, 0.3, 400))
    y = op.apply(x)
    dx, dy = np.diff(x), np.diff(y)
    assert np.all(dx * dy >= -1e-15)  # never moves against its input
    # rate independence: inserting intermediate points on each segment changes nothing
    fine = np.concatenate([np.linspace(a, b, 5, endpoint=False)
                           for a, b in zip(x[:-1], x[1:], strict=True)] + [x[-1:]])
    yf = op.apply(fine)
    assert np.allclose(yf[::5], y, atol=1e-12)
    # loop width for a saturating cycle equals 2 sum w_j r_j
    cyc = np.concatenate([np.linspace(0, 5, 501), np.linspace(5, 0, 501)[1:]])
    yc = op.apply(cyc)
    up, down = yc[:501], yc[500:][::-1]
    assert (down - up).max() == pytest.approx(op.max_gap, rel=1e-9)
    assert op.max_gap == pytest.approx(1.0)


def test_prandtl_ishlinskii_validation():
    with pytest.raises(ParameterError):
        PrandtlIshlinskii(thresholds=(0.0, 0.5), weights=(1.0,))
    with pytest.raises(ParameterError):
        PrandtlIshlinskii(thresholds=(0.5, 0.2), weights=(1.0, 1.0))
    with pytest.raises(ParameterError):
        PrandtlIshlinskii(weights=(1.0, -1.0, 0.0, 0.0, 0.0))


def test_calibration_reproduces_the_papers_line():
    """rho_max makes the least-squares line through the averaged loop S = 23.80 dR/R0."""
    for q_s in (1.0, 2.0, 3.0):
        cfg = SensorConfig(q_s=q_s)
        loop = cfg.calibration_loop()
        G, *_ = np.linalg.lstsq(loop["rho_avg"][:, None], loop["q"], rcond=None)
        assert G[0] == pytest.approx(cfg.calibration.gain, rel=1e-10)
    assert SensorConfig(q_s=1.0).rho_max != SensorConfig(q_s=3.0).rho_max
    loop = SensorConfig().calibration_loop()
    assert np.all(np.diff(loop["rho_up"]) >= 0) and np.all(np.diff(loop["rho_avg"]) >= 0)


def test_bridge_and_adc():
    rho = np.linspace(-0.3, 0.3, 41)
    assert np.allclose(bridge_inverse(bridge_voltage(rho, 5.0), 5.0), rho)
    cfg = SensorConfig(noise=False, hysteresis=False, shielding=1.0)
    arr = SensorArray(1, cfg)
    assert np.array_equal(arr.read(np.zeros((1, 2))), np.zeros((1, 4)))  # mid code = 0
    q = np.linspace(-4.5, 4.5, 301)
    exact = cfg.static_reading(q)
    got = np.array([SensorArray(1, cfg).read(np.array([[x, 0.0]]))[0, 0] for x in q])
    err = np.abs(got - exact)
    # half a code, times the bridge's slope change over the range (< 20%)
    assert 0 < err.max() < 0.5 * cfg.lsb_reading * 1.2
    assert cfg.updated(bits=14).lsb_reading < cfg.lsb_reading / 10


def test_noise_is_seeded_and_a_failed_sensor_reads_zero():
    cfg = SensorConfig(working=(True, True, False, True))
    w_r = np.array([[1.0, -0.5], [-2.0, 0.3]])
    a = SensorArray(2, cfg, np.random.default_rng(5)).read(w_r, 0.3)
    b = SensorArray(2, cfg, np.random.default_rng(5)).read(w_r, 0.3)
    c = SensorArray(2, cfg, np.random.default_rng(6)).read(w_r, 0.3)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.all(a[:, 2] == 0.0)
    with pytest.raises(ParameterError, match="Generator"):
        SensorArray(1, SensorConfig())


@pytest.mark.parametrize("kw", [dict(shielding=0.0), dict(shielding=1.5), dict(bits=1),
                                dict(sample_period=0.0), dict(sign_relation="up"),
                                dict(magnitude="norm"), dict(turbulence=-0.1),
                                dict(working=(True,))])
def test_sensor_config_validation(kw):
    with pytest.raises(ParameterError):
        SensorConfig(**kw)
