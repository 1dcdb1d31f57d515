"""The reproduced figures of Sec. V: their runs, numbers, drawings and captions.

Each figure of :data:`sourceseek.studies.sec5.FIGURES` is made of four steps,
named in its row of :data:`sourceseek.report.figures.SCRIPTS`: ``collect(name,
quick)`` makes the runs (a dict that carries ``name``), a results function
turns them into the JSON-ready numbers, a ``draw_*`` function returns the
:class:`matplotlib.figure.Figure` (made without pyplot: no backend is chosen)
and a caption function quotes the numbers. The drawings use the JSON-ready
traces of :mod:`sourceseek.studies.sec5`
(:meth:`~sourceseek.studies.sec5.RunRecord.to_dict` with ``trace=True``), so a
figure can be redrawn from stored results without integrating again.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from sourceseek.core.readings import Reading
from sourceseek.report.document import Num, joined
from sourceseek.report.figsave import PRINT_WIDTH_IN
from sourceseek.report.plots import plain_log_ticks
from sourceseek.studies import sec5 as R
from sourceseek.symbolic.fields import get_field

__all__ = [
    "box_axes",
    "box_w",
    "box_w_caption",
    "box_w_results",
    "boxplot_k",
    "boxplot_k_caption",
    "boxplot_k_results",
    "draw_box_w",
    "draw_boxplot_k",
    "draw_esc_trajectories",
    "draw_omega0_paths",
    "draw_omega0_time",
    "esc_trajectories",
    "esc_trajectory_caption",
    "esc_trajectory_results",
    "omega0_caption",
    "omega0_results",
    "omega0_sweep",
    "draw_gradient_trajectories",
    "gradient_trajectories",
    "gradient_trajectory_caption",
    "gradient_trajectory_results",
    "grid",
    "path_axes",
    "time_axes",
]

_COLORS = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]


def grid(rows: int, cols: int, *, width: float = 3.2, height: float = 3.0,
         sharey: bool | Literal["none", "all", "row", "col"] = False):
    """A figure with a rows x cols grid of axes (always a 2-D array), each width x height [in].

    `sharey` as :meth:`matplotlib.figure.Figure.subplots` (``"row"``: the panels of a row
    share their y axis, and only the first of a row prints its tick labels).
    """
    fig = Figure(figsize=(width * cols, height * rows))
    return fig, fig.subplots(rows, cols, squeeze=False, sharey=sharey)


def _header(name: str) -> dict[str, str]:
    """The keys every figure's results start with: its name, the paper's label, the script."""
    spec = R.get_figure(name)
    return {"figure": spec.name, "paper_figure": spec.paper_figure,
            "script": f"analysis/{spec.script}.py"}


def path_axes(ax, runs: Sequence[Mapping], *, title: str = "", source=(0.0, 0.0),
              ylabel: bool | str = True, xlabel: bool = True) -> None:
    """Draw robot paths z2 against z1, one per run.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    runs : sequence of mapping
        Run dictionaries (``ic``, ``status``, ``failure_time`` and ``trace``
        with ``z1``, ``z2``); a failed run is marked at its start with the
        cause and time (the note runs from the start towards the source, below it or,
        every other failed run, above it; the data limits keep room for it).
    title : str
        Axes title.
    source : sequence of float
        Source location [m], drawn as a star.
    ylabel : bool or str
        Label the y axis (a panel that shares the first panel's y axis need not); a
        string is put above the label's ``z2 [m]`` (a row's name).
    xlabel : bool
        Label the x axis (a panel with one below it need not).
    """
    notes = []  # (z1, z2, below) of each failure's note
    for i, r in enumerate(runs):
        c = _COLORS[i % len(_COLORS)]
        z10, z20 = r["ic"][0], r["ic"][1]
        ax.plot(z10, z20, "o", color=c, ms=4)
        tr = r.get("trace")
        if r["status"] == "ok" and tr:
            ax.plot(tr["z1"], tr["z2"], lw=0.7, color=c)
            ax.plot(tr["z1"][-1], tr["z2"][-1], "s", color=c, ms=3)
        else:
            ft = r.get("failure_time")
            when = f"\nt = {ft:.3g} s" if ft is not None else ""  # two short lines: narrow
            right = z10 > source[0]  # the note runs towards the source, not off the panel
            below = i % 2 == 0  # every other note above its start: two notes stay apart
            ax.annotate(f"{r['status']}{when}", (z10, z20), fontsize=6, color=c,
                        xytext=(-3 if right else 3, -5 if below else 5),
                        textcoords="offset points", ha="right" if right else "left",
                        va="top" if below else "bottom")
            notes.append((z10, z20, below))
    if notes:  # room in the data limits for the notes (two lines), inside the panel
        span = max(max(abs(r["ic"][0] - source[0]), abs(r["ic"][1] - source[1])) for r in runs)
        ax.update_datalim([(z1, z2 + (-0.45 if below else 0.45) * span)
                           for z1, z2, below in notes])
    ax.plot(*source, "*", color="k", ms=8)
    if xlabel:
        ax.set_xlabel("z1 [m]", fontsize=7)
    if ylabel:
        ax.set_ylabel(f"{ylabel}\nz2 [m]" if isinstance(ylabel, str) else "z2 [m]", fontsize=7)
    ax.tick_params(labelsize=6)
    # a few round ticks: a panel widened to its aspect would otherwise get labels edge to edge
    ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
    ax.set_aspect("equal", adjustable="datalim")
    if title:
        ax.set_title(title, fontsize=7)


def time_axes(ax, runs: Sequence[Mapping], labels: Sequence[str], which: str, *,
              title: str = "", legend: bool = True) -> None:
    """Draw ``z1(t)`` or ``z2(t)`` of each run: the per-bin range shaded, a thin sample line.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    runs : sequence of mapping
        Run dictionaries with a ``trace``.
    labels : sequence of str
        Legend label per run.
    which : {"z1", "z2"}
        The state drawn.
    title : str
        Axes title.
    legend : bool
        Draw the axes' legend (a figure may draw one for all its axes instead).
    """
    for i, (r, lab) in enumerate(zip(runs, labels, strict=True)):
        c = _COLORS[i % len(_COLORS)]
        tr = r.get("trace")
        if r["status"] != "ok" or not tr:
            ax.plot([], [], color=c, label=f"{lab}: {r['status']}")
            continue
        t = np.asarray(tr["t"])
        ax.fill_between(t, tr[f"{which}_min"], tr[f"{which}_max"], color=c, alpha=0.3, lw=0)
        ax.plot(t, tr[which], color=c, lw=0.5, label=lab)
    ax.axhline(0.0, color="k", lw=0.4)
    ax.set_xlabel("t [s]", fontsize=8)
    ax.set_ylabel(f"{which} [m]", fontsize=8)
    ax.tick_params(labelsize=8)
    if legend:
        ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=8)


def box_axes(ax, groups: Sequence[Sequence[float | None]], labels: Sequence[str], *,
             horizon: float, xlabel: str, title: str = "") -> None:
    """Boxplots of T_s per group; runs that never arrived are counted above each box (red).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    groups : sequence of sequence of float or None
        T_s values [s] per group (None or inf: did not reach the ball, or failed).
    labels : sequence of str
        Group labels (x axis).
    horizon : float
        Horizon of the runs [s] (drawn as a dashed line).
    xlabel : str
        Label of the x axis.
    title : str
        Axes title.
    """
    data, missing = [], []
    for g in groups:
        vals = [float(v) for v in g if v is not None and math.isfinite(v)]
        data.append(vals if vals else [math.nan])
        missing.append(len(g) - len(vals))
    ax.boxplot(data, tick_labels=list(labels), showfliers=True, flierprops={"markersize": 2})
    finite = [v for g in data for v in g if math.isfinite(v) and v > 0]
    if finite and max(horizon, max(finite)) / min(finite) > 50:
        ax.set_yscale("log")
        plain_log_ticks(ax.yaxis)  # 0.1, 10, 100: no superscripts set large at print size
    ax.axhline(horizon, ls="--", color="grey", lw=0.6)
    if any(missing):  # a band above the boxes and the horizon for the counts: one short
        lo, hi = ax.get_ylim()  # number each, which a narrow panel's columns hold
        top = hi * (hi / lo) ** 0.18 if ax.get_yscale() == "log" else hi + 0.15 * (hi - lo)
        ax.set_ylim(lo, top)
        for i, m in enumerate(missing, start=1):
            if m:
                ax.text(i, top, f"{m}", ha="center", va="top", fontsize=6, color="C3")
    ax.set_xlabel(xlabel, fontsize=7)
    ax.set_ylabel("T_s [s]", fontsize=7)
    ax.tick_params(labelsize=6)
    if title:
        ax.set_title(title, fontsize=7)


# ---------------------------------------------------------------------------
# gradient-law trajectory figures (Sec. V.A)
# ---------------------------------------------------------------------------

def gradient_trajectories(name: str, quick: bool = False) -> dict:
    """The runs of the figure: per panel, the gains, the horizon and the four runs.

    Parameters
    ----------
    name : str
        The figure (``grad_quadratic`` or ``grad_cubic``).
    quick : bool
        Ignored: a reduced run makes the same runs (they take milliseconds).

    Returns
    -------
    dict
        ``panels``: list of ``{set, k1, k2, T, runs}`` (runs with traces),
        ``reading`` and ``name``.
    """
    spec = R.get_figure(name)
    rd = Reading(**spec.readings[0]).resolved("gradient")
    panels = []
    for set_name in spec.parameter_sets:
        ps = R.parameter_set(set_name)
        recs = R.run_many("gradient", ps.field, ps, R.paper_ics(ps), reading=rd, T=ps.T,
                          keep=R.TRACE_POINTS)
        panels.append({"set": set_name, "field": ps.field, "k1": ps["k1"], "k2": ps["k2"],
                       "T": ps.T, "records": recs})
    return {"name": name, "panels": panels, "reading": rd}


def draw_gradient_trajectories(data: dict) -> Figure:
    """One panel per gain pair: the paths from the four initial conditions."""
    panels = data["panels"]
    # the panels start from the same four points: one y axis, labelled once, leaves the
    # row's width to the paths; a panel about as tall as wide at the report's print width
    fig, axes = grid(1, len(panels), width=2.0, height=2.4, sharey="row")
    for k, (ax, p, tag) in enumerate(zip(axes[0], panels, "abc", strict=False)):
        path_axes(ax, R.run_dicts(p["records"]), ylabel=k == 0,
                  title=f"({tag}) k1 = {p['k1']:g}, k2 = {p['k2']:g}\nt = {p['T']:g} s")
    fig.tight_layout()
    return fig


def gradient_trajectory_results(data: dict) -> dict:
    """The JSON-ready numbers of the figure."""
    return {
        **_header(data["name"]), "reading": R.reading_label(data["reading"], "gradient"),
        "field_description": get_field(data["panels"][0]["field"]).description,
        "panels": [{"set": p["set"], "field": p["field"], "k1": p["k1"], "k2": p["k2"],
                    "T": p["T"], "runs": [R.run_numbers(r) for r in p["records"]],
                    "max_Ts_first_entry": _fin(max(r.ts("first_entry") for r in p["records"]))}
                   for p in data["panels"]],
    }


def _caption_head(res: dict) -> list:
    """The start of a caption: the paper's figure number and caption, then the script."""
    from sourceseek.report.document import CaptionBreak, Code
    from sourceseek.report.prose import paper_latex_parts

    spec = R.get_figure(res["figure"])
    return [f"Fig. {spec.paper_number} of the paper: ", *paper_latex_parts(spec.paper_caption),
            CaptionBreak(), "Regenerated here by ", Code(res["script"]), ": "]


def gradient_trajectory_caption(res: dict, key: str) -> list:
    """The caption, every number a :class:`~sourceseek.report.document.Num` of `res` (at `key`)."""
    parts: list = [*_caption_head(res), f"the "
                   f"projected gradient-ascent law on {res['field_description']} from the four "
                   "initial conditions of Sec. V.A (circles; squares: end points; star: source), "
                   f"reading {res['reading']}. Panels: "]
    for i, p in enumerate(res["panels"]):
        k = f"{key}.panels.{i}"
        parts += [f"({'abc'[i]}) k1 = ", Num(f"{k}.k1", p["k1"], "g"), ", k2 = ",
                  Num(f"{k}.k2", p["k2"], "g"), ", horizon t = ", Num(f"{k}.T", p["T"], "g", "s"),
                  " (largest T_s: ", Num(f"{k}.max_Ts_first_entry", p["max_Ts_first_entry"],
                                         ".3g", "s"), ")", "; " if i < 2 else "."]
    return parts


def _readings(spec: R.FigureSpec, quick: bool):
    """The readings a figure draws: all of its spec's, or the first two in a quick run."""
    return spec.readings[:R.QUICK_FIGURE_READINGS] if quick else spec.readings


def _fin(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _stats(ts: Sequence[float]) -> dict[str, object]:
    v = np.asarray([t for t in ts if math.isfinite(t)], dtype=float)
    q = np.percentile(v, [25, 50, 75]) if v.size else [math.nan] * 3
    return {"n": len(ts), "n_not_reached": int(len(ts) - v.size), "q1": _fin(q[0]),
            "median": _fin(q[1]), "q3": _fin(q[2]), "Ts": [_fin(t) for t in ts]}


def _distinct_labels(readings: Sequence[Mapping[str, str]]) -> list[str]:
    """Legend labels of runs that differ in their readings: only the keys that differ."""
    keys = [k for k in readings[0] if len({r.get(k) for r in readings}) > 1] if readings else []
    if not keys:
        return [_reading_short(r) for r in readings]
    return [_reading_short({k: r[k] for k in keys}) for r in readings]


def _reading_short(d: Mapping[str, str]) -> str:
    keys = {"grad_perp": "perp", "dither_amplitude": "dither", "washout_init": "washout"}
    return ", ".join(f"{keys.get(k, k)}={v}" for k, v in d.items())


# ---------------------------------------------------------------------------
# Fig. 'boxplot of k' (Sec. V.A)
# ---------------------------------------------------------------------------

def boxplot_k(name: str, quick: bool) -> dict:
    """T_s of the gradient law over the random initial positions, per gain value and reading.

    A reduced run (`quick`) draws fewer initial positions and the first readings.

    Returns
    -------
    dict
        ``panels``: for k1 (k2 = 10) and k2 (k1 = 0.5): ``{set, parameter,
        fixed, values, by_reading: {label: [T_s per value]}}``, plus ``n``,
        ``distribution`` and ``horizon``.
    """
    sz = R.study_sizes(quick)
    dist = R.get_distribution("gradient_quadratic")
    ics = dist.draw(sz.n_random)
    spec = R.get_figure(name)
    panels = []
    for set_name, par, values in (("grad_boxplot_k1", "k1", R.BOXPLOT_K1_VALUES),
                                  ("grad_boxplot_k2", "k2", R.BOXPLOT_K2_VALUES)):
        base = R.parameter_set(set_name)
        other = "k2" if par == "k1" else "k1"
        by = {}
        for rdd in _readings(spec, quick):
            rd = Reading(**rdd).resolved("gradient")
            by[R.reading_label(rd, "gradient")] = [
                R.ts_array(R.run_many("gradient", base.field, base.with_values(**{par: v}), ics,
                                      reading=rd, T=base.T)).tolist() for v in values]
        panels.append({"set": set_name, "parameter": par, "fixed": other,
                       "fixed_value": base[other], "values": list(values), "by_reading": by})
    return {"name": name, "panels": panels, "n": sz.n_random, "distribution": dist.to_dict(),
            "horizon": R.parameter_set("grad_boxplot_k1").T, "quick": quick}


def draw_boxplot_k(data: dict) -> Figure:
    """Two columns (k1 varied, k2 varied), one row per reading."""
    readings = list(data["panels"][0]["by_reading"])
    fig, axes = grid(len(readings), 2, width=3.6, height=2.8)
    for j, p in enumerate(data["panels"]):
        for i, lab in enumerate(readings):
            box_axes(axes[i][j], p["by_reading"][lab], [f"{v:g}" for v in p["values"]],
                     horizon=data["horizon"], xlabel=p["parameter"],
                     title=f"({'ab'[j]}) {p['fixed']} = {p['fixed_value']:g}; {lab}")
    fig.tight_layout()
    return fig


def boxplot_k_results(data: dict) -> dict:
    """JSON-ready numbers of Fig. 'boxplot of k'."""
    return {**_header(data["name"]), "n": data["n"], "horizon": data["horizon"],
            "distribution": data["distribution"]["description"], "quick": data["quick"],
            "panels": [{"parameter": p["parameter"], "fixed": p["fixed"],
                        "fixed_value": p["fixed_value"], "values": p["values"],
                        "by_reading": {lab: [_stats(ts) for ts in groups]
                                       for lab, groups in p["by_reading"].items()}}
                       for p in data["panels"]]}


# ---------------------------------------------------------------------------
# ESC trajectories and omega0 sweeps (Sec. V.B)
# ---------------------------------------------------------------------------

def esc_trajectories(name: str, quick: bool) -> dict:
    """The four runs of Fig. 'Trajectories of robot in quadratic map', per reading.

    A reduced run (`quick`) makes the same runs under the first readings only.

    Returns
    -------
    dict
        ``panels``: ``{set, field, ic, T}`` per panel (a) to (d); ``readings``:
        the labels; ``records[(reading, panel)]``; ``name``.
    """
    spec = R.get_figure(name)
    panels: list[dict[str, Any]] = []
    for set_name in spec.parameter_sets:
        ps = R.parameter_set(set_name)
        for ic in R.paper_ics(ps):
            panels.append({"set": set_name, "field": ps.field, "ic": list(ic), "T": ps.T,
                           "params": dict(ps.values)})
    records = {}
    labels = []
    for rdd in _readings(spec, quick):
        rd = Reading(**rdd).resolved("esc")
        lab = R.reading_label(rd)
        labels.append(lab)
        for k, p in enumerate(panels):
            ps = R.parameter_set(p["set"])
            records[lab, k] = R.simulate_run("esc", ps.field, ps, p["ic"], reading=rd, T=ps.T,
                                             keep=R.TRACE_POINTS)
    return {"name": name, "panels": panels, "readings": labels, "records": records}


def draw_esc_trajectories(data: dict) -> Figure:
    """One panel per start (a) to (d), two panels a row; one colour per reading, in each.

    The readings share a panel (and the legend names them) rather than a row each: twelve
    panels at the report's print width would leave no room for their labels.
    """
    from matplotlib.lines import Line2D

    n = len(data["panels"])
    cols = min(2, n)
    rows = int(math.ceil(n / cols))
    fig, axes = grid(rows, cols, width=2.6, height=2.6)
    flat = list(np.ravel(axes))
    for k, p in enumerate(data["panels"]):
        recs = [data["records"][lab, k] for lab in data["readings"]]
        path_axes(flat[k], R.run_dicts(recs),
                  title=f"({'abcd'[k]}) {p['field']}\nfrom ({p['ic'][0]:g}, {p['ic'][1]:g}, "
                        f"{p['ic'][2]:g} deg)")
    for ax in flat[n:]:
        ax.set_visible(False)
    labels = [_reading_short(data["records"][lab, 0].reading) for lab in data["readings"]]
    handles = [Line2D([], [], color=_COLORS[i % len(_COLORS)], lw=1.2)
               for i in range(len(labels))]
    fig.legend(handles, labels, loc="lower center", ncol=1, fontsize=7, frameon=False)
    height = 2.6 * rows
    fig.tight_layout(rect=(0, min(0.45, (0.16 * len(labels) + 0.05) / height), 1, 1))
    return fig


def esc_trajectory_results(data: dict) -> dict:
    """JSON-ready numbers of Fig. 'Trajectories of robot in quadratic map'."""
    return {**_header(data["name"]),
            "panels": [{k: v for k, v in p.items()} for p in data["panels"]],
            "by_reading": {lab: [R.run_numbers(data["records"][lab, k])
                                 for k in range(len(data["panels"]))]
                           for lab in data["readings"]}}


def omega0_sweep(name: str, quick: bool) -> dict:
    """The runs of an omega0 sweep figure, per reading of the figure.

    Parameters
    ----------
    name : str
        ``esc_omega0_quadratic(_time)`` or ``esc_omega0_parabolic(_time)``.
    quick : bool
        Reduced run: the first omega0 values only (:func:`sourceseek.studies.sec5.study_sizes`).

    Returns
    -------
    dict
        ``sets`` (omega0 and horizon per value), ``ics``, ``readings``,
        ``records[(reading, i_omega0, j_ic)]``.
    """
    spec = R.get_figure(name)
    assert spec.sweep is not None  # the four omega0 figures each name their sweep
    sets = R.sweep_parameter_sets(spec.sweep, quick=quick)
    ics = R.sweep_ics(spec.sweep)
    records, labels = {}, []
    for rdd in _readings(spec, quick):
        rd = Reading(**rdd).resolved("esc")
        lab = R.reading_label(rd)
        labels.append(lab)
        for i, ps in enumerate(sets):
            for j, ic in enumerate(ics):
                records[lab, i, j] = R.simulate_run("esc", ps.field, ps, ic, reading=rd, T=ps.T,
                                                    keep=R.TRACE_POINTS)
    return {"name": name, "sets": [{"omega0": ps["omega0"], "T": ps.T, "field": ps.field}
                                   for ps in sets],
            "ics": [list(ic) for ic in ics], "readings": labels, "records": records,
            "quick": quick, "sweep": spec.sweep}


def _row_names(readings: Sequence[Mapping[str, str]]) -> tuple[list[str], str]:
    """What tells each reading apart (a row's name), and what they share ("" if nothing)."""
    names = _distinct_labels(readings)
    shared = {k: v for k, v in readings[0].items()
              if all(r.get(k) == v for r in readings)} if len(readings) > 1 else {}
    return names, _reading_short(shared)


def draw_omega0_paths(data: dict) -> Figure:
    """One row per reading, one column per omega0: the paths from every initial condition.

    Drawn for the report's print width, where a sweep of the full run has twelve panels:
    each column's omega0 and horizon head its top panel, each row's reading (what tells it
    from the others) labels its first panel, what the readings share is the figure's title,
    and only the bottom row labels its x axes.
    """
    rows, cols = len(data["readings"]), len(data["sets"])
    # a row prints at least 1.65 in tall, room for its name beside its first panel
    fig, axes = grid(rows, cols, width=2.8,
                     height=max(2.8, 1.65 * 2.8 * cols / PRINT_WIDTH_IN))
    first = [data["records"][lab, 0, 0].reading for lab in data["readings"]]
    names, shared = _row_names(first) if rows > 1 else ([_reading_short(first[0])], "")
    for r, lab in enumerate(data["readings"]):
        for i, s in enumerate(data["sets"]):
            recs = [data["records"][lab, i, j] for j in range(len(data["ics"]))]
            path_axes(axes[r][i], R.run_dicts(recs), xlabel=r == rows - 1,
                      ylabel=names[r] if i == 0 else False,  # a row's first panel says it
                      title=(f"\u03c9\u2080 = {s['omega0']:g}\nt = {s['T']:g} s"
                             if r == 0 else ""))
    # the unit of the columns' omega0 once, in the figure's title: a title of the narrow
    # panels fits on two short lines
    fig.suptitle("\u03c9\u2080 in rad/s" + (f"; every row: {shared}" if shared else ""),
                 fontsize=8)
    fig.tight_layout()
    return fig


def draw_omega0_time(data: dict) -> Figure:
    """Rows z1(t) and z2(t), one column per omega0; one line per reading (first IC).

    Drawn for the report's print width: each column's omega0 heads its top panel, each
    row's state labels its first panel, and only the bottom row labels its time axes.
    """
    cols = len(data["sets"])
    fig, axes = grid(2, cols, width=2.6, height=2.2)
    labels: list[str] = []
    for i, s in enumerate(data["sets"]):
        recs = [data["records"][lab, i, 0] for lab in data["readings"]]
        labels = _distinct_labels([r.reading for r in recs])
        for r, which in enumerate(("z1", "z2")):
            ax = axes[r][i]
            time_axes(ax, R.run_dicts(recs), labels, which, legend=False,
                      title=f"\u03c9\u2080 = {s['omega0']:g} rad/s" if r == 0 else "")
            if i > 0:
                ax.set_ylabel("")
            if r == 0:
                ax.set_xlabel("")
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(2, len(names)), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.06 + 0.04 * ((len(names) + 1) // 2), 1, 1))
    return fig


def omega0_results(data: dict) -> dict:
    """JSON-ready numbers of an omega0 sweep figure."""
    return {**_header(data["name"]), "sweep": data["sweep"],
            "quick": data["quick"], "sets": data["sets"], "ics": data["ics"],
            "by_reading": {lab: [[R.run_numbers(data["records"][lab, i, j])
                                  for j in range(len(data["ics"]))]
                                 for i in range(len(data["sets"]))]
                           for lab in data["readings"]}}


def box_w(name: str, quick: bool) -> dict:
    """T_s of the ESC loop with a = 2 over random initial positions, per omega0 and reading.

    A reduced run (`quick`): fewer initial positions and omega0, a shorter horizon.

    Returns
    -------
    dict
        ``by_reading`` and ``failed``: per reading label, the T_s and the
        number of failed runs per omega0; the sizes and gains; ``name``.
    """
    sz = R.study_sizes(quick)
    dist = R.get_distribution("esc_quadratic")
    ics = dist.draw(sz.n_box_w)
    base = R.parameter_set("esc_box_w")
    spec = R.get_figure(name)
    by, fails = {}, {}
    for rdd in _readings(spec, quick):
        rd = Reading(**rdd).resolved("esc")
        lab = R.reading_label(rd)
        groups, nf = [], []
        for w in sz.box_w_omega0:
            recs = R.run_many("esc", base.field, base.with_values(omega0=w), ics, reading=rd,
                              T=sz.box_w_T)
            groups.append(R.ts_array(recs).tolist())
            nf.append(sum(not r.ok for r in recs))
        by[lab], fails[lab] = groups, nf
    return {"name": name, "omega0": list(sz.box_w_omega0), "by_reading": by, "failed": fails,
            "n": sz.n_box_w, "horizon": sz.box_w_T, "distribution": dist.to_dict(),
            "a": base["a"], "k1": base["k1"], "k2": base["k2"], "quick": quick}


def draw_box_w(data: dict) -> Figure:
    """One panel per reading: T_s (first entry) per omega0."""
    labs = list(data["by_reading"])
    cols = 2 if len(labs) > 1 else 1
    rows = (len(labs) + 1) // 2
    fig, axes = grid(rows, cols, width=3.6, height=2.8)
    readings = [dict(kv.split("=") for kv in lab.split(", ")) for lab in labs]
    # a panel's title: what tells its reading from the others; what they share, the
    # figure's title (one line a panel)
    names, shared = _row_names(readings) if len(labs) > 1 else ([_reading_short(readings[0])], "")
    for k, lab in enumerate(labs):
        box_axes(axes[k // cols][k % cols], data["by_reading"][lab],
                 [f"{w:g}" for w in data["omega0"]], horizon=data["horizon"],
                 xlabel="\u03c9\u2080 [rad/s]", title=names[k])
    for k in range(len(labs), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    if shared:
        fig.suptitle(f"every panel: {shared}", fontsize=8)
    fig.tight_layout()
    return fig


def box_w_results(data: dict) -> dict:
    """JSON-ready numbers of Fig. 'box_w'."""
    return {**_header(data["name"]), "omega0": data["omega0"], "n": data["n"],
            "horizon": data["horizon"], "a": data["a"], "k1": data["k1"], "k2": data["k2"],
            "distribution": data["distribution"]["description"], "quick": data["quick"],
            "by_reading": {lab: [dict(_stats(ts), failed=f) for ts, f in zip(
                groups, data["failed"][lab], strict=True)]
                for lab, groups in data["by_reading"].items()}}


def omega0_caption(res: dict, key: str, what: str) -> list:
    """The caption of an omega0-sweep figure, every number a Num of `res` (at `key`).

    Parameters
    ----------
    res : dict
        The figure's results (``paper_figure``, ``script``, ``sets``, ``sweep``, ``quick``).
    key : str
        Where `res` sits in ``results.json``.
    what : str
        What the figure shows.

    Returns
    -------
    list
        Inline parts of the caption.
    """
    quick = (" Quick run: the first omega0 values and readings only." if res.get("quick") else "")
    parts: list = [*_caption_head(res), what]
    ics = [["(", *joined([Num(f"{key}.ics.{j}.{c}", v, "g", "deg" if c == 2 else "")
                          for c, v in enumerate(ic)]), ")"]
           for j, ic in enumerate(res.get("ics", []))]
    parts += ([" from "] + joined(ics, " and ") if ics else []) + [" for omega0 = "]
    for i, s in enumerate(res["sets"]):
        parts += [Num(f"{key}.sets.{i}.omega0", s["omega0"], "g", "rad/s"), " (t = ",
                  Num(f"{key}.sets.{i}.T", s["T"], "g", "s"), ")",
                  ", " if i < len(res["sets"]) - 1 else ""]
    parts += [f", the other parameters those of the sweep {res['sweep']} (Sec. V.B), "
              "rows/lines: the readings named.", quick]
    return parts


def boxplot_k_caption(res: dict, key: str) -> list:
    """The caption of Fig. 'boxplot of k', every number a Num of `res` (at `key`)."""
    quick = (" Quick run: fewer initial positions per value, fewer readings." if res.get("quick")
             else "")
    parts: list = [*_caption_head(res), "T_s (first "
                   "entry into the T_s ball about the source) of the gradient law on "
                   "J = -z1^2 - z2^2 over ", Num(f"{key}.n", res["n"], "d"),
                   " random initial positions (", res["distribution"], "), horizon ",
                   Num(f"{key}.horizon", res["horizon"], "g", "s"), "."]
    for i, p in enumerate(res["panels"]):
        parts += [f" ({'ab'[i]}) {p['parameter']} = "]
        for j, v in enumerate(p["values"]):
            parts += [Num(f"{key}.panels.{i}.values.{j}", v, "g"),
                      ", " if j < len(p["values"]) - 1 else ""]
        parts += [" (chosen here: the paper does not give them), ", f"{p['fixed']} = ",
                  Num(f"{key}.panels.{i}.fixed_value", p["fixed_value"], "g"), ";"]
    parts += [" rows: the readings of grad_perp; runs that never reach the ball are counted "
              "above the boxes, in red.", quick]
    return parts


def esc_trajectory_caption(res: dict, key: str) -> list:
    """The caption of Fig. 'Trajectories of robot in quadratic map' (numbers of `res` at `key`)."""
    p0 = res["panels"][0]["params"]
    p2 = res["panels"][2]["params"]
    parts: list = [*_caption_head(res), "the ESC "
                   "law (washout state included) from the initial conditions of Sec. V.B, to "
                   "horizons of "]
    for k, p in enumerate(res["panels"]):
        parts += [Num(f"{key}.panels.{k}.T", p["T"], "g", "s"), f" ({'abcd'[k]})",
                  ", " if k < len(res["panels"]) - 1 else ""]
    parts += ["; (a, b) quadratic map, a = ", Num(f"{key}.panels.0.params.a", p0["a"], "g"),
              ", h = ", Num(f"{key}.panels.0.params.h", p0["h"], "g"),
              ", C = ", Num(f"{key}.panels.0.params.C_z1", p0["C_z1"], "g"),
              "; (c, d) J = -z1^2 - (z2 - z1^2)^2, h = ",
              Num(f"{key}.panels.2.params.h", p2["h"], "g"), ", C = ",
              Num(f"{key}.panels.2.params.C_z1", p2["C_z1"], "g"),
              "; omega0 = ", Num(f"{key}.panels.0.params.omega0", p0["omega0"], "g", "rad/s"),
              ", k1 = ", Num(f"{key}.panels.0.params.k1", p0["k1"], "g"),
              ", k2 = ", Num(f"{key}.panels.0.params.k2", p0["k2"], "g"),
              ". Rows: the readings named in each panel (a failed run is marked with its cause "
              "and time)."]
    return parts


def box_w_caption(res: dict, key: str) -> list:
    """The caption of Fig. 'box_w', every number a Num of `res` (at `key`)."""
    quick = (" Quick run: fewer initial positions, omega0 and readings; shorter horizon."
             if res.get("quick") else "")
    parts: list = [*_caption_head(res), "T_s (first "
                   "entry) of the ESC law on J = -z1^2 - z2^2 over ",
                   Num(f"{key}.n", res["n"], "d"),
                   " random initial positions (", res["distribution"], ") per omega0 = "]
    for j, w in enumerate(res["omega0"]):
        parts += [Num(f"{key}.omega0.{j}", w, "g"), ", " if j < len(res["omega0"]) - 1 else ""]
    parts += [" rad/s (chosen here: the paper does not give them), a = ",
              Num(f"{key}.a", res["a"], "g"), ", k1 = ",
              Num(f"{key}.k1", res["k1"], "g"), ", k2 = ", Num(f"{key}.k2", res["k2"], "g"),
              ", horizon ", Num(f"{key}.horizon", res["horizon"], "g", "s"),
              "; one panel per reading (runs that never reach the ball, or fail, are "
              "counted above the boxes, in red).", quick]
    return parts
