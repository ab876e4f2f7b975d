"""A test-only stand-in for :func:`marl_land.runner.task.fly_episode` that fails one chosen episode.

The backends fly every episode through the ``fly_episode`` name of their module; tests put :func:`fly` in
its place (``monkeypatch.setattr(local, "fly_episode", faulty.fly)``). It is a module-level function of an
importable module, so the local pool's spawned workers unpickle it by reference, and it reads what to do
from the environment, which they inherit: ``MARL_LAND_TEST_FAULT=KIND:INDEX`` makes episode ``INDEX``

* ``raise``: raise :class:`InjectedFault` before flying;
* ``kill``: fly, and SIGKILL its own process :data:`KILL_AFTER_S` into the episode (mid-episode, or
  before its result is returned: the runner never gets it). Only in a worker process: it kills the
  process it runs in.
* ``segv``: crash in C before flying (a read of address 0 through ctypes: SIGSEGV), as a native library
  would. Only in a worker process.

Every other episode, and every episode without the variable, is flown by the real ``fly_episode``.
"""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path
from typing import Any

from marl_land.runner.task import EpisodeTask, fly_episode

VARIABLE = "MARL_LAND_TEST_FAULT"
KILL_AFTER_S = 0.3


class InjectedFault(RuntimeError):
    """The exception of a ``raise`` fault."""


def fault() -> tuple[str, int] | None:
    """``(kind, episode index)`` from :data:`VARIABLE`, or ``None``."""
    raw = os.environ.get(VARIABLE, "")
    if not raw:
        return None
    kind, _, index = raw.partition(":")
    return kind, int(index)


def fly(config: dict[str, Any], task: EpisodeTask, out_dir: str | Path) -> dict[str, Any]:
    """``fly_episode``, except for the episode :data:`VARIABLE` names."""
    chosen = fault()
    if chosen is not None and chosen[1] == task.index:
        if chosen[0] == "raise":
            raise InjectedFault(f"injected fault in episode {task.index}\nsecond line of the message")
        if chosen[0] == "segv":
            import ctypes

            ctypes.string_at(0)  # SIGSEGV: the process dies here
            raise AssertionError("no segfault")
        if chosen[0] == "kill":
            pid = os.getpid()
            threading.Timer(KILL_AFTER_S, os.kill, (pid, signal.SIGKILL)).start()
            fly_episode(config, task, out_dir)
            threading.Event().wait(60)  # a short episode: the kill comes before its result is returned
            raise AssertionError("not killed")
    return fly_episode(config, task, out_dir)
