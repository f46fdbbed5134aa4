"""The derivation's stages computed in a polynomial ring: the constraints (eqs. 1-5),
Maggi's projection body by body (eqs. 16-17) and the generalized forces (eq. 16).

The same sums as :func:`appell.symbolic.constraints.constraint_jacobian`,
:func:`~appell.symbolic.maggi.project_bodies`,
:func:`~appell.symbolic.maggi.mass_matrix_by_body`,
:func:`~appell.symbolic.maggi.coriolis_by_body` and
:func:`~appell.symbolic.forces.reduced_generalized_forces`,

    J = d(e . v_P)/d q-dot per contact direction,   gamma* = J-dot q-dot,
    M = sum of m V^T V + W^T I W,
    C = sum of m V^T V_dot + W^T (I W_dot - [I w]x W),   V = J_b D, W = K_b D,
    Q_M = sum over loads of (P D)^T f,

but with every quantity an element of one sparse polynomial ring over QQ: the
parameters, coordinates and speeds are its generators, sin and cos of each angle two
more, a chain's named intermediates and their rate symbols more again, each sign(...)
of a load an opaque generator (as the simplifier keeps it), and the monomial
denominators of D (``2*l1*rc``) negative exponents.  There the Jacobians and the rates
along q-dot = D u are exact derivatives of polynomials (d/dt sin a = cos a a-dot), and
the products are polynomial products, with none of SymPy's expression trees in between;
only the results go back to expressions, through the same canonical simplifier as
everywhere, and they are the expression route's exactly.  Where a model is not of this
class (a denominator that is not a monomial, an angle that is not a coordinate such as a
gear ratio times one, an irrational number) a stage returns None and ``derive`` takes
the expression route.  ``tests/symbolic/test_ring_route.py`` compares both routes.
"""
from __future__ import annotations

import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.orderings import lex
from sympy.polys.polyutils import _sort_gens
from sympy.polys.rings import PolyRing

from .kinematics import angular_velocity, body_angular_velocity, position
from .maggi import six_times_without_antisymmetric, speeds_in_independent
from .simplify import (NotPolynomial, RingConverter, atomic_angles, from_ring, hide_opaque,
                       integer_ring, trig_dummies)
from .structure import NONE
from .system import Force


class _Ring:
    """The ring of one model, and the conversions and derivatives in it; ``opaque``: the
    placeholders of sign(...) and other atoms (:func:`appell.symbolic.simplify.hide_opaque`)."""

    def __init__(self, exprs, coords, extra=(), opaque=None):
        exprs = [atomic_angles(e) for e in exprs]
        trig = set().union(*(e.atoms(sp.sin, sp.cos) for e in exprs))
        functions = set().union(*(e.atoms(sp.Function) for e in exprs))
        if functions - trig or any(not t.args[0].is_Symbol for t in trig):
            raise NotPolynomial
        self.angles = sorted({t.args[0] for t in trig}, key=sp.default_sort_key)
        symbols = (set().union(*(e.free_symbols for e in exprs)) | set(coords.q)
                   | set(coords.qd) | set(extra))
        trig_gens = [g for a in self.angles for g in trig_dummies(a)]
        # the simplifier's order of generators, so that its readable form is the same
        gens = _sort_gens(sorted(symbols | set(trig_gens), key=sp.default_sort_key))
        self.R = PolyRing(gens, QQ, lex)
        g = dict(zip(gens, self.R.gens))
        atoms = dict(g)
        for a in self.angles:
            s, c = trig_dummies(a)
            atoms[sp.sin(a)], atoms[sp.cos(a)] = g[s], g[c]
        self.gen = g
        self.position = position = {x: i for i, x in enumerate(gens)}
        self.trig_index = {a: tuple(position[d] for d in trig_dummies(a)) for a in self.angles}
        self.converter = RingConverter(self.R, atoms)
        self.opaque = opaque or {}

    def element(self, e):
        n, d = self.converter.frac(atomic_angles(sp.sympify(e)))
        if not d.is_ground:             # a denominator that is not a monomial
            raise NotPolynomial
        return n if d == self.R.one else n.mul_ground(1 / d.LC)

    def vector(self, v):
        return [self.element(x) for x in v]

    def matrix(self, A):
        return [[self.element(x) for x in row] for row in A.tolist()]

    def derivative(self, p, x):
        """dp/dx for a coordinate or speed x (through sin x and cos x for an angle)."""
        out = self.partial(p, self.position[x])
        if x in self.trig_index:
            i, j = self.trig_index[x]
            s, c = self.R.gens[i], self.R.gens[j]
            out += self.partial(p, i) * c - self.partial(p, j) * s
        return out

    def rate(self, p, coords, qd):
        """dp/dt for a function of the coordinates, with q-dot = ``qd`` (ring elements:
        the speeds' generators, or D u)."""
        return sum((self.derivative(p, q) * s for q, s in zip(coords.q, qd) if s),
                   self.R.zero)

    def partial(self, p, i: int):
        """dp/d(generator i), by exponents (PolyElement.diff looks the generator up by
        comparing it with every other one)."""
        terms = [(m[:i] + (m[i] - 1,) + m[i + 1:], c * m[i]) for m, c in p.items() if m[i]]
        return self.R.dtype(terms) if terms else self.R.zero

    def tidy(self, p, divisor: int = 1):
        """p / divisor in the canonical simplifier's readable form (what ``tidy`` gives)."""
        if p.is_ground:
            return sp.Rational(str(p.LC)) / divisor if p else sp.Integer(0)
        k, q = p.clear_denoms()
        # in the ring of the generators it uses, as the simplifier would: its gcds and
        # factorizations slow down with every generator more
        used = {i for i in range(self.R.ngens) if any(m[i] for m in q.keys())}
        angles = [a for a, pair in self.trig_index.items() if used & set(pair)]
        used = sorted(used.union(*(self.trig_index[a] for a in angles)))
        Z = integer_ring(tuple(self.R.symbols[i] for i in used))
        n = Z({tuple(m[i] for i in used): int(c) for m, c in q.items()})
        out = from_ring(n, Z.ground_new(int(k) * divisor), angles)
        return out.xreplace(self.opaque) if self.opaque else out

    def readable(self, A, divisor: int = 1) -> sp.Matrix:
        return sp.Matrix([[self.tidy(x, divisor) for x in row] for row in A])


def _mul(A, B):
    return [[sum((a * B[k][j] for k, a in enumerate(row)), A[0][0].ring.zero)
             for j in range(len(B[0]))] for row in A]


def _T(A):
    return [list(col) for col in zip(*A)]


def _add(A, B):
    return [[a + b for a, b in zip(ra, rb)] for ra, rb in zip(A, B)]


def _scale(k, A):
    return [[k * a for a in row] for row in A]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


class _Projection:
    """The ring with D in it: velocities per independent speed, and rates along D u."""

    def __init__(self, exprs, system, D, u, inter, opaque=None):
        self.coords = system.coords
        self.ring = ring = _Ring([*D, *exprs], self.coords, inter.symbols, opaque)
        self.zero = zero = ring.R.zero
        self.D = ring.matrix(D)
        self.qd = [sum((self.D[k][j] * ring.gen[uj] for j, uj in enumerate(u)), zero)
                   for k in range(len(self.coords.q))]
        self.z_rates = {z: sum((ring.gen[w] * ring.gen[ui]
                                for w, ui in zip(inter.rates[z], u)), zero)
                        for z in inter.rates}
        self.no_rate = [ring.position[z] for z in inter.symbols if z not in inter.rates]

    def through_D(self, entries, variables):
        """[d entry / d variable_k] times D: per independent speed."""
        jac = [[self.ring.derivative(e, x) for x in variables] for e in entries]
        return _mul(jac, self.D)

    def rate(self, p):
        """dp/dt along q-dot = D u (and the intermediates' rates)."""
        ring = self.ring
        if any(m[i] for m in p.keys() for i in self.no_rate):   # as structure.rate: no rate
            raise NotPolynomial
        return ring.rate(p, self.coords, self.qd) + sum(
            (ring.partial(p, ring.position[z]) * w for z, w in self.z_rates.items()),
            self.zero)


def _placements(system, bodies) -> dict:
    """body name -> (its frame's origin, its angular velocity), in the world frame; None
    (no body: a torque without reaction) skipped."""
    chains = {b.name: b.chain for b in system.bodies}
    return {name: (position(chains[name]), angular_velocity(chains[name], system.coords))
            for name in dict.fromkeys(bodies) if name is not None}


def mass_and_coriolis(system, D: sp.Matrix, u, inter=NONE
                      ) -> tuple[sp.Matrix, sp.Matrix] | None:
    """(M, C) of eqs. (16)-(17) by the ring route, or None where it does not apply.

    A chain's named intermediates z (``appell.symbolic.structure``) are generators too,
    with dz/dt = sum_i w_{z,i} u_i, as :func:`appell.symbolic.structure.rate` has it."""
    coords = system.coords
    positions = [position(b.chain) for b in system.bodies]
    omegas = [body_angular_velocity(b.chain, coords) for b in system.bodies]
    exprs = [*(x for p in positions for x in p), *(x for w in omegas for x in w),
             *(b.mass for b in system.bodies), *(x for b in system.bodies for x in b.inertia)]
    if not system.bodies:
        return None
    try:
        P = _Projection(exprs, system, D, u, inter)
        ring, zero, m = P.ring, P.zero, len(u)
        M = [[zero] * m for _ in range(m)]
        C = [[zero] * m for _ in range(m)]
        uu = [[ring.gen[x]] for x in u]
        for b, p, w in zip(system.bodies, positions, omegas):
            mass = ring.element(b.mass)
            inertia = ring.matrix(b.inertia)
            V = P.through_D(ring.vector(p), coords.q)
            W = P.through_D(ring.vector(w), coords.qd)
            V_dot = [[P.rate(x) for x in row] for row in V]
            W_dot = [[P.rate(x) for x in row] for row in W]
            M = _add(M, _add(_scale(mass, _mul(_T(V), V)), _mul(_T(W), _mul(inertia, W))))
            Iw = _mul(inertia, _mul(W, uu))
            cross = [[zero, -Iw[2][0], Iw[1][0]], [Iw[2][0], zero, -Iw[0][0]],
                     [-Iw[1][0], Iw[0][0], zero]]
            C = _add(C, _add(_scale(mass, _mul(_T(V), V_dot)),
                             _mul(_T(W), _add(_mul(inertia, W_dot),
                                              _scale(-1, _mul(cross, W))))))
        divisor = 1
        if m >= 3:                  # C without its totally antisymmetric part (eq. 17)
            us = [ring.gen[x] for x in u]
            A = [[[ring.derivative(C[i][j], x) for x in u] for j in range(m)]
                 for i in range(m)]
            C, divisor = six_times_without_antisymmetric(A, us), 6
    except NotPolynomial:
        return None
    return ring.readable(M), ring.readable(C, divisor)


def reduced_forces(system, role: str, D: sp.Matrix, u, inter=NONE, sign: int = 1
                   ) -> sp.Matrix | None:
    """sign x D^T Pi of the loads with ``role``, on the constraints (eq. 16), load by load
    as :func:`appell.symbolic.forces.reduced_generalized_forces`: (P D)^T f, with P D the
    load's velocity per independent speed; None where the ring route does not apply."""
    coords = system.coords
    loads = [load for load in system.loads if load.role == role]
    on = speeds_in_independent(coords, D, u)
    opaque: dict = {}
    vectors = []
    for load in loads:
        f = load.vector if isinstance(load, Force) else load.axis * load.magnitude
        hidden = []
        for x in f.xreplace(on):
            e, found = hide_opaque(x)
            opaque.update(found)
            hidden.append(e)
        vectors.append(hidden)
    kinematics = _placements(system, [b for load in loads
                                      for b in (load.body, getattr(load, "reaction", None))])
    exprs = [*(x for v in vectors for x in v),
             *(x for p, w in kinematics.values() for x in (*p, *w)),
             *(x for load in loads if isinstance(load, Force) for x in load.point)]
    try:
        P = _Projection(exprs, system, D, u, inter, opaque)
        ring, zero, m = P.ring, P.zero, len(u)
        per_u = {}
        for body, (p, w) in kinematics.items():
            per_u[body] = (P.through_D(ring.vector(p), coords.q),
                           P.through_D(ring.vector(w), coords.qd))
        out = [zero] * m
        for load, f in zip(loads, vectors):
            f = ring.vector(f)
            V, W = per_u[load.body]
            if isinstance(load, Force):
                r = [a - b for a, b in zip(ring.vector(load.point),
                                           ring.vector(kinematics[load.body][0]))]
                # the material point's velocity: v_O + omega x (P - O), per speed
                columns = [[a + b for a, b in zip(v, _cross(w, r))]
                           for v, w in zip(_T(V), _T(W))]
            else:
                columns = _T(W)
                if load.reaction is not None:
                    columns = [[a - b for a, b in zip(col, rcol)]
                               for col, rcol in zip(columns, _T(per_u[load.reaction][1]))]
            for j in range(m):
                out[j] += sum((v * x for v, x in zip(columns[j], f)), zero)
    except NotPolynomial:
        return None
    return ring.readable([[sign * x] for x in out])


def jacobian_and_bias(system) -> tuple[sp.Matrix, sp.Matrix] | None:
    """(J, gamma*) of eqs. (2)-(5) by the ring route: each contact's slip velocity
    v_O + omega x (P - O) along its rolling and lateral directions (eq. 1), its gradient
    in q-dot, and gamma* = J-dot q-dot; None where the ring route does not apply."""
    coords, contacts = system.coords, system.contacts
    if not contacts:
        return None
    kinematics = _placements(system, [c.body for c in contacts])
    exprs = [*(x for p, w in kinematics.values() for x in (*p, *w)),
             *(x for c in contacts for x in c.point),
             *(x for c in contacts for e in c.directions for x in e)]
    try:
        ring = _Ring(exprs, coords)
        zero = ring.R.zero
        qd = [ring.gen[s] for s in coords.qd]
        rows = []
        for c in contacts:
            p, w = kinematics[c.body]
            O, omega = ring.vector(p), ring.vector(w)
            v_O = [ring.rate(o, coords, qd) for o in O]
            r = [a - b for a, b in zip(ring.vector(c.point), O)]
            v = [a + b for a, b in zip(v_O, _cross(omega, r))]
            rows += [sum((a * b for a, b in zip(ring.vector(e), v)), zero)
                     for e in c.directions]
        J = [[ring.derivative(row, s) for s in coords.qd] for row in rows]
        gamma = [sum((ring.rate(x, coords, qd) * s for x, s in zip(row, qd)), zero)
                 for row in J]
    except NotPolynomial:
        return None
    return ring.readable(J), ring.readable([[g] for g in gamma])
