"""Normal loads on the supports from the robot's statics (level ground, at rest)."""
from __future__ import annotations

import numpy as np
import sympy as sp

from ..errors import ModelError


def support_loads(weight: float, com_xy, supports, couplings: int = 0
                  ) -> tuple[np.ndarray, bool]:
    """Vertical forces on the supports: sum N = W, sum N x = W x_G, sum N y = W y_G.

    ``supports`` are (x, y) contact positions in the chassis frame.  Three
    non-collinear supports give a unique answer; more are statically
    indeterminate and get the minimum-norm split (second value True).  The first
    ``couplings`` supports are hitches, which may pull as well as push.
    """
    P = np.array(supports, dtype=float)
    A = np.vstack([np.ones(len(P)), P[:, 0], P[:, 1]])
    b = weight * np.array([1.0, com_xy[0], com_xy[1]])
    if len(P) < 3 or np.linalg.matrix_rank(A) < 3:
        raise ModelError("the robot cannot stand: it needs three supports (wheels or castors) "
                         "that are not on one line")
    N, *_ = np.linalg.lstsq(A, b, rcond=None)
    if np.any(N[couplings:] < -1e-9 * weight):
        raise ModelError("the centre of mass lies outside the support polygon: a support "
                         f"would pull (loads {np.round(N, 3).tolist()} N)")
    return N, len(P) > 3


def evaluate(expr, values) -> float:
    """The value of ``expr`` at ``values`` (Symbol -> number); exact substitution, which
    is all an expression of the parameters needs (``subs`` is many times slower)."""
    return float(sp.sympify(expr, strict=True).xreplace(values))
