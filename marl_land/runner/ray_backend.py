"""The Ray backend of the runner: every (variant, episode) as a Ray task over a cluster or a local instance.

Each task takes one CPU and flies its episode with :func:`~marl_land.runner.task.fly_episode` into a temporary
directory on its node, then returns the metrics together with the bytes of the files it wrote (the
trajectory ``.npz``, the video ``.mp4``). The driver writes those files into the run directory and then
appends the episode's line, as the pool path does, so results stream back one episode at a time and the
nodes need no shared filesystem. They do need marl_land installed (the same version): ``config.yaml``
embeds the world and the agents, but agent files name their weights relative to the installed ``agents/``.

A task that raises, or whose worker process or node dies, is a failed episode: it is handed to ``failed``
(the exception's type and message and the remote traceback; :data:`~marl_land.runner.task.WORKER_DIED` for a
dead worker) and the other tasks go on. Tasks are not retried (``max_retries=0``): an episode depends only
on its seed, so one that kills its worker would kill it again; ``--resume RUN_DIR --retry-failed`` flies the
failed ones again when that is wanted.

Ray is optional (``pip install -e ".[ray]"``) and imported only here, only when this backend is used.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import socket
import tempfile
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from marl_land.runner.task import (
    WORKER_DIED,
    EpisodeFailure,
    EpisodeTask,
    Failed,
    Finished,
    fly_episode,
    one_line,
)
from marl_land.runner.workers import THREAD_ENV

INSTALL_HINT = 'pip install -e ".[ray]" (or pip install "marl_land[ray]")'
CONNECT_TIMEOUT_S = 10.0
"""How long to wait for a TCP answer from ``--address`` before giving up (``ray.init`` would retry for
minutes)."""
POLL_S = 0.5
"""``ray.wait`` timeout: the driver returns to Python this often, so Ctrl-C and SIGTERM act promptly."""


def import_ray() -> ModuleType:
    """``ray``, or a one-line ``ValueError`` (exit 2 on the command line) that says how to install it."""
    try:
        import ray
    except ImportError:
        raise ValueError(f"--backend ray needs Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


def _check_reachable(address: str) -> None:
    """Fail fast on a ``HOST:PORT`` (or ``ray://HOST:PORT``) nobody answers at; other forms go to Ray."""
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto", "local" or malformed: ray.init resolves or rejects it at once
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(
            f"--address {address}: no Ray head node answers there ({reason}); "
            "start one with `ray start --head` or check the address"
        ) from None


@contextlib.contextmanager
def session(address: str | None = None, num_cpus: int | None = None) -> Iterator[ModuleType]:
    """Ray, connected for the duration of a run.

    Args:
        address: a running cluster (``"auto"``, the head's ``HOST:PORT``, ``ray://HOST:PORT``); ``None``
            starts a local instance for the run (``RAY_ADDRESS`` is not consulted: pass ``--address auto``).
        num_cpus: CPUs of that local instance (``None``: all cores); a cluster has its own.

    An already initialised Ray (a script's or a test's) is used as it is, and left running.

    Raises:
        ValueError: Ray is not installed, or the cluster cannot be reached (one line).
    """
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    if address:
        _check_reachable(address)
    # ray.init installs a SIGTERM handler that exits the process; the runner installs its own while it
    # flies and the caller's comes back after shutdown.
    sigterm = signal.getsignal(signal.SIGTERM)
    # Workers' output (pybullet's banner in each) stays in Ray's logs, out of the run's one line an episode.
    options: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": logging.WARNING,
    }
    try:
        if address:
            ray.init(address=address, **options)
        else:
            ray.init(address="local", num_cpus=num_cpus, **options)
    except Exception as exc:
        lines = str(exc).strip().splitlines()
        what = (
            f"--address {address}: cannot connect to Ray" if address else "cannot start a local Ray instance"
        )
        raise ValueError(f"{what} ({lines[0] if lines else type(exc).__name__})") from None
    try:
        yield ray
    finally:
        ray.shutdown()
        if sigterm is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, sigterm)


def describe() -> str:
    """One line on the connected cluster, for the run's log."""
    import ray

    cpus = ray.cluster_resources().get("CPU", 0)
    nodes = sum(1 for n in ray.nodes() if n.get("Alive"))
    return f"ray: {nodes} node(s), {cpus:g} CPU(s)"


def _episode(config: dict[str, Any], variant: str, index: int, video: bool) -> tuple[dict, dict[str, bytes]]:
    """Ray task: one episode via ``fly_episode`` into a scratch directory; its metrics and files' bytes."""
    with tempfile.TemporaryDirectory(prefix="marl_land-episode-") as tmp:
        metrics = fly_episode(config, EpisodeTask(variant, index, video), tmp)
        root = Path(tmp)
        files = {
            p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
        }
    return metrics, files


def _write(run_dir: Path, relative: str, data: bytes) -> None:
    path = (run_dir / relative).resolve()
    if not path.is_relative_to(run_dir.resolve()):
        raise ValueError(f"ray task returned a file outside the run directory: {relative!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)  # a file appears whole or not at all, like the episode's line


def _failure(task: EpisodeTask, exc: BaseException) -> EpisodeFailure:
    """The failed episode of a task whose ``ray.get`` raised ``exc``.

    ``RayTaskError``: the episode raised; its ``cause`` is the original exception (the type and message
    recorded) and its text holds the remote traceback. Anything else (``WorkerCrashedError``,
    ``NodeDiedError``, ``ObjectLostError``, ...): the worker or its node died.
    """
    import ray.exceptions

    if isinstance(exc, ray.exceptions.RayTaskError):
        cause = getattr(exc, "cause", None)
        kind = type(cause).__name__ if isinstance(cause, BaseException) else exc.__class__.__name__
        message = one_line(str(cause)) if isinstance(cause, BaseException) else ""
        return EpisodeFailure(task, kind, message or kind, str(exc))
    lines = [ln for ln in str(exc).strip().splitlines() if ln.strip()]
    why = f"the Ray worker flying this episode died ({type(exc).__name__}: {lines[0] if lines else ''})"
    return EpisodeFailure(task, WORKER_DIED, why, f"{why}\n{exc}\n")


def run_tasks(
    config: dict[str, Any],
    tasks: Sequence[EpisodeTask],
    run_dir: Path,
    finished: Finished,
    workers: int,
    failed: Failed,
) -> None:
    """Fly ``tasks`` as Ray tasks in the connected session (:class:`~marl_land.runner.task.RunTasks`).

    Each finished episode's files are written and ``finished`` is called as it arrives (any order); a task
    that raised or died goes to ``failed`` and the others go on. On Ctrl-C or SIGTERM the outstanding tasks
    are cancelled and the interrupt propagates; what was already handed to ``finished`` and ``failed``
    stays. ``workers`` is not read here: it sized the local Ray instance of the :func:`session` (a cluster
    has its own CPUs), and each task takes one CPU.
    """
    if not tasks:
        return  # nothing to fly: no session was opened (and ray.put would start one)
    import ray

    # Each task has one CPU: the pool's THREAD_ENV (torch, BLAS, llvmpipe on one thread), set by Ray when it
    # starts the worker process, before the worker imports anything.
    remote = ray.remote(_episode).options(num_cpus=1, max_retries=0, runtime_env={"env_vars": THREAD_ENV})
    config_ref = ray.put(config)  # once in the object store, not once per task
    of = {remote.remote(config_ref, *task): task for task in tasks}
    pending = list(of)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=POLL_S)
            for ref in ready:
                try:
                    metrics, files = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    failed(_failure(of[ref], exc))
                    continue
                for relative, data in files.items():
                    _write(run_dir, relative, data)
                finished(metrics)
    except BaseException:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)  # force: free the CPUs now, not at the episode's end
        raise
