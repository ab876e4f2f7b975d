"""Sensor error models: each one's statistics, the ideal default, and the firmware flying its estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_land.config import (
    BaroSpec,
    ImuSpec,
    PositionEstimateSpec,
    RangeSpec,
    SensorsSpec,
    load_world,
    parse_experiment,
)
from marl_land.envs.landing import LandingEnv
from marl_land.envs.sensor_models import Baro, Imu, Range
from marl_land.sim.estimator import FlowDrift
from marl_land.sim.world import RANGE_MAX, World

HOVER = {"level_1": np.zeros(4, np.float32), "level_2": np.zeros(4, np.float32)}
CLIMB = {"level_1": np.zeros(4, np.float32), "level_2": np.array([0, 0, 0.5, 0], np.float32)}


@pytest.mark.slow
def test_gyro_white_noise_bias_and_yaw_drift_follow_their_parameters() -> None:
    spec = ImuSpec(
        gyro_bias_walk=0.0, tilt_error_std=0.0, velocity_noise_std=0.0, vertical_velocity_noise_std=0.0
    )
    imu = Imu(spec, np.random.default_rng(1))
    dt, n = 1.0 / 48, 20000
    rates = np.empty((n, 3))
    for k in range(n):
        sample = np.zeros(9)
        imu.apply(sample, dt)
        rates[k] = sample[6:9]
    # Constant bias (no walk): the mean is the bias, the spread the density times sqrt(rate).
    np.testing.assert_allclose(
        rates.mean(0), imu.gyro_bias, atol=5 * spec.gyro_noise_density * math.sqrt(48 / n)
    )
    np.testing.assert_allclose(rates.std(0), spec.gyro_noise_density * math.sqrt(48), rtol=0.05)
    # Yaw integrates the z bias: after n samples it is off by bias * time.
    assert imu.yaw_error == pytest.approx(imu.gyro_bias[2] * n * dt, rel=1e-6)


@pytest.mark.slow
def test_tilt_error_is_stationary_gauss_markov_with_its_spread() -> None:
    spec = ImuSpec(tilt_error_std=0.01, tilt_error_time=2.0)
    imu = Imu(spec, np.random.default_rng(2))
    tilts = []
    for _ in range(40000):  # 4000 s: 2000 correlation times
        sample = np.zeros(9)
        imu.apply(sample, 0.1)
        tilts.append(imu.tilt_error.copy())
    tilts = np.array(tilts)
    np.testing.assert_allclose(tilts.std(0), 0.01, rtol=0.1)
    lag = round(2.0 / 0.1)  # one correlation time: autocorrelation 1/e
    rho = np.corrcoef(tilts[:-lag, 0], tilts[lag:, 0])[0, 1]
    assert rho == pytest.approx(math.exp(-1), abs=0.08)


@pytest.mark.slow
def test_flow_drift_has_its_stationary_spread_scaled_by_height() -> None:
    spec = PositionEstimateSpec(drift_std=0.15, velocity_time=2.0, position_time=20.0)
    for height, scale in ((1.0, 1.0), (2.0, 2.0), (0.1, 0.3)):  # below min_height it scales as at 0.3 m
        drift = FlowDrift(spec, np.random.default_rng(3))
        errors = []
        for k in range(200_000):  # 20000 s: 1000 position times
            drift.step(0.1, height)
            if k > 2000:
                errors.append(drift.position_error.copy())
        np.testing.assert_allclose(np.std(errors, axis=0), 0.15 * scale, rtol=0.15)


def test_range_reads_a_tilted_floor_and_rejects_an_edge_and_far_targets() -> None:
    spec = RangeSpec(dropout_prob=0.0, noise_std=0.0, noise_fraction=0.0)
    sensor = Range(spec, np.random.default_rng(4))
    half = sensor.half_angle

    def plane(distance: float, tilt_x: float, tilt_y: float) -> list[float]:
        # Ray lengths to a plane `distance` m below along the axis, its normal tilted in x and y.
        n = np.array([math.sin(tilt_x), math.sin(tilt_y), 1.0])
        n /= np.linalg.norm(n)
        d_perp = distance * n[2]
        s, c = math.sin(half), math.cos(half)
        rays = [(0, 0, -1), (s, 0, -c), (-s, 0, -c), (0, s, -c), (0, -s, -c)]
        return [d_perp / -np.dot(n, r) for r in rays]

    assert sensor.read(plane(1.0, 0.0, 0.0), bottom=0.02) == pytest.approx(0.98)
    assert sensor.read(plane(1.0, 0.3, -0.2), bottom=0.02) == pytest.approx(0.98)  # tilt: still one plane
    step = plane(1.0, 0.0, 0.0)
    step[1] -= 0.3  # one rim ray on a box 0.3 m high: an edge
    assert sensor.read(step, bottom=0.02) == RANGE_MAX
    assert sensor.read(plane(4.5, 0.0, 0.0), bottom=0.02) == RANGE_MAX  # beyond max_range
    missed = plane(1.0, 0.0, 0.0)
    missed[3] = RANGE_MAX  # a rim ray that meets nothing
    assert sensor.read(missed, bottom=0.02) == RANGE_MAX


@settings(max_examples=200, deadline=None)
@given(
    distance=st.floats(0.2, 3.5),
    tilt_x=st.floats(-0.5, 0.5),
    tilt_y=st.floats(-0.5, 0.5),
)
def test_range_accepts_any_single_plane(distance: float, tilt_x: float, tilt_y: float) -> None:
    sensor = Range(RangeSpec(dropout_prob=0.0, noise_std=0.0, noise_fraction=0.0), np.random.default_rng(0))
    n = np.array([math.sin(tilt_x), math.sin(tilt_y), 1.0])
    n /= np.linalg.norm(n)
    s, c = math.sin(sensor.half_angle), math.cos(sensor.half_angle)
    rays = [(0, 0, -1), (s, 0, -c), (-s, 0, -c), (0, s, -c), (0, -s, -c)]
    footprint = [distance * n[2] / -np.dot(n, r) for r in rays]
    assert sensor.read(footprint, bottom=0.0) == pytest.approx(distance)


def test_range_noise_and_dropout_rates() -> None:
    spec = RangeSpec(noise_std=0.005, noise_fraction=0.01, dropout_prob=0.05)
    sensor = Range(spec, np.random.default_rng(5))
    footprint = [2.0] + [2.0 / math.cos(sensor.half_angle)] * 4
    readings = np.array([sensor.read(footprint, bottom=0.0) for _ in range(20000)])
    lost = readings == RANGE_MAX
    assert lost.mean() == pytest.approx(0.05, abs=0.006)  # 4.7 sigma of a binomial of 20000
    np.testing.assert_allclose(readings[~lost].std(), math.hypot(0.005, 0.02), rtol=0.05)
    assert readings[~lost].mean() == pytest.approx(2.0, abs=0.002)


def test_baro_noise_and_random_walk() -> None:
    baro = Baro(BaroSpec(noise_std=0.1, drift_walk=0.0), np.random.default_rng(6))
    readings = np.array([baro.read(1.0, 0.02) for _ in range(20000)])
    assert readings.mean() == pytest.approx(1.0, abs=0.005) and readings.std() == pytest.approx(0.1, rel=0.05)
    finals = []
    for seed in range(400):
        walk = Baro(BaroSpec(noise_std=0.0, drift_walk=0.01), np.random.default_rng(seed))
        for _ in range(100):
            reading = walk.read(0.0, 1.0)
        finals.append(reading)
    assert np.std(finals) == pytest.approx(0.01 * math.sqrt(100), rel=0.15)  # sqrt(time) growth


def test_documented_profiles_per_airframe() -> None:
    tello, quad = SensorsSpec.documented("tello"), SensorsSpec.documented("level1_quad")
    assert not tello.ideal and all(getattr(tello, f) is not None for f in SensorsSpec.model_fields)
    assert quad.position_estimate is None and quad.video is None and quad.imu is not None
    assert SensorsSpec().ideal


def _flight(setting: str, seed: int, steps: int = 240) -> list[dict[str, np.ndarray]]:
    env = LandingEnv(scenario={"sensors": setting}, render_cameras=False)
    obs, _ = env.reset(seed=seed)
    out = [obs["level_2"]]
    for k in range(steps):
        obs, *_ = env.step(CLIMB if k < 60 else HOVER)
        out.append(obs["level_2"])
    env.close()
    return out


@pytest.mark.slow
def test_ideal_reads_the_truth_and_documented_is_seeded_noise() -> None:
    env = LandingEnv(render_cameras=False)
    obs, _ = env.reset(seed=7)
    for _ in range(60):
        obs, *_ = env.step(CLIMB)
    quad = env.sim.drones["level_2"]
    truth_v = quad.rotation_matrix.T @ np.asarray(quad.velocity)
    np.testing.assert_allclose(obs["level_2"]["imu"][:3], truth_v, atol=1e-6)
    assert obs["level_2"]["height"][0] == pytest.approx(env.sim.bottom_clearance("level_2"), abs=1e-6)
    assert obs["level_2"]["baro"][0] == pytest.approx(quad.position[2] - 0.0, abs=0.05)
    env.close()
    ideal = _flight("ideal", 7, 60)
    world = _flight("world", 7, 60)  # paper_lab gives no sensor models: the same as ideal
    for a, b in zip(ideal, world, strict=True):
        for key in ("imu", "height", "baro"):
            np.testing.assert_array_equal(a[key], b[key])
    noisy, again, other = (
        _flight("documented", 7, 60),
        _flight("documented", 7, 60),
        _flight("documented", 8, 60),
    )
    for a, b in zip(noisy, again, strict=True):
        np.testing.assert_array_equal(a["imu"], b["imu"])  # seeded
    assert any(not np.array_equal(a["imu"], b["imu"]) for a, b in zip(noisy, other, strict=True))
    assert any(not np.array_equal(a["imu"], b["imu"]) for a, b in zip(noisy, ideal, strict=True))


@pytest.mark.slow
def test_the_firmware_flies_its_drifting_estimate() -> None:
    """A hovering Tello with flow positioning wanders by its estimate's error; without, it holds."""
    spec = load_world("paper_lab")
    drones = dict(spec.drones)
    drones["level_2"] = drones["level_2"].model_copy(
        update={
            "sensors": SensorsSpec(position_estimate=PositionEstimateSpec(drift_std=0.3, position_time=10.0))
        }
    )
    drifting = spec.model_copy(update={"drones": drones})
    moves = {}
    for name, world_spec in (("truth", spec), ("flow", drifting)):
        with World(world_spec, seed=11) as world:
            for _ in range(48):
                world.step({"level_2": np.array([0, 0, 0.6, 0])})
            start = np.array(world.drones["level_2"].position[:2])
            for _ in range(48 * 30):
                world.step()
            moves[name] = float(np.linalg.norm(np.array(world.drones["level_2"].position[:2]) - start))
            if name == "flow":
                # The true position is off by minus the estimate's error (up to the hold's own lag).
                error = np.array(world.estimators["level_2"].position[:2])
                offset = np.array(world.drones["level_2"].position[:2]) - start
                assert np.linalg.norm(offset + error - 0.0) < 0.5 * np.linalg.norm(offset) + 0.05
    assert moves["truth"] < 0.05
    assert moves["flow"] > 0.1


def test_sensor_settings_sweep_and_one_line_errors() -> None:
    data = {"agents": {"level_1": "level1_tag_follower", "level_2": "level2_paper_rule"}}
    spec = parse_experiment({**data, "sweep": {"scenario.sensors": ["ideal", "documented"]}})
    assert spec.scenario_for({"scenario.sensors": "documented"}).sensors == "documented"
    with pytest.raises(ValueError, match="no sensor settings") as err:
        parse_experiment({**data, "sweep": {"scenario.sensors": ["noisy"]}}, "exp.yaml")
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="sensors") as err:
        parse_experiment({**data, "scenario": {"sensors": "noisy"}}, "exp.yaml")
    assert "\n" not in str(err.value)


def test_an_unrendered_video_link_keeps_loss_and_delay_without_the_codec() -> None:
    """Black frames hold no picture: without rendering the link skips H.264 but still loses and delays."""
    rendered = LandingEnv(scenario={"sensors": "documented"}, render_cameras=True)
    blind = LandingEnv(scenario={"sensors": "documented"}, render_cameras=False)
    try:
        rendered.reset(seed=0)
        blind.reset(seed=0)
        on, off = rendered.sensors["level_2"].link, blind.sensors["level_2"].link
        assert on is not None and off is not None
        assert on.bit_rate is not None and off.bit_rate is None
        assert off.spec.model_dump(exclude={"bitrate_kbps"}) == on.spec.model_dump(exclude={"bitrate_kbps"})
        assert off.stationary_loss == on.stationary_loss > 0.0
    finally:
        rendered.close()
        blind.close()
