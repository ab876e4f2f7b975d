"""Ground-truth flight scripts for demos, benchmarks and tests -- *not* policies.

These helpers read the simulator's true state, which a policy never may; they exist to fly the drones
through a scene when what is being shown is the simulator itself (``marl-land demo``, the physics
benchmark, controller tests).
"""

from __future__ import annotations

import math

import numpy as np

from marl_land.geometry import Vector


def waypoint_rc(
    position: Vector,
    yaw: float,
    target: Vector,
    gain: float = 1.2,
    max_rc: float = 0.6,
) -> np.ndarray:
    """Normalised ``rc`` ``[lr, fb, ud, yaw]`` that flies towards ``target`` (world frame, m).

    A proportional law, as in the paper's Level II (velocity proportional to position error), saturated at
    ``max_rc``. Heading is held (yaw command 0). ``yaw`` is the drone's heading, rad.
    """
    ex, ey, ez = (float(t) - float(x) for t, x in zip(target, position, strict=True))
    c, s = math.cos(yaw), math.sin(yaw)
    fwd, left = c * ex + s * ey, -s * ex + c * ey
    rc = np.array([-left, fwd, ez, 0.0]) * gain
    horiz = math.hypot(rc[0], rc[1])
    if horiz > max_rc:
        rc[:2] *= max_rc / horiz
    rc[2] = min(max(rc[2], -max_rc), max_rc)
    return rc


def yaw_of(quaternion: tuple[float, float, float, float]) -> float:
    """Heading (rad, ENU) of a PyBullet quaternion ``(x, y, z, w)``."""
    x, y, z, w = quaternion
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
