"""The averaging error of the ESC loop, measured: full closed loop against averaged models.

For a dither frequency omega0 the averaging error is

    e(omega0) = max over sample times t in [0, T] of || zbar(t) - zhat(t) ||,

where zbar(t) = (omega0 / 2 pi) * integral_t^{t + 2 pi/omega0} z(s) ds is the
moving average of the full closed loop's position over one dither period (the
paper's z_avg with k = 1), computed exactly from the integrals I = int z dt
carried as extra states, and zhat is the position an averaged model predicts
from the same initial condition:

- the paper's averaged system ([1] Appendix, final matrix as printed), in
  physical time, started from (z(0) - z*, cos theta0, sin theta0) with
  theta* = 0 (the only value for which its equations follow);
- the corrected, phase-locked averaged model of
  :func:`sourceseek.symbolic.averaging.phase_locked_model` (``locked1``), started from the
  end of the locking layer, plus the layer's decaying correction (composite
  approximation);
- on request (``models``), the second-order phase-locked model of
  :func:`sourceseek.symbolic.averaging_second_order.second_order_locked_model`
  (``locked2``), derived at the study's parameters (all but omega0 fixed as exact
  rationals in the harmonic balance, its coefficients rounded to doubles at the end;
  the symbolic model at those numbers to rounding, far cheaper). Its error is measured
  through the near-identity map: the model's
  trajectory is mapped back to the loop's position (zbar + R(tau, psi0) + the O(1/omega0)
  periodic terms, plus the matched locking layer to first order in 1/omega0), and the
  same one-period moving average is applied to it as to the full loop, so that
  e = max_t || zbar(t) - zhat_avg(t) || with zhat_avg the model's moving average.

The order p is fitted by least squares to log e = log C - p log omega0. Each
full-loop integration is repeated at a tolerance 100 times tighter; the
difference is reported as the solver error, so that a reported error is an
averaging error, not a solver error.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import sympy as sp

from sourceseek.codegen import generate as codegen
from sourceseek.core.errors import IntegrationError, ParameterError
from sourceseek.core.limits import check_work
from sourceseek.core.params import check_positive
from sourceseek.core.readings import Reading
from sourceseek.numeric.simulate import integrate
from sourceseek.studies.setup import resolve_setup
from sourceseek.symbolic import averaging, model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import Field

__all__ = [
    "ALL_MODELS",
    "DEFAULT_MODELS",
    "DEFAULT_OMEGA0",
    "SWEEP_MODELS",
    "ERROR_DEFINITION",
    "AveragingErrorResult",
    "Runner",
    "averaging_error_sweep",
    "averaging_models",
    "fit_order",
    "fit_order_ci",
    "small_perturbation",
    "tail_evidence",
    "quadratic_coefficients",
]

#: Default sweep: 8 log-spaced dither frequencies from 3 to 300 rad/s.
DEFAULT_OMEGA0 = tuple(float(x) for x in np.round(np.geomspace(3.0, 300.0, 8), 6))
ERROR_DEFINITION = (
    "e(omega0) = max over sample times t in [0, T] of ||zbar(t) - zhat(t)||, with zbar(t) = "
    "(omega0/2pi) * integral from t to t + 2pi/omega0 of z(s) ds (the paper's z_avg with k = 1) "
    "and zhat the position of the averaged model from the same initial condition"
)
#: The averaged models this sweep measures itself, and those it runs by default.
SWEEP_MODELS = ("paper", "locked1", "locked2")
#: Every averaged model: those of the sweep, then the unlocked (k2 a < 1) and the
#: dither-amplitude-a models of :mod:`sourceseek.studies.averaging_regimes`.
ALL_MODELS = (*SWEEP_MODELS, "unlocked", "dither_a")
_REGIME_FUNCTIONS = {"unlocked": "unlocked_error", "dither_a": "dither_a_error"}
DEFAULT_MODELS = ("paper", "locked1")
#: How the second-order model's error is measured (against the full loop's moving average).
LOCKED2_DEFINITION = (
    "through the near-identity map: zhat(t) = zbar2(t) + R(omega0 t, psi0) + (x1_c + R_psi "
    "phi1)(omega0 t, xbar)/omega0 plus the matched locking layer (to first order in "
    "1/omega0), and the same one-period moving average applied to zhat as to the full loop"
)
_SAMPLES_TARGET = 400
#: An error "tends to zero" when, over the tail (the :data:`TAIL_POINTS` highest frequencies),
#: it decreases strictly and the 95% interval of its fitted order lies at or above this.
TAIL_ORDER_MIN = 0.5


@dataclass
class AveragingErrorResult:
    """The averaging-error study for one field, initial condition and parameter set.

    Attributes
    ----------
    omega0 : list of float
        Dither frequencies [rad/s].
    error_paper, error_corrected : list of float or None
        e(omega0) [m] for the paper's averaged system and the corrected model
        (None where the full loop failed or the model does not apply).
    order_paper, order_corrected : float or None
        Fitted p in e ~ omega0^(-p).
    definition : str
        The error definition used.
    solver_error : list of float or None
        max_t ||zbar(t) - zbar_tight(t)|| [m] against a 100x tighter tolerance.
    failures : list of str or None
        Per omega0, why the full loop could not be compared (e.g. it escaped
        to infinity), else None.
    field, ic, T, params, reading : as used
    order_paper_tail, order_corrected_tail : float or None
        The order fitted over the :data:`TAIL_POINTS` highest frequencies only
        (the asymptotic regime).
    verdict_paper, verdict_corrected : str
        Whether the error tends to zero as omega0 grows, by the evidence rule of
        :func:`tail_evidence` (``undetermined`` with the reason otherwise).
    order_paper_ci, order_corrected_ci, order_paper_tail_ci, order_corrected_tail_ci
        The 95% t-intervals [lo, hi] of the fitted orders (None without a fit).
    verdict_paper_reason, verdict_corrected_reason : str
        Why the verdict is what it is.
    tail_paper, tail_corrected : dict
        The tail's evidence (:func:`tail_evidence`).
    small_perturbation : dict
        C Delta / A at the study's inputs, per omega0 (:func:`small_perturbation`).
    models : dict
        The law, reading and parameters each error's averaged model was computed under.
    models_run : list of str
        The models measured (names of :data:`SWEEP_MODELS`).
    model_results : dict
        Per model run: ``errors``, ``order``, ``order_ci``, ``verdict``, ``evidence``
        (:func:`tail_evidence`), ``applies``, ``reason``, ``definition``.
    notes : list of str
        Applicability of each model, and caveats.
    wall_time_s : float
        Time the study took [s].
    """

    omega0: list[float]
    error_paper: list[float | None]
    order_paper: float | None
    error_corrected: list[float | None]
    order_corrected: float | None
    definition: str
    solver_error: list[float | None]
    failures: list[str | None]
    field: str
    ic: list[float]
    T: float
    params: dict[str, float]
    reading: dict[str, str]
    order_paper_tail: float | None = None
    order_corrected_tail: float | None = None
    verdict_paper: str = ""
    verdict_corrected: str = ""
    order_paper_ci: list[float] | None = None
    order_corrected_ci: list[float] | None = None
    order_paper_tail_ci: list[float] | None = None
    order_corrected_tail_ci: list[float] | None = None
    order_paper_residual_rms: float | None = None
    order_corrected_residual_rms: float | None = None
    verdict_paper_reason: str = ""
    verdict_corrected_reason: str = ""
    tail_paper: dict = dataclasses.field(default_factory=dict)
    tail_corrected: dict = dataclasses.field(default_factory=dict)
    small_perturbation: dict = dataclasses.field(default_factory=dict)
    models: dict = dataclasses.field(default_factory=dict)
    # dataclasses.field: the attribute `field` above shadows the name in this class body
    notes: list[str] = dataclasses.field(default_factory=list)
    wall_time_s: float = 0.0
    models_run: list[str] = dataclasses.field(default_factory=list)
    model_results: dict = dataclasses.field(default_factory=dict)
    curves: dict = dataclasses.field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """JSON-ready dictionary (without the curves).

        Besides the fields, ``error_<model>`` and ``order_<model>`` for each model run
        (``locked1`` is the corrected model: the same numbers as ``error_corrected``).
        """
        d = asdict(self)
        d.pop("curves")
        for name in self.models_run:
            mr = self.model_results.get(name, {})
            d.setdefault(f"error_{name}", mr.get("errors"))
            d.setdefault(f"order_{name}", mr.get("order"))
        return d


def fit_order(omega0: Sequence[float], errors: Sequence[float | None]) -> float | None:
    """Least-squares order p of e ~ C omega0^(-p) over the finite, positive errors.

    Parameters
    ----------
    omega0 : sequence of float
        Frequencies.
    errors : sequence of float or None
        Errors (None or non-positive ones are skipped).

    Returns
    -------
    float or None
        p, or None with fewer than 3 usable points.
    """
    fit = fit_order_line(omega0, errors)
    return None if fit is None else fit[0]


def fit_order_line(omega0: Sequence[float],
                   errors: Sequence[float | None]) -> tuple[float, float] | None:
    """The least-squares fit of :func:`fit_order`: ``(p, log C)`` with e ~ C omega0^(-p).

    Returns
    -------
    tuple of float or None
        ``(p, log C)``, or None with fewer than 3 usable points.
    """
    pts = [(w, e) for w, e in zip(omega0, errors, strict=True)
           if e is not None and math.isfinite(e) and e > 0]
    if len(pts) < 3:
        return None
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    slope, intercept = np.polyfit(x, y, 1)
    return float(-slope), float(intercept)


class Runner:
    """Where the studies' integrations run: one by one, or from a batch run beforehand.

    Every integration of this module and of :mod:`sourceseek.studies.averaging_regimes`
    goes through a runner. The default runs each request alone on CasADi's CVODES (the
    studies' historical solver). The validity map (:mod:`sourceseek.studies.averaging_map`)
    integrates the full loops of a whole column of cells as one compiled batch and hands
    them over through :meth:`add`; a request found there is not integrated again (a
    *hit*), any other runs alone with :attr:`method` (a *miss*).

    Parameters
    ----------
    method : str
        Method of the requests run alone (``cvodes`` or ``dop853``, see
        :func:`sourceseek.numeric.simulate.integrate`).
    """

    def __init__(self, method: str = "cvodes"):
        self.method = method
        self._runs: dict = {}
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(compiled, ic, params: Mapping[str, float], T: float, samples: int, rtol: float,
            atol: float) -> tuple:
        """The identity of one request (the compiled loop, start, parameters, grid, tolerances)."""
        p = tuple(float(x) for x in compiled.parameter_vector(params))
        return (id(compiled), tuple(float(x) for x in ic), p, float(T), int(samples),
                float(rtol), float(atol))

    def add(self, key: tuple, result) -> None:
        """Store the trajectory (or the :class:`IntegrationError`) of request `key`."""
        self._runs[key] = result

    def __call__(self, compiled, ic, params: Mapping[str, float], T: float, *, samples: int,
                 rtol: float, atol: float, max_steps: int = 200_000, method: str | None = None):
        """Integrate one request, or return its stored result (a stored failure is raised)."""
        key = self.key(compiled, ic, params, T, samples, rtol, atol)
        if key in self._runs:
            self.hits += 1
            res = self._runs.pop(key)
            if isinstance(res, IntegrationError):
                raise res
            return res
        self.misses += 1
        return integrate(compiled, ic, params, T, samples=samples, rtol=rtol, atol=atol,
                         max_steps=max_steps, method=method or self.method)


def _runner(runner: Runner | None) -> Runner:
    return Runner() if runner is None else runner


#: A tail verdict needs at least this many frequencies with a finite error in its tail: with
#: 4 points the least-squares slope keeps 2 degrees of freedom for its t-interval.
TAIL_MIN_POINTS = 4
#: The tail: the TAIL_MIN_POINTS highest frequencies with a finite, positive error.
TAIL_POINTS = TAIL_MIN_POINTS
#: Level of the t-interval on a fitted order.
CI_LEVEL = 0.95
#: The averaging treats C Delta / A as small (A the dither amplitude of the sensor model);
#: above this the first-order terms it drops are no longer below about 10% of those it keeps.
SMALL_PERTURBATION_MAX = 0.1


def _usable(omega0, errors):
    return sorted([(float(w), float(e)) for w, e in zip(omega0, errors, strict=True)
                   if e is not None and math.isfinite(e) and e > 0])


def fit_order_ci(omega0: Sequence[float], errors: Sequence[float | None],
                 level: float = CI_LEVEL) -> dict | None:
    """The fit of :func:`fit_order` with its t-interval and the scatter of the log-log fit.

    Returns
    -------
    dict or None
        ``order``, ``ci`` ([lo, hi] of the ``level`` t-interval on the slope, None with
        fewer than 3 points), ``residual_rms`` (root mean square of the residuals of
        log e, natural log), ``n``; None with fewer than 3 usable points.
    """
    from scipy import stats

    pts = _usable(omega0, errors)
    if len(pts) < 3:
        return None
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    slope, intercept = np.polyfit(x, y, 1)
    res = y - (slope * x + intercept)
    n = len(pts)
    sxx = float(np.sum((x - x.mean()) ** 2))
    s2 = float(np.sum(res ** 2)) / (n - 2)
    half = float(stats.t.ppf(0.5 + level / 2, n - 2)) * math.sqrt(s2 / sxx) if sxx > 0 else math.inf
    p = float(-slope)
    return {"order": p, "ci": [p - half, p + half], "level": level,
            "residual_rms": float(math.sqrt(np.mean(res ** 2))), "n": n}


def tail_order(omega0: Sequence[float], errors: Sequence[float | None]) -> float | None:
    """The order fitted over the :data:`TAIL_POINTS` highest frequencies with a finite error."""
    pts = _usable(omega0, errors)[-TAIL_POINTS:]
    return fit_order([p[0] for p in pts], [p[1] for p in pts])


def tail_evidence(omega0: Sequence[float], errors: Sequence[float | None]) -> dict:
    """The tail verdict and its evidence.

    The rule: "tends to zero" needs at least :data:`TAIL_MIN_POINTS` frequencies in the
    tail, a strictly decreasing tail, and the whole :data:`CI_LEVEL` t-interval of the tail
    order at or above :data:`TAIL_ORDER_MIN`; "does not tend to zero" needs the same number
    of points, a monotone tail, and the whole interval below it. Anything else is
    ``undetermined``, with the reason.

    Returns
    -------
    dict
        ``verdict`` (the sentence), ``word`` (``tends to zero``, ``does not tend to zero``,
        ``undetermined`` or ``not measured``), ``reason``, ``order``, ``ci``,
        ``residual_rms``, ``n_tail``, ``monotone``, ``omega0_range``.
    """
    allpts = _usable(omega0, errors)
    pts = allpts[-TAIL_POINTS:]
    out: dict[str, Any] = {"word": "not measured", "reason": "", "order": None, "ci": None,
           "residual_rms": None, "n_tail": len(pts), "monotone": None,
           "min_points": TAIL_MIN_POINTS, "omega0_range": None}
    if not pts:
        out["reason"] = "no frequency with a finite, positive error"
        out["verdict"] = f"not measured: {out['reason']}"
        return out
    out["omega0_range"] = [pts[0][0], pts[-1][0]]
    tail = [e for _, e in pts]
    dec = all(b < a for a, b in zip(tail, tail[1:], strict=False))
    inc = all(b > a for a, b in zip(tail, tail[1:], strict=False))
    out["monotone"] = "decreasing" if dec and len(tail) > 1 else (
        "increasing" if inc and len(tail) > 1 else "no")
    fit = fit_order_ci([p[0] for p in pts], tail)
    if fit is not None:
        out.update(order=fit["order"], ci=fit["ci"], residual_rms=fit["residual_rms"])
    lo, hi = pts[0][0], pts[-1][0]
    if len(pts) < TAIL_MIN_POINTS:
        out["word"] = "undetermined"
        out["reason"] = (f"only {len(pts)} frequencies with a finite error; the tail needs at "
                         f"least {TAIL_MIN_POINTS}")
    elif fit is None:
        out["word"] = "undetermined"
        out["reason"] = "the log-log fit of the tail is degenerate"
    elif out["monotone"] == "no":
        out["word"] = "undetermined"
        out["reason"] = (f"the tail is not monotone (log-log residual rms "
                         f"{fit['residual_rms']:.3g})")
    elif fit["ci"][0] >= TAIL_ORDER_MIN and dec:
        out["word"] = "tends to zero"
        out["reason"] = (f"{len(pts)} points, strictly decreasing, {CI_LEVEL:.0%} interval "
                         f"of the order >= {TAIL_ORDER_MIN}")
    elif fit["ci"][1] < TAIL_ORDER_MIN:
        out["word"] = "does not tend to zero"
        out["reason"] = (f"{len(pts)} points, monotone, {CI_LEVEL:.0%} interval of the "
                         f"order below {TAIL_ORDER_MIN}")
    else:
        out["word"] = "undetermined"
        out["reason"] = (f"the {CI_LEVEL:.0%} interval of the order contains "
                         f"{TAIL_ORDER_MIN}")
    if fit is not None:
        e_hi = pts[-1][1]
        out["verdict"] = (f"{out['word']}: order {fit['order']:.3g} "
                          f"({CI_LEVEL:.0%} CI [{fit['ci'][0]:.3g}, {fit['ci'][1]:.3g}], "
                          f"log-log residual rms {fit['residual_rms']:.2g}) over the "
                          f"{len(pts)} frequencies in [{lo:g}, {hi:g}] rad/s, e = {e_hi:.3g} m "
                          f"at {hi:g} rad/s ({out['reason']})")
    else:
        out["verdict"] = f"{out['word']}: {out['reason']}"
    return out


def verdict(omega0: Sequence[float], errors: Sequence[float | None]) -> str:
    """Say whether the error tends to zero, by the rule of :func:`tail_evidence`."""
    return tail_evidence(omega0, errors)["verdict"]


def small_perturbation(fld: Field, ic: Sequence[float], params: Mapping[str, float],
                       reading: Reading, omegas: Sequence[float]) -> dict:
    """The study's small-perturbation parameter eps = C Delta / A at its inputs.

    C = max(C_z1, C_z2); A the dither amplitude of the sensor model (a omega0 as printed,
    a under ``dither_amplitude = a``); Delta the scale of the washout output: |J(z0)|,
    its value at t = 0, under ``washout_init = rest``; |J(z*) - J(z0)|, the rise of J the
    climb to the maximizer z* passes through the washout, under ``steady`` (|J(z0)| when
    the maximizer is not known).
    """
    sub = {S.z1: ic[0], S.z2: ic[1], **dict(fld.parameters)}
    J0 = float(fld.J.subs(sub))
    if reading.washout_init == "rest" or fld.maximizer is None:
        delta, how = abs(J0), "|J(z0)| (the washout output at t = 0)"
    else:
        Js = float(fld.J.subs({S.z1: fld.maximizer[0], S.z2: fld.maximizer[1],
                               **dict(fld.parameters)}))
        delta, how = abs(Js - J0), "|J(z*) - J(z0)| (the rise of J from the start to the source)"
    C = max(float(params["C_z1"]), float(params["C_z2"]))
    amp = [float(params["a"]) * w if reading.dither_amplitude == "a_omega0"
           else float(params["a"]) for w in omegas]
    eps = [C * delta / A for A in amp]
    return {"quantity": "C*Delta/A", "C": C, "Delta": delta, "Delta_definition": how,
            "A": "a*omega0" if reading.dither_amplitude == "a_omega0" else "a",
            "eps": eps, "threshold": SMALL_PERTURBATION_MAX,
            "small": all(e <= SMALL_PERTURBATION_MAX for e in eps)}


def quadratic_coefficients(fld: Field) -> dict[str, float] | None:
    """(c1, c2, z1*, z2*, J*) when J = J* - c1 (z1 - z1*)^2 - c2 (z2 - z2*)^2, else None.

    Parameters
    ----------
    fld : Field
        A potential.

    Returns
    -------
    dict or None
    """
    if not fld.is_quadratic:
        return None
    P = sp.Poly(sp.expand(fld.J), S.z1, S.z2)
    co = {m: float(c) for m, c in zip(P.monoms(), P.coeffs(), strict=True)}
    if co.get((1, 1), 0.0) != 0.0:
        return None
    c1 = -co.get((2, 0), 0.0)
    c2 = -co.get((0, 2), 0.0)
    if c1 <= 0 or c2 <= 0:
        return None
    z1s = co.get((1, 0), 0.0) / (2 * c1)
    z2s = co.get((0, 1), 0.0) / (2 * c2)
    Js = co.get((0, 0), 0.0) + c1 * z1s**2 + c2 * z2s**2
    return {"c1": c1, "c2": c2, "z1_star": z1s, "z2_star": z2s, "J_star": Js}


def _paper_loop(fld: Field, coeffs: Mapping[str, float]) -> model.ClosedLoop:
    """The printed averaged system in physical time as a ClosedLoop (states zt1a, zt2a, z5, z6)."""
    sysd = averaging.paper_averaged_system()
    sub = {S.c1: coeffs["c1"], S.c2: coeffs["c2"]}
    rhs = tuple(sp.expand(S.omega0 * f).subs(sub) for f in sysd.rhs)
    return model.ClosedLoop(
        name="esc_paper_average", law="esc", states=sysd.states, rhs=rhs, time=None,
        parameters=(S.k1, S.k2, S.a, S.h, S.C_z1, S.C_z2, S.omega0), field=fld,
        reading=Reading().resolved("esc"), signals={"J": sp.Integer(0)},
        initial_state=(model.Z10 - coeffs["z1_star"], model.Z20 - coeffs["z2_star"],
                       sp.cos(model.THETA0), sp.sin(model.THETA0)),
        labels=("Appendix",))


def _grid(T: float, omega0: float) -> tuple[float, int, int]:
    """Sample spacing dt = P/m, m samples per period, K + 1 sample times in [0, T]."""
    P = 2 * math.pi / omega0
    m = max(1, round(P / (T / _SAMPLES_TARGET)))
    dt = P / m
    K = int(math.floor(T / dt + 1e-9))
    return dt, m, K


def full_loop_request(T: float, omega0: float, rtol: float, atol: float) -> dict:
    """The full-loop integration the sweep asks for at `omega0`: horizon, samples, tolerances."""
    dt, m, K = _grid(T, omega0)
    return {"T": (K + m) * dt, "samples": K + m + 1, "rtol": rtol, "atol": atol,
            "max_steps": 1_000_000}


def full_loop(setup) -> Any:
    """The compiled full closed loop of the sweep (with the position integrals I1, I2)."""
    return codegen.compile_closed_loop(averaging.with_position_integrals(setup.loop))


def _full_average(compiled, ic, params, T, *, omega0, rtol, atol, runner=None):
    dt, m, K = _grid(T, omega0)
    tr = _runner(runner)(compiled, ic, params, **full_loop_request(T, omega0, rtol, atol))
    i1 = tr.state_names.index("I1")
    I = tr.x[:, i1:i1 + 2]
    zbar = (I[m:m + K + 1] - I[:K + 1]) / (m * dt)
    return tr.t[:K + 1], zbar, tr


_MEMO: dict = {}


def averaging_error_sweep(
    field: str | Field = "quadratic",
    ic: Sequence[float] = (-7.0, 6.0, 90.0),
    *,
    omega0: Sequence[float] = DEFAULT_OMEGA0,
    T: float = 30.0,
    params: str | None = None,
    set_values: Mapping[str, float] | None = None,
    reading: Reading | Mapping[str, str] | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    keep_curves: bool = False,
    models: Sequence[str] = DEFAULT_MODELS,
    runner: Runner | None = None,
) -> AveragingErrorResult:
    """Measure the averaging error of the paper's and the corrected averaged models.

    Parameters
    ----------
    field : str or Field
        Potential (default: the quadratic map of Sec. V).
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])`` (default: the first initial
        condition of the ESC simulations of Sec. V).
    omega0 : sequence of float
        Dither frequencies [rad/s], > 0.
    T : float
        Horizon [s] of the comparison.
    params : str, optional
        Parameter set (default: the paper's ESC set for the field).
    set_values : mapping, optional
        Parameter overrides (``omega0`` is overridden by the sweep).
    reading : Reading or mapping, optional
        ESC reading (default: the paper's).
    rtol, atol : float
        Tolerances of the full-loop integration (the check runs at 1/100).
    keep_curves : bool
        Keep zbar and the predictions per omega0 in ``result.curves`` (for plots).
    models : sequence of str
        Which of :data:`SWEEP_MODELS` to measure (default: the paper's and the first-order
        locked model, ``locked1``, whose numbers are ``error_corrected``). ``locked2`` adds
        the second-order locked model, measured as :data:`LOCKED2_DEFINITION` says. The
        paper's and the first-order model's keys are filled in any case.
    runner : Runner, optional
        Where the integrations run (default: each alone on CVODES); the validity map
        passes one holding its batched full loops. With a runner the result is not
        memoized.

    Returns
    -------
    AveragingErrorResult
        Results are memoized per process by their arguments (for a field given
        by name), so sections of the report that ask for the same study share
        one computation; a copy is returned.
    """
    models = _check_models(models)
    key = None
    if isinstance(field, str) and runner is None:
        rd_items = tuple(sorted((reading.to_dict() if isinstance(reading, Reading)
                                 else dict(reading or {})).items()))
        key = (field, tuple(float(x) for x in ic), tuple(float(w) for w in omega0), float(T),
               params, tuple(sorted(dict(set_values or {}).items())), rd_items, rtol, atol,
               keep_curves, models)
        if key in _MEMO:
            return copy.deepcopy(_MEMO[key])
    res = _sweep(field, ic, omega0=omega0, T=T, params=params, set_values=set_values,
                 reading=reading, rtol=rtol, atol=atol, keep_curves=keep_curves, models=models,
                 runner=runner)
    if key is not None:
        _MEMO[key] = copy.deepcopy(res)
    return res


def _check_models(models: Sequence[str]) -> tuple[str, ...]:
    if isinstance(models, str):
        models = (models,)
    out = []
    for m in models:
        if m not in SWEEP_MODELS:
            raise ParameterError(f"unknown averaged model {m!r} for this sweep (known: "
                                 f"{', '.join(SWEEP_MODELS)})")
        if m not in out:
            out.append(m)
    return tuple(out)


def _sweep(field, ic, *, omega0, T, params, set_values, reading, rtol, atol, keep_curves,
           models=DEFAULT_MODELS, runner=None):
    start = time.perf_counter()
    run = _runner(runner)
    T = check_positive("T (horizon)", T)
    omegas = [check_positive("omega0", w) for w in omega0]
    if not omegas:
        raise ParameterError("at least one omega0 is needed")
    # sized before any work: the samples of each full loop (two runs, with the states
    # and the position integrals) and the steps its dither needs over the horizon
    samples = sum(sum(_grid(T, w)[1:]) + 1 for w in omegas)
    check_work(f"{len(omegas)} omega0 up to {max(omegas):g} rad/s over {T:g} s",
               steps=2 * sum(T * w / (2 * math.pi) * 8 + _grid(T, w)[2] for w in omegas),
               values=2 * samples * 8)
    setup = resolve_setup("esc", field, params=params, set_values=set_values, reading=reading)
    fld, rd = setup.field, setup.reading
    full = full_loop(setup)
    base = dict(setup.params.values)
    notes: list[str] = list(setup.warnings)
    d_min = getattr(fld, "d_min", None)
    if d_min is not None:
        d0 = math.hypot(ic[0] - fld.center[0], ic[1] - fld.center[1])
        if d0 < d_min:
            notes.append(f"the start is {d0:.3g} m from the field's center, inside the "
                         f"d_min = {d_min:g} m disk where the field is not defined (its "
                         f"active region: {fld.active_region})")
    inside: list[float] = []
    coeffs = quadratic_coefficients(fld)
    paper = codegen.compile_closed_loop(_paper_loop(fld, coeffs)) if coeffs else None
    if paper is None:
        notes.append("the paper's averaged system is defined for J = J* - c1 (z1-z1*)^2 - "
                     "c2 (z2-z2*)^2 only: no error_paper for this field")
    corrected = layer = pl = None
    try:
        pl = averaging.phase_locked_model(fld, rd)
    except ValueError as exc:
        notes.append(f"corrected model not applicable: {exc}")
    if pl is not None:
        orbit = pl.locked_orbit(base)
        if not orbit["locks"]:
            notes.append(f"corrected model not applicable: |beta| = {abs(orbit['beta']):.3g} <= 1 "
                         "(k2 a <= 1: the heading does not phase-lock to the dither)")
            pl = None
        else:
            corrected = codegen.compile_closed_loop(pl.loop())
            layer = codegen.compile_closed_loop(averaging.initial_layer_loop(pl))
            kappa = orbit["kappa"]
    l2 = None
    l2_reason = ""
    if "locked2" in models:
        if pl is None:
            l2_reason = "the first-order locked model does not apply (see the notes)"
        else:
            try:
                l2 = _locked2_for(fld, rd, base)
            except ValueError as exc:
                l2_reason = str(exc)
        if l2 is None:
            notes.append(f"second-order locked model not applicable: {l2_reason}")
    el2: list[float | None] = []
    ep, ec, se, fails = [], [], [], []
    curves = {}
    for w in omegas:
        vals = dict(base, omega0=w)
        try:
            t, zbar, tr = _full_average(full, ic, vals, T, omega0=w, rtol=rtol, atol=atol,
                                        runner=run)
            _, zbar_t, _ = _full_average(full, ic, vals, T, omega0=w, rtol=rtol / 100,
                                          atol=atol / 100, runner=run)
        except IntegrationError as exc:
            ep.append(None)
            ec.append(None)
            el2.append(None)
            se.append(None)
            fails.append(f"full closed loop failed: {exc}")
            continue
        fails.append(None)
        if d_min is not None:
            dist = np.hypot(tr.x[:, 0] - fld.center[0], tr.x[:, 1] - fld.center[1])
            if float(np.min(dist)) < d_min:
                inside.append(w)
        se.append(float(np.max(np.linalg.norm(zbar - zbar_t, axis=1))))
        curve = {"t": t, "zbar": zbar}
        if paper is not None:
            zp = run(paper, ic, vals, float(t[-1]) if len(t) > 1 else T,
                     samples=len(t), rtol=1e-11, atol=1e-13).x[:, :2]
            zp = zp + np.array([coeffs["z1_star"], coeffs["z2_star"]])
            ep.append(float(np.max(np.linalg.norm(zbar - zp, axis=1))))
            curve["paper"] = zp
        else:
            ep.append(None)
        if pl is not None:
            zc = _corrected_prediction(corrected, layer, ic, vals, t, omega0=w, kappa=kappa,
                                       run=run)
            ec.append(float(np.max(np.linalg.norm(zbar - zc, axis=1))))
            curve["corrected"] = zc
        else:
            ec.append(None)
        if l2 is not None:
            z2 = l2.prediction(ic, vals, t, omega0=w, kappa=kappa, run=run)
            el2.append(float(np.max(np.linalg.norm(zbar - z2, axis=1))))
            curve["locked2"] = z2
        else:
            el2.append(None)
        if keep_curves:
            curves[w] = curve
    for w, s, e1, e2, e3 in zip(omegas, se, ep, ec, el2 or [None] * len(omegas), strict=True):
        if s is not None and e3 is not None and s > 1e-2 * e3:
            notes.append(f"omega0 = {w:g}: solver error {s:.2g} m is not small against the "
                         f"second-order model's averaging error {e3:.2g} m")
        worst = max([x for x in (e1, e2) if x is not None], default=None)
        if s is not None and worst is not None and s > 1e-2 * worst:
            notes.append(f"omega0 = {w:g}: solver error {s:.2g} m is not small against the "
                         f"averaging error {worst:.2g} m")
    if inside:
        notes.append(f"the full loop enters the d_min = {d_min:g} m disk about the field's "
                     f"center, where the field is not defined, at {len(inside)} of "
                     f"{len(omegas)} omega0 (from {min(inside):g} to {max(inside):g} rad/s): "
                     "its errors there compare models with a loop outside the field's domain")
    try:
        sp_info = small_perturbation(fld, ic, base, rd, omegas)
    except (TypeError, ValueError, ZeroDivisionError) as exc:
        sp_info = {}
        notes.append(f"the small-perturbation parameter C*Delta/A could not be evaluated at "
                     f"the study's inputs ({exc}): the averaging's assumption is unchecked")
    if sp_info and not sp_info["small"]:
        bad = [w for w, e in zip(omegas, sp_info["eps"], strict=True)
               if e > SMALL_PERTURBATION_MAX]
        notes.append(
            f"the averaging's small-perturbation assumption fails at the study's inputs: "
            f"C*Delta/A = {max(sp_info['eps']):.3g} (max) > {SMALL_PERTURBATION_MAX:g} at "
            f"{len(bad)} of {len(omegas)} omega0 (from {min(bad):g} to {max(bad):g} rad/s), "
            f"with C = max(C_z1, C_z2) = {sp_info['C']:g}, Delta = {sp_info['Delta_definition']}"
            f" = {sp_info['Delta']:.3g}, A = {sp_info['A']}")
    fits = {k: fit_order_ci(omegas, v) for k, v in (("paper", ep), ("corrected", ec))}
    tails = {k: tail_evidence(omegas, v) for k, v in (("paper", ep), ("corrected", ec))}
    tail_fits = {k: fit_order_ci([p[0] for p in _usable(omegas, v)[-TAIL_POINTS:]],
                                 [p[1] for p in _usable(omegas, v)[-TAIL_POINTS:]])
                 for k, v in (("paper", ep), ("corrected", ec))}
    pvals = {k: float(v) for k, v in base.items() if k != "omega0"}
    models_info = {
        "paper": {"model": "the paper's averaged system (Appendix, as printed), physical time",
                  "law": "esc (averaged)", "reading": None,
                  "reading_note": "the printed system has no reading; it is started with "
                                  "theta* = 0, the only value for which its equations follow",
                  "params": pvals} if coeffs else None,
        "corrected": {"model": "corrected phase-locked averaged model plus the locking layer",
                      "law": "esc (averaged)", "reading": rd.to_dict(),
                      "params": pvals} if pl is not None else None,
        "full_loop": {"law": "esc", "reading": rd.to_dict(), "params": pvals},
    }
    if "locked2" in models:
        models_info["locked2"] = ({"model": "second-order phase-locked averaged model plus the "
                                            "locking layer to first order in 1/omega0",
                                   "law": "esc (averaged)", "reading": rd.to_dict(),
                                   "params": pvals, "definition": LOCKED2_DEFINITION,
                                   "derivation": "harmonic balance at these parameters (all "
                                                 "but omega0 fixed, as exact rationals), "
                                                 "coefficients rounded to doubles"}
                                  if l2 is not None else None)
    series = {"paper": (ep, coeffs is not None, "" if coeffs else
                        "defined for J = J* - c1 (z1-z1*)^2 - c2 (z2-z2*)^2 only"),
              "locked1": (ec, pl is not None, "" if pl is not None else
                          "; ".join(n for n in notes if n.startswith("corrected model"))),
              "locked2": (el2, l2 is not None, l2_reason)}
    model_results = {}
    for name in models:
        errs, applies, why = series[name]
        if name == "locked2" and not el2:
            errs = [None] * len(omegas)
        fit = fit_order_ci(omegas, errs)
        ev = tail_evidence(omegas, errs)
        model_results[name] = {
            "errors": list(errs), "order": fit_order(omegas, errs),
            "order_ci": fit["ci"] if fit else None, "verdict": ev["verdict"],
            "evidence": ev, "applies": applies, "reason": why,
            "definition": LOCKED2_DEFINITION if name == "locked2" else ERROR_DEFINITION}
    return AveragingErrorResult(
        omega0=omegas,
        error_paper=ep,
        order_paper=fit_order(omegas, ep),
        error_corrected=ec,
        order_corrected=fit_order(omegas, ec),
        order_paper_tail=tail_order(omegas, ep),
        order_corrected_tail=tail_order(omegas, ec),
        verdict_paper=tails["paper"]["verdict"],
        verdict_corrected=tails["corrected"]["verdict"],
        order_paper_ci=fits["paper"]["ci"] if fits["paper"] else None,
        order_corrected_ci=fits["corrected"]["ci"] if fits["corrected"] else None,
        order_paper_tail_ci=tail_fits["paper"]["ci"] if tail_fits["paper"] else None,
        order_corrected_tail_ci=tail_fits["corrected"]["ci"] if tail_fits["corrected"] else None,
        order_paper_residual_rms=fits["paper"]["residual_rms"] if fits["paper"] else None,
        order_corrected_residual_rms=(fits["corrected"]["residual_rms"]
                                      if fits["corrected"] else None),
        verdict_paper_reason=tails["paper"]["reason"],
        verdict_corrected_reason=tails["corrected"]["reason"],
        tail_paper=tails["paper"],
        tail_corrected=tails["corrected"],
        small_perturbation=sp_info,
        models=models_info,
        models_run=list(models),
        model_results=model_results,
        definition=ERROR_DEFINITION,
        solver_error=se,
        failures=fails,
        field=fld.name if fld.name != "expr" else sp.sstr(fld.J),
        ic=[float(x) for x in ic],
        T=T,
        params={k: float(v) for k, v in base.items() if k != "omega0"},
        reading=rd.to_dict(),
        notes=notes,
        wall_time_s=time.perf_counter() - start,
        curves=curves,
    )


def field_key(fld: Field) -> tuple:
    """A hashable identity of a field: name, expression and parameter values."""
    return (fld.name, sp.srepr(fld.expr),
            tuple(sorted((str(k), float(v)) for k, v in dict(fld.parameters).items())))


_L2_CACHE: dict = {}


def _locked2_for(fld: Field, rd: Reading, values: Mapping[str, float]) -> _Locked2:
    """The compiled second-order model of (`fld`, `rd`) at the parameters `values`.

    All but omega0 are fixed in its derivation; built once per process and parameter set.
    """
    from sourceseek.symbolic import averaging_second_order as A2

    fixed = A2.fixed_values(fld, values)
    key = (field_key(fld), tuple(sorted(rd.to_dict().items())), fixed)
    if key not in _L2_CACHE:
        _L2_CACHE[key] = _Locked2(fld, rd, fixed)
    return _L2_CACHE[key]


class _Locked2:
    """The compiled second-order locked model: outer loop, layer loop, matching functions.

    The outer model is derived with the parameters `fixed` (all but omega0) as numbers
    (:func:`~sourceseek.symbolic.averaging_second_order.second_order_locked_model`,
    ``values``): a run at other values is refused.
    """

    def __init__(self, fld: Field, rd: Reading, fixed: tuple[tuple[str, float], ...]):
        from sourceseek.symbolic import averaging_second_order as A2

        m2 = A2.second_order_locked_model(fld, rd, values=dict(fixed))
        self.fixed = dict(fixed)
        self.outer = codegen.compile_closed_loop(m2.loop())
        self.layer = codegen.compile_closed_loop(m2.layer_loop())
        mf = m2.matching_functions()
        self.args = mf["args"]
        self.F1 = codegen.numpy_function(list(mf["F1"]), mf["args"])
        self.x1 = codegen.numpy_function(list(mf["x1"]), mf["args"])
        self.mean_lift = codegen.numpy_function(list(mf["mean_lift"]), mf["args"])

    def prediction(self, ic, vals, t, *, omega0, kappa, run=None) -> np.ndarray:
        """The model's one-period moving average of the position on the sample times `t`.

        The composite approximation to first order in 1/omega0 beyond the first-order
        model: the outer solution's moving average (its position integrals, through the
        near-identity map) plus the layer's moving average minus the common part, with the
        outer initial state matched to the layer, xbar(0) = x_inf + K / omega0.
        """
        other = [n for n, v in self.fixed.items() if n in vals and float(vals[n]) != v]
        if other:
            raise ValueError(f"the second-order model was derived at other values of "
                             f"{', '.join(other)}")
        dt = float(t[1] - t[0]) if len(t) > 1 else 2 * math.pi / omega0
        m = max(1, round(2 * math.pi / omega0 / dt))
        dtau = 2 * math.pi / m
        n_layer = m * (int(math.ceil((60.0 / kappa) / (2 * math.pi))) + 2)
        run = _runner(run)
        lt = run(self.layer, ic, vals, n_layer * dtau, samples=n_layer + 1, rtol=1e-12,
                 atol=1e-13)
        p = self.layer.parameter_vector(vals)
        tau_end = float(lt.t[-1])
        x_inf = lt.x[-1, 1:4]
        Y1_end = lt.x[-1, 5:8]
        F1 = np.array(self.F1(tau_end, *x_inf, *p), dtype=float)
        x1_end = np.array(self.x1(tau_end, *x_inf, *p), dtype=float)
        K = Y1_end - tau_end * F1 - x1_end
        x0 = x_inf + K / omega0
        K_t = len(t) - 1
        out = run(self.outer, ic, dict(vals, zbar1_0=float(x0[0]), zbar2_0=float(x0[1]),
                                       etabar_0=float(x0[2])),
                  (K_t + m) * dt, samples=K_t + m + 1, rtol=1e-11, atol=1e-13,
                  max_steps=1_000_000)
        i1 = out.state_names.index("I1")
        I = out.x[:, i1:i1 + 2]
        zbar = (I[m:m + K_t + 1] - I[:K_t + 1]) / (m * dt)
        # the layer's moving average minus the common part's, where the layer still acts
        Q0, Q1 = lt.x[:, 8:10], lt.x[:, 10:12]
        n_corr = n_layer - m + 1
        lbar = ((Q0[m:m + n_corr] - Q0[:n_corr])
                + (Q1[m:m + n_corr] - Q1[:n_corr]) / omega0) / (2 * math.pi)
        taus = lt.t[:n_corr]
        mean_lift = np.array(self.mean_lift(0.0, *x_inf, *p), dtype=float)
        common = (x_inf[:2][None, :]
                  + (K[:2][None, :] + (taus[:, None] + math.pi) * F1[:2][None, :]
                     + mean_lift[None, :]) / omega0)
        k = min(len(t), n_corr)
        zbar[:k] += lbar[:k] - common[:k]
        return zbar


def resolve_models(models: Sequence[str] | str | None) -> tuple[str, ...]:
    """The model names asked for: ``all`` is every one of :data:`ALL_MODELS`.

    Raises
    ------
    ParameterError
        For an unknown name.
    """
    if models is None:
        return DEFAULT_MODELS
    if isinstance(models, str):
        models = (models,)
    out: list[str] = []
    for m in models:
        names = ALL_MODELS if m == "all" else (m,)
        for n in names:
            if n not in ALL_MODELS:
                raise ParameterError(f"unknown averaged model {n!r} (known: "
                                     f"{', '.join(ALL_MODELS)}, all)")
            if n not in out:
                out.append(n)
    return tuple(out)


def averaging_models(
    field: str | Field = "quadratic",
    ic: Sequence[float] = (-7.0, 6.0, 90.0),
    *,
    models: Sequence[str] | str | None = None,
    omega0: Sequence[float] | None = None,
    T: float = 30.0,
    params: str | None = None,
    set_values: Mapping[str, float] | None = None,
    reading: Reading | Mapping[str, str] | None = None,
    keep_curves: bool = False,
    runner: Runner | None = None,
) -> AveragingErrorResult:
    """The averaging error of each averaged model asked for, against the full loop.

    Runs :func:`averaging_error_sweep` (the paper's and the first-order locked models in
    any case, the second-order one if asked), then, for ``unlocked`` and ``dither_a``, the
    functions of :mod:`sourceseek.studies.averaging_regimes` (their own horizons and
    error definitions, recorded with their results). Each model's results land in
    ``model_results[name]`` and, in :meth:`AveragingErrorResult.to_dict`, as
    ``error_<name>`` and ``order_<name>``.

    Parameters
    ----------
    models : sequence of str or str, optional
        Names of :data:`ALL_MODELS`, or ``all`` (default: :data:`DEFAULT_MODELS`).
    runner : Runner, optional
        Where every integration runs (see :class:`Runner`; default: each alone on CVODES).
    Others
        As :func:`averaging_error_sweep` (omega0 default: :data:`DEFAULT_OMEGA0`).

    Returns
    -------
    AveragingErrorResult

    Raises
    ------
    ParameterError
        For an unknown model, or a model whose module is not available.
    """
    names = resolve_models(models)
    res = averaging_error_sweep(field, ic, omega0=omega0 or DEFAULT_OMEGA0, T=T, params=params,
                                set_values=set_values, reading=reading, keep_curves=keep_curves,
                                models=tuple(n for n in names if n in SWEEP_MODELS)
                                or DEFAULT_MODELS, runner=runner)
    for name in names:
        if name in SWEEP_MODELS:
            continue
        fn = _regime_function(name)
        kw: dict[str, Any] = {"T": T, "params": params, "set_values": set_values,
                              "reading": reading}
        if runner is not None:
            kw["runner"] = runner
        if omega0 is not None:
            kw["omega0"] = omega0
        mr = fn(field, ic, **kw)
        d = mr.to_dict()
        d.setdefault("errors", list(mr.errors))
        d.setdefault("order", mr.order)
        res.model_results[name] = d
        res.models_run.append(name)
        if not mr.applies:
            res.notes.append(f"{name} model not applicable: {mr.reason}")
    return res


def _regime_function(name: str):
    """The function of :mod:`sourceseek.studies.averaging_regimes` measuring model `name`."""
    import importlib

    fname = _REGIME_FUNCTIONS[name]
    try:
        mod = importlib.import_module("sourceseek.studies.averaging_regimes")
        return getattr(mod, fname)
    except (ImportError, AttributeError):
        raise ParameterError(f"the {name} model is not available: "
                             f"sourceseek.studies.averaging_regimes.{fname} is missing") from None


def _corrected_prediction(corrected, layer, ic, vals, t, *, omega0, kappa,
                          run=None) -> np.ndarray:
    """Composite prediction: the outer averaged solution plus the locking layer's correction.

    The layer runs in tau = omega0 t on a grid aligned with the sample times
    (step 2 pi / m), with quadratures Q of the leading-order position, so the
    layer's period average is (Q(tau + 2pi) - Q(tau)) / 2pi exactly.
    """
    dt = float(t[1] - t[0]) if len(t) > 1 else 2 * math.pi / omega0
    m = max(1, round(2 * math.pi / omega0 / dt))
    dtau = 2 * math.pi / m
    # the layer runs for 60 locking times (kappa: the model's locking rate, per unit of tau)
    n_layer = m * (int(math.ceil((60.0 / kappa) / (2 * math.pi))) + 2)
    run = _runner(run)
    lt = run(layer, ic, vals, n_layer * dtau, samples=n_layer + 1, rtol=1e-12, atol=1e-13)
    c_inf = lt.x[-1, 1:3]
    Q = lt.x[:, 3:5]
    n_corr = n_layer - m + 1
    lbar = (Q[m:m + n_corr] - Q[:n_corr]) / (2 * math.pi)
    corr = np.zeros((len(t), 2))
    k = min(len(t), n_corr)
    corr[:k] = lbar[:k] - c_inf
    # outer solution from the layer's end state
    outer = run(corrected, ic, dict(vals, zbar1_0=float(c_inf[0]), zbar2_0=float(c_inf[1])),
                float(t[-1]), samples=len(t), rtol=1e-11, atol=1e-13)
    return outer.x[:, :2] + corr
