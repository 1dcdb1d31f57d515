"""Certification table: every check on each map of Sec. V and on the fan field of Sec. VI.

Runs :func:`sourceseek.studies.claims.check_field` (interval method, and in a full run
also the grid method) on the quadratic map, the two non-quadratic maps of
Sec. V and the fitted fan field (eq:fitted_poly) in its active area d >= 0.5 m,
and sets each verdict beside what the paper says about that field. Every
``fails`` carries a witness confirmed in 256-bit interval arithmetic.

Writes ``certification_map.png/.pdf``: for each field, where its Hessian is not
negative definite (shaded), its critical points and circles, and the concavity
witness.

Run standalone: ``python analysis/certification_table.py [--quick] [--out DIR]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from sourceseek.codegen.generate import numpy_function
from sourceseek.numeric.certify import CLAIMS, WITNESS_PRECISION
from sourceseek.report.figsave import save_figure
from sourceseek.report.sections import script_arguments
from sourceseek.studies import claims
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.fields import FIELDS

REPORT_SECTION = {"id": "certification", "title": "Certification of the propositions' claims "
                  "per field", "order": 30}

#: The fields of the paper that are checked, in the paper's order.
PAPER_FIELDS = ("quadratic", "cubic_valley", "parabolic_valley", "fan")
#: Checks shown, in order (the CLI's five with the Hessian test beside strict concavity, then
#: Proposition 2's).
CHECKS = (*CLAIMS[:3], "hessian_negative_definite", *CLAIMS[3:], "quadratic_hypothesis",
          "averaged_vdot_nonpositive")

#: What the paper says about each field, and which check decides it.
PAPER_SAYS = (
    ("quadratic", "strictly_concave",
     "Sec. V.A: the simulations 'confirm the theoretical results in Proposition 1' (its "
     "hypotheses hold)"),
    ("quadratic", "quadratic_hypothesis",
     "Sec. V.B: the quadratic map is the case Proposition 2 covers"),
    ("cubic_valley", "strictly_concave",
     "Sec. V.A: J = -z1^2 - (z2^2 - z1^3)^2 'satisfies the hypotheses in Proposition 1, "
     "namely, strictly concave and twice-differentiable with a global maximum at (0,0)'"),
    ("cubic_valley", "unique_critical_point",
     "Sec. V.A: global maximum at (0, 0)"),
    ("cubic_valley", "radially_unbounded",
     "Sec. V.A (implied): the hypotheses of Proposition 1 include radial unboundedness"),
    ("parabolic_valley", "quadratic_hypothesis",
     "Sec. V.B: 'proven in Proposition 2 only for the quadratic case' (not claimed)"),
    ("fan", "strictly_concave",
     "Sec. VI.A: the linear sensor fit 'did not alter the concave property of the "
     "underlying potential function'"),
    ("fan", "unique_critical_point",
     "Sec. VI: the robot seeks the source (the fan); Sec. II: J has its global maximum at "
     "the source"),
)


def run(*, quick: bool = False, out: str | Path = "certification_out",
        fields: tuple[str, ...] = PAPER_FIELDS) -> dict:
    """Run every check on each field and draw the map figure.

    Parameters
    ----------
    quick : bool
        Interval method only, coarser figure (CI); a full run adds the grid
        method for comparison.
    out : path-like
        Folder for the figure.
    fields : tuple of str
        Field names.

    Returns
    -------
    dict
        ``fields``: per field, ``region`` and the checks by method (each
        :meth:`sourceseek.numeric.certify.CheckResult.as_dict`); ``paper``: what the
        paper says and the verdict; ``figures``.
    """
    out = Path(out)
    res: dict[str, dict] = {}
    for name in fields:
        fld = FIELDS[name]
        entry: dict[str, object] = {"expression": str(fld.J)}
        iv = claims.check_field(fld, method="interval")
        entry["region"] = iv.region.to_dict()
        entry["interval"] = {k: _slim(v.to_dict()) for k, v in iv.checks.items()}
        entry["interval_time_s"] = iv.time_s
        if not quick:
            gr = claims.check_field(fld, method="grid")
            entry["grid"] = {k: _slim(v.to_dict()) for k, v in gr.checks.items()}
            entry["grid_time_s"] = gr.time_s
        # a concavity witness inside the figure's window (near the maximizer)
        half = _HALF.get(name, 1.0)
        win = claims.make_region(fld, (-half, half, -half, half))
        near = claims.check_field(fld, win, method="interval", claims=["strictly_concave"])
        entry["window"] = {"half_width": half,
                           "strictly_concave": _slim(near.checks["strictly_concave"].to_dict())}
        res[name] = entry
    paper = []
    for name, check, says in PAPER_SAYS:
        if name in res:
            c = res[name]["interval"][check]
            glob = c.get("scope") == "global"
            paper.append({"field": name, "check": check, "paper": says,
                          "status": c["status"], "scope": c.get("scope", "region"),
                          "holds_globally": ("yes" if glob and c["status"] == "holds" else
                                             "no" if glob and c["status"] == "fails" else
                                             "undecided")})
    figs = _figure(res, out, n=121 if quick else 301)
    return {"fields": res, "paper": paper, "figures": figs}


#: Half-width [m] of the figure's window per field (default 1 m).
_HALF = {"fan": 1.5}


def _slim(d: dict) -> dict:
    """The JSON of a check without bulky lists (undecided boxes are counted)."""
    keep = ("status", "margin", "witness", "detail", "method", "boxes", "grid", "time_s",
            "critical_points", "undecided_count", "rho", "leading_form", "proof",
            "circle_minima", "parameters", "refutes_concavity", "concave", "c1", "c2",
            "z_star", "J_star", "same_for_derived_system", "expression", "scope",
            "decided_by")
    return {k: d[k] for k in keep if k in d}


def _figure(res: dict, out: Path, n: int) -> list[str]:
    names = list(res)
    fig = Figure(figsize=(3.3 * len(names), 3.4))
    axes = fig.subplots(1, len(names), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        fld = FIELDS[name]
        box = res[name]["region"]["box"]
        half = res[name]["window"]["half_width"]
        g = np.linspace(-half, half, n)
        Z1, Z2 = np.meshgrid(g, g)
        H = numpy_function(list(fld.hessian()), [S.z1, S.z2])
        with np.errstate(all="ignore"):
            h11, h12, _, h22 = (np.broadcast_to(np.asarray(v, dtype=float), Z1.shape)
                                for v in H(Z1, Z2))
            nd = (h11 < 0) & (h11 * h22 - h12 * h12 > 0)
        bad = np.where(np.isfinite(h11), (~nd).astype(float), np.nan)
        disk = res[name]["region"].get("excluded_disk")
        if disk:
            bad[np.hypot(Z1, Z2) < disk["radius"]] = np.nan
        ax.contourf(Z1, Z2, bad, levels=[-0.5, 0.5, 1.5], colors=["white", "0.75"])
        iv = res[name]["interval"]
        for p in iv["unique_critical_point"].get("critical_points", []):
            if p["radius"] is not None:
                ax.add_patch(Circle((0, 0), p["radius"], fill=False, lw=1.2,
                                        color="r" if "maxima" in p["kind"] else "b"))
            else:
                ax.plot(p["z1"], p["z2"], "r^" if "maxim" in p["kind"] else "bs", ms=6)
        w = res[name]["window"]["strictly_concave"]["witness"]
        if w is not None:
            ax.plot(w["z1"], w["z2"], "kx", ms=8, mew=2)
        if disk:
            ax.add_patch(Circle(tuple(disk["center"]), disk["radius"], color="0.45"))
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        ax.set_aspect("equal")
        ax.set_title(f"{name} (region {box[0]:g}..{box[1]:g})", fontsize=8)
        ax.set_xlabel("z1 [m]")
    axes[0][0].set_ylabel("z2 [m]")
    fig.tight_layout()
    return save_figure(fig, out, "certification_map")


def _status_cell(key: str, c: dict):
    from sourceseek.report.document import Num

    return [Num(f"{key}.status", c["status"], "s")]


def report_section(ctx):
    """The certification section of the report."""
    from sourceseek.report.build import Section
    from sourceseek.report.document import Bullets, Code, Figure, Num, Para, Table

    sid = REPORT_SECTION["id"]
    sec = Section(sid, REPORT_SECTION["title"], REPORT_SECTION["order"])
    res = run(quick=ctx.quick, out=ctx.figures_dir)
    sec.results = {"fields": res["fields"], "paper": res["paper"]}
    F = res["fields"]

    def key(name, method, check, *rest):
        return ".".join([sid, "fields", name, method, check, *map(str, rest)])

    box = F[next(iter(F))]["region"]["box"]
    sec.results["region_box"] = box
    sec.results["witness_precision_bits"] = WITNESS_PRECISION
    sec.blocks.append(Para([
        "For each field, ", Code("sourceseek check"), " certifies the claims the proofs of "
        "Propositions 1 and 2 rest on. The interval method proves a claim (holds) only when "
        "every box of a branch-and-bound in outward-rounded interval arithmetic (python-flint "
        "arb) is proved, refutes it (fails) only with a witness point confirmed at ",
        Num(f"{sid}.witness_precision_bits", WITNESS_PRECISION, "d"), " bits, and otherwise "
        "says undecided; the grid method only searches for counterexamples and never proves. "
        "dV/dt is derived from the model (lyapunov_derivative of prop1_lyapunov on "
        "system_eq_new) for each field, with k1 treated as a positive parameter; the LaSalle "
        "step uses lasalle_derivative. Every verdict answers the hypothesis as the "
        "propositions state it, over the whole plane (for the fan: its whole active area) and "
        "every heading (scope global): the box below is only the inner part of each proof, "
        "combined outside it with exact algebra (polynomial fields: resultants and exact "
        "real-root isolation over the whole plane, leading forms) or with a compactified "
        "interval proof (s = 1/|z|); strict concavity is decided by its definition, a "
        "negative definite Hessian being one sufficient test (hessian_negative_definite). "
        "Inner box: z1 in [", Num(f"{sid}.region_box.0", box[0], "g"),
        ", ", Num(f"{sid}.region_box.1", box[1], "g"), "], z2 in [",
        Num(f"{sid}.region_box.2", box[2], "g"), ", ", Num(f"{sid}.region_box.3", box[3], "g"),
        "] m; for the fan, minus its inactive disk d < ",
        Num(f"{sid}.fields.fan.region.excluded_disk.radius",
            F["fan"]["region"]["excluded_disk"]["radius"] if "fan" in F else None, "g", "m"),
        "."]))
    rows = []
    for check in CHECKS:
        row = [check]
        scope: list = ["-"]
        for name in F:
            c = F[name]["interval"].get(check)
            row.append(_status_cell(key(name, "interval", check), c) if c else ["-"])
            if c and scope == ["-"]:
                scope = [Num(key(name, "interval", check, "scope"), c["scope"], "s")]
        rows.append([*row, scope])
    sec.blocks.append(Table(["check (interval method)", *F, "scope"], rows,
                            caption="Verdicts of the interval method (scope global: about the "
                                    "whole plane and every heading)"))
    # what the paper says
    prow = []
    for i, p in enumerate(res["paper"]):
        prow.append([p["field"], p["paper"], p["check"],
                     [Num(f"{sid}.paper.{i}.status", p["status"], "s")],
                     [Num(f"{sid}.paper.{i}.scope", p["scope"], "s")],
                     [Num(f"{sid}.paper.{i}.holds_globally", p["holds_globally"], "s")]])
    sec.blocks.append(Table(["field", "the paper says", "check", "verdict", "scope",
                             "holds globally"], prow,
                            widths=["0.12", "0.4", "0.16", "0.1", "0.08", "0.1"]))
    # witnesses
    wrows = []
    for name in F:
        for check in CHECKS:
            c = F[name]["interval"].get(check)
            if not c or c["status"] != "fails" or c["witness"] is None:
                continue
            w = c["witness"]
            k = key(name, "interval", check, "witness")
            where = [Num(f"{k}.z1", w["z1"], ".6g"), ", ", Num(f"{k}.z2", w["z2"], ".6g")]
            what = w.get("quantity") or w.get("kind") or ""
            val = w.get("value")
            vcell = [Num(f"{k}.value", val, ".6g")] if isinstance(val, (int, float)) else ["-"]
            wrows.append([name, check, where, what, vcell])
    sec.blocks.append(Table(["field", "check", "witness (z1, z2) [m]", "quantity / kind",
                             "value"], wrows, caption="Witnesses (each confirmed rigorously)"))
    # findings in words, every number from the results
    items = []
    if "cubic_valley" in F:
        cv = F["cubic_valley"]["interval"]
        w = cv["strictly_concave"]["witness"]
        ww = F["cubic_valley"]["window"]["strictly_concave"]["witness"]
        wk = f"{sid}.fields.cubic_valley.window.strictly_concave.witness"
        k = key("cubic_valley", "interval", "strictly_concave", "witness")
        items.append([
            "Cubic valley: not strictly concave, not even concave (the paper says it is). At "
            "the witness (", Num(f"{k}.z1", w["z1"], ".6g"), ", ", Num(f"{k}.z2", w["z2"], ".6g"),
            ") the Hessian has J_z2z2 = ", Num(f"{k}.hessian.1.1", w["hessian"][1][1], ".6g"),
            " > 0. Yet the two properties the proof of Proposition 1 uses do hold: the only "
            "critical point on the whole plane is the origin (", cv["unique_critical_point"][
                "critical_points"][0]["kind"], ", certified by resultants), and -J is "
            "radially unbounded (verdict ",
            Num(key("cubic_valley", "interval", "radially_unbounded", "status"),
                cv["radially_unbounded"]["status"], "s"),
            "): its leading form is only semidefinite, and a sum-of-squares properness "
            "argument proves it instead. So Proposition 1's conclusion holds for this map "
            "although its stated hypothesis does not. Non-concave points reach the maximizer: "
            "within |z1|, |z2| <= ", Num(f"{sid}.fields.cubic_valley.window.half_width",
                                          F["cubic_valley"]["window"]["half_width"], "g", "m"),
            " a witness is (", Num(f"{wk}.z1", ww["z1"], ".6g"), ", ",
            Num(f"{wk}.z2", ww["z2"], ".6g"), ") with ", ww["quantity"], " = ",
            Num(f"{wk}.value", ww["value"], ".6g"), "."])
    if "parabolic_valley" in F:
        pv = F["parabolic_valley"]["interval"]
        w = pv["strictly_concave"]["witness"]
        k = key("parabolic_valley", "interval", "strictly_concave", "witness")
        items.append([
            "Parabolic valley: its Hessian is indefinite at (", Num(f"{k}.z1", w["z1"], ".6g"),
            ", ", Num(f"{k}.z2", w["z2"], ".6g"), "); unique critical point: ",
            Num(key("parabolic_valley", "interval", "unique_critical_point", "status"),
                pv["unique_critical_point"]["status"], "s"),
            "; Proposition 2's quadratic form: ",
            Num(key("parabolic_valley", "interval", "quadratic_hypothesis", "status"),
                pv["quadratic_hypothesis"]["status"], "s"), " (as the paper acknowledges)."])
    if "fan" in F:
        fa = F["fan"]["interval"]
        circ = [p for p in fa["unique_critical_point"]["critical_points"]
                if p["radius"] is not None]
        parts = ["Fan field (active area): radial, with circles of critical points, so no "
                 "isolated maximizer: "]
        for i, p in enumerate(circ):
            parts += [("; " if i else ""), p["kind"], " at d = ",
                      Num(key("fan", "interval", "unique_critical_point", "critical_points", i,
                              "radius"), p["radius"], ".6f", "m"),
                      " (J = ", Num(key("fan", "interval", "unique_critical_point",
                                        "critical_points", i, "J"), p["J"], ".5g"), ")"]
        rw = fa["radially_unbounded"]["witness"]
        k = key("fan", "interval", "radially_unbounded", "witness", "bound")
        parts += [". The LaSalle set is not only the source: every point of these circles is "
                  "an equilibrium of eq:closed_loop (grad J = 0, so u = omega = 0), the circle "
                  "of minima included (witness of lasalle_only_source). -J is bounded along a ray "
                  "(between ", Num(f"{k}.0", rw["bound"][0], ".6g"), " and ",
                  Num(f"{k}.1", rw["bound"][1], ".6g"),
                  "), so J is not radially unbounded either; and the Hessian is not negative "
                  "definite (the paper says the potential is concave)."]
        items.append(parts)
    if "quadratic" in F:
        q = F["quadratic"]["interval"]
        items.append(["Quadratic map: every check holds (", ", ".join(
            c for c in CHECKS if q[c]["status"] == "holds"), "). dV/dtau of the Appendix's "
            "averaged system (taken from sourceseek.symbolic.averaging) is certified <= 0 "
            "for every "
            "heading and for C_z1, C_z2, c1, c2 in a box of positive values."])
    items.append(["vdot_nonpositive holds for every field (it is the identity dV/dt = -k1 "
                  "<grad J, v>^2, true for every J); what distinguishes the fields is the "
                  "critical set and the growth of -J, which the proof's LaSalle step and "
                  "boundedness argument need."])
    sec.blocks.append(Bullets(items))
    if res["figures"]:
        sec.blocks.append(Figure("figures/certification_map", caption=[
            "Grey: where the Hessian of J is not negative definite (the check "
            "hessian_negative_definite fails there); red triangles / circles: maxima, blue: "
            "other critical points or circles of minima; x: a concavity witness found by the "
            "interval method in the window shown; dark disk: the fan's inactive area. Made by "
            "analysis/certification_table.py."]))
    if not ctx.quick:
        trow = []
        for name in F:
            trow.append([name, [Num(f"{sid}.fields.{name}.interval_time_s",
                                    F[name]["interval_time_s"], ".2f", "s")],
                         [Num(f"{sid}.fields.{name}.grid_time_s", F[name]["grid_time_s"],
                              ".2f", "s")]])
        sec.blocks.append(Table(["field", "interval method", "grid method"], trow,
                                caption="Wall time of all checks of a field"))
    return sec


def main(argv: list[str] | None = None) -> int:
    """Run the table standalone and write its JSON and figure."""
    args = script_arguments(__doc__, argv, out="certification_out",
                            quick="interval method only, coarse figure")
    res = run(quick=args.quick, out=args.out)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "certification.json").write_text(json.dumps(res, indent=2, default=str))
    for name, e in res["fields"].items():
        print(name, {k: v["status"] for k, v in e["interval"].items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
