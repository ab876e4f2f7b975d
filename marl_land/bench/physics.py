"""Simulation speed: ``realtime_factor`` (full model) against ``bare_realtime_factor`` (stepSimulation only).

*Full*: both drones flying in the world (take-off, climb, cruise between waypoints), every aerodynamic
effect on (rotor and body drag, ground effect, downwash, steady wind and gusts), both controllers, the
firmware, height sensors and contact checks; no rendering. *Bare*: the same client and bodies,
``p.stepSimulation`` alone, started from the full run's current flight state (see the loop for how they
are kept airborne). Full and bare segments alternate within one run; the medians are reported, with
their ratio (the share of time the physics engine itself takes).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pybullet as p

from marl_land.config import load_world
from marl_land.scripted import waypoint_rc, yaw_of
from marl_land.sim.world import World

WAYPOINTS = {
    "level_1": [(-1.0, 0.5, 1.5), (0.0, 2.0, 1.5), (0.0, 2.0, 0.6)],
    "level_2": [(0.5, 0.0, 1.0), (0.9, 1.0, 1.0), (0.75, 1.5, 0.8)],
}


def _windy_world(name: str) -> World:
    spec = load_world(name)
    physics = spec.physics.model_copy(
        update={
            "wind": spec.physics.wind.model_copy(update={"steady": (0.5, -0.3, 0.0), "gust_std": 0.5}),
            "effects": spec.physics.effects.model_copy(
                update={"drag": True, "ground_effect": True, "downwash": True}
            ),
        }
    )
    return World(spec.model_copy(update={"physics": physics}), seed=0)


def run(world_name: str = "paper_lab", seconds: float = 4.0, repeats: int = 5) -> dict[str, float]:
    """Measure and return the figures (see module docstring)."""
    with _windy_world(world_name) as world:
        c = world.client
        n_ctrl = int(seconds / world.control_dt)
        n_calls = n_ctrl * world._calls_per_control  # stepSimulation calls that cover `seconds`
        legs = {k: 0 for k in WAYPOINTS}
        full, bare = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            cmds: dict[str, np.ndarray] = {}
            for k in range(n_ctrl):
                # The script that flies the drones is not part of the simulator: update it at 4 Hz only.
                if k % 12 == 0:
                    for name, quad in world.drones.items():
                        target = WAYPOINTS[name][legs[name]]
                        if np.linalg.norm(np.subtract(target, quad.position)) < 0.15:
                            legs[name] = (legs[name] + 1) % len(WAYPOINTS[name])
                        cmds[name] = waypoint_rc(quad.position, yaw_of(quad.quaternion), target).tolist()
                world.step(cmds)
            full.append(seconds / (time.perf_counter() - t0))
            # Bare: the same bodies from the same flight state, stepSimulation alone. The drones then fall
            # freely; the state is restored every 0.25 s (untimed) so that they stay airborne and moving,
            # as in the full run, rather than coming to rest on the floor.
            saved = p.saveState(physicsClientId=c)
            restore_every = max(1, round(0.25 / world._force_dt))
            elapsed = 0.0
            for k in range(n_calls):
                if k % restore_every == 0:
                    p.restoreState(saved, physicsClientId=c)
                t0 = time.perf_counter()
                p.stepSimulation(physicsClientId=c)
                elapsed += time.perf_counter() - t0
            bare.append(seconds / elapsed)
            p.restoreState(saved, physicsClientId=c)
            p.removeState(saved, physicsClientId=c)
            for quad in world.drones.values():
                quad.read_state()
        airborne = all(q.airborne for q in world.drones.values())
        rtf, bare_rtf = statistics.median(full), statistics.median(bare)
        return {
            "realtime_factor": round(rtf, 2),
            "bare_realtime_factor": round(bare_rtf, 2),
            "ratio": round(rtf / bare_rtf, 3),
            "physics_hz": world.spec.physics.physics_hz,
            "control_hz": world.spec.physics.control_hz,
            "sim_seconds_per_repeat": seconds,
            "repeats": repeats,
            "both_airborne_at_end": airborne,
        }
