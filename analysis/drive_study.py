"""What the Nexus drive does to the ESC loop: the report section "drive and washout".

A thin entry point: the work is done by :mod:`sourceseek.report.sections.drive_study`.
Run ``python analysis/drive_study.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.drive_study import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
