"""Kane's method (``sympy.physics.mechanics.KanesMethod``) on a ``MechanicalSystem``.

For systems built with the Python API (a tractor with trailers) there is no robot file
for :mod:`appell.verify.kane` to rebuild independently, so this one takes the same
description appell derives from (bodies placed by chains of translations and
rotations, rolling contacts, forces and torques) and hands it to SymPy's mechanics:
each chain becomes reference frames and points, each body a ``RigidBody``, each contact
direction a velocity constraint on the body's material velocity at the contact point,
each load a force at a body point or a torque on a frame.  Kane's equations and the
elimination of the dependent speeds are then SymPy's, as in :func:`kane_model`; it
measures the same derivation by another method (``benchmarks/derive_vs_kane.py``).
"""
from __future__ import annotations

import sympy as sp
from sympy.physics.mechanics import Point, ReferenceFrame, RigidBody, dynamicsymbols, inertia

from ..symbolic.kinematics import Rotation
from ..symbolic.system import MechanicalSystem
from .kane import KaneResult, canonical_zero, eliminate, stack_equations


class _SystemModel:
    def __init__(self, system: MechanicalSystem):
        c = system.coords
        self.names = c.names
        self.q = {n: dynamicsymbols(n, real=True) for n in self.names}
        self.u = {n: dynamicsymbols(f"u_{n}", real=True) for n in self.names}
        self.to_q = {s: self.q[n] for s, n in zip(c.q, self.names)}
        self.to_u = {s: self.u[n] for s, n in zip(c.qd, self.names)}
        self.N = N = ReferenceFrame("N")
        self.O = O = Point("O")
        O.set_vel(N, 0)
        self.frames, self.points, self.bodies = {}, {}, []
        for b in system.bodies:
            F, P = self._place(b.name, b.chain)
            self.frames[b.name], self.points[b.name] = F, P
            I = b.inertia.xreplace(self.to_q)
            dyadic = inertia(F, I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[1, 2], I[0, 2])
            self.bodies.append(RigidBody(b.name, P, F, b.mass, (dyadic, P)))
        self.constraints = []
        for contact in system.contacts:
            v = self._material_velocity(contact.body, contact.point)
            for e in contact.directions:
                self.constraints.append(v.dot(self._world(e)))
        self.loads = []
        for load in system.loads:
            if hasattr(load, "vector"):
                P = self._body_point(load.body, load.point)
                self.loads.append((P, self._world(load.vector)))
            else:
                T = load.magnitude.xreplace(self.to_u).xreplace(self.to_q) * self._world(load.axis)
                self.loads.append((self.frames[load.body], T))
                if load.reaction:
                    self.loads.append((self.frames[load.reaction], -T))

    def _world(self, vec) -> "sp.physics.vector.Vector":
        x, y, z = (sp.sympify(e).xreplace(self.to_q) for e in vec)
        return x * self.N.x + y * self.N.y + z * self.N.z

    def _place(self, name, chain):
        F, P = self.N, self.O
        for k, el in enumerate(chain):
            if isinstance(el, Rotation):
                G = ReferenceFrame(f"{name}_{k}")
                G.orient_axis(F, getattr(F, el.axis), sp.sympify(el.angle).xreplace(self.to_q))
                F = G
            else:
                x, y, z = (sp.sympify(e).xreplace(self.to_q) for e in el.vector)
                P = P.locatenew(f"{name}_{k}", x * F.x + y * F.y + z * F.z)
        P.set_vel(self.N, P.pos_from(self.O).dt(self.N))
        return F, P

    def _body_point(self, body, world_position):
        P = self.points[body]
        Q = P.locatenew(f"{body}_load", self._world(world_position) - P.pos_from(self.O))
        Q.v2pt_theory(P, self.N, self.frames[body])
        return Q

    def _material_velocity(self, body, world_position):
        P, F = self.points[body], self.frames[body]
        r = self._world(world_position) - P.pos_from(self.O)
        return P.vel(self.N) + F.ang_vel_in(self.N).cross(r)


def _solve(A, b):
    """KanesMethod's constraint solve with appell's zero test for pivots (the world-frame
    expressions here hide identically zero ones)."""
    return A.LUsolve(b, iszerofunc=canonical_zero)


def kane_system_model(system: MechanicalSystem, simplify=None) -> KaneResult:
    """M u-dot_ind = forcing of a MechanicalSystem by KanesMethod, simplified as
    :func:`appell.verify.kane.kane_model` does."""
    m = _SystemModel(system)
    return eliminate(stack_equations(system.name, m.N, m.q, m.u, m.constraints, m.bodies,
                                     m.loads, system.independent, system.values,
                                     constraint_solver=_solve), simplify)
