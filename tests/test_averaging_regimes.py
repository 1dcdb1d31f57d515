"""The unlocked and dither-a averaged models: derivations, numeric checks, error studies, proofs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy as sp

from sourceseek.core.readings import Reading
from sourceseek.studies import averaging_regimes as AS
from sourceseek.symbolic import averaging_regimes as AR
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS


def test_center_map_solves_homological_equation_and_center_is_slow():
    cm = AR.center_map()
    assert all(r == 0 for r in cm["residual"])
    assert cm["omega0_free"]
    # a wrong map must leave a residual: drop the heading term of zeta
    parts = AR.law_split()
    z_wrong = cm["zeta"][0] + S.k1 / S.k2 * sp.cos(AR._TH)
    r = (sp.diff(z_wrong, AR.tau) + parts["W0"] * sp.diff(z_wrong, AR._TH)
         - parts["U0"] * sp.cos(AR._TH))
    assert sp.simplify(sp.expand_trig(r)) != 0


def test_psi_moments_match_quadrature_of_the_invariant_density():
    pm = AR.psi_moments(3)
    for bv in (-0.6, 0.3, 0.9):
        nu_v = math.sqrt(1 - bv * bv)
        ps = np.linspace(0, 2 * math.pi, 20001)[:-1]
        dens = 1 / (1 - bv * np.sin(ps))
        dens /= dens.sum()
        for n in (1, 2, 3, -2):
            num = complex(np.sum(np.exp(1j * n * ps) * dens))
            sym = complex(pm["moments"][n].subs({AR.beta: bv, AR.nu: nu_v}))
            assert abs(num - sym) < 1e-9
        period = float(pm["period"].subs(AR.nu, nu_v))
        assert period == pytest.approx(2 * math.pi / nu_v)


def test_unlocked_model_matches_time_average_along_the_orbit_unless_resonant():
    # quartic J: harmonics up to K = 5; k2 a = 0.6 gives nu = 0.8 = 4/5, a resonance
    um = AR.unlocked_model(FIELDS["parabolic_valley"])
    assert um.harmonics == 5
    # nu = 0.618 (golden ratio: far from every k/j), and nu = 0.8 = 4/5
    for k2, resonant in ((math.sqrt(1 - 0.618034**2) / 0.2, False), (3.0, True)):
        vals = {"k1": 1.0, "k2": k2, "a": 0.2, "h": 3.0, "C_z1": 0.5, "C_z2": 0.5,
                "omega0": 100.0}
        nu_v = math.sqrt(1 - (0.2 * k2) ** 2)
        assert AS.resonance_check(nu_v, um.harmonics, (1 - nu_v) / (0.2 * k2))["resonant"] \
            == resonant
        chk = AS.orbit_average_check(um, vals, (0.7, -0.4), 0.1, periods=200)
        if resonant:
            assert chk["relative"] > 1e-2, chk
        else:
            assert chk["relative"] < 1e-2, chk


def test_unlocked_quadratic_gain_is_nu_over_one_plus_nu():
    um = AR.unlocked_model(FIELDS["quadratic"])
    for ka in (0.3, 0.6, 0.95):
        vals = {S.k1: 1.0, S.k2: ka / 0.2, S.a: 0.2, S.C_z1: 0.5, S.C_z2: 0.5, S.h: 3.0}
        rate = float(um.rhs[0].subs(vals).subs({AR.zb1: 1.0, AR.zb2: 0.0}))
        nu_v = math.sqrt(1 - ka * ka)
        # grad J = -2 zbar: rate = (k1^2 a/2) nu/(1+nu) C (-2)
        assert rate == pytest.approx(0.5 * 0.2 * nu_v / (1 + nu_v) * 0.5 * -2.0, rel=1e-12)


def test_resonance_check():
    assert AS.resonance_check(0.5, 3, 0.5)["resonant"]
    ok = AS.resonance_check(0.8, 3, 1 / 3)
    assert not ok["resonant"]
    assert ok["min_divisor"] == pytest.approx(0.2)


def test_unlocked_error_decreases_and_regimes_are_refused():
    r = AS.unlocked_error(omega0=(60.0, 120.0, 240.0), T=4.0, set_values={"k2": 3.0},
                          reading=Reading(washout_init="steady"))
    assert r.applies
    assert all(e is not None for e in r.errors)
    assert r.errors[0] > r.errors[1] > r.errors[2]
    assert max(r.evidence["solver_error"]) < 1e-2 * min(r.errors)
    json.dumps(r.to_dict())
    locked = AS.unlocked_error(omega0=(60.0,), T=1.0)  # Sec. V set: k2 a = 4
    assert not locked.applies and "locks" in locked.reason
    da = AS.unlocked_error(omega0=(60.0,), T=1.0, set_values={"k2": 3.0},
                           reading=Reading(dither_amplitude="a"))
    assert not da.applies


def test_dither_a_split_and_first_order_silence():
    from sourceseek.symbolic import model

    loop = model.esc_closed_loop(FIELDS["parabolic_valley"], Reading(dither_amplitude="a"))
    split = AR.harmonic_split(loop)
    assert split["exact"]
    assert all(x == 0 for x in split["f0"][:3])
    # under a*omega0 the loop is not omega0-free: the split says so
    loop2 = model.esc_closed_loop(FIELDS["quadratic"], Reading())
    assert not AR.harmonic_split(loop2)["exact"]


def test_dither_a_error_on_horizons_proportional_to_omega0():
    r = AS.dither_a_error(omega0=(60.0, 120.0, 240.0), T=2.0,
                          reading=Reading(dither_amplitude="a", washout_init="steady"))
    assert r.horizons == pytest.approx([2.0, 4.0, 8.0])
    assert r.applies
    assert r.errors[0] > r.errors[1] > r.errors[2]
    assert r.evidence["trend"]["follows"]
    refused = AS.dither_a_error(omega0=(60.0,), T=1.0, reading=Reading())
    assert not refused.applies


@pytest.mark.slow
def test_unlocked_proof_verifies():
    from sourceseek.proofs import unlocked

    p = unlocked.build_proof(measure=False)
    assert p.verified, [s.id for s in p.steps if not s.ok]
