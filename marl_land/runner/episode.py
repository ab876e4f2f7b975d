"""One episode: the policies fly the drones through the PettingZoo parallel API; metrics come from ``infos``.

Policies get observations only. The runner reads the ground truth in ``infos`` (and the policies' ``debug``
dicts, for their decisions) to score the episode; nothing flows back. Per-episode metrics
(:func:`run_episode`'s ``"metrics"``; times in s from the episode start, distances in m):

* ``level{1,2}_landed`` / ``_on_target`` / ``_landing_error_m`` (horizontal distance from the drone's centre
  to its site's centre at touch-down) / ``_landed_at_s`` (touch-down time) / ``_crashed``;
* ``success``: both landed on target, no crash, no contact; ``contact``: any drone-drone contact;
* ``min_separation_m`` / ``min_separation_xy_m``: smallest 3D / horizontal distance between the drones'
  centres while Level I is airborne; ``intrusion_s``: time Level II spent in Level I's safety cylinder;
* ``level2_state_s``: time Level II's policy spent in each state; ``level2_waiting_s``;
* ``level2_sees_level1_s``: Level II's policy first switched to ``waiting`` (it detected Level I);
* ``decision_at_s``: when Level II's policy decided Level I had landed (first switch to ``moving``);
  ``decision_latency_s`` = that minus Level I's true touch-down (negative: a premature, unsafe decision);
* ``detector``: over Level II's new frames while its policy looks for Level I (states ``normal`` and
  ``waiting``), ``hits`` (a kept box with IoU >= 0.5 with Level I's true box),
  ``misses`` (true box, no such box), ``false_positives`` (kept boxes matching no true box), ``frames``.
* ``detector_backend``: the runtime of Level II's YOLO forward (``"torch"`` or ``"onnx"``; None when no
  YOLO detector ran: oracle, no avoidance).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from marl_land.detection.boxes import box_iou
from marl_land.runner.experiment import Resolved, Variant

MATCH_IOU = 0.5
"""A detection matches Level I's true box at this IoU or more (the detector's mAP50 criterion)."""


def _iou(a: Any, b: Any) -> float:
    """IoU of two ``[x, y, w, h]`` boxes (the detection package's, for one pair)."""
    return float(box_iou([a], [b])[0, 0])


@dataclass
class _Log:
    """Per-step records of an episode (the trajectory file and the plots are made from these)."""

    t: list[float] = field(default_factory=list)
    pos: dict[str, list[list[float]]] = field(default_factory=lambda: {"level_1": [], "level_2": []})
    vel: dict[str, list[list[float]]] = field(default_factory=lambda: {"level_1": [], "level_2": []})
    state: list[str] = field(default_factory=list)
    f: list[float] = field(default_factory=list)
    box: list[list[float]] = field(default_factory=list)
    true_box: list[list[float]] = field(default_factory=list)
    separation: list[float] = field(default_factory=list)
    l1_airborne: list[bool] = field(default_factory=list)
    intrusion: list[bool] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        states = sorted(set(self.state))
        return {
            "t": np.asarray(self.t),
            "level1_position": np.asarray(self.pos["level_1"]),
            "level2_position": np.asarray(self.pos["level_2"]),
            "level1_velocity": np.asarray(self.vel["level_1"]),
            "level2_velocity": np.asarray(self.vel["level_2"]),
            "level2_state": np.asarray([states.index(s) for s in self.state], np.int16),
            "level2_state_names": np.asarray(states),
            "f_px": np.asarray(self.f),
            "box": np.asarray(self.box).reshape(-1, 4),
            "true_box": np.asarray(self.true_box).reshape(-1, 4),
            "separation_m": np.asarray(self.separation),
            "level1_airborne": np.asarray(self.l1_airborne),
            "intrusion": np.asarray(self.intrusion),
        }


def _level2_state(debug: dict[str, Any]) -> str:
    return str(debug.get("state", debug.get("phase", "n/a")))


def _annotated_camera(
    obs: dict[str, np.ndarray], debug: dict[str, Any], sigma: float | None, t: float
) -> np.ndarray:
    import cv2

    img = np.ascontiguousarray(obs["image"]).copy()
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    for box, conf in debug.get("boxes") or []:
        x, y, w, h = (float(v) for v in box)
        cv2.rectangle(
            img, (int(x - w / 2), int(y - h / 2)), (int(x + w / 2), int(y + h / 2)), (255, 40, 40), 2
        )
        cv2.putText(img, f"{conf:.2f}", (int(x - w / 2), int(y - h / 2) - 4), 0, 0.45, (255, 40, 40), 1)
    f = debug.get("f")
    lines = [f"t = {t:5.1f} s   state: {_level2_state(debug)}"]
    if f is not None:
        lines.append(f"f(t) = {f:.0f} px" + (f" (sigma {sigma:.0f})" if sigma else ""))
    for i, text in enumerate(lines):
        cv2.putText(img, text, (8, 20 + 20 * i), 0, 0.55, (0, 0, 0), 3)
        cv2.putText(img, text, (8, 20 + 20 * i), 0, 0.55, (255, 255, 255), 1)
    return img


def _video_frame(overview: np.ndarray, camera: np.ndarray) -> np.ndarray:
    import cv2

    h = overview.shape[0]
    scale = h / camera.shape[0]
    cam = cv2.resize(camera, (round(camera.shape[1] * scale), h), interpolation=cv2.INTER_LINEAR)
    frame = np.concatenate([overview, cam], axis=1)
    # Even sizes for H.264.
    return frame[: frame.shape[0] // 2 * 2, : frame.shape[1] // 2 * 2]


def run_episode(
    resolved: Resolved, variant: Variant, index: int, record_video: bool = False
) -> dict[str, Any]:
    """Fly episode ``index`` of ``variant``; returns ``{"metrics", "trajectory", "frames"}``.

    The episode depends only on ``(resolved, variant, index)``: the env and the policies are seeded with
    ``spec.seed + index`` and torch runs single-threaded (so results do not depend on the worker count):
    set here if torch is loaded already, else by the policy that loads it (the detector and the learned
    policy run their forward on one thread). torch is not imported for an episode that does not need it
    (the detector on ONNX Runtime): that import alone is ~1.5 s.
    """
    from marl_land.env.landing import LandingEnv
    from marl_land.env.specs import build_policy

    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
    spec = resolved.spec
    seed = spec.seed + index
    wall0 = time.perf_counter()
    control_dt = 1.0 / resolved.world.physics.control_hz
    policies = {
        role: build_policy(agent, resolved.world, control_dt) for role, agent in variant.agents.items()
    }
    oracle = any("oracle_bbox" in getattr(pol, "privileged_keys", ()) for pol in policies.values())
    env = LandingEnv(
        world=resolved.world,
        scenario=spec.scenario,
        reward=spec.env.reward,
        max_cycles=max(1, round(spec.max_time / control_dt)),
        render_mode="rgb_array" if record_video else None,
        render_cameras=spec.env.render_cameras,
        oracle_bbox=oracle,
        agents={role: a.source for role, a in variant.agents.items()},
    )
    try:
        for pol in policies.values():
            pol.reset(seed)
        obs, infos = env.reset(seed=seed)
        last_info = dict(infos)
        # Detector figures only for policies that run one (a lander without avoidance reports no boxes).
        detects = hasattr(getattr(policies["level_2"], "params", None), "detector")
        log = _Log()
        events: list[dict[str, Any]] = []
        det = {"frames": 0, "hits": 0, "misses": 0, "false_positives": 0}
        states: dict[str, float] = {}
        decision_at: float | None = None
        seen_at: float | None = None
        last_stamp = -1.0
        frames: list[np.ndarray] = []
        next_frame_t = 0.0
        sigma = None
        last_f = None
        while env.agents:
            actions = {a: policies[a].act(obs[a]) for a in env.agents}
            t = float(last_info["level_2"]["time"])
            dbg2 = policies["level_2"].debug
            state = _level2_state(dbg2)
            sigma = dbg2.get("sigma_px", sigma)
            if "level_2" in env.agents:
                states[state] = states.get(state, 0.0) + control_dt
                if decision_at is None and state == "moving":
                    decision_at = t
                if seen_at is None and state == "waiting":
                    seen_at = t
                stamp = float(obs["level_2"]["image_stamp"][0])
                # The rules run the detector only until they decide (normal flight and waiting).
                if stamp != last_stamp and detects and state in ("normal", "waiting"):
                    last_stamp = stamp
                    truth = last_info["level_2"]["level_1_bbox"]
                    kept = [b for b, _ in dbg2["boxes"] or []]
                    det["frames"] += 1
                    matched = truth is not None and any(_iou(b, truth) >= MATCH_IOU for b in kept)
                    det["hits"] += int(matched)
                    det["misses"] += int(truth is not None and not matched)
                    det["false_positives"] += len(kept) - int(matched)
            if record_video and t + 1e-9 >= next_frame_t:
                next_frame_t += 1.0 / spec.video_fps
                frames.append(_video_frame(env.render(), _annotated_camera(obs["level_2"], dbg2, sigma, t)))
            log.t.append(t)
            for role in ("level_1", "level_2"):
                log.pos[role].append(list(last_info[role]["pose"]["position"]))
                log.vel[role].append(list(last_info[role]["velocity"]))
            log.state.append(state)
            # f(t) where a sample computed a new value (the debug dict holds the last one in between).
            f = dbg2.get("f")
            log.f.append(math.nan if f is None or f == last_f else float(f))
            last_f = f
            boxes = dbg2.get("boxes") or []
            log.box.append(list(boxes[0][0]) if boxes else [math.nan] * 4)
            truth = last_info["level_2"]["level_1_bbox"]
            log.true_box.append(list(truth) if truth is not None else [math.nan] * 4)
            log.separation.append(last_info["level_2"]["separation"]["xyz"])
            log.l1_airborne.append(last_info["level_2"]["other_airborne"])
            log.intrusion.append(bool(last_info["level_2"]["in_safety_cylinder"]))
            obs_new, _, _, _, infos = env.step(actions)
            for role, info in infos.items():
                last_info[role] = info
                if role == "level_2" or "level_2" not in infos:
                    events.extend(info["events"])
            obs = {**obs, **obs_new}
        metrics = _metrics(resolved, last_info, log, events, states, decision_at, det)
        metrics.update(
            {
                "variant": variant.name,
                "policy": variant.policy,
                "cell": variant.cell,
                "episode": index,
                "seed": seed,
                "scenario": last_info["level_2"]["scenario"],
                "level2_sees_level1_s": None if seen_at is None else round(seen_at, 4),
                "sigma_px": sigma,
                # Which runtime ran Level II's detector ("torch" / "onnx"; None: no YOLO detector ran).
                "detector_backend": getattr(policies["level_2"], "detector_backend", None),
                "sim_time_s": round(float(last_info["level_2"]["time"]), 4),
                "wall_time_s": round(time.perf_counter() - wall0, 2),
            }
        )
        return {"metrics": metrics, "trajectory": log.arrays(), "frames": frames}
    finally:
        env.close()


def _metrics(
    resolved: Resolved,
    last_info: dict[str, dict[str, Any]],
    log: _Log,
    events: list[dict[str, Any]],
    states: dict[str, float],
    decision_at: float | None,
    det: dict[str, int],
) -> dict[str, Any]:
    world = resolved.world
    out: dict[str, Any] = {}
    for role, short, site in (
        ("level_1", "level1", world.pad.position),
        ("level_2", "level2", world.zone.position),
    ):
        info = last_info[role]
        landed = [e for e in events if e["type"] == "landed" and e["drone"] == role]
        x, y, _ = info["pose"]["position"]
        out[f"{short}_landed"] = bool(info["landed"])
        out[f"{short}_on_target"] = bool(info["landed"] and info["on_target"])
        out[f"{short}_crashed"] = bool(info["crashed"] or info["out_of_bounds"])
        out[f"{short}_landing_error_m"] = (
            round(math.hypot(x - site[0], y - site[1]), 4) if info["landed"] else None
        )
        out[f"{short}_landed_at_s"] = round(landed[-1]["time"], 4) if landed and info["landed"] else None
    contact = any(e["type"] == "contact" for e in events)
    out["contact"] = contact
    out["success"] = bool(
        out["level1_on_target"] and out["level2_on_target"] and not contact
        and not out["level1_crashed"] and not out["level2_crashed"]
    )  # fmt: skip
    sep = np.asarray(log.separation)
    airborne = np.asarray(log.l1_airborne, dtype=bool)
    p1, p2 = np.asarray(log.pos["level_1"]), np.asarray(log.pos["level_2"])
    sep_xy = np.hypot(*(p1[:, :2] - p2[:, :2]).T) if len(p1) else np.zeros(0)
    out["min_separation_m"] = round(float(sep[airborne].min()), 4) if airborne.any() else None
    out["min_separation_xy_m"] = round(float(sep_xy[airborne].min()), 4) if airborne.any() else None
    out["intrusion_s"] = round(sum(log.intrusion) / world.physics.control_hz, 4)
    out["level2_state_s"] = {k: round(v, 4) for k, v in sorted(states.items())}
    out["level2_waiting_s"] = round(states.get("waiting", 0.0), 4)
    out["decision_at_s"] = None if decision_at is None else round(decision_at, 4)
    l1_down = out["level1_landed_at_s"]
    out["decision_latency_s"] = (
        None if decision_at is None or l1_down is None else round(decision_at - l1_down, 4)
    )
    out["detector"] = dict(det)
    out["events"] = [{k: v for k, v in e.items() if k != "position"} for e in events]
    return out
