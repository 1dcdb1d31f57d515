"""The ``sourceseek`` command: a thin layer over the library.

Each verb lives in its own module of this package and is discovered at
start-up: a verb module defines ``NAME``, ``HELP``, ``add_arguments(parser)``
and ``run(args) -> int`` (and optionally ``ORDER``). Bad input exits with
status 2 and a one-line message on standard error; a failed computation exits
with status 3; a proof or check whose verdict is negative exits with status 1
where the verb says so.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import pkgutil
import sys
from collections.abc import Collection, Sequence

from sourceseek import __version__
from sourceseek.core.env import validate_environment
from sourceseek.core.errors import SourceseekError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit with status 2."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _commands():
    from sourceseek import cli as commands

    mods = []
    for info in pkgutil.iter_modules(commands.__path__):
        if info.name.startswith("_"):
            continue
        mods.append(importlib.import_module(f"{commands.__name__}.{info.name}"))
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.NAME))


def build_parser(verbs: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``sourceseek``.

    Parameters
    ----------
    verbs : collection of str, optional
        The verbs whose options are added (default: every verb). Every verb is
        listed in the help either way; a verb's options, and the library modules
        they need, are loaded only for the verbs named here, so that
        ``sourceseek --version`` and ``sourceseek VERB`` import only what they use.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = _Parser(
        prog="sourceseek",
        description="Machine-checked analysis of the paper 'Source Seeking Control of Unicycle "
        "Robots with 3D-printed Flexible Piezoresistive Sensors': proofs, simulations, "
        "averaging error, certification and a derivation report.",
    )
    parser.add_argument("--version", action="version", version=f"sourceseek {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    for mod in _commands():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.__doc__)
        if verbs is None or mod.NAME in verbs:
            mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _chosen_verb(argv: Sequence[str]) -> str | None:
    """The verb of a command line: its first word that is not an option (None if none)."""
    return next((a for a in argv if not a.startswith("-")), None)


#: Options whose value is a field expression, which often starts with "-" (e.g. -z1**2-z2**2).
EXPRESSION_OPTIONS = ("--field",)


def _join_expression_values(argv: list[str]) -> list[str]:
    """Turn ``--field -z1**2`` into ``--field=-z1**2`` so argparse does not read an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in EXPRESSION_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-") \
                and not argv[i + 1].startswith("--"):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sourceseek`` command; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    verb = _chosen_verb(argv)
    parser = build_parser(verbs=() if verb is None else (verb,))
    args = parser.parse_args(_join_expression_values(argv))
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        validate_environment()
        status = int(args._run(args) or 0)
        sys.stdout.flush()  # a full disk or a closed pipe shows here, inside the guard
        return status
    except SourceseekError as exc:
        msg = str(exc).replace("\n", " ")
        sys.stderr.write(f"sourceseek: error: {msg}\n")
        if getattr(exc, "exit_immediately", False):  # no finalizer may print after the line
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(exc.exit_status)
        return exc.exit_status
    except KeyboardInterrupt:
        sys.stderr.write("sourceseek: interrupted\n")
        return 130
    except BrokenPipeError:  # the reader went away (`sourceseek ... | head`): stop quietly
        _detach_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            _detach_stdout()
            sys.stderr.write(f"sourceseek: error: no space left on the device "
                             f"({exc.filename or 'standard output'})\n")
            return EXIT_INTERNAL
        return _internal_error(exc)
    except Exception as exc:  # the net under every cause fixed at its place
        return _internal_error(exc)


#: Exit status of an unexpected error (also a full disk), and of a closed standard output.
EXIT_INTERNAL = 1
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as a shell reports a program killed by the pipe


def _detach_stdout() -> None:
    """Point standard output at /dev/null, so that the interpreter's last flush is quiet."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):
        pass


def _internal_error(exc: BaseException) -> int:
    """One line for an unexpected exception; its traceback only with ``SOURCESEEK_DEBUG=1``."""
    if os.environ.get("SOURCESEEK_DEBUG") == "1":
        raise exc
    why = str(exc).splitlines()[0] if str(exc) else ""
    sys.stderr.write(f"sourceseek: internal error: {type(exc).__name__}"
                     f"{': ' + why if why else ''} (a bug: rerun with SOURCESEEK_DEBUG=1 for "
                     "the traceback)\n")
    return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
