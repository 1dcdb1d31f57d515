"""Basins of attraction of the ESC loop, with the gradient law as a control.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.basins`.
Run ``python analysis/basins.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.basins import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
