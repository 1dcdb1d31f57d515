"""
Does Proposition 1 hold as proved?
==================================

Proposition 1 says that the gradient law steers the unicycle to the maximum of
any twice-differentiable, radially unbounded, strictly concave J. Its proof is
a chain of identities and a LaSalle argument. Does every step hold, for an
undefined J, and under both readings of the orthogonal gradient
(:doc:`grad_perp </readings/grad_perp>`)?
"""

import textwrap

import sourceseek

# %%
# The executable proof
# --------------------
# Each step is checked by SymPy for an undefined J; the steps that the proof
# takes as hypotheses (radial unboundedness, a unique critical point) are
# marked as such and certified per field by :func:`sourceseek.check_field`.

proof = sourceseek.prove("prop1")
print(textwrap.fill(proof.statement, width=78))
print()
print(f"{'step':<23}{'paper label':<38}status")
for step in proof.steps:
    print(f"{step.id:<23}{step.label or '':<38}{step.status}")
print()
print("verified:", proof.verified)

# %%
# Findings
# --------
# Where the paper's text and the computation disagree, the step says so.

for step_id, finding in proof.findings:
    print(textwrap.fill(f"{step_id}: {finding}", width=78))

# %%
# Under the other reading
# -----------------------
# With the orthogonal gradient turned by +90 degrees (as eq:widehat_J writes
# it for ESC), eq:crossproduct is the one step that fails.

other = sourceseek.prove("prop1", reading={"grad_perp": "plus90"})
print("verified:", other.verified)
print("failed steps:", [s.id for s in other.steps if s.status == "failed"])
