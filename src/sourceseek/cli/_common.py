"""Options and output helpers shared by the verbs."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from sourceseek.core.errors import ParameterError
from sourceseek.core.outputs import check_output_file, check_output_files
from sourceseek.core.params import SETTABLE, parse_number, parse_set_assignments
from sourceseek.core.readings import parse_reading_assignments

__all__ = [
    "add_force_option",
    "check_plot_file",
    "check_plot_folder",
    "refuse_empty",
    "add_model_options",
    "emit_json",
    "model_options",
    "number",
    "positive_int",
    "positive_number",
    "warn",
]


def number(text: str) -> float:
    """Argparse type: a finite decimal number."""
    try:
        return parse_number(text, "value")
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("value: ")) from None


def positive_number(text: str) -> float:
    """Argparse type: a finite number > 0."""
    x = number(text)
    if x <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return x


def positive_int(text: str) -> int:
    """Argparse type: an integer >= 1."""
    s = text.strip()
    if not s.isdigit() or int(s) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive integer")
    return int(s)


def add_model_options(p: argparse.ArgumentParser, *, params: bool = True) -> None:
    """Add ``--params``, ``--set`` and ``--reading`` to a verb."""
    if params:
        p.add_argument("--params", metavar="NAME",
                       help="a parameter set of the paper by name (default: the paper's set "
                            "for the law and field)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help=f"override a parameter ({', '.join(SETTABLE)}); repeatable")
    p.add_argument("--reading", action="append", default=[], metavar="KEY=VALUE",
                   help="choose a reading of the text (grad_perp=section|minus90|plus90, "
                        "dither_amplitude=a_omega0|a, washout_init=rest|steady); repeatable")


def refuse_empty(option: str, value: str | None, what: str) -> None:
    """Refuse an option given an empty value (``--plot ""``): it is never dropped silently.

    Raises
    ------
    ParameterError
        If `value` is the empty (or blank) string.
    """
    if value is not None and not value.strip():
        raise ParameterError(f"{option} needs {what}, got an empty value")


def check_plot_file(path: str | None, *, force: bool = False) -> None:
    """Check ``--plot FILE`` before the run: a name, of a figure format, that may be written.

    Nothing to check without the option.

    Raises
    ------
    ParameterError
        If `path` is empty, does not end in .png, .pdf or .svg, or names a file that
        :func:`~sourceseek.core.outputs.check_output_file` refuses.
    """
    refuse_empty("--plot", path, "a file name")
    if not path:
        return
    if not path.lower().endswith((".png", ".pdf", ".svg")):
        raise ParameterError(f"--plot {path!r}: the file must end in .png, .pdf or .svg")
    check_output_file(path, force=force)


def check_plot_folder(path: str | None, figure_paths: Callable[[Path], Iterable[Path]], *,
                      force: bool = False, parent_must_exist: bool = False) -> Path | None:
    """Check ``--plot DIR`` before the run; the folder, or None without the option.

    Parameters
    ----------
    path : str or None
        The option's value.
    figure_paths : callable
        The files the verb will write into a folder, ``figure_paths(folder)``.
    force : bool
        As ``--force``.
    parent_must_exist : bool
        Refuse a folder whose parent does not exist (for a verb that does not create it).

    Raises
    ------
    ParameterError
        If `path` is empty or names a file, or one of the figures may not be written
        (:func:`~sourceseek.core.outputs.check_output_files`).
    """
    refuse_empty("--plot", path, "a folder name")
    if not path:
        return None
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ParameterError(f"--plot {path!r} exists and is not a folder")
    if parent_must_exist and not folder.parent.is_dir():
        raise ParameterError(f"--plot {path!r}: its parent folder does not exist")
    check_output_files(figure_paths(folder), force=force)
    return folder


def add_force_option(p: argparse.ArgumentParser) -> None:
    """Add ``--force``: overwrite output files (or a report folder) of another kind."""
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing output of another kind (by default sourceseek "
                        "replaces only files and report folders it wrote, and refuses others)")


def model_options(args: argparse.Namespace):
    """Parse ``--set`` and ``--reading`` of `args`: returns (values, Reading)."""
    return parse_set_assignments(args.set), parse_reading_assignments(args.reading)


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def _finite(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


#: Wall-clock measurements: left out of JSON output, so that the same command twice gives
#: byte-identical JSON (timings are in the human-readable output and the report's appendix).
TIMING_KEYS = frozenset({"wall_time_s", "time_s", "elapsed_s"})


def _without_timings(obj):
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, (list, tuple)):
        return [_without_timings(v) for v in obj]
    return obj


def emit_json(obj) -> None:
    """Print `obj` as JSON on standard output.

    Non-finite floats become null and wall-clock timings (:data:`TIMING_KEYS`)
    are left out, so that the output is byte-identical between runs.
    """
    sys.stdout.write(json.dumps(_finite(_without_timings(obj)), default=_json_default) + "\n")


def warn(message: str) -> None:
    """Print a one-line warning on standard error."""
    sys.stderr.write(f"sourceseek: warning: {message}\n")
