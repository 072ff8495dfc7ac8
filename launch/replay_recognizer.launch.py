"""Replay a recorded bag into the recogniser: ``replay_bag`` + ``recognizer_node``.

    ros2 launch gr_drl_ros replay_recognizer.launch.py bag:=bags/<name> [rate:=1.0] [loop:=false]
        [candidate_goals:="G1 G2 G3 G4 G5"] [world:=test_map_dynamic] [model:=...] [params_file:=...]

``replay_bag`` publishes the bag's topics at their recorded timing (times ``rate``) and the
bag's ``/clock`` (``clock:=true``, the default), so the recogniser runs on the bag's time
(``use_sim_time`` follows ``clock``). It waits (up to ``wait_timeout`` s) until the recogniser
subscribes ``cmd_vel`` before it starts, so nothing is lost while the node loads its model.
The goal estimates recorded in the bag are played on ``/recorded/goal_estimate`` (and
``/recorded/goal_estimate/best``, ``/recorded/goal_estimate/markers``), beside the live
``/goal_estimate`` of this recogniser, so the two can be compared. ``loop:=true`` plays the bag
again and again (time jumps back at each start; the recogniser resets on it).
Topics are played under their recorded names: for a bag recorded in a namespace (``/robot1/odom``)
give the same ``namespace`` here.
"""

from __future__ import annotations

from pathlib import Path

from gr_drl_ros.nodes.launch_util import node_executable
from gr_drl_ros.nodes.stack import DEFAULT_WORLD
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription, OpaqueFunction
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "gr_drl_ros"
#: seconds a node gets to exit after SIGINT before launch sends SIGTERM (launch's default is 5):
#: a process that imported torch takes ~6 s just to finalise the interpreter on a loaded
#: 2-core machine, and a SIGTERM during that ends it with a segfault instead of exit code 0
SIGTERM_TIMEOUT = "30"
HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / "config"
#: recorded outputs are moved aside so they do not mix with the live recogniser's
RECORDED = ("goal_estimate", "goal_estimate/best", "goal_estimate/markers")


ARGUMENTS = (
    ("bag", None, "bag directory (metadata.yaml + .mcap) or .mcap file to replay (required)"),
    ("rate", "1.0", "playback speed factor"),
    ("loop", "false", "play the bag again from the start at its end"),
    ("clock", "true", "publish the bag's /clock; the recogniser then uses it (use_sim_time)"),
    ("wait_timeout", "60.0", "seconds to wait for the recogniser to subscribe before playing anyway"),
    ("namespace", "", "namespace of the recogniser (the bag's topics must be in it)"),
    ("candidate_goals", "", "candidate goal ids of `world` ('' = the params file's, else G1..G5)"),
    ("world", DEFAULT_WORLD, "world the candidate_goals ids are looked up in"),
    ("model", "", "TD3 checkpoint ('' = the shipped model)"),
    ("action_source", "", "cmd_vel or odom_twist ('' = the params file's)"),
    ("params_file", str(CONFIG / "recognizer.yaml"), "params file of recognizer_node"),
    ("log_level", "info", "log level of both nodes"),
)


def _pipeline(context):
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context).strip()

    clock = arg("clock").lower() in ("true", "1", "yes", "on")
    ns = arg("namespace").strip("/")
    cmd_topic = f"/{ns}/cmd_vel" if ns else "/cmd_vel"
    if arg("action_source") == "odom_twist":
        cmd_topic = f"/{ns}/odom" if ns else "/odom"
    replay_args = [arg("bag"), "--rate", arg("rate"), "--wait-for-subscriber", cmd_topic,
                   "--wait-timeout", arg("wait_timeout"),
                   "--remap", *(f"{'/' + ns if ns else ''}/{t}:=/recorded/{t}" for t in RECORDED)]
    if clock:
        replay_args.append("--clock")
    if arg("loop").lower() in ("true", "1", "yes", "on"):
        replay_args.append("--loop")
    replay = Node(**node_executable("replay_bag"), name="replay_bag", output="screen", emulate_tty=True,
                  sigterm_timeout=SIGTERM_TIMEOUT, arguments=replay_args, ros_arguments=["--log-level", arg("log_level")])
    recognizer = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(HERE / "recognizer.launch.py")),
        launch_arguments={"namespace": ns, "use_sim_time": str(clock).lower(),
                          **{k: arg(k) for k in ("candidate_goals", "world", "model", "action_source",
                                                 "params_file", "log_level")}}.items())
    return [recognizer, replay]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(n, description=t) if d is None else
          DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
        OpaqueFunction(function=_pipeline),
    ])
