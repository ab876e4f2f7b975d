"""Measure the real Level II perception errors, to fit the emulator of :mod:`marl_land.baseline.emulated`.

Flies rendered episodes of an experiment (default ``compare_level2``'s randomised scenarios) with Level I's
agent file and the paper rule for Level II (the shipped YOLOv4-tiny detector, NMS 0.5 / 0.4, PnP fused with
the IMU), and on each NEW Level II frame records, against the ground truth in ``infos``:

* the detector's kept boxes (run on every frame, also after the rule's decision, where the rule itself
  stops detecting) versus Level I's true box (``level_1_bbox``, from the segmentation mask);
* whether a PnP fix came (the lander's fix counter), the fix's position and heading errors, and the fused
  estimate's error (``position_estimate`` minus the true position), with the true height.

``python -m marl_land.baseline.fit --episodes 3 --json`` prints the figures (:func:`summarise`).
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from typing import Any

import numpy as np

from marl_land.detection.boxes import MATCH_IOU, box_iou, touches_border
from marl_land.geometry import wrap_angle
from marl_land.scripted import yaw_of

"""A kept box is a hit at this IoU with the true box (as the runner counts)."""


def _iou(a: Any, b: Any) -> float:
    """IoU of two ``[x, y, w, h]`` boxes (the detection package's, for one pair)."""
    return float(box_iou([a], [b])[0, 0])


def _cached(cache: dict[str, Any], image: np.ndarray) -> list:
    return cache["dets"]


def record(
    experiment: str = "compare_level2",
    episodes: int = 3,
    seed: int = 7000,
    max_time: float = 60.0,
    level2: str = "level2_paper_rule",
) -> list[dict]:
    """Per-new-frame records of ``episodes`` rendered episodes (seeds ``seed + i``), Level II flown by the
    agent file ``level2`` (a lander: the fix counter and the estimate are read from it)."""
    import torch

    from marl_land.config import load_agent, load_experiment
    from marl_land.detection import Detector
    from marl_land.envs.landing import LandingEnv
    from marl_land.policies.lander import Lander
    from marl_land.policies.registry import build_policy
    from marl_land.runner.experiment import resolve

    torch.set_num_threads(1)
    spec, path = load_experiment(experiment)
    resolved = resolve(spec, path)
    variant = resolved.variants[0]
    agents = dict(variant.agents)
    agents["level_2"] = load_agent(level2)
    world = resolved.world
    control_dt = 1.0 / world.physics.control_hz
    detector = Detector.load()
    rows: list[dict] = []
    for i in range(episodes):
        pols = {r: build_policy(a, world, control_dt) for r, a in agents.items()}
        lander = pols["level_2"]
        assert isinstance(lander, Lander) and lander.watcher is not None  # the records read its parts
        cache: dict[str, Any] = {"dets": []}
        # The lander reuses the detections computed below for this frame (the detector runs once a frame).
        lander.watcher.detector = functools.partial(_cached, cache)
        env = LandingEnv(world=world, scenario=spec.scenario, max_cycles=round(max_time / control_dt))
        obs, infos = env.reset(seed=seed + i)
        for pol in pols.values():
            pol.reset(seed + i)
        last = dict(infos)
        stamp = None
        t0 = time.perf_counter()
        while env.agents and "level_2" in env.agents:
            o2 = obs["level_2"]
            new = float(o2["image_stamp"][0]) != stamp
            if new:
                stamp = float(o2["image_stamp"][0])
                cache["dets"] = detector(o2["image"])
            fixes = lander.pose.fixes
            actions = {a: pols[a].act(obs[a]) for a in env.agents}
            est = lander.pose
            if new:
                info = last["level_2"]
                truth = np.asarray(info["pose"]["position"], dtype=float)
                rows.append(
                    {
                        "episode": i,
                        "t": float(info["time"]),
                        "true_box": info["level_1_bbox"],
                        "dets": [(list(map(float, b)), float(c)) for b, c in cache["dets"]],
                        "fix": est.fixes > fixes,
                        "fix_error": (np.asarray(est.fix.position) - truth).tolist()
                        if est.fixes > fixes
                        else None,
                        # The fix's heading minus the true one, rad (the fix of this frame, if any).
                        "fix_yaw_error": wrap_angle(est.fix.yaw - yaw_of(info["pose"]["quaternion"]))
                        if est.fixes > fixes
                        else None,
                        "est_error": (est.position - truth).tolist(),
                        "height": float(o2["height"][0]),
                        # The true body pose of the frame's control tick (for the fix-visibility fit).
                        "position": truth.tolist(),
                        "quaternion": list(map(float, info["pose"]["quaternion"])),
                        "state": lander.state,
                    }
                )
            obs_new, _, _, _, infos = env.step(actions)
            last.update(infos)
            obs = {**obs, **obs_new}
        env.close()
        print(f"episode {i}: {len([r for r in rows if r['episode'] == i])} frames, "
              f"{time.perf_counter() - t0:.0f} s wall", flush=True)  # fmt: skip
    return rows


def summarise(rows: list[dict], image_size: tuple[int, int]) -> dict[str, Any]:
    """The error figures the emulator uses (pixels at the rendered size ``image_size`` = (width, height),
    metres)."""
    airborne = [r for r in rows if r["state"] != "takeoff" or r["height"] > 0.05]
    with_truth = [r for r in airborne if r["true_box"] is not None]
    without = [r for r in airborne if r["true_box"] is None]
    hits, misses, fp, dc, ds, conf, hsize, msize, fp_conf, fp_size = [], 0, 0, [], [], [], [], [], [], []
    fp_in_view = 0
    for r in airborne:
        tb = r["true_box"]
        matched = None
        if tb is not None:
            for b, c in r["dets"]:
                if _iou(b, tb) >= MATCH_IOU and matched is None:
                    matched = (b, c)
        if tb is not None:
            if matched is None:
                misses += 1
                msize.append(tb[3])
            else:
                b, c = matched
                hits.append(1)
                hsize.append(tb[3])
                dc.append([b[0] - tb[0], b[1] - tb[1]])
                ds.append([b[2] / tb[2] - 1.0, b[3] / tb[3] - 1.0])
                conf.append(c)
        for b, c in r["dets"]:
            if matched is None or b is not matched[0]:
                fp += 1
                fp_in_view += tb is not None
                fp_conf.append(c)
                fp_size.append(b[3])
    dc_a, ds_a = np.asarray(dc).reshape(-1, 2), np.asarray(ds).reshape(-1, 2)
    small = [h for h in hsize if h < 20] + [h for h in msize if h < 20]
    fix_rows = [r for r in airborne if r["fix"]]
    fe = np.asarray([r["fix_error"][:2] for r in fix_rows]).reshape(-1, 2)
    ee = np.asarray([r["est_error"][:2] for r in airborne]).reshape(-1, 2)
    # Records saved before the heading was recorded have no yaw error.
    ye = np.asarray([r["fix_yaw_error"] for r in fix_rows if r.get("fix_yaw_error") is not None])
    bias = np.asarray(
        [ee[[r["episode"] == e for r in airborne]].mean(0) for e in {r["episode"] for r in airborne}]
    )
    low = [r for r in airborne if r["height"] < 0.3]
    high = [r for r in airborne if r["height"] >= 0.3]
    n = max(1, len(with_truth))

    def miss_rate(select: Any) -> tuple[float | None, int]:
        sel = [r for r in with_truth if select(r["true_box"])]
        missed = [not any(_iou(b, r["true_box"]) >= MATCH_IOU for b, _ in r["dets"]) for r in sel]
        return (round(sum(missed) / len(sel), 4) if sel else None), len(sel)

    inside, n_inside = miss_rate(lambda b: not touches_border(b, image_size) and b[3] >= 20)
    edge, n_edge = miss_rate(lambda b: touches_border(b, image_size) and b[3] >= 20)
    return {
        "episodes": len({r["episode"] for r in rows}),
        "frames": len(airborne),
        "frames_with_level1": len(with_truth),
        "miss_rate": round(misses / n, 4),
        "miss_rate_inside_image_ge20px": inside,
        "frames_inside_image_ge20px": n_inside,
        "miss_rate_at_image_edge_ge20px": edge,
        "frames_at_image_edge_ge20px": n_edge,
        "miss_rate_small_box_lt20px": round(sum(1 for h in msize if h < 20) / max(1, len(small)), 4),
        "false_positives_per_frame": round(fp / max(1, len(airborne)), 4),
        "false_positives_per_frame_level1_in_view": round(fp_in_view / n, 4),
        "false_positives_per_frame_level1_out_of_view": round(
            sum(len(r["dets"]) for r in without) / max(1, len(without)), 4
        ),
        "fp_confidence_mean": round(float(np.mean(fp_conf)), 3) if fp_conf else None,
        "fp_box_height_px_median": round(float(np.median(fp_size)), 1) if fp_size else None,
        "centre_error_mean_px": np.round(dc_a.mean(0), 2).tolist() if len(dc) else None,
        "centre_error_std_px": np.round(dc_a.std(0), 2).tolist() if len(dc) else None,
        "size_error_mean_rel": np.round(ds_a.mean(0), 3).tolist() if len(ds) else None,
        "size_error_std_rel": np.round(ds_a.std(0), 3).tolist() if len(ds) else None,
        "hit_confidence_mean": round(float(np.mean(conf)), 3) if conf else None,
        "hit_confidence_std": round(float(np.std(conf)), 3) if conf else None,
        "fix_rate_above_0.3m": round(sum(r["fix"] for r in high) / max(1, len(high)), 4),
        "fix_rate_below_0.3m": round(sum(r["fix"] for r in low) / max(1, len(low)), 4),
        "fix_error_mean_m": np.round(fe.mean(0), 4).tolist() if len(fe) else None,
        "fix_error_std_m": np.round(fe.std(0), 4).tolist() if len(fe) else None,
        "fix_yaw_error_mean_rad": round(float(np.mean(ye)), 5) if len(ye) else None,
        "fix_yaw_error_std_rad": round(float(np.std(ye)), 5) if len(ye) else None,
        "estimate_error_std_m": np.round(ee.std(0), 4).tolist() if len(ee) else None,
        "estimate_error_rms_m": round(float(np.sqrt((ee**2).sum(1).mean())), 4) if len(ee) else None,
        "estimate_bias_per_episode_m": np.round(bias, 4).tolist(),
        "estimate_error_max_m": round(float(np.linalg.norm(ee, axis=1).max()), 4) if len(ee) else None,
    }


def fix_visibility(
    rows: list[dict], agent: str = "level2_paper_rule", world: str = "paper_lab"
) -> dict[str, Any]:
    """Fit the emulator's geometric PnP-fix model to the records: a new frame can give a fix when at least
    the agent's ``min_tags`` board tags are wholly in view with a shortest edge of ``min_edge_px`` or more
    (:func:`marl_land.geometry.tag_edges_in_view`, the true camera pose, the calibrated intrinsics).

    Every threshold of a 1-px grid is scored by balanced accuracy (fix vs prediction, airborne frames).
    Ties are common (in the paper lab every tag in view is 20 px or more), so the LARGEST best-scoring
    threshold is returned: the strictest decoder the records allow, the safe side for other worlds.
    """
    from marl_land.config import load_agent, load_world
    from marl_land.geometry import pose, quaternion_to_matrix, tag_edges_in_view
    from marl_land.policies.registry import lander_spec

    agent_spec, world_spec = load_agent(agent), load_world(world)
    spec = lander_spec(agent_spec, world_spec, 1.0 / world_spec.physics.control_hz)
    min_tags = min(int(agent_spec.params.get("min_tags", 2)), len(spec.tag_map))
    airborne = [r for r in rows if (r["state"] != "takeoff" or r["height"] > 0.05) and "position" in r]
    if not airborne:
        raise ValueError("no airborne records with the true pose (record them again with this version)")
    edges = []
    for r in airborne:
        T = pose(quaternion_to_matrix(r["quaternion"]), r["position"]) @ spec.T_body_camera
        edges.append(sorted(tag_edges_in_view(spec.tag_map, spec.K, spec.image_size, T).values()))
    fix = np.array([bool(r["fix"]) for r in airborne])

    def predicted(min_edge: float) -> np.ndarray:
        return np.array([sum(e >= min_edge for e in es) >= min_tags for es in edges])

    def score(min_edge: float) -> float:
        pred = predicted(min_edge)
        tpr = (fix & pred).sum() / max(1, fix.sum())
        tnr = (~fix & ~pred).sum() / max(1, (~fix).sum())
        return float(tpr + tnr) / 2

    grid = [float(x) for x in range(2, 61)]
    scores = {g: score(g) for g in grid}
    top = max(scores.values())
    tied = [g for g in grid if scores[g] == top]
    best = max(tied)
    pred = predicted(best)
    return {
        "frames": len(airborne),
        "fix_frames": int(fix.sum()),
        "min_tags": min_tags,
        "min_edge_px": best,
        "min_edge_px_best_range": [min(tied), max(tied)],
        "balanced_accuracy": round(top, 4),
        "fix_rate_visible": round(float(fix[pred].mean()), 4) if pred.any() else None,
        "fix_rate_hidden": round(float(fix[~pred].mean()), 4) if (~pred).any() else None,
        "frames_visible": int(pred.sum()),
        "frames_hidden": int((~pred).sum()),
        "score_by_min_edge_px": {f"{g:g}": round(v, 4) for g, v in scores.items() if v < top},
    }


def tag_decode_sizes(
    agent: str = "level2_paper_rule", world: str = "paper_lab", distances: tuple[float, ...] | None = None
) -> list[dict[str, Any]]:
    """How small a board tag still decodes: Level II's camera rendered facing the board at 1.1 m height,
    backing away from it; per distance, the shortest tag edge in view (px) and the board tags decoded."""
    from marl_land.config import load_agent, load_world
    from marl_land.geometry import pose, rpy_to_matrix, tag_edges_in_view
    from marl_land.perception.apriltag import TagDetector
    from marl_land.policies.lander import board_heading
    from marl_land.policies.registry import lander_spec
    from marl_land.sim.world import World

    agent_spec, world_spec = load_agent(agent), load_world(world)
    spec = lander_spec(agent_spec, world_spec, 1.0 / world_spec.physics.control_hz)
    board = np.mean([c.mean(0) for c in spec.tag_map.values()], axis=0)
    yaw = board_heading(spec.tag_map)  # facing the board, as the landers hold it
    R, ahead = rpy_to_matrix([0.0, 0.0, yaw]), np.array([np.cos(yaw), np.sin(yaw)])
    detector = TagDetector(backend=agent_spec.params.get("tag_backend", "pupil"))
    out = []
    with World(world_spec, seed=0) as sim:
        cam = sim.cameras["level_2"]
        for d in distances or tuple(np.arange(3.0, 12.01, 0.5)):
            T_body = pose(R, [*(board[:2] - d * ahead), 1.1])
            found = {t.id for t in detector.detect(cam.render(T_body, sim.lighting))}
            edges = tag_edges_in_view(spec.tag_map, spec.K, spec.image_size, T_body @ spec.T_body_camera)
            out.append(
                {
                    "distance_m": round(float(d), 2),
                    "min_edge_px": round(min(edges.values()), 1) if edges else None,
                    "tags_in_view": len(edges),
                    "tags_decoded": len(found & set(spec.tag_map)),
                }
            )
    return out


def box_model_offsets(seconds: float = 20.0, seed: int = 0) -> dict[str, Any]:
    """The projected collision-bounds box (``projected_box``, the emulator's truth) against the mask box (the
    fit's truth), over a scripted ground-truth flight with Level I in Level II's view, latency 0."""
    from marl_land.envs.landing import LandingEnv
    from marl_land.envs.sensors import projected_box
    from marl_land.scripted import waypoint_rc, yaw_of

    env = LandingEnv(render_cameras=True)
    _, info = env.reset(seed=seed)
    # Level I: take off, cross in front of Level II to the pad, descend; Level II hovers near its start.
    legs = {
        "level_1": [(-1.0, 1.5, 1.2), (0.0, 3.1, 1.2), (0.0, 3.1, 0.3)],
        "level_2": [(0.6, 1.5, 0.7), (0.6, 1.5, 0.7), (0.6, 1.9, 0.7)],
    }
    rows = []
    for k in range(round(seconds / env.control_dt)):
        t = info["level_1"]["time"]
        leg = 0 if t < 4 else 1 if t < 10 else 2
        actions = {}
        for n in env.agents:
            pos = info[n]["pose"]["position"]
            rc = waypoint_rc(pos, yaw_of(tuple(info[n]["pose"]["quaternion"])), legs[n][leg], max_rc=0.4)
            if pos[2] < 0.1 and t < 2:
                rc[2] = 0.5  # above the firmware's take-off threshold
            actions[n] = rc.astype(np.float32)
        _, _, _, _, new = env.step(actions)
        info.update(new)
        if k % 4 == 0:
            assert env.sim is not None  # after reset
            mask, proj = info["level_2"]["level_1_bbox"], projected_box(env.sim, "level_2", "level_1")
            if mask is not None and proj is not None:
                rows.append([*mask, *proj])
    env.close()
    a = np.asarray(rows).reshape(-1, 8)
    d, ratio = a[:, 4:6] - a[:, 0:2], a[:, 6:8] / a[:, 2:4]
    return {
        "samples": len(a),
        "centre_offset_mean_px": np.round(d.mean(0), 2).tolist(),
        "centre_offset_std_px": np.round(d.std(0), 2).tolist(),
        "size_ratio_mean": np.round(ratio.mean(0), 3).tolist(),
        "size_ratio_std": np.round(ratio.std(0), 3).tolist(),
    }


def pad_false_positives(rows: list[dict], agent: str = "level2_paper_rule", world: str = "paper_lab") -> dict:
    """The emulator's pad false positives (``PerceptionErrors.fp_rate_pad``) from records of flights with the
    video link: over the airborne new frames whose true camera pose sees Level I's pad large (projected
    box at least ``PAD_FP_MIN_PX`` high, :func:`~marl_land.geometry.image_box`: a close, low view;
    the smaller views, counted beside it, show almost none) while Level I's true box is not on it, the kept
    boxes on the pad (IoU >= ``PAD_HIT_IOU`` with its box) per frame; beside it the other false positives
    per frame with Level I out of view and in view (``fp_rate_out_of_view_link``, ``fp_rate_link``), and
    the pad ones' confidence. ``agent`` gives the camera (its calibration and mount)."""
    from marl_land.baseline.emulated_perception import (
        PAD_CLEAR_IOU,
        PAD_FP_MIN_PX,
        PAD_HIT_IOU,
        pad_top_corners,
    )
    from marl_land.config import load_agent, load_world
    from marl_land.geometry import image_box, pose, quaternion_to_matrix
    from marl_land.policies.registry import lander_spec

    world_spec = load_world(world)
    spec = lander_spec(load_agent(agent), world_spec, 1.0 / world_spec.physics.control_hz, "level_2")
    corners = pad_top_corners(world_spec)
    pad_frames = on_pad = other_out = out_frames = other_in = in_frames = small_frames = on_small = 0
    conf: list[float] = []
    for r in (r for r in rows if r["state"] != "takeoff" or r["height"] > 0.05):  # airborne, as summarise
        T = pose(quaternion_to_matrix(r["quaternion"]), np.asarray(r["position"])) @ spec.T_body_camera
        pad = image_box(corners, spec.K, spec.image_size, T)
        truth = r["true_box"]
        dets = [b for b, c in r["dets"] if truth is None or _iou(b, truth) < MATCH_IOU]  # false positives
        hits_pad = [b for b in dets if pad is not None and _iou(b, pad) >= PAD_HIT_IOU]
        if pad is not None and (truth is None or _iou(pad, truth) < PAD_CLEAR_IOU):
            if pad[3] >= PAD_FP_MIN_PX:
                pad_frames += 1
                on_pad += len(hits_pad)
                conf += [c for b, c in r["dets"] if any(b is h for h in hits_pad)]
            else:
                small_frames += 1
                on_small += len(hits_pad)
        if truth is None:
            out_frames += 1
            other_out += len(dets) - len(hits_pad)
        else:
            in_frames += 1
            other_in += len(dets) - len(hits_pad)
    return {
        "airborne_frames": out_frames + in_frames,
        "pad_in_view_frames": pad_frames,
        "fp_on_pad": on_pad,
        "fp_rate_pad": round(on_pad / pad_frames, 4) if pad_frames else None,
        "pad_small_frames": small_frames,
        "fp_on_small_pad": on_small,
        "pad_fp_conf_mean": round(float(np.mean(conf)), 3) if conf else None,
        "level1_out_of_view_frames": out_frames,
        "fp_rate_out_of_view_not_pad": round(other_out / out_frames, 4) if out_frames else None,
        "level1_in_view_frames": in_frames,
        "fp_rate_in_view_not_pad": round(other_in / in_frames, 4) if in_frames else None,
    }


def main(argv: list[str] | None = None) -> None:
    """``python -m marl_land.baseline.fit [--experiment NAME] [--episodes N] [--seed S] [--json]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="compare_level2")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7000)
    ap.add_argument("--max-time", type=float, default=60.0)
    ap.add_argument("--level2", default="level2_paper_rule", help="Level II's agent file (a lander)")
    ap.add_argument("--save", default=None, help="write the per-frame records to this JSON file")
    ap.add_argument("--boxes", action="store_true", help="only compare the projected and the mask box")
    ap.add_argument("--rows", default=None, help="summarise records saved with --save instead of flying")
    ap.add_argument(
        "--fix-visibility", action="store_true", help="fit the geometric PnP-fix model (with --rows)"
    )
    ap.add_argument("--tag-sizes", action="store_true", help="only measure the smallest tag that decodes")
    ap.add_argument(
        "--pad", action="store_true", help="the false positives on Level I's empty pad (fp_rate_pad)"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.tag_sizes:
        print(json.dumps(tag_decode_sizes(), indent=None if args.json else 2))
        return
    if args.boxes:
        print(json.dumps(box_model_offsets()))
        return
    if args.rows:
        with open(args.rows, encoding="utf-8") as fh:
            rows = json.load(fh)
    else:
        rows = record(args.experiment, args.episodes, args.seed, args.max_time, args.level2)
    if args.save:
        with open(args.save, "w", encoding="utf-8") as fh:
            json.dump(rows, fh)
    if args.fix_visibility:
        out = fix_visibility(rows)
    elif args.pad:
        out = pad_false_positives(rows, args.level2)
    else:
        from marl_land.config import load_experiment, load_world

        camera = load_world(load_experiment(args.experiment)[0].world).drones["level_2"].camera
        out = summarise(rows, camera.render_resolution or camera.resolution)
    print(json.dumps(out, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
