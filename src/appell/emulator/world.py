"""The emulated robots' bodies: the derived model of every robot, stepped together.

All robots share one CompiledModel; their states are the rows of one array,
advanced by the generated C RK4 (``rk4_batch``) at the physics rate, each row
with its own motor torques.  Each robot has its firmware and its odometry.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import AppellError
from ..robots.aria import emulator_of
from .firmware import Firmware, Limits, Odometry

PHYSICS_DT = 1e-3        # s: the model is integrated at 1 kHz
SIGN_SMOOTHING = 1e-3    # rad/s: rolling resistance tanh(w / s), stable for RK4 at 1 ms


@dataclass
class RobotState:
    """One robot: its firmware, odometry and row in the world's state array."""
    index: int
    firmware: Firmware
    odometry: Odometry


class World:
    """N robots of one model. ``x`` rows are (q, u) in the model's order."""

    def __init__(self, spec_name_or_path="amigobot", count: int = 1, *, compiled=None,
                 model=None):
        from .. import derive, load_robot
        from ..numeric import compile_model
        spec = load_robot(spec_name_or_path)
        self.spec = spec
        self.emulator = emulator_of(spec)
        self.model = model or derive(spec)
        cm = compiled or compile_model(self.model)
        if "sign_smoothing_speed" in cm.parameter_names:
            cm = cm.with_parameters(sign_smoothing_speed=SIGN_SMOOTHING)
        self.compiled = cm
        names = cm.coordinate_names
        if len(cm.pose_names) != 3 or cm.m != 2 or cm.k != 2:
            raise AppellError(f"{spec.name}: the emulator drives differential-drive robots "
                              "(a planar pose, two driven wheels)")
        self.pose = [names.index(n) for n in cm.pose_names]
        self.wheels = [names.index(s[:-4]) for s in cm.speed_names]    # (right, left)
        self.radius, self.half_track = self._geometry(spec)
        torque = spec.limits.get("max_wheel_torque", 0.3)
        n = cm.n + cm.m
        self.x = np.zeros((count, n))
        self.tau = np.zeros((count, cm.k))
        self.status = np.zeros(count, dtype=np.int32)
        self.time = 0.0
        self.robots = [RobotState(i, Firmware(self.radius, self.half_track, torque,
                                              self._limits()),
                                  Odometry(self.radius, self.half_track, last=(0.0, 0.0)))
                       for i in range(count)]

    def _limits(self) -> Limits:
        """The firmware's limits at the start of a session: the robot file's [emulator]."""
        e = self.emulator
        return Limits(max_velocity=e.max_speed, max_rot_velocity=e.max_turn_rate,
                      accel=e.acceleration, decel=e.deceleration, rot_accel=e.turn_acceleration,
                      rot_decel=e.turn_deceleration, top_velocity=e.top_speed,
                      top_rot_velocity=e.top_turn_rate)

    @staticmethod
    def _geometry(spec) -> tuple[float, float]:
        """Wheel radius and half-track from the two driven wheels' positions."""
        driven = [w for w in spec.wheels if w.driven]
        values = {par.symbol: par.value for par in spec.parameters.values()}
        r = float(driven[0].radius.xreplace(values))
        ys = [float(w.position[1].xreplace(values)) for w in driven]
        return r, abs(ys[0] - ys[1]) / 2

    def wheel_speeds(self, i: int) -> tuple[float, float]:
        n = self.compiled.n
        return float(self.x[i, n]), float(self.x[i, n + 1])

    def step(self, dt: float = PHYSICS_DT) -> None:
        """One firmware tick for every robot, then one RK4 step of the model."""
        for r in self.robots:
            self.tau[r.index] = r.firmware.step(self.time, dt, self.wheel_speeds(r.index),
                                                r.odometry.theta)
        self.compiled.rk4_batch(self.x, self.tau, dt, 1, status=self.status)
        self.time += dt
        for r in self.robots:
            right, left = self.x[r.index, self.wheels]
            r.odometry.update(float(right), float(left))

    def true_pose(self, i: int) -> tuple[float, float, float]:
        x, y, b = self.x[i, self.pose]
        return float(x), float(y), float(b)

    def set_pose(self, i: int, x: float, y: float, theta: float) -> None:
        """SIM_SET_POSE: the robot is put there at rest; odometry says so too."""
        self.x[i] = 0.0
        self.x[i, self.pose] = (x, y, theta)
        self.status[i] = 0
        robot = self.robots[i]
        robot.odometry.reset(x, y, theta)
        robot.odometry.last = (0.0, 0.0)          # the wheel angles were just zeroed
        robot.firmware.halt()
        robot.firmware.heading = theta

    def new_session(self, i: int) -> None:
        """A client opened the connection: the firmware's defaults and odometry (0, 0, 0),
        as MobileSim starts every connection; the robot stays where it is."""
        robot = self.robots[i]
        robot.firmware = Firmware(self.radius, self.half_track, robot.firmware.torque_limit,
                                  self._limits())
        robot.firmware.last_command = self.time
        right, left = self.x[i, self.wheels]
        robot.odometry = Odometry(self.radius, self.half_track, last=(float(right), float(left)))

    def reset(self, i: int) -> None:
        """SIM_RESET: back to the start, firmware defaults."""
        self.new_session(i)
        self.set_pose(i, 0.0, 0.0, 0.0)

    def diverged(self, i: int) -> bool:
        return bool(self.status[i]) or not math.isfinite(float(self.x[i].sum()))
