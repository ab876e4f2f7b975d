"""One role of the landing scene as a Gymnasium environment, the other role flown by its agent file.

``marl_land.single_agent_env(role="level_2", **kwargs)`` is what single-agent learners (Stable-Baselines3)
train on. The learner controls ``role`` with the PettingZoo env's action (the normalised ``rc`` command,
``Box(-1, 1, (4,))``) and sees that role's observation (the same ``Dict``); the other role is driven by the
policy of its agent file (``agents={"level_1": ...}``; defaults: Level I's tag follower, Level II's paper
rule), which sees only its own observation, as in the multi-agent env. Rewards, termination and truncation
are the role's; ``info`` is the role's ground-truth info (for evaluation, never for the policy).

The episode ends when the role terminates or is truncated, even if the other drone still flies.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from marl_land.config import load_agent
from marl_land.env.landing import OTHER, LandingEnv

DEFAULT_AGENTS = {"level_1": "level1_tag_follower", "level_2": "level2_paper_rule"}
"""The agent file flying each role when it is not the learner's and none is given."""


class SingleAgentLandingEnv(gym.Env):
    """See the module docstring. Other keyword arguments go to :class:`~marl_land.env.landing.LandingEnv`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self, role: str = "level_2", agents: Mapping[str, str] | None = None, **env_kwargs: Any
    ) -> None:
        if role not in OTHER:
            raise ValueError(f"role: expected 'level_1' or 'level_2', got {role!r}")
        from marl_land.env.specs import build_policy

        self.role, self.other = role, OTHER[role]
        files = {**DEFAULT_AGENTS, **dict(agents or {})}
        other_agent = load_agent(files[self.other])
        if other_agent.role != self.other:
            raise ValueError(f"agents.{self.other}: {other_agent.source} is an agent for {other_agent.role}")
        self.render_mode = env_kwargs.get("render_mode")
        if self.render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {self.render_mode!r}")
        probe = LandingEnv(**{**env_kwargs, "render_mode": None})
        self.other_policy = build_policy(other_agent, probe.world_spec, probe.control_dt)
        probe.close()
        oracle = "oracle_bbox" in getattr(self.other_policy, "privileged_keys", ())
        self.env = LandingEnv(**{**env_kwargs, "oracle_bbox": env_kwargs.get("oracle_bbox") or oracle,
                                 "agents": files})  # fmt: skip
        self.observation_space = self.env.observation_space(role)
        self.action_space = self.env.action_space(role)
        self._other_obs: dict[str, np.ndarray] | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        # One integer from the Gymnasium generator seeds the scene, so reset(seed=None) continues a stream.
        episode_seed = int(self.np_random.integers(2**31))
        obs, infos = self.env.reset(seed=episode_seed)
        self.other_policy.reset(episode_seed)
        self._other_obs = obs[self.other]
        return obs[self.role], infos[self.role]

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._other_obs is None:
            raise RuntimeError("step() called before reset()")
        actions = {self.role: action}
        if self.other in self.env.agents:
            actions[self.other] = self.other_policy.act(self._other_obs)
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        if self.other in obs:
            self._other_obs = obs[self.other]
        return obs[self.role], rewards[self.role], terms[self.role], truncs[self.role], infos[self.role]

    def render(self) -> np.ndarray | None:
        return self.env.render() if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        self.env.close()


def single_agent_env(role: str = "level_2", **kwargs: Any) -> SingleAgentLandingEnv:
    """``role`` of the landing scene as a ``gymnasium.Env`` (see the module docstring)."""
    return SingleAgentLandingEnv(role=role, **kwargs)
