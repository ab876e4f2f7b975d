"""What a real drone computes from its own sensors: AprilTag detection and tag-based pose.

Nothing here imports :mod:`marl_land.sim` or PyBullet: the inputs are images, camera parameters and a
tag map (see :mod:`marl_land.geometry`), exactly what a drone would have.
"""

from marl_land.perception.apriltag import TagDetection, TagDetector
from marl_land.perception.pnp import NO_FIX, Localizer, PoseFix

__all__ = ["NO_FIX", "Localizer", "PoseFix", "TagDetection", "TagDetector"]
