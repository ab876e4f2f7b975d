"""The emulated Level II training env as a PettingZoo ``ParallelEnv`` (TRAINING ONLY, PRIVILEGED).

This environment wraps :class:`~marl_land.baseline.emulated.EmulatedLandingEnv` (by composition: the scene,
the scripted Level I, the emulated perception, the rewards and the episode summary are all that env's), so
that training speaks the same PettingZoo API as the rendered :class:`~marl_land.envs.landing.LandingEnv`
that the comparison flies. SuperSuit turns it into a Stable-Baselines3 ``VecEnv``
(``supersuit.pettingzoo_env_to_vec_env_v1`` then ``supersuit.concat_vec_envs_v1``;
:func:`marl_land.baseline.train.make_vec_env`).

TRAINING ONLY, and PRIVILEGED by construction, like the env it wraps: Level I flies a scripted
ground-truth mission and Level II's PnP fixes and detections are emulated from the true poses and the true
box (:mod:`marl_land.baseline.emulated`). The learned policy is *evaluated* through the real rendered
pipeline (``marl-land run`` / ``marl-land compare`` with ``agents/level2_ppo.yaml``).

=====================  ===================================================================================
Import                 ``from marl_land.baseline.parallel import parallel_env``
Actions                continuous
Parallel API           yes
Manual control         no
Agents                 ``agents = ["level_2"]`` (Level I is the scripted mission inside, not an agent)
Agents count           1
Action shape           ``(3,)``; ``(1,)`` for an agent with ``action: decision``
Action values          ``[-1, 1]``: world-frame velocity ``(vx, vy)`` x ``max_speed``, ``vz`` x
                       ``land_speed`` (m/s), held one decision period (``command_hold`` s); decision:
                       positive commits (fly to the zone and land), else hover at the vantage point
Observation shape      ``(n,)``, n the length of the agent's ``feature_set``
                       (:func:`~marl_land.policies.learned.feature_names`)
Observation values     ``[-10, 10]`` (float32; the features are O(1) and clipped)
=====================  ===================================================================================

One ``step`` is one decision period of Level II (the take-off is flown inside ``reset``). The reward is the
emulated env's (the landing env's ``level_2`` reward with :data:`~marl_land.baseline.emulated.TRAIN_REWARD`
summed over the period, plus :data:`~marl_land.baseline.emulated.EARLY_LANDING`). ``level_2`` terminates
when it has landed, crashed or left the arena and is truncated at ``max_time``; it is then removed from
``agents`` (the episode is over: ``agents == []`` until the next ``reset``). The final step's info has
``"episode_summary"`` (:meth:`~marl_land.baseline.emulated.EmulatedLandingEnv.summary`) and
``"TimeLimit.truncated"`` (True when the episode was cut at ``max_time``, not ended by the drone): the key
Stable-Baselines3's own ``VecEnv`` wrappers set, so that PPO bootstraps the value at the time limit through
SuperSuit too.

Arguments (keyword; the fields of :class:`~marl_land.baseline.emulated.EmulatedEnvConfig`, or one such
object as the first argument):

=================  ========================================================================================
``agent``          Level II's agent file (name, path or :class:`~marl_land.config.AgentSpec`;
                   ``policy: learned_lander``), default ``"level2_ppo"``: features, actions, decision period
``world``          world name or path, default ``"paper_lab"``
``scenario``       episode randomisation (mapping or :class:`~marl_land.config.ScenarioSpec`); None:
                   ``compare_level2``'s (Level I take-off delay, start jitter, wind, image latency)
``reward``         reward weights (mapping or :class:`~marl_land.config.RewardSpec`); None: ``TRAIN_REWARD``
``max_time``       episode limit, s (default 60)
``errors``         the perception error model
                   (:class:`~marl_land.baseline.emulated_perception.PerceptionErrors`); None: the fit to
                   the real pipeline, ``FIT``
``early_landing``  reward when Level II touches down before Level I has landed (``EARLY_LANDING``)
``level1_stress``  the scripted Level I's stress behaviours (hold over the pad, aborted landing, detour:
                   :class:`~marl_land.baseline.scripted_level1.Level1Stress` or its mapping); None: off
``watch_reward``   reward per second while Level I is airborne and in Level II's image (``WATCH_REWARD``: 0)
``render_mode``    must be None: the env does not render (that is its point)
=================  ========================================================================================

Seeding: ``reset(seed=s)`` seeds the wrapped env's generator (gymnasium semantics): the same ``s`` gives the
same episode; ``reset()`` without a seed draws the next episode from that generator. A pickled copy (SuperSuit
makes its copies with cloudpickle) is a fresh env built from the same arguments, with its own PyBullet
world and an unseeded generator.

Frames: world ENU (z up), metres, seconds, radians; boxes ``[x, y, w, h]`` centre form, pixels.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from marl_land.baseline.emulated import EmulatedEnvConfig, EmulatedLandingEnv

__all__ = ["AGENT", "EmulatedLandingParallelEnv", "parallel_env"]

AGENT = "level_2"
"""The one PettingZoo agent: the learned Level II."""


class EmulatedLandingParallelEnv(ParallelEnv):
    """The emulated Level II training env as a PettingZoo ``ParallelEnv`` (module docstring).

    :param config: the env's arguments (:class:`~marl_land.baseline.emulated.EmulatedEnvConfig`; None: the
        defaults).
    :param render_mode: None (the env does not render).
    :param fields: fields of :class:`~marl_land.baseline.emulated.EmulatedEnvConfig` to set (the module's
        argument table), over ``config``'s.

    Attributes:
        env: the wrapped :class:`~marl_land.baseline.emulated.EmulatedLandingEnv` (Gymnasium).
    """

    metadata = {"name": "marl_land_emulated_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self, config: EmulatedEnvConfig | None = None, render_mode: str | None = None, **fields: Any
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: the emulated env does not render, got {render_mode!r}")
        self.render_mode = None
        self.env = EmulatedLandingEnv(config, **fields)
        self.possible_agents: list[str] = [AGENT]
        self.agents: list[str] = []
        self.observation_spaces = {AGENT: self.env.observation_space}
        self.action_spaces = {AGENT: self.env.action_space}

    # ------------------------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        """Only the constructor's arguments: a PyBullet client cannot be copied (SuperSuit's
        ``concat_vec_envs_v1`` makes its copies with cloudpickle), so each copy builds its own world."""
        return {"config": self.env.config}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """A fresh env from the saved arguments (unseeded: seed it with ``reset(seed=...)``)."""
        self.__init__(state["config"])  # type: ignore[misc]

    # ------------------------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gym.spaces.Box:
        """The feature vector's space (float32, ``(n,)`` for the agent's ``feature_set``, +-10); the same
        object always."""
        return self.observation_spaces[self._check(agent)]

    def action_space(self, agent: str) -> gym.spaces.Box:
        """``Box(-1, 1, (3,), float32)``, the velocity action (``(1,)``: the decision action); the same object
        each call."""
        return self.action_spaces[self._check(agent)]

    def _check(self, agent: str) -> str:
        if agent not in self.possible_agents:
            raise KeyError(f"unknown agent {agent!r}; possible agents: {self.possible_agents}")
        return agent

    # ---------------------------------------------------------------------------------- PettingZoo API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode (the take-off is flown here); returns ``({"level_2": obs}, {"level_2": info})``.

        Args:
            seed: seeds the episode generator (None: the next episode of the current one).
            options: passed on to the wrapped env (which takes none).
        """
        obs, info = self.env.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        return {AGENT: obs}, {AGENT: info}

    def step(
        self, actions: Mapping[str, np.ndarray]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """One decision period (``command_hold`` s of simulated time).

        Args:
            actions: ``{"level_2": action}``, the action a float array ``(3,)`` (or ``(1,)``) in [-1, 1].

        Returns:
            observations, rewards, terminations, truncations, infos: dicts keyed by ``"level_2"``; after the
            step that ends the episode ``agents`` is empty and a further step is an error.
        """
        if not self.agents:
            raise RuntimeError("step() called with no live agent: reset() first")
        if AGENT not in actions:
            raise KeyError(f"step(): no action for {AGENT!r} (got {sorted(actions)})")
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(actions[AGENT], np.float32))
        if terminated or truncated:
            info["TimeLimit.truncated"] = bool(truncated and not terminated)
            self.agents = []
        return (
            {AGENT: obs},
            {AGENT: float(reward)},
            {AGENT: bool(terminated)},
            {AGENT: bool(truncated)},
            {AGENT: info},
        )

    def render(self) -> None:
        """Nothing: the emulated env does not render (``render_modes`` is empty)."""
        return None

    def close(self) -> None:
        """Close the wrapped env (its PyBullet client)."""
        self.env.close()


def parallel_env(config: EmulatedEnvConfig | None = None, **kwargs: Any) -> EmulatedLandingParallelEnv:
    """The PettingZoo-style factory: :class:`EmulatedLandingParallelEnv` with ``config`` and ``kwargs`` (see
    the module)."""
    return EmulatedLandingParallelEnv(config, **kwargs)
