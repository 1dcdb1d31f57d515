"""
Does the ESC loop of Sec. V reach the source?
=============================================

The paper's ESC simulations start the robot at (-7 m, 6 m, 90 deg) on the
quadratic map :math:`J = -z_1^2 - z_2^2`. Does the loop reach the source, and
does the answer depend on the washout filter's initial state, which the paper
never states (the :doc:`washout_init reading </readings/washout_init>`)?
"""

import os
import textwrap

import matplotlib.pyplot as plt

import sourceseek
from sourceseek.core.errors import IntegrationError

QUICK = os.environ.get("SOURCESEEK_DOCS_QUICK", "1") != "0"
T = 50.0 if QUICK else 300.0

# %%
# With the washout started steady
# -------------------------------
# One call integrates the closed loop with the paper's ESC parameters for this
# map (``esc_quadratic``); the trajectory carries the parameters and the
# reading it was computed with.

tr = sourceseek.simulate(
    "esc", "quadratic", (-7, 6, 90),
    reading={"washout_init": "steady"}, T=T, samples=int(20 * T) + 1,
)
d = tr.distance_to((0.0, 0.0))
print("reading:   ", dict(tr.reading))
print("parameters:", dict(tr.params))
print(f"distance to the source: {d[0]:.2f} m at t = 0,")
print(f"                        {d[-1]:.3f} m at t = {tr.t[-1]:g} s")

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.8), layout="constrained")
ax1.plot(tr.z1, tr.z2, lw=0.8)
ax1.plot([tr.z1[0]], [tr.z2[0]], "o", label="start")
ax1.plot([0], [0], "*", ms=12, label="source")
ax1.set(xlabel="z1 [m]", ylabel="z2 [m]", title="path", aspect="equal")
ax1.legend(loc="upper right")
ax2.semilogy(tr.t, d)
ax2.set(xlabel="t [s]", ylabel="distance to the source [m]", title="distance")

# %%
# With the washout at rest (the default reading)
# ----------------------------------------------
# The Appendix writes the washout's output as a convolution from t = 0, i.e. a
# filter at rest. From the same start the loop then escapes to infinity: the
# toolkit raises an error that says when and where, instead of returning a
# partial trajectory (the command line exits with status 3).

try:
    sourceseek.simulate("esc", "quadratic", (-7, 6, 90), T=T, samples=101)
except IntegrationError as exc:
    print(f"escaped at t = {exc.time:.4f} s (cause: {exc.cause})")
    print(textwrap.fill(str(exc), width=78))
