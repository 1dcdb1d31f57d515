"""Figures shared by the CLI and the analysis scripts (matplotlib, Agg backend).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["averaging_error_figure", "save_figure"]


def save_files(fig, directory, name: str, dpi: int = 140) -> list[str]:
    """Save `fig` as ``NAME.png`` and ``NAME.pdf`` in `directory` (made if missing), close it.

    Returns
    -------
    list of str
        The two paths written.
    """
    from pathlib import Path

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        fig.savefig(d / f"{name}.{ext}", dpi=dpi)
        paths.append(str(d / f"{name}.{ext}"))
    plt.close(fig)
    return paths


def save_figure(fig, directory, name: str) -> str:
    """Save `fig` as ``NAME.png`` and ``NAME.pdf`` in `directory`; return ``figures/NAME``."""
    from pathlib import Path

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    fig.savefig(d / f"{name}.png", dpi=150, bbox_inches="tight")
    fig.savefig(d / f"{name}.pdf", bbox_inches="tight")
    plt.close(fig)
    return f"figures/{name}"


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
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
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
