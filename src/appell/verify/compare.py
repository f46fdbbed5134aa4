"""Deciding whether two symbolic results are the same.

Two ways: the difference simplifies to zero, or it vanishes at random points
evaluated with many digits (for results whose simplification is too slow).
"""
from __future__ import annotations

import random
from fractions import Fraction

import mpmath
import sympy as sp

from ..symbolic.simplify import is_zero
from ..symbolic.structure import NONE, values as intermediate_values


def symbolically_equal(a, b) -> bool:
    """True when a - b simplifies to zero (elementwise for matrices)."""
    return is_zero(sp.Matrix(a) - sp.Matrix(b)) if isinstance(a, sp.MatrixBase) else is_zero(a - b)


def random_point(symbols, values=None, seed=0) -> dict:
    """Random rationals for the symbols: parameters near their values, the rest in [-2, 2]."""
    rng = random.Random(seed)
    values = values or {}
    point = {}
    for s in sorted(symbols, key=str):
        if s in values and values[s] != 0:
            # a small rational near the value (nsimplify's PSLQ took 8 of verify
            # --numeric's 11 s on AmigoBot; any rational scale serves the test)
            scale = sp.Rational(Fraction(float(values[s])).limit_denominator(10**9))
            point[s] = scale * sp.Rational(rng.randint(500, 1500), 1000)
        else:
            v = sp.Rational(rng.randint(-2000, 2000), 1000)
            point[s] = abs(v) + sp.Rational(1, 10) if s.is_positive else v
    return point


def model_points(model, points: int, digits: int = 50, seed: int = 0):
    """Random points (dicts) of a model's coordinates, independent speeds, inputs and
    parameters (:func:`random_point`), with its intermediates evaluated there."""
    symbols = (set(model.q) | set(model.u) | set(model.inputs)
               | {p.symbol for p in model.parameters.values()})
    for k in range(points):
        point = random_point(symbols, model.system.values, seed + k)
        point.update(model.intermediate_values(point, digits + 10))
        yield point


def max_difference(a, b, *, values=None, points=20, digits=50, seed=0,
                   intermediates=NONE) -> float:
    """Largest |a - b| over random points, evaluated with ``digits`` significant digits.

    Named ``intermediates`` (``appell.symbolic.structure``) are not drawn at random:
    at each point they take the values of their definitions.
    """
    diff = (sp.Matrix(a) - sp.Matrix(b)) if isinstance(a, sp.MatrixBase) else sp.Matrix([a - b])
    named = intermediates.symbols
    symbols = diff.free_symbols.union(*(e.free_symbols for _, e in intermediates.definitions))
    symbols -= named
    # one mpmath function of every symbol, evaluated with guard digits at each point:
    # substituting rationals into the expressions and evaluating them with sp.N did the
    # same sums exactly, term by term, several times slower than simplifying them
    args = sorted(symbols | set(named), key=str)
    f = sp.lambdify(args, list(diff), "mpmath", cse=True)
    worst = mpmath.mpf(0)
    with mpmath.workdps(digits + 10):
        for k in range(points):
            subs = random_point(symbols, values, seed + k)
            subs.update(intermediate_values(intermediates, subs, digits + 10))
            for v in f(*(mpmath_number(subs[a]) for a in args)):
                v = mpmath.mpmathify(v)
                worst = max(worst, abs(v) if mpmath.isfinite(v) else mpmath.inf)
    return float(worst)


def mpmath_number(value):
    """A SymPy number as an mpmath one at the working precision (a rational exactly)."""
    if value.is_Rational:
        return mpmath.mpf(int(value.p)) / int(value.q)
    return mpmath.mpmathify(str(sp.N(value, mpmath.mp.dps)))


def numerically_equal(a, b, *, values=None, points=20, digits=50, tol=1e-30, seed=0,
                      intermediates=NONE) -> bool:
    """True when a - b vanishes (below ``tol``) at ``points`` random points."""
    return max_difference(a, b, values=values, points=points, digits=digits, seed=seed,
                          intermediates=intermediates) < tol


def model_equal(model, a, b, numeric: bool = False) -> bool:
    """a = b for two results on a model: their difference simplified to zero, or, for a
    structured model (``appell.symbolic.structure``) or with ``numeric``, vanishing at 20
    random points x 50 digits with the model's intermediates from their definitions."""
    if not (numeric or model.intermediates):
        return symbolically_equal(a, b)
    return numerically_equal(a, b, values=model.system.values,
                             intermediates=model.intermediates)
