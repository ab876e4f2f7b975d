"""Static specs: what each drone knows before the flight, built from the world file and its agent file.

A policy is built from these, never from the simulator: intrinsics come from the *calibration* file named
by the agent file (as on the real drone), the camera mount and the mission plan (take-off point, approach
waypoint, tag id and size, board tags, zone and pad) from the world file. :func:`build_policy` turns an
agent file into a ready :class:`~marl_land.policies.base.Policy`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydantic import BaseModel

from marl_land.config import AgentSpec, WorldSpec, validate_params
from marl_land.geometry import camera_mount, tag_map
from marl_land.perception.calibration import Calibration
from marl_land.policies.base import Policy
from marl_land.policies.lander import LanderSpec
from marl_land.policies.learned import LearnedLander, LearnedLanderParams
from marl_land.policies.no_avoidance import NoAvoidanceLander, NoAvoidanceParams
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.tag_follower import TagFollower, TagFollowerParams, TagFollowerSpec
from marl_land.policies.tracking_lander import TrackingLander, TrackingLanderParams

PAPER_VIDEO_HEIGHT = 720
"""Height of the Tello's video, px: the paper's pixel thresholds (sigma = 150 px) refer to it."""


def calibrated_intrinsics(agent: AgentSpec, world: WorldSpec) -> tuple[np.ndarray, np.ndarray]:
    """``(K, dist)`` from the agent's calibration file, checked against its camera's render size."""
    path = agent.calibration_path()
    if path is None:
        raise ValueError(f"{agent.source or '<agent>'}: calibration: required for policy {agent.policy!r}")
    cal = Calibration.from_yaml(path)
    cam = world.drones[agent.role].camera
    size = tuple(cam.render_resolution or cam.resolution)
    if tuple(cal.image_size) != size:
        raise ValueError(
            f"{path}: image_size {tuple(cal.image_size)} does not match {agent.role}'s rendered images {size}"
        )
    return np.asarray(cal.K, dtype=float), np.asarray(cal.dist, dtype=float)


def tag_follower_spec(
    agent: AgentSpec,
    world: WorldSpec,
    control_dt: float,
    approach_error: tuple[float, float] = (0.0, 0.0),
) -> TagFollowerSpec:
    """Level I's static spec. ``approach_error`` (m) offsets the approach waypoint from the pad centre, as
    a mission planned on an imprecise map would; the search then has to find the tag."""
    K, dist = calibrated_intrinsics(agent, world)
    pad = world.pad
    start = world.drones[agent.role].start.position
    return TagFollowerSpec(
        K=K,
        dist=dist,
        T_body_camera=camera_mount(world.drones[agent.role].camera),
        tag_id=pad.tag_id,
        tag_size=pad.tag_size,
        home=(float(start[0]), float(start[1]), float(start[2])),
        approach=(pad.position[0] + approach_error[0], pad.position[1] + approach_error[1]),
        control_dt=control_dt,
        flight_area=world.flight_area,
    )


def lander_spec(agent: AgentSpec, world: WorldSpec, control_dt: float) -> LanderSpec:
    """Level II's static spec: calibrated intrinsics, camera mount, the board tags' corners (the paper
    lab's tags 0-5; the pad tag is not on the board), start, zone, pad and geofence."""
    K, dist = calibrated_intrinsics(agent, world)
    drone = world.drones[agent.role]
    cam = drone.camera
    width, height = cam.render_resolution or cam.resolution
    start = drone.start.position
    return LanderSpec(
        K=K,
        dist=dist,
        T_body_camera=camera_mount(cam),
        tag_map=tag_map(world),
        home=(float(start[0]), float(start[1]), float(start[2])),
        zone=(float(world.zone.position[0]), float(world.zone.position[1])),
        pad=(float(world.pad.position[0]), float(world.pad.position[1])),
        control_dt=control_dt,
        image_size=(int(width), int(height)),
        flight_area=world.flight_area,
        sigma_scale=height / PAPER_VIDEO_HEIGHT,
    )


def _tag_follower(agent: AgentSpec, world: WorldSpec, control_dt: float) -> Policy:
    params = validate_params(TagFollowerParams, agent)
    assert isinstance(params, TagFollowerParams)
    return TagFollower(tag_follower_spec(agent, world, control_dt), params)


def _lander(policy: type, params_model: type[BaseModel]) -> Callable[[AgentSpec, WorldSpec, float], Policy]:
    def build(agent: AgentSpec, world: WorldSpec, control_dt: float) -> Policy:
        params = validate_params(params_model, agent)
        return policy(lander_spec(agent, world, control_dt), params)

    return build


POLICIES: dict[str, tuple[str, Callable[[AgentSpec, WorldSpec, float], Policy]]] = {
    "tag_follower": ("level_1", _tag_follower),
    "paper_lander": ("level_2", _lander(PaperLander, PaperLanderParams)),
    "tracking_lander": ("level_2", _lander(TrackingLander, TrackingLanderParams)),
    "no_avoidance": ("level_2", _lander(NoAvoidanceLander, NoAvoidanceParams)),
    "learned_lander": ("level_2", _lander(LearnedLander, LearnedLanderParams)),
}
"""Agent files' ``policy:`` names -> (the role the policy flies, its builder)."""


def build_policy(agent: AgentSpec, world: WorldSpec, control_dt: float) -> Policy:
    """The policy an agent file describes, built with its role's static spec.

    Detecting landers load their detector lazily, on their first frame: building one is cheap and does
    not import torch.

    Raises:
        ValueError: unknown ``policy``, a policy given the wrong ``role``, or bad ``params`` / calibration,
            each naming the agent file.
    """
    source = agent.source or "<agent>"
    if agent.policy not in POLICIES:
        raise ValueError(
            f"{source}: policy: unknown policy {agent.policy!r} (known: {', '.join(sorted(POLICIES))})"
        )
    role, build = POLICIES[agent.policy]
    if agent.role != role:
        raise ValueError(f"{source}: role: policy {agent.policy!r} flies {role}, not {agent.role}")
    return build(agent, world, control_dt)
