"""The drive as the firmware sees it: the driven wheels' rates from the chassis velocity.

A differential drive's firmware turns a translation v and a rotation w into two
wheel speeds; a holonomic base's (a Seekur's, a mecanum base's) also takes a lateral
speed v_lat (ARIA's LATVEL).  Both are one constant matrix J,

    phi-dot = J (v, v_lat, w),

with (v, v_lat) the velocity of A in the robot's own frame (forward, to the left).
appell reads J off the model rather than from a formula per robot kind: q-dot = D(q) u
gives the pose rates P(q) u (turned into the robot's frame) and the driven wheels'
rates W(q) u, and J = W P+ serves exactly when W = J P at every configuration, which
is checked at random ones.  A differential drive's P has no lateral row (J's lateral
column is zero: it cannot strafe); a steered wheel's rates depend on its steering
angle, so cars and tricycles have no such J and the emulator says so.

Odometry inverts J: the chassis velocity from the encoders is J+ phi-dot (least
squares when wheels outnumber the three speeds, as on a four-mecanum base).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import AppellError

#: configurations at which W = J P is checked, and the relative tolerance
CHECKS = 4
TOLERANCE = 1e-9


@dataclass(frozen=True)
class Drive:
    """The constant map between the chassis velocity and the driven wheels' rates."""
    to_wheels: np.ndarray                 # J (k, 3): rad/s per (m/s, m/s, rad/s)
    to_body: np.ndarray                   # J+ (3, k)
    wheel_coordinates: tuple[int, ...]    # each input's wheel angle, its index in q
    right_side: tuple[bool, ...]          # each driven wheel: on the right (y < 0)?
    half_track: float                     # m: the SIP's wheel speeds are v +- w half_track
    holonomic: bool                       # the lateral speed is commanded (LATVEL)

    def __post_init__(self):
        # the firmware applies these every tick: plain floats beat NumPy at this size
        object.__setattr__(self, "_to_wheels", tuple(map(tuple, self.to_wheels.tolist())))
        object.__setattr__(self, "_to_body", tuple(map(tuple, self.to_body.tolist())))

    def wheel_rates(self, body) -> list[float]:
        """The driven wheels' rates (rad/s, input order) for (v, v_lat, w)."""
        v, lateral, w = body
        return [a * v + b * lateral + c * w for a, b, c in self._to_wheels]

    def body_velocity(self, rates) -> list[float]:
        """(v, v_lat, w) from the driven wheels' rates."""
        rates = tuple(rates)
        return [sum(a * r for a, r in zip(row, rates)) for row in self._to_body]

    def sides(self, v: float, w: float) -> tuple[float, float]:
        """(right, left) wheel speeds (m/s) of the differential drive moving as (v, w):
        the SIP's LVEL and RVEL, the driven wheels' own for a differential drive."""
        return v + w * self.half_track, v - w * self.half_track

    def from_sides(self, right: float, left: float) -> tuple[float, float]:
        """(v, w) of the differential drive whose wheels run at (right, left) m/s: the
        inverse of :meth:`sides` (VEL2's wheel speeds)."""
        return (right + left) / 2, (right - left) / (2 * self.half_track)

    def side_stall(self, stall) -> tuple[bool, bool]:
        """(right, left) stall flags from the driven wheels' own."""
        right = any(s for s, r in zip(stall, self.right_side) if r)
        left = any(s for s, r in zip(stall, self.right_side) if not r)
        return right, left


def drive_of(spec, compiled, seed: int = 0) -> Drive:
    """The robot's Drive, read off its compiled model; an AppellError that says why for a
    robot the firmware cannot drive (an input that is no driven wheel's torque, steered
    wheels, a pose that is not planar)."""
    names = compiled.coordinate_names
    if len(compiled.pose_names) != 3:
        raise AppellError(f"{spec.name}: the emulator drives robots with a planar pose "
                          "(x, y, heading)")
    by_torque = {str(w.torque): w for w in spec.wheels if w.driven and w.torque is not None}
    steering = {str(w.steering_torque): w.name for w in spec.wheels if w.steering_torque}
    wheels = []
    for name in compiled.input_names:
        wheel = by_torque.get(name)
        if wheel is None or str(wheel.angle) not in names:
            what = (f"wheel {steering[name]}'s steering torque" if name in steering
                    else "no driven wheel's torque")
            raise AppellError(f"{spec.name}: the emulator drives differential drives and "
                              f"holonomic bases, whose inputs are wheel torques; the input "
                              f"{name!r} is {what}")
        wheels.append(wheel)
    columns = [names.index(str(w.angle)) for w in wheels]
    pose = [names.index(n) for n in compiled.pose_names]
    rng = np.random.default_rng(seed)
    first = None                          # (J, P) at the first configuration
    for _ in range(CHECKS):
        q = rng.uniform(-math.pi, math.pi, compiled.n)
        D = np.column_stack([compiled.qdot(q, e) for e in np.eye(compiled.m)])
        c, s = math.cos(q[pose[2]]), math.sin(q[pose[2]])
        vx, vy = D[pose[0]], D[pose[1]]
        P = np.vstack([c * vx + s * vy, -s * vx + c * vy, D[pose[2]]])
        W = D[columns]
        J = W @ np.linalg.pinv(P)
        scale = max(np.abs(W).max(), 1.0)
        if np.abs(J @ P - W).max() > TOLERANCE * scale or (
                first and np.abs(J - first[0]).max() > TOLERANCE * max(np.abs(J).max(), 1.0)):
            raise AppellError(f"{spec.name}: the emulator's firmware turns a chassis velocity "
                              "into wheel speeds by one fixed matrix; this robot's wheel "
                              "speeds depend on its configuration (steered wheels?)")
        first = first or (J, P)
    J, P = first
    rank = np.linalg.matrix_rank(P, tol=1e-9 * max(np.abs(P).max(), 1.0))
    differential = rank == 2 and np.abs(P[1]).max() <= TOLERANCE * np.abs(P).max()
    if not (rank == 3 or differential):
        raise AppellError(f"{spec.name}: the emulator drives differential drives and "
                          "holonomic bases (this robot's chassis has "
                          f"{rank} degrees of freedom)")
    if differential:
        J[:, 1] = 0.0
    values = spec.values()
    ys = [float(w.position[1].xreplace(values)) for w in wheels]
    half_track = float(np.mean(np.abs(ys))) or 1.0
    return Drive(J, np.linalg.pinv(J), tuple(columns), tuple(y < 0 for y in ys), half_track,
                 holonomic=rank == 3)
