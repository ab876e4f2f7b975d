"""Level II under sensor and perception faults: camera health, height validity, no landing beside an unseen
pad, the paper rule's nearest-box association and site check, and the runner's perception-fault seam.

Fast unit tests on synthetic observations (no rendering): a textured random image stands for a healthy
camera (a black one for a blackout), a scripted detector returns the boxes, a stub localiser the fixes.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marl_land.config import load_agent, load_world
from marl_land.geometry import pose, rpy_to_matrix, wrap_angle
from marl_land.perception.pnp import NO_FIX, PoseFix
from marl_land.policies.flight import RANGE_MAX
from marl_land.policies.lander import RECOVER_TIME, STALE_TIME, LanderSpec
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.registry import lander_spec
from marl_land.policies.tracking_lander import TrackingLander, TrackingLanderParams

DT = 1.0 / 48.0
CAMERA_PERIOD = 1.0 / 30.0
HOVER = (0.6, 1.5, 0.7)  # Level II hovering at its start, facing the board (+y)
ZEROS = np.zeros(4, np.float32)


@pytest.fixture(scope="module")
def spec() -> LanderSpec:
    # No distortion: the synthetic boxes are ideal pinhole projections from HOVER.
    base = lander_spec(load_agent("level2_paper_rule"), load_world("paper_lab"), DT)
    return dataclasses.replace(base, home=HOVER, dist=np.zeros(5))


def texture(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (360, 480, 3), dtype=np.uint8)


class Detector:
    """Returns ``self.boxes`` ([(box, confidence)]) and counts its calls."""

    def __init__(self) -> None:
        self.boxes: list[tuple[np.ndarray, float]] = []
        self.calls = 0

    def __call__(self, image: np.ndarray) -> list[tuple[np.ndarray, float]]:
        self.calls += 1
        return [(np.asarray(b, dtype=np.float32), c) for b, c in self.boxes]


class Localizer:
    """Stands for the PnP localiser: an ok fix at ``position`` on every call, counted."""

    def __init__(self, position=HOVER) -> None:
        self.position = np.asarray(position, dtype=float)
        self.calls = 0

    def locate(self, tags, prior=None) -> PoseFix:
        self.calls += 1
        T = pose(rpy_to_matrix([0.0, 0.0, math.pi / 2]), self.position)
        return dataclasses.replace(
            NO_FIX,
            ok=True,
            position=self.position,
            rotation=T[:3, :3],
            rpy=np.array([0.0, 0.0, math.pi / 2]),
            yaw=math.pi / 2,
            T_world_camera=T,
            reason="",
        )


class Feed:
    """Synthetic observations at the control rate, a new frame every camera period. ``image`` is the
    frame delivered (set it per tick: a changing texture is a healthy moving camera)."""

    def __init__(self, height: float = HOVER[2]) -> None:
        self.tick = 0
        self.height = height
        self.velocity_body = np.zeros(3)
        self.yaw_error = 0.0  # the IMU's heading minus the true one (pi / 2, facing the board), rad
        self.image = texture()

    def __call__(self) -> dict[str, np.ndarray]:
        t = self.tick * DT
        stamp = math.floor(t / CAMERA_PERIOD + 1e-9) * CAMERA_PERIOD
        self.tick += 1
        imu = np.array(
            [*self.velocity_body, 0.0, 0.0, math.pi / 2 + self.yaw_error, 0.0, 0.0, 0.0], np.float32
        )
        return {
            "image": self.image.copy(),
            "image_stamp": np.array([stamp], np.float32),
            "imu": imu,
            "height": np.array([self.height], np.float32),
        }


def paper(spec: LanderSpec, **params: object) -> tuple[PaperLander, Detector]:
    det = Detector()
    return PaperLander(spec, PaperLanderParams(**params), detector=det), det


def fly(lander, feed: Feed, seconds: float, moving_texture: bool = False) -> list[np.ndarray]:
    """Act for ``seconds``; with ``moving_texture`` each new frame differs (a camera that moves)."""
    actions = []
    for _ in range(round(seconds / DT)):
        if moving_texture:
            feed.image = np.roll(feed.image, 1, axis=1)
        actions.append(lander.act(feed()))
    return actions


def box_of(spec: LanderSpec, gear: np.ndarray, width: float = 0.39) -> np.ndarray:
    """The ideal box of Level I seen from HOVER: its bottom centre is the image of ``gear`` (world, m)."""
    T_cw = np.linalg.inv(pose(rpy_to_matrix([0.0, 0.0, math.pi / 2]), HOVER) @ spec.T_body_camera)
    pc = T_cw[:3, :3] @ np.asarray(gear, dtype=float) + T_cw[:3, 3]
    u, v, _ = spec.K @ (pc / pc[2])
    w = float(spec.K[0, 0]) * width / float(np.linalg.norm(pc))
    return np.array([u, v - w / 4, w, w / 2])


def pad_point(spec: LanderSpec, z: float = 0.0) -> np.ndarray:
    return np.array([spec.pad[0], spec.pad[1], z])


# ------------------------------------------------------------------------------------ camera health
@pytest.mark.slow
def test_blank_frame_in_normal_flight_hovers_with_no_fix_and_no_detections(spec):
    lander, det = paper(spec, camera_check=True)
    lander.pose.localizer = loc = Localizer()
    feed = Feed()
    actions = fly(lander, feed, 0.5, moving_texture=True)
    assert lander.state == "normal" and actions[-1][1] > 0.1 and lander.camera.ok
    fixes, calls = loc.calls, det.calls
    assert fixes > 0 and calls > 0
    feed.image = np.zeros_like(feed.image)  # camera blackout
    det.boxes = [((240.0, 150.0, 40.0, 20.0), 0.9)]  # what a detector would say: never asked
    blind = fly(lander, feed, 1.0)
    assert lander.debug["camera_fault"] == "blank" and not lander.report.camera_ok
    assert lander.state == "normal"  # no detections from a blank frame: no wait either
    assert all(np.array_equal(a, ZEROS) for a in blind[2:])  # hovers (from the first black frame)
    assert loc.calls == fixes and det.calls == calls  # no fix, no detector run
    det.boxes = []
    feed.image = texture(1)  # the camera back
    again = fly(lander, feed, 0.2, moving_texture=True)
    assert lander.camera.ok and lander.state == "normal" and again[-1][1] > 0.1  # cruising again


@pytest.mark.slow
def test_frozen_frame_while_moving_is_stale_until_a_frame_differs(spec):
    lander, det = paper(spec, camera_check=True)
    lander.pose.localizer = loc = Localizer()
    feed = Feed()
    feed.velocity_body = np.array([0.3, 0.0, 0.0])  # flying forward at 0.3 m/s
    fly(lander, feed, 0.5, moving_texture=True)
    assert lander.state == "normal" and lander.camera.ok
    fixes = loc.calls
    frozen = fly(lander, feed, STALE_TIME + 0.3)  # the decoder repeats its last picture while it cruises
    assert lander.debug["camera_fault"] == "stale" and not lander.camera.ok
    fixes_frozen = loc.calls  # fixes only until the picture counted as stale ...
    assert fixes_frozen <= fixes + round(STALE_TIME / DT) + 1
    assert all(np.array_equal(a, ZEROS) for a in frozen[-5:])  # ... and then it hovers
    feed.velocity_body = np.zeros(3)  # now still: the identical frames stay stale (latched)
    fly(lander, feed, 3.0)
    assert lander.debug["camera_fault"] == "stale" and loc.calls == fixes_frozen
    feed.image = texture(2)  # a frame that differs: usable again
    fly(lander, feed, 0.1)
    assert lander.camera.ok and loc.calls > fixes_frozen


@pytest.mark.slow
def test_identical_frames_while_still_are_not_stale_and_the_tracking_rule_measures_them(spec):
    det = Detector()
    lander = TrackingLander(spec, TrackingLanderParams(camera_check=True, rest_time=1.0), detector=det)
    feed = Feed()  # hovering, a static scene: every frame is pixel-identical (no pixel noise)
    det.boxes = [(box_of(spec, pad_point(spec)), 0.95)]  # Level I resting on its pad
    fly(lander, feed, 4.0)
    assert lander.camera.ok and lander.debug["camera_fault"] is None
    assert lander.state == "moving"  # it measured every frame and decided


@pytest.mark.slow
def test_an_imu_velocity_bias_does_not_make_a_commanded_hover_stale(spec):
    """A biased IMU says 0.15 m/s while the firmware holds the hover: identical frames are still usable."""
    lander, det = paper(spec, camera_check=True, dt=0.5)
    feed = Feed()
    feed.velocity_body = np.array([0.15, 0.0, 0.0])  # the bias: the drone comes to rest, then is still
    det.boxes = [((240.0, 100.0, 40.0, 20.0), 0.9)]
    fly(lander, feed, 2.2, moving_texture=True)  # Level I seen; stopping: the view changes
    assert lander.state == "waiting" and lander.camera.ok
    fly(lander, feed, 2.0)  # at rest: identical frames, the IMU still says 0.15 m/s
    assert lander.state == "waiting" and lander.camera.ok
    det.boxes = [((240.0, 300.0, 40.0, 20.0), 0.9)]  # Level I's touch-down jump
    feed.image = texture(3)
    fly(lander, feed, 1.0)
    assert lander.state == "moving"  # the jump was seen: the hover's frames were measured


@pytest.mark.parametrize("gain", [0.1, 0.0])
def test_the_fixes_correct_a_drifted_imu_heading_so_the_landed_level1_is_on_its_pad(spec, gain):
    """The IMU's yaw drifts 0.3 rad (its gyro bias integrated; ``compare_stress`` seed 9002: 0.31 rad after
    65 s). Each PnP fix pulls the heading back (``heading_fix_gain``), so a box's rays are the true ones
    and the tracking rule finds the landed Level I on its pad and moves on; with the correction off it
    measures Level I off its pad and keeps waiting."""
    det = Detector()
    params = TrackingLanderParams(rest_time=1.0, heading_fix_gain=gain)
    lander = TrackingLander(spec, params, detector=det)
    lander.pose.localizer = Localizer()
    feed = Feed()
    fly(lander, feed, 1.0, moving_texture=True)  # fixes with a true IMU heading first
    feed.yaw_error = 0.3
    det.boxes = [(box_of(spec, pad_point(spec)), 0.95)]  # Level I resting on its pad
    fly(lander, feed, 4.0, moving_texture=True)
    off_pad = math.dist(lander.kf.position[:2], spec.pad)
    if gain > 0.0:
        assert abs(wrap_angle(lander.pose.yaw - math.pi / 2)) < 1e-3
        assert off_pad < 0.05 and lander.state == "moving"
    else:
        assert lander.pose.yaw == pytest.approx(math.pi / 2 + 0.3, abs=1e-6)  # the IMU's, as it drifted
        assert off_pad > params.pad_radius and lander.state == "waiting"


def test_camera_check_off_keeps_measuring_blank_frames(spec):
    lander, det = paper(spec)  # the library default: no camera check (the paper)
    feed = Feed()
    feed.image = np.zeros_like(feed.image)
    det.boxes = [((240.0, 150.0, 40.0, 20.0), 0.9)]
    fly(lander, feed, 0.3)
    assert lander.camera.ok and lander.state == "waiting"


# ---------------------------------------------------------------------------------- height validity
@pytest.mark.slow
def test_tof_dropout_during_take_off_keeps_climbing_on_the_estimate(spec):
    lander, _ = paper(spec, takeoff_delay=0.0, cruise_height=0.7)
    feed = Feed(height=0.3)
    feed.velocity_body = np.array([0.0, 0.0, 0.5])  # climbing at 0.5 m/s
    fly(lander, feed, 0.2)
    assert lander.state == "takeoff" and lander.pose.height == pytest.approx(0.3, abs=1e-6)
    feed.height = RANGE_MAX  # no return
    climb = fly(lander, feed, 0.4)
    assert all(a[2] > 0.0 for a in climb)  # never descends (10 m read as a height would)
    assert not lander.pose.height_ok and not lander.debug["height_ok"]
    assert lander.pose.height == pytest.approx(0.3 + 0.5 * 0.4, abs=0.02)  # continued with the IMU's vz
    assert lander.pose.position[2] == pytest.approx(lander.pose.height, abs=1e-9)
    feed.height, feed.velocity_body = 0.5, np.zeros(3)  # a valid reading again: taken as is
    lander.act(feed())
    assert lander.pose.height_ok and lander.pose.height == pytest.approx(0.5, abs=1e-6)
    feed.height = float("nan")
    lander.act(feed())
    assert not lander.pose.height_ok and lander.pose.height == pytest.approx(0.5, abs=1e-6)


# ---------------------------------------------------------------------------- no unseen-pad landing
def _at_zone(lander: PaperLander, feed: Feed) -> np.ndarray:
    """Put the estimate on the zone in normal flight; the action once the arrival is checked."""
    fly(lander, feed, 0.2)
    assert lander.state == "normal"
    lander.pose.position[:2] = lander.spec.zone
    lander.pilot.release_hold()
    return lander.act(feed())


@pytest.mark.slow
def test_zone_reached_without_a_sighting_goes_to_the_vantage_point_and_looks(spec):
    lander, det = paper(spec)
    feed = Feed()
    action = _at_zone(lander, feed)
    assert lander.state == "looking" and lander.vantage == HOVER[:2]
    assert action[1] < -0.1 and action[2] == 0.0  # back towards the take-off point (-y), no descent
    lander.pose.position[:2] = HOVER[:2]  # at the vantage point: hovering, looking
    lander.pilot.release_hold()
    actions = fly(lander, feed, 5.0)
    assert lander.state == "looking" and all(np.array_equal(a, ZEROS) for a in actions)
    assert lander.debug["state"] == "looking" and lander.report.state == "looking"
    det.boxes = [((240.0, 150.0, 40.0, 20.0), 0.9)]  # Level I comes into view: the rule as usual
    fly(lander, feed, 0.1)
    assert lander.state == "waiting"


def test_require_sighting_false_lands_at_the_zone_as_the_paper(spec):
    lander, _ = paper(spec, require_sighting=False)
    action = _at_zone(lander, Feed())
    assert lander.state == "landing" and action[2] < 0.0


def test_the_tracking_rule_looks_too(spec):
    det = Detector()
    lander = TrackingLander(spec, TrackingLanderParams(), detector=det)
    action = _at_zone(lander, Feed())
    assert lander.state == "looking" and action[1] < -0.1


def test_a_blind_drone_in_looking_hovers(spec):
    lander, _ = paper(spec, camera_check=True)
    feed = Feed()
    _at_zone(lander, feed)
    assert lander.state == "looking"
    feed.image = np.zeros_like(feed.image)
    actions = fly(lander, feed, 0.5)
    assert all(np.array_equal(a, ZEROS) for a in actions[2:])


# ------------------------------------------------------------------------- the paper rule's evidence
def _waiting_on(lander: PaperLander, det: Detector, feed: Feed, box: np.ndarray) -> None:
    det.boxes = [(box, 0.9)]
    fly(lander, feed, 0.1)
    assert lander.state == "waiting"


@pytest.mark.slow
def test_a_false_positive_far_from_level1_fakes_no_jump(spec):
    lander, det = paper(spec, dt=0.5)
    feed = Feed()
    level1 = box_of(spec, pad_point(spec, 0.8))  # Level I above its pad
    _waiting_on(lander, det, feed, level1)
    far = np.array([60.0, 300.0, 50.0, 30.0])
    assert math.dist(far[:2], level1[:2]) > 2 * lander.sigma_px
    det.boxes = [(far, 0.95), (level1, 0.9)]  # a more confident false positive appears; Level I stays
    fly(lander, feed, 3.0)
    assert lander.state == "waiting" and lander.f == pytest.approx(0.0, abs=1e-6)


@pytest.mark.slow
def test_a_jump_to_a_box_on_no_site_is_pending_then_done_on_the_pad(spec):
    lander, det = paper(spec, dt=0.5, site_check=True)
    feed = Feed()
    _waiting_on(lander, det, feed, box_of(spec, pad_point(spec, 0.8)))
    elsewhere = box_of(spec, np.array([1.6, 2.6, 0.0]))  # on the ground 1.7 m from the pad
    det.boxes = [(elsewhere, 0.9)]
    fly(lander, feed, 2.0)
    assert lander.f is not None  # the first jump exceeded sigma ...
    assert lander.state == "waiting" and lander.debug["tracks_pending"] == 1  # ... but no decision
    assert lander.site_distance == pytest.approx(math.dist((1.6, 2.6), spec.pad), abs=0.05)
    det.boxes = [(box_of(spec, pad_point(spec)), 0.9)]  # the pending track's box moves onto the pad
    fly(lander, feed, 0.6)
    assert lander.state == "moving" and lander.site_distance < 0.05


@pytest.mark.slow
def test_a_jump_onto_the_pad_decides_at_that_sample(spec):
    lander, det = paper(spec, dt=0.5, site_check=True)
    feed = Feed()
    _waiting_on(lander, det, feed, box_of(spec, pad_point(spec, 0.8)))
    fly(lander, feed, 1.0)
    start = lander.tick
    det.boxes = [(box_of(spec, pad_point(spec)), 0.9)]  # Level I's touch-down
    fly(lander, feed, 0.6)
    assert lander.state == "moving" and lander.f > lander.sigma_px
    assert lander.decision_time <= (start + round(0.5 / DT)) * DT + 1e-9  # the first sample after


@pytest.mark.slow
def test_a_jump_caught_mid_drop_is_confirmed_at_the_next_sample(spec):
    """Level I's gear 0.15 m above its pad at the jump sample: its box lies beyond the pad, pending."""
    lander, det = paper(spec, dt=0.5, site_check=True)
    feed = Feed()
    _waiting_on(lander, det, feed, box_of(spec, pad_point(spec, 0.8)))
    det.boxes = [(box_of(spec, pad_point(spec, 0.15)), 0.9)]
    fly(lander, feed, 0.6)
    assert lander.state == "waiting" and lander.debug["tracks_pending"] == 1
    assert lander.site_distance > lander.params.site_radius
    det.boxes = [(box_of(spec, pad_point(spec)), 0.9)]  # down
    fly(lander, feed, 0.6)
    assert lander.state == "moving"


@pytest.mark.slow
def test_site_check_false_decides_on_any_jump_as_the_paper(spec):
    lander, det = paper(spec, dt=0.5, site_check=False)
    feed = Feed()
    _waiting_on(lander, det, feed, box_of(spec, pad_point(spec, 0.8)))
    det.boxes = [(box_of(spec, np.array([1.6, 2.6, 0.0])), 0.9)]
    fly(lander, feed, 1.0)
    assert lander.state == "moving"


def test_a_blank_frame_gives_the_paper_sample_no_box(spec):
    lander, det = paper(spec, dt=0.5, camera_check=True)
    feed = Feed()
    det.boxes = [(box_of(spec, pad_point(spec, 0.8)), 0.9)]
    fly(lander, feed, 0.2)
    assert lander.state == "waiting"
    feed.image = np.zeros_like(feed.image)
    det.boxes = [(box_of(spec, pad_point(spec)), 0.9)]
    actions = fly(lander, feed, 2.0)
    assert lander.state == "waiting" and lander.centre is None  # no box: no f(t), keeps waiting
    assert all(np.array_equal(a, ZEROS) for a in actions)


# --------------------------------------------------------------------------------------------- seam
class Faults:
    """A perception-fault object as the runner sets it: records its calls, adds a box, drops the fix."""

    def __init__(self) -> None:
        self.box_calls: list[tuple[float, int, tuple[int, int]]] = []
        self.fix_calls: list[tuple[float, bool]] = []
        self.drop_fix = True

    def boxes(self, t, boxes, image_size):
        self.box_calls.append((t, len(boxes), image_size))
        return [*boxes, (np.array([400.0, 60.0, 30.0, 20.0], np.float32), 0.97)]

    def fix(self, t, fix):
        self.fix_calls.append((t, fix.ok))
        return NO_FIX if self.drop_fix else fix


@pytest.mark.slow
def test_the_perception_fault_seam_is_applied_and_kept_across_reset(spec):
    lander, det = paper(spec)
    lander.pose.localizer = loc = Localizer(position=(0.5, 1.4, 0.7))
    faults = lander.perception_faults = Faults()
    lander.reset()
    assert lander.perception_faults is faults
    feed = Feed()
    det.boxes = [((240.0, 150.0, 40.0, 20.0), 0.9)]
    fly(lander, feed, 0.2)
    assert faults.fix_calls and all(ok for _, ok in faults.fix_calls) and loc.calls == len(faults.fix_calls)
    assert lander.pose.fixes == 0  # every fix dropped by the fault
    t, n, size = faults.box_calls[0]
    assert n == 1 and size == spec.image_size
    assert t == pytest.approx(2 * DT)  # the policy's own time: its first new frame in normal flight
    confidences = [c for _, c in lander.boxes]
    assert confidences == sorted(confidences, reverse=True) and confidences[0] == pytest.approx(0.97)
    faults.drop_fix = False
    fly(lander, feed, 0.1)
    assert lander.pose.fixes > 0
    # The oracle path too: the true box, then the fault's extra one, most confident first.
    oracle, _ = paper(spec, detector="oracle")
    oracle.perception_faults = Faults()
    feed = Feed()
    for _ in range(3):
        obs = feed()
        obs["oracle_bbox"] = np.array([200.0, 100.0, 40.0, 20.0, 1.0], np.float32)
        oracle.act(obs)
    assert oracle.perception_faults.box_calls
    assert [c for _, c in oracle.boxes] == [1.0, pytest.approx(0.97)]


# ----------------------------------------------------------------------------------------- lost fixes
class LostLocalizer(Localizer):
    """Fixes while ``ok``, none otherwise."""

    ok = True

    def locate(self, tags, prior=None) -> PoseFix:
        fix = super().locate(tags, prior)
        return fix if self.ok else NO_FIX


@pytest.mark.slow
def test_without_a_fix_for_fix_timeout_the_cruise_stops_and_hovers_until_one_returns(spec):
    lander, _ = paper(spec, fix_timeout=1.0)
    lander.pose.localizer = loc = LostLocalizer()
    feed = Feed()
    feed.velocity_body = np.array([-0.12, 0.0, 0.0])  # a biased IMU: it reads a backward drift
    cruising = fly(lander, feed, 0.5, moving_texture=True)
    assert lander.state == "normal" and cruising[-1][1] > 0.1
    loc.ok = False
    lost = fly(lander, feed, 2.0, moving_texture=True)
    assert any(a[1] > 0.1 for a in lost[: round(0.9 / DT)])  # dead reckoning, within the timeout ...
    assert all(a[1] < -0.05 for a in lost[round(1.1 / DT) :])  # ... then it backs away from the board ...
    hover = fly(lander, feed, RECOVER_TIME, moving_texture=True)
    assert all(np.array_equal(a, ZEROS) for a in hover[round(3.2 / DT) :])  # ... then hovers
    loc.ok = True
    back = fly(lander, feed, 0.3, moving_texture=True)
    assert back[-1][1] > 0.1  # a fix again: cruising
    lander2, _ = paper(spec)  # the default (the paper's): dead-reckon for as long as it takes
    lander2.pose.localizer = loc2 = LostLocalizer()
    fly(lander2, feed, 0.5, moving_texture=True)
    loc2.ok = False
    assert fly(lander2, feed, 2.0, moving_texture=True)[-1][1] > 0.1
