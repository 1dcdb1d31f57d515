"""Metrics of trajectories: settling time T_s, final distance, oscillation amplitude.

Numeric only (no SymPy).

T_s, [1] Sec. V.A: "the time to settle from a given initial condition to within
20% of the source location"; the captions: "the time for robot approaching the
final 20% distance from the source". Two readings (see
:data:`sourceseek.core.readings.AMBIGUITIES`, key ``settling_time``):

- ``first_entry``: the first time the distance to the source falls to 20% of
  the initial distance;
- ``settle``: the time after which it stays at or below 20% until the end of
  the horizon.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sourceseek.core.errors import ParameterError
from sourceseek.core.params import TS_FRACTION

__all__ = ["SETTLING_DEFINITIONS", "final_distance", "settling_time"]

SETTLING_DEFINITIONS = ("first_entry", "settle")


def _distance(t, z1, z2, source):
    t = np.asarray(t, dtype=float)
    z1, z2 = np.asarray(z1, dtype=float), np.asarray(z2, dtype=float)
    if not (t.shape == z1.shape == z2.shape) or t.ndim != 1 or t.size < 2:
        raise ParameterError("t, z1 and z2 must be 1-D arrays of the same length >= 2")
    return t, np.hypot(z1 - source[0], z2 - source[1])


def settling_time(
    t: Sequence[float] | np.ndarray,
    z1: Sequence[float] | np.ndarray,
    z2: Sequence[float] | np.ndarray,
    source: Sequence[float] = (0.0, 0.0),
    *,
    fraction: float = TS_FRACTION,
    definition: str = "first_entry",
) -> float:
    """Settling time T_s [s] of one trajectory ([1] Sec. V.A).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], increasing.
    z1, z2 : array_like, shape (N,)
        Position samples [m].
    source : sequence of float
        Source location [m].
    fraction : float
        The ball's radius as a fraction of the initial distance (default
        :data:`sourceseek.core.params.TS_FRACTION`, 20% in [1] Sec. V.A).
    definition : {"first_entry", "settle"}
        Which reading of the text.

    Returns
    -------
    float
        T_s [s], linearly interpolated between samples; ``nan`` when the
        criterion is not met within the horizon.
    """
    if definition not in SETTLING_DEFINITIONS:
        raise ParameterError(f"definition must be one of {', '.join(SETTLING_DEFINITIONS)}")
    if not 0 < fraction < 1:
        raise ParameterError("fraction must lie in (0, 1)")
    t, d = _distance(t, z1, z2, source)
    r = fraction * d[0]
    inside = d <= r
    if definition == "first_entry":
        if not inside.any():
            return float("nan")
        k = int(np.argmax(inside))
    else:
        if not inside[-1]:
            return float("nan")
        outside = np.nonzero(~inside)[0]
        if outside.size == 0:
            return float(t[0])
        k = int(outside[-1]) + 1
    if k == 0:
        return float(t[0])
    # interpolate the crossing of d = r between samples k-1 and k
    d0, d1 = d[k - 1], d[k]
    s = (d0 - r) / (d0 - d1) if d0 != d1 else 1.0
    return float(t[k - 1] + s * (t[k] - t[k - 1]))


def final_distance(z1: Sequence[float] | np.ndarray, z2: Sequence[float] | np.ndarray,
                   source: Sequence[float] = (0.0, 0.0)) -> float:
    """Distance [m] from the last sample to the source."""
    return float(np.hypot(z1[-1] - source[0], z2[-1] - source[1]))
