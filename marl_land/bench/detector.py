"""Detector latency: milliseconds per full call (letterbox, forward, decode, NMS) per available backend.

Frames: the first ``n_images`` images of the held-out test split (``data/level1_v1/images/test``, Level II
camera views with Level I in view or not, 480x360) when present; otherwise Level II views of the world
rendered here with Level I in view at 1.5-4.5 m. The result says which (``frames``). The detector runs at
the shipped input size (its checkpoint's, 320 px). The backends are timed one after the other, each after
its own warm-up, on the same frames, each in a fresh process (one runtime per process, as deployed); the
ratio is taken within the run.

``torch`` always runs (``torch.get_num_threads()`` threads); ``onnx`` runs when onnxruntime is installed and
the exported ``.onnx`` beside the weights matches them, else its entry says why not.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from marl_land.detection.detector import BACKENDS, ONNX_THREADS, Backend, Detector

__all__ = ["run"]

WARMUP_CALLS = 3


def _test_split_frames(data_dir: Path, split: str, n: int) -> list[np.ndarray]:
    files = sorted((data_dir / "images" / split).glob("*.png"))[:n]
    frames = []
    for f in files:
        bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if bgr is not None:
            frames.append(np.ascontiguousarray(bgr[:, :, ::-1]))
    return frames


def _rendered_frames(world_name: str, n: int, seed: int = 0) -> list[np.ndarray]:
    """Level II's camera looking along +y at 1 m; Level I ahead at seeded offsets (only views showing it)."""
    import pybullet as p  # the simulator only for this fallback (and not in the timing processes)

    from marl_land.sim.world import World

    rng = np.random.default_rng(seed)
    frames: list[np.ndarray] = []
    with World(world_name) as world:
        l1, l2 = world.drones["level_1"], world.drones["level_2"]
        c = world.client
        quat = p.getQuaternionFromEuler((0, 0, math.pi / 2))
        p.resetBasePositionAndOrientation(l2.body_id, (0.6, 1.5, 1.0), quat, physicsClientId=c)
        l2.read_state()
        cam = world.cameras["level_2"]
        for _ in range(20 * n):
            if len(frames) >= n:
                break
            ahead = rng.uniform(1.5, 4.5)
            pos = (0.6 + rng.uniform(-0.35, 0.35) * ahead, 1.5 + ahead, rng.uniform(0.6, 1.5))
            yaw = p.getQuaternionFromEuler((0, 0, rng.uniform(-math.pi, math.pi)))
            p.resetBasePositionAndOrientation(l1.body_id, pos, yaw, physicsClientId=c)
            image, mask = cam.render_with_mask(world.T_world_body("level_2"), world.lighting)
            if (mask == l1.body_id).sum() >= 16:
                frames.append(image)
    return frames


def _time_calls(
    backend: Backend, weights: str | Path | None, images: list[np.ndarray], n: int
) -> list[float]:
    """Milliseconds of ``n`` full calls cycling over ``images``, after ``WARMUP_CALLS`` untimed ones."""
    det = Detector.load(weights, backend=backend)
    for k in range(WARMUP_CALLS):
        det(images[k % len(images)])
    times = []
    for k in range(n):
        t0 = time.perf_counter()
        det(images[k % len(images)])
        times.append((time.perf_counter() - t0) * 1e3)
    return times


def _stats(ms: list[float]) -> dict[str, float]:
    return {"median": round(float(np.median(ms)), 2), "p95": round(float(np.percentile(ms, 95)), 2)}


def run(
    frames: int = 100,
    world: str = "paper_lab",
    weights: str | Path | None = None,
    data_dir: str | Path = "data/level1_v1",
    split: str = "test",
    n_images: int = 20,
) -> dict[str, Any]:
    """Latency of ``frames`` timed calls per backend, cycling over ``n_images`` frames.

    Returns ``{"frames", "frame_size", "input_size", "calls_per_backend", <backend>: {"latency_ms":
    {"median", "p95"}, "threads"} or {"unavailable": reason}, "median_ratio_torch_over_onnx"}`` (the
    ratio > 1 when ONNX Runtime is faster; None without it).
    """
    images = _test_split_frames(Path(data_dir), split, n_images)
    if images:
        source = f"test split: first {len(images)} images of {Path(data_dir) / 'images' / split}"
    else:
        images = _rendered_frames(world, min(n_images, 8))
        source = f"rendered: {len(images)} Level II views of {world} with Level I in view"
    detectors: dict[Backend, Detector] = {}
    result: dict[str, Any] = {
        "frames": source,
        "frame_size": f"{images[0].shape[1]}x{images[0].shape[0]}",
    }
    unavailable: dict[str, str] = {}
    for backend in BACKENDS:
        try:
            detectors[backend] = Detector.load(weights, backend=backend)
        except ValueError as exc:
            if backend == "torch":
                raise
            unavailable[backend] = str(exc)
    result["input_size"] = detectors["torch"].config.input_size
    result["calls_per_backend"] = frames
    times: dict[str, list[float]] = {}
    ctx = mp.get_context("spawn")
    for name in detectors:
        # Each backend in a fresh process, as deployed (one runtime per process), so that neither thread
        # pool (torch's OpenMP one, ONNX Runtime's) can slow the other down on two cores.
        with ProcessPoolExecutor(1, mp_context=ctx) as pool:
            times[name] = pool.submit(_time_calls, name, weights, images, frames).result()
    threads = {"torch": torch.get_num_threads(), "onnx": ONNX_THREADS}
    for backend in BACKENDS:
        if backend in detectors:
            result[backend] = {"latency_ms": _stats(times[backend]), "threads": threads[backend]}
        else:
            result[backend] = {"unavailable": unavailable[backend]}
    result["median_ratio_torch_over_onnx"] = (
        round(float(np.median(times["torch"]) / np.median(times["onnx"])), 2) if "onnx" in times else None
    )
    return result
