"""PPO (Stable-Baselines3) training and evaluation of the learned Level II on the emulated env.

:func:`train` reads a :class:`PPOTrainConfig` (``training/level2_ppo_train.yaml``): ``n_envs`` emulated envs
(:class:`~marl_land.baseline.emulated.EmulatedLandingEnv`) in a ``SubprocVecEnv`` (one per core), an
``EvalCallback`` on a separate emulated env (deterministic actions, best model kept), periodic checkpoints,
a wall-time cap, and logs through SB3's logger: CSV and stdout always, TensorBoard only when the
``tensorboard`` package is importable (it is not a dependency). The model with the best evaluation return
is copied to the agent's ``model`` path (``agents/weights/level2_ppo.zip``), with ``training.json`` (steps,
wall time, steps per second, evaluation history) beside the logs.

:func:`evaluate` flies the saved model in the emulated env through the same decision function the run-time
policy uses (:func:`~marl_land.policies.learned.load_model_policy`) and reports success, collision and
premature-decision rates. The real (rendered) evaluation is ``marl-land run`` with ``agents/level2_ppo.yaml``.
"""

from __future__ import annotations

import functools
import json
import math
import platform
import shutil
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from marl_land import assets

__all__ = ["PPOSpec", "PPOTrainConfig", "evaluate", "load_train_config", "train"]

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
    vec_env: Literal["subproc", "dummy"] = "subproc"
    max_time: float = Field(60.0, gt=0)
    """Episode limit in the emulated env, s."""
    eval_freq: int = Field(10_000, ge=1)
    """Evaluate every this many decisions over all envs."""
    eval_episodes: int = Field(10, ge=1)
    checkpoint_freq: int = Field(20_000, ge=1)
    """Checkpoint every this many decisions over all envs."""
    ppo: PPOSpec = PPOSpec()


def _resolve(path: str) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() else assets.data_dir("agents") / p


def load_train_config(path: str | Path | None = None) -> tuple[PPOTrainConfig, Path]:
    """A training config by path (None: the shipped :data:`DEFAULT_CONFIG`). An agent file (``policy:``)
    is accepted too: it is trained with the default settings. Any problem -> one ``ValueError`` line."""
    from marl_land.config import _format_error, read_yaml

    file = Path(path) if path is not None else assets.data_dir("training") / DEFAULT_CONFIG
    if not file.is_file():
        raise ValueError(f"{file}: no such training config")
    data = read_yaml(file)
    if "policy" in data:  # an agent file: train it with the defaults
        data = {"agent": str(file.resolve())}
    try:
        return PPOTrainConfig.model_validate(data), file
    except ValidationError as err:
        raise ValueError(_format_error(str(file), err)) from None


def _agent_and_model(config: PPOTrainConfig) -> tuple[Path, Path]:
    from marl_land.config import load_agent

    candidate = _resolve(config.agent)  # relative to agents/ first, else a shipped name or a path
    agent = load_agent(candidate if candidate.is_file() else config.agent)
    if agent.policy != "learned_lander":
        raise ValueError(f"{agent.source}: policy: expected learned_lander, got {agent.policy!r}")
    model = config.model_out or str(agent.params.get("model", "weights/level2_ppo.zip"))
    return Path(agent.source), _resolve(model)


def make_env(agent: str, max_time: float, seed: int | None = None) -> Any:
    """One emulated env wrapped in SB3's ``Monitor`` (episode returns and lengths), seeded."""
    from stable_baselines3.common.monitor import Monitor

    from marl_land.baseline.emulated import EmulatedLandingEnv

    env = Monitor(EmulatedLandingEnv(agent=agent, max_time=max_time))
    env.reset(seed=seed)
    return env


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

    torch.set_num_threads(1)  # the envs take the cores
    agent_path, model_path = _agent_and_model(config)
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    factories = [
        functools.partial(make_env, str(agent_path), config.max_time, config.seed + 1000 * i)
        for i in range(config.n_envs)
    ]
    vec_cls = SubprocVecEnv if config.vec_env == "subproc" and config.n_envs > 1 else DummyVecEnv
    venv = vec_cls(factories)
    eval_env = DummyVecEnv(
        [functools.partial(make_env, str(agent_path), config.max_time, config.seed + 99_991)]
    )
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
        deterministic=True,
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
        "vec_env": vec_cls.__name__,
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


def _cpu_count() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def evaluate(
    model: str | Path | None = None,
    agent: str = "level2_ppo",
    episodes: int = 20,
    seed: int = 50_000,
    max_time: float = 60.0,
) -> dict[str, Any]:
    """The model flown deterministically in the emulated env for ``episodes`` (seeds ``seed + i``).

    Returns rates over the episodes (``success_rate``, ``collision_rate``, ``premature_rate``: decided
    before Level I's touch-down, ``level2_first_rate``: touched down while Level I was airborne,
    ``waited_rate``, ``level2_on_target_rate``), mean times (s) and the per-episode summaries.
    """
    from marl_land.baseline.emulated import EmulatedLandingEnv
    from marl_land.config import load_agent
    from marl_land.policies.learned import load_model_policy

    spec = load_agent(agent)
    path = (
        Path(model)
        if model is not None
        else _resolve(str(spec.params.get("model", "weights/level2_ppo.zip")))
    )
    decide = load_model_policy(path, deterministic=True)
    env = EmulatedLandingEnv(agent=spec, max_time=max_time)
    rows = []
    t0 = time.perf_counter()
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + i)
            ret, done, info = 0.0, False, {}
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
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "per_episode": rows,
    }
