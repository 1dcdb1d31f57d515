"""The derivation report: sections assembled from the proofs and studies.

Each module of :mod:`sourceseek.report.sections` defines ``REPORT_SECTION = {"id": ..., "title":
..., "order": ...}`` and ``report_section(ctx) -> Section``.
:func:`build_report` discovers them, runs
them in the paper's order (by ``order``), and writes one folder: ``report.md``,
``report.tex``, ``results.json`` and ``figures/``. The folder is built in a
temporary directory and renamed into place at the end, so an interrupted run
leaves the previous report intact.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import pickle
import pkgutil
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType

from sourceseek import __version__
from sourceseek.core.errors import SourceseekError, UnknownNameError
from sourceseek.core.outputs import check_report_folder, write_report_marker
from sourceseek.core.paths import cache_dir, make_temp_dir, owned_name, remove_stale
from sourceseek.report.document import (
    Bullets,
    Code,
    Equation,
    Heading,
    Math,
    Num,
    Para,
    Table,
    iter_numbers,
    render_latex,
    render_markdown,
)
from sourceseek.report.frontpage import front_blocks, provenance

__all__ = [
    "ReportSummary",
    "Section",
    "SectionContext",
    "build_report",
    "discover_sections",
    "proof_blocks",
]

PAPER = ("T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, \"Source Seeking Control of "
         "Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors\"")


@dataclass
class SectionContext:
    """What a section builder gets.

    Attributes
    ----------
    quick : bool
        Reduced run (CI): fewer points, shorter horizons.
    out_dir : pathlib.Path
        The (temporary) report folder.
    figures_dir : pathlib.Path
        Where to save figures (``out_dir / "figures"``); save ``NAME.png`` and
        ``NAME.pdf`` and refer to ``figures/NAME`` in a Figure block.
    task_results : dict or None
        For a section whose script defines ``report_tasks(quick)`` and
        ``run_report_task(task_id, quick)``: the tasks' results by id when the
        report computed them in parallel (None otherwise).
    """

    quick: bool
    out_dir: Path
    figures_dir: Path
    task_results: dict | None = None


@dataclass
class Section:
    """One section of the report.

    Attributes
    ----------
    id : str
        Identifier, the key of its numbers in ``results.json``.
    title : str
        Heading.
    order : int
        Position (the paper's order).
    blocks : list
        Document blocks (:mod:`sourceseek.report.document`).
    results : dict
        Every number the section quotes, JSON-ready.
    elapsed_s : float
        Time it took [s].
    """

    id: str
    title: str
    order: int
    blocks: list = field(default_factory=list)
    results: dict = field(default_factory=dict)
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class SectionProvider:
    """A discovered section: its metadata and the builder to call."""

    id: str
    title: str
    order: int
    build: Callable[[SectionContext], Section]
    source: str
    tasks: Callable[[bool], list] | None = None


@dataclass
class ReportSummary:
    """What :func:`build_report` wrote.

    Attributes
    ----------
    out_dir : pathlib.Path
        The report folder.
    files : list of str
        Files written, relative to `out_dir`.
    sections : list of (str, float)
        Section ids and their run times [s].
    elapsed_s : float
        Total run time [s].
    pdf : bool
        Whether a PDF was compiled.
    numbers : list of (str, Num)
        Every number the report quotes: (section id, the Num block).
    section_blocks : dict
        ``{section id: its document blocks}``, in the report's order (render them with
        :func:`sourceseek.report.document.render_markdown`).
    """

    out_dir: Path
    files: list[str]
    sections: list[tuple[str, float]]
    elapsed_s: float
    pdf: bool = False
    numbers: list = field(default_factory=list)
    section_blocks: dict = field(default_factory=dict)


def to_latex_name(name: str) -> str:
    r"""LaTeX for a symbol name of the glossary (``z1_tilde`` -> ``\\tilde z_1``)."""
    import sympy as sp

    from sourceseek.symbolic.proof import to_latex

    return to_latex(sp.Symbol(name, real=True))


def proof_witnesses(proof) -> dict:
    """The witnesses of the failed steps, JSON-ready, for a section's results."""
    return {s.id: s.witness for s in proof.steps if s.status == "failed" and s.witness}


def proof_blocks(proof, section_id: str | None = None) -> list:
    """Document blocks for an executable proof: statement, steps, statuses.

    Parameters
    ----------
    proof : Proof
        A checked proof.
    section_id : str, optional
        The section's id: witnesses are then quoted as numbers of
        ``results.json`` under ``SECTION.witnesses.STEP`` (put
        :func:`proof_witnesses` there).

    Returns
    -------
    list
    """
    blocks: list = [
        Heading("Statement and hypotheses", 2),
        Para(["Statement. ", proof.statement]),
        Para(["Hypotheses:"]),
        Bullets([[h] for h in proof.hypotheses]),
        Para(["Reading: ", ", ".join(f"{k} = {v}" for k, v in proof.context.get(
            "reading", {}).items()), ". Potential: ", str(proof.context.get("J", "")), "."]),
        Heading("The steps at a glance", 2),
    ]
    rows = []
    for s in proof.steps:
        rows.append([Code(s.id), Code(s.label) if s.label else "\u2014", s.status, s.title])
    blocks.append(Table(["step", "paper label", "status", "claim"], rows,
                        widths=["0.18", "0.2", "0.11", "0.46"]))
    blocks.append(Heading("The steps, one by one", 2))
    for s in proof.steps:
        blocks.append(Heading(f"Step {s.id}: {s.status}", 3))
        blocks.append(Para([s.title, ". ", s.detail]))
        eq = s.equation_latex()
        if eq:
            blocks.append(Equation(eq, s.label))
        if s.status == "failed" and s.residual is not None:
            from sourceseek.symbolic.proof import to_latex

            blocks.append(Para(["Residual (lhs - rhs after simplification):"]))
            blocks.append(Equation(to_latex(s.residual)))
            if s.witness and section_id:
                base = f"{section_id}.witnesses.{s.id}"
                pt = s.witness["point"]
                parts: list[str | Math | Num] = ["Witness: at "]
                for j, (k, v) in enumerate(pt.items()):
                    parts += [", " if j else "", Math(to_latex_name(k)), " = ",
                              Num(f"{base}.point.{k}", v, ".3g")]
                parts += [" the residual is "]
                for j, r in enumerate(s.witness["residual"]):
                    parts += [", " if j else "", Num(f"{base}.residual[{j}]", r, ".4g")]
                blocks.append(Para([*parts, "."]))
        if s.finding:
            blocks.append(Para(["Finding: ", s.finding]))
    blocks.append(Heading("Conclusion", 2))
    blocks.append(Para([proof.conclusion]))
    return blocks


def _model_section(ctx: SectionContext) -> Section:
    """The model and the readings it exposes (built in)."""
    from sourceseek.core.readings import AMBIGUITIES, READING_OPTIONS, Reading
    from sourceseek.symbolic import model

    sec = Section("model", "The model and its readings", 10)
    g = model.gradient_closed_loop(None, Reading())
    esc = model.esc_closed_loop(None, Reading())
    from sourceseek.symbolic.proof import to_latex

    sec.blocks += [
        Para(["Every equation below is printed from the SymPy object the toolkit simulates and "
              "differentiates. The potential J is the undefined function J(z1, z2)."]),
        Heading("Projected gradient-ascent law", 2),
        Equation(r"\begin{bmatrix}\dot z_1\\ \dot z_2\\ \dot\theta\end{bmatrix} = "
                 + to_latex(g.rhs_matrix), "eq:closed_loop"),
        Para(["Reading: grad_perp = ", g.reading.grad_perp, "."]),
        Heading("ESC-based law with the washout state", 2),
        Equation(r"\begin{bmatrix}\dot z_1\\ \dot z_2\\ \dot\theta\\ \dot\eta\end{bmatrix} = "
                 + to_latex(esc.rhs_matrix), "eq:ESC_control_laws"),
        Para(["with ", Math(r"\Delta = " + to_latex(esc.signals["Delta"])),
              " (washout s/(s+h)); reading: ",
              ", ".join(f"{k} = {v}" for k, v in esc.reading.to_dict().items()), "."]),
        Heading("Readings and ambiguities found in the text", 2),
        Para(["Each reading is an option of every command (", Code("--reading key=value"),
              "); its values: ",
              "; ".join(f"{k}: {', '.join(v)}" for k, v in READING_OPTIONS.items()), "."]),
        Table(["key", "where", "what the text says", "toolkit default"],
              [[a.key, a.where, a.issue, a.default] for a in AMBIGUITIES],
              widths=["0.14", "0.2", "0.42", "0.19"]),
    ]
    sec.results = {"ambiguities": [a.key for a in AMBIGUITIES]}
    return sec


#: The packages whose modules may define a report section (``REPORT_SECTION``).
SECTION_PACKAGES = ("sourceseek.report.sections",)


def section_modules() -> list[ModuleType]:
    """Every module of :data:`SECTION_PACKAGES` that defines ``REPORT_SECTION``."""
    mods = []
    for pkg_name in SECTION_PACKAGES:
        pkg = importlib.import_module(pkg_name)
        for info in pkgutil.iter_modules(pkg.__path__):
            if info.name.startswith("_"):
                continue
            mod = importlib.import_module(f"{pkg_name}.{info.name}")
            if getattr(mod, "REPORT_SECTION", None) is not None:
                mods.append(mod)
    return mods


def discover_sections() -> list[SectionProvider]:
    """Every section the report can hold, sorted by the paper's order."""
    providers = [SectionProvider("model", "The model and its readings", 10, _model_section,
                                 "sourceseek.report.build")]
    for mod in section_modules():
        spec = mod.REPORT_SECTION
        tasks = getattr(mod, "report_tasks", None)
        providers.append(SectionProvider(spec["id"], spec["title"], int(spec["order"]),
                                         mod.report_section, mod.__name__,
                                         tasks if hasattr(mod, "run_report_task") else None))
    ids = [p.id for p in providers]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise RuntimeError(f"duplicate report section ids: {sorted(dup)}")
    return sorted(providers, key=lambda p: (p.order, p.id))


_PREAMBLE = r"""\documentclass[11pt]{article}
\usepackage[a4paper,margin=2.2cm]{geometry}
\usepackage{amsmath,amssymb}
\usepackage{booktabs,longtable,array}
\usepackage{graphicx}
\usepackage{adjustbox}
\usepackage[font=small]{caption}
\usepackage[T1]{fontenc}
\usepackage{lmodern}
\usepackage{microtype}
\usepackage{tocloft}
\usepackage{float}
\usepackage{pdflscape}
\usepackage[hidelinks]{hyperref}
\setlength{\emergencystretch}{3em}
\setlength{\cftsecnumwidth}{2.2em}
\setlength{\cftsubsecnumwidth}{3.4em}
\setcounter{tocdepth}{2}
\allowdisplaybreaks
"""


def _write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")


def _json_default(o):
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:  # pragma: no cover
        pass
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def _code_hash() -> str:
    """Hash of the package's source (every section, proof and figure module is in it)."""
    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parent.parent
    files = sorted(pkg.rglob("*.py")) + sorted(pkg.rglob("*.c")) + sorted(pkg.rglob("*.jinja"))
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:20]


def software_versions() -> dict[str, str]:
    """Versions of Python and of every library the report's computations use."""
    import importlib.metadata as md

    out = {"python": sys.version.split()[0], "sourceseek": __version__,
           "platform": platform.platform(), "cpus": str(os.cpu_count())}
    for name in ("sympy", "casadi", "numpy", "scipy", "control", "matplotlib", "python-flint",
                 "dask", "distributed"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    out["latex"] = _latex_engine() or "none"
    return out


def _latex_engine() -> str | None:
    for exe in ("latexmk", "pdflatex"):
        if shutil.which(exe):
            return exe
    return None


def _compile_pdf(tmp: Path) -> tuple[bool, str]:
    """Compile report.tex to report.pdf in `tmp`; return (ok, message)."""
    engine = _latex_engine()
    if engine is None:
        return False, ("no LaTeX engine found: report.pdf not built (on Debian: apt-get install "
                       "texlive-latex-recommended texlive-latex-extra latexmk lmodern)")
    if engine == "latexmk":
        cmd = ["latexmk", "-pdf", "-interaction=nonstopmode", "-halt-on-error", "-quiet",
               "report.tex"]
        runs = [cmd]
    else:
        cmd = ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "report.tex"]
        runs = [cmd, cmd]
    for c in runs:
        try:
            p = subprocess.run(c, cwd=tmp, capture_output=True, text=True, timeout=300)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return False, f"LaTeX failed to run: {exc}"
        if p.returncode != 0:
            log = tmp / "report.log"
            text = log.read_text(errors="replace") if log.exists() else p.stdout + p.stderr
            _clean_latex(tmp)
            (tmp / "report.latex.log").write_text(text)
            first = next((ln for ln in text.splitlines() if ln.startswith("!")), "see the log")
            return False, f"LaTeX failed ({first.strip()}): see report.latex.log"
    log = tmp / "report.log"
    if log.exists():  # kept: the layout checks read it (overfull boxes, figure scales)
        (tmp / "report.latex.log").write_text(log.read_text(errors="replace"))
    _clean_latex(tmp)
    return (tmp / "report.pdf").is_file(), "report.pdf compiled"


def _clean_latex(tmp: Path) -> None:
    for ext in (".aux", ".fls", ".fdb_latexmk", ".out", ".toc", ".log"):
        f = tmp / f"report{ext}"
        if f.exists():
            f.unlink()


def _appendix_section(ctx: SectionContext, sections: list[Section], *, command: str,
                      cached: set[str], wall_s: float = 0.0, jobs: int = 1) -> Section:
    from sourceseek.report.document import Para

    sec = Section("appendix", "Appendix: software, command, seeds, run times", 99)
    versions = software_versions()
    seeds = {}
    for s in sections:
        stack = [(s.id, s.results)]
        while stack:
            path, obj = stack.pop()
            if isinstance(obj, dict):
                for k, v in obj.items():
                    if k in ("seed", "seeds") and isinstance(v, (int, list)):
                        seeds[f"{path}.{k}"] = v
                    else:
                        stack.append((f"{path}.{k}", v))
    times = {s.id: round(s.elapsed_s, 3) for s in sections}
    sec.results = {"versions": versions, "command": command, "quick": ctx.quick,
                   "seeds": seeds, "section_times_s": times, "cached_sections": sorted(cached),
                   "sections_wall_time_s": round(wall_s, 3), "jobs": jobs}
    sec.blocks = [
        Para(["Command: ", Code(command or "sourceseek report"), ". ",
              "Quick run." if ctx.quick else "Full run.", " Cached sections (reused because "
              "neither the code nor the parameters changed; `--fresh` recomputes): ",
              ", ".join(sorted(cached)) or "none", "."]),
        Table(["software", "version"], [[k, v] for k, v in versions.items()]),
        Para(["All sections took ", Num("appendix.sections_wall_time_s", round(wall_s, 3), ".3g",
                                        "s"),
              " of wall-clock time, built ", Num("appendix.jobs", jobs, "d"),
              " at a time (the PDF compiles after this appendix is written). Per section:"]),
        Table(["section", "run time [s]"],
              [[k, Num(f"appendix.section_times_s.{k}", v, ".3g")] for k, v in times.items()]),
        Para(["Seeds: ", ", ".join(f"{k} = {v}" for k, v in sorted(seeds.items())) or
              "no section drew random numbers", "."]),
    ]
    return sec


def build_report(
    out: str | os.PathLike = "report",
    *,
    quick: bool = False,
    only: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
    command: str = "",
    fresh: bool = False,
    pdf: bool = True,
    jobs: int | None = None,
    force: bool = False,
) -> ReportSummary:
    """Run every proof and study and write the report folder.

    Parameters
    ----------
    out : path-like
        The report folder (replaced atomically at the end).
    quick : bool
        Reduced run (CI).
    only : sequence of str, optional
        Section ids to include (default: all).
    progress : callable, optional
        Called with one line per finished section (id, time, source).
    command : str
        The command line, for the appendix.
    fresh : bool
        Recompute every section (ignore cached results).
    pdf : bool
        Compile report.pdf when a LaTeX engine is installed.
    jobs : int, optional
        Sections built at once, each in its own process (default: the usable
        cores, at most 2; 1 builds them in this process, in order).
    force : bool
        Replace `out` even when it is not a previous sourceseek report. Without
        it, an existing `out` that is neither empty nor a report (recognized by
        :data:`sourceseek.core.outputs.REPORT_MARKER`) is refused before any work.

    Returns
    -------
    ReportSummary

    Raises
    ------
    sourceseek.core.outputs.OutputExistsError
        If `out` exists and is not a report folder (and `force` is false).
    """
    start = time.perf_counter()
    if jobs is None:
        jobs = min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                   else (os.cpu_count() or 1))
    out_dir = Path(out).resolve()
    check_report_folder(out_dir, force=force)
    providers = discover_sections()
    if only:
        known = {p.id for p in providers}
        unknown = [s for s in only if s not in known]
        if unknown:
            raise UnknownNameError(
                f"unknown report section {unknown[0]!r} (known: {', '.join(sorted(known))})")
        providers = [p for p in providers if p.id in set(only)]
    parent = out_dir.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        # a build killed with SIGKILL leaves its temporary folder: its owner is gone
        for stale in (f".{out_dir.name}.tmp-", f".{out_dir.name}.old-"):
            remove_stale(parent, stale)
        tmp = parent / owned_name(f".{out_dir.name}.tmp-")
        tmp.mkdir(mode=0o755)
        os.chmod(tmp, 0o755)
    except OSError as exc:
        raise SourceseekError(f"cannot write the report folder {out_dir}: {exc.strerror}") from None
    restore = _sigterm_as_interrupt()
    # the sections' worker processes share their simulation runs through this folder
    # (sourceseek.studies.sec5.SHARED_MEMO_ENV); it lives as long as this build
    from sourceseek.studies.sec5 import SHARED_MEMO_ENV

    memo_prev = os.environ.get(SHARED_MEMO_ENV)
    memo_dir = str(make_temp_dir("runs-"))
    os.environ[SHARED_MEMO_ENV] = memo_dir
    try:
        ctx = SectionContext(quick=quick, out_dir=tmp, figures_dir=tmp / "figures")
        ctx.figures_dir.mkdir()
        sections: list[Section] = []
        cached: set[str] = set()
        if len(providers) <= 3:  # a worker's start-up costs more than a small report
            jobs = 1
        t_sections = time.perf_counter()
        built = _build_all(providers, ctx, fresh, jobs, progress)
        wall_sections = time.perf_counter() - t_sections
        for p in providers:
            sec, was_cached = built[p.id]
            if was_cached:
                cached.add(p.id)
            sections.append(sec)
        sections.append(_appendix_section(ctx, sections, command=command, cached=cached,
                                          wall_s=wall_sections, jobs=jobs))
        prov = provenance()
        front, derived = front_blocks({s.id: s.results for s in sections}, prov, quick=quick)
        sections.insert(0, Section("findings", "Findings", 0, front, derived))
        results = {s.id: s.results for s in sections}
        body_md = [f"# sourceseek derivation report\n\nFor {PAPER}. Generated by sourceseek "
                   f"{__version__}{' (quick run)' if quick else ''} on {prov['date']}.\n"]
        body_tex = []
        for s in sections:
            blocks = [Heading(s.title, 1, label=s.id), *s.blocks]
            body_md.append(render_markdown(blocks))
            body_tex.append(render_latex(blocks))
        (tmp / "report.md").write_text("\n".join(body_md))
        tex = (_PREAMBLE + "\\title{sourceseek derivation report}\n"
               + "\\author{generated by sourceseek " + __version__
               + (" (quick run)" if quick else "") + "}\n\\date{" + prov["date"] + "}\n"
               + "\\begin{document}\n\\maketitle\n\\thispagestyle{empty}\n\\noindent For "
               + PAPER.replace('"', "''") + ".\n\n" + body_tex[0]
               + "\n\\clearpage\n\\tableofcontents\n\\clearpage\n\n" + "\n".join(body_tex[1:])
               + "\\end{document}\n")
        (tmp / "report.tex").write_text(tex)
        _write_json(tmp / "results.json", results)
        made_pdf, pdf_msg = _compile_pdf(tmp) if pdf else (False, "PDF not requested")
        if progress:
            progress(pdf_msg)
        write_report_marker(tmp, version=__version__, quick=quick)
        files = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file())
        check_report_folder(out_dir, force=force)  # the target may have changed meanwhile
        _replace_dir(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        restore()
        shutil.rmtree(memo_dir, ignore_errors=True)
        if memo_prev is None:
            os.environ.pop(SHARED_MEMO_ENV, None)
        else:
            os.environ[SHARED_MEMO_ENV] = memo_prev
    numbers = [(s.id, n) for s in sections for n in iter_numbers(s.blocks)]
    return ReportSummary(out_dir, files, [(s.id, s.elapsed_s) for s in sections],
                         time.perf_counter() - start, made_pdf, numbers,
                         {s.id: list(s.blocks) for s in sections})


#: Sections that take longest in a full run: started first when sections run in parallel.
_LONG_FIRST = ("claims_audit", "averaging", "peer_comparison", "reproduced_figures", "basins",
               "lab_montecarlo", "prop2", "drive")


def _build_all(providers, ctx, fresh, jobs, progress) -> dict[str, tuple[Section, bool]]:
    """Build every section, `jobs` at a time (each in a fresh process when jobs > 1)."""
    out: dict[str, tuple[Section, bool]] = {}

    def report_line(p, sec, was_cached):
        if progress:
            tag = " (cached)" if was_cached else ""
            progress(f"{p.id:<24} {sec.elapsed_s:7.1f} s{tag}  ({p.source})")

    if jobs <= 1 or len(providers) <= 1:
        for p in providers:
            out[p.id] = _timed_build(p, ctx, fresh)
            report_line(p, *out[p.id])
        return out
    import concurrent.futures as cf
    import multiprocessing as mp

    by_id = {p.id: p for p in providers}
    pending: dict[str, set] = {}  # section id -> task ids still running
    task_results: dict[str, dict] = {}
    todo: list = []  # (kind, section id, task id), longest first
    for p in sorted(providers, key=lambda p: (_LONG_FIRST.index(p.id) if p.id in _LONG_FIRST
                                              else len(_LONG_FIRST), p.order)):
        hit = None if fresh else _cached_section(p, ctx)
        if hit is not None:
            out[p.id] = (hit, True)
            report_line(p, hit, True)
        elif p.tasks is not None and p.tasks(ctx.quick):
            ids = list(p.tasks(ctx.quick))
            pending[p.id] = set(ids)
            task_results[p.id] = {}
            todo += [("task", p.id, t) for t in ids]
        else:
            todo.append(("section", p.id, None))
    tasks_first = [x for x in todo if x[0] == "task"] + [x for x in todo if x[0] == "section"]
    t_start: dict[str, float] = {}
    with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"),
                                initializer=die_with_parent) as pool:
        futures = {}

        def submit(kind, sid, tid, results=None):
            t_start[sid] = t_start.get(sid, time.perf_counter())
            if kind == "task":
                f = pool.submit(_task_worker, sid, tid, ctx.quick)
            else:
                f = pool.submit(_section_worker, sid, ctx.quick, str(ctx.out_dir), fresh,
                                results)
            futures[f] = (kind, sid, tid)

        for kind, sid, tid in tasks_first:
            submit(kind, sid, tid)
        try:
            while futures:
                done, _ = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    kind, sid, tid = futures.pop(fut)
                    if kind == "task":
                        task_results[sid][tid] = fut.result()
                        pending[sid].discard(tid)
                        if not pending[sid]:
                            submit("section", sid, None, task_results[sid])
                    else:
                        sec, was_cached = fut.result()
                        if not was_cached and sid in pending:
                            sec.elapsed_s = time.perf_counter() - t_start[sid]
                        out[sid] = (sec, was_cached)
                        report_line(by_id[sid], sec, was_cached)
        except BaseException:
            for f in futures:
                f.cancel()
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            raise
    return out


def die_with_parent() -> None:
    """In a worker process: ask the kernel to kill it when its parent dies (Linux).

    A report killed with SIGKILL then leaves no worker running; where the call is not
    available the worker still stops once it finds its parent gone (the pool's pipes close).
    """
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: nothing to ask
        return
    if os.getppid() == 1:  # the parent died before the request took effect
        os._exit(1)


def _task_worker(section_id: str, task_id: str, quick: bool):
    """Run one task of a section in a worker process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for mod in section_modules():
        if mod.REPORT_SECTION["id"] == section_id:
            return mod.run_report_task(task_id, quick)
    raise UnknownNameError(f"no report section {section_id!r}")


def _section_worker(section_id: str, quick: bool, out_dir: str, fresh: bool,
                    task_results: dict | None = None) -> tuple[Section, bool]:
    """Build one section in a worker process (it rediscovers the sections by id)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides about interruptions
    providers = {p.id: p for p in discover_sections()}
    tmp = Path(out_dir)
    ctx = SectionContext(quick=quick, out_dir=tmp, figures_dir=tmp / "figures",
                         task_results=task_results)
    return _timed_build(providers[section_id], ctx, fresh=True if task_results else fresh)


def _timed_build(p: SectionProvider, ctx: SectionContext, fresh: bool) -> tuple[Section, bool]:
    t0 = time.perf_counter()
    sec, was_cached = _build_section(p, ctx, fresh)
    if not was_cached:
        sec.elapsed_s = time.perf_counter() - t0
    return sec, was_cached


#: Environment settings that can change a section's results (a symbolic step that runs out of
#: time is undecided; without a C compiler the integrator differs): part of the cache key.
RESULT_SETTINGS = ("SOURCESEEK_SYMBOLIC_TIMEOUT", "SOURCESEEK_CC")


def _cache_entry(p: SectionProvider, ctx: SectionContext) -> Path:
    """The cache folder of section `p` for this code, quick flag and library versions."""
    versions = software_versions()
    settings = {k: os.environ.get(k) for k in RESULT_SETTINGS}
    key = hashlib.sha256(json.dumps([p.id, ctx.quick, _code_hash(), versions, settings],
                                    sort_keys=True).encode()).hexdigest()[:24]
    return cache_dir() / "report" / f"{p.id}-{key}"


def _cached_section(p: SectionProvider, ctx: SectionContext) -> Section | None:
    """The cached section (its figures copied into the report), or None."""
    cdir = _cache_entry(p, ctx)
    if not (cdir / "section.pkl").is_file():
        return None
    try:
        with open(cdir / "section.pkl", "rb") as fh:
            sec = pickle.load(fh)
        for f in (cdir / "figures").glob("*"):
            shutil.copy2(f, ctx.figures_dir / f.name)
        return sec
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError):
        shutil.rmtree(cdir, ignore_errors=True)
        return None


def _build_section(p: SectionProvider, ctx: SectionContext, fresh: bool) -> tuple[Section, bool]:
    """Build one section, or reuse its cached result (keyed by code, quick flag, versions)."""
    cdir = _cache_entry(p, ctx)
    if not fresh:
        hit = _cached_section(p, ctx)
        if hit is not None:
            return hit, True
    # the section writes its figures into a folder of its own (sections may run in parallel),
    # then they move into the report's figures/
    private = Path(tempfile.mkdtemp(prefix=f".figures-{p.id}-", dir=ctx.out_dir))
    sec = p.build(replace(ctx, figures_dir=private))
    made = sorted(private.iterdir())
    for f in made:
        os.replace(f, ctx.figures_dir / f.name)
    shutil.rmtree(private, ignore_errors=True)
    made = [ctx.figures_dir / f.name for f in made]
    try:  # write the cache entry atomically: a temporary folder, then a rename
        cdir.parent.mkdir(parents=True, exist_ok=True)
        tmpc = Path(tempfile.mkdtemp(prefix=f".{p.id}-", dir=cdir.parent))
        (tmpc / "figures").mkdir()
        for f in made:
            shutil.copy2(f, tmpc / "figures" / f.name)
        with open(tmpc / "section.pkl", "wb") as fh:
            pickle.dump(sec, fh)
        if cdir.exists():
            shutil.rmtree(cdir)
        os.rename(tmpc, cdir)
    except OSError:
        pass  # a cache that cannot be written is only a missed speed-up
    return sec, False


def _sigterm_as_interrupt() -> Callable[[], None]:
    """Turn SIGTERM into KeyboardInterrupt while the report is built (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):
        return lambda: None

    def restore() -> None:
        signal.signal(signal.SIGTERM, old)

    return restore


def _replace_dir(new: Path, target: Path) -> None:
    """Move `new` to `target`, replacing it; the old folder survives until the swap."""
    old = None
    if os.path.lexists(target):  # checked by check_report_folder: a report, or --force
        old = target.with_name(owned_name(f".{target.name}.old-"))
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old)
        elif os.path.lexists(old):
            old.unlink()
        os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        if old is not None:
            os.rename(old, target)
        raise
    if old is not None:
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)

