"""The mechanical system: coordinates, rigid bodies, rolling contacts and loads.

This is the common input of every derivation (Appell-Maggi here, Lagrange and
Kane in :mod:`appell.verify`).  It is built from a robot file by
:func:`appell.robots.build.build_system`, or by hand for systems the file
format does not cover (a rolling disc, a robot with trailers).
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .kinematics import Chain, Coordinates

INPUT, APPLIED = "input", "applied"


@dataclass(frozen=True)
class Parameter:
    """A named physical constant: symbol, SI value and where the value comes from."""
    name: str
    symbol: sp.Symbol
    value: float
    unit: str
    description: str
    source: str


@dataclass(frozen=True)
class Body:
    """A rigid body; its chain places a frame at the centre of mass."""
    name: str
    chain: Chain
    mass: sp.Expr
    inertia: sp.Matrix          # central inertia tensor in the body frame
    group: int = 0              # the rigid group it rides in: 0 the chassis, i trailer i


@dataclass(frozen=True)
class RollingContact:
    """A wheel touching the ground at ``point``; no slip along ``directions``.

    ``forces`` are the unknown dry-friction forces along the same directions
    (the paper's T and T0, eq. 11).
    """
    name: str
    body: str
    point: sp.Matrix                        # world position of the contact point
    directions: tuple[sp.Matrix, ...]       # world unit vectors in the ground plane
    forces: tuple[sp.Symbol, ...]


@dataclass(frozen=True)
class Torque:
    """A torque ``magnitude * axis`` on ``body``, with its reaction on ``reaction``."""
    name: str
    body: str
    axis: sp.Matrix
    magnitude: sp.Expr
    role: str = APPLIED
    reaction: str | None = None


@dataclass(frozen=True)
class Force:
    """A force ``vector`` applied at the material point of ``body`` at ``point``."""
    name: str
    body: str
    point: sp.Matrix
    vector: sp.Matrix
    role: str = APPLIED


@dataclass(frozen=True)
class Support:
    """A point where the robot rests on the ground: a wheel's contact or a passive castor.

    ``point`` is its world position (z = 0), ``normal_load`` the parameter the
    model uses for its static normal force; ``contact`` names the rolling
    contact whose friction forces it carries (None for a passive castor), and
    ``friction_coefficient`` is mu for the slip check (None: not given).
    """
    name: str
    point: sp.Matrix
    normal_load: sp.Symbol
    contact: str | None = None
    friction_coefficient: sp.Expr | None = None
    group: int = 0              # the group it carries (a Body's group)


@dataclass(frozen=True)
class Hitch:
    """A ball hitch: group ``behind`` (a trailer) rests on group ``front`` at ``point``
    (world position, on the ground plane below the ball).  It passes forces, no moments,
    so each group balances its own weight between its supports and its hitches."""
    name: str
    point: sp.Matrix
    front: int
    behind: int


def gravity_vector(g, slope=None) -> sp.Matrix:
    """The gravitational acceleration in the ground's frame (x uphill on a slope)."""
    if slope is None:
        return sp.Matrix([0, 0, -g])
    return sp.Matrix([-g * sp.sin(slope), 0, -g * sp.cos(slope)])


@dataclass(frozen=True)
class MechanicalSystem:
    name: str
    coords: Coordinates
    bodies: tuple[Body, ...]
    contacts: tuple[RollingContact, ...]
    loads: tuple[Torque | Force, ...]
    independent: tuple[str, ...]             # coordinates whose speeds are q-dot_M
    inputs: tuple[sp.Symbol, ...] = ()       # drive torques
    parameters: tuple[Parameter, ...] = ()
    supports: tuple[Support, ...] = ()       # where it rests (for normal loads and slip)
    pose: tuple[str, ...] = ()               # planar pose coordinates (x, y, heading)
    gravity: sp.Expr | None = None
    slope: sp.Expr | None = None             # ground inclination, rad: uphill along world x
    hitches: tuple[Hitch, ...] = ()          # trailers' couplings (for normal loads)

    @property
    def gravity_vector(self) -> sp.Matrix:
        """g in the world frame, whose x-y plane is the ground: (-g sin a, 0, -g cos a) on a
        slope a rising along x, (0, 0, -g) on level ground."""
        return gravity_vector(self.gravity, self.slope)

    @property
    def values(self) -> dict[sp.Symbol, float]:
        """Numeric value of every parameter symbol."""
        return {p.symbol: p.value for p in self.parameters}

    def body(self, name: str) -> Body:
        return next(b for b in self.bodies if b.name == name)
