"""What a pure clock would do on a scenario: can a decision time that ignores Level I be safe there?

``marl-land table clock-bound RUN_DIR [RUN_DIR ...]``. A box-blind Level II can only commit at a time ``T``
it chose in advance. From the episodes of ``marl-land compare`` runs, :func:`clock_bound` takes Level I's
measured touch-down times (one per seed: the median over the agents that flew it, since Level I's flight
hardly depends on Level II's; a Level I never down counts as never) and, for a range of ``T``, the share of
seeds on which a Level II that commits at ``T`` would touch down while Level I still flew, and the share on
which it would not be down by the episode's limit. Its flight from the decision to its touch-down is taken as
measured: every decision-to-touch-down time of the learned deciders (policies starting ``level2_ppo_decide``)
in the same runs, each paired with every seed. If some ``T`` makes both shares small, the scenario cannot
show a box-blind agent touching down early more often than one that watches: waiting to ``T`` is safe there.

Every episode line of the runs counts (failed ones aside): the runs are not merged by seed, so give each
run once.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from marl_land.runner.rundir import is_failed, read_episodes
from marl_land.runner.table import run_dirs

__all__ = ["DECIDERS", "ClockBound", "clock_bound", "render_clock_bound"]

DECIDERS = "level2_ppo_decide"
"""The policies whose flights after their decisions are measured: those whose name starts with this."""


@dataclass(frozen=True)
class ClockBound:
    """:func:`clock_bound`'s figures (times in s)."""

    seeds: int
    max_time: float
    """The episodes' limit (the longest episode of the runs)."""
    level1_down: dict[str, float]
    """Level I's touch-down over the seeds: ``median``, ``p90``, ``p99``, ``latest`` (inf: never down)."""
    flights: int
    """Measured flights from a decision to the touch-down."""
    flight: dict[str, float]
    """Their ``median`` and ``p95``."""
    rows: list[dict[str, float]]
    """Per commit time ``t``: ``early`` (share of seed-flight pairs down while Level I flew) and ``late``
    (share not down by the limit)."""


def _percentiles(values: np.ndarray, q: Sequence[float]) -> np.ndarray:
    """``np.percentile`` (linear), where a never (inf) stands for a time later than any other: a percentile
    that reaches it is inf, not nan."""
    finite = values[np.isfinite(values)]
    latest = float(finite.max()) if finite.size else 0.0
    out = np.percentile(np.where(np.isinf(values), latest + 1.0, values), q)
    return np.where(out > latest, np.inf, out)  # beyond the latest touch-down: towards a never


def clock_bound(
    runs: Sequence[Path], deciders: str = DECIDERS, first: int = 40, step: int = 10
) -> ClockBound:
    """The clock bound of ``runs`` (run directories, or folders of them: :func:`~marl_land.runner.table.
    run_dirs`), for commit times ``first``, ``first + step``, ... up to the episodes' limit.

    :raises ValueError: a run without episodes, or no learned decision that landed in the runs.
    """
    level1_down: dict[int, list[float]] = defaultdict(list)
    flights: list[float] = []
    max_time: float | None = None
    for run in run_dirs(runs):
        rows = read_episodes(run)
        if not rows:
            raise ValueError(f"clock-bound: {run}: no episodes.jsonl with episodes")
        for row in rows:
            if is_failed(row):
                continue
            max_time = row["sim_time_s"] if max_time is None else max(max_time, row["sim_time_s"])
            # Level I never down: every clock touches down while it flies (an infinite touch-down time).
            level1_down[row["seed"]].append(row["level1_landed_at_s"] if row["level1_landed"] else np.inf)
            if str(row["policy"]).startswith(deciders) and row["level2_landed"] and row.get("decision_at_s"):
                flights.append(row["level2_landed_at_s"] - row["decision_at_s"])
    if not level1_down or not flights or max_time is None:
        raise ValueError(f"clock-bound: no episodes, or no {deciders}* decision that landed, in these runs")
    seeds = sorted(level1_down)
    down = np.array([np.median(level1_down[s]) for s in seeds])
    flight = np.array(flights)
    q = _percentiles(down, [50, 90, 99, 100])
    table = []
    for t in range(first, int(max_time) + 1, step):
        l2_down = t + flight[None, :]
        table.append(
            {
                "t": float(t),
                "early": float(np.mean(l2_down < down[:, None])),
                "late": float(np.mean(l2_down > max_time)),  # the same for every seed
            }
        )
    return ClockBound(
        seeds=len(seeds),
        max_time=float(max_time),
        level1_down=dict(zip(("median", "p90", "p99", "latest"), map(float, q), strict=True)),
        flights=len(flight),
        flight={"median": float(np.median(flight)), "p95": float(np.percentile(flight, 95))},
        rows=table,
    )


def render_clock_bound(bound: ClockBound, fmt: str = "markdown") -> str:
    """The bound as two lines and a Markdown table (``markdown``), or its figures as JSON (``json``;
    an infinite time is null)."""
    if fmt == "json":

        def finite(x: Any) -> Any:
            return None if isinstance(x, float) and not np.isfinite(x) else x

        data = {
            "seeds": bound.seeds,
            "max_time_s": bound.max_time,
            "level1_down_s": {k: finite(v) for k, v in bound.level1_down.items()},
            "flights": bound.flights,
            "flight_s": bound.flight,
            "rows": bound.rows,
        }
        return json.dumps(data, indent=1) + "\n"
    if fmt != "markdown":
        raise ValueError(f"clock-bound: --format must be markdown or json, got {fmt!r}")
    q, f = bound.level1_down, bound.flight
    lines = [
        f"{bound.seeds} seeds; episodes end at {bound.max_time:.0f} s",
        f"Level I down (s): median {q['median']:.1f}, 90 % {q['p90']:.1f}, 99 % {q['p99']:.1f}, latest "
        f"{q['latest']:.1f}; flight after the decision (s, {bound.flights} measured): median "
        f"{f['median']:.1f}, 95 % {f['p95']:.1f}",
        "| commit at T | L2 down while L1 flew | L2 not down by the limit |",
        "| ---: | ---: | ---: |",
        *(f"| {row['t']:.0f} s | {row['early']:.3f} | {row['late']:.3f} |" for row in bound.rows),
    ]
    return "\n".join(lines) + "\n"
