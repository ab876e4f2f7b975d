"""marl_land: vision-based multi-UAV landing with collision avoidance in PyBullet."""

__version__ = "0.1.0"
