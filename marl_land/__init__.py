"""marl_land: vision-based multi-UAV landing with collision avoidance in PyBullet.

``marl_land.parallel_env(**kwargs)`` (PettingZoo ``ParallelEnv``) and ``marl_land.env(**kwargs)`` (AEC) build
the two-drone landing scene; see :mod:`marl_land.env.landing` for spaces, rewards and arguments.
"""

from typing import Any

from marl_land import env

__version__ = "0.1.0"
__all__ = ["__version__", "env", "parallel_env"]


def parallel_env(**kwargs: Any) -> Any:
    """The landing scene as a PettingZoo ``ParallelEnv`` (:func:`marl_land.env.landing.parallel_env`)."""
    from marl_land.env.landing import parallel_env as make

    return make(**kwargs)
