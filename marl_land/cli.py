"""``marl-land``: the command line.

Every verb is ``--help``ful; verbs that print figures take ``--json``. A user mistake (a bad file, an
unknown name, a wrong field) ends with one ``marl-land: error: ...`` line on stderr and exit code 2,
never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path

from marl_land import __version__, assets


def _cmd_list(kind: assets.DataKind) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        names = assets.available(kind)
        if args.json:
            print(json.dumps(names))
        else:
            print("\n".join(names) if names else f"(no {kind} ship with this version)")
        return 0

    return run


def _cmd_renderer(args: argparse.Namespace) -> int:
    from marl_land.sim.renderer import renderer_status

    status = renderer_status()
    if args.json:
        print(json.dumps(status, indent=2))
        return 0
    print(
        f"renderer auto: {status['auto']}"
        + (f" (MARL_LAND_RENDERER={status['override']})" if status["override"] else "")
    )
    if status["gl_available"]:
        gl = status["gl"]
        print(f"gl: available, {gl['renderer']}, OpenGL {gl['version']}")  # type: ignore[index]
    else:
        print(f"gl: unavailable: {status['gl_unavailable_because']}")
    egl = (
        "available" if status["egl_plugin_available"] else f"unavailable: {status['egl_unavailable_because']}"
    )
    print(f"egl (PyBullet's plugin): {egl}")
    print("tiny (PyBullet's TinyRenderer): available")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from marl_land.demo import run_demo

    out = Path(args.out) if args.out else Path("runs") / "demo" / datetime.now().strftime("%Y%m%d-%H%M%S")
    summary = run_demo(out, args.world, seed=args.seed)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"demo flight: {summary['sim_time_s']} s simulated; outputs in {out}")
        for ev in summary["events"]:
            print("  " + ", ".join(f"{k}={v}" for k, v in ev.items()))
        print(f"  plot: {out / 'flight.png'}")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from marl_land import calibrate_job

    save = Path(args.save) if args.save else None
    result = calibrate_job.run(args.world, args.camera, n_views=args.views, seed=args.seed, save=save)
    print(json.dumps(result, indent=2) if args.json else calibrate_job.format_report(result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="marl-land",
        description="Vision-based multi-UAV landing with collision avoidance (PyBullet + PettingZoo).",
    )
    parser.add_argument("--version", action="version", version=f"marl_land {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = sub.add_parser("demo", help="headless demo flight of both drones; writes a plot")
    demo.add_argument("--world", default="paper_lab", help="world name or path (default: paper_lab)")
    demo.add_argument("--out", help="output directory (default: runs/demo/<timestamp>/)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--json", action="store_true", help="print the summary as JSON")
    demo.set_defaults(func=_cmd_demo)

    rend = sub.add_parser("renderer", help="which renderer runs here: auto's choice, the OpenGL context, EGL")
    rend.add_argument("--json", action="store_true")
    rend.set_defaults(func=_cmd_renderer)

    cal = sub.add_parser("calibrate", help="calibrate a drone's camera from rendered checkerboard views")
    cal.add_argument("--camera", default="level_2", help="level_1 or level_2 (default: level_2)")
    cal.add_argument("--world", default="paper_lab")
    cal.add_argument("--views", type=int, default=20, help="checkerboard views (default: 20)")
    cal.add_argument("--seed", type=int, default=0)
    cal.add_argument("--save", help="write the calibration (K, distortion) to this YAML file")
    cal.add_argument("--json", action="store_true")
    cal.set_defaults(func=_cmd_calibrate)

    from marl_land.bench.command import add_parser as add_bench
    from marl_land.detection.command import add_parser as add_detector

    add_bench(sub)
    add_detector(sub)

    from marl_land.baseline.command import add_parser as add_baseline
    from marl_land.runner.command import add_parser as add_run

    add_run(sub)
    add_baseline(sub)
    from marl_land.tello.command import add_parser as add_tello

    add_tello(sub)

    for kind in assets.KINDS:
        p = sub.add_parser(kind, help=f"list the {kind} that ship with marl_land")
        p.add_argument("--json", action="store_true")
        p.set_defaults(func=_cmd_list(kind))
    return parser


def split_command(argv: Sequence[str]) -> tuple[list[str], list[str] | None]:
    """Cut a command line at its first ``--``: (the words before it, the client command after it, or None
    when there is no ``--``). Done before argparse, whose ``REMAINDER`` keeps or drops a ``--`` depending on
    the Python version and on the positionals before it."""
    words = list(argv)
    if "--" not in words:
        return words, None
    cut = words.index("--")
    return words[:cut], words[cut + 1 :]


def parse(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse a command line; a verb that runs a client command (``takes_command``) gets it as
    ``args.client`` (the words after ``--``; None without one, [] for a bare ``--``). Unknown words before
    the ``--`` of such a verb raise ValueError (:func:`main`: one error line, exit 2); other verbs keep
    argparse's own handling."""
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    head, client = split_command(words)
    args, unknown = parser.parse_known_args(head)
    if not getattr(args, "takes_command", False):
        # Parsed already, unless a `--` or a word argparse must report (its own error) is in the line.
        return args if client is None and not unknown else parser.parse_args(words)
    if unknown:
        word = unknown[0]
        why = "unknown option" if word.startswith("-") else "unexpected"
        raise ValueError(f"{args.command}: {why} {word!r} (put the client command after `--`)")
    args.client = client
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``marl-land`` console script; returns the exit code."""
    try:
        args = parse(argv)
        if getattr(args, "world", None) is not None:
            # Validate the world before the verb imports the simulator (pybullet prints a banner to stderr
            # on import) or creates its output directory: a bad file ends with one error line, no side effect.
            from marl_land.config import load_world

            load_world(args.world)
        return int(args.func(args))
    except (ValueError, OSError) as exc:
        # One line, whatever the message: a library's multi-line explanation is joined, not printed as is.
        text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip()) or type(exc).__name__
        print(f"marl-land: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("marl-land: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
