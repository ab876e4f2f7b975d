"""The files of a run directory: their names, the slug of a variant, and ``episodes.jsonl``.

A run directory holds ``config.yaml`` (the fully resolved experiment and, under ``provenance``, what flew it:
:mod:`marl_land.runner.provenance`), ``episodes.jsonl`` (one complete JSON line per finished episode, each
with the ``provenance`` digest it was flown with), ``trajectories/<variant>__<episode>.npz``,
``videos/<variant>__<episode>.mp4``, ``summary.md`` / ``summary.csv``, ``plots/*.png``,
``failures/<variant>__<episode>.txt`` (the traceback of an episode that failed: its line in ``episodes.jsonl``
says ``"failed": true``) and ``run.lock`` while a run writes the directory (docs/architecture.md, "Run
outputs"). Everything that names one of these files or reads or appends ``episodes.jsonl`` is here; the
runner, its backends, the report and the replay import it, and it imports nothing of theirs but the type
of a line (:mod:`marl_land.runner.episode_record`): :func:`read_episodes` returns each line as an
:class:`~marl_land.runner.episode_record.EpisodeRecord`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import socket
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from marl_land.runner.episode_record import Episode, parse_episode
from marl_land.runner.episode_record import is_failed as is_failed  # re-exported: its readers import it here
from marl_land.yaml_io import load_yaml

EPISODES_FILE = "episodes.jsonl"
CONFIG_FILE = "config.yaml"
TRAJECTORIES_DIR = "trajectories"
VIDEOS_DIR = "videos"
FAILURES_DIR = "failures"
LOCK_FILE = "run.lock"
PROVENANCE_KEY = "provenance"
"""``config.yaml``'s provenance record (the run's first), and each episode line's provenance digest."""
MIXED_KEY = "mixed_provenance"
"""``config.yaml``'s list of the other provenance records of a run resumed with ``--allow-mixed``."""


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


def failure_path(run_dir: Path, variant: str, episode: int) -> Path:
    """Where the traceback of a failed episode lives in ``run_dir``."""
    return run_dir / FAILURES_DIR / f"{episode_stem(variant, episode)}.txt"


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


def read_episodes(run_dir: Path, repair: bool = False) -> list[Episode]:
    """The finished episodes of a run, one record per line
    (:func:`~marl_land.runner.episode_record.parse_episode`: a measured or a failed episode). With
    ``repair``, a torn last line (no newline: the process died while writing it) is cut off the file so
    that appending continues cleanly.

    Raises:
        ValueError: a complete line that is not JSON, or not an episode record (naming the file and line).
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
                out.append(parse_episode(json.loads(line)))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: line {number}: not JSON ({exc.msg})") from None
            except ValueError as exc:
                raise ValueError(f"{path}: line {number}: {exc}") from None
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


def rewrite_episodes(run_dir: Path, records: Sequence[dict[str, Any]]) -> None:
    """Replace ``episodes.jsonl`` by ``records`` whole or not at all (a temporary file, an ``fsync``, a
    rename): ``--retry-failed`` drops the failed lines it is about to fly again."""
    path = run_dir / EPISODES_FILE
    tmp = path.with_name(path.name + ".tmp")
    data = "".join(json.dumps(jsonable(r), sort_keys=True) + "\n" for r in records).encode("utf-8")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def write_atomic(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all (a temporary file beside it, then a rename); parents created."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def _alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine (one we may not signal counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder(path: Path) -> tuple[int, str] | None:
    """``(pid, host)`` recorded in a lock file, or ``None`` if it holds neither (empty, torn, foreign)."""
    try:
        fields = path.read_text(encoding="utf-8").split()
        return int(fields[0]), fields[1] if len(fields) > 1 else ""
    except (OSError, ValueError, IndexError):
        return None


@contextlib.contextmanager
def lock(run_dir: Path) -> Iterator[Path]:
    """Hold ``run_dir/run.lock`` while a run writes the directory (which must exist).

    The lock file holds ``"<pid> <host>"``. It is taken with an exclusive ``flock`` where the OS has one
    (released by the kernel when the process dies, however it dies), and refused while the recorded process
    still runs on this host: a second run or ``--resume`` of the directory fails instead of interleaving
    its lines with the first. A lock left by a process that is gone (killed, crashed) is stale and taken
    over. Removed on exit.

    Raises:
        ValueError: another live process holds the lock (one line: who, and what to do).
    """
    path = run_dir / LOCK_FILE
    host = socket.gethostname()
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            import fcntl
        except ImportError:  # not POSIX: the recorded pid alone decides
            fcntl = None  # type: ignore[assignment]
        busy = False
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                busy = True
            else:  # the file may have been removed by its last holder since we opened it
                with contextlib.suppress(OSError):
                    busy = os.stat(path).st_ino != os.fstat(fd).st_ino
        held = _holder(path)
        if not busy and held is not None:
            pid, where = held
            busy = pid != os.getpid() and where in ("", host) and _alive(pid)
        if busy:
            who = f"pid {held[0]}" if held else "another process"
            raise ValueError(
                f"{run_dir}: locked by a run that is still writing it ({who}, {path}); wait for it to "
                f"finish, or delete {path} if no such run is alive"
            )
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {host}\n".encode(), 0)
        os.fsync(fd)
        try:
            yield path
        finally:
            if _holder(path) == (os.getpid(), host):
                path.unlink(missing_ok=True)
    finally:
        os.close(fd)


def read_config(run_dir: Path) -> dict[str, Any] | None:
    """The resolved experiment stored in ``config.yaml`` (a plain dict), or ``None`` if there is none.

    Raises:
        ValueError: one line naming the file, when it cannot be read as a mapping.
    """
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        return None
    data = load_yaml(path)  # bounded: an edited or foreign file is one error line
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a marl_land run configuration (expected a mapping)")
    return data


def write_config(run_dir: Path, config: dict[str, Any]) -> None:
    """Write ``config.yaml`` whole or not at all (a temporary file, then a rename)."""
    tmp = (run_dir / CONFIG_FILE).with_suffix(".tmp")
    tmp.write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    tmp.replace(run_dir / CONFIG_FILE)
