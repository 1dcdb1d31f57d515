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

import json
import math
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import spearmanr

from sourceseek.core.params import (
    FAN_FIT,
    NEXUS_DITHER_LIMIT,
    SENSOR_CALIBRATION,
    TS_FRACTION,
    get_parameter_set,
)
from sourceseek.core.readings import Reading
from sourceseek.numeric.sensors import GradientEstimator, SensorArray, SensorConfig
from sourceseek.report.figsave import save_figure
from sourceseek.report.sections import script_arguments
from sourceseek.studies.fan import analyze_fan, fan_functions
from sourceseek.studies.lab import (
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
#: states that the wheels could not realize a dither above 2 rad/s ([1] Sec. VI.B,
#: :data:`sourceseek.core.params.NEXUS_DITHER_LIMIT`): |omega| is clamped there.
LIMITS = {"u_max": 0.5, "omega_max": NEXUS_DITHER_LIMIT}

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
                             "region": region.describe(), "sensors": base.to_dict(),
                             "esc_sensors": [1, 2], "limits": LIMITS,
                             "settling_fraction": TS_FRACTION,
                             "significance": 0.05,
                             "params_gradient": dict(get_parameter_set("grad_experiment").values),
                             "params_esc": {k: v for k, v in get_parameter_set(
                                 "esc_experiment").values.items() if k != "omega0"}},
                 "paper": PAPER}
    res["findings"] = sensor_findings(base).to_dict()
    res["estimate"] = estimate_vs_true_gradient(120 if quick else 400)
    res["deadlock"] = deadlock()
    # calibration loop figure
    loop = base.calibration_loop()
    fig = Figure(figsize=(4.6, 3.6))
    ax = fig.subplots()
    ax.plot(loop["rho_up"], loop["q"], color="tab:orange", label="increasing flow")
    ax.plot(loop["rho_down"], loop["q"], color="tab:purple", label="decreasing flow")
    ax.plot(loop["rho_avg"], loop["q"], color="tab:blue", label="average (calibration curve)")
    ax.plot(loop["rho_linear"], loop["q"], "k--", lw=0.8,
            label=f"S = {SENSOR_CALIBRATION.gain:.2f} dR/R0")
    ax.set_xlabel("dR/R0")
    ax.set_ylabel("wind speed [m/s]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    figs = save_figure(fig, out, "lab_calibration")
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
    assert main_mc is not None  # there is always at least one ESC variant
    res["esc_runs"] = [{"omega0": r["omega0"], "Ts": r["Ts"],
                        "final_distance": r["final_distance"]} for r in main_mc.runs.values()]
    fig = figure_boxplots(main_mc)
    figs += save_figure(fig, out, "lab_boxplot")
    fig = figure_trajectories(main_mc, max_runs=4)
    figs += save_figure(fig, out, "lab_trajectories")
    res["figures"] = figs
    return res


def _total_length(intervals) -> float:
    """The summed length of intervals ``(lo, hi)`` [m]."""
    return sum(hi - lo for lo, hi in intervals)


def report_section(ctx):
    """The sensors-and-lab section of the report."""
    from sourceseek.report.build import Section
    from sourceseek.report.templates import render_template

    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    res = run(quick=ctx.quick, out=ctx.figures_dir)
    sec.results = {k: v for k, v in res.items() if k != "figures"}
    f = res["findings"]
    hp = f["hysteresis_pass"]
    e_i = res["estimate"]["ideal"]
    sec.blocks += render_template("lab_montecarlo", {
        "st": res["setting"], "findings": f, "deadlock": res["deadlock"],
        "gradient": res["gradient"], "esc": res["esc"],
        "concave_length_J": _total_length(f["concavity"]["J_concave"]),
        "concave_length_S": _total_length(f["concavity"]["S_concave"]),
        "peak_kept": all(abs(p["peak_at_m"] - p["ridge_m"]) <= p["path_step_m"]
                         for p in hp.values()),
        "estimate_exact": (e_i["cos_min_outside_ring"] > 1 - 1e-9
                           and (e_i["cos_max_in_ring"] is None
                                or e_i["cos_max_in_ring"] < -1 + 1e-9))}, section=sec)
    return sec


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python analysis/lab_montecarlo.py [--quick] [--out DIR] [--seed S]``."""
    a = script_arguments(__doc__, argv, out="lab_out", seed=2026)
    res = run(quick=a.quick, out=a.out, seed=a.seed)
    Path(a.out, "lab_montecarlo.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    print(json.dumps({"gradient": res["gradient"], "esc": {k: v["spearman_Ts_omega0"]
                                                           for k, v in res["esc"].items()}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
