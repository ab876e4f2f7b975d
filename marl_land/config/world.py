"""World files (``worlds/*.yaml``): physics, the tags and the board, sites, drones, the world."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from marl_land import assets
from marl_land.config.common import FiniteFloat, FiniteVec3, NonNegFloat, PositiveFloat, _Spec
from marl_land.config.sensors import CameraSpec, SensorsSpec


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
            any(g is None for g in given)
            or any(b <= a for a, b in zip(given, given[1:], strict=False) if a is not None and b is not None)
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
