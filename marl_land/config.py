"""Validated specifications of the files users write: worlds, agent files and experiments.

Every file is YAML, parsed into a pydantic model with ``extra="forbid"``, so a typo is an error rather
than a silently ignored key. :func:`load_world` turns any problem into one ``ValueError`` line of the form
``<file>: <field.path>: <what is wrong>``.

Conventions used by every field below:

* Lengths in metres, angles in radians (``*_deg`` fields are degrees), times in seconds, rates in Hz.
* ``position`` is in the world frame (ENU, z up). ``rpy`` is roll, pitch, yaw (extrinsic x-y-z, as
  PyBullet's ``getQuaternionFromEuler``).
* A *tag* or *board* frame has x to the right and y up as seen by a viewer facing the printed side and
  z out of the printed side. ``rpy = [0, 0, 0]`` therefore lies flat on the ground facing up;
  ``rpy = [pi/2, 0, 0]`` stands upright facing -y.
* ``tag_size`` / ``size`` of a tag is the edge of its **black square** (the AprilTag convention, see
  :mod:`marl_land.sim.tags`), not the printed sheet with its white quiet zone.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from marl_land import assets
from marl_land.yaml_io import load_yaml

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
FiniteVec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class _Spec(BaseModel):
    """Base of every spec: unknown keys are errors, instances are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------------------------------- physics
class WindSpec(_Spec):
    """Steady wind plus gusts (world frame, m/s)."""

    steady: FiniteVec3 = (0.0, 0.0, 0.0)
    gust_std: NonNegFloat = 0.0
    """Standard deviation of each horizontal gust component, m/s (vertical gusts get half)."""
    gust_time_constant: PositiveFloat = 2.0
    """Correlation time of the gusts (Ornstein-Uhlenbeck process), s."""


class EffectsSpec(_Spec):
    """Which aerodynamic effects beyond rotor thrust and torque are simulated."""

    drag: bool = True
    ground_effect: bool = True
    downwash: bool = True


class PhysicsSpec(_Spec):
    physics_hz: Annotated[int, Field(ge=60, le=2000)] = 240
    control_hz: Annotated[int, Field(ge=1, le=500)] = 48
    force_update: Literal["control", "physics"] = "control"
    """How often rotor and aerodynamic forces are recomputed. ``"control"``: once per control period,
    held by PyBullet through the ``physics_hz / control_hz`` rigid-body sub-steps, with the motor lag
    averaged exactly over the period (the default: 3-4x faster). ``"physics"``: every physics step."""
    gravity: PositiveFloat = 9.81
    air_density: PositiveFloat = 1.225
    effects: EffectsSpec = EffectsSpec()
    wind: WindSpec = WindSpec()

    @model_validator(mode="after")
    def _rates_divide(self) -> PhysicsSpec:
        if self.physics_hz % self.control_hz:
            raise ValueError(
                f"physics_hz ({self.physics_hz}) must be a multiple of control_hz ({self.control_hz})"
            )
        return self


# ------------------------------------------------------------------------------------------ scene items
class TagSpec(_Spec):
    """One AprilTag. ``size`` is the edge of the black square in metres."""

    id: Annotated[int, Field(ge=0, le=586)]
    size: PositiveFloat
    position: FiniteVec3
    rpy: FiniteVec3 = (0.0, 0.0, 0.0)


class BoardSpec(_Spec):
    """A white rigid board that tags are stuck on. ``position`` is the centre of its front face."""

    size: tuple[PositiveFloat, PositiveFloat, PositiveFloat]
    """Width (board x), height (board y) and thickness (behind the face), m."""
    position: FiniteVec3
    rpy: FiniteVec3 = (0.0, 0.0, 0.0)
    color: tuple[float, float, float] = (0.95, 0.95, 0.95)


class PadSpec(_Spec):
    """A landing pad: a flat tile on the ground with one tag at its centre (Level I's, in the paper)."""

    kind: Literal["pad"] = "pad"
    position: FiniteVec3
    """Centre of the pad's base on the ground, m."""
    size: tuple[PositiveFloat, PositiveFloat] = (0.6, 0.6)
    thickness: Annotated[float, Field(gt=0, le=0.05)] = 0.005
    tag_id: Annotated[int, Field(ge=0, le=586)] = 6
    tag_size: PositiveFloat = 0.3
    yaw: FiniteFloat = 0.0


class ZoneSpec(_Spec):
    """A landing zone: a marked disc on the ground (Level II's, beside the pad, in the paper)."""

    kind: Literal["zone"] = "zone"
    position: FiniteVec3
    radius: PositiveFloat = 0.25


SiteSpec = Annotated[PadSpec | ZoneSpec, Field(discriminator="kind")]
"""A drone's landing site: ``kind: pad`` (a tile with a tag, landed on by tag following) or ``kind: zone``
(a marked disc, reached by dead reckoning and PnP)."""

ROLES = ("level_1", "level_2")
"""The kinds of drone a policy can fly. ``level_1``: lands on a tag pad by tag following, watching no one
(the paper's Level I); ``level_2``: lands in a zone and waits for the higher-priority drones it sees (the
paper's Level II). A drone's role follows from its site: a pad is flown by a ``level_1`` agent, a zone by a
``level_2`` agent."""


class MountSpec(_Spec):
    """Where a camera sits on its drone, in the body frame (FLU).

    ``rpy`` rotates the optical frame away from a front camera: with ``rpy = [0, 0, 0]`` the camera looks
    along body +x with the image's right along body -y; ``rpy = [0, pi/2, 0]`` looks straight down with
    the top of the image towards body +x.
    """

    position: FiniteVec3 = (0.0, 0.0, 0.0)
    rpy: FiniteVec3 = (0.0, 0.0, 0.0)


class ImageEffectsSpec(_Spec):
    """Sensor realism applied to every rendered frame (see :class:`marl_land.sim.camera.ImageEffects`)."""

    noise_std: Annotated[float, Field(ge=0, le=128)] = 0.0
    """Gaussian pixel noise, grey levels (0-255 scale)."""
    blur_sigma_px: Annotated[float, Field(ge=0, le=50)] = 0.0
    """Gaussian blur (defocus, motion), pixels of the rendered image."""
    exposure: Annotated[float, Field(gt=0, le=10)] = 1.0
    """Multiplicative gain (< 1 under-exposed, > 1 over-exposed)."""


class CameraSpec(_Spec):
    """A pinhole camera: nominal sensor resolution and field of view, and the size actually rendered."""

    resolution: tuple[Annotated[int, Field(ge=8, le=8192)], Annotated[int, Field(ge=8, le=8192)]]
    """Nominal width, height in pixels (what the real camera delivers; calibrations refer to it)."""
    fov_deg: Annotated[float, Field(gt=1, lt=179)]
    fov_axis: Literal["diagonal", "horizontal", "vertical"] = "diagonal"
    render_resolution: (
        tuple[Annotated[int, Field(ge=8, le=8192)], Annotated[int, Field(ge=8, le=8192)]] | None
    ) = None
    """Rendered width, height (intrinsics scaled to it); ``None`` renders at ``resolution``."""
    grayscale: bool = False
    rate_hz: Annotated[float, Field(gt=0, le=240)] = 30.0
    near: PositiveFloat = 0.02
    far: PositiveFloat = 50.0
    mount: MountSpec = MountSpec()
    effects: ImageEffectsSpec = ImageEffectsSpec()

    @model_validator(mode="after")
    def _consistent(self) -> CameraSpec:
        if self.far <= self.near:
            raise ValueError(f"far ({self.far}) must exceed near ({self.near})")
        if self.render_resolution is not None:
            (w, h), (rw, rh) = self.resolution, self.render_resolution
            if abs(rw / rh - w / h) > 0.01 * (w / h):
                raise ValueError(
                    f"render_resolution {rw}x{rh} must keep the aspect ratio of resolution {w}x{h}"
                )
        return self


# --------------------------------------------------------------------------------------------- sensors
# Errors of the sensors a policy reads (marl_land.envs.sensor_models applies IMU, range and barometer
# errors, marl_land.envs.video_link the video link and motion blur, marl_land.sim.estimator the firmware's
# drifting position estimate). Each model is off (ideal) unless given; each field's default
# is the documented figure of the part named in its docstring or, where the drone's part is not published,
# an assumption, marked as such. ``SensorsSpec.documented(airframe)`` turns on every model the airframe has.
DEG = math.pi / 180.0


class ImuSpec(_Spec):
    """Errors of the ``"imu"`` observation's attitude and body rates (the firmware's estimator).

    Gyro figures are the Bosch BMI160's (the IMU of Intel's Aero platform, whose compute board a QDrone
    carries; the Tello's IMU part is not published, so it is assumed to be of the same consumer-MEMS
    class).
    """

    gyro_noise_density: NonNegFloat = 0.007 * DEG
    """White rate noise, rad/s/sqrt(Hz) (BMI160 datasheet: 0.007 deg/s/sqrt(Hz)); the per-sample standard
    deviation is this times sqrt(sample rate)."""
    gyro_bias_std: NonNegFloat = 0.1 * DEG
    """Residual rate bias after the firmware's at-rest calibration, rad/s, drawn per episode and axis
    (assumption: the BMI160's +-3 deg/s zero-rate offset is calibrated out at power-on to about 0.1 deg/s)."""
    gyro_bias_walk: NonNegFloat = 0.0005 * DEG
    """Bias random walk, rad/s/sqrt(s) (assumption: consumer-MEMS class; the datasheet gives none)."""
    tilt_error_std: NonNegFloat = 0.5 * DEG
    """Roll and pitch error of the attitude estimator (gyro + accelerometer fusion), rad, a first-order
    Gauss-Markov process (assumption: a complementary filter's error under the accelerations of
    indoor flight)."""
    tilt_error_time: PositiveFloat = 5.0
    """Correlation time of the roll and pitch error, s (assumption)."""
    yaw_drift: bool = True
    """Yaw is the integrated z rate with its bias (no magnetometer heading indoors), so it drifts."""
    velocity_noise_std: NonNegFloat = 0.03
    """White noise on the reported horizontal body velocity, m/s per sample (assumption: optical-flow
    velocity at 1 m height). Its drift is the position estimate's (:class:`PositionEstimateSpec`)."""
    vertical_velocity_noise_std: NonNegFloat = 0.01
    """White noise on the reported vertical velocity, m/s per sample (assumption: ToF and barometer
    fused, smoother than flow)."""


class RangeSpec(_Spec):
    """The downward time-of-flight range sensor behind ``"height"``.

    The Tello's ToF part is not published: figures of ST's VL53L1X (datasheet DS12385), a sensor of its
    class, are assumed. A reading it cannot make reads :data:`~marl_land.sim.world.RANGE_MAX` (no return),
    as a ToF dropout fault does.
    """

    noise_std: NonNegFloat = 0.005
    """Ranging noise, m (1 sigma; VL53L1X: about 5 mm repeatability)."""
    noise_fraction: NonNegFloat = 0.01
    """Noise growing with range, fraction of it (VL53L1X: ranging error within about 1-3 % of range)."""
    min_range: NonNegFloat = 0.0
    """Closer than this it reads this, m. The VL53L1X's 4 cm are from its face; readings here are from the
    lowest collider, and the sensor sits higher than that on both airframes, so 0 (assumption)."""
    max_range: PositiveFloat = 4.0
    """Beyond this no return, m (VL53L1X long-distance mode, dark: 4 m)."""
    fov_deg: Annotated[float, Field(ge=0, lt=90)] = 27.0
    """Full cone of the footprint, deg (VL53L1X: 27 deg); its centre and four rays on its rim are cast."""
    edge_tolerance: PositiveFloat = 0.1
    """A footprint that is not one plane by more than this fraction of the range (an edge, a step, another
    drone under part of it) gives a mixed return, which reads invalid (assumption: the sensor flags a
    mixed return rather than averaging it)."""
    dropout_prob: Annotated[float, Field(ge=0, le=1)] = 0.01
    """Chance that a reading gives no return, per sample (assumption)."""


class BaroSpec(_Spec):
    """The barometer behind ``"baro"`` (pressure altitude above the take-off point, m).

    Figures of the TE MS5611 (the barometer of Intel's Aero platform; the Tello's part is not published
    and is assumed of the same class)."""

    noise_std: NonNegFloat = 0.1
    """White altitude noise, m (MS5611: 0.012 mbar RMS at OSR 4096, about 0.10 m)."""
    drift_walk: NonNegFloat = 0.01
    """Random walk of the reference (room pressure, sensor temperature), m/sqrt(s) (assumption: 0.3 m
    over 15 minutes of flight)."""


class PositionEstimateSpec(_Spec):
    """The firmware's horizontal position and velocity estimate from downward optical flow (the Tello's
    vision positioning system). The firmware holds and tracks the *estimate*, so the drone drifts; the
    ``"imu"`` velocity is the same estimate.

    The error is a leaky integral of a Gauss-Markov velocity error: stationary spread ``drift_std`` at
    ``height_ref``, proportional to height above it (flow measures angle; height scales it).
    """

    drift_std: NonNegFloat = 0.15
    """Stationary standard deviation of the horizontal position error at ``height_ref``, m (DJI's Tello
    spec: hovering accuracy +-0.3 m horizontal with vision positioning, read as 2 sigma)."""
    velocity_time: PositiveFloat = 2.0
    """Correlation time of the velocity error, s (assumption)."""
    position_time: PositiveFloat = 20.0
    """Time over which the position error is pulled back (the flow tracks features it can re-find), s
    (assumption)."""
    height_ref: PositiveFloat = 1.0
    """Height at which ``drift_std`` holds, m; below ``min_height`` the error scales as at it."""
    min_height: PositiveFloat = 0.3
    """Lower edge of the vision positioning range, m (DJI's Tello spec: 0.3-6 m)."""


class VideoLinkSpec(_Spec):
    """The video link between camera and policy: the Tello's Wi-Fi H.264 stream.

    Applied to the rendered frame in this order: H.264 encode and decode at the bitrate (scaled to the
    render size), then loss of frames in bursts, then a latency per frame.
    """

    bitrate_kbps: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = 3000.0
    """H.264 bitrate at the camera's nominal resolution, kbit/s; ``None`` skips the codec (assumption: DJI
    does not publish the Tello stream's; 3 Mbit/s at 960x720 30 fps, the figure the Tello twin's stream
    uses, :data:`marl_land.tello.video.BITRATE`)."""
    gop: Annotated[int, Field(ge=1, le=600)] = 30
    """Frames between key frames."""
    drop_prob: Annotated[float, Field(ge=0, le=1)] = 0.02
    """Chance that a frame is lost outside a burst (assumption)."""
    burst_prob: Annotated[float, Field(ge=0, le=1)] = 0.005
    """Chance per frame that a loss burst starts (assumption: Wi-Fi interference)."""
    burst_frames: Annotated[float, Field(ge=1, le=300)] = 10.0
    """Mean length of a loss burst, frames (geometric; assumption)."""
    latency: NonNegFloat = 0.12
    """Mean capture-to-policy delay, s (assumption: 100-150 ms of encode, Wi-Fi and decode reported for
    the Tello stream); added to the scenario's ``image_latency``."""
    jitter: NonNegFloat = 0.02
    """Standard deviation of the delay per frame, s (frames never overtake each other; assumption)."""


class MotionBlurSpec(_Spec):
    """Blur of the image during the exposure from the camera's rotation (a line kernel along the image
    motion at the image centre)."""

    exposure: Annotated[float, Field(ge=0, le=0.1)] = 0.008
    """Exposure time, s (assumption: indoor auto-exposure; the OV7251 and the Tello's sensor publish
    none)."""


class SensorsSpec(_Spec):
    """Which sensor errors a drone has; each ``None`` is ideal (the truth, as the first version had)."""

    imu: ImuSpec | None = None
    range: RangeSpec | None = None
    baro: BaroSpec | None = None
    position_estimate: PositionEstimateSpec | None = None
    video: VideoLinkSpec | None = None
    motion_blur: MotionBlurSpec | None = None

    @classmethod
    def documented(cls, airframe: str) -> SensorsSpec:
        """Every model the airframe's drone has, at the documented values: a Tello has all of them; the
        QDrone-like ``level1_quad`` has its IMU, range sensor, barometer and motion blur, but no flow
        positioning (the paper's lab gives it motion capture) and no video link (its camera is wired to
        its onboard computer)."""
        if airframe == "tello":
            return cls(
                imu=ImuSpec(),
                range=RangeSpec(),
                baro=BaroSpec(),
                position_estimate=PositionEstimateSpec(),
                video=VideoLinkSpec(),
                motion_blur=MotionBlurSpec(),
            )
        return cls(imu=ImuSpec(), range=RangeSpec(), baro=BaroSpec(), motion_blur=MotionBlurSpec())

    @property
    def ideal(self) -> bool:
        """No model is on."""
        return all(getattr(self, f) is None for f in type(self).model_fields)


class StartSpec(_Spec):
    position: FiniteVec3
    """World position of the body origin, m; z = 0 starts the drone resting on the ground."""
    yaw: FiniteFloat = 0.0


class DroneSpec(_Spec):
    """One drone of a world: its airframe, start, camera, landing site and priority."""

    airframe: str
    """Name of a URDF in ``worlds/models/`` (without ``.urdf``)."""
    start: StartSpec
    camera: CameraSpec
    site: SiteSpec
    """Where this drone lands (its pad or zone)."""
    sensors: SensorsSpec = SensorsSpec()
    """Errors of the drone's sensors (:class:`SensorsSpec`); the default is ideal."""
    priority: Annotated[int, Field(ge=1)] | None = None
    """1 is the highest. ``None``: the drone's place in the world file's list (1-based). Priorities are
    distinct and follow the list: a drone waits for every drone above it."""

    @property
    def role(self) -> str:
        """The kind of policy that flies this drone (:data:`ROLES`): from the kind of its site."""
        return "level_1" if self.site.kind == "pad" else "level_2"

    @field_validator("airframe")
    @classmethod
    def _airframe_ships(cls, name: str) -> str:
        assets.model_path(f"{name}.urdf")  # ValueError listing the shipped airframes
        return name


class WorldSpec(_Spec):
    """A complete scene: physics settings, fiducials, and the drones in priority order, each with its
    landing site.

    The paper's two-drone worlds may still give ``pad:`` and ``zone:`` at the top level (the first version's
    format): they become the sites of ``drones.level_1`` and ``drones.level_2``.
    """

    name: str
    description: str = ""
    physics: PhysicsSpec = PhysicsSpec()
    renderer: Literal["auto", "gl", "tiny", "egl"] = "auto"
    """Camera renderer (:mod:`marl_land.sim.renderer`): ``gl`` (OpenGL on a headless EGL context, GPU or Mesa
    llvmpipe), ``tiny`` (PyBullet's TinyRenderer, the reference), ``egl`` (PyBullet's EGL plugin), or
    ``auto``: ``gl`` where a context can be made, else ``tiny`` with one warning. ``MARL_LAND_RENDERER``
    overrides it."""
    tag_family: Literal["tag36h11"] = "tag36h11"
    floor_color: tuple[float, float, float] = (0.55, 0.55, 0.52)
    tags: list[TagSpec] = []
    boards: list[BoardSpec] = []
    drones: dict[Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]*$", max_length=32)], DroneSpec]
    """Drone name (the agent's name in the environment) -> drone, highest priority first."""
    flight_area: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat] | None = None
    """``[x_min, x_max, y_min, y_max]`` (m, world frame) that mission plans keep to (a geofence clear of
    boards and walls); ``None``: unbounded."""

    @model_validator(mode="before")
    @classmethod
    def _paper_sites(cls, data: object) -> object:
        """The first version's ``pad:`` / ``zone:`` keys: the sites of ``level_1`` and ``level_2``."""
        if not isinstance(data, dict) or ("pad" not in data and "zone" not in data):
            return data
        data = dict(data)
        drones = dict(data.get("drones") or {})
        for key, name, kind in (("pad", "level_1", "pad"), ("zone", "level_2", "zone")):
            if key not in data:
                continue
            site = data.pop(key)
            if isinstance(drones.get(name), dict) and "site" not in drones[name]:
                drones[name] = {**drones[name], "site": {"kind": kind, **(site or {})}}
            else:
                raise ValueError(f"{key}: top-level {key} needs drones.{name} without a site of its own")
        data["drones"] = drones
        return data

    @model_validator(mode="after")
    def _consistent(self) -> WorldSpec:
        if len(self.drones) < 2:
            raise ValueError("drones: a world needs at least two drones")
        names = list(self.drones)
        ids = [t.id for t in self.tags] + [
            d.site.tag_id for d in self.drones.values() if d.site.kind == "pad"
        ]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"tag ids must be unique (pad tags included); repeated: {dup}")
        given = [d.priority for d in self.drones.values()]
        if any(g is not None for g in given) and (
            any(g is None for g in given) or any(b <= a for a, b in zip(given, given[1:], strict=False))
        ):
            raise ValueError(
                "drones: priorities must be given for every drone or none, and increase down the list "
                f"(the list is the priority order); got {dict(zip(names, given, strict=True))}"
            )
        for name, d in self.drones.items():
            site = d.site
            if site.kind == "pad" and site.tag_size >= min(site.size):
                raise ValueError(f"drones.{name}.site.tag_size must be smaller than the pad")
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                sa, sb = self.drones[a].site, self.drones[b].site
                if math.dist(sa.position[:2], sb.position[:2]) < _site_radius(sa) + _site_radius(sb):
                    raise ValueError(f"drones.{b}.site overlaps drones.{a}.site: move one or shrink it")
                if math.dist(self.drones[a].start.position, self.drones[b].start.position) < 0.3:
                    raise ValueError(f"drones.{a}.start and drones.{b}.start are closer than 0.3 m")
        if self.flight_area is not None:
            x0, x1, y0, y1 = self.flight_area
            if x0 >= x1 or y0 >= y1:
                raise ValueError("flight_area must be [x_min, x_max, y_min, y_max] with min < max")
            for name, d in self.drones.items():
                x, y, _ = d.site.position
                if not (x0 <= x <= x1 and y0 <= y <= y1):
                    raise ValueError(f"drones.{name}.site.position lies outside flight_area")
        return self

    @property
    def names(self) -> list[str]:
        """The drone names, highest priority first."""
        return list(self.drones)

    @property
    def priority(self) -> dict[str, int]:
        """Drone name -> priority (1: highest)."""
        return {n: d.priority or i + 1 for i, (n, d) in enumerate(self.drones.items())}

    def site(self, name: str) -> PadSpec | ZoneSpec:
        """The landing site of drone ``name``."""
        return self.drones[name].site

    def higher(self, name: str) -> list[str]:
        """The drones of higher priority than ``name`` (highest first)."""
        names = self.names
        return names[: names.index(name)]

    def lower(self, name: str) -> list[str]:
        """The drones of lower priority than ``name``."""
        names = self.names
        return names[names.index(name) + 1 :]


def _site_radius(site: PadSpec | ZoneSpec) -> float:
    """How far a site reaches from its centre for the overlap check, m (a pad: half its shorter side)."""
    return min(site.size) / 2 if site.kind == "pad" else site.radius


# -------------------------------------------------------------------------------------------- scenario
def _as_range(value: object) -> object:
    """A scalar ``v`` means the fixed range ``[v, v]``."""
    return (value, value) if isinstance(value, int | float) and not isinstance(value, bool) else value


class _Range(_Spec):
    """Base of specs whose fields are uniform ranges ``[low, high]`` (a scalar fixes the value)."""

    @model_validator(mode="before")
    @classmethod
    def _scalars(cls, data: object) -> object:
        if isinstance(data, dict):
            return {k: _as_range(v) for k, v in data.items()}
        return data

    @model_validator(mode="after")
    def _ordered(self) -> _Range:
        for name, value in self:
            if isinstance(value, tuple) and len(value) == 2 and value[0] > value[1]:
                raise ValueError(f"{name}: low {value[0]} exceeds high {value[1]}")
        return self


NonNegRange = tuple[NonNegFloat, NonNegFloat]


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
            return {k: _as_range(v) if k != "probability" else v for k, v in data.items()}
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
            return {k: _as_range(v) if k in cls._ranges else v for k, v in data.items()}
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
SENSOR_SETTINGS = ("world", "ideal", "documented")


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
    sensors: Literal[SENSOR_SETTINGS] = "world"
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
            return {k: _as_range(v) if k in keys else v for k, v in data.items()}
        return data


class RewardSpec(_Spec):
    """Reward weights of the landing environment (see :mod:`marl_land.envs.landing` for the terms)."""

    progress: FiniteFloat = 1.0
    """Per metre of 3D distance gained towards the own landing site."""
    landed_on_target: FiniteFloat = 10.0
    landed_off_target: FiniteFloat = -2.0
    crash: FiniteFloat = -10.0
    """Crash or leaving the arena."""
    contact: FiniteFloat = -5.0
    """Each new contact between the two drones (both get it)."""
    intrusion: FiniteFloat = -1.0
    """Per second Level II spends inside Level I's safety cylinder while Level I is airborne."""
    time: FiniteFloat = -0.05
    """Per second, until the drone is down."""
    safety_radius: PositiveFloat = 0.6
    """Horizontal radius of Level I's safety cylinder, m (its span 0.38 m plus a downwash margin)."""
    safety_above: NonNegFloat = 0.5
    """The cylinder reaches from the ground to this far above Level I, m (its downwash acts below it)."""


# ---------------------------------------------------------------------------------------------- agents
class AgentSpec(_Spec):
    """An agent file: which policy flies which role, with which parameters.

    ``params`` are validated by the policy's own parameter model (its errors are reported with the
    ``params.`` prefix and this file's name); ``calibration`` is a calibration file relative to
    ``agents/`` (or absolute), giving the intrinsics the policy is built with.
    """

    policy: str
    role: Literal["level_1", "level_2"]
    calibration: str | None = None
    params: dict = {}
    source: str = ""
    """The file this spec was loaded from (filled in by :func:`load_agent`)."""

    def calibration_path(self) -> Path | None:
        """Absolute path of the calibration file, or ``None``; a missing file is a ``ValueError``."""
        if self.calibration is None:
            return None
        path = Path(self.calibration).expanduser()
        if not path.is_absolute():
            path = assets.data_dir("agents") / path
        if not path.is_file():
            raise ValueError(f"{self.source or '<agent>'}: calibration: file not found: {path}")
        return path


# ---------------------------------------------------------------------------------------------- loading
def _format_error(source: str, err: ValidationError, prefix: str = "") -> str:
    first = err.errors()[0]
    loc = ".".join(str(part) for part in first["loc"])
    msg = first["msg"].removeprefix("Value error, ")
    more = f" (+{err.error_count() - 1} more)" if err.error_count() > 1 else ""
    # Cross-field checks (model validators) have no location: their messages name the fields themselves.
    where = f"{prefix}{loc}: " if loc else prefix.rstrip(".") + ": " if prefix else ""
    return f"{source}: {where}{msg}{more}"


def read_yaml(path: Path) -> dict:
    """Parse a YAML mapping within :mod:`marl_land.yaml_io`'s bounds; any problem -> one ``ValueError`` line
    naming the file."""
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def parse_world(data: dict, source: str = "<world>") -> WorldSpec:
    """Validate an already-parsed world mapping (``source`` names it in errors)."""
    try:
        return WorldSpec.model_validate(data)
    except ValidationError as err:
        raise ValueError(_format_error(source, err)) from None


def load_world(name_or_path: str | Path) -> WorldSpec:
    """Load a world by shipped name (``"paper_lab"``) or by path, validated.

    A world file may start from another: ``extends: paper_lab`` (a shipped name, or a path relative to the
    file) takes that world and overrides what the file gives. Mappings merge key by key, to any depth
    (``drones: {level_2: {start: {position: [...]}}}`` moves one drone's start and keeps the rest);
    any other value, lists included, replaces the base's.

    Raises:
        ValueError: one line naming the file and the field path of the first problem.
    """
    path = assets.resolve("worlds", name_or_path)
    return parse_world(_world_data(path, ()), str(path))


def _world_data(path: Path, chain: tuple[Path, ...]) -> dict:
    """A world file's mapping with its ``extends`` chain merged in (base first)."""
    data = read_yaml(path)
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str) or not base:
        raise ValueError(f"{path}: extends: expected a world name or file, got {base!r}")
    relative = path.parent / base
    try:
        base_path = relative.resolve() if relative.is_file() else assets.resolve("worlds", base)
    except ValueError as err:
        raise ValueError(f"{path}: extends: {err}") from None
    if base_path in (*chain, path):
        loop = " -> ".join(p.name for p in (*chain, path, base_path))
        raise ValueError(f"{path}: extends: {base!r} closes a cycle ({loop})")
    return _merged(_world_data(base_path, (*chain, path)), data)


def _merged(base: dict, override: dict) -> dict:
    """``base`` with ``override``'s keys: mappings merged recursively, every other value replaced."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def load_agent(name_or_path: str | Path) -> AgentSpec:
    """Load an agent file by shipped name (``"level1_tag_follower"``) or by path, validated.

    Raises:
        ValueError: one line naming the file and the field path of the first problem.
    """
    path = assets.resolve("agents", name_or_path)
    data = read_yaml(path)
    try:
        return AgentSpec.model_validate({**data, "source": str(path)})
    except ValidationError as err:
        raise ValueError(_format_error(str(path), err)) from None


def validate_params(model: type[BaseModel], agent: AgentSpec) -> BaseModel:
    """Validate an agent's ``params`` with a policy's parameter model; errors name the file and field."""
    try:
        return model.model_validate(agent.params)
    except ValidationError as err:
        raise ValueError(_format_error(agent.source or "<agent>", err, prefix="params.")) from None


# ----------------------------------------------------------------------------------------- experiments
class EnvOptionsSpec(_Spec):
    """Environment options of an experiment (see :mod:`marl_land.envs.landing`)."""

    render_cameras: bool = True
    reward: RewardSpec = RewardSpec()


class ExperimentSpec(_Spec):
    """An experiment file: a world, an agent file per drone, the scenario, episodes and seed.

    ``agents`` maps each drone of the world (by name) to an agent file. A drone may list several: each is
    a *policy* of the experiment, flown on the same episodes (same seeds, same scenarios). When several
    drones list agent files, the lists have one length and are read side by side: policy ``k`` flies the
    ``k``-th file of every such drone (two Tellos flying the same rule). ``sweep`` maps
    ``"<drone>.<param>"`` to a list of values; every combination is a cell, crossed with the policies.
    ``params`` fixes agent parameters for all episodes (same ``"<drone>.<param>"`` keys as the sweep, or
    nested ``{drone: {param: value}}``). Drone names are checked against the world when it is loaded.
    """

    name: str = ""
    """Defaults to the file's stem."""
    description: str = ""
    world: str = "paper_lab"
    agents: dict[str, str | list[str]]
    episodes: Annotated[int, Field(ge=1, le=100_000)] = 1
    seed: Annotated[int, Field(ge=0)] = 0
    """Episode ``i`` is seeded with ``seed + i`` for every policy and sweep cell."""
    max_time: Annotated[float, Field(gt=0, le=3600)] = 90.0
    """Simulated seconds before an episode is truncated."""
    scenario: ScenarioSpec = ScenarioSpec()
    params: dict[str, object] = {}
    sweep: dict[str, list[FiniteFloat | int | str | bool]] = {}
    env: EnvOptionsSpec = EnvOptionsSpec()
    video: bool = True
    """Write an MP4 of episode 0 of each policy (overview beside Level II's annotated camera)."""
    video_fps: Annotated[float, Field(gt=0, le=60)] = 10.0
    expect: dict[str, object] = {}
    """Thresholds on the summary metrics, for every policy or per policy (:mod:`marl_land.expectations`);
    a run of a file with expectations checks them and exits 1 when one fails."""
    paper_timeline: bool = False
    """Set the paper's flight timeline (Level I seen at 11 s, landing decided at 37 s) beside episode 0's."""
    notes: str = ""
    """Text added under the timeline in ``summary.md`` (e.g. where and why the run differs from the paper)."""

    @field_validator("params", mode="after")
    @classmethod
    def _flatten(cls, params: dict[str, object]) -> dict[str, object]:
        flat: dict[str, object] = {}
        for key, value in params.items():
            if isinstance(value, dict):
                flat.update({f"{key}.{k}": v for k, v in value.items()})
            else:
                flat[key] = value
        for key in flat:
            _role_param(key)
        return flat

    @field_validator("sweep", mode="after")
    @classmethod
    def _sweep_keys(cls, sweep: dict[str, list[object]]) -> dict[str, list[object]]:
        for key, values in sweep.items():
            if key.startswith("scenario."):
                if key not in (FAULT_SWEEP, SENSORS_SWEEP):
                    raise ValueError(
                        f"{key!r}: of the scenario only {FAULT_SWEEP!r} and {SENSORS_SWEEP!r} can be swept"
                    )
                if key == SENSORS_SWEEP and (bad := [v for v in values if v not in SENSOR_SETTINGS]):
                    raise ValueError(f"{key}: {bad} are no sensor settings (one of {list(SENSOR_SETTINGS)})")
            else:
                _role_param(key)
            if not values:
                raise ValueError(f"{key}: needs at least one value")
        return sweep

    @field_validator("expect", mode="after")
    @classmethod
    def _expectations(cls, block: dict[str, object]) -> dict[str, object]:
        from marl_land.expectations import parse_block  # pure: no simulator, no runner

        parse_block(block, where="")
        return block

    @model_validator(mode="after")
    def _swept_faults(self) -> ExperimentSpec:
        for fault in self.sweep.get(FAULT_SWEEP, []):
            if fault != NO_FAULT and fault not in self.scenario.faults:
                raise ValueError(
                    f"sweep: {FAULT_SWEEP}: {fault!r} is no fault of the scenario "
                    f"(faults: {sorted(self.scenario.faults)}, or {NO_FAULT!r})"
                )
        return self

    def scenario_for(self, cell: dict[str, object]) -> ScenarioSpec:
        """The scenario of a sweep cell: the file's, with only the cell's fault when it sweeps faults and
        the cell's sensor setting when it sweeps them."""
        scenario = self.scenario
        if (fault := cell.get(FAULT_SWEEP)) is not None:
            scenario = scenario.only(str(fault))
        if (setting := cell.get(SENSORS_SWEEP)) is not None:
            scenario = scenario.model_copy(update={"sensors": str(setting)})
        return scenario

    @model_validator(mode="after")
    def _policies(self) -> ExperimentSpec:
        lengths = {n: len(a) for n, a in self.agents.items() if isinstance(a, list)}
        if any(k == 0 for k in lengths.values()):
            raise ValueError(f"agents: an empty list of agent files for {sorted(lengths)}")
        if len(set(lengths.values())) > 1:
            raise ValueError(f"agents: the drones that list several agent files list as many each: {lengths}")
        return self

    @property
    def compared(self) -> list[str]:
        """The drones whose agent file varies between policies (those that list several), else the
        lowest-priority drone named: the first of them names each policy."""
        listed = [n for n, a in self.agents.items() if isinstance(a, list)]
        return listed or list(self.agents)[-1:]

    def policies(self) -> list[dict[str, str]]:
        """Drone -> agent file, per policy of the experiment (see the class docstring)."""
        count = max((len(a) for a in self.agents.values() if isinstance(a, list)), default=1)
        return [
            {n: (a[k] if isinstance(a, list) else a) for n, a in self.agents.items()} for k in range(count)
        ]

    def check_drones(self, world: WorldSpec) -> None:
        """Raise ``ValueError`` unless the agents, params, sweep and scenario name the world's drones (every
        drone an agent file, no other name)."""
        missing = [n for n in world.drones if n not in self.agents]
        unknown = [n for n in self.agents if n not in world.drones]
        if missing or unknown:
            raise ValueError(
                f"agents: world {world.name} flies {world.names}"
                + (f"; no agent file for {missing}" if missing else "")
                + (f"; no such drone {unknown}" if unknown else "")
            )
        for what, keys in (("params", self.params), ("sweep", self.sweep)):
            for key in keys:
                if key in (FAULT_SWEEP, SENSORS_SWEEP):
                    continue
                drone, _ = _role_param(key)
                if drone not in world.drones:
                    raise ValueError(f"{what}: {key!r}: no drone {drone!r} in world {world.name}")
        for what, keys in (
            ("scenario.start_jitter", self.scenario.start_jitter),
            ("scenario.camera_rate_hz", self.scenario.camera_rate_hz),
        ):
            for drone in keys:
                if drone not in world.drones:
                    raise ValueError(f"{what}: no drone {drone!r} in world {world.name}")
        for name, fault in self.scenario.faults.items():
            if fault.drone is not None and fault.drone not in world.drones:
                raise ValueError(
                    f"scenario.faults.{name}.drone: no drone {fault.drone!r} in world {world.name}"
                )


def _role_param(key: str) -> tuple[str, str]:
    drone, _, param = key.partition(".")
    if not drone or not param:
        raise ValueError(f"{key!r}: expected '<drone>.<parameter>' (e.g. 'level_2.sigma')")
    return drone, param


def parse_experiment(data: dict, source: str = "<experiment>", name: str = "") -> ExperimentSpec:
    """Validate an already-parsed experiment mapping (``source`` names it in errors)."""
    try:
        spec = ExperimentSpec.model_validate(data)
    except ValidationError as err:
        raise ValueError(_format_error(source, err)) from None
    return spec if spec.name else spec.model_copy(update={"name": name or "experiment"})


def load_experiment(name_or_path: str | Path) -> tuple[ExperimentSpec, Path]:
    """Load an experiment by shipped name (``"paper"``) or by path, validated, with its file; the world and
    agent files it names are checked to exist and validate too.

    Raises:
        ValueError: one line naming the file and the field path of the first problem.
    """
    path = assets.resolve("experiments", name_or_path)
    spec = parse_experiment(read_yaml(path), str(path), name=path.stem)
    try:
        world = load_world(spec.world)
    except ValueError as exc:
        raise ValueError(f"{path}: world: {exc}") from None
    try:
        spec.check_drones(world)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    for drone, refs in spec.agents.items():
        for ref in refs if isinstance(refs, list) else [refs]:
            try:
                agent = load_agent(ref)
            except ValueError as exc:
                raise ValueError(f"{path}: agents.{drone}: {exc}") from None
            role = world.drones[drone].role
            if agent.role != role:
                raise ValueError(
                    f"{path}: agents.{drone}: {agent.source} is an agent for {agent.role}, and {drone} "
                    f"(landing on a {world.site(drone).kind}) needs one for {role}"
                )
    return spec, path
