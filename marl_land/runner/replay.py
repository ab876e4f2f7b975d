"""Re-run one recorded episode from its run directory: same configuration, same seed, video and plots.

A failing CI episode becomes something a person can watch: ``marl-land replay RUN_DIR --episode K`` reads
``RUN_DIR/config.yaml`` (the fully resolved experiment) and flies episode ``K`` again, writing its
trajectory, plots and MP4 to ``RUN_DIR/replay/<variant>__<K>/`` and comparing its metrics with the line
recorded in ``episodes.jsonl``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from marl_land.runner.experiment import Resolved
from marl_land.runner.report import write_report
from marl_land.runner.rundir import CONFIG_FILE, episode_stem, jsonable, read_config, read_episodes
from marl_land.runner.task import EpisodeTask, fly_episode

NONDETERMINISTIC = ("wall_time_s",)
"""Metrics that legitimately differ between a run and its replay."""


def replay(
    run_dir: Path, episode: int, variant: str | None = None, out: Path | None = None
) -> dict[str, Any]:
    """Replay episode ``episode`` of ``variant`` (default: the run's first); returns
    ``{"metrics", "recorded", "matches", "output_dir", "differences"}``."""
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
    metrics = fly_episode(resolved.to_dict(), EpisodeTask(name, episode, True), target)
    write_report(resolved, target, [metrics])
    recorded = next(
        (e for e in read_episodes(run_dir) if e["variant"] == name and e["episode"] == episode), None
    )
    diff = []
    if recorded is not None:
        a = json.loads(json.dumps(jsonable(metrics), sort_keys=True))
        diff = [
            k
            for k in sorted(set(a) | set(recorded))
            if k not in NONDETERMINISTIC and a.get(k) != recorded.get(k)
        ]
    return {
        "variant": name,
        "episode": episode,
        "output_dir": str(target),
        "recorded": recorded is not None,
        "matches": recorded is not None and not diff,
        "differences": diff,
        "metrics": metrics,
    }
