"""The emulated training env's Level I: a SCRIPTED ground-truth mission, with optional stress behaviours.

TRAINING ONLY, PRIVILEGED by construction: :class:`ScriptedLevel1` reads Level I's true pose from ``infos``
(as :mod:`marl_land.scripted` does for demos) and flies take-off to a random cruise height, a transit to a
random point near the pad at a random speed, a hover of random length, a descent at a random speed, then a
final drop at a random speed from a random height, and lands. The ranges cover the tag follower's parameters
(``agents/level1_tag_follower.yaml``) and the experiments' overrides. Optionally (:class:`Level1Stress`) it
also flies the tag follower's stress behaviours of ``agents/level1_stress.yaml``: a hold over the pad
before the descent, one aborted landing (down to the abort height, back up to cruise, a second approach)
and a detour through waypoints at cruise height.

Frames: world ENU (z up), metres, seconds, radians; actions the Tello ``rc`` command in [-1, 1].
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from marl_land.config import (
    FiniteFloat,
    NonNegFloat,
    as_range,
)
from marl_land.scripted import waypoint_rc, yaw_of

__all__ = ["Level1Stress", "ScriptedLevel1"]

Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class Level1Stress(BaseModel):
    """Stress behaviours of the scripted Level I (:class:`ScriptedLevel1`), the emulated counterparts of
    the tag follower's (:class:`~marl_land.policies.tag_follower.TagFollowerParams`,
    ``agents/level1_stress.yaml``, ``experiments/compare_stress.yaml``). Each is drawn per episode from
    Level I's generator; the defaults are off. Frames: world ENU, metres, seconds; heights are Level I's
    height sensor (above the surface below)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    hold_before_descent: tuple[NonNegFloat, NonNegFloat] = (0.0, 0.0)
    """``[low, high]`` (or one value), s: hover centred over the pad this long, drawn uniformly, before the
    first descent (added to the mission's own random hover)."""
    abort_probability: Probability = 0.0
    """Chance per episode of one aborted landing: descend to ``abort_height``, climb back to the cruise
    height over the pad, approach again and land."""
    abort_height: Annotated[float, Field(gt=0.0, lt=0.8, allow_inf_nan=False)] = 0.3
    """Lowest point of the aborted landing, m (below the lowest cruise height, 0.8 m)."""
    detour: list[tuple[FiniteFloat, FiniteFloat]] = []
    """Waypoints ``(x, y)``, world frame, m, flown in order at cruise height after the take-off and before
    the approach to the pad (e.g. across Level II's view)."""
    detour_probability: Probability = 1.0
    """Chance per episode that the detour is flown."""

    @field_validator("hold_before_descent", mode="before")
    @classmethod
    def _scalar_is_a_range(cls, value: Any) -> Any:
        return as_range(value)  # the scenario specs' convention: a scalar fixes the value

    @field_validator("hold_before_descent", mode="after")
    @classmethod
    def _ordered(cls, value: tuple[float, float]) -> tuple[float, float]:
        if value[0] > value[1]:
            raise ValueError(f"low {value[0]} exceeds high {value[1]}")
        return value


class ScriptedLevel1:
    """Level I's PRIVILEGED training mission: ground-truth waypoint flying (see the module docstring).

    Each :meth:`reset` draws: cruise height U(0.8, 1.6) m, transit speed U(0.2, 0.6) m/s, aim point the pad
    centre + N(0, 0.04) m per axis, hover U(0, 3) s, descent speed U(0.1, 0.35) m/s, final-drop height
    U(0.3, 0.5) m and speed U(0.3, 1.0) m/s. With ``stress`` (:class:`Level1Stress`) it then draws, in this
    order, the hold over the pad (s), whether it aborts a landing and whether it flies the detour; without
    (None) it draws nothing more, so the default mission consumes the generator exactly as before.

    Phases (:attr:`phase`)::

        takeoff -> [detour] -> transit -> hover -> descend -> final (-> landed by the firmware)
                                  ^                   |         |
                                  +----- abort <------+---------+  (once, at abort_height)

    Args:
        pad: Level I's pad centre ``(x, y)``, world frame, m.
        stress: the stress behaviours; None: off.
    """

    DETOUR_TOLERANCE = 0.15
    """A detour waypoint counts as reached this close (horizontally), m (the tag follower's
    ``approach_tolerance``)."""

    def __init__(self, pad: tuple[float, float], stress: Level1Stress | None = None) -> None:
        self.pad = np.asarray(pad, dtype=float)
        self.stress = stress
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        """Draw a new mission; phase ``takeoff``."""
        self.cruise = float(rng.uniform(0.8, 1.6))
        self.speed = float(rng.uniform(0.2, 0.6))
        self.aim = self.pad + np.clip(rng.normal(0.0, 0.04, 2), -0.1, 0.1)
        self.hover = float(rng.uniform(0.0, 3.0))
        self.descent = float(rng.uniform(0.1, 0.35))
        self.final_height = float(rng.uniform(0.3, 0.5))
        self.final_speed = float(rng.uniform(0.3, 1.0))
        self.hold = 0.0
        """This episode's hold over the pad before the first descent, s."""
        self.abort_height = 0.0
        """The aborted landing's lowest point, m (height sensor)."""
        self.abort_pending = False
        """True until this episode's aborted landing has begun (False: none this episode)."""
        self.detour: list[np.ndarray] = []
        """This episode's detour waypoints still to fly, world ``(x, y)``, m."""
        if (st := self.stress) is not None:
            self.hold = float(rng.uniform(*st.hold_before_descent))
            self.abort_height = st.abort_height
            self.abort_pending = bool(rng.uniform() < st.abort_probability)
            if rng.uniform() < st.detour_probability:
                self.detour = [np.array(w, dtype=float) for w in st.detour]
        self.phase = "takeoff"
        self._hover_until = math.inf

    def rc(self, info: Mapping[str, Any], height: float) -> np.ndarray:
        """The ``rc`` command from Level I's true ``info`` (pose, time) and its height sensor, m."""
        pos = np.asarray(info["pose"]["position"], dtype=float)
        yaw = yaw_of(tuple(info["pose"]["quaternion"]))
        t = float(info["time"])
        target = np.array([self.aim[0], self.aim[1], pos[2] + (self.cruise - height)])
        if self.phase == "takeoff":
            rc = waypoint_rc(pos, yaw, [pos[0], pos[1], target[2]], gain=1.5, max_rc=0.5)
            rc[2] = max(rc[2], 0.5) if height < 0.05 else rc[2]  # above the firmware's take-off threshold
            if abs(self.cruise - height) < 0.05:
                self.phase = "detour" if self.detour else "transit"
            return rc
        if self.phase == "detour":
            while self.detour and math.hypot(*(self.detour[0] - pos[:2])) < self.DETOUR_TOLERANCE:
                self.detour.pop(0)
            if self.detour:
                waypoint = [self.detour[0][0], self.detour[0][1], target[2]]
                return waypoint_rc(pos, yaw, waypoint, gain=1.2, max_rc=self.speed)
            self.phase = "transit"
        if self.phase in ("descend", "final") and self.abort_pending and height <= self.abort_height:
            self.abort_pending = False
            self.phase = "abort"
        if self.phase == "abort":  # a go-around: straight back up to cruise over the pad, then re-approach
            rc = waypoint_rc(pos, yaw, target, gain=1.5, max_rc=0.5)
            if abs(self.cruise - height) < 0.05:
                self.phase = "transit"
            return rc
        if self.phase == "transit":
            rc = waypoint_rc(pos, yaw, target, gain=1.2, max_rc=self.speed)
            if math.hypot(*(self.aim - pos[:2])) < 0.05:
                self.phase, self._hover_until = "hover", t + self.hover + self.hold
                self.hold = 0.0  # the hold is flown once, before the first descent
            return rc
        rc = waypoint_rc(pos, yaw, target, gain=1.2, max_rc=0.3)
        if self.phase == "hover":
            if t >= self._hover_until:
                self.phase = "descend"
            return rc
        if self.phase == "descend" and height < self.final_height:
            self.phase = "final"
        rc[2] = -(self.descent if self.phase == "descend" else self.final_speed)
        return rc
