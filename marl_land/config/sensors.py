"""A drone's camera and sensor models (``drones.<name>.camera`` / ``sensors`` of a world file)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, model_validator

from marl_land.config.common import FiniteVec3, NonNegFloat, PositiveFloat, _Spec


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
