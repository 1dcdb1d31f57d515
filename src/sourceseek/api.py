"""The notebook layer: one call per thing the CLI does.

Each function resolves names (field, parameter set, reading), builds the
symbolic model, generates the numeric form and runs it; the CLI is a thin
layer over these. The functions live where their world is (the setup of a
run in :mod:`sourceseek.studies.setup`, the proofs in :mod:`sourceseek.proofs`)
and are gathered here, and in :mod:`sourceseek` itself, for a notebook.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from sourceseek.proofs import prove
from sourceseek.studies.setup import (
    Setup,
    hypothesis_warnings,
    resolve_setup,
    simulate,
    warnings_for,
)

__all__ = ["Setup", "hypothesis_warnings", "prove", "resolve_setup", "simulate", "warnings_for"]
