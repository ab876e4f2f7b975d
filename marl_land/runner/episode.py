"""One episode: the policies fly the drones through the PettingZoo parallel API; metrics come from ``infos``.

Policies get observations only. The runner reads the ground truth in ``infos`` (and the policies' ``debug``
dicts, for their decisions) to score the episode; nothing flows back. The drones are the world's, highest
priority first; ``<d>`` below is a drone's name without its underscore (``level1`` for ``level_1``). The
*focus* drone is the first drone whose agent file the experiment compares (``level_2`` in the paper's
experiments): the state, decision and detector figures are its. Per-episode metrics (:func:`run_episode`'s
``"metrics"``; times in s from the episode start, distances in m):

* ``<d>_landed`` / ``_on_target`` / ``_landing_error_m`` (horizontal distance from the drone's centre to its
  site's centre at touch-down) / ``_landed_at_s`` (touch-down time) / ``_crashed``, for every drone;
* ``all_on_target``: every drone landed on its own site; ``success``, the mission: that, no crash, no
  contact, and no drone down while a drone of higher priority still flew (``lower_first`` below);
  ``contact``: any drone-drone contact;
* ``min_separation_m`` / ``min_separation_xy_m``: smallest 3D / horizontal distance between two drones'
  centres while the higher-priority one of the pair is airborne (over all pairs); ``intrusion_s``: time the
  drones spent in the safety cylinder of an airborne higher-priority drone;
* ``pairs``: per pair ``"<higher>|<lower>"``: ``min_separation_m``, ``min_separation_xy_m`` (while the
  higher one is airborne), ``contacts`` (count) and ``lower_first`` (the lower-priority drone touched down
  while the higher-priority one was flying: the hazard the priority scheme exists to avoid);
  ``lower_first``: any pair's;
* ``level2_state_s``: time the focus drone's policy spent in each state; ``level2_waiting_s``;
* ``level2_sees_level1_s``: the focus drone's policy first switched to ``waiting`` (it detected Level I);
* ``decision_at_s``: when the focus drone's policy decided Level I had landed (first switch to
  ``moving``); ``decision_latency_s`` = that minus Level I's true touch-down (negative: a premature, unsafe
  decision);
* ``detector``: over the focus drone's new frames its policy ran the detector on while it looks for Level I
  (states ``normal``, ``looking`` and ``waiting``; the paper's rule, waiting, detects only at its samples;
  not the frames its camera check found unusable), ``hits`` (a kept box
  with IoU >= 0.5 with Level I's true box), ``misses`` (true box, no such box), ``false_positives``
  (kept boxes matching no true box), ``frames``.
* ``detector_backend``: the runtime of the focus drone's YOLO forward (``"torch"`` or ``"onnx"``; None when
  no YOLO detector ran: oracle, no avoidance).

"Level I" is the highest-priority drone (the paper's).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from marl_land.detection.boxes import MATCH_IOU, box_iou
from marl_land.policies.base import Report
from marl_land.runner.experiment import Resolved, Variant


def _iou(a: Any, b: Any) -> float:
    """IoU of two ``[x, y, w, h]`` boxes (the detection package's, for one pair)."""
    return float(box_iou([a], [b])[0, 0])


def short(name: str) -> str:
    """A drone's name as metric keys write it: ``level_1`` -> ``level1`` (no underscore)."""
    return name.replace("_", "")


@dataclass
class EpisodeLog:
    """Per-step records of an episode (the trajectory file and the plots are made from these)."""

    names: list[str]
    t: list[float] = field(default_factory=list)
    pos: dict[str, list[list[float]]] = field(default_factory=dict)
    vel: dict[str, list[list[float]]] = field(default_factory=dict)
    flying: dict[str, list[bool]] = field(default_factory=dict)
    state: list[str] = field(default_factory=list)
    f: list[float] = field(default_factory=list)
    box: list[list[float]] = field(default_factory=list)
    true_box: list[list[float]] = field(default_factory=list)
    separation: list[float] = field(default_factory=list)
    l1_airborne: list[bool] = field(default_factory=list)
    intrusion: list[int] = field(default_factory=list)
    """How many drones are inside the safety cylinder of an airborne higher-priority drone, per step."""

    def __post_init__(self) -> None:
        for name in self.names:
            self.pos[name], self.vel[name], self.flying[name] = [], [], []

    def arrays(self) -> dict[str, np.ndarray]:
        states = sorted(set(self.state))
        per_drone = {}
        for name in self.names:
            per_drone[f"{short(name)}_position"] = np.asarray(self.pos[name]).reshape(-1, 3)
            per_drone[f"{short(name)}_velocity"] = np.asarray(self.vel[name]).reshape(-1, 3)
        return {
            "t": np.asarray(self.t),
            **per_drone,
            "level2_state": np.asarray([states.index(s) for s in self.state], np.int16),
            "level2_state_names": np.asarray(states),
            "f_px": np.asarray(self.f),
            "box": np.asarray(self.box).reshape(-1, 4),
            "true_box": np.asarray(self.true_box).reshape(-1, 4),
            "separation_m": np.asarray(self.separation),
            "level1_airborne": np.asarray(self.l1_airborne),
            "intrusion": np.asarray(self.intrusion) > 0,
        }


def _annotated_camera(
    obs: dict[str, np.ndarray], report: Report, sigma: float | None, t: float
) -> np.ndarray:
    import cv2

    img = np.ascontiguousarray(obs["image"]).copy()
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    for box, conf in report.boxes:
        x, y, w, h = (float(v) for v in box)
        cv2.rectangle(
            img, (int(x - w / 2), int(y - h / 2)), (int(x + w / 2), int(y + h / 2)), (255, 40, 40), 2
        )
        cv2.putText(img, f"{conf:.2f}", (int(x - w / 2), int(y - h / 2) - 4), 0, 0.45, (255, 40, 40), 1)
    f = report.f_px
    lines = [f"t = {t:5.1f} s   state: {report.state}"]
    if f is not None:
        lines.append(f"f(t) = {f:.0f} px" + (f" (sigma {sigma:.0f})" if sigma else ""))
    for i, text in enumerate(lines):
        cv2.putText(img, text, (8, 20 + 20 * i), 0, 0.55, (0, 0, 0), 3)
        cv2.putText(img, text, (8, 20 + 20 * i), 0, 0.55, (255, 255, 255), 1)
    return img


def video_frame(overview: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """One video frame: the overview beside a drone's (annotated) camera, scaled to its height, even-sized
    for H.264 (the runner's videos and the Tello twin's)."""
    import cv2

    h = overview.shape[0]
    scale = h / camera.shape[0]
    cam = cv2.resize(camera, (round(camera.shape[1] * scale), h), interpolation=cv2.INTER_LINEAR)
    frame = np.concatenate([overview, cam], axis=1)
    # Even sizes for H.264.
    return frame[: frame.shape[0] // 2 * 2, : frame.shape[1] // 2 * 2]


class _Recorder:
    """What the runner keeps of each step: the trajectory (:class:`EpisodeLog`) and the focus drone's figures
    (time per state, first sighting and decision, detector hits and misses on its new frames).

    Args:
        names: the drones, highest priority first (the first is Level I).
        focus: the drone whose policy's report is scored.
        control_dt: the control period, s.
        detects: whether the focus policy runs a detector (else no detector figures).
    """

    def __init__(self, names: list[str], focus: str, control_dt: float, detects: bool) -> None:
        self.names, self.focus, self.first = names, focus, names[0]
        self.control_dt, self.detects = control_dt, detects
        self.log = EpisodeLog(names)
        self.det = {"frames": 0, "hits": 0, "misses": 0, "false_positives": 0}
        self.states: dict[str, float] = {}
        self.decision_at: float | None = None
        self.seen_at: float | None = None
        self.sigma: float | None = None
        self._last_stamp = -1.0
        self._last_f: float | None = None

    def record(
        self, infos: dict[str, dict[str, Any]], report: Report, obs: dict[str, np.ndarray], alive: bool
    ) -> float:
        """Record one step (``infos``: every drone's latest info; ``report`` and ``obs``: the focus
        drone's); returns its time, s."""
        info = infos[self.focus]
        t = float(info["time"])
        state = report.state
        if report.sigma_px is not None:
            self.sigma = report.sigma_px
        truth = info["true_boxes"][self.first]
        if alive:
            self.states[state] = self.states.get(state, 0.0) + self.control_dt
            if self.decision_at is None and state == "moving":
                self.decision_at = t
            if self.seen_at is None and state == "waiting":
                self.seen_at = t
            stamp = float(obs["image_stamp"][0])
            # The rules run the detector only until they decide (normal flight, looking and waiting), and
            # only on the frames they need (Report.detected: the paper's rule, waiting, at its samples); a
            # frame the policy found unusable (blank, frozen) was not given to it.
            if (
                stamp != self._last_stamp
                and self.detects
                and report.detected
                and state in ("normal", "looking", "waiting")
                and report.camera_ok
            ):
                self._last_stamp = stamp
                kept = [b for b, _ in report.boxes]
                matched = truth is not None and any(_iou(b, truth) >= MATCH_IOU for b in kept)
                self.det["frames"] += 1
                self.det["hits"] += int(matched)
                self.det["misses"] += int(truth is not None and not matched)
                self.det["false_positives"] += len(kept) - int(matched)
        log = self.log
        log.t.append(t)
        for name in self.names:
            log.pos[name].append(list(infos[name]["pose"]["position"]))
            log.vel[name].append(list(infos[name]["velocity"]))
            log.flying[name].append(infos[name]["mode"] == "flying")
        log.state.append(state)
        # f(t) where a sample computed a new value (the report holds the last one in between).
        f = report.f_px
        log.f.append(math.nan if f is None or f == self._last_f else float(f))
        self._last_f = f
        log.box.append([float(v) for v in report.boxes[0][0]] if report.boxes else [math.nan] * 4)
        log.true_box.append(list(truth) if truth is not None else [math.nan] * 4)
        log.separation.append(info["separation"]["xyz"])
        log.l1_airborne.append(bool(info["higher_airborne"]))
        log.intrusion.append(sum(bool(infos[n].get("in_safety_cylinder")) for n in self.names[1:]))
        return t


class _Video:
    """The episode's video frames: the overview beside the focus drone's annotated camera, at ``fps``
    (None: no video)."""

    def __init__(self, fps: float | None) -> None:
        self.fps = fps
        self.frames: list[np.ndarray] = []
        self._next = 0.0

    def add(
        self, t: float, env: Any, obs: dict[str, np.ndarray], report: Report, sigma: float | None
    ) -> None:
        if self.fps is None or t + 1e-9 < self._next:
            return
        self._next += 1.0 / self.fps
        self.frames.append(video_frame(env.render(), _annotated_camera(obs, report, sigma, t)))


def run_episode(
    resolved: Resolved,
    variant: Variant,
    index: int,
    record_video: bool = False,
    observe: Callable[[str, dict[str, np.ndarray]], None] | None = None,
) -> dict[str, Any]:
    """Fly episode ``index`` of ``variant``; returns ``{"metrics", "trajectory", "frames"}``.

    ``observe(drone, observation)``, if given, sees each live drone's observation just before its policy
    does (every control step; :func:`marl_land.bench.frames.record` keeps the camera frames).

    The episode depends only on ``(resolved, variant, index)``: the env and the policies are seeded with
    ``spec.seed + index`` and torch runs single-threaded (so results do not depend on the worker count):
    set here if torch is loaded already, else by the policy that loads it (the detector and the learned
    policy run their forward on one thread). torch is not imported for an episode that does not need it
    (the detector on ONNX Runtime): that import alone is ~1.5 s.
    """
    from marl_land.envs.faults import PERCEPTION_KINDS, of_drone
    from marl_land.envs.landing import LandingEnv
    from marl_land.perception.faults import PerceptionFaults
    from marl_land.policies.registry import build_policy

    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
    spec = resolved.spec
    seed = spec.seed + index
    wall0 = time.perf_counter()
    control_dt = 1.0 / resolved.world.physics.control_hz
    world = resolved.world
    names = world.names
    focus = spec.compared[0]
    policies = {
        drone: build_policy(agent, world, control_dt, drone) for drone, agent in variant.agents.items()
    }
    oracle = any("oracle_bbox" in getattr(pol, "privileged_keys", ()) for pol in policies.values())
    env = LandingEnv(
        world=resolved.world,
        scenario=spec.scenario_for(variant.cell),
        reward=spec.env.reward,
        max_cycles=max(1, round(spec.max_time / control_dt)),
        render_mode="rgb_array" if record_video else None,
        render_cameras=spec.env.render_cameras,
        oracle_bbox=oracle,
    )
    try:
        for pol in policies.values():
            pol.reset(seed)
        obs, infos = env.reset(seed=seed)
        for drone, pol in policies.items():  # the scenario's perception faults, through the policy's seam
            faults = PerceptionFaults(of_drone(env.drawn["faults"], drone, PERCEPTION_KINDS))
            if faults:
                pol.perception_faults = faults  # type: ignore[attr-defined]  # preflight checked the seam
        last_info = dict(infos)
        rec = _Recorder(names, focus, control_dt, policies[focus].detects)
        video = _Video(spec.video_fps if record_video else None)
        events: list[dict[str, Any]] = []
        while env.agents:
            if observe is not None:
                for a in env.agents:
                    observe(a, obs[a])
            actions = {a: policies[a].act(obs[a]) for a in env.agents}
            report = policies[focus].report
            t = rec.record(last_info, report, obs[focus], alive=focus in env.agents)
            video.add(t, env, obs[focus], report, rec.sigma)
            obs_new, _, _, _, infos = env.step(actions)
            # The world's events of a step are in every live agent's info: take them from one of them.
            if infos:
                events.extend(next(iter(infos.values()))["events"])
            last_info.update(infos)
            obs = {**obs, **obs_new}
        metrics = episode_metrics(resolved, last_info, rec.log, events, rec.states, rec.decision_at, rec.det)
        metrics.update(
            {
                "variant": variant.name,
                "policy": variant.policy,
                "cell": variant.cell,
                "episode": index,
                "seed": seed,
                "scenario": last_info[names[-1]]["scenario"],
                "level2_sees_level1_s": None if rec.seen_at is None else round(rec.seen_at, 4),
                "sigma_px": rec.sigma,
                # Which runtime ran Level II's detector ("torch" / "onnx"; None: no YOLO detector ran).
                "detector_backend": getattr(policies[focus], "detector_backend", None),
                "sim_time_s": round(max(float(i["time"]) for i in last_info.values()), 4),
                "wall_time_s": round(time.perf_counter() - wall0, 2),
            }
        )
        return {"metrics": metrics, "trajectory": rec.log.arrays(), "frames": video.frames}
    finally:
        env.close()


def episode_metrics(
    resolved: Resolved,
    last_info: dict[str, dict[str, Any]],
    log: EpisodeLog,
    events: list[dict[str, Any]],
    states: dict[str, float],
    decision_at: float | None,
    det: dict[str, int],
) -> dict[str, Any]:
    """The episode's metrics (the module docstring lists them) from its last infos, log and counts: what
    the runner and the Tello twin score a flight with."""
    world = resolved.world
    names = world.names
    out: dict[str, Any] = {}
    for name in names:
        info, key, site = last_info[name], short(name), world.site(name).position
        landed = [e for e in events if e["type"] == "landed" and e["drone"] == name]
        x, y, _ = info["pose"]["position"]
        out[f"{key}_landed"] = bool(info["landed"])
        out[f"{key}_on_target"] = bool(info["landed"] and info["on_target"])
        out[f"{key}_crashed"] = bool(info["crashed"] or info["out_of_bounds"])
        out[f"{key}_landing_error_m"] = (
            round(math.hypot(x - site[0], y - site[1]), 4) if info["landed"] else None
        )
        out[f"{key}_landed_at_s"] = round(landed[-1]["time"], 4) if landed and info["landed"] else None
    contacts = [e for e in events if e["type"] == "contact"]
    out["contact"] = bool(contacts)
    out["all_on_target"] = all(out[f"{short(n)}_on_target"] for n in names)
    t = np.asarray(log.t)
    pos = {n: np.asarray(log.pos[n]).reshape(-1, 3) for n in names}
    flying = {n: np.asarray(log.flying[n], dtype=bool) for n in names}
    pairs: dict[str, dict[str, Any]] = {}
    for i, upper in enumerate(names):
        for lower in names[i + 1 :]:
            d = pos[lower] - pos[upper]
            airborne = flying[upper]
            sep, sep_xy = np.linalg.norm(d, axis=1), np.hypot(d[:, 0], d[:, 1])
            down = out[f"{short(lower)}_landed_at_s"]
            # Touch-down while the higher drone flew: its state at the last logged step before touch-down.
            k = int(np.searchsorted(t, down, side="right")) - 1 if down is not None and len(t) else -1
            pairs[f"{upper}|{lower}"] = {
                "min_separation_m": round(float(sep[airborne].min()), 4) if airborne.any() else None,
                "min_separation_xy_m": round(float(sep_xy[airborne].min()), 4) if airborne.any() else None,
                "contacts": sum(1 for e in contacts if e.get("drones") == [upper, lower]),
                "lower_first": bool(k >= 0 and flying[upper][k]),
            }
    out["pairs"] = pairs
    out["lower_first"] = any(p["lower_first"] for p in pairs.values())
    # The mission, not only its landings: the priority scheme exists to keep lower drones from landing first.
    out["success"] = bool(
        out["all_on_target"]
        and not any(out[f"{short(n)}_crashed"] for n in names)
        and not contacts
        and not out["lower_first"]
    )
    seps = [p["min_separation_m"] for p in pairs.values() if p["min_separation_m"] is not None]
    seps_xy = [p["min_separation_xy_m"] for p in pairs.values() if p["min_separation_xy_m"] is not None]
    out["min_separation_m"] = min(seps) if seps else None
    out["min_separation_xy_m"] = min(seps_xy) if seps_xy else None
    out["intrusion_s"] = round(sum(log.intrusion) / world.physics.control_hz, 4)
    out["level2_state_s"] = {k: round(v, 4) for k, v in sorted(states.items())}
    out["level2_waiting_s"] = round(states.get("waiting", 0.0), 4)
    out["decision_at_s"] = None if decision_at is None else round(decision_at, 4)
    l1_down = out[f"{short(names[0])}_landed_at_s"]
    out["decision_latency_s"] = (
        None if decision_at is None or l1_down is None else round(decision_at - l1_down, 4)
    )
    out["detector"] = dict(det)
    out["events"] = [{k: v for k, v in e.items() if k != "position"} for e in events]
    return out
