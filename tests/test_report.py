"""The quick and the full report, checked as a reader would: numbers, figures, the PDF."""

import json
import math
import re
import shutil
import subprocess

import pytest

from sourceseek.report.build import build_report


@pytest.fixture(scope="module",
                params=["quick", pytest.param("full", marks=[pytest.mark.slow,
                                                             pytest.mark.full_report])])
def built_report(request, tmp_path_factory):
    """The quick report, built fresh; and the full one (slow: issue 17 asks for the full
    report's PDF to be checked), built from the section cache where one is there (the
    cache is keyed by the code, so a cached section is what this code computes)."""
    out = tmp_path_factory.mktemp("report") / "rep"
    quick = request.param == "quick"
    summary = build_report(out, quick=quick, fresh=quick)
    return summary, out


def _resolve(obj, key):
    """Resolve 'a.b[2].c' in nested dicts/lists; keys may themselves contain dots."""
    parts = key.split(".")

    def walk(o, i):
        if i == len(parts):
            return True, o
        for j in range(len(parts), i, -1):
            name = ".".join(parts[i:j])
            m = re.fullmatch(r"(.*?)((?:\[\d+\])*)", name)
            base, idx = m.group(1), re.findall(r"\[(\d+)\]", m.group(2))
            cur = o
            if base:
                if isinstance(cur, list) and base.isdigit() and int(base) < len(cur):
                    cur = cur[int(base)]
                elif not isinstance(cur, dict) or base not in cur:
                    continue
                else:
                    cur = cur[base]
            try:
                for k in idx:
                    cur = cur[int(k)]
            except (IndexError, KeyError, TypeError):
                continue
            ok, val = walk(cur, j)
            if ok:
                return True, val
        return False, None

    return walk(obj, 0)


def _numeric_leaves(obj, out):
    if isinstance(obj, bool):
        return
    if isinstance(obj, (int, float)):
        out.append(float(obj))
    elif isinstance(obj, dict):
        for v in obj.values():
            _numeric_leaves(v, out)
    elif isinstance(obj, list):
        for v in obj:
            _numeric_leaves(v, out)
    elif isinstance(obj, str):
        for tok in re.findall(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", obj):
            out.append(float(tok))


def test_report_folder_has_every_artifact(built_report):
    summary, out = built_report
    for name in ("report.md", "report.tex", "results.json"):
        assert (out / name).is_file()
    assert (out / "figures").is_dir()
    if shutil.which("pdflatex"):
        assert summary.pdf and (out / "report.pdf").is_file()


def test_every_quoted_number_is_in_results_json(built_report):
    summary, out = built_report
    results = json.loads((out / "results.json").read_text())
    md = (out / "report.md").read_text()
    assert summary.numbers, "the report quotes no number through Num"
    problems = []
    for section, num in summary.numbers:
        ok, value = _resolve(results, num.key)
        if not ok:
            problems.append(f"{section}: {num.key} is not in results.json")
            continue
        if isinstance(num.value, (int, float)) and not isinstance(num.value, bool):
            if not isinstance(value, (int, float)):
                problems.append(f"{num.key}: results.json holds {value!r}")
            elif math.isfinite(num.value) and value != pytest.approx(num.value, rel=1e-12):
                problems.append(f"{num.key}: quoted {num.value!r}, results.json {value!r}")
        elif str(value) != str(num.value):
            problems.append(f"{num.key}: quoted {num.value!r}, results.json {value!r}")
        if num.text not in md:
            problems.append(f"{num.key}: {num.text!r} not printed")
    assert not problems, f"{len(problems)} problems: {problems[:10]}"


# identifiers with digits (z1, omega0, eq:V_dot, fig_x.py); not the exponent of 4.5e-07
_IDENT = re.compile(r"(?<![\d.])[A-Za-z_][A-Za-z0-9_:.\-/*]*[0-9][A-Za-z0-9_:.\-/*]*")
_ALLOWED_PHRASES = [
    r"Proposition [12]", r"Prop\. [12]", r"Props?\. 1 and 2", r"Propositions 1 and 2",
    r"Table I", r"Fig\. \d+", r"Sec\. [IVX]+(\.[A-Z])?", r"Theorem 3\.4", r"Thm\. 3\.4",
    r"\[1\]", r"step \d+", r"row \d+", r"rows \d+,? ?\d*", r"k = 1\b",
]


# mathematics written in the prose (exponents, fractions, "= 0", "+90 degrees"), and the few
# places where the text describes the paper's own wording rather than a result
_MATH_AND_PAPER_WORDING = [
    r"\^\d+", r"\b\d+/\d+\b", r"[-+]?\b\d+\s*(?=\^)", r"/\s*\d+\b", r"\(1/ ?",
    r"(?<=[=<>]) ?\d\b(?!\.\d)", r"\(\d\)", r"\b[01]\s*(?=[<>]=?)", r"z~\d",
    r"[-+]90 degrees", r"the \d+ term", r"'[^']*'",
    r"ball of 20% of the initial distance", r"every other ESC simulation uses a = 0\.2",
]


def _stray_numbers(blocks, section_results) -> list:
    """Numbers printed outside a Num that the section's own results do not hold."""
    from sourceseek.report.document import NUM_MARKS, render_markdown

    leaves: list = []
    _numeric_leaves(section_results, leaves)
    text = render_markdown(blocks, mark_numbers=True, typeset=False)
    text = re.sub(re.escape(NUM_MARKS[0]) + ".*?" + re.escape(NUM_MARKS[1]), " ", text,
                  flags=re.S)
    text = re.sub(r"\$\$.*?\$\$", " ", text, flags=re.S)
    text = re.sub(r"\$[^$]*\$", " ", text)
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"!\[.*?\]\(figures/[^)]*\)", " ", text)
    text = re.sub(r"^#+ .*$", " ", text, flags=re.M)
    for pat in _ALLOWED_PHRASES:
        text = re.sub(pat, " ", text)
    text = _IDENT.sub(" ", text)
    for pat in _MATH_AND_PAPER_WORDING:
        text = re.sub(pat, " ", text)
    bad = []
    for m in re.finditer(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(%?)", text):
        tok = m.group(0).rstrip("%")
        x = float(tok) / (100.0 if m.group(1) else 1.0)
        digits = len(tok.split(".")[1].split("e")[0]) if "." in tok else 0
        tol = 0.5 * 10 ** (-digits)
        if "e" in tok.lower() and x:
            tol *= 10 ** math.floor(math.log10(abs(x)))
        if m.group(1):
            tol /= 100.0
        if not any(abs(v - x) <= max(tol, 1e-9 * abs(x)) + 1e-12 for v in leaves):
            bad.append((tok, text[max(0, m.start() - 50):m.end() + 30].replace("\n", " ")))
    return bad


def test_no_number_in_the_prose_that_its_section_did_not_compute(built_report):
    # every number outside a Num must be one the section's own results hold (a number
    # borrowed from another section, or typed in, fails)
    summary, out = built_report
    results = json.loads((out / "results.json").read_text())
    assert set(summary.section_blocks) <= set(results)
    bad = []
    for sid, blocks in summary.section_blocks.items():
        bad += [(sid, *b) for b in _stray_numbers(blocks, results[sid])]
    assert not bad, f"{len(bad)} numbers not in their section's results, e.g. {bad[:8]}"


def test_the_stray_number_check_can_fail():
    from sourceseek.report.document import Num, Para

    blocks = [Para(["the order is ", Num("s.order", 0.9991, ".3g"), " with k2 = 20 and 3.14159"])]
    bad = _stray_numbers(blocks, {"order": 0.9991, "k2": 20.0})
    assert [b[0] for b in bad] == ["3.14159"]
    assert [b[0] for b in _stray_numbers(blocks, {"order": 0.9991})] == ["20", "3.14159"]


def test_no_placeholder_text(built_report):
    _, out = built_report
    for name in ("report.md", "report.tex"):
        text = (out / name).read_text()
        for pat in (r"\bTODO\b", r"\bTBD\b", r"\bFIXME\b", r"\bXXX\b", r"placeholder",
                    r"lorem ipsum", r"\bNone\b", r"(?<![\w.])nan(?![\w])", r"\?\?"):
            assert not re.search(pat, text, flags=re.I if "lorem" in pat else 0), (name, pat)


def test_every_figure_referenced_exists(built_report):
    _, out = built_report
    md = (out / "report.md").read_text()
    tex = (out / "report.tex").read_text()
    pngs = re.findall(r"\]\((figures/[^)]+\.png)\)", md)
    pdfs = re.findall(r"\\includegraphics\[[^\]]*\]\{([^}]+)\}", tex)
    assert pngs and pdfs and len(pngs) == len(pdfs)
    for p in pngs + pdfs:
        assert (out / p).is_file(), p


def test_every_figure_passed_the_layout_check(built_report):
    """Each PNG the report shows carries save_figure's record that nothing in it is crowded
    (a figure that bypassed save_figure, or an older file, has none)."""
    from PIL import Image

    from sourceseek.report import figsave

    _, out = built_report
    pngs = re.findall(r"\]\((figures/[^)]+\.png)\)", (out / "report.md").read_text())
    assert pngs
    for p in pngs:
        with Image.open(out / p) as im:
            assert im.text.get(figsave.LAYOUT_KEY) == figsave.LAYOUT_CHECKED, p


@pytest.mark.skipif(not shutil.which("pdftotext"), reason="pdftotext (poppler-utils) missing")
def test_pdf_has_the_expected_sections(built_report):
    summary, out = built_report
    if not summary.pdf:
        pytest.skip("no LaTeX engine")
    text = subprocess.run(["pdftotext", str(out / "report.pdf"), "-"], capture_output=True,
                          text=True, check=True).stdout
    for title in ("The model and its readings", "Proposition 1", "Proposition 2",
                  "averaging error", "Appendix"):
        assert title in text, title


def test_interrupted_report_leaves_the_previous_one(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    build_report(out, quick=True, only=["model"], pdf=False)
    before = (out / "report.md").read_text()
    import sourceseek.report.build as R

    def boom(ctx):
        raise KeyboardInterrupt

    real = R.discover_sections

    def patched():
        provs = real()
        return [R.SectionProvider(p.id, p.title, p.order, boom, p.source) if p.id == "model"
                else p for p in provs]

    monkeypatch.setattr(R, "discover_sections", patched)
    with pytest.raises(KeyboardInterrupt):
        build_report(out, quick=True, only=["model"], pdf=False, fresh=True)
    assert (out / "report.md").read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]


@pytest.mark.parametrize("text, expected", [
    ("z3^2 + z4^2", r"z3\textsuperscript{2} + z4\textsuperscript{2}"),
    ("e ~ omega0^(-p)", r"e \textasciitilde{} omega0\textsuperscript{-p}"),
    ("R^2 x S^1", r"R\textsuperscript{2} x S\textsuperscript{1}"),
    ("a lone ^ stays", r"a lone \textasciicircum{} stays"),
    ("100% & $5 #1", r"100\% \& \$5 \#1"),
])
def test_latex_escape_sets_ascii_powers_as_superscripts(text, expected):
    from sourceseek.report.document import latex_escape

    assert latex_escape(text) == expected


def test_settings_that_change_results_are_part_of_the_cache_key(monkeypatch, tmp_path):
    from sourceseek.report import build as R

    prov = next(p for p in R.discover_sections() if p.id == "prop1")
    ctx = R.SectionContext(out_dir=tmp_path, figures_dir=tmp_path, quick=True)
    monkeypatch.delenv("SOURCESEEK_SYMBOLIC_TIMEOUT", raising=False)
    base = R._cache_entry(prov, ctx)
    assert R._cache_entry(prov, ctx) == base
    monkeypatch.setenv("SOURCESEEK_SYMBOLIC_TIMEOUT", "1")
    assert R._cache_entry(prov, ctx) != base


# --- typesetting (issue 17): math, layout, figures, the front page, the Markdown ---------------


def test_no_ascii_math_in_the_typeset_latex(built_report):
    from sourceseek.report.prose import ascii_math_leftovers

    _, out = built_report
    left = ascii_math_leftovers((out / "report.tex").read_text())
    assert not left, f"{len(left)} ASCII-math leftovers, e.g. {left[:5]}"


def test_the_ascii_math_scan_can_fail():
    from sourceseek.report.prose import ascii_math_leftovers

    tex = (r"\begin{document} e(omega0) = max ||z|| for <grad J, v> at (60 deg) True "
           r"$\omega_0$ \texttt{omega0} \section{\texorpdfstring{$a$}{omega0}}")
    found = {t for t, _ in ascii_math_leftovers(tex)}
    assert found == {"omega0", "||", "<grad", "grad", "deg)", "True"}


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="no LaTeX engine")
def test_no_overfull_boxes(built_report):
    _, out = built_report
    log = (out / "report.latex.log").read_text(errors="replace")
    boxes = re.findall(r"Overfull \\[hv]box \(([\d.]+)pt too \w+\)[^\n]*", log)
    assert not boxes, f"{len(boxes)} overfull boxes, widest {max(map(float, boxes))} pt"


def _pdf_font_sizes(pdf) -> list[float]:
    """The font sizes (``Tf``) of every text in a PDF's content streams [pt at natural size]."""
    import zlib

    data = pdf.read_bytes()
    sizes = []
    for m in re.finditer(rb"stream\r?\n(.*?)endstream", data, re.S):
        try:
            text = zlib.decompress(m.group(1)).decode("latin-1")
        except zlib.error:
            text = m.group(1).decode("latin-1")
        sizes += [float(x) for x in re.findall(r"/\S+ ([\d.]+) Tf", text)]
    return sizes


def _page_width_pt(pdf) -> float:
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True,
                          check=True).stdout
    m = re.search(r"Page size:\s+([\d.]+) x", info)
    assert m, info
    return float(m.group(1))


def test_pdf_font_sizes_are_read_from_the_content_streams(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 1))
    fig.text(0.1, 0.5, "ten", fontsize=10)
    fig.text(0.5, 0.5, "six", fontsize=6, rotation=90)
    fig.text(0.7, 0.5, "$10^{2}$", fontsize=10)
    fig.savefig(tmp_path / "f.pdf")
    sizes = _pdf_font_sizes(tmp_path / "f.pdf")
    assert min(sizes) == pytest.approx(6.0) and max(sizes) == pytest.approx(10.0)
    assert any(s == pytest.approx(7.0) for s in sizes)  # the superscript, at 0.7


@pytest.mark.skipif(shutil.which("pdflatex") is None or shutil.which("pdfinfo") is None,
                    reason="no LaTeX engine or no poppler")
def test_figure_text_is_at_least_8pt_at_print_size(built_report):
    """Each figure's smallest font size in its PDF, times the scale LaTeX prints it at."""
    _, out = built_report
    log = (out / "report.latex.log").read_text(errors="replace")
    used = re.findall(r"<use (figures/[^>]+\.pdf)>.*?Requested size: ([\d.]+)pt x", log, re.S)
    assert used, "no figure found in the LaTeX log"
    small = [(n, p) for n, p in _printed_sizes(out, used) if p < 7.95]
    assert not small, f"figure text below 8 pt at print size: {small}"


def _printed_sizes(out, used):
    for name, width in dict(used).items():
        scale = float(width) / _page_width_pt(out / name)
        sizes = _pdf_font_sizes(out / name)
        if sizes:
            yield name, round(min(sizes) * scale, 2)


def test_page_one_lists_the_findings_with_links(built_report):
    from sourceseek.report.document import anchor

    _, out = built_report
    md = (out / "report.md").read_text()
    head = md.split("## ", 2)[1]
    assert head.startswith("Findings")
    links = re.findall(r"\]\(#(sec-[\w-]+)\)", head)
    assert len(links) >= 5
    for target in links:
        assert f'<a id="{target}"></a>' in md, target
    for word in ("Verified", "Refuted", "Corrected"):
        assert f"| {word} |" in head
    assert "git commit" in md and "@techreport{" in md
    tex = (out / "report.tex").read_text()
    assert tex.index("Findings") < tex.index(r"\tableofcontents")
    assert anchor("prop1") in tex


def test_sec5_figures_carry_the_paper_figure_numbers(built_report):
    from sourceseek.studies.sec5 import FIGURES

    _, out = built_report
    md = (out / "report.md").read_text()
    for spec in FIGURES.values():
        assert f"Fig. {spec.paper_number} of the paper" in md, spec.name
    assert "Fig. '" not in md


def test_report_md_renders_without_raw_latex(built_report):
    """Rendered by markdown-it-py with its dollar-math plugin, as a forge renders it."""
    from markdown_it import MarkdownIt
    from mdit_py_plugins.dollarmath import dollarmath_plugin

    _, out = built_report
    md = (out / "report.md").read_text()
    tokens = MarkdownIt("commonmark").enable("table").use(dollarmath_plugin).parse(md)
    leftovers, maths, images = [], 0, []

    def walk(toks):
        nonlocal maths
        for t in toks:
            if t.type.startswith("math"):
                maths += 1
            elif t.type == "image":
                images.append(t.attrs["src"])
            elif t.type == "text" and re.search(r"\\[A-Za-z]+|\$|\^\{|_\{", t.content):
                leftovers.append(t.content[:80])
            if t.children:
                walk(t.children)

    walk(tokens)
    assert maths > 100
    assert not leftovers, f"raw LaTeX in the rendered text: {leftovers[:5]}"
    assert images and all((out / src).is_file() for src in images)
