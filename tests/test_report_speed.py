"""The report computes a run once, whichever sections ask for it (issue 17, item 7).

Counters, not timings: a run asked for twice, by two sections or by two worker processes
of one report (the in-process memo cleared stands for the second process), is computed
once; the claims audit keeps the records the figures of Sec. V draw; it copies the figures
the report has drawn instead of drawing them again.
"""

import subprocess
import sys
from pathlib import Path

import pytest

from sourceseek.core.readings import Reading
from sourceseek.report.sections import claims_audit as CA
from sourceseek.studies import audit as A
from sourceseek.studies import drive_loop as L
from sourceseek.studies import sec5 as R


@pytest.fixture
def memo(tmp_path, monkeypatch):
    """The report's run memo folder, as build_report sets it, and a clean process memo."""
    folder = tmp_path / "memo"
    folder.mkdir()
    monkeypatch.setenv(R.SHARED_MEMO_ENV, str(folder))
    R.clear_memo()
    R.COMPUTED.clear()
    yield folder
    R.clear_memo()
    R.COMPUTED.clear()


def test_a_shared_result_is_computed_once_per_key_across_processes(memo):
    calls = []

    def compute():
        calls.append(1)
        return {"value": [1.5, 2.5]}

    a = R.shared_result("t", ("x", 1.0), compute)
    assert R.shared_result("t", ("x", 1.0), compute) is a  # the same process
    R.clear_memo()  # stands for a second worker process of the same report
    b = R.shared_result("t", ("x", 1.0), compute)
    assert b == a and len(calls) == 1 and R.COMPUTED["t"] == 1
    # another key is another computation
    R.shared_result("t", ("x", 2.0), compute)
    assert len(calls) == 2
    # a separate process reads it, computing nothing
    code = ("from sourceseek.studies import sec5 as R\n"
            "def boom():\n    raise AssertionError('computed again')\n"
            "print(R.shared_result('t', ('x', 1.0), boom))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == repr(a)


def test_an_exception_is_not_memoized(memo):
    def fail():
        raise ValueError("no")

    for _ in range(2):
        with pytest.raises(ValueError):
            R.shared_result("t", ("bad",), fail)
    assert "t" not in R.COMPUTED


def test_two_drive_studies_share_the_runs_they_both_ask_for(memo):
    # the drive section and the audit's drive claim ask for the same frequencies under the
    # same reading: each run through the drive is computed once
    first = L.drive_study([1.0, 1.5], T=8.0)
    runs_after_first = R.COMPUTED["drive_run"]
    assert runs_after_first == 2
    R.clear_memo()  # the audit runs in another worker process
    second = L.drive_study([1.0, 1.5, 2.5], T=8.0)
    assert R.COMPUTED["drive_run"] == runs_after_first + 1  # 2.5 rad/s only
    assert R.COMPUTED["drive_omega0"] == 3
    for w in (1.0, 1.5):  # (repr: a T_s not reached is nan)
        assert repr(second.runs[w]) == repr(first.runs[w])
        assert repr(second.wheel_demand[w]) == repr(first.wheel_demand[w])
    # the shared entries are copies: changing one result leaves the memo alone
    second.runs[1.0]["through_drive"]["converges"] = "changed"
    assert repr(L.drive_study([1.0], T=8.0).runs[1.0]) == repr(first.runs[1.0])
    # another reading is another run
    L.drive_study([1.0], T=8.0, reading=Reading(washout_init="rest"))
    assert R.COMPUTED["drive_omega0"] == 4


def test_drive_run_is_the_simulation_memoized():
    from sourceseek.studies import setup as study_setup

    st = study_setup.resolve_setup("esc", "quadratic", params="esc_experiment",
                                   set_values={"omega0": 1.0},
                                   reading=Reading(washout_init="steady"))
    a = L.drive_run(st, (-2.0, 1.5, 90.0), 4.0)
    assert L.drive_run(st, (-2.0, 1.5, 90.0), 4.0) is a
    direct = L.simulate_through_drive(st, (-2.0, 1.5, 90.0), 4.0)
    assert (direct.x == a.x).all() and (direct.signals == a.signals).all()


def test_the_audit_keeps_the_records_the_figures_draw(memo, monkeypatch):
    # the audit's panel runs carry the trace the figure draws: the figure then reads them
    A.run_claim("grad_quadratic_converges", quick=True)
    import sourceseek.numeric.simulate as sim
    import sourceseek.numeric.sweep as sweep_mod
    from sourceseek.report import sec5_figures as P

    def no_integration(*a, **k):
        raise AssertionError("integrated again")

    monkeypatch.setattr(sweep_mod, "sweep", no_integration)
    monkeypatch.setattr(sim, "integrate", no_integration)
    R.clear_memo()  # the figure is drawn in another worker process: it reads the memo folder
    data = P.gradient_trajectories("grad_quadratic", quick=True)
    recs = [r for p in data["panels"] for r in p["records"]]
    assert recs and all(r.trace is not None and len(r.trace["t"]) == R.TRACE_POINTS
                        for r in recs)


class _Ctx:
    def __init__(self, out_dir: Path, quick: bool = True):
        self.out_dir = out_dir
        self.figures_dir = out_dir / ".figures-claims_audit-x"
        self.figures_dir.mkdir(parents=True)
        self.quick = quick


def test_the_audit_copies_a_figure_the_report_has_drawn(tmp_path, monkeypatch):
    spec = R.get_figure("grad_cubic")
    ctx = _Ctx(tmp_path)
    drawn = []

    class Script:
        def run(self, *, quick, out):
            drawn.append((quick, out))
            for ext in ("png", "pdf"):
                (Path(out) / f"{spec.stem}.{ext}").write_bytes(b"drawn here")

    import sourceseek.report.figures as F

    monkeypatch.setattr(F, "figure_module", lambda name: Script())
    # not drawn by the section on Sec. V in this build: drawn here
    assert CA._figure_files(spec, ctx) == "drawn" and drawn == [(True, ctx.figures_dir)]
    assert CA._figure_files(spec, ctx) == "present" and len(drawn) == 1
    # drawn by it (both files in the report's figures/): copied into the section's folder
    ctx2 = _Ctx(tmp_path / "second")
    (ctx2.out_dir / "figures").mkdir()
    for ext in ("png", "pdf"):
        (ctx2.out_dir / "figures" / f"{spec.stem}.{ext}").write_bytes(b"from Sec. V")
    assert CA._figure_files(spec, ctx2) == "copied" and len(drawn) == 1
    assert (ctx2.figures_dir / f"{spec.stem}.pdf").read_bytes() == b"from Sec. V"
    # only one of its files there yet (the other still being moved in): drawn here
    ctx3 = _Ctx(tmp_path / "third")
    (ctx3.out_dir / "figures").mkdir()
    (ctx3.out_dir / "figures" / f"{spec.stem}.png").write_bytes(b"from Sec. V")
    assert CA._figure_files(spec, ctx3) == "drawn" and len(drawn) == 2


def test_the_quick_audit_is_split_into_tasks_too():
    quick = CA.report_tasks(True)
    assert quick == [i for i in A.claim_ids() if not A.CLAIMS[i].full_only]
    assert set(A.quick_omitted()).isdisjoint(quick)
    assert CA.report_tasks(False) == A.claim_ids()
