"""The ESC loop in python-control, and the ESC loop through the Nexus drive.

Two closed loops, both generated from the symbolic model:

- :func:`esc_interconnect`: the ESC closed loop of [1] eq:ESC_control_laws as a
  ``control.interconnect`` of three blocks (the unicycle plant
  eq:unicycle_model with the measured J as output, the washout filter as an
  LTI block, and the dither/demodulation/projected-law block), each generated
  from :func:`sourceseek.symbolic.model.unicycle`, :func:`sourceseek.symbolic.model.washout` and
  :func:`sourceseek.symbolic.model.esc_law` by :func:`sourceseek.codegen.generate.numpy_function`.
  It is an implementation independent of the CasADi simulation of
  :mod:`sourceseek.numeric.simulate` (other integrator, other code path, block-wise
  evaluation) and serves as its test oracle.
- :func:`simulate_through_drive`: the same ESC law, sampled by the wheel loops
  of the Nexus base controller at 20 Hz: the commanded (u, omega) become wheel
  speed set points through the unicycle realization, four discrete PIDs with
  clamps and the publish deadband drive four motor lags, and the robot moves
  with the twist the wheels realize (:mod:`sourceseek.studies.drive`). The one-sample
  map is generated into CasADi (:func:`sourceseek.codegen.generate.to_casadi`) and
  iterated with ``mapaccum``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import copy
import functools
import math
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import control as ct
import numpy as np
import sympy as sp

from sourceseek.codegen.generate import loop_key, numpy_function, to_casadi
from sourceseek.core.errors import IntegrationError, ParameterError
from sourceseek.core.limits import check_work
from sourceseek.core.params import TS_FRACTION
from sourceseek.core.readings import Reading
from sourceseek.numeric.integrators import rk4_step
from sourceseek.numeric.metrics import settling_time
from sourceseek.studies import drive as D
from sourceseek.studies import sec5 as R
from sourceseek.studies.setup import Setup
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.model import THETA0, Z10, Z20

__all__ = [
    "DriveLoop",
    "DriveStudyResult",
    "DriveTrajectory",
    "compile_drive_loop",
    "convergence",
    "dither_demand",
    "drive_parameter_vector",
    "drive_run",
    "drive_study",
    "esc_interconnect",
    "simulate_esc_interconnect",
    "simulate_through_drive",
]

# --------------------------------------------------------------------------
# The ESC loop as a python-control interconnection
# --------------------------------------------------------------------------


def _law_values(setup: Setup) -> tuple[list[sp.Symbol], list[float]]:
    syms = list(setup.loop.parameters)
    p = setup.compiled.parameter_vector(setup.params.values)
    return syms, [float(x) for x in p]


def esc_interconnect(setup: Setup) -> ct.InterconnectedSystem:
    """The ESC closed loop as a ``control.interconnect`` of three blocks.

    - ``unicycle`` (NonlinearIOSystem): states ``z1, z2, theta``, inputs ``u,
      omega``, outputs ``z1, z2, theta, J``; eq:unicycle_model and the field.
    - ``washout`` (StateSpace): input ``J``, output ``Delta``, state ``eta``;
      :func:`sourceseek.studies.drive.washout_ss` (the model's realization).
    - ``esc_law`` (NonlinearIOSystem, static, time-varying): inputs ``Delta,
      theta``, outputs ``u, omega``; :func:`sourceseek.symbolic.model.esc_law` with the
      measured J written as ``Delta + eta`` (eta then cancels, which is checked).

    Parameters
    ----------
    setup : Setup
        An ESC setup from :func:`sourceseek.studies.setup.resolve_setup`.

    Returns
    -------
    control.InterconnectedSystem
        No external inputs; outputs ``z1, z2, theta, eta``; states ``(z1, z2,
        theta, eta)`` in that order, as the CasADi loop.
    """
    if setup.law != "esc":
        raise ParameterError("the interconnect is built for the ESC law")
    syms, vals = _law_values(setup)
    env = dict(zip(syms, vals, strict=True))
    fld = setup.field
    # plant: [1] eq:unicycle_model
    f = model.unicycle(S.u, S.omega, S.theta)
    f_num = numpy_function(list(f), [S.z1, S.z2, S.theta, S.u, S.omega])
    J_num = numpy_function(fld.J, [S.z1, S.z2])

    def plant_update(t, x, u, params):
        return np.asarray(f_num(x[0], x[1], x[2], u[0], u[1]), dtype=float).ravel()

    def plant_output(t, x, u, params):
        return np.array([x[0], x[1], x[2], float(J_num(x[0], x[1]))])

    plant = ct.nlsys(plant_update, plant_output, inputs=["u", "omega"],
                     outputs=["z1", "z2", "theta", "J"], states=["z1", "z2", "theta"],
                     name="unicycle")
    washout = D.washout_ss(env[S.h])
    # controller: [1] eq:hat_J_z1, eq:hat_J_z2, eq:widehat_J, eq:ESC_control_laws
    law = model.esc_law(S.J_measured, setup.reading)
    outs = [law[k].subs(S.J_measured, S.Delta + S.eta) for k in ("u", "omega")]
    outs = [sp.expand(e) for e in outs]
    if any(S.eta in e.free_symbols for e in outs):
        raise AssertionError("the ESC law depends on J other than through Delta = J - eta")
    law_num = numpy_function(outs, [S.t, S.Delta, S.theta, *syms])

    def law_output(t, x, u, params):
        return np.asarray(law_num(t, u[0], u[1], *vals), dtype=float).ravel()

    ctrl = ct.nlsys(None, law_output, inputs=["Delta", "theta"], outputs=["u", "omega"],
                    name="esc_law")
    return ct.interconnect(
        [plant, washout, ctrl],
        connections=[["unicycle.u", "esc_law.u"], ["unicycle.omega", "esc_law.omega"],
                     ["washout.J", "unicycle.J"], ["esc_law.Delta", "washout.Delta"],
                     ["esc_law.theta", "unicycle.theta"]],
        inplist=[], outlist=["unicycle.z1", "unicycle.z2", "unicycle.theta"],
        outputs=["z1", "z2", "theta"], name="esc_loop")


def simulate_esc_interconnect(setup: Setup, ic: Sequence[float], T: float, *,
                              samples: int = 501, rtol: float = 1e-10,
                              atol: float = 1e-12, method: str = "DOP853"):
    """Integrate :func:`esc_interconnect` with SciPy's ``solve_ivp``.

    Parameters
    ----------
    setup : Setup
        ESC setup.
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``; the washout state starts as the
        setup's reading says (the CasADi loop's ``x0``).
    T : float
        Horizon [s].
    samples : int
        Number of evenly spaced output times from 0 to T.
    rtol, atol : float
        Tolerances of ``solve_ivp``.
    method : str
        ``solve_ivp`` method.

    Returns
    -------
    (t, x) : tuple of numpy.ndarray
        Shapes (N,) and (N, 4), states ``(z1, z2, theta, eta)``.
    """
    sys = esc_interconnect(setup)
    p = setup.compiled.parameter_vector(setup.params.values)
    ic3 = (float(ic[0]), float(ic[1]), math.radians(float(ic[2])))
    x0 = setup.compiled.initial_state(ic3, p)
    tt = np.linspace(0.0, float(T), int(samples))
    res = ct.input_output_response(sys, tt, 0.0, x0, solve_ivp_method=method,
                                   solve_ivp_kwargs={"rtol": rtol, "atol": atol})
    return np.asarray(res.time), np.asarray(res.states).T


# --------------------------------------------------------------------------
# The ESC loop through the drive
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class DriveLoop:
    """The sampled ESC-through-drive loop, generated into CasADi.

    Attributes
    ----------
    step : casadi.Function
        ``step(x, t, p, q) -> (x_next, sig)``: one wheel-loop period. ``x`` has
        the 28 entries of :attr:`state_names`; ``sig`` the entries of
        :attr:`signal_names` at the sample instant.
    state_names, signal_names : tuple of str
        Layouts of ``x`` and ``sig``.
    parameter_names : tuple of str
        Order of ``p`` (the ESC loop's).
    drive_parameter_names : tuple of str
        Order of ``q`` (the drive's, see :func:`drive_parameter_vector`).
    substeps : int
        RK4 steps per sample period.
    x0 : casadi.Function
        ``x0(ic, p)`` for the robot and washout states (``ic = (z1_0, z2_0,
        theta_0 [rad])``).
    """

    step: ca.Function
    state_names: tuple[str, ...]
    signal_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    drive_parameter_names: tuple[str, ...]
    substeps: int
    x0: ca.Function


_CONT = ("z1", "z2", "theta", "eta", *D.WHEELS, *(f"phi_{n}" for n in D.WHEELS))
_DISC = (*(f"phi_prev_{n}" for n in D.WHEELS), *(f"I_{n}" for n in D.WHEELS),
         *(f"y_prev_{n}" for n in D.WHEELS), *(f"d_{n}" for n in D.WHEELS))
_SIGNALS = ("u", "omega", *(f"ref_{n}" for n in D.WHEELS), *(f"y_{n}" for n in D.WHEELS),
            *(f"pid_{n}" for n in D.WHEELS), *(f"applied_{n}" for n in D.WHEELS))


def compile_drive_loop(setup: Setup, *, substeps: int = 10) -> DriveLoop:
    """Generate the one-sample map of the ESC loop through the drive.

    At each sample instant ``t_k`` (period ``T_s``): the encoders give the
    mean wheel speeds of the last period (:func:`~sourceseek.studies.drive.encoder_speed`);
    the ESC law (:func:`sourceseek.symbolic.model.esc_law` on the measured J(z(t_k)))
    gives (u, omega); the unicycle realization
    (:func:`~sourceseek.studies.drive.unicycle_realization`) gives the four set points;
    the PIDs (:func:`~sourceseek.studies.drive.wheel_pid`) and the publish deadband
    (:func:`~sourceseek.studies.drive.deadband_hold`) give the applied commands, held
    until ``t_{k+1}``. In between, the robot (:func:`~sourceseek.studies.drive.mecanum_platform`),
    the washout (:func:`sourceseek.symbolic.model.washout`), the motors
    (:func:`~sourceseek.studies.drive.motor_lag`) and the wheel angles evolve in
    continuous time (classical RK4, `substeps` steps per period).

    Parameters
    ----------
    setup : Setup
        ESC setup (field and reading; its parameter values and the drive's are
        inputs of the generated map).
    substeps : int
        RK4 steps per sample period.

    Returns
    -------
    DriveLoop
    """
    if isinstance(substeps, bool) or int(substeps) < 1:
        raise ParameterError("substeps must be a positive integer")
    key = (loop_key(setup.loop), int(substeps))
    if key not in _LOOPS:
        _LOOPS[key] = _compile_drive_loop(setup, int(substeps))
    return _LOOPS[key]


_RUNS: dict[tuple[int, int], ca.Function] = {}


def _mapaccum(lp: DriveLoop, n: int) -> ca.Function:
    """``lp.step`` iterated n times (cached: building the map costs more than a run)."""
    key = (id(lp.step), n)
    if key not in _RUNS:
        _RUNS[key] = lp.step.mapaccum("drive_run", n)
    return _RUNS[key]


#: Compiled drive loops by (closed loop, substeps): the ESC parameters (omega0,
#: ...) and the drive's are inputs of the generated map, so one compilation
#: serves every sweep over them.
_LOOPS: dict[tuple, DriveLoop] = {}

#: The drive's symbols in the order of the vector ``q`` of :class:`DriveLoop`.
_DRIVE_SYMBOLS = (D.r, D.d_W, D.d_L, D.tau_m, D.K_m, D.Kp, D.Ki, D.Kd, D.T_s, D.u_lim)


def drive_parameter_vector(drive: D.NexusDrive) -> np.ndarray:
    """The drive's values in the order of :attr:`DriveLoop.drive_parameter_names`.

    Parameters
    ----------
    drive : NexusDrive
        Drive parameters.

    Returns
    -------
    numpy.ndarray
        Shape (11,): ``r, d_W, d_L, tau_m, K_m, K_p, K_i, K_d, T_s, u_lim, deadband``.
    """
    vals = drive.values()
    return np.array([vals[s] for s in _DRIVE_SYMBOLS] + [drive.deadband], dtype=float)


def _compile_drive_loop(setup: Setup, substeps: int) -> DriveLoop:
    J = setup.field.J
    w, ph = D.w, D.phi
    cont = (S.z1, S.z2, S.theta, S.eta, *w, *ph)
    x = ca.SX.sym("x", len(_CONT) + len(_DISC))
    p = ca.SX.sym("p", len(setup.loop.parameters))
    t = ca.SX.sym("t")
    q = ca.SX.sym("q", len(_DRIVE_SYMBOLS) + 1)
    consts = {s: q[i] for i, s in enumerate(_DRIVE_SYMBOLS)}
    pbind = {s: p[i] for i, s in enumerate(setup.loop.parameters)}
    xc_k = [x[i] for i in range(len(cont))]
    ph_prev, integ, y_prev, d_prev = ([x[len(cont) + 4 * k + i] for i in range(4)]
                                      for k in range(4))
    # The sample instant, composed block by block: each block's SymPy
    # expressions are translated with its inputs bound to the CasADi values of
    # the block before (no substitution of one large expression into another).
    # ESC law on the measured J(z(t_k)): [1] eq:ESC_control_laws
    law = model.esc_law(J, setup.reading)
    u_k, om_k = to_casadi([law["u"], law["omega"]],
                          {**dict(zip(cont, xc_k, strict=True)), **pbind, S.t: t})
    # unicycle realization: [1] Sec. VI.A
    refs_k = to_casadi(list(D.unicycle_realization(S.u, S.omega)),
                       {S.u: u_k, S.omega: om_k, **consts})
    a, b = sp.symbols("angle angle_prev", real=True)
    enc = D.encoder_speed(a, b)
    ys_k = [to_casadi([enc], {a: xc_k[8 + i], b: ph_prev[i], **consts})[0] for i in range(4)]
    rf, y, i0, yp = sp.symbols("ref y I y_prev", real=True)
    i_new, out = D.wheel_pid(rf, y, i0, yp)
    i_k, outs_k = [], []
    for i in range(4):
        ik, ok = to_casadi([i_new, out], {rf: refs_k[i], y: ys_k[i], i0: integ[i],
                                          yp: y_prev[i], **consts})
        i_k.append(ik)
        outs_k.append(ok)
    cs = sp.symbols("c_fl c_fr c_rl c_rr", real=True)
    ps = sp.symbols("dprev_fl dprev_fr dprev_rl dprev_rr", real=True)
    deadband = sp.Symbol("deadband", real=True)
    applied_k = to_casadi(D.deadband_hold(cs, ps, deadband),
                          {**dict(zip(cs, outs_k, strict=True)),
                           **dict(zip(ps, d_prev, strict=True)), deadband: q[-1]})
    # continuous part between samples, commands held: robot, washout, motors, angles
    eta_dot, _ = model.washout(J)
    fc = [*D.mecanum_platform(w, S.theta), eta_dot,
          *(D.motor_lag(wi, di) for wi, di in zip(w, D.duty, strict=True)), *w]
    # continuous right-hand side as a function of (xc, duty)
    xc = ca.SX.sym("xc", len(cont))
    dd = ca.SX.sym("d", 4)
    bc = {s: xc[i] for i, s in enumerate(cont)}
    bc.update({s: dd[i] for i, s in enumerate(D.duty)})
    bc.update(pbind)
    bc.update(consts)
    fcont = ca.Function("fc", [xc, dd, p, q], [ca.vertcat(*to_casadi(fc, bc))])
    hstep = consts[D.T_s] / substeps
    z = x[:len(cont)]
    dk = ca.vertcat(*applied_k)

    def held(_t, y):
        # the commands held: the right-hand side is autonomous between samples
        return fcont(y, dk, p, q)

    for j in range(substeps):
        z = rk4_step(held, t + j * hstep, z, hstep)
    x_next = ca.vertcat(z, *xc_k[8:12], *i_k, *ys_k, dk)
    sig = ca.vertcat(u_k, om_k, *refs_k, *ys_k, *outs_k, *applied_k)
    step = ca.Function("drive_step", [x, t, p, q], [x_next, sig], ["x", "t", "p", "q"],
                       ["x_next", "sig"])
    ic = ca.SX.sym("ic", 3)
    b0 = {**pbind, Z10: ic[0], Z20: ic[1], THETA0: ic[2]}
    x0 = ca.Function("x0", [ic, p], [ca.vertcat(*to_casadi(setup.loop.initial_state, b0))])
    return DriveLoop(step, (*_CONT, *_DISC), _SIGNALS, setup.loop.parameter_names,
                     (*(s.name for s in _DRIVE_SYMBOLS), "deadband"), substeps, x0)


@dataclass(frozen=True)
class DriveTrajectory:
    """A run of the ESC loop through the drive, sampled at the wheel-loop rate.

    Attributes
    ----------
    t : numpy.ndarray
        Sample instants [s], shape (N+1,), from 0 to N T_s.
    x : numpy.ndarray
        Full state at the instants, shape (N+1, 28) (:attr:`state_names`).
    signals : numpy.ndarray
        Signals computed at the first N instants, shape (N, 22)
        (:attr:`signal_names`): commanded (u, omega), wheel set points,
        measured speeds, PID outputs, applied commands.
    state_names, signal_names : tuple of str
        Column names.
    drive : NexusDrive
        The drive used.
    """

    t: np.ndarray
    x: np.ndarray
    signals: np.ndarray
    state_names: tuple[str, ...]
    signal_names: tuple[str, ...]
    drive: D.NexusDrive

    def state(self, name: str) -> np.ndarray:
        """Samples of one state, shape (N+1,)."""
        return self.x[:, self.state_names.index(name)]

    def signal(self, name: str) -> np.ndarray:
        """Samples of one signal, shape (N,)."""
        return self.signals[:, self.signal_names.index(name)]

    @property
    def wheel_speeds(self) -> np.ndarray:
        """Realized wheel speeds [rad/s], shape (N+1, 4)."""
        return np.column_stack([self.state(n) for n in D.WHEELS])

    @property
    def wheel_set_points(self) -> np.ndarray:
        """Commanded wheel speeds [rad/s], shape (N, 4)."""
        return np.column_stack([self.signal(f"ref_{n}") for n in D.WHEELS])

    @property
    def pid_outputs(self) -> np.ndarray:
        """PID outputs [PWM counts], shape (N, 4)."""
        return np.column_stack([self.signal(f"pid_{n}") for n in D.WHEELS])

    def saturated_fraction(self) -> float:
        """Fraction of samples at which some PID output is at its clamp."""
        lim = self.drive.output_limit
        return float(np.mean((np.abs(self.pid_outputs) >= lim * (1 - 1e-9)).any(axis=1)))


def simulate_through_drive(setup: Setup, ic: Sequence[float], T: float, *,
                           drive: D.NexusDrive | None = None, substeps: int = 10,
                           loop: DriveLoop | None = None) -> DriveTrajectory:
    """Simulate the ESC loop with its commands passing through the wheel loops.

    Parameters
    ----------
    setup : Setup
        ESC setup.
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``; wheels, PIDs and commands start
        at rest, the washout as the reading says.
    T : float
        Horizon [s] (rounded down to whole sample periods).
    drive : NexusDrive, optional
        Drive parameters.
    substeps : int
        RK4 steps per sample period.
    loop : DriveLoop, optional
        A loop compiled before for this setup (any drive).

    Returns
    -------
    DriveTrajectory

    Raises
    ------
    IntegrationError
        If the state stops being finite.
    """
    dv = drive or D.NexusDrive()
    lp = loop or compile_drive_loop(setup, substeps=substeps)
    n = int(math.floor(float(T) / dv.sample_time + 1e-9))
    if n < 1:
        raise ParameterError("the horizon must hold at least one sample period")
    p = setup.compiled.parameter_vector(setup.params.values)
    ic3 = [float(ic[0]), float(ic[1]), math.radians(float(ic[2]))]
    xr = np.asarray(lp.x0(ic3, p)).ravel()
    x0 = np.zeros(len(lp.state_names))
    x0[:4] = xr
    tk = np.arange(n) * dv.sample_time
    F = _mapaccum(lp, n)
    qv = drive_parameter_vector(dv)
    X, SIG = F(x0, tk[None, :], np.repeat(p[:, None], n, axis=1),
               np.repeat(qv[:, None], n, axis=1))
    X = np.hstack([x0[:, None], np.asarray(X)]).T
    SIG = np.asarray(SIG).T
    bad = ~np.isfinite(X).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise IntegrationError(
            f"the ESC loop through the drive stopped being finite after t = {k * dv.sample_time:g}"
            " s", time=(k - 1) * dv.sample_time, state=X[k - 1, :4], cause="nan")
    return DriveTrajectory(np.arange(n + 1) * dv.sample_time, X, SIG, lp.state_names,
                           lp.signal_names, dv)


# --------------------------------------------------------------------------
# Convergence and wheel demand
# --------------------------------------------------------------------------


def convergence(t: np.ndarray, z1: np.ndarray, z2: np.ndarray, omega0: float,
                source: Sequence[float] = (0.0, 0.0), *,
                fraction: float = TS_FRACTION) -> dict:
    """Whether a run converged in the sense of Proposition 2, and its T_s.

    ``converges`` is true when T_s (first entry into the ball of radius
    ``fraction * d(0)``, :func:`sourceseek.numeric.metrics.settling_time`) exists and the
    position averaged over the last dither period ``2 pi / omega0`` (the z_avg
    of [1] with k = 1) lies inside that ball.

    Parameters
    ----------
    t, z1, z2 : numpy.ndarray
        Samples, shape (N,), evenly spaced.
    omega0 : float
        Dither frequency [rad/s].
    source : sequence of float
        Source location [m].
    fraction : float
        Radius of the ball as a fraction of the initial distance (default
        :data:`sourceseek.core.params.TS_FRACTION`, 20% in [1] Sec. V.A).

    Returns
    -------
    dict
        ``converges``, ``T_s_first_entry``, ``T_s_settle`` [s] (NaN when not
        met), ``averaged_final_distance`` [m] (distance of z_avg at the end),
        ``final_distance`` [m], ``mean_final_distance`` [m] (mean distance over
        the last dither period) and ``ball_radius`` [m].
    """
    t, z1, z2 = (np.asarray(a, dtype=float) for a in (t, z1, z2))
    period = 2 * math.pi / omega0
    if t[-1] - t[0] < period:
        raise ParameterError("the horizon is shorter than one dither period")
    d = np.hypot(z1 - source[0], z2 - source[1])
    last = t >= t[-1] - period
    za = np.array([z1[last].mean(), z2[last].mean()])
    d_avg = float(np.hypot(za[0] - source[0], za[1] - source[1]))
    ts1 = settling_time(t, z1, z2, source, fraction=fraction,  # type: ignore[arg-type]
                        definition="first_entry")
    ts2 = settling_time(t, z1, z2, source, fraction=fraction,  # type: ignore[arg-type]
                        definition="settle")
    ball = fraction * float(d[0])
    return {"converges": bool(math.isfinite(ts1) and d_avg <= ball), "T_s_first_entry": ts1,
            "T_s_settle": ts2, "averaged_final_distance": d_avg,
            "final_distance": float(d[-1]), "mean_final_distance": float(d[last].mean()),
            "ball_radius": ball}


def dither_demand(setup: Setup, t: np.ndarray, x: np.ndarray,
                  drive: D.NexusDrive | None = None) -> dict[str, np.ndarray]:
    """Wheel speeds and accelerations the ESC law commands along a run.

    Wheel speeds: ``M [u, 0, omega]`` (unicycle realization); accelerations:
    ``M [u', 0, omega']`` with ``u'`` and ``omega'`` the symbolic derivatives of
    the law along the closed loop (:meth:`~sourceseek.symbolic.model.ClosedLoop.lie_derivative`,
    including the explicit time dependence of the dither).

    Parameters
    ----------
    setup : Setup
        ESC setup.
    t : numpy.ndarray
        Sample times [s], shape (N,).
    x : numpy.ndarray
        States ``(z1, z2, theta, eta)`` of the ideal loop, shape (N, 4).
    drive : NexusDrive, optional
        Drive (geometry).

    Returns
    -------
    dict
        ``wheel_speed`` [rad/s] and ``wheel_acceleration`` [rad/s^2], each (N, 4);
        ``u`` [m/s], ``omega`` [rad/s], each (N,).
    """
    dv = drive or D.NexusDrive()
    syms, vals = _law_values(setup)
    fn = _demand_function(setup.loop)
    geo = [dv.robot.r, dv.robot.d_W, dv.robot.d_L]
    cols = [np.broadcast_to(np.asarray(c, dtype=float), t.shape)
            for c in fn(t, *(x[:, i] for i in range(x.shape[1])), *vals, *geo)]
    return {"u": cols[0], "omega": cols[1], "wheel_speed": np.column_stack(cols[2:6]),
            "wheel_acceleration": np.column_stack(cols[6:10])}


_DEMAND: dict[tuple, object] = {}


def _demand_function(loop: model.ClosedLoop):
    """NumPy function (t, states, parameters, r, d_W, d_L) -> (u, omega, w(4), w'(4))."""
    key = loop_key(loop)
    if key not in _DEMAND:
        u, om = loop.signals["u"], loop.signals["omega"]
        du, dom = loop.lie_derivative(u), loop.lie_derivative(om)
        M = D.inverse_kinematics()
        wheels = list(M * sp.Matrix([u, 0, om]))
        accel = list(M * sp.Matrix([du, 0, dom]))
        _DEMAND[key] = numpy_function([u, om, *wheels, *accel],
                                      [S.t, *loop.states, *loop.parameters, D.r, D.d_W, D.d_L])
    return _DEMAND[key]


# --------------------------------------------------------------------------
# The study: what the dither asks of the wheels, and what the wheels give
# --------------------------------------------------------------------------

#: The study's defaults: the experiment's ESC gains (Sec. VI.B) on the quadratic
#: map of Proposition 2 (known source), from an initial pose the paper does not
#: give (an assumption), with the washout started steady (with ``rest`` the
#: ideal loop escapes for omega0 <= 0.6, see :func:`drive_study`).
STUDY_DEFAULTS: dict[str, Any] = {
    "params": "esc_experiment",
    "field": "quadratic",
    "ic": (-2.0, 1.5, 90.0),
    "reading": {"washout_init": "steady"},
    "operating_point": (0.0, 0.2),
}


def _key(x: float) -> str:
    return f"{x:g}"


def _by_key(per_omega0: Mapping[float, Any]) -> dict[str, Any]:
    """`per_omega0` keyed by formatted frequencies ("0.2"), its values copied."""
    return {_key(x): copy.deepcopy(v) for x, v in per_omega0.items()}


@dataclass(frozen=True)
class DriveStudyResult:
    """What :func:`drive_study` computes (``sourceseek drive --json`` prints :meth:`to_dict`).

    The per-frequency attributes are keyed by the dither frequency omega0 [rad/s] (a float,
    as in `omega0`); :meth:`to_dict` keys them by its formatted value (``"0.2"``, ``"2"``).

    Attributes
    ----------
    params : str
        Name of the ESC parameter set.
    field : str
        Name of the field.
    ic : tuple of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``.
    reading : Reading
        Reading of the model.
    T : float
        Horizon of every run [s].
    source : tuple of float
        Source location (the field's maximizer) [m].
    drive : NexusDrive
        Drive parameters.
    omega0 : tuple of float
        Dither frequencies [rad/s], in the order asked for.
    washout : dict of float to dict
        Per omega0: ``omega0``, the washout's ``h`` [rad/s], its ``gain`` and ``phase_deg``
        at omega0.
    wheel_loop_bandwidth : float
        Bandwidth of the wheel loop [rad/s].
    wheel_loop_at_omega0 : dict of float to dict
        Per omega0: the wheel loop's ``gain`` and ``phase_deg`` at omega0.
    controllability_rank : dict
        Ranks of the linearized ``mecanum`` platform and ``unicycle`` at the operating point,
        and per point (``operating_point``, ``at_rest``) ``theta0_deg``, ``v0``,
        ``mecanum``, ``unicycle`` and ``mecanum_with_motors``.
    linearization_at_source : dict
        The gradient law linearized at the source
        (:func:`sourceseek.studies.drive.gradient_law_at_source`), with ``k1``, ``k2``,
        ``symbolic_charpoly`` and ``symbolic_structure_holds``; ``law`` (``gradient``),
        ``reading`` (its own ``grad_perp``), ``params`` and ``field`` say what it was
        computed under, and ``differs_from_header`` where that differs from the study's.
    wheel_speed_peak : dict of float to float or None
        Per omega0: the largest wheel speed the ideal loop commands [rad/s] (None where
        the ideal loop failed).
    wheel_demand : dict of float to dict or None
        Per omega0: peaks of the commanded wheel speeds and accelerations, of u and omega,
        and whether they pass the wheel speed limit (None where the ideal loop failed).
    converges_through_drive : dict of float to bool
        Per omega0: whether the ESC loop through the drive converges.
    runs : dict of float to dict
        Per omega0: ``omega0``, ``ideal`` (:func:`convergence` of the ideal loop, or its
        ``failure`` and ``time``) and ``through_drive`` (:func:`convergence` through the
        drive, with ``saturated_fraction``, ``peak_realized_wheel_speed`` and
        ``mean_abs_yaw_rate_late``).
    limits : dict of str to float
        ``wheel_speed_limit``, ``wheel_speed_no_load`` [rad/s], ``yaw_rate_limit`` [rad/s],
        ``forward_speed_limit`` [m/s] and ``motor_acceleration_limit`` [rad/s^2].
    """

    params: str
    field: str
    ic: tuple[float, ...]
    reading: Reading
    T: float
    source: tuple[float, ...]
    drive: D.NexusDrive
    omega0: tuple[float, ...]
    washout: dict[float, dict[str, float]]
    wheel_loop_bandwidth: float
    wheel_loop_at_omega0: dict[float, dict[str, float]]
    controllability_rank: dict[str, Any]
    linearization_at_source: dict[str, Any]
    wheel_speed_peak: dict[float, float | None]
    wheel_demand: dict[float, dict[str, Any] | None]
    converges_through_drive: dict[float, bool]
    runs: dict[float, dict[str, Any]]
    limits: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary, the per-frequency entries keyed by formatted omega0."""
        return {
            "params": self.params, "field": self.field, "ic": list(self.ic),
            "reading": self.reading.to_dict(), "T": self.T, "source": list(self.source),
            "drive": self.drive.to_dict(), "omega0": list(self.omega0),
            "washout": _by_key(self.washout),
            "wheel_loop": {"bandwidth_rad_s": self.wheel_loop_bandwidth,
                           "at_omega0": _by_key(self.wheel_loop_at_omega0)},
            "controllability_rank": copy.deepcopy(self.controllability_rank),
            "linearization_at_source": copy.deepcopy(self.linearization_at_source),
            "wheel_speed_peak": _by_key(self.wheel_speed_peak),
            "wheel_demand": _by_key(self.wheel_demand),
            "converges_through_drive": _by_key(self.converges_through_drive),
            "runs": _by_key(self.runs),
            "limits": dict(self.limits),
        }


@functools.lru_cache(maxsize=8)
def _controllability(theta0: float, v0: float, dv: D.NexusDrive) -> dict[str, Any]:
    """The controllability ranks of a drive study (no reading, no law: once per process)."""
    ranks = {}
    for label, (th, vv) in (("operating_point", (theta0, v0)), ("at_rest", (theta0, 0.0))):
        ranks[label] = {
            "theta0_deg": math.degrees(th), "v0": vv,
            "mecanum": D.controllability_rank(D.mecanum_linearization(th, vv, robot=dv.robot)),
            "unicycle": D.controllability_rank(D.unicycle_linearization(th, vv)),
            "mecanum_with_motors": D.controllability_rank(
                D.platform_with_motors(th, vv, drive=dv)),
        }
    return {"mecanum": ranks["operating_point"]["mecanum"],
            "unicycle": ranks["operating_point"]["unicycle"], **ranks,
            "law": "none (open-loop kinematics: wheel speeds or (u, omega) in)",
            "reading": None}


@functools.lru_cache(maxsize=8)
def _linearization(k1: float, k2: float, theta0: float) -> dict[str, Any]:
    """The gradient law at the source of a drive study, once per process and gains.

    It is computed under its own law and reading, not the study's.
    """
    lin = D.gradient_law_at_source("quadratic", k1=k1, k2=k2, theta_star=theta0)
    sym = D.gradient_law_at_source_symbolic()
    return {**lin.to_dict(), "k1": k1, "k2": k2,
            "symbolic_charpoly": str(sym["charpoly"]),
            "symbolic_structure_holds": sym["residual"] == 0}


def _omega0_entry(st: Setup, x: float, ic, horizon: float, n: int, dv: D.NexusDrive,
                  substeps: int, source) -> tuple[dict, dict | None]:
    """One frequency of :func:`drive_study`: ``(entry, demand)``.

    The ideal run and the wheel demand it makes (demand None where the ideal loop fails),
    and the run through the drive.
    """
    from sourceseek.studies import setup as study_setup

    entry: dict = {"omega0": x}
    try:
        tr = study_setup.simulate("esc", st.field, ic, params=st.params, reading=st.reading,
                                  T=horizon, samples=n, method="cvodes")
    except IntegrationError as exc:
        entry["ideal"] = {"converges": False, "failure": str(exc), "time": exc.time}
        dem = None
    else:
        entry["ideal"] = convergence(tr.t, tr.z1, tr.z2, x, source)
        dem = dither_demand(st, tr.t, tr.x, dv)
    demand = None
    if dem is not None:
        ws, acc = np.abs(dem["wheel_speed"]), np.abs(dem["wheel_acceleration"])
        late = tr.t >= tr.t[-1] / 2
        demand = {
            "peak_wheel_speed": float(ws.max()),
            "steady_peak_wheel_speed": float(ws[late].max()),
            "peak_wheel_acceleration": float(acc.max()),
            "steady_peak_wheel_acceleration": float(acc[late].max()),
            "peak_u": float(np.abs(dem["u"]).max()),
            "peak_omega": float(np.abs(dem["omega"]).max()),
            "steady_mean_abs_omega": float(np.abs(dem["omega"][late]).mean()),
            "fraction_above_limit": float(np.mean((ws > dv.wheel_speed_limit).any(axis=1))),
            "steady_above_limit": bool(ws[late].max() > dv.wheel_speed_limit),
        }
    dtr = drive_run(st, ic, horizon, drive=dv, substeps=substeps)
    c = convergence(dtr.t, dtr.state("z1"), dtr.state("z2"), x, source)
    c["saturated_fraction"] = dtr.saturated_fraction()
    c["peak_realized_wheel_speed"] = float(np.abs(dtr.wheel_speeds).max())
    c["mean_abs_yaw_rate_late"] = float(np.abs(
        np.diff(dtr.state("theta"))[dtr.t[1:] >= dtr.t[-1] / 2]).mean() / dv.sample_time)
    entry["through_drive"] = c
    return entry, demand


#: Runs through the drive kept in this process by :func:`drive_run` (each ~2.4 MB at 300 s).
DRIVE_RUNS_KEPT = 32
_DRIVE_RUNS: OrderedDict[tuple, DriveTrajectory] = OrderedDict()


def drive_run(setup: Setup, ic: Sequence[float], T: float, *,
              drive: D.NexusDrive | None = None, substeps: int = 10) -> DriveTrajectory:
    """:func:`simulate_through_drive`, memoized by its key within the process.

    The key is the loop (law, field, reading, equations), the parameter values, the
    initial condition, the horizon, the drive and `substeps`: a study that asks again for
    a run it (or another part of the same section) made gets the same trajectory, not a
    second integration. The last :data:`DRIVE_RUNS_KEPT` runs are kept. The trajectory
    returned is shared: do not modify its arrays. A run that fails raises each time.
    """
    dv = drive or D.NexusDrive()
    key = (loop_key(setup.loop), tuple(sorted(setup.params.values.items())),
           tuple(float(v) for v in ic), float(T), dv, int(substeps))
    hit = _DRIVE_RUNS.get(key)
    if hit is not None:
        _DRIVE_RUNS.move_to_end(key)
        return hit
    tr = simulate_through_drive(setup, ic, T, drive=dv, substeps=substeps)
    R.COMPUTED["drive_run"] = R.COMPUTED.get("drive_run", 0) + 1
    _DRIVE_RUNS[key] = tr
    while len(_DRIVE_RUNS) > DRIVE_RUNS_KEPT:
        _DRIVE_RUNS.popitem(last=False)
    return tr


def drive_study(omega0s: Sequence[float], *, params: str = "esc_experiment",
                field: str = "quadratic", ic: Sequence[float] = (-2.0, 1.5, 90.0),
                reading=None, set_values=None, T: float | None = None,
                drive: D.NexusDrive | None = None,
                operating_point: tuple[float, float] = (0.0, 0.2),
                substeps: int = 10, samples_per_second: float = 20.0) -> DriveStudyResult:
    """Everything ``sourceseek drive`` reports, computed.

    Per dither frequency omega0: the washout's gain and phase at omega0; the
    ideal ESC loop (:func:`sourceseek.studies.setup.simulate`) and the wheel speeds and
    accelerations it commands (:func:`dither_demand`); the wheel loop's gain
    and phase at omega0; the ESC loop through the drive
    (:func:`simulate_through_drive`) and whether each converges
    (:func:`convergence`). Once: the controllability ranks of the linearized
    platform and unicycle, and the gradient law linearized at the source.

    Parameters
    ----------
    omega0s : sequence of float
        Dither frequencies [rad/s], each > 0.
    params : str
        ESC parameter set.
    field : str
        Field name or expression.
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``.
    reading : Reading or mapping, optional
        Reading (default: ``washout_init=steady``, the rest of the defaults).
    set_values : mapping, optional
        Parameter overrides (omega0 is set per run).
    T : float, optional
        Horizon [s] (default: the parameter set's).
    drive : NexusDrive, optional
        Drive parameters.
    operating_point : (float, float)
        ``(theta0 [rad], v0 [m/s])`` of the controllability comparison.
    substeps : int
        RK4 steps per wheel-loop period.
    samples_per_second : float
        Output rate of the ideal runs.

    Returns
    -------
    DriveStudyResult
        The washout, the controllability ranks, the linearization at the source, the wheel
        speed peaks, convergence through the drive and the details behind them; its
        :meth:`~DriveStudyResult.to_dict` is JSON-ready.
    """
    from sourceseek.studies import setup as study_setup

    dv = drive or D.NexusDrive()
    om_list = [float(x) for x in omega0s]
    if not om_list:
        raise ParameterError("give at least one omega0")
    for x in om_list:
        if not (math.isfinite(x) and x > 0):
            raise ParameterError(f"omega0 must be finite and positive, got {x!r}")
        if x * dv.sample_time >= math.pi:
            raise ParameterError(f"omega0 = {x:g} rad/s is above the wheel loop's Nyquist "
                                 f"frequency pi/T_s = {math.pi / dv.sample_time:g} rad/s")
    if reading is None:
        reading = Reading(**STUDY_DEFAULTS["reading"])
    elif not isinstance(reading, Reading):
        reading = Reading(**dict(reading))
    sv = dict(set_values or {})
    base = study_setup.resolve_setup("esc", field, params=params, set_values=sv, reading=reading)
    horizon = float(base.params.T if T is None else T)
    # sized before any work: substeps per wheel-loop period, per omega0
    check_work(f"{len(om_list)} omega0 over {horizon:g} s with {substeps} substeps",
               steps=len(om_list) * horizon / dv.sample_time * substeps)
    h = base.params["h"]
    source = base.field.maximizer
    if source is None:
        raise ParameterError(f"field {base.field.name!r} has no known source location")
    theta0, v0 = operating_point
    g_w, ph_w = D.washout_response(h, om_list)
    gl, phl = D.wheel_loop_response(om_list, dv)
    washout = {x: {"omega0": x, "h": h, "gain": float(g), "phase_deg": float(p)}
               for x, g, p in zip(om_list, g_w, ph_w, strict=True)}
    bandwidth = D.wheel_loop_bandwidth(dv)
    at_omega0 = {x: {"gain": float(g), "phase_deg": float(p)}
                 for x, g, p in zip(om_list, gl, phl, strict=True)}
    controllability = copy.deepcopy(_controllability(float(theta0), float(v0), dv))
    linearization = copy.deepcopy(_linearization(base.params["k1"], base.params["k2"],
                                                 float(theta0)))
    # computed under its own law, reading and field, not the study's header
    linearization["differs_from_header"] = {
        "law": linearization["law"] != base.loop.law,
        "grad_perp": linearization["reading"].get("grad_perp") != base.reading.grad_perp,
        "field": linearization["field"] != base.field.name}
    peaks: dict[float, float | None] = {}
    demand: dict[float, dict | None] = {}
    conv: dict[float, bool] = {}
    runs: dict[float, dict] = {}
    n = max(2, int(round(horizon * samples_per_second)) + 1)
    for x in om_list:
        st = replace(base, params=base.params.with_values(omega0=x))
        # the two runs at omega0 and their numbers: a function of this key, shared with
        # every other drive study of the report that asks for the same (sec5.shared_result)
        key = (loop_key(st.loop), tuple(sorted(st.params.values.items())),
               tuple(float(v) for v in ic), horizon, n, dv, int(substeps),
               tuple(float(v) for v in source))
        entry, dem_x = copy.deepcopy(R.shared_result(
            "drive_omega0", key, lambda st=st, x=x: _omega0_entry(
                st, x, ic, horizon, n, dv, substeps, source)))
        demand[x] = dem_x
        peaks[x] = None if dem_x is None else dem_x["peak_wheel_speed"]
        conv[x] = entry["through_drive"]["converges"]
        runs[x] = entry
    limits = {"wheel_speed_limit": dv.wheel_speed_limit,
              "wheel_speed_no_load": dv.wheel_speed_no_load,
              "yaw_rate_limit": dv.yaw_rate_limit,
              "forward_speed_limit": dv.forward_speed_limit,
              "motor_acceleration_limit": dv.wheel_speed_limit / dv.motor_time_constant}
    return DriveStudyResult(
        params=base.params.name, field=base.field.name, ic=tuple(map(float, ic)),
        reading=base.reading, T=horizon, source=tuple(source), drive=dv, omega0=tuple(om_list),
        washout=washout, wheel_loop_bandwidth=bandwidth, wheel_loop_at_omega0=at_omega0,
        controllability_rank=controllability, linearization_at_source=linearization,
        wheel_speed_peak=peaks, wheel_demand=demand, converges_through_drive=conv, runs=runs,
        limits=limits)
