"""The learned Level II baseline: a fast emulated training env's perception fit, PPO training and evaluation.

* :mod:`marl_land.baseline.fit` -- measures the real pipeline's perception errors (rendered episodes, the
  shipped detector, PnP) that :mod:`marl_land.baseline.emulated` emulates;
* :mod:`marl_land.baseline.parallel` -- the emulated env as a PettingZoo ``ParallelEnv`` (``level_2``);
* :mod:`marl_land.baseline.train` -- PPO (Stable-Baselines3) on the emulated env (through SuperSuit by
  default), evaluation;
* :mod:`marl_land.baseline.command` -- ``marl-land baseline {train,eval}``.

The run-time policy is :class:`marl_land.policies.learned.LearnedLander`. torch and SB3 are imported only
inside the functions that need them.
"""
