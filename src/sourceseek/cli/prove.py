"""Run an executable proof of the paper and report each step.

Exit status 0 only when every step was verified, 1 when a step failed.
"""

from __future__ import annotations

from sourceseek.cli._common import emit_json
from sourceseek.core.readings import parse_reading_assignments

NAME = "prove"
HELP = "run an executable proof: Proposition 1 or 2, or an averaged model's"
ORDER = 10


def add_arguments(p):
    """Options of ``sourceseek prove``."""
    from sourceseek.proofs import PROOFS

    p.add_argument("proposition", choices=list(PROOFS),
                   help="which proposition (prop1, prop2) or averaged model (locked2: the "
                        "second-order phase-locked model; unlocked: k2 a < 1; dither_a: the "
                        "dither-amplitude-a reading)")
    p.add_argument("--json", action="store_true", help="print the steps as JSON")
    p.add_argument("--reading", action="append", default=[], metavar="KEY=VALUE",
                   help="prove under another reading, e.g. grad_perp=plus90")


def run(args) -> int:
    """Run the proof; print its steps."""
    from sourceseek.api import prove

    proof = prove(args.proposition, parse_reading_assignments(args.reading))
    if args.json:
        emit_json(proof.to_dict())
    else:
        print(proof.title)
        for s in proof.steps:
            label = f" [{s.label}]" if s.label else ""
            print(f"  {s.status:>10}  {s.id}{label}: {s.title}")
            if s.status == "failed":
                print(f"              {s.detail}")
        for sid, finding in proof.findings:
            print(f"  finding ({sid}): {finding}")
        print("all steps verified" if proof.verified else "NOT all steps verified")
    return 0 if proof.verified else 1
