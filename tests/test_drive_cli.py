"""The `sourceseek drive` verb and the drive analysis scripts (reduced runs)."""

import json
import math

import pytest

from sourceseek.cli import main
from sourceseek.report.build import SectionContext
from sourceseek.report.document import Figure, Num, Para, Table
from sourceseek.report.sections import drive_study, washout_filter


def test_drive_json_contract(capsys):
    assert main(["drive", "--omega0", "0.6", "2", "--T", "80", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("washout", "controllability_rank", "linearization_at_source",
                "wheel_speed_peak", "converges_through_drive"):
        assert key in d
    assert set(d["washout"]) == {"0.6", "2"}
    for k, w in (("0.6", 0.6), ("2", 2.0)):
        assert d["washout"][k]["gain"] == pytest.approx(w / math.hypot(w, 0.5))
        assert d["washout"][k]["phase_deg"] == pytest.approx(math.degrees(math.atan2(0.5, w)))
        assert isinstance(d["converges_through_drive"][k], bool)
        assert d["wheel_speed_peak"][k] > 0
    assert d["controllability_rank"]["mecanum"] == 3
    assert d["controllability_rank"]["unicycle"] == 3
    assert len(d["linearization_at_source"]["eigenvalues"]) == 3
    lin = d["linearization_at_source"]
    # computed under its own law and reading, which differ from the ESC header's
    assert lin["law"] == "gradient" and lin["reading"] == {"grad_perp": "minus90"}
    assert lin["params"]["k1"] == lin["k1"] and lin["params"]["k2"] == lin["k2"]
    assert lin["differs_from_header"]["law"] is True
    assert lin["differs_from_header"]["grad_perp"] == (d["reading"]["grad_perp"] != "minus90")
    assert d["reading"]["washout_init"] == "steady"
    assert d["params"] == "esc_experiment"


def test_drive_text_output_and_reading_option(capsys):
    assert main(["drive", "--omega0", "0.6", "--T", "40", "--reading",
                 "washout_init=rest"]) == 0
    out = capsys.readouterr()
    assert "washout_init': 'rest'" in out.out
    assert "computed under law gradient, reading {'grad_perp': 'minus90'}" in out.out
    assert "failed" in out.err  # the ideal loop escapes under this reading


@pytest.mark.parametrize("args", [
    ["--omega0", "100"], ["--set", "omega0=3"], ["--set", "k9=1"],
    ["--reading", "washout_init=warm"], ["--field", "fan"], ["--params", "esc_nope"],
])
def test_drive_bad_input_exits_2_and_writes_nothing(args, capsys, tmp_path):
    assert main(["drive", *args, "--T", "10", "--plot", str(tmp_path / "figs")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sourceseek: error:") and len(err.splitlines()) == 1
    assert not (tmp_path / "figs").exists()


@pytest.mark.parametrize("args", [
    ["--omega0", "0"], ["--omega0", "-1"], ["--omega0", "nan"], ["--omega0", "x"],
    ["--T", "0"], ["--wheel-speed-no-load", "-3"], ["--substeps", "0"],
])
def test_drive_bad_numbers_are_argparse_errors(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["drive", *args])
    assert exc.value.code == 2
    assert capsys.readouterr().err.strip()


def test_drive_plot_writes_figures(tmp_path, capsys):
    assert main(["drive", "--omega0", "0.6", "2", "--T", "60", "--plot",
                 str(tmp_path / "figs")]) == 0
    names = {p.name for p in (tmp_path / "figs").iterdir()}
    for stem in ("drive_washout_bode", "drive_wheel_speeds", "drive_wheel_loop",
                 "drive_trajectories"):
        assert {f"{stem}.png", f"{stem}.pdf"} <= names
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["drive", "--omega0", "0.6", "--plot", str(f)]) == 2
    assert f.read_text() == "x"
    capsys.readouterr()


def test_washout_filter_script_reduced(tmp_path):
    mod = washout_filter
    res = mod.run(quick=True, out=tmp_path)
    assert (tmp_path / "washout_bode.png").is_file() and (tmp_path / "washout_bode.pdf").is_file()
    assert all(v["same_matrices"] for v in res["state_space"].values())
    for o in res["orders"]:
        assert 1.9 < o["order_tustin_phase"] < 2.1 and 0.9 < o["order_zoh_gain"] < 1.1
    assert json.loads((tmp_path / "washout_filter.json").read_text())["sample_time"] == 0.05


def _walk_nums(blocks):
    for b in blocks:
        parts = []
        if isinstance(b, Para):
            parts = list(b.parts)
        elif isinstance(b, Table):
            for row in b.rows:
                for c in row:
                    parts.extend(c if isinstance(c, (list, tuple)) else [c])
        elif isinstance(b, Figure):
            parts = list(b.caption)
        elif hasattr(b, "items"):
            for it in b.items:
                parts.extend(it)
        yield from (p for p in parts if isinstance(p, Num))


def _lookup(results, key):
    d = results
    for p in key.split(".")[1:]:
        d = d[p]
    return d


@pytest.mark.slow
def test_drive_study_report_section_reduced(tmp_path):
    mod = drive_study
    figs = tmp_path / "figures"
    figs.mkdir()
    sec = mod.report_section(SectionContext(quick=True, out_dir=tmp_path, figures_dir=figs))
    assert sec.id == "drive" and sec.order == 60
    for b in sec.blocks:
        if isinstance(b, Figure):
            stem = b.path.split("/", 1)[1]
            assert (figs / f"{stem}.png").is_file() and (figs / f"{stem}.pdf").is_file()
    nums = list(_walk_nums(sec.blocks))
    assert len(nums) > 40
    for num in nums:  # every quoted number is stored under its key in the results
        assert num.key.startswith("drive.")
        stored = _lookup(sec.results, num.key)
        if num.value == "n/a":
            assert stored is None or (isinstance(stored, float) and math.isnan(stored))
        else:
            assert stored == num.value
    json.dumps(sec.results, default=float)  # JSON-ready
    f = sec.results["data"]["findings"]
    assert f["steady_wheel_speed_slope"] == pytest.approx(
        f["steady_wheel_speed_slope_predicted"], rel=0.05)
