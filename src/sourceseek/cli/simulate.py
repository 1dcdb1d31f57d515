"""Simulate one closed loop of the paper and print the trajectory.

The defaults are the paper's: for ``--law esc`` on the quadratic map, the
parameter set of Sec. V (a = 0.2, h = 3, C_z1 = C_z2 = 0.5, omega0 = 10,
k1 = 1, k2 = 20). The output has exactly N evenly spaced samples from 0 to T.
The default integrator is the compiled DOP853 (``--method``); every run
reports a global error estimate (a second run with tolerances 100 times
tighter, on the second core) unless ``--no-error-estimate``, and warns when it
exceeds the tolerance.
"""

from __future__ import annotations

import io
from typing import cast

from sourceseek.cli._common import (
    add_force_option,
    add_model_options,
    check_plot_file,
    emit_json,
    model_options,
    number,
    positive_int,
    positive_number,
    warn,
)

NAME = "simulate"
HELP = "simulate the gradient or ESC closed loop from an initial condition"
ORDER = 20


def add_arguments(p):
    """Options of ``sourceseek simulate``."""
    from sourceseek.numeric.simulate import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, METHODS

    p.add_argument("--law", choices=["gradient", "esc"], default="esc", help="control law")
    p.add_argument("--field", default="quadratic", metavar="NAME_OR_EXPR",
                   help="a field of the paper (quadratic, quadratic_general, cubic_valley, "
                        "parabolic_valley, fan) or an expression in z1, z2")
    p.add_argument("--ic", nargs=3, type=number, required=True, metavar=("Z1", "Z2", "THETA_DEG"),
                   help="initial position [m] and heading [degrees]")
    add_model_options(p)
    p.add_argument("--T", type=positive_number, metavar="SECONDS",
                   help="horizon [s] (default: the parameter set's)")
    p.add_argument("--samples", type=positive_int, default=2000, metavar="N",
                   help="number of evenly spaced samples from 0 to T (default 2000, >= 2)")
    p.add_argument("--method", choices=list(METHODS), default=DEFAULT_METHOD,
                   help="integrator: dop853 (compiled adaptive, default), rk4-fixed (compiled, "
                        "step doubling), cvodes (CasADi/SUNDIALS), rk4 (the same RK4, 8 steps "
                        "per sample, no error control)")
    p.add_argument("--rtol", type=positive_number, default=DEFAULT_RTOL,
                   help=f"relative tolerance (default {DEFAULT_RTOL:g})")
    p.add_argument("--atol", type=positive_number, default=DEFAULT_ATOL,
                   help=f"absolute tolerance (default {DEFAULT_ATOL:g})")
    p.add_argument("--allow-inaccurate", action="store_true",
                   help="keep a fixed-step result (rk4, rk4-fixed) whose estimated error shows "
                        "in the output (default: exit 3 with the estimate); the JSON's accuracy "
                        "says so either way")
    p.add_argument("--no-error-estimate", dest="error_estimate", action="store_false",
                   help="skip the global error estimate (a second, tighter run)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print the trajectory as JSON")
    out.add_argument("--csv", action="store_true", help="print the trajectory as CSV")
    p.add_argument("--plot", metavar="FILE", help="also save a plot of the path (PNG or PDF)")
    add_force_option(p)


def run(args) -> int:
    """Run the simulation."""
    from sourceseek.api import resolve_setup
    from sourceseek.core.errors import IntegrationError
    from sourceseek.numeric.simulate import FIXED_STEP_METHODS, integrate

    values, reading = model_options(args)
    if args.samples < 2:
        from sourceseek.core.errors import ParameterError

        raise ParameterError("--samples must be at least 2")
    check_plot_file(args.plot, force=args.force)
    setup = resolve_setup(args.law, args.field, params=args.params, set_values=values,
                          reading=reading)
    horizon = setup.params.T if args.T is None else args.T
    tr = integrate(setup.compiled, tuple(args.ic), setup.params.values, horizon,
                   samples=args.samples, method=args.method, rtol=args.rtol, atol=args.atol,
                   warnings=setup.warnings, error_estimate=args.error_estimate)
    for w in tr.warnings:
        warn(w)
    acc = tr.accuracy()
    if acc["status"] == "inaccurate":  # warn only when the error shows in the output
        est = cast("float | None", tr.solver.get("error_estimate"))
        what = (f"estimated position error {acc['error_estimate_position_m']:.2g} m at an "
                f"output scale of {acc['output_scale_m']:.3g} m"
                + (f" ({est:.3g} times the tolerance)" if est is not None else ""))
        if args.method in FIXED_STEP_METHODS and not args.allow_inaccurate:
            raise IntegrationError(
                f"--method {args.method}: the result is not accurate: {what}; rerun with "
                "--method dop853, or pass --allow-inaccurate to keep it", cause="inaccurate")
        warn(f"{what}: the tolerances bound each step, not the accumulated error")
    if args.plot:
        _plot(tr, args.plot, force=args.force)
    if args.json:
        emit_json(tr.to_dict())
    elif args.csv:
        buf = io.StringIO()
        buf.write(",".join(["t", *tr.state_names]) + "\n")
        for i in range(len(tr.t)):
            buf.write(",".join(repr(float(v)) for v in (tr.t[i], *tr.x[i])) + "\n")
        print(buf.getvalue(), end="")
    else:
        z = tr.x[-1]
        print(f"{tr.law} law on {tr.field}, reading {dict(tr.reading)}")
        print(f"t = {tr.t[-1]:g} s: z1 = {z[0]:.6g}, z2 = {z[1]:.6g}, theta = {z[2]:.6g} rad")
        print(f"solver: {dict(tr.solver)}")
    return 0


def _plot(tr, path: str, *, force: bool = False) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 5))
    ax = fig.subplots()
    ax.plot(tr.z1, tr.z2, lw=0.8)
    ax.plot(tr.z1[0], tr.z2[0], "o", label="start")
    ax.plot(tr.z1[-1], tr.z2[-1], "s", label="end")
    ax.set_xlabel("z1 [m]")
    ax.set_ylabel("z2 [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{tr.law} law on {tr.field}")
    ax.legend()
    from sourceseek.report.figsave import write_figure

    write_figure(fig, path, force=force)
