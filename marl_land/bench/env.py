"""Speed of the whole environment: simulated seconds per wall-clock second, for every renderer.

For each renderer (by default every one that runs here: ``gl``, ``tiny``, ``egl``; see
:mod:`marl_land.sim.renderer`), in one process and run:

* ``realtime_factor_vision``: a full paper-lab episode (the ``paper`` experiment: both cameras rendered
  at 30 Hz, AprilTag detection and PnP, the YOLOv4-tiny detector with NMS on every new Level II frame
  while it watches -- ``detect_between_samples``: the paper's rule by default detects only at its
  samples while it waits --, both policies deciding) through :func:`marl_land.runner.episode.run_episode`, no
  video; the median of ``repeats`` episodes.
* ``realtime_factor_render_only``: the environment stepped with both cameras rendered but no perception
  and no policies (a fixed climbing command), to show where the time of the vision episode goes.
* ``render_ms``: one frame of each camera at its rendered size (median of 30, the drones 0.6 m up at their
  starts), ``render_ms_nominal`` at the sensors' nominal sizes (640x480, 960x720), and
  ``render_s_per_sim_s``: what the cameras' frame rates cost per simulated second in rendering alone, with
  ``realtime_factor_render_ceiling`` = 1 / that.

And once: ``realtime_factor_no_render``, the environment stepped without rendering (black images), as for
learning from non-image features. The top-level ``realtime_factor_vision``, ``realtime_factor_render_only``
and ``render_ms`` are those of ``renderer``, the one ``auto`` picks here (the world files' default).
Stepping figures are medians of ``repeats`` runs of ``seconds`` simulated seconds.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from marl_land.config import load_experiment
from marl_land.sim.renderer import available_renderers, resolve_renderer, using


def _stepping(render: bool, seconds: float, world: str) -> float:
    from marl_land.envs.landing import LandingEnv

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
    """Per-camera frame times with the world's renderer (as resolved now) and the ceiling they set."""
    from marl_land.bench.render import renderer_costs

    costs = renderer_costs(world, resolve_renderer("auto"), frames)
    from marl_land.config import load_world

    spec = load_world(world)
    ms = costs["render_ms"]
    rates = {name: spec.drones[name].camera.rate_hz for name in ms}
    per_sim_s = sum(rates[n] * ms[n] / 1000 for n in ms)
    return {
        "render_ms": ms,
        "render_ms_nominal": costs["render_ms_nominal"],
        "render_size": costs["render_size"],
        "camera_rate_hz": rates,
        "render_s_per_sim_s": round(per_sim_s, 3),
        "realtime_factor_render_ceiling": round(1.0 / per_sim_s, 2),
    }


def vision_experiment(experiment: str = "paper") -> Any:
    """The resolved experiment of ``realtime_factor_vision`` (``benchmarks/profile_episode.py`` profiles it).

    The speed target's setting: the paper's rule detects on every new frame while it waits too (by
    default it detects only at its samples then; the decisions are the same).
    """
    from marl_land.runner.experiment import resolve

    spec, _ = load_experiment(experiment)
    every_frame = {f"{spec.compared[0]}.detect_between_samples": True}
    return resolve(spec.model_copy(update={"params": {**spec.params, **every_frame}}))


def _vision(experiment: str, repeats: int) -> dict[str, Any]:
    from marl_land.runner.episode import run_episode

    resolved = vision_experiment(experiment)
    walls, metrics = [], {}
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run_episode(resolved, resolved.variants[0], 0)
        walls.append(time.perf_counter() - t0)
        metrics = result["metrics"]
    wall = statistics.median(walls)
    return {
        "realtime_factor_vision": round(metrics["sim_time_s"] / wall, 2),
        "vision_episode": {
            "experiment": resolved.spec.name,
            "variant": resolved.variants[0].name,
            "sim_time_s": metrics["sim_time_s"],
            "wall_time_s": round(wall, 2),
            "wall_time_s_runs": [round(w, 2) for w in walls],
            "success": metrics["success"],
            "detector_backend": metrics.get("detector_backend"),
        },
    }


def run(
    experiment: str = "paper",
    seconds: float = 10.0,
    repeats: int = 3,
    renderers: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The real-time factors of the module docstring, per renderer and for the default one."""
    spec, _ = load_experiment(experiment)
    world = spec.world
    default = resolve_renderer("auto")
    names = list(renderers) if renderers else available_renderers()
    per: dict[str, dict[str, Any]] = {}
    for name in names:
        with using(name):
            entry = _render_costs(world)
            entry["realtime_factor_render_only"] = round(
                statistics.median(_stepping(True, seconds, world) for _ in range(repeats)), 2
            )
            entry.update(_vision(experiment, repeats))
        per[name] = entry
    no_render = statistics.median(_stepping(False, seconds, world) for _ in range(repeats))
    top = per.get(default) or per[names[0]]
    result: dict[str, Any] = {
        "renderer": default if default in per else names[0],
        "realtime_factor_vision": top["realtime_factor_vision"],
        "realtime_factor_no_render": round(no_render, 1),
        "realtime_factor_render_only": top["realtime_factor_render_only"],
        "render_ms": top["render_ms"],
        "realtime_factor_render_ceiling": top["realtime_factor_render_ceiling"],
        "renderers": per,
        "stepping_seconds": seconds,
        "repeats": repeats,
    }
    if "gl" in per and "tiny" in per:
        result["vision_speedup_gl_over_tiny"] = round(
            per["gl"]["realtime_factor_vision"] / per["tiny"]["realtime_factor_vision"], 2
        )
    return result
