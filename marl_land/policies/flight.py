"""What every lander's flight code shares, in one place: when a drone is resting, the geofence, dead
reckoning, the ``rc`` sticks for a world velocity (the lander part that flies with them is
:class:`~marl_land.policies.pilot.Pilot`).

The ``rc`` command is ``[lr, fb, ud, yaw]`` in [-1, 1] (Tello SDK / 100: ``lr`` right, ``fb`` forward,
1.0 = 100 cm/s; yaw positive clockwise). The height is left to the firmware in a cruise without a height:
the ``ud`` stick is centred, so it holds the altitude it has (as the Tello's downward vision system does).

"Landed" has two meanings in marl_land, on purpose: the **firmware's** (``marl_land.sim.quadrotor``: a
descending drone whose height sensor reads under ``TOUCHDOWN_HEIGHT`` and whose vertical speed is under
its motor cut-off speed cuts its motors; the environment's ``landed`` is that, after a real flight) is
ground truth that a policy never sees. A **policy's** is what it can tell from its own observation: the
height sensor near zero and no vertical speed, for :data:`TOUCHDOWN_CONFIRM` s while it keeps commanding a
descent (:func:`resting`). Both use the same height threshold; the policy's speed threshold is tighter,
because it must not call itself landed while still sinking onto the surface.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from marl_land.geometry import Vector, wrap_angle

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
RC_SPEED = 1.0
"""Horizontal and vertical speed of a full ``rc`` stick, m/s (Tello SDK: 100 = 100 cm/s)."""
RC_YAW_RATE = math.radians(100.0)
"""Yaw rate of a full ``rc`` yaw stick, rad/s (Tello SDK: 100 = 100 deg/s, positive clockwise)."""
RECOVER_SPEED = 0.1
"""Speed at which a drone without a fix for ``fix_timeout`` backs away from the tag board, m/s."""
RECOVER_TIME = 4.0
"""How long it backs away before it hovers and waits for a fix, s (0.4 m at :data:`RECOVER_SPEED`)."""
HEIGHT_TOLERANCE = 0.05
"""How close to a commanded height a cruise with one arrives, m (the ToF's spread is about 1 cm)."""


def resting(height: float, vertical_speed: float) -> bool:
    """Whether the drone rests on the surface below, from its height sensor (m) and vertical speed
    (m/s, world frame)."""
    return height < TOUCHDOWN_HEIGHT and abs(vertical_speed) < TOUCHDOWN_SPEED


def inside_area(xy: Vector, area: tuple[float, float, float, float] | None) -> np.ndarray:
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


def board_heading(tag_map: Mapping[int, np.ndarray]) -> float:
    """Yaw (rad, ENU) that faces the tag board: looking along minus the tags' mean outward normal."""
    normal = np.zeros(3)
    for c in tag_map.values():
        c = np.asarray(c, dtype=float)
        n = np.cross(c[1] - c[0], c[3] - c[0])  # tag x cross tag y: out of the printed side
        normal += n / np.linalg.norm(n)
    if math.hypot(normal[0], normal[1]) < 1e-6:
        raise ValueError("the board tags lie flat: there is no horizontal direction facing them")
    return math.atan2(-normal[1], -normal[0])


def velocity_rc(velocity: Vector, yaw: float, heading: float, heading_gain: float) -> np.ndarray:
    """The ``rc`` command ``[lr, fb, ud, yaw]`` (clipped to [-1, 1]) for a world velocity, heading held.

    :param velocity: ``(vx, vy, vz)`` set-point, world frame (ENU), m/s.
    :param yaw: the drone's current heading, rad (ENU, from the IMU).
    :param heading: heading to hold, rad (ENU).
    :param heading_gain: yaw rate per radian of heading error, 1/s.
    """
    vx, vy, vz = (float(v) for v in velocity)
    c, s = math.cos(yaw), math.sin(yaw)
    forward, left = c * vx + s * vy, -s * vx + c * vy  # world -> heading frame (FLU)
    # Tello yaw stick: positive turns clockwise, i.e. negative about ENU z.
    yaw_rate = heading_gain * wrap_angle(heading - yaw)
    rc = np.array([-left / RC_SPEED, forward / RC_SPEED, vz / RC_SPEED, -yaw_rate / RC_YAW_RATE])
    return np.clip(rc, -1.0, 1.0)


def saturate(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` scaled down to norm ``limit`` where it is longer."""
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v
