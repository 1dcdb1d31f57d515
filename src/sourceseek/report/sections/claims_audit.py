"""Report section: the claims audit, every claim of the paper with a computed verdict.

Runs :func:`sourceseek.studies.audit.run_audit` and writes the table of claims: where
each is made, what was run, the numbers, the verdict and the reading(s) under
which it holds; then one subsection per claim with its evidence under the
paper's reading and under the reading that reproduces it, beside the figures
it bears on. Every number is in ``results.json`` under ``claims_audit``.

Run standalone: ``python analysis/claims_audit.py [--quick] [--json]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import sys
from collections import Counter

from sourceseek.core.params import TS_FRACTION
from sourceseek.report.sections import script_arguments
from sourceseek.studies import audit as A
from sourceseek.studies import sec5 as R

REPORT_SECTION = {"id": "claims_audit",
                  "title": "Claims audit: every claim of the paper, tested under every reading",
                  "order": 80}
#: Evidence rows shown per claim in the report (all of them are in results.json).
MAX_ROWS = 40


def report_tasks(quick: bool) -> list[str]:
    """The audit's independent pieces of work (one per claim), for parallel report builds.

    In a quick run as in a full one: the claims that share runs share them through the
    report's run memo (:data:`sourceseek.studies.sec5.SHARED_MEMO_ENV`), whichever worker
    process makes them first; the section itself is then built after its tasks, when the
    figures it shows have been drawn by the section on Sec. V (:func:`_figure_files`).
    """
    return [i for i in A.claim_ids() if not (quick and A.CLAIMS[i].full_only)]


def run_report_task(task_id: str, quick: bool):
    """Run one claim (a task of :func:`report_tasks`); the result is picklable."""
    return A.run_claim(task_id, quick=quick)


def run(*, quick: bool = False, precomputed: dict | None = None) -> dict:
    """Run the audit.

    Parameters
    ----------
    quick : bool
        Reduced runs (:func:`sourceseek.studies.sec5.study_sizes`); the claims
        whose computation has no reduced form are left out and listed.
    precomputed : dict, optional
        Claim results already computed (by id), e.g. in parallel by the report.

    Returns
    -------
    dict
        ``claims`` (one JSON-ready dict per claim, in the paper's order),
        ``counts`` (claims per verdict), ``omitted`` (claim ids left out of a
        quick run), ``sizes``, ``alpha``, ``ts_fraction``.
    """
    if precomputed:
        ids = [i for i in A.claim_ids() if not (quick and A.CLAIMS[i].full_only)]
        results = [precomputed[i] if i in precomputed else A.run_claim(i, quick=quick)
                   for i in ids]
    else:
        results = A.run_audit(quick=quick)
    counts = Counter(r.verdict.split(" reading")[0] for r in results)
    return {"claims": [r.details() for r in results], "counts": dict(counts),
            "omitted": A.quick_omitted() if quick else [],
            "sizes": R.study_sizes(quick).to_dict(), "alpha": A.ALPHA,
            "ts_fraction": TS_FRACTION, "ts_percent": 100 * TS_FRACTION}


def _value(e: dict, key: str):
    from sourceseek.report.document import Num

    v = e["value"]
    unit = "" if e["unit"] in ("", "1") else e["unit"]
    if v is None:
        return "undefined (not reached, or failed)"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return Num(key, v, ".4g", unit)
    return str(v) + (f" {unit}" if unit else "")


#: The summary table quotes at most this many headline numbers per claim; the claim's own
#: subsection lists all of its evidence.
HEADLINE_CELL_MAX = 3


def _numbers_cell(c: dict, i: int, sid: str) -> list:
    parts: list = []
    shown = c["headline"][:HEADLINE_CELL_MAX]
    for k, e in enumerate(shown):
        j = next((j for j, x in enumerate(c["evidence"]) if x == e), None)
        key = (f"{sid}.claims.{i}.evidence.{j}.value" if j is not None
               else f"{sid}.claims.{i}.headline.{k}.value")
        parts += [e["what"], " = ", _value(e, key)]
        if e["reading"]:
            parts += [" [", e["reading"], "]"]
        parts.append("; " if k < len(shown) - 1 else "")
    more = len(c["headline"]) - len(shown)
    if more > 0:
        parts.append("; more in the claim's subsection")
    return parts or ["see below"]


def report_section(ctx):
    """The report section: the table of claims, then each claim with its evidence."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import Code, Figure, Heading, Num, Para, Table

    sid = REPORT_SECTION["id"]
    sec = Section(sid, REPORT_SECTION["title"], REPORT_SECTION["order"])
    res = run(quick=ctx.quick, precomputed=getattr(ctx, "task_results", None))
    sec.results = res
    sec.blocks.append(Para([
        "Each claim is tested by the computation named in its row, under every reading the "
        "model exposes for its law (the gradient law: grad_perp; the ESC law: grad_perp x "
        "dither_amplitude x washout_init) and, for claims about the settling time, under both "
        "definitions of T_s. Verdicts: confirmed (holds under the paper's reading), holds only "
        "under reading ... (fails as written, holds under the readings named: the reading that "
        "reproduces the paper), refuted (holds under none), not testable here. Criteria, fixed "
        "for every claim: a robot reaches the source when it enters the ball of ",
        Num(f"{sid}.ts_percent", res["ts_percent"], "g", "%"),
        " of its initial distance and stays there to the end of the horizon; 'faster' and "
        "'slower' are rank statements (Spearman's rank correlation at level ",
        Num(f"{sid}.alpha", res["alpha"], "g"), ", or the strict order of a handful of runs). "
        "The computations are in ", Code("sourceseek.studies.audit"), "; ", Code("sourceseek audit "
                                                                         "--json"),
        " prints the same verdicts."]))
    counts = res["counts"]
    sec.blocks.append(Para(["Verdicts: "] + sum(
        ([f"{v}: ", Num(f"{sid}.counts.{v}", n, "d"), "; "] for v, n in counts.items()), [])
        + ([" left out of this quick run (no reduced form): ", ", ".join(res["omitted"]), "."]
           if res["omitted"] else [])))
    rows = []
    for i, c in enumerate(res["claims"]):
        rows.append([c["id"], c["section"], c["claim"], c["verdict"], c["reading"],
                     _numbers_cell(c, i, sid)])
    sec.blocks.append(Table(["claim", "where", "the paper says", "verdict", "holds under",
                             "key numbers"], rows,
                            widths=["0.12", "0.12", "0.22", "0.1", "0.12", "0.27"]))
    for i, c in enumerate(res["claims"]):
        sec.blocks.append(Heading(c["id"], 2))
        sec.blocks.append(Para(["The paper (", c["section"], "): ", c["claim"]]))
        sec.blocks.append(Para(["What was run: ", c["method"]]))
        sec.blocks.append(Para(["Verdict: ", c["verdict"], ". Holds under: ", c["reading"],
                                ". Time: ", Num(f"{sid}.claims.{i}.elapsed_s", c["elapsed_s"],
                                                ".3g", "s"), "."]))
        if c["per_reading"] and len(c["per_reading"]) > 1:
            sec.blocks.append(Table(["reading", "holds"],
                                    [[p["reading"], "yes" if p["holds"] else "no"]
                                     for p in c["per_reading"]], widths=["0.75", "0.15"]))
        shown = _shown_readings(c)
        ev = [(j, e) for j, e in enumerate(c["evidence"]) if not e["reading"]
              or e["reading"] in shown]
        ev_rows = [[e["what"], _value(e, f"{sid}.claims.{i}.evidence.{j}.value"),
                    e["reading"] or "all"] for j, e in ev[:MAX_ROWS]]
        if ev_rows:
            note = ("" if len(ev) <= MAX_ROWS else
                    f" (the first {MAX_ROWS} rows; all are in results.json)")
            sec.blocks.append(Para(["Evidence under the paper's reading and the reading(s) "
                                    "under which the claim holds" + note + ":"]))
            sec.blocks.append(Table(["quantity", "value", "reading"], ev_rows,
                                    widths=["0.5", "0.17", "0.28"]))
        for name in c["figures"]:
            spec = R.get_figure(name)
            _figure_files(spec, ctx)
            sec.blocks.append(Figure(f"figures/{spec.stem}", caption=[
                f"Fig. {spec.paper_number} of the paper, as regenerated by ",
                Code(f"analysis/{spec.script}.py"),
                " (numbers and readings in its caption in the section on Sec. V); it bears on "
                "the claim ", Code(c["id"]), "."], width="0.8"))
    return sec


def _figure_files(spec: R.FigureSpec, ctx) -> str:
    """Put the files of figure `spec` into this section's folder; say where they came from.

    A figure of Sec. V is drawn once per report: when the section that regenerates them
    (``reproduced_figures``) has already written it into the report's ``figures/`` in this
    build, its files (the same figure of the same runs, by the same script) are copied;
    otherwise (that section is not part of the build, or not done yet) it is drawn here.
    Either way the files are in this section's own folder, so that its cache entry is
    complete on its own.

    Returns
    -------
    str
        ``"present"``, ``"copied"`` or ``"drawn"``.
    """
    import shutil

    from sourceseek.report.figsave import figure_paths

    mine = figure_paths(ctx.figures_dir, spec.stem)
    if all(p.is_file() for p in mine):
        return "present"
    report_figures = ctx.out_dir / "figures"
    theirs = figure_paths(report_figures, spec.stem)
    if (report_figures.resolve() != ctx.figures_dir.resolve()
            and all(p.is_file() for p in theirs)):
        for src, dst in zip(theirs, mine, strict=True):
            shutil.copyfile(src, dst)
        return "copied"
    from sourceseek.report.figures import figure_module

    figure_module(spec.name).run(quick=ctx.quick, out=ctx.figures_dir)
    return "drawn"


def _shown_readings(c: dict) -> set[str]:
    """The paper's reading, and the first reading under which the claim holds."""
    shown = set()
    if c["per_reading"]:
        shown.add(c["per_reading"][0]["reading"])
        for p in c["per_reading"]:
            if p["holds"]:
                shown.add(p["reading"])
                break
    return shown


def main(argv: list[str] | None = None) -> int:
    """Run the audit from the command line and print the verdicts (or JSON)."""
    args = script_arguments(__doc__, argv, quick="reduced runs", json_option=True)
    res = run(quick=args.quick)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        for c in res["claims"]:
            print(f"{c['id']:<44} {c['verdict']}  [{c['reading']}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
