"""Lyapunov functions, their derivatives and the LaSalle sets (Propositions 1, 2).

Everything here is derived from the closed loops of :mod:`sourceseek.symbolic.model`
by differentiation along their right-hand sides; nothing is typed twice.

Proposition 1 ([1] proof of Prop. 1): on the embedded loop system_eq_new in
(z1, z2, z3, z4)::

    V = -J(z1, z2) + z3^2/2 + z4^2/2 + J(z1*, z2*)
    V' = -k1 <grad J, [z3, z4]>^2                        (eq:V_dot)
    M = <grad J, [z3, z4]>,  M' on the set where M = 0   (LaSalle)

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import sympy as sp

from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.model import ClosedLoop, inner

__all__ = [
    "gradient_of_loop_field",
    "lasalle_derivative",
    "lasalle_function",
    "lyapunov_derivative",
    "prop1_lyapunov",
]


def _J(loop: ClosedLoop) -> sp.Expr:
    return loop.signals["J"]


def gradient_of_loop_field(loop: ClosedLoop) -> sp.Matrix:
    """Grad J of the loop's potential, shape (2, 1)."""
    J = _J(loop)
    return sp.Matrix([sp.diff(J, S.z1), sp.diff(J, S.z2)])


def prop1_lyapunov(loop: ClosedLoop) -> sp.Expr:
    """The Lyapunov function of the proof of Proposition 1.

    ``V = -J(z1, z2) + z3^2/2 + z4^2/2 + J(z1*, z2*)``.

    Parameters
    ----------
    loop : ClosedLoop
        The embedded loop (states z1, z2, z3, z4).

    Returns
    -------
    sympy.Expr
    """
    J = _J(loop)
    J_star = J.subs({S.z1: S.z1_star, S.z2: S.z2_star}, simultaneous=True)
    # [1] proof of Prop. 1: V = -J + z3^2/2 + z4^2/2 + J(z1*, z2*)
    return -J + S.z3**2 / 2 + S.z4**2 / 2 + J_star


def lyapunov_derivative(V: sp.Expr, loop: ClosedLoop) -> sp.Expr:
    """dV/dt along `loop` (eq:V_dot for Proposition 1).

    Parameters
    ----------
    V : sympy.Expr
        A function of the loop's states.
    loop : ClosedLoop
        The closed loop.

    Returns
    -------
    sympy.Expr
    """
    return loop.lie_derivative(V)


def lasalle_function(loop: ClosedLoop) -> sp.Expr:
    """``M = <grad J, [z3, z4]>``, which vanishes on the set where dV/dt = 0."""
    return inner(gradient_of_loop_field(loop), sp.Matrix([S.z3, S.z4]))


def lasalle_derivative(loop: ClosedLoop) -> sp.Expr:
    """dM/dt along `loop`, ``M = <grad J, [z3, z4]>``."""
    return loop.lie_derivative(lasalle_function(loop))
