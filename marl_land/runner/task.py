"""An episode as a task, and the one interface every backend of the runner offers.

A task is ``(variant name, episode index, video?)`` (:class:`EpisodeTask`); with the resolved experiment as
a plain dict (``Resolved.to_dict()``, what ``config.yaml`` holds) it is all a worker needs: each episode
depends only on its variant and seed. :func:`fly_episode` flies one into a directory and returns its metrics;
the local process pool, the in-process path, Ray tasks and ``marl-land replay`` all call it.

A backend is a function with the signature of :class:`RunTasks` (:func:`marl_land.runner.local.run_tasks`,
:func:`marl_land.runner.ray_backend.run_tasks`): it flies the tasks and hands each finished episode's
metrics to ``finished`` once its files are in the run directory, and each episode that raised or whose
worker died to ``failed`` as an :class:`EpisodeFailure`; the caller appends the line either way, and the
backend goes on with the other tasks.
"""

from __future__ import annotations

import traceback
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
    index: int  # type: ignore[assignment]  # a field named like tuple.index, which it hides; read by name
    video: bool


WORKER_DIED = "WorkerDied"
"""``error_type`` of an episode whose worker process died (killed by a signal or for memory, a crash in C)."""


class EpisodeFailure(NamedTuple):
    """An episode that did not finish: its task, the exception's type name and message, the traceback."""

    task: EpisodeTask
    error_type: str
    error: str
    traceback: str

    @classmethod
    def from_exception(cls, task: EpisodeTask, exc: BaseException) -> EpisodeFailure:
        """The failure of ``task`` that raised ``exc`` (its traceback, a worker's remote one included)."""
        text = "".join(traceback.format_exception(exc))
        return cls(task, type(exc).__name__, one_line(str(exc)) or type(exc).__name__, text)


def one_line(text: str) -> str:
    """``text`` on one line: its non-empty lines stripped and joined with a space."""
    return " ".join(line.strip() for line in str(text).splitlines() if line.strip())


Failed = Callable[[EpisodeFailure], None]
"""Called with each episode that raised or whose worker died (the run goes on)."""


class RunTasks(Protocol):
    """The interface of a backend: fly ``tasks`` of the experiment ``config`` into ``run_dir``.

    Args:
        config: the resolved experiment as a dict (``Resolved.to_dict()``).
        tasks: the episodes to fly.
        run_dir: the run directory: each episode's trajectory (and video) is written there before
            ``finished`` is called with its metrics.
        finished: called once per finished episode.
        workers: episodes flown at once (the local backend: processes; 1 flies them in this process).
        failed: called once per episode that raised an ``Exception`` or whose worker died; the other
            episodes go on (a dead worker is replaced).

    On Ctrl-C or SIGTERM (an exception from ``finished`` or ``failed`` too) the episodes still running are
    stopped and the exception propagates; what was handed to ``finished`` and ``failed`` stays.
    """

    def __call__(
        self,
        config: dict[str, Any],
        tasks: Sequence[EpisodeTask],
        run_dir: Path,
        finished: Finished,
        workers: int,
        failed: Failed,
    ) -> None: ...


def fly_episode(config: dict[str, Any], task: EpisodeTask, out_dir: str | Path) -> dict[str, Any]:
    """Fly one episode; save its trajectory (and video) under ``out_dir``; return its metrics.

    A top-level function of plain arguments, so that a spawned pool worker or a Ray task can run it. Each
    file appears whole or not at all (written beside its place, then renamed): a worker killed mid-write
    leaves no torn trajectory.
    """
    from marl_land.runner.episode import run_episode
    from marl_land.runner.experiment import Resolved

    resolved = Resolved.from_dict(config)
    variant = next(v for v in resolved.variants if v.name == task.variant)
    result = run_episode(resolved, variant, task.index, record_video=task.video)
    out = Path(out_dir)
    traj = trajectory_path(out, variant.name, task.index)
    traj.parent.mkdir(parents=True, exist_ok=True)
    part = traj.with_name(traj.name + ".part")
    with open(part, "wb") as f:
        np.savez_compressed(f, **result["trajectory"])
    part.replace(traj)
    if task.video and result["frames"]:
        import imageio.v2 as imageio

        video = video_path(out, variant.name, task.index)
        video.parent.mkdir(exist_ok=True)
        part = video.with_name(f"{video.stem}.part{video.suffix}")  # the suffix names the format
        fps = resolved.spec.video_fps
        with imageio.get_writer(part, fps=fps, macro_block_size=2) as writer:
            for frame in result["frames"]:
                writer.append_data(frame)
        part.replace(video)
    return result["metrics"]
