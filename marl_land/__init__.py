"""marl_land: vision-based multi-UAV landing with collision avoidance in PyBullet.

``marl_land.parallel_env(**kwargs)`` (PettingZoo ``ParallelEnv``) and ``marl_land.env(**kwargs)`` (AEC) build
the two-drone landing scene; see :mod:`marl_land.env.landing` for spaces, rewards and arguments.
``marl_land.single_agent_env(role, **kwargs)`` is one role as a Gymnasium env for single-agent learners.
"""

from typing import Any

from marl_land import env

__version__ = "0.1.0"
__all__ = ["__version__", "env", "parallel_env", "single_agent_env"]


def parallel_env(**kwargs: Any) -> Any:
    """The landing scene as a PettingZoo ``ParallelEnv`` (:func:`marl_land.env.landing.parallel_env`)."""
    from marl_land.env.landing import parallel_env as make

    return make(**kwargs)


def single_agent_env(role: str = "level_2", **kwargs: Any) -> Any:
    """One role as a ``gymnasium.Env``, the other flown by its agent file (see ``env/single_agent.py``)."""
    from marl_land.env.single_agent import single_agent_env as make

    return make(role=role, **kwargs)
