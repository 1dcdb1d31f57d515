"""Where things are: the one module that defines every path of the toolkit.

The executable proofs (``proofs/``) and studies (``analysis/``) are scripts at
the top of the repository; an installed wheel carries copies of them inside the
package (``sourceseek/_bundled``). :func:`script_dir` finds them in either place,
and :func:`load_script` imports one by name.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

from sourceseek.core.errors import UnknownNameError

__all__ = [
    "PACKAGE_DIR",
    "cache_dir",
    "list_scripts",
    "load_script",
    "repo_root",
    "script_dir",
]

PACKAGE_DIR = Path(__file__).resolve().parent.parent


def repo_root() -> Path | None:
    """The source checkout holding this package (``src/sourceseek``), if any."""
    root = PACKAGE_DIR.parent.parent
    return root if (root / "pyproject.toml").is_file() and (root / "proofs").is_dir() else None


def script_dir(kind: str) -> Path:
    """The directory of the ``proofs`` or ``analysis`` scripts.

    Parameters
    ----------
    kind : {"proofs", "analysis"}
        Which scripts.

    Returns
    -------
    pathlib.Path
    """
    if kind not in ("proofs", "analysis"):
        raise ValueError(kind)
    root = repo_root()
    if root is not None:
        return root / kind
    return PACKAGE_DIR / "_bundled" / kind


def list_scripts(kind: str) -> list[str]:
    """Names (without ``.py``) of the scripts of `kind`, sorted."""
    d = script_dir(kind)
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.py") if not p.name.startswith("_"))


def load_script(kind: str, name: str) -> ModuleType:
    """Import the script `name` of `kind` (``proofs`` or ``analysis``) as a module.

    Parameters
    ----------
    kind : {"proofs", "analysis"}
        Which scripts.
    name : str
        File name without ``.py``, e.g. ``"prop1_gradient_ascent"``.

    Returns
    -------
    module
    """
    path = script_dir(kind) / f"{name}.py"
    if not path.is_file():
        known = ", ".join(list_scripts(kind))
        raise UnknownNameError(f"no {kind} script {name!r} (known: {known})")
    modname = f"sourceseek_{kind}_{name}"
    if modname in sys.modules:
        return sys.modules[modname]
    spec = importlib.util.spec_from_file_location(modname, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    spec.loader.exec_module(mod)
    return mod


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
