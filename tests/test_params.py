import math

import pytest

from sourceseek.core.errors import ParameterError, ReadingError, UnknownNameError
from sourceseek.core.params import (
    FAN_FIT,
    NEXUS,
    PARAMETER_SETS,
    SENSOR_CALIBRATION,
    SWEEPS,
    FanFit,
    InitialCondition,
    NexusRobot,
    ParameterSet,
    default_parameter_set,
    get_parameter_set,
    parse_number,
    parse_set_assignments,
)
from sourceseek.core.readings import Reading, parse_reading_assignments
from sourceseek.symbolic import symbols as S


def test_paper_sets_by_name():
    esc = get_parameter_set("esc_quadratic")
    assert dict(esc.values) == dict(a=0.2, h=3.0, C_z1=0.5, C_z2=0.5, omega0=10.0, k1=1.0, k2=20.0)
    ics = [(ic.z1, ic.z2, ic.theta_deg) for ic in esc.initial_conditions]
    assert ics == [(-7, 6, 90), (6, 8, 30)]
    nq = get_parameter_set("esc_parabolic")
    assert (nq["a"], nq["h"], nq["C_z1"], nq["C_z2"]) == (0.2, 2.0, 0.1, 0.1)
    exp = get_parameter_set("esc_experiment")
    assert (exp["a"], exp["h"], exp["C_z1"], exp["k1"], exp["k2"]) == (0.8, 0.5, 0.2, 1.0, 20.0)
    assert SWEEPS["esc_experiment_omega0"].values == (0.2, 0.4, 0.6, 1.5)
    sets = (PARAMETER_SETS[f"grad_quadratic_{c}"] for c in "abc")
    assert [(p["k1"], p["k2"], p.T) for p in sets] == [(1, 1, 1000), (1, 10, 100), (0.1, 10, 50)]
    assert (NEXUS.r, NEXUS.d_W, NEXUS.d_L) == (0.05, 0.3, 0.3)
    assert FAN_FIT.coefficients == (68.54, -102.80, 36.13, 6.41, -0.34) and FAN_FIT.r_f == 0.45
    assert (SENSOR_CALIBRATION.gain, SENSOR_CALIBRATION.R0) == (23.80, 47600.0)


def test_sweep_sets_carry_horizons():
    sets = SWEEPS["esc_quadratic_omega0"].parameter_sets()
    assert [(s["omega0"], s.T) for s in sets] == [(3, 20), (10, 50), (60, 350), (100, 3500)]


@pytest.mark.parametrize("bad, name", [
    (dict(omega0=float("nan")), "omega0"), (dict(omega0=0.0), "omega0"),
    (dict(omega0=-1.0), "omega0"), (dict(h=float("inf")), "h"), (dict(k1=float("nan")), "k1"),
    (dict(a="0.2"), "a"),
])
def test_invalid_values_name_the_parameter(bad, name):
    with pytest.raises(ParameterError, match=name):
        get_parameter_set("esc_quadratic").with_values(**bad)


def test_invalid_horizon_and_ic():
    with pytest.raises(ParameterError, match="horizon"):
        get_parameter_set("esc_quadratic").with_horizon(0)
    with pytest.raises(ParameterError, match="horizon"):
        get_parameter_set("esc_quadratic").with_horizon(float("inf"))
    with pytest.raises(ParameterError, match="theta_deg"):
        InitialCondition(0, 0, float("nan"))
    with pytest.raises(ParameterError, match="r"):
        NexusRobot(r=0)
    with pytest.raises(ParameterError, match="five"):
        FanFit(coefficients=(1.0, 2.0))


def test_hypothesis_violations_are_warnings_not_errors():
    ps = get_parameter_set("esc_quadratic").with_values(k1=-1.0, a=0.0)
    w = ps.warnings()
    assert any("k1" in x and "k1 > 0" in x for x in w)
    assert any(x.startswith("a = 0") for x in w)
    assert get_parameter_set("esc_quadratic").warnings() == []


@pytest.mark.parametrize("text", ["nan", "inf", "-inf", "0x10", "1_000", "", "1e", "--1", "1.2.3"])
def test_parse_number_refuses(text):
    with pytest.raises(ParameterError):
        parse_number(text, "x")


def test_parse_number_accepts():
    assert parse_number(" -1.5e-3 ", "x") == -1.5e-3
    assert parse_number(".5", "x") == 0.5


def test_set_assignments():
    assert parse_set_assignments(["k1=0.5", "omega0 = 100"]) == {"k1": 0.5, "omega0": 100.0}
    for bad, msg in [(["k1"], "malformed"), (["zz=1"], "unknown parameter 'zz'"),
                     (["k1=1", "k1=2"], "twice"), (["k1=abc"], "k1"), (["omega0=0"], "positive"),
                     (["=3"], "malformed")]:
        with pytest.raises(ParameterError, match=msg):
            parse_set_assignments(bad)


def test_settable_names_are_glossary_symbols():
    from sourceseek.core.params import SETTABLE

    assert SETTABLE == S.PARAMETER_NAMES
    for name in SETTABLE:
        assert S.parameter_symbol(name).name == name


def test_unknown_set_name():
    with pytest.raises(UnknownNameError, match="unknown parameter set 'nope'"):
        get_parameter_set("nope")


def test_default_sets():
    assert default_parameter_set("esc", "quadratic").name == "esc_quadratic"
    assert default_parameter_set("esc", "parabolic_valley").name == "esc_parabolic"
    assert default_parameter_set("gradient", "cubic_valley").name == "grad_cubic_a"
    assert default_parameter_set("esc", "expr").name == "esc_quadratic"


def test_readings():
    r = Reading()
    assert r.resolved("gradient").grad_perp == "minus90"
    assert r.resolved("esc").grad_perp == "plus90"
    assert Reading(grad_perp="plus90").resolved("gradient").grad_perp == "plus90"
    assert parse_reading_assignments(["washout_init=steady"]).washout_init == "steady"
    for bad, msg in [(["grad_perp=sideways"], "not one of"), (["colour=red"], "unknown reading"),
                     (["grad_perp"], "malformed"), (["washout_init=rest", "washout_init=steady"],
                                                    "twice")]:
        with pytest.raises(ReadingError, match=msg):
            parse_reading_assignments(bad)


def test_parameter_set_to_dict_roundtrip():
    d = get_parameter_set("grad_cubic_c").to_dict()
    assert d["values"] == {"k1": 0.1, "k2": 5.0} and d["T"] == 500.0
    ps = ParameterSet("x", "gradient", {"k1": 2, "k2": 3}, "quadratic")
    assert math.isclose(ps["k1"], 2.0)
