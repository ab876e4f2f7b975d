"""Inference: an RGB image in, Level I's boxes out, filtered with the paper's NMS.

``Detector.load(path=None)`` reads a checkpoint written by :mod:`marl_land.detection.train` (the shipped
``agents/weights/level1_yolov4tiny.pt`` when ``path`` is None) with ``torch.load(weights_only=True)``;
calling the detector on an RGB uint8 image returns ``[(box, confidence), ...]`` with ``box`` the paper's
``[x, y, w, h]`` (centre, pixels of the given image) and ``confidence = objectness * class score``,
after ``nms(conf_threshold=0.5, iou_threshold=0.4)`` (the paper's values, configurable).

One call: letterbox to the network's input size (as in training), forward (torch, eval mode, no grad),
decode, map back to image pixels, NMS.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from marl_land import assets
from marl_land.detection.nms import nms
from marl_land.detection.train import letterbox
from marl_land.detection.yolo import YoloV4Tiny, YoloV4TinyConfig, decode

SHIPPED_WEIGHTS = "weights/level1_yolov4tiny.pt"
"""The shipped weights, relative to ``agents/``."""


class Detector:
    """YOLOv4-tiny detector of Level I with the paper's NMS.

    Args:
        model: the network (its weights loaded).
        config: its configuration (input size, anchors, classes).
        conf_threshold, iou_threshold: the NMS of the paper (0.5, 0.4).
        max_candidates: top-scoring raw boxes kept before NMS (bounds its cost on noisy frames).
    """

    def __init__(
        self,
        model: YoloV4Tiny,
        config: YoloV4TinyConfig,
        conf_threshold: float = 0.5,
        iou_threshold: float = 0.4,
        max_candidates: int = 300,
    ) -> None:
        self.model = model.eval()
        self.config = config
        self.conf_threshold = conf_threshold
        self.iou_threshold = iou_threshold
        self.max_candidates = max_candidates

    @classmethod
    def load(cls, path: str | Path | None = None, **kwargs: float) -> Detector:
        """Load a training checkpoint (``best.pt`` / ``last.pt``) or the shipped weights.

        Raises:
            ValueError: missing file, not a marl_land checkpoint, or weights that do not fit the network
                described in it (class count, anchors, width) -- naming the file and the problem.
        """
        file = Path(path) if path is not None else assets.data_dir("agents") / SHIPPED_WEIGHTS
        if not file.is_file():
            hint = "" if path is not None else " (none ship yet: train with `marl-land detector train`)"
            raise ValueError(f"detector weights not found: {file}{hint}")
        try:
            ckpt = torch.load(file, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises several types for a corrupt or foreign file
            raise ValueError(f"{file}: not a loadable weights file: {type(exc).__name__}: {exc}") from None
        if not isinstance(ckpt, dict) or not {"model", "model_config", "anchors"} <= set(ckpt):
            raise ValueError(
                f"{file}: not a marl_land detector checkpoint (needs model, model_config, anchors)"
            )
        mc = ckpt["model_config"]
        anchors = ckpt["anchors"]
        if len(anchors) != 6 or any(len(a) != 2 or min(a) <= 0 for a in anchors):
            raise ValueError(f"{file}: anchors must be six positive (w, h) pairs, got {anchors!r}")
        config = YoloV4TinyConfig(
            num_classes=int(mc["num_classes"]),
            input_size=int(mc["input_size"]),
            width=float(mc["width"]),
            anchors=tuple(tuple(float(v) for v in a) for a in anchors),
        )
        model = YoloV4Tiny(config)
        try:
            model.load_state_dict(ckpt["model"])
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[1:2] or [str(exc)]
            raise ValueError(f"{file}: weights do not fit the network in it: {first[0].strip()}") from None
        return cls(model, config, **kwargs)

    @torch.no_grad()
    def __call__(self, image: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """Kept detections of an RGB uint8 image (H, W, 3): ``[(box [x, y, w, h] pixels, confidence)]``."""
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
            raise ValueError(f"image must be a uint8 numpy array, got {getattr(image, 'dtype', type(image))}")
        if image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < 8:
            raise ValueError(f"image must be RGB of shape (H, W, 3) with H, W >= 8, got {image.shape}")
        size = self.config.input_size
        boxed, ratio, (pad_x, pad_y) = letterbox(image, size)
        x = torch.from_numpy(np.ascontiguousarray(boxed.transpose(2, 0, 1))).float().div_(255.0)[None]
        det = decode(self.model(x), self.config)[0]
        scores = det[:, 4] * det[:, 5:].max(1).values
        keep = torch.topk(scores, min(self.max_candidates, scores.numel())).indices
        boxes = det[keep, :4].double().numpy()
        scores_np = scores[keep].double().numpy()
        # Back to the image's pixels (the inverse of the letterbox).
        boxes[:, 0] = (boxes[:, 0] - pad_x) / ratio
        boxes[:, 1] = (boxes[:, 1] - pad_y) / ratio
        boxes[:, 2:] /= ratio
        kept = nms(boxes, scores_np, self.conf_threshold, self.iou_threshold)
        return [(boxes[i].astype(np.float32), float(scores_np[i])) for i in kept]
