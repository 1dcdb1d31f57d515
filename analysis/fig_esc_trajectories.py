"""Fig. 'Trajectories of robot in quadratic map', regenerated.

A thin entry point: the work is done by :mod:`sourceseek.report.figures.fig_esc_trajectories`.
Run ``python analysis/fig_esc_trajectories.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.figures.fig_esc_trajectories import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
