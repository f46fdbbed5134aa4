"""Kinematics: poses by homogeneous transformations, and their time derivatives (eq. 6).

A body is placed by a *chain*: a product of elementary homogeneous transforms
(translations and rotations about a frame axis), ``T(q) = T_1 T_2 ... T_n``.
Coordinates, speeds and accelerations are plain symbols (``beta``, ``beta_dot``,
``beta_ddot``); :func:`time_derivative` is the total derivative along a motion,
so velocities and accelerations follow by differentiation, as in the paper.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Iterable, Sequence

import sympy as sp

AXES = {"x": sp.Matrix([1, 0, 0]), "y": sp.Matrix([0, 1, 0]), "z": sp.Matrix([0, 0, 1])}


@dataclass(frozen=True)
class Coordinates:
    """Generalized coordinates q with their speeds q-dot and accelerations q-ddot."""
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    qdd: tuple[sp.Symbol, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.q)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def __len__(self) -> int:
        return len(self.q)


def coordinates(names: Iterable[str]) -> Coordinates:
    """Real symbols ``name``, ``name_dot``, ``name_ddot`` for each coordinate."""
    names = tuple(names)
    sym = lambda suffix: tuple(sp.Symbol(n + suffix, real=True) for n in names)
    return Coordinates(sym(""), sym("_dot"), sym("_ddot"))


def time_derivative(expr, coords: Coordinates):
    """Total time derivative: d/dt f(q, q-dot) = f_q q-dot + f_{q-dot} q-ddot.

    Acts elementwise on matrices.  Parameters are constant in time.
    """
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: time_derivative(e, coords))
    out = sp.Integer(0)
    for q, qd, qdd in zip(coords.q, coords.qd, coords.qdd):
        out += sp.diff(expr, q) * qd + sp.diff(expr, qd) * qdd
    return out


# ----------------------------------------------------------------------------
# Elementary transforms

@dataclass(frozen=True)
class Translation:
    vector: tuple[sp.Expr, sp.Expr, sp.Expr]


@dataclass(frozen=True)
class Rotation:
    axis: str       # 'x', 'y' or 'z' of the current frame
    angle: sp.Expr


Chain = Sequence[Translation | Rotation]


def rotation_matrix(axis: str, angle) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return {"x": sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def homogeneous(step: Translation | Rotation) -> sp.Matrix:
    """4x4 homogeneous matrix of one elementary transform."""
    T = sp.eye(4)
    if isinstance(step, Translation):
        T[:3, 3] = sp.Matrix(step.vector)
    else:
        T[:3, :3] = rotation_matrix(step.axis, step.angle)
    return T


def pose(chain: Chain) -> sp.Matrix:
    """T(q) = T_1 T_2 ... T_n, the body frame in the world frame (eq. 6)."""
    chain = tuple(chain)
    try:
        hash(chain)
    except TypeError:                   # a step holding a mutable matrix: no cache
        return _pose.__wrapped__(chain).as_mutable()
    return _pose(chain).as_mutable()


@functools.lru_cache(maxsize=1024)
def _pose(chain: tuple) -> sp.ImmutableMatrix:
    # every stage places the same bodies: multiply each chain out once
    T = sp.eye(4)
    for step in chain:
        T = T * homogeneous(step)
    return sp.ImmutableMatrix(T)


def clear_pose_cache() -> None:
    """Forget the chains multiplied out (:func:`appell.symbolic.simplify.clear_caches`)."""
    _pose.cache_clear()


def position(chain: Chain, point=(0, 0, 0)) -> sp.Matrix:
    """World position of a point given in the chain's end frame."""
    return (pose(chain) * sp.Matrix([*point, 1]))[:3, 0]


def orientation(chain: Chain) -> sp.Matrix:
    return pose(chain)[:3, :3]


def angular_velocity(chain: Chain, coords: Coordinates) -> sp.Matrix:
    """World-frame angular velocity: sum over rotations of R_(before) axis angle-dot.

    Built term by term from the chain, so no trigonometric simplification of
    R-dot R^T is needed.
    """
    omega = sp.zeros(3, 1)
    R = sp.eye(3)
    for step in chain:
        if isinstance(step, Rotation):
            omega += R * AXES[step.axis] * time_derivative(step.angle, coords)
            R = R * rotation_matrix(step.axis, step.angle)
    return omega


def body_angular_velocity(chain: Chain, coords: Coordinates) -> sp.Matrix:
    """Angular velocity in the body frame: sum of R_(after)^T axis angle-dot."""
    omega, after = sp.zeros(3, 1), sp.eye(3)
    for step in reversed(chain):
        if isinstance(step, Rotation):
            omega += after.T * AXES[step.axis] * time_derivative(step.angle, coords)
            after = rotation_matrix(step.axis, step.angle) * after
    return omega


def velocity(point: sp.Matrix, coords: Coordinates) -> sp.Matrix:
    return time_derivative(point, coords)


def acceleration(point: sp.Matrix, coords: Coordinates) -> sp.Matrix:
    return time_derivative(time_derivative(point, coords), coords)


def material_velocity(chain: Chain, point: sp.Matrix, coords: Coordinates) -> sp.Matrix:
    """Velocity of the material point of the body (chain) that is at ``point`` now.

    v_P = v_O + omega x (P - O); for a wheel's contact point this is the slip velocity.
    """
    origin = position(chain)
    return velocity(origin, coords) + angular_velocity(chain, coords).cross(point - origin)
