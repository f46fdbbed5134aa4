"""What every printer shows, in one place: the matrices, their meaning, the names."""
from __future__ import annotations

import sympy as sp

from ..symbolic.model import DynamicModel

# The meaning of each matrix, in words (text and JSON) and for a LaTeX document (the
# formulas in math mode).  One entry per key of :func:`sections`.
MEANINGS = {
    "M": ("mass matrix, M = D^T M_q D (eqs. 16-17)",
          r"mass matrix, $M = D^T M_q D$ (eqs.~16--17)"),
    "C": ("centripetal and Coriolis matrix, M-dot - 2C skew-symmetric (eq. 17)",
          r"centripetal and Coriolis matrix, $\dot M - 2C$ skew-symmetric (eq.~17)"),
    "F": ("rolling resistance and other applied forces (eq. 17)",
          r"rolling resistance and other applied forces (eq.~17)"),
    "Q": ("generalized drive forces, Q = D^T Pi (eqs. 16-17)",
          r"generalized drive forces, $Q = D^T \Pi$ (eqs.~16--17)"),
    "D": ("speed transformation q-dot = D q-dot_M (eq. 13)",
          r"speed transformation $\dot q = D \dot q_M$ (eq.~13)"),
    "J": ("constraint Jacobian, J q-dot = 0 (eqs. 2-3)",
          r"constraint Jacobian, $J \dot q = 0$ (eqs.~2--3)"),
    "Z": ("named intermediates of a structured model, in order: row k is a symbol and its "
          "definition in the coordinates, parameters and earlier rows",
          r"named intermediates of a structured model, in order: row $k$ is a symbol and "
          r"its definition in the coordinates, parameters and earlier rows"),
}


def sections(model: DynamicModel) -> list[tuple[str, str, sp.Matrix]]:
    """(key, meaning, matrix) of the final model and the matrices leading to it."""
    matrices = {"M": model.M, "C": model.C, "F": model.F, "Q": model.Q, "D": model.D,
                "J": model.J}
    if model.intermediates:
        matrices["Z"] = sp.Matrix([[z, e] for z, e in model.intermediates.definitions])
    return [(key, MEANINGS[key][0], A) for key, A in matrices.items()]


def latex_meaning(key: str) -> str:
    """The meaning of the matrix ``key`` as LaTeX (text mode, formulas in $...$)."""
    return MEANINGS[key][1]


def symbol_names(model: DynamicModel) -> list[str]:
    """Every name that appears in the printed matrices, parameters included."""
    return list(model.symbols)
