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

The package mirrors the data folders: :mod:`~marl_land.config.world` (``worlds/``), with a drone's camera and
sensors in :mod:`~marl_land.config.sensors`; :mod:`~marl_land.config.scenario` (an experiment's ``scenario``:
randomisation, faults, sensor settings); :mod:`~marl_land.config.agent` (``agents/``);
:mod:`~marl_land.config.experiment` (``experiments/``); :mod:`~marl_land.config.loading` (reading the files,
one-line errors); :mod:`~marl_land.config.common` (what they share). Everything is importable from
``marl_land.config``.
"""

from marl_land.config.agent import (
    AgentSpec,
    RewardSpec,
)
from marl_land.config.common import (
    FiniteFloat,
    FiniteVec3,
    NonNegFloat,
    NonNegRange,
    PositiveFloat,
    Vec3,
    as_range,
)
from marl_land.config.experiment import (
    EnvOptionsSpec,
    ExperimentSpec,
    load_experiment,
    parse_experiment,
)
from marl_land.config.loading import (
    format_error,
    load_agent,
    load_world,
    parse_world,
    read_yaml,
    validate_params,
)
from marl_land.config.scenario import (
    FAULT_SWEEP,
    NO_FAULT,
    OCCLUDER_DEPTH,
    OCCLUDER_HEIGHT,
    SENSOR_SETTINGS,
    SENSORS_SWEEP,
    CameraBlackoutFault,
    CommandLossFault,
    DetectorOutageFault,
    FalsePositivesFault,
    FaultSpec,
    FrozenFrameFault,
    GustFault,
    ImuBiasFault,
    OccluderSpec,
    PnpLossFault,
    ScenarioSpec,
    StartJitterSpec,
    TofDropoutFault,
)
from marl_land.config.sensors import (
    DEG,
    BaroSpec,
    CameraSpec,
    ImageEffectsSpec,
    ImuSpec,
    MotionBlurSpec,
    MountSpec,
    PositionEstimateSpec,
    RangeSpec,
    SensorsSpec,
    VideoLinkSpec,
)
from marl_land.config.world import (
    ROLES,
    BoardSpec,
    DroneSpec,
    EffectsSpec,
    PadSpec,
    PhysicsSpec,
    SiteSpec,
    StartSpec,
    TagSpec,
    WindSpec,
    WorldSpec,
    ZoneSpec,
)

__all__ = [
    "AgentSpec",
    "BaroSpec",
    "BoardSpec",
    "CameraBlackoutFault",
    "CameraSpec",
    "CommandLossFault",
    "DEG",
    "DetectorOutageFault",
    "DroneSpec",
    "EffectsSpec",
    "EnvOptionsSpec",
    "ExperimentSpec",
    "FAULT_SWEEP",
    "FalsePositivesFault",
    "FaultSpec",
    "FiniteFloat",
    "FiniteVec3",
    "FrozenFrameFault",
    "GustFault",
    "ImageEffectsSpec",
    "ImuBiasFault",
    "ImuSpec",
    "MotionBlurSpec",
    "MountSpec",
    "NO_FAULT",
    "NonNegFloat",
    "NonNegRange",
    "OCCLUDER_DEPTH",
    "OCCLUDER_HEIGHT",
    "OccluderSpec",
    "PadSpec",
    "PhysicsSpec",
    "PnpLossFault",
    "PositionEstimateSpec",
    "PositiveFloat",
    "ROLES",
    "RangeSpec",
    "RewardSpec",
    "SENSORS_SWEEP",
    "SENSOR_SETTINGS",
    "ScenarioSpec",
    "SensorsSpec",
    "SiteSpec",
    "StartJitterSpec",
    "StartSpec",
    "TagSpec",
    "TofDropoutFault",
    "Vec3",
    "VideoLinkSpec",
    "WindSpec",
    "WorldSpec",
    "ZoneSpec",
    "as_range",
    "format_error",
    "load_agent",
    "load_experiment",
    "load_world",
    "parse_experiment",
    "parse_world",
    "read_yaml",
    "validate_params",
]
