"""Campion, Bastin and d'Andrea-Novel's classification of a wheeled robot: its type
(degree of mobility, degree of steerability), from the robot file's wheels.

In the chassis frame a wheel whose orientation is fixed constrains the chassis velocity
(v_x, v_y, w) to have no component across it at its contact: a fixed wheel at (p_x, p_y)
with its rolling direction at angle a gives the row

    [-sin a, cos a, p_x cos a + p_y sin a]        (v_x - w p_y, v_y + w p_x) . (-sin a, cos a)

A centred steerable wheel gives the same row with its steering angle for a (the rows
C1s).  A castor (off-centred orientable) or a Swedish wheel constrains only its own
angles (the swivel or the spin absorbs the motion), so it adds no row.  The degree of
mobility is delta_m = 3 - rank [C1f; C1s], the degree of steerability delta_s = rank C1s,
both at steering angles that let the chassis move (the wheels' axles meet in one
instantaneous centre of rotation): with r = rank C1f, the first 2 - r steered wheels
place that centre and the others follow, so delta_s = min(steered wheels, 2 - r) and
delta_m = 3 - r - delta_s.
The five types with wheels on the ground: (3,0) omnidirectional, (2,0) differential
drive, (2,1), (1,1) car-like, (1,2).  A model whose independent speeds are more or fewer
than delta_m + delta_s than its chassis can move has them wrong (``appell verify``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from .parts import RobotSpec

NAMES = {(3, 0): "omnidirectional", (2, 0): "differential-drive type",
         (2, 1): "one steerable wheel, two mobility", (1, 1): "car-like",
         (1, 2): "two steerable wheels"}


@dataclass(frozen=True)
class Mobility:
    degree_of_mobility: int
    degree_of_steerability: int

    @property
    def type(self) -> tuple[int, int]:
        return self.degree_of_mobility, self.degree_of_steerability

    @property
    def manoeuvrability(self) -> int:
        return self.degree_of_mobility + self.degree_of_steerability

    def describe(self) -> str:
        kind = NAMES.get(self.type, "not one of Campion's five types (it cannot move)")
        return (f"Campion type ({self.degree_of_mobility},{self.degree_of_steerability}): "
                f"{kind}")


def fixed_wheel_rows(wheels, values) -> np.ndarray:
    """C1f: one row per fixed wheel of ``wheels`` (its no-lateral-slip constraint on
    (v_x, v_y, w) of the body they are on), at the parameter ``values``."""
    rows = []
    for w in wheels:
        if w.kind != "fixed":
            continue
        a = float(sp.sympify(w.orientation).xreplace(values))
        px, py = (float(sp.sympify(c).xreplace(values)) for c in w.position)
        rows.append([-np.sin(a), np.cos(a), px * np.cos(a) + py * np.sin(a)])
    return np.array(rows, dtype=float).reshape(-1, 3)


def _rank(A) -> int:
    return int(np.linalg.matrix_rank(A, tol=1e-9 * max(1.0, np.abs(A).max(initial=0.0))))


def mobility(spec: RobotSpec) -> Mobility:
    """The robot's Campion type from its wheels (numerically, at the parameter values)."""
    fixed = _rank(fixed_wheel_rows(spec.wheels, spec.values()))
    steerable = min(sum(w.kind == "steered" for w in spec.wheels), max(2 - fixed, 0))
    return Mobility(3 - fixed - steerable, steerable)
