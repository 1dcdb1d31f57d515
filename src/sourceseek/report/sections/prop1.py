"""The report section of Proposition 1: the executable proof, step by step.

The proof is given under the paper's reading and checked under the other reading of grad_perp.

The proof itself is built by :mod:`sourceseek.proofs.prop1_gradient_ascent`.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from sourceseek.core.readings import Reading
from sourceseek.proofs.prop1_gradient_ascent import build_proof
from sourceseek.report.build import Section, proof_blocks, proof_witnesses
from sourceseek.report.document import Para

REPORT_SECTION = {"id": "prop1", "title": "Proposition 1: executable proof", "order": 20}


def report_section(ctx):
    """The report section: the proof under the paper's reading, step by step."""
    proof = build_proof()
    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    sec.blocks = proof_blocks(proof, sec.id)
    alt = build_proof(Reading(grad_perp="plus90"))

    failed = [s.id for s in alt.steps if not s.ok]
    sec.blocks.append(Para([
        "Under the other reading (grad_perp = plus90) every step holds except: ",
        ", ".join(failed) if failed else "none", "."]))
    sec.results = {
        "verified": proof.verified,
        "steps": {s.id: s.status for s in proof.steps},
        "plus90_failed_steps": failed,
        "witnesses": proof_witnesses(proof),
    }
    return sec
