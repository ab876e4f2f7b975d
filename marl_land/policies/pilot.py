"""The pilot, a lander part: take-off, a cruise to a point with the paper's command hold, the landing, flown
on the drone's own estimate (:class:`~marl_land.policies.pose_estimator.PoseEstimator`) with the ``rc``
sticks of :mod:`marl_land.policies.flight`.

* **Flying**: a world-frame velocity P-controller with saturation towards a target ``(x, y)``, rotated into
  the heading frame for the ``rc`` command (``lr`` = right, ``fb`` = forward; 1.0 = 100 cm/s), plus a
  heading hold facing the tag board (the yaw that looks along minus the tags' normal). The height is left
  to the firmware: the ``ud`` stick is centred in flight, so it holds the altitude the take-off ended at
  (as the Tello's downward vision system does), and the paper forwards only x, y.
* **Command hold** (``command_hold``): a cruise command, once sent, is held this long before the next is
  computed (the paper's compensation for the detector's latency). Arrival at the target is checked only
  when a new command is due.
* **Take-off** (after ``takeoff_delay``) to ``cruise_height`` by the height estimate; **landing** by
  descending with the horizontal sticks centred (position hold) until the firmware cuts the motors on
  contact; the lander calls itself landed after :data:`~marl_land.policies.flight.TOUCHDOWN_CONFIRM` s on
  the surface (:func:`~marl_land.policies.flight.resting`), as
  :class:`~marl_land.policies.tag_follower.TagFollower` does.

World frame ENU, metres, seconds, radians.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from marl_land.geometry import Vector
from marl_land.policies.flight import (
    HEIGHT_TOLERANCE,
    RC_SPEED,
    RECOVER_SPEED,
    RECOVER_TIME,
    TOUCHDOWN_CONFIRM,
    inside_area,
    resting,
    saturate,
    velocity_rc,
)

if TYPE_CHECKING:
    from marl_land.policies.lander_spec import LanderParams, LanderSpec
    from marl_land.policies.pose_estimator import PoseEstimator

__all__ = ["Pilot"]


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

    def cruise(self, target: Vector, tick: int, t: float, height: float | None = None) -> np.ndarray | None:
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
