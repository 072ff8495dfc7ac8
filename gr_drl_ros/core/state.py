"""The policy's state and action spaces: one definition shared by training, the navigator,
the recogniser and the offline evaluator.

State (design section 3): 20 min-pooled laser sectors normalised by the laser range, the
goal distance (scaled) and bearing (as cos/sin, so there is no +-pi flip), and the previous
command (v / v_max, omega / omega_max). Action: the actor's tanh output a in [-1, 1]^2 with
v = v_max (a1 + 1) / 2 and omega = omega_max a2.

Everything here is vectorised over candidate goals: the recogniser rebuilds the state for
every goal from one observation in one call. No torch, no rclpy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class StateSpec:
    """Everything needed to turn (scan, pose, previous command, goal) into a state vector.

    Stored in every checkpoint so a model is always fed the state it was trained on.
    """

    beams: int = 180  #: laser beams the model expects
    sectors: int = 20  #: min-pooled laser sectors in the state
    range_max: float = 7.0  #: laser range used to normalise sectors
    dist_scale: float = 10.0  #: goal distance is divided by this and clipped to [0, 1]
    v_max: float = 0.5
    omega_max: float = 1.0

    @property
    def dim(self) -> int:
        return self.sectors + 5

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "StateSpec":
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        return cls(**known)


def laser_sectors(ranges: np.ndarray, spec: StateSpec) -> np.ndarray:
    """Min-pool beams into ``spec.sectors`` sectors, normalised to [0, 1] by the range.

    Non-finite readings (no return) count as ``range_max``.

    Args:
        ranges: (..., beams) ranges in metres.
    Returns:
        (..., sectors) array.
    """
    r = np.asarray(ranges, dtype=np.float64)
    if r.shape[-1] != spec.beams:
        raise ValueError(f"scan has {r.shape[-1]} beams, the model expects {spec.beams}")
    if spec.beams % spec.sectors:
        r = np.clip(np.where(np.isfinite(r), r, spec.range_max), 0.0, spec.range_max)
        edges = np.linspace(0, spec.beams, spec.sectors + 1).round().astype(int)
        return np.stack([r[..., a:b].min(-1) for a, b in zip(edges[:-1], edges[1:])], -1) / spec.range_max
    # the minimum first, then the clip of only the sectors' minima: equal to clipping every
    # beam first (the clip is monotone; NaN and +inf, which count as range_max, are never
    # below another reading: fmin passes over NaN), 3.5x faster on whole bags
    # (benchmark offline); a sector holding -inf, which also counts as range_max, is pooled
    # the long way
    beams = r.reshape(*r.shape[:-1], spec.sectors, spec.beams // spec.sectors)
    low = beams[..., 0].copy()
    for j in range(1, beams.shape[-1]):
        np.fmin(low, beams[..., j], out=low)
    neg = low == -np.inf
    if neg.any():
        low[neg] = np.clip(np.where(np.isfinite(beams[neg]), beams[neg], spec.range_max), 0.0, spec.range_max).min(-1)
    return np.clip(np.where(np.isfinite(low), low, spec.range_max), 0.0, spec.range_max) / spec.range_max


def goal_polar(pose: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance and bearing (relative to the heading) of each goal.

    Args:
        pose: (..., 3) x, y, yaw.
        goals: (G, 2) goal positions.
    Returns:
        distance (..., G) and bearing (..., G) in (-pi, pi].
    """
    pose = np.asarray(pose, dtype=np.float64)
    goals = np.asarray(goals, dtype=np.float64)
    dx = goals[:, 0] - pose[..., 0:1]
    dy = goals[:, 1] - pose[..., 1:2]
    dist = np.hypot(dx, dy)
    bearing = np.arctan2(dy, dx) - pose[..., 2:3]
    bearing = np.arctan2(np.sin(bearing), np.cos(bearing))
    return dist, bearing


def build_states(sectors: np.ndarray, pose: np.ndarray, prev_cmd: np.ndarray, goals: np.ndarray,
                 spec: StateSpec) -> np.ndarray:
    """Goal-relative states for every candidate goal.

    Args:
        sectors: (..., sectors) output of :func:`laser_sectors`.
        pose: (..., 3) x, y, yaw.
        prev_cmd: (..., 2) previous command (v, omega) in SI units.
        goals: (G, 2).
    Returns:
        (..., G, dim) float32 states.
    """
    dist, bearing = goal_polar(pose, goals)
    G = goals.shape[0]
    sectors = np.asarray(sectors, dtype=np.float64)
    prev_cmd = np.asarray(prev_cmd, dtype=np.float64)
    lead = dist.shape[:-1]
    parts = [
        np.broadcast_to(sectors[..., None, :], (*lead, G, spec.sectors)),
        np.clip(dist / spec.dist_scale, 0.0, 1.0)[..., None],
        np.cos(bearing)[..., None],
        np.sin(bearing)[..., None],
        # clipped to the robot's limits, as every training state is: an odometry twist beyond
        # them (noise, reverse, a corrupt 1e308) would otherwise put inf into the networks
        np.broadcast_to((np.clip(prev_cmd[..., 0:1], 0.0, spec.v_max) / spec.v_max)[..., None, :], (*lead, G, 1)),
        np.broadcast_to((np.clip(prev_cmd[..., 1:2], -spec.omega_max, spec.omega_max) / spec.omega_max)[..., None, :],
                        (*lead, G, 1)),
    ]
    return np.concatenate(parts, -1).astype(np.float32)


def build_state(ranges: np.ndarray, pose, prev_cmd, goal, spec: StateSpec) -> np.ndarray:
    """The state for one goal from raw ranges: (dim,) float32."""
    return build_states(laser_sectors(ranges, spec), np.asarray(pose), np.asarray(prev_cmd),
                        np.asarray(goal, dtype=np.float64).reshape(1, 2), spec)[0]


def action_to_cmd(a: np.ndarray, spec: StateSpec) -> np.ndarray:
    """Actor units [-1, 1]^2 to the command (v, omega) in SI units."""
    a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
    return np.stack([spec.v_max * (a[..., 0] + 1.0) / 2.0, spec.omega_max * a[..., 1]], -1)


def cmd_to_action(cmd: np.ndarray, spec: StateSpec) -> np.ndarray:
    """The command (v, omega) back to actor units, clipped to [-1, 1]^2."""
    cmd = np.asarray(cmd, dtype=np.float64)
    with np.errstate(over="ignore"):  # a command near the float limit overflows to inf: clipped below
        a = np.stack([2.0 * cmd[..., 0] / spec.v_max - 1.0, cmd[..., 1] / spec.omega_max], -1)
    return np.clip(a, -1.0, 1.0).astype(np.float32)
