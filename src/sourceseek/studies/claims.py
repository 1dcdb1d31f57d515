"""The claims of the propositions, built exactly per field, then certified.

This is the SymPy side of certification. For a field J it derives, from the
model (:mod:`sourceseek.symbolic.model`) and the Lyapunov analysis
(:mod:`sourceseek.symbolic.lyapunov`), the exact expressions each claim is about, and
hands them, compiled by :mod:`sourceseek.codegen.generate` (NumPy) and
:mod:`sourceseek.codegen.interval` (ball arithmetic), to the numeric engine
:mod:`sourceseek.numeric.certify`. Nothing is retyped from the paper.

Scope: by default (no region, interval method) every claim is answered over
the whole plane (the fan: its active area) and every heading, the default
region being the inner box of each proof (:mod:`sourceseek.studies.global_checks`:
exact algebra for polynomial fields, compactification otherwise); each result
says ``scope="global"``. With a region, or with the grid method, verdicts are
about the region only (``scope="region"``).

Claims (the keys of ``sourceseek check --json``)
-------------------------------------------------
``vdot_nonpositive``
    dV/dt <= 0 for the Proposition 1 loop system_eq_new, for every heading
    theta (z3 = cos theta, z4 = sin theta). dV/dt is
    ``lyapunov_derivative(prop1_lyapunov(loop), loop)``, simplified once for
    the undefined J and then specialised to the field (checked equal to the
    direct derivative of the concrete loop). The gain k1 is treated as a
    positive parameter: dV/dt = k1 W with W free of k1, and W <= 0 is
    certified, which is the claim for every k1 > 0 at once. k2 cancels.
``lasalle_only_source``
    The LaSalle step: where M = <grad J, v> = 0 and dM/dt = 0, grad J = 0;
    and every such point is an isolated maximizer (a circle of maxima is an
    invariant set of equilibria, not a source point). dM/dt is ``lasalle_derivative``;
    substituting the unit headings orthogonal to grad J gives
    dM/dt = rho |grad J|^2 with rho computed exactly (rho = -k2 under the
    paper's reading, nonzero for k2 > 0). What is left is a property of the
    critical set of J, which is computed and classified; every critical point
    that is not a maximizer is reported.
``strictly_concave``
    Strict concavity, by its definition. Proved by a negative definite
    Hessian (-J_z1z1 > 0 and det H > 0), or, for polynomials, by a negative
    semidefinite Hessian with J affine on no segment; refuted only by a
    witness that refutes concavity itself (J_z1z1 > 0, J_z2z2 > 0 or det H < 0)
    or by an exact midpoint equality on a line where J is affine. ``decided_by``
    names the test (:mod:`sourceseek.studies.global_checks`).
``hessian_negative_definite``
    The sufficient test on its own: -J_z1z1 > 0 and det H > 0.
``radially_unbounded``
    -J -> infinity as |z| -> infinity. For polynomials: positive definite
    leading form (proof), a direction of negative leading form (refutation),
    or, when the leading form is only semidefinite, a sum-of-squares
    properness test; otherwise evidence on growing circles. For other fields:
    a ray on which -J stays bounded (refutation, by ball arithmetic in
    s = 1/t at s = 0), else circle evidence.
``unique_critical_point``
    Exactly one critical point in the region (:mod:`sourceseek.studies.critical`).
    Polynomials: resultants
    eliminate each variable, their real roots are isolated exactly, and every
    candidate is decided (exact arithmetic, interval exclusion or Krawczyk).
    Radial fields: the zeros of the radial profile (circles). Otherwise:
    interval exclusion and Krawczyk.
``quadratic_hypothesis``, ``averaged_vdot_nonpositive`` (Proposition 2)
    J = J* - c1 (z1 - z1*)^2 - c2 (z2 - z2*)^2 with c1, c2 > 0
    (eq:quadratic_J), and dV/dtau <= 0 for the Appendix's averaged system
    (V and the system from :mod:`sourceseek.symbolic.averaging`), for every heading and
    for C_z1, C_z2, c1, c2 in [1e-2, 1e2], a, k1, omega0 > 0 split off as
    positive factors. The averaged check is reported only for fields that are
    not refuted to be of the form eq:quadratic_J (the averaged system exists
    for those only). :func:`expression_claim` certifies any such expression.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import cast

import numpy as np
import sympy as sp

from sourceseek.codegen.generate import numpy_function
from sourceseek.codegen.interval import ball, exact_ball, working_precision
from sourceseek.core.errors import ParameterError
from sourceseek.core.limits import symbolic_time_limit
from sourceseek.core.params import default_parameter_set
from sourceseek.core.readings import Reading
from sourceseek.numeric import certify as C
from sourceseek.studies import global_checks as G
from sourceseek.studies.critical import (
    FieldData,
    compile_both,
    critical_points,
    exact_rational,
    field_data,
)
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.exprparse import as_expr
from sourceseek.symbolic.fields import Field, get_field
from sourceseek.symbolic.lyapunov import lasalle_derivative, lyapunov_derivative, prop1_lyapunov
from sourceseek.symbolic.model import embedded_closed_loop

__all__ = [
    "DEFAULT_BOX",
    "FieldCheck",
    "averaged_vdot",
    "check_field",
    "critical_points",
    "default_region",
    "expression_claim",
    "lasalle_ratio",
    "make_region",
    "prop1_vdot",
    "vdot_expression",
]

#: Default box of the maps of Sec. V [m]: z1, z2 in [-5, 5].
DEFAULT_BOX = (-5.0, 5.0, -5.0, 5.0)
#: Positive gains of eq:control_laws.
GAINS = (S.k1, S.k2)
_S = sp.Symbol("s", positive=True)  # s = 1/t on a ray to infinity
_T = sp.Symbol("t", real=True)  # chart coordinate of a direction (1, t) or (t, 1)


# --- regions ------------------------------------------------------------------


def default_region(fld: Field) -> C.Region:
    """The region a field is checked on by default.

    [-5, 5]^2 for the maps of Sec. V and user fields; for a field with an
    active area (the fan, d >= d_min about its center, Sec. VI.A), the same
    box minus the disk d < d_min.

    Parameters
    ----------
    fld : Field
        The field.

    Returns
    -------
    certify.Region
    """
    return make_region(fld, DEFAULT_BOX)


def make_region(fld: Field, bounds: Sequence[float] | None = None) -> C.Region:
    """The region ``bounds`` (z1min, z1max, z2min, z2max) for `fld`, minus its inactive disk.

    Parameters
    ----------
    fld : Field
        The field (its ``d_min`` and ``center`` give the excluded disk).
    bounds : sequence of 4 floats, optional
        The box [m] (default :data:`DEFAULT_BOX`).

    Returns
    -------
    certify.Region

    Raises
    ------
    ParameterError
        A bad box, or a box wholly inside the excluded disk.
    """
    b = tuple(DEFAULT_BOX if bounds is None else bounds)
    if len(b) != 4:
        raise ParameterError("region needs four numbers: z1min z1max z2min z2max")
    if fld.d_min is not None:
        reg = C.Region(*b, exclude_center=cast(tuple[float, float], tuple(fld.center)),
                       exclude_radius=fld.d_min)
        if reg.box_excluded((reg.z1min, reg.z2min), (reg.z1max, reg.z2max)):
            raise ParameterError(f"region {reg.describe()} has no point in the field's active "
                                 f"area ({fld.active_region})")
        return reg
    return C.Region(*b)


# --- helpers --------------------------------------------------------------------


def _concrete(expr: sp.Expr, fld: Field) -> sp.Expr:
    """Specialise an expression in the undefined J(z1, z2) to the field `fld`."""
    return expr.subs(S.J(S.z1, S.z2), fld.J).doit()


def _factor_positive(expr: sp.Expr, positive: Sequence[sp.Symbol]
                     ) -> tuple[sp.Expr, list[sp.Expr]]:
    """Split off factors that are positive powers of positive parameters.

    Returns ``(core, factors)`` with ``expr = core * prod(factors)``; the sign
    of `expr` for positive parameter values is the sign of `core`.
    """
    fac = sp.factor(expr)
    if not isinstance(fac, sp.Mul):
        return fac, []
    core, out = [], []
    for a in fac.args:
        base, ex = a.as_base_exp()
        if base in positive and ex.is_number and ex.is_real:
            out.append(a)
        else:
            core.append(a)
    return sp.Mul(*core), out


def _numeric_agree(a: sp.Expr, b: sp.Expr, variables: Sequence[sp.Symbol], seed: int = 7,
                   points: int = 16) -> bool:
    """Whether a == b at seeded random points (relative error < 1e-9)."""
    rng = np.random.default_rng(seed)
    fa = numpy_function([a], variables)
    fb = numpy_function([b], variables)
    with np.errstate(all="ignore"):
        for _ in range(points):
            x = rng.uniform(0.6, 3.0, len(variables)) * rng.choice([-1, 1], len(variables))
            va, vb = float(np.asarray(fa(*x)[0])), float(np.asarray(fb(*x)[0]))
            if not (math.isfinite(va) and math.isfinite(vb)):
                continue
            if abs(va - vb) > 1e-9 * (1 + abs(va) + abs(vb)):
                return False
    return True


# --- vdot -----------------------------------------------------------------------


@lru_cache(maxsize=8)
def prop1_vdot(grad_perp: str = "minus90") -> sp.Expr:
    """dV/dt of Proposition 1 for the undefined J, simplified (eq:V_dot).

    Parameters
    ----------
    grad_perp : {"minus90", "plus90"}
        The reading of grad_perp J.

    Returns
    -------
    sympy.Expr
        ``lyapunov_derivative(prop1_lyapunov(loop), loop)`` on system_eq_new,
        factored: ``-k1 (z3 J_z1 + z4 J_z2)^2``.
    """
    loop = embedded_closed_loop(None, Reading(grad_perp=grad_perp))
    return sp.factor(sp.simplify(lyapunov_derivative(prop1_lyapunov(loop), loop)))


def vdot_expression(fld: Field, reading: Reading | None = None) -> dict[str, object]:
    """dV/dt of the Prop. 1 loop on `fld`, in (z1, z2, theta), and its positive factors.

    Parameters
    ----------
    fld : Field
        The field.
    reading : Reading, optional
        Reading (grad_perp; dV/dt does not depend on it).

    Returns
    -------
    dict
        ``vdot`` (in z1, z2, theta, k1), ``core`` (dV/dt divided by the positive
        factors), ``factors`` (str), ``substituted`` (gains replaced by
        values, if any had to be), ``checked`` (how the specialisation was
        checked against the direct derivative of the concrete loop).
    """
    rd = (reading or Reading()).resolved("gradient")
    generic = prop1_vdot(rd.grad_perp)
    conc = _concrete(generic, fld)
    loop = embedded_closed_loop(fld, rd)
    direct = lyapunov_derivative(prop1_lyapunov(loop), loop)
    if fld.parameters:  # the loop keeps the field's parameters as symbols; fld.J has values
        direct = direct.subs(dict(fld.parameters))
    args = [S.z1, S.z2, S.z3, S.z4, S.k1, S.k2]
    if fld.is_polynomial:
        ok = sp.expand(conc - direct) == 0
        how = "exact (expanded difference is 0)"
    else:
        ok = _numeric_agree(conc, direct, args)
        how = "at 16 seeded random points (relative error < 1e-9)"
    if not ok:
        raise RuntimeError(f"dV/dt for {fld.name}: the specialised generic expression differs "
                           "from the direct derivative of the concrete loop")
    on_circle = {S.z3: sp.cos(S.theta), S.z4: sp.sin(S.theta)}
    vdot = conc.subs(on_circle)
    core, factors = _factor_positive(vdot, GAINS)
    subs = {}
    left = core.free_symbols & set(GAINS)
    if left:
        ps = default_parameter_set("gradient", fld.name)
        subs = {g: sp.Rational(ps.values[g.name]) for g in left}
        core = core.subs(subs)
    return {"vdot": vdot, "core": core, "factors": [sp.sstr(f) for f in factors],
            "substituted": {k.name: float(v) for k, v in subs.items()}, "checked": how,
            "generic": generic}


# --- LaSalle --------------------------------------------------------------------


@lru_cache(maxsize=8)
def lasalle_ratio(grad_perp: str = "minus90") -> dict[str, object]:
    """dM/dt on the set M = 0, divided by |grad J|^2, for the undefined J.

    M = <grad J, [z3, z4]> (``lasalle_function``), dM/dt from
    ``lasalle_derivative`` on system_eq_new. Where grad J != 0 the unit
    headings with M = 0 are ``[z3, z4] = +-[-J_z2, J_z1] / |grad J|``;
    substituting them gives dM/dt = rho |grad J|^2.

    Parameters
    ----------
    grad_perp : {"minus90", "plus90"}
        The reading of grad_perp J.

    Returns
    -------
    dict
        ``rho`` for each of the two headings (sympy.Expr), ``constant``
        (whether rho is free of the state and of J), ``nonzero`` (whether
        rho != 0 for every k1, k2 > 0, decided by SymPy's assumptions on
        positive symbols), ``mdot`` (the generic dM/dt).
    """
    loop = embedded_closed_loop(None, Reading(grad_perp=grad_perp))
    mdot = lasalle_derivative(loop)
    derivs = sorted(mdot.atoms(sp.Derivative), key=sp.default_sort_key)
    names = {}
    for dv in derivs:
        tag = "".join(str(v) for v, k in dv.variable_count for _ in range(k))
        names[dv] = sp.Symbol(f"J_{tag}", real=True)
    p = names[sp.Derivative(S.J(S.z1, S.z2), S.z1)]
    q = names[sp.Derivative(S.J(S.z1, S.z2), S.z2)]
    m = mdot.xreplace(names)
    g = sp.sqrt(p**2 + q**2)
    k1p, k2p = sp.symbols("k1 k2", positive=True)
    rhos = []
    for sgn in (1, -1):
        on_set = m.subs({S.z3: -sgn * q / g, S.z4: sgn * p / g}, simultaneous=True)
        rho = sp.simplify(on_set / (p**2 + q**2))
        rhos.append(rho)
    state = {S.z1, S.z2, *names.values()}
    constant = all(not (r.free_symbols & state) for r in rhos)
    nonzero = constant and all(bool(r.subs({S.k1: k1p, S.k2: k2p}).is_nonzero) for r in rhos)
    return {"rho": rhos, "constant": constant, "nonzero": nonzero, "mdot": mdot}


# --- expression claims --------------------------------------------------------------


_RELATIONS = {"<=0": (-1, False), "<0": (-1, True), ">=0": (1, False), ">0": (1, True)}


def expression_claim(expr: sp.Expr, variables: Sequence[sp.Symbol],
                     ranges: Mapping[str, tuple[float, float]] | None = None, *,
                     relation: str = "<=0", name: str = "expression",
                     positive: Sequence[sp.Symbol] = (),
                     values: Mapping[sp.Symbol, float] | None = None,
                     label: str | None = None) -> tuple[C.InequalitySystem, dict]:
    """Turn ``expr REL 0`` over a box of `variables` into a certifiable system.

    Parameters
    ----------
    expr : sympy.Expr
        The quantity (e.g. dV/dtau of an averaged system).
    variables : sequence of sympy.Symbol
        Its variables; ``z1``, ``z2`` range over the region, the others over
        `ranges`.
    ranges : mapping of str to (float, float), optional
        Ranges of the other variables (by name).
    relation : {"<=0", "<0", ">=0", ">0"}
        The claim.
    name : str
        The claim's name.
    positive : sequence of sympy.Symbol
        Parameters known to be positive: factors that are positive powers of
        them are split off exactly (they do not change the sign).
    values : mapping of sympy.Symbol to float, optional
        Values for the parameters that remain after that.
    label : str, optional
        Label of the quantity (default: from the relation).

    Returns
    -------
    (system, info) : (certify.InequalitySystem, dict)
        ``info`` says which factors were split off and which parameters were
        given values.
    """
    if relation not in _RELATIONS:
        raise ParameterError(f"relation must be one of {', '.join(_RELATIONS)}")
    sign, strict = _RELATIONS[relation]
    core, factors = _factor_positive(as_expr(expr), positive) if positive else (expr, [])
    values = dict(values or {})
    used = {}
    extra = core.free_symbols - set(variables)
    for s in extra:
        if s not in values:
            raise ParameterError(f"{name}: no value for parameter {s}")
        used[s.name] = float(values[s])
    core = core.subs({s: exact_rational(sp.Float(values[s])) if isinstance(values[s], float)
                      else values[s] for s in extra})
    g = sign * core
    ifn, nfn = compile_both([g], list(variables))
    comp = label or (("-" if sign < 0 else "") + f"({name})")
    system = C.InequalitySystem(name, tuple(str(v) for v in variables), (comp,), (strict,),
                                ifn, nfn, dict(ranges or {}))
    return system, {"positive_factors": [sp.sstr(f) for f in factors], "parameter_values": used,
                    "quantity": sp.sstr(g)}


# --- the checks -----------------------------------------------------------------------


def _run(system: C.InequalitySystem, region: C.Region, method: str, *, max_boxes: int,
         grid_n: int, n_extra: int) -> C.CheckResult:
    if method == "grid":
        return C.grid_inequalities(system, region, n=grid_n, n_extra=n_extra)
    return C.interval_inequalities(system, region, max_boxes=max_boxes)


def _with(res: C.CheckResult, claim: str, *, detail: str | None = None, **info) -> C.CheckResult:
    merged = dict(res.info)
    merged.update(info)
    return replace(res, claim=claim, detail=detail if detail is not None else res.detail,
                   info=merged)


def _check_vdot(fd, region, method, budget, grid_n, reading) -> C.CheckResult:
    v = vdot_expression(fd.fld, reading)
    system, info = expression_claim(v["core"], [S.z1, S.z2, S.theta], {"theta": C.THETA_RANGE},
                                    relation="<=0", name="vdot_nonpositive",
                                    label="-dV/dt / k1" if v["factors"] else "-dV/dt")
    res = _run(system, region, method, max_boxes=budget, grid_n=grid_n, n_extra=48)
    fd.cache["vdot_core"] = v["core"]  # for the global verdict (exact factorization)
    par = ("k1 treated as a positive parameter: dV/dt = k1 * W, W certified (for every "
           "k1 > 0); k2 cancels") if "k1" in " ".join(cast(list[str], v["factors"])) else (
        f"gains set to {v['substituted']}")
    return _with(res, "vdot_nonpositive", detail=f"{res.detail}; {par}",
                 expression=sp.sstr(v["generic"]), parameters=par, specialisation_checked=v[
                     "checked"], theta_range=list(C.THETA_RANGE))


def _check_concave(fd, region, method, budget, grid_n) -> C.CheckResult:
    h11, h12, h22 = fd.hess
    ifn, nfn = compile_both([-h11, h11 * h22 - h12**2], [S.z1, S.z2])
    system = C.InequalitySystem("strictly_concave", ("z1", "z2"), ("-J_z1z1", "det H"),
                                (True, True), ifn, nfn)
    res = _run(system, region, method, max_boxes=budget, grid_n=grid_n, n_extra=1)
    extra: dict[str, object] = {}
    if res.status == "fails":
        # look for a point that refutes concavity itself (H not negative semidefinite)
        ifn2, nfn2 = compile_both([-h11, -h22, h11 * h22 - h12**2], [S.z1, S.z2])
        nsd = C.InequalitySystem("concave", ("z1", "z2"), ("-J_z1z1", "-J_z2z2", "det H"),
                                 (False, False, False), ifn2, nfn2)
        r2 = _run(nsd, region, method, max_boxes=budget, grid_n=grid_n, n_extra=1)
        extra["concave"] = r2.status
        if r2.status == "fails":
            res = replace(res, witness=r2.witness, margin=r2.margin)
    if res.witness is not None:
        p = (res.witness["z1"], res.witness["z2"])
        with working_precision(C.WITNESS_PRECISION):
            H = fd.hess_i(exact_ball(p[0]), exact_ball(p[1]))
            det = H[0] * H[2] - H[1] * H[1]
        refutes = bool(H[0] > 0 or H[2] > 0 or det < 0)
        res.witness["hessian"] = [[float(H[0].mid()), float(H[1].mid())],
                                  [float(H[1].mid()), float(H[2].mid())]]
        res.witness["refutes_concavity"] = refutes
        extra["refutes_concavity"] = refutes
    return _with(res, "strictly_concave",
                 detail=res.detail + "; claim: Hessian negative definite (-J_z1z1 > 0 and "
                 "det H > 0), sufficient for strict concavity", **extra)


def _point_witness(p: C.CriticalPoint, **more) -> dict:
    w = {"z1": p.point[0], "z2": p.point[1], "theta": 0.0, "kind": p.kind, "J": p.J,
         "certified": p.certified_by}
    if p.enclosure:
        w["enclosure"] = [list(e) for e in p.enclosure]
    if p.exact:
        w["exact"] = list(p.exact)
    if p.radius is not None:
        w["radius"] = p.radius
        assert p.radius_bounds is not None  # a circle has both
        w["radius_bounds"] = list(p.radius_bounds)
    w.update(more)
    return w


def _check_critical(fd, region, method, budget, grid_n, t0) -> C.CheckResult:
    cs = critical_points(fd.fld, region, method, max_boxes=budget, grid_n=grid_n, _fd=fd)
    cert = [p for p in cs.points if p.certified]
    circles = [p for p in cert if p.radius is not None]
    pts = [p.to_dict() for p in cs.points]
    info = {"critical_points": pts, "search": cs.method, "complete": cs.complete,
            "undecided_boxes": [list(u) for u in cs.undecided][:C.MAX_LISTED],
            "undecided_count": len(cs.undecided)}
    dt = time.perf_counter() - t0
    if circles or len(cert) >= 2:
        non_max = [p for p in cert if not p.is_maximizer]
        w = circles[0] if circles else (non_max[0] if non_max else cert[1])
        radii = ", ".join(f"{c.radius:.6g}" for c in circles)
        why = (f"circle(s) of critical points (radius {radii} m): not isolated" if circles
               else f"{len(cert)} certified critical points")
        return C.CheckResult("unique_critical_point", region, method, "fails", None,
                             _point_witness(w), f"{why}; search: {cs.method}",
                             boxes=cs.boxes or None, time_s=dt, info=info)
    if method == "interval" and cs.complete:
        if len(cert) == 1:
            p = cert[0]
            return C.CheckResult("unique_critical_point", region, method, "holds", None, None,
                                 f"exactly one critical point, at ({p.point[0]:.6g}, "
                                 f"{p.point[1]:.6g}) ({p.kind}); search: {cs.method}",
                                 boxes=cs.boxes or None, time_s=dt, info=info)
        return C.CheckResult("unique_critical_point", region, method, "fails", None, None,
                             f"no critical point in the region; search: {cs.method}",
                             boxes=cs.boxes or None, time_s=dt, info={**info, "no_point": True})
    if method == "interval":
        return C.CheckResult("unique_critical_point", region, method, "undecided", None, None,
                             f"{len(cert)} certified critical point(s), {len(cs.undecided)} "
                             f"undecided box(es); search: {cs.method}", boxes=cs.boxes or None,
                             time_s=dt, info=info)
    return C.CheckResult("unique_critical_point", region, method, "no_violation_found", None,
                         None, f"{len(cert)} certified, {len(cs.points) - len(cert)} approximate "
                         f"critical point(s) found (a grid never proves); search: {cs.method}",
                         time_s=dt, info=info)


def _lasalle_grid_ratio(fd: FieldData, reading: Reading, region: C.Region, n: int) -> dict:
    """dM/dt / |grad J|^2 at the headings with M = 0, on a grid (numeric cross-check)."""
    rd = reading.resolved("gradient")
    loop = embedded_closed_loop(fd.fld, rd)
    mdot = lasalle_derivative(loop)
    ps = default_parameter_set("gradient", fd.fld.name)
    k = {S.k1: ps.values["k1"], S.k2: ps.values["k2"]}
    f = numpy_function([exact_rational(mdot.subs(k))], [S.z1, S.z2, S.z3, S.z4])
    x = np.linspace(region.z1min, region.z1max, n)
    y = np.linspace(region.z2min, region.z2max, n)
    Z1, Z2 = np.meshgrid(x, y, indexing="ij")
    assert fd.grad_np is not None  # set by field_data
    with np.errstate(all="ignore"):
        g1, g2 = (np.broadcast_to(np.asarray(v, dtype=float), Z1.shape)
                  for v in fd.grad_np(Z1, Z2))
        gn = np.hypot(g1, g2)
        ok = region.mask(Z1, Z2) & np.isfinite(gn) & (gn > 1e-6 * (1 + np.nanmax(
            np.where(np.isfinite(gn), gn, 0))))
        ratios = []
        for sgn in (1, -1):
            m = np.broadcast_to(np.asarray(f(Z1, Z2, -sgn * g2 / gn, sgn * g1 / gn)[0],
                                           dtype=float), Z1.shape)
            ratios.append(np.where(ok, m / gn**2, np.nan))
    r = np.concatenate([a[np.isfinite(a)] for a in ratios])
    return {"k2": k[S.k2], "ratio_min": float(r.min()) if r.size else None,
            "ratio_max": float(r.max()) if r.size else None, "points": int(r.size)}


def _check_lasalle(fd, region, method, budget, grid_n, reading, t0) -> C.CheckResult:
    rd = reading.resolved("gradient")
    lr = lasalle_ratio(rd.grad_perp)
    rho = [sp.sstr(r) for r in cast(list[sp.Expr], lr["rho"])]
    cs = critical_points(fd.fld, region, method, max_boxes=budget, grid_n=grid_n, _fd=fd)
    cert = [p for p in cs.points if p.certified]
    # "the source": an isolated maximizer; a circle of maxima is not one point
    isolated_max = ("maximum", "global maximum (degenerate)")
    others = sorted((p for p in cert if p.kind not in isolated_max),
                    key=lambda p: p.is_maximizer)  # non-maximizers first
    unknown = [p for p in cert if p.kind == "degenerate"]
    info = {"rho": rho, "reduction_exact": bool(lr["nonzero"]),
            "critical_points": [p.to_dict() for p in cs.points],
            "other_critical_points": [p.to_dict() for p in others],
            "search": cs.method, "complete": cs.complete}
    if method == "grid":
        info["grid_ratio"] = _lasalle_grid_ratio(fd, reading, region, max(21, grid_n // 4))
    red = ("on M = 0, dM/dt = rho |grad J|^2 with rho = " + " and ".join(sorted(set(rho)))
           + (", nonzero for k2 > 0, so M = dM/dt = 0 forces grad J = 0" if lr["nonzero"]
              else " (not shown nonzero)"))
    dt = time.perf_counter() - t0
    real_others = [p for p in others if p.kind != "degenerate"]
    if real_others:
        w = real_others[0]
        return C.CheckResult(
            "lasalle_only_source", region, method, "fails", None,
            _point_witness(w, M=0.0, Mdot=0.0),
            f"{red}; but J has critical points that are not isolated maximizers: "
            + ", ".join(f"{p.kind} at ({p.point[0]:.6g}, {p.point[1]:.6g})" for p in real_others)
            + "; there the state is an equilibrium with M = dM/dt = 0 for all t (any theta)",
            time_s=dt, info=info)
    if method == "interval" and cs.complete and lr["nonzero"] and not unknown and cert:
        return C.CheckResult(
            "lasalle_only_source", region, method, "holds", None, None,
            f"{red}; every critical point in the region is an isolated maximizer: "
            + ", ".join(f"{p.kind} at ({p.point[0]:.6g}, {p.point[1]:.6g})" for p in cert),
            time_s=dt, info=info)
    if method == "interval":
        why = []
        if not cs.complete:
            why.append(f"critical-point search incomplete ({len(cs.undecided)} undecided)")
        if unknown:
            why.append(f"{len(unknown)} degenerate critical point(s) of undecided type")
        if not lr["nonzero"]:
            why.append("rho not shown nonzero")
        if not cert and cs.complete:
            why.append("no critical point in the region (no source to converge to)")
        return C.CheckResult("lasalle_only_source", region, method, "undecided", None, None,
                             f"{red}; " + "; ".join(why), time_s=dt, info=info)
    return C.CheckResult("lasalle_only_source", region, method, "no_violation_found", None, None,
                         f"{red}; no critical point other than maximizers found (a grid never "
                         "proves)", time_s=dt, info=info)


def _leading_form(P: sp.Poly) -> tuple[sp.Expr, int]:
    n = P.total_degree()
    L = sum(c * S.z1**i * S.z2**j for (i, j), c in P.terms() if i + j == n)
    return as_expr(L), n


def _sos_proper(negJ: sp.Expr) -> str | None:
    """A sum-of-squares properness proof of -J -> infinity, or None.

    If -J = sum c_i q_i^2 (c_i > 0, q_i polynomials), some q_a is a
    non-constant polynomial of one variable x alone, and some q_b has, as a
    polynomial in the other variable y, a non-zero constant leading
    coefficient (degree >= 1), then -J -> infinity: bounded -J bounds q_a,
    hence x, hence every coefficient of q_b in y, so bounded q_b bounds y.
    """
    terms = sp.Add.make_args(negJ)
    qs = []
    for t in terms:
        coeff, rest = t.as_coeff_Mul()
        if not coeff.is_positive:
            return None
        base, ex = rest.as_base_exp()
        if not (ex.is_Integer and ex % 2 == 0 and ex > 0):
            return None
        q = base ** (ex // 2)
        if not q.is_polynomial(S.z1, S.z2):
            return None
        qs.append(sp.expand(q))
    for x, y in ((S.z1, S.z2), (S.z2, S.z1)):
        qa = [q for q in qs if q.free_symbols == {x} and sp.Poly(q, x).degree() >= 1]
        if not qa:
            continue
        for q in qs:
            if y not in q.free_symbols:
                continue
            P = sp.Poly(q, y)
            if P.degree() >= 1 and P.LC().is_number and P.LC() != 0:
                return (f"-J = sum of c_i q_i^2 with c_i > 0; q = {sp.sstr(qa[0])} depends on {x} "
                        f"alone and q = {sp.sstr(q)} has constant leading coefficient in {y}: "
                        f"bounded -J bounds {x}, then {y}, so -J -> infinity")
    return None


def _circle_evidence(fd: FieldData, region: C.Region, center) -> list[list[float | None]]:
    r0 = max(abs(v) for v in region.bounds) or 1.0
    assert fd.J_np is not None  # set by field_data
    out: list[list[float | None]] = []
    ang = np.linspace(-math.pi, math.pi, 721)
    for k in range(0, 11, 2):
        r = r0 * 2.0**k
        with np.errstate(all="ignore"):
            v = -np.asarray(fd.J_np(center[0] + r * np.cos(ang), center[1] + r * np.sin(ang))[0],
                            dtype=float)
        v = np.broadcast_to(v, ang.shape)
        out.append([r, float(np.nanmin(v)) if np.isfinite(v).any() else None])
    return out


def _bounded_ray(fd: FieldData, center) -> dict | None:
    """A ray from `center` on which -J stays bounded, certified at s = 1/t in [0, s0]."""
    cx, cy = (sp.Rational(c) for c in center)
    for ux, uy in ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)):
        h = (-fd.J).subs({S.z1: cx + ux / _S, S.z2: cy + uy / _S}, simultaneous=True)
        h = sp.expand(sp.powsimp(h, force=False))
        if sp.count_ops(h) > 2000:
            continue
        try:
            ifn, _ = compile_both([h], [_S])
        except (TypeError, KeyError):
            continue
        t0 = 100.0 * max(1.0, abs(float(cx)), abs(float(cy)))
        with working_precision(128):
            v = ifn(ball(0.0, 1.0 / t0))[0]
        if v.is_finite():
            return {"direction": [ux, uy], "t_from": t0, "bound": [C.lower(v), C.upper(v)],
                    "point": [float(cx) + ux * t0, float(cy) + uy * t0]}
    return None


def _check_radial(fd, region, method, budget, t0) -> C.CheckResult:
    center = tuple(fd.fld.center)
    negJ = -fd.J
    info: dict[str, object] = {}
    dt = lambda: time.perf_counter() - t0  # noqa: E731
    if fd.J.is_polynomial(S.z1, S.z2):
        P = sp.Poly(negJ, S.z1, S.z2)
        L, n = _leading_form(P)
        info["leading_form"] = sp.sstr(L)
        info["degree"] = n
        if n == 0:
            return C.CheckResult("radially_unbounded", region, method, "fails", None,
                                 {"z1": 1e6, "z2": 0.0, "value": float(-fd.J)},
                                 "J is constant", time_s=dt(), info=info)
        # directions up to scale: u = (1, t) and u = (t, 1), t in [-1, 1] (L is homogeneous)
        charts = [L.subs({S.z1: 1, S.z2: _T}), L.subs({S.z1: _T, S.z2: 1})]
        ifn, nfn = compile_both(charts, [_T])
        labels = ("L(1, t)", "L(t, 1)")
        sys_pd = C.InequalitySystem("leading_form_positive", ("t",), labels, (True, True),
                                    ifn, nfn, {"t": (-1.0, 1.0)})
        sys_psd = C.InequalitySystem("leading_form_nonnegative", ("t",), labels,
                                     (False, False), ifn, nfn, {"t": (-1.0, 1.0)})

        def run(system):
            if method == "interval":
                return C.interval_inequalities(system, region, max_boxes=min(budget, 4000))
            return C.grid_inequalities(system, region, n=2, n_extra=2001)

        pd = run(sys_pd)
        info["leading_form_check"] = {"status": pd.status, "margin": pd.margin}
        if pd.status == "holds":
            return C.CheckResult(
                "radially_unbounded", region, method, "holds", pd.margin, None,
                f"the leading form L = {sp.sstr(L)} of -J (degree {n}) is positive definite: "
                f"L(1, t) and L(t, 1) >= {pd.margin:.6g} for t in [-1, 1] (interval "
                f"arithmetic), so -J >= c |z|^{n} - C", boxes=pd.boxes, time_s=dt(), info=info)
        psd = run(sys_psd)
        if psd.status == "fails":
            t = psd.witness["t"]
            u = (1.0, t) if psd.witness["quantity"] == labels[0] else (t, 1.0)
            lv = psd.witness["value"]
            R = 1e3 * max(1.0, max(abs(b) for b in region.bounds))
            with working_precision(C.WITNESS_PRECISION):
                jv = fd.J_i(exact_ball(R * u[0]), exact_ball(R * u[1]))[0]
            w = {"z1": R * u[0], "z2": R * u[1], "direction": list(u), "quantity": "-J",
                 "value": -float(jv.mid()), "leading_form_value": lv,
                 "certified": f"L(u) in {psd.witness['enclosure']} < 0 at the exact direction "
                              "u (interval arithmetic): -J -> -infinity along the ray t u"}
            return C.CheckResult("radially_unbounded", region, method, "fails", lv, w,
                                 f"the leading form L = {sp.sstr(L)} of -J is negative along "
                                 "the witness direction, so -J -> -infinity there",
                                 time_s=dt(), info=info)
        semidef = psd.status in ("holds", "no_violation_found")
        info["leading_form_semidefinite"] = semidef
        sos = _sos_proper(negJ)
        evid = _circle_evidence(fd, region, center)
        info["circle_minima"] = evid
        zero_dir = None
        if pd.witness:
            t = pd.witness["t"]
            zero_dir = (1.0, t) if pd.witness["quantity"] == labels[0] else (t, 1.0)
            info["leading_form_zero_direction"] = list(zero_dir)
        if method == "grid" and pd.status == "no_violation_found":
            zero_dir = None
            semidef = False
        note = (f"the leading form L = {sp.sstr(L)} of -J is only positive semidefinite "
                f"(it vanishes in the direction {zero_dir})" if semidef and zero_dir is not None
                else f"the leading form L = {sp.sstr(L)} of -J is positive at every sampled "
                     "direction (a grid never proves)" if method == "grid"
                else f"the leading form L = {sp.sstr(L)} of -J is not shown definite")
        if sos is not None:
            info["proof"] = sos
            if method == "interval":
                return C.CheckResult("radially_unbounded", region, method, "holds", None, None,
                                     f"{note}, so the leading form is inconclusive; {sos}",
                                     time_s=dt(), info=info)
            return C.CheckResult("radially_unbounded", region, method, "no_violation_found", None,
                                 None, f"{note}; symbolic: {sos} (grid mode reports no proof)",
                                 time_s=dt(), info=info)
        status = "undecided" if method == "interval" else "no_violation_found"
        return C.CheckResult("radially_unbounded", region, method, status, None, None,
                             f"{note}; no proof found; circle minima of -J (evidence only): "
                             + ", ".join(f"r={r:g}: {m:.4g}" for r, m in evid if m is not None),
                             time_s=dt(), info=info)
    ray = _bounded_ray(fd, center)
    evid = _circle_evidence(fd, region, center)
    info["circle_minima"] = evid
    if ray is not None:
        lo, hi = ray["bound"]
        with working_precision(C.WITNESS_PRECISION):
            jv = fd.J_i(exact_ball(ray["point"][0]), exact_ball(ray["point"][1]))[0]
        w = {"z1": ray["point"][0], "z2": ray["point"][1], "quantity": "-J",
             "value": -float(jv.mid()), "direction": ray["direction"], "bound": ray["bound"],
             "certified": (f"with s = 1/t, -J(c + t u) lies in [{lo:.6g}, {hi:.6g}] for all "
                           f"t >= {ray['t_from']:g} (ball arithmetic on s in [0, 1/t0])")}
        info["bounded_ray"] = ray
        return C.CheckResult("radially_unbounded", region, method, "fails", -hi, w,
                             f"-J stays in [{lo:.6g}, {hi:.6g}] along the whole ray from "
                             f"({ray['point'][0]:g}, {ray['point'][1]:g}) in direction "
                             f"{tuple(ray['direction'])}: J does not decay to -infinity",
                             time_s=dt(), info=info)
    status = "undecided" if method == "interval" else "no_violation_found"
    return C.CheckResult("radially_unbounded", region, method, status, None, None,
                         "not a polynomial and no bounded ray found; circle minima of -J "
                         "(evidence only): " + ", ".join(f"r={r:g}: {m:.4g}" for r, m in evid
                                                         if m is not None),
                         time_s=dt(), info=info)


def _check_quadratic(fd, region, method, grid_n, t0) -> C.CheckResult:
    J = fd.J
    dt = lambda: time.perf_counter() - t0  # noqa: E731
    reason = None
    if method == "interval":
        if not J.is_polynomial(S.z1, S.z2):
            reason = "J is not a polynomial"
        elif sp.Poly(J, S.z1, S.z2).total_degree() > 2:
            reason = f"J is a polynomial of degree {sp.Poly(J, S.z1, S.z2).total_degree()}"
        else:
            h11, h12, h22 = (sp.expand(h) for h in fd.hess)
            if h12 != 0:
                reason = f"J has a cross term (J_z1z2 = {sp.sstr(h12)})"
            elif not (h11 < 0 and h22 < 0):
                reason = f"J_z1z1 = {sp.sstr(h11)}, J_z2z2 = {sp.sstr(h22)}: not both negative"
            else:
                c1, c2 = -h11 / 2, -h22 / 2
                zs = sp.solve(list(fd.grad), [S.z1, S.z2], dict=True)[0]
                Js = J.subs(zs)
                # eq:quadratic_J: J = J* - c1 (z1 - z1*)^2 - c2 (z2 - z2*)^2
                form = Js - c1 * (S.z1 - zs[S.z1]) ** 2 - c2 * (S.z2 - zs[S.z2]) ** 2
                assert sp.expand(J - form) == 0
                info = {"c1": float(c1), "c2": float(c2),
                        "z_star": [float(zs[S.z1]), float(zs[S.z2])], "J_star": float(Js)}
                return C.CheckResult(
                    "quadratic_hypothesis", region, method, "holds", float(min(c1, c2)), None,
                    f"J = J* - c1 (z1 - z1*)^2 - c2 (z2 - z2*)^2 exactly (expanded difference "
                    f"0), c1 = {float(c1):g}, c2 = {float(c2):g} > 0, z* = "
                    f"({float(zs[S.z1]):g}, {float(zs[S.z2]):g}), J* = {float(Js):g} "
                    "(eq:quadratic_J)", time_s=dt(), info=info)
    # witness: where J differs from eq:quadratic_J's form or its Hessian is wrong
    x = np.linspace(region.z1min, region.z1max, 21 if method == "interval" else grid_n)
    y = np.linspace(region.z2min, region.z2max, len(x))
    pts = [(float(a), float(b)) for a in x for b in y[:: max(1, len(y) // 21)]]
    pts = [p for p in pts if region.contains(*p)]
    with working_precision(C.WITNESS_PRECISION):
        p0 = pts[0]
        H0 = fd.hess_i(exact_ball(p0[0]), exact_ball(p0[1]))
        for p in pts:
            H = fd.hess_i(exact_ball(p[0]), exact_ball(p[1]))
            if not all(v.is_finite() for v in H):
                continue
            d11, d22 = H[0] - H0[0], H[2] - H0[2]
            checks = [("J_z1z2", H[1], not H[1].contains(0)), ("J_z1z1", H[0], H[0] >= 0),
                      ("J_z2z2", H[2], H[2] >= 0),
                      ("J_z1z1(p) - J_z1z1(p0)", d11, not d11.contains(0)),
                      ("J_z2z2(p) - J_z2z2(p0)", d22, not d22.contains(0))]
            for label, val, bad in checks:
                if bad:
                    w = {"z1": p[0], "z2": p[1], "quantity": label, "value": float(val.mid()),
                         "enclosure": [C.lower(val), C.upper(val)], "reference_point": list(p0),
                         "certified": f"arb at {C.WITNESS_PRECISION} bits: {label} = "
                                      f"{float(val.mid()):.6g}"}
                    why = {"J_z1z2": "a cross term z1 z2 (eq:quadratic_J has none)",
                           "J_z1z1": "J_z1z1 >= 0 (c1 > 0 fails)",
                           "J_z2z2": "J_z2z2 >= 0 (c2 > 0 fails)"}.get(
                        label, "a Hessian that is not constant (J is not quadratic)")
                    lead = f"{reason}; " if reason else ""
                    return C.CheckResult("quadratic_hypothesis", region, method, "fails", None, w,
                                         f"not of the form eq:quadratic_J: {lead}witness: {why}",
                                         time_s=dt(), info={})
    status = "undecided" if method == "interval" else "no_violation_found"
    return C.CheckResult("quadratic_hypothesis", region, method, status, None, None,
                         "no witness found among the sampled points", time_s=dt())


#: Range of the positive parameters C_z1, C_z2, c1, c2 over which dV/dtau <= 0 is certified.
PARAMETER_RANGE = (1e-2, 1e2)


@lru_cache(maxsize=2)
def averaged_vdot() -> dict[str, object] | None:
    """dV/dtau of the Appendix's averaged system, from :mod:`sourceseek.symbolic.averaging`.

    V is ``averaging.prop2_lyapunov()``; the system is the printed matrix
    (``averaging.paper_averaged_system()``), and the one the Appendix's own
    procedure gives (``averaging.appendix_averaged_system()``) is compared.

    Returns
    -------
    dict or None
        ``expr`` (dV/dtau, factored, z5 = cos theta, z6 = sin theta), ``states``,
        ``same_for_derived`` (whether the derived system has the same dV/dtau);
        None when :mod:`sourceseek.symbolic.averaging` is not available.
    """
    try:
        from sourceseek.symbolic import averaging as AV
    except ImportError:  # pragma: no cover - the module ships with the package
        return None
    V = AV.prop2_lyapunov()
    printed = AV.paper_averaged_system()
    derived = AV.appendix_averaged_system()
    vd = sp.factor(sp.simplify(printed.lie_derivative(V)))
    vd_derived = sp.factor(sp.simplify(derived.lie_derivative(V)))
    z5, z6 = printed.states[2], printed.states[3]
    on_circle = {z5: sp.cos(S.theta), z6: sp.sin(S.theta)}
    return {"expr": vd.subs(on_circle), "printed": vd, "states": printed.states,
            "same_for_derived": sp.simplify(vd - vd_derived) == 0,
            "derived": vd_derived, "source": printed.source}


def _averaged_claim(region: C.Region, method: str, budget: int, grid_n: int,
                    t0: float) -> C.CheckResult | None:
    """dV/dtau <= 0 of the averaged system (Appendix), for every heading and parameter box."""
    av = averaged_vdot()
    if av is None:
        return None
    states = cast(Sequence[sp.Symbol], av["states"])
    zt1a, zt2a = states[0], states[1]
    params = [S.C_z1, S.C_z2, S.c1, S.c2]
    variables = [zt1a, zt2a, S.theta, *params]
    ranges = {zt1a.name: (region.z1min, region.z1max), zt2a.name: (region.z2min, region.z2max),
              "theta": C.THETA_RANGE, **{p.name: PARAMETER_RANGE for p in params}}
    system, info = expression_claim(av["expr"], variables, ranges, relation="<=0",
                                    name="averaged_vdot_nonpositive",
                                    positive=(S.a, S.k1, S.k2, S.omega0), label="-dV/dtau")
    if method == "grid":
        res = C.grid_inequalities(system, region, n=6, n_extra=6)
    else:
        res = C.interval_inequalities(system, region, max_boxes=budget)
    detail = (f"{res.detail}; dV/dtau = {sp.sstr(av['printed'])} (V and the averaged system "
              f"from sourceseek.symbolic.averaging: {av['source']}); a, k1, omega0 split off as "
              f"positive "
              f"factors; C_z1, C_z2, c1, c2 range over [{PARAMETER_RANGE[0]:g}, "
              f"{PARAMETER_RANGE[1]:g}]; z~avg over the region's box, theta~avg over a full turn")
    if not av["same_for_derived"]:
        detail += f"; the Appendix-derived system gives dV/dtau = {sp.sstr(av['derived'])}"
    return _with(res, "averaged_vdot_nonpositive", detail=detail, **info,
                 same_for_derived_system=bool(av["same_for_derived"]),
                 expression=sp.sstr(av["printed"]))


@dataclass(frozen=True)
class FieldCheck:
    """Every check of one field on one region by one method.

    Attributes
    ----------
    field : Field
        The field.
    region : certify.Region
        The region.
    method : str
        ``grid`` or ``interval``.
    checks : dict of str to certify.CheckResult
        By claim name (:data:`certify.CLAIMS` first, then the Prop. 2 checks).
    time_s : float
        Total wall time [s].
    scope : str
        ``global`` (whole plane) or ``region`` (the region only).
    """

    field: Field
    region: C.Region
    method: str
    checks: dict
    time_s: float
    scope: str = "region"

    def to_dict(self) -> dict[str, object]:
        """The JSON of ``sourceseek check --json``."""
        return {
            "scope": self.scope,
            "scope_detail": (("the field's whole active area (" + self.field.active_region
                              + ")" if self.field.d_min is not None else "the whole plane")
                             if self.scope == "global" else "the region only"),
            "field": self.field.name if self.field.name != "expr" else sp.sstr(self.field.J),
            "expression": sp.sstr(self.field.J),
            "region": self.region.bounds,
            "region_detail": self.region.to_dict(),
            "method": self.method,
            "checks": {k: v.to_dict() for k, v in self.checks.items()},
            "time_s": round(self.time_s, 4),
        }


#: Where the domain of definition is searched for a point outside it, for a global verdict:
#: boxes [-R, R]^2 (and the region itself), each on a grid of _DOMAIN_GRID^2 points.
_DOMAIN_RADII = (5.0, 50.0, 500.0, 5000.0)
_DOMAIN_GRID = 201


def domain_violation(fld: Field, region: C.Region, scope: str
                     ) -> tuple[dict, str] | None:
    """A point of the scope where J is undefined or not twice differentiable, if one is found.

    The guards of the field (:meth:`~sourceseek.symbolic.fields.Field.domain_guards`: a
    denominator must not vanish, the argument of a logarithm or fractional power must be
    positive; :meth:`~sourceseek.symbolic.fields.Field.smoothness_guards`: the argument of
    ``abs`` must not vanish) are searched on grids over the region and, for a global scope,
    over growing boxes. A candidate is confirmed exactly (SymPy, 50 digits) before it is
    returned; a guard that changes sign on the grid vanishes on the segment between the two
    points (it is continuous where it is defined), and the point of the pair with the smaller
    value is the witness.

    Parameters
    ----------
    fld : Field
        The field.
    region : certify.Region
        The region (the inner box of a global proof).
    scope : {"global", "region"}
        Where J must be defined.

    Returns
    -------
    (dict, str) or None
        The witness (``z1``, ``z2``, ``guard``, ``value``, ``confirmed``) and the reason in
        words; None when no violation was found (which, for an unbounded search, is not a
        proof that there is none: the certification that follows decides).
    """
    guards = [(g, k, "domain") for g, k in fld.domain_guards()]
    guards += [(g, k, "kink") for g, k in fld.smoothness_guards()]
    if not guards:
        return None
    boxes = [(region.z1min, region.z1max, region.z2min, region.z2max)]
    if scope == "global":
        boxes += [(-R, R, -R, R) for R in _DOMAIN_RADII]
    for g, kind, what in guards:
        g = g.subs(fld.parameters) if getattr(fld, "parameters", None) else g
        f = numpy_function(g, (S.z1, S.z2))
        for b in boxes:
            u = np.linspace(b[0], b[1], _DOMAIN_GRID)
            v = np.linspace(b[2], b[3], _DOMAIN_GRID)
            Z1, Z2 = np.meshgrid(u, v, indexing="ij")
            with np.errstate(all="ignore"):
                G_ = np.broadcast_to(np.asarray(f(Z1, Z2), dtype=complex), Z1.shape)
            if scope == "region":
                inside = np.array([region.contains(float(a), float(c)) for a, c in
                                   zip(Z1.ravel(), Z2.ravel(), strict=True)]).reshape(Z1.shape)
            else:  # the whole plane, less the inactive disk of a field with an active area
                inside = np.ones(Z1.shape, dtype=bool)
                if region.exclude_center is not None and region.exclude_radius:
                    xc, yc = region.exclude_center
                    inside = np.hypot(Z1 - xc, Z2 - yc) >= region.exclude_radius
            real = np.isfinite(G_.real) & (np.abs(G_.imag) < 1e-12) & inside
            vals = np.where(real, G_.real, np.nan)
            if kind == "positive":
                bad = real & (vals <= 0)
            else:  # nonzero: an exact zero, or a sign change between grid neighbours
                bad = real & (vals == 0)
                for axis in (0, 1):
                    a_ = np.take(vals, range(vals.shape[axis] - 1), axis=axis)
                    c_ = np.take(vals, range(1, vals.shape[axis]), axis=axis)
                    flip = np.zeros(vals.shape, dtype=bool)
                    sl = [slice(None), slice(None)]
                    sl[axis] = slice(0, vals.shape[axis] - 1)
                    flip[tuple(sl)] = (a_ * c_ < 0) & (np.abs(a_) <= np.abs(c_))
                    sl[axis] = slice(1, vals.shape[axis])
                    flip2 = np.zeros(vals.shape, dtype=bool)
                    flip2[tuple(sl)] = (a_ * c_ < 0) & (np.abs(c_) < np.abs(a_))
                    bad |= flip | flip2
            if not bad.any():
                continue
            i, j = np.argwhere(bad)[0]
            z1, z2 = float(Z1[i, j]), float(Z2[i, j])
            exact = sp.N(g.subs({S.z1: sp.Rational(z1), S.z2: sp.Rational(z2)}), 50)
            val = float(exact) if exact.is_real else float("nan")
            ok = (exact.is_real and (exact <= 0 if kind == "positive" else True))
            if kind == "positive" and not ok:
                continue
            need = {"positive": "> 0", "nonzero": "!= 0"}[kind]
            fault = "J is undefined" if what == "domain" else "J has a kink"
            if kind == "positive" or vals[i, j] == 0:
                seen = f"{sp.sstr(g)} = {val:.6g} at ({z1:g}, {z2:g})"
            else:
                seen = f"it changes sign next to ({z1:g}, {z2:g}), so it vanishes there"
            why = f"{sp.sstr(g)} {need} is needed ({fault} where it fails), and {seen}"
            return ({"z1": z1, "z2": z2, "guard": sp.sstr(g), "value": val,
                     "confirmed": "exact (50 digits)" if kind == "positive" else
                     "sign change between grid neighbours (continuity)"}, why)
    return None


def _smooth_on(fld: Field, region: C.Region) -> Field:
    """The field with each kink resolved by its sign on `region`, where none lies in it.

    Called only after :func:`domain_violation` found no kink in the scope: there each
    ``abs(g)`` is ``s g`` with the constant sign s of g (taken at the region's center),
    so the hypotheses are certified on a smooth expression equal to J there. Where the
    sign of g is not constant after all, the certification of that smooth expression
    would not be about J: such a region has a zero of g, which the search looks for first.
    """
    kinks = [g for g, _ in fld.smoothness_guards()]
    if not kinks:
        return fld
    c = {S.z1: sp.Rational((region.z1min + region.z1max) / 2),
         S.z2: sp.Rational((region.z2min + region.z2max) / 2)}
    reps = {}
    for node in sp.preorder_traversal(fld.expr):
        if isinstance(node, sp.Abs) and node.args[0].free_symbols:
            sgn = sp.sign(sp.N(node.args[0].subs(dict(fld.parameters)).subs(c), 30))
            reps[node] = sgn * node.args[0]
    if not reps or any(v.has(sp.sign, sp.Heaviside, sp.Min, sp.Max) for v in reps.values()):
        return fld
    return replace(fld, expr=fld.expr.xreplace(reps))


def check_field(fld: Field | str, region: C.Region | Sequence[float] | None = None,
                method: str = "interval", *, max_boxes: int = 20000, grid_n: int = 101,
                reading: Reading | None = None, claims: Sequence[str] | None = None,
                scope: str | None = None) -> FieldCheck:
    """Run every check on a field.

    Parameters
    ----------
    fld : Field or str
        The field or its name/expression.
    region : certify.Region or sequence of 4 floats, optional
        The region (default :func:`default_region`).
    method : {"interval", "grid"}
        Certification method.
    max_boxes : int
        Interval budget per check.
    grid_n : int
        Grid points per axis (grid method).
    reading : Reading, optional
        Reading of the text (grad_perp).
    claims : sequence of str, optional
        Subset of checks to run (default: all).
    scope : {"global", "region"}, optional
        ``global`` (the default when no region is given and the method is
        ``interval``): each hypothesis over the whole plane and every heading,
        the region serving as the inner box of the proof
        (:mod:`sourceseek.studies.global_checks`). ``region`` (the default when a
        region is given, and always for the grid method): on the region only.

    Returns
    -------
    FieldCheck
    """
    with symbolic_time_limit(f"checking the field {getattr(fld, 'name', fld)!r}"):
        return _check_field(fld, region, method, max_boxes=max_boxes, grid_n=grid_n,
                            reading=reading, claims=claims, scope=scope)


def _check_field(fld, region, method, *, max_boxes, grid_n, reading, claims,
                 scope=None) -> FieldCheck:
    if method not in C.METHODS:
        raise ParameterError(f"method must be one of {', '.join(C.METHODS)}, got {method!r}")
    t_all = time.perf_counter()
    fld = get_field(fld) if isinstance(fld, str) else fld
    if region is None:
        reg = default_region(fld)
    elif isinstance(region, C.Region):
        reg = region
    else:
        reg = make_region(fld, region)
    rd = reading or Reading()
    if scope is None:
        scope = "global" if region is None and method == "interval" else "region"
    if scope not in C.SCOPES:
        raise ParameterError(f"scope must be one of {', '.join(C.SCOPES)}, got {scope!r}")
    if scope == "global" and method != "interval":
        raise ParameterError("a global verdict needs --method interval (a grid never proves)")
    want = list(claims) if claims else [*C.CLAIMS, "quadratic_hypothesis",
                                         "averaged_vdot_nonpositive"]
    # the hypotheses speak of a twice-differentiable J on the whole scope: a point where J
    # is undefined or has a kink refutes each of them there, before any certification
    dom = domain_violation(fld, reg, scope)
    if dom is not None:
        witness, why = dom
        names = [n for n in want if n != "averaged_vdot_nonpositive"]
        if "strictly_concave" in names and "hessian_negative_definite" not in names:
            names.insert(names.index("strictly_concave") + 1, "hessian_negative_definite")
        where = "the whole plane" if scope == "global" else "the region"
        out_d = {n: C.CheckResult(n, reg, method, "fails", None, witness,
                                  f"J is not twice differentiable on {where}: {why}",
                                  time_s=time.perf_counter() - t_all,
                                  info={"decided_by": "domain of definition"}, scope=scope)
                 for n in names}
        return FieldCheck(fld, reg, method, out_d, time.perf_counter() - t_all, scope)
    fld = _smooth_on(fld, reg)
    fd = field_data(fld)
    if "hessian_negative_definite" in want:  # computed with strictly_concave
        want = [w for w in want if w != "hessian_negative_definite"]
        if "strictly_concave" not in want:
            want.append("strictly_concave")
    out: dict[str, C.CheckResult] = {}
    r: C.CheckResult | None
    for name in want:
        t0 = time.perf_counter()
        if name == "vdot_nonpositive":
            r = _check_vdot(fd, reg, method, max_boxes, grid_n, rd)
        elif name == "lasalle_only_source":
            r = _check_lasalle(fd, reg, method, max_boxes, grid_n * 2, rd, t0)
        elif name == "strictly_concave":
            r = _check_concave(fd, reg, method, max_boxes, grid_n * 2)
        elif name == "radially_unbounded":
            r = _check_radial(fd, reg, method, max_boxes, t0)
        elif name == "unique_critical_point":
            r = _check_critical(fd, reg, method, max_boxes, grid_n * 2, t0)
        elif name == "quadratic_hypothesis":
            r = _check_quadratic(fd, reg, method, grid_n, t0)
        elif name == "averaged_vdot_nonpositive":
            # the Appendix averages the loop for eq:quadratic_J only: skip other fields
            q = out.get("quadratic_hypothesis") or _check_quadratic(fd, reg, method, grid_n, t0)
            if q.status == "fails":
                continue
            r = _averaged_claim(reg, method, max_boxes, grid_n, t0)
            if r is None:
                continue
        else:
            raise ParameterError(f"unknown check {name!r}")
        out[name] = replace(r, time_s=time.perf_counter() - t0)
    if scope == "global":
        av = averaged_vdot() if "averaged_vdot_nonpositive" in out else None
        lr = lasalle_ratio(rd.resolved("gradient").grad_perp)
        extra = {"vdot_core": fd.cache.get("vdot_core"),
                 "averaged_core": (_factor_positive(av["expr"], (S.a, S.k1, S.k2, S.omega0))[0]
                                   if av is not None else None),
                 "lasalle_nonzero": bool(lr["nonzero"])}
        out = G.globalize(fd, out, reg, max_boxes, extra)
    elif "strictly_concave" in out:
        sc, hnd = G.concavity_on_region(fd, out["strictly_concave"])
        out = {k: v for k, v in out.items()}
        out["strictly_concave"] = sc
        items = list(out.items())
        i = [k for k, _ in items].index("strictly_concave")
        items.insert(i + 1, ("hessian_negative_definite", hnd))
        out = dict(items)
    return FieldCheck(fld, reg, method, out, time.perf_counter() - t_all, scope)
