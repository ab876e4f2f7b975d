"""The learned lander's decision action (``action: decision``): hover at the vantage point until the network
commits, then the rules' cruise to the zone and the landing; the commit is final and is the decision."""

from __future__ import annotations

import numpy as np
import pytest

from marl_land.baseline.emulated import EmulatedLandingEnv
from marl_land.config import load_agent, load_world
from marl_land.policies.learned import LearnedLander, LearnedLanderParams, action_dim
from marl_land.policies.registry import lander_spec


def test_action_sizes():
    assert action_dim("velocity") == 3 and action_dim("decision") == 1
    assert LearnedLanderParams().action == "velocity"  # every earlier model keeps its action
    with pytest.raises(ValueError, match="action"):
        LearnedLanderParams(action="hover")


def test_decider_hovers_at_the_vantage_until_it_commits_then_lands_in_its_zone():
    env = EmulatedLandingEnv(agent="level2_ppo_decide", max_time=120.0)
    assert env.action_space.shape == (1,)
    assert env.observation_space.shape == (34,)
    lander = env.lander
    home = np.asarray(lander.spec.home[:2])
    env.reset(seed=4)
    states, offsets, steps = set(), [], 0
    while lander.time < 30.0:
        _, _, terminated, truncated, info = env.step(np.array([-0.3], np.float32))  # not yet
        assert not (terminated or truncated)
        steps += 1
        states.add(info["state"])
        truth = env.truth.position
        offsets.append(float(np.hypot(*(truth[:2] - home))))
        assert abs(truth[2] - lander.params.cruise_height) < 0.15
    # One decision per command_hold (1 s), hovering where it took off, looking at Level I's pad.
    assert steps == pytest.approx(30.0 - 5.5, abs=2.5)
    assert max(offsets) < 0.25, max(offsets)
    assert states <= {"normal", "waiting"} and lander.decision_time is None and not lander.committed
    assert "waiting" in states  # Level I, in view from the vantage, was confirmed
    commit_time = lander.time
    _, _, terminated, truncated, info = env.step(np.array([0.2], np.float32))
    # The commit is the decision, and the rest of the episode is that one step: no more actions asked.
    assert terminated and not truncated
    summary = info["episode_summary"]
    assert summary["decision_s"] == pytest.approx(commit_time, abs=0.05)
    assert summary["level2_landed"] and summary["level2_on_target"]
    assert summary["level2_landed_s"] > commit_time + 3.0  # flown to the zone, then down


def test_a_negative_action_never_commits_and_a_positive_one_does_for_good():
    agent = load_agent("level2_ppo_decide")
    params = LearnedLanderParams(**agent.params)
    spec = lander_spec(agent, load_world("paper_lab"), 1 / 48)
    lander = LearnedLander(spec, params, policy=lambda f: np.array([-1.0], np.float32))
    lander.reset(0)
    lander.state = "normal"  # airborne, as after the take-off
    lander.pose.height = params.cruise_height
    obs = {"image_stamp": np.zeros(1)}
    lander._due = True
    lander.command(np.array([-0.01]))
    assert lander.state == "normal" and not lander.committed and lander.decision_time is None
    assert lander._next_decision == lander.tick - 1 + round(params.command_hold * 48)
    lander.features_builder.seen_at = 0.5  # Level I confirmed
    lander._due = True
    lander.command(np.array([0.0]))  # zero is not a commit
    assert lander.state == "waiting" and not lander.committed
    lander._due = True
    lander.command(np.array([0.4]))
    assert lander.committed and lander.state == "moving"
    assert lander.decision_time == pytest.approx(lander.time - 1 / 48)
    lander.state = "moving"
    lander._next_decision = 0
    # Committed: observe() asks for no more decisions, whatever the timer says.
    lander._sense = lambda observation: False  # type: ignore[method-assign]
    lander.detect = lambda observation, new_frame: []  # type: ignore[method-assign]
    assert lander.observe(obs) is False


@pytest.mark.slow
def test_a_model_of_the_other_action_is_one_line(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import PPO

    from marl_land.policies.learned import feature_names, load_model_policy

    env = gym.make("Pendulum-v1")
    env.observation_space = gym.spaces.Box(-10, 10, (len(feature_names(2)),), np.float32)
    env.action_space = gym.spaces.Box(-1, 1, (3,), np.float32)
    PPO("MlpPolicy", env, device="cpu", policy_kwargs={"net_arch": [8]}).save(tmp_path / "velocity.zip")
    with pytest.raises(ValueError, match=r"action shape \(3,\) \(action: velocity\), expected \(1,\)"):
        load_model_policy(tmp_path / "velocity.zip", n_features=len(feature_names(2)), n_actions=1)
    n = len(feature_names(2))
    decide = load_model_policy(tmp_path / "velocity.zip", n_features=n, n_actions=3)
    x = np.random.default_rng(3).normal(0.0, 1.0, n).astype(np.float32)
    mean = decide(x)
    assert mean.shape == (3,) and np.array_equal(decide(x), mean)
    # deterministic: false draws from the Gaussian with the generator given: the same seed, the same draws.
    rng = np.random.default_rng(7)
    sample = load_model_policy(tmp_path / "velocity.zip", False, n, 3, rng=rng)
    first = [sample(x) for _ in range(50)]
    rng.bit_generator.state = np.random.default_rng(7).bit_generator.state
    again = [sample(x) for _ in range(50)]
    np.testing.assert_array_equal(np.array(first), np.array(again))
    draws = np.array(first)
    assert np.all(np.abs(draws) <= 1.0) and draws.std(axis=0).min() > 0.1  # SB3's default std is 1
    assert np.allclose(draws.mean(axis=0), mean, atol=0.35)


@pytest.mark.slow
def test_action_mean_init_starts_a_fresh_network_waiting():
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    from marl_land.baseline.train import PPOSpec, _init_action_mean

    assert PPOSpec().action_mean_init is None
    with pytest.raises(ValueError, match="action_mean_init"):
        PPOSpec(action_mean_init=-5.0)
    env = gym.make("Pendulum-v1")
    env.observation_space = gym.spaces.Box(-10, 10, (34,), np.float32)
    env.action_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64]})
    _init_action_mean(model, -1.25)
    x = torch.as_tensor(np.random.default_rng(0).uniform(-10, 10, (64, 34)).astype(np.float32))
    with torch.no_grad():
        mean = model.policy.get_distribution(x).distribution.mean
    assert torch.all((mean - -1.25).abs() < 0.1)  # about -1.25 wherever it is in the state space
