"""Frozen, validated parameter sets: every parameter set of the paper, by name.

A :class:`ParameterSet` bundles the gains of one control law, the field it was
run on, the initial conditions and the horizon, with the place in the paper it
comes from. Invalid values (NaN, infinities, non-positive frequencies or
horizons, malformed numbers) raise :class:`~sourceseek.core.errors.ParameterError`
naming the parameter. Values that are valid numbers but violate a hypothesis of
a proposition (``k1 <= 0``, ...) are accepted; :meth:`ParameterSet.warnings`
names each violated assumption so that every output can carry it.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
.. [2] M. Stokroos, nexus_base_ros (2020), ``src/nexus_base_controller.cpp``,
   https://github.com/MartinStokroos/nexus_base_ros (the Nexus wheel-base controller).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from sourceseek.core.errors import ParameterError, UnknownNameError

__all__ = [
    "FAN_FIT",
    "FIELD_PARAMETERS",
    "NEXUS",
    "NEXUS_DITHER_LIMIT",
    "NEXUS_WHEEL_LOOP_PERIOD",
    "PARAMETER_SETS",
    "SENSOR_CALIBRATION",
    "SETTABLE",
    "SWEEPS",
    "TS_FRACTION",
    "FanFit",
    "InitialCondition",
    "NexusRobot",
    "ParameterSet",
    "SensorCalibration",
    "Sweep",
    "check_finite",
    "check_positive",
    "default_parameter_set",
    "get_parameter_set",
    "parse_number",
    "parse_set_assignments",
]

#: Parameters each law needs.
LAW_PARAMETERS: dict[str, tuple[str, ...]] = {
    "gradient": ("k1", "k2"),
    "esc": ("k1", "k2", "a", "h", "C_z1", "C_z2", "omega0"),
}
#: Parameters that are frequencies or rates and must be strictly positive.
POSITIVE_PARAMETERS = frozenset({"omega0", "h"})
#: Parameters of the quadratic map, [1] eq:quadratic_J (the field parameters).
FIELD_PARAMETERS: tuple[str, ...] = ("c1", "c2", "J_star", "z1_star", "z2_star")
#: Every name ``--set`` accepts: the design parameters of the laws ([1] eq:control_laws,
#: eq:ESC_control_laws) and the field parameters
#: (:data:`sourceseek.symbolic.symbols.PARAMETER_NAMES` is this tuple).
SETTABLE: tuple[str, ...] = (*LAW_PARAMETERS["esc"], *FIELD_PARAMETERS)

#: The T_s ball as a fraction of the initial distance to the source, [1] Sec. V.A: "the
#: time to settle ... to within 20% of the source location" (and the captions of Fig.
#: 'boxplot of k', Fig. 'box_w' and Fig. 'box_exp': "the final 20% distance").
TS_FRACTION = 0.2
#: The highest dither frequency the Nexus robot could run [rad/s], [1] Sec. VI.B:
#: "implementing the dither frequency higher than 2 rad/s was not possible due to the
#: hardware and physical limitation of the wheels".
NEXUS_DITHER_LIMIT = 2.0
#: Period of the Nexus wheel-speed loop (PID at 20 Hz) [s]: the robot of [1] Sec. VI.A;
#: the value is [2] nexus_base_controller.cpp ``LOOP_RATE 20``, ``TS (1/20.0)``.
NEXUS_WHEEL_LOOP_PERIOD = 0.05

_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


def parse_number(text: str, name: str) -> float:
    """Parse a decimal number strictly.

    Parameters
    ----------
    text : str
        The text, e.g. ``"0.2"`` or ``"-1e-3"``. Hex, underscores, ``nan`` and
        ``inf`` are refused.
    name : str
        What the number is, for the error message.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        If `text` is not a finite decimal number.
    """
    s = text.strip()
    if not _NUMBER.match(s):
        raise ParameterError(f"{name}: {text!r} is not a number")
    value = float(s)
    if not math.isfinite(value):
        raise ParameterError(f"{name}: {text!r} is not a finite number")
    return value


def check_finite(name: str, value: object) -> float:
    """Return `value` as a float, or raise if it is not a finite real number.

    Parameters
    ----------
    name : str
        Parameter name, for the message.
    value : object
        Candidate value.

    Returns
    -------
    float
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            import numpy as np

            if isinstance(value, np.generic) and np.isrealobj(value):
                value = float(value)  # type: ignore[arg-type]
            else:
                raise TypeError
        except TypeError:
            raise ParameterError(f"{name} must be a real number, got {value!r}") from None
    x = float(value)  # type: ignore[arg-type]
    if math.isnan(x):
        raise ParameterError(f"{name} is NaN")
    if math.isinf(x):
        raise ParameterError(f"{name} is infinite")
    return x


def check_positive(name: str, value: object) -> float:
    """Return `value` as a float, or raise if it is not finite and > 0.

    Parameters
    ----------
    name : str
        Parameter name, for the message.
    value : object
        Candidate value.

    Returns
    -------
    float
    """
    x = check_finite(name, value)
    if x <= 0:
        raise ParameterError(f"{name} must be positive, got {x:g}")
    return x


def parse_set_assignments(items: Iterable[str] | None) -> dict[str, float]:
    """Parse CLI ``--set key=value`` items.

    Parameters
    ----------
    items : iterable of str or None
        Assignments such as ``["k1=0.5", "omega0=100"]``.

    Returns
    -------
    dict
        ``{name: value}``.

    Raises
    ------
    ParameterError
        Malformed assignment, unknown key, key given twice, bad number.
    """
    out: dict[str, float] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"malformed --set {item!r}: expected key=value")
        if key not in SETTABLE:
            known = ", ".join(SETTABLE)
            raise ParameterError(f"unknown parameter {key!r} in --set (known: {known})")
        if key in out:
            raise ParameterError(f"parameter {key!r} given twice in --set")
        out[key] = parse_number(value, key)
        if key in POSITIVE_PARAMETERS:
            check_positive(key, out[key])
    return out


@dataclass(frozen=True)
class InitialCondition:
    """Initial position and heading of the robot.

    Parameters
    ----------
    z1, z2 : float
        Initial position [m].
    theta_deg : float
        Initial heading [degrees], as the paper gives it.
    """

    z1: float
    z2: float
    theta_deg: float

    def __post_init__(self) -> None:
        for name in ("z1", "z2", "theta_deg"):
            object.__setattr__(self, name, check_finite(f"initial {name}", getattr(self, name)))

    @property
    def theta(self) -> float:
        """Initial heading [rad]."""
        return math.radians(self.theta_deg)

    def as_tuple(self) -> tuple[float, float, float]:
        """Return ``(z1, z2, theta_rad)``."""
        return (self.z1, self.z2, self.theta)


def _ics(*triples: tuple[float, float, float]) -> tuple[InitialCondition, ...]:
    return tuple(InitialCondition(*t) for t in triples)


@dataclass(frozen=True)
class ParameterSet:
    """The parameters of one simulation setting of the paper.

    Parameters
    ----------
    name : str
        Registry name.
    law : {"gradient", "esc"}
        Control law: projected gradient ascent (eq:control_laws) or ESC
        (eq:ESC_control_laws).
    values : mapping of str to float
        Parameter values by symbol name (``k1``, ``k2``, ``a``, ``h``,
        ``C_z1``, ``C_z2``, ``omega0``, ...).
    field : str
        Name of the potential field (see :mod:`sourceseek.symbolic.fields`).
    initial_conditions : tuple of InitialCondition
        The initial conditions the paper uses with this set.
    T : float
        Horizon [s].
    source : str
        Where in the paper the values come from.
    """

    name: str
    law: str
    values: Mapping[str, float]
    field: str
    initial_conditions: tuple[InitialCondition, ...] = ()
    T: float = 50.0
    source: str = ""

    def __post_init__(self) -> None:
        if self.law not in LAW_PARAMETERS:
            raise ParameterError(f"law must be 'gradient' or 'esc', got {self.law!r}")
        vals: dict[str, float] = {}
        for key, value in dict(self.values).items():
            if key not in SETTABLE:
                raise ParameterError(f"unknown parameter {key!r}")
            vals[key] = check_finite(key, value)
            if key in POSITIVE_PARAMETERS:
                check_positive(key, vals[key])
        missing = [k for k in LAW_PARAMETERS[self.law] if k not in vals]
        if missing:
            raise ParameterError(f"parameter set {self.name!r} lacks {', '.join(missing)}")
        object.__setattr__(self, "values", MappingProxyType(vals))
        object.__setattr__(self, "T", check_positive("T (horizon)", self.T))
        object.__setattr__(self, "initial_conditions", tuple(self.initial_conditions))

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    def with_values(self, **updates: float) -> ParameterSet:
        """Return a validated copy with some values replaced.

        Parameters
        ----------
        **updates : float
            New values by parameter name.

        Returns
        -------
        ParameterSet
        """
        vals = dict(self.values)
        vals.update(updates)
        return replace(self, values=vals)

    def with_horizon(self, T: float) -> ParameterSet:
        """Return a copy with horizon `T` [s] (validated)."""
        return replace(self, T=T)

    def warnings(self) -> list[str]:
        """Name each hypothesis of the paper's propositions these values violate.

        Returns
        -------
        list of str
            One sentence per violated assumption; empty when none is.
        """
        v = self.values
        out = []
        for k in ("k1", "k2"):
            if k in v and v[k] <= 0:
                out.append(f"{k} = {v[k]:g} <= 0: Propositions 1 and 2 assume {k} > 0")
        if self.law == "esc":
            for k in ("a", "C_z1", "C_z2"):
                if v[k] <= 0:
                    out.append(f"{k} = {v[k]:g} <= 0: Proposition 2 assumes {k} > 0")
        return out

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready description."""
        return {
            "name": self.name,
            "law": self.law,
            "values": dict(self.values),
            "field": self.field,
            "T": self.T,
            "initial_conditions": [
                [ic.z1, ic.z2, ic.theta_deg] for ic in self.initial_conditions
            ],
            "source": self.source,
        }


@dataclass(frozen=True)
class Sweep:
    """A family of runs of the paper that varies one parameter.

    Parameters
    ----------
    name : str
        Registry name.
    base : str
        Name of the :class:`ParameterSet` the sweep starts from.
    parameter : str
        The parameter varied.
    values : tuple of float
        Its values (empty when the paper does not give them).
    horizons : tuple of float
        Horizon [s] per value, where the paper gives one (else empty).
    source : str
        Where in the paper the sweep is.
    overrides : mapping of str to float
        Values that differ from the base set for the whole sweep.
    """

    name: str
    base: str
    parameter: str
    values: tuple[float, ...]
    horizons: tuple[float, ...] = ()
    source: str = ""
    overrides: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.horizons and len(self.horizons) != len(self.values):
            raise ParameterError(f"sweep {self.name!r}: one horizon per value expected")
        for x in self.values:
            check_finite(self.parameter, x)
            if self.parameter in POSITIVE_PARAMETERS:
                check_positive(self.parameter, x)
        for T in self.horizons:
            check_positive("T (horizon)", T)
        object.__setattr__(self, "overrides", MappingProxyType(dict(self.overrides)))

    def parameter_sets(self) -> list[ParameterSet]:
        """Return one :class:`ParameterSet` per value of the sweep."""
        base = get_parameter_set(self.base).with_values(**self.overrides)
        out = []
        for i, x in enumerate(self.values):
            ps = base.with_values(**{self.parameter: x})
            if self.horizons:
                ps = ps.with_horizon(self.horizons[i])
            out.append(replace(ps, name=f"{self.name}[{self.parameter}={x:g}]"))
        return out


@dataclass(frozen=True)
class NexusRobot:
    """Geometry of the Nexus mecanum robot, [1] Table I.

    Parameters
    ----------
    r : float
        Wheel radius [m].
    d_W : float
        Distance between left and right wheels [m].
    d_L : float
        Distance between front and rear wheels [m].
    """

    r: float = 0.05
    d_W: float = 0.3
    d_L: float = 0.3

    def __post_init__(self) -> None:
        for name in ("r", "d_W", "d_L"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))


@dataclass(frozen=True)
class FanFit:
    """The fitted wind-speed polynomial of the lab, [1] eq:fitted_poly.

    ``v(R) = p4 R^4 + p3 R^3 + p2 R^2 + p1 R + p0`` with ``R = r_f / d``.

    Parameters
    ----------
    r_f : float
        Fan blade radius [m].
    coefficients : tuple of float
        ``(p4, p3, p2, p1, p0)``, highest power first [m/s].
    d_min : float
        Inner radius of the active area [m] (the paper uses d >= 0.5 m).
    center : tuple of float
        Fan position [m] (the paper's maps put it at the origin).
    """

    r_f: float = 0.45
    coefficients: tuple[float, ...] = (68.54, -102.80, 36.13, 6.41, -0.34)
    d_min: float = 0.5
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        check_positive("r_f", self.r_f)
        check_positive("d_min", self.d_min)
        if len(self.coefficients) != 5:
            raise ParameterError("fan fit needs five coefficients (fourth-order polynomial)")
        for i, c in enumerate(self.coefficients):
            check_finite(f"fan coefficient p{4 - i}", c)
        for i, c in enumerate(self.center):
            check_finite(f"fan center[{i}]", c)


@dataclass(frozen=True)
class SensorCalibration:
    """Linear calibration of one airflow sensor, [1] Sec. VI.A.

    ``S = gain * dR / R0``.

    Parameters
    ----------
    gain : float
        Calibration slope [m/s per unit relative resistance change].
    R0 : float
        Nominal resistance [ohm].
    """

    gain: float = 23.80
    R0: float = 47600.0

    def __post_init__(self) -> None:
        check_finite("calibration gain", self.gain)
        check_positive("R0", self.R0)


NEXUS = NexusRobot()
FAN_FIT = FanFit()
SENSOR_CALIBRATION = SensorCalibration()

_QUAD_ICS = _ics((4, 3, 30), (-3, 3, 45), (-2, -4, 60), (3, -2, 90))
_CUBIC_ICS = _ics((0.9, 0.6, 30), (-0.7, 0.6, 45), (-0.5, -0.9, 60), (0.8, -0.5, 90))
_ESC_QUAD_ICS = _ics((-7, 6, 90), (6, 8, 30))
_ESC_NONQ_ICS = _ics((-1, 2, -60), (1.5, 2.5, -90))
_FIG_TRAJ = "Fig. 'Trajectories of robot from four different initial positions'"
_FIG_NONQ = "Fig. 'four trajectories in non-quadratic'"
_ESC_QUAD = dict(a=0.2, h=3.0, C_z1=0.5, C_z2=0.5, omega0=10.0, k1=1.0, k2=20.0)
_ESC_NONQ = dict(a=0.2, h=2.0, C_z1=0.1, C_z2=0.1, omega0=10.0, k1=1.0, k2=20.0)
_ESC_EXP = dict(a=0.8, h=0.5, C_z1=0.2, C_z2=0.2, omega0=0.6, k1=1.0, k2=20.0)

PARAMETER_SETS: dict[str, ParameterSet] = {
    ps.name: ps
    for ps in (
        ParameterSet("grad_quadratic_a", "gradient", {"k1": 1.0, "k2": 1.0}, "quadratic",
                     _QUAD_ICS, 1000.0, f"Sec. V.A, {_FIG_TRAJ} (a)"),
        ParameterSet("grad_quadratic_b", "gradient", {"k1": 1.0, "k2": 10.0}, "quadratic",
                     _QUAD_ICS, 100.0, f"Sec. V.A, {_FIG_TRAJ} (b)"),
        ParameterSet("grad_quadratic_c", "gradient", {"k1": 0.1, "k2": 10.0}, "quadratic",
                     _QUAD_ICS, 50.0, f"Sec. V.A, {_FIG_TRAJ} (c)"),
        ParameterSet("grad_cubic_a", "gradient", {"k1": 1.0, "k2": 20.0}, "cubic_valley",
                     _CUBIC_ICS, 100.0, f"Sec. V.A, {_FIG_NONQ} (a)"),
        ParameterSet("grad_cubic_b", "gradient", {"k1": 0.1, "k2": 20.0}, "cubic_valley",
                     _CUBIC_ICS, 50.0, f"Sec. V.A, {_FIG_NONQ} (b)"),
        ParameterSet("grad_cubic_c", "gradient", {"k1": 0.1, "k2": 5.0}, "cubic_valley",
                     _CUBIC_ICS, 500.0, f"Sec. V.A, {_FIG_NONQ} (c)"),
        ParameterSet("grad_boxplot_k1", "gradient", {"k1": 0.5, "k2": 10.0}, "quadratic",
                     (), 100.0, "Fig. 'boxplot of k' (a): k2 = 10 fixed, k1 varied"),
        ParameterSet("grad_boxplot_k2", "gradient", {"k1": 0.5, "k2": 10.0}, "quadratic",
                     (), 100.0, "Fig. 'boxplot of k' (b): k1 = 0.5 fixed, k2 varied"),
        ParameterSet("esc_quadratic", "esc", _ESC_QUAD, "quadratic", _ESC_QUAD_ICS, 50.0,
                     "Sec. V.B, Fig. 'Trajectories of robot in quadratic map' (a), (b); "
                     "horizon from Fig. 'four w' (b)"),
        ParameterSet("esc_parabolic", "esc", _ESC_NONQ, "parabolic_valley", _ESC_NONQ_ICS, 350.0,
                     "Sec. V.B, Fig. 'Trajectories of robot in quadratic map' (c), (d); "
                     "horizon from Fig. 'four-w-non' (b)"),
        ParameterSet("esc_box_w", "esc", {**_ESC_QUAD, "a": 2.0}, "quadratic", (), 50.0,
                     "Fig. 'box_w' caption: k1 = 1, k2 = 20, a = 2 (other values from Sec. V.B)"),
        ParameterSet("esc_experiment", "esc", _ESC_EXP, "fan", (), 300.0,
                     "Sec. VI.B: a = 0.8, h = 0.5, C = 0.2, k1 = 1, k2 = 20"),
        ParameterSet("grad_experiment", "gradient", {"k1": 1.0, "k2": 20.0}, "fan", (), 100.0,
                     "Sec. VI.B: k1 = 1, k2 = 20"),
    )
}

SWEEPS: dict[str, Sweep] = {
    s.name: s
    for s in (
        Sweep("esc_quadratic_omega0", "esc_quadratic", "omega0", (3.0, 10.0, 60.0, 100.0),
              (20.0, 50.0, 350.0, 3500.0), "Fig. 'four w' and Fig. 'p_t_ESC_w_z'"),
        Sweep("esc_parabolic_omega0", "esc_parabolic", "omega0", (2.0, 10.0, 50.0, 80.0),
              (50.0, 350.0, 1500.0, 3000.0), "Fig. 'four-w-non' and Fig. 'p_t_ESC_w_z_n'"),
        Sweep("esc_experiment_omega0", "esc_experiment", "omega0", (0.2, 0.4, 0.6, 1.5),
              (), "Sec. VI.B, Fig. 'Experiment_2' and Fig. 'box_exp'"),
    )
}


def get_parameter_set(name: str) -> ParameterSet:
    """Return the paper's parameter set called `name`.

    Parameters
    ----------
    name : str
        One of :data:`PARAMETER_SETS`.

    Returns
    -------
    ParameterSet

    Raises
    ------
    UnknownNameError
        If no set has that name.
    """
    try:
        return PARAMETER_SETS[name]
    except KeyError:
        raise UnknownNameError(
            f"unknown parameter set {name!r} (known: {', '.join(PARAMETER_SETS)})"
        ) from None


def default_parameter_set(law: str, field_name: str) -> ParameterSet:
    """Return the paper's default set for `law` on the field `field_name`.

    The set whose field matches is taken; otherwise the law's quadratic-map set
    of Sec. V (``grad_quadratic_b`` or ``esc_quadratic``).

    Parameters
    ----------
    law : {"gradient", "esc"}
        Control law.
    field_name : str
        Name of the field.

    Returns
    -------
    ParameterSet
    """
    if law not in LAW_PARAMETERS:
        raise ParameterError(f"law must be 'gradient' or 'esc', got {law!r}")
    preferred = {
        ("gradient", "quadratic"): "grad_quadratic_b",
        ("gradient", "cubic_valley"): "grad_cubic_a",
        ("gradient", "fan"): "grad_experiment",
        ("esc", "quadratic"): "esc_quadratic",
        ("esc", "parabolic_valley"): "esc_parabolic",
        ("esc", "fan"): "esc_experiment",
    }
    name = preferred.get((law, field_name))
    if name is None:
        name = "grad_quadratic_b" if law == "gradient" else "esc_quadratic"
    return PARAMETER_SETS[name]
