"""How much of Level I a learned lander's input shows, per emulated episode (the model card's diagnosis of
the second feature set: `agents/weights/MODEL_CARD_level2_ppo.md`).

Usage: ``python results/ppo_v6/watch_diag.py TRAIN_CONFIG SCENARIO_CONFIG EPISODES``: the model and agent of
TRAIN_CONFIG flown deterministically under SCENARIO_CONFIG's episodes (as ``marl-land baseline eval --config
TRAIN_CONFIG --scenario-config SCENARIO_CONFIG``), seeds 50000 on; one line per episode: decisions, those
with a box in the input, whether ``seen`` was ever set, the largest ``rest_s`` and ``jump_max``, and both
touch-down times (s; None: not before Level II's).
"""

from __future__ import annotations

import sys

from marl_land.baseline.emulated import EmulatedLandingEnv
from marl_land.baseline.train import load_train_config, training_agent, training_scenario
from marl_land.policies.learned import load_model_policy


def main(train_config: str, scenario_config: str, episodes: int) -> None:
    config, _ = load_train_config(train_config)
    flight, _ = load_train_config(scenario_config)
    agent, model = training_agent(config)
    env = EmulatedLandingEnv(
        agent=agent,
        max_time=flight.max_time,
        scenario=training_scenario(flight),
        level1_stress=flight.level1_stress,
    )
    names = env.lander.features_builder.names
    box, seen, rest, jump = (names.index(n) for n in ("box_visible", "seen", "rest_s", "jump_max"))
    decide = load_model_policy(model, deterministic=True, n_features=env.observation_space.shape[0])
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=50_000 + i)
            n = with_box = 0
            ever_seen = max_rest = max_jump = 0.0
            done = False
            while not done:
                obs, _, term, trunc, info = env.step(decide(obs))
                n += 1
                with_box += int(obs[box] > 0)
                ever_seen = max(ever_seen, float(obs[seen]))
                max_rest, max_jump = max(max_rest, float(obs[rest])), max(max_jump, float(obs[jump]))
                done = term or trunc
            s = info["episode_summary"]
            times = (s["level1_landed_s"], s["level2_landed_s"])
            l1, l2 = (None if t is None else round(t, 1) for t in times)
            print(
                f"seed {50_000 + i}: decisions {n}, with a box {with_box}, seen {ever_seen:.0f}, "
                f"max rest_s {max_rest:.1f}, max jump_max {max_jump:.2f}, L1 down {l1}, L2 down {l2}"
            )
    finally:
        env.close()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
