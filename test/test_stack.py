"""The one description of the demo's stack (gr_drl_ros.nodes.stack), without ROS."""

from __future__ import annotations

import math

import pytest
import yaml

from gr_drl_ros.nodes.stack import DEFAULT_WORLD, DemoStack, NodeSpec, format_parameter, goals_of
from sim_bridge.world_config import load_world


@pytest.mark.parametrize("value", [True, False, 0, -3, 2.5, 1e-9, 3e20, -1.5e-300, "test_map", "1", "true", "", "a b",
                                   [1.0, -2.0], ["G1", "G2"], ["/clock", "odom"]])
def test_a_parameter_reads_back_as_given(value):
    # rcl reads `-p name:=VALUE` as YAML: the same value and type must come back
    back = yaml.safe_load(format_parameter(value))
    assert back == value and type(back) is type(value)


def test_nan_and_unknown_types():
    assert math.isnan(yaml.safe_load(format_parameter(float("nan"))))
    with pytest.raises(TypeError, match="dict"):
        format_parameter({"a": 1})


def test_ros_args_order_params_file_then_overrides():
    spec = NodeSpec("n", "exe", {"world": "w", "seed": 3}, (("/clock", "clock"),), params_file="n.yaml")
    assert spec.argv("cfg") == ["--ros-args", "--params-file", "cfg/n.yaml", "-r", "/clock:=clock",
                                "-p", 'world:="w"', "-p", "seed:=3"]
    assert "--params-file" not in spec.argv(None)


def test_the_demo_stack():
    cfg = load_world(DEFAULT_WORLD)
    stack = DemoStack(true_goal="G2", candidate_goals=goals_of(cfg.goals), model="a.pt", agent_model="b.pt",
                      record=True, bag="out/bag", recognizer={"temperature": 5.0})
    nodes = {n.name: n for n in stack.nodes()}
    assert [n.name for n in stack.nodes()][0] == "record_bag"  # subscribed before data flows
    assert nodes["navigator_node"].parameters["model"] == "b.pt"  # the observed robot's policy
    rec = nodes["recognizer_node"].parameters
    assert rec["model"] == "a.pt" and rec["temperature"] == 5.0
    assert rec["goal_ids"] == [g.name for g in cfg.goals] and len(rec["goals"]) == 2 * len(cfg.goals)
    assert nodes["sim_node"].parameters["use_sim_time"] is False  # it owns the clock
    assert nodes["record_bag"].parameters["use_sim_time"] is False  # wall-time polls
    assert set(nodes["recognizer_node"].subscribes) == {"odom", "scan", "cmd_vel"}
    assert "record_bag" not in {n.name for n in DemoStack().nodes()}
    nav = {n.name: n for n in DemoStack(agent="teleop:speed=0.4").nodes()}["navigator_node"].parameters
    assert nav["agent"] == "teleop:speed=0.4" and "model" not in nav
    assert "agent" not in {n.name: n for n in DemoStack().nodes()}["navigator_node"].parameters


def test_frame_prefix_and_clock_reach_every_node():
    nodes = {n.name: n for n in DemoStack(frame_prefix="robot1/", clock_topic="clock").nodes()}
    assert nodes["sim_node"].parameters["odom_frame"] == "robot1/odom"
    assert nodes["recognizer_node"].parameters["frame_id"] == "robot1/odom"
    assert all(n.remappings == (("/clock", "clock"),) for n in nodes.values())


def test_unknown_candidate_goal_is_named():
    with pytest.raises(ValueError, match="G9"):
        goals_of(load_world(DEFAULT_WORLD).goals, ["G1", "G9"])


def _demo_launch_context(**arguments):
    """demo.launch.py loaded as a module, and a launch context holding its declared arguments'
    defaults with ``arguments`` on top (no process is started)."""
    import importlib.util
    from pathlib import Path

    pytest.importorskip("launch_ros")
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument

    path = Path(__file__).resolve().parents[1] / "launch" / "demo.launch.py"
    spec = importlib.util.spec_from_file_location("demo_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    context = LaunchContext()
    for entity in module.generate_launch_description().entities:
        if isinstance(entity, DeclareLaunchArgument):
            default = "".join(s.perform(context) for s in entity.default_value or [])
            context.launch_configurations[entity.name] = arguments.get(entity.name, default)
    return module, context


def test_the_launch_arguments_fill_in_the_demo_stack():
    module, context = _demo_launch_context(true_goal="G2", candidate_goals="G1, G3", seed="4", record="true",
                                           bag="out/b", frame_prefix="robot1/", clock_topic="clock",
                                           enable_stamped_cmd_vel="true", model="m.pt", agent="dwa")
    stack = module.demo_stack(context)
    # no world given: the one default world of every executable
    assert stack == DemoStack(world=DEFAULT_WORLD, true_goal="G2",
                              candidate_goals=goals_of(load_world(DEFAULT_WORLD).goals, ["G1", "G3"]), seed=4,
                              real_time_factor=1.0, model="m.pt", agent="dwa", record=True, bag="out/b",
                              record_use_sim_time=True, use_sim_time=True, clock_topic="clock",
                              frame_prefix="robot1/", stamped_cmd_vel=True)
    nodes = {n.name: n for n in stack.nodes()}
    # under launch the simulator runs from the start, so the recorder follows its clock
    assert nodes["record_bag"].parameters["use_sim_time"] is True
    assert nodes["recognizer_node"].parameters["goal_ids"] == ["G1", "G3"]
    assert all(n.parameters.get("enable_stamped_cmd_vel") is True
               for n in nodes.values() if n.name != "record_bag")
    # no candidate goals: every goal of the world; no record: no recorder
    module, context = _demo_launch_context()
    stack = module.demo_stack(context)
    assert [g[0] for g in stack.candidate_goals] == [g.name for g in load_world(DEFAULT_WORLD).goals]
    assert "record_bag" not in {n.name for n in stack.nodes()}


@pytest.mark.parametrize("arguments, match", [({"candidate_goals": "G1 G9"}, "candidate_goals.*G9"),
                                              ({"candidate_goals": "G1 G1"}, "twice"),
                                              ({"seed": "x"}, "seed"), ({"record": "maybe"}, "record")])
def test_bad_launch_arguments_are_named(arguments, match):
    module, context = _demo_launch_context(**arguments)
    with pytest.raises(ValueError, match=match):
        module.demo_stack(context)
