"""The four-sensor airflow chain and the gradient estimate of Sec. IV.B (numeric).

From the airflow at the robot to the gradient estimate, per sample of the
controller's clock ([1] Sec. IV, VI.A):

1. **Normal flow.** Sensor i sits on side ``e_i`` of the body (robot frame:
   1 front ``+z1r``, 2 left ``+z2r``, 3 back ``-z1r``, 4 right ``-z2r``) and its
   cantilever bends under the flow component along ``e_i``,
   ``q_i = <w_r, e_i>`` (bidirectional: tension for one sign, compression for
   the other). A sensor on the lee side (``q_i > 0``: the flow leaves the body
   through its side) sits in the body's wake and sees ``shielding * q_i``
   (assumption of this toolkit: the paper's argmax pairing only selects a
   sensor when the two sensors of an axis read differently).
2. **Noise.** Seeded additive Gaussian noise on the flow at each cantilever:
   turbulence, standard deviation ``turbulence * |w|``, and body vibration,
   standard deviation ``vibration * |u|`` (``u`` the robot's speed at the
   previous sample) ([1] Sec. VI.B attributes the noise to both).
3. **Hysteretic piezoresistive response.** A Prandtl-Ishlinskii operator (a
   weighted sum of play operators, rate-independent) followed by a monotone
   saturation, ``dR/R0 = rho_max tanh(PI[q] / q_s)``. The defaults (play
   thresholds 0, 0.25, 0.5, 0.75, 1.0 m/s, equal weights; ``q_s = 2 m/s``)
   give a loop that is monotone, strongly hysteretic (branches up to 1 m/s
   apart, 20% of the 0-5 m/s calibration span) and most sensitive at low
   speed, as the calibration figure describes. ``rho_max`` is not chosen: it
   is computed so that the least-squares line through the average of the
   0-5-0 m/s calibration loop is the paper's ``S = 23.80 dR/R0``.
4. **Wheatstone bridge and ADC.** A quarter bridge with excitation ``V_ex``,
   ``V_b = V_ex dR / (2 (2 R0 + dR))``, amplified to a 10-bit ADC whose zero is
   the mid code ([1] Sec. VI.B, "calibrated to the mid-voltage of the ADC"),
   the amplifier gain putting +-``full_scale`` m/s at 90% of half range; the
   resistance change is recovered by solving the bridge relation.
5. **Linear calibration**, [1] Sec. VI.A: ``S = 23.80 dR/R0`` with
   ``R0 = 47600 ohm``.
6. **Gradient estimate**, [1] Sec. IV.B: the argmax pairing eq:sensor1 and
   eq:sensor2 (a win by sensor 3 or 4 negates the component), the total
   strength eq:Sr, the normalized direction, and the dirty derivative
   ``Delta J(t_k) = (S_r(t_k) - S_r(t_{k-1})) / |z(t_k) - z(t_{k-1})|``.

What the estimate assumes (each tested in ``tests/test_sensors.py`` and
``tests/test_lab.py`` against the true gradient of the field):

- **Odometry.** Delta J needs the displacement between samples, which only
  odometry gives; here it is exact (a best case).
- **Heading.** The direction is measured in the robot frame and must be
  rotated by theta (odometry) to the world frame; :mod:`sourceseek.studies.lab` does.
- **The sign relation.** With the sign convention above, the pairing returns
  the airflow velocity ``w_r`` (pointing away from the fan). The paper writes
  that the wind direction "is in line with" grad J. Which sign is meant is not
  stated: ``sign_relation="against"`` (default) takes grad J along the upwind
  direction ``-w`` (true where v decreases with d), ``"along"`` along ``w``.
- **Delta J is a magnitude.** The text calls Delta J "the magnitude of the
  gradient", but the formula is a signed directional derivative along the path
  (``<grad J, m>`` for the unit displacement m), not |grad J|:
  ``magnitude="abs"`` (default) takes its absolute value, ``"signed"`` uses it
  as printed.
- **The guard.** The formula divides by the distance travelled, zero when the
  robot has not moved. Here the previous sample of the difference is kept as
  the reference until the robot has moved at least ``min_step`` (odometry
  resolution), and the previous Delta J is held meanwhile; the division is
  never by less than ``min_step``. Before the first valid difference Delta J
  is ``delta_j_init`` (the paper gives no start-up value; 0 means a robot
  released at rest never moves under the gradient law).

This module never imports SymPy.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from sourceseek.core.errors import ParameterError
from sourceseek.core.params import (
    SENSOR_CALIBRATION,
    SensorCalibration,
    check_finite,
    check_positive,
)

__all__ = [
    "SENSOR_AXES",
    "Estimate",
    "GradientEstimator",
    "PrandtlIshlinskii",
    "SensorArray",
    "SensorConfig",
    "argmax_pairing",
    "bridge_inverse",
    "bridge_voltage",
    "normalized_direction",
    "total_strength",
]

#: Sensing axes e_i of sensors 1..4 in the robot frame (front, left, back, right).
SENSOR_AXES = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])

SIGN_RELATIONS = ("against", "along")
MAGNITUDES = ("abs", "signed")


@dataclass(frozen=True)
class PrandtlIshlinskii:
    """A Prandtl-Ishlinskii hysteresis operator: a weighted sum of play operators.

    ``y(t) = sum_j w_j F_{r_j}[x](t)`` with the play operator
    ``F_r[x](t_k) = max(x(t_k) - r, min(x(t_k) + r, F_r[x](t_{k-1})))``.
    With ``w_j >= 0`` the operator is monotone (its output never moves against
    its input) and rate-independent; the ``r = 0`` play is the identity.

    Parameters
    ----------
    thresholds : tuple of float
        Play radii r_j >= 0 [m/s], increasing.
    weights : tuple of float
        Weights w_j >= 0 (normalized to sum 1).
    """

    thresholds: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    weights: tuple[float, ...] = (0.2, 0.2, 0.2, 0.2, 0.2)

    def __post_init__(self) -> None:
        r = [check_finite("play threshold", x) for x in self.thresholds]
        w = [check_finite("play weight", x) for x in self.weights]
        if len(r) != len(w) or not r:
            raise ParameterError("one weight per play threshold expected")
        if any(x < 0 for x in r) or any(b <= a for a, b in zip(r, r[1:], strict=False)):
            raise ParameterError("play thresholds must be >= 0 and increasing")
        if any(x < 0 for x in w) or sum(w) <= 0:
            raise ParameterError("play weights must be >= 0 with a positive sum")
        object.__setattr__(self, "thresholds", tuple(r))
        object.__setattr__(self, "weights", tuple(x / sum(w) for x in w))

    @property
    def max_gap(self) -> float:
        """Largest distance [m/s] between the branches of a saturated loop, ``2 sum w_j r_j``."""
        return 2.0 * float(np.dot(self.weights, self.thresholds))

    def initial_state(self, shape: tuple[int, ...]) -> np.ndarray:
        """Play states at rest (zero input history), shape ``shape + (m,)``."""
        return np.zeros((*shape, len(self.thresholds)))

    def step(self, state: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance the operator by one input sample.

        Parameters
        ----------
        state : numpy.ndarray
            Play outputs, shape ``x.shape + (m,)``.
        x : numpy.ndarray
            Input samples, any shape.

        Returns
        -------
        (state, y) : tuple of numpy.ndarray
            New play outputs, and the output y with the shape of `x`.
        """
        r = np.asarray(self.thresholds)
        xe = np.asarray(x, dtype=float)[..., None]
        new = np.maximum(xe - r, np.minimum(xe + r, state))
        return new, new @ np.asarray(self.weights)

    def apply(self, x: Sequence[float] | np.ndarray) -> np.ndarray:
        """Output for an input sequence from rest, shape (N,)."""
        st = self.initial_state(())
        out = np.empty(len(x))
        for k, xk in enumerate(x):
            st, out[k] = self.step(st, np.asarray(xk))
        return out


def bridge_voltage(rho: np.ndarray, V_ex: float) -> np.ndarray:
    """Output [V] of a quarter Wheatstone bridge with relative change ``rho = dR/R0``.

    ``V_b = V_ex ((1 + rho) / (2 + rho) - 1/2) = V_ex rho / (2 (2 + rho))``.
    """
    rho = np.asarray(rho, dtype=float)
    return V_ex * rho / (2.0 * (2.0 + rho))


def bridge_inverse(V_b: np.ndarray, V_ex: float) -> np.ndarray:
    """``dR/R0`` from the bridge output [V]: ``rho = 4 x / (1 - 2 x)``, ``x = V_b / V_ex``."""
    x = np.asarray(V_b, dtype=float) / V_ex
    return 4.0 * x / (1.0 - 2.0 * x)


@dataclass(frozen=True)
class SensorConfig:
    """Every choice of the sensor chain and of the gradient estimate.

    Parameters
    ----------
    hysteresis : bool
        Apply the Prandtl-Ishlinskii operator.
    nonlinear : bool
        Apply the saturating response ``rho_max tanh(./q_s)``; if False the
        response is the exact inverse of the linear calibration (S = q).
    quantization : bool
        Round to the ADC's codes.
    noise : bool
        Add turbulence and vibration noise.
    play : PrandtlIshlinskii
        The hysteresis operator.
    q_s : float
        Saturation speed of the response [m/s].
    calibration : SensorCalibration
        ``S = gain dR/R0`` (default the paper's: 23.80, R0 = 47600 ohm).
    calibration_span : float
        Top of the calibration cycle 0 -> span -> 0 [m/s] (the paper's wind
        tunnel range, 5 m/s).
    bits : int
        ADC resolution (the Arduino's: 10).
    V_ex, V_ref : float
        Bridge excitation and ADC reference [V].
    full_scale : float
        Normal flow [m/s] mapped to 90% of the ADC's half range.
    shielding : float
        Fraction of the normal flow a sensor on the lee side sees, in (0, 1].
    turbulence : float
        Turbulence noise standard deviation per unit local wind speed.
    vibration : float
        Vibration noise standard deviation [m/s] per unit robot speed [m/s].
    working : tuple of bool
        Which of sensors 1..4 work (a failed sensor reads 0).
    sample_period : float
        The controller's sample clock [s].
    sign_relation : {"against", "along"}
        grad J taken along the upwind direction ``-w`` or along ``w``.
    magnitude : {"abs", "signed"}
        Delta J as |dirty derivative| or as printed.
    min_step : float
        Displacement [m] below which the dirty derivative is not updated.
    delta_j_init : float
        Delta J before the first valid difference [(m/s)/m].
    """

    hysteresis: bool = True
    nonlinear: bool = True
    quantization: bool = True
    noise: bool = True
    play: PrandtlIshlinskii = field(default_factory=PrandtlIshlinskii)
    q_s: float = 2.0
    calibration: SensorCalibration = SENSOR_CALIBRATION
    calibration_span: float = 5.0
    bits: int = 10
    V_ex: float = 5.0
    V_ref: float = 5.0
    full_scale: float = 5.0
    shielding: float = 0.7
    turbulence: float = 0.1
    vibration: float = 0.05
    working: tuple[bool, bool, bool, bool] = (True, True, True, True)
    sample_period: float = 0.02
    sign_relation: str = "against"
    magnitude: str = "abs"
    min_step: float = 1e-3
    delta_j_init: float = 1.0

    def __post_init__(self) -> None:
        for name in ("q_s", "calibration_span", "V_ex", "V_ref", "full_scale", "sample_period",
                     "min_step"):
            check_positive(name, getattr(self, name))
        for name in ("turbulence", "vibration", "delta_j_init"):
            x = check_finite(name, getattr(self, name))
            if name != "delta_j_init" and x < 0:
                raise ParameterError(f"{name} must be >= 0, got {x:g}")
        s = check_positive("shielding", self.shielding)
        if s > 1:
            raise ParameterError(f"shielding must lie in (0, 1], got {s:g}")
        bits_ok = isinstance(self.bits, int) and not isinstance(self.bits, bool)
        if not bits_ok or not 2 <= self.bits <= 24:
            raise ParameterError(f"bits must be an integer in [2, 24], got {self.bits!r}")
        if len(self.working) != 4:
            raise ParameterError("working: one flag per sensor (4) expected")
        object.__setattr__(self, "working", tuple(bool(x) for x in self.working))
        if self.sign_relation not in SIGN_RELATIONS:
            raise ParameterError(f"sign_relation must be one of {', '.join(SIGN_RELATIONS)}")
        if self.magnitude not in MAGNITUDES:
            raise ParameterError(f"magnitude must be one of {', '.join(MAGNITUDES)}")

    @classmethod
    def ideal(cls, **changes) -> SensorConfig:
        """The chain with noise, hysteresis, nonlinearity and quantization switched off."""
        base: dict[str, Any] = dict(hysteresis=False, nonlinear=False, quantization=False,
                                    noise=False)
        base.update(changes)
        return cls(**base)

    def updated(self, **changes) -> SensorConfig:
        """A validated copy with `changes`."""
        return replace(self, **changes)

    @cached_property
    def rho_max(self) -> float:
        """Saturation value of dR/R0, computed to reproduce the paper's linear calibration.

        The calibration cycle 0 -> `calibration_span` -> 0 m/s is run through the
        hysteresis operator and ``tanh(./q_s)``; the two branches are averaged
        (the paper's "calibration curve ... based on the average of the
        resulting hysteresis loop") and the least-squares line through the
        origin, q = G rho, must have G = ``calibration.gain``.
        """
        q, rho_up, rho_down = self._calibration_cycle(1.0)
        avg = 0.5 * (rho_up + rho_down)
        return float(np.dot(q, avg) / np.dot(avg, avg)) / self.calibration.gain

    def _calibration_cycle(self, rho_max: float, n: int = 501):
        q = np.linspace(0.0, self.calibration_span, n)
        cycle = np.concatenate([q, q[::-1][1:]])
        y = self.play.apply(cycle)
        rho = rho_max * np.tanh(y / self.q_s)
        return q, rho[:n], rho[n - 1:][::-1]

    def calibration_loop(self, n: int = 501) -> dict[str, np.ndarray]:
        """The model's calibration experiment (cf. [1] Fig. 'sensor calibration').

        Returns
        -------
        dict
            ``q`` (n,) wind speeds [m/s]; ``rho_up``, ``rho_down`` (n,) dR/R0 on
            the increasing and decreasing branches; ``rho_avg`` their average;
            ``rho_linear`` the paper's line q / gain.
        """
        q, up, down = self._calibration_cycle(self.rho_max, n)
        return {"q": q, "rho_up": up, "rho_down": down, "rho_avg": 0.5 * (up + down),
                "rho_linear": q / self.calibration.gain}

    def response(self, y: np.ndarray) -> np.ndarray:
        """Static part of the response: dR/R0 for a (played) normal flow y [m/s]."""
        y = np.asarray(y, dtype=float)
        if self.nonlinear:
            return self.rho_max * np.tanh(y / self.q_s)
        return y / self.calibration.gain

    def static_reading(self, q: np.ndarray) -> np.ndarray:
        """Calibrated reading S [m/s] for a steady normal flow q, without hysteresis or ADC."""
        return self.calibration.gain * self.response(q)

    @cached_property
    def amplifier_gain(self) -> float:
        """Gain from the bridge to the ADC: +-full_scale m/s within 90% of half range."""
        half = 2 ** (self.bits - 1) * self.V_ref / 2**self.bits
        # the quarter bridge is asymmetric: compression gives the larger |V_b|
        vb = np.abs(bridge_voltage(self.response(np.array([self.full_scale, -self.full_scale])),
                                   self.V_ex)).max()
        return 0.9 * half / float(vb)

    @property
    def lsb_reading(self) -> float:
        """One ADC code in units of S [m/s], at zero flow."""
        lsb_v = self.V_ref / 2**self.bits
        drho = float(bridge_inverse(lsb_v / self.amplifier_gain, self.V_ex))
        return self.calibration.gain * drho

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description (with the derived rho_max and amplifier gain)."""
        d = asdict(self)
        d["play"] = {"thresholds": list(self.play.thresholds), "weights": list(self.play.weights)}
        d["calibration"] = {"gain": self.calibration.gain, "R0": self.calibration.R0}
        d["working"] = list(self.working)
        d["rho_max"] = self.rho_max
        d["amplifier_gain"] = self.amplifier_gain
        d["lsb_reading"] = self.lsb_reading
        return d


class SensorArray:
    """Four airflow sensors on a batch of robots, with their hysteresis state and noise.

    Parameters
    ----------
    n : int
        Number of robots (runs) in the batch.
    config : SensorConfig
        The chain.
    rng : numpy.random.Generator, optional
        Noise source (required when ``config.noise``).
    """

    def __init__(self, n: int, config: SensorConfig, rng: np.random.Generator | None = None):
        if config.noise and rng is None:
            raise ParameterError("a seeded numpy Generator is needed when noise is on")
        self.n = int(n)
        self.config = config
        self.rng = rng
        self.state = config.play.initial_state((self.n, 4))

    def normal_flow(self, w_r: np.ndarray) -> np.ndarray:
        """Flow component along each sensor's axis, with the lee side shielded.

        Parameters
        ----------
        w_r : numpy.ndarray
            Airflow in the robot frame [m/s], shape (n, 2).

        Returns
        -------
        numpy.ndarray
            Shape (n, 4).
        """
        q = np.asarray(w_r, dtype=float) @ SENSOR_AXES.T
        return np.where(q > 0, self.config.shielding, 1.0) * q

    def read(self, w_r: np.ndarray, speed: np.ndarray | float = 0.0) -> np.ndarray:
        """One sample of the four calibrated readings S_1..S_4 [m/s].

        Parameters
        ----------
        w_r : numpy.ndarray
            Airflow in the robot frame [m/s], shape (n, 2).
        speed : numpy.ndarray or float
            Robot speed |u| [m/s], shape (n,) (drives the vibration noise).

        Returns
        -------
        numpy.ndarray
            Shape (n, 4); a failed sensor reads 0.
        """
        cfg = self.config
        q = self.normal_flow(w_r)
        if cfg.noise:
            assert self.rng is not None  # the constructor requires one when noise is on
            wind = np.hypot(w_r[:, 0], w_r[:, 1])[:, None]
            sd = np.sqrt((cfg.turbulence * wind) ** 2
                         + (cfg.vibration * np.abs(np.asarray(speed, dtype=float))[..., None]) ** 2)
            q = q + sd * self.rng.standard_normal(q.shape)
        if cfg.hysteresis:
            self.state, y = cfg.play.step(self.state, q)
        else:
            y = q
        rho = cfg.response(y)
        if cfg.quantization:
            rho = self._adc(rho)
        S = cfg.calibration.gain * rho
        return np.where(np.asarray(cfg.working), S, 0.0)

    def _adc(self, rho: np.ndarray) -> np.ndarray:
        cfg = self.config
        top = 2**cfg.bits - 1
        mid = 2 ** (cfg.bits - 1)
        lsb = cfg.V_ref / 2**cfg.bits
        code = np.clip(np.rint(mid + cfg.amplifier_gain * bridge_voltage(rho, cfg.V_ex) / lsb),
                       0, top)
        return bridge_inverse((code - mid) * lsb / cfg.amplifier_gain, cfg.V_ex)


def argmax_pairing(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two dominant sensors, [1] eq:sensor1 and eq:sensor2.

    ``S_z1r = S_argmax_{i in {1,3}} |S_i|``, ``S_z2r = S_argmax_{i in {2,4}} |S_i|``;
    a win by sensor 3 or 4 counts negatively (its axis is ``-z1r``, ``-z2r``).
    Ties go to sensor 1 or 2.

    Parameters
    ----------
    S : numpy.ndarray
        Readings S_1..S_4, shape (n, 4).

    Returns
    -------
    (S_z, pair) : tuple of numpy.ndarray
        ``S_z`` (n, 2) = [S_z1r, S_z2r]; ``pair`` (n, 2) the 0-based indices
        of the sensors used.
    """
    S = np.asarray(S, dtype=float)
    # [1] eq:sensor1: S_z1r = S_{argmax_{i in {1,3}} |S_i|}
    i1 = np.where(np.abs(S[:, 0]) >= np.abs(S[:, 2]), 0, 2)
    # [1] eq:sensor2: S_z2r = S_{argmax_{i in {2,4}} |S_i|}
    i2 = np.where(np.abs(S[:, 1]) >= np.abs(S[:, 3]), 1, 3)
    rows = np.arange(S.shape[0])
    sign1 = np.where(i1 == 0, 1.0, -1.0)
    sign2 = np.where(i2 == 1, 1.0, -1.0)
    Sz = np.stack([sign1 * S[rows, i1], sign2 * S[rows, i2]], axis=1)
    return Sz, np.stack([i1, i2], axis=1)


def total_strength(S_z: np.ndarray) -> np.ndarray:
    """Total airflow strength, [1] eq:Sr: ``S_r^2 = S_z1r^2 + S_z2r^2``; shape (n,)."""
    S_z = np.asarray(S_z, dtype=float)
    # [1] eq:Sr: S_z1r^2 + S_z2r^2 = S_r^2
    return np.hypot(S_z[..., 0], S_z[..., 1])


def normalized_direction(S_z: np.ndarray) -> np.ndarray:
    """``[S_z1r, S_z2r] / |[S_z1r, S_z2r]|``, and 0 where both vanish; shape (n, 2)."""
    S_z = np.asarray(S_z, dtype=float)
    norm = total_strength(S_z)[..., None]
    out = np.zeros_like(S_z)
    np.divide(S_z, norm, out=out, where=norm > 0)
    return out


@dataclass(frozen=True)
class Estimate:
    """One sample of the gradient estimate of [1] Sec. IV.B, for a batch.

    Attributes
    ----------
    grad_r : numpy.ndarray
        Estimated grad J in the robot frame, shape (n, 2).
    S_z : numpy.ndarray
        [S_z1r, S_z2r], shape (n, 2) (the airflow velocity, robot frame).
    S_r : numpy.ndarray
        Total strength, shape (n,).
    delta_j : numpy.ndarray
        Dirty derivative Delta J(t_k) as printed (signed), shape (n,).
    pair : numpy.ndarray
        Sensors used (0-based), shape (n, 2).
    updated : numpy.ndarray
        Whether Delta J was updated at this sample (the robot moved at least
        ``min_step`` since the reference), shape (n,).
    """

    grad_r: np.ndarray
    S_z: np.ndarray
    S_r: np.ndarray
    delta_j: np.ndarray
    pair: np.ndarray
    updated: np.ndarray


class GradientEstimator:
    """The gradient estimate of [1] Sec. IV.B on a sample clock, for a batch of robots.

    ``grad J ~ [S_z1r, S_z2r] / |[S_z1r, S_z2r]| Delta J``, with the sign and
    magnitude readings and the guard of :class:`SensorConfig`.

    Parameters
    ----------
    n : int
        Batch size.
    config : SensorConfig
        Options (``sign_relation``, ``magnitude``, ``min_step``, ``delta_j_init``).
    """

    def __init__(self, n: int, config: SensorConfig):
        self.config = config
        self.n = int(n)
        self.S_ref = np.zeros(self.n)
        self.z_ref = np.zeros((self.n, 2))
        self.has_ref = np.zeros(self.n, dtype=bool)
        self.delta_j = np.full(self.n, float(config.delta_j_init))

    def dirty_derivative(self, S_r: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Delta J(t_k) with the zero-displacement guard.

        ``Delta J = (S_r(t_k) - S_r(t_ref)) / |z(t_k) - z(t_ref)|`` where t_ref is
        the last sample at which it was updated (the previous sample when the
        robot moves at least ``min_step`` per sample); below ``min_step`` the
        previous Delta J is held. The divisor is never below ``min_step``.

        Parameters
        ----------
        S_r : numpy.ndarray
            Total strength at t_k, shape (n,).
        z : numpy.ndarray
            Odometry position at t_k [m], shape (n, 2).

        Returns
        -------
        (delta_j, updated) : tuple of numpy.ndarray
            Shape (n,) each.
        """
        S_r = np.asarray(S_r, dtype=float)
        z = np.asarray(z, dtype=float)
        disp = np.hypot(z[:, 0] - self.z_ref[:, 0], z[:, 1] - self.z_ref[:, 1])
        moved = self.has_ref & (disp >= self.config.min_step)
        safe = np.where(moved, disp, 1.0)
        # [1] Sec. IV.B: Delta J(t_k) = (S_r(t_k) - S_r(t_{k-1})) / |z(t_k) - z(t_{k-1})|
        dj = np.where(moved, (S_r - self.S_ref) / safe, self.delta_j)
        reset = moved | ~self.has_ref
        self.S_ref = np.where(reset, S_r, self.S_ref)
        self.z_ref = np.where(reset[:, None], z, self.z_ref)
        self.has_ref = np.ones(self.n, dtype=bool)
        self.delta_j = dj
        return dj, moved

    def update(self, S: np.ndarray, z: np.ndarray) -> Estimate:
        """One sample: pairing, S_r, direction, Delta J and the estimate.

        Parameters
        ----------
        S : numpy.ndarray
            Readings S_1..S_4, shape (n, 4).
        z : numpy.ndarray
            Odometry positions [m], shape (n, 2).

        Returns
        -------
        Estimate
        """
        S_z, pair = argmax_pairing(S)
        S_r = total_strength(S_z)
        dj, moved = self.dirty_derivative(S_r, z)
        mag = np.abs(dj) if self.config.magnitude == "abs" else dj
        sign = -1.0 if self.config.sign_relation == "against" else 1.0
        g = sign * normalized_direction(S_z) * mag[:, None]
        return Estimate(g, S_z, S_r, dj, pair, moved)
