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

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import AppellError
from .moreau import Step, moreau_step
from .slip_model import (ROLLING, SLIDING, V_SLIP, ContactState, FullModel, contact_state,
                         full_model, least_use_split, project, restick, saturated)

__all__ = [   # the run's own names, and the model's and the step's from their first home
    "ROLLING", "SLIDING", "V_SLIP", "ContactState", "FullModel", "HybridRun", "MAX_SWITCHES",
    "SLIDING_METHOD", "SlipInterval", "Step", "contact_state", "full_model", "least_use_split",
    "moreau_step", "project", "restick", "saturated", "simulate_wheel_slip"]

MAX_SWITCHES = 10_000
#: The integrator while a wheel slides (stiff: an implicit one).
SLIDING_METHOD = "Radau"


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
                        fm: FullModel | None = None, progress=None) -> HybridRun:
    """Simulate from (q0, q-dot0) with wheel slip; ``torques`` as :func:`simulate` takes
    them (constants, f(t), a controller f(t, q, u) of the independent speeds u, or a CSV).

    While every wheel rolls (and nothing is braked) the reduced Maggi model ``compiled``
    (native code, DOP853) is integrated, with the friction forces recovered at each step
    for the switching test; while a wheel slides, the equations in all coordinates
    (Radau).  A q-dot0 off the rolling constraints starts those wheels sliding (e.g. a
    robot whose wheels lock at speed: q-dot0 with the wheel angles' speeds zero, and
    ``brakes`` them).  ``progress``, when given, is told the time t of every evaluation.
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
        if progress is not None:
            progress(t)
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
