"""The environment: the PettingZoo landing scene (:mod:`marl_land.envs.landing`) and the drones' sensors
(:mod:`marl_land.envs.sensors`). The factories are :func:`marl_land.env` (AEC) and
:func:`marl_land.parallel_env`.
"""
