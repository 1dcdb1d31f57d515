"""Fig. 'four trajectories in non-quadratic', regenerated.

The projected gradient-ascent law eq:control_laws on the non-quadratic map
J = -z1^2 - (z2^2 - z1^3)^2 for the three gain pairs of the caption, from the
four initial conditions of Sec. V.A, each to the caption's running time t, under
the reading the section states (grad_perp turned by -90 degrees). The claims
audit (``analysis/claims_audit.py``) runs both readings.

Run standalone: ``python analysis/fig_grad_cubic.py [--quick] [--out DIR]``.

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

NAME = "grad_cubic"


def run(*, quick: bool = False, out: Path | None = None) -> dict:
    """Regenerate the figure.

    Parameters
    ----------
    quick : bool
        Reduced run (here the same runs: they take milliseconds).
    out : pathlib.Path, optional
        Folder for the files (none written when None).

    Returns
    -------
    dict
        ``results`` (JSON-ready numbers), ``files`` (paths written).
    """
    data = P.gradient_trajectories(NAME)
    return {"results": P.gradient_trajectory_results(data, NAME),
            "files": P.draw_gradient_trajectories(data, out, NAME)}


def caption(res: dict, key: str) -> list:
    """The caption, every number a :class:`~sourceseek.report.document.Num` of `res` (at `key`)."""
    return P.gradient_trajectory_caption(res, key)


def main(argv: list[str] | None = None) -> int:
    """Regenerate the figure from the command line."""
    return R.script_main(run, __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    sys.exit(main())
