"""The floor of ``benchmark e2e``: a relay with ``recognizer_node``'s inputs and output and no
recogniser in between (``benchmark e2e --echo``).

It subscribes to ``odom``, ``scan`` and ``cmd_vel`` with the node's QoS, converts what it
receives as the node does (the odometry's stamp and pose, the scan's ranges as an array), and
answers each command with a ``goal_estimate`` (``sensor_msgs/JointState``, one uniform
probability per goal) stamped with the last odometry's stamp, as the node stamps an estimate
with its observation's. What ``benchmark e2e`` measures against it is the time of the ROS 2
path itself on the machine: two publications, two deliveries and two Python callbacks between
processes. Not a node of the package: no parameters, no checks of its input.

    python -m gr_drl_ros.benchmarks.echo_node [GOALS]
"""

from __future__ import annotations

import sys


def main(argv=None) -> int:
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState, LaserScan

    from gr_drl_ros.nodes import qos
    from gr_drl_ros.nodes.conversions import odom_pose, scan_ranges

    argv = sys.argv[1:] if argv is None else argv
    n_goals = int(argv[0]) if argv else 5
    rclpy.init()
    node = rclpy.create_node("e2e_echo")
    last = {"stamp": None}
    out = node.create_publisher(JointState, qos.GOAL_ESTIMATE, qos.RELIABLE_QOS)
    names = [f"g{i}" for i in range(n_goals)]

    def on_odom(msg: Odometry) -> None:
        odom_pose(msg)
        last["stamp"] = msg.header.stamp

    def on_scan(msg: LaserScan) -> None:
        scan_ranges(msg)

    def on_cmd(msg: Twist) -> None:
        if last["stamp"] is None:
            return
        est = JointState()
        est.header.stamp = last["stamp"]
        est.name = names
        est.position = [1.0 / n_goals] * n_goals
        out.publish(est)

    node.create_subscription(Odometry, qos.ODOM, on_odom, qos.RELIABLE_QOS)
    node.create_subscription(LaserScan, qos.SCAN, on_scan, qos.SENSOR_QOS)
    node.create_subscription(Twist, qos.CMD_VEL, on_cmd, qos.RELIABLE_QOS)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
