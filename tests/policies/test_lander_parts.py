"""The parts a Level II lander is assembled from, each on its own (policies/pose_estimator.py,
camera_health.py, drone_watcher.py, flight.py's Pilot), and their injection through ``Parts``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_land.config import load_agent, load_world
from marl_land.policies.camera_health import STALE_TIME, CameraHealth
from marl_land.policies.drone_watcher import DEFAULT_CLASS, DroneWatcher
from marl_land.policies.flight import RANGE_MAX, board_heading
from marl_land.policies.lander import DetectingLanderParams, LanderParams, Parts
from marl_land.policies.no_avoidance import NoAvoidanceLander
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.pilot import Pilot
from marl_land.policies.pose_estimator import PoseEstimator
from marl_land.policies.registry import lander_spec

DT = 1.0 / 48


@pytest.fixture(scope="module")
def spec():
    return lander_spec(load_agent("level2_paper_rule"), load_world("paper_lab"), DT)


def _obs(height: float, vz_body: float = 0.0, yaw: float = 0.0) -> dict[str, np.ndarray]:
    imu = np.array([0.0, 0.0, vz_body, 0.0, 0.0, yaw, 0.0, 0.0, 0.0], np.float32)
    return {"imu": imu, "height": np.array([height], np.float32)}


def test_pose_estimator_dead_reckons_the_height_through_an_invalid_reading(spec):
    est = PoseEstimator(spec, LanderParams())
    est.propagate(_obs(0.5), first=True)
    assert est.height_ok and est.height == pytest.approx(0.5)
    for _ in range(48):  # 1 s without a return, climbing at 0.2 m/s
        est.propagate(_obs(RANGE_MAX, vz_body=0.2), first=False)
    assert not est.height_ok and est.height == pytest.approx(0.7, abs=1e-3)
    est.settle()
    assert est.position[2] == pytest.approx(est.height)  # no ground fix: no offset


def test_pose_estimator_takes_the_first_fix_as_is_then_blends(spec):
    params = LanderParams(fix_gain=0.5, heading_fix_gain=0.0)
    est = PoseEstimator(spec, params)
    est.blend(np.array([1.0, 2.0, 0.0]), math.nan, t=0.0, on_ground=False)
    assert est.position[:2] == pytest.approx([1.0, 2.0]) and est.fixes == 1
    est.blend(np.array([2.0, 2.0, 0.0]), math.nan, t=0.1, on_ground=False)
    assert est.position[:2] == pytest.approx([1.5, 2.0]) and est.last_fix_time == 0.1


def test_camera_health_finds_blank_and_stale_frames():
    camera = CameraHealth()
    black = np.zeros((480, 640, 3), np.uint8)
    assert not camera.check(black, 0.0) and camera.fault == "blank"
    scene = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    assert camera.check(scene, 0.1)
    camera.commanded(np.array([0.0, 0.5, 0.0, 0.0]), 0.1)  # moving from now on
    assert camera.check(scene, 0.1 + STALE_TIME / 2)  # not yet
    assert not camera.check(scene, 0.1 + STALE_TIME) and camera.fault == "stale"
    assert camera.check(scene[::-1].copy(), 0.2 + STALE_TIME)  # a picture that differs
    camera.commanded(np.zeros(4), 1.0)  # hovering: identical frames are fine
    assert camera.check(scene[::-1].copy(), 5.0)


def test_drone_watcher_sorts_by_confidence_and_keeps_classes(spec):
    boxes = [(np.array([10, 10, 4, 4]), 0.6), (np.array([50, 50, 8, 8]), 0.9), (np.array([5, 5, 2, 2]), 0.55)]
    watcher = DroneWatcher(spec, DetectingLanderParams(), detector=lambda image: boxes)
    found = watcher.detect({"image": np.zeros((8, 8, 3), np.uint8)}, 0.0)
    assert [c for _, c in found] == [0.9, 0.6, 0.55]
    assert watcher.classes == [DEFAULT_CLASS] * 3 and watcher.low_boxes == []
    low = DroneWatcher(
        spec, DetectingLanderParams(conf_threshold=0.58), lambda image: boxes, low_confidence=0.5
    )
    assert [c for _, c in low.detect({"image": np.zeros((8, 8, 1), np.uint8)}, 0.0)] == [0.9, 0.6]
    assert [c for _, c, _ in low.low_boxes] == [0.55]
    assert low.clear() == [] and low.low_boxes == []


def test_pilot_holds_a_command_then_arrives(spec):
    params = LanderParams(command_hold=0.5, arrive_tolerance=0.1)
    est = PoseEstimator(spec, params)
    pilot = Pilot(spec, params, est, board_heading(spec.tag_map))
    est.position[:] = (0.0, 0.0, 0.7)
    first = pilot.cruise((1.0, 0.0), tick=0, t=0.0)
    assert first is not None and not pilot.hold_due(1)
    est.position[:2] = (0.5, 0.0)  # moved, but the command is held for 24 ticks
    assert pilot.cruise((1.0, 0.0), tick=23, t=23 * DT) is first
    assert pilot.hold_due(24)
    est.position[:2] = (0.95, 0.0)
    assert pilot.cruise((1.0, 0.0), tick=24, t=24 * DT) is None and pilot.held is None


def test_parts_are_injected_instead_of_the_landers_own(spec):
    params = PaperLanderParams()
    pose, camera = PoseEstimator(spec, params), CameraHealth()
    watcher = DroneWatcher(spec, params, detector=lambda image: [])
    lander = PaperLander(spec, params, parts=Parts(pose=pose, camera=camera, watcher=watcher))
    assert lander.pose is pose and lander.camera is camera and lander.watcher is watcher
    own = NoAvoidanceLander(spec)
    assert own.watcher is None and own.boxes == [] and own.detector_backend is None
