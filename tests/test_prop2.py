from sourceseek.api import prove
from sourceseek.core.readings import Reading


def test_prop2_proof_checks_the_argument_and_rejects_the_averaging_step():
    proof = prove("prop2")
    status = {s.id: s.status for s in proof.steps}
    for sid in ("V_dot", "V_dot_derived", "M_dot", "orthogonal", "lagrange",
                "averaged_convergence", "corrected_V_dot"):
        assert status[sid] == "verified", sid
    assert status["slow_variables"] == "failed"
    assert status["slow_heading_measured"] == "failed"
    assert status["M_dot_derived"] == "failed"
    assert not proof.verified
    meas = proof.context["slowness_measurement"]
    assert abs(meas["heading_turns_per_period_mean"] - 1.0) < 0.01  # locked: one turn per period


def test_prop2_under_dither_amplitude_a_has_no_corrected_model():
    proof = prove("prop2", Reading(dither_amplitude="a"))
    assert proof.step("corrected_model").status == "failed"
    assert "not applicable" in proof.step("corrected_model").detail
    # the conclusion is worded from the steps, so it changes with them
    assert "does not apply under this reading" in proof.conclusion
    assert "step slow_variables fails" in proof.conclusion
    assert proof.step("slow_heading_measured").status == "verified"
    assert proof.step("slow_heading_measured").finding is None
    default = prove("prop2")
    assert "converges to the source" in default.conclusion
    assert "slow_heading_measured" in default.conclusion


def test_prop2_findings_name_a_cause_only_when_a_check_backs_it():
    from sourceseek.symbolic.proof import holds

    proof = prove("prop2", Reading(dither_amplitude="a"))
    st = proof.step("theta_avg_integrand")
    assert st.status == "failed"
    # under this reading the printed integrand is not the negative of the derived one ...
    assert not holds(st.lhs, -st.rhs)
    # ... so no "drops the minus sign" finding is attached
    assert st.finding is None
    default = prove("prop2").step("theta_avg_integrand")
    assert holds(default.lhs, -default.rhs)
    assert "minus sign" in default.finding


def test_prove_prop2_cli_exit_status(capsys):
    from sourceseek.cli import main

    assert main(["prove", "prop2", "--json"]) == 1
