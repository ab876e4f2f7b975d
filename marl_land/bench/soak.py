"""Soak: many episodes in one process, without and with rendering; does anything leak?

For each mode (``no_render``: black images, as for learning from features; ``render``: both cameras
rendered at their rates), :func:`run` resets and steps the PettingZoo environment for ``episodes``
episodes of ``steps`` control steps each, in this process, as a long training or evaluation loop does: one
env is reset for ``episodes_per_env`` episodes (every reset rebuilds the PyBullet world), then closed and a
new one made (as the runner makes one per episode). The drones take off and wander on a seeded command, so
that the physics, contacts and cameras all work.

Figures per mode: ``episodes``, ``steps_per_episode``, ``rss_start_mb`` / ``rss_end_mb`` (resident memory
after a warm-up episode, so that imports, caches and the GL context are in the start value, and after the
last env is closed), ``rss_growth_mb`` (their difference), ``fds_start`` / ``fds_end`` (open file
descriptors), ``clients_start`` / ``clients_end`` (connected PyBullet clients) and ``wall_s``. A process
that leaks nothing ends with its file descriptors and clients back at their start values and a resident
memory growth near zero (the target: <= 50 MB over 500 episodes without rendering and 50 with).
"""

from __future__ import annotations

import gc
import os
import resource
import time
from typing import Any

import numpy as np

MAX_CLIENTS = 1024
"""PyBullet's limit on connected physics clients per process (``MAX_PHYSICS_CLIENTS``): ids probed."""
WARMUP_SEED = 2**31 - 1
"""Seed of the warm-up episode (not one of the measured ones, ``0 .. episodes - 1``)."""


def rss_mb() -> float:
    """This process's resident memory now, MB (``/proc/self/statm``; the peak where there is no ``/proc``)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KB on Linux


def open_fds() -> int:
    """Open file descriptors of this process (``/proc/self/fd``, or ``/dev/fd`` on macOS)."""
    for folder in ("/proc/self/fd", "/dev/fd"):
        if os.path.isdir(folder):
            return len(os.listdir(folder)) - 1  # the listing's own descriptor
    return -1


def pybullet_clients() -> int:
    """Connected PyBullet physics clients of this process."""
    import pybullet as p

    return sum(bool(p.getConnectionInfo(physicsClientId=i)["isConnected"]) for i in range(MAX_CLIENTS))


def _episode(env: Any, seed: int, steps: int) -> None:
    """One episode: reset with ``seed``, then ``steps`` steps of a climbing, wandering command."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(steps):
        if not env.agents:
            break
        actions = {
            a: np.array([*rng.uniform(-0.3, 0.3, 2), 0.5, rng.uniform(-0.2, 0.2)], dtype=np.float32)
            for a in env.agents
        }
        env.step(actions)


def soak(world: str, render: bool, episodes: int, steps: int, episodes_per_env: int = 10) -> dict[str, Any]:
    """The figures of one mode (module docstring) after ``episodes`` episodes of ``steps`` steps."""
    from marl_land.envs.landing import LandingEnv

    if episodes < 1 or steps < 1 or episodes_per_env < 1:
        raise ValueError(
            f"soak: episodes, steps and episodes per env must be >= 1, got {episodes}, {steps}, "
            f"{episodes_per_env}"
        )

    def make() -> LandingEnv:
        return LandingEnv(world=world, render_cameras=render, max_cycles=steps + 1)

    warm = make()  # imports, caches, the GL context: in the start figures, not in the growth
    _episode(warm, WARMUP_SEED, steps)
    warm.close()
    del warm
    gc.collect()
    rss0, fds0, clients0 = rss_mb(), open_fds(), pybullet_clients()
    t0 = time.perf_counter()
    env = None
    for k in range(episodes):
        if env is None:
            env = make()
        _episode(env, k, steps)
        if (k + 1) % episodes_per_env == 0:
            env.close()
            env = None
    if env is not None:
        env.close()
    del env
    gc.collect()
    return {
        "episodes": episodes,
        "steps_per_episode": steps,
        "episodes_per_env": episodes_per_env,
        "rss_start_mb": round(rss0, 1),
        "rss_end_mb": round(rss_mb(), 1),
        "rss_growth_mb": round(rss_mb() - rss0, 1),
        "fds_start": fds0,
        "fds_end": open_fds(),
        "clients_start": clients0,
        "clients_end": pybullet_clients(),
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def run(
    world: str = "paper_lab",
    episodes: int = 500,
    render_episodes: int = 50,
    steps: int = 96,
    episodes_per_env: int = 10,
) -> dict[str, Any]:
    """``{"no_render": {...}, "render": {...}}``: :func:`soak` without rendering (``episodes``) and with
    both cameras rendered (``render_episodes``), each of ``steps`` control steps (96: 2 s simulated)."""
    return {
        "no_render": soak(world, False, episodes, steps, episodes_per_env),
        "render": soak(world, True, render_episodes, steps, episodes_per_env),
    }
