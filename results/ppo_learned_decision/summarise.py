"""Summarise the emulated evaluations of results/ppo_v7 (the learned decision and its ablation).

    python results/ppo_v7/summarise.py            # every eval_*.json here

Per file: counts of 40 with Wilson 95 % intervals, Level II's mean touch-down, the decision's latency after
Level I's touch-down (where Level I landed first) and how Level II's touch-down follows Level I's (slope, r).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from marl_land.runner.report import wilson


def main(paths: list[Path]) -> None:
    for path in paths:
        d = json.loads(path.read_text())
        rows = d["per_episode"]
        n = len(rows)

        def count(key: str, rows: list[dict] = rows) -> str:
            k = sum(bool(r[key]) for r in rows)
            lo, hi = wilson(k, len(rows))
            return f"{k} [{lo:.2f}, {hi:.2f}]"

        latency = [
            r["decision_s"] - r["level1_landed_s"]
            for r in rows
            if r["decision_s"] is not None and r["level1_landed_s"] is not None
        ]
        l2 = [r["level2_landed_s"] for r in rows if r["level2_landed_s"] is not None]
        lat = (
            f"median {np.median(latency):.1f} s (range {min(latency):.1f} to {max(latency):.1f})"
            if latency
            else "-"
        )
        print(
            f"{path.stem}: n {n}, success {count('success')}, L2 first {count('level2_first')}, "
            f"premature {count('premature')}, contact {count('collision')}, on target "
            f"{sum(r['level2_on_target'] for r in rows)}, "
            f"never landed {sum(not r['level2_landed'] for r in rows)}, "
            f"L2 touch-down mean {np.mean(l2):.1f} s, decision after L1 down: {lat}, "
            f"slope {d['landing_time_slope']} (r {d['landing_time_r']}), wall {d['wall_time_s']} s"
        )


if __name__ == "__main__":
    here = Path(__file__).parent
    main([Path(p) for p in sys.argv[1:]] or sorted(here.glob("eval_*.json")))
