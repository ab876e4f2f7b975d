"""Simulation speed: ``realtime_factor`` (full model) against ``bare_realtime_factor`` (stepSimulation only).

*Full*: both drones flying in the world (take-off, climb, cruise between waypoints), every aerodynamic
effect on (rotor and body drag, ground effect, downwash, steady wind and gusts), both controllers, the
firmware, height sensors and contact checks; no rendering. Forces are updated once per control period
(the default ``physics.force_update = "control"``); ``realtime_factor_forces_every_physics_step`` is the
same flight with ``"physics"``, for comparison. *Bare*: the same client and bodies, ``p.stepSimulation``
alone, started from the full run's current flight state (see the loop for how they are kept airborne).
Full and bare segments alternate within one run; the medians are reported, with their ratio (the share of
time the physics engine itself takes).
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


def _windy_world(name: str, force_update: str = "control") -> World:
    spec = load_world(name)
    physics = spec.physics.model_copy(
        update={
            "force_update": force_update,
            "wind": spec.physics.wind.model_copy(update={"steady": (0.5, -0.3, 0.0), "gust_std": 0.5}),
            "effects": spec.physics.effects.model_copy(
                update={"drag": True, "ground_effect": True, "downwash": True}
            ),
        }
    )
    return World(spec.model_copy(update={"physics": physics}), seed=0)


class _Flight:
    """Flies both drones around their waypoint circuits; the script is updated at 4 Hz only, since it is
    not part of the simulator being measured."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.legs = dict.fromkeys(WAYPOINTS, 0)
        self.cmds: dict[str, list[float]] = {}
        self.k = 0

    def fly(self, seconds: float) -> float:
        """Fly ``seconds`` of simulated time; returns the real-time factor of that segment."""
        world = self.world
        n = int(seconds / world.control_dt)
        t0 = time.perf_counter()
        for _ in range(n):
            if self.k % 12 == 0:
                for name, quad in world.drones.items():
                    target = WAYPOINTS[name][self.legs[name]]
                    if np.linalg.norm(np.subtract(target, quad.position)) < 0.15:
                        self.legs[name] = (self.legs[name] + 1) % len(WAYPOINTS[name])
                    self.cmds[name] = waypoint_rc(quad.position, yaw_of(quad.quaternion), target).tolist()
            self.k += 1
            world.step(self.cmds)
        return n * world.control_dt / (time.perf_counter() - t0)


def _bare(world: World, seconds: float, substeps: int) -> float:
    """Real-time factor of plain ``stepSimulation`` on the world's bodies from their current state.

    ``substeps`` physics steps per call: 1 is the conventional loop (one call per 240 Hz step); the
    world's own sub-step count is what it uses itself when forces are held through a control period.
    """
    c = world.client
    dt = substeps * world.physics_dt
    p.setPhysicsEngineParameter(fixedTimeStep=dt, numSubSteps=substeps, physicsClientId=c)
    # The drones fall freely without their motors; the state is restored every 0.25 s (untimed) so that
    # they stay airborne and moving, as in the full run, rather than coming to rest on the floor.
    saved = p.saveState(physicsClientId=c)
    restore_every = max(1, round(0.25 / dt))
    elapsed = 0.0
    for k in range(round(seconds / dt)):
        if k % restore_every == 0:
            p.restoreState(saved, physicsClientId=c)
        t0 = time.perf_counter()
        p.stepSimulation(physicsClientId=c)
        elapsed += time.perf_counter() - t0
    p.restoreState(saved, physicsClientId=c)
    p.removeState(saved, physicsClientId=c)
    p.setPhysicsEngineParameter(
        fixedTimeStep=world.force_dt,
        numSubSteps=world.substeps // world.calls_per_control,
        physicsClientId=c,
    )
    for quad in world.drones.values():
        quad.read_state()
    return seconds / elapsed


def run(
    world_name: str = "paper_lab", seconds: float = 4.0, repeats: int = 5
) -> dict[str, float | int | bool]:
    """Measure and return the figures (see module docstring)."""
    with _windy_world(world_name) as world, _windy_world(world_name, "physics") as fine_world:
        flight, fine_flight = _Flight(world), _Flight(fine_world)
        full, bare, bare_sub, fine = [], [], [], []
        for _ in range(repeats):
            full.append(flight.fly(seconds))
            bare.append(_bare(world, seconds, 1))
            bare_sub.append(_bare(world, seconds, world.substeps))
            fine.append(fine_flight.fly(seconds))
        airborne = all(q.airborne for q in world.drones.values())
        rtf, bare_rtf = statistics.median(full), statistics.median(bare)
        bare_sub_rtf = statistics.median(bare_sub)
        return {
            "realtime_factor": round(rtf, 2),
            "bare_realtime_factor": round(bare_rtf, 2),
            "ratio": round(rtf / bare_rtf, 3),
            "bare_substepped_realtime_factor": round(bare_sub_rtf, 2),
            "ratio_to_substepped": round(rtf / bare_sub_rtf, 3),
            "realtime_factor_forces_every_physics_step": round(statistics.median(fine), 2),
            "physics_hz": world.spec.physics.physics_hz,
            "control_hz": world.spec.physics.control_hz,
            "sim_seconds_per_repeat": seconds,
            "repeats": repeats,
            "both_airborne_at_end": airborne,
        }
