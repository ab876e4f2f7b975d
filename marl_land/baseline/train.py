"""PPO (Stable-Baselines3) training and evaluation of the learned Level II on the emulated env.

:func:`train` reads a :class:`PPOTrainConfig` (``training/level2_ppo_train.yaml``) and builds the training
``VecEnv`` as its ``vec_env`` says (:func:`make_vec_env`):

* ``supersuit`` (the shipped config's choice): the emulated env as a PettingZoo ``ParallelEnv``
  (:mod:`marl_land.baseline.parallel`), turned into an SB3 ``VecEnv`` with the ecosystem's own tools:
  ``supersuit.pettingzoo_env_to_vec_env_v1`` (one vector slot per agent: ``level_2``), then
  ``supersuit.concat_vec_envs_v1(..., n_envs, num_cpus=..., base_class="stable_baselines3")`` (``n_envs``
  copies, in this process or one process each), then SB3's ``VecMonitor`` (episode returns and lengths);
* ``subproc`` / ``dummy``: ``n_envs`` Gymnasium :class:`~marl_land.baseline.emulated.EmulatedLandingEnv`
  instances, each in SB3's ``Monitor``, in a ``SubprocVecEnv`` (one per core) or a ``DummyVecEnv``.

The ``EvalCallback`` (the best model kept; mean actions, or draws for an agent with ``deterministic: false``,
as it flies) evaluates on one more env of the same
kind: for ``supersuit`` a one-copy SuperSuit ``VecEnv`` in this process (with ``VecMonitor``), for
``subproc`` / ``dummy`` a ``DummyVecEnv`` of one monitored Gymnasium env. Periodic checkpoints, a wall-time
cap, and logs through SB3's logger: CSV and stdout always, TensorBoard only when the ``tensorboard``
package is importable (it is not a dependency). The model with the best evaluation return is copied to the
agent's ``model`` path (``agents/weights/level2_ppo.zip``), with ``training.json`` (steps, wall time, steps
per second, evaluation history) beside the logs.

Seeds (every kind): training env ``i`` (0-based) starts from seed ``seed + i`` and draws its later episodes
from its own generator; the evaluation env from ``seed + 99_991``; PPO (torch, numpy, the action space)
from ``seed``. These are the seeds SB3 itself hands its ``VecEnv`` (``PPO(seed=...)`` calls
``VecEnv.seed(seed)``, applied at the first reset); for SuperSuit the same rule is kept by a small
wrapper in :func:`make_vec_env`, and ``num_cpus`` is limited to 1 or ``n_envs`` so that no two copies get the
same seed. The same config and seed give the same rollouts on the same machine; the worker-process layout
(``subproc`` vs ``dummy``, or ``num_cpus``) does not change them.

The agent's parameters may be overridden per training run (``agent_params``: e.g. ``box_features:
false``, the ablation without the detector features, ``training/level2_ppo_no_box_train.yaml``), and the
scenario too (``scenario``: keys over ``compare_level2``'s randomisation, e.g. ``sensors: documented``),
and the scripted Level I's stress behaviours (``level1_stress``: a hold over its pad, an aborted landing, a
detour; :class:`~marl_land.baseline.scripted_level1.Level1Stress`), in the training and the evaluation envs
alike.

:func:`evaluate` flies the saved model in the emulated env through the same decision function the run-time
policy uses (:func:`~marl_land.policies.learned.load_model_policy`) and reports success, collision and
premature-decision rates. The real (rendered) evaluation is ``marl-land run`` with ``agents/level2_ppo.yaml``.

Size: over 600 lines because training and its evaluation share the config, the agent's resolution
and the network surgery of a warm start (copied layers, zeroed inputs, the initial action mean); split,
they would import each other's internals.
"""

from __future__ import annotations

import functools
import json
import math
import platform
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from marl_land import assets
from marl_land.weights import verify_shipped

if TYPE_CHECKING:
    from collections.abc import Callable

    import gymnasium as gym
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs

    from marl_land.baseline.emulated import EmulatedEnvConfig
    from marl_land.config import AgentSpec, ScenarioSpec

__all__ = [
    "PPOSpec",
    "PPOTrainConfig",
    "evaluate",
    "load_train_config",
    "make_vec_env",
    "train",
    "training_agent",
    "training_scenario",
]

DEFAULT_CONFIG = "level2_ppo_train.yaml"
"""The shipped training configuration, in ``training/``."""


class PPOSpec(BaseModel):
    """PPO hyper-parameters (SB3 names; see ``stable_baselines3.PPO``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    learning_rate: float = Field(3e-4, gt=0)
    n_steps: int = Field(512, ge=8)
    """Rollout length per env (decisions)."""
    batch_size: int = Field(256, ge=8)
    n_epochs: int = Field(10, ge=1)
    gamma: float = Field(0.99, gt=0, le=1)
    gae_lambda: float = Field(0.95, gt=0, le=1)
    clip_range: float = Field(0.2, gt=0)
    ent_coef: float = Field(0.0, ge=0)
    vf_coef: float = Field(0.5, ge=0)
    max_grad_norm: float = Field(0.5, gt=0)
    net_arch: list[int] = [64, 64]
    log_std_init: float = 0.0
    action_mean_init: float | None = Field(None, ge=-3.0, le=3.0)
    """A fresh network's mean action in every state at the start (the actor's output bias; its weights
    start near zero), before the env's clip to [-1, 1]; None: SB3's (about 0). For ``action: decision``,
    where a positive action commits for good: at a mean of 0 half the first decisions commit, every
    episode is an early landing and PPO hardly sees a wait; a negative mean starts it waiting (at -1.25
    and ``log_std_init`` -0.5 it commits on about 2 % of the decisions). Not applied over ``init_model``."""


def _validated_as(model: type[BaseModel], value: dict[str, Any] | None) -> dict[str, Any] | None:
    """``value`` unchanged if ``model`` accepts it (None passes); else a one-line ``ValueError`` naming the
    first wrong field."""
    if value is not None:
        try:
            model.model_validate(value)
        except ValidationError as err:
            first = err.errors()[0]
            loc = ".".join(str(part) for part in first["loc"])
            raise ValueError(f"{loc}: {first['msg']}" if loc else first["msg"]) from None
    return value


class PPOTrainConfig(BaseModel):
    """A training run (``marl-land baseline train --config FILE``). Paths: ``agent`` and ``model_out``
    relative to ``agents/`` (or absolute), ``out_dir`` relative to the working directory."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    agent: str = "level2_ppo.yaml"
    """Level II's agent file (``policy: learned_lander``): features, actions and decision period."""
    model_out: str | None = None
    """Where the trained model goes; None: the agent file's ``params.model``."""
    out_dir: str = "runs/baseline/level2_ppo"
    """Checkpoints, logs, evaluations and ``training.json``."""
    seed: int = 0
    total_timesteps: int = Field(200_000, ge=1)
    """Decisions (env steps) over all envs."""
    time_limit_s: float | None = Field(None, gt=0)
    """Stop training after this much wall time, s (None: run all ``total_timesteps``)."""
    n_envs: int = Field(2, ge=1)
    vec_env: Literal["supersuit", "subproc", "dummy"] = "supersuit"
    """How the training envs are vectorised (module docstring): ``supersuit`` (the PettingZoo
    ``ParallelEnv`` through SuperSuit), ``subproc`` (SB3 ``SubprocVecEnv``, one process per env) or ``dummy``
    (SB3 ``DummyVecEnv``, all in this process)."""
    num_cpus: int = Field(1, ge=0)
    """``supersuit`` only: worker processes of ``concat_vec_envs_v1``; 0 or 1: every env in this process,
    else it must equal ``n_envs`` (one process per env: SuperSuit seeds process ``p`` with ``seed + p`` and
    the env ``j`` inside it with that ``+ j``, so other layouts would give two envs the same seed)."""
    max_time: float = Field(60.0, gt=0)
    """Episode limit in the emulated env, s."""
    agent_params: dict[str, Any] = {}
    """Overrides of the agent file's ``params`` for this training (validated by
    :class:`~marl_land.policies.learned.LearnedLanderParams` when training starts), e.g. ``box_features:
    false``. The trained model is meant to be flown with the same parameters."""
    scenario: dict[str, Any] | None = None
    """Episode randomisation: None: ``compare_level2``'s (the emulated env's default); a mapping: its keys
    replace those of ``compare_level2``'s scenario (a :class:`~marl_land.config.ScenarioSpec` mapping,
    e.g. ``sensors: documented`` for every sensor-error model at its documented values)."""
    level1_stress: dict[str, Any] | None = None
    """The scripted Level I's stress behaviours in the training and evaluation envs (a
    :class:`~marl_land.baseline.scripted_level1.Level1Stress` mapping: ``hold_before_descent`` [low, high] s,
    ``abort_probability``, ``abort_height`` m, ``detour`` [[x, y], ...] world m, ``detour_probability``);
    None: off (the plain scripted mission)."""
    watch_reward: float = Field(0.0, ge=0.0)
    """Training reward per second while Level I is airborne and inside Level II's image (privileged
    shaping: the reward reads the true box, the observation does not;
    :data:`~marl_land.baseline.emulated.WATCH_REWARD`). It pays the policy to hover where it can see Level I.
    The evaluation env of the training (model choice) has it too; ``marl-land baseline eval`` does not."""
    eval_freq: int = Field(10_000, ge=1)
    """Evaluate every this many decisions over all envs."""
    eval_episodes: int = Field(10, ge=1)
    checkpoint_freq: int = Field(20_000, ge=1)
    """Checkpoint every this many decisions over all envs."""
    ppo: PPOSpec = PPOSpec()
    init_model: str | None = None
    """Start from this SB3 PPO zip's network (relative to ``agents/`` or absolute): a fine-tune. Only the
    policy's weights are taken (actor, critic and action spread); every ``ppo`` setting is this config's.
    None: a fresh network from ``seed``."""
    init_zero_inputs: list[str] = []
    """Features (names of the agent's ``feature_set``, :func:`~marl_land.policies.learned.feature_names`)
    whose input weights are set to zero once ``init_model`` is copied, so that the network starts acting as
    if it did not see them. For a network that was trained without them: an ablation's weights for the
    detector features never trained (its inputs there were always zero) and are leftovers of its own
    initialisation, which would act on the box at random. ``detector`` stands for every detector-derived
    feature (:data:`~marl_land.policies.learned.BOX_FEATURE_NAMES` and
    :data:`~marl_land.policies.learned.WATCH_FEATURE_NAMES`)."""

    @field_validator("scenario", mode="after")
    @classmethod
    def _scenario_is_a_scenario(cls, scenario: dict[str, Any] | None) -> dict[str, Any] | None:
        from marl_land.config import ScenarioSpec

        return _validated_as(ScenarioSpec, scenario)

    @field_validator("level1_stress", mode="after")
    @classmethod
    def _level1_stress_is_a_stress(cls, stress: dict[str, Any] | None) -> dict[str, Any] | None:
        from marl_land.baseline.scripted_level1 import Level1Stress

        return _validated_as(Level1Stress, stress)

    @model_validator(mode="after")
    def _zero_inputs_need_a_model(self) -> PPOTrainConfig:
        if self.init_zero_inputs and self.init_model is None:
            raise ValueError("init_zero_inputs: needs init_model (the network whose inputs it zeroes)")
        return self

    @model_validator(mode="after")
    def _seedable_layout(self) -> PPOTrainConfig:
        if self.vec_env == "supersuit" and self.num_cpus > 1 and self.num_cpus != self.n_envs:
            raise ValueError(
                f"num_cpus: expected 0, 1 or n_envs ({self.n_envs}) with vec_env: supersuit, got "
                f"{self.num_cpus} (other layouts give two envs the same seed)"
            )
        return self


def _resolve(path: str) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() else assets.data_dir("agents") / p


def load_train_config(path: str | Path | None = None) -> tuple[PPOTrainConfig, Path]:
    """A training config by path or shipped name (``level2_ppo_no_box_train``: ``training/<name>.yaml``;
    None: the shipped :data:`DEFAULT_CONFIG`). An agent file (``policy:``) is accepted too: it is trained
    with the default settings. Any problem -> one ``ValueError`` line."""
    from marl_land.config import format_error, read_yaml

    file = (
        assets.resolve("training", path) if path is not None else assets.data_dir("training") / DEFAULT_CONFIG
    )
    data = read_yaml(file)
    if "policy" in data:  # an agent file: train it with the defaults
        data = {"agent": str(file.resolve())}
    try:
        return PPOTrainConfig.model_validate(data), file
    except ValidationError as err:
        raise ValueError(format_error(str(file), err)) from None


def training_agent(config: PPOTrainConfig) -> tuple[AgentSpec, Path]:
    """The agent file the config trains, with its ``agent_params`` applied and validated, and the path its
    model goes to (``model_out``, else the params' ``model``). Any problem -> one ``ValueError`` line."""
    from marl_land.config import load_agent, validate_params
    from marl_land.policies.learned import LearnedLanderParams

    candidate = _resolve(config.agent)  # relative to agents/ first, else a shipped name or a path
    agent = load_agent(candidate if candidate.is_file() else config.agent)
    if agent.policy != "learned_lander":
        raise ValueError(f"{agent.source}: policy: expected learned_lander, got {agent.policy!r}")
    if config.agent_params:
        agent = agent.model_copy(update={"params": {**agent.params, **config.agent_params}})
        validate_params(LearnedLanderParams, agent.model_copy(update={"source": "agent_params"}))
    model = config.model_out or str(agent.params.get("model", "weights/level2_ppo.zip"))
    return agent, _resolve(model)


def training_scenario(config: PPOTrainConfig) -> ScenarioSpec | None:
    """The config's training scenario: None (the emulated env's default, ``compare_level2``'s) or that
    scenario with the config's ``scenario`` keys replaced."""
    if config.scenario is None:
        return None
    from marl_land.config import ScenarioSpec, load_experiment

    base = load_experiment("compare_level2")[0].scenario
    given = ScenarioSpec.model_validate(config.scenario)
    return base.model_copy(update={k: getattr(given, k) for k in config.scenario})


def make_env(config: EmulatedEnvConfig, seed: int | None = None) -> Any:
    """One emulated Gymnasium env wrapped in SB3's ``Monitor`` (episode returns and lengths), seeded.

    :param config: the env's arguments.
    :param seed: the first reset's seed (SB3's ``VecEnv.seed`` replaces it at its first reset).
    """
    from stable_baselines3.common.monitor import Monitor

    from marl_land.baseline.emulated import EmulatedLandingEnv

    env = Monitor(EmulatedLandingEnv(config))
    env.reset(seed=seed)
    return env


def make_vec_env(config: EmulatedEnvConfig, n_envs: int, num_cpus: int = 1, seed: int | None = None) -> Any:
    """The SuperSuit training ``VecEnv``: ``n_envs`` copies of the PettingZoo emulated env
    (:func:`marl_land.baseline.parallel.parallel_env`), as an SB3 ``VecEnv`` in ``VecMonitor``.

    ``supersuit.pettingzoo_env_to_vec_env_v1`` makes the ``ParallelEnv`` a vector env (one slot per agent:
    ``level_2``), ``supersuit.concat_vec_envs_v1(..., base_class="stable_baselines3")`` concatenates
    ``n_envs`` copies of it (``num_cpus`` worker processes; 0 or 1: in this process), SB3's ``VecMonitor``
    records episode returns and lengths (``info["episode"]``, SB3's ``ep_rew_mean``).

    Args:
        config: the env's arguments (each copy is built from it).
        n_envs: copies of the env.
        num_cpus: worker processes: 0 or 1, or ``n_envs`` (see :attr:`PPOTrainConfig.num_cpus`).
        seed: env ``i`` gets ``seed + i`` at the next reset (None: left to ``VecEnv.seed``, which
            ``PPO(seed=...)`` calls).
    """
    import warnings

    import supersuit as ss
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

    from marl_land.baseline.parallel import parallel_env

    class _SeededSuperSuit(VecEnvWrapper):
        """SB3's seeding semantics on SuperSuit's SB3 wrapper: ``seed(s)`` keeps ``s`` and the next
        ``reset()`` seeds env ``i`` with ``s + i``. (SuperSuit's own ``SB3VecEnvWrapper.seed`` passes the
        call on to a Gymnasium vector env that has no ``seed`` method, and ``PPO(seed=...)`` calls it.)"""

        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self._pending: int | None = None

        def seed(self, seed: int | None = None) -> list[int | None]:
            self._pending = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def reset(self) -> VecEnvObs:
            seed, self._pending = self._pending, None
            if seed is None:
                return self.venv.reset()
            # SuperSuit's reset(seed) would call its failing seed(): seed the vector env it wraps.
            # (SB3 types self.venv as a VecEnv; here it is SuperSuit's wrapper of a Gymnasium vector env.)
            obs, self.venv.reset_infos = self.venv.venv.reset(seed=seed)  # type: ignore[attr-defined]
            return obs

        def step_wait(self) -> Any:
            return self.venv.step_wait()

    if num_cpus > 1 and num_cpus != n_envs:
        raise ValueError(f"num_cpus: expected 0, 1 or n_envs ({n_envs}), got {num_cpus}")
    env = ss.pettingzoo_env_to_vec_env_v1(parallel_env(config))
    venv = ss.concat_vec_envs_v1(env, n_envs, num_cpus=num_cpus, base_class="stable_baselines3")
    with warnings.catch_warnings():  # SuperSuit's wrapper has no per-env render_mode; SB3 warns, sets None
        warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined")
        out = VecMonitor(_SeededSuperSuit(venv))
    if seed is not None:
        out.seed(seed)
    return out


def train(config: PPOTrainConfig, progress: bool = True) -> dict[str, Any]:
    """Train PPO as ``config`` says (module docstring); returns the figures written to ``training.json``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import (
        BaseCallback,
        CallbackList,
        CheckpointCallback,
        EvalCallback,
    )
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from marl_land.baseline.emulated import EmulatedEnvConfig

    torch.set_num_threads(1)  # the envs take the cores
    agent, model_path = training_agent(config)
    scenario, stress = training_scenario(config), config.level1_stress
    # Read before anything is made: a bad init_model is one line, with no run folder or env left behind.
    init = None if config.init_model is None else _init_network(_resolve(config.init_model))
    zero = _input_indices(agent, config.init_zero_inputs)
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env_config = EmulatedEnvConfig(
        agent=agent,
        max_time=config.max_time,
        scenario=scenario,
        level1_stress=stress,
        watch_reward=config.watch_reward,
    )
    if config.vec_env == "supersuit":
        venv = make_vec_env(env_config, config.n_envs, config.num_cpus)
        eval_env = make_vec_env(env_config, 1, 0, seed=config.seed + 99_991)
        vec_name = f"supersuit ({type(venv.venv.venv.venv).__name__})"
    else:
        # The first-reset seeds here are replaced by PPO(seed=...)'s VecEnv.seed: env i starts at seed + i.
        factories: list[Callable[[], gym.Env]] = [
            functools.partial(make_env, env_config, config.seed + 1000 * i) for i in range(config.n_envs)
        ]
        vec_cls = SubprocVecEnv if config.vec_env == "subproc" and config.n_envs > 1 else DummyVecEnv
        venv = vec_cls(factories)
        eval_env = DummyVecEnv([functools.partial(make_env, env_config, config.seed + 99_991)])
        vec_name = vec_cls.__name__
    formats = ["csv"] + (["stdout"] if progress else [])
    try:
        import tensorboard  # noqa: F401

        formats.append("tensorboard")
    except ImportError:
        pass  # not a dependency: CSV (progress.csv) is the log
    hp = config.ppo
    model = PPO(
        "MlpPolicy",
        venv,
        learning_rate=hp.learning_rate,
        n_steps=hp.n_steps,
        batch_size=hp.batch_size,
        n_epochs=hp.n_epochs,
        gamma=hp.gamma,
        gae_lambda=hp.gae_lambda,
        clip_range=hp.clip_range,
        ent_coef=hp.ent_coef,
        vf_coef=hp.vf_coef,
        max_grad_norm=hp.max_grad_norm,
        policy_kwargs={"net_arch": list(hp.net_arch), "log_std_init": hp.log_std_init},
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    if init is not None:
        _copy_network(model, *init)
        _zero_inputs(model, zero)
    elif hp.action_mean_init is not None:
        _init_action_mean(model, hp.action_mean_init)
    model.set_logger(configure(str(out / "logs"), formats))

    class _WallClock(BaseCallback):
        """Stops training at ``time_limit_s`` of wall time."""

        def __init__(self, limit: float | None) -> None:
            super().__init__()
            self.limit = limit
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            return self.limit is None or time.perf_counter() - self.t0 < self.limit

    per_env = max(1, config.n_envs)
    evaluator = EvalCallback(
        eval_env,
        n_eval_episodes=config.eval_episodes,
        eval_freq=max(1, config.eval_freq // per_env),
        best_model_save_path=str(out / "best"),
        log_path=str(out / "eval"),
        # As the agent flies: a decision network whose mean never commits is chosen by its draws.
        deterministic=bool(agent.params.get("deterministic", True)),
        verbose=1 if progress else 0,
    )
    checkpoints = CheckpointCallback(
        save_freq=max(1, config.checkpoint_freq // per_env),
        save_path=str(out / "checkpoints"),
        name_prefix="ppo",
    )
    t0 = time.perf_counter()
    try:
        model.learn(
            total_timesteps=config.total_timesteps,
            callback=CallbackList([checkpoints, evaluator, _WallClock(config.time_limit_s)]),
        )
    finally:
        wall = time.perf_counter() - t0
        model.save(str(out / "final.zip"))
        venv.close()
        eval_env.close()
    best = out / "best" / "best_model.zip"
    chosen = best if best.is_file() else out / "final.zip"
    model_path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(chosen, model_path)
    history: list[dict[str, float]] = []
    npz = out / "eval" / "evaluations.npz"
    if npz.is_file():
        ev = np.load(npz)
        history = [
            {
                "timesteps": int(t),
                "mean_return": round(float(r.mean()), 3),
                "std_return": round(float(r.std()), 3),
            }
            for t, r in zip(ev["timesteps"], ev["results"], strict=True)
        ]
    figures = {
        "timesteps": int(model.num_timesteps),
        "wall_time_s": round(wall, 1),
        "steps_per_s": round(model.num_timesteps / wall, 1) if wall > 0 else math.nan,
        "n_envs": config.n_envs,
        "vec_env": vec_name,
        "seed": config.seed,
        "hardware": f"{platform.processor() or platform.machine()}, {_cpu_count()} CPU cores, no GPU",
        "log_formats": formats,
        "model": str(model_path),
        "chosen": chosen.name if chosen == best else "final.zip",
        "best_mean_return": None if not history else max(h["mean_return"] for h in history),
        "evaluations": history,
        "config": config.model_dump(mode="json"),
    }
    (out / "training.json").write_text(json.dumps(figures, indent=2), encoding="utf-8")
    return figures


def _load_weights(model: Any, path: Path) -> None:
    """Copy the network of the SB3 PPO zip at ``path`` into ``model`` (``init_model``).

    Raises:
        ValueError: one line naming ``init_model``: a missing file, or a network of another shape.
    """
    _copy_network(model, *_init_network(path))


def _init_network(path: Path) -> tuple[Any, str]:
    """The SB3 PPO model at ``path`` and its file name (``init_model``); a missing file is one line."""
    from stable_baselines3 import PPO

    if not path.is_file():
        raise ValueError(f"init_model: no such file: {path}")
    verify_shipped(path)  # a shipped model as the start: refused if it is not the shipped one
    return PPO.load(str(path), device="cpu"), path.name


def _init_action_mean(model: Any, mean: float) -> None:
    """Set a fresh SB3 PPO network's mean action to about ``mean`` in every state (``action_mean_init``):
    the actor's output bias (its weights start at SB3's 0.01-gain orthogonal init, so they add little)."""
    import torch

    with torch.no_grad():
        model.policy.action_net.bias.fill_(float(mean))


def _copy_network(model: Any, source: Any, name: str) -> None:
    """Copy ``source``'s policy weights into ``model``'s; another shape is one line naming ``init_model``.

    A source that observes FEWER features is widened: the feature sets only append
    (:func:`~marl_land.policies.learned.feature_names`: set 2 is set 1 plus the watch features), so the
    first layers' weights are copied for the old inputs and the new inputs' start at zero. The widened
    network acts exactly as the source did, and training teaches it to use the new inputs.
    """
    import torch

    from marl_land.policies.learned import feature_names

    old, new = source.observation_space.shape, model.observation_space.shape
    n_old, n_new = old[0], new[0]
    widen = (n_old, n_new) == (len(feature_names(1)), len(feature_names(2)))
    if old != new and not widen:
        raise ValueError(
            f"init_model: {name} observes {source.observation_space.shape}, this training "
            f"{model.observation_space.shape}"
        )
    state = source.policy.state_dict()
    if widen:
        target = model.policy.state_dict()
        for key, tensor in state.items():
            want = target.get(key)
            if want is not None and tensor.ndim == 2 and tensor.shape[1] == n_old and want.shape[1] == n_new:
                wide = torch.zeros(tensor.shape[0], n_new, dtype=tensor.dtype)
                wide[:, :n_old] = tensor
                state[key] = wide
    try:
        model.policy.load_state_dict(state)
    except RuntimeError as err:  # torch's message lists every mismatched tensor, one per line
        detail = " ".join(str(err).split())
        raise ValueError(f"init_model: {name}'s network does not match net_arch ({detail})") from None


def _input_indices(agent: Any, names: list[str]) -> list[int]:
    """Positions of ``names`` in ``agent``'s observation; an unknown name is one line naming the field."""
    from marl_land.policies.learned import DETECTOR_FEATURE_NAMES, feature_names

    known = feature_names(agent.params.get("feature_set", "basic"))
    detector = [n for n in known if n in DETECTOR_FEATURE_NAMES]
    names = list(dict.fromkeys(m for n in names for m in (detector if n == "detector" else [n])))
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"init_zero_inputs: not features of the agent's feature_set: {', '.join(unknown)}")
    return [known.index(n) for n in names]


def _zero_inputs(model: Any, indices: list[int]) -> None:
    """Zero the first layers' weights of the inputs at ``indices``: the actor's and the critic's."""
    import torch

    if not indices:
        return
    policy = model.policy
    firsts = []
    for seq, head in (
        (policy.mlp_extractor.policy_net, policy.action_net),
        (policy.mlp_extractor.value_net, policy.value_net),
    ):
        firsts.append(next((m for m in seq if isinstance(m, torch.nn.Linear)), head))  # net_arch []: the head
    with torch.no_grad():
        for layer in firsts:
            layer.weight[:, indices] = 0.0


def _cpu_count() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def evaluate(
    model: str | Path | None = None,
    agent: str | AgentSpec = "level2_ppo",
    episodes: int = 20,
    seed: int = 50_000,
    max_time: float = 60.0,
    scenario: ScenarioSpec | None = None,
    level1_stress: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The model flown in the emulated env for ``episodes`` (seeds ``seed + i``): with its mean action, or,
    where the agent says ``deterministic: false``, with draws from its Gaussian seeded by the episode.

    ``agent`` is an agent file or a spec (:func:`training_agent` gives a training config's, with its
    ``agent_params``: the ablation's ``box_features: false`` must be flown as it was trained);
    ``scenario`` None is the emulated env's default (``compare_level2``'s randomisation), ``level1_stress``
    None flies the scripted Level I without its stress behaviours (a training config's ``level1_stress``:
    as it trained).

    Returns rates over the episodes (``success_rate``, ``collision_rate``, ``premature_rate``: decided
    before Level I's touch-down, ``level2_first_rate``: touched down while Level I was airborne,
    ``waited_rate``, ``level2_on_target_rate``), mean times (s), how Level II's touch-down time follows
    Level I's (``landing_time_slope`` and ``landing_time_r``,
    :func:`~marl_land.runner.report.landing_time_fit`) and the per-episode summaries.
    """
    from marl_land.baseline.emulated import EmulatedLandingEnv
    from marl_land.config import AgentSpec, load_agent
    from marl_land.policies.learned import load_model_policy
    from marl_land.runner.report import landing_time_fit

    spec = agent if isinstance(agent, AgentSpec) else load_agent(agent)
    path = (
        Path(model)
        if model is not None
        else _resolve(str(spec.params.get("model", "weights/level2_ppo.zip")))
    )
    env = EmulatedLandingEnv(agent=spec, max_time=max_time, scenario=scenario, level1_stress=level1_stress)
    deterministic = bool(spec.params.get("deterministic", True))
    draw = np.random.default_rng(0)
    decide = load_model_policy(
        path,
        deterministic=deterministic,
        n_features=env.observation_space.shape[0],
        n_actions=env.action_space.shape[0],
        rng=draw,
    )
    rows = []
    t0 = time.perf_counter()
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + i)
            # deterministic: false: the action draws of episode i come from seed + i (it repeats).
            draw.bit_generator.state = np.random.default_rng(seed + i).bit_generator.state
            ret, done = 0.0, False
            info: dict[str, Any] = {}
            while not done:
                obs, r, term, trunc, info = env.step(decide(obs))
                ret += r
                done = term or trunc
            rows.append({**info["episode_summary"], "return": round(ret, 3), "seed": seed + i})
    finally:
        env.close()
    n = len(rows)

    def rate(key: str) -> float:
        return round(sum(bool(r[key]) for r in rows) / n, 4)

    def mean(key: str) -> float | None:
        vals = [r[key] for r in rows if r[key] is not None]
        return round(float(np.mean(vals)), 3) if vals else None

    return {
        "model": str(path),
        "episodes": n,
        "seed": seed,
        "success_rate": rate("success"),
        "collision_rate": rate("collision"),
        "crash_rate": rate("crashed"),
        "premature_rate": rate("premature"),
        "level2_first_rate": rate("level2_first"),
        "waited_rate": rate("waited"),
        "level2_on_target_rate": rate("level2_on_target"),
        "mean_level2_landed_s": mean("level2_landed_s"),
        "mean_level1_landed_s": mean("level1_landed_s"),
        "mean_intrusion_s": mean("intrusion_s"),
        "mean_return": mean("return"),
        "deterministic": deterministic,
        **landing_time_fit(
            [
                (r["level1_landed_s"], r["level2_landed_s"])
                for r in rows
                if r["level1_landed_s"] is not None and r["level2_landed_s"] is not None
            ]
        ),
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "per_episode": rows,
    }
