"""The documentation site builds with warnings as errors, offline, with its gallery run.

The build runs on a copy of ``docs/`` (and of ``README.md``, whose "Errors and
guarantees" section the site includes) in a temporary folder, so it writes
nothing into the working tree. About a minute on 2 cores, most of it the
gallery examples and the API pages.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: What the build generates inside the source folder (left out of the copy).
GENERATED = ("_build", "auto_examples", "_generated", "generated", "public.rst", "packages.rst",
             "sg_execution_times.rst", "__pycache__")

READING_KEYS = ("grad_perp", "dither_amplitude", "washout_init", "sign_relation", "magnitude")

PACKAGES = ("core", "symbolic", "codegen", "numeric", "studies", "proofs", "report", "cli")


def _skip_reason() -> str | None:
    # Sphinx missing: the docs extra is not installed (the test extra has it from Python
    # 3.11). With Sphinx but without another package of the extra the build runs and
    # fails, naming the extension it cannot import.
    if importlib.util.find_spec("sphinx") is None:
        return "Sphinx is not installed (pip install -e '.[docs]', Python >= 3.11)"
    tools = [t for t in ("latex", "dvipng") if shutil.which(t) is None]
    if tools:
        return (f"no {' or '.join(tools)} to render the math offline "
                "(Debian: apt-get install texlive-latex-recommended dvipng)")
    return None


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """Build the site once: ``(html folder, completed process)``."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    base = tmp_path_factory.mktemp("docs")
    src = base / "docs"
    shutil.copytree(DOCS, src, ignore=shutil.ignore_patterns(*GENERATED))
    shutil.copy2(ROOT / "README.md", base / "README.md")
    out = base / "html"
    env = dict(os.environ, SOURCESEEK_DOCS_QUICK="1", MPLBACKEND="Agg",
               SOURCESEEK_DOCS_README=str(base / "README.md"))
    env.pop("SOURCESEEK_CACHE", None)  # conf.py uses a temporary cache, removed afterwards
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html",
         "-d", str(base / "doctrees"), str(src), str(out)],
        cwd=base, env=env, capture_output=True, text=True, timeout=1200,
    )
    return out, proc


def _read(path: Path) -> str:
    assert path.is_file(), f"{path.name} was not built"
    return path.read_text(encoding="utf-8")


def _text(html: str) -> str:
    """The words of an HTML page, tags dropped and white space collapsed."""
    return " ".join(re.sub(r"<[^>]+>", " ", html).split())


@pytest.mark.slow
def test_the_site_builds_with_warnings_as_errors(site):
    out, proc = site
    assert proc.returncode == 0, (
        f"sphinx-build failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}")
    assert (out / "index.html").is_file()


@pytest.mark.slow
def test_api_reference_covers_the_public_api_and_the_packages(site):
    import sourceseek

    out, _ = site
    public = _read(out / "api" / "public.html")
    for name in sourceseek.__all__:
        if name.startswith("_"):
            continue
        assert (out / "api" / "generated" / f"sourceseek.{name}.html").is_file(), name
        assert f"sourceseek.{name}.html" in public, name
    for pkg in PACKAGES:
        page = _read(out / "api" / "generated" / f"sourceseek.{pkg}.html")
        assert f'id="module-sourceseek.{pkg}"' in page, pkg
    # the numpydoc sections are rendered, e.g. the parameters of simulate
    simulate = _read(out / "api" / "generated" / "sourceseek.simulate.html")
    assert "Parameters" in simulate and "samples" in simulate


@pytest.mark.slow
def test_cli_reference_is_generated_from_the_parser(site):
    from sourceseek.cli import build_parser

    out, _ = site
    page = _text(_read(out / "cli.html"))
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "verb")
    for verb, p in sub.choices.items():
        assert f"sourceseek {verb}" in page, verb
        for action in p._actions:
            for opt in action.option_strings:
                if opt.startswith("--") and opt != "--help":
                    assert opt in page, (verb, opt)


@pytest.mark.slow
def test_readings_pages_are_generated_from_the_code(site):
    from sourceseek.core.readings import READING_OPTIONS
    from sourceseek.numeric.sensors import MAGNITUDES, SIGN_RELATIONS

    out, _ = site
    options = {**READING_OPTIONS, "sign_relation": SIGN_RELATIONS, "magnitude": MAGNITUDES}
    index = _read(out / "readings" / "index.html")
    for key in READING_KEYS:
        page = _read(out / "readings" / f"{key}.html")
        for value in options[key]:
            assert value in page, (key, value)
        assert f"{key}.html" in index
    assert "theta_avg_sign" in index  # the findings, not only the readings


@pytest.mark.slow
def test_guarantees_page_includes_the_readme_section(site):
    out, _ = site
    page = _read(out / "guarantees.html")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = re.search(r"^## Errors and guarantees\n(.*?)(?=^## |\Z)", readme, re.M | re.S)
    assert section is not None
    first_bullet = section.group(1).strip().split("\n")[0].lstrip("- ").strip()
    words = re.sub(r"[`*]", "", first_bullet).split()[:4]
    assert " ".join(words) in " ".join(re.sub(r"<[^>]+>", "", page).split())
    assert "IntegrationError" in page and "exit status" in page


@pytest.mark.slow
def test_gallery_examples_ran_and_drew(site):
    out, _ = site
    examples = sorted((DOCS / "examples").glob("plot_*.py"))
    assert len(examples) >= 6
    index = _read(out / "auto_examples" / "index.html")
    for ex in examples:
        page = _read(out / "auto_examples" / f"{ex.stem}.html")
        assert f"{ex.stem}.html" in index
        assert "sphx-glr-script-out" in page or "sphx-glr-single-img" in page, ex.name
        assert "Traceback (most recent call last)" not in page, ex.name
    figures = {p.name for p in (out / "_images").glob("sphx_glr_plot_*.png")}
    for stem in ("plot_01_simulate", "plot_03_check_field", "plot_04_averaging_error",
                 "plot_05_drive"):
        assert any(f.startswith(f"sphx_glr_{stem}_") and "thumb" not in f for f in figures), stem


@pytest.mark.slow
def test_the_site_needs_no_network(site):
    out, _ = site
    assert list((out / "_images" / "math").glob("*.png")), "math was not rendered to images"
    remote = re.compile(r"""<(?:script|link|img)[^>]+(?:src|href)=["'](?:https?:)?//""")
    for page in out.rglob("*.html"):
        text = page.read_text(encoding="utf-8")
        assert not remote.search(text), f"{page.relative_to(out)} loads a remote resource"
        assert "mathjax" not in text.lower(), page.relative_to(out)
