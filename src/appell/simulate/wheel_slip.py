"""Wheel slip: each wheel rolls while its friction force stays inside its friction cone and
slides with Coulomb friction when the force would leave it -- a hybrid system.

In all coordinates (eqs. 11, 14), with the rolling wheels' constraints A_R^T q-dot = 0
(A = dPi/dlambda, the friction forces' generalized-force columns: J = A^T), the motion
solves

    M_q q-ddot + h_q = Pi_0(q, q-dot, tau) + A_R lambda_R + A_S f_S,
    A_R^T q-ddot + gamma_R = 0,            gamma = d(A^T)/dt q-dot,

where f_S are the sliding wheels' friction forces, -mu N v / |v| against their slip
velocity v = A_S^T q-dot (each wheel's rolling and lateral components).  The normal
loads N are linear in q-ddot (Newton-Euler with load transfer,
:mod:`appell.contact.loads`), so one linear solve gives q-ddot, lambda_R and N together.
While every wheel rolls these are the reduced Maggi model's equations (a test compares
them); a sliding wheel's two constraints are released, giving two more degrees of freedom.

Which rolling forces: where A_R has a null space (a differential drive's two lateral
forces act along one line, the axle, and only their sum is fixed) the split is the one
that uses the friction least, min over the split of max_w |lambda_w| / (mu_w N_w): the
wheels roll as long as some split keeps every one inside its cone.

State machine of each wheel (the switches are events of the adaptive integrator):

    ROLLING --the least use reaches 1----------> SLIDING, for the wheels at that use
                                                 (both wheels of an axle at once when the
                                                 lateral force is what saturates)
    SLIDING --|v| <= V_SLIP and rolling again--> ROLLING (q-dot projected onto the
              would need a force in the cone      constraints)

Below the slip speed V_SLIP (1e-5 m/s) a sliding wheel's force is -mu N v / V_SLIP, so the
friction force is continuous in the state and a wheel that starts to slide from v = 0
finds its own direction (the slip grows against the force, as Coulomb's law wants);
above it the force is exactly -mu N v / |v|.

Impact-free switches: ROLLING -> SLIDING keeps q-dot, and the force is continuous (the
least use is 1, the slip 0).  SLIDING -> ROLLING projects q-dot onto the constraints in
M_q's metric: an impulse taking the kinetic energy of a slip speed below V_SLIP (about
1e-10 J for these robots), which the run reports (``impulse_energy``).  The wheels'
rolling resistance N f sign(w) is smoothed here (tanh(w / s), s = ``sign_smoothing``),
because a braked wheel's spin may cross zero while it slides.  The sliding phases are
stiff (the force turns fast with the slip direction at small slip), so the integrator is
an implicit one (Radau).

``brakes`` name coordinates (wheel angles) held at their speed by a brake strong enough
to hold them: their q-ddot = 0 rows join the constraints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from ..contact.loads import Layout, contact_points, load_transfer_terms, solve_balance
from ..errors import AppellError

ROLLING, SLIDING = 0, 1
#: Slip speed (m/s) below which a sliding wheel's force is viscous and it may roll again.
V_SLIP = 1e-5
MAX_SWITCHES = 10_000
#: The integrator while a wheel slides (stiff: an implicit one).
SLIDING_METHOD = "Radau"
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


@dataclass
class SlipInterval:
    """One stretch of time a wheel slid."""
    wheel: str
    start: float
    end: float
    peak_slip: float           # m/s, the largest slip speed seen at the samples
    open: bool = False         # still sliding when the run ended


@dataclass
class HybridRun:
    t: np.ndarray              # (N,)
    q: np.ndarray              # (N, n)
    qd: np.ndarray             # (N, n)
    tau: np.ndarray            # (N, k)
    modes: np.ndarray          # (N, W) ROLLING / SLIDING
    force: np.ndarray          # (N, W, 2)
    normal: np.ndarray         # (N, S)
    slip: np.ndarray           # (N, W, 2)
    wheels: tuple[str, ...]
    supports: tuple[str, ...]
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    intervals: list = field(default_factory=list)    # SlipInterval, in order of start
    switches: int = 0
    impulse_energy: float = 0.0                       # J taken by the re-stick projections
    evaluations: int = 0

    @property
    def columns(self) -> list[str]:
        """t, every coordinate and its speed, the inputs, and per wheel its mode (1 sliding),
        slip velocity (rolling and lateral, m/s), friction forces T, T0 and normal load."""
        per_wheel = [f"{k}_{w}" for w in self.wheels
                     for k in ("sliding", "slip", "slip0", "T", "T0", "N")]
        return ["t", *self.coordinates, *[f"{c}_dot" for c in self.coordinates],
                *self.inputs, *per_wheel]

    def table(self) -> np.ndarray:
        wheel_normal = self.normal[:, [self.supports.index(w) for w in self.wheels]]
        per_wheel = [col for j in range(len(self.wheels)) for col in (
            self.modes[:, j], self.slip[:, j, 0], self.slip[:, j, 1], self.force[:, j, 0],
            self.force[:, j, 1], wheel_normal[:, j])]
        return np.column_stack([self.t, self.q, self.qd, self.tau, *per_wheel])


def simulate_wheel_slip(model, compiled, q0, qd0, torques, duration: float, *,
                        dt: float = 0.01, rtol: float = 1e-9, atol: float = 1e-11,
                        sign_smoothing: float = 1e-4, brakes=(),
                        fm: FullModel | None = None) -> HybridRun:
    """Simulate from (q0, q-dot0) with wheel slip; ``torques`` as :func:`simulate` takes
    them (constants, f(t), a controller f(t, q, u) of the independent speeds u, or a CSV).

    While every wheel rolls (and nothing is braked) the reduced Maggi model ``compiled``
    (native code, DOP853) is integrated, with the friction forces recovered at each step
    for the switching test; while a wheel slides, the equations in all coordinates
    (Radau).  A q-dot0 off the rolling constraints starts those wheels sliding (e.g. a
    robot whose wheels lock at speed: q-dot0 with the wheel angles' speeds zero, and
    ``brakes`` them).
    """
    from .run import torque_input
    values = compiled.parameters
    fm = fm or full_model(model, values, sign_smoothing)
    reduced = compiled.with_parameters(sign_smoothing_speed=fm.sign_smoothing) \
        if "sign_smoothing_speed" in values else compiled
    c = model.system.coords
    n, W, k = fm.n, len(fm.wheels), len(fm.inputs)
    names = list(fm.coordinates)
    unknown = sorted(set(brakes) - set(names))
    if unknown:
        raise AppellError(f"brakes: {', '.join(unknown)} not coordinates of {model.name} "
                          f"({', '.join(names)})")
    held = tuple(names.index(b) for b in brakes)
    u_index = [c.qd.index(s) for s in model.u]
    pose_xy = [names.index(p) for p in model.system.pose[:2] if p in names]
    tau_of = torque_input(torques, fm.inputs)
    x = np.concatenate([np.asarray(q0, float).reshape(n), np.asarray(qd0, float).reshape(n)])
    if not np.all(np.isfinite(x)):
        raise AppellError("the initial state is not finite")
    _check_finite(0.0, x)
    if not (dt > 0 and 0 < duration <= 1e7 * dt):
        raise AppellError(f"duration {duration} s and dt {dt} s: need dt > 0 and "
                          "0 < duration <= 1e7 dt")
    steps = int(round(duration / dt))
    t_grid = np.linspace(0.0, steps * dt, steps + 1)
    run = HybridRun(*(np.empty(0),) * 8, wheels=fm.wheels, supports=fm.supports,
                    coordinates=fm.coordinates, inputs=fm.inputs)

    def tau_at(t, y):
        return np.asarray(tau_of(t, y[:n], y[n:][u_index]), float).reshape(k)

    cache, trials = {}, {}

    def evaluate(t, y, modes):
        """The contacts at (t, y) with the wheels in ``modes``."""
        key = (t, y.tobytes(), modes.tobytes())
        if key not in cache:
            cache.clear()
            trials.clear()
            run.evaluations += 1
            q, qd, tau = y[:n], y[n:], tau_at(t, y)
            _check_finite(t, y, tau)
            with np.errstate(all="ignore"):
                parts = fm.parts(q, qd, tau)
                state = contact_state(fm, q, qd, tau, modes, held, parts)
            _check_finite(t, state.qdd)
            cache[key] = state, parts, tau
        return cache[key][0]

    def rolled(t, y, modes, w):
        """The least use if sliding wheel w rolled at (t, y) (for its switching function)."""
        evaluate(t, y, modes)
        if w not in trials:
            _, parts, tau = next(iter(cache.values()))
            trial = modes.copy()
            trial[w] = ROLLING
            trials[w] = contact_state(fm, y[:n], y[n:], tau, trial, held, parts).least_use
        return trials[w]

    modes = np.full(W, ROLLING)
    started = np.full(W, np.nan)
    slip0 = np.linalg.norm((fm.columns(x[:n]).T @ x[n:]).reshape(W, 2), axis=1)
    modes[slip0 > V_SLIP] = SLIDING            # already sliding at the start
    _release(lambda m: evaluate(0.0, x, m), modes, started, 0.0, saturate=False)
    started[modes == SLIDING] = 0.0
    ts, xs, ms = [0.0], [x.copy()], [modes.copy()]
    t0 = 0.0
    while t0 < t_grid[-1]:
        now = modes.copy()
        wanted = t_grid[t_grid > t0]
        if np.all(now == ROLLING) and not held:
            sol, ys = _roll(reduced, fm, model, x, t0, t_grid[-1], wanted, tau_at, evaluate,
                            now, rtol, atol)
            events = [None]
        else:
            events = _events(now, lambda t, y: evaluate(t, y, now),
                             lambda t, y, w: rolled(t, y, now, w))

            def rhs(t, y, now=now):
                return np.concatenate([y[n:], evaluate(t, y, now).qdd])
            sol = solve_ivp(rhs, (t0, t_grid[-1]), x, method=SLIDING_METHOD, t_eval=wanted,
                            rtol=rtol, atol=atol, events=events,
                            jac=_jacobian(rhs, fixed=pose_xy))
            ys = np.asarray(sol.y, float).reshape(2 * n, -1).T
        if sol.status == -1:
            raise AppellError(f"the wheel-slip integration stopped at t = {t0:.6g} s: "
                              f"{sol.message}")
        ts += list(sol.t)
        xs += list(ys)
        ms += [now.copy()] * len(sol.t)
        if sol.status != 1:
            break
        t_hit, which, x = min(((te[0], getattr(ev, "wheel", None), ye[0]) for te, ye, ev
                               in zip(sol.t_events, sol.y_events, events) if len(te)),
                              key=lambda h: h[0])
        x = np.array(x, dtype=float)
        if len(x) != 2 * n:                                # from the reduced state (q, u)
            x = np.concatenate([x[:n], reduced.qdot(x[:n], x[n:])])
        run.switches += 1
        if run.switches > MAX_SWITCHES:
            raise AppellError(f"the wheels switched between rolling and sliding "
                              f"{MAX_SWITCHES} times by t = {t_hit:.6g} s")
        state = evaluate(t_hit, x, modes)
        if which is None:                                  # the rolling wheels saturate
            _release(lambda m: evaluate(t_hit, x, m), modes, started, t_hit)
        else:                                              # slow sliding wheels roll again
            slow = np.linalg.norm(state.slip, axis=1) <= 2 * V_SLIP
            tried = [w for w in range(W) if modes[w] == SLIDING and (w == which or slow[w])]
            modes, qd, lost, back = restick(fm, x[:n], x[n:], tau_at(t_hit, x), modes,
                                            tried, held)
            x = np.concatenate([x[:n], qd])
            _release(lambda m: evaluate(t_hit, x, m), modes, started, t_hit, saturate=False)
            run.impulse_energy += lost
            run.intervals += [SlipInterval(fm.wheels[w], float(started[w]), t_hit, 0.0)
                              for w in back]
        if len(sol.t) and sol.t[-1] == t_hit:
            xs[-1], ms[-1] = x.copy(), modes.copy()
        t0 = t_hit
    run.intervals += [SlipInterval(fm.wheels[w], float(started[w]), float(ts[-1]), 0.0,
                                   open=True) for w in np.flatnonzero(modes == SLIDING)]
    _record(run, fm, t_grid, ts, xs, ms, tau_at, held)
    return run


def _roll(reduced, fm, model, x, t0, t_end, wanted, tau_at, evaluate, modes, rtol, atol):
    """Every wheel rolls: the reduced model in (q, u) from the full state x, with the
    rolling wheels' least use as the switching function.  Returns the solution and its
    samples as full states (q, q-dot)."""
    n = fm.n
    u_index = [model.system.coords.qd.index(s) for s in model.u]

    def full(y):
        return np.concatenate([y[:n], reduced.qdot(y[:n], y[n:])])

    def rhs(t, y):
        tau = tau_at(t, full(y))
        _check_finite(t, y, tau)
        qdot, udot = reduced.forward_dynamics(y[:n], y[n:], tau)
        _check_finite(t, udot)
        return np.concatenate([qdot, udot])

    def saturate(t, y):
        return 1.0 - min(evaluate(t, full(y), modes).least_use, 10.0)
    saturate.terminal, saturate.direction = True, -1
    y0 = np.concatenate([x[:n], x[n:][u_index]])
    sol = solve_ivp(rhs, (t0, t_end), y0, method="DOP853", t_eval=wanted, rtol=rtol,
                    atol=atol, events=[saturate])
    ys = np.asarray(sol.y, float).reshape(len(y0), -1).T
    return sol, np.array([full(y) for y in ys]).reshape(len(ys), 2 * n)


def _check_finite(t: float, *arrays) -> None:
    """A state, input or acceleration that is not finite or beyond DIVERGED stops the
    run with the time (not a traceback from deep in the linear algebra)."""
    from .errors import DIVERGED, SimulationError
    for a in arrays:
        if not np.all(np.isfinite(a)) or np.max(np.abs(a), initial=0.0) > DIVERGED:
            raise SimulationError(f"the wheel-slip run diverged at t = {t:.6g} s: a state, "
                                  "torque or acceleration is not finite or beyond 1e9 (the "
                                  "torques or speeds are beyond what the model can take)")


def _release(state_in, modes, started, t: float, saturate: bool = True) -> None:
    """Let the rolling wheels at the largest use slide, and again while the rest would
    still need more than their cones (a wheel that slides moves its load onto the
    others); ``saturate``: the least use is at 1 already (an event), so slide once even
    if rounding leaves it a hair below."""
    while np.any(modes == ROLLING):
        state = state_in(modes)
        if state.least_use <= 1.0 and not saturate:
            return
        slide = saturated(state, modes)
        modes[slide], started[slide] = SLIDING, t
        saturate = False


def _jacobian(rhs, fixed=()):
    """Forward differences with steps sqrt(eps) max(1, |y_i|): SciPy's own estimate grows
    the step of a column the right-hand side does not depend on without bound.  The
    columns ``fixed`` (where the robot is: x, y) are zero, the motion being the same
    everywhere on the ground."""
    def jac(t, y):
        f0 = rhs(t, y)
        out = np.zeros((len(y), len(y)))
        for i in range(len(y)):
            if i in fixed:
                continue
            h = 1.5e-8 * max(1.0, abs(y[i]))
            z = y.copy()
            z[i] += h
            out[:, i] = (rhs(t, z) - f0) / h
        return out
    return jac


def _events(modes, evaluate, rolled):
    """One switching function for the rolling wheels together (their least use reaches 1)
    and one per sliding wheel (its slip is at most V_SLIP and it could roll)."""
    out = []
    if np.any(modes == ROLLING):
        def saturate(t, y):
            return 1.0 - min(evaluate(t, y).least_use, 10.0)
        saturate.wheel = None
        out.append(saturate)
    for w in np.flatnonzero(modes == SLIDING):
        def roll(t, y, w=int(w)):
            slip = np.linalg.norm(evaluate(t, y).slip[w]) / V_SLIP - 1.0
            return slip if slip > 0 else max(slip, min(rolled(t, y, w), 10.0) - 1.0)
        roll.wheel = int(w)
        out.append(roll)
    for g in out:
        g.terminal, g.direction = True, -1
    return out


def _record(run, fm, t_grid, ts, xs, ms, tau_at, held):
    """The samples at the grid times (the last one where a switch fell on one) and what
    the contacts did there."""
    n, W = fm.n, len(fm.wheels)
    T, X, MS = np.array(ts), np.array(xs), np.array(ms)
    keep = np.isin(T, t_grid)
    keep[0] = True
    T, X, MS = T[keep], X[keep], MS[keep]
    last = np.r_[T[1:] != T[:-1], True]
    T, X, MS = T[last], X[last], MS[last]
    taus = np.array([tau_at(t, y) for t, y in zip(T, X)]).reshape(len(T), -1)
    states = [contact_state(fm, y[:n], y[n:], tau, md, held) for y, tau, md in zip(X, taus, MS)]
    run.t, run.q, run.qd, run.tau, run.modes = T, X[:, :n], X[:, n:], taus, MS
    run.force = np.array([s.force for s in states]).reshape(len(T), W, 2)
    run.normal = np.array([s.normal for s in states]).reshape(len(T), -1)
    run.slip = np.array([s.slip for s in states]).reshape(len(T), W, 2)
    speed = np.linalg.norm(run.slip, axis=2)
    for iv in run.intervals:
        inside = (T >= iv.start) & (T <= iv.end)
        iv.peak_slip = float(speed[inside, fm.wheels.index(iv.wheel)].max(initial=0.0))
    run.intervals.sort(key=lambda i: (i.start, i.wheel))
