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
  :func:`sourceseek.symbolic.averaging.phase_locked_model`, started from the end of the
  locking layer, plus the layer's decaying correction (composite
  approximation).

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
    "DEFAULT_OMEGA0",
    "ERROR_DEFINITION",
    "AveragingErrorResult",
    "averaging_error_sweep",
    "fit_order",
    "quadratic_coefficients",
]

#: Default sweep: 8 log-spaced dither frequencies from 3 to 300 rad/s.
DEFAULT_OMEGA0 = tuple(float(x) for x in np.round(np.geomspace(3.0, 300.0, 8), 6))
ERROR_DEFINITION = (
    "e(omega0) = max over sample times t in [0, T] of ||zbar(t) - zhat(t)||, with zbar(t) = "
    "(omega0/2pi) * integral from t to t + 2pi/omega0 of z(s) ds (the paper's z_avg with k = 1) "
    "and zhat the position of the averaged model from the same initial condition"
)
_SAMPLES_TARGET = 400
#: An error "tends to zero" when, over the three highest frequencies, it decreases strictly and
#: its fitted order is at least this.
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
        The order fitted over the three highest frequencies only (the
        asymptotic regime).
    verdict_paper, verdict_corrected : str
        Whether the error tends to zero as omega0 grows, decided from the tail
        order: it does when the tail order is at least :data:`TAIL_ORDER_MIN`.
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
    # dataclasses.field: the attribute `field` above shadows the name in this class body
    notes: list[str] = dataclasses.field(default_factory=list)
    wall_time_s: float = 0.0
    curves: dict = dataclasses.field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """JSON-ready dictionary (without the curves)."""
        d = asdict(self)
        d.pop("curves")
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


def tail_order(omega0: Sequence[float], errors: Sequence[float | None]) -> float | None:
    """The order fitted over the three highest frequencies with a finite error."""
    pts = sorted([(w, e) for w, e in zip(omega0, errors, strict=True)
                  if e is not None and math.isfinite(e) and e > 0])[-3:]
    return fit_order([p[0] for p in pts], [p[1] for p in pts])


def verdict(omega0: Sequence[float], errors: Sequence[float | None]) -> str:
    """Say whether the error tends to zero: a strictly decreasing tail of order >= 0.5."""
    p = tail_order(omega0, errors)
    pts = sorted([(w, e) for w, e in zip(omega0, errors, strict=True)
                  if e is not None and math.isfinite(e) and e > 0])
    if p is None or len(pts) < 3:
        return "not measured"
    w_hi, e_hi = pts[-1]
    lo = pts[-3][0]
    tail = [e for _, e in pts[-3:]]
    decreasing = all(b < a for a, b in zip(tail, tail[1:], strict=False))
    word = "tends to zero" if (p >= TAIL_ORDER_MIN and decreasing) else "does not tend to zero"
    return (f"{word}: order {p:.3g} over omega0 in [{lo:g}, {w_hi:g}] rad/s, "
            f"e = {e_hi:.3g} m at {w_hi:g} rad/s")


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


def _full_average(compiled, ic, params, T, *, omega0, rtol, atol):
    dt, m, K = _grid(T, omega0)
    tr = integrate(compiled, ic, params, (K + m) * dt, samples=K + m + 1, rtol=rtol, atol=atol,
                   max_steps=1_000_000, method="cvodes")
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

    Returns
    -------
    AveragingErrorResult
        Results are memoized per process by their arguments (for a field given
        by name), so sections of the report that ask for the same study share
        one computation; a copy is returned.
    """
    key = None
    if isinstance(field, str):
        rd_items = tuple(sorted((reading.to_dict() if isinstance(reading, Reading)
                                 else dict(reading or {})).items()))
        key = (field, tuple(float(x) for x in ic), tuple(float(w) for w in omega0), float(T),
               params, tuple(sorted(dict(set_values or {}).items())), rd_items, rtol, atol,
               keep_curves)
        if key in _MEMO:
            return copy.deepcopy(_MEMO[key])
    res = _sweep(field, ic, omega0=omega0, T=T, params=params, set_values=set_values,
                 reading=reading, rtol=rtol, atol=atol, keep_curves=keep_curves)
    if key is not None:
        _MEMO[key] = copy.deepcopy(res)
    return res


def _sweep(field, ic, *, omega0, T, params, set_values, reading, rtol, atol, keep_curves):
    start = time.perf_counter()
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
    full = codegen.compile_closed_loop(averaging.with_position_integrals(setup.loop))
    base = dict(setup.params.values)
    notes: list[str] = list(setup.warnings)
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
    ep, ec, se, fails = [], [], [], []
    curves = {}
    for w in omegas:
        vals = dict(base, omega0=w)
        try:
            t, zbar, tr = _full_average(full, ic, vals, T, omega0=w, rtol=rtol, atol=atol)
            _, zbar_t, _ = _full_average(full, ic, vals, T, omega0=w, rtol=rtol / 100,
                                          atol=atol / 100)
        except IntegrationError as exc:
            ep.append(None)
            ec.append(None)
            se.append(None)
            fails.append(f"full closed loop failed: {exc}")
            continue
        fails.append(None)
        se.append(float(np.max(np.linalg.norm(zbar - zbar_t, axis=1))))
        curve = {"t": t, "zbar": zbar}
        if paper is not None:
            zp = integrate(paper, ic, vals, float(t[-1]) if len(t) > 1 else T,
                           samples=len(t), rtol=1e-11, atol=1e-13, method="cvodes").x[:, :2]
            zp = zp + np.array([coeffs["z1_star"], coeffs["z2_star"]])
            ep.append(float(np.max(np.linalg.norm(zbar - zp, axis=1))))
            curve["paper"] = zp
        else:
            ep.append(None)
        if pl is not None:
            zc = _corrected_prediction(corrected, layer, ic, vals, t, omega0=w, kappa=kappa)
            ec.append(float(np.max(np.linalg.norm(zbar - zc, axis=1))))
            curve["corrected"] = zc
        else:
            ec.append(None)
        if keep_curves:
            curves[w] = curve
    for w, s, e1, e2 in zip(omegas, se, ep, ec, strict=True):
        worst = max([x for x in (e1, e2) if x is not None], default=None)
        if s is not None and worst is not None and s > 1e-2 * worst:
            notes.append(f"omega0 = {w:g}: solver error {s:.2g} m is not small against the "
                         f"averaging error {worst:.2g} m")
    return AveragingErrorResult(
        omega0=omegas,
        error_paper=ep,
        order_paper=fit_order(omegas, ep),
        error_corrected=ec,
        order_corrected=fit_order(omegas, ec),
        order_paper_tail=tail_order(omegas, ep),
        order_corrected_tail=tail_order(omegas, ec),
        verdict_paper=verdict(omegas, ep),
        verdict_corrected=verdict(omegas, ec),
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


def _corrected_prediction(corrected, layer, ic, vals, t, *, omega0, kappa) -> np.ndarray:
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
    lt = integrate(layer, ic, vals, n_layer * dtau, samples=n_layer + 1, rtol=1e-12, atol=1e-13,
                   method="cvodes")
    c_inf = lt.x[-1, 1:3]
    Q = lt.x[:, 3:5]
    n_corr = n_layer - m + 1
    lbar = (Q[m:m + n_corr] - Q[:n_corr]) / (2 * math.pi)
    corr = np.zeros((len(t), 2))
    k = min(len(t), n_corr)
    corr[:k] = lbar[:k] - c_inf
    # outer solution from the layer's end state
    outer = integrate(corrected, ic, dict(vals, zbar1_0=float(c_inf[0]), zbar2_0=float(c_inf[1])),
                      float(t[-1]), samples=len(t), rtol=1e-11, atol=1e-13, method="cvodes")
    return outer.x[:, :2] + corr
