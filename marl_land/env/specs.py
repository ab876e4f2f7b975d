"""Static specs: what each drone knows before the flight, built from the world file and its agent file.

A policy is built from these, never from the simulator: intrinsics come from the *calibration* file named
by the agent file (as on the real drone), the camera mount and the mission plan (take-off point, approach
waypoint, tag id and size) from the world file.
"""

from __future__ import annotations

import numpy as np

from marl_land.config import AgentSpec, WorldSpec
from marl_land.geometry import camera_mount
from marl_land.perception.calibration import Calibration
from marl_land.policies.tag_follower import TagFollowerSpec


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
