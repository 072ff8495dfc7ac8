"""The family tuning layouts (``measures_study --tune-family``): layouts of the procedural
training family from seeds of their own, with goal sets to the evaluation maps' recipe, built
the same every time. No ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gr_drl_ros.core.baselines import OccupancyGrid, distance_field
from gr_drl_ros.evaluation.tuning_layouts import TUNING_SEED0, family_tuning_world, tuning_worlds
from sim_bridge.world_config import evaluation_maps
from sim_bridge.world_family import KINDS, VALIDATION_SEED0


@pytest.mark.parametrize("seed", range(8))
def test_a_family_tuning_layout_follows_the_evaluation_maps_recipe(seed):
    w = family_tuning_world(seed, dynamic=False)
    goals = [(g.x, g.y) for g in w.goals]
    assert 4 <= len(goals) <= 6 and w.name not in evaluation_maps()
    assert w.name.startswith(f"tune_{KINDS[seed % len(KINDS)]}")
    gaps = sorted(math.dist(a, b) for i, a in enumerate(goals) for b in goals[i + 1:])
    assert 0.6 <= gaps[0] <= 0.95 and gaps[1] >= 0.6  # one close pair (two pairs may share a goal)
    r = w.start_region
    start = ((r.x_min + r.x_max) / 2, (r.y_min + r.y_max) / 2)
    heading = sum(w.start_yaw) / 2
    assert w.start_yaw[1] - w.start_yaw[0] == pytest.approx(0.8)
    off = [abs(math.remainder(math.atan2(g[1] - start[1], g[0] - start[0]) - heading, 2 * math.pi)) for g in goals]
    assert max(off) > 3 * math.pi / 4  # a goal behind the start
    grid = OccupancyGrid.from_world(w, 0.1, w.robot.radius + 0.1)
    field = distance_field(grid, start, "fmm")
    for g in goals:
        assert not grid.occ[grid.cell(*g)] and 1.5 <= field[grid.cell(*g)] <= 9.0


def test_family_tuning_layouts_are_fixed_and_come_from_their_own_seeds():
    a, b = tuning_worlds(4, True, family=True), tuning_worlds(4, True, family=True)
    assert a == b and len({w.name for w in a}) == 4
    assert all(w.moving.count == 3 for w in a)
    static = tuning_worlds(4, False, family=True)
    assert [w.goals for w in static] == [w.goals for w in a] and all(w.moving.count == 0 for w in static)
    assert TUNING_SEED0 > VALIDATION_SEED0 + 10 ** 6  # no validation layout among them
    seeds = [int(w.source.split(":")[2]) for w in a]
    assert all(s >= TUNING_SEED0 for s in seeds) and np.all(np.diff(seeds) != 0)
