"""Averaging of the ESC closed loop: the paper's Appendix re-derived, and a corrected model.

Two things live here, both symbolic (SymPy only, no numeric back-end):

1. **The Appendix, step by step** (:func:`appendix_steps`). The washout error
   e, the shifted variables (z~1, z~2, theta~), the time scale tau = omega0 t,
   the period integrals over [tau, tau + 2 k pi] under the Appendix's freezing
   assumptions (z3, z4, z~1, z~2 and e constant over the window), and the final
   averaged closed loop in (z~1avg, z~2avg, z5, z6). Every intermediate
   equation the paper prints is compared with what SymPy derives from the
   model's closed loop; a step that does not follow is reported with the
   difference. :func:`paper_averaged_system` is the final matrix as printed;
   :func:`appendix_averaged_system` is what the Appendix's own procedure gives.

2. **A corrected averaged model** (:func:`phase_locked_model`). With the dither
   amplitude a*omega0 (as printed) the heading is not slow: the omega0-sized
   term of the angular velocity, -k2 a omega0 sin(theta - omega0 t), locks the
   heading to the dither phase, theta = omega0 t + psi, psi -> psi0 with
   sin(psi0) = -1/(k2 a), whenever k2 a > 1. The robot then runs a circle of
   radius rho0 = k1 a cos(psi0) whose center c moves slowly. With tau =
   omega0 t and eps = 1/omega0 the exact center dynamics are
   ``c' = eps U1 v(theta) - psi' (U0'(psi) v_perp(theta) + U0(psi) v(theta))``
   (u = omega0 U0(psi) + U1, omega = omega0 W0(psi) + W1), and first-order
   averaging in this phase-locked frame, with psi = psi0 + eps psi1 and psi1 the
   periodic solution of psi1' = W0'(psi0) psi1 + W1, gives an autonomous
   averaged system for c (and the averaged washout state). The locking
   transient at t = 0 is a boundary layer (:func:`initial_layer_loop`): it
   moves the center by an amount independent of omega0, so the averaged model
   starts from the layer's end state and the comparison adds the layer's
   correction (a composite approximation). Domain of validity: reading
   dither_amplitude = a_omega0, k2 a > 1 (phase locking), polynomial J.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from dataclasses import dataclass

import sympy as sp

from sourceseek.core.limits import symbolic_time_limit
from sourceseek.core.readings import Reading
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS, Field
from sourceseek.symbolic.model import THETA0, Z10, Z20, ClosedLoop
from sourceseek.symbolic.proof import Step, check_identity, holds

__all__ = [
    "AveragedSystem",
    "PhaseLockedModel",
    "appendix_averaged_system",
    "appendix_steps",
    "frozen_rates",
    "initial_layer_loop",
    "paper_averaged_system",
    "phase_locked_model",
    "prop2_lyapunov",
    "shifted_rates",
    "standard_form_limits",
    "with_position_integrals",
]

k1, k2, a, h, C1, C2, w0 = S.k1, S.k2, S.a, S.h, S.C_z1, S.C_z2, S.omega0
c1, c2, Js, z1s, z2s = S.c1, S.c2, S.J_star, S.z1_star, S.z2_star
zt1, zt2, tht, ths = S.z1_tilde, S.z2_tilde, S.theta_tilde, S.theta_star
lam, tau, kP = S.lam, S.tau, S.k_periods
e = S.e
#: Symbols for the averaged states.
zt1a, zt2a = sp.symbols("z1_tilde_avg z2_tilde_avg", real=True)
tha = sp.Symbol("theta_tilde_avg", real=True)
#: Washout output frozen over the window (the Appendix's Delta(tau/omega0)).
D = sp.Symbol("Delta", real=True)
#: Center of the dither circle and averaged washout state (phase-locked model).
zb1, zb2, etab = sp.symbols("zbar1 zbar2 etabar", real=True)
ZB10, ZB20 = sp.symbols("zbar1_0 zbar2_0", real=True)
psi = sp.Symbol("psi", real=True)
#: Frozen cos, sin of the heading in the Appendix's integrands.
Z3, Z4 = sp.symbols("z3 z4", real=True)
S0, C0 = sp.symbols("S_0 C_0", real=True)  # sin(psi0), cos(psi0)
_W = sp.Symbol("w")  # exp(i tau), for harmonic balance


def _quadratic_loop(reading: Reading | None) -> ClosedLoop:
    return model.esc_closed_loop(FIELDS["quadratic_general"], reading)


def _shift(t_expr: sp.Expr = S.t) -> dict:
    """The Appendix's shifted variables, as a substitution of the original ones."""
    return {
        S.z1: zt1 + z1s + a * sp.sin(w0 * t_expr),
        S.z2: zt2 + z2s - a * sp.cos(w0 * t_expr),
        S.theta: tht + ths,
        S.eta: e + Js,
    }


def shifted_rates(reading: Reading | None = None) -> dict[str, sp.Expr]:
    """d/dtau of e, z~1, z~2, theta~ derived from the model's ESC loop (quadratic J).

    Parameters
    ----------
    reading : Reading, optional
        Reading of the ESC law (default: the paper's).

    Returns
    -------
    dict
        ``e``, ``z1_tilde``, ``z2_tilde``, ``theta_tilde``: the rates in the time
        scale tau, in terms of the shifted variables, ``tau`` and the parameters.
    """
    loop = _quadratic_loop(reading)
    f = dict(zip(loop.states, loop.rhs, strict=True))
    sub = _shift()
    to_tau = {S.t: tau / w0}
    # z~1 = z1 - z1* - a sin(omega0 t) => dz~1/dt = z1' - a omega0 cos(omega0 t)
    rates = {
        "e": f[S.eta],
        "z1_tilde": f[S.z1] - a * w0 * sp.cos(w0 * S.t),
        "z2_tilde": f[S.z2] - a * w0 * sp.sin(w0 * S.t),
        "theta_tilde": f[S.theta],
    }
    return {k: (v.subs(sub, simultaneous=True) / w0).subs(to_tau) for k, v in rates.items()}


@dataclass(frozen=True)
class AveragedSystem:
    """An averaged closed loop in the time scale tau.

    Attributes
    ----------
    name : str
        Identifier.
    states : tuple of sympy.Symbol
        ``(z1_tilde_avg, z2_tilde_avg, z5, z6)``.
    rhs : tuple of sympy.Expr
        d/dtau of each state.
    source : str
        Where it comes from.
    """

    name: str
    states: tuple[sp.Symbol, ...]
    rhs: tuple[sp.Expr, ...]
    source: str

    def lie_derivative(self, expr: sp.Expr) -> sp.Expr:
        """d/dtau of `expr` along the system."""
        return sum(sp.diff(expr, x) * f for x, f in zip(self.states, self.rhs, strict=True))

    def rhs_t(self) -> tuple[sp.Expr, ...]:
        """The right-hand side in physical time t (multiplied by omega0)."""
        return tuple(sp.simplify(w0 * f) for f in self.rhs)


def _printed_matrix(th_rate_sign: int = 1) -> tuple[sp.Expr, ...]:
    """The Appendix's final averaged matrix, as printed (theta sign as printed)."""
    A = C1 * c1 * zt1a
    B = C2 * c2 * zt2a
    z5, z6 = S.z5, S.z6
    # [1] Appendix, final averaged closed loop in (z~1avg, z~2avg, z5, z6)
    return (
        -(a * k1 * z5 / w0) * (A * z5 + B * z6),
        -(a * k1 * z6 / w0) * (A * z5 + B * z6),
        th_rate_sign * (a * k2 * z6 / w0) * (A * z6 - B * z5),
        -th_rate_sign * (a * k2 * z5 / w0) * (A * z6 - B * z5),
    )


def paper_averaged_system() -> AveragedSystem:
    """The averaged closed loop exactly as the Appendix prints it ([1] Appendix).

    In the time scale tau, with z5 = cos(theta~avg), z6 = sin(theta~avg).

    Returns
    -------
    AveragedSystem
    """
    return AveragedSystem("paper", (zt1a, zt2a, S.z5, S.z6), _printed_matrix(+1),
                          "[1] Appendix, final matrix as printed")


def appendix_averaged_system(reading: Reading | None = None) -> AveragedSystem:
    """What the Appendix's own procedure gives (freezing z3, z4, z~, e; theta* = 0).

    Derived by :func:`appendix_steps`' computation from the model's closed
    loop; it differs from the printed matrix in the sign of the heading rate
    (see the finding of step ``theta_avg``).

    Parameters
    ----------
    reading : Reading, optional
        Reading of the ESC law.

    Returns
    -------
    AveragedSystem
    """
    # the Appendix's procedure with the frozen heading written as z5, z6 directly
    rates = frozen_rates(reading)
    sub = {D: _delta_of_lambda(), Z3: S.z5, Z4: S.z6}
    avg = {name: sp.expand(_window_average(r.subs(sub))) for name, r in rates.items()}
    th = avg["theta_tilde"]
    rhs = (avg["z1_tilde"], avg["z2_tilde"], sp.expand(-S.z6 * th), sp.expand(S.z5 * th))
    return AveragedSystem("appendix_derived", (zt1a, zt2a, S.z5, S.z6),
                          tuple(x.subs({zt1: zt1a, zt2: zt2a}) for x in rhs),
                          "the Appendix's freezing procedure applied to the model's ESC loop")


def _delta_of_lambda() -> sp.Expr:
    """Delta(lambda) with z~1, z~2, e frozen: eq:delta in the shifted variables."""
    return -c1 * (zt1 + a * sp.sin(lam)) ** 2 - c2 * (zt2 - a * sp.cos(lam)) ** 2 - e


def _window_average(expr: sp.Expr) -> sp.Expr:
    """(1/(2 k pi)) * integral of `expr` over lambda in [tau, tau + 2 k pi]."""
    return sp.simplify(sp.integrate(sp.expand(expr), (lam, tau, tau + 2 * sp.pi * kP))
                       / (2 * sp.pi * kP))


def frozen_rates(reading: Reading | None = None) -> dict[str, sp.Expr]:
    """The tau-rates of z~1, z~2, theta~ with Delta, z3, z4 as symbols, dither phase lambda.

    This is the form the Appendix integrates (eq:z1_avg_dot, eq:z2_avg_dot,
    eq:theta_avg_dot): the model's ESC law (:func:`~sourceseek.symbolic.model.esc_law`)
    and unicycle (:func:`~sourceseek.symbolic.model.unicycle`) with the washout output
    written as the symbol ``Delta`` and cos, sin of the heading as ``z3, z4``.

    Parameters
    ----------
    reading : Reading, optional
        Reading of the ESC law.

    Returns
    -------
    dict
        ``z1_tilde``, ``z2_tilde``, ``theta_tilde``.
    """
    rd = (reading or Reading()).resolved("esc")
    Jm = S.J_measured
    th_w = sp.Symbol("theta_w", real=True)
    law = model.esc_law(Jm, rd, theta=th_w, t=lam / w0)
    f = model.unicycle(law["u"], law["omega"], th_w)
    sub = {Jm: D + S.eta}
    trig = {sp.cos(th_w): Z3, sp.sin(th_w): Z4}

    def frozen(x):
        return sp.expand(x.subs(sub)).subs(trig)

    # the shift of the Appendix: z~1 = z1 - z1* - a sin(lambda), z~2 = z2 - z2* + a cos(lambda)
    return {
        "z1_tilde": frozen((f[0] - a * w0 * sp.cos(lam)) / w0),
        "z2_tilde": frozen((f[1] - a * w0 * sp.sin(lam)) / w0),
        "theta_tilde": frozen(f[2] / w0),
    }


def _frozen_averages(reading: Reading | None) -> dict[str, sp.Expr]:
    """The Appendix's period averages: z3, z4, z~, e frozen; the dither phase lambda free."""
    rates = frozen_rates(reading)
    sub = {D: _delta_of_lambda(), Z3: sp.cos(tht + ths), Z4: sp.sin(tht + ths)}
    return {name: _window_average(r.subs(sub)) for name, r in rates.items()}


def appendix_steps(reading: Reading | None = None) -> list[Step]:
    """Check every intermediate equation of the Appendix against SymPy (cached; copies).

    Parameters
    ----------
    reading : Reading, optional
        Reading of the ESC law (default: the paper's; the printed equations
        use the dither amplitude a*omega0 and grad_perp = +90 degrees).

    Returns
    -------
    list of Step
        One step per printed equation; failed steps carry the residual and a
        finding.
    """
    return copy.deepcopy(_appendix_steps((reading or Reading()).resolved("esc")))


@functools.lru_cache(maxsize=8)
def _appendix_steps(reading: Reading) -> list[Step]:
    rd = reading
    loop = _quadratic_loop(rd)
    sig = loop.signals
    steps: list[Step] = []
    z3, z4 = sp.cos(tht + ths), sp.sin(tht + ths)
    sub = _shift()
    # washout error and eq:delta
    Delta_model = sig["Delta"].subs(sub, simultaneous=True)
    printed_delta = -c1 * (S.z1 - z1s) ** 2 - c2 * (S.z2 - z2s) ** 2 - e
    steps.append(check_identity(
        "delta", "Delta = J - (g_l * J) = -c1 (z1 - z1*)^2 - c2 (z2 - z2*)^2 - e",
        Delta_model, printed_delta.subs(sub, simultaneous=True), label="eq:delta",
        name=r"\Delta",
        detail="the model's washout output with eta = e + J*"))
    rates = shifted_rates(rd)
    printed_e = -(h / w0) * (c1 * (zt1 + a * sp.sin(tau)) ** 2 + c2 * (zt2 - a * sp.cos(tau)) ** 2
                             + e)
    steps.append(check_identity(
        "e_rate", "de/dtau = -(h/omega0) (c1 (z~1 + a sin tau)^2 + c2 (z~2 - a cos tau)^2 + e)",
        rates["e"], printed_e, label="Appendix, de/dtau", name=r"\frac{de}{d\tau}"))
    # eq:tilde_z1, eq:tilde_z2, eq:tilde_theta, with J_z1, J_z2 the model's estimate
    Jz1 = sig["J_z1"].subs(sub, simultaneous=True).subs(S.t, tau / w0)
    Jz2 = sig["J_z2"].subs(sub, simultaneous=True).subs(S.t, tau / w0)
    printed_tz1 = (k1 * z3 * (Jz1 * z3 + Jz2 * z4) - a * w0 * sp.cos(tau)) / w0
    printed_tz2 = (k1 * z4 * (Jz1 * z3 + Jz2 * z4) - a * w0 * sp.sin(tau)) / w0
    printed_tth = -k2 * (-Jz2 * z3 + Jz1 * z4) / w0
    for sid, label, lhs, rhs, nm in (
        ("tilde_z1", "eq:tilde_z1", rates["z1_tilde"], printed_tz1, r"\tilde z_1"),
        ("tilde_z2", "eq:tilde_z2", rates["z2_tilde"], printed_tz2, r"\tilde z_2"),
        ("tilde_theta", "eq:tilde_theta", rates["theta_tilde"], printed_tth, r"\tilde\theta"),
    ):
        steps.append(check_identity(sid, f"d/dtau of the shifted variable, {label}", lhs, rhs,
                                    label=label, detail="derived from the model's ESC loop",
                                    name=rf"\frac{{d{nm}}}{{d\tau}}"))
    # eq:z1_avg_dot: the printed integrand (Delta and z3, z4 written out)
    frates = frozen_rates(rd)
    est1 = C1 * D * sp.sin(lam) + a * w0 * sp.cos(lam)
    est2 = a * w0 * sp.sin(lam) - C2 * D * sp.cos(lam)
    printed_int1 = (k1 * Z3 * (est1 * Z3 + est2 * Z4) - a * w0 * sp.cos(lam)) / w0
    model_int1 = frates["z1_tilde"]
    steps.append(check_identity(
        "z1_avg_integrand", "the integrand of eq:z1_avg_dot is eq:tilde_z1 with the estimate "
        "eq:hat_J_z1, eq:hat_J_z2 written out", model_int1, printed_int1, label="eq:z1_avg_dot",
        name=r"\frac{d\tilde z_1}{d\tau}(\lambda)"))
    # eq:first_delta: the printed expansion (with its typo), then the integral
    Dl = _delta_of_lambda()
    printed_expansion = (-c1 * (zt1**2 * sp.sin(lam) + 2 * a * zt1 * sp.sin(lam) ** 2
                                + a**2 * sp.sin(lam) ** 3)
                         - c2 * (zt2**2 * sp.sin(lam) - 2 * a * zt1 * sp.sin(lam) * sp.cos(lam)
                                 + a**2 * sp.cos(lam) ** 2 * sp.sin(lam))
                         - e * sp.sin(lam))
    st = check_identity(
        "first_delta_expansion", "expansion of Delta(lambda) sin(lambda) under the integral of "
        "eq:first_delta", sp.expand(Dl * sp.sin(lam)), printed_expansion, label="eq:first_delta")
    harmless = check_identity(
        "first_delta_typo_harmless", "the printed expansion and the correct one have the same "
        "period integral", _window_average(printed_expansion),
        _window_average(Dl * sp.sin(lam)), label="eq:first_delta")
    # the wording of the finding is stated only where a computation backs it
    typo = 2 * a * c2 * (zt2 - zt1) * sp.sin(lam) * sp.cos(lam)
    if st.status == "failed" and holds(sp.expand(Dl * sp.sin(lam)) - printed_expansion, typo):
        st.finding = ("The c2 cross term is printed with z~1 where (z~2 - a cos)^2 sin gives "
                      "-2 a z~2 sin cos (the residual is exactly 2 a c2 (z~2 - z~1) sin cos)"
                      + ("; the difference integrates to zero over a period, so "
                         "eq:first_delta's result is unaffected (step "
                         "first_delta_typo_harmless)." if harmless.status == "verified" else
                         "; the difference does not integrate to zero over a period (step "
                         "first_delta_typo_harmless)."))
    steps.append(st)
    steps.append(harmless)
    steps.append(check_identity(
        "first_delta", "integral of Delta sin over [tau, tau + 2k pi] = -2 k pi a c1 z~1",
        sp.integrate(sp.expand(Dl * sp.sin(lam)), (lam, tau, tau + 2 * sp.pi * kP)),
        -2 * kP * sp.pi * a * c1 * zt1, label="eq:first_delta",
        name=r"\int_\tau^{\tau+2k\pi}\Delta\sin\lambda\,d\lambda",
        detail="z~1, z~2 and e frozen over the window, as the Appendix does"))
    steps.append(check_identity(
        "second_delta", "integral of Delta cos over [tau, tau + 2k pi] = 2 k pi a c2 z~2",
        sp.integrate(sp.expand(Dl * sp.cos(lam)), (lam, tau, tau + 2 * sp.pi * kP)),
        2 * kP * sp.pi * a * c2 * zt2, label="eq:second_delta",
        name=r"\int_\tau^{\tau+2k\pi}\Delta\cos\lambda\,d\lambda"))
    # the averaged equations: derived with theta* kept, compared with the printed ones
    avg = _frozen_averages(rd)
    A = C1 * c1 * zt1
    B = C2 * c2 * zt2
    printed_z1 = -(a * k1 * sp.cos(tht) / w0) * (A * sp.cos(tht) + B * sp.sin(tht))
    printed_z2 = -(a * k1 * sp.sin(tht) / w0) * (A * sp.cos(tht) + B * sp.sin(tht))
    printed_th = -(a * k2 / w0) * (A * sp.sin(tht) - B * sp.cos(tht))
    cases = (("z1_avg", "z1_tilde", printed_z1), ("z2_avg", "z2_tilde", printed_z2),
             ("theta_avg", "theta_tilde", printed_th))
    for sid, key, printed in cases:
        general = check_identity(
            f"{sid}_theta_star", f"averaged {key} equation with theta* kept", avg[key], printed,
            label="Appendix, averaged equations")
        nm = {"z1_tilde": r"\tilde z_{1,\mathrm{avg}}", "z2_tilde": r"\tilde z_{2,\mathrm{avg}}",
              "theta_tilde": r"\tilde\theta_{\mathrm{avg}}"}[key]
        st = check_identity(
            sid, f"averaged {key} equation (theta* = 0)", avg[key].subs(ths, 0), printed,
            label="Appendix, averaged equations", name=rf"\frac{{d{nm}}}{{d\tau}}",
            detail="period average of the model's rate with z3, z4, z~, e frozen")
        notes = []
        if general.status == "failed" and st.status == "verified":
            notes.append("holds only for theta* = 0: the printed equation writes cos(theta~avg) "
                         "for z3 = cos(theta~ + theta*)")
        if st.status == "failed" and holds(avg[key].subs(ths, 0), -printed):
            notes.append(f"the printed averaged {key} rate is exactly the negative of what the "
                         f"period average gives")
        st.finding = "; ".join(notes) or None
        steps.append(st)
    # eq:theta_avg_dot: the printed integrand vs eq:tilde_theta
    printed_int_th = (k2 * (-(-C2 * D * sp.cos(lam) + a * w0 * sp.sin(lam)) * Z3
                            + (a * w0 * sp.cos(lam) + C1 * D * sp.sin(lam)) * Z4)) / w0
    model_int_th = frates["theta_tilde"]
    st = check_identity("theta_avg_integrand", "the integrand of eq:theta_avg_dot is "
                        "eq:tilde_theta with the estimate written out", model_int_th,
                        printed_int_th, label="eq:theta_avg_dot",
                        name=r"\frac{d\tilde\theta}{d\tau}(\lambda)")
    if st.status == "failed" and holds(model_int_th, -printed_int_th):
        st.finding = ("the printed integrand is exactly the negative of eq:tilde_theta's: it "
                      "drops the leading minus sign")
    steps.append(st)
    steps.append(check_identity(
        "theta_avg_from_printed_integrand", "the printed averaged heading rate follows from the "
        "printed (sign-dropped) integrand", _window_average(
            printed_int_th.subs({D: _delta_of_lambda(), Z3: sp.cos(tht), Z4: sp.sin(tht)})),
        printed_th, label="eq:theta_avg_dot"))
    # the final matrix
    derived = appendix_averaged_system(rd)
    printed = paper_averaged_system()
    for i, name in enumerate(("z1_tilde_avg", "z2_tilde_avg", "z5", "z6")):
        tex = {"z1_tilde_avg": r"\tilde z_{1,\mathrm{avg}}",
               "z2_tilde_avg": r"\tilde z_{2,\mathrm{avg}}", "z5": "z_5", "z6": "z_6"}[name]
        st = check_identity(f"matrix_{name}", f"row {i + 1} of the final averaged matrix "
                            f"(d{name}/dtau)", derived.rhs[i], printed.rhs[i],
                            label="Appendix, final matrix", name=rf"\frac{{d{tex}}}{{d\tau}}")
        if st.status == "failed" and holds(derived.rhs[i], -printed.rhs[i]):
            st.finding = ("the printed row is exactly the negative of the derived one: it "
                          "inherits the sign of the printed averaged heading rate")
        steps.append(st)
    return steps


def prop2_lyapunov() -> sp.Expr:
    """V of the averaged system ([1] Appendix): 1/2 (C1 c1 z~1^2 + C2 c2 z~2^2 + z5^2 + z6^2)."""
    return (C1 * c1 * zt1a**2 + C2 * c2 * zt2a**2 + S.z5**2 + S.z6**2) / 2


def standard_form_limits(reading: Reading | None = None) -> dict[str, sp.Expr]:
    """The tau-rates of z~1, z~2, theta~ as omega0 -> infinity (Delta, z3, z4 fixed).

    Averaging theory needs the rates in the time scale tau to be O(1/omega0)
    (the variables are then slow). A non-zero limit means the variable moves
    by O(1) within one dither period: it is not slow, and freezing it over the
    window is not justified.

    Parameters
    ----------
    reading : Reading, optional
        Reading of the ESC law.

    Returns
    -------
    dict
        Limits of d/dtau z~1, z~2, theta~ for omega0 -> infinity.
    """
    return {name: sp.simplify(sp.limit(r, w0, sp.oo)) for name, r in frozen_rates(reading).items()}


# --------------------------------------------------------------------------------------
# The corrected averaged model: first-order averaging in the phase-locked frame
# --------------------------------------------------------------------------------------


def _laurent(expr: sp.Expr) -> dict[int, sp.Expr]:
    """Coefficients of a Laurent polynomial in the symbol w = exp(i tau)."""
    acc: dict[int, list[sp.Expr]] = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        n, rest = 0, []
        for f in sp.Mul.make_args(term):
            b, ex = f.as_base_exp()
            if b == _W:
                if not ex.is_Integer:
                    raise ValueError(f"not a Laurent monomial in w: {term}")
                n += int(ex)
            else:
                if f.has(_W):
                    raise ValueError(f"not a Laurent monomial in w: {term}")
                rest.append(f)
        acc.setdefault(n, []).append(sp.Mul(*rest))
    out = {n: sp.Add(*cs) for n, cs in acc.items()}
    return {n: c for n, c in out.items() if c != 0}


def _trig_tau(expr: sp.Expr) -> sp.Expr:
    """Write cos/sin of tau (and of tau + psi0) through w = exp(i tau)."""
    x = sp.expand(sp.expand_trig(expr))
    cos_t = (_W + 1 / _W) / 2
    sin_t = (_W - 1 / _W) / (2 * sp.I)
    return x.subs({sp.cos(tau): cos_t, sp.sin(tau): sin_t})


def _phase(theta_expr: sp.Expr) -> dict:
    """Cosine and sine of tau + psi0 in terms of cos tau, sin tau, C0, S0."""
    return {
        sp.cos(theta_expr): sp.cos(tau) * C0 - sp.sin(tau) * S0,
        sp.sin(theta_expr): sp.sin(tau) * C0 + sp.cos(tau) * S0,
    }


@dataclass(frozen=True)
class PhaseLockedModel:
    """The corrected averaged ESC model (first-order averaging, phase-locked frame).

    Attributes
    ----------
    field : Field
        The potential (polynomial).
    reading : Reading
        The ESC reading (dither_amplitude must be a_omega0).
    states : tuple of sympy.Symbol
        ``(zbar1, zbar2, etabar)``: center of the dither circle [m] and the
        averaged washout state.
    rhs : tuple of sympy.Expr
        d/dt of each state (physical time), with sin(psi0), cos(psi0)
        substituted.
    rhs_general : tuple of sympy.Expr
        The same in terms of ``S_0 = sin(psi0)``, ``C_0 = cos(psi0)``.
    psi0 : dict
        ``{"sin": ..., "cos": ...}`` of the locked relative heading.
    rho0 : sympy.Expr
        Signed radius of the dither circle, U0(psi0) [m].
    beta : sympy.Expr
        W0(psi) = beta sin(psi): locking needs |beta| > 1 (k2 a > 1).
    kappa : sympy.Expr
        Locking rate -W0'(psi0) > 0 (per unit of tau).
    U0, W0 : sympy.Expr
        The omega0-sized parts of u/omega0 and omega/omega0, functions of psi.
    validity : tuple of str
        The assumptions and the domain of validity.
    """

    field: Field
    reading: Reading
    states: tuple[sp.Symbol, ...]
    rhs: tuple[sp.Expr, ...]
    rhs_general: tuple[sp.Expr, ...]
    psi0: dict
    rho0: sp.Expr
    beta: sp.Expr
    kappa: sp.Expr
    U0: sp.Expr
    W0: sp.Expr
    # dataclasses.field: the attribute `field` above shadows the name in this class body
    validity: tuple[str, ...] = dataclasses.field(default_factory=tuple)

    def locked_orbit(self, values) -> dict[str, float]:
        """The locked orbit at numeric parameter values (whether the heading locks at all).

        Parameters
        ----------
        values : mapping of str to float
            Parameter values by name (``k1``, ``k2``, ``a``, ...; others are ignored).

        Returns
        -------
        dict
            ``beta`` and ``locks`` (``|beta| > 1``, i.e. k2 a > 1); where it locks also
            ``psi0`` [rad], ``rho0`` [m] (signed radius of the dither circle) and ``kappa``
            (locking rate per unit of tau).
        """
        sub = {S.parameter_symbol(k): float(v) for k, v in values.items()
               if k in S.PARAMETER_NAMES}
        beta = float(self.beta.subs(sub))
        if abs(beta) <= 1:
            return {"beta": beta, "locks": False}
        return {"beta": beta, "locks": True,
                "psi0": math.atan2(float(self.psi0["sin"].subs(sub)),
                                   float(self.psi0["cos"].subs(sub))),
                "rho0": float(self.rho0.subs(sub)), "kappa": float(self.kappa.subs(sub))}

    def loop(self) -> ClosedLoop:
        """The averaged model as a :class:`~sourceseek.symbolic.model.ClosedLoop` (autonomous).

        Its initial center is the end state of the locking layer
        (:func:`initial_layer_loop`), passed as the two extra parameters
        ``zbar1_0, zbar2_0``; the averaged washout state starts where the
        full loop's does (eta is slow: the layer does not move it).
        """
        fparams = tuple(sorted(self.field.parameters, key=lambda s: s.name))
        J0 = self.field.expr.subs({S.z1: Z10, S.z2: Z20}, simultaneous=True)
        eta0 = sp.Integer(0) if self.reading.washout_init == "rest" else J0
        return ClosedLoop(
            name="esc_phase_locked_average",
            law="esc",
            states=self.states,
            rhs=self.rhs,
            time=None,
            parameters=(k1, k2, a, h, C1, C2, w0, *fparams, ZB10, ZB20),
            field=self.field,
            reading=self.reading,
            signals={"J": self.field.expr.subs({S.z1: zb1, S.z2: zb2}, simultaneous=True)},
            initial_state=(ZB10, ZB20, eta0),
            labels=("eq:ESC_control_laws",),
        )


def _collect(x: sp.Expr) -> sp.Expr:
    """Group an expanded expression by the states (cheap, unlike simplify)."""
    return sp.collect(x, [zb1, zb2, etab])


def _law_parts(reading: Reading):
    """The ESC law's u and omega with theta = tau + psi, t = tau/omega0, Delta symbolic."""
    Jm = S.J_measured
    law = model.esc_law(Jm, reading, theta=tau + psi, t=tau / w0)
    u = sp.expand(law["u"].subs(Jm, D + S.eta))
    om = sp.expand(law["omega"].subs(Jm, D + S.eta))
    U0 = sp.diff(u, w0)
    W0 = sp.diff(om, w0)
    U1 = sp.expand(u - w0 * U0)
    W1 = sp.expand(om - w0 * W0)
    if sp.diff(U1, w0) != 0 or sp.diff(W1, w0) != 0:
        raise ValueError("the ESC law is not affine in omega0 in the phase-locked frame")
    U0 = sp.simplify(sp.expand_trig(U0))
    W0 = sp.simplify(sp.expand_trig(W0))
    if U0.has(tau) or W0.has(tau) or U0.has(D) or W0.has(D):
        raise ValueError("the omega0-sized terms depend on more than psi")
    return U0, W0, U1, W1


def phase_locked_model(fld: Field | None = None,
                       reading: Reading | None = None) -> PhaseLockedModel:
    """Derive the corrected averaged ESC model for a polynomial field.

    Parameters
    ----------
    fld : Field, optional
        A polynomial potential (default: the quadratic map of Sec. V).
    reading : Reading, optional
        The ESC reading; ``dither_amplitude`` must be ``a_omega0`` (with ``a``
        the omega0-sized terms vanish and this model does not apply).

    Returns
    -------
    PhaseLockedModel

    Raises
    ------
    ValueError
        If the field is not polynomial or the reading has no phase locking.
    """
    fld = fld or FIELDS["quadratic"]
    rd = (reading or Reading()).resolved("esc")
    # the equations do not depend on the washout's initial state (only the loop's initial
    # state does, read from the model's reading): one derivation serves both readings
    eq_rd = dataclasses.replace(rd, washout_init="rest")
    key = (fld.name, sp.srepr(fld.expr), tuple(sorted((s.name, v) for s, v in
                                                       fld.parameters.items())), eq_rd)
    if key not in _PL_CACHE:
        if fld.is_polynomial:
            deg = sp.Poly(fld.expr, S.z1, S.z2).total_degree()
            if deg > MAX_DEGREE_PHASE_LOCKED:
                raise ValueError(f"the phase-locked model is derived for polynomial fields of "
                                 f"degree <= {MAX_DEGREE_PHASE_LOCKED}; this one has degree {deg}")
        with symbolic_time_limit("deriving the phase-locked averaged model"):
            _PL_CACHE[key] = _phase_locked_model(fld, eq_rd)
    pl = _PL_CACHE[key]
    return pl if pl.reading == rd else dataclasses.replace(pl, reading=rd)


_PL_CACHE: dict = {}
#: Highest polynomial degree of J for which the harmonic balance is attempted (its cost grows
#: quickly: about 9, 22 and 47 s for degrees 6, 8 and 10 on this project's 2-core machine).
MAX_DEGREE_PHASE_LOCKED = 10


def _phase_locked_model(fld: Field, rd: Reading) -> PhaseLockedModel:
    if not fld.is_polynomial:
        raise ValueError(f"the phase-locked model needs a polynomial field; {fld.name!r} is not")
    U0, W0, U1, W1 = _law_parts(rd)
    if W0 == 0:
        raise ValueError("no phase locking: the angular velocity has no omega0-sized term "
                         f"under dither_amplitude={rd.dither_amplitude}")
    beta = sp.simplify(W0 / sp.sin(psi))
    if beta.has(psi):
        raise ValueError(f"W0(psi) is not proportional to sin(psi): {W0}")
    # psi' = -1 + W0(psi) = 0 at sin(psi0) = 1/beta; stable where W0'(psi0) = beta cos(psi0) < 0
    sign_beta = sp.sign(beta.subs({k2: 1, a: 1}))
    s0 = 1 / beta
    c0 = -sign_beta * sp.sqrt(1 - 1 / beta**2)
    at0 = {sp.sin(psi): S0, sp.cos(psi): C0}
    rho0 = U0.subs(at0)
    drho0 = sp.diff(U0, psi).subs(at0)
    dW0 = sp.diff(W0, psi).subs(at0)
    # leading-order position: z = c + rho0 v_perp(theta), v_perp = (sin, -cos), theta = tau+psi0
    th = tau + psi
    ph = _phase(th)
    v = [sp.cos(th).subs(ph), sp.sin(th).subs(ph)]
    vp = [sp.sin(th).subs(ph), -sp.cos(th).subs(ph)]
    J = fld.expr  # field parameters stay symbols (they are parameters of the loop)
    z_lead = {S.z1: zb1 + rho0 * vp[0], S.z2: zb2 + rho0 * vp[1]}
    Delta0 = J.subs(z_lead, simultaneous=True) - etab
    u1 = U1.subs(at0).subs(ph).subs({D: Delta0, S.eta: etab})
    w1 = W1.subs(at0).subs(ph).subs({D: Delta0, S.eta: etab})
    W1L = _laurent(_trig_tau(w1))
    # periodic psi1 of psi1' = dW0 psi1 + W1: mode n of psi1' is i n W1_n / (i n - dW0)
    dpsi1 = {n: sp.I * n * cn / (sp.I * n - dW0) for n, cn in W1L.items() if n != 0}
    avg = []
    for i in range(2):
        # <U1 v - psi1' (rho0' v_perp + rho0 v)>: the mean of a product is sum_n A_n B_-n
        X = _laurent(_trig_tau(drho0 * vp[i] + rho0 * v[i]))
        mean = _laurent(_trig_tau(u1 * v[i])).get(0, 0) - sum(
            c * X.get(-n, 0) for n, c in dpsi1.items())
        avg.append(_collect(sp.expand(sp.expand_complex(mean))))
    # averaged washout: eta' = h (<J(c + rho0 v_perp)> - eta)
    J_mean = _laurent(_trig_tau(J.subs(z_lead, simultaneous=True))).get(0, 0)
    eta_rate = h * (_collect(sp.expand(sp.expand_complex(J_mean))) - etab)
    general = (avg[0], avg[1], eta_rate)
    values = {S0: s0, C0: c0}
    rhs = tuple(_collect(sp.expand(x.subs(values))) for x in general)
    for x in rhs[:2]:
        if x.has(sp.I):
            raise ValueError("averaged center dynamics are not real: derivation error")
    return PhaseLockedModel(
        field=fld,
        reading=rd,
        states=(zb1, zb2, etab),
        rhs=rhs,
        rhs_general=general,
        psi0={"sin": s0, "cos": c0},
        rho0=sp.simplify(rho0.subs(values)),
        beta=beta,
        kappa=sp.simplify(-dW0.subs(values)),
        U0=U0,
        W0=W0,
        validity=(
            "dither amplitude a*omega0 (reading dither_amplitude=a_omega0)",
            f"phase locking: |beta| > 1 with beta = {sp.sstr(beta)}, i.e. k2 a > 1",
            "first order in 1/omega0 on finite time intervals: the washout error and the "
            "demodulated term C Delta / (a omega0) small against the locking rate",
            "polynomial J (the harmonic balance is finite)",
            "the boundary layer of the locking transient at t = 0 (initial_layer_loop)",
        ),
    )


def initial_layer_loop(pl: PhaseLockedModel) -> ClosedLoop:
    """The locking transient at t = 0 in the fast time tau (omega0 -> infinity).

    States ``(psi, zbar1, zbar2, Q1, Q2)``: the relative heading, the circle's
    center, and the integrals of the leading-order position
    ``z = zbar + U0(psi) v_perp(tau + psi)`` over tau (for the period
    average of the layer). The time symbol of the returned loop is ``t`` but
    stands for tau. Initial state: psi(0) = theta0 and
    zbar(0) = z(0) - U0(theta0) v_perp(theta0).

    Parameters
    ----------
    pl : PhaseLockedModel
        The averaged model whose layer this is.

    Returns
    -------
    ClosedLoop
    """
    T = S.t  # stands for tau
    th = T + psi
    v = sp.Matrix([sp.cos(th), sp.sin(th)])
    vp = sp.Matrix([sp.sin(th), -sp.cos(th)])
    dpsi = -1 + pl.W0
    dc = -dpsi * (sp.diff(pl.U0, psi) * vp + pl.U0 * v)
    Q1, Q2 = sp.symbols("Q1 Q2", real=True)
    zpos = sp.Matrix([zb1, zb2]) + pl.U0 * vp
    U0_init = pl.U0.subs(psi, THETA0)
    fparams = tuple(sorted(pl.field.parameters, key=lambda s: s.name))
    return ClosedLoop(
        name="esc_initial_layer",
        law="esc",
        states=(psi, zb1, zb2, Q1, Q2),
        rhs=(dpsi, dc[0], dc[1], zpos[0], zpos[1]),
        time=T,
        parameters=(k1, k2, a, h, C1, C2, w0, *fparams),
        field=pl.field,
        reading=pl.reading,
        signals={"J": sp.Integer(0)},
        initial_state=(THETA0, Z10 - U0_init * sp.sin(THETA0), Z20 + U0_init * sp.cos(THETA0),
                       sp.Integer(0), sp.Integer(0)),
        labels=("eq:ESC_control_laws",),
    )


def with_position_integrals(loop: ClosedLoop) -> ClosedLoop:
    """`loop` with two more states I1, I2 = integrals of z1, z2 over time.

    With them, the moving average zbar(t) = (omega0/2pi) (I(t + 2pi/omega0) - I(t))
    is exact to the integrator's accuracy.

    Parameters
    ----------
    loop : ClosedLoop
        A closed loop with states z1, z2.

    Returns
    -------
    ClosedLoop
    """
    I1, I2 = sp.symbols("I1 I2", real=True)
    return ClosedLoop(
        name=loop.name + "_with_integrals",
        law=loop.law,
        states=(*loop.states, I1, I2),
        rhs=(*loop.rhs, S.z1, S.z2),
        time=loop.time,
        parameters=loop.parameters,
        field=loop.field,
        reading=loop.reading,
        signals=dict(loop.signals),
        initial_state=(*loop.initial_state, sp.Integer(0), sp.Integer(0)),
        labels=loop.labels,
    )
