"""The lab loops on the sensors: generated controllers, reproducibility, the CLI, the studies."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import kstest

from sourceseek.api import simulate
from sourceseek.cli import main
from sourceseek.core.errors import ParameterError
from sourceseek.core.paths import repo_root
from sourceseek.core.readings import Reading
from sourceseek.numeric.sensors import SensorConfig
from sourceseek.report.build import SectionContext
from sourceseek.report.document import Bullets, Num, Para, Table
from sourceseek.report.sections import fan_field, lab_montecarlo
from sourceseek.studies.lab import Region, controllers, initial_poses, monte_carlo, simulate_lab

FNS = controllers()


def test_generated_gradient_controller_is_the_law_in_the_robot_frame(rng):
    """<v(theta), g_world> = g_1r and <v(theta), g_world turned by -90 deg> = g_2r."""
    for _ in range(20):
        g1, g2, th = rng.normal(), rng.normal(), rng.uniform(-4, 4)
        u, om = (float(x) for x in FNS["gradient"](g1, g2, th, 1.5, 20.0))
        assert u == pytest.approx(1.5 * g1, abs=1e-12)
        assert om == pytest.approx(-20.0 * g2, abs=1e-12)
        w1, w2 = (float(x) for x in FNS["estimate_world"](g1, g2, th))
        assert w1 == pytest.approx(math.cos(th) * g1 - math.sin(th) * g2, abs=1e-12)
        assert w2 == pytest.approx(math.sin(th) * g1 + math.cos(th) * g2, abs=1e-12)


@pytest.mark.parametrize("washout_init", ["steady", "rest"])
def test_sensor_esc_loop_converges_to_the_models_closed_loop(washout_init):
    """Ideal, unshielded sensors measure J exactly; the sampled loop -> eq:ESC_control_laws."""
    rd = Reading(washout_init=washout_init)
    ic = (3.0, 0.5, 30.0)
    T = 6.0
    ref = simulate("esc", "fan", ic, set_values={"omega0": 0.6}, reading=rd, T=T, samples=7)
    errs = []
    dts = (0.02, 0.01, 0.005)
    for dt in dts:
        b = simulate_lab("esc", np.array([[ic[0], ic[1], math.radians(ic[2])]]), T=T,
                         sensors=SensorConfig.ideal(shielding=1.0, sample_period=dt),
                         omega0=0.6, reading=rd)
        errs.append(math.hypot(b.z1[-1, 0] - ref.z1[-1], b.z2[-1, 0] - ref.z2[-1]))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert errs[-1] < 0.02
    assert 0.8 < slope < 1.3  # zero-order hold: first order in the sample period


def test_fixed_seed_reproduces_a_monte_carlo_run_exactly():
    kw = dict(omega0s=(0.4, 1.5), runs=3, T=8.0)
    a = monte_carlo("esc", seed=11, **kw).to_dict()
    b = monte_carlo("esc", seed=11, **kw).to_dict()
    c = monte_carlo("esc", seed=12, **kw).to_dict()
    assert json.dumps(a) == json.dumps(b)
    assert json.dumps(a["runs"]) != json.dumps(c["runs"])
    g1 = monte_carlo("gradient", seed=3, runs=3, T=5.0)
    g2 = monte_carlo("gradient", seed=3, runs=3, T=5.0)
    for key in ("z1", "z2", "theta"):
        assert np.array_equal(getattr(g1.batches["gradient"], key),
                              getattr(g2.batches["gradient"], key))


def test_the_same_poses_for_every_omega0():
    r = monte_carlo("esc", omega0s=(0.2, 0.6), runs=4, seed=1, T=1.0)
    assert r.runs["omega0=0.2"]["d0"] == r.runs["omega0=0.6"]["d0"]


def test_initial_poses_are_uniform_in_area_on_the_annulus():
    reg = Region(2.5, 5.0)
    p = initial_poses(4000, np.random.default_rng(0), reg)
    d = np.hypot(p[:, 0], p[:, 1])
    assert d.min() >= 2.5 and d.max() <= 5.0
    assert kstest((d**2 - 2.5**2) / (5.0**2 - 2.5**2), "uniform").pvalue > 0.01
    assert kstest(np.arctan2(p[:, 1], p[:, 0]) % (2 * np.pi) / (2 * np.pi), "uniform").pvalue > 0.01
    assert kstest(p[:, 2] / (2 * np.pi), "uniform").pvalue > 0.01
    with pytest.raises(ParameterError):
        Region(3.0, 2.0)
    with pytest.raises(ParameterError, match="d_min"):
        initial_poses(3, np.random.default_rng(0), Region(0.2, 1.0))


def test_runs_stop_at_the_fan_and_are_frozen():
    b = simulate_lab("gradient", np.array([[0.6, 0.0, 0.0], [3.0, 0.0, 0.0]]), T=20.0,
                     sensors=SensorConfig.ideal(), u_max=0.5)
    assert b.status[0] == "reached_fan"
    k = int(round(b.t_stop[0] / 0.02))
    assert np.hypot(b.z1[k, 0], b.z2[k, 0]) <= 0.5 < np.hypot(b.z1[k - 1, 0], b.z2[k - 1, 0])
    assert np.all(b.z1[k:, 0] == b.z1[k, 0])
    assert b.diagnostics["speed_max"].max() <= 0.5


def test_the_paper_as_printed_deadlocks_at_rest():
    """Delta J(t_0) = 0 and a robot at rest: the gradient law never moves it."""
    b = simulate_lab("gradient", np.array([[3.0, 0.0, 1.0]]), T=5.0,
                     sensors=SensorConfig(delta_j_init=0.0), rng=np.random.default_rng(0))
    assert np.all(b.z1 == 3.0) and np.all(b.z2 == 0.0)


def test_estimate_points_up_the_gradient_in_closed_loop_outside_the_ring():
    """Ideal chain in closed loop: +grad J outside the valley-ridge ring, -grad J inside."""
    from sourceseek.studies.fan import analyze_fan

    an = analyze_fan()
    valley = [c.d for c in an.active_critical if c.kind == "minimum"][0]
    ridge = an.ridge().d
    for rel, sign in (("against", 1.0), ("along", -1.0)):
        r = monte_carlo("gradient", seed=2, runs=4, T=8.0, u_max=0.5,
                        sensors=SensorConfig.ideal(sign_relation=rel))
        b = r.batches["gradient"]
        gc = b.diagnostics["grad_cos"]
        d = np.hypot(b.z1[:-1], b.z2[:-1])
        ok = np.isfinite(gc)
        ring = (d > valley) & (d < ridge)
        assert (ok & ~ring).any()
        assert (ok & ring).any() or rel == "along"  # "along" flees the fan
        assert np.all(sign * gc[ok & ~ring] > 1 - 1e-9)
        assert np.all(sign * gc[ok & ring] < -1 + 1e-9)


def test_lab_argument_errors():
    with pytest.raises(ParameterError):
        simulate_lab("pid", np.zeros((1, 3)), T=1.0)
    with pytest.raises(ParameterError):
        simulate_lab("esc", np.zeros((1, 2)), T=1.0)
    with pytest.raises(ParameterError):
        monte_carlo("esc", runs=0)
    with pytest.raises(ParameterError):
        monte_carlo("esc", seed=-1)
    with pytest.raises(ParameterError):
        simulate_lab("esc", np.array([[3.0, 0, 0]]), T=1.0, omega0=-1.0,
                     sensors=SensorConfig.ideal())


# --- CLI ---------------------------------------------------------------------------

def test_cli_lab_json_contract(capsys):
    assert main(["lab", "--runs", "2", "--T", "4", "--omega0", "0.6", "1.5", "--seed", "7",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["seed"] == 7
    assert [c["kind"] for c in d["field_critical_radii"]] == ["minimum", "maximum"]
    assert all({"d", "kind"} <= set(c) for c in d["field_critical_radii"])
    assert set(d["runs"]) == {"omega0=0.6", "omega0=1.5"}
    for r in d["runs"].values():
        assert len(r["Ts"]) == 2 and len(r["final_distance"]) == 2
    assert d["reading"]["washout_init"] == "rest"


def test_cli_lab_gradient_text_and_plot(tmp_path, capsys):
    out = tmp_path / "plots"
    assert main(["lab", "--law", "gradient", "--runs", "2", "--T", "3", "--u-max", "0.5",
                 "--plot", str(out)]) == 0
    text = capsys.readouterr().out
    assert "critical circles" in text and "gradient:" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "lab_boxplot.pdf", "lab_boxplot.png", "lab_trajectories.pdf", "lab_trajectories.png"]


@pytest.mark.parametrize("args", [
    ["--runs", "0"], ["--omega0", "-1"], ["--law", "gradient", "--omega0", "1"],
    ["--set", "omega0=1"], ["--seed", "-3"], ["--region", "3", "2"], ["--set", "c1=2"],
    ["--reading", "washout_init=cold"],
])
def test_cli_lab_bad_input(args, tmp_path):
    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", "lab", "--runs", "1", "--T", "1",
                        *args], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stdout == "" and len(p.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_lab_plot_into_a_file_is_refused(tmp_path):
    f = tmp_path / "x.png"
    f.write_text("keep")
    assert main(["lab", "--runs", "1", "--T", "1", "--plot", str(f)]) == 2
    assert f.read_text() == "keep"


# --- the analysis scripts, reduced -------------------------------------------------

def _lookup(results, key):
    node = results
    for part in key.split("."):
        if isinstance(node, list):
            node = node[int(part)]
        else:
            node = node[part]
    return node


def _nums(blocks):
    for b in blocks:
        parts = []
        if isinstance(b, Para):
            parts = list(b.parts)
        elif isinstance(b, Table):
            for row in b.rows:
                for c in row:
                    parts += list(c) if isinstance(c, (list, tuple)) else [c]
        elif isinstance(b, Bullets):
            for item in b.items:
                parts += list(item)
        yield from (p for p in parts if isinstance(p, Num))


def _check_section(mod, tmp_path):
    figs = tmp_path / "figures"
    figs.mkdir()
    sec = mod.report_section(SectionContext(quick=True, out_dir=tmp_path, figures_dir=figs))
    nums = list(_nums(sec.blocks))
    assert nums
    for n in nums:
        head, _, rest = n.key.partition(".")
        assert all(part for part in rest.split("."))
        assert head == sec.id
        value = _lookup(sec.results, rest)
        assert value == n.value or (isinstance(value, float) and math.isnan(value)
                                    and math.isnan(n.value))
    for b in sec.blocks:
        if type(b).__name__ == "Figure":
            for ext in ("png", "pdf"):
                assert (tmp_path / f"{b.path}.{ext}").stat().st_size > 1000
    json.dumps(sec.results, default=float)
    return sec


def test_fan_field_script_quick(tmp_path):
    mod = fan_field
    sec = _check_section(mod, tmp_path)
    assert sec.results["agree"] and sec.results["radial_identity"]
    assert sec.results["ridge_d"] == pytest.approx(0.9169, abs=1e-4)


@pytest.mark.slow
def test_lab_montecarlo_script_quick(tmp_path):
    mod = lab_montecarlo
    sec = _check_section(mod, tmp_path)
    r = sec.results
    assert r["findings"]["extremum"]["same_count"]
    assert [e["omega0"] for e in r["esc_runs"]] == [0.2, 0.4, 0.6, 1.5]
    assert r["deadlock"]["ideal"] == 0.0 and r["deadlock"]["noisy"] == 0.0


@pytest.mark.slow
def test_scripts_run_standalone(tmp_path):
    p = subprocess.run([sys.executable, "analysis/fan_field.py", "--quick", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=300,
                       cwd=repo_root())
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "fan_field.json").is_file()
    assert json.loads(p.stdout)["agree"] is True
