"""What every lander's flight code shares, in one place: when a drone is resting, the geofence, dead
reckoning.

"Landed" has two meanings in marl_land, on purpose: the **firmware's** (``marl_land.sim.quadrotor``: a
descending drone whose height sensor reads under ``TOUCHDOWN_HEIGHT`` and whose vertical speed is under
its motor cut-off speed cuts its motors; the environment's ``landed`` is that, after a real flight) is
ground truth that a policy never sees. A **policy's** is what it can tell from its own observation: the
height sensor near zero and no vertical speed, for :data:`TOUCHDOWN_CONFIRM` s while it keeps commanding a
descent (:func:`resting`). Both use the same height threshold; the policy's speed threshold is tighter,
because it must not call itself landed while still sinking onto the surface.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

RANGE_MAX = 10.0
"""What the downward range sensor reads with no return, m (``marl_land.sim.world.RANGE_MAX``; the policies
do not import the simulator). A lander treats a reading at this limit as invalid (no height)."""
TOUCHDOWN_HEIGHT = 0.01
"""Height-sensor reading (m) under which the drone counts as on the surface (the firmware's threshold
too: ``marl_land.sim.quadrotor.TOUCHDOWN_HEIGHT``)."""
TOUCHDOWN_SPEED = 0.05
"""Vertical speed (m/s, world frame) under which a drone on the surface counts as resting."""
TOUCHDOWN_CONFIRM = 0.5
"""Time (s) resting on the surface, still commanding descent, before a policy considers itself landed."""


def resting(height: float, vertical_speed: float) -> bool:
    """Whether the drone rests on the surface below, from its height sensor (m) and vertical speed
    (m/s, world frame)."""
    return height < TOUCHDOWN_HEIGHT and abs(vertical_speed) < TOUCHDOWN_SPEED


def inside_area(
    xy: Sequence[float] | np.ndarray, area: tuple[float, float, float, float] | None
) -> np.ndarray:
    """``xy`` (m, world frame) moved to the nearest point of the geofence ``area`` =
    ``(x_min, x_max, y_min, y_max)`` (unchanged without one)."""
    q = np.asarray(xy, dtype=float)
    if area is None:
        return q
    x0, x1, y0, y1 = area
    return np.clip(q, (x0, y0), (x1, y1))


def dead_reckon(position: np.ndarray, world_velocity: np.ndarray, dt: float) -> None:
    """Advance ``position`` (m, world frame, in place) by ``world_velocity`` (m/s: the IMU's body velocity
    rotated by its attitude) over ``dt`` s. The height is the range sensor's, set by the caller."""
    position += world_velocity * dt
