"""The registry of policies: agent files' ``policy:`` names -> the class that flies them, and its spec.

:func:`build_policy` turns an agent file into a ready :class:`~marl_land.policies.base.Policy`; it is the
one place that knows which names exist (:data:`POLICIES`). A policy is built from static specs, never from
the simulator: intrinsics come from the *calibration* file named by the agent file (as on the real drone),
the camera mount and the mission plan (take-off point, approach waypoint, tag id and size, board tags, zone
and pad) from the world file. To add a policy, add its builder to :data:`POLICIES` (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydantic import BaseModel

from marl_land.config import AgentSpec, WorldSpec, validate_params
from marl_land.detection.yolo_config import AIRFRAME_CLASSES
from marl_land.geometry import camera_mount, tag_map
from marl_land.perception.calibration import Calibration
from marl_land.policies.base import Policy
from marl_land.policies.lander import DEFAULT_CLASS, LanderSpec
from marl_land.policies.learned import LearnedLander, LearnedLanderParams
from marl_land.policies.no_avoidance import NoAvoidanceLander, NoAvoidanceParams
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.tag_follower import TagFollower, TagFollowerParams, TagFollowerSpec
from marl_land.policies.tracking_lander import TrackingLander, TrackingLanderParams

PAPER_VIDEO_HEIGHT = 720
"""Height of the Tello's video, px: the paper's pixel thresholds (sigma = 150 px) refer to it."""


def calibrated_intrinsics(
    agent: AgentSpec, world: WorldSpec, drone: str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(K, dist)`` from the agent's calibration file, checked against the render size of the camera of
    ``drone`` (None: the drone named like the agent's role, as in the paper's lab)."""
    drone = drone or agent.role
    path = agent.calibration_path()
    if path is None:
        raise ValueError(f"{agent.source or '<agent>'}: calibration: required for policy {agent.policy!r}")
    cal = Calibration.from_yaml(path)
    cam = world.drones[drone].camera
    size = tuple(cam.render_resolution or cam.resolution)
    if tuple(cal.image_size) != size:
        raise ValueError(
            f"{path}: image_size {tuple(cal.image_size)} does not match {drone}'s rendered images {size}"
        )
    return np.asarray(cal.K, dtype=float), np.asarray(cal.dist, dtype=float)


def tag_follower_spec(
    agent: AgentSpec,
    world: WorldSpec,
    control_dt: float,
    approach_error: tuple[float, float] = (0.0, 0.0),
    drone: str | None = None,
) -> TagFollowerSpec:
    """The static spec of a drone landing on its pad (Level I): ``drone`` names it (None: the drone named
    like the agent's role). ``approach_error`` (m) offsets the approach waypoint from the pad centre, as
    a mission planned on an imprecise map would; the search then has to find the tag."""
    drone = drone or agent.role
    K, dist = calibrated_intrinsics(agent, world, drone)
    pad = world.site(drone)
    assert pad.kind == "pad"
    start = world.drones[drone].start.position
    return TagFollowerSpec(
        K=K,
        dist=dist,
        T_body_camera=camera_mount(world.drones[drone].camera),
        tag_id=pad.tag_id,
        tag_size=pad.tag_size,
        home=(float(start[0]), float(start[1]), float(start[2])),
        approach=(pad.position[0] + approach_error[0], pad.position[1] + approach_error[1]),
        control_dt=control_dt,
        flight_area=world.flight_area,
    )


def lander_spec(
    agent: AgentSpec, world: WorldSpec, control_dt: float, drone: str | None = None
) -> LanderSpec:
    """The static spec of a drone landing in its zone (Level II): calibrated intrinsics, camera mount, the
    board tags' corners (the paper lab's tags 0-5; pad tags are not on the board), start, its zone, the
    sites of the drones it waits for and their detector classes, and the geofence. ``drone`` names it
    (None: the drone named like the agent's role)."""
    name = drone or agent.role
    K, dist = calibrated_intrinsics(agent, world, name)
    drone_spec = world.drones[name]
    cam = drone_spec.camera
    width, height = cam.render_resolution or cam.resolution
    start = drone_spec.start.position
    zone = world.site(name).position
    higher = tuple(
        (float(world.site(n).position[0]), float(world.site(n).position[1])) for n in world.higher(name)
    )
    if not higher:
        raise ValueError(f"{agent.source or '<agent>'}: {name} has no higher-priority drone to wait for")
    return LanderSpec(
        K=K,
        dist=dist,
        T_body_camera=camera_mount(cam),
        tag_map=tag_map(world),
        home=(float(start[0]), float(start[1]), float(start[2])),
        zone=(float(zone[0]), float(zone[1])),
        pad=higher[0],
        higher_sites=higher,
        higher_classes=tuple(
            AIRFRAME_CLASSES.get(world.drones[n].airframe, DEFAULT_CLASS) for n in world.higher(name)
        ),
        control_dt=control_dt,
        image_size=(int(width), int(height)),
        flight_area=world.flight_area,
        sigma_scale=height / PAPER_VIDEO_HEIGHT,
    )


Builder = Callable[[AgentSpec, WorldSpec, float, str], Policy]
"""``(agent file, world, control period s, drone name) -> policy``."""


def _tag_follower(agent: AgentSpec, world: WorldSpec, control_dt: float, drone: str) -> Policy:
    params = validate_params(TagFollowerParams, agent)
    assert isinstance(params, TagFollowerParams)
    return TagFollower(tag_follower_spec(agent, world, control_dt, drone=drone), params)


def _lander(policy: type, params_model: type[BaseModel]) -> Builder:
    def build(agent: AgentSpec, world: WorldSpec, control_dt: float, drone: str) -> Policy:
        params = validate_params(params_model, agent)
        return policy(lander_spec(agent, world, control_dt, drone), params)

    return build


POLICIES: dict[str, tuple[str, Builder]] = {
    "tag_follower": ("level_1", _tag_follower),
    "paper_lander": ("level_2", _lander(PaperLander, PaperLanderParams)),
    "tracking_lander": ("level_2", _lander(TrackingLander, TrackingLanderParams)),
    "no_avoidance": ("level_2", _lander(NoAvoidanceLander, NoAvoidanceParams)),
    "learned_lander": ("level_2", _lander(LearnedLander, LearnedLanderParams)),
}
"""Agent files' ``policy:`` names -> (the role the policy flies, its builder)."""


def build_policy(agent: AgentSpec, world: WorldSpec, control_dt: float, drone: str | None = None) -> Policy:
    """The policy an agent file describes, built with the static spec of the drone it flies: ``drone``
    (None: the drone named like the agent's role, ``level_1`` / ``level_2`` in the paper's lab).

    Detecting landers load their detector lazily, on their first frame: building one is cheap and does
    not import torch.

    Raises:
        ValueError: unknown ``policy``, a policy given the wrong ``role``, a drone the world does not fly or
            whose site does not suit the role, or bad ``params`` / calibration, each naming the agent file.
    """
    source = agent.source or "<agent>"
    if agent.policy not in POLICIES:
        raise ValueError(
            f"{source}: policy: unknown policy {agent.policy!r} (known: {', '.join(sorted(POLICIES))})"
        )
    role, build = POLICIES[agent.policy]
    if agent.role != role:
        raise ValueError(f"{source}: role: policy {agent.policy!r} flies {role}, not {agent.role}")
    drone = drone or agent.role
    if drone not in world.drones:
        raise ValueError(f"{source}: no drone {drone!r} in world {world.name} (drones: {world.names})")
    if world.drones[drone].role != role:
        raise ValueError(
            f"{source}: {drone} lands on a {world.site(drone).kind}: it needs a {world.drones[drone].role} "
            f"policy, not {agent.policy!r} ({role})"
        )
    return build(agent, world, control_dt, drone)
