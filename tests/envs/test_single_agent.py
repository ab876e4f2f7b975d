"""The single-agent (Gymnasium) view of one role: both env checkers, the other role's policy flies."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import marl_land


@pytest.fixture(scope="module")
def level2_env():
    # Level I is flown by its tag follower; a short episode keeps the checkers fast.
    env = marl_land.single_agent_env("level_2", max_cycles=60, render_mode="rgb_array")
    yield env
    env.close()


@pytest.mark.slow
def test_gymnasium_env_checker(level2_env) -> None:
    gym_check_env(level2_env, skip_render_check=False)


def test_sb3_env_checker(level2_env) -> None:
    sb3_check_env(level2_env, warn=True)


@pytest.mark.slow
def test_the_other_role_is_flown_by_its_policy() -> None:
    env = marl_land.single_agent_env("level_2", max_cycles=200, render_cameras=True)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"image", "image_stamp", "imu", "height", "baro"} and info["privileged"]
    for _ in range(150):
        obs, reward, term, trunc, info = env.step(np.zeros(4, np.float32))
    # Level I's tag follower took off on its own; the learner's Level II stayed on the ground.
    assert env.env.sim.drones["level_1"].mode == "flying"
    assert env.env.sim.drones["level_2"].mode == "landed"
    assert isinstance(reward, float) and not term
    env.close()


def test_level1_role_and_bad_arguments() -> None:
    env = marl_land.single_agent_env("level_1", agents={"level_2": "level2_no_avoidance"}, max_cycles=5)
    obs, _ = env.reset(seed=1)
    assert obs["image"].shape == (240, 320, 1)
    env.close()
    with pytest.raises(ValueError, match="role"):
        marl_land.single_agent_env("level_3")
    with pytest.raises(ValueError, match="agents.level_1"):
        marl_land.single_agent_env("level_2", agents={"level_1": "level2_no_avoidance"})


def test_registered_with_gymnasium() -> None:
    """``gymnasium.make`` builds the single-agent views, arguments passed through, spec attached."""
    import gymnasium

    env = gymnasium.make("marl_land/Level2Landing-v0", render_cameras=False, max_cycles=3)
    try:
        assert env.spec is not None and env.spec.id == "marl_land/Level2Landing-v0"
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        assert env.unwrapped.role == "level_2"
    finally:
        env.close()
    level1 = gymnasium.make("marl_land/Level1Landing-v0", render_cameras=False, max_cycles=3)
    assert level1.unwrapped.role == "level_1"
    level1.close()
