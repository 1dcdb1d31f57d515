"""The quick report, checked as a reader would: numbers, figures, placeholders, the PDF."""

import json
import math
import re
import shutil
import subprocess

import pytest

from sourceseek.report.build import build_report


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "rep"
    summary = build_report(out, quick=True, fresh=True)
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


def test_report_folder_has_every_artifact(quick_report):
    summary, out = quick_report
    for name in ("report.md", "report.tex", "results.json"):
        assert (out / name).is_file()
    assert (out / "figures").is_dir()
    if shutil.which("pdflatex"):
        assert summary.pdf and (out / "report.pdf").is_file()


def test_every_quoted_number_is_in_results_json(quick_report):
    summary, out = quick_report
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
    text = render_markdown(blocks, mark_numbers=True)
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


def test_no_number_in_the_prose_that_its_section_did_not_compute(quick_report):
    # every number outside a Num must be one the section's own results hold (a number
    # borrowed from another section, or typed in, fails)
    summary, out = quick_report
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


def test_no_placeholder_text(quick_report):
    _, out = quick_report
    for name in ("report.md", "report.tex"):
        text = (out / name).read_text()
        for pat in (r"\bTODO\b", r"\bTBD\b", r"\bFIXME\b", r"\bXXX\b", r"placeholder",
                    r"lorem ipsum", r"\bNone\b", r"(?<![\w.])nan(?![\w])", r"\?\?"):
            assert not re.search(pat, text, flags=re.I if "lorem" in pat else 0), (name, pat)


def test_every_figure_referenced_exists(quick_report):
    _, out = quick_report
    md = (out / "report.md").read_text()
    tex = (out / "report.tex").read_text()
    pngs = re.findall(r"\]\((figures/[^)]+\.png)\)", md)
    pdfs = re.findall(r"\\includegraphics\[[^\]]*\]\{([^}]+)\}", tex)
    assert pngs and pdfs and len(pngs) == len(pdfs)
    for p in pngs + pdfs:
        assert (out / p).is_file(), p


@pytest.mark.skipif(not shutil.which("pdftotext"), reason="pdftotext (poppler-utils) missing")
def test_pdf_has_the_expected_sections(quick_report):
    summary, out = quick_report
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
