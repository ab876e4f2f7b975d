"""Accuracy of a :class:`~marl_land.detection.detector.Detector` (either backend) on one dataset split.

Each image of ``images/<split>/`` (the layout :mod:`.dataset` writes and :mod:`.train` reads, read with
:class:`~marl_land.detection.train.YoloDataset`'s listing and labels) goes through the deployed pipeline on
the original image: letterbox, forward, decode, back to image pixels (:meth:`Detector.candidates`), then
the paper's NMS. Boxes are ``[x, y, w, h]`` centre format in the original image's pixels.

Figures (COCO matching rules of :mod:`.metrics`):

- ``map50``, ``map50_95``: AP from the detections kept by NMS at a **low confidence threshold (0.001)**
  and the paper's NMS IoU (0.4), so the precision/recall curve extends to the detector's full recall
  (with the paper's 0.5 cut the curve would stop there and the AP would be understated);
- at the paper's operating point (NMS conf > 0.5, IoU 0.4; a detection is right when its IoU with an
  unmatched ground-truth box is >= 0.5): ``precision_at_conf_0.5``, ``recall_at_conf_0.5``, and
  ``recall_at_conf_0.5_min16px``, the recall over the ground-truth boxes whose width **and** height are
  both >= 16 px in the original image (at 480x360 -> 320 that is >= 10.7 px at the network's input);
- counts: ``images``, ``positives`` (ground-truth boxes), ``positives_min16px``, ``detections`` (kept at
  the operating point), ``true_positives``, ``false_positives``;
- ``latency_ms_median`` / ``_p95``: wall time of one operating-point call per image (the work of
  ``Detector.__call__``: candidates + the paper's NMS), image decoding from disk excluded.

- ``per_class``: per class name (the detector's classes and any class the labels hold), ``ap50``,
  ``precision_at_conf_0.5`` and ``recall_at_conf_0.5`` with each detection labelled with its best class and
  matched to that class's boxes only, ``recall_any_class_at_conf_0.5`` (the class's boxes found by a
  detection of any class: "a drone was found"), ``positives`` and ``detections``.

The figures above ``per_class`` are class-agnostic: a detection of any class matches a box of any class.
The operating point is fixed at the paper's values, whatever thresholds the detector was built with, so
the keys mean what they say.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from marl_land.detection.boxes import MATCH_IOU
from marl_land.detection.detector import Detector
from marl_land.detection.metrics import map50, map50_95, per_class_metrics, pr_curve, precision_recall_at
from marl_land.detection.nms import nms
from marl_land.detection.train import DetectorTrainConfig, YoloDataset

__all__ = ["AP_CONF", "MIN_SIDE_PX", "evaluate_detector", "plot_pr_curve"]

AP_CONF = 0.001
"""Confidence threshold of the detections the AP is computed from."""
PAPER_CONF, PAPER_NMS_IOU = 0.5, 0.4
MIN_SIDE_PX = 16.0
"""``recall_at_conf_0.5_min16px`` counts ground-truth boxes with ``w >= 16`` and ``h >= 16`` (image px)."""

Dets = list[tuple[np.ndarray, np.ndarray]]


def _split_dataset(data_dir: str | Path, split: str, input_size: int) -> YoloDataset:
    root = Path(data_dir)
    if not root.is_dir():
        raise ValueError(f"dataset not found: {root} (make it: marl-land detector dataset --out {root})")
    if not (root / "images" / split).is_dir():
        raise ValueError(
            f"split {split!r} not found: {root / 'images' / split} "
            f"(make it: marl-land detector dataset --out {root} --split {split} --seed N)"
        )
    # The training pipeline's own listing and label reader (its letterbox is the detector's, inside).
    return YoloDataset(root, split, DetectorTrainConfig(data_dir=str(root), input_size=input_size))


def _round(x: float, digits: int = 4) -> float | None:
    return None if not math.isfinite(x) else round(float(x), digits)


def evaluate_detector(
    detector: Detector,
    data_dir: str | Path,
    split: str = "test",
    plot: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Run ``detector`` on every image of ``data_dir``'s ``split`` and return the figures listed in the
    module docstring (rates rounded to 4 digits; an AP without any ground truth is None).

    ``plot``: also write the precision/recall curve (IoU 0.5, low-threshold detections) there as PNG.

    Raises:
        ValueError: the dataset folder or the split does not exist or holds no images (naming the path).
    """
    ds = _split_dataset(data_dir, split, detector.config.input_size)
    low: Dets = []
    paper: Dets = []
    gts: list[np.ndarray] = []
    paper_cls: list[np.ndarray] = []
    low_cls: list[np.ndarray] = []
    gt_cls: list[np.ndarray] = []
    latency_ms: list[float] = []
    indices: Any = range(len(ds))
    if progress:
        from tqdm import tqdm

        indices = tqdm(indices, desc=f"eval {split}", unit="img")
    for i in indices:
        bgr = cv2.imread(str(ds.images[i]), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"cannot read image {ds.images[i]}")
        rgb = np.ascontiguousarray(bgr[:, :, ::-1])
        h, w = rgb.shape[:2]
        t0 = time.perf_counter()
        boxes, scores, classes = detector.candidates_with_classes(rgb)
        keep = nms(boxes, scores, PAPER_CONF, PAPER_NMS_IOU)
        latency_ms.append((time.perf_counter() - t0) * 1e3)
        paper.append((boxes[keep], scores[keep]))
        paper_cls.append(classes[keep])
        k = nms(boxes, scores, AP_CONF, PAPER_NMS_IOU)
        low.append((boxes[k], scores[k]))
        low_cls.append(classes[k])
        labels = ds.labels_pixels(i, (w, h))
        gts.append(labels[:, 1:5])
        gt_cls.append(labels[:, 0].astype(np.int64))

    pr = precision_recall_at(paper, gts, conf=PAPER_CONF, iou=MATCH_IOU)
    large = [g[(g[:, 2] >= MIN_SIDE_PX) & (g[:, 3] >= MIN_SIDE_PX)] for g in gts]
    # Only the recall of this second matching is used: its "false positives" include hits on small boxes.
    pr_large = precision_recall_at(paper, large, conf=PAPER_CONF, iou=MATCH_IOU)
    n_large = int(sum(len(g) for g in large))
    result: dict[str, Any] = {
        "map50": _round(map50(low, gts)),
        "map50_95": _round(map50_95(low, gts)),
        "precision_at_conf_0.5": _round(pr.precision),
        "recall_at_conf_0.5": _round(pr.recall),
        "recall_at_conf_0.5_min16px": _round(pr_large.recall) if n_large else None,
        "images": len(ds),
        "positives": int(sum(len(g) for g in gts)),
        "positives_min16px": n_large,
        "detections": pr.true_positives + pr.false_positives,
        "true_positives": pr.true_positives,
        "false_positives": pr.false_positives,
        "latency_ms_median": round(float(np.median(latency_ms)), 2),
        "latency_ms_p95": round(float(np.percentile(latency_ms, 95)), 2),
        "per_class": _per_class(paper, paper_cls, low, low_cls, gts, gt_cls, detector.class_names),
        "backend": detector.backend,
        "data": str(ds.root),
        "split": split,
    }
    if plot is not None:
        plot_pr_curve(low, gts, plot, operating_point=(pr.recall, pr.precision), title=f"{split} split")
        result["plot"] = str(plot)
    return result


def _per_class(
    paper: Dets,
    paper_cls: list[np.ndarray],
    low: Dets,
    low_cls: list[np.ndarray],
    gts: list[np.ndarray],
    gt_cls: list[np.ndarray],
    names: Sequence[str],
) -> dict[str, dict[str, Any]]:
    """The ``per_class`` table (see the module docstring)."""
    n = max([len(names), *(int(c.max()) + 1 for c in gt_cls if c.size)])
    names = [*names, *(f"class{c}" for c in range(len(names), n))]
    low_m = per_class_metrics(low, low_cls, gts, gt_cls, n, conf=AP_CONF, iou=MATCH_IOU)
    paper_m = per_class_metrics(paper, paper_cls, gts, gt_cls, n, conf=PAPER_CONF, iou=MATCH_IOU)
    table: dict[str, dict[str, Any]] = {}
    for c, name in enumerate(names):
        own = [g[k == c] for g, k in zip(gts, gt_cls, strict=True)]
        found = precision_recall_at(paper, own, conf=PAPER_CONF, iou=MATCH_IOU)  # recall only: any class
        positives = int(paper_m[c]["positives"])
        table[name] = {
            "ap50": _round(float(low_m[c]["ap50"])),
            "precision_at_conf_0.5": _round(float(paper_m[c]["precision"])),
            "recall_at_conf_0.5": _round(float(paper_m[c]["recall"])) if positives else None,
            "recall_any_class_at_conf_0.5": _round(found.recall) if positives else None,
            "positives": positives,
            "detections": int(paper_m[c]["detections"]),
        }
    return table


def plot_pr_curve(
    detections: Dets,
    ground_truth: Sequence[np.ndarray],
    path: str | Path,
    operating_point: tuple[float, float] | None = None,
    title: str = "",
) -> None:
    """Write the precision/recall curve at IoU 0.5 (raw and COCO-interpolated) as a PNG.

    ``operating_point``: ``(recall, precision)`` marked on the curve (the paper's conf > 0.5).
    Uses matplotlib's Agg canvas directly: no pyplot state, no display needed.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from marl_land.detection.metrics import RECALL_THRESHOLDS

    curve = pr_curve(detections, ground_truth, iou_threshold=0.5)
    ap = float(np.mean(curve.interpolated_precision)) if curve.num_ground_truth else float("nan")
    fig = Figure(figsize=(5.0, 4.2), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(curve.recall, curve.precision, lw=1.0, color="0.6", label="raw")
    ax.plot(RECALL_THRESHOLDS, curve.interpolated_precision, lw=1.8, label=f"interpolated (AP50 {ap:.3f})")
    if operating_point is not None:
        ax.plot(*operating_point, "o", color="C3", label="conf > 0.5 (paper)")
    ax.set(xlabel="recall", ylabel="precision", xlim=(0, 1.01), ylim=(0, 1.01))
    ax.set_title(f"Level I detector, IoU 0.5{': ' + title if title else ''}")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
