"""Certification engine: grids find counterexamples, interval branch-and-bound proves.

This module is numeric only (NumPy and the arb-based intervals of
:mod:`sourceseek.numeric.interval`; it never imports SymPy, directly or through its
imports). The expressions it works on are generated from the symbolic model by
:mod:`sourceseek.codegen.generate` (NumPy) and :mod:`sourceseek.codegen.interval`
(ball arithmetic); :mod:`sourceseek.studies.claims` builds them per field and claim.

Two methods behind one interface
--------------------------------
``grid``
    Evaluate the claim's quantities on a regular grid of the region (and of
    the heading theta where the claim depends on it). The worst grid value and
    where it occurs are reported. A grid **never proves** a claim: between grid
    points anything can happen, so its best verdict is ``no_violation_found``.
``interval``
    Branch-and-bound with outward-rounded ball arithmetic: a box is *proven*
    when the enclosure of each quantity lies on the right side of zero; a box
    that is neither proven nor refuted is bisected along its widest side
    (relative to the region), until every box is proven (``holds``) or the box
    budget is spent (``undecided``, with the undecided boxes listed). A budget
    that runs out never yields ``holds``.

Either method reports ``fails`` only with a witness point at which the claim's
quantity, evaluated rigorously (arb, 256 bits, at the exact binary point),
lies strictly on the wrong side of zero.

Statuses: ``holds`` (interval method only, every box proven), ``fails`` (with
a verified witness), ``undecided`` (interval budget spent), and
``no_violation_found`` (grid method).

Margins: for a claim ``g >= 0`` (or ``g > 0``), the margin is the infimum of
``g`` over the region as the method sees it: the smallest grid value (grid),
a rigorous lower bound of the infimum (interval, ``holds``), or the value at
the witness (``fails``, negative).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from types import MappingProxyType
from typing import Protocol

import numpy as np

from sourceseek.core.errors import ParameterError
from sourceseek.numeric.interval import Interval, ball, exact_ball, working_precision

__all__ = [
    "CLAIMS",
    "METHODS",
    "SCOPES",
    "STATUSES",
    "GRID_CHUNK",
    "THETA_RANGE",
    "WITNESS_PRECISION",
    "CheckResult",
    "CriticalPoint",
    "CriticalSearch",
    "InequalitySystem",
    "Region",
    "classify_hessian",
    "critical_points_grid",
    "critical_points_interval",
    "grid_inequalities",
    "interval_inequalities",
    "krawczyk",
    "lower",
    "roots_1d_grid",
    "roots_1d_interval",
    "upper",
    "verify_point",
]

#: The verdicts a check can return.
STATUSES = ("holds", "fails", "undecided", "no_violation_found")
#: What a verdict is about: the whole plane (``global``) or the checked box (``region``).
SCOPES = ("global", "region")
#: The certification methods.
METHODS = ("grid", "interval")
#: The claims of ``sourceseek check`` (the JSON contract), in order.
CLAIMS = ("vdot_nonpositive", "lasalle_only_source", "strictly_concave", "radially_unbounded",
          "unique_critical_point")
#: A heading range that covers one full turn [-pi, pi] (3.1416 > pi).
THETA_RANGE = (-3.1416, 3.1416)
#: Bits of precision at which a witness is confirmed.
WITNESS_PRECISION = 256
#: Undecided boxes listed in a result (all are counted).
MAX_LISTED = 20


def lower(x) -> float:
    """A float <= every point of the interval `x` (-inf for NaN)."""
    if x.is_nan():
        return -math.inf
    lo = x.lower()
    v = float(lo)
    return v if v <= lo else math.nextafter(v, -math.inf)


def upper(x) -> float:
    """A float >= every point of the interval `x` (+inf for NaN)."""
    if x.is_nan():
        return math.inf
    hi = x.upper()
    v = float(hi)
    return v if v >= hi else math.nextafter(v, math.inf)


class BoxFunction(Protocol):
    """What certification calls of an interval function (an ``IntervalFunction``)."""

    def __call__(self, *xs: object) -> list[Interval]: ...

    def on_box(self, lo: Sequence[float], hi: Sequence[float]) -> list[Interval]: ...


@dataclass(frozen=True)
class Region:
    """A box of the plane, optionally minus a disk (the fan's inactive area).

    Parameters
    ----------
    z1min, z1max, z2min, z2max : float
        The box [m]. Endpoints are taken as the binary floats they are.
    exclude_center : tuple of float, optional
        Center of an excluded open disk [m].
    exclude_radius : float, optional
        Its radius [m]: points with distance < radius are not in the region.

    Raises
    ------
    ParameterError
        Non-finite bounds, ``min >= max``, a non-positive radius.
    """

    z1min: float
    z1max: float
    z2min: float
    z2max: float
    exclude_center: tuple[float, float] | None = None
    exclude_radius: float | None = None

    def __post_init__(self) -> None:
        for name in ("z1min", "z1max", "z2min", "z2max"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ParameterError(f"region: {name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not self.z1min < self.z1max:
            raise ParameterError(f"region: z1min ({self.z1min:g}) must be < z1max "
                                 f"({self.z1max:g})")
        if not self.z2min < self.z2max:
            raise ParameterError(f"region: z2min ({self.z2min:g}) must be < z2max "
                                 f"({self.z2max:g})")
        if (self.exclude_radius is None) != (self.exclude_center is None):
            raise ParameterError("region: give both the excluded disk's center and radius")
        if self.exclude_radius is not None:
            r = float(self.exclude_radius)
            if not math.isfinite(r) or r <= 0:
                raise ParameterError(f"region: excluded radius must be positive, got {r!r}")
            object.__setattr__(self, "exclude_radius", r)
            assert self.exclude_center is not None  # both or neither (checked above)
            object.__setattr__(self, "exclude_center", tuple(float(c) for c in
                                                             self.exclude_center))

    @property
    def bounds(self) -> list[float]:
        """``[z1min, z1max, z2min, z2max]``."""
        return [self.z1min, self.z1max, self.z2min, self.z2max]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description (box and excluded disk)."""
        out: dict[str, object] = {"box": self.bounds}
        if self.exclude_radius is not None:
            assert self.exclude_center is not None  # both or neither (__post_init__)
            out["excluded_disk"] = {"center": list(self.exclude_center),
                                    "radius": self.exclude_radius}
        return out

    def describe(self) -> str:
        """One line, e.g. ``[-5, 5] x [-5, 5] minus the disk d < 0.5 about (0, 0)``."""
        s = f"[{self.z1min:g}, {self.z1max:g}] x [{self.z2min:g}, {self.z2max:g}]"
        if self.exclude_radius is not None:
            c = self.exclude_center
            assert c is not None  # both or neither (__post_init__)
            s += f" minus the disk d < {self.exclude_radius:g} about ({c[0]:g}, {c[1]:g})"
        return s

    def box_excluded(self, lo: Sequence[float], hi: Sequence[float]) -> bool:
        """Whether the box [lo, hi] in (z1, z2) lies inside the excluded disk (rigorous)."""
        if self.exclude_radius is None:
            return False
        c = self.exclude_center
        assert c is not None  # both or neither (__post_init__)
        dx = max(abs(Fraction(lo[0]) - Fraction(c[0])), abs(Fraction(hi[0]) - Fraction(c[0])))
        dy = max(abs(Fraction(lo[1]) - Fraction(c[1])), abs(Fraction(hi[1]) - Fraction(c[1])))
        return dx * dx + dy * dy < Fraction(self.exclude_radius) ** 2

    def contains(self, z1: float, z2: float) -> bool:
        """Whether the point (z1, z2) lies in the region (exact arithmetic)."""
        if not (self.z1min <= z1 <= self.z1max and self.z2min <= z2 <= self.z2max):
            return False
        if self.exclude_radius is None:
            return True
        c = self.exclude_center
        assert c is not None  # both or neither (__post_init__)
        d2 = (Fraction(z1) - Fraction(c[0])) ** 2 + (Fraction(z2) - Fraction(c[1])) ** 2
        return d2 >= Fraction(self.exclude_radius) ** 2

    def mask(self, Z1: np.ndarray, Z2: np.ndarray) -> np.ndarray:
        """Boolean mask of grid points in the region (float test; grids only)."""
        m = np.ones(np.broadcast(Z1, Z2).shape, dtype=bool)
        if self.exclude_radius is not None:
            c = self.exclude_center
            assert c is not None  # both or neither (__post_init__)
            m &= (Z1 - c[0]) ** 2 + (Z2 - c[1]) ** 2 >= self.exclude_radius**2
        return m


@dataclass(frozen=True)
class CheckResult:
    """The verdict of one claim on one region by one method.

    Attributes
    ----------
    claim : str
        The claim's name (``vdot_nonpositive``, ...).
    region : Region
        Where it was checked.
    method : str
        ``grid`` or ``interval``.
    status : str
        One of :data:`STATUSES`.
    margin : float or None
        See the module docstring (None where a claim has no scalar margin).
    witness : dict or None
        A point violating the claim (variable names to floats), with the
        value found there and how it was confirmed; None unless ``fails``.
    detail : str
        One line in words.
    boxes : int or None
        Interval boxes evaluated.
    grid : tuple of int or None
        Grid size per variable.
    time_s : float
        Wall time [s].
    info : mapping
        Further facts (undecided boxes, critical points, parameters, ...).
    scope : str
        One of :data:`SCOPES`: ``global`` (the verdict is about the whole
        plane, or the field's whole active area, and every heading; ``holds``
        is then a proof there) or ``region`` (about :attr:`region` only:
        ``holds`` means "holds on this box", never more).
    """

    claim: str
    region: Region
    method: str
    status: str
    margin: float | None
    witness: dict | None
    detail: str
    boxes: int | None = None
    grid: tuple[int, ...] | None = None
    time_s: float = 0.0
    info: Mapping[str, object] = field(default_factory=dict)
    scope: str = "region"

    def __post_init__(self) -> None:
        if self.scope not in SCOPES:
            raise ValueError(f"scope must be one of {SCOPES}, got {self.scope!r}")
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.status == "holds" and self.method == "grid":
            raise ValueError("a grid never proves a claim: 'holds' is for the interval method")
        if self.status == "fails" and self.witness is None and not self.info.get("no_point"):
            raise ValueError("'fails' needs a witness")
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))

    def to_dict(self) -> dict[str, object]:
        """The JSON form: ``status, margin, witness, detail`` and more keys."""
        out: dict[str, object] = {
            "status": self.status,
            "margin": self.margin,
            "witness": self.witness,
            "detail": self.detail,
            "claim": self.claim,
            "method": self.method,
            "region": self.region.bounds,
            "boxes": self.boxes,
            "grid": list(self.grid) if self.grid is not None else None,
            "time_s": round(self.time_s, 4),
            "scope": self.scope,
        }
        for k, v in self.info.items():
            if k not in out:
                out[k] = v
        return out


@dataclass(frozen=True)
class InequalitySystem:
    """Quantities ``g_i(x) >= 0`` (or ``> 0``) over a box of variables.

    Attributes
    ----------
    name : str
        The claim's name.
    variables : tuple of str
        Variable names; ``z1`` and ``z2`` range over the region, the others
        over `ranges`.
    components : tuple of str
        One label per quantity, e.g. ``("-dV/dt",)`` or ``("-H11", "det H")``.
    strict : tuple of bool
        Per quantity: ``g > 0`` (True) or ``g >= 0`` (False).
    interval : callable
        Ball-arithmetic function of the variables, one ball per quantity
        (:class:`~sourceseek.codegen.interval.IntervalFunction`).
    numpy : callable
        Vectorized NumPy function of the variables, one array per quantity.
    ranges : mapping of str to (float, float)
        Ranges of the variables other than z1, z2.
    """

    name: str
    variables: tuple[str, ...]
    components: tuple[str, ...]
    strict: tuple[bool, ...]
    interval: BoxFunction
    numpy: Callable
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def root_box(self, region: Region) -> tuple[list[float], list[float]]:
        """The box of all variables: z1, z2 from `region`, others from :attr:`ranges`."""
        lo, hi = [], []
        for v in self.variables:
            if v == "z1":
                a, b = region.z1min, region.z1max
            elif v == "z2":
                a, b = region.z2min, region.z2max
            elif v in self.ranges:
                a, b = self.ranges[v]
            else:
                raise KeyError(f"no range for variable {v!r}")
            lo.append(float(a))
            hi.append(float(b))
        return lo, hi

    def _zz(self, p: Sequence[float]) -> tuple[float, float] | None:
        if "z1" in self.variables and "z2" in self.variables:
            return p[self.variables.index("z1")], p[self.variables.index("z2")]
        return None

    def point_in_region(self, p: Sequence[float], region: Region) -> bool:
        """Whether point `p` (one value per variable) lies in the region and ranges."""
        lo, hi = self.root_box(region)
        if not all(a <= x <= b for a, x, b in zip(lo, p, hi, strict=True)):
            return False
        zz = self._zz(p)
        return True if zz is None else region.contains(*zz)

    def box_excluded(self, lo: Sequence[float], hi: Sequence[float], region: Region) -> bool:
        """Whether the box lies wholly in the region's excluded disk."""
        zlo = self._zz(lo)
        if zlo is None:
            return False
        zhi = self._zz(hi)
        assert zhi is not None  # None only when z1, z2 are not variables
        return region.box_excluded(zlo, zhi)


def _violated(x: Interval, strict: bool) -> bool:
    """Whether the interval certainly violates ``g >= 0`` (strict: ``g > 0``)."""
    return bool(x <= 0) if strict else bool(x < 0)


def _proven(x: Interval, strict: bool) -> bool:
    """Whether the interval certainly satisfies ``g >= 0`` (strict: ``g > 0``)."""
    return bool(x > 0) if strict else bool(x >= 0)


def verify_point(system: InequalitySystem, point: Sequence[float],
                 precision: int = WITNESS_PRECISION) -> tuple[list[int], list[Interval]]:
    """Evaluate `system` rigorously at an exact point.

    Parameters
    ----------
    system : InequalitySystem
        The quantities.
    point : sequence of float
        One value per variable (taken as exact binary numbers).
    precision : int
        Bits.

    Returns
    -------
    (violated, values) : (list of int, list of Interval)
        Indices of the quantities certainly violated at the point, and the
        enclosures.
    """
    with working_precision(precision):
        vals = system.interval(*[exact_ball(float(x)) for x in point])
        bad = [i for i, (v, s) in enumerate(zip(vals, system.strict, strict=True))
               if _violated(v, s)]
    return bad, vals


def _witness(system: InequalitySystem, point: Sequence[float], region: Region,
             precision: int = WITNESS_PRECISION) -> dict | None:
    """A confirmed witness dict at `point`, or None if the point does not violate."""
    if not system.point_in_region(point, region):
        return None
    bad, vals = verify_point(system, point, precision)
    if not bad:
        return None
    i = min(bad, key=lambda k: float(vals[k].mid()))
    w: dict[str, object] = {v: float(x) for v, x in zip(system.variables, point, strict=True)}
    rel = ">" if system.strict[i] else ">="
    w.update({
        "quantity": system.components[i],
        "value": float(vals[i].mid()),
        "enclosure": [lower(vals[i]), upper(vals[i])],
        "certified": (f"interval arithmetic (arb) at {precision} bits at this exact binary point: "
                      f"{system.components[i]} lies in [{lower(vals[i]):.6g}, "
                      f"{upper(vals[i]):.6g}], so {system.components[i]} {rel} 0 is violated"),
    })
    return w


#: Grid points evaluated at once (the grid is evaluated in slabs of this size).
GRID_CHUNK = 1_000_000


def grid_inequalities(system: InequalitySystem, region: Region, *, n: int = 101,
                      n_extra: int = 48, tries: int = 25) -> CheckResult:
    """Check ``g_i >= 0`` (``> 0``) on a regular grid; never proves.

    The grid is evaluated in slabs along its first axis (at most
    :data:`GRID_CHUNK` points at a time), so memory stays bounded.

    Parameters
    ----------
    system : InequalitySystem
        The quantities.
    region : Region
        The region (z1, z2).
    n : int
        Grid points per region axis.
    n_extra : int
        Grid points per other variable (e.g. theta).
    tries : int
        Most-violating grid points tried as witnesses.

    Returns
    -------
    CheckResult
        ``fails`` with a confirmed witness, or ``no_violation_found``.
    """
    t0 = time.perf_counter()
    lo, hi = system.root_box(region)
    sizes = tuple(n if v in ("z1", "z2") else n_extra for v in system.variables)
    axes = [np.linspace(a, b, m) for a, b, m in zip(lo, hi, sizes, strict=True)]
    per_slab = max(1, int(np.prod(sizes[1:])))
    step = max(1, GRID_CHUNK // per_slab)
    iz = (system.variables.index("z1"), system.variables.index("z2")) \
        if "z1" in system.variables and "z2" in system.variables else None
    mins = [math.inf] * len(system.components)
    cands: list[tuple[float, tuple[float, ...]]] = []
    n_pts = nonfinite = 0
    for start in range(0, sizes[0], step):
        sub = [axes[0][start:start + step], *axes[1:]]
        mesh = np.meshgrid(*sub, indexing="ij")
        with np.errstate(all="ignore"):
            vals = system.numpy(*mesh)
            if not isinstance(vals, (list, tuple)):
                vals = [vals]
            vals = [np.broadcast_to(np.asarray(v, dtype=float), mesh[0].shape) for v in vals]
        inside = np.ones(mesh[0].shape, dtype=bool)
        if iz is not None:
            inside &= region.mask(mesh[iz[0]], mesh[iz[1]])
        finite = np.ones_like(inside)
        for v in vals:
            finite &= np.isfinite(v)
        use = inside & finite
        n_pts += int(inside.sum())
        nonfinite += int((inside & ~finite).sum())
        score = np.full(mesh[0].shape, np.inf)
        for i, (v, strict) in enumerate(zip(vals, system.strict, strict=True)):
            if use.any():
                mins[i] = min(mins[i], float(np.where(use, v, np.inf).min()))
            bad = use & ((v <= 0) if strict else (v < 0))
            score = np.where(bad, np.minimum(score, v), score)
        flat = np.argsort(score, axis=None)[:tries]
        for f in flat:
            if not np.isfinite(score.flat[f]):
                break
            idx = np.unravel_index(f, score.shape)
            cands.append((float(score.flat[f]), tuple(float(m[idx]) for m in mesh)))
    cands.sort(key=lambda c: c[0])
    witness = None
    tried = 0
    for _, point in cands[:tries]:
        tried += 1
        witness = _witness(system, point, region)
        if witness is not None:
            break
    finite_mins = [m for m in mins if math.isfinite(m)]
    margin = min(finite_mins) if finite_mins else None
    comp = {c: (m if math.isfinite(m) else None)
            for c, m in zip(system.components, mins, strict=True)}
    info = {"grid_minimum": comp, "grid_points": n_pts, "nonfinite_points": nonfinite}
    dt = time.perf_counter() - t0
    shape = "x".join(map(str, sizes))
    if witness is not None:
        return CheckResult(system.name, region, "grid", "fails", witness["value"], witness,
                           f"grid of {shape} points: violated at the witness (confirmed "
                           "rigorously)", grid=sizes, time_s=dt, info=info)
    note = ""
    if tried:
        note = (f"; {tried} grid point(s) with a non-positive float value were checked in "
                "interval arithmetic and are rounding, not violations")
    return CheckResult(system.name, region, "grid", "no_violation_found", margin, None,
                       f"no violation on a {shape} grid (a grid never proves){note}",
                       grid=sizes, time_s=dt, info=info)


def _widest(lo: Sequence[float], hi: Sequence[float], scale: Sequence[float]) -> int:
    return max(range(len(lo)), key=lambda i: (hi[i] - lo[i]) / scale[i])


#: Split fraction of the critical-point search: off the middle, so that zeros on
#: a dyadic lattice (0, 1, 1/2, ...) do not keep falling on box edges.
_OFF_CENTER = 0.5 + 1 / 64


def _split(lo: list[float], hi: list[float], k: int, frac: float = 0.5):
    mid = lo[k] + frac * (hi[k] - lo[k]) if frac != 0.5 else 0.5 * (lo[k] + hi[k])
    lo2, hi1 = list(lo), list(hi)
    hi1[k] = mid
    lo2[k] = mid
    return (lo, hi1), (lo2, hi)


def interval_inequalities(system: InequalitySystem, region: Region, *,
                          max_boxes: int = 20000) -> CheckResult:
    """Prove ``g_i >= 0`` (``> 0``) on the region by interval branch-and-bound.

    Parameters
    ----------
    system : InequalitySystem
        The quantities.
    region : Region
        The region (z1, z2); boxes wholly inside its excluded disk are skipped.
    max_boxes : int
        Budget: boxes evaluated at most.

    Returns
    -------
    CheckResult
        ``holds`` (every box proven), ``fails`` (confirmed witness) or
        ``undecided`` (budget spent; ``info["undecided_boxes"]``).
    """
    t0 = time.perf_counter()
    lo0, hi0 = system.root_box(region)
    scale = [b - a for a, b in zip(lo0, hi0, strict=True)]
    counter = itertools.count()
    heap: list = [(0.0, next(counter), lo0, hi0)]
    evaluated = proven = excluded = 0
    margins = [math.inf] * len(system.components)
    witness = None
    while heap and evaluated < max_boxes:
        _, _, lo, hi = heapq.heappop(heap)
        if system.box_excluded(lo, hi, region):
            excluded += 1
            continue
        vals = system.interval.on_box(lo, hi)
        evaluated += 1
        ok = [_proven(v, s) for v, s in zip(vals, system.strict, strict=True)]
        if all(ok):
            proven += 1
            for i, v in enumerate(vals):
                margins[i] = min(margins[i], lower(v))
            continue
        mid = [0.5 * (a + b) for a, b in zip(lo, hi, strict=True)]
        if system.point_in_region(mid, region):
            with working_precision(64):
                pv = system.interval(*[exact_ball(x) for x in mid])
            if any(_violated(v, s) for v, s in zip(pv, system.strict, strict=True)):
                witness = _witness(system, mid, region)
                if witness is not None:
                    break
        k = _widest(lo, hi, scale)
        prio = min(lower(v) for v in vals)
        for clo, chi in _split(list(lo), list(hi), k):
            heapq.heappush(heap, (prio, next(counter), clo, chi))
    dt = time.perf_counter() - t0
    comp = {c: (m if math.isfinite(m) else None)
            for c, m in zip(system.components, margins, strict=True)}
    info: dict[str, object] = {"proven_boxes": proven, "excluded_boxes": excluded,
                               "margin_by_quantity": comp}
    if witness is not None:
        return CheckResult(system.name, region, "interval", "fails", witness["value"], witness,
                           f"violated at the witness (confirmed rigorously) after {evaluated} "
                           "boxes", boxes=evaluated, time_s=dt, info=info)
    if not heap:
        finite = [m for m in margins if math.isfinite(m)]
        margin = min(finite) if finite else None
        return CheckResult(system.name, region, "interval", "holds", margin, None,
                           f"proved on every one of {proven} boxes (outward-rounded interval "
                           "arithmetic)", boxes=evaluated, time_s=dt, info=info)
    boxes = sorted(heap)[:MAX_LISTED]
    info["undecided_boxes"] = [[[a, b] for a, b in zip(lo, hi, strict=True)]
                               for _, _, lo, hi in boxes]
    info["undecided_count"] = len(heap)
    info["box_variables"] = list(system.variables)
    return CheckResult(system.name, region, "interval", "undecided", None, None,
                       f"budget of {max_boxes} boxes spent: {proven} proven, {len(heap)} "
                       "undecided, no violation found", boxes=evaluated, time_s=dt, info=info)


# --- critical points ------------------------------------------------------------


@dataclass(frozen=True)
class CriticalPoint:
    """A critical point of J (grad J = 0), or a circle of them.

    Attributes
    ----------
    point : tuple of float
        Location (z1, z2) [m] (for a circle: one of its points).
    enclosure : tuple of (float, float) or None
        A box ``((z1lo, z1hi), (z2lo, z2hi))`` certified to contain exactly
        this critical point (None for an exact point or a circle).
    kind : str
        ``maximum``, ``minimum``, ``saddle``, ``degenerate``,
        ``global maximum (degenerate)``, ``circle of maxima``,
        ``circle of minima``, ``circle``.
    certified_by : str
        How existence was established ("exact", "Krawczyk", "IVT on the
        radial profile", "approximate (not certified)").
    J : float or None
        Value of J there.
    radius : float or None
        For a circle: its radius about the radial field's center [m].
    radius_bounds : tuple of float or None
        For a circle: an interval certified to contain its radius [m].
    exact : tuple of str or None
        The exact coordinates (rationals, e.g. ``"2/3"``) where known.
    """

    point: tuple[float, float]
    enclosure: tuple[tuple[float, float], tuple[float, float]] | None
    kind: str
    certified_by: str
    J: float | None = None
    radius: float | None = None
    radius_bounds: tuple[float, float] | None = None
    exact: tuple[str, str] | None = None

    @property
    def certified(self) -> bool:
        """Whether its existence is proved."""
        return not self.certified_by.startswith("approximate")

    @property
    def is_maximizer(self) -> bool:
        """Whether it is a (possibly non-strict) local maximizer."""
        return "maxim" in self.kind

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {"z1": self.point[0], "z2": self.point[1], "kind": self.kind,
                "certified_by": self.certified_by,
                "enclosure": [list(e) for e in self.enclosure] if self.enclosure else None,
                "J": self.J, "radius": self.radius,
                "radius_bounds": list(self.radius_bounds) if self.radius_bounds else None,
                "exact": list(self.exact) if self.exact else None}


@dataclass(frozen=True)
class CriticalSearch:
    """The critical points found in a region.

    Attributes
    ----------
    points : tuple of CriticalPoint
        Certified (and, for the grid method, approximate) critical points.
    complete : bool
        Whether the search proved that there are no others in the region.
    undecided : tuple
        Boxes (or intervals) where the search could not decide.
    boxes : int
        Boxes evaluated.
    method : str
        How they were found.
    """

    points: tuple[CriticalPoint, ...]
    complete: bool
    undecided: tuple = ()
    boxes: int = 0
    method: str = ""


def _mat_inv2(a: float, b: float, c: float, d: float) -> tuple[float, float, float, float] | None:
    det = a * d - b * c
    if not math.isfinite(det) or det == 0 or abs(det) < 1e-300:
        return None
    return d / det, -b / det, -c / det, a / det


def _krawczyk_image(grad: Callable, hess: Callable, X: Sequence[Interval]
                    ) -> list[Interval] | None:
    """K(X) of the Krawczyk operator, or None where it cannot be formed."""
    c = [float(X[0].mid()), float(X[1].mid())]
    gc = grad(exact_ball(c[0]), exact_ball(c[1]))
    hc = hess(exact_ball(c[0]), exact_ball(c[1]))
    H = hess(*X)
    if not all(v.is_finite() for v in (*gc, *hc, *H)):
        return None
    Y = _mat_inv2(float(hc[0].mid()), float(hc[1].mid()), float(hc[1].mid()),
                  float(hc[2].mid()))
    if Y is None:
        return None
    Ym = [[Interval.of(Y[0]), Interval.of(Y[1])], [Interval.of(Y[2]), Interval.of(Y[3])]]
    Hm = [[H[0], H[1]], [H[1], H[2]]]
    dx = [X[0] - c[0], X[1] - c[1]]
    K = []
    for i in range(2):
        # [Krawczyk 1969] K(X) = c - Y g(c) + (I - Y H(X)) (X - c)
        acc = Interval.of(c[i]) - (Ym[i][0] * gc[0] + Ym[i][1] * gc[1])
        for j in range(2):
            m = (1 if i == j else 0) - (Ym[i][0] * Hm[0][j] + Ym[i][1] * Hm[1][j])
            acc = acc + m * dx[j]
        K.append(acc)
    return K


def krawczyk(grad: Callable, hess: Callable, lo: Sequence[float], hi: Sequence[float],
             *, iterations: int = 6) -> tuple[str, tuple | None]:
    """Krawczyk test for a zero of grad J in the box [lo, hi].

    ``K(X) = c - Y g(c) + (I - Y H(X)) (X - c)`` with ``Y`` an approximate
    inverse of the Hessian at the midpoint ``c``. Every zero in X lies in
    K(X); if ``K(X)`` lies in the interior of ``X``, X holds exactly one zero;
    if ``K(X)`` misses ``X``, X holds none.

    Parameters
    ----------
    grad : callable
        Ball function ``(z1, z2) -> [J_z1, J_z2]``.
    hess : callable
        Ball function ``(z1, z2) -> [J_z1z1, J_z1z2, J_z2z2]``.
    lo, hi : sequence of float
        The box, shape (2,) each.
    iterations : int
        Tightening steps (X replaced by the intersection of K(X) and X) after a
        success.

    Returns
    -------
    (verdict, enclosure)
        ``("unique", ((z1lo, z1hi), (z2lo, z2hi)))``, ``("none", None)`` or
        ``("unknown", None)``.
    """
    X = [ball(lo[0], hi[0]), ball(lo[1], hi[1])]
    K = _krawczyk_image(grad, hess, X)
    if K is None:
        return "unknown", None
    if any(not K[i].overlaps(X[i]) for i in range(2)):
        return "none", None
    if not all(K[i].lower() > X[i].lower() and K[i].upper() < X[i].upper() for i in range(2)):
        return "unknown", None
    X = [K[i].intersection(X[i]) for i in range(2)]
    for _ in range(iterations):
        K = _krawczyk_image(grad, hess, X)
        if K is None or any(not K[i].overlaps(X[i]) for i in range(2)):
            break
        X = [K[i].intersection(X[i]) for i in range(2)]
    return "unique", _box_of(X)


def _box_of(X: Sequence[Interval]) -> tuple[tuple[float, float], tuple[float, float]]:
    return ((lower(X[0]), upper(X[0])), (lower(X[1]), upper(X[1])))


def classify_hessian(hess: Callable, enclosure, precision: int = 128) -> str:
    """Type of a critical point from the Hessian's enclosure on a box.

    Parameters
    ----------
    hess : callable
        Ball function ``(z1, z2) -> [J_z1z1, J_z1z2, J_z2z2]``.
    enclosure : ((float, float), (float, float))
        A box containing the point.
    precision : int
        Bits.

    Returns
    -------
    str
        ``maximum`` (negative definite), ``minimum``, ``saddle`` (det < 0) or
        ``degenerate`` (undecided by the enclosure).
    """
    with working_precision(precision):
        H = hess(ball(*enclosure[0]), ball(*enclosure[1]))
        if not all(v.is_finite() for v in H):
            return "degenerate"
        det = H[0] * H[2] - H[1] * H[1]
        if det < 0:
            return "saddle"
        if det > 0 and H[0] < 0:
            return "maximum"
        if det > 0 and H[0] > 0:
            return "minimum"
    return "degenerate"


def _value_at(fn: Callable | None, p: Sequence[float]) -> float | None:
    if fn is None:
        return None
    with working_precision(128):
        v = fn(exact_ball(p[0]), exact_ball(p[1]))[0]
    return float(v.mid()) if v.is_finite() else None


def _dedupe(points: list[CriticalPoint]) -> list[CriticalPoint]:
    out: list[CriticalPoint] = []
    for p in points:
        same = False
        for q in out:
            pe, qe = p.enclosure, q.enclosure
            if pe and qe and all(pe[i][0] <= qe[i][1] and qe[i][0] <= pe[i][1]
                                 for i in range(2)):
                same = True
                break
        if not same:
            out.append(p)
    return out


def critical_points_interval(grad: Callable, hess: Callable, region: Region, *,
                             J: Callable | None = None, max_boxes: int = 20000,
                             krawczyk_width: float | None = None) -> CriticalSearch:
    """All zeros of grad J in the region: exclusion plus Krawczyk, rigorously.

    A box is discarded when the enclosure of J_z1 or of J_z2 excludes 0, or
    when Krawczyk proves it holds no zero; a Krawczyk success certifies exactly
    one zero. Remaining boxes are bisected until the budget is spent.

    Parameters
    ----------
    grad, hess : callable
        Ball functions of (z1, z2): ``[J_z1, J_z2]`` and
        ``[J_z1z1, J_z1z2, J_z2z2]``.
    region : Region
        Where to search.
    J : callable, optional
        Ball function ``(z1, z2) -> [J]`` (to report J at each point).
    max_boxes : int
        Budget.
    krawczyk_width : float, optional
        Try Krawczyk on boxes narrower than this (default: 1/8 of the region).

    Returns
    -------
    CriticalSearch
    """
    lo0 = [region.z1min, region.z2min]
    hi0 = [region.z1max, region.z2max]
    scale = [hi0[0] - lo0[0], hi0[1] - lo0[1]]
    kw = krawczyk_width if krawczyk_width is not None else max(scale) / 8
    stack = [(lo0, hi0)]
    found: list[CriticalPoint] = []
    evaluated = 0
    while stack and evaluated < max_boxes:
        lo, hi = stack.pop()
        if region.box_excluded(lo, hi):
            continue
        evaluated += 1
        g = grad(ball(lo[0], hi[0]), ball(lo[1], hi[1]))
        if all(v.is_finite() for v in g) and (not g[0].contains(0) or not g[1].contains(0)):
            continue
        if max(hi[0] - lo[0], hi[1] - lo[1]) <= kw:
            # inflate by 1/8 on each side: a zero on the box's edge is inside the test box
            wx, wy = (hi[0] - lo[0]) / 8, (hi[1] - lo[1]) / 8
            verdict, enc = krawczyk(grad, hess, (lo[0] - wx, lo[1] - wy),
                                    (hi[0] + wx, hi[1] + wy))
            if verdict == "none":
                continue
            if verdict == "unique" and enc is not None:
                p = (0.5 * (enc[0][0] + enc[0][1]), 0.5 * (enc[1][0] + enc[1][1]))
                found.append(CriticalPoint(p, enc, classify_hessian(hess, enc), "Krawczyk",
                                           _value_at(J, p)))
                continue
        k = _widest(lo, hi, scale)
        stack.extend(_split(list(lo), list(hi), k, frac=_OFF_CENTER))
    pts = _dedupe(found)
    # a zero certified in a box that only touches the region: keep those inside
    inside = [p for p in pts if _enclosure_in_region(p.enclosure, region) is not False]
    undecided = tuple([[[a, b] for a, b in zip(lo, hi, strict=True)] for lo, hi in stack])
    return CriticalSearch(tuple(inside), complete=not stack, undecided=undecided,
                          boxes=evaluated, method="interval exclusion + Krawczyk")


def _enclosure_in_region(enc, region: Region) -> bool | None:
    """True if the enclosure is inside the region, False if outside, None if it straddles."""
    if enc is None:
        return None
    corners = [(enc[0][i], enc[1][j]) for i in (0, 1) for j in (0, 1)]
    ins = [region.contains(*c) for c in corners]
    if all(ins):
        return True
    if not any(ins) and region.box_excluded((enc[0][0], enc[1][0]), (enc[0][1], enc[1][1])):
        return False
    if not any(ins) and (enc[0][1] < region.z1min or enc[0][0] > region.z1max
                         or enc[1][1] < region.z2min or enc[1][0] > region.z2max):
        return False
    return None


def critical_points_grid(grad_np: Callable, hess_np: Callable, grad: Callable, hess: Callable,
                         region: Region, *, J: Callable | None = None, n: int = 201,
                         newton_steps: int = 40) -> CriticalSearch:
    """Critical points from a grid: local minima of |grad J|, Newton, then Krawczyk.

    Every point is reported; those that Krawczyk certifies (in a tiny box
    about the Newton limit) are marked certified, the others approximate. A
    grid search is never complete.

    Parameters
    ----------
    grad_np, hess_np : callable
        Vectorized NumPy functions of (z1, z2): gradient (2 arrays), Hessian
        (3 arrays: J_z1z1, J_z1z2, J_z2z2).
    grad, hess : callable
        The same as ball functions (for the certificate).
    region : Region
        Where to search.
    J : callable, optional
        Ball function ``(z1, z2) -> [J]``.
    n : int
        Grid points per axis.
    newton_steps : int
        Newton iterations per candidate.

    Returns
    -------
    CriticalSearch
    """
    x = np.linspace(region.z1min, region.z1max, n)
    y = np.linspace(region.z2min, region.z2max, n)
    Z1, Z2 = np.meshgrid(x, y, indexing="ij")
    with np.errstate(all="ignore"):
        g1, g2 = (np.broadcast_to(np.asarray(v, dtype=float), Z1.shape)
                  for v in grad_np(Z1, Z2))
        s = g1 * g1 + g2 * g2
    s = np.where(region.mask(Z1, Z2) & np.isfinite(s), s, np.inf)
    pad = np.pad(s, 1, constant_values=np.inf)
    is_min = np.isfinite(s)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == 0 and dj == 0:
                continue
            is_min &= s <= pad[1 + di:1 + di + n, 1 + dj:1 + dj + n]
    cands = np.argwhere(is_min)
    scale = max(region.z1max - region.z1min, region.z2max - region.z2min)
    fin = np.isfinite(s)
    gscale = float(np.sqrt(s[fin].max())) if fin.any() else 1.0
    gscale = gscale if gscale > 0 else 1.0
    found: list[CriticalPoint] = []
    approx: list[tuple[float, float]] = []
    for i, j in cands[:400]:
        p = np.array([Z1[i, j], Z2[i, j]])
        with np.errstate(all="ignore"):
            for _ in range(newton_steps):
                gg = np.array([float(np.asarray(v)) for v in grad_np(p[0], p[1])])
                hh = [float(np.asarray(v)) for v in hess_np(p[0], p[1])]
                H = np.array([[hh[0], hh[1]], [hh[1], hh[2]]])
                if not (np.all(np.isfinite(gg)) and np.all(np.isfinite(H))):
                    break
                step = np.linalg.lstsq(H, gg, rcond=None)[0]
                p = p - step
                if np.linalg.norm(step) < 1e-14 * scale:
                    break
        if not np.all(np.isfinite(p)) or not region.contains(float(p[0]), float(p[1])):
            continue
        with np.errstate(all="ignore"):
            gx, gy = [float(np.asarray(v)) for v in grad_np(p[0], p[1])]
            gp = float(np.hypot(gx, gy))
        if not gp <= 1e-9 * gscale:
            continue  # Newton did not converge to a zero
        if any(abs(p[0] - a) <= 1e-3 * scale and abs(p[1] - b) <= 1e-3 * scale for a, b in approx):
            continue
        approx.append((float(p[0]), float(p[1])))
        cert = None
        for r in (1e-10, 1e-8, 1e-6, 1e-4):
            rr = r * scale
            verdict, enc = krawczyk(grad, hess, [p[0] - rr, p[1] - rr], [p[0] + rr, p[1] + rr])
            if verdict == "unique" and enc is not None:
                cert = enc
                break
        pt = (float(p[0]), float(p[1]))
        if cert is not None:
            found.append(CriticalPoint(pt, cert, classify_hessian(hess, cert), "Krawczyk",
                                       _value_at(J, pt)))
        else:
            found.append(CriticalPoint(pt, None, "degenerate", "approximate (not certified)",
                                       _value_at(J, pt)))
    pts = _dedupe([p for p in found if p.certified])
    pts += [p for p in found if not p.certified]
    return CriticalSearch(tuple(pts), complete=False, boxes=0,
                          method=f"grid {n}x{n}, Newton, Krawczyk")


# --- one dimension (radial profiles) --------------------------------------------


def roots_1d_interval(f: Callable, df: Callable, a: float, b: float, *,
                      max_boxes: int = 4000, tol: float = 1e-12
                      ) -> tuple[list[tuple[float, float]], list]:
    """Isolate the zeros of f on [a, b] rigorously.

    An interval is discarded when f's enclosure excludes 0; it holds exactly
    one zero when f' excludes 0 on it and f changes sign (certified) between
    its endpoints. Others are bisected until the budget is spent.

    Parameters
    ----------
    f, df : callable
        Ball functions of one variable returning ``[f]`` and ``[f']``.
    a, b : float
        The interval.
    max_boxes : int
        Budget.
    tol : float
        Isolating intervals are then narrowed by bisection (certified sign
        changes) to a relative width ``tol``.

    Returns
    -------
    (roots, undecided) : (list of (float, float), list of (float, float))
        Intervals each holding exactly one zero; intervals left undecided.
    """
    stack = [(a, b)]
    roots: list[tuple[float, float]] = []
    evaluated = 0
    while stack and evaluated < max_boxes:
        lo, hi = stack.pop()
        evaluated += 1
        v = f(ball(lo, hi))[0]
        if v.is_finite() and not v.contains(0):
            continue
        dv = df(ball(lo, hi))[0]
        if v.is_finite() and dv.is_finite() and not dv.contains(0):
            fa = f(exact_ball(lo))[0]
            fb = f(exact_ball(hi))[0]
            if (fa < 0 and fb > 0) or (fa > 0 and fb < 0):
                roots.append((lo, hi))
                continue
            if (fa > 0 and fb > 0) or (fa < 0 and fb < 0):
                continue
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            if v.contains(0):
                stack.append((lo, hi))
                break
            continue
        stack.extend([(lo, mid), (mid, hi)])
    roots = [_narrow(f, r, tol) for r in roots]
    roots.sort()
    merged: list[tuple[float, float]] = []
    for r in roots:
        if merged and r[0] <= merged[-1][1] and _same_root(f, merged[-1], r):
            merged[-1] = (merged[-1][0], r[1])
        else:
            merged.append(r)
    return merged, sorted(stack)


def _narrow(f: Callable, r: tuple[float, float], tol: float) -> tuple[float, float]:
    """Bisect an interval with a certified sign change of f down to relative width tol."""
    lo, hi = r
    with working_precision(128):
        flo = f(exact_ball(lo))[0]
        for _ in range(200):
            if hi - lo <= tol * max(1.0, abs(lo)):
                break
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            fm = f(exact_ball(mid))[0]
            if fm.is_zero():
                return mid, mid
            if (fm > 0 and flo < 0) or (fm < 0 and flo > 0):
                hi = mid
            elif (fm > 0 and flo > 0) or (fm < 0 and flo < 0):
                lo, flo = mid, fm
            else:
                break
    return lo, hi


def _same_root(f: Callable, r1: tuple[float, float], r2: tuple[float, float]) -> bool:
    """Two adjacent isolating intervals sharing an endpoint that is itself a zero."""
    v = f(exact_ball(r1[1]))[0]
    return bool(v.contains(0))


def roots_1d_grid(f_np: Callable, f: Callable, a: float, b: float, *, n: int = 2001
                  ) -> list[tuple[float, float]]:
    """Sign changes of f on a grid of [a, b], each confirmed in arb (a zero by the IVT).

    Parameters
    ----------
    f_np : callable
        Vectorized NumPy function of one variable, returning ``[f]``.
    f : callable
        Ball function of one variable returning ``[f]``.
    a, b : float
        The interval.
    n : int
        Grid points.

    Returns
    -------
    list of (float, float)
        Intervals on each of which f has at least one zero (certified).
    """
    x = np.linspace(a, b, n)
    with np.errstate(all="ignore"):
        y = np.broadcast_to(np.asarray(f_np(x)[0], dtype=float), x.shape)
    out = []
    for i in range(n - 1):
        if np.isfinite(y[i]) and np.isfinite(y[i + 1]) and y[i] * y[i + 1] < 0:
            with working_precision(WITNESS_PRECISION):
                fa = f(exact_ball(float(x[i])))[0]
                fb = f(exact_ball(float(x[i + 1])))[0]
            if (fa < 0 and fb > 0) or (fa > 0 and fb < 0):
                out.append((float(x[i]), float(x[i + 1])))
    return out
