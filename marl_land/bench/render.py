"""Rendering cost: milliseconds per frame of each drone's camera at its rendered size (median of N).

TinyRenderer (CPU) unless ``egl=True`` and the EGL plugin loads. Also renders each camera at its nominal
sensor resolution, for scale.
"""

from __future__ import annotations

import statistics
import time

from marl_land.sim.camera import Camera
from marl_land.sim.world import World, camera_intrinsics, camera_mount


def _time_ms(fn, frames: int) -> float:
    fn()  # warm-up: first call uploads textures
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(times)


def run(world_name: str = "paper_lab", frames: int = 20) -> dict[str, dict[str, float | str]]:
    """``{drone: {"size": "WxH", "ms_per_frame": ..., "nominal_size": ..., "nominal_ms_per_frame": ...}}``."""
    out: dict[str, dict[str, float | str]] = {}
    with World(world_name) as world:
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
            )
            ri = cam.render_intrinsics
            nominal_frames = max(3, frames // 4)
            out[name] = {
                "size": f"{ri.width}x{ri.height}",
                "ms_per_frame": round(_time_ms(lambda c=cam, T=T: c.render(T), frames), 2),
                "nominal_size": f"{spec.resolution[0]}x{spec.resolution[1]}",
                "nominal_ms_per_frame": round(
                    _time_ms(lambda c=nominal, T=T: c.render(T), nominal_frames), 2
                ),
                "grayscale": str(spec.grayscale).lower(),
            }
    return out
