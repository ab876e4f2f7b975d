"""The Tello's flight firmware above the ``rc`` interface: SDK commands in, one ``rc`` per control step.

The simulator's firmware (:mod:`marl_land.sim.quadrotor`) already is the Tello's ``rc`` layer: sticks in
[-1, 1], 1.0 = 100 cm/s (100 deg/s), position hold with centred sticks, take-off above 0.2 up, touch-down by
contact. This module adds what the Tello's SDK adds on top of it, closed loop on the drone's own estimate
of its pose (here the simulated vision positioning system's, taken as exact):

* ``takeoff`` climbs to :data:`TAKEOFF_HEIGHT` above the start and answers ``ok`` once steady;
* ``up/down/left/right/forward/back x``, ``go x y z speed``: a proportional position loop on the target
  fixed at the command (horizontal moves in the heading frame of that moment), speed limited to the
  ``speed`` setting, ``ok`` once within :data:`POSITION_TOLERANCE` and slow;
* ``cw/ccw x``: a proportional yaw loop, ``ok`` within :data:`YAW_TOLERANCE`;
* ``land`` descends until the motors cut on contact, then ``ok``; ``emergency`` stops the motors at once;
* ``rc a b c d`` (cm/s and deg/s, -100..100) holds until the next ``rc`` or command;
* 15 s without a command while flying: it lands by itself (:data:`AUTO_LAND_S`).

Frames: world ENU (x, y, z up), yaw about +z (rad, counter-clockwise); the SDK's ``cw`` is clockwise seen
from above (negative yaw), ``right`` is body -y. Everything here is plain Python on numbers; the twin
(:mod:`marl_land.tello.twin`) reads the drone, calls :meth:`Firmware.step` each control period and applies
the ``rc`` it returns.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass, field

from marl_land.geometry import wrap_angle
from marl_land.tello.protocol import Command

TAKEOFF_HEIGHT = 0.8
"""Height above the take-off point the Tello climbs to on ``takeoff``, m."""
POSITION_TOLERANCE = 0.015
"""A move is done within this distance of its target (and under :data:`SETTLED_SPEED`), m."""
SETTLED_SPEED = 0.05
"""m/s."""
YAW_TOLERANCE = math.radians(1.0)
"""A rotation is done within this of its target (and the yaw rate under 5 deg/s), rad."""
POSITION_GAIN = 1.5
"""Proportional gain of the position loop, 1/s."""
YAW_GAIN = 2.5
"""Proportional gain of the yaw loop, 1/s."""
RC_FULL_SPEED = 1.0
"""m/s of a full stick (the world's ``rc`` scale: 1.0 = 100 cm/s)."""
RC_FULL_YAW = math.radians(100.0)
"""rad/s of a full yaw stick."""
DEFAULT_SPEED = 1.0
"""The ``speed`` setting at power-on, m/s (``speed?`` answers 100 cm/s)."""
AUTO_LAND_S = 15.0
"""A flying Tello lands by itself after this long without a command, s."""
BATTERY_DRAIN_FLYING = 100.0 / (13 * 60)
"""%/s while the motors run: a full battery flies about 13 minutes (DJI's figure for the Tello)."""
BATTERY_DRAIN_IDLE = 100.0 / (3 * 3600)
"""%/s powered on, motors off (an assumption: about three hours idle; the twin's, not DJI's)."""
MOVE_TIMEOUT_MARGIN = 6.0
"""A move not done within its distance / speed plus this many seconds answers ``error Timeout``, s."""


@dataclass
class Reading:
    """What the Tello's own estimator knows of itself at one control step (world ENU, m, m/s, rad)."""

    time: float
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    yaw: float
    yaw_rate: float
    mode: str
    """The simulator's firmware mode: ``landed``, ``flying``, ``off`` (motors cut) or ``crashed``."""


def _clip(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))


@dataclass
class _Task:
    """A command being executed: its target and whom to answer."""

    name: str
    sender: Hashable | None
    target: tuple[float, float, float] | None = None
    yaw: float | None = None
    speed: float = DEFAULT_SPEED
    deadline: float = math.inf


@dataclass
class Firmware:
    """The SDK layer of one Tello; see the module docstring.

    Args:
        can_take_off: ``False`` once the drone's one flight of the session is over (the twin's
            environment ends a drone's episode when it lands); ``takeoff`` then answers ``error``.
    """

    sdk_mode: bool = False
    speed: float = DEFAULT_SPEED
    battery: float = 100.0
    flight_time: float = 0.0
    can_take_off: bool = True
    streaming: bool = False
    """Whether the video stream is on (``streamon``)."""
    rc: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    last_command: float = 0.0
    kill_requested: bool = False
    takeoff_position: tuple[float, float, float] | None = None
    emergency_in_flight: bool = False
    task: _Task | None = None
    replies: list[tuple[Hashable | None, str]] = field(default_factory=list)
    activity: str = "landed"
    """What the firmware is doing (for the run's log): the task's name, ``rc``, ``hover`` or ``landed``."""
    _pending: list[tuple[Command, Hashable | None]] = field(default_factory=list)
    _last_time: float | None = None

    # ------------------------------------------------------------------------------------- commands
    def submit(self, command: Command, sender: Hashable | None) -> None:
        """Queue a parsed command; it runs at the next :meth:`step` (answers go to ``sender``)."""
        self._pending.append((command, sender))

    def _answer(self, sender: Hashable | None, text: str) -> None:
        if sender is not None:
            self.replies.append((sender, text))

    def _handle(self, cmd: Command, sender: Hashable | None, r: Reading, read: dict[str, str]) -> None:
        name = cmd.name
        self.last_command = r.time
        if name == "command":
            self.sdk_mode = True
            return self._answer(sender, "ok")
        if not self.sdk_mode:
            return (
                self._answer(sender, "error Not in SDK mode (send 'command' first)") if cmd.replies else None
            )
        if name == "emergency":
            self.kill_requested = True
            self.emergency_in_flight = self.emergency_in_flight or r.mode == "flying"
            self._cancel("error Emergency")
            return self._answer(sender, "ok")
        if name.endswith("?"):
            return self._answer(sender, read[name])
        if name in ("streamon", "streamoff"):
            self.streaming = name == "streamon"
            return self._answer(sender, "ok")
        if name == "keepalive":
            return self._answer(sender, "ok")
        if name == "speed":
            self.speed = cmd.args[0] / 100.0
            return self._answer(sender, "ok")
        flying = r.mode == "flying"
        if name == "rc":
            if flying and self.task is None:
                a, b, c, d = (v / 100.0 for v in cmd.args)
                self.rc = (a, b, c, d)
            return None
        if name == "stop":
            self._cancel("error Stopped")
            self.rc = (0.0, 0.0, 0.0, 0.0)
            return self._answer(sender, "ok")
        if self.task is not None:
            return self._answer(sender, f"error Busy: {self.task.name}")
        if name == "takeoff":
            if r.mode != "landed":
                return self._answer(sender, "error Not landed" if flying else f"error Motors {r.mode}")
            if not self.can_take_off:
                return self._answer(sender, "error The twin flies one flight per session")
            self.takeoff_position = r.position
            x, y, z = r.position
            self.task = _Task("takeoff", sender, (x, y, z + TAKEOFF_HEIGHT), r.yaw, 0.7, r.time + 10.0)
            return None
        if not flying:
            return self._answer(sender, "error Not flying")
        if name == "land":
            self.task = _Task("land", sender, deadline=r.time + 30.0)
            return None
        x, y, z = r.position
        c, s = math.cos(r.yaw), math.sin(r.yaw)
        if name in ("cw", "ccw"):
            turn = math.radians(cmd.args[0]) * (-1.0 if name == "cw" else 1.0)
            self.task = _Task(name, sender, r.position, r.yaw + turn, self.speed)
            self.task.deadline = r.time + abs(turn) / (0.8 * RC_FULL_YAW) + MOVE_TIMEOUT_MARGIN
            return None
        if name == "go":
            fwd, left, up = (a / 100.0 for a in cmd.args[:3])
            speed = cmd.args[3] / 100.0
        else:
            d = cmd.args[0] / 100.0
            fwd, left, up = {
                "forward": (d, 0, 0), "back": (-d, 0, 0), "left": (0, d, 0), "right": (0, -d, 0),
                "up": (0, 0, d), "down": (0, 0, -d),
            }[name]  # fmt: skip
            speed = self.speed
        target = (x + c * fwd - s * left, y + s * fwd + c * left, z + up)
        distance = math.dist(target, r.position)
        self.task = _Task(name, sender, target, r.yaw, speed, r.time + distance / speed + MOVE_TIMEOUT_MARGIN)
        return None

    def _cancel(self, reply: str) -> None:
        if self.task is not None:
            self._answer(self.task.sender, reply)
            self.task = None

    # ----------------------------------------------------------------------------------------- step
    def step(self, r: Reading, read: dict[str, str]) -> tuple[float, float, float, float]:
        """Run one control period: the queued commands, then the task; returns the ``rc`` to apply.

        Args:
            r: the drone's state now.
            read: the answer of each read command (``"battery?"`` -> ``"87"``) now.
        """
        dt = 0.0 if self._last_time is None else max(0.0, r.time - self._last_time)
        self._last_time = r.time
        flying = r.mode == "flying"
        self.battery = max(0.0, self.battery - dt * (BATTERY_DRAIN_FLYING if flying else BATTERY_DRAIN_IDLE))
        self.flight_time += dt if flying else 0.0
        pending, self._pending = self._pending, []
        for cmd, sender in pending:
            self._handle(cmd, sender, r, read)
        if not flying and r.mode != "landed":
            self.task, self.rc = None, (0.0, 0.0, 0.0, 0.0)
            self.activity = r.mode
            return self.rc
        if flying and self.task is None and r.time - self.last_command > AUTO_LAND_S:
            self.task = _Task("auto-land", None, deadline=r.time + 30.0)
        task = self.task
        if task is None:
            if not flying:
                self.rc = (0.0, 0.0, 0.0, 0.0)
                self.activity = "landed"
            else:
                self.activity = "rc" if any(self.rc) else "hover"
            return self.rc
        self.activity = task.name
        if r.time > task.deadline:
            self._cancel("error Timeout")
            self.last_command = r.time
            return (0.0, 0.0, 0.0, 0.0)
        if task.name in ("land", "auto-land"):
            if r.mode == "landed":
                self._cancel("ok")
                self.last_command = r.time
                self.rc = (0.0, 0.0, 0.0, 0.0)
                return self.rc
            return (0.0, 0.0, -self._descent(r), 0.0)
        if task.name == "takeoff" and r.mode == "landed":
            return (0.0, 0.0, 1.0, 0.0)  # starts the motors (the simulator's take-off threshold is 0.2)
        rc, done = self._track(task, r)
        if done:
            self._cancel("ok")
            self.last_command = r.time  # the 15 s count restarts when a command finishes
            self.rc = (0.0, 0.0, 0.0, 0.0)
            return self.rc
        return rc

    def _descent(self, r: Reading) -> float:
        """Descent stick for landing: slower near the ground so that the touch-down is gentle (< 0.25 m/s)."""
        height = r.position[2] - (self.takeoff_position or r.position)[2]
        return max(0.15, min(0.6, 0.8 * height + 0.1))

    def _track(self, task: _Task, r: Reading) -> tuple[tuple[float, float, float, float], bool]:
        assert task.target is not None and task.yaw is not None
        ex, ey, ez = (t - p for t, p in zip(task.target, r.position, strict=True))
        vx, vy, vz = POSITION_GAIN * ex, POSITION_GAIN * ey, POSITION_GAIN * ez
        norm = math.sqrt(vx * vx + vy * vy + vz * vz)
        if norm > task.speed:
            vx, vy, vz = (v * task.speed / norm for v in (vx, vy, vz))
        c, s = math.cos(r.yaw), math.sin(r.yaw)
        fb = (c * vx + s * vy) / RC_FULL_SPEED
        lr = (s * vx - c * vy) / RC_FULL_SPEED  # right is body -y
        eyaw = wrap_angle(task.yaw - r.yaw)
        yaw_rate = _clip(YAW_GAIN * eyaw, 0.8 * RC_FULL_YAW)
        yaw_stick = -yaw_rate / RC_FULL_YAW  # rc yaw > 0 turns clockwise (negative about ENU z)
        speed = math.sqrt(sum(v * v for v in r.velocity))
        done = (
            math.sqrt(ex * ex + ey * ey + ez * ez) < POSITION_TOLERANCE
            and speed < SETTLED_SPEED
            and abs(eyaw) < YAW_TOLERANCE
            and abs(r.yaw_rate) < math.radians(5.0)
        )
        return (_clip(lr, 1.0), _clip(fb, 1.0), _clip(vz / RC_FULL_SPEED, 1.0), _clip(yaw_stick, 1.0)), done
