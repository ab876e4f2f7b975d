"""``marl-land detector``: the drone detector's synthetic dataset, training, evaluation and ONNX export."""

from __future__ import annotations

import argparse
from pathlib import Path

from marl_land import assets
from marl_land.cli_args import print_result

__all__ = ["add_parser"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``detector`` and its actions on the CLI's sub-parsers."""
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
    print_result(summary, args.json)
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
    print_result(result, args.json)
    return 0


def _cmd_detector_eval(args: argparse.Namespace) -> int:
    from marl_land.detection.detector import Detector
    from marl_land.detection.evaluate import evaluate_detector

    detector = Detector.load(args.weights, backend=args.backend, input_size=args.input_size)
    result = evaluate_detector(detector, args.data, args.split, plot=args.plot, progress=not args.json)
    result["weights"] = str(args.weights or "shipped")
    result["input_size"] = detector.config.input_size
    print_result(result, args.json)
    return 0


def _cmd_detector_export(args: argparse.Namespace) -> int:
    from marl_land.detection.export import export_onnx

    print_result(export_onnx(args.weights, args.out), args.json)
    return 0
