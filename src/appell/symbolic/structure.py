"""Dependent speeds solved block by block, and the intermediates that keep chains small.

The dependent rows of J q-dot = 0 form, after matching each constraint row to
the dependent speed it solves for, a block-triangular system: a tractor's
block gives its body speeds from its wheels, each trailer's block gives its
heading and wheel rates from the body in front, and so on.  Solving block by
block is the elimination that the chain suggests.  Written out in full, a
chain of N trailers has a speed transformation D whose last rows are products
of N transfer matrices, with about 4^N terms once the sines and cosines are
multiplied out: the canonical form itself grows exponentially.

So where a block's solution feeds a later block *and* itself depends on an
earlier block, its nonzero entries are named: each becomes an intermediate
symbol z with its defining expression in the coordinates, the parameters and
earlier intermediates.  Their time derivatives along the motion are named too,
one per independent speed,

    dz/dt = sum_i w_{z,i} u_i,   w_{z,i} = sum_q (dz/dq) D_qi + sum_z' (dz/dz') w_{z',i},

functions of q alone (forward-mode differentiation of the chain).  Every
stage downstream treats the intermediates as generators of its polynomial ring,
so each entry stays polynomial in size in N.  The price is canonicity:
two structured expressions that differ only through the relations among the
intermediates are not identical.  :func:`expand` substitutes the definitions
(the canonical form again, affordable for short chains), and zero tests of
structured results are made at random points where the intermediates are
evaluated from their definitions (``appell.verify``).
"""
from __future__ import annotations

import graphlib
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, maximum_bipartite_matching

from ..errors import ModelError
from .simplify import canonical, tidy


@dataclass(frozen=True)
class Intermediates:
    """Named subexpressions in order of definition, and the rate symbols of each.

    ``definitions``: (symbol, expression) pairs; an expression uses only the
    coordinates, parameters and symbols defined before it.  ``rates[z]``: the
    symbols w_{z,i}, dz/dt = sum_i w_{z,i} u_i.
    """
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()
    rates: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return bool(self.definitions)

    @property
    def symbols(self) -> frozenset:
        return frozenset(s for s, _ in self.definitions)


NONE = Intermediates()


def matched_blocks(Jd: sp.Matrix) -> list[tuple[list[int], list[int]]]:
    """The rows and columns of Jd's diagonal blocks, in an order that solves it.

    A perfect matching of rows to columns on Jd's symbolic sparsity, then the
    strongly connected components of "column c's row mentions column c'",
    sorted so that every block comes after the blocks it mentions.
    """
    n = Jd.rows
    nonzero = np.array([[Jd[i, j] != 0 for j in range(n)] for i in range(n)], dtype=bool)
    match = maximum_bipartite_matching(csr_matrix(nonzero.astype(np.int8)), perm_type="column")
    if np.any(match < 0):
        raise ModelError("the dependent speeds cannot be solved: the constraint rows do "
                         "not reach every one of them")
    row_of = {int(match[i]): i for i in range(n)}       # column -> its matched row
    needs = nonzero[[row_of[c] for c in range(n)], :]   # needs[c, c']: c's row mentions c'
    count, label = connected_components(csr_matrix(needs.astype(np.int8)), directed=True,
                                        connection="strong")
    members = [[c for c in range(n) if label[c] == b] for b in range(count)]
    order = graphlib.TopologicalSorter({b: {int(label[d]) for c in members[b]
                                            for d in np.flatnonzero(needs[c]) if label[d] != b}
                                        for b in range(count)})
    return [([row_of[c] for c in members[b]], members[b]) for b in order.static_order()]


def solve_dependent(Jd: sp.Matrix, rhs: sp.Matrix, names: str = "z", named: bool = True
                    ) -> tuple[sp.Matrix, Intermediates]:
    """X with Jd X = rhs, block by block; with ``named``, the blocks in the middle of
    chains named.

    A block is named when it depends on an earlier block and a later block
    depends on it: the links of a chain between its first and its last.  A
    robot whose speeds all follow from its chassis in one step (every robot
    file's) has none.
    """
    blocks = matched_blocks(Jd)
    X = sp.zeros(Jd.rows, rhs.cols)
    block_of = {c: b for b, (_, cols) in enumerate(blocks) for c in cols}
    depends = [{block_of[c] for r in rows for c in range(Jd.cols)
                if Jd[r, c] != 0 and block_of[c] != b} for b, (rows, _) in enumerate(blocks)]
    feeds = {d for dep in depends for d in dep}
    definitions = []
    for b, (rows, cols) in enumerate(blocks):
        others = [c for c in range(Jd.cols) if c not in cols]
        right = rhs.extract(rows, list(range(rhs.cols)))
        if others:
            right = right - Jd.extract(rows, others) * X.extract(others, list(range(rhs.cols)))
        solved = tidy(Jd.extract(rows, cols).LUsolve(right))
        name = named and bool(depends[b]) and b in feeds
        for i, c in enumerate(cols):
            for j in range(rhs.cols):
                e = solved[i, j]
                if name and e != 0 and not e.is_Number:
                    z = sp.Symbol(f"{names}{len(definitions)}", real=True)
                    definitions.append((z, e))
                    e = z
                X[c, j] = e
    return X, Intermediates(tuple(definitions))


def with_rates(inter: Intermediates, coords, D: sp.Matrix, names: str = "w") -> Intermediates:
    """``inter`` with the rate symbols w_{z,i} of every intermediate appended."""
    if not inter:
        return inter
    defs, rates = list(inter.definitions), {}
    for z, e in inter.definitions:
        present = e.free_symbols
        row = []
        for i in range(D.cols):
            w = sum((e.diff(q) * D[k, i] for k, q in enumerate(coords.q) if q in present),
                    sp.Integer(0))
            w += sum((e.diff(y) * rates[y][i] for y in rates if y in present), sp.Integer(0))
            symbol = sp.Symbol(f"{names}{len(defs) - len(inter.definitions)}", real=True)
            defs.append((symbol, canonical(w)))
            row.append(symbol)
        rates[z] = tuple(row)
    return Intermediates(tuple(defs), rates)


def rate(A, coords, D: sp.Matrix, u, inter: Intermediates = NONE):
    """d/dt of A(q, intermediates) along q-dot = D u."""
    qd = D * sp.Matrix(u)
    present = A.free_symbols
    out = sum((_diff(A, q) * qd[k] for k, q in enumerate(coords.q) if q in present),
              sp.zeros(*A.shape) if isinstance(A, sp.MatrixBase) else sp.Integer(0))
    for z in present & inter.symbols:
        if z not in inter.rates:
            raise ModelError(f"the rate of {z} is not among the model's intermediates")
        out += _diff(A, z) * sum((w * ui for w, ui in zip(inter.rates[z], u)), sp.Integer(0))
    return out


def _diff(A, x):
    """dA/dx entry by entry: Matrix.diff goes through SymPy's array-derivative machinery,
    several times slower for the same result."""
    return A.applyfunc(lambda e: e.diff(x)) if isinstance(A, sp.MatrixBase) else A.diff(x)


def expansion(inter: Intermediates) -> dict:
    """Every intermediate written out in the coordinates and parameters alone."""
    full = {}
    for z, e in inter.definitions:
        full[z] = canonical(e.xreplace(full))
    return full


def expand(expr, inter: Intermediates):
    """``expr`` with its intermediates substituted: the canonical form again."""
    if not inter:
        return expr
    return tidy(sp.sympify(expr).xreplace(expansion(inter)))


def values(inter: Intermediates, point: dict, digits: int = 30) -> dict:
    """The intermediates' values at a point (coordinates and parameters numbers)."""
    out, at = {}, dict(point)
    for z, e in inter.definitions:
        v = e.xreplace(at)
        if v.free_symbols:
            raise ModelError(f"the intermediate {z} still depends on "
                             f"{', '.join(sorted(map(str, v.free_symbols)))} at this point")
        out[z] = at[z] = sp.N(v, digits) if not v.is_Rational else v
    return out
