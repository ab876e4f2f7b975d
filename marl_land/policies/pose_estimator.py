"""Level II's own pose: PnP fixes from the board tags, blended into IMU dead reckoning, and the height.

A part of the landers (:class:`~marl_land.policies.lander.Lander` is assembled from it): the paper's
Section II-A self-localisation. On each usable new frame the board tags (ids 0-5 in the paper lab) are
detected and the drone's pose is solved from their corners (SQPnP over all visible tags). Between fixes,
and when no fix comes (too few tags in view, e.g. low near the zone), the position is dead-reckoned from
the IMU's body velocity rotated by its attitude. A fix is blended into x, y with ``fix_gain`` (a
complementary filter: PnP is drift-free, dead reckoning is smooth). The height is the range sensor's (the
lab floor is flat) plus the sensor-to-body-origin offset that PnP measures on the ground before take-off.
Roll and pitch are the IMU's; its yaw, which drifts (no magnetometer), is corrected by each fix's with
``heading_fix_gain``.

**Height validity** (a fault-safe deviation; the paper assumes healthy sensors): a range reading at the
sensor's limit (``>= RANGE_MAX - 1e-3``: no return) or not finite is invalid; the height estimate then
continues from the last valid reading, integrated with the IMU's world vertical velocity. Take-off, cruise,
:func:`~marl_land.policies.flight.resting` and the landing use the estimate (so a dropout during the climb
does not read as "far too high, descend").

* :meth:`PoseEstimator.propagate` (every control period): roll, pitch and yaw from the IMU (its yaw
  corrected by the PnP heading offset), the world velocity from the IMU's body velocity, the height from
  the range sensor (an invalid reading: continued with the IMU's vertical speed), the position
  dead-reckoned.
* :meth:`PoseEstimator.locate` (each usable new frame): tag detection, PnP
  (:class:`~marl_land.perception.pnp.Localizer`), an optional fault on the fix, and :meth:`blend`.
* :meth:`PoseEstimator.settle`: the position's z from the height plus the sensor-to-body offset that PnP
  measured on the ground before take-off.

Frames: world ENU (z up), metres, seconds, radians; body FLU; camera OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import cv2
import numpy as np

from marl_land.geometry import pose, rpy_to_matrix, wrap_angle
from marl_land.perception.apriltag import TagDetector
from marl_land.perception.pnp import NO_FIX, Localizer, PoseFix
from marl_land.policies.flight import RANGE_MAX, TOUCHDOWN_HEIGHT, dead_reckon

if TYPE_CHECKING:
    from marl_land.policies.base import PerceptionFaults
    from marl_land.policies.lander_spec import LanderParams, LanderSpec

__all__ = ["PoseEstimator"]


class PoseEstimator:
    """The fused estimate of the drone's pose (module docstring).

    :param spec: the static spec (intrinsics, mount, tag map, home, control period).
    :param params: the lander's parameters (``fix_gain``, ``heading_fix_gain``, ``min_tags``,
        ``tag_backend``).
    """

    def __init__(self, spec: LanderSpec, params: LanderParams) -> None:
        self.spec = spec
        self.params = params
        self.tag_detector = TagDetector(backend=params.tag_backend)
        min_tags = min(params.min_tags, len(spec.tag_map))
        self.localizer = Localizer(spec.K, spec.dist, spec.T_body_camera, spec.tag_map, min_tags=min_tags)
        self.reset()

    def reset(self) -> None:
        """On the ground at home, no fix."""
        self.position = np.array(self.spec.home, dtype=float)  # fused estimate, world frame, m
        self.velocity = np.zeros(3)  # world frame, m/s (IMU)
        self.rotation = np.eye(3)  # body -> world (IMU attitude, heading corrected by PnP)
        self.yaw = 0.0  # heading estimate: the IMU's plus yaw_offset, rad ENU
        self.yaw_offset = 0.0  # PnP's heading minus the IMU's, filtered (heading_fix_gain), rad
        self.imu_attitude = np.zeros(3)  # the IMU's latest roll, pitch, yaw, rad
        self.height = 0.0  # the range sensor's, or dead-reckoned while it is invalid, m
        self.height_ok = True  # whether the latest range reading was valid
        self.fix: PoseFix = NO_FIX
        self.fixes = 0
        self.last_fix_time: float | None = None
        self._ground_z_sum, self._ground_fixes = 0.0, 0

    def propagate(self, observation: Mapping[str, np.ndarray], first: bool) -> None:
        """Attitude, velocity and height from this period's IMU and range readings, and the position
        dead-reckoned over the last period (not on the ``first`` observation)."""
        imu = np.asarray(observation["imu"], dtype=float)
        self.imu_attitude = imu[3:6].copy()
        self.set_attitude()
        self.velocity = self.rotation @ imu[0:3]
        reading = float(observation["height"][0])
        self.height_ok = math.isfinite(reading) and reading < RANGE_MAX - 1e-3
        if self.height_ok:
            self.height = reading
        elif not first:  # no return: continue from the last valid reading with the IMU's vertical speed
            self.height = max(0.0, self.height + float(self.velocity[2]) * self.spec.control_dt)
        if not first:  # the velocity now stands for the last control period's
            dead_reckon(self.position, self.velocity, self.spec.control_dt)

    def locate(
        self, image: np.ndarray, t: float, on_ground: bool, faults: PerceptionFaults | None = None
    ) -> PoseFix:
        """Detect the board tags in ``image`` (H, W, 1 or 3), solve PnP (the last good fix as the prior),
        pass the fix through ``faults`` and blend it in if it is good; returns the fix.

        :param t: the policy's time, s (the fix's time, and the faults').
        :param on_ground: still on the ground before take-off (the fix then measures the height offset).
        """
        tags = self.tag_detector.detect(image[:, :, 0] if image.shape[2] == 1 else image)
        fix = self.localizer.locate(tags, prior=self.fix if self.fix.ok else None)
        if faults is not None:
            fix = faults.fix(t, fix)
        if fix.ok:
            self.fix = fix
            self.blend(np.asarray(fix.position, dtype=float), fix.yaw, t, on_ground)
        return fix

    def blend(self, position: np.ndarray, yaw: float, t: float, on_ground: bool) -> None:
        """Blend a fix (body position, world frame, m; yaw, rad ENU) into the estimate: ``fix_gain`` into
        x, y, ``heading_fix_gain`` into the heading (the first fix is taken as is); ``on_ground`` (before
        take-off, under :data:`~marl_land.policies.flight.TOUCHDOWN_HEIGHT`), its z measures the range
        sensor's offset."""
        first = self.fixes == 0
        gain = 1.0 if first else self.params.fix_gain
        self.position[:2] += gain * (position[:2] - self.position[:2])
        heading_gain = self.params.heading_fix_gain
        if heading_gain > 0.0 and math.isfinite(yaw):
            self.yaw_offset = wrap_angle(
                self.yaw_offset + (1.0 if first else heading_gain) * wrap_angle(yaw - self.yaw)
            )
            self.set_attitude()
        self.fixes += 1
        self.last_fix_time = t
        if on_ground and self.height < TOUCHDOWN_HEIGHT:
            self._ground_z_sum += float(position[2]) - self.height
            self._ground_fixes += 1

    def settle(self) -> None:
        """The position's z from the height: the range sensor over the lab's flat floor, plus the offset from
        the sensor's zero (the airframe's bottom) to the body origin that PnP measured on the ground. PnP's
        own z degrades by up to ~0.14 m when Level I hides some of the tags; the sensor's does not."""
        offset = self._ground_z_sum / self._ground_fixes if self._ground_fixes else 0.0
        self.position[2] = self.height + offset

    def set_attitude(self) -> None:
        """:attr:`yaw` and :attr:`rotation` from the IMU's attitude and the heading correction."""
        roll, pitch, yaw = (float(v) for v in self.imu_attitude)
        self.yaw = wrap_angle(yaw + self.yaw_offset)
        self.rotation = rpy_to_matrix(np.array([roll, pitch, self.yaw]))

    @property
    def T_world_camera(self) -> np.ndarray:
        """Camera pose from the fused position and the IMU attitude, 4x4 (world <- OpenCV camera)."""
        return pose(self.rotation, self.position) @ self.spec.T_body_camera

    def pixel_rays(self, pixels: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
        """Back-projection of image points ``(n, 2)`` (u, v, px) through the calibrated ``K`` / ``dist`` and
        the estimated pose: ``(camera centre (3,), unit directions (n, 3))``, world frame (m)."""
        pix = np.asarray(pixels, dtype=float).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pix, self.spec.K, self.spec.dist).reshape(-1, 2)
        T = self.T_world_camera
        rays = (T[:3, :3] @ np.column_stack([norm, np.ones(len(norm))]).T).T
        return T[:3, 3], rays / np.linalg.norm(rays, axis=1, keepdims=True)
