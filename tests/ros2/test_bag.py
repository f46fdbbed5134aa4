"""--bag: the nodes' topics as a rosbag2 (MCAP), read back with rosbags and compared with
the run log of the same run (the emulator in this process, on the simulated clock)."""
from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import pytest

rosbags = pytest.importorskip("rosbags", reason="rosbags (appell[ros2]) is not installed")

from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from appell.errors import AppellError  # noqa: E402
from appell.ros2.bag import BagRecorder, check_target  # noqa: E402
from appell.ros2.rosaria import names  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[1] / "emulator"))
from simulated import SimulatedEmulator  # noqa: E402
from test_rosaria import Script  # noqa: E402


def _record(tmp_path, robots: int = 1):
    sim = SimulatedEmulator("amigobot", robots, log_path=tmp_path / "run.csv", log_every=1)
    try:
        emu = sim.emulator
        script = Script(emu, lambda t: 0.25 if t < 1.5 else 0.0, index=robots - 1)
        recorder = BagRecorder(emu, check_target(tmp_path / "bag"), names(robots, None))
        emu.sip_listeners += [script, recorder]
        sim.sleep(3.0)
        recorder.close()
    finally:
        sim.stop()
    return recorder


def _log(path):
    with open(path, newline="") as f:
        return {(round(float(r["t"]), 3), int(r["robot"])): r for r in csv.DictReader(f)}


def test_the_bag_holds_each_sip_as_the_run_log_has_that_instant(tmp_path):
    recorder = _record(tmp_path, robots=2)
    log = _log(tmp_path / "run.csv")
    ts = get_typestore(Stores.ROS2_JAZZY)
    seen = {}
    with Reader(tmp_path / "bag") as reader:
        assert {c.topic for c in reader.connections} == {
            f"/robot{i}/RosAria/{t}" for i in (0, 1)
            for t in ("pose", "ground_truth", "battery_voltage", "motors_state")}
        for conn, t_ns, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            if not conn.topic.endswith("pose") and not conn.topic.endswith("ground_truth"):
                continue
            robot = int(conn.topic.split("/")[1][-1])
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns
            row = log[(round(t_ns * 1e-9, 3), robot)]
            p = msg.pose.pose
            truth = conn.topic.endswith("ground_truth")
            keys = ("x_m", "y_m", "beta_rad") if truth else (
                "odometry_x_m", "odometry_y_m", "odometry_theta_rad")
            assert msg.header.frame_id == ("map" if truth else f"robot{robot}/odom")
            assert msg.child_frame_id == f"robot{robot}/base_link"
            yaw = 2 * math.atan2(p.orientation.z, p.orientation.w)
            for got, key in zip((p.position.x, p.position.y, yaw), keys):
                assert got == pytest.approx(float(row[key]), rel=1e-5, abs=1e-9), key
    assert len(set(seen.values())) == 1 and recorder.messages == sum(seen.values())
    assert seen["/robot1/RosAria/pose"] >= 29                 # every SIP of 3 s
    # robot 1 was driven, robot 0 was not
    first = {i: min(k for k in log if k[1] == i) for i in (0, 1)}
    last = {i: max(k for k in log if k[1] == i) for i in (0, 1)}
    moved = [float(log[last[i]]["odometry_x_m"]) - float(log[first[i]]["odometry_x_m"])
             for i in (0, 1)]
    assert abs(moved[0]) < 1e-9 and moved[1] > 0.2


def test_a_bag_directory_that_exists_is_refused_and_left_alone(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep.txt").write_text("mine")
    with pytest.raises(AppellError, match="exists already"):
        check_target(tmp_path / "bag")
    assert (tmp_path / "bag" / "keep.txt").read_text() == "mine"
    with pytest.raises(AppellError, match="is not a directory"):
        check_target(tmp_path / "nowhere" / "bag")
