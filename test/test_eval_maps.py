"""The shipped evaluation maps (sim_bridge/worlds/eval_*.yaml): each has 3-8 goals, two of
them within 1 m, one behind the start, a narrow passage on a shortest route, every goal
reachable from the whole start region by a robot of radius 0.2 m (a grid path search), and
a dynamic variant that differs only in its moving obstacles. None is named by training."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from gr_drl_ros.core.baselines import OccupancyGrid, _bilinear, distance_field
from sim_bridge.world_config import WORLDS_DIR, load_world

ROOT = Path(__file__).resolve().parents[1]
EVAL_MAPS = sorted(p.stem for p in WORLDS_DIR.glob("eval_*.yaml") if not p.stem.endswith("_dynamic"))
RES = 0.05


def test_at_least_three_evaluation_maps_with_dynamic_variants():
    assert len(EVAL_MAPS) >= 3, EVAL_MAPS
    for name in EVAL_MAPS:
        assert (WORLDS_DIR / f"{name}_dynamic.yaml").is_file(), name


def _start_centre(cfg) -> tuple[float, float, float]:
    r = cfg.start_region
    return (r.x_min + r.x_max) / 2, (r.y_min + r.y_max) / 2, sum(cfg.start_yaw) / 2


@pytest.mark.parametrize("name", EVAL_MAPS)
def test_goal_set_shape(name):
    cfg = load_world(name)
    assert 3 <= len(cfg.goals) <= 8
    pts = [(g.x, g.y) for g in cfg.goals]
    closest = min(math.dist(a, b) for i, a in enumerate(pts) for b in pts[i + 1:])
    assert closest < 1.0, f"{name}: no two goals within 1 m (closest {closest:.2f} m)"
    # goals stay apart by more than twice the goal tolerance, or one would end every trial
    assert closest > 2 * cfg.goal_tolerance
    # a goal behind the start: more than 90 degrees off the start heading range, every way
    sx, sy, _ = _start_centre(cfg)
    lo, hi = cfg.start_yaw
    behind = [g.name for g in cfg.goals
              if all(abs(math.remainder(math.atan2(g.y - sy, g.x - sx) - yaw, 2 * math.pi)) > math.pi / 2
                     for yaw in (lo, hi))]
    assert behind, f"{name}: no goal behind the start"


@pytest.mark.parametrize("name", EVAL_MAPS)
def test_every_goal_reachable_from_the_whole_start_region(name):
    cfg = load_world(name)
    grid = OccupancyGrid.from_world(cfg, RES, cfg.robot.radius)
    labels, _ = ndimage.label(~grid.occ, structure=np.ones((3, 3)))
    X, Y = grid.centres()
    r = cfg.start_region
    # World.reset draws starts 0.3 m clear of obstacles: those cells must all connect
    clear = OccupancyGrid.from_world(cfg, RES, cfg.robot.radius + 0.3)
    in_start = (X >= r.x_min) & (X <= r.x_max) & (Y >= r.y_min) & (Y <= r.y_max) & ~clear.occ
    assert in_start.sum() > 20, f"{name}: the start region has almost no free room"
    start_labels = set(labels[in_start].tolist())
    assert len(start_labels) == 1 and 0 not in start_labels, start_labels
    for g in cfg.goals:
        i, j = grid.cell(g.x, g.y)
        assert not grid.occ[i, j], f"{name}: goal {g.name} is too close to an obstacle"
        assert labels[i, j] in start_labels, f"{name}: goal {g.name} unreachable from the start region"


@pytest.mark.parametrize("name", EVAL_MAPS)
def test_a_narrow_passage_lies_on_a_shortest_route(name):
    """A robot twice as wide as ours (radius 0.4 m, 0.8 m across) either cannot reach some
    goal or must go at least 1 m further: some shortest route uses a gap under 0.8 m."""
    cfg = load_world(name)
    sx, sy, _ = _start_centre(cfg)
    grows = []
    for g in cfg.goals:
        cost = []
        for infl in (cfg.robot.radius, 0.4):
            grid = OccupancyGrid.from_world(cfg, 0.1, infl)
            try:
                field = distance_field(grid, (g.x, g.y), "dijkstra8")
            except ValueError:  # the goal itself is inside the wider robot's inflation
                cost.append(math.inf)
                continue
            cost.append(float(_bilinear(field, grid, np.array([[sx, sy]]))[0]))
        assert math.isfinite(cost[0]), f"{name}: {g.name} unreachable"
        grows.append(cost[1] - cost[0])
    assert max(grows) > 1.0, f"{name}: no narrow passage on a shortest route (detours {grows})"


@pytest.mark.parametrize("name", EVAL_MAPS)
def test_dynamic_variant_differs_only_in_moving_obstacles(name):
    static, dynamic = load_world(name), load_world(f"{name}_dynamic")
    assert dynamic.moving.count >= 2 and static.moving.count == 0
    assert dynamic.name == f"{name}_dynamic"
    assert replace(dynamic, name=static.name, moving=static.moving, source=static.source) == static


def test_training_names_no_evaluation_map():
    """No evaluation map (nor the test map) is named by the training code or its config."""
    names = EVAL_MAPS + [f"{n}_dynamic" for n in EVAL_MAPS]
    files = list((ROOT / "gr_drl_ros" / "training").glob("*.py"))
    assert files
    for f in files:
        text = f.read_text()
        for n in names:
            assert n not in text, f"{f.relative_to(ROOT)} names the evaluation map {n}"
