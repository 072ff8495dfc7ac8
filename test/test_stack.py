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


def test_frame_prefix_and_clock_reach_every_node():
    nodes = {n.name: n for n in DemoStack(frame_prefix="robot1/", clock_topic="clock").nodes()}
    assert nodes["sim_node"].parameters["odom_frame"] == "robot1/odom"
    assert nodes["recognizer_node"].parameters["frame_id"] == "robot1/odom"
    assert all(n.remappings == (("/clock", "clock"),) for n in nodes.values())


def test_unknown_candidate_goal_is_named():
    with pytest.raises(ValueError, match="G9"):
        goals_of(load_world(DEFAULT_WORLD).goals, ["G1", "G9"])
