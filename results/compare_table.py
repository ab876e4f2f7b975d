"""The README's ``compare_level2`` table from the ``episodes.jsonl`` of ``marl-land compare`` runs.

    python results/compare_table.py results/compare_level2_v5 [--sensors documented]

One row per policy over every episode of the runs given (with ``--sensors``, only the episodes flown with
that sensor setting: a sweep's cell or the run's scenario), Wilson 95 % intervals: success, contact,
premature decision (a decision before Level I's touch-down), Level II down while Level I flew, never
landed, landed off its zone, the mean time until both are down (successes), the minimum separation (mean
and worst) and the mean time Level II waited; then the episodes and their seeds.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from marl_land.config import SENSOR_SETTINGS, SENSORS_SWEEP
from marl_land.runner.report import rate_text


def _run_sensors(run: Path) -> str:
    """The sensor setting of a run's scenario (its ``config.yaml``)."""
    config = yaml.safe_load((run / "config.yaml").read_text())
    return str(config["experiment"].get("scenario", {}).get("sensors", "world"))


def main(runs: list[Path], sensors: str | None) -> None:
    by_policy: dict[str, list[dict]] = defaultdict(list)
    for run in runs:
        scenario_sensors = _run_sensors(run) if sensors is not None else None
        for line in (run / "episodes.jsonl").read_text().splitlines():
            row = json.loads(line)
            # The setting an episode flew with: its sweep cell's, else its run's scenario's.
            flown = (row.get("cell") or {}).get(SENSORS_SWEEP, scenario_sensors)
            if "error_type" in row or (sensors is not None and flown != sensors):
                continue  # failed episodes (flown again by --retry-failed) and the other sensor cell
            by_policy[row["policy"]].append(row)
    print(
        "| Level II | success | contact | premature decision | L2 down while L1 flew | never landed "
        "| off its zone | both down (s), mean | min sep. (m), mean / worst | L2 waiting (s), mean "
        "| episodes (seeds) |"
    )
    print("| --- | --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |")
    for policy, rows in by_policy.items():
        decides = any(r["decision_latency_s"] is not None for r in rows)
        premature = [r["decision_latency_s"] is not None and r["decision_latency_s"] < 0 for r in rows]
        both = [max(r["level1_landed_at_s"], r["level2_landed_at_s"]) for r in rows if r["success"]]
        sep = [r["min_separation_m"] for r in rows]
        seeds = sorted(r["seed"] for r in rows)
        print(
            f"| `{policy}` | {rate_text([r['success'] for r in rows])} | {sum(r['contact'] for r in rows)} "
            f"| {rate_text(premature) if decides else '-'} | {rate_text([r['lower_first'] for r in rows])} "
            f"| {sum(not r['level2_landed'] for r in rows)} "
            f"| {sum(r['level2_landed'] and not r['level2_on_target'] for r in rows)} "
            f"| {np.mean(both):.1f} | {np.mean(sep):.2f} / {min(sep):.2f} "
            f"| {np.mean([r['level2_waiting_s'] for r in rows]):.1f} | {len(rows)} ({seeds[0]}-{seeds[-1]}) |"
        )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--sensors", choices=SENSOR_SETTINGS)
    args = ap.parse_args()
    main(args.runs, args.sensors)
