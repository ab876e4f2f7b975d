"""What a learned Level II did in the emulated env, beyond ``marl-land baseline eval``'s rates.

The model card's diagnoses (``agents/weights/MODEL_CARD_level2_ppo.md``), as ``marl-land table`` tools:

* :func:`decide_diag` (``marl-land table decide-diag CONFIG``): the learned decision's chance to commit at
  each decision against the time since Level I's touch-down (``results/ppo_learned_decision/
  decide_diag_late.txt``);
* :func:`watch_diag` (``marl-land table watch-diag CONFIG SCENARIO_CONFIG``): how much of Level I the
  input of a learned lander showed, per episode (``results/ppo_watch_features/watch_diag_watch_late.txt``);
* :func:`eval_summary` (``marl-land table eval-summary EVAL_JSON ...``): the files of ``marl-land baseline
  eval --per-episode --json`` as counts with Wilson 95 % intervals, one line per file.

Each returns the lines it prints. The episodes are those of ``marl-land baseline eval`` (seeds 50000 + i;
a stochastic policy's draws of episode i seeded by 50000 + i), so a line repeats from run to run.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["EVAL_SEED", "decide_diag", "eval_summary", "watch_diag"]

EVAL_SEED = 50_000
"""The first episode's seed, as ``marl-land baseline eval``'s default."""

COMMIT_BINS = ((-math.inf, -30.0), (-30.0, -10.0), (-10.0, 0.0), (0.0, 3.0), (3.0, 10.0), (10.0, math.inf))
""":func:`decide_diag`'s bins of the time since Level I's touch-down, s."""


def _env(config: Any, flight: Any | None = None) -> Any:
    """The emulated env of a training config's agent, flown under ``flight``'s episodes (a training config:
    its ``max_time``, scenario and Level I stress; None: ``config``'s own), as ``marl-land baseline eval
    --config CONFIG [--scenario-config FLIGHT]`` flies it."""
    from marl_land.baseline.emulated import EmulatedLandingEnv
    from marl_land.baseline.train import training_agent, training_scenario

    flight = config if flight is None else flight
    agent, _ = training_agent(config)
    return EmulatedLandingEnv(
        agent=agent,
        max_time=flight.max_time,
        scenario=training_scenario(flight),
        level1_stress=flight.level1_stress,
    )


def _commit_chance(mean: float, std: float) -> float:
    """P(mean + std * N(0, 1) > 0): the chance that a draw of the decision's Gaussian commits."""
    return 0.5 * math.erfc(-mean / (std * math.sqrt(2)))


def decide_diag(config_name: str | Path, episodes: int = 8) -> list[str]:
    """How the learned decision's network acts around Level I's touch-down.

    Flies the model of the training config ``config_name`` as it flies (its draws, seeded per episode) in
    the config's emulated env for ``episodes`` and logs, at every decision, the network's mean action and its
    chance of committing, P(mean + std * N(0, 1) > 0), against the time since Level I touched down
    (negative: before). Returns one line per episode (Level I's touch-down, the decision, the success, the
    largest mean action) and one per bin of :data:`COMMIT_BINS` with decisions in it.
    """
    import torch
    from stable_baselines3 import PPO

    from marl_land.baseline.train import load_train_config, training_agent
    from marl_land.policies.learned import load_model_policy

    if episodes < 1:
        raise ValueError(f"decide-diag: --episodes: expected a positive integer, got {episodes}")
    config, _ = load_train_config(config_name)
    _, model_path = training_agent(config)
    env = _env(config)
    model = PPO.load(str(model_path), device="cpu")
    rng = np.random.default_rng(0)
    decide = load_model_policy(model_path, False, env.observation_space.shape[0], 1, rng=rng)
    out: list[str] = []
    rows: list[tuple[float | None, float, float]] = []  # (time since Level I's touch-down, mean, chance)
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=EVAL_SEED + i)
            rng.bit_generator.state = np.random.default_rng(EVAL_SEED + i).bit_generator.state
            log: list[tuple[float, float, float]] = []
            done, info = False, {}
            while not done:
                with torch.no_grad():
                    dist = model.policy.get_distribution(torch.as_tensor(obs.reshape(1, -1))).distribution
                # A Box action: one torch Normal (SB3 types a list for its multi-categorical distributions).
                assert isinstance(dist, torch.distributions.Normal)
                mean, std = float(dist.mean[0, 0]), float(dist.stddev[0, 0])
                log.append((env.lander.time, mean, _commit_chance(mean, std)))
                obs, _, term, trunc, info = env.step(decide(obs))
                done = term or trunc
            summary = info["episode_summary"]
            l1 = summary["level1_landed_s"]
            rows += [(None if l1 is None else t - l1, m, p) for t, m, p in log]
            out.append(
                f"seed {EVAL_SEED + i}: L1 down {l1}, decision {summary['decision_s']}, success "
                f"{summary['success']}, max mean {max(m for _, m, _ in log):.2f}"
            )
    finally:
        env.close()
    for lo, hi in COMMIT_BINS:
        sel = [(m, p) for d, m, p in rows if d is not None and lo <= d < hi]
        if sel:
            means, chances = np.array(sel).T
            out.append(
                f"since L1 down in [{lo:g}, {hi:g}) s: {len(sel)} decisions, mean action {means.mean():+.2f} "
                f"(max {means.max():+.2f}), P(commit) per decision {chances.mean():.3f}"
            )
    return out


def watch_diag(train_config: str | Path, scenario_config: str | Path, episodes: int = 6) -> list[str]:
    """How much of Level I a learned lander's input shows, per emulated episode.

    The model and agent of ``train_config`` flown deterministically under ``scenario_config``'s episodes (as
    ``marl-land baseline eval --config TRAIN_CONFIG --scenario-config SCENARIO_CONFIG``) for ``episodes``:
    one line per episode with its decisions, those with a box in the input, whether ``seen`` was ever set,
    the largest ``rest_s`` and ``jump_max``, and both touch-down times (s; None: not down). The agent must
    have the second feature set (``feature_set: watch``).
    """
    from marl_land.baseline.train import load_train_config, training_agent
    from marl_land.policies.learned import load_model_policy

    if episodes < 1:
        raise ValueError(f"watch-diag: --episodes: expected a positive integer, got {episodes}")
    config, _ = load_train_config(train_config)
    flight, _ = load_train_config(scenario_config)
    _, model = training_agent(config)
    env = _env(config, flight)
    names = env.lander.features_builder.names
    missing = [n for n in ("box_visible", "seen", "rest_s", "jump_max") if n not in names]
    if missing:
        env.close()
        raise ValueError(f"watch-diag: {train_config}: the agent's features lack {', '.join(missing)}")
    box, seen, rest, jump = (names.index(n) for n in ("box_visible", "seen", "rest_s", "jump_max"))
    decide = load_model_policy(model, deterministic=True, n_features=env.observation_space.shape[0])
    out: list[str] = []
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=EVAL_SEED + i)
            n = with_box = 0
            ever_seen = max_rest = max_jump = 0.0
            done, info = False, {}
            while not done:
                obs, _, term, trunc, info = env.step(decide(obs))
                n += 1
                with_box += int(obs[box] > 0)
                ever_seen = max(ever_seen, float(obs[seen]))
                max_rest, max_jump = max(max_rest, float(obs[rest])), max(max_jump, float(obs[jump]))
                done = term or trunc
            summary = info["episode_summary"]
            l1, l2 = (
                None if t is None else round(t, 1)
                for t in (summary["level1_landed_s"], summary["level2_landed_s"])
            )
            out.append(
                f"seed {EVAL_SEED + i}: decisions {n}, with a box {with_box}, seen {ever_seen:.0f}, "
                f"max rest_s {max_rest:.1f}, max jump_max {max_jump:.2f}, L1 down {l1}, L2 down {l2}"
            )
    finally:
        env.close()
    return out


def eval_summary(paths: Sequence[str | Path]) -> list[str]:
    """One line per file of ``marl-land baseline eval --per-episode --json``: the episodes, counts of
    success, Level II down first, premature decision and contact with Wilson 95 % intervals, on target,
    never landed, Level II's mean touch-down, the decision's latency after Level I's touch-down (where both
    are known), how Level II's touch-down follows Level I's (slope, r) and the wall time.

    :raises ValueError: a file that is not such an output (no ``per_episode``: flown without
        ``--per-episode``).
    """
    from marl_land.runner.report import wilson

    out: list[str] = []
    for path in map(Path, paths):
        data = json.loads(path.read_text(encoding="utf-8"))
        rows = data.get("per_episode") if isinstance(data, dict) else None
        if not rows:
            raise ValueError(
                f"eval-summary: {path}: no per_episode list (marl-land baseline eval --per-episode)"
            )

        def count(key: str, rows: list[dict[str, Any]] = rows) -> str:
            k = sum(bool(r[key]) for r in rows)
            lo, hi = wilson(k, len(rows))
            return f"{k} [{lo:.2f}, {hi:.2f}]"

        latency = [
            r["decision_s"] - r["level1_landed_s"]
            for r in rows
            if r["decision_s"] is not None and r["level1_landed_s"] is not None
        ]
        down = [r["level2_landed_s"] for r in rows if r["level2_landed_s"] is not None]
        lat = (
            f"median {np.median(latency):.1f} s (range {min(latency):.1f} to {max(latency):.1f})"
            if latency
            else "-"
        )
        mean_down = f"{np.mean(down):.1f} s" if down else "-"
        out.append(
            f"{path.stem}: n {len(rows)}, success {count('success')}, L2 first {count('level2_first')}, "
            f"premature {count('premature')}, contact {count('collision')}, on target "
            f"{sum(bool(r['level2_on_target']) for r in rows)}, "
            f"never landed {sum(not r['level2_landed'] for r in rows)}, "
            f"L2 touch-down mean {mean_down}, decision after L1 down: {lat}, "
            f"slope {data.get('landing_time_slope')} (r {data.get('landing_time_r')}), "
            f"wall {data.get('wall_time_s')} s"
        )
    return out
