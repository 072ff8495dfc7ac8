"""The robot's motion and the laser's geometry, pure (no PyBullet): exact unicycle integration,
angle wrapping, the beam directions, the quaternion of a heading. :class:`sim_bridge.world.World`
steps and scans with these; the controllers and ``sim_node`` use the same beam angles.
"""

from __future__ import annotations

import math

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
