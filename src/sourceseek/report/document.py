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
    "Bullets",
    "Code",
    "Equation",
    "Figure",
    "Heading",
    "Math",
    "iter_numbers",
    "joined",
    "Num",
    "Para",
    "Table",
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
        """The number as printed."""
        if isinstance(self.value, (int, float)) and not isinstance(self.value, bool):
            s = format(self.value, self.fmt)
        else:
            s = str(self.value)
        return f"{s} {self.unit}".rstrip()


Inline = str | Math | Num | Code


@dataclass(frozen=True)
class Heading:
    """A heading (level 1 = section, 2 = subsection, 3 = subsubsection)."""

    text: str
    level: int = 1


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
class Figure:
    """A figure: a path relative to the report folder, without extension."""

    path: str
    caption: Sequence[Inline]
    width: str = "0.8"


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


def _md_inline(parts, mark: bool = False) -> str:
    if isinstance(parts, (str, Math, Num, Code)):
        parts = [parts]
    out = []
    for p in parts:
        if isinstance(p, Math):
            out.append(f"${p.tex}$")
        elif isinstance(p, Num):
            out.append(NUM_MARKS[0] + p.text + NUM_MARKS[1] if mark else p.text)
        elif isinstance(p, Code):
            out.append(f"`{p.text}`")
        else:
            out.append(p)
    return "".join(out)


def _tex_inline(parts) -> str:
    if isinstance(parts, (str, Math, Num, Code)):
        parts = [parts]
    out = []
    for p in parts:
        if isinstance(p, Math):
            out.append(f"${p.tex}$")
        elif isinstance(p, Num):
            out.append(latex_escape(p.text))
        elif isinstance(p, Code):
            out.append(r"\texttt{" + latex_escape(p.text) + "}")
        else:
            out.append(latex_escape(p))
    return "".join(out)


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
        elif isinstance(x, (str, Math, Code)):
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
            yield from walk(list(b.caption))
        elif isinstance(b, Bullets):
            for item in b.items:
                yield from walk(list(item))


def render_markdown(blocks: Sequence[object], *, mark_numbers: bool = False) -> str:
    """Render blocks as Markdown (math in ``$...$`` and ``$$...$$``).

    Parameters
    ----------
    blocks : sequence
        Document blocks.
    mark_numbers : bool
        Bracket every :class:`Num` with :data:`NUM_MARKS`, so that a check can tell the
        numbers that come from results from any number typed into the prose.

    Returns
    -------
    str
    """
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * (b.level + 1) + " " + b.text)
        elif isinstance(b, Para):
            out.append(_md_inline(b.parts, mark_numbers))
        elif isinstance(b, Equation):
            tag = f" \\tag{{{b.label}}}" if b.label else ""
            out.append(f"$$\n{b.tex}{tag}\n$$")
        elif isinstance(b, Table):
            if b.caption:
                out.append(f"*{b.caption}*")
            lines = ["| " + " | ".join(b.header) + " |",
                     "|" + "|".join(" --- " for _ in b.header) + "|"]
            for row in b.rows:
                cells = [_md_inline(c, mark_numbers).replace("|", "\\|").replace("\n", " ")
                         for c in row]
                lines.append("| " + " | ".join(cells) + " |")
            out.append("\n".join(lines))
        elif isinstance(b, Figure):
            cap = _md_inline(b.caption, mark_numbers)
            out.append(f"![{cap}]({b.path}.png)\n\n*{cap}*")
        elif isinstance(b, Bullets):
            out.append("\n".join("- " + _md_inline(item, mark_numbers) for item in b.items))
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
            out.append(f"\\{_LEVELS[b.level]}{{{latex_escape(b.text)}}}")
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
            widths = b.widths or [f"{0.95 / n:.3f}"] * n
            spec = "".join(r">{\raggedright\arraybackslash}p{\dimexpr " + str(w)
                           + r"\linewidth-2\tabcolsep\relax}" for w in widths)
            rows = [" & ".join(r"\textbf{" + latex_escape(h) + "}" for h in b.header) + r" \\"]
            rows.append(r"\midrule")
            for row in b.rows:
                # "{}" first: a cell that starts with "(" or "[" is not read as a rule's argument
                rows.append(" & ".join("{}" + _tex_inline(c) for c in row) + r" \\")
            cap = (f"\\par\\noindent\\textit{{{latex_escape(b.caption)}}}\\par\n"
                   if b.caption else "")
            size = "\\footnotesize" if n >= 5 else "\\small"
            out.append("\\begin{center}" + size + "\n" + cap + "\\begin{longtable}{" + spec + "}\n"
                       + r"\toprule" + "\n" + "\n".join(rows) + "\n" + r"\bottomrule"
                       + "\n\\end{longtable}\n\\end{center}")
        elif isinstance(b, Figure):
            out.append("\\begin{figure}[htbp]\n\\centering\n"
                       f"\\includegraphics[width={b.width}\\linewidth]{{{b.path}.pdf}}\n"
                       f"\\caption{{{_tex_inline(b.caption)}}}\n\\end{{figure}}")
        elif isinstance(b, Bullets):
            items = "\n".join(r"\item " + _tex_inline(i) for i in b.items)
            out.append("\\begin{itemize}\n" + items + "\n\\end{itemize}")
        else:
            raise TypeError(f"unknown block {type(b).__name__}")
    return "\n\n".join(out) + "\n"
