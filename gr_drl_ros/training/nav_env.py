"""Goal-conditioned navigation as a :class:`gymnasium.Env` over :class:`sim_bridge.world.World`.

``reset(seed=...) -> (obs, info)`` and ``step(action) -> (obs, reward, terminated, truncated,
info)`` with the action in the actor's units [-1, 1]^2 (``action_space``) and the state of
:mod:`gr_drl_ros.core.state` (``observation_space``); it passes
``gymnasium.utils.env_checker.check_env``, so other RL libraries can train on the world. An
environment either keeps one world or, given ``layouts`` (a seed -> WorldConfig function such
as :func:`sim_bridge.world_family.generate_world`), builds a fresh layout at every reset. The reward follows the paper
(section 4): ``r_goal`` inside the goal tolerance eta, ``r_coll`` on collision, otherwise a
dense term. The paper's dense term rewards speed and penalises turning (v - |omega|); on its
own that trains slowly and favours driving fast anywhere, so we add progress towards the goal
and a penalty for passing close to obstacles (as the public TD3-navigation code does); the
weights are fields of :class:`RewardConfig`. Reaching the step cap truncates, it is not
terminal. No rclpy.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable, Optional

import gymnasium
import numpy as np

from gr_drl_ros.core.state import StateSpec, action_to_cmd, build_state
from sim_bridge.world import World
from sim_bridge.world_config import Goal, WorldConfig


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (paper section 4 plus shaping)."""

    r_goal: float = 100.0  #: reward for reaching the goal (distance < eta)
    r_coll: float = -100.0  #: reward for a collision
    progress: float = 1.0  #: weight of progress towards the goal, normalised by v_max dt
    speed: float = 0.1  #: weight of v / v_max (the paper's v term)
    turn: float = 0.1  #: weight of |omega| / omega_max (the paper's -|omega| term)
    proximity: float = 0.5  #: weight of the penalty for clearance below ``proximity_range``
    proximity_range: float = 0.5  #: metres of clearance (beyond the robot radius) that cost nothing


def spec_for(cfg: WorldConfig) -> StateSpec:
    """The state spec of a world's robot and laser."""
    return StateSpec(beams=cfg.laser.beams, range_max=cfg.laser.range_max,
                     v_max=cfg.robot.v_max, omega_max=cfg.robot.omega_max)


@dataclass
class EpisodeStats:
    event: Optional[str] = None  #: 'goal', 'collision', 'timeout' or None while running
    steps: int = 0
    ret: float = 0.0
    path: list = field(default_factory=list)


def observation_bounds(spec: StateSpec) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of every state entry (sectors, distance, cos, sin, v, omega)."""
    low = np.array([0.0] * spec.sectors + [0.0, -1.0, -1.0, 0.0, -1.0], dtype=np.float32)
    return low, np.ones(spec.dim, dtype=np.float32)


class NavEnv(gymnasium.Env):
    """Goal-conditioned navigation in a world.

    Args:
        world_cfg: the world (with ``layouts``, only its robot and laser matter until the
            first reset replaces it).
        seed: seeds the world's generator.
        max_steps: episode step cap (truncation).
        reward: reward weights.
        random_moving: draw the number of moving obstacles uniformly in 0..count per
            episode (training) instead of always ``count``.
        layouts: when given, every reset builds a new world ``layouts(s)`` with a layout seed
            ``s`` drawn from the episode's generator (a procedurally generated family).
        near_wall_goals: in a world without fixed goals or random obstacles (a family layout),
            the fraction of episodes whose random goal lies 0.05-0.45 m from an obstacle or
            wall (goals close to walls are the hard ones).
    """

    metadata = {"render_modes": []}

    def __init__(self, world_cfg: WorldConfig, seed: int = 0, max_steps: int = 300,
                 reward: RewardConfig = RewardConfig(), random_moving: bool = False,
                 layouts: Optional[Callable[[int], WorldConfig]] = None, near_wall_goals: float = 0.0):
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        if not 0.0 <= near_wall_goals <= 1.0:
            raise ValueError(f"near_wall_goals must be in [0, 1], got {near_wall_goals}")
        self.cfg = world_cfg
        self.world = World(world_cfg, seed=seed)
        self.state_spec = spec_for(world_cfg)
        self.max_steps = max_steps
        self.reward_cfg = reward
        self.random_moving = random_moving
        self.layouts = layouts
        self.near_wall_goals = near_wall_goals
        low, high = observation_bounds(self.state_spec)
        self.observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.obs_dim = self.state_spec.dim
        self.act_dim = 2
        self.stats = EpisodeStats()
        self._scan = np.zeros(self.state_spec.beams)
        self._dist = 0.0

    def set_world(self, world_cfg: WorldConfig) -> None:
        """Replace the world (same robot and laser: the state spec must not change)."""
        if spec_for(world_cfg) != self.state_spec:
            raise ValueError(f"world '{world_cfg.name}' has another robot or laser than this environment's "
                             f"state spec ({spec_for(world_cfg)} vs {self.state_spec})")
        rng = self.world.rng
        self.world.close()
        self.cfg = world_cfg
        self.world = World(world_cfg)
        self.world.rng = rng

    def _goal_xy(self) -> tuple[float, float]:
        g = self.world.goal
        return g.x, g.y

    def observe(self) -> np.ndarray:
        """The current state for the episode's goal."""
        w = self.world
        return build_state(self._scan, w.pose, (w.v, w.omega), self._goal_xy(), self.state_spec)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None,
              goal: Optional[Goal] = None, start: Optional[tuple[float, float, float]] = None,
              moving_count: Optional[int] = None) -> tuple[np.ndarray, dict]:
        """Start an episode. ``goal``, ``start`` and ``moving_count`` may also come in ``options``."""
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"goal", "start", "moving_count"}
        if unknown:
            raise ValueError(f"NavEnv.reset: unknown option(s) {sorted(unknown)} (known: goal, start, moving_count)")
        goal = opts.get("goal", goal)
        start = opts.get("start", start)
        moving_count = opts.get("moving_count", moving_count)
        if seed is not None:
            self.world.rng = np.random.default_rng(seed)
        if self.layouts is not None:
            from sim_bridge.world_family import VALIDATION_SEED0

            self.set_world(self.layouts(int(self.world.rng.integers(VALIDATION_SEED0))))
        w = self.world
        if moving_count is None and self.random_moving:
            moving_count = int(w.rng.integers(0, self.cfg.moving.count + 1))
        if goal is None and not self.cfg.goals and self.cfg.random_obstacles.count_max == 0:
            start, goal = self.draw_start_goal(start)
        w.reset(start=start, goal=goal, moving_count=moving_count)
        self._scan = w.scan()
        self._dist = w.goal_distance()
        self.stats = EpisodeStats(path=[w.pose])
        return self.observe(), {"goal": w.goal, "pose": w.pose}

    def draw_start_goal(self, start=None) -> tuple[tuple[float, float, float], Goal]:
        """A free start and a random goal at the world's goal distance, near a wall in a
        fraction ``near_wall_goals`` of episodes (drawn before the moving obstacles exist)."""
        w, cfg = self.world, self.cfg
        if start is None:
            sx, sy = w.sample_free(cfg.start_region, margin=0.3)
            start = (sx, sy, float(w.rng.uniform(*cfg.start_yaw)))
        lo, hi = cfg.random_goal_distance
        near = w.rng.random() < self.near_wall_goals
        a, rad = cfg.arena, cfg.robot.radius
        for attempt in range(2000):
            gx = float(w.rng.uniform(a.x_min + rad, a.x_max - rad))
            gy = float(w.rng.uniform(a.y_min + rad, a.y_max - rad))
            if not lo <= math.hypot(gx - start[0], gy - start[1]) <= hi or w.occupied(gx, gy, 0.05):
                continue
            if near and attempt < 1500 and not w.occupied(gx, gy, 0.45):
                continue
            return start, Goal("random", gx, gy)
        raise RuntimeError(f"world '{cfg.name}': no goal {lo}-{hi} m from the start {start[:2]}")

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        w, rc, spec = self.world, self.reward_cfg, self.state_spec
        v, omega = action_to_cmd(np.asarray(action), spec)
        res = w.step(float(v), float(omega))
        self._scan = w.scan()
        dist = w.goal_distance()
        terminated, event = False, None
        if res.collided:
            reward, terminated, event = rc.r_coll, True, "collision"
        elif dist < self.cfg.goal_tolerance:
            reward, terminated, event = rc.r_goal, True, "goal"
        else:
            progress = (self._dist - dist) / (spec.v_max * self.cfg.dt)
            clearance = float(np.min(self._scan)) - self.cfg.robot.radius
            prox = max(0.0, 1.0 - clearance / rc.proximity_range)
            reward = (rc.progress * progress + rc.speed * w.v / spec.v_max
                      - rc.turn * abs(w.omega) / spec.omega_max - rc.proximity * prox)
        self._dist = dist
        self.stats.steps += 1
        self.stats.ret += reward
        self.stats.path.append(w.pose)
        truncated = not terminated and self.stats.steps >= self.max_steps
        if truncated:
            event = "timeout"
        self.stats.event = event
        return self.observe(), float(reward), terminated, truncated, {"event": event, "dist": dist}

    def close(self) -> None:
        self.world.close()

    def config_dict(self) -> dict:
        return {"world": self.cfg.name, "max_steps": self.max_steps, "reward": asdict(self.reward_cfg)}


def heading_controller(env: NavEnv) -> np.ndarray:
    """A simple proportional go-to-goal controller in actor units (no obstacle avoidance).

    Used in tests and as a sanity baseline, never as the observed agent.
    """
    w = env.world
    g = w.goal
    bearing = math.atan2(g.y - w.y, g.x - w.x) - w.yaw
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    omega = max(-1.0, min(1.0, 2.0 * bearing / env.state_spec.omega_max))
    v = max(0.0, math.cos(bearing)) * env.state_spec.v_max
    return np.array([2 * v / env.state_spec.v_max - 1, omega], dtype=np.float32)


def guide_controller(env: NavEnv, lookahead: float = 1.2) -> np.ndarray:
    """A go-to-goal controller that steers around what the laser sees, in actor units.

    It heads for the beam direction closest to the goal bearing whose range is clear for
    ``lookahead`` metres (or up to the goal, if nearer), slows down as the chosen direction
    turns away from the heading and as the front closes in, and turns in place only when no
    direction ahead is clear. It drives the guided warm-up episodes of training: transitions
    that reach goals without the collisions of a controller that ignores obstacles.
    """
    w, spec = env.world, env.state_spec
    g = w.goal
    bearing = math.atan2(g.y - w.y, g.x - w.x) - w.yaw
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    ranges = np.where(np.isfinite(env._scan), env._scan, np.inf)
    angles = w.beam_angles
    need = min(lookahead, math.hypot(g.x - w.x, g.y - w.y)) + env.cfg.robot.radius
    # a direction is clear when the beams within the robot's half-width of it are
    half = max(1, int(round(math.atan2(env.cfg.robot.radius + 0.1, need) / (angles[1] - angles[0]))))
    padded = np.concatenate([np.zeros(half), ranges, np.zeros(half)])
    window = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).min(-1)
    clear = window >= need
    if abs(bearing) <= angles[-1] and clear.any():
        target = float(angles[clear][np.argmin(np.abs(angles[clear] - bearing))])
    elif clear.any():  # goal behind: turn towards its side through the clear direction nearest it
        target = float(angles[clear][np.argmin(np.abs(angles[clear] - math.copysign(angles[-1], bearing)))])
    else:
        target = math.copysign(math.pi, bearing)
    omega = max(-1.0, min(1.0, 2.0 * target / spec.omega_max))
    # speed from the clearance where the robot actually moves (its heading), not where it turns to
    rad = env.cfg.robot.radius
    front = float(np.min(ranges[np.abs(angles) < 0.6]))
    side = float(np.min(ranges))
    v = spec.v_max * max(0.0, math.cos(target)) * min(1.0, max(0.0, front - rad - 0.15) / 0.8)
    if side < rad + 0.12:
        v = 0.0
    return np.array([2 * v / spec.v_max - 1, omega], dtype=np.float32)
