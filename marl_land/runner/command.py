"""``marl-land run``: an experiment file in, a run directory of results, plots and a video out."""

from __future__ import annotations

import argparse
import json
import sys
from datetime import datetime
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``run`` on the CLI's sub-parsers."""
    run = sub.add_parser(
        "run",
        help="run an experiment (episodes -> episodes.jsonl, summary, plots, video)",
        description="Run the episodes of an experiment file through the PettingZoo parallel API.",
    )
    run.add_argument("experiment", nargs="?", help="experiment name (marl-land experiments) or path")
    run.add_argument("--episodes", type=int, help="override the file's number of episodes")
    run.add_argument("--seed", type=int, help="override the file's base seed (episode i uses seed + i)")
    run.add_argument("--workers", type=int, default=1, help="episodes flown at once, one process each")
    run.add_argument("--out", help="run directory (default: runs/<experiment>/<timestamp>/)")
    run.add_argument("--resume", metavar="RUN_DIR", help="finish an interrupted run in RUN_DIR")
    run.add_argument("--no-video", action="store_true", help="skip the MP4 of episode 0")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.set_defaults(func=cmd_run)


def _overrides(args: argparse.Namespace) -> dict[str, object]:
    out: dict[str, object] = {}
    if args.episodes is not None:
        out["episodes"] = args.episodes
    if args.seed is not None:
        out["seed"] = args.seed
    if args.no_video:
        out["video"] = False
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from marl_land.config import ExperimentSpec, _format_error, load_experiment
    from marl_land.runner.experiment import resolve
    from marl_land.runner.run import run_experiment

    if args.workers < 1:
        raise ValueError(f"--workers: expected a positive integer, got {args.workers}")
    if args.resume:
        if args.experiment or _overrides(args):
            raise ValueError("--resume RUN_DIR takes no experiment, --episodes, --seed or --no-video")
        run_dir = Path(args.resume)
        resolved = None
    else:
        if not args.experiment:
            raise ValueError("run: name an experiment (marl-land experiments lists them) or --resume RUN_DIR")
        spec, path = load_experiment(args.experiment)
        updates = _overrides(args)
        if updates:
            from pydantic import ValidationError

            try:
                spec = ExperimentSpec.model_validate({**spec.model_dump(), **updates})
            except ValidationError as err:
                raise ValueError(_format_error("command line", err)) from None
        resolved = resolve(spec, path)
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        run_dir = Path(args.out) if args.out else Path("runs") / spec.name / stamp
    try:
        summary = run_experiment(
            resolved, run_dir, workers=args.workers, resume=bool(args.resume), progress=not args.json
        )
    except KeyboardInterrupt as exc:
        hint = f"finish with: marl-land run --resume {run_dir}"
        print(f"marl-land: interrupted: {exc}; {hint}", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{summary['experiment']}: {summary['episodes']} episodes; outputs in {run_dir}")
        for name, row in summary["policies"].items():
            print(
                f"  {name}: success {row['success_rate']} collision {row['collision_rate']} "
                f"premature {row['premature_rate']} min separation {row['min_separation_m']} m "
                f"decision latency {row['decision_latency_s']} s"
            )
        print(f"  report: {run_dir / 'summary.md'}")
    return 0
