"""The executable proofs of Propositions 1 and 2, with their report sections.

Each step is built from the symbolic model and checked. The scripts in the
repository's ``proofs/`` folder are thin entry points over these modules.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping

from sourceseek.core.errors import UnknownNameError
from sourceseek.core.readings import Reading

__all__ = ["PROOFS", "prove"]

#: The executable proofs, by name: the module of this package that builds each.
PROOFS = {"prop1": "prop1_gradient_ascent", "prop2": "prop2_esc_averaging"}


def prove(name: str, reading: Reading | Mapping[str, str] | None = None):
    """Run the executable proof `name` (``"prop1"`` or ``"prop2"``).

    Parameters
    ----------
    name : {"prop1", "prop2"}
        Which proposition.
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
