"""The averaging-error study: the full ESC loop against the averaged models, vs omega0.

For the Sec. V ESC parameters on the quadratic map, from the first initial
condition of Sec. V, the averaging error e(omega0) of the paper's averaged
system and of the corrected, phase-locked averaged model is measured over a
log-spaced omega0 sweep, under both readings of the washout's initial state,
and the order p of e ~ omega0^(-p) is fitted. In the full run, a scan over
k2 a shows the corrected model's domain of validity (k2 a > 1).

Run standalone: ``python analysis/averaging_error.py [--quick] [--out DIR]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from sourceseek.report.figsave import save_figure
from sourceseek.report.plots import averaging_error_figure
from sourceseek.report.sections import script_arguments
from sourceseek.studies.averaging_error import (
    CI_LEVEL,
    DEFAULT_OMEGA0,
    averaging_error_sweep,
)

REPORT_SECTION = {"id": "averaging", "title": "The averaging error of the ESC loop", "order": 45}
IC = (-7.0, 6.0, 90.0)
QUICK_OMEGA0 = (20.0, 60.0, 180.0)
#: dither amplitudes of the k2 a scan (with the Sec. V gain k2 they span k2 a from below 1 to 10)
K2A_SCAN_A = (0.075, 0.2, 0.5, 0.04)
K2A_OMEGA0 = (40.0, 80.0, 160.0, 320.0)
K2A_T = 10.0
K2A_READING = {"washout_init": "steady"}


def run(*, quick: bool = False) -> dict:
    """Run the study.

    Parameters
    ----------
    quick : bool
        Reduced run: 3 frequencies, T = 8 s, no k2 a scan.

    Returns
    -------
    dict
        ``{"rest": AveragingErrorResult, "steady": ..., "k2a_scan": [...]}``.
    """
    omegas = QUICK_OMEGA0 if quick else DEFAULT_OMEGA0
    T = 8.0 if quick else 30.0
    out: dict[str, object] = {}
    for init in ("rest", "steady"):
        out[init] = averaging_error_sweep("quadratic", IC, omega0=omegas, T=T,
                                          reading={"washout_init": init}, keep_curves=True)
    scan = []
    if not quick:
        for a in K2A_SCAN_A:
            r = averaging_error_sweep("quadratic", IC, omega0=K2A_OMEGA0, T=K2A_T,
                                      set_values={"a": a}, reading=dict(K2A_READING))
            scan.append({"a": a, "k2a": r.params["k2"] * r.params["a"], "result": r})
    out["k2a_scan"] = scan
    return out


def _trajectory_figure(res, figures_dir, name):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.6))
    axes = fig.subplots(1, 2)
    ws = sorted(res.curves)
    pick = [ws[0], ws[-1]] if len(ws) > 1 else ws
    for ax, w in zip(axes, pick, strict=False):
        c = res.curves[w]
        ax.plot(c["zbar"][:, 0], c["zbar"][:, 1], "k-", lw=1.2, label="full loop, 1-period average")
        if "paper" in c:
            ax.plot(c["paper"][:, 0], c["paper"][:, 1], "r--", lw=1, label="paper's averaged")
        if "corrected" in c:
            ax.plot(c["corrected"][:, 0], c["corrected"][:, 1], "b:", lw=1.4,
                    label="corrected averaged")
        ax.plot([0], [0], "k*", ms=8)
        ax.set_title(rf"$\omega_0$ = {w:g} rad/s")
        ax.set_xlabel("z1 [m]")
        ax.set_ylabel("z2 [m]")
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].legend(fontsize=7)
    save_figure(fig, figures_dir, name)
    return f"figures/{name}"


def _ci(ci) -> str:
    return "n/a" if ci is None else f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def report_section(ctx):
    """The report section: table, figures, fitted orders, verdicts."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import Code, Figure, Heading, Num, Para, Table, joined

    res = run(quick=ctx.quick)
    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    R = {}
    blocks = [Para([res["rest"].definition, ". Command: ",
                    Code("sourceseek averaging --json"), " (one reading per run)."])]
    fig = averaging_error_figure([res["rest"], res["steady"]],
                                 [" (washout at rest)", " (washout steady)"])
    save_figure(fig, ctx.figures_dir, "averaging_error")
    for init in ("rest", "steady"):
        r = res[init]
        key = f"averaging.{init}"
        R[init] = r.to_dict()
        rows = []
        for i, w in enumerate(r.omega0):
            def cell(v, k, i=i, key=key):
                return "failed" if v is None else Num(f"{key}.{k}[{i}]", v, ".3g", "m")
            rows.append([Num(f"{key}.omega0[{i}]", w, ".4g"),
                         cell(r.error_paper[i], "error_paper"),
                         cell(r.error_corrected[i], "error_corrected"),
                         cell(r.solver_error[i], "solver_error")])
        blocks += [
            Heading(f"Washout initial state: {init}", 2),
            Para(["Sec. V ESC parameters (", ", ".join(f"{k} = {v:g}" for k, v in r.params.items()),
                  "), quadratic map, initial condition ", str(tuple(r.ic)), ", T = ",
                  Num(f"{key}.T", r.T, "g", "s"), "; reading ",
                  ", ".join(f"{k} = {v}" for k, v in r.reading.items()), "."]),
            Table(["omega0 [rad/s]", "e paper", "e corrected", "solver error"], rows),
            Para(["Paper's averaged system: fitted order over all points ",
                  Num(f"{key}.order_paper", r.order_paper, ".3g") if r.order_paper is not None
                  else "n/a", ", over the tail (the ",
                  str(r.tail_paper.get("n_tail", "")), " highest frequencies) ",
                  Num(f"{key}.order_paper_tail", r.order_paper_tail, ".3g")
                  if r.order_paper_tail is not None else "n/a", "; verdict: ", r.verdict_paper,
                  "."]),
            Para(["Corrected model: fitted order ",
                  Num(f"{key}.order_corrected", r.order_corrected, ".3g")
                  if r.order_corrected is not None else "n/a", "; verdict: ",
                  r.verdict_corrected, "."]),
            Para([Num("averaging.ci_level_percent", 100 * CI_LEVEL, "g", "%"),
                  " t-intervals of the orders over all points: paper ",
                  _ci(r.order_paper_ci), ", corrected ", _ci(r.order_corrected_ci),
                  "; over the tail: paper ", _ci(r.order_paper_tail_ci), ", corrected ",
                  _ci(r.order_corrected_tail_ci), ". A verdict needs at least ",
                  str(r.tail_corrected.get("min_points", "")), " frequencies in the tail, a "
                  "monotone tail and an interval wholly on one side of the order threshold; "
                  "else it is undetermined."]),
        ]
        spi = r.small_perturbation
        if spi and not spi["small"]:
            blocks.append(Para([
                "Warning: the averaging assumes C Delta / A small; at these inputs ",
                spi["quantity"], " runs from ",
                f"{min(spi['eps']):.3g}", " to ", f"{max(spi['eps']):.3g}",
                " (threshold ", f"{spi['threshold']:g}", "), with C = max(C_z1, C_z2) = ",
                f"{spi['C']:g}", ", Delta = ", spi["Delta_definition"], " = ",
                f"{spi['Delta']:.3g}", ", A = ", spi["A"], "."]))
        for i, msg in enumerate(r.failures):
            if msg:
                blocks.append(Para(["At omega0 = ", Num(f"{key}.omega0[{i}]", r.omega0[i], ".4g"),
                                    " rad/s the comparison is impossible: ", msg, "."]))
        tpath = _trajectory_figure(r, ctx.figures_dir, f"averaging_paths_{init}")
        blocks.append(Figure(tpath, [f"Washout {init}: the full loop's one-period moving "
                                     "average against the two averaged models, at the lowest "
                                     "and highest omega0 of the sweep (script "
                                     "analysis/averaging_error.py)."]))
    blocks.append(Figure("figures/averaging_error", [
        "Averaging error against omega0 for the paper's averaged system (red) and the "
        "corrected phase-locked model (blue), Sec. V parameters, quadratic map, both washout "
        "readings (script analysis/averaging_error.py)."]))
    if res["k2a_scan"]:
        rows = []
        R["k2a_scan"] = []
        for j, item in enumerate(res["k2a_scan"]):
            r = item["result"]
            R["k2a_scan"].append({"a": item["a"], "k2a": item["k2a"], **r.to_dict()})
            base = f"averaging.k2a_scan[{j}]"
            rows.append([Num(f"{base}.k2a", item["k2a"], ".3g"),
                         Num(f"{base}.order_corrected", r.order_corrected, ".3g")
                         if r.order_corrected is not None else "not applicable",
                         Num(f"{base}.order_paper_tail", r.order_paper_tail, ".3g")
                         if r.order_paper_tail is not None else "n/a"])
        blocks += [Heading("Domain of validity: k2 a", 2),
                   Para(["The corrected model needs phase locking, k2 a > 1. Orders over omega0 "
                         "in {", *joined([Num(f"{base}.omega0[{i}]", w, "g")
                                          for i, w in enumerate(r.omega0)]),
                         "} rad/s, T = ",
                         Num(f"{base}.T", r.T, "g", "s"), ", washout ",
                         r.reading["washout_init"], ", k2 = ",
                         Num(f"{base}.params.k2", r.params["k2"], "g"), ":"]),
                   Table(["k2 a", "order corrected", "tail order paper"], rows)]
    sec.blocks = blocks
    # the level of the orders' confidence intervals, which the prose and the verdicts quote
    sec.results = {**R, "ci_level": CI_LEVEL, "ci_level_percent": 100 * CI_LEVEL}
    return sec


def main(argv: list[str] | None = None) -> int:
    """Run the study and write its numbers (JSON) and figure."""
    args = script_arguments(__doc__, argv, out="out/averaging_error")
    res = run(quick=args.quick)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    save_figure(averaging_error_figure([res["rest"], res["steady"]],
                                       [" (rest)", " (steady)"]), out, "averaging_error")
    data = {k: res[k].to_dict() for k in ("rest", "steady")}
    data["k2a_scan"] = [{"a": i["a"], "k2a": i["k2a"], **i["result"].to_dict()}
                        for i in res["k2a_scan"]]
    (out / "averaging_error.json").write_text(json.dumps(data, indent=2, default=float))
    print(json.dumps({k: data[k]["verdict_corrected"] for k in ("rest", "steady")}))
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
