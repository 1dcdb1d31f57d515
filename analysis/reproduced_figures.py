"""Report section: the simulations of Sec. V, regenerated figure by figure.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.reproduced_figures`.
Run ``python analysis/reproduced_figures.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.reproduced_figures import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
