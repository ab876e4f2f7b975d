"""Level II without collision avoidance: take off, fly straight to the zone and land, ignoring Level I.

The baseline risk the paper addresses: with no communication and no look-out, Level II's descent onto
its zone can meet Level I's descent onto the adjacent pad (downwash, contact). States
(``debug["state"]``): ``takeoff -> normal -> landing -> landed``; flight, localisation and landing are
those of every Level II lander (:mod:`marl_land.policies.lander`). No detector runs.

=================  ========================================================================================
Agent file         ``agents/level2_no_avoidance.yaml``
Role               ``level_2``: a drone landing in a zone (it waits for nobody: the baseline without
                   avoidance)
Observation        ``"image"`` (the front camera, 360 x 480 x 3 uint8 in the paper lab),
                   ``"image_stamp"`` (1,) s, ``"imu"`` (9,) m/s, rad, rad/s, ``"height"`` (1,) m
Action             ``(4,)`` in [-1, 1]: the Tello ``rc`` command ``[lr, fb, ud, yaw]`` (1.0 = 100 cm/s,
                   100 deg/s)
Parameters         :class:`NoAvoidanceParams`: m, s, m/s
Version history    0.1.0: first release. Unreleased: assembled from the lander's parts
=================  ========================================================================================
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from marl_land.policies.lander import Lander, LanderParams, LanderSpec

__all__ = ["NoAvoidanceLander", "NoAvoidanceParams"]


class NoAvoidanceParams(LanderParams):
    """Flight parameters only (see :class:`~marl_land.policies.lander.LanderParams`)."""


class NoAvoidanceLander(Lander):
    """Flies to its zone and lands. Implements :class:`~marl_land.policies.base.Policy`."""

    params: NoAvoidanceParams

    def __init__(self, spec: LanderSpec, params: NoAvoidanceParams | None = None) -> None:
        super().__init__(spec, params or NoAvoidanceParams())

    def _step(self, observation: Mapping[str, np.ndarray], new_frame: bool) -> np.ndarray:
        if self.state == "takeoff":
            return self._takeoff()
        if self.state == "normal":
            rc = self._cruise(self.spec.zone)
            if rc is not None:
                return rc
            self.state = "landing"
        if self.state == "landing":
            return self._land()
        return np.zeros(4)  # landed
