"""The emulated training env's perception: truth-based lander parts and the error model they draw from.

TRAINING ONLY, PRIVILEGED by construction. The learned lander
(:class:`~marl_land.policies.learned.LearnedLander`) is assembled (:func:`emulated_lander`) with these parts
in place of its perception: :class:`TruthPose` (a PnP fix is the TRUE position plus an error),
:class:`TruthWatcher` (the detections are Level I's TRUE box in the delivered frame, ``projected_box`` of its
collision bounds delayed by the scenario's image latency like the frame, passed through the detector error
model) and :class:`NoPicture` (no picture to judge). Both error models are :class:`PerceptionErrors`, fitted
to the rendered pipeline as :data:`FIT` (the records and figures: the PPO model card, "The emulator's
perception error models"); the parts read the simulation through :class:`Truth`, which
:mod:`marl_land.baseline.emulated` updates every control period.

Frames: world ENU (z up), metres, seconds, radians; boxes ``[x, y, w, h]`` centre form, pixels (the rendered
480x360 front image).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from marl_land.config import (
    WorldSpec,
)
from marl_land.detection.boxes import box_iou, touches_border
from marl_land.geometry import image_box, pose, tag_edges_in_view
from marl_land.perception.pnp import PoseFix
from marl_land.policies.camera_health import CameraHealth
from marl_land.policies.drone_watcher import DroneWatcher
from marl_land.policies.lander import Detection, LanderSpec, Parts
from marl_land.policies.learned import LearnedLander, LearnedLanderParams, PolicyFn
from marl_land.policies.pose_estimator import PoseEstimator

__all__ = [
    "FIT",
    "PAD_CLEAR_IOU",
    "PAD_FP_MIN_PX",
    "PAD_HIT_IOU",
    "NoPicture",
    "PerceptionErrors",
    "Truth",
    "TruthPose",
    "TruthWatcher",
    "emulated_lander",
    "pad_top_corners",
]

PAD_CLEAR_IOU = 0.1
"""Level I's true box overlaps its pad's box less than this: the pad is empty (a pad false positive is
possible). Level I on or low over its pad overlaps it more."""
PAD_FP_MIN_PX = 40.0
"""The pad gives false positives when its box is at least this high, px (a close, low view: see
``fp_rate_pad``'s fit)."""
PAD_HIT_IOU = 0.3
"""A kept box on the pad: IoU with the pad's box at least this (the fit's rule; a pad false positive covers
the tag and part of its square, not always the whole tile)."""


@dataclass(frozen=True)
class PerceptionErrors:
    """Error model of Level II's perception (pixels at the rendered 480x360, metres, probabilities per frame).

    Attributes:
        fix_min_edge_px: a board tag is detectable when wholly in view (true camera pose) with a shortest
            image edge of this many pixels or more (:func:`~marl_land.geometry.tag_edges_in_view`).
        fix_rate_visible: probability that a new frame gives a PnP fix when at least the lander's
            ``min_tags`` tags are detectable.
        fix_rate_hidden: the same when fewer are (the board out of view, too small or cut by the border).
        fix_bias_mean: mean x, y error of a fix over all episodes, m (the calibration's systematic error).
        fix_bias_std: std of a per-episode constant x, y offset of every fix around that mean, m.
        fix_noise_std: std of each fix's x, y error around that offset, m.
        fix_noise_z_std: std of each fix's z error, m (only the on-ground height offset uses it).
        fix_yaw_noise_std: std of each fix's heading error, rad (the lander corrects its IMU's drifting
            yaw with it: ``heading_fix_gain``).
        miss_rate: probability that Level I in view, wholly inside the image, gives no kept box (IoU >= 0.5).
        miss_rate_edge: the same when its box touches the image border (Level I partly out of view, e.g.
            landed on the pad at the bottom of the image).
        miss_rate_small: the same when its true box is under ``small_box_px`` high.
        small_box_px: see ``miss_rate_small``.
        centre_bias: mean of the kept box's centre minus the true centre, ``(x, y)`` px.
        centre_std: std of that error, ``(x, y)`` px.
        size_bias: mean relative error of the width and height, ``(w, h)``.
        size_std: std of the relative width and height errors.
        conf_mean: mean confidence of a hit; conf_std its std (clipped to (conf_threshold, 1)).
        fp_rate: false-positive boxes per frame with Level I in view (Poisson mean), placed within one box
            size of Level I's box (poorly localised detections).
        fp_rate_out_of_view: the same with Level I out of view, placed anywhere in the image.
        fp_rate_link: ``fp_rate`` when Level II's frames come through the video link (the documented
            sensors): its error concealment after lost frames smears pictures into shapes the detector takes
            for Level I.
        fp_rate_out_of_view_link: ``fp_rate_out_of_view`` with the video link (false positives elsewhere than
            on the pad).
        fp_rate_pad: false-positive boxes per frame ON LEVEL I'S EMPTY PAD (Poisson mean) while the pad is
            in view close (its projected box at least :data:`PAD_FP_MIN_PX` high) and Level I's true box is
            not on it, when Level II's frames come through the video link (the documented sensors): the
            detector takes the pad's tag on
            its white square, smeared by the link's error concealment, for Level I. Placed on the pad's
            projected box with a hit's errors. Without the link none are added (``fp_rate_out_of_view``'s fit,
            on flights without it, counts the pad's).
        fp_height_px: median height of a false positive, px (width the same).
        fp_conf: mean confidence of a false positive.
        truth_centre_offset: the emulator's true box (``projected_box``: the collision bounds' corners) minus
            the mask box the detector errors were measured against, centre ``(x, y)`` px.
        truth_size_ratio: ``projected_box`` over the mask box, ``(w, h)``.
    """

    fix_min_edge_px: float
    fix_rate_visible: float
    fix_rate_hidden: float
    fix_bias_mean: tuple[float, float]
    fix_bias_std: float
    fix_noise_std: float
    fix_noise_z_std: float
    fix_yaw_noise_std: float
    miss_rate: float
    miss_rate_edge: float
    miss_rate_small: float
    small_box_px: float
    centre_bias: tuple[float, float]
    centre_std: tuple[float, float]
    size_bias: tuple[float, float]
    size_std: tuple[float, float]
    conf_mean: float
    conf_std: float
    fp_rate: float
    fp_rate_out_of_view: float
    fp_rate_link: float
    fp_rate_out_of_view_link: float
    fp_rate_pad: float
    fp_height_px: float
    fp_conf: float
    truth_centre_offset: tuple[float, float]
    truth_size_ratio: tuple[float, float]


FIT = PerceptionErrors(
    fix_min_edge_px=11.0,
    fix_rate_visible=0.9985,
    fix_rate_hidden=0.0008,
    fix_bias_mean=(0.0017, -0.0076),
    fix_bias_std=0.0024,
    fix_noise_std=0.0097,
    fix_noise_z_std=0.0161,
    fix_yaw_noise_std=0.0013,
    miss_rate=0.0,
    miss_rate_edge=0.0295,
    miss_rate_small=0.868,
    small_box_px=20.0,
    centre_bias=(1.06, -1.48),
    centre_std=(2.69, 1.92),
    size_bias=(-0.047, -0.016),
    size_std=(0.061, 0.136),
    conf_mean=0.994,
    conf_std=0.035,
    fp_rate=0.0038,
    fp_rate_out_of_view=0.0017,
    fp_rate_link=0.0072,
    fp_rate_out_of_view_link=0.0221,
    fp_rate_pad=0.0385,
    fp_height_px=23.8,
    fp_conf=0.692,
    truth_centre_offset=(2.39, 3.27),
    truth_size_ratio=(1.107, 1.23),
)
"""The error model fitted to the real pipeline (the PPO model card, "The emulator's perception error
models")."""


class Truth:
    """What the emulated perception reads of the simulation (PRIVILEGED), and its error model: the env sets
    :attr:`position` (Level II's true body position, world frame, m), :attr:`rotation` (its true attitude,
    world <- body) and :attr:`box` (Level I's true box in the delivered frame, ``[x, y, w, h]`` px, or None)
    before each observation, :attr:`pad_corners` and :attr:`video_link` per episode.

    :param spec: Level II's static spec (intrinsics, mount, tag map, image size).
    :param errors: the error model.
    :param rng: the random generator of the errors (the env reseeds it each episode).
    """

    def __init__(self, spec: LanderSpec, errors: PerceptionErrors, rng: np.random.Generator) -> None:
        self.spec = spec
        self.errors = errors
        self.rng = rng
        self.position = np.zeros(3)
        self.rotation = np.eye(3)
        self.box: tuple[float, float, float, float] | None = None
        self.pad_corners: np.ndarray | None = None
        """Level I's pad top's corners, (4, 3) world frame, m, set by the env (None: no pad positives)."""
        self.video_link = False
        """Whether Level II's frames come through the video link this episode (set by the env)."""
        self.bias = np.zeros(2)

    def new_episode(self) -> None:
        """Draw this episode's PnP bias (x, y, m)."""
        e = self.errors
        self.bias = np.asarray(e.fix_bias_mean) + self.rng.normal(0.0, e.fix_bias_std, 2)

    def tags_detectable(self) -> int:
        """The board tags the true camera pose sees wholly, at ``fix_min_edge_px`` or more."""
        T = pose(self.rotation, self.position) @ self.spec.T_body_camera
        edges = tag_edges_in_view(self.spec.tag_map, self.spec.K, self.spec.image_size, T)
        return sum(e >= self.errors.fix_min_edge_px for e in edges.values())

    def pad_box(self) -> tuple[float, float, float, float] | None:
        """Level I's pad in the true camera's image, ``[x, y, w, h]`` px clipped to it (the current pose:
        the frame's latency is neglected for the pad, which does not move), or None when out of view, behind
        the camera or under 4 px high."""
        if self.pad_corners is None:
            return None
        T = pose(self.rotation, self.position) @ self.spec.T_body_camera
        return image_box(self.pad_corners, self.spec.K, self.spec.image_size, T)


class TruthPose(PoseEstimator):
    """The lander's pose estimator with emulated PnP fixes: on each new frame, with the error model's rate
    (tags in view or not), the TRUE position plus this episode's bias and noise, and the true yaw plus
    noise, blended in as a real fix is. Dead reckoning and the height are the real estimator's."""

    def __init__(self, spec: LanderSpec, params: LearnedLanderParams, truth: Truth) -> None:
        self.truth = truth
        super().__init__(spec, params)

    def reset(self) -> None:
        super().reset()
        self.truth.new_episode()

    def locate(self, image: np.ndarray, t: float, on_ground: bool, faults: Any = None) -> PoseFix:
        truth, e = self.truth, self.truth.errors
        rng = truth.rng
        visible = truth.tags_detectable() >= self.localizer.min_tags
        rate = e.fix_rate_visible if visible else e.fix_rate_hidden
        if rng.uniform() < rate:
            fix = truth.position.copy()
            fix[:2] += truth.bias + rng.normal(0.0, e.fix_noise_std, 2)
            fix[2] += rng.normal(0.0, e.fix_noise_z_std)
            R = truth.rotation
            yaw = math.atan2(R[1, 0], R[0, 0]) + rng.normal(0.0, e.fix_yaw_noise_std)
            self.blend(fix, yaw, t, on_ground)
        return self.fix


class NoPicture(CameraHealth):
    """The emulated camera's health: there is no picture to judge, so every frame is usable."""

    def check(self, image: np.ndarray, t: float) -> bool:
        return True


class TruthWatcher(DroneWatcher):
    """The lander's drone watcher with emulated detections: Level I's TRUE box through the detector error
    model (misses, centre and size errors, confidences, false positives, the empty pad seen through the
    video link)."""

    def __init__(self, spec: LanderSpec, params: LearnedLanderParams, truth: Truth) -> None:
        self.truth = truth
        super().__init__(spec, params)

    def detect(self, observation: Mapping[str, np.ndarray], t: float, faults: Any = None) -> list[Detection]:
        truth = self.truth
        e, rng = truth.errors, truth.rng
        width, height = self.spec.image_size
        dets: list[Detection] = []
        tb = truth.box
        if tb is not None:
            if tb[3] / e.truth_size_ratio[1] < e.small_box_px:
                miss = e.miss_rate_small
            else:
                miss = e.miss_rate_edge if touches_border(tb, (width, height)) else e.miss_rate
            if rng.uniform() >= miss:
                # The mask box from the projected one, then the detector's error against the mask box.
                mx, my = tb[0] - e.truth_centre_offset[0], tb[1] - e.truth_centre_offset[1]
                mw, mh = tb[2] / e.truth_size_ratio[0], tb[3] / e.truth_size_ratio[1]
                cx = mx + e.centre_bias[0] + rng.normal(0.0, e.centre_std[0])
                cy = my + e.centre_bias[1] + rng.normal(0.0, e.centre_std[1])
                w = mw * max(0.2, 1.0 + e.size_bias[0] + rng.normal(0.0, e.size_std[0]))
                h = mh * max(0.2, 1.0 + e.size_bias[1] + rng.normal(0.0, e.size_std[1]))
                conf = float(np.clip(rng.normal(e.conf_mean, e.conf_std), self.params.conf_threshold, 1.0))
                dets.append((np.array([cx, cy, w, h], np.float32), conf))
        if truth.video_link:
            rate = e.fp_rate_link if tb is not None else e.fp_rate_out_of_view_link
        else:
            rate = e.fp_rate if tb is not None else e.fp_rate_out_of_view
        for _ in range(int(rng.poisson(rate))):
            s = e.fp_height_px * float(rng.uniform(0.5, 1.5))
            if tb is None:
                cx, cy = rng.uniform(0, width), rng.uniform(0, height)
            else:
                cx, cy = tb[0] + rng.uniform(-1, 1) * tb[2], tb[1] + rng.uniform(-1, 1) * tb[3]
            box = np.array([np.clip(cx, 0, width), np.clip(cy, 0, height), s, s], np.float32)
            conf = float(np.clip(rng.normal(e.fp_conf, 0.05), self.params.conf_threshold, 1.0))
            dets.append((box, conf))
        pad = truth.pad_box() if truth.video_link and e.fp_rate_pad > 0 else None
        if (
            pad is not None
            and pad[3] >= PAD_FP_MIN_PX
            and (tb is None or box_iou([pad], [tb])[0, 0] < PAD_CLEAR_IOU)
        ):
            for _ in range(int(rng.poisson(e.fp_rate_pad))):
                cx = pad[0] + rng.normal(0.0, e.centre_std[0])
                cy = pad[1] + rng.normal(0.0, e.centre_std[1])
                w = pad[2] * max(0.2, 1.0 + rng.normal(0.0, e.size_std[0]))
                h = pad[3] * max(0.2, 1.0 + rng.normal(0.0, e.size_std[1]))
                conf = float(np.clip(rng.normal(e.fp_conf, 0.05), self.params.conf_threshold, 1.0))
                dets.append((np.array([cx, cy, w, h], np.float32), conf))
        self.boxes = sorted(dets, key=lambda d: -d[1])
        return self.boxes


def emulated_lander(
    spec: LanderSpec, params: LearnedLanderParams, truth: Truth, policy: PolicyFn | None = None
) -> LearnedLander:
    """The learned lander assembled with the emulated parts (:class:`TruthPose`, :class:`NoPicture`,
    :class:`TruthWatcher`) on ``truth``."""
    parts = Parts(
        pose=TruthPose(spec, params, truth), camera=NoPicture(), watcher=TruthWatcher(spec, params, truth)
    )
    return LearnedLander(spec, params, policy=policy, parts=parts)


def pad_top_corners(world: WorldSpec) -> np.ndarray:
    """Level I's pad top's four corners, (4, 3) world frame, m."""
    pad = world.site("level_1")
    assert pad.kind == "pad"
    (pw, pl), z = pad.size, pad.position[2] + pad.thickness
    c, s = math.cos(pad.yaw), math.sin(pad.yaw)
    return np.array(
        [[pad.position[0] + c * dx - s * dy, pad.position[1] + s * dx + c * dy, z]
         for dx in (-pw / 2, pw / 2) for dy in (-pl / 2, pl / 2)]
    )  # fmt: skip
