"""What the Nexus drive does to the ESC loop: the report section "drive and washout".

Runs :func:`sourceseek.studies.drive_loop.drive_study` over the dither frequencies
omega0 (the experiment's 0.2 to 1.5 rad/s and values above the paper's 2 rad/s
limit), a sensitivity study over the assumed motor speed, and the
cross-validation of the python-control interconnect against the CasADi loop;
draws the Bode, wheel-speed, settling-time and trajectory figures; writes the
report section (order 60).

Run standalone: ``python analysis/drive_study.py [--quick] [--out DIR]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from sourceseek.core.errors import IntegrationError
from sourceseek.core.params import (
    NEXUS_DITHER_LIMIT,  # [1] Sec. VI.B
    SWEEPS,
)
from sourceseek.core.readings import Reading
from sourceseek.report.build import Section, SectionContext
from sourceseek.report.figsave import save_figure
from sourceseek.report.plots import plain_log_ticks
from sourceseek.report.sections import script_arguments, washout_filter
from sourceseek.report.templates import render_template
from sourceseek.studies import drive as D
from sourceseek.studies import drive_loop as L
from sourceseek.studies import setup as study_setup

REPORT_SECTION: dict[str, Any] = {"id": "drive", "title": "The washout filter and the Nexus drive",
                                  "order": 60}

QUICK: dict[str, Any] = {
    "omega0": (0.2, 0.6, 1.5, 2.0), "T": 120.0,
    "sens_omega0": (1.0, 1.2, 1.6, 1.8), "mech_omega0": (1.0, 1.2, 1.8, 2.0),
    "crossval_T": 0.5}
FULL: dict[str, Any] = {
    "omega0": (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.5, 1.75, 2.0, 2.5, 3.0, 5.0, 10.0),
    "T": 300.0, "sens_omega0": (0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2, 2.5, 3.0),
    "mech_omega0": (0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2), "crossval_T": 5.0}
#: Horizon of the sensitivity and mechanism runs [s] (both modes: T_s grows to
#: minutes near the limit).
SENS_T = 300.0
#: Relative tolerance of both integrators in the interconnect cross-validation.
CROSSVAL_RTOL = 1e-10


def _boundary(conv: dict[float, bool]) -> tuple[float | None, float | None]:
    yes = [w for w, c in conv.items() if c]
    no = [w for w, c in conv.items() if not c]
    return (max(yes) if yes else None), (min(no) if no else None)


def _sensitivity(omega0s, T, drive, ic, reading) -> dict:
    conv: dict[float, bool] = {}
    ts: dict[str, float | None] = {}
    base = study_setup.resolve_setup("esc", "quadratic", params="esc_experiment", reading=reading)
    for w in omega0s:
        st = replace(base, params=base.params.with_values(omega0=w))
        tr = L.drive_run(st, ic, T, drive=drive)
        c = L.convergence(tr.t, tr.state("z1"), tr.state("z2"), w)
        conv[w], ts[f"{w:g}"] = c["converges"], c["T_s_first_entry"]
    hi, lo = _boundary(conv)
    return {"wheel_speed_no_load": drive.wheel_speed_no_load,
            "yaw_rate_limit": drive.yaw_rate_limit,
            "wheel_loop_bandwidth": D.wheel_loop_bandwidth(drive),
            "converges": {f"{w:g}": c for w, c in conv.items()}, "T_s_first_entry": ts,
            "largest_converged": hi, "smallest_failed": lo,
            "ratio_to_yaw_limit": None if hi is None else hi / drive.yaw_rate_limit,
            "failed_ratio_to_yaw_limit": None if lo is None else lo / drive.yaw_rate_limit}


def _tau(values: list[float]) -> float | None:
    """Kendall's tau of `values` against their order (None for fewer than 2)."""
    n = len(values)
    if n < 2:
        return None
    s = sum(np.sign(values[j] - values[i]) for i in range(n) for j in range(i + 1, n))
    return float(s / (n * (n - 1) / 2))


def _crossval(T: float, quick: bool) -> dict:
    out: dict[str, Any] = {}
    try:
        study_setup.simulate("esc", "quadratic", (-7, 6, 90), T=1.0, samples=11, method="cvodes")
        blow_up = None
    except IntegrationError as exc:
        blow_up = exc.time
    for label, rd in (("steady", Reading(washout_init="steady")), ("rest", Reading())):
        if label == "rest" and quick:
            continue
        horizon = T if label == "steady" or blow_up is None else min(T, 0.85 * blow_up)
        setup = study_setup.resolve_setup("esc", "quadratic", reading=rd)
        t, x = L.simulate_esc_interconnect(setup, (-7, 6, 90), horizon, samples=101,
                                           rtol=CROSSVAL_RTOL, atol=CROSSVAL_RTOL * 1e-2)
        tr = study_setup.simulate("esc", "quadratic", (-7, 6, 90), reading=rd, T=horizon,
                                  samples=101, rtol=CROSSVAL_RTOL, atol=CROSSVAL_RTOL * 1e-2,
                                  method="cvodes")
        out[label] = {"T": horizon, "max_abs_difference": float(np.abs(x - tr.x).max())}
    out["rest_blow_up_time"] = blow_up
    out["rtol"] = CROSSVAL_RTOL
    return out


def _fm_is_identity() -> bool:
    """Whether forward x inverse mecanum kinematics simplifies to the 3 x 3 identity."""
    import sympy as sp

    return sp.simplify(D.forward_kinematics() * D.inverse_kinematics() - sp.eye(3)) == \
        sp.zeros(3, 3)


def _locked_orbit(ps, reading: Reading) -> tuple[float, float]:
    """psi0 [rad] and rho0 [m] of the phase-locked model at `ps` (NaN when it does not lock)."""
    from sourceseek.symbolic import averaging
    from sourceseek.symbolic.fields import FIELDS

    try:
        orbit = averaging.phase_locked_model(FIELDS["quadratic"], reading).locked_orbit(
            ps.values)
    except ValueError:  # the reading has no phase-locked model
        orbit = {"locks": False}
    return (orbit["psi0"], orbit["rho0"]) if orbit["locks"] else (float("nan"), float("nan"))


def run(*, quick: bool = False, out: str | Path | None = None) -> dict:
    """Run the drive study and derive its findings.

    Parameters
    ----------
    quick : bool
        Reduced run (4 frequencies, 120 s, a 2-point sensitivity).
    out : path-like, optional
        Folder for ``drive_study.json`` and the figures.

    Returns
    -------
    dict
        ``study`` (:meth:`~sourceseek.studies.drive_loop.DriveStudyResult.to_dict` of
        :func:`~sourceseek.studies.drive_loop.drive_study`), ``findings``,
        ``sensitivity``, ``cross_validation``, ``rest_reading``.
    """
    cfg = QUICK if quick else FULL
    ic = L.STUDY_DEFAULTS["ic"]
    reading = Reading(**L.STUDY_DEFAULTS["reading"])
    result = L.drive_study(cfg["omega0"], T=cfg["T"])
    dv = D.NexusDrive()
    oms = list(result.omega0)
    conv = {w: result.converges_through_drive[w] for w in oms}
    hi, lo = _boundary(conv)
    # steady wheel demand on the phase-locked orbit, fitted and predicted
    steady = np.array([cast("dict[str, Any]", result.wheel_demand[w])["steady_peak_wheel_speed"]
                       for w in oms])
    slope = float(np.polyfit(oms, steady, 1)[0])
    ps = study_setup.resolve_setup("esc", "quadratic", params="esc_experiment").params
    # the phase-locked orbit of the corrected averaged model (sourceseek.symbolic.averaging), at the
    # experiment's parameters: relative heading psi0 and radius rho0 of the dither circle
    psi0, rho0 = _locked_orbit(ps, reading)
    L_half = (dv.robot.d_W + dv.robot.d_L) / 2
    predicted = (abs(rho0) + L_half) / dv.robot.r
    ts_ideal = [result.runs[w]["ideal"].get("T_s_first_entry", float("nan")) for w in oms]
    ts_drive = [result.runs[w]["through_drive"]["T_s_first_entry"] for w in oms]
    both = [(i, d) for i, d, w in zip(ts_ideal, ts_drive, oms, strict=True)
            if conv[w] and math.isfinite(i)]
    findings: dict[str, Any] = {
        "largest_converged_omega0": hi, "smallest_failed_omega0": lo,
        "steady_wheel_speed_slope": slope, "steady_wheel_speed_slope_predicted": predicted,
        "psi0_deg": math.degrees(psi0),
        "omega0_where_steady_demand_reaches_limit": dv.wheel_speed_limit / slope,
        # Kendall's tau between omega0 and T_s over the frequencies that converge
        # through the drive (+1: T_s grows with omega0 at every step, -1: it falls)
        "kendall_tau_ideal": _tau([i for i, _ in both]),
        "kendall_tau_drive": _tau([d for _, d in both]),
        "smallest_omega0_acceleration_above_motor_limit": next(
            (w for w in oms if (demand_w := result.wheel_demand[w]) is not None
             and demand_w["peak_wheel_acceleration"]
             > result.limits["motor_acceleration_limit"]), None),
        "converged_omega0": [w for w in oms if conv[w]],
        "failed_omega0": [w for w in oms if not conv[w]],
    }
    # sensitivity to the assumed motor: the no-load speed that makes the yaw-rate limit
    # equal to the paper's 2 rad/s (the yaw-rate limit is proportional to it)
    nl2 = dv.wheel_speed_no_load * NEXUS_DITHER_LIMIT / dv.yaw_rate_limit
    variants = [dv.replace(wheel_speed_no_load=nl2)]
    if not quick:
        variants.append(dv.replace(wheel_speed_no_load=2 * dv.wheel_speed_no_load))
    grid = sorted(set(cfg["sens_omega0"]) | set(cfg["mech_omega0"]))
    assumed = _sensitivity(grid, SENS_T, dv, ic, reading)
    sens = [assumed, *(_sensitivity(cfg["sens_omega0"], SENS_T, v, ic, reading)
                       for v in variants)]
    # which property of the drive sets the limit: the clamp (yaw-rate limit) or the
    # loop's speed (bandwidth, via Ki and the motor lag)?
    mech_variants = {
        "clamp at the firmware's full scale": dv.replace(output_limit=dv.pwm_full_scale),
        "Ki x 0.4": dv.replace(Ki=0.4 * dv.Ki),
        "Ki x 2.5": dv.replace(Ki=2.5 * dv.Ki),
    }
    if not quick:
        mech_variants["motor lag x 5"] = dv.replace(motor_time_constant=5
                                                    * dv.motor_time_constant)
    mech = {"assumed drive": assumed}
    mech.update({name: _sensitivity(cfg["mech_omega0"], SENS_T, v, ic, reading)
                 for name, v in mech_variants.items()})
    base_b = (mech["assumed drive"]["largest_converged"], mech["assumed drive"]["smallest_failed"])
    findings["boundary_unchanged_by_bandwidth"] = all(
        (mech[k]["largest_converged"], mech[k]["smallest_failed"]) == base_b
        for k in mech if k.startswith(("Ki", "motor")))
    clamp = mech["clamp at the firmware's full scale"]
    findings["boundary_moves_with_clamp"] = bool(
        clamp["largest_converged"] is not None and base_b[0] is not None
        and clamp["largest_converged"] > base_b[0])
    ratios = [s["ratio_to_yaw_limit"] for s in sens if s["ratio_to_yaw_limit"] is not None]
    fratios = [s["failed_ratio_to_yaw_limit"] for s in sens
               if s["failed_ratio_to_yaw_limit"] is not None]
    findings["no_load_speed_for_paper_limit"] = nl2
    findings["ratio_min"], findings["ratio_max"] = (min(ratios), max(ratios)) if ratios \
        else (None, None)
    findings["failed_ratio_min"], findings["failed_ratio_max"] = \
        (min(fratios), max(fratios)) if fratios else (None, None)
    findings["T_s_drive_at_largest_converged"] = None if hi is None else \
        result.runs[hi]["through_drive"]["T_s_first_entry"]
    findings["T_s_ideal_at_largest_converged"] = None if hi is None else \
        result.runs[hi]["ideal"].get("T_s_first_entry")
    findings["paper_case_converges"] = sens[1]["converges"]
    findings["orbit_u_per_omega0"] = abs(rho0)
    findings["paper_highest_omega0"] = max(SWEEPS["esc_experiment_omega0"].values)
    findings["paper_omega0_above_demand_limit"] = [
        w for w in SWEEPS["esc_experiment_omega0"].values
        if w > findings["omega0_where_steady_demand_reaches_limit"]]
    # the other reading of the washout's initial state, on the ideal loop
    rest: dict[str, float | None] = {}
    for w in oms:
        try:
            study_setup.simulate("esc", "quadratic", ic, params="esc_experiment",
                         set_values={"omega0": w}, T=cfg["T"], samples=11, method="cvodes")
            rest[f"{w:g}"] = None
        except IntegrationError as exc:
            rest[f"{w:g}"] = exc.time
    study = result.to_dict()
    res = {"study": study, "findings": findings, "sensitivity": sens, "mechanism": mech,
           "cross_validation": _crossval(cfg["crossval_T"], quick), "rest_reading": rest,
           "quick": quick}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "drive_study.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
        plot_study(study, out)
        save_figure(figure_settling(res), out, "drive_settling")
    return res


# --------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------


#: The figures :func:`plot_study` writes (PNG and PDF each).
FIGURES = ("drive_washout_bode", "drive_wheel_speeds", "drive_wheel_loop", "drive_trajectories")


def plot_study(study: dict, out_dir: str | Path, *, force: bool = False) -> list[str]:
    """Draw the figures of a :func:`~sourceseek.studies.drive_loop.drive_study` result.

    Writes ``drive_washout_bode``, ``drive_wheel_speeds``, ``drive_wheel_loop`` and
    ``drive_trajectories`` (PNG and PDF) into `out_dir`.

    Parameters
    ----------
    study : dict
        A drive study, as :meth:`~sourceseek.studies.drive_loop.DriveStudyResult.to_dict`
        gives it.
    out_dir : path-like
        Existing folder.
    force : bool
        Overwrite files of another kind (the CLI's ``--force``).

    Returns
    -------
    list of str
        The figure names written.
    """
    from matplotlib.figure import Figure

    out_dir = Path(out_dir)
    oms = study["omega0"]
    keys = [f"{w:g}" for w in oms]
    lim = study["limits"]
    conv = [study["converges_through_drive"][k] for k in keys]
    # washout Bode with the study's omega0
    h = study["washout"][keys[0]]["h"]
    b = D.washout_bode(h)
    fig = Figure(figsize=(6.4, 4.8))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.semilogx(b["omega"], b["gain_db"])
    ax2.semilogx(b["omega"], b["phase_deg"])
    ax1.plot(oms, [20 * math.log10(study["washout"][k]["gain"]) for k in keys], "o")
    ax2.plot(oms, [study["washout"][k]["phase_deg"] for k in keys], "o")
    ax1.set_ylabel("gain [dB]")
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("omega [rad/s]")
    ax1.set_title(f"washout s/(s+h), h = {h:g} rad/s; dots: omega0 of the study")
    fig.tight_layout()
    save_figure(fig, out_dir, "drive_washout_bode", force=force)
    # wheel speeds
    fig = Figure(figsize=(5.2, 4.0))  # the report prints it about 5.2 in wide
    ax = fig.subplots()
    dem = [study["wheel_demand"][k] for k in keys]
    ok = [d is not None for d in dem]
    x = [w for w, o in zip(oms, ok, strict=True) if o]
    ax.loglog(x, [d["peak_wheel_speed"] for d in dem if d], "s-", label="commanded, peak")
    ax.loglog(x, [d["steady_peak_wheel_speed"] for d in dem if d], "o-",
              label="commanded, second half of the run")
    real = [study["runs"][k]["through_drive"]["peak_realized_wheel_speed"] for k in keys]
    ax.loglog(oms, real, "^", label="realized through the drive, peak")
    ax.axhline(lim["wheel_speed_limit"], color="k", ls="--", lw=0.8,
               label="limit of the clamped PID")
    ax.axhline(lim["wheel_speed_no_load"], color="grey", ls=":", lw=0.8,
               label="no-load speed (assumed)")
    for w, c in zip(oms, conv, strict=True):
        ax.axvline(w, color="tab:green" if c else "tab:red", lw=0.4, alpha=0.6)
    plain_log_ticks(ax.xaxis)
    plain_log_ticks(ax.yaxis)
    ax.set_xlabel("\u03c9\u2080 [rad/s] (green: converges through the drive, red: does not)",
                  fontsize=8)
    ax.set_ylabel("wheel speed [rad/s]", fontsize=8)
    ax.tick_params(which="both", labelsize=8)
    handles_, labels_ = ax.get_legend_handles_labels()
    fig.legend(handles_, labels_, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, (0.17 * 3 + 0.05) / 4.0, 1, 1))
    save_figure(fig, out_dir, "drive_wheel_speeds", force=force)
    # wheel loop Bode
    dv = D.NexusDrive(wheel_speed_no_load=study["drive"]["wheel_speed_no_load"],
                      motor_time_constant=study["drive"]["motor_time_constant"])
    om = np.logspace(-2, math.log10(math.pi / dv.sample_time * 0.99), 300)
    g, ph = D.wheel_loop_response(om, dv)
    fig = Figure(figsize=(6.4, 4.8))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.semilogx(om, 20 * np.log10(g))
    ax2.semilogx(om, ph)
    wl = study["wheel_loop"]["at_omega0"]
    ax1.plot(oms, [20 * math.log10(wl[k]["gain"]) for k in keys], "o")
    ax2.plot(oms, [wl[k]["phase_deg"] for k in keys], "o")
    ax1.axvline(study["wheel_loop"]["bandwidth_rad_s"], color="k", lw=0.6, ls="--")
    ax1.set_ylabel("gain [dB]")
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("omega [rad/s]")
    ax1.set_title("wheel loop (PID at 20 Hz and motor lag), set point to wheel speed")
    fig.tight_layout()
    save_figure(fig, out_dir, "drive_wheel_loop", force=force)
    # trajectories: the lowest frequency and the first one that fails (or the highest)
    picks = [oms[0]]
    failed = [w for w, c in zip(oms, conv, strict=True) if not c]
    picks.append(failed[0] if failed else oms[-1])
    fig = Figure(figsize=(5.2 * len(picks) / 2, 3.2))  # printed about 5.2 in wide
    axes = fig.subplots(1, len(picks))
    for ax, w in zip(np.atleast_1d(axes), picks, strict=True):
        st = study_setup.resolve_setup("esc", study["field"], params=study["params"],
                               set_values={"omega0": w}, reading=study["reading"])
        dtr = L.drive_run(st, study["ic"], study["T"], drive=dv)
        ax.plot(dtr.state("z1"), dtr.state("z2"), lw=0.7, label="through the drive")
        try:
            tr = study_setup.simulate("esc", st.field, study["ic"], params=st.params,
                                      reading=st.reading, T=study["T"],
                                      samples=int(study["T"] * 20) + 1, method="cvodes")
            ax.plot(tr.z1, tr.z2, lw=0.7, label="ideal unicycle")
        except IntegrationError:
            pass
        ax.plot(*study["source"], "k*", ms=9)
        ax.plot(study["ic"][0], study["ic"][1], "ko", ms=4)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"\u03c9\u2080 = {w:g} rad/s", fontsize=8)
        ax.set_xlabel("z1 [m]", fontsize=8)
        ax.set_ylabel("z2 [m]", fontsize=8)
        ax.tick_params(which="both", labelsize=8)
    handles: dict = {}
    for ax in np.atleast_1d(axes):  # one legend below the panels, clear of the paths
        for hd, lb in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lb, hd)
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=2, fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.25 / 3.2, 1, 1))
    save_figure(fig, out_dir, "drive_trajectories", force=force)
    return ["drive_washout_bode", "drive_wheel_speeds", "drive_wheel_loop", "drive_trajectories"]


def figure_settling(res: dict):
    """T_s against omega0: ideal loop, through the drive, and per assumed motor speed.

    `res` is the result of :func:`run`; returns a :class:`matplotlib.figure.Figure`
    (saved as ``drive_settling``).
    """
    from matplotlib.figure import Figure

    study = res["study"]
    oms = study["omega0"]
    n = 1 + len(res["sensitivity"])
    height = 2.6 + 0.17 * (n + 1)
    fig = Figure(figsize=(5.2, height))  # the report prints it about 5.2 in wide
    ax = fig.subplots()
    ax.semilogx(oms, [study["runs"][f"{w:g}"]["ideal"].get("T_s_first_entry", float("nan"))
                      for w in oms], "ko-", label="ideal unicycle")
    for s in res["sensitivity"]:
        ws = [float(k) for k in s["T_s_first_entry"]]
        ax.semilogx(ws, list(s["T_s_first_entry"].values()), "o-", ms=3,
                    label=f"through the drive: no-load {s['wheel_speed_no_load']:.3g} rad/s, "
                          f"yaw limit {s['yaw_rate_limit']:.3g} rad/s")
    ax.axvline(NEXUS_DITHER_LIMIT, color="grey", ls=":", lw=0.8)
    plain_log_ticks(ax.xaxis)
    ax.set_xlabel("\u03c9\u2080 [rad/s] (dotted: the paper's 2 rad/s)", fontsize=8)
    ax.set_ylabel("T_s, first entry [s]", fontsize=8)
    ax.tick_params(which="both", labelsize=8)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=1, fontsize=8, frameon=False,
               title="a missing point: T_s not reached", title_fontsize=8)
    fig.tight_layout(rect=(0, min(0.5, (0.17 * (n + 1) + 0.05) / height), 1, 1))
    return fig


# --------------------------------------------------------------------------
# The report section
# --------------------------------------------------------------------------


def report_section(ctx: SectionContext) -> Section:
    """Build the report section on the washout filter and the Nexus drive."""
    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    wf = washout_filter.run(quick=ctx.quick)
    save_figure(washout_filter.figure_bode(wf), ctx.figures_dir, "washout_bode")
    res = run(quick=ctx.quick)
    study, fnd = res["study"], res["findings"]
    plot_study(study, ctx.figures_dir)
    save_figure(figure_settling(res), ctx.figures_dir, "drive_settling")
    sec.results["data"] = {"study": study, "sensitivity": res["sensitivity"],
                           "washout_study": {k: v for k, v in wf.items() if k != "bode"},
                           "rest_reading": res["rest_reading"],
                           "mechanism": res["mechanism"],
                           "cross_validation": res["cross_validation"]}
    pv = study_setup.resolve_setup("esc", study["field"], params=study["params"]).params.values
    ss = wf["state_space"]
    sec.blocks += render_template("drive_study", {
        "study": study, "fnd": fnd, "res": res, "wf": wf, "cv": res["cross_validation"],
        "dv": study["drive"], "pv": pv, "paper_limit": NEXUS_DITHER_LIMIT, "pi": math.pi,
        "sources": D.NexusDrive().sources,
        "low": min(wf["table"], key=lambda r: r["gain"]),
        "first_h": next(iter(ss)), "first_ss": next(iter(ss.values())),
        "same_matrices": all(v["same_matrices"] for v in ss.values()),
        "max_ss_difference": max(v["max_frequency_response_difference"] for v in ss.values()),
        "max_step_error": max(wf["step"].values()),
        "fm_is_identity": _fm_is_identity()}, section=sec)
    sec.results["data"]["findings"] = fnd
    return sec


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    a = script_arguments(__doc__, argv, out="drive_study_out")
    res = run(quick=a.quick, out=a.out)
    f = res["findings"]
    print(f"converges through the drive for omega0 in {f['converged_omega0']}, "
          f"not for {f['failed_omega0']}")
    print(f"no-load speed for a 2 rad/s yaw-rate limit: "
          f"{f['no_load_speed_for_paper_limit']:.4g} rad/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
