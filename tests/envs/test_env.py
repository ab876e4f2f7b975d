"""The PettingZoo landing environment: API conformance, determinism, contracts of docs/architecture.md."""

from __future__ import annotations

import pickle

import cloudpickle
import numpy as np
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)

import marl_land
from marl_land.envs import landing
from marl_land.envs.sensors import projected_box

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning:pettingzoo")

HOVER_UP = np.array([0.0, 0.0, 0.6, 0.0], np.float32)


@pytest.mark.slow
def test_parallel_api() -> None:
    parallel_api_test(marl_land.parallel_env(render_cameras=False), num_cycles=300)


def test_aec_api() -> None:
    api_test(marl_land.env(render_cameras=False), num_cycles=60)


@pytest.mark.slow
def test_parallel_seed_with_rendered_images() -> None:
    parallel_seed_test(lambda: marl_land.parallel_env(scenario={"image_noise_std": [0, 4]}), num_cycles=30)


@pytest.mark.slow
def test_aec_seed() -> None:
    seed_test(
        lambda: marl_land.env(scenario={"start_jitter": {"level_1": {"radius": [0, 0.3]}}}), num_cycles=15
    )


def test_max_cycles() -> None:
    max_cycles_test(landing)


def test_render_rgb_array_and_deferred_gui(monkeypatch: pytest.MonkeyPatch) -> None:
    shown: list[int] = []
    # No display here: the GUI mirror is replaced; what is tested is that "human" builds, steps and renders
    # through the same path without opening anything before render() is first called.
    monkeypatch.setattr(landing.LandingEnv, "_show", lambda self: shown.append(1))
    render_test(lambda render_mode=None: marl_land.env(render_mode=render_mode, render_cameras=False))
    assert shown  # human mode rendered (each step and each render() call)
    env = marl_land.parallel_env(render_mode="rgb_array", render_cameras=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


def test_human_mode_builds_headless_and_fails_clearly_on_render(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    env = marl_land.parallel_env(render_mode="human", render_cameras=False)
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="needs a display"):
        env.render()
    env.close()


def test_cloudpickle_round_trip() -> None:
    env = marl_land.parallel_env(render_cameras=False, max_cycles=50, scenario={"level1_takeoff_delay": 1.0})
    env.reset(seed=3)
    clone = pickle.loads(cloudpickle.dumps(env))
    env.close()
    obs, _ = clone.reset(seed=3)
    assert clone.max_cycles == 50 and clone.scenario.level1_takeoff_delay == (1.0, 1.0)
    assert set(obs) == {"level_1", "level_2"}
    clone.close()


def test_contracts_spaces_priority_and_infos() -> None:
    env = marl_land.parallel_env()
    obs, infos = env.reset(seed=0)
    assert env.unwrapped.priority == {"level_1": 1, "level_2": 2}
    assert env.possible_agents == ["level_1", "level_2"]
    assert obs["level_1"]["image"].shape == (240, 320, 1)
    assert obs["level_2"]["image"].shape == (360, 480, 3)
    for name in env.agents:
        assert env.action_space(name).shape == (4,) and env.action_space(name).dtype == np.float32
        assert env.observation_space(name).contains(obs[name])
        info = infos[name]
        assert info["privileged"] is True
        assert info["camera"]["K"].shape == (3, 3) and info["camera"]["T_world_camera"].shape == (4, 4)
        assert {"pose", "velocity", "landed", "crashed", "contact_with_other"} <= set(info)
    assert "level_1_bbox" in infos["level_2"] and "level_1_bbox" not in infos["level_1"]
    # No ground truth in observations: only the sensor keys.
    assert set(obs["level_2"]) == {"image", "image_stamp", "imu", "height", "baro"}
    env.close()


def test_drones_stay_down_with_zero_commands_and_take_off_on_up() -> None:
    env = marl_land.parallel_env(render_cameras=False)
    env.reset(seed=0)
    z0 = env.unwrapped.sim.drones["level_1"].position[2]
    for _ in range(48):
        env.step({"level_1": np.zeros(4, np.float32), "level_2": HOVER_UP})
    l1, l2 = env.unwrapped.sim.drones["level_1"], env.unwrapped.sim.drones["level_2"]
    assert l1.mode == "landed" and abs(l1.position[2] - z0) < 0.005
    assert l2.mode == "flying" and l2.position[2] > 0.3
    env.close()


def test_level1_takeoff_delay_holds_its_motors() -> None:
    env = marl_land.parallel_env(render_cameras=False, scenario={"level1_takeoff_delay": 0.5})
    env.reset(seed=0)
    for _ in range(20):  # 0.42 s < 0.5 s
        env.step({"level_1": HOVER_UP})
    assert env.unwrapped.sim.drones["level_1"].mode == "landed"
    events = []
    for _ in range(10):
        _, _, _, _, infos = env.step({"level_1": HOVER_UP})
        events += infos["level_1"]["events"]
    assert env.unwrapped.sim.drones["level_1"].mode == "flying"
    assert [e["time"] >= 0.5 for e in events if e["type"] == "takeoff" and e["drone"] == "level_1"] == [True]
    env.close()


def test_landing_terminates_with_reward_and_agent_leaves() -> None:
    env = marl_land.parallel_env(render_cameras=False)
    env.reset(seed=0)
    for _ in range(40):
        env.step({"level_2": HOVER_UP})
    down = np.array([0.0, 0.0, -0.5, 0.0], np.float32)
    for _ in range(400):
        _, rewards, terms, _, infos = env.step({"level_2": down})
        if terms.get("level_2"):
            break
    assert terms["level_2"] and infos["level_2"]["landed"]
    assert rewards["level_2"] < 0  # landed off its zone (it took off from its start)
    assert infos["level_2"]["reward_terms"]["landed"] == env.unwrapped.reward_spec.landed_off_target
    assert env.agents == ["level_1"]
    env.close()


def test_true_box_of_level1_matches_mask_when_in_view() -> None:
    # Level I placed in front of Level II's camera: its true box is in the info and inside the image.
    env = marl_land.parallel_env(scenario={"start_jitter": {}}, oracle_bbox=True)
    world = env.unwrapped.world_spec
    drones = dict(world.drones)
    start = drones["level_1"].start.model_copy(update={"position": (0.6, 3.1, 0.0)})
    drones["level_1"] = drones["level_1"].model_copy(update={"start": start})
    env = marl_land.parallel_env(world=world.model_copy(update={"drones": drones}), oracle_bbox=True)
    obs, infos = env.reset(seed=0)
    box = infos["level_2"]["level_1_bbox"]
    assert box is not None
    x, y, w, h = box
    assert 0 < x < 480 and 0 < y < 360 and 8 < w < 120 and 4 < h < 80
    # The visible pixels lie inside the projection of Level I's collision bounds (a looser box).
    px, py, pw, ph = projected_box(env.unwrapped.sim, "level_2", "level_1")
    assert px - pw / 2 - 1 <= x - w / 2 and x + w / 2 <= px + pw / 2 + 1
    assert py - ph / 2 - 1 <= y - h / 2 and y + h / 2 <= py + ph / 2 + 1
    np.testing.assert_allclose(obs["level_2"]["oracle_bbox"], [*box, 1.0], rtol=1e-6)
    assert env.observation_space("level_2").contains(obs["level_2"])
    env.close()


def test_mask_box_is_the_box_of_the_masks_pixels() -> None:
    from marl_land.envs.sensors import MIN_BOX_PX, MIN_VISIBLE_PX, mask_box

    def reference(mask: np.ndarray, body_id: int) -> tuple[float, float, float, float] | None:
        ys, xs = np.nonzero(mask == body_id)  # the definition: the extremes of the body's pixels
        if xs.size < MIN_VISIBLE_PX:
            return None
        u0, u1, v0, v1 = int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max())
        w, h = u1 - u0 + 1, v1 - v0 + 1
        if w < MIN_BOX_PX or h < MIN_BOX_PX:
            return None
        return ((u0 + u1) / 2, (v0 + v1) / 2, float(w), float(h))

    rng = np.random.default_rng(0)
    for _ in range(300):
        mask = np.full((36, 48), -1, np.int32)
        for body in (3, 7):  # scattered pixels and a rectangle, possibly touching the edges
            n = int(rng.integers(0, 40))
            mask[rng.integers(0, 36, n), rng.integers(0, 48, n)] = body
            y, x, h, w = rng.integers(0, 36), rng.integers(0, 48), rng.integers(1, 8), rng.integers(1, 8)
            if rng.random() < 0.5:
                mask[y : y + h, x : x + w] = body
        for body in (3, 7, 9):
            assert mask_box(mask, body) == reference(mask, body)


def test_image_latency_delivers_older_frames() -> None:
    env = marl_land.parallel_env(render_cameras=False, scenario={"image_latency": 0.2})
    env.reset(seed=0)
    for _ in range(48):
        obs, *_ = env.step({})
    now = env.unwrapped.sim.time
    stamp = float(obs["level_2"]["image_stamp"][0])
    assert 0.2 - 1e-6 <= now - stamp < 0.2 + 1 / 30 + 1e-6
    env.close()


def test_bad_arguments_are_one_line_errors() -> None:
    with pytest.raises(ValueError, match=r"scenario: wind_speed"):
        marl_land.parallel_env(scenario={"wind_speed": [3, 1]})
    with pytest.raises(ValueError, match="render_mode"):
        marl_land.parallel_env(render_mode="video")
    with pytest.raises(ValueError, match="max_cycles"):
        marl_land.parallel_env(max_cycles=0)
    env = marl_land.parallel_env(render_cameras=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action of level_2"):
        env.step({"level_2": np.array([0.0, np.nan, 0.0, 0.0])})
    env.close()


def _fly(env, policies, seed: int, steps: int, scramble: bool) -> list[np.ndarray]:
    """Step the env with the policies on observations only; optionally overwrite every info in place."""
    rng = np.random.default_rng(123)
    obs, infos = env.reset(seed=seed)
    for pol in policies.values():
        pol.reset(seed)
    actions_log = []
    for _ in range(steps):
        if scramble:  # garbage in every ground-truth field: nothing a policy sees may depend on it
            for info in infos.values():
                info["pose"]["position"][:] = rng.normal(size=3) * 100
                info["velocity"][:] = rng.normal(size=3)
                info["camera"]["K"][:] = rng.normal(size=(3, 3))
                if "level_1_bbox" in info:
                    info["level_1_bbox"] = [1.0, 2.0, 3.0, 4.0]
        actions = {a: policies[a].act(obs[a]) for a in env.agents}
        actions_log.append(np.concatenate([actions[a] for a in sorted(actions)]))
        new_obs, _, _, _, infos = env.step(actions)
        obs = {**obs, **new_obs}
    return actions_log


@pytest.mark.slow
def test_policies_act_the_same_when_infos_are_scrambled() -> None:
    from marl_land.config import load_agent
    from marl_land.policies.registry import build_policy

    env = marl_land.parallel_env()
    world = env.unwrapped.world_spec
    policies = {
        "level_1": build_policy(load_agent("level1_tag_follower"), world, env.unwrapped.control_dt),
        "level_2": build_policy(load_agent("level2_paper_rule"), world, env.unwrapped.control_dt),
    }
    clean = _fly(env, policies, seed=5, steps=150, scramble=False)
    scrambled = _fly(env, policies, seed=5, steps=150, scramble=True)
    env.close()
    assert np.abs(np.array(clean)).sum() > 0  # the drones did something (Level I took off)
    np.testing.assert_array_equal(np.array(clean), np.array(scrambled))


@pytest.mark.slow
def test_no_avoidance_enters_level1s_safety_cylinder() -> None:
    # Built for it: Level I hovers on Level II's straight path to its zone; no_avoidance flies right under.
    from marl_land.config import load_agent
    from marl_land.policies.registry import build_policy

    base = marl_land.parallel_env(render_cameras=False).unwrapped.world_spec
    drones = dict(base.drones)
    start = drones["level_1"].start.model_copy(update={"position": (0.68, 2.3, 0.0)})
    drones["level_1"] = drones["level_1"].model_copy(update={"start": start})
    world = base.model_copy(update={"drones": drones})
    env = marl_land.parallel_env(world=world, max_cycles=48 * 16)
    agent = load_agent("level2_no_avoidance").model_copy(update={"params": {"takeoff_delay": 0.0}})
    lander = build_policy(agent, world, env.unwrapped.control_dt)
    obs, _ = env.reset(seed=0)
    lander.reset(0)
    inside, intrusion = False, 0.0
    for k in range(48 * 16):
        # Level I: up for 2.5 s, then centred sticks (the firmware holds it there, ~1.3 m up).
        up = np.array([0.0, 0.0, 0.5 if k < 120 else 0.0, 0.0], np.float32)
        actions = {"level_1": up, "level_2": lander.act(obs["level_2"])}
        obs, rewards, terms, truncs, infos = env.step({a: actions[a] for a in env.agents})
        if "level_2" not in infos:
            break
        inside = inside or infos["level_2"]["in_safety_cylinder"]
        intrusion += infos["level_2"]["reward_terms"].get("intrusion", 0.0)
        if terms["level_2"] or truncs["level_2"]:
            break
    env.close()
    assert inside, "no_avoidance should fly under the hovering Level I"
    assert intrusion < 0  # and the reward charges it for the time inside
