"""Re-run one recorded episode from its run directory: same configuration, same seed, video and plots.

A failing CI episode becomes something a person can watch: ``marl-land replay RUN_DIR --episode K`` reads
``RUN_DIR/config.yaml`` (the fully resolved experiment) and flies episode ``K`` again, writing its
trajectory, plots and MP4 to ``RUN_DIR/replay/<variant>__<K>/`` and comparing its metrics with the line
recorded in ``episodes.jsonl``. An episode recorded as failed (``"failed": true``) is re-flown the same way:
if it raises again, its traceback goes to ``<output>/traceback.txt`` and the result says so (``failed``,
``error_type``, ``error``); it matches the record when it fails with the same exception type. The replay
records its own provenance (:mod:`marl_land.runner.provenance`) and says where it is not the recorded
episode's: a replay by other code is a new measurement, not the record's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from marl_land.runner import provenance
from marl_land.runner.episode_record import FailedEpisode
from marl_land.runner.experiment import Resolved
from marl_land.runner.report import write_report
from marl_land.runner.rundir import (
    CONFIG_FILE,
    MIXED_KEY,
    PROVENANCE_KEY,
    episode_stem,
    jsonable,
    read_config,
    read_episodes,
    write_atomic,
)
from marl_land.runner.task import EpisodeFailure, EpisodeTask, fly_episode

NONDETERMINISTIC = ("wall_time_s", PROVENANCE_KEY)
"""Fields of an episode line that legitimately differ between a run and its replay (the provenance digest
is compared on its own: ``same_provenance``)."""


def replay(
    run_dir: Path, episode: int, variant: str | None = None, out: Path | None = None
) -> dict[str, Any]:
    """Replay episode ``episode`` of ``variant`` (default: the run's first); returns
    ``{"variant", "episode", "seed", "output_dir", "recorded", "recorded_failed", "failed", "error_type",
    "error", "matches", "differences", "metrics", "provenance", "same_provenance",
    "provenance_differences"}`` (``metrics`` is ``None`` when the replay raised; ``same_provenance``: this
    process's provenance digest is the recorded line's, None where the line records none)."""
    stored = read_config(run_dir)
    if stored is None:
        raise ValueError(f"{run_dir}: not a run directory (no {CONFIG_FILE})")
    resolved = Resolved.from_dict(stored, str(run_dir / CONFIG_FILE))
    names = [v.name for v in resolved.variants]
    name = variant or names[0]
    if name not in names:
        matches = [v.name for v in resolved.variants if v.policy == name]
        if len(matches) != 1:
            raise ValueError(f"--variant: {name!r} is not in this run (variants: {', '.join(names)})")
        name = matches[0]
    if not 0 <= episode < resolved.spec.episodes:
        raise ValueError(f"--episode: {episode} is outside 0..{resolved.spec.episodes - 1}")
    target = out or run_dir / "replay" / episode_stem(name, episode)
    target.mkdir(parents=True, exist_ok=True)
    here = provenance.collect(resolved.world.renderer)
    task = EpisodeTask(name, episode, True)
    recorded = next((e for e in read_episodes(run_dir) if e.variant == name and e.episode == episode), None)
    failure: EpisodeFailure | None = None
    metrics: dict[str, Any] | None = None
    try:
        metrics = fly_episode(resolved.to_dict(), task, target)
    except Exception as exc:  # re-flying a failed episode: its failure is the result
        failure = EpisodeFailure.from_exception(task, exc)
        write_atomic(
            target / "traceback.txt", f"{failure.error_type}: {failure.error}\n\n{failure.traceback}"
        )
    else:
        write_report(resolved, target, [{**metrics, PROVENANCE_KEY: here["digest"]}], provenance=[here])
    diff: list[str] = []
    if isinstance(recorded, FailedEpisode):
        if failure is None or failure.error_type != recorded.error_type:
            diff = ["failed"] if failure is None else ["error_type"]
    elif recorded is not None:
        if failure is not None:
            diff = ["failed"]
        else:
            a = json.loads(json.dumps(jsonable(metrics), sort_keys=True))
            diff = [
                k
                for k in sorted(set(a) | set(recorded))
                if k not in NONDETERMINISTIC and a.get(k) != recorded.get(k)
            ]
    flown_with = None if recorded is None else recorded.provenance
    known = {r.get("digest"): r for r in [stored.get(PROVENANCE_KEY), *(stored.get(MIXED_KEY) or [])] if r}
    return {
        "provenance": here,
        "same_provenance": None if flown_with is None else flown_with == here["digest"],
        "provenance_differences": (
            []
            if flown_with in (None, here["digest"])
            else provenance.differences(known.get(flown_with), here)
        ),
        "variant": name,
        "episode": episode,
        "seed": resolved.spec.seed + episode,
        "output_dir": str(target),
        "recorded": recorded is not None,
        "recorded_failed": isinstance(recorded, FailedEpisode),
        "failed": failure is not None,
        "error_type": None if failure is None else failure.error_type,
        "error": None if failure is None else failure.error,
        "matches": recorded is not None and not diff,
        "differences": diff,
        "metrics": metrics,
    }
