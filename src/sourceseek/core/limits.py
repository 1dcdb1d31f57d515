"""Bounds on work and memory, so that no input can hang the toolkit or exhaust the machine.

**Numeric work.** Every request is sized before it starts: the integration
steps it implies (samples, substeps, runs, members, and the steps a dither of
frequency omega0 needs over the horizon) and the memory of its results. Beyond
:func:`max_steps` steps (``$SOURCESEEK_MAX_STEPS``, default 2e8, a few minutes
of compiled integration on one core) or :func:`max_memory_bytes`
(``$SOURCESEEK_MAX_MEMORY_GB``, default 2 GiB) it is refused with a one-line
:class:`~sourceseek.core.errors.ParameterError` (exit status 2) that says what
it would take. :func:`check_work` is the one place that decides.

**Symbolic work.**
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

__all__ = [
    "DEFAULT_MAX_MEMORY_GB",
    "DEFAULT_MAX_STEPS",
    "SymbolicTimeout",
    "check_work",
    "max_memory_bytes",
    "max_steps",
    "symbolic_time_limit",
    "symbolic_timeout_s",
]

#: Integration steps one request may imply, unless ``$SOURCESEEK_MAX_STEPS`` says otherwise.
DEFAULT_MAX_STEPS = 200_000_000
#: Memory one request's results may take [GiB], unless ``$SOURCESEEK_MAX_MEMORY_GB`` says so.
DEFAULT_MAX_MEMORY_GB = 2.0


def max_steps() -> int:
    """The step budget of one request (``$SOURCESEEK_MAX_STEPS``, default 2e8)."""
    return int(env_value("SOURCESEEK_MAX_STEPS", DEFAULT_MAX_STEPS))


def max_memory_bytes() -> float:
    """The memory budget of one request's results [bytes] (``$SOURCESEEK_MAX_MEMORY_GB``)."""
    return float(env_value("SOURCESEEK_MAX_MEMORY_GB", DEFAULT_MAX_MEMORY_GB)) * 2.0**30


def check_work(what: str, *, steps: float = 0.0, values: float = 0.0,
               unit: str = "integration steps") -> None:
    """Refuse a request whose size is beyond the budgets, before it starts.

    Parameters
    ----------
    what : str
        The request, in words, for the message (e.g. ``"--samples 10000000"``).
    steps : float
        Integration steps (or function evaluations) it implies.
    values : float
        Floating-point numbers it keeps (8 bytes each).
    unit : str
        What a step is, for the message (``"integration steps"``, ``"evaluations"``).

    Raises
    ------
    ParameterError
        If `steps` exceeds :func:`max_steps` or ``8 * values`` exceeds
        :func:`max_memory_bytes`; the message gives both numbers and the variable
        that raises the budget.
    """
    from sourceseek.core.errors import ParameterError

    if steps > max_steps():
        raise ParameterError(f"{what}: about {steps:.3g} {unit}, beyond the limit "
                             f"{max_steps():.3g} (raise $SOURCESEEK_MAX_STEPS to allow it)")
    if 8.0 * values > max_memory_bytes():
        raise ParameterError(f"{what}: about {8.0 * values / 2**30:.3g} GiB of results, beyond "
                             f"the limit {max_memory_bytes() / 2**30:.3g} GiB (raise "
                             "$SOURCESEEK_MAX_MEMORY_GB to allow it)")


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
