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

Failures are results: an episode that raises, or whose worker process (Ray task) dies, becomes a line
marked ``"failed": true`` (variant, policy, cell, episode, seed, ``error_type``, ``error``, ``traceback``:
``failures/<variant>__<episode>.txt``, which holds the traceback) and the run goes on. The report counts
them per variant (``failed_episodes``) and leaves them out of every rate and mean; a resumed run keeps them
as they are, ``retry_failed`` (``--resume RUN_DIR --retry-failed``) flies only them again.

Nothing is half-written: the experiment's policies, calibrations, detector weights and models are checked
(:mod:`marl_land.runner.preflight`) before the run directory is made, and the directory is locked
(``run.lock``, :func:`marl_land.runner.rundir.lock`) while the run writes it, so a second run or
``--resume`` of it is refused.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from marl_land.runner import provenance
from marl_land.runner.episode_record import Episode
from marl_land.runner.experiment import Resolved, Variant
from marl_land.runner.report import write_report
from marl_land.runner.rundir import (
    CONFIG_FILE,
    EPISODES_FILE,
    FAILURES_DIR,
    MIXED_KEY,
    PROVENANCE_KEY,
    append_episode,
    failure_path,
    lock,
    read_config,
    read_episodes,
    rewrite_episodes,
    write_atomic,
    write_config,
)
from marl_land.runner.task import EpisodeFailure, EpisodeTask, RunTasks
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
    retry_failed: bool = False,
    command: str = "run",
    allow_mixed: bool = False,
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
        on_episode: called with each finished episode's line (metrics, or a failed episode's record) after
            it is written.
        backend: ``"local"`` or ``"ray"`` (one Ray task per episode, see :mod:`runner.ray_backend`).
        address: ``ray`` only: the cluster to use (``"auto"``, ``HOST:PORT``); ``None`` starts a local one.
            An already initialised Ray is used as it is.
        extend_to: ``resume`` only: raise the run's episodes per variant to this many (episode ``i`` keeps
            seed ``seed + i``, so the first ones are those already flown); ``config.yaml`` is updated.
        retry_failed: ``resume`` only: fly the episodes recorded as failed again (their lines and
            tracebacks are replaced by the new outcome).
        command: the ``marl-land`` sub-command that resumes this run (``run``, or ``compare``, which also
            writes the comparison), named in ``summary.md``'s hint for failed episodes.
        allow_mixed: ``resume`` only: resume even where this process's provenance (code, renderer,
            libraries: :mod:`marl_land.runner.provenance`) differs from the run's; the new record is added
            to ``config.yaml``'s ``mixed_provenance`` and the report says which episodes came from which.

    Raises:
        ValueError: a bad argument (``workers < 1`` included) or run directory, an agent file, calibration,
            weights or model that does not load, a run directory locked by a live run, Ray missing or
            unreachable, a resume with other code than the run's without ``allow_mixed`` (all before
            anything is written).
        KeyboardInterrupt: on Ctrl-C / SIGTERM, after the finished episodes are saved.
    """
    if workers is not None:
        check_workers(workers)  # a bad count fails before any file is read
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if address and backend != "ray":
        raise ValueError("--address: a Ray cluster's address, only with --backend ray")
    config_path = run_dir / CONFIG_FILE
    config: dict[str, Any] | None = None  # what config.yaml must hold before flying (None: keep it)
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
            config = {**stored, **resolved.to_dict()}  # the provenance records stay
        here = provenance.collect(resolved.world.renderer)
        config = _resume_provenance(run_dir, config or stored, here, allow_mixed, config is not None)
    elif extend_to is not None:
        raise ValueError("run_experiment: extend_to is for resuming a run")
    elif retry_failed:
        raise ValueError("--retry-failed: only with --resume RUN_DIR (it flies a run's failed episodes)")
    elif allow_mixed:
        raise ValueError("--allow-mixed: only with --resume RUN_DIR (a new run has one provenance)")
    elif resolved is None:
        raise ValueError("run_experiment: an experiment is needed unless resuming")
    else:
        _check_new(run_dir)
        here = provenance.collect(resolved.world.renderer)
        config = {**resolved.to_dict(), PROVENANCE_KEY: here}
    from marl_land.runner import preflight

    preflight.check(resolved)  # agents, calibrations, weights: before the run directory is made
    # Read only: nothing is written before the backend is up (a cluster that cannot be reached leaves the
    # run directory as it was).
    todo = _todo(resolved, read_episodes(run_dir), retry_failed)
    workers = worker_count(workers, len(todo))
    if backend == "ray":
        from marl_land.runner import ray_backend

        ray_backend.import_ray()
    created = not run_dir.exists()
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        return _locked(resolved, run_dir, workers, resume, progress, on_episode, backend, address, config,
                       retry_failed, command, here["digest"])  # fmt: skip
    except BaseException:
        if created and not any(run_dir.iterdir()):
            run_dir.rmdir()  # failed before writing anything (Ray unreachable): leave no empty directory
        raise


def _locked(
    resolved: Resolved,
    run_dir: Path,
    workers: int,
    resume: bool,
    progress: bool,
    on_episode: Callable[[dict[str, Any]], None] | None,
    backend: str,
    address: str | None,
    config: dict[str, Any] | None,
    retry_failed: bool,
    command: str,
    digest: str,
) -> dict[str, Any]:
    """The run itself, with ``run_dir`` locked: the backend, the episodes, the report. ``config``: what
    ``config.yaml`` must hold before the episodes fly (None: it stays as it is); ``digest``: this process's
    provenance digest, recorded in every line it appends."""
    with contextlib.ExitStack() as stack:
        stack.enter_context(lock(run_dir))
        if not resume:
            _check_new(run_dir)  # another run may have started here since the first look
        # Under the lock: what another run finished meanwhile is not flown again.
        todo = _todo(resolved, read_episodes(run_dir), retry_failed)
        if backend == "ray":
            from marl_land.runner import ray_backend

            if todo:
                stack.enter_context(ray_backend.session(address, workers))
                if progress:
                    print(ray_backend.describe(), file=sys.stderr, flush=True)
        elif progress and workers > 1 and todo:
            # Says what the default chose (or what was asked), as the Ray backend describes its cluster.
            cores = usable_cores()
            print(f"local: {workers} worker processes ({cores} usable cores)", file=sys.stderr, flush=True)
        _fly(resolved, run_dir, todo, workers, backend, progress, on_episode, config, retry_failed, digest)
        return write_report(
            resolved, run_dir, read_episodes(run_dir), command=command, provenance=provenance_records(run_dir)
        )


def _resume_provenance(
    run_dir: Path, config: dict[str, Any], here: dict[str, Any], allow_mixed: bool, rewrite: bool
) -> dict[str, Any] | None:
    """The config a resume writes (None: leave ``config.yaml`` as it is), after checking that this
    process's provenance ``here`` is the run's (or ``allow_mixed``: then it joins ``mixed_provenance``).

    Raises:
        ValueError: the code, renderer or libraries differ and ``allow_mixed`` is not set (one line).
    """
    known = [config.get(PROVENANCE_KEY), *(config.get(MIXED_KEY) or [])]
    if any(rec and rec.get("digest") == here["digest"] for rec in known):
        return config if rewrite else None
    what = provenance.differences(config.get(PROVENANCE_KEY), here)
    if not allow_mixed:
        raise ValueError(
            f"{run_dir}: flown with other code than this: {'; '.join(what) or 'another provenance'}; "
            "resuming would mix them in one record (--allow-mixed resumes anyway, each episode line "
            "saying which it was flown with)"
        )
    # Told to mix: still say so, in one line, before any episode is flown.
    print(
        f"marl-land: note: {run_dir}: resuming with other code than the run's "
        f"({'; '.join(what) or 'another provenance'}); each new episode line records this provenance",
        file=sys.stderr,
    )
    return {**config, MIXED_KEY: [*(config.get(MIXED_KEY) or []), here]}


def provenance_records(run_dir: Path) -> list[dict[str, Any]]:
    """The provenance records of a run (``config.yaml``'s ``provenance``, then ``mixed_provenance``)."""
    stored = read_config(run_dir) or {}
    return [r for r in [stored.get(PROVENANCE_KEY), *(stored.get(MIXED_KEY) or [])] if r]


def _check_new(run_dir: Path) -> None:
    """A new run's directory must not hold another run."""
    if (run_dir / CONFIG_FILE).exists() or (run_dir / EPISODES_FILE).exists():
        raise ValueError(f"{run_dir}: already holds a run; use --resume {run_dir} or another --out")


def _todo(resolved: Resolved, episodes: list[Episode], retry_failed: bool) -> list[tuple[Variant, int]]:
    """The ``(variant, episode)`` pairs to fly: those without a line (and the failed ones to retry)."""
    done = {(e.variant, e.episode) for e in episodes if not (retry_failed and e.failed)}
    # Episode-major: the variants advance together, so a run stopped part-way compares them on the same seeds.
    spec = resolved.spec
    return [(v, i) for i in range(spec.episodes) for v in resolved.variants if (v.name, i) not in done]


def failure_record(resolved: Resolved, failure: EpisodeFailure) -> dict[str, Any]:
    """The line of a failed episode (without writing anything): what failed, where its traceback goes."""
    task = failure.task
    variant = next(v for v in resolved.variants if v.name == task.variant)
    return {
        "variant": variant.name,
        "policy": variant.policy,
        "cell": variant.cell,
        "episode": task.index,
        "seed": resolved.spec.seed + task.index,
        "failed": True,
        "error_type": failure.error_type,
        "error": failure.error,
        "traceback": f"{FAILURES_DIR}/{failure_path(Path(), variant.name, task.index).name}",
    }


def _fly(
    resolved: Resolved,
    run_dir: Path,
    todo: list[tuple[Variant, int]],
    workers: int,
    backend: str,
    progress: bool,
    on_episode: Callable[[dict[str, Any]], None] | None,
    config: dict[str, Any] | None,
    retry_failed: bool = False,
    digest: str | None = None,
) -> None:
    """Write the config (a new or extended run, a mixed resume), then fly ``todo``, appending each episode's
    line (finished or failed, with the provenance ``digest`` it was flown with)."""
    if config is not None:
        write_config(run_dir, config)
    episodes = read_episodes(run_dir, repair=True)
    if retry_failed:
        retry = {(v.name, i) for v, i in todo}
        dropped = [e for e in episodes if (e.variant, e.episode) in retry]
        if dropped:
            # Flown again: their failed lines and tracebacks go now (a missing episode is what --resume
            # finishes, should this run be interrupted in turn).
            episodes = [e for e in episodes if (e.variant, e.episode) not in retry]
            rewrite_episodes(run_dir, episodes)
            for e in dropped:
                failure_path(run_dir, e.variant, e.episode).unlink(missing_ok=True)
    done = {(e.variant, e.episode) for e in episodes}
    spec = resolved.spec
    total = len(resolved.variants) * spec.episodes
    tty = progress and sys.stderr.isatty()
    bar = None

    def record(line: dict[str, Any], outcome: str, bar_note: str | None = None) -> None:
        """Append one episode's line, count it, and say ``outcome`` (a line per episode without a tty;
        with the progress bar, only ``bar_note``)."""
        if digest is not None:
            line = {**line, PROVENANCE_KEY: digest}
        append_episode(run_dir, line)
        n = len(done) + 1
        done.add((line["variant"], line["episode"]))
        if progress and not tty:
            print(
                f"episode {n}/{total}: {line['variant']} #{line['episode']} seed {line['seed']}: {outcome}",
                file=sys.stderr,
                flush=True,
            )
        elif bar is not None and bar_note is not None:
            bar.write(bar_note)
        if on_episode is not None:
            on_episode(line)
        if bar is not None:
            bar.update()

    def finished(metrics: dict[str, Any]) -> None:
        record(
            metrics,
            f"success={metrics['success']} contact={metrics['contact']} "
            f"decision_latency_s={metrics['decision_latency_s']} ({metrics['wall_time_s']} s)",
        )

    def failed(failure: EpisodeFailure) -> None:
        line = failure_record(resolved, failure)
        path = run_dir / line["traceback"]
        head = f"{line['variant']} episode {line['episode']} (seed {line['seed']})"
        write_atomic(path, f"{head}: {failure.error_type}: {failure.error}\n\n{failure.traceback}")
        what = f"{failure.error_type}: {failure.error} (traceback: {path})"
        record(line, f"FAILED {what}", bar_note=f"FAILED {head}: {what}")

    def stop(signum: int, frame: object) -> None:
        raise _Stop

    previous = signal.signal(signal.SIGTERM, stop) if _main_thread() else None
    if tty and todo:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=total - len(todo), unit="episode", desc=spec.name)
    try:
        tasks = [EpisodeTask(v.name, i, spec.video and i == 0) for v, i in todo]
        _backend(backend)(resolved.to_dict(), tasks, run_dir, finished, workers, failed)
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
