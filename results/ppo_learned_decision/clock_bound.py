"""What a pure clock would do on a scenario: can any decision time that ignores Level I be safe there?

    python results/ppo_v7/clock_bound.py results/compare_stress_v8 results/compare_stress_v9 \
        results/compare_stress_v10 results/compare_stress_v12 results/compare_stress_v13
    python results/ppo_v7/clock_bound.py results/compare_late_v1

A box-blind Level II can only commit at a time ``T`` it chose in advance. Given the ``episodes.jsonl`` of
``marl-land compare`` runs, this prints Level I's measured touch-down times (one per seed: the median over the
agents that flew it, since Level I's flight hardly depends on Level II's) and, for a range of ``T``, the share
of seeds on which a Level II that commits at ``T`` would touch down while Level I still flew, and the share
on which it would not be down by the episode's limit. Its flight from the decision to touch-down is taken as
measured: every decision-to-touch-down time of the learned deciders (``level2_ppo_decide*``) in the same
runs, each paired with every seed. If some ``T`` makes both shares small, the scenario cannot show a
box-blind agent touching down early more often than one that watches: waiting to ``T`` is safe there.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from marl_land.runner.rundir import is_failed, read_episodes


def main(runs: list[Path]) -> None:
    level1_down: dict[int, list[float]] = defaultdict(list)
    flights: list[float] = []
    max_time: float | None = None
    for run in runs:
        rows = read_episodes(run)
        if not rows:
            sys.exit(f"clock_bound: {run}: no episodes.jsonl with episodes")
        for row in rows:
            if is_failed(row):
                continue
            max_time = row["sim_time_s"] if max_time is None else max(max_time, row["sim_time_s"])
            # Level I never down: every clock touches down while it flies (an infinite touch-down time).
            level1_down[row["seed"]].append(row["level1_landed_at_s"] if row["level1_landed"] else np.inf)
            if (
                row["policy"].startswith("level2_ppo_decide")
                and row["level2_landed"]
                and row["decision_at_s"]
            ):
                flights.append(row["level2_landed_at_s"] - row["decision_at_s"])
    if not level1_down or not flights or max_time is None:
        sys.exit("clock_bound: no episodes, or no learned decision that landed, in these runs")
    seeds = sorted(level1_down)
    down = np.array([np.median(level1_down[s]) for s in seeds])
    flight = np.array(flights)
    q = np.percentile(down, [50, 90, 99, 100])
    print(f"{len(seeds)} seeds; episodes end at {max_time:.0f} s")
    print(
        f"Level I down (s): median {q[0]:.1f}, 90 % {q[1]:.1f}, 99 % {q[2]:.1f}, latest {q[3]:.1f}; "
        f"flight after the decision (s, {len(flight)} measured): median {np.median(flight):.1f}, "
        f"95 % {np.percentile(flight, 95):.1f}"
    )
    print("| commit at T | L2 down while L1 flew | L2 not down by the limit |")
    print("| ---: | ---: | ---: |")
    for t in range(40, int(max_time) + 1, 10):
        l2_down = t + flight[None, :]
        early = np.mean(l2_down < down[:, None])
        late = np.mean(l2_down > max_time)  # the same for every seed
        print(f"| {t} s | {early:.3f} | {late:.3f} |")


if __name__ == "__main__":
    main([Path(p) for p in sys.argv[1:]])
