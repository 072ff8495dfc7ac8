"""The tuning layouts of :mod:`gr_drl_ros.evaluation.measures_study`: fixed, seeded layouts of the
training worlds, on which every candidate's settings are fitted, so that nothing of an
evaluation map enters a fit. No rclpy.

Two sets:

- :func:`tuning_world` (the default): ``sim_bridge/worlds/train.yaml``'s open arena with
  random boxes and cylinders and five goals at least 1 m apart;
- :func:`family_tuning_world` (``measures_study --tune-family``): layouts of the procedural
  training family (:mod:`sim_bridge.world_family`: clutter, rooms, corridors, fields), drawn
  from seeds of their own (:data:`TUNING_SEED0`, neither training's nor validation's), with
  goal sets built to the evaluation maps' recipe (issue 12: 4-6 goals, two of them within
  1 m of each other, one behind the start, all reachable), so that a temperature fitted there
  has seen goals as hard to tell apart as those it is deployed on, drawn afresh.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gr_drl_ros.core.baselines import OccupancyGrid, distance_field
from sim_bridge.world_config import Goal, Region, WorldConfig, WorldConfigError, load_world, parse_world
from sim_bridge.world_family import KINDS, VALIDATION_SEED0, generate_world

#: the family tuning layouts' seeds start here: above every validation seed
#: (``VALIDATION_SEED0 + i``), and training draws below those
TUNING_SEED0 = 2 * VALIDATION_SEED0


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


def tuning_worlds(n: int, dynamic: bool, family: bool = False) -> list[WorldConfig]:
    """The ``n`` tuning layouts (seeds 0..n-1, static or dynamic): :func:`tuning_world`, or
    :func:`family_tuning_world` with ``family``."""
    make = family_tuning_world if family else tuning_world
    return [make(s, dynamic) for s in range(n)]


def family_tuning_world(seed: int, dynamic: bool) -> WorldConfig:
    """A tuning layout of the procedural training family, kinds in turn (``seed`` % 4 of
    :data:`sim_bridge.world_family.KINDS`), with a goal set to the evaluation maps' recipe:
    4-6 goals 1.5-9 m of path from a free 0.8 m start square, the robot facing one way
    (start yaw within 0.4 rad of a drawn heading), one goal behind it (more than 135 degrees
    off that heading), one pair 0.6-0.95 m apart, the others at least 1 m from every goal;
    ``dynamic`` adds three moving obstacles.

    Raises:
        RuntimeError: no valid goal set within 50 layouts of the seed's kind.
    """
    kind = KINDS[seed % len(KINDS)]
    rng = np.random.default_rng([TUNING_SEED0, seed])
    for attempt in range(50):
        layout = generate_world(TUNING_SEED0 + 1000 * attempt + seed, kind, moving=3 if dynamic else 0)
        world = _with_goal_set(layout, rng)
        if world is not None:
            suffix = "_dynamic" if dynamic else ""
            return dataclasses.replace(world, name=f"tune_{kind}{seed}{suffix}",
                                       source=f"{layout.source}:tuning{suffix}")
    raise RuntimeError(f"no valid family tuning layout for seed {seed} ({kind})")


def _with_goal_set(world: WorldConfig, rng: np.random.Generator) -> WorldConfig | None:
    """``world`` with a start square, a start heading and goals to the recipe of
    :func:`family_tuning_world`, or None where the layout leaves no room for them."""
    grid = OccupancyGrid.from_world(world, 0.1, world.robot.radius + 0.1)
    a = world.arena
    for _ in range(20):
        sx, sy = rng.uniform(a.x_min + 0.6, a.x_max - 1.4), rng.uniform(a.y_min + 0.6, a.y_max - 1.4)
        corners = [(sx, sy), (sx + 0.8, sy), (sx, sy + 0.8), (sx + 0.8, sy + 0.8), (sx + 0.4, sy + 0.4)]
        if not any(grid.occ[grid.cell(*c)] for c in corners):
            break
    else:
        return None
    start = (sx + 0.4, sy + 0.4)
    yaw = float(rng.uniform(-math.pi, math.pi))
    field = distance_field(grid, start, "fmm")

    def reachable(p) -> bool:
        c = grid.cell(*p)
        return not grid.occ[c] and bool(np.isfinite(field[c])) and 1.5 <= field[c] <= 9.0

    pts = [p for p in rng.uniform([a.x_min + 0.4, a.y_min + 0.4], [a.x_max - 0.4, a.y_max - 0.4], (600, 2))
           if reachable(p)]
    off = [abs(math.remainder(math.atan2(p[1] - start[1], p[0] - start[0]) - yaw, 2 * math.pi)) for p in pts]
    behind = [p for p, o in zip(pts, off) if o > 3 * math.pi / 4]
    if not behind or len(pts) < 8:
        return None
    goals = [behind[0]]
    # the close pair: a point and one 0.6-0.95 m from it
    pair = next(((p, q) for i, p in enumerate(pts) for q in pts[i + 1:]
                 if 0.6 <= math.dist(p, q) <= 0.95 and min(math.dist(p, goals[0]), math.dist(q, goals[0])) >= 1.0),
                None)
    if pair is None:
        return None
    goals += list(pair)
    want = int(rng.integers(4, 7))
    for p in pts:
        if len(goals) == want:
            break
        if all(math.dist(p, g) >= 1.0 for g in goals):
            goals.append(p)
    if len(goals) < want:
        return None
    order = rng.permutation(len(goals))  # the pair and the goal behind are not always G1-G3
    return dataclasses.replace(
        world, goals=tuple(Goal(f"G{i + 1}", float(goals[k][0]), float(goals[k][1])) for i, k in enumerate(order)),
        start_region=Region(sx, sx + 0.8, sy, sy + 0.8), start_yaw=(yaw - 0.4, yaw + 0.4))
