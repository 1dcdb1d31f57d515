"""The report section of Proposition 2: every Appendix step and the Lyapunov argument.

Each step is shown with its status.

The proof itself is built by :mod:`sourceseek.proofs.prop2_esc_averaging`.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

from sourceseek.proofs.prop2_esc_averaging import build_proof
from sourceseek.report.build import Section, proof_blocks, proof_witnesses
from sourceseek.report.document import Para

REPORT_SECTION = {"id": "prop2", "title": "Proposition 2: executable proof and the Appendix",
                  "order": 40}


def report_section(ctx):
    """The report section: every Appendix step and the Lyapunov argument, with statuses."""
    proof = build_proof()
    sec = Section(REPORT_SECTION["id"], REPORT_SECTION["title"], REPORT_SECTION["order"])
    failed = [s.id for s in proof.steps if s.status == "failed"]
    sec.blocks = [Para(["Steps that do not follow: ", ", ".join(failed) or "none", "."]),
                  *proof_blocks(proof, sec.id)]
    sec.results = {
        "verified": proof.verified,
        "steps": {s.id: s.status for s in proof.steps},
        "failed_steps": failed,
        "slowness_measurement": proof.context.get("slowness_measurement", {}),
        "witnesses": proof_witnesses(proof),
    }
    return sec
