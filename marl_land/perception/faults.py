"""Perception faults injected into a policy: a detector outage, false-positive bursts, lost PnP fixes.

Perception runs inside a policy (its detector and its tag localisation), so these faults of a scenario
(:mod:`marl_land.envs.faults`) are not the environment's: whoever flies the policy wraps its perception
outputs. The Level II landers have the seam (:class:`~marl_land.policies.lander.Lander`'s
``perception_faults``): each new frame's kept detections pass through :meth:`PerceptionFaults.boxes`
and each PnP fix through :meth:`PerceptionFaults.fix`, with the policy's own clock (s since its reset:
the episode's time). The runner sets it from the episode's drawn faults
(:func:`marl_land.runner.episode.run_episode`).

Written here, not taken from a library: fault injection of this kind is specific to the pipeline it
breaks (a detector's box list, a PnP fix). False boxes are drawn from the fault's own seed, so an
episode stays a function of its seed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from marl_land.perception.pnp import NO_FIX, PoseFix

Detection = tuple[np.ndarray, float]
"""A kept detection: ``[x, y, w, h]`` (centre, pixels) float32 and its confidence."""

JITTER_PX = 2.0
"""Standard deviation of a false box's frame-to-frame jitter, px at 720 px image height."""


class PerceptionFaults:
    """The perception faults of one drone in one episode.

    Args:
        faults: the episode's drawn faults of this drone (``scenario["faults"]`` entries that happen, of
            kinds ``detector_outage``, ``false_positives``, ``pnp_loss``; others are ignored).
    """

    def __init__(self, faults: list[dict[str, Any]]) -> None:
        kinds = ("detector_outage", "false_positives", "pnp_loss")
        self.faults = [f for f in faults if f["happens"] and f["kind"] in kinds]
        # Each false-positive fault: its boxes in normalised image coordinates (centre x, y; width; aspect)
        # and confidences, drawn once; and the jitter's generator.
        self._false: dict[str, tuple[np.ndarray, np.ndarray, np.random.Generator]] = {}
        for f in self.faults:
            if f["kind"] == "false_positives":
                rng = np.random.default_rng(f["seed"])
                n = int(f["boxes"])
                lo, hi = f["size_px"]
                boxes = np.column_stack(
                    [
                        rng.uniform(0.1, 0.9, n),  # centre x / width
                        rng.uniform(0.15, 0.85, n),  # centre y / height
                        rng.uniform(lo, hi, n) / 720.0,  # width / height of the image
                        rng.uniform(0.4, 1.0, n),  # box height / box width
                    ]
                )
                c_lo, c_hi = f["confidence"]
                conf = rng.uniform(c_lo, c_hi, n)
                self._false[f["name"]] = (boxes, conf, rng)

    def _acting(self, t: float, kind: str) -> list[dict[str, Any]]:
        return [f for f in self.faults if f["kind"] == kind and f["start"] <= t < f["end"]]

    def boxes(self, t: float, boxes: list[Detection], image_size: tuple[int, int]) -> list[Detection]:
        """The detections a policy gets at time ``t`` (s) from a new frame of ``image_size`` (width,
        height px): none during an outage, plus the false boxes of a burst; highest confidence first."""
        if self._acting(t, "detector_outage"):
            return []
        width, height = image_size
        out = list(boxes)
        for f in self._acting(t, "false_positives"):
            norm, conf, rng = self._false[f["name"]]
            jitter = rng.normal(0.0, JITTER_PX * height / 720.0, (len(norm), 2))
            for (u, v, w, aspect), c, (du, dv) in zip(norm, conf, jitter, strict=True):
                bw = w * height
                box = np.array([u * width + du, v * height + dv, bw, bw * aspect], np.float32)
                out.append((box, float(c)))
        return sorted(out, key=lambda d: -d[1])

    def fix(self, t: float, fix: PoseFix) -> PoseFix:
        """The PnP fix a policy gets at time ``t`` (s): none while a ``pnp_loss`` acts."""
        return NO_FIX if self._acting(t, "pnp_loss") else fix

    def __bool__(self) -> bool:
        return bool(self.faults)
