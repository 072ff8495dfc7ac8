"""Two robots from one launch: ``robot1/...`` and ``robot2/...``, each a whole demo stack.

    ros2 launch gr_drl_ros two_robots.launch.py [robot1_goal:=G5] [robot2_goal:=G4]
        [world:=test_map_dynamic] [robot1_seed:=1] [robot2_seed:=2] [record:=false] [bag_prefix:=...]

What "two robots in one world" is here, honestly: ``sim_node`` simulates one robot, so each
namespace runs its own simulator on the same world file (different seed, so different start
poses; different goals), its own navigator and its own recogniser. The two robots do not see
each other. Everything of a stack lives in its namespace: ``/robot1/odom``, ``/robot1/scan``,
``/robot1/cmd_vel``, ``/robot1/goal_estimate``...; the clock too (``/robot1/clock``: every
simulator has its own time, so no node hears two clocks), and the frame ids carry the
namespace (``robot1/odom``, ``robot1/base_link``), so RViz can show both. Each stack is
``demo.launch.py`` with ``namespace``, ``clock_topic:=clock`` and ``frame_prefix``.
"""

from __future__ import annotations

from pathlib import Path

from gr_drl_ros.nodes.stack import DEFAULT_WORLD
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction, IncludeLaunchDescription, OpaqueFunction
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration

DEMO = str(Path(__file__).resolve().parent / "demo.launch.py")
ROBOTS = (("robot1", "G5", "1"), ("robot2", "G4", "2"))  #: namespace, default goal, default seed

ARGUMENTS = (
    *((f"{ns}_goal", goal, f"true goal of {ns} (a goal id of the world)") for ns, goal, _ in ROBOTS),
    *((f"{ns}_seed", seed, f"simulator seed of {ns} (start pose, moving obstacles)")
      for ns, _, seed in ROBOTS),
    ("world", DEFAULT_WORLD, "world file or shipped world name, the same for both simulators"),
    ("candidate_goals", "", "candidate goals of both recognisers ('' = every goal of the world)"),
    ("use_sim_time", "true", "nodes follow their own robot's simulator clock"),
    ("real_time_factor", "1.0", "pace of both simulators (0 = as fast as possible)"),
    ("enable_stamped_cmd_vel", "false", "cmd_vel is geometry_msgs/TwistStamped (true) or Twist (false)"),
    ("model", "", "TD3 checkpoint ('' = the shipped model)"),
    ("record", "false", "record each robot's topics into its own bag"),
    ("bag_prefix", "", "bag directories are <bag_prefix>robot1 and <bag_prefix>robot2 "
     "('' = record_bag's dated default names)"),
    ("log_level", "info", "log level of every node"),
)


def _stacks(context):
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context).strip()

    shared = {k: arg(k) for k in ("world", "candidate_goals", "use_sim_time", "real_time_factor", "model",
                                  "record", "log_level", "enable_stamped_cmd_vel")}
    out = []
    for ns, _, _ in ROBOTS:
        args = dict(shared, namespace=ns, true_goal=arg(f"{ns}_goal"), seed=arg(f"{ns}_seed"),
                    clock_topic="clock", frame_prefix=f"{ns}/",
                    bag=f"{arg('bag_prefix')}{ns}" if arg("bag_prefix") else "")
        # scoped group: each include's launch configurations stay its own
        out.append(GroupAction([IncludeLaunchDescription(PythonLaunchDescriptionSource(DEMO),
                                                         launch_arguments=args.items())]))
    return out


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(n, default_value=d, description=t) for n, d, t in ARGUMENTS),
        OpaqueFunction(function=_stacks),
    ])
