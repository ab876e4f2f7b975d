"""Reading YAML files with bounds: what a user's file can make the loader do is limited, and every problem
is one ``ValueError`` line naming the file.

PyYAML's ``safe_load`` refuses Python tags but not a pathological file: nesting a few thousand levels deep
ends in a ``RecursionError`` in its composer (thousands of lines of traceback), an alias bomb (ten anchors,
each a list of ten aliases of the one before) is a billion nodes once anything walks it (pydantic, the dump
of ``config.yaml``), and one scalar can be as large as the file. :func:`load_yaml` first reads the file's
events (PyYAML's parser keeps its own stack: it does not recurse) and refuses, before anything is built:

* a file larger than :data:`MAX_BYTES`;
* nesting deeper than :data:`MAX_DEPTH` mappings and sequences;
* a scalar longer than :data:`MAX_SCALAR_CHARS`;
* more than :data:`MAX_NODES` nodes with every alias expanded (what a walk of the data visits).

The shipped data files are far inside these bounds (the deepest nests 7 levels; a run's ``config.yaml``,
the largest, holds some 10^4 nodes).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "MAX_SCALAR_CHARS", "load_yaml", "parse_yaml"]

MAX_BYTES = 16 * 2**20
"""Largest file read, bytes (16 MiB)."""
MAX_DEPTH = 64
"""Deepest nesting of mappings and sequences."""
MAX_SCALAR_CHARS = 2**20
"""Longest scalar, characters (1 Mi)."""
MAX_NODES = 2_000_000
"""Most nodes of the document with every alias expanded."""

# libyaml's parser where PyYAML has it (its wheels do): the same events and data, several times faster.
_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _where(mark: Any) -> str:
    return f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""


def _check_events(text: str, source: str) -> None:
    """Walk the event stream once: depth, scalar sizes and the expanded node count (module docstring)."""
    depth = 0
    expanded: dict[str | None, int] = {}  # anchor -> nodes of its subtree, aliases expanded
    # One frame per open collection: [anchor, nodes so far]; the document itself is the bottom frame.
    frames: list[list[Any]] = [[None, 0]]
    total = 0
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise ValueError(
                    f"{source}: nested deeper than {MAX_DEPTH} levels{_where(event.start_mark)} "
                    "(marl_land's own files nest under 10)"
                )
            frames.append([event.anchor, 1])
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
            anchor, nodes = frames.pop()
            if anchor is not None:
                expanded[anchor] = nodes
            frames[-1][1] += nodes
        elif isinstance(event, yaml.ScalarEvent):
            if len(event.value) > MAX_SCALAR_CHARS:
                raise ValueError(
                    f"{source}: a value of {len(event.value)} characters{_where(event.start_mark)} "
                    f"(at most {MAX_SCALAR_CHARS})"
                )
            if event.anchor is not None:
                expanded[event.anchor] = 1
            frames[-1][1] += 1
        elif isinstance(event, yaml.AliasEvent):
            # An unknown anchor is the composer's error to report, with its own message.
            frames[-1][1] += expanded.get(event.anchor, 1)
        else:
            continue
        total = sum(f[1] for f in frames)
        if total > MAX_NODES:
            raise ValueError(
                f"{source}: expands to more than {MAX_NODES} values through its aliases (*name)"
                f"{_where(event.start_mark)}"
            )


def parse_yaml(text: str, source: str = "<yaml>") -> Any:
    """Parse YAML ``text`` within the module's bounds (``safe_load`` semantics).

    :param text: the document.
    :param source: what to name in errors (a path).
    :return: the parsed data.
    :raises ValueError: one line naming ``source``: the bounds, invalid YAML (with its line and column),
        or a value the constructor refuses (an integer of more digits than Python converts).
    """
    if len(text) > MAX_BYTES:
        raise ValueError(f"{source}: {len(text)} characters of YAML (at most {MAX_BYTES})")
    try:
        _check_events(text, source)
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"{source}: invalid YAML{_where(mark)}: {problem}") from None
    except RecursionError:  # the bounds above should make this unreachable; never a traceback
        raise ValueError(f"{source}: nested too deeply to read") from None
    except (ValueError, OverflowError) as exc:
        if str(exc).startswith(f"{source}: "):
            raise
        # e.g. an integer with more digits than int() converts (Python >= 3.11: 4300).
        raise ValueError(f"{source}: invalid YAML value: {str(exc).splitlines()[0]}") from None


def load_yaml(path: str | Path) -> Any:
    """Read and parse the YAML file ``path`` within the module's bounds.

    :raises ValueError: one line naming the file (unreadable, too large, not UTF-8, invalid or out of bounds).
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise ValueError(f"{path}: {size} bytes, too large for a marl_land YAML file (max {MAX_BYTES})")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    return parse_yaml(text, str(path))
