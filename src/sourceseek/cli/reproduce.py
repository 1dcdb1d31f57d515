"""Regenerate the figures of the paper's simulations (Sec. V).

Each figure is made by its script in ``analysis/`` (``fig_<name>.py``) from
the parameters of the paper's captions and text, under the readings it names;
the files ``fig_<name>.png`` and ``fig_<name>.pdf`` are written into ``--out``
(default ``figures/``). Without ``--figure``, every figure is made.
"""

from __future__ import annotations

import os
from pathlib import Path

from sourceseek.cli._common import add_force_option, emit_json
from sourceseek.core.errors import SourceseekError
from sourceseek.core.outputs import check_output_files

NAME = "reproduce"
HELP = "regenerate the figures of the paper's simulations (Sec. V)"
ORDER = 75


def add_arguments(p):
    """Options of ``sourceseek reproduce``."""
    from sourceseek.numeric.sweep import add_scheduler_option
    from sourceseek.studies.sec5 import figure_names

    add_scheduler_option(p)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--figure", action="append", default=[], metavar="NAME",
                       help=f"this figure (repeatable; known: {', '.join(figure_names())})")
    which.add_argument("--all", action="store_true", help="every figure (the default)")
    p.add_argument("--out", default="figures", metavar="DIR",
                   help="folder for the PNG and PDF files (default figures/)")
    p.add_argument("--quick", action="store_true",
                   help="reduced runs (fewer initial conditions and omega0); captions say so")
    p.add_argument("--json", action="store_true", help="print each figure's numbers as JSON")
    add_force_option(p)


def _writable(folder: Path) -> None:
    probe = folder
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK):
        raise SourceseekError(f"cannot write the figures to {folder}: not a writable folder")


def run(args) -> int:
    """Regenerate the figures and print the files written."""
    from sourceseek.report.figures import run_figure
    from sourceseek.studies.sec5 import figure_names, get_figure, use_scheduler

    use_scheduler(args.scheduler)
    names = [get_figure(n).name for n in args.figure] or figure_names()
    out = Path(args.out)
    _writable(out)
    targets = [out / f"{get_figure(n).stem}.{ext}" for n in names for ext in ("png", "pdf")]
    check_output_files(targets, force=args.force)
    done = {}
    for name in names:
        res = run_figure(name, out, quick=args.quick, force=args.force)
        done[name] = res
        if not args.json:
            for f in res["files"]:
                print(f)
    if args.json:
        emit_json({n: {"files": r["files"], "results": r["results"]} for n, r in done.items()})
    return 0
