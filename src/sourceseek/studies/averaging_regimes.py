"""Averaging error of the unlocked and dither-amplitude-a models, measured against the full loop.

Two models of :mod:`sourceseek.symbolic.averaging_regimes` are compared with the
full ESC closed loop ([1] eq:ESC_control_laws with the washout of the Appendix),
integrated by the compiled integrators of :mod:`sourceseek.numeric.simulate`:

* **unlocked** (dither amplitude a*omega0, |k2 a| < 1). The error is measured
  *through the near-identity map*: the full loop's center zbar(t) = z(t) -
  zeta(omega0 t, theta(t)) (an exact function of the loop's state) is averaged
  over one dither period, exactly, from its integral carried as extra states,
  and compared with the same one-period average of the model's zbar:
  ``e = max_t ||MA[zbar_full](t) - MA[zbar_model](t)||``. Also reported: the
  pointwise ``max_t ||zbar_full - zbar_model||`` and today's definition (the
  one-period average of z against the model's zbar), which cannot tend to zero
  here: the heading drifts against the dither, so the term (k1/k2) v(theta) of
  zeta is not removed by a one-period average.
  Domain: |k2 a| < 1, non-resonant nu = sqrt(1 - (k2 a)^2), polynomial J,
  omega0 nu >> 1.
* **dither_a** (dither amplitude a). The second-order (Lie-bracket) average,
  on horizons proportional to omega0 (``T_i = T omega0_i / min(omega0)``), with
  the error measured against the one-period average of z as in
  :mod:`sourceseek.studies.averaging_error`: ``e = max_t ||MA[z](t) -
  z_model(t)||``. Domain: dither amplitude a, any smooth J, omega0 large
  against k2 a, k2 C |Delta| and k1 C |grad J|.

The order p of e ~ omega0^-p and the verdict use the rule of
:func:`sourceseek.studies.averaging_error.tail_evidence`. Each full-loop run is
repeated at a tolerance 100 times tighter; the difference is the solver error.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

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
from sourceseek.studies.averaging_error import (
    DEFAULT_OMEGA0,
    Runner,
    fit_order_ci,
    small_perturbation,
    tail_evidence,
)
from sourceseek.studies.setup import resolve_setup
from sourceseek.symbolic import averaging_regimes as AR
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.model import ClosedLoop

__all__ = [
    "ModelError",
    "dither_a_error",
    "near_one_study",
    "orbit_average_check",
    "resonance_check",
    "unlocked_error",
]

#: Samples per horizon aimed at (as in the averaging-error study).
_SAMPLES_TARGET = 400
#: Largest Fourier index j of psi's motion kept in the resonance check: the coefficients
#: decay like |r|^j, and terms below this weight are ignored.
RESONANCE_WEIGHT_MIN = 1e-6


@dataclass
class ModelError:
    """One averaged model's error against the full loop, over omega0.

    Attributes
    ----------
    model : str
        ``"unlocked"`` or ``"dither_a"``.
    omega0 : list of float
        Dither frequencies [rad/s].
    errors : list of float or None
        e(omega0) [m] (None where a run failed or the model does not apply).
    horizons : list of float
        The horizon T used at each omega0 [s].
    order : float or None
        Fitted order p of e ~ omega0^-p over the tail (rule of ``tail_evidence``).
    order_ci : tuple of float or None
        Its 95% t-interval.
    verdict : str
        ``tends to zero``, ``does not tend to zero`` or ``undetermined`` (or ``not
        measured``), with the evidence sentence in ``evidence["tail"]["verdict"]``.
    evidence : dict
        The tail evidence, the fit over all points, the solver errors, the other
        error definitions, monotonicity, and the checks of the model's assumptions.
    applies : bool
        Whether the model's regime holds at these inputs.
    reason : str
        Why not, when it does not (or the caveats when it does).
    """

    model: str
    omega0: list[float]
    errors: list[float | None]
    horizons: list[float]
    order: float | None
    order_ci: tuple[float, float] | None
    verdict: str
    evidence: dict
    applies: bool
    reason: str

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        d = asdict(self)
        d["order_ci"] = list(self.order_ci) if self.order_ci is not None else None
        return d


def _grid(T: float, omega0: float) -> tuple[float, int, int]:
    """Sample spacing dt = P/m (m samples per dither period P) and K + 1 samples in [0, T]."""
    P = 2 * math.pi / omega0
    m = max(1, round(P / (T / _SAMPLES_TARGET)))
    dt = P / m
    return dt, m, int(math.floor(T / dt + 1e-9))


def _reading(reading, default: Reading) -> Reading:
    if reading is None:
        return default
    if isinstance(reading, Reading):
        return reading
    return Reading(**dict(reading))


def _with_integrals(loop: ClosedLoop, exprs: Sequence[sp.Expr], names: Sequence[str]
                    ) -> ClosedLoop:
    """`loop` with extra states whose rates are `exprs` (integrals, starting at 0)."""
    syms = sp.symbols(" ".join(names), real=True)
    syms = (syms,) if isinstance(syms, sp.Symbol) else tuple(syms)
    return ClosedLoop(
        name=loop.name + "_int_" + "_".join(names), law=loop.law,
        states=(*loop.states, *syms), rhs=(*loop.rhs, *exprs), time=loop.time,
        parameters=loop.parameters, field=loop.field, reading=loop.reading,
        signals=dict(loop.signals), initial_state=(*loop.initial_state,
                                                   *([sp.Integer(0)] * len(syms))),
        labels=loop.labels)


def _moving_average(I: np.ndarray, m: int, K: int, dt: float) -> np.ndarray:
    return (I[m:m + K + 1] - I[:K + 1]) / (m * dt)


def _finish(model: str, omegas, errors, horizons, evidence, applies, reason) -> ModelError:
    tail = tail_evidence(omegas, errors)
    fit = fit_order_ci(omegas, errors)
    ev = dict(evidence)
    ev["tail"] = tail
    ev["fit_all"] = fit
    finite = [e for e in errors if e is not None]
    ev["monotone_decreasing_all"] = (len(finite) == len(errors) and len(errors) > 1 and all(
        b < a for a, b in zip(errors, errors[1:], strict=False)))
    ci = tuple(tail["ci"]) if tail.get("ci") else None
    return ModelError(model=model, omega0=list(omegas), errors=list(errors),
                      horizons=list(horizons), order=tail.get("order"), order_ci=ci,
                      verdict=tail["word"], evidence=ev, applies=applies, reason=reason)


# --------------------------------------------------------------------------------------
# the unlocked model
# --------------------------------------------------------------------------------------


def resonance_check(nu_value: float, K: int, q: float, *, j_max: int | None = None) -> dict:
    """The non-resonance condition nu != k/j (1 <= k <= K), with its smallest divisors.

    Parameters
    ----------
    nu_value : float
        Mean rate of psi per unit of tau, sqrt(1 - (k2 a)^2).
    K : int
        Highest harmonic of tau in the averaged integrands.
    q : float
        |r| = (1 - nu)/|beta|: the decay ratio of the Fourier coefficients of psi's motion.
    j_max : int, optional
        Highest j examined (default: where q^j falls below :data:`RESONANCE_WEIGHT_MIN`).

    Returns
    -------
    dict
        ``min_divisor`` = min |k - j nu|, at ``(k, j)``, with its weight q^|j - k| (the size of
        the coefficient it divides, relative), ``worst_ratio`` = max weight/divisor,
        ``resonant`` (a divisor below 1e-9), ``condition`` (text).
    """
    if j_max is None:
        j_max = (max(K + 2, int(math.ceil(math.log(RESONANCE_WEIGHT_MIN) / math.log(q))) + K)
                 if 0 < q < 1 else K + 2)
    best, worst = None, None
    for k in range(1, K + 1):
        for j in range(1, j_max + 1):
            d = abs(k - j * nu_value)
            wgt = q ** abs(j - k) if q > 0 else float(j == k)
            if best is None or d < best[0]:
                best = (d, k, j, wgt)
            ratio = wgt / d if d > 0 else math.inf
            if worst is None or ratio > worst[0]:
                worst = (ratio, k, j, d)
    assert best is not None and worst is not None
    return {"nu": nu_value, "K": K, "q": q, "j_max": j_max, "min_divisor": best[0],
            "at": [best[1], best[2]], "weight_at_min": best[3],
            "worst_ratio": worst[0], "worst_at": [worst[1], worst[2]],
            "worst_divisor": worst[3], "resonant": best[0] < 1e-9,
            "condition": f"nu != k/j for 1 <= k <= {K}, 1 <= j <= {j_max}"}


def orbit_average_check(um: AR.UnlockedModel, values: Mapping[str, float],
                        zbar: Sequence[float], eta: float, *, periods: int = 200) -> dict:
    """Time average of the center rate along the unperturbed (tau, psi) orbit vs the model.

    Integrates dpsi/dtau = beta sin psi - 1 over `periods` periods of psi, evaluates the
    exact center rate with Delta = J(zbar + zeta) - eta along it and averages over time;
    the model's right-hand side is the torus average. Their difference checks that the
    orbit's time average is the torus average at these parameters (non-resonance).

    Returns
    -------
    dict
        ``orbit_mean``, ``model``, ``difference`` (max abs), ``relative``.
    """
    from scipy.integrate import solve_ivp

    psub = {S.parameter_symbol(k): float(v) for k, v in values.items()
            if k in S.PARAMETER_NAMES}
    psub.update({s: float(v) for s, v in um.field.parameters.items()})
    b = float(um.beta.subs(psub))
    nu_v = math.sqrt(1 - b * b)
    Tpsi = 2 * math.pi / nu_v
    Send = periods * Tpsi
    n = int(periods * 400)
    s_grid = np.linspace(0.0, Send, n + 1)
    sol = solve_ivp(lambda s, y: [b * math.sin(y[0]) - 1.0], (0.0, Send), [0.3], t_eval=s_grid,
                    rtol=1e-11, atol=1e-12, method="DOP853")
    ps = sol.y[0]
    th = s_grid + ps
    zsym = [z.subs(S.t, AR.tau / S.omega0).subs(S.theta, AR._TH).subs(psub) for z in um.zeta]
    zsym = [sp.simplify(z) for z in zsym]
    Delta_e = um.field.expr.subs(psub).subs({S.z1: float(zbar[0]) + zsym[0],
                                             S.z2: float(zbar[1]) + zsym[1]},
                                            simultaneous=True) - float(eta)
    rates = [r.subs(psub).subs(AR.D, Delta_e) for r in um.center_rate]
    f = codegen.numpy_function(rates, [AR.tau, AR._TH])
    vals = np.array([np.broadcast_to(x, s_grid.shape) for x in f(s_grid, th)])
    # trapezoid mean over the window
    mean = np.trapezoid(vals, s_grid, axis=1) / Send
    rhs = [float(x.subs(psub).subs({AR.zb1: zbar[0], AR.zb2: zbar[1], AR.etab: eta}))
           for x in um.rhs[:2]]
    diff = float(np.max(np.abs(mean - np.array(rhs))))
    scale = float(np.max(np.abs(rhs))) or 1.0
    return {"orbit_mean": mean.tolist(), "model": rhs, "difference": diff,
            "relative": diff / scale, "periods": periods, "zbar": list(map(float, zbar)),
            "eta": float(eta)}


def unlocked_full_loop(setup, um: AR.UnlockedModel):
    """The compiled full loop of :func:`unlocked_error`, with the center's integrals.

    The extra states are Ic1, Ic2 (the center zbar = z - zeta) and I1, I2 (the position).
    """
    cz = um.center_of()
    return codegen.compile_closed_loop(_with_integrals(
        setup.loop, [cz[0], cz[1], S.z1, S.z2], ["Ic1", "Ic2", "I1", "I2"]))


def dither_a_full_loop(setup):
    """The compiled full loop of :func:`dither_a_error` (with the position integrals I1, I2)."""
    return codegen.compile_closed_loop(_with_integrals(setup.loop, [S.z1, S.z2], ["I1", "I2"]))


def full_loop_request(T: float, omega0: float, rtol: float, atol: float,
                      max_steps: int = 1_000_000) -> dict:
    """The full-loop integration of these studies at `omega0` over `T`: horizon, samples."""
    dt, m, K = _grid(T, omega0)
    n = K + m
    return {"T": n * dt, "samples": n + 1, "rtol": rtol, "atol": atol, "max_steps": max_steps}


def dither_a_horizons(T: float, omegas: Sequence[float]) -> list[float]:
    """The horizons of :func:`dither_a_error`: T omega0 / min(omega0) (a fixed slow time)."""
    wmin = min(omegas)
    return [T * w / wmin for w in omegas]


def _sweep_inputs(T, omega0) -> tuple[float, list[float]]:
    """The horizon and the dither frequencies of a sweep, checked (each positive, one at least)."""
    T = check_positive("T (horizon)", T)
    omegas = [check_positive("omega0", w) for w in omega0]
    if not omegas:
        raise ParameterError("at least one omega0 is needed")
    return T, omegas


def unlocked_error(field="quadratic", ic=(-7.0, 6.0, 90.0), *, omega0=DEFAULT_OMEGA0,
                   T=30.0, params=None, set_values=None, reading=None,
                   rtol: float = 1e-9, atol: float = 1e-11,
                   keep_curves: bool = False, runner: Runner | None = None) -> ModelError:
    """The unlocked model's averaging error over omega0 (measured through the near-identity map).

    Parameters
    ----------
    field : str or Field
        Potential (any field the toolkit accepts; the model needs a polynomial one).
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``.
    omega0 : sequence of float
        Dither frequencies [rad/s].
    T : float
        Horizon [s].
    params : str, optional
        Parameter set (default: the paper's ESC set for the field).
    set_values : mapping, optional
        Overrides, e.g. ``{"k2": 3.0}`` (k2 a = 0.6 on the Sec. V set).
    reading : Reading or mapping, optional
        ESC reading (default: the paper's).
    rtol, atol : float
        Full-loop tolerances (the check runs at 1/100).
    keep_curves : bool
        Keep the curves in ``evidence["curves"]`` (arrays; not JSON).
    runner : Runner, optional
        Where the integrations run (:class:`~sourceseek.studies.averaging_error.Runner`;
        default: each alone on CVODES).

    Returns
    -------
    ModelError
    """
    start = time.perf_counter()
    run = Runner() if runner is None else runner
    T, omegas = _sweep_inputs(T, omega0)
    rd0 = _reading(reading, Reading())
    check_work(f"{len(omegas)} omega0 up to {max(omegas):g} rad/s over {T:g} s",
               steps=2 * sum(T * w / (2 * math.pi) * 8 + _grid(T, w)[2] for w in omegas),
               values=2 * sum(sum(_grid(T, w)[1:]) + 1 for w in omegas) * 10)
    setup = resolve_setup("esc", field, params=params, set_values=set_values, reading=rd0)
    fld, rd = setup.field, setup.reading
    base = dict(setup.params.values)
    horizons = [T] * len(omegas)
    none = [None] * len(omegas)
    evidence: dict = {"definition": (
        "e = max_t ||MA[zbar_full](t) - MA[zbar_model](t)||: zbar_full = z - zeta(omega0 t, "
        "theta) (the near-identity map, an exact function of the loop's state), MA the "
        "one-period moving average (exact, from integrals carried as states)"),
        "reading": rd.to_dict(), "params": {k: float(v) for k, v in base.items()
                                            if k != "omega0"},
        "field": fld.name, "ic": [float(x) for x in ic], "warnings": list(setup.warnings)}
    if rd.dither_amplitude != "a_omega0":
        return _finish("unlocked", omegas, none, horizons, evidence, False,
                       "the unlocked model is for dither amplitude a*omega0 (reading "
                       "dither_amplitude=a_omega0); under dither_amplitude=a use dither_a")
    try:
        um = AR.unlocked_model(fld, rd)
    except ValueError as exc:
        return _finish("unlocked", omegas, none, horizons, evidence, False,
                       f"unlocked model not derived: {exc}")
    psub = {S.parameter_symbol(k): float(v) for k, v in base.items() if k in S.PARAMETER_NAMES}
    b = float(um.beta.subs(psub))
    evidence["beta"] = b
    evidence["k2a"] = float(base["k2"]) * float(base["a"])
    if abs(b) >= 1:
        return _finish("unlocked", omegas, none, horizons, evidence, False,
                       f"|beta| = |k2 a| = {abs(b):.3g} >= 1: the heading phase-locks to the "
                       "dither (use the locked models)")
    nu_v = math.sqrt(1 - b * b)
    q = (1 - nu_v) / abs(b) if b != 0 else 0.0
    res = resonance_check(nu_v, um.harmonics, q)
    evidence.update(nu=nu_v, heading_drift_rate_per_omega0=1 - nu_v,
                    gain_factor_nu_over_1_plus_nu=nu_v / (1 + nu_v), resonance=res)
    reasons = []
    if res["resonant"]:
        reasons.append(f"nu = {nu_v:.6g} is resonant (k/j = {res['at'][0]}/{res['at'][1]})")
    # the assumption omega0 nu >> 1 and the size of the perturbation
    evidence["omega0_nu"] = [w * nu_v for w in omegas]
    try:
        sp_info = small_perturbation(fld, ic, base, rd, omegas)
    except (TypeError, ValueError, ZeroDivisionError):
        sp_info = {}
    evidence["small_perturbation"] = sp_info
    if sp_info:
        # psi' = beta sin psi - 1 + W1/omega0 with |W1| <= k2 C |Delta|: against 1 - |beta|
        margin = [float(base["k2"]) * sp_info["C"] * sp_info["Delta"] / w / (1 - abs(b))
                  for w in omegas]
        evidence["perturbation_over_margin"] = margin
        big = [w for w, x in zip(omegas, margin, strict=True) if x > 1]
        if big:
            reasons.append(f"the perturbation k2 C Delta/omega0 exceeds the margin 1 - |k2 a| = "
                           f"{1 - abs(b):.3g} of psi's rate at {len(big)} of {len(omegas)} "
                           f"frequencies (up to {max(big):g} rad/s; Delta = "
                           f"{sp_info['Delta_definition']})")
    slow = [w for w in omegas if w * nu_v < 10]
    if slow:
        reasons.append(f"omega0 nu < 10 at {len(slow)} of {len(omegas)} frequencies (up to "
                       f"{max(slow):g} rad/s): psi's period is not short there")
    try:
        zm0 = [float(x.subs(psub).subs({S.t: 0, S.theta: math.radians(ic[2])}))
               for x in um.zeta]
        z0b = [ic[0] - zm0[0], ic[1] - zm0[1]]
        eta0 = 0.0 if rd.washout_init == "rest" else float(fld.J.subs({S.z1: ic[0],
                                                                       S.z2: ic[1]}))
        evidence["orbit_average"] = orbit_average_check(um, base, z0b, eta0, periods=60)
    except (ValueError, TypeError) as exc:
        evidence["orbit_average"] = {"error": str(exc)}
    full = unlocked_full_loop(setup, um)
    mod = _unlocked_model_loop(um)
    errs: list[float | None] = []
    pointwise: list[float | None] = []
    today: list[float | None] = []
    solver: list[float | None] = []
    fails: list[str | None] = []
    curves = {}
    for w in omegas:
        vals = dict(base, omega0=w)
        dt, m, K = _grid(T, w)
        n = K + m
        try:
            runs = [run(full, ic, vals, **full_loop_request(T, w, r, at_))
                    for r, at_ in ((rtol, atol), (rtol / 100, atol / 100))]
        except IntegrationError as exc:
            errs.append(None)
            pointwise.append(None)
            today.append(None)
            solver.append(None)
            fails.append(f"full closed loop failed: {exc}")
            continue
        mt = run(mod, ic, vals, n * dt, samples=n + 1, rtol=1e-11, atol=1e-13)
        names = runs[0].state_names
        ic1, i1 = names.index("Ic1"), names.index("I1")
        out = []
        for tr in runs:
            X = tr.x
            zc_ma = _moving_average(X[:, ic1:ic1 + 2], m, K, dt)
            z_ma = _moving_average(X[:, i1:i1 + 2], m, K, dt)
            zc = (np.column_stack([X[:, 0], X[:, 1]])
                  - np.column_stack(_zeta_numeric(um, {**psub, S.omega0: w}, tr.t,
                                                   X[:, 2])))[:K + 1]
            out.append((zc_ma, z_ma, zc))
        im = mt.state_names.index("Im1")
        zm_ma = _moving_average(mt.x[:, im:im + 2], m, K, dt)
        zm = mt.x[:K + 1, :2]
        zc_ma, z_ma, zc = out[0]
        errs.append(float(np.max(np.linalg.norm(zc_ma - zm_ma, axis=1))))
        pointwise.append(float(np.max(np.linalg.norm(zc - zm, axis=1))))
        today.append(float(np.max(np.linalg.norm(z_ma - zm, axis=1))))
        solver.append(float(np.max(np.linalg.norm(zc_ma - out[1][0], axis=1))))
        fails.append(None)
        if keep_curves:
            curves[w] = {"t": runs[0].t[:K + 1], "center_ma": zc_ma, "model_ma": zm_ma,
                         "center": zc, "model": zm, "z_ma": z_ma}
    evidence.update(errors_pointwise=pointwise, errors_today_definition=today,
                    solver_error=solver, failures=fails,
                    tail_pointwise=tail_evidence(omegas, pointwise),
                    tail_today_definition=tail_evidence(omegas, today),
                    wall_time_s=time.perf_counter() - start)
    for w, s, e in zip(omegas, solver, errs, strict=True):
        if s is not None and e is not None and s > 1e-2 * e:
            reasons.append(f"omega0 = {w:g}: solver error {s:.2g} m not small against {e:.2g} m")
    if keep_curves:
        evidence["curves"] = curves
    return _finish("unlocked", omegas, errs, horizons, evidence, not res["resonant"],
                   "; ".join(reasons))


_UL_LOOPS: dict = {}


def _unlocked_model_loop(um: AR.UnlockedModel):
    """The compiled unlocked model with the integrals of its center (built once per model)."""
    if id(um) not in _UL_LOOPS:  # the entry holds `um`, so its id is not reused
        _UL_LOOPS[id(um)] = (um, codegen.compile_closed_loop(
            _with_integrals(um.loop(), [AR.zb1, AR.zb2], ["Im1", "Im2"])))
    return _UL_LOOPS[id(um)][1]


_ZETA: dict = {}


def _zeta_numeric(um: AR.UnlockedModel, psub, t: np.ndarray, theta: np.ndarray):
    # zeta as a function of (t, theta, parameter values), lambdified once per model
    if id(um) not in _ZETA:
        names = sorted({s for z in um.zeta for s in z.free_symbols} - {S.t, S.theta}, key=str)
        _ZETA[id(um)] = (um, names, codegen.numpy_function(list(um.zeta), [S.t, S.theta, *names]))
    _, names, f0 = _ZETA[id(um)]
    vals = [float(psub[s]) if s in psub else s for s in names]
    if any(isinstance(v, sp.Basic) for v in vals):
        f = codegen.numpy_function([z.subs(psub) for z in um.zeta], [S.t, S.theta])
        return [np.broadcast_to(x, t.shape) for x in f(t, theta)]
    return [np.broadcast_to(x, t.shape) for x in f0(t, theta, *vals)]



# --------------------------------------------------------------------------------------
# the dither-a model
# --------------------------------------------------------------------------------------


def dither_a_error(field="quadratic", ic=(-7.0, 6.0, 90.0), *, omega0=DEFAULT_OMEGA0,
                   T=30.0, params=None, set_values=None, reading=None,
                   rtol: float = 1e-9, atol: float = 1e-11,
                   keep_curves: bool = False, runner: Runner | None = None) -> ModelError:
    """The dither-a (Lie-bracket) model's averaging error, on horizons proportional to omega0.

    The horizon at omega0 is ``T * omega0 / min(omega0)``: the same slow time
    sigma = t / omega0 for every frequency.

    Parameters
    ----------
    field, ic, omega0, params, set_values : as for :func:`unlocked_error`
    T : float
        Horizon [s] at the lowest omega0.
    reading : Reading or mapping, optional
        ESC reading (default: the paper's, with ``dither_amplitude = a``); a reading
        with ``dither_amplitude = a_omega0`` is outside this model's domain.
    rtol, atol, keep_curves, runner : as for :func:`unlocked_error`

    Returns
    -------
    ModelError
    """
    start = time.perf_counter()
    run = Runner() if runner is None else runner
    T, omegas = _sweep_inputs(T, omega0)
    wmin = min(omegas)
    horizons = dither_a_horizons(T, omegas)
    rd0 = _reading(reading, Reading(dither_amplitude="a"))
    check_work(f"{len(omegas)} omega0 up to {max(omegas):g} rad/s over horizons up to "
               f"{max(horizons):g} s",
               steps=2 * sum(Ti * w / (2 * math.pi) * 8 for Ti, w in zip(horizons, omegas,
                                                                       strict=True)),
               values=2 * sum(sum(_grid(Ti, w)[1:]) + 1 for Ti, w in
                              zip(horizons, omegas, strict=True)) * 8)
    setup = resolve_setup("esc", field, params=params, set_values=set_values, reading=rd0)
    fld, rd = setup.field, setup.reading
    base = dict(setup.params.values)
    none = [None] * len(omegas)
    evidence: dict = {"definition": (
        "e = max_t ||MA[z](t) - z_model(t)|| over [0, T omega0/min(omega0)], MA the one-period "
        "moving average of the full loop's position (exact, from its integral), z_model the "
        "second-order (Lie-bracket) averaged model started at x(0) + f_s(x(0))/omega0"),
        "reading": rd.to_dict(), "params": {k: float(v) for k, v in base.items()
                                            if k != "omega0"},
        "field": fld.name, "ic": [float(x) for x in ic], "warnings": list(setup.warnings),
        "horizon_rule": "T_i = T omega0_i / min(omega0) (fixed slow time sigma = t/omega0)",
        "slow_horizon": T / wmin}
    if rd.dither_amplitude != "a":
        return _finish("dither_a", omegas, none, horizons, evidence, False,
                       "the dither-a model is for dither amplitude a (reading "
                       "dither_amplitude=a); under a_omega0 use the locked or unlocked models")
    try:
        dm = AR.dither_a_model(fld, rd)
    except ValueError as exc:
        return _finish("dither_a", omegas, none, horizons, evidence, False,
                       f"dither-a model not derived: {exc}")
    reasons: list[str] = []
    try:
        sp_info = small_perturbation(fld, ic, base, rd, omegas)
    except (TypeError, ValueError, ZeroDivisionError):
        sp_info = {}
    evidence["small_perturbation"] = sp_info
    # omega0 against the fast rates of the loop at t = 0: k2 a and k2 C |Delta(0)|
    if sp_info:
        fast = float(base["k2"]) * (float(base["a"]) + sp_info["C"] * sp_info["Delta"])
        evidence["fast_rate_at_start"] = fast
        evidence["fast_rate_over_omega0"] = [fast / w for w in omegas]
        bad = [w for w in omegas if fast / w > 0.1]
        if bad:
            reasons.append(f"omega0 not large against the loop's fast rate k2 (a + C Delta) = "
                           f"{fast:.3g} rad/s at {len(bad)} of {len(omegas)} frequencies "
                           f"(up to {max(bad):g} rad/s)")
    full = dither_a_full_loop(setup)
    mod = _dither_a_model_loop(dm, setup.loop)
    errs: list[float | None] = []
    solver: list[float | None] = []
    fails: list[str | None] = []
    curves = {}
    for w, Ti in zip(omegas, horizons, strict=True):
        vals = dict(base, omega0=w)
        dt, m, K = _grid(Ti, w)
        try:
            runs = [run(full, ic, vals, **full_loop_request(Ti, w, r, at_, 2_000_000))
                    for r, at_ in ((rtol, atol), (rtol / 100, atol / 100))]
            mt = run(mod, ic, vals, K * dt if K > 0 else dt, samples=K + 1 if K > 0 else 2,
                     rtol=1e-11, atol=1e-13)
        except IntegrationError as exc:
            errs.append(None)
            solver.append(None)
            fails.append(f"run failed: {exc}")
            continue
        i1 = runs[0].state_names.index("I1")
        zmas = [_moving_average(tr.x[:, i1:i1 + 2], m, K, dt) for tr in runs]
        zm = mt.x[:K + 1, :2]
        errs.append(float(np.max(np.linalg.norm(zmas[0] - zm, axis=1))))
        solver.append(float(np.max(np.linalg.norm(zmas[0] - zmas[1], axis=1))))
        fails.append(None)
        if keep_curves:
            curves[w] = {"t": runs[0].t[:K + 1], "z_ma": zmas[0], "model": zm,
                         "z": runs[0].x[:K + 1, :2]}
    evidence.update(solver_error=solver, failures=fails, wall_time_s=time.perf_counter() - start)
    for w, s, e in zip(omegas, solver, errs, strict=True):
        if s is not None and e is not None and s > 1e-2 * e:
            reasons.append(f"omega0 = {w:g}: solver error {s:.2g} m not small against {e:.2g} m")
    evidence["trend"] = trend_from_model(dm, base)
    if keep_curves:
        evidence["curves"] = curves
    return _finish("dither_a", omegas, errs, horizons, evidence, True, "; ".join(reasons))


_DA_LOOPS: dict = {}


def _dither_a_model_loop(dm: AR.DitherAModel, loop: ClosedLoop):
    """The compiled dither-a model (built once per model and loop)."""
    key = (id(dm), loop.name, loop.law, str(loop.reading))
    if key not in _DA_LOOPS:  # the entry holds `dm`, so its id is not reused
        _DA_LOOPS[key] = (dm, codegen.compile_closed_loop(dm.loop(loop)))
    return _DA_LOOPS[key][1]


_TREND: dict = {}


def trend_from_model(dm: AR.DitherAModel, values: Mapping[str, float]) -> dict:
    """What the dither-a model says about "larger omega0 is slower, with smaller oscillations".

    From the derived model: the averaged rate ``f0 + [f_c, f_s]/(2 omega0)`` has its
    position and heading rows proportional to 1/omega0 (checked symbolically: omega0 times
    them is omega0-free), and the oscillation about the average is ``u1/omega0`` with u1
    omega0-free. Both the drift speed and the oscillation amplitude scale like 1/omega0.

    Returns
    -------
    dict
        ``drift_scales_as_inverse_omega0``, ``oscillation_scales_as_inverse_omega0`` (bool),
        ``heading_rotation_rate_times_omega0`` at Delta = 0 (k2^2 a^2 / 2 for the paper's
        reading), ``follows`` (both).
    """
    w = S.omega0
    if id(dm) not in _TREND:  # the parameter-free part, once per model
        drift = all(sp.diff(sp.expand(w * dm.rhs[i]), w) == 0 for i in range(3))
        osc = all(not x.has(w) for x in dm.u1)
        _TREND[id(dm)] = (dm, drift, osc, sp.expand(w * dm.rhs[2]).subs(S.eta, dm.field.expr))
    _, drift_ok, osc_ok, rate = _TREND[id(dm)]
    # the heading's averaged rate with the washout settled (Delta = J - eta = 0)
    psub = {S.parameter_symbol(k): float(v) for k, v in values.items() if k in S.PARAMETER_NAMES}
    rate_v = sp.simplify(rate.subs(psub).subs(dict(dm.field.parameters)))
    return {"drift_scales_as_inverse_omega0": bool(drift_ok),
            "oscillation_scales_as_inverse_omega0": bool(osc_ok),
            "heading_rotation_rate_times_omega0_at_settled_washout": sp.sstr(rate_v),
            "follows": bool(drift_ok and osc_ok)}


# --------------------------------------------------------------------------------------
# near k2 a = 1
# --------------------------------------------------------------------------------------


def near_one_study(k2a_values=(0.6, 0.8, 0.9, 0.95, 0.99, 1.01, 1.05, 1.2, 2.0),
                   omega0=(30.0, 100.0, 300.0), *, field="quadratic",
                   ic=(-7.0, 6.0, 90.0), T=30.0, reading=None) -> dict:
    """Where the unlocked and the locked regimes meet: errors and averaged gains across k2 a = 1.

    For each k2 a (k2 set to k2a / a on the Sec. V set) it measures the unlocked model's error
    (k2 a < 1) or the first-order locked model's (k2 a > 1, from
    :func:`sourceseek.studies.averaging_error.averaging_error_sweep`), and the averaged gain
    of the center's gradient ascent: nu/(1 + nu) unlocked, cos^2 psi0 = 1 - 1/(k2 a)^2 locked;
    both vanish at k2 a = 1.

    Returns
    -------
    dict
        ``rows``: per k2 a, the model, the gain, the errors and orders.
    """
    from sourceseek.studies.averaging_error import averaging_error_sweep

    setup = resolve_setup("esc", field, reading=_reading(reading, Reading()))
    a_val = float(setup.params.values["a"])
    rows = []
    for ka in k2a_values:
        sv = {"k2": float(ka) / a_val}
        if ka < 1:
            r = unlocked_error(field, ic, omega0=omega0, T=T, set_values=sv, reading=reading)
            nu_v = math.sqrt(1 - ka * ka)
            rows.append({"k2a": ka, "model": "unlocked", "gain": nu_v / (1 + nu_v),
                         "errors": r.errors, "order": r.order, "verdict": r.verdict,
                         "min_divisor": r.evidence.get("resonance", {}).get("min_divisor"),
                         "omega0_nu": r.evidence.get("omega0_nu")})
        else:
            r2 = averaging_error_sweep(field, ic, omega0=omega0, T=T, set_values=sv,
                                       reading=reading)
            rows.append({"k2a": ka, "model": "locked1", "gain": 1 - 1 / ka**2,
                         "errors": r2.error_corrected,
                         "order": r2.order_corrected, "verdict": r2.verdict_corrected})
    return {"omega0": list(omega0), "rows": rows, "field": field, "ic": list(ic), "T": T}


def main(argv: list[str] | None = None) -> int:
    """Entry point: run both models' error sweeps and print JSON."""
    import argparse
    import json

    ap = argparse.ArgumentParser(description="averaging error of the unlocked and dither-a models")
    ap.add_argument("--quick", action="store_true", help="fewer frequencies")
    ap.add_argument("--near-one", action="store_true", help="also the sweep across k2 a = 1")
    args = ap.parse_args(argv)
    om = (30.0, 60.0, 120.0, 300.0) if args.quick else tuple(
        float(x) for x in np.round(np.geomspace(30.0, 300.0, 6), 6))
    out = {"unlocked": unlocked_error(omega0=om, set_values={"k2": 3.0}).to_dict(),
           "dither_a": dither_a_error(omega0=om, T=10.0 if args.quick else 30.0,
                                      reading=Reading(dither_amplitude="a",
                                                      washout_init="steady")).to_dict()}
    if args.near_one:
        out["near_one"] = near_one_study()
    print(json.dumps(out, indent=2, default=str))
    return 0


