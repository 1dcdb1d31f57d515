"""One figure saver, no backend chosen by the library (issue 14).

* No module of the library calls ``matplotlib.use`` or draws through pyplot:
  importing the report, the CLI and the figure functions, drawing and saving a
  figure leaves a user's backend as it was and never loads one.
* :mod:`sourceseek.report.figsave` writes each format its policy names, refuses
  a file of another kind unless forced, and leaves no temporary file behind.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from sourceseek.core.outputs import OutputExistsError
from sourceseek.report import figsave

PKG = Path(__file__).resolve().parent.parent / "src" / "sourceseek"


def _figure():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("a long label that must not be clipped by the bounding box [m]")
    return fig


def test_the_library_never_chooses_a_backend_nor_uses_pyplot():
    needles = ("matplotlib.use(", "import matplotlib.pyplot", "from matplotlib import pyplot")
    found = [(f.relative_to(PKG), n) for f in PKG.rglob("*.py") for n in needles
             if n in f.read_text()]
    assert found == []


def test_a_users_backend_is_left_alone(tmp_path):
    code = (
        "import matplotlib\n"
        "import sourceseek.cli.simulate, sourceseek.report.figures, sourceseek.report.plots\n"
        "import sourceseek.studies.lab\n"
        "from sourceseek.report.build import section_modules\n"
        "section_modules()\n"
        "from matplotlib.figure import Figure\n"
        "from sourceseek.report.figsave import save_figure\n"
        "fig = Figure(); fig.subplots().plot([0, 1])\n"
        "save_figure(fig, sys.argv[1], 'probe')\n"
        "print(matplotlib.rcParams['backend'])\n")
    env = dict(os.environ, MPLBACKEND="module://no_such_backend_of_the_user")
    r = subprocess.run([sys.executable, "-c", "import sys\n" + code, str(tmp_path)],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == "module://no_such_backend_of_the_user"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["probe.pdf", "probe.png"]


def test_save_figure_writes_the_policys_formats(tmp_path):
    paths = figsave.save_figure(_figure(), tmp_path / "new" / "dir", "fig")
    assert [Path(p).name for p in paths] == [f"fig.{e}" for e in figsave.FORMATS]
    png, pdf = (Path(p).read_bytes() for p in paths)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and pdf.startswith(b"%PDF-")
    assert sorted(p.name for p in (tmp_path / "new" / "dir").iterdir()) == ["fig.pdf", "fig.png"]


def test_write_figure_refuses_a_file_of_another_kind_unless_forced(tmp_path):
    target = tmp_path / "mine.png"
    target.write_text("my notes\n")
    with pytest.raises(OutputExistsError):
        figsave.write_figure(_figure(), tmp_path / "ok.svg", target)
    assert target.read_text() == "my notes\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.png"]  # nothing written
    figsave.write_figure(_figure(), tmp_path / "ok.svg", target, force=True)
    assert target.read_bytes().startswith(b"\x89PNG")
    assert b"<svg" in (tmp_path / "ok.svg").read_bytes()[:2000]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.png", "ok.svg"]  # no temp file


def test_crowded_axes_finds_labels_printed_over_a_neighbour():
    from matplotlib.figure import Figure

    from sourceseek.report.figsave import crowded_axes

    fig = Figure(figsize=(4, 2))
    a, b = fig.subplots(1, 2)
    for ax in (a, b):
        ax.set_ylabel("a long label that reaches far", fontsize=8)
    fig.subplots_adjust(wspace=0.0)  # b's label prints inside a
    assert crowded_axes(fig)[0][:2] == (0, 1)
    fig.subplots_adjust(wspace=0.9)
    assert crowded_axes(fig) == []
    twin = Figure(figsize=(4, 2))
    ax = twin.subplots()
    ax.twinx().set_ylabel("right", fontsize=8)  # a twin shares the position: by design
    assert crowded_axes(twin) == []


def _crowded_maps():
    """Two equal-aspect maps with colour bars, laid out for a wide page (the fan field's maps
    as they were): shrunk to print width, each map's labels print over its neighbours."""
    import numpy as np
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.4))
    g = np.linspace(-3, 3, 41)
    z1, z2 = np.meshgrid(g, g)
    for ax in fig.subplots(1, 2):
        cs = ax.contourf(z1, z2, np.hypot(z1, z2), levels=30)
        fig.colorbar(cs, ax=ax, label="a colour bar's label [unit]")
        ax.set_aspect("equal")
        ax.set(xlabel="z1 [m]", ylabel="z2 [m]", title="a title of some length")
    fig.tight_layout()
    return fig


def _shrunk(fig):
    w, h = fig.get_size_inches()
    s = min(figsave.PRINT_WIDTH_IN / w, figsave.PRINT_MAX_HEIGHT_IN / h)
    fig.set_size_inches(w * s, h * s)
    return fig


def test_a_layout_redone_at_print_size_alone_leaves_the_maps_crowded():
    """The case the widening is for: tight_layout after the shrink is not enough."""
    fig = _shrunk(_crowded_maps())
    assert figsave.crowded_axes(fig)
    figsave.relayout(fig)
    assert figsave.crowded_axes(fig)


def test_fit_text_to_print_leaves_no_panel_crowded():
    fig = _crowded_maps()
    smallest = figsave.fit_text_to_print(fig)
    assert figsave.crowded_axes(fig) == []
    assert smallest >= figsave.MIN_FONT_PT
    assert fig.get_size_inches()[0] <= figsave.PRINT_WIDTH_IN + 1e-9


def _panels(rows, cols):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 2.5) if rows == 1 else (2.5, 5))
    for ax in fig.subplots(rows, cols).flat:
        ax.plot([0, 1000], [0, 1000])
        ax.set(xlabel="t [s]", ylabel="z2 [m]", title="a title")
    return fig


def _gap_pt(fig, rows):
    """The gap between the two panels [points]."""
    a, b = (ax.get_position() for ax in fig.axes)
    if rows == 1:
        return (b.x0 - a.x1) * fig.get_size_inches()[0] * 72
    return (a.y0 - b.y1) * fig.get_size_inches()[1] * 72


@pytest.mark.parametrize("rows, cols", [(1, 2), (2, 1)])
def test_the_gap_an_overlap_needs_is_measured_and_made(rows, cols):
    """Panels pushed together by hand: the overlap is measured in the direction the panels
    neighbour each other, and a layout with that much more gap there clears it."""
    fig = _panels(rows, cols)
    fig.subplots_adjust(wspace=0.0, hspace=0.0)
    assert figsave.crowded_axes(fig)
    need = figsave._separation_needed(fig)
    across = 0 if rows == 1 else 1
    assert need[across] > 10.0 and need[1 - across] == 0.0 and need[2:] == (0.0, 0.0)
    figsave.relayout(fig, extra_w_pt=need[0], extra_h_pt=need[1])
    assert figsave.crowded_axes(fig) == []
    plain = _panels(rows, cols)
    figsave.relayout(plain)
    assert _gap_pt(fig, rows) - _gap_pt(plain, rows) == pytest.approx(need[across], abs=1.0)


def test_save_figure_writes_a_fixed_figure_and_records_the_check(tmp_path):
    from PIL import Image

    paths = figsave.save_figure(_crowded_maps(), tmp_path, "maps")
    with Image.open(paths[0]) as im:
        assert im.text[figsave.LAYOUT_KEY] == figsave.LAYOUT_CHECKED


def test_a_figure_legend_below_the_panels_stays_clear_of_them():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 5))
    axes = fig.subplots(2, 2)
    for k, ax in enumerate(axes.flat):
        ax.plot([0, 1], [0, k], label=f"a reading with a long name {k}")
        ax.set(xlabel="t [s]", ylabel="z1 [m]", title=f"panel {k}")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=2)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    figsave.fit_text_to_print(fig)
    assert figsave.crowded_axes(fig) == []
    legend = fig.legends[0].get_window_extent()
    assert all(ax.get_tightbbox().y0 >= legend.y1 - 1.0 for ax in fig.axes)


def test_crowded_axes_counts_the_figures_own_texts():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    ax = fig.subplots()
    ax.set_title("a title")
    fig.subplots_adjust(top=0.98)
    fig.suptitle("a suptitle over the panel's title")
    assert (figsave.FIGURE, 0) in [c[:2] for c in figsave.crowded_axes(fig)]
    figsave.fit_text_to_print(fig)
    assert figsave.crowded_axes(fig) == []


def test_save_figure_refuses_a_figure_it_cannot_uncrowd(tmp_path):
    """Two panels placed by hand over each other: no layout moves them, nothing is written."""
    from matplotlib.figure import Figure

    from sourceseek.core.errors import SourceseekError

    fig = Figure(figsize=(4, 3))
    a = fig.add_axes((0.15, 0.15, 0.5, 0.7))
    b = fig.add_axes((0.5, 0.15, 0.45, 0.7))
    a.set_title("left")
    b.set_ylabel("the right one's label")
    with pytest.raises(figsave.CrowdedFigureError, match="'hand'.*panel 0 .left.*panel 1"):
        figsave.save_figure(fig, tmp_path / "out", "hand")
    assert issubclass(figsave.CrowdedFigureError, SourceseekError)
    assert not (tmp_path / "out").exists()


def test_every_figure_of_the_report_goes_through_save_figure():
    """save_figure refuses a crowded figure, so the quick report the test suite builds
    (tests/test_report.py) fails on one; this holds only if nothing but the command line's
    ``--plot`` (written as drawn, by write_figure) writes a figure another way."""
    found = [f.relative_to(PKG) for f in PKG.rglob("*.py")
             if f.name != "figsave.py" and "cli" not in f.relative_to(PKG).parts
             and (".savefig(" in f.read_text() or "write_figure(" in f.read_text())]
    assert found == []


def test_tick_labels_printing_over_each_other_are_thinned():
    """A log axis of powers of ten, over a decade, in a narrow panel: the minor labels
    (2 x 10^-1, 3 x 10^-1, ...) print over each other until made plain and fewer."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.2, 2.0))
    ax = fig.subplots()
    ax.semilogx([0.2, 0.6, 1.0, 1.5, 2.0], [40, 13, 9, 8, 7], "o-")
    ax.set(xlabel="omega0 [rad/s]", ylabel="T_s [s]")
    fig.tight_layout()
    assert figsave.tick_collisions(fig)
    figsave.fit_text_to_print(fig)
    assert figsave.tick_collisions(fig) == []
    shown = [t.get_text() for t in ax.get_xticklabels(minor=True) if t.get_text()]
    assert shown and all("$" not in s for s in shown)  # plain numbers, still labelled
    assert figsave.layout_problems(fig) == []


def test_a_linear_axis_keeps_at_least_two_tick_labels():
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(1.5, 2.0))
    ax = fig.subplots()
    ax.plot([-2.3, 1.1], [0, 1])
    ax.xaxis.set_major_locator(MaxNLocator(nbins=12))  # more than the axis has room for
    assert "x" in [c[1] for c in figsave.tick_collisions(fig)]
    steps = 0
    while figsave._thin_ticks(fig):
        steps += 1
        assert steps < 20
    assert figsave.tick_collisions(fig) == []
    assert len(figsave._tick_boxes(ax.xaxis)) >= 2


def test_a_figure_too_short_for_its_panels_is_made_taller():
    """Four square maps in a row drawn for a wide page: at print width their titles and
    labels leave no height to the maps unless the figure grows."""
    from matplotlib.figure import Figure

    def maps():
        fig = Figure(figsize=(13.2, 3.4))
        for ax in fig.subplots(1, 4):
            ax.plot([-1, 1], [-1, 1])
            ax.set(xlim=(-1, 1), ylim=(-1, 1), aspect="equal", xlabel="z1 [m]",
                   ylabel="z2 [m]")
            ax.set_title("a title in lines (region -5..5)", fontsize=8)
        fig.tight_layout()
        return fig

    h = figsave.PRINT_WIDTH_IN / 13.2 * 3.4
    fig = maps()
    figsave.fit_text_to_print(fig)
    assert figsave.small_panels(fig) == []
    assert h + 0.1 < fig.get_size_inches()[1] <= figsave.PRINT_MAX_HEIGHT_IN
    assert figsave.layout_problems(fig) == []
    fig = _shrunk(maps())  # without the growth: maps a few hundredths of an inch wide
    figsave.relayout(fig)
    figsave._wrap_wide_titles(fig)
    figsave.relayout(fig)
    assert max(w for _, w, _ in figsave.small_panels(fig)) < 0.2


def test_a_panel_too_narrow_for_any_height_is_refused(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.5, 2))
    axes = fig.subplots(1, 6)
    for ax in axes:
        ax.plot([0, 1], [0, 1])
        ax.set_ylabel("z2 [m]")
    with pytest.raises(figsave.CrowdedFigureError, match="prints 0"):
        figsave.save_figure(fig, tmp_path, "narrow")
    assert list(tmp_path.iterdir()) == []


def test_the_full_reports_validity_map_is_not_crowded(tmp_path):
    """The full report's averaging map: five models on a 12 x 12 grid (synthetic errors)."""
    from types import SimpleNamespace

    import numpy as np

    from sourceseek.report.plots import averaging_map_figure
    from sourceseek.studies.averaging_error import ALL_MODELS
    from sourceseek.studies.averaging_map import DEFAULT_K2A, DEFAULT_MAP_OMEGA0

    rng = np.random.default_rng(1)
    models = list(ALL_MODELS)
    vm = SimpleNamespace(
        models=models, k2a=list(DEFAULT_K2A), omega0=list(DEFAULT_MAP_OMEGA0),
        errors={m: [[float(10 ** rng.uniform(-3, 0)) for _ in DEFAULT_MAP_OMEGA0]
                    for _ in DEFAULT_K2A] for m in models},
        applies={m: [bool(i % 3) for i in range(len(DEFAULT_K2A))] for m in models})
    figsave.save_figure(averaging_map_figure(vm), tmp_path, "averaging_map")  # refuses if crowded


@pytest.fixture(scope="module")
def quick_sweep():
    """The runs of the quick report's omega0 sweep on the quadratic map."""
    from sourceseek.report import sec5_figures as P

    return P.omega0_sweep("esc_omega0_quadratic", quick=True)


@pytest.mark.parametrize("draw, readings, omega0s", [
    ("draw_omega0_paths", 3, 4), ("draw_omega0_paths", 2, 4), ("draw_omega0_time", 2, 4)])
def test_the_full_reports_omega0_sweeps_are_not_crowded(tmp_path, quick_sweep, draw, readings,
                                                        omega0s):
    """A sweep figure of the full run (three readings, four omega0: twelve panels), drawn
    from the quick run's records, each used for several panels."""
    from sourceseek.report import sec5_figures as P

    d = quick_sweep
    labs, sets, n_ics = d["readings"], d["sets"], len(d["ics"])
    rows = [f"{labs[r % len(labs)]} #{r}" for r in range(readings)]
    records = {(lab, i, j): d["records"][labs[r % len(labs)], i % len(sets), j]
               for r, lab in enumerate(rows) for i in range(omega0s) for j in range(n_ics)}
    data = {**d, "readings": rows, "sets": [sets[i % len(sets)] for i in range(omega0s)],
            "records": records}
    figsave.save_figure(getattr(P, draw)(data), tmp_path, "sweep")  # refuses if crowded
