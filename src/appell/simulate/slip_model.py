"""The equations of a robot whose wheels may slide, and the state of its contacts: the
model in all coordinates (:func:`full_model`), which wheels roll and with what forces
(:func:`contact_state`, the least-use split of the rolling forces), and the switches
between rolling and sliding (:func:`saturated`, :func:`restick`, :func:`project`).

The contact law is described in :mod:`appell.simulate.wheel_slip`, whose hybrid run and
whose time-stepping (:mod:`appell.simulate.moreau`, the emulator's) both use it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
import sympy as sp

from ..contact.loads import Layout, contact_points, load_transfer_terms, solve_balance
from ..errors import AppellError

ROLLING, SLIDING = 0, 1
#: Slip speed (m/s) below which a sliding wheel's force is viscous and it may roll again.
V_SLIP = 1e-5
_SPEED = sp.Symbol("_sign_smoothing_speed")


def _smooth_sign(x: float, s: float) -> float:
    if s > 0:
        return math.tanh(x / s)
    return float(x > 0) - float(x < 0)


class _SmoothSign(sp.Function):
    nargs = 2


@dataclass(frozen=True, eq=False)
class FullModel:
    """The model in all coordinates (constant, as a Pinocchio ``Model``): one compiled
    function of (q, q-dot, tau) and the parameter ``values`` giving M_q, Pi_0 - h_q, A,
    gamma and the normal loads' N = N0 + N1 q-ddot.  :meth:`with_values` gives the same
    functions at other parameter values (a payload), without compiling again."""
    n: int
    wheels: tuple[str, ...]          # the rolling contacts, in the order of A's column pairs
    supports: tuple[str, ...]
    wheel_support: np.ndarray        # (W,) index of each wheel's support
    layout: Layout                   # the supports' groups and the hitches
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    parameter_names: tuple[str, ...]
    values: np.ndarray               # in the order of parameter_names
    sign_smoothing: float
    mu: np.ndarray                   # (W,) friction coefficients at values (inf: not given)
    _parts: object = field(repr=False)
    _mu: object = field(repr=False)
    _A: object = field(repr=False)

    def columns(self, q) -> np.ndarray:
        """A(q) (n, 2W) alone: the friction forces' generalized-force columns."""
        return np.array(self._A(*q, *self.values), dtype=float).reshape(self.n, -1)

    def with_values(self, values) -> FullModel:
        """The same model at other parameter values (``parameter_names`` order)."""
        from dataclasses import replace
        values = np.asarray(values, dtype=float).reshape(len(self.parameter_names)).copy()
        return replace(self, values=values, mu=_friction_coefficients(self._mu, values))

    def parts(self, q, qd, tau):
        """(M (n, n), Pi_0 - h (n), A (n, 2W), gamma (2W), N0 (S), N1 (S, n))."""
        n, W, S = self.n, len(self.wheels), len(self.supports)
        flat = np.array(self._parts(*q, *qd, *tau, *self.values, self.sign_smoothing),
                        dtype=float)
        out, at = [], 0
        G, K = 3 * (1 + len(self.layout.hitches)), S + len(self.layout.hitches)
        for shape in ((n, n), (n,), (n, 2 * W), (2 * W,), (G,), (G, n), (K, 2)):
            size = math.prod(shape)
            out.append(flat[at:at + size].reshape(shape))
            at += size
        M, rhs, A, gamma, T0, T1, P = out
        N = solve_balance(self.layout, P, np.column_stack([T0, T1]))
        N0, N1 = N[:, 0], N[:, 1:]
        return M, rhs, A, gamma, N0, N1


def full_model(model, values: dict[str, float], sign_smoothing: float = 1e-4) -> FullModel:
    """The model's full-coordinate equations, at the parameters ``values`` (a dict with at
    least the model's parameters)."""
    system, c = model.system, model.system.coords
    contacts = tuple(s.name for s in system.contacts)
    if not contacts:
        raise AppellError(f"{model.name}: no rolling contacts, so no wheel slip")
    if len(model.friction) != 2 * len(contacts):
        raise AppellError(f"{model.name}: wheel slip needs two friction forces per contact")
    names = tuple(model.parameters)
    symbols = [model.parameters[n].symbol for n in names]
    support_of = {s.contact: i for i, s in enumerate(system.supports) if s.contact}
    A = model.Pi_friction.jacobian(model.friction)
    qd = sp.Matrix(c.qd)
    gamma = (A.T * qd).jacobian(c.q) * qd       # d/dt (A^T q-dot) = A^T q-ddot + gamma
    # the loads do not depend on where the robot is: taken at x = y = 0, so that no
    # position's size costs digits (a Jacobian's finite difference may try 1e15 m)
    here = {s: 0 for s in c.q if s.name in system.pose[:2]}
    terms = load_transfer_terms(system).xreplace(here)
    points = contact_points(system).xreplace(here)
    blocks = [model.M_q, model.Pi.xreplace({T: 0 for T in model.friction}) - model.h_q, A,
              gamma, terms.xreplace({a: 0 for a in c.qdd}), terms.jacobian(c.qdd), points]
    exprs = [sp.sympify(e).replace(sp.sign, lambda x: _SmoothSign(x, _SPEED))
             for b in blocks for e in b]
    args = [*c.q, *c.qd, *model.inputs, *symbols, _SPEED]
    fn = sp.lambdify(args, exprs, modules=[{"_SmoothSign": _smooth_sign}, "math"], cse=True)
    mu = [sp.sympify(s.friction_coefficient) if s.friction_coefficient is not None else sp.oo
          for s in system.supports if s.contact]
    mu_fn = sp.lambdify(symbols, mu, modules="math")
    A_fn = sp.lambdify([*c.q, *symbols], list(A), modules="math", cse=True)
    vector = np.array([float(values[n]) for n in names])
    return FullModel(
        n=len(c.q), wheels=contacts, supports=tuple(s.name for s in system.supports),
        wheel_support=np.array([support_of[w] for w in contacts]), layout=Layout.of(system),
        coordinates=tuple(s.name for s in c.q), inputs=tuple(s.name for s in model.inputs),
        parameter_names=names, values=vector, sign_smoothing=float(sign_smoothing),
        mu=_friction_coefficients(mu_fn, vector), _parts=fn, _mu=mu_fn, _A=A_fn)


def _friction_coefficients(fn, values) -> np.ndarray:
    return np.array(fn(*values), dtype=float).reshape(-1)


@dataclass
class ContactState:
    """What the contacts do at one state, in one combination of modes."""
    qdd: np.ndarray            # (n,)
    force: np.ndarray          # (W, 2) friction force, (rolling, lateral) directions, N
    normal: np.ndarray         # (S,) normal loads, N
    slip: np.ndarray           # (W, 2) slip velocity of each contact point, m/s
    use: np.ndarray            # (W,) |force| / (mu N): 1 on the cone
    least_use: float           # the rolling wheels' largest use, at the least-use split
    brake: np.ndarray          # (held,) the brakes' holding generalized forces


def contact_state(fm: FullModel, q, qd, tau, modes, held=(), parts=None) -> ContactState:
    """Accelerations, friction forces and normal loads with the wheels in ``modes``
    (ROLLING or SLIDING) and the coordinates ``held`` (indices) braked; ``parts``: fm.parts
    at this state, if already evaluated."""
    M, rhs, A, gamma, N0, N1 = parts or fm.parts(q, qd, tau)
    n, W = fm.n, len(fm.wheels)
    slip = (A.T @ qd).reshape(W, 2)
    rolling = [j for w in range(W) if modes[w] == ROLLING for j in (2 * w, 2 * w + 1)]
    C = np.hstack([A[:, rolling], np.eye(n)[:, list(held)]])
    c_bias = np.concatenate([gamma[rolling], np.zeros(len(held))])
    sliding = [w for w in range(W) if modes[w] == SLIDING]
    unit = {w: -slip[w] / max(np.linalg.norm(slip[w]), V_SLIP) for w in sliding}
    for _ in range(2):          # a second pass only if a sliding wheel lifted off
        K, b = M.copy(), rhs.copy()
        for w in sliding:
            col = fm.mu[w] * (A[:, 2 * w:2 * w + 2] @ unit[w])
            s = fm.wheel_support[w]
            K -= np.outer(col, N1[s])
            b += col * N0[s]
        r = C.shape[1]
        kkt = np.zeros((n + r, n + r))
        kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = K, -C, C.T
        rhs_k = np.concatenate([b, -c_bias])
        # redundant rows (an axle's two lateral constraints) need the least-squares solve
        z = np.linalg.solve(kkt, rhs_k) if not r else \
            np.linalg.lstsq(kkt, rhs_k, rcond=1e-12)[0]
        qdd = z[:n]
        normal = N0 + N1 @ qdd
        lifted = [w for w in sliding if normal[fm.wheel_support[w]] < 0]
        if not lifted:
            break
        sliding = [w for w in sliding if w not in lifted]
    force = np.zeros((W, 2))
    for w in sliding:
        force[w] = fm.mu[w] * normal[fm.wheel_support[w]] * unit[w]
    brake = z[n + len(rolling):]
    Nw = normal[fm.wheel_support]
    capacity = fm.mu * np.maximum(Nw, 0.0)
    least = 0.0
    if rolling:
        b = M @ qdd - rhs - A @ force.reshape(-1) - np.eye(n)[:, list(held)] @ brake
        lam, least = least_use_split(A[:, rolling], b, capacity[[j // 2 for j in rolling[::2]]])
        force.reshape(-1)[rolling] = lam
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(capacity > 0, np.linalg.norm(force, axis=1) / capacity,
                       np.where(np.linalg.norm(force, axis=1) > 0, np.inf, 0.0))
    return ContactState(qdd, force, normal, slip, use, float(least), brake)


def least_use_split(A_R, b, capacity) -> tuple[np.ndarray, float]:
    """The rolling wheels' forces lambda (2 per wheel) with A_R lambda = b that minimize the
    largest use max_w |lambda_w| / capacity_w, and that use.

    The solutions are lambda_p + t z over A_R's null space; with a one-dimensional null
    space (a differential drive's axle) the minimum of this convex, piecewise function
    of t is at a wheel's own minimum or where two wheels' uses are equal (a quadratic),
    so it is found exactly among those candidates (:func:`least_use_along`); a larger
    null space falls back to the minimum-norm split."""
    U, sv, Vt = np.linalg.svd(A_R)
    rank = int(np.sum(sv > 1e-10 * max(sv.max(initial=0.0), 1e-300)))
    lam_p = Vt[:rank].T @ ((U[:, :rank].T @ b) / sv[:rank])
    pairs = lam_p.reshape(-1, 2)
    cap = np.where(capacity > 0, capacity, 1e-300)
    if Vt.shape[0] - rank != 1:
        return lam_p, float(np.max(np.linalg.norm(pairs, axis=1) / cap))
    z = Vt[rank]
    t, use = least_use_along(pairs, z.reshape(-1, 2), cap)
    return lam_p + t * z, use


def least_use_along(pairs, z, cap) -> tuple[float, float]:
    """(t, use): the t minimizing max_w |pairs_w + t z_w| / cap_w, exactly (the minimum of
    this convex, piecewise function is at one wheel's own minimum or where two wheels'
    uses are equal: a quadratic), and that use.  In plain floats: a robot has a few
    wheels, and the emulator asks this every sweep of every sliding tick."""
    P, Z, caps = np.asarray(pairs, float).tolist(), np.asarray(z, float).tolist(), \
        np.asarray(cap, float).tolist()
    aa = [p0 * p0 + p1 * p1 for p0, p1 in P]
    ab = [p0 * z0 + p1 * z1 for (p0, p1), (z0, z1) in zip(P, Z)]
    bb = [z0 * z0 + z1 * z1 for z0, z1 in Z]
    c2 = [c * c for c in caps]
    candidates = [0.0] + [-ab[i] / bb[i] for i in range(len(Z)) if bb[i] > 1e-300]
    for i, j in combinations(range(len(Z)), 2):
        candidates += _real_roots(bb[i] * c2[j] - bb[j] * c2[i],
                                  2 * (ab[i] * c2[j] - ab[j] * c2[i]),
                                  aa[i] * c2[j] - aa[j] * c2[i])

    def worst(t):
        return max(math.hypot(p0 + t * z0, p1 + t * z1) / c
                   for (p0, p1), (z0, z1), c in zip(P, Z, caps))
    t = min(candidates, key=worst)
    return t, worst(t)


def _real_roots(a: float, b: float, c: float) -> list[float]:
    """The real roots of a t^2 + b t + c (a linear or constant one's, where a or b is 0),
    as np.roots finds them: the quadratic formula in its cancellation-free form."""
    a, b, c = float(a), float(b), float(c)
    if a == 0.0:
        return [-c / b] if b != 0.0 else []
    disc = b * b - 4 * a * c
    if disc < 0:
        # np.roots keeps a double root whose imaginary part is rounding (< 1e-12)
        return [-b / (2 * a)] if math.sqrt(-disc) / (2 * abs(a)) < 1e-12 else []
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    return [q / a, c / q] if q != 0.0 else [0.0, 0.0]


def project(fm: FullModel, q, qd, tau, modes, held=()) -> tuple[np.ndarray, float]:
    """q-dot moved in M_q's metric onto the rolling wheels' (and brakes') constraints, and
    the kinetic energy that takes (the impulse of a re-stick)."""
    M, _, A, _, _, _ = fm.parts(q, qd, tau)
    rolling = [j for w in range(len(modes)) if modes[w] == ROLLING for j in (2 * w, 2 * w + 1)]
    C = np.hstack([A[:, rolling], np.eye(fm.n)[:, list(held)]])
    if not C.shape[1]:
        return qd.copy(), 0.0
    Minv_C = np.linalg.solve(M, C)
    lam = np.linalg.lstsq(C.T @ Minv_C, C.T @ qd, rcond=1e-12)[0]
    new = qd - Minv_C @ lam
    return new, float(0.5 * qd @ M @ qd - 0.5 * new @ M @ new)


def saturated(state: ContactState, modes, tol: float = 1e-6) -> list[int]:
    """The rolling wheels at the largest use (those that slide when it reaches 1)."""
    return [w for w in range(len(modes)) if modes[w] == ROLLING
            and state.use[w] >= state.least_use * (1 - tol)]


def restick(fm: FullModel, q, qd, tau, modes, tried, held=()):
    """Let the sliding wheels ``tried`` (slip speed at most V_SLIP) roll again, together if
    they can (their constraints couple through M_q): q-dot projected onto the
    constraints, kept if the least use of the rolling wheels then stays within 1; else
    the wheel used most keeps sliding and the rest are tried again.

    Returns (modes, q-dot, the kinetic energy the projection took, the wheels rolled)."""
    tried = list(tried)
    while tried:
        trial = np.array(modes).copy()
        trial[tried] = ROLLING
        new, lost = project(fm, q, qd, tau, trial, held)
        after = contact_state(fm, q, new, tau, trial, held)
        if after.least_use <= 1.0:
            return trial, new, lost, tried
        tried.remove(max(tried, key=lambda w: after.use[w]))
    return np.array(modes).copy(), qd, 0.0, []
