"""Run an experiment: every (variant, episode) once, in parallel, resumable, then the report.

Outputs in the run directory (:mod:`marl_land.runner.rundir`): ``config.yaml`` (the fully resolved
experiment), ``episodes.jsonl`` (one complete JSON line per finished episode, appended with one ``write`` +
``fsync``), ``trajectories/<variant>__<episode>.npz``, ``summary.md`` / ``summary.csv``, ``plots/*.png``,
``videos/*.mp4``.

Backends (one interface, :class:`marl_land.runner.task.RunTasks`): ``local``
(:mod:`marl_land.runner.local`) flies episodes in a process pool of ``workers`` processes (by default one
per core this process may use, at most one per episode to run; :mod:`marl_land.runner.workers`), or in this
process when that is 1; ``ray`` spreads them as Ray tasks over a cluster (:mod:`marl_land.runner.ray_backend`:
the driver writes every file, so the nodes need no shared filesystem). Both hand each finished episode to
the same code here, which appends its line. Worker processes (pool and Ray) run torch, BLAS and llvmpipe on
one thread each.

Interrupts: Ctrl-C or SIGTERM stops the pool (cancels the Ray tasks), keeps every finished line and exits;
``--resume RUN_DIR`` re-reads ``config.yaml``, drops a torn last line if the process died mid-write, and
runs only what is missing. Each episode depends only on its variant and seed, so results depend neither on
``--workers`` nor on the backend.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from marl_land.runner.experiment import Resolved, Variant
from marl_land.runner.report import write_report
from marl_land.runner.rundir import (
    CONFIG_FILE,
    EPISODES_FILE,
    append_episode,
    read_config,
    read_episodes,
    write_config,
)
from marl_land.runner.task import EpisodeTask, RunTasks
from marl_land.runner.workers import check_workers, usable_cores, worker_count

BACKENDS = ("local", "ray")


class _Stop(KeyboardInterrupt):
    """SIGTERM, raised in the main process to stop like Ctrl-C.

    A ``KeyboardInterrupt``: Ray's blocking calls turn only that, raised by a signal handler, into an
    interrupt (anything else becomes a ``SystemError``)."""


def run_experiment(
    resolved: Resolved | None,
    run_dir: Path,
    workers: int | None = None,
    resume: bool = False,
    progress: bool = True,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    backend: str = "local",
    address: str | None = None,
    extend_to: int | None = None,
) -> dict[str, Any]:
    """Run (or finish) an experiment in ``run_dir``; returns the summary (see :mod:`runner.report`).

    Args:
        resolved: the experiment with its world and agents (``None`` with ``resume``).
        run_dir: the run directory (created; must be empty of another run unless ``resume``).
        workers: ``local``: episodes flown at once, one process each (1 flies them in this process).
            ``ray``: the CPUs of the local Ray instance started for the run. ``None`` (both): the cores
            this process may use (its CPU affinity), at most the number of episodes still to run.
        resume: continue a run in ``run_dir`` (its ``config.yaml`` is used, not ``resolved``).
        progress: show a progress bar on a terminal (one line per episode otherwise).
        on_episode: called with each finished episode's metrics (after its line is written).
        backend: ``"local"`` or ``"ray"`` (one Ray task per episode, see :mod:`runner.ray_backend`).
        address: ``ray`` only: the cluster to use (``"auto"``, ``HOST:PORT``); ``None`` starts a local one.
            An already initialised Ray is used as it is.
        extend_to: ``resume`` only: raise the run's episodes per variant to this many (episode ``i`` keeps
            seed ``seed + i``, so the first ones are those already flown); ``config.yaml`` is updated.

    Raises:
        ValueError: a bad argument (``workers < 1`` included) or run directory, Ray missing or unreachable
            (before anything is written).
        KeyboardInterrupt: on Ctrl-C / SIGTERM, after the finished episodes are saved.
    """
    if workers is not None:
        check_workers(workers)  # a bad count fails before any file is read
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if address and backend != "ray":
        raise ValueError("--address: a Ray cluster's address, only with --backend ray")
    config_path = run_dir / CONFIG_FILE
    if resume:
        stored = read_config(run_dir)
        if stored is None:
            raise ValueError(f"{run_dir}: not a run directory (no {CONFIG_FILE}); nothing to resume")
        resolved = Resolved.from_dict(stored, str(config_path))
        if extend_to is not None:
            if extend_to < resolved.spec.episodes:
                raise ValueError(
                    f"--episodes {extend_to}: the run already has {resolved.spec.episodes} per variant; "
                    "a resumed run can only grow"
                )
            spec = resolved.spec.model_copy(update={"episodes": int(extend_to)})
            resolved = dataclasses.replace(resolved, spec=spec)
    elif extend_to is not None:
        raise ValueError("run_experiment: extend_to is for resuming a run")
    elif resolved is None:
        raise ValueError("run_experiment: an experiment is needed unless resuming")
    elif config_path.exists() or (run_dir / EPISODES_FILE).exists():
        raise ValueError(f"{run_dir}: already holds a run; use --resume {run_dir} or another --out")
    # Read only: nothing is written before the backend is up (a cluster that cannot be reached leaves the
    # run directory as it was).
    done = {(e["variant"], e["episode"]) for e in read_episodes(run_dir)}
    spec = resolved.spec
    # Episode-major: the variants advance together, so a run stopped part-way compares them on the same seeds.
    todo = [(v, i) for i in range(spec.episodes) for v in resolved.variants if (v.name, i) not in done]
    workers = worker_count(workers, len(todo))
    with contextlib.ExitStack() as stack:
        if backend == "ray":
            from marl_land.runner import ray_backend

            ray_backend.import_ray()
            if todo:
                stack.enter_context(ray_backend.session(address, workers))
                if progress:
                    print(ray_backend.describe(), file=sys.stderr, flush=True)
        elif progress and workers > 1 and todo:
            # Says what the default chose (or what was asked), as the Ray backend describes its cluster.
            cores = usable_cores()
            print(f"local: {workers} worker processes ({cores} usable cores)", file=sys.stderr, flush=True)
        _fly(resolved, run_dir, todo, workers, backend, progress, on_episode, resume and extend_to is None)
    return write_report(resolved, run_dir, read_episodes(run_dir))


def _fly(
    resolved: Resolved,
    run_dir: Path,
    todo: list[tuple[Variant, int]],
    workers: int,
    backend: str,
    progress: bool,
    on_episode: Callable[[dict[str, Any]], None] | None,
    keep_config: bool,
) -> None:
    """Write the config (a new or extended run), then fly ``todo``, appending each finished episode's line."""
    run_dir.mkdir(parents=True, exist_ok=True)
    if not keep_config:
        write_config(run_dir, resolved.to_dict())
    done = {(e["variant"], e["episode"]) for e in read_episodes(run_dir, repair=True)}
    spec = resolved.spec
    total = len(resolved.variants) * spec.episodes
    tty = progress and sys.stderr.isatty()
    bar = None

    def finished(metrics: dict[str, Any]) -> None:
        append_episode(run_dir, metrics)
        n = len(done) + 1
        done.add((metrics["variant"], metrics["episode"]))
        if progress and not tty:
            print(
                f"episode {n}/{total}: {metrics['variant']} #{metrics['episode']} seed {metrics['seed']}: "
                f"success={metrics['success']} contact={metrics['contact']} "
                f"decision_latency_s={metrics['decision_latency_s']} ({metrics['wall_time_s']} s)",
                file=sys.stderr,
                flush=True,
            )
        if on_episode is not None:
            on_episode(metrics)
        if bar is not None:
            bar.update()

    def stop(signum: int, frame: object) -> None:
        raise _Stop

    previous = signal.signal(signal.SIGTERM, stop) if _main_thread() else None
    if tty and todo:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=total - len(todo), unit="episode", desc=spec.name)
    try:
        tasks = [EpisodeTask(v.name, i, spec.video and i == 0) for v, i in todo]
        _backend(backend)(resolved.to_dict(), tasks, run_dir, finished, workers)
    except (KeyboardInterrupt, _Stop):
        raise KeyboardInterrupt(f"{len(done)}/{total} episodes saved in {run_dir}") from None
    finally:
        if bar is not None:
            bar.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _backend(name: str) -> RunTasks:
    """The ``run_tasks`` of backend ``name`` (one of :data:`BACKENDS`); Ray's is imported only when named."""
    if name == "ray":
        from marl_land.runner import ray_backend

        return ray_backend.run_tasks
    from marl_land.runner import local

    return local.run_tasks


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
