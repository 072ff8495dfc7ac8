"""Two trivial reference recognisers, the floors of every results table (issue 12, item 5).

A recogniser that cannot beat these has learned nothing a ruler and a compass would not tell:

- :class:`NearestGoalRecognizer` (``nearest``): the goal nearest the current position,
  ``P(g) ∝ exp(-d(x, g) / T)`` with ``d`` the straight-line distance in metres;
- :class:`HeadingRecognizer` (``heading``): the goal the robot is heading at,
  ``P(g) ∝ exp(-|wrap(bearing(x, g) - yaw)| / T)`` with the angle in radians.

Both see only the latest delivered pose (no memory), and have the online shape of the other
recognisers: ``reset()``, then ``update(pose)`` per delivered observation returning the
posterior (G,), and ``score_trajectory(poses)`` for a whole sequence at once (K, G), equal
to calling ``update`` on each. No rclpy, no torch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np


@dataclass(frozen=True)
class ReferenceConfig:
    """Settings of a reference recogniser."""

    #: Boltzmann temperature: metres of distance (``nearest``) or radians of heading error
    #: (``heading``) per e-fold of probability
    temperature: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.temperature) and self.temperature > 0):
            raise ValueError(f"temperature must be a positive number, got {self.temperature}")


class _PoseRecognizer:
    """The shared shape: a per-goal cost of the latest pose, turned into a posterior."""

    name = ""

    def __init__(self, goals, config: ReferenceConfig = ReferenceConfig(),
                 prior: Optional[Sequence[float]] = None):
        self.config = config
        self.goals = np.asarray(goals, dtype=float).reshape(-1, 2)
        if self.goals.shape[0] < 1:
            raise ValueError("the candidate goal set is empty")
        if not np.isfinite(self.goals).all():
            raise ValueError(f"goal positions must be finite, got {self.goals.tolist()}")
        G = self.goals.shape[0]
        p = np.full(G, 1.0 / G) if prior is None else np.asarray(prior, dtype=float)
        if p.shape != (G,) or np.any(p < 0) or not np.isfinite(p).all() or p.sum() <= 0:
            raise ValueError(f"prior must be {G} non-negative finite weights, got {prior!r}")
        self.log_prior = np.log(np.maximum(p / p.sum(), 1e-300))
        self.reset()

    def costs(self, poses: np.ndarray) -> np.ndarray:
        """(K, 3) poses -> (K, G) costs (lower: more likely)."""
        raise NotImplementedError

    def posterior_from_costs(self, cost: np.ndarray, temperature: Optional[float] = None) -> np.ndarray:
        """(..., G) costs -> (..., G) posteriors (``temperature`` overrides the config's)."""
        T = self.config.temperature if temperature is None else float(temperature)
        z = -np.asarray(cost, dtype=float) / T + self.log_prior
        z = z - z.max(axis=-1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(axis=-1, keepdims=True)

    def reset(self) -> None:
        """Forget the last observation (start of a new trajectory)."""
        self.posterior = np.exp(self.log_prior)

    def update(self, pose: Sequence[float]) -> np.ndarray:
        """Take one delivered pose (x, y, yaw) and return the posterior (G,)."""
        p = np.asarray(pose, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(f"pose must be 3 finite numbers (x, y, yaw), got {p.tolist()}")
        self.posterior = self.posterior_from_costs(self.costs(p[None])[0])
        return self.posterior

    def score_trajectory(self, poses: np.ndarray, temperature: Optional[float] = None) -> np.ndarray:
        """Posteriors after each of a sequence of delivered poses (K, 3): (K, G)."""
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        return self.posterior_from_costs(self.costs(p), temperature)


class NearestGoalRecognizer(_PoseRecognizer):
    """The goal nearest the current position (straight-line distance)."""

    name = "nearest"

    def costs(self, poses: np.ndarray) -> np.ndarray:
        d = poses[:, None, :2] - self.goals[None]
        return np.hypot(d[..., 0], d[..., 1])


class HeadingRecognizer(_PoseRecognizer):
    """The goal the robot is heading at (smallest absolute bearing off the heading)."""

    name = "heading"

    def costs(self, poses: np.ndarray) -> np.ndarray:
        d = self.goals[None] - poses[:, None, :2]
        bearing = np.arctan2(d[..., 1], d[..., 0])
        return np.abs((bearing - poses[:, 2:3] + np.pi) % (2 * np.pi) - np.pi)


#: the reference recognisers by name
REFERENCE_RECOGNIZERS = {"nearest": NearestGoalRecognizer, "heading": HeadingRecognizer}
