"""The scripted Level I's stress behaviours in the emulated training env (issue 16): a hold over the pad, an
aborted landing, a detour; off by default (the default mission is the one it always was); the training
configs train with them and the documented sensors. Heights: Level I's height sensor, m; world ENU, s."""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest
import yaml

from marl_land import assets
from marl_land.baseline.emulated import EmulatedLandingEnv
from marl_land.baseline.scripted_level1 import Level1Stress, ScriptedLevel1

PAD = (0.0, 3.1)
DETOUR = [[1.8, 2.6], [-1.2, 2.6]]

# Level I's true position every 10th decision of seed 5 (scenario {}, Level II hovering, 25 s), recorded
# before the stress behaviours existed.
GOLDEN = [
    [-0.704552, 1.964008, 1.603589],
    [-0.384226, 2.46704, 1.605014],
    [-0.067922, 2.963766, 1.605642],
    [-0.013311, 3.049528, 1.60031],
    [-0.012871, 3.050219, 1.128928],
    [-0.012469, 3.05085, 0.629505],
    [-0.012332, 3.051057, 0.144273],
    [-0.012332, 3.051057, 0.144273],
]


def _fly(
    stress: Level1Stress | None, max_time: float, until: Any = None, seed: int = 5
) -> tuple[EmulatedLandingEnv, list[tuple[float, str, float, float]]]:
    """Level II hovering (zero actions); Level I's (time s, phase, height m, x m) at every control tick,
    until ``until(log)`` is true or the episode ends."""
    env = EmulatedLandingEnv(max_time=max_time, scenario={}, level1_stress=stress)
    log: list[tuple[float, str, float, float]] = []
    rc = env.level1.rc

    def logged(info: dict[str, Any], height: float) -> np.ndarray:
        out = rc(info, height)
        log.append((float(info["time"]), env.level1.phase, height, float(info["pose"]["position"][0])))
        return out

    env.level1.rc = logged  # type: ignore[method-assign]
    env.reset(seed=seed)
    done = False
    while not done and not (until and until(log)):
        _, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
        done = term or trunc
    return env, log


def test_default_draws_consume_the_generator_as_before():
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    ScriptedLevel1(PAD).reset(a)
    b.uniform(0.8, 1.6), b.uniform(0.2, 0.6), b.normal(0.0, 0.04, 2)  # the mission's draws, in order
    for lo, hi in ((0.0, 3.0), (0.1, 0.35), (0.3, 0.5), (0.3, 1.0)):
        b.uniform(lo, hi)
    assert a.bit_generator.state == b.bit_generator.state
    # With stress the mission draws come first and are the same; the stress draws follow.
    plain, stressed = ScriptedLevel1(PAD), ScriptedLevel1(PAD, Level1Stress())
    plain.reset(np.random.default_rng(4))
    stressed.reset(np.random.default_rng(4))
    assert (plain.cruise, plain.hover, plain.final_speed) == (
        stressed.cruise,
        stressed.hover,
        stressed.final_speed,
    )
    assert stressed.hold == 0.0 and not stressed.abort_pending and stressed.detour == []


@pytest.mark.slow
def test_default_off_flies_the_recorded_trajectory():
    env = EmulatedLandingEnv(max_time=25.0, scenario={})
    try:
        assert env.level1.stress is None
        env.reset(seed=5)
        rows, done = [], False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
            rows.append(env._info["level_1"]["pose"]["position"])
            done = term or trunc
        np.testing.assert_allclose(np.array(rows)[::10], GOLDEN, atol=1e-4)
    finally:
        env.close()


def test_stress_draws_follow_their_probabilities():
    level1 = ScriptedLevel1(
        PAD,
        Level1Stress(
            hold_before_descent=[2.0, 5.0], abort_probability=0.3, detour=DETOUR, detour_probability=0.3
        ),
    )
    rng = np.random.default_rng(11)
    holds, aborts, detours = [], 0, 0
    for _ in range(400):
        level1.reset(rng)
        holds.append(level1.hold)
        aborts += level1.abort_pending
        detours += bool(level1.detour)
    assert min(holds) >= 2.0 and max(holds) <= 5.0 and abs(np.mean(holds) - 3.5) < 0.2
    assert 0.22 < aborts / 400 < 0.38 and 0.22 < detours / 400 < 0.38


def _time_above(log: list[tuple[float, str, float, float]], level: float = 0.8) -> float:
    """From the first tick above ``level`` m to the first one below it again, s."""
    up = next(i for i, r in enumerate(log) if r[2] > level)
    down = next(i for i, r in enumerate(log[up:], up) if r[2] < level)
    return log[down][0] - log[up][0]


@pytest.mark.slow
def test_hold_keeps_level1_over_the_pad_before_the_descent():
    below = lambda log: len(log) > 50 and log[-1][2] < 0.5  # noqa: E731 (descended: stop there)
    env, plain = _fly(None, 40.0, below)
    env.close()
    env, held = _fly(Level1Stress(hold_before_descent=4.0), 40.0, below)
    env.close()
    assert _time_above(held) >= 4.0
    assert _time_above(held) - _time_above(plain) == pytest.approx(4.0, abs=0.1)


@pytest.mark.slow
def test_abort_goes_down_to_abort_height_back_up_then_lands():
    env, log = _fly(Level1Stress(abort_probability=1.0, abort_height=0.3), 40.0)
    try:
        phases = [r[1] for r in log]
        heights = np.array([r[2] for r in log])
        start = phases.index("abort")
        assert 0.29 <= heights[start] <= 0.31  # the go-around begins at the abort height ...
        assert 0.15 < heights[start : start + 48].min() <= 0.3  # ... overshooting it a little, not landing
        back = start + int(np.argmax(heights[start:] > 0.8))
        assert heights[back] > 0.8 and "descend" in phases[back:]  # back up above it, a second descent
        info = env._info["level_1"]
        again = start + phases[start:].index("transit")  # at cruise: the second approach
        assert info["landed"] and info["on_target"] and "abort" not in phases[again:]  # one go-around only
    finally:
        env.close()


@pytest.mark.slow
def test_detour_crosses_to_the_waypoints_before_the_approach():
    env, log = _fly(Level1Stress(detour=DETOUR), 60.0, lambda log: log[-1][1] == "transit")
    env.close()
    detour = [r for r in log if r[1] == "detour"]
    xs = [r[3] for r in log]  # up to the first tick of the approach (the last waypoint reached)
    first = int(np.argmax(xs))
    assert xs[first] > 1.8 - ScriptedLevel1.DETOUR_TOLERANCE  # reached the first waypoint's x ...
    assert min(xs[first:]) < -1.2 + ScriptedLevel1.DETOUR_TOLERANCE  # ... then the second's
    assert min(r[2] for r in detour) > 0.75  # at cruise height
    assert log[-1][1] == "transit"  # then the approach to the pad


def test_parallel_env_passes_the_stress_through_and_pickles():
    from marl_land.baseline.parallel import parallel_env

    env = parallel_env(max_time=5.0, level1_stress={"abort_probability": 1.0})
    try:
        assert env.env.level1.stress == Level1Stress(abort_probability=1.0)
        copy = pickle.loads(pickle.dumps(env))
        assert copy.env.level1.stress == Level1Stress(abort_probability=1.0)
        copy.close()
    finally:
        env.close()


def test_training_configs_train_under_stress():
    from marl_land.baseline.train import load_train_config, training_scenario

    agent = yaml.safe_load((assets.data_dir("agents") / "level1_stress.yaml").read_text())["params"]
    keys = ("hold_before_descent", "abort_probability", "abort_height", "detour", "detour_probability")
    for name in (None, "level2_ppo_no_box_train"):
        config, _ = load_train_config(name)
        assert config.level1_stress == {k: agent[k] for k in keys}
        Level1Stress.model_validate(config.level1_stress)
        scenario = training_scenario(config)
        assert scenario.sensors == "documented" and scenario.level1_takeoff_delay == (0.0, 26.0)
        assert scenario.gust_std == (0.0, 0.4) and scenario.image_latency == (0.0, 0.1)
        assert config.total_timesteps == 400_000 and config.time_limit_s == 1800 and config.num_cpus == 1
        assert config.init_model == "weights/level2_ppo_unstressed.zip"  # both from the same network


@pytest.mark.parametrize(
    ("text", "word"),
    [
        ("level1_stress: {abort_probability: 1.5}\n", "abort_probability"),
        ("level1_stress: {abort_hieght: 0.3}\n", "abort_hieght"),
        ("level1_stress: {hold_before_descent: [30, 0]}\n", "hold_before_descent"),
        ("level1_stress: {detour: [[1.0]]}\n", "detour"),
    ],
)
def test_bad_level1_stress_is_one_line(tmp_path, text, word):
    from marl_land.baseline.train import load_train_config

    bad = tmp_path / "t.yaml"
    bad.write_text(text)
    with pytest.raises(ValueError) as err:
        load_train_config(bad)
    msg = str(err.value)
    assert "level1_stress" in msg and word in msg and "\n" not in msg, msg


def test_train_and_eval_build_their_envs_with_the_stress(monkeypatch, tmp_path):
    from marl_land.baseline import train as train_mod
    from marl_land.cli import main

    config, _ = train_mod.load_train_config(None)
    config = config.model_copy(update={"out_dir": str(tmp_path / "run")})
    calls: list[dict[str, Any]] = []

    def fake_vec_env(env_config: Any, *args: Any, **kwargs: Any) -> None:
        calls.append(env_config)
        if len(calls) == 2:  # the training and the evaluation env: enough
            raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "make_vec_env", fake_vec_env)
    with pytest.raises(KeyboardInterrupt):
        train_mod.train(config, progress=False)
    assert [c.level1_stress for c in calls] == [config.level1_stress] * 2
    assert [c.watch_reward for c in calls] == [0.0, 0.0]  # off unless the config turns it on
    assert [c.max_time for c in calls] == [config.max_time] * 2

    seen: dict[str, Any] = {}

    def fake_evaluate(**kwargs: Any) -> dict[str, Any]:
        seen.update(kwargs)
        return {"episodes": kwargs["episodes"], "per_episode": []}

    monkeypatch.setattr(train_mod, "evaluate", fake_evaluate)
    assert main(["baseline", "eval", "--config", "level2_ppo_train", "--episodes", "1", "--json"]) == 0
    assert seen["level1_stress"] == config.level1_stress and seen["max_time"] == config.max_time
    # --scenario-config: the ablation's agent (no box) and model, flown under the late Level I of stage 2.
    late, _ = train_mod.load_train_config("level2_ppo_watch_no_box_train")
    args = ["--config", "level2_ppo_watch_stage1_train", "--scenario-config", "level2_ppo_watch_no_box_train"]
    assert main(["baseline", "eval", *args, "--episodes", "1", "--json"]) == 0
    assert seen["level1_stress"] == late.level1_stress and seen["max_time"] == late.max_time == 180.0
    assert seen["scenario"].level1_takeoff_delay == (0.0, 60.0)
    assert seen["agent"].params["box_features"] is False
    assert seen["model"].name == "level2_ppo_watch_stage1.zip"


def test_init_model_copies_the_network_and_refuses_another_shape(tmp_path):
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    from marl_land.baseline.train import _load_weights

    def ppo(env_id: str, seed: int, arch: list[int]) -> PPO:
        return PPO("MlpPolicy", gym.make(env_id), seed=seed, device="cpu", policy_kwargs={"net_arch": arch})

    source, target = ppo("Pendulum-v1", 0, [16, 16]), ppo("Pendulum-v1", 1, [16, 16])
    source.save(tmp_path / "source.zip")
    differs = lambda a, b: any(not torch.equal(a[k], b[k]) for k in a)  # noqa: E731
    assert differs(source.policy.state_dict(), target.policy.state_dict())
    _load_weights(target, tmp_path / "source.zip")
    assert not differs(source.policy.state_dict(), target.policy.state_dict())
    for other, word in [
        (ppo("Pendulum-v1", 0, [8]), "net_arch"),
        (ppo("MountainCarContinuous-v0", 0, [16]), "observes"),
    ]:
        with pytest.raises(ValueError) as err:
            _load_weights(other, tmp_path / "source.zip")
        assert (
            str(err.value).startswith("init_model:") and word in str(err.value) and "\n" not in str(err.value)
        )
    with pytest.raises(ValueError, match="init_model: no such file"):
        _load_weights(target, tmp_path / "missing.zip")
    # Through train(): one line, and no run folder made.
    from marl_land.baseline.train import load_train_config, train

    config, _ = load_train_config(None)
    missing = config.model_copy(
        update={"init_model": str(tmp_path / "gone.zip"), "out_dir": str(tmp_path / "run")}
    )
    with pytest.raises(ValueError, match="init_model: no such file"):
        train(missing, progress=False)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_an_early_touch_down_costs_more_than_never_landing():
    """Level I takes off late; Level II flies into its zone and lands there at once (an early touch-down, on
    target, with no intrusion to pay: Level I is still on its pad) or hovers to the limit. The training
    reward must prefer the hover, the safe failure (at EARLY_LANDING -10 the touch-down paid more)."""
    from marl_land.baseline.emulated import EmulatedLandingEnv
    from marl_land.policies.learned import FEATURE_NAMES

    dx, dy = FEATURE_NAMES.index("zone_dx_m"), FEATURE_NAMES.index("zone_dy_m")

    def land_in_zone(features: np.ndarray) -> np.ndarray:
        off = features[[dx, dy]]  # estimated position minus the zone's centre, m
        return np.array([*np.clip(-3.0 * off, -1, 1), -1.0 if np.hypot(*off) < 0.05 else 0.0], np.float32)

    returns, summaries = {}, {}
    for name, policy in [("land", land_in_zone), ("hover", lambda f: np.zeros(3, np.float32))]:
        env = EmulatedLandingEnv(max_time=60.0, scenario={"level1_takeoff_delay": [90.0, 90.0]})
        try:
            features, _ = env.reset(seed=4)
            total, done, info = 0.0, False, {}
            while not done:
                features, reward, term, trunc, info = env.step(policy(features))
                total, done = total + reward, term or trunc
            returns[name], summaries[name] = total, info["episode_summary"]
        finally:
            env.close()
    assert summaries["land"]["level2_first"] and summaries["land"]["level2_on_target"]
    assert summaries["land"]["intrusion_s"] == 0.0
    assert not summaries["hover"]["level2_landed"] and not summaries["hover"]["level1_landed"]
    assert returns["land"] < returns["hover"] < 0.0, returns


def test_watch_reward_pays_while_level1_flies_in_view_and_only_then():
    """The same episode (seed, hovering) with and without ``watch_reward``: the returns differ by the reward
    times the seconds Level I was airborne inside Level II's image, counted here from the env's own truth."""
    envs = {
        w: EmulatedLandingEnv(agent="level2_ppo_watch", max_time=40.0, scenario={}, watch_reward=w)
        for w in (0.0, 2.0)
    }
    returns, watched = {0.0: 0.0, 2.0: 0.0}, 0
    try:
        for w, env in envs.items():
            env.reset(seed=5)
            base = env.env.step
            in_view = []

            def counting_step(actions: Any, env: Any = env, base: Any = base, log: list = in_view) -> Any:
                out = base(actions)
                events = out[4].get("level_1", {}).get("events", [])  # gone once it has landed
                landing = any(e["type"] == "landed" and e["drone"] == "level_1" for e in events)
                airborne = env._ep.l1_landed_at is None and not landing
                log.append(airborne and out[4]["level_2"]["level_1_bbox"] is not None)
                return out

            env.env.step = counting_step
            done = False
            while not done:
                _, r, term, trunc, _ = env.step(np.zeros(3, np.float32))
                returns[w] += r
                done = term or trunc
            watched = sum(in_view)
    finally:
        for env in envs.values():
            env.close()
    dt = envs[0.0].control_dt
    assert watched > 0  # Level I flew through the view in this episode
    assert returns[2.0] - returns[0.0] == pytest.approx(2.0 * dt * watched, abs=1e-6)
