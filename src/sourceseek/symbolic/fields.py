"""Potential fields J(z1, z2): the paper's maps, the fitted fan field, user fields.

Every field is a SymPy expression in ``z1, z2`` (and possibly parameters of
the quadratic map ``c1, c2, J_star, z1_star, z2_star``). User fields are parsed
by the whitelist parser of :mod:`sourceseek.symbolic.exprparse`, never evaluated.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from fractions import Fraction
from types import MappingProxyType
from typing import cast

import sympy as sp

from sourceseek.core import params as P
from sourceseek.core.errors import ParameterError, UnknownNameError
from sourceseek.core.params import FAN_FIT, FanFit, check_finite
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.exprparse import parse_expression

__all__ = [
    "FIELDS",
    "Field",
    "fan_field",
    "get_field",
    "gradient",
    "hessian",
]

#: The symbols of the quadratic map's parameters, [1] eq:quadratic_J
#: (:data:`sourceseek.core.params.FIELD_PARAMETERS`).
FIELD_PARAMETERS = tuple(S.by_name(name) for name in P.FIELD_PARAMETERS)


def gradient(expr: sp.Expr) -> sp.Matrix:
    """Gradient of `expr` in (z1, z2) as a 2x1 column.

    Parameters
    ----------
    expr : sympy.Expr
        A field J(z1, z2).

    Returns
    -------
    sympy.Matrix
        Shape (2, 1).
    """
    return sp.Matrix([sp.diff(expr, S.z1), sp.diff(expr, S.z2)])


def hessian(expr: sp.Expr) -> sp.Matrix:
    """Hessian of `expr` in (z1, z2).

    Parameters
    ----------
    expr : sympy.Expr
        A field J(z1, z2).

    Returns
    -------
    sympy.Matrix
        Shape (2, 2).
    """
    return sp.hessian(expr, (S.z1, S.z2))


@dataclass(frozen=True)
class Field:
    """A potential field J(z1, z2) with a known maximum at the source.

    Parameters
    ----------
    name : str
        Registry name (``"expr"`` for a user expression).
    expr : sympy.Expr
        J in terms of ``z1, z2`` and possibly field parameters.
    description : str
        One line, in the paper's words.
    source : str
        Where the paper defines or uses it (section, equation label).
    parameters : mapping of sympy.Symbol to float
        Values of the field parameters that appear in `expr`.
    maximizer : tuple of float or None
        The source location, where known.
    active_region : str
        Description of where the field is meant to be used ("" = the plane).
    d_min : float or None
        For a radial field: inner radius [m] of the active area about
        `center`.
    center : tuple of float
        Center of a radial field [m].
    """

    name: str
    expr: sp.Expr
    description: str = ""
    source: str = ""
    parameters: Mapping[sp.Symbol, float] = field(default_factory=dict)
    maximizer: tuple[float, float] | None = None
    active_region: str = ""
    d_min: float | None = None
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        free = self.expr.free_symbols - {S.z1, S.z2} - set(self.parameters)
        if free:
            names = ", ".join(sorted(s.name for s in free))
            raise ParameterError(f"field {self.name!r}: no value for parameter(s) {names}")

    @property
    def J(self) -> sp.Expr:
        """The field with its parameter values substituted."""
        return self.expr.subs(dict(self.parameters)) if self.parameters else self.expr

    def with_parameters(self, values: Mapping[str, float]) -> Field:
        """Return a copy with field-parameter values replaced.

        Parameters
        ----------
        values : mapping of str to float
            By parameter name (``c1``, ``c2``, ``J_star``, ``z1_star``,
            ``z2_star``); names the field does not use are ignored.

        Returns
        -------
        Field
        """
        params = dict(self.parameters)
        for sym in FIELD_PARAMETERS:
            if sym.name in values and sym in self.expr.free_symbols:
                params[sym] = check_finite(sym.name, values[sym.name])
        maximizer = self.maximizer
        if self.name == "quadratic_general":
            maximizer = (float(params[S.z1_star]), float(params[S.z2_star]))
        return replace(self, parameters=params, maximizer=maximizer)

    def gradient(self) -> sp.Matrix:
        """Gradient of :attr:`J`, shape (2, 1)."""
        return gradient(self.J)

    def hessian(self) -> sp.Matrix:
        """Hessian of :attr:`J`, shape (2, 2)."""
        return hessian(self.J)

    @property
    def is_polynomial(self) -> bool:
        """Whether :attr:`J` is a polynomial in z1, z2."""
        return bool(self.J.is_polynomial(S.z1, S.z2))

    @property
    def is_quadratic(self) -> bool:
        """Whether :attr:`J` is a polynomial of total degree at most 2 in z1, z2."""
        return self.is_polynomial and sp.Poly(self.J, S.z1, S.z2).total_degree() <= 2

    def domain_guards(self) -> list[tuple[sp.Expr, str]]:
        """Where J or its derivatives are undefined: one guard per singular factor.

        Returns
        -------
        list of (sympy.Expr, str)
            ``(g, "nonzero")`` for a denominator g (J is singular where g = 0)
            and ``(g, "positive")`` for the argument of a logarithm or of a
            fractional power (J is undefined or not differentiable where
            g <= 0). A trajectory that crosses a guard has left the field's
            domain; :mod:`sourceseek.numeric.simulate` stops it there.
        """
        out: list[tuple[sp.Expr, str]] = []
        for node in sp.preorder_traversal(self.J):
            if isinstance(node, sp.Pow) and node.base.free_symbols:
                ex = node.exp
                if ex.is_number and not ex.is_integer:
                    out.append((node.base, "positive"))
                elif ex.is_number and ex.is_negative:
                    out.append((node.base, "nonzero"))
            elif isinstance(node, sp.log) and node.args[0].free_symbols:
                out.append((node.args[0], "positive"))
            elif isinstance(node, sp.tan) and node.args[0].free_symbols:
                out.append((sp.cos(node.args[0]), "nonzero"))
        seen, unique = set(), []
        for g, kind in out:
            if (g, kind) not in seen:
                seen.add((g, kind))
                unique.append((g, kind))
        return unique

    def smoothness_guards(self) -> list[tuple[sp.Expr, str]]:
        """Where J is defined but not twice differentiable: one guard per kink.

        Returns
        -------
        list of (sympy.Expr, str)
            ``(g, "nonzero")`` for the argument of ``abs`` (and of ``sign``,
            ``Heaviside``, ``Min``/``Max`` differences): J has a kink where g = 0, so
            the hypothesis "J twice differentiable" of Proposition 1 fails there.
            The integrator does not stop at a kink (the closed loop is still
            defined), so these are apart from :meth:`domain_guards`.
        """
        out: list[tuple[sp.Expr, str]] = []
        for node in sp.preorder_traversal(self.J):
            if isinstance(node, (sp.Abs, sp.sign, sp.Heaviside)) and node.args[0].free_symbols:
                out.append((node.args[0], "nonzero"))
            elif isinstance(node, (sp.Min, sp.Max)) and node.free_symbols:
                a0, *rest = node.args
                out += [(a0 - r, "nonzero") for r in rest]
        return list(dict.fromkeys(out))

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready description."""
        return {
            "name": self.name,
            "expression": sp.sstr(self.J),
            "source": self.source,
            "maximizer": list(self.maximizer) if self.maximizer is not None else None,
            "active_region": self.active_region,
        }


def _exact(x: float) -> sp.Rational:
    f = Fraction(repr(float(x)))
    return sp.Rational(f.numerator, f.denominator)


def fan_field(fit: FanFit = FAN_FIT) -> Field:
    """The fitted wind-speed field of the lab, [1] eq:fitted_poly.

    ``J(z1, z2) = v(R)`` with ``v(R) = 68.54 R^4 - 102.80 R^3 + 36.13 R^2 + 6.41 R
    - 0.34``, ``R = r_f / d`` and ``d`` the distance to the fan.

    Parameters
    ----------
    fit : FanFit
        Radius, coefficients, active area and position of the fan.

    Returns
    -------
    Field
        Coefficients enter as exact rationals of their decimal values.
    """
    d = sp.sqrt((S.z1 - _exact(fit.center[0])) ** 2 + (S.z2 - _exact(fit.center[1])) ** 2)
    Rr = _exact(fit.r_f) / d
    # [1] eq:fitted_poly: v = 68.54 R^4 - 102.80 R^3 + 36.13 R^2 + 6.41 R - 0.34
    v = sum(_exact(c) * Rr ** (4 - i) for i, c in enumerate(fit.coefficients))
    return Field(
        name="fan",
        expr=v,
        description="fitted wind speed of the drum fan, v(R), R = r_f/d",
        source="Sec. VI.A, eq:fitted_poly",
        maximizer=None,
        active_region=f"d >= {fit.d_min:g} m from the fan",
        d_min=fit.d_min,
        center=cast("tuple[float, float]", tuple(fit.center)),
    )


FIELDS: dict[str, Field] = {
    f.name: f
    for f in (
        Field(
            "quadratic",
            -S.z1**2 - S.z2**2,
            "quadratic map J = -z1^2 - z2^2",
            "Sec. V",
            maximizer=(0.0, 0.0),
        ),
        Field(
            "quadratic_general",
            S.J_star - S.c1 * (S.z1 - S.z1_star) ** 2 - S.c2 * (S.z2 - S.z2_star) ** 2,
            "quadratic map of Proposition 2, J* - c1 (z1 - z1*)^2 - c2 (z2 - z2*)^2",
            "eq:quadratic_J",
            parameters={S.c1: 1.0, S.c2: 1.0, S.J_star: 0.0, S.z1_star: 0.0, S.z2_star: 0.0},
            maximizer=(0.0, 0.0),
        ),
        Field(
            "cubic_valley",
            -S.z1**2 - (S.z2**2 - S.z1**3) ** 2,
            "non-quadratic map J = -z1^2 - (z2^2 - z1^3)^2 (gradient-law simulations)",
            "Sec. V.A",
            maximizer=(0.0, 0.0),
        ),
        Field(
            "parabolic_valley",
            -S.z1**2 - (S.z2 - S.z1**2) ** 2,
            "non-quadratic map J = -z1^2 - (z2 - z1^2)^2 (ESC simulations)",
            "Sec. V, Sec. V.B",
            maximizer=(0.0, 0.0),
        ),
        fan_field(),
    )
}
#: Other names accepted for the paper's maps.
ALIASES = {
    "nonquadratic_gradient": "cubic_valley",
    "nonquadratic_esc": "parabolic_valley",
}

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def get_field(name_or_expr: str, values: Mapping[str, float] | None = None) -> Field:
    """Return a named field of the paper, or parse a user expression.

    Parameters
    ----------
    name_or_expr : str
        A name from :data:`FIELDS` (or an alias), or an expression in ``z1,
        z2`` such as ``"-z1**2-(z2-z1**2)**2"``.
    values : mapping of str to float, optional
        Field-parameter values (``c1``, ``c2``, ...), e.g. from ``--set``.

    Returns
    -------
    Field

    Raises
    ------
    UnknownNameError
        A bare name that is neither a field nor a variable.
    ExpressionError
        An expression the parser refuses.
    """
    text = name_or_expr.strip() if isinstance(name_or_expr, str) else name_or_expr
    if not isinstance(text, str):
        raise UnknownNameError("the field must be a name or an expression")
    key = ALIASES.get(text, text)
    if key in FIELDS:
        f = FIELDS[key]
    elif _IDENT.match(text) and text not in ("z1", "z2"):
        raise UnknownNameError(
            f"unknown field {text!r} (known: {', '.join([*FIELDS, *ALIASES])}; "
            "or give an expression in z1, z2)"
        )
    else:
        expr = parse_expression(text)
        params = {s: FIELDS["quadratic_general"].parameters[s] for s in FIELD_PARAMETERS
                  if s in expr.free_symbols}
        f = Field("expr", expr, f"user field J = {text}", "user", parameters=params)
    return f.with_parameters(values) if values else f
