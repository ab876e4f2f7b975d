"""An episode as a task, and the one interface every backend of the runner offers.

A task is ``(variant name, episode index, video?)`` (:class:`EpisodeTask`); with the resolved experiment as
a plain dict (``Resolved.to_dict()``, what ``config.yaml`` holds) it is all a worker needs: each episode
depends only on its variant and seed. :func:`fly_episode` flies one into a directory and returns its metrics;
the local process pool, the in-process path, Ray tasks and ``marl-land replay`` all call it.

A backend is a function with the signature of :class:`RunTasks` (:func:`marl_land.runner.local.run_tasks`,
:func:`marl_land.runner.ray_backend.run_tasks`): it flies the tasks and hands each finished episode's
metrics to ``finished`` once its files are in the run directory; the caller appends the line.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np

from marl_land.runner.rundir import trajectory_path, video_path

Finished = Callable[[dict[str, Any]], None]
"""Called with one finished episode's metrics (in the order episodes finish, which is any order)."""


class EpisodeTask(NamedTuple):
    """One episode to fly: the variant's name, the episode's index (its seed is ``spec.seed + index``) and
    whether to record its video."""

    variant: str
    index: int
    video: bool


class RunTasks(Protocol):
    """The interface of a backend: fly ``tasks`` of the experiment ``config`` into ``run_dir``.

    Args:
        config: the resolved experiment as a dict (``Resolved.to_dict()``).
        tasks: the episodes to fly.
        run_dir: the run directory: each episode's trajectory (and video) is written there before
            ``finished`` is called with its metrics.
        finished: called once per finished episode.
        workers: episodes flown at once (the local backend: processes; 1 flies them in this process).

    On an exception (Ctrl-C, SIGTERM, a failed episode) the episodes still running are stopped and the
    exception propagates; what was handed to ``finished`` stays.
    """

    def __call__(
        self,
        config: dict[str, Any],
        tasks: Sequence[EpisodeTask],
        run_dir: Path,
        finished: Finished,
        workers: int,
    ) -> None: ...


def fly_episode(config: dict[str, Any], task: EpisodeTask, out_dir: str | Path) -> dict[str, Any]:
    """Fly one episode; save its trajectory (and video) under ``out_dir``; return its metrics.

    A top-level function of plain arguments, so that a spawned pool worker or a Ray task can run it.
    """
    from marl_land.runner.episode import run_episode
    from marl_land.runner.experiment import Resolved

    resolved = Resolved.from_dict(config)
    variant = next(v for v in resolved.variants if v.name == task.variant)
    result = run_episode(resolved, variant, task.index, record_video=task.video)
    out = Path(out_dir)
    traj = trajectory_path(out, variant.name, task.index)
    traj.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(traj, **result["trajectory"])
    if task.video and result["frames"]:
        import imageio.v2 as imageio

        video = video_path(out, variant.name, task.index)
        video.parent.mkdir(exist_ok=True)
        fps = resolved.spec.video_fps
        with imageio.get_writer(video, fps=fps, macro_block_size=2) as writer:
            for frame in result["frames"]:
                writer.append_data(frame)
    return result["metrics"]
