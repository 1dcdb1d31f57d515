r"""
Does my field satisfy the hypotheses of Proposition 1?
======================================================

Proposition 1 asks for a strictly concave, radially unbounded field with a
unique critical point, and its proof for :math:`\dot V \le 0` and LaSalle's
condition. Given a field of your own, written as an expression in ``z1, z2``,
which of these hold on a region, certified by interval arithmetic? And what
about the paper's own non-quadratic map of Sec. V.A?
"""

import matplotlib.pyplot as plt
import numpy as np
import sympy as sp

import sourceseek

# %%
# A user field
# ------------
# The expression is parsed by a whitelist, never evaluated. Without a region
# every check answers the hypothesis as the paper states it, over the whole
# plane (``scope`` is ``global``): ``holds`` is a proof there, ``fails`` comes
# with a witness, and a check that cannot decide says ``undecided`` and why.
# Given a region, the verdicts are about that box only (``scope`` ``region``).

check = sourceseek.check_field("-z1**2 - 2*z2**2", method="interval")
print("scope:", check.scope, "(inner box of the proof:", check.region.bounds, ")")
for name, result in check.checks.items():
    print(f"{name:<28}{result.status}")

# %%
# The paper's cubic valley
# ------------------------
# :math:`J = -z_1^2 - (z_2^2 - z_1^3)^2` is not concave, although it still
# has a unique critical point: the check returns a point where the Hessian is
# not negative definite.

valley = sourceseek.check_field("cubic_valley", method="interval")
for name, result in valley.checks.items():
    print(f"{name:<28}{result.status}")
w = valley.checks["strictly_concave"].witness
print("witness:", {k: w[k] for k in ("z1", "z2", "quantity", "value")})

field = sourceseek.get_field("cubic_valley")
z1, z2 = sp.symbols("z1 z2")
J = sp.lambdify((z1, z2), field.J, "numpy")
lo1, hi1, lo2, hi2 = valley.region.bounds
g1, g2 = np.meshgrid(np.linspace(lo1, hi1, 301),
                     np.linspace(lo2, hi2, 301))
fig, ax = plt.subplots(figsize=(5.5, 4.5), layout="constrained")
ax.contour(g1, g2, -np.log1p(-J(g1, g2)), levels=20, cmap="viridis")
ax.plot([w["z1"]], [w["z2"]], "rx", ms=10, mew=2,
        label="not concave here (witness)")
ax.plot([0], [0], "k*", ms=12, label="source")
ax.set(xlabel="z1 [m]", ylabel="z2 [m]",
       title="cubic valley: contours of -log(1 - J)")
ax.legend(loc="lower left")
