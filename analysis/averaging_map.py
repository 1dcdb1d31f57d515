"""The validity map of the averaged ESC models over (k2 a, omega0).

A thin entry point: the work is done by :mod:`sourceseek.report.sections.averaging_error`
(its ``map_main``) over :mod:`sourceseek.studies.averaging_map`.
Run ``python analysis/averaging_map.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.averaging_error import map_main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(map_main())
