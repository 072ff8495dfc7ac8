"""The controllers of the agent zoo: how each observed robot (or person) drives to a goal.

- ``self``: the recogniser's own TD3 actor (:class:`gr_drl_ros.core.navigator.Navigator`),
  exactly what ``navigator_node`` drives with. The recogniser's likelihood compares the
  observed action with this very actor, so this is the upper bound, not a test.
- ``td3:PATH``: another trained TD3 policy (another seed or other reward weights) driving
  through the same navigator core.
- ``planner``: a global grid planner and a path follower, the way most real robots move
  (Nav2's planner server and regulated pure pursuit controller). The static map is
  rasterised and inflated (a lethal radius plus an exponentially decaying cost, as Nav2's
  inflation layer), the shortest path is found with :func:`scipy.sparse.csgraph.dijkstra`
  on the 8-connected grid, and the follower steers at a lookahead point, slows down on
  tight curvature, near obstacles seen by the laser and on approach, and turns on the spot
  when the path is behind it. When the laser shows an obstacle on the path ahead (a moving
  obstacle), it replans with the laser's returns marked lethal.
- ``dwa``: a local planner that samples (v, omega) within the acceleration limits, rolls
  each pair out for ``sim_time`` seconds and scores progress on a geodesic distance field
  (scikit-fmm's fast marching from the goal over the inflated map, the role of DWB's
  GoalDist critic), distance to and heading along a global plan made once at the start
  (PathDist, PathAlign) and clearance from the laser's returns (BaseObstacle); trajectories
  that hit a return or a lethal cell are discarded; none left, it turns on the spot. It
  does not replan: dynamic obstacles are the local planner's business.
- ``teleop``: a person with a joystick who knows the map (the planner's route) and steers by
  eye at a point ahead: commands reach the robot after a reaction lag, the stick moves
  smoothly with a high gain (so turns overshoot), cruising speed changes now and then,
  there are pauses, and in some trials a wrong turn (heading for a wrong place for a few
  seconds) that is then corrected by re-planning from where the robot is.

Every controller has ``reset(world, goal, seed=None)`` and ``act(pose, ranges, prev_cmd) ->
(v, omega)``; it reads the static map at reset (a robot's map, :mod:`gr_drl_ros.evaluation.costmap`)
and only its own pose and laser afterwards. Parameters are frozen dataclasses; randomness comes
from a generator seeded by the parameters' ``seed`` and the trial's seed. Specs, trials and the
success report are in :mod:`gr_drl_ros.evaluation.agents`. No rclpy.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Optional, Protocol, Sequence

import numpy as np

from gr_drl_ros.evaluation.costmap import (CostMap, ahead_distance, geodesic_field, grid_path, laser_points,
                                          sample_field, world_map, wrap_angles)
from sim_bridge.world_config import Goal

log = logging.getLogger(__name__)


class Controller(Protocol):
    """What every agent of the zoo offers: a controller that drives one trial at a time."""

    name: str

    def reset(self, world, goal: Goal, seed: Optional[int] = None) -> None:
        """Start a trial in ``world`` (already reset) towards ``goal``."""

    def act(self, pose: Sequence[float], ranges: np.ndarray, prev_cmd: Sequence[float]
            ) -> tuple[float, float]:
        """The command (v, omega) for this observation."""


def _rng(seed: int, trial_seed: Optional[int]) -> np.random.Generator:
    return np.random.default_rng([seed] if trial_seed is None else [seed, int(trial_seed)])


@dataclass(frozen=True)
class PolicyParams:
    """A trained TD3 actor driving through :class:`gr_drl_ros.core.navigator.Navigator`."""

    #: the checkpoint (``self``: the recogniser's model, filled in by :func:`parse_agent_spec`)
    path: str = ""
    seed: int = 0  #: unused (the actor is deterministic); kept so every agent has a seed


class TD3Agent:
    """``self`` and ``td3:PATH``: a trained actor, exactly as ``navigator_node`` drives."""

    def __init__(self, params: PolicyParams, name: str = "td3"):
        from gr_drl_ros.core.navigator import load_for
        from gr_drl_ros.paths import resolve

        if not params.path:
            raise ValueError(f"agent '{name}' needs a model path (td3:PATH)")
        self.name, self.params = name, params
        self.policy = load_for(resolve(params.path))
        self.nav = None

    def reset(self, world, goal: Goal, seed: Optional[int] = None) -> None:
        from gr_drl_ros.core.navigator import NavGoal, Navigator, spec_mismatches
        from gr_drl_ros.core.state import StateSpec

        cfg = world.cfg
        bad = spec_mismatches(self.policy.spec, StateSpec(
            beams=cfg.laser.beams, range_max=cfg.laser.range_max, v_max=cfg.robot.v_max,
            omega_max=cfg.robot.omega_max))
        if bad:
            raise ValueError(f"model {self.params.path} does not fit world '{cfg.name}': {'; '.join(bad)}")
        self.nav = Navigator(self.policy, cfg.goal_tolerance, NavGoal(goal.name, goal.x, goal.y))

    def act(self, pose, ranges, prev_cmd) -> tuple[float, float]:
        cmd = self.nav.step(pose, ranges)
        return cmd.v, cmd.omega


@dataclass(frozen=True)
class PlannerParams:
    """Global grid planner + regulated pure pursuit (``planner``)."""

    speed: float = 0.5  #: cruising speed, m/s (clamped to the robot's v_max)
    lookahead: float = 0.6  #: lookahead distance along the path, m
    inflation: float = 0.3  #: lethal radius around obstacles for the robot's centre, m
    resolution: float = 0.05  #: grid cell, m
    cost_scale: float = 3.0  #: extra traversal cost right at the inflation edge
    cost_decay: float = 0.25  #: decay length of that cost, m
    min_turn_radius: float = 0.6  #: below this path radius the speed scales down (curvature)
    slow_distance: float = 0.6  #: laser clearance ahead below which the speed scales down, m
    approach_distance: float = 0.6  #: distance to the goal below which the speed scales down, m
    min_speed: float = 0.08  #: floor of the regulated speed while moving, m/s
    rotate_angle: float = 0.9  #: turn on the spot when the lookahead point is this far off, rad
    heading_gain: float = 2.0  #: omega per rad of heading error when turning on the spot
    check_distance: float = 1.5  #: how far along the path the laser is checked for blockage, m
    replan_period: float = 1.0  #: at most one replan per this many seconds
    seed: int = 0

    def __post_init__(self) -> None:
        for f in ("speed", "lookahead", "resolution", "min_turn_radius", "slow_distance",
                  "approach_distance", "heading_gain", "check_distance", "cost_decay"):
            if not getattr(self, f) > 0:
                raise ValueError(f"planner {f} must be > 0, got {getattr(self, f)}")
        if self.inflation < 0 or self.cost_scale < 0 or self.min_speed < 0 or self.replan_period < 0:
            raise ValueError("planner inflation, cost_scale, min_speed and replan_period must be >= 0")


class _Follower:
    """A global path, how far along it the robot is, and replanning when the laser shows it
    blocked: the part the planner and the teleoperator share."""

    def __init__(self, inflation: float, resolution: float, cost_scale: float, cost_decay: float,
                 check_distance: float, replan_period: float):
        self.inflation, self.resolution = inflation, resolution
        self.cost_scale, self.cost_decay = cost_scale, cost_decay
        self.check_distance, self.replan_period = check_distance, replan_period

    def reset(self, world, goal: Goal) -> None:
        self.cfg = world.cfg
        self.beam_angles = np.asarray(world.beam_angles, dtype=float)
        self.cmap = CostMap.from_map(world_map(world), self.resolution, self.inflation,
                                     self.cost_scale, self.cost_decay)
        self.goal = np.array([goal.x, goal.y])
        self.dt = world.cfg.dt
        self.t = 0.0
        self.last_plan = -math.inf
        self.path: Optional[np.ndarray] = None
        self.k = 0
        self.replans = 0

    def plan(self, xy: Sequence[float], points: Optional[np.ndarray] = None,
             target: Optional[np.ndarray] = None) -> bool:
        extra = None
        if points is not None and len(points):
            # the returns are marked lethal only away from the robot itself
            far = np.hypot(points[:, 0] - xy[0], points[:, 1] - xy[1]) > self.inflation + 0.1
            extra = self.cmap.cells_of(points[far], self.inflation)
        path = grid_path(self.cmap, xy, self.goal if target is None else target, extra)
        self.last_plan = self.t
        if path is None:
            return False
        self.path, self.k = path, 0
        return True

    def advance(self, xy: Sequence[float]) -> None:
        """Move the path index to the nearest path point within the next 2 m of path."""
        seg = self.path[self.k:self.k + int(2.0 / self.resolution) + 2]
        self.k += int(np.argmin(np.hypot(seg[:, 0] - xy[0], seg[:, 1] - xy[1])))

    def lookahead_point(self, xy: Sequence[float], distance: float) -> np.ndarray:
        rest = self.path[self.k:]
        d = np.hypot(rest[:, 0] - xy[0], rest[:, 1] - xy[1])
        far = np.flatnonzero(d >= distance)
        return rest[far[0]] if far.size else rest[-1]

    def blocked(self, xy: Sequence[float], points: np.ndarray) -> bool:
        """A laser return within the robot's clearance of the next ``check_distance`` of path."""
        if not len(points):
            return False
        n = int(self.check_distance / self.resolution) + 1
        ahead = self.path[self.k:self.k + n]
        near = points[np.hypot(points[:, 0] - xy[0], points[:, 1] - xy[1]) < self.check_distance + 0.5]
        if not len(near) or not len(ahead):
            return False
        d = np.hypot(ahead[:, None, 0] - near[None, :, 0], ahead[:, None, 1] - near[None, :, 1])
        return bool(np.min(d) < self.cfg.robot.radius + 0.05)

    def step(self, pose: Sequence[float], ranges: np.ndarray) -> np.ndarray:
        """Update the path for this observation; returns the laser points."""
        points = laser_points(pose, ranges, self.beam_angles, self.cfg.laser.range_max)
        xy = pose[:2]
        if self.path is None:
            self.plan(xy)
        if self.path is not None:
            self.advance(xy)
            if self.blocked(xy, points) and self.t - self.last_plan >= self.replan_period:
                if self.plan(xy, points):
                    self.replans += 1
        self.t += self.dt
        return points


class PlannerAgent:
    """``planner``: global grid planner with inflation and a regulated pure pursuit follower."""

    name = "planner"

    def __init__(self, params: PlannerParams = PlannerParams()):
        self.params = params
        self.follower = _Follower(params.inflation, params.resolution, params.cost_scale,
                                  params.cost_decay, params.check_distance, params.replan_period)

    def reset(self, world, goal: Goal, seed: Optional[int] = None) -> None:
        self.follower.reset(world, goal)
        self.robot = world.cfg.robot
        self.front = np.abs(np.asarray(world.beam_angles)) < 1.0

    def act(self, pose, ranges, prev_cmd) -> tuple[float, float]:
        p, f = self.params, self.follower
        f.step(pose, ranges)
        if f.path is None:  # no way through right now: wait, turning towards the goal
            err = math.remainder(math.atan2(f.goal[1] - pose[1], f.goal[0] - pose[0]) - pose[2], 2 * math.pi)
            return 0.0, float(np.clip(p.heading_gain * err, -self.robot.omega_max, self.robot.omega_max))
        look = f.lookahead_point(pose[:2], p.lookahead)
        dx, dy = look[0] - pose[0], look[1] - pose[1]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        xr, yr = c * dx + s * dy, -s * dx + c * dy
        alpha = math.atan2(yr, xr)
        wmax = self.robot.omega_max
        if abs(alpha) > p.rotate_angle:
            return 0.0, float(np.clip(p.heading_gain * alpha, -wmax, wmax))
        lookahead_sq = max(xr * xr + yr * yr, 1e-6)
        curvature = 2.0 * yr / lookahead_sq
        v = min(p.speed, self.robot.v_max)
        if abs(curvature) > 1e-9 and 1.0 / abs(curvature) < p.min_turn_radius:
            v *= (1.0 / abs(curvature)) / p.min_turn_radius
        r = np.asarray(ranges, dtype=float)[self.front]
        clear = float(np.min(r)) if r.size else math.inf
        if clear < p.slow_distance:
            v *= max(clear - self.robot.radius, 0.0) / max(p.slow_distance - self.robot.radius, 1e-6)
        dist = float(np.hypot(*(f.goal - np.asarray(pose[:2]))))
        if dist < p.approach_distance:
            v *= max(dist / p.approach_distance, 0.3)
        v = max(v, p.min_speed) if clear > self.robot.radius + 0.1 else 0.0
        omega = v * curvature
        if abs(omega) > wmax:
            v, omega = wmax / abs(curvature), math.copysign(wmax, omega)
        if v == 0.0:
            omega = float(np.clip(p.heading_gain * alpha, -wmax, wmax))
        return float(v), float(omega)


@dataclass(frozen=True)
class DWAParams:
    """Sampling local planner in the manner of Nav2's DWB (``dwa``)."""

    speed: float = 0.5  #: top speed, m/s (clamped to the robot's v_max)
    sim_time: float = 1.5  #: how far ahead each sample is rolled out, s
    v_samples: int = 7
    omega_samples: int = 15
    acc_v: float = 1.0  #: acceleration limit, m/s^2 (the dynamic window)
    acc_omega: float = 4.0  #: angular acceleration limit, rad/s^2
    inflation: float = 0.2  #: lethal radius for the static map, m (laser clearance adds ``safety``)
    path_inflation: float = 0.3  #: lethal radius of the global plan's map, m
    resolution: float = 0.05
    progress_weight: float = 3.0  #: per metre of geodesic distance left at the rollout's end
    path_weight: float = 2.0  #: per metre between the rollout's end and the global plan
    heading_weight: float = 0.8  #: per rad between the final yaw and the plan's direction there
    clearance_weight: float = 0.6  #: scale of exp(-(clearance - radius) / 0.15)
    align_lookahead: float = 0.5  #: how far along the plan the heading critic looks, m
    safety: float = 0.05  #: a rollout closer than radius + safety to a laser return is dropped
    seed: int = 0

    def __post_init__(self) -> None:
        for f in ("speed", "sim_time", "acc_v", "acc_omega", "resolution", "align_lookahead"):
            if not getattr(self, f) > 0:
                raise ValueError(f"dwa {f} must be > 0, got {getattr(self, f)}")
        if self.v_samples < 2 or self.omega_samples < 3:
            raise ValueError(f"dwa needs v_samples >= 2 and omega_samples >= 3, got "
                             f"{self.v_samples}, {self.omega_samples}")


class DWAAgent:
    """``dwa``: samples (v, omega) in the dynamic window, rolls out arcs and scores them with
    DWB's critics: GoalDist (progress on the geodesic field), PathDist and PathAlign (distance
    to, and heading along, the global plan) and BaseObstacle (laser clearance)."""

    name = "dwa"

    def __init__(self, params: DWAParams = DWAParams()):
        self.params = params

    def reset(self, world, goal: Goal, seed: Optional[int] = None) -> None:
        p = self.params
        self.cfg = world.cfg
        self.beam_angles = np.asarray(world.beam_angles, dtype=float)
        static = world_map(world)
        self.cmap = CostMap.from_map(static, p.resolution, p.inflation)
        self.field = geodesic_field(self.cmap, (goal.x, goal.y))
        plan = grid_path(CostMap.from_map(static, p.resolution, p.path_inflation), world.pose[:2],
                         (goal.x, goal.y))
        self.path = plan if plan is not None else np.array([[goal.x, goal.y]])
        self.k = 0
        self.goal = np.array([goal.x, goal.y])
        n = max(2, int(round(p.sim_time / world.cfg.dt)))
        self.times = np.arange(1, n + 1) * world.cfg.dt

    def _rollout(self, pose, v: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, N, 2) positions and (S,) final yaws of constant-(v, w) arcs over ``times``."""
        x, y, yaw = pose
        t = self.times[None, :]
        v, w = v[:, None], w[:, None]
        straight = np.abs(w) < 1e-6
        ws = np.where(straight, 1.0, w)
        px = np.where(straight, x + v * t * math.cos(yaw), x + v / ws * (np.sin(yaw + ws * t) - math.sin(yaw)))
        py = np.where(straight, y + v * t * math.sin(yaw), y - v / ws * (np.cos(yaw + ws * t) - math.cos(yaw)))
        return np.stack([px, py], -1), yaw + w[:, 0] * self.times[-1]

    def _plan_terms(self, pose, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance from each rollout end to the plan ahead, and the plan's direction there."""
        p = self.params
        window = self.path[self.k:self.k + int(3.0 / p.resolution) + 2]
        self.k += int(np.argmin(np.hypot(window[:, 0] - pose[0], window[:, 1] - pose[1])))
        ahead = self.path[self.k:self.k + int(3.0 / p.resolution) + 2]
        d = np.hypot(end[:, None, 0] - ahead[None, :, 0], end[:, None, 1] - ahead[None, :, 1])
        near = np.argmin(d, axis=1)
        carrot = ahead[np.minimum(near + int(p.align_lookahead / p.resolution), len(ahead) - 1)]
        want = np.arctan2(carrot[:, 1] - end[:, 1], carrot[:, 0] - end[:, 0])
        at_goal = np.hypot(*(carrot - end).T) < 1e-6
        return d[np.arange(len(end)), near], np.where(at_goal, np.nan, want)

    def act(self, pose, ranges, prev_cmd) -> tuple[float, float]:
        p, robot, dt = self.params, self.cfg.robot, self.cfg.dt
        v0, w0 = float(prev_cmd[0]), float(prev_cmd[1])
        vmax = min(p.speed, robot.v_max)
        vs = np.linspace(max(0.0, v0 - p.acc_v * dt), min(vmax, v0 + p.acc_v * dt), p.v_samples)
        ws = np.linspace(max(-robot.omega_max, w0 - p.acc_omega * dt),
                         min(robot.omega_max, w0 + p.acc_omega * dt), p.omega_samples)
        v_cands, w_cands = (a.ravel() for a in np.meshgrid(vs, ws))
        traj, yaw_end = self._rollout(pose, v_cands, w_cands)
        pts = laser_points(pose, ranges, self.beam_angles, self.cfg.laser.range_max)
        near = pts[np.hypot(pts[:, 0] - pose[0], pts[:, 1] - pose[1]) < vmax * p.sim_time + 1.0]
        if len(near):
            d = np.hypot(traj[..., None, 0] - near[:, 0], traj[..., None, 1] - near[:, 1])
            clearance = d.min(axis=(1, 2))
        else:
            clearance = np.full(len(v_cands), np.inf)
        dist = sample_field(self.field, self.cmap, traj)
        ok = (clearance > robot.radius + p.safety) & np.all(np.isfinite(dist), axis=1)
        path_dist, want = self._plan_terms(pose, traj[:, -1])
        if not ok.any():  # DWB's recovery: turn on the spot towards the plan
            err = math.remainder(math.atan2(*(self.path[min(self.k + 10, len(self.path) - 1)] - pose[:2])[::-1])
                                 - pose[2], 2 * math.pi)
            return 0.0, float(math.copysign(robot.omega_max, err))
        heading = np.nan_to_num(np.abs(wrap_angles(yaw_end - want)), nan=0.0)
        score = (p.progress_weight * dist[:, -1] + p.path_weight * path_dist + p.heading_weight * heading
                 + p.clearance_weight * np.exp(-(np.minimum(clearance, 10.0) - robot.radius) / 0.15))
        score = np.where(ok, score, np.inf)
        k = int(np.argmin(score))
        return float(v_cands[k]), float(w_cands[k])


@dataclass(frozen=True)
class TeleopParams:
    """A person with a joystick (``teleop``)."""

    speed: float = 0.45  #: usual cruising speed, m/s
    speed_low: float = 0.6  #: the cruising speed is redrawn in [speed_low, 1] x speed ...
    speed_change_period: float = 4.0  #: ... every this many seconds on average
    reaction_lag: float = 0.3  #: seconds from seeing to the command reaching the robot
    stick_smoothing: float = 0.35  #: fraction of the way the stick moves to its target per step
    steer_gain: float = 2.5  #: omega per rad of heading error (high: turns overshoot)
    gaze: float = 0.6  #: how far ahead along the route the person aims, m
    slow_distance: float = 0.5  #: the person slows down over this much free room ahead, m
    pause_rate: float = 0.03  #: pauses per second
    pause_duration: tuple = (0.5, 2.0)  #: seconds, uniform
    wrong_turn_prob: float = 0.3  #: chance per trial of one wrong turn
    wrong_turn_duration: tuple = (3.0, 6.0)  #: seconds heading the wrong way, uniform
    inflation: float = 0.3
    resolution: float = 0.05
    seed: int = 0

    def __post_init__(self) -> None:
        for f in ("speed", "speed_change_period", "steer_gain", "gaze", "resolution"):
            if not getattr(self, f) > 0:
                raise ValueError(f"teleop {f} must be > 0, got {getattr(self, f)}")
        if not 0 < self.stick_smoothing <= 1:
            raise ValueError(f"teleop stick_smoothing must be in (0, 1], got {self.stick_smoothing}")
        if not 0 <= self.wrong_turn_prob <= 1 or self.pause_rate < 0 or self.reaction_lag < 0:
            raise ValueError("teleop wrong_turn_prob must be in [0, 1], pause_rate and reaction_lag >= 0")


class TeleopAgent:
    """``teleop``: a person steering by eye along the route they know, with human habits."""

    name = "teleop"

    def __init__(self, params: TeleopParams = TeleopParams()):
        self.params = params
        self.follower = _Follower(params.inflation, params.resolution, 3.0, 0.25, 1.2, 1.0)

    def reset(self, world, goal: Goal, seed: Optional[int] = None) -> None:
        p = self.params
        self.rng = _rng(p.seed, seed)
        self.follower.reset(world, goal)
        self.robot, self.dt = world.cfg.robot, world.cfg.dt
        self.beams = np.asarray(world.beam_angles, dtype=float)
        self.queue: deque = deque([(0.0, 0.0)] * int(round(p.reaction_lag / self.dt)))
        self.stick = np.zeros(2)
        self.cruise = p.speed
        self.pause_left = 0.0
        self.t = 0.0
        self.wrong_at = (self.rng.uniform(1.0, 6.0) if self.rng.random() < p.wrong_turn_prob else math.inf)
        self.wrong_left = 0.0
        self.wrong_target: Optional[np.ndarray] = None
        self.goal = goal

    def _wrong_target(self, pose) -> np.ndarray:
        """Where a person who took the wrong turn heads: a free place 1.5-3 m away, off to a
        side of the route (60-120 degrees from the way the route goes from here)."""
        f = self.follower
        free = np.argwhere(~f.cmap.lethal)
        c = f.cmap.centre(free[:, 0], free[:, 1])
        d = np.hypot(c[:, 0] - pose[0], c[:, 1] - pose[1])
        route = f.lookahead_point(pose[:2], 1.0) if f.path is not None else np.array([self.goal.x, self.goal.y])
        way = math.atan2(route[1] - pose[1], route[0] - pose[0])
        off = np.abs(wrap_angles(np.arctan2(c[:, 1] - pose[1], c[:, 0] - pose[0]) - way))
        for ok in ((d > 1.5) & (d < 3.0) & (off > math.pi / 3) & (off < 2 * math.pi / 3),
                   (d > 1.0) & (d < 3.0) & (off > math.pi / 3)):
            if ok.any():
                return c[self.rng.choice(np.flatnonzero(ok))]
        return np.asarray(pose[:2], float)

    def _target(self, pose, ranges) -> Optional[tuple[float, float]]:
        """What the person wants the stick to say now (before lag and smoothing); None while
        pausing (the stick is let go and springs back to zero)."""
        p, f = self.params, self.follower
        f.step(pose, ranges)
        self.t += self.dt
        if self.t >= self.wrong_at:  # takes the wrong turn: heads somewhere else for a while
            self.wrong_at = math.inf
            self.wrong_target = self._wrong_target(pose)
            if f.plan(pose[:2], target=self.wrong_target):
                self.wrong_left = self.rng.uniform(*p.wrong_turn_duration)
        if self.wrong_left > 0:
            self.wrong_left -= self.dt
            if self.wrong_left <= 0:  # notices, and finds the way to the goal from here
                f.plan(pose[:2])
        if self.pause_left > 0:
            self.pause_left -= self.dt
            return None
        if self.rng.random() < p.pause_rate * self.dt:
            self.pause_left = self.rng.uniform(*p.pause_duration)
        if self.rng.random() < self.dt / p.speed_change_period:
            self.cruise = p.speed * self.rng.uniform(p.speed_low, 1.0)
        if f.path is None:
            return 0.0, 0.0
        look = f.lookahead_point(pose[:2], p.gaze)
        err = math.remainder(math.atan2(look[1] - pose[1], look[0] - pose[0]) - pose[2], 2 * math.pi)
        v = self.cruise * max(0.0, math.cos(err)) ** 2
        # a person slows down for, and stops short of, what is in the robot's way
        room = ahead_distance(ranges, self.beams, self.robot.radius + 0.05) - (self.robot.radius + 0.1)
        v *= float(np.clip(room / p.slow_distance, 0.0, 1.0))
        if v == 0.0 and abs(err) < 0.3:
            # stopped facing something: turn towards the more open side to look for a way
            half = len(self.beams) // 2
            left = float(np.mean(np.minimum(np.asarray(ranges[half:], float), 3.0)))
            right = float(np.mean(np.minimum(np.asarray(ranges[:half], float), 3.0)))
            return 0.0, 0.6 if left >= right else -0.6
        dist = float(np.hypot(self.goal.x - pose[0], self.goal.y - pose[1]))
        if dist < 0.8:
            v *= max(dist / 0.8, 0.4)
        return v, p.steer_gain * err

    def act(self, pose, ranges, prev_cmd) -> tuple[float, float]:
        target = self._target(pose, ranges)
        if target is None:
            self.stick[:] = 0.0
        else:
            self.stick += self.params.stick_smoothing * (np.array(target) - self.stick)
        self.queue.append((float(self.stick[0]), float(self.stick[1])))
        v, w = self.queue.popleft()
        # the robot's own safety stop, as any teleoperated base has: no driving on when a
        # return in the swept corridor is closer than a hand's width to the front
        if v > 0 and ahead_distance(ranges, self.beams, self.robot.radius + 0.02) < self.robot.radius + 0.08:
            v = 0.0
        return float(np.clip(v, 0.0, self.robot.v_max)), float(np.clip(w, -self.robot.omega_max,
                                                                       self.robot.omega_max))
