"""The learned Level II: features, action conversion, the emulated env, a PPO smoke run, the agent file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_land import assets
from marl_land.config import load_agent, load_world
from marl_land.policies.lander import velocity_rc
from marl_land.policies.learned import (
    FEATURE_NAMES,
    FeatureBuilder,
    LearnedLander,
    LearnedLanderParams,
)
from marl_land.policies.registry import build_policy, lander_spec

CONTROL_DT = 1.0 / 48


@pytest.fixture(scope="module")
def world():
    return load_world("paper_lab")


@pytest.fixture(scope="module")
def spec(world):
    return lander_spec(load_agent("level2_ppo"), world, CONTROL_DT)


def _obs(height: float, stamp: float) -> dict[str, np.ndarray]:
    imu = np.zeros(9, np.float32)
    imu[5] = math.pi / 2  # facing the board (north)
    return {
        "image": np.zeros((360, 480, 3), np.uint8),
        "image_stamp": np.array([stamp], np.float32),
        "imu": imu,
        "height": np.array([height], np.float32),
    }


def test_feature_builder_known_values():
    fb = FeatureBuilder((0.75, 3.1), (0.0, 3.1), math.pi / 2, (480, 360), sample_dt=0.5)
    args = dict(velocity=np.array([0.1, 0.2, -0.05]), yaw=math.pi / 2 - 0.1, height=0.7, fix_age=0.2)
    f0 = fb.update(0.0, np.array([0.5, 2.0, 0.75]), box=(np.array([240.0, 180.0, 48.0, 36.0]), 0.9), **args)
    assert f0.shape == (len(FEATURE_NAMES),) and f0.dtype == np.float32
    v = dict(zip(FEATURE_NAMES, f0.tolist(), strict=True))
    expected = {
        "zone_dx_m": -0.25, "zone_dy_m": -1.1, "pad_dx_m": 0.5, "pad_dy_m": -1.1, "height_m": 0.7,
        "yaw_error_rad": 0.1, "vx_mps": 0.1, "vy_mps": 0.2, "vz_mps": -0.05, "fix_age_s": 0.2,
        "box_visible": 1.0, "box_cx": 0.0, "box_cy": 0.0, "box_w": 0.1, "box_h": 0.1, "box_conf": 0.9,
        "hist1_valid": 0.0, "seen": 1.0, "seen_for_s": 0.0,
    }  # fmt: skip
    for name, value in expected.items():
        assert v[name] == pytest.approx(value, abs=1e-6), name
    # Between samples the history does not change; at t = 0.5 s the centre moved 36 px right (0.1 heights).
    f1 = fb.update(0.25, np.array([0.5, 2.0, 0.75]), box=None, **args)
    assert dict(zip(FEATURE_NAMES, f1, strict=True))["box_visible"] == 0.0
    assert dict(zip(FEATURE_NAMES, f1, strict=True))["hist1_valid"] == 0.0
    f2 = fb.update(0.5, np.array([0.5, 2.0, 0.75]), box=(np.array([276.0, 180.0, 48.0, 36.0]), 0.8), **args)
    v2 = dict(zip(FEATURE_NAMES, f2.tolist(), strict=True))
    assert (v2["hist1_dx"], v2["hist1_dy"], v2["hist1_valid"]) == pytest.approx((0.1, 0.0, 1.0))
    assert v2["hist2_valid"] == 0.0 and v2["seen_for_s"] == pytest.approx(0.5)
    # No fix: the age is capped; a missed sample invalidates the displacements it takes part in.
    f3 = fb.update(1.0, np.array([0.5, 2.0, 0.75]), **{**args, "fix_age": None}, box=None)
    v3 = dict(zip(FEATURE_NAMES, f3.tolist(), strict=True))
    assert v3["fix_age_s"] == 5.0 and v3["hist1_valid"] == 0.0 and v3["hist2_valid"] == 1.0


def test_velocity_rc_heading_frame():
    north = math.pi / 2
    # Facing north: north is forward, east is right (lr > 0); on heading, no yaw command.
    assert velocity_rc((0.0, 0.3, 0.0), north, north, 1.0) == pytest.approx([0.0, 0.3, 0.0, 0.0], abs=1e-12)
    assert velocity_rc((0.3, 0.0, -0.2), north, north, 1.0) == pytest.approx([0.3, 0.0, -0.2, 0.0], abs=1e-12)
    # Turned left of the heading (yaw too large): turn clockwise, a positive Tello yaw stick.
    assert velocity_rc((0.0, 0.0, 0.0), north + 0.1, north, 1.0)[3] > 0
    assert np.abs(velocity_rc((5.0, 5.0, 5.0), 0.0, 0.0, 1.0)).max() == 1.0  # clipped


def test_learned_lander_states_and_action(spec):
    box = (np.array([240.0, 150.0, 40.0, 20.0], np.float32), 0.9)
    actions = iter([np.zeros(3)] * 8 + [np.array([1.0, 0.0, 0.0])] * 8)
    params = LearnedLanderParams(command_hold=0.0)
    lander = LearnedLander(spec, params, detector=lambda image: [box], policy=lambda f: next(actions))
    lander.reset(0)
    states, rcs = [], []
    for k in range(12):
        rcs.append(lander.act(_obs(0.7, stamp=k * CONTROL_DT)))
        states.append(lander.debug["state"])
    assert states[0] == "normal"  # take-off done at once: already at cruise height and at rest
    assert set(states[1:9]) == {"waiting"} and states[9:] == ["moving"] * 3
    assert lander.decision_time == pytest.approx(9 * CONTROL_DT)
    # A full east action, facing north: right at max_speed.
    assert rcs[-1] == pytest.approx([params.max_speed, 0.0, 0.0, 0.0], abs=1e-6)
    assert all(rc.dtype == np.float32 and rc.shape == (4,) for rc in rcs)


def test_learned_lander_detects_a_frame_when_the_network_reads_it(spec):
    """In flight a new frame is detected at the next decision or history sample, not on arrival; the
    boxes the network reads then are that frame's (the image held in the observation)."""
    seen: list[float] = []

    def detector(image: np.ndarray) -> list:
        seen.append(float(image[0, 0, 0]))  # which frame: its first pixel is its number
        return [(np.array([240.0, 150.0, 40.0, 20.0], np.float32), 0.9)]

    params = LearnedLanderParams(command_hold=0.25)  # a decision every 12 ticks; samples every 0.5 s
    lander = LearnedLander(spec, params, detector=detector, policy=lambda f: np.zeros(3))
    lander.reset(0)
    frames, decisions, detections = 0, 0, 0
    for k in range(96):  # 2 s; a new frame every other tick (24 frames/s)
        obs = _obs(0.7, stamp=(k // 2) * 2 * CONTROL_DT)
        obs["image"][:] = (k // 2) % 256
        frames += k % 2 == 0
        before = len(seen)
        due = lander.observe(obs)
        if due:
            decisions += 1
            assert seen and seen[-1] == (k // 2) % 256  # the frame in the observation, detected by now
        detections += len(seen) - before
        lander.command(np.zeros(3) if due else None)
    assert lander.debug["state"] == "waiting"
    # 48 frames in 2 s; only the 8 decisions and the history samples (0.5 s apart) need a box.
    assert frames == 48 and decisions == 8
    assert detections == len(set(seen)) and decisions <= detections <= decisions + 5


@pytest.mark.slow
def test_emulated_env_passes_both_checkers():
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    from marl_land.baseline.emulated import EmulatedLandingEnv

    env = EmulatedLandingEnv(max_time=12.0)
    try:
        gym_check(env, skip_render_check=True)
        sb3_check(env, warn=True)
        obs, _ = env.reset(seed=3)
        assert obs.shape == (len(FEATURE_NAMES),) and env.observation_space.contains(obs)
        done, steps = False, 0
        while not done:
            obs, reward, term, trunc, info = env.step(np.zeros(3, np.float32))  # hover until the limit
            done, steps = term or trunc, steps + 1
        assert trunc and not term and "episode_summary" in info
        # One step per 0.25 s decision period, from the end of the take-off to 12 s.
        assert 20 < steps <= 48
        assert info["episode_summary"]["level2_landed"] is False
    finally:
        env.close()


@pytest.mark.slow
def test_scripted_level1_lands_on_the_pad():
    from marl_land.baseline.emulated import EmulatedLandingEnv

    env = EmulatedLandingEnv(max_time=40.0, scenario={})
    try:
        env.reset(seed=5)
        done = False
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
            done = term or trunc
        s = info["episode_summary"]
        assert s["level1_landed"] and s["level1_landed_s"] is not None and not s["collision"]
        assert env._info["level_1"]["on_target"]
    finally:
        env.close()


@pytest.mark.slow
def test_ppo_smoke_run_trains_saves_and_acts(tmp_path, spec):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from marl_land.baseline.emulated import EmulatedEnvConfig
    from marl_land.baseline.train import make_env
    from marl_land.policies.learned import load_model_policy

    venv = DummyVecEnv([lambda: make_env(EmulatedEnvConfig(max_time=10.0), seed=1)])
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    path = tmp_path / "ppo.zip"
    model.save(str(path))
    venv.close()
    assert path.is_file()
    lander = LearnedLander(spec, LearnedLanderParams(model=str(path)), detector=lambda image: [], policy=None)
    lander.reset(0)
    rcs = [lander.act(_obs(0.7, stamp=k * CONTROL_DT)) for k in range(3)]  # take-off done, then decisions
    assert lander._policy is not None  # the model was loaded and asked
    for rc in rcs:
        assert rc.dtype == np.float32 and rc.shape == (4,) and np.all(np.abs(rc) <= 1.0)
    decide = load_model_policy(path)
    a = decide(lander.features)
    assert a.shape == (3,) and np.isfinite(a).all()


@pytest.mark.slow
def test_shipped_agent_builds_and_acts(world):
    agent = load_agent("level2_ppo")
    if not (assets.data_dir("agents") / agent.params["model"]).is_file():
        pytest.skip("the trained model agents/weights/level2_ppo.zip is not there")
    # No take-off delay, so that the network decides within the few ticks flown here.
    agent = agent.model_copy(update={"params": {**agent.params, "takeoff_delay": 0.0}})
    policy = build_policy(agent, world, CONTROL_DT)
    assert isinstance(policy, LearnedLander)
    policy.watcher.detector = lambda image: []  # no YOLO here: the model is what is under test
    policy.reset(0)
    for k in range(3):
        rc = policy.act(_obs(0.7, stamp=k * CONTROL_DT))
        assert rc.dtype == np.float32 and rc.shape == (4,) and np.all(np.abs(rc) <= 1.0)
    assert policy._policy is not None  # the shipped model was loaded and asked
    assert policy.debug["state"] in ("normal", "waiting", "moving", "landing")


def test_bad_training_config_is_one_line(tmp_path):
    from marl_land.baseline.train import load_train_config

    bad = tmp_path / "t.yaml"
    bad.write_text("total_timesteps: 10\nlearning_rat: 0.1\n")
    with pytest.raises(ValueError) as err:
        load_train_config(bad)
    assert "learning_rat" in str(err.value) and "\n" not in str(err.value)
    cfg, _ = load_train_config(None)
    assert cfg.agent == "level2_ppo.yaml" and cfg.n_envs == 2


def test_cli_bad_config_exits_two_with_one_line(tmp_path, capsys):
    from marl_land.cli import main

    bad = tmp_path / "t.yaml"
    bad.write_text("total_timesteps: -5\n")
    assert main(["baseline", "train", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("marl-land: error: ") and "total_timesteps" in err and "\n" not in err


def test_emulated_fixes_follow_the_tags_in_view(spec):
    """The emulator gives a PnP fix only when the true camera sees the lander's min_tags board tags."""
    from marl_land.baseline.emulated_perception import FIT, Truth, TruthPose, emulated_lander
    from marl_land.geometry import rpy_to_matrix

    truth = Truth(spec, FIT, np.random.default_rng(0))
    lander = emulated_lander(spec, LearnedLanderParams(), truth, policy=lambda f: np.zeros(3))
    assert isinstance(lander.pose, TruthPose)
    lander.reset(0)
    facing = rpy_to_matrix([0.0, 0.0, math.pi / 2])  # the paper lab's board is at +y
    truth.rotation = facing
    truth.position = np.array([0.6, 1.5, 1.1])  # Level II's start, at the board's height
    assert truth.tags_detectable() == 6
    truth.position = np.array([0.75, 3.1, 0.1])  # in the zone, low: the board leaves the view
    assert truth.tags_detectable() < lander.pose.localizer.min_tags
    truth.rotation = rpy_to_matrix([0.0, 0.0, -math.pi / 2])  # back to the board
    truth.position = np.array([0.6, 1.5, 1.1])
    assert truth.tags_detectable() == 0
    # Far enough back, the tags shrink under the decoder's limit.
    truth.rotation = facing
    truth.position = np.array([0.0, 4.5 - 12.0, 1.1])
    assert truth.tags_detectable() == 0


def test_emulated_detector_sees_the_empty_pad_only_through_the_video_link(spec, world):
    """The pad false positives (issue 16's rendered finding): on the pad's projected box, at the fitted
    rate per frame, only with the video link on and only while Level I is not on the pad."""
    import dataclasses

    from marl_land.baseline.emulated_perception import FIT, Truth, emulated_lander, pad_top_corners
    from marl_land.detection.boxes import box_iou
    from marl_land.geometry import rpy_to_matrix

    errors = dataclasses.replace(
        FIT,
        fp_rate=0.0,
        fp_rate_out_of_view=0.0,
        fp_rate_link=0.0,
        fp_rate_out_of_view_link=0.0,
        fp_rate_pad=0.5,
    )
    truth = Truth(spec, errors, np.random.default_rng(3))
    lander = emulated_lander(spec, LearnedLanderParams(), truth, policy=lambda f: np.zeros(3))
    lander.reset(0)
    truth.pad_corners = pad_top_corners(world)
    truth.rotation = rpy_to_matrix([0.0, 0.0, math.pi / 2])  # facing the board, the pad ahead
    truth.position = np.array([0.6, 1.5, 0.6])  # Level II's start, 0.6 m up
    pad = truth.pad_box()
    assert pad is not None and pad[3] > 10
    truth.box = None
    truth.video_link = False
    assert all(lander.detect({}, True) == [] for _ in range(50))  # no link: none added
    truth.video_link = True
    counts = []
    for _ in range(2000):
        boxes = lander.detect({}, True)
        counts.append(len(boxes))
        assert all(box_iou([b], [pad])[0, 0] > 0.3 for b, _ in boxes)
    assert abs(np.mean(counts) - 0.5) < 0.05  # Poisson mean 0.5: the sd of the mean is 0.016
    truth.box = pad  # Level I resting on its pad: the pad is not empty, the one box is the hit
    assert all(len(lander.detect({}, True)) <= 1 for _ in range(50))
    truth.box = None
    truth.rotation = rpy_to_matrix([0.0, 0.0, -math.pi / 2])  # the pad behind the camera
    assert truth.pad_box() is None and all(lander.detect({}, True) == [] for _ in range(50))
    # Elsewhere than on the pad, the link's own false-positive rate replaces the one fitted without it.
    truth.errors = dataclasses.replace(errors, fp_rate_out_of_view_link=0.5)
    assert np.mean([len(lander.detect({}, True)) for _ in range(2000)]) == pytest.approx(0.5, abs=0.05)
    truth.video_link = False
    assert all(lander.detect({}, True) == [] for _ in range(50))
