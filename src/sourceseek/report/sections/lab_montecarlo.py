"""The lab as a simulation: the sensor chain, the gradient estimate, Monte Carlo of both laws.

Uses :mod:`sourceseek.numeric.sensors` and :mod:`sourceseek.studies.lab` to

1. draw the model sensor's calibration loop (cf. [1] Fig. 'sensor calibration');
2. test the paper's claims about the chain: the monotone response and its
   linear fit do not move the extremum nor alter concavity (Sec. IV, VI.A);
   eq:Sr with a nonlinear response; what the dirty derivative needs;
3. test the estimate against the true gradient of the fan field;
4. run the projected gradient law on the four-sensor estimate under each
   reading of the estimate (sign relation x magnitude), ideal and realistic
   sensors;
5. run the ESC law on the two remaining sensors for omega0 = 0.2, 0.4, 0.6,
   1.5 rad/s (Sec. VI.B, Fig. box_exp), under the readings of the ESC law,
   and test the paper's statement that a higher omega0 gives a slower
   approach.

Writes ``lab_calibration``, ``lab_boxplot``, ``lab_trajectories`` (PNG and PDF)
and a JSON of the numbers.

Run standalone: ``python analysis/lab_montecarlo.py [--quick] [--out DIR] [--seed S]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

from sourceseek.core.params import FAN_FIT, SENSOR_CALIBRATION, get_parameter_set  # noqa: E402
from sourceseek.core.readings import Reading  # noqa: E402
from sourceseek.numeric.sensors import GradientEstimator, SensorArray, SensorConfig  # noqa: E402
from sourceseek.report.plots import save_files  # noqa: E402
from sourceseek.studies.fan import analyze_fan, fan_functions  # noqa: E402
from sourceseek.studies.lab import (  # noqa: E402
    EXPERIMENT_OMEGA0,
    Region,
    controllers,
    figure_boxplots,
    figure_trajectories,
    monte_carlo,
    sensor_findings,
    simulate_lab,
)

REPORT_SECTION = {"id": "lab_montecarlo", "title": "The sensors and the lab, simulated",
                  "order": 50}

#: Illustrative actuator limits for the saturated variants: the paper gives none, but
#: states that the wheels could not realize a dither above 2 rad/s (Sec. VI.B).
LIMITS = {"u_max": 0.5, "omega_max": 2.0}

#: Numbers quoted from the paper, for comparison (not results).
PAPER = {"sensitivity_kohm": 5.0, "calibration_gain": SENSOR_CALIBRATION.gain,
         "R0": SENSOR_CALIBRATION.R0}


def _stats(runs: dict, T: float) -> dict:
    ts = np.asarray(runs["Ts"], dtype=float)
    fd = np.asarray(runs["final_distance"], dtype=float)
    ok = np.isfinite(ts)
    return {"n": int(ts.size), "Ts_defined": int(ok.sum()),
            "Ts_median": float(np.median(ts[ok])) if ok.any() else None,
            "Ts_median_censored": float(np.median(np.where(ok, ts, T))),
            "final_median": float(np.median(fd)),
            "reached_fan": runs["status"].count("reached_fan"),
            "left_field": runs["status"].count("left_field"),
            "speed_max_median": float(np.median(runs["speed_max"]))}


def estimate_vs_true_gradient(n: int = 400, seed: int = 7) -> dict:
    """Static check of the four-sensor estimate against grad J at random poses.

    Each pose is read twice by a fresh chain: once at the pose, once after a
    1 cm step along the heading (so Delta J is defined); noise is off.

    Parameters
    ----------
    n : int
        Poses, uniform in area on 0.5 m <= d <= 3 m, heading uniform.
    seed : int
        Seed of the poses.

    Returns
    -------
    dict
        Per chain (``ideal``, ``realistic``: hysteresis, nonlinearity and ADC
        on): cosine between estimate and grad J, its minimum outside the ring
        and its maximum inside the ring (where the upwind direction opposes
        grad J), and the largest direction error outside the ring [deg].
    """
    fit = FAN_FIT
    rng = np.random.default_rng(seed)
    dd = np.sqrt(fit.d_min**2 + rng.random(n) * (3.0**2 - fit.d_min**2))
    ph = 2 * math.pi * rng.random(n)
    th = 2 * math.pi * rng.random(n)
    z0 = np.stack([dd * np.cos(ph), dd * np.sin(ph)], 1)
    step = 0.01 * np.stack([np.cos(th), np.sin(th)], 1)
    fns = controllers(fit, None)
    ffn = fan_functions(fit)
    an = analyze_fan(fit)
    ring = [i for i in an.intervals if not i.upwind_is_gradient and math.isfinite(i.d_hi)]
    out = {}
    for name, cfg in (("ideal", SensorConfig.ideal()),
                      ("realistic", SensorConfig(noise=False))):
        arr, est = SensorArray(n, cfg), GradientEstimator(n, cfg)
        for z in (z0, z0 + step):
            w_r = np.stack([np.asarray(a, dtype=float) for a in
                            fns["airflow_robot"](z[:, 0], z[:, 1], th)], 1)
            e = est.update(arr.read(w_r), z)
        zf = z0 + step
        gw = np.stack([np.asarray(a, dtype=float) for a in fns["estimate_world"](
            e.grad_r[:, 0], e.grad_r[:, 1], th)], 1)
        gt = np.stack([np.asarray(a, dtype=float) for a in ffn["grad"](zf[:, 0], zf[:, 1])], 1)
        den = np.hypot(*gw.T) * np.hypot(*gt.T)
        cos = np.full(n, np.nan)
        np.divide((gw * gt).sum(1), den, out=cos, where=den > 0)
        df = np.hypot(zf[:, 0], zf[:, 1])
        in_ring = np.zeros(n, dtype=bool)
        for i in ring:
            in_ring |= (df > i.d_lo) & (df < i.d_hi)
        okc = np.isfinite(cos)
        outside = okc & ~in_ring
        out[name] = {
            "n": n, "d_range": [fit.d_min, 3.0], "step_m": 0.01,
            "n_in_ring": int(in_ring.sum()), "n_zero_estimate": int((~okc).sum()),
            "cos_min_outside_ring": float(cos[outside].min()),
            "cos_max_in_ring": float(cos[okc & in_ring].max()) if (okc & in_ring).any()
            else None,
            "max_angle_error_outside_deg": float(np.degrees(np.arccos(
                np.clip(cos[outside], -1, 1))).max()),
        }
    return out


def deadlock(seed: int = 3) -> dict:
    """Does a robot released at rest with Delta J(t_0) = 0 move under the gradient law."""
    poses = np.array([[3.0, 0.0, 1.0], [0.0, 2.5, 2.0]])
    out: dict = {"T": 10.0}
    for name, cfg in (("ideal", SensorConfig.ideal(delta_j_init=0.0)),
                      ("noisy", SensorConfig(delta_j_init=0.0))):
        b = simulate_lab("gradient", poses, T=out["T"], sensors=cfg,
                         rng=np.random.default_rng(seed))
        out[name] = float(np.hypot(b.z1 - b.z1[0], b.z2 - b.z2[0]).max())
    return out


def _spearman_omega(runs: dict, T: float) -> dict:
    w, ts = [], []
    for r in runs.values():
        x = np.asarray(r["Ts"], dtype=float)
        ts += list(np.where(np.isfinite(x), x, T + 1.0))  # never reached: ranked last
        w += [r["omega0"]] * x.size
    rho, p = spearmanr(w, ts)
    return {"rho": float(rho), "p": float(p)}


def run(*, quick: bool = False, out: str | Path = "lab_out", seed: int = 2026) -> dict:
    """The whole lab study.

    Parameters
    ----------
    quick : bool
        Few runs and short horizons (CI): 3 runs, ESC T = 120 s, gradient
        T = 30 s, fewer variants.
    out : path-like
        Folder for the figures.
    seed : int
        Seed of every Monte Carlo run.

    Returns
    -------
    dict
        ``setting``, ``findings`` (:func:`sourceseek.studies.lab.sensor_findings`),
        ``estimate`` (:func:`estimate_vs_true_gradient`), ``deadlock``,
        ``gradient`` (per variant: stats and the fraction of samples whose
        estimate points within 90 degrees of grad J), ``esc`` (per variant:
        stats per omega0 and the Spearman correlation of T_s with omega0),
        ``esc_runs`` (the default variant's T_s and final distances per omega0),
        ``figures``.
    """
    out = Path(out)
    runs = 3 if quick else 25
    T_g, T_e = (30.0, 120.0) if quick else (100.0, 300.0)
    region = Region()
    base = SensorConfig()
    res: dict = {"setting": {"runs": runs, "seed": seed, "T_gradient": T_g, "T_esc": T_e,
                             "region": region.describe(), "sensors": base.as_dict(),
                             "esc_sensors": [1, 2], "limits": LIMITS, "settling_fraction": 0.2,
                             "significance": 0.05,
                             "params_gradient": dict(get_parameter_set("grad_experiment").values),
                             "params_esc": {k: v for k, v in get_parameter_set(
                                 "esc_experiment").values.items() if k != "omega0"}},
                 "paper": PAPER}
    res["findings"] = sensor_findings(base)
    res["estimate"] = estimate_vs_true_gradient(120 if quick else 400)
    res["deadlock"] = deadlock()
    # calibration loop figure
    loop = base.calibration_loop()
    fig, ax = plt.subplots(figsize=(4.6, 3.6))
    ax.plot(loop["rho_up"], loop["q"], color="tab:orange", label="increasing flow")
    ax.plot(loop["rho_down"], loop["q"], color="tab:purple", label="decreasing flow")
    ax.plot(loop["rho_avg"], loop["q"], color="tab:blue", label="average (calibration curve)")
    ax.plot(loop["rho_linear"], loop["q"], "k--", lw=0.8,
            label=f"S = {SENSOR_CALIBRATION.gain:.2f} dR/R0")
    ax.set_xlabel("dR/R0")
    ax.set_ylabel("wind speed [m/s]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    figs = save_files(fig, out, "lab_calibration")
    # gradient law: the readings of the estimate, ideal and realistic chains
    no_lim: dict = {}
    variants = ([("realistic", "against", "abs", no_lim), ("ideal", "against", "abs", no_lim),
                 ("realistic", "along", "signed", no_lim),
                 ("realistic", "against", "abs", LIMITS)] if quick else
                [(c, s, m, no_lim) for c in ("realistic", "ideal") for s in ("against", "along")
                 for m in ("abs", "signed")]
                + [("realistic", "against", "abs", LIMITS), ("ideal", "against", "abs", LIMITS)])
    res["gradient"] = {}
    for chain, sr, mag, lim in variants:
        cfg = (base if chain == "realistic" else SensorConfig.ideal()).updated(
            sign_relation=sr, magnitude=mag)
        mc = monte_carlo("gradient", runs=runs, seed=seed, T=T_g, region=region, sensors=cfg,
                         **lim)
        b = mc.batches["gradient"]
        gc = b.diagnostics["grad_cos"]
        key = f"{chain}/{sr}/{mag}" + ("/limits" if lim else "")
        res["gradient"][key] = {**_stats(mc.runs["gradient"], T_g),
                                "estimate_ascends_fraction": float(np.mean(gc[np.isfinite(gc)]
                                                                           > 0))}
    # ESC on two sensors, per omega0
    esc_variants = ([("realistic", Reading(), no_lim)] if quick else
                    [("realistic", Reading(), no_lim), ("ideal", Reading(), no_lim),
                     ("realistic", Reading(dither_amplitude="a"), no_lim),
                     ("realistic", Reading(washout_init="steady"), no_lim),
                     ("realistic", Reading(), LIMITS)])
    res["esc"] = {}
    main_mc = None
    for chain, rd, lim in esc_variants:
        cfg = base if chain == "realistic" else SensorConfig.ideal()
        mc = monte_carlo("esc", omega0s=EXPERIMENT_OMEGA0, runs=runs, seed=seed, T=T_e,
                         region=region, sensors=cfg, reading=rd, **lim)
        key = f"{chain}/{rd.dither_amplitude}/{rd.washout_init}" + ("/limits" if lim else "")
        res["esc"][key] = {"per_omega0": [{"omega0": r["omega0"], **_stats(r, T_e)}
                                          for r in mc.runs.values()],
                           "spearman_Ts_omega0": _spearman_omega(mc.runs, T_e),
                           "reading": mc.reading}
        if main_mc is None:
            main_mc = mc
    res["esc_runs"] = [{"omega0": r["omega0"], "Ts": r["Ts"],
                        "final_distance": r["final_distance"]} for r in main_mc.runs.values()]
    fig = figure_boxplots(main_mc)
    figs += save_files(fig, out, "lab_boxplot")
    fig = figure_trajectories(main_mc, max_runs=4)
    figs += save_files(fig, out, "lab_trajectories")
    res["figures"] = figs
    return res


def _change_word(j_intervals, s_intervals) -> str:
    """'enlarges', 'shrinks' or 'moves': the reading's concave region against J's (by length)."""
    lj = sum(hi - lo for lo, hi in j_intervals)
    ls = sum(hi - lo for lo, hi in s_intervals)
    return "enlarges" if ls > lj else "shrinks" if ls < lj else "moves"


def report_section(ctx):
    """The sensors-and-lab section of the report."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import Bullets, Code, Figure, Num, Para, Table

    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    res = run(quick=ctx.quick, out=ctx.figures_dir)
    sec.results = {k: v for k, v in res.items() if k != "figures"}
    key = REPORT_SECTION["id"]
    st, f = res["setting"], res["findings"]
    cal, ext, con = f["calibration"], f["extremum"], f["concavity"]
    hd, dj, hp = f["heading"], f["dirty_derivative"], f["hysteresis_pass"]
    sens = st["sensors"]

    def N(path, value, fmt=".3g", unit=""):  # noqa: N802
        if value is None:
            return "n/a"
        return Num(f"{key}.{path}", value, fmt, unit)

    def ivals(name, lst):
        parts = []
        for i, (a, b) in enumerate(lst):
            parts += [" and" if i else "", " [",
                      N(f"findings.concavity.{name}.{i}.0", a, ".4g"), ", ",
                      N(f"findings.concavity.{name}.{i}.1", b, ".4g"), "] m"]
        return parts or [" no interval"]

    def ptext(path, values):
        out = []
        for i, (name, val) in enumerate(values.items()):
            out += [", " if i else "", f"{name} = ", N(f"{path}.{name}", val, "g")]
        return out

    not_moved = ext["same_count"] and ext["max_shift_m"] <= ext["grid_step_m"]
    peak_kept = all(abs(p["peak_at_m"] - p["ridge_m"]) <= p["path_step_m"] for p in hp.values())
    sec.blocks += [
        Para(["The chain of ", Code("sourceseek.numeric.sensors"),
               " per sensor: flow component along "
              "its axis (the lee sensor sees a fraction ",
              N("setting.sensors.shielding", sens["shielding"], "g"),
              " of it, an assumption: without it the argmax pairing has nothing to choose), "
              "turbulence noise of ", N("setting.sensors.turbulence", sens["turbulence"], ".0%"),
              " of the wind speed and vibration noise ",
              N("setting.sensors.vibration", sens["vibration"], "g"),
              " m/s per m/s of robot speed; a Prandtl-Ishlinskii operator (largest branch "
              "gap ", N("findings.calibration.play_max_gap_ms", cal["play_max_gap_ms"], "g",
                        "m/s"), " in input) and the saturation tanh(q/q_s), q_s = ",
              N("setting.sensors.q_s", sens["q_s"], "g", "m/s"),
              "; a quarter bridge and a ", N("setting.sensors.bits", sens["bits"], "d"),
              "-bit ADC (one code = ", N("setting.sensors.lsb_reading", sens["lsb_reading"],
                                         ".3g", "m/s"),
              " of S); the linear calibration S = ",
              N("paper.calibration_gain", PAPER["calibration_gain"], ".2f"), " dR/R0. Its "
              "saturation rho_max = ", N("findings.calibration.rho_max", cal["rho_max"], ".4g"),
              " is computed so that the line through the averaged calibration loop is the "
              "paper's. The model's sensitivity at ",
              N("findings.calibration.sensitivity_at_ms", cal["sensitivity_at_ms"], "g", "m/s"),
              " is ",
              N("findings.calibration.sensitivity_1ms_kohm", cal["sensitivity_1ms_kohm"],
                ".3g", "kOhm/(m/s)"), "; the paper's linear calibration means ",
              N("findings.calibration.sensitivity_linear_kohm",
                cal["sensitivity_linear_kohm"], ".3g", "kOhm/(m/s)"),
              " (R0/gain), against the ~", N("paper.sensitivity_kohm",
                                              PAPER["sensitivity_kohm"], "g", "kOhm/(m/s)"),
              " the paper states for its sensors."]),
        Figure("figures/lab_calibration", caption=[
            f"The model sensor's calibration loop 0-{sens['calibration_span']:g}-0 m/s "
            "(play thresholds ",
            ", ".join(f"{x:g}" for x in sens["play"]["thresholds"]),
            " m/s, equal weights, q_s = ", f"{sens['q_s']:g}", " m/s), its average and the "
            f"paper's line S = {sens['calibration']['gain']:.2f} dR/R0. Made by "
            "analysis/lab_montecarlo.py."]),
        Para(["Claim (Sec. IV, VI.A): the monotone response and the linear fit 'do not alter "
              "the extremum point' nor 'the concave property'. The steady reading S(v(d)) has ",
              "the same number of" if ext["same_count"] else "a different number of",
              " critical circles as v, at most ", N("findings.extremum.max_shift_m",
                                                    ext["max_shift_m"], ".2g", "m"),
              " apart (grid step ", N("findings.extremum.grid_step_m", ext["grid_step_m"],
                                      ".2g", "m"), "): the extremum ",
              "is not moved (claim holds)" if not_moved else "is moved (claim fails)",
              ". Concavity (both Hessian eigenvalues f'' and f'/d negative, on d from ",
              N("findings.concavity.range_m.0", con["range_m"][0], ".3g"), " to ",
              N("findings.concavity.range_m.1", con["range_m"][1], ".4g"),
              " m): J = v is concave on", *ivals("J_concave", con["J_concave"]),
              ", the reading on", *ivals("S_concave", con["S_concave"]), "; they differ on ",
              N("findings.concavity.differ_m", con["differ_m"], ".3g", "m"), " of radius: ",
              ("the claim fails, the saturating response " + _change_word(
                  con["J_concave"], con["S_concave"]) + " the concave region")
              if con["differ_m"] > 0 else "the claim holds",
              ". J is " + ("" if con["J_concave_everywhere"] else "not ") +
              "concave on the whole range, so Proposition 1's concavity hypothesis "
              + ("holds" if con["J_concave_everywhere"] else "fails") + " for the lab field."]),
        Para(["eq:Sr takes S_r from the two projections as if the response were linear. With "
              "the saturating response, S_r at the ridge varies by ",
              N("findings.heading.ridge.spread", hd["ridge"]["spread"], ".1%"),
              " with the wind's angle to the robot, and the normalized direction errs by up to ",
              N("findings.heading.ridge.max_direction_error_deg",
                hd["ridge"]["max_direction_error_deg"], ".3g", "deg"), " (at d = ",
              N("findings.heading.at_2_5m.d", hd["at_2_5m"]["d"], "g", "m"), ": ",
              N("findings.heading.at_2_5m.spread", hd["at_2_5m"]["spread"], ".1%"), " and ",
              N("findings.heading.at_2_5m.max_direction_error_deg",
                hd["at_2_5m"]["max_direction_error_deg"], ".3g", "deg"), "). Hysteresis ",
              "does not move" if peak_kept else "moves",
              " the peak of S_r on a radial pass through the ridge (outward: ",
              N("findings.hysteresis_pass.outward.peak_at_m", hp["outward"]["peak_at_m"],
                ".4f", "m"), ", inward: ",
              N("findings.hysteresis_pass.inward.peak_at_m", hp["inward"]["peak_at_m"],
                ".4f", "m"), ", path step ",
              N("findings.hysteresis_pass.outward.path_step_m", hp["outward"]["path_step_m"],
                ".2g", "m"), ")."]),
        Para(["The dirty derivative. One ADC code changes Delta J by ",
              N("findings.dirty_derivative.delta_j_per_lsb", dj["delta_j_per_lsb"], ".3g"),
              " (m/s)/m at ", N("findings.dirty_derivative.speed_ms", dj["speed_ms"], "g",
                                "m/s"), " and a ",
              N("setting.sensors.sample_period", sens["sample_period"], "g", "s"),
              " clock, against |grad J| = ", N("findings.dirty_derivative.grad_at_2_5m",
                                                dj["grad_at_2_5m"], ".3g"), " at ",
              N("findings.dirty_derivative.grad_at_d", dj["grad_at_d"], "g", "m"),
              ". Sampled at that clock with k2 = ", N("findings.dirty_derivative.k2", dj["k2"],
                                                      "g"),
              ", the heading loop of the law (true gradient) is unstable where |grad J| > ",
              N("findings.dirty_derivative.heading_gain_bound", dj["heading_gain_bound"],
                ".3g"), ", i.e. for d < ",
              N("findings.dirty_derivative.heading_unstable_below_m",
                dj["heading_unstable_below_m"], ".3g", "m"), ". Released at rest with "
              "Delta J(t_0) = 0 (the formula gives 0/0), the robot's largest displacement in ",
              N("deadlock.T", res["deadlock"]["T"], "g", "s"), " is ",
              N("deadlock.ideal", res["deadlock"]["ideal"], ".3g", "m"),
              " (ideal sensors) and ", N("deadlock.noisy", res["deadlock"]["noisy"], ".3g", "m"),
              " (noisy)",
              ": it never starts" if max(res["deadlock"]["ideal"], res["deadlock"]["noisy"]) == 0
              else "",
              "; the runs below start with Delta J(t_0) = ",
              N("setting.sensors.delta_j_init", sens["delta_j_init"], "g"), "."]),
    ]
    e_i, e_r = res["estimate"]["ideal"], res["estimate"]["realistic"]
    exact = (e_i["cos_min_outside_ring"] > 1 - 1e-9
             and (e_i["cos_max_in_ring"] is None or e_i["cos_max_in_ring"] < -1 + 1e-9))
    sec.blocks.append(Para([
        "The estimate against the true gradient (", N("estimate.ideal.n", e_i["n"], "d"),
        " random poses on ", N("estimate.ideal.d_range.0", e_i["d_range"][0], "g"),
        " m <= d <= ", N("estimate.ideal.d_range.1", e_i["d_range"][1], "g"), " m, one step of ",
        N("estimate.ideal.step_m", e_i["step_m"], "g", "m"),
        ", noise off). Ideal chain: the cosine between estimate and grad J is at least ",
        N("estimate.ideal.cos_min_outside_ring", e_i["cos_min_outside_ring"], ".9f"),
        " outside the ring between valley and ridge and at most ",
        N("estimate.ideal.cos_max_in_ring", e_i["cos_max_in_ring"], ".9f"),
        " inside it (", N("estimate.ideal.n_in_ring", e_i["n_in_ring"], "d"), " poses)",
        ": the estimate is grad J's direction outside the ring and the opposite inside"
        if exact else ": the estimate is NOT exactly along +-grad J", ". With hysteresis, "
        "saturation and the ADC the direction errs outside the ring by up to ",
        N("estimate.realistic.max_angle_error_outside_deg",
          e_r["max_angle_error_outside_deg"], ".3g", "deg"), ", and in ",
        N("estimate.realistic.n_zero_estimate", e_r["n_zero_estimate"], "d"), " of the ",
        N("estimate.realistic.n", e_r["n"], "d"), " poses the estimate is exactly zero: over "
        "so short a step the hysteresis passes only a fraction of the change of the flow (its "
        "identity play), the ADC rounds that away, S_r does not change and Delta J = 0."]))
    rows = []
    for k, g in res["gradient"].items():
        rows.append([k, N(f"gradient.{k}.reached_fan", g["reached_fan"], "d"),
                     N(f"gradient.{k}.Ts_defined", g["Ts_defined"], "d"),
                     N(f"gradient.{k}.Ts_median", g["Ts_median"], ".3g"),
                     N(f"gradient.{k}.final_median", g["final_median"], ".3g"),
                     N(f"gradient.{k}.speed_max_median", g["speed_max_median"], ".3g"),
                     N(f"gradient.{k}.estimate_ascends_fraction",
                       g["estimate_ascends_fraction"], ".1%")])
    lim = st["limits"]
    sec.blocks += [
        Para(["Projected gradient law (", *ptext("setting.params_gradient",
                                                  st["params_gradient"]),
              "; Sec. VI.B) on the four-sensor "
              "estimate, ", N("setting.runs", st["runs"], "d"), " runs per variant, horizon ",
              N("setting.T_gradient", st["T_gradient"], "g", "s"), ", seed ",
              N("setting.seed", st["seed"], "d"), ", initial positions ", st["region"],
              ". Variants: chain / sign relation / magnitude of Delta J; '/limits' adds the "
              "illustrative actuator limits |u| <= ", N("setting.limits.u_max", lim["u_max"],
                                                       "g", "m/s"), ", |omega| <= ",
              N("setting.limits.omega_max", lim["omega_max"], "g", "rad/s"),
              " (the law as printed has none). A run stops when it reaches d_min (the fan) "
              "or the zero of the fit."]),
        Table(["variant", "reached fan", "T_s defined", "median T_s [s]",
               "median final d [m]", "median max speed [m/s]",
               "samples with estimate . grad J > 0"], rows),
    ]
    erows = []
    for k, e in res["esc"].items():
        for i, s in enumerate(e["per_omega0"]):
            pre = f"esc.{k}.per_omega0.{i}"
            erows.append([k, N(f"{pre}.omega0", s["omega0"], "g"),
                          N(f"{pre}.Ts_defined", s["Ts_defined"], "d"),
                          N(f"{pre}.Ts_median", s["Ts_median"], ".3g"),
                          N(f"{pre}.final_median", s["final_median"], ".3g"),
                          N(f"{pre}.reached_fan", s["reached_fan"], "d"),
                          N(f"{pre}.speed_max_median", s["speed_max_median"], ".3g")])
    verdicts = []
    for k, e in res["esc"].items():
        rho, p = e["spearman_Ts_omega0"]["rho"], e["spearman_Ts_omega0"]["p"]
        if not math.isfinite(rho) or p >= st["significance"]:
            verdict = "no significant trend at the chosen level"
        elif rho > 0:
            verdict = "higher omega0 is slower, as the paper says"
        else:
            verdict = "higher omega0 is faster, the opposite of the paper's statement"
        verdicts.append([k, ": Spearman correlation of T_s with omega0 ",
                         N(f"esc.{k}.spearman_Ts_omega0.rho", rho, ".2f"), " (p = ",
                         N(f"esc.{k}.spearman_Ts_omega0.p", p, ".2g"), "): ", verdict])
    first = next(iter(res["esc"]))
    sec.blocks += [
        Para(["ESC law (", *ptext("setting.params_esc", st["params_esc"]), "; Sec. VI.B) on the "
              "magnitude from sensors 1 and 2 only, ", N("setting.runs", st["runs"], "d"),
              " runs per omega0 from the same initial poses, horizon ",
              N("setting.T_esc", st["T_esc"], "g", "s"), ". Variants: chain / dither amplitude "
              "reading / washout start (/limits as above). T_s undefined (never within ",
              N("setting.settling_fraction", st["settling_fraction"], ".0%"),
              " of d0) counts as slowest in the rank correlation, tested at the ",
              N("setting.significance", st["significance"], ".0%"), " level."]),
        Table(["variant", "omega0", "T_s defined", "median T_s [s]", "median final d [m]",
               "reached fan", "median max speed [m/s]"], erows),
        Bullets(verdicts),
        Figure("figures/lab_boxplot", caption=[
            "T_s and final distance per omega0, ESC law on two sensors (", first, ", reading ",
            ", ".join(f"{a}={b}" for a, b in res["esc"][first]["reading"].items()),
            f"), {st['runs']} runs per omega0, seed {st['seed']}, initial positions ",
            st["region"], ". Cf. the paper's Fig. box_exp. Made by analysis/lab_montecarlo.py."]),
        Figure("figures/lab_trajectories", caption=[
            "Paths of the first runs of the same study over the speed map (dashed: ridge, "
            "white; valley, grey). Made by analysis/lab_montecarlo.py."], width="1.0"),
    ]
    return sec


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python analysis/lab_montecarlo.py [--quick] [--out DIR] [--seed S]``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="reduced run")
    p.add_argument("--out", default="lab_out", help="output folder")
    p.add_argument("--seed", type=int, default=2026, help="seed")
    a = p.parse_args(argv)
    res = run(quick=a.quick, out=a.out, seed=a.seed)
    Path(a.out, "lab_montecarlo.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    print(json.dumps({"gradient": res["gradient"], "esc": {k: v["spearman_Ts_omega0"]
                                                           for k, v in res["esc"].items()}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
