"""Exceptions of sourceseek: each says, in one line, what is wrong.

The CLI turns a :class:`SourceseekError` into a one-line message on standard
error and exit status 2 (bad input) or 3 (a computation that failed).
"""

from __future__ import annotations

__all__ = [
    "ExpressionError",
    "IntegrationError",
    "ParameterError",
    "ReadingError",
    "SourceseekError",
    "UnknownNameError",
]


class SourceseekError(Exception):
    """Base class: an error whose message is fit to show a user as is."""

    #: CLI exit status for this kind of error.
    exit_status = 2


class ParameterError(SourceseekError, ValueError):
    """A parameter value is invalid (NaN, infinite, non-positive, malformed)."""


class ExpressionError(SourceseekError, ValueError):
    """A user expression was refused by the parser."""


class UnknownNameError(SourceseekError, KeyError):
    """A name (field, parameter set, reading, section) is not known."""

    def __str__(self) -> str:  # KeyError quotes its argument; we do not.
        return str(self.args[0]) if self.args else ""


class ReadingError(SourceseekError, ValueError):
    """An unknown reading key or value."""


class IntegrationError(SourceseekError, RuntimeError):
    """An integration failed; it says when (time), where (state) and why.

    Parameters
    ----------
    message : str
        The cause, in words.
    time : float or None
        Last time [s] at which the solution was still valid.
    state : sequence of float or None
        State at that time.
    cause : str
        Short machine-readable cause: ``"blow-up"``, ``"nan"``,
        ``"step-size-collapse"``, ``"too-much-work"``, ``"solver"``.
    """

    exit_status = 3

    def __init__(self, message, *, time=None, state=None, cause="solver"):
        super().__init__(message)
        self.time = time
        self.state = None if state is None else [float(x) for x in state]
        self.cause = cause
