"""Robustness: hostile input, numerical faults, hypotheses outside the theorems, files,
determinism and missing optional parts (issue 10).

Every bad input must give exit status 2, exactly one line on standard error that names
the problem, nothing on standard output and no file written.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sourceseek.cli import _join_expression_values, build_parser
from sourceseek.core.errors import ParameterError, ReadingError
from sourceseek.core.params import parse_set_assignments
from sourceseek.core.readings import parse_reading_assignments


def cli(*args, cwd, env=None, timeout=300):
    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", *args], capture_output=True,
                       text=True, cwd=cwd, timeout=timeout, env={**os.environ, **(env or {})})
    return p.returncode, p.stdout, p.stderr


def assert_refused(args, needle, tmp_path, env=None):
    code, out, err = cli(*args, cwd=tmp_path, env=env)
    lines = err.strip().splitlines()
    assert code == 2, (args, code, err[-500:])
    assert out == "", out[:200]
    assert len(lines) == 1, err
    assert needle.lower() in lines[0].lower(), (needle, lines[0])
    assert list(tmp_path.iterdir()) == [], list(tmp_path.iterdir())


HOSTILE_FIELDS = [
    ("__import__('os').system('echo pwned')", "refused"),
    ("().__class__.__bases__", "refused"),
    ("z1.__class__", "attribute access"),
    ("z1 + __builtins__", "double underscores"),
    ("__class__", "unknown field"),
    ("(lambda: 0)()", "lambda"),
    ("z1; import os", "one expression only"),
    ("`z1`", "backticks"),
    ("open('/etc/passwd')", "refused"),
    ("z1**(10**10)", "exponent exceeds"),
    ("(((9)**32)**32)**32*z1**2", "in magnitude"),
    ("((((z1**9)**9)**9)**9)", "degree"),
    ("z1+" * 34000 + "z1", "too long"),
    ("z1 + foo", "unknown name"),
    ("gamma(z1)", "unknown function"),
    ("z1 +", "not a formula"),
    ("", "empty"),
]


@pytest.mark.parametrize("verb", ["simulate", "averaging", "check", "drive"])
@pytest.mark.parametrize("field, needle", HOSTILE_FIELDS[:7] + HOSTILE_FIELDS[7:])
def test_hostile_field_expressions_are_refused_by_every_verb(verb, field, needle, tmp_path):
    extra = ["--ic", "1", "1", "0"] if verb == "simulate" else []
    assert_refused([verb, "--field", field, *extra], needle, tmp_path)


@pytest.mark.parametrize("args, needle", [
    (["simulate", "--ic", "1", "1", "0", "--T", "nan"], "not a number"),
    (["simulate", "--ic", "1", "1", "0", "--T", "inf"], "not a number"),
    (["simulate", "--ic", "1", "1", "0", "--T", "-1"], "must be positive"),
    (["simulate", "--ic", "1", "1", "0", "--samples", "0"], "positive integer"),
    (["simulate", "--ic", "1", "1", "0", "--samples", "2.5"], "positive integer"),
    (["simulate", "--ic", "1", "1", "0", "--set", "omega0=0"], "positive"),
    (["simulate", "--ic", "1", "1", "0", "--set", "omega0=-10"], "positive"),
    (["simulate", "--ic", "1", "1", "0", "--set", "h=nan"], "not a number"),
    (["simulate", "--ic", "1", "1", "0", "--set", "k1=1e999"], "not a finite number"),
    (["simulate", "--ic", "1", "1", "0", "--set", "k1==1"], "not a number"),
    (["simulate", "--ic", "1", "1", "0", "--set", "=1"], "malformed"),
    (["simulate", "--ic", "1", "1", "0", "--set", "k1=1", "--set", "k1=2"], "twice"),
    (["simulate", "--ic", "1", "1", "0", "--set", "__class__=1"], "unknown parameter"),
    (["simulate", "--ic", "1", "1", "0", "--json", "--csv"], "not allowed with"),
    (["simulate", "--ic", "1", "1", "0", "--reading", "grad_perp=both"], "not one of"),
    (["averaging", "--omega0", "0"], "must be positive"),
    (["averaging", "--omega0", "-5"], "must be positive"),
    (["averaging", "--omega0", "nan"], "not a number"),
    (["averaging", "--T", "0"], "must be positive"),
    (["averaging", "--set", "omega0=10"], "use --omega0"),
    (["check", "--field", "quadratic", "--region", "1", "0", "0", "1"], "region"),
    (["check", "--field", "quadratic", "--region", "0", "1", "nan", "1"], "not a number"),
    (["check", "--field", "quadratic", "--method", "guess"], "invalid choice"),
    (["drive", "--omega0", "0"], "must be positive"),
    (["drive", "--omega0", "inf"], "not a number"),
    (["drive", "--set", "omega0=1"], "--omega0"),
    (["lab", "--omega0", "-0.2"], "must be positive"),
    (["lab", "--runs", "0"], "positive integer"),
    (["lab", "--seed", "x"], "non-negative integer"),
    (["lab", "--law", "gradient", "--omega0", "0.2"], "esc only"),
    (["audit", "--claim", "no_such_claim"], "unknown claim"),
    (["reproduce", "--figure", "no_such_figure"], "unknown figure"),
    (["reproduce", "--all", "--figure", "grad_quadratic"], "not allowed with"),
    (["report", "--only", "no_such_section"], "unknown report section"),
    (["prove", "prop1", "--reading", "colour=red"], "unknown reading"),
    (["simulate", "--ic", "1", "1", "0", "--plot", "x.txt"], "must end in"),
    (["averaging", "--plot", "x.txt"], "must end in"),
    (["nosuchverb"], "invalid choice"),
])
def test_bad_numbers_options_and_contradictions(args, needle, tmp_path):
    assert_refused(args, needle, tmp_path)


def test_field_expressions_may_start_with_a_minus(tmp_path):
    code, out, err = cli("simulate", "--law", "gradient", "--field", "-z1**2-(z2-z1**2)**2",
                         "--ic", "1", "1", "0", "--T", "1", "--samples", "3", "--json",
                         cwd=tmp_path)
    assert code == 0, err
    assert json.loads(out)["field"] == "expr"
    assert _join_expression_values(["--field", "-z1", "--ic", "-1", "2", "3"]) == \
        ["--field=-z1", "--ic", "-1", "2", "3"]


def test_symbolic_work_is_bounded_in_time(tmp_path):
    t0 = time.perf_counter()
    code, out, err = cli("check", "--field", "-(z1**2+z2**2+z1*z2+1)**30", cwd=tmp_path,
                         env={"SOURCESEEK_SYMBOLIC_TIMEOUT": "3"})
    assert time.perf_counter() - t0 < 60
    assert code == 2 and "took longer than 3 s" in err and out == ""
    assert len(err.strip().splitlines()) == 1


def test_degree_limit_for_the_corrected_averaged_model(tmp_path):
    code, out, err = cli("averaging", "--field", "-(z1**2+z2**2)**16", "--omega0", "50", "100",
                         "200", "--T", "1", "--json", cwd=tmp_path)
    assert code == 0
    d = json.loads(out)
    assert d["error_corrected"] == [None, None, None]
    assert any("degree" in w for w in d["warnings"])


# --- property-based fuzzing of the option parsing ----------------------------------------

_key = st.sampled_from(["k1", "k2", "a", "h", "C_z1", "omega0", "zeta", "", "k1 ", "__x__"])
_val = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                 st.text(alphabet="0123456789.-+eE_xinfa ", max_size=8))


@given(st.lists(st.tuples(_key, st.sampled_from(["=", "", "=="]), _val), max_size=4))
def test_fuzz_set_assignments(items):
    texts = [k + sep + v for k, sep, v in items]
    try:
        out = parse_set_assignments(texts)
    except ParameterError as exc:
        assert "\n" not in str(exc)
        return
    for k, v in out.items():
        assert isinstance(v, float) and v == v and abs(v) != float("inf")
        if k in ("omega0", "h"):
            assert v > 0


@given(st.lists(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_=90 ", max_size=25), max_size=3))
def test_fuzz_reading_assignments(items):
    try:
        r = parse_reading_assignments(items)
    except ReadingError as exc:
        assert "\n" not in str(exc)
        return
    assert r.grad_perp in ("section", "minus90", "plus90")


@given(st.lists(st.one_of(st.sampled_from(["--ic", "--T", "--samples", "--law", "--json",
                                           "--csv", "--set", "--reading", "--field"]),
                          st.text(alphabet="0123456789.-+ezanif=", max_size=6)), max_size=8))
def test_fuzz_the_argument_parser_never_raises_anything_but_exit_2(argv):
    parser = build_parser()
    try:
        parser.parse_args(["simulate", *_join_expression_values(argv)])
    except SystemExit as exc:
        assert exc.code in (0, 2)


# --- numerical faults ---------------------------------------------------------------------

def test_a_batch_reports_failed_members_and_keeps_the_others():
    import numpy as np

    from sourceseek.api import resolve_setup
    from sourceseek.numeric.simulate import integrate_batch

    setup = resolve_setup("esc", "quadratic")
    ics = np.array([[-7.0, 6.0, 90.0], [6.0, 8.0, 30.0], [1.0, 1.0, 0.0]])
    b = integrate_batch(setup.compiled, ics, setup.params.values, 5.0, samples=51)
    assert 0 in b.failures and b.failures[0].cause == "blow-up"
    assert 0 < b.failures[0].time < 0.3
    ok = [j for j in range(3) if j not in b.failures]
    assert ok and all(np.isfinite(b.x[j]).all() for j in ok)


def test_a_certification_out_of_budget_is_undecided_never_holds():
    from sourceseek.studies.claims import check_field

    field = "-z1**2 - z2**2 + 0.5*sin(z1)*sin(z2)"  # one critical point, found only by boxes
    claims = ["lasalle_only_source", "unique_critical_point"]
    small = check_field(field, method="interval", max_boxes=2, claims=claims)
    assert {c.status for c in small.checks.values()} == {"undecided"}
    big = check_field(field, method="interval", max_boxes=20000, claims=claims)
    assert {c.status for c in big.checks.values()} == {"holds"}  # the budget was the reason


# --- hypotheses outside the theorems -------------------------------------------------------

@pytest.mark.parametrize("args, needle", [
    (["simulate", "--law", "gradient", "--ic", "1", "1", "0", "--T", "1", "--samples", "3",
      "--set", "k1=-1"], "k1 > 0"),
    (["simulate", "--law", "esc", "--field", "parabolic_valley", "--ic", "-1", "2", "-60",
      "--T", "1", "--samples", "3", "--reading", "washout_init=steady"], "not quadratic"),
    (["simulate", "--law", "esc", "--ic", "-7", "6", "90", "--T", "1", "--samples", "3",
      "--set", "a=0.02", "--reading", "washout_init=steady"], "k2 a"),
])
def test_violated_hypotheses_run_with_a_warning(args, needle, tmp_path):
    code, out, err = cli(*args, "--json", cwd=tmp_path)
    assert code == 0, err
    assert needle in err
    assert any(needle in w for w in json.loads(out)["warnings"])


# --- files ---------------------------------------------------------------------------------

def test_unwritable_output_gives_a_clear_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        code, out, err = cli("simulate", "--law", "gradient", "--ic", "1", "1", "0", "--T", "1",
                             "--samples", "3", "--plot", str(ro / "p.png"), cwd=tmp_path)
        assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1
    finally:
        ro.chmod(0o700)


def test_missing_output_folder_gives_a_clear_error(tmp_path):
    code, out, err = cli("simulate", "--law", "gradient", "--ic", "1", "1", "0", "--T", "1",
                         "--samples", "3", "--plot", str(tmp_path / "no" / "p.png"), cwd=tmp_path)
    assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_report_interrupted_by_a_signal_keeps_the_previous_report(sig, tmp_path):
    env = {"SOURCESEEK_CACHE": str(tmp_path / "cache")}
    out = tmp_path / "rep"
    code, _, err = cli("report", "--quick", "--no-pdf", "--only", "model", "prop1", "--out",
                       str(out), cwd=tmp_path, env=env)
    assert code == 0, err
    before = (out / "results.json").read_text()
    p = subprocess.Popen([sys.executable, "-m", "sourceseek.cli", "report", "--quick", "--no-pdf",
                          "--fresh", "--only", "model", "prop1", "prop2", "averaging", "--out",
                          str(out)], cwd=tmp_path, env={**os.environ, **env},
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode != 0
    assert (out / "results.json").read_text() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["cache", "rep"]
    # re-running resumes from the cache and gives the same results as a fresh run
    code, _, _ = cli("report", "--quick", "--no-pdf", "--only", "model", "prop1", "--out",
                     str(out), cwd=tmp_path, env=env)
    assert code == 0
    again = json.loads((out / "results.json").read_text())
    assert again["prop1"] == json.loads(before)["prop1"]
    assert "prop1" in again["appendix"]["cached_sections"]


# --- determinism ---------------------------------------------------------------------------

@pytest.mark.parametrize("args", [
    ["simulate", "--law", "esc", "--ic", "6", "8", "30", "--T", "3", "--samples", "7"],
    ["averaging", "--omega0", "50", "100", "200", "--T", "2", "--reading",
     "washout_init=steady"],
    ["check", "--field", "quadratic"],
    ["lab", "--runs", "2", "--omega0", "0.6", "--T", "10"],
])
def test_the_same_command_twice_gives_byte_identical_json(args, tmp_path):
    a = cli(*args, "--json", cwd=tmp_path)
    b = cli(*args, "--json", cwd=tmp_path)
    assert a[0] == 0 and a[1] == b[1]


def test_seeds_are_written_into_outputs(tmp_path):
    code, out, _ = cli("lab", "--runs", "2", "--omega0", "0.6", "--T", "10", "--seed", "7",
                       "--json", cwd=tmp_path)
    assert code == 0 and json.loads(out)["seed"] == 7


# --- missing optional parts ----------------------------------------------------------------

def test_no_c_compiler_falls_back_with_a_warning(tmp_path):
    code, out, err = cli("simulate", "--law", "esc", "--ic", "6", "8", "30", "--T", "2",
                         "--samples", "3", "--json", cwd=tmp_path,
                         env={"SOURCESEEK_CC": "none",
                              "SOURCESEEK_CACHE": str(tmp_path / "c")})
    assert code == 0, err
    assert "compiler" in err.lower()


def test_no_latex_engine_writes_the_report_without_the_pdf(tmp_path):
    env = {"PATH": os.path.dirname(sys.executable), "SOURCESEEK_CACHE": str(tmp_path / "c")}
    code, out, err = cli("report", "--quick", "--only", "model", "--out", str(tmp_path / "r"),
                         cwd=tmp_path, env=env)
    assert code == 0, err
    assert "no LaTeX engine" in err and "apt-get install" in err
    assert (tmp_path / "r" / "report.md").is_file() and not (tmp_path / "r" / "report.pdf").exists()


def test_no_dask_scheduler_names_the_address(tmp_path):
    code, out, err = cli("reproduce", "--figure", "grad_quadratic", "--quick", "--out",
                         str(tmp_path / "f"), "--scheduler", "tcp://127.0.0.1:9", cwd=tmp_path,
                         env={"SOURCESEEK_CACHE": str(tmp_path / "c")})
    assert code != 0 and "tcp://127.0.0.1:9" in err
    assert len(err.strip().splitlines()) == 1
