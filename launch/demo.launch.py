"""The live demo: simulator, navigator (the observed agent), recogniser and, optionally, a recorder.

    ros2 launch gr_drl_ros demo.launch.py [true_goal:=G3] [world:=test_map_dynamic]
        [candidate_goals:="G1 G2 G3 G4 G5"] [namespace:=robot1] [record:=true] [bag:=out/demo_bag]
        [use_sim_time:=true] [real_time_factor:=1.0] [seed:=0] [model:=models/gr_drl_td3.pt]
        [sim_params_file:=...] [navigator_params_file:=...] [recognizer_params_file:=...]
        [record_params_file:=...]

``ros2 launch gr_drl_ros demo.launch.py --show-args`` lists the arguments with their
descriptions. Each node first loads its params file (default: the one installed in this
package's ``config/``), then the values of the launch arguments on top. All topic names are
relative, so ``namespace:=robot1`` moves the whole stack to ``/robot1/...``; ``clock_topic``
moves the simulator's clock with it (``two_robots.launch.py`` uses ``clock_topic:=clock``:
every simulator is its own world with its own time). The recogniser part is
``recognizer.launch.py`` (included, so the two stay one definition).

Works with a colcon install (``ros2 launch gr_drl_ros demo.launch.py``) and from a source
checkout with the venv's editable install (``ros2 launch launch/demo.launch.py``): when the
package is not in the ament index the executables are taken from PATH.
"""

from __future__ import annotations

from pathlib import Path

from gr_drl_ros.nodes.launch_util import node_executable
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, GroupAction, IncludeLaunchDescription,
                            OpaqueFunction)
from launch.launch_description_sources import PythonLaunchDescriptionSource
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
    ("world", "test_map", "world of the simulator and the navigator: a shipped world name "
     "(test_map, test_map_dynamic, train) or a YAML file path"),
    ("true_goal", "G1", "the navigator's goal: a goal id of the world (test_map: G1..G5)"),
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
    ("record", "false", "also run record_bag on the demo's topics"),
    ("bag", "", "bag directory record_bag creates (must not exist; '' = rosbag2_<date>_<time> "
     "in the working directory)"),
    ("sim_params_file", _config("sim_node.yaml"), "params file of sim_node ('' = none)"),
    ("navigator_params_file", _config("navigator.yaml"), "params file of navigator_node"),
    ("recognizer_params_file", _config("recognizer.yaml"), "params file of recognizer_node"),
    ("record_params_file", _config("record.yaml"), "params file of record_bag"),
    ("log_level", "info", "log level of every node (debug, info, warn, error)"),
)


def _stack(context):
    """The nodes, built once the launch arguments are known."""
    ns = LaunchConfiguration("namespace").perform(context).strip().strip("/")
    sim_time = _flag(context, "use_sim_time")
    clock = LaunchConfiguration("clock_topic").perform(context).strip()
    remap = [("/clock", clock)] if clock and clock != "/clock" else []
    world = LaunchConfiguration("world").perform(context)
    model = LaunchConfiguration("model").perform(context).strip()
    log = ["--log-level", LaunchConfiguration("log_level").perform(context)]
    # frame ids change only with a prefix: otherwise the params files (default odom) decide
    prefix = LaunchConfiguration("frame_prefix").perform(context).strip()
    sim_frames = ({"odom_frame": f"{prefix}odom", "base_frame": f"{prefix}base_link",
                   "laser_frame": f"{prefix}base_scan"} if prefix else {})
    frame = {"frame_id": f"{prefix}odom"} if prefix else {}
    stamped = _flag(context, "enable_stamped_cmd_vel")

    def files(arg: str) -> list:
        f = LaunchConfiguration(arg).perform(context).strip()
        return [f] if f else []

    common = dict(namespace=ns, output="screen", emulate_tty=True, sigterm_timeout=SIGTERM_TIMEOUT,
                  remappings=remap, ros_arguments=log)
    sim = Node(**node_executable("sim_node"), name="sim_node", **common, parameters=[
        *files("sim_params_file"),
        {"world": ParameterValue(world, value_type=str), "seed": _num(context, "seed", int),
         "real_time_factor": _num(context, "real_time_factor"),
         **sim_frames, "enable_stamped_cmd_vel": stamped,
         "use_sim_time": False}])  # the simulator owns the clock: it never follows one
    goal = LaunchConfiguration("true_goal").perform(context)
    nav_over = {"world": ParameterValue(world, value_type=str), "goal_name": ParameterValue(goal, value_type=str),
                **frame, "enable_stamped_cmd_vel": stamped, "use_sim_time": sim_time}
    if model:
        nav_over["model"] = ParameterValue(model, value_type=str)
    nav = Node(**node_executable("navigator_node"), name="navigator_node", **common,
               parameters=[*files("navigator_params_file"), nav_over])
    goals = LaunchConfiguration("candidate_goals").perform(context).strip()
    if not goals:  # every goal of the simulated world
        from sim_bridge.world_config import load_world

        goals = " ".join(g.name for g in load_world(world).goals)
    recognizer = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(Path(__file__).resolve().parent / "recognizer.launch.py")),
        launch_arguments={
            "namespace": ns, "use_sim_time": str(sim_time).lower(), "clock_topic": clock,
            "world": world, "candidate_goals": goals,
            "model": model, "frame_id": frame.get("frame_id", ""),
            "enable_stamped_cmd_vel": str(stamped).lower(),
            "params_file": LaunchConfiguration("recognizer_params_file").perform(context),
            "log_level": LaunchConfiguration("log_level").perform(context),
        }.items())
    actions = [sim, nav, recognizer]
    if _flag(context, "record"):
        rec_over = {"use_sim_time": sim_time}
        bag = LaunchConfiguration("bag").perform(context).strip()
        if bag:
            rec_over["output"] = ParameterValue(bag, value_type=str)
        actions.append(Node(**node_executable("record_bag"), name="record_bag", **common,
                            parameters=[*files("record_params_file"), rec_over]))
    return [GroupAction(actions)]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
        OpaqueFunction(function=_stack),
    ])
