"""Report section: this paper's laws against the peer source-seeking laws, fairly.

The study is :func:`sourceseek.studies.compare.compare_laws` (command line:
``sourceseek compare --json``). The section prints the tuning procedure and its
budget, one table row per field and law, where this paper's laws win and where
they lose (computed from the table), the sources of the peer laws, and two
figures: the evaluation trajectories and the metrics per field.

Run standalone: ``python analysis/compare.py [--quick] [--out DIR]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
from pathlib import Path

from sourceseek.report.figsave import save_figure
from sourceseek.report.sections import script_arguments, task_results_or_run

REPORT_SECTION = {"id": "peer_comparison",
                  "title": "Against the classics: a fair comparison with peer laws", "order": 75}

#: Fields of the quick variant (CI).
QUICK_FIELDS = ("quadratic", "fan")

_LABEL = {"esc": "esc [1]", "gradient": "gradient [1]", "zhang2007": "zhang2007",
          "cochran2009": "cochran2009", "newton2023": "newton2023"}
_METRIC = {"median_ts": "median T_s", "basin_fraction": "basin fraction",
           "residual_radius": "residual radius", "path_length": "path length",
           "median_final_distance": "median final distance",
           "noise_basin_fraction": "basin fraction under the lab's sensor noise"}


def report_tasks(quick: bool) -> list[str]:
    """The comparison's independent pieces, for parallel report builds.

    One per field (:func:`sourceseek.studies.compare.compare_laws` treats each field on
    its own, :func:`sourceseek.studies.compare.merge_comparisons` joins them) and the
    peers' own examples.
    """
    return [f"field.{f}" for f in _fields(quick)] + ["examples"]


def run_report_task(task_id: str, quick: bool):
    """Run one task of :func:`report_tasks`; the result is picklable."""
    from sourceseek.studies.compare import compare_laws, peer_examples

    if task_id == "examples":
        return peer_examples()
    kind, _, name = task_id.partition(".")
    if kind == "field" and name in _fields(quick):
        return compare_laws((name,), quick=quick)
    raise ValueError(f"peer_comparison: no report task {task_id!r} in a "
                     f"{'quick' if quick else 'full'} run")


def _fields(quick: bool) -> tuple[str, ...]:
    from sourceseek.studies.compare import COMPARE_FIELDS

    return QUICK_FIELDS if quick else tuple(COMPARE_FIELDS)


def run(*, quick: bool = False, out: str | Path | None = None,
        precomputed: dict | None = None):
    """Run the comparison (quick: two fields, the small budget) and the peers' own examples.

    Returns ``(CompareResult, PeerExamples)``; writes JSON and figures to `out` if given.
    `precomputed` holds the results of tasks of :func:`report_tasks` already computed (by
    id), e.g. in parallel by the report; the others are computed here.
    """
    from sourceseek.studies.compare import merge_comparisons

    task = task_results_or_run(run_report_task, quick, precomputed)

    res = merge_comparisons([task(f"field.{f}") for f in _fields(quick)])
    examples = task("examples")
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "peer_comparison.json").write_text(json.dumps(
            {**res.to_dict(), "examples": examples.to_dict()}, indent=1, default=float)
            + "\n")
        save_figure(figure_trajectories(res), out, "peer_comparison_paths")
        save_figure(figure_metrics(res), out, "peer_comparison_metrics")
    return res, examples


def figure_trajectories(res):
    """Evaluation runs of every law (columns) on every field (rows)."""
    import numpy as np
    from matplotlib.figure import Figure

    nf, nl = len(res.fields), len(res.laws)
    side = min(1.6, (5.2 - 0.6) / nl)  # square panels, the report prints it about 5.2 in wide
    # a law without admissible gains on every field says so in its column's title, one
    # without them on some fields under those panels (the starts stay in view)
    nowhere = {law for law in res.laws
               if all(res.trajectories.get(f, {}).get(law) is None for f in res.fields)}
    some = any(res.trajectories.get(f, {}).get(law) is None for f in res.fields
               for law in res.laws if law not in nowhere)
    fig = Figure(figsize=(5.2, min(4.9, nf * (side + (0.5 if some else 0.2))
                                   + (0.55 if nowhere else 0.3))))
    axes = np.atleast_2d(fig.subplots(nf, nl, squeeze=False))
    for i, f in enumerate(res.fields):
        tr = res.trajectories.get(f, {})
        st = tr.get("starts")
        for j, law in enumerate(res.laws):
            ax = axes[i, j]
            runs = tr.get(law)
            if runs is not None:
                for b in range(runs["z1"].shape[0]):
                    ax.plot(runs["z1"][b], runs["z2"][b], lw=0.6,
                            color="tab:blue" if runs["converged"][b] else "tab:red")
            if st is not None:
                ax.plot(st[:, 0], st[:, 1], "k.", ms=3)
            ax.plot([0.0], [0.0], "k*", ms=6)
            lim = 1.2 * (float(np.abs(st[:, :2]).max()) if st is not None else 1.0)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(_LABEL.get(law, law) + ("\n(no gains\nadmissible)"
                                                     if law in nowhere else ""), fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{f}\n(box {2 * lim:.2g} m)", fontsize=8)
            if runs is None and law not in nowhere:
                ax.set_xlabel("no admissible\ngains", fontsize=8)
    fig.tight_layout()
    return fig


def figure_metrics(res):
    """Basin fraction, median final distance and median T_s per field and law (grouped bars)."""
    import numpy as np
    from matplotlib.figure import Figure

    height = 4.6
    fig = Figure(figsize=(5.2, height))  # the report prints it about 5.2 in wide
    axes = fig.subplots(3, 1, sharex=True)
    nl = len(res.laws)
    x = np.arange(len(res.fields))
    wdt = 0.8 / nl
    keys = (("basin_fraction", "basin fraction"), ("median_final_distance",
                                                   "median final\ndistance [m]"),
            ("median_ts", "median T_s [s]"))
    for j, law in enumerate(res.laws):
        rs = [res.get(law, f) for f in res.fields]
        for ax, (key, _) in zip(axes, keys, strict=True):
            vals = [np.nan if getattr(r, key) is None else getattr(r, key) for r in rs]
            ax.bar(x + (j - nl / 2 + 0.5) * wdt, vals, wdt, label=_LABEL.get(law, law))
    for ax, (key, label) in zip(axes, keys, strict=True):
        ax.set_ylabel(label, fontsize=8)
        if all(getattr(r, key) is None for r in res.results):
            ax.text(0.5, 0.5, "no value (nothing converged, or no admissible gains)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8)
        ax.tick_params(labelsize=8)
    axes[-1].set_xticks(x, list(res.fields))
    handles, labels = axes[0].get_legend_handles_labels()
    ncol = min(3, nl)
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    rows = -(-nl // ncol)
    fig.tight_layout(rect=(0, min(0.5, (0.17 * rows + 0.05) / height), 1, 1))
    return fig


def report_section(ctx):
    """The report section: procedure, table, wins and losses, sources, figures."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import Bullets, Code, Figure, Heading, Math, Num, Para, Table

    res, examples = run(quick=ctx.quick, precomputed=getattr(ctx, "task_results", None))
    sid = REPORT_SECTION["id"]
    sec = Section(sid, REPORT_SECTION["title"], REPORT_SECTION["order"])
    R = {**res.to_dict(), "examples": examples.to_dict()}
    P = R["procedure"]
    EN, EZ = R["examples"]["newton"], R["examples"]["zhang_averaged"]
    save_figure(figure_trajectories(res), ctx.figures_dir, "peer_comparison_paths")
    save_figure(figure_metrics(res), ctx.figures_dir, "peer_comparison_metrics")
    blocks: list = [Para([
        "Five laws on the same fields, starts and limits: this paper's ESC law and its "
        "gradient law (which is given the true gradient, an oracle), and the peer laws "
        "zhang2007 (Zhang, Arnold, Ghods, Siranosian and Krstic), cochran2009 (Cochran and "
        "Krstic) and newton2023 (the Newton seeker of Todorovski and Krstic). Command: ",
        Code("sourceseek compare --json"),
        ("; quick variant: the fields quadratic and fan, a reduced budget." if ctx.quick
         else "; full run, all four fields.")])]
    blocks += [Heading("The tuning procedure", 2), Para([
        "Each law gets ", Num(f"{sid}.procedure.budget", P["budget"], "d"),
        " candidate gain sets per field, drawn uniformly in the logarithm from its stated "
        "box; a candidate "
        "is admissible when the wheel speeds of the unicycle realization stay within ",
        Num(f"{sid}.procedure.wheel_speed_limit", P["wheel_speed_limit"], ".3g", "rad/s"),
        " (the Nexus limit) on every tuning run and the integrator stopped none of them "
        "(no blow-up), and every dither frequency is at most ",
        Num(f"{sid}.procedure.dither_limit", P["dither_limit"], "g", "rad/s"),
        ". The chosen candidate has the smallest median settling time over ",
        Num(f"{sid}.procedure.n_tune", P["n_tune"], "d"),
        " tuning starts (a start that does not converge counts as infinite). The metrics are "
        "then measured on ", Num(f"{sid}.procedure.n_eval", P["n_eval"], "d"),
        " evaluation starts per field, over a horizon of ",
        Num(f"{sid}.procedure.horizon_s", P["horizon_s"], "g", "s"),
        ". A start converges when the settling time (definition ", Code("settle"),
        ") exists: the distance stays within a fraction ",
        Num(f"{sid}.procedure.ts_fraction", P["ts_fraction"], "g"),
        " of the initial distance from that time to the horizon; the basin fraction is the "
        "fraction of the evaluation starts that converge. The residual radius is the largest ",
        Math(r"\|z - \bar z\|"), " over the last fifth of the horizon, with ", Math(r"\bar z"),
        " the mean position there; residual radius and path length are medians over the "
        "converged starts and compete in the verdicts only where at least half of the starts "
        "converge. Sensor noise: the lab's sensor chain, on the fan field only (the chain "
        "models airflow and exists nowhere else)."])]
    rows = []
    for i, r in enumerate(res.results):
        k = f"{sid}.table[{i}]"

        def num(key, v, fmt=".3g", unit="", k=k):
            return "\u2014" if v is None else Num(f"{k}.{key}", v, fmt, unit)

        nb = None if r.noise is None else r.noise["basin_fraction"]
        rej = r.rejected or {}
        rows.append([r.field, _LABEL.get(r.law, r.law), num("admissible", r.admissible, "d"),
                     [Num(f"{k}.rejected.stopped_by_integrator",
                          rej.get("stopped_by_integrator"), "d"), " / ",
                      Num(f"{k}.rejected.over_wheel_limit", rej.get("over_wheel_limit"), "d")],
                     num("median_ts", r.median_ts, ".3g", "s"),
                     "\u2014" if r.ts_iqr is None or r.ts_iqr[0] is None else
                     [Num(f"{k}.ts_iqr[0]", r.ts_iqr[0], ".3g"), " to ",
                      Num(f"{k}.ts_iqr[1]", r.ts_iqr[1], ".3g")],
                     num("basin_fraction", r.basin_fraction, ".2f"),
                     num("residual_radius", r.residual_radius, ".2g", "m"),
                     num("path_length", r.path_length, ".3g", "m"),
                     num("median_final_distance", r.median_final_distance, ".2g", "m"),
                     num("peak_wheel_speed", r.peak_wheel_speed, ".3g"),
                     "\u2014" if r.wheel_limit_respected is None else
                     Num(f"{k}.wheel_limit_respected", r.wheel_limit_respected),
                     "\u2014" if nb is None else Num(f"{k}.noise.basin_fraction", nb, ".2f")])
    blocks += [Heading("The table", 2), Table(
        ["field", "law", "admissible", "rejected: blow-up / wheels", "median T_s",
         "T_s quartiles", "basin", "residual",
         "path", "final distance", "peak wheel speed [rad/s]", "within limit",
         "basin, noisy"], rows,
        caption="One row per field and law: the tuned law on the evaluation starts. T_s "
                "over all of them, a start that does not converge counting as infinite (a "
                "dash: infinite); residual radius and path length over the converged starts; "
                "final distance over the runs the integrator did not stop. A dash where no "
                "candidate was admissible.")]
    blocks += [Heading("Where this paper's laws win and where they lose", 2),
               Para(["Computed from the table, metric by metric: each of this paper's laws "
                     "against the best of the peer laws on that metric (a law without a value "
                     "does not compete on it)."])]
    for law in ("esc", "gradient"):
        groups: dict[str, list] = {"win": [], "tie": [], "loss": []}
        for i, v in enumerate(R["verdicts"]):
            w = v["against_peers"].get(law)
            if w is None:
                continue
            k = f"{sid}.verdicts[{i}].against_peers.{law}"
            item = [v["field"], ", ", _METRIC.get(v["metric"], v["metric"]), ": ",
                    Num(f"{k}.value", w["value"], ".3g"), " against ",
                    ", ".join(_LABEL.get(b, b) for b in w["best_peer"]), " ",
                    Num(f"{k}.best_peer_value", w["best_peer_value"], ".3g"), "."]
            groups[w["outcome"]].append(item)
        for outcome, verb in (("win", "wins"), ("tie", "ties"), ("loss", "loses")):
            blocks += [Para([f"The {_LABEL[law]} law {verb}:"]),
                       Bullets(groups[outcome] or [["nowhere."]])]
    if "fan_ridge_distance_m" in P:
        blocks.append(Para([
            "On the fan field: ", P["fan_note"], ". The ridge lies ",
            Num(f"{sid}.procedure.fan_ridge_distance_m", P["fan_ridge_distance_m"], ".3g", "m"),
            " from the fan, while a run counts as converged only within a fifth of its initial "
            "distance of the fan (the settling ball of the lab), which a law that climbs ",
            Math("J"), " does not reach from these starts. The median final distance shows "
            "where the runs end."]))
    kn, kz = f"{sid}.examples.newton", f"{sid}.examples.zhang_averaged"
    blocks += [Heading("The peer laws on their own papers' examples", 2), Bullets([
        ["newton2023 on the example of its paper (Sec. VI: ", Math(r"\omega = 15"), ", ",
         Math(r"\omega_0 = 1"), ", ", Math(r"\alpha = 2"), ", ", Math(r"H = 1/100"),
         ", from a distance ", Num(f"{kn}.initial_distance", EN["initial_distance"], ".3g", "m"),
         ", horizon ", Num(f"{kn}.parameters.T", EN["parameters"]["T"], "g", "s"),
         "): the Riccati state ends at ", Num(f"{kn}.d_final", EN["d_final"], ".4g"),
         " against the inverse Hessian ", Num(f"{kn}.H_inverse", EN["H_inverse"], "g"),
         " the paper reports it estimates; mean distance over the last five seconds ",
         Num(f"{kn}.tail_distance_newton", EN["tail_distance_newton"], ".3g", "m"),
         " against ", Num(f"{kn}.tail_distance_gradient", EN["tail_distance_gradient"], ".3g",
                         "m"),
         " for the gradient seeker (the zhang2007 law) with the same parameters, which the "
         "paper reports converges considerably slower."],
        ["zhang2007 against its averaged system (Prop. 1 of the Newton paper, ",
         Math(r"\dot{\bar z} = (J_0 + \Lambda)\bar z"), "): the one-period average of the "
         "distance decays by a factor ", Num(f"{kz}.decay_simulated", EZ["decay_simulated"],
                                             ".4g"),
         " between ", Num(f"{kz}.t1", EZ["t1"], "g", "s"), " and ",
         Num(f"{kz}.t2", EZ["t2"], "g", "s"), ", the averaged system by ",
         Num(f"{kz}.decay_averaged", EZ["decay_averaged"], ".4g"), "."],
        ["cochran2009: ", R["examples"]["cochran"], "."]])]
    src = [[_LABEL.get(n, n), ": ", Code(s["citation"]), "; equation: ", Code(s["equation"]),
            "."] for n, s in R["sources"].items()]
    blocks += [Heading("Where the peer laws come from", 2), Bullets(src),
               Para(["The zhang2007 law and the Newton seeker are checked against the Newton "
                     "paper's own example and averaged system (", Code("tests/test_peer_laws.py"),
                     "); the cochran2009 law is written as the issue states it, unverified "
                     "against its paper, whose text could not be read."])]
    blocks += [Figure("figures/peer_comparison_paths", [
        "Evaluation runs of each tuned law (columns) on each field (rows): blue converged, red "
        "not; dots the starts, star the source; a law with no admissible gains on a field "
        "has no paths there (said above its column, or under the panel) (script "
        "analysis/compare.py)."], "0.95"),
        Figure("figures/peer_comparison_metrics", [
            "Basin fraction, median final distance to the source and median settling time "
            "per field and law (no bar: no value)."])]
    sec.blocks = blocks
    sec.results = R
    return sec


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    a = script_arguments(__doc__, argv, out="peer_comparison_out")
    res, _ = run(quick=a.quick, out=a.out)
    for r in res.results:
        print(f"{r.field:<17} {r.law:<12} T_s {r.median_ts} basin {r.basin_fraction}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
