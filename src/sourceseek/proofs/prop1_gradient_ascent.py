"""Executable proof of Proposition 1 (projected gradient ascent).

Walks through the proof of [1] Proposition 1 the way the paper does, for an
*undefined* potential J (so every identity holds for every twice-differentiable
J): the closed loop, its embedding in (z1, z2, z3, z4), V, dV/dt, the set where
dV/dt = 0, the derivative of <grad J, v> on that set, the conclusion. Each step
is checked by SymPy and rendered as LaTeX with the paper's label; a failing
step is reported with its residual.

Run standalone: ``python proofs/prop1_gradient_ascent.py [--json] [--reading grad_perp=plus90]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import sys

import sympy as sp

from sourceseek.core.readings import Reading
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.lyapunov import (
    gradient_of_loop_field,
    lasalle_derivative,
    lasalle_function,
    lyapunov_derivative,
    prop1_lyapunov,
)
from sourceseek.symbolic.model import (
    ClosedLoop,
    cross2,
    embedded_closed_loop,
    gradient_closed_loop,
    inner,
    perp,
    v_theta,
)
from sourceseek.symbolic.proof import (
    Proof,
    check_identity,
    definition,
    failing_steps_phrase,
    hypothesis,
    implication,
    proof_main,
)

PROOF_ID = "prop1"
TITLE = "Proposition 1: projected gradient ascent solves source seeking globally"
STATEMENT = (
    "For the unicycle eq:unicycle_model, if J is twice-differentiable, radially unbounded and "
    "strictly concave with a maximum at (z1*, z2*), then for all k1, k2 > 0 the law "
    "eq:control_laws gives lim (z1(t), z2(t)) = (z1*, z2*) from every initial condition."
)
HYPOTHESES = [
    "J twice-differentiable",
    "J radially unbounded (-J -> infinity as |z| -> infinity)",
    "J strictly concave with a maximum at (z1*, z2*)",
    "k1 > 0, k2 > 0",
]


def build_proof(reading: Reading | None = None, loop: ClosedLoop | None = None) -> Proof:
    """Build and check every step of the proof of Proposition 1.

    Parameters
    ----------
    reading : Reading, optional
        Reading of grad_perp (default: -90 degrees, as eq:crossproduct states).
    loop : ClosedLoop, optional
        The embedded closed loop to check (default: the model's
        :func:`~sourceseek.symbolic.model.embedded_closed_loop` for the undefined J).
        Pass an altered loop to see the proof fail.

    Returns
    -------
    Proof
    """
    rd = (reading or Reading()).resolved("gradient")
    loop = loop or embedded_closed_loop(None, rd)
    orient = rd.grad_perp
    sgn = -1 if orient == "minus90" else 1  # <grad_perp J, v> = sgn <grad J, [z4, -z3]>
    proof = Proof(PROOF_ID, TITLE, STATEMENT, list(HYPOTHESES),
                  context={"reading": rd.to_dict(), "loop": loop.name, "J": "undefined J(z1, z2)"})
    k1, k2, z3, z4 = S.k1, S.k2, S.z3, S.z4
    g = gradient_of_loop_field(loop)
    gp = perp(g, orient)
    w = sp.Matrix([z3, z4])
    w_perp = sp.Matrix([z4, -z3])
    M = lasalle_function(loop)
    grad_sq = g[0] ** 2 + g[1] ** 2

    # --- the closed loop ---------------------------------------------------------
    polar = gradient_closed_loop(None, rd)
    v = v_theta(S.theta)
    paper_closed = sp.Matrix([
        k1 * inner(v, g) * v[0],
        k1 * inner(v, g) * v[1],
        -k2 * inner(v, gp),
    ])
    proof.add(check_identity(
        "closed_loop", "eq:unicycle_model with eq:control_laws gives eq:closed_loop",
        polar.rhs_matrix, paper_closed, label="eq:closed_loop",
        name=r"\begin{bmatrix}\dot z_1\\ \dot z_2\\ \dot\theta\end{bmatrix}",
        detail="the model's composition of the unicycle and the law equals the printed loop"))

    # --- embedding z3 = cos(theta), z4 = sin(theta) ---------------------------------
    on_circle = {z3: sp.cos(S.theta), z4: sp.sin(S.theta)}
    derived = sp.Matrix([polar.lie_derivative(sp.cos(S.theta)),
                         polar.lie_derivative(sp.sin(S.theta))])
    paper_z34 = sp.Matrix([z4 * k2 * inner(gp, w), -z3 * k2 * inner(gp, w)]).subs(on_circle)
    proof.add(check_identity(
        "embedding", "d/dt (cos theta, sin theta) along eq:closed_loop is the (z3, z4) part of "
        "system_eq_new", derived, paper_z34, label="system_eq_new",
        name=r"\frac{d}{dt}\begin{bmatrix}\cos\theta\\ \sin\theta\end{bmatrix}"))
    proof.add(check_identity(
        "embedding_loop", "the model's embedded loop is system_eq_new as printed",
        loop.rhs_matrix,
        sp.Matrix([k1 * inner(g, w) * z3, k1 * inner(g, w) * z4,
                   z4 * k2 * inner(gp, w), -z3 * k2 * inner(gp, w)]),
        label="system_eq_new"))
    proof.add(check_identity(
        "circle_invariant", "z3^2 + z4^2 is constant along system_eq_new (the circle S^1 is "
        "invariant)", loop.lie_derivative(z3**2 + z4**2), sp.Integer(0), label="system_eq_new"))

    # --- V and dV/dt --------------------------------------------------------------
    V = prop1_lyapunov(loop)
    proof.add(definition("V", "Lyapunov function V = -J + z3^2/2 + z4^2/2 + J(z1*, z2*)", V))
    proof.add(check_identity(
        "V_on_circle", "on the circle z3^2 + z4^2 = 1, V - 1/2 = J(z1*, z2*) - J >= 0",
        (V - sp.Rational(1, 2)).subs(z4**2, 1 - z3**2),
        -S.J(S.z1, S.z2) + S.J(S.z1_star, S.z2_star),
        detail="V is bounded below by 1/2 on the state space R^2 x S^1, with equality exactly "
               "at the maximizer (by the concavity hypothesis)",
        finding="The paper calls V positive definite; on the state space R^2 x S^1 it equals 1/2 "
                "at the source, so it is not. The argument only needs V bounded below with "
                "compact sublevel sets, which this step and the radial unboundedness of -J give."))
    Vdot = lyapunov_derivative(V, loop)
    proof.add(check_identity(
        "V_dot", "dV/dt = -k1 <grad J, [z3, z4]>^2 along system_eq_new",
        Vdot, -k1 * inner(g, w) ** 2, label="eq:V_dot", name=r"\dot V",
        detail="Lie derivative of V along the model's embedded loop, simplified; holds for every "
               "J and both grad_perp readings"))
    proof.add(hypothesis(
        "V_radially_unbounded", "V has compact sublevel sets, so trajectories are bounded",
        detail="from the hypotheses 'J radially unbounded' and 'strictly concave'; certified per "
               "field by `sourceseek check` (radially_unbounded, strictly_concave)"))

    # --- LaSalle: the set where dV/dt = 0 -------------------------------------------
    Mdot = lasalle_derivative(loop)
    H = sp.hessian(S.J(S.z1, S.z2), (S.z1, S.z2))
    paper_Mdot = (w.T * k1 * M * H * w)[0] + inner(g, w_perp) * k2 * inner(gp, w)
    proof.add(check_identity(
        "M_dot", "d/dt <grad J, v> = k1 <grad J, v> v^T Hess(J) v + <grad J, [z4, -z3]> k2 "
        "<grad_perp J, v>", Mdot, paper_Mdot, label="LaSalle step of the proof of Prop. 1",
        name=r"\frac{d}{dt}\langle \nabla J, v\rangle"))
    proof.add(check_identity(
        "norm_gradient", "|grad_perp J| = |grad J|", inner(gp, gp), grad_sq,
        label="eq:norm_gradient"))
    cross = cross2(gp, g)
    cross_ok = sp.expand(cross - grad_sq) == 0
    proof.add(implication(
        "crossproduct", "grad_perp J x grad J = |grad J|^2 > 0 when grad J != 0", cross_ok,
        label="eq:crossproduct", lhs=cross, rhs=grad_sq,
        detail=("holds for this reading" if cross_ok else
                f"fails for grad_perp={orient}: the cross product is -|grad J|^2"),
        finding=None if cross_ok else (
            "the +90 degree orthogonal vector of eq:widehat_J violates eq:crossproduct; "
            "Proposition 1's conclusion does not depend on it (see M_on_set)")))
    proof.add(check_identity(
        "perp_collinear", f"<grad_perp J, v> = {'-' if sgn < 0 else ''}<grad J, [z4, -z3]>",
        inner(gp, w), sgn * inner(g, w_perp),
        detail="so grad_perp J and v are co-linear where <grad J, v> = 0"))
    proof.add(check_identity(
        "lagrange", "<grad J, v>^2 + <grad J, [z4, -z3]>^2 = |grad J|^2 (z3^2 + z4^2)",
        inner(g, w) ** 2 + inner(g, w_perp) ** 2, grad_sq * (z3**2 + z4**2),
        detail="so <grad J, [z4, -z3]> != 0 where <grad J, v> = 0, |v| = 1 and grad J != 0"))
    reduced = k1 * M * (w.T * H * w)[0] + sgn * k2 * (grad_sq * (z3**2 + z4**2) - M**2)
    proof.add(check_identity(
        "M_dot_reduced", "d/dt <grad J, v> = k1 M v^T Hess(J) v "
        f"{'-' if sgn < 0 else '+'} k2 (|grad J|^2 |v|^2 - M^2), M = <grad J, v>",
        Mdot, reduced, name=r"\frac{d}{dt}\langle \nabla J, v\rangle",
        detail="exact, everywhere; on the set M = 0 with |v| = 1 it leaves "
                              f"{'-' if sgn < 0 else ''}k2 |grad J|^2"))
    on_set = sgn * k2 * grad_sq
    Jx, Jy = sp.symbols("J_z1 J_z2", real=True)
    sos = sp.expand(on_set.subs({g[0]: Jx, g[1]: Jy}) / (sgn * k2))
    proof.add(implication(
        "M_on_set", "on the set where <grad J, v> = 0 for all t: d/dt <grad J, v> = "
        f"{'-' if sgn < 0 else ''}k2 |grad J|^2, which vanishes only where grad J = 0 (k2 > 0)",
        sp.expand(sos - (Jx**2 + Jy**2)) == 0, lhs=Mdot, rhs=on_set,
        detail="a non-zero multiple of the sum of squares J_z1^2 + J_z2^2, zero iff grad J = 0"))
    proof.add(hypothesis(
        "unique_critical_point", "grad J = 0 only at the maximizer (z1*, z2*)",
        detail="from strict concavity; certified per field by `sourceseek check` "
               "(unique_critical_point, lasalle_only_source)"))
    proof.add(implication(
        "conclusion", "the largest invariant set in {dV/dt = 0} lies in {z1 = z1*, z2 = z2*}",
        all(proof.step(s).ok for s in ("V_dot", "M_dot_reduced", "M_on_set")),
        detail="LaSalle's invariance principle (Khalil, Thm. 3.4) with bounded trajectories"))
    failed = [s.id for s in proof.steps if s.status == "failed"]
    proof.conclusion = (
        ("Every identity of the proof holds for every twice-differentiable J under this reading. "
         if not failed else f"Under this reading the {failing_steps_phrase(failed)}, so the "
         "proof does not go through as written. ")
        + "Convergence rests on the two field hypotheses the proof takes, not on the identities: "
        "bounded trajectories (radial unboundedness) and grad J = 0 only at the maximizer "
        "(strict concavity gives the latter but is not needed for it)."
    )
    return proof


def main(argv: list[str] | None = None) -> int:
    """Run the proof and print its steps (or JSON); exit 0 iff every step holds."""
    return proof_main(build_proof, TITLE, argv)


if __name__ == "__main__":
    sys.exit(main())
