"""A map of validity of the averaged models of the ESC loop over (k2 a, omega0).

For each value of k2 a (the dither amplitude a varied, k2 kept at the parameter set's
value) the averaging error of every averaged model is measured over the omega0 grid by
:func:`sourceseek.studies.averaging_error.averaging_models`: the paper's averaged system,
the first- and second-order phase-locked models (``locked1``, ``locked2``; k2 a > 1), the
unlocked torus model (``unlocked``; k2 a < 1) and the dither-amplitude-a model
(``dither_a``), each with its own error definition (stated in its results). Each cell
records the error and whether the model's regime holds there; each row (one k2 a) gets
the fitted order of every model along omega0 with its 95% interval and the tail verdict of
:func:`sourceseek.studies.averaging_error.tail_evidence` (a verdict needs a monotone tail or
it is ``undetermined``, with the scatter stated).

Cost: the rows run one after the other, each row's full-loop integrations in series
(compiled CVODES); the map is not batched over cells.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from sourceseek.core.errors import ParameterError
from sourceseek.core.params import check_positive
from sourceseek.core.readings import Reading
from sourceseek.studies.averaging_error import (
    ALL_MODELS,
    averaging_models,
    fit_order_ci,
    resolve_models,
    tail_evidence,
)
from sourceseek.studies.setup import resolve_setup

__all__ = ["DEFAULT_K2A", "DEFAULT_MAP_OMEGA0", "ValidityMap", "validity_map"]

#: 12 values of k2 a, log-spaced from 0.3 to 10 (none at the boundary k2 a = 1).
DEFAULT_K2A = tuple(float(x) for x in np.round(np.geomspace(0.3, 10.0, 12), 4))
#: 12 dither frequencies, log-spaced from 20 to 400 rad/s.
DEFAULT_MAP_OMEGA0 = tuple(float(x) for x in np.round(np.geomspace(20.0, 400.0, 12), 3))


@dataclass
class ValidityMap:
    """The averaging error of each model over (k2 a, omega0).

    Attributes
    ----------
    k2a : list of float
        Rows: the values of k2 a.
    a : list of float
        The dither amplitude of each row, a = k2a / k2.
    omega0 : list of float
        Columns: the dither frequencies [rad/s].
    models : list of str
        The models measured.
    errors : dict
        ``errors[model][i][j]``: e [m] at k2a[i], omega0[j] (None where it failed or the
        model was not measured).
    applies : dict
        ``applies[model][i]``: whether the model's regime holds in row i (the model's own
        test), with ``reasons[model][i]`` when it does not.
    orders : dict
        ``orders[model][i]``: ``order``, ``ci`` (95%), ``verdict``, ``word`` and
        ``residual_rms`` of the fit along omega0 in row i.
    k2, T : float
        The fixed gain and the horizon [s].
    field, ic, reading, params
        As used.
    notes : list of str
        Caveats (each row's notes, prefixed with its k2 a).
    wall_time_s : float
        Time the map took [s].
    """

    k2a: list[float]
    a: list[float]
    omega0: list[float]
    models: list[str]
    errors: dict
    applies: dict
    reasons: dict
    orders: dict
    k2: float
    T: float
    field: str
    ic: list[float]
    reading: dict
    params: dict
    notes: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        return asdict(self)


def _row_errors(res, name: str) -> list[float | None]:
    if name == "paper":
        return list(res.error_paper)
    if name == "locked1":
        return list(res.error_corrected)
    return list(res.model_results.get(name, {}).get("errors") or [None] * len(res.omega0))


def validity_map(
    field_name: str = "quadratic",
    ic: Sequence[float] = (-7.0, 6.0, 90.0),
    *,
    k2a: Sequence[float] = DEFAULT_K2A,
    omega0: Sequence[float] = DEFAULT_MAP_OMEGA0,
    T: float = 4.0,
    models: Sequence[str] | str = ALL_MODELS,
    params: str | None = None,
    set_values: Mapping[str, float] | None = None,
    reading: Reading | Mapping[str, str] | None = None,
) -> ValidityMap:
    """Measure every model's averaging error over the (k2 a, omega0) grid.

    Parameters
    ----------
    field_name : str
        Potential (default: the quadratic map of Sec. V).
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``.
    k2a : sequence of float
        Values of k2 a (> 0); a = k2a / k2 with k2 from the parameter set.
    omega0 : sequence of float
        Dither frequencies [rad/s] (> 0).
    T : float
        Horizon [s] of each comparison.
    models : sequence of str or str
        Names of :data:`~sourceseek.studies.averaging_error.ALL_MODELS` or ``all``.
    params, set_values, reading
        As :func:`~sourceseek.studies.averaging_error.averaging_models` (``a`` is set by the
        map and may not be overridden).

    Returns
    -------
    ValidityMap

    Raises
    ------
    ParameterError
        For a bad grid, an override of ``a`` or ``omega0``, or an unknown model.
    """
    start = time.perf_counter()
    T = check_positive("T (horizon)", T)
    rows = [check_positive("k2a", x) for x in k2a]
    cols = [check_positive("omega0", w) for w in omega0]
    if not rows or not cols:
        raise ParameterError("the map needs at least one k2a and one omega0")
    sv = dict(set_values or {})
    if "a" in sv or "omega0" in sv:
        raise ParameterError("the map sets a (through k2a) and omega0 itself: do not --set them")
    names = resolve_models(models)
    setup = resolve_setup("esc", field_name, params=params, set_values=sv, reading=reading)
    k2 = float(setup.params.values["k2"])
    errors = {m: [] for m in names}
    applies = {m: [] for m in names}
    reasons = {m: [] for m in names}
    orders = {m: [] for m in names}
    notes: list[str] = []
    a_vals = []
    for x in rows:
        a = x / k2
        a_vals.append(a)
        res = averaging_models(field_name, ic, models=names, omega0=cols, T=T, params=params,
                               set_values={**sv, "a": a}, reading=reading)
        notes += [f"k2 a = {x:g}: {n}" for n in res.notes]
        for m in names:
            errs = _row_errors(res, m)
            mr = res.model_results.get(m, {})
            errors[m].append(errs)
            ok = bool(mr.get("applies", any(e is not None for e in errs)))
            applies[m].append(ok)
            reasons[m].append("" if ok else str(mr.get("reason", "")))
            omegas_m = mr.get("omega0", cols)
            fit = fit_order_ci(omegas_m, errs)
            ev = tail_evidence(omegas_m, errs)
            orders[m].append({"order": fit["order"] if fit else None,
                              "ci": fit["ci"] if fit else None,
                              "residual_rms": fit["residual_rms"] if fit else None,
                              "verdict": ev["verdict"], "word": ev["word"]})
    return ValidityMap(
        k2a=rows, a=a_vals, omega0=cols, models=list(names), errors=errors, applies=applies,
        reasons=reasons, orders=orders, k2=k2, T=T, field=setup.field.name,
        ic=[float(v) for v in ic], reading=setup.reading.to_dict(),
        params={k: float(v) for k, v in setup.params.values.items()
                if k not in ("a", "omega0")},
        notes=notes, wall_time_s=time.perf_counter() - start)
