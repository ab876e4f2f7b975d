"""One episode's scenario: the draw of every range of an experiment's ``scenario`` and the world it makes.

:func:`draw_scenario` turns a :class:`~marl_land.config.ScenarioSpec`'s ranges into concrete values with the
episode's generator (Level I's take-off delay, each drone's start jitter, wind, gusts, image noise and
latency, the world's seed, then the faults and the occluder, last, so that a scenario with them draws
everything else exactly as the same scenario without); :func:`apply_scenario` gives the episode's world
spec (starts, wind, camera noise and rates, the sensor setting, the occluder as a board). World frame ENU,
metres, seconds, radians.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from marl_land.config import (
    OCCLUDER_DEPTH,
    OCCLUDER_HEIGHT,
    BoardSpec,
    OccluderSpec,
    ScenarioSpec,
    SensorsSpec,
    WorldSpec,
)
from marl_land.envs.faults import _uniform, draw_faults
from marl_land.geometry import rpy_to_matrix

__all__ = ["apply_scenario", "draw_scenario"]


def draw_scenario(world: WorldSpec, scenario: ScenarioSpec, rng: np.random.Generator) -> dict[str, Any]:
    """Draw one episode's scenario: concrete values for every range of ``scenario``."""
    unknown = sorted(set(scenario.start_jitter) - set(world.drones))
    unknown += sorted(set(scenario.camera_rate_hz) - set(world.drones) - set(unknown))
    if unknown:
        raise ValueError(f"scenario: no drone {unknown} in world {world.name} (drones: {world.names})")
    drawn: dict[str, Any] = {"level1_takeoff_delay": _uniform(rng, scenario.level1_takeoff_delay)}
    starts = {}
    for name in world.names:
        start = world.drones[name].start
        jitter = scenario.start_jitter.get(name)
        x, y, z = start.position
        yaw = start.yaw
        if jitter is not None:
            r, a = _uniform(rng, jitter.radius), rng.uniform(-math.pi, math.pi)
            x, y = x + r * math.cos(a), y + r * math.sin(a)
            yaw += _uniform(rng, jitter.yaw) * (1.0 if rng.uniform() < 0.5 else -1.0)
        starts[name] = {"position": [x, y, z], "yaw": yaw}
    drawn["starts"] = starts
    speed, heading = _uniform(rng, scenario.wind_speed), rng.uniform(-math.pi, math.pi)
    w = world.physics.wind.steady
    drawn["wind"] = [w[0] + speed * math.cos(heading), w[1] + speed * math.sin(heading), w[2]]
    drawn["gust_std"] = (
        world.physics.wind.gust_std if scenario.gust_std is None else _uniform(rng, scenario.gust_std)
    )
    drawn["image_noise_std"] = (
        None if scenario.image_noise_std is None else _uniform(rng, scenario.image_noise_std)
    )
    drawn["image_latency"] = _uniform(rng, scenario.image_latency)
    drawn["world_seed"] = int(rng.integers(2**31))
    unknown = sorted({f.drone for f in scenario.faults.values() if f.drone} - set(world.drones))
    if unknown:
        raise ValueError(f"scenario.faults: no drone {unknown} in world {world.name} (drones: {world.names})")
    # Last: a scenario with faults draws everything above exactly as the same scenario without them.
    drawn["faults"] = draw_faults(world, scenario.faults, rng)
    drawn["occluder"] = None
    if (occ := scenario.occluder) is not None:  # after the faults, for the same reason
        if not world.boards:
            raise ValueError(f"scenario.occluder: world {world.name} has no board to stand in front of")
        _check_occluder(world, occ)
        stands = rng.uniform() < occ.probability
        pillar = {key: _uniform(rng, getattr(occ, key)) for key in ("width", "distance", "offset")}
        drawn["occluder"] = pillar if stands else None
    return drawn


def apply_scenario(world: WorldSpec, scenario: ScenarioSpec, drawn: Mapping[str, Any]) -> WorldSpec:
    """The world spec of one episode: starts, wind, camera noise and rates replaced by the drawn values,
    and each drone's sensor models by the scenario's ``sensors`` setting."""
    drones = {}
    for name, drone in world.drones.items():
        start = drone.start.model_copy(
            update={
                "position": tuple(drawn["starts"][name]["position"]),
                "yaw": drawn["starts"][name]["yaw"],
            }
        )
        camera = drone.camera
        if drawn["image_noise_std"] is not None:
            camera = camera.model_copy(
                update={"effects": camera.effects.model_copy(update={"noise_std": drawn["image_noise_std"]})}
            )
        if name in scenario.camera_rate_hz:
            camera = camera.model_copy(update={"rate_hz": scenario.camera_rate_hz[name]})
        sensors = drone.sensors
        if scenario.sensors == "ideal":
            sensors = SensorsSpec()
        elif scenario.sensors == "documented":
            sensors = SensorsSpec.documented(drone.airframe)
        drones[name] = drone.model_copy(update={"start": start, "camera": camera, "sensors": sensors})
    wind = world.physics.wind.model_copy(
        update={"steady": tuple(drawn["wind"]), "gust_std": drawn["gust_std"]}
    )
    physics = world.physics.model_copy(update={"wind": wind})
    boards = list(world.boards)
    if drawn.get("occluder"):
        boards.append(_occluder(world.boards[0], drawn["occluder"]))
    return world.model_copy(update={"drones": drones, "physics": physics, "boards": boards})


def _check_occluder(world: WorldSpec, occ: OccluderSpec) -> None:
    """Raise ``ValueError`` unless every pillar the ranges allow stands outside the flight area (mission
    plans keep to it, so none flies into the pillar)."""
    if world.flight_area is None:
        return
    x0, x1, y0, y1 = world.flight_area
    for distance in occ.distance:
        for offset in occ.offset:
            for side in (-0.5, 0.5):
                post = _occluder(
                    world.boards[0], {"width": occ.width[1], "distance": distance, "offset": offset}
                )
                r = rpy_to_matrix(post.rpy)
                x, y, _ = np.asarray(post.position) + r[:, 0] * side * post.size[0]
                if x0 < x < x1 and y0 < y < y1:
                    raise ValueError(
                        f"scenario.occluder: a pillar {distance} m from the board at offset {offset} m "
                        f"stands inside world {world.name}'s flight_area; keep distance and offset so it "
                        "stays out"
                    )


def _occluder(board: BoardSpec, pillar: Mapping[str, float]) -> BoardSpec:
    """The drawn pillar as a board standing on the floor in front of ``board`` (an upright board: its y
    axis up, its face towards z), turned as it is."""
    r = rpy_to_matrix(board.rpy)
    centre = (
        np.asarray(board.position)
        + r[:, 2] * (pillar["distance"] + OCCLUDER_DEPTH)
        + r[:, 0] * pillar["offset"]
    )
    return BoardSpec(
        size=(pillar["width"], OCCLUDER_HEIGHT, OCCLUDER_DEPTH),
        position=(float(centre[0]), float(centre[1]), OCCLUDER_HEIGHT / 2),
        rpy=board.rpy,
        color=(0.35, 0.35, 0.38),
    )
