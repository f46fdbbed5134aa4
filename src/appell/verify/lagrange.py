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
from .compare import model_points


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
    """q-ddot_M and lambda from [[M_L, J^T], [J, 0]] [q-ddot; -lambda] = [Pi - b_L; -gamma*]."""
    c = model.system.coords
    n = len(c)
    # Redundant rows (shared axle) make the augmented matrix singular: keep independent ones.
    rows = independent_rows(model.J, model.system)
    J, gamma = model.J.extract(rows, list(range(n))), model.gamma.extract(rows, [0])
    subs = lambda A: mpmath.matrix(sp.N(A.xreplace(point), digits).tolist())
    with mpmath.workdps(digits):
        A = mpmath.matrix(n + len(rows), n + len(rows))
        ML, Jn = subs(eq.M_L), subs(J)
        for i in range(n):
            for j in range(n):
                A[i, j] = ML[i, j]
            for j in range(len(rows)):
                A[i, n + j] = Jn[j, i]
                A[n + j, i] = Jn[j, i]
        rhs = mpmath.matrix(list(subs(eq.Pi - eq.b_L)) + list(-subs(gamma)))
        x = mpmath.lu_solve(A, rhs)
    return [x[c.qd.index(s)] for s in model.u]


def forward_dynamics_agree(model: DynamicModel, points: int = 20, digits: int = 50,
                           seed: int = 0) -> float:
    """Largest difference of q-ddot_M between the augmented Lagrange system and
    M^{-1}(Q - C u - F), over random consistent states (q-dot = D u)."""
    eq = lagrange_equations(model.system)
    c = model.system.coords
    worst = 0.0
    for point in model_points(model, points, digits, seed):
        qd = (model.D * sp.Matrix(model.u)).xreplace(point)
        point.update({s: qd[i] for i, s in enumerate(c.qd)})
        lagrange = augmented_accelerations(model, eq, point, digits)
        with mpmath.workdps(digits):
            M = mpmath.matrix(sp.N(model.M.xreplace(point), digits).tolist())
            rhs = mpmath.matrix(sp.N((model.Q - model.C * sp.Matrix(model.u) - model.F)
                                     .xreplace(point), digits).tolist())
            appell = mpmath.lu_solve(M, rhs)
            worst = max(worst, max(float(abs(a - b)) for a, b in zip(appell, lagrange)))
    return worst
