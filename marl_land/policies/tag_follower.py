"""Level I's lander: take off, fly to the approach point, find AprilTag 6 and land on it by visual servoing.

The paper's Level I "captures the AprilTag (id 6) by its down camera within the limited range, and lands
on" it. This policy sees only its observation (down-camera image, IMU, height; see
:mod:`marl_land.envs.sensors`) and its static spec (:class:`TagFollowerSpec`: calibrated intrinsics, the
camera's mount, tag id and size, its take-off point and an approach waypoint). Parameters come from
``agents/level1_tag_follower.yaml`` (:class:`TagFollowerParams`).

States (``debug["state"]``, :attr:`report`)::

    takeoff -> [detour] -> approach -> search -> servo -> final -> landed
                              |           ^        |  ^     |
                              +--(tag)----|--------+  |     |
                                          |           +-- abort <-- (servo or final, once, below
                                          |                          abort_height: climb, re-approach)
                                          +-- lost <-- servo (tag unseen for lost_timeout: stop
                                                       descending, climb, then search where it was lost)

Three behaviours exist to test a lower-priority drone's waiting (``compare_stress``), all off by default,
each drawn per episode from the policy's seed: ``detour`` (fly through waypoints, e.g. across Level II's
view, before the approach), ``hold_before_descent`` (hover centred over the tag for a while before
descending) and ``abort_probability`` (descend to ``abort_height``, climb back to ``reacquire_height`` and
land on the second approach).

* **approach / search** navigate by dead reckoning: the IMU's body velocity rotated by its attitude and
  integrated from the known take-off point (as a drone with optical flow or VIO does). The search flies a
  square spiral around the approach point until the tag is in view.
* **servo**: each new frame, the tag's corners give the drone's pose in the tag's frame
  (:class:`~marl_land.perception.pnp.Localizer` with a one-tag map; IPPE for a square); between frames the
  estimate is propagated with the IMU velocity. Horizontal velocity is proportional to the offset from
  the tag centre, saturated; the drone descends only while inside a cone around the tag's axis
  (``|offset| < max(final_tolerance, cone_slope * height)``) and holds its height otherwise.
* **final**: below ``final_height`` and centred within ``final_tolerance``, the last ``final_height`` --
  where the tag fills or leaves the view -- is flown on the last estimate, propagated by the IMU, down to
  the firmware's touch-down. This is the only segment flown without a fresh sighting, and it is entered
  only when centred on the tag.
* **lost**: no sighting for ``lost_timeout`` while servoing: stop descending, climb to ``reacquire_height``,
  search again. It never lands without having acquired and centred on the tag.
* **landed**: motors off for good; the camera is no longer read (``tag_seen`` stays False).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from marl_land.geometry import rpy_to_matrix, tag_corners_local
from marl_land.perception.apriltag import TagDetector
from marl_land.perception.pnp import Localizer
from marl_land.policies.base import Report
from marl_land.policies.flight import TOUCHDOWN_CONFIRM, dead_reckon, inside_area, resting

State = Literal["takeoff", "detour", "approach", "search", "servo", "lost", "abort", "final", "landed"]
Range = float | tuple[float, float]
"""A fixed value, or ``[low, high]`` drawn uniformly per episode from the policy's seed."""


class TagFollowerParams(BaseModel):
    """Gains and speeds of the tag follower (``agents/level1_tag_follower.yaml``). SI units."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    cruise_height: float = Field(1.2, gt=0.2, le=5.0)
    """Take-off and transit height above the surface below, m (height sensor)."""
    approach_tolerance: float = Field(0.15, gt=0)
    """Distance to the approach point at which the search starts, m."""
    transit_gain: float = Field(1.0, gt=0)
    """Transit / search horizontal velocity per metre of error, 1/s."""
    transit_speed: float = Field(0.6, gt=0, le=1.0)
    search_leg: float = Field(0.35, gt=0)
    """Spacing of the square search spiral, m (below the camera's footprint at cruise height)."""
    search_max_radius: float = Field(1.75, gt=0)
    servo_gain: float = Field(0.9, gt=0)
    """Servo horizontal velocity per metre of offset from the tag centre, 1/s."""
    servo_speed: float = Field(0.4, gt=0, le=1.0)
    descent_speed: float = Field(0.35, gt=0, le=1.0)
    cone_slope: float = Field(0.3, gt=0)
    """Descend only while the horizontal offset is below ``cone_slope * height`` (or final_tolerance)."""
    final_height: float = Field(0.3, gt=0)
    final_tolerance: float = Field(0.04, gt=0)
    final_speed: float = Field(0.3, gt=0, le=1.0)
    lost_timeout: float = Field(0.6, gt=0)
    reacquire_height: float = Field(1.2, gt=0.2)
    climb_speed: float = Field(0.5, gt=0, le=1.0)
    detector_backend: Literal["pupil", "opencv"] = "pupil"
    quad_decimate: float = Field(1.0, ge=1.0)
    # Stress behaviours (experiments/compare_stress.yaml): off by default, drawn per episode from the seed.
    hold_before_descent: Range = 0.0
    """Hover centred over the tag this long before the first descent, s."""
    abort_probability: float = Field(0.0, ge=0.0, le=1.0)
    """Chance per episode of one aborted landing: below ``abort_height`` it climbs back to
    ``reacquire_height`` and approaches again."""
    abort_height: float = Field(0.3, gt=0.0)
    """Height of the aborted landing's lowest point, m (height sensor)."""
    detour: list[tuple[float, float]] = []
    """Waypoints ``(x, y)`` (world frame, m) flown at cruise height after take-off, before the approach."""
    detour_probability: float = Field(1.0, ge=0.0, le=1.0)
    """Chance per episode that the detour is flown."""

    @field_validator("hold_before_descent")
    @classmethod
    def _range(cls, value: Range) -> Range:
        lo, hi = (value, value) if isinstance(value, int | float) else value
        if not (0.0 <= lo <= hi and math.isfinite(hi)):
            raise ValueError(f"expected a finite s >= 0 or [low, high] with 0 <= low <= high, got {value}")
        return value


@dataclass(frozen=True)
class TagFollowerSpec:
    """What Level I knows before the flight (all from calibration and the mission plan, none from the sim).

    Attributes:
        K: calibrated camera matrix of the images it receives (render resolution), pixels.
        dist: calibrated distortion coefficients (OpenCV order).
        T_body_camera: 4x4 pose of the camera's optical frame in the body frame (the mount), m.
        tag_id: the landing tag's id (6 in the paper).
        tag_size: edge of the tag's black square, m.
        home: take-off point, world frame, m (dead reckoning starts here).
        approach: approach waypoint ``(x, y)`` in the world frame, m, near which the tag is expected.
        control_dt: period at which :meth:`TagFollower.act` is called, s.
        flight_area: ``(x_min, x_max, y_min, y_max)`` geofence of the mission plan, world frame, m:
            transit targets are kept inside it and search points outside it are skipped.
    """

    K: np.ndarray
    dist: np.ndarray
    T_body_camera: np.ndarray
    tag_id: int
    tag_size: float
    home: tuple[float, float, float]
    approach: tuple[float, float]
    control_dt: float
    flight_area: tuple[float, float, float, float] | None = None


@dataclass
class _Estimate:
    """The drone's offset from the tag centre in the tag frame (m) and its heading there (rad)."""

    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_in_tag: float = 0.0
    last_seen: float = -math.inf


class TagFollower:
    """The Level I policy (see the module docstring). Implements :class:`~marl_land.policies.base.Policy`."""

    detects = False  # it finds a tag, not drones

    def __init__(self, spec: TagFollowerSpec, params: TagFollowerParams | None = None) -> None:
        self.spec = spec
        self.params = params or TagFollowerParams()
        self.detector = TagDetector(
            backend=self.params.detector_backend, quad_decimate=self.params.quad_decimate
        )
        # A one-tag map in the tag's own frame: the fix is the drone's pose relative to the tag.
        self.localizer = Localizer(
            spec.K, spec.dist, spec.T_body_camera, {spec.tag_id: tag_corners_local(spec.tag_size)}
        )
        self.debug: dict[str, Any] = {}
        self.reset()

    # ---------------------------------------------------------------------------------------- protocol
    def reset(self, seed: int | None = None) -> None:
        self.state: State = "takeoff"
        self.time = 0.0
        self.position = np.array(self.spec.home, dtype=float)  # dead-reckoned, world frame
        self.tag = _Estimate()
        self._last_stamp = -1.0
        self._search_points: list[np.ndarray] = []
        self._search_centre = self._inside_area(self.spec.approach)
        self._yaw = 0.0
        self._down_for = 0.0
        # The stress behaviours of this episode, drawn from its seed (nothing from the simulator).
        p, rng = self.params, np.random.default_rng(seed)
        hold = p.hold_before_descent
        self._hold_left = float(rng.uniform(*hold)) if isinstance(hold, tuple) else float(hold)
        self._abort_pending = bool(rng.uniform() < p.abort_probability)
        flies_detour = rng.uniform() < p.detour_probability
        self._detour = [np.array(w, dtype=float) for w in p.detour] if flies_detour else []
        self.debug = {"state": self.state}
        self.report = Report(self.state)

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        p, dt = self.params, self.spec.control_dt
        imu = np.asarray(observation["imu"], dtype=float)
        height = float(observation["height"][0])
        v_body, rpy = imu[0:3], imu[3:6]
        r_world_body = rpy_to_matrix(rpy)
        self._yaw = float(rpy[2])
        self.time += dt
        velocity = r_world_body @ v_body
        dead_reckon(self.position, velocity, dt)
        self.position[2] = height
        seen = self._update_tag(observation, r_world_body, v_body, dt)

        if self.state == "takeoff":
            rc = self._transit(self.position[:2], height, p.cruise_height)  # climb in place
            if height >= p.cruise_height - 0.05:
                self.state = "detour" if self._detour else "approach"
        if self.state == "detour":
            while self._detour and np.hypot(*(self._detour[0] - self.position[:2])) < p.approach_tolerance:
                self._detour.pop(0)
            if self._detour:
                rc = self._transit(self._detour[0], height, p.cruise_height)
            else:
                self.state = "approach"
        if self.state == "approach":
            approach = self._inside_area(self.spec.approach)
            rc = self._transit(approach, height, p.cruise_height)
            if seen:
                self.state = "servo"
            elif np.hypot(*(self.position[:2] - approach)) < p.approach_tolerance:
                self._start_search(approach)
        if self.state == "search":
            if seen:
                self.state = "servo"
            else:
                rc = self._search(height)
        if self.state == "lost":
            if seen:
                self.state = "servo"
            else:
                rc = self._transit(self.position[:2], height, p.reacquire_height)
                if height >= p.reacquire_height - 0.05:
                    self._start_search(self.position[:2])
                    rc = self._search(height)
        if self.state == "servo":
            if self.time - self.tag.last_seen > p.lost_timeout:
                self.state = "lost"
                rc = self._transit(self.position[:2], height, p.reacquire_height)
            else:
                rc = self._servo(height)
        if self.state in ("servo", "final") and self._abort_pending and height <= p.abort_height:
            self._abort_pending = False
            self.state = "abort"
        if self.state == "abort":
            # A go-around: straight up to the re-acquisition height, then servo again from there.
            rc = self._transit(self.position[:2], height, p.reacquire_height)
            if height >= p.reacquire_height - 0.05:
                self.state = "servo"
        if self.state == "final":
            rc = self._servo(height, final=True)
            # Keep pushing down for a moment on contact: the firmware cuts the motors only while it is
            # asked to descend (a zero command on the ground would hold position with motors running).
            self._down_for = self._down_for + dt if resting(height, velocity[2]) else 0.0
            if self._down_for >= TOUCHDOWN_CONFIRM:
                self.state = "landed"
        if self.state == "landed":
            rc = np.zeros(4)
        self.debug = {
            "state": self.state,
            "tag_seen": seen,
            "tag_offset": self.tag.offset.round(4).tolist(),
            "position_estimate": self.position.round(3).tolist(),
        }
        self.report = Report(self.state)
        return np.clip(rc, -1.0, 1.0).astype(np.float32)

    # --------------------------------------------------------------------------------------- helpers
    def _update_tag(
        self, observation: Mapping[str, np.ndarray], r_world_body: np.ndarray, v_body: np.ndarray, dt: float
    ) -> bool:
        """Re-fix from a new frame, or propagate the estimate with the IMU between frames."""
        if self.state == "landed":
            return False  # down for good (rc is zero from here on): no more looking at the tag
        stamp = float(observation["image_stamp"][0])
        if stamp != self._last_stamp:
            self._last_stamp = stamp
            image = observation["image"]
            detections = self.detector.detect(image[:, :, 0] if image.shape[2] == 1 else image)
            fix = self.localizer.locate([d for d in detections if d.id == self.spec.tag_id])
            if fix.ok:
                self.tag.offset = np.array(fix.position, dtype=float)
                self.tag.yaw_in_tag = float(fix.yaw)
                self.tag.last_seen = self.time
                return True
        # Propagate: the body velocity, rotated into the tag frame with the heading last measured there.
        yaw_now = math.atan2(r_world_body[1, 0], r_world_body[0, 0])
        if math.isfinite(self.tag.last_seen):
            c, s = math.cos(self.tag.yaw_in_tag), math.sin(self.tag.yaw_in_tag)
            v_level = _level(r_world_body, v_body, yaw_now)
            self.tag.offset[:2] += (
                np.array([c * v_level[0] - s * v_level[1], s * v_level[0] + c * v_level[1]]) * dt
            )
        return False

    def _servo(self, height: float, final: bool = False) -> np.ndarray:
        p = self.params
        # Offset in the drone's heading frame: rotate the tag-frame offset by minus the heading in the tag.
        c, s = math.cos(self.tag.yaw_in_tag), math.sin(self.tag.yaw_in_tag)
        ox, oy = self.tag.offset[:2]
        fwd_err, left_err = -(c * ox + s * oy), -(-s * ox + c * oy)
        err = math.hypot(fwd_err, left_err)
        v_fwd, v_left = _saturate(p.servo_gain * fwd_err, p.servo_gain * left_err, p.servo_speed)
        if final:
            vz = -p.final_speed
        elif height <= p.final_height and err <= p.final_tolerance:
            self.state = "final"
            vz = -p.final_speed
        elif err < max(p.final_tolerance, p.cone_slope * height):
            vz = -p.descent_speed
            if self._hold_left > 0.0:  # a hover over the tag before the descent (stress behaviour)
                self._hold_left -= self.spec.control_dt
                vz = 0.0
        else:
            vz = 0.0  # outside the cone: hold height and centre first
        return np.array([-v_left, v_fwd, vz, 0.0])

    def _transit(
        self, target_xy: np.ndarray | tuple[float, float], height: float, target_h: float
    ) -> np.ndarray:
        p = self.params
        e = self._inside_area(target_xy) - self.position[:2]
        vx, vy = _saturate(p.transit_gain * e[0], p.transit_gain * e[1], p.transit_speed)
        if height < 0.3:  # clear the ground before moving sideways
            vx = vy = 0.0
        yaw = self._yaw
        fwd, left = math.cos(yaw) * vx + math.sin(yaw) * vy, -math.sin(yaw) * vx + math.cos(yaw) * vy
        vz = float(np.clip(1.5 * (target_h - height), -p.climb_speed, p.climb_speed))
        if self.state == "takeoff":
            vz = max(vz, 0.3)  # above the firmware's take-off threshold until airborne
        return np.array([-left, fwd, vz, 0.0])

    def _inside_area(self, xy: np.ndarray | tuple[float, float]) -> np.ndarray:
        """``xy`` moved to the nearest point of the flight area (``flight.inside_area``)."""
        return inside_area(xy, self.spec.flight_area)

    def _start_search(self, centre: np.ndarray | tuple[float, float]) -> None:
        self.state = "search"
        self._search_centre = np.array(centre, dtype=float)
        points = [
            self._search_centre + off
            for off in _square_spiral(self.params.search_leg, self.params.search_max_radius)
        ]
        if self.spec.flight_area is not None:
            x0, x1, y0, y1 = self.spec.flight_area
            points = [q for q in points if x0 <= q[0] <= x1 and y0 <= q[1] <= y1]
        self._search_points = points or [self._search_centre]

    def _search(self, height: float) -> np.ndarray:
        p = self.params
        while self._search_points and np.hypot(*(self._search_points[0] - self.position[:2])) < 0.08:
            self._search_points.pop(0)
        if not self._search_points:  # spiral done without a sighting: start over
            self._start_search(self._search_centre)
        return self._transit(self._search_points[0], height, p.cruise_height)


def _level(r_world_body: np.ndarray, v_body: np.ndarray, yaw: float) -> np.ndarray:
    """Horizontal velocity in the heading frame (x forward, y left, level), m/s."""
    v_world = r_world_body @ v_body
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1]])


def _saturate(a: float, b: float, limit: float) -> tuple[float, float]:
    n = math.hypot(a, b)
    return (a * limit / n, b * limit / n) if n > limit else (a, b)


def _square_spiral(leg: float, max_radius: float) -> list[np.ndarray]:
    """Offsets of a square spiral (0,0), (L,0), (L,L), (-L,L), (-L,-L), (2L,-L), ... out to ``max_radius``."""
    points = [np.zeros(2)]
    x = y = 0.0
    step, direction = 1, 0
    moves = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    while max(abs(x), abs(y)) <= max_radius:
        for _ in range(2):
            dx, dy = moves[direction % 4]
            x, y = x + dx * step * leg, y + dy * step * leg
            points.append(np.array([x, y]))
            direction += 1
        step += 1
    return points
