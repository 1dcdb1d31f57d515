"""Sphinx directives that write tables of the docs from the code itself.

- ``.. sourceseek-reading:: KEY`` -- one reading: its values, default, what
  each value means (from the docstring of the class that holds it), where the
  text admits it (from :data:`sourceseek.core.readings.AMBIGUITIES`) and how
  to choose it on the command line (from the argparse parser).
- ``.. sourceseek-readings-table::`` -- every reading, one row each.
- ``.. sourceseek-ambiguities::`` -- every ambiguity the toolkit records.
- ``.. sourceseek-exit-statuses::`` -- every exception class of the toolkit and
  the exit status the CLI gives it.

It also adapts the docstrings and the argparse help to reStructuredText where
their plain-text conventions differ, without changing the source: a ``|`` in
running text is an absolute value or a norm (``|grad J|``), never a
substitution reference, so it is escaped (:func:`escape_bars`). And it
collects the docutils problems found inside docstrings of the package (a
malformed table, say) into a list printed at the end of the build, instead of
failing a ``-W`` build on text that lives in ``src/`` (config value
``sourceseek_docstring_problems``: ``"report"``, the default, or ``"warn"``).

Nothing is evaluated from text: the directives import the modules and read
their data. Plain strings from the code are escaped before they are parsed as
reStructuredText, so a ``*`` or ``_`` in them is shown as written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import inspect
import logging
import pkgutil
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from docutils.parsers.rst import directives
from sphinx.util import logging as sphinx_logging
from sphinx.util.docutils import SphinxDirective
from sphinxarg import ext as argparse_ext

logger = sphinx_logging.getLogger(__name__)

__all__ = ["READINGS", "setup"]


@dataclass(frozen=True)
class ReadingSpec:
    """Where one reading lives in the code."""

    key: str
    owner: str  # "module:Class" whose field holds the reading
    options: str  # "module:NAME" (a tuple, or a dict whose [key] is the tuple)
    ambiguity: str  # key of the Ambiguity that motivates it
    scope: str  # which models it affects, in words
    cli_dest: str  # dest of the argparse option that sets it
    cli_verbs: tuple[str, ...] | None = None  # None: every verb with that option


#: The readings documented, one page each (the lab's two live on SensorConfig).
READINGS: dict[str, ReadingSpec] = {
    spec.key: spec
    for spec in (
        ReadingSpec("grad_perp", "sourceseek.core.readings:Reading",
                    "sourceseek.core.readings:READING_OPTIONS", "grad_perp",
                    "both control laws (the orthogonal gradient of the heading law)", "reading"),
        ReadingSpec("dither_amplitude", "sourceseek.core.readings:Reading",
                    "sourceseek.core.readings:READING_OPTIONS", "dither_amplitude",
                    "the ESC law (the additive dither of the gradient estimate)", "reading"),
        ReadingSpec("washout_init", "sourceseek.core.readings:Reading",
                    "sourceseek.core.readings:READING_OPTIONS", "washout_init",
                    "the ESC law (the washout filter's state at t = 0)", "reading"),
        ReadingSpec("sign_relation", "sourceseek.numeric.sensors:SensorConfig",
                    "sourceseek.numeric.sensors:SIGN_RELATIONS", "airflow_sign",
                    "the simulated lab (the gradient estimate from the airflow sensors)",
                    "sign_relation", ("lab",)),
        ReadingSpec("magnitude", "sourceseek.numeric.sensors:SensorConfig",
                    "sourceseek.numeric.sensors:MAGNITUDES", "dirty_derivative",
                    "the simulated lab (the dirty derivative Delta J of the gradient law)",
                    "magnitude", ("lab",)),
    )
}


def _load(ref: str):
    mod, _, name = ref.partition(":")
    return getattr(importlib.import_module(mod), name)


def esc(text: object) -> str:
    """Escape `text` so that reStructuredText shows it as written."""
    return re.sub(r"([\\`*_|\[\]<>:])", r"\\\1", str(text))


def literal(text: object) -> str:
    """`text` as an inline literal (escaping what a literal cannot hold)."""
    s = str(text)
    return f"``{s}``" if "``" not in s and s.strip() == s and s else esc(s)


def reading_options(spec: ReadingSpec) -> tuple[str, ...]:
    """The values the code accepts for the reading."""
    opts = _load(spec.options)
    return tuple(opts[spec.key] if isinstance(opts, dict) else opts)


def reading_default(spec: ReadingSpec) -> str:
    """The default, read from the dataclass field that holds the reading."""
    owner = _load(spec.owner)
    for f in dataclasses.fields(owner):
        if f.name == spec.key:
            return str(f.default)
    raise LookupError(f"{spec.owner} has no field {spec.key!r}")


def reading_description(spec: ReadingSpec) -> tuple[str, list[str]]:
    """``(type, description lines)`` of the reading in its owner's numpydoc docstring."""
    from numpydoc.docscrape import NumpyDocString

    doc = NumpyDocString(inspect.getdoc(_load(spec.owner)) or "")
    for p in doc["Parameters"]:
        if p.name == spec.key:
            return p.type, list(p.desc)
    return "", []


def ambiguity(key: str):
    """The :class:`~sourceseek.core.readings.Ambiguity` recorded under `key`."""
    from sourceseek.core.readings import AMBIGUITIES

    for a in AMBIGUITIES:
        if a.key == key:
            return a
    raise LookupError(f"no ambiguity {key!r} in sourceseek.core.readings.AMBIGUITIES")


@cache
def _parser():
    from sourceseek.cli import build_parser

    return build_parser()


def cli_options(dest: str, verbs: tuple[str, ...] | None = None) -> list[tuple[str, object]]:
    """``(verb, argparse action)`` for every verb whose option `dest` exists."""
    import argparse

    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = []
    for verb, p in sub.choices.items():
        if verbs is not None and verb not in verbs:
            continue
        for action in p._actions:
            if action.dest == dest and action.option_strings:
                out.append((verb, action))
    return out


def list_table(header: list[str], rows: list[list[str]], widths: str | None = None,
               cls: str = "sourceseek-table") -> list[str]:
    """The reStructuredText of a list-table (cells already in reST)."""
    lines = [".. list-table::", "   :header-rows: 1", f"   :class: {cls}"]
    if widths:
        lines.append(f"   :widths: {widths}")
    lines.append("")
    for row in [header, *rows]:
        for i, cell in enumerate(row):
            cell_lines = str(cell).splitlines() or [""]
            lead = "   * - " if i == 0 else "     - "
            lines.append(lead + cell_lines[0])
            lines.extend("       " + c for c in cell_lines[1:])
    lines.append("")
    return lines


class _Generated(SphinxDirective):
    """A directive whose content is reST generated from the code."""

    def rst(self) -> list[str]:
        raise NotImplementedError

    def run(self):
        lines = self.rst()
        node_list = self.parse_text_to_nodes("\n".join(lines), allow_section_headings=False)
        return node_list


class ReadingDirective(_Generated):
    """``.. sourceseek-reading:: KEY``."""

    required_arguments = 1

    def rst(self) -> list[str]:
        key = self.arguments[0]
        if key not in READINGS:
            raise self.error(f"unknown reading {key!r} (known: {', '.join(READINGS)})")
        spec = READINGS[key]
        options = reading_options(spec)
        default = reading_default(spec)
        typ, desc = reading_description(spec)
        amb = ambiguity(spec.ambiguity)
        mod, _, cls = spec.owner.partition(":")
        lines = [
            f":Key: {literal(key)}",
            f":Values: {', '.join(literal(o) for o in options)}",
            f":Default: {literal(default)}",
            f":Affects: {esc(spec.scope)}",
            f":Held by: :class:`{mod}.{cls}` (field ``{key}``)",
            "",
        ]
        desc = escape_bars(desc)
        if desc:
            lines += ["What the values mean (from the docstring of "
                      f":class:`~{mod}.{cls}`):", "", *desc, ""]
        if key == "grad_perp":
            from sourceseek.core.readings import SECTION_GRAD_PERP

            lines += ["``section`` resolves per control law "
                      "(:data:`sourceseek.core.readings.SECTION_GRAD_PERP`):", ""]
            lines += list_table(["law", "``section`` means"],
                                [[literal(law), literal(v)]
                                 for law, v in SECTION_GRAD_PERP.items()])
        lines += [".. rubric:: Where the text admits it", ""]
        lines += list_table(
            ["where", "what the text says", "toolkit default"],
            [[esc(amb.where), esc(amb.issue), esc(amb.default)]], widths="25 50 25")
        lines += [".. rubric:: How to choose it", ""]
        rows = []
        for verb, action in cli_options(spec.cli_dest, spec.cli_verbs):
            opt = action.option_strings[-1]
            if spec.cli_dest == "reading":
                value = f"{opt} {key}=VALUE"
            else:
                value = f"{opt} {{{','.join(action.choices or options)}}}"
            rows.append([f":doc:`sourceseek {verb} </cli>`", literal(value),
                         esc(action.help or "")])
        if rows:
            lines += list_table(["command", "option", "help (from the parser)"], rows,
                                widths="20 35 45")
        if spec.cli_dest == "reading":
            example = f'reading={{"{key}": "{options[-1]}"}}'
            lines += [f"In Python, every function that runs a model takes ``{example}`` "
                      f"(or a :class:`sourceseek.Reading`).", ""]
        else:
            example = f'{cls}({key}="{options[-1]}")'
            lines += [f"In Python: ``{example}`` "
                      f"(:class:`{mod}.{cls}`), passed to :func:`sourceseek.monte_carlo`.", ""]
        return lines


class ReadingsTableDirective(_Generated):
    """``.. sourceseek-readings-table::``: one row per reading."""

    def rst(self) -> list[str]:
        rows = []
        for key, spec in READINGS.items():
            rows.append([f":doc:`{key} <{key}>`",
                         ", ".join(literal(o) for o in reading_options(spec)),
                         literal(reading_default(spec)), esc(spec.scope)])
        return list_table(["reading", "values", "default", "affects"], rows,
                          widths="20 30 15 35")


class AmbiguitiesDirective(_Generated):
    """``.. sourceseek-ambiguities::``: every recorded ambiguity."""

    option_spec = {"findings-only": directives.flag}

    def rst(self) -> list[str]:
        from sourceseek.core.readings import AMBIGUITIES

        documented = {s.ambiguity: s.key for s in READINGS.values()}
        rows = []
        for a in AMBIGUITIES:
            key = (f":doc:`{a.key} <{documented[a.key]}>`" if a.key in documented
                   else literal(a.key))
            opts = ", ".join(literal(o) for o in a.options) or "(a finding)"
            rows.append([key, esc(a.where), esc(a.issue), opts, esc(a.default)])
        return list_table(["key", "where", "issue", "options", "default"], rows,
                          widths="12 18 40 10 20")


@cache
def _all_modules() -> tuple[str, ...]:
    import sourceseek

    names = []
    for info in pkgutil.walk_packages(sourceseek.__path__, prefix="sourceseek."):
        if info.name.rpartition(".")[2] == "__main__":  # runs the command line
            continue
        importlib.import_module(info.name)
        names.append(info.name)
    return tuple(names)


class ExitStatusesDirective(_Generated):
    """``.. sourceseek-exit-statuses::``: every exception class and its exit status."""

    def rst(self) -> list[str]:
        from sourceseek.core.errors import SourceseekError

        _all_modules()  # every subclass is defined once its module is imported
        seen, order = set(), []
        stack = [SourceseekError]
        while stack:
            c = stack.pop(0)
            if c in seen:
                continue
            seen.add(c)
            order.append(c)
            stack.extend(sorted(c.__subclasses__(), key=lambda k: (k.__module__, k.__name__)))
        rows = []
        for c in order:
            first = (inspect.getdoc(c) or "").strip().split("\n\n")[0].replace("\n", " ")
            bases = ", ".join(b.__name__ for b in c.__bases__ if b is not SourceseekError
                              and b is not Exception)
            rows.append([f":class:`~{c.__module__}.{c.__qualname__}`",
                         literal(c.exit_status), esc(bases), esc(first)])
        return list_table(["exception", "exit status", "also a", "meaning (its docstring)"],
                          rows, widths="28 10 17 45")


_INLINE = re.compile(r"(``.+?``|(?<![\\\w])`[^`]+?`_{0,2})")


def _escape_bars_in_text(line: str) -> str:
    parts = _INLINE.split(line)
    return "".join(p if i % 2 else re.sub(r"(?<!\\)\|", r"\\|", p)
                   for i, p in enumerate(parts))


def escape_bars(lines: list[str]) -> list[str]:
    """Escape ``|`` in running text (not in literals, roles, literal blocks or directives).

    The docstrings write absolute values and norms as ``|x|``, which
    reStructuredText would read as a substitution reference.
    """
    out: list[str] = []
    block_indent: int | None = None  # inside a literal block or directive body
    opener = False  # the last non-blank line opened a block ("::" or a directive)
    last_indent = 0
    for line in lines:
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if block_indent is not None:
            if not stripped or indent > block_indent:
                out.append(line)
                continue
            block_indent = None
        if opener and stripped and indent > last_indent:
            block_indent = last_indent
            opener = False
            out.append(line)
            continue
        if stripped:
            opener = stripped.endswith("::") or stripped.startswith(".. ")
            last_indent = indent
        if stripped.startswith((">>>", "...")) or stripped.startswith(".. "):
            out.append(line)
            continue
        out.append(_escape_bars_in_text(line))
    return out


def _process_docstring(app, what, name, obj, options, lines) -> None:
    lines[:] = escape_bars(lines)


def _escape_help(node):
    """Escape ``|`` in the help and descriptions of a parsed parser (sphinx-argparse's dict)."""
    if isinstance(node, dict):
        return {k: (escape_bars_text(v) if k in ("help", "description", "epilog")
                    and isinstance(v, str) else _escape_help(v)) for k, v in node.items()}
    if isinstance(node, list):
        return [_escape_help(v) for v in node]
    return node


def escape_bars_text(text: str) -> str:
    """:func:`escape_bars` on a block of text."""
    return "\n".join(escape_bars(text.split("\n")))


class ArgParseDirective(argparse_ext.ArgParseDirective):
    """sphinx-argparse's ``argparse`` directive, with the help text escaped as docstrings are.

    The parser's help strings write ``|u|`` for an absolute value; sphinx-argparse
    parses them as reStructuredText, where that is a substitution reference.
    """

    def run(self):
        original = argparse_ext.parse_parser

        def parse_parser(*args, **kwargs):
            return _escape_help(original(*args, **kwargs))

        argparse_ext.parse_parser = parse_parser
        try:
            return super().run()
        finally:
            argparse_ext.parse_parser = original


class _DocstringProblems(logging.Filter):
    """Keep docutils problems inside the package's docstrings out of the warnings."""

    def __init__(self, app) -> None:
        super().__init__()
        self.app = app
        self.problems: list[str] = []
        import sourceseek

        self.package_dir = str(Path(sourceseek.__file__).resolve().parent)

    def filter(self, record: logging.LogRecord) -> bool:
        if self.app.config.sourceseek_docstring_problems != "report":
            return True
        location = getattr(record, "location", None)
        if (getattr(record, "type", None) == "docutils" and isinstance(location, str)
                and ":docstring of " in location and location.startswith(self.package_dir)):
            with contextlib.suppress(TypeError, ValueError):
                msg = record.msg % record.args if record.args else record.msg
                self.problems.append(f"{location}: {str(msg).splitlines()[0]}")
            return False
        return True


def _install_docstring_filter(app) -> _DocstringProblems:
    flt = _DocstringProblems(app)
    for handler in logging.getLogger(sphinx_logging.NAMESPACE).handlers:
        if isinstance(handler, sphinx_logging.WarningStreamHandler):
            handler.filters.insert(0, flt)  # before the warning is counted
    return flt


def _report_docstring_problems(app, exception) -> None:
    flt = getattr(app, "_sourceseek_docstring_filter", None)
    if flt is None or exception is not None:
        return
    problems = sorted(set(flt.problems))
    out = Path(app.outdir) / "_docstring_problems.txt"
    out.write_text("".join(p + "\n" for p in problems))
    if problems:
        logger.info("sourceseek docs: %d docstring problem(s) in src/ (not fatal; fix the "
                    "docstrings; listed in %s):", len(problems), out)
        for p in problems:
            logger.info("  %s", p)


def _drop_object_base(app, name, obj, options, bases) -> None:
    """Leave ``object`` out of "Bases:" (every class has it)."""
    bases[:] = [b for b in bases if b is not object]


def setup(app):
    """Register the directives and the docstring adapter."""
    app.connect("autodoc-process-bases", _drop_object_base)
    app.add_config_value("sourceseek_docstring_problems", "report", "env", types=[str])
    # after numpydoc (priority 500), on the reST it produced
    app.connect("autodoc-process-docstring", _process_docstring, priority=600)
    app.add_directive("argparse", ArgParseDirective, override=True)
    app._sourceseek_docstring_filter = _install_docstring_filter(app)
    app.connect("build-finished", _report_docstring_problems)
    app.add_directive("sourceseek-reading", ReadingDirective)
    app.add_directive("sourceseek-readings-table", ReadingsTableDirective)
    app.add_directive("sourceseek-ambiguities", AmbiguitiesDirective)
    app.add_directive("sourceseek-exit-statuses", ExitStatusesDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
