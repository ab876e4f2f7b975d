"""What the Level II landers share: a :class:`Lander` assembled from parts, and the paper's wait.

Level II (the Tello) knows, before the flight, only its :class:`LanderSpec`: calibrated intrinsics, the
camera mount, the board tags' world corners, its take-off point, its landing zone and Level I's pad. At
run time it sees its observation (:mod:`marl_land.envs.sensors`: front-camera ``"image"`` with its
``"image_stamp"``, ``"imu"``, ``"height"``; with ``detector: oracle`` also the PRIVILEGED
``"oracle_bbox"``, :data:`ORACLE_KEY`). Its action is the Tello ``rc`` command ``[lr, fb, ud, yaw]`` in
[-1, 1] (1.0 = 100 cm/s, 100 deg/s; :mod:`marl_land.policies.flight`).

A :class:`Lander` is assembled from four parts, each in its own module, which a rule uses and never
re-implements:

==========================================================  ===============================================
:class:`~marl_land.policies.pose_estimator.PoseEstimator`   self-localisation (the paper's Section II-A):
                                                            PnP fixes from the board tags blended into IMU
                                                            dead reckoning, the range sensor's height and
                                                            its validity
:class:`~marl_land.policies.camera_health.CameraHealth`     whether a new frame can be used (blank or
                                                            frozen pictures, ``camera_check``)
:class:`~marl_land.policies.drone_watcher.DroneWatcher`     the drones above in the front image: the
                                                            YOLOv4-tiny detector with the paper's NMS, or
                                                            oracle boxes; their classes
:class:`~marl_land.policies.pilot.Pilot`                    take-off, a cruise to a point with the paper's
                                                            command hold and heading hold, the landing
==========================================================  ===============================================

:meth:`Lander.act` senses (the pose's update, the new-frame check, a PnP fix on a usable frame), then the
rule's :meth:`Lander._step` picks the command for the current :attr:`Lander.state`. A rule holds only its
state machine. :class:`AvoidingLander` is the paper's: hover on the first detection of Level I (State 1,
*waiting*), move to the zone once the rule's ``_level1_landed`` says Level I has landed
(State 2, *moving*), then land; it hovers while the camera is unusable and it has not decided. The emulated
training env (:mod:`marl_land.baseline.emulated`) builds the same landers with truth-based parts
(:class:`Parts`).

**Perception faults** (fault injection by the runner, :attr:`Lander.perception_faults`): when set, an object
with ``boxes(t, boxes, image_size) -> boxes`` and ``fix(t, fix) -> fix`` (:class:`PerceptionFaults`), ``t``
being the policy's own :attr:`Lander.time`. ``boxes`` is applied to the kept detections of each usable new
frame and ``fix`` to the localiser's result before it is used. The policy's logic never reads the fault
schedule; it sees only what comes out.

Frames: world ENU (z up), metres, seconds, radians; body FLU; camera OpenCV (x right, y down,
z forward); boxes ``[x, y, w, h]`` with ``(x, y)`` the centre, image pixels.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from marl_land.geometry import Vector
from marl_land.policies.base import Detection, PerceptionFaults, Report
from marl_land.policies.camera_health import BLANK_BLOCK, BLANK_SPREAD, MOTION_STICK, STALE_TIME, CameraHealth
from marl_land.policies.drone_watcher import (
    DEFAULT_CLASS,
    ORACLE_KEY,
    ClassifyingDetector,
    DetectFn,
    DroneWatcher,
)
from marl_land.policies.flight import (
    HEIGHT_TOLERANCE,
    RC_SPEED,
    RC_YAW_RATE,
    RECOVER_SPEED,
    RECOVER_TIME,
    board_heading,
    velocity_rc,
)
from marl_land.policies.lander_spec import (
    AvoidingLanderParams,
    DetectingLanderParams,
    LanderParams,
    LanderSpec,
)
from marl_land.policies.pilot import Pilot
from marl_land.policies.pose_estimator import PoseEstimator

__all__ = [
    "BLANK_BLOCK",
    "BLANK_SPREAD",
    "DEFAULT_CLASS",
    "HEIGHT_TOLERANCE",
    "MOTION_STICK",
    "ORACLE_KEY",
    "RC_SPEED",
    "RC_YAW_RATE",
    "RECOVER_SPEED",
    "RECOVER_TIME",
    "STALE_TIME",
    "AvoidingLander",
    "AvoidingLanderParams",
    "ClassifyingDetector",
    "DetectFn",
    "DetectingLanderParams",
    "Detection",
    "Lander",
    "LanderParams",
    "LanderSpec",
    "Parts",
    "PerceptionFaults",
    "State",
    "board_heading",
    "velocity_rc",
]

State = Literal["takeoff", "normal", "looking", "waiting", "moving", "landing", "landed"]


@dataclass(frozen=True)
class Parts:
    """Parts a lander uses instead of building its own (each made with the lander's spec and params): the
    emulated training env's truth-based perception (:mod:`marl_land.baseline.emulated`), tests. None: the
    lander's own."""

    pose: PoseEstimator | None = None
    camera: CameraHealth | None = None
    watcher: DroneWatcher | None = None


class Lander:
    """Base of the Level II policies (module docstring), assembled from parts; subclasses implement
    :meth:`_step`. Implements :class:`~marl_land.policies.base.Policy`.

    ``act`` senses (:attr:`pose`'s update, the new-frame check with :attr:`camera`'s verdict and a PnP
    fix), then ``_step`` picks the command for the current :attr:`state`, flying with :attr:`pilot` and
    seeing the drones above with :attr:`watcher`.

    :param spec: the static spec.
    :param params: flight (and, for detecting landers, detector) parameters.
    :param detector: a callable image -> ``[(box, confidence)]`` replacing the YOLO detector (tests, other
        detectors); by default the shipped detector is loaded on first use.
    :param parts: parts to use instead of its own (:class:`Parts`).
    """

    privileged_keys: tuple[str, ...] = ()
    """Observation keys beyond the sensors' that this policy needs (the env must be built to add them)."""
    detects: bool = False
    """Whether it runs a drone detector (a :class:`DetectingLanderParams` policy, YOLO or oracle)."""

    def __init__(
        self,
        spec: LanderSpec,
        params: LanderParams,
        detector: DetectFn | None = None,
        parts: Parts | None = None,
    ) -> None:
        self.spec = spec
        self.params = params
        self.detects = isinstance(params, DetectingLanderParams)
        if isinstance(params, DetectingLanderParams) and params.detector == "oracle":
            self.privileged_keys = (ORACLE_KEY,)
        parts = parts or Parts()
        self.pose = parts.pose or PoseEstimator(spec, params)
        """Self-localisation: PnP fixes, dead reckoning, the height and its validity."""
        self.camera = parts.camera or CameraHealth()
        """Whether the latest new frame can be used (``camera_check``)."""
        self.heading = board_heading(spec.tag_map)
        """The heading that faces the board, which every flight holds, rad ENU."""
        self.pilot = Pilot(spec, params, self.pose, self.heading)
        """Take-off, cruise with the command hold, landing."""
        self.watcher: DroneWatcher | None = parts.watcher
        """The detector and the boxes of the drones above (detecting landers)."""
        if self.watcher is None and isinstance(params, DetectingLanderParams):
            self.watcher = DroneWatcher(spec, params, detector, self._low_confidence())
        self.perception_faults: PerceptionFaults | None = None
        """Detector and localiser faults (module docstring): set by the runner, kept across resets."""
        self.debug: dict[str, Any] = {}
        self.reset()

    # ---------------------------------------------------------------------------------------- protocol
    def reset(self, seed: int | None = None) -> None:
        """Back on the ground at home with no fix, no detections and no decision (no randomness)."""
        self.state: State = "takeoff"
        self.tick = 0
        self.pose.reset()
        self.camera.reset()
        self.pilot.reset()
        if self.watcher is not None:
            self.watcher.reset()
        self._detected = False  # whether detect() ran on a frame this tick (Report.detected)
        self._frame_pending = False  # a new frame went by without detection (AvoidingLander)
        self.decision_time: float | None = None
        self._last_stamp: float | None = None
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

    @property
    def boxes(self) -> list[Detection]:
        """The kept detections of the last detected frame, highest confidence first (none: no detector)."""
        return [] if self.watcher is None else self.watcher.boxes

    @property
    def detector_backend(self) -> str | None:
        """Runtime of the YOLO detector once loaded (``"torch"`` / ``"onnx"``), else None."""
        return None if self.watcher is None else self.watcher.backend

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        new_frame = self._sense(observation)
        rc = self._step(observation, new_frame)
        return self._finish_tick(rc)

    def _finish_tick(self, rc: np.ndarray) -> np.ndarray:
        """Refresh :attr:`debug` and :attr:`report`, advance the tick and return ``rc`` clipped, float32."""
        est = self.pose
        self.debug = {
            "state": self.state,
            "position_estimate": est.position.round(3).tolist(),
            "yaw": round(est.yaw, 4),
            "fix_age": None if est.last_fix_time is None else round(self.time - est.last_fix_time, 3),
            "boxes": [(b.round(1).tolist(), round(c, 3)) for b, c in self.boxes],
            "decision_time": self.decision_time,
            "camera_ok": self.camera.ok,
            "camera_fault": self.camera.fault,
            "height_ok": est.height_ok,
            **self._debug_extra(),
        }
        self.report = Report(
            self.state,
            tuple(self.boxes),
            self.decision_time,
            *self._report_extra(),
            camera_ok=self.camera.ok,
            detected=self._detected,
        )
        self._detected = False
        rc = np.clip(rc, -1.0, 1.0).astype(np.float32)
        self.camera.commanded(rc, self.time)
        self.tick += 1
        return rc

    # ------------------------------------------------------------------------------------------ hooks
    def _step(self, observation: Mapping[str, np.ndarray], new_frame: bool) -> np.ndarray:
        """The ``rc`` command for this tick (may change :attr:`state`)."""
        raise NotImplementedError

    def _report_extra(self) -> tuple[float | None, float | None]:
        """``(f_px, sigma_px)`` of :class:`~marl_land.policies.base.Report` (the paper's rule has them)."""
        return None, None

    def _debug_extra(self) -> dict[str, Any]:
        return {}

    def _low_confidence(self) -> float | None:
        """The confidence down to which the rule wants boxes below ``conf_threshold`` as the watcher's
        ``low_boxes`` (None: none, the paper's NMS alone); asked once, when the watcher is made."""
        return None

    # ---------------------------------------------------------------------------------------- sensing
    def _sense(self, observation: Mapping[str, np.ndarray]) -> bool:
        """Dead-reckon, then re-fix from the board tags if the frame is new. Returns whether it is."""
        self.pose.propagate(observation, first=self.tick == 0)
        new_frame = self._refix(observation)
        self.pose.settle()
        return new_frame

    def _refix(self, observation: Mapping[str, np.ndarray]) -> bool:
        """A PnP fix from the board tags if the frame is new and usable. Returns whether it is new."""
        stamp = float(observation["image_stamp"][0])
        if stamp == self._last_stamp:
            return False
        self._last_stamp = stamp
        image = observation["image"]
        if self.params.camera_check and not self.camera.check(image, self.time):
            return True  # no fix from a blank or frozen picture
        self.pose.locate(image, self.time, self.state == "takeoff", self.perception_faults)
        return True

    def detect(self, observation: Mapping[str, np.ndarray], new_frame: bool) -> list[Detection]:
        """The kept detections in the current frame (:class:`~marl_land.policies.drone_watcher.DroneWatcher`;
        computed once per new frame, then reused; none from an unusable frame).

        Raises:
            ValueError: ``detector: oracle`` and the observation has no ``oracle_bbox``.
        """
        if not new_frame:
            return self.boxes
        assert self.watcher is not None, "detect() on a lander without a detector"
        self._detected = True
        if not self.camera.ok:
            return self.watcher.clear()  # a blank or frozen picture
        return self.watcher.detect(observation, self.time, self.perception_faults)

    # ------------------------------------------------------------------------------------------ flying
    def _takeoff(self) -> np.ndarray:
        """:meth:`Pilot.takeoff`; then state ``normal``."""
        rc, done = self.pilot.takeoff(self.tick)
        if done:
            self.state = "normal"
        return rc

    def _cruise(self, target: Vector, height: float | None = None) -> np.ndarray | None:
        """:meth:`Pilot.cruise` towards ``target`` (x, y, m) at this tick; None once there."""
        return self.pilot.cruise(target, self.tick, self.time, height)

    def _land(self) -> np.ndarray:
        """:meth:`Pilot.land`; state ``landed`` once touch-down is confirmed."""
        rc, landed = self.pilot.land()
        if landed:
            self.state = "landed"
        return rc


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
    watcher: DroneWatcher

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
        elif self.watcher is not None:
            self.watcher.clear()
        if self.state == "takeoff":
            return self._takeoff()
        if undecided and self.state != "waiting" and self.boxes:
            self.state = "waiting"  # the paper's State 1: 0 cm/s at once
            self.pilot.release_hold()
            self._start_waiting()
            return np.zeros(4)
        if self.state == "waiting":
            if not self._level1_landed():
                return self._waiting_command()
            self.state = "moving"  # the paper's State 2
            self.decision_time = self.time
        if self.decision_time is None and not self.camera.ok:
            self.pilot.release_hold()  # blind before the decision: hover where it is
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
