"""Axis-aligned bounding-box helpers (numpy).

Box formats, all in pixels with the image origin at the top-left, x right, y down (docs/architecture.md):

- ``"xywh"``: ``[x, y, w, h]`` with ``(x, y)`` the box *centre* and ``w, h >= 0`` its size — the paper's
  blob format and the project-wide contract;
- ``"xyxy"``: ``[x1, y1, x2, y2]``, the top-left and bottom-right corners (``x1 <= x2``, ``y1 <= y2``).

Arrays are ``(..., 4)`` float64; the pairwise functions take ``(N, 4)`` and ``(M, 4)``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

BoxFormat = Literal["xywh", "xyxy"]

__all__ = ["BoxFormat", "as_boxes", "box_area", "box_iou", "clip_to_image", "xywh_to_xyxy", "xyxy_to_xywh"]


def as_boxes(boxes: ArrayLike, name: str = "boxes") -> NDArray[np.float64]:
    """``boxes`` as an ``(N, 4)`` float64 array; any empty input (``[]``, ``(0,)``) gives ``(0, 4)``.

    Raises ``ValueError`` (naming ``name``) for any other shape.
    """
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 4), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name} must have shape (N, 4), got {arr.shape}")
    return arr


def xywh_to_xyxy(boxes: ArrayLike) -> NDArray[np.float64]:
    """Centre ``[x, y, w, h]`` -> corners ``[x1, y1, x2, y2]`` (pixels), for any ``(..., 4)`` array."""
    b = np.asarray(boxes, dtype=np.float64)
    half = b[..., 2:4] / 2.0
    return np.concatenate([b[..., 0:2] - half, b[..., 0:2] + half], axis=-1)


def xyxy_to_xywh(boxes: ArrayLike) -> NDArray[np.float64]:
    """Corners ``[x1, y1, x2, y2]`` -> centre ``[x, y, w, h]`` (pixels), for any ``(..., 4)`` array."""
    b = np.asarray(boxes, dtype=np.float64)
    return np.concatenate([(b[..., 0:2] + b[..., 2:4]) / 2.0, b[..., 2:4] - b[..., 0:2]], axis=-1)


def clip_to_image(boxes: ArrayLike, image_size: tuple[int, int]) -> NDArray[np.float64]:
    """Centre ``[x, y, w, h]`` boxes ``(..., 4)`` cut to the image ``image_size = (width, height)``: the
    part of each box inside ``[0, width] x [0, height]`` (pixels), as centre boxes; one wholly outside
    gets a zero width or height. The labels are the visible part of an object, so a box is too."""
    c = xywh_to_xyxy(boxes)
    w, h = image_size
    c[..., 0::2] = np.clip(c[..., 0::2], 0.0, float(w))
    c[..., 1::2] = np.clip(c[..., 1::2], 0.0, float(h))
    return xyxy_to_xywh(c)


def box_area(boxes: ArrayLike, fmt: BoxFormat = "xywh") -> NDArray[np.float64]:
    """Area in pixels² of each box of a ``(..., 4)`` array; inverted ``xyxy`` corners count as area 0."""
    b = np.asarray(boxes, dtype=np.float64)
    if fmt == "xywh":
        return b[..., 2] * b[..., 3]
    if fmt == "xyxy":
        return np.clip(b[..., 2] - b[..., 0], 0.0, None) * np.clip(b[..., 3] - b[..., 1], 0.0, None)
    raise ValueError(f"fmt must be 'xywh' or 'xyxy', got {fmt!r}")


def box_iou(a: ArrayLike, b: ArrayLike, fmt: BoxFormat = "xywh") -> NDArray[np.float64]:
    """Pairwise intersection over union, ``(N, M)`` in [0, 1], of boxes ``a`` ``(N, 4)`` and ``b`` ``(M, 4)``.

    Both in ``fmt`` (default the contract's centre ``xywh``). A pair whose union is empty (two zero-area
    boxes) has IoU 0, never NaN; a zero-area box has IoU 0 with anything.
    """
    if fmt not in ("xywh", "xyxy"):
        raise ValueError(f"fmt must be 'xywh' or 'xyxy', got {fmt!r}")
    a = as_boxes(a, "a")
    b = as_boxes(b, "b")
    ca = xywh_to_xyxy(a) if fmt == "xywh" else a
    cb = xywh_to_xyxy(b) if fmt == "xywh" else b
    lo = np.maximum(ca[:, None, 0:2], cb[None, :, 0:2])
    hi = np.minimum(ca[:, None, 2:4], cb[None, :, 2:4])
    iw = np.clip(hi[..., 0] - lo[..., 0], 0.0, None)
    ih = np.clip(hi[..., 1] - lo[..., 1], 0.0, None)
    inter = iw * ih
    union = box_area(a, fmt)[:, None] + box_area(b, fmt)[None, :] - inter
    # Divide only where the union is non-empty: 0/0 would be NaN for pairs of degenerate boxes.
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0.0)


MATCH_IOU = 0.5
"""A detection matches a true box at this IoU or more (the detector's mAP50 criterion): the detector's
evaluation, the runner's detector figures and the emulator's fit all count hits with it."""


def touches_border(box: ArrayLike, image_size: tuple[int, int], margin_px: float = 1.0) -> bool:
    """Whether a (clipped) ``[x, y, w, h]`` box (centre form, px) reaches within ``margin_px`` of the
    border of an image of ``image_size = (width, height)``: the object is partly out of view."""
    x, y, bw, bh = (float(v) for v in np.asarray(box, dtype=float).reshape(4))
    w, h = image_size
    return (
        x - bw / 2 < margin_px
        or x + bw / 2 > w - 1 - margin_px
        or y - bh / 2 < margin_px
        or y + bh / 2 > h - 1 - margin_px
    )
