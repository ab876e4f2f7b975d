"""A fast Gymnasium training env for the learned Level II: no rendering, perception EMULATED from truth.

TRAINING ONLY, and PRIVILEGED by construction: the learned policy is always *evaluated* through the real
rendered pipeline (``marl-land run`` with ``agents/level2_ppo.yaml``). This env stands in for rendering,
AprilTag PnP and the YOLO detector so that PPO gets ~100x more experience per CPU second.

* The scene is :class:`~marl_land.envs.landing.LandingEnv` with ``render_cameras=False`` (same physics,
  firmware, scenario draws, rewards and ``infos``); the scenario defaults to ``compare_level2``'s
  randomisation (Level I take-off delay 0-8 s, start jitter, wind to 0.5 m/s, image latency 0-0.1 s).
* **Level I** flies a SCRIPTED ground-truth mission (:mod:`marl_land.baseline.scripted_level1`: take-off,
  transit, hover, descent and final drop at random heights and speeds; optionally the tag follower's stress
  behaviours, ``level1_stress``, off by default).
* **Level II** is the :class:`~marl_land.policies.learned.LearnedLander` itself (IMU dead reckoning,
  range-sensor height, fusion, take-off, touch-down, action -> ``rc`` conversion, the
  :class:`~marl_land.policies.learned.FeatureBuilder` observation, the state labels), assembled with
  truth-based parts in place of its perception (:mod:`marl_land.baseline.emulated_perception`: PnP fixes
  and detections drawn from the true poses and boxes through the fitted error model :data:`FIT`).

Observation: the feature vector (:func:`~marl_land.policies.learned.feature_names` of the agent's
``feature_set``, float32, clipped to +-10). Action: the learned lander's, ``Box(-1, 1, (3,))`` (velocity) or
``Box(-1, 1, (1,))`` (``action: decision``: once it commits, the rest of the episode is one step); one env
step is one decision period (``command_hold`` of the agent file, control ticks in between are
simulated with the held command; before the first decision the take-off is flown). Reward: the sum over the
period of the landing env's ``level_2`` reward, with the weights of :data:`TRAIN_REWARD` (shaping, see there),
plus :data:`EARLY_LANDING` when Level II touches down before Level I has, plus ``watch_reward`` per second
while Level I is airborne and in Level II's image (:data:`WATCH_REWARD`, off by default). The episode ends
when Level II terminates (landed, crashed, out of the arena) or at ``max_time``. The final step's ``info`` has
``"episode_summary"`` (:meth:`EmulatedLandingEnv.summary`).

Error models: :data:`~marl_land.baseline.emulated_perception.FIT`, fitted to the rendered pipeline (the
shipped detector, Level I's tag follower, the paper rule and the learned lander in ``compare_level2`` and
``compare_stress``) with :mod:`marl_land.baseline.fit`; the records, the commands and every figure are in the
PPO model card (``agents/weights/MODEL_CARD_level2_ppo.md``, "The emulator's perception error models").

Frames: world ENU (z up), metres, seconds, radians; boxes ``[x, y, w, h]`` centre form, pixels.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from marl_land.baseline.emulated_perception import (
    FIT,
    NoPicture,
    PerceptionErrors,
    Truth,
    TruthPose,
    TruthWatcher,
    emulated_lander,
    pad_top_corners,
)
from marl_land.baseline.scripted_level1 import Level1Stress, ScriptedLevel1
from marl_land.config import (
    AgentSpec,
    RewardSpec,
    ScenarioSpec,
    load_agent,
    load_experiment,
    validate_params,
)
from marl_land.envs.landing import LandingEnv
from marl_land.geometry import quaternion_to_matrix
from marl_land.policies.learned import OBS_LIMIT, LearnedLanderParams, action_dim
from marl_land.policies.registry import lander_spec

__all__ = [
    "EARLY_LANDING",
    "TRAIN_REWARD",
    "WATCH_REWARD",
    "EmulatedEnvConfig",
    "EmulatedLandingEnv",
    # Re-exported: earlier versions defined them here, and user code imports them from here.
    "FIT",
    "Level1Stress",
    "NoPicture",
    "PerceptionErrors",
    "ScriptedLevel1",
    "Truth",
    "TruthPose",
    "TruthWatcher",
    "emulated_lander",
]

TRAIN_REWARD = RewardSpec(safety_radius=1.0, intrusion=-2.0, contact=-20.0)
"""Training reward weights (shaping through the landing env's ``reward=``): the default weights except a
safety cylinder of 1.0 m radius (the default 0.6 m is Level I's span plus a downwash margin; the zone is
0.75 m from the pad, so at 0.6 m Level II could sit in its zone below a descending Level I unpenalised, which
is what the paper's rule exists to avoid), twice the intrusion cost per second and four times the contact
cost. ``progress`` stays potential-based (waiting costs only the ``time`` term)."""

EARLY_LANDING = -20.0
"""Training reward added by this env (not a landing-env term): once, when Level II touches down before Level I
has landed. Without it a landed Level II leaves the episode and with it the intrusion cost, so landing in
the zone beside a descending Level I would pay -- the very event the paper's rule waits to avoid. It costs
more than never landing (hovering 120 s costs 6 in ``time``, and the early touch-down still earns
``landed_on_target``, 10), so a policy unsure whether Level I is down is paid to hover, the safe failure.
At -10 (the unstressed model's training) an early touch-down on target netted about +1 against -3 to -6 for
hovering: under stress, fine-tuned from that model, PPO landed about 12 s after its take-off, before a
Level I that lands about 47 s in."""

WATCH_REWARD = 0.0
"""Default of the env's ``watch_reward``: training reward per second while Level I is airborne and inside
Level II's image (its true box, ``infos["level_2"]["level_1_bbox"]``; the reward may use ground truth, the
observation never does). Off by default. Why it exists: the learned landers of the second feature set,
trained without it, hovered where Level I was almost never in view (5-14 decisions of about 380 with a box
in an episode, never three samples in a row: the model card), so the box could not tell them when Level I
was down, and they landed by the clock. At 0.05 /s it pays back the ``time`` term's cost of waiting while
Level I is in view, until Level I lands; after that only landing pays."""


class _Episode:
    """Bookkeeping of one episode for :meth:`EmulatedLandingEnv.summary`."""

    l1_landed_at: float | None = None
    l2_landed_at: float | None = None
    contact: bool = False
    intrusion_s: float = 0.0
    events: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class EmulatedEnvConfig:
    """The emulated env's arguments, one object for the Gymnasium env and its PettingZoo wrapper
    (:mod:`marl_land.baseline.parallel`); pickled whole into each SuperSuit copy.

    :param agent: Level II's agent file (name, path or spec; ``policy: learned_lander``): its params (decision
        period, speeds, sampling) and calibration define the features and actions.
    :param world: world name or path.
    :param scenario: episode randomisation (mapping or :class:`~marl_land.config.ScenarioSpec`); None:
        ``compare_level2``'s (Level I take-off delay, start jitter, wind, image latency).
    :param reward: reward weights (mapping or :class:`~marl_land.config.RewardSpec`); None:
        :data:`TRAIN_REWARD`.
    :param max_time: episode limit, s.
    :param errors: the perception error model; None: :data:`FIT`.
    :param early_landing: reward when Level II touches down before Level I has landed
        (:data:`EARLY_LANDING`).
    :param level1_stress: the scripted Level I's stress behaviours (:class:`Level1Stress` or its mapping),
        drawn per episode; None: off (the mission of :class:`ScriptedLevel1` alone).
    :param watch_reward: reward per second while Level I is airborne and in Level II's image
        (:data:`WATCH_REWARD`).
    """

    agent: str | Path | AgentSpec = "level2_ppo"
    world: str | Path = "paper_lab"
    scenario: ScenarioSpec | Mapping[str, Any] | None = None
    reward: RewardSpec | Mapping[str, Any] | None = None
    max_time: float = 60.0
    errors: PerceptionErrors | None = None
    early_landing: float = EARLY_LANDING
    level1_stress: Level1Stress | Mapping[str, Any] | None = None
    watch_reward: float = WATCH_REWARD

    def with_fields(self, **fields: Any) -> EmulatedEnvConfig:
        """A copy with ``fields`` replaced; an unknown name is a ``TypeError`` naming it."""
        unknown = sorted(set(fields) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            known = ", ".join(f.name for f in dataclasses.fields(self))
            raise TypeError(f"emulated env: unknown argument(s) {', '.join(unknown)} (known: {known})")
        return dataclasses.replace(self, **fields)


class EmulatedLandingEnv(gym.Env):
    """The emulated Level II training env (module docstring).

    ``EmulatedLandingEnv(max_time=40.0)`` and ``EmulatedLandingEnv(config)`` are the same env: keyword
    arguments are the fields of :class:`EmulatedEnvConfig`, and replace those of ``config`` where both are
    given.

    :param config: the env's arguments (None: the defaults).
    :param fields: fields of :class:`EmulatedEnvConfig` to set.
    """

    metadata = {"render_modes": []}

    def __init__(self, config: EmulatedEnvConfig | None = None, **fields: Any) -> None:
        self.config = (config or EmulatedEnvConfig()).with_fields(**fields)
        """The arguments this env was built with."""
        c = self.config
        agent_spec = c.agent if isinstance(c.agent, AgentSpec) else load_agent(c.agent)
        if agent_spec.policy != "learned_lander":
            raise ValueError(
                f"{agent_spec.source}: policy: expected learned_lander, got {agent_spec.policy!r}"
            )
        params = validate_params(LearnedLanderParams, agent_spec)
        assert isinstance(params, LearnedLanderParams)
        scenario = c.scenario if c.scenario is not None else load_experiment("compare_level2")[0].scenario
        self.env = LandingEnv(
            world=c.world,
            scenario=scenario,
            reward=TRAIN_REWARD if c.reward is None else c.reward,
            max_cycles=4320,  # replaced per episode below
            render_cameras=False,
        )
        self.control_dt = self.env.control_dt
        self.env.max_cycles = max(1, round(c.max_time / self.control_dt))
        self.max_time = float(c.max_time)
        self.early_landing = float(c.early_landing)
        self.watch_reward = float(c.watch_reward)
        spec = lander_spec(agent_spec, self.env.world_spec, self.control_dt)
        self._err_rng = np.random.default_rng(0)
        self.truth = Truth(spec, c.errors or FIT, self._err_rng)
        """What the emulated perception reads of the simulation (PRIVILEGED)."""
        self.truth.pad_corners = pad_top_corners(self.env.world_spec)
        self.lander = emulated_lander(spec, params, self.truth, policy=_no_policy)
        level1_stress = c.level1_stress
        if level1_stress is not None and not isinstance(level1_stress, Level1Stress):
            level1_stress = Level1Stress.model_validate(level1_stress)
        self.level1 = ScriptedLevel1(spec.pad, level1_stress)
        n = len(self.lander.features_builder.names)  # the agent's feature_set
        self.observation_space: gym.spaces.Box = gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, (n,), np.float32)
        self.action_space: gym.spaces.Box = gym.spaces.Box(
            -1.0, 1.0, (action_dim(params.action),), np.float32
        )
        self._obs: dict[str, dict[str, np.ndarray]] | None = None
        self._info: dict[str, dict[str, Any]] = {}
        self._ep = _Episode()

    # --------------------------------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31))
        obs, infos = self.env.reset(seed=episode_seed)
        self._err_rng.bit_generator.state = np.random.default_rng(episode_seed + 1).bit_generator.state
        self.level1.reset(self._err_rng)
        self.lander.reset(episode_seed)
        self.truth.video_link = self.env.episode_world.drones["level_2"].sensors.video is not None
        self._obs, self._info, self._ep = obs, dict(infos), _Episode()
        features, _, done, _ = self._advance(None)
        assert not done, "the episode ended during the take-off"
        return features, {"time": float(self._info["level_2"]["time"])}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("step() called before reset()")
        features, reward, terminated, truncated = self._advance(np.asarray(action, dtype=np.float32))
        info: dict[str, Any] = {"time": float(self._info["level_2"]["time"]), "state": self.lander.state}
        if terminated or truncated:
            info["episode_summary"] = self.summary()
            self._obs = None
        return features, reward, terminated, truncated, info

    # -------------------------------------------------------------------------------------- stepping
    def _advance(self, action: np.ndarray | None) -> tuple[np.ndarray, float, bool, bool]:
        """Apply ``action`` (at a due tick), then simulate until the next decision is due or the end."""
        assert self._obs is not None
        total, lander = 0.0, self.lander
        while True:
            if action is None and self._observe_level2():
                return self._features(), total, False, False
            rc2 = lander.command(action)
            action = None
            actions = {"level_2": rc2}
            if "level_1" in self.env.agents:
                height1 = float(self._obs["level_1"]["height"][0])
                actions["level_1"] = self.level1.rc(self._info["level_1"], height1).astype(np.float32)
            obs, rewards, terms, truncs, infos = self.env.step(actions)
            self._obs = {**self._obs, **obs}
            self._info.update(infos)
            self._book(infos)
            total += float(rewards["level_2"])
            if self._ep.l1_landed_at is None and infos["level_2"]["level_1_bbox"] is not None:
                total += self.watch_reward * self.control_dt
            if terms["level_2"] and infos["level_2"]["landed"] and self._ep.l1_landed_at is None:
                total += self.early_landing
            if terms["level_2"] or truncs["level_2"]:
                return self._features(), total, bool(terms["level_2"]), bool(truncs["level_2"])

    def _observe_level2(self) -> bool:
        assert self._obs is not None
        info = self._info["level_2"]
        self.truth.position = np.asarray(info["pose"]["position"], dtype=float)
        self.truth.rotation = quaternion_to_matrix(info["pose"]["quaternion"])
        box = info["level_1_bbox"]
        self.truth.box = None if box is None else tuple(box)
        return self.lander.observe(self._obs["level_2"])

    def _features(self) -> np.ndarray:
        return np.clip(self.lander.features, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)

    def _book(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        ep = self._ep
        for name, info in infos.items():
            for e in info["events"]:
                if e["type"] == "contact":
                    ep.contact = True
                if e["type"] == "landed" and e["drone"] == name:
                    if name == "level_1" and ep.l1_landed_at is None:
                        ep.l1_landed_at = float(e["time"])
                    if name == "level_2" and ep.l2_landed_at is None:
                        ep.l2_landed_at = float(e["time"])
        if infos["level_2"].get("in_safety_cylinder"):
            ep.intrusion_s += self.control_dt

    def summary(self) -> dict[str, Any]:
        """The episode's outcome: ``success`` (both landed on target, no contact, no crash), ``collision``
        (a contact between the drones), ``premature`` (Level II decided -- moved after waiting -- before
        Level I touched down), ``level2_first`` (Level II touched down while Level I was airborne),
        ``waited``, times in s, ``intrusion_s`` (time in the training reward's safety cylinder)."""
        i1, i2 = self._info["level_1"], self._info["level_2"]
        ep = self._ep
        decision = self.lander.decision_time
        l1_down = ep.l1_landed_at if i1["landed"] else None
        crashed = bool(i1["crashed"] or i1["out_of_bounds"] or i2["crashed"] or i2["out_of_bounds"])
        return {
            "success": bool(i1["landed"] and i1["on_target"] and i2["landed"] and i2["on_target"])
            and not ep.contact
            and not crashed,
            "collision": ep.contact,
            "crashed": crashed,
            "level1_landed": bool(i1["landed"]),
            "level2_landed": bool(i2["landed"]),
            "level2_on_target": bool(i2["landed"] and i2["on_target"]),
            "waited": self.lander._waited,
            "decision_s": decision,
            "premature": decision is not None and (l1_down is None or decision < l1_down),
            "level2_first": ep.l2_landed_at is not None and (l1_down is None or ep.l2_landed_at < l1_down),
            "level1_landed_s": l1_down,
            "level2_landed_s": ep.l2_landed_at,
            "intrusion_s": round(ep.intrusion_s, 3),
            "time_s": float(i2["time"]),
        }

    def close(self) -> None:
        self.env.close()


def _no_policy(features: np.ndarray) -> np.ndarray:
    raise RuntimeError("the emulated env's lander acts only on the actions passed to step()")
