"""A run's setup: names resolved to a field, a parameter set, a reading and a compiled loop.

:func:`resolve_setup` turns the names a user gives (law, field, parameter set,
overrides, reading) into a :class:`Setup` (the symbolic closed loop and its
compiled form); :func:`simulate` runs one; :func:`warnings_for` lists the
hypotheses of the propositions that the setup leaves (it still runs). Every
study builds its runs from here.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sourceseek.codegen import generate as codegen
from sourceseek.core.errors import ParameterError
from sourceseek.core.params import (
    FIELD_PARAMETERS,
    LAW_PARAMETERS,
    ParameterSet,
    default_parameter_set,
    get_parameter_set,
)
from sourceseek.core.readings import Reading
from sourceseek.numeric.simulate import (
    DEFAULT_ATOL,
    DEFAULT_METHOD,
    DEFAULT_RTOL,
    Trajectory,
    integrate,
)
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import Field, get_field

__all__ = ["Setup", "hypothesis_warnings", "resolve_setup", "simulate", "warnings_for"]


@dataclass(frozen=True)
class Setup:
    """Everything a run of one closed loop needs, resolved.

    Attributes
    ----------
    law : str
        ``"gradient"`` or ``"esc"``.
    field : Field
        The potential, with parameter values.
    params : ParameterSet
        Parameter values (with ``--set`` overrides applied).
    reading : Reading
        The reading, resolved for the law.
    loop : ClosedLoop
        The symbolic closed loop.
    compiled : CompiledLoop
        Its CasADi form.
    warnings : tuple of str
        Hypotheses of the propositions these choices violate.
    """

    law: str
    field: Field
    params: ParameterSet
    reading: Reading
    loop: model.ClosedLoop
    compiled: codegen.CompiledLoop
    warnings: tuple[str, ...]


def hypothesis_warnings(law: str, fld: Field, params: ParameterSet,
                        reading: Reading | None = None) -> list[str]:
    """Name every hypothesis of the relevant proposition that is violated.

    Parameters
    ----------
    law : str
        Control law.
    fld : Field
        Potential.
    params : ParameterSet
        Parameter values.
    reading : Reading, optional
        Reading (for the phase-locking condition of the ESC law).

    Returns
    -------
    list of str
    """
    out = list(params.warnings())
    name = fld.name if fld.name != "expr" else fld.description
    if not fld.J.free_symbols & {S.z1, S.z2}:
        out.append(f"field {name!r} is constant: its gradient is zero everywhere, so there is "
                   "no source to seek and neither law moves toward one")
    if law == "esc" and not fld.is_quadratic:
        out.append(f"field {name!r} is not quadratic: Proposition 2 assumes a quadratic J "
                   "(eq:quadratic_J)")
    rd = (reading or Reading()).resolved(law)
    if law == "esc" and rd.dither_amplitude == "a_omega0":
        ka = params["k2"] * params["a"]
        if abs(ka) <= 1:
            out.append(f"k2 a = {ka:g}: |k2 a| <= 1, the heading does not phase-lock to the "
                       "dither and the corrected averaged model (sourceseek averaging) does not "
                       "apply")
    return out


def warnings_for(law: str, field: str | Field, *, params: str | ParameterSet | None = None,
                 set_values: Mapping[str, float] | None = None,
                 reading: Reading | Mapping[str, str] | None = None) -> list[str]:
    """The hypothesis warnings of a run, without building the model.

    Parameters
    ----------
    law, field, params, set_values, reading
        As for :func:`resolve_setup`.

    Returns
    -------
    list of str
    """
    fld, ps, rd = _resolve_names(law, field, params, set_values, reading)
    return hypothesis_warnings(law, fld, ps, rd)


def _resolve_names(law, field, params, set_values, reading) -> tuple[Field, ParameterSet,
                                                                   Reading]:
    """Field, parameter set (with overrides) and resolved reading of a run, by name."""
    if law not in LAW_PARAMETERS:
        raise ParameterError(f"law must be 'gradient' or 'esc', got {law!r}")
    set_values = dict(set_values or {})
    fld = field if isinstance(field, Field) else get_field(field)
    fld = fld.with_parameters(set_values)
    if params is None:
        ps = default_parameter_set(law, fld.name)
    elif isinstance(params, ParameterSet):
        ps = params
    else:
        ps = get_parameter_set(params)
    if ps.law != law:
        raise ParameterError(f"parameter set {ps.name!r} is for the {ps.law} law, not {law}")
    law_keys = {k: v for k, v in set_values.items() if k not in FIELD_PARAMETERS}
    # an override that the run cannot use is refused, never dropped without a word
    unused = [k for k in law_keys if k not in LAW_PARAMETERS[law]]
    if unused:
        raise ParameterError(
            f"--set {unused[0]}: the {law} law has no parameter {unused[0]!r} (its parameters: "
            f"{', '.join(LAW_PARAMETERS[law])}; field parameters: {', '.join(FIELD_PARAMETERS)})")
    free = {sym.name for sym in fld.expr.free_symbols}
    unused = [k for k in set_values if k in FIELD_PARAMETERS and k not in free]
    if unused:
        raise ParameterError(
            f"--set {unused[0]}: the field {fld.name!r} has no parameter {unused[0]!r}"
            + (f" (its parameters: {', '.join(sorted(free - {'z1', 'z2'}))})"
               if free - {"z1", "z2"} else " (it has none; quadratic_general has c1, c2, J_star, "
               "z1_star, z2_star)"))
    ps = ps.with_values(**law_keys) if law_keys else ps
    rd = reading if isinstance(reading, Reading) else Reading(**dict(reading or {}))
    return fld, ps, rd.resolved(law)


def resolve_setup(
    law: str,
    field: str | Field,
    *,
    params: str | ParameterSet | None = None,
    set_values: Mapping[str, float] | None = None,
    reading: Reading | Mapping[str, str] | None = None,
) -> Setup:
    """Resolve names and build the model and its numeric form.

    Parameters
    ----------
    law : {"gradient", "esc"}
        Control law.
    field : str or Field
        Field name or expression in z1, z2 (or a Field).
    params : str or ParameterSet, optional
        Parameter set (default: the paper's set for this law and field).
    set_values : mapping of str to float, optional
        Overrides (``k1``, ``omega0``, ``c1``, ...).
    reading : Reading or mapping, optional
        Reading (default: the paper's, per section).

    Returns
    -------
    Setup
    """
    fld, ps, rd = _resolve_names(law, field, params, set_values, reading)
    loop = model.closed_loop(law, fld, rd)
    compiled = codegen.compile_closed_loop(loop)
    return Setup(law, fld, ps, rd, loop, compiled,
                 tuple(hypothesis_warnings(law, fld, ps, rd)))


def simulate(
    law: str,
    field: str | Field,
    ic: Sequence[float],
    *,
    params: str | ParameterSet | None = None,
    set_values: Mapping[str, float] | None = None,
    reading: Reading | Mapping[str, str] | None = None,
    T: float | None = None,
    samples: int = 2000,
    method: str = DEFAULT_METHOD,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> Trajectory:
    """Simulate one closed loop of the paper.

    Parameters
    ----------
    law : {"gradient", "esc"}
        Control law (eq:control_laws or eq:ESC_control_laws).
    field : str or Field
        Field name (``quadratic``, ``cubic_valley``, ``parabolic_valley``,
        ``fan``, ...) or an expression in z1, z2.
    ic : sequence of float
        ``(z1_0 [m], z2_0 [m], theta_0 [deg])``.
    params : str or ParameterSet, optional
        Parameter set (default: the paper's for this law and field).
    set_values : mapping of str to float, optional
        Parameter overrides.
    reading : Reading or mapping, optional
        Reading.
    T : float, optional
        Horizon [s] (default: the parameter set's).
    samples : int
        Number of evenly spaced samples from 0 to T.
    method : {"dop853", "cvodes", "rk4-fixed", "rk4"}
        Integrator (:data:`sourceseek.numeric.simulate.METHODS`; default
        :data:`~sourceseek.numeric.simulate.DEFAULT_METHOD`, as on the command line).
    rtol, atol : float
        Tolerances.

    Returns
    -------
    Trajectory
        With ``t`` (N,), states (N, n), parameters, reading and warnings.

    Examples
    --------
    >>> tr = simulate("gradient", "quadratic", (4, 3, 30), T=100, samples=11)
    >>> round(float(tr.distance_to((0, 0))[-1]), 3)
    0.0
    """
    setup = resolve_setup(law, field, params=params, set_values=set_values, reading=reading)
    horizon = setup.params.T if T is None else T
    return integrate(
        setup.compiled,
        ic,
        setup.params.values,
        horizon,
        samples=samples,
        method=method,
        rtol=rtol,
        atol=atol,
        warnings=setup.warnings,
    )
