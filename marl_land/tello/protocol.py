"""The Tello SDK 2.0 grammar as djitellopy 2.5 speaks it: one datagram in, one command or one error out.

:func:`parse` never raises: a datagram is either a :class:`Command` (valid name, valid arguments, in
range), an ``error ...`` reply (anything else a Tello answers), or ``None`` (dropped without a reply: a
malformed ``rc``, which the SDK never answers, or an empty datagram). Units are the SDK's: cm, cm/s,
degrees. The ranges are those of the SDK 2.0 user guide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MOVES = ("up", "down", "left", "right", "forward", "back")
"""Straight moves ``<dir> x``, x in cm (20-500)."""
MOVE_RANGE = (20, 500)
ROTATE_RANGE = (1, 360)
"""``cw`` / ``ccw`` x, degrees (the SDK guide gives 1-360; djitellopy's docstring says 1-3600 for ccw)."""
GO_RANGE = (-500, 500)
GO_MIN = 20
"""``go``/``curve``: the SDK refuses a target with all of x, y, z within +-20 cm."""
SPEED_RANGE = (10, 100)
RC_RANGE = (-100, 100)
BARE = ("command", "takeoff", "land", "emergency", "streamon", "streamoff", "stop", "keepalive")
READS = (
    "battery?", "speed?", "time?", "height?", "temp?", "attitude?", "baro?", "tof?", "wifi?", "sdk?", "sn?",
)  # fmt: skip
UNSUPPORTED = (
    "flip", "curve", "motoron", "motoroff", "throwfly", "wifi", "ap", "port", "setfps", "setbitrate",
    "setresolution", "downvision", "mon", "moff", "mdirection", "reboot", "EXT", "jump",
)  # fmt: skip
"""Commands the real Tello (or the EDU) knows that the twin answers with ``error Not supported``."""
MAX_DATAGRAM = 1024
"""djitellopy reads replies of at most this many bytes; the twin reads commands of at most this too."""


@dataclass(frozen=True)
class Command:
    """A valid SDK command: its name (``"forward"``, ``"rc"``, ``"battery?"``...) and integer arguments."""

    name: str
    args: tuple[int, ...] = ()
    text: str = ""

    @property
    def replies(self) -> bool:
        """Whether the Tello answers it (every command but ``rc``)."""
        return self.name != "rc"


def _ints(words: list[str], count: int) -> tuple[int, ...] | None:
    if len(words) != count:
        return None
    out = []
    for w in words:
        try:
            value = float(w) if any(c in w for c in ".eE") else int(w)
        except ValueError:
            return None
        if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
            return None
        out.append(int(value))
    return tuple(out)


def _in(value: int, bounds: tuple[int, int]) -> bool:
    return bounds[0] <= value <= bounds[1]


def parse(data: bytes) -> Command | str | None:
    """Parse one datagram: a :class:`Command`, an ``"error ..."`` reply to send back, or ``None`` (drop)."""
    if not data:
        return None
    try:
        text = data.decode("ascii").strip()
    except UnicodeDecodeError:
        return "error Not ASCII"
    words = text.split()
    if not words:
        return "error Empty command"
    name, rest = words[0], words[1:]
    if name == "rc":
        args = _ints(rest, 4)
        if args is None or not all(_in(a, RC_RANGE) for a in args):
            return None  # rc never gets a reply, good or bad
        return Command("rc", args, text)
    if name in BARE or name in READS:
        return Command(name, (), text) if not rest else f"error {name} takes no argument"
    if name in MOVES:
        args = _ints(rest, 1)
        if args is None:
            return f"error {name} x: one integer, cm"
        if not _in(args[0], MOVE_RANGE):
            return f"error Out of range: {name} x must be {MOVE_RANGE[0]}-{MOVE_RANGE[1]} cm"
        return Command(name, args, text)
    if name in ("cw", "ccw"):
        args = _ints(rest, 1)
        if args is None:
            return f"error {name} x: one integer, degrees"
        if not _in(args[0], ROTATE_RANGE):
            return f"error Out of range: {name} x must be {ROTATE_RANGE[0]}-{ROTATE_RANGE[1]} deg"
        return Command(name, args, text)
    if name == "speed":
        args = _ints(rest, 1)
        if args is None or not _in(args[0], SPEED_RANGE):
            return f"error Out of range: speed x must be {SPEED_RANGE[0]}-{SPEED_RANGE[1]} cm/s"
        return Command(name, args, text)
    if name == "go":
        args = _ints(rest, 4)
        if args is None:
            return "error go x y z speed: four integers"
        if not (all(_in(a, GO_RANGE) for a in args[:3]) and _in(args[3], SPEED_RANGE)):
            return "error Out of range: go x y z in -500..500 cm, speed 10-100 cm/s"
        if all(abs(a) <= GO_MIN for a in args[:3]):
            return f"error Out of range: go needs one of x, y, z beyond +-{GO_MIN} cm"
        return Command(name, args, text)
    if name in UNSUPPORTED:
        return f"error Not supported by the twin: {name}"
    return f"error Unknown command: {name[:32]}"


def state_string(fields: dict[str, float]) -> str:
    """The state datagram's text, fields in the Tello's order and format (ints ``%d``, floats ``%.2f``)."""
    ints = ("pitch", "roll", "yaw", "vgx", "vgy", "vgz", "templ", "temph", "tof", "h", "bat")
    head = "".join(f"{k}:{round(fields[k]):d};" for k in ints)
    return (
        f"{head}baro:{fields['baro']:.2f};time:{round(fields['time']):d};agx:{fields['agx']:.2f};"
        f"agy:{fields['agy']:.2f};agz:{fields['agz']:.2f};\r\n"
    )
