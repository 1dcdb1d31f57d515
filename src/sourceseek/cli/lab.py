"""Simulate the lab: the four airflow sensors in the fitted fan field, Monte Carlo.

The projected gradient law on the four-sensor estimate (``--law gradient``) or
the ESC law on the magnitude from the two sensors that remain (``--law esc``,
the partial-failure case of Sec. VI.B), from random initial positions (uniform
in area on an annulus about the fan, heading uniform), for each omega0. Printed:
the fan field's critical circles, and per omega0 (or law) the settling times
T_s (time to reach 20% of the initial distance to the fan) and final
distances. The same --seed gives the same numbers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sourceseek.cli._common import (
    add_force_option,
    add_model_options,
    check_plot_folder,
    emit_json,
    model_options,
    number,
    positive_int,
    positive_number,
    warn,
)
from sourceseek.core.errors import ParameterError, SourceseekError
from sourceseek.core.params import FIELD_PARAMETERS

NAME = "lab"
HELP = "simulate the sensor-driven laws in the lab's fan field (Monte Carlo, T_s)"
ORDER = 60


def _seed(text: str) -> int:
    s = text.strip()
    if not s.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not a non-negative integer")
    return int(s)


def add_arguments(p):
    """Options of ``sourceseek lab``."""
    p.add_argument("--law", choices=["gradient", "esc"], default="esc",
                   help="control law (default esc, as Fig. box_exp)")
    p.add_argument("--omega0", nargs="+", type=positive_number, metavar="W",
                   help="ESC dither frequencies [rad/s] (default the experiment's 0.2 0.4 0.6 1.5)")
    p.add_argument("--runs", type=positive_int, default=20, metavar="N",
                   help="runs per omega0 (or for the gradient law), default 20")
    p.add_argument("--seed", type=_seed, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--T", type=positive_number, metavar="SECONDS",
                   help="horizon [s] (default 100 gradient, 300 esc)")
    p.add_argument("--region", nargs=2, type=number, metavar=("D_LO", "D_HI"),
                   help="annulus of initial distances to the fan [m] (default 2.5 5)")
    p.add_argument("--ideal-sensors", action="store_true",
                   help="switch off noise, hysteresis, nonlinearity and quantization")
    p.add_argument("--sign-relation", choices=["against", "along"],
                   help="gradient law: grad J along the upwind direction (against the airflow, "
                        "default) or along the airflow")
    p.add_argument("--magnitude", choices=["abs", "signed"],
                   help="gradient law: Delta J as |dirty derivative| (default) or signed")
    p.add_argument("--u-max", type=positive_number, metavar="M_PER_S",
                   help="actuator limit on |u| (default none, the law as printed)")
    p.add_argument("--omega-max", type=positive_number, metavar="RAD_PER_S",
                   help="actuator limit on |omega| (default none)")
    add_model_options(p, params=False)
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--plot", metavar="DIR",
                   help="write lab_boxplot.png/.pdf and lab_trajectories.png/.pdf into DIR")
    add_force_option(p)


def run(args) -> int:
    """Run the Monte Carlo study."""
    from sourceseek.numeric.sensors import SensorConfig
    from sourceseek.studies.lab import EXPERIMENT_OMEGA0, Region, monte_carlo

    values, reading = model_options(args)
    if "omega0" in values:
        raise ParameterError("give omega0 with --omega0, not --set")
    field_keys = [k for k in values if k in FIELD_PARAMETERS]
    if field_keys:
        raise ParameterError(f"--set {field_keys[0]}: the lab field is the fitted fan field")
    if args.law == "gradient" and args.omega0:
        raise ParameterError("--omega0 applies to --law esc only")
    # the sign relation and the magnitude are readings of the gradient law's estimate
    for opt, val in (("--sign-relation", args.sign_relation), ("--magnitude", args.magnitude)):
        if args.law == "esc" and val is not None:
            raise ParameterError(f"{opt} applies to --law gradient only (the ESC law uses the "
                                 "measured magnitude, not the gradient estimate)")
    plot_dir = check_plot_folder(args.plot, _figure_paths, force=args.force,
                                 parent_must_exist=True)
    region = Region(*args.region) if args.region else Region()
    base = SensorConfig.ideal() if args.ideal_sensors else SensorConfig()
    cfg = base.updated(sign_relation=args.sign_relation or "against",
                       magnitude=args.magnitude or "abs")
    omega0s = tuple(args.omega0) if args.omega0 else EXPERIMENT_OMEGA0
    res = monte_carlo(args.law, omega0s=omega0s, runs=args.runs, seed=args.seed, T=args.T,
                      region=region, sensors=cfg, params=values, reading=reading,
                      u_max=args.u_max, omega_max=args.omega_max)
    from sourceseek.api import warnings_for

    warnings = warnings_for(args.law, "fan", set_values=values, reading=reading)
    for w in warnings:
        warn(w)
    if plot_dir is not None:
        _plot(res, plot_dir, force=args.force)
    if args.json:
        emit_json({**res.to_dict(), "warnings": warnings})
        return 0
    _print(res)
    return 0


def _print(res) -> None:
    import numpy as np

    d = res.to_dict()
    print(f"{res.law} law on the fan field, sensors {'ideal' if not res.sensors.noise else 'noisy'}"
          f", seed {res.seed}, reading {d['reading']}")
    print("fan field critical circles: " + ", ".join(
        f"d = {c['d']:.4f} m ({c['kind']})" for c in d["field_critical_radii"]))
    print(f"initial positions: {res.region.describe()}; horizon {res.T:g} s")
    for key, r in res.runs.items():
        ts = np.asarray(r["Ts"], dtype=float)
        fd = np.asarray(r["final_distance"], dtype=float)
        ok = np.isfinite(ts)
        med = f"{np.median(ts[ok]):.3g} s" if ok.any() else "n/a"
        print(f"{key}: {len(ts)} runs, T_s reached {int(ok.sum())}, median T_s {med}, "
              f"median final distance {np.median(fd):.3g} m, "
              f"reached the fan {r['status'].count('reached_fan')}, "
              f"median max speed {np.median(r['speed_max']):.3g} m/s")


#: The figures ``--plot DIR`` writes, by name, and the function that draws each.
_FIGURES = ("lab_boxplot", "lab_trajectories")


def _figure_paths(folder: Path) -> list[Path]:
    return [folder / f"{name}.{ext}" for name in _FIGURES for ext in ("png", "pdf")]


def _plot(res, folder: Path, *, force: bool = False) -> None:
    from sourceseek.report.figsave import write_figure
    from sourceseek.studies.lab import figure_boxplots, figure_trajectories

    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise SourceseekError(f"cannot create {folder}: {exc.strerror}") from None
    for name, make in zip(_FIGURES, (figure_boxplots, figure_trajectories), strict=True):
        write_figure(make(res), *(folder / f"{name}.{ext}" for ext in ("png", "pdf")),
                     force=force)
