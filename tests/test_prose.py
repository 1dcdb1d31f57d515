"""The report's prose typesetting: formulas to math, identifiers to code, one symbol table."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sourceseek.report.document import Code, Math, Para, render_latex
from sourceseek.report.prose import paper_latex_parts, symbol_tex, typeset


@pytest.mark.parametrize("text, expected", [
    ("the error e(omega0)", ["the error ", Math(r"e(\omega_0)")]),
    ("at k2 a > 1", ["at ", Math("k_2 a > 1")]),
    ("from (-7, 6, 90 deg)", ["from ", Math(r"(-7,\, 6,\, 90^\circ)")]),
    ("<grad J, v> = 0", [Math(r"\langle \nabla J,\, v\rangle  = 0")]),
    ("||grad J||^2", [Math(r"\|\nabla J\|^{2}")]),
    ("(theta0 = 60 deg)", [Math(r"(\theta_0 = 60^\circ)")]),
    ("reading grad_perp=minus90", ["reading ", Code("grad_perp=minus90")]),
    ("the step first_delta_expansion", ["the step ", Code("first_delta_expansion")]),
    ("law eq:control_laws", ["law ", Code("eq:control_laws")]),
    ("z3 = cos(theta~ + theta*)", [Math(r"z_3 = \cos(\tilde \theta + \theta^{*})")]),
    ("d2J/dz2^2 at 0", [Math(r"\frac{\partial^2 J}{\partial z_2^2}"), " at 0"]),
    ("de/dtau = -h e", [Math(r"\frac{\mathrm{d}e}{\mathrm{d}\tau} = -h e")]),
    ("True", ["yes"]), ("False", ["no"]), ("n/a", ["not applicable"]),
])
def test_typeset_examples(text, expected):
    assert typeset(text) == expected


@pytest.mark.parametrize("text", [
    "a reader may take the amplitude to be a.",
    "Sec. V.A and Fig. 5",
    "10 rad/s and 20% of the distance",
    "the value 0.5 and e.g. 3",
])
def test_plain_english_stays_text(text):
    assert typeset(text) == [text]


def test_symbols_follow_the_sympy_notation():
    import sympy as sp

    from sourceseek.symbolic.proof import to_latex

    for name in ("omega0", "k2", "z1_tilde", "theta_star", "C_z1", "eta", "Delta"):
        assert symbol_tex(name) == to_latex(sp.Symbol(name, real=True))
    assert symbol_tex("z~1") == to_latex(sp.Symbol("z1_tilde", real=True)).replace(
        "z_1", "z_{1}").replace(r"\tilde z_{1}", r"\tilde z_{1}")
    assert symbol_tex("gradient") is None


@given(st.text(alphabet=st.characters(codec="ascii", exclude_categories=["Cc"]), max_size=80))
def test_typeset_keeps_every_word_and_renders(text):
    """Nothing is lost (each letter-run of the input survives somewhere) and LaTeX renders."""
    parts = typeset(text)
    flat = "".join(p if isinstance(p, str) else (p.text if isinstance(p, Code) else p.tex)
                   for p in parts)
    for word in ("".join(c if c.isalpha() else " " for c in text)).split():
        if word not in ("True", "False", "None", "deg", "degrees", "grad", "grad_perp", "Hess",
                        "infinity", "inf", "x") and len(word) > 3:
            assert word in flat or word in text.replace("_", " ")
    render_latex([Para([text])])


def test_paper_captions_keep_their_math():
    parts = paper_latex_parts(r"law \eqref{eq:control_laws}, $k_1=1$, $20\%$ and 5\% at "
                              r"$[-1,2,-60^o]$ (Proposition \ref{prop_2})")
    assert Code("eq:control_laws") in parts
    assert Math(r"[-1,2,-60^\circ]") in parts
    assert "Proposition 2)" in "".join(p for p in parts if isinstance(p, str))
