"""Level II, learned: a PPO network (Stable-Baselines3) flies from the features the rule sees.

The policy sees what the paper's rule sees, and nothing more: :class:`FeatureBuilder` turns the
:class:`~marl_land.policies.lander.Lander`'s own estimates (PnP position fused with the IMU, IMU velocity
and attitude, range-sensor height, fix age) and its detections (YOLOv4-tiny + the paper's NMS, or the
PRIVILEGED oracle box with ``detector: oracle``) into a fixed vector (:func:`feature_names`). The SAME
builder makes the training observations in :mod:`marl_land.baseline.emulated`, where the estimates and
boxes are emulated from ground truth.

Two feature sets (``feature_set``, fixed by the model): ``basic``, :data:`FEATURE_NAMES`, the first models'
(``weights/level2_ppo.zip``); ``watch`` appends a clock and :data:`WATCH_FEATURE_NAMES`, which keep what the
network has seen of Level I (the largest box jump and its age; where the box's bottom meets the ground,
against Level I's pad; a sighting confirmed over three samples), since an MLP has no memory of the
paper's one-sample cue (``weights/level2_ppo_watch.zip``).

Two actions (``action``, fixed by the model):

* ``velocity`` (the default, every model but ``level2_ppo_decide*``): ``Box(-1, 1, (3,))``, a world-frame
  (ENU) velocity set-point ``(vx, vy)`` times ``max_speed`` and ``vz`` times ``land_speed`` (m/s), turned
  into the ``rc`` command with heading hold by :func:`~marl_land.policies.lander.velocity_rc`, the conversion
  the rules' cruise uses. A command is held ``command_hold`` s (the decision period) before the next decision.
* ``decision``: ``Box(-1, 1, (1,))``, the paper's State 1 -> State 2 switch learned and nothing else. Until
  the network's action is positive the lander hovers at the vantage point (the take-off point at cruise
  height, facing the board: Level I's pad and approach in its forward camera's view, where the rules wait
  too); the first positive action commits it for good (the decision) and it flies the rules' cruise to its
  zone and lands there. Why: the velocity networks, trained from the take-off, hovered where Level I was
  out of view and learned to land by the clock (``agents/weights/MODEL_CARD_level2_ppo.md``); flown from
  where the box can tell it something, the network learns what the rules were hand-written to do -- when
  Level I is down.

Take-off is the Lander's; once the drone touches the surface the Lander's touch-down (descend until the
firmware cuts the motors, confirmed after :data:`~marl_land.policies.flight.TOUCHDOWN_CONFIRM` s) takes over.

``debug["state"]`` for the runner's metrics: ``takeoff``; ``normal`` (Level I never seen, or seen and
flown past without stopping); ``waiting`` (Level I seen, commanded horizontal speed under
:data:`WAIT_SPEED`; ``decision``: seen, not committed); ``moving`` (moving again after having waited: the
first switch is the decision; ``decision``: committed, flying to the zone); ``landing`` (touching the
surface; ``decision``: descending in the zone); ``landed``.

Parameters: ``agents/level2_ppo.yaml`` (:class:`LearnedLanderParams`). torch and SB3 are imported when the
model is first needed, not on import.

Frames: world ENU (z up), metres, seconds, radians; body FLU; boxes ``[x, y, w, h]`` centre form, pixels.

=================  ========================================================================================
Agent files        ``agents/level2_ppo*.yaml`` (``policy: learned_lander``)
Role               ``level_2``: a drone landing in a zone
Observation        ``"image"`` (the front camera, 360 x 480 x 3 uint8 in the paper lab),
                   ``"image_stamp"`` (1,) s, ``"imu"`` (9,) m/s, rad, rad/s, ``"height"`` (1,) m; the
                   network sees :func:`feature_names` of its ``feature_set``
Action             ``(4,)`` in [-1, 1]: the Tello ``rc`` command ``[lr, fb, ud, yaw]`` (1.0 = 100 cm/s,
                   100 deg/s); the
                   network's: ``velocity`` ``Box(-1, 1, (3,))`` or ``decision`` ``Box(-1, 1, (1,))``
Parameters         :class:`LearnedLanderParams`: m, s, m/s
Version history    0.1.0: the velocity network (``basic`` features). 0.2.0: the stress fine-tunes, the
                   ``watch`` feature set, the ``decision`` action. Unreleased: assembled from the
                   lander's parts; the emulator builds it with truth-based ones
=================  ========================================================================================

Size: over 600 lines because the feature builder and the lander change together: the feature vector
is the network's input contract, built from the lander's own estimates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from marl_land import assets
from marl_land.geometry import wrap_angle
from marl_land.policies.drone_watcher import DroneWatcher
from marl_land.policies.flight import TOUCHDOWN_HEIGHT
from marl_land.policies.lander import (
    DetectFn,
    DetectingLanderParams,
    Detection,
    Lander,
    LanderSpec,
    Parts,
    velocity_rc,
)
from marl_land.weights import verify_shipped

__all__ = [
    "BOX_FEATURE_NAMES",
    "CLOCK_FEATURE",
    "DETECTOR_FEATURE_NAMES",
    "FEATURE_NAMES",
    "FEATURE_SET_NUMBERS",
    "WAIT_SPEED",
    "WATCH_FEATURE_NAMES",
    "FeatureBuilder",
    "FeatureSet",
    "action_dim",
    "LearnedLander",
    "LearnedLanderParams",
    "feature_names",
    "feature_set_name",
]

WAIT_SPEED = 0.05
"""Commanded horizontal speed under which a learned lander that has seen Level I counts as waiting, m/s."""

HISTORY = 3
"""Box-centre displacements in the feature vector (between the last ``HISTORY + 1`` samples)."""

FIX_AGE_CAP = 5.0
"""Fix age (s) reported when there has been no fix, or longer ago than this."""
TIME_CAP = 30.0
"""Times since an event are clipped to this, s (the network's input is clipped to :data:`OBS_LIMIT` after)."""
OBS_LIMIT = 10.0
"""The network sees every feature clipped to +- this (they are O(1) by construction), in training
(:mod:`marl_land.baseline.emulated`) and in flight alike."""

FEATURE_NAMES: tuple[str, ...] = (
    "zone_dx_m",  # own position minus the zone centre, world x
    "zone_dy_m",
    "pad_dx_m",  # own position minus Level I's pad centre, world x
    "pad_dy_m",
    "height_m",  # range sensor
    "yaw_error_rad",  # heading to hold (facing the board) minus the estimated yaw, wrapped
    "vx_mps",  # world velocity from the IMU
    "vy_mps",
    "vz_mps",
    "fix_age_s",  # since the last PnP fix, capped at FIX_AGE_CAP (also with no fix yet)
    "box_visible",  # 1.0 when a kept box is in the current frame, else 0.0 (the box fields are then 0)
    "box_cx",  # best box centre x / image width - 0.5
    "box_cy",  # best box centre y / image height - 0.5
    "box_w",  # width / image width
    "box_h",  # height / image height
    "box_conf",
    *(f"hist{i}_{k}" for i in range(1, HISTORY + 1) for k in ("dx", "dy", "valid")),
    "seen",  # 1.0 once Level I has been seen in this episode
    "seen_for_s",  # time since Level I was first seen, s (0 before), clipped to TIME_CAP
)
"""The learned policy's observation, in order. ``hist1`` is the latest displacement of the best box's centre
between two samples ``sample_dt`` apart, ``hist2`` the one before, ...; each ``dx, dy`` divided by the image
height (so it compares with the paper's sigma / 720) and ``valid`` 1.0 when both samples had a box."""

BOX_FEATURE_NAMES: tuple[str, ...] = FEATURE_NAMES[FEATURE_NAMES.index("box_visible") :]
"""The features derived from the detector (everything from ``box_visible`` on: the best box's visibility,
centre, size and confidence, the box-centre displacement history with its validity flags, ``seen`` and
``seen_for_s``; with ``feature_set: watch`` also :data:`WATCH_FEATURE_NAMES`, not the clock).
``box_features: false`` (:class:`LearnedLanderParams`) writes zeros for all of them."""

CONFIRM_SAMPLES = 3
"""``watch`` set: consecutive box-centre samples with a box (``sample_dt`` apart, so 1 s at 0.5 s) before
Level I counts as seen. Why: with the Tello's video link the detector gives 0.022 false positives per frame
with Level I out of view (:data:`marl_land.baseline.emulated_perception.FIT`), so ``seen`` latched on one box
was set in nearly every episode within seconds, and ``seen_for_s`` became a clock the policy could time its
landing by. Three independent false positives in a row: about 1e-5 per sample."""
REST_RADIUS = 0.3
"""``watch`` set: Level I counts as resting on its pad while the box's ground point is within this of the
pad centre, m (the pad's half-width; Level I hovering 0.3 m up puts the point about 1 m beyond it from the
rule's vantage)."""
GROUND_CAP = 5.0
"""``ground_dist_m`` without a box, or when the box's bottom ray does not meet the ground ahead, m."""

CLOCK_FEATURE = "clock_10s"
"""``watch`` set: time since the episode start / 10 s (clipped at :data:`OBS_LIMIT`, i.e. 100 s). Not a
detector feature: the ablation keeps it, so that a network without the box CAN time its landing by the
clock -- the strategy the box is meant to beat -- instead of being unable to land at all for want of any
sense of time."""

WATCH_FEATURE_NAMES: tuple[str, ...] = (
    "track_s",  # how long the current box track has lasted (consecutive samples with a box), s
    "ground_dist_m",  # Level I's pad centre to where the best box's bottom-centre ray meets the ground, m
    "rest_s",  # how long consecutive samples have had ground_dist_m under REST_RADIUS, s
    "jump_max",  # largest box-centre displacement between two samples since Level I was seen / image height
    "since_jump_s",  # time since that displacement, s (0 before Level I is seen)
    "box_age_s",  # time since the last sample with a box, s (OBS_LIMIT before the first)
)
"""``feature_set: watch`` appends :data:`CLOCK_FEATURE` and these to :data:`FEATURE_NAMES`: what the first set
lacked to *watch* Level I with a network that has no memory. The paper's cue, f(t) over sigma, is a one-sample
transient: the first set carried it for three samples (1.5 s), after which nothing in the observation said
Level I had landed but the box's position, which the network would have to relate to its own pose. Here the
largest jump is kept, with its age, and the box's bottom edge is put on the ground through the lander's own
pose estimate and calibration (``PoseEstimator.pixel_rays``): about 0 m from the pad
centre when Level I stands on its pad, and further away the higher it flies. All are times in s clipped to
:data:`OBS_LIMIT`, distances in m clipped to :data:`GROUND_CAP`, and ``jump_max`` clipped to 1. Every one is
detector-derived (zeroed with ``box_features: false``). In this set ``seen`` also needs
:data:`CONFIRM_SAMPLES` samples in a row with a box."""

DETECTOR_FEATURE_NAMES: frozenset[str] = frozenset(BOX_FEATURE_NAMES) | frozenset(WATCH_FEATURE_NAMES)
"""Every detector-derived feature of either set: what ``box_features: false`` zeroes, and what a training
config's ``init_zero_inputs: [detector]`` stands for."""


FeatureSet = Literal["basic", "watch"]
"""The named observations (``feature_set``): ``basic``, :data:`FEATURE_NAMES` (the first models'); ``watch``,
those with :data:`CLOCK_FEATURE` and :data:`WATCH_FEATURE_NAMES` (what lets a network without memory watch
Level I). Files written before the names were given say 1 and 2; they are read as ``basic`` and ``watch``."""
FEATURE_SET_NUMBERS: dict[int, str] = {1: "basic", 2: "watch"}
"""The numbers the feature sets had before they were named (agent files and training configs of then)."""


def feature_set_name(feature_set: object) -> FeatureSet:
    """``feature_set`` as its name (``basic`` / ``watch``; the former numbers 1 / 2 are read as those)."""
    if isinstance(feature_set, int) and not isinstance(feature_set, bool):
        feature_set = FEATURE_SET_NUMBERS.get(feature_set, feature_set)
    if feature_set not in ("basic", "watch"):
        raise ValueError(f"feature_set: expected basic or watch (or 1 / 2), got {feature_set!r}")
    return "basic" if feature_set == "basic" else "watch"


def feature_names(feature_set: FeatureSet | int = "basic") -> tuple[str, ...]:
    """The observation's names in order for ``feature_set`` ``basic`` (:data:`FEATURE_NAMES`) or ``watch``
    (then :data:`CLOCK_FEATURE` and :data:`WATCH_FEATURE_NAMES`)."""
    if feature_set_name(feature_set) == "basic":
        return FEATURE_NAMES
    return (*FEATURE_NAMES, CLOCK_FEATURE, *WATCH_FEATURE_NAMES)


class FeatureBuilder:
    """The learned policy's observation vector from a Level II's estimates (see :func:`feature_names`).

    Call :meth:`reset` at the episode start and :meth:`update` once per control period; the box-centre
    history is sampled every ``sample_dt`` s of the ``t`` passed in (the first sample at the first call).

    Args:
        zone: centre ``(x, y)`` of Level II's landing zone, world frame, m.
        pad: centre ``(x, y)`` of Level I's pad, world frame, m.
        heading: yaw to hold (facing the board), rad ENU.
        image_size: ``(width, height)`` of the images, px.
        sample_dt: interval of the box-centre samples, s.
        box_features: False: every detector-derived feature (:data:`BOX_FEATURE_NAMES`) is 0.0 (the
            ablation without the box). :attr:`seen_at` is still kept (the lander's state labels use it).
        feature_set: ``basic`` (:data:`FEATURE_NAMES`) or ``watch`` (with :data:`WATCH_FEATURE_NAMES`, and
            ``seen`` only after :data:`CONFIRM_SAMPLES` samples in a row with a box); see :data:`FeatureSet`.
        clock: False: :data:`CLOCK_FEATURE` is 0.0 (``feature_set: watch``): a network without memory then has
            no sense of the episode's time but what the box gives it.
    """

    def __init__(
        self,
        zone: tuple[float, float],
        pad: tuple[float, float],
        heading: float,
        image_size: tuple[int, int],
        sample_dt: float,
        box_features: bool = True,
        feature_set: FeatureSet | int = "basic",
        clock: bool = True,
    ) -> None:
        self.zone = np.asarray(zone, dtype=float)
        self.pad = np.asarray(pad, dtype=float)
        self.heading = float(heading)
        self.width, self.height = (float(v) for v in image_size)
        self.sample_dt = float(sample_dt)
        self.box_features = bool(box_features)
        self.feature_set = feature_set_name(feature_set)
        self.clock = bool(clock)
        self.names = feature_names(self.feature_set)
        self._box_mask = np.array([n in DETECTOR_FEATURE_NAMES for n in self.names])
        self.reset()

    def reset(self) -> None:
        """Forget the box-centre history and the first sighting."""
        self._samples: list[np.ndarray | None] = []  # newest last; None: that sample had no box
        self._next_sample = -math.inf
        self.seen_at: float | None = None
        self._track_since: float | None = None  # time of the first sample of the current run with a box
        self._track_len = 0  # samples in that run
        self._rest_since: float | None = None  # first sample of the current run on the pad
        self._last_box_at: float | None = None  # the latest sample with a box
        self._jump_max = 0.0  # largest displacement since seen (/ height)
        self._jump_at: float | None = None  # its time
        self._ground = GROUND_CAP  # the latest sample's ground distance

    def sample_due(self, t: float) -> bool:
        """Whether :meth:`update` at time ``t`` (s) takes a box-centre sample."""
        return t >= self._next_sample - 1e-9

    def update(
        self,
        t: float,
        position: np.ndarray,
        velocity: np.ndarray,
        yaw: float,
        height: float,
        fix_age: float | None,
        box: Detection | None,
        ground_dist: float | None = None,
    ) -> np.ndarray:
        """The feature vector, float32 ``(len(self.names),)``.

        Args:
            t: time since the episode start, s.
            position: estimated position, world frame, m (x, y used).
            velocity: world-frame velocity, m/s.
            yaw: heading estimate (the IMU's, corrected by the PnP fixes), rad ENU.
            height: range-sensor height, m.
            fix_age: time since the last PnP fix, s, or None without one.
            box: the best kept detection ``(box [x, y, w, h] px, confidence)`` of the current frame, or None.
            ground_dist: ``watch`` set: horizontal distance from Level I's pad centre to where ``box``'s
                bottom-centre ray meets the ground, m, or None (no box, or the ray misses the ground).
        """
        watch = self.feature_set == "watch"
        if box is not None and self.seen_at is None and not watch:
            self.seen_at = t
        if self.sample_due(t):
            centre = None if box is None else np.asarray(box[0][:2], dtype=float)
            self._samples.append(centre)
            del self._samples[: -(HISTORY + 1)]
            self._next_sample = (t if self._next_sample == -math.inf else self._next_sample) + self.sample_dt
            if watch:
                self._watch_sample(t, centre, ground_dist)
        age = FIX_AGE_CAP if fix_age is None else min(float(fix_age), FIX_AGE_CAP)
        f: list[float] = [
            *(position[:2] - self.zone),
            *(position[:2] - self.pad),
            height,
            wrap_angle(self.heading - yaw),
            *velocity[:3],
            age,
        ]
        if box is None:
            f += [0.0] * 6
        else:
            (x, y, w, h), conf = box[0][:4], box[1]
            f += [1.0, x / self.width - 0.5, y / self.height - 0.5, w / self.width, h / self.height, conf]
        s = self._samples
        for i in range(1, HISTORY + 1):  # displacement i: samples[-i] - samples[-i-1]
            a = s[-i] if len(s) >= i else None
            b = s[-i - 1] if len(s) >= i + 1 else None
            if a is None or b is None:
                f += [0.0, 0.0, 0.0]
            else:
                f += [*((a - b) / self.height), 1.0]
        seen = self.seen_at is not None
        f += [float(seen), min(t - self.seen_at, TIME_CAP) if self.seen_at is not None else 0.0]
        if watch:
            f += [t / 10.0 if self.clock else 0.0, *self._watch_features(t)]
        out = np.asarray(f, dtype=np.float32)
        if not self.box_features:
            out[self._box_mask] = 0.0
        return out

    def _watch_sample(self, t: float, centre: np.ndarray | None, ground_dist: float | None) -> None:
        """Book one box-centre sample for :data:`WATCH_FEATURE_NAMES` (``feature_set: watch``)."""
        if centre is None:
            self._track_since, self._track_len, self._rest_since = None, 0, None
            self._ground = GROUND_CAP
            return
        self._last_box_at = t
        if self._track_since is None:
            self._track_since = t
        self._track_len += 1
        if self.seen_at is None and self._track_len >= CONFIRM_SAMPLES:
            self.seen_at = t
        self._ground = GROUND_CAP if ground_dist is None else min(float(ground_dist), GROUND_CAP)
        if self._ground < REST_RADIUS:
            self._rest_since = t if self._rest_since is None else self._rest_since
        else:
            self._rest_since = None
        prev = self._samples[-2] if len(self._samples) >= 2 else None
        if self.seen_at is not None and prev is not None:
            jump = float(np.hypot(*(centre - prev))) / self.height
            if jump > self._jump_max:
                self._jump_max, self._jump_at = jump, t

    def _watch_features(self, t: float) -> list[float]:
        def since(t0: float | None, default: float = 0.0) -> float:
            return default if t0 is None else min(t - t0, OBS_LIMIT)

        return [
            since(self._track_since),
            self._ground,
            since(self._rest_since),
            min(self._jump_max, 1.0),
            since(self._jump_at),
            since(self._last_box_at, OBS_LIMIT),
        ]


class LearnedLanderParams(DetectingLanderParams):
    """The learned Level II (``agents/level2_ppo.yaml``). SI units; ``command_hold``: the decision period."""

    model: str = "weights/level2_ppo.zip"
    """The SB3 PPO model, relative to ``agents/`` or absolute."""
    max_speed: float = Field(0.4, gt=0.0, le=1.0)
    """Horizontal speed of a full action, m/s."""
    sample_dt: float = Field(0.5, gt=0.0)
    """Interval of the box-centre history samples, s."""
    deterministic: bool = True
    """Act with the network's mean action (False: a draw from its Gaussian, the policy PPO trained, from
    :attr:`LearnedLander.sampler`, seeded by the episode: :func:`load_model_policy`)."""
    box_features: bool = True
    """False: the ablation without the box -- every detector-derived feature (:data:`BOX_FEATURE_NAMES`)
    is 0.0, in training (the emulated env builds its observations with the same :class:`FeatureBuilder`) and
    at run time, so the network cannot use the detector. The detector still runs (its boxes still label the
    ``waiting`` / ``moving`` states for the metrics). A model trained with one setting is meant to be flown
    with the same one."""
    feature_set: FeatureSet = "basic"
    """The observation (:data:`FeatureSet`, :func:`feature_names`): ``basic``, the first models'
    (``weights/level2_ppo.zip`` and its ablation); ``watch``, with the features that let a network without
    memory watch Level I (:data:`WATCH_FEATURE_NAMES`). Fixed by the model: a model is flown with the set it
    was trained on. The former numbers 1 and 2 are read as ``basic`` and ``watch``."""

    @field_validator("feature_set", mode="before")
    @classmethod
    def _named(cls, value: object) -> object:
        return FEATURE_SET_NUMBERS.get(value, value) if isinstance(value, int) else value

    action: Literal["velocity", "decision"] = "velocity"
    """The network's action (module docstring): ``velocity``, ``Box(-1, 1, (3,))`` flown as a velocity
    set-point; ``decision``, ``Box(-1, 1, (1,))``, hover at the vantage point until it is positive, then fly
    the rules' cruise to the zone and land (``cruise_*``, ``arrive_tolerance``, ``fix_timeout``; the
    decision period is ``command_hold``). Fixed by the model."""
    clock_feature: bool = True
    """``watch`` set; False: :data:`CLOCK_FEATURE` is 0.0, in training and at run time, so the network
    cannot time its landing from the episode's start (it keeps ``seen_for_s``, which starts at a confirmed
    sighting). As with ``box_features``, a model is flown with the setting it was trained with."""


PolicyFn = Callable[[np.ndarray], np.ndarray]
"""A decision function: feature vector -> action ``(action_dim(action),)`` in [-1, 1]."""


def action_dim(action: str) -> int:
    """The network's action size for :attr:`LearnedLanderParams.action`: 3 (velocity) or 1 (decision)."""
    return {"velocity": 3, "decision": 1}[action]


class LearnedLander(Lander):
    """The learned Level II policy (module docstring). Implements :class:`~marl_land.policies.base.Policy`.

    Args:
        spec: Level II's static spec.
        params: the parameters (the model path among them).
        detector: replaces the YOLO detector (image -> ``[(box, confidence)]``).
        policy: replaces the SB3 model (features -> action); by default the model is loaded on first use.
        parts: parts used instead of its own (:class:`~marl_land.policies.lander.Parts`: the emulated
            env's truth-based perception).
    """

    params: LearnedLanderParams
    watcher: DroneWatcher

    def __init__(
        self,
        spec: LanderSpec,
        params: LearnedLanderParams | None = None,
        detector: DetectFn | None = None,
        policy: PolicyFn | None = None,
        parts: Parts | None = None,
    ) -> None:
        params = params or LearnedLanderParams()
        self.features_builder = FeatureBuilder(
            spec.zone,
            spec.pad,
            0.0,
            spec.image_size,
            params.sample_dt,
            box_features=params.box_features,
            feature_set=params.feature_set,
            clock=params.clock_feature,
        )  # heading set below, once the board is known
        self._policy = policy
        self.sampler = np.random.default_rng(0)
        """``deterministic: false``: the generator of the network's action draws, reseeded from the episode's
        seed at each :meth:`reset` (so that an episode repeats)."""
        super().__init__(spec, params, detector, parts)
        self.features_builder.heading = self.heading
        if policy is None:
            # A shipped model that is not the shipped one is refused when the policy is built (the runner's
            # check before a run builds every policy), not at its first decision; hashed once per process.
            verify_shipped(self._model_path())

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.sampler.bit_generator.state = np.random.default_rng(seed).bit_generator.state
        self.features_builder.reset()
        self.features = np.zeros(len(self.features_builder.names), np.float32)
        self.action = np.zeros(action_dim(self.params.action), np.float32)
        self.committed = False
        """``action: decision``: the network has decided (the first positive action); it then flies to the
        zone and lands, and is asked nothing more."""
        self._next_decision = 0  # decision: the tick of the next decision
        self._waited = False
        self._due = False
        self._undetected = False  # a new frame arrived that the detector has not seen yet

    # ------------------------------------------------------------------------------------------ policy
    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        due = self.observe(observation)
        return self.command(self._decide(self.features) if due else None)

    def observe(self, observation: Mapping[str, np.ndarray]) -> bool:
        """Sense, detect and build :attr:`features`; returns whether a new action is due this tick.

        In flight the network reads the box only at a decision and the box-centre history only at its
        samples, so a new frame is detected when the next of them comes (it is still the frame held in the
        observation, so its boxes are the same), not on arrival: at 30 frames/s against 4 decisions/s the
        detector ran on 317 frames of a 19 s ``compare_level2`` episode instead of 65, which took 44 s of wall
        time instead of 30 s (seed 1000, the same flight). Before and after the flight (take-off, landing)
        every new frame is detected, so that the first sighting (``time since seen``) keeps its frame's time.
        With ``action: decision`` nothing is detected once the network has committed (nothing reads it).
        """
        if self._sense(observation):
            self._undetected = True
        flying = self.state in ("normal", "waiting", "moving")
        if self.params.action == "decision":
            # Asked only until it commits, every command_hold (its own timer: the pilot's is the cruise's).
            self._due = flying and not self.committed and self.tick >= self._next_decision
        else:
            self._due = flying and self.pilot.hold_due(self.tick)
        if self.committed:
            self.watcher.clear()  # decided: no detector any more (as the rules after theirs)
        elif self._undetected and (not flying or self._due or self.features_builder.sample_due(self.time)):
            self.detect(observation, True)
            self._undetected = False
        best = self.boxes[0] if self.boxes else None
        fix_age = None if self.pose.last_fix_time is None else self.time - self.pose.last_fix_time
        watch = self.params.feature_set == "watch"
        ground = self.ground_distance(best) if best is not None and watch else None
        est = self.pose
        self.features = self.features_builder.update(
            self.time, est.position, est.velocity, est.yaw, est.height, fix_age, best, ground
        )
        return self._due

    def ground_distance(self, box: Detection) -> float | None:
        """Horizontal distance from Level I's pad centre to where the ray through ``box``'s bottom-centre
        pixel meets the ground plane (z = 0; the pad is a few cm proud of it), m, from the lander's OWN pose
        estimate and calibration; None when the ray does not descend (the point lies above the horizon)."""
        (x, y, _, h), _ = box
        origin, rays = self.pose.pixel_rays([(float(x), float(y) + float(h) / 2)])
        d = rays[0]
        if d[2] > -1e-3 or origin[2] <= 0.0:
            return None
        ground = origin + d * (-origin[2] / d[2])
        return float(np.hypot(*(ground[:2] - self.features_builder.pad)))

    def command(self, action: np.ndarray | None) -> np.ndarray:
        """The ``rc`` command for this tick given the network's ``action`` (when one was due; else None)."""
        if self._due:
            if action is None:
                raise ValueError("an action is due this tick (observe() returned True)")
            a = np.clip(np.asarray(action, dtype=float).reshape(len(self.action)), -1.0, 1.0)
            if self.params.action == "decision":
                self._apply_decision(a)
            else:
                self._apply(a)
        return self._finish_tick(self._flight())

    def _decide(self, features: np.ndarray) -> np.ndarray:
        # Clipped as in training: until 2026-12-22 flight fed the network seen_for_s up to TIME_CAP (30 s)
        # where training had clipped it at 10, so every figure of a flown level2_ppo before then saw inputs
        # it was never trained on once Level I had been in view for 10 s.
        features = np.clip(features, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)
        if self._policy is None:
            self._policy = load_model_policy(
                self._model_path(),
                self.params.deterministic,
                len(self.features_builder.names),
                action_dim(self.params.action),
                rng=self.sampler,
            )
        return self._policy(features)

    def _model_path(self) -> Path:
        path = Path(self.params.model).expanduser()
        return path if path.is_absolute() else assets.data_dir("agents") / path

    # ------------------------------------------------------------------------------------------ flying
    def _apply(self, action: np.ndarray) -> None:
        """Take a new action: set the held command and the state it implies."""
        p = self.params
        self.action = action.astype(np.float32)
        v = np.array([action[0] * p.max_speed, action[1] * p.max_speed, action[2] * p.land_speed])
        v[:2] = self._keep_inside(v[:2])
        self.pilot.hold(velocity_rc(v, self.pose.yaw, self.heading, p.heading_gain), self.tick)
        if self.features_builder.seen_at is not None:
            slow = float(np.hypot(v[0], v[1])) < WAIT_SPEED
            if slow:
                self.state, self._waited = "waiting", True
            elif self._waited:
                self.state = "moving"
                if self.decision_time is None:
                    self.decision_time = self.time
            else:
                self.state = "normal"

    def _apply_decision(self, action: np.ndarray) -> None:
        """``action: decision``: commit on a positive action, else keep hovering at the vantage point."""
        self.action = action.astype(np.float32)
        self._next_decision = self.tick + self.pilot.hold_ticks
        if action[0] > 0.0:
            self.committed = True
            self.decision_time = self.time
            self.state = "moving"
            self.pilot.release_hold()
        elif self.features_builder.seen_at is not None:
            self.state, self._waited = "waiting", True

    def _decision_flight(self) -> np.ndarray:
        """``action: decision``: hover at the vantage point, or (committed) fly to the zone and land."""
        if self.state in ("normal", "waiting"):
            rc = self._cruise(self.vantage)
            return np.zeros(4) if rc is None else rc
        if self.state == "moving":
            rc = self._cruise(self.spec.zone)
            if rc is not None:
                return rc
            self.state = "landing"  # in the zone: the Lander's touch-down
        if self.state == "landing":
            return self._land()
        return np.zeros(4)  # landed

    def _flight(self) -> np.ndarray:
        if self.state == "takeoff":
            return self._takeoff()
        if self.params.action == "decision":
            return self._decision_flight()
        if self.state in ("normal", "waiting", "moving") and self.pose.height < TOUCHDOWN_HEIGHT:
            self.state = "landing"  # touching the surface: the Lander's touch-down takes over
        if self.state == "landing":
            return self._land()
        if self.state == "landed":
            return np.zeros(4)
        held = self.pilot.held
        assert held is not None
        return held

    def _keep_inside(self, v: np.ndarray) -> np.ndarray:
        """Zero the velocity components that would take the estimate further out of the flight area."""
        if self.spec.flight_area is None:
            return v
        x0, x1, y0, y1 = self.spec.flight_area
        x, y = self.pose.position[:2]
        vx = 0.0 if (x <= x0 and v[0] < 0) or (x >= x1 and v[0] > 0) else v[0]
        vy = 0.0 if (y <= y0 and v[1] < 0) or (y >= y1 and v[1] > 0) else v[1]
        return np.array([vx, vy])

    def _debug_extra(self) -> dict[str, Any]:
        return {"action": self.action.round(3).tolist()}


def load_model_policy(
    path: str | Path,
    deterministic: bool = True,
    n_features: int = len(FEATURE_NAMES),
    n_actions: int = 3,
    rng: np.random.Generator | None = None,
) -> PolicyFn:
    """A decision function from an SB3 PPO zip (torch and SB3 imported here, single-threaded) that observes
    ``n_features`` features and acts with ``n_actions`` (a model of another shape is a one-line
    ``ValueError`` naming the feature set or the action).

    ``deterministic``: the network's mean action; else a draw from its Gaussian, ``mean + std * N(0, 1)``,
    with ``rng`` (reseed it to repeat an episode; None: a fresh unseeded generator) -- the policy PPO
    trained, not SB3's ``predict``, which draws from torch's global generator.

    A shipped model that is not the one the weights manifest lists is refused first (a one-line
    :class:`~marl_land.weights.WeightsMismatchError`, :func:`marl_land.weights.verify_shipped`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"learned lander: no model at {path} (train one: marl-land baseline train)")
    verify_shipped(path)
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO.load(str(path), device="cpu")
    expected = (n_features,)
    # gymnasium types Space.shape as optional; a PPO model's Box spaces always have one.
    got = tuple(model.observation_space.shape)  # type: ignore[arg-type]
    if got != expected:
        sets = {(len(feature_names(k)),): k for k in ("basic", "watch")}
        hint = f" (feature_set: {sets[got]})" if got in sets else ""
        raise ValueError(
            f"{path}: observation shape {model.observation_space.shape}{hint}, expected {expected}"
        )
    got_a = tuple(model.action_space.shape)  # type: ignore[arg-type]
    if got_a != (n_actions,):
        kinds = {(action_dim(k),): k for k in ("velocity", "decision")}
        hint = f" (action: {kinds[got_a]})" if got_a in kinds else ""
        raise ValueError(f"{path}: action shape {got_a}{hint}, expected ({n_actions},)")

    if deterministic:

        def decide(features: np.ndarray) -> np.ndarray:
            action, _ = model.predict(np.asarray(features, np.float32), deterministic=True)
            return np.asarray(action, dtype=np.float32).reshape(n_actions)

        return decide
    draw = rng if rng is not None else np.random.default_rng()

    def sample(features: np.ndarray) -> np.ndarray:
        obs = torch.as_tensor(np.asarray(features, np.float32).reshape(1, -1))
        with torch.no_grad():
            dist = model.policy.get_distribution(obs).distribution
        # SB3 types .distribution as a list too (MultiCategorical); a Box action's is one Normal.
        mean, std = dist.mean.numpy().reshape(n_actions), dist.stddev.numpy().reshape(n_actions)  # type: ignore[union-attr]
        action = mean + std * draw.standard_normal(n_actions)
        return np.clip(action, -1.0, 1.0).astype(np.float32)  # as SB3 clips a sampled action to the Box

    return sample
