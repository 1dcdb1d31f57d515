"""The one way the toolkit writes a figure.

Every figure of the toolkit (report sections, analysis scripts, the CLI's
``--plot``) is a :class:`matplotlib.figure.Figure` made without pyplot and
written by :func:`save_figure` (into a folder, by name) or :func:`write_figure`
(to given paths). The policy:

* **Formats.** By name: ``NAME.png`` and ``NAME.pdf`` (:data:`FORMATS`; the
  Markdown report shows the PNG, the LaTeX report includes the PDF). To given
  paths: the format each suffix names (``.png``, ``.pdf``, ``.svg``).
* **Resolution.** PNG at :data:`DPI` dots per inch; PDF and SVG are vector.
* **Bounding box.** Tight, with a :data:`PAD_INCHES` margin: nothing drawn is
  clipped (a long axis label is kept whole) and the empty margin is cut, so at
  a given printed width (the report prints figures at about 0.8 of the text
  width) the text is as large as the figure's size allows. The layout inside
  the figure (``tight_layout``, font sizes) is the drawing function's.
* **Targets.** Before anything is rendered, every target is checked by
  :func:`sourceseek.core.outputs.check_output_files`: a file of another kind
  is refused unless ``force`` (the CLI's ``--force``). Each file is rendered in
  memory and written by :func:`sourceseek.core.outputs.atomic_write`, so a
  failed or interrupted save never leaves a half-written file.
* **No backend.** Nothing here (nor any figure function of the toolkit) goes
  through pyplot: no backend is chosen or needed, a notebook user's backend
  is left alone, a worker process needs no display, and there is no figure
  registered with pyplot to close.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import io
import os
from pathlib import Path

from sourceseek.core.errors import SourceseekError
from sourceseek.core.outputs import atomic_write, check_output_files

__all__ = ["DPI", "FORMATS", "PAD_INCHES", "figure_paths", "save_figure", "write_figure"]

#: The files a figure saved by name is written as, in this order.
FORMATS = ("png", "pdf")
#: Resolution of the PNG files [dots per inch].
DPI = 150
#: Margin kept around the tight bounding box [inches].
PAD_INCHES = 0.05


def figure_paths(folder: str | os.PathLike, name: str) -> list[Path]:
    """The files :func:`save_figure` writes for `name` in `folder` (one per :data:`FORMATS`)."""
    return [Path(folder) / f"{name}.{ext}" for ext in FORMATS]


def write_figure(fig, *paths: str | os.PathLike, force: bool = False) -> list[str]:
    """Write `fig` to each of `paths`, in the format each suffix names.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    *paths : path-like
        Target files; their folders must exist.
    force : bool
        Overwrite a file of another kind (the CLI's ``--force``).

    Returns
    -------
    list of str
        The paths written.

    Raises
    ------
    SourceseekError
        As :func:`~sourceseek.core.outputs.atomic_write`;
        :class:`~sourceseek.core.outputs.OutputExistsError` when a path holds a
        file of another kind (unless `force`), before anything is written.
    """
    check_output_files(paths, force=force)
    for path in paths:
        buf = io.BytesIO()
        fig.savefig(buf, format=Path(path).suffix.lstrip(".").lower(), dpi=DPI,
                    bbox_inches="tight", pad_inches=PAD_INCHES)
        atomic_write(path, buf.getvalue())
    return [str(p) for p in paths]


def save_figure(fig, folder: str | os.PathLike, name: str, *, force: bool = False) -> list[str]:
    """:func:`write_figure` to ``NAME.png`` and ``NAME.pdf`` in `folder` (created if missing).

    `name` is the file name without extension (the files are
    :func:`figure_paths`); returns the paths written. Raises as
    :func:`write_figure`, or a :class:`SourceseekError` when `folder` cannot be
    made.
    """
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SourceseekError(f"cannot create {folder}: {exc.strerror or exc}") from None
    return write_figure(fig, *figure_paths(folder, name), force=force)
