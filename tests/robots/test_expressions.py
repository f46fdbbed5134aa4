"""appell.robots.expressions: the grammar of robot-file expressions, parsed and never run.

* each accepted construct gives the SymPy expression built by hand;
* each refused construct gives its own message;
* Hypothesis: text from the grammar, mutations of it and garbage either parse to a
  SymPy expression or raise ExpressionError, never anything else;
* an independent check: a few hundred random well-formed expressions agree with
  SymPy's own parser (trusted test text only) at random points.
"""
from __future__ import annotations

import cmath
import math
import random
import re
import time

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sympy.parsing.sympy_parser import parse_expr, standard_transformations

from appell.robots.expressions import (
    MAX_LENGTH,
    RESERVED_NAMES,
    ExpressionError,
    evaluate,
    parse_expression,
)

a, b = sp.symbols("a b", positive=True)
c = sp.Symbol("c", real=True)
SYMBOLS = {"a": a, "b": b, "c": c}
SLOW = 10.0      # seconds: a bound no machine should reach, so the test never depends on speed
RELAXED = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])


def parse(text):
    return parse_expression(text, SYMBOLS)


def refused(text) -> str:
    with pytest.raises(ExpressionError) as info:
        parse(text)
    message = str(info.value)
    assert "\n" not in message
    return message


# ----------------------------------------------------------------------------
# Accepted constructs

@pytest.mark.parametrize("text, expected", [
    ("2", sp.Integer(2)),
    ("0.1", sp.Rational(1, 10)),
    (".5", sp.Rational(1, 2)),
    ("1.", sp.Integer(1)),
    ("1e-3", sp.Rational(1, 1000)),
    ("2.5E2", sp.Integer(250)),
    ("a", a),
    ("pi", sp.pi),
    ("a + b", a + b),
    ("a - b", a - b),
    ("a * b", a * b),
    ("a / b", a / b),
    ("a ** 2", a**2),
    ("a**-1", 1 / a),
    ("a**0.5", sp.sqrt(a)),
    ("a**(1/3)", a**sp.Rational(1, 3)),
    ("a**16", a**16),
    ("-a", -a),
    ("+a", a),
    ("--a", a),
    ("(a + b) * c", (a + b) * c),
    ("a + b * c", a + b * c),
    ("2**3**2", sp.Integer(512)),                 # ** is right-associative, as in Python
    ("a - b - c", a - b - c),                     # - is left-associative
    ("a / b / c", a / b / c),
    ("sqrt(a)", sp.sqrt(a)),
    ("sin(a)", sp.sin(a)),
    ("cos(a)", sp.cos(a)),
    ("tan(a)", sp.tan(a)),
    ("atan(a)", sp.atan(a)),
    ("exp(a)", sp.exp(a)),
    ("atan2(c, a)", sp.atan2(c, a)),
    ("Rational(1, 3) * a", a / 3),
    ("Rational(-2, 4)", sp.Rational(-1, 2)),
    ("2*a - sqrt(a**2)", a),
    ("m1*r**2/2".replace("m1", "a").replace("r", "b"), a * b**2 / 2),
    ("sin(pi/6)", sp.Rational(1, 2)),
    ("  a  ", a),
    ("0.1*a + 0.2*a", 3 * a / 10),                # exact: 0.1 is 1/10, not a binary float
    ("1" * 30, sp.Integer(int("1" * 30))),        # 30 digits: the largest literal
    ("1e300", sp.Integer(10)**300),
])
def test_accepted(text, expected):
    result = parse(text)
    assert isinstance(result, sp.Expr)
    assert result == expected, (result, expected)
    assert not result.atoms(sp.Float)             # numbers are exact


def test_a_parameter_named_like_a_sympy_name_is_the_parameter():
    S, E, I = sp.symbols("S E I", positive=True)
    result = parse_expression("S*E + I", {"S": S, "E": E, "I": I})
    assert result == S * E + I and not result.has(sp.E, sp.I)


def test_reserved_names_are_the_functions_and_pi():
    assert RESERVED_NAMES == {"sqrt", "sin", "cos", "tan", "atan", "atan2", "exp", "Rational",
                              "pi"}


# ----------------------------------------------------------------------------
# Refused constructs, each with its message

@pytest.mark.parametrize("text, fragment", [
    ("sin(\"__import__('os').system('touch X')\")", "a string is not allowed"),
    ("().__class__.__bases__[0].__subclasses__()", "may be called, by name"),
    ("[x for x in ()]", "a comprehension is not allowed"),
    ("{x: 1 for x in ()}", "a comprehension is not allowed"),
    ("sin(x for x in ())", "a comprehension is not allowed"),
    ("lambda: 1", "lambda is not allowed"),
    ("a.real", "attribute access (.) is not allowed"),
    ("a[0]", "a subscript"),
    ("sin(a, evaluate=False)", "keyword arguments are not allowed"),
    ("sin(**{})", "keyword arguments are not allowed"),
    ("atan2(*(a, b))", "*-unpacking is not allowed"),
    ("f'{a}'", "an f-string is not allowed"),
    ("Function('f')(a)", "may be called, by name"),
    ("__import__", "unknown symbol(s) __import__"),
    ("__import__(a)", "unknown function(s) __import__"),
    ("b'x'", "bytes is not allowed"),
    ("1j", "a complex number is not allowed"),
    ("(a := 1)", "assignment (:=) is not allowed"),
    ("True", "True is not allowed"),
    ("None", "None is not allowed"),
    ("...", "... is not allowed"),
    ("a == b", "not a scalar expression"),
    ("a and b", "and/or"),
    ("a if b else c", "if-else is not allowed"),
    ("a, b", "a tuple"),
    ("[a]", "a list is not allowed"),
    ("{a}", "a set is not allowed"),
    ("{a: b}", "a dict is not allowed"),
    ("not a", "not is not allowed"),
    ("~a", "~ is not allowed"),
    ("a // b", "// is not allowed"),
    ("a % b", "% is not allowed"),
    ("a @ b", "@ is not allowed"),
    ("a << 1", "<< is not allowed"),
    ("a | b", "| is not allowed"),
    ("a & b", "& is not allowed"),
    ("a^2", "write powers with **"),
    ("0x10", "write numbers in decimal digits"),
    ("0b11", "write numbers in decimal digits"),
    ("1_000", "write numbers in decimal digits"),
    ("1" * 31, "has 31 digits (at most 30)"),
    ("1e401", "out of range"),
    ("1e400", "is not finite"),
    ("1e308*10", None),                           # finite and in range: accepted below
    ("sin", "sin is a function"),
    ("foo(a)", "unknown function(s) foo"),
    ("d + e", "unknown symbol(s) d, e"),
    ("sin(a, b)", "sin takes 1 argument, got 2"),
    ("atan2(a)", "atan2 takes 2 arguments, got 1"),
    ("Rational(a, 2)", "two integer literals"),
    ("Rational(1.5, 2)", "two integer literals"),
    ("Rational(1, 0)", "divides by zero"),
    ("a**b", "an exponent must be a number"),
    ("a**pi", "an exponent must be a number"),
    ("a**17", "too large (at most 16"),
    ("a**-17", "too large (at most 16"),
    ("9**9**9**9", "too large"),
    ("10**10**10", "too large"),
    ("((a**16)**16)", "makes a power with exponent"),
    ("(((7**16)**16)**16)**16", "more than 400 digits"),
    ("((2.5**16)**16)**16", "more than 400 digits"),
    ("exp(1e300)", "more than 400 digits"),
    ("*".join(["1" * 30] * 20), "more than 400 digits"),
    ("(" * 51 + "a" + ")" * 51, "brackets are nested 51 deep (at most 50)"),
    ("-" * 200 + "a", "nests more than 100 levels"),
    ("a" * (MAX_LENGTH + 1), f"at most {MAX_LENGTH}"),
    ("a\n+ b", "a control character"),
    ("a\x00", "a control character"),
    ("\uff41", "not ASCII"),
    ("", "invalid syntax"),
    ("a +* 2", "invalid syntax"),
    ("2 a", "invalid syntax"),
    ("(a", "invalid syntax"),
])
def test_refused(text, fragment):
    if fragment is None:
        assert parse(text) == sp.Integer(10)**309
        return
    message = refused(text)
    assert fragment in message, message


def test_a_long_flat_sum_is_not_too_deep():
    """a + a + ... counts as one level: the depth bound is about nesting, not length."""
    assert parse("+".join(["a"] * 300)) == 300 * a


def test_the_whole_text_is_never_in_a_message():
    message = refused("a+" * 5000 + "a")
    assert len(message) < 300 and "10001 characters" in message


def test_a_non_string_is_refused():
    with pytest.raises(ExpressionError, match="must be a string"):
        parse_expression(3, SYMBOLS)


# ----------------------------------------------------------------------------
# evaluate: machine floats, never unbounded precision

@pytest.mark.parametrize("text, value", [
    ("a*b + 1", 0.5 * 2.0 + 1),
    ("sqrt(c)", 1.5j),                    # c = -2.25
    ("atan2(c, a)", math.atan2(-2.25, 0.5)),
    ("exp(a)*cos(pi*b)", math.exp(0.5)),
    ("sqrt(c**2)", 2.25),                 # Abs(c)
])
def test_evaluate(text, value):
    got = evaluate(parse(text), {a: 0.5, b: 2.0, c: -2.25})
    assert cmath.isclose(got, value, rel_tol=1e-14, abs_tol=1e-15)


@pytest.mark.parametrize("text, fragment", [
    ("exp(exp(exp(9*a)))", "overflows"),
    ("a/(b - b)", "divides by zero"),
    ("exp(1000*a)", "overflows"),
])
def test_evaluate_refuses_what_overflows(text, fragment):
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match=fragment):
        evaluate(parse(text), {a: 1.0, b: 2.0})
    assert time.perf_counter() - start < SLOW


# ----------------------------------------------------------------------------
# Hypothesis: the grammar, its mutations, garbage

NUMBERS = st.one_of(st.integers(0, 10**6).map(str),
                    st.sampled_from(["0.5", ".25", "1e-3", "2.5E2", "3.", "0"]),
                    st.floats(0, 1e6, allow_nan=False).map(repr))
LEAVES = st.one_of(NUMBERS, st.sampled_from(["a", "b", "c", "pi"]))
EXPONENTS = st.sampled_from(["2", "3", "-1", "0.5", "(1/3)", "(-2)", "16", "0"])
FUNCTIONS1 = st.sampled_from(["sqrt", "sin", "cos", "tan", "atan", "exp"])


def _extend(inner):
    return st.one_of(
        st.tuples(inner, st.sampled_from(["+", "-", "*", "/"]), inner).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(inner, EXPONENTS).map(lambda t: f"({t[0]})**{t[1]}"),
        inner.map(lambda x: f"-{x}"),
        st.tuples(FUNCTIONS1, inner).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(inner, inner).map(lambda t: f"atan2({t[0]}, {t[1]})"),
        st.tuples(st.integers(-99, 99), st.integers(1, 99)).map(
            lambda t: f"Rational({t[0]}, {t[1]})"),
    )


GRAMMAR = st.recursive(LEAVES, _extend, max_leaves=25)
TOKENS = ["(", ")", "*", "**", "/", "+", "-", ".", "[", "]", "{", "}", "'", '"', ",", ":",
          "=", "lambda ", " for ", " in ", "__class__", "__import__", "f'", "j", "e", "_",
          "9", "0x", "^", "@", "\\", "\n", "\x00", "sin", "Rational", "**9**9", "é"]


@st.composite
def mutated(draw):
    text = draw(GRAMMAR)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        j = min(len(text), i + draw(st.integers(0, 3)))
        text = text[:i] + draw(st.sampled_from(TOKENS + [""])) + text[j:]
    return text


def parses_or_refuses(text):
    start = time.perf_counter()
    try:
        result = parse(text)
    except ExpressionError as exc:
        assert "\n" not in str(exc)
    else:
        assert isinstance(result, sp.Expr)
        assert result.free_symbols <= {a, b, c}
    assert time.perf_counter() - start < SLOW


@RELAXED
@given(GRAMMAR)
def test_grammar_text_parses_or_is_refused(text):
    parses_or_refuses(text)


@RELAXED
@given(mutated())
def test_mutated_text_parses_or_is_refused(text):
    parses_or_refuses(text)


@RELAXED
@given(st.text(max_size=200))
def test_garbage_parses_or_is_refused(text):
    parses_or_refuses(text)


@RELAXED
@given(st.text(alphabet="ab()*+-/.0123456789e ,sqrtinpexRational", max_size=80))
def test_near_grammar_garbage_parses_or_is_refused(text):
    parses_or_refuses(text)


@RELAXED
@given(st.lists(st.sampled_from(TOKENS + ["a", "b", "2"]), max_size=40).map("".join))
def test_token_soup_parses_or_is_refused(text):
    parses_or_refuses(text)


# ----------------------------------------------------------------------------
# Independent check: agreement with SymPy's own parser on trusted, random expressions

def random_expression(rng: random.Random, depth: int) -> str:
    if depth == 0 or rng.random() < 0.25:
        return rng.choice(["a", "b", "c", "pi", str(rng.randint(1, 9)), "0.5", "1.25",
                           "2e-1", str(rng.randint(10, 999))])
    kind = rng.randrange(6)
    x = random_expression(rng, depth - 1)
    if kind == 0:
        return f"({x} {rng.choice('+-*/')} {random_expression(rng, depth - 1)})"
    if kind == 1:
        return f"({x})**{rng.choice(['2', '3', '-1', '0.5', '(1/3)', '(-2)'])}"
    if kind == 2:
        return f"-{x}"
    if kind == 3:
        return f"{rng.choice(['sqrt', 'sin', 'cos', 'atan', 'exp'])}({x})"
    if kind == 4:
        return f"atan2({x}, {random_expression(rng, depth - 1)})"
    return f"Rational({rng.randint(-9, 9)}, {rng.randint(1, 9)})*{x}"


def sympy_reference(text):
    """SymPy's own reading (test text only: parse_expr runs Python)."""
    e = parse_expr(text, local_dict=dict(SYMBOLS), global_dict={
        "Integer": sp.Integer, "Float": sp.Float, "Symbol": sp.Symbol, "Rational": sp.Rational,
        "sqrt": sp.sqrt, "sin": sp.sin, "cos": sp.cos, "atan": sp.atan, "exp": sp.exp,
        "atan2": sp.atan2, "pi": sp.pi}, transformations=standard_transformations)
    return sp.nsimplify(e, rational=True)


def numeric(e, point):
    v = complex(e.evalf(30, subs=point))
    return v if cmath.isfinite(v) else None


def close(x, y):
    return abs(x - y) <= 1e-9 * max(1.0, abs(x), abs(y))


def test_agrees_with_sympy_on_random_expressions():
    rng = random.Random(20240614)
    compared = 0
    for _ in range(400):
        text = random_expression(rng, rng.randint(1, 4))
        try:
            ours = parse(text)
        except ExpressionError as exc:               # only the bounds may refuse one
            assert "too large" in str(exc) or "400 digits" in str(exc) or \
                "makes a power" in str(exc), (text, exc)
            continue
        theirs = sympy_reference(text)
        for _ in range(3):
            point = {a: rng.uniform(0.2, 3), b: rng.uniform(0.2, 3), c: rng.uniform(-3, 3)}
            x, y = numeric(ours, point), numeric(theirs, point)
            if x is None or y is None:
                assert x is None and y is None, text
                continue
            assert close(x, y), (text, x, y)
            try:
                z = evaluate(ours, point)            # machine floats agree with evalf
            except ExpressionError:
                continue                             # an intermediate overflows
            huge = any(abs(complex(f.args[0].evalf(subs=point))) > 1e6     # sin(6.9e63)
                       for f in ours.atoms(sp.sin, sp.cos, sp.tan))           # is noise
            if not huge and abs(x.imag) < 1e-9 * max(1.0, abs(x)):   # nor a branch cut
                assert abs(z - x) <= 1e-7 * max(1.0, abs(x)), (text, z, x)
            compared += 1
    assert compared >= 600


def test_the_documented_bounds_are_the_code_s():
    from pathlib import Path

    from appell.robots import expressions as ex
    from appell.robots import spec
    doc = Path(__file__).resolve().parents[2] / "docs" / "robot-file.md"
    if not doc.exists():
        pytest.skip("docs/robot-file.md is not next to the tests")
    text = doc.read_text(encoding="utf-8")
    for fragment in (f"| {ex.MAX_LENGTH} characters |", f"| {ex.MAX_BRACKETS} levels",
                     f"| {ex.MAX_DEPTH} levels", f"| {ex.MAX_LITERAL_DIGITS} significant digits",
                     f"from −{ex.MAX_LITERAL_EXPONENT} to {ex.MAX_LITERAL_EXPONENT}",
                     f"≤ {ex.MAX_EXPONENT}", f"| {ex.MAX_NUMBER_DIGITS} digits",
                     f"at most **{spec.MAX_WHEELS} wheels**",
                     f"at most **{spec.MAX_CASTOR_WHEELS} castor wheels**",
                     f"**{spec.MAX_PASSIVE_CASTORS} passive castors**",
                     f"**{spec.MAX_PARAMETERS} parameters**", "at most **1 MiB**",
                     f"at most **{spec.MAX_TEXT} characters**",
                     spec.NAME_PATTERN.pattern, spec.LABEL_PATTERN.pattern):
        assert fragment in text, fragment
    assert spec.MAX_FILE_BYTES == 1 << 20


@pytest.mark.parametrize("text, fragment", [
    ("a**0.7071", "q = 10000"),
    ("a**0.5**0.5", "is a fraction p/q"),
    ("a**(1/5)", "q = 5"),
    ("(a+b+c)**16", "153 terms"),
    ("(a+b)**16*(b+c)**16", "289 terms"),
    ("a + (a+b)**9*(b+c)**9", "terms (at most 64)"),
])
def test_expressions_that_would_make_the_derivation_explode_are_refused(text, fragment):
    with pytest.raises(ExpressionError, match=re.escape(fragment)):
        parse_expression(text, SYMBOLS)


@pytest.mark.parametrize("text", ["a**0.5", "a**(1/3)", "a**(-3/4)", "(a+b)**2*(b+c)**2",
                                  "(a+b+c)**3", "sqrt(a**2 + b**2)"])
def test_ordinary_powers_stay_accepted(text):
    assert isinstance(parse_expression(text, SYMBOLS), sp.Expr)


@pytest.mark.parametrize("text, fragment", [
    ("sqrt(sqrt(sqrt(a)))", "exponent 1/8"),
    ("a*(sqrt(2) + sqrt(3) + sqrt(5) + sqrt(7) + sqrt(11))", "5 distinct irrational constants"),
    ("a*sin(sqrt(2))*sin(sqrt(3))*sin(sqrt(5))", "6 distinct irrational constants"),
    ("a*sqrt(3 + sqrt(3 + sqrt(3)))", "3 deep"),
    ("a*exp(sin(sqrt(2)))", "3 deep"),
])
def test_irrational_constants_past_their_bounds_are_refused(text, fragment):
    from appell.robots.expressions import check_irrationals
    with pytest.raises(ExpressionError, match=re.escape(fragment)):
        check_irrationals(parse_expression(text, SYMBOLS), text)
        raise AssertionError("not refused")     # sqrt(sqrt(sqrt(a))): refused by the parser


@pytest.mark.parametrize("text, count, depth", [
    ("a*sqrt(3)/2", 1, 1), ("a*sin(sqrt(2))", 2, 2), ("pi*a**2", 1, 1),
    ("a*(sqrt(2) + sqrt(3) + sqrt(5) + sqrt(7))", 4, 1), ("a**(1/3) + b", 1, 1),
    ("cos(2*pi/3)*a", 0, 0), ("a + b**2", 0, 0)])
def test_irrational_constants_within_their_bounds_are_counted(text, count, depth):
    from appell.robots.expressions import check_irrationals, irrational_nesting, irrationals
    e = parse_expression(text, SYMBOLS)
    check_irrationals(e, text)
    assert (len(irrationals(e)), irrational_nesting(e)) == (count, depth)
