"""Speed of the whole environment: simulated seconds per wall-clock second.

* ``realtime_factor_vision``: a full paper-lab episode (the ``paper`` experiment: both cameras rendered,
  AprilTag detection and PnP, the YOLOv4-tiny detector with NMS on Level II's frames, both policies
  deciding) through :func:`marl_land.runner.episode.run_episode`, no video.
* ``realtime_factor_no_render``: the environment stepped without rendering (black images), both drones
  flying a fixed command, as for learning from non-image features (no policies).
* ``realtime_factor_render_only``: the same stepping with both cameras rendered but no perception, to
  show where the time of the vision episode goes.

* ``render_ms``: one frame of each camera (median of 30, the drones 0.6 m up at their starts), and
  ``render_s_per_sim_s``: what the cameras' frame rates cost per simulated second in rendering alone, with
  ``realtime_factor_render_ceiling`` = 1 / that: no vision episode at these rates and sizes can run
  faster on this renderer, whatever the rest costs.

Real-time factors are simulated time / wall time; ``repeats`` of the stepping figures, median reported.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from marl_land.config import load_experiment


def _stepping(render: bool, seconds: float, world: str) -> float:
    from marl_land.env.landing import LandingEnv

    env = LandingEnv(world=world, render_cameras=render)
    env.reset(seed=0)
    climb = {name: np.array([0.1, 0.2, 0.3, 0.0], np.float32) for name in env.possible_agents}
    steps = round(seconds / env.control_dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(climb)
    wall = time.perf_counter() - t0
    env.close()
    return steps * env.control_dt / wall


def _render_costs(world: str, frames: int = 30) -> dict[str, Any]:
    import pybullet as p

    from marl_land.env.landing import LandingEnv

    env = LandingEnv(world=world, render_cameras=True)
    env.reset(seed=0)
    sim = env.sim
    assert sim is not None
    # Lift both drones 0.6 m in place: each camera sees what it sees in flight (board, pad, floor).
    for quad in sim.drones.values():
        pos, orn = p.getBasePositionAndOrientation(quad.body_id, physicsClientId=sim.client)
        p.resetBasePositionAndOrientation(
            quad.body_id, (pos[0], pos[1], pos[2] + 0.6), orn, physicsClientId=sim.client
        )
        quad.read_state()
    ms: dict[str, float] = {}
    for name, cam in sim.cameras.items():
        T = sim.T_world_body(name)
        times = []
        for _ in range(frames):
            t0 = time.perf_counter()
            cam.render(T, sim.lighting)
            times.append(time.perf_counter() - t0)
        ms[name] = round(1000 * statistics.median(times), 2)
    rates = {name: env.world_spec.drones[name].camera.rate_hz for name in ms}
    sizes = {
        name: [cam.render_intrinsics.width, cam.render_intrinsics.height] for name, cam in sim.cameras.items()
    }
    env.close()
    per_sim_s = sum(rates[n] * ms[n] / 1000 for n in ms)
    return {
        "render_ms": ms,
        "render_size": sizes,
        "camera_rate_hz": rates,
        "render_s_per_sim_s": round(per_sim_s, 3),
        "realtime_factor_render_ceiling": round(1.0 / per_sim_s, 2),
    }


def run(experiment: str = "paper", seconds: float = 10.0, repeats: int = 3) -> dict[str, Any]:
    """The three real-time factors (see the module docstring) and the vision episode's outcome."""
    from marl_land.runner.episode import run_episode
    from marl_land.runner.experiment import resolve

    spec, _ = load_experiment(experiment)
    resolved = resolve(spec)
    world = spec.world
    no_render = statistics.median(_stepping(False, seconds, world) for _ in range(repeats))
    render_only = statistics.median(_stepping(True, seconds, world) for _ in range(repeats))
    costs = _render_costs(world)
    t0 = time.perf_counter()
    result = run_episode(resolved, resolved.variants[0], 0)
    wall = time.perf_counter() - t0
    m = result["metrics"]
    return {
        "realtime_factor_vision": round(m["sim_time_s"] / wall, 2),
        "realtime_factor_no_render": round(no_render, 1),
        "realtime_factor_render_only": round(render_only, 2),
        **costs,
        "vision_episode": {
            "experiment": spec.name,
            "variant": resolved.variants[0].name,
            "sim_time_s": m["sim_time_s"],
            "wall_time_s": round(wall, 1),
            "success": m["success"],
        },
        "stepping_seconds": seconds,
        "repeats": repeats,
    }
