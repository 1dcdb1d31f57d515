"""The report's template language (sourceseek.report.templates): blocks, numbers, errors."""

import jinja2
import pytest

from sourceseek.report.build import Section
from sourceseek.report.document import (
    Bullets,
    Code,
    Figure,
    Heading,
    Math,
    Num,
    Para,
    Table,
    iter_numbers,
    render_markdown,
)
from sourceseek.report.templates import render_text, template_names


def _section(results=None):
    sec = Section("s", "S", 1)
    sec.results = results or {}
    return sec


def test_blocks_of_every_kind():
    src = """## A heading

A paragraph over
   two lines with `code`, $x^2$ and {{ num("a.b", ".3g", "m") }}.

@table widths=0.3,0.6
| name | value |
{% for k in ["x", "y"] %}
| {{ k }} | {{ num("a.list." ~ loop.index0, "d") }} |
{% endfor %}

@figure figures/f width=1.0
Caption {{ num("a.b", ".2f") }}.

- first {{ "item" }}
  continued
- second
"""
    sec = _section({"a": {"b": 1.23456, "list": [3, 4]}})
    blocks = render_text(src, {}, section=sec)
    assert blocks == [
        Heading("A heading", 2),
        Para(["A paragraph over two lines with ", Code("code"), ", ", Math("x^2"), " and ",
              Num("s.a.b", 1.23456, ".3g", "m"), "."]),
        Table(["name", "value"], [["x", Num("s.a.list.0", 3, "d")],
                                  ["y", Num("s.a.list.1", 4, "d")]], widths=["0.3", "0.6"]),
        Figure("figures/f", ["Caption ", Num("s.a.b", 1.23456, ".2f"), "."], width="1.0"),
        Bullets([["first item continued"], ["second"]]),
    ]
    assert [n.key for n in iter_numbers(blocks)] == ["s.a.b", "s.a.list.0", "s.a.list.1",
                                                      "s.a.b"]


def test_record_stores_the_value_and_none_prints_na():
    sec = _section({"data": 1})
    blocks = render_text('x {{ record("r.k", v, "g") }}, {{ record("r.n", none, "g") }}, '
                         '{{ record("r.nan", nan, "g") }}, {{ num("r.n", "g") }}',
                         {"v": 2.5, "nan": float("nan")}, section=sec)
    assert list(sec.results) == ["data", "r"]
    assert sec.results["r"]["k"] == 2.5 and sec.results["r"]["n"] is None
    assert blocks == [Para(["x ", Num("s.r.k", 2.5, "g"), ", n/a, n/a, n/a"])]


def test_conditionals_and_whitespace():
    src = """one{{ "," if flag else "." }}
{% if flag %}
two
{% endif %}
three
"""
    assert render_markdown(render_text(src, {"flag": True}, section=_section())) == \
        "one, two three\n"
    assert render_markdown(render_text(src, {"flag": False}, section=_section())) == \
        "one. three\n"


def test_values_are_text_never_markup():
    blocks = render_text("{{ v }}", {"v": "# not a heading\n\n$x$ `y` | z"},
                         section=_section())
    assert blocks == [Para(["# not a heading\n\n$x$ `y` | z"])]


@pytest.mark.parametrize("src, ctx, error", [
    ("{{ x }}", {"x": 1.5}, jinja2.TemplateError),       # a bare number
    ("{{ missing }}", {}, jinja2.UndefinedError),         # a name the context lacks
    ('{{ num("no.such", "g") }}', {}, KeyError),          # a key the results lack
    ("a $b", {}, jinja2.TemplateError),                   # unbalanced math
    ("@table\n| a |\nb", {}, jinja2.TemplateError),       # a row without bars
    ("#heading", {}, jinja2.TemplateError),               # a heading needs '# '
    ("@equation a b", {}, jinja2.TemplateError),          # one label at most
])
def test_errors(src, ctx, error):
    with pytest.raises(error):
        render_text(src, ctx, section=_section())


def test_the_sections_templates_are_stored():
    assert {"drive_study", "fan_field", "lab_montecarlo"} <= set(template_names())
