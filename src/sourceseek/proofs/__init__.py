"""The executable proofs: Propositions 1 and 2, and the averaged models of every regime.

Each step is built from the symbolic model and checked. The scripts in the
repository's ``proofs/`` folder are thin entry points over these modules.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping

from sourceseek.core.errors import UnknownNameError
from sourceseek.core.readings import Reading

__all__ = ["PROOFS", "prove"]

#: The executable proofs, by name: the module of this package that builds each. Besides
#: the paper's two propositions, the Lyapunov/LaSalle arguments for the toolkit's averaged
#: models: the second-order phase-locked model (k2 a > 1), the unlocked model (k2 a < 1)
#: and the dither-amplitude-a model.
PROOFS = {"prop1": "prop1_gradient_ascent", "prop2": "prop2_esc_averaging",
          "locked2": "locked2", "unlocked": "unlocked", "dither_a": "dither_a"}


def prove(name: str, reading: Reading | Mapping[str, str] | None = None):
    """Run the executable proof `name` (a key of :data:`PROOFS`).

    Parameters
    ----------
    name : {"prop1", "prop2", "locked2", "unlocked", "dither_a"}
        Which proposition or averaged model.
    reading : Reading or mapping, optional
        Reading to prove it under (default: the paper's).

    Returns
    -------
    Proof
    """
    if name not in PROOFS:
        raise UnknownNameError(f"unknown proof {name!r} (known: {', '.join(PROOFS)})")
    rd = reading if isinstance(reading, Reading) else Reading(**dict(reading or {}))
    return importlib.import_module(f"{__name__}.{PROOFS[name]}").build_proof(rd)
