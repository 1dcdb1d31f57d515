"""Executable proof for the second-order phase-locked averaged model (k2 a > 1).

A thin entry point: the work is done by :mod:`sourceseek.proofs.locked2`.
Run ``python proofs/locked2.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.proofs.locked2 import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
