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

__all__ = ["averaging_error_figure"]


def averaging_error_figure(results, labels=None):
    """Log-log plot of e(omega0) for the paper's and the corrected averaged models.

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
    ax.set_xlabel(r"dither frequency $\omega_0$ [rad/s]")
    ax.set_ylabel(r"averaging error $e(\omega_0)$ [m]")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    return fig
