"""The lab's fitted fan field: speed and gradient maps, critical circles, release outcomes.

Analyses [1] eq:fitted_poly with :mod:`sourceseek.studies.fan`: where v rises and falls
with the distance d, its critical circles and their kind, where it is
non-physical, where the airflow direction (the sensors' proxy for grad J) and
grad J disagree, and where projected gradient ascent takes a robot released at
various distances (predicted from the sign of dv/dd, confirmed by simulating
eq:closed_loop with k1 = 1, k2 = 20 of Sec. VI.B).

Writes ``fan_field_maps.png/.pdf`` (speed and |grad J| maps) and
``fan_field_profile.png/.pdf`` (v against R and against d) and a JSON of the
numbers.

Run standalone: ``python analysis/fan_field.py [--quick] [--out DIR]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.ticker import MaxNLocator

from sourceseek.core.params import FAN_FIT, get_parameter_set
from sourceseek.report.figsave import save_figure
from sourceseek.report.plots import plain_log_ticks
from sourceseek.report.sections import script_arguments
from sourceseek.studies.fan import (
    analyze_fan,
    fan_functions,
    radial_rate_identity,
    release_outcomes,
    sign_relation_on_grid,
    simulate_releases,
)

REPORT_SECTION = {"id": "fan_field", "title": "The lab's fan field (eq:fitted_poly)",
                  "order": 50}

RELEASES = (0.55, 0.6, 0.7, 0.8, 1.0, 2.0, 3.0, 5.0)
RELEASES_QUICK = (0.6, 0.8, 2.0)
MAP_HALF_WIDTH = 3.0  # [m], the maps' extent about the fan


def run(*, quick: bool = False, out: str | Path = "fan_field_out") -> dict:
    """Analyse the fan field and draw its maps.

    Parameters
    ----------
    quick : bool
        Coarser grids and fewer release distances (CI).
    out : path-like
        Folder for the figures.

    Returns
    -------
    dict
        ``analysis`` (:meth:`FanAnalysis.to_dict`), ``radial_identity`` (whether
        d' = k1 v_d <r_hat, v>^2 simplified to 0), ``releases`` (predicted),
        ``simulated`` (closed-loop runs), ``agree`` (prediction and simulation
        agree for every release), ``sign_relation`` (area fractions of the map
        where the upwind direction is / is not the gradient direction),
        ``figures``.
    """
    out = Path(out)
    fit = FAN_FIT
    an = analyze_fan(fit)
    fns = fan_functions(fit)
    _, _, residual = radial_rate_identity(fit)
    d0s = RELEASES_QUICK if quick else RELEASES
    pred = release_outcomes(d0s, fit)
    sims = simulate_releases(d0s, (0.0, 150.0) if quick else (0.0, 60.0, 150.0),
                             T=60.0 if quick else 100.0)
    agree = True
    for p in pred:
        for s in (s for s in sims if s.d0 == p.d0):
            if p.d_final is None:
                agree &= bool(s.left_active_area)
            else:
                agree &= (not s.left_active_area) and s.d_final is not None and abs(
                    s.d_final - p.d_final) < 1e-3
    # maps
    n = 161 if quick else 401
    g = np.linspace(-MAP_HALF_WIDTH, MAP_HALF_WIDTH, n)
    Z1, Z2 = np.meshgrid(g, g)
    dist = np.hypot(Z1 - fit.center[0], Z2 - fit.center[1])
    ok = dist >= fit.d_min
    V = np.full(Z1.shape, np.nan)
    G = np.full(Z1.shape, np.nan)
    C = np.full(Z1.shape, np.nan)
    V[ok] = np.asarray(fns["J"](Z1[ok], Z2[ok]), dtype=float)
    g1, g2 = (np.asarray(a, dtype=float) for a in fns["grad"](Z1[ok], Z2[ok]))
    G[ok] = np.hypot(g1, g2)
    C[ok] = sign_relation_on_grid(Z1[ok], Z2[ok], fit)
    inside = ok & (dist <= MAP_HALF_WIDTH)
    agree_frac = float(np.mean(C[inside] > 0))
    fail_frac = float(np.mean(C[inside] < 0))
    # drawn for the report's print width: the maps share their y axis (the second prints
    # no y labels next to the first one's colour bar) and each colour bar has five ticks
    fig = Figure(figsize=(6.4, 3.0), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    cs = axes[0].contourf(Z1, Z2, V, levels=30, cmap="viridis")
    cs2 = axes[1].contourf(Z1, Z2, np.log10(G), levels=30, cmap="magma")
    for ax, c, label in ((axes[0], cs, "v [m/s]"), (axes[1], cs2, "log10 |grad J| [(m/s)/m]")):
        fig.colorbar(c, ax=ax, label=label).locator = MaxNLocator(5)
    step = max(1, n // 20)
    sl = (slice(None, None, step), slice(None, None, step))
    W1, W2 = (np.full(Z1.shape, np.nan) for _ in range(2))
    w1, w2 = (np.asarray(a, dtype=float) for a in fns["airflow"](Z1[ok], Z2[ok]))
    W1[ok], W2[ok] = w1, w2
    axes[0].quiver(Z1[sl], Z2[sl], W1[sl], W2[sl], color="w", scale=80, width=0.003)
    axes[1].contour(Z1, Z2, C, levels=[0.0], colors="c", linewidths=0.8)
    for ax in axes:
        for c in an.active_critical:
            ax.add_patch(Circle(fit.center, c.d, fill=False, ls="--", lw=1.0,
                                    color="r" if c.kind == "maximum" else "b"))
        ax.add_patch(Circle(fit.center, fit.d_min, fill=True, color="0.85"))
        ax.set_aspect("equal")
        ax.set_xlabel("z1 [m]")
    axes[0].set_ylabel("z2 [m]")
    axes[0].set_title("speed v and airflow w (arrows)", fontsize=9)
    axes[1].set_title("|grad J|; red: ridge, blue: valley", fontsize=9)
    figs = save_figure(fig, out, "fan_field_maps")
    # profiles
    R = np.linspace(0.0, 1.2, 601)
    d = np.linspace(fit.d_min, 12.0, 2001)
    fig = Figure(figsize=(10, 3.6))
    axes = fig.subplots(1, 2)
    axes[0].plot(R, np.asarray(fns["v"](fit.r_f / np.maximum(R, 1e-9)), dtype=float))
    axes[0].axvspan(0, an.R_max, color="0.9", label="active area d >= d_min")
    axes[0].set_xlabel("R = r_f / d")
    axes[0].set_ylabel("v [m/s]")
    axes[0].legend(fontsize=8)
    axes[1].plot(d, np.asarray(fns["v"](d), dtype=float))
    axes[1].axhline(0.0, color="0.5", lw=0.6)
    for c in an.active_critical:
        axes[1].axvline(c.d, ls="--", color="r" if c.kind == "maximum" else "b", lw=0.8)
    if an.d_zero is not None:
        axes[1].axvline(an.d_zero, ls=":", color="k", lw=0.8)
    axes[1].set_xscale("log")
    plain_log_ticks(axes[1].xaxis)
    axes[1].set_xlabel("d [m]")
    axes[1].set_ylabel("v [m/s]")
    fig.tight_layout()
    figs += save_figure(fig, out, "fan_field_profile")
    ring = [i for i in an.intervals if not i.upwind_is_gradient and math.isfinite(i.d_hi)
            and i.trend == "increasing"]
    return {
        "analysis": an.to_dict(),
        "radial_identity": bool(residual == 0),
        "releases": [p.to_dict() for p in pred],
        "simulated": [s.to_dict() for s in sims],
        "agree": bool(agree),
        "sign_relation": {"map_half_width": MAP_HALF_WIDTH, "agree_fraction": agree_frac,
                          "fail_fraction": fail_frac,
                          "fail_ring": [[i.d_lo, i.d_hi] for i in ring]},
        "params": dict(get_parameter_set("grad_experiment").values),
        "figures": figs,
    }


def report_section(ctx):
    """The fan field section of the report."""
    import sympy as sp

    from sourceseek.report.build import Section
    from sourceseek.report.templates import render_template
    from sourceseek.studies.fan import v_of_R

    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    res = run(quick=ctx.quick, out=ctx.figures_dir)
    crit = res["analysis"]["critical"]
    ridge = [c for c in crit if c["kind"] == "maximum" and c["in_active_area"]]
    valley = [c for c in crit if c["kind"] == "minimum" and c["in_active_area"]]
    sec.results = {k: v for k, v in res.items() if k != "figures"}
    sec.results["ridge_d"] = ridge[-1]["d"] if ridge else None
    sec.results["valley_d"] = valley[0]["d"] if valley else None
    sec.blocks += render_template("fan_field", {
        **{k: res[k] for k in ("analysis", "sign_relation", "radial_identity", "params", "agree",
                               "releases", "simulated")},
        "fitted_tex": sp.latex(sp.N(v_of_R(FAN_FIT), 6))}, section=sec)
    return sec


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python analysis/fan_field.py [--quick] [--out DIR]``."""
    a = script_arguments(__doc__, argv, out="fan_field_out")
    res = run(quick=a.quick, out=a.out)
    Path(a.out, "fan_field.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    print(json.dumps({k: res[k] for k in ("agree", "radial_identity", "sign_relation")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
