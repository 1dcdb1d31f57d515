"""The lab, simulated: closed loops on the four airflow sensors in the fan field.

Two sampled-data closed loops, each run on a batch of robots at once
([1] Sec. IV.B, VI.B):

- ``law="gradient"``: the projected gradient law eq:control_laws driven by
  the four-sensor estimate of :class:`sourceseek.numeric.sensors.GradientEstimator`,
  its robot-frame direction rotated to the world frame with the odometry
  heading theta;
- ``law="esc"``: the ESC law (:func:`sourceseek.symbolic.model.esc_law`: washout,
  eq:hat_J_z1, eq:hat_J_z2, eq:widehat_J, eq:ESC_control_laws) driven by the
  magnitude ``S_r = sqrt(S_1^2 + S_2^2)`` of the two sensors that remain (the
  partial-failure case of Sec. VI.B; which two is not stated, here sensors 1
  and 2, front and left).

At each tick of the sample clock (period ``SensorConfig.sample_period``) the
sensors are read at the robot's pose, the controller computes (u, omega), and
the unicycle eq:unicycle_model (with the washout state for ESC) is integrated
over the period with (u, omega) and the measurement held (zero-order hold,
classical RK4 on the generated right-hand side). Every numeric function here
-- the airflow in the robot frame, both controllers, the kinematics -- is
generated from :mod:`sourceseek.symbolic.model` and :mod:`sourceseek.studies.fan` by
:mod:`sourceseek.codegen.generate`; none is typed by hand.

The laws are run as printed, without actuator limits (``u_max``, ``omega_max``
add them): on the fan field's steep inner slope and with the noisy dirty
derivative the printed gradient law asks for speeds no wheel gives, and every
result carries the largest |u| of each run.

A run stops (its state is frozen) when it reaches the inner boundary of the
active area, ``d <= d_min`` ("reached the fan": the fit says nothing inside),
or the distance where the fitted speed becomes negative ("left the fitted
field").

Monte Carlo (:func:`monte_carlo`): initial positions uniform in area on the
annulus ``d_lo <= d <= d_hi`` about the fan (default 2.5 m to 5 m: below
``d_min / 0.2 = 2.5 m`` the T_s ball of radius 0.2 d0 lies inside the fan's
exclusion zone), headings uniform on [0, 360) degrees, drawn from
``numpy.random.default_rng([seed, 0])``; the same initial poses are used for
every omega0 (paired comparison), and all runs of a study form one batch whose
sensor noise comes from ``default_rng([seed, 1])``. Reported per run: T_s (time to the final 20% of
the initial distance to the fan, [1] Sec. VI.B, Fig. box_exp; both readings of
:func:`sourceseek.numeric.metrics.settling_time`) and the final distance.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from sourceseek.codegen.generate import numpy_function
from sourceseek.core.errors import ParameterError
from sourceseek.core.limits import check_work
from sourceseek.core.params import (
    FAN_FIT,
    SWEEPS,
    TS_FRACTION,
    FanFit,
    check_positive,
    get_parameter_set,
)
from sourceseek.core.readings import Reading
from sourceseek.numeric.integrators import rk4_step
from sourceseek.numeric.metrics import final_distance, settling_time
from sourceseek.numeric.sensors import (
    GradientEstimator,
    SensorArray,
    SensorConfig,
    argmax_pairing,
    total_strength,
)
from sourceseek.studies.fan import airflow_field, analyze_fan, fan_functions
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.model import (
    esc_law,
    inner,
    perp,
    projected_gradient_law,
    unicycle,
    v_theta,
    washout,
)

__all__ = [
    "ESC_SENSORS",
    "LabBatch",
    "LabResult",
    "Region",
    "SensorFindings",
    "controllers",
    "figure_boxplots",
    "figure_trajectories",
    "initial_poses",
    "monte_carlo",
    "sensor_findings",
    "simulate_lab",
]

#: Sensors that remain in the partial-failure experiment (0-based: 1 and 2).
ESC_SENSORS = (0, 1)
#: The paper's omega0 values of the experiment, Sec. VI.B.
EXPERIMENT_OMEGA0 = SWEEPS["esc_experiment_omega0"].values

G1R, G2R = sp.symbols("g_1r g_2r", real=True)  # estimate in the robot frame


@lru_cache(maxsize=8)
def controllers(fit: FanFit = FAN_FIT, reading: Reading | None = None) -> dict[str, Callable]:
    """Generated numeric functions of the lab loops.

    Parameters
    ----------
    fit : FanFit
        The fan field.
    reading : Reading, optional
        Reading (``grad_perp`` per section; ``dither_amplitude`` for ESC).

    Returns
    -------
    dict of callable
        ``airflow_robot(z1, z2, theta) -> [w_1r, w_2r]`` the airflow in the
        robot frame (``w_1r = <v(theta), w>``, ``w_2r = <v(theta + pi/2), w>``);
        ``gradient(g_1r, g_2r, theta, k1, k2) -> [u, omega]`` eq:control_laws
        with grad J = g_1r v(theta) + g_2r v(theta + pi/2);
        ``estimate_world(g_1r, g_2r, theta) -> [g_1, g_2]`` that rotation;
        ``esc(J_measured, eta, theta, t, k1, k2, a, h, C_z1, C_z2, omega0) -> [u,
        omega]`` :func:`sourceseek.symbolic.model.esc_law`;
        ``plant(u, omega, theta, J_measured, eta, h) -> [z1', z2', theta', eta']``
        eq:unicycle_model with the washout state.
    """
    rd = reading or Reading()
    rd_g, rd_e = rd.resolved("gradient"), rd.resolved("esc")
    w = airflow_field(fit)
    vt, vt_perp = v_theta(S.theta), v_theta(S.theta + sp.pi / 2)
    w_r = [inner(vt, w), inner(vt_perp, w)]
    g_world = G1R * vt + G2R * vt_perp
    # [1] eq:control_laws on the sensor estimate, rotated to the world frame with theta
    u_g, om_g = projected_gradient_law(g_world, perp(g_world, rd_g.grad_perp), vt)
    law = esc_law(S.J_measured, rd_e)
    eta_dot, _ = washout(S.J_measured)
    # [1] eq:unicycle_model, and the washout state eta' = h (J - eta)
    f = [*unicycle(S.u, S.omega, S.theta), eta_dot]
    esc_args = [S.J_measured, S.eta, S.theta, S.t, S.k1, S.k2, S.a, S.h, S.C_z1, S.C_z2, S.omega0]
    return {
        "airflow_robot": numpy_function(w_r, [S.z1, S.z2, S.theta]),
        "gradient": numpy_function([u_g, om_g], [G1R, G2R, S.theta, S.k1, S.k2]),
        "estimate_world": numpy_function([g_world[0], g_world[1]], [G1R, G2R, S.theta]),
        "esc": numpy_function([law["u"], law["omega"]], esc_args),
        "plant": numpy_function(f, [S.u, S.omega, S.theta, S.J_measured, S.eta, S.h]),
    }


@dataclass(frozen=True)
class Region:
    """Where random initial positions are drawn: an annulus about the fan.

    Parameters
    ----------
    d_lo, d_hi : float
        Inner and outer radius [m], ``d_min <= d_lo < d_hi``.
    """

    d_lo: float = 2.5
    d_hi: float = 5.0

    def __post_init__(self) -> None:
        lo, hi = check_positive("region d_lo", self.d_lo), check_positive("region d_hi", self.d_hi)
        if hi <= lo:
            raise ParameterError(f"region: d_hi = {hi:g} must exceed d_lo = {lo:g}")

    def describe(self) -> str:
        """One line for captions."""
        return (f"uniform in area on {self.d_lo:g} m <= d <= {self.d_hi:g} m about the fan, "
                "heading uniform on [0, 360) deg")


def initial_poses(n: int, rng: np.random.Generator, region: Region = Region(),
                  fit: FanFit = FAN_FIT) -> np.ndarray:
    """Random initial poses, uniform in area on the annulus, heading uniform.

    Parameters
    ----------
    n : int
        Number of poses.
    rng : numpy.random.Generator
        Source of randomness.
    region : Region
        The annulus.
    fit : FanFit
        Fan position and ``d_min``.

    Returns
    -------
    numpy.ndarray
        Shape (n, 3): ``z1 [m], z2 [m], theta [rad]``.
    """
    if region.d_lo < fit.d_min:
        raise ParameterError(f"region: d_lo = {region.d_lo:g} m is inside d_min = {fit.d_min:g} m")
    u = rng.random((n, 3))
    d = np.sqrt(region.d_lo**2 + u[:, 0] * (region.d_hi**2 - region.d_lo**2))
    phi = 2 * math.pi * u[:, 1]
    return np.stack([fit.center[0] + d * np.cos(phi), fit.center[1] + d * np.sin(phi),
                     2 * math.pi * u[:, 2]], axis=1)


@dataclass(frozen=True)
class LabBatch:
    """A batch of lab runs on the sample clock.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s], shape (N,).
    z1, z2, theta : numpy.ndarray
        Poses, shape (N, n).
    status : tuple of str
        Per run: ``"running"`` (to the horizon), ``"reached_fan"``,
        ``"left_field"``.
    t_stop : numpy.ndarray
        When a run stopped [s] (nan if it did not), shape (n,).
    law : str
        ``"gradient"`` or ``"esc"``.
    params : mapping of str to float
        Law parameters; per-run omega0 in `omega0`.
    omega0 : numpy.ndarray
        Per-run omega0 [rad/s] (nan for the gradient law), shape (n,).
    sensors : SensorConfig
        The sensor chain.
    reading : mapping of str to str
        The reading, resolved for the law.
    diagnostics : dict
        ``grad_cos`` cosine between the estimate and the true gradient at each
        sample (gradient law; nan where either vanishes), shape (N-1, n);
        ``speed_max`` max |u| per run.
    """

    t: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    theta: np.ndarray
    status: tuple[str, ...]
    t_stop: np.ndarray
    law: str
    params: Mapping[str, float]
    omega0: np.ndarray
    sensors: SensorConfig
    reading: Mapping[str, str]
    diagnostics: dict = field(default_factory=dict)

    def subset(self, idx: np.ndarray) -> LabBatch:
        """The runs `idx` of this batch, as a batch."""
        idx = np.asarray(idx)
        diag = {k: (v[..., idx] if isinstance(v, np.ndarray) else v)
                for k, v in self.diagnostics.items()}
        return LabBatch(self.t, self.z1[:, idx], self.z2[:, idx], self.theta[:, idx],
                        tuple(self.status[i] for i in idx), self.t_stop[idx], self.law,
                        self.params, self.omega0[idx], self.sensors, self.reading, diag)

    def distance(self, point: Sequence[float] = FAN_FIT.center) -> np.ndarray:
        """Distance to `point` [m], shape (N, n)."""
        return np.hypot(self.z1 - point[0], self.z2 - point[1])


def _held(plant, u, om, J, h) -> Callable[[float, np.ndarray], np.ndarray]:
    """The generated plant with (u, omega), the measured J and h held: ``f(t, x)``, x (4, n)."""
    return lambda _t, y: np.asarray(plant(u, om, y[2], J, y[3], h), dtype=float)


def simulate_lab(
    law: str,
    poses: np.ndarray,
    *,
    T: float,
    sensors: SensorConfig | None = None,
    omega0: Sequence[float] | np.ndarray | float | None = None,
    params: Mapping[str, float] | None = None,
    reading: Reading | None = None,
    rng: np.random.Generator | None = None,
    u_max: float | None = None,
    omega_max: float | None = None,
    fit: FanFit = FAN_FIT,
) -> LabBatch:
    """Run a batch of sensor-driven closed loops in the fan field.

    Parameters
    ----------
    law : {"gradient", "esc"}
        Control law.
    poses : numpy.ndarray
        Initial poses ``(z1, z2, theta [rad])``, shape (n, 3).
    T : float
        Horizon [s].
    sensors : SensorConfig, optional
        Sensor chain (default :class:`SensorConfig`; for ESC only sensors 1
        and 2 are used).
    omega0 : float or sequence of float, optional
        ESC dither frequency per run [rad/s] (default: the parameter set's).
    params : mapping of str to float, optional
        Law parameters (default ``grad_experiment`` or ``esc_experiment``,
        Sec. VI.B).
    reading : Reading, optional
        Reading. ESC: ``washout_init="rest"`` (default) starts the washout at
        eta = 0, ``"steady"`` at the first measurement.
    rng : numpy.random.Generator, optional
        Noise source (required if the sensors are noisy).
    u_max, omega_max : float, optional
        Actuator limits |u| <= u_max [m/s], |omega| <= omega_max [rad/s]
        (default: none, the law as printed; the paper gives no limits).
    fit : FanFit
        The fan field.

    Returns
    -------
    LabBatch
    """
    if u_max is not None:
        u_max = check_positive("u_max", u_max)
    if omega_max is not None:
        omega_max = check_positive("omega_max", omega_max)
    if law not in ("gradient", "esc"):
        raise ParameterError(f"law must be 'gradient' or 'esc', got {law!r}")
    cfg = sensors or SensorConfig()
    T = check_positive("T (horizon)", T)
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3 or not np.isfinite(poses).all():
        raise ParameterError("poses must be a finite array of shape (n, 3)")
    n = poses.shape[0]
    ps = get_parameter_set("grad_experiment" if law == "gradient" else "esc_experiment")
    pv = dict(ps.values)
    pv.update(params or {})
    rd = (reading or Reading()).resolved(law)
    fns = controllers(fit, rd)
    ffn = fan_functions(fit)
    an = analyze_fan(fit)
    d_out = an.d_zero if an.d_zero is not None else math.inf
    dt = cfg.sample_period
    N = int(round(T / dt)) + 1
    t = np.arange(N) * dt
    if law == "esc":
        w0 = np.broadcast_to(np.asarray(pv["omega0"] if omega0 is None else omega0,
                                        dtype=float), (n,)).copy()
        for x in w0:
            check_positive("omega0", x)
    else:
        w0 = np.full(n, np.nan)
    arr = SensorArray(n, cfg, rng)
    est = GradientEstimator(n, cfg)
    x = np.zeros((4, n))
    x[:3] = poses.T
    Z1, Z2, TH = (np.empty((N, n)) for _ in range(3))
    active = np.ones(n, dtype=bool)
    status = np.array(["running"] * n, dtype=object)
    t_stop = np.full(n, np.nan)
    speed = np.zeros(n)
    speed_max = np.zeros(n)
    grad_cos = np.full((N - 1, n), np.nan) if law == "gradient" else None
    k1, k2 = pv["k1"], pv["k2"]
    for k in range(N):
        Z1[k], Z2[k], TH[k] = x[0], x[1], x[2]
        dist = np.hypot(x[0] - fit.center[0], x[1] - fit.center[1])
        hit = active & (dist <= fit.d_min)
        out = active & (dist >= d_out)
        status[hit], status[out] = "reached_fan", "left_field"
        t_stop[hit | out] = t[k]
        active &= ~(hit | out)
        if k == N - 1:
            break
        w_r = np.stack([np.asarray(a, dtype=float) * np.ones(n)
                        for a in fns["airflow_robot"](x[0], x[1], x[2])], axis=1)
        S_read = arr.read(w_r, speed)
        if law == "gradient":
            assert grad_cos is not None  # allocated above for the gradient law
            e = est.update(S_read, x[:2].T)
            u, om = (np.asarray(a, dtype=float) * np.ones(n)
                     for a in fns["gradient"](e.grad_r[:, 0], e.grad_r[:, 1], x[2], k1, k2))
            J_m = np.zeros(n)
            gw = np.stack([np.asarray(a, dtype=float) * np.ones(n)
                           for a in ffn["grad"](x[0], x[1])], axis=1)
            ew = np.stack([np.asarray(a, dtype=float) * np.ones(n) for a in
                           fns["estimate_world"](e.grad_r[:, 0], e.grad_r[:, 1], x[2])], axis=1)
            num = (gw * ew).sum(1)
            den = np.hypot(gw[:, 0], gw[:, 1]) * np.hypot(ew[:, 0], ew[:, 1])
            np.divide(num, den, out=grad_cos[k], where=den > 0)
        else:
            # [1] Sec. VI.B: two sensors remain; J is measured by their total strength
            J_m = total_strength(S_read[:, list(ESC_SENSORS)])  # [1] eq:Sr
            if k == 0 and rd.washout_init == "steady":
                # reading washout_init=steady: eta(0) = J(z(0)), here the first measurement
                x[3] = J_m
            u, om = (np.asarray(a, dtype=float) * np.ones(n) for a in fns["esc"](
                J_m, x[3], x[2], t[k], k1, k2, pv["a"], pv["h"], pv["C_z1"], pv["C_z2"], w0))
        if u_max is not None:
            u = np.clip(u, -u_max, u_max)
        if omega_max is not None:
            om = np.clip(om, -omega_max, omega_max)
        u = np.where(active, u, 0.0)
        om = np.where(active, om, 0.0)
        xn = rk4_step(_held(fns["plant"], u, om, J_m, pv.get("h", 0.0)), t[k], x, dt)
        x = np.where(active, xn, x)
        speed = np.abs(u)
        speed_max = np.maximum(speed_max, speed)
        if not np.isfinite(x).all():
            bad = int(np.argmax(~np.isfinite(x).all(axis=0)))
            raise ParameterError(f"lab run {bad} became non-finite at t = {t[k]:g} s")
    diag: dict[str, object] = {"speed_max": speed_max, "u_max": u_max, "omega_max": omega_max}
    if grad_cos is not None:
        diag["grad_cos"] = grad_cos
    params_out = {k: float(v) for k, v in pv.items()}
    return LabBatch(t, Z1, Z2, TH, tuple(status), t_stop, law, params_out, w0, cfg,
                    rd.to_dict(), diag)


@dataclass(frozen=True)
class LabResult:
    """A Monte Carlo study of the lab.

    Attributes
    ----------
    law : str
        Control law.
    seed : int
        The seed.
    runs : dict
        Per key (``"omega0=0.2"``, ... for ESC; ``"gradient"``): lists ``Ts``,
        ``Ts_settle``, ``final_distance``, ``d0``, ``status``, ``min_distance``,
        ``speed_max`` (largest |u| [m/s]).
    region : Region
        Where initial positions were drawn.
    T : float
        Horizon [s].
    sensors : SensorConfig
        Sensor chain.
    params : dict
        Law parameters.
    reading : dict
        Reading.
    batches : dict
        The :class:`LabBatch` per key (not serialized).
    limits : dict
        Actuator limits ``u_max``, ``omega_max`` (None: none).
    """

    law: str
    seed: int
    runs: dict
    region: Region
    T: float
    sensors: SensorConfig
    params: dict
    reading: dict
    batches: dict = field(default_factory=dict, repr=False)
    limits: dict = field(default_factory=dict)

    def to_dict(self, fit: FanFit = FAN_FIT) -> dict[str, object]:
        """JSON-ready: ``field_critical_radii``, ``runs``, ``seed`` and the setting."""
        an = analyze_fan(fit)
        return {
            "law": self.law,
            "seed": self.seed,
            "field_critical_radii": [{"d": c.d, "kind": c.kind, "R": c.R, "v": c.v}
                                     for c in an.active_critical],
            "runs": self.runs,
            "region": {"d_lo": self.region.d_lo, "d_hi": self.region.d_hi,
                       "description": self.region.describe()},
            "T": self.T,
            "sample_period": self.sensors.sample_period,
            "settling_fraction": TS_FRACTION,
            "params": self.params,
            "reading": self.reading,
            "sensors": self.sensors.to_dict(),
            "esc_sensors": [i + 1 for i in ESC_SENSORS] if self.law == "esc" else None,
            "limits": dict(self.limits),
        }


def _summaries(batch: LabBatch, idx: np.ndarray, source: Sequence[float]) -> dict[str, Any]:
    out: dict[str, Any] = {"Ts": [], "Ts_settle": [], "final_distance": [], "d0": [],
                            "min_distance": [], "status": [], "speed_max": []}
    dist = batch.distance(source)
    for j in idx:
        z1, z2 = batch.z1[:, j], batch.z2[:, j]
        out["Ts"].append(settling_time(batch.t, z1, z2, source, definition="first_entry"))
        out["Ts_settle"].append(settling_time(batch.t, z1, z2, source, definition="settle"))
        out["final_distance"].append(final_distance(z1, z2, source))
        out["d0"].append(float(dist[0, j]))
        out["min_distance"].append(float(dist[:, j].min()))
        out["status"].append(batch.status[j])
        out["speed_max"].append(float(batch.diagnostics["speed_max"][j]))
    return out


def monte_carlo(
    law: str = "esc",
    *,
    omega0s: Sequence[float] = EXPERIMENT_OMEGA0,
    runs: int = 20,
    seed: int = 0,
    T: float | None = None,
    region: Region = Region(),
    sensors: SensorConfig | None = None,
    params: Mapping[str, float] | None = None,
    reading: Reading | None = None,
    u_max: float | None = None,
    omega_max: float | None = None,
    fit: FanFit = FAN_FIT,
) -> LabResult:
    """Monte Carlo over seeds and initial positions: T_s and final distance.

    Parameters
    ----------
    law : {"gradient", "esc"}
        Control law.
    omega0s : sequence of float
        ESC dither frequencies [rad/s] (default the experiment's 0.2, 0.4,
        0.6, 1.5); ignored for the gradient law.
    runs : int
        Runs per omega0 (or for the gradient law).
    seed : int
        Seed; the same seed gives the same result, exactly.
    T : float, optional
        Horizon [s] (default the parameter set's: 100 s gradient, 300 s ESC).
    region : Region
        Initial positions.
    sensors : SensorConfig, optional
        Sensor chain (default :class:`SensorConfig`).
    params : mapping, optional
        Law parameter overrides.
    reading : Reading, optional
        Reading.
    u_max, omega_max : float, optional
        Actuator limits (default none).
    fit : FanFit
        The fan field.

    Returns
    -------
    LabResult
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ParameterError(f"runs must be a positive integer, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    cfg = sensors or SensorConfig()
    ps = get_parameter_set("grad_experiment" if law == "gradient" else "esc_experiment")
    T = ps.T if T is None else T
    # sized before any work: one RK4 step per sample-clock tick, per run and omega0
    n_keys = 1 if law == "gradient" else len(omega0s)
    check_work(f"{int(runs)} runs x {n_keys} omega0 over {T:g} s",
               steps=float(runs) * n_keys * T / cfg.sample_period,
               values=float(runs) * n_keys * T / cfg.sample_period * 8)
    poses = initial_poses(int(runs), np.random.default_rng([int(seed), 0]), region, fit)
    if law == "esc" and not omega0s:
        raise ParameterError("at least one omega0 is needed")
    keys = ["gradient"] if law == "gradient" else [f"omega0={w:g}" for w in omega0s]
    m = len(keys)
    # one batch: the same initial poses for every omega0 (paired), one noise stream
    w0 = None if law == "gradient" else np.repeat(np.asarray(omega0s, dtype=float), int(runs))
    b = simulate_lab(law, np.tile(poses, (m, 1)), T=T, sensors=cfg, omega0=w0, params=params,
                     reading=reading, rng=np.random.default_rng([int(seed), 1]), u_max=u_max,
                     omega_max=omega_max, fit=fit)
    out_runs, batches = {}, {}
    for i, key in enumerate(keys):
        idx = np.arange(i * int(runs), (i + 1) * int(runs))
        out_runs[key] = _summaries(b, idx, fit.center)
        if law == "esc":
            out_runs[key]["omega0"] = float(omega0s[i])
        batches[key] = b.subset(idx)
    pv = {k: v for k, v in b.params.items() if not (law == "esc" and k == "omega0")}
    return LabResult(law, int(seed), out_runs, region, float(T), cfg, pv, dict(b.reading),
                     batches, {"u_max": u_max, "omega_max": omega_max})


def _intervals(mask: np.ndarray, x: np.ndarray) -> list[list[float]]:
    """Maximal runs of True in `mask` over the grid `x`, as [x_start, x_end] pairs."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if not m and start is not None:
            out.append([float(x[start]), float(x[i - 1])])
            start = None
    if start is not None:
        out.append([float(x[start]), float(x[-1])])
    return out


def _sign_changes(f: np.ndarray, x: np.ndarray) -> list[float]:
    """Zeros of f on the grid x, by linear interpolation across sign changes."""
    s = np.sign(f)
    k = np.nonzero(s[:-1] * s[1:] < 0)[0]
    return [float(x[i] - f[i] * (x[i + 1] - x[i]) / (f[i + 1] - f[i])) for i in k]


@dataclass(frozen=True)
class SensorFindings:
    """What :func:`sensor_findings` finds about the sensor chain against the fan field.

    Attributes
    ----------
    calibration : dict
        ``rho_max``, ``sensitivity_at_ms`` [m/s], ``calibration_span_ms`` [m/s],
        ``sensitivity_1ms_kohm`` (sensitivity at 1 m/s [kOhm/(m/s)]),
        ``sensitivity_linear_kohm`` (of the linear fit), ``max_branch_gap_ms`` and
        ``play_max_gap_ms`` (largest gap between the branches [m/s]).
    extremum : dict
        ``critical_v`` and ``critical_S`` (critical radii of v and of the steady reading
        S(v(d)) [m]), ``same_count``, ``max_shift_m`` (their largest shift) and
        ``grid_step_m``.
    concavity : dict
        ``J_concave`` and ``S_concave`` (radial intervals [m] where J = v and J = S(v) are
        concave, i.e. both Hessian eigenvalues ``f''`` and ``f'/d`` negative), ``differ_m``,
        ``J_concave_everywhere``, ``S_concave_everywhere`` and ``range_m``.
    heading : dict
        Per place (``ridge``, ``at_2_5m``): ``d`` [m], ``v`` [m/s], ``S_r_min``, ``S_r_max``,
        ``spread`` (of S_r over the relative wind angle) and ``max_direction_error_deg``
        (of the normalized direction).
    hysteresis_pass : dict
        Per radial pass through the ridge (``outward``, ``inward``): ``peak_at_m`` (where
        S_r peaks), ``ridge_m`` and ``path_step_m`` (empty when the field has no ridge).
    dirty_derivative : dict
        ``speed_ms``, ``delta_j_per_lsb`` (Delta J resolution of one ADC code at that
        speed), ``k2``, ``grad_at_d``, ``grad_at_2_5m``, ``grad_at_ridge_plus_0_5m``
        (|grad J|), ``heading_gain_bound`` and ``heading_unstable_below_m`` (the sampled
        heading loop's stability radius [m], None if stable everywhere).
    """

    calibration: dict[str, object]
    extremum: dict[str, object]
    concavity: dict[str, object]
    heading: dict[str, dict[str, float]]
    hysteresis_pass: dict[str, dict[str, float]]
    dirty_derivative: dict[str, object]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dictionary, one key per attribute."""
        return {"calibration": self.calibration, "extremum": self.extremum,
                "concavity": self.concavity, "heading": self.heading,
                "hysteresis_pass": self.hysteresis_pass,
                "dirty_derivative": self.dirty_derivative}


def sensor_findings(sensors: SensorConfig | None = None, *, fit: FanFit = FAN_FIT,
                    n_grid: int = 20001) -> SensorFindings:
    """Test the paper's claims about the sensor chain against the fan field, numerically.

    [1] Sec. IV and VI.A: the monotone sensor response and its linear fit "do
    not alter the extremum point" nor "the concave property" of the potential;
    [1] eq:Sr takes S_r from the two projections as if the response were
    linear; the dirty derivative needs motion and resolution.

    Parameters
    ----------
    sensors : SensorConfig, optional
        The chain (default :class:`SensorConfig`).
    fit : FanFit
        The fan field.
    n_grid : int
        Points of the radial grid on ``[d_min, d_zero]``.

    Returns
    -------
    SensorFindings
        ``calibration`` (rho_max, sensitivity at 1 m/s [kOhm/(m/s)], of the linear
        fit, largest branch gap [m/s]); ``extremum`` (critical radii of v and of
        the steady reading S(v(d)), their largest shift [m]); ``concavity``
        (radial intervals where J = v and J = S(v) are concave, i.e. both
        Hessian eigenvalues ``f''`` and ``f'/d`` negative); ``heading``
        (spread of S_r over the relative wind angle and the largest direction
        error of the normalized direction, at the ridge and at 2.5 m);
        ``hysteresis_pass`` (where S_r peaks on radial passes through the
        ridge); ``dirty_derivative`` (Delta J resolution of one ADC code at
        0.5 m/s against |grad J|; the sampled heading loop's stability radius).
    """
    cfg = sensors or SensorConfig()
    an = analyze_fan(fit)
    ffn = fan_functions(fit)
    d_hi = an.d_zero if an.d_zero is not None else 20.0
    d = np.linspace(fit.d_min, d_hi, int(n_grid))
    v = np.asarray(ffn["v"](d), dtype=float)
    v_d = np.asarray(ffn["v_d"](d), dtype=float)
    v_dd = np.asarray(ffn["v_dd"](d), dtype=float)
    # --- calibration of the model sensor
    loop = cfg.calibration_loop()
    q = loop["q"]
    sens = np.gradient(loop["rho_avg"], q)
    gap = np.abs(loop["rho_up"] - loop["rho_down"]).max() * cfg.calibration.gain
    calib: dict[str, object] = {
        "rho_max": cfg.rho_max, "sensitivity_at_ms": 1.0,
        "calibration_span_ms": cfg.calibration_span,
        "sensitivity_1ms_kohm": float(np.interp(1.0, q, sens)) * cfg.calibration.R0 / 1e3,
        "sensitivity_linear_kohm": cfg.calibration.R0 / cfg.calibration.gain / 1e3,
        "max_branch_gap_ms": float(gap), "play_max_gap_ms": cfg.play.max_gap}
    # --- extremum: steady reading along an exposed axis, S(d) = static(v(d))
    S_d = cfg.static_reading(v)
    dS = np.gradient(S_d, d)
    ddS = np.gradient(dS, d)
    crit_v = [c.d for c in an.active_critical]
    crit_S = _sign_changes(dS, d)
    shift = (max(abs(a - b) for a, b in zip(crit_v, crit_S, strict=True))
             if len(crit_v) == len(crit_S) else math.inf)
    extremum = {"critical_v": crit_v, "critical_S": crit_S,
                "same_count": len(crit_v) == len(crit_S), "max_shift_m": shift,
                "grid_step_m": float(d[1] - d[0])}
    # --- concavity of the radial functions on the plane (eigenvalues f'' and f'/d)
    trim = slice(2, -2)
    conc_v = (v_dd < 0) & (v_d < 0)
    conc_S = (ddS < 0) & (dS < 0)
    concavity = {"J_concave": _intervals(conc_v[trim], d[trim]),
                 "S_concave": _intervals(conc_S[trim], d[trim]),
                 "differ_m": float(np.sum(conc_v[trim] != conc_S[trim]) * (d[1] - d[0])),
                 "J_concave_everywhere": bool(conc_v[trim].all()),
                 "S_concave_everywhere": bool(conc_S[trim].all()),
                 "range_m": [float(d[trim][0]), float(d[trim][-1])]}
    # --- heading: eq:Sr and the direction with a nonlinear response
    heading = {}
    ang = np.linspace(0.0, math.pi / 2, 181)
    ridge = an.ridge()
    for name, dist in (("ridge", ridge.d if ridge else fit.d_min), ("at_2_5m", 2.5)):
        vv = float(ffn["v"](dist))
        s1, s2 = cfg.static_reading(vv * np.cos(ang)), cfg.static_reading(vv * np.sin(ang))
        sr = total_strength(np.stack([s1, s2], axis=-1))  # [1] eq:Sr
        err = np.degrees(np.abs(np.arctan2(s2, s1) - ang)).max()
        heading[name] = {"d": float(dist), "v": vv, "S_r_min": float(sr.min()),
                         "S_r_max": float(sr.max()), "spread": float(sr.max() / sr.min() - 1),
                         "max_direction_error_deg": float(err)}
    # --- hysteresis: radial passes through the ridge at 0.5 m/s, heading along the path
    passes = {}
    if ridge is not None:
        fns = controllers(fit, None)
        cfg_h = cfg.updated(noise=False, quantization=False)
        for name, (a0, b0) in (("outward", (ridge.d - 0.2, ridge.d + 0.2)),
                               ("inward", (ridge.d + 0.2, ridge.d - 0.2))):
            path = np.linspace(a0, b0, 801)
            th = 0.0 if b0 > a0 else math.pi
            arr = SensorArray(1, cfg_h)
            srs: list[float] = []
            for p_ in path:
                w_r = np.array([[float(c) for c in fns["airflow_robot"](p_, 0.0, th)]])
                srs.append(float(total_strength(argmax_pairing(arr.read(w_r))[0])[0]))
            passes[name] = {"peak_at_m": float(path[int(np.argmax(np.asarray(srs)))]),
                            "ridge_m": ridge.d, "path_step_m": float(abs(path[1] - path[0]))}
    # --- dirty derivative: resolution and the sampled heading loop
    speed = 0.5
    dj_lsb = cfg.lsb_reading / (speed * cfg.sample_period)
    k2 = get_parameter_set("grad_experiment")["k2"]
    bound = 2.0 / (k2 * cfg.sample_period)
    unstable = d[np.abs(v_d) > bound]
    dirty: dict[str, object] = {
        "speed_ms": speed, "delta_j_per_lsb": float(dj_lsb), "k2": k2, "grad_at_d": 2.5,
        "grad_at_2_5m": float(abs(ffn["v_d"](2.5))), "grad_at_ridge_plus_0_5m":
        float(abs(ffn["v_d"](ridge.d + 0.5))) if ridge else None,
        "heading_gain_bound": bound,
        "heading_unstable_below_m": float(unstable.max()) if unstable.size else None}
    return SensorFindings(calibration=calib, extremum=extremum, concavity=concavity,
                          heading=heading, hysteresis_pass=passes, dirty_derivative=dirty)


def figure_boxplots(result: LabResult):
    """Boxplots of T_s and of the final distance per omega0 (or law), like Fig. box_exp.

    Runs whose T_s is undefined (never within 20% of the initial distance) are
    left out of the T_s box and counted in its label.

    Parameters
    ----------
    result : LabResult
        A Monte Carlo study.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    keys = list(result.runs)
    esc = result.law == "esc"
    # sized for the report's print width (about 5.2 in): two panels side by side
    fig = Figure(figsize=(5.2, 3.0))
    ax1, ax2 = fig.subplots(1, 2)
    ts, labels = [], []
    for k in keys:
        x = np.asarray(result.runs[k]["Ts"], dtype=float)
        ts.append(x[np.isfinite(x)])
        labels.append(f"{k.replace('omega0=', '')}\n{int(np.isfinite(x).sum())}/{x.size}")
    ax1.boxplot([x if x.size else [np.nan] for x in ts], tick_labels=labels)
    ax1.set_ylabel("T_s [s]", fontsize=8)
    ax1.set_xlabel("\u03c9\u2080 [rad/s]\nruns within 20%" if esc else "law\nruns within 20%",
                   fontsize=8)
    ax2.boxplot([np.asarray(result.runs[k]["final_distance"], dtype=float) for k in keys],
                tick_labels=[k.replace("omega0=", "") for k in keys])
    ax2.axhline(FAN_FIT.d_min, color="0.5", lw=0.8, ls="--")
    ax2.set_ylabel("final distance [m]", fontsize=8)
    ax2.set_xlabel("\u03c9\u2080 [rad/s]" if esc else "law", fontsize=8)
    for ax in (ax1, ax2):
        ax.tick_params(labelsize=8)
    fig.suptitle(f"{result.law} law on the sensors, fan field, seed {result.seed}", fontsize=9)
    fig.tight_layout()
    return fig


def figure_trajectories(result: LabResult, *, max_runs: int = 8, fit: FanFit = FAN_FIT):
    """Paths of the first runs over the speed map of the fan field, one panel per key.

    Parameters
    ----------
    result : LabResult
        A Monte Carlo study.
    max_runs : int
        Paths drawn per panel.
    fit : FanFit
        The fan field.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    keys = list(result.batches)
    n = len(keys)
    cols = min(2, n)  # the report prints it about 5.2 in wide: two maps a row
    rows = int(math.ceil(n / cols))
    fig = Figure(figsize=(5.2, min(4.9, 2.45 * rows + 0.1) if cols == 2 else 3.0))
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    L = result.region.d_hi + 0.5
    g = np.linspace(-L, L, 241)
    Z1, Z2 = np.meshgrid(g, g)
    dist = np.hypot(Z1 - fit.center[0], Z2 - fit.center[1])
    V = np.full(Z1.shape, np.nan)
    ok = dist >= fit.d_min
    V[ok] = np.asarray(fan_functions(fit)["J"](Z1[ok], Z2[ok]), dtype=float)
    an = analyze_fan(fit)
    flat = axes.ravel()
    for i, (ax, k) in enumerate(zip(flat, keys, strict=False)):
        b = result.batches[k]
        ax.contourf(Z1, Z2, V, levels=20, cmap="viridis", alpha=0.6)
        for c in an.active_critical:
            ax.add_patch(Circle(fit.center, c.d, fill=False, ls="--",
                                color="w" if c.kind == "maximum" else "0.3", lw=0.8))
        for j in range(min(max_runs, b.z1.shape[1])):
            ax.plot(b.z1[:, j], b.z2[:, j], lw=0.6)
            ax.plot(b.z1[0, j], b.z2[0, j], "k.", ms=3)
        ax.set_aspect("equal")
        ax.set_xlim(-L, L)
        ax.set_ylim(-L, L)
        om = k.replace("omega0=", "")
        ax.set_title(f"\u03c9\u2080 = {om} rad/s" if om != k else k, fontsize=8)
        ax.tick_params(labelsize=8)
        if i // cols == rows - 1 or i + cols >= n:
            ax.set_xlabel("z1 [m]", fontsize=8)
            ax.tick_params(labelbottom=True)
        if i % cols == 0:
            ax.set_ylabel("z2 [m]", fontsize=8)
    for ax in flat[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig
