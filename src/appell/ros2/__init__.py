"""The emulated robots in ROS 2: RosAria's interface from a real rclpy node.

:mod:`appell.ros2.rosaria` computes what RosAria publishes and how it takes cmd_vel
(pure, no ROS needed); :mod:`appell.ros2.node` runs the nodes on rclpy (the ``ros2``
extra).  ``appell emulate --ros2`` starts them beside the robot protocol.
"""
