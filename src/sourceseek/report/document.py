"""A small document model rendered to Markdown and to LaTeX.

Sections of the report are lists of blocks (:class:`Heading`, :class:`Para`,
:class:`Equation`, :class:`Table`, :class:`Figure`, :class:`Bullets`). Inline
text is a sequence of strings, :class:`Math` (LaTeX) and :class:`Num` (a
number of ``results.json``: its key and its formatted value). Both renderers
read the same blocks, so the Markdown and the PDF cannot disagree.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = [
    "anchor",
    "Bullets",
    "CaptionBreak",
    "Code",
    "Equation",
    "Figure",
    "Heading",
    "Math",
    "iter_numbers",
    "joined",
    "Num",
    "Para",
    "Ref",
    "Table",
    "Verbatim",
    "latex_escape",
    "render_latex",
    "render_markdown",
]


@dataclass(frozen=True)
class Math:
    """Inline math, LaTeX source."""

    tex: str


@dataclass(frozen=True)
class Code:
    """Inline code (a command, a file name)."""

    text: str


@dataclass(frozen=True)
class Num:
    """A number quoted from ``results.json``.

    Attributes
    ----------
    key : str
        Its key in ``results.json`` (``section.name...``).
    value : float or int or str
        The value.
    fmt : str
        Format specification (``".3g"``, ...).
    unit : str
        Unit, printed after the number.
    """

    key: str
    value: object
    fmt: str = ".4g"
    unit: str = ""

    @property
    def text(self) -> str:
        """The number as printed (a boolean as "yes" or "no", a missing value as a dash)."""
        if isinstance(self.value, bool):
            s = "yes" if self.value else "no"
        elif self.value is None:
            s = "\u2014"
        elif isinstance(self.value, (int, float)):
            s = format(self.value, self.fmt)
        else:
            s = str(self.value)
        if self.unit in ("deg", "degrees"):
            return s + "\u00b0"
        return f"{s} {self.unit}".rstrip()


@dataclass(frozen=True)
class Ref:
    """A link to a section of the report, by the section's id (printed as its number)."""

    target: str
    text: str = ""


Inline = str | Math | Num | Code | Ref


@dataclass(frozen=True)
class Heading:
    """A heading (level 1 = section, 2 = subsection, 3 = subsubsection).

    A heading with a `label` is the target of :class:`Ref` parts that name it.
    """

    text: str
    level: int = 1
    label: str | None = None


@dataclass(frozen=True)
class Para:
    """A paragraph of inline parts."""

    parts: Sequence[Inline]


@dataclass(frozen=True)
class Equation:
    """A displayed equation, with the paper's label as its tag."""

    tex: str
    label: str | None = None
    status: str | None = None


@dataclass(frozen=True)
class Table:
    """A table of inline cells."""

    header: Sequence[str]
    rows: Sequence[Sequence[Inline | Sequence[Inline]]]
    caption: str = ""
    widths: Sequence[str] | None = None


@dataclass(frozen=True)
class CaptionBreak:
    """In a figure's caption: what follows is set after the figure, as its details.

    A caption that holds many numbers is longer than a float may be; the part after
    the break is printed as a paragraph right below the figure instead.
    """


@dataclass(frozen=True)
class Figure:
    """A figure: a path relative to the report folder, without extension."""

    path: str
    caption: Sequence[Inline]
    width: str = "0.8"


@dataclass(frozen=True)
class Verbatim:
    """A block of text set as it is (a BibTeX entry, a command), with its language."""

    text: str
    language: str = ""


@dataclass(frozen=True)
class Bullets:
    """A bulleted list; each item is a sequence of inline parts."""

    items: Sequence[Sequence[Inline]] = field(default_factory=list)


_TEX_ESC = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"\textless{}",
    "\u00b0": r"\textdegree{}",
    ">": r"\textgreater{}",
}


_BREAK_AFTER = {"_", "=", "/", ","}


_SUPERSCRIPT = re.compile(r"\^(?:\(([^()]*)\)|(-?[A-Za-z0-9.]+))")


def _escape_chars(text: str) -> str:
    out = []
    for c in text:
        out.append(_TEX_ESC.get(c, c))
        if c in _BREAK_AFTER:
            out.append(r"\allowbreak{}")
    return "".join(out)


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain text (with break points after _ = / ,).

    A power written in ASCII, ``x^2`` or ``omega0^(-p)``, is set as a superscript.
    """
    out = []
    pos = 0
    for m in _SUPERSCRIPT.finditer(text):
        out.append(_escape_chars(text[pos : m.start()]))
        exponent = m.group(1) if m.group(1) is not None else m.group(2)
        out.append(r"\textsuperscript{" + _escape_chars(exponent) + "}")
        pos = m.end()
    out.append(_escape_chars(text[pos:]))
    return "".join(out)


#: Brackets :func:`render_markdown` puts around each Num with ``mark_numbers=True``.
NUM_MARKS = ("\u27e6", "\u27e7")


def _prose(parts) -> list:
    """`parts` with every plain string typeset (:func:`sourceseek.report.prose.typeset`)."""
    from sourceseek.report.prose import typeset

    if isinstance(parts, (str, Math, Num, Code, Ref)):
        parts = [parts]
    out: list = []
    for p in parts:
        out += typeset(p) if isinstance(p, str) else [p]
    return out


def _md_inline(parts, mark: bool = False, typeset: bool = True) -> str:
    parts = _prose(parts) if typeset else (
        [parts] if isinstance(parts, (str, Math, Num, Code, Ref)) else list(parts))
    out = []
    for p in parts:
        if isinstance(p, Math):
            out.append(f"${p.tex}$")
        elif isinstance(p, Num):
            out.append(NUM_MARKS[0] + p.text + NUM_MARKS[1] if mark else p.text)
        elif isinstance(p, Code):
            out.append(f"`{p.text}`")
        elif isinstance(p, Ref):
            out.append(f"[{p.text or 'section'}](#{anchor(p.target)})")
        else:
            out.append(p)
    return "".join(out)


def _tex_inline(parts) -> str:
    parts = _prose(parts)
    out = []
    for p in parts:
        if isinstance(p, Math):
            out.append(f"${p.tex}$")
        elif isinstance(p, Num):
            out.append(_number_tex(p))
        elif isinstance(p, Code):
            out.append(r"\texttt{" + _breakable(p.text) + "}")
        elif isinstance(p, Ref):
            out.append(rf"\hyperref[{anchor(p.target)}]{{\S\ref*{{{anchor(p.target)}}}}}")
        else:
            out.append(latex_escape(p))
    return "".join(out)


_LONG_WORD = re.compile(r"[A-Za-z]{8,}")


def _breakable(text: str) -> str:
    """`text` escaped for typewriter type; breakable after dots and inside long words."""
    out, pos = [], 0
    for m in _LONG_WORD.finditer(text):
        out.append(latex_escape(text[pos:m.start()]))
        w = m.group()
        out.append(r"\discretionary{}{}{}".join(w[i:i + 4] for i in range(0, len(w), 4)))
        pos = m.end()
    out.append(latex_escape(text[pos:]))
    return "".join(out).replace(".", r".\allowbreak{}").replace(":", r":\allowbreak{}")


_SCIENTIFIC = re.compile(r"^(-?\d+(?:\.\d+)?)e([+-])0*(\d+)$")


def _number_tex(p: Num) -> str:
    r"""A quoted number in LaTeX: ``1.8e+03`` as :math:`1.8\times 10^{3}`."""
    text = p.text
    num, _, rest = text.partition(" ")
    m = _SCIENTIFIC.match(num)
    if m:
        exp = ("-" if m.group(2) == "-" else "") + m.group(3)
        num_tex = f"${m.group(1)}\\times 10^{{{exp}}}$"
        return num_tex + (" " + latex_escape(rest) if rest else "")
    return latex_escape(text)


def _plain(parts) -> str:
    """The text a reader sees of inline parts, roughly (for measuring a table's columns)."""
    text = _md_inline(parts, False, True)
    text = re.sub(r"\$([^$]*)\$", lambda m: re.sub(r"\\[A-Za-z]+|[{}^_]", "", m.group(1)), text)
    return text.replace("`", "")


#: Width of a character [pt] (a generous mean of Latin Modern), at the sizes a table is set in.
_CHAR_PT = {"\\small": 5.1, "\\footnotesize": 4.6, "\\scriptsize": 4.1}

#: The text width [pt] (A4 less two margins of 2.2 cm), upright and on a landscape page,
#: and the gap per column (2 x 3 pt).
_LINE_PT, _LANDSCAPE_PT, _GAP_PT = 470.0, 717.0, 6.0


def _column_widths(table: Table) -> tuple[list[str], str, bool]:
    """Column widths (fractions of the line), font size and page orientation for a table.

    Each column gets at least its longest word (a header word counted wider: it is set in
    bold). A table that gives its widths keeps their proportions otherwise; one that gives
    none shares the rest of the line in proportion to each column's mean cell length
    (capped), so that long prose columns do not starve short ones. When even the longest
    words do not fit side by side, the table is set smaller, and on a landscape page when
    they still do not.
    """
    n = len(table.header)
    heads = [_plain(h) for h in table.header]
    cols = [[_plain(r[j]) for r in table.rows if j < len(r)] for j in range(n)]
    word = [max([len(w) * 1.15 + 1 for w in heads[j].split()]
                + [len(w) + 1 for c in cols[j] for w in c.split()] + [2]) for j in range(n)]
    if table.widths:
        need = [float(w) for w in table.widths]
        total_need = sum(need)
        need = [x / total_need for x in need]
    else:
        mean = [sum(len(c) for c in [heads[j], *cols[j]]) / (1 + len(cols[j]))
                for j in range(n)]
        raw = [max(word[j], min(mean[j], 40.0)) for j in range(n)]
        need = [x / sum(raw) for x in raw]
    size = "\\footnotesize" if n >= 5 else "\\small"

    def least(size, line=_LINE_PT):
        return [(word[j] * _CHAR_PT[size] + _GAP_PT) / line for j in range(n)]

    landscape = False
    if sum(least(size)) > 0.95:
        size = "\\scriptsize"
        landscape = sum(least(size)) > 0.95
    fr = [max(need[j], m) for j, m in
          enumerate(least(size, _LANDSCAPE_PT if landscape else _LINE_PT))]
    scale = 0.95 / sum(fr)
    return [f"{f * scale:.3f}" for f in fr], size, landscape


def _split_caption(caption) -> tuple[list, list]:
    """A caption's parts before and after its :class:`CaptionBreak` (if any)."""
    parts = list(caption) if not isinstance(caption, str) else [caption]
    for i, p in enumerate(parts):
        if isinstance(p, CaptionBreak):
            return parts[:i], parts[i + 1:]
    return parts, []


def anchor(label: str) -> str:
    """The anchor of a section id, the same in the Markdown and in the PDF (``sec-<id>``)."""
    return "sec-" + re.sub(r"[^A-Za-z0-9-]", "-", label)


def joined(groups, sep: str = ", ", last: str | None = None) -> list:
    """Inline parts of `groups` with `sep` between them (`last` before the final one).

    Parameters
    ----------
    groups : iterable
        Each an inline part (str, :class:`Num`, ...) or a list of them.
    sep, last : str
        Separator; separator before the last group (default `sep`).

    Returns
    -------
    list
        The parts, flat.
    """
    groups = [g if isinstance(g, list) else [g] for g in groups]
    out: list = []
    for i, g in enumerate(groups):
        if i:
            out.append(last if (last is not None and i == len(groups) - 1) else sep)
        out += g
    return out


def iter_numbers(blocks: Sequence[object]):
    """Every :class:`Num` quoted in `blocks` (paragraphs, tables, captions, lists).

    Parameters
    ----------
    blocks : sequence
        Document blocks.

    Yields
    ------
    Num
    """
    def walk(x):
        if isinstance(x, Num):
            yield x
        elif isinstance(x, (str, Math, Code, Ref)):
            return
        elif isinstance(x, (list, tuple)):
            for y in x:
                yield from walk(y)

    for b in blocks:
        if isinstance(b, Para):
            yield from walk(list(b.parts))
        elif isinstance(b, Table):
            for row in b.rows:
                yield from walk(list(row))
        elif isinstance(b, Figure):
            yield from walk([p for p in b.caption if not isinstance(p, CaptionBreak)])
        elif isinstance(b, Bullets):
            for item in b.items:
                yield from walk(list(item))


def render_markdown(blocks: Sequence[object], *, mark_numbers: bool = False,
                    typeset: bool = True) -> str:
    """Render blocks as Markdown (math in ``$...$`` and ``$$...$$``).

    Parameters
    ----------
    blocks : sequence
        Document blocks.
    mark_numbers : bool
        Bracket every :class:`Num` with :data:`NUM_MARKS`, so that a check can tell the
        numbers that come from results from any number typed into the prose.
    typeset : bool
        Typeset the prose (:func:`sourceseek.report.prose.typeset`); with False the
        strings are printed as written, so that a check sees every number typed into them
        (typesetting would move some into math).

    Returns
    -------
    str
    """
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            target = f'<a id="{anchor(b.label)}"></a>\n\n' if b.label else ""
            out.append(target + "#" * (b.level + 1) + " " + _md_inline(b.text, False, typeset))
        elif isinstance(b, Para):
            out.append(_md_inline(b.parts, mark_numbers, typeset))
        elif isinstance(b, Equation):
            tag = f" \\tag{{{b.label}}}" if b.label else ""
            out.append(f"$$\n{b.tex}{tag}\n$$")
        elif isinstance(b, Table):
            if b.caption:
                out.append(f"*{_md_inline(b.caption, mark_numbers, typeset)}*")
            head = [_md_inline(h, False, typeset).replace("|", "\\|") for h in b.header]
            lines = ["| " + " | ".join(head) + " |",
                     "|" + "|".join(" --- " for _ in b.header) + "|"]
            for row in b.rows:
                cells = [_md_inline(c, mark_numbers, typeset).replace("|", "\\|").replace("\n", " ")
                         for c in row]
                lines.append("| " + " | ".join(cells) + " |")
            out.append("\n".join(lines))
        elif isinstance(b, Figure):
            head, details = _split_caption(b.caption)
            cap = _md_inline(head, mark_numbers, typeset)
            more = _md_inline(details, mark_numbers, typeset) if details else ""
            alt = b.path.rsplit("/", 1)[-1].replace("_", " ")
            out.append(f"![{alt}]({b.path}.png)\n\n*{cap}*" + (f"\n\n{more}" if more else ""))
        elif isinstance(b, Bullets):
            out.append("\n".join("- " + _md_inline(item, mark_numbers, typeset)
                                  for item in b.items))
        elif isinstance(b, Verbatim):
            out.append(f"```{b.language}\n{b.text.rstrip()}\n```")
        else:
            raise TypeError(f"unknown block {type(b).__name__}")
    return "\n\n".join(out) + "\n"


_LEVELS = {1: "section", 2: "subsection", 3: "subsubsection", 4: "paragraph"}


def _tex_tag(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9:._ -]", "", label)


def render_latex(blocks: Sequence[object]) -> str:
    """Render blocks as LaTeX body text (no preamble).

    Parameters
    ----------
    blocks : sequence
        Document blocks.

    Returns
    -------
    str
    """
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            title = _tex_inline(b.text)
            if title != latex_escape(b.text):
                title = f"\\texorpdfstring{{{title}}}{{{latex_escape(b.text)}}}"
            label = f"\\label{{{anchor(b.label)}}}" if b.label else ""
            out.append(f"\\{_LEVELS[b.level]}{{{title}}}{label}")
        elif isinstance(b, Para):
            out.append(_tex_inline(b.parts))
        elif isinstance(b, Equation):
            tag = (f"\\tag{{\\texttt{{{latex_escape(_tex_tag(b.label))}}}}}" if b.label
                   else r"\notag")
            out.append("\\begin{equation*}\n"
                       + "\\begin{adjustbox}{max width=\\linewidth}$\\displaystyle "
                       + b.tex + "$\\end{adjustbox}" + tag + "\n\\end{equation*}")
        elif isinstance(b, Table):
            n = len(b.header)
            widths, size, landscape = _column_widths(b)
            spec = "".join(r">{\raggedright\arraybackslash}p{\dimexpr " + str(w)
                           + r"\linewidth-2\tabcolsep\relax}" for w in widths)
            rows = [" & ".join(r"\hspace{0pt}\textbf{" + _tex_inline(h) + "}" for h in b.header)
                    + r" \\"]
            rows.append(r"\midrule")
            for row in b.rows:
                # \hspace{0pt} first: the cell's first word may be hyphenated, and a cell that
                # starts with "(" or "[" is not read as the optional argument of the row's end
                rows.append(" & ".join(r"\hspace{0pt}" + _tex_inline(c) for c in row) + r" \\")
            cap = (f"\\par\\noindent\\textit{{{_tex_inline(b.caption)}}}\\par\n"
                   if b.caption else "")
            size = size or ("\\footnotesize" if n >= 5 else "\\small")
            body = ("\\begin{center}" + size + "\\setlength{\\tabcolsep}{3pt}\n" + cap
                    + "\\begin{longtable}{" + spec + "}\n"
                    + r"\toprule" + "\n" + "\n".join(rows) + "\n" + r"\bottomrule"
                    + "\n\\end{longtable}\n\\end{center}")
            out.append("\\begin{landscape}\n" + body + "\n\\end{landscape}" if landscape
                       else body)
        elif isinstance(b, Figure):
            head, details = _split_caption(b.caption)
            more = f"\n{{\\small\\noindent {_tex_inline(details)}\\par}}" if details else ""
            out.append("\\begin{figure}[H]\n\\centering\n"
                       f"\\includegraphics[width={b.width}\\linewidth,height=0.5\\textheight,"
                       f"keepaspectratio]{{{b.path}.pdf}}\n"
                       f"\\caption{{{_tex_inline(head)}}}\n\\end{{figure}}" + more)
        elif isinstance(b, Verbatim):
            out.append("\\begin{small}\n\\begin{verbatim}\n" + b.text.rstrip()
                       + "\n\\end{verbatim}\n\\end{small}")
        elif isinstance(b, Bullets):
            items = "\n".join(r"\item " + _tex_inline(i) for i in b.items)
            out.append("\\begin{itemize}\n" + items + "\n\\end{itemize}")
        else:
            raise TypeError(f"unknown block {type(b).__name__}")
    return "\n\n".join(out) + "\n"
