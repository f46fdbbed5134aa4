"""Nonholonomic constraints J(q) q-dot = 0 and the speed transformation q-dot = D q-dot_M.

Mirrors the paper's eqs. (1)-(5), (7) and (13).  The rows are derived, not
typed in: for every rolling contact, the material velocity of the wheel at its
contact point must vanish along the rolling and lateral directions.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from ..errors import ModelError
from .kinematics import Coordinates, material_velocity, time_derivative
from .simplify import canonical, is_zero, tidy
from .structure import NONE, Intermediates, solve_dependent
from .system import MechanicalSystem


def contact_velocity(system: MechanicalSystem, contact) -> sp.Matrix:
    """Slip velocity: the wheel's material velocity at the contact point."""
    return material_velocity(system.body(contact.body).chain, contact.point, system.coords)


def constraint_rows(system: MechanicalSystem) -> list[tuple[str, sp.Expr]]:
    """Rolling and no-lateral-slip conditions e . v_P = 0 (eq. 1), labelled."""
    rows = []
    for contact in system.contacts:
        v = contact_velocity(system, contact)
        for label, e in zip(("rolling", "lateral"), contact.directions):
            rows.append((f"{contact.name}:{label}", canonical(e.dot(v))))
    return rows


def constraint_jacobian(system: MechanicalSystem) -> sp.Matrix:
    """J(q) with J q-dot = 0 (eqs. 2-3); one row per contact direction."""
    rows = [expr for _, expr in constraint_rows(system)]
    if not rows:                         # a holonomic system: nothing to satisfy
        return sp.zeros(0, len(system.coords))
    return tidy(sp.Matrix(rows).jacobian(system.coords.qd))


def constraint_bias(J: sp.Matrix, coords: Coordinates) -> sp.Matrix:
    """gamma* = J-dot q-dot, so that J q-ddot + gamma* = 0 (eqs. 4-5)."""
    return tidy(time_derivative(J, coords) * sp.Matrix(coords.qd))


def _samples(J: sp.Matrix, system: MechanicalSystem, count: int, seed: int = 0):
    """J evaluated at random configurations with the robot's parameter values."""
    rng = np.random.default_rng(seed)
    f = sp.lambdify(system.coords.q, J.xreplace(system.values), "numpy")
    return [np.array(f(*rng.uniform(-np.pi, np.pi, len(system.coords))),
                     dtype=float).reshape(J.shape) for _ in range(count)]


def constraint_rank(J: sp.Matrix, system: MechanicalSystem, samples=None) -> int:
    """Generic rank of J(q), from random configurations."""
    samples = samples or _samples(J, system, 3)
    return max(np.linalg.matrix_rank(A, tol=1e-9) for A in samples)


def independent_rows(J: sp.Matrix, system: MechanicalSystem, sample=None) -> list[int]:
    """A maximal set of independent rows (redundant rows, e.g. a shared axle, dropped)."""
    A = _samples(J, system, 1, seed=1)[0] if sample is None else sample
    chosen: list[int] = []
    for i in range(A.shape[0]):
        if np.linalg.matrix_rank(A[chosen + [i]], tol=1e-9) == len(chosen) + 1:
            chosen.append(i)
    return chosen


def valid_independent(system: MechanicalSystem, samples, rank: int) -> list[str]:
    """A choice of independent speeds that fits the constraints (sampled J's of ``rank``):
    the pose coordinates first, then the others in order, each taken while the speeds
    not taken can still follow from those taken (their columns keep the rank of J)."""
    coords, n = system.coords, len(system.coords)
    order = [coords.index(p) for p in system.pose if p in coords.names]
    order += [k for k in range(n) if k not in order]
    chosen: list[int] = []
    for k in order:
        if len(chosen) == n - rank:
            break
        rest = [j for j in range(n) if j not in chosen and j != k]
        if all(np.linalg.matrix_rank(A[:, rest], tol=1e-9) == rank for A in samples):
            chosen.append(k)
    return [coords.names[k] for k in sorted(chosen)]


def _suggestion(system: MechanicalSystem, samples, rank: int) -> str:
    """The advice the wrong number of independent speeds gets: which to choose, and why."""
    choice = valid_independent(system, samples, rank) if samples else []
    if len(choice) != len(system.coords) - rank:
        return ""
    text = ", ".join(f'"{c}"' for c in choice)
    swedish = " (a base on Swedish wheels has fewer degrees of freedom than driven wheels, " \
        "so the default, one speed per driven wheel's angle, does not fit; its pose's " \
        "speeds do)" if any(len(c.directions) == 1 for c in system.contacts) else ""
    return f"; set robot.independent_speeds = [{text}] in the robot file{swedish}"


def speed_transform(J: sp.Matrix, system: MechanicalSystem) -> sp.Matrix:
    """D(q) with q-dot = D q-dot_M and J D = 0 (eqs. 7, 13), written out in full.

    The independent speeds are ``system.independent``; the dependent ones are
    solved from a maximal independent set of constraint rows.  Checks that the
    rank of J leaves exactly that many degrees of freedom.
    """
    D, inter = structured_speed_transform(J, system, structured=False)
    return D


def structured_speed_transform(J: sp.Matrix, system: MechanicalSystem,
                               structured: bool = True) -> tuple[sp.Matrix, Intermediates]:
    """D as :func:`speed_transform`, solved block by block (``appell.symbolic.structure``);
    with ``structured`` the blocks in the middle of chains are named intermediates."""
    coords, n = system.coords, len(system.coords)
    ind = [coords.index(name) for name in system.independent]
    dep = [k for k in range(n) if k not in ind]
    samples = _samples(J, system, 3) if J.rows else []
    rank = constraint_rank(J, system, samples) if J.rows else 0
    if rank == n:
        raise ModelError(f"{system.name}: the constraints leave no motion (rank J = {rank} "
                         f"= number of coordinates)")
    if n - rank != len(ind):
        raise ModelError(
            f"{system.name}: the constraints leave {n - rank} degree(s) of freedom "
            f"(rank J = {rank} of {n} coordinates) but {len(ind)} independent speed(s) "
            f"were chosen: {', '.join(system.independent)}"
            + _suggestion(system, samples, rank))
    D = sp.zeros(n, len(ind))
    if dep:
        rows = independent_rows(J, system, samples[0])
        Jd, Ji = J.extract(rows, dep), J.extract(rows, ind)
        if np.linalg.matrix_rank(samples[1][np.ix_(rows, dep)], tol=1e-9) < len(dep):
            raise ModelError(f"{system.name}: the speeds {', '.join(system.independent)} "
                             "cannot be chosen independent: the others do not follow from them")
        solved, inter = solve_dependent(Jd, -Ji, named=structured)
        for i, k in enumerate(dep):
            D[k, :] = solved[i, :]
    else:
        inter = NONE
    for col, k in enumerate(ind):
        D[k, col] = 1
    if not inter and not is_zero(J * D):
        raise ModelError(f"{system.name}: J D does not vanish; the constraints are inconsistent")
    return D, inter
