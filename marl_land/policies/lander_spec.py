"""What a Level II lander is given: its static spec (:class:`LanderSpec`, what the drone knows before the
flight) and its parameters (:class:`LanderParams` and the detecting and avoiding landers' additions, an
agent file's ``params``). Data only: the lander (:mod:`marl_land.policies.lander`) and its parts read them.

Frames: world ENU (z up), metres, seconds, radians; camera OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

__all__ = ["AvoidingLanderParams", "DetectingLanderParams", "LanderParams", "LanderSpec"]


@dataclass(frozen=True)
class LanderSpec:
    """What Level II knows before the flight (calibration and the mission plan, nothing from the sim).

    Attributes:
        K: calibrated camera matrix of the images it receives (render resolution), pixels.
        dist: calibrated distortion coefficients (OpenCV order).
        T_body_camera: 4x4 pose of the camera's optical frame in the body frame (the mount), m.
        tag_map: ``{id: (4, 3) world corners}`` of the board tags (0-5 in the paper lab), m, in the order
            of :func:`marl_land.geometry.tag_corners_local`.
        home: take-off point (body origin), world frame, m; dead reckoning starts here.
        zone: centre ``(x, y)`` of its own landing zone, world frame, m.
        pad: centre ``(x, y)`` of the highest-priority drone's site (Level I's pad), world frame, m.
        control_dt: period at which :meth:`Lander.act` is called, s.
        image_size: ``(width, height)`` of the images it receives, pixels.
        flight_area: ``(x_min, x_max, y_min, y_max)`` geofence, world frame, m; targets are kept inside.
        sigma_scale: rendered image height / 720: pixel thresholds that the paper states for the
            Tello's 720p video are multiplied by it (150 px at 720p is 75 px at 360p).
        higher_sites: centres ``(x, y)`` of the sites of every drone of higher priority (highest first;
            ``pad`` is the first), world frame, m. Empty: only ``pad`` is known.
        higher_classes: the detector class of each of those drones (by airframe, as
            :data:`~marl_land.detection.yolo_config.AIRFRAME_CLASSES` names them; aligned with
            ``higher_sites``). Empty: every one is :data:`DEFAULT_CLASS`.
    """

    K: np.ndarray
    dist: np.ndarray
    T_body_camera: np.ndarray
    tag_map: Mapping[int, np.ndarray]
    home: tuple[float, float, float]
    zone: tuple[float, float]
    pad: tuple[float, float]
    control_dt: float
    image_size: tuple[int, int]
    flight_area: tuple[float, float, float, float] | None = None
    sigma_scale: float = 1.0
    higher_sites: tuple[tuple[float, float], ...] = ()
    higher_classes: tuple[str, ...] = ()


class LanderParams(BaseModel):
    """Flight parameters every Level II lander has (agent file ``params``). SI units."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    cruise_height: float = Field(0.7, gt=0.2, le=3.0)
    """Take-off and transit height above the surface below, m (height sensor)."""
    takeoff_delay: float = Field(0.0, ge=0.0)
    """Time on the ground before taking off, s (scenario timing: when Level II starts)."""
    climb_speed: float = Field(0.5, gt=0.2, le=1.0)
    """Take-off climb speed, m/s (above the firmware's 0.2 take-off threshold)."""
    cruise_gain: float = Field(0.5, gt=0.0)
    """Horizontal velocity per metre of error to the target, 1/s. With ``command_hold`` T, ``gain * T``
    below 1 approaches without overshoot (each held command closes that fraction of the error)."""
    cruise_speed: float = Field(0.3, gt=0.0, le=1.0)
    """Saturation of the horizontal velocity command, m/s."""
    arrive_tolerance: float = Field(0.08, gt=0.0)
    """Distance from the target at which the transit ends (and the landing starts), m."""
    land_speed: float = Field(0.2, gt=0.0, le=0.24)
    """Descent speed, m/s; below the firmware's 0.25 m/s touch-down limit, so contact cuts the motors."""
    heading_gain: float = Field(1.0, ge=0.0)
    """Yaw rate per radian of heading error from facing the board, 1/s (0: no heading hold)."""
    command_hold: float = Field(1.0, ge=0.0)
    """A cruise command, once sent, is held this long before the next one is computed, s (the paper's
    1 s compensation for detector latency; 0: recompute every control period)."""
    fix_gain: float = Field(0.5, gt=0.0, le=1.0)
    """Weight of a new PnP fix against the dead-reckoned position (1: take the fix as is)."""
    heading_fix_gain: float = Field(0.1, ge=0.0, le=1.0)
    """Weight of a new PnP fix's yaw against the IMU's (the first fix's is taken as is; 0: the IMU's yaw
    alone). The Tello has no magnetometer indoors, so its yaw integrates the gyro's bias and drifts
    without bound (:class:`marl_land.config.ImuSpec`); PnP's does not. Each back-projected ray turns with
    a yaw error: in ``compare_stress`` seed 9002 the IMU's yaw was 0.31 rad (18 deg) off after 65 s, and
    the tracking rule put the landed Level I 0.75 m off its pad and waited to the time limit. The weight
    is low because the drift is slow (0.1 deg/s) and a frame's PnP yaw is noisier than a frame's gyro
    step: at 30 Hz, 0.1 a frame corrects with a time constant of about 0.3 s."""
    min_tags: int = Field(2, ge=1, le=6)
    """Fewest board tags in view for a PnP fix (two or more avoid the one-tag flip ambiguity)."""
    fix_timeout: float | None = Field(None, gt=0.0)
    """Without a PnP fix for this long, a cruise stops: the drone backs away from the board at
    :data:`RECOVER_SPEED` for :data:`RECOVER_TIME` (more tags come into view), then hovers (the firmware
    holds it) until a fix returns, s. Dead reckoning on an IMU whose bias is unknown drifts without bound:
    under a 0.12 m/s velocity bias the estimate stood still while the drone flew on into the tag board.
    None: dead-reckon for as long as it takes (the paper's assumption of a healthy IMU); 3.0 in the
    shipped agents."""
    tag_backend: Literal["pupil", "opencv"] = "pupil"
    """AprilTag detector (see :class:`~marl_land.perception.apriltag.TagDetector`)."""
    camera_check: bool = False
    """Check each new frame's health (:mod:`marl_land.policies.camera_health`): a blank or stale frame
    gives no fix and no detections, and an avoiding lander that has not decided hovers on it. A
    deviation from the paper made for fault safety; off by default (a synthetic black test image would
    read as a blackout), on in the shipped Level II agents."""


class DetectingLanderParams(LanderParams):
    """A lander that looks for Level I: the detector and its NMS."""

    detector: Literal["yolo", "oracle"] = "yolo"
    """``yolo``: the trained YOLOv4-tiny on each new frame. ``oracle``: Level I's TRUE box from the
    PRIVILEGED observation key ``oracle_bbox`` (evaluation only: isolates decision errors)."""
    weights: str | None = None
    """Detector weights, relative to ``agents/`` or absolute; None: the shipped weights for the drones it
    waits for (:func:`~marl_land.detection.detector.shipped_weights`: Level I's one-class network, or the
    two-class network where a drone above it is a Tello)."""
    conf_threshold: float = Field(0.5, ge=0.0, lt=1.0)
    """NMS confidence threshold (the paper: 0.5)."""
    iou_threshold: float = Field(0.4, gt=0.0, le=1.0)
    """NMS IoU threshold (the paper: 0.4)."""
    detector_backend: Literal["auto", "torch", "onnx"] = "auto"
    """Runtime of the YOLO forward (:meth:`~marl_land.detection.detector.Detector.load`'s ``backend``):
    ``auto`` runs ONNX Runtime when the weights' export is usable, else torch; the backends agree to float
    rounding. The one that runs is :attr:`Lander.detector_backend` (and the episode's metrics)."""


class AvoidingLanderParams(DetectingLanderParams):
    """A lander that waits for Level I (:class:`AvoidingLander`)."""

    require_sighting: bool = True
    """Reaching the zone without ever having detected a higher-priority drone, fly back to the vantage
    point (the take-off point's x, y at cruise height, facing the board: Level I's pad and approach are
    in view) and hover there looking (state ``looking``) instead of landing beside a pad it has not
    looked at. False: the paper's published behaviour (land). A deviation from the paper made for
    fault safety: a detector outage or a blind camera during the transit would otherwise land Level II
    while Level I may still fly."""
