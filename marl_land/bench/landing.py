"""Level I's tag-following landing over randomised starts: landing error and success rate.

Each episode: the paper lab with Level I started on the floor at a random point 1-2.5 m from the pad and a
random heading, its approach waypoint off the pad centre by up to ``approach_error`` (1.5 m by default:
beyond the down camera's footprint of about +-1 m at cruise height, so that many flights have to search
for the tag), Level II parked. The :class:`TagFollower` flies on its own
observations (:class:`~marl_land.envs.sensors.Sensors`) until the firmware reports a landing, a crash, or
``max_time`` passes.

* ``level1_landing_error_m``: horizontal distance from Level I's centre of mass to the tag centre at
  touch-down (episodes that landed), median and p95.
* ``level1_success_rate``: episodes that landed on the pad without a crash, over all episodes.
"""

from __future__ import annotations

import math
import statistics
import time
from typing import Any

import numpy as np

from marl_land.config import AgentSpec, WorldSpec, load_agent, load_world, validate_params
from marl_land.envs.sensors import Sensors
from marl_land.policies.registry import tag_follower_spec
from marl_land.policies.tag_follower import TagFollower, TagFollowerParams
from marl_land.sim.world import World


def with_level1_start(world: WorldSpec, position: tuple[float, float], yaw: float) -> WorldSpec:
    """A copy of ``world`` with Level I starting on the floor at ``position`` (x, y) heading ``yaw``."""
    drones = dict(world.drones)
    d = drones["level_1"]
    start = d.start.model_copy(update={"position": (position[0], position[1], 0.0), "yaw": yaw})
    drones["level_1"] = d.model_copy(update={"start": start})
    return world.model_copy(update={"drones": drones})


def level1_episode(
    world: WorldSpec,
    agent: AgentSpec,
    seed: int = 0,
    approach_error: tuple[float, float] = (0.0, 0.0),
    max_time: float = 60.0,
) -> dict[str, Any]:
    """Fly one Level I landing; returns what happened (ground truth, for evaluation only)."""
    params = validate_params(TagFollowerParams, agent)
    with World(world, seed=seed) as sim:
        policy = TagFollower(tag_follower_spec(agent, world, sim.control_dt, approach_error), params)
        policy.reset(seed)  # the episode's draws of the stress behaviours, if the agent has any
        sensors = Sensors(sim, "level_1")
        phases: list[str] = []
        quad = sim.drones["level_1"]
        flown, landed_for = False, 0.0
        while sim.time < max_time:
            rc = policy.act(sensors.observe())
            sim.step({"level_1": rc})
            phase = policy.debug["state"]
            if not phases or phases[-1] != phase:
                phases.append(phase)
            flown = flown or quad.mode == "flying"
            if quad.mode == "crashed":
                break
            # Down for good: the policy says so, or the drone has sat on a surface for 2 s.
            landed_for = landed_for + sim.control_dt if flown and quad.mode == "landed" else 0.0
            if landed_for > 0.0 and (policy.state == "landed" or landed_for > 2.0):
                break
        landed = [e for e in sim.events if e["type"] == "landed" and e["drone"] == "level_1"]
        crashed = any(e["type"] == "crash" and e["drone"] == "level_1" for e in sim.events)
        pad = world.site("level_1").position
        x, y, _ = quad.position
        return {
            "landed": bool(landed) and quad.mode == "landed",
            "on_pad": bool(landed) and landed[-1]["on_target"] and landed[-1]["surface"] == "pad",
            "crashed": crashed,
            "landing_error_m": math.hypot(x - pad[0], y - pad[1]) if landed else math.nan,
            "time_s": round(sim.time, 3),
            "phases": phases,
        }


def random_start(rng: np.random.Generator, world: WorldSpec) -> tuple[tuple[float, float], float]:
    """A start point 1-2.5 m from the pad, on the near side of the board, clear of Level II's start."""
    pad = np.asarray(world.site("level_1").position[:2])
    other = np.asarray(world.drones["level_2"].start.position[:2])
    while True:
        r, bearing = rng.uniform(1.0, 2.5), rng.uniform(-math.pi, math.pi)
        xy = pad + r * np.array([math.cos(bearing), math.sin(bearing)])
        if xy[1] < 3.5 and np.linalg.norm(xy - other) > 0.8 and abs(xy[0]) < 3.0:
            return (float(xy[0]), float(xy[1])), float(rng.uniform(-math.pi, math.pi))


def random_approach_error(rng: np.random.Generator, world: WorldSpec, radius: float) -> tuple[float, float]:
    """An offset of the approach point from the pad, uniform in a disc of ``radius``, keeping the approach
    point inside the world's flight area (a planner never puts it in a wall)."""
    pad = world.site("level_1").position
    while True:
        r, a = radius * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        err = (r * math.cos(a), r * math.sin(a))
        if world.flight_area is None:
            return err
        x0, x1, y0, y1 = world.flight_area
        if x0 <= pad[0] + err[0] <= x1 and y0 <= pad[1] + err[1] <= y1:
            return err


def run(
    world_name: str = "paper_lab",
    agent_name: str = "level1_tag_follower",
    episodes: int = 50,
    seed: int = 0,
    approach_error: float = 1.5,
) -> dict[str, Any]:
    """Figures over ``episodes`` randomised Level I landings (see the module docstring)."""
    t0 = time.perf_counter()
    world, agent = load_world(world_name), load_agent(agent_name)
    rng = np.random.default_rng(seed)
    results = []
    for k in range(episodes):
        start, yaw = random_start(rng, world)
        err = random_approach_error(rng, world, approach_error)
        results.append(level1_episode(with_level1_start(world, start, yaw), agent, seed + k, err))
    errors = [r["landing_error_m"] for r in results if r["landed"]]
    searched = sum("search" in r["phases"] for r in results)
    return {
        "level1_landing_error_m": {
            "median": round(statistics.median(errors), 4) if errors else None,
            "p95": round(float(np.percentile(errors, 95)), 4) if errors else None,
        },
        "level1_success_rate": round(sum(r["on_pad"] and not r["crashed"] for r in results) / episodes, 3),
        "episodes": episodes,
        "episodes_that_searched": searched,
        "crashes": sum(r["crashed"] for r in results),
        "median_time_to_land_s": round(statistics.median(r["time_s"] for r in results), 2),
        "run_time_s": round(time.perf_counter() - t0, 1),
    }
