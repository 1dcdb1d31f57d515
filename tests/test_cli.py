import json
import os
import subprocess
import sys

import pytest

from sourceseek.cli import main


def run_cli(*args, cwd=None):
    """Run the CLI in a fresh interpreter; return (status, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", *args], capture_output=True,
                       text=True, cwd=cwd, timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_help_lists_verbs(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for verb in ("prove", "simulate", "report"):
        assert verb in out


def test_prove_prop1_json(capsys):
    assert main(["prove", "prop1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["verified"] is True
    assert {s["status"] for s in d["steps"]} <= {"verified", "hypothesis", "definition"}
    assert main(["prove", "prop1", "--reading", "grad_perp=plus90"]) == 1


def test_simulate_json_contract(capsys):
    assert main(["simulate", "--law", "gradient", "--field", "quadratic", "--ic", "4", "3", "30",
                 "--samples", "7", "--T", "10", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("t", "z1", "z2", "theta", "params", "reading"):
        assert key in d
    assert len(d["t"]) == 7 and d["t"][0] == 0 and d["t"][-1] == 10
    assert d["params"] == {"k1": 1.0, "k2": 10.0}
    assert d["reading"]["grad_perp"] == "minus90"


def test_simulate_esc_defaults_are_the_papers(capsys):
    assert main(["simulate", "--law", "esc", "--field", "quadratic", "--ic", "-7", "6", "90",
                 "--samples", "3", "--T", "1", "--json", "--reading", "washout_init=steady"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["params"] == dict(k1=1.0, k2=20.0, a=0.2, h=3.0, C_z1=0.5, C_z2=0.5, omega0=10.0)
    assert d["reading"] == dict(grad_perp="plus90", dither_amplitude="a_omega0",
                                washout_init="steady")


def test_simulate_csv(capsys):
    assert main(["simulate", "--law", "gradient", "--ic", "1", "1", "0", "--samples", "4",
                 "--T", "1", "--csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "t,z1,z2,theta" and len(lines) == 5


@pytest.mark.parametrize("args, needle", [
    (["simulate", "--field", "bowl", "--ic", "1", "1", "0"], "unknown field 'bowl'"),
    (["simulate", "--field", "__import__('os')", "--ic", "1", "1", "0"], "refused"),
    (["simulate", "--ic", "1", "nan", "0"], "not a number"),
    (["simulate", "--ic", "1", "1"], "expected 3"),
    (["simulate", "--ic", "1", "1", "0", "--set", "omega0=0"], "positive"),
    (["simulate", "--ic", "1", "1", "0", "--set", "omega0"], "malformed"),
    (["simulate", "--ic", "1", "1", "0", "--set", "zeta=1"], "unknown parameter"),
    (["simulate", "--ic", "1", "1", "0", "--T", "-3"], "must be positive"),
    (["simulate", "--ic", "1", "1", "0", "--samples", "0"], "positive integer"),
    (["simulate", "--ic", "1", "1", "0", "--json", "--csv"], "not allowed with"),
    (["simulate", "--ic", "1", "1", "0", "--reading", "grad_perp=up"], "not one of"),
    (["simulate", "--ic", "1", "1", "0", "--params", "nope"], "unknown parameter set"),
    (["simulate", "--law", "gradient", "--ic", "1", "1", "0", "--params", "esc_quadratic"],
     "is for the esc law"),
    (["prove", "prop3"], "invalid choice"),
])
def test_bad_input_exits_2_with_one_line(args, needle, tmp_path):
    code, out, err = run_cli(*args, cwd=tmp_path)
    assert code == 2, (out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert os.listdir(tmp_path) == []


def test_failed_integration_exits_3(tmp_path):
    code, out, err = run_cli("simulate", "--ic", "-7", "6", "90", "--T", "5", cwd=tmp_path)
    assert code == 3 and out == ""
    assert len(err.strip().splitlines()) == 1 and "escapes to infinity" in err


def test_report_writes_markdown_and_latex(tmp_path):
    out = tmp_path / "rep"
    assert main(["report", "--out", str(out), "--quick", "--only", "model", "prop1"]) == 0
    md = (out / "report.md").read_text()
    assert "Proposition 1" in md and "eq:V_dot" in md
    tex = (out / "report.tex").read_text().replace("\\allowbreak{}", "")
    assert "\\begin{document}" in tex and "\\texttt{eq:V\\_dot}" in tex
    results = json.loads((out / "results.json").read_text())
    assert results["prop1"]["verified"] is True
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".rep")]


def test_written_files_follow_the_umask_and_figures_are_whole(tmp_path, monkeypatch):
    import os

    from sourceseek.cli import main

    old = os.umask(0o022)
    try:
        out = tmp_path / "traj.png"
        assert main(["simulate", "--ic", "1", "1", "0", "--T", "1", "--samples", "5",
                     "--plot", str(out)]) == 0
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
