"""Level II's learned detector of Level I and its post-processing (the paper's Section II-B/C).

Boxes everywhere are ``[x, y, w, h]`` with ``(x, y)`` the centre, in pixels, image origin top-left
(docs/architecture.md). Nothing here imports :mod:`marl_land.sim`, :mod:`marl_land.envs`,
:mod:`marl_land.policies` or PyBullet: a detector sees only images.
"""

from typing import TYPE_CHECKING

from marl_land.detection.boxes import box_area, box_iou, clip_to_image, xywh_to_xyxy, xyxy_to_xywh
from marl_land.detection.metrics import average_precision, map50, map50_95, pr_curve, precision_recall_at
from marl_land.detection.nms import nms

if TYPE_CHECKING:  # imported on first use at run time (__getattr__)
    from marl_land.detection.detector import Detector

__all__ = [
    "Detector",
    "average_precision",
    "box_area",
    "box_iou",
    "clip_to_image",
    "map50",
    "map50_95",
    "nms",
    "pr_curve",
    "precision_recall_at",
    "xywh_to_xyxy",
    "xyxy_to_xywh",
]


def __getattr__(name: str) -> object:
    # `Detector` (`marl_land.detection.Detector.load(path=None)`) is imported on first use, so
    # that NMS and the metrics do not pull in torch.
    if name == "Detector":
        from marl_land.detection.detector import Detector

        return Detector
    raise AttributeError(f"module 'marl_land.detection' has no attribute {name!r}")
