import numpy as np
import pytest
import sympy as sp

from sourceseek.codegen import generate as codegen
from sourceseek.core.readings import Reading
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS, get_field

z1, z2, th = S.z1, S.z2, S.theta


def test_gradient_loop_matches_the_printed_closed_loop():
    loop = model.gradient_closed_loop(FIELDS["quadratic"], Reading())
    g = sp.Matrix([-2 * z1, -2 * z2])
    v = sp.Matrix([sp.cos(th), sp.sin(th)])
    gperp = sp.Matrix([g[1], -g[0]])  # -90 degrees
    expected = [S.k1 * (v.T * g)[0] * sp.cos(th), S.k1 * (v.T * g)[0] * sp.sin(th),
                -S.k2 * (v.T * gperp)[0]]
    for derived, exp in zip(loop.rhs, expected, strict=True):
        assert sp.simplify(derived - exp) == 0
    assert loop.reading.grad_perp == "minus90"


def test_perp_orientations():
    g = sp.Matrix([3, 4])
    assert model.cross2(model.perp(g, "minus90"), g) == 25  # eq:crossproduct > 0
    assert model.cross2(model.perp(g, "plus90"), g) == -25
    with pytest.raises(ValueError):
        model.perp(g, "zero")


def test_esc_estimate_as_printed_and_reading_a():
    D = sp.Symbol("D")
    est = model.esc_gradient_estimate(D, Reading())
    w = S.omega0 * S.t
    assert sp.simplify(est[0] - (S.C_z1 * D * sp.sin(w) + S.a * S.omega0 * sp.cos(w))) == 0
    assert sp.simplify(est[1] - (-S.C_z2 * D * sp.cos(w) + S.a * S.omega0 * sp.sin(w))) == 0
    est_a = model.esc_gradient_estimate(D, Reading(dither_amplitude="a"))
    assert sp.simplify(est_a[0] - (S.C_z1 * D * sp.sin(w) + S.a * sp.cos(w))) == 0


def test_esc_loop_structure_and_washout_init():
    rest = model.esc_closed_loop(FIELDS["quadratic"], Reading())
    assert rest.state_names == ("z1", "z2", "theta", "eta")
    assert rest.time == S.t and rest.reading.grad_perp == "plus90"
    assert rest.initial_state[3] == 0
    steady = model.esc_closed_loop(FIELDS["quadratic"], Reading(washout_init="steady"))
    assert steady.initial_state[3] == -model.Z10**2 - model.Z20**2


def test_washout_state_space_is_the_loops_filter():
    A, B, C, D = model.washout_state_space()
    assert (A[0], B[0], C[0], D[0]) == (-S.h, S.h, -1, 1)
    # the ESC loop's eta equation is A eta + B J, its Delta is C eta + D J
    loop = model.esc_closed_loop(FIELDS["quadratic"], Reading())
    J = loop.signals["J"]
    assert sp.expand(loop.rhs[3] - (A[0] * S.eta + B[0] * J)) == 0
    assert sp.expand(loop.signals["Delta"] - (C[0] * S.eta + D[0] * J)) == 0
    # transfer function C (s - A)^-1 B + D = s / (s + h)
    s = sp.Symbol("s")
    assert sp.simplify(C[0] * B[0] / (s - A[0]) + D[0] - s / (s + S.h)) == 0


FIELD_NAMES = ["quadratic", "quadratic_general", "cubic_valley", "parabolic_valley", "fan"]


@pytest.mark.parametrize("name", FIELD_NAMES)
@pytest.mark.parametrize("law", ["gradient", "esc"])
def test_symbolic_and_generated_numeric_agree(name, law, rng):
    fld = FIELDS[name]
    loop = model.closed_loop(law, fld, Reading())
    comp = codegen.compile_closed_loop(loop)
    args = [*loop.states, *loop.parameters] + ([S.t] if loop.time is not None else [])
    f_np = codegen.numpy_function(list(loop.rhs), args)
    for _ in range(20):
        x = rng.uniform(-3, 3, len(loop.states))
        if name == "fan":
            x[:2] = rng.uniform(0.6, 3, 2) * rng.choice([-1, 1], 2)
        p = rng.uniform(0.1, 2, len(loop.parameters))
        t = float(rng.uniform(0, 10))
        sub = dict(zip(loop.states, x, strict=True)) | dict(zip(loop.parameters, p, strict=True))
        sub[S.t] = t
        exact = np.array([float(sp.N(e.subs(sub), 20)) for e in loop.rhs])
        cas = comp.rhs(t, x, p)
        nump = np.array(f_np(*x, *p, *([t] if loop.time is not None else [])), dtype=float)
        scale = 1 + np.abs(exact)
        assert np.all(np.abs(cas - exact) <= 1e-11 * scale)
        assert np.all(np.abs(nump - exact) <= 1e-11 * scale)


def test_compile_is_cached():
    loop = model.esc_closed_loop(FIELDS["quadratic"], Reading())
    assert codegen.compile_closed_loop(loop) is codegen.compile_closed_loop(
        model.esc_closed_loop(FIELDS["quadratic"], Reading()))


def test_fan_field_is_the_fitted_polynomial():
    fan = FIELDS["fan"]
    d = 1.3
    R = 0.45 / d
    v = 68.54 * R**4 - 102.80 * R**3 + 36.13 * R**2 + 6.41 * R - 0.34
    assert abs(float(fan.J.subs({z1: d, z2: 0})) - v) < 1e-12
    assert abs(float(fan.J.subs({z1: 0.6 * d, z2: -0.8 * d})) - v) < 1e-12


def test_field_parameters_can_be_set():
    f = get_field("quadratic_general", {"c1": 2.0, "z1_star": 1.5})
    assert f.maximizer == (1.5, 0.0)
    assert sp.simplify(f.J - (-2 * (z1 - 1.5) ** 2 - z2**2)) == 0
    assert f.is_quadratic and not FIELDS["cubic_valley"].is_quadratic
