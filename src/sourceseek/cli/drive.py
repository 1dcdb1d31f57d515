"""What the Nexus drive does to the ESC loop: washout, linearization, wheel demand.

For each dither frequency omega0 (default: the experiment's 0.2, 0.4, 0.6, 1.5
rad/s and 2, 3 rad/s above the paper's hardware limit): the washout's gain
and phase at omega0, the wheel speeds the ideal ESC loop commands, the wheel
loop's phase lag, and whether the ESC loop still converges when its commands
pass through the Nexus wheel loops (PID at 20 Hz, clamp, deadband, motor
lag). Once: controllability ranks of the linearized mecanum platform and
unicycle, and the gradient law linearized at the source.

Defaults: the experiment's ESC gains (Sec. VI.B: a = 0.8, h = 0.5, C = 0.2,
k1 = 1, k2 = 20) on the quadratic map, from (-2, 1.5, 90 deg), with the
washout started steady (``--reading washout_init=rest`` for the other
reading). Values the sources do not give (motor no-load speed, time
constant) are assumptions and options.
"""

from __future__ import annotations

import math
from pathlib import Path

from sourceseek.cli._common import (
    add_force_option,
    check_plot_folder,
    emit_json,
    number,
    positive_int,
    positive_number,
    warn,
)
from sourceseek.core.errors import ParameterError, SourceseekError
from sourceseek.core.params import parse_set_assignments
from sourceseek.core.readings import Reading, parse_reading_assignments

NAME = "drive"
HELP = "the washout filter and the Nexus mecanum drive, and what they do to the ESC loop"
ORDER = 40

DEFAULT_OMEGA0 = (0.2, 0.4, 0.6, 1.5, 2.0, 3.0)


def add_arguments(p):
    """Options of ``sourceseek drive``."""
    p.add_argument("--omega0", nargs="+", type=positive_number, metavar="W",
                   default=list(DEFAULT_OMEGA0),
                   help="dither frequencies [rad/s] (default: 0.2 0.4 0.6 1.5 2 3)")
    p.add_argument("--params", default="esc_experiment", metavar="NAME",
                   help="ESC parameter set (default: esc_experiment, Sec. VI.B)")
    p.add_argument("--field", default="quadratic", metavar="NAME_OR_EXPR",
                   help="field with a known source (default: quadratic)")
    p.add_argument("--ic", nargs=3, type=number, default=[-2.0, 1.5, 90.0],
                   metavar=("Z1", "Z2", "THETA_DEG"),
                   help="initial position [m] and heading [deg] (default: -2 1.5 90)")
    p.add_argument("--T", type=positive_number, metavar="SECONDS",
                   help="horizon [s] (default: the parameter set's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an ESC parameter (k1, k2, a, h, C_z1, C_z2); repeatable")
    p.add_argument("--reading", action="append", default=[], metavar="KEY=VALUE",
                   help="reading of the text (default here: washout_init=steady); repeatable")
    p.add_argument("--wheel-speed-no-load", type=positive_number, metavar="RAD_S",
                   help="assumed wheel speed at full duty [rad/s] (default 13.25)")
    p.add_argument("--motor-time-constant", type=positive_number, metavar="SECONDS",
                   help="assumed motor lag [s] (default 0.02)")
    p.add_argument("--substeps", type=positive_int, default=10, metavar="N",
                   help="RK4 steps per 50 ms wheel-loop period (default 10)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--plot", metavar="DIR",
                   help="also write figures (PNG and PDF) into DIR (created if missing)")
    add_force_option(p)


def run(args) -> int:
    """Run the drive study."""
    from sourceseek.studies.drive import NexusDrive
    from sourceseek.studies.drive_loop import drive_study

    values = parse_set_assignments(args.set)
    if "omega0" in values:
        raise ParameterError("give the dither frequencies with --omega0, not --set omega0")
    reading = parse_reading_assignments(args.reading, base=Reading(washout_init="steady"))
    changes = {}
    if args.wheel_speed_no_load is not None:
        changes["wheel_speed_no_load"] = args.wheel_speed_no_load
    if args.motor_time_constant is not None:
        changes["motor_time_constant"] = args.motor_time_constant
    dv = NexusDrive(**changes)
    nyq = math.pi / dv.sample_time
    for w in args.omega0:
        if w >= nyq:
            raise ParameterError(f"--omega0 {w:g}: above the wheel loop's Nyquist frequency "
                                 f"pi/T_s = {nyq:g} rad/s")
    plot_dir = check_plot_folder(args.plot, _figure_paths, force=args.force)
    res = drive_study(args.omega0, params=args.params, field=args.field, ic=tuple(args.ic),
                      reading=reading, set_values=values, T=args.T, drive=dv,
                      substeps=args.substeps)
    out = res.to_dict()
    if plot_dir is not None:
        from sourceseek.report.sections.drive_study import plot_study

        try:
            plot_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SourceseekError(f"cannot create {plot_dir}: {exc.strerror}") from None
        plot_study(out, plot_dir, force=args.force)
    from sourceseek.api import warnings_for

    out["warnings"] = warnings_for("esc", args.field, params=args.params, set_values=values,
                                   reading=reading)
    for w in out["warnings"]:
        warn(w)
    for key, run_ in out["runs"].items():
        if "failure" in run_["ideal"]:
            warn(f"omega0 = {key}: the ideal ESC loop failed: {run_['ideal']['failure']}")
    if args.json:
        emit_json(out)
    else:
        _print(out)
    return 0


def _figure_paths(folder: Path) -> list[Path]:
    from sourceseek.report.sections.drive_study import FIGURES

    return [folder / f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")]


def _print(out) -> None:
    lim = out["limits"]
    print(f"ESC through the Nexus drive: {out['params']} on {out['field']}, ic {out['ic']}, "
          f"T = {out['T']:g} s, reading {out['reading']}")
    print(f"wheel speed limit (PID clamp) {lim['wheel_speed_limit']:.3g} rad/s, yaw-rate limit "
          f"{lim['yaw_rate_limit']:.3g} rad/s, wheel-loop bandwidth "
          f"{out['wheel_loop']['bandwidth_rad_s']:.3g} rad/s")
    cr = out["controllability_rank"]
    print(f"controllability rank at v0 = {cr['operating_point']['v0']:g} m/s: mecanum "
          f"{cr['mecanum']}, unicycle {cr['unicycle']}; at rest: mecanum "
          f"{cr['at_rest']['mecanum']}, unicycle {cr['at_rest']['unicycle']}"
          + (f" (law: {cr['law']})" if cr.get("law") else ""))
    ev = out["linearization_at_source"]["eigenvalues"]
    lin = out["linearization_at_source"]
    print(f"gradient law at the source: eigenvalues {ev} (computed under law "
          f"{lin.get('law')}, reading {lin.get('reading')}, params {lin.get('params')}, field "
          f"{lin.get('field')}, not the header's ESC law and reading)")
    print(f"{'omega0':>7} {'washout':>16} {'wheel loop':>17} {'peak w_cmd':>11} "
          f"{'T_s ideal':>10} {'T_s drive':>10} {'converges':>10}")
    for key in out["washout"]:
        wo, wl = out["washout"][key], out["wheel_loop"]["at_omega0"][key]
        r = out["runs"][key]
        pk = out["wheel_speed_peak"][key]
        ts_i = r["ideal"].get("T_s_first_entry", float("nan"))
        ts_d = r["through_drive"]["T_s_first_entry"]
        print(f"{key:>7} {wo['gain']:7.3f} {wo['phase_deg']:+7.1f}d {wl['gain']:7.3f} "
              f"{wl['phase_deg']:+7.1f}d {pk if pk is not None else float('nan'):11.3g} "
              f"{ts_i:10.4g} {ts_d:10.4g} {str(out['converges_through_drive'][key]):>10}")
