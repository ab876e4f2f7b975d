"""The local backend of the runner: episodes in a process pool on this machine, or in this process.

``workers`` processes (:mod:`marl_land.runner.workers`: each single-threaded) fly one episode each at a time
and write its files straight into the run directory; with ``workers == 1`` the episodes are flown one after
the other in this process, with the caller's threads. The interface is
:class:`~marl_land.runner.task.RunTasks`.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_land.runner.task import EpisodeTask, Finished, fly_episode
from marl_land.runner.workers import pool_initializer


def run_tasks(
    config: dict[str, Any],
    tasks: Sequence[EpisodeTask],
    run_dir: Path,
    finished: Finished,
    workers: int,
) -> None:
    """Fly ``tasks`` in ``workers`` processes (1: in this process); see
    :class:`~marl_land.runner.task.RunTasks`."""
    if workers <= 1:
        for task in tasks:
            finished(fly_episode(config, task, str(run_dir)))
    else:
        _run_pool(config, tasks, run_dir, workers, finished)


def _run_pool(
    config: dict[str, Any],
    tasks: Sequence[EpisodeTask],
    run_dir: Path,
    workers: int,
    finished: Finished,
) -> None:
    pool = process_pool(workers)
    try:
        futures = [pool.submit(fly_episode, config, task, str(run_dir)) for task in tasks]
        for future in cf.as_completed(futures):
            finished(future.result())
    except BaseException:
        # Taken before shutdown, which drops the executor's table of processes (None afterwards).
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()  # running episodes stop now; their lines were never written
        raise
    pool.shutdown()


def process_pool(workers: int) -> cf.ProcessPoolExecutor:
    """The local backend's pool: ``workers`` processes, each single-threaded and deaf to Ctrl-C.

    spawn: a fresh interpreter per worker (no PyBullet client, GL context or torch thread pool inherited by
    fork), which imports only the light :mod:`marl_land.runner.workers` before its initializer runs, so the
    thread limits hold before numpy, torch or a GL context are loaded.
    """
    ctx = mp.get_context("spawn")
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=pool_initializer)
