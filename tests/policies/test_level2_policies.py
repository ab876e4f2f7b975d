"""Level II's policies: the paper's rule, the tracking rule, no avoidance, and building them from agent files.

Unit tests feed synthetic observations (blank images, scripted IMU and height) and a fake detector
returning scripted boxes; one integration test flies both drones in the paper lab with the real detector.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from marl_land.config import load_agent, load_world, validate_params
from marl_land.geometry import pose, rpy_to_matrix
from marl_land.perception.tracking import ConstantVelocityKF
from marl_land.policies.base import Policy
from marl_land.policies.lander import ORACLE_KEY, LanderSpec, board_heading
from marl_land.policies.no_avoidance import NoAvoidanceLander
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.registry import build_policy, lander_spec, tag_follower_spec
from marl_land.policies.tag_follower import TagFollower
from marl_land.policies.tracking_lander import TrackingLander, TrackingLanderParams

DT = 1.0 / 48.0
CAMERA_PERIOD = 1.0 / 30.0
HOVER = (0.6, 1.5, 0.7)  # Level II hovering at its start, facing the board (+y)


@pytest.fixture(scope="module")
def world():
    return load_world("paper_lab")


@pytest.fixture(scope="module")
def spec(world) -> LanderSpec:
    # Level II already at its hover point: blank synthetic images give no PnP fix, so the position
    # estimate is the home point plus dead reckoning.
    return dataclasses.replace(lander_spec(load_agent("level2_paper_rule"), world, DT), home=HOVER)


class ScriptedDetector:
    """A fake detector: returns ``self.boxes`` (a list of (box, confidence)) and counts its calls."""

    def __init__(self) -> None:
        self.boxes: list[tuple[np.ndarray, float]] = []
        self.calls = 0

    def __call__(self, image: np.ndarray) -> list[tuple[np.ndarray, float]]:
        assert image.dtype == np.uint8 and image.shape == (360, 480, 3)
        self.calls += 1
        return [(np.asarray(b, dtype=np.float32), c) for b, c in self.boxes]


class Feed:
    """Synthetic observations at the control rate, with a new frame every camera period."""

    def __init__(self, height: float = HOVER[2], yaw: float = math.pi / 2) -> None:
        self.tick = 0
        self.height = height
        self.velocity_body = np.zeros(3)
        self.yaw = yaw
        self.image = np.zeros((360, 480, 3), np.uint8)
        self.extra: dict[str, np.ndarray] = {}

    def __call__(self) -> dict[str, np.ndarray]:
        t = self.tick * DT
        stamp = math.floor(t / CAMERA_PERIOD + 1e-9) * CAMERA_PERIOD
        self.tick += 1
        imu = np.array([*self.velocity_body, 0.0, 0.0, self.yaw, 0.0, 0.0, 0.0], np.float32)
        return {
            "image": self.image,
            "image_stamp": np.array([stamp], np.float32),
            "imu": imu,
            "height": np.array([self.height], np.float32),
            **self.extra,
        }


def paper(spec: LanderSpec, **params: object) -> tuple[PaperLander, ScriptedDetector]:
    detector = ScriptedDetector()
    return PaperLander(spec, PaperLanderParams(**params), detector=detector), detector


def fly(policy: Policy, feed: Feed, seconds: float) -> list[np.ndarray]:
    return [policy.act(feed()) for _ in range(round(seconds / DT))]


def until_state(policy: PaperLander, feed: Feed, state: str) -> np.ndarray:
    """Act until ``policy`` reaches ``state`` (a new frame comes within two control periods)."""
    for _ in range(3):
        action = policy.act(feed())
        if policy.state == state:
            return action
    raise AssertionError(f"still {policy.state!r}, expected {state!r}")


# ------------------------------------------------------------------------------------------- the paper
def test_paper_lander_waits_on_the_first_detection_and_sends_exact_zeros(spec):
    lander, det = paper(spec)
    feed = Feed()
    actions = fly(lander, feed, 0.5)
    assert lander.state == "normal"  # at cruise height from the start: straight to normal flight
    assert actions[-1][1] > 0.1  # flying forward (world +y) towards the zone
    det.boxes = [((200.0, 150.0, 60.0, 40.0), 0.9)]
    first = until_state(lander, feed, "waiting")
    assert lander.debug["state"] == "waiting"
    assert np.array_equal(first, np.zeros(4, np.float32))
    # Waiting: exactly zeros every control period while the box barely moves (f well below sigma).
    waiting = []
    for k in range(5 * 48):
        det.boxes = [((200.0 + 0.1 * k, 150.0 + 0.1 * k, 60.0, 40.0), 0.9)]
        waiting.append(lander.act(feed()))
    assert lander.state == "waiting"
    assert all(np.array_equal(a, np.zeros(4, np.float32)) for a in waiting)
    assert lander.debug["boxes"] and lander.debug["box_centre"] is not None
    assert lander.debug["f"] is not None and lander.debug["f"] < lander.sigma_px
    assert lander.debug["sigma_px"] == pytest.approx(75.0)  # 150 px at 720p on 360-px images


def test_paper_lander_moves_only_when_the_box_jumps_by_more_than_sigma_between_samples(spec):
    lander, det = paper(spec, dt=1.0, sigma=150.0)
    sigma_px = 150.0 * spec.sigma_scale
    feed = Feed()
    fly(lander, feed, 0.2)
    det.boxes = [((100.0, 100.0, 50.0, 40.0), 0.9)]
    until_state(lander, feed, "waiting")
    start = feed.tick  # the wait began on the tick before: the first sample

    def centre_at(seconds: float) -> None:
        while (feed.tick - start) * DT < seconds - 1e-9:
            lander.act(feed())

    # Sample k (every dt = 1 s) sees the box 0.95 sigma further down than sample k-1: f <= sigma.
    for k in range(1, 4):
        det.boxes = [((100.0, 100.0 + 0.95 * sigma_px * k, 50.0, 40.0), 0.9)]
        centre_at(k + 0.5)
        assert lander.state == "waiting", f"switched at f = {lander.f} <= sigma {sigma_px}"
        assert lander.f == pytest.approx(0.95 * sigma_px, abs=1e-3)
    # Then it jumps by 1.05 sigma (x and y together) in one sample interval: State 2.
    y3 = 100.0 + 0.95 * sigma_px * 3
    jump = 1.05 * sigma_px / math.sqrt(2)
    det.boxes = [((100.0 + jump, y3 + jump, 50.0, 40.0), 0.9)]
    centre_at(4.0 + 2 * DT)
    assert lander.state == "moving"
    assert lander.f == pytest.approx(1.05 * sigma_px, abs=1e-3)
    assert lander.decision_time == pytest.approx((start - 1 + 4 * 48) * DT)  # at the 5th sample
    assert lander.debug["decision_time"] == lander.decision_time
    action = lander.act(feed())
    assert not np.array_equal(action, np.zeros(4, np.float32))  # flying to the zone at once


@pytest.mark.parametrize("sample_period", [None, 0.5])
@pytest.mark.slow
def test_paper_lander_sees_a_jump_split_by_a_sample_only_with_a_shorter_sample_period(spec, sample_period):
    # A touch-down whose box moves by 1.3 sigma, half before a sample and half after it: consecutive
    # samples 1.5 s apart see two steps of 0.65 sigma (the drone waits on); samples every 0.5 s, each
    # compared with the one 1.5 s before, see the whole step in one window.
    lander, det = paper(spec, dt=1.5, sample_period=sample_period)
    sigma_px = 150.0 * spec.sigma_scale
    feed = Feed()
    fly(lander, feed, 0.2)
    det.boxes = [((100.0, 100.0, 50.0, 40.0), 0.9)]
    until_state(lander, feed, "waiting")
    start = feed.tick
    steps = {0.0: 0.0, 2.9: 0.65, 3.1: 1.3}  # s after the first sample: y offset in sigma
    while (feed.tick - start) * DT < 9.0 and lander.state == "waiting":
        t = (feed.tick - start) * DT
        y = 100.0 + sigma_px * max(v for k, v in steps.items() if k <= t)
        det.boxes = [((100.0, y, 50.0, 40.0), 0.9)]
        lander.act(feed())
    if sample_period is None:
        assert lander.state == "waiting" and lander.jump_f is None
    else:
        assert lander.state == "moving" and lander.jump_f == pytest.approx(1.3 * sigma_px, abs=1e-3)
        assert 3.1 < (feed.tick - start) * DT < 3.1 + 0.5 + 2 * DT  # at the first sample after the step


@pytest.mark.slow
def test_paper_lander_keeps_waiting_across_samples_without_a_box(spec):
    lander, det = paper(spec, dt=1.0)
    feed = Feed()
    fly(lander, feed, 0.2)
    det.boxes = [((100.0, 100.0, 50.0, 40.0), 0.9)]
    until_state(lander, feed, "waiting")
    det.boxes = []  # Level I missed at the next sample ...
    fly(lander, feed, 1.0)
    det.boxes = [((100.0, 300.0, 50.0, 40.0), 0.9)]  # ... and far away at the one after
    fly(lander, feed, 1.0)
    assert lander.state == "waiting"  # a sample without a box breaks the pair: no f(t)
    fly(lander, feed, 4.0)  # the same box at every later sample: f = 0
    assert lander.state == "waiting" and lander.f == pytest.approx(0.0)
    det.boxes = []
    actions = fly(lander, feed, 10.0)  # Level I out of view for good: it hovers on
    assert lander.state == "waiting"
    assert all(np.array_equal(a, np.zeros(4, np.float32)) for a in actions)


def test_paper_lander_holds_each_velocity_command_for_command_hold(spec):
    lander, _ = paper(spec, command_hold=1.0)
    feed = Feed()
    feed.velocity_body = np.array([0.3, 0.0, 0.0])  # moving forward: the dead-reckoned error shrinks
    actions = fly(lander, feed, 3.0)
    assert lander.state == "normal"
    changes = [k for k in range(1, len(actions)) if not np.array_equal(actions[k], actions[k - 1])]
    # Takeoff ends on the first tick (already at cruise height); from then on one command per 48 ticks.
    assert changes[:2] == [1, 49]
    assert changes == list(range(1, len(actions), 48))
    eager, _ = paper(spec, command_hold=0.0)
    feed = Feed()
    feed.velocity_body = np.array([0.3, 0.0, 0.0])
    actions = fly(eager, feed, 0.5)
    assert all(not np.array_equal(actions[k], actions[k - 1]) for k in range(2, len(actions)))


def test_paper_lander_detector_runs_once_per_new_frame_and_is_off_after_the_decision(spec):
    lander, det = paper(spec)
    feed = Feed()
    fly(lander, feed, 1.0)  # 48 control periods, 30 frames; takeoff (first tick) does not detect
    assert det.calls == 30 - 1
    lander.state, lander.decision_time = "moving", 1.0
    calls = det.calls
    fly(lander, feed, 1.0)
    assert det.calls == calls


def test_paper_lander_takes_off_after_its_delay_and_lands_on_contact(spec):
    lander, _ = paper(spec, takeoff_delay=0.5, cruise_height=0.7)
    feed = Feed(height=0.0)
    on_ground = fly(lander, feed, 0.5)
    assert all(np.array_equal(a, np.zeros(4, np.float32)) for a in on_ground)
    climb = lander.act(feed())
    assert lander.state == "takeoff" and climb[2] > 0.2  # above the firmware's take-off threshold
    lander.state = "landing"
    descend = lander.act(feed())
    assert descend[2] < 0 and np.allclose(descend[[0, 1, 3]], 0)  # straight down, position hold
    fly(lander, feed, 0.6)  # height 0, no vertical speed: touch-down confirmed after 0.5 s
    assert lander.state == "landed"
    assert np.array_equal(lander.act(feed()), np.zeros(4, np.float32))


def test_oracle_mode_reads_the_privileged_box_and_needs_it(spec):
    oracle = PaperLander(spec, PaperLanderParams(detector="oracle"))
    assert oracle.privileged_keys == (ORACLE_KEY,)
    assert PaperLander(spec, PaperLanderParams()).privileged_keys == ()
    feed = Feed()
    feed.extra[ORACLE_KEY] = np.array([120.0, 90.0, 50.0, 30.0, 0.0], np.float32)  # not in view
    fly(oracle, feed, 0.5)
    assert oracle.state == "normal" and oracle.debug["boxes"] == []
    feed.extra[ORACLE_KEY] = np.array([120.0, 90.0, 50.0, 30.0, 1.0], np.float32)
    until_state(oracle, feed, "waiting")
    assert oracle.debug["boxes"] == [([120.0, 90.0, 50.0, 30.0], 1.0)]
    blind = PaperLander(spec, PaperLanderParams(detector="oracle"))
    with pytest.raises(ValueError, match=r"detector: oracle needs the env built with oracle_bbox=True"):
        fly(blind, Feed(), 0.2)  # the first new frame in normal flight


def test_board_heading_faces_the_tags(spec):
    assert board_heading(spec.tag_map) == pytest.approx(math.pi / 2)  # the board is at +y


def test_no_avoidance_flies_to_the_zone_and_runs_no_detector(spec):
    lander = NoAvoidanceLander(spec)
    assert isinstance(lander, Policy) and lander.privileged_keys == ()
    feed = Feed()
    action = fly(lander, feed, 0.5)[-1]
    assert lander.state == "normal" and action[1] > 0.1
    assert lander.watcher is None and not lander.detects  # no detector at all


# -------------------------------------------------------------------------------------------- tracking
def camera_pose(spec: LanderSpec, yaw: float = math.pi / 2) -> np.ndarray:
    return pose(rpy_to_matrix([0.0, 0.0, yaw]), HOVER) @ spec.T_body_camera


def box_of(spec: LanderSpec, gear: np.ndarray, width: float = 0.39, yaw: float = math.pi / 2) -> np.ndarray:
    """The ideal (pinhole) box of Level I seen from :data:`HOVER` at heading ``yaw``: its bottom centre is
    the image of the ``gear`` point (world, m) and its bottom corners' rays subtend the angle of ``width``
    at its range."""
    T_cw = np.linalg.inv(camera_pose(spec, yaw))
    pc = T_cw[:3, :3] @ gear + T_cw[:3, 3]
    u, v, _ = spec.K @ (pc / pc[2])
    angle = 2.0 * math.atan(width / 2.0 / np.linalg.norm(pc))
    K_inv = np.linalg.inv(spec.K)

    def subtended(w: float) -> float:
        a, b = K_inv @ [u - w / 2, v, 1.0], K_inv @ [u + w / 2, v, 1.0]
        return math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))

    lo, hi = 0.0, 480.0
    for _ in range(60):  # bisection: the pixel width that subtends exactly that angle
        lo, hi = ((lo + hi) / 2, hi) if subtended((lo + hi) / 2) < angle else (lo, (lo + hi) / 2)
    w = (lo + hi) / 2
    h = 0.5 * w
    return np.array([u, v - h / 2, w, h])


def tracker(spec: LanderSpec, **params: object) -> tuple[TrackingLander, ScriptedDetector]:
    detector = ScriptedDetector()
    # The test's spec has no distortion: the synthetic boxes are ideal pinhole projections.
    flat = dataclasses.replace(spec, dist=np.zeros(5))
    return TrackingLander(flat, TrackingLanderParams(**params), detector=detector), detector


def test_measurement_back_projects_the_box_bottom_onto_the_ground_or_by_size(spec):
    lander, _ = tracker(spec)
    lander.act(Feed()())
    on_pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    point, R = lander.measure(box_of(lander.spec, on_pad))
    assert np.linalg.norm(point - on_pad) < 0.02  # the ground cue dominates on the ground
    assert lander.ground_weight > 0.9
    assert np.all(np.linalg.eigvalsh(R) > 0)
    airborne = np.array([spec.pad[0], spec.pad[1], 1.0])
    point, _ = lander.measure(box_of(lander.spec, airborne))
    assert np.linalg.norm(point - airborne) < 0.05  # the size cue up high
    assert lander.ground_weight < 0.05
    wide = box_of(lander.spec, airborne, width=0.39 * 1.15)  # a box 15 % too wide: 15 % too near
    point, _ = lander.measure(wide)
    assert 0.5 < point[2] < 1.2  # still clearly airborne, not mistaken for landed


def test_kalman_estimate_converges_on_a_static_target_and_then_decides(spec):
    rng = np.random.default_rng(0)
    lander, det = tracker(spec, rest_time=1.5)
    feed = Feed()
    target = np.array([spec.pad[0] + 0.05, spec.pad[1] - 0.05, 0.0])
    clean = box_of(lander.spec, target)
    times = []
    for _ in range(round(6.0 / DT)):
        noisy = clean + np.concatenate([rng.normal(0, 1.0, 2), rng.normal(0, 1.5, 2)])
        det.boxes = [(noisy, 0.95)]
        lander.act(feed())
        times.append(lander.time)
        if lander.state == "moving":
            break
    kf = lander.kf
    assert np.linalg.norm(kf.position - target) < 0.05
    assert np.linalg.norm(kf.velocity) < 0.05
    assert lander.state == "moving" and lander.debug["track"] == "tracking"
    # The rest check needs the filter to be sure the target is still: not before rest_time after the
    # first sight (the first tick only took off).
    assert lander.decision_time >= 1.5 and lander.decision_time < 4.0


@pytest.mark.slow
def test_tracking_does_not_decide_while_the_target_descends_onto_the_pad(spec):
    lander, det = tracker(spec)
    feed = Feed()
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    landed_at = 4.0
    decided = None
    while feed.tick * DT < 9.0:
        t = feed.tick * DT
        gear = pad + np.array([0.0, 0.0, max(0.0, 1.2 - 0.3 * t)])  # 0.3 m/s down, on the pad at 4 s
        det.boxes = [(box_of(lander.spec, gear), 0.95)]
        lander.act(feed())
        if decided is None and lander.state == "moving":
            decided = lander.time
    assert decided is not None
    assert decided >= landed_at + lander.params.rest_time  # only once it has been still long enough


@pytest.mark.slow
def test_tracking_keeps_waiting_on_a_lost_track_and_ignores_bad_boxes(spec):
    lander, det = tracker(spec, lost_timeout=1.0, reacquire=False, rebirth_on_site=False)
    feed = Feed()
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    good = box_of(lander.spec, pad)
    det.boxes = [(good, 0.95)]
    fly(lander, feed, 1.0)  # a track on the pad, not yet long enough to decide
    assert lander.state == "waiting" and lander.debug["track"] == "tracking"
    det.boxes = []
    actions = fly(lander, feed, 5.0)
    assert lander.state == "waiting" and lander.debug["track"] == "lost"
    assert all(np.array_equal(a, np.zeros(4, np.float32)) for a in actions)
    # Low-confidence boxes and boxes cut by the side border start no track.
    cut = good.copy()
    cut[0] = cut[2] / 2.0  # touching the left border
    det.boxes = [(good, 0.55), (cut, 0.95)]
    fly(lander, feed, 4.0)
    assert lander.state == "waiting" and lander.debug["track"] == "lost"


@pytest.mark.slow
def test_tracking_backs_away_to_see_a_track_lost_on_a_site_at_a_shallower_angle(spec):
    lander, det = tracker(spec, lost_timeout=1.0, reacquire_max_back=5.0)
    feed = Feed()
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    det.boxes = [(box_of(lander.spec, pad), 0.95)]
    fly(lander, feed, 1.0)
    camera = lander.pose.T_world_camera[:3, 3].copy()
    det.boxes = []
    fly(lander, feed, 2.0)
    assert lander.state == "waiting" and lander.debug["track"] == "lost"
    target = lander.reacquire_at
    assert target is not None
    # Farther from the pad than it was, on the same bearing (the pad stays in view facing the board), and
    # the pad then lies reacquire_depression below the camera's horizon.
    before, after = pad[:2] - camera[:2], pad[:2] - target
    assert np.linalg.norm(after) > np.linalg.norm(before) + 0.1
    assert abs(math.atan2(after[1], after[0]) - math.atan2(before[1], before[0])) < 0.05
    offset = camera[:2] - lander.pose.position[:2]  # the camera sits ahead of the body
    depression = math.atan2(camera[2], float(np.linalg.norm(pad[:2] - target - offset)))
    assert depression == pytest.approx(lander.params.reacquire_depression, abs=0.01)
    # It goes there (commands that are not zero) and keeps waiting: a lost track is no decision.
    actions = fly(lander, feed, 2.0)
    assert any(np.abs(a).max() > 0 for a in actions) and lander.state == "waiting"
    # With the default cap it backs away at most reacquire_max_back, on the same bearing.
    capped, det3 = tracker(spec, lost_timeout=1.0)
    feed = Feed()
    det3.boxes = [(box_of(capped.spec, pad), 0.95)]
    fly(capped, feed, 1.0)
    det3.boxes = []
    fly(capped, feed, 2.0)
    assert capped.reacquire_at is not None
    back = capped.reacquire_at - capped.pose.position[:2]
    assert np.linalg.norm(back) == pytest.approx(capped.params.reacquire_max_back, abs=1e-6)
    assert abs(math.atan2(-back[1], -back[0]) - math.atan2(before[1], before[0])) < 0.05
    # Still steeper than reacquire_depression there: it also descends, to the height that gives that view
    # (reacquire_descend; the camera sits camera[2] - height above the body's sensed height).
    low = capped.reacquire_height_at
    assert low is not None and capped.params.reacquire_min_height <= low < capped.pose.height - 0.05
    view = float(np.linalg.norm(pad[:2] - capped.reacquire_at - offset))
    seen_at = math.atan2(low + camera[2] - capped.pose.height, view)
    assert seen_at == pytest.approx(capped.params.reacquire_depression, abs=0.01)
    actions = fly(capped, feed, 1.0)
    assert any(a[2] < 0 for a in actions)  # the ud stick: down
    # reacquire_descend off: it stays at its height there.
    level, det4 = tracker(spec, lost_timeout=1.0, reacquire_descend=False)
    feed = Feed()
    det4.boxes = [(box_of(level.spec, pad), 0.95)]
    fly(level, feed, 1.0)
    det4.boxes = []
    fly(level, feed, 2.0)
    assert level.reacquire_at is not None and level.reacquire_height_at is None
    assert np.allclose(level.reacquire_at, capped.reacquire_at)
    # A track lost high (Level I flying out of view) is no landing: no follow-up.
    high, det2 = tracker(spec, lost_timeout=1.0)
    feed = Feed()
    det2.boxes = [(box_of(high.spec, pad + [0.0, 0.0, 0.6]), 0.95)]
    fly(high, feed, 1.0)
    det2.boxes = []
    actions = fly(high, feed, 3.0)
    assert high.reacquire_at is None and all(np.array_equal(a, np.zeros(4, np.float32)) for a in actions)


@pytest.mark.slow
def test_tracking_comes_closer_and_lower_to_see_a_track_lost_on_a_far_site(spec):
    """A landed drone far off is too small to detect: it approaches to reacquire_distance and descends
    until the site lies reacquire_depression below the horizon, short of another site above."""
    far = dataclasses.replace(spec, pad=(0.6, 4.6))  # 3.1 m ahead, seen 13 deg below the horizon
    pad = np.array([0.6, 4.6, 0.0])
    closer = {"reacquire_distance": 1.8}
    for params, other in ((closer, None), ({}, None), (closer, (1.2, 2.6))):
        sites = (far.pad,) if other is None else (far.pad, other)
        lander, det = tracker(
            dataclasses.replace(far, higher_sites=sites), lost_timeout=1.0, reacquire_max_closer=5.0, **params
        )
        feed = Feed()
        det.boxes = [(box_of(lander.spec, pad), 0.95)]
        fly(lander, feed, 1.0)
        camera = lander.pose.T_world_camera[:3, 3].copy()
        est = lander.pose
        offset = camera - np.array([*est.position[:2], est.height])  # the camera ahead and above
        det.boxes = []
        fly(lander, feed, 2.0)
        assert lander.state == "waiting" and lander.tracks[0].status == "lost"
        if not params:  # off (the default): no closer look
            assert lander.reacquire_at is None
            continue
        target, height = lander.reacquire_at, lander.reacquire_height_at
        assert target is not None and height is not None
        after = pad[:2] - target - offset[:2]
        before = pad[:2] - camera[:2]
        assert abs(math.atan2(after[1], after[0]) - math.atan2(before[1], before[0])) < 0.05  # same bearing
        if other is None:
            assert np.linalg.norm(after) == pytest.approx(lander.params.reacquire_distance, abs=0.01)
            depression = math.atan2(height + offset[2], float(np.linalg.norm(after)))
            assert depression == pytest.approx(lander.params.reacquire_depression, abs=0.01)
            assert height < HOVER[2] - 0.2
            actions = fly(lander, feed, 1.0)
            assert min(a[2] for a in actions) < 0 and max(a[1] for a in actions) > 0  # descends, forward
            # Once it decides, it flies to its zone back at cruise height (lower, the tags leave the view).
            assert lander._transit_height() == lander.params.cruise_height
            lander.pilot.release_hold()
            assert lander._cruise(lander.pose.position[:2], lander.pose.height + 0.3)[2] > 0  # climbs there
            lander.pilot.release_hold()
            assert lander._cruise(lander.pose.position[:2], lander.pose.height) is None  # arrived: no command
        else:
            # Stopped short: it keeps reacquire_clearance from the other drone's site.
            assert np.linalg.norm(after) > lander.params.reacquire_distance + 0.1
            assert math.dist(target, other) >= lander.params.reacquire_clearance - 1e-9


def cut_by_border(box: np.ndarray) -> np.ndarray:
    """The part of an ideal box inside a 480 px wide image (a box the side border cuts)."""
    x, y, w, h = box
    left, right = max(x - w / 2.0, 0.0), min(x + w / 2.0, 479.0)
    return np.array([(left + right) / 2.0, y, right - left, h])


@pytest.mark.slow
def test_tracking_follows_a_drone_down_into_the_side_border_and_decides(spec):
    lander, det = tracker(spec, rest_time=1.5)
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    # Turned right until the pad's box straddles the left border (yaw found by bisection on its left edge).
    lo, hi = math.pi / 2 - 0.8, math.pi / 2
    for _ in range(40):
        mid = (lo + hi) / 2
        b = box_of(lander.spec, pad, yaw=mid)
        lo, hi = (mid, hi) if b[0] - b[2] / 2 < -0.3 * b[2] else (lo, mid)
    yaw = lo  # 30 % of the box out of view
    full, cut = box_of(lander.spec, pad, yaw=yaw), cut_by_border(box_of(lander.spec, pad, yaw=yaw))
    assert cut[2] < 0.75 * full[2] and lander._side_cut(cut) == -1 and lander._side_cut(full) == -1
    # The cut box's ground cue finds the drone's centre, within a quarter of its width.
    feed = Feed(yaw=yaw)
    lander.act(feed())
    point, R = lander.measure_cut(cut, -1)
    assert np.linalg.norm(point[:2] - pad[:2]) < 0.1 and abs(point[2]) < 1e-9
    assert np.all(np.linalg.eigvalsh(R) > 0)
    # Alone it starts no track (it assumes its drone is down) ...
    det.boxes = [(cut, 0.95)]
    fly(lander, feed, 2.0)
    assert lander.state == "waiting" and lander.debug["track"] == "none"

    def tracked_then_cut(**params: object) -> TrackingLander:
        """Tracked on the pad for 0.5 s facing the board, then 3 s turned so that the border cuts it."""
        lander, det = tracker(spec, rest_time=1.5, **params)
        feed = Feed(yaw=math.pi / 2)
        det.boxes = [(box_of(lander.spec, pad), 0.95)]
        fly(lander, feed, 0.5)
        feed.yaw = yaw
        det.boxes = [(cut, 0.95)]
        fly(lander, feed, 3.0)
        return lander

    # ... but it continues one: a drone tracked down onto the pad, then seen cut, is judged landed.
    lander = tracked_then_cut()
    assert lander.state == "moving" and lander.decision_time >= 1.5
    # Without measure_cut_boxes the track is lost at the border instead, and the drone keeps waiting.
    lander = tracked_then_cut(measure_cut_boxes=False, reacquire=False)
    assert lander.state == "waiting" and lander.debug["track"] == "lost"


def test_tracking_turns_towards_a_box_cut_by_the_side_border_step_by_step(spec):
    lander, det = tracker(spec)
    feed = Feed()
    s = lander.spec.sigma_scale
    det.boxes = [(np.array([10.0 * s, 200.0 * s, 20.0 * s, 20.0 * s]), 0.95)]  # at the left border
    actions = fly(lander, feed, 0.5)
    p, board = lander.params, lander.heading
    assert lander.state == "waiting" and lander.debug["track"] == "none"  # a cut box starts no track
    assert lander.look_heading == pytest.approx(board + p.turn_step)
    assert actions[-1][3] < 0 and np.allclose(actions[-1][:3], 0.0)  # turning left (rc yaw < 0), in place
    # The next step once the last is reached, up to max_turn from the board's heading.
    for expected in (board + 2 * p.turn_step, board + p.max_turn, board + p.max_turn):
        feed.yaw = lander.look_heading
        fly(lander, feed, 0.2)
        assert lander.look_heading == pytest.approx(expected)
    # Not while it tracks a drone (the cut box may be that drone, flying): a turn would change its view.
    busy, det4 = tracker(spec)
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    det4.boxes = [(box_of(busy.spec, pad), 0.95), *det.boxes]
    fly(busy, Feed(), 0.5)
    assert busy.debug["track"] == "tracking" and busy.look_heading is None
    # Off: it hovers facing the board.
    still, det2 = tracker(spec, turn_to_cut=False)
    det2.boxes = det.boxes
    actions = fly(still, Feed(), 0.5)
    assert still.look_heading is None and np.array_equal(actions[-1], np.zeros(4, np.float32))


def test_tracking_rejects_a_cut_box_of_a_drone_flying_above_the_pad(spec):
    # The cut box's ground cue assumes the drone is down: of one hovering 0.6 m up it places the drone far
    # beyond; the track's gate rejects it, and the drone waits on a coasting, then lost, track.
    lander, det = tracker(spec, rest_time=1.5, reacquire=False)
    high = np.array([spec.pad[0], spec.pad[1], 0.6])
    det.boxes = [(box_of(lander.spec, high), 0.95)]
    feed = Feed()
    fly(lander, feed, 1.0)
    yaw = math.pi / 2 - 0.3
    while box_of(lander.spec, high, yaw=yaw)[0] - box_of(lander.spec, high, yaw=yaw)[2] / 2 > -5.0:
        yaw -= 0.01
    feed.yaw = yaw
    det.boxes = [(cut_by_border(box_of(lander.spec, high, yaw=yaw)), 0.95)]
    fly(lander, feed, 3.0)
    assert lander.rejected > 0 and lander.state == "waiting"


def test_tracking_measures_a_flat_box_by_its_width(spec):
    lander, _ = tracker(spec)
    s = lander.spec.sigma_scale  # the gates are px at 720p
    cx, cy = lander.spec.image_size[0] / 2.0, lander.spec.image_size[1] / 2.0
    flat = np.array([cx, cy, 42 * s, 14 * s], np.float32)  # a landed Tello from 2.7 m
    assert lander._usable(flat, 0.9)
    assert not lander._usable(np.array([cx, cy, 14 * s, 42 * s], np.float32), 0.9)  # too narrow
    assert not lander._usable(np.array([cx, cy, 42 * s, 6 * s], np.float32), 0.9)  # too low
    assert lander._usable(flat, 0.55)  # under min_confidence: measured, to continue a track
    assert not lander._usable(flat, 0.25)  # under continue_confidence


def test_tracking_gates_an_outlier_box(spec):
    lander, det = tracker(spec)
    feed = Feed()
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    det.boxes = [(box_of(lander.spec, pad), 0.95)]
    fly(lander, feed, 1.0)
    before = lander.kf.position.copy()
    far = np.array([0.9, 3.8, 0.0])  # in view, 0.9 m from the track
    det.boxes = [(box_of(lander.spec, far), 0.99)]  # one false positive elsewhere
    lander.act(feed())
    lander.act(feed())
    assert lander.rejected >= 1
    assert np.linalg.norm(lander.kf.position - before) < 0.02


@pytest.mark.slow
def test_tracking_continues_a_track_on_low_score_boxes_but_starts_none_on_them(spec):
    lander, det = tracker(spec, reacquire=False)
    feed = Feed()
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    box = box_of(lander.spec, pad)
    det.boxes = [(box, 0.42)]  # under the paper's 0.5: no detection of the paper's
    fly(lander, feed, 2.0)
    assert lander.state != "waiting" and lander.track_status == "none" and lander.boxes == []
    det.boxes = [(box, 0.95)]
    until_state(lander, feed, "waiting")
    det.boxes = [(box, 0.42)]  # the same drone, now at a low score: it keeps the track alive
    fly(lander, feed, 3.0)
    assert lander.state == "moving" and lander.track_status == "done"
    # With continue_confidence at the NMS threshold the low boxes are not used: the track is lost.
    lander, det = tracker(spec, reacquire=False, continue_confidence=0.5)
    det.boxes = [(box, 0.95)]
    until_state(lander, feed, "waiting")
    det.boxes = [(box, 0.42)]
    fly(lander, feed, 3.0)
    assert lander.state == "waiting" and lander.track_status == "lost"


def test_tracking_restarts_a_track_after_a_run_of_rejected_boxes(spec):
    lander, det = tracker(spec, reacquire=False)
    feed = Feed()
    det.boxes = [(box_of(lander.spec, np.array([0.9, 3.8, 0.0])), 0.95)]
    fly(lander, feed, 1.0)  # a track 0.9 m from the pad (one that ran off, say)
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    det.boxes = [(box_of(lander.spec, pad), 0.95)]
    fly(lander, feed, 0.4)  # a few frames rejected, then the restart from the last
    assert lander.rejected == lander.params.restart_after
    assert lander.track_status == "tracking" and np.linalg.norm(lander.kf.position - pad) < 0.05
    # restart_after 0: the track is lost after lost_timeout instead, and a fresh one starts there.
    lander, det = tracker(spec, reacquire=False, restart_after=0)
    det.boxes = [(box_of(lander.spec, np.array([0.9, 3.8, 0.0])), 0.95)]
    fly(lander, feed, 1.0)
    det.boxes = [(box_of(lander.spec, pad), 0.95)]
    fly(lander, feed, 0.4)
    assert lander.rejected > lander.params.restart_after + 3
    assert np.linalg.norm(lander.kf.position - pad) > 0.5


@pytest.mark.slow
def test_tracking_takes_a_landed_drone_whose_box_reads_wide_as_down_by_its_down_point(spec):
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])

    def decides(gear: np.ndarray, **params: object) -> bool:
        lander, det = tracker(spec, reacquire=False, **params)
        wide = box_of(lander.spec, gear, width=0.39 * 1.5)  # 50 % too wide: the size cue reads it near
        det.boxes = [(wide, 0.95)]
        fly(lander, Feed(), 4.0)
        return lander.state == "moving"

    assert decides(pad)
    assert not decides(pad, down_sigmas=0.0)  # the fused estimate alone: short and up
    # Hovering still over the pad, 0.3 m up: its down point lies beyond the pad, so it keeps waiting.
    assert not decides(pad + np.array([0.0, 0.0, 0.3]))


def test_constant_velocity_kf_follows_a_moving_target():
    kf = ConstantVelocityKF(accel_std=0.5)
    R = np.eye(3) * 0.02**2
    kf.start(np.zeros(3), R)
    rng = np.random.default_rng(1)
    v = np.array([0.3, -0.2, 0.0])
    for k in range(1, 150):
        kf.predict(0.02)
        kf.update(v * 0.02 * k + rng.normal(0, 0.02, 3), R)
    assert np.allclose(kf.velocity, v, atol=0.05)
    assert np.allclose(kf.P, kf.P.T)


# ------------------------------------------------------------------------------------- building policies
def test_build_policy_builds_every_shipped_agent(world):
    expected = {
        "level1_tag_follower": (TagFollower, ()),
        "level2_paper_rule": (PaperLander, ()),
        "level2_paper_oracle": (PaperLander, (ORACLE_KEY,)),
        "level2_tracking": (TrackingLander, ()),
        "level2_no_avoidance": (NoAvoidanceLander, ()),
    }
    for name, (cls, privileged) in expected.items():
        policy = build_policy(load_agent(name), world, DT)
        assert type(policy) is cls and isinstance(policy, Policy)
        assert getattr(policy, "privileged_keys", ()) == privileged
    assert validate_params(PaperLanderParams, load_agent("level2_paper_rule")).sigma == 150.0


def test_build_policy_errors_name_the_file(world):
    agent = load_agent("level2_paper_rule")
    unknown = agent.model_copy(update={"policy": "x", "source": "a.yaml"})
    with pytest.raises(
        ValueError, match=r"^a\.yaml: policy: unknown policy 'x' \(known: learned_lander, no_avoidance, "
    ):
        build_policy(unknown, world, DT)
    wrong_role = agent.model_copy(update={"role": "level_1", "source": "b.yaml"})
    with pytest.raises(ValueError, match=r"^b\.yaml: role: policy 'paper_lander' flies level_2, not level_1"):
        build_policy(wrong_role, world, DT)
    bad = agent.model_copy(update={"params": {**agent.params, "sigma": -1}, "source": "c.yaml"})
    with pytest.raises(ValueError, match=r"^c\.yaml: params\.sigma: "):
        build_policy(bad, world, DT)


def test_detector_backend_param_picks_the_runtime(spec):
    import importlib.util

    import torch
    from pydantic import ValidationError

    before = torch.get_num_threads()
    try:
        forced = PaperLander(spec, PaperLanderParams(detector_backend="torch"))
        assert forced.detector_backend is None  # loaded on the first detection
        forced.watcher.load()
        assert forced.detector_backend == "torch"
        assert torch.get_num_threads() == 1  # a policy's forward runs on one core
    finally:
        torch.set_num_threads(before)
    auto = PaperLander(spec, PaperLanderParams())
    auto.watcher.load()
    has_ort = importlib.util.find_spec("onnxruntime") is not None
    assert auto.detector_backend == ("onnx" if has_ort else "torch")
    if has_ort:
        assert auto.watcher.detector.model.threads == 1
    injected, _ = paper(spec)
    assert injected.detector_backend is None  # a scripted detector does not say
    with pytest.raises(ValidationError, match="detector_backend"):
        PaperLanderParams(detector_backend="tensorrt")


@pytest.mark.slow
def test_policies_import_light():
    code = (
        "import sys, marl_land.policies, marl_land.policies.registry as s, marl_land.config as c;"
        "w = c.load_world('paper_lab');"
        "s.build_policy(c.load_agent('level2_paper_rule'), w, 1/48);"
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ----------------------------------------------------------------------------------------- integration
@pytest.fixture
def one_torch_thread():
    # On a 2-core machine busy with other work, torch's default 2 threads slow a 320-px forward ~25x.
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.slow
def test_paper_flight_waits_for_level1_then_lands_beside_it(world, one_torch_thread):
    from marl_land.envs.sensors import Sensors
    from marl_land.sim.world import World

    t0 = time.perf_counter()
    with World(world) as sim:
        level1 = TagFollower(tag_follower_spec(load_agent("level1_tag_follower"), world, sim.control_dt))
        level2 = build_policy(load_agent("level2_paper_rule"), world, sim.control_dt)
        assert isinstance(level2, PaperLander)
        sensors = {name: Sensors(sim, name) for name in ("level_1", "level_2")}
        states: list[tuple[float, str]] = []
        while sim.time < 40.0:
            actions = {"level_1": level1.act(sensors["level_1"].observe())}
            actions["level_2"] = level2.act(sensors["level_2"].observe())
            sim.step(actions)
            if not states or states[-1][1] != level2.state:
                states.append((round(sim.time, 2), level2.state))
            if level2.state == "landed" and level1.state == "landed":
                break
        landed = {e["drone"]: e for e in sim.events if e["type"] == "landed"}
        crashed = [e for e in sim.events if e["type"] in ("crash", "contact")]
    wall = time.perf_counter() - t0
    sequence = [s for _, s in states]
    error = {
        name: math.dist(landed[name]["position"][:2], site)
        for name, site in (
            ("level_1", world.site("level_1").position[:2]),
            ("level_2", world.site("level_2").position[:2]),
        )
        if name in landed
    }
    print(f"\nLevel II states (s): {states}; Level I landed at {landed.get('level_1', {}).get('time')}")
    print(f"decision: jump f = {level2.jump_f} px > sigma = {level2.sigma_px} px at {level2.decision_time} s")
    print(f"landing errors (m): {error}; wall {wall:.1f} s for {sim.time:.1f} s simulated")
    assert sequence == ["takeoff", "normal", "waiting", "moving", "landing", "landed"]
    # The jump exceeded sigma (with the shipped site check it may be confirmed a sample later).
    assert level2.jump_f is not None and level2.jump_f > level2.sigma_px
    assert level2.detector_backend in ("onnx", "torch")
    assert not crashed
    assert landed["level_1"]["on_target"] and landed["level_1"]["surface"] == "pad"
    assert landed["level_2"]["on_target"]
    assert error["level_1"] < 0.05 and error["level_2"] < 0.1
    # Level II lands after Level I, and it waited (hovered) for at least one sample interval.
    waited = dict((s, t) for t, s in states)
    assert landed["level_2"]["time"] > landed["level_1"]["time"]
    assert waited["moving"] - waited["waiting"] >= level2.params.dt - 1e-6


@pytest.mark.slow
def test_tracking_rule_waits_for_every_drone_above_it(spec):
    """K = 2 (a third drone in the queue): one track each; it moves only once both rest on their sites."""
    site2 = (spec.pad[0] + 0.75, spec.pad[1])
    lander, det = tracker(dataclasses.replace(spec, higher_sites=(spec.pad, site2)), rest_time=1.0)
    feed = Feed()
    on_pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    above_site2 = np.array([site2[0], site2[1], 0.8])
    on_site2 = np.array([site2[0], site2[1], 0.0])

    def fly(seconds: float, targets: list[np.ndarray]) -> None:
        for _ in range(round(seconds / DT)):
            det.boxes = [(box_of(lander.spec, t), 0.95 - 0.01 * k) for k, t in enumerate(targets)]
            lander.act(feed())

    fly(4.0, [on_pad, above_site2])  # the first drone down, the second still in the air above its site
    assert lander.state == "waiting"
    assert [t.status for t in lander.tracks] == ["done", "tracking"]
    assert lander.debug["tracks"] == ["done", "tracking"]
    fly(4.0, [on_pad, on_site2])  # now both are down
    assert lander.state == "moving"
    assert [t.status for t in lander.tracks] == ["done", "done"]


@pytest.mark.slow
def test_tracking_rule_waits_for_a_drone_above_it_that_it_never_saw_only_with_every_site(spec):
    site2 = (spec.pad[0] + 0.75, spec.pad[1])
    two = dataclasses.replace(spec, higher_sites=(spec.pad, site2))
    on_pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    for every_site, state in ((True, "waiting"), (False, "moving")):
        lander, det = tracker(two, rest_time=1.0, every_site=every_site)
        det.boxes = [(box_of(lander.spec, on_pad), 0.95)]  # the second drone is out of view throughout
        fly(lander, Feed(), 4.0)
        assert lander.state == state and lander.tracks[0].status == "done"


@pytest.mark.slow
def test_tracking_frees_a_second_track_of_a_drone_at_rest_for_one_not_yet_tracked(spec):
    site2 = (spec.pad[0] + 0.75, spec.pad[1])
    two = dataclasses.replace(spec, higher_sites=(spec.pad, site2))
    on_pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    lander, det = tracker(two, rest_time=1.0, reacquire=False)
    feed = Feed()
    # Two boxes of the one drone on the pad (a split detection): two tracks, both at rest there.
    det.boxes = [(box_of(lander.spec, on_pad), 0.95), (box_of(lander.spec, on_pad + [0.04, 0.0, 0.0]), 0.9)]
    fly(lander, feed, 0.5)
    assert [t.status for t in lander.tracks] == ["tracking", "tracking"]
    fly(lander, feed, 2.0)
    # One is done on the pad; the other, at rest there too, is freed instead of done (and starts again
    # from the second box).
    assert [t.status for t in lander.tracks].count("done") == 1 and lander.state == "waiting"
    # The second drone, now seen on its site, takes that slot; both sites done: it moves on.
    det.boxes = [(box_of(lander.spec, on_pad), 0.95), (box_of(lander.spec, np.array([*site2, 0.0])), 0.9)]
    fly(lander, feed, 4.0)
    assert {t.site for t in lander.tracks} == {0, 1} and lander.state == "moving"


@pytest.mark.slow
def test_tracking_restarts_a_track_lost_near_a_site_from_a_low_score_box_on_it(spec):
    pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    for rebirth, state in ((True, "moving"), (False, "waiting")):
        lander, det = tracker(spec, reacquire=False, rebirth_on_site=rebirth)
        feed = Feed()
        det.boxes = [(box_of(lander.spec, pad + np.array([0.3, 0.2, 0.3])), 0.95)]
        fly(lander, feed, 1.0)  # tracked 0.36 m from the pad, 0.3 m up
        det.boxes = []
        fly(lander, feed, 2.0)  # lost there
        assert lander.track_status == "lost" and lander.tracks[0].site == 0
        det.boxes = [(box_of(lander.spec, pad), 0.4)]  # now down on the pad, at a low score only
        fly(lander, feed, 4.0)
        assert lander.state == state


@pytest.mark.slow
def test_tracking_rule_with_one_drone_above_keeps_one_track(spec):
    """K = 1 (the paper lab): a second, far box opens no second track and does not disturb the first."""
    lander, det = tracker(spec, rest_time=1.0)
    feed = Feed()
    on_pad = np.array([spec.pad[0], spec.pad[1], 0.0])
    elsewhere = np.array([spec.pad[0] + 1.0, spec.pad[1] + 0.5, 0.8])
    for _ in range(round(3.0 / DT)):
        det.boxes = [(box_of(lander.spec, on_pad), 0.95), (box_of(lander.spec, elsewhere), 0.9)]
        lander.act(feed())
    assert len(lander.tracks) == 1 and lander.state == "moving"


# --------------------------------------------------------------------------------- detector classes
class ClassifyingScriptedDetector(ScriptedDetector):
    """A two-class fake: ``self.boxes`` rows are (box, confidence, class index)."""

    class_names = ("level_1", "tello")

    def detect_with_classes(self, image: np.ndarray) -> list[tuple[np.ndarray, float, int]]:
        self.calls += 1
        return [(np.asarray(b, dtype=np.float32), c, k) for b, c, k in self.boxes]


def test_boxes_keep_their_classes_in_confidence_order_and_a_fault_box_takes_the_default(spec):
    from marl_land.policies.lander import DEFAULT_CLASS, ClassifyingDetector

    det = ClassifyingScriptedDetector()
    assert isinstance(det, ClassifyingDetector) and not isinstance(ScriptedDetector(), ClassifyingDetector)
    det.boxes = [([100.0, 90.0, 20.0, 16.0], 0.7, 1), ([300.0, 120.0, 50.0, 30.0], 0.9, 0)]
    lander = PaperLander(spec, PaperLanderParams(), detector=det)
    lander.detect(Feed()(), new_frame=True)
    assert [c for _, c in lander.boxes] == [0.9, 0.7] and lander.watcher.classes == ["level_1", "tello"]

    class ExtraBox:  # a fault that adds a false box and keeps the real ones
        def boxes(self, t, boxes, image_size):
            return [*boxes, (np.array([10.0, 10.0, 8.0, 8.0], np.float32), 0.95)]

    lander.perception_faults = ExtraBox()
    lander.detect(Feed()(), new_frame=True)
    assert lander.watcher.classes == [DEFAULT_CLASS, "level_1", "tello"]
    # A one-class detector (a plain callable) names no class: every box is Level I's.
    plain = ScriptedDetector()
    plain.boxes = [([100.0, 90.0, 20.0, 16.0], 0.7)]
    one = PaperLander(spec, PaperLanderParams(), detector=plain)
    one.detect(Feed()(), new_frame=True)
    assert one.watcher.classes == [DEFAULT_CLASS]


def test_oracle_rows_take_the_class_of_their_drone(world):
    from marl_land.config import load_world

    three = load_world("three_drones")
    last = three.names[-1]
    spec = lander_spec(load_agent("level2_paper_oracle"), three, DT, drone=last)
    assert spec.higher_classes == ("level_1", "tello")
    assert lander_spec(load_agent("level2_paper_rule"), world, DT).higher_classes == ("level_1",)
    oracle = PaperLander(spec, PaperLanderParams(detector="oracle"))
    obs = Feed()()
    obs[ORACLE_KEY] = np.array([[120.0, 90.0, 50.0, 30.0, 0.0], [200.0, 100.0, 20.0, 12.0, 1.0]], np.float32)
    oracle.detect(obs, new_frame=True)
    assert oracle.watcher.classes == ["tello"]  # row 0 (Level I) out of view


def test_tracking_sizes_a_tello_box_with_the_tellos_width(spec):
    lander, det = tracker(spec)
    lander.act(Feed()())
    airborne = np.array([spec.pad[0], spec.pad[1], 1.0])
    tello_box = box_of(lander.spec, airborne, width=0.18)  # a Tello where Level I would be
    as_tello, _ = lander.measure(tello_box, bottom_cut=True, width=lander.width_of("tello"))
    as_level1, _ = lander.measure(tello_box, bottom_cut=True, width=lander.width_of("level_1"))
    assert np.linalg.norm(as_tello - airborne) < 0.05
    origin = lander.pose.T_world_camera[:3, 3]
    # Read with Level I's width, the same box puts the Tello 0.39 / 0.18 times as far away.
    ratio = np.linalg.norm(as_level1 - origin) / np.linalg.norm(as_tello - origin)
    assert ratio == pytest.approx(0.39 / 0.18, rel=1e-6)
    assert lander.width_of("no_such_class") == lander.params.level1_width


@pytest.mark.slow
def test_paper_lander_waiting_detects_only_at_its_samples_with_the_same_decision(spec):
    class FrameDetector(ScriptedDetector):
        """Level I's box from the frame itself (its index in pixel 0): steady, then a drop of 2 sigma."""

        def __call__(self, image: np.ndarray) -> list[tuple[np.ndarray, float]]:
            self.calls += 1
            k = int(image[0, 0, 0])
            y = 100.0 + 0.5 * k + (2.0 * 75.0 if k >= 150 else 0.0)  # lands at frame 150 (5 s)
            return [(np.array([200.0, y, 40.0, 24.0], np.float32), 0.9)]

    runs = []
    for every_frame in (False, True):
        det = FrameDetector()
        params = PaperLanderParams(dt=1.5, detect_between_samples=every_frame)
        lander = PaperLander(spec, params, detector=det)
        feed = Feed()
        detected_at, calls_waiting = [], 0
        for _ in range(round(8.0 / DT)):
            stamp = math.floor(feed.tick * DT / CAMERA_PERIOD + 1e-9)
            feed.image = np.full((360, 480, 3), stamp % 256, np.uint8)
            before = det.calls
            lander.act(feed())
            if lander.state == "waiting" and det.calls > before:
                calls_waiting += 1
                detected_at.append(lander.tick - 1)
            assert lander.report.detected == (det.calls > before)
        runs.append((lander.decision_time, lander.jump_f, calls_waiting, detected_at))
    (t_skip, f_skip, n_skip, at), (t_all, f_all, n_all, _) = runs
    assert t_skip is not None and t_skip == t_all and f_skip == f_all  # the same decision, the same jump
    assert n_all > 4 * n_skip  # a frame in 1.5 s of waiting is detected, not 45
    assert all(b - a == round(1.5 / DT) for a, b in zip(at, at[1:], strict=False))


def test_a_drone_that_waits_for_a_tello_loads_the_two_class_network():
    from marl_land.config import load_world
    from marl_land.detection.detector import SHIPPED_DRONES_WEIGHTS, SHIPPED_WEIGHTS, shipped_weights

    assert shipped_weights(()).name == Path(SHIPPED_WEIGHTS).name
    assert shipped_weights(("level_1",)).name == Path(SHIPPED_WEIGHTS).name
    assert shipped_weights(("level_1", "tello")).name == Path(SHIPPED_DRONES_WEIGHTS).name
    three = load_world("three_drones")
    agent = load_agent("level2_paper_rule")
    second = build_policy(agent, three, DT, "level_2")  # waits for Level I only: the paper's network
    third = build_policy(agent, three, DT, "level_3")  # waits for a Tello too
    assert second.watcher.load().class_names == ("level_1",)
    assert third.watcher.load().class_names == ("level_1", "tello")
