"""The emulated world with wheel slip: robots launched on ice spin their wheels."""
from __future__ import annotations

import numpy as np
import pytest

from appell.emulator.world import World
from appell.simulate.wheel_slip import simulate_wheel_slip


def _ice(world, robot=0, mu=0.02):
    world.params[robot, world.compiled.parameter_names.index("mu")] = mu


def test_a_sliding_robot_moves_as_the_hybrid_run_says(monkeypatch):
    """Constant wheel torques (the firmware replaced) on ice: the world's fixed-step
    Moreau slide and the adaptive hybrid run agree on the path to a step's order."""
    world = World("amigobot", 1, wheel_slip=True)
    _ice(world)
    torque = np.array([0.3, 0.25])
    monkeypatch.setattr(world.robots[0].firmware, "step", lambda *a: torque)
    for _ in range(1000):
        world.step()
    (robot, start, end), = world.slip_intervals
    assert robot == 0 and start <= 2e-3 and end is None and world.sliding[0]
    plant = world.plant(0)
    run = simulate_wheel_slip(world.model, plant, np.zeros(5), np.zeros(5), torque, 1.0,
                              dt=0.01, sign_smoothing=0.1)
    assert run.intervals and all(iv.start == 0.0 for iv in run.intervals)
    pose = world.true_pose(0)
    assert pose[0] == pytest.approx(run.q[-1, 0], rel=0.01)
    assert pose[2] == pytest.approx(run.q[-1, 2], rel=0.02, abs=1e-3)
    # the encoders count the wheels' turns, not the ground's: spinning at different
    # speeds, they make the odometry believe in a turn the robot does not make
    assert abs(pose[2]) < 1e-3 and world.robots[0].odometry.theta > 10.0


@pytest.fixture(scope="module")
def launch():
    """Two AmigoBots told to go 0.3 m/s: robot 0 on ice (mu = 0.02, mu g = 0.2 m/s^2,
    less than its firmware's 0.3 m/s^2), robot 1 on the robot file's dry floor."""
    world = World("amigobot", 2, wheel_slip=True)
    _ice(world)
    samples = []
    for r in world.robots:
        r.firmware.enable(True)
        r.firmware.set_velocity(0.3)
    for _ in range(1500):
        world.step()
        samples.append([world.time, world.true_pose(0)[0], world.robots[0].odometry.x,
                        world.sliding[0], world.sliding[1], world.true_pose(1)[0],
                        world.robots[1].odometry.x])
    return world, np.array(samples)


def test_on_ice_the_wheels_spin_and_the_odometry_runs_ahead(launch):
    world, s = launch
    t, x, odometry, sliding, dry, x1, odometry1 = s.T
    # robot 0 alone slides, from the start; while its slip is still small it may grip
    # again for a few ms (stick-slip), and from 0.2 s on it slides without a break
    assert {iv[0] for iv in world.slip_intervals} == {0}
    assert world.slip_intervals[0][1] < 0.05
    assert all(iv[1] < 0.2 for iv in world.slip_intervals)
    assert np.all(sliding[t > 0.2] == 1) and not dry.any()
    assert odometry[-1] > x[-1] + 0.1                     # wheels turned, the robot lagged
    assert x[-1] < x1[-1] - 0.1                           # behind the robot on the dry floor
    np.testing.assert_allclose(odometry1, x1, atol=1e-9)  # which rolls, encoders exact


def test_without_wheel_slip_the_world_rolls_whatever_the_friction():
    world = World("amigobot", 1)
    _ice(world)
    world.robots[0].firmware.enable(True)
    world.robots[0].firmware.set_velocity(0.3)
    for _ in range(1000):
        world.step()
    assert not world.sliding.any() and world.slip_intervals == []
    assert world.robots[0].odometry.x == pytest.approx(world.true_pose(0)[0], abs=1e-9)


def test_a_sliding_robot_put_elsewhere_rolls_again(launch):
    world, _ = launch
    assert world.sliding[0]
    world.set_pose(0, 1.0, 2.0, 0.5)
    assert not world.sliding[0] and world.slip_intervals[-1][2] == pytest.approx(world.time)


def test_on_ice_a_move_ends_at_rest_without_the_motors_pinned():
    """MOVE 1 m on mu = 0.05 with a 1 m/s^2 profile: the wheels slide; with the rolling
    loops' gains on a free wheel the 1 ms loop banged its torque from limit to limit and
    the robot never came to rest.  Tuned for the free wheels while it slides, it stops."""
    world = World("amigobot", 1, wheel_slip=True)
    _ice(world, mu=0.05)
    fw = world.robots[0].firmware
    fw.set_limits(accel=1.0, decel=1.0)
    fw.move(1.0)
    xs = []
    for k in range(8000):
        fw.touch(world.time)
        world.step()
        if k in (5999, 7999):
            xs.append(world.true_pose(0)[0])
    assert world.slip_intervals and world.slip_intervals[0][2] is not None   # slid, rolled
    assert not world.sliding[0] and not fw.moving
    assert np.all(np.abs(world.tau[0]) < 0.2 * fw.torque_limit)
    assert abs(xs[1] - xs[0]) < 1e-4                      # at rest
    # it slid: the encoders went the metre, the ground less
    assert world.robots[0].odometry.x == pytest.approx(1.0, abs=2e-3)
    assert xs[1] < 0.99
