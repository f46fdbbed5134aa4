"""Feasible references: a planar path, slowed down until the robot's limits hold.

A reference is the path's flat outputs sampled at the control instants with the
inverse dynamics along it (pose, wheel angles and speeds, accelerations and the
feed-forward torques).  The robot file's ``[limits]`` (speed, acceleration,
turn rate, wheel torque) are checked; a path that breaks them is slowed down
uniformly in time, t -> t / k, which divides speeds by k and accelerations by
k^2, until they hold, and the reference says so.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AppellError
from ..inverse import inverse_path
from ..options import MAX_CONTROL_STEPS, check_samples
from ..paths import check_resolution, flat_outputs
from ..paths.planar import PlanarPath

MAX_SLOWDOWN = 50.0


@dataclass(frozen=True)
class TimeScaled(PlanarPath):
    """The path r(t / k): the same curve, k times slower."""
    path: PlanarPath
    k: float

    @property
    def duration(self) -> float:
        return self.path.duration * self.k

    def derivatives(self, t) -> np.ndarray:
        d = self.path.derivatives(np.atleast_1d(np.asarray(t, dtype=float)) / self.k)
        return d / self.k ** np.arange(4)[:, None, None]

    def rest_ends(self) -> tuple:
        return tuple(end.slowed(self.k) for end in self.path.rest_ends())


@dataclass(frozen=True, eq=False)
class Reference:
    """The motion to track, sampled at the control instants t_i = i T."""
    path: PlanarPath
    period: float
    t: np.ndarray            # (N,)
    q: np.ndarray            # (N, n) reference coordinates (pose, wheel angles, ...)
    u: np.ndarray            # (N, m) reference independent speeds
    udot: np.ndarray         # (N, m)
    tau: np.ndarray          # (N, k) feed-forward torques of the nominal model
    v: np.ndarray            # (N,) forward speed
    omega: np.ndarray        # (N,) turn rate
    slowdown: float          # k >= 1 applied to respect the limits
    notes: tuple[str, ...]   # what was checked, in words


def limit_ratios(ref_v, ref_a, ref_omega, tau, limits: dict) -> dict[str, float]:
    """Peak value / limit for each limit given (1 or less: respected)."""
    peaks = {"max_speed": np.max(np.abs(ref_v)), "max_acceleration": np.max(np.abs(ref_a)),
             "max_turn_rate": np.max(np.abs(ref_omega)),
             "max_wheel_torque": np.max(np.abs(tau)) if tau.size else 0.0}
    return {k: float(peaks[k] / limits[k]) for k in peaks if k in limits}


#: The unit of each limit of a robot file's [limits], for messages.
LIMIT_UNITS = {"max_speed": "m/s", "max_acceleration": "m/s^2", "max_turn_rate": "rad/s",
               "max_wheel_torque": "N m"}


def _sample(compiled, path, period, duration):
    motion = inverse_path(compiled, path, duration=duration, dt=period, check_sampling=False)
    flat = flat_outputs(path, motion.t)
    return motion, flat


def feasible_reference(compiled, path: PlanarPath, limits: dict | None = None,
                       period: float = 0.01, duration: float | None = None) -> Reference:
    """The reference of ``path`` for ``compiled``, slowed down until ``limits`` hold.

    ``duration`` (of the unscaled path; default its own) grows by the slowdown.
    Raises AppellError when no slowdown helps (e.g. the rolling resistance
    alone needs more torque than the motors give).
    """
    limits = dict(limits or {})
    k = 1.0
    base = path.duration if duration is None else duration
    notes = []
    for _ in range(30):
        scaled = path if k == 1.0 else TimeScaled(path, k)
        check_samples(base * k / period + 1, f"the reference ({base * k:.4g} s at a period of "
                      f"{period:g} s)", "raise --period or shorten --duration", MAX_CONTROL_STEPS)
        motion, flat = _sample(compiled, scaled, period, base * k)
        ratios = limit_ratios(flat.v, flat.v_dot, flat.omega, motion.tau, limits)
        worst = max(ratios.values(), default=0.0)
        if worst <= 1.0 + 1e-9:
            break
        # speed and turn rate scale as 1/k, accelerations and (mostly) torques as 1/k^2
        need = max(ratios.get("max_speed", 0), ratios.get("max_turn_rate", 0),
                   np.sqrt(ratios.get("max_acceleration", 0)),
                   np.sqrt(ratios.get("max_wheel_torque", 0)), 1.0 + 1e-6)
        if k * need > MAX_SLOWDOWN:
            raise AppellError(f"the path cannot be made feasible for {compiled.name}: even "
                              f"{MAX_SLOWDOWN:g} times slower it breaks "
                              + ", ".join(f"{n} ({r:.2f} x the limit)" for n, r in ratios.items()
                                          if r > 1))
        first = ratios if k == 1.0 else None
        if first is not None:
            notes.append("the path breaks the robot's limits: " + ", ".join(
                f"{n} {r * limits[n]:.3g} > {limits[n]:g} {LIMIT_UNITS[n]}"
                for n, r in ratios.items() if r > 1))
        k *= need * 1.001
    else:
        raise AppellError(f"the path could not be made feasible for {compiled.name}")
    check_resolution(flat)              # the feasible path, sampled at the control period
    if k > 1.0:
        notes.append(f"slowed down {k:.3f} times (duration {base * k:.4g} s) so that every "
                     "limit holds")
    notes.append("limits: " + (", ".join(f"{n} {r:.0%} used" for n, r in ratios.items())
                               if ratios else "none given in the robot file"))
    return Reference(scaled, period, motion.t, motion.q, motion.u, motion.udot, motion.tau,
                     flat.v, flat.omega, k, tuple(notes))
