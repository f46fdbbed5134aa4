"""The emulated firmware and world, without the network: profiles, PID, watchdog, odometry."""
from __future__ import annotations

import math

import numpy as np
import pytest

from appell.emulator.firmware import WATCHDOG, ramp
from appell.emulator.world import World


@pytest.fixture
def world():
    return World("amigobot", 1)


def run(world, seconds, keep_alive=True):
    fw = world.robots[0].firmware
    for _ in range(int(round(seconds / 1e-3))):
        if keep_alive:
            fw.touch(world.time)
        world.step()


def test_ramp_is_a_trapezoid():
    v, trace = 0.0, []
    for _ in range(200):
        v = ramp(v, 0.3, accel=0.3, decel=0.75, dt=0.01)
        trace.append(v)
    assert trace[99] == pytest.approx(0.3) and trace[49] == pytest.approx(0.15)
    for _ in range(20):
        v = ramp(v, 0.0, accel=0.3, decel=0.75, dt=0.01)
    assert v == pytest.approx(0.3 - 0.75 * 0.2)


def test_vel_300_for_two_seconds_goes_600_mm_minus_the_ramp(world):
    fw = world.robots[0].firmware
    fw.set_velocity(0.3)
    run(world, 2.0)
    x, y, beta = world.true_pose(0)
    # 1 s of ramp at 0.3 m/s^2 covers 0.15 m, then 1 s at 0.3 m/s: 0.45 m (PID lag: mm)
    assert x == pytest.approx(0.45, abs=0.005) and abs(y) < 1e-9 and abs(beta) < 1e-9
    right, left = np.array(world.wheel_speeds(0)) * world.radius
    assert right == pytest.approx(0.3, abs=1e-3) and left == pytest.approx(0.3, abs=1e-3)


def test_odometry_follows_the_rolling_wheels(world):
    fw = world.robots[0].firmware
    fw.set_velocity(0.25)
    fw.set_rot_velocity(math.radians(40))
    run(world, 4.0)
    odo = world.robots[0].odometry
    x, y, beta = world.true_pose(0)
    assert beta > 1.0                                      # it turned
    assert math.hypot(odo.x - x, odo.y - y) < 1e-5 and abs(odo.theta - beta) < 1e-9


def test_watchdog_stops_the_robot_two_seconds_after_the_last_command(world):
    fw = world.robots[0].firmware
    fw.touch(0.0)
    fw.set_velocity(0.3)
    run(world, WATCHDOG - 0.1, keep_alive=False)
    assert not fw.watchdog_tripped and world.wheel_speeds(0)[0] > 1.0
    run(world, 1.0, keep_alive=False)               # decelerating at 0.75 m/s^2 from 0.3
    assert fw.watchdog_tripped and abs(world.wheel_speeds(0)[0]) * world.radius < 0.01


def test_estop_stops_sooner_than_stop():
    def stopping_time(method):
        w = World("amigobot", 1)
        fw = w.robots[0].firmware
        fw.set_velocity(0.5)
        run(w, 3.0)
        getattr(fw, method)()
        for k in range(3000):
            fw.touch(w.time)
            w.step()
            if abs(w.wheel_speeds(0)[0]) * w.radius < 0.01:
                return k * 1e-3
        return math.inf
    estop, stop = stopping_time("emergency_stop"), stopping_time("stop")
    assert stop == pytest.approx(0.5 / 0.75, abs=0.05)    # the deceleration profile
    assert estop < 0.4 * stop


def test_vel2_drives_the_wheels_separately(world):
    world.robots[0].firmware.set_wheels(left=0.1, right=0.2)
    run(world, 2.0)
    right, left = np.array(world.wheel_speeds(0)) * world.radius
    assert right == pytest.approx(0.2, abs=1e-3) and left == pytest.approx(0.1, abs=1e-3)


def test_move_and_turn_reach_their_goals(world):
    fw = world.robots[0].firmware
    fw.move(0.5)
    run(world, 4.0)
    assert world.true_pose(0)[0] == pytest.approx(0.5, abs=0.005)
    fw.turn(math.radians(90))
    run(world, 4.0)
    assert math.degrees(world.true_pose(0)[2]) == pytest.approx(90, abs=1.0)


def test_a_blocked_wheel_stalls_with_the_torque_at_its_limit():
    w = World("amigobot", 1)
    w.compiled = w.compiled.with_parameters(m3=2000.0, Iz3=30.0)   # a robot pushing a wall
    fw = w.robots[0].firmware
    fw.set_velocity(0.5)
    run(w, 1.0)
    assert fw.stall == [True, True]
    assert np.allclose(np.abs(w.tau[0]), fw.torque_limit)


def test_disabled_motors_give_no_torque(world):
    fw = world.robots[0].firmware
    fw.set_velocity(0.3)
    run(world, 1.0)
    fw.enable(False)
    run(world, 0.01)
    assert np.all(world.tau[0] == 0.0) and not fw.motors_enabled


def test_set_pose_puts_the_robot_there_at_rest(world):
    world.set_pose(0, 1.0, -2.0, 0.5)
    assert world.true_pose(0) == (1.0, -2.0, 0.5)
    odo = world.robots[0].odometry
    assert (odo.x, odo.y, odo.theta) == (1.0, -2.0, 0.5)
