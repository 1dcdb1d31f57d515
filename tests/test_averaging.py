import json
import math

import numpy as np
import pytest
import sympy as sp

from sourceseek.codegen import generate as codegen
from sourceseek.core.readings import Reading
from sourceseek.studies.averaging_error import (
    averaging_error_sweep,
    fit_order,
    quadratic_coefficients,
)
from sourceseek.symbolic import averaging as A
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS, get_field


def test_appendix_steps_that_hold_and_those_that_do_not():
    steps = {s.id: s for s in A.appendix_steps()}
    failed = {k for k, s in steps.items() if s.status == "failed"}
    assert failed == {"first_delta_expansion", "theta_avg", "theta_avg_integrand",
                      "matrix_z5", "matrix_z6"}
    for sid in ("delta", "e_rate", "tilde_z1", "tilde_z2", "tilde_theta", "first_delta",
                "second_delta", "z1_avg", "z2_avg", "matrix_z1_tilde_avg",
                "theta_avg_from_printed_integrand", "first_delta_typo_harmless"):
        assert steps[sid].status == "verified", sid
    # the averaged heading rate as derived is minus the printed one: residual = -2 * printed
    th = steps["theta_avg"]
    assert sp.simplify(th.residual + 2 * sp.expand(th.rhs)) == 0
    # z1_avg holds only with theta* = 0
    assert "theta* = 0" in steps["z1_avg"].finding


def test_printed_and_derived_averaged_systems_differ_only_in_heading_sign():
    p, d = A.paper_averaged_system(), A.appendix_averaged_system()
    assert sp.expand(p.rhs[0] - d.rhs[0]) == 0 and sp.expand(p.rhs[1] - d.rhs[1]) == 0
    assert sp.expand(p.rhs[2] + d.rhs[2]) == 0 and sp.expand(p.rhs[3] + d.rhs[3]) == 0


def test_standard_form_limits_show_the_heading_is_not_slow():
    lim = A.standard_form_limits()
    assert all(v != 0 for v in lim.values())
    # under the reading "dither amplitude a" the heading rate is O(1/omega0) ...
    lim_a = A.standard_form_limits(Reading(dither_amplitude="a"))
    assert lim_a["theta_tilde"] == 0
    # ... but the Appendix's shifted positions are still not slow (the shift presumes amplitude a)
    assert lim_a["z1_tilde"] != 0


def test_phase_locked_model_matches_the_hand_derivation_for_the_quadratic_map():
    pl = A.phase_locked_model(FIELDS["quadratic"])
    k1, k2, a, C = S.k1, S.k2, S.a, S.C_z1
    c0 = sp.sqrt(1 - 1 / (k2 * a) ** 2)
    x, y = A.zb1, A.zb2
    g = sp.Matrix([-2 * x, -2 * y])
    gperp = sp.Matrix([-g[1], g[0]])
    expected = (k1**2 * C * c0 / 2) * (a * c0 * g + gperp / k2)
    assert sp.simplify(pl.rhs[0].subs(S.C_z2, C) - expected[0]) == 0
    assert sp.simplify(pl.rhs[1].subs(S.C_z1, S.C_z2).subs(S.C_z2, C) - expected[1]) == 0
    assert sp.simplify(pl.rho0 - k1 * a * c0) == 0
    assert sp.simplify(pl.kappa - k2 * a * c0) == 0
    # the averaged washout state does not enter the center dynamics (first order)
    assert all(sp.diff(f, A.etab) == 0 for f in pl.rhs[:2])


def test_phase_locked_model_minus90_reading_locks_backwards():
    pl = A.phase_locked_model(FIELDS["quadratic"], Reading(grad_perp="minus90"))
    assert sp.simplify(pl.psi0["sin"] - 1 / (S.k2 * S.a)) == 0
    assert float(pl.psi0["cos"].subs({S.k2: 20, S.a: 0.2})) < 0  # stable lock with cos < 0


def test_phase_locked_model_refuses_what_it_does_not_cover():
    with pytest.raises(ValueError, match="no phase locking"):
        A.phase_locked_model(FIELDS["quadratic"], Reading(dither_amplitude="a"))
    with pytest.raises(ValueError, match="polynomial"):
        A.phase_locked_model(FIELDS["fan"])


@pytest.mark.parametrize("name", ["quadratic_general",
                                  pytest.param("parabolic_valley", marks=pytest.mark.slow)])
def test_symbolic_and_generated_corrected_model_agree(rng, name):
    pl = A.phase_locked_model(get_field(name))
    loop = pl.loop()
    comp = codegen.compile_closed_loop(loop)
    for _ in range(10):
        x = rng.uniform(-2, 2, 3)
        p = np.concatenate([rng.uniform(0.1, 2, 7), rng.uniform(-1, 1, len(loop.parameters) - 7)])
        p[1], p[2] = 20.0, 0.2  # keep k2 a > 1 so that cos(psi0) is real
        sub = dict(zip(loop.states, x, strict=True)) | dict(zip(loop.parameters, p, strict=True))
        exact = np.array([float(sp.N(f.subs(sub), 20)) for f in loop.rhs])
        assert np.allclose(comp.rhs(0.0, x, p), exact, rtol=1e-11, atol=1e-12)


def test_position_integrals_give_the_moving_average():
    loop = A.with_position_integrals(model.gradient_closed_loop(FIELDS["quadratic"], Reading()))
    comp = codegen.compile_closed_loop(loop)
    from sourceseek.numeric.simulate import integrate

    tr = integrate(comp, (4, 3, 30), {"k1": 1.0, "k2": 10.0}, 5.0, samples=2001)
    I1 = tr.state("I1")
    trap = np.concatenate([[0], np.cumsum((tr.z1[1:] + tr.z1[:-1]) / 2 * np.diff(tr.t))])
    assert np.max(np.abs(I1 - trap)) < 1e-5


def test_fit_order_and_quadratic_coefficients():
    w = np.array([10.0, 20.0, 40.0, 80.0])
    assert abs(fit_order(w, 3.0 * w**-1.5) - 1.5) < 1e-12
    assert abs(fit_order(w, [1.0, None, 0.25, 0.125]) - 1.0) < 1e-12  # None is skipped
    assert fit_order([1, 2], [1, 2]) is None
    q = quadratic_coefficients(get_field("quadratic_general", {"c1": 2.0, "z1_star": 1.0}))
    assert q == pytest.approx({"c1": 2.0, "c2": 1.0, "z1_star": 1.0, "z2_star": 0.0, "J_star": 0.0})
    assert quadratic_coefficients(get_field("parabolic_valley")) is None
    assert quadratic_coefficients(get_field("-z1**2 - z1*z2 - z2**2")) is None


OMEGAS = (40.0, 80.0, 160.0, 320.0)


@pytest.fixture(scope="module")
def sweep_steady():
    return averaging_error_sweep("quadratic", (-7, 6, 90), omega0=OMEGAS, T=8.0,
                                 reading={"washout_init": "steady"})


def test_corrected_model_converges_at_first_order(sweep_steady):
    r = sweep_steady
    assert 0.85 <= r.order_corrected <= 1.15
    assert all(r.error_corrected[i + 1] < r.error_corrected[i] for i in range(len(OMEGAS) - 1))
    assert r.verdict_corrected.startswith("tends to zero")


def test_paper_averaged_system_error_does_not_tend_to_zero(sweep_steady):
    r = sweep_steady
    assert r.order_paper_tail < 0.3
    assert min(r.error_paper) > 0.5  # metres: the paper's model misses the averages by O(1)
    assert r.verdict_paper.startswith("does not tend to zero")


def test_sweep_states_its_evidence(sweep_steady):
    r = sweep_steady
    for o, ci in ((r.order_corrected, r.order_corrected_ci), (r.order_paper, r.order_paper_ci),
                  (r.order_corrected_tail, r.order_corrected_tail_ci)):
        assert ci[0] <= o <= ci[1]
    assert r.verdict_corrected_reason and r.verdict_paper_reason
    assert r.tail_corrected["n_tail"] >= 4
    spi = r.small_perturbation
    assert spi["quantity"] == "C*Delta/A" and len(spi["eps"]) == len(OMEGAS)
    assert (not spi["small"]) == any("small-perturbation" in n for n in r.notes)
    assert r.models["corrected"]["reading"] == r.reading


def test_errors_are_averaging_errors_not_solver_errors(sweep_steady):
    r = sweep_steady
    for s, e in zip(r.solver_error, r.error_corrected, strict=True):
        assert s < 1e-3 * e


def test_sweep_is_reproducible_to_1e_6(sweep_steady):
    again = averaging_error_sweep("quadratic", (-7, 6, 90), omega0=OMEGAS, T=8.0,
                                  reading={"washout_init": "steady"})
    for a, b in zip(again.error_corrected + again.error_paper,
                    sweep_steady.error_corrected + sweep_steady.error_paper, strict=True):
        assert abs(a - b) <= 1e-6


def test_blow_up_is_reported_per_omega0_not_raised():
    r = averaging_error_sweep("quadratic", (-7, 6, 90), omega0=(10.0, 100.0), T=3.0)
    assert r.failures[0] is not None and "escapes to infinity" in r.failures[0]
    assert r.error_paper[0] is None and r.error_corrected[0] is None
    assert r.failures[1] is None and r.error_corrected[1] is not None


def test_k2a_below_one_is_outside_the_corrected_models_domain():
    r = averaging_error_sweep("quadratic", (-7, 6, 90), omega0=(50.0, 100.0), T=2.0,
                              set_values={"a": 0.04}, reading={"washout_init": "steady"})
    assert all(e is None for e in r.error_corrected)
    assert any("does not phase-lock" in n for n in r.notes)


def test_cli_averaging_json(capsys):
    from sourceseek.cli import main

    assert main(["averaging", "--json", "--omega0", "50", "100", "200", "--T", "3",
                 "--reading", "washout_init=steady"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("omega0", "error_paper", "order_paper", "error_corrected", "order_corrected",
                "definition"):
        assert key in d
    assert len(d["error_paper"]) == 3 and math.isfinite(d["order_corrected"])


@pytest.mark.parametrize("args, needle", [
    (["--omega0", "0"], "must be positive"),
    (["--omega0", "-3"], "must be positive"),
    (["--omega0", "nan"], "not a number"),
    (["--T", "0"], "must be positive"),
    (["--set", "omega0=5"], "use --omega0"),
    (["--field", "__import__('os')"], "refused"),
    (["--plot", "x.txt"], "must end in"),
])
def test_cli_averaging_bad_input(args, needle, tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", "averaging", *args],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 2 and needle in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_corrected_model_first_order_on_the_parabolic_valley_with_unequal_C():
    r = averaging_error_sweep("parabolic_valley", (-1, 2, -60), omega0=(40.0, 80.0, 160.0, 320.0),
                              T=6.0, params="esc_parabolic", set_values={"C_z2": 0.2},
                              reading={"washout_init": "steady"})
    assert r.error_paper == [None] * 4
    assert 0.8 <= r.order_corrected <= 1.2


@pytest.mark.slow
def test_section_numbers_resolve_with_the_second_order_model_and_the_map(tmp_path, monkeypatch):
    """Every number the section prints (with locked2 and the map) is the value at its key."""
    import re

    import sourceseek.report.sections.averaging_error as sec
    from sourceseek.report.build import SectionContext
    from sourceseek.report.document import iter_numbers, render_latex
    from sourceseek.studies.averaging_map import PAPER_FIELD_CASES, field_orders, validity_map

    def tiny(*, quick=False, precomputed=None):
        out = {init: averaging_error_sweep("quadratic", sec.IC, omega0=(80.0, 160.0, 300.0),
                                           T=1.5, reading={"washout_init": init},
                                           keep_curves=True,
                                           models=("paper", "locked1", "locked2"))
               for init in ("rest", "steady")}
        out["map"] = validity_map("quadratic", sec.IC, k2a=(0.6, 4.0), omega0=(100.0, 200.0),
                                  T=1.0, models=("paper", "locked1", "locked2"),
                                  reading={"washout_init": "steady"})
        out["k2a_scan"] = []
        out["fields"] = field_orders((PAPER_FIELD_CASES[0], PAPER_FIELD_CASES[-1]),
                                     omega0=(100.0, 200.0, 300.0, 400.0), T=1.0)
        return out

    monkeypatch.setattr(sec, "run", tiny)
    (tmp_path / "figures").mkdir()
    s = sec.report_section(SectionContext(quick=False, out_dir=tmp_path,
                                          figures_dir=tmp_path / "figures"))
    root = {"averaging": s.results}
    n = 0
    for num in iter_numbers(s.blocks):
        cur = root
        for part in re.findall(r"[^.\[\]]+", num.key):
            cur = cur[int(part)] if isinstance(cur, list) else cur[part]
        assert cur == num.value, num.key
        n += 1
    assert n > 20
    st = s.results["steady"]
    assert st["order_locked2"] > 1.8 and st["locked2_ratio_at_top"]["ratio"] > 5
    assert s.results["map"]["applies"]["locked2"] == [False, True]
    rows = s.results["fields"]["rows"]
    assert [r["field"] for r in rows] == ["quadratic"] * 5 + ["fan"] * 5
    assert {r["model"] for r in rows if r["field"] == "quadratic" and r["applies"]} == {
        "paper", "locked1", "locked2", "dither_a"}
    tex = render_latex(s.blocks)
    assert "second-order" in tex.lower() and "averaging_map" in tex


def test_cli_averaging_map_json(capsys):
    from sourceseek.cli import main

    assert main(["averaging", "--map", "--k2a", "0.6", "4", "--omega0", "100", "200", "300",
                 "--T", "1", "--model", "paper", "--model", "locked1", "--json",
                 "--reading", "washout_init=steady"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["models"] == ["paper", "locked1"] and d["k2a"] == [0.6, 4.0]
    assert d["a"] == pytest.approx([0.03, 0.2])
    assert d["applies"]["locked1"] == [False, True]
    assert d["errors"]["locked1"][0] == [None] * 3 and all(e > 0 for e in d["errors"]["locked1"][1])
    e = d["errors"]["locked1"][1]
    assert e[0] > e[1] > e[2]  # first order: the error falls with omega0 where it locks
    assert d["orders"]["paper"][1]["word"] in ("tends to zero", "does not tend to zero",
                                               "undetermined")


def test_cli_k2a_needs_map(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", "averaging", "--k2a", "2"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 2 and "--k2a is an option of --map" in p.stderr


def test_phase_locked_model_shares_its_equations_across_washout_readings():
    """One derivation serves both washout readings; the loop starts where each reading says."""
    rest = A.phase_locked_model(FIELDS["quadratic"], Reading(washout_init="rest"))
    steady = A.phase_locked_model(FIELDS["quadratic"], Reading(washout_init="steady"))
    assert rest.reading.washout_init == "rest" and steady.reading.washout_init == "steady"
    assert rest.rhs == steady.rhs and rest.beta == steady.beta
    assert rest.loop().initial_state[2] == 0
    assert steady.loop().initial_state[2] == FIELDS["quadratic"].expr.subs(
        {S.z1: model.Z10, S.z2: model.Z20}, simultaneous=True)
