"""YOLOv4-tiny in ``torch.nn``, following darknet's ``yolov4-tiny.cfg`` (AlexeyAB/darknet).

Boxes everywhere are ``[x, y, w, h]`` in input-image pixels with ``(x, y)`` the box centre and the origin at
the top-left corner (docs/architecture.md). The network maps a ``(B, 3, H, W)`` float image in ``[0, 1]``
(``H`` and ``W`` multiples of 32) to two raw head maps:

- head 0, stride 32: ``(B, 3 * (5 + C), H / 32, W / 32)``, anchors ``masks[0]``;
- head 1, stride 16: ``(B, 3 * (5 + C), H / 16, W / 16)``, anchors ``masks[1]``.

Channel layout of a head map: anchor-major, then ``[tx, ty, tw, th, obj, cls_0 .. cls_{C-1}]``, as darknet.
:func:`decode` turns the raw maps into ``(B, N, 4 + 1 + C)`` boxes and scores, :func:`encode` is its inverse
for targets, :class:`YoloLoss` is the training loss (CIoU box, BCE objectness and class).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

# The configuration lives in a torch-free module (ONNX Runtime inference imports only that); re-exported here.
from marl_land.detection.yolo_config import (  # noqa: F401
    DARKNET_ANCHORS_416,
    STRIDES,
    TWH_CLAMP,
    YoloV4TinyConfig,
)

# ---------------------------------------------------------------------------------------------------------
# Network


class ConvBnAct(nn.Sequential):
    """darknet ``[convolutional]``, ``batch_normalize=1, activation=leaky``: conv (no bias), BN, LeakyReLU."""

    def __init__(self, c_in: int, c_out: int, k: int, stride: int = 1) -> None:
        super().__init__(
            nn.Conv2d(c_in, c_out, k, stride, padding=k // 2, bias=False),
            nn.BatchNorm2d(c_out),
            nn.LeakyReLU(0.1, inplace=True),
        )


class CspTinyBlock(nn.Module):
    """One CSPDarknet53-tiny stage of width ``c``: ``(B, c_in, H, W) -> (B, 2c, H/2, W/2)``, plus the
    ``(B, c, H, W)`` 1x1 output (darknet's route target for the stride-16 head)."""

    def __init__(self, c_in: int, c: int) -> None:
        super().__init__()
        self.split = c // 2  # not `half`: that would hide nn.Module.half()
        self.conv1 = ConvBnAct(c_in, c, 3)
        self.conv2 = ConvBnAct(self.split, self.split, 3)
        self.conv3 = ConvBnAct(self.split, self.split, 3)
        self.conv4 = ConvBnAct(c, c, 1)
        self.pool = nn.MaxPool2d(2, 2)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        a = self.conv1(x)
        b1 = self.conv2(a[:, self.split :])  # [route] groups=2 group_id=1: the second half of the channels
        b2 = self.conv3(b1)
        c = self.conv4(torch.cat([b2, b1], 1))  # [route] layers=-1,-2
        return self.pool(torch.cat([a, c], 1)), c  # [route] layers=-6,-1, then [maxpool]


class YoloV4Tiny(nn.Module):
    """YOLOv4-tiny (CSPDarknet53-tiny backbone, two YOLO heads at strides 32 and 16)."""

    def __init__(self, config: YoloV4TinyConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config or YoloV4TinyConfig()
        ch = cfg.channels
        self.stem = nn.Sequential(ConvBnAct(3, ch(32), 3, 2), ConvBnAct(ch(32), ch(64), 3, 2))
        self.csp1 = CspTinyBlock(ch(64), ch(64))
        self.csp2 = CspTinyBlock(2 * ch(64), ch(128))
        self.csp3 = CspTinyBlock(2 * ch(128), ch(256))
        self.conv5 = ConvBnAct(2 * ch(256), ch(512), 3)
        self.neck = ConvBnAct(ch(512), ch(256), 1)
        self.head1 = nn.Sequential(ConvBnAct(ch(256), ch(512), 3), nn.Conv2d(ch(512), cfg.head_channels, 1))
        self.lateral = ConvBnAct(ch(256), ch(128), 1)
        self.head2 = nn.Sequential(
            ConvBnAct(ch(128) + ch(256), ch(256), 3), nn.Conv2d(ch(256), cfg.head_channels, 1)
        )
        self._init_head_bias()

    def _init_head_bias(self) -> None:
        # Objectness prior ~1 % (as YOLOv5's bias init): with the default 0 every one of the thousands of
        # cells starts at p = 0.5 and the "no object" BCE swamps the first steps.
        for head in (self.head1, self.head2):
            conv = head[-1]
            assert isinstance(conv, nn.Conv2d) and conv.bias is not None
            with torch.no_grad():
                bias = conv.bias.view(3, -1)
                bias.zero_()
                bias[:, 4] = math.log(0.01 / 0.99)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Raw head maps for ``x``: ``(B, 3, H, W)`` float RGB in ``[0, 1]``, ``H, W`` multiples of 32.

        Returns ``[stride-32 map, stride-16 map]``, each ``(B, 3 * (5 + C), H / s, W / s)`` (logits).
        """
        if x.ndim != 4 or x.shape[1] != 3 or x.shape[2] % 32 or x.shape[3] % 32:
            raise ValueError(f"expected (B, 3, H, W) with H, W multiples of 32, got {tuple(x.shape)}")
        x = self.stem(x)
        x, _ = self.csp1(x)
        x, _ = self.csp2(x)
        x, route16 = self.csp3(x)
        n = self.neck(self.conv5(x))
        out32 = self.head1(n)
        up = F.interpolate(self.lateral(n), scale_factor=2.0, mode="nearest")
        out16 = self.head2(torch.cat([up, route16], 1))  # [route] layers=-1,23
        return [out32, out16]


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters (BN weight and bias included, running statistics not)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


# ---------------------------------------------------------------------------------------------------------
# Decode / encode


def _head_view(raw: torch.Tensor, num_classes: int) -> torch.Tensor:
    """``(B, 3 * (5 + C), H, W) -> (B, 3, H, W, 5 + C)``."""
    b, _, h, w = raw.shape
    return raw.view(b, 3, 5 + num_classes, h, w).permute(0, 1, 3, 4, 2)


def _grid(h: int, w: int, like: torch.Tensor) -> torch.Tensor:
    """``(H, W, 2)`` cell indices ``(i, j)`` = (column, row), dtype / device of ``like``."""
    j, i = torch.meshgrid(
        torch.arange(h, device=like.device, dtype=like.dtype),
        torch.arange(w, device=like.device, dtype=like.dtype),
        indexing="ij",
    )
    return torch.stack([i, j], -1)


def decode_boxes(
    t: torch.Tensor, cell: torch.Tensor, anchor_wh: torch.Tensor, stride: float, scale_x_y: float
) -> torch.Tensor:
    """Raw ``(..., 4)`` ``[tx, ty, tw, th]`` -> ``(..., 4)`` ``[x, y, w, h]`` in pixels.

    ``cell`` ``(..., 2)`` is the ``(i, j)`` grid cell, ``anchor_wh`` ``(..., 2)`` pixels (both broadcast).
    ``x = (i + s * sigmoid(tx) - (s - 1) / 2) * stride``, ``w = exp(tw) * anchor_w``.
    """
    s = scale_x_y
    xy = (cell + s * torch.sigmoid(t[..., :2]) - 0.5 * (s - 1.0)) * stride
    wh = torch.exp(t[..., 2:4].clamp(max=TWH_CLAMP)) * anchor_wh
    return torch.cat([xy, wh], -1)


def encode(
    boxes: torch.Tensor,
    anchor_wh: torch.Tensor,
    stride: float,
    scale_x_y: float,
    grid_hw: tuple[int, int] | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse of :func:`decode_boxes`: ``(..., 4)`` ``[x, y, w, h]`` pixels -> ``(t, cell)``, ``t`` the
    ``(..., 4)`` raw ``[tx, ty, tw, th]`` and ``cell`` the ``(..., 2)`` grid cell.

    ``cell`` (long, ``(i, j)``) is the cell holding the centre, clipped into ``grid_hw = (H, W)`` when given
    (a centre exactly on the right / bottom image edge then lands in the last cell, still reachable thanks
    to ``scale_x_y > 1``). ``decode_boxes(*encode(b, a, st, s), a, st, s) == b`` up to rounding.
    """
    s = scale_x_y
    g = boxes[..., :2] / stride
    cell = torch.floor(g)
    if grid_hw is not None:
        cell[..., 0].clamp_(0, grid_hw[1] - 1)
        cell[..., 1].clamp_(0, grid_hw[0] - 1)
    sig = (g - cell + 0.5 * (s - 1.0)) / s
    eps = torch.finfo(boxes.dtype).eps
    t_xy = torch.logit(sig.clamp(eps, 1.0 - eps))
    t_wh = torch.log(boxes[..., 2:4] / anchor_wh)
    return torch.cat([t_xy, t_wh], -1), cell.long()


def decode(raw: Sequence[torch.Tensor], config: YoloV4TinyConfig) -> torch.Tensor:
    """Raw head maps (as :meth:`YoloV4Tiny.forward` returns) -> ``(B, N, 4 + 1 + C)``.

    Rows are ``[x, y, w, h, objectness, class scores...]``: boxes in input pixels (centre format),
    scores in ``[0, 1]`` (sigmoid). ``N = 3 * sum(H_l * W_l)``, heads in order (stride 32 first), then
    anchor, row, column. The detection confidence is ``objectness * class score``, as darknet.
    """
    out = []
    anchors_all = config.anchor_tensor(raw[0].device, raw[0].dtype)
    for level, r in enumerate(raw):
        p = _head_view(r, config.num_classes)
        _, _, h, w, _ = p.shape
        anchors = anchors_all[list(config.masks[level])].view(1, 3, 1, 1, 2)
        box = decode_boxes(p[..., :4], _grid(h, w, p), anchors, STRIDES[level], config.scale_x_y)
        out.append(torch.cat([box, torch.sigmoid(p[..., 4:])], -1).reshape(p.shape[0], -1, p.shape[-1]))
    return torch.cat(out, 1)


# ---------------------------------------------------------------------------------------------------------
# IoU / CIoU


def _wh_iou(wh1: torch.Tensor, wh2: torch.Tensor) -> torch.Tensor:
    """Pairwise IoU of shapes aligned at a common centre: ``(N, 2), (K, 2) -> (N, K)``."""
    inter = torch.minimum(wh1[:, None], wh2[None]).prod(-1)
    return inter / (wh1.prod(-1)[:, None] + wh2.prod(-1)[None] - inter)


def box_iou_pairwise(a: torch.Tensor, b: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    """Pairwise IoU of centre-format boxes: ``(N, 4), (M, 4) -> (N, M)``."""
    a1, a2 = a[:, None, :2] - a[:, None, 2:4] / 2, a[:, None, :2] + a[:, None, 2:4] / 2
    b1, b2 = b[None, :, :2] - b[None, :, 2:4] / 2, b[None, :, :2] + b[None, :, 2:4] / 2
    inter = (torch.minimum(a2, b2) - torch.maximum(a1, b1)).clamp(min=0).prod(-1)
    return inter / (a[:, None, 2:4].prod(-1) + b[None, :, 2:4].prod(-1) - inter + eps)


def ciou(pred: torch.Tensor, target: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    """Complete IoU (Zheng et al. 2020) of matching centre-format boxes: ``(..., 4), (..., 4) -> (...)``.

    ``CIoU = IoU - rho^2 / c^2 - alpha * v`` with ``rho`` the centre distance, ``c`` the diagonal of the
    smallest enclosing box, ``v = 4 / pi^2 * (atan(w_t / h_t) - atan(w_p / h_p))^2`` and
    ``alpha = v / (1 - IoU + v)`` (held constant in the backward pass, as the paper prescribes).
    Equals 1 for identical boxes and is never above the IoU.
    """
    p1, p2 = pred[..., :2] - pred[..., 2:4] / 2, pred[..., :2] + pred[..., 2:4] / 2
    t1, t2 = target[..., :2] - target[..., 2:4] / 2, target[..., :2] + target[..., 2:4] / 2
    inter = (torch.minimum(p2, t2) - torch.maximum(p1, t1)).clamp(min=0).prod(-1)
    union = pred[..., 2:4].prod(-1) + target[..., 2:4].prod(-1) - inter
    iou = inter / (union + eps)
    c2 = ((torch.maximum(p2, t2) - torch.minimum(p1, t1)) ** 2).sum(-1) + eps
    rho2 = ((pred[..., :2] - target[..., :2]) ** 2).sum(-1)
    v = (4.0 / math.pi**2) * (
        torch.atan(target[..., 2] / (target[..., 3] + eps)) - torch.atan(pred[..., 2] / (pred[..., 3] + eps))
    ) ** 2
    with torch.no_grad():
        alpha = v / (1.0 - iou + v + eps)
    return iou - rho2 / c2 - alpha * v


# ---------------------------------------------------------------------------------------------------------
# Anchors


def _wh_iou_np(wh: np.ndarray, centres: np.ndarray) -> np.ndarray:
    inter = np.minimum(wh[:, None], centres[None]).prod(-1)
    return inter / (wh.prod(-1)[:, None] + centres.prod(-1)[None] - inter)


def kmeans_anchors(wh: np.ndarray, k: int = 6, seed: int = 0, max_iter: int = 300) -> np.ndarray:
    """k-means over box shapes with the YOLO distance ``1 - IoU`` (shapes aligned at a common centre).

    Args:
        wh: ``(N, 2)`` box widths and heights in pixels, ``N >= k``, all positive.
        k: number of anchors.
        seed: seed of the k-means++ initialisation (the result is a function of ``wh, k, seed``).
        max_iter: iteration cap (Lloyd steps stop early once assignments no longer change).

    Returns:
        ``(k, 2)`` float64 anchors in pixels, sorted by area (smallest first), each the mean of its cluster.
    """
    wh = np.asarray(wh, dtype=np.float64).reshape(-1, 2)
    if len(wh) < k or k < 1:
        raise ValueError(f"need at least k={k} boxes, got {len(wh)}")
    if not np.all(wh > 0):
        raise ValueError("widths and heights must be positive")
    rng = np.random.default_rng(seed)
    # k-means++ seeding under the same distance: far-apart shapes first, so clusters are not merged.
    centres = wh[[rng.integers(len(wh))]]
    while len(centres) < k:
        d = (1.0 - _wh_iou_np(wh, centres)).min(1) ** 2
        idx = rng.choice(len(wh), p=d / d.sum()) if d.sum() > 0 else rng.integers(len(wh))
        centres = np.vstack([centres, wh[idx]])
    assign = np.full(len(wh), -1)
    for _ in range(max_iter):
        iou = _wh_iou_np(wh, centres)
        new = iou.argmax(1)
        if np.array_equal(new, assign):
            break
        assign = new
        for c in range(k):
            members = wh[assign == c]
            # An empty cluster takes the worst-fitted shape instead of vanishing.
            centres[c] = members.mean(0) if len(members) else wh[iou.max(1).argmin()]
    return centres[np.argsort(centres.prod(1), kind="stable")]


# ---------------------------------------------------------------------------------------------------------
# Loss


class YoloLoss(nn.Module):
    """YOLOv4 loss: CIoU box + BCE objectness + BCE class, darknet-style target assignment.

    Assignment: each ground-truth box goes to the anchor (of all six) whose shape fits it best by IoU, in
    the cell of its centre on the head owning that anchor; every other anchor with shape IoU above
    ``config.iou_t`` gets the box too (darknet's ``iou_thresh``), so a box may train several predictors.
    Objectness: target 1 at assigned predictors, 0 elsewhere, except unassigned predictions whose decoded
    box already overlaps a ground truth by IoU > ``ignore_thresh`` (no penalty: they are not wrong).
    Each term is a sum over predictors divided by the batch size, as darknet sums its deltas per image;
    the box term is scaled by ``iou_normalizer`` (0.07), objectness and class by 1.
    """

    def __init__(self, config: YoloV4TinyConfig | None = None) -> None:
        super().__init__()
        self.config = config or YoloV4TinyConfig()

    def forward(
        self, raw: Sequence[torch.Tensor], targets: Sequence[torch.Tensor]
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """Loss for one batch.

        Args:
            raw: head maps from :meth:`YoloV4Tiny.forward` (stride 32 first).
            targets: per image, an ``(M, 5)`` tensor ``[class, x, y, w, h]`` in input pixels (``M`` may be 0).

        Returns:
            ``(loss, parts)``: the scalar loss (differentiable) and the detached ``"box"``, ``"obj"``,
            ``"cls"`` terms and the number of assigned predictors ``"positives"``.
        """
        cfg = self.config
        bsz = raw[0].shape[0]
        if len(targets) != bsz:
            raise ValueError(f"{len(targets)} target tensors for a batch of {bsz}")
        ref = raw[0]
        tgt = [t.to(ref.device, ref.dtype).reshape(-1, 5) for t in targets]
        # (T, 6): [image index, class, x, y, w, h]
        all_t = torch.cat(
            [
                torch.cat([torch.full((len(t), 1), b, dtype=ref.dtype, device=ref.device), t], 1)
                for b, t in enumerate(tgt)
            ]
        )
        anchors = cfg.anchor_tensor(ref.device, ref.dtype)
        shape_iou = _wh_iou(all_t[:, 4:6], anchors)  # (T, 6)
        assigned = shape_iou > cfg.iou_t
        if len(all_t):
            assigned[torch.arange(len(all_t), device=ref.device), shape_iou.argmax(1)] = True

        box_loss = ref.new_zeros(())
        obj_loss = ref.new_zeros(())
        cls_loss = ref.new_zeros(())
        positives = 0
        for level, r in enumerate(raw):
            p = _head_view(r, cfg.num_classes)  # (B, 3, H, W, 5 + C)
            _, _, h, w, _ = p.shape
            stride = STRIDES[level]
            mask = list(cfg.masks[level])
            level_anchors = anchors[mask]
            obj_target = torch.zeros(p.shape[:4], dtype=ref.dtype, device=ref.device)

            # Ignore mask from the current predictions (no gradient through it).
            with torch.no_grad():
                pred_boxes = decode_boxes(
                    p[..., :4], _grid(h, w, p), level_anchors.view(1, 3, 1, 1, 2), stride, cfg.scale_x_y
                )
                obj_weight = torch.ones_like(obj_target)
                for b, t in enumerate(tgt):
                    if len(t):
                        best = box_iou_pairwise(pred_boxes[b].reshape(-1, 4), t[:, 1:5]).max(1).values
                        obj_weight[b].view(-1)[best > cfg.ignore_thresh] = 0.0

            ti, ai = assigned[:, mask].nonzero(as_tuple=True)  # target index, anchor slot on this head
            if len(ti):
                t = all_t[ti]
                bi = t[:, 0].long()
                _, cell = encode(t[:, 2:6], level_anchors[ai], stride, cfg.scale_x_y, grid_hw=(h, w))
                gi, gj = cell[:, 0], cell[:, 1]
                pp = p[bi, ai, gj, gi]  # (n, 5 + C)
                pbox = decode_boxes(pp[:, :4], cell.to(ref.dtype), level_anchors[ai], stride, cfg.scale_x_y)
                box_loss = box_loss + (1.0 - ciou(pbox, t[:, 2:6])).sum()
                cls_t = F.one_hot(t[:, 1].long(), cfg.num_classes).to(ref.dtype)
                cls_loss = cls_loss + F.binary_cross_entropy_with_logits(pp[:, 5:], cls_t, reduction="sum")
                obj_target[bi, ai, gj, gi] = 1.0
                obj_weight[bi, ai, gj, gi] = 1.0
                positives += len(ti)
            obj_loss = obj_loss + F.binary_cross_entropy_with_logits(
                p[..., 4], obj_target, weight=obj_weight, reduction="sum"
            )

        box_loss = box_loss * cfg.iou_normalizer / bsz
        obj_loss = obj_loss / bsz
        cls_loss = cls_loss / bsz
        loss = box_loss + obj_loss + cls_loss
        parts = {
            "box": float(box_loss.detach()),
            "obj": float(obj_loss.detach()),
            "cls": float(cls_loss.detach()),
            "positives": float(positives),
        }
        return loss, parts
