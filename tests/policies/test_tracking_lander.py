"""The tracking rule (``marl_land.policies.tracking_lander``): back-projection, the Kalman track, gating,
lost tracks and their follow-up, several drones to wait for.

Unit tests feed synthetic observations and a scripted detector returning ideal boxes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marl_land.policies.tracking_lander import TrackingLander
from tests.policies.scripted import (
    DT,
    HOVER,
    Feed,
    box_of,
    cut_by_border,
    fly,
    tracker,
    until_state,
)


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
