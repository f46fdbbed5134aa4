"""A ROS 2 program that is not appell: rclpy and the message packages only.

    python ros_client.py single NAMESPACE   # drive one robot, call its services, abuse it
    python ros_client.py three NAMESPACE    # three robots: each answers on its own topics

Prints one JSON document on stdout: what it sent (with the system clock's time) and
every message it received (with its header stamp).  The test decides from that.
"""
import json
import math
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import PointCloud, PointCloud2
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Empty

PATIENCE = 120.0        # s of wall time for the emulator to come up (a loaded machine)


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def yaw(q) -> float:
    return 2 * math.atan2(q.z, q.w)


class Client:
    def __init__(self, prefix: str):
        self.node = rclpy.create_node("not_appell")
        self.prefix = prefix
        self.log = {"pose": [], "ground_truth": [], "sonar": [], "cloud2": [], "motors": [],
                    "battery": [], "sent": []}
        self.node.create_subscription(Odometry, prefix + "/pose",
                                      lambda m: self._odom("pose", m), 100)
        self.node.create_subscription(Odometry, prefix + "/ground_truth",
                                      lambda m: self._odom("ground_truth", m), 100)
        self.node.create_subscription(PointCloud, prefix + "/sonar", self._sonar, 10)
        self.node.create_subscription(PointCloud2, prefix + "/sonar_pointcloud2",
                                      self._cloud2, 10)
        latched = QoSProfile(depth=5, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(Bool, prefix + "/motors_state",
                                      lambda m: self.log["motors"].append(
                                          [time.time(), bool(m.data)]), latched)
        self.node.create_subscription(Float64, prefix + "/battery_voltage",
                                      lambda m: self.log["battery"].append(m.data), 10)
        self.cmd = self.node.create_publisher(Twist, prefix + "/cmd_vel", 10)
        from std_msgs.msg import Float64MultiArray
        self.log["friction_use"] = []
        self.log["sliding"] = []
        self.node.create_subscription(Float64MultiArray, prefix + "/friction_use",
                                      lambda m: self.log["friction_use"].append(list(m.data)),
                                      10)
        self.node.create_subscription(Bool, prefix + "/wheels_sliding",
                                      lambda m: self.log["sliding"].append(bool(m.data)), 10)

    def _odom(self, key, m):
        p, t = m.pose.pose, m.twist.twist
        self.log[key].append([stamp(m), p.position.x, p.position.y, yaw(p.orientation),
                              t.linear.x, t.angular.z, m.header.frame_id, m.child_frame_id])

    def _sonar(self, m):
        self.log["sonar"].append([stamp(m), m.header.frame_id,
                                  [[p.x, p.y] for p in m.points]])

    def _cloud2(self, m):
        self.log["cloud2"].append([m.width, m.point_step, len(m.data),
                                   [f.name for f in m.fields]])

    def spin_for(self, seconds: float) -> None:
        end = time.time() + seconds
        while time.time() < end:
            rclpy.spin_once(self.node, timeout_sec=0.01)

    def wait_for(self, key: str) -> None:
        end = time.time() + PATIENCE
        while not self.log[key] and time.time() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        if not self.log[key]:
            raise SystemExit(f"no {self.prefix}/{key} in {PATIENCE} s")

    def drive(self, vx: float, wz: float, seconds: float, label: str) -> None:
        """cmd_vel at 20 Hz for ``seconds``, each send logged."""
        end = time.time() + seconds
        while True:
            msg = Twist()
            msg.linear.x, msg.angular.z = vx, wz
            self.cmd.publish(msg)
            self.log["sent"].append([time.time(), label, vx])
            if time.time() >= end:
                return
            self.spin_for(0.05)

    def call(self, service: str) -> bool:
        client = self.node.create_client(Empty, self.prefix + "/" + service)
        if not client.wait_for_service(timeout_sec=PATIENCE):
            return False
        future = client.call_async(Empty.Request())
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=30.0)
        self.log["sent"].append([time.time(), service, 0.0])
        return future.done()


def single(ns: str) -> dict:
    c = Client(ns + "/RosAria")
    c.wait_for("pose")
    c.wait_for("motors")
    c.spin_for(1.0)                                     # sonar readings come in
    c.drive(0.3, 0.0, 2.0, "drive")
    c.drive(0.0, 0.0, 0.3, "zero")
    c.spin_for(3.0)
    c.drive(0.3, 0.0, 1.5, "watchdog")                  # then silence
    c.spin_for(3.0)
    c.log["disable"] = c.call("disable_motors")
    c.spin_for(1.0)
    c.drive(0.3, 0.0, 1.0, "disabled")
    c.spin_for(1.0)
    c.log["enable"] = c.call("enable_motors")
    c.spin_for(1.0)
    for bad in (math.nan, math.inf, -math.inf, 1e9):
        c.drive(bad, 0.0, 0.25, "hostile")
    c.spin_for(1.5)
    return c.log


def three(ns: str) -> dict:
    clients = [Client(f"/{ns}{i}/RosAria") for i in range(3)]
    for c in clients:
        c.wait_for("pose")
    clients[1].drive(0.2, 0.0, 1.5, "drive")
    clients[1].drive(0.0, 0.0, 0.3, "zero")
    for c in clients:
        c.spin_for(1.0)
    names = sorted(n for n, _ in clients[0].node.get_topic_names_and_types())
    return {"topics": names, "robots": [c.log for c in clients]}


def clock(ns: str) -> dict:
    """A node on the emulator's time (use_sim_time): /clock and the pose's stamps."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    c = Client(ns + "/RosAria")
    c.node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    ticks = []
    c.node.create_subscription(Clock, "/clock", lambda m: ticks.append(
        [m.clock.sec + m.clock.nanosec * 1e-9, time.time()]), 100)
    c.wait_for("pose")
    c.spin_for(3.0)
    now = c.node.get_clock().now().nanoseconds * 1e-9
    c.log.update(clock=ticks, node_now=now, wall_now=time.time())
    return c.log


if __name__ == "__main__":
    rclpy.init()
    out = {"single": single, "three": three, "clock": clock}[sys.argv[1]](sys.argv[2] if len(sys.argv) > 2
                                                           else "")
    print(json.dumps(out))
    rclpy.shutdown()
