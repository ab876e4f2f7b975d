"""Comparison tables from run directories: ``marl-land table RUN_DIR [RUN_DIR ...]``.

The tables the README and the docs show, rebuilt from the records (``episodes.jsonl`` of ``marl-land run`` /
``compare`` run directories, e.g. under ``results/``) instead of typed by hand. Several runs of the same
experiment are merged by seed: an episode (the same variant, seed and sweep cell) found in two runs counts
once when both say the same, and is an error when they do not. Failed episodes (a dead worker, an exception:
no metrics) are not counted; they are named in :attr:`Table.notes`.

Rows are groups (:func:`group`): per policy (the default), per sweep cell, or per range of seeds. Columns come
in presets (:data:`PRESETS`): ``compare`` (``compare_level2``'s table) and ``stress`` (the "Under stress"
tables). Rates carry Wilson 95 % intervals (:func:`~marl_land.runner.report.rate_text`); times are seconds,
separations metres. :func:`render` writes Markdown, CSV or JSON (with the numbers, not only their text).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from marl_land.runner.episode_record import Episode, FailedEpisode, MeasuredEpisode
from marl_land.runner.report import both_landed_at_s, rate_figures, rate_text
from marl_land.runner.rundir import read_config, read_episodes

__all__ = ["COLUMNS", "FORMATS", "PRESETS", "Column", "Table", "collect", "group", "make_table", "render"]

FORMATS = ("markdown", "csv", "json")
VOLATILE = ("wall_time_s", "provenance", "episode")
"""Keys of an episode line that may differ between two runs of the same episode."""

Rows = list[MeasuredEpisode]


@dataclass(frozen=True)
class Column:
    """One column: its header, Markdown alignment and what it shows of a group's episodes."""

    header: str
    value: Callable[[Rows], Any]
    """The figure (JSON): a rate's :func:`~marl_land.runner.report.rate_figures`, a count, a mean, or None."""
    text: Callable[[Rows], str]
    """The figure as the docs print it."""
    numeric: bool = False
    """Right-aligned in Markdown."""


def _premature(rows: Rows) -> list[bool]:
    return [(d := r.decision_latency_s) is not None and d < 0 for r in rows]


def _decides(rows: Rows) -> bool:
    return any(r.decision_latency_s is not None for r in rows)


def _latencies(rows: Rows) -> list[float]:
    return [d for r in rows if (d := r.decision_latency_s) is not None]


def _both_down(rows: Rows) -> list[float]:
    """Time until both are down, over the successes (in which both are), s."""
    return [t for r in rows if r.success and (t := both_landed_at_s(r)) is not None]


def _seeds(rows: Rows) -> str:
    seeds = sorted(r.seed for r in rows)
    return f"{len(rows)} ({seeds[0]}-{seeds[-1]})"


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _never(rows: Rows) -> int:
    return sum(not r.landed("level2") for r in rows)


def _off_zone(rows: Rows) -> int:
    return sum(r.landed("level2") and not r.on_target("level2") for r in rows)


def _flags(flag: Callable[[MeasuredEpisode], bool]) -> Callable[[Rows], list[bool]]:
    return lambda rows: [bool(flag(r)) for r in rows]


def _rate_column(
    header: str, flags: Callable[[Rows], list[bool]], when: Callable[[Rows], bool] | None = None
) -> Column:
    """A rate with its Wilson interval; ``-`` (None) where ``when`` says the group has none."""

    def shown(rows: Rows) -> bool:
        return when is None or when(rows)

    return Column(
        header,
        lambda rows: rate_figures(flags(rows)) if shown(rows) else None,
        lambda rows: rate_text(flags(rows)) if shown(rows) else "-",
    )


def _count_column(header: str, count: Callable[[Rows], int], numeric: bool = False) -> Column:
    return Column(header, count, lambda rows: str(count(rows)), numeric)


def _separation(rows: Rows) -> dict[str, float | None]:
    seps = [s for r in rows if (s := r.min_separation_m) is not None]
    return {"mean": _mean(seps), "worst": min(seps)}


def _separation_text(rows: Rows) -> str:
    sep = _separation(rows)
    return f"{sep['mean']:.2f} / {sep['worst']:.2f}"


def _decision_after(rows: Rows) -> dict[str, Any] | None:
    late = _latencies(rows)
    return {"median": float(np.median(late)), "n": len(late)} if late else None


def _decision_after_text(rows: Rows) -> str:
    after = _decision_after(rows)
    return "-" if after is None else f"{after['median']:.1f} s ({after['n']})"


def _mean_text(values: Callable[[Rows], list[float]], unit: str = "") -> Callable[[Rows], str]:
    def text(rows: Rows) -> str:
        mean = _mean(values(rows))
        return "-" if mean is None else f"{mean:.1f}{unit}"

    return text


def _waits(rows: Rows) -> list[float]:
    return [r.level2_waiting_s for r in rows]


COLUMNS: dict[str, Column] = {
    "success": _rate_column("success", _flags(lambda r: r.success)),
    "contact": _count_column("contact", lambda rows: sum(r.contact for r in rows)),
    "premature": _rate_column("premature decision", _premature, _decides),
    "lower_first": _rate_column("L2 down while L1 flew", _flags(lambda r: r.lower_first)),
    "never_landed": _count_column("never landed", _never, numeric=True),
    "L2_never_landed": _count_column("L2 never landed", _never, numeric=True),
    "off_zone": _count_column("off its zone", _off_zone, numeric=True),
    "L2_off_zone": _count_column("L2 off its zone", _off_zone, numeric=True),
    "both_down": Column(
        "both down (s), mean", lambda rows: _mean(_both_down(rows)), _mean_text(_both_down), numeric=True
    ),
    "both_down_successes": Column(
        "both down (successes), mean",
        lambda rows: _mean(_both_down(rows)),
        _mean_text(_both_down, " s"),
        numeric=True,
    ),
    "separation": Column("min sep. (m), mean / worst", _separation, _separation_text, numeric=True),
    "waiting": Column(
        "L2 waiting (s), mean", lambda rows: _mean(_waits(rows)), _mean_text(_waits), numeric=True
    ),
    "decision_after": Column(
        "decision after L1 down, median (episodes)", _decision_after, _decision_after_text, numeric=True
    ),
    "episodes": Column("episodes (seeds)", lambda rows: sorted(r.seed for r in rows), _seeds),
}
"""Every column :func:`make_table` knows, by name."""

PRESETS: dict[str, tuple[str, ...]] = {
    "compare": (
        "success", "contact", "premature", "lower_first", "never_landed", "off_zone", "both_down",
        "separation", "waiting", "episodes",
    ),
    "stress": (
        "success", "lower_first", "contact", "premature", "decision_after", "L2_never_landed", "L2_off_zone",
        "both_down_successes", "episodes",
    ),
}  # fmt: skip
"""Column sets: ``compare`` is ``compare_level2``'s table, ``stress`` the "Under stress" tables."""
GROUP_HEADERS = {"compare": "Level II", "stress": "Level II agent"}


@dataclass
class Table:
    """A table: its group header, its columns and each group's episodes; :attr:`notes`: what was left out."""

    group_header: str
    columns: tuple[str, ...]
    groups: dict[str, Rows]
    notes: list[str] = field(default_factory=list)


def _key(row: Episode) -> tuple[str, int, str]:
    cell = json.dumps(row.cell, sort_keys=True)
    return str(row.get("variant") or row.policy), int(row.seed), cell


def collect(runs: Sequence[Path], sensors: str | None = None) -> tuple[Rows, list[str]]:
    """Every counted episode of ``runs``, merged by (variant, seed, cell); and notes on what was left out.

    :param sensors: only the episodes flown with this sensor setting (their sweep cell's ``sensors``, else
        their run's ``scenario.sensors``).
    :raises ValueError: a run without episodes, or one episode with different outcomes in two runs.
    """
    from marl_land.config import SENSORS_SWEEP

    merged: dict[tuple[str, int, str], tuple[Path, MeasuredEpisode]] = {}
    notes: list[str] = []
    for run in runs:
        rows = read_episodes(Path(run))
        if not rows:
            raise ValueError(f"table: {run}: no episodes.jsonl with episodes (is it a run directory?)")
        config = read_config(Path(run)) or {}
        run_sensors = str(((config.get("experiment") or {}).get("scenario") or {}).get("sensors", "world"))
        for row in rows:
            if isinstance(row, FailedEpisode):
                what = f"{row.policy} seed {row.seed}"
                notes.append(f"{run}: {what} failed (no metrics), not counted")
                continue
            flown = row.cell.get(SENSORS_SWEEP, run_sensors)
            if sensors is not None and flown != sensors:
                continue
            key = _key(row)
            if key in merged:
                first_run, first = merged[key]
                same = {k: v for k, v in first.items() if k not in VOLATILE} == {
                    k: v for k, v in row.items() if k not in VOLATILE
                }
                if not same:
                    raise ValueError(
                        f"table: {key[0]} seed {key[1]} is in {first_run} and {run} with different outcomes"
                    )
                continue
            merged[key] = (Path(run), row)
    return [row for _, row in merged.values()], notes


def group(rows: Rows, by: str = "policy") -> dict[str, Rows]:
    """Episodes by ``policy`` (the compared agent's), ``cell`` (the sweep cell) or ``seeds:N`` (ranges of N
    seeds from the smallest), in the order they first appear (seed ranges ascending)."""
    out: dict[str, Rows] = {}
    if by.startswith("seeds:"):
        try:
            width = int(by.split(":", 1)[1])
        except ValueError:
            width = 0
        if width < 1:
            raise ValueError(f"table: --by seeds:N needs a positive N, got {by!r}")
        first = min(r.seed for r in rows)
        for r in sorted(rows, key=lambda r: r.seed):
            lo = first + (r.seed - first) // width * width
            out.setdefault(f"seeds {lo}-{lo + width - 1}", []).append(r)
        return out
    for r in rows:
        if by == "policy":
            name = f"`{r.policy}`"
        elif by == "cell":
            name = ", ".join(f"{k}={v}" for k, v in sorted(r.cell.items())) or "(no cell)"
        else:
            raise ValueError(f"table: --by must be policy, cell or seeds:N, got {by!r}")
        out.setdefault(name, []).append(r)
    return out


def make_table(
    runs: Sequence[Path], columns: str = "compare", by: str = "policy", sensors: str | None = None
) -> Table:
    """The table of ``runs`` (:func:`collect`, :func:`group`) with the ``columns`` preset.

    :raises ValueError: an unknown preset or grouping, no episode left, or :func:`collect`'s errors.
    """
    if columns not in PRESETS:
        raise ValueError(f"table: --columns must be one of {', '.join(PRESETS)}, got {columns!r}")
    rows, notes = collect(runs, sensors)
    if not rows:
        raise ValueError("table: no episode to count" + (f" with --sensors {sensors}" if sensors else ""))
    return Table(GROUP_HEADERS[columns], PRESETS[columns], group(rows, by), notes)


def render(table: Table, fmt: str = "markdown") -> str:
    """``table`` as Markdown (the docs' form), CSV (the texts) or JSON (the numbers and texts)."""
    cols = [COLUMNS[c] for c in table.columns]
    if fmt == "markdown":
        lines = [
            "| " + " | ".join([table.group_header, *(c.header for c in cols)]) + " |",
            "| " + " | ".join(["---", *("---:" if c.numeric else "---" for c in cols)]) + " |",
        ]
        for name, rows in table.groups.items():
            lines.append("| " + " | ".join([name, *(c.text(rows) for c in cols)]) + " |")
        return "\n".join(lines) + "\n"
    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow([table.group_header, *(c.header for c in cols)])
        for name, rows in table.groups.items():
            writer.writerow([name.strip("`"), *(c.text(rows) for c in cols)])
        return buf.getvalue()
    if fmt == "json":
        out = {
            "group": table.group_header,
            "rows": [
                {
                    "name": name.strip("`"),
                    **{
                        k: {"value": COLUMNS[k].value(rows), "text": COLUMNS[k].text(rows)}
                        for k in table.columns
                    },
                }
                for name, rows in table.groups.items()
            ],
            "notes": table.notes,
        }
        return json.dumps(out, indent=1) + "\n"
    raise ValueError(f"table: --format must be one of {', '.join(FORMATS)}, got {fmt!r}")
