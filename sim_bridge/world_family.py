"""The family of procedurally generated training worlds: seeded layouts of rooms, corridors
and clutter, built as :class:`sim_bridge.world_config.WorldConfig` objects.

Training and checkpoint selection draw their worlds from here; the evaluation maps
(``worlds/test_map*.yaml``, ``worlds/eval_*.yaml``) are never among them. One integer seed
fixes a layout completely (arena size, walls with doorways, corridors, boxes, cylinders);
the episode's start and goal are drawn by the world and the environment at reset, so one
layout serves many start/goal pairs. Layout kinds:

- ``clutter``: an open arena with 4-12 boxes and cylinders of mixed size;
- ``rooms``: the arena split by interior walls into two to four rooms joined by doorways
  0.8-1.6 m wide, with a little furniture;
- ``corridors``: parallel walls forming corridors 1.0-2.0 m wide with openings between them,
  and the odd obstacle in a corridor;
- ``field``: a band of obstacles between two open ends, so the drive from one side to the
  other must pick a gap.

Seeds for validation are taken from a range of their own (:data:`VALIDATION_SEED0`), so the
layouts a checkpoint is chosen on are not the ones it was trained on. Imports neither
pybullet nor anything of ``gr_drl_ros``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from sim_bridge.world_config import Box, Cylinder, LaserSpec, MovingSpec, Region, RobotSpec, WorldConfig

KINDS = ("clutter", "rooms", "corridors", "field")
#: layouts for validation (checkpoint selection) use seeds from here on; training draws below it
VALIDATION_SEED0 = 1_000_000_000
_WALL = 0.12  #: thickness of interior walls


@dataclass(frozen=True)
class FamilyConfig:
    """What the generator may build. The robot and laser are fixed: the policy's state spec
    depends on them."""

    kinds: tuple[str, ...] = KINDS  #: layout kinds drawn uniformly
    size_min: float = 8.0  #: arena side length range in metres (each side drawn separately)
    size_max: float = 12.0
    moving_max: int = 4  #: moving obstacles of the dynamic variant (the environment draws 0..max)
    goal_distance: tuple[float, float] = (1.0, 9.0)  #: random goal distance from the start
    robot: RobotSpec = RobotSpec()
    laser: LaserSpec = LaserSpec()
    moving: MovingSpec = MovingSpec()

    def __post_init__(self):
        bad = [k for k in self.kinds if k not in KINDS]
        if bad or not self.kinds:
            raise ValueError(f"FamilyConfig.kinds: unknown or empty {list(self.kinds)!r} (known: {list(KINDS)})")
        if not 4.0 <= self.size_min <= self.size_max:
            raise ValueError(f"FamilyConfig.size_min/size_max: need 4 <= min <= max, got "
                             f"{self.size_min}, {self.size_max}")
        if self.moving_max < 0:
            raise ValueError(f"FamilyConfig.moving_max must be >= 0, got {self.moving_max}")


def generate_world(seed: int, kind: Optional[str] = None, family: FamilyConfig = FamilyConfig(),
                   moving: Optional[int] = None) -> WorldConfig:
    """One layout of the family, fully determined by ``seed`` (and ``kind`` if given).

    Args:
        seed: the layout's seed (>= 0).
        kind: one of :data:`KINDS`; drawn from ``family.kinds`` by the seed when None.
        family: the generator's ranges.
        moving: moving obstacles of this world (default ``family.moving_max``).

    Returns:
        A world with no fixed goals (the episode's goal is drawn at reset) and no start
        region (the start is drawn anywhere free).
    """
    if seed < 0:
        raise ValueError(f"world family seed must be >= 0, got {seed}")
    rng = np.random.default_rng([seed, 0x5EED])
    if kind is None:
        kind = family.kinds[int(rng.integers(len(family.kinds)))]
    if kind not in KINDS:
        raise ValueError(f"unknown world family kind {kind!r} (known: {list(KINDS)})")
    w = float(rng.uniform(family.size_min, family.size_max))
    h = float(rng.uniform(family.size_min, family.size_max))
    arena = Region(-w / 2, w / 2, -h / 2, h / 2)
    boxes, cylinders = _BUILDERS[kind](rng, arena)
    n_moving = family.moving_max if moving is None else moving
    return WorldConfig(
        name=f"family_{kind}_{seed}", arena=arena, robot=family.robot, laser=family.laser,
        boxes=tuple(boxes), cylinders=tuple(cylinders), moving=replace(family.moving, count=n_moving),
        random_goal_distance=family.goal_distance, seed=seed % (2**31),
        source=f"sim_bridge.world_family:{kind}:{seed}")


def validation_worlds(count: int, family: FamilyConfig = FamilyConfig()) -> list[WorldConfig]:
    """``count`` layouts for checkpoint selection, kinds in turn, from the validation seeds."""
    return [generate_world(VALIDATION_SEED0 + i, family.kinds[i % len(family.kinds)], family)
            for i in range(count)]


# ---- layout builders: (rng, arena) -> (boxes, cylinders) ----------------------------------


def _scatter(rng: np.random.Generator, arena: Region, n: int, size: tuple[float, float],
             keep_out: list[Box] = ()) -> tuple[list[Box], list[Cylinder]]:
    """``n`` boxes and cylinders at random, clear of the ``keep_out`` boxes by 0.5 m."""
    boxes, cyls = [], []
    for _ in range(n):
        for _try in range(30):
            s = rng.uniform(*size, 2)
            x = rng.uniform(arena.x_min + s[0], arena.x_max - s[0])
            y = rng.uniform(arena.y_min + s[1], arena.y_max - s[1])
            if all(abs(x - k.x) > (k.sx + s[0]) / 2 + 0.5 or abs(y - k.y) > (k.sy + s[1]) / 2 + 0.5
                   for k in keep_out):
                break
        else:
            continue
        if rng.random() < 0.55:
            boxes.append(Box(float(x), float(y), float(s[0]), float(s[1]), float(rng.uniform(-math.pi, math.pi))))
        else:
            cyls.append(Cylinder(float(x), float(y), float(s[0] / 2)))
    return boxes, cyls


def _wall_with_doors(fixed: float, lo: float, hi: float, vertical: bool, doors: list[tuple[float, float]]
                     ) -> list[Box]:
    """Wall segments along a line (x = fixed if vertical, else y = fixed) from lo to hi,
    leaving the (centre, width) doorways open."""
    out, start = [], lo
    for c, wd in sorted(doors):
        end = c - wd / 2
        if end - start > 0.05:
            out.append((start, end))
        start = c + wd / 2
    if hi - start > 0.05:
        out.append((start, hi))
    boxes = []
    for a, b in out:
        mid, length = (a + b) / 2, b - a
        boxes.append(Box(fixed, mid, _WALL, length) if vertical else Box(mid, fixed, length, _WALL))
    return boxes


def _clutter(rng, arena):
    return _scatter(rng, arena, int(rng.integers(4, 13)), (0.3, 1.3))


def _door_centre(rng: np.random.Generator, a: float, b: float) -> float:
    """A doorway centre along a wall stretch [a, b], 0.9 m from its ends where it is long enough."""
    margin = min(0.9, (b - a) / 2)
    return float(rng.uniform(a + margin, b - margin))


def _rooms(rng, arena):
    boxes: list[Box] = []
    w, h = arena.x_max - arena.x_min, arena.y_max - arena.y_min
    splits_x = int(rng.integers(1, 3)) if w > 9 else 1
    splits_y = int(rng.integers(0, 2))
    xs = [arena.x_min + w * (i + 1) / (splits_x + 1) + rng.uniform(-0.8, 0.8) for i in range(splits_x)]
    ys = [arena.y_min + h * (j + 1) / (splits_y + 1) + rng.uniform(-0.8, 0.8) for j in range(splits_y)]
    bounds_y = [arena.y_min] + ys + [arena.y_max]
    bounds_x = [arena.x_min] + xs + [arena.x_max]
    for x in xs:  # one doorway per room the wall borders
        doors = [(_door_centre(rng, a, b), rng.uniform(0.8, 1.6)) for a, b in zip(bounds_y, bounds_y[1:])]
        boxes += _wall_with_doors(x, arena.y_min, arena.y_max, True, doors)
    for y in ys:
        doors = [(_door_centre(rng, a, b), rng.uniform(0.8, 1.6)) for a, b in zip(bounds_x, bounds_x[1:])]
        boxes += _wall_with_doors(y, arena.x_min, arena.x_max, False, doors)
    fb, fc = _scatter(rng, arena, int(rng.integers(1, 6)), (0.3, 0.9), keep_out=boxes)
    return boxes + fb, fc


def _corridors(rng, arena):
    vertical = bool(rng.random() < 0.5)
    lo, hi = (arena.x_min, arena.x_max) if vertical else (arena.y_min, arena.y_max)
    along = (arena.y_min, arena.y_max) if vertical else (arena.x_min, arena.x_max)
    boxes: list[Box] = []
    pos = lo + rng.uniform(1.0, 2.0)
    while pos < hi - 1.0:
        n_open = int(rng.integers(1, 3))
        doors = [(rng.uniform(along[0] + 0.8, along[1] - 0.8), rng.uniform(0.9, 1.6)) for _ in range(n_open)]
        if rng.random() < 0.5:  # a wall open at one end, as corridors often are
            end = along[0] if rng.random() < 0.5 else along[1]
            doors.append((end, 2 * rng.uniform(0.8, 1.4)))
        boxes += _wall_with_doors(float(pos), along[0], along[1], vertical, doors)
        pos += rng.uniform(1.0, 2.0) + _WALL
    fb, fc = _scatter(rng, arena, int(rng.integers(0, 4)), (0.25, 0.5))
    return boxes + fb, fc


def _field(rng, arena):
    vertical = bool(rng.random() < 0.5)
    w, h = arena.x_max - arena.x_min, arena.y_max - arena.y_min
    if vertical:  # the band spans y, the open ends are left and right
        band = Region(arena.x_min + 0.3 * w, arena.x_max - 0.3 * w, arena.y_min, arena.y_max)
    else:
        band = Region(arena.x_min, arena.x_max, arena.y_min + 0.3 * h, arena.y_max - 0.3 * h)
    b1, c1 = _scatter(rng, band, int(rng.integers(4, 9)), (0.4, 1.4))
    b2, c2 = _scatter(rng, arena, int(rng.integers(0, 4)), (0.3, 0.8))
    return b1 + b2, c1 + c2


_BUILDERS = {"clutter": _clutter, "rooms": _rooms, "corridors": _corridors, "field": _field}
