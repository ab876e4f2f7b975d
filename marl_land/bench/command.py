"""``marl-land bench``: benchmarks that print figures (``benchmarks/README.md`` says what each measures)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from marl_land.cli_args import positive_int, print_result

__all__ = ["add_parser", "cmd_bench"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``bench`` on the CLI's sub-parsers."""
    bench = sub.add_parser("bench", help="benchmarks that print figures")
    bench.add_argument(
        "what", choices=["physics", "render", "control", "perception", "detector", "env", "soak", "frames"]
    )
    bench.add_argument("--world", default="paper_lab")
    bench.add_argument(
        "--seconds", type=float, default=4.0, help="physics, env: simulated seconds per repeat (stepping)"
    )
    bench.add_argument(
        "--experiment", default="paper", help="env: the experiment whose episode is timed; frames: recorded"
    )
    bench.add_argument("--repeats", type=int, default=5, help="physics, env: repeats (median reported)")
    bench.add_argument(
        "--frames", type=int, help="render: frames per camera (default 20); detector: calls per backend (100)"
    )
    bench.add_argument("--views", type=int, default=200, help="perception: rendered Level II views for PnP")
    bench.add_argument("--episodes", type=int, default=50, help="perception: randomised Level I landings")
    bench.add_argument("--seed", type=int, default=0, help="perception: seed of the random views and starts")
    bench.add_argument(
        "--renderers", help="render, env: comma-separated renderers to measure (default: all that run here)"
    )
    bench.add_argument(
        "--soak-episodes",
        type=positive_int,
        default=500,
        help="soak: episodes without rendering (default 500)",
    )
    bench.add_argument(
        "--render-episodes", type=positive_int, default=50, help="soak: episodes with rendering (default 50)"
    )
    bench.add_argument(
        "--steps", type=positive_int, default=96, help="soak: control steps per episode (default 96: 2 s)"
    )
    bench.add_argument(
        "--episodes-per-env", type=positive_int, default=10,
        help="soak: episodes (resets) of one env before it is closed and a new one made (default 10)",
    )  # fmt: skip
    bench.add_argument(
        "--mode", choices=["env", "perception"], default="env",
        help="soak: env (reset, step and render the env; default) or perception (recorded frames through "
        "tag detection, PnP, the detector and the tracking filter; --frames-dir, --calls)",
    )  # fmt: skip
    bench.add_argument(
        "--frames-dir", metavar="DIR", action="append",
        help="frames: where the recorded frames go; soak --mode perception: a recording to replay "
        "(repeatable: each through its own experiment's perception)",
    )  # fmt: skip
    bench.add_argument(
        "--calls", type=positive_int, default=100_000,
        help="soak --mode perception: native calls to make (tag detection + PnP + detector; default 100000)",
    )  # fmt: skip
    bench.add_argument(
        "--record-episodes", type=positive_int, default=1,
        help="frames: episodes per variant of --experiment to record (default 1)",
    )  # fmt: skip
    bench.add_argument("--record-seed", type=int, help="frames: the first seed (default: the experiment's)")
    bench.add_argument(
        "--policy", action="append", metavar="NAME", help="frames: record only this policy (repeatable)"
    )
    bench.add_argument(
        "--every", type=positive_int, default=1, help="frames: keep every N-th new frame of each camera (1)"
    )
    bench.add_argument("--json", action="store_true")
    bench.set_defaults(func=cmd_bench)


def _renderers(text: str | None) -> list[str] | None:
    """``--renderers gl,tiny``: checked names that can run here (None: every available one)."""
    if not text:
        return None
    from marl_land.sim.renderer import RENDERERS, available_renderers

    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in RENDERERS]
    if unknown or not names:
        raise ValueError(f"--renderers: expected names from {', '.join(RENDERERS)}, got {text!r}")
    here = available_renderers()
    missing = [n for n in names if n not in here]
    if missing:
        raise ValueError(f"--renderers: {', '.join(missing)} cannot run here (see marl-land renderer)")
    return names


def cmd_bench(args: argparse.Namespace) -> int:
    result: dict
    if args.what == "perception":
        from marl_land import assets
        from marl_land.bench import landing, perception
        from marl_land.perception.calibration import Calibration

        t0 = time.perf_counter()
        # Level II localises with its calibrated intrinsics, as on the real drone.
        cal = Calibration.from_yaml(assets.data_dir("agents") / "calibration" / "paper_lab_level_2.yaml")
        result = perception.pnp_figures(
            args.world, n_views=args.views, seed=args.seed, K=cal.K, dist=cal.dist
        )
        result["K"] = "calibrated: agents/calibration/paper_lab_level_2.yaml"
        result["pnp_run_time_s"] = result.pop("run_time_s")
        landing_figures = landing.run(args.world, episodes=args.episodes, seed=args.seed)
        landing_figures["level1_run_time_s"] = landing_figures.pop("run_time_s")
        result.update(landing_figures)
        result["total_run_time_s"] = round(time.perf_counter() - t0, 1)
    elif args.what == "physics":
        from marl_land.bench import physics

        result = physics.run(args.world, seconds=args.seconds, repeats=args.repeats)
    elif args.what == "render":
        from marl_land.bench import render

        result = render.run(args.world, frames=args.frames or 20, renderers=_renderers(args.renderers))
    elif args.what == "env":
        from marl_land.bench import env as env_bench

        result = env_bench.run(
            args.experiment, seconds=args.seconds, repeats=args.repeats, renderers=_renderers(args.renderers)
        )
    elif args.what == "detector":
        from marl_land.bench import detector

        result = detector.run(frames=args.frames or 100, world=args.world)
    elif args.what == "soak" and args.mode == "perception":
        from marl_land.bench import frames

        if not args.frames_dir:
            raise ValueError("bench soak --mode perception: --frames-dir (made by marl-land bench frames)")
        dirs = [Path(d) for d in args.frames_dir]
        result = frames.perception_soak(dirs, calls=args.calls, progress=not args.json)
    elif args.what == "soak":
        from marl_land.bench import soak

        result = soak.run(
            args.world,
            episodes=args.soak_episodes,
            render_episodes=args.render_episodes,
            steps=args.steps,
            episodes_per_env=args.episodes_per_env,
        )
    elif args.what == "frames":
        from marl_land.bench import frames

        if not args.frames_dir:
            raise ValueError("bench frames: --frames-dir DIR (where the recorded frames go)")
        if len(args.frames_dir) > 1:
            raise ValueError("bench frames: one --frames-dir (where the recorded frames go)")
        result = frames.record(
            args.experiment,
            Path(args.frames_dir[0]),
            episodes=args.record_episodes,
            seed=args.record_seed,
            policies=args.policy or (),
            every=args.every,
            progress=not args.json,
        )
    else:
        from marl_land.bench import control

        result = control.run(args.world)
    print_result(result, args.json)
    return 0
