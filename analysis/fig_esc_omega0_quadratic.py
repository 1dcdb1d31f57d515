"""Fig. 'four w', regenerated.

A thin entry point: the work is done by :mod:`sourceseek.report.figures`.
Run ``python analysis/fig_esc_omega0_quadratic.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.figures import figure_main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(figure_main("esc_omega0_quadratic"))
