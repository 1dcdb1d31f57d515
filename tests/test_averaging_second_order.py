import json
import math

import numpy as np
import pytest
import sympy as sp

from sourceseek.codegen import generate as codegen
from sourceseek.core.readings import Reading
from sourceseek.symbolic import averaging_second_order as A2
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.averaging import etab, phase_locked_model, psi, zb1, zb2
from sourceseek.symbolic.fields import FIELDS


def test_locked_frame_system_is_the_closed_loop(rng):
    """y' = F0 + eps F1 in (tau, psi, c, eta) is the ESC loop after the change of variables."""
    rd = Reading(washout_init="steady").resolved("esc")
    sysd = A2.locked_frame_system(FIELDS["quadratic"], rd)
    loop = model.esc_closed_loop(FIELDS["quadratic"], rd)
    f = codegen.numpy_function(list(loop.rhs), [S.t, *loop.states, *loop.parameters])
    F = codegen.numpy_function([x + A2.eps * y for x, y in zip(sysd["F0"], sysd["F1"],
                                                               strict=True)],
                               [A2.tau, psi, zb1, zb2, etab, A2.eps, *loop.parameters[:6]])
    R = codegen.numpy_function([*sysd["R"], *sp.diff(sysd["R"], A2.tau),
                                *sp.diff(sysd["R"], psi)], [A2.tau, psi, *loop.parameters[:6]])
    for _ in range(10):
        tau, ps, c1, c2, eta = rng.uniform(-3, 3, 5)
        p = rng.uniform(0.2, 2.0, 6)
        w = rng.uniform(5, 50)
        r = np.array(R(tau, ps, *p), dtype=float)
        z = np.array([c1, c2]) + r[:2]
        full = np.array(f(tau / w, z[0], z[1], tau + ps, eta, *p, w), dtype=float) / w
        y = np.array(F(tau, ps, c1, c2, eta, 1 / w, *p), dtype=float)
        assert y[0] == pytest.approx(full[2] - 1, rel=1e-10, abs=1e-10)
        # z' = c' + R_tau + R_psi psi'
        assert y[1:3] + r[2:4] + r[4:6] * y[0] == pytest.approx(full[:2], rel=1e-9, abs=1e-9)
        assert y[3] == pytest.approx(full[3], rel=1e-10, abs=1e-10)


def test_second_order_model_refuses_what_it_does_not_cover():
    with pytest.raises(ValueError, match="no phase locking"):
        A2.second_order_locked_model(FIELDS["quadratic"], Reading(dither_amplitude="a"))
    with pytest.raises(ValueError, match="polynomial"):
        A2.second_order_locked_model(FIELDS["fan"])


@pytest.fixture(scope="module")
def m2():
    return A2.second_order_locked_model(FIELDS["quadratic"], Reading(washout_init="steady"))


@pytest.mark.slow
def test_first_order_part_is_the_first_order_model(m2):
    pl = phase_locked_model(FIELDS["quadratic"], Reading(washout_init="steady"))
    for x, y in zip(m2.F1, pl.rhs, strict=True):
        assert sp.simplify(x - y) == 0
    # the second-order centre field vanishes at the source, for every washout state
    for f in m2.F2[:2]:
        assert sp.expand(f.subs({zb1: 0, zb2: 0})) == 0
    assert any(f.has(etab) for f in m2.F2[:2])  # at second order the washout state enters


@pytest.mark.slow
def test_phi1_is_the_periodic_solution_of_the_locked_heading(m2):
    """phi1 from the harmonic balance against a numerical periodic solution of its ODE."""
    vals = {S.k1: 1.0, S.k2: 20.0, S.a: 0.2, S.h: 3.0, S.C_z1: 0.5, S.C_z2: 0.3}
    x = {zb1: 1.3, zb2: -0.7, etab: -2.0}
    kappa = float(m2.values[A2.kap].subs(vals))
    g = sp.expand(m2.system["F1"][0].subs(psi, sp.atan2(m2.values[A2.S0], m2.values[A2.C0])))
    gfun = sp.lambdify(A2.tau, g.subs({**vals, **x}), "math")
    phi = sp.lambdify(A2.tau, m2.phi1.subs({**vals, **x}), "math")
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda t, y: [-kappa * y[0] + gfun(t)], (0, 40 * math.pi), [0.0],
                    rtol=1e-11, atol=1e-12, dense_output=True)
    ts = np.linspace(38 * math.pi, 40 * math.pi, 50)
    assert np.allclose(sol.sol(ts)[0], [phi(t) for t in ts], atol=1e-7)


#: The Sec. V quadratic-map ESC set, but C_z2 != C_z1 so that no symmetry hides an error.
FIXED = {"k1": 1.0, "k2": 20.0, "a": 0.2, "h": 3.0, "C_z1": 0.5, "C_z2": 0.3}


@pytest.mark.slow
def test_fixed_parameters_give_the_symbolic_model_at_them(m2, rng):
    """The derivation on numbers (values=) is the symbolic model at those numbers."""
    mf = A2.second_order_locked_model(FIELDS["quadratic"], Reading(washout_init="steady"),
                                      values=FIXED)
    assert dict(mf.fixed) == FIXED and m2.fixed == ()
    sub = {getattr(S, n): sp.Rational(repr(v)) for n, v in FIXED.items()}
    names = ("F1", "F2", "x1", "lift", "R0", "mean_lift")
    for x in (*[e for n in names for e in getattr(mf, n)], mf.phi1):
        assert x.free_symbols <= {A2.tau, zb1, zb2, etab}
    for _ in range(8):
        pt = {A2.tau: rng.uniform(0, 2 * math.pi), zb1: rng.uniform(-5, 5),
              zb2: rng.uniform(-5, 5), etab: rng.uniform(-40, 0)}
        for n in names:
            for x, y in zip(getattr(mf, n), getattr(m2, n), strict=True):
                exact = sp.N(y.xreplace(sub).xreplace({k: sp.Rational(repr(v))
                                                        for k, v in pt.items()}), 30)
                # each term rounded once to a double: agreement to rounding of the terms
                scale = float(sp.N(sum(abs(t) for t in sp.Add.make_args(sp.expand(
                    y.xreplace(sub).xreplace(pt)))), 30)) + 1e-300
                assert abs(float(x.xreplace(pt)) - float(exact)) <= 1e-13 * scale, n
    loop = mf.loop()
    assert [q.name for q in loop.parameters] == ["omega0", "zbar1_0", "zbar2_0", "etabar_0"]


def test_fixed_parameters_are_checked():
    rd = Reading(washout_init="steady")
    with pytest.raises(ValueError, match="no value for the parameter 'k1'"):
        A2.second_order_locked_model(FIELDS["quadratic"], rd,
                                     values={k: v for k, v in FIXED.items() if k != "k1"})
    with pytest.raises(ValueError, match="not finite"):
        A2.second_order_locked_model(FIELDS["quadratic"], rd, values={**FIXED, "a": math.inf})
    with pytest.raises(ValueError, match="not a number"):
        A2.second_order_locked_model(FIELDS["quadratic"], rd, values={**FIXED, "a": "x"})
    with pytest.raises(ValueError, match="does not lock"):
        A2.second_order_locked_model(FIELDS["quadratic"], rd, values={**FIXED, "a": 0.04})


def test_locked2_study_refuses_other_parameters():
    from sourceseek.studies import averaging_error as AE

    fld = FIELDS["quadratic"]
    l2 = AE._locked2_for(fld, Reading(washout_init="steady").resolved("esc"), FIXED)
    with pytest.raises(ValueError, match="other values of a"):
        l2.prediction((-7.0, 6.0, math.pi / 2), {**FIXED, "a": 0.3, "omega0": 100.0},
                      np.linspace(0, 1, 11), omega0=100.0, kappa=4.0)


OMEGAS = (80.0, 160.0, 300.0)


@pytest.mark.slow
@pytest.mark.parametrize("ic, init", [((-7.0, 6.0, 90.0), "steady"), ((6.0, 8.0, 30.0), "steady"),
                                      ((-7.0, 6.0, 90.0), "rest")])
def test_second_order_model_converges_at_second_order(ic, init):
    from sourceseek.studies.averaging_error import averaging_error_sweep

    r = averaging_error_sweep("quadratic", ic, omega0=OMEGAS, T=4.0,
                              reading={"washout_init": init},
                              models=("paper", "locked1", "locked2"))
    e2 = r.model_results["locked2"]["errors"]
    assert all(e is not None for e in e2)
    assert all(b < a for a, b in zip(e2, e2[1:], strict=False))
    assert r.model_results["locked2"]["order"] >= 1.8
    assert e2[-1] * 5 <= r.error_corrected[-1]
    # the errors are averaging errors, not solver errors
    assert all(s < 1e-2 * e for s, e in zip(r.solver_error, e2, strict=True))
    d = r.to_dict()
    assert d["error_locked2"] == e2 and d["error_locked1"] == d["error_corrected"]


def test_cli_model_unknown_is_refused(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", "averaging", "--model", "nope"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 2 and "--model" in p.stderr


def test_default_models_keep_todays_keys(capsys):
    from sourceseek.cli import main

    assert main(["averaging", "--json", "--omega0", "50", "100", "200", "--T", "2",
                 "--reading", "washout_init=steady"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("omega0", "error_paper", "order_paper", "error_corrected", "order_corrected",
                "definition", "error_locked1", "order_locked1"):
        assert key in d
    assert d["models_run"] == ["paper", "locked1"] and "error_locked2" not in d
    assert d["error_locked1"] == d["error_corrected"]


@pytest.mark.slow
def test_cli_model_locked2_json(capsys):
    from sourceseek.cli import main

    assert main(["averaging", "--json", "--model", "locked2", "--omega0", "80", "160", "300",
                 "--T", "2", "--reading", "washout_init=steady"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["error_locked2"]) == 3 and math.isfinite(d["order_locked2"])
    assert d["error_paper"] and d["error_corrected"]  # today's keys are kept


@pytest.mark.slow
def test_locked2_proof_steps(monkeypatch):
    from sourceseek.proofs import locked2

    monkeypatch.setattr(locked2, "MEASURE", {"ic": (-7.0, 6.0, 90.0), "omega0": (400.0,),
                                             "T": 3.0})
    proof = locked2.build_proof(Reading(washout_init="steady"))
    st = {s.id: s for s in proof.steps}
    for sid in ("first_order_part", "F2_radial", "F2_decomposition", "source_equilibrium",
                "V_dot", "washout_average", "box_invariant", "practical_convergence"):
        assert st[sid].status == "verified", sid
    ctx = proof.context
    assert ctx["mu"] == pytest.approx(1.0 * 0.5 * 0.2 * (1 - 1 / 16))
    assert 0 < ctx["omega_min"] < math.inf
    pc = ctx["practical_convergence"]["400.0"]
    assert pc["above_omega_min"] == (400.0 >= ctx["omega_min"])
    assert 0 < pc["e2"] < pc["radius"] < ctx["r"]
    assert "converges to the source" in proof.conclusion
