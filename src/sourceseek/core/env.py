"""The environment variables sourceseek reads, each validated in one place.

A variable that is set to a value it cannot use is an error (one line, exit
status 2), never silently replaced by the default. Unset, or set to the empty
string, means the default.

===============================  ===============================================
variable                         meaning
===============================  ===============================================
``SOURCESEEK_SYMBOLIC_TIMEOUT``  wall-clock limit of one symbolic derivation [s],
                                 a positive number (default 120)
``SOURCESEEK_THREADS``           threads of a compiled batch, a positive integer
                                 (default: the usable cores)
``SOURCESEEK_CACHE``             folder of the compiled-code and report caches
``SOURCESEEK_CC``                the C compiler to use (a command)
``SOURCESEEK_SCHEDULER``         a Dask scheduler address for sweeps
``SOURCESEEK_DEBUG``             ``1``: show the traceback of an internal error
``SOURCESEEK_MAX_STEPS``         integration steps one request may imply, a
                                 positive integer (default 200000000)
``SOURCESEEK_MAX_MEMORY_GB``     memory one request's results may take [GiB], a
                                 positive number (default 2)
===============================  ===============================================

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

from sourceseek.core.errors import ParameterError

__all__ = ["VARIABLES", "env_value", "validate_environment"]


def _positive_number(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ValueError("not a number") from None
    if not math.isfinite(x) or x <= 0:
        raise ValueError("must be a positive, finite number")
    return x


def _positive_int(text: str) -> int:
    s = text.strip()
    if not s.isdigit() or int(s) < 1:
        raise ValueError("must be a positive integer")
    return int(s)


def _folder(text: str) -> str:
    if os.path.lexists(text) and not os.path.isdir(text):
        raise ValueError("exists and is not a folder")
    return text


def _word(text: str) -> str:
    if any(c.isspace() for c in text.strip()) or not text.strip():
        raise ValueError("must be one word (a command or an address)")
    return text.strip()


def _flag(text: str) -> bool:
    if text not in ("0", "1"):
        raise ValueError("must be 0 or 1")
    return text == "1"


#: Every variable: name -> the parser of its value (raises ValueError with the reason).
VARIABLES: dict[str, Callable[[str], object]] = {
    "SOURCESEEK_SYMBOLIC_TIMEOUT": _positive_number,
    "SOURCESEEK_THREADS": _positive_int,
    "SOURCESEEK_CACHE": _folder,
    "SOURCESEEK_CC": _word,
    "SOURCESEEK_SCHEDULER": _word,
    "SOURCESEEK_DEBUG": _flag,
    "SOURCESEEK_MAX_STEPS": _positive_int,
    "SOURCESEEK_MAX_MEMORY_GB": _positive_number,
}


def env_value(name: str, default=None):
    """The parsed value of the variable `name`, or `default` when it is unset or empty.

    Raises
    ------
    ParameterError
        If the variable is set to a value it cannot take.
    """
    text = os.environ.get(name, "")
    if text == "":
        return default
    try:
        return VARIABLES[name](text)
    except ValueError as exc:
        raise ParameterError(f"${name}={text!r}: {exc}") from None


def validate_environment() -> None:
    """Check every variable of :data:`VARIABLES` (the CLI does this before any work).

    Raises
    ------
    ParameterError
        For the first variable set to a value it cannot take.
    """
    for name in VARIABLES:
        env_value(name)
