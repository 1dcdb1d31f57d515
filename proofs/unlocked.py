"""Executable proof for the unlocked averaged model (k2 a < 1).

A thin entry point: the work is done by :mod:`sourceseek.proofs.unlocked`.
Run ``python proofs/unlocked.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.proofs.unlocked import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
