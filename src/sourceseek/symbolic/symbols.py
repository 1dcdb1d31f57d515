"""Every SymPy symbol of the paper, in the paper's notation: the glossary.

All symbols are declared ``real``; no sign assumption is attached, so that a
derivation never silently uses a hypothesis (``k1 > 0`` and the like are stated
and checked where a proof needs them).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from sourceseek.core.params import SETTABLE

__all__ = [
    "GLOSSARY",
    "PARAMETER_NAMES",
    "GlossaryEntry",
    "J",
    "by_name",
    "parameter_symbol",
]

_R = {"real": True}

# --- time ------------------------------------------------------------------
t = sp.Symbol("t", **_R)  # physical time [s]
tau = sp.Symbol("tau", **_R)  # Appendix time scale tau = omega0 t [rad]
lam = sp.Symbol("lambda", **_R)  # integration variable of the Appendix [rad]
sigma = sp.Symbol("sigma", **_R)  # integration variable of z_avg [s]

# --- robot state (eq:unicycle_model) ------------------------------------------
z1 = sp.Symbol("z1", **_R)  # position, first coordinate [m]
z2 = sp.Symbol("z2", **_R)  # position, second coordinate [m]
theta = sp.Symbol("theta", **_R)  # heading [rad]
u = sp.Symbol("u", **_R)  # longitudinal velocity input [m/s]
omega = sp.Symbol("omega", **_R)  # angular velocity input [rad/s]
z3 = sp.Symbol("z3", **_R)  # cos(theta), proof of Proposition 1
z4 = sp.Symbol("z4", **_R)  # sin(theta), proof of Proposition 1
z5 = sp.Symbol("z5", **_R)  # cos(theta~_avg), Appendix
z6 = sp.Symbol("z6", **_R)  # sin(theta~_avg), Appendix

# --- gains and ESC design parameters (eq:control_laws, eq:hat_J_z1) -------------
k1 = sp.Symbol("k1", **_R)  # longitudinal velocity gain
k2 = sp.Symbol("k2", **_R)  # angular velocity gain
a = sp.Symbol("a", **_R)  # dither amplitude
h = sp.Symbol("h", **_R)  # washout cut-off frequency [rad/s]
C_z1 = sp.Symbol("C_z1", **_R)  # demodulation constant, first axis
C_z2 = sp.Symbol("C_z2", **_R)  # demodulation constant, second axis
omega0 = sp.Symbol("omega0", **_R)  # dither frequency [rad/s]

# --- potential (eq:quadratic_J) ----------------------------------------------
c1 = sp.Symbol("c1", **_R)  # curvature of the quadratic map, first axis
c2 = sp.Symbol("c2", **_R)  # curvature of the quadratic map, second axis
J_star = sp.Symbol("J_star", **_R)  # maximum value J*
z1_star = sp.Symbol("z1_star", **_R)  # maximizer, first coordinate
z2_star = sp.Symbol("z2_star", **_R)  # maximizer, second coordinate
#: The potential as an undefined function: results derived with it hold for
#: every twice-differentiable J.
J = sp.Function("J", real=True)

# --- ESC internals (Appendix) -------------------------------------------------
eta = sp.Symbol("eta", **_R)  # washout low-pass state, eta = (g_l * J)(t)
Delta = sp.Symbol("Delta", **_R)  # washout output Delta = J - eta (eq:delta)
e = sp.Symbol("e", **_R)  # washout error e = eta - J* (Appendix)
J_measured = sp.Symbol("J_measured", **_R)  # measured potential, the washout input (Fig. 2)
s = sp.Symbol("s")  # Laplace variable of the washout s/(s+h) (Sec. III.B, Appendix)
z1_tilde = sp.Symbol("z1_tilde", **_R)  # shifted z1 (Appendix)
z2_tilde = sp.Symbol("z2_tilde", **_R)  # shifted z2 (Appendix)
theta_tilde = sp.Symbol("theta_tilde", **_R)  # shifted heading (Appendix)
theta_star = sp.Symbol("theta_star", **_R)  # stationary heading at the maximum
k_periods = sp.Symbol("k", positive=True, integer=True)  # periods in z_avg

# --- lab (Sec. VI) ------------------------------------------------------------
R = sp.Symbol("R", **_R)  # R = r_f / d (eq:fitted_poly)
d = sp.Symbol("d", **_R)  # distance to the fan [m]
r_f = sp.Symbol("r_f", **_R)  # fan blade radius [m]


@dataclass(frozen=True)
class GlossaryEntry:
    """One symbol of the paper.

    Attributes
    ----------
    symbol : sympy.Symbol
        The symbol itself.
    meaning : str
        What it is, in the paper's words.
    unit : str
        Physical unit ("" for dimensionless).
    where : str
        Where the paper introduces it (equation label or section).
    """

    symbol: sp.Symbol
    meaning: str
    unit: str
    where: str


GLOSSARY: dict[str, GlossaryEntry] = {
    entry.symbol.name: entry
    for entry in (
        GlossaryEntry(t, "time", "s", "eq:unicycle_model"),
        GlossaryEntry(tau, "fast time scale tau = omega0 t", "rad", "Appendix"),
        GlossaryEntry(z1, "position, first coordinate", "m", "eq:unicycle_model"),
        GlossaryEntry(z2, "position, second coordinate", "m", "eq:unicycle_model"),
        GlossaryEntry(theta, "heading angle", "rad", "eq:unicycle_model"),
        GlossaryEntry(u, "longitudinal velocity input", "m/s", "eq:unicycle_model"),
        GlossaryEntry(omega, "angular velocity input", "rad/s", "eq:unicycle_model"),
        GlossaryEntry(z3, "cos(theta)", "", "system_eq_new"),
        GlossaryEntry(z4, "sin(theta)", "", "system_eq_new"),
        GlossaryEntry(z5, "cos(theta~_avg)", "", "Appendix"),
        GlossaryEntry(z6, "sin(theta~_avg)", "", "Appendix"),
        GlossaryEntry(k1, "longitudinal velocity gain", "", "eq:control_laws"),
        GlossaryEntry(k2, "angular velocity gain", "", "eq:control_laws"),
        GlossaryEntry(a, "dither amplitude", "m", "eq:hat_J_z1"),
        GlossaryEntry(h, "washout (high-pass) cut-off frequency", "rad/s", "Sec. III.B"),
        GlossaryEntry(C_z1, "demodulation constant, z1 axis", "", "eq:hat_J_z1"),
        GlossaryEntry(C_z2, "demodulation constant, z2 axis", "", "eq:hat_J_z2"),
        GlossaryEntry(omega0, "dither frequency", "rad/s", "eq:hat_J_z1"),
        GlossaryEntry(c1, "curvature of the quadratic map, z1 axis", "", "eq:quadratic_J"),
        GlossaryEntry(c2, "curvature of the quadratic map, z2 axis", "", "eq:quadratic_J"),
        GlossaryEntry(J_star, "maximum of J", "", "eq:quadratic_J"),
        GlossaryEntry(z1_star, "maximizer, first coordinate", "m", "eq:quadratic_J"),
        GlossaryEntry(z2_star, "maximizer, second coordinate", "m", "eq:quadratic_J"),
        GlossaryEntry(eta, "washout low-pass state (g_l * J)(t)", "", "Appendix"),
        GlossaryEntry(Delta, "washout output", "", "eq:delta"),
        GlossaryEntry(e, "washout error (g_l * J) - J*", "", "Appendix"),
        GlossaryEntry(J_measured, "measured potential fed to the ESC (washout input)", "",
                      "Fig. 'Model of Extremum Seeking Control'"),
        GlossaryEntry(s, "Laplace variable of the washout s/(s+h)", "rad/s", "Appendix"),
        GlossaryEntry(z1_tilde, "shifted z1: z1 - z1* - a sin(omega0 t)", "m", "Appendix"),
        GlossaryEntry(z2_tilde, "shifted z2: z2 - z2* + a cos(omega0 t)", "m", "Appendix"),
        GlossaryEntry(theta_tilde, "shifted heading theta - theta*", "rad", "Appendix"),
        GlossaryEntry(theta_star, "stationary heading at the maximum", "rad", "Appendix"),
        GlossaryEntry(R, "normalized inverse distance r_f / d", "", "eq:fitted_poly"),
        GlossaryEntry(d, "distance to the fan", "m", "eq:fitted_poly"),
        GlossaryEntry(r_f, "fan blade radius", "m", "eq:fitted_poly"),
    )
}

#: Names accepted by ``--set key=value``: the design parameters of the laws
#: ([1] eq:control_laws, eq:ESC_control_laws) and the parameters of the quadratic map
#: ([1] eq:quadratic_J); the list is :data:`sourceseek.core.params.SETTABLE`.
PARAMETER_NAMES: tuple[str, ...] = SETTABLE


def by_name(name: str) -> sp.Symbol:
    """Return the glossary symbol called `name`.

    Parameters
    ----------
    name : str
        Symbol name, e.g. ``"k1"`` or ``"omega0"``.

    Returns
    -------
    sympy.Symbol

    Raises
    ------
    KeyError
        If the paper has no symbol of that name.
    """
    return GLOSSARY[name].symbol


def parameter_symbol(name: str) -> sp.Symbol:
    """Return the symbol of a settable parameter (one of `PARAMETER_NAMES`).

    Parameters
    ----------
    name : str
        Parameter name.

    Returns
    -------
    sympy.Symbol

    Raises
    ------
    KeyError
        If `name` is not a settable parameter.
    """
    if name not in PARAMETER_NAMES:
        raise KeyError(name)
    return GLOSSARY[name].symbol
