"""Single-class detection metrics, COCO style (the rules of ``pycocotools.cocoeval.COCOeval``).

Inputs, one entry per image (the two lists aligned, same length):

- ``detections_per_image[i] = (boxes, scores)``: ``(D_i, 4)`` ``[x, y, w, h]`` centre format, pixels, and
  ``(D_i,)`` confidences; an image without detections is ``([], [])``;
- ``ground_truth_per_image[i]``: ``(G_i, 4)`` ``[x, y, w, h]`` centre format, pixels; ``[]`` for none.

Matching follows COCOeval for one category, no crowd boxes and the "all" area range: in each image the
detections, highest score first, each take the still-unmatched ground-truth box of highest IoU, provided
that IoU is ``>= iou_threshold`` (COCO's inclusive test). Average precision is the mean of the
monotone-envelope precision sampled at the 101 recall points 0, 0.01, ..., 1 (0 where a recall point is
never reached), so it agrees with ``COCOeval`` to rounding.

More classes: :func:`per_class` keeps one class's detections and ground truth (detections labelled with a
class, e.g. their best class score), so that each function here gives that class's figure, as COCOeval does
per category; :func:`per_class_metrics` gives AP50 and the operating point's precision / recall per class.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marl_land.detection.boxes import as_boxes, box_iou

__all__ = [
    "COCO_IOU_THRESHOLDS",
    "RECALL_THRESHOLDS",
    "PRCurve",
    "PrecisionRecall",
    "average_precision",
    "map50",
    "map50_95",
    "per_class",
    "per_class_metrics",
    "pr_curve",
    "precision_recall_at",
]

#: COCO's recall sampling points, 0:0.01:1 (built as COCOeval builds them, for identical floats).
RECALL_THRESHOLDS: NDArray[np.float64] = np.linspace(0.0, 1.0, 101)
#: COCO's IoU thresholds 0.50:0.05:0.95.
COCO_IOU_THRESHOLDS: NDArray[np.float64] = np.linspace(0.5, 0.95, 10)

Detections = Sequence[tuple[ArrayLike, ArrayLike]]
GroundTruth = Sequence[ArrayLike]


@dataclass(frozen=True)
class PRCurve:
    """Precision/recall over the detections of all images ranked by decreasing score.

    ``scores[k]``, ``precision[k]``, ``recall[k]``: confidence of the k-th ranked detection and the raw
    precision / recall of the top ``k + 1`` (not interpolated). ``interpolated_precision`` is COCO's
    monotone envelope sampled at ``RECALL_THRESHOLDS`` (101 points); its mean is the AP.
    """

    scores: NDArray[np.float64]
    precision: NDArray[np.float64]
    recall: NDArray[np.float64]
    interpolated_precision: NDArray[np.float64]
    num_ground_truth: int


@dataclass(frozen=True)
class PrecisionRecall:
    """Counts and rates at one operating point; a rate whose denominator is 0 is reported as 0.0."""

    precision: float
    recall: float
    true_positives: int
    false_positives: int
    false_negatives: int


def _image_inputs(
    detections: tuple[ArrayLike, ArrayLike], ground_truth: ArrayLike, index: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    boxes = as_boxes(_numpy(detections[0]), f"detections_per_image[{index}] boxes")
    scores = np.asarray(_numpy(detections[1]), dtype=np.float64).reshape(-1)
    if scores.shape[0] != boxes.shape[0]:
        raise ValueError(f"detections_per_image[{index}]: {len(boxes)} boxes but {len(scores)} scores")
    gt = as_boxes(_numpy(ground_truth), f"ground_truth_per_image[{index}]")
    return boxes, scores, gt


def _numpy(x: Any) -> Any:
    """Tensors to numpy by duck typing (no torch import here)."""
    return x.detach().cpu().numpy() if hasattr(x, "detach") and hasattr(x, "cpu") else x


def _match(
    detections_per_image: Detections,
    ground_truth_per_image: GroundTruth,
    iou_thresholds: NDArray[np.float64],
    max_detections: int | None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], int]:
    """COCO greedy matching at each threshold.

    Returns the scores of all (kept) detections ranked as COCOeval ranks them, a ``(T, D)`` matched flag in
    that order, and the number of ground-truth boxes.
    """
    if len(detections_per_image) != len(ground_truth_per_image):
        raise ValueError(
            f"detections_per_image has {len(detections_per_image)} images, "
            f"ground_truth_per_image {len(ground_truth_per_image)}"
        )
    all_scores: list[NDArray[np.float64]] = []
    all_matched: list[NDArray[np.bool_]] = []
    num_gt = 0
    for i, (dets, gts) in enumerate(zip(detections_per_image, ground_truth_per_image, strict=True)):
        boxes, scores, gt = _image_inputs(dets, gts, i)
        num_gt += gt.shape[0]
        order = np.argsort(-scores, kind="mergesort")[:max_detections]  # COCOeval's per-image sort + cap
        boxes, scores = boxes[order], scores[order]
        matched = np.zeros((iou_thresholds.size, scores.size), dtype=bool)
        if scores.size and gt.shape[0]:
            ious = box_iou(boxes, gt)
            for t, thr in enumerate(iou_thresholds):
                floor = min(thr, 1 - 1e-10)  # COCOeval's cap, so a threshold of 1 still matches exact boxes
                gt_taken = np.zeros(gt.shape[0], dtype=bool)
                for d in range(scores.size):
                    ok = ~gt_taken & (ious[d] >= floor)
                    if not ok.any():
                        continue
                    best = ious[d][ok].max()
                    # COCOeval scans ground truth in order and replaces on ">=": the LAST best-IoU box wins.
                    g = np.flatnonzero(ok & (ious[d] == best))[-1]
                    gt_taken[g] = True
                    matched[t, d] = True
        all_scores.append(scores)
        all_matched.append(matched)
    scores = np.concatenate(all_scores) if all_scores else np.zeros(0)
    matched = np.concatenate(all_matched, axis=1) if all_matched else np.zeros((iou_thresholds.size, 0), bool)
    # Global rank: stable over the image order, as COCOeval.accumulate concatenates and mergesorts.
    rank = np.argsort(-scores, kind="mergesort")
    return scores[rank], matched[:, rank], num_gt


def _curve(scores: NDArray[np.float64], matched: NDArray[np.bool_], num_gt: int) -> PRCurve:
    tp = np.cumsum(matched).astype(np.float64)
    fp = np.cumsum(~matched).astype(np.float64)
    recall = tp / num_gt if num_gt else np.zeros_like(tp)
    precision = tp / (tp + fp + np.spacing(1))  # COCOeval's epsilon, kept for bit-level agreement
    # Monotone envelope (max precision at any higher recall), then COCO's left-searchsorted sampling.
    envelope = np.maximum.accumulate(precision[::-1])[::-1] if precision.size else precision
    idx = np.searchsorted(recall, RECALL_THRESHOLDS, side="left")
    reached = idx < envelope.size
    interp = np.zeros_like(RECALL_THRESHOLDS)
    interp[reached] = envelope[idx[reached]]
    return PRCurve(scores, precision, recall, interp, num_gt)


def pr_curve(
    detections_per_image: Detections,
    ground_truth_per_image: GroundTruth,
    iou_threshold: float = 0.5,
    max_detections: int | None = None,
) -> PRCurve:
    """Precision/recall curve at one IoU threshold (see :class:`PRCurve`).

    ``max_detections`` caps the detections per image (highest scores kept), as COCO's ``maxDets``; ``None``
    keeps all.
    """
    scores, matched, num_gt = _match(
        detections_per_image, ground_truth_per_image, np.array([float(iou_threshold)]), max_detections
    )
    return _curve(scores, matched[0], num_gt)


def average_precision(
    detections_per_image: Detections,
    ground_truth_per_image: GroundTruth,
    iou_threshold: float | Sequence[float] | NDArray[np.float64] = 0.5,
    max_detections: int | None = None,
) -> float:
    """COCO 101-point interpolated AP for one class, averaged over ``iou_threshold`` if it is a sequence.

    Returns NaN when there is no ground truth at all (COCOeval reports -1 there); 0.0 when there is ground
    truth but no detection.
    """
    thresholds = np.atleast_1d(np.asarray(iou_threshold, dtype=np.float64))
    scores, matched, num_gt = _match(detections_per_image, ground_truth_per_image, thresholds, max_detections)
    if num_gt == 0:
        return float("nan")
    return float(np.mean([_curve(scores, m, num_gt).interpolated_precision for m in matched]))


def map50(
    detections_per_image: Detections, ground_truth_per_image: GroundTruth, max_detections: int | None = None
) -> float:
    """AP at IoU 0.5 (COCO's AP50) for one class; see :func:`average_precision`."""
    return average_precision(detections_per_image, ground_truth_per_image, 0.5, max_detections)


def map50_95(
    detections_per_image: Detections, ground_truth_per_image: GroundTruth, max_detections: int | None = None
) -> float:
    """AP averaged over IoU 0.50:0.05:0.95 (COCO's headline AP), one class; see :func:`average_precision`."""
    thresholds = COCO_IOU_THRESHOLDS
    return average_precision(detections_per_image, ground_truth_per_image, thresholds, max_detections)


def precision_recall_at(
    detections_per_image: Detections,
    ground_truth_per_image: GroundTruth,
    conf: float,
    iou: float = 0.5,
) -> PrecisionRecall:
    """Precision and recall of the detections with score strictly above ``conf`` (the paper's filter).

    Matching is COCO's greedy one at IoU ``>= iou``; because it proceeds in score order, keeping only the
    detections above ``conf`` matches exactly as a prefix of the full ranking.
    """
    thresholds = np.array([float(iou)])
    scores, matched, num_gt = _match(detections_per_image, ground_truth_per_image, thresholds, None)
    keep = scores > conf
    tp = int(matched[0][keep].sum())
    fp = int(keep.sum()) - tp
    return PrecisionRecall(
        precision=tp / (tp + fp) if tp + fp else 0.0,
        recall=tp / num_gt if num_gt else 0.0,
        true_positives=tp,
        false_positives=fp,
        false_negatives=num_gt - tp,
    )


def per_class(
    detections_per_image: Detections,
    detection_classes: Sequence[ArrayLike],
    ground_truth_per_image: GroundTruth,
    ground_truth_classes: Sequence[ArrayLike],
    class_id: int,
) -> tuple[list[tuple[NDArray[np.float64], NDArray[np.float64]]], list[NDArray[np.float64]]]:
    """The detections and ground-truth boxes of class ``class_id`` only, per image.

    ``detection_classes[i]``: ``(D_i,)`` class of each detection of image ``i``; ``ground_truth_classes[i]``:
    ``(G_i,)`` class of each ground-truth box. Returns ``(detections, ground_truth)`` in the form the other
    functions of this module take.
    """
    n = len(detections_per_image)
    if not n == len(detection_classes) == len(ground_truth_per_image) == len(ground_truth_classes):
        raise ValueError("detections, their classes, ground truth and its classes must list the same images")
    dets: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
    gts: list[NDArray[np.float64]] = []
    for i in range(n):
        boxes, scores, gt = _image_inputs(detections_per_image[i], ground_truth_per_image[i], i)
        dc = np.asarray(_numpy(detection_classes[i])).reshape(-1)
        gc = np.asarray(_numpy(ground_truth_classes[i])).reshape(-1)
        if dc.shape[0] != boxes.shape[0] or gc.shape[0] != gt.shape[0]:
            raise ValueError(f"image {i}: one class per detection and per ground-truth box expected")
        d, g = dc.astype(np.int64) == class_id, gc.astype(np.int64) == class_id
        dets.append((boxes[d], scores[d]))
        gts.append(gt[g])
    return dets, gts


def per_class_metrics(
    detections_per_image: Detections,
    detection_classes: Sequence[ArrayLike],
    ground_truth_per_image: GroundTruth,
    ground_truth_classes: Sequence[ArrayLike],
    num_classes: int,
    conf: float = 0.5,
    iou: float = 0.5,
) -> list[dict[str, float | int]]:
    """Per class ``c`` (``0 .. num_classes - 1``): ``ap50`` (NaN without ground truth), ``precision`` and
    ``recall`` of the detections scoring above ``conf`` (COCO matching at IoU ``>= iou``), ``positives``
    (ground-truth boxes) and ``detections`` (above ``conf``), from class-labelled detections (see
    :func:`per_class`)."""
    out: list[dict[str, float | int]] = []
    for c in range(num_classes):
        d, g = per_class(
            detections_per_image, detection_classes, ground_truth_per_image, ground_truth_classes, c
        )
        pr = precision_recall_at(d, g, conf=conf, iou=iou)
        out.append(
            {
                "ap50": map50(d, g),
                "precision": pr.precision,
                "recall": pr.recall,
                "positives": int(sum(len(x) for x in g)),
                "detections": pr.true_positives + pr.false_positives,
            }
        )
    return out
