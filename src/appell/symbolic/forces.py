"""Generalized forces Pi by virtual power (eq. 11).

Pi_k = sum of F . dv_P/d(q-dot_k) over forces + tau . d omega/d(q-dot_k) over torques.
The unknown dry-friction forces at the contacts are kept, as the paper keeps
T and T0; Maggi's projection removes them later.
"""
from __future__ import annotations

import sympy as sp

from .kinematics import angular_velocity, material_velocity
from .simplify import canonical
from .system import Force, MechanicalSystem, Torque


def partial_velocities(vector: sp.Matrix, system: MechanicalSystem) -> sp.Matrix:
    """d v / d q-dot: a 3 x n matrix whose columns are the partial velocities."""
    return vector.jacobian(system.coords.qd)


def _angular_velocity(system: MechanicalSystem, body: str | None) -> sp.Matrix:
    return sp.zeros(3, 1) if body is None else angular_velocity(system.body(body).chain,
                                                                system.coords)


def load_partials(system: MechanicalSystem, load: Force | Torque) -> tuple[sp.Matrix, sp.Matrix]:
    """(P, f): the load's partial velocities (3 x n) and its force or torque vector."""
    if isinstance(load, Force):
        v = material_velocity(system.body(load.body).chain, load.point, system.coords)
        return partial_velocities(v, system), load.vector
    rel = _angular_velocity(system, load.body) - _angular_velocity(system, load.reaction)
    return partial_velocities(rel, system), load.axis * load.magnitude


def contact_loads(system: MechanicalSystem) -> list[Force]:
    """The unknown dry-friction forces T e_rolling + T0 e_lateral, one per contact."""
    return [Force(c.name, c.body, c.point,
                  sp.Add(*(T * e for T, e in zip(c.forces, c.directions)), sp.zeros(3, 1)))
            for c in system.contacts]


def generalized_forces(system: MechanicalSystem, role: str) -> sp.Matrix:
    """Pi of all loads with the given role ('input' or 'applied')."""
    return _sum(system, [l for l in system.loads if l.role == role])


def friction_generalized_forces(system: MechanicalSystem) -> sp.Matrix:
    """The unknown dry-friction part of Pi (eq. 11)."""
    return _sum(system, contact_loads(system))


def reduced_generalized_forces(system: MechanicalSystem, role: str, D: sp.Matrix) -> sp.Matrix:
    """D^T Pi of the loads with a role, projected load by load: (P D)^T f (eq. 16)."""
    out = sp.zeros(D.cols, 1)
    for load in system.loads:
        if load.role == role:
            P, f = load_partials(system, load)
            out += canonical(P * D).T * f
    return out


def _sum(system, loads) -> sp.Matrix:
    Pi = sp.zeros(len(system.coords), 1)
    for load in loads:
        P, f = load_partials(system, load)
        Pi += P.T * f
    return canonical(Pi)


def potential_energy(system: MechanicalSystem) -> tuple[sp.Expr, tuple[str, ...]]:
    """(V(q), names): the potential of the applied forces that have one, and their names.

    A force whose vector is constant (no coordinate, speed or input in it: gravity, on
    level ground or a slope) is conservative, V = -f . r of its point; torques and the
    other forces (rolling resistance) are not, and are left out.  Whatever V leaves out
    is what an energy balance books as dissipated.
    """
    moving = set(system.coords.q) | set(system.coords.qd) | set(system.inputs)
    V, names = sp.Integer(0), []
    for load in system.loads:
        if isinstance(load, Force) and load.role != "input" and \
                not (load.vector.free_symbols & moving):
            V -= load.vector.dot(load.point)
            names.append(load.name)
    return V, tuple(names)
