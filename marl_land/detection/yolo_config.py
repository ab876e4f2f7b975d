"""What inference needs of YOLOv4-tiny without torch: the configuration and the decode of the head maps.

:class:`YoloV4TinyConfig` describes the network (:mod:`marl_land.detection.yolo` builds it in ``torch.nn``
and re-exports everything here); :func:`decode_numpy` is :func:`marl_land.detection.yolo.decode` in numpy,
for the ONNX Runtime backend of :class:`~marl_land.detection.detector.Detector`, so that running the
detector there never imports torch (about 1.5 s of start-up per process on the development machines).
Boxes are ``[x, y, w, h]`` in input-image pixels, ``(x, y)`` the centre (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import torch

CLASS_NAMES: tuple[str, ...] = ("level_1", "tello")
"""Names of the detector's classes, class ``i`` first: Level I's ``level1_quad`` (the 1-class detector's only
class) and the Tello. A network of ``C`` classes has the first ``C``."""

AIRFRAME_CLASSES: dict[str, str] = {"level1_quad": "level_1", "tello": "tello"}
"""The detector class (a :data:`CLASS_NAMES` name) of each airframe of ``worlds/models/`` that has one."""

# yolov4-tiny.cfg anchors (w, h) in pixels at 416 x 416, smallest first.
DARKNET_ANCHORS_416: tuple[tuple[float, float], ...] = (
    (10.0, 14.0),
    (23.0, 27.0),
    (37.0, 58.0),
    (81.0, 82.0),
    (135.0, 169.0),
    (344.0, 319.0),
)
# Strides of the two heads, in the order the model returns them.
STRIDES: tuple[int, int] = (32, 16)
# Upper bound on tw/th before exp(): exp(8) ~ 3000 x the anchor, far beyond any image, yet no overflow
# (float16 included) while the weights are still random or diverging.
TWH_CLAMP: float = 8.0


@dataclass(frozen=True)
class YoloV4TinyConfig:
    """Hyper-parameters of YOLOv4-tiny.

    Attributes:
        num_classes: number of object classes ``C`` (1: the Level I drone).
        input_size: square training / inference resolution in pixels; a multiple of 32.
        width: channel multiplier; every backbone / neck width is ``max(8, round(c * width / 8) * 8)``.
            The head outputs ``3 * (5 + C)`` channels regardless.
        anchors: six ``(w, h)`` pairs in pixels at ``input_size``, smallest first. ``None`` (default) scales
            darknet's 416-pixel anchors by ``input_size / 416``.
        masks: anchor indices per head, stride 32 first. darknet's stock cfg says ``3,4,5`` and ``1,2,3``;
            the second is a known typo (anchor 3 is used twice, anchor 0 never), so this uses ``0,1,2``.
        scale_x_y: grid-sensitivity factor ``s`` of the centre decode (lets a centre reach the cell edges).
        iou_normalizer: weight of the CIoU box loss (darknet's ``iou_normalizer``).
        ignore_thresh: predictions overlapping a ground-truth box by more than this IoU get no
            "no object" penalty.
        iou_t: besides the best anchor, every anchor whose shape IoU with the box exceeds this is also
            assigned (darknet's ``iou_thresh``; 0.213 is the value of yolov4.cfg, the tiny cfg leaves it off).
    """

    num_classes: int = 1
    input_size: int = 320
    width: float = 1.0
    anchors: tuple[tuple[float, float], ...] | None = None
    masks: tuple[tuple[int, ...], ...] = ((3, 4, 5), (0, 1, 2))
    scale_x_y: float = 1.05
    iou_normalizer: float = 0.07
    ignore_thresh: float = 0.7
    iou_t: float = 0.213

    def __post_init__(self) -> None:
        if self.num_classes < 1:
            raise ValueError(f"num_classes must be >= 1, got {self.num_classes}")
        if self.input_size <= 0 or self.input_size % 32:
            raise ValueError(f"input_size must be a positive multiple of 32, got {self.input_size}")
        if self.width <= 0:
            raise ValueError(f"width must be > 0, got {self.width}")
        if self.anchors is None:
            k = self.input_size / 416.0
            anchors = tuple((w * k, h * k) for w, h in DARKNET_ANCHORS_416)
        else:
            anchors = tuple((float(w), float(h)) for w, h in self.anchors)
        object.__setattr__(self, "anchors", anchors)
        if len(anchors) != 6 or any(w <= 0 or h <= 0 for w, h in anchors):
            raise ValueError("anchors must be six positive (w, h) pairs")
        if len(self.masks) != 2 or sorted(i for m in self.masks for i in m) != list(range(6)):
            raise ValueError("masks must split anchors 0..5 between the two heads")

    def channels(self, c: int) -> int:
        """Channel count for a darknet width ``c`` under the multiplier: a multiple of 8, at least 8."""
        return max(8, int(round(c * self.width / 8.0)) * 8)

    @property
    def head_channels(self) -> int:
        """Output channels of each head: ``3 * (5 + C)``."""
        return 3 * (5 + self.num_classes)

    def anchor_tensor(
        self, device: torch.device | None = None, dtype: torch.dtype | None = None
    ) -> torch.Tensor:
        """All six anchors as a ``(6, 2)`` tensor of pixels (``dtype`` None: float32)."""
        import torch  # here, not at the top: inference through ONNX Runtime never loads torch

        return torch.tensor(self.anchors, device=device, dtype=torch.float32 if dtype is None else dtype)


def decode_numpy(raw: Sequence[np.ndarray], config: YoloV4TinyConfig) -> np.ndarray:
    """Raw head maps ``(B, 3 * (5 + C), H, W)`` (stride 32 first) -> ``(B, N, 4 + 1 + C)``, in numpy.

    The same rows, in the same order, as :func:`marl_land.detection.yolo.decode`: ``[x, y, w, h,
    objectness, class scores...]``, boxes in input pixels (centre format), scores in ``[0, 1]``; the same
    float32 operations, so the two agree to float32 rounding (``exp`` and the sigmoid of numpy and torch may
    differ in the last bit).
    """
    out = []
    anchors_all = np.asarray(config.anchors, dtype=np.float32)
    # The scalars as torch rounds them: the offset computed in double, then each one cast to float32.
    s = np.float32(config.scale_x_y)
    offset = np.float32(0.5 * (config.scale_x_y - 1.0))
    for level, r in enumerate(raw):
        b, _, h, w = r.shape
        p = np.asarray(r, dtype=np.float32).reshape(b, 3, 5 + config.num_classes, h, w)
        p = p.transpose(0, 1, 3, 4, 2)  # (B, 3, H, W, 5 + C), as yolo._head_view
        anchors = anchors_all[list(config.masks[level])].reshape(1, 3, 1, 1, 2)
        j, i = np.meshgrid(np.arange(h, dtype=np.float32), np.arange(w, dtype=np.float32), indexing="ij")
        cell = np.stack([i, j], -1)  # (H, W, 2): (column, row)
        xy = (cell + s * _sigmoid(p[..., :2]) - offset) * np.float32(STRIDES[level])
        wh = np.exp(np.minimum(p[..., 2:4], np.float32(TWH_CLAMP))) * anchors
        rows = np.concatenate([xy, wh, _sigmoid(p[..., 4:])], -1)
        out.append(rows.reshape(b, -1, rows.shape[-1]))
    return np.concatenate(out, 1)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """Logistic function in float32 (``1 / (1 + exp(-x))``; exp overflows to inf for x < -88: gives 0)."""
    with np.errstate(over="ignore"):
        return np.float32(1.0) / (np.float32(1.0) + np.exp(-x))
