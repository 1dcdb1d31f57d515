"""Executable proof of Proposition 2 (ESC-based projected gradient ascent, quadratic J).

Walks through [1]'s Appendix the way the paper does: every intermediate
equation of the averaging derivation is re-derived from the model's ESC loop
and compared with what the paper prints; the averaged system's V, dV/dtau and
the LaSalle argument (M(tau), its derivative on the set where dV/dtau = 0, the
orthogonality argument) are checked as identities. Then the assumptions of the
averaging step are stated and checked: which signals are frozen over a dither
period, and whether they are slow in the closed loop (symbolically, by the
omega0 -> infinity limit of their rates in the time scale tau, and
numerically, along a simulated run). Finally the corrected, phase-locked
averaged model (:mod:`sourceseek.symbolic.averaging`) is checked with the same
Lyapunov function the paper's argument would use.

Run standalone: ``python proofs/prop2_esc_averaging.py [--json]``.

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
from sourceseek.symbolic import averaging as A
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS
from sourceseek.symbolic.proof import (
    Proof,
    check_identity,
    definition,
    failing_steps_phrase,
    holds,
    implication,
    proof_main,
)

PROOF_ID = "prop2"
TITLE = "Proposition 2: ESC-based projected gradient ascent (quadratic J, averaging)"
STATEMENT = (
    "For the unicycle eq:unicycle_model and J = J* - c1 (z1-z1*)^2 - c2 (z2-z2*)^2 "
    "(eq:quadratic_J), for all k1, k2, C_z1, C_z2, a > 0 and sufficiently large omega0, the law "
    "eq:ESC_control_laws with eq:widehat_J keeps the averages (z1_avg, z2_avg) bounded and "
    "drives them to (z1*, z2*) (eq:ESC_convergence), from initial conditions near the maximizer."
)
HYPOTHESES = [
    "J quadratic, eq:quadratic_J, with c1, c2 > 0",
    "k1, k2, C_z1, C_z2, a > 0",
    "omega0 sufficiently large",
    "averaging step: z3, z4, Delta (and z~1, z~2, e) approximately constant over a dither period",
]
class _Measure(TypedDict):
    ic: tuple[float, float, float]
    omega0: float
    T: float
    from_t: float


#: The run used to measure the slowness assumption numerically: Sec. V ESC parameters,
#: the first initial condition, a large dither frequency.
MEASURE: _Measure = {"ic": (-7.0, 6.0, 90.0), "omega0": 100.0, "T": 6.0, "from_t": 2.0}


def _measure_slowness(reading: Reading) -> dict:
    """Heading advance and position-oscillation radius per dither period along a simulation."""
    from sourceseek.core.errors import IntegrationError
    from sourceseek.studies.setup import simulate

    w0 = MEASURE["omega0"]
    P = 2 * math.pi / w0
    n = int(round(MEASURE["T"] / P * 16))
    try:
        tr = simulate("esc", "quadratic", MEASURE["ic"], set_values={"omega0": w0},
                      reading=reading, T=n * P / 16, samples=n + 1, method="cvodes")
    except IntegrationError as exc:
        return {"error": str(exc)}
    k0 = int(np.searchsorted(tr.t, MEASURE["from_t"]))
    th = tr.theta
    adv = (th[k0 + 16:] - th[k0:-16]) / (2 * math.pi)
    z = np.column_stack([tr.z1, tr.z2])
    # radius of the per-period oscillation: distance to the period average
    zc = np.array([z[k:k + 16].mean(axis=0) for k in range(k0, len(z) - 16)])
    rad = np.linalg.norm(z[k0:len(z) - 16] - zc, axis=1)
    return {
        "heading_turns_per_period_mean": float(np.mean(adv)),
        "heading_turns_per_period_min": float(np.min(adv)),
        "oscillation_radius_mean_m": float(np.mean(rad)),
        "omega0": w0,
        "ic": list(MEASURE["ic"]),
        "reading": dict(tr.reading),
    }


def build_proof(reading: Reading | None = None) -> Proof:
    """Build and check every step of the proof of Proposition 2 and its Appendix.

    Parameters
    ----------
    reading : Reading, optional
        Reading of the ESC law (default: the paper's: +90 degrees, dither
        a*omega0, washout at rest).

    Returns
    -------
    Proof
    """
    rd = (reading or Reading()).resolved("esc")
    proof = Proof(PROOF_ID, TITLE, STATEMENT, list(HYPOTHESES),
                  context={"reading": rd.to_dict(), "J": "eq:quadratic_J with symbolic c1, c2"})
    for st in A.appendix_steps(rd):
        proof.add(st)
    # --- the averaged system's Lyapunov argument, on the printed system --------------
    paper = A.paper_averaged_system()
    derived = A.appendix_averaged_system(rd)
    V = A.prop2_lyapunov()
    proof.add(definition("V", "V = 1/2 (C_z1 c1 z~1avg^2 + C_z2 c2 z~2avg^2 + z5^2 + z6^2)", V))
    a, k1, k2, w0 = S.a, S.k1, S.k2, S.omega0
    Mv = S.C_z1 * S.c1 * A.zt1a * S.z5 + S.C_z2 * S.c2 * A.zt2a * S.z6
    Mp = -S.C_z2 * S.c2 * A.zt2a * S.z5 + S.C_z1 * S.c1 * A.zt1a * S.z6
    proof.add(check_identity(
        "V_dot", "dV/dtau = -(a k1/omega0) (C_z1 c1 z~1avg z5 + C_z2 c2 z~2avg z6)^2 along the "
        "printed averaged system", paper.lie_derivative(V), -(a * k1 / w0) * Mv**2,
        label="eq:V_dot_ztilde", name=r"\frac{dV}{d\tau}"))
    proof.add(check_identity(
        "V_dot_derived", "the same identity along the averaged system the Appendix's procedure "
        "gives (heading sign as derived)", derived.lie_derivative(V), -(a * k1 / w0) * Mv**2,
        label="eq:V_dot_ztilde", name=r"\frac{dV}{d\tau}"))
    printed_Mdot = (-(a * k1 / w0) * (S.z5**2 * S.C_z1 * S.c1 * Mv + S.z6**2 * S.C_z2 * S.c2 * Mv)
                    + (a * k2 / w0) * Mp**2)
    proof.add(check_identity(
        "M_dot", "dM/dtau as printed, M = [C_z1 c1 z~1avg, C_z2 c2 z~2avg] . [z5, z6]",
        paper.lie_derivative(Mv), printed_Mdot, label="eq:M_in_omega",
        name=r"\frac{dM}{d\tau}"))
    st = check_identity(
        "M_dot_derived", "dM/dtau as printed, along the averaged system as derived",
        derived.lie_derivative(Mv), printed_Mdot, label="eq:M_in_omega")
    flipped = printed_Mdot - 2 * (a * k2 / w0) * Mp**2
    if st.status == "failed" and holds(derived.lie_derivative(Mv), flipped):
        st.finding = ("with the heading rate as derived, the last term of dM/dtau is "
                      "-(a k2/omega0)(...)^2 (checked as an identity); it is non-zero wherever "
                      "the printed one is, so the LaSalle conclusion is unaffected")
    proof.add(st)
    proof.add(check_identity(
        "orthogonal", "[C_z1 c1 z~1, C_z2 c2 z~2] is orthogonal to [-C_z2 c2 z~2, C_z1 c1 z~1]",
        (S.C_z1 * S.c1 * A.zt1a) * (-S.C_z2 * S.c2 * A.zt2a)
        + (S.C_z2 * S.c2 * A.zt2a) * (S.C_z1 * S.c1 * A.zt1a), sp.Integer(0)))
    w_sq = (S.C_z1 * S.c1 * A.zt1a) ** 2 + (S.C_z2 * S.c2 * A.zt2a) ** 2
    proof.add(check_identity(
        "lagrange", "M^2 + ([-C_z2 c2 z~2, C_z1 c1 z~1] . [z5, z6])^2 = |w|^2 (z5^2 + z6^2)",
        Mv**2 + Mp**2, w_sq * (S.z5**2 + S.z6**2),
        detail="so on the set M = 0 with z5^2 + z6^2 = 1 the last term of dM/dtau is "
               "(a k2/omega0) |w|^2, zero only at z~1avg = z~2avg = 0 (C c > 0)"))
    on_set = (a * k2 / w0) * Mp**2
    proof.add(implication(
        "averaged_convergence", "the printed averaged system: z~avg -> 0 (LaSalle)",
        all(proof.step(s).ok for s in ("V_dot", "M_dot", "orthogonal", "lagrange")),
        lhs=on_set, rhs=(a * k2 / w0) * w_sq,
        detail="bounded sublevel sets of V, dV/dtau <= 0, and dM/dtau != 0 on M = 0 away from "
               "the origin: the largest invariant set is z~1avg = z~2avg = 0"))
    # --- the assumptions of the averaging step ---------------------------------------
    try:
        pl = A.phase_locked_model(FIELDS["quadratic_general"], rd)
        pl_error = None
    except ValueError as exc:
        pl, pl_error = None, str(exc)
    lim = A.standard_form_limits(rd)
    slow = all(v == 0 for v in lim.values())
    proof.add(implication(
        "slow_variables", "averaging assumption: z~1, z~2, theta~ are slow (their rates in tau "
        "are O(1/omega0))", slow,
        lhs=sp.Matrix([lim["z1_tilde"], lim["z2_tilde"], lim["theta_tilde"]]),
        rhs=sp.zeros(3, 1), label="Appendix, averaging step",
        detail="limits of d/dtau (z~1, z~2, theta~) as omega0 -> infinity with Delta, z3, z4 "
               "fixed; all must vanish for the variables to be frozen over a period",
        finding=None if slow else (
            "the limits above are not all zero: the rates of "
            + ", ".join(k.replace("_tilde", "~") for k, v in lim.items() if v != 0)
            + " in the time scale tau stay O(1) as omega0 grows, so z3, z4 cannot be frozen "
            "over a dither period and the printed averaged system is not the average of the "
            "closed loop" + ("" if pl is None else (
                f"; under this reading the heading phase-locks to the dither instead (theta = "
                f"omega0 t + psi0 with sin psi0 = {sp.sstr(pl.psi0['sin'])}, for k2 a > 1)")))))
    meas = _measure_slowness(rd)
    turns = meas.get("heading_turns_per_period_mean")
    proof.add(implication(
        "slow_heading_measured", "measured: the heading changes little over one dither period",
        turns is not None and abs(turns) < 0.05,
        detail=("simulated Sec. V ESC loop at omega0 = "
                f"{MEASURE['omega0']:g} rad/s from {MEASURE['ic']}: "
                + (f"mean heading advance {turns:.4f} turns per dither period (min "
                   f"{meas['heading_turns_per_period_min']:.4f}); oscillation radius "
                   f"{meas['oscillation_radius_mean_m']:.4f} m" if turns is not None
                   else meas.get("error", "simulation failed"))),
        finding=None if (turns is None or abs(turns) < 0.05) else (
            f"the heading advances {turns:.3f} turns per dither period: it moves with the "
            "dither, not slowly")))
    proof.context["slowness_measurement"] = meas
    # --- the corrected averaged model ----------------------------------------------------
    if pl is None:
        proof.add(implication("corrected_model", "corrected (phase-locked) averaged model",
                              False, detail=f"not applicable under this reading: {pl_error}"))
    else:
        c0 = pl.psi0["cos"]
        proof.add(definition(
            "corrected_model", "corrected averaged model (phase-locked frame): d/dt of the "
            "dither circle's center", sp.Matrix(pl.rhs[:2]), label="Appendix (corrected)",
            detail="first-order averaging with theta = omega0 t + psi0 + psi1/omega0; "
                   "valid for k2 a > 1; " + "; ".join(pl.validity)))
        # Lyapunov function of the paper's argument, V = J* - J(c), in the isotropic case
        iso = {S.c2: S.c1, S.C_z2: S.C_z1}
        J = FIELDS["quadratic_general"].expr.subs(iso)
        Jc = J.subs({S.z1: A.zb1, S.z2: A.zb2}, simultaneous=True)
        gradJ = [sp.diff(Jc, A.zb1), sp.diff(Jc, A.zb2)]
        Vc = S.J_star - Jc
        Vc_dot = sum(sp.diff(Vc, x) * f.subs(iso) for x, f in zip(pl.states[:2], pl.rhs[:2],
                                                                  strict=True))
        expected = -(k1**2 * S.C_z1 * a * c0**2 / 2) * (gradJ[0] ** 2 + gradJ[1] ** 2)
        proof.add(check_identity(
            "corrected_V_dot", "along the corrected model, c1 = c2, C_z1 = C_z2: "
            "d/dt (J* - J(c)) = -(k1^2 C a cos^2 psi0 / 2) |grad J(c)|^2 <= 0",
            Vc_dot, expected, label="eq:ESC_convergence",
            name=r"\frac{d}{dt}\left(J^{*} - J(\bar z)\right)",
            detail="V = J* - J(c) is radially unbounded and dV/dt = 0 only at the maximizer: "
                   "the center of the dither circle converges to the source for every "
                   "initial condition (global, not only near the maximizer)"))
    proof.conclusion = _conclusion(proof)
    return proof


def _conclusion(proof: Proof) -> str:
    """The proof's conclusion, worded from the statuses of its steps."""

    def ok(*ids):
        return all(proof.step(i).status != "failed" for i in ids)

    lasalle = ("V_dot", "M_dot", "orthogonal", "lagrange")
    parts = []
    if ok(*lasalle):
        parts.append("The Lyapunov/LaSalle argument is correct for the averaged system as "
                     "printed")
    else:
        parts.append("The Lyapunov/LaSalle argument fails for the averaged system as printed "
                     "(steps " + ", ".join(i for i in lasalle if not ok(i)) + ")")
    if ok("V_dot_derived"):
        parts[-1] += (" and dV/dtau keeps its form along the averaged system the Appendix's "
                      "procedure gives")
    parts[-1] += "."
    assumptions = [i for i in ("slow_variables", "slow_heading_measured") if not ok(i)]
    if assumptions:
        parts.append("The averaging step that produces the averaged system is not justified "
                     f"under this reading ({failing_steps_phrase(assumptions)}), so the "
                     "printed system need not be the closed loop's average; how far it is "
                     "from it is measured by sourceseek averaging.")
    else:
        parts.append("The assumptions of the averaging step hold under this reading.")
    if ok("corrected_model") and any(s.id == "corrected_V_dot" for s in proof.steps):
        parts.append("Along the corrected phase-locked averaged model d/dt (J* - J(c)) <= 0 "
                     + ("holds as an identity: the center of the dither circle converges to the "
                        "source." if ok("corrected_V_dot") else "does not hold as an identity."))
    else:
        parts.append("The corrected phase-locked model does not apply under this reading.")
    return " ".join(parts)


def main(argv: list[str] | None = None) -> int:
    """Run the proof and print its steps (or JSON); exit 0 iff every step holds."""
    return proof_main(build_proof, TITLE, argv)


if __name__ == "__main__":
    sys.exit(main())
