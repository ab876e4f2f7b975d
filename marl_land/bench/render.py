"""Rendering cost: milliseconds per frame of each drone's camera, for every renderer that runs here.

For each available renderer (``gl`` where an OpenGL context can be made, ``tiny`` always, ``egl`` where
PyBullet's plugin starts; see :mod:`marl_land.sim.renderer`), the paper lab is built with it, both drones
are lifted 0.6 m in place (each camera sees what it sees in flight: board, pad, floor) and each camera is
timed at its rendered size (``render_ms``), with the segmentation mask the environment asks of the
tracking camera (``render_ms_with_mask``), and at its nominal sensor size (``render_ms_nominal``: 640x480
and 960x720). Medians of ``frames`` frames after one warm-up frame, all renderers in one process and run.
``renderer`` names the one ``auto`` picks here (the default of the world files).
"""

from __future__ import annotations

import functools
import statistics
import time
from collections.abc import Callable
from typing import Any

import pybullet as p

from marl_land.sim.camera import Camera
from marl_land.sim.renderer import available_renderers, renderer_status, resolve_renderer, using
from marl_land.sim.world import World, camera_intrinsics, camera_mount


def _time_ms(fn: Callable[[], object], frames: int) -> float:
    fn()  # warm-up: the first call uploads meshes and textures
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000.0)
    return round(statistics.median(times), 2)


def lift_drones(world: World, height: float = 0.6) -> None:
    """Raise both drones ``height`` m in place (their cameras then see the scene as in flight)."""
    for quad in world.drones.values():
        pos, orn = p.getBasePositionAndOrientation(quad.body_id, physicsClientId=world.client)
        p.resetBasePositionAndOrientation(
            quad.body_id, (pos[0], pos[1], pos[2] + height), orn, physicsClientId=world.client
        )
        quad.read_state()


def renderer_costs(world_name: str, renderer: str, frames: int = 20) -> dict[str, Any]:
    """``render_ms``, ``render_ms_with_mask`` and ``render_ms_nominal`` per drone for one renderer."""
    out: dict[str, Any] = {"render_ms": {}, "render_ms_with_mask": {}, "render_ms_nominal": {}}
    with using(renderer), World(world_name) as world:
        lift_drones(world)
        out["renderer"] = world.renderer  # egl falls back to tiny where the plugin cannot load
        out["render_size"], out["nominal_size"] = {}, {}
        for name, cam in world.cameras.items():
            spec = world.spec.drones[name].camera
            T = world.T_world_body(name)
            nominal = Camera(
                world.client,
                camera_intrinsics(spec),
                camera_mount(spec),
                near=spec.near,
                far=spec.far,
                grayscale=spec.grayscale,
                renderer=world.renderer,
            )
            light = world.lighting
            ri = cam.render_intrinsics
            out["render_size"][name] = [ri.width, ri.height]
            out["nominal_size"][name] = list(spec.resolution)
            out["render_ms"][name] = _time_ms(functools.partial(cam.render, T, light), frames)
            out["render_ms_with_mask"][name] = _time_ms(
                functools.partial(cam.render_with_mask, T, light), frames
            )
            out["render_ms_nominal"][name] = _time_ms(
                functools.partial(nominal.render, T, light), max(3, frames // 2)
            )
    return out


def run(
    world_name: str = "paper_lab", frames: int = 20, renderers: list[str] | None = None
) -> dict[str, Any]:
    """Each renderer's costs (default: every available one; see the module docstring), and which one is
    the default here."""
    costs = {name: renderer_costs(world_name, name, frames) for name in renderers or available_renderers()}
    status = renderer_status()
    result: dict[str, Any] = {"renderer": resolve_renderer("auto"), "renderers": costs, "frames": frames}
    if "gl" in status:
        result["gl_context"] = status["gl"]
    if "gl" in costs and "tiny" in costs:
        result["speedup_gl_over_tiny"] = {
            name: round(costs["tiny"]["render_ms"][name] / costs["gl"]["render_ms"][name], 1)
            for name in costs["gl"]["render_ms"]
        }
    return result
