"""The simulated world: one PyBullet client, a kinematic differential-drive robot, a ray-cast
laser, collisions, static obstacles and obstacles that wander.

This is the single implementation of kinematics, laser and collision: the training
environment (:mod:`gr_drl_ros.training.nav_env`), the offline evaluator and ``sim_node`` all step a
:class:`World`. PyBullet runs in DIRECT mode and is only used for geometry (ray casts and
closest-point queries); the robot is kinematic, integrated exactly along its arc at the
control period. No rclpy here.

Size: the module is one class and its tuning constants, about 500 lines: building, the
geometry queries, the laser, reset and stepping share one client and one set of body ids; the
planar geometry that needs neither is in :mod:`sim_bridge.geometry`.
"""

from __future__ import annotations

import functools
import logging
import math
import weakref
from operator import itemgetter
from dataclasses import dataclass
from typing import Optional

import numpy as np

# the kinematics are imported from here by the tests
from sim_bridge.geometry import (LookupGrid, StaticShapes, beam_angles, unicycle_step,  # noqa: F401
                                 wrap_angle, yaw_quaternion)
from sim_bridge.world_config import Box, Cylinder, Goal, WorldConfig

log = logging.getLogger(__name__)

_OBST_HEIGHT = 0.5
# Every body is centred on the laser plane. Round things (the robot, cylinders, moving
# obstacles) are spheres there: their cross-section in the plane is the same disc as a
# cylinder's, collision and closest-point distances between bodies centred in one plane
# are the planar ones, and Bullet ray-tests a sphere analytically (a cylinder goes through
# GJK and made the laser 2-3x slower).
_PLANE_Z = _OBST_HEIGHT / 2
_RAY_HEIGHT = _PLANE_Z


def _disconnect(client) -> None:
    """Disconnect a BulletClient once; its __del__ then has nothing left to do."""
    try:
        client.disconnect()
    except Exception:  # already gone
        pass
    client._client = -1


class _QuietStdout:
    """Silence file descriptor 1 (pybullet prints from C on import and on connect)."""

    def __enter__(self):
        import os
        import sys

        sys.stdout.flush()
        self._fd = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
        return self

    def __exit__(self, *exc):
        import os

        os.dup2(self._fd, 1)
        os.close(self._fd)
        return False


def _bullet():
    """Import pybullet quietly (its import prints a build line on stdout)."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()), _QuietStdout():
        import pybullet
        import pybullet_utils.bullet_client as bc
    return pybullet, bc


#: Extra reach (metres) of the 2D prefilter in front of Bullet's closest-point queries. A body
#: farther than this beyond the query radius plus margin cannot be within the margin, so it
#: is not asked about (the answer is the same, the query is skipped). Bullet's shapes here
#: have their margins inside the nominal dimensions, so any positive slack is exact;
#: 0.1 m leaves room for rounding.
_PREFILTER_SLACK = 0.1
_first, _third = itemgetter(0), itemgetter(2)  #: body id and hit fraction of a ray result
#: Cell size of the prefilter's lookup grid. After ``_GRID_AFTER`` queries with one reach and
#: unchanged static geometry, a grid over the arena lists per cell every static body that
#: could be within that reach of any point of the cell (a superset of the exact test), so a
#: query is one lookup. The count keeps the randomised training world, whose obstacles change
#: at every reset, from building grids it would use only a few times.
_GRID_CELL = 0.25
_GRID_AFTER = 200
#: The robot body's collision-filter mask: 0, so Bullet's ray test skips it in its broad
#: phase. The laser's rays start just outside the robot and point away from it, so they can
#: never hit it, but every ray starts inside its bounding box and would cost a narrow-phase
#: test. (Closest-point queries between two given bodies ignore the filter; rayTestBatch's
#: own collisionFilterMask is applied only after the narrow phase, and changing a body's
#: filter re-inserts it into the broad phase, so per-scan culling by filters costs more
#: than it saves: measured.)
_ROBOT_FILTER_MASK = 0


@dataclass
class StepResult:
    """What one control step did."""

    collided: bool  #: the robot touched an obstacle or wall this step
    blocked: bool  #: the motion was undone because of the collision (``block_on_collision``)


class World:
    """A PyBullet world built from a :class:`WorldConfig`.

    Args:
        config: the world description.
        seed: seeds every random draw (obstacle layout, moving obstacles, starts).
        block_on_collision: when True a colliding move is undone (the robot stays put, as
            a real robot pressed against a wall would); when False the robot ends up in
            the obstacle and the episode is expected to end.
    """

    def __init__(self, config: WorldConfig, seed: Optional[int] = None,
                 block_on_collision: bool = False, laser_threads: int = 1):
        if laser_threads < 0:
            raise ValueError(f"laser_threads must be >= 0 (0 = all cores), got {laser_threads}")
        self.cfg = config
        #: threads Bullet uses for the laser's ray batch (0 = all cores). The ranges are the
        #: same for any value; one thread suits training, where every core runs its own world.
        self.laser_threads = laser_threads
        self.block_on_collision = block_on_collision
        self.rng = np.random.default_rng(config.seed if seed is None else seed)
        pb, bc = _bullet()
        self._pb = pb
        with _QuietStdout():
            self.client = bc.BulletClient(connection_mode=pb.DIRECT)
        # disconnect when the world is collected or at interpreter exit, while pybullet is still
        # loaded: BulletClient's own __del__ runs too late at exit and prints a TypeError
        self._finalizer = weakref.finalize(self, _disconnect, self.client)
        self.client.setGravity(0, 0, 0)
        robot = config.robot
        col = self.client.createCollisionShape(pb.GEOM_SPHERE, radius=robot.radius)
        self.robot_id = self.client.createMultiBody(0, col, -1, [0, 0, _PLANE_Z])
        self.client.setCollisionFilterGroupMask(self.robot_id, -1, 1, _ROBOT_FILTER_MASK)
        # the raw module functions with the client id bound: BulletClient's per-call
        # attribute lookup costs more than the queries themselves on the hot path
        cid = self.client._client
        self._closest = functools.partial(pb.getClosestPoints, physicsClientId=cid)
        self._reset_body = functools.partial(pb.resetBasePositionAndOrientation, physicsClientId=cid)
        self._ray_batch = functools.partial(pb.rayTestBatch, numThreads=laser_threads, physicsClientId=cid)
        #: 2D shapes of the static bodies (walls, boxes, cylinders, random obstacles) for the
        #: prefilter: body id -> its box (cx, cy, cos, sin, hx, hy) or circle (cx, cy, r)
        self._box_ids: list[int] = []
        self._box_geo: list[tuple[float, float, float, float, float, float]] = []
        self._circ_ids: list[int] = []
        self._circ_geo: list[tuple[float, float, float]] = []
        self._static_geo = None
        self._grids: dict[float, object] = {}  #: reach -> query count, then the lookup grid
        self._static_ids: list[int] = []
        self._random_ids: list[int] = []
        self._moving_ids: list[int] = []
        self.boxes: list[Box] = []
        self.cylinders: list[Cylinder] = []
        self._build_walls()
        for b in config.boxes:
            self._static_ids.append(self._add_box(b))
        for c in config.cylinders:
            self._static_ids.append(self._add_cylinder(c))
        self.boxes += list(config.boxes)
        self.cylinders += list(config.cylinders)
        self.moving_xy = np.zeros((0, 2))
        self.moving_heading = np.zeros(0)
        self.moving_speed = np.zeros(0)
        self.beam_angles = beam_angles(config.laser)
        n = len(self.beam_angles)
        self._ray_from = np.full((n, 3), _RAY_HEIGHT)
        self._ray_to = np.full((n, 3), _RAY_HEIGHT)
        self.x = self.y = self.yaw = 0.0
        self.v = self.omega = 0.0
        self.time = 0.0
        self.steps = 0
        self.goal: Optional[Goal] = None

    # ---- construction ---------------------------------------------------------------------

    def _build_walls(self) -> None:
        a, t = self.cfg.arena, 0.1
        w, h = a.x_max - a.x_min, a.y_max - a.y_min
        cx, cy = (a.x_min + a.x_max) / 2, (a.y_min + a.y_max) / 2
        self.walls = [Box(cx, a.y_max + t / 2, w + 2 * t, t), Box(cx, a.y_min - t / 2, w + 2 * t, t),
                      Box(a.x_max + t / 2, cy, t, h), Box(a.x_min - t / 2, cy, t, h)]
        for b in self.walls:
            self._static_ids.append(self._add_box(b))

    def _add_box(self, b: Box) -> int:
        pb, c = self._pb, self.client
        shape = c.createCollisionShape(pb.GEOM_BOX, halfExtents=[b.sx / 2, b.sy / 2, _PLANE_Z])
        bid = c.createMultiBody(0, shape, -1, [b.x, b.y, _PLANE_Z],
                                c.getQuaternionFromEuler([0, 0, b.yaw]))
        self._box_ids.append(bid)
        self._box_geo.append((b.x, b.y, math.cos(b.yaw), math.sin(b.yaw), b.sx / 2, b.sy / 2))
        self._invalidate_geometry()
        return bid

    def _add_cylinder(self, cy: Cylinder) -> int:
        pb, c = self._pb, self.client
        shape = c.createCollisionShape(pb.GEOM_SPHERE, radius=cy.radius)
        bid = c.createMultiBody(0, shape, -1, [cy.x, cy.y, _PLANE_Z])
        self._circ_ids.append(bid)
        self._circ_geo.append((cy.x, cy.y, cy.radius))
        self._invalidate_geometry()
        return bid

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        self._finalizer()

    # ---- queries --------------------------------------------------------------------------

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw

    def _obstacle_ids(self) -> list[int]:
        return self._static_ids + self._random_ids + self._moving_ids

    def _clearance_ok(self, body: int, margin: float, ids: list[int]) -> bool:
        """No body of ``ids`` (other than ``body``) within ``margin`` of ``body``: Bullet's
        closest-point query, asked only about the bodies the caller's prefilter kept."""
        closest = self._closest
        return all(not closest(body, o, margin) for o in ids if o != body)

    def _geometry(self) -> "StaticShapes":
        """The static 2D shapes as arrays (built lazily; invalidated when bodies change)."""
        if self._static_geo is None:
            boxes = np.array(self._box_geo, dtype=float).reshape(-1, 6)
            circles = np.array(self._circ_geo, dtype=float).reshape(-1, 3)
            self._static_geo = StaticShapes(np.array(self._box_ids, dtype=int), *boxes.T,
                                             np.array(self._circ_ids, dtype=int), *circles.T)
        return self._static_geo

    def _invalidate_geometry(self) -> None:
        self._static_geo = None
        self._grids = {}

    def _static_near(self, x: float, y: float, reach: float) -> list[int]:
        """Static bodies that may come within ``reach`` of the point (x, y): every body that
        does, maybe a few more (the caller asks Bullet about them). Do not modify the list."""
        grid = self._grids.get(reach, 0)
        if isinstance(grid, LookupGrid):
            i, j = int((x - grid.x0) // _GRID_CELL), int((y - grid.y0) // _GRID_CELL)
            if 0 <= i < grid.nx and 0 <= j < grid.ny:
                return grid.cells[i * grid.ny + j]
        elif grid >= _GRID_AFTER:
            self._grids[reach] = self._build_grid(reach)
        else:
            self._grids[reach] = grid + 1
        return self._static_near_exact(x, y, reach)

    def _build_grid(self, reach: float) -> "LookupGrid":
        """The lookup grid of :meth:`_static_near` for one reach (1 m beyond the arena)."""
        a = self.cfg.arena
        x0, y0 = a.x_min - 1.0, a.y_min - 1.0
        nx = int(math.ceil((a.x_max + 1.0 - x0) / _GRID_CELL))
        ny = int(math.ceil((a.y_max + 1.0 - y0) / _GRID_CELL))
        gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * _GRID_CELL,
                             y0 + (np.arange(ny) + 0.5) * _GRID_CELL, indexing="ij")
        px, py = gx.ravel()[:, None], gy.ravel()[:, None]
        shapes = self._geometry()
        # a point of the cell is at most half a diagonal from its centre
        lim = reach + _PREFILTER_SLACK + _GRID_CELL * math.sqrt(0.5) + 1e-9
        near_box = shapes.box_distance_sq(px, py) < lim * lim
        near_circ = np.hypot(px - shapes.circle_x, py - shapes.circle_y) < lim + shapes.circle_radius
        ids = np.concatenate([shapes.box_ids, shapes.circle_ids]).tolist()
        mask = np.concatenate([near_box, near_circ], axis=1)
        cells = [[ids[k] for k in np.flatnonzero(row)] for row in mask]
        return LookupGrid(x0, y0, nx, ny, cells)

    def _static_near_exact(self, x: float, y: float, reach: float) -> list[int]:
        """Static bodies whose 2D shape comes within ``reach`` (+ slack) of the point (x, y)."""
        shapes = self._geometry()
        reach = reach + _PREFILTER_SLACK
        near = shapes.box_ids[shapes.box_distance_sq(x, y) < reach * reach].tolist()
        lim = reach + shapes.circle_radius
        dx, dy = x - shapes.circle_x, y - shapes.circle_y
        near += shapes.circle_ids[dx * dx + dy * dy < lim * lim].tolist()
        return near

    def _moving_near(self, x: float, y: float, reach: float, skip: int = -1) -> list[int]:
        """Moving bodies (but the ``skip``-th) whose disc comes within ``reach`` (+ slack)."""
        lim = reach + self.cfg.moving.radius + _PREFILTER_SLACK
        lim2 = lim * lim
        out = []
        for j, (mx, my) in enumerate(self.moving_xy.tolist()):
            if j != skip and (mx - x) ** 2 + (my - y) ** 2 < lim2:
                out.append(self._moving_ids[j])
        return out

    def _robot_clear_at(self, margin: float) -> bool:
        """The robot body, where Bullet has it now (``self.x, self.y``), is ``margin`` clear."""
        reach = self.cfg.robot.radius + margin
        near = self._static_near(self.x, self.y, reach) + self._moving_near(self.x, self.y, reach)
        return self._clearance_ok(self.robot_id, margin, near)

    def robot_collides(self) -> bool:
        """True when the robot body touches any obstacle or wall."""
        return not self._robot_clear_at(0.0)

    def scan(self) -> np.ndarray:
        """Cast the laser from the current pose.

        Returns:
            ``beams`` ranges in metres from the robot centre; beams that hit nothing read
            ``inf`` (as a LaserScan does beyond ``range_max``).
        """
        lz, r0 = self.cfg.laser, self.cfg.robot.radius + 1e-3
        ang = self.yaw + self.beam_angles
        ca, sa = np.cos(ang), np.sin(ang)
        frm, to = self._ray_from, self._ray_to
        frm[:, 0] = self.x + r0 * ca
        frm[:, 1] = self.y + r0 * sa
        to[:, 0] = self.x + lz.range_max * ca
        to[:, 1] = self.y + lz.range_max * sa
        # pybullet reads (n, 3) float64 arrays directly, faster than from nested lists
        hits = self._ray_batch(frm, to)
        n = len(hits)
        frac = np.fromiter(map(_third, hits), float, n)
        ranges = r0 + frac * (lz.range_max - r0)
        ranges[np.fromiter(map(_first, hits), float, n) < 0] = np.inf
        return np.maximum(ranges, lz.range_min)

    def occupied(self, x: float, y: float, margin: float) -> bool:
        """Whether a robot-sized disc at (x, y) comes within ``margin`` of an obstacle."""
        reach = self.cfg.robot.radius + margin
        near = self._static_near(x, y, reach) + self._moving_near(x, y, reach)
        if not near:
            return False
        self._reset_body(self.robot_id, [x, y, _PLANE_Z], [0, 0, 0, 1])
        free = self._clearance_ok(self.robot_id, margin, near)
        self._reset_body(self.robot_id, [self.x, self.y, _PLANE_Z], yaw_quaternion(self.yaw))
        return not free

    # ---- episode --------------------------------------------------------------------------

    def sample_free(self, region=None, margin: float = 0.3, tries: int = 500) -> tuple[float, float]:
        """A random position whose robot-sized disc is ``margin`` clear of every obstacle."""
        r = region or self.cfg.arena
        rad = self.cfg.robot.radius
        for _ in range(tries):
            x = self.rng.uniform(r.x_min + rad, r.x_max - rad)
            y = self.rng.uniform(r.y_min + rad, r.y_max - rad)
            if not self.occupied(x, y, margin):
                return float(x), float(y)
        raise RuntimeError(f"world '{self.cfg.name}': no free position found in {r} after {tries} tries")

    def reset(self, start: Optional[tuple[float, float, float]] = None,
              goal: Optional[Goal] = None, moving_count: Optional[int] = None,
              seed: Optional[int] = None) -> None:
        """Start a new episode.

        Args:
            start: (x, y, yaw); drawn from the start region (or anywhere free) when None.
            goal: the goal of this episode; training worlds draw a free random one when None
                and the world lists no goals, otherwise one of the world's goals is drawn.
            moving_count: number of moving obstacles (default: the world's count).
            seed: reseeds the world's generator first (reproducible episodes).
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        cfg, c = self.cfg, self.client
        for b in self._random_ids + self._moving_ids:
            c.removeBody(b)
        self._forget(self._random_ids)
        self._random_ids, self._moving_ids = [], []
        self.moving_xy = np.zeros((0, 2))
        self.boxes = list(cfg.boxes)
        self.cylinders = list(cfg.cylinders)
        ro = cfg.random_obstacles
        if ro.count_max > 0:
            for _ in range(int(self.rng.integers(ro.count_min, ro.count_max + 1))):
                s = self.rng.uniform(ro.size_min, ro.size_max, 2)
                x = self.rng.uniform(cfg.arena.x_min + s[0] / 2, cfg.arena.x_max - s[0] / 2)
                y = self.rng.uniform(cfg.arena.y_min + s[1] / 2, cfg.arena.y_max - s[1] / 2)
                if self.rng.random() < 0.5:
                    b = Box(float(x), float(y), float(s[0]), float(s[1]), float(self.rng.uniform(-math.pi, math.pi)))
                    self._random_ids.append(self._add_box(b))
                    self.boxes.append(b)
                else:
                    cyl = Cylinder(float(x), float(y), float(s[0] / 2))
                    self._random_ids.append(self._add_cylinder(cyl))
                    self.cylinders.append(cyl)

        if start is None:
            sx, sy = self.sample_free(cfg.start_region, margin=0.3)
            start = (sx, sy, float(self.rng.uniform(*cfg.start_yaw)))
        self.x, self.y, self.yaw = float(start[0]), float(start[1]), wrap_angle(float(start[2]))
        if goal is None:
            if cfg.goals:
                goal = cfg.goals[int(self.rng.integers(len(cfg.goals)))]
            else:
                goal = self._random_goal()
        self.goal = goal
        self._reset_body(self.robot_id, [self.x, self.y, _PLANE_Z], yaw_quaternion(self.yaw))

        n = cfg.moving.count if moving_count is None else moving_count
        self._spawn_moving(n)
        self.v = self.omega = 0.0
        self.time = 0.0
        self.steps = 0

    def _forget(self, ids: list[int]) -> None:
        """Drop removed bodies from the prefilter's shapes."""
        gone = set(ids)
        if not gone:
            return
        keep = [k for k, b in enumerate(self._box_ids) if b not in gone]
        self._box_ids = [self._box_ids[k] for k in keep]
        self._box_geo = [self._box_geo[k] for k in keep]
        keep = [k for k, b in enumerate(self._circ_ids) if b not in gone]
        self._circ_ids = [self._circ_ids[k] for k in keep]
        self._circ_geo = [self._circ_geo[k] for k in keep]
        self._invalidate_geometry()

    def _random_goal(self) -> Goal:
        lo, hi = self.cfg.random_goal_distance
        for _ in range(500):
            gx, gy = self.sample_free(margin=0.25)
            if lo <= math.hypot(gx - self.x, gy - self.y) <= hi:
                return Goal("random", gx, gy)
        raise RuntimeError(f"world '{self.cfg.name}': no goal at distance {lo}-{hi} m from the start")

    def _spawn_moving(self, n: int) -> None:
        m, c, pb = self.cfg.moving, self.client, self._pb
        xy, keep_out = [], [(self.x, self.y, 1.0)]
        if self.goal is not None:
            keep_out.append((self.goal.x, self.goal.y, 0.6))
        keep_out += [(g.x, g.y, 0.6) for g in self.cfg.goals]
        shape = c.createCollisionShape(pb.GEOM_SPHERE, radius=m.radius)
        for _ in range(n):
            for _try in range(500):
                x = self.rng.uniform(self.cfg.arena.x_min + m.radius, self.cfg.arena.x_max - m.radius)
                y = self.rng.uniform(self.cfg.arena.y_min + m.radius, self.cfg.arena.y_max - m.radius)
                if any(math.hypot(x - kx, y - ky) < d for kx, ky, d in keep_out):
                    continue
                if any(math.hypot(x - px, y - py) < 2 * m.radius + 0.2 for px, py in xy):
                    continue
                bid = c.createMultiBody(0, shape, -1, [x, y, _PLANE_Z])
                if self._clearance_ok(bid, 0.05, self._static_near(x, y, m.radius + 0.05)):
                    self._moving_ids.append(bid)
                    xy.append((x, y))
                    break
                c.removeBody(bid)
        self.moving_xy = np.array(xy, dtype=float).reshape(-1, 2)
        self.moving_heading = self.rng.uniform(-math.pi, math.pi, len(xy))
        self.moving_speed = self.rng.uniform(m.speed_min, m.speed_max, len(xy))

    # ---- stepping -------------------------------------------------------------------------

    def clamp_command(self, v: float, omega: float) -> tuple[float, float]:
        """Clamp a command to the robot's limits (:meth:`RobotSpec.clamp`)."""
        return self.cfg.robot.clamp(v, omega)

    def step(self, v: float, omega: float) -> StepResult:
        """Advance one control period with the command (v, omega), clamped to the limits."""
        v, omega = self.clamp_command(float(v), float(omega))
        dt = self.cfg.dt
        self._step_moving(dt)
        prev = (self.x, self.y, self.yaw)
        self.x, self.y, self.yaw = unicycle_step(self.x, self.y, self.yaw, v, omega, dt)
        self._reset_body(self.robot_id, [self.x, self.y, _PLANE_Z], yaw_quaternion(self.yaw))
        collided = self.robot_collides()
        blocked = False
        if collided and self.block_on_collision:
            self.x, self.y, self.yaw = prev
            self._reset_body(self.robot_id, [self.x, self.y, _PLANE_Z], yaw_quaternion(self.yaw))
            blocked = True
            v = omega = 0.0
        self.v, self.omega = v, omega
        self.time += dt
        self.steps += 1
        return StepResult(collided, blocked)

    def _step_moving(self, dt: float) -> None:
        if not self._moving_ids:
            return
        m, a, reset = self.cfg.moving, self.cfg.arena, self._reset_body
        clear_robot = self.cfg.robot.radius + m.radius + 0.1
        for i, bid in enumerate(self._moving_ids):
            self.moving_heading[i] += self.rng.normal(0.0, m.turn_noise * math.sqrt(dt))
            h, s = self.moving_heading[i], self.moving_speed[i]
            ox, oy = self.moving_xy[i]
            nx, ny = ox + s * dt * math.cos(h), oy + s * dt * math.sin(h)
            if not (a.x_min + m.radius <= nx <= a.x_max - m.radius):
                self.moving_heading[i] = math.pi - h
                continue
            if not (a.y_min + m.radius <= ny <= a.y_max - m.radius):
                self.moving_heading[i] = -h
                continue
            # moving obstacles yield to the robot instead of running into it from behind,
            # where its front-facing laser cannot see them
            if math.hypot(nx - self.x, ny - self.y) < clear_robot:
                self.moving_heading[i] = h + math.pi
                continue
            others = self._static_near(nx, ny, m.radius) + self._moving_near(nx, ny, m.radius, skip=i)
            if not others:  # nothing anywhere near: the move is free, Bullet need not be asked
                reset(bid, [nx, ny, _PLANE_Z], [0, 0, 0, 1])
                self.moving_xy[i] = (nx, ny)
                continue
            reset(bid, [nx, ny, _PLANE_Z], [0, 0, 0, 1])
            if not self._clearance_ok(bid, 0.0, others):
                reset(bid, [ox, oy, _PLANE_Z], [0, 0, 0, 1])
                self.moving_heading[i] = h + math.pi + self.rng.normal(0.0, 0.5)
                continue
            self.moving_xy[i] = (nx, ny)

    def goal_distance(self) -> float:
        """Distance from the robot to the episode's goal."""
        assert self.goal is not None
        return math.hypot(self.goal.x - self.x, self.goal.y - self.y)
