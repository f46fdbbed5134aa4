"""The RosAria node from a real ROS 2 program on the other side (rclpy with Fast DDS, in
a process of its own that imports nothing of appell), against ``appell emulate --ros2``.

Both sides run on the wall clock (ROS 2's discovery and transport are the machine's), so
the assertions are of what the messages say of each other (poses and their stamps, the
times the client sent) with bounds that a loaded machine does not break; the exact
timings (0.6 m for 2 s at 0.3 m/s, the watchdog's 0.6 s) are tested on the simulated
clock in test_rosaria.py.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import appell
from appell.robots.aria import emulator_of


HERE = Path(__file__).parent
WALL_AHEAD = "2D-Map\nCairn: RobotHome 0 0 0 \"\" ICON \"Start\"\nLINES\n3000 -3000 3000 3000\n"


def _ros_env() -> dict:
    """This environment's (the ROS 2 wheels' start-up hook has put their libraries on
    LD_LIBRARY_PATH), discovery on this host only."""
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def _has_ros() -> str:
    """Why ROS 2 cannot be used here ('' when it can)."""
    probe = subprocess.run([sys.executable, "-c", "import rclpy, nav_msgs.msg, std_srvs.srv"],
                           env=_ros_env(), capture_output=True, text=True)
    return "" if probe.returncode == 0 else (probe.stderr.strip().splitlines() or ["?"])[-1]


_WHY = _has_ros()
pytestmark = [pytest.mark.skipif(bool(_WHY), reason=f"ROS 2 (appell[ros2]) is not "
                                 f"installed: {_WHY}"), pytest.mark.slow]


def _domain(tmp_path) -> str:
    """A DDS domain of this test's own (two suites beside each other never meet)."""
    return str(10 + int.from_bytes(os.urandom(2), "big") % 200)


def _run(tmp_path, emulate: list[str], client: list[str]) -> tuple[dict, str]:
    (tmp_path / "wall.map").write_text(WALL_AHEAD)
    env = dict(_ros_env(), ROS_DOMAIN_ID=_domain(tmp_path))
    appell = Path(sys.executable).with_name("appell")
    emu = subprocess.Popen([str(appell), "emulate", *emulate, "--port", "0", "--duration",
                            "200", "--ros2"], cwd=tmp_path, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out = subprocess.run([sys.executable, str(HERE / "ros_client.py"), *client], env=env,
                             capture_output=True, text=True, timeout=600)
    finally:
        emu.terminate()
        _, emu_err = emu.communicate(timeout=60)
    assert out.returncode == 0, out.stderr[-3000:] + "\n--- emulator:\n" + emu_err[-3000:]
    return json.loads(out.stdout), emu_err


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ros2")
    return _run(tmp, ["amigobot", "--map", str(tmp / "wall.map"), "--sonar", "axis"],
                ["single"])


def _series(log, key):
    return np.array([row[:6] for row in log[key]], dtype=float)


def _sent(log, label):
    return [t for t, what, _ in log["sent"] if what == label]


def test_the_pose_is_odometry_from_odom_to_base_link_at_the_sip_rate(single):
    log, _ = single
    pose = log["pose"]
    assert {(row[6], row[7]) for row in pose} == {("odom", "base_link")}
    t = _series(log, "pose")[:, 0]
    assert np.median(np.diff(t)) == pytest.approx(0.1, abs=0.02)          # every SIP
    assert log["battery"] and all(10 < v < 16 for v in log["battery"])


def test_cmd_vel_drives_the_robot_and_its_pose_integrates_its_twist(single):
    log, _ = single
    p = _series(log, "pose")
    start, stop = _sent(log, "drive")[0], _sent(log, "zero")[0]
    assert p[:, 4].max() == pytest.approx(0.3, abs=0.003)                  # reached 0.3 m/s
    before = p[p[:, 0] < start]
    rest = p[(p[:, 0] > stop + 2.0) & (p[:, 0] < _sent(log, "watchdog")[0])]
    assert before.size and rest.size and np.all(rest[:, 4] == 0)
    moved = rest[0, 1] - before[-1, 1]
    # the trapezoid: v T + v^2/2 (1/decel - 1/accel), T between the first and the zero
    # command as sent; delivery may shift each end (a loaded machine: up to 0.15 s each)
    motion = emulator_of(appell.load_robot("amigobot"))
    ramp = 0.3 ** 2 / 2 * (1 / motion.deceleration - 1 / motion.acceleration)
    assert moved == pytest.approx(0.3 * (stop - start) + ramp, abs=0.05)
    # the odometry is the integral of the twist it reports (trapezoids over the stamps)
    seg = p[(p[:, 0] >= before[-1, 0]) & (p[:, 0] <= rest[0, 0])]
    integral = np.sum(np.diff(seg[:, 0]) * (seg[1:, 4] + seg[:-1, 4]) / 2)
    assert integral == pytest.approx(moved, abs=0.02)


def test_the_watchdog_stops_a_robot_whose_commands_stop(single):
    log, _ = single
    p = _series(log, "pose")
    last = _sent(log, "watchdog")[-1]
    after = p[p[:, 0] > last]
    moving = after[after[:, 4] > 0.29]
    # still at full speed past the last command (the watchdog waits 0.6 s), then at rest
    assert moving.size and moving[-1, 0] > last + 0.45
    still = after[(after[:, 0] > last + 2.0)]
    assert still.size and np.all(still[:, 4] == 0)


def test_the_motors_services_switch_the_motors_and_a_disabled_robot_stays(single):
    log, _ = single
    assert log["disable"] and log["enable"]
    states = [on for _, on in log["motors"]]
    assert states[0] is True and False in states and states[-1] is True
    p = _series(log, "pose")
    disabled = _sent(log, "disabled")
    during = p[(p[:, 0] > disabled[0]) & (p[:, 0] < disabled[-1] + 0.5)]
    assert during.size and np.ptp(during[:, 1]) < 1e-6


def test_hostile_cmd_vel_never_moves_the_robot(single):
    log, err = single
    p = _series(log, "pose")
    hostile = _sent(log, "hostile")
    during = p[p[:, 0] > hostile[0]]
    assert during.size and np.ptp(during[:, 1]) < 1e-6 and np.all(np.isfinite(during))
    assert "cmd_vel refused: linear.x = nan is not finite" in err
    assert "linear.x = 1e+09 is past any speed" in err


def test_the_sonar_points_lie_on_the_wall_ahead(single):
    """The wall 3 m ahead at the start, MobileSim's axis model (``--sonar axis``): each
    forward transducer's point, in the robot's frame, is where its axis meets the wall,
    x = 3 m (within the 1 mm noise)."""
    log, _ = single
    start = _sent(log, "drive")[0]
    frame, points = next((f, pts) for t, f, pts in reversed(log["sonar"]) if t < start)
    assert frame == "sonar" and len(points) == 8
    ahead = [x for x, y in points if x > 1.0]
    assert len(ahead) == 4 and all(abs(x - 3.0) < 0.01 for x in ahead), points
    width, step, size, fields = log["cloud2"][-1]
    assert (step, size, fields) == (12, 12 * width, ["x", "y", "z"])


def test_ground_truth_and_odometry_agree_when_no_wheel_slides(single):
    log, _ = single
    pose, truth = _series(log, "pose"), _series(log, "ground_truth")
    assert {row[6] for row in log["ground_truth"]} == {"map"}
    common = np.intersect1d(pose[:, 0], truth[:, 0])
    assert common.size > 20
    a = pose[np.isin(pose[:, 0], common)]
    b = truth[np.isin(truth[:, 0], common)]
    assert np.max(np.hypot(a[:, 1] - b[:, 1], a[:, 2] - b[:, 2])) < 2e-3


def test_three_robots_in_a_namespace_each_answer_on_their_own_topics(tmp_path):
    out, _ = _run(tmp_path, ["amigobot", "--robots", "3", "--namespace", "r"], ["three", "r"])
    for i in range(3):
        assert f"/r{i}/RosAria/pose" in out["topics"] and f"/r{i}/RosAria/cmd_vel" in out["topics"]
    moved = []
    for i, log in enumerate(out["robots"]):
        assert {(row[6], row[7]) for row in log["pose"]} == {(f"r{i}/odom", f"r{i}/base_link")}
        p = _series(log, "pose")
        moved.append(p[-1, 1] - p[0, 1])
    assert moved[1] > 0.2 and abs(moved[0]) < 1e-6 and abs(moved[2]) < 1e-6


def test_under_speedup_clock_carries_the_emulators_time_and_the_stamps_follow_it(tmp_path):
    """--speedup 4: /clock is the emulator's time, the poses are stamped with it, and a
    node with use_sim_time reads it as its own clock."""
    log, _ = _run(tmp_path, ["amigobot", "--speedup", "4"], ["clock"])
    clock = np.array(log["clock"])
    assert len(clock) > 10 and np.all(np.diff(clock[:, 0]) > 0)
    sim = clock[:, 0]
    stamps = _series(log, "pose")[:, 0]
    assert stamps.max() < 1e6                     # the emulator's seconds, not the epoch's
    assert np.all(np.isin(np.round(stamps, 6), np.round(sim, 6))) or \
        np.all((stamps >= sim.min() - 0.2) & (stamps <= sim.max() + 0.2))
    assert sim.min() <= log["node_now"] <= sim.max() + 1.0
    # the emulator's time outran the wall clock (4 times, less what a loaded machine takes)
    assert (sim[-1] - sim[0]) > 1.5 * (clock[-1, 1] - clock[0, 1])


def test_the_friction_use_of_each_wheel_comes_and_nothing_slides_on_a_rolling_run(single):
    """appell's own topics: |T| / (mu N) per wheel (inside the cone: below 1 while the
    robot rolls at 0.3 m/s), and wheels_sliding false throughout without --wheel-slip."""
    log, _ = single
    use = np.array(log["friction_use"])
    assert use.ndim == 2 and use.shape[0] >= 3 and use.shape[1] == 2
    assert np.all(np.isfinite(use)) and np.all((use >= 0) & (use < 1))
    assert log["sliding"] and not any(log["sliding"])
