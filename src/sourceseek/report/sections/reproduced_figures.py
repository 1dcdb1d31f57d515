"""Report section: the simulations of Sec. V, regenerated figure by figure.

Runs every figure script of :data:`sourceseek.studies.sec5.FIGURES`
(``analysis/fig_<name>.py``) and puts each figure into the report with a
caption that names its parameters, readings and script; every number quoted
is in ``results.json`` under ``reproduced_figures``.

Run standalone: ``python analysis/reproduced_figures.py [--quick] [--out DIR]``
(writes every figure into DIR and prints their numbers as JSON).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from sourceseek.core.params import TS_FRACTION
from sourceseek.report.figures import figure_module
from sourceseek.report.sections import script_arguments
from sourceseek.studies import sec5 as R

REPORT_SECTION = {"id": "reproduced_figures",
                  "title": "Sec. V reproduced: the paper's simulations, regenerated", "order": 70}


def run(*, quick: bool = False, out: Path | None = None) -> dict:
    """Regenerate every figure of Sec. V.

    Parameters
    ----------
    quick : bool
        Reduced runs (each caption says how).
    out : pathlib.Path, optional
        Folder for the figure files.

    Returns
    -------
    dict
        ``figures``: per figure name, its JSON-ready numbers; ``files``: paths
        written; ``sizes``, ``distributions``, ``tolerances``.
    """
    figures, files = {}, []
    for spec in R.FIGURES.values():
        res = figure_module(spec.name).run(quick=quick, out=out)
        figures[spec.name] = res["results"]
        files += res["files"]
    return {"figures": figures, "files": files, "sizes": R.study_sizes(quick).to_dict(),
            "distributions": {k: d.to_dict() for k, d in R.IC_DISTRIBUTIONS.items()},
            "tolerances": {"rtol": R.STUDY_RTOL, "atol": R.STUDY_ATOL},
            "ts_fraction": TS_FRACTION, "ts_percent": 100 * TS_FRACTION}


def report_section(ctx):
    """The report section: every figure beside the parameters and readings it uses."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import Code, Figure, Heading, Num, Para, Table

    sid = REPORT_SECTION["id"]
    sec = Section(sid, REPORT_SECTION["title"], REPORT_SECTION["order"])
    res = run(quick=ctx.quick, out=ctx.figures_dir)
    sec.results = {k: v for k, v in res.items() if k != "files"}
    tol = res["tolerances"]
    sec.blocks.append(Para([
        "Every simulation of Sec. V is run again from the parameters of the captions and the "
        "text (", Code("sourceseek.core.params"), "), by the script named in each caption. The "
        "integrator is CVODES with rtol = ", Num(f"{sid}.tolerances.rtol", tol["rtol"], "g"),
        " and atol = ", Num(f"{sid}.tolerances.atol", tol["atol"], "g"),
        ". T_s is the time to reach the ball of radius ",
        Num(f"{sid}.ts_percent", res["ts_percent"], "g", "%"),
        " of the initial distance about the source (first entry, the captions' wording; the "
        "audit also uses the other reading, staying inside until the end). A run that escapes "
        "to infinity is drawn as its cause and time. Each figure shows the readings named in "
        "its panels; the claims audit that follows runs every reading.",
        " This is a quick run: sizes are reduced and each caption says how." if ctx.quick
        else ""]))
    sec.blocks.append(Para(["Random initial positions: the paper gives neither their region "
                            "nor their distribution; the toolkit draws them as follows."]))
    sec.blocks.append(Table(["name", "distribution", "why"],
                            [[d["name"], d["description"], d["why"]]
                             for d in res["distributions"].values()],
                            widths=["0.16", "0.44", "0.35"]))
    for spec in R.FIGURES.values():
        mod = figure_module(spec.name)
        fres = res["figures"][spec.name]
        sec.blocks.append(Heading(f"Fig. {spec.paper_number} of the paper: {spec.title}", 2))
        text = [spec.title[0].upper() + spec.title[1:] if not spec.title.startswith("z")
                else spec.title, ". Script: ",
                Code(f"analysis/{spec.script}.py"), "."]
        if spec.chosen:
            text += [" Chosen here (the paper does not say): ", spec.chosen, "."]
        if spec.claims:
            text += [" Claims it bears on: ", ", ".join(spec.claims), "."]
        sec.blocks.append(Para(text))
        sec.blocks.append(Figure(f"figures/{spec.stem}",
                                 caption=mod.caption(fres, f"{sid}.figures.{spec.name}"),
                                 width="0.95"))
    return sec


def main(argv: list[str] | None = None) -> int:
    """Regenerate every figure from the command line."""
    args = script_arguments(__doc__, argv, out="figures", quick="reduced runs",
                            out_help="folder for the figures")
    res = run(quick=args.quick, out=Path(args.out))
    print(json.dumps({k: v for k, v in res.items() if k != "files"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
