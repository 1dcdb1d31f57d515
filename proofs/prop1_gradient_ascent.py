"""Executable proof of Proposition 1 (projected gradient ascent).

A thin entry point: the work is done by :mod:`sourceseek.proofs.prop1_gradient_ascent`.
Run ``python proofs/prop1_gradient_ascent.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.proofs.prop1_gradient_ascent import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
