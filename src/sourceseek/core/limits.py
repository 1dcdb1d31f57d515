"""Bounds on the time spent in symbolic work, so that no input can hang the toolkit.

The expression parser refuses inputs by size and degree before any symbolic
work (:mod:`sourceseek.symbolic.exprparse`); derivations whose cost grows quickly with
the field (harmonic balance, resultants) also run under a wall-clock limit and
stop with a one-line :class:`SymbolicTimeout` (exit status 2: the input is too
complex) instead of running for ever. The limit is
``$SOURCESEEK_SYMBOLIC_TIMEOUT`` seconds (default 120).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from sourceseek.core.env import env_value
from sourceseek.core.errors import SourceseekError

__all__ = ["SymbolicTimeout", "symbolic_time_limit", "symbolic_timeout_s"]


class SymbolicTimeout(SourceseekError):
    """A symbolic derivation exceeded its time limit."""


def symbolic_timeout_s() -> float:
    """The limit [s]: ``$SOURCESEEK_SYMBOLIC_TIMEOUT`` or 120.

    Raises
    ------
    sourceseek.core.errors.ParameterError
        If the variable is set to anything but a positive number.
    """
    return float(env_value("SOURCESEEK_SYMBOLIC_TIMEOUT", 120.0))


@contextlib.contextmanager
def symbolic_time_limit(what: str, seconds: float | None = None) -> Iterator[None]:
    """Run the block under a wall-clock limit; raise :class:`SymbolicTimeout` past it.

    Only in the main thread of a process with ``SIGALRM`` (elsewhere the block
    runs unbounded). An enclosing limit that expires sooner is kept.

    Parameters
    ----------
    what : str
        What is being computed, for the message.
    seconds : float, optional
        The limit (default :func:`symbolic_timeout_s`).
    """
    limit = symbolic_timeout_s() if seconds is None else float(seconds)
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal,
                                                                                "SIGALRM"):
        yield
        return
    remaining, _ = signal.getitimer(signal.ITIMER_REAL)
    if remaining and remaining < limit:
        yield  # an outer limit is already shorter
        return

    def handler(signum, frame):
        raise SymbolicTimeout(
            f"{what} took longer than {limit:g} s: the expression is too complex for it "
            "(simplify the field, or raise SOURCESEEK_SYMBOLIC_TIMEOUT)")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
