"""Inverse dynamics: the drive torques that produce a prescribed motion.

Two ways to prescribe it:

* wheel-angle trajectories (the independent coordinates q_M(t)): q-dot_M and
  q-ddot_M follow by differentiation, the rest of q from q-dot = D(q) q-dot_M;
* a planar path (x(t), y(t)) of the reference point, through the flat outputs
  of the differential drive: heading beta = atan2(y', x') and its rates
  (:func:`appell.paths.flat_outputs`) give the pose rate p-dot and acceleration
  p-ddot; the independent speeds solve D_p(q) q-dot_M = p-dot (D_p: the pose rows
  of D; a path the constraints forbid is an error), their rates
  D_p q-ddot_M = p-ddot - (D-dot q-dot_M)_p, and the remaining coordinates
  (wheel angles, castor swivels) are integrated from q-dot = D q-dot_M.
  A steering angle (a coordinate whose rate is an independent speed that moves the
  pose not at all, but on which D_p depends) is chosen sample by sample so that the
  path is feasible, continuing from the previous sample; its rates come from a
  quintic spline through those samples.

Then tau from M q-ddot_M + C q-dot_M + F = Q(tau) (eq. 17).  Results are
:class:`~appell.simulate.SimulationResult` rows (t, q, u, tau) with ``udot``.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import make_interp_spline
from scipy.optimize import least_squares

from ..errors import AppellError
from ..paths import MIN_SPEED, check_resolution, flat_outputs
from ..simulate.run import SimulationResult

FEASIBLE = 1e-8          # relative residual of D_p u = p-dot a feasible path keeps


def speed_matrix(compiled, q) -> np.ndarray:
    """D(q), n x m, column j = q-dot for the unit independent speed j."""
    return np.column_stack([compiled.qdot(q, e) for e in np.eye(compiled.m)])


def _pose_index(compiled) -> tuple[list[int], list[int]]:
    pose = compiled.pose_names
    if len(pose) != 3:
        raise AppellError(f"{compiled.name}: inverse dynamics from a planar path needs a "
                          "robot with a planar pose (x, y, heading)")
    names = compiled.coordinate_names
    idx = [names.index(n) for n in pose]
    return idx, [i for i in range(len(names)) if i not in idx]


def steering_coordinates(compiled, pose_idx) -> list[tuple[int, int]]:
    """(coordinate, speed) index pairs of the steering angles: coordinates whose rate is an
    independent speed with no part in the pose rate, and on which the pose rows of D depend."""
    names = compiled.coordinate_names
    q = np.random.default_rng(0).uniform(-1.0, 1.0, compiled.n)
    D = speed_matrix(compiled, q)
    out = []
    for j, speed in enumerate(compiled.speed_names):
        k = names.index(speed[:-len("_dot")]) if speed.endswith("_dot") and \
            speed[:-len("_dot")] in names else None
        if k is None or k in pose_idx or np.any(D[pose_idx, j] != 0):
            continue
        moved = q.copy()
        moved[k] += 0.5
        if not np.allclose(speed_matrix(compiled, moved)[pose_idx], D[pose_idx]):
            out.append((k, j))
    return out


def steering_for(compiled, q, pose_idx, steering, rate, guess) -> np.ndarray:
    """The steering angles, nearest ``guess`` (by least squares from it), at which some
    drive speeds give the pose rate ``rate`` at pose q[pose_idx]; at rest, ``guess``."""
    if np.linalg.norm(rate) <= MIN_SPEED:         # at rest every steering is feasible
        return np.asarray(guess, dtype=float)
    cols = [j for j in range(compiled.m) if j not in {s for _, s in steering}]
    idx = [k for k, _ in steering]
    q = np.array(q, dtype=float)

    def miss(angles):
        q[idx] = angles
        Dp = speed_matrix(compiled, q)[np.ix_(pose_idx, cols)]
        u, *_ = np.linalg.lstsq(Dp, rate, rcond=None)
        return Dp @ u - rate

    return least_squares(miss, guess, xtol=1e-15, ftol=1e-15, gtol=1e-15).x


def _steering_samples(compiled, flat, pose_idx, steering, q_start) -> np.ndarray:
    """Steering angles that make each sample's pose rate feasible, by continuation."""
    q = q_start.copy()
    guess = q_start[[k for k, _ in steering]]
    out = np.empty((len(flat.t), len(steering)))
    for i, (pose, rate) in enumerate(zip(flat.pose, flat.pose_rate)):
        q[pose_idx] = pose
        guess = out[i] = steering_for(compiled, q, pose_idx, steering, rate, guess)
    return out


def _speeds_for(compiled, q, pose_idx, pose_rate, t) -> np.ndarray:
    """u solving D_p(q) u = p-dot; an error where no u does (the path breaks a constraint)."""
    Dp = speed_matrix(compiled, q)[pose_idx]
    u, *_ = np.linalg.lstsq(Dp, pose_rate, rcond=None)
    miss = np.linalg.norm(Dp @ u - pose_rate)
    if miss > FEASIBLE * max(np.linalg.norm(pose_rate), MIN_SPEED):     # at rest: 1e-14
        raise AppellError(f"{compiled.name}: the path is not feasible at t = {t:.4g} s: no "
                          f"wheel speeds give pose rate {np.round(pose_rate, 6).tolist()} "
                          f"(mismatch {miss:.3g}); the rolling constraints forbid it")
    return u


def _torques(compiled, q, u, udot) -> np.ndarray:
    """The inputs along the motion: unique for as many inputs as speeds, the least-norm
    allocation for more (CompiledModel.inverse_dynamics)."""
    lay = compiled.layout
    if not (lay.square_inputs or (lay.affine_inputs and lay.k > lay.m)):
        raise AppellError(f"{compiled.name}: its inputs do not determine the generalized "
                          "forces, so no torques give this motion")
    return np.array([compiled.inverse_dynamics(a, b, c) for a, b, c in zip(q, u, udot)])


def _check_facing(compiled, path, pose_idx) -> None:
    """A path with a heading of its own asks the chassis to move in x, y and heading at
    once: only a holonomic base can (its pose rows of D have rank 3 everywhere)."""
    from ..paths.planar import Facing
    if not isinstance(path, Facing):
        return
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, compiled.n)
    if np.linalg.matrix_rank(speed_matrix(compiled, q)[pose_idx], tol=1e-9) < 3:
        raise _facing_refused(compiled.name)


def check_facing(spec, path) -> None:
    """The refusal of :func:`inverse_path` for a path with a heading of its own on a base
    that is not holonomic, from the robot file's wheels (its Campion degree of mobility,
    :func:`appell.robots.mobility.mobility`) before anything is derived."""
    from ..paths.planar import Facing
    from ..robots.mobility import mobility
    if isinstance(path, Facing) and mobility(spec).degree_of_mobility < 3:
        raise _facing_refused(spec.name)


def _facing_refused(name: str) -> AppellError:
    return AppellError(f"--facing needs a holonomic base (such as mecanum4 or kiwi3, on "
                       f"Swedish wheels): {name}'s wheels roll without sliding "
                       "sideways, so its heading follows the direction it drives in")


def _time_grid(duration: float, dt: float) -> np.ndarray:
    if not (duration > 0 and dt > 0):
        raise AppellError(f"duration and dt must be positive, got {duration:g} and {dt:g}")
    from ..options import steps_within
    steps = steps_within(duration, dt)
    return np.linspace(0.0, steps * dt, steps + 1)


def _result(compiled, t, q, u, udot) -> SimulationResult:
    tau = _torques(compiled, q, u, udot)
    return SimulationResult(t, q, u, tau, compiled.coordinate_names, compiled.speed_names,
                            compiled.input_names, udot=udot)


def inverse_path(compiled, path, duration: float | None = None, dt: float = 0.01,
                 initial: dict | None = None, check_sampling: bool = True) -> SimulationResult:
    """Torques that make the robot's reference point follow ``path`` (a PlanarPath).

    ``initial`` gives start values of the coordinates that are not the pose
    (wheel angles, castor swivels; default 0).  Samples every ``dt`` over
    ``duration`` (default: the path's own), which must follow the heading
    (:func:`appell.paths.check_resolution`, unless ``check_sampling`` is False).
    """
    pose_idx, rest_idx = _pose_index(compiled)
    _check_facing(compiled, path, pose_idx)
    t = _time_grid(path.duration if duration is None else duration, dt)
    flat = flat_outputs(path, t)
    if check_sampling:
        check_resolution(flat)
    names = compiled.coordinate_names
    initial = dict(initial or {})
    unknown = sorted(set(initial) - {names[i] for i in rest_idx})
    if unknown:
        raise AppellError(f"initial: {', '.join(unknown)} is not among the coordinates that "
                          f"the path leaves free ({', '.join(names[i] for i in rest_idx)})")
    steering = steering_coordinates(compiled, pose_idx)
    steer_idx, steer_speeds = [k for k, _ in steering], [j for _, j in steering]
    q_start = np.zeros(len(names))
    for i in rest_idx:
        q_start[i] = float(initial.get(names[i], 0.0))
    steer = None
    if steering:
        if len(t) < 6:
            raise AppellError(f"{compiled.name}: a steered robot's path needs at least 6 "
                              "samples (a longer duration or a smaller dt)")
        samples = _steering_samples(compiled, flat, pose_idx, steering, q_start)
        steer = make_interp_spline(t, samples, k=5)
        rest_idx = [i for i in rest_idx if i not in steer_idx]
    r0 = q_start[rest_idx]

    def assemble(pose, rest, ti):
        q = np.empty(len(names))
        q[pose_idx], q[rest_idx] = pose, rest
        if steer is not None:
            q[steer_idx] = steer(ti)
        return q

    def speeds(q, rate, ti):
        u = _speeds_for(compiled, q, pose_idx, rate, ti)
        if steer is not None:
            u[steer_speeds] = steer.derivative(1)(ti)
        return u

    def rest_rate(ti, rest):
        here = flat_outputs(path, [ti])            # the limits where the path rests
        q = assemble(here.pose[0], rest, ti)
        return compiled.qdot(q, speeds(q, here.pose_rate[0], ti))[rest_idx]

    if rest_idx:
        sol = solve_ivp(rest_rate, (t[0], t[-1]), r0, method="DOP853", t_eval=t,
                        rtol=1e-12, atol=1e-12)
        if not sol.success:
            raise AppellError(f"inverse dynamics: integrating the free coordinates failed: "
                              f"{sol.message}")
        rest = sol.y.T
    else:
        rest = np.zeros((len(t), 0))
    q = np.array([assemble(p, r, ti) for p, r, ti in zip(flat.pose, rest, t)])
    u = np.array([speeds(qi, pr, ti) for qi, pr, ti in zip(q, flat.pose_rate, t)])
    udot = np.empty_like(u)
    for i, (qi, ui) in enumerate(zip(q, u)):
        Dp = speed_matrix(compiled, qi)[pose_idx]
        bias = compiled.qddot(qi, ui, np.zeros(compiled.m))[pose_idx]     # D-dot u
        udot[i], *_ = np.linalg.lstsq(Dp, flat.pose_acceleration[i] - bias, rcond=None)
    if steer is not None:
        udot[:, steer_speeds] = steer.derivative(2)(t)
    return _result(compiled, t, q, u, udot)


def inverse_wheels(compiled, t, angles, q0=None) -> SimulationResult:
    """Torques for sampled trajectories of the independent coordinates (wheel angles).

    ``t`` (N,) increasing, ``angles`` (N, m) in the order of ``compiled.speed_names``
    (without ``_dot``); a quintic spline through them gives speeds and
    accelerations with continuous jerk.  ``q0``: the other coordinates at t[0]
    (default 0); they follow from q-dot = D q-dot_M.
    """
    t = np.asarray(t, dtype=float)
    angles = np.asarray(angles, dtype=float).reshape(len(t), -1)
    m, n = compiled.m, compiled.n
    if angles.shape[1] != m:
        raise AppellError(f"wheel trajectories: expected {m} columns "
                          f"({', '.join(compiled.speed_names)}), got {angles.shape[1]}")
    if len(t) < 6 or np.any(np.diff(t) <= 0):
        raise AppellError("wheel trajectories: need at least 6 samples with strictly "
                          "increasing t")
    spline = make_interp_spline(t, angles, k=5, bc_type=([(3, 0.0), (4, 0.0)],
                                                         [(3, 0.0), (4, 0.0)]))
    speed, accel = spline.derivative(1), spline.derivative(2)
    names = compiled.coordinate_names
    own = [names.index(s[:-4]) for s in compiled.speed_names]   # alpha1_dot -> alpha1
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float).reshape(n).copy()
    q0[own] = angles[0]
    sol = solve_ivp(lambda ti, q: compiled.qdot(q, speed(ti)), (t[0], t[-1]), q0,
                    method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
    if not sol.success:
        raise AppellError(f"inverse dynamics: integrating q-dot = D u failed: {sol.message}")
    q = sol.y.T
    q[:, own] = spline(t)
    return _result(compiled, t - t[0], q, speed(t), accel(t))
