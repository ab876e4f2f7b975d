"""The ``Policy`` protocol: what every decision-maker in marl_land offers, and its typed per-step
:class:`Report`.

A policy is built from its agent file's parameters and the agent's *static spec* (what the real drone
knows before flight: calibrated intrinsics, the tag map, the sites of its own and of the drones above it).
At run time it sees only its own observation, never simulator state, and returns the normalised ``rc``
action in [-1, 1]^4 (``[left/right, forward/back, up/down, yaw]``, docs/architecture.md). :attr:`report`
says what it did, in fields the runner scores and the video annotates; ``debug`` adds free-form internals
for logging.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from marl_land.perception.pnp import PoseFix

Detection = tuple[np.ndarray, float]
"""One kept detection: ``(box [x, y, w, h] pixels, confidence)``."""


class PerceptionFaults(Protocol):
    """Detector and localiser faults, injected by the runner into a lander's perception (its
    ``perception_faults``; :class:`marl_land.perception.faults.PerceptionFaults` is the runner's)."""

    def boxes(self, t: float, boxes: list[Detection], image_size: tuple[int, int]) -> list[Detection]:
        """The kept detections that the faulty detector returns at policy time ``t`` (s)."""
        ...

    def fix(self, t: float, fix: PoseFix) -> PoseFix:
        """The PnP fix that the faulty localiser returns at policy time ``t`` (s)."""
        ...


@dataclass(frozen=True)
class Report:
    """What a policy did in its last :meth:`Policy.act` (the same name for every policy's fields).

    Attributes:
        state: its state machine's state (``takeoff``, ``normal``, ``waiting``, ``moving``, ``landing``,
            ``landed`` for the Level II landers; ``takeoff``, ``approach``, ``search``, ``servo``,
            ``lost``, ``final``, ``landed`` for Level I's tag follower, with ``detour`` and ``abort``
            under its stress behaviours).
        boxes: the kept detections it used this step (after NMS, best first; empty when it does not
            detect or saw nothing), pixels of its own image.
        decided_at: when it decided that every drone above it has landed, s since its reset (None: not
            yet, or it never decides).
        f_px: the paper's rule: the last f(t), pixels of its image (None before the first).
        sigma_px: the paper's rule: its landing threshold at its image size, pixels.
        camera_ok: the Level II landers with ``camera_check``: whether its latest new frame was usable
            (neither blank nor stale); True for policies that do not check.
        detected: whether its detector ran this step, on its latest frame (``boxes`` are then that
            frame's). A rule may skip frames it does not need: the paper's rule, while it waits, detects
            only at its samples.
    """

    state: str
    boxes: tuple[Detection, ...] = ()
    decided_at: float | None = None
    f_px: float | None = None
    sigma_px: float | None = None
    camera_ok: bool = True
    detected: bool = False


@runtime_checkable
class Policy(Protocol):
    """Observation in, normalised ``rc`` action out."""

    detects: bool
    """Whether it runs a drone detector whose hits and misses are worth scoring (the runner's detector
    figures count only such policies)."""

    report: Report
    """What it did in its last :meth:`act` (before the first: its initial state)."""

    debug: dict[str, Any]
    """Internals for logging (estimates, tracks, ...), refreshed by every :meth:`act`."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (clear state; seed any randomness)."""

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The action for this observation: float32 array of shape (4,), each in [-1, 1]."""
