"""The local backend of the runner: episodes in worker processes on this machine, or in this process.

``workers`` processes (:mod:`marl_land.runner.workers`: each single-threaded) fly one episode each at a time
and write its files straight into the run directory; with ``workers == 1`` the episodes are flown one after
the other in this process, with the caller's threads. The interface is
:class:`~marl_land.runner.task.RunTasks`.

Failures are results: an episode that raises is handed to ``failed`` with its (remote) traceback and its
worker flies the next one. Each worker is a pool of one process (a *slot*), so when a worker dies (SIGKILL,
the OOM killer, a segfault in C code) the episode it was flying is known exactly: that one is handed to
``failed`` as :data:`~marl_land.runner.task.WORKER_DIED` (with the signal or exit code, and the Python
stacks :mod:`faulthandler` wrote when it was a crash in C), the slot gets a fresh process, and the episodes
in the other slots run on untouched.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import os
import signal
import tempfile
import time
from collections import deque
from collections.abc import Sequence
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from marl_land.runner.task import WORKER_DIED, EpisodeFailure, EpisodeTask, Failed, Finished, fly_episode
from marl_land.runner.workers import pool_initializer

EXIT_WAIT_S = 5.0
"""How long to wait for a dead worker's exit code (it is already gone; this only reaps it)."""


def run_tasks(
    config: dict[str, Any],
    tasks: Sequence[EpisodeTask],
    run_dir: Path,
    finished: Finished,
    workers: int,
    failed: Failed,
) -> None:
    """Fly ``tasks`` in ``workers`` processes (1: in this process); see
    :class:`~marl_land.runner.task.RunTasks`."""
    if workers <= 1:
        for task in tasks:
            try:
                metrics = fly_episode(config, task, str(run_dir))
            except Exception as exc:  # a failed episode is a result; Ctrl-C and SIGTERM are not Exceptions
                failed(EpisodeFailure.from_exception(task, exc))
            else:
                finished(metrics)
    else:
        _run_pool(config, tasks, run_dir, workers, finished, failed)


class _Slot:
    """One worker process (a pool of one), the episode it flies, and the file its crash stacks go to."""

    def __init__(self) -> None:
        self.crash_path = _crash_path()
        self.pool = process_pool(1, self.crash_path)
        self.task: EpisodeTask | None = None
        self.process: mp.process.BaseProcess | None = None

    def crash_stacks(self) -> str:
        """What :mod:`faulthandler` wrote in the worker when it crashed ('' if nothing: a SIGKILL)."""
        try:
            with open(self.crash_path, encoding="utf-8", errors="replace") as f:
                return f.read().strip()
        except OSError:
            return ""

    def submit(self, config: dict[str, Any], task: EpisodeTask, run_dir: Path) -> cf.Future:
        future = self.pool.submit(fly_episode, config, task, str(run_dir))
        self.task = task
        # The pool starts its process on the first submit; kept to read its exit code if it dies.
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        self.process = procs[0] if procs else self.process
        return future

    def death(self) -> str:
        """Why the worker died, from its exit code (a signal's name where it was killed by one)."""
        proc = self.process
        code = None
        if proc is not None:
            # The pool's management thread reaps its dead workers too: when its waitpid wins, ours fails with
            # ECHILD and exitcode reads None until that thread has stored the code, so poll for it a while.
            deadline = time.monotonic() + EXIT_WAIT_S
            proc.join(EXIT_WAIT_S)
            while proc.exitcode is None and time.monotonic() < deadline:
                time.sleep(0.01)
                proc.join(0.01)
            code = proc.exitcode
        if code is None:
            return "the worker process flying this episode died"
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            return f"the worker process flying this episode was killed by {name}"
        return f"the worker process flying this episode exited with code {code}"

    def replace(self) -> None:
        """A fresh process after this one died (the broken pool cannot take more work)."""
        self.pool.shutdown(wait=False, cancel_futures=True)
        _remove(self.crash_path)
        self.crash_path = _crash_path()
        self.pool = process_pool(1, self.crash_path)
        self.process = None

    def stop(self) -> None:
        """Stop now: the running episode's line is never written."""
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.terminate()
        _remove(self.crash_path)

    def close(self) -> None:
        """Wait for the worker to finish and exit, and remove its crash file."""
        self.pool.shutdown()
        _remove(self.crash_path)


def _crash_path() -> str:
    """A new, empty file in the temporary directory for one worker process's crash stacks."""
    fd, path = tempfile.mkstemp(prefix="marl_land-worker-", suffix=".txt")
    os.close(fd)
    return path


def _remove(path: str) -> None:
    with contextlib.suppress(OSError):
        os.remove(path)


def _run_pool(
    config: dict[str, Any],
    tasks: Sequence[EpisodeTask],
    run_dir: Path,
    workers: int,
    finished: Finished,
    failed: Failed,
) -> None:
    queue = deque(tasks)
    slots = [_Slot() for _ in range(min(workers, len(queue)))]
    running: dict[cf.Future, _Slot] = {}
    try:
        for slot in slots:
            if queue:
                running[slot.submit(config, queue.popleft(), run_dir)] = slot
        while running:
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for future in done:
                slot = running.pop(future)
                task = slot.task
                assert task is not None
                try:
                    metrics = future.result()
                except BrokenProcessPool as exc:
                    why = slot.death()
                    text = f"{why}\n{type(exc).__name__}: {exc}\n"
                    stacks = slot.crash_stacks()
                    if stacks:
                        text += f"\nThe worker's Python stacks when it crashed (faulthandler):\n{stacks}\n"
                    slot.replace()
                    failed(EpisodeFailure(task, WORKER_DIED, why, text))
                except Exception as exc:
                    failed(EpisodeFailure.from_exception(task, exc))
                else:
                    finished(metrics)
                if queue:
                    running[slot.submit(config, queue.popleft(), run_dir)] = slot
    except BaseException:
        for slot in slots:
            slot.stop()  # running episodes stop now; their lines were never written
        raise
    for slot in slots:
        slot.close()


def process_pool(workers: int, crash_path: str | None = None) -> cf.ProcessPoolExecutor:
    """A pool of ``workers`` processes, each single-threaded and deaf to Ctrl-C (the backend uses pools of
    one, a slot each).

    spawn: a fresh interpreter per worker (no PyBullet client, GL context or torch thread pool inherited by
    fork), which imports only the light :mod:`marl_land.runner.workers` before its initializer runs, so the
    thread limits hold before numpy, torch or a GL context are loaded. ``crash_path``: where each worker's
    :mod:`faulthandler` writes its Python stacks if it crashes (see
    :func:`~marl_land.runner.workers.pool_initializer`; meant for a pool of one).
    """
    ctx = mp.get_context("spawn")
    return cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=pool_initializer, initargs=(crash_path,)
    )
