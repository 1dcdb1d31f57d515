"""Executable proof for the second-order phase-locked averaged model (quadratic map of Sec. V).

The model (:mod:`sourceseek.symbolic.averaging_second_order`) is derived from the ESC loop
(eq:ESC_control_laws with the washout) by the next order of the near-identity
transformation in the phase-locked frame. This proof checks, step by step:

1. the model's first-order part is the first-order corrected model;
2. with C_z1 = C_z2 (the Sec. V set), the centre's second-order field is
   F2 = alpha c + beta c_perp with alpha, beta polynomials (checked by exact division), so
   with V = |c|^2 = J* - J(c) the model gives dV/dt = -2 |c|^2 (mu - alpha / omega0),
   mu = k1^2 C a cos^2(psi0) > 0 (an identity), and the source c = 0 is an equilibrium
   for every washout state;
3. on the set |c| <= r, eta in H_r = [-r^2 - rho0^2 - delta, -rho0^2 + delta], bounds on
   |alpha| and on the washout's second-order term by the triangle inequality over their
   coefficients on the box |c1|, |c2| <= r (rigorous, crude) give a frequency omega_min
   above which the set is forward invariant and dV/dt <= -mu V (Lyapunov, exponential):
   the model's centre converges to the source;
4. with the measured averaging error e2(omega0) of the model against the full loop
   (:func:`sourceseek.studies.averaging_error.averaging_error_sweep`), the full loop's
   one-period average stays, on the measured horizon, within e2 of the model's, so it
   enters the ball of radius ``|zhat_avg(T)| + e2`` about the source: practical convergence
   on [0, T], with the radius stated. The averaging error is a finite-horizon bound; the
   proof says nothing beyond T.

Run standalone: ``python -m sourceseek.proofs.locked2 [--json]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
import sys
from typing import TypedDict

import numpy as np
import sympy as sp

from sourceseek.core.readings import Reading
from sourceseek.symbolic import averaging_second_order as A2
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.averaging import etab, zb1, zb2
from sourceseek.symbolic.fields import FIELDS
from sourceseek.symbolic.proof import Proof, check_identity, definition, implication, proof_main

PROOF_ID = "locked2"
TITLE = "The second-order phase-locked averaged ESC model: convergence and practical convergence"
STATEMENT = (
    "For the quadratic map J = -z1^2 - z2^2 of Sec. V, dither amplitude a*omega0 and k2 a > 1, "
    "the second-order phase-locked averaged model's centre converges exponentially to the "
    "source from the disc |c| <= r for omega0 above a stated bound; with the measured "
    "averaging error e2(omega0), the full loop's one-period average enters a ball of stated "
    "radius about the source within the measured horizon."
)
HYPOTHESES = [
    "J = -z1^2 - z2^2 (the quadratic map of Sec. V)",
    "dither amplitude a*omega0 (reading dither_amplitude = a_omega0), k2 a > 1 (locking)",
    "C_z1 = C_z2 (the Sec. V set)",
    "the averaging error is the one measured on [0, T] (finite horizon)",
]


class _Measure(TypedDict):
    ic: tuple[float, float, float]
    omega0: tuple[float, ...]
    T: float


#: The Sec. V ESC parameters and the run whose measured error enters step 4.
SEC5 = {"k1": 1.0, "k2": 20.0, "a": 0.2, "h": 3.0, "C_z1": 0.5, "C_z2": 0.5}
MEASURE: _Measure = {"ic": (-7.0, 6.0, 90.0), "omega0": (100.0, 200.0, 400.0), "T": 20.0}
#: Margin of the washout interval H_r beyond the range of the averaged J on the box.
DELTA = 1.0


def _rational(x: sp.Expr) -> sp.Expr:
    """Expand and cancel (a rational-function identity, sqrt(...) as one generator)."""
    return sp.cancel(sp.expand(x))


def _abs_bound(poly: sp.Expr, bounds: dict) -> float:
    """Sum |coefficient| * prod bound^exponent: a bound on |poly| over the box (triangle)."""
    P = sp.Poly(sp.expand(poly), *bounds)
    tot = 0.0
    for mon, co in zip(P.monoms(), P.coeffs(), strict=True):
        tot += abs(float(co)) * math.prod(float(bounds[s]) ** e
                                          for s, e in zip(bounds, mon, strict=True))
    return tot


def build_proof(reading: Reading | None = None) -> Proof:
    """Build and check every step of the proof.

    Parameters
    ----------
    reading : Reading, optional
        Reading of the ESC law (default: the paper's, with the washout steady for the
        measured step; the model's equations do not depend on the washout's initial state).

    Returns
    -------
    Proof
    """
    rd = (reading or Reading(washout_init="steady")).resolved("esc")
    proof = Proof(PROOF_ID, TITLE, STATEMENT, list(HYPOTHESES),
                  context={"reading": rd.to_dict(), "J": "-z1^2 - z2^2"})
    try:
        m2 = A2.second_order_locked_model(FIELDS["quadratic"], rd)
    except ValueError as exc:
        proof.add(implication("model", "the second-order locked model applies", False,
                              detail=f"not applicable under this reading: {exc}"))
        proof.conclusion = f"The second-order locked model does not apply: {exc}"
        return proof
    pl = m2.first
    iso = {S.C_z2: S.C_z1}
    c0 = pl.psi0["cos"]
    k1, a, C, w0 = S.k1, S.a, S.C_z1, S.omega0
    proof.add(check_identity(
        "first_order_part", "the first-order part Fbar1 of the model is the first-order "
        "corrected model", sp.Matrix(m2.F1), sp.Matrix(pl.rhs), label="eq:ESC_control_laws",
        simplifier=sp.simplify,
        detail="both derived from the closed loop independently (harmonic balance of the "
               "near-identity transformation, and the first-order phase-locked average)"))
    F2c = [sp.expand(f.subs(iso)) for f in m2.F2[:2]]
    proof.add(definition("F2", "the second-order field of the centre (C_z1 = C_z2): "
                         "d cbar/dt = Fbar1 + Fbar2 / omega0", sp.Matrix(F2c)))
    # F2 = alpha c + beta c_perp: alpha = c.F2/|c|^2, beta = c_perp.F2/|c|^2, exact division
    rho2 = zb1**2 + zb2**2
    alpha, rem_a = sp.div(sp.expand(zb1 * F2c[0] + zb2 * F2c[1]), rho2, zb1, zb2)
    beta, rem_b = sp.div(sp.expand(-zb2 * F2c[0] + zb1 * F2c[1]), rho2, zb1, zb2)
    exact = rem_a == 0 and rem_b == 0
    proof.add(implication(
        "F2_radial", "|c|^2 divides c . Fbar2 and c_perp . Fbar2 exactly (so Fbar2 = alpha c + "
        "beta c_perp with alpha, beta polynomial)", exact,
        detail="polynomial division in (zbar1, zbar2); remainders "
               f"{sp.sstr(rem_a)[:60]} and {sp.sstr(rem_b)[:60]}"))
    proof.add(check_identity(
        "F2_decomposition", "Fbar2 = alpha c + beta c_perp", sp.Matrix(F2c),
        sp.Matrix([alpha * zb1 - beta * zb2, alpha * zb2 + beta * zb1]), simplifier=_rational))
    proof.add(check_identity(
        "source_equilibrium", "Fbar2 vanishes at the source c = 0 for every washout state",
        sp.Matrix([f.subs({zb1: 0, zb2: 0}) for f in F2c]), sp.zeros(2, 1),
        simplifier=sp.expand))
    mu = sp.simplify(k1**2 * C * a * c0**2)
    V = rho2
    Vdot = sp.expand(2 * zb1 * (m2.F1[0].subs(iso) + F2c[0] / w0)
                     + 2 * zb2 * (m2.F1[1].subs(iso) + F2c[1] / w0))
    proof.add(check_identity(
        "V_dot", "V = |c|^2 = J* - J(c): dV/dt = -2 |c|^2 (k1^2 C a cos^2 psi0 - alpha/omega0)",
        Vdot, -2 * V * (mu - alpha / w0), label="eq:ESC_convergence", simplifier=sp.simplify,
        name=r"\frac{dV}{dt}"))
    # step 3: bounds on the box at the Sec. V values
    vals = {S.parameter_symbol(k): v for k, v in SEC5.items()}
    orbit = pl.locked_orbit(SEC5)
    r = float(math.hypot(*MEASURE["ic"][:2])) + abs(orbit["rho0"])
    rho0sq = orbit["rho0"] ** 2
    eta_lo, eta_hi = -r**2 - rho0sq - DELTA, -rho0sq + DELTA
    bnd = {zb1: r, zb2: r, etab: max(abs(eta_lo), abs(eta_hi))}
    mu_v = float(mu.subs(vals))
    alpha_v = sp.expand(alpha.subs(vals))
    F2eta = sp.expand(m2.F2[2].subs(iso).subs(vals))
    a_max = _abs_bound(alpha_v, bnd)
    e_max = _abs_bound(F2eta, bnd)
    wash = check_identity(
        "washout_average", "the first-order washout rate is h (<J(c + R)> - eta) with "
        "<J(c + R)> = -|c|^2 - rho0^2", m2.F1[2],
        S.h * (-(zb1**2 + zb2**2) - pl.rho0**2 - etab), simplifier=sp.simplify,
        detail="the average over the dither circle of radius rho0 = U0(psi0)")
    omega_min = max(2 * a_max / mu_v, e_max / (SEC5["h"] * DELTA))
    proof.add(wash)
    proof.add(implication(
        "box_invariant", f"for omega0 >= omega_min = {omega_min:.4g} rad/s the set |c| <= r = "
        f"{r:.4g} m, eta in [{eta_lo:.4g}, {eta_hi:.4g}] is forward invariant and "
        f"dV/dt <= -mu V with mu = {mu_v:.4g} 1/s", wash.ok and exact,
        detail=(f"triangle-inequality bounds over the coefficients on the box: |alpha| <= "
                f"{a_max:.4g}, |Fbar2_eta| <= {e_max:.4g}; omega_min = max(2 max|alpha| / mu, "
                f"max|Fbar2_eta| / (h delta)) with delta = {DELTA:g}, the bounds taken on the "
                "box |c1|, |c2| <= r, which holds the disc |c| <= r; on the faces of the "
                "eta interval the washout rate h (<J> - eta) has magnitude >= h delta and "
                "points inward; on |c| = r, dV/dt < 0. Sec. V parameters; the disc contains "
                "the first initial condition of Sec. V and its dither circle")))
    proof.context.update({"omega_min": omega_min, "mu": mu_v, "r": r, "alpha_max": a_max,
                          "F2_eta_max": e_max, "eta_box": [eta_lo, eta_hi]})
    # step 4: the measured error and practical convergence of the real loop
    from sourceseek.studies.averaging_error import averaging_error_sweep

    res = averaging_error_sweep("quadratic", MEASURE["ic"], omega0=MEASURE["omega0"],
                                T=MEASURE["T"], set_values=SEC5, reading=rd.to_dict(),
                                keep_curves=True, models=("paper", "locked1", "locked2"))
    e2 = res.model_results["locked2"]["errors"]
    radii = {}
    for w, err in zip(res.omega0, e2, strict=True):
        cur = res.curves.get(w, {})
        if err is None or "locked2" not in cur:
            continue
        radii[w] = {"e2": err, "model_distance_at_T": float(np.linalg.norm(cur["locked2"][-1])),
                    "radius": float(np.linalg.norm(cur["locked2"][-1])) + err,
                    "above_omega_min": w >= omega_min}
    ok = bool(radii) and all(v["radius"] < r for v in radii.values())
    words = "; ".join(f"omega0 = {w:g} rad/s: e2 = {v['e2']:.3g} m, radius "
                      f"{v['radius']:.3g} m" + ("" if v["above_omega_min"] else
                                                 " (below omega_min: the model's convergence "
                                                 "is then not covered by step box_invariant)")
                      for w, v in radii.items())
    proof.add(implication(
        "practical_convergence", "the full loop's one-period average enters the ball about "
        "the source of radius |zhat_avg(T)| + e2(omega0) by t = T (finite horizon)", ok,
        detail=(f"measured from {MEASURE['ic']} over T = {MEASURE['T']:g} s, reading "
                f"{rd.to_dict()}: " + (words or "no measurement")
                + "; the triangle inequality |zbar(T)| <= |zhat_avg(T)| + e2 with e2 the "
                  "maximum over [0, T] of |zbar - zhat_avg|")))
    proof.context["practical_convergence"] = {str(k): v for k, v in radii.items()}
    proof.conclusion = _conclusion(proof)
    return proof


def _conclusion(proof: Proof) -> str:
    ok = {s.id: s.ok for s in proof.steps}
    parts = []
    if all(ok.get(i, False) for i in ("first_order_part", "F2_radial", "F2_decomposition",
                                      "source_equilibrium", "V_dot", "box_invariant")):
        parts.append(
            f"Along the second-order model, V = |c|^2 decays exponentially on the stated set "
            f"for omega0 >= {proof.context['omega_min']:.4g} rad/s: its centre converges to "
            "the source.")
    else:
        bad = [i for i, v in ok.items() if not v]
        parts.append("The Lyapunov argument for the second-order model is incomplete (steps "
                     + ", ".join(bad) + ").")
    if ok.get("practical_convergence"):
        parts.append("With the measured averaging error, the full loop's one-period average "
                     "enters the stated ball about the source within the measured horizon.")
    else:
        parts.append("The measured error does not establish practical convergence.")
    return " ".join(parts)


def main(argv: list[str] | None = None) -> int:
    """Run the proof and print its steps (or JSON); exit 0 iff every step holds."""
    return proof_main(build_proof, TITLE, argv)


if __name__ == "__main__":
    sys.exit(main())
