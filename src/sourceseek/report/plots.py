"""Figures shared by the CLI and the analysis scripts.

Each function returns a :class:`matplotlib.figure.Figure` made without pyplot
(no backend is chosen); write it with :mod:`sourceseek.report.figsave`.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter

__all__ = ["PlainLogFormatter", "averaging_error_figure", "averaging_map_figure",
           "plain_log_ticks"]


class PlainLogFormatter(LogFormatter):
    """A log axis' tick labels as plain numbers (``0.2``, ``10``, ``100``), without mathtext.

    Matplotlib labels a log axis with powers of ten (``10`` with a superscript); at the
    report's print size a superscript must itself reach 8 pt
    (:func:`sourceseek.report.figsave.fit_text_to_print`), which sets such a label large
    enough to crowd its neighbours. Plain numbers need no such enlargement.
    """

    def _num_to_string(self, x, vmin, vmax):
        return f"{x:g}"


def plain_log_ticks(axis) -> None:
    """Label the log-scaled `axis` (an ``ax.xaxis`` or ``ax.yaxis``) with plain numbers.

    The major ticks with :class:`PlainLogFormatter`, the minor ones too where matplotlib
    labels them (an axis of few decades).
    """
    axis.set_major_formatter(PlainLogFormatter())
    axis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False))

_MODEL_COLORS = {"locked2": "tab:green", "unlocked": "tab:purple", "dither_a": "tab:orange"}
_MODEL_NAMES = {"paper": "paper's averaged system", "locked1": "first-order locked",
                "locked2": "second-order locked", "unlocked": "unlocked (torus average)",
                "dither_a": "dither amplitude a"}


def averaging_error_figure(results, labels=None):
    """Log-log plot of e(omega0) for the paper's, the corrected and any further models.

    The further models are those of ``res.model_results`` other than ``paper`` and
    ``locked1`` (the second-order locked model, the unlocked and the dither-a models), each
    drawn over its own frequencies with its fitted order.

    Parameters
    ----------
    results : AveragingErrorResult or sequence of them
        Studies to draw (e.g. one per reading).
    labels : sequence of str, optional
        Legend suffix per study.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from sourceseek.studies.averaging_error import fit_order_line

    if not isinstance(results, (list, tuple)):
        results = [results]
    labels = labels or [""] * len(results)
    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.subplots()
    markers = ["o", "s", "^", "D"]
    for i, (res, lab) in enumerate(zip(results, labels, strict=True)):
        w = np.asarray(res.omega0)
        ls = "-" if i == 0 else "--"
        for key, color, name, fit in (
            ("error_paper", "tab:red", "paper's averaged system", False),
            ("error_corrected", "tab:blue", "corrected (phase-locked)", True),
        ):
            e = np.array([np.nan if x is None else x for x in getattr(res, key)], dtype=float)
            ok = np.isfinite(e)
            if not ok.any():
                continue
            tail = getattr(res, key.replace("error", "order") + "_tail")
            tail_txt = "" if tail is None else f", tail order {tail:.2f}"
            ax.loglog(w[ok], e[ok], marker=markers[i % 4], ls=ls, lw=0.6, color=color,
                      label=f"{name}{lab}{tail_txt}")
            line = fit_order_line(res.omega0, getattr(res, key)) if fit else None
            if line is not None:  # the study's own fit (the order it reports)
                p, logc = line
                ww = np.geomspace(w[ok].min(), w[ok].max(), 50)
                ax.loglog(ww, np.exp(logc) * ww ** (-p), ls=":", color="k", lw=0.8,
                          label=f"least-squares fit, order {p:.2f}{lab}")
        extra = getattr(res, "model_results", {}) or {}
        for name, mr in extra.items():
            if name in ("paper", "locked1"):
                continue
            ww = np.asarray(mr.get("omega0", res.omega0), dtype=float)
            e = np.array([np.nan if x is None else x for x in mr.get("errors", [])], dtype=float)
            if len(e) != len(ww):
                continue
            ok = np.isfinite(e) & (e > 0)
            if not ok.any():
                continue
            order = mr.get("order")
            txt = "" if order is None else f", order {order:.2f}"
            ax.loglog(ww[ok], e[ok], marker=markers[i % 4], ls=ls, lw=0.6,
                      color=_MODEL_COLORS.get(name, "tab:gray"),
                      label=f"{_MODEL_NAMES.get(name, name)}{lab}{txt}")
    ax.set_xlabel(r"dither frequency $\omega_0$ [rad/s]")
    ax.set_ylabel(r"averaging error $e(\omega_0)$ [m]")
    ax.grid(True, which="both", lw=0.3)
    plain_log_ticks(ax.xaxis)
    plain_log_ticks(ax.yaxis)
    # the legend below the axes, not over the lines: the figure is taller by its rows
    handles, names = ax.get_legend_handles_labels()
    fig.set_size_inches(6.4, 3.8 + 0.19 * len(names))
    fig.legend(handles, names, loc="lower center", ncol=1, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, (0.19 * len(names) + 0.1) / (3.8 + 0.19 * len(names)), 1, 1))
    return fig


def _every_few(n: int, most: int = 3) -> list[int]:
    """Indices 0, k, 2k, ... of `n` cells: at most `most` of them, evenly spaced."""
    step = max(1, -(-n // most))
    return list(range(0, n, step))


def averaging_map_figure(vmap):
    """The validity map: log10 of each model's averaging error over (k2 a, omega0).

    One panel per model, three a row, on one colour scale (one colour bar); a cell is blank
    where the error could not be measured, and a row whose regime does not hold (the
    model's own test) is crossed out. Drawn for the report's print width: the panels share
    their axes (only the outer ones are labelled) and each axis labels a few of its cells.

    Parameters
    ----------
    vmap : ValidityMap
        From :func:`sourceseek.studies.averaging_map.validity_map`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(vmap.models)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(2.1 * cols + 0.8, 2.0 * rows + 0.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True)).ravel()
    w = np.asarray(vmap.omega0, dtype=float)
    k = np.asarray(vmap.k2a, dtype=float)
    allv = [e for m in vmap.models for row in vmap.errors[m] for e in row
            if e is not None and e > 0]
    vmin, vmax = (np.log10(min(allv)), np.log10(max(allv))) if allv else (-3.0, 0.0)
    xs, ys = _every_few(len(w)), _every_few(len(k))
    im = None
    for i, (ax, m) in enumerate(zip(axes, vmap.models, strict=False)):
        z = np.array([[np.nan if e is None or e <= 0 else np.log10(e) for e in row]
                      for row in vmap.errors[m]], dtype=float)
        im = ax.pcolormesh(np.arange(len(w) + 1), np.arange(len(k) + 1), z, vmin=vmin,
                           vmax=vmax, cmap="viridis", shading="flat")
        for r, ok in enumerate(vmap.applies[m]):
            if not ok:
                ax.plot([0, len(w)], [r + 0.5, r + 0.5], color="r", lw=0.8)
        ax.set_xticks(np.array(xs) + 0.5, [f"{w[j]:.0f}" for j in xs])
        ax.set_yticks(np.array(ys) + 0.5, [f"{k[j]:.2g}" for j in ys])
        ax.set_title(_MODEL_NAMES.get(m, m), fontsize=9)
        if i % cols == 0:
            ax.set_ylabel("k\u2082a")
        if i + cols >= n:  # no panel below: the x axis is labelled here
            ax.set_xlabel("\u03c9\u2080 [rad/s]")
            ax.xaxis.set_tick_params(labelbottom=True)
    for ax in axes[n:]:
        ax.set_visible(False)
    if im is not None:
        fig.colorbar(im, ax=axes[:n].tolist(), label="log\u2081\u2080 e [m]", shrink=0.8)
    return fig
