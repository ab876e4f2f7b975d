"""compare_stress's pieces: the occluding pillar of the scenario and the experiment file itself."""

from __future__ import annotations

import numpy as np
import pytest

from marl_land.config import ScenarioSpec, load_experiment, load_world
from marl_land.envs.landing import LandingEnv
from marl_land.envs.scenario import apply_scenario, draw_scenario
from marl_land.runner.experiment import resolve


def test_occluder_is_drawn_last_and_stands_in_front_of_the_board() -> None:
    world = load_world("paper_lab")
    base = ScenarioSpec(wind_speed=(0.0, 0.5), image_latency=(0.0, 0.1))
    pillar = base.model_copy(update={"occluder": ScenarioSpec(occluder={"width": [0.1, 0.3]}).occluder})
    a = draw_scenario(world, base, np.random.default_rng(4))
    b = draw_scenario(world, pillar, np.random.default_rng(4))
    assert {k: v for k, v in b.items() if k != "occluder"} == {k: v for k, v in a.items() if k != "occluder"}
    assert a["occluder"] is None and 0.1 <= b["occluder"]["width"] <= 0.3
    spec = apply_scenario(world, pillar, b)
    board, post = world.boards[0], spec.boards[-1]
    assert len(spec.boards) == len(world.boards) + 1
    # In front of the board's face (the board faces -y), on the floor, turned as the board is.
    gap = board.position[1] - post.position[1] - post.size[2]
    assert gap == pytest.approx(b["occluder"]["distance"], abs=1e-9)
    assert post.position[2] == pytest.approx(post.size[1] / 2) and post.rpy == board.rpy
    assert post.position[0] == pytest.approx(board.position[0] + b["occluder"]["offset"], abs=1e-9)
    # Outside the flight area, so that no mission plan flies into it.
    assert post.position[1] > world.flight_area[3]


def test_occluder_probability_zero_draws_none_and_bad_ranges_are_one_line() -> None:
    world = load_world("paper_lab")
    never = ScenarioSpec(occluder={"probability": 0.0})
    assert draw_scenario(world, never, np.random.default_rng(0))["occluder"] is None
    with pytest.raises(ValueError, match="width: low 0.3 exceeds high 0.1"):
        ScenarioSpec(occluder={"width": [0.3, 0.1]})
    too_close = ScenarioSpec(occluder={"distance": [0.2, 1.0]})  # 1 m out: inside the flight area
    with pytest.raises(ValueError, match="scenario.occluder: .* inside world paper_lab's flight_area") as err:
        draw_scenario(world, too_close, np.random.default_rng(0))
    assert "\n" not in str(err.value)


def test_the_occluder_hides_part_of_the_board_from_level_2() -> None:
    scenario = {"occluder": {"width": 0.3, "distance": 0.3, "offset": 0.0}}
    images = {}
    for name, scen in (("clear", None), ("pillar", scenario)):
        env = LandingEnv(scenario=scen)
        obs, _ = env.reset(seed=1)
        images[name] = obs["level_2"]["image"].astype(int)
        env.close()
    differs = np.abs(images["clear"] - images["pillar"]).max(axis=2) > 30
    # A dark vertical strip where the middle tags were: a band of columns changed, the rest the same.
    columns = np.flatnonzero(differs.any(axis=0))
    assert 0 < columns.size < images["clear"].shape[1] / 3
    assert columns.max() - columns.min() + 1 == columns.size  # one contiguous strip


def test_compare_stress_resolves_with_every_level2_agent() -> None:
    spec, path = load_experiment("compare_stress")
    resolved = resolve(spec, path)
    assert {v.policy for v in resolved.variants} == {
        "level2_paper_rule",
        "level2_tracking",
        "level2_no_avoidance",
        "level2_paper_oracle",
        "level2_ppo",
        "level2_ppo_no_box",
        "level2_ppo_watch",
        "level2_ppo_watch_no_box",
        "level2_ppo_decide",
        "level2_ppo_decide_no_box",
    }
    level1 = resolved.variants[0].agents["level_1"].params
    assert level1["abort_probability"] > 0 and level1["detour"] and level1["hold_before_descent"]
    assert spec.scenario.occluder is not None and spec.scenario.level1_takeoff_delay[1] >= 20.0 + 6.0
    assert spec.scenario.sensors == "documented"  # as the learned agents trained


def test_compare_late_is_later_than_the_learned_decision_trained_on() -> None:
    """compare_late exists to break a clock: its Level I must leave later after Level II than any Level I of
    the learned decision's training, and otherwise be compare_stress (same Level I and Level II start)."""
    from marl_land.baseline.train import load_train_config

    late, late_path = load_experiment("compare_late")
    stress, _ = load_experiment("compare_stress")
    training, _ = load_train_config("level2_ppo_decide_train")
    trained_latest = training.scenario["level1_takeoff_delay"][1]  # s, after the emulated env's start
    level2_takeoff = late.params["level_2.takeoff_delay"]
    assert late.scenario.level1_takeoff_delay[0] - level2_takeoff >= trained_latest
    assert late.params == stress.params and late.agents["level_1"] == stress.agents["level_1"]
    assert late.scenario.occluder == stress.scenario.occluder and late.scenario.sensors == "documented"
    # Room for the latest Level I (take-off, 30 s hold, an aborted landing) and Level II after it.
    assert late.max_time >= late.scenario.level1_takeoff_delay[1] + 100.0
    resolved = resolve(late, late_path)
    assert {"level2_ppo_decide", "level2_ppo_decide_no_box"} <= {v.policy for v in resolved.variants}
