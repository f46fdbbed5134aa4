"""The robot's firmware, emulated: commands -> speed profiles -> wheel PID -> motor torques.

Like the AmigoBot's controller board (and MobileSim), the firmware keeps two
independent motion channels: translation (VEL, MOVE) and rotation (RVEL, ROTATE,
HEAD, DHEAD, DCHEAD); a holonomic base's (a Seekur's) has a third, the lateral
speed (LATVEL, LATACCEL), which a differential drive's ignores.  A command sets its
own channel and leaves the other as it is, so ARIA, which re-sends a translational
and a rotational command together, gets both.  Each channel either holds a velocity target or drives to a position
goal (a distance for MOVE, a heading for HEAD), and its profiled set point moves
towards the target through a trapezoid bounded by the acceleration limits (SETA,
SETRA) and the velocity limits (SETV, SETRV).  VEL2 drives the two wheels
directly and takes both channels (a differential drive's only); STOP and ESTOP end
them all.  The channels' set points give the driven wheels' rates through the
drive's matrix (:mod:`appell.emulator.drive`), and a PID per driven wheel
turns the wheel-speed error into a motor torque, saturated at the motor limit;
the appell model (the plant) does the rest.  Encoders and odometry come from the
wheel angles.  A watchdog stops the robot 2 s after the last command; ESTOP
stops it at once.  Units are SI inside; the codec converts at the edge.

The wheels are the model's inputs, in order; for AmigoBot wheel 1 is the right wheel
and wheel 2 the left one.  ``wheel_setpoints`` are the (right, left) wheel speeds of
the differential drive that moves as the set points do (a holonomic base's: what the
SIP reports as its LVEL and RVEL).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .drive import Drive
from .tuning import Gains

WATCHDOG = 2.0          # s without a command -> stop
#: Near a position goal the speed is at most GOAL_GAIN x the distance to it (1/s): the
#: braking curve sqrt(2 a d) alone would chatter about the goal.
GOAL_GAIN = 4.0
#: A position goal closer than this is reached (m for MOVE, rad for the headings).
GOAL_TOLERANCE = {"translation": 1e-4, "rotation": 1e-4}


@dataclass
class Limits:
    """Velocity and acceleration limits of the profiles (SI), from the robot file's
    [emulator] table (:mod:`appell.robots.aria`); SETV, SETA, SETRV, SETRA change them."""
    max_velocity: float                   # m/s   (SETV)
    max_rot_velocity: float               # rad/s (SETRV)
    accel: float                          # m/s^2 (SETA +)
    decel: float                          # m/s^2 (SETA -)
    rot_accel: float                      # rad/s^2 (SETRA +)
    rot_decel: float                      # rad/s^2 (SETRA -)
    top_velocity: float                   # hard limits: SETV/SETRV cannot exceed them
    top_rot_velocity: float
    max_lat_velocity: float = 0.0         # m/s   (LATVEL's limit; holonomic bases)
    lat_accel: float = 0.0                # m/s^2 (LATACCEL +)
    lat_decel: float = 0.0                # m/s^2 (LATACCEL -)


@dataclass
class PID:
    """A wheel's speed loop: PI on a filtered set point, saturated at +-limit.

    The set point r is first filtered by F(s) = (b kp s + ki) / (kp s + ki), then
    tau = kp e + ki integral(e) dt with e = F r - w.  From r to w this is the loop
    tau = kp (b r - w) + ki integral(r - w) dt, whose gains and weight b make it follow
    the firmware's trapezoids without overshoot (:mod:`appell.emulator.tuning`); filtered,
    the integral holds only what the wheel needs against its loads (rolling resistance,
    a slope), never a share of the set point, so it can be bounded by the motor.

    Anti-windup: the integral grows only while the output is inside the limit (it may
    always shrink), and never past what alone would saturate it, so a wheel held against
    a wall does not store more effort than the motor has.  ``release`` empties it."""
    gains: Gains
    limit: float
    integral: float = 0.0
    filtered: float = 0.0                  # F r
    last_setpoint: float = 0.0

    def __call__(self, setpoint: float, measured: float, dt: float) -> tuple[float, bool]:
        """(torque, saturated) for one step of dt."""
        kp, ki, b = self.gains.kp, self.gains.ki, self.gains.weight
        # kp d(F r)/dt + ki F r = b kp dr/dt + ki r
        self.filtered += (b * (setpoint - self.last_setpoint)
                          + ki / kp * (setpoint - self.filtered) * dt)
        self.last_setpoint = setpoint
        error = self.filtered - measured
        trial = self.integral + error * dt
        out = kp * error + ki * trial
        saturated = abs(out) >= self.limit
        if not saturated or abs(trial) < abs(self.integral):
            self.integral = trial
        bound = self.limit / ki
        self.integral = max(-bound, min(bound, self.integral))
        out = kp * error + ki * self.integral
        return max(-self.limit, min(self.limit, out)), saturated

    def release(self) -> None:
        """No effort stored (the firmware calls it at rest, its set points zero)."""
        self.integral = self.filtered = self.last_setpoint = 0.0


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


@dataclass
class Channel:
    """One motion channel: translation (m, m/s) or rotation (rad, rad/s).

    ``target`` is the velocity it heads for; with a position ``goal`` (absolute, in the
    channel's own coordinate: distance travelled or odometric heading) the target is
    recomputed every tick from what is left to go.  ``value`` is the profiled set point.
    """
    name: str
    target: float = 0.0
    value: float = 0.0
    goal: float | None = None

    def set_velocity(self, v: float) -> None:
        self.target, self.goal = v, None

    def set_goal(self, goal: float) -> None:
        self.goal = goal

    def stop(self) -> None:
        self.target, self.goal = 0.0, None

    def step(self, dt: float, position: float, top: float, accel: float,
             decel: float) -> float:
        """Advance the set point by dt; ``position``: where the channel is now."""
        if self.goal is not None:
            self.target = _towards(self.goal - position, top, decel,
                                   GOAL_TOLERANCE[self.name])
        self.value = ramp(self.value, self.target, accel, decel, dt)
        return self.value


def _towards(remaining: float, top: float, decel: float, tolerance: float) -> float:
    """The speed towards a position goal: top speed, until the braking distance."""
    if abs(remaining) < tolerance:
        return 0.0
    braking = math.sqrt(2 * decel * abs(remaining))
    return math.copysign(min(top, braking, GOAL_GAIN * abs(remaining)), remaining)


@dataclass
class Firmware:
    """One robot's controller board: its drive, motor torque limit (N m) and profiles."""
    drive: Drive
    torque_limit: float
    limits: Limits
    gains: Gains                    # each driven wheel's loop (appell.emulator.tuning)
    motors_enabled: bool = True
    estop: bool = False
    wheels: bool = False            # VEL2 drives the wheels, both channels idle
    wheel_targets: tuple[float, float] = (0.0, 0.0)     # VEL2: (left, right) m/s
    wheel_setpoints: list = field(default_factory=lambda: [0.0, 0.0])  # (right, left) m/s
    travelled: float = 0.0          # m along the robot's axis, from the encoders
    heading: float = 0.0            # rad, odometric, continuous
    last_command: float = 0.0
    watchdog_tripped: bool = False
    #: the client has gone: decelerate to rest, then the motors let go (no effort held)
    unattended: bool = False
    #: the world undid the last step (the robot is against a wall or another robot)
    blocked: bool = False

    def __post_init__(self):
        k = len(self.drive.wheel_coordinates)
        self.pids = [PID(self.gains, self.torque_limit) for _ in range(k)]
        self.stall = [False] * k                # each driven wheel's
        self._stall_time = [0.0] * k
        self.rates = [0.0] * k                  # the driven wheels' rate set points, rad/s
        self.translation, self.rotation = Channel("translation"), Channel("rotation")
        self.lateral = Channel("lateral")
        self._heading_goal: float | None = None      # DCHEAD adds to the last HEAD set point

    @property
    def v(self) -> float:
        """The profiled translational set point, m/s."""
        return self.translation.value

    @property
    def w(self) -> float:
        """The profiled rotational set point, rad/s."""
        return self.rotation.value

    # -- commands (SI units) ---------------------------------------------------------
    def touch(self, now: float) -> None:
        """Any command feeds the watchdog."""
        self.last_command = now
        self.watchdog_tripped = False

    def set_velocity(self, v: float) -> None:
        """VEL: translational velocity target; the rotation channel is untouched."""
        self._channels()
        self.translation.set_velocity(_clip(v, self.limits.max_velocity))

    def set_lat_velocity(self, v: float) -> bool:
        """LATVEL: lateral velocity target (m/s, to the left); False (and nothing done) if
        the robot cannot strafe."""
        if not self.drive.holonomic:
            return False
        self._channels()
        self.lateral.set_velocity(_clip(v, self.limits.max_lat_velocity))
        return True

    def set_rot_velocity(self, w: float) -> None:
        """RVEL / ROTATE: rotational velocity target; the translation channel is untouched."""
        self._channels()
        self.rotation.set_velocity(_clip(w, self.limits.max_rot_velocity))

    def move(self, distance: float) -> None:
        """MOVE: travel ``distance`` (m) from here; the rotation channel is untouched."""
        self._channels()
        self.translation.set_goal(self.travelled + distance)

    def head(self, heading: float) -> None:
        """HEAD: turn to the absolute (odometric) heading, the short way round."""
        self._turn_to(self.heading + _wrap(heading - self.heading))

    def turn(self, angle: float) -> None:
        """DHEAD: turn by ``angle`` (rad) from the current heading."""
        self._turn_to(self.heading + angle)

    def turn_from_setpoint(self, angle: float) -> None:
        """DCHEAD: turn by ``angle`` from the last heading set point (the current heading
        if there is none)."""
        base = self.heading if self._heading_goal is None else self._heading_goal
        self._turn_to(base + angle)

    def _turn_to(self, goal: float) -> None:
        self._channels()
        self._heading_goal = goal
        self.rotation.set_goal(goal)

    def set_wheels(self, left: float, right: float) -> None:
        """VEL2: wheel velocities (m/s); both channels give way."""
        self._motion()
        if not self.wheels:
            self.wheels = True
            self.wheel_setpoints = self._channel_setpoints()
        top = self.limits.max_velocity
        self.wheel_targets = (_clip(left, top), _clip(right, top))

    def _channels(self) -> None:
        """A channel command after VEL2: the channels carry on from the wheels' set points
        (so the motion stays smooth), with the wheels' motion as their targets."""
        self._motion()
        if self.wheels:
            self.wheels = False
            v, w = self.drive.from_sides(*self.wheel_setpoints)
            self.translation.value, self.rotation.value = v, w
            self.translation.set_velocity(v)
            self.rotation.set_velocity(w)

    def stop(self) -> None:
        """STOP: every channel decelerates to rest with the profile's limits."""
        self._channels()
        self.translation.stop()
        self.rotation.stop()
        self.lateral.stop()
        self._heading_goal = None

    def end_session(self) -> None:
        """The client closed the connection (CLOSE, or its socket went): STOP, and once at
        rest the motors hold no effort until the next session."""
        self.stop()
        self.unattended = True

    def emergency_stop(self) -> None:
        """ESTOP: set points to zero at once; the PID brakes as hard as the motors allow."""
        self.halt()
        self.estop = True

    def halt(self) -> None:
        """Stop with the set points at zero at once (no profile)."""
        self.stop()
        self._zero()

    def _zero(self) -> None:
        self.translation.value = self.rotation.value = self.lateral.value = 0.0
        self.wheel_setpoints = [0.0, 0.0]
        self.rates = [0.0] * len(self.pids)

    def enable(self, on: bool) -> None:
        self.motors_enabled = bool(on)
        if not on:
            self.halt()
            self.release()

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

    # -- the firmware loop -----------------------------------------------------------
    def step(self, now: float, dt: float, wheel_speeds, heading: float | None = None,
             body=None) -> list[float]:
        """Advance the profiles by dt and return the motor torques (N m, the inputs' order).

        ``wheel_speeds``: the driven wheels' measured angular speeds, rad/s;
        ``heading``: the odometric heading (rad), which HEAD turns to; ``body``: the
        chassis velocity (v, v_lat, w) those wheel speeds give, if the caller has it.
        """
        forward, _, turning = body if body is not None else self.drive.body_velocity(
            wheel_speeds)
        self.travelled += forward * dt
        if heading is not None:
            self.heading = heading
        if now - self.last_command > WATCHDOG and not self.watchdog_tripped:
            self.watchdog_tripped = True
            self.stop()
        if not self.motors_enabled:
            # motors off: the profiles wait at rest, so ENABLE 1 starts from standstill
            self._zero()
            return [0.0] * len(self.pids)
        lim = self.limits
        if self.wheels:
            for j, target in enumerate((self.wheel_targets[1], self.wheel_targets[0])):
                self.wheel_setpoints[j] = ramp(self.wheel_setpoints[j], target, lim.accel,
                                               lim.decel, dt)
            v, w = self.drive.from_sides(*self.wheel_setpoints)
        else:
            # a goal is planned from where the robot will be: the wheels' loops follow
            # their set points `lag` seconds behind (the same for every mode)
            lag = self.gains.lag
            v = self.translation.step(dt, self.travelled + lag * forward, lim.max_velocity,
                                      lim.accel, lim.decel)
            w = self.rotation.step(dt, self.heading + lag * turning, lim.max_rot_velocity,
                                   lim.rot_accel, lim.rot_decel)
            self.wheel_setpoints = self._channel_setpoints()
        lateral = (self.lateral.step(dt, 0.0, lim.max_lat_velocity, lim.lat_accel,
                                     lim.lat_decel) if self.drive.holonomic else 0.0)
        self.rates = self.drive.wheel_rates((v, lateral, w))
        blocked, self.blocked = self.blocked, False
        if (self.unattended or blocked) and not self.moving:
            # at rest with nobody to drive it, or still pushing against what stopped it:
            # the motors let go rather than push forever (a robot held on a slope, not
            # blocked, keeps its effort)
            self.release()
            return [0.0] * len(self.pids)
        torques = []
        for j in range(len(self.pids)):
            tau, saturated = self.pids[j](self.rates[j], wheel_speeds[j], dt)
            # stalled: pushing at the limit while the wheel hardly turns, for 0.2 s
            stuck = saturated and abs(wheel_speeds[j]) < 0.5
            self._stall_time[j] = self._stall_time[j] + dt if stuck else 0.0
            self.stall[j] = self._stall_time[j] > 0.2
            torques.append(tau)
        return torques

    def tune(self, gains: Gains) -> None:
        """New gains for every wheel loop (a payload changed the robot's inertia, or its
        wheels slide): the effort each loop stores, ki x integral, is kept."""
        for p in self.pids:
            p.integral *= p.gains.ki / gains.ki
            p.gains = gains
        self.gains = gains

    def release(self) -> None:
        """The motors let go: every wheel loop's stored effort is emptied."""
        for p in self.pids:
            p.release()

    def _channel_setpoints(self) -> list:
        return list(self.drive.sides(self.translation.value, self.rotation.value))

    @property
    def moving(self) -> bool:
        return any(abs(s) > 1e-4 for s in (self.v, self.w, self.lateral.value,
                                            *self.wheel_setpoints))


def _clip(x: float, top: float) -> float:
    return max(-top, min(top, x))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class Odometry:
    """Dead reckoning from the wheel encoders, as the robot reports it (x, y, theta): the
    chassis's displacement (J+ times the wheel angles' change, which the world computes
    for all robots at once), integrated at its mid heading."""
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def advance(self, forward: float, lateral: float, turn: float) -> None:
        """The chassis moved by ``forward`` and ``lateral`` (m, in its frame at the mid
        heading) and turned by ``turn`` (rad)."""
        mid = self.theta + turn / 2
        c, s = math.cos(mid), math.sin(mid)
        self.x += forward * c - lateral * s
        self.y += forward * s + lateral * c
        self.theta += turn

    def reset(self, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> None:
        self.x, self.y, self.theta = x, y, theta
