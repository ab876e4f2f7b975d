"""Policies side by side: a bar or box plot per metric and a short written reading of the result.

``marl-land compare NAME|PATH`` runs an experiment whose ``agents.level_2`` lists several agent files (each
flown on the same seeds and scenarios, see :mod:`marl_land.runner.experiment`) and adds to the run
directory ``plots/compare__<metric>.png`` and a "Comparison" section in ``summary.md``. Rates are drawn as
bars with their Wilson 95 % intervals, per-episode quantities as box plots over the episodes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from marl_land.runner.episode_record import MeasuredEpisode, parse_episodes
from marl_land.runner.report import both_landed_at_s, landing_pairs

RATES = ("success_rate", "collision_rate", "premature_rate", "level2_first_rate")
DISTRIBUTIONS = {
    "min_separation_m": "minimum separation while Level I is airborne (m)",
    "both_landed_at_s": "time until both drones have landed (s)",
    "level2_waiting_s": "Level II's time waiting (s)",
    "decision_latency_s": "decision latency: decision - Level I's touch-down (s)",
}


_VALUES: dict[str, Callable[[MeasuredEpisode], float | None]] = {
    "min_separation_m": lambda e: e.min_separation_m,
    "both_landed_at_s": both_landed_at_s,
    "level2_waiting_s": lambda e: e.level2_waiting_s,
    "decision_latency_s": lambda e: e.decision_latency_s,
}
"""Each of :data:`DISTRIBUTIONS`' metrics of one episode (None: not defined in it)."""


def _per_episode(episodes: Sequence[Mapping[str, Any]], variant: str, metric: str) -> list[float]:
    """``metric`` of each episode of ``variant`` (records, or their dicts) where it is defined."""
    out = []
    for e in parse_episodes(episodes):
        if e.variant != variant or not isinstance(e, MeasuredEpisode):
            continue  # a failed episode (a line with an error, not a result) has no metrics to plot
        v = _VALUES[metric](e)
        if v is not None and math.isfinite(float(v)):
            out.append(float(v))
    return out


def comparison_plots(
    run_dir: Path, summary: dict[str, Any], episodes: Sequence[Mapping[str, Any]]
) -> list[Path]:
    """One figure per metric across the run's variants (``episodes``: the run's lines, records or their
    dicts); returns the files written."""
    measured = [e for e in parse_episodes(episodes) if isinstance(e, MeasuredEpisode)]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["policies"])
    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    written = []
    width = max(5.0, 1.3 * len(names) + 2)
    for metric in RATES:
        fig, ax = plt.subplots(figsize=(width, 3.4))
        key = metric.removesuffix("_rate")
        rates = [summary["policies"][n][metric] or 0.0 for n in names]
        lo = [
            r - (summary["policies"][n][f"{key}_ci95"][0] or 0.0) for n, r in zip(names, rates, strict=True)
        ]
        hi = [
            (summary["policies"][n][f"{key}_ci95"][1] or 0.0) - r for n, r in zip(names, rates, strict=True)
        ]
        ax.bar(names, rates, yerr=[lo, hi], capsize=4, color="tab:blue", alpha=0.8)
        ax.set(ylim=(0, 1.05), ylabel=metric, title=f"{metric} (Wilson 95 % intervals)")
        ax.tick_params(axis="x", labelrotation=20)
        fig.tight_layout()
        written.append(out / f"compare__{metric}.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    for metric, label in DISTRIBUTIONS.items():
        data = [_per_episode(measured, n, metric) for n in names]
        if not any(data):
            continue
        fig, ax = plt.subplots(figsize=(width, 3.4))
        ax.boxplot([d if d else [math.nan] for d in data], tick_labels=names, showmeans=True)
        if metric == "decision_latency_s":
            ax.axhline(0.0, color="tab:red", ls="--", lw=1)
        ax.set(ylabel=metric, title=label)
        ax.tick_params(axis="x", labelrotation=20)
        fig.tight_layout()
        written.append(out / f"compare__{metric}.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    points = {n: landing_pairs([e for e in measured if e.variant == n]) for n in names}
    if any(points.values()):
        # Does Level II wait for Level I? Its touch-down time against Level I's, episode by episode: a
        # drone that watches lands on a line parallel to the diagonal, one that times its arrival does not.
        fig, ax = plt.subplots(figsize=(5.6, 5.0))
        for n, pts in points.items():
            if pts:
                slope = summary["policies"][n].get("landing_time_slope")
                label = n if slope is None else f"{n} (slope {slope:.2f})"
                level1_t, level2_t = zip(*pts, strict=True)
                ax.scatter(level1_t, level2_t, s=14, alpha=0.7, label=label)
        t_lo = min(min(p) for pts in points.values() for p in pts)
        t_hi = max(max(p) for pts in points.values() for p in pts)
        ax.plot([t_lo, t_hi], [t_lo, t_hi], color="grey", ls="--", lw=1, label="same time")
        ax.set(
            xlabel="Level I touch-down (s)",
            ylabel="Level II touch-down (s)",
            title="touch-down times, per episode (both landed)",
        )
        ax.legend(fontsize=7)
        fig.tight_layout()
        written.append(out / "compare__landing_times.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    return written


def reading(summary: dict[str, Any]) -> str:
    """A short written reading of the comparison, generated from the figures (no claim without a number)."""
    rows = summary["policies"]
    if not rows:
        return "No episodes."

    def best(metric: str, lowest: bool) -> tuple[str, float] | None:
        vals = [(n, r[metric]) for n, r in rows.items() if r[metric] is not None]
        if not vals:
            return None
        return min(vals, key=lambda x: x[1]) if lowest else max(vals, key=lambda x: x[1])

    n = max(r["episodes"] for r in rows.values())
    lines = []
    if summary.get("mixed_provenance"):
        lines.append(
            "**Mixed provenance**: these episodes were flown by more than one code, renderer or library set "
            "(the table's `provenance` column says which); a difference between policies may be one "
            "between codes."
        )
    lines.append(f"Over {n} episodes per policy on identical seeds:")
    b = best("success_rate", lowest=False)
    if b and b[1] == 0:
        lines.append("- no policy succeeded (both drones on target, no contact);")
    elif b:
        tied = [k for k, r in rows.items() if r["success_rate"] == b[1]]
        lo, hi = rows[b[0]]["success_ci95"]
        who = ", ".join(f"**{k}**" for k in tied)
        lines.append(f"- highest success rate: {who}, {b[1]:.2f} (95 % interval {lo:.2f}-{hi:.2f});")
    colliders = [f"{k} {r['collision_rate']:.2f}" for k, r in rows.items() if r["collision_rate"]]
    lines.append(
        "- drone-drone contact in: " + ", ".join(colliders) + ";"
        if colliders
        else "- no policy touched Level I;"
    )
    premature = [f"{k} {r['premature_rate']:.2f}" for k, r in rows.items() if r["premature_rate"]]
    lines.append(
        "- premature 'landed' decisions (before Level I's touch-down): " + ", ".join(premature) + ";"
        if premature
        else "- no policy decided before Level I's touch-down;"
    )
    first = [f"{k} {r['level2_first_rate']:.2f}" for k, r in rows.items() if r.get("level2_first_rate")]
    lines.append(
        "- Level II touched down while Level I was still flying: " + ", ".join(first) + ";"
        if first
        else "- Level II never touched down before Level I;"
    )
    slopes = [
        f"{k} {r['landing_time_slope']:.2f}"
        for k, r in rows.items()
        if r.get("landing_time_slope") is not None
    ]
    if slopes:
        lines.append(
            "- slope of Level II's touch-down time on Level I's, over the episodes where both landed (1: it "
            "waits for Level I; 0: it lands at a time of its own): " + ", ".join(slopes) + ";"
        )
    fast = best("both_landed_at_s", lowest=True)
    if fast:
        lines.append(f"- fastest to have both drones down: **{fast[0]}**, {fast[1]:.1f} s on average;")
    tight = best("min_separation_m", lowest=True)
    if tight:
        lines.append(f"- closest approach while Level I flew: {tight[0]}, {tight[1]:.2f} m on average.")
    overlapping = [
        (a, b2)
        for a in rows
        for b2 in rows
        if a < b2
        and rows[a]["success_ci95"][0] is not None
        and rows[b2]["success_ci95"][0] is not None
        and rows[a]["success_ci95"][0] <= rows[b2]["success_ci95"][1]
        and rows[b2]["success_ci95"][0] <= rows[a]["success_ci95"][1]
    ]
    if overlapping:
        pairs = "; ".join(f"{a} / {b2}" for a, b2 in overlapping)
        lines.append(f"Success intervals overlap (differences not established at this size) for: {pairs}.")
    return "\n".join(lines)


def write_comparison(run_dir: Path, summary: dict[str, Any], episodes: Sequence[Mapping[str, Any]]) -> None:
    """Add the comparison plots and reading to ``run_dir`` (``summary.md`` gains a section)."""
    plots = comparison_plots(run_dir, summary, episodes)
    md = run_dir / "summary.md"
    text = md.read_text(encoding="utf-8") if md.is_file() else ""
    section = ["", "## Comparison", "", reading(summary), ""]
    section += [f"![{p.stem}](plots/{p.name})" for p in plots]
    md.write_text(text.rstrip("\n") + "\n" + "\n".join(section) + "\n", encoding="utf-8")
    summary["reading"] = reading(summary)
