"""The recogniser alone: ``recognizer_node`` on a live robot, a replayed bag or the simulator.

    ros2 launch gr_drl_ros recognizer.launch.py [namespace:=robot1] [use_sim_time:=false]
        [candidate_goals:="G1 G2 G3"] [world:=test_map] [model:=...] [params_file:=...]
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

from ament_index_python.packages import PackageNotFoundError, get_package_prefix
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "gr_drl_ros"
CONFIG = Path(__file__).resolve().parent.parent / "config"


def _exe(name: str) -> dict:
    """``Node`` kwargs for one of this package's executables (ament index, else PATH)."""
    try:
        get_package_prefix(PACKAGE)
        return {"package": PACKAGE, "executable": name}
    except PackageNotFoundError:  # venv with `pip install -e .`: executables are in .venv/bin
        return {"executable": name}


ARGUMENTS = (
    ("namespace", "", "namespace of the recogniser (and of the topics it reads and writes)"),
    ("use_sim_time", "false", "follow /clock (true for the simulator or a replayed bag)"),
    ("clock_topic", "/clock", "clock topic when use_sim_time is true (relative = in the namespace)"),
    ("candidate_goals", "", "candidate goal ids of the world, separated by spaces or commas "
     "('' = the params file's, else every goal of the world)"),
    ("world", "", "world file or shipped world name the goal ids come from ('' = the params file's)"),
    ("model", "", "TD3 checkpoint whose critic scores the goals ('' = the shipped model)"),
    ("params_file", str(CONFIG / "recognizer.yaml"), "params file of recognizer_node ('' = none)"),
    ("odom_topic", "odom", "odometry topic (nav_msgs/Odometry)"),
    ("scan_topic", "scan", "laser topic (sensor_msgs/LaserScan)"),
    ("cmd_vel_topic", "cmd_vel", "command topic (geometry_msgs/Twist)"),
    ("log_level", "info", "log level (debug, info, warn, error)"),
)


def _recognizer(context):
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context).strip()

    sim_time = arg("use_sim_time").lower() in ("true", "1", "yes", "on")
    over: dict = {"use_sim_time": sim_time}
    goals = [g for g in re.split(r"[\s,]+", arg("candidate_goals")) if g]
    if goals:
        over["candidate_goal_ids"] = goals
    for name, key in (("world", "world"), ("model", "model")):
        if arg(name):
            over[key] = ParameterValue(arg(name), value_type=str)
    remap = [(default, arg(f"{default}_topic")) for default in ("odom", "scan", "cmd_vel")
             if arg(f"{default}_topic") not in ("", default)]
    if arg("clock_topic") not in ("", "/clock"):
        remap.append(("/clock", arg("clock_topic")))
    files = [arg("params_file")] if arg("params_file") else []
    return [Node(**_exe("recognizer_node"), name="recognizer_node", namespace=arg("namespace").strip("/"),
                 output="screen", emulate_tty=True, parameters=[*files, over], remappings=remap,
                 ros_arguments=["--log-level", arg("log_level")])]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
        OpaqueFunction(function=_recognizer),
    ])
