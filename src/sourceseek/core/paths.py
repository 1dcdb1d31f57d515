"""Where things are: the one module that defines every path of the toolkit.

The library never loads a script by path: the proofs and studies are modules of
the package (:mod:`sourceseek.proofs`, :mod:`sourceseek.report.sections`), and
the repository's ``proofs/`` and ``analysis/`` folders hold thin entry points
that import them.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "PACKAGE_DIR",
    "cache_dir",
    "repo_root",
]

#: The installed package folder (``.../sourceseek``).
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def repo_root() -> Path | None:
    """The source checkout holding this package (``src/sourceseek``), if any."""
    root = PACKAGE_DIR.parent.parent
    return root if (root / "pyproject.toml").is_file() and (root / "proofs").is_dir() else None


def cache_dir() -> Path:
    """Directory for cached study results and compiled code.

    ``$SOURCESEEK_CACHE`` if set, else ``.sourceseek-cache`` in the checkout
    (or in the current directory when installed from a wheel).
    """
    env = os.environ.get("SOURCESEEK_CACHE")
    if env:
        return Path(env)
    root = repo_root()
    return (root if root is not None else Path.cwd()) / ".sourceseek-cache"
