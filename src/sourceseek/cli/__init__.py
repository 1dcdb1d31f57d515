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
import importlib
import pkgutil
import sys

from sourceseek import __version__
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``sourceseek`` with every discovered verb."""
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
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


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
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(_join_expression_values(argv))
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except SourceseekError as exc:
        msg = str(exc).replace("\n", " ")
        sys.stderr.write(f"sourceseek: error: {msg}\n")
        return exc.exit_status
    except KeyboardInterrupt:
        sys.stderr.write("sourceseek: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
