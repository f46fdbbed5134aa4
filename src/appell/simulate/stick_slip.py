"""Dry friction handled exactly: each term of F = F0 + G sign(s) sticks or slides.

A term j (a wheel's rolling resistance N f sign(w), :mod:`appell.symbolic.coulomb`)
is in one of three modes, as Modelica's stuck/sliding friction elements are:

    +1 / -1  sliding forward / backward: its sign is that constant,
     0       stuck: s_j = A_j u = 0 held by sigma_j G_j, sigma_j in [-1, 1] an unknown
             solved with the accelerations (A_j u-dot + b_j = 0).

State machine (every switch is an event the integrator locates):

    sliding d  --  s_j crosses 0, or is     -->  stuck, if |sigma_j| <= 1 holds it there;
                   within REST_SPEED of it       else sliding sign(sigma_j)
    stuck      --  |sigma_j| reaches 1      -->  sliding sign(sigma_j) (break-away)
    at rest at the start                    -->  stuck unless |sigma_j| > 1

Terms held together are released one at a time, the one needing the most
(|sigma_j| largest) first.  A term sticks without an impulse (its slip speed is
already 0 at the event; the state is projected onto s_j = 0 in M's metric to
remove the integrator's last error), so no energy changes at a switch.  While
stuck, a slip speed that is one independent speed is exactly 0.0.
"""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import AppellError
from .errors import SimulationError
from .integrators import rk4_step

STUCK = 0
#: Past |sigma| = 1 by this much a stuck term breaks away when modes are decided (0: a
#: term at the edge stays held until its event finds |sigma| growing past 1).
HOLD_TOLERANCE = 0.0
#: A sliding term this slow (rad/s of its slip speed) is tried stuck: a wheel whose
#: speed a controller drives to zero without ever crossing it comes to rest (Karnopp).
REST_SPEED = 1e-9
#: Events this close in time (relative) are one switch.
SIMULTANEOUS = 1e-12
#: Switches one run may make before it is called chattering.
MAX_EVENTS = 100_000


def _unit_rows(A: np.ndarray) -> list[tuple[int, int]]:
    """(term, speed) where the slip speed is exactly that one independent speed."""
    out = []
    for j, row in enumerate(A):
        nz = np.flatnonzero(row)
        if len(nz) == 1 and row[nz[0]] == 1.0:
            out.append((j, int(nz[0])))
    return out


def _idle(compiled, q, u) -> np.ndarray:
    """Terms that can carry no force (N f = 0): they never hold, and slide at no cost."""
    return ~np.any(compiled.friction(q, u).G != 0, axis=0)


def accelerations(compiled, q, u, tau, modes):
    """(q-dot, u-dot, sigma): the motion with the terms in ``modes`` (stuck ones held);
    :meth:`~appell.numeric.CompiledModel.forward_dynamics_modes`, in C where it can."""
    return compiled.forward_dynamics_modes(q, u, np.asarray(tau, dtype=float), modes)


def accelerations_numpy(compiled, q, u, tau, modes):
    """:func:`accelerations` on the model's parts, in NumPy: solve
    [M G_S; A_S 0] [u-dot; sigma_S] = [Q - h0 - G_sliding modes; -b_S] (least norm where
    stuck terms say the same)."""
    fr = compiled.friction(q, u)
    M = compiled.mass_matrix(q)
    rhs = compiled.inputs(q, tau) - fr.h0
    sliding = modes != STUCK
    rhs = rhs - fr.G[:, sliding] @ modes[sliding]
    stuck = np.flatnonzero(~sliding)
    qdot = compiled.qdot(q, u)
    if not stuck.size:
        return qdot, np.linalg.solve(M, rhs), np.zeros(len(modes))
    m = len(u)
    K = np.block([[M, fr.G[:, stuck]], [fr.A[stuck], np.zeros((len(stuck), len(stuck)))]])
    z, *_ = np.linalg.lstsq(K, np.concatenate([rhs, -fr.b[stuck]]), rcond=None)
    if not np.all(np.isfinite(z)):
        raise AppellError("the accelerations are not finite (a torque or state that is not)")
    udot, sigma = z[:m], z[m:]
    for j, k in _unit_rows(fr.A[stuck]):
        udot[k] = 0.0
    full = np.zeros(len(modes))
    full[stuck] = sigma
    return qdot, udot, full


def project(compiled, q, u, modes):
    """u moved (in M's metric) onto s_j = 0 for the stuck terms; exactly 0.0 where the
    slip speed is one independent speed."""
    stuck = np.flatnonzero(modes == STUCK)
    if not stuck.size:
        return u
    fr = compiled.friction(q, u)
    A = fr.A[stuck]
    Minv_At = np.linalg.solve(compiled.mass_matrix(q), A.T)
    lam, *_ = np.linalg.lstsq(A @ Minv_At, A @ u, rcond=None)
    u = u - Minv_At @ lam
    for _, k in _unit_rows(A):
        u[k] = 0.0
    return u


def decide(compiled, q, u, tau, modes, hold):
    """The modes after a switch: the terms in ``hold`` are tried stuck (the others keep
    their modes), then stuck terms that cannot be held are released one at a time."""
    modes = np.array(modes, dtype=int)
    idle = _idle(compiled, q, u)
    modes[hold & ~idle] = STUCK
    modes[idle & (modes == STUCK)] = 1
    for _ in range(len(modes)):
        _, _, sigma = accelerations(compiled, q, u, tau, modes)
        over = np.where(modes == STUCK, np.abs(sigma), 0.0)
        j = int(np.argmax(over)) if len(over) else 0
        if not len(over) or over[j] <= 1 + HOLD_TOLERANCE:
            break
        modes[j] = int(np.sign(sigma[j]))
    return modes


@contextmanager
def _diverged_at(t):
    """A singular or non-finite evaluation as the simulation's own error, with its time."""
    try:
        yield
    except (AppellError, np.linalg.LinAlgError) as exc:
        if isinstance(exc, SimulationError):
            raise
        raise SimulationError(f"the state diverged at t = {t:.6g} s ({exc}); check the "
                              "torques, the time step and the parameters") from None


class ModeMachine:
    """The stick-slip modes along one run, on a compiled model and a state layout
    x = (q, u, extra): ``inputs(t, x)`` gives tau, ``extra(t, x, qdot, tau)`` the
    derivatives of the extra states (or None)."""

    def __init__(self, compiled, inputs, extra=None):
        self.compiled, self.inputs, self.extra = compiled, inputs, extra
        self.n, self.m = compiled.n, compiled.m
        self.nc = compiled.layout.friction_terms
        self.events = 0
        self.intervals: list = []     # (term, mode, t_start, t_end) of each finished mode
        self._since: np.ndarray | None = None

    def split(self, x):
        return x[:self.n], x[self.n:self.n + self.m]

    def rhs(self, t, x, modes):
        q, u = self.split(x)
        tau = self.inputs(t, x)
        with _diverged_at(t):
            qdot, udot, _ = accelerations(self.compiled, q, u, tau, modes)
        out = [qdot, udot]
        if self.extra is not None:
            out.append(self.extra(t, x, qdot, tau))
        return np.concatenate(out)

    def sigma(self, t, x, modes):
        q, u = self.split(x)
        with _diverged_at(t):
            return accelerations(self.compiled, q, u, self.inputs(t, x), modes)[2]

    def along(self, t, X, modes):
        """(u-dot (N, m), the sign of each term (N, nc): its mode, sigma where stuck) at
        the samples of a run."""
        udot = np.empty((len(t), self.m))
        signs = np.asarray(modes, dtype=float).copy()
        for i, (ti, x, md) in enumerate(zip(t, X, modes)):
            q, u = self.split(x)
            _, udot[i], sigma = accelerations(self.compiled, q, u, self.inputs(ti, x), md)
            signs[i, md == STUCK] = sigma[md == STUCK]
        return udot, signs

    def start(self, t, x, modes=None, hold=None, released=None):
        """(x, modes) after deciding the modes at a switch at time t; at the start
        (``modes`` None) the terms at rest are tried stuck, the others slide their way.
        ``released``: terms breaking away here (never held again at this switch)."""
        q, u = self.split(x)
        if modes is None:
            s = self.compiled.friction(q, u).s
            modes, hold = np.sign(s).astype(int), s == 0.0
        hold = np.zeros(self.nc, bool) if hold is None else hold
        fresh = np.zeros(self.nc, bool) if released is None else np.array(released, bool)
        x = x.copy()
        for _ in range(self.nc + 1):
            before = np.array(modes)
            with _diverged_at(t):
                modes = decide(self.compiled, q, u, self.inputs(t, x), modes, hold)
            fresh |= ((before == STUCK) | hold) & (modes != STUCK)
            u = project(self.compiled, q, u, modes)
            x[self.n:self.n + self.m] = u
            # holding one wheel moves the others (M couples them): one that now stands
            # still or runs against its mode is tried stuck as well
            s = self.compiled.friction(q, u).s
            hold = (modes != STUCK) & (modes * s <= REST_SPEED) & ~fresh
            if not hold.any():
                break
        return x, modes

    def record(self, t, old, new):
        """Note the terms whose mode changed at time t (for :attr:`intervals`)."""
        if self._since is None:
            self._since = np.zeros(self.nc)
        for j in np.flatnonzero(np.asarray(new) != np.asarray(old)):
            self.intervals.append((int(j), int(old[j]), float(self._since[j]), float(t)))
            self._since[j] = t

    def finish(self, t, modes):
        """Close every term's last interval at the end of the run, time-ordered."""
        self.record(t, modes, np.full(self.nc, 99))
        self.intervals.sort(key=lambda i: (i[2], i[0]))

    def count(self, t):
        self.events += 1
        if self.events > MAX_EVENTS:
            raise AppellError(f"the dry friction switched {MAX_EVENTS} times by t = {t:.6g} s "
                              "(a wheel held at the edge of sticking); smooth it "
                              "(friction='smooth') or shorten the run")

    def event_functions(self, modes, x):
        """solve_ivp events: a sliding term's slip speed reaching 0, a stuck term's
        |sigma| reaching 1; each knows its term."""
        out = []
        idle = _idle(self.compiled, *self.split(x))
        for j, d in enumerate(modes):
            if idle[j]:
                continue
            if d != STUCK:
                f = (lambda j, d: lambda t, x: d * self.compiled.friction(*self.split(x)).s[j]
                     - REST_SPEED)(j, d)
            else:
                f = (lambda j: lambda t, x: 1.0 - abs(self.sigma(t, x, modes)[j]))(j)
            f.terminal, f.direction, f.term = True, -1, j
            out.append(f)
        return out


def integrate_adaptive(machine: ModeMachine, x0, t_eval, *, method, rtol, atol, check=None):
    """(t, X, modes at each sample): solve_ivp from switch to switch."""
    t_end = float(t_eval[-1])
    t0, x, modes = float(t_eval[0]), np.asarray(x0, float), None
    x, modes = machine.start(t0, x, modes)
    ts, xs, ms = [t0], [x.copy()], [modes.copy()]
    while t0 < t_end:
        events = machine.event_functions(modes, x)
        wanted = t_eval[(t_eval > t0) & (t_eval <= t_end)]

        def fun(t, y, modes=modes):
            if check is not None:
                check(t, y)
            return machine.rhs(t, y, modes)
        sol = solve_ivp(fun, (t0, t_end), x, method=method, t_eval=wanted, rtol=rtol,
                        atol=atol, events=events or None)
        if sol.status == -1:
            raise AppellError(f"the integrator stopped at t = {sol.t[-1] if len(sol.t) else t0:.6g}"
                              f" s: {sol.message}")
        ts += list(sol.t)
        xs += list(np.asarray(sol.y, dtype=float).reshape(len(x), -1).T)
        ms += [modes.copy()] * len(sol.t)
        if sol.status != 1:
            break
        hit = [(te[0], ev.term, ye[0]) for te, ye, ev in zip(sol.t_events, sol.y_events, events)
               if len(te)]
        t_hit, _, x_hit = min(hit, key=lambda h: h[0])
        machine.count(t_hit)
        old = modes.copy()
        hold = np.zeros(machine.nc, bool)
        sigma = machine.sigma(t_hit, x_hit, old)
        for th, term, _ in hit:
            if th - t_hit > SIMULTANEOUS * max(1.0, abs(t_hit)):
                continue
            if old[term] != STUCK:
                hold[term] = True       # its slip speed reached 0: try to hold it
            else:                       # |sigma| reached 1: break away
                modes[term] = int(np.sign(sigma[term]))
        x, modes = machine.start(t_hit, x_hit, modes, hold,
                                 released=(old == STUCK) & (modes != STUCK))
        machine.record(t_hit, old, modes)
        if len(sol.t) and sol.t[-1] == t_hit:       # a sample exactly at the switch
            xs[-1], ms[-1] = x.copy(), modes.copy()
        t0 = t_hit
    machine.finish(float(ts[-1]), ms[-1])
    keep = np.isin(np.array(ts), t_eval)
    keep[0] = True
    return np.array(ts)[keep], np.array(xs)[keep], np.array(ms)[keep]


def integrate_rk4(machine: ModeMachine, x0, t_end: float, h: float, *, check=None,
                  max_splits: int = 8, modes=None):
    """(t, X, modes): fixed steps of h; a sliding term whose slip speed changes sign
    within a step splits the step where the linear interpolation puts the zero, sticks
    (or turns) there and finishes the step; stuck terms break away at step ends."""
    steps = int(round(t_end / h))
    t = h * np.arange(steps + 1)
    if modes is None:                   # the run's start: decide from the state
        x, modes = machine.start(0.0, np.asarray(x0, float))
    else:                               # carrying on with known modes
        x, modes = np.array(x0, dtype=float), np.asarray(modes, dtype=int).copy()
    X, Ms = [x.copy()], [modes.copy()]
    c = machine.compiled
    slip = lambda y: c.friction(*machine.split(y)).s
    for i in range(steps):
        t0, left = t[i], h
        for _ in range(max_splits):
            f = lambda tt, y, modes=modes: machine.rhs(tt, y, modes)
            nxt = rk4_step(f, t0, x, left)
            s0, s1 = slip(x), slip(nxt)
            crossed = [(s0[j] / (s0[j] - s1[j]), j) for j in range(machine.nc)
                       if modes[j] != STUCK and modes[j] * s1[j] < 0]
            if not crossed:
                break
            theta, j = min(crossed)
            part = min(max(theta, 0.0), 1.0) * left
            x = rk4_step(f, t0, x, part) if part > 0 else x
            t0, left = t0 + part, left - part
            hold = np.zeros(machine.nc, bool)
            hold[j] = True
            machine.count(t0)
            old = modes
            x, modes = machine.start(t0, x, modes, hold)
            machine.record(t0, old, modes)
            if left <= 0:
                nxt = x
                break
        x = nxt
        old = modes
        resting = (modes != STUCK) & (np.abs(slip(x)) < REST_SPEED)
        if resting.any():
            machine.count(t[i + 1])
            x, modes = machine.start(t[i + 1], x, modes, resting)
            machine.record(t[i + 1], old, modes)
            old = modes
        x, modes = _break_away(machine, t[i + 1], x, modes)
        machine.record(t[i + 1], old, modes)
        if check is not None:
            check(t[i + 1], x)
        X.append(x.copy())
        Ms.append(modes.copy())
    machine.finish(t[-1], modes)
    return t, np.array(X), np.array(Ms)


def _break_away(machine, t, x, modes):
    stuck = modes == STUCK
    if not stuck.any():
        return x, modes
    sigma = machine.sigma(t, x, modes)
    if np.max(np.abs(sigma[stuck])) <= 1 + HOLD_TOLERANCE:
        return x, modes
    machine.count(t)
    return machine.start(t, x, modes)
