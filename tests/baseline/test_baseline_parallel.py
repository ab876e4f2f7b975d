"""Training through PettingZoo: the emulated env as a ParallelEnv, SuperSuit's SB3 VecEnv, the ablation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from marl_land.policies.learned import (
    BOX_FEATURE_NAMES,
    FEATURE_NAMES,
    FeatureBuilder,
    LearnedLanderParams,
)

MAX_TIME = 8.0  # s: short episodes (the take-off alone is ~3 s of it)


@pytest.fixture(scope="module")
def par_env():
    from marl_land.baseline.parallel import parallel_env

    env = parallel_env(max_time=MAX_TIME)
    yield env
    env.close()


@pytest.mark.slow
def test_parallel_api_test_passes(par_env):
    from pettingzoo.test import parallel_api_test

    parallel_api_test(par_env, num_cycles=12)


def test_agents_spaces_and_metadata(par_env):
    from marl_land.baseline.emulated import EmulatedLandingEnv
    from marl_land.baseline.parallel import EmulatedLandingParallelEnv

    assert isinstance(par_env, EmulatedLandingParallelEnv) and isinstance(par_env.env, EmulatedLandingEnv)
    assert par_env.possible_agents == ["level_2"]
    assert par_env.metadata == {
        "name": "marl_land_emulated_v0",
        "render_modes": [],
        "is_parallelizable": True,
    }
    assert par_env.observation_space("level_2") is par_env.env.observation_space
    assert par_env.action_space("level_2") is par_env.env.action_space
    assert par_env.observation_space("level_2").shape == (len(FEATURE_NAMES),)
    assert par_env.action_space("level_2").shape == (3,)
    with pytest.raises(KeyError, match="level_1"):
        par_env.observation_space("level_1")  # Level I is the scripted mission inside, not an agent


@pytest.mark.slow
def test_reset_with_a_seed_is_reproducible_and_agents_leave_when_done(par_env):
    a, info = par_env.reset(seed=11)
    b, _ = par_env.reset(seed=11)
    assert set(a) == {"level_2"} and set(info) == {"level_2"} and par_env.agents == ["level_2"]
    np.testing.assert_array_equal(a["level_2"], b["level_2"])
    c, _ = par_env.reset(seed=12)
    assert not np.array_equal(a["level_2"], c["level_2"])
    done = False
    while not done:
        _, rew, term, trunc, infos = par_env.step({"level_2": np.zeros(3, np.float32)})  # hover
        done = term["level_2"] or trunc["level_2"]
    assert par_env.agents == [] and trunc["level_2"] and infos["level_2"]["TimeLimit.truncated"]
    assert "episode_summary" in infos["level_2"] and isinstance(rew["level_2"], float)
    with pytest.raises(RuntimeError, match="reset"):
        par_env.step({"level_2": np.zeros(3, np.float32)})


@pytest.mark.slow
def test_supersuit_vec_env_shapes_seeds_and_ppo_learns():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from marl_land.baseline.emulated import EmulatedEnvConfig
    from marl_land.baseline.train import make_env, make_vec_env

    venv = make_vec_env(EmulatedEnvConfig(max_time=MAX_TIME), n_envs=2, num_cpus=0, seed=5)
    try:
        assert isinstance(venv, VecMonitor) and venv.num_envs == 2
        assert venv.observation_space.shape == (len(FEATURE_NAMES),) and venv.action_space.shape == (3,)
        obs = venv.reset()
        assert obs.shape == (2, len(FEATURE_NAMES)) and obs.dtype == np.float32
        # Env i starts from seed + i: the Gymnasium env with that seed starts the same episode.
        for i in range(2):
            first, _ = make_env(EmulatedEnvConfig(max_time=MAX_TIME), seed=5 + i).unwrapped.reset(seed=5 + i)
            np.testing.assert_array_equal(obs[i], first)
        venv.seed(5)
        np.testing.assert_array_equal(venv.reset(), obs)
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
        model.learn(total_timesteps=64)
        assert model.num_timesteps >= 64
        assert model.ep_info_buffer and {"r", "l"} <= set(model.ep_info_buffer[0])  # VecMonitor's records
    finally:
        venv.close()


def _builder(box_features: bool) -> FeatureBuilder:
    return FeatureBuilder((0.75, 3.1), (0.0, 3.1), math.pi / 2, (480, 360), 0.5, box_features=box_features)


def test_no_box_features_zeroes_exactly_the_detector_features():
    history = [f"hist{i}_{k}" for i in (1, 2, 3) for k in ("dx", "dy", "valid")]
    box = ["box_visible", "box_cx", "box_cy", "box_w", "box_h", "box_conf"]
    detector = [*box, *history, "seen", "seen_for_s"]
    assert list(BOX_FEATURE_NAMES) == detector
    assert LearnedLanderParams().box_features is True
    with_box, without = _builder(True), _builder(False)
    rng = np.random.default_rng(0)
    box_idx = [FEATURE_NAMES.index(n) for n in BOX_FEATURE_NAMES]
    rest_idx = [i for i in range(len(FEATURE_NAMES)) if i not in box_idx]
    seen_nonzero = np.zeros(len(FEATURE_NAMES), bool)
    for k in range(12):
        box = (np.array([240.0 + 9 * k, 150.0 - 4 * k, 40.0, 20.0]), 0.9) if k % 5 else None
        args = dict(
            position=rng.normal(0.0, 1.0, 3),
            velocity=rng.normal(0.0, 0.2, 3),
            yaw=float(rng.uniform(-3, 3)),
            height=0.7,
            fix_age=0.1 * k if k else None,
            box=box,
        )
        a, b = with_box.update(0.25 * k, **args), without.update(0.25 * k, **args)
        np.testing.assert_array_equal(a[rest_idx], b[rest_idx])  # the rest is untouched
        assert not b[box_idx].any()
        seen_nonzero |= a != 0
    assert seen_nonzero[box_idx].all()  # each detector feature was non-zero at some point with the box on
    assert without.seen_at == with_box.seen_at == 0.25  # still kept: it labels the lander's states


@pytest.mark.slow
def test_no_box_flag_reaches_the_emulated_observations():
    from marl_land.baseline.parallel import parallel_env
    from marl_land.config import load_agent

    agent = load_agent("level2_ppo")
    box_idx = [FEATURE_NAMES.index(n) for n in BOX_FEATURE_NAMES]
    seen = {}
    for flag in (True, False):
        spec = agent.model_copy(update={"params": {**agent.params, "box_features": flag}})
        env = parallel_env(agent=spec, max_time=MAX_TIME)
        try:
            obs, _ = env.reset(seed=3)
            rows = [obs["level_2"]]
            while env.agents:
                obs, *_ = env.step({"level_2": np.zeros(3, np.float32)})
                rows.append(obs["level_2"])
            seen[flag] = np.stack(rows)[:, box_idx]
        finally:
            env.close()
    assert seen[True].any()  # Level I is in view on this seed: the box features are there
    assert not seen[False].any()


def test_ablation_training_config_loads():
    from marl_land.baseline.train import load_train_config, training_agent

    main, _ = load_train_config(None)
    ablation, path = load_train_config("level2_ppo_no_box_train")
    assert path.name == "level2_ppo_no_box_train.yaml"
    assert main.vec_env == ablation.vec_env == "supersuit"
    assert ablation.agent_params["box_features"] is False
    differ = {
        k for k, v in ablation.model_dump().items() if v != main.model_dump()[k]
    }  # the same training but the agent's box flag, its model file and the run folder
    assert differ == {"agent_params", "out_dir"}
    agent, model = training_agent(ablation)
    assert agent.params["box_features"] is False and agent.policy == "learned_lander"
    assert model.name == "level2_ppo_no_box.zip"
    assert training_agent(main)[1].name == "level2_ppo.zip"
    # The agent file that flies the ablation is the one it trained as.
    from marl_land.config import load_agent

    flown = load_agent("level2_ppo_no_box")
    assert flown.params == agent.params and flown.policy == agent.policy and flown.role == agent.role
    # The network both were fine-tuned from flies with level2_ppo's parameters but its own model.
    start = load_agent("level2_ppo_unstressed")
    assert main.init_model == ablation.init_model == start.params["model"]
    assert {**start.params, "model": None} == {**load_agent("level2_ppo").params, "model": None}


def test_training_config_errors_are_one_line(tmp_path):
    from marl_land.baseline.train import PPOTrainConfig, load_train_config, training_agent, training_scenario

    for text, word in (
        ("num_cpus: 3\nn_envs: 2\n", "num_cpus"),
        ("scenario: {sensors: bogus}\n", "sensors"),
        ("vec_env: ray\n", "vec_env"),
    ):
        bad = tmp_path / "t.yaml"
        bad.write_text(text)
        with pytest.raises(ValueError) as err:
            load_train_config(bad)
        assert word in str(err.value) and "\n" not in str(err.value), text
    with pytest.raises(ValueError, match="unknown training config 'nope'"):
        load_train_config("nope")
    with pytest.raises(ValueError, match="box_featurs"):
        training_agent(PPOTrainConfig(agent_params={"box_featurs": False}))
    # A scenario mapping replaces those keys of compare_level2's randomisation and keeps the rest.
    scenario = training_scenario(PPOTrainConfig(scenario={"sensors": "documented"}))
    assert scenario.sensors == "documented" and scenario.wind_speed == (0.0, 0.5)
    assert training_scenario(PPOTrainConfig()) is None


@pytest.mark.slow
def test_train_through_supersuit_writes_the_model(tmp_path):
    from marl_land.baseline.train import PPOTrainConfig, train

    config = PPOTrainConfig(
        agent_params={"box_features": False},
        model_out=str(tmp_path / "no_box.zip"),
        out_dir=str(tmp_path / "run"),
        total_timesteps=32,
        n_envs=2,
        vec_env="supersuit",
        num_cpus=0,
        max_time=MAX_TIME,
        eval_freq=32,
        eval_episodes=1,
        checkpoint_freq=1000,
        ppo={"n_steps": 16, "batch_size": 16, "n_epochs": 1},
    )
    figures = train(config, progress=False)
    assert (tmp_path / "no_box.zip").is_file() and figures["vec_env"] == "supersuit (ConcatVecEnv)"
    assert figures["evaluations"] and figures["chosen"] == "best_model.zip"
    saved = json.loads((tmp_path / "run" / "training.json").read_text())
    assert saved["config"]["agent_params"] == {"box_features": False}


def test_one_config_object_builds_both_envs_and_survives_pickling():
    import pickle

    from marl_land.baseline.emulated import EmulatedEnvConfig, EmulatedLandingEnv
    from marl_land.baseline.parallel import parallel_env

    config = EmulatedEnvConfig(max_time=7.0, watch_reward=0.25)
    gym_env = EmulatedLandingEnv(config, early_landing=-3.0)  # a keyword replaces the config's field
    assert gym_env.config == EmulatedEnvConfig(max_time=7.0, watch_reward=0.25, early_landing=-3.0)
    assert (gym_env.max_time, gym_env.watch_reward, gym_env.early_landing) == (7.0, 0.25, -3.0)
    assert EmulatedLandingEnv(max_time=7.0, watch_reward=0.25).config == config
    par = parallel_env(config)
    assert par.env.config == config
    copy = pickle.loads(pickle.dumps(par))  # SuperSuit's copies: a fresh env from the same arguments
    assert copy.env.config == config and copy.env is not par.env
    with pytest.raises(TypeError, match=r"unknown argument\(s\) max_tim \(known: agent, world"):
        EmulatedLandingEnv(max_tim=7.0)
    for env in (gym_env, par, copy):
        env.close()
