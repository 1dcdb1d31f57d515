"""The lab as a simulation: the sensor chain, the gradient estimate, Monte Carlo of both laws.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.lab_montecarlo`.
Run ``python analysis/lab_montecarlo.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.lab_montecarlo import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
