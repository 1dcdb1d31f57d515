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

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from sourceseek import api
from sourceseek.core.errors import IntegrationError
from sourceseek.core.params import SWEEPS
from sourceseek.core.readings import Reading
from sourceseek.report.build import Section, SectionContext
from sourceseek.report.document import Bullets, Code, Figure, Heading, Math, Num, Para, Table
from sourceseek.report.sections import washout_filter
from sourceseek.studies import drive as D
from sourceseek.studies import drive_loop as L

REPORT_SECTION = {"id": "drive", "title": "The washout filter and the Nexus drive", "order": 60}

QUICK = {"omega0": (0.2, 0.6, 1.5, 2.0), "T": 120.0,
         "sens_omega0": (1.0, 1.2, 1.6, 1.8), "mech_omega0": (1.0, 1.2, 1.8, 2.0),
         "crossval_T": 0.5}
FULL = {"omega0": (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.5, 1.75, 2.0, 2.5, 3.0, 5.0, 10.0),
        "T": 300.0, "sens_omega0": (0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2, 2.5, 3.0),
        "mech_omega0": (0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2), "crossval_T": 5.0}
#: Horizon of the sensitivity and mechanism runs [s] (both modes: T_s grows to
#: minutes near the limit).
SENS_T = 300.0
#: The paper's remark, Sec. VI.B: "implementing the dither frequency higher than 2 rad/s
#: was not possible due to the hardware and physical limitation of the wheels".
PAPER_LIMIT = 2.0
#: Relative tolerance of both integrators in the interconnect cross-validation.
CROSSVAL_RTOL = 1e-10


def _boundary(conv: dict[float, bool]) -> tuple[float | None, float | None]:
    yes = [w for w, c in conv.items() if c]
    no = [w for w, c in conv.items() if not c]
    return (max(yes) if yes else None), (min(no) if no else None)


def _sensitivity(omega0s, T, drive, ic, reading) -> dict:
    conv, ts = {}, {}
    base = api.resolve_setup("esc", "quadratic", params="esc_experiment", reading=reading)
    for w in omega0s:
        st = replace(base, params=base.params.with_values(omega0=w))
        tr = L.simulate_through_drive(st, ic, T, drive=drive)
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
    out = {}
    try:
        api.simulate("esc", "quadratic", (-7, 6, 90), T=1.0, samples=11)
        blow_up = None
    except IntegrationError as exc:
        blow_up = exc.time
    for label, rd in (("steady", Reading(washout_init="steady")), ("rest", Reading())):
        if label == "rest" and quick:
            continue
        horizon = T if label == "steady" or blow_up is None else min(T, 0.85 * blow_up)
        setup = api.resolve_setup("esc", "quadratic", reading=rd)
        t, x = L.simulate_esc_interconnect(setup, (-7, 6, 90), horizon, samples=101,
                                           rtol=CROSSVAL_RTOL, atol=CROSSVAL_RTOL * 1e-2)
        tr = api.simulate("esc", "quadratic", (-7, 6, 90), reading=rd, T=horizon, samples=101,
                          rtol=CROSSVAL_RTOL, atol=CROSSVAL_RTOL * 1e-2)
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
        ``study`` (:func:`~sourceseek.studies.drive_loop.drive_study`), ``findings``,
        ``sensitivity``, ``cross_validation``, ``rest_reading``.
    """
    cfg = QUICK if quick else FULL
    ic = L.STUDY_DEFAULTS["ic"]
    reading = Reading(**L.STUDY_DEFAULTS["reading"])
    study = L.drive_study(cfg["omega0"], T=cfg["T"])
    dv = D.NexusDrive()
    oms = study["omega0"]
    conv = {w: study["converges_through_drive"][f"{w:g}"] for w in oms}
    hi, lo = _boundary(conv)
    # steady wheel demand on the phase-locked orbit, fitted and predicted
    steady = np.array([study["wheel_demand"][f"{w:g}"]["steady_peak_wheel_speed"] for w in oms])
    slope = float(np.polyfit(oms, steady, 1)[0])
    ps = api.resolve_setup("esc", "quadratic", params="esc_experiment").params
    # the phase-locked orbit of the corrected averaged model (sourceseek.symbolic.averaging), at the
    # experiment's parameters: relative heading psi0 and radius rho0 of the dither circle
    psi0, rho0 = _locked_orbit(ps, reading)
    L_half = (dv.robot.d_W + dv.robot.d_L) / 2
    predicted = (abs(rho0) + L_half) / dv.robot.r
    ts_ideal = [study["runs"][f"{w:g}"]["ideal"].get("T_s_first_entry", float("nan"))
                for w in oms]
    ts_drive = [study["runs"][f"{w:g}"]["through_drive"]["T_s_first_entry"] for w in oms]
    both = [(i, d) for i, d, w in zip(ts_ideal, ts_drive, oms, strict=True)
            if conv[w] and math.isfinite(i)]
    findings = {
        "largest_converged_omega0": hi, "smallest_failed_omega0": lo,
        "steady_wheel_speed_slope": slope, "steady_wheel_speed_slope_predicted": predicted,
        "psi0_deg": math.degrees(psi0),
        "omega0_where_steady_demand_reaches_limit": dv.wheel_speed_limit / slope,
        # Kendall's tau between omega0 and T_s over the frequencies that converge
        # through the drive (+1: T_s grows with omega0 at every step, -1: it falls)
        "kendall_tau_ideal": _tau([i for i, _ in both]),
        "kendall_tau_drive": _tau([d for _, d in both]),
        "smallest_omega0_acceleration_above_motor_limit": next(
            (w for w in oms if study["wheel_demand"][f"{w:g}"] is not None
             and study["wheel_demand"][f"{w:g}"]["peak_wheel_acceleration"]
             > study["limits"]["motor_acceleration_limit"]), None),
        "converged_omega0": [w for w in oms if conv[w]],
        "failed_omega0": [w for w in oms if not conv[w]],
    }
    # sensitivity to the assumed motor: the no-load speed that makes the yaw-rate limit
    # equal to the paper's 2 rad/s (the yaw-rate limit is proportional to it)
    nl2 = dv.wheel_speed_no_load * PAPER_LIMIT / dv.yaw_rate_limit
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
        study["runs"][f"{hi:g}"]["through_drive"]["T_s_first_entry"]
    findings["T_s_ideal_at_largest_converged"] = None if hi is None else \
        study["runs"][f"{hi:g}"]["ideal"].get("T_s_first_entry")
    findings["paper_case_converges"] = sens[1]["converges"]
    findings["orbit_u_per_omega0"] = abs(rho0)
    findings["paper_highest_omega0"] = max(SWEEPS["esc_experiment_omega0"].values)
    findings["paper_omega0_above_demand_limit"] = [
        w for w in SWEEPS["esc_experiment_omega0"].values
        if w > findings["omega0_where_steady_demand_reaches_limit"]]
    # the other reading of the washout's initial state, on the ideal loop
    rest = {}
    for w in oms:
        try:
            api.simulate("esc", "quadratic", ic, params="esc_experiment",
                         set_values={"omega0": w}, T=cfg["T"], samples=11)
            rest[f"{w:g}"] = None
        except IntegrationError as exc:
            rest[f"{w:g}"] = exc.time
    res = {"study": study, "findings": findings, "sensitivity": sens, "mechanism": mech,
           "cross_validation": _crossval(cfg["crossval_T"], quick), "rest_reading": rest,
           "quick": quick}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "drive_study.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
        plot_study(study, out)
        figure_settling(res, out / "drive_settling")
    return res


# --------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: The figures :func:`plot_study` writes (PNG and PDF each).
FIGURES = ("drive_washout_bode", "drive_wheel_speeds", "drive_wheel_loop", "drive_trajectories")


def _save(fig, stem) -> None:
    for ext in ("png", "pdf"):
        fig.savefig(f"{stem}.{ext}", dpi=150)


def plot_study(study: dict, out_dir: str | Path) -> list[str]:
    """Draw the figures of a :func:`~sourceseek.studies.drive_loop.drive_study` result.

    Writes ``drive_washout_bode``, ``drive_wheel_speeds``, ``drive_wheel_loop`` and
    ``drive_trajectories`` (PNG and PDF) into `out_dir`.

    Parameters
    ----------
    study : dict
        A drive study.
    out_dir : path-like
        Existing folder.

    Returns
    -------
    list of str
        The figure names written.
    """
    plt = _plt()
    out_dir = Path(out_dir)
    oms = study["omega0"]
    keys = [f"{w:g}" for w in oms]
    lim = study["limits"]
    conv = [study["converges_through_drive"][k] for k in keys]
    # washout Bode with the study's omega0
    h = study["washout"][keys[0]]["h"]
    b = D.washout_bode(h)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 4.8), sharex=True)
    ax1.semilogx(b["omega"], b["gain_db"])
    ax2.semilogx(b["omega"], b["phase_deg"])
    ax1.plot(oms, [20 * math.log10(study["washout"][k]["gain"]) for k in keys], "o")
    ax2.plot(oms, [study["washout"][k]["phase_deg"] for k in keys], "o")
    ax1.set_ylabel("gain [dB]")
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("omega [rad/s]")
    ax1.set_title(f"washout s/(s+h), h = {h:g} rad/s; dots: omega0 of the study")
    fig.tight_layout()
    _save(fig, out_dir / "drive_washout_bode")
    plt.close(fig)
    # wheel speeds
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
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
    ax.set_xlabel("omega0 [rad/s] (green: converges through the drive, red: does not)")
    ax.set_ylabel("wheel speed [rad/s]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out_dir / "drive_wheel_speeds")
    plt.close(fig)
    # wheel loop Bode
    dv = D.NexusDrive(wheel_speed_no_load=study["drive"]["wheel_speed_no_load"],
                      motor_time_constant=study["drive"]["motor_time_constant"])
    om = np.logspace(-2, math.log10(math.pi / dv.sample_time * 0.99), 300)
    g, ph = D.wheel_loop_response(om, dv)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 4.8), sharex=True)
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
    _save(fig, out_dir / "drive_wheel_loop")
    plt.close(fig)
    # trajectories: the lowest frequency and the first one that fails (or the highest)
    picks = [oms[0]]
    failed = [w for w, c in zip(oms, conv, strict=True) if not c]
    picks.append(failed[0] if failed else oms[-1])
    fig, axes = plt.subplots(1, len(picks), figsize=(6.4 * len(picks) / 1.6, 4.0))
    for ax, w in zip(np.atleast_1d(axes), picks, strict=True):
        st = api.resolve_setup("esc", study["field"], params=study["params"],
                               set_values={"omega0": w}, reading=study["reading"])
        dtr = L.simulate_through_drive(st, study["ic"], study["T"], drive=dv)
        ax.plot(dtr.state("z1"), dtr.state("z2"), lw=0.7, label="through the drive")
        try:
            tr = api.simulate("esc", st.field, study["ic"], params=st.params, reading=st.reading,
                              T=study["T"], samples=int(study["T"] * 20) + 1)
            ax.plot(tr.z1, tr.z2, lw=0.7, label="ideal unicycle")
        except IntegrationError:
            pass
        ax.plot(*study["source"], "k*", ms=9)
        ax.plot(study["ic"][0], study["ic"][1], "ko", ms=4)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"omega0 = {w:g} rad/s")
        ax.set_xlabel("z1 [m]")
        ax.set_ylabel("z2 [m]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out_dir / "drive_trajectories")
    plt.close(fig)
    return ["drive_washout_bode", "drive_wheel_speeds", "drive_wheel_loop", "drive_trajectories"]


def figure_settling(res: dict, stem: str | Path) -> None:
    """T_s against omega0: ideal loop, through the drive, and per assumed motor speed.

    Parameters
    ----------
    res : dict
        From :func:`run`.
    stem : path-like
        Output path without extension.
    """
    plt = _plt()
    study = res["study"]
    oms = study["omega0"]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.semilogx(oms, [study["runs"][f"{w:g}"]["ideal"].get("T_s_first_entry", float("nan"))
                      for w in oms], "ko-", label="ideal unicycle")
    for s in res["sensitivity"]:
        ws = [float(k) for k in s["T_s_first_entry"]]
        ax.semilogx(ws, list(s["T_s_first_entry"].values()), "o-", ms=3,
                    label=f"through the drive, no-load {s['wheel_speed_no_load']:.3g} rad/s "
                          f"(yaw limit {s['yaw_rate_limit']:.3g})")
    ax.axvline(PAPER_LIMIT, color="grey", ls=":", lw=0.8)
    ax.set_xlabel("omega0 [rad/s] (dotted: the paper's 2 rad/s)")
    ax.set_ylabel("T_s, first entry [s] (missing: not reached)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, stem)
    plt.close(fig)


# --------------------------------------------------------------------------
# The report section
# --------------------------------------------------------------------------


def _k(w: float) -> str:
    """A results key for a frequency, without dots (0.2 -> 0p2)."""
    return f"{w:g}".replace(".", "p")


def _n(sec: Section, key: str, value, fmt: str = ".3g", unit: str = "") -> Num | str:
    """A Num whose value is stored under `key` (dotted) in the section's results."""
    d = sec.results
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = value
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"  # not a number: quoted as text, nothing to look up
    return Num(f"{sec.id}.{key}", value, fmt, unit)


def report_section(ctx: SectionContext) -> Section:
    """Build the report section on the washout filter and the Nexus drive."""
    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    wf = washout_filter.run(quick=ctx.quick)
    washout_filter.figure_bode(wf, ctx.figures_dir / "washout_bode")
    res = run(quick=ctx.quick)
    study, fnd = res["study"], res["findings"]
    plot_study(study, ctx.figures_dir)
    figure_settling(res, ctx.figures_dir / "drive_settling")
    sec.results["data"] = {"study": study, "sensitivity": res["sensitivity"],
                           "washout_study": {k: v for k, v in wf.items() if k != "bode"},
                           "rest_reading": res["rest_reading"],
                           "mechanism": res["mechanism"],
                           "cross_validation": res["cross_validation"]}
    n = lambda key, value, fmt=".3g", unit="": _n(sec, key, value, fmt, unit)  # noqa: E731
    pv = api.resolve_setup("esc", study["field"], params=study["params"]).params.values
    dv = study["drive"]
    setup_text = ", ".join(f"{k} = {pv[k]:g}" for k in ("a", "h", "C_z1", "C_z2", "k1", "k2"))
    reading_text = ", ".join(f"{k} = {v}" for k, v in study["reading"].items())
    b = sec.blocks
    b.append(Para([
        "The paper runs the ESC law on a four-wheel mecanum Nexus robot (Sec. VI.A, Table I) and "
        "reports that dither frequencies above ", n("remark.paper_limit_0", PAPER_LIMIT, "g",
                                                    "rad/s"),
        " could not be run. This section models "
        "that hardware from public sources and asks what it does to the loop. Setting: "
        f"parameter set {study['params']} ({setup_text}), field {study['field']} (known source, "
        "Proposition 2's setting), initial pose ",
        Code(str(study["ic"])), " (the paper gives none for the experiments), horizon ",
        n("setup.T", study["T"], "g", "s"), ", reading ", reading_text, ". Made by ",
        Code("analysis/drive_study.py"), " and ", Code("analysis/washout_filter.py"), "; ",
        Code("sourceseek drive"), " prints the same numbers."]))
    b.append(Heading("The drive model and where its numbers come from", 2))
    src = D.NexusDrive().sources
    b.append(Table(["value", "source"], [[k, v] for k, v in src.items()],
                   widths=["0.25", "0.7"]))
    b.append(Para([
        "Mecanum kinematics with rollers at 45 degrees; the unicycle is realized by the twist "
        "(u, 0, omega) (Sec. VI.A). Each wheel: first-order motor lag under the base "
        "controller's PID at ", n("drive.sample_time", dv["sample_time"], "g", "s"),
        " (integral clamped, derivative on the measurement, output clamped at ",
        n("drive.output_limit", dv["output_limit"], "g"), " PWM counts) and its publish "
        "deadband. With the assumed no-load speed the clamp limits a wheel to ",
        n("limits.wheel_speed_limit", study["limits"]["wheel_speed_limit"], ".3g", "rad/s"),
        ", the forward speed to ",
        n("limits.forward_speed_limit", study["limits"]["forward_speed_limit"], ".3g", "m/s"),
        " and the yaw rate to ",
        n("limits.yaw_rate_limit", study["limits"]["yaw_rate_limit"], ".3g", "rad/s"), "."]))

    # --- washout -----------------------------------------------------------------
    b.append(Heading("The washout filter", 2))
    rows = []
    for i, r in enumerate(wf["table"]):
        rows.append([r["set"], n(f"washout.table.{i}.h", r["h"], "g"),
                     n(f"washout.table.{i}.omega0", r["omega0"], "g"),
                     n(f"washout.table.{i}.gain", r["gain"], ".3f"),
                     n(f"washout.table.{i}.phase_deg", r["phase_deg"], ".1f"),
                     n(f"washout.table.{i}.tustin", r["tustin_phase_error_deg"], ".2g"),
                     n(f"washout.table.{i}.zoh", r["zoh_phase_error_deg"], ".2g")])
    b.append(Para(["Washout s/(s+h) at omega0 for every ESC setting of the paper; discrete "
                   "phase errors at Ts = ", n("washout.sample_time", wf["sample_time"], "g", "s"),
                   " (n/a: omega0 above Nyquist)."]))
    b.append(Table(["setting", "h [rad/s]", "omega0 [rad/s]", "gain", "phase [deg]",
                    "Tustin phase err. [deg]", "ZOH phase err. [deg]"], rows))
    low = min((r for r in wf["table"]), key=lambda r: r["gain"])
    same = all(v["same_matrices"] for v in wf["state_space"].values())
    maxdiff = max(v["max_frequency_response_difference"] for v in wf["state_space"].values())
    b.append(Para([
        "The lowest gain among the paper's settings is ", n("washout.lowest_gain", low["gain"],
                                                           ".3f"),
        f" ({low['set']}, omega0 = ", n("washout.lowest_gain_omega0", low["omega0"], "g"),
        " rad/s, phase lead ", n("washout.lowest_gain_phase", low["phase_deg"], ".1f", "deg"),
        ")" + (": the filter removes more than half of the dither-band signal it is meant "
               "to pass. " if low["gain"] < 0.5 else ". "),
        "State space: the realization the ESC loop integrates (A, B, C, D) = ",
        Code(str(next(iter(wf["state_space"].values()))["matrices"])),
        " for h = " + next(iter(wf["state_space"])) + "; same matrices as ",
        Code("model.washout_state_space()"), " for every h: ", str(same),
        "; largest difference of its frequency response from s/(s+h): ",
        n("washout.max_ss_difference", maxdiff, ".2g"), "; largest deviation of the step "
        "response from exp(-h t): ", n("washout.max_step_error",
                                       max(wf["step"].values()), ".2g"), "."]))
    o = wf["orders"]
    b.append(Para([
        "Discretization, error orders fitted over Ts from ", n("washout.Ts_min",
                                                              o[0]["Ts"][0], "g", "s"),
        " to ", n("washout.Ts_max", o[0]["Ts"][-1], "g", "s"), " at (h, omega0) = (3, 10): "
        "Tustin phase ", n("washout.order_tustin_phase", o[0]["order_tustin_phase"], ".3f"),
        ", ZOH phase ", n("washout.order_zoh_phase", o[0]["order_zoh_phase"], ".3f"),
        ", ZOH gain ", n("washout.order_zoh_gain", o[0]["order_zoh_gain"], ".3f"),
        "; at (0.5, 1.5): Tustin phase ", n("washout.order_tustin_phase_exp",
                                            o[1]["order_tustin_phase"], ".3f"),
        ". Theory: Tustin evaluates s/(s+h) at the warped frequency (2/Ts) tan(omega Ts/2), "
        "an O(Ts^2) error; the ZOH form (z-1)/(z-exp(-h Ts)) carries the real factor "
        "1 + h Ts/2 to first order (gain error O(Ts)), so its phase error is O(Ts^2) as well."]))
    b.append(Figure("figures/washout_bode", [
        "Washout s/(s+h) for each h of the paper; dots: the omega0 of each ESC parameter set and "
        "sweep (analysis/washout_filter.py)."]))

    # --- interconnect --------------------------------------------------------------
    cv = res["cross_validation"]
    b.append(Heading("The ESC loop as a python-control interconnection", 2))
    parts = [
        "Unicycle plant, washout LTI block and dither/demodulation/law block, each generated "
        "from model.unicycle, model.washout and model.esc_law, joined by control.interconnect "
        "and integrated by SciPy (DOP853), against the CasADi/CVODES loop (both rtol ",
        n("crossval.rtol", cv["rtol"], "g"), "), "
        "Sec. V parameters from ", Code("(-7, 6, 90)"), ". Reading washout_init = steady, "
        "horizon ", n("crossval.steady.T", cv["steady"]["T"], "g", "s"),
        ": largest state difference ",
        n("crossval.steady.max_abs_difference", cv["steady"]["max_abs_difference"], ".2g")]
    if "rest" in cv:
        parts += [
            "; reading rest, horizon ", n("crossval.rest.T", cv["rest"]["T"], ".3g", "s"),
            " (under this reading the CasADi loop reports an escape to infinity at ",
            n("crossval.rest_blow_up_time", cv["rest_blow_up_time"], ".4g", "s"), "): ",
            n("crossval.rest.max_abs_difference", cv["rest"]["max_abs_difference"], ".2g")]
    parts.append(". The test suite keeps this comparison as an oracle "
                 "(tests/test_drive_loop.py).")
    b.append(Para(parts))

    # --- linearization -------------------------------------------------------------
    cr, lin = study["controllability_rank"], study["linearization_at_source"]
    b.append(Heading("Linearizations (symbolic Jacobians)", 2))
    b.append(Para([
        "Controllability rank about heading ", n("ctrb.theta0_deg",
                                                 cr["operating_point"]["theta0_deg"], "g",
                                                 "deg"),
        " and forward speed ", n("ctrb.v0", cr["operating_point"]["v0"], "g", "m/s"),
        ": mecanum platform (wheel speeds in) ", n("ctrb.mecanum", cr["mecanum"], "d"),
        ", unicycle ", n("ctrb.unicycle", cr["unicycle"], "d"), ", platform with motor lags ",
        n("ctrb.mecanum_with_motors", cr["operating_point"]["mecanum_with_motors"], "d"),
        "; at rest: mecanum ", n("ctrb.rest_mecanum", cr["at_rest"]["mecanum"], "d"),
        ", unicycle ", n("ctrb.rest_unicycle", cr["at_rest"]["unicycle"], "d"), ". ",
        ("The omnidirectional platform is controllable to first order at rest; the unicycle "
         "it is made to imitate is not (its lateral direction appears only through the "
         "heading, at second order). " if cr["at_rest"]["mecanum"] == 3
         and cr["at_rest"]["unicycle"] < 3 else ""),
        "The realized-versus-commanded body twist through the four wheel loops is diagonal, "
        "each axis the wheel loop itself: F M = I (forward times inverse kinematics, "
        "simplified by SymPy) ", "holds" if _fm_is_identity() else "DOES NOT HOLD", "."]))
    ev = lin["eigenvalues"]
    jordan = lin["jordan_block_at_zero"]
    b.append(Para([
        "The gradient law eq:closed_loop on the quadratic map, linearized at the source with "
        "theta* = ", n("lin.theta_star_deg", lin["theta_star_deg"], "g", "deg"), ", k1 = ",
        n("lin.k1", lin["k1"], "g"), ", k2 = ", n("lin.k2", lin["k2"], "g"), ": eigenvalues ",
        n("lin.ev0", ev[0], ".3g"), ", ", n("lin.ev1", ev[1], ".3g"), ", ",
        n("lin.ev2", ev[2], ".3g"), "; k1 v^T H v = ",
        n("lin.k1vHv", lin["expected_nonzero_k1_vHv"], ".3g"),
        ". For an undefined J the characteristic polynomial at a critical point is ",
        Math(r"\lambda^2(\lambda - k_1 v^T H v)"), " (checked symbolically: ",
        str(lin["symbolic_structure_holds"]), "). The zero eigenvalue has algebraic "
        "multiplicity ", n("lin.zero_alg", lin["zero_eigenvalue_algebraic_multiplicity"], "d"),
        " and geometric multiplicity ", n("lin.zero_geo",
                                          lin["zero_eigenvalue_geometric_multiplicity"], "d"),
        (": a 2x2 Jordan block. " if jordan else ". "),
        "One zero belongs to the circle of equilibria {z*} x S^1 (eigenvector: the heading "
        "direction), the other to the lateral offset H^{-1} v_perp, which the law corrects "
        "only by first turning the robot (the nonholonomic constraint). Lyapunov's indirect "
        "method needs every eigenvalue in the open left half-plane; here it says nothing "
        "(and a Jordan block even lets linear solutions grow like t), and it is local while "
        "Proposition 1 is global: the LaSalle argument of the paper is needed."]))

    # --- wheel demand ---------------------------------------------------------------
    b.append(Heading("What the dither asks of the wheels", 2))
    rows = []
    for w in study["omega0"]:
        k, q = f"{w:g}", _k(w)
        r, wd = study["runs"][k], study["wheel_demand"][k]
        rows.append([
            n(f"per_omega0.{q}.omega0", r["omega0"], "g"),
            n(f"per_omega0.{q}.washout_gain", study["washout"][k]["gain"], ".2f"),
            n(f"per_omega0.{q}.wheel_loop_phase", study["wheel_loop"]["at_omega0"][k]
              ["phase_deg"], ".0f"),
            n(f"per_omega0.{q}.peak_cmd", None if wd is None else wd["peak_wheel_speed"],
              ".3g"),
            n(f"per_omega0.{q}.steady_cmd", None if wd is None else
              wd["steady_peak_wheel_speed"], ".3g"),
            n(f"per_omega0.{q}.peak_acc", None if wd is None else
              wd["peak_wheel_acceleration"], ".3g"),
            n(f"per_omega0.{q}.T_s_ideal", r["ideal"].get("T_s_first_entry"), ".3g"),
            n(f"per_omega0.{q}.T_s_drive", r["through_drive"]["T_s_first_entry"], ".3g"),
            n(f"per_omega0.{q}.saturated", r["through_drive"]["saturated_fraction"], ".2f"),
            str(study["converges_through_drive"][k])])
    b.append(Para(["Per omega0: commanded wheel speeds along the ideal run (steady: second "
                   "half of the run), T_s (first entry into 20% of the initial distance; n/a: "
                   "not reached), fraction of samples with a PID at its clamp."]))
    b.append(Table(["omega0", "washout gain", "wheel-loop phase [deg]", "peak w cmd [rad/s]",
                    "steady w cmd [rad/s]", "peak accel. cmd [rad/s^2]", "T_s ideal [s]",
                    "T_s drive [s]", "clamped fraction", "converges (drive)"], rows))
    b.append(Para([
        "The wheel loop's bandwidth is ", n("wheel_loop.bandwidth",
                                            study["wheel_loop"]["bandwidth_rad_s"], ".3g",
                                            "rad/s"),
        " (with the assumed motor); the commanded peak acceleration first exceeds the motor's "
        "(clamped speed over the assumed time constant, ",
        n("limits.motor_acceleration_limit", study["limits"]["motor_acceleration_limit"], ".3g",
          "rad/s^2"), ") at omega0 = ",
        n("findings.acc_above_limit", fnd["smallest_omega0_acceleration_above_motor_limit"],
          "g", "rad/s"),
        ". Along the ideal run the commands are largest at the start "
        "(the heading locks to the dither at rate up to k2 a omega0) and settle on the "
        "phase-locked orbit, where u and omega are constant and the four wheels turn at "
        "constant speeds: the dither asks for speed, not for oscillation. The steady "
        "commanded wheel speed grows linearly in omega0: fitted slope ",
        n("findings.steady_slope", fnd["steady_wheel_speed_slope"], ".4g"),
        " rad/s per rad/s; the prediction (|rho0| + (d_W + d_L)/2)/r, with rho0 the radius "
        "of the dither circle of the corrected phase-locked model "
        "(sourceseek.symbolic.averaging) at "
        "these parameters, gives ", n("findings.steady_slope_predicted",
                                     fnd["steady_wheel_speed_slope_predicted"], ".4g"),
        ". It reaches the clamp at omega0 = ", n("findings.omega0_at_limit",
                                                 fnd["omega0_where_steady_demand_reaches_limit"],
                                                 ".3g", "rad/s"),
        "; of the paper's experimental frequencies, these lie above it: ",
        ", ".join(f"{w:g}" for w in fnd["paper_omega0_above_demand_limit"]) or "none", "."]))
    b.append(Figure("figures/drive_wheel_speeds", [
        f"Commanded and realized wheel speeds against omega0; {study['params']}, field "
        f"{study['field']}, ic {study['ic']}, reading {reading_text}, assumed no-load speed "
        f"{dv['wheel_speed_no_load']:.4g} rad/s."]))
    b.append(Figure("figures/drive_wheel_loop", [
        "Wheel loop (Nexus PID at 20 Hz, motor lag, assumed motor) from set point to wheel "
        "speed; dots: omega0 of the study; dashed: bandwidth."]))
    b.append(Figure("figures/drive_washout_bode", [
        f"Washout at the study's h with the study's omega0 ({study['params']})."]))

    # --- through the drive --------------------------------------------------------------
    b.append(Heading("The ESC loop through the drive", 2))
    conv_list = ", ".join(f"{w:g}" for w in fnd["converged_omega0"]) or "none"
    fail_list = ", ".join(f"{w:g}" for w in fnd["failed_omega0"]) or "none"
    b.append(Para([
        "Commands pass through the wheel loops (ESC law sampled every ",
        n("drive.sample_time_2", dv["sample_time"], "g", "s"), ", set points by the "
        "unicycle realization, PIDs, clamp, deadband, motor lags). Converges (Proposition 2's "
        "sense: T_s exists and the position averaged over the last dither period lies within "
        "20% of the initial distance) for omega0 in {", conv_list, "}, not for {", fail_list,
        "}: largest converging ", n("findings.largest_converged",
                                    fnd["largest_converged_omega0"], "g", "rad/s"),
        ", smallest failing ", n("findings.smallest_failed", fnd["smallest_failed_omega0"],
                                 "g", "rad/s"),
        ". Kendall's tau between omega0 and T_s over the converging frequencies (+1: T_s "
        "grows with omega0 at every step): ideal unicycle ",
        n("findings.kendall_tau_ideal", fnd["kendall_tau_ideal"], ".2f"),
        ", through the drive ", n("findings.kendall_tau_drive", fnd["kendall_tau_drive"],
                                  ".2f"),
        ". The paper reports for its experiments (Fig. box_exp) that a higher omega0 gives a "
        "slower seeking, i.e. a positive tau."]))
    b.append(Para(["Sensitivity to the assumed motor speed (the one value that sets the "
                   "limits): the ESC loop through the drive per omega0."]))
    rows = []
    for i, s in enumerate(res["sensitivity"]):
        rows.append([n(f"sensitivity.{i}.no_load", s["wheel_speed_no_load"], ".4g"),
                     n(f"sensitivity.{i}.yaw_limit", s["yaw_rate_limit"], ".3g"),
                     n(f"sensitivity.{i}.bandwidth", s["wheel_loop_bandwidth"], ".3g"),
                     n(f"sensitivity.{i}.largest_converged", s["largest_converged"], "g"),
                     n(f"sensitivity.{i}.smallest_failed", s["smallest_failed"], "g"),
                     n(f"sensitivity.{i}.ratio", s["ratio_to_yaw_limit"], ".2f"),
                     n(f"sensitivity.{i}.failed_ratio", s["failed_ratio_to_yaw_limit"], ".2f"),
                     ", ".join(f"{k}" for k, c in s["converges"].items() if c)])
    b.append(Table(["no-load speed [rad/s]", "yaw-rate limit [rad/s]",
                    "wheel-loop bandwidth [rad/s]", "largest converging omega0",
                    "smallest failing omega0", "largest conv. / yaw limit",
                    "smallest fail. / yaw limit", "converging omega0"],
                   rows))
    b.append(Para([
        "Why: the phase-locked heading must turn at omega0, and the clamped wheels turn the "
        "robot at most at r w_lim/((d_W + d_L)/2); near that rate no wheel capacity is left "
        "for the forward motion that carries the robot to the source. Across the motor "
        "speeds tried, the largest converging omega0 of the grid was ",
        n("findings.ratio_min", fnd["ratio_min"], ".2f"), " to ",
        n("findings.ratio_max", fnd["ratio_max"], ".2f"),
        " times the yaw-rate limit and the smallest failing one ",
        n("findings.failed_ratio_min", fnd["failed_ratio_min"], ".2f"), " to ",
        n("findings.failed_ratio_max", fnd["failed_ratio_max"], ".2f"),
        " times. With the assumed motor, T_s through the drive at the largest converging "
        "omega0 is ", n("findings.T_s_drive_at_largest", fnd["T_s_drive_at_largest_converged"],
                        ".3g", "s"),
        " (ideal unicycle: ", n("findings.T_s_ideal_at_largest",
                                fnd["T_s_ideal_at_largest_converged"], ".3g", "s"), ")."]))
    b.append(Para(["Which property of the drive sets the limit: the same runs with the clamp "
                   "raised (a higher yaw-rate limit, same linear loop), with a slower or faster "
                   "wheel loop (Ki scaled, motor lag scaled; same clamp). Boundary unchanged "
                   "by the loop's speed: ", str(fnd["boundary_unchanged_by_bandwidth"]),
                   "; moved up with the clamp: ", str(fnd["boundary_moves_with_clamp"]), "."]))
    rows = []
    for name, m in res["mechanism"].items():
        q = name.replace(" ", "_").replace("'", "")
        rows.append([name, n(f"mechanism.{q}.yaw_limit", m["yaw_rate_limit"], ".3g"),
                     n(f"mechanism.{q}.bandwidth", m["wheel_loop_bandwidth"], ".3g"),
                     n(f"mechanism.{q}.largest_converged", m["largest_converged"], "g"),
                     n(f"mechanism.{q}.smallest_failed", m["smallest_failed"], "g")])
    b.append(Table(["drive", "yaw-rate limit [rad/s]", "wheel-loop bandwidth [rad/s]",
                    "largest converging omega0", "smallest failing omega0"], rows))
    b.append(Figure("figures/drive_settling", [
        "T_s against omega0: ideal unicycle and through the drive for each assumed motor "
        f"speed ({study['params']}, {study['field']}, ic {study['ic']}, reading "
        f"{reading_text})."]))
    b.append(Figure("figures/drive_trajectories", [
        f"Paths, ideal and through the drive ({study['params']}, {study['field']}, reading "
        f"{reading_text})."]))

    # --- the paper's remark ---------------------------------------------------------
    b.append(Heading("The paper's remark: omega0 > 2 rad/s could not be run", 2))
    paper_case = res["sensitivity"][1]
    top = fnd["paper_highest_omega0"]
    top_conv = study["converges_through_drive"].get(f"{top:g}")
    b.append(Bullets([
        ["With the assumed motor (no-load ", n("remark.no_load", dv["wheel_speed_no_load"],
                                               ".4g", "rad/s"),
         ") the smallest frequency at which the loop through the drive fails is ",
         n("remark.smallest_failed", fnd["smallest_failed_omega0"], "g", "rad/s"),
         "; at the highest frequency the paper ran, ", n("remark.paper_top", top, "g", "rad/s"),
         ", it converges: ", str(top_conv),
         ". The ideal loop's orbit there asks a forward speed u = omega0 |rho0| = ",
         n("remark.u_at_top", top * fnd["orbit_u_per_omega0"], ".3g", "m/s"),
         " against the clamp's ", n("remark.v_limit", study["limits"]["forward_speed_limit"],
                                    ".3g", "m/s"), "."],
        ["The yaw-rate limit equals the paper's ", n("remark.paper_limit", PAPER_LIMIT, "g",
                                                     "rad/s"),
         " for a no-load wheel speed of ",
         n("remark.no_load_for_2", fnd["no_load_speed_for_paper_limit"], ".4g", "rad/s"),
         " (", n("remark.rpm_for_2", fnd["no_load_speed_for_paper_limit"] * 60 / (2 * math.pi),
                 ".3g", "rpm"), " at the wheel); with it the loop converges for omega0 in {",
         ", ".join(k for k, c in paper_case["converges"].items() if c) or "none",
         "} and not for {", ", ".join(k for k, c in paper_case["converges"].items() if not c)
         or "none", "} of the frequencies tried."],
        ["What the model supports: " + (
            "a hardware limit on omega0 exists; it moved with the PID clamp (the yaw-rate "
            "limit) and did not move when the wheel loop was made slower or faster (Ki, motor "
            "lag), so it is set by the yaw rate the clamped wheels allow, not by the loop's "
            "bandwidth or phase lag. Its value is proportional to the motor speed, which no "
            "source gives: the mechanism is supported, the number 2 rad/s cannot be checked."
            if fnd["boundary_unchanged_by_bandwidth"] and fnd["boundary_moves_with_clamp"]
            else "the mechanism study did not single out the yaw-rate limit (see the table "
                 "above); the number 2 rad/s cannot be checked without the motor's speed.")]]))
    rest_fail = [k for k, v in res["rest_reading"].items() if v is not None]
    b.append(Para([
        "Under the other reading washout_init = rest, the ideal loop with these parameters "
        "escapes to infinity for omega0 in {", ", ".join(rest_fail) or "none",
        "} (J(z0) enters the law undamped), which is why the study starts the filter "
        "steady."]))
    sec.results["data"]["findings"] = fnd
    return sec


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced run")
    ap.add_argument("--out", default="drive_study_out", help="output folder")
    a = ap.parse_args(argv)
    res = run(quick=a.quick, out=a.out)
    f = res["findings"]
    print(f"converges through the drive for omega0 in {f['converged_omega0']}, "
          f"not for {f['failed_omega0']}")
    print(f"no-load speed for a 2 rad/s yaw-rate limit: "
          f"{f['no_load_speed_for_paper_limit']:.4g} rad/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
