"""The averaging error of the unlocked (k2 a < 1) and dither-amplitude-a models.

A thin entry point: the work is done by :mod:`sourceseek.studies.averaging_regimes`.
Run ``python analysis/averaging_regimes.py --help`` for the options.
"""

import sys

from sourceseek.studies.averaging_regimes import main

if __name__ == "__main__":
    sys.exit(main())
