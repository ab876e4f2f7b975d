"""Level II, the paper's rule: YOLO + NMS, hover on a detection, move on when the box jumps by sigma.

Section II-C and III of the paper, as a state machine (``debug["state"]``)::

    takeoff -> normal --(Level I detected)--> waiting --(f(t) > sigma [, box on the pad])--> moving
                 |                                   ^                                         |
                 +--(zone reached, never seen)--> looking                          landing <---+ -> landed

* **takeoff**: on the ground for ``takeoff_delay``, then climb to ``cruise_height``.
* **normal** flight: P-control of the x, y velocity towards the landing zone, saturated at
  ``cruise_speed`` (the paper's Fig. 8: "proportional to the difference between current and expected
  position"), at the take-off height; the detector (NMS 0.5 / 0.4) runs on each new frame. Reaching the
  zone without a detection, the paper's rule lands (its "otherwise it keeps tracking the iterative
  images and moves to the landing zone"; ``require_sighting: false``; a detection during that descent
  still switches to waiting).
* **looking** (``require_sighting``, a deviation for fault safety): reaching the zone without a
  detection it flies back to the vantage point (the take-off point, facing the board: Level I's pad and
  approach are in view) and hovers there until a detection switches it to waiting. Landing beside a pad
  it has not looked at would trust a detector that may have been out, or a camera that was blind.
* **waiting** (State 1): on the first kept detection it sends 0 cm/s on every stick (``rc`` zeros: the
  firmware hovers) and samples the centre ``(x, y)`` of the box it follows every ``dt`` seconds, the
  first sample being the best (highest-confidence) box of the detection that started the wait; at each
  later sample it follows the kept box NEAREST its last sample (with a single box, that box: the paper's
  rule; a false positive elsewhere cannot fake a jump while Level I stays detected). Between
  consecutive samples that both have a box, ``f(t) = sqrt((x(t+dt) - x(t))^2 + (y(t+dt) - y(t))^2)``
  (with ``sample_period`` shorter than ``dt``: samples that often, each against the one ``dt`` before);
  when ``f(t) > sigma`` (``sigma`` px at 720p, times ``sigma_scale`` for the rendered height: 150 px
  is 75 px at 360p) Level I is taken to have landed. A sample without a box (Level I out of view, or
  missed) gives no f(t), and the next sample is not compared with it: the drone KEEPS WAITING -- the
  paper hovers "until the Level I UAV concludes landing" and has no other way out of State 1. The
  detector runs only at the samples while it waits (on the latest frame): the frames in between change
  no decision, and their YOLO forwards were most of a waiting episode's cost (the paper's loop detected
  once per command hold too).
* **site check** (``site_check``, a deviation for fault safety): a jump alone is weak evidence -- a
  false positive, a box swapping to another object or a detector glitch makes one too. With the check a
  track whose f(t) exceeds sigma is *pending*: it is done (Level I landed) once its box lies on a
  higher-priority site -- the box's bottom centre ``(x, y + h/2)`` (Level I's gear) back-projected
  through the drone's own pose (:attr:`~marl_land.policies.pose_estimator.PoseEstimator.T_world_camera`, the
  calibrated ``K`` / ``dist``) onto the ground (z = 0 in the paper lab) within ``site_radius`` of one of
  :attr:`LanderSpec.higher_sites` -- checked at that sample and every later one (a pending track keeps
  following its box). In the nominal flight the jump sample already shows Level I on its pad (the
  decision is not delayed); a box caught mid-drop lies too far (the gear above the ground) and is
  confirmed at the next sample.
* **several drones to wait for** (a world with more than two drones, :class:`LanderSpec.higher_sites`
  naming K of them): one f(t) per detected drone. The wait starts with the K most confident boxes; at
  each sample each open track is compared with its nearest kept box (pairs taken closest first), and a
  track whose f(t) exceeds sigma is done (that drone has landed; pending first, with the site check); a
  box left over (the most confident first) starts a new track while fewer than K were seen.
  The drone moves on when every track it started is done. With K = 1 this is exactly the rule above.
* **moving** (State 2): fly to the zone as in normal flight, detector off (the decision is made).
* **camera health and sensor faults** (``camera_check``, :mod:`marl_land.policies.camera_health`): a blank or
  frozen frame gives no detections, so its sample has no box (no f(t)); undecided, the drone hovers.
* **landing** / **landed**: descend onto the zone until the firmware cuts the motors.

``command_hold`` (the paper's 1 s delay after each velocity command, compensating the detector's
latency) in each state: *normal* and *moving* -- each velocity command is held ``command_hold`` before
the next is computed (arrival is checked only then); a detection in normal flight pre-empts the held
command and the zero command is sent at once (hovering sooner is the safe side). *waiting* -- the
command is constantly zero, so holding it changes nothing; the switch to moving computes the first
command at once. *takeoff* and *landing* are firmware manoeuvres (the Tello's ``takeoff`` / ``land``):
their climb / descent command is sent every control period, no hold.

=================  ========================================================================================
Agent files        ``agents/level2_paper_rule.yaml``; ``agents/level2_paper_oracle.yaml``
                   (``detector: oracle``)
Role               ``level_2``: a drone landing in a zone; it waits for every drone above it
Observation        ``"image"`` (the front camera, 360 x 480 x 3 uint8 in the paper lab),
                   ``"image_stamp"`` (1,) s, ``"imu"`` (9,) m/s, rad, rad/s, ``"height"`` (1,) m; with
                   ``detector: oracle`` also the PRIVILEGED ``"oracle_bbox"``
Action             ``(4,)`` in [-1, 1]: the Tello ``rc`` command ``[lr, fb, ud, yaw]`` (1.0 = 100 cm/s,
                   100 deg/s)
Parameters         :class:`PaperLanderParams`: m, s, m/s; pixels at 720 px image height (``sigma``)
Version history    0.1.0: the paper's rule and its oracle-detector variant. 0.2.0: the fault-safe
                   behaviours (``camera_check``, the height continued on the IMU, ``require_sighting``),
                   the site check, one f(t) per drone above, ``sample_period``, the detector run only
                   at the samples while waiting (the same decisions). Unreleased: assembled from the
                   lander's parts (the same flights: ``tests/runner/test_golden.py``)
=================  ========================================================================================

Parameters: ``agents/level2_paper_rule.yaml`` (:class:`PaperLanderParams`); ``detector: oracle`` reads the
PRIVILEGED ``oracle_bbox`` instead of running the detector (``agents/level2_paper_oracle.yaml``).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from pydantic import Field

from marl_land.policies.lander import (
    AvoidingLander,
    AvoidingLanderParams,
    DetectFn,
    Detection,
    LanderSpec,
    Parts,
)

__all__ = ["PaperLander", "PaperLanderParams"]


class PaperLanderParams(AvoidingLanderParams):
    """The paper's rule (``agents/level2_paper_rule.yaml``). SI units; pixels where stated."""

    dt: float = Field(1.5, gt=0.0)
    """Sampling interval of the box centre for f(t), s (the paper's Delta t, a value it does not give:
    one of its loops, the 1 s command hold plus detector and video latency)."""
    sample_period: float | None = Field(None, gt=0.0)
    """Time between samples, s (rounded so that ``dt`` is a whole number of them); f(t) compares each
    sample with the one ``dt`` before. None: ``dt``, consecutive samples, the paper's reading. A shorter
    period closes a blind spot of consecutive samples: a touch-down whose box moves by more than sigma but
    less than twice sigma, falling across a sample, gives two jumps under sigma and the drone waits to the
    limit. In the paper flight (``experiments/paper.yaml``: 97 px at 360p over the 0.7 s drop, sigma
    75 px) 1 of 13 take-off times 0.125 s apart did so at ``dt`` 1.5 s; with a period of 0.5 s some window
    of ``dt`` holds the whole drop whatever the phase."""
    sigma: float = Field(150.0, gt=0.0)
    """Landing threshold on f(t), pixels at 720 px image height (the paper: 150)."""
    site_check: bool = False
    """A track whose f(t) exceeds sigma is *pending*, not done, until its box lies on a higher-priority
    site (:attr:`site_radius`), checked at that sample and every later one. False: the paper's rule as
    published (done at the jump). A deviation from the paper for fault safety (a false positive or a box
    swap also makes a jump): on in the shipped agents; off by default, so that the defaults are the
    paper's values."""
    site_radius: float = Field(0.3, gt=0.0)
    """With ``site_check``: a box lies on a site when its bottom centre, back-projected through the
    drone's own pose onto the ground (z = 0), is within this of the site's centre, m. 0.3: half the
    paper lab's pad; over 10 randomised nominal flights Level I's box at the deciding sample lay 0.04-0.11
    m from the pad, and a box caught 0.15 s before touch-down (gear some 0.15 m up) 0.37 m."""
    detect_between_samples: bool = False
    """While waiting, run the detector on every new frame too, not only at the samples: the same
    decisions, at the cost of a YOLO forward per frame (``marl-land bench env`` sets it, for the speed
    target's setting: the detector on every new frame while the rule watches)."""


class PaperLander(AvoidingLander):
    """The paper's Level II policy (module docstring). Implements :class:`~marl_land.policies.base.Policy`.

    Args:
        spec: Level II's static spec.
        params: the rule's parameters (defaults: the paper's values).
        detector: replaces the YOLO detector (image -> ``[(box, confidence)]``); tests inject one.
        parts: parts used instead of its own (:class:`~marl_land.policies.lander.Parts`).
    """

    params: PaperLanderParams

    def __init__(
        self,
        spec: LanderSpec,
        params: PaperLanderParams | None = None,
        detector: DetectFn | None = None,
        parts: Parts | None = None,
    ) -> None:
        params = params or PaperLanderParams()
        self.sigma_px = params.sigma * spec.sigma_scale
        period = params.dt if params.sample_period is None else min(params.sample_period, params.dt)
        self._lag = max(1, round(params.dt / period))  # samples per dt: f(t) looks this many back
        self._sample_ticks = max(1, round(params.dt / self._lag / spec.control_dt))
        super().__init__(spec, params, detector, parts)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.tracks_max = max(1, len(self.spec.higher_sites))
        """How many drones this one waits for (K), hence at most this many tracks."""
        self.f: float | None = None
        self.jump_f: float | None = None
        """The largest f(t) above sigma of the wait, px (the jump a decision rests on; the site check may
        confirm it at a later sample, whose f is then small)."""
        self.kept: list[np.ndarray] = []
        self.centres: list[np.ndarray] = []
        # The open tracks' centres at their last samples, oldest first, up to dt back (None: that sample had
        # no box for it), whether each is pending (jumped by more than sigma, its box not yet seen on a
        # site: site_check) and how many tracks are done (that drone landed).
        self._samples: list[deque[np.ndarray | None]] = []
        self._pending: list[bool] = []
        self.tracks_done = 0
        self.site_distance: float | None = None
        self._next_sample = 0

    @property
    def centre(self) -> np.ndarray | None:
        """Centre of the best box of the latest frame, px (None: no box)."""
        return self.centres[0] if self.centres else None

    def _detection_due(self) -> bool:
        # While waiting the rule reads the boxes only at its samples, on the latest frame: the frames in
        # between need no detection (the same decisions; a YOLO forward per frame was most of the cost).
        return self.params.detect_between_samples or self.state != "waiting" or self.tick >= self._next_sample

    def _perceive(self, boxes: list[Detection], new_frame: bool) -> None:
        # Every kept box of the latest frame, best first (held between frames, like the image): the tracks
        # take their nearest, so that a second box elsewhere (a false positive) fakes no jump.
        self.kept = [b.astype(float) for b, _ in boxes]
        self.centres = [b[:2] for b in self.kept]

    def _start_waiting(self) -> None:
        self._samples = [self._history(c) for c in self.centres[: self.tracks_max]]
        self._pending = [False] * len(self._samples)
        self.tracks_done = 0
        self._next_sample = self.tick + self._sample_ticks

    def _history(self, centre: np.ndarray | None) -> deque[np.ndarray | None]:
        return deque([centre], maxlen=self._lag)

    def on_site(self, box: np.ndarray) -> bool:
        """Whether ``box``'s bottom centre, back-projected through the drone's own pose onto the ground
        (z = 0), lies within ``site_radius`` of a higher-priority drone's site (sets
        :attr:`site_distance`)."""
        x, y, _, h = (float(v) for v in box)
        origin, rays = self.pose.pixel_rays([(x, y + h / 2.0)])
        ray = rays[0]
        if ray[2] > -1e-6:
            self.site_distance = None  # at or above the horizon: not on the ground
            return False
        ground = origin + (-origin[2] / ray[2]) * ray
        sites = self.spec.higher_sites or (self.spec.pad,)
        self.site_distance = min(math.dist(ground[:2], site) for site in sites)
        return self.site_distance <= self.params.site_radius

    def _level1_landed(self) -> bool:
        if self.tick < self._next_sample:
            return False
        self._next_sample = self.tick + self._sample_ticks
        free = list(range(len(self.centres)))
        # Each open track with a centre at its last sample against its nearest box, the closest pairs first.
        pairs = sorted(
            (float(math.hypot(*(self.centres[j] - h[-1]))), i, j)
            for i, h in enumerate(self._samples)
            if h[-1] is not None
            for j in free
        )
        match: dict[int, int] = {}
        for _, i, j in pairs:
            if i not in match and j in free:
                match[i] = j
                free.remove(j)
        samples: list[deque[np.ndarray | None]] = []
        pending: list[bool] = []
        fs = []
        for i, history in enumerate(self._samples):
            # f(t) against the sample dt before (with sample_period None, the last one); none if that sample
            # had no box, or the track is younger than dt.
            before = history[0] if len(history) == self._lag else None
            if i in match and before is not None:
                j = match[i]
                f = float(math.hypot(*(self.centres[j] - before)))
                fs.append(f)
                if f > self.sigma_px:
                    self.jump_f = max(f, self.jump_f or 0.0)
                jumped = self._pending[i] or f > self.sigma_px
                # The paper: a jump means landed. With the site check, only once the box is on a site.
                if jumped and (not self.params.site_check or self.on_site(self.kept[j])):
                    self.tracks_done += 1  # that drone has landed: its track closes
                    continue
                pending.append(jumped)
            else:
                if i not in match:  # a sample without a box for this track: it takes one left over, if any
                    match[i] = free.pop(0) if free else -1
                pending.append(self._pending[i])
            history.append(self.centres[match[i]] if match[i] >= 0 else None)
            samples.append(history)
        # Boxes still left over: drones seen for the first time, while fewer than K were seen.
        while free and len(samples) + self.tracks_done < self.tracks_max:
            samples.append(self._history(self.centres[free.pop(0)]))
            pending.append(False)
        self._samples, self._pending = samples, pending
        if fs:
            self.f = max(fs)
        return not samples and self.tracks_done > 0

    def _report_extra(self) -> tuple[float | None, float | None]:
        return self.f, self.sigma_px

    def _debug_extra(self) -> dict[str, Any]:
        return {
            "box_centre": None if self.centre is None else self.centre.round(1).tolist(),
            "f": None if self.f is None else round(self.f, 2),
            "sigma_px": self.sigma_px,
            "tracks_open": len(self._samples),
            "tracks_done": self.tracks_done,
            "tracks_pending": sum(self._pending),
            "site_distance": None if self.site_distance is None else round(self.site_distance, 3),
        }
