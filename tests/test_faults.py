"""Faults, round two (issue 18): the top-level guard, environment variables, full disks,
closed pipes and leftovers.

Each case gives its stated outcome: an exit status, one line on standard error that
names the problem, and nothing left behind.
"""

import os
import subprocess
import sys
import time

import pytest

from sourceseek import cli
from sourceseek.core.env import VARIABLES, env_value, validate_environment
from sourceseek.core.errors import ParameterError
from sourceseek.core.paths import owned_name, remove_stale


def run_cli(*args, env=None, stdout=subprocess.PIPE, cwd=None):
    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", *args], stdout=stdout,
                       stderr=subprocess.PIPE, text=True, timeout=300, cwd=cwd,
                       env={**os.environ, **(env or {})})
    return p.returncode, p.stdout, p.stderr


SIM = ("simulate", "--law", "gradient", "--ic", "1", "1", "0", "--T", "1")


@pytest.mark.parametrize("name, value, fragment", [
    ("SOURCESEEK_SYMBOLIC_TIMEOUT", "abc", "not a number"),
    ("SOURCESEEK_SYMBOLIC_TIMEOUT", "-3", "positive"),
    ("SOURCESEEK_SYMBOLIC_TIMEOUT", "inf", "positive"),
    ("SOURCESEEK_THREADS", "two", "positive integer"),
    ("SOURCESEEK_THREADS", "0", "positive integer"),
    ("SOURCESEEK_DEBUG", "yes", "0 or 1"),
    ("SOURCESEEK_CC", "gcc -O3", "one word"),
])
def test_bad_environment_variables_are_refused(name, value, fragment, tmp_path):
    code, out, err = run_cli(*SIM, env={name: value}, cwd=tmp_path)
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and fragment in lines[0], err
    assert list(tmp_path.iterdir()) == []


def test_cache_variable_naming_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCESEEK_CACHE", str(tmp_path / "f"))
        with pytest.raises(ParameterError, match="not a folder"):
            validate_environment()


def test_every_variable_is_documented_and_empty_means_default(monkeypatch):
    import sourceseek.core.env as E

    for name in VARIABLES:
        assert name in E.__doc__, name
        monkeypatch.setenv(name, "")
        assert env_value(name, "default") == "default"


def test_unexpected_exception_is_one_line_with_a_hint(monkeypatch, capsys):
    import sourceseek.cli.simulate as verb

    def boom(args):
        raise RuntimeError("something the code did not foresee\nsecond line")

    monkeypatch.setattr(verb, "run", boom)
    monkeypatch.delenv("SOURCESEEK_DEBUG", raising=False)
    assert cli.main(list(SIM)) == cli.EXIT_INTERNAL
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "RuntimeError: something the code did not foresee" in err[0]
    assert "SOURCESEEK_DEBUG=1" in err[0]
    monkeypatch.setenv("SOURCESEEK_DEBUG", "1")
    with pytest.raises(RuntimeError):
        cli.main(list(SIM))


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full on this system")
def test_full_disk_on_standard_output():
    with open("/dev/full", "w") as full:
        code, _, err = run_cli(*SIM, "--json", stdout=full)
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "no space left" in lines[0], err
    assert "Traceback" not in err and "Exception ignored" not in err


def test_closed_pipe_is_quiet():
    p = subprocess.Popen([sys.executable, "-m", "sourceseek.cli", *SIM, "--json",
                          "--samples", "200000"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.read(10)
    p.stdout.close()  # the reader goes away, as `| head -c 10` does
    err = p.stderr.read().decode()
    code = p.wait(timeout=300)
    assert code in (0, cli.EXIT_BROKEN_PIPE), err
    assert "Traceback" not in err and "Exception ignored" not in err


def test_stale_temporary_folders_are_removed_and_live_ones_kept(tmp_path):
    prefix = ".rep.tmp-"
    dead = tmp_path / f"{prefix}999999999-dead"  # no such process
    dead.mkdir()
    live = tmp_path / owned_name(prefix)  # this process: alive
    live.mkdir()
    old = tmp_path / owned_name(prefix)
    old.mkdir()
    os.utime(old, (time.time() - 2 * 86400, time.time() - 2 * 86400))
    other = tmp_path / "important"  # not ours: never touched
    other.mkdir()
    removed = remove_stale(tmp_path, prefix)
    assert sorted(removed) == sorted([dead, old])
    assert live.is_dir() and other.is_dir() and not dead.exists() and not old.exists()


def test_a_killed_report_leaves_nothing_the_next_one_keeps(tmp_path):
    leftover = tmp_path / ".rep.tmp-999999999-abcd"  # what SIGKILL left
    leftover.mkdir()
    (leftover / "report.md").write_text("half")
    code, _, err = run_cli("report", "--quick", "--only", "prop1", "--no-pdf", "--out", "rep",
                           cwd=tmp_path)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_report_workers_die_with_their_parent(tmp_path):
    """SIGKILL of the report process takes its worker processes with it."""
    p = subprocess.Popen([sys.executable, "-m", "sourceseek.cli", "report", "--quick",
                          "--fresh", "--no-pdf", "--only", "prop1", "prop2", "averaging",
                          "fan_field", "--jobs", "2",
                          "--out", str(tmp_path / "r")], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    children: list[int] = []
    deadline = time.time() + 60
    while time.time() < deadline and len(children) < 2:
        time.sleep(0.5)
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(p.pid)], capture_output=True,
                             text=True).stdout
        children = [int(x) for x in out.split()]
    p.kill()
    p.wait(timeout=30)
    assert children, "the report started no worker"
    deadline = time.time() + 20
    alive = children
    while time.time() < deadline and alive:
        time.sleep(0.2)
        alive = [c for c in children if os.path.exists(f"/proc/{c}")
                 and "Z" not in open(f"/proc/{c}/stat").read().split()[2]]
    assert alive == [], f"workers {alive} outlived their parent"


@pytest.mark.parametrize("verb", ["simulate", "check"])
@pytest.mark.parametrize("field, fragment", [
    ("log(-1)", "complex-valued"),
    ("(-1)**0.5", "complex-valued"),
    ("sqrt(-z1**2-1)", "complex-valued"),
    ("exp(690)*exp(690)", "10^300"),
    ("0x10*z1**2", "decimal"),
])
def test_fields_refused_at_parse_time(verb, field, fragment, tmp_path):
    args = (("simulate", "--law", "gradient", "--ic", "1", "1", "0", "--T", "1")
            if verb == "simulate" else ("check",))
    code, out, err = run_cli(*args, "--field", field, cwd=tmp_path)
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, fragment", [
    (("simulate", "--law", "gradient", "--set", "omega0=5", "--ic", "1", "1", "0"),
     "no parameter 'omega0'"),
    (("simulate", "--law", "esc", "--set", "c1=2", "--ic", "1", "1", "0"),
     "has no parameter 'c1'"),
    (("lab", "--law", "esc", "--sign-relation", "along"), "--law gradient only"),
    (("lab", "--law", "esc", "--magnitude", "signed"), "--law gradient only"),
    (("check", "--field", "quadratic", "--grid-points", "10"), "--method grid only"),
    (("check", "--field", "quadratic", "--method", "grid", "--max-boxes", "10"),
     "--method interval only"),
    (("simulate", "--law", "gradient", "--ic", "1", "1", "0", "--plot", ""), "empty value"),
    (("averaging", "--plot", ""), "empty value"),
    (("lab", "--plot", ""), "empty value"),
    (("drive", "--plot", ""), "empty value"),
])
def test_options_that_do_not_apply_are_refused(args, fragment, tmp_path):
    code, out, err = run_cli(*args, cwd=tmp_path)
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("address, fragment", [
    ("tls://127.0.0.1:8786", "tls:// protocol is not supported"),
    ("ucx://127.0.0.1:8786", "ucx:// protocol is not supported"),
    ("garbage", "not a scheduler address"),
    ("tcp://127.0.0.1:70000", "not in 1..65535"),
])
def test_malformed_scheduler_addresses_are_bad_input(address, fragment, tmp_path):
    code, out, err = run_cli("audit", "--quick", "--claim", "grad_small_k1_faster",
                             "--scheduler", address, cwd=tmp_path)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err


def _listener(mode: str):
    """A TCP listener on 127.0.0.1 that accepts and then never answers, or sends garbage."""
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held = []

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            held.append(c)
            if mode == "garbage":
                c.sendall(b"HTTP/1.1 200 OK\r\n\r\nnot dask at all" * 8)

    threading.Thread(target=serve, daemon=True).start()
    return srv


@pytest.mark.parametrize("mode", ["silent", "garbage"])
def test_a_listener_that_is_not_a_scheduler_is_given_up_on(mode, tmp_path):
    from sourceseek.numeric.sweep import SchedulerError, connect

    srv = _listener(mode)
    try:
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.perf_counter()
        with pytest.raises(SchedulerError, match="did not answer as a Dask scheduler"):
            connect(address, timeout=2.0)
        assert time.perf_counter() - t0 < 10.0
    finally:
        srv.close()


def test_the_command_gives_up_on_a_silent_listener_without_trailing_tracebacks(tmp_path):
    srv = _listener("silent")
    try:
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.perf_counter()
        code, _, err = run_cli("audit", "--quick", "--claim", "grad_small_k1_faster",
                               "--scheduler", address, cwd=tmp_path)
        assert time.perf_counter() - t0 < 30.0
    finally:
        srv.close()
    assert code == 3, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and address in lines[0], err
    assert "Traceback" not in err and "Exception ignored" not in err


def test_a_scheduler_without_workers_is_one_line():
    distributed = pytest.importorskip("distributed")
    from sourceseek.numeric.sweep import SchedulerError, connect

    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address=None) as lc:
        t0 = time.perf_counter()
        with pytest.raises(SchedulerError, match="has no worker"):
            connect(lc.scheduler_address, timeout=2.0)
        assert time.perf_counter() - t0 < 15.0


@pytest.mark.parametrize("args, fragment", [
    (("simulate", "--law", "esc", "--ic", "-7", "6", "90", "--set", "omega0=1e5", "--T", "3500",
      "--method", "rk4-fixed"), "beyond the limit"),
    (("simulate", "--law", "esc", "--ic", "-7", "6", "90", "--set", "omega0=100", "--T", "3500",
      "--method", "rk4", "--samples", "3501"), "cannot resolve the dither"),
    (("simulate", "--law", "gradient", "--ic", "1", "1", "0", "--samples", "100000000"),
     "GiB of results"),
    (("simulate", "--law", "gradient", "--ic", "1", "1", "1e20"), "modulo 360"),
    (("lab", "--runs", "100000000"), "beyond the limit"),
    (("drive", "--substeps", "100000000"), "beyond the limit"),
    (("averaging", "--omega0", "1e9"), "beyond the limit"),
    (("check", "--field", "quadratic", "--method", "grid", "--grid-points", "100000"),
     "beyond the limit"),
    (("check", "--field", "quadratic", "--max-boxes", "10000000000"), "beyond the limit"),
])
def test_sizes_are_bounded_before_work_starts(args, fragment, tmp_path):
    t0 = time.perf_counter()
    code, out, err = run_cli(*args, cwd=tmp_path)
    assert time.perf_counter() - t0 < 30.0
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err


def test_fixed_step_result_far_from_the_truth_is_a_failure(tmp_path):
    """rk4 at omega0 = 10 rad/s from (-7, 6, 90 deg), washout at rest: the adaptive methods
    find an escape at t = 0.2956 s; the fixed step must not report a converged run."""
    base = ("simulate", "--law", "esc", "--ic", "-7", "6", "90", "--set", "omega0=10",
            "--T", "50", "--reading", "washout_init=rest", "--method", "rk4", "--json")
    code, out, err = run_cli(*base, cwd=tmp_path)
    assert code == 3, err
    assert out == "" and "not accurate" in err and "--allow-inaccurate" in err
    code, out, err = run_cli(*base, "--allow-inaccurate", cwd=tmp_path)
    assert code == 0, err
    import json

    assert json.loads(out)["accuracy"]["status"] == "inaccurate"


def test_a_healthy_run_raises_no_alarm(tmp_path):
    code, out, err = run_cli("simulate", "--law", "esc", "--ic", "-7", "6", "90", "--reading",
                             "washout_init=steady", "--json", cwd=tmp_path)
    assert code == 0, err
    assert err == ""
    import json

    acc = json.loads(out)["accuracy"]
    assert acc["status"] == "ok" and acc["error_estimate_position_m"] < 1e-4


def test_constant_field_warns(tmp_path):
    code, _, err = run_cli("simulate", "--law", "gradient", "--field", "3", "--ic", "1", "1",
                           "0", "--T", "1", cwd=tmp_path)
    assert code == 0
    assert "is constant" in err


@pytest.fixture
def tiny_disk(tmp_path):
    """A 200 KiB tmpfs (root only): a full disk for the report folder."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()[:80]}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_full_disk_on_the_report_folder(tiny_disk, tmp_path):
    code, _, err = run_cli("report", "--quick", "--only", "prop1", "certification",
                           "fan_field", "--no-pdf", "--out", str(tiny_disk / "rep"),
                           env={"SOURCESEEK_CACHE": str(tmp_path / "cache")}, cwd=tmp_path)
    assert code != 0
    lines = err.strip().splitlines()
    assert "No space left on device" in lines[-1] or "no space left" in lines[-1], err
    assert "Traceback" not in err
    assert list(tiny_disk.iterdir()) == []  # nothing half-written


@pytest.mark.parametrize("field, region, expected", [
    # undefined for z1 < -6: no hypothesis about the plane can hold
    ("-(z1+3)**2-z2**2+sqrt(z1+6)", None, "fails"),
    # undefined on the left half of this box
    ("-z1**2-z2**2+sqrt(z1)", ("-1", "1", "-1", "1"), "fails"),
    # a kink on z1 = 0: not twice differentiable on the plane
    ("-abs(z1)-z2**2", None, "fails"),
    # log needs z1 > 0
    ("-z1**2-z2**2+log(z1)", None, "fails"),
])
def test_a_field_is_checked_only_where_it_is_defined(field, region, expected):
    from sourceseek.studies.claims import check_field

    res = check_field(field, tuple(float(x) for x in region) if region else None)
    for name in ("vdot_nonpositive", "strictly_concave", "unique_critical_point"):
        r = res.checks[name]
        assert r.status == expected, (name, r.status, r.detail)
        assert r.witness is not None and "J is" in r.detail


def test_a_kink_outside_the_region_does_not_stop_the_check():
    from sourceseek.studies.claims import check_field

    res = check_field("-abs(z1)-z2**2", (1.0, 2.0, 1.0, 2.0))
    assert res.checks["vdot_nonpositive"].status == "holds"
    # on the box J = -z1 - z2**2 is affine in z1: not strictly concave, by its definition
    assert res.checks["strictly_concave"].status == "fails"


def test_abs_in_check_is_one_line_never_a_traceback(tmp_path):
    code, out, err = run_cli("check", "--field", "-abs(z1)-z2**2", "--json", cwd=tmp_path)
    assert code == 0, err
    assert "Traceback" not in err and "internal error" not in err
    import json

    assert json.loads(out)["checks"]["strictly_concave"]["status"] == "fails"
