"""A fast Gymnasium training env for the learned Level II: no rendering, perception EMULATED from truth.

TRAINING ONLY, and PRIVILEGED by construction: the learned policy is always *evaluated* through the real
rendered pipeline (``marl-land run`` with ``agents/level2_ppo.yaml``). This env stands in for rendering,
AprilTag PnP and the YOLO detector so that PPO gets ~100x more experience per CPU second.

* The scene is :class:`~marl_land.envs.landing.LandingEnv` with ``render_cameras=False`` (same physics,
  firmware, scenario draws, rewards and ``infos``); the scenario defaults to ``compare_level2``'s
  randomisation (Level I take-off delay 0-8 s, start jitter, wind to 0.5 m/s, image latency 0-0.1 s).
* **Level I** flies a SCRIPTED ground-truth mission (:class:`ScriptedLevel1`, reading its true pose from
  ``infos``, as :mod:`marl_land.scripted` does for demos): take off to a random cruise height, transit to a
  random point near the pad at a random speed, hover a random time, descend at a random speed, then a final
  drop at a random speed from a random height, and land. The ranges cover the tag follower's parameters
  (``agents/level1_tag_follower.yaml``) and the experiments' overrides. Optionally (``level1_stress``,
  :class:`Level1Stress`, off by default) it also flies the tag follower's stress behaviours of
  ``agents/level1_stress.yaml``: a hold over the pad before the descent, one aborted landing (down to the
  abort height, back up to cruise, a second approach) and a detour through waypoints at cruise height.
* **Level II** is the :class:`~marl_land.policies.learned.LearnedLander` itself (IMU dead reckoning,
  range-sensor height, fusion, take-off, touch-down, action -> ``rc`` conversion, the
  :class:`~marl_land.policies.learned.FeatureBuilder` observation, the state labels), assembled
  (:func:`emulated_lander`) with truth-based parts in place of its perception: :class:`TruthPose` (a PnP fix
  is the TRUE position plus an error), :class:`TruthWatcher` (the detections are Level I's TRUE box in the
  delivered frame, ``projected_box`` of its collision bounds delayed by the scenario's image latency like the
  frame, passed through the detector error model) and :class:`NoPicture` (no picture to judge). Both error
  models are :class:`PerceptionErrors`; the parts read the simulation through :class:`Truth`.

Observation: the feature vector (:func:`~marl_land.policies.learned.feature_names` of the agent's
``feature_set``, float32, clipped to +-10). Action: the learned lander's, ``Box(-1, 1, (3,))`` (velocity) or
``Box(-1, 1, (1,))`` (``action: decision``: once it commits, the rest of the episode is one step); one env
step is one decision period (``command_hold`` of the agent file, control ticks in between are
simulated with the held command; before the first decision the take-off is flown). Reward: the sum over the
period of the landing env's ``level_2`` reward, with the weights of :data:`TRAIN_REWARD` (shaping, see there),
plus :data:`EARLY_LANDING` when Level II touches down before Level I has, plus ``watch_reward`` per second
while Level I is airborne and in Level II's image (:data:`WATCH_REWARD`, off by default). The episode ends
when Level II terminates (landed, crashed, out of the arena) or at ``max_time``. The final step's ``info`` has
``"episode_summary"`` (:meth:`EmulatedLandingEnv.summary`).

Error models: :data:`FIT`, fitted to the rendered pipeline (the shipped detector, Level I's tag follower,
the paper rule and the learned lander in ``compare_level2`` and ``compare_stress``) with
:mod:`marl_land.baseline.fit`; the records, the commands and every figure are in the PPO model card
(``agents/weights/MODEL_CARD_level2_ppo.md``, "The emulator's perception error models").

Frames: world ENU (z up), metres, seconds, radians; boxes ``[x, y, w, h]`` centre form, pixels.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import gymnasium as gym
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from marl_land.config import (
    AgentSpec,
    FiniteFloat,
    NonNegFloat,
    RewardSpec,
    ScenarioSpec,
    WorldSpec,
    as_range,
    load_agent,
    load_experiment,
    validate_params,
)
from marl_land.detection.boxes import box_iou, touches_border
from marl_land.envs.landing import LandingEnv
from marl_land.geometry import image_box, pose, quaternion_to_matrix, tag_edges_in_view
from marl_land.perception.pnp import PoseFix
from marl_land.policies.camera_health import CameraHealth
from marl_land.policies.drone_watcher import DroneWatcher
from marl_land.policies.lander import Detection, LanderSpec, Parts
from marl_land.policies.learned import OBS_LIMIT, LearnedLander, LearnedLanderParams, PolicyFn, action_dim
from marl_land.policies.pose_estimator import PoseEstimator
from marl_land.policies.registry import lander_spec
from marl_land.scripted import waypoint_rc, yaw_of

__all__ = [
    "EmulatedEnvConfig",
    "FIT",
    "TRAIN_REWARD",
    "NoPicture",
    "Truth",
    "TruthPose",
    "TruthWatcher",
    "emulated_lander",
    "EmulatedLandingEnv",
    "Level1Stress",
    "PerceptionErrors",
    "ScriptedLevel1",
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

TRAIN_REWARD = RewardSpec(safety_radius=1.0, intrusion=-2.0, contact=-20.0)
"""Training reward weights (shaping through the landing env's ``reward=``): the default weights except a
safety cylinder of 1.0 m radius (the default 0.6 m is Level I's span plus a downwash margin; the zone is
0.75 m from the pad, so at 0.6 m Level II could sit in its zone below a descending Level I unpenalised, which
is what the paper's rule exists to avoid), twice the intrusion cost per second and four times the contact
cost. ``progress`` stays potential-based (waiting costs only the ``time`` term)."""

EARLY_LANDING = -20.0
"""Training reward added by this env (not a landing-env term): once, when Level II touches down before Level I
has landed. Without it a landed Level II leaves the episode and with it the intrusion cost, so landing in
the zone beside a descending Level I would pay -- the very event the paper's rule waits to avoid. It costs
more than never landing (hovering 120 s costs 6 in ``time``, and the early touch-down still earns
``landed_on_target``, 10), so a policy unsure whether Level I is down is paid to hover, the safe failure.
At -10 (the unstressed model's training) an early touch-down on target netted about +1 against -3 to -6 for
hovering: under stress, fine-tuned from that model, PPO landed about 12 s after its take-off, before a
Level I that lands about 47 s in."""

WATCH_REWARD = 0.0
"""Default of the env's ``watch_reward``: training reward per second while Level I is airborne and inside
Level II's image (its true box, ``infos["level_2"]["level_1_bbox"]``; the reward may use ground truth, the
observation never does). Off by default. Why it exists: the learned landers of the second feature set,
trained without it, hovered where Level I was almost never in view (5-14 decisions of about 380 with a box
in an episode, never three samples in a row: the model card), so the box could not tell them when Level I
was down, and they landed by the clock. At 0.05 /s it pays back the ``time`` term's cost of waiting while
Level I is in view, until Level I lands; after that only landing pays."""


Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class Level1Stress(BaseModel):
    """Stress behaviours of the scripted Level I (:class:`ScriptedLevel1`), the emulated counterparts of
    the tag follower's (:class:`~marl_land.policies.tag_follower.TagFollowerParams`,
    ``agents/level1_stress.yaml``, ``experiments/compare_stress.yaml``). Each is drawn per episode from
    Level I's generator; the defaults are off. Frames: world ENU, metres, seconds; heights are Level I's
    height sensor (above the surface below)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    hold_before_descent: tuple[NonNegFloat, NonNegFloat] = (0.0, 0.0)
    """``[low, high]`` (or one value), s: hover centred over the pad this long, drawn uniformly, before the
    first descent (added to the mission's own random hover)."""
    abort_probability: Probability = 0.0
    """Chance per episode of one aborted landing: descend to ``abort_height``, climb back to the cruise
    height over the pad, approach again and land."""
    abort_height: Annotated[float, Field(gt=0.0, lt=0.8, allow_inf_nan=False)] = 0.3
    """Lowest point of the aborted landing, m (below the lowest cruise height, 0.8 m)."""
    detour: list[tuple[FiniteFloat, FiniteFloat]] = []
    """Waypoints ``(x, y)``, world frame, m, flown in order at cruise height after the take-off and before
    the approach to the pad (e.g. across Level II's view)."""
    detour_probability: Probability = 1.0
    """Chance per episode that the detour is flown."""

    @field_validator("hold_before_descent", mode="before")
    @classmethod
    def _scalar_is_a_range(cls, value: Any) -> Any:
        return as_range(value)  # the scenario specs' convention: a scalar fixes the value

    @field_validator("hold_before_descent", mode="after")
    @classmethod
    def _ordered(cls, value: tuple[float, float]) -> tuple[float, float]:
        if value[0] > value[1]:
            raise ValueError(f"low {value[0]} exceeds high {value[1]}")
        return value


class ScriptedLevel1:
    """Level I's PRIVILEGED training mission: ground-truth waypoint flying (see the module docstring).

    Each :meth:`reset` draws: cruise height U(0.8, 1.6) m, transit speed U(0.2, 0.6) m/s, aim point the pad
    centre + N(0, 0.04) m per axis, hover U(0, 3) s, descent speed U(0.1, 0.35) m/s, final-drop height
    U(0.3, 0.5) m and speed U(0.3, 1.0) m/s. With ``stress`` (:class:`Level1Stress`) it then draws, in this
    order, the hold over the pad (s), whether it aborts a landing and whether it flies the detour; without
    (None) it draws nothing more, so the default mission consumes the generator exactly as before.

    Phases (:attr:`phase`)::

        takeoff -> [detour] -> transit -> hover -> descend -> final (-> landed by the firmware)
                                  ^                   |         |
                                  +----- abort <------+---------+  (once, at abort_height)

    Args:
        pad: Level I's pad centre ``(x, y)``, world frame, m.
        stress: the stress behaviours; None: off.
    """

    DETOUR_TOLERANCE = 0.15
    """A detour waypoint counts as reached this close (horizontally), m (the tag follower's
    ``approach_tolerance``)."""

    def __init__(self, pad: tuple[float, float], stress: Level1Stress | None = None) -> None:
        self.pad = np.asarray(pad, dtype=float)
        self.stress = stress
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        """Draw a new mission; phase ``takeoff``."""
        self.cruise = float(rng.uniform(0.8, 1.6))
        self.speed = float(rng.uniform(0.2, 0.6))
        self.aim = self.pad + np.clip(rng.normal(0.0, 0.04, 2), -0.1, 0.1)
        self.hover = float(rng.uniform(0.0, 3.0))
        self.descent = float(rng.uniform(0.1, 0.35))
        self.final_height = float(rng.uniform(0.3, 0.5))
        self.final_speed = float(rng.uniform(0.3, 1.0))
        self.hold = 0.0
        """This episode's hold over the pad before the first descent, s."""
        self.abort_height = 0.0
        """The aborted landing's lowest point, m (height sensor)."""
        self.abort_pending = False
        """True until this episode's aborted landing has begun (False: none this episode)."""
        self.detour: list[np.ndarray] = []
        """This episode's detour waypoints still to fly, world ``(x, y)``, m."""
        if (st := self.stress) is not None:
            self.hold = float(rng.uniform(*st.hold_before_descent))
            self.abort_height = st.abort_height
            self.abort_pending = bool(rng.uniform() < st.abort_probability)
            if rng.uniform() < st.detour_probability:
                self.detour = [np.array(w, dtype=float) for w in st.detour]
        self.phase = "takeoff"
        self._hover_until = math.inf

    def rc(self, info: Mapping[str, Any], height: float) -> np.ndarray:
        """The ``rc`` command from Level I's true ``info`` (pose, time) and its height sensor, m."""
        pos = np.asarray(info["pose"]["position"], dtype=float)
        yaw = yaw_of(tuple(info["pose"]["quaternion"]))
        t = float(info["time"])
        target = np.array([self.aim[0], self.aim[1], pos[2] + (self.cruise - height)])
        if self.phase == "takeoff":
            rc = waypoint_rc(pos, yaw, [pos[0], pos[1], target[2]], gain=1.5, max_rc=0.5)
            rc[2] = max(rc[2], 0.5) if height < 0.05 else rc[2]  # above the firmware's take-off threshold
            if abs(self.cruise - height) < 0.05:
                self.phase = "detour" if self.detour else "transit"
            return rc
        if self.phase == "detour":
            while self.detour and math.hypot(*(self.detour[0] - pos[:2])) < self.DETOUR_TOLERANCE:
                self.detour.pop(0)
            if self.detour:
                waypoint = [self.detour[0][0], self.detour[0][1], target[2]]
                return waypoint_rc(pos, yaw, waypoint, gain=1.2, max_rc=self.speed)
            self.phase = "transit"
        if self.phase in ("descend", "final") and self.abort_pending and height <= self.abort_height:
            self.abort_pending = False
            self.phase = "abort"
        if self.phase == "abort":  # a go-around: straight back up to cruise over the pad, then re-approach
            rc = waypoint_rc(pos, yaw, target, gain=1.5, max_rc=0.5)
            if abs(self.cruise - height) < 0.05:
                self.phase = "transit"
            return rc
        if self.phase == "transit":
            rc = waypoint_rc(pos, yaw, target, gain=1.2, max_rc=self.speed)
            if math.hypot(*(self.aim - pos[:2])) < 0.05:
                self.phase, self._hover_until = "hover", t + self.hover + self.hold
                self.hold = 0.0  # the hold is flown once, before the first descent
            return rc
        rc = waypoint_rc(pos, yaw, target, gain=1.2, max_rc=0.3)
        if self.phase == "hover":
            if t >= self._hover_until:
                self.phase = "descend"
            return rc
        if self.phase == "descend" and height < self.final_height:
            self.phase = "final"
        rc[2] = -(self.descent if self.phase == "descend" else self.final_speed)
        return rc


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


class _Episode:
    """Bookkeeping of one episode for :meth:`EmulatedLandingEnv.summary`."""

    l1_landed_at: float | None = None
    l2_landed_at: float | None = None
    contact: bool = False
    intrusion_s: float = 0.0
    events: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class EmulatedEnvConfig:
    """The emulated env's arguments, one object for the Gymnasium env and its PettingZoo wrapper
    (:mod:`marl_land.baseline.parallel`); pickled whole into each SuperSuit copy.

    :param agent: Level II's agent file (name, path or spec; ``policy: learned_lander``): its params (decision
        period, speeds, sampling) and calibration define the features and actions.
    :param world: world name or path.
    :param scenario: episode randomisation (mapping or :class:`~marl_land.config.ScenarioSpec`); None:
        ``compare_level2``'s (Level I take-off delay, start jitter, wind, image latency).
    :param reward: reward weights (mapping or :class:`~marl_land.config.RewardSpec`); None:
        :data:`TRAIN_REWARD`.
    :param max_time: episode limit, s.
    :param errors: the perception error model; None: :data:`FIT`.
    :param early_landing: reward when Level II touches down before Level I has landed
        (:data:`EARLY_LANDING`).
    :param level1_stress: the scripted Level I's stress behaviours (:class:`Level1Stress` or its mapping),
        drawn per episode; None: off (the mission of :class:`ScriptedLevel1` alone).
    :param watch_reward: reward per second while Level I is airborne and in Level II's image
        (:data:`WATCH_REWARD`).
    """

    agent: str | Path | AgentSpec = "level2_ppo"
    world: str | Path = "paper_lab"
    scenario: ScenarioSpec | Mapping[str, Any] | None = None
    reward: RewardSpec | Mapping[str, Any] | None = None
    max_time: float = 60.0
    errors: PerceptionErrors | None = None
    early_landing: float = EARLY_LANDING
    level1_stress: Level1Stress | Mapping[str, Any] | None = None
    watch_reward: float = WATCH_REWARD

    def with_fields(self, **fields: Any) -> EmulatedEnvConfig:
        """A copy with ``fields`` replaced; an unknown name is a ``TypeError`` naming it."""
        unknown = sorted(set(fields) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            known = ", ".join(f.name for f in dataclasses.fields(self))
            raise TypeError(f"emulated env: unknown argument(s) {', '.join(unknown)} (known: {known})")
        return dataclasses.replace(self, **fields)


class EmulatedLandingEnv(gym.Env):
    """The emulated Level II training env (module docstring).

    ``EmulatedLandingEnv(max_time=40.0)`` and ``EmulatedLandingEnv(config)`` are the same env: keyword
    arguments are the fields of :class:`EmulatedEnvConfig`, and replace those of ``config`` where both are
    given.

    :param config: the env's arguments (None: the defaults).
    :param fields: fields of :class:`EmulatedEnvConfig` to set.
    """

    metadata = {"render_modes": []}

    def __init__(self, config: EmulatedEnvConfig | None = None, **fields: Any) -> None:
        self.config = (config or EmulatedEnvConfig()).with_fields(**fields)
        """The arguments this env was built with."""
        c = self.config
        agent_spec = c.agent if isinstance(c.agent, AgentSpec) else load_agent(c.agent)
        if agent_spec.policy != "learned_lander":
            raise ValueError(
                f"{agent_spec.source}: policy: expected learned_lander, got {agent_spec.policy!r}"
            )
        params = validate_params(LearnedLanderParams, agent_spec)
        assert isinstance(params, LearnedLanderParams)
        scenario = c.scenario if c.scenario is not None else load_experiment("compare_level2")[0].scenario
        self.env = LandingEnv(
            world=c.world,
            scenario=scenario,
            reward=TRAIN_REWARD if c.reward is None else c.reward,
            max_cycles=4320,  # replaced per episode below
            render_cameras=False,
        )
        self.control_dt = self.env.control_dt
        self.env.max_cycles = max(1, round(c.max_time / self.control_dt))
        self.max_time = float(c.max_time)
        self.early_landing = float(c.early_landing)
        self.watch_reward = float(c.watch_reward)
        spec = lander_spec(agent_spec, self.env.world_spec, self.control_dt)
        self._err_rng = np.random.default_rng(0)
        self.truth = Truth(spec, c.errors or FIT, self._err_rng)
        """What the emulated perception reads of the simulation (PRIVILEGED)."""
        self.truth.pad_corners = pad_top_corners(self.env.world_spec)
        self.lander = emulated_lander(spec, params, self.truth, policy=_no_policy)
        level1_stress = c.level1_stress
        if level1_stress is not None and not isinstance(level1_stress, Level1Stress):
            level1_stress = Level1Stress.model_validate(level1_stress)
        self.level1 = ScriptedLevel1(spec.pad, level1_stress)
        n = len(self.lander.features_builder.names)  # the agent's feature_set
        self.observation_space: gym.spaces.Box = gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, (n,), np.float32)
        self.action_space: gym.spaces.Box = gym.spaces.Box(
            -1.0, 1.0, (action_dim(params.action),), np.float32
        )
        self._obs: dict[str, dict[str, np.ndarray]] | None = None
        self._info: dict[str, dict[str, Any]] = {}
        self._ep = _Episode()

    # --------------------------------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31))
        obs, infos = self.env.reset(seed=episode_seed)
        self._err_rng.bit_generator.state = np.random.default_rng(episode_seed + 1).bit_generator.state
        self.level1.reset(self._err_rng)
        self.lander.reset(episode_seed)
        self.truth.video_link = self.env.episode_world.drones["level_2"].sensors.video is not None
        self._obs, self._info, self._ep = obs, dict(infos), _Episode()
        features, _, done, _ = self._advance(None)
        assert not done, "the episode ended during the take-off"
        return features, {"time": float(self._info["level_2"]["time"])}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("step() called before reset()")
        features, reward, terminated, truncated = self._advance(np.asarray(action, dtype=np.float32))
        info: dict[str, Any] = {"time": float(self._info["level_2"]["time"]), "state": self.lander.state}
        if terminated or truncated:
            info["episode_summary"] = self.summary()
            self._obs = None
        return features, reward, terminated, truncated, info

    # -------------------------------------------------------------------------------------- stepping
    def _advance(self, action: np.ndarray | None) -> tuple[np.ndarray, float, bool, bool]:
        """Apply ``action`` (at a due tick), then simulate until the next decision is due or the end."""
        assert self._obs is not None
        total, lander = 0.0, self.lander
        while True:
            if action is None and self._observe_level2():
                return self._features(), total, False, False
            rc2 = lander.command(action)
            action = None
            actions = {"level_2": rc2}
            if "level_1" in self.env.agents:
                height1 = float(self._obs["level_1"]["height"][0])
                actions["level_1"] = self.level1.rc(self._info["level_1"], height1).astype(np.float32)
            obs, rewards, terms, truncs, infos = self.env.step(actions)
            self._obs = {**self._obs, **obs}
            self._info.update(infos)
            self._book(infos)
            total += float(rewards["level_2"])
            if self._ep.l1_landed_at is None and infos["level_2"]["level_1_bbox"] is not None:
                total += self.watch_reward * self.control_dt
            if terms["level_2"] and infos["level_2"]["landed"] and self._ep.l1_landed_at is None:
                total += self.early_landing
            if terms["level_2"] or truncs["level_2"]:
                return self._features(), total, bool(terms["level_2"]), bool(truncs["level_2"])

    def _observe_level2(self) -> bool:
        assert self._obs is not None
        info = self._info["level_2"]
        self.truth.position = np.asarray(info["pose"]["position"], dtype=float)
        self.truth.rotation = quaternion_to_matrix(info["pose"]["quaternion"])
        box = info["level_1_bbox"]
        self.truth.box = None if box is None else tuple(box)
        return self.lander.observe(self._obs["level_2"])

    def _features(self) -> np.ndarray:
        return np.clip(self.lander.features, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)

    def _book(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        ep = self._ep
        for name, info in infos.items():
            for e in info["events"]:
                if e["type"] == "contact":
                    ep.contact = True
                if e["type"] == "landed" and e["drone"] == name:
                    if name == "level_1" and ep.l1_landed_at is None:
                        ep.l1_landed_at = float(e["time"])
                    if name == "level_2" and ep.l2_landed_at is None:
                        ep.l2_landed_at = float(e["time"])
        if infos["level_2"].get("in_safety_cylinder"):
            ep.intrusion_s += self.control_dt

    def summary(self) -> dict[str, Any]:
        """The episode's outcome: ``success`` (both landed on target, no contact, no crash), ``collision``
        (a contact between the drones), ``premature`` (Level II decided -- moved after waiting -- before
        Level I touched down), ``level2_first`` (Level II touched down while Level I was airborne),
        ``waited``, times in s, ``intrusion_s`` (time in the training reward's safety cylinder)."""
        i1, i2 = self._info["level_1"], self._info["level_2"]
        ep = self._ep
        decision = self.lander.decision_time
        l1_down = ep.l1_landed_at if i1["landed"] else None
        crashed = bool(i1["crashed"] or i1["out_of_bounds"] or i2["crashed"] or i2["out_of_bounds"])
        return {
            "success": bool(i1["landed"] and i1["on_target"] and i2["landed"] and i2["on_target"])
            and not ep.contact
            and not crashed,
            "collision": ep.contact,
            "crashed": crashed,
            "level1_landed": bool(i1["landed"]),
            "level2_landed": bool(i2["landed"]),
            "level2_on_target": bool(i2["landed"] and i2["on_target"]),
            "waited": self.lander._waited,
            "decision_s": decision,
            "premature": decision is not None and (l1_down is None or decision < l1_down),
            "level2_first": ep.l2_landed_at is not None and (l1_down is None or ep.l2_landed_at < l1_down),
            "level1_landed_s": l1_down,
            "level2_landed_s": ep.l2_landed_at,
            "intrusion_s": round(ep.intrusion_s, 3),
            "time_s": float(i2["time"]),
        }

    def close(self) -> None:
        self.env.close()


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


def _no_policy(features: np.ndarray) -> np.ndarray:
    raise RuntimeError("the emulated env's lander acts only on the actions passed to step()")
