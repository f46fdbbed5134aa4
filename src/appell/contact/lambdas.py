"""Symbolic matrices as vectorized NumPy functions of sampled coordinates (post-processing).

These run once per recorded sample, not inside an integrator, so SymPy's
``lambdify`` (with ``cse``) serves; the hot paths use :mod:`appell.numeric`.
"""
from __future__ import annotations

import numpy as np
import sympy as sp


def smooth_sign(expr, speed: float):
    """sign(x) -> tanh(x / speed) when speed > 0, as the compiled model does."""
    if speed > 0:
        return expr.replace(sp.sign, lambda x: sp.tanh(x / speed))
    return expr


def rows_function(matrix: sp.Matrix, arg_groups, values: dict, sign_speed: float = 0.0):
    """f(*arrays) -> (N, rows * cols): ``matrix`` with ``values`` put in, evaluated
    row-wise on (N, len(group)) arrays, one per group of symbols in ``arg_groups``."""
    matrix = sp.Matrix(matrix).xreplace({s: sp.Float(v) for s, v in values.items()})
    matrix = smooth_sign(matrix, sign_speed)
    flat = [sp.Symbol(f"_a{i}_{j}") for i, group in enumerate(arg_groups)
            for j in range(len(group))]
    mapping, k = {}, 0
    for group in arg_groups:
        for s in group:
            mapping[s] = flat[k]
            k += 1
    exprs = list(matrix.xreplace(mapping))
    fn = sp.lambdify(flat, exprs, modules="numpy", cse=True)

    def evaluate(*arrays):
        cols = [np.asarray(a, dtype=float) for a in arrays]
        count = cols[0].shape[0]
        args = [c[:, j] for c in cols for j in range(c.shape[1])]
        out = fn(*args)
        return np.column_stack([np.broadcast_to(np.asarray(o, dtype=float), (count,))
                                for o in out]) if out else np.zeros((count, 0))
    return evaluate
