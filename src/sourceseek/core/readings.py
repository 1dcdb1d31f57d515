"""Readings: the places where the paper's text admits more than one model.

A *reading* is an explicit, named choice between interpretations of the text.
The default of each reading is the one the equation of the relevant section
states; every output of the toolkit states the reading it used. The list of
ambiguities found in the text, with where each arises, lives here in one place
(:data:`AMBIGUITIES`) so that the report can list them.

This module holds plain data only (no SymPy, no numerics).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

from sourceseek.core.errors import ReadingError

__all__ = [
    "AMBIGUITIES",
    "READING_OPTIONS",
    "Ambiguity",
    "Reading",
    "parse_reading_assignments",
]

#: Allowed values of each reading key. ``grad_perp`` also accepts ``"section"``,
#: meaning "as the section that defines the law states" (resolved per law).
READING_OPTIONS: dict[str, tuple[str, ...]] = {
    "grad_perp": ("section", "minus90", "plus90"),
    "dither_amplitude": ("a_omega0", "a"),
    "washout_init": ("rest", "steady"),
}

#: What ``grad_perp="section"`` resolves to, per control law.
SECTION_GRAD_PERP: dict[str, str] = {
    # [1] eq:crossproduct and the sentence after it: -90 degrees; Sec. IV.B
    # writes grad_perp J = [J_z2, -J_z1], also -90 degrees.
    "gradient": "minus90",
    # [1] eq:widehat_J: grad_perp J_hat = [-J_z2, J_z1], i.e. +90 degrees,
    # as also the block-diagram caption (p2 = <[-J_z2, J_z1], v>).
    "esc": "plus90",
}


@dataclass(frozen=True)
class Reading:
    """One choice for every ambiguity of the model.

    Parameters
    ----------
    grad_perp : {"section", "minus90", "plus90"}
        Orientation of the orthogonal gradient: ``minus90`` is grad J turned by
        -90 degrees, ``[J_z2, -J_z1]`` (eq:crossproduct); ``plus90`` is
        ``[-J_z2, J_z1]`` (eq:widehat_J). ``section`` takes what the section
        defining the law states (gradient law: minus90; ESC law: plus90).
    dither_amplitude : {"a_omega0", "a"}
        Amplitude of the additive dither in eq:hat_J_z1 and eq:hat_J_z2:
        ``a*omega0`` as printed, or ``a``.
    washout_init : {"rest", "steady"}
        Washout filter state at t = 0: ``rest`` (eta(0) = 0, as the Appendix's
        convolution from t = 0 implies, so Delta(0) = J(z(0))) or ``steady``
        (eta(0) = J(z(0)), so Delta(0) = 0).
    """

    grad_perp: str = "section"
    dither_amplitude: str = "a_omega0"
    washout_init: str = "rest"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value not in READING_OPTIONS[f.name]:
                raise ReadingError(
                    f"reading {f.name}={value!r} is not one of "
                    f"{', '.join(READING_OPTIONS[f.name])}"
                )

    def resolved(self, law: str) -> Reading:
        """Return this reading with ``grad_perp="section"`` resolved for `law`.

        Parameters
        ----------
        law : {"gradient", "esc"}
            The control law whose section decides.

        Returns
        -------
        Reading
        """
        if self.grad_perp != "section":
            return self
        return replace(self, grad_perp=SECTION_GRAD_PERP[law])

    def to_dict(self) -> dict[str, str]:
        """Return the reading as a plain ``{key: value}`` dictionary."""
        return asdict(self)

    def updated(self, **changes: str) -> Reading:
        """Return a copy with `changes` applied (validated)."""
        unknown = sorted(set(changes) - set(READING_OPTIONS))
        if unknown:
            raise ReadingError(
                f"unknown reading key {unknown[0]!r} (known: {', '.join(READING_OPTIONS)})"
            )
        return replace(self, **changes)


def parse_reading_assignments(items: list[str] | None, base: Reading | None = None) -> Reading:
    """Parse ``key=value`` strings (CLI ``--reading``) into a :class:`Reading`.

    Parameters
    ----------
    items : list of str or None
        Assignments such as ``["grad_perp=plus90", "washout_init=steady"]``.
    base : Reading, optional
        Reading to start from (default: all defaults).

    Returns
    -------
    Reading

    Raises
    ------
    ReadingError
        On a malformed assignment, unknown key or value, or a key given twice.
    """
    changes: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise ReadingError(f"malformed --reading {item!r}: expected key=value")
        if key in changes:
            raise ReadingError(f"reading {key!r} given twice")
        changes[key] = value
    return (base or Reading()).updated(**changes)


@dataclass(frozen=True)
class Ambiguity:
    """A place where the paper's text admits more than one model.

    Attributes
    ----------
    key : str
        Identifier. Where it is exposed as a reading, the reading key.
    where : str
        Where it arises in the text (equation label, section, caption).
    issue : str
        What the text says, and why it is ambiguous or inconsistent.
    options : tuple of str
        The readings it admits ("" when it is a finding, not an option).
    default : str
        The toolkit's default, and why.
    """

    key: str
    where: str
    issue: str
    options: tuple[str, ...]
    default: str


AMBIGUITIES: tuple[Ambiguity, ...] = (
    Ambiguity(
        key="grad_perp",
        where="eq:crossproduct and the sentence after it; Sec. IV.B; eq:widehat_J; Fig. 2",
        issue=(
            "eq:crossproduct with the sentence after it, and the sensor section, define "
            "grad_perp J as grad J turned by -90 degrees, [J_z2, -J_z1]; eq:widehat_J and "
            "the block-diagram caption use [-J_z2, J_z1], which is +90 degrees and "
            "violates eq:crossproduct."
        ),
        options=("minus90", "plus90"),
        default="as each section states: minus90 for the gradient law, plus90 for ESC",
    ),
    Ambiguity(
        key="dither_amplitude",
        where="eq:hat_J_z1, eq:hat_J_z2; Fig. 2 description",
        issue=(
            "The additive dither in the gradient estimate is printed as a*omega0*cos(omega0 t). "
            "The Appendix's shifted variables z1 - a sin(omega0 t) presume a position dither of "
            "amplitude a, which a fully actuated point would get from a velocity dither "
            "a*omega0*cos; the unicycle only moves along its heading, so neither amplitude "
            "produces that position dither. A reader may also take the amplitude to be a."
        ),
        options=("a_omega0", "a"),
        default="a_omega0, as printed in eq:hat_J_z1",
    ),
    Ambiguity(
        key="washout_init",
        where="Appendix, definition of e(t) and eq:delta; Sec. V",
        issue=(
            "The paper never states the washout filter's initial state. The Appendix writes its "
            "output as a convolution from t = 0 (filter at rest, Delta(0) = J(z(0))); a filter "
            "that had been running before t = 0 would start with Delta(0) = 0."
        ),
        options=("rest", "steady"),
        default="rest, as the Appendix's convolution from t = 0 implies",
    ),
    Ambiguity(
        key="theta_star",
        where="Appendix, averaged z~1, z~2, theta~ equations and the final matrix",
        issue=(
            "z3 = cos(theta~ + theta*) is replaced by cos(theta~_avg) in the averaged equations, "
            "which is right only for theta* = 0."
        ),
        options=(),
        default="finding: the toolkit's derivation keeps theta* and reports the difference",
    ),
    Ambiguity(
        key="theta_avg_sign",
        where="eq:tilde_theta versus eq:theta_avg_dot",
        issue=(
            "eq:tilde_theta carries a leading minus sign, -(1/omega0) k2 (-J_z2 z3 + J_z1 z4); "
            "the integrand of eq:theta_avg_dot drops it."
        ),
        options=(),
        default="finding: checked symbolically in the Prop. 2 proof",
    ),
    Ambiguity(
        key="first_delta_typo",
        where="eq:first_delta, the c2 term",
        issue="The cross term of (z~2 - a cos)^2 sin is written with z~1 instead of z~2.",
        options=(),
        default="finding: it integrates to zero either way; checked in the Prop. 2 proof",
    ),
    Ambiguity(
        key="z_avg_window",
        where="definition of z_{i,avg} before Proposition 2",
        issue="The averaging window holds k periods, with k left free (k > 0).",
        options=(),
        default="k = 1 (one dither period) for the averaging-error study",
    ),
    Ambiguity(
        key="settling_time",
        where="Sec. V.A (T_s) and the captions of the T_s boxplots",
        issue=(
            "T_s is 'the time to settle ... to within 20% of the source location' in the text and "
            "'the time for robot approaching the final 20% distance from the source' in the "
            "captions: first entry into the ball of 20% of the initial distance, or the last "
            "entry after which the robot stays inside."
        ),
        options=("first_entry", "settle"),
        default="first_entry, the captions' wording",
    ),
    Ambiguity(
        key="box_w_amplitude",
        where="caption of Fig. box_w",
        issue="The caption gives a = 2 where every other ESC simulation uses a = 0.2.",
        options=("2", "0.2"),
        default="a = 2, as the caption states",
    ),
    Ambiguity(
        key="random_initial_positions",
        where="Sec. V (T_s boxplots, 100 random initial positions)",
        issue="The distribution of the random initial positions is not given.",
        options=(),
        default="stated by each study that draws them (region and seed in its output)",
    ),
    Ambiguity(
        key="dirty_derivative",
        where="Sec. IV.B, Delta J(t_k)",
        issue=(
            "The formula writes S_r(t_k - 1) for S_r(t_{k-1}), and divides by the distance "
            "travelled, which vanishes when the robot has not moved (released at rest it is "
            "0/0, and with Delta J = 0 the robot never starts); what it estimates is the "
            "signed rate of change of S_r along the path, a directional derivative, not |grad J|."
        ),
        options=("abs", "signed"),
        default="S_r(t_{k-1}) with a guard for zero displacement, |Delta J|, and a start-up "
                "value (sourceseek lab --magnitude)",
    ),
    Ambiguity(
        key="airflow_sign",
        where="Sec. III.B (the wind direction in line with grad J) and Sec. IV.B",
        issue=(
            "The airflow points away from the fan, i.e. down the slope of the wind speed where "
            "it decreases with distance; the text says the wind direction is 'in line with' "
            "grad J without saying whether the estimate takes grad J along or against it."
        ),
        options=("against", "along"),
        default="against the airflow (the reading under which the lab robot seeks the fan; "
                "sourceseek lab --sign-relation)",
    ),
)
