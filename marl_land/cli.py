"""``marl-land``: the command line.

Every verb is ``--help``ful; verbs that print figures take ``--json``. A user mistake (a bad file, an
unknown name, a wrong field) ends with one ``marl-land: error: ...`` line on stderr and exit code 2,
never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path

from marl_land import __version__, assets


def _print(result: object, as_json: bool) -> None:
    if as_json:
        print(json.dumps(result, indent=2))
        return
    if isinstance(result, dict):
        for key, value in result.items():
            if isinstance(value, dict):
                print(f"{key}:")
                for k, v in value.items():
                    print(f"  {k}: {v}")
            else:
                print(f"{key}: {value}")
    else:
        print(result)


def _cmd_list(kind: assets.DataKind) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        names = assets.available(kind)
        if args.json:
            print(json.dumps(names))
        else:
            print("\n".join(names) if names else f"(no {kind} ship with this version)")
        return 0

    return run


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


def _cmd_bench(args: argparse.Namespace) -> int:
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
    _print(result, args.json)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from marl_land.demo import run_demo

    out = Path(args.out) if args.out else Path("runs") / "demo" / datetime.now().strftime("%Y%m%d-%H%M%S")
    summary = run_demo(out, args.world, seed=args.seed)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"demo flight: {summary['sim_time_s']} s simulated; outputs in {out}")
        for ev in summary["events"]:  # type: ignore[union-attr]
            print("  " + ", ".join(f"{k}={v}" for k, v in ev.items()))
        print(f"  plot: {out / 'flight.png'}")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from marl_land import calibrate_job

    save = Path(args.save) if args.save else None
    result = calibrate_job.run(args.world, args.camera, n_views=args.views, seed=args.seed, save=save)
    print(json.dumps(result, indent=2) if args.json else calibrate_job.format_report(result))
    return 0


def _cmd_detector_dataset(args: argparse.Namespace) -> int:
    from marl_land.detection.dataset import DatasetConfig, generate

    cfg = DatasetConfig(
        n_images=args.images,
        seed=args.seed,
        split=args.split,
        world=args.world,
        mission_fraction=args.mission_fraction,
        renderers=tuple(r.strip() for r in args.renderers.split(",") if r.strip()),
        distractor_shapes=args.distractor_shapes,
        tello_fraction=args.tello_fraction,
        pad_view_fraction=args.pad_view_fraction,
        link_fraction=args.link_fraction,
    )
    out = Path(args.out)
    summary = generate(cfg, out, workers=args.workers, progress=not args.json)
    _print(summary, args.json)
    return 0


def _cmd_detector_train(args: argparse.Namespace) -> int:
    from marl_land.detection.train import load_train_config, train

    path = assets.resolve("training", args.config)
    cfg = load_train_config(path)
    if not Path(cfg.data_dir).is_dir():
        raise ValueError(
            f"{path}: data_dir: dataset not found: {cfg.data_dir} (make it: marl-land detector dataset)"
        )
    result = train(cfg, resume=args.resume, max_epochs=args.epochs, progress=not args.json)
    _print(result, args.json)
    return 0


def _cmd_detector_eval(args: argparse.Namespace) -> int:
    from marl_land.detection.detector import Detector
    from marl_land.detection.evaluate import evaluate_detector

    detector = Detector.load(args.weights, backend=args.backend, input_size=args.input_size)
    result = evaluate_detector(detector, args.data, args.split, plot=args.plot, progress=not args.json)
    result["weights"] = str(args.weights or "shipped")
    result["input_size"] = detector.config.input_size
    _print(result, args.json)
    return 0


def _cmd_detector_export(args: argparse.Namespace) -> int:
    from marl_land.detection.export import export_onnx

    _print(export_onnx(args.weights, args.out), args.json)
    return 0


def _positive(text: str) -> int:
    """An argparse type: an integer >= 1 (argparse's one-line usage error otherwise)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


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
        "--soak-episodes", type=_positive, default=500, help="soak: episodes without rendering (default 500)"
    )
    bench.add_argument(
        "--render-episodes", type=_positive, default=50, help="soak: episodes with rendering (default 50)"
    )
    bench.add_argument(
        "--steps", type=_positive, default=96, help="soak: control steps per episode (default 96: 2 s)"
    )
    bench.add_argument(
        "--episodes-per-env", type=_positive, default=10,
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
        "--calls", type=_positive, default=100_000,
        help="soak --mode perception: native calls to make (tag detection + PnP + detector; default 100000)",
    )  # fmt: skip
    bench.add_argument(
        "--record-episodes", type=_positive, default=1,
        help="frames: episodes per variant of --experiment to record (default 1)",
    )  # fmt: skip
    bench.add_argument("--record-seed", type=int, help="frames: the first seed (default: the experiment's)")
    bench.add_argument(
        "--policy", action="append", metavar="NAME", help="frames: record only this policy (repeatable)"
    )
    bench.add_argument(
        "--every", type=_positive, default=1, help="frames: keep every N-th new frame of each camera (1)"
    )
    bench.add_argument("--json", action="store_true")
    bench.set_defaults(func=_cmd_bench)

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

    det = sub.add_parser("detector", help="the Level I detector: synthetic dataset, training, eval, export")
    det_sub = det.add_subparsers(dest="detector_command", required=True, metavar="ACTION")
    ds = det_sub.add_parser("dataset", help="render auto-labelled images (YOLO txt + COCO json)")
    ds.add_argument("--out", required=True, help="dataset directory (images/, labels/, annotations/)")
    ds.add_argument(
        "--mission-fraction",
        type=float,
        default=0.35,
        help="positives posed as in the mission: Level I on/over its pad seen from Level II's side "
        "(default: 0.35; 0 reproduces data/level1_v1)",
    )
    ds.add_argument("--images", type=int, default=5000, help="number of images (default: 5000)")
    ds.add_argument("--split", default="train", help="split name (default: train)")
    ds.add_argument("--seed", type=int, default=0, help="image i depends only on (seed, i)")
    ds.add_argument("--workers", type=int, default=2, help="processes (default: 2, both cores)")
    ds.add_argument("--world", default="paper_lab")
    ds.add_argument(
        "--renderers",
        default="auto",
        help="comma-separated renderers drawn per image, e.g. gl,tiny (default: auto, the world's)",
    )
    ds.add_argument(
        "--distractor-shapes",
        choices=["pool", "per_image"],
        default="pool",
        help="pool: a fixed set of shapes from the seed (default); per_image: new shapes in every image",
    )
    ds.add_argument(
        "--tello-fraction",
        type=float,
        default=0.0,
        help="fraction of frames with a Tello (class 1), alone or with Level I (default 0: Level I only)",
    )
    ds.add_argument(
        "--pad-view-fraction",
        type=float,
        default=0.0,
        help="fraction of frames that are hard negatives: Level I's empty pad seen from Level II's side "
        "(default 0)",
    )
    ds.add_argument(
        "--link-fraction",
        type=float,
        default=0.0,
        help="fraction of frames delivered through the Tello's H.264 video link after a short camera "
        "motion, half of them after lost frames (default 0)",
    )
    ds.add_argument("--json", action="store_true")
    ds.set_defaults(func=_cmd_detector_dataset)
    tr = det_sub.add_parser("train", help="train YOLOv4-tiny on a generated dataset (checkpoints, resume)")
    tr.add_argument("--config", default="detector_train", help="training config (in training/) name or path")
    tr.add_argument("--resume", action="store_true", help="continue from <checkpoint_dir>/last.pt")
    tr.add_argument("--epochs", type=int, help="stop after this many epochs (the schedule keeps its length)")
    tr.add_argument("--json", action="store_true")
    tr.set_defaults(func=_cmd_detector_train)
    ev = det_sub.add_parser("eval", help="mAP, precision / recall at the paper's operating point, PR curve")
    ev.add_argument("--data", default="data/level1_v1", help="dataset directory (default: data/level1_v1)")
    ev.add_argument("--split", default="test", help="split to evaluate (default: test, held out)")
    ev.add_argument("--weights", help="checkpoint (.pt) or, with --backend onnx, .onnx (default: shipped)")
    ev.add_argument("--backend", choices=["torch", "onnx"], default="torch", help="forward pass runtime")
    ev.add_argument(
        "--input-size", type=int, help="letterbox size, px (default: the checkpoint's inference size)"
    )
    ev.add_argument("--plot", default="runs/detector/pr_curve.png", help="PR-curve PNG to write")
    ev.add_argument("--json", action="store_true")
    ev.set_defaults(func=_cmd_detector_eval)
    ex = det_sub.add_parser("export", help="export the network to ONNX (for --backend onnx)")
    ex.add_argument("--weights", help="checkpoint to export (default: the shipped weights)")
    ex.add_argument("--out", help="ONNX file (default: beside the weights, same stem, .onnx)")
    ex.add_argument("--json", action="store_true")
    ex.set_defaults(func=_cmd_detector_export)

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
        return parser.parse_args(words)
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
