"""What the RosAria node publishes and how it takes cmd_vel, without ROS: on the
emulator's own world and, for the timing, on the simulated clock."""
from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import appell
from appell.emulator.maps import parse_map
from appell.emulator.sonar import SonarRing
from appell.emulator.world import World
from appell.robots.aria import emulator_of
from appell.ros2.rosaria import (ABSURD, WATCHDOG, Driver, command, sonar_points,
                                 yaw_quaternion)

sys.path.insert(0, str(Path(__file__).parents[1] / "emulator"))
from simulated import SimulatedEmulator  # noqa: E402

WALL_AHEAD = "2D-Map\nCairn: RobotHome 0 0 0 \"\" ICON \"Start\"\nLINES\n1000 -3000 1000 3000\n"


@pytest.mark.parametrize("theta", [0.0, 0.3, -2.0, math.pi, 5.5])
def test_the_yaw_quaternion_turns_the_x_axis_by_theta(theta):
    x, y, z, w = yaw_quaternion(theta)
    assert x == y == 0 and z * z + w * w == pytest.approx(1.0)
    # v' = q v q*, for v = (1, 0, 0): (1 - 2 z^2, 2 w z, 0)
    assert (1 - 2 * z * z, 2 * w * z) == pytest.approx((math.cos(theta), math.sin(theta)))


LIMITS = dict(top_v=0.75, top_w=math.radians(300), top_lat=0.5)


@pytest.mark.parametrize("field, args", [("linear.x", (math.nan, 0, 0)),
                                         ("angular.z", (0, 0, math.inf)),
                                         ("linear.y", (0, -math.inf, 0)),
                                         ("linear.x", (1e9, 0, 0)),
                                         ("angular.z", (0, 0, -ABSURD * 2)),
                                         ("linear.x", ("fast", 0, 0))])
def test_a_cmd_vel_that_is_not_a_speed_is_refused_naming_its_field(field, args):
    cmd = command(*args, **LIMITS, holonomic=True)
    assert cmd.refused.startswith(field) and (cmd.v, cmd.v_lat, cmd.w) == (0, 0, 0)


def test_a_cmd_vel_past_the_robots_limits_is_cut_to_them():
    cmd = command(-3.0, 0.2, 20.0, **LIMITS)
    assert not cmd.refused and cmd.clamped == ("linear.x", "angular.z")
    assert (cmd.v, cmd.v_lat, cmd.w) == (-0.75, 0.0, LIMITS["top_w"])   # y: not holonomic
    side = command(0.1, -0.9, 0.0, **LIMITS, holonomic=True)
    assert side.clamped == ("linear.y",) and (side.v, side.v_lat) == (0.1, -0.5)
    assert command(0.2, 0.0, -0.5, **LIMITS).clamped == ()


def test_the_sonar_points_lie_on_the_wall_ahead_or_at_the_transducers_range():
    """A wall 1 m ahead, MobileSim's axis model without noise: each transducer whose axis
    meets the wall within range gives a point on the wall (robot frame: x = 1 m); the
    others read the maximum range along their axis, as ARIA reports them."""
    world = World("amigobot", 1, world_map=parse_map(WALL_AHEAD, "wall.map"))
    spec = replace(emulator_of(appell.load_robot("amigobot")).sonar, model="axis", noise=0.0)
    ring = world.robots[0].sonar = SonarRing(spec, seed=1)
    while any(math.isnan(r) for r in ring.latest):
        world.step()
    points = sonar_points(spec.units, ring.latest)
    assert len(points) == len(spec.units) == 8
    hits = 0
    for (ux, uy, heading), (px, py) in zip(spec.units, points):
        c = math.cos(heading)
        along = (1.0 - ux) / c if c > 1e-9 else math.inf
        if along <= spec.max_range and abs(uy + along * math.sin(heading)) <= 3.0:
            assert px == pytest.approx(1.0, abs=1e-9), heading
            hits += 1
        else:
            assert math.hypot(px - ux, py - uy) == pytest.approx(spec.max_range)
    assert hits >= 4


class Script:
    """A RosAria node without ROS: at each SIP its driver ticks, and the script gives
    cmd_vel (forward, turn) as a function of the emulator's time (None: silence)."""

    def __init__(self, emulator, speeds, index: int = 0):
        self.robots = [index]
        self.driver = Driver(emulator.world, index, emulator.world.time)
        self.speeds, self.emulator = speeds, emulator
        self.seen: list[tuple[float, float, float]] = []    # (t, odometry x, set point)

    def on_sip(self, now, states):
        t = self.emulator.world.time
        self.driver.tick(t)
        speed = self.speeds(t)
        if speed is not None:
            assert not self.driver.cmd_vel(speed, 0.0, 0.0, t).refused
        reading = self.driver.reading(states[self.robots[0]], now)
        self.seen.append((t, reading.odometry.x, self.driver.firmware.v))


def _run(speeds, seconds: float):
    sim = SimulatedEmulator("amigobot")
    try:
        script = Script(sim.emulator, speeds)
        sim.emulator.sip_listeners.append(script)
        sim.sleep(seconds)
        return script, sim.emulator.world
    finally:
        sim.stop()


def test_cmd_vel_0_3_for_2_s_then_zero_moves_the_odometry_0_6_m():
    script, world = _run(lambda t: 0.3 if t < 2.0 else 0.0, 5.0)
    lim = world.robots[0].firmware.limits
    t = np.array([s[0] for s in script.seen])
    # the set point ramps up at accel from the first command (the first SIP) and down at
    # decel from the zero: the trapezoid's area is v T + v^2/2 (1/decel - 1/accel)
    T = t[t >= 2.0][0] - t[0]
    ramp = 0.3 ** 2 / 2 * (1 / lim.decel - 1 / lim.accel)
    x = script.seen[-1][1]
    assert x == pytest.approx(0.3 * T + ramp, abs=1e-3)
    assert abs(x - 0.6) <= abs(ramp) + 0.3 * 0.1 + 1e-3         # 0.6 m +- the ramp
    assert script.seen[-1][2] == 0.0


def test_the_watchdog_stops_the_robot_0_6_s_after_the_last_cmd_vel():
    script, _ = _run(lambda t: 0.3 if t < 1.0 else None, 3.0)
    t = np.array([s[0] for s in script.seen])
    v = np.array([s[2] for s in script.seen])
    last = t[t < 1.0][-1]
    peak = np.argmax(v)
    falling = t[peak:][np.diff(v[peak:], prepend=v[peak]) < 0]
    assert falling.size, "the robot never slowed down"
    # the stop is given at the first SIP more than 0.6 s after the last command
    assert last + WATCHDOG < falling[0] - 0.1 + 1e-9 <= last + WATCHDOG + 0.1 + 1e-9
    assert v[-1] == 0.0 and script.driver.watchdog.stopped


def test_a_refused_cmd_vel_changes_nothing_and_is_counted():
    script, world = _run(lambda t: 0.2 if t < 0.5 else None, 0.3)
    driver = script.driver
    before = world.robots[0].firmware.translation.target
    cmd = driver.cmd_vel(math.nan, 0, 0, world.time)
    assert cmd.refused and driver.refused == 1
    assert world.robots[0].firmware.translation.target == before
