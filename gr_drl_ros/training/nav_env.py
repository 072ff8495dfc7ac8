"""Goal-conditioned navigation as a Gymnasium-style environment over :class:`sim_bridge.world.World`.

``reset(seed) -> (obs, info)`` and ``step(action) -> (obs, reward, terminated, truncated,
info)`` with the action in the actor's units [-1, 1]^2. The reward follows the paper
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
from typing import Optional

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


class NavEnv:
    """Goal-conditioned navigation in a world.

    Args:
        world_cfg: the world (the randomised ``train`` world for training).
        seed: seeds the world's generator.
        max_steps: episode step cap (truncation).
        reward: reward weights.
        random_moving: draw the number of moving obstacles uniformly in 0..count per
            episode (training) instead of always ``count``.
    """

    def __init__(self, world_cfg: WorldConfig, seed: int = 0, max_steps: int = 300,
                 reward: RewardConfig = RewardConfig(), random_moving: bool = False):
        self.cfg = world_cfg
        self.world = World(world_cfg, seed=seed)
        self.spec = spec_for(world_cfg)
        self.max_steps = max_steps
        self.reward_cfg = reward
        self.random_moving = random_moving
        self.obs_dim = self.spec.dim
        self.act_dim = 2
        self.stats = EpisodeStats()
        self._scan = np.zeros(self.spec.beams)
        self._dist = 0.0

    def _goal_xy(self) -> tuple[float, float]:
        g = self.world.goal
        return g.x, g.y

    def observe(self) -> np.ndarray:
        """The current state for the episode's goal."""
        w = self.world
        return build_state(self._scan, w.pose, (w.v, w.omega), self._goal_xy(), self.spec)

    def reset(self, seed: Optional[int] = None, goal: Optional[Goal] = None,
              start: Optional[tuple[float, float, float]] = None,
              moving_count: Optional[int] = None) -> tuple[np.ndarray, dict]:
        w = self.world
        if seed is not None:
            w.rng = np.random.default_rng(seed)
        if moving_count is None and self.random_moving:
            moving_count = int(w.rng.integers(0, self.cfg.moving.count + 1))
        w.reset(start=start, goal=goal, moving_count=moving_count)
        self._scan = w.scan()
        self._dist = w.goal_distance()
        self.stats = EpisodeStats(path=[w.pose])
        return self.observe(), {"goal": w.goal, "pose": w.pose}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        w, rc = self.world, self.reward_cfg
        v, omega = action_to_cmd(np.asarray(action), self.spec)
        res = w.step(float(v), float(omega))
        self._scan = w.scan()
        dist = w.goal_distance()
        terminated, event = False, None
        if res.collided:
            reward, terminated, event = rc.r_coll, True, "collision"
        elif dist < self.cfg.goal_tolerance:
            reward, terminated, event = rc.r_goal, True, "goal"
        else:
            progress = (self._dist - dist) / (self.spec.v_max * self.cfg.dt)
            clearance = float(np.min(self._scan)) - self.cfg.robot.radius
            prox = max(0.0, 1.0 - clearance / rc.proximity_range)
            reward = (rc.progress * progress + rc.speed * w.v / self.spec.v_max
                      - rc.turn * abs(w.omega) / self.spec.omega_max - rc.proximity * prox)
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
    omega = max(-1.0, min(1.0, 2.0 * bearing / env.spec.omega_max))
    v = max(0.0, math.cos(bearing)) * env.spec.v_max
    return np.array([2 * v / env.spec.v_max - 1, omega], dtype=np.float32)
