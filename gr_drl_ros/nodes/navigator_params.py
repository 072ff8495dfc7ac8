"""The parameter table of ``navigator_node``: declarations, the README table and the comments
of ``config/navigator.yaml`` all come from :data:`SPECS` (no rclpy here)."""

from __future__ import annotations

import math

from gr_drl_ros import paths
from gr_drl_ros.nodes.params import ParamSpec, rclpy_specs
from gr_drl_ros.nodes.stack import DEFAULT_WORLD

SPECS = (
    ParamSpec("model", paths.default_model(), "TD3 checkpoint (path, or a name under the package share dir)",
              read_only=True, doc_default=f"the shipped `{paths.DEFAULT_MODEL}`",
              doc_range="a checkpoint path or a name under the share dir", doc="TD3 checkpoint"),
    # the simulator's default world, so that sim_node and navigator_node with no parameters
    # drive in the same world and goal_name works at once
    ParamSpec("world", DEFAULT_WORLD, "world file or shipped world name; names goals for goal_name and checks "
              "the model fits its robot and laser ('' = no world)", read_only=True,
              doc_range="world name or path, `''` = none",
              doc="names the goals for `goal_name`; checks the model fits its robot and laser (the default is "
              "`sim_node`'s; `''` for a robot that is not simulated)"),
    ParamSpec("agent", "", "drive with a zoo agent instead of the TD3 model: planner, dwa or teleop, with "
              "optional :key=value,... ('' = the model)", read_only=True,
              doc_range="`''`, or `planner`, `dwa`, `teleop` with optional `:key=value,...`",
              doc="drive with an agent of the evaluation's zoo instead of the TD3 `model` (a grid planner with a "
              "pure-pursuit follower, a DWB-like local planner, a person with a joystick; docs/evaluation.md): an "
              "observed robot the recogniser was not trained as; it plans on the `world` file's map"),
    ParamSpec("agent_seed", 0, "seed of the zoo agent's habits (teleop's pauses and wrong turns)", lo=0,
              hi=2**31 - 1, read_only=True),
    ParamSpec("goal_name", "", "goal id in the world file (e.g. G3); '' = use goal_x/goal_y",
              doc_range="a goal id of `world`, or `''`", doc="the goal; `''` = `goal_x`/`goal_y` or the `goal` topic"),
    ParamSpec("goal_x", math.nan, "goal x in the odometry frame (NaN = none)", nan=True,
              doc_range="finite, or NaN = none (with `goal_y`)", doc="goal x in the odometry frame"),
    ParamSpec("goal_y", math.nan, "goal y in the odometry frame (NaN = none)", nan=True,
              doc_range="finite, or NaN = none (with `goal_x`)", doc="goal y in the odometry frame"),
    ParamSpec("goal_tolerance", 0.3, "the goal is reached below this distance (m)", lo=0.01, hi=5.0),
    ParamSpec("frame_id", "odom", "frame of goal positions and of true_goal", read_only=True,
              doc="frame of goal positions and of `true_goal`"),
    ParamSpec("enable_stamped_cmd_vel", False, "publish cmd_vel as geometry_msgs/TwistStamped (true) or "
              "geometry_msgs/Twist (false), as Nav2's parameter of that name", read_only=True,
              doc="publish `cmd_vel` as `geometry_msgs/TwistStamped` (stamped with the scan it answers, in the "
              "odometry's `child_frame_id`) or `Twist`, as Nav2's parameter of that name"),
    *rclpy_specs(),
)
