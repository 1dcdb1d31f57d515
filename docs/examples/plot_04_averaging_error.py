r"""
How close is the paper's averaged system to the closed loop?
============================================================

Proposition 2 replaces the ESC closed loop by an averaged system, which should
track the loop's averages better and better as the dither frequency
:math:`\omega_0` grows. Does its error tend to zero, and does the corrected,
phase-locked model that the toolkit derives do better?
"""

import os
import textwrap

import matplotlib.pyplot as plt

import sourceseek

QUICK = os.environ.get("SOURCESEEK_DOCS_QUICK", "1") != "0"
OMEGA0 = (30, 100, 300) if QUICK else (30, 50, 80, 100, 150, 200, 300)

# %%
# The sweep
# ---------
# For each :math:`\omega_0` the closed loop is integrated and averaged over one
# dither period, and compared with both averaged models; the order p of
# :math:`e \sim \omega_0^{-p}` is fitted. The loop diverges with the washout at
# rest, so the comparison uses ``washout_init = "steady"``.

res = sourceseek.averaging_error_sweep(
    omega0=OMEGA0, reading={"washout_init": "steady"},
)
print(textwrap.fill(res.definition, width=78))
print()
print(f"{'omega0':>8}{'paper [m]':>12}{'corrected [m]':>16}")
rows = zip(res.omega0, res.error_paper, res.error_corrected, strict=True)
for w, ep, ec in rows:  # None: the loop could not be compared there
    ep, ec = (f"{e:.4f}" if e is not None else "n/a" for e in (ep, ec))
    print(f"{w:>8g}{ep:>12}{ec:>16}")
print(f"fitted order: paper {res.order_paper:.2f}, "
      f"corrected {res.order_corrected:.2f}")
print()
print(textwrap.fill("paper's model: " + res.verdict_paper, width=78))
print(textwrap.fill("corrected model: " + res.verdict_corrected, width=78))
for note in res.notes:
    print(textwrap.fill("note: " + note, width=78, subsequent_indent="  "))

fig, ax = plt.subplots(figsize=(5.5, 4), layout="constrained")
ax.loglog(res.omega0, res.error_paper, "o-",
          label="paper's averaged system")
ax.loglog(res.omega0, res.error_corrected, "s-",
          label="corrected (phase-locked) model")
ax.set(xlabel="omega0 [rad/s]", ylabel="averaging error e [m]",
       title="averaging error against the dither frequency")
ax.legend()
