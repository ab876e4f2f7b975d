"""The columns of ``marl-land table`` (:mod:`marl_land.runner.table`): what each shows of a group of episodes.

A :class:`Column` has a header, a figure (for JSON: a rate's :func:`~marl_land.runner.report.rate_figures`,
a count, a mean) and its text as the docs print it. :data:`COLUMNS` names every column, :data:`PRESETS` the
column sets of the docs' tables; :func:`preset_columns` reads ``--columns``. Rates carry Wilson 95 %
intervals (:func:`~marl_land.runner.report.rate_text`); times are seconds, separations metres; "Level II" is
the focus drone (the compared agent's), "Level I" the highest-priority drone.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from marl_land.runner.episode_record import MeasuredEpisode
from marl_land.runner.report import both_landed_at_s, rate_figures, rate_text, wilson

__all__ = ["COLUMNS", "GROUP_HEADERS", "PRESETS", "Column", "Rows", "preset_columns"]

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


def _both_landed(rows: Rows) -> list[float]:
    """Time until both are down, over the episodes in which both landed (on their sites or not), s."""
    return [t for r in rows if (t := both_landed_at_s(r)) is not None]


def _level2_down(rows: Rows) -> list[float]:
    """Level II's touch-down, over the episodes in which it landed, s."""
    return [t for r in rows if (t := r.landed_at_s("level2")) is not None]


def _seeds(rows: Rows) -> str:
    seeds = sorted(r.seed for r in rows)
    return f"{len(rows)} ({seeds[0]}-{seeds[-1]})"


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _never(rows: Rows) -> int:
    return sum(not r.landed("level2") for r in rows)


def _never_level3(rows: Rows) -> int:
    return sum(not r.landed("level3") for r in rows)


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


def _bound(x: float) -> str:
    """An interval's bound at 2 decimals, or 3 where 2 would print a bound that is not 0 as ``0.00`` (a
    bound under 0.0005, Wilson's lower bound of no success among them, prints as ``0.00``)."""
    return f"{x:.3f}" if 0.0005 <= x < 0.005 else f"{x:.2f}"


def _counted(flags: Callable[[Rows], list[bool]], of: bool, interval: bool) -> Callable[[Rows], str]:
    """``k``, ``k/n``, ``k [lo, hi]`` or ``k/n [lo, hi]`` (Wilson 95 %) of a group's flags."""

    def text(rows: Rows) -> str:
        values = flags(rows)
        k, n = sum(values), len(values)
        out = f"{k}/{n}" if of else f"{k}"
        if interval:
            lo, hi = wilson(k, n)
            out += f" [{_bound(lo)}, {_bound(hi)}]"
        return out

    return text


def _count_of_column(
    header: str, flags: Callable[[Rows], list[bool]], of: bool = True, interval: bool = False
) -> Column:
    """A count of episodes, ``k/n`` (``of``) or ``k``, with its Wilson interval where ``interval``."""
    return Column(header, lambda rows: rate_figures(flags(rows)), _counted(flags, of, interval))


def _separation(rows: Rows) -> dict[str, float | None]:
    seps = [s for r in rows if (s := r.min_separation_m) is not None]
    return {"mean": _mean(seps), "worst": min(seps) if seps else None}


def _separation_text(rows: Rows) -> str:
    sep = _separation(rows)
    if sep["mean"] is None or sep["worst"] is None:
        return "-"
    return f"{sep['mean']:.2f} / {sep['worst']:.2f}"


def _closest(rows: Rows) -> float | None:
    seps = [s for r in rows if (s := r.min_separation_m) is not None]
    return min(seps) if seps else None


def _closest_text(rows: Rows) -> str:
    closest = _closest(rows)
    return "-" if closest is None else f"{closest:.2f} m"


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


def _mean_column(header: str, values: Callable[[Rows], list[float]], unit: str = "") -> Column:
    return Column(header, lambda rows: _mean(values(rows)), _mean_text(values, unit), numeric=True)


def _waits(rows: Rows) -> list[float]:
    return [r.level2_waiting_s for r in rows]


def _oracle(rows: Rows) -> bool:
    """The group's policy scored true boxes, not a detector's: frames were scored, yet every line says that
    no YOLO detector ran (``detector_backend`` null; lines older than that key are not taken for one)."""
    return (
        all("detector_backend" in r and r.detector_backend is None for r in rows)
        and sum(r.detector.frames for r in rows) > 0
    )


def _recall(rows: Rows) -> dict[str, Any] | None:
    """The detector's recall over the group's frames: hits / (hits + misses), pooled; None where no frame
    had Level I's true box in view (no detector ran: no avoidance)."""
    hits = sum(r.detector.hits for r in rows)
    misses = sum(r.detector.misses for r in rows)
    if hits + misses == 0:
        return None
    return {"recall": hits / (hits + misses), "hits": hits, "misses": misses, "oracle": _oracle(rows)}


def _recall_text(rows: Rows) -> str:
    recall = _recall(rows)
    if recall is None:
        return "-"
    return "(oracle)" if recall["oracle"] else f"{recall['recall']:.2f}"


COLUMNS: dict[str, Column] = {
    "success": _rate_column("success", _flags(lambda r: r.success)),
    "contact": _count_column("contact", lambda rows: sum(r.contact for r in rows)),
    "premature": _rate_column("premature decision", _premature, _decides),
    "lower_first": _rate_column("L2 down while L1 flew", _flags(lambda r: r.lower_first)),
    "never_landed": _count_column("never landed", _never, numeric=True),
    "L2_never_landed": _count_column("L2 never landed", _never, numeric=True),
    "off_zone": _count_column("off its zone", _off_zone, numeric=True),
    "L2_off_zone": _count_column("L2 off its zone", _off_zone, numeric=True),
    "both_down": _mean_column("both down (s), mean", _both_down),
    "both_down_successes": _mean_column("both down (successes), mean", _both_down, " s"),
    "separation": Column("min sep. (m), mean / worst", _separation, _separation_text, numeric=True),
    "waiting": _mean_column("L2 waiting (s), mean", _waits),
    "decision_after": Column(
        "decision after L1 down, median (episodes)", _decision_after, _decision_after_text, numeric=True
    ),
    "episodes": Column("episodes (seeds)", lambda rows: sorted(r.seed for r in rows), _seeds),
    # The faults table: counts of the cell's episodes.
    "contact_of": _count_of_column("contact", _flags(lambda r: r.contact)),
    "lower_first_of": _count_of_column("L2 down first", _flags(lambda r: r.lower_first)),
    "crashed_of": _count_of_column("L2 crashed", _flags(lambda r: r.crashed("level2"))),
    "success_of": _count_of_column("success (95 % CI)", _flags(lambda r: r.success), interval=True),
    "both_landed": _mean_column("both down, s", _both_landed),
    # The sensors table.
    "L2_down": _mean_column("L2 down (s), mean", _level2_down),
    "recall": Column("detector recall", _recall, _recall_text, numeric=True),
    # The N-drone table: every pair, every drone.
    "every_on_site": _count_column(
        "every drone on its site", lambda rows: sum(r.all_on_target for r in rows), numeric=True
    ),
    "lower_first_count": _count_of_column(
        "any lower drone down first (95 % CI)", _flags(lambda r: r.lower_first), of=False, interval=True
    ),
    "closest_pair": Column("closest pair", _closest, _closest_text, numeric=True),
    "L3_never_landed": _count_column("Level III never lands", _never_level3, numeric=True),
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
    "faults": ("contact_of", "lower_first_of", "crashed_of", "success_of", "both_landed"),
    "sensors": ("success", "never_landed", "off_zone", "L2_down", "waiting", "recall"),
    "three_drones": (
        "episodes", "every_on_site", "lower_first_count", "contact", "closest_pair", "L3_never_landed",
    ),
}  # fmt: skip
"""Column sets: ``compare`` is ``compare_level2``'s table, ``stress`` the "Under stress" tables, ``faults``,
``sensors`` and ``three_drones`` those of ``docs/experiments/faults.md``, ``sensors.md`` and
``three-drones.md``."""
GROUP_HEADERS = {"stress": "Level II agent"}
"""The header of a policy's name, by preset (others: ``Level II``)."""


def preset_columns(columns: str) -> tuple[str, ...]:
    """A preset's columns, or the column names of a comma-separated list."""
    if columns in PRESETS:
        return PRESETS[columns]
    names = tuple(c.strip() for c in columns.split(","))
    unknown = [c for c in names if c not in COLUMNS]
    if unknown:
        raise ValueError(
            f"table: --columns must be a preset ({', '.join(PRESETS)}) or column names among "
            f"{', '.join(COLUMNS)}; unknown: {', '.join(unknown)}"
        )
    return names
