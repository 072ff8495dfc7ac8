"""World description: the YAML schema, its validation, and the shipped world files.

A world is data. This module owns the dataclasses that describe one (arena, robot, laser,
static and moving obstacles, candidate goals, start region, randomisation) and the loader
that turns a YAML file into them, failing with a message that names the file, the field and
the offending value. It imports neither pybullet nor rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
import yaml

WORLDS_DIR = Path(__file__).resolve().parent / "worlds"
#: the world every executable uses when none is given (simulator, navigator, recogniser's goals,
#: demo, launch files, ``evaluate bag``): the test map with moving obstacles, the fullest live case
DEFAULT_WORLD = "test_map_dynamic"


def evaluation_maps() -> list[str]:
    """The shipped evaluation maps, static variants (each has a ``<name>_dynamic`` twin): the
    test map and every ``eval_*``. Training, tuning and checkpoint selection use none of them."""
    return ["test_map"] + sorted(p.stem for p in WORLDS_DIR.glob("eval_*.yaml") if not p.stem.endswith("_dynamic"))


#: The largest |coordinate| in metres a world file may use: far beyond any arena here, small
#: enough that distances, grids and PyBullet stay well inside float precision.
COORD_LIMIT = 1e4
#: Clearance (m, beyond the robot's radius) that a start position keeps from every obstacle and
#: wall: the margin World.reset draws starts with.
START_MARGIN = 0.3


class WorldConfigError(ValueError):
    """A world file is malformed; the message names the file, the field and the value."""


@dataclass(frozen=True)
class RobotSpec:
    """The differential-drive robot."""

    radius: float = 0.2  #: body radius in metres
    v_max: float = 0.5  #: forward speed limit in m/s (no reversing, as in the paper)
    omega_max: float = 1.0  #: turn-rate limit in rad/s

    def clamp(self, v: float, omega: float) -> tuple[float, float]:
        """A command clamped to the limits (forward only, as the policy drives)."""
        return min(max(v, 0.0), self.v_max), min(max(omega, -self.omega_max), self.omega_max)


@dataclass(frozen=True)
class LaserSpec:
    """The planar laser, centred on the robot, covering its front."""

    beams: int = 180
    fov: float = math.pi  #: total field of view in radians, centred on the heading
    range_min: float = 0.1
    range_max: float = 7.0


@dataclass(frozen=True)
class Box:
    """An axis-aligned-in-yaw box obstacle: centre (x, y), full size (sx, sy), yaw."""

    x: float
    y: float
    sx: float
    sy: float
    yaw: float = 0.0
    height: float = 0.5


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder obstacle."""

    x: float
    y: float
    radius: float
    height: float = 0.5


@dataclass(frozen=True)
class MovingSpec:
    """Moving obstacles: cylinders that wander below the robot's speed."""

    count: int = 0
    radius: float = 0.2
    speed_min: float = 0.1
    speed_max: float = 0.25
    #: standard deviation of the heading random walk, rad per sqrt(second)
    turn_noise: float = 0.8


@dataclass(frozen=True)
class Region:
    """An axis-aligned rectangle [x_min, x_max] x [y_min, y_max]."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max


@dataclass(frozen=True)
class Goal:
    """A named candidate goal."""

    name: str
    x: float
    y: float


@dataclass(frozen=True)
class RandomObstacles:
    """Randomisation of static obstacles for the training world (drawn at each reset)."""

    count_min: int = 0
    count_max: int = 0
    size_min: float = 0.3
    size_max: float = 1.2


@dataclass(frozen=True)
class WorldConfig:
    """A whole world. ``arena`` is the free interior bounded by walls."""

    name: str
    arena: Region
    robot: RobotSpec = field(default_factory=RobotSpec)
    laser: LaserSpec = field(default_factory=LaserSpec)
    boxes: tuple[Box, ...] = ()
    cylinders: tuple[Cylinder, ...] = ()
    moving: MovingSpec = field(default_factory=MovingSpec)
    goals: tuple[Goal, ...] = ()
    start_region: Optional[Region] = None
    #: start heading range in radians (uniform)
    start_yaw: tuple[float, float] = (-math.pi, math.pi)
    random_obstacles: RandomObstacles = field(default_factory=RandomObstacles)
    #: training worlds draw a random goal anywhere free at this distance range from the start
    random_goal_distance: tuple[float, float] = (1.0, 8.0)
    goal_tolerance: float = 0.3  #: eta: the goal counts as reached below this distance
    dt: float = 0.1  #: control period in seconds
    seed: int = 0
    source: str = "<memory>"

    @property
    def randomised(self) -> bool:
        return self.random_obstacles.count_max > 0 or not self.goals

    def goal_by_name(self, name: str) -> Goal:
        for g in self.goals:
            if g.name == name:
                return g
        raise KeyError(f"world '{self.name}' has no goal '{name}' (has {[g.name for g in self.goals]})")

    def with_moving(self, count: int) -> "WorldConfig":
        """A copy with ``count`` moving obstacles (the dynamic variant of a static world)."""
        from dataclasses import replace

        return replace(self, moving=replace(self.moving, count=count))


# ---- loading -----------------------------------------------------------------------------


class _Reader:
    """Reads typed fields out of a YAML mapping and names the path on error."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, msg: str) -> WorldConfigError:
        # a field name is the file's text: control characters are shown escaped, so the error
        # stays one line
        shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in path)
        return WorldConfigError(f"{self.source}: field '{shown}': {msg}")

    def mapping(self, d: Any, path: str) -> dict:
        if d is None:
            return {}
        if not isinstance(d, dict):
            raise self.fail(path, f"expected a mapping, got {_short(d)}")
        return d

    def number(self, d: dict, key: str, path: str, default: Any = None, *, lo: float = -math.inf,
               hi: float = math.inf, positive: bool = False, integer: bool = False) -> Any:
        full = f"{path}.{key}" if path else key
        if key not in d:
            if default is None:
                raise self.fail(full, "is required")
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(full, f"expected a number, got {_short(v)}")
        if not _finite(v):
            raise self.fail(full, f"must be finite, got {_short(v)}")
        if integer and not (isinstance(v, int) or float(v).is_integer()):
            raise self.fail(full, f"expected an integer, got {v!r}")
        if positive and v <= 0:
            raise self.fail(full, f"must be > 0, got {v!r}")
        if not lo <= v <= hi:
            raise self.fail(full, f"must be in [{lo}, {hi}], got {v!r}")
        return int(v) if integer else float(v)

    def region(self, d: Any, path: str) -> Region:
        d = self.mapping(d, path)
        if isinstance(d, dict) and set(d) >= {"x", "y"}:
            extra = set(d) - {"x", "y"}
            if extra:
                raise self.fail(f"{path}.{sorted(map(str, extra))[0]}", "unknown field (known: x, y)")
            xs = self.pair(d, "x", path, None, lo=-COORD_LIMIT, hi=COORD_LIMIT)
            ys = self.pair(d, "y", path, None, lo=-COORD_LIMIT, hi=COORD_LIMIT)
            r = Region(xs[0], xs[1], ys[0], ys[1])
            if r.x_min >= r.x_max or r.y_min >= r.y_max:
                raise self.fail(path, f"min must be below max, got x={d['x']!r} y={d['y']!r}")
            return r
        raise self.fail(path, f"expected {{x: [min, max], y: [min, max]}}, got {_short(d)}")

    def pair(self, d: dict, key: str, path: str, default: Optional[tuple[float, float]], *,
             lo: float = -math.inf, hi: float = math.inf) -> tuple[float, float]:
        full = f"{path}.{key}" if path else key
        if key not in d and default is None:
            raise self.fail(full, "is required")
        v = d.get(key, list(default or ()))
        if not (isinstance(v, list) and len(v) == 2
                and all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in v)):
            raise self.fail(full, f"expected [min, max], got {_short(v)}")
        if not all(_finite(e) for e in v):
            raise self.fail(full, f"must be finite, got {v!r}")
        if not all(lo <= e <= hi for e in v):
            raise self.fail(full, f"must be in [{lo}, {hi}], got {v!r}")
        if not v[0] <= v[1]:
            raise self.fail(full, f"expected [min, max] with min <= max, got {v!r}")
        return float(v[0]), float(v[1])


_TOP_KEYS = {"name", "arena", "robot", "laser", "obstacles", "moving_obstacles", "goals",
             "start_region", "start_yaw", "random_obstacles", "random_goal_distance",
             "goal_tolerance", "dt", "seed"}


def parse_world(data: Any, source: str = "<memory>") -> WorldConfig:
    """Build a :class:`WorldConfig` from parsed YAML.

    Raises:
        WorldConfigError: naming ``source``, the field path and the bad value.
    """
    r = _Reader(source)
    d = r.mapping(data, "<top>")
    unknown = set(d) - _TOP_KEYS
    if unknown:
        raise r.fail(sorted(map(str, unknown))[0], f"unknown field (known: {sorted(_TOP_KEYS)})")
    name = d.get("name", Path(source).stem)
    if not isinstance(name, str) or not name.strip() or len(name) > 200:
        raise r.fail("name", f"expected a non-empty string, got {name!r}")
    if "arena" not in d:
        raise r.fail("arena", "is required")
    arena = r.region(d["arena"], "arena")
    robot = _parse_robot(r, d)
    laser = _parse_laser(r, d)
    boxes, cylinders = _parse_obstacles(r, d)
    moving = _parse_moving(r, d, robot)
    goals = _parse_goals(r, d, arena)
    start_region = r.region(d["start_region"], "start_region") if "start_region" in d else None
    if start_region is not None and not _inside(start_region, arena):
        raise r.fail("start_region", f"must lie inside the arena {_fmt(arena)}, got {_fmt(start_region)}")
    random_obstacles = _parse_random_obstacles(r, d)

    cfg = WorldConfig(
        name=name, arena=arena, robot=robot, laser=laser, boxes=tuple(boxes),
        cylinders=tuple(cylinders), moving=moving, goals=tuple(goals), start_region=start_region,
        start_yaw=r.pair(d, "start_yaw", "", (-math.pi, math.pi), lo=-100.0, hi=100.0),
        random_obstacles=random_obstacles,
        random_goal_distance=r.pair(d, "random_goal_distance", "", (1.0, 8.0), lo=0.0, hi=4 * COORD_LIMIT),
        goal_tolerance=r.number(d, "goal_tolerance", "", 0.3, positive=True, hi=100.0),
        dt=r.number(d, "dt", "", 0.1, positive=True, hi=1.0),
        seed=r.number(d, "seed", "", 0, lo=0, hi=2**63 - 1, integer=True),
        source=source)
    where = cfg.start_region or cfg.arena
    if free_start_fraction(cfg) == 0.0:
        raise r.fail("start_region" if cfg.start_region else "arena",
                     f"no robot of radius {cfg.robot.radius} fits in {_fmt(where)} {START_MARGIN} m clear "
                     "of the walls and static obstacles")
    return cfg


def _parse_robot(r: "_Reader", d: dict) -> RobotSpec:
    rd = r.mapping(d.get("robot"), "robot")
    return RobotSpec(
        radius=r.number(rd, "radius", "robot", 0.2, positive=True, hi=2.0),
        v_max=r.number(rd, "v_max", "robot", 0.5, positive=True, hi=5.0),
        omega_max=r.number(rd, "omega_max", "robot", 1.0, positive=True, hi=10.0))


def _parse_laser(r: "_Reader", d: dict) -> LaserSpec:
    ld = r.mapping(d.get("laser"), "laser")
    laser = LaserSpec(
        beams=r.number(ld, "beams", "laser", 180, lo=2, hi=4096, integer=True),
        fov=r.number(ld, "fov", "laser", math.pi, positive=True, hi=2 * math.pi),
        range_min=r.number(ld, "range_min", "laser", 0.1, lo=0.0),
        range_max=r.number(ld, "range_max", "laser", 7.0, positive=True, hi=100.0))
    if laser.range_min >= laser.range_max:
        raise r.fail("laser.range_min", f"must be below range_max ({laser.range_max}), got {laser.range_min}")
    return laser


def _parse_obstacles(r: "_Reader", d: dict) -> tuple[list[Box], list[Cylinder]]:
    boxes, cylinders = [], []
    obs = d.get("obstacles", []) or []
    if not isinstance(obs, list):
        raise r.fail("obstacles", f"expected a list, got {obs!r}")
    for i, o in enumerate(obs):
        p = f"obstacles[{i}]"
        o = r.mapping(o, p)
        kind = o.get("type")
        if kind == "box":
            size = o.get("size")
            if not (isinstance(size, list) and len(size) == 2
                    and all(isinstance(e, (int, float)) and not isinstance(e, bool)
                            and math.isfinite(e) and 0 < e <= 2 * COORD_LIMIT for e in size)):
                raise r.fail(f"{p}.size", f"expected [sx, sy] with finite positive sizes, got {size!r}")
            boxes.append(Box(r.number(o, "x", p, **_COORD), r.number(o, "y", p, **_COORD),
                             float(size[0]), float(size[1]), r.number(o, "yaw", p, 0.0, lo=-100.0, hi=100.0)))
        elif kind == "cylinder":
            cylinders.append(Cylinder(r.number(o, "x", p, **_COORD), r.number(o, "y", p, **_COORD),
                                      r.number(o, "radius", p, positive=True, hi=COORD_LIMIT)))
        else:
            raise r.fail(f"{p}.type", f"expected 'box' or 'cylinder', got {kind!r}")
    return boxes, cylinders


def _parse_moving(r: "_Reader", d: dict, robot: RobotSpec) -> MovingSpec:
    md = r.mapping(d.get("moving_obstacles"), "moving_obstacles")
    moving = MovingSpec(
        count=r.number(md, "count", "moving_obstacles", 0, lo=0, hi=100, integer=True),
        radius=r.number(md, "radius", "moving_obstacles", 0.2, positive=True, hi=2.0),
        speed_min=r.number(md, "speed_min", "moving_obstacles", 0.1, lo=0.0, hi=5.0),
        speed_max=r.number(md, "speed_max", "moving_obstacles", 0.25, lo=0.0, hi=5.0),
        turn_noise=r.number(md, "turn_noise", "moving_obstacles", 0.8, lo=0.0, hi=100.0))
    if moving.speed_min > moving.speed_max:
        raise r.fail("moving_obstacles.speed_min",
                     f"must not exceed speed_max ({moving.speed_max}), got {moving.speed_min}")
    if moving.speed_max >= robot.v_max:
        raise r.fail("moving_obstacles.speed_max",
                     f"must stay below the robot's v_max ({robot.v_max}), got {moving.speed_max}")
    return moving


def _parse_goals(r: "_Reader", d: dict, arena: Region) -> list[Goal]:
    goals = []
    entries = d.get("goals", []) or []
    if not isinstance(entries, list):
        raise r.fail("goals", f"expected a list, got {entries!r}")
    for i, g in enumerate(entries):
        p = f"goals[{i}]"
        g = r.mapping(g, p)
        gname = g.get("name", f"G{i + 1}")
        if not isinstance(gname, str):
            raise r.fail(f"{p}.name", f"expected a string, got {gname!r}")
        gx, gy = r.number(g, "x", p, **_COORD), r.number(g, "y", p, **_COORD)
        if not arena.contains(gx, gy):
            raise r.fail(p, f"goal ({gx}, {gy}) lies outside the arena")
        goals.append(Goal(gname, gx, gy))
    if len({g.name for g in goals}) != len(goals):
        raise r.fail("goals", f"goal names must be unique, got {[g.name for g in goals]}")
    return goals


def _parse_random_obstacles(r: "_Reader", d: dict) -> RandomObstacles:
    ro = r.mapping(d.get("random_obstacles"), "random_obstacles")
    spec = RandomObstacles(
        count_min=r.number(ro, "count_min", "random_obstacles", 0, lo=0, hi=100, integer=True),
        count_max=r.number(ro, "count_max", "random_obstacles", 0, lo=0, hi=100, integer=True),
        size_min=r.number(ro, "size_min", "random_obstacles", 0.3, positive=True, hi=100.0),
        size_max=r.number(ro, "size_max", "random_obstacles", 1.2, positive=True, hi=100.0))
    if spec.count_min > spec.count_max:
        raise r.fail("random_obstacles.count_min", f"must not exceed count_max "
                     f"({spec.count_max}), got {spec.count_min}")
    if spec.size_min > spec.size_max:
        raise r.fail("random_obstacles.size_min", f"must not exceed size_max "
                     f"({spec.size_max}), got {spec.size_min}")
    return spec


_COORD = dict(lo=-COORD_LIMIT, hi=COORD_LIMIT)


def _finite(v: Any) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer too large for a float
        return False


def _short(v: Any, limit: int = 80) -> str:
    """``repr(v)`` cut to ``limit`` characters: a rejection stays one readable line."""
    text = repr(v)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _fmt(r: Region) -> str:
    return f"x=[{r.x_min:g}, {r.x_max:g}] y=[{r.y_min:g}, {r.y_max:g}]"


def _inside(inner: Region, outer: Region) -> bool:
    return (outer.x_min <= inner.x_min and inner.x_max <= outer.x_max
            and outer.y_min <= inner.y_min and inner.y_max <= outer.y_max)


def free_start_fraction(cfg: WorldConfig, margin: float = START_MARGIN, cells: int = 120) -> float:
    """The fraction of a grid over the start region where the robot can be placed.

    A position is free when the robot's disc stays ``margin`` clear of the walls and of every
    static obstacle (random and moving obstacles are drawn later, around the start). The grid
    covers where :meth:`sim_bridge.world.World.sample_free` draws starts: the start region (the
    arena if none) shrunk by the robot's radius. 0.0 means no start can ever be drawn.
    """
    r, a, rad = cfg.start_region or cfg.arena, cfg.arena, cfg.robot.radius
    reach = rad + margin
    x0, x1 = r.x_min + rad, r.x_max - rad
    y0, y1 = r.y_min + rad, r.y_max - rad
    if x0 > x1 or y0 > y1:
        return 0.0
    gx, gy = np.meshgrid(np.linspace(x0, x1, cells), np.linspace(y0, y1, cells))
    x, y = gx.ravel(), gy.ravel()
    free = ((x - a.x_min >= reach) & (a.x_max - x >= reach)
            & (y - a.y_min >= reach) & (a.y_max - y >= reach))
    for b in cfg.boxes:  # distance to a yawed rectangle: in its frame, to the clamped point
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        dx, dy = x - b.x, y - b.y
        u, v = c * dx + s * dy, -s * dx + c * dy
        ou = np.maximum(np.abs(u) - b.sx / 2, 0.0)
        ov = np.maximum(np.abs(v) - b.sy / 2, 0.0)
        free &= np.hypot(ou, ov) >= reach
    for cy in cfg.cylinders:
        free &= np.hypot(x - cy.x, y - cy.y) - cy.radius >= reach
    return float(free.mean())


def resolve_world_path(name_or_path: str | Path) -> Path:
    """A shipped world by name (``test_map``, ``test_map_dynamic``, ``train``) or a file path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    return WORLDS_DIR / f"{name_or_path}.yaml"


def load_world(name_or_path: str | Path) -> WorldConfig:
    """Load and validate a world file.

    Raises:
        WorldConfigError: the file is missing, not YAML, or has a bad field.
    """
    path = resolve_world_path(name_or_path)
    if not path.is_file():
        shipped = sorted(q.stem for q in WORLDS_DIR.glob("*.yaml"))
        raise WorldConfigError(f"{path}: world file not found (shipped worlds: {shipped})")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf8"))
    except yaml.YAMLError as e:
        raise WorldConfigError(f"{path}: not valid YAML: {' '.join(str(e).split())}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise WorldConfigError(f"{path}: cannot be read ({type(e).__name__}: {e})") from None
    return parse_world(data, str(path))
