"""A fair comparison of this paper's laws with the peer source-seeking laws.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.peer_comparison`.
Run ``python analysis/compare.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.peer_comparison import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
