"""The recogniser alone: ``recognizer_node`` on a live robot, a replayed bag or the simulator.

    ros2 launch gr_drl_ros recognizer.launch.py [namespace:=robot1] [use_sim_time:=false]
        [candidate_goals:="G1 G2 G3"] [world:=test_map_dynamic] [model:=...] [params_file:=...]
        [odom_topic:=odom] [scan_topic:=scan] [cmd_vel_topic:=cmd_vel]

It subscribes ``odom``, ``scan`` and ``cmd_vel`` (relative: in ``namespace``; the ``*_topic``
arguments remap them to what a real robot publishes, e.g. ``scan_topic:=/base_scan``) and
publishes ``goal_estimate``, ``goal_estimate/best`` and ``goal_estimate/markers``. The params
file (default: the installed ``config/recognizer.yaml``) is loaded first, then the launch
arguments that are not empty. ``use_sim_time`` defaults to false here (a real robot); the demo
and the replay pipeline set it to true.
"""

from __future__ import annotations

import re
from pathlib import Path

from gr_drl_ros.nodes.launch_util import node_executable
from gr_drl_ros.nodes.stack import DEFAULT_WORLD
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "gr_drl_ros"
#: seconds a node gets to exit after SIGINT before launch sends SIGTERM (launch's default is 5):
#: a process that imported torch takes ~6 s just to finalise the interpreter on a loaded
#: 2-core machine, and a SIGTERM during that ends it with a segfault instead of exit code 0
SIGTERM_TIMEOUT = "30"
CONFIG = Path(__file__).resolve().parent.parent / "config"


ARGUMENTS = (
    ("namespace", "", "namespace of the recogniser (and of the topics it reads and writes)"),
    ("use_sim_time", "false", "follow /clock (true for the simulator or a replayed bag)"),
    ("clock_topic", "/clock", "clock topic when use_sim_time is true (relative = in the namespace)"),
    ("candidate_goals", "", "candidate goals: ids of goals of `world`, separated by spaces or commas "
     "(sets the node's goals and goal_ids; '' = the params file's, else the node's default G1..G5 "
     "of the test map)"),
    ("world", DEFAULT_WORLD, "world file or shipped world name the candidate_goals ids are looked up in"),
    ("model", "", "TD3 checkpoint whose critic scores the goals "
     "('' = the params file's, else the shipped model)"),
    ("frame_id", "", "frame of goals and outputs when odom carries no frame_id "
     "('' = the params file's, else odom)"),
    ("action_source", "", "observed action: cmd_vel or odom_twist ('' = the params file's, else cmd_vel)"),
    ("params_file", str(CONFIG / "recognizer.yaml"), "params file of recognizer_node ('' = none)"),
    ("odom_topic", "odom", "odometry topic (nav_msgs/Odometry)"),
    ("scan_topic", "scan", "laser topic (sensor_msgs/LaserScan)"),
    ("cmd_vel_topic", "cmd_vel", "command topic (geometry_msgs/Twist, or TwistStamped with "
     "enable_stamped_cmd_vel)"),
    ("enable_stamped_cmd_vel", "", "cmd_vel is geometry_msgs/TwistStamped (true) or Twist (false) "
     "('' = the params file's, else false)"),
    ("log_level", "info", "log level (debug, info, warn, error)"),
)


def goal_parameters(world: str, ids: list[str]) -> dict:
    """The node's ``goals`` (flat x, y list) and ``goal_ids`` for goal ids of a world file.

    Raises:
        ValueError: an id the world does not have (the message lists the ones it has).
    """
    from sim_bridge.world_config import load_world  # the package's own world loader

    cfg = load_world(world)
    by_name = {g.name: g for g in cfg.goals}
    missing = [i for i in ids if i not in by_name]
    if missing:
        raise ValueError(f"candidate_goals: {missing} are not goals of world '{cfg.name}' "
                         f"(it has {sorted(by_name)})")
    if len(set(ids)) != len(ids):
        raise ValueError(f"candidate_goals: {ids} names a goal twice")
    return {"goals": [float(v) for i in ids for v in (by_name[i].x, by_name[i].y)], "goal_ids": list(ids)}


def _recognizer(context):
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context).strip()

    sim_time = arg("use_sim_time").lower() in ("true", "1", "yes", "on")
    over: dict = {"use_sim_time": sim_time}
    ids = [g for g in re.split(r"[\s,]+", arg("candidate_goals")) if g]
    if ids:
        over.update(goal_parameters(arg("world") or DEFAULT_WORLD, ids))
    for name in ("model", "action_source", "frame_id"):
        if arg(name):
            over[name] = ParameterValue(arg(name), value_type=str)
    stamped = arg("enable_stamped_cmd_vel").lower()
    if stamped:
        if stamped not in ("true", "false"):
            raise ValueError(f"launch argument 'enable_stamped_cmd_vel' must be true or false, got '{stamped}'")
        over["enable_stamped_cmd_vel"] = stamped == "true"
    remap = [(default, arg(f"{default}_topic")) for default in ("odom", "scan", "cmd_vel")
             if arg(f"{default}_topic") not in ("", default)]
    if arg("clock_topic") not in ("", "/clock"):
        remap.append(("/clock", arg("clock_topic")))
    files = [arg("params_file")] if arg("params_file") else []
    return [Node(**node_executable("recognizer_node"), name="recognizer_node", namespace=arg("namespace").strip("/"),
                 output="screen", emulate_tty=True, sigterm_timeout=SIGTERM_TIMEOUT,
                 parameters=[*files, over], remappings=remap, ros_arguments=["--log-level", arg("log_level")])]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
        OpaqueFunction(function=_recognizer),
    ])
