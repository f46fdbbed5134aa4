"""The wheel-speed loops tuned from each robot's model: no overshoot, no roll-back, goals
reached and not passed, and no effort held once the robot stops against a wall or its
client leaves (issue 23, section 2)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from appell.emulator.firmware import PID
from appell.emulator.maps import parse_map
from appell.emulator.tuning import Gains, mode_inertias, wheel_gains
from appell.emulator.world import PHYSICS_DT, World

#: every built-in the emulator drives (the car, tricycle and tractor steer or pull)
DRIVEN = ["amigobot", "amigobot_castor", "pioneer3dx", "mecanum4", "kiwi3"]


def run(world, seconds, record=None):
    fw = world.robots[0].firmware
    out = []
    for _ in range(int(round(seconds / PHYSICS_DT))):
        fw.touch(world.time)
        world.step()
        if record is not None:
            out.append(record(world))
    return np.array(out)


@pytest.fixture(scope="module", params=DRIVEN)
def robot(request):
    return request.param


def forward(world):
    return world.body_velocity(0)[0]


def test_a_velocity_step_has_no_overshoot_and_stop_no_roll_back(robot):
    world = World(robot, 1)
    fw = world.robots[0].firmware
    fw.set_velocity(0.25)
    rising = run(world, 3.0, forward)
    assert rising[-1] == pytest.approx(0.25, rel=1e-3)           # it gets there
    assert rising.max() <= 0.25 * 1.02                            # <= 2 % overshoot
    assert np.all(np.diff(rising) > -1e-6)                        # and never dips back
    fw.stop()
    falling = run(world, 3.0, forward)
    assert abs(falling[-1]) < 1e-4
    assert falling.min() > -1e-4                                  # no roll-back
    assert np.all(np.diff(falling) < 1e-6)


def test_move_stops_at_its_goal_without_passing_it(robot):
    world = World(robot, 1)
    fw = world.robots[0].firmware
    fw.move(1.0)
    x = run(world, 8.0, lambda w: w.true_pose(0)[0])
    assert x[-1] == pytest.approx(1.0, abs=1e-3)
    assert x.max() <= 1.0 + 1e-3
    assert not fw.moving


def test_a_turn_stops_at_its_heading_without_passing_it(robot):
    world = World(robot, 1)
    fw = world.robots[0].firmware
    fw.turn(math.radians(90))
    heading = run(world, 8.0, lambda w: w.true_pose(0)[2])
    assert math.degrees(heading[-1]) == pytest.approx(90, abs=0.2)
    assert math.degrees(heading.max()) <= 90.2


def test_the_heaviest_mode_follows_its_set_point_as_a_first_order_lag():
    # the loop's transfer function from r to w is wn / (s + wn) for the mode it is tuned
    # for: a unit step reaches 1 - 1/e after 1/wn (independent of the gains' formula:
    # stepping the loop on the plant J dw/dt = tau)
    heaviest, lightest = 0.1, 0.05
    gains = wheel_gains(heaviest, lightest, PHYSICS_DT)
    wn = 2 * gains.ki / gains.kp
    pid, w, dt = PID(gains, limit=1e9), 0.0, 1e-5
    trace = []
    for _ in range(int(5 / wn / dt)):
        tau, _ = pid(1.0, w, dt)
        w += tau / heaviest * dt
        trace.append(w)
    trace = np.array(trace)
    k = int(round(1 / wn / dt))
    assert trace[k] == pytest.approx(1 - math.exp(-1), abs=2e-3)
    assert trace.max() <= 1.0 + 1e-6
    # the lighter mode (half the inertia): overdamped, still no overshoot
    pid, w = PID(gains, limit=1e9), 0.0
    for _ in range(int(20 / wn / dt)):
        tau, _ = pid(1.0, w, dt)
        w += tau / lightest * dt
        assert w <= 1.0 + 1e-6
    assert w == pytest.approx(1.0, abs=1e-3)


def _straight_and_turning_inertias(plant, wheels, tau=0.1):
    """Each wheel's inertia in a straight push (equal torques) and a turn on the spot
    (opposite ones), from the model's forward dynamics at rest: tau / (wheel's u-dot)."""
    q, u = np.zeros(plant.n), np.zeros(plant.m)
    out = []
    for torques in ([tau, tau], [tau, -tau]):
        qdot, udot = plant.forward_dynamics(q, u, torques)
        rates = np.column_stack([plant.qdot(q, e) for e in np.eye(plant.m)])[wheels] @ udot
        out.append(tau / abs(rates[0]))
    return out


def test_the_modes_inertias_are_the_robots_own():
    # a symmetric differential drive's modes are driving straight and turning on the spot
    world = World("amigobot", 1)
    straight, turning = _straight_and_turning_inertias(world.compiled, world.wheels)
    heaviest, lightest = mode_inertias(world.compiled, world.wheels)
    assert (heaviest, lightest) == pytest.approx((max(straight, turning),
                                                  min(straight, turning)), rel=1e-9)
    # straight on, both wheels push the robot's mass m: m a = 2 tau / r, so each wheel
    # sees m r^2 / 2 more for a payload of m on top (r: 1 / a wheel's rate per m/s)
    world.set_payload(0, 10.0)
    loaded, _ = _straight_and_turning_inertias(world.plant(0), world.wheels)
    r = 1 / abs(world.drive.to_wheels[0, 0])
    assert loaded - straight == pytest.approx(10.0 * r ** 2 / 2, rel=1e-6)
    # and the firmware was tuned again for the heavier robot
    assert world.robots[0].firmware.gains == wheel_gains(
        *mode_inertias(world.plant(0), world.wheels), PHYSICS_DT)
    assert world.robots[0].firmware.gains.kp > wheel_gains(heaviest, lightest,
                                                           PHYSICS_DT).kp


def test_gains_respect_the_firmware_step_for_widely_different_modes():
    gains = wheel_gains(1.0, 1e-3, PHYSICS_DT)            # modes 1000x apart
    wn = 2 * gains.ki / gains.kp
    fastest = 2 * 1000 * wn                                # the light mode's fast pole
    assert fastest * PHYSICS_DT <= 0.2 + 1e-12
    assert isinstance(gains, Gains)


WALL_AHEAD = """2D-Map
LineMinPos: 1000 -1000
LineMaxPos: 1000 1000
NumLines: 1
Cairn: RobotHome 0 0 0 "" ICON "start"
LINES
1000 -1000 1000 1000
DATA
"""


def test_a_robot_stopped_against_a_wall_lets_go():
    world = World("amigobot", 1, world_map=parse_map(WALL_AHEAD))
    fw = world.robots[0].firmware
    fw.set_velocity(0.3)
    run(world, 6.0)
    assert fw.stall == [True, True]                        # pushing at the limit
    assert np.allclose(np.abs(world.tau[0]), fw.torque_limit)
    fw.stop()
    run(world, 2.0)
    assert np.all(world.tau[0] == 0.0)                     # no effort held
    collisions = world.robots[0].collisions
    run(world, 1.0)
    assert world.robots[0].collisions == collisions        # and it no longer pushes


def test_a_client_gone_leaves_the_motors_idle_once_at_rest():
    world = World("amigobot", 1)
    fw = world.robots[0].firmware
    fw.set_velocity(0.3)
    run(world, 2.0)
    fw.end_session()
    speeds = run(world, 3.0, forward)
    assert speeds.min() > -1e-4 and abs(speeds[-1]) < 1e-4   # it decelerated to rest
    assert np.all(world.tau[0] == 0.0) and all(p.integral == 0.0 for p in fw.pids)
