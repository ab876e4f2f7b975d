"""The letterbox of the detector's input (training and inference), in numpy and OpenCV only.

Kept apart from :mod:`marl_land.detection.train` (which re-exports it) so that inference through ONNX
Runtime does not import torch.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["PAD_VALUE", "letterbox", "letterbox_boxes"]

PAD_VALUE = 114
"""Grey level of the letterbox's padding (YOLOv5's)."""


def letterbox(image: np.ndarray, size: int) -> tuple[np.ndarray, float, tuple[int, int]]:
    """Resize ``image`` (H, W, 3) into ``size x size`` keeping its aspect, padding with grey 114.

    Returns ``(out, ratio, (pad_x, pad_y))``: a pixel ``(x, y)`` of the input lands at
    ``(x * ratio + pad_x, y * ratio + pad_y)``.
    """
    h, w = image.shape[:2]
    ratio = min(size / w, size / h)
    nw, nh = int(round(w * ratio)), int(round(h * ratio))
    pad_x, pad_y = (size - nw) // 2, (size - nh) // 2
    out = np.full((size, size, image.shape[2]), PAD_VALUE, dtype=image.dtype)
    interp = cv2.INTER_AREA if ratio < 1 else cv2.INTER_LINEAR
    out[pad_y : pad_y + nh, pad_x : pad_x + nw] = cv2.resize(image, (nw, nh), interpolation=interp)
    return out, ratio, (pad_x, pad_y)


def letterbox_boxes(boxes: np.ndarray, ratio: float, pad: tuple[float, float]) -> np.ndarray:
    """Map ``(N, 4)`` centre-format ``[x, y, w, h]`` input pixels through :func:`letterbox`'s transform."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4).copy()
    b[:, :4] *= ratio
    b[:, 0] += pad[0]
    b[:, 1] += pad[1]
    return b
