"""How many episodes fly at once, and how every worker process is set up (process pool and Ray tasks).

The default is the number of cores this process may run on (its CPU affinity: ``taskset``, a container's
cpuset, a batch scheduler's allocation), at most the number of episodes to run. Each worker then runs its
libraries single-threaded (:data:`THREAD_ENV`): K workers times N threads each on K cores would only make
them fight for the cores. The episode itself is single-threaded anyway: one physics client, one policy.

This module imports nothing heavy: a spawned pool worker imports it to run :func:`pool_initializer` before
the first task is unpickled, i.e. before numpy, torch, pybullet or a GL context are loaded in the worker.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
from typing import IO

THREAD_ENV: dict[str, str] = {
    "OMP_NUM_THREADS": "1",  # OpenMP: torch's intra-op pool (read when torch is imported), libgomp users
    "MKL_NUM_THREADS": "1",  # MKL's BLAS (torch on x86)
    "OPENBLAS_NUM_THREADS": "1",  # numpy's BLAS (read when numpy is imported)
    # Mesa llvmpipe: rasterise in the drawing thread, no rasterizer thread (read when a software GL context
    # is made). With one, Mesa frees a frame's fence while that thread still writes to it: the heap
    # corruption that killed workers (marl_land.sim.gl; the renderer sets it in every process anyway).
    "LP_NUM_THREADS": "0",
    "OPENCV_FOR_THREADS_NUM": "1",  # OpenCV's parallel_for pool (colour conversions; read when cv2 loads)
}
"""Environment of every worker process: one thread each for OpenMP, BLAS and OpenCV, none of llvmpipe's own.
It overrides the caller's values: those are meant for one process, not for one per core."""


def usable_cores() -> int:
    """Cores this process may run on: its CPU affinity where the OS reports it, else all cores; >= 1."""
    if hasattr(os, "sched_getaffinity"):  # Linux; not macOS or Windows
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)  # cpu_count() is None when it cannot be determined


def check_workers(workers: int) -> int:
    """``workers`` if it is a usable number of worker processes (>= 1).

    Raises:
        ValueError: ``workers < 1`` (one line naming ``--workers``: exit code 2 on the command line).
    """
    if workers < 1:
        raise ValueError(f"--workers: expected a positive integer, got {workers}")
    return workers


def worker_count(workers: int | None, tasks: int) -> int:
    """Episodes to fly at once: ``workers`` as given, or by default :func:`usable_cores` capped by ``tasks``.

    Args:
        workers: requested worker processes (``None``: the default).
        tasks: episodes still to fly (a process per episode beyond that would only start and exit).

    Returns:
        The number of workers, >= 1 (1: the local backend flies the episodes in this process).

    Raises:
        ValueError: ``workers < 1``.
    """
    if workers is not None:
        return check_workers(workers)
    return max(1, min(usable_cores(), tasks))


def limit_threads() -> None:
    """Make this (worker) process single-threaded: :data:`THREAD_ENV`, and torch's pool if torch is loaded.

    The variables act on libraries loaded after this call; torch, if already imported, is told directly.
    Meant for worker processes only: the in-process path (``--workers 1``) leaves the caller's threads alone.
    """
    os.environ.update(THREAD_ENV)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


_crash_file: IO[str] | None = None
"""Where :mod:`faulthandler` writes this worker's Python stacks if it crashes (kept open for it)."""


def pool_initializer(crash_path: str | None = None) -> None:
    """Initializer of the local process pool's workers: single-threaded, and Ctrl-C left to the parent.

    The parent stops the pool on Ctrl-C and keeps what finished; a worker dying on the same SIGINT would
    break the pool first.

    Args:
        crash_path: a file for :mod:`faulthandler`: on a fatal signal in C code (SIGSEGV, SIGFPE, SIGABRT,
            SIGBUS, SIGILL) it writes every thread's Python stack there before the process dies, so the
            parent can tell which call crashed (a segfault leaves no Python traceback otherwise).
    """
    global _crash_file
    limit_threads()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if crash_path:
        _crash_file = open(crash_path, "w", encoding="utf-8")  # noqa: SIM115 (open for the process's life)
        faulthandler.enable(file=_crash_file, all_threads=True)
