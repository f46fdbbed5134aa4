"""Maggi's equations in projective form, and the final form of the model (eqs. 15-17).

With q-dot = D q-dot_M the accelerations are q-ddot = D q-ddot_M + D-dot q-dot_M.
Substituting into M_q q-ddot + h_q = Pi and multiplying by D^T removes the
friction forces (D^T Pi_T = 0 because friction acts along the constraints):

    M = D^T M_q D,   h_M = D^T (M_q D-dot q-dot_M + h_q),   Q_M = D^T Pi     (16)

The paper prints h_M = D^T (M_q gamma + h_q) with gamma = [gamma*, 0...]; since
J q-ddot + gamma* = 0 the correct sign is minus, which the form above avoids.

Two evaluations of eq. (16) live here.  ``reduced_mass_matrix`` and
``reduced_bias`` multiply the matrices as printed.  ``project_bodies`` uses
that M_q and h_q are sums over bodies of the gradient of S_b,

    dS_b/d q-ddot = J_b^T m a_b + K_b^T (I eps_b + omega_b x I omega_b),

(J_b, K_b the partial velocities) and projects each body before summing:
D^T J_b^T = (J_b D)^T.  The result is the same; the intermediates stay small,
which makes the derivation fast.  Tests check that both agree.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..errors import ModelError
from .kinematics import Coordinates, body_angular_velocity, position
from .simplify import canonical, tidy
from .structure import NONE, rate
from .system import MechanicalSystem


def speeds_in_independent(coords: Coordinates, D: sp.Matrix, u) -> dict:
    """The substitution q-dot -> D q-dot_M."""
    qd = D * sp.Matrix(u)
    return {s: qd[k] for k, s in enumerate(coords.qd)}


def on_constraints(expr, coords: Coordinates, D: sp.Matrix, u):
    """Express ``expr`` with the dependent speeds eliminated (q-dot = D q-dot_M)."""
    return expr.xreplace(speeds_in_independent(coords, D, u))


def rate_on_constraints(A, coords: Coordinates, D: sp.Matrix, u, inter=NONE):
    """d/dt of a function of q (and intermediates) alone, along a motion q-dot = D q-dot_M."""
    return rate(A, coords, D, u, inter)


# ----------------------------------------------------------------------------
# Eq. (16) as printed

def reduced_mass_matrix(D: sp.Matrix, M_q: sp.Matrix) -> sp.Matrix:
    """M = D^T M_q D (eq. 16)."""
    return tidy(D.T * M_q * D)


def reduced_bias(D, M_q, h_q, coords: Coordinates, u, inter=NONE) -> sp.Matrix:
    """h_M = D^T (M_q D-dot q-dot_M + h_q), everything on the constraints (eq. 16)."""
    Ddot_u = rate_on_constraints(D, coords, D, u, inter) * sp.Matrix(u)
    return canonical(D.T * (M_q * Ddot_u + on_constraints(h_q, coords, D, u)))


def project(D: sp.Matrix, Pi: sp.Matrix, coords: Coordinates, u) -> sp.Matrix:
    """Q_M = D^T Pi on the constraints (eq. 16)."""
    return tidy(D.T * on_constraints(Pi, coords, D, u))


# ----------------------------------------------------------------------------
# Eq. (16) body by body, and C of eq. (17)

@dataclass(frozen=True)
class ProjectedBody:
    """One body's share of the reduced equations.

    V = J_b D: centre-of-mass velocity per independent speed (world frame);
    W = K_b D: angular velocity per independent speed (body frame);
    V_dot, W_dot: their rates along the motion, so a_b = V u-dot + V_dot u.
    """
    mass: sp.Expr
    inertia: sp.Matrix
    V: sp.Matrix
    W: sp.Matrix
    V_dot: sp.Matrix
    W_dot: sp.Matrix


def project_bodies(system: MechanicalSystem, D: sp.Matrix, u, inter=NONE
                   ) -> list[ProjectedBody]:
    c = system.coords
    out = []
    for b in system.bodies:
        V = canonical(position(b.chain).jacobian(c.q) * D)
        W = canonical(body_angular_velocity(b.chain, c).jacobian(c.qd) * D)
        V_dot = canonical(rate_on_constraints(V, c, D, u, inter))
        W_dot = canonical(rate_on_constraints(W, c, D, u, inter))
        out.append(ProjectedBody(b.mass, b.inertia, V, W, V_dot, W_dot))
    return out


def mass_matrix_by_body(bodies: list[ProjectedBody]) -> sp.Matrix:
    """M = D^T M_q D = sum of m V^T V + W^T I W (eq. 16)."""
    return tidy(sum((b.mass * b.V.T * b.V + b.W.T * b.inertia * b.W for b in bodies),
                    sp.zeros(bodies[0].V.cols)))


def bias_by_body(bodies: list[ProjectedBody], u) -> sp.Matrix:
    """h_M = D^T (M_q D-dot u + h_q) = sum of V^T m V_dot u + W^T (I W_dot u + w x I w)."""
    u = sp.Matrix(u)
    h = sp.zeros(len(u), 1)
    for b in bodies:
        w = b.W * u
        h += b.mass * b.V.T * (b.V_dot * u) + b.W.T * (b.inertia * (b.W_dot * u)
                                                     + w.cross(b.inertia * w))
    return canonical(h)


def _cross_matrix(v: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def coriolis_by_body(bodies: list[ProjectedBody], u) -> sp.Matrix:
    """C = sum of m V^T V_dot + W^T (I W_dot - [I w]x W), then made canonical (eq. 17).

    Each body's term satisfies C_b u = its share of h_M (note -[I w]x w = w x I w)
    and M_b-dot - 2 C_b = m (V_dot^T V - V^T V_dot) + W_dot^T I W - W^T I W_dot
    + 2 W^T [I w]x W, a skew-symmetric matrix.  See :func:`canonical_coriolis`.
    """
    u = sp.Matrix(u)
    m = len(u)
    C = sp.zeros(m, m)
    for b in bodies:
        Iw = b.inertia * (b.W * u)
        C += b.mass * b.V.T * b.V_dot + b.W.T * (b.inertia * b.W_dot - _cross_matrix(Iw) * b.W)
    return canonical_coriolis(C, list(u))


def canonical_coriolis(C: sp.Matrix, u) -> sp.Matrix:
    """Remove the totally antisymmetric part of C's tensor C_ij = A_ijk u_k.

    C is unique up to such a part (it changes neither C u nor the skew symmetry
    of M-dot - 2C); without it C is the Christoffel-symbol matrix for a
    holonomic system and a unique choice for a nonholonomic one.
    """
    m = len(u)
    if m < 3:                  # no totally antisymmetric tensor in two dimensions
        return tidy(C)
    A = [[[sp.diff(canonical(C[i, j]), u[k]) for k in range(m)] for j in range(m)]
         for i in range(m)]
    return tidy(sp.Matrix(six_times_without_antisymmetric(A, u)) / 6)


_PERMUTATIONS = (((0, 1, 2), 1), ((1, 2, 0), 1), ((2, 0, 1), 1),
                 ((1, 0, 2), -1), ((0, 2, 1), -1), ((2, 1, 0), -1))


def six_times_without_antisymmetric(A, u) -> list[list]:
    """6 C_ij = 6 sum_k (A_ijk - alt(A)_ijk) u_k, alt the totally antisymmetric part; the
    entries of A and u may be expressions or polynomials (no division)."""
    m = len(u)
    out = [[0] * m for _ in range(m)]
    for i in range(m):
        for j in range(m):
            total = 0
            for k in range(m):
                idx = (i, j, k)
                alt = sum(sign * A[idx[p[0]]][idx[p[1]]][idx[p[2]]] for p, sign in _PERMUTATIONS)
                total += (6 * A[i][j][k] - alt) * u[k]
            out[i][j] = total
    return out


def mass_matrix_rate(M: sp.Matrix, coords: Coordinates, D: sp.Matrix, u) -> sp.Matrix:
    """M-dot along the motion, with q-dot = D q-dot_M."""
    return canonical(rate_on_constraints(M, coords, D, u))


def coriolis_matrix(M, h_M, coords: Coordinates, D, u) -> sp.Matrix:
    """C from M and h_M alone, with C q-dot_M = h_M and M-dot - 2C skew (eq. 17).

    Write h_M = 1/2 M-dot u + g(u).  Ideal constraints do no work, so u . g = 0
    for every u; g is quadratic, g_i = G_ijk u_j u_k with G symmetric in (j, k),
    and the skew matrix S_ij = 2/3 (G_ijk - G_jik) u_k satisfies S u = g.  Then
    C = 1/2 M-dot + S.  This S has no totally antisymmetric part, so C equals
    :func:`coriolis_by_body`; for a holonomic system (D = I) it is the
    Christoffel-symbol matrix.
    """
    u = list(u)
    m = len(u)
    Mdot = mass_matrix_rate(M, coords, D, u)
    g = canonical(h_M - Mdot * sp.Matrix(u) / 2)
    if canonical(sp.Matrix(u).dot(g)) != 0:
        raise ModelError("q-dot_M . (h_M - M-dot q-dot_M / 2) does not vanish: the "
                         "constraint forces would do work, so no skew-symmetric C exists")
    G = [[[sp.diff(g[i], u[j], u[k]) / 2 for k in range(m)] for j in range(m)]
         for i in range(m)]
    S = sp.Matrix(m, m, lambda i, j: sp.Rational(2, 3) * sum(
        (G[i][j][k] - G[j][i][k]) * u[k] for k in range(m)))
    C = tidy(Mdot / 2 + S)
    if canonical(C * sp.Matrix(u) - h_M) != sp.zeros(m, 1):
        raise ModelError("h_M is not quadratic in the independent speeds; C is undefined")
    return C
