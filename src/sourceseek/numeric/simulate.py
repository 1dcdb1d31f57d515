"""Integration of closed loops, single trajectories and batches; results as dataclasses.

This module never imports SymPy: it integrates the CasADi objects that
:mod:`sourceseek.codegen.generate` generates from the symbolic model. Methods:

``"dop853"``
    Compiled adaptive Dormand-Prince 8(5,3) (the C kernel of
    :mod:`sourceseek.numeric.integrators`): the right-hand side as C, compiled
    once (cached on disk), SciPy's step control, the heading kept bounded and
    the dither's sines and cosines by rotation. The fast path, for one
    trajectory and for batches (both cores).
``"rk4-fixed"``
    The toolkit's RK4 (:func:`sourceseek.numeric.integrators.rk4_step`) over
    whole sample intervals as one CasADi function (``mapaccum`` over steps and
    samples, ``map`` over a batch), compiled; the number of steps per sample
    starts from the dither period and is doubled until step doubling says the
    tolerance is met.
``"rk4"``
    The same RK4 with a fixed 8 steps per sample interval
    (:data:`RK4_STEPS_PER_SAMPLE`) and no error control.
``"cvodes"``
    SUNDIALS CVODES through CasADi (adaptive BDF), interpreted.

Every run can report a global error estimate (``error_estimate=True``): the
trajectory is integrated again with tolerances 100 times tighter (adaptive
methods; at the same time, on another core) or with steps halved (RK4), and the
largest difference at the samples is reported in units of the tolerance,
``|x - x_ref| / (atol + rtol |x_ref|)`` (for an angle, ``atol + rtol pi``), and
in metres for the position.

A failed integration (blow-up, NaN, step-size collapse, too much work,
crossing a singularity of the field) raises
:class:`~sourceseek.core.errors.IntegrationError` saying when, where and why; a
partial trajectory is never returned as if it were whole. In a batch the failed
members are reported (:attr:`Batch.failures`) and the others kept.

A batch may also be given a stop disk (:func:`integrate_batch`, ``stop_radius``,
``stop_center``): the compiled DOP853 stops each member at the first point beyond
it, with the status ``escaped``; the members that stay inside are unchanged.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import os
import re
import sys
import tempfile
import time as _time
import warnings as _warnings
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, cast

import casadi as ca
import numpy as np

from sourceseek.core.errors import IntegrationError, ParameterError
from sourceseek.core.limits import check_work
from sourceseek.core.params import check_positive
from sourceseek.numeric import integrators
from sourceseek.numeric.cbuild import CompilerWarning, compiled_function, find_c_compiler
from sourceseek.numeric.integrators import BLOW_UP_BOUND, STATUS, status_code

__all__ = [
    "DEFAULT_ATOL",
    "DEFAULT_RTOL",
    "ACCURACY_RELATIVE",
    "DEFAULT_METHOD",
    "ERROR_ESTIMATE_FACTOR",
    "FIXED_STEP_METHODS",
    "MAX_HEADING_DEG",
    "METHODS",
    "RK4_STEPS_PER_SAMPLE",
    "Batch",
    "Trajectory",
    "broadcast_members",
    "initial_states",
    "integrate",
    "error_in_tolerance_units",
    "integrate_batch",
    "prepare_batch",
    "quiet_c_output",
]

#: Integration methods (see the module docstring).
METHODS = ("cvodes", "rk4", "dop853", "rk4-fixed")
#: The methods that run on the integrator core (the others on CasADi's CVODES).
_CORE_METHODS = ("dop853", "rk4-fixed", "rk4")
#: The method of a user's run, shared by the command line and the Python API
#: (:func:`sourceseek.simulate`); :func:`integrate` itself keeps CasADi's cvodes.
DEFAULT_METHOD = "dop853"
#: The methods with a fixed step (no error control): an inaccurate result is a failure.
FIXED_STEP_METHODS = ("rk4", "rk4-fixed")
#: Steps per sample interval of the method ``rk4``.
RK4_STEPS_PER_SAMPLE = 8
#: The reference run of an error estimate uses tolerances this many times tighter.
ERROR_ESTIMATE_FACTOR = 100.0
#: An estimated position error matters when it exceeds this fraction of the output's scale.
ACCURACY_RELATIVE = 1e-4

DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-10


@dataclass(frozen=True)
class Trajectory:
    """A simulated trajectory.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s], shape (N,), evenly spaced from 0 to T.
    x : numpy.ndarray
        States at the sample times, shape (N, n).
    state_names : tuple of str
        Names of the n states (``z1, z2, theta[, eta]``).
    law : str
        Control law.
    field : str
        Name of the field.
    params : mapping of str to float
        Parameter values used.
    reading : mapping of str to str
        Reading used.
    ic : tuple of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``.
    solver : mapping
        Method, tolerances, step and evaluation counts, wall time [s].
    warnings : tuple of str
        Violated hypotheses and other caveats that travel with the result.
    """

    t: np.ndarray
    x: np.ndarray
    state_names: tuple[str, ...]
    law: str
    field: str
    params: Mapping[str, float]
    reading: Mapping[str, str]
    ic: tuple[float, float, float]
    solver: Mapping[str, object] = dataclasses.field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def state(self, name: str) -> np.ndarray:
        """Samples of the state called `name`, shape (N,)."""
        return self.x[:, self.state_names.index(name)]

    @property
    def z1(self) -> np.ndarray:
        """z1 samples [m], shape (N,)."""
        return self.state("z1")

    @property
    def z2(self) -> np.ndarray:
        """z2 samples [m], shape (N,)."""
        return self.state("z2")

    @property
    def theta(self) -> np.ndarray:
        """Heading samples [rad], unwrapped (continuous), shape (N,)."""
        return self.state("theta")

    def distance_to(self, point: Sequence[float]) -> np.ndarray:
        """Distance [m] from the robot to `point` at each sample, shape (N,)."""
        return np.hypot(self.z1 - point[0], self.z2 - point[1])

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dictionary with keys ``t, z1, z2, theta, params, reading, ...``."""
        out: dict[str, object] = {
            "t": self.t.tolist(),
            "z1": self.z1.tolist(),
            "z2": self.z2.tolist(),
            "theta": self.theta.tolist(),
        }
        for name in self.state_names:
            if name not in out:
                out[name] = self.state(name).tolist()
        out.update(
            {
                "params": dict(self.params),
                "reading": dict(self.reading),
                "law": self.law,
                "field": self.field,
                "ic": {"z1": self.ic[0], "z2": self.ic[1], "theta_deg": self.ic[2]},
                "solver": dict(self.solver),
                "accuracy": self.accuracy(),
                "warnings": list(self.warnings),
            }
        )
        return out

    def accuracy(self, *, relative: float = ACCURACY_RELATIVE) -> dict[str, object]:
        """Whether the estimated global error matters at the scale of this output.

        The global error estimate (a second run at tighter tolerances, or with twice
        the steps for the fixed-step methods) is compared with the size of what is
        shown: the position error matters when it exceeds `relative` times the
        largest distance from the origin along the path (at least 1 m), i.e. when it
        would show in the fourth significant digit of the positions.

        Parameters
        ----------
        relative : float
            The visible fraction (default :data:`ACCURACY_RELATIVE`).

        Returns
        -------
        dict
            ``status`` (``"ok"``, ``"inaccurate"`` or ``"not estimated"``),
            ``error_estimate_position_m``, ``output_scale_m``, ``relative``,
            ``method``.
        """
        raw = self.solver.get("error_estimate_position_m")
        pos = None if raw is None else float(cast(float, raw))
        scale = max(1.0, float(np.nanmax(np.hypot(self.z1, self.z2)))
                    if np.isfinite(self.z1).any() else 1.0)
        if pos is None or not math.isfinite(pos):
            status = "not estimated" if pos is None else "inaccurate"
        else:
            status = "inaccurate" if pos > relative * scale else "ok"
        return {"status": status, "error_estimate_position_m": pos,
                "output_scale_m": scale, "relative": relative,
                "method": self.solver.get("method")}


@contextlib.contextmanager
def quiet_c_output() -> Iterator[list[str]]:
    """Capture what CasADi and SUNDIALS print, so that it never reaches the user.

    CasADi prints through Python's ``sys.stdout`` and C code prints on file
    descriptors 1 and 2; both are captured.

    Yields
    ------
    list of str
        Filled, on exit, with the captured text (one element).
    """
    captured: list[str] = []
    py_out, py_err = sys.stdout, sys.stderr
    py_out.flush()
    py_err.flush()
    buf = io.StringIO()
    try:
        saved: tuple[int, int] | None = (os.dup(1), os.dup(2))
    except OSError:  # no real file descriptors (embedded interpreters)
        saved = None
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        if saved is not None:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
        sys.stdout = sys.stderr = buf
        try:
            yield captured
        finally:
            sys.stdout, sys.stderr = py_out, py_err
            if saved is not None:
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
                os.close(saved[0])
                os.close(saved[1])
            tmp.seek(0)
            captured.append(buf.getvalue() + tmp.read().decode("utf-8", "replace"))


_T_FAIL = re.compile(r"t\s*=\s*([-+0-9.eE]+)")


def _failure_cause(text: str) -> tuple[str, str]:
    if "CV_TOO_MUCH_WORK" in text or "mxstep" in text:
        return "too-much-work", "the solver took its maximum number of steps (stiffness or blow-up)"
    if "t + h = t" in text or "CV_TOO_CLOSE" in text or "CV_ERR_FAILURE" in text:
        return "step-size-collapse", "the step size collapsed to zero"
    if "NaN detected" in text:
        return "nan", "NaN appeared in the right-hand side"
    if "Inf detected" in text:
        return "blow-up", "the right-hand side became infinite"
    if "CV_CONV_FAILURE" in text:
        return "solver", "the corrector failed to converge repeatedly"
    return "solver", "the integrator failed"


def _make_integrator(compiled, tout: np.ndarray, method: str, rtol: float, atol: float,
                     max_steps: int) -> ca.Function:
    if method != "cvodes":
        raise ParameterError(f"method {method!r} does not run on CasADi's integrators")
    dae = {"x": compiled.x, "p": compiled.p, "t": compiled.t, "ode": compiled.ode}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps}
    return ca.integrator("F", "cvodes", dae, 0.0, tout, opts)


def integrate(
    compiled,
    ic: Sequence[float],
    params: Mapping[str, float],
    T: float,
    *,
    samples: int = 2000,
    method: str = "cvodes",
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = 200_000,
    warnings: Sequence[str] = (),
    error_estimate: bool = False,
) -> Trajectory:
    """Integrate a compiled closed loop on an even time grid.

    Parameters
    ----------
    compiled : CompiledLoop
        From :func:`sourceseek.codegen.generate.compile_closed_loop`.
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``.
    params : mapping of str to float
        Parameter values by name (``k1``, ``k2``, ...).
    T : float
        Horizon [s], > 0.
    samples : int
        Number N >= 2 of evenly spaced samples from 0 to T (both included).
    method : {"cvodes", "rk4", "dop853", "rk4-fixed"}
        CVODES (adaptive, error-controlled), the fixed-step RK4 (8 steps per
        sample), the compiled adaptive DOP853 (the fast path) or the compiled
        fixed-step RK4 with step doubling; see the module docstring. Without
        a C compiler, ``dop853`` runs as ``cvodes`` and ``rk4``, ``rk4-fixed``
        interpreted, with a warning.
    rtol, atol : float
        Relative and absolute tolerances: of each step (cvodes, dop853), of
        the samples, measured by step doubling (rk4-fixed), or the unit of
        the error estimate (rk4).
    max_steps : int
        Maximum number of solver steps between two samples.
    warnings : sequence of str
        Caveats to carry in the result.
    error_estimate : bool
        Also estimate the global error (see the module docstring); the
        estimate goes into ``solver`` as ``error_estimate`` (largest error in
        units of the tolerance) and ``error_estimate_position_m``. The
        trajectory returned is the same as without the estimate.

    Returns
    -------
    Trajectory

    Raises
    ------
    IntegrationError
        On blow-up, NaN, step-size collapse, too much work or a singularity,
        with the last valid time and state.
    ParameterError
        On a non-positive horizon, a bad sample count, tolerance or method.
    """
    T = check_run_settings(T, samples, rtol, atol, method)
    ic3 = _check_ic(ic)
    p = compiled.parameter_vector(params)
    x0 = compiled.initial_state((ic3[0], ic3[1], math.radians(ic3[2])), p)
    tgrid = np.linspace(0.0, T, int(samples))
    check_request_size(compiled, p[None, :], tgrid, method)
    notes = list(warnings)
    if method in _CORE_METHODS:
        out = _fast(compiled, x0[None, :], p[None, :], tgrid, method, rtol, atol, max_steps,
                    error_estimate, threads=None)
        notes += out["warnings"]
        if out["status"][0] != 0:
            raise _member_error(compiled, out, 0, x0)
        X = out["x"][0]
        solver = {k: v for k, v in out["solver"].items()}
        solver.update({"n_steps": int(out["n_steps"][0]), "n_rhs": int(out["n_rhs"][0]),
                       "n_rejected": int(out["n_rejected"][0])})
        if error_estimate:
            solver["error_estimate"] = _none_if_nan(out["error_estimate"][0])
            solver["error_estimate_position_m"] = _none_if_nan(out["error_position"][0])
    else:
        X, solver = _casadi_path(compiled, x0, p, tgrid, method, rtol, atol, max_steps)
        if error_estimate:
            est = _casadi_error_estimate(compiled, x0, p, tgrid, method, rtol, atol, max_steps,
                                         X)
            solver.update(est)
    full = {name: float(v) for name, v in zip(compiled.parameter_names, p, strict=True)}
    return Trajectory(
        t=tgrid,
        x=X,
        state_names=compiled.state_names,
        law=compiled.law,
        field=compiled.field_name,
        params=MappingProxyType(full),
        reading=compiled.reading,
        ic=ic3,
        solver=MappingProxyType(solver),
        warnings=tuple(notes),
    )


#: The largest initial heading accepted [deg]. Beyond it, the heading's conversion to
#: radians loses the fraction of a turn that decides where the robot points (at 1e20
#: degrees no digit of the angle modulo 360 is left); the user reduces it, exactly, first.
MAX_HEADING_DEG = 1e6


def _check_ic(ic: Sequence[float]) -> tuple[float, float, float]:
    ic3 = tuple(float(v) for v in ic)
    if len(ic3) != 3 or not all(math.isfinite(v) for v in ic3):
        raise ParameterError("the initial condition must be three finite numbers Z1 Z2 THETA_DEG")
    if abs(ic3[2]) > MAX_HEADING_DEG:
        raise ParameterError(f"initial heading {ic3[2]:g} deg: beyond +-{MAX_HEADING_DEG:g} deg "
                             "it cannot be turned into radians without losing the heading; "
                             "give it modulo 360")
    return ic3  # type: ignore[return-value]


def _none_if_nan(v: float) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


def _casadi_path(compiled, x0, p, tgrid, method, rtol, atol, max_steps):
    """Integrate with CasADi's CVODES: (X (N, n), solver dict)."""
    F = _make_integrator(compiled, tgrid[1:], method, rtol, atol, max_steps)
    start = _time.perf_counter()
    try:
        with quiet_c_output() as text:
            res = F(x0=x0, p=p)
    except RuntimeError as exc:
        msg = (text[0] if text else "") + str(exc)
        raise _locate_failure(compiled, x0, p, tgrid, method, rtol, atol, max_steps, msg) from None
    wall = _time.perf_counter() - start
    X = np.vstack([x0, np.asarray(res["xf"]).T])
    _check_finite(X, tgrid)
    _check_domain(compiled, X, p, tgrid)
    stats = F.stats()
    solver = {
        "method": method,
        "rtol": rtol,
        "atol": atol,
        "n_steps": int(stats.get("nsteps", 0) or 0),
        "n_rhs": int(stats.get("nfevals", 0) or 0),
        "wall_time_s": wall,
    }
    return X, solver


def _casadi_error_estimate(compiled, x0, p, tgrid, method, rtol, atol, max_steps, X):
    """Global error estimate of a CVODES run: rerun with tolerances 100 times tighter."""
    f = ERROR_ESTIMATE_FACTOR
    Xr, _ = _casadi_path(compiled, x0, p, tgrid, method, rtol / f, atol / f, max_steps * 10)
    how = f"cvodes with rtol, atol / {f:g}"
    e, ep = error_in_tolerance_units(X, Xr, rtol, atol, compiled.angle_states)
    return {"error_estimate": _none_if_nan(e), "error_estimate_position_m": _none_if_nan(ep),
            "error_reference": how}


def error_in_tolerance_units(X: np.ndarray, X_ref: np.ndarray, rtol: float, atol: float,
                             angle_states: Sequence[int] = ()) -> tuple[float, float]:
    """Largest difference between two sampled solutions, in units of the tolerance.

    Parameters
    ----------
    X, X_ref : numpy.ndarray
        Samples, shape (..., N, n); `X_ref` is the more accurate.
    rtol, atol : float
        Tolerances: the unit is ``atol + rtol |x_ref|`` (``atol + rtol pi``
        for an angle state).
    angle_states : sequence of int
        Indices of the angle states.

    Returns
    -------
    error : float
        ``max |x - x_ref| / (atol + rtol |x_ref|)`` over samples and states.
    position_error : float
        ``max |(z1, z2) - (z1, z2)_ref|`` [m] (the first two states).
    """
    X = np.asarray(X, dtype=float)
    R = np.asarray(X_ref, dtype=float)
    scale = atol + rtol * np.abs(R)
    for a in angle_states:
        scale[..., a] = atol + rtol * math.pi
    with np.errstate(invalid="ignore"):
        err = np.abs(X - R) / scale
        pos = np.hypot(X[..., 0] - R[..., 0], X[..., 1] - R[..., 1])
    e = float(np.nanmax(err)) if np.isfinite(err).any() else float("nan")
    ep = float(np.nanmax(pos)) if np.isfinite(pos).any() else float("nan")
    return e, ep


def _check_finite(X: np.ndarray, tgrid: np.ndarray) -> None:
    bad = ~np.isfinite(X).all(axis=1) | (np.abs(X) > BLOW_UP_BOUND).any(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        nan = not np.isfinite(X[k]).all()
        cause = "nan" if nan else "blow-up"
        why = "NaN appeared in the state" if nan else f"the state exceeded {BLOW_UP_BOUND:g}"
        raise IntegrationError(
            f"integration failed after t = {tgrid[k - 1]:.6g} s: {why} by t = {tgrid[k]:.6g} s; "
            f"last valid state {np.array2string(X[k - 1], precision=4)}",
            time=float(tgrid[k - 1]),
            state=X[k - 1],
            cause=cause,
        )


_GUARD_WHY = {
    "nonzero": "a denominator vanishes",
    "positive": "the argument of a logarithm or root is not positive",
}


def _check_domain(compiled, X: np.ndarray, p: np.ndarray, tgrid: np.ndarray) -> None:
    """Stop a trajectory that crossed a singularity of the field (between samples too)."""
    if compiled.guards is None:
        return
    G = np.asarray(compiled.guards.map(X.shape[0])(X.T, np.repeat(p[:, None], X.shape[0], 1)))
    G = G.reshape(len(compiled.guard_kinds), -1)
    for i, kind in enumerate(compiled.guard_kinds):
        g = G[i]
        if kind == "positive":
            bad = g <= 0
        else:
            bad = np.zeros_like(g, dtype=bool)
            bad[0] = g[0] == 0
            bad[1:] = (g[1:] == 0) | (np.sign(g[1:]) != np.sign(g[:-1]))
        if bad.any():
            k = int(np.argmax(bad))
            t_prev = tgrid[max(k - 1, 0)]
            raise IntegrationError(
                f"integration failed: the trajectory reached a singularity of the field between "
                f"t = {t_prev:.6g} s and t = {tgrid[k]:.6g} s ({_GUARD_WHY[kind]}); "
                f"last valid state {np.array2string(X[max(k - 1, 0)], precision=4)}",
                time=float(t_prev), state=X[max(k - 1, 0)], cause="singularity")


def _locate_failure(compiled, x0, p, tgrid, method, rtol, atol, max_steps, msg):
    """Build the IntegrationError for a solver failure: when, the state there, why."""
    cause, why = _failure_cause(msg)
    times = [float(m.group(1)) for m in _T_FAIL.finditer(msg)]
    t_fail = times[-1] if times else None
    # integrate again up to just before the failure (or bisect the grid when the
    # solver did not say where it stopped) for the last valid state
    if t_fail is not None and t_fail > 0:
        targets = [t_fail * (1 - 1e-6), t_fail * 0.999, t_fail * 0.9]
    else:
        targets = list(tgrid[-1] / 2.0 ** np.arange(1, 30))
    t_good, x_good = 0.0, np.asarray(x0, dtype=float)
    for target in targets:
        try:
            F = _make_integrator(compiled, np.array([target]), method, rtol, atol, max_steps)
            with quiet_c_output():
                xs = np.asarray(F(x0=x0, p=p)["xf"]).ravel()
        except RuntimeError:
            continue
        if np.isfinite(xs).all():
            t_good, x_good = float(target), xs
            break
    at = f" at t = {t_fail:.6g} s" if t_fail is not None else ""
    escaped = np.abs(x_good).max() > 1e3 * max(1.0, np.abs(np.asarray(x0)).max())
    if escaped and cause in ("blow-up", "solver", "step-size-collapse", "too-much-work"):
        cause, why = "blow-up", f"the trajectory escapes to infinity ({why})"
    return IntegrationError(
        f"integration failed{at}: {why}; state at t = {t_good:.6g} s: "
        f"{np.array2string(x_good, precision=4)}",
        time=t_good,
        state=x_good,
        cause=cause,
    )


# --------------------------------------------------------------------------
# The integrator core: DOP853 (C kernel) and RK4 (rk4_step, CasADi mapaccum)
# --------------------------------------------------------------------------

_NO_COMPILER = ("no C compiler found (install gcc or set $CC): the {m} method runs {how}, "
                "which is much slower")


def _fast(compiled, X0: np.ndarray, P: np.ndarray, tgrid: np.ndarray, method: str, rtol: float,
          atol: float, max_steps: int, error_estimate: bool, threads: int | None,
          stop: integrators.StopDisk | None = None) -> dict:
    """Integrate B members on the integrator core; a dict of arrays (see :func:`run_kernel`).

    `stop` (a checked stop disk, see :func:`integrate_batch`) is honoured by the compiled
    DOP853 only: with another method, or without a C compiler, it raises ParameterError.
    """
    if stop is not None:
        _check_stop_method(method)
    if method == "rk4-fixed":
        return _rk4_fixed(compiled, X0, P, tgrid, rtol, atol, max_steps, error_estimate,
                          threads)
    if method == "rk4":
        return _rk4(compiled, X0, P, tgrid, rtol, atol, error_estimate, threads)
    kernel = integrators.kernel_for(compiled)
    if kernel is None:
        if stop is not None:
            raise ParameterError("a stop radius needs the compiled DOP853 (no C compiler found: "
                                 "install gcc or set $CC)")
        msg = _NO_COMPILER.format(m="dop853", how="as interpreted CVODES")
        _warnings.warn(msg, CompilerWarning, stacklevel=3)
        interpreted = _cvodes_members(compiled, X0, P, tgrid, rtol, atol, max_steps,
                                      error_estimate)
        interpreted["warnings"].append(msg)
        return interpreted
    start = _time.perf_counter()
    out: dict[str, Any] = dict(run_kernel(
        kernel, X0, P, tgrid, rtol, atol, max_steps, error_estimate,
        threads=threads or integrators.default_threads(), angle_states=compiled.angle_states,
        stop=stop))
    wall = _time.perf_counter() - start
    out["warnings"] = []
    out["solver"] = {"method": "dop853", "rtol": rtol, "atol": atol, "wall_time_s": wall,
                     "compiled": "built" if kernel.built else "cached",
                     "trig_mode": kernel.spec.trig_mode}
    if error_estimate:
        out["solver"]["error_reference"] = f"dop853 with rtol, atol / {ERROR_ESTIMATE_FACTOR:g}"
    return out


def _check_stop_method(method: str) -> None:
    """Refuse a stop disk with a method that cannot honour it (all but dop853)."""
    if method != "dop853":
        raise ParameterError(f"a stop radius needs method='dop853' (the compiled kernel), not "
                             f"{method!r}")


def run_kernel(kernel: integrators.StepperKernel, X0: np.ndarray, P: np.ndarray,
               tgrid: np.ndarray, rtol: float, atol: float, max_steps: int,
               error_estimate: bool, *, threads: int, angle_states: Sequence[int],
               stop: integrators.StopDisk | None = None) -> dict[str, np.ndarray]:
    """Integrate B members on a loaded DOP853 kernel, with their error estimates.

    The one batch run of the compiled kernel: :func:`integrate`, :func:`integrate_batch`
    and each Dask task of :func:`sourceseek.numeric.sweep.sweep` go through it.

    Parameters
    ----------
    kernel : StepperKernel
        From :func:`sourceseek.numeric.integrators.kernel_for` or ``load_kernel``.
    X0 : numpy.ndarray
        Initial states, shape (B, n).
    P : numpy.ndarray
        Parameter vectors, shape (B, m).
    tgrid : numpy.ndarray
        Sample times [s], shape (N,).
    rtol, atol : float
        Tolerances.
    max_steps : int
        Maximum accepted steps between two samples.
    error_estimate : bool
        Also run a reference at the tolerances divided by :data:`ERROR_ESTIMATE_FACTOR`
        (without the stop disk) and compare it with each member that ran to T; one member
        with ``threads > 1`` runs its reference on a second core at the same time.
    threads : int
        Threads of the kernel runs.
    angle_states : sequence of int
        The angle states (the unit of the error, see :func:`error_in_tolerance_units`).
    stop : (float, (float, float)), optional
        A stop disk ``(R [m], (c1, c2) [m])`` checked by
        :func:`sourceseek.numeric.integrators.check_stop_disk`; default None, no stop.

    Returns
    -------
    dict of str to numpy.ndarray
        ``x`` (B, N, n); ``status``, ``t_fail`` [s], ``n_steps``, ``n_rhs``, ``n_rejected``
        (B,); ``x_fail`` (B, n); ``error_estimate`` (in units of the tolerance) and
        ``error_position`` [m], (B,), NaN where not estimated.
    """
    f = ERROR_ESTIMATE_FACTOR
    run_kw = {"stop_radius": None, "stop_center": None} if stop is None else \
        {"stop_radius": stop[0], "stop_center": stop[1]}
    B = X0.shape[0]
    ref_idx = np.arange(B)
    ref = None
    if error_estimate and B == 1 and threads > 1:
        # one member: the reference run on the second core, at the same time
        with ThreadPoolExecutor(max_workers=2) as pool:
            fut = pool.submit(kernel.run, X0, P, tgrid, rtol=rtol / f, atol=atol / f,
                              max_steps=int(max_steps * 10), threads=1)
            res = kernel.run(X0, P, tgrid, rtol=rtol, atol=atol, max_steps=max_steps,
                             threads=1, **run_kw)
            ref = fut.result()
    else:
        res = kernel.run(X0, P, tgrid, rtol=rtol, atol=atol, max_steps=max_steps,
                         threads=threads, **run_kw)
        if error_estimate:
            ref_idx = np.flatnonzero(res.ok)
            ref = kernel.run(X0[ref_idx], P[ref_idx], tgrid, rtol=rtol / f, atol=atol / f,
                             max_steps=int(max_steps * 10), threads=threads)
    e = np.full(B, np.nan)
    ep = np.full(B, np.nan)
    if ref is not None:
        for j, b in enumerate(ref_idx):
            if res.status[b] == 0 and ref.status[j] == 0:
                e[b], ep[b] = error_in_tolerance_units(res.x[b], ref.x[j], rtol, atol,
                                                       angle_states)
    return {"x": res.x, "status": res.status, "t_fail": res.t_fail, "x_fail": res.x_fail,
            "n_steps": res.n_steps, "n_rhs": res.n_rhs, "n_rejected": res.n_rejected,
            "error_estimate": e, "error_position": ep}


_CAUSE_WHY = {
    "blow-up": f"the state exceeded {BLOW_UP_BOUND:g}",
    "nan": "NaN appeared in the right-hand side",
    "step-size-collapse": "the step size collapsed to zero",
    "too-much-work": "the solver took its maximum number of steps between two samples",
    "singularity": "the trajectory reached a singularity of the field",
    "escaped": "the trajectory left the stop disk it was given (a requested stop, not a "
               "failure of the solver)",
}


def _member_error(compiled, out: Mapping[str, Any], b: int, x0: np.ndarray,
                  stop: integrators.StopDisk | None = None) -> IntegrationError:
    """The IntegrationError of failed (or, with `stop`, stopped) member `b` of a result."""
    code = int(out["status"][b])
    if code < 0:  # a failure already described (interpreted fallback)
        return out["errors"][b]
    cause = STATUS.get(code, "solver")
    if cause == "escaped" and stop is not None:
        return _escape_error(out, b, stop)
    why = _CAUSE_WHY.get(cause, "the integrator failed")
    t_fail = float(out["t_fail"][b])
    state = np.asarray(out["x_fail"][b], dtype=float)
    escaped = (np.isfinite(state).all()
               and np.abs(state[:2]).max() > 1e3 * max(1.0, float(np.abs(x0[:2]).max())))
    if escaped and cause in ("step-size-collapse", "too-much-work"):
        cause, why = "blow-up", f"the trajectory escapes to infinity ({why})"
    return IntegrationError(
        f"integration failed after t = {t_fail:.6g} s: {why}; last valid state at "
        f"t = {t_fail:.6g} s: {np.array2string(state, precision=4)}",
        time=t_fail, state=state, cause=cause)


def _escape_error(out: Mapping[str, Any], b: int, stop: integrators.StopDisk) -> IntegrationError:
    """The IntegrationError (cause ``escaped``) of member `b`, stopped beyond the stop disk."""
    R, (c1, c2) = stop
    t = float(out["t_fail"][b])
    x = np.asarray(out["x_fail"][b], dtype=float)
    d = math.hypot(x[0] - c1, x[1] - c2)
    return IntegrationError(
        f"stopped at t = {t:.6g} s: the distance {d:.6g} m to ({c1:g}, {c2:g}) exceeds the "
        f"stop radius {R:g} m; state there: {np.array2string(x, precision=4)}",
        time=t, state=x, cause="escaped")


def _cvodes_members(compiled, X0, P, tgrid, rtol, atol, max_steps, error_estimate) -> dict:
    """The interpreted fallback: CVODES member by member (failures recorded, not raised)."""
    B, n = X0.shape
    N = tgrid.shape[0]
    out: dict[str, Any] = {"x": np.full((B, N, n), np.nan), "status": np.zeros(B, dtype=int),
           "t_fail": np.full(B, np.nan), "x_fail": np.full((B, n), np.nan),
           "n_steps": np.zeros(B, dtype=int), "n_rhs": np.zeros(B, dtype=int),
           "n_rejected": np.zeros(B, dtype=int), "warnings": [], "errors": {},
           "error_estimate": np.full(B, np.nan), "error_position": np.full(B, np.nan)}
    start = _time.perf_counter()
    for b in range(B):
        try:
            X, solver = _casadi_path(compiled, X0[b], P[b], tgrid, "cvodes", rtol, atol,
                                     max_steps)
        except IntegrationError as exc:
            out["status"][b] = -1
            out["errors"][b] = exc
            out["t_fail"][b] = np.nan if exc.time is None else exc.time
            if exc.state is not None:
                out["x_fail"][b] = exc.state
            continue
        out["x"][b] = X
        out["n_steps"][b], out["n_rhs"][b] = solver["n_steps"], solver["n_rhs"]
        if error_estimate:
            est = _casadi_error_estimate(compiled, X0[b], P[b], tgrid, "cvodes", rtol, atol,
                                         max_steps, X)
            out["error_estimate"][b] = est["error_estimate"] or np.nan
            out["error_position"][b] = est["error_estimate_position_m"] or np.nan
    out["solver"] = {"method": "cvodes", "requested_method": "dop853", "rtol": rtol,
                     "atol": atol, "wall_time_s": _time.perf_counter() - start,
                     "compiled": "interpreted"}
    return out


#: Steps per dither period the fixed-step RK4 starts from (then doubled as needed).
RK4_STEPS_PER_PERIOD = 32


#: Steps per dither period below which a fixed step does not resolve the dither (4: the
#: phase advances by at most a quarter turn per step).
MIN_STEPS_PER_PERIOD = 4
#: Steps per dither period an adaptive method takes at the least (a lower bound, for sizing).
ADAPTIVE_STEPS_PER_PERIOD = 8


def check_request_size(compiled, P: np.ndarray, tgrid: np.ndarray, method: str) -> None:
    """Size a request before any work: its steps and its memory, against the budgets.

    Parameters
    ----------
    compiled : CompiledLoop
        The closed loop.
    P : numpy.ndarray
        Parameter vectors, shape (B, n_params).
    tgrid : numpy.ndarray
        Sample times, shape (N,).
    method : str
        A name of :data:`METHODS`.

    Raises
    ------
    ParameterError
        If the request implies more steps or memory than
        :func:`sourceseek.core.limits.check_work` allows, or, for the fixed-step
        ``rk4``, a step that does not resolve the dither (fewer than
        :data:`MIN_STEPS_PER_PERIOD` steps per period).
    """
    B, N = P.shape[0], tgrid.shape[0]
    T = float(tgrid[-1] - tgrid[0])
    w = 0.0
    if compiled.dither_frequency is not None:
        w = max(abs(float(compiled.dither_frequency(P[b]))) for b in range(B))
    periods = T * w / (2 * math.pi)
    if method == "rk4":
        h = T / ((N - 1) * RK4_STEPS_PER_SAMPLE)
        if w > 0 and 2 * math.pi / (w * h) < MIN_STEPS_PER_PERIOD:
            raise ParameterError(
                f"--method rk4: the fixed step {h:.3g} s takes {2 * math.pi / (w * h):.2g} steps "
                f"per dither period (omega0 = {w:g} rad/s), fewer than {MIN_STEPS_PER_PERIOD}: it "
                "cannot resolve the dither; use more --samples, or --method dop853")
        steps = B * (N - 1) * RK4_STEPS_PER_SAMPLE
    elif method == "rk4-fixed":
        steps = B * 3 * max(N - 1, periods * RK4_STEPS_PER_PERIOD)  # n, 2n: at least 3n
    else:
        steps = B * max(N - 1, periods * ADAPTIVE_STEPS_PER_PERIOD)
    values = float(B) * N * (len(compiled.state_names) + 1)
    check_work(f"{B} run(s) of {N} samples over {T:g} s with {method}"
               + (f" at omega0 = {w:g} rad/s" if w else ""), steps=steps, values=values)
#: Sample intervals per call of the compiled RK4 function.
RK4_CHUNK = 64
#: Most steps per sample interval the RK4 step doubling may reach.
RK4_MAX_NSUB = 1 << 14


def _rk4_runner(compiled, X0: np.ndarray, P: np.ndarray, tgrid: np.ndarray,
                threads: int | None, method: str):
    """The toolkit's RK4 on a batch: ``run(nsub) -> X`` (B, N, n), and the warnings.

    :func:`sourceseek.numeric.integrators.rk4_function` over chunks of
    `RK4_CHUNK` sample intervals, mapped over the members on threads;
    compiled, or interpreted (with a warning) when there is no C compiler.
    """
    B, n = X0.shape
    N = tgrid.shape[0]
    dt = float(tgrid[1] - tgrid[0])
    notes: list[str] = []
    interpreted = find_c_compiler() is None
    if interpreted:
        msg = _NO_COMPILER.format(m=method, how="interpreted")
        _warnings.warn(msg, CompilerWarning, stacklevel=5)
        notes.append(msg)
    nthreads = threads or integrators.default_threads()
    ang = list(compiled.angle_states)
    na = len(ang)

    def run(nsub: int) -> np.ndarray:
        F = integrators.rk4_function(compiled, nsub, RK4_CHUNK)
        if not interpreted:
            with _warnings.catch_warnings():
                _warnings.simplefilter("ignore")
                F = compiled_function(F)
        Fb = F.map(B, "thread", nthreads) if B > 1 else F
        X = np.empty((B, N, n))
        X[:, 0, :] = X0
        xw = X0.T.copy()
        turns = np.zeros((na, B))
        for a_i, a in enumerate(ang):
            k = np.floor((xw[a] + math.pi) / (2 * math.pi))
            xw[a] -= 2 * math.pi * k
            turns[a_i] = k
        k0 = 0
        with np.errstate(all="ignore"):
            while k0 < N - 1:
                res = Fb(xw, turns, np.full((1, B), tgrid[k0]), np.full((1, B), dt), P.T)
                xw, turns = np.asarray(res[0]), np.asarray(res[1]).reshape(na, B)
                Y = np.asarray(res[2]).reshape(n, B, RK4_CHUNK) if B > 1 else \
                    np.asarray(res[2]).reshape(n, 1, RK4_CHUNK)
                take = min(RK4_CHUNK, N - 1 - k0)
                X[:, k0 + 1:k0 + 1 + take, :] = np.transpose(Y[:, :, :take], (1, 2, 0))
                k0 += take
        return X

    return run, notes, interpreted


def _rk4_dict(compiled, X: np.ndarray, P: np.ndarray, tgrid: np.ndarray, nsub: int,
              notes: list[str], est: np.ndarray | None) -> dict:
    """The result of an RK4 run with `nsub` steps per sample; failures found at the samples."""
    B = X.shape[0]
    status, t_fail, x_fail = _scan_samples(compiled, X, P, tgrid)
    steps = nsub * (tgrid.shape[0] - 1)
    out = {"x": X, "status": status, "t_fail": t_fail, "x_fail": x_fail,
           "n_steps": np.full(B, steps), "n_rhs": np.full(B, 4 * steps),
           "n_rejected": np.zeros(B, dtype=int), "warnings": notes,
           "error_estimate": np.full(B, np.nan) if est is None else est[:, 0],
           "error_position": np.full(B, np.nan) if est is None else est[:, 1]}
    for b in np.flatnonzero(status != 0):
        out["x"][b, :] = np.nan
    return out


def _rk4(compiled, X0, P, tgrid, rtol, atol, error_estimate, threads) -> dict:
    """The method ``rk4``: `RK4_STEPS_PER_SAMPLE` steps per sample, no error control.

    The error estimate is the difference to the run with the step halved.
    """
    run, notes, interpreted = _rk4_runner(compiled, X0, P, tgrid, threads, "rk4")
    start = _time.perf_counter()
    X = run(RK4_STEPS_PER_SAMPLE)
    est = None
    if error_estimate:
        Xr = run(2 * RK4_STEPS_PER_SAMPLE)
        est = np.array([error_in_tolerance_units(X[b], Xr[b], rtol, atol,
                                                 compiled.angle_states)
                        for b in range(X.shape[0])])
        finite = np.isfinite(X).all(axis=(1, 2)) & np.isfinite(Xr).all(axis=(1, 2))
        est[~finite] = np.nan
    wall = _time.perf_counter() - start
    out = _rk4_dict(compiled, X, P, tgrid, RK4_STEPS_PER_SAMPLE, notes, est)
    out["solver"] = {"method": "rk4", "rtol": rtol, "atol": atol, "wall_time_s": wall,
                     "steps_per_sample": RK4_STEPS_PER_SAMPLE,
                     "compiled": "interpreted" if interpreted else "compiled"}
    if error_estimate:
        out["solver"]["error_reference"] = "rk4 with the step halved"
    return out


def _rk4_fixed(compiled, X0, P, tgrid, rtol, atol, max_steps, error_estimate, threads) -> dict:
    """The method ``rk4-fixed``: the toolkit's RK4 with the step chosen by step doubling.

    Start from `RK4_STEPS_PER_PERIOD` steps per dither period (one step per
    sample when there is no dither); integrate with n and 2n steps per
    sample; Richardson's estimate of the finer run's error is
    ``(x_n - x_2n) / 15``. Double until it is within the tolerance; return
    the finer run.
    """
    B = X0.shape[0]
    dt = float(tgrid[1] - tgrid[0])
    nsub = 1
    if compiled.dither_frequency is not None:
        w = max(abs(float(compiled.dither_frequency(P[b]))) for b in range(B))
        if w > 0:
            per = 2 * math.pi / w
            nsub = max(1, int(math.ceil(dt / per * RK4_STEPS_PER_PERIOD)))
    nsub = 1 << max(0, math.ceil(math.log2(nsub)))
    run, notes, interpreted = _rk4_runner(compiled, X0, P, tgrid, threads, "rk4-fixed")
    start = _time.perf_counter()
    X1 = run(nsub)
    steps = nsub * (tgrid.shape[0] - 1)
    while True:
        X2 = run(2 * nsub)
        steps += 2 * nsub * (tgrid.shape[0] - 1)
        # Richardson: the error of the finer run is about (X1 - X2) / (2^4 - 1)
        est = np.array([error_in_tolerance_units(X2[b] + (X1[b] - X2[b]) / 15.0, X2[b], rtol,
                                                 atol, compiled.angle_states) for b in range(B)])
        finite = np.isfinite(X2).all(axis=(1, 2)) & np.isfinite(X1).all(axis=(1, 2))
        worst = float(np.nanmax(np.where(finite, est[:, 0], np.nan))) if finite.any() else 0.0
        if worst <= 1.0 or 2 * nsub >= RK4_MAX_NSUB or 2 * nsub > max_steps:
            break
        nsub *= 2
        X1 = X2
    nsub *= 2
    if not worst <= 1.0:
        notes.append(f"rk4-fixed: the tolerance is not met at {nsub} steps per sample "
                     f"(estimated error {worst:.3g} times the tolerance)")
    est[~finite] = np.nan
    wall = _time.perf_counter() - start
    out = _rk4_dict(compiled, X2, P, tgrid, nsub, notes, est)
    out["solver"] = {"method": "rk4-fixed", "rtol": rtol, "atol": atol, "wall_time_s": wall,
                     "steps_per_sample": nsub, "total_steps_incl_doubling": int(steps * B),
                     "compiled": "interpreted" if interpreted else "compiled",
                     "error_reference": "step doubling (Richardson, order 4)"}
    return out


def _scan_samples(compiled, X: np.ndarray, P: np.ndarray, tgrid: np.ndarray):
    """Per member: the first bad sample (non-finite, blown up, across a guard)."""
    B, N, n = X.shape
    status = np.zeros(B, dtype=int)
    t_fail = np.full(B, np.nan)
    x_fail = np.full((B, n), np.nan)
    for b in range(B):
        try:
            _check_finite(X[b], tgrid)
            _check_domain(compiled, X[b], P[b], tgrid)
        except IntegrationError as exc:
            status[b] = status_code(exc.cause if exc.cause in STATUS.values() else "blow-up")
            t_fail[b] = exc.time
            x_fail[b] = exc.state
    return status, t_fail, x_fail


# --------------------------------------------------------------------------
# Batches
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Batch:
    """B trajectories of one closed loop on one time grid.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s], shape (N,).
    x : numpy.ndarray
        States, shape (B, N, n); NaN for a failed member.
    ics : numpy.ndarray
        Initial conditions ``(z1_0 [m], z2_0 [m], theta_0 [deg])``, shape (B, 3).
    p : numpy.ndarray
        Parameter vectors, shape (B, m), in :attr:`parameter_names` order.
    parameter_names, state_names : tuple of str
        Orders of ``p`` and of the last axis of ``x``.
    law, field : str
        Control law and field.
    reading : mapping of str to str
        Reading used.
    failures : mapping of int to IntegrationError
        The members that failed, by index, each with time, state and cause.
    error_estimate : numpy.ndarray or None
        Global error estimate per member in units of the tolerance, shape
        (B,) (NaN for a failed member), when requested.
    error_position_m : numpy.ndarray or None
        Position error estimate per member [m], shape (B,).
    solver : mapping
        Method, tolerances, counts per member, wall time [s].
    warnings : tuple of str
        Caveats that travel with the result.
    """

    t: np.ndarray
    x: np.ndarray
    ics: np.ndarray
    p: np.ndarray
    parameter_names: tuple[str, ...]
    state_names: tuple[str, ...]
    law: str
    field: str
    reading: Mapping[str, str]
    failures: Mapping[int, IntegrationError]
    error_estimate: np.ndarray | None = None
    error_position_m: np.ndarray | None = None
    solver: Mapping[str, object] = dataclasses.field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.x.shape[0])

    @property
    def ok(self) -> np.ndarray:
        """Which members succeeded, shape (B,) bool."""
        out = np.ones(len(self), dtype=bool)
        out[list(self.failures)] = False
        return out

    def params(self, i: int) -> dict[str, float]:
        """Parameter values of member `i` by name."""
        return {k: float(v) for k, v in zip(self.parameter_names, self.p[i], strict=True)}

    def trajectory(self, i: int) -> Trajectory:
        """Member `i` as a :class:`Trajectory`.

        Raises
        ------
        IntegrationError
            If member `i` failed (the member's own error).
        """
        if i in self.failures:
            raise self.failures[i]
        solver = dict(self.solver)
        for key in ("n_steps", "n_rhs", "n_rejected"):
            if key in solver:
                solver[key] = int(np.asarray(solver[key])[i])
        if self.error_estimate is not None and self.error_position_m is not None:
            solver["error_estimate"] = _none_if_nan(self.error_estimate[i])
            solver["error_estimate_position_m"] = _none_if_nan(self.error_position_m[i])
        z1, z2, th = (float(v) for v in self.ics[i])
        return Trajectory(t=self.t, x=self.x[i], state_names=self.state_names, law=self.law,
                          field=self.field, params=MappingProxyType(self.params(i)),
                          reading=self.reading, ic=(z1, z2, th),
                          solver=MappingProxyType(solver), warnings=self.warnings)


def broadcast_members(compiled, ics, params) -> tuple[np.ndarray, np.ndarray]:
    """Initial conditions and parameter vectors of a batch, broadcast to B members.

    Parameters
    ----------
    compiled : CompiledLoop
        The loop (parameter order).
    ics : array_like
        ``(z1_0, z2_0, theta_0 [deg])``, shape (3,) or (B, 3).
    params : mapping or sequence of mappings
        Parameter values by name; a value may be a sequence of length B (a
        sweep over it). A sequence of B mappings gives one set per member.

    Returns
    -------
    ics : numpy.ndarray
        Shape (B, 3).
    p : numpy.ndarray
        Shape (B, m).

    Raises
    ------
    ParameterError
        On inconsistent lengths or non-finite values.
    """
    ic = np.atleast_2d(np.asarray(ics, dtype=float))
    if ic.ndim != 2 or ic.shape[1] != 3 or not np.isfinite(ic).all():
        raise ParameterError("initial conditions must be finite rows Z1 Z2 THETA_DEG, "
                             f"shape (B, 3); got shape {np.shape(ics)}")
    if isinstance(params, Mapping):
        arrays = {k: np.ravel(np.asarray(v, dtype=float)) for k, v in params.items()
                  if np.ndim(v) > 0}
        sizes = {a.size for a in arrays.values()} - {1}
        if len(sizes) > 1:
            raise ParameterError(f"swept parameters have different lengths {sorted(sizes)}")
        Bp = sizes.pop() if sizes else 1
        base = {k: (float(arrays[k][0]) if k in arrays else float(v)) for k, v in params.items()}
        P = np.repeat(compiled.parameter_vector(base)[None, :], Bp, axis=0)
        for k, a in arrays.items():
            if k in compiled.parameter_names:
                P[:, compiled.parameter_names.index(k)] = a if a.size > 1 else a[0]
    else:
        P = np.vstack([compiled.parameter_vector(dict(m)) for m in params])
    B = max(ic.shape[0], P.shape[0])
    if ic.shape[0] not in (1, B) or P.shape[0] not in (1, B):
        raise ParameterError(f"{ic.shape[0]} initial conditions and {P.shape[0]} parameter "
                             "sets do not broadcast")
    ic = np.repeat(ic, B, axis=0) if ic.shape[0] == 1 else ic
    P = np.repeat(P, B, axis=0) if P.shape[0] == 1 else P
    if not np.isfinite(P).all():
        raise ParameterError("parameter values must be finite")
    return ic, P


def initial_states(compiled, ics: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Initial states of a batch, shape (B, n), from ``ics`` (B, 3) [m, m, deg] and ``P`` (B, m)."""
    ic = np.asarray(ics, dtype=float).copy()
    ic[:, 2] = np.radians(ic[:, 2])
    B = ic.shape[0]
    X0 = np.asarray(compiled.x0.map(B)(ic.T, np.asarray(P, dtype=float).T), dtype=float)
    return np.ascontiguousarray(X0.reshape(-1, B).T)


def integrate_batch(
    compiled,
    ics,
    params,
    T: float,
    *,
    samples: int = 2000,
    method: str = "dop853",
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = 200_000,
    error_estimate: bool = False,
    threads: int | None = None,
    warnings: Sequence[str] = (),
    stop_radius: float | None = None,
    stop_center: Sequence[float] | np.ndarray | None = None,
) -> Batch:
    """Integrate many initial conditions and/or parameter sets of one closed loop.

    In-process, on compiled code, using every core (``threads``); members
    are independent, so the result does not depend on how the batch is split.
    On request (`stop_radius`, `stop_center`) each member is stopped where it
    leaves a disk about a point: an escape is cut short instead of integrated
    to T.

    Parameters
    ----------
    compiled : CompiledLoop
        From :func:`sourceseek.codegen.generate.compile_closed_loop`.
    ics : array_like
        Initial conditions ``(z1_0 [m], z2_0 [m], theta_0 [deg])``, shape (3,)
        or (B, 3).
    params : mapping or sequence of mappings
        Parameter values by name, a value being a float or a sequence of B
        floats; or B mappings (see :func:`broadcast_members`).
    T : float
        Horizon [s], > 0.
    samples : int
        Number N >= 2 of evenly spaced samples from 0 to T.
    method : {"dop853", "rk4-fixed", "cvodes", "rk4"}
        As :func:`integrate` (cvodes runs member by member).
    rtol, atol : float
        Tolerances.
    max_steps : int
        Maximum number of steps between two samples.
    error_estimate : bool
        Also estimate each member's global error.
    threads : int, optional
        Threads (default: the usable cores, ``$SOURCESEEK_THREADS``).
    warnings : sequence of str
        Caveats to carry in the result.
    stop_radius : float, optional
        Radius R [m], > 0, of the stop disk about `stop_center`. Each member
        is stopped at the first point of its solution (its start or an
        accepted step) whose position (z1, z2) lies farther than R from the
        centre, with the status 6, ``"escaped"``
        (:data:`sourceseek.numeric.integrators.STATUS`): a requested stop,
        not a failure of the solver. Such a member is listed in
        :attr:`Batch.failures` with cause ``"escaped"`` and the time [s] and
        state, shape (n,), of the stop (a member that starts beyond R is
        stopped at t = 0); its samples after that time are NaN, those up to it
        are those of the run without the disk. The test only reads the state:
        the steps up to the stop, and every member that stays in the disk,
        are bit for bit those of the run without it. The error estimate's
        reference runs without the disk and is compared only with members
        that ran to T. The disk is honoured only by the compiled DOP853
        (``method="dop853"`` with a C compiler); any other method, or dop853
        without a C compiler (whose fallback, interpreted CVODES, has no stop),
        raises ParameterError rather than running without the stop. The disk
        is recorded in ``solver["stop"]`` as ``{"radius_m": R, "center":
        [c1, c2]}``. Default None: no stop, the run is unchanged.
    stop_center : sequence of float, optional
        The centre (z1, z2) [m] of the stop disk, shape (2,) (e.g. the
        source); required with `stop_radius`, refused without it.

    Returns
    -------
    Batch
        Failed members are listed in :attr:`Batch.failures` (with time, state
        and cause), and so are the members stopped beyond the stop radius
        (cause ``"escaped"``); the others are kept.

    Raises
    ------
    ParameterError
        On bad settings or members (see :func:`prepare_batch`); on a stop disk
        that is not a positive radius and two finite coordinates
        (:func:`sourceseek.numeric.integrators.check_stop_disk`), or a centre
        without a radius; on a stop disk with a method other than dop853 or
        without a C compiler.
    ValueError
        On a stop disk for a loop whose state z1 or z2 is an angle (see
        :meth:`sourceseek.numeric.integrators.StepperKernel.run`).
    """
    stop = integrators.check_stop_disk(stop_radius, stop_center)
    if stop is not None:
        _check_stop_method(method)
    ic, P, X0, tgrid = prepare_batch(compiled, ics, params, T, samples=samples, rtol=rtol,
                                     atol=atol, method=method)
    B = ic.shape[0]
    if method in _CORE_METHODS:
        out = _fast(compiled, X0, P, tgrid, method, rtol, atol, max_steps, error_estimate,
                    threads, stop)
    else:
        out = _casadi_members(compiled, X0, P, tgrid, rtol, atol, max_steps, error_estimate)
    solver = dict(out["solver"])
    solver.update({"n_steps": out["n_steps"], "n_rhs": out["n_rhs"],
                   "n_rejected": out["n_rejected"], "members": B})
    return batch_result(compiled, tgrid, ic, P, X0, out, solver, error_estimate=error_estimate,
                        warnings=tuple(warnings) + tuple(out["warnings"]), stop=stop)


def prepare_batch(compiled, ics, params, T: float, *, samples: int, rtol: float, atol: float,
                  method: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Check a batch request and lay out its members, before any integration.

    Parameters
    ----------
    compiled : CompiledLoop
        The loop.
    ics : array_like, shape (B, 3) or (3,)
        Initial conditions ``(z1, z2, theta_deg)``.
    params : mapping or sequence of mappings
        Parameter values, shared or one per member.
    T : float
        Horizon [s].
    samples, rtol, atol, method
        As for :func:`integrate_batch`.

    Returns
    -------
    ic : ndarray, shape (B, 3)
    P : ndarray, shape (B, NP)
        The members' initial conditions and parameter vectors.
    X0 : ndarray, shape (B, NX)
        Their initial states.
    tgrid : ndarray, shape (samples,)
        The sample times [s], from 0 to T.

    Raises
    ------
    ParameterError
        On bad settings, members or parameters, or a request beyond the size limits.
    """
    T = check_run_settings(T, samples, rtol, atol, method)
    ic, P = broadcast_members(compiled, ics, params)
    X0 = initial_states(compiled, ic, P)
    tgrid = np.linspace(0.0, T, int(samples))
    check_request_size(compiled, P, tgrid, method)
    return ic, P, X0, tgrid


def check_run_settings(T: float, samples: int, rtol: float, atol: float,
                       method: str | None = None) -> float:
    """Check the horizon, sample count, tolerances (and `method`) of a run; return T as a float.

    Raises
    ------
    ParameterError
        On a non-positive horizon or tolerance, a sample count that is not an integer
        >= 2, or a `method` not in :data:`METHODS`.
    """
    T = check_positive("T (horizon)", T)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ParameterError(f"samples must be an integer >= 2, got {samples!r}")
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    if method is not None and method not in METHODS:
        raise ParameterError(f"unknown integration method {method!r} ({', '.join(METHODS)})")
    return T


def batch_result(compiled, tgrid: np.ndarray, ic: np.ndarray, P: np.ndarray, X0: np.ndarray,
                 out: Mapping[str, Any], solver: dict[str, Any], *, error_estimate: bool,
                 warnings: Sequence[str] = (),
                 stop: integrators.StopDisk | None = None) -> Batch:
    """The :class:`Batch` of the members run from `X0`, failed members described.

    `out` holds the members' results (``x``, ``status``, the failure times and states,
    and with `error_estimate` the estimates ``error_estimate``, ``error_position``).
    With the stop disk `stop` of the run, a member stopped beyond it (status
    ``escaped``) is described as such, and the disk is recorded as ``solver["stop"]``.
    """
    failures = {int(b): _member_error(compiled, out, int(b), X0[b], stop)
                for b in np.flatnonzero(out["status"] != 0)}
    if stop is not None:
        solver = {**solver, "stop": {"radius_m": stop[0], "center": list(stop[1])}}
    return Batch(t=tgrid, x=out["x"], ics=ic, p=P, parameter_names=compiled.parameter_names,
                 state_names=compiled.state_names, law=compiled.law, field=compiled.field_name,
                 reading=compiled.reading, failures=MappingProxyType(failures),
                 error_estimate=out.get("error_estimate") if error_estimate else None,
                 error_position_m=out.get("error_position") if error_estimate else None,
                 solver=MappingProxyType(solver), warnings=tuple(warnings))


def _casadi_members(compiled, X0, P, tgrid, rtol, atol, max_steps, error_estimate):
    """Run CVODES member by member, failures recorded."""
    out = _cvodes_members(compiled, X0, P, tgrid, rtol, atol, max_steps, error_estimate)
    out["solver"].pop("requested_method")
    out["solver"]["compiled"] = "interpreted"
    return out
