"""The twin's clock for its client: ``--clock sim`` makes a Python client's time the simulation's.

A real Tello answers on wall time, and so does the twin by default (``--clock wall``): it paces its world to
the wall clock, and a machine too loaded to keep up falls behind real time. The client (djitellopy code)
then waits on wall time too -- djitellopy gives up on a command after 7 s, a script sleeps a second and
reads the height -- so on a starved machine the client sees a drone that is late, and fails or flies
another mission. With ``--clock sim`` the twin publishes its simulated time in a small shared file
(:class:`SharedClock`), and every Python client it starts reads that clock instead of the machine's
(:func:`install`, loaded by the ``sitecustomize`` module of ``marl_land/tello/_clock_site`` that the twin
puts first on the client's ``PYTHONPATH``): ``time.time``, ``time.monotonic``, ``time.perf_counter`` (and
their ``_ns`` forms) and ``time.sleep`` follow the world, so a world that runs at a tenth of real time
makes the client wait a tenth as fast. The mission is then the same on any machine; for tests and CI,
not for flying against real time.

The published time is the client's epoch seconds: wall time until the SDK session begins (the twin's world
waits for ``command``, and a client may sleep before connecting), then that instant plus the simulated time
since. Between two updates of the twin (each control period, 1/48 s) the client extrapolates at the
published rate for at most one period, and its clock never runs backwards. When the twin is gone the clock
goes on with the wall clock from where it stood, so a client never waits for ever.

This module imports only the standard library: :func:`install` runs in a client's interpreter, which need
not have marl_land's dependencies.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import struct
import tempfile
import time
from pathlib import Path
from typing import SupportsIndex

__all__ = ["CLOCKS", "ENV_VAR", "MODULE_ENV_VAR", "ClientClock", "SharedClock", "client_env", "install"]

CLOCKS = ("wall", "sim")
ENV_VAR = "MARL_LAND_TELLO_CLOCK"
"""The shared clock file a client follows (set by the twin for the client it starts)."""
MODULE_ENV_VAR = "MARL_LAND_TELLO_CLOCK_MODULE"
"""This file's path, so that the client's ``sitecustomize`` loads it without importing marl_land."""
_SITE_DIR = Path(__file__).resolve().parent / "_clock_site"

# Layout: sequence (u64: odd while a write is in progress), virtual epoch seconds (f64), the real monotonic
# time it was published at (f64), the rate (virtual seconds per real second, f64), the longest
# extrapolation (s, f64), ended (u64).
_FORMAT = "<QddddQ"
_SIZE = struct.calcsize(_FORMAT)

# The machine's clocks, kept before install() replaces the module's functions.
_real_time = time.time
_real_monotonic = time.monotonic
_real_sleep = time.sleep


class SharedClock:
    """The twin's side: a file in the temporary directory holding the published time.

    :param rate: virtual seconds per real second the twin aims at (its real-time factor), for the client's
        extrapolation between updates.
    :param max_extrapolation_s: how far past the last update the client's clock may run (one control period).
    """

    def __init__(self, rate: float = 1.0, max_extrapolation_s: float = 1.0 / 48.0) -> None:
        fd, path = tempfile.mkstemp(prefix="marl_land-tello-clock-", suffix=".bin")
        os.write(fd, b"\0" * _SIZE)
        self.path = path
        self._map = mmap.mmap(fd, _SIZE)
        os.close(fd)
        self.rate, self.max_extrapolation_s = float(rate), float(max_extrapolation_s)
        self._seq = 0
        self._anchor: float | None = None  # virtual epoch seconds at simulated time 0 (session start)
        self.publish(None)

    def now(self, sim_time: float | None) -> float:
        """The client's time: the wall clock before the session, its start plus ``sim_time`` after."""
        if sim_time is None or self._anchor is None:
            return _real_time()
        return self._anchor + sim_time

    def start_session(self, sim_time: float) -> None:
        """The SDK session began at simulated time ``sim_time``: from now on the clock is the world's."""
        self._anchor = _real_time() - sim_time

    def publish(self, sim_time: float | None, ended: bool = False) -> float:
        """Publish the time at ``sim_time`` (None: before the session); returns it."""
        now = self.now(sim_time)
        self._seq += 1  # odd: a reader retries rather than read half a record
        self._map[:8] = struct.pack("<Q", self._seq)
        self._map[8:_SIZE] = struct.pack(
            _FORMAT, 0, now, _real_monotonic(), self.rate, self.max_extrapolation_s, int(ended)
        )[8:]
        self._seq += 1
        self._map[:8] = struct.pack("<Q", self._seq)
        return now

    def close(self) -> None:
        """Mark the clock ended (clients go on with the wall clock) and remove its file."""
        if self._map.closed:
            return
        self.publish(None, ended=True)
        self._map.close()
        with contextlib.suppress(OSError):
            os.remove(self.path)


class ClientClock:
    """The client's side: reads the published time (see the module docstring).

    :param path: the twin's clock file.
    """

    def __init__(self, path: str) -> None:
        with open(path, "rb") as f:
            self._map = mmap.mmap(f.fileno(), _SIZE, access=mmap.ACCESS_READ)
        self._last = 0.0
        self._offset: float | None = None  # after the twin ended: wall-clock offset to keep going

    def _read(self) -> tuple[float, float, float, float, int]:
        while True:
            seq, now, stamp, rate, ahead, ended = struct.unpack(_FORMAT, self._map[:_SIZE])
            if seq % 2 == 0 and struct.unpack("<Q", self._map[:8])[0] == seq:
                return now, stamp, rate, ahead, ended
            _real_sleep(0)

    def time(self) -> float:
        """The client's epoch seconds now (monotonic: never below a value returned before)."""
        if self._offset is not None:
            return max(self._last, _real_time() + self._offset)
        now, stamp, rate, ahead, ended = self._read()
        value = now + min(max(0.0, _real_monotonic() - stamp) * rate, ahead)
        if ended:
            self._offset = max(self._last, value) - _real_time()
        self._last = max(self._last, value)
        return self._last

    def sleep(self, seconds: float | SupportsIndex) -> None:
        """Wait until the client's clock has advanced ``seconds`` (``time.sleep``'s contract)."""
        seconds = float(seconds)
        if seconds != seconds or seconds < 0:  # NaN or negative: what time.sleep raises
            _real_sleep(seconds)
        target = self.time() + seconds
        while True:
            left = target - self.time()
            if left <= 0:
                return
            # Short real naps: the world may run faster or slower than the wall.
            _real_sleep(min(left, 0.002))


def install(path: str) -> ClientClock:
    """Make this interpreter's clocks follow the twin's (``time.time``, ``time.monotonic``,
    ``time.perf_counter``, their ``_ns`` forms, and ``time.sleep``)."""
    clock = ClientClock(path)
    time.time = clock.time
    time.monotonic = clock.time
    time.perf_counter = clock.time

    def ns() -> int:
        return int(clock.time() * 1e9)

    time.time_ns = time.monotonic_ns = time.perf_counter_ns = ns
    time.sleep = clock.sleep
    return clock


def client_env(path: str, base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a client that follows the clock file ``path``: this module's ``sitecustomize``
    first on ``PYTHONPATH``, the clock's file and this module named."""
    env = dict(os.environ if base is None else base)
    existing = env.get("PYTHONPATH", "")
    env["PYTHONPATH"] = str(_SITE_DIR) + (os.pathsep + existing if existing else "")
    env[ENV_VAR] = path
    env[MODULE_ENV_VAR] = str(Path(__file__).resolve())
    return env
