"""Record the cameras' frames of episodes; replay them through the perception stack in a tight loop.

A memory checker (valgrind, glibc's ``MALLOC_CHECK_=3`` and ``MALLOC_PERTURB_``, an AddressSanitizer build of
a native library) slows a program 2-100x: a whole episode under it is minutes, and a crash that needs
thousands of episodes to show is out of reach. These two harnesses take the native calls of the vision loop
out of the episode, so that a checker sees millions of them (``benchmarks/memcheck.py`` runs them under
each checker):

* :func:`record` flies episodes of an experiment in this process, with the runner's own
  :func:`~marl_land.runner.episode.run_episode`, and saves each drone's new camera frames (every
  ``every``-th; exactly the images its policy received) as ``<variant>__<episode>.npz`` (``<drone>`` arrays
  of shape (N, H, W, C) uint8, ``<drone>_t`` their capture times in s), with the run's resolved experiment
  (``config.yaml``, with provenance) beside them.
* :func:`perception_soak` (one or more recordings) rebuilds every drone's policy from each one's
  ``config.yaml`` (its own tag detector and
  parameters, localiser with its calibrated intrinsics and tag map, YOLO detector with its runtime and
  NMS thresholds) and loops over the frames calling, per frame, what the policy would: tag detection,
  PnP on the tags it knows, the detector (with NMS) where the policy has one, and the constant-velocity
  Kalman filter of the tracking rule on the best box, until ``calls`` native calls (tag detection + PnP +
  detector) have been made.

Figures of :func:`perception_soak`: ``calls`` per component and in all, ``frames`` (distinct recorded frames),
``passes`` over them, ``fixes`` (PnP fixes that succeeded), ``boxes`` (detections kept), ``rss_start_mb`` /
``rss_end_mb`` and ``wall_s``. A native crash ends the process: the figures are what a run that did not
crash prints.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from marl_land.bench.soak import rss_mb

__all__ = ["FRAMES_SUFFIX", "perception_soak", "record"]

FRAMES_SUFFIX = ".npz"


def record(
    experiment: str | Path,
    out: Path,
    episodes: int = 1,
    seed: int | None = None,
    policies: Sequence[str] = (),
    every: int = 1,
    progress: bool = False,
) -> dict[str, Any]:
    """Fly ``episodes`` episodes of each variant of ``experiment`` (``policies``: only these) and save
    their frames under ``out`` (module docstring).

    :param experiment: experiment name or path.
    :param out: output directory (created; must not hold a recording).
    :param episodes: episodes per variant (seeds ``seed .. seed + episodes - 1``).
    :param seed: the first seed (default: the experiment's).
    :param policies: fly only these policies of the experiment (their agent files' stems).
    :param every: keep every ``every``-th new frame of each camera (1: all).
    :return: ``{"episodes", "frames": {drone: count}, "bytes", "wall_s", "out"}``.
    :raises ValueError: a bad argument, an experiment that does not load, or ``out`` holding a recording.
    """
    from marl_land.config import ExperimentSpec, load_experiment
    from marl_land.runner import provenance
    from marl_land.runner.command import select_policies
    from marl_land.runner.episode import run_episode
    from marl_land.runner.experiment import resolve
    from marl_land.runner.rundir import CONFIG_FILE, PROVENANCE_KEY, episode_stem, write_config

    if episodes < 1 or every < 1:
        raise ValueError(f"frames: episodes and --every must be >= 1, got {episodes} and {every}")
    spec, path = load_experiment(experiment)
    updates: dict[str, Any] = {"episodes": episodes, "video": False}
    if seed is not None:
        updates["seed"] = seed
    spec = ExperimentSpec.model_validate({**spec.model_dump(), **updates})
    if policies:
        spec = select_policies(spec, list(policies), "--policy")
    resolved = resolve(spec, path)
    if (out / CONFIG_FILE).exists():
        raise ValueError(f"{out}: already holds a recording (choose another --out)")
    out.mkdir(parents=True, exist_ok=True)
    write_config(out, {**resolved.to_dict(), PROVENANCE_KEY: provenance.collect(resolved.world.renderer)})
    t0 = time.perf_counter()
    counts: dict[str, int] = {}
    total_bytes = 0
    for variant in resolved.variants:
        for index in range(spec.episodes):
            sink = _FrameSink(every)
            run_episode(resolved, variant, index, observe=sink)
            arrays = sink.arrays()
            for drone, images in sink.frames.items():
                counts[drone] = counts.get(drone, 0) + len(images)
            target = out / f"{episode_stem(variant.name, index)}{FRAMES_SUFFIX}"
            tmp = target.with_name(target.name + ".tmp.npz")
            np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]  # the **mapping meets allow_pickle: bool
            tmp.replace(target)
            total_bytes += target.stat().st_size
            if progress:
                n = sum(len(v) for v in sink.frames.values())
                print(f"frames: {target.name}: {n} frames", flush=True)
    return {
        "episodes": len(resolved.variants) * spec.episodes,
        "frames": counts,
        "bytes": total_bytes,
        "wall_s": round(time.perf_counter() - t0, 1),
        "out": str(out),
    }


class _FrameSink:
    """The ``observe`` hook of :func:`record`: keeps every ``every``-th new frame of each drone."""

    def __init__(self, every: int) -> None:
        self.every = every
        self.frames: dict[str, list[np.ndarray]] = {}
        self.stamps: dict[str, list[float]] = {}
        self._seen: dict[str, int] = {}
        self._last: dict[str, float] = {}

    def __call__(self, drone: str, obs: Any) -> None:
        stamp = float(obs["image_stamp"][0])
        if self._last.get(drone) == stamp:
            return  # not a new frame: the policy sees the same picture again
        self._last[drone] = stamp
        k = self._seen.get(drone, 0)
        self._seen[drone] = k + 1
        if k % self.every == 0:
            self.frames.setdefault(drone, []).append(np.array(obs["image"], dtype=np.uint8, copy=True))
            self.stamps.setdefault(drone, []).append(stamp)

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for drone, images in self.frames.items():
            out[drone] = np.stack(images)
            out[f"{drone}_t"] = np.asarray(self.stamps[drone])
        return out


def _recordings(frames_dir: Path) -> list[Path]:
    files = sorted(p for p in frames_dir.glob(f"*{FRAMES_SUFFIX}") if not p.name.endswith(".tmp.npz"))
    if not files:
        raise ValueError(f"{frames_dir}: no recorded frames (make them with: marl-land bench frames)")
    return files


def _load_frames(files: list[Path], drones: Sequence[str]) -> dict[str, list[np.ndarray]]:
    """Every recorded frame per drone, decompressed once (the loop then touches no file)."""
    out: dict[str, list[np.ndarray]] = {d: [] for d in drones}
    for path in files:
        with np.load(path, allow_pickle=False) as data:
            for drone in drones:
                if drone in data.files:
                    out[drone].extend(np.ascontiguousarray(f) for f in data[drone])
    return out


class _Perception:
    """One drone's perception calls, from its policy as the agent file builds it."""

    def __init__(self, policy: Any, drone: str) -> None:
        self.drone = drone
        # Level I's tag follower has its tag detector and localiser itself; a lander, in its pose estimator.
        estimator = getattr(policy, "pose", None)
        self.tags = estimator.tag_detector if estimator is not None else policy.detector
        self.localizer = estimator.localizer if estimator is not None else policy.localizer
        self.wanted = getattr(getattr(policy, "spec", None), "tag_id", None)  # the follower's one tag
        params = getattr(policy, "params", None)
        self.yolo = None
        if getattr(params, "detector", None) == "yolo":
            self.yolo = policy.watcher.load()  # the policy's own, with its runtime and NMS thresholds
        self.kf = None
        if self.yolo is not None:
            from marl_land.perception.tracking import ConstantVelocityKF

            self.kf = ConstantVelocityKF(accel_std=2.0)
        self.calls = {"tag_detection": 0, "pnp": 0, "detector": 0, "tracking_filter": 0}
        self.fixes = self.boxes = 0
        self._prior = None

    def frame(self, image: np.ndarray, dt: float) -> int:
        """Run the stack on one frame; returns the native calls made (tags + PnP + detector)."""
        gray = image[:, :, 0] if image.shape[2] == 1 else image
        tags = self.tags.detect(gray)
        self.calls["tag_detection"] += 1
        if self.wanted is not None:
            tags = [d for d in tags if d.id == self.wanted]
        fix = self.localizer.locate(tags, prior=self._prior)
        self.calls["pnp"] += 1
        self.fixes += int(fix.ok)
        self._prior = fix if fix.ok else None
        made = 2
        if self.yolo is not None:
            rgb = np.repeat(image, 3, axis=2) if image.shape[2] == 1 else image
            found = self.yolo(rgb)
            self.calls["detector"] += 1
            self.boxes += len(found)
            made += 1
            assert self.kf is not None
            if found:
                box = np.asarray(found[0][0], dtype=float)
                # The box centre and width as a pseudo-position: the filter's arithmetic, not its meaning.
                z, R = np.array([box[0], box[1], box[2]]), np.eye(3)
                if self.kf.initialised:
                    self.kf.predict(dt)
                    self.kf.update(z, R)
                else:
                    self.kf.start(z, R)
                self.calls["tracking_filter"] += 1
        return made


def _cycle(frames: dict[str, list[np.ndarray]]) -> Iterator[tuple[str, np.ndarray]]:
    """The recorded frames of every drone, interleaved as the cameras deliver them, once."""
    longest = max(len(v) for v in frames.values())
    for k in range(longest):
        for drone, images in frames.items():
            if k < len(images):
                yield drone, images[k]


def perception_soak(
    frames_dirs: Path | Sequence[Path], calls: int = 100_000, progress: bool = False
) -> dict[str, Any]:
    """Replay the frames recorded in ``frames_dirs`` through each drone's perception until ``calls``
    native calls have been made (module docstring).

    :param frames_dirs: one or more directories written by :func:`record` (each with its own experiment:
        its frames go through its own drones' perception).
    :param calls: tag detections + PnP solves + detector forwards to make, >= 1.
    :param progress: print a line every pass over the frames.
    :raises ValueError: a directory without a recording, or ``calls < 1``.
    """
    if calls < 1:
        raise ValueError(f"soak: --calls must be >= 1, got {calls}")
    dirs = [Path(frames_dirs)] if isinstance(frames_dirs, (str, Path)) else [Path(d) for d in frames_dirs]
    if not dirs:
        raise ValueError("soak: give at least one --frames-dir")
    recordings = [_Recording(d) for d in dirs]
    frames = [(r.stacks[d], image, r.rates[d]) for r in recordings for d, image in _cycle(r.frames)]
    rss0, t0 = rss_mb(), time.perf_counter()
    made = passes = 0
    while made < calls:
        for stacks, image, rate in frames:
            for stack in stacks:
                made += stack.frame(image, 1.0 / rate)
            if made >= calls:
                break
        passes += 1
        if progress:
            print(f"soak: pass {passes}: {made} calls, {time.perf_counter() - t0:.0f} s", flush=True)
    by_component: dict[str, int] = {}
    every = [s for r in recordings for per in r.stacks.values() for s in per]
    for stack in every:
        for name, n in stack.calls.items():
            by_component[name] = by_component.get(name, 0) + n
    counts: dict[str, int] = {}
    for r in recordings:
        for d, v in r.frames.items():
            counts[d] = counts.get(d, 0) + len(v)
    return {
        "calls": made,
        "calls_by_component": by_component,
        "frames": counts,
        "recordings": sum(len(r.files) for r in recordings),
        "passes": passes,
        "fixes": sum(s.fixes for s in every),
        "boxes": sum(s.boxes for s in every),
        "rss_start_mb": round(rss0, 1),
        "rss_end_mb": round(rss_mb(), 1),
        "wall_s": round(time.perf_counter() - t0, 1),
        "us_per_call": round(1e6 * (time.perf_counter() - t0) / max(made, 1), 1),
    }


class _Recording:
    """One recording directory: its frames per drone, and the perception of each drone's agents."""

    def __init__(self, frames_dir: Path) -> None:
        from marl_land.policies.registry import build_policy
        from marl_land.runner.experiment import Resolved
        from marl_land.runner.rundir import CONFIG_FILE, read_config

        stored = read_config(frames_dir)
        if stored is None:
            raise ValueError(f"{frames_dir}: no {CONFIG_FILE} (not a recording of marl-land bench frames)")
        resolved = Resolved.from_dict(stored, str(frames_dir / CONFIG_FILE))
        self.files = _recordings(frames_dir)
        world = resolved.world
        control_dt = 1.0 / world.physics.control_hz
        # One perception per drone and agent file (the recorded frames are each drone's own camera).
        built: dict[str, _Perception] = {}
        for variant in resolved.variants:
            for drone, agent in variant.agents.items():
                key = f"{drone}:{agent.source or agent.policy}"
                if key not in built:
                    built[key] = _Perception(build_policy(agent, world, control_dt, drone), drone)
        frames = _load_frames(self.files, sorted({s.drone for s in built.values()}))
        self.frames = {d: v for d, v in frames.items() if v}
        if not self.frames:
            raise ValueError(f"{frames_dir}: the recording holds no frames of its drones")
        self.stacks = {d: [s for s in built.values() if s.drone == d] for d in self.frames}
        self.rates = {d: world.drones[d].camera.rate_hz for d in self.frames}
