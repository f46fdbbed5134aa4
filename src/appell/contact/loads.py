"""Normal loads on the supports along a motion: statics, or Newton-Euler with load transfer.

The model's rolling constraints carry no vertical forces; the normal loads are
parameters (N1, N2, ...) from the statics of the robot at rest.  Along a motion
the horizontal accelerations of the centres of mass above the ground shift load
between the supports.  With every contact on the ground plane z = 0 (level or, on a
slope, the inclined plane: the world frame is the ground's), the
friction forces have no moment about horizontal axes through a ground point, so
the vertical force and the two horizontal moments of Newton-Euler for the whole
robot give the normal loads N_j exactly (three supports; more are statically
indeterminate and get the minimum-norm split, as in the statics):

    sum_j N_j            = sum_b m_b (g + a_bz)
    sum_j N_j y_j        = sum_b m_b ((g + a_bz) y_b - z_b a_by) + dH_x/dt
    sum_j N_j x_j        = sum_b m_b ((g + a_bz) x_b - z_b a_bx) - dH_y/dt

with r_b = (x_b, y_b, z_b) the centres of mass, a_b their accelerations and H
the bodies' angular momenta about their centres of mass (the wheels' gyroscopic
moment).  A robot with trailers has these three equations for each rigid group (the
chassis, each trailer), each trailer's hitch adding its vertical force as an unknown:
a ball hitch passes no moment.  Positions are taken about the supports' centroid so that a robot far
from the origin loses no digits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..errors import AppellError
from ..symbolic.kinematics import acceleration, body_angular_velocity, orientation, position
from ..symbolic.kinematics import time_derivative
from ..symbolic.system import MechanicalSystem
from .lambdas import rows_function


def load_transfer_terms(system: MechanicalSystem) -> sp.Matrix:
    """(sum m (g + a_z), sum m (g + a_z) y - m z a_y + dH_x/dt, sum m (g + a_z) x - m z a_x
    - dH_y/dt) about the world origin, as functions of q, q-dot, q-ddot; on a slope
    a - g for a (with g the gravity vector: the ground is the world's x-y plane).

    With trailers, three rows per group (:attr:`Body.group`: the chassis, then each
    trailer), each summing its own bodies: a ball hitch passes no moment."""
    if system.gravity is None:
        raise AppellError(f"{system.name}: no gravity given, so no normal loads")
    gv, c = system.gravity_vector, system.coords
    out = sp.zeros(3 * groups(system), 1)
    for body in system.bodies:
        r = position(body.chain)
        a = acceleration(r, c) - gv          # d'Alembert: gravity as an acceleration
        H = orientation(body.chain) * body.inertia * body_angular_velocity(body.chain, c)
        dH = time_derivative(H, c)
        w = body.mass * a[2]
        out[3 * body.group:3 * body.group + 3, 0] += sp.Matrix(
            [w, w * r[1] - body.mass * r[2] * a[1] + dH[0],
             w * r[0] - body.mass * r[2] * a[0] - dH[1]])
    return out


def groups(system: MechanicalSystem) -> int:
    """How many rigid groups rest on the ground: the chassis and one per trailer."""
    return 1 + len(system.hitches)


@dataclass(frozen=True)
class Layout:
    """Which group each support carries, and which two groups each hitch joins."""
    supports: tuple[int, ...]
    hitches: tuple[tuple[int, int], ...] = ()      # (front, behind)

    @classmethod
    def of(cls, system: MechanicalSystem) -> Layout:
        return cls(tuple(s.group for s in system.supports),
                   tuple((h.front, h.behind) for h in system.hitches))


def contact_points(system: MechanicalSystem) -> sp.Matrix:
    """(x, y) of every support, then of every hitch: the points the balance needs."""
    return sp.Matrix([[p[0], p[1]] for p in (*(s.point for s in system.supports),
                                             *(h.point for h in system.hitches))])


def solve_balance(layout: Layout, points, rhs) -> np.ndarray:
    """The supports' normal loads from each group's three balance equations.

    ``points`` (..., S + H, 2) are :func:`contact_points`, ``rhs`` (..., 3 G, k) the
    :func:`load_transfer_terms` (k right-hand sides: the terms and their Jacobian's
    columns).  Unknowns are the S normal loads and the H hitches' vertical forces (up on
    the trailer, down on the body in front); more unknowns than equations (over three
    supports to a group) get the minimum-norm split, as in the statics.  Moments are
    taken about the supports' centroid so that a robot far from the origin loses no
    digits.  Returns (..., S, k)."""
    S = len(layout.supports)
    points = np.asarray(points, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    centre = points[..., :S, :].mean(axis=-2)                         # (..., 2)
    X = points - centre[..., None, :]
    rows = np.stack([np.ones_like(X[..., 0]), X[..., 1], X[..., 0]], axis=-2)  # (..., 3, S+H)
    A = np.zeros((*X.shape[:-2], 3 * (1 + len(layout.hitches)), X.shape[-2]))
    for j, g in enumerate(layout.supports):
        A[..., 3 * g:3 * g + 3, j] = rows[..., j]
    for k, (front, behind) in enumerate(layout.hitches):
        A[..., 3 * behind:3 * behind + 3, S + k] += rows[..., S + k]
        A[..., 3 * front:3 * front + 3, S + k] -= rows[..., S + k]
    b = rhs.copy()
    w = rhs[..., 0::3, :]                                             # each group's weight
    b[..., 1::3, :] -= w * centre[..., None, 1:2]
    b[..., 2::3, :] -= w * centre[..., None, 0:1]
    # as many unknowns as equations (three supports a group): a plain solve, which is what
    # the emulator's and the wheel-slip model's every step can afford
    solved = np.linalg.solve(A, b) if A.shape[-1] == A.shape[-2] else np.linalg.pinv(A) @ b
    return solved[..., :S, :]


class NormalLoads:
    """Numeric normal loads of a system's supports, static or with load transfer, as
    functions of the samples and of the parameter values (in the order of ``symbols``)."""

    def __init__(self, system: MechanicalSystem, symbols):
        c = system.coords
        self.names = tuple(s.name for s in system.supports)
        if len(self.names) < 3:
            raise AppellError(f"{system.name}: needs three supports for normal loads")
        symbols = list(symbols)
        self._static = [symbols.index(s.normal_load) for s in system.supports]
        self.layout = Layout.of(system)
        points = contact_points(system)
        args = (c.q, c.qd, c.qdd)
        self._points = rows_function(points, args, symbols)
        self._terms = rows_function(load_transfer_terms(system), args, symbols)

    def static(self, values) -> np.ndarray:
        """The model's static normal loads (its parameters N1, N2, ...)."""
        return np.asarray(values, dtype=float)[self._static]

    def __call__(self, q, qd, qdd, values) -> np.ndarray:
        """(N, supports) loads along N samples of (q, q-dot, q-ddot); negative: lift-off."""
        P = self._points(q, qd, qdd, values=values).reshape(len(q), -1, 2)   # (N, s+h, 2)
        rhs = self._terms(q, qd, qdd, values=values).reshape(len(q), -1, 1)
        return solve_balance(self.layout, P, rhs)[..., 0]
