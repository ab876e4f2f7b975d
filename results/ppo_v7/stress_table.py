"""The README's "Under stress" columns from the ``episodes.jsonl`` of ``marl-land compare`` runs.

    python results/ppo_v7/stress_table.py results/compare_stress_v7 results/compare_stress_v8

One row per policy, over every episode of the runs given (Wilson 95 % intervals): success, Level II down while
Level I flew, contact, premature decision, the median decision time after Level I's touch-down (over the
episodes with both), never landed, landed off its zone, and the mean time to both down over the successes.
An agent that never decides (no avoidance) shows "-" for its decisions. A failed episode (``"failed": true``:
its worker died) has no metrics; it is named on stderr and not counted.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from marl_land.runner.report import rate_text
from marl_land.runner.rundir import is_failed, read_episodes


def main(runs: list[Path]) -> None:
    by_policy: dict[str, list[dict]] = defaultdict(list)
    for run in runs:
        rows = read_episodes(run)
        if not rows:
            sys.exit(f"stress_table: {run}: no episodes.jsonl with episodes")
        for row in rows:
            if is_failed(row):  # a dead worker's line has no metrics: fly it again (--retry-failed)
                print(f"{run}: {row['policy']} seed {row['seed']} failed, not counted", file=sys.stderr)
                continue
            by_policy[row["policy"]].append(row)
    print(
        "| Level II agent | success | L2 down while L1 flew | contact | premature decision "
        "| decision after L1 down, median (episodes) | L2 never landed | L2 off its zone "
        "| both down (successes), mean | episodes (seeds) |"
    )
    print("| --- | --- | --- | --- | --- | ---: | ---: | ---: | ---: | --- |")
    for policy, rows in by_policy.items():
        n = len(rows)

        premature = [r["decision_latency_s"] is not None and r["decision_latency_s"] < 0 for r in rows]
        latency = [r["decision_latency_s"] for r in rows if r["decision_latency_s"] is not None]
        both = [max(r["level1_landed_at_s"], r["level2_landed_at_s"]) for r in rows if r["success"]]
        seeds = sorted(r["seed"] for r in rows)
        print(
            f"| `{policy}` | {rate_text([r['success'] for r in rows])} "
            f"| {rate_text([r['lower_first'] for r in rows])} "
            f"| {sum(r['contact'] for r in rows)} | {rate_text(premature) if latency else '-'} "
            f"| {f'{np.median(latency):.1f} s ({len(latency)})' if latency else '-'} "
            f"| {sum(not r['level2_landed'] for r in rows)} "
            f"| {sum(r['level2_landed'] and not r['level2_on_target'] for r in rows)} "
            # No success, no time to both down: a dash, not the mean of nothing.
            f"| {f'{np.mean(both):.1f} s' if both else '-'} | {n} ({seeds[0]}-{seeds[-1]}) |"
        )


if __name__ == "__main__":
    main([Path(p) for p in sys.argv[1:]])
