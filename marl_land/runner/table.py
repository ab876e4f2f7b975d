"""Comparison tables from run directories: ``marl-land table RUN_DIR [RUN_DIR ...]``.

The tables the README and the docs show, rebuilt from the records (``episodes.jsonl`` of ``marl-land run`` /
``compare`` run directories, e.g. under ``results/``; a folder of run directories stands for its runs,
:func:`run_dirs`) instead of typed by hand: ``results/index.yaml`` names the call behind each table of the
docs. Several runs of the same experiment are merged by seed: an episode (the same variant, seed and sweep
cell) found in two runs counts once when both say the same, and is an error when they do not. Failed
episodes (a dead worker, an exception: no metrics) are not counted; they are named in :attr:`Table.notes`.

Rows are groups (:func:`group`): per policy (the default), per sweep cell, per run or per range of seeds,
or per combination of these (``policy,cell``); ``across`` turns one more of them into columns (a faults
table: one column per policy, its figures joined by middle dots). Rows come in the order of the runs'
variants (their ``config.yaml``), or of ``policies`` where given, which also keeps only those. The columns
(:mod:`marl_land.runner.table_columns`) come in presets: ``compare`` (``compare_level2``'s table),
``stress`` (the "Under stress" tables), ``faults``, ``sensors`` and ``three_drones`` (their pages'
tables), or are named one by one. :func:`render` writes Markdown, CSV or JSON (with the numbers, not only
their text).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from marl_land.runner.episode_record import Episode, FailedEpisode, MeasuredEpisode
from marl_land.runner.rundir import EPISODES_FILE, read_config, read_episodes
from marl_land.runner.table_columns import COLUMNS, GROUP_HEADERS, Rows, preset_columns

__all__ = [
    "ACROSS",
    "FORMATS",
    "GROUPS",
    "Table",
    "collect",
    "group",
    "make_table",
    "render",
    "run_dirs",
]

FORMATS = ("markdown", "csv", "json")
GROUPS = ("policy", "cell", "run", "seeds:N")
"""What a row can be (``--by``; several joined by commas)."""
ACROSS = ("policy", "cell", "run")
"""What the columns can be split by (``--across``)."""
VOLATILE = ("wall_time_s", "provenance", "episode")
"""Keys of an episode line that may differ between two runs of the same episode."""


@dataclass
class Table:
    """A table: the headers of its row names, its columns and each group's episodes (keyed by the parts of
    its name, one per ``by`` key, then the ``across`` key's); :attr:`notes`: what was left out."""

    group_headers: tuple[str, ...]
    columns: tuple[str, ...]
    groups: dict[tuple[str, ...], Rows]
    notes: list[str] = field(default_factory=list)
    across: tuple[str, ...] = ()
    """The column groups (``--across``), in order: the last part of each key names one of them, not a
    row; empty: no column groups."""


@dataclass(frozen=True)
class _Flown:
    """A counted episode and where it comes from: its run (by its place in the runs given) and its
    variant's place among the variants of the runs' configs (None: not listed there)."""

    episode: MeasuredEpisode
    run: int
    variant: int | None


def run_dirs(paths: Sequence[Path | str]) -> list[Path]:
    """The run directories ``paths`` stand for: a path with an ``episodes.jsonl`` is one; a folder without one
    stands for the folders in it that have one, by name (a record of several runs); anything else is kept as
    it is (its reader says what is missing)."""
    out: list[Path] = []
    for path in map(Path, paths):
        inner = [] if (path / EPISODES_FILE).is_file() or not path.is_dir() else sorted(path.iterdir())
        runs = [p for p in inner if (p / EPISODES_FILE).is_file()]
        out += runs or [path]
    return out


def _key(row: Episode) -> tuple[str, int, str]:
    cell = json.dumps(row.cell, sort_keys=True)
    return str(row.get("variant") or row.policy), int(row.seed), cell


def _variants(config: dict[str, Any]) -> list[str]:
    """The names of a run config's variants, in their order."""
    variants = config.get("variants") or []
    return [str(v.get("name") if isinstance(v, dict) else v) for v in variants]


def _collect(
    runs: Sequence[Path], sensors: str | None, per_run: bool
) -> tuple[list[_Flown], list[Path], list[str]]:
    """:func:`collect`'s episodes with their runs (merged by seed within each run when ``per_run``)."""
    from marl_land.config import SENSORS_SWEEP

    merged: dict[tuple[Any, ...], tuple[Path, _Flown]] = {}
    order: dict[str, int] = {}
    notes: list[str] = []
    dirs = run_dirs(runs)
    for index, run in enumerate(dirs):
        rows = read_episodes(run)
        if not rows:
            raise ValueError(f"table: {run}: no episodes.jsonl with episodes (is it a run directory?)")
        config = read_config(run) or {}
        for name in _variants(config):
            order.setdefault(name, len(order))
        run_sensors = str(((config.get("experiment") or {}).get("scenario") or {}).get("sensors", "world"))
        for row in rows:
            if isinstance(row, FailedEpisode):
                what = f"{row.policy} seed {row.seed}"
                notes.append(f"{run}: {what} failed (no metrics), not counted")
                continue
            flown = row.cell.get(SENSORS_SWEEP, run_sensors)
            if sensors is not None and flown != sensors:
                continue
            key = (index, *_key(row)) if per_run else _key(row)
            if key in merged:
                first_run, first = merged[key]
                same = {k: v for k, v in first.episode.items() if k not in VOLATILE} == {
                    k: v for k, v in row.items() if k not in VOLATILE
                }
                if not same:
                    raise ValueError(
                        f"table: {key[-3]} seed {key[-2]} is in {first_run} and {run} with different outcomes"
                    )
                continue
            merged[key] = (run, _Flown(row, index, order.get(str(row.get("variant") or row.policy))))
    return [flown for _, flown in merged.values()], dirs, notes


def collect(runs: Sequence[Path], sensors: str | None = None) -> tuple[Rows, list[str]]:
    """Every counted episode of ``runs`` (:func:`run_dirs`), merged by (variant, seed, cell); and notes on
    what was left out.

    :param sensors: only the episodes flown with this sensor setting (their sweep cell's ``sensors``, else
        their run's ``scenario.sensors``).
    :raises ValueError: a run without episodes, or one episode with different outcomes in two runs.
    """
    flown, _, notes = _collect(runs, sensors, per_run=False)
    return [f.episode for f in flown], notes


def _parse_by(by: str) -> list[str]:
    keys = [k.strip() for k in by.split(",")]
    for key in keys:
        if key.startswith("seeds:"):
            try:
                width = int(key.split(":", 1)[1])
            except ValueError:
                width = 0
            if width < 1:
                raise ValueError(f"table: --by seeds:N needs a positive N, got {key!r}")
        elif key not in ("policy", "cell", "run"):
            raise ValueError(
                f"table: --by must be policy, cell, run or seeds:N (or several, comma-separated), got {by!r}"
            )
    if len(set(keys)) < len(keys):
        raise ValueError(f"table: --by names a grouping twice: {by!r}")
    return keys


class _Namer:
    """Names and headers of the groups of one table's episodes, and their order."""

    def __init__(self, flown: list[_Flown], runs: list[Path], policies: Sequence[str], policy_header: str):
        self.runs = runs
        self.policy_header = policy_header
        cell_keys = sorted({k for f in flown for k in f.episode.cell})
        self.cell_key = cell_keys[0] if len(cell_keys) == 1 else None
        self.first_seed = min(f.episode.seed for f in flown)
        last = len(flown)
        # The order of policies and cells: the --policy list, else the first variant (config order) of each.
        self.policy_rank: dict[str, int] = {p: i for i, p in enumerate(policies)}
        self.cell_rank: dict[str, int] = {}
        for f in sorted(flown, key=lambda f: last if f.variant is None else f.variant):
            rank = last if f.variant is None else f.variant
            if not policies:
                self.policy_rank.setdefault(f.episode.policy, rank)
            self.cell_rank.setdefault(self._cell(f), rank)

    def _cell(self, f: _Flown) -> str:
        cell = f.episode.cell
        if self.cell_key is not None:
            return f"`{cell[self.cell_key]}`"
        return ", ".join(f"{k}={v}" for k, v in sorted(cell.items())) or "(no cell)"

    def _seed_range(self, key: str, f: _Flown) -> tuple[int, str]:
        width = int(key.split(":", 1)[1])
        lo = self.first_seed + (f.episode.seed - self.first_seed) // width * width
        return lo, f"seeds {lo}-{lo + width - 1}"

    def name(self, key: str, f: _Flown) -> str:
        if key == "policy":
            return f"`{f.episode.policy}`"
        if key == "cell":
            return self._cell(f)
        if key == "run":
            return f"`{self.runs[f.run].name}`"
        return self._seed_range(key, f)[1]

    def rank(self, key: str, f: _Flown) -> int:
        if key == "policy":
            return self.policy_rank.get(f.episode.policy, len(self.policy_rank))
        if key == "cell":
            return self.cell_rank[self._cell(f)]
        if key == "run":
            return f.run
        return self._seed_range(key, f)[0]

    def header(self, key: str) -> str:
        if key == "policy":
            return self.policy_header
        if key == "cell":
            return self.cell_key.rpartition(".")[2] if self.cell_key is not None else "cell"
        if key == "run":
            return "run"
        return "seeds"


def _grouped(flown: list[_Flown], keys: list[str], namer: _Namer) -> dict[tuple[str, ...], Rows]:
    """The episodes by the names of their ``keys``, groups in the order of the keys' ranks (then the
    variants', then the episodes')."""
    out: dict[tuple[str, ...], Rows] = {}
    appearance = {id(f): i for i, f in enumerate(flown)}

    def order(f: _Flown) -> tuple[Any, ...]:
        variant = len(flown) if f.variant is None else f.variant
        return (*(namer.rank(k, f) for k in keys), variant, appearance[id(f)])

    for f in sorted(flown, key=order):
        out.setdefault(tuple(namer.name(k, f) for k in keys), []).append(f.episode)
    return out


def group(rows: Rows, by: str = "policy") -> dict[tuple[str, ...], Rows]:
    """Episodes by ``policy`` (the compared agent's), ``cell`` (the sweep cell: its value where the sweep
    has one parameter, else ``name=value, ...``) or ``seeds:N`` (ranges of N seeds from the smallest), or
    by several of these (``policy,cell``), each key the tuple of the group's names; in the order they first
    appear (seed ranges ascending). ``run`` needs the runs: :func:`make_table`."""
    keys = _parse_by(by)
    if "run" in keys:
        raise ValueError("table: group() has no runs to group by; make_table() groups by run")
    flown = [_Flown(r, 0, None) for r in rows]
    return _grouped(flown, keys, _Namer(flown, [], [], "Level II"))


def make_table(
    runs: Sequence[Path],
    columns: str = "compare",
    by: str = "policy",
    sensors: str | None = None,
    policies: Sequence[str] = (),
    across: str | None = None,
) -> Table:
    """The table of ``runs`` (:func:`run_dirs`, :func:`collect`), rows by ``by`` (:func:`group`, or ``run``:
    each run directory its own rows, not merged with another's), with the ``columns`` preset (or names).

    :param policies: only these policies, their rows (or columns) in this order.
    :param across: one column group per policy, cell or run (each column group the preset's columns).
    :raises ValueError: an unknown preset, column or grouping, a policy with no episode, no episode left,
        or :func:`collect`'s errors.
    """
    names = preset_columns(columns)
    keys = _parse_by(by)
    if across is not None:
        if across not in ACROSS:
            raise ValueError(f"table: --across must be one of {', '.join(ACROSS)}, got {across!r}")
        if across in keys:
            raise ValueError(f"table: --across {across} is a row grouping too (--by {by})")
    flown, dirs, notes = _collect(runs, sensors, per_run="run" in keys or across == "run")
    if policies:
        missing = sorted(set(policies) - {f.episode.policy for f in flown})
        if missing:
            raise ValueError(f"table: no episode of {', '.join(missing)} in these runs")
        flown = [f for f in flown if f.episode.policy in policies]
    if not flown:
        raise ValueError("table: no episode to count" + (f" with --sensors {sensors}" if sensors else ""))
    namer = _Namer(flown, dirs, policies, GROUP_HEADERS.get(columns, "Level II"))
    across_names: tuple[str, ...] = ()
    if across is not None:
        ranked = sorted(flown, key=lambda f: namer.rank(across, f))
        across_names = tuple(dict.fromkeys(namer.name(across, f) for f in ranked))
    all_keys = keys + ([across] if across is not None else [])
    groups = _grouped(flown, all_keys, namer)
    return Table(tuple(namer.header(k) for k in keys), names, groups, notes, across_names)


def _markdown_row(cells: Sequence[str]) -> str:
    """``| a | b |``; an empty cell is ``| |``."""
    return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"


def _plain(name: str) -> str:
    return name.strip("`")


def _layout(table: Table) -> tuple[list[str], list[tuple[tuple[str, ...], list[Rows | None]]], list[str]]:
    """Column headers, rows (their names and, per column group, its episodes or None), column groups."""
    cols = [COLUMNS[c] for c in table.columns]
    if not table.across:
        return [c.header for c in cols], [(k, [v]) for k, v in table.groups.items()], [""]
    across = list(table.across)
    rows: dict[tuple[str, ...], dict[str, Rows]] = {}
    for key, episodes in table.groups.items():
        rows.setdefault(key[:-1], {})[key[-1]] = episodes
    joined = " · ".join(c.header for c in cols)
    headers = [f"{a}: {joined}" for a in across]
    return headers, [(k, [v.get(a) for a in across]) for k, v in rows.items()], across


def _texts(table: Table, parts: list[Rows | None]) -> list[str]:
    cols = [COLUMNS[c] for c in table.columns]
    if not table.across:
        rows = parts[0]
        assert rows is not None
        return [c.text(rows) for c in cols]
    return ["-" if rows is None else " · ".join(c.text(rows) for c in cols) for rows in parts]


def render(table: Table, fmt: str = "markdown") -> str:
    """``table`` as Markdown (the docs' form: a name part that repeats the row above is left blank), CSV
    (the texts) or JSON (the numbers and texts)."""
    headers, rows, across = _layout(table)
    cols = [COLUMNS[c] for c in table.columns]
    if fmt == "markdown":
        aligns = ["---"] * len(headers) if table.across else ["---:" if c.numeric else "---" for c in cols]
        lines = [
            _markdown_row([*table.group_headers, *headers]),
            _markdown_row(["---"] * len(table.group_headers) + aligns),
        ]
        above: tuple[str, ...] = ()
        for name, parts in rows:
            shown = [
                "" if name[: i + 1] == above[: i + 1] and i < len(name) - 1 else part
                for i, part in enumerate(name)
            ]
            above = name
            lines.append(_markdown_row([*shown, *_texts(table, parts)]))
        return "\n".join(lines) + "\n"
    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow([*table.group_headers, *headers])
        for name, parts in rows:
            writer.writerow([*map(_plain, name), *_texts(table, parts)])
        return buf.getvalue()
    if fmt == "json":

        def figures(episodes: Rows) -> dict[str, Any]:
            return {
                k: {"value": COLUMNS[k].value(episodes), "text": COLUMNS[k].text(episodes)}
                for k in table.columns
            }

        out_rows = []
        for name, parts in rows:
            row: dict[str, Any] = {
                "name": " / ".join(map(_plain, name)),
                "key": dict(zip(table.group_headers, map(_plain, name), strict=True)),
            }
            if table.across:
                row["across"] = {
                    _plain(a): None if episodes is None else figures(episodes)
                    for a, episodes in zip(across, parts, strict=True)
                }
            else:
                assert parts[0] is not None
                row.update(figures(parts[0]))
            out_rows.append(row)
        out = {"group": " / ".join(table.group_headers), "rows": out_rows, "notes": table.notes}
        return json.dumps(out, indent=1) + "\n"
    raise ValueError(f"table: --format must be one of {', '.join(FORMATS)}, got {fmt!r}")
