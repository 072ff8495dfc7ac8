"""The live demo: simulator, navigator (the observed agent), recogniser and, optionally, a recorder.

    ros2 launch gr_drl_ros demo.launch.py [true_goal:=G3] [world:=test_map_dynamic]
        [candidate_goals:="G1 G2 G3 G4 G5"] [namespace:=robot1] [record:=true] [bag:=out/demo_bag]
        [use_sim_time:=true] [real_time_factor:=1.0] [seed:=0] [model:=models/gr_drl_td3.pt] [agent:=planner]
        [sim_params_file:=...] [navigator_params_file:=...] [recognizer_params_file:=...]
        [record_params_file:=...]

``ros2 launch gr_drl_ros demo.launch.py --show-args`` lists the arguments with their
descriptions. The nodes, their parameters and remappings are those of
:class:`gr_drl_ros.nodes.stack.DemoStack`, the description the ``demo`` command starts too: the
launch arguments fill in its fields, and each of its nodes becomes a ``launch_ros`` ``Node``.
Each node first loads its params file (default: the one installed in this package's
``config/``), then the stack's values on top. All topic names are relative, so
``namespace:=robot1`` moves the whole stack to ``/robot1/...``; ``clock_topic`` moves the
simulator's clock with it (``two_robots.launch.py`` uses ``clock_topic:=clock``: every simulator
is its own world with its own time).

Works with a colcon install (``ros2 launch gr_drl_ros demo.launch.py``) and from a source
checkout with the venv's editable install (``ros2 launch launch/demo.launch.py``): when the
package is not in the ament index the executables are taken from PATH.
"""

from __future__ import annotations

import re
from pathlib import Path

from gr_drl_ros.nodes.launch_util import node_executable
from gr_drl_ros.nodes.stack import DEFAULT_WORLD, DemoStack, NodeSpec, goals_of
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "gr_drl_ros"
#: seconds a node gets to exit after SIGINT before launch sends SIGTERM (launch's default is 5):
#: a process that imported torch takes ~6 s just to finalise the interpreter on a loaded
#: 2-core machine, and a SIGTERM during that ends it with a segfault instead of exit code 0
SIGTERM_TIMEOUT = "30"
#: share/gr_drl_ros (installed) or the repository root (source checkout)
SHARE = Path(__file__).resolve().parent.parent
CONFIG = SHARE / "config"


def _config(name: str) -> str:
    """Default params file ``config/<name>`` ('' when the package ships none)."""
    p = CONFIG / name
    return str(p) if p.is_file() else ""


def _flag(context, name: str) -> bool:
    v = LaunchConfiguration(name).perform(context).strip().lower()
    if v in ("true", "1", "yes", "on"):
        return True
    if v in ("false", "0", "no", "off"):
        return False
    raise ValueError(f"launch argument '{name}' must be true or false, got '{v}'")


def _num(context, name: str, kind=float):
    v = LaunchConfiguration(name).perform(context).strip()
    try:
        return kind(v)
    except ValueError:
        raise ValueError(f"launch argument '{name}' must be a {kind.__name__}, got '{v}'") from None


ARGUMENTS = (
    ("world", DEFAULT_WORLD, "world of the simulator and the navigator: a shipped world name "
     "(test_map, test_map_dynamic, eval_*, train) or a YAML file path"),
    ("true_goal", "G1", "the navigator's goal: a goal id of the world (test_map*: G1..G5)"),
    ("candidate_goals", "", "the recogniser's candidate goals: goal ids of the world separated by "
     "spaces or commas ('' = every goal of the world)"),
    ("namespace", "", "namespace of the whole stack (e.g. robot1); '' = the root namespace"),
    ("use_sim_time", "true", "navigator, recogniser and recorder follow the simulator's clock"),
    ("clock_topic", "/clock", "topic of the simulator's clock; a relative name (clock) puts it "
     "in the namespace, so several simulators can run side by side"),
    ("frame_prefix", "", "prefix of the simulator's frame ids (robot1/ gives robot1/odom, "
     "robot1/base_link, robot1/base_scan), used by the navigator and recogniser too"),
    ("real_time_factor", "1.0", "simulator pace: sim seconds per wall second (0 = as fast as possible)"),
    ("enable_stamped_cmd_vel", "false", "cmd_vel is geometry_msgs/TwistStamped (true) or Twist (false) "
     "for simulator, navigator and recogniser, as Nav2's parameter of that name"),
    ("seed", "0", "simulator seed (start pose and moving obstacles)"),
    ("model", "", "TD3 checkpoint for navigator and recogniser ('' = the shipped model)"),
    ("agent", "", "the navigator drives with this agent of the evaluation's zoo instead of the model: "
     "planner, dwa or teleop, with optional :key=value,... ('' = the model)"),
    ("record", "false", "also run record_bag on the demo's topics"),
    ("bag", "", "bag directory record_bag creates (must not exist; '' = rosbag2_<date>_<time> "
     "in the working directory)"),
    ("sim_params_file", _config("sim_node.yaml"), "params file of sim_node ('' = none)"),
    ("navigator_params_file", _config("navigator.yaml"), "params file of navigator_node"),
    ("recognizer_params_file", _config("recognizer.yaml"), "params file of recognizer_node"),
    ("record_params_file", _config("record.yaml"), "params file of record_bag"),
    ("log_level", "info", "log level of every node (debug, info, warn, error)"),
)


#: the launch argument that names each node's params file
PARAMS_FILE_ARGUMENTS = {"sim_node": "sim_params_file", "navigator_node": "navigator_params_file",
                         "recognizer_node": "recognizer_params_file", "record_bag": "record_params_file"}


def _text(context, name: str) -> str:
    return LaunchConfiguration(name).perform(context).strip()


def demo_stack(context) -> DemoStack:
    """The stack the launch arguments describe.

    Raises:
        ValueError: a launch argument that is not of its type, or candidate goals that are not
            goals of the world.
    """
    from sim_bridge.world_config import load_world

    world = LaunchConfiguration("world").perform(context)
    ids = [g for g in re.split(r"[\s,]+", _text(context, "candidate_goals")) if g]
    try:
        # '' = every goal of the simulated world
        candidates = goals_of(load_world(world).goals, ids or None)
    except ValueError as e:
        raise ValueError(f"launch argument 'candidate_goals': {e}") from None
    sim_time = _flag(context, "use_sim_time")
    return DemoStack(world=world, true_goal=LaunchConfiguration("true_goal").perform(context),
                     candidate_goals=candidates, seed=_num(context, "seed", int),
                     real_time_factor=_num(context, "real_time_factor"), model=_text(context, "model"),
                     agent=_text(context, "agent"),
                     record=_flag(context, "record"), bag=_text(context, "bag"),
                     record_use_sim_time=True, use_sim_time=sim_time,
                     clock_topic=_text(context, "clock_topic"), frame_prefix=_text(context, "frame_prefix"),
                     stamped_cmd_vel=_flag(context, "enable_stamped_cmd_vel"))


def _launch_value(value):
    """A parameter value for ``launch_ros``: strings stay strings whatever they look like."""
    return ParameterValue(value, value_type=str) if isinstance(value, str) else value


def launch_node(spec: NodeSpec, context) -> Node:
    """One node of the stack as a ``launch_ros`` action: its params file (the launch argument's,
    '' = none), then the stack's parameters, its remappings, in the launch's namespace."""
    params_file = _text(context, PARAMS_FILE_ARGUMENTS[spec.name])
    return Node(**node_executable(spec.executable), name=spec.name,
                namespace=_text(context, "namespace").strip("/"), output="screen", emulate_tty=True,
                sigterm_timeout=SIGTERM_TIMEOUT, remappings=list(spec.remappings),
                ros_arguments=["--log-level", _text(context, "log_level")],
                parameters=[*([params_file] if params_file else []),
                            {k: _launch_value(v) for k, v in spec.parameters.items()}])


def _stack(context):
    """The nodes, built once the launch arguments are known."""
    return [GroupAction([launch_node(spec, context) for spec in demo_stack(context).nodes()])]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
        OpaqueFunction(function=_stack),
    ])
