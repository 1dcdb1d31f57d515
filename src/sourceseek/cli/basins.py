"""Basins of attraction: which starts converge, escape, or stay undecided at T.

A map is a grid over the distance to the source and the heading relative to
the direction of the source, at one bearing of the start seen from the
source (default: the bearing of the first start of Sec. V, (-7, 6)), for each
omega0 and reading. Each start is integrated by the compiled DOP853 and
classified by stated definitions (converged: within ``--converge-radius`` of
the source over the final window; escaped: beyond ``--escape-radius`` or
stopped by the integrator there; undecided otherwise); the boundary is
bisected along the rays to ``--boundary-tol`` metres. ``--ic`` adds given
starts, classified on every map's settings.
"""

from __future__ import annotations

from typing import Any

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
from sourceseek.core.errors import ParameterError

NAME = "basins"
HELP = "basins of attraction of the ESC loop (or the gradient law) over distance and heading"
ORDER = 45

#: The reading keys whose both values can be mapped with --vary.
VARY_KEYS = ("washout_init", "dither_amplitude")


def add_arguments(p):
    """Options of ``sourceseek basins``."""
    from sourceseek.numeric.sweep import add_scheduler_option

    p.add_argument("--law", choices=("esc", "gradient"), default="esc",
                   help="control law (default esc; gradient: the control)")
    p.add_argument("--field", default="quadratic", metavar="NAME_OR_EXPR",
                   help="potential with a known source (default: the quadratic map of Sec. V)")
    add_model_options(p)
    p.add_argument("--vary", action="append", default=[], choices=VARY_KEYS,
                   help="map both values of this reading key (washout_init, dither_amplitude); "
                        "repeatable")
    p.add_argument("--omega0", nargs="+", type=positive_number, metavar="W",
                   help="dither frequencies [rad/s], one map each (default: the parameter "
                        "set's, 10 for Sec. V)")
    p.add_argument("--eta0-fraction", nargs="+", type=number, metavar="S",
                   help="maps with eta(0) = S J(z(0)) (0: rest, 1: steady; in-process only); "
                        "default: as the reading's washout_init")
    p.add_argument("--resolution", type=positive_int, default=41, metavar="N",
                   help="grid points per axis, distance and heading (default 41)")
    p.add_argument("--distance", nargs=2, type=positive_number, default=[0.5, 12.0],
                   metavar=("DMIN", "DMAX"), help="distances to the source [m] (default 0.5 12)")
    p.add_argument("--bearing", type=number, metavar="DEG",
                   help="direction from the source to the starts [deg] (default: that of "
                        "(-7, 6), 139.4)")
    p.add_argument("--ic", nargs=3, type=number, action="append", default=[],
                   metavar=("Z1", "Z2", "THETA_DEG"),
                   help="a given start, classified like the grid's; repeatable")
    p.add_argument("--T", type=positive_number, metavar="SECONDS",
                   help="horizon [s] (default: the parameter set's)")
    p.add_argument("--converge-radius", type=positive_number, default=1.0, metavar="M",
                   help="converged: within this distance of the source over the final window "
                        "(default 1 m)")
    p.add_argument("--window", type=positive_number, metavar="SECONDS",
                   help="the final window's length (default T/5)")
    p.add_argument("--escape-radius", type=positive_number, default=100.0, metavar="M",
                   help="escaped: beyond this distance (default 100 m)")
    p.add_argument("--boundary-tol", type=positive_number, default=0.02, metavar="M",
                   help="bisection tolerance along the rays [m] (default 0.02)")
    p.add_argument("--no-refine", action="store_true", help="no boundary refinement")
    p.add_argument("--json", action="store_true",
                   help="print every member and the fractions converged as JSON")
    p.add_argument("--plot", metavar="FILE", help="save the maps (.png, .pdf or .svg)")
    add_force_option(p)
    add_scheduler_option(p)


def _readings(base, vary):
    out = [base]
    for key in vary:
        from sourceseek.core.readings import READING_OPTIONS

        nxt = []
        for r in out:
            for v in READING_OPTIONS[key]:
                nxt.append(r.updated(**{key: v}))
        out = nxt
    return out


def run(args) -> int:
    """Run the study."""
    from sourceseek.studies.basins import DEFAULT_BEARING_DEG, basins_study

    values, reading = model_options(args)
    if "omega0" in values:
        raise ParameterError("use --omega0 W ... for the dither frequencies, not --set omega0")
    if args.vary and len(set(args.vary)) != len(args.vary):
        raise ParameterError("--vary: a key given twice")
    if args.law == "gradient" and (args.omega0 or args.eta0_fraction or args.vary):
        raise ParameterError("--omega0, --eta0-fraction and --vary apply to the ESC law only")
    check_plot_file(args.plot, force=args.force)
    res = basins_study(
        args.law, args.field, omega0=args.omega0,
        readings=_readings(reading, args.vary),
        eta0_fractions=args.eta0_fraction or [None], params=args.params, set_values=values,
        resolution=args.resolution, distance_range=tuple(args.distance),
        bearing_deg=DEFAULT_BEARING_DEG if args.bearing is None else args.bearing,
        ics=[tuple(ic) for ic in args.ic], T=args.T, converge_radius=args.converge_radius,
        window=args.window, escape_radius=args.escape_radius,
        boundary_tol=args.boundary_tol, refine=not args.no_refine, scheduler=args.scheduler)
    for n in res.notes[1:]:
        warn(n)
    if args.plot:
        from sourceseek.report.figsave import write_figure
        from sourceseek.report.sections.basins import basins_figure

        write_figure(basins_figure(res), args.plot, force=args.force)
    if args.json:
        emit_json(res.to_dict())
        return 0
    # the JSON-ready form: values of several kinds (lists, dicts, numbers), like json.loads'
    d: dict[str, Any] = res.to_dict()
    print(f"law {res.law}, field {res.field}, source {tuple(d['source'])}")
    print("definitions: " + res.definitions.describe())
    print("early stopping: " + res.notes[0])
    for m, md in zip(res.maps, d["maps"], strict=True):
        c = md["counts"]
        br = md["boundary_resolution"]
        print(f"\nmap {m.label()}: {len(m.distances)} x {len(m.headings)} starts at bearing "
              f"{m.bearing_deg:.2f} deg, d in [{m.distances[0]:g}, {m.distances[-1]:g}] m")
        print(f"  converged {c['converged']}, escaped {c['escaped']}, undecided "
              f"{c['undecided']}; fraction converged {m.fraction_converged:.3f}")
        res_txt = ("boundary resolution: " + f"{br['along_rays_m']:g} m along the rays "
                   f"(bisection), {br['across_rays_deg']:g} deg across them")
        print("  " + res_txt)
        for sides in ("converged|escaped", "undecided|escaped"):
            b = [x for x in m.boundary if x["status"] == "resolved" and x["sides"] == sides]
            if not b:
                continue
            ds = sorted(0.5 * (x["d_not_escaped"] + x["d_escaped"]) for x in b)
            line = (f"  boundary {sides} on {len(b)} of {len(m.headings)} rays: d from "
                    f"{ds[0]:.3f} to {ds[-1]:.3f} m")
            if "q0" in b[0]:
                qs = sorted(x["q0"] for x in b)
                line += f"; q0 = C|Delta(0)|/A there from {qs[0]:.3g} to {qs[-1]:.3g}"
            print(line)
        if not any(x["status"] == "resolved" for x in m.boundary):
            print("  no resolved bracket of the escaped region along any ray")
        print("  fraction converged by distance: "
              + " ".join(f"{x:.2f}" for x in m.fraction_by_distance()))
    print("\nfraction converged per omega0 (pooled over the maps): "
          + ", ".join(f"{k}: {v:.3f}" for k, v in d["fraction_converged"].items()))
    for r in d["ics"]:
        where = ""
        cell = r.get("map_cell")
        if cell and cell.get("inside_map"):
            where = (" (its grid cell: all escaped)" if cell["all_escaped"] else
                     " (its grid cell: all converged)" if cell["all_converged"] else
                     f" (its grid cell: {', '.join(cell['corners'])})")
        print(f"start ({r['z1']:g}, {r['z2']:g}, {r['theta_deg']:g} deg) on map {r['label']}: "
              f"{r['outcome']} at t = {r['t_end']:.4g} s{where}"
              + (f"; {r['cause']}" if r["cause"] else ""))
    for w, cert in d["certificates"].items():
        print(f"averaged model at omega0 = {w}: {cert['status']}: {cert['detail']}")
        if cert.get("whole_plane_detail"):
            print(f"  whole plane: {cert['whole_plane_detail']}")
    return 0
