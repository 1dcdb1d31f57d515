"""Basins of attraction of the ESC loop, with the gradient law as a control.

Maps over the distance to the source and the heading relative to the source
direction, at the bearing of the first start of Sec. V, for several omega0,
both washout readings and both dither readings; the boundary bisected along
the rays; the fraction converged against omega0 and against the distance; the
corrected averaged model's certified sublevel set drawn on the maps; the
paper's escape from (-7, 6, 90 deg) located on its map. The computation is
:func:`sourceseek.studies.basins.basins_study` ([1] eq:ESC_control_laws).

Run standalone: ``python analysis/basins.py [--quick] [--out DIR]``.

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
from typing import TypedDict

import numpy as np

from sourceseek.report.figsave import save_figure
from sourceseek.report.sections import script_arguments

REPORT_SECTION = {"id": "basins", "title": "Basins of attraction", "order": 47}
#: The paper's escape (Sec. V, omega0 = 10, washout at rest) and a start that converges.
PAPER_ICS = ((-7.0, 6.0, 90.0), (-1.0, 1.0, 90.0))


class _Config(TypedDict):
    """One variant of the study (:data:`FULL`, :data:`QUICK`)."""

    omega0: tuple[float, ...]  # dither frequencies [rad/s], one map each
    resolution: int  # grid points per axis
    vary: tuple[str, ...]  # reading keys mapped with both values
    distance: tuple[float, float]  # distance range [m]


FULL: _Config = {"omega0": (5.0, 10.0, 20.0, 40.0), "resolution": 41,
        "vary": ("washout_init", "dither_amplitude"), "distance": (0.5, 30.0)}
QUICK: _Config = {"omega0": (10.0,), "resolution": 13, "vary": ("washout_init",),
         "distance": (0.5, 12.0)}
_COLORS = {0: "#4daf4a", 1: "#e41a1c", 2: "#bdbdbd"}


def _readings(vary):
    from sourceseek.core.readings import READING_OPTIONS, Reading

    out = [Reading()]
    for key in vary:
        out = [r.updated(**{key: v}) for r in out for v in READING_OPTIONS[key]]
    return out


def run(*, quick: bool = False) -> dict:
    """Run the study: the ESC maps and the gradient law's map.

    Parameters
    ----------
    quick : bool
        One omega0 (10 rad/s), both washout readings, a 13 x 13 grid.

    Returns
    -------
    dict
        ``{"esc": BasinsResult, "gradient": BasinsResult}``.
    """
    from sourceseek.studies.basins import basins_study

    cfg = QUICK if quick else FULL
    esc = basins_study("esc", omega0=cfg["omega0"], readings=_readings(cfg["vary"]),
                       resolution=cfg["resolution"], ics=PAPER_ICS,
                       distance_range=cfg["distance"])
    grad = basins_study("gradient", resolution=cfg["resolution"], ics=PAPER_ICS, T=50.0,
                        distance_range=cfg["distance"])
    return {"esc": esc, "gradient": grad}


def _map_axes(ax, m, res, cert_radius=None, title=None):
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from sourceseek.studies.basins import relative_of

    D, H = m.distances, m.headings
    step = 360.0 / len(H)
    he = np.append(H, H[-1] + step) - step / 2
    dd = D[1] - D[0] if len(D) > 1 else 1.0
    de = np.append(D, D[-1] + dd) - dd / 2
    cmap = ListedColormap([_COLORS[0], _COLORS[1], _COLORS[2]])
    ax.pcolormesh(he, de, m.outcome_grid, cmap=cmap, norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3),
                  shading="flat")
    b = [x for x in m.boundary if x["status"] == "resolved"]
    if b:
        ax.plot([x["heading_deg"] for x in b],
                [0.5 * (x["d_not_escaped"] + x["d_escaped"]) for x in b], "k.", ms=3,
                label="edge of escape (bisected)")
    if cert_radius is not None and cert_radius <= de[-1]:
        ax.axhline(cert_radius, color="b", ls="--", lw=1,
                   label="averaged model: certified below")
    src = res.source
    for i, mem in res.ic_members:
        if res.maps[i] is not m:
            continue
        for k in range(len(mem)):
            d, bearing, rel = relative_of(src, mem.ics[k])
            if abs(((bearing - m.bearing_deg + 180.0) % 360.0) - 180.0) < 1e-6:
                ax.plot([rel], [d], marker="*", color="k", ms=10, mfc="w",
                        label=f"({mem.ics[k, 0]:g}, {mem.ics[k, 1]:g}, "
                              f"{mem.ics[k, 2]:g}\u00b0)")
    ax.set_xlim(he[0], he[-1])
    ax.set_ylim(de[0], de[-1])
    ax.set_xlabel("heading to the source [\u00b0]", fontsize=8)
    ax.set_ylabel("distance [m]", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.set_title(title or _fig_label(m), fontsize=8)


def _fig_label(m) -> str:
    """A map's label in a figure: plain glyphs (no math scripts: they would print small)."""
    if m.omega0 is None:
        return f"{m.law} law"
    wi = m.reading.get("washout_init") if m.eta0_fraction is None else \
        f"\u03b7(0) = {m.eta0_fraction:g} J(z(0))"
    dither = "a\u03c9\u2080" if m.reading.get("dither_amplitude") == "a_omega0" else "a"
    return f"\u03c9\u2080 = {m.omega0:g} rad/s, {wi}, {dither}"


def _tex_label(m) -> str:
    if m.omega0 is None:
        return f"{m.law} law"
    wi = m.reading.get("washout_init") if m.eta0_fraction is None else \
        f"$\\eta(0)$ = {m.eta0_fraction:g} J(z(0))"
    dither = "$a\\omega_0$" if m.reading.get("dither_amplitude") == "a_omega0" else "$a$"
    return f"$\\omega_0$ = {m.omega0:g} rad/s, washout {wi}, dither {dither}"


def map_groups(res) -> list[tuple[float | None, list]]:
    """The maps of `res` grouped by frequency, in their order: ``[(omega0, maps), ...]``."""
    groups: list[tuple[float | None, list]] = []
    for m in res.maps:
        if groups and groups[-1][0] == m.omega0:
            groups[-1][1].append(m)
        else:
            groups.append((m.omega0, [m]))
    return groups


def _group_file(j: int) -> str:
    """File name (no suffix) of the report's figure of map group `j`."""
    return "basins_esc" if j == 0 else f"basins_esc_{j + 1}"


def basins_figure(res, *, maps=None):
    """The maps of a :class:`~sourceseek.studies.basins.BasinsResult`, one panel each.

    Green: converged, red: escaped, grey: undecided; dots: the bisected edge of the
    escaped region; stars: the given starts on the maps' bearing; dashed: the radius of
    the averaged model's certified sublevel set (none where its basin is certified to
    be the whole plane, said in the legend). Returns a matplotlib Figure.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    ms = list(res.maps if maps is None else maps)
    whole = False
    n = len(ms)
    cols = min(2, n)  # the report prints it about 5.2 in wide: two maps a row
    rows = int(math.ceil(n / cols))
    height = 2.4 * rows + 0.9
    fig = Figure(figsize=(5.2, height))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, m in zip(axes, ms, strict=False):
        cert = res.certificates.get(f"{m.omega0:g}") if m.omega0 is not None else None
        r = cert.radius if cert is not None and cert.status == "holds" else None
        applies = cert is not None and \
            cert.reading.get("dither_amplitude") == m.reading.get("dither_amplitude")
        if not applies:
            r = None
        elif cert.whole_plane:
            r = None
            whole = True
        _map_axes(ax, m, res, cert_radius=r)
    for ax in axes[n:]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    handles += [Patch(color=_COLORS[c]) for c in range(3)]
    labels += ["converged", "escaped", "undecided"]
    if whole:
        handles.append(Patch(facecolor="none", edgecolor="b", hatch="//"))
        labels.append("averaged model: basin = plane")
    ncol = 2
    leg_rows = int(math.ceil(len(labels) / ncol))
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, min(0.5, (0.17 * leg_rows + 0.05) / height), 1, 1))
    return fig


#: Line styles of the readings in :func:`fractions_figure` (colour, dash, marker), in order:
#: readings whose curves coincide stay apart by their dash and marker.
_READING_STYLES = (("tab:blue", "-", "o"), ("tab:orange", "--", "s"),
                   ("tab:green", ":", "^"), ("tab:red", "-.", "v"))


def fractions_figure(res):
    """Fraction converged against distance (per map) and against omega0 (per reading).

    Left: one small panel per frequency (shared axes), one curve per reading in it;
    right: the fraction of each map against omega0, one curve per reading. A reading
    keeps its colour, dash and marker in every panel, so one legend (below the panels)
    names them all. Returns a matplotlib Figure, about 5.2 in wide (the report's print
    width).
    """
    from matplotlib.figure import Figure

    groups = map_groups(res)
    keys: list[str] = []
    for m in res.maps:
        key = _fig_label(m).split(", ", 1)[-1]
        if key not in keys:
            keys.append(key)
    style = {k: _READING_STYLES[i % len(_READING_STYLES)] for i, k in enumerate(keys)}
    n = len(groups)
    cols = 1 if n == 1 else 2  # small panels of the distance, two a row
    rows = int(math.ceil(n / cols))
    leg_rows = int(math.ceil(len(keys) / 2))
    height = max(2.4, 1.5 * rows + 0.6) + 0.17 * (leg_rows + 1)
    fig = Figure(figsize=(5.2, height))  # the report prints it about 5.2 in wide
    gs = fig.add_gridspec(rows, cols + 1, width_ratios=[1.0] * cols + [1.2])
    first = None
    dist_axes = []
    for j, (w, ms) in enumerate(groups):
        ax = fig.add_subplot(gs[j // cols, j % cols], sharex=first, sharey=first)
        first = first or ax
        dist_axes.append(ax)
        for m in ms:
            c, ls, _ = style[_fig_label(m).split(", ", 1)[-1]]
            ax.plot(m.distances, m.fraction_by_distance(), color=c, ls=ls, lw=1.2)
        ax.set_title(f"\u03c9\u2080 = {w:g} rad/s" if w is not None else ms[0].law, fontsize=8)
        ax.tick_params(labelsize=8)
        if j // cols < rows - 1 and j + cols < n:
            ax.tick_params(labelbottom=False)
        else:
            ax.set_xlabel("distance [m]", fontsize=8)
        if j % cols:
            ax.tick_params(labelleft=False)
        else:
            ax.set_ylabel("fraction converged", fontsize=8)
    first.set_ylim(-0.05, 1.05)
    first.set_yticks([0, 0.5, 1], ["0", "0.5", "1"])
    ax2 = fig.add_subplot(gs[:, cols:])
    pts: dict[str, list] = {k: [] for k in keys}
    for m in res.maps:
        pts[_fig_label(m).split(", ", 1)[-1]].append((m.omega0, m.fraction_converged))
    handles = []
    for key in keys:
        c, ls, mk = style[key]
        p = sorted(pts[key])
        handles += ax2.plot([q[0] for q in p], [q[1] for q in p], color=c, ls=ls, marker=mk,
                            ms=5, mfc="none", lw=1.2, label=key)
    omegas = sorted({q[0] for p in pts.values() for q in p if q[0] is not None})
    if omegas:
        ax2.set_xscale("log")
        ax2.set_xticks(omegas, [f"{w:g}" for w in omegas])  # plain labels: no small exponents
        ax2.minorticks_off()
        if len(omegas) == 1:  # one frequency: a decade around it
            ax2.set_xlim(omegas[0] / 3.0, omegas[0] * 3.0)
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_yticks([0, 0.5, 1], ["0", "0.5", "1"])
    ax2.set_xlabel("\u03c9\u2080 [rad/s]", fontsize=8)
    ax2.set_ylabel("fraction of the map", fontsize=8)
    ax2.set_title("whole map", fontsize=8)
    ax2.tick_params(labelsize=8)
    fig.legend(handles, keys, loc="lower center", ncol=2, fontsize=8, frameon=False,
               title="washout, dither", title_fontsize=8)
    fig.tight_layout(rect=(0, min(0.5, (0.17 * (leg_rows + 1) + 0.05) / height), 1, 1))
    return fig


def _results(res) -> dict:
    d = res.to_dict()
    d.pop("members")
    return d


def report_section(ctx):
    """The report section: definitions, maps, fractions, the boundary explained."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import Bullets, Code, Figure, Heading, Math, Num, Para, Table

    out = run(quick=ctx.quick)
    esc, grad = out["esc"], out["gradient"]
    R = {"esc": _results(esc), "gradient": _results(grad)}
    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    de = R["esc"]["definitions"]
    blocks: list = [
        Para(["Each start is integrated by the compiled DOP853 to ", Math("T"), " = ",
              Num("basins.esc.definitions.T", de["T"], "g", "s"), " and classified: ",
              "converged when its distance to the source is at most ",
              Math("r_c"), " = ", Num("basins.esc.definitions.converge_radius_m",
                                      de["converge_radius_m"], "g", "m"),
              " at every sample of the final ", Num("basins.esc.definitions.window_s",
                                                     de["window_s"], "g", "s"),
              "; escaped when the distance exceeds ", Math("R_e"), " = ",
              Num("basins.esc.definitions.escape_radius_m", de["escape_radius_m"], "g", "m"),
              " at a sample or at an accepted integrator step (the integrator stops the "
              "member there), or when the integrator stops the member on a failure (blow-up, "
              "or another failure with its last state beyond ", Math("R_e"), "); undecided "
              "otherwise. Converged members are not stopped early: convergence is defined "
              "over the whole final window, which no earlier state decides, so they run to ",
              Math("T"), " (",
              Num("basins.esc.definitions.samples", de["samples"], "d"),
              " samples, at most ", Num("basins.esc.definitions.max_steps_per_sample",
                                        de["max_steps_per_sample"], "d"),
              " steps between two samples). These definitions are fixed before any run."]),
        Para(["The starts lie on the ray from the source at the bearing of the paper's first "
              "start, ", Num("basins.esc.maps.0.bearing_deg", esc.maps[0].bearing_deg, ".2f"),
              " degrees; a map spans the distance and the heading relative to the direction "
              "of the source (zero: pointing at it). Along each ray of fixed heading, neighbours "
              "of which one escaped and the other did not (converged, or undecided) are "
              "bisected to ",
              Num("basins.esc.maps.0.boundary_tol_m", esc.maps[0].boundary_tol, "g", "m"),
              "; across the rays the resolution is the heading spacing, ",
              Num("basins.esc.maps.0.boundary_resolution.across_rays_deg",
                  R["esc"]["maps"][0]["boundary_resolution"]["across_rays_deg"], ".3g"),
              " degrees. Command: ",
              Code("sourceseek basins --law esc --reading washout_init=rest"), " (its default "
              "frequency is the paper's)."]),
    ]
    # one figure per frequency (its readings side by side): sixteen maps in one figure
    # would not fit a page at a readable size
    groups = map_groups(esc)
    for j, (_, ms) in enumerate(groups):
        save_figure(basins_figure(esc, maps=ms), ctx.figures_dir, _group_file(j))
    save_figure(fractions_figure(esc), ctx.figures_dir, "basins_fractions")
    save_figure(basins_figure(grad), ctx.figures_dir, "basins_gradient")
    rows = []
    for i, m in enumerate(esc.maps):
        md = R["esc"]["maps"][i]
        k = f"basins.esc.maps.{i}"
        b = [x for x in m.boundary if x["status"] == "resolved"]
        if b:
            dmid = [0.5 * (x["d_not_escaped"] + x["d_escaped"]) for x in b]
            md["boundary_d_min"], md["boundary_d_max"] = min(dmid), max(dmid)
            qs = [x["q0"] for x in b]
            md["boundary_q0_min"], md["boundary_q0_max"] = min(qs), max(qs)
            dcell = [Num(f"{k}.boundary_d_min", md["boundary_d_min"], ".3f"), " to ",
                     Num(f"{k}.boundary_d_max", md["boundary_d_max"], ".3f", "m")]
            qcell = [Num(f"{k}.boundary_q0_min", md["boundary_q0_min"], ".3g"), " to ",
                     Num(f"{k}.boundary_q0_max", md["boundary_q0_max"], ".3g")]
        else:
            dcell, qcell = ["no escape on the map"] if not md["counts"]["escaped"] else \
                ["not resolved"], ["not applicable"]
        rows.append([[Num(f"{k}.omega0", m.omega0, "g")], m.reading["washout_init"],
                     [Math(r"a\omega_0") if m.reading["dither_amplitude"] == "a_omega0"
                      else Math("a")],
                     [Num(f"{k}.fraction_converged", md["fraction_converged"], ".3f")],
                     [Num(f"{k}.counts.escaped", md["counts"]["escaped"], "d")],
                     [Num(f"{k}.counts.undecided", md["counts"]["undecided"], "d")],
                     dcell, qcell])
    blocks += [
        Heading("The maps", 2),
        *[Figure(f"figures/{_group_file(j)}", [
            "ESC loop, Sec. V parameters, quadratic map, ", Math(r"\omega_0"), " = ",
            Num(f"basins.esc.maps.{esc.maps.index(ms[0])}.omega0", w, "g", "rad/s"),
            ": outcome of each start (green converged, red escaped, grey undecided), the "
            "bisected edge of the escaped region (dots), the paper's starts on this bearing "
            "(stars) and, in the legend, what is certified for the averaged model (script "
            "analysis/basins.py)."]) for j, (w, ms) in enumerate(groups)],
        Table(["frequency [rad/s]", "washout", "dither",
               "fraction converged", "escaped", "undecided", "edge of the escaped region",
               "q(0) on the edge"], rows,
              caption="One row per map; the edge is bisected along each ray; q(0) is defined "
                      "in the text below."),
        Figure("figures/basins_fractions", [
            "Fraction converged against the distance (left: one panel per ",
            Math(r"\omega_0"), ", one curve per reading) and fraction of each map against ",
            Math(r"\omega_0"), " (right, per reading); a reading has the same line in every "
            "panel."]),
        *_edge_scaling(esc, R["esc"], Para, Math, Num),
    ]
    # the paper's escape, located
    ic_rows = []
    for j, r in enumerate(R["esc"]["ics"]):
        cell = r.get("map_cell") or {}
        where = ("all four corners of its grid cell escaped" if cell.get("all_escaped") else
                 "all four corners of its grid cell converged" if cell.get("all_converged") else
                 "mixed grid cell" if cell.get("inside_map") else "not on this bearing")
        ic_rows.append([f"({r['z1']:g}, {r['z2']:g})", [Num(f"basins.esc.ics.{j}.theta_deg",
                                                             r["theta_deg"], "g")],
                        [Num(f"basins.esc.ics.{j}.omega0", r["omega0"], "g")],
                        [f"washout {esc.maps[r['map']].reading['washout_init']}, dither ",
                         Math(r"a\omega_0") if esc.maps[r["map"]].reading["dither_amplitude"]
                         == "a_omega0" else Math("a")], r["outcome"],
                        [Num(f"basins.esc.ics.{j}.t_end", r["t_end"], ".4g", "s")], where])
    blocks += [
        Heading("The paper's starts", 2),
        Table(["start [m]", "heading [degrees]", "frequency [rad/s]", "map", "outcome",
               "decided at", "on the map"], ic_rows,
              caption="The given starts, integrated on each map's settings. For an escape the "
                      "time is the integrator's last valid time (it stops the member there)."),
    ]
    # the boundary explained
    ident = esc.identity or {}
    R["esc"]["identity_holds"] = "yes" if ident.get("holds") else "no"
    R["esc"]["k2a"] = float(esc.params["k2"] * esc.params["a"])
    cert_items = []
    for w, c in R["esc"]["certificates"].items():
        key = f"basins.esc.certificates.{w}"
        item = [Math(r"\omega_0"), " = ", Num(f"basins.esc.certificate_omega0.{w}", float(w), "g"),
                " rad/s: ", c["status"]]
        R["esc"].setdefault("certificate_omega0", {})[w] = float(w)
        if c["status"] == "holds":
            item += [" on the disk of radius ", Num(f"{key}.radius_m", c["radius_m"], "g", "m"),
                     " minus the disk of ", Num(f"{key}.inner_radius_m", c["inner_radius_m"],
                                                "g", "m"), " (", Num(f"{key}.boxes", c["boxes"],
                                                                     "d"), " interval boxes)"]
        if c.get("whole_plane"):
            item += ["; in exact arithmetic ", Math(r"-\dot V"), " is a positive definite "
                     "quadratic form in ", Math(r"\bar z - z^*"), ", so the averaged model's "
                     "basin is the whole plane"]
        cert_items.append(item)
    blocks += [
        Heading("What sets the boundary", 2),
        Para(["With the heading written as ", Math(r"\theta = \omega_0 t + \psi"), " and ",
              Math(r"C_{z1} = C_{z2} = C"), ", the ESC law gives exactly ",
              Math(ident.get("psi_rate_latex", "")), " and ", Math(ident.get("u_latex", "")),
              ", with ", Math("A"), " the dither amplitude (checked symbolically against the "
              "model: ", Num("basins.esc.identity_holds", R["esc"]["identity_holds"], "s"),
              "). At a locked heading (", Math(r"\dot\psi = 0"), ") ",
              Math(ident.get("locked_speed_latex", "")), ", and the locking equation has a "
              "solution if and only if ", Math(r"k_2^2 (A^2 + C^2\Delta^2) \ge \omega_0^2"),
              ". With ", Math(r"A = a\omega_0"), " and ", Math("k_2 a"), " = ",
              Num("basins.esc.k2a", R["esc"]["k2a"], "g"),
              " it has one for every " if R["esc"]["k2a"] > 1 else " it has none for small ",
              Math(r"\Delta"), "; with ", Math("A = a"), " it has none near the source, where ",
              Math(r"\Delta \to 0"), ", at every ", Math(r"\omega_0"), " above ",
              Math("k_2 a"), ". The forward speed grows with the demodulated term ",
              Math(r"C\Delta"), ". With the washout at rest, ", Math(r"\Delta(0) = J(z(0))"),
              ", so a start far from the source begins with a speed of the order of ",
              Math(r"k_1 C |J(z(0))|"), "; where that carries it outward faster than the "
              "washout (rate ", Math("h"), ") forgets ", Math(r"\Delta(0)"), ", ",
              Math(r"|\Delta|"), " and the speed grow together. The table's last column gives ",
              Math(r"q(0) = C|\Delta(0)|/A"), " along each bisected edge, the initial "
              "demodulated term against the dither. Started steady, ", Math(r"\Delta(0) = 0"),
              " and this transient is absent."]),
        Para(["The corrected averaged model (phase-locked, first order in ",
              Math(r"1/\omega_0"), "; it needs the dither ", Math(r"a\omega_0"),
              " and locking) has linear center dynamics on the quadratic map. For ",
              Math(r"V = |\bar z - z^*|^2"), ", ", Math(r"-\dot V > 0"),
              " is proved by outward-rounded interval branch-and-bound (as ",
              Code("sourceseek check"), ") on the box of the map's largest distance minus a "
              "small disk about the source; its sublevel sets there are invariant for the "
              "averaged model and attracted to the small disk:"]),
        Bullets(cert_items),
        *_certificate_claims(esc, R["esc"], Para, Math, Num),
    ]
    # the gradient law as the control
    gm = grad.maps[0]
    gd = R["gradient"]["maps"][0]
    blocks += [
        Heading("The gradient law, as a control", 2),
        Para(["The projected gradient law (the paper's set for the quadratic map, ",
              Math("k_1"), " = ",
              Num("basins.gradient.params.k1", R["gradient"]["params"]["k1"], "g"), ", ",
              Math("k_2"), " = ", Num("basins.gradient.params.k2", R["gradient"]["params"]["k2"],
                                      "g"), ", same grid and definitions, ", Math("T"), " = ",
              Num("basins.gradient.definitions.T", R["gradient"]["definitions"]["T"], "g", "s"),
              ") converges from a fraction ",
              Num("basins.gradient.maps.0.fraction_converged", gd["fraction_converged"], ".3f"),
              " of the map (", Num("basins.gradient.maps.0.counts.escaped",
                                   gd["counts"]["escaped"], "d"), " escaped, ",
              Num("basins.gradient.maps.0.counts.undecided", gd["counts"]["undecided"], "d"),
              " undecided)."]),
        Figure("figures/basins_gradient", [
            "The gradient law's map (", Num("basins.gradient.maps.0.n_distances",
                                            len(gm.distances), "d"),
            " distances by as many headings)."]),
    ]
    R["gradient"]["maps"][0]["n_distances"] = len(gm.distances)
    sec.blocks = blocks
    sec.results = R
    return sec


def _edge_scaling(esc, R, Para, Math, Num) -> list:
    """Fit d_e ~ omega0^p to the median edge of the escaped region, per reading (computed)."""
    groups: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for m in esc.maps:
        b = [0.5 * (x["d_not_escaped"] + x["d_escaped"]) for x in m.boundary
             if x["status"] == "resolved"]
        if b and m.omega0 is not None:
            group = (m.reading["washout_init"], m.reading["dither_amplitude"])
            groups.setdefault(group, []).append((m.omega0, float(np.median(b))))
    out = []
    R["edge_scaling"] = []
    for (wi, da), pts in sorted(groups.items()):
        if len(pts) < 2:
            continue
        w = np.log([p[0] for p in pts])
        d = np.log([p[1] for p in pts])
        slope = float(np.polyfit(w, d, 1)[0])
        j = len(R["edge_scaling"])
        R["edge_scaling"].append({"washout_init": wi, "dither_amplitude": da,
                                  "omega0": [p[0] for p in pts],
                                  "median_edge_m": [p[1] for p in pts], "exponent": slope,
                                  "n": len(pts)})
        key = f"basins.esc.edge_scaling.{j}"
        out.append(Para([
            "Washout ", wi, ", dither ", Math(r"a\omega_0") if da == "a_omega0" else Math("a"),
            ": the median distance of the escaped region's edge over the rays, fitted as ",
            Math(r"d_e \propto \omega_0^{p}"), " over the ",
            Num(f"{key}.n", len(pts), "d"), " frequencies where the map shows the edge, gives ",
            Math("p"), " = ", Num(f"{key}.exponent", slope, ".3g"), "."]))
    return out


class _DitherDiff(TypedDict):
    """Grid starts whose escape differs between the two dither readings (one pair of maps)."""

    omega0: float | None
    washout_init: str
    differ: int
    escaped_a_omega0: int
    escaped_a: int
    starts: int


def _certificate_claims(esc, R, Para, Math, Num) -> list:
    """The sentences comparing the averaged model's certified set with the maps (computed)."""
    out = []
    rows = []
    for i, m in enumerate(esc.maps):
        c = esc.certificates.get(f"{m.omega0:g}")
        if c is None or not c.whole_plane or \
                c.reading.get("dither_amplitude") != m.reading["dither_amplitude"]:
            continue
        R["maps"][i]["escaped_in_averaged_basin"] = int(np.sum(m.grid.outcome == 1))
        rows.append(i)
    if rows:
        parts = ["Escaped starts of each map the averaged model applies to (dither ",
                 Math(r"a\omega_0"), "), every one inside its basin (the whole plane): "]
        for n, i in enumerate(rows):
            k = f"basins.esc.maps.{i}"
            parts += ["; " if n else "", Num(f"{k}.escaped_in_averaged_basin",
                                             R["maps"][i]["escaped_in_averaged_basin"], "d"),
                      " (", *_plain_label(esc.maps[i], Math, Num, k), ")"]
        parts.append(". Wherever this count is not zero, the averaged model's basin is not an "
                     "inner estimate of the real loop's, and no sublevel set of it is.")
        out.append(Para(parts))
    edge = []
    for i, m in enumerate(esc.maps):
        qs = [x["q0"] for x in m.boundary if x["status"] == "resolved" and "q0" in x]
        if qs and m.reading["washout_init"] == "rest" and \
                m.reading["dither_amplitude"] == "a_omega0" and m.eta0_fraction is None:
            edge.append((m.omega0, float(np.median(qs)), i))
    if len(edge) >= 2:
        edge.sort()
        R["edge_q0_rest"] = [{"omega0": w, "median_q0": q} for w, q, _ in edge]
        lo, hi = edge[0], edge[-1]
        out.append(Para([
            "With the washout at rest and the dither ", Math(r"a\omega_0"),
            ", the median of ", Math("q(0)"), " on the edge of the escaped region is ",
            Num("basins.esc.edge_q0_rest.0.median_q0", lo[1], ".3g"), " at ",
            Math(r"\omega_0"), " = ", Num("basins.esc.edge_q0_rest.0.omega0", lo[0], "g"),
            " rad/s and ", Num(f"basins.esc.edge_q0_rest.{len(edge) - 1}.median_q0", hi[1],
                               ".3g"), " at ", Num(f"basins.esc.edge_q0_rest.{len(edge) - 1}"
                                                  ".omega0", hi[0], "g"),
            " rad/s", *([", increasing with ", Math(r"\omega_0"), " at every step of the sweep: "
                         "no single value of it marks the edge"]
                        if all(b[1] > a[1] for a, b in zip(edge[:-1], edge[1:], strict=True))
                        else []), "; the averaged model assumes it small."]))
    # the escaped set under the two dither readings (same omega0, washout)
    # (omega0, washout_init, eta0_fraction) -> dither_amplitude -> map index
    pairs: dict[tuple[float | None, str, float | None], dict[str, int]] = {}
    for i, m in enumerate(esc.maps):
        pairs.setdefault((m.omega0, m.reading["washout_init"], m.eta0_fraction), {})[
            m.reading["dither_amplitude"]] = i
    diffs: list[_DitherDiff] = []
    for key, d in sorted(pairs.items(), key=lambda kv: str(kv[0])):
        if len(d) == 2 and esc.maps[d["a"]].grid.outcome.shape == \
                esc.maps[d["a_omega0"]].grid.outcome.shape:
            ea = esc.maps[d["a"]].grid.outcome == 1
            eb = esc.maps[d["a_omega0"]].grid.outcome == 1
            diffs.append({"omega0": key[0], "washout_init": key[1],
                          "differ": int(np.sum(ea != eb)), "escaped_a_omega0": int(eb.sum()),
                          "escaped_a": int(ea.sum()), "starts": int(ea.size)})
    if diffs:
        R["dither_escape_comparison"] = diffs
        tot = sum(x["differ"] for x in diffs)
        R["dither_escape_differ_total"] = tot
        R["dither_escape_starts_total"] = sum(x["starts"] for x in diffs)
        out.append(Para([
            "Whether a grid start escapes, compared between the two dither readings at the "
            "same ", Math(r"\omega_0"), " and washout: it differs at ",
            Num("basins.esc.dither_escape_differ_total", tot, "d"), " of ",
            Num("basins.esc.dither_escape_starts_total", R["dither_escape_starts_total"], "d"),
            " grid starts.", *([" On these grids the dither amplitude does not change which "
                               "starts escape."] if tot == 0 else [])]))
    steady = [m for m in esc.maps if m.reading["washout_init"] == "steady"]
    rest_maps = [m for m in esc.maps if m.reading["washout_init"] == "rest"]
    if steady and rest_maps:
        R["escaped_steady_total"] = int(sum(np.sum(m.grid.outcome == 1) for m in steady))
        R["escaped_rest_total"] = int(sum(np.sum(m.grid.outcome == 1) for m in rest_maps))
        out.append(Para([
            "Escaped starts over all maps: ", Num("basins.esc.escaped_rest_total",
                                                  R["escaped_rest_total"], "d"),
            " with the washout at rest, ", Num("basins.esc.escaped_steady_total",
                                                R["escaped_steady_total"], "d"),
            " with it started steady",
            *([", so on these maps the escapes come from the washout's initial transient"]
              if R["escaped_steady_total"] == 0 < R["escaped_rest_total"] else []), "."]))
    return out


def _plain_label(m, Math, Num, key) -> list:
    return [Math(r"\omega_0"), " = ", Num(f"{key}.omega0", m.omega0, "g"), ", washout ",
            m.reading["washout_init"], ", dither ",
            Math(r"a\omega_0") if m.reading["dither_amplitude"] == "a_omega0" else Math("a")]


def main(argv: list[str] | None = None) -> int:
    """Run the study and write its numbers (JSON) and figures."""
    args = script_arguments(__doc__, argv, out="out/basins")
    res = run(quick=args.quick)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for j, (_, ms) in enumerate(map_groups(res["esc"])):  # one figure per frequency
        save_figure(basins_figure(res["esc"], maps=ms), out, _group_file(j))
    save_figure(fractions_figure(res["esc"]), out, "basins_fractions")
    save_figure(basins_figure(res["gradient"]), out, "basins_gradient")
    data = {k: v.to_dict() for k, v in res.items()}
    (out / "basins.json").write_text(json.dumps(data, default=float) + "\n")
    print(json.dumps({k: v.fraction_converged() for k, v in res.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
