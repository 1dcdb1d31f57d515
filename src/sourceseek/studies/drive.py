"""The Nexus mecanum drive and the washout filter, in python-control.

The paper realizes the unicycle eq:unicycle_model on a four-wheel mecanum Nexus
robot ([1] Sec. VI.A, Table I: wheel radius r = 0.05 m, d_W = d_L = 0.3 m) by
commanding the body twist ``(v_x, v_y, omega_z) = (u, 0, omega)``. This module
writes that drive once, symbolically, and generates its python-control views:

- mecanum kinematics: inverse (body twist to the four wheel speeds) and forward
  (its least-squares left inverse), the body-to-world map, the platform
  ``(z1, z2, theta)' = R(theta) F w`` and the unicycle realization;
- a wheel-level model: a first-order motor lag per wheel under the discrete
  wheel-speed PID of the public Nexus base controller (see :class:`NexusDrive`
  for where each number comes from);
- the washout filter s/(s+h) of the ESC law, derived from the model's washout state
  equation (:mod:`sourceseek.symbolic.model`), as ``control.tf`` / ``control.ss``
  (Bode data, step response, Tustin and zero-order-hold discretizations and the
  discrete phase error at the dither frequency);
- linearizations from symbolic Jacobians (never finite differences) as
  ``control.StateSpace``: the platform about an operating point, the wheel
  loops, the realized-versus-commanded body twist, and the projected gradient
  law at the source.

Wheel order throughout: front-left, front-right, rear-left, rear-right. A wheel
speed is positive when the wheel rolls the robot forward.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
.. [2] M. Stokroos, nexus_base_ros (2020), ``src/nexus_base_controller.cpp`` and
   ``firmware/Nexus_Omni4WD_Rosserial/Nexus_Omni4WD_Rosserial.ino``,
   https://github.com/MartinStokroos/nexus_base_ros (the ROS wheel-base
   controller of the Nexus 10011 platform; the paper's acknowledgments thank
   its author for "the software interface for the Arduino-based omniwheel
   control electronics").
.. [3] K. M. Lynch, F. C. Park, *Modern Robotics*, Cambridge University Press,
   2017, Sec. 13.2 (mecanum kinematics, rollers at 45 degrees).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import control as ct
import numpy as np
import sympy as sp

from sourceseek.codegen.generate import numpy_function
from sourceseek.core.errors import ParameterError
from sourceseek.core.params import (
    NEXUS,
    NEXUS_WHEEL_LOOP_PERIOD,
    PARAMETER_SETS,
    SWEEPS,
    NexusRobot,
    check_positive,
)
from sourceseek.core.readings import Reading
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.exprparse import as_expr
from sourceseek.symbolic.fields import Field, get_field

__all__ = [
    "DRIVE_SYMBOLS",
    "WHEELS",
    "GradientLinearization",
    "NexusDrive",
    "body_velocity_loop",
    "controllability_rank",
    "deadband_hold",
    "discrete_phase_error",
    "encoder_speed",
    "forward_kinematics",
    "gradient_law_at_source",
    "gradient_law_at_source_symbolic",
    "inverse_kinematics",
    "linearize",
    "mecanum_linearization",
    "mecanum_platform",
    "motor_lag",
    "planar_motion",
    "platform_with_motors",
    "saturate",
    "unicycle_linearization",
    "unicycle_realization",
    "washout_bode",
    "washout_discrete",
    "washout_response",
    "washout_ss",
    "washout_step",
    "washout_table",
    "washout_tf",
    "wheel_loop",
    "wheel_loop_bandwidth",
    "wheel_loop_response",
    "wheel_pid",
]

#: Wheel order of every wheel vector.
WHEELS = ("front_left", "front_right", "rear_left", "rear_right")

_R = {"real": True}
# --- drive symbols (not in the paper's glossary: the paper gives Table I only) --
r = sp.Symbol("r", **_R)  # wheel radius [m], Table I
d_W = sp.Symbol("d_W", **_R)  # distance between left and right wheels [m], Table I
d_L = sp.Symbol("d_L", **_R)  # distance between front and rear wheels [m], Table I
v_x = sp.Symbol("v_x", **_R)  # body longitudinal velocity [m/s]
v_y = sp.Symbol("v_y", **_R)  # body lateral velocity [m/s]
omega_z = sp.Symbol("omega_z", **_R)  # body yaw rate [rad/s]
w = sp.symbols("w_fl w_fr w_rl w_rr", **_R)  # wheel speeds [rad/s]
phi = sp.symbols("phi_fl phi_fr phi_rl phi_rr", **_R)  # wheel angles [rad]
duty = sp.symbols("d_fl d_fr d_rl d_rr", **_R)  # motor commands [PWM counts]
tau_m = sp.Symbol("tau_m", **_R)  # motor time constant [s]
K_m = sp.Symbol("K_m", **_R)  # no-load wheel speed per PWM count [rad/s]
Kp = sp.Symbol("K_p", **_R)  # PID gains
Ki = sp.Symbol("K_i", **_R)
Kd = sp.Symbol("K_d", **_R)
T_s = sp.Symbol("T_s", **_R)  # wheel-loop sample time [s]
u_lim = sp.Symbol("u_lim", **_R)  # PID output clamp [PWM counts]

#: The drive's symbols by name.
DRIVE_SYMBOLS: dict[str, sp.Symbol] = {
    s.name: s for s in (r, d_W, d_L, v_x, v_y, omega_z, *w, *phi, *duty, tau_m, K_m, Kp, Ki,
                        Kd, T_s, u_lim)
}


#: Where each value of :class:`NexusDrive` comes from.
_SOURCES = {
    "r, d_W, d_L": "paper Table I (same numbers in nexus_base_controller.cpp)",
    "sample_time": "nexus_base_controller.cpp LOOP_RATE 20, TS 1/20",
    "Kp, Ki, Kd": "nexus_base_controller.cpp Kp = 4.0, Ki = 25.0, Kd = 0.75",
    "output_limit": "nexus_base_controller.cpp minOutput/maxOutput = -150/150",
    "deadband": "nexus_base_controller.cpp DEADBAND 10 (publish only if some |cmd| >= 10)",
    "pwm_full_scale": "Nexus_Omni4WD_Rosserial.ino constrain(..., -255, 255)",
    "gear_ratio, encoder_cpr": "nexus_base_controller.cpp GEAR_REDUC 64, ENC_CPR 12",
    "wheel_speed_no_load": "ASSUMPTION: 8100 rpm no-load (Faulhaber 2342 012 CR class) / 64",
    "motor_time_constant": "ASSUMPTION: 0.02 s (rotor plus reflected robot inertia)",
}


@dataclass(frozen=True)
class NexusDrive:
    """The wheel-level drive of the Nexus 10011 robot, every value named.

    Where each value comes from:

    - geometry ``robot``: [1] Table I (``r = 0.05 m``, ``d_W = d_L = 0.3 m``); the
      base controller [2] uses the same numbers (WHEEL_RADIUS,
      DISTANCE_LEFT_TO_RIGHT_WHEEL, DISTANCE_FRONT_TO_REAR_WHEEL).
    - ``sample_time = 0.05 s`` (:data:`sourceseek.core.params.NEXUS_WHEEL_LOOP_PERIOD`):
      [2] nexus_base_controller.cpp ``LOOP_RATE 20``, ``TS (1/20.0)``; the firmware
      publishes encoder counts at ``MSG_PUB_RATE 20`` Hz.
    - ``Kp = 4, Ki = 25, Kd = 0.75``: [2] nexus_base_controller.cpp (``const
      float Kp, Ki, Kd``), one PID per wheel on the wheel speed [rad/s], output
      in PWM counts. The PID class [2] links (``PIDControl``) integrates
      ``Ki*Ts*e`` and clamps the integral to the output limits, takes the
      derivative on the measurement (``-Kd/Ts*(y_k - y_{k-1})``) and clamps the
      output (from the PIDControl source read for this model; assumption: the
      fork [2] clones computes the same).
    - ``output_limit = 150`` PWM counts: [2] ``minOutput = -150``, ``maxOutput =
      150`` of the four PIDs (the firmware itself would accept +-255).
    - ``deadband = 10`` PWM counts: [2] ``DEADBAND 10``: the four commands are
      published only when at least one of them is outside (-10, 10); otherwise
      nothing is sent and the motors keep the previous command.
    - ``pwm_full_scale = 255``: [2] firmware ``constrain(..., -255, 255)``; the
      README: "the usable range is from -255 to 255 and it represents the
      duty-cycle".
    - ``gear_ratio = 64``, ``encoder_cpr = 12``: [2] ``GEAR_REDUC 64.0``,
      ``ENC_CPR 12.0`` (the speed is measured as encoder counts per sample
      period: resolution ``2 pi / (Ts * 12 * 64) = 0.164 rad/s``).

    Assumptions (values no source gives):

    - ``wheel_speed_no_load = 13.25 rad/s``: wheel speed at full duty. The paper
      says "Faulhaber 12V motors"; a Faulhaber 2342 012 CR-class motor runs at
      about 8100 rpm without load at 12 V, which through the 64:1 gear of [2]
      is 126.6 rpm = 13.25 rad/s (0.66 m/s at r = 0.05 m).
    - ``motor_time_constant = 0.02 s``: first-order lag of one wheel with the
      robot's inertia reflected through the gear (a 2342-class rotor alone has
      about 6 ms; the reflected share of a ~4 kg robot doubles it).
    - The motor is linear in the duty (steady speed ``K_m * duty`` with ``K_m =
      wheel_speed_no_load / pwm_full_scale``), the wheels do not slip, the ESC
      command is sampled by the wheel loop at its 20 Hz (held in between), and
      there is no computation or transport delay.
    - Not modeled: encoder quantization, rounding of the PWM command to an
      integer, the firmware's 3 s power time-out, friction and battery sag.

    Parameters
    ----------
    robot : NexusRobot
        Geometry (Table I).
    sample_time : float
        Wheel-loop sample time [s].
    Kp, Ki, Kd : float
        PID gains [PWM counts per rad/s; per rad; per rad/s^2].
    output_limit : float
        PID output (and integrator) clamp [PWM counts].
    deadband : float
        Deadband of the published command [PWM counts].
    pwm_full_scale : float
        Full-scale PWM command [counts].
    wheel_speed_no_load : float
        Wheel speed at full duty [rad/s] (assumption).
    motor_time_constant : float
        Motor lag [s] (assumption).
    gear_ratio, encoder_cpr : float
        Gear reduction and encoder counts per motor revolution.
    """

    robot: NexusRobot = NEXUS
    sample_time: float = NEXUS_WHEEL_LOOP_PERIOD
    Kp: float = 4.0
    Ki: float = 25.0
    Kd: float = 0.75
    output_limit: float = 150.0
    deadband: float = 10.0
    pwm_full_scale: float = 255.0
    wheel_speed_no_load: float = 8100.0 * 2.0 * math.pi / 60.0 / 64.0
    motor_time_constant: float = 0.02
    gear_ratio: float = 64.0
    encoder_cpr: float = 12.0
    sources: Mapping[str, str] = field(default_factory=lambda: dict(_SOURCES), compare=False)

    def __post_init__(self) -> None:
        for name in ("sample_time", "output_limit", "pwm_full_scale", "wheel_speed_no_load",
                     "motor_time_constant", "gear_ratio", "encoder_cpr"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("Kp", "Ki", "Kd", "deadband"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0:
                raise ParameterError(f"{name} must be a finite number >= 0, got {value!r}")
            object.__setattr__(self, name, value)
        if self.deadband >= self.output_limit:
            raise ParameterError("the deadband must be smaller than the output limit")
        object.__setattr__(self, "sources", MappingProxyType(dict(self.sources)))

    @property
    def K_m(self) -> float:
        """No-load wheel speed per PWM count [rad/s per count]."""
        return self.wheel_speed_no_load / self.pwm_full_scale

    @property
    def wheel_speed_limit(self) -> float:
        """Largest steady wheel speed the clamped PID can ask for [rad/s]."""
        return self.K_m * self.output_limit

    @property
    def yaw_rate_limit(self) -> float:
        """Largest yaw rate the clamped wheels give, turning in place [rad/s].

        ``F [-1, 1, -1, 1] * wheel_speed_limit`` (:func:`forward_kinematics`).
        """
        geo = {r: self.robot.r, d_W: self.robot.d_W, d_L: self.robot.d_L}
        F = np.array(forward_kinematics().subs(geo), dtype=float)
        return float(F[2] @ np.array([-1.0, 1.0, -1.0, 1.0]) * self.wheel_speed_limit)

    @property
    def forward_speed_limit(self) -> float:
        """Largest forward speed the clamped wheels give [m/s]."""
        geo = {r: self.robot.r, d_W: self.robot.d_W, d_L: self.robot.d_L}
        F = np.array(forward_kinematics().subs(geo), dtype=float)
        return float(F[0] @ np.ones(4) * self.wheel_speed_limit)

    @property
    def encoder_resolution(self) -> float:
        """Speed resolution of the encoder count per sample period [rad/s]."""
        return 2.0 * math.pi / (self.sample_time * self.encoder_cpr * self.gear_ratio)

    def replace(self, **changes: Any) -> NexusDrive:
        """Return a validated copy with some values replaced."""
        from dataclasses import replace as _replace

        return _replace(self, **changes)

    def values(self) -> dict[sp.Symbol, float]:
        """Numeric value of every drive symbol this drive fixes."""
        return {r: self.robot.r, d_W: self.robot.d_W, d_L: self.robot.d_L,
                tau_m: self.motor_time_constant, K_m: self.K_m, Kp: self.Kp, Ki: self.Ki,
                Kd: self.Kd, T_s: self.sample_time, u_lim: self.output_limit}

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description, with the source of each value."""
        return {
            "r": self.robot.r, "d_W": self.robot.d_W, "d_L": self.robot.d_L,
            "sample_time": self.sample_time, "Kp": self.Kp, "Ki": self.Ki, "Kd": self.Kd,
            "output_limit": self.output_limit, "deadband": self.deadband,
            "pwm_full_scale": self.pwm_full_scale,
            "wheel_speed_no_load": self.wheel_speed_no_load,
            "motor_time_constant": self.motor_time_constant,
            "K_m": self.K_m, "wheel_speed_limit": self.wheel_speed_limit,
            "yaw_rate_limit": self.yaw_rate_limit, "forward_speed_limit": self.forward_speed_limit,
            "encoder_resolution": self.encoder_resolution,
            "sources": dict(self.sources),
            "changed_from_defaults": [f.name for f in fields(self) if f.compare and
                                      getattr(self, f.name) != getattr(_DEFAULT_DRIVE, f.name)],
        }




_DEFAULT_DRIVE = NexusDrive()


# --------------------------------------------------------------------------
# Kinematics (symbolic)
# --------------------------------------------------------------------------


def inverse_kinematics() -> sp.Matrix:
    """The matrix M with ``w = M [v_x, v_y, omega_z]`` (wheel speeds from the twist).

    For rollers at 45 degrees ([3] eq. 13.10), with ``l_x = d_L/2`` and ``l_y =
    d_W/2``::

        w_fl = (v_x - v_y - (l_x + l_y) omega_z) / r
        w_fr = (v_x + v_y + (l_x + l_y) omega_z) / r
        w_rl = (v_x + v_y - (l_x + l_y) omega_z) / r
        w_rr = (v_x - v_y + (l_x + l_y) omega_z) / r

    [2] writes the same map in its motor frame (right-hand motors mirrored, and
    with the opposite sign of v_y and omega_z); it uses the same
    ``l_x + l_y = (d_W + d_L)/2 = 0.3 m``, and the set of wheel-speed
    magnitudes of any twist is the same.

    Returns
    -------
    sympy.Matrix
        Shape (4, 3), in terms of ``r, d_W, d_L``.
    """
    L = (d_L + d_W) / 2
    # [3] eq. 13.10 with [1] Table I: w = (1/r) [[1,-1,-L],[1,1,L],[1,1,-L],[1,-1,L]] twist
    return sp.Matrix([[1, -1, -L], [1, 1, L], [1, 1, -L], [1, -1, L]]) / r


def forward_kinematics() -> sp.Matrix:
    """The matrix F with ``[v_x, v_y, omega_z] = F w``: the left inverse of M.

    Derived as the least-squares inverse ``F = (M^T M)^{-1} M^T`` of
    :func:`inverse_kinematics` (four wheels, three degrees of freedom: the
    fourth wheel-speed combination is the roller-slip mode that moves nothing).

    Returns
    -------
    sympy.Matrix
        Shape (3, 4).
    """
    return sp.Matrix(_forward_kinematics())


@functools.lru_cache(maxsize=1)
def _forward_kinematics() -> sp.ImmutableMatrix:
    M = inverse_kinematics()
    return sp.ImmutableMatrix(sp.simplify((M.T * M).inv() * M.T))


def planar_motion(vx: sp.Expr, vy: sp.Expr, wz: sp.Expr, theta: sp.Expr = S.theta) -> sp.Matrix:
    """World-frame pose rates of a body twist: ``(z1, z2, theta)'``.

    Parameters
    ----------
    vx, vy : sympy.Expr
        Body velocity [m/s] (longitudinal, lateral).
    wz : sympy.Expr
        Yaw rate [rad/s].
    theta : sympy.Expr
        Heading [rad].

    Returns
    -------
    sympy.Matrix
        Shape (3, 1).
    """
    c, s = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([vx * c - vy * s, vx * s + vy * c, wz])


def mecanum_platform(wheels: Sequence[sp.Expr] = w, theta: sp.Expr = S.theta) -> sp.Matrix:
    """The platform's kinematics: ``(z1, z2, theta)' = R(theta) F w``.

    Parameters
    ----------
    wheels : sequence of sympy.Expr
        The four wheel speeds [rad/s].
    theta : sympy.Expr
        Heading [rad].

    Returns
    -------
    sympy.Matrix
        Shape (3, 1).
    """
    tw = forward_kinematics() * sp.Matrix(list(wheels))
    return planar_motion(tw[0], tw[1], tw[2], theta)


def unicycle_realization(u: sp.Expr = S.u, omega: sp.Expr = S.omega) -> sp.Matrix:
    """Wheel speeds that realize the unicycle, [1] Sec. VI.A.

    ``v_x = u``, ``v_y = 0``, ``omega_z = omega`` ("we set the longitudinal
    velocity u_{z1,r} = u, lateral velocity u_{z2,r} = 0 and angular velocity
    omega_z = omega").

    Parameters
    ----------
    u, omega : sympy.Expr
        Unicycle inputs of eq:unicycle_model.

    Returns
    -------
    sympy.Matrix
        Shape (4, 1).
    """
    # [1] Sec. VI.A: u_{z1,r} = u, u_{z2,r} = 0, omega_z = omega
    return inverse_kinematics() * sp.Matrix([u, 0, omega])


# --------------------------------------------------------------------------
# Wheel-level model (symbolic)
# --------------------------------------------------------------------------


def motor_lag(speed: sp.Expr, command: sp.Expr) -> sp.Expr:
    """First-order motor lag: ``w' = (K_m d - w) / tau_m``.

    Parameters
    ----------
    speed : sympy.Expr
        Wheel speed w [rad/s].
    command : sympy.Expr
        Applied PWM command d [counts].

    Returns
    -------
    sympy.Expr
        ``w'`` [rad/s^2].
    """
    return (K_m * command - speed) / tau_m


def saturate(x: sp.Expr, limit: sp.Expr) -> sp.Expr:
    """``clamp(x, -limit, limit)`` as ``(|x + limit| - |x - limit|) / 2``.

    Written with absolute values so that the code generator translates it and
    its Jacobian inside the limits is 1.
    """
    return (sp.Abs(x + limit) - sp.Abs(x - limit)) / 2


def encoder_speed(angle: sp.Expr, angle_prev: sp.Expr) -> sp.Expr:
    """Measured wheel speed: the angle travelled in the last period over ``T_s``.

    [2]: the firmware publishes encoder counts per sample period; the
    controller multiplies them by ``2 pi / (Ts CPR gear)``.
    """
    return (angle - angle_prev) / T_s


def wheel_pid(setpoint: sp.Expr, measured: sp.Expr, integral: sp.Expr,
              measured_prev: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """One update of the wheel-speed PID of [2].

    ``e = r - y``; ``I+ = clamp(I + Ki Ts e)``; ``out = clamp(Kp e + I+ - (Kd/Ts)
    (y - y_prev))`` (derivative on the measurement), clamps at ``u_lim``.

    Parameters
    ----------
    setpoint, measured : sympy.Expr
        Commanded and measured wheel speed [rad/s].
    integral : sympy.Expr
        Integral term before the update [counts].
    measured_prev : sympy.Expr
        Measured speed of the previous update [rad/s].

    Returns
    -------
    (integral_new, output) : tuple of sympy.Expr
        [counts].
    """
    e = setpoint - measured
    # [2] PIDCompute: iTerm += Ki*Ts*error; iTerm = CONSTRAIN(iTerm, outMin, outMax)
    i_new = saturate(integral + Ki * T_s * e, u_lim)
    # [2] PIDCompute: output = Kp*error + iTerm - (Kd/Ts)*dInput; output = CONSTRAIN(...)
    out = saturate(Kp * e + i_new - Kd / T_s * (measured - measured_prev), u_lim)
    return i_new, out


def deadband_hold(commands: Sequence[sp.Expr], previous: Sequence[sp.Expr],
                  deadband: sp.Expr) -> list[sp.Expr]:
    """The commands the motors apply after the publish deadband of [2].

    The four commands are published only when at least one of them satisfies
    ``|c| >= deadband``; otherwise the motors keep the previous commands.
    Written with ``sign`` so that the code generator translates it (at
    ``|c| = deadband`` exactly it averages the two cases).

    Parameters
    ----------
    commands : sequence of sympy.Expr
        The four PID outputs [counts].
    previous : sequence of sympy.Expr
        The four commands applied so far [counts].
    deadband : sympy.Expr
        The deadband [counts].

    Returns
    -------
    list of sympy.Expr
        The four applied commands.
    """
    quiet = sp.Integer(1)
    for c in commands:
        quiet *= (1 - sp.sign(sp.Abs(c) - deadband)) / 2
    return [(1 - quiet) * c + quiet * p for c, p in zip(commands, previous, strict=True)]


# --------------------------------------------------------------------------
# Washout filter (python-control)
# --------------------------------------------------------------------------


def _h(h: float) -> float:
    return check_positive("h (washout cut-off)", h)


@functools.cache
def _washout_coefficients() -> tuple[tuple[sp.Expr, ...], tuple[sp.Expr, ...]]:
    """Numerator and denominator of the model's washout H(s), highest power of s first.

    From :func:`sourceseek.symbolic.model.washout_transfer_function`, scaled so that the
    denominator is monic.
    """
    num, den = sp.fraction(model.washout_transfer_function())
    num_c, den_c = (sp.Poly(p, S.s).all_coeffs() for p in (num, den))
    lead = den_c[0]
    return tuple(c / lead for c in num_c), tuple(c / lead for c in den_c)


def washout_tf(h: float) -> ct.TransferFunction:
    """The washout high-pass ``s / (s + h)`` ([1] Sec. III.B, Fig. 2).

    The coefficients come from :func:`sourceseek.symbolic.model.washout_transfer_function`
    (the Laplace transform of the washout state equation the ESC closed loop integrates).

    Parameters
    ----------
    h : float
        Cut-off frequency [rad/s], > 0.

    Returns
    -------
    control.TransferFunction
        Input ``J``, output ``Delta``.
    """
    sub = {S.h: _h(h)}
    num, den = ([float(c.subs(sub)) for c in cs] for cs in _washout_coefficients())
    return ct.tf(num, den, inputs="J", outputs="Delta", name="washout")


def washout_ss(h: float) -> ct.StateSpace:
    """The washout filter in the realization the ESC loop uses.

    The matrices come from :func:`sourceseek.symbolic.model.washout_state_space`
    (differentiated from :func:`sourceseek.symbolic.model.washout`, the expressions the
    ESC closed loop integrates): state ``eta`` (the low-pass of J), ``A = -h,
    B = h, C = -1, D = 1``.

    Parameters
    ----------
    h : float
        Cut-off frequency [rad/s], > 0.

    Returns
    -------
    control.StateSpace
        Input ``J``, output ``Delta``, state ``eta``.
    """
    sub = {S.h: _h(h)}
    mats = [np.array(m.subs(sub), dtype=float) for m in model.washout_state_space()]
    return ct.ss(*mats, inputs="J", outputs="Delta", states="eta", name="washout")


def washout_response(h: float, omega: float | Sequence[float] | np.ndarray,
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Gain and phase of the washout filter at `omega`.

    Parameters
    ----------
    h : float
        Cut-off [rad/s].
    omega : float or sequence of float
        Frequencies [rad/s], shape (K,).

    Returns
    -------
    (gain, phase_deg) : tuple of numpy.ndarray
        Each of shape (K,); gain dimensionless, phase in degrees.
    """
    om = np.atleast_1d(np.asarray(omega, dtype=float))
    if (om <= 0).any() or not np.isfinite(om).all():
        raise ParameterError("frequencies must be finite and positive")
    fr = ct.frequency_response(washout_tf(h), om)
    return np.asarray(fr.magnitude).ravel(), np.degrees(np.asarray(fr.phase).ravel())


def washout_bode(h: float, omega: Sequence[float] | np.ndarray | None = None,
                 ) -> dict[str, np.ndarray]:
    """Bode data of the washout filter.

    Parameters
    ----------
    h : float
        Cut-off [rad/s].
    omega : sequence of float, optional
        Frequencies [rad/s] (default: 400 points from ``h/1000`` to ``1000 h``).

    Returns
    -------
    dict
        ``omega`` [rad/s], ``gain``, ``gain_db`` and ``phase_deg``, each (K,).
    """
    om = np.logspace(np.log10(h) - 3, np.log10(h) + 3, 400) if omega is None else omega
    g, ph = washout_response(h, om)
    return {"omega": np.asarray(om, dtype=float), "gain": g, "gain_db": 20 * np.log10(g),
            "phase_deg": ph}


def washout_step(h: float, T: Sequence[float] | np.ndarray) -> ct.TimeResponseData:
    """Step response of the washout filter (``exp(-h t)`` in theory).

    Parameters
    ----------
    h : float
        Cut-off [rad/s].
    T : sequence of float
        Times [s], shape (N,).

    Returns
    -------
    control.TimeResponseData
    """
    return ct.step_response(washout_ss(h), np.asarray(T, dtype=float))


_METHODS = ("tustin", "zoh")


def washout_discrete(h: float, Ts: float, method: str = "tustin") -> ct.TransferFunction:
    """The washout filter discretized at sample time `Ts`.

    Parameters
    ----------
    h : float
        Cut-off [rad/s].
    Ts : float
        Sample time [s].
    method : {"tustin", "zoh"}
        Bilinear transform or zero-order hold.

    Returns
    -------
    control.TransferFunction
        Discrete time, ``dt = Ts``.
    """
    if method not in _METHODS:
        raise ParameterError(f"method must be one of {', '.join(_METHODS)}, got {method!r}")
    return ct.sample_system(washout_tf(h), check_positive("Ts (sample time)", Ts), method=method)


def discrete_phase_error(h: float, omega0: float, Ts: float, method: str = "tustin") -> float:
    """Phase of the discretized washout minus that of s/(s+h), at `omega0` [deg].

    Parameters
    ----------
    h : float
        Cut-off [rad/s].
    omega0 : float
        Frequency [rad/s]; must lie below the Nyquist frequency ``pi / Ts``.
    Ts : float
        Sample time [s].
    method : {"tustin", "zoh"}
        Discretization.

    Returns
    -------
    float
        Degrees, in (-180, 180].
    """
    omega0 = check_positive("omega0", omega0)
    if omega0 * Ts >= math.pi:
        raise ParameterError(f"omega0 = {omega0:g} rad/s is above the Nyquist frequency "
                             f"pi/Ts = {math.pi / Ts:g} rad/s")
    Hd = washout_discrete(h, Ts, method)
    Hc = washout_tf(h)
    err = np.angle(complex(Hd(np.exp(1j * omega0 * Ts)))) - np.angle(complex(Hc(1j * omega0)))
    return float(np.degrees((err + np.pi) % (2 * np.pi) - np.pi))


def washout_table(Ts: float = NEXUS_WHEEL_LOOP_PERIOD) -> list[dict[str, object]]:
    """Gain and phase of the washout at omega0 for every ESC setting of the paper.

    One row per ESC parameter set and per value of each omega0 sweep of
    :mod:`sourceseek.core.params`.

    Parameters
    ----------
    Ts : float
        Sample time [s] for the discrete phase errors (default the Nexus wheel loop's,
        :data:`sourceseek.core.params.NEXUS_WHEEL_LOOP_PERIOD`).

    Returns
    -------
    list of dict
        ``set``, ``h``, ``omega0``, ``gain``, ``phase_deg``,
        ``tustin_phase_error_deg``, ``zoh_phase_error_deg`` (None above Nyquist).
    """
    rows: list[tuple[str, float, float]] = []
    for ps in PARAMETER_SETS.values():
        if ps.law == "esc":
            rows.append((ps.name, ps["h"], ps["omega0"]))
    for sw in SWEEPS.values():
        base = PARAMETER_SETS[sw.base]
        h = dict(base.values, **sw.overrides)["h"]
        rows.extend((f"{sw.name}", h, x) for x in sw.values)
    out = []
    for name, h, om in rows:
        g, ph = washout_response(h, om)
        errs = {}
        for m in _METHODS:
            errs[m] = discrete_phase_error(h, om, Ts, m) if om * Ts < math.pi else None
        out.append({"set": name, "h": h, "omega0": om, "gain": float(g[0]),
                    "phase_deg": float(ph[0]), "tustin_phase_error_deg": errs["tustin"],
                    "zoh_phase_error_deg": errs["zoh"]})
    return out


# --------------------------------------------------------------------------
# Linearization from symbolic Jacobians
# --------------------------------------------------------------------------


def linearize(rhs: Sequence[sp.Expr], states: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol],
              point: Mapping[sp.Symbol, float], *, outputs: Sequence[sp.Expr] | None = None,
              dt: float | None = None, name: str | None = None,
              state_names: Sequence[str] | None = None,
              input_names: Sequence[str] | None = None,
              output_names: Sequence[str] | None = None) -> ct.StateSpace:
    """A ``control.StateSpace`` from the symbolic Jacobians of `rhs` at `point`.

    ``A = d rhs / d states``, ``B = d rhs / d inputs`` (and ``C, D`` likewise for
    `outputs`, default: the states), differentiated by SymPy and evaluated by a
    function generated with :func:`sourceseek.codegen.generate.numpy_function`.

    Parameters
    ----------
    rhs : sequence of sympy.Expr
        ``x' = f(x, u)`` (or ``x+ = f(x, u)`` when `dt` is given), shape (n,).
    states, inputs : sequence of sympy.Symbol
        Shapes (n,) and (m,).
    point : mapping of sympy.Symbol to float
        Value of every free symbol (operating point and parameters).
    outputs : sequence of sympy.Expr, optional
        ``y = g(x, u)``; default ``y = x``.
    dt : float, optional
        Sample time of a discrete-time map (default: continuous time).
    name : str, optional
        System name.
    state_names, input_names, output_names : sequence of str, optional
        Signal names (default: the symbols' names).

    Returns
    -------
    control.StateSpace
    """
    shapes, free, fn = _jacobians(tuple(as_expr(e) for e in rhs), tuple(states),
                                  tuple(inputs), None if outputs is None else
                                  tuple(as_expr(e) for e in outputs))
    missing = [s.name for s in free if s not in point]
    if missing:
        raise ParameterError(f"linearize: no value for {', '.join(missing)}")
    evaluated = iter(fn(*[float(point[s]) for s in free]))
    num = [np.array(next(evaluated), dtype=float).reshape(sh) if 0 not in sh
           else np.zeros(sh) for sh in shapes]
    kw: dict[str, object] = {
        "states": list(state_names or [s.name for s in states]),
        "inputs": list(input_names or [s.name for s in inputs]),
    }
    if output_names is not None or outputs is None:
        kw["outputs"] = list(output_names or [s.name for s in states])
    if name:
        kw["name"] = name
    if dt is not None:
        kw["dt"] = dt
    return ct.ss(*num, **kw)


@functools.lru_cache(maxsize=64)
def _jacobians(rhs: tuple, states: tuple, inputs: tuple, outputs: tuple | None):
    """Symbolic (A, B, C, D) and one generated function evaluating them (cached)."""
    f = sp.Matrix(list(rhs))
    X, U = sp.Matrix(list(states)), sp.Matrix(list(inputs))
    g = X if outputs is None else sp.Matrix(list(outputs))

    def jac(e: sp.Matrix, v: sp.Matrix) -> sp.Matrix:
        return e.jacobian(v) if len(v) else sp.zeros(e.shape[0], 0)

    mats = [jac(f, X), jac(f, U), jac(g, X), jac(g, U)]
    free = sorted(set().union(*(m.free_symbols for m in mats)), key=lambda s: s.name)
    nonempty = [m for m in mats if 0 not in m.shape]
    return [m.shape for m in mats], free, numpy_function(nonempty, free)


def controllability_rank(sys: ct.StateSpace, *, tol: float | None = None) -> int:
    """Rank of the controllability matrix ``[B, AB, ..., A^{n-1} B]``.

    Parameters
    ----------
    sys : control.StateSpace
        The system.
    tol : float, optional
        Rank tolerance (default: NumPy's, from the singular values).

    Returns
    -------
    int
    """
    return int(np.linalg.matrix_rank(ct.ctrb(sys.A, sys.B), tol=tol))


def _operating_point(theta0: float, v0: float, robot: NexusRobot) -> dict[sp.Symbol, float]:
    point = {S.theta: float(theta0), r: robot.r, d_W: robot.d_W, d_L: robot.d_L}
    wheels0 = inverse_kinematics().subs({r: robot.r, d_W: robot.d_W, d_L: robot.d_L}) \
        * sp.Matrix([v0, 0, 0])
    point.update({wi: float(x) for wi, x in zip(w, wheels0, strict=True)})
    return point


def mecanum_linearization(theta0: float = 0.0, v0: float = 0.0, *,
                          robot: NexusRobot = NEXUS) -> ct.StateSpace:
    """The mecanum platform linearized about heading `theta0`, forward speed `v0`.

    States ``(z1, z2, theta)``, inputs the four wheel speeds; from the symbolic
    Jacobians of :func:`mecanum_platform`.

    Parameters
    ----------
    theta0 : float
        Heading [rad].
    v0 : float
        Forward speed [m/s] (wheel speeds ``M [v0, 0, 0]``).
    robot : NexusRobot
        Geometry.

    Returns
    -------
    control.StateSpace
        3 states, 4 inputs.
    """
    return linearize(list(mecanum_platform(w, S.theta)), (S.z1, S.z2, S.theta), w,
                     _operating_point(theta0, v0, robot), name="mecanum")


def unicycle_linearization(theta0: float = 0.0, v0: float = 0.0) -> ct.StateSpace:
    """The unicycle eq:unicycle_model linearized about heading `theta0`, ``u = v0``.

    Parameters
    ----------
    theta0 : float
        Heading [rad].
    v0 : float
        Forward speed [m/s] (``omega = 0``).

    Returns
    -------
    control.StateSpace
        3 states, inputs ``(u, omega)``.
    """
    return linearize(list(model.unicycle(S.u, S.omega, S.theta)), (S.z1, S.z2, S.theta),
                     (S.u, S.omega), {S.theta: theta0, S.u: v0, S.omega: 0.0}, name="unicycle")


def platform_with_motors(theta0: float = 0.0, v0: float = 0.0, *,
                         drive: NexusDrive | None = None) -> ct.StateSpace:
    """The platform with a motor lag per wheel, linearized (7 states, 4 PWM inputs).

    States ``(z1, z2, theta, w_fl, w_fr, w_rl, w_rr)``, inputs the four PWM
    commands; :func:`mecanum_platform` and :func:`motor_lag`.

    Parameters
    ----------
    theta0 : float
        Heading [rad].
    v0 : float
        Forward speed [m/s].
    drive : NexusDrive, optional
        Drive parameters.

    Returns
    -------
    control.StateSpace
    """
    dv = drive or NexusDrive()
    rhs = [*mecanum_platform(w, S.theta), *(motor_lag(wi, di) for wi, di in zip(w, duty,
                                                                                   strict=True))]
    point = _operating_point(theta0, v0, dv.robot)
    point.update(dv.values())
    point.update({di: point[wi] / dv.K_m for wi, di in zip(w, duty, strict=True)})
    return linearize(rhs, (S.z1, S.z2, S.theta, *w), duty, point, name="mecanum_motors")


def wheel_loop(drive: NexusDrive | None = None) -> ct.StateSpace:
    """One wheel-speed loop of [2], linear (inside the clamps), discrete time.

    The motor lag (:func:`motor_lag`, with the wheel angle as a second state)
    is discretized with a zero-order hold at ``T_s``; the encoder block
    (:func:`encoder_speed`) and the PID (:func:`wheel_pid`) are linearized from
    their symbolic update laws; ``control.interconnect`` closes the loop.

    Parameters
    ----------
    drive : NexusDrive, optional
        Drive parameters.

    Returns
    -------
    control.StateSpace
        ``dt = T_s``; input ``w_ref`` [rad/s], outputs ``w`` (wheel speed at the
        sample instants) and ``y`` (the measured speed) [rad/s].
    """
    return _wheel_loop(drive or NexusDrive())


@functools.lru_cache(maxsize=16)
def _wheel_loop(drive: NexusDrive) -> ct.StateSpace:
    """The loop of :func:`wheel_loop`, cached by drive."""
    dv = drive
    vals = dv.values()
    wi, ph, di = sp.Symbol("w", **_R), sp.Symbol("phi", **_R), sp.Symbol("d", **_R)
    motor = linearize([motor_lag(wi, di), wi], (wi, ph), (di,), {**vals, wi: 0.0, di: 0.0},
                      outputs=[wi, ph], output_names=["w", "phi"], state_names=["w", "phi"],
                      input_names=["d"])
    motor_d = ct.sample_system(motor, dv.sample_time, method="zoh", name="motor")
    ph_prev, y, y_prev, integ, ref = sp.symbols("phi_prev y y_prev I w_ref", **_R)
    enc = linearize([ph], (ph_prev,), (ph,), {**vals, ph: 0.0, ph_prev: 0.0},
                    outputs=[encoder_speed(ph, ph_prev)], dt=dv.sample_time, name="encoder",
                    output_names=["y"])
    i_new, out = wheel_pid(ref, y, integ, y_prev)
    pid = linearize([i_new, y], (integ, y_prev), (ref, y),
                    {**vals, integ: 0.0, y_prev: 0.0, ref: 0.0, y: 0.0}, outputs=[out],
                    dt=dv.sample_time, name="pid", output_names=["d"])
    return ct.interconnect(
        [motor_d, enc, pid],
        connections=[["encoder.phi", "motor.phi"], ["pid.y", "encoder.y"], ["motor.d", "pid.d"]],
        inplist=["pid.w_ref"], inputs=["w_ref"], outlist=["motor.w", "encoder.y"],
        outputs=["w", "y"], name="wheel_loop")


def wheel_loop_response(omega: float | Sequence[float] | np.ndarray,
                        drive: NexusDrive | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Gain and phase of the wheel loop (set point to wheel speed) at `omega`.

    Parameters
    ----------
    omega : float or sequence of float
        Frequencies [rad/s], shape (K,), below the Nyquist frequency ``pi/T_s``.
    drive : NexusDrive, optional
        Drive parameters.

    Returns
    -------
    (gain, phase_deg) : tuple of numpy.ndarray
        Shapes (K,); a phase lag is a negative phase.
    """
    dv = drive or NexusDrive()
    om = np.atleast_1d(np.asarray(omega, dtype=float))
    if (om <= 0).any() or (om * dv.sample_time >= math.pi).any():
        raise ParameterError(f"frequencies must lie in (0, pi/T_s) = (0, "
                             f"{math.pi / dv.sample_time:g}) rad/s")
    loop = wheel_loop(dv)
    fr = ct.frequency_response(loop[0, 0], om)
    return np.asarray(fr.magnitude).ravel(), np.degrees(np.asarray(fr.phase).ravel())


def wheel_loop_bandwidth(drive: NexusDrive | None = None) -> float:
    """The -3 dB frequency of the wheel loop [rad/s] (NaN if none below Nyquist).

    The first crossing of ``|T_w(0)| / sqrt(2)`` on a logarithmic grid, refined by
    Brent's method.

    Parameters
    ----------
    drive : NexusDrive, optional
        Drive parameters.

    Returns
    -------
    float
    """
    from scipy.optimize import brentq

    dv = drive or NexusDrive()
    nyq = math.pi / dv.sample_time
    om = np.logspace(-3, math.log10(nyq * 0.999), 200)
    g, _ = wheel_loop_response(om, dv)
    target = g[0] / math.sqrt(2.0)
    below = np.nonzero(g < target)[0]
    if below.size == 0:
        return float("nan")
    k = int(below[0])
    return float(brentq(lambda x: wheel_loop_response(x, dv)[0][0] - target, om[k - 1], om[k],
                        xtol=1e-12, rtol=1e-10))


def body_velocity_loop(drive: NexusDrive | None = None) -> ct.StateSpace:
    """Realized versus commanded body twist through the four wheel loops.

    ``twist = F diag(T_w) M twist_cmd`` with M, F from
    :func:`inverse_kinematics` and :func:`forward_kinematics` and ``T_w`` the
    wheel loop of :func:`wheel_loop`.

    Parameters
    ----------
    drive : NexusDrive, optional
        Drive parameters.

    Returns
    -------
    control.StateSpace
        Discrete time; inputs ``v_x_cmd, v_y_cmd, omega_z_cmd``, outputs ``v_x, v_y,
        omega_z`` (realized, at the sample instants).
    """
    dv = drive or NexusDrive()
    geo = {r: dv.robot.r, d_W: dv.robot.d_W, d_L: dv.robot.d_L}
    M = np.array(inverse_kinematics().subs(geo), dtype=float)
    F = np.array(forward_kinematics().subs(geo), dtype=float)
    loop = wheel_loop(dv)
    wheels = [ct.ss(loop.A, loop.B, loop.C[:1, :], loop.D[:1, :], dt=loop.dt,
                    inputs=[f"{n}_ref"], outputs=[n], name=f"loop_{n}") for n in WHEELS]
    Ms = ct.ss([], [], [], M, dt=loop.dt, inputs=["v_x_cmd", "v_y_cmd", "omega_z_cmd"],
               outputs=[f"{n}_ref" for n in WHEELS], name="inverse_kinematics")
    Fs = ct.ss([], [], [], F, dt=loop.dt, inputs=list(WHEELS), outputs=["v_x", "v_y", "omega_z"],
               name="forward_kinematics")
    return ct.interconnect([Ms, *wheels, Fs], inplist=["v_x_cmd", "v_y_cmd", "omega_z_cmd"],
                           outlist=["v_x", "v_y", "omega_z"], name="body_velocity_loop")


# --------------------------------------------------------------------------
# The gradient law at the source
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class GradientLinearization:
    """The projected gradient law linearized at an equilibrium ``(z*, theta*)``.

    Attributes
    ----------
    A : numpy.ndarray
        Jacobian, shape (3, 3), states ``(z1, z2, theta)``.
    system : control.StateSpace
        ``x' = A x`` (no inputs) as a state-space model.
    eigenvalues : numpy.ndarray
        Shape (3,), complex.
    expected_nonzero : float
        ``k1 v(theta*)^T H v(theta*)`` with H the Hessian of J at z*.
    rank_A, rank_A2 : int
        Ranks of A and A^2 (the zero eigenvalue has geometric multiplicity
        ``3 - rank_A`` and, when ``rank_A2 < rank_A``, a Jordan block).
    null_vector : numpy.ndarray
        Unit vector spanning the null space of A, shape (3,).
    theta_star : float
        Heading of the equilibrium [rad].
    field : str
        Name of the field.
    """

    A: np.ndarray
    system: ct.StateSpace
    eigenvalues: np.ndarray
    expected_nonzero: float
    rank_A: int
    rank_A2: int
    null_vector: np.ndarray
    theta_star: float
    field: str
    law: str = "gradient"
    reading: dict = dataclasses.field(default_factory=dict)
    params: dict = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary."""
        ev = sorted(self.eigenvalues, key=lambda z: (abs(z), z.real))
        return {
            "field": self.field,
            "law": self.law,
            "reading": dict(self.reading),
            "params": dict(self.params),
            "theta_star_deg": math.degrees(self.theta_star),
            "A": self.A.tolist(),
            "eigenvalues": [float(z.real) + 0.0 if abs(z.imag) < 1e-12
                            else [z.real + 0.0, z.imag + 0.0] for z in ev],
            "expected_nonzero_k1_vHv": self.expected_nonzero,
            "zero_eigenvalue_algebraic_multiplicity": int(sum(abs(z) < 1e-9 for z in ev)),
            "zero_eigenvalue_geometric_multiplicity": 3 - self.rank_A,
            "jordan_block_at_zero": self.rank_A2 < self.rank_A,
            "null_vector": self.null_vector.tolist(),
        }


def gradient_law_at_source(field: str | Field = "quadratic", *, k1: float = 1.0,
                           k2: float = 20.0, theta_star: float = 0.0,
                           reading: Reading | None = None) -> GradientLinearization:
    """Linearize the projected gradient law eq:closed_loop at the source.

    Every ``(z*, theta*)`` is an equilibrium (grad J(z*) = 0 stops both
    inputs), so the Jacobian there is ``[[k1 v v^T H, 0], [-k2 v^T P H, 0]]``
    (P the turn of eq:crossproduct): one eigenvalue ``k1 v^T H v`` and a double
    zero.

    Parameters
    ----------
    field : str or Field
        A field with a known maximizer.
    k1, k2 : float
        Gains.
    theta_star : float
        Heading of the equilibrium [rad].
    reading : Reading, optional
        Reading of ``grad_perp``.

    Returns
    -------
    GradientLinearization
    """
    fld = field if isinstance(field, Field) else get_field(field)
    if fld.maximizer is None:
        raise ParameterError(f"field {fld.name!r} has no known maximizer")
    loop = model.gradient_closed_loop(fld, reading)
    point = {S.z1: fld.maximizer[0], S.z2: fld.maximizer[1], S.theta: theta_star,
             S.k1: k1, S.k2: k2}
    point.update({s: v for s, v in fld.parameters.items()})
    sys = linearize(loop.rhs, loop.states, (), point, name="gradient_at_source")
    A = np.asarray(sys.A, dtype=float)
    H = np.array(fld.hessian().subs({S.z1: fld.maximizer[0], S.z2: fld.maximizer[1]}),
                 dtype=float)
    v = np.array([math.cos(theta_star), math.sin(theta_star)])
    _, sv, vt = np.linalg.svd(A)
    return GradientLinearization(
        A=A, system=sys, eigenvalues=np.linalg.eigvals(A), expected_nonzero=float(k1 * v @ H @ v),
        rank_A=_rank(A), rank_A2=_rank(A @ A),
        null_vector=vt[-1] / np.linalg.norm(vt[-1]) * np.sign(vt[-1][np.argmax(abs(vt[-1]))]),
        theta_star=theta_star, field=fld.name, law=loop.law,
        # the gradient law eq:closed_loop reads grad_perp only (no dither, no washout)
        reading={"grad_perp": loop.reading.grad_perp},
        params={"k1": float(k1), "k2": float(k2), "theta_star_deg": math.degrees(theta_star),
                **{str(k): float(v) for k, v in fld.parameters.items()}})


def _rank(A: np.ndarray) -> int:
    """Numerical rank, singular values below 1e-9 of the largest (or of 1) counted as 0."""
    sv = np.linalg.svd(A, compute_uv=False)
    return int((sv > 1e-9 * max(1.0, float(sv.max(initial=0.0)))).sum())


def gradient_law_at_source_symbolic(reading: Reading | None = None) -> dict[str, sp.Expr]:
    """The Jacobian of eq:closed_loop at a critical point of an undefined J.

    ``grad J(z*) = 0`` and the Hessian entries become symbols ``H11, H12, H22``.

    Parameters
    ----------
    reading : Reading, optional
        Reading of ``grad_perp``.

    Returns
    -------
    dict
        ``A`` (3x3 sympy.Matrix), ``charpoly`` (in ``lambda``), ``expected``
        (``lambda^2 (lambda - k1 v^T H v)``) and ``residual`` (their
        difference, simplified: zero when the structure holds).
    """
    loop = model.gradient_closed_loop(None, reading)
    A = loop.jacobian()
    J = S.J(S.z1, S.z2)
    H11, H12, H22, lam = sp.symbols("H11 H12 H22 lambda", real=True)
    subs = [(sp.Derivative(J, (S.z1, 2)), H11), (sp.Derivative(J, S.z1, S.z2), H12),
            (sp.Derivative(J, S.z2, S.z1), H12), (sp.Derivative(J, (S.z2, 2)), H22),
            (sp.Derivative(J, S.z1), 0), (sp.Derivative(J, S.z2), 0)]
    A0 = A.subs(subs)
    c, s = sp.cos(S.theta), sp.sin(S.theta)
    vHv = H11 * c**2 + 2 * H12 * c * s + H22 * s**2
    cp = sp.expand((lam * sp.eye(3) - A0).det())
    expected = lam**2 * (lam - S.k1 * vHv)
    return {"A": A0, "charpoly": cp, "expected": expected,
            "residual": sp.simplify(sp.expand(cp - expected))}
