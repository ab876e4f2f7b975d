"""The learned lander's second feature set (``feature_set: watch``): what lets a network without memory
watch Level I, the ablation's mask, the input clipping in flight, and the widening of a first-set model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_land.config import load_agent, load_world
from marl_land.policies.learned import (
    BOX_FEATURE_NAMES,
    CLOCK_FEATURE,
    CONFIRM_SAMPLES,
    FEATURE_NAMES,
    GROUND_CAP,
    OBS_LIMIT,
    WATCH_FEATURE_NAMES,
    FeatureBuilder,
    LearnedLander,
    LearnedLanderParams,
    feature_names,
)
from marl_land.policies.registry import lander_spec

ZONE, PAD, HEADING, SIZE = (0.75, 3.1), (0.0, 3.1), math.pi / 2, (480, 360)
STILL = dict(position=np.array([0.5, 1.0, 0.7]), velocity=np.zeros(3), yaw=HEADING, height=0.7, fix_age=0.1)


def _builder(box_features: bool = True) -> FeatureBuilder:
    return FeatureBuilder(ZONE, PAD, HEADING, SIZE, 0.5, box_features=box_features, feature_set="watch")


def _box(x: float, y: float) -> tuple[np.ndarray, float]:
    return (np.array([x, y, 40.0, 30.0]), 0.9)


def test_the_second_set_appends_to_the_first():
    names = feature_names("watch")
    assert names == feature_names(2)  # the number the set had before it was named
    assert names[: len(FEATURE_NAMES)] == FEATURE_NAMES == feature_names("basic") == feature_names(1)
    assert names[len(FEATURE_NAMES) :] == (CLOCK_FEATURE, *WATCH_FEATURE_NAMES)
    assert len(set(names)) == len(names)
    with pytest.raises(ValueError, match="feature_set"):
        feature_names(3)
    assert LearnedLanderParams().feature_set == "basic"  # the shipped first models keep their observation
    assert LearnedLanderParams(feature_set=2).feature_set == "watch"  # agent files of before the names
    with pytest.raises(ValueError, match="feature_set"):
        LearnedLanderParams(feature_set="clock")


def test_seen_needs_consecutive_samples_with_a_box():
    fb = _builder()
    v = lambda f: dict(zip(fb.names, f.tolist(), strict=True))  # noqa: E731
    # One false positive, then nothing: never seen (the first set latched on it).
    assert v(fb.update(0.0, box=_box(100, 100), ground_dist=None, **STILL))["seen"] == 0.0
    for k in range(1, 6):
        assert v(fb.update(0.5 * k, box=None, **STILL))["seen"] == 0.0
    assert fb.seen_at is None
    # A run of boxes: seen at the CONFIRM_SAMPLES-th sample, not before.
    t0 = 3.0
    for k in range(CONFIRM_SAMPLES):
        f = v(fb.update(t0 + 0.5 * k, box=_box(200, 100), ground_dist=2.0, **STILL))
        assert f["seen"] == (1.0 if k == CONFIRM_SAMPLES - 1 else 0.0)
        assert f["track_s"] == pytest.approx(0.5 * k)
    assert fb.seen_at == pytest.approx(t0 + 0.5 * (CONFIRM_SAMPLES - 1))


def test_jump_rest_and_box_age_follow_a_landing():
    fb = _builder()
    v = lambda f: dict(zip(fb.names, f.tolist(), strict=True))  # noqa: E731
    t = 0.0
    for _ in range(4):  # Level I hovers in view, 2 m beyond its pad's centre on the ground
        f = v(fb.update(t, box=_box(240, 100), ground_dist=2.0, **STILL))
        t += 0.5
    assert f["jump_max"] == 0.0 and f["rest_s"] == 0.0 and f["ground_dist_m"] == 2.0
    f = v(fb.update(t, box=_box(240, 172), ground_dist=0.1, **STILL))  # it drops onto the pad: 72 px
    assert f["jump_max"] == pytest.approx(72 / 360) and f["since_jump_s"] == 0.0 and f["rest_s"] == 0.0
    for k in range(1, 5):  # and stays there
        f = v(fb.update(t + 0.5 * k, box=_box(240, 172), ground_dist=0.05, **STILL))
    assert f["rest_s"] == pytest.approx(2.0) and f["since_jump_s"] == pytest.approx(2.0)
    assert f["jump_max"] == pytest.approx(72 / 360)  # kept: the network needs no memory of the transient
    assert f["box_age_s"] == 0.0
    t += 2.5
    f = v(fb.update(t, box=None, **STILL))  # out of view: the track and the rest end, the age counts
    assert f["track_s"] == 0.0 and f["rest_s"] == 0.0 and f["ground_dist_m"] == GROUND_CAP
    f = v(fb.update(t + 1.5, box=None, **STILL))
    assert f["box_age_s"] == pytest.approx(2.0) and f["jump_max"] == pytest.approx(72 / 360)
    f = v(fb.update(t + 60.0, box=None, **STILL))
    assert f["box_age_s"] == OBS_LIMIT and f[CLOCK_FEATURE] == pytest.approx((t + 60.0) / 10)


def test_ablation_zeroes_the_detector_features_and_keeps_the_clock():
    with_box, without = _builder(True), _builder(False)
    names = with_box.names
    detector = set(BOX_FEATURE_NAMES) | set(WATCH_FEATURE_NAMES)
    idx = np.array([n in detector for n in names])
    rng = np.random.default_rng(1)
    nonzero = np.zeros(len(names), bool)
    for k in range(40):
        box = _box(200 + 3 * k, 100 + (80 if k > 20 else 0)) if k % 9 else None
        args = dict(STILL, position=rng.normal(0.0, 1.0, 3), box=box, ground_dist=0.1 if k > 20 else 1.5)
        a, b = with_box.update(0.5 * k, **args), without.update(0.5 * k, **args)
        np.testing.assert_array_equal(a[~idx], b[~idx])
        assert not b[idx].any()
        nonzero |= a != 0
    assert nonzero[idx].all()  # every detector feature took part with the box on
    assert b[names.index(CLOCK_FEATURE)] > 0  # the ablation can still time its landing


def test_without_the_clock_only_the_clock_is_zero():
    clocked = _builder()
    blind = FeatureBuilder(ZONE, PAD, HEADING, SIZE, 0.5, feature_set="watch", clock=False)
    i = clocked.names.index(CLOCK_FEATURE)
    for k in range(12):
        args = dict(STILL, box=_box(200, 100 + 10 * k) if k > 2 else None, ground_dist=1.0)
        a, b = clocked.update(2.0 * k, **args), blind.update(2.0 * k, **args)
        assert b[i] == 0.0 and a[i] == pytest.approx(0.2 * k)
        np.testing.assert_array_equal(np.delete(a, i), np.delete(b, i))
    assert b[clocked.names.index("seen_for_s")] > 0  # the sighting's own clock stays
    # The agent parameter reaches the builder (and a training's agent_params, as stage 3 in
    # results/ppo_watch_features).
    agent = load_agent("level2_ppo_watch")
    params = LearnedLanderParams(**{**agent.params, "clock_feature": False})
    flown = LearnedLander(lander_spec(agent, load_world("paper_lab"), 1 / 48), params, policy=lambda f: f[:3])
    assert flown.features_builder.clock is False and flown.features_builder.feature_set == "watch"


@pytest.fixture(scope="module")
def lander() -> LearnedLander:
    world = load_world("paper_lab")
    agent = load_agent("level2_ppo")
    spec = lander_spec(agent, world, 1 / 48)
    params = LearnedLanderParams(feature_set="watch")
    return LearnedLander(spec, params, policy=lambda f: np.zeros(3, np.float32))


def test_ground_distance_puts_the_box_bottom_on_the_pad(lander):
    """A box whose bottom-centre pixel is the image of the pad centre is 0 m from it; one whose bottom is
    above the horizon meets no ground."""
    from marl_land.geometry import pinhole

    lander.reset(0)
    lander.pose.position = np.array([0.4, 1.2, 0.8])
    lander.pose.yaw = lander.heading
    lander.pose.rotation = np.array(
        [
            [math.cos(lander.pose.yaw), -math.sin(lander.pose.yaw), 0],
            [math.sin(lander.pose.yaw), math.cos(lander.pose.yaw), 0],
            [0, 0, 1],
        ]
    )
    pad = np.array([[*lander.spec.pad, 0.0]])
    uv, depth = pinhole(lander.spec.K, lander.pose.T_world_camera, pad)
    assert depth[0] > 0
    (u, v_px) = uv[0]
    d = lander.ground_distance((np.array([u, v_px - 15.0, 40.0, 30.0]), 0.9))
    assert d == pytest.approx(0.0, abs=0.02)  # K's distortion is small at this pixel
    beyond = lander.ground_distance((np.array([u, v_px - 40.0, 40.0, 30.0]), 0.9))  # 25 px higher: further
    assert beyond is not None and beyond > 0.2
    assert lander.ground_distance((np.array([u, 5.0, 40.0, 2.0]), 0.9)) is None  # above the horizon


def test_flight_clips_the_network_input_as_training_does(lander):
    seen: list[np.ndarray] = []
    lander._policy = lambda f: seen.append(f) or np.zeros(3, np.float32)
    lander._decide(np.full(len(lander.features_builder.names), 25.0, np.float32))
    assert seen[0].max() == OBS_LIMIT


@pytest.mark.slow
def test_a_first_set_model_is_widened_to_act_as_it_did(tmp_path):
    """``init_model`` of a first-set network into a second-set training: the old inputs keep their weights,
    the new ones start at zero, so the widened network's actions equal the old one's on any input."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    from marl_land.baseline.train import _load_weights

    def ppo(n: int, seed: int) -> PPO:
        env = gym.make("Pendulum-v1")
        env.observation_space = gym.spaces.Box(-10, 10, (n,), np.float32)
        env.action_space = gym.spaces.Box(-1, 1, (3,), np.float32)
        return PPO("MlpPolicy", env, seed=seed, device="cpu", policy_kwargs={"net_arch": [16, 16]})

    n1, n2 = len(feature_names(1)), len(feature_names(2))
    source, target = ppo(n1, 0), ppo(n2, 1)
    source.save(tmp_path / "v1.zip")
    _load_weights(target, tmp_path / "v1.zip")
    x = np.random.default_rng(0).normal(0, 1, (16, n2)).astype(np.float32)
    with torch.no_grad():
        a_old = source.policy.get_distribution(torch.as_tensor(x[:, :n1])).distribution.mean
        a_new = target.policy.get_distribution(torch.as_tensor(x)).distribution.mean
        v_old = source.policy.predict_values(torch.as_tensor(x[:, :n1]))
        v_new = target.policy.predict_values(torch.as_tensor(x))
    torch.testing.assert_close(a_new, a_old)
    torch.testing.assert_close(v_new, v_old)
    with pytest.raises(ValueError, match="init_model: v1.zip observes"):  # no narrowing, no other sizes
        _load_weights(ppo(n1 + 1, 0), tmp_path / "v1.zip")


@pytest.mark.slow
def test_zeroed_inputs_make_the_network_blind_to_them(tmp_path):
    """``init_zero_inputs``: after the copy the actor and the critic ignore those inputs, and only those."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    from marl_land.baseline.train import _input_indices, _zero_inputs

    n = len(feature_names(2))
    env = gym.make("Pendulum-v1")
    env.observation_space = gym.spaces.Box(-10, 10, (n,), np.float32)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [16, 16]})
    agent = load_agent("level2_ppo_watch")
    idx = _input_indices(agent, ["detector"])
    assert [feature_names(2)[i] for i in idx] == [*BOX_FEATURE_NAMES, *WATCH_FEATURE_NAMES]
    assert _input_indices(agent, ["box_cx", "detector"])[0] == feature_names(2).index("box_cx")
    with pytest.raises(ValueError, match="init_zero_inputs: .*no_such"):
        _input_indices(agent, ["no_such"])
    x = torch.as_tensor(np.random.default_rng(0).normal(0, 1, (8, n)).astype(np.float32))
    y = x.clone()
    y[:, idx] += 3.0  # only the zeroed inputs differ
    with torch.no_grad():
        before = model.policy.get_distribution(x).distribution.mean
        assert not torch.allclose(model.policy.get_distribution(y).distribution.mean, before)
        _zero_inputs(model, idx)
        torch.testing.assert_close(
            model.policy.get_distribution(y).distribution.mean,
            model.policy.get_distribution(x).distribution.mean,
        )
        torch.testing.assert_close(model.policy.predict_values(y), model.policy.predict_values(x))
        z = x.clone()
        z[:, 0] += 3.0  # a kept input still acts
        assert not torch.allclose(
            model.policy.get_distribution(z).distribution.mean,
            model.policy.get_distribution(x).distribution.mean,
        )


def test_every_shipped_training_config_loads_and_names_a_known_model():
    from marl_land import assets
    from marl_land.baseline.train import _input_indices, _resolve, load_train_config, training_agent

    configs = sorted(p for p in (assets.data_dir("agents").parent / "training").glob("level2_*_train.yaml"))
    assert {p.stem for p in configs} >= {"level2_ppo_watch_train", "level2_ppo_watch_no_box_train"}
    for path in configs:
        config, _ = load_train_config(path)
        agent, model = training_agent(config)
        _input_indices(agent, config.init_zero_inputs)
        if config.init_model is not None:
            assert _resolve(config.init_model).is_file(), path.name
    with pytest.raises(ValueError, match="init_zero_inputs: needs init_model"):
        type(config).model_validate(
            {**config.model_dump(), "init_model": None, "init_zero_inputs": ["detector"]}
        )
