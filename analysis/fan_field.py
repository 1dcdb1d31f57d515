"""The lab's fitted fan field: speed and gradient maps, critical circles, release outcomes.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.fan_field`.
Run ``python analysis/fan_field.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.fan_field import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
