"""The model, written once: unicycle, projected gradient law, ESC law, closed loops.

Every dynamical system of the paper is built here, symbolically, and nowhere
else; numbers, proofs, LaTeX, Jacobians and averaging are generated from these
objects (:mod:`sourceseek.codegen.generate` is the only bridge to numerics).

States and equations
--------------------
Unicycle, [1] eq:unicycle_model::

    z1' = u cos(theta),  z2' = u sin(theta),  theta' = omega

Projected gradient-ascent law, [1] eq:control_laws::

    u = k1 <v(theta), grad J>,  omega = -k2 <v(theta), grad_perp J>

with v(theta) = [cos theta, sin theta] (eq:v_theta) and grad_perp J turned by
-90 degrees (eq:crossproduct) or +90 degrees (eq:widehat_J), a *reading*.
Closed loop: eq:closed_loop in (z1, z2, theta); system_eq_new in (z1, z2, z3,
z4) with z3 = cos(theta), z4 = sin(theta).

ESC law, [1] eq:hat_J_z1 to eq:ESC_control_laws, with the washout filter
s/(s+h) realized by the low-pass state eta (eta' = h (J - eta), Delta = J - eta,
so Delta = s/(s+h) J)::

    J_z1 = C_z1 Delta sin(omega0 t) + A cos(omega0 t)
    J_z2 = -C_z2 Delta cos(omega0 t) + A sin(omega0 t)

with dither amplitude A = a omega0 (as printed) or A = a (a reading), and the
law eq:control_laws applied to [J_z1, J_z2]. States (z1, z2, theta, eta).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import sympy as sp

from sourceseek.core.readings import Reading
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import Field

__all__ = [
    "ClosedLoop",
    "closed_loop",
    "cross2",
    "embedded_closed_loop",
    "esc_closed_loop",
    "esc_gradient_estimate",
    "esc_law",
    "gradient_closed_loop",
    "inner",
    "perp",
    "projected_gradient_law",
    "unicycle",
    "v_theta",
    "washout",
    "washout_state_space",
    "washout_transfer_function",
]

#: Symbols for the initial condition (z1(0), z2(0), theta(0)).
Z10, Z20, THETA0 = sp.symbols("z1_0 z2_0 theta_0", real=True)


def v_theta(theta: sp.Expr = S.theta) -> sp.Matrix:
    """Unit heading vector, [1] eq:v_theta: ``v(theta) = [cos theta, sin theta]``.

    Parameters
    ----------
    theta : sympy.Expr
        Heading [rad].

    Returns
    -------
    sympy.Matrix
        Shape (2, 1).
    """
    return sp.Matrix([sp.cos(theta), sp.sin(theta)])


def inner(x: sp.Matrix, y: sp.Matrix) -> sp.Expr:
    """Inner product ``<x, y>`` of two 2-vectors."""
    return x[0] * y[0] + x[1] * y[1]


def cross2(x: sp.Matrix, y: sp.Matrix) -> sp.Expr:
    """Planar cross product ``x × y = x1 y2 - x2 y1`` (eq:crossproduct)."""
    return x[0] * y[1] - x[1] * y[0]


def perp(g: sp.Matrix, orientation: str) -> sp.Matrix:
    """The orthogonal gradient of `g`, per reading.

    Parameters
    ----------
    g : sympy.Matrix
        A gradient, shape (2, 1).
    orientation : {"minus90", "plus90"}
        ``minus90``: g turned by -90 degrees, ``[g2, -g1]`` ([1] eq:crossproduct,
        Sec. IV.B). ``plus90``: ``[-g2, g1]`` ([1] eq:widehat_J).

    Returns
    -------
    sympy.Matrix
        Shape (2, 1).
    """
    if orientation == "minus90":
        # [1] eq:crossproduct: grad_perp J x grad J > 0, i.e. -90 degrees
        return sp.Matrix([g[1], -g[0]])
    if orientation == "plus90":
        # [1] eq:widehat_J: grad_perp J_hat = [-J_z2, J_z1]
        return sp.Matrix([-g[1], g[0]])
    raise ValueError(f"orientation must be minus90 or plus90, got {orientation!r}")


def unicycle(u: sp.Expr, omega: sp.Expr, theta: sp.Expr = S.theta) -> sp.Matrix:
    """Unicycle kinematics, [1] eq:unicycle_model.

    Parameters
    ----------
    u : sympy.Expr
        Longitudinal velocity [m/s].
    omega : sympy.Expr
        Angular velocity [rad/s].
    theta : sympy.Expr
        Heading [rad].

    Returns
    -------
    sympy.Matrix
        ``[z1', z2', theta']``, shape (3, 1).
    """
    # [1] eq:unicycle_model: z1' = u cos(theta), z2' = u sin(theta), theta' = omega
    return sp.Matrix([u * sp.cos(theta), u * sp.sin(theta), omega])


def projected_gradient_law(
    g: sp.Matrix, g_perp: sp.Matrix, heading: sp.Matrix, k1: sp.Expr = S.k1, k2: sp.Expr = S.k2
) -> tuple[sp.Expr, sp.Expr]:
    """Projected gradient-ascent law, [1] eq:control_laws.

    Parameters
    ----------
    g : sympy.Matrix
        (Estimated) gradient, shape (2, 1).
    g_perp : sympy.Matrix
        Its orthogonal vector, shape (2, 1).
    heading : sympy.Matrix
        ``v(theta)`` or ``[z3, z4]``, shape (2, 1).
    k1, k2 : sympy.Expr
        Gains.

    Returns
    -------
    (u, omega) : tuple of sympy.Expr
    """
    # [1] eq:control_laws: u = k1 <v, grad J>, omega = -k2 <v, grad_perp J>
    return k1 * inner(heading, g), -k2 * inner(heading, g_perp)


@dataclass(frozen=True)
class ClosedLoop:
    """A closed loop x' = f(t, x; p), symbolic.

    Attributes
    ----------
    name : str
        Identifier, e.g. ``"gradient"`` or ``"esc"``.
    law : {"gradient", "esc"}
        The control law.
    states : tuple of sympy.Symbol
        State vector, in order.
    rhs : tuple of sympy.Expr
        Right-hand side, one entry per state.
    time : sympy.Symbol or None
        The time symbol where f depends on it explicitly (ESC: t).
    parameters : tuple of sympy.Symbol
        Parameters of f, in order: the law's, then the field's.
    field : Field or None
        The potential (None when J is the undefined function ``S.J``).
    reading : Reading
        The reading used, resolved (no ``"section"`` left).
    signals : mapping of str to sympy.Expr
        Named internal signals (``u``, ``omega``, ``Delta``, ...).
    initial_state : tuple of sympy.Expr
        The state at t = 0 in terms of ``z1_0, z2_0, theta_0`` (and parameters).
    labels : tuple of str
        The paper's equation labels this loop implements.
    """

    name: str
    law: str
    states: tuple[sp.Symbol, ...]
    rhs: tuple[sp.Expr, ...]
    time: sp.Symbol | None
    parameters: tuple[sp.Symbol, ...]
    field: Field | None
    reading: Reading
    # dataclasses.field: the attribute `field` above shadows the name in this class body
    signals: Mapping[str, sp.Expr] = dataclasses.field(default_factory=dict)
    initial_state: tuple[sp.Expr, ...] = ()
    labels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "signals", MappingProxyType(dict(self.signals)))
        if len(self.states) != len(self.rhs):
            raise ValueError("one right-hand side per state expected")

    @property
    def rhs_matrix(self) -> sp.Matrix:
        """The right-hand side as a column, shape (n, 1)."""
        return sp.Matrix(self.rhs)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states."""
        return tuple(s.name for s in self.states)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the parameters."""
        return tuple(p.name for p in self.parameters)

    def lie_derivative(self, expr: sp.Expr) -> sp.Expr:
        """Derivative of `expr` along the closed loop, ``grad(expr) . f`` (+ d/dt).

        Parameters
        ----------
        expr : sympy.Expr
            A function of the states (and of time).

        Returns
        -------
        sympy.Expr
        """
        out = sum(sp.diff(expr, x) * f for x, f in zip(self.states, self.rhs, strict=True))
        if self.time is not None:
            out += sp.diff(expr, self.time)
        return out

    def jacobian(self) -> sp.Matrix:
        """Jacobian df/dx, shape (n, n)."""
        return self.rhs_matrix.jacobian(sp.Matrix(self.states))

    def latex(self) -> str:
        """LaTeX of ``d/dt x = f`` as a column equation."""
        lhs = sp.Matrix([sp.Symbol(rf"\dot{{{sp.latex(x)}}}") for x in self.states])
        return sp.latex(lhs) + " = " + sp.latex(self.rhs_matrix)


def _potential(fld: Field | None) -> tuple[sp.Expr, tuple[sp.Symbol, ...]]:
    """J(z1, z2) and the field parameters (generic J when `fld` is None)."""
    if fld is None:
        return S.J(S.z1, S.z2), ()
    params = tuple(sorted(fld.parameters, key=lambda s: s.name))
    return fld.expr, params


def _grad(J: sp.Expr) -> sp.Matrix:
    return sp.Matrix([sp.diff(J, S.z1), sp.diff(J, S.z2)])


def gradient_closed_loop(fld: Field | None = None, reading: Reading | None = None) -> ClosedLoop:
    """The closed loop of the projected gradient law, [1] eq:closed_loop.

    Parameters
    ----------
    fld : Field or None
        The potential; None for the undefined function J (every
        twice-differentiable J).
    reading : Reading, optional
        Only ``grad_perp`` matters here (default: as Sec. III.A states, -90).

    Returns
    -------
    ClosedLoop
        States ``(z1, z2, theta)``, parameters ``(k1, k2, field params...)``.
    """
    rd = (reading or Reading()).resolved("gradient")
    J, fparams = _potential(fld)
    g = _grad(J)
    gp = perp(g, rd.grad_perp)
    u, om = projected_gradient_law(g, gp, v_theta(S.theta))
    # [1] eq:closed_loop = eq:unicycle_model with eq:control_laws
    f = unicycle(u, om, S.theta)
    return ClosedLoop(
        name="gradient",
        law="gradient",
        states=(S.z1, S.z2, S.theta),
        rhs=tuple(f),
        time=None,
        parameters=(S.k1, S.k2, *fparams),
        field=fld,
        reading=rd,
        signals={"u": u, "omega": om, "J": J},
        initial_state=(Z10, Z20, THETA0),
        labels=("eq:unicycle_model", "eq:control_laws", "eq:closed_loop"),
    )


def embedded_closed_loop(
    fld: Field | None = None,
    reading: Reading | None = None,
    *,
    u: sp.Expr | None = None,
    omega: sp.Expr | None = None,
) -> ClosedLoop:
    """The closed loop in (z1, z2, z3, z4), [1] system_eq_new.

    With z3 = cos(theta), z4 = sin(theta): z3' = -z4 omega, z4' = z3 omega.

    Parameters
    ----------
    fld : Field or None
        The potential; None for the undefined function J.
    reading : Reading, optional
        ``grad_perp`` orientation (default: as Sec. III.A states, -90).
    u, omega : sympy.Expr, optional
        Replace the law's inputs (for mutation tests: a proof must fail on a
        wrong law). Default: eq:control_laws with v = [z3, z4].

    Returns
    -------
    ClosedLoop
        States ``(z1, z2, z3, z4)``.
    """
    rd = (reading or Reading()).resolved("gradient")
    J, fparams = _potential(fld)
    g = _grad(J)
    gp = perp(g, rd.grad_perp)
    w = sp.Matrix([S.z3, S.z4])
    u0, om0 = projected_gradient_law(g, gp, w)
    u = u0 if u is None else u
    omega = om0 if omega is None else omega
    # [1] system_eq_new: z' = [u z3, u z4, -z4 omega, z3 omega]
    rhs = (u * S.z3, u * S.z4, -S.z4 * omega, S.z3 * omega)
    return ClosedLoop(
        name="gradient_embedded",
        law="gradient",
        states=(S.z1, S.z2, S.z3, S.z4),
        rhs=rhs,
        time=None,
        parameters=(S.k1, S.k2, *fparams),
        field=fld,
        reading=rd,
        signals={"u": u, "omega": omega, "J": J},
        initial_state=(Z10, Z20, sp.cos(THETA0), sp.sin(THETA0)),
        labels=("system_eq_new",),
    )


def washout(J_in: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """The washout filter s/(s+h), realized by its low-pass state eta.

    ``eta' = h (J - eta)`` and ``Delta = J - eta``, so ``Delta = (s/(s+h)) J`` and
    eta is the Appendix's ``(g_l * J)(t)`` ([1] Appendix, eq:delta).

    Parameters
    ----------
    J_in : sympy.Expr
        The filter input (the measured potential).

    Returns
    -------
    (eta_dot, Delta) : tuple of sympy.Expr
    """
    return S.h * (J_in - S.eta), J_in - S.eta


def washout_state_space() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """State-space matrices (A, B, C, D) of the washout filter used in the ESC loop.

    Derived by differentiating :func:`washout`, the very expressions the ESC
    closed loop uses: ``A = -h, B = h, C = -1, D = 1``.

    Returns
    -------
    (A, B, C, D) : tuple of sympy.Matrix
        Each of shape (1, 1).
    """
    J_in = sp.Symbol("J_in", real=True)
    f, y = washout(J_in)
    return (
        sp.Matrix([[sp.diff(f, S.eta)]]),
        sp.Matrix([[sp.diff(f, J_in)]]),
        sp.Matrix([[sp.diff(y, S.eta)]]),
        sp.Matrix([[sp.diff(y, J_in)]]),
    )


def washout_transfer_function() -> sp.Expr:
    """The washout's transfer function ``H(s) = Delta(s) / J(s)``, derived from :func:`washout`.

    The Laplace transform of the linear state equation of :func:`washout_state_space`
    (``eta' = A eta + B J``, ``Delta = C eta + D J``, from rest) gives ``H(s) = C (s - A)^-1
    B + D``; with ``A = -h, B = h, C = -1, D = 1`` it is the high-pass ``s / (s + h)`` of
    [1] Sec. III.B and the Appendix ("the high-pass filter s/(s+h)").

    Returns
    -------
    sympy.Expr
        A rational function of the Laplace variable :data:`sourceseek.symbolic.symbols.s`
        and ``h``, in lowest terms.
    """
    A, B, C, D = washout_state_space()
    H = C * (S.s * sp.eye(A.shape[0]) - A).inv() * B + D
    return sp.cancel(H[0, 0])


def esc_gradient_estimate(
    Delta: sp.Expr, reading: Reading | None = None, t: sp.Expr = S.t
) -> sp.Matrix:
    """The ESC gradient estimate ``[J_z1, J_z2]``, [1] eq:hat_J_z1 and eq:hat_J_z2.

    Parameters
    ----------
    Delta : sympy.Expr
        Washout output.
    reading : Reading, optional
        ``dither_amplitude``: ``a_omega0`` (as printed) or ``a``.
    t : sympy.Expr
        Time.

    Returns
    -------
    sympy.Matrix
        Shape (2, 1).
    """
    rd = reading or Reading()
    A = S.a * S.omega0 if rd.dither_amplitude == "a_omega0" else S.a
    w = S.omega0 * t
    # [1] eq:hat_J_z1: J_z1 = C_z1 Delta sin(omega0 t) + a omega0 cos(omega0 t)
    Jz1 = S.C_z1 * Delta * sp.sin(w) + A * sp.cos(w)
    # [1] eq:hat_J_z2: J_z2 = -C_z2 Delta cos(omega0 t) + a omega0 sin(omega0 t)
    Jz2 = -S.C_z2 * Delta * sp.cos(w) + A * sp.sin(w)
    return sp.Matrix([Jz1, Jz2])


def esc_law(J_measured: sp.Expr, reading: Reading | None = None,
            theta: sp.Expr = S.theta, t: sp.Expr = S.t) -> dict[str, sp.Expr]:
    """The ESC controller as a block: measured J and heading in, (u, omega) out.

    Washout ([1] Appendix), gradient estimate (eq:hat_J_z1, eq:hat_J_z2),
    orthogonal estimate (eq:widehat_J) and the projected law
    (eq:ESC_control_laws), with the washout state ``eta``.

    Parameters
    ----------
    J_measured : sympy.Expr
        The measured potential (``J(z1, z2)`` in the closed loop; a symbol for
        a sensor-driven controller).
    reading : Reading, optional
        Reading (``grad_perp`` defaults to +90 degrees, as eq:widehat_J).
    theta, t : sympy.Expr
        Heading and time.

    Returns
    -------
    dict
        ``u``, ``omega``, ``eta_dot`` (washout state derivative), ``Delta``,
        ``J_z1``, ``J_z2``.
    """
    rd = (reading or Reading()).resolved("esc")
    eta_dot, Delta = washout(J_measured)
    ghat = esc_gradient_estimate(Delta, rd, t)
    # [1] eq:widehat_J
    ghat_perp = perp(ghat, rd.grad_perp)
    # [1] eq:ESC_control_laws
    u, om = projected_gradient_law(ghat, ghat_perp, v_theta(theta))
    return {"u": u, "omega": om, "eta_dot": eta_dot, "Delta": Delta,
            "J_z1": ghat[0], "J_z2": ghat[1]}


def esc_closed_loop(fld: Field | None = None, reading: Reading | None = None) -> ClosedLoop:
    """The ESC closed loop with the washout state, [1] eq:ESC_control_laws.

    Parameters
    ----------
    fld : Field or None
        The potential; None for the undefined function J.
    reading : Reading, optional
        ``grad_perp`` (default: as eq:widehat_J states, +90), ``dither_amplitude``
        and ``washout_init``.

    Returns
    -------
    ClosedLoop
        States ``(z1, z2, theta, eta)``, time ``t``, parameters
        ``(k1, k2, a, h, C_z1, C_z2, omega0, field params...)``.
    """
    rd = (reading or Reading()).resolved("esc")
    J, fparams = _potential(fld)
    law = esc_law(J, rd)
    u, om, eta_dot = law["u"], law["omega"], law["eta_dot"]
    f = unicycle(u, om, S.theta)
    J0 = J.subs({S.z1: Z10, S.z2: Z20}, simultaneous=True)
    eta0 = sp.Integer(0) if rd.washout_init == "rest" else J0
    return ClosedLoop(
        name="esc",
        law="esc",
        states=(S.z1, S.z2, S.theta, S.eta),
        rhs=(*f, eta_dot),
        time=S.t,
        parameters=(S.k1, S.k2, S.a, S.h, S.C_z1, S.C_z2, S.omega0, *fparams),
        field=fld,
        reading=rd,
        signals={
            "u": u,
            "omega": om,
            "J": J,
            "Delta": law["Delta"],
            "J_z1": law["J_z1"],
            "J_z2": law["J_z2"],
        },
        initial_state=(Z10, Z20, THETA0, eta0),
        labels=(
            "eq:unicycle_model",
            "eq:hat_J_z1",
            "eq:hat_J_z2",
            "eq:widehat_J",
            "eq:ESC_control_laws",
            "eq:delta",
        ),
    )


def closed_loop(law: str, fld: Field | None = None, reading: Reading | None = None) -> ClosedLoop:
    """Return the closed loop of `law` (``"gradient"`` or ``"esc"``) on `fld`.

    Parameters
    ----------
    law : {"gradient", "esc"}
        Control law.
    fld : Field or None
        Potential.
    reading : Reading, optional
        Reading.

    Returns
    -------
    ClosedLoop
    """
    if law == "gradient":
        return gradient_closed_loop(fld, reading)
    if law == "esc":
        return esc_closed_loop(fld, reading)
    raise ValueError(f"law must be 'gradient' or 'esc', got {law!r}")
