"""Robot-file expressions: appell's own small grammar, parsed and never evaluated as code.

A robot file writes geometry and inertia as strings such as ``"m1*r**2/2"``.  Those
strings come from whoever wrote the file, so they are read by a parser of a fixed
grammar, not by ``eval``, ``sympify`` or ``parse_expr`` (SymPy's parser runs Python:
a string argument or an attribute chain reaches ``os.system``).  The text is parsed by
Python's :func:`ast.parse` (which only builds a tree), every node is checked against a
whitelist, and the SymPy expression is built node by node from SymPy constructors.

The grammar (a strict subset of Python's expression syntax)::

    expr     := number | name | "(" expr ")" | ("+" | "-") expr
              | expr ("+" | "-" | "*" | "/" | "**") expr
              | function "(" expr ["," expr] ")" | "Rational(" integer "," integer ")"
    number   := decimal digits with an optional fraction and exponent: 2, 0.5, .5, 1e-3
    name     := a parameter of the file, or pi
    function := sqrt | sin | cos | tan | atan | exp (one argument) | atan2 (two)

``Rational(p, q)`` takes two integer literals (each may carry a sign).  Numbers become
exact rationals (``0.1`` is 1/10), as :func:`sympy.nsimplify` with ``rational=True``
makes them.

Bounds, each refused with its own message (:class:`ExpressionError`) before anything
large is computed: the text length, the bracket nesting (counted before
:func:`ast.parse`, so the parser's own recursion cannot be exhausted), the tree depth,
the digits of a literal, the exponent of a power (a number, ``|p| <= 16``, a fraction
p/q only with ``q <= 4``, also after SymPy combined the powers), the size of every
number the expression makes (estimated before a power or ``exp`` is computed, so
``9**9**9**9`` is refused at once instead of computed), and the count and nesting of
irrational constants and radicals (``sqrt(2)``, ``sin(sqrt(3))``, ``pi``), which the
derivation's simplifier cannot hold in its polynomial ring.

:func:`evaluate` gives the value of a built expression with machine floats, never with
SymPy's arbitrary precision: an expression whose value overflows (``exp(exp(exp(9)))``)
is refused instead of being evaluated at ever larger precision.
"""
from __future__ import annotations

import ast
import cmath
import math
import re
import warnings
from typing import Mapping

import sympy as sp

from ..symbolic.budget import expanded_terms, irrationals, is_irrational

__all__ = ["ExpressionError", "FUNCTIONS", "RESERVED_NAMES", "check_irrationals", "evaluate",
           "irrationals", "irrational_nesting", "parse_expression"]


class ExpressionError(ValueError):
    """An expression is refused; ``str()`` is the reason, one line, quoting the text."""


MAX_LENGTH = 1000           # characters of one expression
MAX_BRACKETS = 50           # nesting of ( [ {
MAX_DEPTH = 100             # levels of the syntax tree (a + b + c ... counts once)
MAX_LITERAL_DIGITS = 30     # significant digits of one number literal
MAX_LITERAL_EXPONENT = 400  # |e| of a literal's decimal exponent, 1e-400 .. 1e400
MAX_EXPONENT = 16           # |p| of every power x**p
MAX_EXPONENT_DENOMINATOR = 4   # q of a fractional exponent p/q: 1/2, 1/3, 3/4 (0.7071 is not)
MAX_TERMS = 64              # terms of the expression multiplied out (the derivation's cost)
MAX_NUMBER_DIGITS = 400     # digits of every number the expression makes
# Irrational constants (sqrt(2), sin(sqrt(3)), pi) and radicals of symbols fall outside the
# simplifier's polynomial ring (appell.symbolic.simplify): each one it meets sends it down
# the general SymPy route, whose cost grows exponentially with their count and nesting.
# The built-in robots need at most one, one deep (kiwi3: sqrt(3)); tests/robots/
# test_derivation_limits.py keeps them below these bounds.
MAX_IRRATIONALS = 4         # distinct irrational constants and radicals in one expression
MAX_IRRATIONAL_NESTING = 2  # one inside another: sin(sqrt(2)) is 2, sqrt(3 + sqrt(3 + sqrt(3))) 3
_MAX_BITS = int(MAX_NUMBER_DIGITS * math.log2(10))

#: Functions of one argument by name, and their SymPy constructors.
FUNCTIONS = {"sqrt": sp.sqrt, "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "atan": sp.atan,
             "exp": sp.exp}
_TWO_ARGUMENTS = {"atan2": sp.atan2}
_RATIONAL = "Rational"
_CONSTANTS = {"pi": sp.pi}
_CALLABLE = {**FUNCTIONS, **_TWO_ARGUMENTS}
#: Names an expression gives a meaning of its own: a parameter cannot take them.
RESERVED_NAMES = frozenset(_CALLABLE) | {_RATIONAL} | frozenset(_CONSTANTS)
_FUNCTION_LIST = ", ".join(sorted([*_CALLABLE, _RATIONAL], key=str.lower))
GRAMMAR = ("an expression is numbers, parameter names, pi, + - * / **, parentheses and "
           f"the functions {_FUNCTION_LIST}")

_NUMBER = re.compile(r"(?P<mantissa>[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE](?P<exponent>[+-]?[0-9]+))?")
_OPERATORS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_CHAINS = {ast.Add: "sum", ast.Sub: "sum", ast.Mult: "product", ast.Div: "product"}
_ALLOWED = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.Name, ast.Call,
            ast.Load, ast.UAdd, ast.USub, *_OPERATORS)
_REFUSED = {
    ast.Attribute: "attribute access (.)", ast.Subscript: "a subscript ([...])",
    ast.Slice: "a slice", ast.Lambda: "lambda", ast.ListComp: "a comprehension",
    ast.SetComp: "a comprehension", ast.DictComp: "a comprehension",
    ast.GeneratorExp: "a comprehension", ast.NamedExpr: "assignment (:=)",
    ast.Compare: "a comparison (not a scalar expression)",
    ast.BoolOp: "and/or (not a scalar expression)", ast.IfExp: "if-else",
    ast.JoinedStr: "an f-string", ast.FormattedValue: "an f-string",
    ast.Tuple: "a tuple (not a scalar expression)", ast.List: "a list", ast.Set: "a set",
    ast.Dict: "a dict", ast.Starred: "*-unpacking", ast.Await: "await",
    ast.Yield: "yield", ast.YieldFrom: "yield", ast.Not: "not", ast.Invert: "~",
    ast.BitOr: "|", ast.BitAnd: "&",
    ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.LShift: "<<", ast.RShift: ">>",
}


def parse_expression(text: str, symbols: Mapping[str, sp.Symbol]) -> sp.Expr:
    """The SymPy expression written ``text``, with the parameters ``symbols`` (name -> symbol).

    Raises :class:`ExpressionError` with the reason when ``text`` is not in the grammar
    (module docstring), names an unknown parameter, or exceeds a bound.  Nothing in
    ``text`` is ever executed.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"an expression must be a string, got {type(text).__name__}")
    _check_text(text)
    tree = _syntax_tree(text.strip())
    _check_nodes(tree, text)
    _check_depth(tree, text)
    _check_names(tree, text, symbols)
    built = _Builder(text.strip(), symbols).build(tree.body)
    result = sp.nsimplify(built, rational=True)
    _check_result(result, text)
    return result


def quote(text: str, limit: int = 60) -> str:
    """``repr(text)``, cut to about ``limit`` characters: one line, whatever the text."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"... ({len(text)} characters)"


def _fail(text: str, reason: str) -> ExpressionError:
    return ExpressionError(f"cannot parse expression {quote(text)}: {reason}")


# ----------------------------------------------------------------------------
# Checks of the text and of the tree, before anything is built

def _check_text(text: str) -> None:
    """Length, characters and bracket nesting: bounded before ast.parse sees the text."""
    if len(text) > MAX_LENGTH:
        raise _fail(text, f"the expression is {len(text)} characters long "
                    f"(at most {MAX_LENGTH})")
    bad = next((c for c in text if not (" " <= c <= "~")), None)
    if bad is not None:
        what = "a control character" if bad.isascii() or not bad.isprintable() else \
            "a character that is not ASCII"
        raise _fail(text, f"{what} ({bad!r}) is not allowed; {GRAMMAR}")
    depth = deepest = 0
    for c in text:
        depth += (c in "([{") - (c in ")]}")
        deepest = max(deepest, depth)
    if deepest > MAX_BRACKETS:
        raise _fail(text, f"brackets are nested {deepest} deep (at most {MAX_BRACKETS})")


def _syntax_tree(text: str) -> ast.Expression:
    try:
        with warnings.catch_warnings():       # "invalid decimal literal" and the like
            warnings.simplefilter("ignore")
            return ast.parse(text, mode="eval")
    except SyntaxError as exc:
        where = f" at column {exc.offset}" if exc.offset else ""
        hint = " (write powers with **, not ^)" if "^" in text else ""
        raise _fail(text, f"invalid syntax{where}{hint}") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise _fail(text, f"invalid syntax ({type(exc).__name__})") from None


def _check_nodes(tree: ast.AST, text: str) -> None:
    """Every node of the whitelist; a message naming the first construct that is not."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant):
            _check_constant(node, text)
        elif isinstance(node, ast.Call):
            _check_call(node, text)
        elif isinstance(node, ast.BitXor):
            raise _fail(text, "^ is not a power: write powers with **")
        elif not isinstance(node, _ALLOWED):
            what = _REFUSED.get(type(node), type(node).__name__)
            raise _fail(text, f"{what} is not allowed; {GRAMMAR}")


def _check_constant(node: ast.Constant, text: str) -> None:
    value = node.value
    if type(value) not in (int, float):
        kinds = {str: "a string", bytes: "bytes", complex: "a complex number",
                 bool: f"{value}", type(None): "None", type(...): "..."}
        raise _fail(text, f"{kinds.get(type(value), type(value).__name__)} is not allowed; "
                    "numbers are written in decimal digits (2, 0.5, 1e-3)")


def _check_call(node: ast.Call, text: str) -> None:
    if not isinstance(node.func, ast.Name):
        raise _fail(text, f"only the functions {_FUNCTION_LIST} may be called, by name")
    if node.keywords:
        raise _fail(text, f"keyword arguments are not allowed ({node.func.id}(...) takes "
                    "positional arguments)")
    if any(isinstance(a, ast.Starred) for a in node.args):
        raise _fail(text, f"*-unpacking is not allowed; {GRAMMAR}")
    name = node.func.id
    wanted = 2 if name in (_RATIONAL, *_TWO_ARGUMENTS) else 1
    if name in _CALLABLE or name == _RATIONAL:
        if len(node.args) != wanted:
            raise _fail(text, f"{name} takes {wanted} argument{'s' * (wanted > 1)}, "
                        f"got {len(node.args)}")
    if name == _RATIONAL and not all(_integer_literal(a) is not None for a in node.args):
        raise _fail(text, "Rational(p, q) takes two integer literals, e.g. Rational(1, 3)")


def _integer_literal(node: ast.AST) -> int | None:
    """The value of an integer literal, with an optional sign; None for anything else."""
    sign = 1
    while isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        sign *= -1 if isinstance(node.op, ast.USub) else 1
        node = node.operand
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return sign * node.value
    return None


def _check_depth(tree: ast.Expression, text: str) -> None:
    """The tree's depth, without recursion; a chain a + b - c (or a * b / c) is one level."""
    deepest, stack = 0, [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        if deepest > MAX_DEPTH:
            raise _fail(text, f"the expression nests more than {MAX_DEPTH} levels deep")
        for child in ast.iter_child_nodes(node):
            same_chain = (isinstance(node, ast.BinOp) and child is node.left
                          and isinstance(child, ast.BinOp)
                          and _CHAINS.get(type(child.op)) == _CHAINS.get(type(node.op)) is not None)
            stack.append((child, depth if same_chain else depth + 1))


def _check_names(tree: ast.Expression, text: str, symbols: Mapping[str, sp.Symbol]) -> None:
    """Functions are known and called; names are parameters or pi; all unknown ones listed."""
    called = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    names = [n for n in ast.walk(tree) if isinstance(n, ast.Name)]
    functions = sorted({n.id for n in names if id(n) in called
                        and n.id not in _CALLABLE and n.id != _RATIONAL})
    if functions:
        raise ExpressionError(f"unknown function(s) {', '.join(functions)} in {quote(text)} "
                              f"(functions: {_FUNCTION_LIST})")
    bare = sorted({n.id for n in names if id(n) not in called
                   and (n.id in _CALLABLE or n.id == _RATIONAL) and n.id not in symbols})
    if bare:
        raise _fail(text, f"{bare[0]} is a function: call it, as in {bare[0]}(x) "
                    "(not a scalar expression)")
    unknown = sorted({n.id for n in names if id(n) not in called
                      and n.id not in symbols and n.id not in _CONSTANTS})
    if unknown:
        raise ExpressionError(f"unknown symbol(s) {', '.join(unknown)} in {quote(text)}: "
                              "define them in [parameters]")


# ----------------------------------------------------------------------------
# Building the SymPy expression, node by node, with the sizes of numbers bounded

class _Builder:
    """Builds SymPy from a checked tree; refuses numbers that would grow too large."""

    def __init__(self, text: str, symbols: Mapping[str, sp.Symbol]):
        self.text, self.symbols = text, symbols

    def fail(self, reason: str) -> ExpressionError:
        return _fail(self.text, reason)

    def build(self, node: ast.AST) -> sp.Expr:
        if isinstance(node, ast.Constant):
            return self.number(node)
        if isinstance(node, ast.Name):
            return _CONSTANTS[node.id] if node.id not in self.symbols else self.symbols[node.id]
        if isinstance(node, ast.UnaryOp):
            operand = self.build(node.operand)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Call):
            return self.call(node)
        if isinstance(node.op, ast.Pow):
            return self.power(self.build(node.left), self.build(node.right))
        return self.chain(node)

    def number(self, node: ast.Constant) -> sp.Expr:
        """A decimal literal, from its text (as written, so 0.1 is exactly 1/10 later)."""
        literal = ast.get_source_segment(self.text, node) or ""
        match = _NUMBER.fullmatch(literal)
        if not match:
            raise self.fail(f"write numbers in decimal digits, e.g. 2, 0.5 or 1e-3 "
                            f"(got {literal!r})")
        digits = match["mantissa"].replace(".", "").lstrip("0")
        if len(digits) > MAX_LITERAL_DIGITS:
            raise self.fail(f"the number {quote(literal, 20)} has {len(digits)} digits "
                            f"(at most {MAX_LITERAL_DIGITS})")
        exponent = match["exponent"]
        if exponent is not None and abs(int(exponent)) > MAX_LITERAL_EXPONENT:
            raise self.fail(f"the number {quote(literal, 20)} is out of range "
                            f"(exponents from -{MAX_LITERAL_EXPONENT} to {MAX_LITERAL_EXPONENT})")
        if type(node.value) is float:
            if not math.isfinite(node.value):
                raise self.fail(f"the number {literal} is not finite")
            return sp.Float(literal)
        return sp.Integer(node.value)

    def chain(self, node: ast.BinOp) -> sp.Expr:
        """a + b - c ... (or * /) from the left, without recursing along the chain."""
        kind, steps = _CHAINS[type(node.op)], []
        while isinstance(node, ast.BinOp) and _CHAINS.get(type(node.op)) == kind:
            steps.append((node.op, node.right))
            node = node.left
        result = self.build(node)
        for op, right in reversed(steps):
            result = self.combine(op, result, self.build(right))
        return result

    def combine(self, op: ast.operator, a: sp.Expr, b: sp.Expr) -> sp.Expr:
        # Both sizes are bounded, so the result is cheap to make; then it is bounded too.
        result = {ast.Add: lambda: a + b, ast.Sub: lambda: a - b, ast.Mult: lambda: a * b,
                  ast.Div: lambda: a / b}[type(op)]
        return self.bounded(self.compute(result))

    def power(self, base: sp.Expr, exponent: sp.Expr) -> sp.Expr:
        """base ** exponent: the exponent a finite number, |p| <= 16, the result's size
        estimated (bits of the base times |p|) before it is computed."""
        if not (exponent.is_Number and exponent.is_finite):
            raise self.fail(f"an exponent must be a number, e.g. 2, -1, 0.5 or 1/3 "
                            f"(got {quote(str(exponent), 40)}; use exp() for e**x)")
        if abs(exponent) > MAX_EXPONENT:
            raise self.fail(f"the exponent {quote(str(exponent), 40)} is too large "
                            f"(at most {MAX_EXPONENT} in magnitude)")
        exact = sp.nsimplify(exponent, rational=True)
        if exact.q > MAX_EXPONENT_DENOMINATOR:
            raise self.fail(f"the exponent {quote(str(exponent), 40)} is a fraction p/q with "
                            f"q = {exact.q} (at most {MAX_EXPONENT_DENOMINATOR}: 1/2, 1/3, "
                            "3/4, ...); fractional powers with long denominators make the "
                            "derivation's simplification explode")
        if _bits(base) * max(1.0, abs(float(exponent))) > _MAX_BITS:
            raise self.fail(self.too_large())
        return self.bounded(self.compute(lambda: base ** exponent))

    def call(self, node: ast.Call) -> sp.Expr:
        name = node.func.id
        if name == _RATIONAL:
            p, q = (_integer_literal(a) for a in node.args)
            if q == 0:
                raise self.fail(f"Rational({p}, 0) divides by zero")
            for a in node.args:            # the literals' digits are bounded like any number
                self.build(a)
            return sp.Rational(p, q)
        args = [self.build(a) for a in node.args]
        if name == "exp" and isinstance(args[0], sp.Float) and \
                abs(float(args[0])) * math.log2(math.e) > _MAX_BITS:
            raise self.fail(self.too_large())
        if name == "sqrt":
            return self.power(args[0], sp.S.Half)
        return self.bounded(self.compute(lambda: _CALLABLE[name](*args)))

    def compute(self, step):
        """One SymPy step; its arithmetic errors (0.0/0.0 raises, 0/0 does not) refused."""
        try:
            return step()
        except ZeroDivisionError:
            raise self.fail("it divides by zero") from None
        except (ArithmeticError, TypeError) as exc:
            raise self.fail(f"it cannot be computed ({type(exc).__name__})") from None

    def bounded(self, result: sp.Expr) -> sp.Expr:
        if _bits(result) > _MAX_BITS:
            raise self.fail(self.too_large())
        return result

    def too_large(self) -> str:
        return f"a number in it would have more than {MAX_NUMBER_DIGITS} digits"


def _bits(e: sp.Basic) -> int:
    """Size of the largest number in ``e``: bits of numerator plus denominator, or the
    binary magnitude of a float."""
    if isinstance(e, sp.Rational):
        return e.p.bit_length() + e.q.bit_length()
    if isinstance(e, sp.Float):
        _, mantissa, exponent, bits = e._mpf_
        return abs(exponent + bits) + 1 if mantissa else 1
    if e.is_Atom:
        return 1
    return max((_bits(n) for n in e.atoms(sp.Number)), default=1)


def _check_result(e: sp.Expr, text: str) -> None:
    """After SymPy combined factors: every power still within the bound, every number too."""
    for p in e.atoms(sp.Pow):
        if p.exp.is_Number and abs(p.exp) > MAX_EXPONENT:
            raise _fail(text, f"it makes a power with exponent {quote(str(p.exp), 40)} "
                        f"(at most {MAX_EXPONENT} in magnitude)")
        if p.exp.is_Rational and p.exp.q > MAX_EXPONENT_DENOMINATOR:
            # sqrt(sqrt(sqrt(r))) is r**(1/8): each further sqrt doubles the degree
            raise _fail(text, f"it makes a power with exponent {p.exp} (a fraction p/q with "
                        f"q at most {MAX_EXPONENT_DENOMINATOR}): radicals nested this deep "
                        "make the derivation's simplification explode")
    if _bits(e) > _MAX_BITS:
        raise _fail(text, f"a number in it would have more than {MAX_NUMBER_DIGITS} digits")
    terms = expanded_terms(e)
    if terms > MAX_TERMS:
        raise _fail(text, f"multiplied out it has about {terms if terms < 10**9 else 'over 1e9'}"
                    f" terms (at most {MAX_TERMS}): powers of sums this large make the "
                    "derivation's simplification explode")


_IRRATIONAL_HINT = ("the derivation's simplifier cannot hold them exactly, and its work grows "
                    "exponentially with them: give such constants a name and a value in "
                    "[parameters]")


def check_irrationals(e: sp.Expr, text: str) -> None:
    """The count and nesting of irrational constants and radicals within their bounds
    (after the value is known finite: an overflow is the clearer message)."""
    found = irrationals(e)
    if len(found) > MAX_IRRATIONALS:
        shown = ", ".join(sorted((str(a) for a in found), key=len)[:3])
        raise _fail(text, f"it holds {len(found)} distinct irrational constants or radicals "
                    f"({shown[:60]}, ...; at most {MAX_IRRATIONALS}): {_IRRATIONAL_HINT}")
    depth = irrational_nesting(e)
    if depth > MAX_IRRATIONAL_NESTING:
        raise _fail(text, f"it nests irrational constants or radicals {depth} deep (at most "
                    f"{MAX_IRRATIONAL_NESTING}, as in sin(sqrt(2))): {_IRRATIONAL_HINT}")


def irrational_nesting(e: sp.Basic) -> int:
    """How deep irrational constants and radicals sit inside one another (0: none)."""
    deepest, stack = 0, [(e, 0)]
    while stack:
        node, depth = stack.pop()
        depth += is_irrational(node)
        deepest = max(deepest, depth)
        stack.extend((a, depth) for a in node.args)
    return deepest


# ----------------------------------------------------------------------------
# Evaluation with machine numbers

_EVALUATE = {sp.sin: cmath.sin, sp.cos: cmath.cos, sp.tan: cmath.tan, sp.atan: cmath.atan,
             sp.exp: cmath.exp, sp.sinh: cmath.sinh, sp.cosh: cmath.cosh,
             sp.tanh: cmath.tanh, sp.asinh: cmath.asinh, sp.atanh: cmath.atanh,
             sp.asin: cmath.asin, sp.acos: cmath.acos, sp.log: cmath.log, sp.Abs: abs}


def evaluate(expr: sp.Expr, values: Mapping[sp.Symbol, float]) -> complex:
    """The value of ``expr`` with ``values`` put in, in complex machine floats.

    Raises :class:`ExpressionError` when a step overflows, divides by zero or is not
    finite, or for a SymPy function outside what expressions can make.  Unlike
    ``evalf`` this can never take long: each node costs one float operation.
    """
    try:
        return _value(expr, values)
    except ExpressionError:
        raise
    except (OverflowError, ZeroDivisionError, ValueError) as exc:
        raise ExpressionError(f"a step overflows or divides by zero ({exc})") from None


def _value(e: sp.Basic, values) -> complex:
    if e.is_Symbol:
        if e not in values:
            raise ExpressionError(f"the symbol {e} has no value")
        return _finite(complex(values[e]), e)
    if e.is_Number or e.is_NumberSymbol:
        if isinstance(e, sp.Rational):
            return complex(e.p / e.q)
        return _finite(complex(float(e)), e)
    if e is sp.I:
        return 1j
    if e is sp.zoo:
        raise ExpressionError("it divides by zero")
    if e is sp.nan:
        raise ExpressionError("it is undefined (nan)")
    args = [_value(a, values) for a in e.args]
    if e.is_Add:
        out = sum(args, 0j)
    elif e.is_Mul:
        out = math.prod(args, start=1 + 0j)
    elif e.is_Pow:
        out = _power(*args)
    elif e.func is sp.atan2 and all(a.imag == 0 for a in args):
        out = complex(math.atan2(args[0].real, args[1].real))
    elif e.func in _EVALUATE:
        out = complex(_EVALUATE[e.func](args[0]))
    else:
        raise ExpressionError(f"{e.func} cannot be evaluated here")
    return _finite(out, e)


def _power(base: complex, exponent: complex) -> complex:
    if base.imag == 0 and exponent.imag == 0 and (base.real >= 0 or exponent.real.is_integer()):
        return complex(math.pow(base.real, exponent.real))
    return base ** exponent


def _finite(v: complex, e: sp.Basic) -> complex:
    if not (math.isfinite(v.real) and math.isfinite(v.imag)):
        raise ExpressionError(f"{quote(str(e), 40)} is not finite")
    return v
