"""The files of a run directory: their names, the slug of a variant, and ``episodes.jsonl``.

A run directory holds ``config.yaml`` (the fully resolved experiment), ``episodes.jsonl`` (one complete JSON
line per finished episode), ``trajectories/<variant>__<episode>.npz``, ``videos/<variant>__<episode>.mp4``,
``summary.md`` / ``summary.csv`` and ``plots/*.png`` (docs/architecture.md, "Run outputs"). Everything that
names one of these files or reads or appends ``episodes.jsonl`` is here; the runner, its backends, the
report and the replay import it, and it imports nothing of theirs.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

EPISODES_FILE = "episodes.jsonl"
CONFIG_FILE = "config.yaml"
TRAJECTORIES_DIR = "trajectories"
VIDEOS_DIR = "videos"


def slug(name: str) -> str:
    """A variant name as a file-name part: runs of anything but ``A-Za-z0-9_.=-`` become one ``_``."""
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", name).strip("_")


def episode_stem(variant: str, episode: int) -> str:
    """``<slug>__<episode, 4 digits>``: the stem of an episode's trajectory and video files."""
    return f"{slug(variant)}__{episode:04d}"


def trajectory_path(run_dir: Path, variant: str, episode: int) -> Path:
    """Where an episode's trajectory ``.npz`` lives in ``run_dir``."""
    return run_dir / TRAJECTORIES_DIR / f"{episode_stem(variant, episode)}.npz"


def video_path(run_dir: Path, variant: str, episode: int) -> Path:
    """Where an episode's ``.mp4`` lives in ``run_dir``."""
    return run_dir / VIDEOS_DIR / f"{episode_stem(variant, episode)}.mp4"


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON: numpy scalars as Python numbers, tuples as lists, NaN and inf as ``None``."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def read_episodes(run_dir: Path, repair: bool = False) -> list[dict[str, Any]]:
    """The finished episodes of a run. With ``repair``, a torn last line (no newline: the process died
    while writing it) is cut off the file so that appending continues cleanly.

    Raises:
        ValueError: a complete line that is not JSON (naming the file and line).
    """
    path = run_dir / EPISODES_FILE
    if not path.is_file():
        return []
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        if repair:
            with open(path, "r+b") as f:
                f.truncate(cut)
        data = data[:cut]
    out = []
    for number, line in enumerate(data.decode("utf-8").splitlines(), 1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: line {number}: not JSON ({exc.msg})") from None
    return out


def append_episode(run_dir: Path, record: dict[str, Any]) -> None:
    """Append one episode's line to ``episodes.jsonl`` with one ``write`` and an ``fsync``: readers (and a
    resumed run) never see half a line, and a finished line survives a crash."""
    line = (json.dumps(jsonable(record), sort_keys=True) + "\n").encode("utf-8")
    fd = os.open(run_dir / EPISODES_FILE, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)  # one write of a whole line: readers never see half of it
        os.fsync(fd)
    finally:
        os.close(fd)


def read_config(run_dir: Path) -> dict[str, Any] | None:
    """The resolved experiment stored in ``config.yaml`` (a plain dict), or ``None`` if there is none."""
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        return None
    return yaml.safe_load(path.read_text(encoding="utf-8"))


def write_config(run_dir: Path, config: dict[str, Any]) -> None:
    """Write ``config.yaml`` whole or not at all (a temporary file, then a rename)."""
    tmp = (run_dir / CONFIG_FILE).with_suffix(".tmp")
    tmp.write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    tmp.replace(run_dir / CONFIG_FILE)
