"""Which drones the shipped detector finds: recall per airframe, seen from the last drone's camera.

The detector was trained on Level I (the QDrone-like ``level1_quad``) only. A world with other airframes
(``worlds/three_drones.yaml``: two Tellos) needs to know whether a lower-priority drone can see a Tello
with it. Each view puts the last drone (the camera) hovering at its start, 0.4-1.2 m up, facing the board,
and every other drone at a random place in front of it (0.6-3.5 m ahead, up to 1.5 m to either side, on
the ground or up to 1.5 m high, any heading). A drone counts where its true box (from the segmentation
mask) is at least ``min_box_px`` on both sides; it is found when a kept detection (NMS 0.5 / 0.4) has an
IoU of 0.5 or more with it (class-agnostic: a drone is a drone), and the class the detector gave it is
that detection's (the best-overlapping one).

    python benchmarks/detector_drones.py [--world three_drones] [--views 200] [--seed 0] [--weights PT]

Prints JSON: per drone, its airframe, the boxes counted, the boxes found, the recall and ``classes``, how
many of the found boxes the detector gave each class (``level_1``, ``tello``).
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pybullet as p

from marl_land.detection import Detector
from marl_land.detection.boxes import box_iou
from marl_land.envs.sensors import mask_box
from marl_land.sim.world import World


def run(
    world: str = "three_drones",
    views: int = 200,
    seed: int = 0,
    min_box_px: float = 16.0,
    weights: str | None = None,
) -> dict:
    detector = Detector.load(weights)
    rng = np.random.default_rng(seed)
    with World(world) as sim:
        camera_drone, others = sim.names[-1], sim.names[:-1]
        start = sim.spec.drones[camera_drone].start
        counted = dict.fromkeys(others, 0)
        found = dict.fromkeys(others, 0)
        given = {n: dict.fromkeys(detector.class_names, 0) for n in others}
        c = sim.client
        for _ in range(views):
            x0, y0, _ = start.position
            q = p.getQuaternionFromEuler((0.0, 0.0, start.yaw))
            p.resetBasePositionAndOrientation(
                sim.drones[camera_drone].body_id, (x0, y0, rng.uniform(0.4, 1.2)), q, physicsClientId=c
            )
            heading = np.array([math.cos(start.yaw), math.sin(start.yaw)])
            side = np.array([-heading[1], heading[0]])
            for name in others:
                xy = np.array([x0, y0]) + heading * rng.uniform(0.6, 3.5) + side * rng.uniform(-1.5, 1.5)
                z = sim.drones[name].airframe.bottom + (0.0 if rng.uniform() < 0.3 else rng.uniform(0.1, 1.5))
                yaw_q = p.getQuaternionFromEuler((0.0, 0.0, rng.uniform(-math.pi, math.pi)))
                p.resetBasePositionAndOrientation(
                    sim.drones[name].body_id, (float(xy[0]), float(xy[1]), float(z)), yaw_q, physicsClientId=c
                )
            for quad in sim.drones.values():
                quad.read_state()
            image, mask = sim.cameras[camera_drone].render_with_mask(
                sim.T_world_body(camera_drone), sim.lighting
            )
            kept = detector.detect_with_classes(image)
            for name in others:
                truth = mask_box(mask, sim.drones[name].body_id)
                if truth is None or min(truth[2], truth[3]) < min_box_px:
                    continue
                counted[name] += 1
                ious = [box_iou([b], [truth])[0, 0] for b, _, _ in kept]
                if ious and max(ious) >= 0.5:
                    found[name] += 1
                    given[name][detector.class_names[kept[int(np.argmax(ious))][2]]] += 1
        return {
            "world": world,
            "camera": camera_drone,
            "views": views,
            "seed": seed,
            "min_box_px": min_box_px,
            "weights": weights or "shipped",
            "drones": {
                n: {
                    "airframe": sim.spec.drones[n].airframe,
                    "boxes": counted[n],
                    "found": found[n],
                    "recall": round(found[n] / counted[n], 3) if counted[n] else None,
                    "classes": given[n],
                }
                for n in others
            },
        }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="three_drones")
    parser.add_argument("--views", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weights", help="detector checkpoint (default: the shipped weights)")
    args = parser.parse_args()
    print(json.dumps(run(args.world, args.views, args.seed, weights=args.weights), indent=2))
