"""Certify the hypotheses and the Lyapunov/LaSalle claims of the propositions for a field.

Checks dV/dt <= 0 (Proposition 1 loop, every heading), the LaSalle step (only
the maximizers can hold <grad J, v> = 0 for all time), strict concavity (by
its definition; "Hessian negative definite" is one sufficient test, also
reported on its own as hessian_negative_definite), radial unboundedness of
-J, a unique critical point, and the quadratic form of Proposition 2
(eq:quadratic_J).

Verdicts: holds = proved; fails = refuted by a witness that refutes the claim
itself (exact, or confirmed in 256-bit interval arithmetic); undecided =
neither, and the detail says what is missing; no_violation_found (--method
grid) = no counterexample on a grid, evidence only, never a proof. Each
check names the test that decided it.

Scope: without --region each claim is answered as the propositions state
it, over the whole plane (for the fan: its whole active area d >= 0.5 m) and
every heading ("scope": "global"); the default box [-5, 5] x [-5, 5] is only
the inner part of the proof, combined with exact algebra (polynomial fields)
or a compactified proof outside the box (s = 1/|z|). With --region, or with
--method grid, the verdicts are about that box only ("scope": "region") and
are printed "holds on [box]". The exit status is 0 whatever the verdicts, 2
on bad input. Region endpoints given in decimal are rounded outward to
binary floats, so the certified box contains the one given.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any, cast

from sourceseek.cli._common import emit_json, number, positive_int
from sourceseek.core.readings import parse_reading_assignments

#: Defaults of the two methods' budgets (each option applies to its method only).
DEFAULT_MAX_BOXES = 20000
DEFAULT_GRID_POINTS = 101

NAME = "check"
HELP = ("certify V-dot <= 0, the LaSalle conditions and the propositions' hypotheses for a field "
        "(over the whole plane unless --region is given)")
ORDER = 30


def _decimal(text: str) -> Fraction:
    """Argparse type: a finite decimal number, kept exact."""
    number(text)  # validates (finite, decimal)
    return Fraction(text.strip())


def _outward(lo: Fraction, hi: Fraction) -> tuple[float, float]:
    a, b = float(lo), float(hi)
    if Fraction(a) > lo:
        a = math.nextafter(a, -math.inf)
    if Fraction(b) < hi:
        b = math.nextafter(b, math.inf)
    return a, b


def add_arguments(p):
    """Options of ``sourceseek check``."""
    from sourceseek.numeric.certify import METHODS

    p.add_argument("--field", required=True, metavar="NAME_OR_EXPR",
                   help="a field of the paper (quadratic, quadratic_general, cubic_valley, "
                        "parabolic_valley, fan) or an expression in z1, z2")
    p.add_argument("--region", nargs=4, type=_decimal, metavar=("Z1MIN", "Z1MAX", "Z2MIN", "Z2MAX"),
                   help="answer on this box only (scope region; the fan's disk d < 0.5 m is "
                        "always excluded); without it every claim is answered over the whole "
                        "plane (scope global)")
    p.add_argument("--method", choices=list(METHODS), default="interval",
                   help="interval (proves or refutes; default) or grid (only refutes)")
    p.add_argument("--max-boxes", type=positive_int, metavar="N",
                   help=f"interval budget per check, for --method interval (default "
                        f"{DEFAULT_MAX_BOXES})")
    p.add_argument("--grid-points", type=positive_int, metavar="N",
                   help=f"grid points per axis, for --method grid (default {DEFAULT_GRID_POINTS})")
    p.add_argument("--reading", action="append", default=[], metavar="KEY=VALUE",
                   help="a reading of the text (grad_perp=minus90|plus90 changes the sign of "
                        "rho in the LaSalle step, not the verdicts)")
    p.add_argument("--json", action="store_true", help="print the verdicts as JSON")


def run(args) -> int:
    """Run the checks and print them."""
    from sourceseek.core.errors import ParameterError
    from sourceseek.numeric.certify import CLAIMS
    from sourceseek.studies.claims import check_field, make_region
    from sourceseek.symbolic.fields import get_field

    fld = get_field(args.field)
    region = None
    if args.region is not None:
        r = args.region
        if not r[0] < r[1] or not r[2] < r[3]:
            raise ParameterError("region: need Z1MIN < Z1MAX and Z2MIN < Z2MAX")
        region = make_region(fld, (*_outward(r[0], r[1]), *_outward(r[2], r[3])))
    # an option that the chosen method does not use is refused, never dropped
    if args.method == "interval" and args.grid_points is not None:
        raise ParameterError("--grid-points applies to --method grid only")
    if args.method == "grid" and args.max_boxes is not None:
        raise ParameterError("--max-boxes applies to --method interval only")
    grid_points = DEFAULT_GRID_POINTS if args.grid_points is None else args.grid_points
    if grid_points < 3:
        raise ParameterError("--grid-points must be at least 3")
    # sized before any work: each check evaluates its expressions on the grid (the LaSalle
    # and critical-point checks on a grid twice as fine), or on up to --max-boxes boxes
    from sourceseek.core.limits import check_work

    n_checks = 8
    if args.method == "grid":
        check_work(f"--grid-points {grid_points}", steps=n_checks * (2 * grid_points) ** 2,
                   values=(2 * grid_points) ** 2 * 4, unit="evaluations")
    elif args.max_boxes is not None:
        check_work(f"--max-boxes {args.max_boxes}", steps=n_checks * args.max_boxes * 100,
                   unit="evaluations")
    res = check_field(fld, region, args.method,
                      max_boxes=DEFAULT_MAX_BOXES if args.max_boxes is None else args.max_boxes,
                      grid_n=grid_points, reading=parse_reading_assignments(args.reading))
    d = res.to_dict()
    if args.json:
        emit_json(d)
        return 0
    print(f"field {d['field']}: J = {d['expression']}")
    if res.scope == "global":
        print(f"scope global: {d.get('scope_detail', 'the whole plane')}, every heading "
              f"(inner box of the proof {res.region.describe()}), method {res.method}")
    else:
        print(f"scope region: {res.region.describe()} only, method {res.method}")
    box = res.region.describe()
    checks = cast(dict[str, dict[str, Any]], d["checks"])  # CheckResult.to_dict() per claim
    for name, c in checks.items():
        tag = "" if name in CLAIMS else "  (Prop. 2)" if name in (
            "quadratic_hypothesis", "averaged_vdot_nonpositive") else ""
        margin = "" if c["margin"] is None else f"  margin {c['margin']:.6g}"
        status = c["status"] if c.get("scope") == "global" else f"{c['status']} on {box}"
        test = f"  (test: {c['decided_by']})" if c.get("decided_by") not in (None, "none") else ""
        print(f"  {status:>18}  {name}{tag}{margin}{test}")
        print(f"                      {c['detail']}")
        if c["witness"] is not None:
            w = c["witness"]
            coords = ", ".join(f"{k} = {w[k]:.6g}" for k in ("z1", "z2", "theta", "t", "phi")
                               if isinstance(w.get(k), (int, float)))
            print(f"                      witness: {coords}")
    print(f"({res.time_s:.2f} s)")
    return 0

