"""``--bag DIR``: what the RosAria nodes publish, recorded as a rosbag2 in MCAP.

Written with ``rosbags`` (pure Python: no ROS installation needed to record or to read
it back), one connection per topic and robot, each message stamped with the emulator's
time (the robot's clock: the SIPs' and the run log's ``t``), so that a run's bag and its
log agree line by line.  The directory must not exist yet (rosbag2's rule; nothing of
the user's is overwritten); the bag is complete when the emulator stops.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..errors import AppellError
from .rosaria import Reading, reading

INSTALL = "--bag needs rosbags: pip install 'appell[ros2]'"


def _rosbags():
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:
        raise AppellError(f"{INSTALL} ({e})") from None
    return StoragePlugin, Writer, get_typestore(Stores.ROS2_JAZZY)


def check_target(path) -> Path:
    """The bag's directory, refused where it exists already or cannot be made."""
    _rosbags()
    target = Path(os.path.abspath(os.fspath(path)))
    if os.path.lexists(target):
        raise AppellError(f"--bag {path}: exists already (a bag is written into a new "
                          "directory; nothing there is replaced)")
    if not target.parent.is_dir():
        raise AppellError(f"--bag {path}: {target.parent} is not a directory")
    return target


class BagRecorder:
    """One of the emulator's SIP listeners: every robot's readings into the bag."""

    def __init__(self, emulator, path, prefixes: list[tuple[str, str]]):
        StoragePlugin, Writer, self.ts = _rosbags()
        self.emulator = emulator
        self.robots = list(range(emulator.count))
        self.prefixes = prefixes
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = []
        for ns, _ in prefixes:
            node = f"{ns}/RosAria"
            self.connections.append({
                topic: self.writer.add_connection(f"{node}/{topic}", kind, typestore=self.ts)
                for topic, kind in (("pose", "nav_msgs/msg/Odometry"),
                                    ("ground_truth", "nav_msgs/msg/Odometry"),
                                    ("battery_voltage", "std_msgs/msg/Float64"),
                                    ("motors_state", "std_msgs/msg/Bool"))})
        self.messages = 0

    def on_sip(self, now: float, states: dict) -> None:
        t_ns = int(round(self.emulator.world.time * 1e9))
        for i, state in states.items():
            self._write(i, reading(self.emulator.world, i, state, now), t_ns)

    def _write(self, i: int, r: Reading, t_ns: int) -> None:
        T, frame = self.ts.types, self.prefixes[i][1]
        stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        out = {"pose": self._odometry(r.odometry, stamp, frame + "odom", frame + "base_link"),
               "ground_truth": self._odometry(r.truth, stamp, "map", frame + "base_link"),
               "battery_voltage": T["std_msgs/msg/Float64"](data=float(r.battery)),
               "motors_state": T["std_msgs/msg/Bool"](data=bool(r.motors))}
        for topic, msg in out.items():
            conn = self.connections[i][topic]
            self.writer.write(conn, t_ns, self.ts.serialize_cdr(msg, conn.msgtype))
            self.messages += 1

    def _odometry(self, o, stamp, frame: str, child: str):
        T = self.ts.types
        vec = T["geometry_msgs/msg/Vector3"]
        qx, qy, qz, qw = o.orientation
        return T["nav_msgs/msg/Odometry"](
            header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame), child_frame_id=child,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=float(o.x), y=float(o.y), z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)),
                covariance=_zeros36()),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(x=float(o.v), y=float(o.v_lat),
                                                              z=0.0),
                                                   angular=vec(x=0.0, y=0.0, z=float(o.w))),
                covariance=_zeros36()))

    def close(self) -> None:
        if self in self.emulator.sip_listeners:
            self.emulator.sip_listeners.remove(self)
        self.writer.close()


def _zeros36():
    import numpy as np
    return np.zeros(36, dtype=np.float64)
