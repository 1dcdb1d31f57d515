"""Compare this paper's laws with the peer source-seeking laws, fairly.

Every law (ESC and gradient of the paper; Zhang et al. 2007, Cochran and Krstic
2009 as the issue states it, the Newton seeker of Todorovski and Krstic 2023) is
tuned by one random search with the same budget, under the Nexus wheel-speed
limit and the 2 rad/s dither limit, and measured on the same starts of each
field: median and spread of T_s, basin fraction, residual oscillation radius,
path length, peak wheel speed, and (fan field) the lab's sensor noise.
"""

from __future__ import annotations

from sourceseek.cli._common import add_model_options, emit_json, model_options, positive_int

NAME = "compare"
HELP = "fair comparison with the peer source-seeking laws (Zhang 2007, Cochran 2009, Newton)"
ORDER = 75

_FIELDS = ("quadratic", "parabolic_valley", "cubic_valley", "fan")
_LAWS = ("esc", "gradient", "zhang2007", "cochran2009", "newton2023")


def add_arguments(p):
    """Options of ``sourceseek compare``."""
    p.add_argument("--field", action="append", choices=_FIELDS, metavar="NAME",
                   help=f"a field ({', '.join(_FIELDS)}); repeatable (default: all four)")
    p.add_argument("--law", action="append", choices=_LAWS, metavar="LAW",
                   help=f"a law ({', '.join(_LAWS)}); repeatable (default: all five)")
    p.add_argument("--quick", action="store_true",
                   help="the small variant (budget 4, 3 tuning and 6 evaluation starts, 100 s)")
    p.add_argument("--budget", type=positive_int, metavar="N",
                   help="candidates per law and field (default 48, quick 4)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--no-noise", action="store_true",
                   help="skip the runs through the lab's sensor chain (fan field)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    add_model_options(p, params=False)


def run(args) -> int:
    """Run the comparison."""
    from sourceseek.core.errors import ParameterError
    from sourceseek.studies.compare import compare_laws

    values, reading = model_options(args)
    if values:
        raise ParameterError("sourceseek compare tunes every gain itself; --set is not accepted")
    res = compare_laws(tuple(dict.fromkeys(args.field)) if args.field else _FIELDS,
                       tuple(dict.fromkeys(args.law)) if args.law else _LAWS,
                       quick=args.quick, budget=args.budget, seed=args.seed,
                       noise=not args.no_noise,
                       reading=reading if args.reading else None)
    if args.json:
        emit_json(res.to_dict())
        return 0

    def f(x, fmt=".3g"):
        return "-" if x is None else format(x, fmt)

    print(f"tuning: {res.procedure['tuning']}; budget {res.procedure['budget']} per law and "
          f"field; wheel-speed limit {res.procedure['wheel_speed_limit']:.3g} rad/s; dither "
          f"<= {res.procedure['dither_limit']:g} rad/s; T = {res.procedure['horizon_s']:g} s")
    print(f"{'field':<17}{'law':<12}{'adm':>4}{'T_s med':>9}{'basin':>7}{'resid':>8}"
          f"{'path':>7}{'wheel':>7}{'noisy basin':>12}")
    for r in res.results:
        nb = None if r.noise is None else r.noise["basin_fraction"]
        print(f"{r.field:<17}{r.law:<12}{r.admissible:>4}{f(r.median_ts):>9}"
              f"{f(r.basin_fraction, '.2f'):>7}{f(r.residual_radius):>8}{f(r.path_length):>7}"
              f"{f(r.peak_wheel_speed):>7}{f(nb, '.2f'):>12}")
    for v in res.verdicts:
        line = f"{v['field']}, {v['metric']}: best {', '.join(v['best'])} ({v['best_value']:.3g})"
        for law, w in v["against_peers"].items():
            if w is not None:
                line += f"; {law}: {w['outcome']} against {', '.join(w['best_peer'])}"
        print(line)
    return 0
