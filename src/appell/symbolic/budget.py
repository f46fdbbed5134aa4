"""A bound on the derivation's work where it can explode: SymPy's general route.

The simplifier (:mod:`appell.symbolic.simplify`) keeps robot mechanics in a polynomial
ring, where its cost is polynomial.  What the ring cannot hold (irrational constants
such as ``sqrt(2)`` or ``sin(1/10**9)``, radicals of symbols) goes down SymPy's general
route (``expand``, ``together``, ``cancel``, ``factor``, ``trigsimp``), whose cost grows
exponentially with the count of such constants: a short robot file can make it run for
hours or exhaust memory.  The robot-file parser refuses the usual culprits one value at
a time (:mod:`appell.robots.expressions`); this budget is the backstop for their
combinations.  Each expression is measured *before* it is handed to the general route:

* its size, in nodes of the expression tree (counted up to the bound, so the count
  itself stays cheap);
* its size multiplied out, in terms (estimated from the tree, before anything is
  expanded: ``(a + b)**9`` has 10);
* its distinct irrational constants (``sqrt(2)``, ``sin(1/10**9)``): ``trigsimp`` and
  ``factor`` over them cost exponentially in their count, on an expression of any size;
* the sum of the sizes of all the expressions of one derivation that took that route.

The bounds sit far above what the built-in robots need (measured by
tests/robots/test_derivation_limits.py, which fails if one comes within a tenth of a
bound, a third for the constants).  Only kiwi3 (its sqrt(3)) and pioneer3dx take the
general route at all: kiwi3 peaks at 574 nodes, 74 terms and 1 constant, 3401 nodes in
all; pioneer3dx at 544 nodes, 46 terms, no constant, 2802 in all.  The bounds are 52,
405, 6 and 441 times those peaks; a tractor's trailers (up to ten) never leave the ring.
The hostile files of tests/corpus/robots, with their parse-time refusals stepped
around, reach a bound within 20 s (BENCHMARKS.md).
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass

import sympy as sp

from ..errors import ModelError

MAX_NODES = 30_000           # nodes of one expression on the general route
MAX_TERMS = 30_000           # its terms multiplied out
MAX_CONSTANTS = 6            # its distinct irrational constants and radicals
MAX_TOTAL_NODES = 1_500_000  # nodes of all the expressions of one derivation on that route
_CAP = 10**9                 # counts stop growing here: they only need to reach a bound


class DerivationTooLarge(ModelError):
    """An expression outgrew the derivation's budget; ``expr`` is the one measured."""

    def __init__(self, measure: str, size: int, limit: int, expr: sp.Basic):
        self.measure, self.size, self.limit, self.expr = measure, size, limit, expr
        shown = f"over {_CAP:.0e}" if size >= _CAP else str(size)
        super().__init__(f"an expression of the derivation has {shown} {measure} (at most "
                         f"{limit}) before SymPy's general simplification")


@dataclass
class Usage:
    """What one block handed to the general route: the largest expression in nodes, in
    terms multiplied out and in distinct irrational constants, and the nodes of all of
    them; ``bounded``: whether the bounds apply to it (a measurement only, otherwise)."""
    bounded: bool = True
    peak_nodes: int = 0
    peak_terms: int = 0
    peak_constants: int = 0
    total_nodes: int = 0
    expressions: int = 0

    def add(self, n: int, t: int, k: int) -> None:
        self.peak_nodes, self.peak_terms = max(self.peak_nodes, n), max(self.peak_terms, t)
        self.peak_constants = max(self.peak_constants, k)
        self.total_nodes += n
        self.expressions += 1


_active: list[Usage] = []


@contextmanager
def budget(bounded: bool = True):
    """Measure the general route's work inside the block (and bound it, if ``bounded``);
    yields the :class:`Usage`.  Blocks nest, each measuring all that its inner blocks
    do; outside every block nothing is measured or bounded (a user's own SymPy work)."""
    usage = Usage(bounded)
    _active.append(usage)
    try:
        yield usage
    finally:
        _active.remove(usage)


def charge(e: sp.Basic) -> None:
    """Account for ``e`` about to go down the general route; DerivationTooLarge if it
    (or the total of a bounded block) is past its bound."""
    if not _active:
        return
    bounded = any(u.bounded for u in _active)
    n = nodes(e, MAX_NODES if bounded else _CAP)
    small = n <= MAX_NODES or not bounded
    t, k = (expanded_terms(e), len(irrationals(e))) if small else (0, 0)
    for usage in _active:
        usage.add(n, t, k)
    if not bounded:
        return
    if n > MAX_NODES:
        raise DerivationTooLarge("nodes", n, MAX_NODES, e)
    if t > MAX_TERMS:
        raise DerivationTooLarge("terms multiplied out", t, MAX_TERMS, e)
    if k > MAX_CONSTANTS:
        raise DerivationTooLarge("distinct irrational constants", k, MAX_CONSTANTS, e)
    total = max(u.total_nodes for u in _active if u.bounded)
    if total > MAX_TOTAL_NODES:
        raise DerivationTooLarge("nodes in all its expressions", total, MAX_TOTAL_NODES, e)


def is_irrational(e: sp.Basic) -> bool:
    """A constant or radical outside the ring of rationals, symbols and their integer
    powers: a fractional power, a function of a number, pi."""
    if e.is_Pow:
        return not e.exp.is_Integer
    if e.is_Function:
        return not e.free_symbols
    return e.is_NumberSymbol is True


def irrationals(e: sp.Basic) -> set:
    """The distinct irrational constants and radicals in ``e`` (sqrt(2), sin(sqrt(2)),
    r**(1/3), pi), nested ones included."""
    return {n for n in sp.preorder_traversal(e) if is_irrational(n)}


def what_swelled(exc: BaseException) -> str:
    """What a derivation ran out of (a DerivationTooLarge, MemoryError or RecursionError),
    for its one-line refusal."""
    if isinstance(exc, DerivationTooLarge):
        return str(exc)
    return "it ran out of memory" if isinstance(exc, MemoryError) else \
        "its expressions nest past Python's recursion limit"


def nodes(e: sp.Basic, limit: int = _CAP) -> int:
    """Nodes of the expression tree (shared subtrees counted each time), counted up to
    ``limit + 1`` only."""
    count, stack = 0, [e]
    while stack and count <= limit:
        node = stack.pop()
        count += 1
        stack.extend(node.args)
    return count


def expanded_terms(e: sp.Basic) -> int:
    """How many terms ``e`` has multiplied out (a bound: a power (a + b + ...)**p of t
    terms has C(t + p - 1, p)); capped at 10**9 so that the count itself stays cheap."""
    if e.is_Add:
        return min(_CAP, sum(expanded_terms(a) for a in e.args))
    if e.is_Mul:
        total = 1
        for a in e.args:
            total = min(_CAP, total * expanded_terms(a))
        return total
    if e.is_Pow:
        t, p = expanded_terms(e.base), e.exp
        if p.is_Integer and t > 1:
            n = abs(int(p))
            return min(_CAP, math.comb(t + n - 1, n))
        return t
    if e.args:
        return min(_CAP, max(1, sum(expanded_terms(a) for a in e.args)))
    return 1
