"""The report's first page: what was verified, refuted and corrected, and how to cite it.

Each headline finding is one sentence computed from the results of the section
that made it (never typed here): its numbers are quoted from ``results.json``
(under ``findings`` for the counts this page derives), it links to its section
and names the command that reproduces it. Then the provenance of the report
(version, git commit, date, machine) and a BibTeX entry.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sourceseek.report.document import (
    Code,
    Heading,
    Inline,
    Math,
    Num,
    Para,
    Ref,
    Table,
    Verbatim,
)

__all__ = ["Finding", "FINDINGS", "findings", "front_blocks", "provenance", "bibtex"]


@dataclass(frozen=True)
class Finding:
    """One headline finding.

    Attributes
    ----------
    kind : str
        ``verified``, ``refuted`` or ``corrected``.
    parts : list
        The sentence (inline parts; every number a :class:`Num`).
    section : str
        The id of the section that shows it.
    command : str
        The command that reproduces it.
    """

    kind: str
    parts: list
    section: str
    command: str


Results = Mapping[str, Any]


def _prop1(r: Results, put) -> Finding | None:
    p = r["prop1"]
    steps = p["steps"]
    checked = [k for k, v in steps.items() if v in ("verified", "failed")]
    ok = [k for k in checked if steps[k] == "verified"]
    parts = ["Proposition 1's proof holds step by step: ",
             put("prop1_verified_steps", len(ok), "d"), " of ",
             put("prop1_checked_steps", len(checked), "d"),
             " checked steps verified by SymPy for an undefined potential, the rest being its "
             "definitions and hypotheses."]
    if p.get("plus90_failed_steps"):
        parts += [" Under the other reading of the perpendicular gradient the step ",
                  Code(", ".join(p["plus90_failed_steps"])), " fails."]
    return Finding("verified" if p["verified"] else "refuted", parts, "prop1",
                   "sourceseek prove prop1")


def _prop2(r: Results, put) -> Finding | None:
    p = r["prop2"]
    checked = [k for k, v in p["steps"].items() if v in ("verified", "failed")]
    failed = p.get("failed_steps", [])
    return Finding(
        "refuted" if failed else "verified",
        ["The Appendix's proof of Proposition 2 does not follow as printed: ",
         put("prop2_failed_steps", len(failed), "d"), " of ",
         put("prop2_checked_steps", len(checked), "d"),
         " checked steps fail, each with a witness point, and the heading is not a slow "
         "variable (it turns ", Num("prop2.slowness_measurement.heading_turns_per_period_mean",
                                   p["slowness_measurement"]["heading_turns_per_period_mean"],
                                   ".3g"),
         " times per dither period)."], "prop2", "sourceseek prove prop2")


def _averaging(r: Results, put) -> Finding | None:
    a = r["averaging"].get("steady")
    if not a or not a.get("omega0"):
        return None
    k = "averaging.steady"
    i = len(a["omega0"]) - 1
    if a["error_paper"][i] is None or a["error_corrected"][i] is None:
        return None
    return Finding(
        "corrected",
        ["The paper's averaged system does not track the ESC loop: at ",
         Num(f"{k}.omega0[{i}]", a["omega0"][i], "g", "rad/s"), " its error is still ",
         Num(f"{k}.error_paper[{i}]", a["error_paper"][i], ".3g", "m"),
         " (tail order ", Num(f"{k}.order_paper_tail", a["order_paper_tail"], ".3g"),
         "); the toolkit's corrected phase-locked model errs by ",
         Num(f"{k}.error_corrected[{i}]", a["error_corrected"][i], ".3g", "m"),
         " (tail order ", Num(f"{k}.order_corrected_tail", a["order_corrected_tail"], ".3g"),
         ")."], "averaging", "sourceseek averaging --reading washout_init=steady")


def _certification(r: Results, put) -> Finding | None:
    rows = r["certification"]["paper"]
    wrong = [x for x in rows if x["status"] == "fails"]
    names = sorted({f"{x['field']}: {x['check']}" for x in wrong})
    return Finding(
        "refuted" if wrong else "verified",
        ["Of the hypotheses the paper asserts for its own fields, ",
         put("hypotheses_failing", len(wrong), "d"), " of ",
         put("hypotheses_checked", len(rows), "d"),
         " fail when checked over the whole plane by exact algebra or interval arithmetic",
         *([" (", Code("; ".join(names)), ")"] if names else []), "."],
        "certification", "sourceseek check --field cubic_valley")


def _audit(r: Results, put) -> Finding | None:
    c = r["claims_audit"]["counts"]
    k = "claims_audit.counts"
    total = sum(c.values())
    return Finding(
        "refuted" if c.get("refuted") else "verified",
        ["Of the paper's ", put("claims_tested", total, "d"), " claims tested, ",
         Num(f"{k}.confirmed", c.get("confirmed", 0), "d"), " are confirmed, ",
         Num(f"{k}.refuted", c.get("refuted", 0), "d"), " refuted, ",
         Num(f"{k}.holds only under", c.get("holds only under", 0), "d"),
         " hold only under one reading of an ambiguous passage and ",
         Num(f"{k}.not testable here", c.get("not testable here", 0), "d"),
         " are not testable here."], "claims_audit", "sourceseek audit")


def _drive(r: Results, put) -> Finding | None:
    f = r["drive"]["findings"]
    return Finding(
        "corrected",
        ["Through the Nexus wheel loops the ESC loop converges up to ",
         Num("drive.findings.largest_converged", f["largest_converged"], "g", "rad/s"),
         " and fails from ", Num("drive.findings.smallest_failed", f["smallest_failed"], "g",
                                 "rad/s"),
         ": the wheel-speed demand grows with the dither frequency, and the trend in "
         "the settling time reverses (Kendall's ", Math(r"\tau"), " = ",
         Num("drive.findings.kendall_tau_ideal", f["kendall_tau_ideal"], ".2g"),
         " without the drive, ", Num("drive.findings.kendall_tau_drive", f["kendall_tau_drive"],
                                     ".2g"), " through it)."], "drive", "sourceseek drive")


def _fan(r: Results, put) -> Finding | None:
    f = r["fan_field"]
    return Finding(
        "corrected",
        ["The fitted fan field is not concave: its wind speed has a valley at ",
         Num("fan_field.valley_d", f["valley_d"], ".3g", "m"), " and a ridge at ",
         Num("fan_field.ridge_d", f["ridge_d"], ".3g", "m"),
         " from the fan, and the upwind direction points against the gradient on ",
         Num("fan_field.sign_relation.fail_fraction", f["sign_relation"]["fail_fraction"],
             ".2%"), " of the mapped area."], "fan_field", "sourceseek lab")


#: The headline findings, in the order page one lists them: (section id, maker).
FINDINGS: tuple[tuple[str, Callable[..., Finding | None]], ...] = (
    ("prop1", _prop1), ("prop2", _prop2), ("averaging", _averaging),
    ("certification", _certification), ("claims_audit", _audit), ("drive", _drive),
    ("fan_field", _fan),
)


def findings(results: Results) -> tuple[list[Finding], dict]:
    """The headline findings of the sections present in `results`.

    Parameters
    ----------
    results : mapping
        ``results.json`` as a dict: ``{section id: section results}``.

    Returns
    -------
    list of Finding
        One per section of :data:`FINDINGS` that is in `results`.
    dict
        The counts the sentences derive from the results (``results.json["findings"]``).
    """
    derived: dict = {}

    def put(key, value, fmt):
        derived[key] = value
        return Num(f"findings.{key}", value, fmt)

    out = []
    for sid, make in FINDINGS:
        if sid in results:
            f = make(results, put)
            if f is not None:
                out.append(f)
    return out, derived


def _git_commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=10)
        if rev.returncode != 0:
            return "not from a git checkout"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, timeout=10)
        mark = " (with uncommitted changes)" if dirty.stdout.strip() else ""
        return rev.stdout.strip() + mark
    except (OSError, subprocess.TimeoutExpired):
        return "not from a git checkout"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> dict[str, str]:
    """Where and when this report is made: version, git commit, date, machine.

    Returns
    -------
    dict
        ``version``, ``commit`` (a hash, or "not from a git checkout"), ``date``
        (UTC, ISO 8601), ``machine`` (CPU, cores, operating system), ``python``.
    """
    from sourceseek import __version__

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0)
    return {"version": __version__, "commit": _git_commit(),
            "date": now.isoformat().replace("+00:00", "Z"),
            "machine": f"{_cpu()}, {cores} cores, {platform.system()} {platform.release()}",
            "python": platform.python_version()}


def bibtex(prov: Mapping[str, str]) -> str:
    """A BibTeX entry for citing the report made with `prov` (:func:`provenance`)."""
    commit = prov["commit"].split()[0] if not prov["commit"].startswith("not") else ""
    year = prov["date"][:4]
    note = f"sourceseek {prov['version']}" + (f", commit {commit[:12]}" if commit else "")
    return ("@techreport{sourceseek_report_" + year + ",\n"
            "  title       = {Machine-checked derivation report for ``Source Seeking\n"
            "                 Control of Unicycle Robots with 3D-printed Flexible\n"
            "                 Piezoresistive Sensors''},\n"
            "  author      = {{sourceseek developers}},\n"
            "  institution = {sourceseek},\n"
            f"  year        = {{{year}}},\n"
            f"  note        = {{{note};\n                 generated {prov['date']}}},\n"
            "}\n")


_KIND_TITLE = {"verified": "Verified", "refuted": "Refuted", "corrected": "Corrected"}


def front_blocks(results: Results, prov: Mapping[str, str], *, quick: bool) -> tuple[list, dict]:
    """The blocks of page one, and the numbers it derives (``results.json["findings"]``).

    Parameters
    ----------
    results : mapping
        ``{section id: section results}``.
    prov : mapping
        :func:`provenance`.
    quick : bool
        Whether this is a quick run (then said on the page).

    Returns
    -------
    list
        Document blocks.
    dict
        JSON-ready numbers the sentences quote, and the provenance (``provenance``).
    """
    found, derived = findings(results)
    derived["provenance"] = dict(prov)
    blocks: list = [Para([
        "What this report found, each finding computed by the run that made this document; "
        "the section that shows it and the command that reproduces it follow each sentence.",
        " This is a quick run: sizes are reduced, and some verdicts are undetermined for want "
        "of data." if quick else ""])]
    rows: list[list[Inline | list[Inline]]] = []
    for f in found:
        rows.append([_KIND_TITLE[f.kind], [*f.parts, " (", Ref(f.section, "section"), ")"],
                     Code(f.command)])
    if rows:
        blocks.append(Table(["verdict", "finding", "reproduce with"], rows,
                            widths=["0.12", "0.6", "0.23"]))
    blocks.append(Heading("About this report", 2))
    blocks.append(Table(["", ""], [
        ["version", f"sourceseek {prov['version']}"], ["git commit", Code(prov["commit"])],
        ["date", Code(prov["date"])], ["machine", prov["machine"]], ["Python", prov["python"]],
    ], widths=["0.18", "0.77"]))
    blocks.append(Para(["To cite this report:"]))
    blocks.append(Verbatim(bibtex(prov), "bibtex"))
    return blocks, derived
