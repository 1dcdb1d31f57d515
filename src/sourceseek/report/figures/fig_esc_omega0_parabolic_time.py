"""Fig. 'p_t_ESC_w_z_n', regenerated.

The ESC loop on J = -z1^2 - (z2 - z1^2)^2 for the omega0 values of the paper's sweep, each
to the caption's running time t, from (-1, 2, -60 deg), under the readings
of the figure spec (:data:`sourceseek.studies.sec5.FIGURES`). The claims audit
runs every reading.

Run standalone: ``python analysis/fig_esc_omega0_parabolic_time.py [--quick] [--out DIR]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import sys
from pathlib import Path

from sourceseek.report import sec5_figures as P
from sourceseek.studies import sec5 as R

#: What the figure shows (caption).
WHAT = ("z1(t) and z2(t) (range per time bin shaded) of the ESC loop on "
        "J = -z1^2 - (z2 - z1^2)^2")
NAME = "esc_omega0_parabolic_time"


def run(*, quick: bool = False, out: Path | None = None) -> dict:
    """Regenerate the figure.

    Parameters
    ----------
    quick : bool
        Reduced run (the first two omega0 values of the sweep).
    out : pathlib.Path, optional
        Folder for the files (none written when None).

    Returns
    -------
    dict
        ``results`` (JSON-ready numbers), ``files`` (paths written).
    """
    data = P.omega0_sweep(NAME, quick)
    return {"results": P.omega0_results(data), "files": P.draw_omega0_time(data, out)}


def caption(res: dict, key: str) -> list:
    """The caption, every number a :class:`~sourceseek.report.document.Num` of `res` (at `key`)."""
    return P.omega0_caption(res, key, WHAT)


def main(argv: list[str] | None = None) -> int:
    """Regenerate the figure from the command line."""
    return R.script_main(run, __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    sys.exit(main())
