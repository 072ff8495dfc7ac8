"""The agent zoo (gr_drl_ros.evaluation.agents): every agent reaches a goal in a simple world,
the spec parser reads and refuses specs, trials are seeded, and the grid searches of
gr_drl_ros.evaluation.costmap agree with geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gr_drl_ros.evaluation import agents as A
from gr_drl_ros.evaluation import costmap as C
from gr_drl_ros.paths import DEFAULT_MODEL
from sim_bridge.world_config import parse_world

SIMPLE = {
    "name": "simple", "arena": {"x": [-3.0, 3.0], "y": [-3.0, 3.0]},
    "obstacles": [{"type": "box", "x": 0.0, "y": 0.0, "size": [0.6, 2.0]}],
    "goals": [{"name": "A", "x": 2.2, "y": 0.3}, {"name": "B", "x": 1.0, "y": 2.2}],
    "start_region": {"x": [-2.6, -1.8], "y": [-0.6, 0.6]}, "start_yaw": [-0.3, 0.3],
}


#: a corridor with a 0.7 m side door (the robot is 0.4 m across) to goal A
DOOR = {
    "name": "side_door", "arena": {"x": [-3.0, 3.0], "y": [-3.0, 3.0]},
    "obstacles": [{"type": "box", "x": -1.425, "y": 1.1, "size": [3.15, 0.2]},
                  {"type": "box", "x": 1.925, "y": 1.1, "size": [2.15, 0.2]},
                  {"type": "box", "x": 0.0, "y": -1.1, "size": [6.0, 0.2]}],
    "goals": [{"name": "A", "x": 0.5, "y": 2.3}, {"name": "B", "x": 2.5, "y": 0.0}],
    "start_region": {"x": [-2.6, -1.8], "y": [-0.5, 0.5]}, "start_yaw": [-0.3, 0.3],
}


@pytest.fixture(scope="module")
def world():
    from sim_bridge.world import World

    w = World(parse_world(SIMPLE), seed=0)
    yield w
    w.close()


@pytest.fixture(scope="module")
def dynamic_world():
    from sim_bridge.world import World

    w = World(parse_world({**SIMPLE, "name": "simple_dynamic",
                           "moving_obstacles": {"count": 2, "speed_max": 0.2}}), seed=0)
    yield w
    w.close()


SPECS = ["self", "planner", "dwa", "teleop", "teleop:wrong_turn_prob=1.0,pause_rate=0.2"]


@pytest.mark.parametrize("spec", SPECS)
def test_every_agent_reaches_the_goal_behind_an_obstacle(world, spec):
    agent = A.make_agent(spec, DEFAULT_MODEL)
    for seed, goal in ((1, world.cfg.goals[0]), (2, world.cfg.goals[1])):
        r = A.run_trial(agent, world, goal, seed, max_steps=600)
        assert A.EVENTS[r["event"]] == "goal", (spec, seed, A.EVENTS[r["event"]])
        end = r["pose"][-1]
        # the last recorded pose is one step short of the goal, the box was driven round
        assert math.hypot(end[0] - goal.x, end[1] - goal.y) < world.cfg.goal_tolerance + 0.1
        assert np.all(r["cmd"][:, 0] >= 0) and np.all(np.abs(r["cmd"][:, 1]) <= world.cfg.robot.omega_max)
        n = len(r["pose"])
        assert r["ranges"].shape == (n, world.cfg.laser.beams) and r["ranges"].dtype == np.float32
        assert r["prev_cmd"].shape == r["cmd"].shape == (n, 2)
        np.testing.assert_array_equal(r["prev_cmd"][1:], r["cmd"][:-1])
        assert r["moving"].shape == (n, 0, 2)


@pytest.mark.parametrize("spec", ["planner", "dwa", "teleop"])
def test_agents_pass_a_narrow_side_door(spec):
    from sim_bridge.world import World

    w = World(parse_world(DOOR), seed=0)
    try:
        agent = A.make_agent(spec)
        events = [A.EVENTS[A.run_trial(agent, w, w.cfg.goals[0], s, 500)["event"]] for s in range(3)]
    finally:
        w.close()
    assert events == ["goal"] * 3, events


@pytest.mark.parametrize("spec", ["planner", "dwa", "teleop"])
def test_agents_avoid_moving_obstacles(dynamic_world, spec):
    agent = A.make_agent(spec)
    events = [A.EVENTS[A.run_trial(agent, dynamic_world, dynamic_world.cfg.goals[k % 2], 20 + k, 600)["event"]]
              for k in range(4)]
    assert events.count("goal") >= 3, events


@pytest.mark.parametrize("spec", ["planner", "dwa", "teleop", "self"])
def test_trials_are_seeded(world, dynamic_world, spec):
    agent = A.make_agent(spec, DEFAULT_MODEL)
    for w in (world, dynamic_world):
        a = A.run_trial(agent, w, w.cfg.goals[1], 7, 300)
        b = A.run_trial(A.make_agent(spec, DEFAULT_MODEL), w, w.cfg.goals[1], 7, 300)
        np.testing.assert_array_equal(a["pose"], b["pose"])
        np.testing.assert_array_equal(a["cmd"], b["cmd"])


def test_teleop_differs_between_seeds_and_from_the_planner(world):
    runs = [A.run_trial(A.make_agent("teleop:pause_rate=0.5"), world, world.cfg.goals[0], s, 600) for s in (3, 4)]
    assert len(runs[0]["cmd"]) != len(runs[1]["cmd"]) or not np.array_equal(runs[0]["cmd"], runs[1]["cmd"])
    # pauses: the person stops (v = 0) for stretches of at least 0.5 s
    stopped = runs[0]["cmd"][:, 0] == 0.0
    assert stopped.sum() >= 5
    plan = A.run_trial(A.make_agent("planner"), world, world.cfg.goals[0], 3, 600)
    assert not np.array_equal(plan["cmd"][:20], runs[0]["cmd"][:20])


def test_spec_parser():
    s = A.parse_agent_spec("planner:speed=0.3,lookahead=0.9")
    assert s.kind == "planner" and s.params.speed == 0.3 and s.params.lookahead == 0.9
    assert s.params == A.PlannerParams(speed=0.3, lookahead=0.9)
    assert s.label == "planner:speed=0.3,lookahead=0.9"
    assert A.parse_agent_spec("dwa").params == A.DWAParams()
    assert A.parse_agent_spec("dwa").label == "dwa"
    t = A.parse_agent_spec("td3:models/other.pt")
    assert t.kind == "td3" and t.params.path == "models/other.pt" and t.label == "td3:models/other.pt"
    assert A.parse_agent_spec("td3:path=models/x.pt,seed=3").params == A.PolicyParams("models/x.pt", 3)
    assert A.parse_agent_spec("self", "models/m.pt").params.path == "models/m.pt"
    tp = A.parse_agent_spec("teleop:pause_duration=1/3,wrong_turn_prob=0,seed=5")
    assert tp.params.pause_duration == (1.0, 3.0) and tp.params.wrong_turn_prob == 0.0 and tp.params.seed == 5
    with pytest.raises(ValueError, match="unknown agent 'rrt'"):
        A.parse_agent_spec("rrt")
    with pytest.raises(ValueError, match=r"no parameter 'sped' \(known: .*'speed'"):
        A.parse_agent_spec("planner:sped=0.3")
    with pytest.raises(ValueError, match="speed='fast' is not a valid float"):
        A.parse_agent_spec("planner:speed=fast")
    with pytest.raises(ValueError, match="expected key=value"):
        A.parse_agent_spec("dwa:0.3")
    with pytest.raises(ValueError, match="needs a model path"):
        A.parse_agent_spec("td3")
    with pytest.raises(ValueError, match="use td3:PATH"):
        A.parse_agent_spec("self:path=x.pt")
    with pytest.raises(ValueError, match="must be > 0"):
        A.parse_agent_spec("planner:lookahead=0")
    with pytest.raises(ValueError, match="non-empty"):
        A.parse_agent_spec("  ")


def test_grid_path_goes_round_the_box_and_fmm_agrees(world):
    cmap = C.CostMap.from_map(C.world_map(world), 0.05, 0.25, cost_scale=0.0)
    start, goal = (-2.0, 0.0), (2.0, 0.0)
    path = C.grid_path(cmap, start, goal)
    assert path is not None and np.allclose(path[-1], goal)
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    # round the 0.6 x 2.0 box (half-height 1.0 + inflation 0.25): at least the taut string
    taut = 2 * math.hypot(1.7, 1.25) + 0.6
    assert taut - 0.05 < length < taut * 1.12
    # no path point inside the inflated box
    assert not np.any((np.abs(path[:, 0]) < 0.3 + 0.2) & (np.abs(path[:, 1]) < 1.0 + 0.2))
    field = C.geodesic_field(cmap, goal)
    d = float(C.sample_field(field, cmap, np.array(start)))
    assert taut - 0.1 < d < taut * 1.08
    assert math.isinf(float(C.sample_field(field, cmap, np.array([0.0, 0.0]))))
    # walled off: no path
    blocked = cmap.cells_of(np.array([[1.2, y] for y in np.linspace(-3, 3, 61)]), 0.1)
    assert C.grid_path(cmap, start, goal, blocked) is None


def test_agents_module_imports_without_rclpy():
    import subprocess
    import sys

    code = "import sys; sys.modules['rclpy'] = None\nimport gr_drl_ros.evaluation.agents\nprint('ok')"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ok" in r.stdout, r.stderr


def test_trajectories_generate_drives_with_any_agent():
    """The sweep's rollouts take any agent: ``self`` of the zoo gives exactly the navigator's
    own rollouts, another agent other trajectories in the same arrays and another cache key."""
    from gr_drl_ros.evaluation import trajectories as T
    from gr_drl_ros.evaluation.agents import ZooAgent
    from sim_bridge.world_config import load_world

    cfg = load_world("test_map")
    nav = T.generate(cfg, cfg.goals, DEFAULT_MODEL, 2, seed0=5, max_steps=60, workers=1)
    own = T.generate(cfg, cfg.goals, ZooAgent("self", DEFAULT_MODEL), 2, seed0=5, max_steps=60, workers=1)
    for f in ("pose", "ranges", "prev_cmd", "cmd", "offsets", "true_goal", "event"):
        np.testing.assert_array_equal(getattr(nav, f), getattr(own, f), err_msg=f)
    plan = T.generate(cfg, cfg.goals, ZooAgent("planner"), 2, seed0=5, max_steps=60, workers=1)
    assert plan.meta["agent"] == "planner" and "agent" not in nav.meta
    np.testing.assert_array_equal(plan.true_goal, nav.true_goal)
    np.testing.assert_array_equal(plan.pose[0], nav.pose[0])  # same seeded start
    assert not np.array_equal(plan.cmd[:60], nav.cmd[:60])
    keys = {T.cache_key(cfg, cfg.goals, a, 2, 5, 60)
            for a in (DEFAULT_MODEL, ZooAgent("self", DEFAULT_MODEL), ZooAgent("planner"),
                      ZooAgent("planner:speed=0.3"))}
    assert len(keys) == 4
    with pytest.raises(ValueError, match="unknown agent"):
        ZooAgent("astar").identity()


def _deviation(r, ref) -> float:
    """The farthest any pose of trial ``r`` gets from the path of trial ``ref``."""
    d = np.hypot(r["pose"][:, None, 0] - ref["pose"][None, :, 0], r["pose"][:, None, 1] - ref["pose"][None, :, 1])
    return float(d.min(axis=1).max())


#: an open 10 m x 10 m floor with a few boxes, a long drive from corner to corner
OPEN = {
    "name": "open", "arena": {"x": [-5.0, 5.0], "y": [-5.0, 5.0]},
    "obstacles": [{"type": "box", "x": -1.5, "y": 1.5, "size": [1.0, 1.0]},
                  {"type": "box", "x": 1.5, "y": -1.5, "size": [1.0, 1.0]}],
    "goals": [{"name": "A", "x": 4.0, "y": 4.0}],
    "start_region": {"x": [-4.4, -3.6], "y": [-4.4, -3.6]}, "start_yaw": [0.5, 1.0],
}


def test_teleop_wrong_turn_leaves_the_route_then_corrects():
    from sim_bridge.world import World

    w = World(parse_world(OPEN), seed=0)
    goal = w.cfg.goals[0]
    dev = []
    try:
        for prob in (0.0, 1.0):
            agent = A.make_agent(f"teleop:wrong_turn_prob={prob},pause_rate=0")
            worst = []
            for seed in (11, 12, 13):
                ref = A.run_trial(A.make_agent("planner"), w, goal, seed, 800)
                r = A.run_trial(agent, w, goal, seed, 800)
                assert A.EVENTS[r["event"]] == "goal", (prob, seed)  # corrected: it still arrives
                worst.append(_deviation(r, ref))
            dev.append(worst)
    finally:
        w.close()
    assert max(dev[0]) < 0.3 and min(dev[1]) > 0.6, dev


def test_report_command_prints_success_rates(tmp_path, capsys):
    import yaml

    path = tmp_path / "simple.yaml"
    path.write_text(yaml.safe_dump(SIMPLE))
    assert A.main(["--report", "--trials", "2", "--agent", "planner", "--agent", "dwa",
                   "--world", str(path), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    row = [line for line in out.splitlines() if line.startswith(str(path))]
    assert len(row) == 1 and row[0].count("1.00 (0/0)") == 2, out
    with pytest.raises(SystemExit):
        A.main(["--report", "--agent", "planner:fast=1"])


def test_planner_replans_round_what_the_laser_shows_on_its_path():
    """An obstacle the map does not have (a returned beam cluster on the path ahead) makes
    the planner replan a path that keeps clear of it."""
    from sim_bridge.world import World

    w = World(parse_world(OPEN), seed=0)
    try:
        w.reset(start=(-3.0, -3.0, math.pi / 4), goal=w.cfg.goals[0])
        agent = A.make_agent("planner:replan_period=0")
        agent.reset(w, w.cfg.goals[0])
        pose = w.pose
        clear = np.full(len(w.beam_angles), np.inf)
        agent.act(pose, clear, (0.0, 0.0))
        old = agent.follower.path.copy()
        assert agent.follower.replans == 0
        # a wall of returns 0.8 m straight ahead, 1 m wide, across the planned path
        d, half = 0.8, 0.5
        ang = np.asarray(w.beam_angles)
        ranges = np.where(np.abs(d * np.tan(ang)) < half, d / np.cos(ang), np.inf)
        ranges[np.abs(ang) >= math.pi / 2 - 1e-6] = np.inf
        agent.act(pose, ranges, (0.0, 0.0))
        assert agent.follower.replans == 1
        new = agent.follower.path
        pts = C.laser_points(pose, ranges, ang, w.cfg.laser.range_max)
        gap = lambda path: np.hypot(path[:, None, 0] - pts[:, 0], path[:, None, 1] - pts[:, 1]).min()  # noqa: E731
        assert gap(old) < 0.1 and gap(new) > agent.params.inflation - 0.05
    finally:
        w.close()


@pytest.mark.parametrize("spec", ["planner", "dwa", "teleop:wrong_turn_prob=1.0,pause_rate=0.2"])
def test_the_navigators_zoo_agent_drives_as_the_evaluation_does(dynamic_world, spec):
    """navigator_node's brain for ``agent:=SPEC`` (ZooNavigator, the world file as its map) gives
    the evaluation's commands to the bit on the same poses and scans, and stops at the goal."""
    from gr_drl_ros.core.navigator import NavGoal
    from gr_drl_ros.evaluation.zoo_navigator import ZooNavigator

    w, goal, seed = dynamic_world, dynamic_world.cfg.goals[1], 5
    ref = A.run_trial(A.make_agent(spec), w, goal, seed, 600)
    assert A.EVENTS[ref["event"]] == "goal"
    nav = ZooNavigator(spec, w.cfg, w.cfg.goal_tolerance, seed=seed)
    nav.set_goal(NavGoal(goal.name, goal.x, goal.y))
    w.reset(goal=goal, seed=seed)
    cmds = []
    for _ in range(600):
        cmd = nav.step(w.pose, w.scan())
        if cmd.reached:
            break
        cmds.append((cmd.v, cmd.omega))
        w.step(cmd.v, cmd.omega)
    np.testing.assert_array_equal(np.asarray(cmds), ref["cmd"])
    assert nav.reached and nav.step(w.pose, w.scan()).v == 0.0  # sticky until a new goal


def test_the_navigator_refuses_agents_it_cannot_drive_with():
    from gr_drl_ros.core.navigator import BadInput, NavGoal
    from gr_drl_ros.evaluation.zoo_navigator import ZooNavigator

    cfg = parse_world(SIMPLE)
    for spec, text in (("self", "leave agent empty"), ("td3:models/x.pt", "leave agent empty"),
                       ("nosuch", "unknown agent"), ("planner:speed=fast", "not a valid float"),
                       ("dwa:colour=red", "has no parameter")):
        with pytest.raises(ValueError, match=text):
            ZooNavigator(spec, cfg)
    nav = ZooNavigator("planner", cfg)
    with pytest.raises(RuntimeError, match="no goal"):
        nav.step((0.0, 0.0, 0.0), np.full(cfg.laser.beams, 5.0))
    nav.set_goal(NavGoal("A", 2.2, 0.3))
    with pytest.raises(BadInput, match="ranges"):
        nav.step((0.0, 0.0, 0.0), np.full(3, 5.0))
    with pytest.raises(BadInput, match="pose"):
        nav.step((math.nan, 0.0, 0.0), np.full(cfg.laser.beams, 5.0))
