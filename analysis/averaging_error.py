"""The averaging-error study: the full ESC loop against the averaged models, vs omega0.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.averaging_error`.
Run ``python analysis/averaging_error.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.averaging_error import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
