"""Executable proof for the dither-amplitude-a averaged ESC model (second-order, Lie bracket).

The steps, each checked: the loop under dither_amplitude = a is exactly
``f0 + f_c cos(omega0 t) + f_s sin(omega0 t)``; its first-order average f0 does
not move the position or the heading; the second-order average <Df u1> over a
dither period equals half the Lie bracket [f_c, f_s] (so the second-order and the
Lie-bracket averages coincide here); the look-ahead point c = z + (k1/k2) v(theta)
moves exactly with k1 times the estimated gradient ([1] eq:hat_J_z1,
eq:hat_J_z2), a fully actuated point; on the washout's slow manifold (Delta = 0)
and for the isotropic quadratic map ([1] eq:quadratic_J with c1 = c2, C_z1 =
C_z2 = C), the averaged model is ``c' = kappa (grad J(z) . v) v``, ``theta' =
k2^2 a^2 / (2 omega0)`` with kappa = k1^2 a C / (2 omega0); W = ||c - z*||^2 has
``W' = -4 c1 kappa ((c - z*) . v)^2 + 4 c1 kappa (k1/k2) ((c - z*) . v)``, and v
v^T is persistently exciting (its integral over half a turn is (pi/2) I), so the
homogeneous part is uniformly exponentially stable and c converges to a
neighbourhood of z* driven by the bounded term of size 4 c1 kappa k1/k2 (a
LaSalle-type argument for the periodic system). Every rate is proportional to
1/omega0: larger omega0 is slower, and the oscillation u1/omega0 is smaller.

Domain: dither_amplitude = a; the Lyapunov steps for the isotropic quadratic map,
a, k1, k2, C, c1 > 0, on the slow manifold of the washout (Delta = O(1/omega0)
after a transient of a few 1/h); practical statement on the measured horizon.

Run standalone: ``python proofs/dither_a.py [--json]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import dataclasses
import sys

import sympy as sp

from sourceseek.core.readings import Reading
from sourceseek.symbolic import averaging_regimes as AR
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS, Field
from sourceseek.symbolic.proof import (
    Proof,
    check_identity,
    definition,
    failing_steps_phrase,
    implication,
    proof_main,
)

PROOF_ID = "dither_a"
TITLE = "The dither-amplitude-a averaged ESC model: second-order (Lie-bracket) average, Lyapunov"
STATEMENT = (
    "Under dither amplitude a, the ESC loop's first-order average does not move the robot; its "
    "second-order average is half the Lie bracket of the dither's two harmonic fields; on the "
    "washout's slow manifold and the isotropic quadratic map, the look-ahead point c = z + (k1/k2) "
    "v(theta) of the averaged model converges to a neighbourhood of the maximizer, at rates "
    "proportional to 1/omega0."
)
HYPOTHESES = [
    "reading: dither amplitude a",
    "J = J* - c1 ||z - z*||^2 (eq:quadratic_J, c1 = c2 > 0), C_z1 = C_z2 = C > 0",
    "k1, k2, a > 0; omega0 large against k2 a, k2 C |Delta|, k1 C |grad J|",
    "the washout settled: Delta = J - eta = O(1/omega0) (its slow manifold)",
]
MEASURE = {"ic": (-7.0, 6.0, 90.0), "omega0": (60.0, 120.0), "T": 30.0}


def _iso_field() -> Field:
    f = FIELDS["quadratic_general"]
    return dataclasses.replace(f, expr=f.expr.subs(S.c2, S.c1),
                               parameters={k: v for k, v in f.parameters.items() if k != S.c2})


def build_proof(reading: Reading | None = None, *, measure: bool = True) -> Proof:
    """Build and check the steps of the dither-a model's argument.

    Parameters
    ----------
    reading : Reading, optional
        ESC reading; ``dither_amplitude`` is taken as ``a``.
    measure : bool
        Also run the short measurement of the practical step.

    Returns
    -------
    Proof
    """
    rd = dataclasses.replace((reading or Reading()).resolved("esc"), dither_amplitude="a")
    proof = Proof(PROOF_ID, TITLE, STATEMENT, list(HYPOTHESES),
                  context={"reading": rd.to_dict(), "J": "isotropic eq:quadratic_J"})
    fld = _iso_field()
    loop = model.esc_closed_loop(fld, rd)
    split = AR.harmonic_split(loop)
    f0, fc, fs = split["f0"], split["fc"], split["fs"]
    proof.add(implication("first_harmonic", "the loop is f0 + f_c cos(omega0 t) + f_s sin(omega0 "
                          "t) with omega0-free coefficients", bool(split["exact"]),
                          detail=f"harmonics of omega0 t found: {split['harmonics']}"))
    w = S.omega0 * S.t
    proof.add(check_identity("split", "the split reproduces the loop", sp.Matrix(loop.rhs),
                             f0 + fc * sp.cos(w) + fs * sp.sin(w), label="eq:ESC_control_laws"))
    proof.add(check_identity("first_order_silent", "first-order average: no motion of z1, z2, "
                             "theta", sp.Matrix(f0[:3]), sp.zeros(3, 1),
                             detail="only the washout state moves at first order"))
    # second-order average <Df u1> over a period equals [f_c, f_s]/2
    X = sp.Matrix(loop.states)
    tau = AR.tau
    Df = (f0 + fc * sp.cos(tau) + fs * sp.sin(tau)).jacobian(X)
    u1 = fc * sp.sin(tau) - fs * sp.cos(tau)
    prod = (Df * u1).applyfunc(sp.expand)
    mean = sp.Matrix([AR._laurent(AR._exp_form(x, {tau: AR._W}), (AR._W,)).get((0,), 0)
                      for x in prod])
    br = AR.lie_bracket(fc, fs, loop.states)
    proof.add(check_identity("second_order_is_bracket", "<Df u1> over a dither period = "
                             "[f_c, f_s]/2", mean, br / 2,
                             detail="u1 = f_c sin - f_s cos, the near-identity map's first term"))
    # the look-ahead point
    ghat = sp.Matrix([loop.signals["J_z1"], loop.signals["J_z2"]])
    ell = S.k1 / S.k2
    c_expr = sp.Matrix([S.z1 + ell * sp.cos(S.theta), S.z2 + ell * sp.sin(S.theta)])
    c_rate = sp.Matrix([loop.lie_derivative(x) for x in c_expr])
    sign = 1 if rd.grad_perp == "plus90" else -1
    if sign < 0:
        c_expr = sp.Matrix([S.z1 - ell * sp.cos(S.theta), S.z2 - ell * sp.sin(S.theta)])
        c_rate = sp.Matrix([loop.lie_derivative(x) for x in c_expr])
    proof.add(check_identity("lookahead", "c = z + (k1/k2) v(theta) moves with k1 times the "
                             "estimated gradient, exactly", c_rate, S.k1 * ghat,
                             label="eq:hat_J_z1", name=r"\dot c"))
    # the averaged model on the slow manifold Delta = 0, isotropic C
    dm = AR.dither_a_model(fld, rd)
    iso = {S.C_z2: S.C_z1}
    Jz = fld.expr
    on_manifold = {S.eta: Jz}
    rhs = [sp.expand(x.subs(iso).subs(on_manifold)) for x in dm.rhs[:3]]
    cdot = [rhs[0] - sign * ell * sp.sin(S.theta) * rhs[2],
            rhs[1] + sign * ell * sp.cos(S.theta) * rhs[2]]
    kappa = S.k1**2 * S.a * S.C_z1 / (2 * S.omega0)
    v = sp.Matrix([sp.cos(S.theta), sp.sin(S.theta)])
    gJ = sp.Matrix([sp.diff(Jz, S.z1), sp.diff(Jz, S.z2)])
    target = kappa * (gJ.dot(v)) * v
    proof.add(definition("slow_model", "averaged model f0 + [f_c, f_s]/(2 omega0) on Delta = 0",
                         sp.Matrix(rhs)))
    proof.add(check_identity("lookahead_average", "c' = kappa (grad J(z) . v) v, kappa = k1^2 a C"
                             "/(2 omega0), on Delta = 0", sp.Matrix(cdot), target,
                             name=r"\dot c"))
    proof.add(check_identity("heading_rotation", "theta' = k2^2 a^2/(2 omega0) on Delta = 0",
                             rhs[2], S.k2**2 * S.a**2 / (2 * S.omega0), name=r"\dot\theta"))
    # Lyapunov W = ||c - z*||^2 written in c: z = c - ell v
    cc1, cc2 = sp.symbols("c_1 c_2", real=True)
    zsub = {S.z1: cc1 - sign * ell * sp.cos(S.theta), S.z2: cc2 - sign * ell * sp.sin(S.theta)}
    cd = sp.Matrix([x.subs(zsub, simultaneous=True) for x in target])
    e = sp.Matrix([cc1 - S.z1_star, cc2 - S.z2_star])
    Wdot = sp.expand(2 * e.dot(cd))
    ev = e.dot(v)
    proof.add(check_identity(
        "W_dot", "W = ||c - z*||^2: W' = -4 c1 kappa ((c - z*).v)^2 + 4 c1 kappa (k1/k2)"
        " ((c - z*).v)", Wdot, -4 * S.c1 * kappa * ev**2 + sign * 4 * S.c1 * kappa * ell * ev,
        name=r"\dot W"))
    th = sp.Symbol("phi", real=True)
    vv = sp.Matrix([sp.cos(th), sp.sin(th)])
    pe = (vv * vv.T).applyfunc(lambda x: sp.integrate(x, (th, S.theta, S.theta + sp.pi)))
    proof.add(check_identity("persistent_excitation", "integral of v v^T over half a turn "
                             "= (pi/2) I", pe, sp.pi / 2 * sp.eye(2),
                             detail="theta turns at the constant rate k2^2 a^2/(2 omega0) > 0"))
    proof.add(implication(
        "slow_convergence", "c converges to a neighbourhood of z* (uniform exponential stability "
        "of the homogeneous part, bounded forcing)",
        all(proof.step(s).ok for s in ("lookahead_average", "heading_rotation", "W_dot",
                                       "persistent_excitation")),
        detail="W' <= 0 for the homogeneous part c' = -2 c1 kappa v v^T (c - z*); the set "
               "(c - z*).v = 0 contains no solution but c = z* because v rotates (persistent "
               "excitation); the forcing 2 c1 kappa (k1/k2) v is bounded and has zero mean over "
               "a turn, so c stays in a neighbourhood of z* whose size scales with k1/k2"))
    scal = all(sp.diff(sp.expand(S.omega0 * x), S.omega0) == 0 for x in dm.rhs[:3])
    proof.add(implication("trend", "every averaged rate of z, theta is proportional to 1/omega0 "
                          "and the oscillation u1/omega0 too", scal and all(
                              not x.has(S.omega0) for x in dm.u1),
                          detail="so larger omega0 is slower (times scale like omega0) with "
                                 "smaller oscillations (amplitude like 1/omega0)"))
    if measure:
        from sourceseek.studies.averaging_regimes import dither_a_error

        r = dither_a_error("quadratic", MEASURE["ic"], omega0=MEASURE["omega0"], T=MEASURE["T"],
                           reading=dataclasses.replace(rd, washout_init="steady"))
        proof.context["measurement"] = r.to_dict()
        ok = all(e is not None for e in r.errors)
        proof.add(implication(
            "practical", "the real loop follows the model on horizons proportional to omega0",
            ok, detail=("quadratic map, Sec. V set, washout steady, from "
                        f"{MEASURE['ic']}: max_t ||MA[z] - z_model|| = "
                        + ", ".join(f"{e:.3g} m at {w:g} rad/s (T = {T:g} s)" for e, w, T in
                                    zip(r.errors, r.omega0, r.horizons, strict=True) if e)
                        + "; the one-period average of the robot stays within that distance "
                          "of the averaged model on [0, T]")))
    bad = [s.id for s in proof.steps if not s.ok]
    proof.conclusion = ("The argument does not go through: " + failing_steps_phrase(bad) + "."
                        if bad else
                        "Every step holds: a first-order average says nothing under dither "
                        "amplitude a; the second-order average is half the Lie bracket; its "
                        "look-ahead point converges to a neighbourhood of the source at rates "
                        "proportional to 1/omega0.")
    return proof


def main(argv: list[str] | None = None) -> int:
    """Run the proof and print its steps (or JSON); exit 0 iff every step holds."""
    return proof_main(build_proof, TITLE, argv)


if __name__ == "__main__":
    sys.exit(main())
