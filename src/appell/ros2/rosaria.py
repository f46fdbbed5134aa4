"""RosAria's interface, as data: what each topic carries, computed from the emulated robot.

RosAria (the ROS driver of Pioneer, AmigoBot and their kin over ARIA) publishes, once per
SIP, the odometry (``pose``, nav_msgs/Odometry, ``odom`` -> ``base_link``), the sonar's
reflection points in the robot's frame (``sonar``, ``sonar_pointcloud2``), the battery
voltage and whether the motors are on; it takes ``cmd_vel`` (geometry_msgs/Twist: m/s,
rad/s; ``linear.y`` on a holonomic base) and stops the robot 0.6 s after the last one (its
watchdog), and serves ``enable_motors`` and ``disable_motors``.  This module computes
those contents from the emulator's state (SI inside, as everywhere in appell); the node
(:mod:`appell.ros2.node`) only puts them into messages.  Nothing here imports rclpy, so
the contents are tested without ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: s without a cmd_vel after which RosAria stops the robot (its watchdog, checked every
#: 0.1 s: RosAria's hard-coded 0.6 s)
WATCHDOG = 0.6
#: the largest |command| a Twist may carry before it is refused rather than clamped
#: (m/s or rad/s; a value past it is no speed anyone means: 1e9, an overflowed integer)
ABSURD = 1e3


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``theta`` about z."""
    return 0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)


@dataclass(frozen=True)
class Odometry:
    """nav_msgs/Odometry's content: the pose (m, rad) and the body's twist (m/s, rad/s)."""
    x: float
    y: float
    theta: float
    v: float
    v_lat: float
    w: float

    @property
    def orientation(self) -> tuple[float, float, float, float]:
        return yaw_quaternion(self.theta)


def odometry(state) -> Odometry:
    """The robot's odometry from a :class:`~appell.emulator.packets.SipState`: its pose as
    the encoders integrate it, its forward speed (the mean of the sides' speeds), lateral
    speed and rate of turn."""
    return Odometry(state.x, state.y, state.theta, (state.left + state.right) / 2,
                    state.lateral_velocity, state.rotvel)


def sonar_points(units, ranges) -> list[tuple[float, float]]:
    """Each transducer's last echo as a point in the robot's frame (m): the transducer's
    position (``units``: (x, y, heading) each) plus its range along its heading, as ARIA's
    ``getLocalX``/``getLocalY``; a transducer that has not fired yet (NaN) gives none."""
    points = []
    for (ux, uy, heading), r in zip(units, ranges):
        if math.isfinite(r):
            points.append((ux + r * math.cos(heading), uy + r * math.sin(heading)))
    return points


@dataclass(frozen=True)
class Command:
    """A cmd_vel as the firmware takes it: forward, lateral (m/s), turn (rad/s); or refused
    (``refused`` says why) and then nothing changes.  ``clamped`` names the fields that
    were past the robot's limits and were cut to them."""
    v: float = 0.0
    v_lat: float = 0.0
    w: float = 0.0
    refused: str = ""
    clamped: tuple[str, ...] = ()


def command(linear_x: float, linear_y: float, angular_z: float, *, top_v: float,
            top_w: float, top_lat: float = 0.0, holonomic: bool = False) -> Command:
    """cmd_vel's Twist checked: a field that is not a finite number, or absurdly large, is
    refused (the whole message; the robot keeps its last command); a speed past the
    robot's top speeds is cut to them (as ARIA's setVel does); ``linear.y`` counts only
    on a holonomic base (RosAria ignores it elsewhere)."""
    fields = {"linear.x": linear_x, "linear.y": linear_y, "angular.z": angular_z}
    for name, value in fields.items():
        try:
            value = float(value)
        except (TypeError, ValueError):
            return Command(refused=f"{name} is not a number")
        if not math.isfinite(value):
            return Command(refused=f"{name} = {value} is not finite")
        if abs(value) > ABSURD:
            return Command(refused=f"{name} = {value:g} is past any speed ({ABSURD:g})")
        fields[name] = value
    tops = {"linear.x": top_v, "linear.y": top_lat if holonomic else 0.0, "angular.z": top_w}
    clamped = tuple(n for n in ("linear.x", "angular.z") + (("linear.y",) if holonomic else ())
                    if abs(fields[n]) > tops[n])
    cut = {n: math.copysign(min(abs(fields[n]), tops[n]), fields[n]) for n in fields}
    return Command(cut["linear.x"], cut["linear.y"] if holonomic else 0.0, cut["angular.z"],
                   clamped=clamped)


def names(count: int, namespace: str | None) -> list[tuple[str, str]]:
    """(node namespace, frame prefix) of each robot: none for a lone robot without
    ``namespace``; ``robot0``, ``robot1``, ... (or ``<namespace>0``, ...) otherwise
    (``namespace`` a ROS 2 name token, checked by the command line)."""
    if count == 1 and namespace is None:
        return [("", "")]
    base = namespace if namespace is not None else "robot"
    return [(f"/{base}{i}", f"{base}{i}/") for i in range(count)]


class Watchdog:
    """RosAria's cmd_vel watchdog: :meth:`expired` is true once ``timeout`` s have passed
    since the last command heard (and the robot is stopped then, once per silence);
    before any command it holds the robot too, as RosAria does."""

    def __init__(self, timeout: float = WATCHDOG, now: float = 0.0):
        self.timeout = timeout
        self.last = now
        self.stopped = False

    def heard(self, now: float) -> None:
        self.last, self.stopped = now, False

    def expired(self, now: float) -> bool:
        """True the first time the silence passes ``timeout`` (the caller stops the robot)."""
        if self.timeout <= 0 or self.stopped or now - self.last <= self.timeout:
            return False
        self.stopped = True
        return True


@dataclass(frozen=True)
class Reading:
    """One robot's topics at a SIP, ready for messages: the odometry, the true pose (m,
    rad; the ``ground_truth`` topic, as Gazebo's p3d plugin gives it), the sonar's points
    (None: no sonar), the battery (V) and whether the motors are on."""
    time: float
    odometry: Odometry
    truth: Odometry
    sonar: list | None
    battery: float
    motors: bool


class Driver:
    """What RosAria does to one emulated robot, on the emulator's clock: cmd_vel to the
    firmware (checked by :func:`command`), the watchdog, the motors' services, and what
    is published at each SIP (:meth:`reading`).  While the node lives it keeps the
    firmware's own watchdog fed (ARIA's pulses do that on the real robot)."""

    def __init__(self, world, index: int, now: float = 0.0, timeout: float = WATCHDOG):
        self.world, self.index = world, index
        self.watchdog = Watchdog(timeout, now)
        self.refused = 0            # cmd_vel messages refused (not finite, absurd)
        self.clamped = 0            # cmd_vel messages cut to the robot's limits
        self.last_problem = ""

    @property
    def firmware(self):
        return self.world.robots[self.index].firmware

    def cmd_vel(self, linear_x, linear_y, angular_z, now: float) -> Command:
        fw = self.firmware
        lim = fw.limits
        cmd = command(linear_x, linear_y, angular_z, top_v=lim.top_velocity,
                      top_w=lim.top_rot_velocity, top_lat=lim.max_lat_velocity,
                      holonomic=self.world.drive.holonomic)
        if cmd.refused:
            self.refused += 1
            self.last_problem = cmd.refused
            return cmd
        if cmd.clamped:
            self.clamped += 1
            self.last_problem = "clamped " + ", ".join(cmd.clamped)
        self.watchdog.heard(now)
        fw.touch(now)
        fw.set_velocity(cmd.v)
        fw.set_rot_velocity(cmd.w)
        if self.world.drive.holonomic:
            fw.set_lat_velocity(cmd.v_lat)
        return cmd

    def enable_motors(self, on: bool) -> None:
        self.firmware.enable(on)

    def tick(self, now: float) -> bool:
        """Once a SIP period: feed the firmware, and stop the robot when the watchdog
        expires (True then)."""
        fw = self.firmware
        fw.touch(now)
        if not self.watchdog.expired(now):
            return False
        fw.set_velocity(0.0)
        fw.set_rot_velocity(0.0)
        if self.world.drive.holonomic:
            fw.set_lat_velocity(0.0)
        return True

    def reading(self, state, now: float) -> Reading:
        """The topics' contents from the SIP ``state`` (what ARIA clients get too)."""
        return reading(self.world, self.index, state, now)


def reading(world, index: int, state, now: float) -> Reading:
    """Robot ``index``'s topics at a SIP: ``state`` (its SipState) and the world's truth."""
    robot = world.robots[index]
    x, y, theta = world.true_pose(index)
    v, v_lat, w = (float(c) for c in world.body_velocity(index))
    sonar = (sonar_points(robot.sonar.spec.units, robot.sonar.latest)
             if robot.sonar is not None else None)
    return Reading(now, odometry(state), Odometry(x, y, theta, v, v_lat, w), sonar,
                   state.battery, state.motors_enabled)
