"""How the learned decision's network acts around Level I's touch-down (results/ppo_v7).

    python results/ppo_v7/decide_diag.py level2_ppo_decide_train 8

Flies the shipped model (its draws, as it flies, seeded as ``marl-land baseline eval``: seeds 50000 + i) in
the emulated env of a training config and logs, at every decision, the network's mean action and its chance of
committing at that decision, P(mean + std * N(0, 1) > 0), against the time since Level I touched down
(negative: before). Prints them binned.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import torch

from marl_land.baseline.command import _flight
from marl_land.baseline.emulated import EmulatedLandingEnv
from marl_land.baseline.train import load_train_config, training_agent
from marl_land.policies.learned import load_model_policy


def main(config_name: str, episodes: int) -> None:
    from stable_baselines3 import PPO

    config, _ = load_train_config(config_name)
    agent, model_path = training_agent(config)
    flight = _flight(config)
    env = EmulatedLandingEnv(agent=agent, **flight)
    model = PPO.load(str(model_path), device="cpu")
    rng = np.random.default_rng(0)
    decide = load_model_policy(model_path, False, env.observation_space.shape[0], 1, rng=rng)
    rows = []  # (time since Level I's touch-down or None, mean, p_commit)
    for i in range(episodes):
        obs, _ = env.reset(seed=50_000 + i)
        rng.bit_generator.state = np.random.default_rng(50_000 + i).bit_generator.state
        log, done, info = [], False, {}
        while not done:
            with torch.no_grad():
                dist = model.policy.get_distribution(torch.as_tensor(obs.reshape(1, -1))).distribution
            mean, std = float(dist.mean[0, 0]), float(dist.stddev[0, 0])
            log.append((env.lander.time, mean, 0.5 * math.erfc(-mean / (std * math.sqrt(2)))))
            obs, _, term, trunc, info = env.step(decide(obs))
            done = term or trunc
        s = info["episode_summary"]
        l1 = s["level1_landed_s"]
        rows += [(None if l1 is None else t - l1, m, p) for t, m, p in log]
        print(
            f"seed {50_000 + i}: L1 down {l1}, decision {s['decision_s']}, success {s['success']}, "
            f"max mean {max(m for _, m, _ in log):.2f}"
        )
    bins = [(-math.inf, -30), (-30, -10), (-10, 0), (0, 3), (3, 10), (10, math.inf)]
    for lo, hi in bins:
        sel = [(m, p) for d, m, p in rows if d is not None and lo <= d < hi]
        if sel:
            m, p = np.array(sel).T
            print(
                f"since L1 down in [{lo}, {hi}) s: {len(sel)} decisions, mean action {m.mean():+.2f} "
                f"(max {m.max():+.2f}), P(commit) per decision {p.mean():.3f}"
            )


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 8)
