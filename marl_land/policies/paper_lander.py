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
        self.f: float | None = None
        self.centre: np.ndarray | None = None
        self._sample: np.ndarray | None = None  # box centre of the last sample, None: it had no box
        self._next_sample = 0

    def _perceive(self, boxes: list[Detection], new_frame: bool) -> None:
        # The best box of the latest frame (held between frames, like the image).
        self.centre = boxes[0][0][:2].astype(float) if boxes else None

    def _start_waiting(self) -> None:
        self._sample = self.centre
        self._next_sample = self.tick + self._sample_ticks

    def _level1_landed(self) -> bool:
        if self.tick < self._next_sample:
            return False
        self._next_sample = self.tick + self._sample_ticks
        previous, self._sample = self._sample, self.centre
        if previous is None or self.centre is None:
            return False  # a sample without a box: no f(t), keep waiting
        self.f = float(math.hypot(*(self.centre - previous)))
        return self.f > self.sigma_px

    def _debug_extra(self) -> dict[str, Any]:
        return {
            "box_centre": None if self.centre is None else self.centre.round(1).tolist(),
            "f": None if self.f is None else round(self.f, 2),
            "sigma_px": self.sigma_px,
        }
