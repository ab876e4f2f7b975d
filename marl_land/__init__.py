"""marl_land: vision-based multi-UAV landing with collision avoidance in PyBullet.

``marl_land.parallel_env(**kwargs)`` (PettingZoo ``ParallelEnv``) and ``marl_land.env(**kwargs)`` (AEC) build
the landing scene (the paper lab's two drones, or a world's N); see :mod:`marl_land.envs.landing` for spaces,
rewards and arguments.
``marl_land.single_agent_env(role, **kwargs)`` is one drone as a Gymnasium env for single-agent learners;
``import marl_land`` registers the paper lab's two with Gymnasium:
``gymnasium.make("marl_land/Level2Landing-v0")`` (the learner flies Level II) and
``"marl_land/Level1Landing-v0"`` (Level I), keyword arguments as
:class:`~marl_land.single_agent.SingleAgentLandingEnv`'s.
"""

from typing import Any

__version__ = "0.2.0"
__all__ = ["GYM_IDS", "__version__", "env", "parallel_env", "single_agent_env"]

GYM_IDS = {"level_1": "marl_land/Level1Landing-v0", "level_2": "marl_land/Level2Landing-v0"}
"""Gymnasium ids of the single-agent views (drone name -> id); registered on import."""


def env(**kwargs: Any) -> Any:
    """The landing scene as a PettingZoo AEC env, with the clip and order-enforcing wrappers
    (:func:`marl_land.envs.landing.env`)."""
    from marl_land.envs.landing import env as make

    return make(**kwargs)


def parallel_env(**kwargs: Any) -> Any:
    """The landing scene as a PettingZoo ``ParallelEnv`` (:func:`marl_land.envs.landing.parallel_env`)."""
    from marl_land.envs.landing import parallel_env as make

    return make(**kwargs)


def single_agent_env(role: str = "level_2", **kwargs: Any) -> Any:
    """One drone as a ``gymnasium.Env``, the others flown by their agent files
    (:mod:`marl_land.single_agent`)."""
    from marl_land.single_agent import single_agent_env as make

    return make(role=role, **kwargs)


def _register_gymnasium() -> None:
    import gymnasium

    for role, env_id in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id, entry_point="marl_land.single_agent:SingleAgentLandingEnv", kwargs={"role": role}
            )


_register_gymnasium()
