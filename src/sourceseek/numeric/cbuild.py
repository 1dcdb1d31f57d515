"""C compilation with the system compiler, cached on disk; no SymPy.

Everything the numeric package compiles goes through here: the stepper kernel
of :mod:`sourceseek.numeric.integrators` and the CasADi functions that
:func:`compiled_function` turns into machine code. A library is compiled once
per machine: it lives under ``cache_dir()/compiled/``
(:func:`sourceseek.core.paths.cache_dir`), named by a SHA-256 of its complete
source, the compiler's identity, the options and the platform, so that a
second run (or a second process) compiles nothing and a change to any of them
compiles anew.

Without a C compiler (``$SOURCESEEK_CC=none``, or none on the ``PATH``) the
callers fall back to interpreted code, with a :class:`CompilerWarning`.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

__all__ = [
    "COMPILATIONS",
    "C_FLAGS",
    "WARNING_FLAGS",
    "CompilerWarning",
    "build_shared_library",
    "c_source",
    "compiled_function",
    "compiler_identity",
    "find_c_compiler",
]

#: Options of every compilation (part of the cache key). No ``-ffast-math``:
#: the compiled code rounds as the interpreted one does, so results do not
#: depend on the optimizer's licence to reorder.
C_FLAGS: tuple[str, ...] = ("-O3", "-fPIC", "-shared", "-fno-math-errno")

#: Warnings the toolkit's own C (``stepper.c``) is kept free of (gcc 12; a test
#: compiles every kernel with ``-Werror``). Warnings change no generated code.
WARNING_FLAGS: tuple[str, ...] = (
    "-Wall", "-Wextra", "-Wshadow", "-Wpedantic", "-Wconversion", "-Wdouble-promotion",
    "-Wundef", "-Wcast-qual", "-Wstrict-prototypes", "-Wmissing-prototypes",
)


class CompilerWarning(UserWarning):
    """No C compiler: the slower interpreted path is used."""


def find_c_compiler() -> str | None:
    """The C compiler to use, or None.

    ``$SOURCESEEK_CC`` when set (``none`` or a missing program: no compiler,
    which forces the interpreted fallback), else ``$CC``, else ``cc`` or
    ``gcc`` on the ``PATH``.

    Returns
    -------
    str or None
        Absolute path of the compiler.
    """
    forced = os.environ.get("SOURCESEEK_CC")
    if forced is not None:
        return None if forced.strip().lower() in ("", "none") else shutil.which(forced)
    for cand in (os.environ.get("CC"), "cc", "gcc"):
        if cand:
            found = shutil.which(cand)
            if found:
                return found
    return None


def c_source(functions: Sequence[ca.Function], *, prefix: str = "ss_") -> str:
    """C source of CasADi `functions` (one translation unit, no header).

    Parameters
    ----------
    functions : sequence of casadi.Function
        SX functions; each is exported under its own name.
    prefix : str
        Prefix of the internal symbols.

    Returns
    -------
    str
    """
    cg = ca.CodeGenerator(f"{prefix}gen.c", {"with_header": False, "casadi_real": "double",
                                             "casadi_int": "long long int", "prefix": prefix})
    for f in functions:
        cg.add(f)
    return cg.dump()


def compiler_identity(cc: str) -> str:
    """What identifies the compiler `cc` in a cache key: real path, size, date."""
    st = os.stat(cc)
    return f"{os.path.realpath(cc)}:{st.st_size}:{int(st.st_mtime)}"


#: How many times this process ran the C compiler (tests: a warm cache compiles nothing).
COMPILATIONS = {"count": 0}


def build_shared_library(source: str, name: str, *, flags: Sequence[str] = C_FLAGS,
                         libs: Sequence[str] = ("-lm",)) -> tuple[Path, bool]:
    """Compile `source` into a shared library, once: the result is cached on disk.

    The cache key is a SHA-256 of the source, the compiler (path, size,
    date), the options and the platform; the library lives in
    ``cache_dir()/compiled/``. Concurrent builds are safe (compile to a
    temporary name, then rename).

    Parameters
    ----------
    source : str
        C source.
    name : str
        Stem of the library's file name.
    flags, libs : sequence of str
        Compiler options and libraries.

    Returns
    -------
    path : pathlib.Path
        The shared library.
    built : bool
        Whether it was compiled now (False: found in the cache).

    Raises
    ------
    RuntimeError
        When there is no C compiler or compilation fails (with the
        compiler's message).
    """
    from sourceseek.core.paths import cache_dir

    cc = find_c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set $CC or install gcc)")
    ident = "\0".join([source, compiler_identity(cc), *flags, *libs, platform.machine(),
                       platform.system(), getattr(ca, "__version__", "")])
    key = hashlib.sha256(ident.encode()).hexdigest()[:20]
    folder = cache_dir() / "compiled"
    lib = folder / f"{name}-{key}.so"
    if lib.is_file():
        return lib, False
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        src = Path(tmp) / f"{name}.c"
        src.write_text(source)
        out = Path(tmp) / f"{name}.so"
        proc = subprocess.run([cc, *flags, "-o", str(out), str(src), *libs],
                              capture_output=True, text=True, check=False)
        COMPILATIONS["count"] += 1
        if proc.returncode != 0:
            raise RuntimeError(f"C compilation of {name} failed: {proc.stderr.strip()[:2000]}")
        os.replace(out, lib)
        (folder / f"{name}-{key}.c").write_text(source)
    return lib, True


_FUNCTION_CACHE: dict[str, ca.Function] = {}


def compiled_function(f: ca.Function, *, flags: Sequence[str] = C_FLAGS) -> ca.Function:
    """`f` compiled to machine code (cached on disk), or `f` itself without a compiler.

    Parameters
    ----------
    f : casadi.Function
        An SX (or MX) function that CasADi can generate C code for.
    flags : sequence of str
        Compiler options.

    Returns
    -------
    casadi.Function
        Same inputs and outputs; an ``external`` function loaded from the
        cached shared library. Without a C compiler, `f` (interpreted) after a
        :class:`CompilerWarning`.
    """
    if find_c_compiler() is None:
        warnings.warn(f"no C compiler found: {f.name()} runs interpreted (slower); "
                      "install gcc or set $CC", CompilerWarning, stacklevel=2)
        return f
    source = c_source([f])
    key = hashlib.sha256((source + "\0".join(flags)).encode()).hexdigest()
    if key not in _FUNCTION_CACHE:
        lib, _ = build_shared_library(source, f"ss_{f.name()}", flags=flags)
        _FUNCTION_CACHE[key] = ca.external(f.name(), str(lib))
    return _FUNCTION_CACHE[key]
