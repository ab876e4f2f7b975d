"""An experiment's ``scenario``: start jitter, occluder, faults, sensor settings, randomisation."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, get_args

from pydantic import Field, field_validator, model_validator

from marl_land.config.common import FiniteFloat, NonNegRange, PositiveFloat, _Range, _Spec, as_range


class StartJitterSpec(_Range):
    """Random offset of a drone's start from the world file's start pose, drawn per episode."""

    radius: NonNegRange = (0.0, 0.0)
    """Horizontal distance from the nominal start, m (direction uniform)."""
    yaw: NonNegRange = (0.0, 0.0)
    """Magnitude of the heading offset, rad (sign random)."""


class OccluderSpec(_Spec):
    """A pillar standing in front of the first tag board, drawn per episode: it hides part of the board
    from a drone that localises on it (a person, a post, a second board's edge in a real lab). Each range
    is ``[low, high]``, drawn uniformly; a scalar fixes it."""

    probability: Annotated[float, Field(ge=0, le=1)] = 1.0
    """Chance per episode that the pillar stands there."""
    width: tuple[PositiveFloat, PositiveFloat] = (0.1, 0.3)
    """Its width, m (it is 0.1 m deep and 2.0 m high, on the floor)."""
    distance: tuple[PositiveFloat, PositiveFloat] = (0.2, 0.4)
    """From the board's face to the pillar's back, m; the pillar must stand outside the world's flight
    area (checked when drawn)."""
    offset: tuple[FiniteFloat, FiniteFloat] = (-0.7, 0.7)
    """Along the board's width from its centre, m."""

    @model_validator(mode="before")
    @classmethod
    def _scalars(cls, data: object) -> object:
        if isinstance(data, dict):
            return {k: as_range(v) if k != "probability" else v for k, v in data.items()}
        return data

    @model_validator(mode="after")
    def _ordered(self) -> OccluderSpec:
        for name in ("width", "distance", "offset"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name}: low {lo} exceeds high {hi}")
        return self


OCCLUDER_HEIGHT = 2.0
"""Height of a scenario's occluding pillar, m."""
OCCLUDER_DEPTH = 0.1
"""Depth of a scenario's occluding pillar, m."""


class _FaultSpec(_Spec):
    """A fault injected into one episode, drawn per episode like the other scenario ranges.

    It happens with ``probability``; then it starts ``onset`` s after the episode's start and lasts
    ``duration`` s (both ``[low, high]``, drawn uniformly; a scalar is fixed). Where each kind acts
    (sensors, perception, actuation, the air) and what the drone then observes:
    :mod:`marl_land.envs.faults`.
    """

    _ranges: ClassVar[tuple[str, ...]] = ("onset", "duration")
    drone: str | None = None
    """The drone whose sensor, perception or commands fail; ``None``: the lowest-priority drone (the
    paper's Level II). Unused by ``gust`` (the air moves for every drone)."""
    onset: NonNegRange = (0.0, 0.0)
    """Start of the fault after the episode's start, s."""
    duration: NonNegRange = (1.0, 1.0)
    """How long it lasts, s."""
    probability: Annotated[float, Field(ge=0, le=1)] = 1.0
    """Chance that the fault happens in an episode."""

    @model_validator(mode="before")
    @classmethod
    def _scalars(cls, data: object) -> object:
        if isinstance(data, dict):  # only the range fields take scalars
            return {k: as_range(v) if k in cls._ranges else v for k, v in data.items()}
        return data

    @model_validator(mode="after")
    def _ordered(self) -> _FaultSpec:
        for name in self._ranges:
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name}: low {lo} exceeds high {hi}")
        return self


class CameraBlackoutFault(_FaultSpec):
    """The camera delivers black frames (the stream goes on: new frames, every pixel 0)."""

    kind: Literal["camera_blackout"]


class FrozenFrameFault(_FaultSpec):
    """The video freezes: every frame delivered repeats the one delivered at the onset, pixel for pixel,
    while new frames keep arriving (a decoder that shows its last picture)."""

    kind: Literal["frozen_frame"]


class DetectorOutageFault(_FaultSpec):
    """The drone detector returns no boxes (a policy that runs one)."""

    kind: Literal["detector_outage"]


class FalsePositivesFault(_FaultSpec):
    """The drone detector returns extra, false boxes: each stays where it appeared (a persistent false
    detection, jittering by a few pixels per frame), with a confidence drawn once."""

    kind: Literal["false_positives"]
    _ranges: ClassVar[tuple[str, ...]] = ("onset", "duration", "size_px", "confidence")
    boxes: Annotated[int, Field(ge=1, le=20)] = 1
    """False boxes per frame."""
    size_px: tuple[PositiveFloat, PositiveFloat] = (40.0, 160.0)
    """Width of each false box, px at 720 px image height (scaled to the rendered height); its height is
    0.4-1 times its width."""
    confidence: tuple[Annotated[float, Field(gt=0, le=1)], Annotated[float, Field(gt=0, le=1)]] = (0.55, 0.95)
    """Confidence of each false box."""


class PnpLossFault(_FaultSpec):
    """The self-localisation gets no fix from the tags (the policy dead-reckons)."""

    kind: Literal["pnp_loss"]


class ImuBiasFault(_FaultSpec):
    """A step bias on the IMU: its velocity (horizontal, random direction) and attitude (each of roll,
    pitch and yaw, random sign) read off by the drawn amounts for ``duration``."""

    kind: Literal["imu_bias"]
    _ranges: ClassVar[tuple[str, ...]] = ("onset", "duration", "velocity_bias", "attitude_bias")
    velocity_bias: NonNegRange = (0.05, 0.2)
    """Magnitude of the body-velocity bias, m/s."""
    attitude_bias: NonNegRange = (0.0, 0.05)
    """Magnitude of each attitude angle's bias, rad."""


class TofDropoutFault(_FaultSpec):
    """The downward range sensor has no return: it reads its range limit (``RANGE_MAX``, 10 m)."""

    kind: Literal["tof_dropout"]


class CommandLossFault(_FaultSpec):
    """The drone's commands are not delivered: its firmware flies on with the last ``rc`` it received
    (the Tello SDK's ``rc`` sets the sticks until the next one)."""

    kind: Literal["command_loss"]


class GustFault(_FaultSpec):
    """A discrete gust: a horizontal wind of ``speed`` peak from a random direction, with the
    "1 - cosine" profile of the MIL-F-8785C discrete gust over ``duration``, for every drone."""

    kind: Literal["gust"]
    _ranges: ClassVar[tuple[str, ...]] = ("onset", "duration", "speed")
    speed: NonNegRange = (4.0, 8.0)
    """Peak gust speed, m/s."""


FaultSpec = Annotated[
    CameraBlackoutFault
    | FrozenFrameFault
    | DetectorOutageFault
    | FalsePositivesFault
    | PnpLossFault
    | ImuBiasFault
    | TofDropoutFault
    | CommandLossFault
    | GustFault,
    Field(discriminator="kind"),
]
"""One fault of a scenario (``kind`` selects which)."""

FAULT_SWEEP = "scenario.faults"
"""The sweep key that flies one of the scenario's faults per cell."""
NO_FAULT = "none"
"""The sweep value of ``scenario.faults`` that flies a cell without any of the scenario's faults."""
SENSORS_SWEEP = "scenario.sensors"
"""The sweep key that flies each cell with one sensor setting (``world``, ``ideal``, ``documented``)."""
SensorSetting = Literal["world", "ideal", "documented"]
SENSOR_SETTINGS: tuple[SensorSetting, ...] = get_args(SensorSetting)


class ScenarioSpec(_Range):
    """What varies from episode to episode (each ``[low, high]`` drawn uniformly per episode; a scalar is
    fixed). Applied by the environment on :meth:`reset`; the world file gives the nominal scene."""

    level1_takeoff_delay: NonNegRange = (0.0, 0.0)
    """The highest-priority drone's motors are held off (its actions ignored) this long after the start,
    s (Level I's, in the paper)."""
    start_jitter: dict[str, StartJitterSpec] = {}
    """Drone name -> its start jitter (names are checked against the world by the environment)."""
    wind_speed: NonNegRange = (0.0, 0.0)
    """Steady horizontal wind added to the world's, m/s, from a uniformly random direction."""
    gust_std: NonNegRange | None = None
    """Gust strength, m/s; ``None`` keeps the world's."""
    image_noise_std: NonNegRange | None = None
    """Pixel noise of both cameras, grey levels; ``None`` keeps the world's camera effects."""
    image_latency: NonNegRange = (0.0, 0.0)
    """Delay of both image streams (capture to delivery), s."""
    camera_rate_hz: dict[str, Annotated[float, Field(gt=0, le=240)]] = {}
    """Drone name -> override of its camera's frame rate, Hz."""
    occluder: OccluderSpec | None = None
    """A pillar in front of the tag board, drawn per episode (:class:`OccluderSpec`); ``None``: none."""
    sensors: SensorSetting = "world"
    """Sensor errors of every drone: ``world`` as each drone's ``sensors`` says, ``ideal`` none,
    ``documented`` every model of its airframe at the documented values (:meth:`SensorsSpec.documented`).
    An experiment may sweep it (``scenario.sensors: [ideal, documented]``)."""
    faults: dict[str, FaultSpec] = {}
    """Name -> a fault to inject (:class:`_FaultSpec`); every one listed may happen in an episode. An
    experiment's ``sweep`` key ``scenario.faults`` flies one of them per cell instead (or ``none``)."""

    @field_validator("faults", mode="after")
    @classmethod
    def _fault_names(cls, faults: dict[str, object]) -> dict[str, object]:
        if NO_FAULT in faults:
            raise ValueError(f"{NO_FAULT!r} names no fault (it is the sweep's value for none)")
        return faults

    def only(self, fault: str) -> ScenarioSpec:
        """This scenario with only the fault named ``fault`` (:data:`NO_FAULT`: none of them)."""
        if fault != NO_FAULT and fault not in self.faults:
            raise ValueError(f"no fault {fault!r} in the scenario (faults: {sorted(self.faults)})")
        keep = {} if fault == NO_FAULT else {fault: self.faults[fault]}
        return self.model_copy(update={"faults": keep})

    @model_validator(mode="before")
    @classmethod
    def _scalars(cls, data: object) -> object:
        if isinstance(data, dict):  # only the range fields take scalars; the dicts stay as they are
            keys = ("level1_takeoff_delay", "wind_speed", "gust_std", "image_noise_std", "image_latency")
            return {k: as_range(v) if k in keys else v for k, v in data.items()}
        return data
