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
* **Print size.** The report prints a figure at :data:`PRINT_WIDTH_IN` (0.8 of
  its text width) or wider, at most :data:`PRINT_MAX_HEIGHT_IN` tall; before a
  figure is saved by name, every text in it that would print smaller than
  :data:`MIN_FONT_PT` is enlarged to that size and the layout redone
  (:func:`fit_text_to_print`).
* **No crowding.** At print size no panel's labels (tick labels, axis labels,
  title) may print over another panel's labels or plotting area, nor over the
  figure's own texts and legends (:func:`crowded_axes`); no axis' tick labels
  over each other (:func:`tick_collisions`); and no panel's plotting area may
  print smaller than :data:`MIN_PANEL_IN` (:func:`small_panels`). Where one
  would, :func:`fit_text_to_print` thins the ticks, widens the gaps between the
  panels or makes the figure taller (a bounded number of times); a figure still
  crowded after that is refused by :func:`save_figure`
  (:class:`CrowdedFigureError`), and each PNG it writes records the check
  (:data:`LAYOUT_KEY`).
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
import math
import os
from pathlib import Path
from typing import Any

from sourceseek.core.errors import SourceseekError
from sourceseek.core.outputs import atomic_write, check_output_files

__all__ = ["DPI", "FIGURE", "FORMATS", "LAYOUT_CHECKED", "LAYOUT_KEY", "MIN_FONT_PT",
           "MIN_PANEL_IN", "PAD_INCHES", "PRINT_MAX_HEIGHT_IN", "PRINT_WIDTH_IN",
           "CrowdedFigureError", "crowded_axes", "figure_paths", "fit_text_to_print",
           "layout_problems", "relayout", "save_figure", "small_panels", "tick_collisions",
           "write_figure"]

#: The files a figure saved by name is written as, in this order.
FORMATS = ("png", "pdf")
#: Resolution of the PNG files [dots per inch].
DPI = 150
#: Margin kept around the tight bounding box [inches].
PAD_INCHES = 0.05

#: The report's text width [inches]: A4 less two margins of 2.2 cm (the LaTeX preamble).
TEXT_WIDTH_IN = (21.0 - 2 * 2.2) / 2.54

#: The narrowest width at which the report prints a figure [inches].
PRINT_WIDTH_IN = 0.8 * TEXT_WIDTH_IN

#: The smallest text size a figure may have at print size [points].
MIN_FONT_PT = 8.0


#: The tallest a figure prints [inches]: half the text height (A4 less two margins of 2.2 cm).
PRINT_MAX_HEIGHT_IN = 0.5 * (29.7 - 2 * 2.2) / 2.54

#: The size of a sub- or superscript relative to its text (matplotlib's mathtext).
SCRIPT_SHRINK = 0.7


def _has_scripts(text: str) -> bool:
    return text.count("$") >= 2 and ("^" in text or "_" in text)


def _wrap_wide_titles(fig) -> bool:
    """Break the lines of titles and axis labels longer than their panel's side; True if any.

    Titles and x labels are measured against the panel's width, y labels against its
    height: the larger of the axes' and of its grid cell's (a panel of fixed aspect may
    be narrower than its cell; its title may take the cell's width). Each line of a text
    is wrapped on its own (a title of two lines keeps its break), at spaces only (a name
    is not cut); a line with mathtext is left whole.
    """
    import textwrap

    renderer = fig.canvas.get_renderer() if hasattr(fig.canvas, "get_renderer") else None
    changed = False
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        box = ax.get_window_extent(renderer)
        side_w, side_h = box.width, box.height
        spec = ax.get_subplotspec()
        if spec is not None:
            cell = spec.get_position(fig)
            side_w = max(side_w, cell.width * fig.bbox.width)
            side_h = max(side_h, cell.height * fig.bbox.height)
        for t, width in ((ax.title, side_w), (ax._left_title, side_w),
                         (ax._right_title, side_w), (ax.xaxis.label, side_w),
                         (ax.yaxis.label, side_h)):
            text = t.get_text()
            if not text.strip() or not t.get_visible():
                continue
            ext = t.get_window_extent(renderer)
            tw = ext.height if t is ax.yaxis.label else ext.width
            if tw <= width * 1.02:
                continue
            lines = text.split("\n")
            longest = max(len(line) for line in lines)
            per_line = max(10, int(longest * width / tw * 0.95))
            new = "\n".join(
                part for line in lines
                for part in (textwrap.wrap(line, per_line, break_long_words=False,
                                           break_on_hyphens=False)
                             if len(line) > per_line and "$" not in line else [line]))
            if new != text:
                t.set_text(new)
                changed = True
    return changed


def fit_text_to_print(fig, width_in: float = PRINT_WIDTH_IN, min_pt: float = MIN_FONT_PT,
                      max_height_in: float = PRINT_MAX_HEIGHT_IN) -> float:
    """Make `fig` its print size, every text in it at least `min_pt` and no panel crowded.

    The report prints a figure at `width_in`, or smaller where it would be
    taller than `max_height_in`. A figure larger than that is first scaled
    down to it (its canvas, not its text: axes shrink, text keeps its size in
    points), then every text below `min_pt` is set to it (a text with sub- or
    superscripts so that its scripts, at :data:`SCRIPT_SHRINK` of its size,
    reach it), titles wider than their axes are broken into lines, and the
    layout is redone at the new size (:func:`relayout`: the drawing's layout
    engine, or ``tight_layout`` around its figure legends). Then, a bounded
    number of times, each followed by a new layout: an axis whose tick labels
    print over each other (:func:`tick_collisions`) gets fewer or shorter ones
    (:func:`_thin_ticks`); where a panel's labels print over a neighbour
    (:func:`crowded_axes`), the gaps between the panels are widened by the
    overlap, in the direction the two panels neighbour each other; a panel whose
    plotting area would print less than :data:`MIN_PANEL_IN` tall makes the
    figure taller, up to `max_height_in` (:func:`small_panels`). The printed size
    is measured on the tight bounding box the saved file will have.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (modified in place).
    width_in, max_height_in : float
        Printed width and largest printed height [inches].
    min_pt : float
        Smallest printed text size [points].

    Returns
    -------
    float
        The smallest printed text size after the change [points], scripts included
        (``inf`` for a figure without text). What is still wrong is
        :func:`layout_problems`'s answer afterwards (:func:`save_figure` refuses a
        figure with any).
    """
    from matplotlib.text import Text

    w, h = fig.get_size_inches()
    shrink = min(width_in / w, max_height_in / h)
    if shrink < 1.0:
        fig.set_size_inches(w * shrink, h * shrink)

    def texts():
        return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]

    def factor(t):
        return SCRIPT_SHRINK if _has_scripts(t.get_text()) else 1.0

    gap = [0.0, 0.0, 0.0, 0.0]  # extra gaps: columns, rows, bottom and top bands [points]
    last_need: tuple[float, ...] = ()
    smallest = float("inf")
    relayout(fig)  # the drawing's layout was made for its own size
    for step in range(_FIT_STEPS + 1):
        fig.draw_without_rendering()
        box = fig.get_tightbbox()
        scale = min(width_in / (box.width + 2 * PAD_INCHES),
                    max_height_in / (box.height + 2 * PAD_INCHES))
        ts = texts()
        smallest = min((t.get_fontsize() * scale * factor(t) for t in ts), default=smallest)
        if step == _FIT_STEPS:
            break
        if smallest < min_pt:
            target = min_pt / min(scale, 1.0)
            for t in ts:
                if t.get_fontsize() * factor(t) < target:
                    t.set_fontsize(target / factor(t) * 1.02)
            fig.draw_without_rendering()
            _wrap_wide_titles(fig)
        # the checks below read the layout drawn at the top of this round (unchanged
        # until one of them changes something)
        elif not _wrap_wide_titles(fig) and not _thin_ticks(fig, draw=False):  # first:
            need = _separation_needed(fig, draw=False)        # they may clear an overlap
            if any(need):
                if need == last_need:  # the layout could not make the gap: no use again
                    break
                last_need = need
                gap = [g + n for g, n in zip(gap, need, strict=True)]
            elif not _grow_for_small_panels(fig, max_height_in, draw=False):
                break
        relayout(fig, extra_w_pt=gap[0], extra_h_pt=gap[1], extra_bottom_pt=gap[2],
                 extra_top_pt=gap[3])
    return smallest


#: Rounds of changes (fonts, line breaks, ticks, gaps, height) :func:`fit_text_to_print`
#: makes at most.
_FIT_STEPS = 12

#: Margin added to a measured overlap when a gap is widened [points].
_GAP_MARGIN_PT = 2.0

#: The smallest a panel's plotting area may print, either side [inches]: room for three
#: tick labels of :data:`MIN_FONT_PT` and the data between them.
MIN_PANEL_IN = 0.5


def _panels(fig) -> list[tuple[int, Any]]:
    """The visible axes of `fig` that plot data: not colour bars, not axes turned off."""
    return [(k, ax) for k, ax in enumerate(fig.axes)
            if ax.get_visible() and ax.axison and getattr(ax, "_colorbar", None) is None]


def small_panels(fig, min_in: float = MIN_PANEL_IN, *,
                 draw: bool = True) -> list[tuple[int, float, float]]:
    """The panels of `fig` whose plotting area is narrower or shorter than `min_in`.

    Colour bars and axes turned off are left out. `draw`: lay the figure out first
    (False: it was drawn since its last change).

    Returns
    -------
    list of (int, float, float)
        ``(k, width, height)``: the index in ``fig.axes`` and the printed size [inches].
    """
    if draw:
        fig.draw_without_rendering()
    out = []
    for k, ax in _panels(fig):
        box = ax.get_window_extent()
        w, h = box.width / fig.dpi, box.height / fig.dpi
        if min(w, h) < min_in:
            out.append((k, float(w), float(h)))
    return out


def _grow_for_small_panels(fig, max_height_in: float, *, draw: bool = True) -> bool:
    """Make `fig` taller by what its shortest panel lacks (up to `max_height_in`); True if so.

    Only a panel that is short, not narrow, gains from height (a panel of fixed aspect
    that is as tall as its cell allows gains width with it).
    """
    short = [h for _, w, h in small_panels(fig, draw=draw) if h <= w * 1.01]
    w_in, h_in = fig.get_size_inches()
    if not short or h_in >= max_height_in - 1e-6:
        return False
    rows = max((ax.get_subplotspec().get_gridspec().nrows for _, ax in _panels(fig)
                if ax.get_subplotspec() is not None), default=1)
    fig.set_size_inches(w_in, min(max_height_in, h_in + rows * (MIN_PANEL_IN - min(short))
                                  + 0.05))
    return True


def _drawn_ticklabels(axis, *, minor: bool) -> list:
    """The tick labels `axis` draws: at ticks inside its view, visible and not empty.

    The major ones, and with `minor` the minor ones too.
    """
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * max(1.0, abs(hi - lo))
    out = []
    for m in ((False, True) if minor else (False,)):
        locs = axis.get_minorticklocs() if m else axis.get_majorticklocs()
        out += [t for t, x in zip(axis.get_ticklabels(minor=m), locs, strict=False)
                if lo - tol <= x <= hi + tol and t.get_visible() and t.get_text().strip()]
    return out


def _tick_boxes(axis) -> list:
    """Window boxes of the tick labels `axis` draws (major and minor, in the view)."""
    return [t.get_window_extent() for t in _drawn_ticklabels(axis, minor=True)]


def tick_collisions(fig, *, draw: bool = True) -> list[tuple[int, str, int]]:
    """The axes of `fig` whose tick labels print over each other (one axis at a time).

    `draw`: lay the figure out first (False: it was drawn since its last change).

    Returns
    -------
    list of (int, str, int)
        ``(k, "x" or "y", n)``: the index in ``fig.axes``, the axis and the number of
        overlapping pairs of its tick labels (more than a pixel both ways).
    """
    if draw:
        fig.draw_without_rendering()
    out = []
    for k, ax in enumerate(fig.axes):
        if not ax.get_visible():
            continue
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            boxes = _tick_boxes(axis)
            n = sum(min(a.x1, b.x1) - max(a.x0, b.x0) > 1.0
                    and min(a.y1, b.y1) - max(a.y0, b.y0) > 1.0
                    for i, a in enumerate(boxes) for b in boxes[i + 1:])
            if n:
                out.append((k, name, int(n)))
    return out


def _thin_ticks(fig, *, draw: bool = True) -> bool:
    """Give each axis of :func:`tick_collisions` fewer or shorter tick labels; True if any.

    One step per call and axis, the mildest first: a log axis labelled in powers of
    ten gets plain numbers (:class:`sourceseek.report.plots.PlainLogFormatter`), then
    its minor labels only at 2 and 5 times a power of ten, then none where two major
    labels show; a linear axis with matplotlib's automatic ticks gets fewer of them
    (at least two, which still give its scale). Ticks placed by the drawing
    (categories, fixed values) are left as they are.
    """
    from matplotlib.ticker import (
        AutoLocator,
        FuncFormatter,
        LogFormatterSciNotation,
        MaxNLocator,
        NullFormatter,
    )

    from sourceseek.report.plots import PlainLogFormatter

    def two_five(x, _pos=None) -> str:
        m = x / 10.0 ** math.floor(math.log10(x) + 1e-9) if x > 0 else 0.0
        return f"{x:g}" if round(m, 6) in (2.0, 5.0) else ""

    changed = False
    for k, name, _ in tick_collisions(fig, draw=draw):
        ax = fig.axes[k]
        axis = ax.xaxis if name == "x" else ax.yaxis
        if axis.get_scale() == "log":
            major, minor = axis.get_major_formatter(), axis.get_minor_formatter()
            if isinstance(major, LogFormatterSciNotation):
                axis.set_major_formatter(PlainLogFormatter())
                axis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False))
            elif not isinstance(minor, (FuncFormatter, NullFormatter)):
                axis.set_minor_formatter(FuncFormatter(two_five))
            elif isinstance(minor, FuncFormatter) and len(
                    [x for x in axis.get_majorticklocs()
                     if min(axis.get_view_interval()) <= x <= max(axis.get_view_interval())]) >= 2:
                axis.set_minor_formatter(NullFormatter())
            else:
                continue
            changed = True
        elif isinstance(axis.get_major_locator(), (AutoLocator, MaxNLocator)):
            lo, hi = sorted(axis.get_view_interval())
            n = len(_tick_boxes(axis))
            for nbins in range(n - 1, 0, -1):  # the most ticks that are fewer, and two
                fewer = MaxNLocator(nbins=nbins)
                shown = [x for x in fewer.tick_values(lo, hi) if lo <= x <= hi]
                if 2 <= len(shown) < n:
                    axis.set_major_locator(fewer)
                    changed = True
                    break
    return changed


def layout_problems(fig, *, draw: bool = True) -> list[str]:
    """What in `fig`, as laid out now, does not print well: one line each.

    Panels printing over each other (:func:`crowded_axes`), tick labels printing
    over each other (:func:`tick_collisions`) and panels smaller than
    :data:`MIN_PANEL_IN` (:func:`small_panels`); empty when none. `draw`: lay the
    figure out first, once for the three checks (False: it was drawn since its
    last change, as :func:`fit_text_to_print` leaves it).
    """
    if draw:
        fig.draw_without_rendering()
    out = [f"{_panel_name(fig, i)} and {_panel_name(fig, j)} print over each other "
           f"({n} overlaps)" for i, j, n in crowded_axes(fig, draw=False)]
    out += [f"the {name} tick labels of {_panel_name(fig, k)} print over each other "
            f"({n} overlaps)" for k, name, n in tick_collisions(fig, draw=False)]
    out += [f"{_panel_name(fig, k)} prints {w:.2f} x {h:.2f} in"
            for k, w, h in small_panels(fig, draw=False)]
    return out


def _legend_rect(fig, extra_bottom_pt: float = 0.0,
                 extra_top_pt: float = 0.0) -> tuple[float, float, float, float]:
    """The part of `fig` left to its panels: all but the figure legends at its bottom or top.

    In figure coordinates ``(left, bottom, right, top)``; a legend in the lower half
    keeps the band below its top edge, one in the upper half the band above its lower
    edge; the bands are then widened by the extras [points].
    """
    height_pt = fig.get_size_inches()[1] * 72.0
    bottom, top = extra_bottom_pt / height_pt, 1.0 - extra_top_pt / height_pt
    if not fig.legends:
        return (0.0, min(0.6, bottom), 1.0, max(0.4, top))
    fig.draw_without_rendering()
    inv = fig.transFigure.inverted()
    pad = 2.0 / height_pt
    for leg in fig.legends:
        if not leg.get_visible():
            continue
        bb = leg.get_window_extent().transformed(inv)
        if bb.y1 <= 0.5:
            bottom = max(bottom, bb.y1 + pad + extra_bottom_pt / height_pt)
        elif bb.y0 >= 0.5:
            top = min(top, bb.y0 - pad - extra_top_pt / height_pt)
    return (0.0, min(0.6, bottom), 1.0, max(0.4, top))


def relayout(fig, *, extra_w_pt: float = 0.0, extra_h_pt: float = 0.0,
             extra_bottom_pt: float = 0.0, extra_top_pt: float = 0.0) -> None:
    """Redo the layout of `fig` at its present size, with gaps wider by the extras.

    A figure laid out by a constrained layout engine keeps it, its paddings
    increased by the extras; any other figure is laid out by ``tight_layout``
    (its default padding plus the extras between columns and between rows), in
    the figure less the bands its figure legends take (:func:`_legend_rect`),
    so that a legend a drawing put below its panels stays clear of them. A fixed
    aspect's widened data limits are widened afresh (not on top of the last
    layout's).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (modified in place).
    extra_w_pt, extra_h_pt : float
        Extra gap between neighbouring columns and rows of panels [points].
    extra_bottom_pt, extra_top_pt : float
        Extra band kept free of panels at the bottom and the top [points] (for
        the figure's own texts and legends).
    """
    import warnings

    from matplotlib import rcParams
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    for ax in fig.axes:  # limits widened to an aspect are widened afresh, not again
        if ax.get_adjustable() == "datalim" and ax.get_aspect() != "auto":
            ax.autoscale_view()
    engine = fig.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):
        base = getattr(fig, "_sourceseek_pads", None)
        if base is None:
            base = {k: engine.get()[k] for k in ("w_pad", "h_pad")}
            fig._sourceseek_pads = base
        height_pt = fig.get_size_inches()[1] * 72.0
        engine.set(w_pad=base["w_pad"] + extra_w_pt / 72.0,
                   h_pad=base["h_pad"] + extra_h_pt / 72.0,
                   rect=(0.0, min(0.6, extra_bottom_pt / height_pt), 1.0,
                         max(0.4, 1.0 - extra_top_pt / height_pt)))
        return
    font = float(rcParams["font.size"])
    pad = 1.08  # tight_layout's default [font sizes]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # axes tight_layout cannot place
        try:
            fig.tight_layout(rect=_legend_rect(fig, extra_bottom_pt, extra_top_pt), pad=pad,
                             w_pad=pad + extra_w_pt / font, h_pad=pad + extra_h_pt / font)
        except (ValueError, RuntimeError):  # pragma: no cover - a layout it refuses
            pass


#: The index :func:`crowded_axes` gives the figure's own texts and legends (its suptitle).
FIGURE = -1


def _figure_boxes(fig) -> list:
    """Window boxes of the figure's own visible texts (a suptitle) and legends."""
    texts = [t for t in fig.texts if t.get_visible() and t.get_text().strip()]
    return [a.get_window_extent() for a in [*texts, *fig.legends] if a.get_visible()]


def _overlaps(fig, *, draw: bool = True) -> list[tuple[int, int, float, float, float]]:
    """Every overlap that makes two panels of `fig` crowded, as laid out now.

    Returns
    -------
    list of (int, int, float, float, float)
        ``(i, j, dx, dy, y)``: the indices of the two axes in ``fig.axes`` (i < j; i is
        :data:`FIGURE` for the figure's own texts and legends), the extent of one
        overlap of a label of one with a label or the plotting area of the other
        [pixels], across and up the figure, and the height of its centre [fraction of
        the figure's height].
    """
    if draw:
        fig.draw_without_rendering()
    axes = [(k, ax) for k, ax in enumerate(fig.axes) if ax.get_visible()]
    labels = {k: _label_boxes(ax) for k, ax in axes}
    area = {k: ax.get_window_extent() for k, ax in axes}
    pos = {k: ax.get_position() for k, ax in axes}
    own = _figure_boxes(fig)

    def inside(a, b) -> bool:
        return (a.x0 >= b.x0 - 1e-9 and a.x1 <= b.x1 + 1e-9 and a.y0 >= b.y0 - 1e-9
                and a.y1 <= b.y1 + 1e-9)

    height = fig.bbox.height

    def overlap(a, b) -> tuple[float, float, float] | None:  # over a pixel both ways
        lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
        dx = min(a.x1, b.x1) - max(a.x0, b.x0)
        dy = hi - lo
        return (float(dx), float(dy), float((lo + hi) / 2 / height)) if (
            dx > 1.0 and dy > 1.0) else None

    out = []
    for n, (i, _) in enumerate(axes):
        for j, _ in axes[n + 1:]:
            if inside(pos[i], pos[j]) or inside(pos[j], pos[i]):
                continue
            pairs = [(a, b) for a in labels[i] for b in [*labels[j], area[j]]]
            pairs += [(a, area[i]) for a in labels[j]]
            out += [(i, j, *o) for a, b in pairs if (o := overlap(a, b)) is not None]
    for j, _ in axes:
        out += [(FIGURE, j, *o) for a in own for b in [*labels[j], area[j]]
                if (o := overlap(a, b)) is not None]
    return out


def _separation_needed(fig, *, draw: bool = True) -> tuple[float, float, float, float]:
    """How much wider the gaps of `fig` must be [points]: (columns, rows, bottom, top).

    For each overlap of :func:`_overlaps`: panels side by side (their heights
    overlap) need the gap between columns widened by the overlap's width,
    panels one above the other the gap between rows by its height, panels that
    touch only at a corner the one of the two that needs less. A panel under a
    figure text or legend in the upper half of the figure needs the band kept
    free at the top widened by the overlap's height; in the lower half, the band
    at the bottom. Each need gets :data:`_GAP_MARGIN_PT`.
    """
    to_pt = 72.0 / fig.dpi
    need = [0.0, 0.0, 0.0, 0.0]

    def more(k, px):
        need[k] = max(need[k], px * to_pt + _GAP_MARGIN_PT)

    for i, j, dx, dy, y in _overlaps(fig, draw=draw):
        if i == FIGURE:
            more(3 if y > 0.5 else 2, dy)
            continue
        a, b = fig.axes[i].get_position(), fig.axes[j].get_position()
        side = min(a.y1, b.y1) > max(a.y0, b.y0)
        stacked = min(a.x1, b.x1) > max(a.x0, b.x0)
        if side or (not stacked and dx <= dy):
            more(0, dx)
        else:
            more(1, dy)
    return need[0], need[1], need[2], need[3]


def figure_paths(folder: str | os.PathLike, name: str) -> list[Path]:
    """The files :func:`save_figure` writes for `name` in `folder` (one per :data:`FORMATS`)."""
    return [Path(folder) / f"{name}.{ext}" for ext in FORMATS]


class CrowdedFigureError(SourceseekError):
    """A figure still crowded after :func:`fit_text_to_print` (:func:`layout_problems`)."""


#: The PNG text entry :func:`save_figure` writes: its figure passed the crowding check.
LAYOUT_KEY = "sourceseek-layout"
#: Its value.
LAYOUT_CHECKED = "fitted to print size; nothing crowded (figsave.layout_problems)"


def _panel_name(fig, k: int) -> str:
    if k == FIGURE:
        return "the figure's own texts and legends"
    ax = fig.axes[k]
    what = (ax.get_title() or ax.get_ylabel() or ax.get_xlabel() or "no title").replace("\n", " ")
    return f"panel {k} ({what[:40]})"


def write_figure(fig, *paths: str | os.PathLike, force: bool = False,
                 png_text: dict[str, str] | None = None, _drawn: bool = False) -> list[str]:
    """Write `fig` to each of `paths`, in the format each suffix names.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    *paths : path-like
        Target files; their folders must exist.
    force : bool
        Overwrite a file of another kind (the CLI's ``--force``).
    png_text : dict of str to str, optional
        Text entries written into each PNG file (its metadata).
    _drawn : bool
        Internal (:func:`save_figure`): the figure was drawn since its last change, so
        its layout is not drawn once more before its tight box is measured.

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
    # the tight box, measured once for every format (bbox_inches="tight" would draw the
    # figure once more per format to measure it)
    if not _drawn:
        fig.draw_without_rendering()  # the layout as it will print (its engine run once)
    bbox = fig.get_tightbbox().padded(PAD_INCHES)
    # with the layout made, the engine is set aside while the files are written: savefig
    # would otherwise draw the figure once more per format before drawing it for real
    engine = fig.get_layout_engine()
    fig.set_layout_engine(None)
    try:
        for path in paths:
            buf = io.BytesIO()
            fmt = Path(path).suffix.lstrip(".").lower()
            extra = {"metadata": dict(png_text)} if png_text and fmt == "png" else {}
            fig.savefig(buf, format=fmt, dpi=DPI, bbox_inches=bbox, **extra)
            atomic_write(path, buf.getvalue())
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
    return [str(p) for p in paths]


def save_figure(fig, folder: str | os.PathLike, name: str, *, force: bool = False) -> list[str]:
    """:func:`write_figure` to ``NAME.png`` and ``NAME.pdf`` in `folder` (created if missing).

    `name` is the file name without extension (the files are
    :func:`figure_paths`); the figure is first made its print size with its text
    legible and its panels apart (:func:`fit_text_to_print`), and refused if
    anything still prints over something else or a panel is too small
    (:func:`layout_problems`). The PNG records that the check passed (its text
    entry :data:`LAYOUT_KEY`). Returns the paths written.

    Raises
    ------
    CrowdedFigureError
        When panels are still crowded at print size, naming the figure and the
        panels; nothing is written.
    SourceseekError
        As :func:`write_figure`, or when `folder` cannot be made.
    """
    fit_text_to_print(fig)
    problems = layout_problems(fig, draw=False)  # the fit ends on a drawn, checked layout
    if problems:
        raise CrowdedFigureError(f"figure {name!r} is crowded at print size: "
                                 + "; ".join(problems))
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SourceseekError(f"cannot create {folder}: {exc.strerror or exc}") from None
    return write_figure(fig, *figure_paths(folder, name), force=force,
                        png_text={LAYOUT_KEY: LAYOUT_CHECKED}, _drawn=True)


def _label_boxes(ax) -> list:
    """Window boxes of the visible, non-empty texts that label `ax` (ticks, labels, title)."""
    from matplotlib.text import Text

    texts = [*_drawn_ticklabels(ax.xaxis, minor=False), *_drawn_ticklabels(ax.yaxis, minor=False),
             ax.xaxis.label, ax.yaxis.label, ax.title, ax._left_title, ax._right_title]
    return [t.get_window_extent() for t in texts
            if isinstance(t, Text) and t.get_visible() and t.get_text().strip()]


def crowded_axes(fig, *, draw: bool = True) -> list[tuple[int, int, int]]:
    """The pairs of panels of `fig` that print over each other, as laid out now.

    A pair is crowded when a label of one (a tick label, an axis label or the title)
    overlaps a label of the other or the other's plotting area. The figure's own texts
    (a suptitle) and legends count as one more panel, :data:`FIGURE`, with labels and no
    plotting area. Twin axes (the same position) and insets (a position inside
    another's) are left out: they overlap by design.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    draw : bool
        Lay the figure out first (default); False where it was drawn since its last
        change.

    Returns
    -------
    list of (int, int, int)
        ``(i, j, n)``: the indices of the two axes in ``fig.axes`` (``i`` is
        :data:`FIGURE` for the figure's texts and legends) and the number of
        overlapping (label, label or area) pairs, worst first.
    """
    counts: dict[tuple[int, int], int] = {}
    for i, j, *_ in _overlaps(fig, draw=draw):
        counts[i, j] = counts.get((i, j), 0) + 1
    return sorted(((i, j, n) for (i, j), n in counts.items()), key=lambda x: -x[2])
