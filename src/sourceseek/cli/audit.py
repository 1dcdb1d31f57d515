"""Test every claim of the paper and print the verdicts.

Each claim of the paper (Propositions 1 and 2, the hypotheses they need, the
gain and dither-frequency effects, the running times of the captions, the ESC
simulations, ...) is tested by the computation the audit names, under every
reading of the text the model exposes. A verdict is ``confirmed`` (holds as
written), ``holds only under reading ...`` (the reading that reproduces the
paper), ``refuted`` or ``not testable here``. ``--json`` prints a list of
objects with the keys ``id``, ``claim``, ``section``, ``verdict``, ``reading``
and ``evidence`` (numbers with units). The exit status is 0 whatever the
verdicts, 2 on bad input.
"""

from __future__ import annotations

import sys

from sourceseek.cli._common import emit_json, warn
from sourceseek.core.params import parse_set_assignments

NAME = "audit"
HELP = "test every claim of the paper under every reading and print the verdicts"
ORDER = 70


def add_arguments(p):
    """Options of ``sourceseek audit``."""
    from sourceseek.numeric.sweep import add_scheduler_option
    from sourceseek.studies.audit import claim_ids

    add_scheduler_option(p)
    p.add_argument("--json", action="store_true",
                   help="print the verdicts as JSON (id, claim, section, verdict, reading, "
                        "evidence)")
    p.add_argument("--claim", action="append", default=[], metavar="ID",
                   help=f"only this claim (repeatable; known: {', '.join(claim_ids())})")
    p.add_argument("--quick", action="store_true",
                   help="reduced runs (fewer initial conditions and omega0, shorter horizons)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a parameter in every parameter set the claims use "
                        "(k1, k2, a, h, C_z1, C_z2, omega0, ...); repeatable")


def run(args) -> int:
    """Run the audit and print it."""
    from sourceseek.studies.audit import get_claim, run_audit
    from sourceseek.studies.sec5 import use_scheduler

    use_scheduler(args.scheduler)
    for cid in args.claim:
        get_claim(cid)  # bad input: one line, exit 2, before any computation
    values = parse_set_assignments(args.set)
    if values:
        from sourceseek.core.params import LAW_PARAMETERS, get_parameter_set

        for name in ("grad_quadratic_b", "esc_quadratic"):
            ps = get_parameter_set(name)
            keys = {k: v for k, v in values.items() if k in LAW_PARAMETERS[ps.law]}
            for w in ps.with_values(**keys).warnings():
                warn(f"{w} (every claim is run with --set {', '.join(args.set)})")

    def progress(res) -> None:
        if not args.json:
            print(f"{res.id:<44} {res.verdict}  [holds under: {res.reading}]  "
                  f"({res.elapsed_s:.1f} s)")
            sys.stdout.flush()

    results = run_audit(quick=args.quick, claims=args.claim or None, set_values=values,
                        progress=progress)
    if args.json:
        emit_json([r.to_dict() for r in results])
    return 0
