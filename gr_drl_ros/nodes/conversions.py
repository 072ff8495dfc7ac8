"""Conversions between ROS messages and the plain numbers the cores use.

The only module besides the ``*_node.py`` files that touches message types; it does not
import rclpy itself. Quaternion helpers are pure math.
"""

from __future__ import annotations

import math

import numpy as np

from gr_drl_ros.bags.cdr import ODOM_FINITE_FIELDS, SCAN_FINITE_FIELDS  # the same fields offline


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of a quaternion, in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


#: nanoseconds per second
NS_PER_S = 1_000_000_000
#: builtin_interfaces/Time holds ``sec`` as int32 and ``nanosec`` as uint32 in [0, 1e9)
STAMP_SEC_MIN, STAMP_SEC_MAX = -(2**31), 2**31 - 1


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time to integer nanoseconds (exact)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int, stamp) -> None:
    """Write integer nanoseconds into a builtin_interfaces/Time in place (exact).

    ``sec`` is the floor of the seconds and ``nanosec`` the remainder, so the nanoseconds carry
    into the seconds and never clamp; ``stamp_to_ns`` gives ``ns`` back.

    Raises:
        ValueError: ``ns`` is not an integer or its seconds do not fit the int32 ``sec`` field.
    """
    if isinstance(ns, bool) or not isinstance(ns, (int, np.integer)):
        raise ValueError(f"stamp nanoseconds must be an integer, got {ns!r}")
    sec, nanosec = divmod(int(ns), NS_PER_S)
    if not STAMP_SEC_MIN <= sec <= STAMP_SEC_MAX:
        raise ValueError(f"stamp {ns} ns is outside the int32 seconds range of builtin_interfaces/Time")
    stamp.sec, stamp.nanosec = sec, nanosec


def sec_to_ns(t: float) -> int:
    """Float seconds to the nearest integer nanoseconds.

    Raises:
        ValueError: ``t`` is not finite.
    """
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {t}")
    return round(t * NS_PER_S)


def stamp_to_sec(stamp) -> float:
    """builtin_interfaces/Time to float seconds (for arithmetic; compare stamps with ``stamp_to_ns``)."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float, stamp) -> None:
    """Write float seconds into a builtin_interfaces/Time in place, rounded to the nearest
    nanosecond (a remainder that rounds up to a whole second carries into ``sec``)."""
    ns_to_stamp(sec_to_ns(t), stamp)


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


def first_non_finite(names, values) -> str:
    """``'name = value'`` of the first non-finite value, else ''."""
    for name, value in zip(names, values):
        if not math.isfinite(value):
            return f"{name} = {value}"
    return ""


def odom_problem(msg) -> str:
    """Why a nav_msgs/Odometry cannot be scored ('' if it can): its first non-finite pose field,
    checked on the message (an infinite quaternion component can still convert to a finite yaw)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return first_non_finite(ODOM_FINITE_FIELDS, (p.x, p.y, p.z, q.x, q.y, q.z, q.w))


def scan_problem(msg) -> str:
    """Why a sensor_msgs/LaserScan cannot be scored ('' if it can): a non-finite range limit."""
    return first_non_finite(SCAN_FINITE_FIELDS, (msg.range_min, msg.range_max))

