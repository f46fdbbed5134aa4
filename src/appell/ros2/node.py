"""A ROS 2 node per emulated robot with RosAria's interface, on a real rclpy.

The node's names are RosAria's: private topics of a node ``RosAria`` (``/RosAria/pose``,
``/RosAria/cmd_vel``, ...; with several robots, or ``namespace``, each node lives in its
own namespace: ``/r0/RosAria/pose``), frames ``odom`` -> ``base_link`` (``r0/odom``,
``r0/base_link`` in a namespace, so that two robots' frames differ).  What is published
is computed by :class:`appell.ros2.rosaria.Driver`; this module puts it into messages.

ROS runs in its own thread (an rclpy executor); the emulator's asyncio loop owns the
world.  A message that arrives (cmd_vel, a service call) is handed to the loop
(``call_soon_threadsafe``) and applied there, between two physics slices; messages are
published from the loop at each SIP.  DDS discovery stays on this host unless the user
set ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (ROS 2's own variable) before starting.
"""
from __future__ import annotations

import asyncio
import importlib
import logging
import os
import struct
import threading
from types import SimpleNamespace

from ..errors import AppellError
from .rosaria import WATCHDOG, Driver, Reading, names

log = logging.getLogger("appell.emulator")

INSTALL = ("ROS 2 is not installed for this Python: pip install 'appell[ros2]' "
           "(docs/ros2.md)")
#: RosAria's queue depths
DEPTH = {"pose": 1000, "sonar": 50, "battery_voltage": 1000, "motors_state": 5,
         "ground_truth": 100, "friction_use": 10, "wheels_sliding": 10}
#: SIPs between two recoveries of the friction forces (a few ms of work each, in a thread)
FRICTION_EVERY = 10


#: the message and service types the node uses: name -> module
TYPES = {"Point32": "geometry_msgs.msg", "Twist": "geometry_msgs.msg",
         "Odometry": "nav_msgs.msg", "PointCloud": "sensor_msgs.msg",
         "PointCloud2": "sensor_msgs.msg", "PointField": "sensor_msgs.msg",
         "Bool": "std_msgs.msg", "Float64": "std_msgs.msg", "Empty": "std_srvs.srv",
         "SingleThreadedExecutor": "rclpy.executors", "DurabilityPolicy": "rclpy.qos",
         "QoSProfile": "rclpy.qos", "Time": "builtin_interfaces.msg",
         "Clock": "rosgraph_msgs.msg", "Float64MultiArray": "std_msgs.msg"}


def _ros() -> SimpleNamespace:
    """rclpy and the types of :data:`TYPES`, or the one error that says what to install."""
    try:
        ros = SimpleNamespace(rclpy=importlib.import_module("rclpy"))
        for name, module in TYPES.items():
            setattr(ros, name, getattr(importlib.import_module(module), name))
    except ImportError as e:           # a wheel missing, or its libraries not found
        raise AppellError(f"--ros2: {INSTALL} ({e})") from None
    return ros


def require() -> None:
    """Raise the error that says what to install when ROS 2 cannot be imported."""
    _ros()


class RosBridge:
    """Every robot of ``emulator`` as a RosAria node; :meth:`start` in the running loop,
    :meth:`stop` at the end.  It is one of the emulator's ``sip_listeners``."""

    def __init__(self, emulator, namespace: str | None = None, timeout: float = WATCHDOG,
                 sim_time: bool = False):
        """``sim_time``: stamp the messages with the emulator's time (its clock is not
        the machine's: --speedup), not the machine's clock."""
        self.sim_time = sim_time
        self.ros = _ros()
        self.emulator = emulator
        self.robots = list(range(emulator.count))
        self.names = names(emulator.count, namespace)
        self.drivers = [Driver(emulator.world, i, emulator.world.time, timeout)
                        for i in self.robots]
        self.loop = None
        self.nodes, self.pubs = [], []
        self._motors: list[bool | None] = [None] * emulator.count
        self._sips, self._job = 0, None         # the friction recovery's turn, and its job
        self._thread = None

    # -- life cycle ------------------------------------------------------------------
    def start(self) -> None:
        R = self.ros
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.loop = asyncio.get_running_loop()
        self.context = R.rclpy.Context()
        R.rclpy.init(context=self.context)
        self.executor = R.SingleThreadedExecutor(context=self.context)
        latched = R.QoSProfile(depth=DEPTH["motors_state"],
                                  durability=R.DurabilityPolicy.TRANSIENT_LOCAL)
        for i, (ns, _) in enumerate(self.names):
            node = R.rclpy.create_node("RosAria", namespace=ns or None,
                                          context=self.context)
            pubs = {"pose": node.create_publisher(R.Odometry, "~/pose", DEPTH["pose"]),
                    "ground_truth": node.create_publisher(R.Odometry, "~/ground_truth",
                                                          DEPTH["ground_truth"]),
                    "battery_voltage": node.create_publisher(R.Float64, "~/battery_voltage",
                                                             DEPTH["battery_voltage"]),
                    "motors_state": node.create_publisher(R.Bool, "~/motors_state", latched),
                    # appell's own: each wheel's |T| / (mu N), and whether a wheel slides
                    "friction_use": node.create_publisher(R.Float64MultiArray, "~/friction_use",
                                                          DEPTH["friction_use"]),
                    "wheels_sliding": node.create_publisher(R.Bool, "~/wheels_sliding",
                                                            DEPTH["wheels_sliding"])}
            if self.emulator.world.robots[i].sonar is not None:
                pubs["sonar"] = node.create_publisher(R.PointCloud, "~/sonar", DEPTH["sonar"])
                pubs["sonar_pointcloud2"] = node.create_publisher(
                    R.PointCloud2, "~/sonar_pointcloud2", DEPTH["sonar"])
            node.create_subscription(R.Twist, "~/cmd_vel",
                                     lambda msg, i=i: self._hand(self._cmd_vel, i, msg), 1)
            node.create_service(R.Empty, "~/enable_motors",
                                lambda req, resp, i=i: self._service(i, True, resp))
            node.create_service(R.Empty, "~/disable_motors",
                                lambda req, resp, i=i: self._service(i, False, resp))
            self.executor.add_node(node)
            self.nodes.append(node)
            self.pubs.append(pubs)
            log.info("robot %d: ROS 2 node %s", i, node.get_fully_qualified_name())
        # under --speedup the emulator's time is not the machine's: /clock carries it, for
        # the nodes with use_sim_time (one publisher, on the first robot's node)
        self.clock = (self.nodes[0].create_publisher(R.Clock, "/clock", 10)
                      if self.sim_time else None)
        self.emulator.sip_listeners.append(self)
        self._thread = threading.Thread(target=self._spin, name="appell-ros2", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception as e:          # the context shut down under it: the end
            if self.context.ok():
                log.warning("ROS 2 executor stopped: %s", e)

    def stop(self) -> None:
        if self in self.emulator.sip_listeners:
            self.emulator.sip_listeners.remove(self)
        if self._thread is None:
            return
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()
        self.ros.rclpy.shutdown(context=self.context)
        self._thread.join(timeout=2.0)
        self._thread = None

    # -- in: from the executor's thread to the loop ----------------------------------
    def _hand(self, fn, *args) -> None:
        try:
            self.loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:            # the loop has closed: the emulator is stopping
            pass

    def _cmd_vel(self, i: int, msg) -> None:
        cmd = self.drivers[i].cmd_vel(msg.linear.x, msg.linear.y, msg.angular.z,
                                      self.emulator.world.time)
        if cmd.refused:
            log.info("robot %d: cmd_vel refused: %s", i, cmd.refused)

    def _service(self, i: int, on: bool, response):
        self._hand(self.drivers[i].enable_motors, on)
        return response

    # -- out: at each SIP, from the loop ------------------------------------------------
    def on_sip(self, now: float, states: dict) -> None:
        if self.clock is not None:
            self.clock.publish(self.ros.Clock(clock=self._sim_stamp()))
        self._friction()
        for i, state in states.items():
            driver = self.drivers[i]
            driver.tick(self.emulator.world.time)
            self._publish(i, driver.reading(state, now))

    def _publish(self, i: int, reading: Reading) -> None:
        R, pubs, prefix = self.ros, self.pubs[i], self.names[i][1]
        if self.sim_time:
            stamp = self._sim_stamp()
        else:
            stamp = self.nodes[i].get_clock().now().to_msg()
        pubs["pose"].publish(self._odometry(reading.odometry, stamp, prefix + "odom",
                                            prefix + "base_link"))
        pubs["ground_truth"].publish(self._odometry(reading.truth, stamp, "map",
                                                    prefix + "base_link"))
        pubs["battery_voltage"].publish(R.Float64(data=float(reading.battery)))
        world = self.emulator.world
        pubs["wheels_sliding"].publish(R.Bool(data=bool(world.wheel_slip and world.sliding[i])))
        if self._motors[i] != reading.motors:           # latched: on change only
            self._motors[i] = reading.motors
            pubs["motors_state"].publish(R.Bool(data=bool(reading.motors)))
        if reading.sonar is not None and "sonar" in pubs:
            cloud = R.PointCloud()
            cloud.header.stamp, cloud.header.frame_id = stamp, prefix + "sonar"
            cloud.points = [R.Point32(x=float(x), y=float(y), z=0.0) for x, y in reading.sonar]
            pubs["sonar"].publish(cloud)
            pubs["sonar_pointcloud2"].publish(self._cloud2(reading.sonar, stamp, prefix + "sonar"))

    def _friction(self) -> None:
        """Every FRICTION_EVERY SIPs, the friction forces recovered from the model in a
        worker thread (as the live view does); each robot's friction_use when they come."""
        from ..emulator.view import friction_use
        self._sips += 1
        job = self._job
        if job is not None and job.done():
            self._job = None
            try:
                use = job.result()
            except Exception:           # a recovery that failed: no message, no crash
                use = None
            if use is not None:
                for i in self.robots:
                    self.pubs[i]["friction_use"].publish(
                        self.ros.Float64MultiArray(data=[float(u) for u in use[i]]))
        if self._job is None and self._sips % FRICTION_EVERY == 0:
            self._job = self.loop.run_in_executor(None, friction_use, self.emulator.world)

    def _sim_stamp(self):
        ns = int(round(self.emulator.world.time * 1e9))
        return self.ros.Time(sec=ns // 10**9, nanosec=ns % 10**9)

    def _odometry(self, o, stamp, frame: str, child: str):
        msg = self.ros.Odometry()
        msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, frame, child
        p = msg.pose.pose
        p.position.x, p.position.y = float(o.x), float(o.y)
        qx, qy, qz, qw = o.orientation
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = qx, qy, qz, qw
        t = msg.twist.twist
        t.linear.x, t.linear.y, t.angular.z = float(o.v), float(o.v_lat), float(o.w)
        return msg

    def _cloud2(self, points, stamp, frame: str):
        R = self.ros
        msg = R.PointCloud2()
        msg.header.stamp, msg.header.frame_id = stamp, frame
        msg.height, msg.width = 1, len(points)
        msg.fields = [R.PointField(name=n, offset=4 * k, datatype=R.PointField.FLOAT32,
                                      count=1) for k, n in enumerate("xyz")]
        msg.is_bigendian, msg.point_step = False, 12
        msg.row_step, msg.is_dense = 12 * len(points), True
        msg.data = b"".join(struct.pack("<fff", x, y, 0.0) for x, y in points)
        return msg
