"""What every lander's flight code shares, in one place: when a drone is resting, the geofence, dead
reckoning, the ``rc`` sticks for a world velocity, and the :class:`Pilot` (a lander part) that takes off,
cruises to a point and lands on the drone's own estimate.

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
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from marl_land.geometry import wrap_angle

if TYPE_CHECKING:
    from marl_land.policies.lander import LanderParams, LanderSpec
    from marl_land.policies.pose_estimator import PoseEstimator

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


def velocity_rc(velocity: Sequence[float], yaw: float, heading: float, heading_gain: float) -> np.ndarray:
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


class Pilot:
    """Flight primitives on the drone's own estimate (a lander part): take-off, a cruise to a point with the
    paper's command hold, the landing. Each returns the ``rc`` command of this control period.

    * **Take-off** (after ``takeoff_delay``) to ``cruise_height`` by the height sensor.
    * **Cruise**: a world-frame velocity P-controller with saturation towards a target ``(x, y)`` (kept in
      the flight area), rotated into the heading frame, plus a heading hold facing the board; a command,
      once sent, is held ``command_hold`` before the next is computed (the paper's compensation for the
      detector's latency), and arrival is checked only then. Without a fix for ``fix_timeout`` it backs
      away from the board (more tags come into view), then hovers.
    * **Landing**: descending with the horizontal sticks centred until the firmware cuts the motors on
      contact; landed after :data:`TOUCHDOWN_CONFIRM` s resting (:func:`resting`).

    :param spec: the static spec (control period, flight area).
    :param params: the lander's flight parameters.
    :param pose: the pose estimate it flies on.
    :param heading: the heading it holds, rad ENU (:func:`board_heading`).
    """

    def __init__(self, spec: LanderSpec, params: LanderParams, pose: PoseEstimator, heading: float) -> None:
        self.spec = spec
        self.params = params
        self.pose = pose
        self.heading = heading
        self._hold_ticks = max(1, round(params.command_hold / spec.control_dt))
        self._delay_ticks = round(params.takeoff_delay / spec.control_dt)
        self.reset()

    def reset(self) -> None:
        """No held command, not resting."""
        self._held: np.ndarray | None = None
        self._hold_until = 0
        self._down_for = 0.0

    def takeoff(self, tick: int) -> tuple[np.ndarray, bool]:
        """Wait ``takeoff_delay`` on the ground, then climb to ``cruise_height``; ``(rc, at the top)``."""
        p, est = self.params, self.pose
        if tick < self._delay_ticks:
            return np.zeros(4), False
        err = p.cruise_height - est.height
        if abs(err) < 0.03 and abs(est.velocity[2]) < 0.1:
            self.release_hold()
            return np.zeros(4), True
        # Slow down near the top: with the stick centred the firmware holds where it comes to rest.
        vz = float(np.clip(2.0 * err, -p.climb_speed, p.climb_speed))
        if est.height < 0.05:
            vz = max(vz, p.climb_speed)  # above the firmware's take-off threshold until airborne
        return np.array([0.0, 0.0, vz / RC_SPEED, 0.0]), False

    def cruise(
        self, target: Sequence[float], tick: int, t: float, height: float | None = None
    ) -> np.ndarray | None:
        """The held velocity command towards ``target`` (x, y, m), or None once within
        ``arrive_tolerance``.

        :param tick: the control period's index; :param t: its time, s.
        :param height: climb or descend to this height too (m, height sensor), at ``cruise_gain`` per
            metre like the horizontal error, arriving only within :data:`HEIGHT_TOLERANCE` of it; None:
            hold the height.
        """
        p, est = self.params, self.pose
        if p.fix_timeout is not None and est.last_fix_time is not None:
            lost_for = t - est.last_fix_time - p.fix_timeout
            if lost_for > 0.0:
                # Lost: not on a drifting estimate. Back away from the board (it then shows more tags),
                # then hover until a fix returns.
                self.release_hold()
                if lost_for > RECOVER_TIME:
                    return np.zeros(4)
                back = (-RECOVER_SPEED * math.cos(self.heading), -RECOVER_SPEED * math.sin(self.heading), 0.0)
                return velocity_rc(back, est.yaw, self.heading, p.heading_gain)
        if self._held is not None and tick < self._hold_until:
            return self._held
        err = inside_area(target, self.spec.flight_area) - est.position[:2]
        climb = 0.0 if height is None else height - est.height
        if float(np.linalg.norm(err)) < p.arrive_tolerance and abs(climb) < HEIGHT_TOLERANCE:
            self.release_hold()
            return None
        v = saturate(p.cruise_gain * err, p.cruise_speed)
        vz = float(np.clip(p.cruise_gain * climb, -p.climb_speed, p.climb_speed))
        self._held = velocity_rc((v[0], v[1], vz), est.yaw, self.heading, p.heading_gain)
        self._hold_until = tick + self._hold_ticks
        return self._held

    def release_hold(self) -> None:
        """Forget the held command: the next :meth:`cruise` computes a new one at once."""
        self._held = None

    def hold(self, rc: np.ndarray, tick: int) -> None:
        """Send ``rc`` from control period ``tick`` and hold it for ``command_hold`` (a command computed
        elsewhere: the learned lander's velocity)."""
        self._held = rc
        self._hold_until = tick + self._hold_ticks

    def hold_due(self, tick: int) -> bool:
        """Whether a new command is due at ``tick``: none is held, or it was held ``command_hold``."""
        return self._held is None or tick >= self._hold_until

    @property
    def held(self) -> np.ndarray | None:
        """The command being held (None: none)."""
        return self._held

    @property
    def hold_ticks(self) -> int:
        """``command_hold`` in control periods (at least 1)."""
        return self._hold_ticks

    def land(self) -> tuple[np.ndarray, bool]:
        """Descend with the horizontal sticks centred; ``(rc, touch-down confirmed)``."""
        dt = self.spec.control_dt
        # Keep pushing down on contact: the firmware cuts the motors only while asked to descend.
        self._down_for = self._down_for + dt if resting(self.pose.height, self.pose.velocity[2]) else 0.0
        if self._down_for >= TOUCHDOWN_CONFIRM:
            return np.zeros(4), True
        return np.array([0.0, 0.0, -self.params.land_speed / RC_SPEED, 0.0]), False
