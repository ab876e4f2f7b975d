"""The report of a run: per-policy rates with Wilson 95 % intervals, plots of episode 0, the summary dict.

``summary.md`` / ``summary.csv`` hold one row per variant (policy x sweep cell). Rates are over episodes
(``success_rate`` = the mission: every drone on its own site, no crash, no contact, no drone down while a
higher-priority one flew; ``collision_rate`` = any drone-drone contact, ``premature_rate`` = Level II
decided before Level I's touch-down, ``level{1,2}_on_target_rate``) with Wilson score intervals (they
stay inside [0, 1] and behave at 0 and N successes, unlike the normal approximation); other metrics are
means over the
episodes where they are defined (e.g. a landing time only where the drone landed). Failed episodes (an
exception or a dead worker: ``"failed": true`` lines) measure nothing: they are left out of every rate and
mean and counted per variant (``failed_episodes``); ``summary.md`` lists them with their errors, tracebacks
and the command that re-flies each.

Plots (``plots/``, the first episode of each variant): :mod:`marl_land.runner.plots`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from marl_land.runner.episode_record import (
    Episode,
    FailedEpisode,
    MeasuredEpisode,
    PairOutcome,
    parse_episode,
    parse_episodes,
)
from marl_land.runner.experiment import Resolved
from marl_land.runner.plots import PAPER_TIMELINE, episode_plots
from marl_land.runner.provenance import describe as describe_provenance

Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``(nan, nan)`` for ``n = 0``)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def rate_text(flags: Sequence[bool]) -> str:
    """``"rate [lo, hi]"`` of a list of per-episode flags, Wilson 95 % (``"0 [0, hi]"`` when none is set), as
    the README's tables print it (``marl-land table``, :mod:`marl_land.runner.table`)."""
    n, k = len(flags), sum(bool(f) for f in flags)
    lo, hi = wilson(k, n)
    if k == 0:
        return f"0 [0, {hi:.2f}]"
    return f"{k / n:.2f} [{lo:.2f}, {hi:.2f}]"


def _mean(values: list[Any]) -> float | None:
    xs = [float(v) for v in values if v is not None]
    return round(sum(xs) / len(xs), 4) if xs else None


def rate_figures(flags: Sequence[bool]) -> dict[str, Any]:
    """A rate of per-episode flags as the JSON outputs give it: ``rate`` (None for no episode), its Wilson
    95 % interval ``ci95``, ``k`` of ``n``; rounded to 4 places."""
    k, n = sum(bool(f) for f in flags), len(flags)
    lo, hi = wilson(k, n)
    return {"rate": round(k / n, 4) if n else None, "ci95": [round(lo, 4), round(hi, 4)], "k": k, "n": n}


def _measured(episodes: Iterable[Episode]) -> list[MeasuredEpisode]:
    return [e for e in episodes if isinstance(e, MeasuredEpisode)]


def summarise(episodes: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per-variant figures of a list of episode lines (records, or their dicts): the ``policies`` map of the
    JSON output.

    Failed lines are counted (``failed_episodes``) and otherwise skipped: ``episodes`` and every rate and
    mean are over the measured episodes only (a variant whose episodes all failed has ``None`` figures).
    """
    records = parse_episodes(episodes)
    out: dict[str, Any] = {}
    names = list(dict.fromkeys(e.variant for e in sorted(records, key=lambda e: e.episode)))
    for name in names:
        lines = [e for e in records if e.variant == name]
        failed = sorted(e.episode for e in lines if isinstance(e, FailedEpisode))
        eps = sorted(_measured(lines), key=lambda e: e.episode)
        if not eps:
            out[name] = _unmeasured(lines[0], failed)
            continue
        success = rate_figures([e.success for e in eps])
        collision = rate_figures([e.contact for e in eps])
        early = [e.decision_latency_s is not None and e.decision_latency_s < 0 for e in eps]
        premature = rate_figures(early)
        first = rate_figures([_level2_first(e) for e in eps])
        l1 = rate_figures([e.on_target("level1") for e in eps])
        l2 = rate_figures([e.on_target("level2") for e in eps])
        counts = [e.detector for e in eps]
        det = {
            "frames": sum(c.frames for c in counts),
            "hits": sum(c.hits for c in counts),
            "misses": sum(c.misses for c in counts),
            "false_positives": sum(c.false_positives for c in counts),
        }
        truth = det["hits"] + det["misses"]
        both = [both_landed_at_s(e) for e in eps]
        out[name] = {
            "policy": eps[0].policy,
            "cell": eps[0].cell,
            "episodes": len(eps),
            "failed_episodes": len(failed),
            "failed_episode_indices": failed,
            "success_rate": success["rate"],
            "success_ci95": success["ci95"],
            "collision_rate": collision["rate"],
            "collision_ci95": collision["ci95"],
            "premature_rate": premature["rate"],
            "premature_ci95": premature["ci95"],
            "level2_first_rate": first["rate"],
            "level2_first_ci95": first["ci95"],
            "level1_on_target_rate": l1["rate"],
            "level2_on_target_rate": l2["rate"],
            "min_separation_m": _mean([e.min_separation_m for e in eps]),
            "min_separation_worst_m": min(
                (s for e in eps if (s := e.min_separation_m) is not None), default=None
            ),
            "decision_latency_s": _mean([e.decision_latency_s for e in eps]),
            "decision_latency_min_s": min(
                (d for e in eps if (d := e.decision_latency_s) is not None), default=None
            ),
            "level1_landed_at_s": _mean([e.landed_at_s("level1") for e in eps]),
            "level2_landed_at_s": _mean([e.landed_at_s("level2") for e in eps]),
            "both_landed_at_s": _mean(both),
            "level2_waiting_s": _mean([e.level2_waiting_s for e in eps]),
            "level2_sees_level1_s": _mean([e.level2_sees_level1_s for e in eps]),
            "decision_at_s": _mean([e.decision_at_s for e in eps]),
            "intrusion_s": _mean([e.intrusion_s for e in eps]),
            "level1_landing_error_m": _mean([e.landing_error_m("level1") for e in eps]),
            "level2_landing_error_m": _mean([e.landing_error_m("level2") for e in eps]),
            "detector_recall": round(det["hits"] / truth, 4) if truth else None,
            "detector_false_positives_per_frame": round(det["false_positives"] / det["frames"], 4)
            if det["frames"]
            else None,
            **landing_time_fit(landing_pairs(eps)),
            **_pairwise(eps),
        }
    return out


def both_landed_at_s(e: MeasuredEpisode) -> float | None:
    """When both Level I and Level II were down in an episode, s (None: one of them never was)."""
    l1, l2 = e.landed_at_s("level1"), e.landed_at_s("level2")
    return None if l1 is None or l2 is None else max(l1, l2)


def landing_pairs(eps: Sequence[Mapping[str, Any]]) -> list[tuple[float, float]]:
    """(Level I's, Level II's) touch-down times, s, of the episode lines (records, or their dicts) in which
    both drones landed (failed lines are left out)."""
    return [
        (float(l1), float(l2))
        for e in _measured(parse_episodes(eps))
        if (l1 := e.landed_at_s("level1")) is not None and (l2 := e.landed_at_s("level2")) is not None
    ]


def landing_time_fit(times: list[tuple[float, float]]) -> dict[str, float | None]:
    """How Level II's touch-down time follows Level I's, from ``(Level I's, Level II's)`` touch-down times
    (s), one pair per episode where both landed: ``landing_time_slope``, the least-squares slope of Level II's
    time on Level I's (s per s: near 1 for a drone that waits for Level I, near 0 for one that lands at a
    time of its own), and ``landing_time_r``, their Pearson correlation. None with fewer than 3 pairs or
    where Level I's times (or, for ``r``, Level II's) do not vary."""
    pts = np.asarray(times, dtype=float).reshape(-1, 2)
    none: dict[str, float | None] = {"landing_time_slope": None, "landing_time_r": None}
    if len(pts) < 3:
        return none
    dx, dy = pts[:, 0] - pts[:, 0].mean(), pts[:, 1] - pts[:, 1].mean()
    sxx, syy, sxy = float(dx @ dx), float(dy @ dy), float(dx @ dy)
    if sxx <= 1e-12:
        return none
    r = sxy / math.sqrt(sxx * syy) if syy > 1e-12 else None
    return {"landing_time_slope": round(sxy / sxx, 4), "landing_time_r": None if r is None else round(r, 4)}


def _unmeasured(line: Episode, failed: list[int]) -> dict[str, Any]:
    """The row of a variant whose every episode failed: its counts, and ``None`` for every figure."""
    from marl_land.config.expect import METRICS

    nothing = {"rate": None, "ci95": [None, None]}
    row: dict[str, Any] = {"policy": line.policy, "cell": line.cell, "episodes": 0}
    row.update({"failed_episodes": len(failed), "failed_episode_indices": failed})
    row.update(dict.fromkeys(METRICS))
    row["level2_first_rate"] = None
    for key in ("success", "collision", "premature", "level2_first"):
        row[f"{key}_ci95"] = nothing["ci95"]
    return row


def _pairwise(eps: list[MeasuredEpisode]) -> dict[str, Any]:
    """The priority figures of episodes with ``pairs`` (every world, run by this version): per pair
    ``"<higher>|<lower>"`` the rate at which the lower drone touched down while the higher one flew
    (``lower_first``), the contact rate and the minimum separation; and over all pairs, ``lower_first_rate``
    and ``all_on_target_rate`` (every drone landed on its own site)."""
    if not eps or (names := eps[0].pairs) is None:
        return {}
    pairs = {}
    for pair in names:
        got = [_pair(e, pair) for e in eps]
        first = rate_figures([g.lower_first for g in got])
        contact = rate_figures([g.contacts > 0 for g in got])
        seps = [s for g in got if (s := g.min_separation_m) is not None]
        pairs[pair] = {
            "lower_first_rate": first["rate"],
            "lower_first_ci95": first["ci95"],
            "contact_rate": contact["rate"],
            "contact_ci95": contact["ci95"],
            "min_separation_m": _mean(seps),
            "min_separation_worst_m": min(seps, default=None),
        }
    first = rate_figures([e.lower_first for e in eps])
    on = rate_figures([e.all_on_target for e in eps])
    return {
        "lower_first_rate": first["rate"],
        "lower_first_ci95": first["ci95"],
        "all_on_target_rate": on["rate"],
        "all_on_target_ci95": on["ci95"],
        "pairs": pairs,
    }


def _pair(e: MeasuredEpisode, pair: str) -> PairOutcome:
    """The pair ``pair`` of an episode (``KeyError`` where its line has no such pair, as the first has)."""
    pairs = e.pairs
    if pairs is None:
        raise KeyError("pairs")
    return pairs[pair]


def _level2_first(e: MeasuredEpisode) -> bool:
    """Level II touched down while Level I was still in the air (what the paper's rule waits to avoid)."""
    l1, l2 = e.landed_at_s("level1"), e.landed_at_s("level2")
    return l2 is not None and (l1 is None or l2 < l1)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def _timeline(ep: MeasuredEpisode) -> dict[str, float | None]:
    return {
        "level2_sees_level1_s": ep.level2_sees_level1_s,
        "decision_at_s": ep.decision_at_s,
        "level1_landed_at_s": ep.landed_at_s("level1"),
        "level2_landed_at_s": ep.landed_at_s("level2"),
    }


def provenance_mix(episodes: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, int]]:
    """Per variant, how many of its lines (records, or their dicts) were flown with each provenance digest
    (``"unrecorded"`` for a line that carries none); a variant with more than one key mixes code."""
    out: dict[str, dict[str, int]] = {}
    for e in parse_episodes(episodes):
        key = str(e.provenance or "unrecorded")
        per = out.setdefault(e.variant, {})
        per[key] = per.get(key, 0) + 1
    return out


def write_report(
    resolved: Resolved,
    run_dir: Path,
    episodes: Sequence[Mapping[str, Any]],
    command: str = "run",
    provenance: Sequence[dict[str, Any]] = (),
) -> dict[str, Any]:
    """Write ``summary.md``, ``summary.csv`` and the plots; return the run's summary dict.

    :param episodes: the run's lines (:func:`~marl_land.runner.rundir.read_episodes`' records, or their
        dicts).
    :param command: the ``marl-land`` sub-command that resumes the run, named in the hint for failed
        episodes.
    :param provenance: the run's provenance records (``config.yaml``'s ``provenance`` and
        ``mixed_provenance``): ``summary.md`` says what flew the run in one line, and where the episode
        lines carry more than one digest, its table gains a ``provenance`` column.
    """
    # The experiment's variant order, not the order episodes finished in (a pool or Ray finishes them in
    # any order): the report is the same for every backend and worker count.
    order = {v.name: k for k, v in enumerate(resolved.variants)}
    recorded = sorted(parse_episodes(episodes), key=lambda e: (order.get(e.variant, len(order)), e.episode))
    policies = summarise(recorded)
    columns = [
        "success_rate", "collision_rate", "premature_rate", "level2_first_rate", "min_separation_m",
        "decision_latency_s",
        "level1_landed_at_s", "level2_landed_at_s", "level2_waiting_s", "intrusion_s", "detector_recall",
    ]  # fmt: skip
    with open(run_dir / "summary.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(
            ["variant", "episodes", "failed_episodes", *columns, "success_ci95_low", "success_ci95_high"]
        )
        for name, row in policies.items():
            writer.writerow(
                [
                    name,
                    row["episodes"],
                    row["failed_episodes"],
                    *(row[c] for c in columns),
                    *row["success_ci95"],
                ]
            )
    spec = resolved.spec
    lines = [f"# {spec.name}", ""]
    if spec.description:
        lines += [spec.description.strip(), ""]
    records = {str(r.get("digest")): r for r in provenance}
    mix = provenance_mix(recorded)
    digests = sorted({d for per in mix.values() for d in per})
    mixed = len(digests) > 1
    lines += [describe_provenance(provenance[0] if provenance else None), ""]
    if mixed:
        lines += [
            f"**Mixed provenance**: the episodes were flown by {len(digests)} different codes, renderers or "
            "library sets (`--resume --allow-mixed`); the `provenance` column counts each variant's "
            "episodes per digest.",
            "",
        ]
        lines += [f"- `{d}`: {describe_provenance(records[d])}" for d in digests if d in records]
        lines += [""]
    lines += [
        f"World `{spec.world}`, {spec.episodes} episode(s) per variant, "
        f"seeds {spec.seed}..{spec.seed + spec.episodes - 1} (identical across variants). "
        "Rates with Wilson 95 % intervals; times in s from the start. `episodes`: measured; `failed`: "
        "episodes that raised or whose worker died (left out of every figure).",
        "",
        "| variant | episodes | failed | success | collision | premature | L2 down first | min sep. (m) "
        "| decision latency (s) | L1 landed (s) | L2 landed (s) | L2 waiting (s) | detector recall |"
        + (" provenance |" if mixed else ""),
        "| --- | ---: | ---: | --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"
        + (" --- |" if mixed else ""),
    ]

    def rate(row: dict[str, Any], key: str) -> str:
        lo, hi = row[f"{key}_ci95"]
        return f"{_fmt(row[f'{key}_rate'])} [{_fmt(lo)}, {_fmt(hi)}]"

    for name, row in policies.items():
        lines.append(
            f"| {name} | {row['episodes']} | {row['failed_episodes']} | {rate(row, 'success')} | "
            f"{rate(row, 'collision')} | "
            f"{rate(row, 'premature')} | {rate(row, 'level2_first')} | {_fmt(row['min_separation_m'])} | "
            f"{_fmt(row['decision_latency_s'])} | "
            f"{_fmt(row['level1_landed_at_s'])} | {_fmt(row['level2_landed_at_s'])} | "
            f"{_fmt(row['level2_waiting_s'])} | {_fmt(row['detector_recall'])} |"
            + (
                " " + ", ".join(f"`{d}` x{n}" for d, n in sorted(mix.get(name, {}).items())) + " |"
                if mixed
                else ""
            )
        )
    if any(len(row.get("pairs", {})) > 1 for row in policies.values()):
        lines += [
            "",
            "## Pairs (higher > lower priority)",
            "",
            "`lower first`: the lower-priority drone touched down while the higher-priority one flew. "
            "`all on site`: every drone landed on its own site. Separations while the higher one flies.",
            "",
            "| variant | all on site | any lower first | pair | lower first | contact | min sep. (m) "
            "| worst min sep. (m) |",
            "| --- | --- | --- | --- | --- | --- | ---: | ---: |",
        ]
        for name, row in policies.items():
            for k, (pair, pr) in enumerate(row.get("pairs", {}).items()):
                head = (
                    f"{name} | {rate(row, 'all_on_target')} | {rate(row, 'lower_first')}"
                    if k == 0
                    else " | |"
                )
                lines.append(
                    f"| {head} | {pair.replace('|', ' > ')} | {rate(pr, 'lower_first')} | "
                    f"{rate(pr, 'contact')} | "
                    f"{_fmt(pr['min_separation_m'])} | {_fmt(pr['min_separation_worst_m'])} |"
                )
    failures = [e for e in recorded if isinstance(e, FailedEpisode)]
    if failures:
        lines += [
            "",
            f"## Failed episodes ({len(failures)})",
            "",
            "Each raised an exception or lost its worker process; the traceback is in the run directory. "
            f"`marl-land {command} --resume {run_dir} --retry-failed` flies them again; the command beside "
            "each re-flies one with video.",
            "",
            "| variant | episode | seed | error | traceback | replay |",
            "| --- | ---: | ---: | --- | --- | --- |",
        ]
        for e in failures:
            error = f"{e.error_type}: {e.error}".replace("|", "\\|")
            lines.append(
                f"| {e.variant} | {e.episode} | {e.seed} | {error} | `{e.traceback}` | "
                f"`{replay_command(run_dir, e)}` |"
            )
    # The first measured episode of each variant (episode 0 in a run; the replayed one in a replay).
    firsts: dict[str, MeasuredEpisode] = {}
    for first in sorted(_measured(recorded), key=lambda e: e.episode):
        firsts.setdefault(first.variant, first)
    if firsts:
        lines += ["", f"## Timeline of episode {min(e.episode for e in firsts.values())}", ""]
        lines += ["| variant | sees Level I | decides landed | L1 touch-down | L2 touch-down |"]
        lines += ["| --- | ---: | ---: | ---: | ---: |"]
        if spec.paper_timeline:
            p = PAPER_TIMELINE
            lines.append(
                f"| the paper (real flight) | {p['level2_sees_level1_s']} | {p['decision_at_s']} | - | - |"
            )
        for name, ep in firsts.items():
            tl = _timeline(ep)
            lines.append(
                f"| {name} | {_fmt(tl['level2_sees_level1_s'])} | {_fmt(tl['decision_at_s'])} | "
                f"{_fmt(tl['level1_landed_at_s'])} | {_fmt(tl['level2_landed_at_s'])} |"
            )
        if spec.paper_timeline and spec.notes:
            lines += ["", spec.notes.strip()]
    plots = episode_plots(resolved, run_dir, firsts)
    if plots:
        lines += ["", "## Plots (first episode of each variant)", ""]
        lines += [f"![{p.stem}](plots/{p.name})" for p in plots]
    (run_dir / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return {
        "experiment": spec.name,
        "episodes": len(recorded),
        "failed_episodes": len(failures),
        "failed": [
            {k: e.get(k) for k in ("variant", "episode", "seed", "error_type", "error", "traceback")}
            for e in failures
        ],
        "output_dir": str(run_dir),
        "policies": policies,
        "provenance": list(provenance),
        "mixed_provenance": mixed,
    }


def replay_command(run_dir: Path, episode: Mapping[str, Any]) -> str:
    """The command that re-flies one recorded episode (a record, or its dict; with video and plots)."""
    record = parse_episode(episode)
    return f"marl-land replay {run_dir} --episode {record.episode} --variant '{record.variant}'"
