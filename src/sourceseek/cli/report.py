"""Run every proof and study with the paper's parameters and write the report folder.

The folder holds report.md, report.tex (and report.pdf when a LaTeX engine is
installed), figures/ and results.json. It is built in a temporary folder and
renamed into place at the end: an interrupted run leaves the previous report
intact.
"""

from __future__ import annotations

import shlex
import sys

from sourceseek.cli._common import add_force_option, positive_int

NAME = "report"
HELP = "write the derivation report (proofs, studies, figures, results.json)"
ORDER = 90


def add_arguments(p):
    """Options of ``sourceseek report``."""
    p.add_argument("--out", default="report", metavar="DIR", help="report folder (default report/)")
    p.add_argument("--quick", action="store_true", help="reduced run (fewer points, shorter)")
    p.add_argument("--only", nargs="+", metavar="SECTION", help="only these sections")
    p.add_argument("--fresh", action="store_true",
                   help="recompute every section (default: reuse cached results when neither "
                        "the code nor the parameters changed)")
    p.add_argument("--no-pdf", action="store_true", help="do not compile report.pdf")
    add_force_option(p)
    p.add_argument("--jobs", type=positive_int, metavar="N",
                   help="sections built at once, each in its own process (default: the usable "
                        "cores, at most 2)")


def run(args) -> int:
    """Build the report."""
    from sourceseek.report.build import build_report

    def progress(line: str) -> None:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()

    summary = build_report(args.out, quick=args.quick, only=args.only, progress=progress,
                           command=shlex.join(["sourceseek", *sys.argv[1:]]), fresh=args.fresh,
                           pdf=not args.no_pdf, jobs=args.jobs, force=args.force)
    print(f"report written to {summary.out_dir} in {summary.elapsed_s:.1f} s "
          f"({len(summary.files)} files{', with report.pdf' if summary.pdf else ''})")
    return 0
