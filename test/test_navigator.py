"""The navigator core (gr_drl_ros/core/navigator.py): no rclpy, real models, real worlds."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gr_drl_ros import paths
from gr_drl_ros.training.nav_env import NavEnv, spec_for
from gr_drl_ros.core.navigator import (BadInput, NavGoal, Navigator, compute_command, drive, load_for,
                                  spec_mismatches)
from gr_drl_ros.core.state import StateSpec, action_to_cmd
from gr_drl_ros.core.td3 import TD3, ModelLoadError, TD3Config
from sim_bridge.world import World
from sim_bridge.world_config import load_world

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def test_map():
    return load_world("test_map")


@pytest.fixture(scope="module")
def small_model(tmp_path_factory, test_map):
    """A real (untrained) checkpoint for the test map's robot and laser."""
    path = tmp_path_factory.mktemp("model") / "small.pt"
    TD3(spec_for(test_map), TD3Config(hidden1=32, hidden2=32), seed=3).save(path)
    return path


def test_core_imports_without_rclpy():
    code = ("import sys; sys.modules['rclpy'] = None; sys.modules['geometry_msgs'] = None\n"
            "import gr_drl_ros.core.navigator\nprint('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")


def test_command_is_the_actor_on_the_training_state(test_map, small_model):
    """The navigator feeds the actor the state NavEnv builds (same pose, scan, previous command)."""
    policy = load_for(small_model, spec_for(test_map))
    env = NavEnv(test_map, seed=5)
    try:
        env.reset(seed=5, goal=test_map.goal_by_name("G2"))
        for a in ([0.3, -0.4], [0.9, 0.7], [-0.2, 0.1]):
            env.step(np.array(a, dtype=np.float32))
            w = env.world
            goal = NavGoal("G2", w.goal.x, w.goal.y)
            cmd = compute_command(policy, w.pose, env._scan, (w.v, w.omega), goal, tolerance=0.3)
            expect = action_to_cmd(policy.act(env.observe()[None])[0], policy.spec)
            assert not cmd.reached
            assert cmd.v == pytest.approx(expect[0], abs=1e-6)
            assert cmd.omega == pytest.approx(expect[1], abs=1e-6)
            assert cmd.distance == pytest.approx(w.goal_distance())
    finally:
        env.close()


def test_goal_reached_is_sticky_until_a_new_goal(test_map, small_model):
    policy = load_for(small_model)
    nav = Navigator(policy, tolerance=0.3, goal=NavGoal("A", 1.0, 0.0))
    ranges = np.full(policy.spec.beams, np.inf)
    far = nav.step((-1.0, 0.0, 0.0), ranges)
    assert not far.reached and far.distance == pytest.approx(2.0)
    assert nav.prev_cmd == (far.v, far.omega)
    near = nav.step((0.8, 0.0, 0.0), ranges)
    assert near.reached and (near.v, near.omega) == (0.0, 0.0)
    again = nav.step((0.5, 0.0, 0.0), ranges)  # drifted out: still stopped, goal was reached
    assert again.reached and (again.v, again.omega) == (0.0, 0.0)
    nav.set_goal(NavGoal("B", 3.0, 0.0))
    moving = nav.step((0.8, 0.0, 0.0), ranges)
    assert not moving.reached and moving.distance == pytest.approx(2.2)


@pytest.mark.parametrize("pose, ranges_len, match", [
    ((math.nan, 0.0, 0.0), 180, "pose"),
    ((0.0, 0.0, math.inf), 180, "pose"),
    ((0.0, 0.0, 0.0), 90, "scan has 90 ranges"),
])
def test_bad_observations_raise_named_errors(small_model, pose, ranges_len, match):
    policy = load_for(small_model)
    nav = Navigator(policy, goal=NavGoal("A", 3.0, 0.0))
    nav.step((0.0, 0.0, 0.0), np.full(180, np.inf))
    with pytest.raises(BadInput, match=match):
        nav.step(pose, np.full(ranges_len, 2.0))
    assert nav.prev_cmd == (0.0, 0.0)  # the caller sends zero after bad input
    assert not nav.step((0.0, 0.0, 0.0), np.full(180, np.inf)).reached  # and it goes on


def test_nan_range_is_bad_input(small_model):
    policy = load_for(small_model)
    r = np.full(180, 3.0)
    r[7] = np.nan
    with pytest.raises(BadInput, match="NaN"):
        compute_command(policy, (0, 0, 0), r, (0, 0), NavGoal("A", 1, 1), 0.3)


def test_model_that_does_not_fit_the_world_is_refused(small_model, test_map):
    other = StateSpec(beams=90, range_max=7.0)
    assert spec_mismatches(spec_for(test_map), other) == ["beams: model 180, world 90"]
    with pytest.raises(ModelLoadError, match="beams: model 180, world 90"):
        load_for(small_model, other)


def test_corrupt_and_missing_models_give_model_load_errors(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"this is not a checkpoint" * 10)
    with pytest.raises(ModelLoadError, match="bad.pt"):
        load_for(bad)
    with pytest.raises(ModelLoadError, match="not found"):
        load_for(tmp_path / "missing.pt")


def test_shipped_model_reaches_test_map_goals(test_map):
    """The shipped model drives to the test-map goals from the start region, in-process."""
    policy = load_for(paths.default_model(), spec_for(test_map))
    world = World(test_map, seed=0)
    results = {}
    try:
        for i, g in enumerate(test_map.goals):
            world.reset(seed=100 + i, goal=g)
            nav = Navigator(policy, tolerance=test_map.goal_tolerance, goal=NavGoal(g.name, g.x, g.y))
            r = drive(world, nav, max_steps=600)
            results[g.name] = (r.event, r.steps)
            if r.event == "goal":
                assert math.hypot(world.x - g.x, world.y - g.y) < test_map.goal_tolerance
    finally:
        world.close()
    reached = [n for n, (ev, _) in results.items() if ev == "goal"]
    assert len(reached) >= 4, results
