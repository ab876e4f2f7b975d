"""Whether the front camera's pictures can be used: blank and stale frames (a part of the landers).

A new frame is *unusable* when it is *blank* (featureless: the spread of its :data:`BLANK_BLOCK` px block
means is under :data:`BLANK_SPREAD` grey levels, e.g. a black frame) or *stale*: the picture has not changed
for :data:`STALE_TIME` although the policy commanded motion all along (a horizontal, yaw or climb stick of at
least :data:`MOTION_STICK`: at 0.1 m/s the camera moves 5 cm in that time, which changes the picture); a
frozen decoder. Once stale, identical frames stay stale until one that differs arrives. Identical frames
otherwise are usable: the sim has no pixel noise by default, so a hovering drone watching a resting Level I
sees identical frames. The test rests on the policy's own commands (:meth:`CameraHealth.commanded`), not the
IMU: a biased IMU velocity would make a hover look like motion.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BLANK_BLOCK", "BLANK_SPREAD", "MOTION_STICK", "STALE_TIME", "CameraHealth"]

BLANK_SPREAD = 3.0
"""A new frame whose 20 x 20 px block means (grey: the mean over channels) span less than this many grey
levels is blank (featureless: a black frame; a lit scene spans tens of levels)."""
BLANK_BLOCK = 20
"""Block size of the blank check, px (block means average pixel noise out)."""
MOTION_STICK = 0.1
"""A command with a horizontal or yaw stick, or a climb, of at least this (rc units: 10 cm/s, 10 deg/s)
moves the camera: a picture unchanged for :data:`STALE_TIME` under it is stale."""
STALE_TIME = 0.5
"""How long the picture must stay unchanged under commanded motion to be stale, s."""


class CameraHealth:
    """The latest new frame's verdict (module docstring): :attr:`ok` and :attr:`fault` (None, ``"blank"``
    or ``"stale"``)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """A healthy camera that has shown nothing yet."""
        self.ok = True
        self.fault: str | None = None
        self._last_image: np.ndarray | None = None
        self._distinct_at = 0.0  # when the last distinct picture arrived, s
        self._motion_since: float | None = None  # since when motion has been commanded without a break

    def check(self, image: np.ndarray, t: float) -> bool:
        """Judge a new frame (H, W, C uint8) at policy time ``t`` (s); returns :attr:`ok`."""
        same = self._last_image is not None and np.array_equal(image, self._last_image)
        if not same:
            self._last_image = image.copy()
            self._distinct_at = t
            b = BLANK_BLOCK
            h, w = image.shape[0] // b * b, image.shape[1] // b * b
            blocks = image[:h, :w].reshape(h // b, b, w // b, b, -1).mean(axis=(1, 3, 4))
            blank = float(blocks.max() - blocks.min()) < BLANK_SPREAD
            self.fault = "blank" if blank else None
        elif (
            self.fault is None
            and self._motion_since is not None
            and self._motion_since <= self._distinct_at
            and t - self._distinct_at >= STALE_TIME
        ):
            self.fault = "stale"  # unchanged under commanded motion; until a frame that differs
        self.ok = self.fault is None
        return self.ok

    def commanded(self, rc: np.ndarray, t: float) -> None:
        """Note the ``rc`` command (clipped, ``[lr, fb, ud, yaw]``) sent at time ``t`` (s)."""
        moving = max(abs(float(rc[0])), abs(float(rc[1])), abs(float(rc[3])), float(rc[2])) >= MOTION_STICK
        if not moving:
            self._motion_since = None
        elif self._motion_since is None:
            self._motion_since = t
