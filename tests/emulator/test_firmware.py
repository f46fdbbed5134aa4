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
    # 1 s of ramp at 0.3 m/s^2 covers 0.15 m, then 1 s at 0.3 m/s: 0.45 m, less the
    # wheel loops' lag behind their set points (25 ms at 0.3 m/s: 7.5 mm)
    lag = fw.gains.lag
    assert x == pytest.approx(0.45 - lag * 0.3, abs=1e-3) and abs(y) < 1e-9 and abs(beta) < 1e-9
    right, left = world.side_speeds(0)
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
    assert fw.watchdog_tripped and abs(world.side_speeds(0)[0]) < 0.01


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
            if abs(w.side_speeds(0)[0]) < 0.01:
                return k * 1e-3
        return math.inf
    estop, stop = stopping_time("emergency_stop"), stopping_time("stop")
    assert stop == pytest.approx(0.5 / 0.75, abs=0.05)    # the deceleration profile
    assert estop < 0.4 * stop


def test_vel2_drives_the_wheels_separately(world):
    world.robots[0].firmware.set_wheels(left=0.1, right=0.2)
    run(world, 2.0)
    right, left = world.side_speeds(0)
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


# -- two channels: a translation and a rotation command act together -------------------

TRANSLATION = {"VEL": ("set_velocity", 0.2), "MOVE": ("move", 0.5)}
ROTATION = {"RVEL": ("set_rot_velocity", math.radians(20)),
            "HEAD": ("head", math.radians(45)), "DHEAD": ("turn", math.radians(-30)),
            "DCHEAD": ("turn_from_setpoint", math.radians(60))}


def _measured(world):
    """(forward speed m/s, turn rate rad/s) from the wheels."""
    right, left = world.side_speeds(0)
    return (right + left) / 2, (right - left) / (2 * world.half_track)


@pytest.mark.parametrize("rotation", ROTATION)
@pytest.mark.parametrize("translation", TRANSLATION)
@pytest.mark.parametrize("rotation_first", [False, True])
def test_a_translation_and_a_rotation_command_act_together(world, translation, rotation,
                                                           rotation_first):
    """As on the robot and in MobileSim: neither command cancels the other, in either
    order (ARIA sends both every cycle)."""
    fw = world.robots[0].firmware
    commands = [TRANSLATION[translation], ROTATION[rotation]]
    for method, value in commands[::-1] if rotation_first else commands:
        getattr(fw, method)(value)
    run(world, 6.0)
    v, w = _measured(world)
    odo = world.robots[0].odometry
    if translation == "VEL":
        assert v == pytest.approx(0.2, abs=2e-3)
    else:
        assert fw.travelled == pytest.approx(0.5, abs=2e-3) and abs(v) < 1e-3
    if rotation == "RVEL":
        assert w == pytest.approx(math.radians(20), abs=math.radians(0.5))
    else:
        goal = ROTATION[rotation][1]
        assert math.degrees(odo.theta) == pytest.approx(math.degrees(goal), abs=0.5)
        assert abs(w) < math.radians(0.5)


def test_dchead_adds_to_the_last_heading_setpoint_not_to_the_heading(world):
    fw = world.robots[0].firmware
    fw.head(math.radians(30))
    run(world, 0.2)                       # still far from 30 degrees
    fw.turn_from_setpoint(math.radians(30))
    run(world, 5.0)
    assert math.degrees(world.robots[0].odometry.theta) == pytest.approx(60, abs=0.5)


def test_head_turns_the_short_way_round(world):
    fw = world.robots[0].firmware
    fw.head(math.radians(-90))
    run(world, 0.5)
    assert _measured(world)[1] < 0                          # clockwise, not 270 degrees left
    run(world, 5.0)
    assert math.degrees(world.robots[0].odometry.theta) == pytest.approx(-90, abs=0.5)


def test_stop_ends_both_channels_and_vel2_takes_both(world):
    fw = world.robots[0].firmware
    fw.move(2.0)
    fw.head(math.radians(90))
    run(world, 1.0)
    fw.stop()
    run(world, 3.0)
    assert np.allclose(world.wheel_speeds(0), 0, atol=1e-3)
    travelled, heading = fw.travelled, world.robots[0].odometry.theta
    run(world, 2.0)                                          # the goals are gone
    assert fw.travelled == pytest.approx(travelled, abs=1e-4)
    assert world.robots[0].odometry.theta == pytest.approx(heading, abs=1e-4)
    fw.set_velocity(0.2)
    fw.set_wheels(left=0.1, right=0.1)                       # VEL2 overrides VEL
    run(world, 3.0)
    assert _measured(world)[0] == pytest.approx(0.1, abs=1e-3)
    fw.set_rot_velocity(math.radians(10))                    # back to the channels: smooth
    run(world, 0.01)
    assert _measured(world)[0] == pytest.approx(0.1, abs=2e-3)
    run(world, 3.0)
    v, w = _measured(world)
    assert v == pytest.approx(0.1, abs=2e-3) and w == pytest.approx(math.radians(10), abs=1e-3)


# -- a holonomic base: the lateral channel (LATVEL) -------------------------------------

@pytest.fixture(scope="module")
def holonomic_worlds():
    return {name: World(name, 1) for name in ("mecanum4", "kiwi3")}


@pytest.fixture(params=["mecanum4", "kiwi3"])
def holonomic(request, holonomic_worlds):
    world = holonomic_worlds[request.param]
    world.set_pose(0, 0.0, 0.0, 0.0)
    world.new_session(0)
    return world


def test_latvel_strafes_on_a_trapezoid_with_the_odometry_following(holonomic):
    world = holonomic
    fw = world.robots[0].firmware
    lim = fw.limits
    assert fw.set_lat_velocity(0.2)
    run(world, 3.0)
    # 3 s at 0.2 m/s less the ramp at the lateral acceleration (less the PID's lag)
    expected = 0.2 * 3.0 - 0.2 ** 2 / (2 * lim.lat_accel)
    x, y, theta = world.true_pose(0)
    assert expected - 0.02 < y < expected + 1e-3, (y, expected)
    assert abs(x) < 2e-3 and abs(theta) < 2e-3
    v, lateral, w = world.body_velocity(0)
    assert lateral == pytest.approx(0.2, rel=0.01) and abs(v) < 2e-3 and abs(w) < 1e-2
    odo = world.robots[0].odometry
    assert math.hypot(odo.x - x, odo.y - y) < 1e-6 and abs(odo.theta - theta) < 1e-6


def test_translation_lateral_and_rotation_act_together(holonomic):
    world = holonomic
    fw = world.robots[0].firmware
    fw.set_velocity(0.2)
    fw.set_lat_velocity(-0.1)
    fw.set_rot_velocity(0.5)
    run(world, 2.5)
    assert world.body_velocity(0) == pytest.approx([0.2, -0.1, 0.5], rel=0.02, abs=2e-3)
    assert fw.moving
    fw.stop()
    run(world, 1.5)
    assert np.allclose(world.body_velocity(0), 0.0, atol=2e-3) and not fw.moving


def test_latvel_is_held_to_its_limit(holonomic):
    world = holonomic
    fw = world.robots[0].firmware
    fw.set_lat_velocity(5.0)
    assert fw.lateral.target == fw.limits.max_lat_velocity < 5.0


def test_a_differential_drive_ignores_latvel(world):
    fw = world.robots[0].firmware
    assert not fw.set_lat_velocity(0.3)
    run(world, 1.0)
    assert np.allclose(world.body_velocity(0), 0.0, atol=1e-9)
    assert world.true_pose(0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
