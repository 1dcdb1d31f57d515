"""The figures of Sec. V, one module per figure of the paper.

Each defines ``NAME``, ``run(*, quick, out) -> dict`` and ``caption(res, key)``;
the registry in :mod:`sourceseek.studies.sec5` names the module of each
figure.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

from sourceseek.studies.sec5 import get_figure

__all__ = ["figure_module", "run_figure"]


def figure_module(name: str) -> ModuleType:
    """The module of the figure `name` (a name of :data:`sourceseek.studies.sec5.FIGURES`)."""
    return importlib.import_module(f"{__name__}.{get_figure(name).script}")


def run_figure(name: str, out: str | Path, *, quick: bool = False) -> dict:
    """Regenerate the figure `name` into the folder `out`.

    Parameters
    ----------
    name : str
        A name of :data:`FIGURES`.
    out : path-like
        Folder for ``fig_<name>.png`` and ``fig_<name>.pdf`` (created).
    quick : bool
        Reduced run (fewer initial conditions, shorter horizons; the caption
        says so).

    Returns
    -------
    dict
        The script's JSON-ready results, with ``caption`` and ``files``.
    """
    return figure_module(name).run(quick=quick, out=Path(out))
