"""What the Level II landers share: self-localisation, flying to the zone, landing, and seeing Level I.

Level II (the Tello) knows, before the flight, only its :class:`LanderSpec`: calibrated intrinsics, the
camera mount, the board tags' world corners, its take-off point, its landing zone and Level I's pad. At
run time it sees its observation (:mod:`marl_land.envs.sensors`: front-camera ``"image"`` with its
``"image_stamp"``, ``"imu"``, ``"height"``). The machinery here is what every Level II policy needs:

* **Self-localisation** (the paper's Section II-A): on each new frame the board tags (ids 0-5 in the
  paper lab) are detected and the drone's pose is solved from their corners
  (:class:`~marl_land.perception.pnp.Localizer`, SQPnP over all visible tags). Between fixes, and when
  no fix comes (too few tags in view, e.g. low near the zone), the position is dead-reckoned from the
  IMU's body velocity rotated by its attitude. A fix is blended into x, y with ``fix_gain`` (a
  complementary filter: PnP is drift-free, dead reckoning is smooth). The height is the range
  sensor's (the lab floor is flat) plus the sensor-to-body-origin offset that PnP measures on the
  ground before take-off. Roll and pitch are the IMU's; its yaw, which drifts (no magnetometer), is
  corrected by each fix's with ``heading_fix_gain``.
* **Flying**: a world-frame velocity P-controller with saturation towards a target ``(x, y)``, rotated
  into the heading frame for the ``rc`` command (``lr`` = right, ``fb`` = forward; 1.0 = 100 cm/s),
  plus a heading hold facing the tag board (the yaw that looks along minus the tags' normal). The
  height is left to the firmware: the ``ud`` stick is centred in flight, so it holds the altitude the
  take-off ended at (as the Tello's downward vision system does), and the paper forwards only x, y.
* **Command hold** (``command_hold``): a cruise command, once sent, is held this long before the next
  is computed (the paper's compensation for the detector's latency). Arrival at the target is checked
  only when a new command is due.
* **Take-off** (after ``takeoff_delay``) to ``cruise_height`` by the height sensor; **landing** by
  descending with the horizontal sticks centred (position hold) until the firmware cuts the motors on
  contact; the policy calls itself landed after :data:`~marl_land.policies.flight.TOUCHDOWN_CONFIRM` s on
  the surface (:func:`~marl_land.policies.flight.resting`), as
  :class:`~marl_land.policies.tag_follower.TagFollower` does.
* **Detection** of Level I in the front image (:meth:`Lander.detect`): the YOLOv4-tiny detector with the
  paper's NMS (confidence 0.5, IoU 0.4) on each new frame the rule needs, or, with ``detector: oracle``,
  Level I's TRUE box read from the PRIVILEGED observation key ``"oracle_bbox"`` (see :data:`ORACLE_KEY`).
  Each kept box has a class (:attr:`Lander.box_classes`): the detector's own where it names classes (a
  two-class network: ``level_1`` or ``tello``), the watched drone's airframe class for an oracle row
  (:attr:`LanderSpec.higher_classes`), else :data:`DEFAULT_CLASS`.

What a real pilot does when a sensor fails (the fault-safe deviations; the paper assumes healthy sensors):

* **Height validity**: a range reading at the sensor's limit (``>= RANGE_MAX - 1e-3``: no return) or not
  finite is invalid; the height estimate then continues from the last valid reading, integrated with
  the IMU's world vertical velocity. Take-off, cruise, :func:`~marl_land.policies.flight.resting` and the
  landing use the estimate (so a dropout during the climb does not read as "far too high, descend").
* **Camera health** (``camera_check``): a new frame is *unusable* when it is *blank* (featureless: the
  spread of its 20 x 20 px block means is under :data:`BLANK_SPREAD` grey levels, e.g. a black frame)
  or *stale*: the picture has not changed for :data:`STALE_TIME` although the policy commanded motion
  all along (a horizontal, yaw or climb stick of at least :data:`MOTION_STICK`: at 0.1 m/s the camera
  moves 5 cm in that time, which changes the picture); a frozen decoder. Once stale, identical frames
  stay stale until one that differs arrives. Identical frames otherwise are usable: the sim has no
  pixel noise by default, so a hovering drone watching a resting Level I sees identical frames. The
  test rests on the policy's own commands, not the IMU: a biased IMU velocity would make a hover look
  like motion. An unusable frame gives no PnP fix (no fix on a frozen picture of an old pose) and no
  detections. The avoiding landers hover while the camera is unusable and they have not decided
  (:class:`AvoidingLander`).
* **Perception faults** (fault injection by the runner, :attr:`Lander.perception_faults`): when set, an
  object with ``boxes(t, boxes, image_size) -> boxes`` and ``fix(t, fix) -> fix``
  (:class:`PerceptionFaults`), ``t`` being the policy's own :attr:`Lander.time`. ``boxes`` is applied to
  the kept detections of each usable new frame (YOLO or oracle; the list is then sorted by confidence,
  highest first) and ``fix`` to the localiser's result before it is used. It models detector and
  localiser faults (an outage, false positives, a lost PnP fix); the policy's logic never reads the
  fault schedule, it sees only what comes out.

Frames: world ENU (z up), metres, seconds, radians; body FLU; camera OpenCV (x right, y down,
z forward); boxes ``[x, y, w, h]`` with ``(x, y)`` the centre, image pixels.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from marl_land import assets
from marl_land.detection.yolo_config import CLASS_NAMES
from marl_land.geometry import pose, rpy_to_matrix, wrap_angle
from marl_land.perception.apriltag import TagDetector
from marl_land.perception.pnp import NO_FIX, Localizer, PoseFix
from marl_land.policies.base import Detection, Report
from marl_land.policies.flight import (
    RANGE_MAX,
    TOUCHDOWN_CONFIRM,
    TOUCHDOWN_HEIGHT,
    dead_reckon,
    inside_area,
    resting,
)

__all__ = [
    "ORACLE_KEY",
    "AvoidingLander",
    "AvoidingLanderParams",
    "PerceptionFaults",
    "RC_SPEED",
    "RC_YAW_RATE",
    "DetectFn",
    "Detection",
    "DetectingLanderParams",
    "Lander",
    "LanderParams",
    "LanderSpec",
    "State",
    "board_heading",
    "velocity_rc",
]

RC_SPEED = 1.0
"""Horizontal and vertical speed of a full ``rc`` stick, m/s (Tello SDK: 100 = 100 cm/s)."""
RC_YAW_RATE = math.radians(100.0)
"""Yaw rate of a full ``rc`` yaw stick, rad/s (Tello SDK: 100 = 100 deg/s, positive clockwise)."""
DETECTOR_THREADS = 1
"""Intra-op threads of the YOLO forward: an episode runs on one core (the runner's rule; several episodes
fly at once, one per core), as the learned policy runs torch."""

ORACLE_KEY = "oracle_bbox"
"""PRIVILEGED observation key for ``detector: oracle``: float32 (5,) ``[x, y, w, h, visible]``, Level I's
TRUE box in this drone's current image (pixels, centre form) and 1.0 if it is in view, else 0.0 (the
box is then ignored); (K, 5), one such row per higher-priority drone (highest first), for a drone that
waits for K > 1. Ground truth that a real drone never has: it exists to separate detector errors
from decision errors when evaluating a rule. The environment provides it only when built with
``oracle_bbox=True``."""

DetectFn = Callable[[np.ndarray], list[Detection]]
"""A detector: RGB uint8 image (H, W, 3) -> kept detections (after NMS)."""

DEFAULT_CLASS = CLASS_NAMES[0]
"""``"level_1"``: the class of a box whose detector names none (a one-class detector, an injected callable,
a fault's false positive, an oracle row of a drone with no detector class): Level I's, the class the paper
trained."""


@runtime_checkable
class ClassifyingDetector(Protocol):
    """A detector that also names each box's class (:class:`~marl_land.detection.detector.Detector`)."""

    @property
    def class_names(self) -> tuple[str, ...]: ...

    def detect_with_classes(self, image: np.ndarray) -> list[tuple[np.ndarray, float, int]]: ...


State = Literal["takeoff", "normal", "looking", "waiting", "moving", "landing", "landed"]

BLANK_SPREAD = 3.0
"""A new frame whose 20 x 20 px block means (grey: the mean over channels) span less than this many grey
levels is blank (featureless: a black frame; a lit scene spans tens of levels)."""
BLANK_BLOCK = 20
"""Block size of the blank check, px (block means average pixel noise out)."""
RECOVER_SPEED = 0.1
"""Speed at which a drone without a fix for ``fix_timeout`` backs away from the tag board, m/s."""
RECOVER_TIME = 4.0
"""How long it backs away before it hovers and waits for a fix, s (0.4 m at :data:`RECOVER_SPEED`)."""
MOTION_STICK = 0.1
"""A command with a horizontal or yaw stick, or a climb, of at least this (rc units: 10 cm/s, 10 deg/s)
moves the camera: a picture unchanged for :data:`STALE_TIME` under it is stale."""
STALE_TIME = 0.5
"""How long the picture must stay unchanged under commanded motion to be stale, s."""
HEIGHT_TOLERANCE = 0.05
"""How close to a commanded height a cruise with one arrives, m (the ToF's spread is about 1 cm)."""


class PerceptionFaults(Protocol):
    """Detector and localiser faults, injected by the runner (:attr:`Lander.perception_faults`)."""

    def boxes(self, t: float, boxes: list[Detection], image_size: tuple[int, int]) -> list[Detection]:
        """The kept detections that the faulty detector returns at policy time ``t`` (s)."""
        ...

    def fix(self, t: float, fix: PoseFix) -> PoseFix:
        """The PnP fix that the faulty localiser returns at policy time ``t`` (s)."""
        ...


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
    """Check each new frame's health (module docstring): a blank or stale frame gives no fix and no
    detections, and an avoiding lander that has not decided hovers on it. A deviation from the paper
    made for fault safety; off by default (a synthetic black test image would read as a blackout), on in
    the shipped Level II agents."""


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

    Args:
        velocity: ``(vx, vy, vz)`` set-point, world frame (ENU), m/s.
        yaw: the drone's current heading, rad (ENU, from the IMU).
        heading: heading to hold, rad (ENU).
        heading_gain: yaw rate per radian of heading error, 1/s.
    """
    vx, vy, vz = (float(v) for v in velocity)
    c, s = math.cos(yaw), math.sin(yaw)
    forward, left = c * vx + s * vy, -s * vx + c * vy  # world -> heading frame (FLU)
    # Tello yaw stick: positive turns clockwise, i.e. negative about ENU z.
    yaw_rate = heading_gain * wrap_angle(heading - yaw)
    rc = np.array([-left / RC_SPEED, forward / RC_SPEED, vz / RC_SPEED, -yaw_rate / RC_YAW_RATE])
    return np.clip(rc, -1.0, 1.0)


def _saturate(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v


class Lander:
    """Base of the Level II policies (see the module docstring); subclasses implement :meth:`_step`.

    Implements :class:`~marl_land.policies.base.Policy`. ``act`` senses (pose update, new-frame check),
    then ``_step`` picks the command for the current :attr:`state`.

    Args:
        spec: the static spec.
        params: flight (and, for detecting landers, detector) parameters.
        detector: a callable image -> ``[(box, confidence)]`` replacing the YOLO detector (tests,
            other detectors); by default :meth:`Detector.load` is called on first use.
    """

    privileged_keys: tuple[str, ...] = ()
    """Observation keys beyond the sensors' that this policy needs (the env must be built to add them)."""
    detects: bool = False
    """Whether it runs a drone detector (a :class:`DetectingLanderParams` policy, YOLO or oracle)."""

    def __init__(self, spec: LanderSpec, params: LanderParams, detector: DetectFn | None = None) -> None:
        self.spec = spec
        self.params = params
        self._detector = detector
        self.detects = isinstance(params, DetectingLanderParams)
        if isinstance(params, DetectingLanderParams) and params.detector == "oracle":
            self.privileged_keys = (ORACLE_KEY,)
        self.tag_detector = TagDetector(backend=params.tag_backend)
        min_tags = min(params.min_tags, len(spec.tag_map))
        self.localizer = Localizer(spec.K, spec.dist, spec.T_body_camera, spec.tag_map, min_tags=min_tags)
        self.heading = board_heading(spec.tag_map)
        self._hold_ticks = max(1, round(params.command_hold / spec.control_dt))
        self._delay_ticks = round(params.takeoff_delay / spec.control_dt)
        self.perception_faults: PerceptionFaults | None = None
        """Detector and localiser faults (module docstring): set by the runner, kept across resets."""
        self.debug: dict[str, Any] = {}
        self.reset()

    # ---------------------------------------------------------------------------------------- protocol
    def reset(self, seed: int | None = None) -> None:
        """Back on the ground at home with no fix, no detections and no decision (no randomness)."""
        self.state: State = "takeoff"
        self.tick = 0
        self.position = np.array(self.spec.home, dtype=float)  # fused estimate, world frame, m
        self.velocity = np.zeros(3)  # world frame, m/s (IMU)
        self.rotation = np.eye(3)  # body -> world (IMU attitude, heading corrected by PnP)
        self.yaw = 0.0  # heading estimate: the IMU's plus yaw_offset, rad ENU
        self.yaw_offset = 0.0  # PnP's heading minus the IMU's, filtered (heading_fix_gain), rad
        self._imu_attitude = np.zeros(3)  # the IMU's latest roll, pitch, yaw, rad
        self.height = 0.0  # height estimate: the range sensor's, or dead-reckoned while it is invalid, m
        self.height_ok = True  # whether the latest range reading was valid
        self.fix: PoseFix = NO_FIX
        self.fixes = 0
        self.last_fix_time: float | None = None
        self._ground_z_sum, self._ground_fixes = 0.0, 0
        self.boxes: list[Detection] = []
        self._detected = False  # whether detect() ran on a frame this tick (Report.detected)
        self._frame_pending = False  # a new frame went by without detection (AvoidingLander)
        self.box_classes: list[str] = []
        """The class of each of :attr:`boxes` (aligned; :data:`DEFAULT_CLASS` where none is known)."""
        self.low_boxes: list[tuple[np.ndarray, float, str]] = []
        """``(box, confidence, class)`` the detector kept below ``conf_threshold``, down to
        :meth:`_low_confidence` (none unless a rule asks for them). They are no detection of the paper's:
        they start no wait; a rule may use them to follow a drone it already tracks."""
        self.decision_time: float | None = None
        self._last_stamp: float | None = None
        self._held: np.ndarray | None = None
        self._hold_until = 0
        self._down_for = 0.0
        # Camera health (module docstring): the latest new frame's verdict, the last distinct picture and
        # when it arrived, and since when motion has been commanded without a break (None: not now).
        self.camera_ok = True
        self.camera_fault: str | None = None  # None, "blank" or "stale"
        self._last_image: np.ndarray | None = None
        self._distinct_at = 0.0
        self._motion_since: float | None = None
        self.debug = {"state": self.state}
        self.report = Report(self.state)

    @property
    def time(self) -> float:
        """Time of the current observation since :meth:`reset`, s."""
        return self.tick * self.spec.control_dt

    @property
    def vantage(self) -> tuple[float, float]:
        """The take-off point's x, y (world, m), which the take-off climbs above, facing the board: Level I's
        pad and approach are in view from there. An avoiding lander that reached its zone without a sighting
        looks from it; the learned decision (``action: decision``) hovers there until it commits."""
        return float(self.spec.home[0]), float(self.spec.home[1])

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        new_frame = self._sense(observation)
        rc = self._step(observation, new_frame)
        return self._finish_tick(rc)

    def _finish_tick(self, rc: np.ndarray) -> np.ndarray:
        """Refresh :attr:`debug`, advance the tick and return ``rc`` clipped, as float32."""
        self.debug = {
            "state": self.state,
            "position_estimate": self.position.round(3).tolist(),
            "yaw": round(self.yaw, 4),
            "fix_age": None if self.last_fix_time is None else round(self.time - self.last_fix_time, 3),
            "boxes": [(b.round(1).tolist(), round(c, 3)) for b, c in self.boxes],
            "decision_time": self.decision_time,
            "camera_ok": self.camera_ok,
            "camera_fault": self.camera_fault,
            "height_ok": self.height_ok,
            **self._debug_extra(),
        }
        self.report = Report(
            self.state,
            tuple(self.boxes),
            self.decision_time,
            *self._report_extra(),
            camera_ok=self.camera_ok,
            detected=self._detected,
        )
        self._detected = False
        rc = np.clip(rc, -1.0, 1.0).astype(np.float32)
        moving = max(abs(float(rc[0])), abs(float(rc[1])), abs(float(rc[3])), float(rc[2])) >= MOTION_STICK
        if not moving:
            self._motion_since = None
        elif self._motion_since is None:
            self._motion_since = self.time
        self.tick += 1
        return rc

    def _report_extra(self) -> tuple[float | None, float | None]:
        """``(f_px, sigma_px)`` of :class:`~marl_land.policies.base.Report` (the paper's rule has them)."""
        return None, None

    # ------------------------------------------------------------------------------------------ hooks
    def _step(self, observation: Mapping[str, np.ndarray], new_frame: bool) -> np.ndarray:
        """The ``rc`` command for this tick (may change :attr:`state`)."""
        raise NotImplementedError

    def _debug_extra(self) -> dict[str, Any]:
        return {}

    # ---------------------------------------------------------------------------------------- sensing
    def _sense(self, observation: Mapping[str, np.ndarray]) -> bool:
        """Dead-reckon, then re-fix from the board tags if the frame is new. Returns whether it is."""
        imu = np.asarray(observation["imu"], dtype=float)
        self._imu_attitude = imu[3:6].copy()
        self._set_attitude()
        self.velocity = self.rotation @ imu[0:3]
        reading = float(observation["height"][0])
        self.height_ok = math.isfinite(reading) and reading < RANGE_MAX - 1e-3
        if self.height_ok:
            self.height = reading
        elif self.tick > 0:  # no return: continue from the last valid reading with the IMU's vertical speed
            self.height = max(0.0, self.height + float(self.velocity[2]) * self.spec.control_dt)
        if self.tick > 0:  # the velocity now stands for the last control period's
            dead_reckon(self.position, self.velocity, self.spec.control_dt)
        new_frame = self._refix(observation)
        # Height from the range sensor over the lab's flat floor: PnP's z degrades by up to ~0.14 m when
        # Level I hides some of the tags, the sensor does not. The offset from the sensor's zero (the
        # airframe's bottom) to the body origin is PnP's, averaged on the ground before take-off.
        offset = self._ground_z_sum / self._ground_fixes if self._ground_fixes else 0.0
        self.position[2] = self.height + offset
        return new_frame

    def _refix(self, observation: Mapping[str, np.ndarray]) -> bool:
        """A PnP fix from the board tags if the frame is new (blended into x, y). Returns whether it is."""
        stamp = float(observation["image_stamp"][0])
        if stamp == self._last_stamp:
            return False
        self._last_stamp = stamp
        image = observation["image"]
        if self.params.camera_check:
            self._check_camera(image)
            if not self.camera_ok:
                return True  # no fix from a blank or frozen picture
        tags = self.tag_detector.detect(image[:, :, 0] if image.shape[2] == 1 else image)
        fix = self.localizer.locate(tags, prior=self.fix if self.fix.ok else None)
        if self.perception_faults is not None:
            fix = self.perception_faults.fix(self.time, fix)
        if fix.ok:
            self.fix = fix
            self._blend_fix(np.asarray(fix.position, dtype=float), fix.yaw)
        return True

    def _set_attitude(self) -> None:
        """:attr:`yaw` and :attr:`rotation` from the IMU's attitude and the heading correction."""
        roll, pitch, yaw = (float(v) for v in self._imu_attitude)
        self.yaw = wrap_angle(yaw + self.yaw_offset)
        self.rotation = rpy_to_matrix(np.array([roll, pitch, self.yaw]))

    def _blend_fix(self, position: np.ndarray, yaw: float) -> None:
        """Blend a PnP fix (body position, world frame, m; yaw, rad ENU) into the estimate: ``fix_gain``
        into x, y, ``heading_fix_gain`` into the heading (the first fix is taken as is); on the ground
        before take-off its z sets the range sensor's offset."""
        first = self.fixes == 0
        gain = 1.0 if first else self.params.fix_gain
        self.position[:2] += gain * (position[:2] - self.position[:2])
        heading_gain = self.params.heading_fix_gain
        if heading_gain > 0.0 and math.isfinite(yaw):
            self.yaw_offset = wrap_angle(
                self.yaw_offset + (1.0 if first else heading_gain) * wrap_angle(yaw - self.yaw)
            )
            self._set_attitude()
        self.fixes += 1
        self.last_fix_time = self.time
        if self.state == "takeoff" and self.height < TOUCHDOWN_HEIGHT:
            self._ground_z_sum += float(position[2]) - self.height
            self._ground_fixes += 1

    def _check_camera(self, image: np.ndarray) -> None:
        """Set :attr:`camera_ok` / :attr:`camera_fault` for a new frame (module docstring)."""
        same = self._last_image is not None and np.array_equal(image, self._last_image)
        if not same:
            self._last_image = image.copy()
            self._distinct_at = self.time
            b = BLANK_BLOCK
            h, w = image.shape[0] // b * b, image.shape[1] // b * b
            blocks = image[:h, :w].reshape(h // b, b, w // b, b, -1).mean(axis=(1, 3, 4))
            blank = float(blocks.max() - blocks.min()) < BLANK_SPREAD
            self.camera_fault = "blank" if blank else None
        elif (
            self.camera_fault is None
            and self._motion_since is not None
            and self._motion_since <= self._distinct_at
            and self.time - self._distinct_at >= STALE_TIME
        ):
            self.camera_fault = "stale"  # unchanged under commanded motion; until a frame that differs
        self.camera_ok = self.camera_fault is None

    @property
    def T_world_camera(self) -> np.ndarray:
        """Camera pose from the fused position and the IMU attitude, 4x4 (world <- OpenCV camera)."""
        return pose(self.rotation, self.position) @ self.spec.T_body_camera

    def pixel_rays(self, pixels: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
        """Back-projection of image points through the calibrated ``K`` / ``dist`` and the drone's own pose.

        Args:
            pixels: ``(n, 2)`` image points ``(u, v)``, px.

        Returns:
            ``(camera centre (3,), unit directions (n, 3))``, world frame (m).
        """
        pix = np.asarray(pixels, dtype=float).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pix, self.spec.K, self.spec.dist).reshape(-1, 2)
        T = self.T_world_camera
        rays = (T[:3, :3] @ np.column_stack([norm, np.ones(len(norm))]).T).T
        return T[:3, 3], rays / np.linalg.norm(rays, axis=1, keepdims=True)

    # ---------------------------------------------------------------------------------------- detection
    def detect(self, observation: Mapping[str, np.ndarray], new_frame: bool) -> list[Detection]:
        """Level I's kept detections in the current frame (computed once per new frame, then reused).

        With ``detector: yolo`` the detector runs on the image (NMS inside it); with ``detector: oracle``
        the PRIVILEGED :data:`ORACLE_KEY` is read instead: one detection of confidence 1.0 for each drone
        of higher priority in view (highest priority first), none otherwise.

        Raises:
            ValueError: ``detector: oracle`` and the observation has no ``oracle_bbox``.
        """
        if not new_frame:
            return self.boxes
        params = self.params
        assert isinstance(params, DetectingLanderParams)
        self._detected = True
        if not self.camera_ok:
            self.boxes, self.box_classes, self.low_boxes = [], [], []  # a blank or frozen picture
            return self.boxes
        found: list[tuple[np.ndarray, float, str]]
        if params.detector == "oracle":
            if ORACLE_KEY not in observation:
                raise ValueError(
                    f"detector: oracle needs the env built with oracle_bbox=True (the observation has no "
                    f"{ORACLE_KEY!r} key; it has {sorted(observation)})"
                )
            o = np.asarray(observation[ORACLE_KEY], dtype=float)
            if o.shape[-1:] != (5,) or o.ndim > 2:
                raise ValueError(f"{ORACLE_KEY} must be [x, y, w, h, visible] rows, got shape {o.shape}")
            classes = self.spec.higher_classes
            found = [
                (row[:4].astype(np.float32), 1.0, classes[i] if i < len(classes) else DEFAULT_CLASS)
                for i, row in enumerate(o.reshape(-1, 5))
                if row[4] > 0.5
            ]
        else:
            image = observation["image"]
            if image.shape[2] == 1:  # the detector was trained on RGB
                image = np.repeat(image, 3, axis=2)
            detector = self._load_detector()
            if isinstance(detector, ClassifyingDetector):
                names = detector.class_names
                found = [(b, c, names[k]) for b, c, k in detector.detect_with_classes(image)]
            else:
                found = [(b, c, DEFAULT_CLASS) for b, c in detector(image)]
        # Highest confidence first: the rules use the best box when NMS keeps several.
        found = _by_confidence(found)
        if self.perception_faults is not None:
            # A fault returns boxes, not classes: a box it kept keeps its class; one it made up, the default.
            size = self.spec.image_size
            kept = self.perception_faults.boxes(self.time, [(b, c) for b, c, _ in found], size)
            found = _by_confidence([(b, c, _class_of(b, found)) for b, c in kept])
        if self._low_confidence() is not None:
            # The NMS ran at the lower threshold; what it kept above conf_threshold is exactly what it
            # keeps at conf_threshold (greedy NMS in score order: lower boxes suppress none above them).
            self.low_boxes = [f for f in found if f[1] < params.conf_threshold]
            found = [f for f in found if f[1] >= params.conf_threshold]
        self.boxes = [(b, c) for b, c, _ in found]
        self.box_classes = [k for _, _, k in found]
        return self.boxes

    def _load_detector(self) -> DetectFn | ClassifyingDetector:
        if self._detector is None:
            from marl_land.detection import Detector  # torch: imported only when a detector is needed
            from marl_land.detection.detector import shipped_weights

            params = self.params
            assert isinstance(params, DetectingLanderParams)
            path: Path | None = None  # the shipped one-class network (Detector.load's default)
            if params.weights is not None:
                path = Path(params.weights).expanduser()
                if not path.is_absolute():
                    path = assets.data_dir("agents") / path
            elif any(c != DEFAULT_CLASS for c in self.spec.higher_classes):
                path = shipped_weights(self.spec.higher_classes)  # it waits for a Tello: two classes
            low = self._low_confidence()
            self._detector = Detector.load(
                path,
                backend=params.detector_backend,
                threads=DETECTOR_THREADS,
                conf_threshold=params.conf_threshold if low is None else min(low, params.conf_threshold),
                iou_threshold=params.iou_threshold,
            )
        return self._detector

    def _low_confidence(self) -> float | None:
        """The confidence down to which the rule wants boxes below ``conf_threshold`` as
        :attr:`low_boxes` (None: none, the paper's NMS alone). An injected detector is not told; its
        boxes under ``conf_threshold`` become :attr:`low_boxes` too."""
        return None

    @property
    def detector_backend(self) -> str | None:
        """Runtime of the YOLO detector once loaded (``"torch"`` / ``"onnx"``); None before the first
        detection, with ``detector: oracle``, or for an injected detector that does not say."""
        backend = getattr(self._detector, "backend", None)
        return backend if isinstance(backend, str) else None

    # ------------------------------------------------------------------------------------------ flying
    def _takeoff(self) -> np.ndarray:
        """Wait ``takeoff_delay`` on the ground, then climb to ``cruise_height``; then state ``normal``."""
        p = self.params
        if self.tick < self._delay_ticks:
            return np.zeros(4)
        err = p.cruise_height - self.height
        if abs(err) < 0.03 and abs(self.velocity[2]) < 0.1:
            self.state = "normal"
            self._release_hold()
            return np.zeros(4)
        # Slow down near the top: with the stick centred the firmware holds where it comes to rest.
        vz = float(np.clip(2.0 * err, -p.climb_speed, p.climb_speed))
        if self.height < 0.05:
            vz = max(vz, p.climb_speed)  # above the firmware's take-off threshold until airborne
        return np.array([0.0, 0.0, vz / RC_SPEED, 0.0])

    def _cruise(self, target: Sequence[float], height: float | None = None) -> np.ndarray | None:
        """The held velocity command towards ``target`` (x, y), or None once within arrive_tolerance.

        With ``height`` (m, height sensor) it also climbs or descends there, at ``cruise_gain`` per metre
        like the horizontal error, and arrives only within ``HEIGHT_TOLERANCE`` of it too; without, it
        holds its height. A new command is computed only when the last one has been held for
        ``command_hold``; arrival is checked then too. Without a fix for ``fix_timeout`` it backs away
        from the board, then hovers.
        """
        p = self.params
        if p.fix_timeout is not None and self.last_fix_time is not None:
            lost_for = self.time - self.last_fix_time - p.fix_timeout
            if lost_for > 0.0:
                # Lost: not on a drifting estimate. Back away from the board (it then shows more tags),
                # then hover until a fix returns.
                self._release_hold()
                if lost_for > RECOVER_TIME:
                    return np.zeros(4)
                back = (-RECOVER_SPEED * math.cos(self.heading), -RECOVER_SPEED * math.sin(self.heading), 0.0)
                return velocity_rc(back, self.yaw, self.heading, p.heading_gain)
        if self._held is not None and self.tick < self._hold_until:
            return self._held
        err = self._inside_area(target) - self.position[:2]
        climb = 0.0 if height is None else height - self.height
        if float(np.linalg.norm(err)) < p.arrive_tolerance and abs(climb) < HEIGHT_TOLERANCE:
            self._release_hold()
            return None
        v = _saturate(p.cruise_gain * err, p.cruise_speed)
        vz = float(np.clip(p.cruise_gain * climb, -p.climb_speed, p.climb_speed))
        self._held = velocity_rc((v[0], v[1], vz), self.yaw, self.heading, p.heading_gain)
        self._hold_until = self.tick + self._hold_ticks
        return self._held

    def _release_hold(self) -> None:
        """Forget the held command: the next :meth:`_cruise` computes a new one at once."""
        self._held = None

    def _land(self) -> np.ndarray:
        """Descend with the horizontal sticks centred until touch-down is confirmed (state ``landed``)."""
        dt = self.spec.control_dt
        # Keep pushing down on contact: the firmware cuts the motors only while asked to descend.
        self._down_for = self._down_for + dt if resting(self.height, self.velocity[2]) else 0.0
        if self._down_for >= TOUCHDOWN_CONFIRM:
            self.state = "landed"
            return np.zeros(4)
        return np.array([0.0, 0.0, -self.params.land_speed / RC_SPEED, 0.0])

    def _inside_area(self, xy: Sequence[float]) -> np.ndarray:
        """``xy`` moved to the nearest point of the flight area (``flight.inside_area``)."""
        return inside_area(xy, self.spec.flight_area)


class AvoidingLander(Lander):
    """A Level II lander that waits for Level I: the state machine the paper's rule and its successors share.

    ``takeoff -> normal --(a kept detection)--> waiting --(Level I judged landed)--> moving -> landing ->
    landed``. Reaching the zone without ever having detected a drone of higher priority, it flies back to
    the vantage point (:attr:`vantage`: the take-off point's x, y at cruise height, facing the board) and
    hovers there (``normal -> looking``) until a detection switches it to waiting; with
    ``require_sighting: false`` (the paper's published rule) it lands instead (``normal -> landing``).
    While no decision is made (normal, looking, waiting, and a landing begun without one) :meth:`detect`
    runs on each new frame the rule needs (:meth:`_detection_due`: every one, but for the paper's rule
    while it waits) and a detection outside waiting switches to it, sending ``rc`` zeros at once
    (hover). In waiting the command is :meth:`_waiting_command`: exactly zero every control period (a
    subclass may move to see better). After the decision the detector is no longer run. While the camera
    is unusable (``camera_check``: a blank or frozen frame) a drone that has not decided hovers (``rc``
    zeros: a held command is dropped, an undecided descent stops) and waiting keeps waiting; after the
    decision it goes on, dead-reckoning. Subclasses say what a detection means (:meth:`_perceive`) and
    when Level I has landed (:meth:`_level1_landed`).
    """

    params: AvoidingLanderParams

    def _step(self, observation: Mapping[str, np.ndarray], new_frame: bool) -> np.ndarray:
        undecided = self.decision_time is None and self.state in ("normal", "looking", "waiting", "landing")
        if undecided:
            if self._detection_due():
                # The latest frame, if one went by undetected, is detected now (it is the image at hand).
                fresh = new_frame or self._frame_pending
                self._frame_pending = False
                self._perceive(self.detect(observation, fresh), fresh)
            elif new_frame:
                self._frame_pending = True
        else:
            self.boxes, self.box_classes, self.low_boxes = [], [], []
        if self.state == "takeoff":
            return self._takeoff()
        if undecided and self.state != "waiting" and self.boxes:
            self.state = "waiting"  # the paper's State 1: 0 cm/s at once
            self._release_hold()
            self._start_waiting()
            return np.zeros(4)
        if self.state == "waiting":
            if not self._level1_landed():
                return self._waiting_command()
            self.state = "moving"  # the paper's State 2
            self.decision_time = self.time
        if self.decision_time is None and not self.camera_ok:
            self._release_hold()  # blind before the decision: hover where it is
            return np.zeros(4)
        if self.state in ("normal", "moving"):
            rc = self._cruise(self.spec.zone, self._transit_height())
            if rc is not None:
                return rc
            # In normal flight no drone above was ever detected (a detection switches to waiting for good).
            self.state = "looking" if self.state == "normal" and self.params.require_sighting else "landing"
        if self.state == "looking":
            rc = self._cruise(self.vantage)
            return np.zeros(4) if rc is None else rc  # hover at the vantage point, looking
        if self.state == "landing":
            return self._land()
        return np.zeros(4)  # landed

    def _detection_due(self) -> bool:
        """Whether the rule needs this tick's detections (True: every new frame is detected). A rule that
        reads the detector only at some ticks says so, and the frames in between are not detected (the
        paper's rule while it waits: its samples; a YOLO forward is most of a waiting tick's cost)."""
        return True

    def _perceive(self, boxes: list[Detection], new_frame: bool) -> None:
        """Digest this tick's detections (``new_frame``: they are from a frame not seen before)."""

    def _start_waiting(self) -> None:
        """Called on the switch to waiting (after :meth:`_perceive` of the detection that caused it)."""

    def _level1_landed(self) -> bool:
        """While waiting, once per control period: has Level I landed?"""
        raise NotImplementedError

    def _waiting_command(self) -> np.ndarray:
        """The command while waiting and undecided: zero (the paper's State 1, 0 cm/s)."""
        return np.zeros(4)

    def _transit_height(self) -> float | None:
        """The height to fly to the zone at (m; None: hold the height it has, the take-off's
        ``cruise_height``). A rule that left that height while it waited says so."""
        return None


def _by_confidence(found: Sequence[tuple[Any, float, str]]) -> list[tuple[np.ndarray, float, str]]:
    """Detections with their classes as float32 boxes, highest confidence first (a stable sort)."""
    return sorted(((np.asarray(b, dtype=np.float32), float(c), k) for b, c, k in found), key=lambda d: -d[1])


def _class_of(box: Any, found: Sequence[tuple[np.ndarray, float, str]]) -> str:
    """The class of the detection in ``found`` whose box is ``box``; :data:`DEFAULT_CLASS` for a new box."""
    return next((k for b, _, k in found if np.array_equal(b, box)), DEFAULT_CLASS)
