"""Second-order averaging of the ESC loop in the phase-locked frame, with its locking layer.

The first-order corrected model (:func:`sourceseek.symbolic.averaging.phase_locked_model`)
is the leading term of an expansion in eps = 1/omega0. This module derives the next term,
symbolically and from the model's closed loop (eq:ESC_control_laws with the washout), by
the next order of the near-identity transformation. Nothing is typed by hand: every
coefficient below comes out of the closed loop by a change of variables, Taylor expansion
and harmonic balance.

1. **The exact locked frame** (:func:`locked_frame_system`). With the dither amplitude
   a*omega0 (as printed), u = omega0 U0(psi) + U1 and omega = omega0 W0(psi) + W1 with
   psi = theta - omega0 t. In the time tau = omega0 t and the variables (psi, c, eta),
   ``z = c + R(tau, psi)``, ``R = U0(psi) v_perp(tau + psi)``, ``v_perp = (sin, -cos)``, the
   closed loop reads exactly ``y' = F0(tau, y) + eps F1(tau, y)`` with y = (psi, c1, c2,
   eta) (affine in eps; checked).

2. **The outer expansion** (:func:`second_order_locked_model`). The heading locks,
   psi = psi0 + eps phi1 + eps^2 phi2, sin(psi0) = 1/beta, with the locking rate kappa =
   -dF0_psi/dpsi(psi0) > 0; the slow variables x = (c, eta) follow
   ``x = xbar + eps x1(tau, xbar) + O(eps^2)``, x1 2pi-periodic with zero mean, and

       dxbar/dtau = eps Fbar1(xbar) + eps^2 Fbar2(xbar).

   With P = F0_x, Q = F1_x, g = F1_psi, f = F0_psi (all at psi0, their psi-derivatives
   by Taylor expansion) the orders are (mode n of a 2pi-periodic function of tau by
   harmonic balance on w = exp(i tau)):

   * eps:   phi1' = -kappa phi1 + g;  Fbar1 + x1' = P_psi phi1 + Q;
   * eps^2: phi2' = -kappa phi2 + f_psipsi phi1^2 / 2 + g_psi phi1 + g_x x1 - phi1_x Fbar1;
     Fbar2 = < P_psi phi2 + P_psipsi phi1^2 / 2 + Q_psi phi1 + Q_x x1 >.

   Fbar1 is the first-order model (checked against it). The position the model
   predicts is the near-identity map back to the loop's coordinates:
   ``z = cbar + R(tau, psi0) + eps (x1_c + R_psi(tau, psi0) phi1) + O(eps^2)``.

3. **The locking layer at the next order** (:meth:`SecondOrderLockedModel.layer_loop`).
   The transient of psi at t = 0 lasts O(1) in tau. Its expansion y = Y0(tau) + eps Y1(tau)
   solves Y0' = F0(tau, Y0) (the first-order model's layer) and the variational equation
   Y1' = dF0/dy(tau, Y0) Y1 + F1(tau, Y0), both derived from F0, F1 by differentiation.
   Matching with the outer expansion gives the outer initial state
   ``xbar(0) = x_inf + eps K``, ``K = lim (X1(tau) - tau Fbar1(x_inf) - x1(tau, x_inf))``,
   and the composite approximation outer + layer - common part.

**Fixed parameters.** With ``values`` (:func:`second_order_locked_model`) the loop's
parameters other than omega0 enter the harmonic balance as the exact rationals of their
decimal values, so the algebra works with numbers instead of symbols; the result is the
same model at those parameters, its coefficients rounded to doubles once, at the end.
The symbolic derivation and the fixed one agree at those parameters to rounding (tested);
a numeric study that runs one parameter set uses the second (it is far cheaper).

Domain of validity: reading dither_amplitude = a_omega0, phase locking (k2 a > 1),
polynomial J (the harmonic balance is finite), finite horizon in t, eps small against
the locking rate (C Delta / (a omega0) small).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import sympy as sp

from sourceseek.core.limits import symbolic_time_limit, symbolic_timeout_s
from sourceseek.core.readings import Reading
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.averaging import (
    _W,
    C0,
    S0,
    ZB10,
    ZB20,
    PhaseLockedModel,
    _laurent,
    etab,
    phase_locked_model,
    psi,
    zb1,
    zb2,
)
from sourceseek.symbolic.fields import FIELDS, Field
from sourceseek.symbolic.model import THETA0, Z10, Z20, ClosedLoop

__all__ = [
    "MAX_DEGREE_SECOND_ORDER",
    "SecondOrderLockedModel",
    "fixed_values",
    "locked_frame_system",
    "second_order_locked_model",
]

tau = S.tau
k1, k2, a, h, C1, C2, w0 = S.k1, S.k2, S.a, S.h, S.C_z1, S.C_z2, S.omega0
#: eps = 1/omega0, the expansion parameter.
eps = sp.Symbol("epsilon", positive=True)
#: The locking rate kappa (a positive symbol in the harmonic balance's denominators).
kap = sp.Symbol("kappa", positive=True)
#: sin(psi), cos(psi) as polynomial variables (psi-derivatives act on them as a derivation).
SP, CP = sp.symbols("s_psi c_psi", real=True)
#: Initial averaged washout state of the outer solution (eta0 + eps K_eta).
ETAB0 = sp.Symbol("etabar_0", real=True)
#: Highest polynomial degree of J for which the second-order harmonic balance is attempted.
MAX_DEGREE_SECOND_ORDER = 4
#: The derivation is one fixed cost (about 40 s for the quadratic map on this project's
#: 2-core machine, unloaded): it runs under this multiple of the symbolic time limit.
DERIVATION_TIME_FACTOR = 4
_X = (zb1, zb2, etab)


def _R(psi_expr: sp.Expr, U0: sp.Expr) -> sp.Matrix:
    """R(tau, psi) = U0(psi) v_perp(tau + psi): the dither circle's offset from its center."""
    th = tau + psi_expr
    return sp.Matrix([U0 * sp.sin(th), -U0 * sp.cos(th)])


def locked_frame_system(fld: Field | None = None, reading: Reading | None = None,
                        pl: PhaseLockedModel | None = None) -> dict:
    """The ESC closed loop written exactly in the phase-locked frame (tau, psi, c, eta).

    Derived from :func:`~sourceseek.symbolic.model.esc_closed_loop` (eq:ESC_control_laws,
    eq:unicycle_model, the washout) by the substitution theta = tau + psi,
    z = c + R(tau, psi), t = eps tau, omega0 = 1/eps.

    Parameters
    ----------
    fld : Field, optional
        The potential (default: the quadratic map of Sec. V).
    reading : Reading, optional
        The ESC reading (``dither_amplitude = a_omega0``).
    pl : PhaseLockedModel, optional
        The first-order model (its U0); derived when not given.

    Returns
    -------
    dict
        ``states`` (psi, zbar1, zbar2, etabar), ``F0``, ``F1`` (tuples of 4 expressions in
        tau, psi and the states: y' = F0 + eps F1 in the time tau), ``R`` (2-vector
        R(tau, psi)).

    Raises
    ------
    ValueError
        If the closed loop is not affine in eps in this frame.
    """
    fld = fld or FIELDS["quadratic"]
    rd = (reading or Reading()).resolved("esc")
    pl = pl or phase_locked_model(fld, rd)
    loop = model.esc_closed_loop(fld, rd)
    f = dict(zip(loop.states, loop.rhs, strict=True))
    R = _R(psi, pl.U0)
    sub = {S.z1: zb1 + R[0], S.z2: zb2 + R[1], S.theta: tau + psi, S.eta: etab,
           S.t: eps * tau, w0: 1 / eps}
    dpsi = sp.expand(eps * f[S.theta].subs(sub, simultaneous=True) - 1)
    dz = [sp.expand(eps * f[x].subs(sub, simultaneous=True)) for x in (S.z1, S.z2)]
    dc = [sp.expand(dz[i] - sp.diff(R[i], tau) - sp.diff(R[i], psi) * dpsi) for i in range(2)]
    deta = sp.expand(eps * f[S.eta].subs(sub, simultaneous=True))
    F = (dpsi, dc[0], dc[1], deta)
    if any(sp.diff(x, eps, 2) != 0 for x in F):
        raise ValueError("the closed loop is not affine in eps in the phase-locked frame")
    return {"states": (psi, *_X), "F0": tuple(sp.expand(x.subs(eps, 0)) for x in F),
            "F1": tuple(sp.expand(sp.diff(x, eps)) for x in F), "R": R}


# ---------------------------------------------------------------------------------------
# Laurent polynomials in w = exp(i tau); coefficients in a polynomial ring over Q(i)
# ---------------------------------------------------------------------------------------


def _poly_form(expr: sp.Expr) -> sp.Expr:
    """`expr` with sin/cos of tau through w and sin/cos of psi as SP, CP (expanded).

    Each sine and cosine of an integer combination of tau and psi is expanded on its own
    (cheap) and replaced; the product is expanded once.
    """
    w_c, w_s = (_W + 1 / _W) / 2, (_W - 1 / _W) / (2 * sp.I)
    base = {sp.cos(tau): w_c, sp.sin(tau): w_s, sp.cos(psi): CP, sp.sin(psi): SP}
    rep = {}
    for f in expr.atoms(sp.sin, sp.cos):
        arg = sp.expand(f.args[0])
        coeffs = sp.Poly(arg, tau, psi)
        if coeffs.total_degree() > 1 or coeffs.coeff_monomial(1) != 0 or any(
                not c.is_Integer for c in coeffs.coeffs()):
            raise ValueError(f"not a trigonometric polynomial in tau and psi: {f}")
        rep[f] = sp.expand(sp.expand_trig(type(f)(arg)).xreplace(base))
    x = sp.expand(expr.xreplace(rep))
    if x.has(tau) or x.has(psi):
        raise ValueError(f"not a trigonometric polynomial in tau and psi: {expr}")
    return x


class _Algebra:
    """Laurent polynomials {n: coefficient} whose coefficients live in one polynomial ring.

    The ring is Q[j, C_0, b, g, e_1..e_N, parameters, s_psi, c_psi, states] (FLINT's
    multivariate polynomials over Q, lexicographic): j stands for the imaginary unit
    (j^2 = -1), b for 1/beta = sin(psi0), C_0 for cos(psi0) (C_0^2 = 1 - b^2), g for
    1/(1 - b^2) = 1/C_0^2 and e_n for 1/(kappa^2 + n^2) = 1/(beta^2 - 1 + n^2), with
    kappa = -beta C_0 the locking rate. Both relations j^2 = -1 and C_0^2 = 1 - b^2 are
    applied after every product (remainders by j^2 + 1 and C_0^2 + b^2 - 1, whose leading
    terms are j^2 and C_0^2 in this order), so every operation of the harmonic balance is
    exact polynomial arithmetic, and the result is turned back into SymPy once, at the end.
    """

    def __init__(self, params: tuple, n_modes: int, beta: sp.Expr):
        import flint

        self.flint = flint
        self.params = tuple(params)
        self.b, self.g, self.j = sp.symbols("b_inv g_inv j_imag", real=True)
        self.e = sp.symbols(f"e_1:{n_modes + 1}", positive=True)
        self.syms = (self.j, C0, self.b, self.g, *self.e, *self.params, SP, CP, *_X)
        self.ctx = flint.fmpq_mpoly_ctx.get(tuple(f"x{k}" for k in range(len(self.syms))),
                                            "lex")
        self.idx = {q: k for k, q in enumerate(self.syms)}
        gens = self.ctx.gens()
        self.gen = dict(zip(self.syms, gens, strict=True))
        self.SR = sp.ring(self.syms, sp.QQ)[0]  # the parser from SymPy
        self.zero = self.ctx.from_dict({})
        self.n_modes = n_modes
        self._mod_j = self.gen[self.j] ** 2 + 1
        self._mod_c = self.gen[C0] ** 2 + self.gen[self.b] ** 2 - 1
        self.beta = beta
        self.kappa = self.reduce(-self.from_expr(beta) * self.gen[C0])
        self.values = {self.b: 1 / beta, self.g: beta**2 / (beta**2 - 1),
                       **{e: 1 / (beta**2 - 1 + (k + 1) ** 2) for k, e in enumerate(self.e)}}
        if isinstance(beta, sp.Rational):
            # fixed parameters: b, g and e_n are numbers, not generators
            for q, v in self.values.items():
                self.gen[q] = self.from_expr(v)
            self._mod_c = self.gen[C0] ** 2 + self.gen[self.b] ** 2 - 1

    def from_expr(self, expr: sp.Expr):
        p = self.SR.from_expr(expr)
        fq = self.flint.fmpq
        return self.ctx.from_dict({m: fq(int(v.numerator), int(v.denominator))
                                   for m, v in p.terms()})

    def to_expr(self, p) -> sp.Expr:
        d = {m: sp.QQ(int(v.p), int(v.q)) for m, v in p.to_dict().items()}
        return self.SR(d).as_expr() if d else sp.Integer(0)

    def reduce(self, p):
        """Apply j^2 = -1 and C_0^2 = 1 - b^2."""
        p = divmod(p, self._mod_j)[1]
        return divmod(p, self._mod_c)[1]

    def laurent(self, expr: sp.Expr) -> dict:
        return self._clean({n: self.reduce(self.from_expr(sp.expand(c).xreplace({sp.I: self.j})))
                            for n, c in _laurent(expr).items()})

    def dpsi(self, A: dict) -> dict:
        """d/dpsi (s_psi, c_psi as sin, cos)."""
        isp, icp = self.idx[SP], self.idx[CP]
        sp_, cp = self.gen[SP], self.gen[CP]
        return self._clean({n: cp * c.derivative(isp) - sp_ * c.derivative(icp)
                            for n, c in A.items()})

    def at_lock(self, A: dict) -> dict:
        imgs = [self.gen[q] for q in self.syms]
        imgs[self.idx[SP]] = self.gen[self.b]
        imgs[self.idx[CP]] = self.gen[C0]
        return self._clean({n: self.reduce(c.compose(*imgs)) for n, c in A.items()})

    def taylor(self, expr: sp.Expr, order: int) -> list[dict]:
        """Laurent coefficients of d^k expr / dpsi^k at psi0, k = 0..order."""
        cur, out = self.laurent(expr), []
        for k in range(order + 1):
            if k:
                cur = self.dpsi(cur)
            out.append(self.at_lock(cur))
        return out

    @staticmethod
    def _clean(A: dict) -> dict:
        return {n: c for n, c in A.items() if not c.is_zero()}

    def mul(self, A: dict, B: dict) -> dict:
        out: dict = {}
        for n, x in A.items():
            for m, y in B.items():
                out[n + m] = out[n + m] + x * y if n + m in out else x * y
        return self._clean({n: self.reduce(c) for n, c in out.items()})

    def add(self, *terms: dict) -> dict:
        out: dict = {}
        for A in terms:
            for n, x in A.items():
                out[n] = out[n] + x if n in out else x
        return self._clean(out)

    def scale(self, A: dict, s) -> dict:
        return self._clean({n: self.reduce(s * c) for n, c in A.items()})

    def dx(self, A: dict, x: sp.Symbol) -> dict:
        return self._clean({n: c.derivative(self.idx[x]) for n, c in A.items()})

    def solve_locked(self, G: dict) -> dict:
        """The 2pi-periodic solution of phi' = -kappa phi + G: mode n is G_n / (i n + kappa).

        1/(i n + kappa) = (kappa - i n) e_n for n != 0, and 1/kappa = -b C_0 g.
        """
        out = {}
        b, c0, g, j = (self.gen[q] for q in (self.b, C0, self.g, self.j))
        for n, c in G.items():
            if abs(n) > self.n_modes:
                raise ValueError(f"harmonic {n} beyond the algebra's {self.n_modes} modes")
            fac = (-b * c0 * g if n == 0 else
                   (self.kappa - j * n) * self.gen[self.e[abs(n) - 1]])
            out[n] = self.reduce(c * fac)
        return out

    def zero_mean_primitive(self, H: dict) -> dict:
        """The zero-mean 2pi-periodic x1 with x1' = H - <H>: mode n is H_n / (i n)."""
        j = self.gen[self.j]
        return {n: self.reduce(c * (-j) * self.flint.fmpq(1, n)) for n, c in H.items() if n}

    def _re_im(self, c):
        d = c.to_dict()
        re = self.ctx.from_dict({m: v for m, v in d.items() if m[0] == 0})
        im = self.ctx.from_dict({(0, *m[1:]): v for m, v in d.items() if m[0] == 1})
        return re, im

    def _expr(self, c) -> sp.Expr:
        if any(m[self.idx[SP]] or m[self.idx[CP]] for m in c.to_dict()):
            raise ValueError("sin/cos(psi) left after the expansion at the lock")
        return self.to_expr(c).xreplace(self.values)

    def mean(self, A: dict) -> sp.Expr:
        """The mean of a real periodic function, as SymPy; its imaginary part must cancel."""
        re, im = self._re_im(A.get(0, self.zero))
        if not im.is_zero():
            raise ValueError("the mean of a real function came out complex: derivation error")
        return self._expr(re)

    def time_domain(self, A: dict) -> sp.Expr:
        """sum_n A_n exp(i n tau) as a real expression in cos(n tau), sin(n tau)."""
        acc = sp.Integer(0)
        for n, c in A.items():
            cn = A.get(-n)
            if cn is None or cn != self._conj(c):
                raise ValueError("a real periodic function came out complex: derivation error")
            re, im = self._re_im(c)
            acc += self._expr(re) * sp.cos(n * tau) - self._expr(im) * sp.sin(n * tau)
        return acc

    def _conj(self, c):
        return self.ctx.from_dict({m: (-v if m[0] else v) for m, v in c.to_dict().items()})


@dataclass(frozen=True)
class SecondOrderLockedModel:
    """The second-order phase-locked averaged ESC model and its locking layer.

    Attributes
    ----------
    first : PhaseLockedModel
        The first-order model (its psi0, rho0, kappa, U0, W0).
    states : tuple of sympy.Symbol
        ``(zbar1, zbar2, etabar)``: the averaged center [m] and washout state.
    F1, F2 : tuple of sympy.Expr
        Fbar1 and Fbar2 (time tau): dxbar/dt = Fbar1 + Fbar2 / omega0 in physical time.
    x1 : tuple of sympy.Expr
        The zero-mean periodic near-identity term of (c, eta), functions of tau and xbar.
    phi1 : sympy.Expr
        The periodic first-order heading offset psi - psi0 = phi1 / omega0 + ...
    lift : tuple of sympy.Expr
        The eps-part of the position, x1_c + R_psi(tau, psi0) phi1 (2 expressions).
    R0 : tuple of sympy.Expr
        R(tau, psi0), the leading dither circle (2 expressions) [m].
    mean_lift : tuple of sympy.Expr
        <R_psi phi1>, the mean of the eps-part of the position over a period (2).
    system : dict
        The exact locked-frame system (:func:`locked_frame_system`).
    values : dict
        The substitution of S_0, C_0, kappa used in the expressions above.
    validity : tuple of str
        Assumptions and domain.
    fixed : tuple of (str, float)
        The parameters fixed in the derivation (name, value), sorted by name; empty for
        the symbolic model. Where not empty, the expressions above hold numbers in their
        place (coefficients rounded to doubles) and depend on tau, the states and omega0
        only.
    """

    first: PhaseLockedModel
    states: tuple[sp.Symbol, ...]
    F1: tuple[sp.Expr, ...]
    F2: tuple[sp.Expr, ...]
    x1: tuple[sp.Expr, ...]
    phi1: sp.Expr
    lift: tuple[sp.Expr, ...]
    R0: tuple[sp.Expr, ...]
    mean_lift: tuple[sp.Expr, ...]
    system: dict
    values: dict
    validity: tuple[str, ...] = dataclasses.field(default_factory=tuple)
    fixed: tuple[tuple[str, float], ...] = ()

    @property
    def field(self) -> Field:
        """The potential."""
        return self.first.field

    @property
    def reading(self) -> Reading:
        """The ESC reading."""
        return self.first.reading

    def _fparams(self) -> tuple:
        return tuple(sorted(self.field.parameters, key=lambda s: s.name))

    def rhs_t(self) -> tuple[sp.Expr, ...]:
        """d/dt of (zbar1, zbar2, etabar) in physical time: Fbar1 + Fbar2 / omega0."""
        return tuple(sp.expand(f1 + f2 / w0) for f1, f2 in zip(self.F1, self.F2, strict=True))

    def loop(self) -> ClosedLoop:
        """The outer model in physical time, with the integrals of its predicted position.

        States ``(zbar1, zbar2, etabar, I1, I2)``; ``I' = z_hat(t)`` with
        ``z_hat = zbar + R(omega0 t, psi0) + lift(omega0 t, xbar) / omega0`` (the
        near-identity map back to the loop's coordinates), so the model's one-period
        moving average is computed the same way as the full loop's. The initial state is
        the parameters ``zbar1_0, zbar2_0, etabar_0`` (the matched layer's end). For a model
        with :attr:`fixed` parameters the loop's parameters are omega0 and these three only.
        """
        I1, I2 = sp.symbols("I1 I2", real=True)
        to_t = {tau: w0 * S.t}
        zhat = [sp.expand(x + r.subs(to_t) + l.subs(to_t) / w0)
                for x, r, l in zip(self.states[:2], self.R0, self.lift, strict=True)]
        J = self.field.expr.subs({S.z1: zb1, S.z2: zb2}, simultaneous=True)
        inputs: tuple = (k1, k2, a, h, C1, C2, w0, *self._fparams())
        if self.fixed:  # the fixed parameters are numbers in the equations, not inputs
            J = J.xreplace(_fixed_subs(self.field, self.fixed))
            inputs = (w0,)
        return ClosedLoop(
            name="esc_phase_locked_average_2" + ("_fixed" if self.fixed else ""),
            law="esc",
            states=(*self.states, I1, I2),
            rhs=(*self.rhs_t(), *zhat),
            time=S.t,
            parameters=(*inputs, ZB10, ZB20, ETAB0),
            field=self.field,
            reading=self.reading,
            signals={"J": J},
            initial_state=(ZB10, ZB20, ETAB0, sp.Integer(0), sp.Integer(0)),
            labels=("eq:ESC_control_laws",),
        )

    def layer_loop(self) -> ClosedLoop:
        """The locking layer to first order in eps, in the fast time tau.

        States ``(psi, zbar1, zbar2, etabar)`` (Y0, the leading layer), ``(Y1_psi, Y1_z1,
        Y1_z2, Y1_eta)`` (its eps-correction, the variational equation), and the
        quadratures ``Q0 = int (c + R(tau, psi))`` and ``Q1 = int (Y1_c + R_psi Y1_psi)``
        of the position's two orders. The time symbol is ``t`` but stands for tau. Initial
        state: psi = theta0, c = z0 - R(0, theta0), eta as the full loop's, Y1 = Q = 0.
        """
        sysd = self.system
        y0 = sysd["states"]
        y1 = sp.symbols("Y1_psi Y1_z1 Y1_z2 Y1_eta", real=True)
        F0 = sp.Matrix(sysd["F0"])
        Jac = F0.jacobian(sp.Matrix(y0))
        dy1 = Jac * sp.Matrix(y1) + sp.Matrix(sysd["F1"])
        R = sysd["R"]
        Rpsi = sp.diff(R, psi)
        q = sp.symbols("Q0_1 Q0_2 Q1_1 Q1_2", real=True)
        q0 = [zb1 + R[0], zb2 + R[1]]
        q1 = [y1[1] + Rpsi[0] * y1[0], y1[2] + Rpsi[1] * y1[0]]
        to_t = {tau: S.t}
        rhs = [sp.expand(x).subs(to_t) for x in (*F0, *dy1, *q0, *q1)]
        U0i = self.first.U0.subs(psi, THETA0)
        J0 = self.field.expr.subs({S.z1: Z10, S.z2: Z20}, simultaneous=True)
        eta0 = sp.Integer(0) if self.reading.washout_init == "rest" else J0
        zero = sp.Integer(0)
        return ClosedLoop(
            name="esc_initial_layer_2",
            law="esc",
            states=(*y0, *y1, *q),
            rhs=tuple(rhs),
            time=S.t,
            parameters=(k1, k2, a, h, C1, C2, w0, *self._fparams()),
            field=self.field,
            reading=self.reading,
            signals={"J": zero},
            initial_state=(THETA0, Z10 - U0i * sp.sin(THETA0), Z20 + U0i * sp.cos(THETA0), eta0,
                           zero, zero, zero, zero, zero, zero, zero, zero),
            labels=("eq:ESC_control_laws",),
        )

    def matching_functions(self) -> dict:
        """The expressions the matching needs, as functions of (tau, xbar, parameters).

        Returns
        -------
        dict
            ``args`` (the argument symbols: tau, the states, then the loop's parameters),
            ``F1`` (3), ``x1`` (3), ``mean_lift`` (2).
        """
        args = (tau, *self.states, k1, k2, a, h, C1, C2, w0, *self._fparams())
        return {"args": args, "F1": self.F1, "x1": self.x1, "mean_lift": self.mean_lift}


_CACHE: dict = {}
_FRAME_CACHE: dict = {}


def second_order_locked_model(fld: Field | None = None,
                              reading: Reading | None = None, *,
                              values: Mapping[str, float] | None = None
                              ) -> SecondOrderLockedModel:
    """Derive the second-order phase-locked averaged model (cached per field and reading).

    Parameters
    ----------
    fld : Field, optional
        A polynomial potential of degree <= :data:`MAX_DEGREE_SECOND_ORDER` (default: the
        quadratic map of Sec. V).
    reading : Reading, optional
        The ESC reading (``dither_amplitude`` must be ``a_omega0``).
    values : mapping of str to float, optional
        Fix the loop's parameters other than omega0 (``k1, k2, a, h, C_z1, C_z2`` and the
        field's parameters, by name; a field parameter left out takes its default) at
        these numbers: each enters as the exact rational of its shortest decimal form, the
        harmonic balance runs on numbers, and the result's coefficients are rounded to
        doubles at the end (:attr:`SecondOrderLockedModel.fixed`). Default: the symbolic
        model, every parameter a symbol.

    Returns
    -------
    SecondOrderLockedModel

    Raises
    ------
    ValueError
        If the first-order model does not apply, or the field is not a polynomial of
        degree <= :data:`MAX_DEGREE_SECOND_ORDER`; with `values`, if a parameter has no
        value or its value is not a finite number, or the heading does not lock there
        (|beta| <= 1).
    """
    fld = fld or FIELDS["quadratic"]
    rd = (reading or Reading()).resolved("esc")
    pl = phase_locked_model(fld, rd)  # raises where the first-order model does not apply
    deg = sp.Poly(fld.expr, S.z1, S.z2).total_degree()
    if deg > MAX_DEGREE_SECOND_ORDER:
        raise ValueError(f"the second-order model is derived for polynomial fields of degree "
                         f"<= {MAX_DEGREE_SECOND_ORDER}; this one has degree {deg}")
    # the equations do not depend on the washout's initial state (only the layer's start
    # does): one derivation serves both readings of it
    eq_rd = dataclasses.replace(rd, washout_init="rest")
    fixed = () if values is None else fixed_values(fld, values)
    frame_key = (fld.name, sp.srepr(fld.expr), tuple(sorted((s.name, v) for s, v in
                                                             fld.parameters.items())), eq_rd)
    key = (*frame_key, fixed)
    if key not in _CACHE:
        with symbolic_time_limit("deriving the second-order phase-locked averaged model",
                                 DERIVATION_TIME_FACTOR * symbolic_timeout_s()):
            pl_eq = phase_locked_model(fld, eq_rd)
            # the exact locked frame is symbolic in every parameter: one per field and
            # reading, whatever parameters a derivation then fixes
            if frame_key not in _FRAME_CACHE:
                _FRAME_CACHE[frame_key] = locked_frame_system(pl_eq.field, pl_eq.reading, pl_eq)
            _CACHE[key] = _derive(pl_eq, _FRAME_CACHE[frame_key], fixed)
    return dataclasses.replace(_CACHE[key], first=pl)


def fixed_values(fld: Field, values: Mapping[str, float]) -> tuple[tuple[str, float], ...]:
    """The parameters a fixed-parameter derivation fixes, checked.

    Parameters
    ----------
    fld : Field
        The potential (its parameters, with their defaults, are fixed too).
    values : mapping of str to float
        Values by name: ``k1, k2, a, h, C_z1, C_z2`` and any field parameter (default:
        the field's); other names (``omega0``, initial states) are ignored.

    Returns
    -------
    tuple of (str, float)
        ``(name, value)`` sorted by name: the key of the derivation.

    Raises
    ------
    ValueError
        If a parameter has no value, or its value is not a finite number.
    """
    names = [q.name for q in (k1, k2, a, h, C1, C2)]
    defaults = {q.name: v for q, v in fld.parameters.items()}
    out = []
    for n in sorted([*names, *defaults]):
        v = values.get(n, defaults.get(n))
        if v is None:
            raise ValueError(f"no value for the parameter {n!r} to fix")
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"the value of {n!r} is not a number: {v!r}") from None
        if not math.isfinite(x):
            raise ValueError(f"the value of {n!r} is not finite: {x!r}")
        out.append((n, x))
    return tuple(out)


def _fixed_subs(fld: Field, fixed: tuple[tuple[str, float], ...]) -> dict:
    """{symbol: exact rational of its shortest decimal} for the fixed parameters.

    The symbols are those of `fld`'s loop: the gains and the field's own parameters.
    """
    by_name = {q.name: q for q in (k1, k2, a, h, C1, C2, *fld.parameters)}
    return {by_name[n]: sp.Rational(repr(x)) for n, x in fixed}


def _doubles(expr: sp.Expr) -> sp.Expr:
    """`expr` with each coefficient of its monomials rounded to a double.

    `expr` is exact, with numbers and square roots of numbers in its coefficients.
    """
    expr = sp.expand(expr)
    if expr.is_Number or not expr.free_symbols:
        return sp.Float(float(sp.N(expr, 40)))
    acc: dict = {}
    for t in sp.Add.make_args(expr):
        c, m = t.as_independent(*expr.free_symbols, as_Add=False)
        acc[m] = acc.get(m, sp.Integer(0)) + c
    values = {m: float(sp.N(c, 40)) for m, c in acc.items()}
    return sp.Add(*[sp.Float(v) * m for m, v in values.items() if v != 0.0])


def _derive(pl: PhaseLockedModel, sysd: dict,
            fixed: tuple[tuple[str, float], ...] = ()) -> SecondOrderLockedModel:
    deg = sp.Poly(pl.field.expr, S.z1, S.z2).total_degree()
    fparams = tuple(sorted(pl.field.parameters, key=lambda s: s.name))
    subs = _fixed_subs(pl.field, fixed) if fixed else {}
    beta = pl.beta.xreplace(subs)
    if fixed and abs(beta) <= 1:
        raise ValueError(f"the heading does not lock at these parameters: |beta| = "
                         f"{float(abs(beta)):.3g} <= 1 (k2 a <= 1)")
    alg = _Algebra(() if fixed else (k1, k2, a, h, C1, C2, *fparams), 4 * deg + 12, beta)
    F0 = [_poly_form(x.xreplace(subs)) for x in sysd["F0"]]
    F1 = [_poly_form(x.xreplace(subs)) for x in sysd["F1"]]
    # Taylor coefficients at the lock: f = F0_psi, g = F1_psi, P = F0_x, Q = F1_x
    f = alg.taylor(F0[0], 2)
    if set(f[1]) - {0} or set(f[2]) - {0}:
        raise ValueError("the locked heading's rate depends on tau: derivation error")
    # the locking rate: -dF0_psi/dpsi at psi0 is kappa = -beta C_0 (W0 = beta sin psi)
    if f[1].get(0, alg.zero) != -alg.kappa:
        raise ValueError("the locking rate is not -beta cos(psi0): derivation error")
    f_pp = f[2].get(0, alg.zero)
    one_half = alg.flint.fmpq(1, 2)
    g = alg.taylor(F1[0], 1)
    P = [alg.taylor(F0[i], 2) for i in (1, 2, 3)]
    Q = [alg.taylor(F1[i], 1) for i in (1, 2, 3)]
    # eps: phi1' = -kappa phi1 + g, Fbar1 + x1' = P_psi phi1 + Q
    phi1 = alg.solve_locked(g[0])
    H1 = [alg.add(alg.mul(P[i][1], phi1), Q[i][0]) for i in range(3)]
    Fb1 = [H.get(0, alg.zero) for H in H1]
    x1 = [alg.zero_mean_primitive(H) for H in H1]
    # eps^2: phi2' = -kappa phi2 + r
    phi1sq = alg.mul(phi1, phi1)
    r = alg.add(alg.scale(phi1sq, f_pp * one_half), alg.mul(g[1], phi1),
                *[alg.mul(alg.dx(g[0], _X[j]), x1[j]) for j in range(3)],
                *[alg.scale(alg.dx(phi1, _X[j]), -Fb1[j]) for j in range(3)])
    phi2 = alg.solve_locked(r)
    Fb2 = []
    for i in range(3):
        H2 = alg.add(alg.mul(P[i][1], phi2), alg.scale(alg.mul(P[i][2], phi1sq), one_half),
                     alg.mul(Q[i][1], phi1),
                     *[alg.mul(alg.dx(Q[i][0], _X[j]), x1[j]) for j in range(3)])
        Fb2.append(alg.mean(H2))
    # the near-identity map back to the position
    R = [x.xreplace(subs) for x in sysd["R"]]
    Rpsi = [alg.taylor(_poly_form(sp.diff(R[i], psi)), 0)[0] for i in range(2)]
    R0 = [alg.taylor(_poly_form(R[i]), 0)[0] for i in range(2)]
    lift = [alg.add(x1[i], alg.mul(Rpsi[i], phi1)) for i in range(2)]
    mean_lift = [alg.mean(alg.mul(Rpsi[i], phi1)) for i in range(2)]
    # the lock's values: sin psi0 = 1/beta, cos psi0 of the stable lock, kappa = -f_psi
    values = {S0: pl.psi0["sin"].xreplace(subs), C0: pl.psi0["cos"].xreplace(subs)}
    values[kap] = sp.simplify(alg.mean({0: alg.kappa}).subs(values))

    def fin(x):
        x = x.xreplace({C0: values[C0]})
        return _doubles(x) if fixed else x

    return SecondOrderLockedModel(
        first=pl,
        states=_X,
        F1=tuple(fin(alg.mean({0: x})) for x in Fb1),
        F2=tuple(fin(x) for x in Fb2),
        x1=tuple(fin(alg.time_domain(x)) for x in x1),
        phi1=fin(alg.time_domain(phi1)),
        lift=tuple(fin(alg.time_domain(x)) for x in lift),
        R0=tuple(fin(alg.time_domain(x)) for x in R0),
        mean_lift=tuple(fin(x) for x in mean_lift),
        system=sysd,
        values=values,
        validity=(*pl.validity[:2],
                  "second order in 1/omega0 on finite time intervals (next order of the "
                  "near-identity transformation)",
                  f"polynomial J of degree <= {MAX_DEGREE_SECOND_ORDER}",
                  "the locking layer at t = 0 to first order in 1/omega0 (variational "
                  "equation), matched to the outer solution"),
        fixed=fixed,
    )
