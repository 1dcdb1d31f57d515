import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from sourceseek.core.errors import ExpressionError, UnknownNameError
from sourceseek.symbolic import symbols as S
from sourceseek.symbolic.exprparse import MAX_CHARS, parse_expression
from sourceseek.symbolic.fields import get_field


def test_parses_the_papers_maps():
    z1, z2 = S.z1, S.z2
    assert sp.simplify(parse_expression("-z1**2-(z2-z1**2)**2") - (-z1**2 - (z2 - z1**2) ** 2)) == 0
    assert parse_expression("-z1**2 - (z2**2 - z1**3)**2") == -z1**2 - (z2**2 - z1**3) ** 2
    assert parse_expression("68.54*z1") == sp.Rational(6854, 100) * z1
    assert parse_expression("exp(-z1**2)*cos(z2) + pi") == sp.exp(-z1**2) * sp.cos(z2) + sp.pi
    assert parse_expression("-c1*(z1-z1_star)**2") == -S.c1 * (z1 - S.z1_star) ** 2
    assert parse_expression("1e-3*z1") == z1 / 1000
    assert parse_expression("z1**0.5") == sp.sqrt(z1)


@pytest.mark.parametrize("text, token", [
    ("__import__('os').system('ls')", "'"),
    ("__import__", "__import__"),
    ("z1.real", "z1.real"),
    ("(lambda: 1)()", ":"),
    ("z1; z2", ";"),
    ("`z1`", "`"),
    ("z1.__class__", "z1.__class__"),
    ("os.system", "os.system"),
    ("open", "open"),
    ("eval(z1)", "eval"),
    ("getattr(z1, z2)", "getattr"),
    ("z1 if z2 else 1", "z1 if z2 else 1"),
    ("[z1]", "["),
    ("z1^2", "^"),
    ("z1 < z2", "<"),
    ("sin(z1, z2)", "sin(z1, z2)"),
    ("sin", "sin"),
    ("sin(x=z1)", "="),
    ("z3 + z1", "z3"),
    ("z1 @ z2", "@"),
    ("'z1'", "'"),
    ("1j*z1", "1j"),
    ("True*z1", "True"),
    ("z1**z2", "z2"),
    ("z1, z2", "z1, z2"),
    ("z1 and z2", "z1 and z2"),
])
def test_refuses_and_names_the_token(text, token):
    with pytest.raises(ExpressionError) as exc:
        parse_expression(text)
    msg = str(exc.value)
    assert token in msg and "\n" not in msg


@pytest.mark.parametrize("text, what", [
    ("z1**(10**10)", "exponent"),
    ("z1**100", "exponent"),
    ("((((z1**8)**8)**8)**8)", "degree"),
    ("z1*" * 70 + "z1", "degree"),
    ("-" * 250 + "z1", "nested"),
    ("z1+" * 300 + "z1", "too long"),
    ("z1 + " * 150 + "1", "too long"),
    ("1" * 40 + "*z1", "numbers"),
    ("1/0", "division by zero"),
    ("0**-1", "0 to a non-positive power"),
    # numbers the expression computes are bounded too, before any big-integer work
    ("(((9)**32)**32)**32*z1**2", "exceeds 10\\^300"),
    ("(((((9)**32)**32)**32)**32)**32", "exceeds 10\\^300"),
    ("(0.5**32)**32*z1", "exceeds 10\\^300"),
    ("1e15*" * 21 + "z1", "exceeds 10\\^300"),
    ("", "empty"),
    ("   ", "empty"),
    ("z1 +", "not a formula"),
    ("2 z1", "not a formula"),
])
def test_size_limits_and_malformed(text, what):
    with pytest.raises(ExpressionError, match=what):
        parse_expression(text)


def test_hundred_thousand_characters_refused_fast():
    import time

    t0 = time.perf_counter()
    with pytest.raises(ExpressionError, match="too long"):
        parse_expression("z1+" * 33333 + "z1")
    assert time.perf_counter() - t0 < 0.5


def test_field_names_and_unknowns():
    assert get_field("quadratic").J == -S.z1**2 - S.z2**2
    assert get_field("nonquadratic_esc").name == "parabolic_valley"
    with pytest.raises(UnknownNameError, match="unknown field 'bowl'"):
        get_field("bowl")
    f = get_field("-(z1-1)**2 - z2**2")
    assert f.name == "expr" and f.is_quadratic


@given(st.text(max_size=60))
def test_fuzz_never_raises_anything_else(text):
    try:
        expr = parse_expression(text)
    except ExpressionError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(expr, sp.Basic)
    assert expr.free_symbols <= {S.z1, S.z2, S.c1, S.c2, S.J_star, S.z1_star, S.z2_star}


_atoms = st.sampled_from(["z1", "z2", "1", "2.5", "pi", "c1"])


@st.composite
def _exprs(draw, depth=0):
    if depth > 3 or draw(st.booleans()):
        return draw(_atoms)
    kind = draw(st.sampled_from(["+", "-", "*", "**", "f", "neg"]))
    a = draw(_exprs(depth + 1))
    if kind == "f":
        return f"{draw(st.sampled_from(['sin', 'cos', 'exp', 'tanh']))}({a})"
    if kind == "neg":
        return f"-({a})"
    if kind == "**":
        return f"({a})**{draw(st.integers(0, 3))}"
    return f"({a}){kind}({draw(_exprs(depth + 1))})"


@given(_exprs())
def test_fuzz_valid_expressions_parse_to_the_same_mathematics(text):
    expr = parse_expression(text)
    # compare with SymPy's own reading of the same (trusted, generated) text
    ref = sp.parse_expr(text, local_dict={"z1": S.z1, "z2": S.z2, "c1": S.c1, "pi": sp.pi})
    pt = {S.z1: sp.Rational(3, 7), S.z2: sp.Rational(-2, 5), S.c1: sp.Rational(5, 3)}
    a, b = complex(sp.N(expr.subs(pt))), complex(sp.N(ref.subs(pt)))
    assert abs(a - b) <= 1e-9 * (1 + abs(b))


def test_max_chars_constant_is_enforced_exactly():
    ok = "z1" + "+z1" * ((MAX_CHARS - 2) // 3)
    assert len(ok) <= MAX_CHARS
    parse_expression(ok)
