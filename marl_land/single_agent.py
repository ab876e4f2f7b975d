"""One drone of the landing scene as a Gymnasium environment, the other drones flown by their agent files.

``marl_land.single_agent_env(role="level_2", **kwargs)`` is what single-agent learners (Stable-Baselines3)
train on; ``gymnasium.make("marl_land/Level2Landing-v0")`` (and ``Level1Landing-v0``) build the same
after ``import marl_land``. The learner controls drone ``role`` (a drone's name in the world; ``level_1`` or
``level_2`` in the paper's lab) with the PettingZoo env's action (the normalised ``rc`` command,
``Box(-1, 1, (4,))``) and sees that drone's observation (the same ``Dict``); every other drone is driven by
the policy of its agent file (``agents={"level_1": ...}``; defaults by the drone's role: a pad drone flies
Level I's tag follower, a zone drone the paper's Level II rule), which sees only its own observation, as
in the multi-agent env. Rewards, termination and truncation are the drone's; ``info`` is its ground-truth
info (for evaluation, never for the policy).

The episode ends when the drone terminates or is truncated, even if others still fly.

It lives above :mod:`marl_land.envs` because it composes the environment with policies (the environment
itself never imports one: ``tests/test_layering.py``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from marl_land.config import load_agent
from marl_land.envs.landing import LandingEnv

DEFAULT_AGENTS = {"level_1": "level1_tag_follower", "level_2": "level2_paper_rule"}
"""The agent file flying a drone of each role (:data:`marl_land.config.ROLES`) when it is not the learner's
and none is given."""


class SingleAgentLandingEnv(gym.Env):
    """See the module docstring. Other keyword arguments go to :class:`~marl_land.envs.landing.LandingEnv`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self, role: str = "level_2", agents: Mapping[str, str] | None = None, **env_kwargs: Any
    ) -> None:
        from marl_land.policies.registry import build_policy

        self.render_mode = env_kwargs.get("render_mode")
        if self.render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {self.render_mode!r}")
        probe_kwargs: dict[str, Any] = {**env_kwargs, "render_mode": None}
        probe = LandingEnv(**probe_kwargs)
        world = probe.world_spec
        if role not in world.drones:
            probe.close()
            raise ValueError(f"role: expected a drone of world {world.name} ({world.names}), got {role!r}")
        self.role = role
        self.others = [n for n in world.names if n != role]
        given = dict(agents or {})
        unknown = sorted(set(given) - set(world.drones))
        if unknown:
            probe.close()
            raise ValueError(f"agents: no drone {unknown} in world {world.name} ({world.names})")
        files = {n: given.get(n, DEFAULT_AGENTS[world.drones[n].role]) for n in world.names}
        self.other_policies = {}
        for name in self.others:
            agent = load_agent(files[name])
            if agent.role != world.drones[name].role:
                probe.close()
                raise ValueError(
                    f"agents.{name}: {agent.source} is an agent for {agent.role}, "
                    f"and {name} needs one for {world.drones[name].role}"
                )
            self.other_policies[name] = build_policy(agent, world, probe.control_dt, name)
        probe.close()
        oracle = any("oracle_bbox" in getattr(p, "privileged_keys", ()) for p in self.other_policies.values())
        self.env = LandingEnv(**{**env_kwargs, "oracle_bbox": env_kwargs.get("oracle_bbox") or oracle})
        self.agent_files = files
        """Drone -> agent file (the learner's own drone's entry is not flown: the learner flies it)."""
        self.observation_space = self.env.observation_space(role)
        self.action_space = self.env.action_space(role)
        self._other_obs: dict[str, dict[str, np.ndarray]] | None = None

    @property
    def other(self) -> str:
        """The other drone, in a two-drone world (the paper's lab)."""
        if len(self.others) != 1:
            raise AttributeError(f"other: this world flies {len(self.others)} other drones; see .others")
        return self.others[0]

    @property
    def other_policy(self) -> Any:
        """The other drone's policy, in a two-drone world."""
        return self.other_policies[self.other]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        # One integer from the Gymnasium generator seeds the scene, so reset(seed=None) continues a stream.
        episode_seed = int(self.np_random.integers(2**31))
        obs, infos = self.env.reset(seed=episode_seed)
        for policy in self.other_policies.values():
            policy.reset(episode_seed)
        self._other_obs = {n: obs[n] for n in self.others}
        return obs[self.role], infos[self.role]

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._other_obs is None:
            raise RuntimeError("step() called before reset()")
        actions = {self.role: action}
        for name in self.others:
            if name in self.env.agents:
                actions[name] = self.other_policies[name].act(self._other_obs[name])
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        for name in self.others:
            if name in obs:
                self._other_obs[name] = obs[name]
        return obs[self.role], rewards[self.role], terms[self.role], truncs[self.role], infos[self.role]

    def render(self) -> np.ndarray | None:
        return self.env.render() if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        self.env.close()


def single_agent_env(role: str = "level_2", **kwargs: Any) -> SingleAgentLandingEnv:
    """Drone ``role`` of the landing scene as a ``gymnasium.Env`` (see the module docstring)."""
    return SingleAgentLandingEnv(role=role, **kwargs)
