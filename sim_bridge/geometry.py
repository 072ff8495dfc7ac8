"""The planar geometry of the world, pure (no PyBullet): exact unicycle integration, angle
wrapping, the beam directions, the quaternion of a heading, and the static shapes as arrays
with the lookup grid that prefilter the world's closest-point queries.
:class:`sim_bridge.world.World` steps, scans and queries with these.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim_bridge.world_config import LaserSpec


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation about z (what getQuaternionFromEuler gives for
    roll = pitch = 0, without the round trip through the client)."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def unicycle_step(x: float, y: float, yaw: float, v: float, omega: float, dt: float
                  ) -> tuple[float, float, float]:
    """Exact integration of unicycle kinematics over ``dt`` at constant (v, omega).

    Returns:
        The new (x, y, yaw), yaw wrapped to (-pi, pi].
    """
    if abs(omega) < 1e-9:
        nx, ny = x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw)
    else:
        r = v / omega
        nx = x + r * (math.sin(yaw + omega * dt) - math.sin(yaw))
        ny = y - r * (math.cos(yaw + omega * dt) - math.cos(yaw))
    return nx, ny, wrap_angle(yaw + omega * dt)


def wrap_angle(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def beam_angles(laser: LaserSpec) -> np.ndarray:
    """The beam directions relative to the heading: ``beams`` angles evenly spread over the
    field of view, first and last on its edges (a full circle does not repeat -pi at +pi)."""
    if laser.fov < 2 * math.pi - 1e-9:
        return np.linspace(-laser.fov / 2, laser.fov / 2, laser.beams)
    return np.linspace(-math.pi, math.pi, laser.beams, endpoint=False)


class StaticShapes(NamedTuple):
    """The static bodies' 2D shapes as arrays, for the prefilter of closest-point queries:
    rotated rectangles (centre, cos and sin of the yaw, half sizes) and circles."""

    box_ids: np.ndarray
    box_x: np.ndarray
    box_y: np.ndarray
    box_cos: np.ndarray
    box_sin: np.ndarray
    box_half_x: np.ndarray
    box_half_y: np.ndarray
    circle_ids: np.ndarray
    circle_x: np.ndarray
    circle_y: np.ndarray
    circle_radius: np.ndarray

    def box_distance_sq(self, x, y) -> np.ndarray:
        """Squared distance from the point(s) (x, y) to each rectangle, in the box's frame
        (broadcasts: points as a column give a (points, boxes) array)."""
        dx, dy = x - self.box_x, y - self.box_y
        ex = np.maximum(np.abs(dx * self.box_cos + dy * self.box_sin) - self.box_half_x, 0.0)
        ey = np.maximum(np.abs(dy * self.box_cos - dx * self.box_sin) - self.box_half_y, 0.0)
        return ex * ex + ey * ey


class LookupGrid(NamedTuple):
    """The prefilter's lookup grid for one reach: origin, cell counts and, per cell (row-major
    in x), the static bodies that may be within that reach of any point of the cell."""

    x0: float
    y0: float
    nx: int
    ny: int
    cells: list
