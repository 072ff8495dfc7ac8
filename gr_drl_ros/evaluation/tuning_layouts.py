"""The tuning layouts of :mod:`gr_drl_ros.evaluation.measures_study`: fixed, seeded layouts of the
training world family (``sim_bridge/worlds/train.yaml``), on which every candidate's settings are
fitted, so that nothing of an evaluation map enters a fit. No rclpy.
"""

from __future__ import annotations

import math

import numpy as np

from gr_drl_ros.core.baselines import OccupancyGrid, distance_field
from sim_bridge.world_config import WorldConfig, WorldConfigError, load_world, parse_world


def tuning_world(seed: int, dynamic: bool, n_goals: int = 5) -> WorldConfig:
    """A fixed layout of the training world family: train.yaml's arena, robot and laser, its
    random obstacle count and sizes drawn with ``seed``, ``n_goals`` free, mutually reachable
    goals at least 1 m apart and 2-8 m from a free start region; ``dynamic`` adds three
    moving obstacles of train.yaml's kind.

    Raises:
        RuntimeError: no valid layout within 200 draws (the seed's obstacles block too much).
    """
    base = load_world("train")
    a, ro = base.arena, base.random_obstacles
    rng = np.random.default_rng(10_000 + seed)
    for _ in range(200):
        obstacles = []
        for _ in range(int(rng.integers(ro.count_min, ro.count_max + 1))):
            s = rng.uniform(ro.size_min, ro.size_max, 2)
            x = float(rng.uniform(a.x_min + s[0] / 2, a.x_max - s[0] / 2))
            y = float(rng.uniform(a.y_min + s[1] / 2, a.y_max - s[1] / 2))
            if rng.random() < 0.5:
                obstacles.append({"type": "box", "x": x, "y": y, "size": [float(s[0]), float(s[1])],
                                  "yaw": float(rng.uniform(-math.pi, math.pi))})
            else:
                obstacles.append({"type": "cylinder", "x": x, "y": y, "radius": float(s[0] / 2)})
        sx, sy = rng.uniform(a.x_min + 1.0, a.x_max - 1.8), rng.uniform(a.y_min + 1.0, a.y_max - 1.8)
        doc = {"name": f"tune{seed}{'_dynamic' if dynamic else ''}",
               "arena": {"x": [a.x_min, a.x_max], "y": [a.y_min, a.y_max]},
               "robot": {"radius": base.robot.radius, "v_max": base.robot.v_max, "omega_max": base.robot.omega_max},
               "laser": {"beams": base.laser.beams, "fov": base.laser.fov, "range_min": base.laser.range_min,
                         "range_max": base.laser.range_max},
               "obstacles": obstacles, "start_region": {"x": [sx, sx + 0.8], "y": [sy, sy + 0.8]},
               "goal_tolerance": base.goal_tolerance, "dt": base.dt, "seed": seed,
               "goals": [{"name": "G1", "x": 0.0, "y": 0.0}]}
        if dynamic:
            m = base.moving
            doc["moving_obstacles"] = {"count": 3, "radius": m.radius, "speed_min": m.speed_min,
                                       "speed_max": m.speed_max, "turn_noise": m.turn_noise}
        try:  # the world check refuses a start region the obstacles leave no room in: draw again
            grid = OccupancyGrid.from_world(parse_world(doc), 0.1, base.robot.radius + 0.1)
        except WorldConfigError:
            continue
        corners = [(sx, sy), (sx + 0.8, sy), (sx, sy + 0.8), (sx + 0.8, sy + 0.8), (sx + 0.4, sy + 0.4)]
        if any(grid.occ[grid.cell(*c)] for c in corners):
            continue
        field = distance_field(grid, (sx + 0.4, sy + 0.4), "fmm")
        goals: list = []
        for _ in range(400):
            g = rng.uniform([a.x_min + 0.5, a.y_min + 0.5], [a.x_max - 0.5, a.y_max - 0.5])
            d = field[grid.cell(*g)]
            if not (np.isfinite(d) and 2.0 <= d <= 8.0) or grid.occ[grid.cell(*g)]:
                continue
            if all(math.hypot(g[0] - h[0], g[1] - h[1]) >= 1.0 for h in goals):
                goals.append((float(g[0]), float(g[1])))
            if len(goals) == n_goals:
                break
        if len(goals) == n_goals:
            doc["goals"] = [{"name": f"G{i + 1}", "x": x, "y": y} for i, (x, y) in enumerate(goals)]
            return parse_world(doc)
    raise RuntimeError(f"no valid tuning layout for seed {seed}")


def tuning_worlds(n: int, dynamic: bool) -> list[WorldConfig]:
    """The ``n`` tuning layouts (seeds 0..n-1, static or dynamic)."""
    return [tuning_world(s, dynamic) for s in range(n)]
