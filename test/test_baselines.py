"""The cost-based (Masters and Sardina style) baseline on constructed grids (gr_drl_ros.core.baselines)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gr_drl_ros.core.baselines import CostConfig, CostRecognizer, OccupancyGrid, distance_field
from sim_bridge.world_config import load_world, parse_world


def _world(obstacles=(), goals=((4.0, 0.0),)):
    """An empty 10 x 6 m arena with the given obstacles and goals."""
    return parse_world({
        "name": "constructed", "arena": {"x": [-5.0, 5.0], "y": [-3.0, 3.0]},
        "robot": {"radius": 0.2}, "obstacles": list(obstacles),
        "goals": [{"name": f"G{i + 1}", "x": x, "y": y} for i, (x, y) in enumerate(goals)],
    })


def test_grid_rasterises_obstacles_inflated_by_the_robot_radius():
    cfg = _world([{"type": "box", "x": 0.0, "y": 0.0, "size": [1.0, 1.0]},
                  {"type": "cylinder", "x": 3.0, "y": 2.0, "radius": 0.3}])
    g = OccupancyGrid.from_world(cfg, resolution=0.1)
    assert g.shape == (60, 100)
    assert g.occ[g.cell(0.0, 0.0)]  # inside the box
    assert g.occ[g.cell(0.65, 0.0)]  # within the 0.2 m inflation of its face at x = 0.5
    assert not g.occ[g.cell(0.78, 0.0)]
    assert g.occ[g.cell(3.0, 2.45)] and not g.occ[g.cell(3.0, 2.6 - 1.2)]
    assert g.occ[g.cell(-4.95, 0.0)] and g.occ[g.cell(0.0, 2.9)]  # walls, inflated
    assert not g.occ[g.cell(-3.0, -1.0)]


def test_distance_field_is_exact_along_axes_and_diagonals_in_free_space():
    cfg = _world()
    grid = OccupancyGrid.from_world(cfg, resolution=0.1)
    goal = (0.05, 0.05)  # a cell centre
    d = distance_field(grid, goal)
    i, j = grid.cell(*goal)
    assert d[i, j] == pytest.approx(0.0)
    assert d[i, j + 20] == pytest.approx(2.0)
    assert d[i - 10, j] == pytest.approx(1.0)
    assert d[i + 10, j + 10] == pytest.approx(math.sqrt(2.0))


def test_distance_field_goes_around_a_wall():
    # a wall across the arena at x = 0 with a gap at the top (y > 1.5)
    cfg = _world([{"type": "box", "x": 0.0, "y": -0.75, "size": [0.4, 4.5]}], goals=((2.0, 0.0),))
    rec = CostRecognizer(cfg, np.array([[2.0, 0.0]]))
    c = rec.cost_to_goals([(-2.0, 0.0)])[0, 0]
    # straight line 4 m; around the wall through the gap (y ~ 1.7) is much longer
    assert c > 2 * math.hypot(2.0, 1.7) - 0.1
    assert c < 2 * math.hypot(2.0, 1.7) + 1.5


def _heading_path(start, end, n=25):
    return np.linspace(start, end, n)


@pytest.mark.parametrize("formulation,likelihood", [("observed", "sigmoid"), ("current", "softmax"),
                                                     ("observed", "softmax")])
def test_ranks_the_goal_the_path_heads_to_first(formulation, likelihood):
    goals = np.array([[4.0, 2.0], [4.0, 0.0], [4.0, -2.0]])
    cfg = _world(goals=[tuple(g) for g in goals])
    rec = CostRecognizer(cfg, goals, CostConfig(formulation=formulation, likelihood=likelihood, temperature=0.1,
                                                planner="fmm"))
    for k, g in enumerate(goals):
        path = _heading_path((-4.0, 0.0), (-4.0, 0.0) + 0.5 * (g - (-4.0, 0.0)))
        post = rec.score_trajectory(path)
        assert int(np.argmax(post[-1])) == k
        assert post[-1, k] > 0.5
        assert np.allclose(post.sum(1), 1.0)


def test_grid_metrics_tie_goals_near_the_heading_and_fast_marching_does_not():
    # the documented limitation: driving straight along +x lowers the octile (and the
    # 16-connected) cost to (4, 0) and to (4, 1.5) equally; the eikonal distance does not
    goals = np.array([[4.0, 1.5], [4.0, 0.0]])
    cfg = _world(goals=[tuple(g) for g in goals])
    path = _heading_path((-4.0, 0.0), (0.0, 0.0))
    for planner in ("dijkstra8", "dijkstra16"):
        d = CostRecognizer(cfg, goals, CostConfig(planner=planner)).cost_differences(path)[-1]
        assert abs(d[0] - d[1]) < 0.02, planner
    d = CostRecognizer(cfg, goals, CostConfig(planner="fmm")).cost_differences(path)[-1]
    euclid = (4.0 + math.hypot(4.0, 1.5) - math.hypot(8.0, 1.5)) - 0.0
    assert d[0] - d[1] == pytest.approx(euclid, abs=0.06)


@pytest.mark.parametrize("planner,rel", [("dijkstra16", 0.03), ("fmm", 0.04)])
def test_finer_metrics_are_close_to_euclidean(planner, rel):
    grid = OccupancyGrid.from_world(_world(), resolution=0.1)
    d = distance_field(grid, (0.05, 0.05), planner)
    i, j = grid.cell(0.05, 0.05)
    for di, dj in ((10, 20), (5, 30), (20, 20), (0, 25)):
        assert d[i + di, j + dj] == pytest.approx(0.1 * math.hypot(di, dj), rel=rel), (di, dj)


def test_the_obvious_goal_behind_a_wall_is_the_one_the_detour_serves():
    # two goals right of a wall; G1 straight ahead behind it (reached through the top gap),
    # G2 below. A robot climbing towards the gap is going to G1 although G2 is closer to
    # where it is heading in straight-line terms.
    cfg = _world([{"type": "box", "x": 0.0, "y": -0.4, "size": [0.4, 5.2]}], goals=((2.0, 2.2), (2.0, -2.5)))
    goals = np.array([[2.0, 2.2], [2.0, -2.5]])
    rec = CostRecognizer(cfg, goals, CostConfig(temperature=0.5))
    path = _heading_path((-3.0, -2.0), (-0.6, 2.5))
    assert int(np.argmax(rec.score_trajectory(path)[-1])) == 0
    # G2 is unreachable except through the gap too, and costs more from the end of the path
    c = rec.cost_to_goals(path[-1:])[0]
    assert c[0] < c[1]


def test_online_update_equals_the_batched_trajectory_and_temperature_keeps_the_argmax():
    cfg = load_world("test_map")
    goals = np.array([(g.x, g.y) for g in cfg.goals])
    rec = CostRecognizer(cfg, goals)
    rng = np.random.default_rng(3)
    path = np.cumsum(np.vstack([[-4.0, 0.0], rng.normal(0.12, 0.05, (40, 2))]), axis=0)
    batched = rec.score_trajectory(path)
    rec.reset()
    online = np.stack([rec.update((x, y, 0.0)) for x, y in path])
    assert np.allclose(online, batched)
    hot = rec.score_trajectory(path, temperature=0.05)
    assert (np.argmax(hot, 1) == np.argmax(batched, 1)).all()
    # the softmax posterior does not depend on the formulation (they differ by c(O), per goal equal)
    a = CostRecognizer(cfg, goals, CostConfig(likelihood="softmax", formulation="observed")).score_trajectory(path)
    b = CostRecognizer(cfg, goals, CostConfig(likelihood="softmax", formulation="current")).score_trajectory(path)
    assert np.allclose(a, b)


def test_bad_settings_are_refused_with_the_field():
    for kw, field in (({"temperature": 0.0}, "temperature"), ({"resolution": -1.0}, "resolution"),
                      ({"formulation": "plan"}, "formulation"), ({"likelihood": "tanh"}, "likelihood"),
                      ({"inflation": -0.1}, "inflation"), ({"planner": "astar4"}, "planner")):
        with pytest.raises(ValueError, match=field):
            CostConfig(**kw)
    cfg = _world([{"type": "box", "x": 4.0, "y": 0.0, "size": [1.0, 1.0]}])
    with pytest.raises(ValueError, match="occupied"):
        CostRecognizer(cfg, np.array([[4.0, 0.0]]))
    with pytest.raises(ValueError, match="finite"):
        CostRecognizer(_world(), np.array([[4.0, 0.0]])).update((math.nan, 0.0, 0.0))
