"""Output targets: never destroy what is not ours.

Every file or folder that sourceseek writes goes through these checks first,
before any work starts, so that a refusal leaves everything as it was:

* a report folder (``sourceseek report --out DIR``) is replaced only when it
  is a previous sourceseek report, recognized by the marker file
  :data:`REPORT_MARKER` that every report writes, or when it is empty;
* an output file (a figure, a CSV) is overwritten only when the existing file
  is of the kind that would be written (a PNG by a PNG, a PDF by a PDF, ...),
  recognized by its first bytes, not by its name;
* a file is written whole or not at all (:func:`atomic_write`: a temporary
  file beside the target, then a rename), with the mode the umask gives.

Anything else is refused with a one-line :class:`OutputExistsError` (exit
status 2) unless the caller passes ``force=True`` (the CLI's ``--force``).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from sourceseek.core.errors import SourceseekError

__all__ = [
    "REPORT_MARKER",
    "OutputExistsError",
    "atomic_write",
    "check_output_file",
    "check_output_files",
    "check_report_folder",
    "is_report_folder",
    "write_report_marker",
]

#: The file every report folder holds; its presence is what makes a folder replaceable.
REPORT_MARKER = ".sourceseek-report"

#: Leading bytes of each file kind sourceseek writes (for ``None``: a text kind, checked by
#: :func:`_is_text`).
_SIGNATURES: dict[str, tuple[bytes, ...] | None] = {
    "png": (b"\x89PNG\r\n\x1a\n",),
    "pdf": (b"%PDF-",),
    "svg": None,
    "csv": None,
    "json": None,
}


class OutputExistsError(SourceseekError):
    """An output target exists and is not something sourceseek may replace."""


def _head(path: Path, n: int = 512) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(n)
    except OSError as exc:
        raise OutputExistsError(f"cannot read {path}: {exc.strerror or exc}") from None


def _is_text(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\x00" not in head


def _same_kind(path: Path, ext: str) -> bool:
    head = _head(path)
    if not head:  # an empty file holds nothing to lose
        return True
    sig = _SIGNATURES.get(ext)
    if sig is not None:
        return head.startswith(sig)
    if not _is_text(head):
        return False
    if ext == "svg":
        return b"<svg" in head or head.lstrip().startswith(b"<?xml")
    if ext == "json":
        return head.lstrip()[:1] in (b"{", b"[")
    return True


def check_output_file(path: str | os.PathLike, *, force: bool = False) -> None:
    """Refuse to overwrite a file of another kind than the one to be written.

    Parameters
    ----------
    path : path-like
        The file about to be written; its suffix names the kind (``.png``,
        ``.pdf``, ``.svg``, ``.csv``, ``.json``).
    force : bool
        Overwrite whatever is there (a folder is still refused).

    Raises
    ------
    OutputExistsError
        If `path` is a folder, or an existing file of another kind (unless
        `force`).
    """
    p = Path(path)
    if not os.path.lexists(p):
        return
    if p.is_dir():
        raise OutputExistsError(f"{p} is a folder, not a file; choose another name")
    if force:
        return
    ext = p.suffix.lower().lstrip(".")
    if not p.is_file() or ext not in _SIGNATURES or not _same_kind(p, ext):
        kind = ext.upper() or "output"
        raise OutputExistsError(
            f"{p} exists and is not a {kind} file that sourceseek wrote; "
            "choose another name or pass --force to overwrite it")


def check_output_files(paths: Iterable[str | os.PathLike], *, force: bool = False) -> None:
    """:func:`check_output_file` for each of `paths`, before any is written."""
    for p in paths:
        check_output_file(p, force=force)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, data: str | bytes) -> None:
    """Write `data` to `path` via a temporary file and a rename.

    The file gets the mode the umask gives (not :func:`tempfile.mkstemp`'s 0600).
    The target is not checked here: see :func:`check_output_file`.

    Raises
    ------
    SourceseekError
        If the folder is missing or not writable, or the disk is full.
    """
    target = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or ".")
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a user's file follows the umask
        os.replace(tmp, target)
    except OSError as exc:
        try:
            os.unlink(tmp)  # type: ignore[possibly-undefined]
        except (OSError, UnboundLocalError):
            pass
        raise SourceseekError(f"cannot write {target}: {exc.strerror or exc}") from None


def is_report_folder(path: str | os.PathLike) -> bool:
    """True when `path` is a folder that holds a sourceseek report marker."""
    return (Path(path) / REPORT_MARKER).is_file()


def check_report_folder(path: str | os.PathLike, *, force: bool = False) -> None:
    """Refuse a report target that is not a previous report.

    Parameters
    ----------
    path : path-like
        The report folder about to be replaced.
    force : bool
        Replace whatever is there.

    Raises
    ------
    OutputExistsError
        If `path` exists and is neither an empty folder nor a sourceseek report
        (unless `force`).
    """
    p = Path(path)
    if force or not os.path.lexists(p):
        return
    if p.is_dir() and not p.is_symlink():
        if is_report_folder(p):
            return
        try:
            empty = next(os.scandir(p), None) is None
        except OSError as exc:
            raise OutputExistsError(f"cannot read {p}: {exc.strerror or exc}") from None
        if empty:
            return
        raise OutputExistsError(
            f"--out {p}: the folder exists and is not a sourceseek report (it has no "
            f"{REPORT_MARKER} marker); choose another folder or pass --force to replace it")
    raise OutputExistsError(
        f"--out {p}: exists and is not a folder; choose another name or pass --force "
        "to replace it")


def write_report_marker(folder: str | os.PathLike, *, version: str, quick: bool) -> None:
    """Write the marker that makes `folder` a sourceseek report."""
    (Path(folder) / REPORT_MARKER).write_text(
        json.dumps({"sourceseek_report": True, "version": version, "quick": quick}) + "\n")
