"""Level II with a 3D track of Level I: it moves on only once Level I rests on its pad.

The paper's future work ("validate the prediction of object movement ... compensate the bounding boxes
that contain low confidence scores"). The state machine is the paper's
(:class:`~marl_land.policies.lander.AvoidingLander`: hover on the first detection, move on when Level I
is judged landed); what changes is the judgement. Instead of a jump of the box centre, each box becomes a
3D position of Level I, filtered over time, and "landed" means *at rest on the pad*:

1. **Gating** of the boxes: narrower than ``min_box_px`` or lower than ``min_box_height_px`` they are
   not measured, and below ``min_confidence`` they only continue a track (down to
   ``continue_confidence``; any kept detection still starts the wait: hovering on a doubtful box is
   the safe side); one cut by the bottom border is measured by its size only (its bottom
   edge is not Level I's); one cut by the left or right border (its width and centre are then not Level
   I's) only continues a track, by the ground-plane cue of its inner bottom corner (step 2), and one cut by
   a side and the bottom is not measured. With a track, the box nearest the prediction is used and a
   measurement farther than the ``gate_chi2`` Mahalanobis gate is rejected as an outlier (a false
   positive elsewhere, a box jumping between objects); after ``restart_after`` rejections in a row the
   track restarts from the last one.
2. **Back-projection of the box's bottom centre** ``(x, y + h/2)`` through Level II's own pose
   (PnP/IMU, :mod:`marl_land.policies.pose_estimator`). The bottom edge, not the centre, because it is
   the image of Level I's lowest part -- its landing gear -- which lies ON the ground plane exactly when
   it matters (landed), so the ray-plane intersection is then a real point; the box centre is the image
   of no particular point (half the drone's height above its feet, shifting with the view). Two range
   cues along that ray:

   * *size*: range = ``level1_width`` / the angle the box subtends (Level I's known width; a box of
     another detector class, a Tello's from a two-class detector, takes that class's ``class_widths``).
     Right at any height, but coarse: the apparent width changes by some 15 % with Level I's heading and
     the view.
   * *ground plane*: where the ray meets z = 0. Precise (about 1 cm per pixel at 1.5 m from 0.7 m up),
     but only when Level I is on the ground: with its gear at height g the point lies
     ``g * range / (camera height - g)`` too far, at zero height.

   They are fused by inverse variance, the ground cue's variance including that error for the gear
   height the size cue gives: on the ground the ground cue dominates, a metre up the size cue does, and
   the hand-over is smooth. A box whose bottom reaches the image border
   gets the size cue only; one cut by a side border the ground cue only, through its inner bottom
   corner, moved half the drone's width towards the border. The measurement noise is anisotropic:
   ``pixel_std`` across the ray, the fused range error along it.
3. **A constant-velocity Kalman filter** (state ``[x, y, z, vx, vy, vz]``, world frame; white
   acceleration of ``accel_std``), predicted every control period and updated on each new frame with a
   gated measurement (:class:`~marl_land.perception.tracking.ConstantVelocityKF` in a
   :class:`~marl_land.perception.tracking.Track`).
4. **The decision**: Level I has landed when its speed is below ``rest_speed`` (and the filter sure of
   that: velocity std below it too) and it is down within ``pad_radius`` of the pad centre, all
   continuously for ``rest_time``. Down there means: its estimate's gear height below ``rest_height``,
   or the last box's *down point* (the ground cue alone) there while the box's size admits it is down
   (``down_sigmas``; a box that reads wide puts the fused estimate short and up). Without an accepted
   measurement for ``coast_time`` the track coasts on its prediction and the rest timer pauses; after
   ``lost_timeout`` it is LOST: dropped, the rest timer restarts, and the drone keeps waiting -- it
   never moves on a lost (or coasting) track; a new track starts from the next good box, or, for a
   track lost near a site, from a box of any score whose drone is down on that site
   (``rebirth_on_site``). A track lost low near a site (its drone was landing there) is followed up
   (``reacquire``): seen steeply, the drone backs away along its line of sight until the site lies
   ``reacquire_depression`` below the horizon (at most ``reacquire_max_back``, then it descends for
   the rest: ``reacquire_descend``), since a landed drone seen steeply sits at the image's bottom edge,
   cut by it or where the detector's confidence drops under the paper's 0.5; seen from farther than
   ``reacquire_distance`` (off by default), where a landed Tello is small, it comes that close and
   descends to the same view. It waits there. A drone seen only at the image's side edge, its box cut
   and never measured, makes it turn towards that side while it waits (``turn_to_cut``).

**Several drones to wait for** (a world with more than two drones: :class:`LanderSpec.higher_sites` names
K of them): up to K tracks, one per drone seen. On each new frame the tracks take their nearest
measurements (in Mahalanobis distance, closest pairs first, each behind its gate); a measurement left
over starts a track in a free slot (never started, or lost). A track is *done* once its drone has rested
``rest_time`` within ``pad_radius`` of one of the higher-priority drones' sites; it keeps absorbing that
drone's boxes (they start no new track). The drone moves on once every site above has a done track on
it (``every_site``): a drone never seen, or a lost track that was not done, keeps it waiting, as with
one drone. With K = 1 this is exactly the rule above.

**Under faults** (the lander's parts, :mod:`marl_land.policies.lander`): with ``camera_check`` a
blank or frozen frame gives no boxes, so the track coasts and then is lost (the drone keeps waiting;
before the wait it hovers), and no PnP fix; an invalid range reading is bridged by the IMU's vertical
speed; with ``require_sighting`` a drone that reaches its zone without ever having seen Level I flies
back to the take-off point and looks (state ``looking``) instead of landing. The decision itself is
unchanged: its gate, the rest check on a site and the lost-track rule already reject a false positive
that does not rest on a pad, and a detector outage only delays it.

Pixel parameters are given at 720 px image height (like the paper's sigma) and scaled by the spec's
``sigma_scale``. Parameters: ``agents/level2_tracking.yaml`` (:class:`TrackingLanderParams`).

=================  ========================================================================================
Agent file         ``agents/level2_tracking.yaml``
Role               ``level_2``: a drone landing in a zone; it waits for every drone above it
Observation        ``"image"`` (the front camera, 360 x 480 x 3 uint8 in the paper lab),
                   ``"image_stamp"`` (1,) s, ``"imu"`` (9,) m/s, rad, rad/s, ``"height"`` (1,) m
Action             ``(4,)`` in [-1, 1]: the Tello ``rc`` command ``[lr, fb, ud, yaw]`` (1.0 = 100 cm/s,
                   100 deg/s)
Parameters         :class:`TrackingLanderParams`: m, s, m/s, rad; pixels at 720 px image height
Version history    0.1.0: one Kalman track of Level I, rest on its pad. 0.2.0: one track per drone
                   above (``every_site``, ``rebirth_on_site``), cut boxes (``measure_cut_boxes``,
                   ``turn_to_cut``), the follow-up of a lost track (``reacquire``), low-score boxes
                   (``continue_confidence``, ``restart_after``, ``down_sigmas``), class widths, the
                   fault-safe behaviours. Unreleased: the filter in :mod:`marl_land.perception.tracking`,
                   assembled from the lander's parts (the same flights)
=================  ========================================================================================

Size: over 600 lines, of which 117 are the documented parameters; the rest is one state machine
with its follow-up manoeuvres (back away, come closer, turn to a cut box), which share the tracks.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from marl_land.geometry import Vector, wrap_angle
from marl_land.perception.tracking import ConstantVelocityKF, Track
from marl_land.policies.flight import inside_area
from marl_land.policies.lander import (
    AvoidingLander,
    AvoidingLanderParams,
    DetectFn,
    Detection,
    LanderSpec,
    Parts,
    velocity_rc,
)

__all__ = ["ConstantVelocityKF", "Track", "TrackingLander", "TrackingLanderParams"]


Measurement = tuple[np.ndarray, np.ndarray, bool, np.ndarray | None]
"""A box's ``(position (3,), covariance (3, 3), may start a track, down point (2,) or None)``, world
frame, m."""


class TrackingLanderParams(AvoidingLanderParams):
    """The tracking rule (``agents/level2_tracking.yaml``). SI units; pixels at 720 px image height. Why the
    defaults are what they are, with the flights that showed it: docs/policies.md, "The tracking rule's
    parameters"."""

    min_confidence: float = Field(0.6, ge=0.0, le=1.0)
    """Boxes below this confidence start no track (they still start the wait)."""
    continue_confidence: float = Field(0.3, ge=0.0, le=1.0)
    """Boxes from this confidence up to ``min_confidence`` are measured but only continue a track, behind
    its gate: low-score boxes in the association, as ByteTrack does (Zhang et al., "ByteTrack:
    Multi-Object Tracking by Associating Every Detection Box", ECCV 2022). Below the paper's NMS
    threshold ``conf_threshold`` the detector's NMS runs at this one, and the boxes under
    ``conf_threshold`` are only that: they start no wait and turn no drone. At or above
    ``min_confidence``: no effect."""
    min_box_px: float = Field(16.0, ge=0.0)
    """Boxes narrower than this are not measured, px at 720p (the size cue reads the width)."""
    min_box_height_px: float = Field(8.0, ge=0.0)
    """Boxes lower than this are not measured, px at 720p. Lower than ``min_box_px``: a landed Tello seen
    from 2.7 m at 0.7 m up is 42 x 14 px at 720p, a width the size cue resolves well."""
    border_margin_px: float = Field(4.0, ge=0.0)
    """Boxes within this of the left or right border are cut (see ``measure_cut_boxes``); of the bottom
    border, measured by size only. Px at 720p."""
    measure_cut_boxes: bool = True
    """A box cut by one side border (and not the bottom) continues a track by the ground-plane cue of its
    inner bottom corner, as if its drone were down (:meth:`TrackingLander.measure_cut`); it never starts
    one. False: such a box is not measured (a track is lost at the image's side border)."""
    level1_width: float = Field(0.39, gt=0.0)
    """Level I's width across the line of sight as its detected boxes show it, m (0.34-0.46 m over the
    paper flight's views; its span is 0.376 m side-on, 0.458 m diagonally)."""
    class_widths: dict[str, Annotated[float, Field(gt=0.0)]] = {"tello": 0.18}
    """The same width for boxes of the detector's other classes, m by class name; a class not listed (and
    every box of a one-class detector) takes ``level1_width``."""
    footprint_offset: float = Field(0.0, ge=0.0)
    """Added along the horizontal line of sight to the bottom-edge point to reach Level I's centre, m.
    The bottom edge is the near side of Level I's lowest part; in the paper lab's views from about
    Level I's height its ray passes within 3 cm of the gear's centre, hence 0."""
    size_rel_std: float = Field(0.15, gt=0.0)
    """Relative depth error of the size cue."""
    ground_std: float = Field(0.05, gt=0.0)
    """Depth error of the ground-plane cue, m."""
    down_sigmas: float = Field(2.0, ge=0.0)
    """The rest check also takes a drone as down on a site where its box's *down point* lies (the ground
    cue alone, :meth:`TrackingLander.down_point`), if the size cue admits it is down: at its range this
    many ``size_rel_std`` beyond its estimate, the gear is below ``rest_height``. The fused estimate stays
    the filter's (the down point is not measured into it)."""
    pixel_std: float = Field(6.0, gt=0.0)
    """Box-edge noise across the line of sight, px at 720p."""
    accel_std: float = Field(0.5, gt=0.0)
    """Process noise of the constant-velocity model: white acceleration, m/s^2."""
    gate_chi2: float = Field(16.3, gt=0.0)
    """Mahalanobis gate on a measurement, squared (16.3: 99.9 % of a 3-D Gaussian)."""
    restart_after: int = Field(3, ge=0)
    """A track that rejected this many measurements in a row (its nearest, each able to start a track)
    restarts from the last one: the gate stops a single outlier, but a run of them means the track no
    longer follows its drone. A done track is never restarted. 0: never (the track is lost after
    ``lost_timeout``)."""
    coast_time: float = Field(0.2, gt=0.0)
    """Time without an accepted measurement after which the track coasts on its prediction: the rest
    timer pauses (a prediction is no evidence that Level I is still at rest), s."""
    lost_timeout: float = Field(1.0, gt=0.0)
    """Time without an accepted measurement after which the track is lost and dropped, s."""
    pad_radius: float = Field(0.3, gt=0.0)
    """Level I counts as on its pad within this horizontal distance of the pad centre, m."""
    rest_speed: float = Field(0.1, gt=0.0)
    """Speed under which Level I counts as still, m/s."""
    rest_height: float = Field(0.1, gt=0.0)
    """Gear height under which Level I counts as down, m."""
    rest_time: float = Field(1.5, ge=0.0)
    """How long Level I must be still, down and on its pad before Level II moves, s."""
    every_site: bool = True
    """Move on only once every higher-priority drone's site has a done track on it (one drone seen at rest
    on each), not once every track started is done: a drone never seen is waited for. With one drone above
    it makes no difference."""
    rebirth_on_site: bool = True
    """A track lost near a site (its estimate within ``2 pad_radius``) starts again from any box
    measured, low-score ones included, whose down point lies on that site: the drone it followed has
    come to rest there. False: only a box of ``min_confidence`` starts one."""
    reacquire: bool = True
    """A track lost low over a site (its drone was landing there when the boxes stopped): back away along
    the line of sight until that point is ``reacquire_depression`` below the camera's horizon, and wait
    there (a landed drone seen from close by sits at the image's bottom edge, where the detector's
    confidence falls under the NMS threshold); false: hover where it waits, as the paper's Level II does."""
    reacquire_depression: float = Field(0.25, gt=0.0, lt=1.0)
    """Angle below the horizon at which the site a track was lost near is viewed after backing away, rad
    (0.25: 14 deg, half the Tello camera's vertical half-angle of 27.75 deg)."""
    reacquire_distance: float | None = Field(None, gt=0.0)
    """A lost track's site farther than this is approached to this distance (m), and the drone descends
    so that the site lies ``reacquire_depression`` below the horizon. None (the default): never closer
    (the drone has no view of what it may fly towards beyond its camera)."""
    reacquire_max_closer: float = Field(1.2, ge=0.0)
    """The farthest it comes closer to a lost track's site, m."""
    reacquire_clearance: float = Field(1.0, ge=0.0)
    """Coming closer, it stays at least this far from the other higher-priority drones' sites and from the
    estimate of every drone it tracks in flight, m."""
    reacquire_min_height: float = Field(0.3, gt=0.0)
    """The lowest it descends to for a look at a lost track's site, m (height sensor)."""
    reacquire_height: float = Field(0.3, gt=0.0)
    """A lost track is followed up only if its last estimate was below this height (landing), m."""
    reacquire_max_back: float = Field(0.6, ge=0.0)
    """The farthest it backs away from where it waits, m: it has no rear view, and a lower-priority drone
    may wait behind it."""
    reacquire_descend: bool = True
    """Where backing away stops at ``reacquire_max_back`` and the site still lies steeper than
    ``reacquire_depression``, also descend there until it does not (not under ``reacquire_min_height``).
    False: hover at the capped back-off."""
    turn_to_cut: bool = True
    """While waiting, a box cut by a side border that no track takes (a drone at the image's edge, never
    measured), with no drone being tracked, turns the drone towards it by ``turn_step``, again while it
    stays cut, up to ``max_turn`` from the heading facing the board; the drone hovers meanwhile. In
    ``three_drones`` Level I can come to rest on its pad at the left edge of Level III's image, its track
    lost while it flew there (a cut box only continues a track, see ``measure_cut_boxes``). False: it waits
    facing the board."""
    turn_step: float = Field(0.15, gt=0.0)
    """Each turn towards a cut box, rad (0.15: 9 deg, 55 px of the Tello's 480 px render)."""
    max_turn: float = Field(0.4, ge=0.0)
    """The largest heading offset from the board's those turns reach, rad (0.4: 23 deg, which keeps the
    board's tags in the Tello's 70 deg horizontal field of view from its waiting points)."""


class TrackingLander(AvoidingLander):
    """Level II with a Kalman track of Level I (module docstring). Implements
    :class:`~marl_land.policies.base.Policy`.

    Args:
        spec: Level II's static spec.
        params: the rule's parameters.
        detector: replaces the YOLO detector (image -> ``[(box, confidence)]``); tests inject one.
        parts: parts used instead of its own (:class:`~marl_land.policies.lander.Parts`).
    """

    params: TrackingLanderParams

    def __init__(
        self,
        spec: LanderSpec,
        params: TrackingLanderParams | None = None,
        detector: DetectFn | None = None,
        parts: Parts | None = None,
    ) -> None:
        # Before the base class's __init__, which resets (and reset builds the tracks).
        self.sites = [np.asarray(s, dtype=float) for s in (spec.higher_sites or (spec.pad,))]
        """Sites ``(x, y)`` a watched drone may land on: those of every drone of higher priority, m."""
        super().__init__(spec, params or TrackingLanderParams(), detector, parts)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.tracks = [Track(ConstantVelocityKF(self.params.accel_std)) for _ in self.sites]
        self.ground_weight = 0.0
        self.reacquire_at: np.ndarray | None = None
        """Where it looks from after a track was lost landing (``reacquire``), world x, y, m."""
        self.reacquire_height_at: float | None = None
        """The height it descends to there (coming closer, ``reacquire_distance``; None: it keeps its
        height), m."""
        self.look_heading: float | None = None
        """The heading it turns to while waiting, towards a cut box (``turn_to_cut``), rad (ENU)."""

    # The first track, by the names of the one-drone rule (tests and the debug dict read them).
    @property
    def kf(self) -> ConstantVelocityKF:
        return self.tracks[0].kf

    @property
    def rest_for(self) -> float:
        return self.tracks[0].rest_for

    @property
    def track_status(self) -> str:
        return self.tracks[0].status

    @property
    def measurement(self) -> np.ndarray | None:
        return self.tracks[0].measurement

    @property
    def rejected(self) -> int:
        """Measurements rejected by the gate, all tracks."""
        return sum(t.rejected for t in self.tracks)

    # ------------------------------------------------------------------------------------ measurement
    def measure(
        self, box: np.ndarray, bottom_cut: bool = False, width: float | None = None
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Level I's position (world, m; z = its gear height) and covariance from one box.

        Args:
            box: ``[x, y, w, h]``, pixels.
            bottom_cut: the box reaches the bottom border, so its bottom edge is not Level I's: the
                ground-plane cue is not used.
            width: the drone's width across the line of sight, m (None: ``level1_width``); the size cue.

        Returns:
            ``(position (3,), covariance (3, 3))``, or None for a degenerate box.
        """
        p, K = self.params, self.spec.K
        cue = self._size_cue(box, width)
        if cue is None:
            return None
        origin, ray, range_size = cue
        std_size = p.size_rel_std * range_size
        gear_size = origin[2] + range_size * ray[2]
        # Ground cue: where the bottom ray meets z = 0. If the gear is really at height g, that point lies
        # g * range / (camera height - g) too far: an error that the size cue's gear height bounds.
        weight = 0.0
        rng = range_size
        if not bottom_cut and ray[2] < -1e-6:
            range_ground = -origin[2] / ray[2]
            bias = max(gear_size, 0.0) * range_ground / max(origin[2] - max(gear_size, 0.0), 1e-3)
            var_ground = p.ground_std**2 + bias**2
            weight = std_size**2 / (std_size**2 + var_ground)  # inverse-variance weights
            rng = weight * range_ground + (1.0 - weight) * range_size
            std_along = math.sqrt(1.0 / (1.0 / std_size**2 + 1.0 / var_ground))
        else:
            std_along = std_size
        point = self._footprint(origin + rng * ray, ray)
        across = rng * p.pixel_std * self.spec.sigma_scale / float(K[0, 0])
        R = np.eye(3) * across**2 + (std_along**2 - across**2) * np.outer(ray, ray)
        self.ground_weight = weight
        return point, R

    def measure_cut(
        self, box: np.ndarray, side: int, width: float | None = None
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Level I's position and covariance from a box cut by a side border, as if Level I were down.

        The cut box's width and centre are not Level I's, but its inner edge (the one away from the border)
        and its bottom edge are: the ray through their corner meets the ground at Level I's near corner if
        its gear is on the ground, and its centre lies half its width farther towards the border, across the
        line of sight. Only that assumption makes the point, so the measurement only continues a track
        (its gate rejects it while Level I flies; see :meth:`_perceive`) and never starts one. The depth
        error allows a gear height of ``rest_height``; across the ray, a quarter of the width (Level I's
        heading changes where its corner sits).

        Args:
            box: ``[x, y, w, h]``, pixels.
            side: -1 cut by the left border (Level I extends to the left, out of the image), +1 by the right.
            width: the drone's width across the line of sight, m (None: ``level1_width``).

        Returns:
            ``(position (3,), covariance (3, 3))``, or None when the corner lies at or above the horizon.
        """
        p, K = self.params, self.spec.K
        x, y, w, h = (float(v) for v in box)
        inner = x + w / 2.0 if side < 0 else x - w / 2.0
        origin, rays = self.pose.pixel_rays([(inner, y + h / 2.0)])
        ray = rays[0]
        if ray[2] >= -1e-6:
            return None
        rng = -origin[2] / ray[2]
        point = origin + rng * ray
        horizontal = np.array([ray[0], ray[1], 0.0])
        horizontal /= max(float(np.linalg.norm(horizontal)), 1e-9)
        right = np.array([horizontal[1], -horizontal[0], 0.0])  # image right, level, across the ray
        half = 0.5 * (p.level1_width if width is None else width)
        point += side * half * right + p.footprint_offset * horizontal
        bias = p.rest_height * rng / max(origin[2] - p.rest_height, 1e-3)
        along2 = p.ground_std**2 + bias**2
        across2 = (half / 2.0) ** 2 + (rng * p.pixel_std * self.spec.sigma_scale / float(K[0, 0])) ** 2
        R = np.eye(3) * across2 + (along2 - across2) * np.outer(ray, ray)
        self.ground_weight = 1.0
        return point, R

    def down_point(self, box: np.ndarray, width: float | None = None) -> np.ndarray | None:
        """Where the drone is if it is down, world ``(x, y)``, m: the bottom centre's ray on the ground
        (the ground cue alone). None if the size cue rules out that it is down (its gear above
        ``rest_height`` even at ``down_sigmas`` of its error farther), the ray does not meet the ground,
        or the box is cut by the bottom border (its bottom edge is not the drone's)."""
        p = self.params
        cue = None if self._bottom_cut(box) else self._size_cue(box, width)
        if cue is None or cue[1][2] >= -1e-6:
            return None
        origin, ray, range_size = cue
        far = range_size * (1.0 + p.down_sigmas * p.size_rel_std)
        if origin[2] + far * ray[2] > p.rest_height:
            return None
        return self._footprint(origin - origin[2] / ray[2] * ray, ray)[:2]

    def _size_cue(self, box: np.ndarray, width: float | None) -> tuple[np.ndarray, np.ndarray, float] | None:
        """``(camera origin, unit ray of the box's bottom centre, size-cue range)``, world frame, m; None
        for a box that subtends no angle."""
        x, y, w, h = (float(v) for v in box)
        bottom = y + h / 2.0
        origin, rays = self.pose.pixel_rays([(x, bottom), (x - w / 2.0, bottom), (x + w / 2.0, bottom)])
        # The angle the box subtends is the drone's width over its range (off-axis too, unlike the pixel
        # width over depth).
        angle = math.acos(float(np.clip(rays[1] @ rays[2], -1.0, 1.0)))
        if angle < 1e-6:
            return None
        return origin, rays[0], (self.params.level1_width if width is None else width) / angle

    def _footprint(self, point: np.ndarray, ray: np.ndarray) -> np.ndarray:
        """``point`` moved ``footprint_offset`` along the ray's horizontal direction (to the centre)."""
        horizontal = np.array([ray[0], ray[1], 0.0])
        if self.params.footprint_offset > 0.0 and np.linalg.norm(horizontal) > 1e-9:
            point = point + self.params.footprint_offset * horizontal / np.linalg.norm(horizontal)
        return point

    def width_of(self, detector_class: str) -> float:
        """The width across the line of sight of a drone of this detector class, m (size cue)."""
        return self.params.class_widths.get(detector_class, self.params.level1_width)

    def _low_confidence(self) -> float | None:
        p = self.params
        return p.continue_confidence if p.continue_confidence < p.conf_threshold else None

    def _usable(self, box: np.ndarray, confidence: float) -> bool:
        """The gate on a box before it is measured: confidence (enough to continue a track) and size (its
        visible part, if cut)."""
        p, s = self.params, self.spec.sigma_scale
        _, _, w, h = (float(v) for v in box)
        enough = confidence >= min(p.continue_confidence, p.min_confidence)
        return enough and w >= p.min_box_px * s and h >= p.min_box_height_px * s

    def _side_cut(self, box: np.ndarray) -> int | None:
        """0: the box is clear of both side borders; -1 / +1: cut by the left / right one; None: by both."""
        x, _, w, _ = (float(v) for v in box)
        margin = self.params.border_margin_px * self.spec.sigma_scale
        left, right = x - w / 2.0 <= margin, x + w / 2.0 >= self.spec.image_size[0] - 1 - margin
        return None if left and right else -1 if left else 1 if right else 0

    def _bottom_cut(self, box: np.ndarray) -> bool:
        _, y, _, h = (float(v) for v in box)
        margin = self.params.border_margin_px * self.spec.sigma_scale
        return y + h / 2.0 >= self.spec.image_size[1] - 1 - margin

    def _measurement(self, box: np.ndarray, width: float, confidence: float) -> Measurement | None:
        """The :data:`Measurement` of a usable box, or None (not measurable). It may start a track if it is
        clear of the side borders and at least ``min_confidence``."""
        side, bottom_cut = self._side_cut(box), self._bottom_cut(box)
        if side == 0:
            m = self.measure(box, bottom_cut, width)
            starts = confidence >= self.params.min_confidence
            return None if m is None else (*m, starts, self.down_point(box, width))
        if side is None or bottom_cut or not self.params.measure_cut_boxes:
            return None  # cut on two sides: no edge of the box is Level I's
        m = self.measure_cut(box, side, width)
        return None if m is None else (*m, False, m[0][:2])  # it assumes the drone is down

    # ------------------------------------------------------------------------------------------ hooks
    def _perceive(self, boxes: list[Detection], new_frame: bool) -> None:
        p = self.params
        for track in self.tracks:
            if track.kf.initialised:
                track.kf.predict(self.spec.control_dt)
                if self.time - track.last_update > p.lost_timeout and track.status != "done":
                    track.kf.initialised = False  # lost: drop it, start afresh from the next good box
                    track.status = "lost"
                    track.site = self._site_near(track.kf.position[:2], 2.0 * p.pad_radius)
                    if track.site is not None and float(track.kf.position[2]) < p.reacquire_height:
                        self._follow_up(self.sites[track.site])
        if not new_frame:
            return
        # ``boxes`` are :attr:`boxes` (detect's result), so the watcher's ``classes`` holds their classes; the
        # low-score boxes (``continue_confidence``) come after them, only to continue tracks.
        found = [(b, c, k) for (b, c), k in zip(boxes, self.watcher.classes, strict=True)]
        low = self.watcher.low_boxes
        usable = [(b, self.width_of(k), c) for b, c, k in found + low if self._usable(b, c)]
        measured = [(b, self._measurement(b, w, c), c) for b, w, c in usable]
        candidates = [m for _, m, _ in measured if m is not None]
        free = list(range(len(candidates)))
        # Only the paper's detections (conf_threshold) turn the drone towards a cut box.
        paper = self.params.conf_threshold
        if not candidates:
            for track in self.tracks:
                track.measurement = None
            self._turn_to_cut([b for b, _, c in measured if c >= paper])
            return
        pairs = sorted(
            (t.kf.mahalanobis2(z, R), i, j)
            for i, t in enumerate(self.tracks)
            if t.kf.initialised
            for j, (z, R, _, _) in enumerate(candidates)
        )
        handled: set[int] = set()
        for d2, i, j in pairs:
            if i in handled or j not in free:
                continue
            handled.add(i)
            track, (z, R, may_start, down) = self.tracks[i], candidates[j]
            track.measurement = z
            if d2 > p.gate_chi2:
                track.rejected += 1  # an outlier for this track: its prediction stands
                track.rejected_in_a_row += 1
                restart = p.restart_after and track.rejected_in_a_row >= p.restart_after
                if not (restart and may_start and track.status != "done"):
                    continue
                # A run of outliers: the track has lost its drone; start it afresh from this one.
                track.kf.start(z, R)
                track.rest_for = 0.0
            else:
                track.kf.update(z, R)
            free.remove(j)
            track.rejected_in_a_row = 0
            track.down = down
            track.last_update = self.time
        # Cut boxes no track took (a drone at the image's edge, not measured): look towards them.
        # (In detection order: not measured, cut on a side and the bottom say, or measured and left over.)
        leftover = {id(candidates[j]) for j in free}
        self._turn_to_cut([b for b, m, c in measured if c >= paper and (m is None or id(m) in leftover)])
        # A track lost near a site starts again from a box (of any score) whose drone is down on it.
        for track in self.tracks:
            if track.status == "lost" and track.site is not None and p.rebirth_on_site:
                on = [j for j in free if self._site_near(candidates[j][3], p.pad_radius) == track.site]
                if on:
                    free.remove(on[0])
                    self._start(track, candidates[on[0]])
        # Measurements left over start tracks in free slots, the most confident first (not a cut box's:
        # that one assumes its drone is down).
        free = [j for j in free if candidates[j][2]]
        for track in self.tracks:
            if not free:
                break
            if not track.kf.initialised and track.status != "done":
                self._start(track, candidates[free.pop(0)])

    def _start(self, track: Track, m: Measurement) -> None:
        track.measurement, R, _, track.down = m
        track.kf.start(track.measurement, R)
        track.last_update = self.time
        track.rejected_in_a_row = 0
        track.rest_for = 0.0
        track.site = None
        track.status = "tracking"

    def _site_near(self, xy: np.ndarray | None, radius: float) -> int | None:
        """The index of the site nearest ``xy`` (world, m) if it lies within ``radius``, else None."""
        if xy is None:
            return None
        d = [math.dist(xy, site) for site in self.sites]
        i = int(np.argmin(d))
        return i if d[i] < radius else None

    def _level1_landed(self) -> bool:
        p = self.params
        for track in self.tracks:
            kf = track.kf
            if track.status in ("none", "done") or (
                kf.initialised and self.time - track.last_update > p.coast_time
            ):
                continue  # never started (no evidence), done, or coasting: the rest timer pauses
            still = (
                kf.initialised
                and float(np.linalg.norm(kf.velocity)) < p.rest_speed
                and kf.speed_std < p.rest_speed
            )
            # Down on a site: by the filter's estimate, or by the last box's down point (``down_sigmas``).
            down_at = [kf.position[:2]] if kf.position[2] < p.rest_height else []
            down_at += [] if track.down is None else [track.down]
            sites = [i for d in down_at if (i := self._site_near(d, p.pad_radius)) is not None]
            at_rest = still and bool(sites)
            track.rest_for = track.rest_for + self.spec.control_dt if at_rest else 0.0
            if track.rest_for >= p.rest_time - 1e-9:
                if p.every_site and any(t.status == "done" and t.site == sites[0] for t in self.tracks):
                    # A second track of the drone at rest there: free its slot for a drone not yet
                    # tracked (``three_drones`` seed 7019: both of Level III's tracks ended on Level I's
                    # pad, and the landed Level II, seen at 0.99, had none left to start).
                    track.kf.initialised = False
                    track.status, track.site, track.rest_for = "none", None, 0.0
                    continue
                track.status = "done"
                track.site = sites[0]
        if p.every_site:
            return {t.site for t in self.tracks if t.status == "done"} == set(range(len(self.sites)))
        started = [t for t in self.tracks if t.status != "none"]
        return bool(started) and all(t.status == "done" for t in started)

    def _turn_to_cut(self, unclaimed: list[np.ndarray]) -> None:
        """``turn_to_cut``: while waiting, turn towards a box a side border cuts that no track took, one
        ``turn_step`` at a time (the next once the last is reached). Tracks are kept in the world frame,
        so turning moves no estimate."""
        p = self.params
        sides = [side for b in unclaimed if (side := self._side_cut(b))]
        if not p.turn_to_cut or self.state != "waiting" or not sides:
            return
        if any(t.kf.initialised and t.status != "done" for t in self.tracks):
            # A drone is being tracked: the cut box may be it, flying (its gate rejected the box), and a
            # turn changes the view of it (in three_drones seed 3044 Level II, turned 9 deg, saw the landed
            # Level I more diagonally, its box wider, and measured it 0.4 m short and 0.16 m up).
            return
        if self.look_heading is not None and abs(wrap_angle(self.look_heading - self.pose.yaw)) > 0.05:
            return  # still turning
        base = self.heading if self.look_heading is None else self.look_heading
        # A box cut on the left lies to the left: turn counter-clockwise (ENU yaw grows).
        offset = wrap_angle(base - sides[0] * p.turn_step - self.heading)
        self.look_heading = self.heading + float(np.clip(offset, -p.max_turn, p.max_turn))

    def _follow_up(self, site: Vector) -> None:
        """After a track is lost low near ``site`` (world x, y, m; its drone was landing there): where to
        look at the site from (``reacquire``), keeping the bearing, so the site stays in the horizontal
        field of view facing the board.

        Seen steeper than ``reacquire_depression``, it backs away along its line of sight at its height
        (at most ``reacquire_max_back``: the drone has no rear view, and a lower-priority drone may hover
        behind it); still too steep there, it also descends until it is not (``reacquire_descend``, not
        under ``reacquire_min_height``). Farther than ``reacquire_distance``, it comes that close (at most
        ``reacquire_max_closer``, never within ``reacquire_clearance`` of another higher-priority drone's
        site or of a drone it tracks in flight) and descends until the site lies ``reacquire_depression``
        below the horizon (not under ``reacquire_min_height``); it climbs back to ``cruise_height`` for the
        transit to its zone (:meth:`_transit_height`).
        """
        p = self.params
        if not p.reacquire:
            return
        camera = self.pose.T_world_camera[:3, 3]
        spot = np.asarray(site, dtype=float)[:2]
        away = camera[:2] - spot
        distance = float(np.linalg.norm(away))
        drop = float(camera[2])
        if distance < 1e-6 or drop <= 0.0:
            return
        unit = away / distance
        tan_view = math.tan(p.reacquire_depression)
        if drop / distance > tan_view:  # too steep: back away
            move = unit * min(drop / tan_view - distance, p.reacquire_max_back)
            at = inside_area(self.pose.position[:2] + move, self.spec.flight_area)
            height = None
            camera_at = float(np.linalg.norm(at + (camera[:2] - self.pose.position[:2]) - spot))
            if p.reacquire_descend and drop > camera_at * tan_view + 1e-6:  # capped: still steep there
                # The height sensor reads the body's height; the camera sits (drop - height) above that.
                low = max(p.reacquire_min_height, camera_at * tan_view - (drop - self.pose.height))
                height = low if low < self.pose.height else None
            self.reacquire_at, self.reacquire_height_at = at, height
            return
        if p.reacquire_distance is None or distance <= p.reacquire_distance:
            return
        move = -unit * min(distance - p.reacquire_distance, p.reacquire_max_closer)
        # Stop short of any other site of a drone above (it may still land there) and of every drone
        # tracked in flight (its estimate).
        others = [s for s in self.sites if math.dist(s, spot) > 1e-6]
        others += [t.kf.position[:2] for t in self.tracks if t.kf.initialised and t.status != "done"]
        for fraction in np.linspace(1.0, 0.0, 21):
            at = self.pose.position[:2] + fraction * move
            if all(math.dist(at, s) >= p.reacquire_clearance for s in others):
                break
        if fraction == 0.0:
            return
        at = inside_area(self.pose.position[:2] + fraction * move, self.spec.flight_area)
        camera_at = float(np.linalg.norm(at + (camera[:2] - self.pose.position[:2]) - spot))
        # The height sensor reads the body's height; the camera sits (drop - height) above that.
        height = max(p.reacquire_min_height, camera_at * tan_view - (drop - self.pose.height))
        self.reacquire_at, self.reacquire_height_at = at, height

    def _waiting_command(self) -> np.ndarray:
        """Fly to :attr:`reacquire_at` once a track was lost landing (then hover there); otherwise turn
        to :attr:`look_heading` if set (``turn_to_cut``); otherwise, and while the camera is unusable,
        hover (zeros)."""
        if self.reacquire_at is None or not self.camera.ok:
            self.pilot.release_hold()
            if self.look_heading is not None and self.camera.ok:
                gain = self.params.heading_gain
                return velocity_rc((0.0, 0.0, 0.0), self.pose.yaw, self.look_heading, gain)
            return np.zeros(4)
        rc = self._cruise(self.reacquire_at, self.reacquire_height_at)
        return np.zeros(4) if rc is None else rc

    def _transit_height(self) -> float | None:
        """Back at ``cruise_height`` once it descended for a look (``reacquire_distance``): lower, near the
        board, the tags leave the camera's view and the PnP fix with them (``three_drones`` seed 6011: at
        0.46 m Level III lost its fix 0.4 m from its zone and hovered there to the limit)."""
        return None if self.reacquire_height_at is None else self.params.cruise_height

    def _debug_extra(self) -> dict[str, Any]:
        kf = self.kf
        extra = {}
        if len(self.tracks) > 1:
            extra["tracks"] = [t.status for t in self.tracks]
        return extra | {
            # The filter's state ("done" tracks still follow their drone: tracking).
            "track": "tracking" if kf.initialised else ("lost" if self.track_status == "lost" else "none"),
            "level1_position": kf.position.round(3).tolist() if kf.initialised else None,
            "level1_velocity": kf.velocity.round(3).tolist() if kf.initialised else None,
            "level1_speed_std": round(kf.speed_std, 3) if kf.initialised else None,
            "measurement": None if self.measurement is None else self.measurement.round(3).tolist(),
            "ground_weight": round(self.ground_weight, 3),
            "rest_for": round(self.rest_for, 3),
            "down_point": None if self.tracks[0].down is None else self.tracks[0].down.round(3).tolist(),
            "low_boxes": len(self.watcher.low_boxes),
            "rejected": self.rejected,
            "reacquire_at": None if self.reacquire_at is None else self.reacquire_at.round(3).tolist(),
            "reacquire_height": None
            if self.reacquire_height_at is None
            else round(self.reacquire_height_at, 3),
            "look_heading": None if self.look_heading is None else round(self.look_heading, 4),
        }
