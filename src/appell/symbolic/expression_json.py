"""SymPy expressions as JSON and back, for the model cache: nothing read is evaluated as code.

A cache file is untrusted input (anyone who could write it could otherwise run code in
this process), so expressions are never stored as text for ``sympify``/``parse_expr``,
nor pickled.  They are written as a table of nodes, each ``[kind, ...]`` naming its
children by their index in the table, always an earlier one:

    ["S", "beta", {"real": true}]      a Symbol with its assumptions
    ["I", "-12"]  ["Q", "1", "2"]      an Integer, a Rational (digits as text)
    ["F", sign, "hexmantissa", exp, bc, prec]   a Float, exactly, with its precision
    ["C", "pi"]                        a constant (pi, E)
    ["+", i, j, ...]  ["*", ...]  ["^", base, exponent]
    ["f", "sin", i, ...]               one of FUNCTIONS
    ["u", "x", i, ...]                 an undefined function applied (x(t))
    ["d", expr, var, count, ...]       a Derivative

A subexpression shared by several others is stored once, so the table is no larger than
the expressions' graph.  Reading rebuilds each node with its class's constructor
(``evaluate=False``: the stored arguments are already canonical, and rebuilt as they were
the result is the same expression, ``==``), from the first node to the last, without
recursion; it refuses any kind it does not know, a child that is not an earlier node,
and tables, numbers, names or nesting past their bounds, with :class:`Unreadable`.
"""
from __future__ import annotations

import re

import sympy as sp
from sympy.core.function import AppliedUndef

__all__ = ["Encoder", "Unencodable", "Unreadable", "decode_nodes"]

MAX_NODES = 1_000_000       # pioneer3dx's model has a few hundred (shared ones once)
MAX_DEPTH = 10_000          # nesting of a node; the models' is below 100
MAX_DIGITS = 4000           # of an Integer or a Rational's terms (Python's int() stops at 4300)
MAX_PRECISION = 100_000     # bits of a Float
MAX_ORDER = 100             # of a Derivative in one variable
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,99}")
_DIGITS = re.compile(r"-?[0-9]{1,%d}" % MAX_DIGITS)
_HEX = re.compile(r"[0-9a-f]{1,%d}" % (4 * MAX_DIGITS))

#: The functions a model may hold, by name (each rebuilt unevaluated).
FUNCTIONS = {f.__name__: (f, arity) for f, arity in (
    (sp.sin, 1), (sp.cos, 1), (sp.tan, 1), (sp.asin, 1), (sp.acos, 1), (sp.atan, 1),
    (sp.atan2, 2), (sp.sinh, 1), (sp.cosh, 1), (sp.tanh, 1), (sp.exp, 1), (sp.log, 1),
    (sp.sign, 1), (sp.Abs, 1))}
CONSTANTS = {"pi": sp.pi, "E": sp.E}
#: The assumptions a Symbol may carry (SymPy's facts), each true or false.
ASSUMPTIONS = frozenset((
    "algebraic", "antihermitian", "commutative", "complex", "composite", "even",
    "extended_negative", "extended_nonnegative", "extended_nonpositive", "extended_nonzero",
    "extended_positive", "extended_real", "finite", "hermitian", "imaginary", "infinite",
    "integer", "irrational", "negative", "noninteger", "nonnegative", "nonpositive",
    "nonzero", "odd", "positive", "prime", "rational", "real", "transcendental", "zero"))


class Unencodable(ValueError):
    """An expression with a node this format does not cover (the message names it)."""


class Unreadable(ValueError):
    """A table that is not one :class:`Encoder` writes (the message says where and why)."""


class Encoder:
    """Expressions added to one table of nodes; :meth:`add` gives an expression's index."""

    def __init__(self):
        self.nodes: list[list] = []
        self._index: dict = {}

    def add(self, expr) -> int:
        """The index of ``expr``'s node, its subexpressions added first (no recursion:
        a deep expression cannot overflow the stack)."""
        expr = sp.sympify(expr) if isinstance(expr, (int, bool)) else expr
        stack = [(expr, False)]
        while stack:
            e, children_done = stack.pop()
            if _key(e) in self._index:
                continue
            kids = _children(e)
            if children_done or not kids:
                self._index[_key(e)] = len(self.nodes)
                self.nodes.append(self._node(e))
            else:
                stack.append((e, True))
                stack.extend((k, False) for k in reversed(kids))
        return self._index[_key(expr)]

    def matrix(self, m: sp.MatrixBase) -> list:
        return [m.rows, m.cols, [self.add(e) for e in m]]

    def _node(self, e) -> list:
        at = lambda k: self._index[_key(k)]
        if isinstance(e, sp.Symbol):
            if type(e) is not sp.Symbol:
                raise Unencodable(f"{e} is a {type(e).__name__}, not a plain Symbol")
            # the assumptions it was made with (SymPy keeps them apart from those derived
            # from them): rebuilt from these it prints, srepr included, as it did
            given = getattr(e, "_assumptions_orig", None)
            facts = {k: v for k, v in (e.assumptions0 if given is None else given).items()
                     if v is not None}
            if not NAME.fullmatch(e.name) or not set(facts) <= ASSUMPTIONS:
                raise Unencodable(f"the symbol {e.name!r} has a name or assumptions this "
                                  "format does not cover")
            return ["S", e.name, facts]
        if isinstance(e, sp.Integer):
            return ["I", str(e.p)]
        if isinstance(e, sp.Rational):
            return ["Q", str(e.p), str(e.q)]
        if isinstance(e, sp.Float):
            if not e.is_finite:
                raise Unencodable(f"the float {e} is not finite")
            sign, man, exp, bc = e._mpf_
            return ["F", int(sign), format(int(man), "x"), int(exp), int(bc), int(e._prec)]
        for name, value in CONSTANTS.items():
            if e is value:
                return ["C", name]
        if isinstance(e, (sp.Add, sp.Mul)):
            return ["+" if isinstance(e, sp.Add) else "*", *map(at, e.args)]
        if isinstance(e, sp.Pow):
            return ["^", at(e.base), at(e.exp)]
        if isinstance(e, AppliedUndef):
            if not NAME.fullmatch(e.func.__name__) or e.func._kwargs:
                raise Unencodable(f"the function {e.func} has a name or assumptions this "
                                  "format does not cover")
            return ["u", e.func.__name__, *map(at, e.args)]
        if isinstance(e, sp.Derivative):
            out = ["d", at(e.expr)]
            for v, n in e.variable_count:
                out += [at(v), int(n)]
            return out
        name = type(e).__name__
        if name in FUNCTIONS and type(e) is FUNCTIONS[name][0]:
            return ["f", name, *map(at, e.args)]
        raise Unencodable(f"{name} ({str(e)[:60]}) is not a node kind the model cache stores")


def _key(e):
    """A dictionary key that keeps apart what SymPy calls equal but is not the same node."""
    return (type(e), e)


def _children(e) -> tuple:
    if isinstance(e, sp.Derivative):
        return (e.expr, *(v for v, _ in e.variable_count))
    if isinstance(e, (sp.Symbol, sp.Number)) or not isinstance(e, sp.Basic):
        return ()
    return e.args


def decode_nodes(nodes) -> list:
    """The expressions of a table :class:`Encoder` wrote, in its order; :class:`Unreadable`
    for anything else."""
    if not isinstance(nodes, list):
        raise Unreadable("the expressions are not a list of nodes")
    if len(nodes) > MAX_NODES:
        raise Unreadable(f"{len(nodes)} expression nodes, more than {MAX_NODES}")
    built, depth = [], []
    for i, node in enumerate(nodes):
        if not (isinstance(node, list) and node and isinstance(node[0], str)):
            raise Unreadable(f"expression node {i} is not a [kind, ...] list")
        try:
            expr, d = _build(node, built, depth, i)
        except (TypeError, ValueError, ArithmeticError) as e:
            if isinstance(e, Unreadable):
                raise
            raise Unreadable(f"expression node {i} ({node[0]!r}) cannot be built: "
                             f"{' '.join(str(e).split())[:120]}") from None
        if d > MAX_DEPTH:
            raise Unreadable(f"expression node {i} is nested {d} deep, more than {MAX_DEPTH}")
        built.append(expr)
        depth.append(d)
    return built


def _index(x, i: int) -> int:
    if type(x) is not int or not 0 <= x < i:
        raise Unreadable(f"expression node {i} names a child {x!r} that is not an earlier "
                         "node")
    return x


def _integer(x, i: int) -> int:
    if type(x) is not int or abs(x) > 10 ** 9:
        raise Unreadable(f"expression node {i} has {x!r} where a small integer belongs")
    return x


def _digits(x, i: int) -> int:
    if not isinstance(x, str) or not _DIGITS.fullmatch(x):
        raise Unreadable(f"expression node {i} has {str(x)[:40]!r} where decimal digits "
                         f"(at most {MAX_DIGITS}) belong")
    return int(x)


def _build(node: list, built: list, depth: list, i: int):
    """One node's expression and nesting depth, from the nodes before it."""
    kind, rest = node[0], node[1:]
    if kind == "S":
        if len(rest) != 2 or not isinstance(rest[0], str) or not NAME.fullmatch(rest[0]) \
                or not isinstance(rest[1], dict):
            raise Unreadable(f"expression node {i} is not a symbol [\"S\", name, facts]")
        facts = rest[1]
        if not set(facts) <= ASSUMPTIONS or not all(type(v) is bool for v in facts.values()):
            raise Unreadable(f"expression node {i}: the symbol {rest[0]} has assumptions "
                             "that are not SymPy's facts, true or false")
        return sp.Symbol(rest[0], **facts), 1
    if kind == "I" and len(rest) == 1:
        return sp.Integer(_digits(rest[0], i)), 1
    if kind == "Q" and len(rest) == 2:
        p, q = _digits(rest[0], i), _digits(rest[1], i)
        if q <= 0:
            raise Unreadable(f"expression node {i} is a rational with denominator {q}")
        return sp.Rational(p, q), 1
    if kind == "F" and len(rest) == 5:
        sign, man, exp, bc, prec = rest
        if sign not in (0, 1) or type(sign) is not int or not isinstance(man, str) \
                or not _HEX.fullmatch(man):
            raise Unreadable(f"expression node {i} is not a float [\"F\", sign, hex, ...]")
        exp, bc, prec = (_integer(x, i) for x in (exp, bc, prec))
        if not (0 <= bc <= 4 * 4 * MAX_DIGITS and 1 <= prec <= MAX_PRECISION):
            raise Unreadable(f"expression node {i}: a float's precision is out of bounds")
        return sp.Float((sign, man, exp, bc), precision=prec), 1
    if kind == "C" and len(rest) == 1 and rest[0] in CONSTANTS:
        return CONSTANTS[rest[0]], 1
    if kind in ("+", "*", "^"):
        args = [_index(x, i) for x in rest]
        if len(args) < 2 or (kind == "^" and len(args) != 2):
            raise Unreadable(f"expression node {i} has {len(args)} operands for {kind!r}")
        cls = {"+": sp.Add, "*": sp.Mul, "^": sp.Pow}[kind]
        return cls(*(built[a] for a in args), evaluate=False), _deeper(args, depth)
    if kind == "f" and rest and rest[0] in FUNCTIONS:
        func, arity = FUNCTIONS[rest[0]]
        args = [_index(x, i) for x in rest[1:]]
        if len(args) != arity:
            raise Unreadable(f"expression node {i}: {rest[0]} takes {arity} argument(s), "
                             f"not {len(args)}")
        return func(*(built[a] for a in args), evaluate=False), _deeper(args, depth)
    if kind == "u" and rest and isinstance(rest[0], str) and NAME.fullmatch(rest[0]):
        args = [_index(x, i) for x in rest[1:]]
        if not args:
            raise Unreadable(f"expression node {i}: the function {rest[0]} has no argument")
        return sp.Function(rest[0])(*(built[a] for a in args)), _deeper(args, depth)
    if kind == "d" and len(rest) >= 3 and len(rest) % 2 == 1:
        expr = _index(rest[0], i)
        pairs = [(_index(v, i), _integer(n, i)) for v, n in zip(rest[1::2], rest[2::2])]
        if not all(1 <= n <= MAX_ORDER for _, n in pairs):
            raise Unreadable(f"expression node {i}: a derivative's order is not 1 to "
                             f"{MAX_ORDER}")
        return (sp.Derivative(built[expr], *((built[v], n) for v, n in pairs), evaluate=False),
                _deeper([expr, *(v for v, _ in pairs)], depth))
    raise Unreadable(f"expression node {i} is of a kind the model cache does not write "
                     f"({str(kind)[:20]!r} with {len(rest)} field(s))")


def _deeper(args, depth) -> int:
    return 1 + max(depth[a] for a in args)
