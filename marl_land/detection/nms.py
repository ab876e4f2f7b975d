"""The paper's Non-Maximum Suppression (Section II-C, "Collision avoidance").

Procedure, exactly as written there:

1. ``P' = {p in P : c_score(p) > conf_threshold}`` (strictly greater; 0.5 in the paper);
2. take the highest-scoring box left in ``P'`` and keep it;
3. remove from ``P'`` every other box whose IoU with it *exceeds* ``iou_threshold`` (strictly; 0.4 in the
   paper);
4. repeat from 2 until ``P'`` is empty.

Boxes are ``[x, y, w, h]`` with ``(x, y)`` the centre, in pixels (docs/architecture.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from marl_land.detection.boxes import as_boxes, box_iou

__all__ = ["nms"]


def _to_numpy(x: Any) -> NDArray[np.float64]:
    """numpy view of an array-like or torch tensor (duck-typed, so this module never imports torch)."""
    if hasattr(x, "detach") and hasattr(x, "cpu"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def _check_threshold(value: float, name: str) -> float:
    value = float(value)
    if not (0.0 <= value <= 1.0):  # also rejects NaN
        raise ValueError(f"{name} must be in [0, 1], got {value}")
    return value


def nms(
    boxes: Any,
    scores: Any,
    conf_threshold: float = 0.5,
    iou_threshold: float = 0.4,
) -> NDArray[np.int64]:
    """Indices of the boxes the paper's NMS keeps, in decreasing score order.

    Args:
        boxes: ``(N, 4)`` ``[x, y, w, h]`` centre format, pixels, ``w, h >= 0`` (numpy, list or torch tensor).
        scores: ``(N,)`` confidence scores (numpy, list or torch tensor).
        conf_threshold: a box is a candidate only if its score is strictly greater than this, in [0, 1].
        iou_threshold: a candidate is suppressed by a kept box when their IoU is strictly greater than this,
            in [0, 1].

    Returns:
        ``int64`` indices into the inputs, highest score first. Equal scores are broken deterministically by
        the lower input index first (a stable sort), so the result does not depend on the backend.

    Raises:
        ValueError: naming the argument, for wrong shapes, non-finite values, negative sizes or thresholds
            outside [0, 1].
    """
    conf_threshold = _check_threshold(conf_threshold, "conf_threshold")
    iou_threshold = _check_threshold(iou_threshold, "iou_threshold")
    b = as_boxes(_to_numpy(boxes), "boxes")
    s = _to_numpy(scores)
    if s.size == 0:
        s = s.reshape(0)
    if s.ndim != 1 or s.shape[0] != b.shape[0]:
        raise ValueError(f"scores must have shape ({b.shape[0]},) to match boxes, got {s.shape}")
    if not np.isfinite(b).all():
        raise ValueError("boxes must be finite")
    if (b[:, 2:4] < 0.0).any():
        raise ValueError("boxes must have non-negative width and height")
    if not np.isfinite(s).all():
        raise ValueError("scores must be finite")

    candidates = np.flatnonzero(s > conf_threshold)  # P'
    if candidates.size == 0:
        return np.zeros(0, dtype=np.int64)
    # Highest score first; the stable sort keeps ascending input index among equal scores.
    order = candidates[np.argsort(-s[candidates], kind="stable")]
    # One IoU matrix for all candidates (N² is trivial for a few hundred boxes), then the paper's greedy loop
    # over rows: each kept box removes every not-yet-removed candidate it overlaps by more than the threshold.
    overlaps = box_iou(b[order], b[order]) > iou_threshold
    removed = np.zeros(order.size, dtype=bool)
    kept: list[int] = []
    for i in range(order.size):
        if removed[i]:
            continue
        kept.append(i)
        removed |= overlaps[i]
    return order[np.asarray(kept, dtype=np.int64)].astype(np.int64)
