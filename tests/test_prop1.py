import sympy as sp

from sourceseek.api import prove
from sourceseek.core.readings import Reading
from sourceseek.proofs import prop1_gradient_ascent as prop1
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.model import embedded_closed_loop, inner, perp


def test_every_step_verified_for_generic_J():
    proof = prove("prop1")
    assert proof.verified
    kinds = {s.status for s in proof.steps}
    assert "failed" not in kinds and "verified" in kinds
    vdot = proof.step("V_dot")
    assert vdot.status == "verified" and vdot.label == "eq:V_dot"
    assert vdot.residual == 0


def test_V_dot_fails_when_the_law_has_the_wrong_sign():
    g = sp.Matrix([sp.diff(S.J(S.z1, S.z2), S.z1), sp.diff(S.J(S.z1, S.z2), S.z2)])
    w = sp.Matrix([S.z3, S.z4])
    wrong = embedded_closed_loop(None, Reading(), u=-S.k1 * inner(w, g))
    proof = prop1.build_proof(Reading(), loop=wrong)
    assert not proof.verified
    step = proof.step("V_dot")
    assert step.status == "failed"
    assert step.witness is not None and max(abs(r) for r in step.witness["residual"]) > 0
    # residual is exactly 2 k1 <grad J, v>^2 (the sign flipped)
    from sourceseek.symbolic.proof import plain
    Jx, Jy = sp.Symbol("J_z1", real=True), sp.Symbol("J_z2", real=True)
    assert sp.expand(step.residual - 2 * S.k1 * (Jx * S.z3 + Jy * S.z4) ** 2) == 0
    assert plain(g[0]) == Jx


def test_lasalle_step_fails_when_omega_ignores_the_gradient():
    w = sp.Matrix([S.z3, S.z4])
    g = sp.Matrix([sp.diff(S.J(S.z1, S.z2), S.z1), sp.diff(S.J(S.z1, S.z2), S.z2)])
    wrong = embedded_closed_loop(None, Reading(), omega=-S.k2 * inner(w, perp(g, "minus90")) + 1)
    proof = prop1.build_proof(Reading(), loop=wrong)
    assert proof.step("V_dot").status == "verified"  # V-dot does not depend on omega
    assert proof.step("M_dot").status == "failed"


def test_plus90_violates_only_the_crossproduct_definition():
    proof = prove("prop1", Reading(grad_perp="plus90"))
    failed = [s.id for s in proof.steps if s.status == "failed"]
    assert failed == ["crossproduct"]
    assert proof.step("M_on_set").status == "verified"
    # the conclusion follows the steps: it names the failed one instead of claiming all hold
    assert "the step crossproduct fails" in proof.conclusion
    assert "Every identity" not in proof.conclusion
    assert "Every identity" in prove("prop1").conclusion


def test_latex_is_rendered_with_labels():
    proof = prove("prop1")
    d = proof.to_dict()
    step = next(s for s in d["steps"] if s["id"] == "V_dot")
    assert "J_{z_1}" in step["latex"] and step["label"] == "eq:V_dot"
