"""The fitted fan field of the lab, analysed: where it rises, where it falls, where it breaks.

The lab's wind-speed field is the fourth-order polynomial of [1] eq:fitted_poly
in the normalized inverse distance ``R = r_f / d``::

    v(R) = 68.54 R^4 - 102.80 R^3 + 36.13 R^2 + 6.41 R - 0.34,   R = r_f / d,

with ``r_f = 0.45 m`` and the active area ``d >= d_min = 0.5 m``, i.e.
``R in (0, r_f / d_min] = (0, 0.9]``. The field is radial about the fan, so all
of its structure is in one variable:

- its derivative in the distance, ``v_d = dv/dd = -v'(R) R / d``;
- its *critical circles* ``d* = r_f / R*`` with ``v'(R*) = 0`` (solved exactly:
  the real roots of a cubic with rational coefficients), each a ridge (radial
  maximum, ``v_dd < 0``) or a valley (radial minimum, ``v_dd > 0``); on a
  critical circle the Hessian of J has the radial eigenvalue ``v_dd`` and the
  tangential eigenvalue ``v_d / d = 0``, so these are circles of
  non-isolated critical points, not a peak;
- where it is non-physical: ``v < 0`` beyond the zero ``d_0 = r_f / R_0`` of
  the polynomial (it tends to ``p0 = -0.34 m/s`` far away), and ``d < d_min``,
  where the fit was not measured and ``v -> +inf`` as ``d -> 0``.

The airflow the sensors feel is the vector field ``w = v(d) (z - c) / d``:
direction away from the fan, magnitude ``v`` ([1] Sec. VI.A, Fig. 'Airflow Map
of the Environment'). Its relation to ``grad J = v_d (z - c) / d`` is a sign,
``sign(v v_d)``: the upwind direction ``-w`` is the gradient direction exactly
where ``v > 0`` and ``v`` decreases with ``d``.

For a gradient-ascent robot (eq:control_laws on J = v) the distance to the fan
obeys ``d' = k1 v_d <r_hat, v(theta)>^2`` (checked symbolically by
:func:`radial_rate_identity`), so ``d`` moves monotonically in the direction of
``sign(v_d)``: a robot released at ``d0`` ends on the nearest critical circle
in that direction or leaves the active area. :func:`release_outcomes` computes
this, and :func:`simulate_releases` confirms it with the closed loop.

This module is symbolic (SymPy); numbers come from :mod:`sourceseek.codegen.generate`.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from functools import lru_cache

import numpy as np
import sympy as sp

from sourceseek.codegen.generate import numpy_function
from sourceseek.core.errors import IntegrationError, ParameterError
from sourceseek.core.params import FAN_FIT, FanFit, check_positive
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import Field, fan_field
from sourceseek.symbolic.model import gradient_closed_loop, inner, v_theta

__all__ = [
    "CriticalCircle",
    "FanAnalysis",
    "Interval",
    "Release",
    "SimulatedRelease",
    "airflow_field",
    "analyze_fan",
    "fan_functions",
    "radial_rate_identity",
    "release_outcomes",
    "sign_relation_on_grid",
    "simulate_releases",
    "v_of_R",
    "v_of_d",
]


def _exact(x: float) -> sp.Rational:
    f = Fraction(repr(float(x)))
    return sp.Rational(f.numerator, f.denominator)


def v_of_R(fit: FanFit = FAN_FIT) -> sp.Expr:
    """The fitted wind speed as a polynomial in R, [1] eq:fitted_poly.

    Parameters
    ----------
    fit : FanFit
        Coefficients (exact rationals of their decimal values).

    Returns
    -------
    sympy.Expr
        ``v(R)`` [m/s], a polynomial in :data:`sourceseek.symbolic.symbols.R`.
    """
    # [1] eq:fitted_poly: v = 68.54 R^4 - 102.80 R^3 + 36.13 R^2 + 6.41 R - 0.34
    return sum(_exact(c) * S.R ** (4 - i) for i, c in enumerate(fit.coefficients))


def v_of_d(fit: FanFit = FAN_FIT) -> sp.Expr:
    """The fitted wind speed as a function of the distance d [m] to the fan.

    Parameters
    ----------
    fit : FanFit
        The fit.

    Returns
    -------
    sympy.Expr
        ``v(r_f / d)`` in :data:`sourceseek.symbolic.symbols.d`.
    """
    return v_of_R(fit).subs(S.R, _exact(fit.r_f) / S.d)


def airflow_field(fit: FanFit = FAN_FIT) -> sp.Matrix:
    """The airflow velocity vector field w(z1, z2) of the lab [m/s].

    ``w = J(z) (z - c) / |z - c|``: direction away from the fan at ``c``,
    magnitude the fitted speed ``J = v(R)`` of :func:`sourceseek.symbolic.fields.fan_field`
    (where ``v < 0`` the vector points at the fan: the fit is non-physical there).

    Parameters
    ----------
    fit : FanFit
        The fit (radius, coefficients, fan position).

    Returns
    -------
    sympy.Matrix
        Shape (2, 1), in z1, z2.
    """
    J = fan_field(fit).J
    c1, c2 = _exact(fit.center[0]), _exact(fit.center[1])
    dist = sp.sqrt((S.z1 - c1) ** 2 + (S.z2 - c2) ** 2)
    return sp.Matrix([J * (S.z1 - c1) / dist, J * (S.z2 - c2) / dist])


class _FieldsDict:
    """``to_dict`` of a dataclass whose JSON is its fields, by name, in order."""

    def to_dict(self) -> dict[str, object]:
        """JSON-ready."""
        return asdict(self)  # type: ignore[call-overload]


@dataclass(frozen=True)
class CriticalCircle:
    """A circle d = d* about the fan on which grad J = 0.

    Attributes
    ----------
    d : float
        Radius [m].
    R : float
        ``r_f / d``.
    v : float
        Wind speed on it [m/s].
    v_dd : float
        Second derivative of v in d there [1/(m s)] (the radial Hessian
        eigenvalue; the tangential one is 0).
    kind : {"maximum", "minimum", "degenerate"}
        Radial kind: ``maximum`` is a ridge, ``minimum`` a valley.
    in_active_area : bool
        Whether ``d >= d_min``.
    R_exact : str
        The root of v'(R) as SymPy prints it (an exact algebraic number).
    """

    d: float
    R: float
    v: float
    v_dd: float
    kind: str
    in_active_area: bool
    R_exact: str = ""

    def to_dict(self) -> dict[str, object]:
        """JSON-ready: ``d``, ``kind``, ``R``, ``v``, ``v_dd``, ``in_active_area``."""
        return {"d": self.d, "kind": self.kind, "R": self.R, "v": self.v, "v_dd": self.v_dd,
                "in_active_area": self.in_active_area}


@dataclass(frozen=True)
class Interval(_FieldsDict):
    """A range of distances [m] on which v is monotone in d.

    Attributes
    ----------
    d_lo, d_hi : float
        Ends [m] (``d_hi`` may be ``inf``).
    trend : {"increasing", "decreasing"}
        How v changes as d grows.
    upwind_is_gradient : bool
        Whether the upwind direction (towards the fan, ``-w``) is the direction
        of grad J there (``v > 0`` and v decreasing in d at the midpoint).
    """

    d_lo: float
    d_hi: float
    trend: str
    upwind_is_gradient: bool


@dataclass(frozen=True)
class Release(_FieldsDict):
    """Where projected gradient ascent on J = v takes a robot released at d0.

    Attributes
    ----------
    d0 : float
        Release distance [m].
    direction : {"inwards", "outwards", "stays"}
        How d moves (sign of v_d at d0).
    d_final : float or None
        The critical circle it converges to [m]; None when it leaves the
        active area (``d`` falls below ``d_min``) or has nowhere to stop.
    outcome : str
        In words.
    """

    d0: float
    direction: str
    d_final: float | None
    outcome: str


@dataclass(frozen=True)
class FanAnalysis:
    """Everything :func:`analyze_fan` finds about the fitted field.

    Attributes
    ----------
    fit : FanFit
        The fit analysed.
    R_max : float
        ``r_f / d_min``, the largest R of the active area.
    critical : tuple of CriticalCircle
        Every critical circle with R > 0 (inside or outside the active area),
        by increasing d.
    intervals : tuple of Interval
        Monotonicity of v in d on ``[d_min, inf)``, cut at the critical circles
        and at `d_zero`.
    d_zero : float or None
        Where v = 0 [m] (v < 0 beyond it); None if v has no zero for R > 0.
    v_at_d_min : float
        v on the inner boundary of the active area [m/s].
    v_far : float
        ``lim v`` as d -> inf [m/s] (the constant coefficient).
    v_max_active : float
        Largest v on the active area [m/s], and ``d_of_v_max`` where [m].
    d_of_v_max : float
        See `v_max_active`.
    """

    fit: FanFit
    R_max: float
    critical: tuple[CriticalCircle, ...]
    intervals: tuple[Interval, ...]
    d_zero: float | None
    v_at_d_min: float
    v_far: float
    v_max_active: float
    d_of_v_max: float
    extra: dict = field(default_factory=dict)

    @property
    def active_critical(self) -> tuple[CriticalCircle, ...]:
        """The critical circles inside the active area."""
        return tuple(c for c in self.critical if c.in_active_area)

    def ridge(self) -> CriticalCircle | None:
        """The outermost radial maximum in the active area, if any."""
        ridges = [c for c in self.active_critical if c.kind == "maximum"]
        return ridges[-1] if ridges else None

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (critical circles as ``{d, kind, ...}``)."""
        return {
            "r_f": self.fit.r_f,
            "d_min": self.fit.d_min,
            "R_max": self.R_max,
            "critical": [c.to_dict() for c in self.critical],
            "intervals": [i.to_dict() for i in self.intervals],
            "d_zero": self.d_zero,
            "v_at_d_min": self.v_at_d_min,
            "v_far": self.v_far,
            "v_max_active": self.v_max_active,
            "d_of_v_max": self.d_of_v_max,
        }


def _real_positive_roots(poly: sp.Poly) -> list[sp.Expr]:
    return [r for r in sp.real_roots(poly) if r.is_positive]


@lru_cache(maxsize=8)
def analyze_fan(fit: FanFit = FAN_FIT) -> FanAnalysis:
    """Analyse the fitted fan field: monotonicity, critical circles, non-physical zones.

    The critical circles are the exact real roots R* > 0 of v'(R) (a cubic with
    rational coefficients, solved by :func:`sympy.real_roots`); their kind is the
    sign of ``v_dd = d^2 v / d d^2`` there.

    Parameters
    ----------
    fit : FanFit
        The fit (default: [1] eq:fitted_poly with r_f = 0.45 m, d_min = 0.5 m).

    Returns
    -------
    FanAnalysis
    """
    vR = v_of_R(fit)
    vd_expr = v_of_d(fit)
    v_d = sp.diff(vd_expr, S.d)
    v_dd = sp.diff(vd_expr, S.d, 2)
    r_f = _exact(fit.r_f)
    R_max = float(r_f / _exact(fit.d_min))
    dpoly = sp.Poly(sp.diff(vR, S.R), S.R)
    circles = []
    for root in _real_positive_roots(dpoly):
        d_c = r_f / root
        curv = float(sp.N(v_dd.subs(S.d, d_c), 30))
        kind = "maximum" if curv < 0 else "minimum" if curv > 0 else "degenerate"
        circles.append(CriticalCircle(
            d=float(sp.N(d_c, 30)), R=float(sp.N(root, 30)),
            v=float(sp.N(vR.subs(S.R, root), 30)), v_dd=curv, kind=kind,
            in_active_area=bool(float(sp.N(root, 30)) <= R_max), R_exact=sp.sstr(root)))
    circles.sort(key=lambda c: c.d)
    zeros = _real_positive_roots(sp.Poly(vR, S.R))
    # v < 0 for R below its smallest positive root (large d), since v(0) = p0
    d_zero = float(sp.N(r_f / min(zeros), 30)) if zeros else None
    vf = numpy_function(vd_expr, [S.d])
    vdf = numpy_function(v_d, [S.d])
    # cut [d_min, inf) at the critical circles and where v changes sign
    inner_cuts = [c.d for c in circles if c.in_active_area]
    if d_zero is not None and d_zero > fit.d_min:
        inner_cuts.append(d_zero)
    cuts = [fit.d_min, *sorted(inner_cuts), math.inf]
    intervals = []
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        mid = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * lo + 1.0
        slope = float(vdf(mid))
        intervals.append(Interval(lo, hi, "increasing" if slope > 0 else "decreasing",
                                  bool(slope < 0 and float(vf(mid)) > 0)))
    # largest v on the active area: at d_min or on a ridge
    cands = [(float(vf(fit.d_min)), fit.d_min)] + [(c.v, c.d) for c in circles
                                                    if c.in_active_area]
    vmax, dmax = max(cands)
    return FanAnalysis(
        fit=fit, R_max=R_max, critical=tuple(circles), intervals=tuple(intervals),
        d_zero=d_zero, v_at_d_min=float(vf(fit.d_min)), v_far=float(fit.coefficients[-1]),
        v_max_active=vmax, d_of_v_max=dmax)


def radial_rate_identity(fit: FanFit = FAN_FIT) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """The distance rate under gradient ascent, ``d' = k1 v_d <r_hat, v(theta)>^2``.

    Builds d' as the Lie derivative of ``d = |z - c|`` along
    :func:`sourceseek.symbolic.model.gradient_closed_loop` on the fan field and compares
    it with ``k1 v_d(d) <r_hat, v(theta)>^2``.

    Parameters
    ----------
    fit : FanFit
        The fit.

    Returns
    -------
    (d_dot, claimed, residual) : tuple of sympy.Expr
        ``residual`` simplifies to 0 when the identity holds.
    """
    fld = fan_field(fit)
    loop = gradient_closed_loop(fld)
    c1, c2 = _exact(fit.center[0]), _exact(fit.center[1])
    dist = sp.sqrt((S.z1 - c1) ** 2 + (S.z2 - c2) ** 2)
    d_dot = loop.lie_derivative(dist)
    r_hat = sp.Matrix([(S.z1 - c1) / dist, (S.z2 - c2) / dist])
    v_d = sp.diff(v_of_d(fit), S.d).subs(S.d, dist)
    claimed = S.k1 * v_d * inner(r_hat, v_theta(S.theta)) ** 2
    return d_dot, claimed, sp.simplify(d_dot - claimed)


def release_outcomes(d0s: Sequence[float], fit: FanFit = FAN_FIT) -> list[Release]:
    """Where gradient ascent on the fitted field takes a robot released at each d0.

    From ``d' = k1 v_d <r_hat, v>^2`` (:func:`radial_rate_identity`), d moves
    monotonically with the sign of ``v_d`` until the nearest critical circle
    in that direction, or out of the active area.

    Parameters
    ----------
    d0s : sequence of float
        Release distances [m], each >= d_min.
    fit : FanFit
        The fit.

    Returns
    -------
    list of Release
    """
    an = analyze_fan(fit)
    vdf = numpy_function(sp.diff(v_of_d(fit), S.d), [S.d])
    crit = [c.d for c in an.critical if c.in_active_area]
    out = []
    for d0 in d0s:
        d0 = check_positive("release distance", d0)
        if d0 < fit.d_min:
            raise ParameterError(f"release distance {d0:g} m is inside d_min = {fit.d_min:g} m")
        slope = float(vdf(d0))
        if slope == 0.0:
            out.append(Release(d0, "stays", d0, "on a critical circle"))
        elif slope < 0:
            below = [c for c in crit if c < d0]
            if below:
                out.append(Release(d0, "inwards", max(below),
                                   f"converges inwards to the ridge d = {max(below):.4g} m"))
            else:
                out.append(Release(d0, "inwards", None,
                                   f"leaves the active area (d < {fit.d_min:g} m) towards the "
                                   "fan, where the fit grows without bound"))
        else:
            above = [c for c in crit if c > d0]
            if above:
                out.append(Release(d0, "outwards", min(above),
                                   f"moves away from the fan to the ridge d = {min(above):.4g} m"))
            else:
                out.append(Release(d0, "outwards", None, "moves away without bound"))
    return out


@dataclass(frozen=True)
class SimulatedRelease(_FieldsDict):
    """One run of :func:`simulate_releases`: the closed loop released at d0 with a heading.

    Attributes
    ----------
    d0 : float
        Release distance [m].
    theta0_deg : float
        Initial heading [degrees].
    d_final : float or None
        Final distance to the fan [m]; None when the integration stopped (`failed`).
    d_min_reached : float
        Smallest distance to the fan reached [m] (where the integration stopped, if it
        did).
    left_active_area : bool
        Whether the robot came closer to the fan than ``d_min``.
    failed : bool
        Whether the integration stopped at the singularity.
    t_end : float or None
        Time the run ended [s].
    """

    d0: float
    theta0_deg: float
    d_final: float | None
    d_min_reached: float
    left_active_area: bool
    failed: bool
    t_end: float | None


def simulate_releases(
    d0s: Sequence[float],
    headings_deg: Sequence[float] = (0.0, 60.0, 150.0),
    *,
    T: float = 100.0,
    params: str = "grad_experiment",
    fit: FanFit = FAN_FIT,
) -> list[SimulatedRelease]:
    """Run the true-gradient closed loop (eq:closed_loop) on the fan field from each d0.

    The robot is released on the positive z1 axis at distance d0 with each
    heading; the closed loop is generated from :mod:`sourceseek.symbolic.model`.

    Parameters
    ----------
    d0s : sequence of float
        Release distances [m].
    headings_deg : sequence of float
        Initial headings [degrees].
    T : float
        Horizon [s].
    params : str
        Parameter set (default Sec. VI.B: k1 = 1, k2 = 20).
    fit : FanFit
        The fit.

    Returns
    -------
    list of SimulatedRelease
        One per run, by d0 and then heading.
    """
    from sourceseek.numeric.simulate import integrate
    from sourceseek.studies.setup import resolve_setup

    setup = resolve_setup("gradient", fan_field(fit), params=params)
    out: list[SimulatedRelease] = []
    for d0 in d0s:
        for th in headings_deg:
            ic = (fit.center[0] + d0, fit.center[1], th)
            try:
                # a run that enters the fan meets the singularity at d = 0: stop it early
                tr = integrate(setup.compiled, ic, setup.params.values, T, samples=1001,
                               max_steps=20_000, method="cvodes")
                dist = tr.distance_to(fit.center)
                left = bool(dist.min() < fit.d_min)
                out.append(SimulatedRelease(
                    d0=d0, theta0_deg=th, d_final=float(dist[-1]),
                    d_min_reached=float(dist.min()), left_active_area=left, failed=False,
                    t_end=float(tr.t[-1])))
            except IntegrationError as exc:
                st = exc.state or [math.nan, math.nan]
                d_end = math.hypot(st[0] - fit.center[0], st[1] - fit.center[1])
                out.append(SimulatedRelease(
                    d0=d0, theta0_deg=th, d_final=None, d_min_reached=d_end,
                    left_active_area=bool(d_end < fit.d_min), failed=True, t_end=exc.time))
    return out


@lru_cache(maxsize=8)
def fan_functions(fit: FanFit = FAN_FIT) -> dict[str, Callable]:
    """Generated NumPy functions of the fan field, for grids and the lab.

    Parameters
    ----------
    fit : FanFit
        The fit.

    Returns
    -------
    dict of callable
        ``J(z1, z2)`` speed [m/s]; ``grad(z1, z2)`` -> [J_z1, J_z2];
        ``hessian(z1, z2)`` -> 2x2 nested list; ``airflow(z1, z2)`` -> [w1, w2];
        ``v(d)``, ``v_d(d)``, ``v_dd(d)`` radial profile and its derivatives.
        Each broadcasts over arrays.
    """
    fld: Field = fan_field(fit)
    g = fld.gradient()
    H = fld.hessian()
    w = airflow_field(fit)
    vd = v_of_d(fit)
    return {
        "J": numpy_function(fld.J, [S.z1, S.z2]),
        "grad": numpy_function([g[0], g[1]], [S.z1, S.z2]),
        "hessian": numpy_function([[H[0, 0], H[0, 1]], [H[1, 0], H[1, 1]]], [S.z1, S.z2]),
        "airflow": numpy_function([w[0], w[1]], [S.z1, S.z2]),
        "v": numpy_function(vd, [S.d]),
        "v_d": numpy_function(sp.diff(vd, S.d), [S.d]),
        "v_dd": numpy_function(sp.diff(vd, S.d, 2), [S.d]),
    }


def sign_relation_on_grid(z1: np.ndarray, z2: np.ndarray, fit: FanFit = FAN_FIT) -> np.ndarray:
    """Cosine of the angle between the upwind direction -w and grad J, on points.

    Parameters
    ----------
    z1, z2 : numpy.ndarray
        Points [m], same shape, none at the fan.
    fit : FanFit
        The fit.

    Returns
    -------
    numpy.ndarray
        Same shape: +1 where the upwind direction is the gradient direction, -1
        where it is the opposite, nan where grad J or w vanishes.
    """
    fns = fan_functions(fit)
    g1, g2 = (np.asarray(a, dtype=float) for a in fns["grad"](z1, z2))
    w1, w2 = (np.asarray(a, dtype=float) for a in fns["airflow"](z1, z2))
    num = -(g1 * w1 + g2 * w2)
    den = np.hypot(g1, g2) * np.hypot(w1, w2)
    out = np.full(np.shape(num), np.nan)
    ok = den > 0
    np.divide(num, den, out=out, where=ok)
    return out
