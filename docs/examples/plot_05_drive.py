"""
Up to which dither frequency does ESC work through the robot's drive?
=====================================================================

The paper reports that dither frequencies above 2 rad/s were not possible on
the Nexus robot. Through the robot's wheel loops (four PID-controlled motors
sampled at 20 Hz, with clamps), up to which dither frequency does the ESC loop
still converge, and what does the ideal loop ask of the drive?
"""

import os

import matplotlib.pyplot as plt

import sourceseek

QUICK = os.environ.get("SOURCESEEK_DOCS_QUICK", "1") != "0"
OMEGA0S = (0.5, 1.0, 2.0) if QUICK else (0.2, 0.5, 1.0, 1.5, 2.0, 3.0)
T = 60.0 if QUICK else None  # None: the parameter set's horizon

# %%
# The study
# ---------
# For each dither frequency: the washout's and the wheel loop's gain at
# :math:`\omega_0`, the ideal ESC loop and what it demands of the wheels, and
# the same law run through the drive. The ideal loop's heading turns about
# once per dither period, so its mean yaw rate grows with :math:`\omega_0`;
# the drive clamps the yaw rate.

study = sourceseek.drive_study(omega0s=OMEGA0S, T=T)
limits = study.limits
print(f"yaw rate limit:       {limits['yaw_rate_limit']:.3f} rad/s")
print(f"wheel speed limit:    {limits['wheel_speed_limit']:.3f} rad/s")
print(f"wheel loop bandwidth: {study.wheel_loop_bandwidth:.3f} rad/s")
print()


def mean_yaw(w):
    """Mean |yaw rate| the ideal loop asks for at omega0 = w (None: it failed)."""
    demand = study.wheel_demand[w]
    return None if demand is None else demand["steady_mean_abs_omega"]


print(f"{'omega0':>7}{'washout':>9}{'wheels':>8}{'mean |yaw|':>12}{'converges':>11}")
for w in study.omega0:  # per-frequency results are keyed by omega0
    yaw = mean_yaw(w)
    print(f"{w:>7g}{study.washout[w]['gain']:>9.3f}"
          f"{study.wheel_loop_at_omega0[w]['gain']:>8.3f}"
          f"{'failed' if yaw is None else f'{yaw:.3f}':>12}"
          f"{str(study.converges_through_drive[w]):>11}")

# %%
# The picture
# -----------
# Left: the gains at the dither frequency. Right: the yaw rate the ideal loop
# asks for against the drive's limit; a green band where the loop through the
# drive converges, red where it does not.

ws = list(study.omega0)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.8), layout="constrained")
ax1.plot(ws, [study.washout[w]["gain"] for w in ws], "o-", label="washout")
ax1.plot(ws, [study.wheel_loop_at_omega0[w]["gain"] for w in ws], "s-",
         label="wheel loop")
ax1.set(xlabel="omega0 [rad/s]", ylabel="gain at omega0", title="gains")
ax1.legend()
yaws = [mean_yaw(w) for w in ws]
ax2.plot(ws, [float("nan") if y is None else y for y in yaws], "o-",
         label="ideal loop: mean |yaw rate|")
ax2.axhline(limits["yaw_rate_limit"], color="k", ls="--",
            label="drive's yaw rate limit")
for w in ws:
    ok = study.converges_through_drive[w]
    ax2.axvspan(w - 0.06, w + 0.06, alpha=0.25,
                color="tab:green" if ok else "tab:red")
ax2.set(xlabel="omega0 [rad/s]", ylabel="yaw rate [rad/s]",
        title="through the drive")
ax2.legend(loc="upper left")
