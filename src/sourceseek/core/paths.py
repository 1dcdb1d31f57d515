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

import contextlib
import os
import shutil
import tempfile
import time
from pathlib import Path

from sourceseek.core.env import env_value

__all__ = [
    "PACKAGE_DIR",
    "cache_dir",
    "make_temp_dir",
    "owned_name",
    "remove_stale",
    "repo_root",
    "temp_root",
]

#: The installed package folder (``.../sourceseek``).
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def repo_root() -> Path | None:
    """The source checkout holding this package (``src/sourceseek``), if any."""
    root = PACKAGE_DIR.parent.parent
    return root if (root / "pyproject.toml").is_file() and (root / "proofs").is_dir() else None


def cache_dir() -> Path:
    """Directory for cached study results and compiled code.

    ``$SOURCESEEK_CACHE`` if set, else the platform's user cache folder
    (``platformdirs.user_cache_dir("sourceseek")``, e.g. ``~/.cache/sourceseek``).
    """
    env = env_value("SOURCESEEK_CACHE")
    if env:
        return Path(env)
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("sourceseek"))


#: Temporary folders older than this are stale even if their owner's id was reused [s].
STALE_AFTER_S = 86400.0


def temp_root() -> Path:
    """The one per-user folder that holds sourceseek's temporary folders (created, 0700)."""
    root = Path(tempfile.gettempdir()) / f"sourceseek-{os.getuid()}"
    root.mkdir(mode=0o700, exist_ok=True)
    return root


def owned_name(prefix: str) -> str:
    """A folder name that records its owner: ``PREFIX<pid>-<random>``."""
    return f"{prefix}{os.getpid()}-{os.urandom(4).hex()}"


def _owner_alive(name: str, prefix: str) -> bool:
    pid_txt = name[len(prefix):].split("-", 1)[0]
    if not pid_txt.isdigit():
        return False
    try:
        os.kill(int(pid_txt), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(folder: Path, prefix: str, *, now: float | None = None) -> list[Path]:
    """Remove the entries ``PREFIX<pid>-*`` of `folder` whose owner is gone (or older than a day).

    Only names made by :func:`owned_name` with this `prefix` are touched.

    Returns
    -------
    list of pathlib.Path
        What was removed.
    """
    now = time.time() if now is None else now
    removed: list[Path] = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    for e in entries:
        if not e.name.startswith(prefix):
            continue
        try:
            old = now - e.lstat().st_mtime > STALE_AFTER_S
        except OSError:
            continue
        if old or not _owner_alive(e.name, prefix):
            if e.is_dir() and not e.is_symlink():
                shutil.rmtree(e, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    e.unlink()
            removed.append(e)
    return removed


def make_temp_dir(prefix: str) -> Path:
    """A new private temporary folder under :func:`temp_root`; stale ones are removed first."""
    root = temp_root()
    remove_stale(root, prefix)
    d = root / owned_name(prefix)
    d.mkdir(mode=0o700)
    return d
