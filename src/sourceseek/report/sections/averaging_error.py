"""The averaging-error study: the full ESC loop against the averaged models, vs omega0.

For the Sec. V ESC parameters on the quadratic map, from the first initial
condition of Sec. V, the averaging error e(omega0) of the paper's averaged
system and of the corrected, phase-locked averaged model is measured over a
log-spaced omega0 sweep, under both readings of the washout's initial state,
and the order p of e ~ omega0^(-p) is fitted. In the full run, the second-order
phase-locked model (measured through the near-identity map) is added, a scan
over k2 a shows the corrected model's domain of validity (k2 a > 1), the validity map
runs on its 12 x 12 grid (batched), and every averaged model is measured on each of the
paper's fields (:func:`sourceseek.studies.averaging_map.field_orders`).

Run standalone: ``python analysis/averaging_error.py [--quick] [--out DIR]``.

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
from typing import Any

import numpy as np

from sourceseek.report.figsave import save_figure
from sourceseek.report.plots import averaging_error_figure
from sourceseek.report.sections import script_arguments, task_results_or_run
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
#: The reduced validity map (``analysis/averaging_map.py --quick``): 6 x 6 cells. The full
#: report runs the CLI's default 12 x 12 grid (batched, it takes well under a minute).
MAP_K2A = (0.4, 0.6, 0.8, 2.0, 4.0, 8.0)
MAP_OMEGA0 = (40.0, 65.0, 105.0, 170.0, 275.0, 445.0)
MAP_T = 4.0


def report_tasks(quick: bool) -> list[str]:
    """The study's independent pieces of work, for parallel report builds.

    The two washout readings; in a full run also the validity map, one task per field of
    :data:`sourceseek.studies.averaging_map.PAPER_FIELD_CASES` (merged in their order by
    :func:`sourceseek.studies.averaging_map.merge_field_orders`) and one per dither
    amplitude of the k2 a scan. Each task computes exactly what :func:`run` computes for
    that piece, so the section is the same however its pieces were run.
    """
    ids = ["rest", "steady"]
    if not quick:
        from sourceseek.studies.averaging_map import PAPER_FIELD_CASES

        ids += ["map", *(f"fields.{i}" for i in range(len(PAPER_FIELD_CASES))),
                *(f"k2a.{j}" for j in range(len(K2A_SCAN_A)))]
    return ids


def run_report_task(task_id: str, quick: bool):
    """Run one task of :func:`report_tasks`; the result is picklable."""
    omegas = QUICK_OMEGA0 if quick else DEFAULT_OMEGA0
    if task_id in ("rest", "steady"):
        # the second-order model (derived at the study's parameters, a few seconds, and
        # its runs at every frequency): the full run only
        models = ("paper", "locked1") if quick else ("paper", "locked1", "locked2")
        return averaging_error_sweep("quadratic", IC, omega0=omegas, T=8.0 if quick else 30.0,
                                     reading={"washout_init": task_id}, keep_curves=True,
                                     models=models)
    if not quick and task_id == "map":
        from sourceseek.studies.averaging_map import (
            DEFAULT_K2A,
            DEFAULT_MAP_OMEGA0,
            validity_map,
        )

        return validity_map("quadratic", IC, k2a=DEFAULT_K2A, omega0=DEFAULT_MAP_OMEGA0,
                            T=MAP_T, reading=dict(K2A_READING))
    kind, _, index = task_id.partition(".")
    if not quick and kind == "fields" and index.isdigit():
        from sourceseek.studies.averaging_map import PAPER_FIELD_CASES, field_orders

        return field_orders(PAPER_FIELD_CASES[int(index):int(index) + 1],
                            washout_init=K2A_READING["washout_init"])
    if not quick and kind == "k2a" and index.isdigit():
        a = K2A_SCAN_A[int(index)]
        r = averaging_error_sweep("quadratic", IC, omega0=K2A_OMEGA0, T=K2A_T,
                                  set_values={"a": a}, reading=dict(K2A_READING))
        return {"a": a, "k2a": r.params["k2"] * r.params["a"], "result": r}
    raise ValueError(f"averaging: no report task {task_id!r} in a "
                     f"{'quick' if quick else 'full'} run")


def run(*, quick: bool = False, precomputed: dict | None = None) -> dict:
    """Run the study.

    Parameters
    ----------
    quick : bool
        Reduced run: 3 frequencies, T = 8 s, no second-order model, no k2 a scan.
    precomputed : dict, optional
        Results of tasks of :func:`report_tasks` already computed (by id), e.g. in
        parallel by the report; the others are computed here.

    Returns
    -------
    dict
        ``{"rest": AveragingErrorResult, "steady": ..., "k2a_scan": [...], "map":
        ValidityMap or None, "fields": FieldOrders or None}``.
    """
    task = task_results_or_run(run_report_task, quick, precomputed)

    ids = report_tasks(quick)
    out: dict[str, object] = {init: task(init) for init in ("rest", "steady")}
    out["map"] = task("map") if "map" in ids else None
    out["fields"] = None
    if not quick:
        from sourceseek.studies.averaging_map import merge_field_orders

        out["fields"] = merge_field_orders([task(t) for t in ids if t.startswith("fields.")])
    out["k2a_scan"] = [task(t) for t in ids if t.startswith("k2a.")]
    return out


def trajectory_figure(res):
    """The paths of the full loop and of the averaged models at the lowest and highest omega0.

    One panel per frequency, sized for the report's print width (about 5.2 in); one
    legend below the panels, clear of the paths. `res` is an
    :class:`~sourceseek.studies.averaging.AveragingErrorResult` (its ``curves``).
    Returns a matplotlib Figure.
    """
    from matplotlib.figure import Figure

    ws = sorted(res.curves)
    pick = [ws[0], ws[-1]] if len(ws) > 1 else ws
    fig = Figure(figsize=(5.2, 3.3))
    axes = np.atleast_1d(fig.subplots(1, len(pick), squeeze=False)).ravel()
    for ax, w in zip(axes, pick, strict=True):
        c = res.curves[w]
        ax.plot(c["zbar"][:, 0], c["zbar"][:, 1], "k-", lw=1.2, label="full loop, 1-period average")
        if "paper" in c:
            ax.plot(c["paper"][:, 0], c["paper"][:, 1], "r--", lw=1, label="paper's averaged")
        if "corrected" in c:
            ax.plot(c["corrected"][:, 0], c["corrected"][:, 1], "b:", lw=1.4,
                    label="corrected averaged")
        if "locked2" in c:
            ax.plot(c["locked2"][:, 0], c["locked2"][:, 1], "g-.", lw=1.0,
                    label="second-order locked (moving average)")
        ax.plot([0], [0], "k*", ms=8, label="source")
        ax.set_title(f"\u03c9\u2080 = {w:g} rad/s", fontsize=8)  # no mathtext: no small script
        ax.set_xlabel("z1 [m]", fontsize=8)
        ax.set_ylabel("z2 [m]", fontsize=8)
        ax.tick_params(labelsize=8)
        ax.set_aspect("equal", adjustable="datalim")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    rows = int(math.ceil(len(labels) / 2))
    fig.tight_layout(rect=(0, min(0.5, (0.17 * rows + 0.05) / 3.3), 1, 1))
    return fig


def _trajectory_figure(res, figures_dir, name):
    save_figure(trajectory_figure(res), figures_dir, name)
    return f"figures/{name}"


def _ci(ci) -> str:
    return "n/a" if ci is None else f"[{ci[0]:.3g}, {ci[1]:.3g}]"


def report_section(ctx):
    """The report section: table, figures, fitted orders, verdicts."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import (
        Code,
        Figure,
        Heading,
        Math,
        Num,
        Para,
        Table,
        joined,
    )

    res = run(quick=ctx.quick, precomputed=getattr(ctx, "task_results", None))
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
        has2 = "locked2" in r.models_run
        l2 = r.model_results.get("locked2", {})
        e2 = l2.get("errors") or [None] * len(r.omega0)
        rows = []
        for i, w in enumerate(r.omega0):
            def cell(v, k, i=i, key=key):
                return "failed" if v is None else Num(f"{key}.{k}[{i}]", v, ".3g", "m")
            rows.append([Num(f"{key}.omega0[{i}]", w, ".4g"),
                         cell(r.error_paper[i], "error_paper"),
                         cell(r.error_corrected[i], "error_corrected"),
                         *([cell(e2[i], "error_locked2")] if has2 else []),
                         cell(r.solver_error[i], "solver_error")])
        ratio = None
        if has2:
            both = [(w, e1, x) for w, e1, x in zip(r.omega0, r.error_corrected, e2, strict=True)
                    if e1 is not None and x is not None and x > 0]
            if both:
                ratio = {"omega0": both[-1][0], "ratio": both[-1][1] / both[-1][2]}
            R[init]["locked2_ratio_at_top"] = ratio
        blocks += [
            Heading(f"Washout initial state: {init}", 2),
            Para(["Sec. V ESC parameters (", ", ".join(f"{k} = {v:g}" for k, v in r.params.items()),
                  "), quadratic map, initial condition ", str(tuple(r.ic)), ", T = ",
                  Num(f"{key}.T", r.T, "g", "s"), "; reading ",
                  ", ".join(f"{k} = {v}" for k, v in r.reading.items()), "."]),
            Table(["omega0 [rad/s]", "e paper", "e corrected",
                   *(["e second order"] if has2 else []), "solver error"], rows),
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
        if has2:
            blocks.append(Para([
                "Second-order phase-locked model (the next order of the near-identity "
                "transformation, derived from the closed loop; its error is measured through "
                "the near-identity map: the model's trajectory, mapped back to the position "
                "with its periodic terms of order ", Math(r"1/\omega_0"), " and the matched "
                "locking layer, is averaged over one period like the full loop): fitted order ",
                Num(f"{key}.order_locked2", l2.get("order"), ".3g")
                if l2.get("order") is not None else "n/a", ", ",
                Num("averaging.ci_level_percent", 100 * CI_LEVEL, "g", "%"), " interval ",
                _ci(l2.get("order_ci")), "; verdict: ", l2.get("verdict", ""), "."
                + ("" if ratio is None else " At the highest frequency the first-order "
                   "model's error is ")]
                + ([] if ratio is None else [
                    Num(f"{key}.locked2_ratio_at_top.ratio", ratio["ratio"], ".3g"),
                    " times the second-order model's (", Math(r"\omega_0"), " = ",
                    Num(f"{key}.locked2_ratio_at_top.omega0", ratio["omega0"], "g", "rad/s"),
                    ")."])))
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
    if res.get("map") is not None:
        blocks += _map_blocks(res["map"], ctx, R)
    if res.get("fields") is not None:
        blocks += _field_blocks(res["fields"], R)
    sec.blocks = blocks
    # the level of the orders' confidence intervals, which the prose and the verdicts quote
    sec.results = {**R, "ci_level": CI_LEVEL, "ci_level_percent": 100 * CI_LEVEL}
    return sec


def _map_blocks(vm, ctx, R) -> list:
    """The validity map: its figure and, per model and k2 a, the fitted order along omega0."""
    from sourceseek.report.document import (
        Code,
        Figure,
        Heading,
        Inline,
        Math,
        Num,
        Para,
        Table,
        joined,
    )
    from sourceseek.report.plots import averaging_map_figure

    R["map"] = {**vm.to_dict(), "n_cells": len(vm.k2a) * len(vm.omega0)}
    save_figure(averaging_map_figure(vm), ctx.figures_dir, "averaging_map")
    rows: list[list[Inline | list[Inline]]] = []
    for i, x in enumerate(vm.k2a):
        row: list[Inline | list[Inline]] = [Num(f"averaging.map.k2a[{i}]", x, ".3g")]
        for m in vm.models:
            o = vm.orders[m][i]
            if not vm.applies[m][i]:
                row.append("not applicable")
            elif o["order"] is None:
                row.append("n/a")
            else:
                row.append([Num(f"averaging.map.orders.{m}[{i}].order", o["order"], ".3g"),
                            f" ({o['word']})"])
        rows.append(row)
    cost: list[Inline] = [
        "Cost: ", Num("averaging.map.wall_time_s", vm.wall_time_s, ".3g", "s"),
        " for the ", Num("averaging.map.n_cells", len(vm.k2a) * len(vm.omega0), "d"),
        " cells" + (": each model derived and compiled once, the full loops of each "
                    "column of cells (one member per row) integrated as one batch of "
                    "the compiled DOP853 (" if vm.batching.get("batched") else
                    ", every integration alone on CVODES.")]
    cost_batches: list[Inline] = (
        [Num("averaging.map.batching.batches", vm.batching["batches"], "d"),
         " batches, ", Num("averaging.map.batching.members", vm.batching["members"], "d"),
         " members), the models' own integrations one at a time (",
         Num("averaging.map.batching.misses", vm.batching["misses"], "d"), ")."]
        if vm.batching.get("batched") else [])
    return [
        Heading("A map of validity", 2),
        Para(["Each averaged model's error over ", Math(r"k_2 a"), " in {",
              *joined([Num(f"averaging.map.k2a[{i}]", x, ".3g")
                       for i, x in enumerate(vm.k2a)]), "} (", Math(r"k_2"), " = ",
              Num("averaging.map.k2", vm.k2, "g"), ", the dither amplitude varied) and ",
              Math(r"\omega_0"), " in {",
              *joined([Num(f"averaging.map.omega0[{j}]", w, "g")
                       for j, w in enumerate(vm.omega0)]),
              "} rad/s, T = ", Num("averaging.map.T", vm.T, "g", "s"), ", washout ",
              vm.reading["washout_init"], ", from ", str(tuple(vm.ic)), ". A row is crossed "
              "out where the model's own test says its regime does not hold. The table gives "
              "the order fitted along ", Math(r"\omega_0"), " in each row, with the tail "
              "verdict (a verdict needs a monotone tail; otherwise it is undetermined). "
              "The same map: ", Code("sourceseek averaging --map --json"), " (",
              Code("--reading washout_init=steady"), ")."]),
        Para(cost + cost_batches),
        Table(["k2 a", *vm.models], rows),
        Figure("figures/averaging_map", [
            "Validity map: the base-10 logarithm of each model's averaging error over the "
            "grid (script analysis/averaging_map.py)."]),
    ]


def _field_blocks(fo, R) -> list:
    """Every averaged model on each of the paper's fields: error at the top, tail order."""
    from sourceseek.report.document import Code, Heading, Inline, Math, Num, Para, Table, joined

    R["fields"] = fo.to_dict()
    base = "averaging.fields"
    rows: list[list[Inline | list[Inline]]] = []
    for i, r in enumerate(fo.rows):
        k = f"{base}.rows[{i}]"
        if not r["applies"] and r["error_top"] is None:
            rows.append([Code(r["field"]), Code(r["model"]), "no", "", "", "", ""])
            continue
        top: Inline | list[Inline] = (
            "failed" if r["error_top"] is None else
            [Num(f"{k}.error_top", r["error_top"], ".3g", "m"), " at ",
             Num(f"{k}.omega0_top", r["omega0_top"], "g")])
        order: Inline = "n/a" if r["order"] is None else Num(f"{k}.order", r["order"], ".3g")
        ci: Inline | list[Inline] = (
            "n/a" if r["ci"] is None else
            ["[", Num(f"{k}.ci[0]", r["ci"][0], ".3g"), ", ",
             Num(f"{k}.ci[1]", r["ci"][1], ".3g"), "]"])
        rows.append([Code(r["field"]), Code(r["model"]), "yes" if r["applies"] else "no",
                     top, order, ci, r["word"]])
    blocks = [
        Heading("Every field", 2),
        Para(["Each averaged model on each of the paper's fields, over ", Math(r"\omega_0"),
              " in {", *joined([Num(f"{base}.omega0[{j}]", w, "g")
                                for j, w in enumerate(fo.omega0)]),
              "} rad/s, T = ", Num(f"{base}.T", fo.T, "g", "s"), " (the dither-a model on "
              "horizons proportional to ", Math(r"\omega_0"), ", from T at the lowest), "
              "washout ", fo.washout_init, "; the paper's, the locked and the unlocked "
              "models under the dither amplitude ", Math(r"a\omega_0"), ", the dither-a "
              "model under the amplitude ", Math("a"), ". Each model's own error definition "
              "(as above); the order is fitted over the tail, its interval at the ",
              Num("averaging.ci_level_percent", 100 * CI_LEVEL, "g", "%"), " level, and the "
              "verdict follows the same rule as the tables above. Integrations: the "
              "compiled DOP853, one at a time. Command (CVODES): ",
              Code("sourceseek averaging --field NAME --params SET --ic Z1 Z2 THETA "
                   "--model all --reading washout_init=steady --json"),
              ", with ", Code("--reading dither_amplitude=a"), " for the dither-a model."]),
        Table(["field", "model", "applies", "e at the highest omega0 [m] (rad/s)",
               "tail order", "interval", "verdict"], rows),
    ]
    seen = []
    for i, r in enumerate(fo.rows):
        if r["field"] in seen:
            continue
        seen.append(r["field"])
        k = f"{base}.rows[{i}]"
        why: list[list[Any]] = [[Code(x["model"]), ": ", x["reason"] or "no reason given", "; "]
               for x in fo.rows if x["field"] == r["field"] and not x["applies"]]
        fails = sorted({f for x in fo.rows if x["field"] == r["field"] for f in x["failures"]})
        parts: list[Any] = (
            [Code(r["field"]), ": parameter set ", Code(r["params"] or "default"), " (",
             r["params_rule"], "); start (",
             *joined([Num(f"{k}.ic[{j}]", v, "g") for j, v in enumerate(r["ic"])]),
             ") (", r["ic_rule"], ")."]
            + ([" Not applicable: "] + [p for w in why for p in w] if why else [])
            + ([" Full-loop failures: ", "; ".join(fails), "."] if fails else [])
            + ([" Domain: ", "; ".join(sorted({n for x in fo.rows if x["field"] == r["field"]
                                               for n in x.get("domain", [])})), "."]
               if any(x.get("domain") for x in fo.rows if x["field"] == r["field"]) else []))
        blocks.append(Para(parts))
    done = set()
    for i, r in enumerate(fo.rows):
        spi = r["small_perturbation"]
        amp = r["reading"]["dither_amplitude"]
        if not spi or spi["small"] or (r["field"], amp) in done:
            continue
        done.add((r["field"], amp))
        k = f"{base}.rows[{i}].small_perturbation"
        blocks.append(Para([
            "Warning: on ", Code(r["field"]), " under the dither amplitude ",
            Math(r"a\omega_0" if amp == "a_omega0" else "a"), " the small-perturbation "
            "assumption fails at the inputs: ", Math(r"C\Delta/A"), " runs from ",
            Num(f"{k}.eps_min", spi["eps_min"], ".3g"), " to ",
            Num(f"{k}.eps_max", spi["eps_max"], ".3g"), " over the frequencies (threshold ",
            Num(f"{k}.threshold", spi["threshold"], "g"), "; ", Math(r"\Delta"), " = ",
            spi["Delta_definition"], " = ", Num(f"{k}.Delta", spi["Delta"], ".3g"), ")."]))
    return blocks


def map_main(argv: list[str] | None = None) -> int:
    """Entry point of ``analysis/averaging_map.py``: the validity map, JSON and figure."""
    from sourceseek.studies.averaging_map import DEFAULT_K2A, DEFAULT_MAP_OMEGA0, validity_map

    args = script_arguments("The validity map of the averaged ESC models over (k2 a, omega0)."
                            " Reduced run (--quick): the report's 6 x 6 grid.", argv,
                            out="out/averaging_map")
    vm = validity_map("quadratic", IC, k2a=MAP_K2A if args.quick else DEFAULT_K2A,
                      omega0=MAP_OMEGA0 if args.quick else DEFAULT_MAP_OMEGA0, T=MAP_T,
                      reading=dict(K2A_READING))
    from sourceseek.report.plots import averaging_map_figure

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    save_figure(averaging_map_figure(vm), out, "averaging_map")
    (out / "averaging_map.json").write_text(json.dumps(vm.to_dict(), indent=2, default=float))
    print(json.dumps({m: [o["word"] for o in vm.orders[m]] for m in vm.models}))
    return 0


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
