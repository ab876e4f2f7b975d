"""The ``Policy`` protocol: what every decision-maker in marl_land offers.

A policy is built from its agent file's parameters and the agent's *static spec* (what the real drone
knows before flight: calibrated intrinsics, the tag map, pad and zone positions). At run time it sees only
its own observation, never simulator state, and returns the normalised ``rc`` action in [-1, 1]^4
(``[left/right, forward/back, up/down, yaw]``, docs/architecture.md). ``debug`` exposes internal state for
logging.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """Observation in, normalised ``rc`` action out."""

    debug: dict[str, Any]
    """What the policy is doing (state machine state, detections, ...), refreshed by every :meth:`act`."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (clear state; seed any randomness)."""

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The action for this observation: float32 array of shape (4,), each in [-1, 1]."""
