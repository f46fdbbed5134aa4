"""Lagrange's equations with multipliers: the first independent check of the model.

Kinetic energy instead of the Appell function, and the friction forces as
Lagrange multipliers:

    d/dt dT/dq-dot - dT/dq = Pi_applied + Pi_input + J^T lambda,   J q-ddot + gamma* = 0

Two ways to compare with the Appell-Maggi model: project with D (symbolic,
``lagrange_reduced``), or solve the augmented system for q-ddot and lambda at
random states with many digits (``augmented_accelerations``), which uses no D.
"""
from __future__ import annotations

from dataclasses import dataclass

import mpmath
import sympy as sp

from ..symbolic.constraints import independent_rows
from ..symbolic.forces import generalized_forces
from ..symbolic.kinematics import body_angular_velocity, position, time_derivative, velocity
from ..symbolic.maggi import reduced_bias, reduced_mass_matrix
from ..symbolic.model import DynamicModel
from ..symbolic.simplify import canonical
from ..symbolic.system import APPLIED, INPUT, MechanicalSystem
from .compare import model_points, mpmath_number


def kinetic_energy(system: MechanicalSystem) -> sp.Expr:
    """T = sum of 1/2 m v.v + 1/2 omega.(I omega) over the bodies."""
    T = sp.Integer(0)
    for b in system.bodies:
        v = velocity(position(b.chain), system.coords)
        w = body_angular_velocity(b.chain, system.coords)
        T += b.mass * v.dot(v) / 2 + w.dot(b.inertia * w) / 2
    return T


@dataclass(frozen=True)
class LagrangeEquations:
    """M_L q-ddot + b_L = Pi (+ J^T lambda), with Pi the known generalized forces."""
    M_L: sp.Matrix
    b_L: sp.Matrix
    Pi: sp.Matrix


def lagrange_equations(system: MechanicalSystem) -> LagrangeEquations:
    c = system.coords
    T = kinetic_energy(system)
    p = sp.Matrix([sp.diff(T, qd) for qd in c.qd])          # generalized momenta
    lhs = time_derivative(p, c) - sp.Matrix([sp.diff(T, q) for q in c.q])
    M_L = canonical(lhs.jacobian(c.qdd))
    b_L = canonical(lhs.subs({a: 0 for a in c.qdd}))
    Pi = generalized_forces(system, APPLIED) + generalized_forces(system, INPUT)
    return LagrangeEquations(M_L, b_L, Pi)


def lagrange_reduced(model: DynamicModel) -> tuple[sp.Matrix, sp.Matrix]:
    """(M, h_M) from Lagrange's equations projected with the model's D."""
    eq = lagrange_equations(model.system)
    c = model.system.coords
    return reduced_mass_matrix(model.D, eq.M_L), reduced_bias(model.D, eq.M_L, eq.b_L, c,
                                                              model.u, model.intermediates)


def augmented_accelerations(model: DynamicModel, eq: LagrangeEquations, point: dict,
                            digits: int = 50):
    """q-ddot_M from [[M_L, J^T], [J, 0]] [q-ddot; -lambda] = [Pi - b_L; -gamma*] at
    ``point`` (every symbol of the model, q-dot included)."""
    with mpmath.workdps(digits + 10):
        return _AugmentedSystem(model, eq).accelerations(point)[0]


class _AugmentedSystem:
    """Both sides of :func:`forward_dynamics_agree` as mpmath functions, made once: the
    Lagrange side (the augmented system, no D) and the Appell side M^{-1}(Q - C u - F).
    Substituting each point into the SymPy matrices and evaluating them with sp.N did
    the same arithmetic term by term, several times slower (most of ``appell verify``)."""

    def __init__(self, model: DynamicModel, eq: LagrangeEquations):
        c = model.system.coords
        self.n, self.u, self.qd = len(c), list(model.u), list(c.qd)
        # Redundant rows (shared axle) make the augmented matrix singular: keep independent ones.
        rows = independent_rows(model.J, model.system)
        self.rows = len(rows)
        J = model.J.extract(rows, list(range(self.n)))
        gamma = model.gamma.extract(rows, [0])
        u = sp.Matrix(model.u)
        parts = [eq.M_L, J, eq.Pi - eq.b_L, gamma, model.M, model.Q - model.C * u - model.F]
        self.shapes = [A.shape for A in parts]
        qdot = model.D * u
        self.qdot_args = sorted(qdot.free_symbols, key=str)
        self.args = sorted(set().union(*(A.free_symbols for A in parts)), key=str)
        self.qdot = sp.lambdify(self.qdot_args, list(qdot), "mpmath", cse=True)
        self.sides = sp.lambdify(self.args, [e for A in parts for e in A], "mpmath", cse=True)

    def point_with_qdot(self, point: dict) -> dict:
        """``point`` (SymPy numbers) as mpmath numbers, with q-dot = D u there."""
        values = {a: mpmath_number(v) for a, v in point.items()}
        qd = self.qdot(*(values[a] for a in self.qdot_args))
        values.update({s: mpmath.mpmathify(qd[i]) for i, s in enumerate(self.qd)})
        return values

    def accelerations(self, values: dict):
        """(q-ddot_M of the augmented Lagrange system, M^{-1}(Q - C u - F)) at ``values``
        (mpmath numbers of every symbol, q-dot included)."""
        missing = [a for a in self.args if a not in values]
        if missing:
            raise ValueError(f"no value for {', '.join(map(str, missing))}")
        flat, mats, k = self.sides(*(values[a] for a in self.args)), [], 0
        for rows, cols in self.shapes:
            mats.append(mpmath.matrix([[mpmath.mpmathify(flat[k + i * cols + j])
                                        for j in range(cols)] for i in range(rows)]))
            k += rows * cols
        ML, Jn, f, gamma, M, rhs = mats
        n, r = self.n, self.rows
        A = mpmath.matrix(n + r, n + r)
        for i in range(n):
            for j in range(n):
                A[i, j] = ML[i, j]
            for j in range(r):
                A[i, n + j] = Jn[j, i]
                A[n + j, i] = Jn[j, i]
        x = mpmath.lu_solve(A, mpmath.matrix([*f, *(-g for g in gamma)]))
        return [x[self.qd.index(s)] for s in self.u], mpmath.lu_solve(M, rhs)


def forward_dynamics_agree(model: DynamicModel, points: int = 20, digits: int = 50,
                           seed: int = 0) -> float:
    """Largest difference of q-ddot_M between the augmented Lagrange system and
    M^{-1}(Q - C u - F), over random consistent states (q-dot = D u)."""
    system = _AugmentedSystem(model, lagrange_equations(model.system))
    worst = 0.0
    with mpmath.workdps(digits + 10):
        for point in model_points(model, points, digits, seed):
            lagrange, appell = system.accelerations(system.point_with_qdot(point))
            worst = max(worst, max(float(abs(a - b)) for a, b in zip(appell, lagrange)))
    return worst
