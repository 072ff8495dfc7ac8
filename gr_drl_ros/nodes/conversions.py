"""Conversions between ROS messages and the plain numbers the cores use.

The only module besides the ``*_node.py`` files that touches message types; it does not
import rclpy itself. Quaternion helpers are pure math.
"""

from __future__ import annotations

import math

import numpy as np


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of a quaternion, in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def stamp_to_sec(stamp) -> float:
    """builtin_interfaces/Time to float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float, stamp) -> None:
    """Write float seconds into a builtin_interfaces/Time in place."""
    sec = math.floor(t)
    stamp.sec = int(sec)
    stamp.nanosec = min(int(round((t - sec) * 1e9)), 999_999_999)


def odom_pose(msg) -> tuple[float, float, float]:
    """(x, y, yaw) of a nav_msgs/Odometry."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w)


def scan_ranges(msg) -> np.ndarray:
    """Ranges of a sensor_msgs/LaserScan as float64; readings outside [range_min, range_max]
    become inf (no return), as REP 117 suggests for out-of-range values."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    bad = ~np.isfinite(r) | (r < msg.range_min) | (r > msg.range_max)
    return np.where(bad, np.inf, r)
