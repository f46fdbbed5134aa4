"""Symbolic matrices as vectorized NumPy functions of sampled coordinates (post-processing).

These run once per recorded sample, not inside an integrator, so SymPy's
``lambdify`` (with ``cse``) serves; the hot paths use :mod:`appell.numeric`.
Parameter values are arguments, so one function serves every parameter set.
"""
from __future__ import annotations

import numpy as np
import sympy as sp


class _SmoothSign(sp.Function):
    """sign(x) when s = 0, else tanh(x / s): the compiled model's smoothing."""
    nargs = 2


def _smooth_sign(x, s):
    return np.tanh(x / s) if s > 0 else np.sign(x)


_SPEED = sp.Symbol("_sign_smoothing_speed")


def rows_function(matrix: sp.Matrix, arg_groups, parameters=()):
    """f(*arrays, values=(), sign_speed=0) -> (N, rows * cols): ``matrix`` evaluated
    row-wise on (N, len(group)) arrays, one per group of symbols in ``arg_groups``,
    with the ``parameters`` symbols at ``values``."""
    matrix = sp.Matrix(matrix).replace(sp.sign, lambda x: _SmoothSign(x, _SPEED))
    flat = [sp.Symbol(f"_a{i}_{j}") for i, group in enumerate(arg_groups)
            for j in range(len(group))]
    mapping = dict(zip([s for group in arg_groups for s in group], flat))
    params = [sp.Symbol(f"_p{i}") for i in range(len(parameters))]
    mapping.update(zip(parameters, params))
    exprs = list(matrix.xreplace(mapping))
    fn = sp.lambdify([*flat, *params, _SPEED], exprs,
                     modules=[{"_SmoothSign": _smooth_sign}, "numpy"], cse=True)

    def evaluate(*arrays, values=(), sign_speed: float = 0.0):
        cols = [np.asarray(a, dtype=float) for a in arrays]
        count = cols[0].shape[0]
        args = [c[:, j] for c in cols for j in range(c.shape[1])]
        out = fn(*args, *np.asarray(values, dtype=float), float(sign_speed))
        return np.column_stack([np.broadcast_to(np.asarray(o, dtype=float), (count,))
                                for o in out]) if out else np.zeros((count, 0))
    return evaluate
