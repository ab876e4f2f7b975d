"""Tag-based localisation accuracy of Level II: render, detect (pupil-apriltags), solvePnP, compare.

Views are sampled (seeded) around the tag board: horizontal range 1-4 m from the centre of the board
tags, bearing within +-30 deg of the board's normal, height 0.8-1.4 m, the drone facing the board centre
with yaw jitter (+-8 deg) and roll/pitch jitter (+-5 deg), as a hovering or slowly moving Tello would be.
Each view is rendered with the world's own Level II camera (its ``render_resolution``), so the figures
describe what the simulator's images allow, with the TRUE render K unless a K is given (e.g. a calibrated
one).

``python -m marl_land.bench.perception [--views N] [--seed S] [--world W]`` prints the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import pybullet as p

from marl_land.config import WorldSpec
from marl_land.geometry import matrix_to_rpy, quaternion_to_matrix, tag_map, wrap_angle
from marl_land.perception.apriltag import TagDetector
from marl_land.perception.pnp import Localizer
from marl_land.sim.world import World

__all__ = ["pnp_figures"]

RANGE_M = (1.0, 4.0)
BEARING_DEG = 30.0
HEIGHT_M = (0.8, 1.4)
YAW_JITTER_DEG = 8.0
TILT_JITTER_DEG = 5.0


def _stats(values: list[float], digits: int) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p95": None}
    a = np.asarray(values)
    return {"median": round(float(np.median(a)), digits), "p95": round(float(np.percentile(a, 95)), digits)}


def pnp_figures(
    world: str | Path | WorldSpec = "paper_lab",
    n_views: int = 200,
    seed: int = 0,
    K: np.ndarray | None = None,
    dist: np.ndarray | None = None,
    backend: str = "pupil",
) -> dict:
    """Level II pose accuracy from the board tags over ``n_views`` seeded views.

    Args:
        world: World name, path or spec.
        n_views: Number of views (>= 1).
        seed: Seeds the view sampling.
        K: Camera matrix (3x3, pixels, at the render resolution) given to the localiser; None: the true
            render K.
        dist: Distortion coefficients given with ``K`` (the renders have none).
        backend: Tag detector backend, ``"pupil"`` or ``"opencv"``.

    Returns:
        ``pnp_position_error_m`` and ``pnp_yaw_error_deg`` ({median, p95} over the views with a fix;
        position of the body origin, metres), ``pnp_position_error_by_range_m`` (median per 1 m bin),
        ``detection_rate_by_range`` (per 1 m bin: views, fraction with a fix, mean tags found),
        ``fix_rate``, ``n_views``, ``K`` (which K), ``image_size``, ``backend``, ``ms_per_view``
        (render, detect, locate medians) and ``run_time_s``.
    """
    if isinstance(n_views, bool) or not isinstance(n_views, int) or n_views < 1:
        raise ValueError(f"n_views must be a positive integer, got {n_views!r}")
    t_start = time.perf_counter()
    rng = np.random.default_rng(seed)
    with World(world) as w:
        spec = w.spec
        cam = w.cameras["level_2"]
        quad = w.drones["level_2"]
        board = tag_map(spec)
        if not board:
            raise ValueError(f"world {spec.name!r} has no board tags")
        centre = np.mean(np.concatenate(list(board.values())), axis=0)
        # The board normal (towards the viewer) is the z axis of the tags' frame: corners are CCW seen
        # from the printed side.
        c0 = next(iter(board.values()))
        normal = np.cross(c0[1] - c0[0], c0[3] - c0[0])
        normal_yaw = math.atan2(normal[1], normal[0])
        K_used = cam.render_intrinsics.K if K is None else np.asarray(K, dtype=np.float64)
        detector = TagDetector(backend)  # type: ignore[arg-type]
        localizer = Localizer(K_used, dist, cam.T_body_camera, board)
        bins = list(range(int(RANGE_M[0]), int(math.ceil(RANGE_M[1]))))
        per_bin: dict[int, dict[str, list[float]]] = {b: {"fix": [], "tags": [], "pos": []} for b in bins}
        pos_err: list[float] = []
        yaw_err: list[float] = []
        times: dict[str, list[float]] = {"render": [], "detect": [], "locate": []}
        for _ in range(n_views):
            r = rng.uniform(*RANGE_M)
            bearing = normal_yaw + math.radians(rng.uniform(-BEARING_DEG, BEARING_DEG))
            x, y = centre[0] + r * math.cos(bearing), centre[1] + r * math.sin(bearing)
            z = rng.uniform(*HEIGHT_M)
            yaw = math.atan2(centre[1] - y, centre[0] - x) + math.radians(rng.uniform(-1, 1) * YAW_JITTER_DEG)
            roll, pitch = np.radians(rng.uniform(-TILT_JITTER_DEG, TILT_JITTER_DEG, 2))
            p.resetBasePositionAndOrientation(
                quad.body_id,
                (x, y, z),
                p.getQuaternionFromEuler((roll, pitch, yaw)),
                physicsClientId=w.client,
            )
            quad.read_state()
            T_true = w.T_world_body("level_2")
            t0 = time.perf_counter()
            image = cam.render(T_true)
            t1 = time.perf_counter()
            detections = detector.detect(image)
            t2 = time.perf_counter()
            fix = localizer.locate(detections)
            t3 = time.perf_counter()
            for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2), strict=True):
                times[key].append(dt * 1e3)
            b = min(int(r), bins[-1])
            per_bin[b]["fix"].append(float(fix.ok))
            per_bin[b]["tags"].append(float(sum(d.id in board for d in detections)))
            if fix.ok:
                e = float(np.linalg.norm(fix.position - T_true[:3, 3]))
                true_yaw = matrix_to_rpy(quaternion_to_matrix(quad.quaternion))[2]
                pos_err.append(e)
                yaw_err.append(abs(math.degrees(wrap_angle(fix.yaw - true_yaw))))
                per_bin[b]["pos"].append(e)
        image_size = list(cam.render_intrinsics.size)
    n_fix = len(pos_err)
    return {
        "world": spec.name,
        "n_views": n_views,
        "seed": seed,
        "backend": backend,
        "K": "true render K" if K is None else "given K",
        "image_size": image_size,
        "fix_rate": round(n_fix / n_views, 4),
        "pnp_position_error_m": _stats(pos_err, 4),
        "pnp_yaw_error_deg": _stats(yaw_err, 3),
        "pnp_position_error_by_range_m": {
            f"{b}-{b + 1} m": _stats(v["pos"], 4)["median"] for b, v in per_bin.items()
        },
        "detection_rate_by_range": {
            f"{b}-{b + 1} m": {
                "views": len(v["fix"]),
                "fix_rate": round(float(np.mean(v["fix"])), 4) if v["fix"] else None,
                "mean_tags": round(float(np.mean(v["tags"])), 2) if v["tags"] else None,
            }
            for b, v in per_bin.items()
        },
        "ms_per_view": {k: round(float(np.median(v)), 2) for k, v in times.items()},
        "run_time_s": round(time.perf_counter() - t_start, 2),
    }


def main(argv: list[str] | None = None) -> None:
    """Print :func:`pnp_figures` as JSON."""
    parser = argparse.ArgumentParser(prog="python -m marl_land.bench.perception", description=__doc__)
    parser.add_argument("--world", default="paper_lab")
    parser.add_argument("--views", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--backend", choices=["pupil", "opencv"], default="pupil")
    args = parser.parse_args(argv)
    print(json.dumps(pnp_figures(args.world, args.views, args.seed, backend=args.backend), indent=2))


if __name__ == "__main__":
    main()
