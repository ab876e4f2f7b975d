"""The paper's Level II rule (``marl_land.policies.paper_lander``): the wait, the jump of the box centre,
the command hold, the samples; and one integration flight of both drones with the real detector.

Unit tests feed synthetic observations (blank images, scripted IMU and height) and a scripted detector."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from marl_land.config import load_agent
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.registry import build_policy, tag_follower_spec
from marl_land.policies.tag_follower import TagFollower
from tests.policies.scripted import (
    CAMERA_PERIOD,
    DT,
    Feed,
    ScriptedDetector,
    fly,
    paper,
    until_state,
)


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
