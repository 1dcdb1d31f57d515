"""The washout filter s/(s+h) of the ESC law: Bode data, step response, discretization.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.washout_filter`.
Run ``python analysis/washout_filter.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.washout_filter import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
