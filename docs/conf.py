"""Sphinx configuration of the sourceseek documentation.

Build (from the repository root, with the ``docs`` or ``test`` extra installed)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

The site needs no network: math is rendered to PNG by ``sphinx.ext.imgmath``
with ``latex`` and ``dvipng``, and the theme ships its own assets. What this
file generates before the build (all git-ignored):

- ``api/public.rst``: the autosummary of ``sourceseek.__all__`` (read from the
  package, so a new public name gets its page without editing the docs);
- ``api/packages.rst``: the recursive autosummary of every package and module
  of ``sourceseek`` (read with ``pkgutil``);
- ``_generated/guarantees.md``: the "Errors and guarantees" section of
  ``README.md``, cut out verbatim and included by ``guarantees.rst``.

The gallery examples run in reduced mode unless ``SOURCESEEK_DOCS_QUICK=0``;
the toolkit's cache (``$SOURCESEEK_CACHE``) points to a temporary folder for
the build unless it is already set, so the build writes nothing outside the
output folder and the generated sources listed above.
"""

from __future__ import annotations

import atexit
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

#: The README whose "Errors and guarantees" section the guarantees page shows
#: (``$SOURCESEEK_DOCS_README`` overrides, for a copy of docs/ built elsewhere).
README = Path(os.environ.get("SOURCESEEK_DOCS_README", HERE.parent / "README.md"))

# --------------------------------------------------------------------------
# Environment of the build: reduced examples, a throw-away cache
# --------------------------------------------------------------------------

os.environ.setdefault("SOURCESEEK_DOCS_QUICK", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
if not os.environ.get("SOURCESEEK_CACHE"):
    _cache = tempfile.mkdtemp(prefix="sourceseek-docs-cache-")
    os.environ["SOURCESEEK_CACHE"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)

import sourceseek  # noqa: E402  (after the environment above)

# --------------------------------------------------------------------------
# Project
# --------------------------------------------------------------------------

project = "sourceseek"
author = "sourceseek developers"
copyright = "sourceseek developers"  # noqa: A001
version = release = sourceseek.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.imgmath",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
    "sourceseek_docs",
]

source_suffix = {".rst": "restructuredtext"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = [
    "_build",
    "_generated",
    "examples",
    "**.ipynb_checkpoints",
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.zip",
    "auto_examples/*.json",
    "auto_examples/*.md5",
]
default_role = "code"
nitpicky = False
suppress_warnings = [
    # the docstrings cite the paper as "[1] eq:label" in prose, without a
    # "[1]_" reference, so their numpydoc reference lists look unreferenced
    "ref.citation",
]

# --------------------------------------------------------------------------
# API reference: autosummary + autodoc + numpydoc
# --------------------------------------------------------------------------

autosummary_generate = True
autosummary_imported_members = False
autosummary_ignore_module_all = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc sections carry the types
autodoc_default_options = {"show-inheritance": True}
# Every back end is installed with the package, so nothing real is mocked; only
# ``python -m sourceseek.cli``, which runs the command line when imported (and
# which autosummary would import while listing the modules of sourceseek.cli).
autodoc_mock_imports = ["sourceseek.cli.__main__"]

numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()
numpydoc_attributes_as_param_list = True

# A docutils problem inside a docstring of src/ (a malformed table, a list
# without a blank line) is listed at the end of the build and in
# _docstring_problems.txt of the output folder, but does not fail it: the
# docstrings are fixed in src/, not here. "warn" makes them warnings again
# (sphinx-build -D sourceseek_docstring_problems=warn ...).
sourceseek_docstring_problems = "report"


def _write_if_changed(path: Path, text: str) -> None:
    """Write `text` to `path` unless it already holds it (keeps incremental builds)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file() or path.read_text() != text:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)


def _public_api_page() -> str:
    names = [n for n in sourceseek.__all__ if not n.startswith("_")]
    by_module: dict[str, list[str]] = {}
    for name in names:
        mod = getattr(getattr(sourceseek, name), "__module__", None) or "sourceseek"
        by_module.setdefault(mod, []).append(name)
    lines = [
        ".. This page is generated by docs/conf.py from sourceseek.__all__; do not edit.",
        "",
        "Public API (``import sourceseek``)",
        "==================================",
        "",
        ".. automodule:: sourceseek",
        "   :no-members:",
        "",
        ".. currentmodule:: sourceseek",
        "",
        f"Every name of ``sourceseek.__all__`` ({len(names)} names, and ``__version__`` = "
        f"``{sourceseek.__version__!r}``), grouped by the module that defines it. "
        "Each is imported on first use, so ``import sourceseek`` stays cheap.",
        "",
    ]
    for mod in sorted(by_module):
        lines += [
            f"From :mod:`{mod}`",
            "-" * (len(f"From :mod:`{mod}`")),
            "",
            ".. autosummary::",
            "   :toctree: generated",
            "",
            *(f"   {n}" for n in by_module[mod]),
            "",
        ]
    return "\n".join(lines)


#: The packages the reference covers, in the order of ARCHITECTURE.md's layers;
#: any other public module or package of sourceseek follows, so a new one is
#: documented without editing this list.
LAYERS = ("core", "symbolic", "codegen", "numeric", "studies", "proofs", "report", "api",
          "runs", "cli")


def _packages_page() -> str:
    import pkgutil

    found = [m.name for m in pkgutil.iter_modules(sourceseek.__path__)
             if not m.name.startswith("_")]
    names = [n for n in LAYERS if n in found] + sorted(set(found) - set(LAYERS))
    lines = [
        ".. This page is generated by docs/conf.py from the modules of sourceseek; do not edit.",
        "",
        "Packages",
        "========",
        "",
        "Every package and module of ``sourceseek``, lowest layer first (``ARCHITECTURE.md``",
        "gives the import rules between them), each with its submodules. A page shows the",
        "module's docstring, a summary of its public names (its ``__all__``) and each of them",
        "in full.",
        "",
        ".. autosummary::",
        "   :toctree: generated",
        "   :recursive:",
        "",
        *(f"   sourceseek.{n}" for n in names),
        "",
    ]
    return "\n".join(lines)


_write_if_changed(HERE / "api" / "public.rst", _public_api_page())
_write_if_changed(HERE / "api" / "packages.rst", _packages_page())

# --------------------------------------------------------------------------
# The guarantees: README's "Errors and guarantees" section, verbatim
# --------------------------------------------------------------------------


def readme_section(title: str, readme: Path = README) -> str:
    """The body of the level-2 section `title` of the README (up to the next one)."""
    text = readme.read_text(encoding="utf-8")
    m = re.search(rf"^## {re.escape(title)}[ \t]*\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    if m is None:
        raise RuntimeError(f"{readme} has no section '## {title}'")
    return m.group(1).strip() + "\n"


_write_if_changed(
    HERE / "_generated" / "guarantees.md",
    "<!-- Cut from README.md by docs/conf.py; edit the README, not this file. -->\n\n"
    + readme_section("Errors and guarantees"),
)

# --------------------------------------------------------------------------
# Math, rendered offline
# --------------------------------------------------------------------------


def _has_tex_package(name: str) -> bool:
    kpse = shutil.which("kpsewhich")
    if kpse is None:
        return False
    return subprocess.run([kpse, name], capture_output=True).returncode == 0


imgmath_image_format = "png"
imgmath_latex = "latex"
imgmath_dvipng = "dvipng"
imgmath_use_preview = _has_tex_package("preview.sty")  # baseline of inline math
imgmath_font_size = 14
imgmath_dvipng_args = ["-gamma", "1.5", "-D", "120", "-bg", "Transparent"]
imgmath_embed = False

# --------------------------------------------------------------------------
# Gallery
# --------------------------------------------------------------------------

sphinx_gallery_conf = {
    "examples_dirs": ["examples"],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
    "capture_repr": ("_repr_html_",),
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    "show_memory": False,
    "show_signature": False,
    "plot_gallery": "True",
    # the timing pages load DataTables from a CDN; each example states its own time
    "write_computation_times": False,
}

# --------------------------------------------------------------------------
# HTML
# --------------------------------------------------------------------------

html_theme = "alabaster"
html_title = f"sourceseek {release}"
html_static_path = ["_static"]
html_css_files = ["sourceseek.css"]
html_theme_options = {
    "description": "Source seeking control of unicycle robots, made checkable",
    "page_width": "1100px",
    "sidebar_width": "240px",
    "fixed_sidebar": False,
    "show_relbars": True,
}
html_sidebars = {"**": ["about.html", "navigation.html", "relations.html", "searchbox.html"]}
html_show_sourcelink = False
