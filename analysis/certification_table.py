"""Certification table: every check on each map of Sec. V and on the fan field of Sec. VI.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.certification_table`.
Run ``python analysis/certification_table.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.certification_table import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
