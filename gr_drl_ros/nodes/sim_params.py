"""The parameter table of ``sim_node``: declarations, checks, the README table and the comments
of ``config/sim_node.yaml`` all come from :data:`SPECS` (no rclpy here)."""

from __future__ import annotations

import math

from gr_drl_ros.nodes.params import ParamSpec, rclpy_specs
from gr_drl_ros.nodes.stack import DEFAULT_WORLD

#: the "live" column of the parameters a reset picks up
_AT_RESET = "yes (next `~/reset`)"

SPECS = (
    ParamSpec("world", DEFAULT_WORLD, "a shipped world name (test_map, test_map_dynamic, train) or a YAML file path",
              read_only=True, doc_range="shipped name (`test_map`, `test_map_dynamic`, `train`) or YAML path",
              doc="the world (the default is the demo's: the test map with moving obstacles)"),
    ParamSpec("rate_hz", 10.0, "control rate in Hz of sim time; the world steps 1/rate_hz per step "
              "(replaces the world file's dt)", lo=0.1, hi=1000.0, read_only=True,
              doc="control rate; the world steps 1/rate_hz of sim time per step (replaces the world file's dt)"),
    ParamSpec("real_time_factor", 1.0, "sim seconds per wall second; 0 = as fast as possible", lo=0.0, hi=1000.0),
    ParamSpec("seed", 0, "seed of the world's random draws; episode k uses seed + k (live: at the next ~/reset)",
              lo=0, hi=2**31 - 1, live=_AT_RESET, doc="seed of the world's draws; episode k uses seed + k"),
    ParamSpec("start_x", math.nan, "start x in m (odom frame = world frame); NaN = drawn from the start region "
              "(live: at the next ~/reset)", nan=True, live=_AT_RESET, doc_range="finite in the arena, or NaN",
              doc="start x (m); NaN = drawn from the start region"),
    ParamSpec("start_y", math.nan, "start y in m; NaN = drawn from the start region (live: at the next ~/reset)",
              nan=True, live=_AT_RESET, doc_range="finite in the arena, or NaN (with `start_x`)", doc="start y (m)"),
    ParamSpec("start_yaw", math.nan, "start heading in rad; NaN = drawn (or the middle of the world's start_yaw "
              "range when start_x/start_y are given) (live: at the next ~/reset)", nan=True, live=_AT_RESET,
              doc_range="finite or NaN", doc="start heading (rad); NaN = drawn"),
    ParamSpec("moving_obstacles", -1, "number of moving obstacles; -1 = the world's count (live: at the next ~/reset)",
              lo=-1, hi=100, live=_AT_RESET, doc="number of moving obstacles; -1 = the world's count"),
    ParamSpec("odom_frame", "odom", "frame of the odometry pose (header.frame_id of odom)", read_only=True,
              nonempty=True, doc="header.frame_id of `odom`"),
    ParamSpec("base_frame", "base_link", "robot frame (child_frame_id of odom)", read_only=True, nonempty=True,
              doc="child_frame_id of `odom`"),
    ParamSpec("laser_frame", "base_scan", "frame of the scan (at the robot centre, facing forward)", read_only=True,
              nonempty=True, doc="header.frame_id of `scan`"),
    ParamSpec("cmd_timeout", 0.5, "a cmd_vel older than this many seconds of sim time counts as zero",
              lo=0.001, hi=3600.0, doc="a `cmd_vel` older than this (s of sim time) counts as zero"),
    ParamSpec("laser_threads", 0, "threads Bullet uses to cast the laser (0 = all cores; the ranges do not "
              "depend on it)", lo=0, hi=64, read_only=True,
              doc="threads Bullet uses to cast the laser; 0 = all cores (the ranges do not depend on it)"),
    ParamSpec("enable_stamped_cmd_vel", False, "subscribe cmd_vel as geometry_msgs/TwistStamped (true) or "
              "geometry_msgs/Twist (false), as Nav2's parameter of that name", read_only=True,
              doc="subscribe `cmd_vel` as `geometry_msgs/TwistStamped` (`true`) or `Twist` (`false`), as Nav2's "
              "parameter of that name on Jazzy"),
    *rclpy_specs("the simulator publishes the clock; it must not follow one", sim_time_range="keep `false`"),
)

#: the parameters that may change while the node runs (the rest are read-only)
LIVE = tuple(s.name for s in SPECS if not s.read_only and not s.rclpy)
#: name -> default, for the node's dataclass
DEFAULTS = {s.name: s.default for s in SPECS if not s.rclpy}
