"""Scenario faults (marl_land.envs.faults): specs, drawing, and where each one acts."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import marl_land
from marl_land.config import ScenarioSpec, load_experiment, load_world, parse_experiment
from marl_land.envs.faults import acting, draw_faults
from marl_land.envs.scenario import draw_scenario
from marl_land.perception.faults import PerceptionFaults
from marl_land.perception.pnp import NO_FIX
from marl_land.sim import aero
from marl_land.sim.world import RANGE_MAX, World

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning:pettingzoo")

UP = np.array([0.0, 0.0, 0.6, 0.0], np.float32)


def _env(faults: dict, render: bool = False) -> marl_land.envs.landing.LandingEnv:
    return marl_land.parallel_env(render_cameras=render, scenario={"faults": faults})


# ------------------------------------------------------------------------------------------------- specs
@pytest.mark.parametrize(
    ("faults", "message"),
    [
        ({"x": {"kind": "camera_melts"}}, "faults.x"),
        ({"x": {"kind": "camera_blackout", "onset": [5.0, 2.0]}}, "onset: low 5.0 exceeds high 2.0"),
        ({"none": {"kind": "pnp_loss"}}, "'none' names no fault"),
        ({"x": {"kind": "pnp_loss", "boxes": 3}}, "boxes"),
        ({"x": {"kind": "gust", "speed": -1.0}}, "speed"),
    ],
)
def test_bad_fault_specs_are_one_line_errors(faults: dict, message: str) -> None:
    data = {"agents": {"level_1": "level1_tag_follower", "level_2": "level2_paper_rule"}}
    with pytest.raises(ValueError, match=message) as err:
        parse_experiment({**data, "scenario": {"faults": faults}}, "exp.yaml")
    assert "\n" not in str(err.value) and str(err.value).startswith("exp.yaml")


def test_fault_sweep_names_faults_of_the_scenario() -> None:
    data = {
        "agents": {"level_1": "level1_tag_follower", "level_2": "level2_paper_rule"},
        "scenario": {"faults": {"dark": {"kind": "camera_blackout"}}},
    }
    with pytest.raises(ValueError, match="'bright' is no fault of the scenario"):
        parse_experiment({**data, "sweep": {"scenario.faults": ["dark", "bright"]}})
    with pytest.raises(ValueError, match="only 'scenario.faults' and 'scenario.sensors' can be swept"):
        parse_experiment({**data, "sweep": {"scenario.wind_speed": [0.0, 1.0]}})
    spec = parse_experiment({**data, "sweep": {"scenario.faults": ["none", "dark"]}})
    assert spec.scenario_for({"scenario.faults": "none"}).faults == {}
    assert list(spec.scenario_for({"scenario.faults": "dark"}).faults) == ["dark"]
    assert list(spec.scenario_for({}).faults) == ["dark"]  # no fault sweep: every fault listed


def test_fault_on_a_drone_the_world_lacks_is_refused() -> None:
    spec = parse_experiment(
        {
            "agents": {"level_1": "level1_tag_follower", "level_2": "level2_paper_rule"},
            "scenario": {"faults": {"x": {"kind": "tof_dropout", "drone": "level_9"}}},
        }
    )
    with pytest.raises(ValueError, match=r"scenario.faults.x.drone: no drone 'level_9'"):
        spec.check_drones(load_world("paper_lab"))


def test_shipped_faults_experiment_sweeps_every_kind() -> None:
    spec, _ = load_experiment("faults")
    kinds = {f.kind for f in spec.scenario.faults.values()}
    assert len(kinds) == 9
    assert set(spec.sweep["scenario.faults"]) == {"none", *spec.scenario.faults}


# ----------------------------------------------------------------------------------------------- drawing
def test_faults_are_drawn_last_so_the_rest_of_the_scenario_is_unchanged() -> None:
    world = load_world("paper_lab")
    base = ScenarioSpec(wind_speed=(0.0, 1.0), start_jitter={"level_2": {"radius": [0.0, 0.3]}})
    faulty = base.model_copy(
        update={"faults": ScenarioSpec(faults={"g": {"kind": "gust"}, "b": {"kind": "imu_bias"}}).faults}
    )
    a = draw_scenario(world, base, np.random.default_rng(7))
    b = draw_scenario(world, faulty, np.random.default_rng(7))
    assert a["faults"] == [] and len(b["faults"]) == 2
    assert {k: v for k, v in b.items() if k != "faults"} == {k: v for k, v in a.items() if k != "faults"}


def test_probability_changes_nothing_but_whether_it_happens() -> None:
    world = load_world("paper_lab")
    never = ScenarioSpec(
        faults={
            "a": {"kind": "pnp_loss", "probability": 0.0, "onset": [0, 10]},
            "b": {"kind": "gust", "onset": [0, 10]},
        }
    ).faults
    always = {**never, "a": never["a"].model_copy(update={"probability": 1.0})}
    x = draw_faults(world, never, np.random.default_rng(3))
    y = draw_faults(world, always, np.random.default_rng(3))
    assert (x[0]["happens"], y[0]["happens"]) == (False, True)
    assert x[1] == y[1] and x[0]["start"] == y[0]["start"]
    assert acting(x, x[0]["start"] + 1e-6, "pnp_loss") == []
    assert x[0]["drone"] == "level_2" and x[1]["drone"] is None  # the lowest priority; the air: everyone


@given(
    start=st.floats(0, 100),
    duration=st.floats(0.01, 20),
    peak=st.floats(-20, 20),
    t=st.floats(-10, 200),
)
def test_discrete_gust_stays_between_zero_and_its_peak(
    start: float, duration: float, peak: float, t: float
) -> None:
    g = aero.discrete_gust(t, start, duration, peak)
    assert min(0.0, peak) - 1e-9 <= g <= max(0.0, peak) + 1e-9
    if not start <= t < start + duration:
        assert g == 0.0
    assert aero.discrete_gust(start + duration / 2, start, duration, peak) == pytest.approx(peak)


# ------------------------------------------------------------------------------------------------ sensors
def _fly(env: marl_land.envs.landing.LandingEnv, steps: int, action: np.ndarray = UP) -> list[dict]:
    out = []
    for _ in range(steps):
        obs, _, _, _, infos = env.step({"level_2": action})
        out.append((obs["level_2"], infos["level_2"]))
    return out


@pytest.mark.slow
def test_camera_blackout_and_frozen_frame_change_only_the_image_while_they_act() -> None:
    faults = {
        "dark": {"kind": "camera_blackout", "onset": 0.5, "duration": 0.5},
        "stuck": {"kind": "frozen_frame", "onset": 1.25, "duration": 0.5},
    }
    env = _env(faults, render=True)
    env.reset(seed=0)
    steps = _fly(env, 110)  # 2.3 s, climbing: every frame differs
    by_time = [(float(i["time"]), o, i) for o, i in steps]
    dark = [o for t, o, _ in by_time if 0.5 + 0.05 < t < 1.0 - 0.05]
    lit = [o for t, o, _ in by_time if t < 0.45 or 1.05 < t < 1.2]
    assert dark and all(o["image"].max() == 0 for o in dark)
    assert all(o["image"].std() > 5 for o in lit)
    stuck = [o for t, o, _ in by_time if 1.25 + 0.05 < t < 1.75 - 0.05]
    assert len({float(o["image_stamp"][0]) for o in stuck}) > 5  # new frames keep arriving ...
    assert all(np.array_equal(o["image"], stuck[0]["image"]) for o in stuck)  # ... the same picture
    after = [o for t, o, _ in by_time if t > 1.85]
    assert not np.array_equal(after[-1]["image"], stuck[0]["image"])
    assert {n for _, _, i in by_time if 0.6 < i["time"] < 0.9 for n in i["faults"]} == {"dark"}
    assert by_time[-1][2]["faults"] == []
    env.close()


def test_tof_dropout_reads_the_range_limit_and_imu_bias_offsets_the_imu() -> None:
    faults = {
        "tof": {"kind": "tof_dropout", "onset": 0.5, "duration": 0.3},
        "bias": {
            "kind": "imu_bias",
            "onset": 0.0,
            "duration": 0.4,
            "velocity_bias": 0.2,
            "attitude_bias": 0.1,
        },
    }
    env = _env(faults)
    env.reset(seed=0)
    drawn = {f["name"]: f for f in env.unwrapped.drawn["faults"]}
    steps = _fly(env, 48)
    sim = env.unwrapped.sim
    for obs, info in steps:
        t = info["time"]
        if 0.5 < t < 0.8 - 1e-6:
            assert obs["height"][0] == pytest.approx(RANGE_MAX)
        elif t > 0.85:
            assert obs["height"][0] < 2.0
    assert math.hypot(*drawn["bias"]["velocity_bias"][:2]) == pytest.approx(0.2)
    # After the bias: the IMU's attitude is the truth again; within it, offset by the drawn bias.
    env2 = _env({})
    env2.reset(seed=0)
    clean = _fly(env2, 10)
    for (obs, _), (ref, _) in zip(steps[:10], clean, strict=True):
        assert obs["imu"][3:6] - ref["imu"][3:6] == pytest.approx(
            np.array(drawn["bias"]["attitude_bias"]), abs=1e-5
        )
        assert obs["imu"][0:3] - ref["imu"][0:3] == pytest.approx(
            np.array(drawn["bias"]["velocity_bias"]), abs=1e-5
        )
    assert sim.time > 0.9
    env.close()
    env2.close()


@pytest.mark.slow
def test_command_loss_flies_on_with_the_last_delivered_command() -> None:
    forward = np.array([0.0, 0.5, 0.0, 0.0], np.float32)

    def flight(faults: dict) -> float:
        env = _env(faults)
        env.reset(seed=0)
        _fly(env, 72)  # take off, 1.5 s
        _fly(env, 24, forward)  # 0.5 s forward
        _fly(env, 48, np.zeros(4, np.float32))  # then hover, 1 s: stops, unless the command is lost
        v = float(np.linalg.norm(env.unwrapped.sim.drones["level_2"].velocity[:2]))
        env.close()
        return v

    assert flight({}) < 0.15
    assert flight({"loss": {"kind": "command_loss", "onset": 1.9, "duration": 2.0}}) > 0.3


def test_a_gust_pushes_a_hovering_drone_and_then_ends() -> None:
    spec = load_world("paper_lab")
    with World(spec, seed=0) as calm, World(spec, seed=0) as gusty:
        gusty.add_gust(2.0, 3.0, (6.0, 0.0, 0.0))
        for sim in (calm, gusty):
            for _ in range(96):
                sim.step({"level_2": np.array([0.0, 0.0, 0.5, 0.0])})
            for _ in range(48 * 2):
                sim.step({})
        dx = gusty.drones["level_2"].position[0] - calm.drones["level_2"].position[0]
        assert dx > 0.5  # downwind, more than the 0.5 m it holds against 2 m/s
        with pytest.raises(ValueError, match="gust"):
            calm.add_gust(0.0, 0.0, (1.0, 0.0, 0.0))


# --------------------------------------------------------------------------------------------- perception
def _drawn(kind: str, start: float = 1.0, end: float = 2.0, **extra: object) -> dict:
    return {
        "name": kind,
        "kind": kind,
        "drone": "level_2",
        "happens": True,
        "start": start,
        "end": end,
        **extra,
    }


def test_perception_faults_outage_false_boxes_and_lost_fixes() -> None:
    real = [(np.array([100.0, 80.0, 30.0, 20.0], np.float32), 0.9)]
    fp = _drawn("false_positives", boxes=3, size_px=[40.0, 160.0], confidence=[0.55, 0.95], seed=11)
    faults = PerceptionFaults([_drawn("detector_outage", 0.0, 0.5), fp, _drawn("pnp_loss", 3.0, 4.0)])
    assert faults.boxes(0.2, real, (480, 360)) == []
    assert faults.boxes(0.7, real, (480, 360)) == real
    burst = faults.boxes(1.5, real, (480, 360))
    assert len(burst) == 4 and [c for _, c in burst] == sorted((c for _, c in burst), reverse=True)
    fakes = [b for b, c in burst if c != 0.9]
    assert all(0 < b[0] < 480 and 0 < b[1] < 360 and 40 * 0.5 - 5 <= b[2] <= 160 * 0.5 + 5 for b in fakes)
    again = PerceptionFaults([fp]).boxes(1.5, real, (480, 360))  # the fault's own seed: reproducible
    assert all(np.allclose(a[0], b[0]) for a, b in zip(again, burst, strict=True))
    later = [b for b, c in faults.boxes(1.9, real, (480, 360)) if c != 0.9]
    assert (
        max(float(np.abs(a[:2] - b[:2]).max()) for a, b in zip(fakes, later, strict=True)) < 10
    )  # they stay
    fix = dataclasses.replace(NO_FIX, ok=True, n_tags=4)
    assert faults.fix(3.5, fix) is NO_FIX and faults.fix(2.5, fix) is fix
    assert not PerceptionFaults([{**fp, "happens": False}])


def test_preflight_refuses_a_perception_fault_on_a_policy_without_perception() -> None:
    from marl_land.runner.experiment import resolve
    from marl_land.runner.preflight import check

    spec = parse_experiment(
        {
            "agents": {"level_1": "level1_tag_follower", "level_2": "level2_no_avoidance"},
            "scenario": {"faults": {"blind": {"kind": "detector_outage", "drone": "level_1"}}},
        },
        "exp.yaml",
    )
    with pytest.raises(
        ValueError, match="scenario.faults.blind: detector_outage acts in a policy's perception"
    ):
        check(resolve(spec))
