"""Executable proof of Proposition 2 (ESC-based projected gradient ascent, quadratic J).

A thin entry point: the work is done by :mod:`sourceseek.proofs.prop2_esc_averaging`.
Run ``python proofs/prop2_esc_averaging.py --help`` for the options.
"""

import sys

import matplotlib

from sourceseek.proofs.prop2_esc_averaging import main

if __name__ == "__main__":
    matplotlib.use("Agg")  # a script writes files; it never opens a window
    sys.exit(main())
