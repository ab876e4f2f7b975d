"""Level I's tag-following lander, flown headless in the paper lab on its own observations."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from marl_land.bench.landing import level1_episode, with_level1_start
from marl_land.config import load_agent, load_world, validate_params
from marl_land.envs.sensors import Sensors
from marl_land.policies.base import Policy
from marl_land.policies.registry import tag_follower_spec
from marl_land.policies.tag_follower import TagFollower, TagFollowerParams
from marl_land.sim.world import World


@pytest.fixture(scope="module")
def agent():
    return load_agent("level1_tag_follower")


@pytest.mark.slow
def test_headless_level1_episode_lands_on_tag_6(agent):
    result = level1_episode(load_world("paper_lab"), agent, seed=0)
    assert result["landed"] and result["on_pad"] and not result["crashed"]
    assert result["landing_error_m"] < 0.05
    assert result["phases"][:2] == ["takeoff", "approach"]
    assert result["phases"][-2:] == ["final", "landed"]


@pytest.mark.slow
def test_searches_when_the_approach_point_is_off_and_still_lands(agent):
    world = with_level1_start(load_world("paper_lab"), (-1.0, 0.5), 0.7)
    result = level1_episode(world, agent, seed=1, approach_error=(0.9, -0.6))
    assert "search" in result["phases"]
    assert result["on_pad"] and result["landing_error_m"] < 0.05


@pytest.mark.slow
def test_losing_the_tag_stops_the_descent_climbs_and_never_lands_blind(agent):
    world_spec = load_world("paper_lab")
    params = validate_params(TagFollowerParams, agent)
    with World(world_spec) as sim:
        policy = TagFollower(tag_follower_spec(agent, world_spec, sim.control_dt), params)
        sensors = Sensors(sim, "level_1")
        quad = sim.drones["level_1"]
        removed_at = None
        heights: list[float] = []
        phases_after: list[str] = []
        while sim.time < 40.0:
            sim.step({"level_1": policy.act(sensors.observe())})
            if removed_at is None and policy.state == "servo" and quad.position[2] < 0.9:
                # The tag disappears (covered, washed out): move its quad far away.
                p.resetBasePositionAndOrientation(
                    sim.pad_tag_bodies["level_1"], (30, 30, -5), (0, 0, 0, 1), physicsClientId=sim.client
                )
                removed_at = sim.time
                low = quad.position[2]
            if removed_at is not None:
                heights.append(quad.position[2])
                phases_after.append(policy.state)
            if removed_at is not None and sim.time > removed_at + 15.0:
                break
        assert removed_at is not None
        assert "lost" in phases_after and "search" in phases_after  # stopped, climbed, searched again
        assert max(heights) > low + 0.2
        assert quad.mode == "flying"  # and never landed without the tag
        assert not [e for e in sim.events if e["type"] == "landed" and e["drone"] == "level_1"]


def test_tag_follower_is_a_policy_and_its_actions_are_normalised(agent):
    world_spec = load_world("paper_lab")
    with World(world_spec) as sim:
        policy = TagFollower(tag_follower_spec(agent, world_spec, sim.control_dt))
        assert isinstance(policy, Policy)
        action = policy.act(Sensors(sim, "level_1").observe())
    assert action.shape == (4,) and action.dtype == np.float32
    assert np.all(np.abs(action) <= 1.0)
    assert action[2] > 0.2  # on the ground: the first thing it does is take off


def test_bad_params_name_the_file_and_field(tmp_path, agent):
    bad = agent.model_copy(update={"params": {**agent.params, "servo_gain": -1.0}, "source": "x.yaml"})
    with pytest.raises(ValueError, match=r"^x\.yaml: params\.servo_gain: ") as exc:
        validate_params(TagFollowerParams, bad)
    assert "\n" not in str(exc.value)


def test_mission_plan_keeps_to_the_flight_area(agent):
    world_spec = load_world("paper_lab")
    x0, x1, y0, y1 = world_spec.flight_area
    spec = tag_follower_spec(agent, world_spec, 1 / 48, approach_error=(0.5, 2.0))  # beyond the board
    policy = TagFollower(spec)
    assert policy._inside_area(spec.approach)[1] == pytest.approx(y1)
    policy._start_search(policy._inside_area(spec.approach))
    points = np.array(policy._search_points)
    assert len(points) > 5
    assert points[:, 0].min() >= x0 and points[:, 0].max() <= x1
    assert points[:, 1].min() >= y0 and points[:, 1].max() <= y1


def test_world_flight_area_must_contain_the_landing_sites():
    from marl_land import assets
    from marl_land.config import parse_world, read_yaml

    data = read_yaml(assets.resolve("worlds", "paper_lab"))
    data["flight_area"] = [-3.0, 3.0, -1.0, 2.0]  # the pad at y = 3.1 is outside
    with pytest.raises(
        ValueError, match=r"^w\.yaml: .*drones\.level_1\.site\.position lies outside flight_area"
    ):
        parse_world(data, "w.yaml")


@pytest.mark.slow
def test_once_landed_the_camera_is_not_read_and_the_command_stays_zero(agent):
    world_spec = load_world("paper_lab")
    with World(world_spec) as sim:
        policy = TagFollower(
            tag_follower_spec(agent, world_spec, sim.control_dt), validate_params(TagFollowerParams, agent)
        )
        sensors = Sensors(sim, "level_1")
        while sim.time < 40.0 and policy.state != "landed":
            sim.step({"level_1": policy.act(sensors.observe())})
        assert policy.state == "landed"
        calls = []
        real = policy.detector.detect
        policy.detector.detect = lambda image: calls.append(1) or real(image)  # type: ignore[method-assign]
        for _ in range(48):  # one more second: 30 new frames
            rc = policy.act(sensors.observe())
            assert not rc.any() and policy.debug["tag_seen"] is False
            sim.step({"level_1": rc})
        assert calls == [] and policy.state == "landed"


def _stressed(agent, **params):
    return agent.model_copy(update={"params": {**agent.params, **params}})


def test_stress_behaviours_are_off_by_default_and_drawn_from_the_seed(agent):
    world_spec = load_world("paper_lab")
    with World(world_spec) as sim:
        spec = tag_follower_spec(agent, world_spec, sim.control_dt)
        calm = TagFollower(spec, validate_params(TagFollowerParams, agent))
        calm.reset(3)
        assert calm._hold_left == 0.0 and not calm._abort_pending and calm._detour == []
        stressed = TagFollower(
            spec,
            TagFollowerParams(hold_before_descent=(0.0, 30.0), abort_probability=0.5, detour=[(1.0, 2.0)]),
        )
        draws = []
        for seed in (1, 1, 2):
            stressed.reset(seed)
            draws.append((stressed._hold_left, stressed._abort_pending))
        assert draws[0] == draws[1] and draws[0] != draws[2] and 0.0 <= draws[0][0] <= 30.0
    with pytest.raises(ValueError, match="hold_before_descent"):
        validate_params(TagFollowerParams, _stressed(agent, hold_before_descent=[5.0, 1.0]))


@pytest.mark.slow
def test_stress_hold_abort_and_detour_then_land_on_the_pad(agent):
    world = load_world("paper_lab")
    calm = level1_episode(world, agent, seed=0)
    held = level1_episode(world, _stressed(agent, hold_before_descent=5.0), seed=0)
    aborted = level1_episode(world, _stressed(agent, abort_probability=1.0, abort_height=0.3), seed=0)
    detoured = level1_episode(world, _stressed(agent, detour=[[1.5, 2.6]], detour_probability=1.0), seed=0)
    for result in (held, aborted, detoured):
        assert result["on_pad"] and not result["crashed"] and result["landing_error_m"] < 0.05
    assert held["time_s"] == pytest.approx(calm["time_s"] + 5.0, abs=1.5)
    i = aborted["phases"].index("abort")  # a go-around, then a second approach down to the pad
    assert "servo" in aborted["phases"][i:] and aborted["phases"][-1] == "landed"
    assert aborted["time_s"] > calm["time_s"] + 3.0
    assert detoured["phases"][:3] == ["takeoff", "detour", "approach"]
