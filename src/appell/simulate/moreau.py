"""Wheel slip by Moreau's time-stepping: one fixed step of the contact law of
:mod:`appell.simulate.wheel_slip` with velocities implicit in the friction impulses, each
wheel's impulse inside its friction disc (the emulator's step, real time at a fixed rate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from .slip_model import FullModel, least_use_along


@dataclass
class Step:
    """One time step of :func:`moreau_step`."""
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray            # (qd - qd_before) / dt
    impulse: np.ndarray        # (W, 2) friction impulses over the step, N s
    normal: np.ndarray         # (S,) normal loads, N
    sliding: np.ndarray        # (W,) bool: the impulse is on its cone


def moreau_step(fm: FullModel, q, qd, tau, dt: float, held=(), qdd=None,
                sweeps: int = 200, impulse=None) -> Step:
    """One fixed step of the same contact law by Moreau's time-stepping: velocities
    implicit in the friction impulses, positions by the new velocities (symplectic
    Euler).  Each wheel's impulse P_w either keeps its contact still (A_w^T q-dot = 0,
    |P_w| <= mu N_w dt) or lies on the cone against the slip it leaves (Coulomb), solved
    exactly per wheel (the local problem's secular equation) and by Gauss-Seidel
    between wheels; ``held`` coordinates (brakes) keep q-dot_i = 0.  N is from the
    accelerations: ``qdd``, the last step's (else the step is solved twice, from
    q-ddot = 0 and from its result).  ``impulse`` (W, 2), the last step's, starts the
    Gauss-Seidel sweeps near their end (the same fixed point: a start, not an answer).

    No events: the fixed-rate loop of the emulator uses it where a wheel nears its
    cone.  First order in dt (the stopping distance of locked wheels is short by about
    v dt / 2)."""
    M, rhs, _, _, N0, N1 = fm.parts(q, qd, tau)
    n, W = fm.n, len(fm.wheels)
    # the contacts' rows where the step ends (predicted): A(q + dt q-dot)^T q-dot_new = 0
    # leaves a slip of O(dt^2), A(q)'s of O(dt) (a robot turning 10 rad/s: 5 mm/s)
    A = fm.columns(q + dt * np.asarray(qd, float))
    E = np.eye(n)[:, list(held)]
    C = np.hstack([A, E])
    Minv_C = np.linalg.solve(M, C)
    G = C.T @ Minv_C
    free = qd + dt * np.linalg.solve(M, rhs)
    b = C.T @ free
    passes = 2 if qdd is None else 1      # a guess of q-ddot (the last step's) needs one
    qdd = np.zeros(n) if qdd is None else np.asarray(qdd, float)
    P = np.zeros(C.shape[1])
    if impulse is not None:
        P[:2 * W] = np.asarray(impulse, float).ravel()
    for _ in range(passes):
        normal = N0 + N1 @ qdd
        cap = fm.mu * np.maximum(normal[fm.wheel_support], 0.0) * dt
        P = _contact_impulses(G, b, cap, W, len(held), P, sweeps)
        new = free + Minv_C @ P
        qdd = (new - qd) / dt
    impulse = P[:2 * W].reshape(W, 2)
    sliding = np.linalg.norm(impulse, axis=1) >= cap * (1 - 1e-9)
    return Step(q + dt * new, new, qdd, impulse, N0 + N1 @ qdd, sliding & (cap < np.inf))


def _contact_impulses(G, b, cap, W, brakes, P, sweeps):
    """Gauss-Seidel over the wheels (2 x 2 blocks, each in its disc |P_w| <= cap_w) and
    the brakes (unbounded), for the velocities b + G P."""
    P = P.copy()
    blocks = [slice(2 * w, 2 * w + 2) for w in range(W)]
    if brakes:
        blocks.append(slice(2 * W, 2 * W + brakes))
    scale = max(float(np.abs(b).max(initial=0.0)), 1e-12)
    g, V = np.linalg.eigh(G)
    null = V[:, g <= 1e-10 * max(g.max(initial=0.0), 1e-300)]
    finite = np.isfinite(cap) & (cap > 0)
    slide_along = null.shape[1] == 1 and np.all(finite) and not np.any(null[2 * W:, 0])
    for _ in range(sweeps):
        if slide_along:    # the objective is flat along G's null space (an axle's lateral
            # split): move to where the discs have the most room, or Gauss-Seidel crawls
            t, _ = least_use_along(P[:2 * W].reshape(W, 2), null[:2 * W, 0].reshape(W, 2),
                                   cap)
            P += t * null[:, 0]
        change = 0.0
        for k, blk in enumerate(blocks):
            c = b[blk] + G[blk] @ P - G[blk, blk] @ P[blk]
            old = P[blk].copy()
            if k < W:
                P[blk] = _disc(G[blk, blk], c, cap[k])
            else:
                P[blk] = -np.linalg.lstsq(G[blk, blk], c, rcond=1e-12)[0]
            change = max(change, float(np.abs(G[blk, blk] @ (P[blk] - old)).max()))
        if change <= 1e-13 * scale:
            break
    return P


def _disc(G, c, radius):
    """argmin 1/2 P^T G P + c^T P over |P| <= radius: inside, -G^-1 c; else on the rim,
    (G + k I) P = -c with k > 0 from |P(k)| = radius (Newton on 1/|P| - 1/radius), so
    that the velocity G P + c = -k P opposes the impulse: Coulomb's law.  (G is 2 x 2
    and symmetric: its eigenvectors in closed form.)"""
    if radius <= 0:
        return np.zeros(2)
    a, b, d = float(G[0, 0]), float(G[0, 1]), float(G[1, 1])
    mean, half = (a + d) / 2, math.hypot((a - d) / 2, b)
    g = (mean - half, mean + half)
    angle = 0.5 * math.atan2(2 * b, a - d)          # the larger eigenvalue's direction
    cs, sn = math.cos(angle), math.sin(angle)
    c0, c1 = float(c[0]), float(c[1])
    ct = (-sn * c0 + cs * c1, cs * c0 + sn * c1)   # in the eigenbasis (small, large)

    def back(p):
        return np.array([-sn * p[0] + cs * p[1], cs * p[0] + sn * p[1]])
    if g[0] > 1e-300:
        inside = (-ct[0] / g[0], -ct[1] / g[1])
        if math.hypot(*inside) <= radius:
            return back(inside)
    k = max(math.hypot(c0, c1) / radius - g[1], 0.0) + 1e-300
    for _ in range(60):
        p0, p1 = ct[0] / (g[0] + k), ct[1] / (g[1] + k)
        norm = math.hypot(p0, p1)
        step = (1 / norm - 1 / radius) * norm ** 3 / (p0 * p0 / (g[0] + k) + p1 * p1 / (g[1] + k))
        k = max(k - step, k / 10)
        if abs(step) <= 1e-15 * k:
            break
    return back((-ct[0] / (g[0] + k), -ct[1] / (g[1] + k)))
