"""Level II, the paper's rule: YOLO + NMS, hover on a detection, move on when the box jumps by sigma.

Section II-C and III of the paper, as a state machine (``debug["state"]``)::

    takeoff -> normal --(Level I detected)--> waiting --(f(t) > sigma)--> moving -> landing -> landed
                 |                                                                  ^
                 +-----------------(zone reached, Level I never seen)---------------+

* **takeoff**: on the ground for ``takeoff_delay``, then climb to ``cruise_height``.
* **normal** flight: P-control of the x, y velocity towards the landing zone, saturated at
  ``cruise_speed`` (the paper's Fig. 8: "proportional to the difference between current and expected
  position"), at the take-off height; the detector (NMS 0.5 / 0.4) runs on each new frame. Reaching the
  zone without a detection, it lands (the paper's "otherwise it keeps tracking the iterative images and
  moves to the landing zone"); a detection during that descent still switches to waiting.
* **waiting** (State 1): on the first kept detection it sends 0 cm/s on every stick (``rc`` zeros: the
  firmware hovers) and samples the centre ``(x, y)`` of the best (highest-confidence) box every ``dt``
  seconds, the first sample being the detection that started the wait. Between consecutive samples that
  both have a box, ``f(t) = sqrt((x(t+dt) - x(t))^2 + (y(t+dt) - y(t))^2)``; when ``f(t) > sigma``
  (``sigma`` px at 720p, times ``sigma_scale`` for the rendered height: 150 px is 75 px at 360p) Level I
  is taken to have landed. A sample without a box (Level I out of view, or missed) gives no f(t), and
  the next sample is not compared with it: the drone KEEPS WAITING -- the paper hovers "until the Level I
  UAV concludes landing" and has no other way out of State 1.
* **several drones to wait for** (a world with more than two drones, :class:`LanderSpec.higher_sites`
  naming K of them): one f(t) per detected drone. Each sample takes the K most confident boxes; each
  open track is compared with its nearest box (pairs taken closest first), and a track whose f(t) exceeds
  sigma is done (that drone has landed); a box left over starts a new track while fewer than K were seen.
  The drone moves on when every track it started is done. With K = 1 this is exactly the rule above.
* **moving** (State 2): fly to the zone as in normal flight, detector off (the decision is made).
* **landing** / **landed**: descend onto the zone until the firmware cuts the motors.

``command_hold`` (the paper's 1 s delay after each velocity command, compensating the detector's
latency) in each state: *normal* and *moving* -- each velocity command is held ``command_hold`` before
the next is computed (arrival is checked only then); a detection in normal flight pre-empts the held
command and the zero command is sent at once (hovering sooner is the safe side). *waiting* -- the
command is constantly zero, so holding it changes nothing; the switch to moving computes the first
command at once. *takeoff* and *landing* are firmware manoeuvres (the Tello's ``takeoff`` / ``land``):
their climb / descent command is sent every control period, no hold.

Parameters: ``agents/level2_paper_rule.yaml`` (:class:`PaperLanderParams`); ``detector: oracle`` reads the
PRIVILEGED ``oracle_bbox`` instead of running the detector (``agents/level2_paper_oracle.yaml``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field

from marl_land.policies.lander import AvoidingLander, DetectFn, DetectingLanderParams, Detection, LanderSpec

__all__ = ["PaperLander", "PaperLanderParams"]


class PaperLanderParams(DetectingLanderParams):
    """The paper's rule (``agents/level2_paper_rule.yaml``). SI units; pixels where stated."""

    dt: float = Field(1.5, gt=0.0)
    """Sampling interval of the box centre for f(t), s (the paper's Delta t, a value it does not give:
    one of its loops, the 1 s command hold plus detector and video latency)."""
    sigma: float = Field(150.0, gt=0.0)
    """Landing threshold on f(t), pixels at 720 px image height (the paper: 150)."""


class PaperLander(AvoidingLander):
    """The paper's Level II policy (module docstring). Implements :class:`~marl_land.policies.base.Policy`.

    Args:
        spec: Level II's static spec.
        params: the rule's parameters (defaults: the paper's values).
        detector: replaces the YOLO detector (image -> ``[(box, confidence)]``); tests inject one.
    """

    params: PaperLanderParams

    def __init__(
        self, spec: LanderSpec, params: PaperLanderParams | None = None, detector: DetectFn | None = None
    ) -> None:
        params = params or PaperLanderParams()
        self.sigma_px = params.sigma * spec.sigma_scale
        self._sample_ticks = max(1, round(params.dt / spec.control_dt))
        super().__init__(spec, params, detector)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.tracks_max = max(1, len(self.spec.higher_sites))
        """How many drones this one waits for (K), hence at most this many tracks."""
        self.f: float | None = None
        self.centres: list[np.ndarray] = []
        # The open tracks' centres at their last sample (None: that sample had no box for it) and how many
        # tracks are done (their f(t) exceeded sigma: that drone landed).
        self._samples: list[np.ndarray | None] = []
        self.tracks_done = 0
        self._next_sample = 0

    @property
    def centre(self) -> np.ndarray | None:
        """Centre of the best box of the latest frame, px (None: no box)."""
        return self.centres[0] if self.centres else None

    def _perceive(self, boxes: list[Detection], new_frame: bool) -> None:
        # The K best boxes of the latest frame (held between frames, like the image).
        self.centres = [b[:2].astype(float) for b, _ in boxes[: self.tracks_max]]

    def _start_waiting(self) -> None:
        self._samples = list(self.centres[: self.tracks_max])
        self.tracks_done = 0
        self._next_sample = self.tick + self._sample_ticks

    def _level1_landed(self) -> bool:
        if self.tick < self._next_sample:
            return False
        self._next_sample = self.tick + self._sample_ticks
        free = list(range(len(self.centres)))
        # Each open track with a centre against its nearest box, the closest pairs first.
        pairs = sorted(
            (float(math.hypot(*(self.centres[j] - c))), i, j)
            for i, c in enumerate(self._samples)
            if c is not None
            for j in free
        )
        match: dict[int, tuple[float, int]] = {}
        for f, i, j in pairs:
            if i not in match and j in free:
                match[i] = (f, j)
                free.remove(j)
        samples: list[np.ndarray | None] = []
        fs = []
        for i, _ in enumerate(self._samples):
            if i in match:
                f, j = match[i]
                fs.append(f)
                if f > self.sigma_px:
                    self.tracks_done += 1  # that drone has landed: its track closes
                    continue
                samples.append(self.centres[j])
            else:
                # A sample without a box for this track: no f(t); it takes a box left over, if any.
                samples.append(self.centres[free.pop(0)] if free else None)
        # Boxes still left over: drones seen for the first time, while fewer than K were seen.
        while free and len(samples) + self.tracks_done < self.tracks_max:
            samples.append(self.centres[free.pop(0)])
        self._samples = samples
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
        }
