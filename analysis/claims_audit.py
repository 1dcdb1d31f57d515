"""Report section: the claims audit, every claim of the paper with a computed verdict.

A thin entry point: the work is done by :mod:`sourceseek.report.sections.claims_audit`.
Run ``python analysis/claims_audit.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.report.sections.claims_audit import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
