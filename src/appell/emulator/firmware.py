"""The robot's firmware, emulated: commands -> speed profiles -> wheel PID -> motor torques.

Like the AmigoBot's controller board, the firmware turns the client's commands
into wheel-speed set points: translational and rotational velocity targets (VEL,
RVEL, ROTATE), separate wheel velocities (VEL2), or position moves (MOVE, HEAD,
DHEAD), each reached through a trapezoidal profile bounded by the acceleration
limits (SETA, SETRA) and the velocity limits (SETV, SETRV).  A PID per wheel
turns the wheel-speed error into a motor torque, saturated at the motor limit;
the appell model (the plant) does the rest.  Encoders and odometry come from
the wheel angles.  A watchdog stops the robot 2 s after the last command; ESTOP
stops it at once.  Units are SI inside; the codec converts at the edge.

Wheel 1 is the right wheel and wheel 2 the left one (AmigoBot's robot file).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

WATCHDOG = 2.0          # s without a command -> stop


@dataclass
class Limits:
    """Velocity and acceleration limits of the profiles (ARIA's amigo-sh defaults)."""
    max_velocity: float = 0.75            # m/s   (SETV)
    max_rot_velocity: float = math.radians(300)   # rad/s (SETRV)
    accel: float = 0.3                    # m/s^2 (SETA +)
    decel: float = 0.75                   # m/s^2 (SETA -)
    rot_accel: float = 0.87               # rad/s^2 (SETRA +)
    rot_decel: float = 2.5                # rad/s^2 (SETRA -)
    top_velocity: float = 1.0             # hard limits: SETV/SETRV cannot exceed them
    top_rot_velocity: float = math.radians(300)


@dataclass
class PID:
    """Wheel-speed PID with the integral clamped so that it cannot wind up past saturation."""
    kp: float
    ki: float
    kd: float
    limit: float
    integral: float = 0.0
    last_error: float = 0.0

    def __call__(self, error: float, dt: float) -> tuple[float, bool]:
        derivative = (error - self.last_error) / dt
        self.last_error = error
        trial = self.integral + error * dt
        out = self.kp * error + self.ki * trial + self.kd * derivative
        if abs(out) <= self.limit:
            self.integral = trial           # integrate only while not saturated
        saturated = abs(out) > self.limit
        return max(-self.limit, min(self.limit, out)), saturated

    def reset(self) -> None:
        self.integral = self.last_error = 0.0


def ramp(current: float, target: float, accel: float, decel: float, dt: float) -> float:
    """One step of a trapezoidal profile: towards target, speeding up by at most accel dt
    and slowing down (towards zero) by at most decel dt."""
    if target == current:
        return current
    slowing = abs(target) < abs(current) or target * current < 0
    step = (decel if slowing else accel) * dt
    if abs(target - current) <= step:
        return target
    return current + math.copysign(step, target - current)


def stopping_distance(v: float, decel: float) -> float:
    return v * v / (2 * decel) if decel > 0 else math.inf


@dataclass
class Firmware:
    """One robot's controller board.  ``geometry``: wheel radius r and half-track l1 (m)."""
    radius: float
    half_track: float
    torque_limit: float
    limits: Limits = field(default_factory=Limits)
    gains: tuple[float, float, float] = (0.3, 3.0, 0.0)   # N m/(rad/s), N m/rad, N m s^2/rad
    motors_enabled: bool = True
    estop: bool = False
    mode: str = "velocity"          # velocity | wheels | move | heading
    v_target: float = 0.0           # m/s
    w_target: float = 0.0           # rad/s
    v: float = 0.0                  # profiled set points
    w: float = 0.0
    wheel_targets: tuple[float, float] = (0.0, 0.0)     # VEL2: (left, right) m/s
    wheel_setpoints: list = field(default_factory=lambda: [0.0, 0.0])  # (right, left) m/s
    goal: float = 0.0               # MOVE: distance to go (m); HEAD: heading error (rad)
    last_command: float = 0.0
    watchdog_tripped: bool = False
    stall: list = field(default_factory=lambda: [False, False])   # (right, left)
    _stall_time: list = field(default_factory=lambda: [0.0, 0.0])

    def __post_init__(self):
        kp, ki, kd = self.gains
        self.pids = [PID(kp, ki, kd, self.torque_limit), PID(kp, ki, kd, self.torque_limit)]

    # -- commands (SI units) ---------------------------------------------------------
    def touch(self, now: float) -> None:
        """Any command feeds the watchdog."""
        self.last_command = now
        self.watchdog_tripped = False

    def set_velocity(self, v: float) -> None:
        """VEL: translational velocity target (the rotational one stays)."""
        self._velocity_mode()
        self.v_target = self._clip(v, self.limits.max_velocity)

    def set_rot_velocity(self, w: float) -> None:
        """RVEL / ROTATE: rotational velocity target (the translational one stays)."""
        self._velocity_mode()
        self.w_target = self._clip(w, self.limits.max_rot_velocity)

    def _velocity_mode(self) -> None:
        """Leaving VEL2 or a position move: both targets restart from zero; the profiled
        set points carry on from where they are, so the motion stays smooth."""
        self._motion()
        if self.mode != "velocity":
            self.mode, self.v_target, self.w_target = "velocity", 0.0, 0.0

    def set_wheels(self, left: float, right: float) -> None:
        self._motion()
        self.mode = "wheels"
        top = self.limits.max_velocity
        self.wheel_targets = (self._clip(left, top), self._clip(right, top))

    def move(self, distance: float) -> None:
        self._motion()
        self.mode, self.goal, self.w_target = "move", distance, 0.0

    def turn(self, angle: float) -> None:
        """HEAD / DHEAD: turn by ``angle`` (rad, already relative to the current heading)."""
        self._motion()
        self.mode, self.goal, self.v_target = "heading", angle, 0.0

    def stop(self) -> None:
        """STOP: decelerate to rest with the profile's limits."""
        self.mode, self.v_target, self.w_target = "velocity", 0.0, 0.0
        self.wheel_targets = (0.0, 0.0)

    def emergency_stop(self) -> None:
        """ESTOP: set points to zero at once; the PID brakes as hard as the motors allow."""
        self.stop()
        self.v = self.w = 0.0
        self.wheel_setpoints = [0.0, 0.0]
        self.estop = True

    def enable(self, on: bool) -> None:
        self.motors_enabled = bool(on)
        if not on:
            self.stop()
            self.v = self.w = 0.0
            self.wheel_setpoints = [0.0, 0.0]
            for p in self.pids:
                p.reset()

    def set_limits(self, **values: float) -> None:
        lim = self.limits
        for name, value in values.items():
            value = abs(value)
            if name == "max_velocity":
                value = min(value, lim.top_velocity)
            if name == "max_rot_velocity":
                value = min(value, lim.top_rot_velocity)
            if value > 0:
                setattr(lim, name, value)

    def _motion(self) -> None:
        self.estop = False

    @staticmethod
    def _clip(x: float, top: float) -> float:
        return max(-top, min(top, x))

    # -- the firmware loop -----------------------------------------------------------
    def step(self, now: float, dt: float, wheel_speeds) -> tuple[float, float]:
        """Advance the profiles by dt and return the motor torques (right, left), N m.

        ``wheel_speeds``: measured (right, left) wheel angular speeds, rad/s.
        """
        if now - self.last_command > WATCHDOG and not self.watchdog_tripped:
            self.watchdog_tripped = True
            self.stop()
        if not self.motors_enabled:
            # motors off: the profiles wait at rest, so ENABLE 1 starts from standstill
            self.v = self.w = 0.0
            self.wheel_setpoints = [0.0, 0.0]
            return 0.0, 0.0
        lim = self.limits
        if self.mode == "wheels":
            for j, target in enumerate((self.wheel_targets[1], self.wheel_targets[0])):
                self.wheel_setpoints[j] = ramp(self.wheel_setpoints[j], target, lim.accel,
                                               lim.decel, dt)
            self.v = (self.wheel_setpoints[0] + self.wheel_setpoints[1]) / 2
            self.w = (self.wheel_setpoints[0] - self.wheel_setpoints[1]) / (2 * self.half_track)
        else:
            if self.mode == "move":
                self.goal -= self.v * dt
                self.v_target = self._position_speed(self.goal, self.v, lim.max_velocity,
                                                     lim.decel)
            elif self.mode == "heading":
                self.goal -= self.w * dt
                self.w_target = self._position_speed(self.goal, self.w, lim.max_rot_velocity,
                                                     lim.rot_decel)
            self.v = ramp(self.v, self.v_target, lim.accel, lim.decel, dt)
            self.w = ramp(self.w, self.w_target, lim.rot_accel, lim.rot_decel, dt)
            self.wheel_setpoints = [self.v + self.w * self.half_track,
                                    self.v - self.w * self.half_track]
        torques = []
        for j in range(2):
            error = self.wheel_setpoints[j] / self.radius - wheel_speeds[j]
            tau, saturated = self.pids[j](error, dt)
            # stalled: pushing at the limit while the wheel hardly turns, for 0.2 s
            stuck = saturated and abs(wheel_speeds[j]) < 0.5
            self._stall_time[j] = self._stall_time[j] + dt if stuck else 0.0
            self.stall[j] = self._stall_time[j] > 0.2
            torques.append(tau)
        return torques[0], torques[1]

    @staticmethod
    def _position_speed(remaining: float, current: float, top: float, decel: float) -> float:
        """The speed towards a position goal: top speed, until the braking distance."""
        if abs(remaining) < 1e-4:
            return 0.0
        reachable = math.sqrt(2 * decel * abs(remaining))
        return math.copysign(min(top, reachable), remaining)

    @property
    def moving(self) -> bool:
        return abs(self.v) > 1e-4 or abs(self.w) > 1e-4 or any(
            abs(s) > 1e-4 for s in self.wheel_setpoints)


@dataclass
class Odometry:
    """Dead reckoning from the wheel encoders, as the robot reports it (x, y, theta)."""
    radius: float
    half_track: float
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    last: tuple[float, float] | None = None   # (right, left) wheel angles

    def update(self, right: float, left: float) -> None:
        if self.last is not None:
            dr, dl = right - self.last[0], left - self.last[1]
            ds = self.radius * (dr + dl) / 2
            dth = self.radius * (dr - dl) / (2 * self.half_track)
            mid = self.theta + dth / 2
            self.x += ds * math.cos(mid)
            self.y += ds * math.sin(mid)
            self.theta += dth
        self.last = (right, left)

    def reset(self, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> None:
        self.x, self.y, self.theta = x, y, theta
