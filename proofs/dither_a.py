"""Executable proof for the dither-amplitude-a averaged model (Lie-bracket average).

A thin entry point: the work is done by :mod:`sourceseek.proofs.dither_a`.
Run ``python proofs/dither_a.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.proofs.dither_a import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
