"""Agent files (``agents/*.yaml``) and the landing env's reward weights."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from marl_land import assets
from marl_land.config.common import FiniteFloat, NonNegFloat, PositiveFloat, _Spec


class RewardSpec(_Spec):
    """Reward weights of the landing environment (see :mod:`marl_land.envs.landing` for the terms)."""

    progress: FiniteFloat = 1.0
    """Per metre of 3D distance gained towards the own landing site."""
    landed_on_target: FiniteFloat = 10.0
    landed_off_target: FiniteFloat = -2.0
    crash: FiniteFloat = -10.0
    """Crash or leaving the arena."""
    contact: FiniteFloat = -5.0
    """Each new contact between the two drones (both get it)."""
    intrusion: FiniteFloat = -1.0
    """Per second Level II spends inside Level I's safety cylinder while Level I is airborne."""
    time: FiniteFloat = -0.05
    """Per second, until the drone is down."""
    safety_radius: PositiveFloat = 0.6
    """Horizontal radius of Level I's safety cylinder, m (its span 0.38 m plus a downwash margin)."""
    safety_above: NonNegFloat = 0.5
    """The cylinder reaches from the ground to this far above Level I, m (its downwash acts below it)."""


class AgentSpec(_Spec):
    """An agent file: which policy flies which role, with which parameters.

    ``params`` are validated by the policy's own parameter model (its errors are reported with the
    ``params.`` prefix and this file's name); ``calibration`` is a calibration file relative to
    ``agents/`` (or absolute), giving the intrinsics the policy is built with.
    """

    policy: str
    role: Literal["level_1", "level_2"]
    calibration: str | None = None
    params: dict = {}
    source: str = ""
    """The file this spec was loaded from (filled in by :func:`load_agent`)."""

    def calibration_path(self) -> Path | None:
        """Absolute path of the calibration file, or ``None``; a missing file is a ``ValueError``."""
        if self.calibration is None:
            return None
        path = Path(self.calibration).expanduser()
        if not path.is_absolute():
            path = assets.data_dir("agents") / path
        if not path.is_file():
            raise ValueError(f"{self.source or '<agent>'}: calibration: file not found: {path}")
        return path
