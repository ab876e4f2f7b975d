"""Training of Level II's YOLOv4-tiny detector of Level I on a dataset from :mod:`.dataset`.

Layout read (as :func:`marl_land.detection.dataset.generate` writes it): ``images/<split>/NNNNNN.png``
(ordinary PNG, ``cv2.imread`` gives BGR) and ``labels/<split>/NNNNNN.txt`` with YOLO rows
``cls cx cy w h`` normalised to the image size.

Pipeline: letterbox to ``input_size x input_size`` (aspect kept, grey 114 padding), optional HSV jitter,
random scale / translate (one affine, fused with the letterbox) and horizontal flip; boxes follow, are
clipped to the image and dropped below 2 px. Optimiser: AdamW (no weight decay on BN and biases), linear
warm-up then cosine decay per iteration, YOLOv5-style weight EMA. Every epoch writes ``last.pt``; the best
validation mAP50 (EMA weights) writes ``best.pt``. Checkpoints hold only tensors and plain Python values, so
``torch.load(path, weights_only=True)`` reads them.

Fine-tuning (``init_weights``) from a checkpoint with fewer classes than ``num_classes`` (the 1-class Level I
detector to the 2-class Level I + Tello one): every layer is loaded; in the two head convs each anchor's box,
objectness and existing class channels are copied and the new class channels start from zero weights and
the head's 1 % prior bias (``init_new_classes: prior``) or from class 0's (``copy``), see
:func:`expand_class_channels`. The checkpoint's anchors are kept. With more than one class the validation
adds AP50 per class (``ap50_<name>``, detections labelled with their best class) and ``best.pt`` follows
their mean (``map50_classes``); ``map50`` stays class-agnostic ("a drone was found").

Augmentation randomness is a function of ``(seed, epoch, index)`` and the shuffle of ``(seed, epoch)``,
so ``resume=True`` continues exactly where an uninterrupted run would be.

Size: just over 600 lines: the YOLO training recipe (data and augmentation, anchors, EMA, the
scheduler, evaluation and the loop) kept in one module, as the recipe it implements is one procedure.
"""

from __future__ import annotations

import copy
import math
import time
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from torch import nn
from torch.utils.data import DataLoader, Dataset

from marl_land.config import format_error, read_yaml
from marl_land.detection.boxes import clip_to_image
from marl_land.detection.letterbox import PAD_VALUE, letterbox, letterbox_boxes
from marl_land.detection.metrics import map50, map50_95, per_class, precision_recall_at
from marl_land.detection.nms import nms
from marl_land.detection.yolo import YoloLoss, YoloV4Tiny, YoloV4TinyConfig, decode, kmeans_anchors
from marl_land.detection.yolo_config import CLASS_NAMES
from marl_land.weights import verify_shipped

__all__ = [
    "ModelEMA",
    "DetectorTrainConfig",
    "YoloDataset",
    "collate",
    "evaluate",
    "expand_class_channels",
    "letterbox",
    "letterbox_boxes",
    "load_train_config",
    "train",
]

MIN_BOX_PX = 2.0


class DetectorTrainConfig(BaseModel):
    """Training hyper-parameters (``training/detector_train.yaml``). Unknown keys are an error."""

    model_config = ConfigDict(extra="forbid")

    data_dir: str
    train_split: str = "train"
    val_split: str = "val"
    input_size: int = Field(320, gt=0, multiple_of=32)
    width: float = Field(0.5, gt=0)
    num_classes: int = Field(1, ge=1)
    epochs: int = Field(100, ge=1)
    batch_size: int = Field(16, ge=1)
    lr: float = Field(1e-3, gt=0)
    lr_final_factor: float = Field(0.05, ge=0, le=1)
    """Cosine decay ends at ``lr * lr_final_factor``."""
    weight_decay: float = Field(5e-4, ge=0)
    warmup_epochs: float = Field(3.0, ge=0)
    ema_decay: float = Field(0.9999, ge=0, lt=1)
    ema_tau: float = Field(2000.0, gt=0)
    """EMA ramp: ``decay * (1 - exp(-updates / tau))`` (YOLOv5)."""
    hsv_h: float = Field(0.015, ge=0, le=0.5)
    hsv_s: float = Field(0.7, ge=0, le=1)
    hsv_v: float = Field(0.4, ge=0, le=1)
    flip_lr: float = Field(0.5, ge=0, le=1)
    scale: float = Field(0.3, ge=0, lt=1)
    """Random zoom factor in ``[1 - scale, 1 + scale]``."""
    translate: float = Field(0.1, ge=0, le=0.5)
    """Random shift up to ``translate * input_size`` each way."""
    anchors: Literal["kmeans"] | list[tuple[float, float]] = "kmeans"
    seed: int = 0
    num_workers: int = Field(2, ge=0)
    num_threads: int = Field(2, ge=1)
    device: str = "auto"
    """``auto`` (CUDA when available), ``cpu`` or ``cuda[:N]``."""
    val_every: int = Field(1, ge=1)
    checkpoint_dir: str = "runs/detector"
    init_weights: str | None = None
    """Fine-tune: start from this checkpoint's (EMA) weights and keep its anchors (relative to the working
    directory); ``None`` trains from scratch. It may have fewer classes than ``num_classes``."""
    init_new_classes: Literal["prior", "copy"] = "prior"
    """Head channels of the classes ``init_weights`` lacks: ``prior`` (zero weights, bias at a 1 %
    probability: the shared outputs and the confidences start as the checkpoint's) or ``copy`` (class 0's)."""

    @field_validator("anchors")
    @classmethod
    def _six_anchors(cls, v: Any) -> Any:
        if v != "kmeans" and (len(v) != 6 or any(w <= 0 or h <= 0 for w, h in v)):
            raise ValueError("anchors must be 'kmeans' or six positive [w, h] pairs")
        return v

    @classmethod
    def from_dict(cls, data: dict, source: str = "<train config>") -> DetectorTrainConfig:
        """Validate a mapping; any problem -> one ``ValueError`` line naming ``source`` and the field."""
        try:
            return cls.model_validate(data)
        except ValidationError as err:
            raise ValueError(format_error(source, err)) from None


def load_train_config(path: str | Path) -> DetectorTrainConfig:
    """Load a :class:`DetectorTrainConfig` from YAML (relative paths inside stay relative to the working
    directory)."""
    return DetectorTrainConfig.from_dict(read_yaml(Path(path)), str(path))


# ---------------------------------------------------------------------------------------------------------
# Geometry


def _clip_boxes(boxes: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Clip centre-format boxes to ``[0, size]``; returns them and the mask of those >= 2 px each way."""
    out = clip_to_image(boxes, (size, size))
    return out, (out[:, 2] >= MIN_BOX_PX) & (out[:, 3] >= MIN_BOX_PX)


def _hsv_jitter(bgr: np.ndarray, gains: tuple[float, float, float], rng: np.random.Generator) -> np.ndarray:
    """YOLOv5's HSV augmentation on a uint8 BGR image (multiplicative gains, hue wraps at 180)."""
    r = rng.uniform(-1, 1, 3) * np.asarray(gains) + 1
    hue, sat, val = cv2.split(cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV))
    x = np.arange(256, dtype=np.float64)
    lut_h = ((x * r[0]) % 180).astype(np.uint8)
    lut_s = np.clip(x * r[1], 0, 255).astype(np.uint8)
    lut_v = np.clip(x * r[2], 0, 255).astype(np.uint8)
    hsv = cv2.merge((cv2.LUT(hue, lut_h), cv2.LUT(sat, lut_s), cv2.LUT(val, lut_v)))
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


# ---------------------------------------------------------------------------------------------------------
# Dataset


def read_labels(path: Path) -> np.ndarray:
    """``(M, 5)`` float64 YOLO rows ``[cls, cx, cy, w, h]`` (normalised); empty file -> ``(0, 5)``."""
    if not path.exists():
        return np.zeros((0, 5))
    rows = [line.split() for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    return np.asarray(rows, dtype=np.float64).reshape(-1, 5)


class YoloDataset(Dataset):
    """One split of a YOLO-layout dataset, letterboxed to ``input_size``.

    ``ds[i]`` is ``(image, targets)``: a float32 ``(3, S, S)`` RGB tensor in ``[0, 1]`` and a float32
    ``(M, 5)`` tensor ``[cls, x, y, w, h]`` in input pixels. With ``augment`` the randomness is drawn from
    ``(seed, epoch, i)``; set :attr:`epoch` before each epoch.
    """

    def __init__(
        self, root: str | Path, split: str, config: DetectorTrainConfig, augment: bool = False, seed: int = 0
    ) -> None:
        self.root = Path(root)
        self.images = sorted((self.root / "images" / split).glob("*.png"))
        if not self.images:
            raise ValueError(f"{self.root / 'images' / split}: no .png images")
        self.label_paths = [self.root / "labels" / split / f"{p.stem}.txt" for p in self.images]
        self.size = config.input_size
        self.cfg = config
        self.augment = augment
        self.seed = seed
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.images)

    def labels_pixels(self, index: int, image_wh: tuple[int, int]) -> np.ndarray:
        """Labels of ``index`` as ``(M, 5)`` ``[cls, x, y, w, h]`` in original image pixels."""
        lab = read_labels(self.label_paths[index])
        w, h = image_wh
        lab[:, 1:5] *= np.array([w, h, w, h], dtype=np.float64)
        return lab

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        bgr = cv2.imread(str(self.images[index]), cv2.IMREAD_COLOR)
        if bgr is None:
            raise OSError(f"cannot read {self.images[index]}")
        h, w = bgr.shape[:2]
        lab = self.labels_pixels(index, (w, h))
        cls, boxes = lab[:, :1], lab[:, 1:5]
        s = self.size
        if not self.augment:
            img, ratio, pad = letterbox(bgr, s)
            boxes = letterbox_boxes(boxes, ratio, pad)
        else:
            cfg = self.cfg
            rng = np.random.default_rng([self.seed, self.epoch, index])
            if cfg.hsv_h or cfg.hsv_s or cfg.hsv_v:
                bgr = _hsv_jitter(bgr, (cfg.hsv_h, cfg.hsv_s, cfg.hsv_v), rng)
            ratio = min(s / w, s / h)
            pad_x, pad_y = (s - int(round(w * ratio))) // 2, (s - int(round(h * ratio))) // 2
            zoom = rng.uniform(1 - cfg.scale, 1 + cfg.scale)
            tx, ty = rng.uniform(-cfg.translate, cfg.translate, 2) * s
            # letterbox, then zoom about the output centre, then shift: one affine map.
            a = ratio * zoom
            bx = (pad_x - s / 2) * zoom + s / 2 + tx
            by = (pad_y - s / 2) * zoom + s / 2 + ty
            m = np.array([[a, 0, bx], [0, a, by]], dtype=np.float64)
            img = cv2.warpAffine(
                bgr, m, (s, s), flags=cv2.INTER_LINEAR, borderValue=(PAD_VALUE, PAD_VALUE, PAD_VALUE)
            )
            boxes = boxes.copy()
            boxes[:, :4] *= a
            boxes[:, 0] += bx
            boxes[:, 1] += by
            if rng.random() < cfg.flip_lr:
                img = img[:, ::-1]
                boxes[:, 0] = s - boxes[:, 0]
        if len(boxes):
            boxes, keep = _clip_boxes(boxes, s)
            boxes, cls = boxes[keep], cls[keep]
        rgb = np.ascontiguousarray(img[:, :, ::-1])
        tensor = torch.from_numpy(rgb).permute(2, 0, 1).float().div_(255.0)
        targets = torch.from_numpy(np.concatenate([cls, boxes], 1).astype(np.float32)).reshape(-1, 5)
        return tensor, targets


def collate(batch: list[tuple[torch.Tensor, torch.Tensor]]) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """Stack images; keep targets as a list of ``(M_i, 5)`` tensors (what :class:`YoloLoss` takes)."""
    return torch.stack([b[0] for b in batch]), [b[1] for b in batch]


def kmeans_from_labels(ds: YoloDataset, seed: int = 0) -> list[list[float]] | None:
    """Six anchors (pixels at the input size) by :func:`kmeans_anchors` over the split's letterboxed boxes.

    All images are assumed to share the first one's size (the generator writes one size). ``None`` when the
    split holds fewer than six boxes.
    """
    first = cv2.imread(str(ds.images[0]), cv2.IMREAD_COLOR)
    if first is None:
        raise OSError(f"cannot read {ds.images[0]}")
    h, w = first.shape[:2]
    ratio = min(ds.size / w, ds.size / h)
    wh = [ds.labels_pixels(i, (w, h))[:, 3:5] * ratio for i in range(len(ds))]
    wh_all = np.concatenate(wh) if wh else np.zeros((0, 2))
    wh_all = wh_all[(wh_all > 0).all(1)]
    if len(wh_all) < 6:
        return None
    return kmeans_anchors(wh_all, 6, seed=seed).tolist()


# ---------------------------------------------------------------------------------------------------------
# Fine-tuning to more classes

HEAD_CONVS = ("head1.1", "head2.1")
"""The two 1x1 output convs (stride 32, stride 16) whose channels are ``3 x (5 + C)``."""


def expand_class_channels(
    state: dict[str, torch.Tensor], old_classes: int, new_classes: int, init: str = "prior"
) -> dict[str, torch.Tensor]:
    """A copy of a :class:`YoloV4Tiny` state dict of ``old_classes`` widened to ``new_classes``.

    Every tensor is kept except the two head convs' weight and bias: per anchor, channels
    ``[tx, ty, tw, th, obj, cls_0 .. cls_{old-1}]`` are copied and the new class channels get zero weights
    and the bias of a 1 % class probability (``init="prior"``), or class 0's weights and bias
    (``init="copy"``). With ``prior`` the widened network's shared channels equal the old network's, and
    ``objectness * best class`` too wherever the old class score is above 1 %.
    """
    if not 1 <= old_classes <= new_classes:
        raise ValueError(f"cannot widen a {old_classes}-class head to {new_classes} classes")
    if init not in ("prior", "copy"):
        raise ValueError(f"init_new_classes must be 'prior' or 'copy', got {init!r}")
    out = dict(state)
    old_n, new_n = 5 + old_classes, 5 + new_classes
    for name in HEAD_CONVS:
        for part in ("weight", "bias"):
            key = f"{name}.{part}"
            old = state[key]
            if old.shape[0] != 3 * old_n:
                raise ValueError(f"{key}: {old.shape[0]} channels, expected 3 x (5 + {old_classes})")
            view = old.reshape(3, old_n, *old.shape[1:])
            if init == "copy":
                extra = view[:, 5:6].expand(3, new_classes - old_classes, *old.shape[1:])
            else:
                extra = torch.zeros((3, new_classes - old_classes, *old.shape[1:]), dtype=old.dtype)
                if part == "bias":
                    extra.fill_(math.log(0.01 / 0.99))
            out[key] = torch.cat([view, extra], 1).reshape(3 * new_n, *old.shape[1:]).contiguous()
    return out


def _init_state(init: dict[str, Any], cfg: DetectorTrainConfig, path: Path) -> dict[str, torch.Tensor]:
    """The ``init_weights`` checkpoint's weights for a ``cfg.num_classes`` network (widened if needed)."""
    old = int(init.get("model_config", {}).get("num_classes", cfg.num_classes))
    if old > cfg.num_classes:
        raise ValueError(f"init_weights: {path} has {old} classes, more than num_classes {cfg.num_classes}")
    return expand_class_channels(init["model"], old, cfg.num_classes, cfg.init_new_classes)


# ---------------------------------------------------------------------------------------------------------
# EMA / optimiser / schedule


class ModelEMA:
    """Exponential moving average of a model's state (YOLOv5's ``ModelEMA``).

    ``decay(updates) = decay * (1 - exp(-updates / tau))``: the average follows the raw weights closely at
    first, then ever more slowly. Float buffers (BN statistics) are averaged too.
    """

    def __init__(self, model: nn.Module, decay: float = 0.9999, tau: float = 2000.0, updates: int = 0):
        self.ema = copy.deepcopy(model).eval()
        for p in self.ema.parameters():
            p.requires_grad_(False)
        self.decay, self.tau, self.updates = decay, tau, updates

    def current_decay(self) -> float:
        return self.decay * (1.0 - math.exp(-self.updates / self.tau))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        self.updates += 1
        d = self.current_decay()
        msd = model.state_dict()
        for k, v in self.ema.state_dict().items():
            if v.dtype.is_floating_point:
                v.mul_(d).add_(msd[k].detach(), alpha=1.0 - d)
            else:
                v.copy_(msd[k])


def _optimizer(model: nn.Module, cfg: DetectorTrainConfig) -> torch.optim.Optimizer:
    """AdamW; weight decay on conv weights only (not on BN parameters or biases)."""
    decay: list[nn.Parameter] = []
    no_decay: list[nn.Parameter] = []
    for module in model.modules():
        for name, p in module.named_parameters(recurse=False):
            (decay if isinstance(module, nn.Conv2d) and name == "weight" else no_decay).append(p)
    return torch.optim.AdamW(
        [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}],
        lr=cfg.lr,
        betas=(0.937, 0.999),
    )


def _lr_lambda(cfg: DetectorTrainConfig, steps_per_epoch: int):
    total = cfg.epochs * steps_per_epoch
    warm = int(round(cfg.warmup_epochs * steps_per_epoch))
    lrf = cfg.lr_final_factor

    def f(step: int) -> float:
        if step < warm:
            return (step + 1) / warm
        t = (step - warm) / max(1, total - warm)
        return lrf + (1.0 - lrf) * 0.5 * (1.0 + math.cos(math.pi * min(1.0, t)))

    return f


# ---------------------------------------------------------------------------------------------------------
# Evaluation


@torch.no_grad()
def evaluate(
    model: nn.Module, loader: DataLoader, model_cfg: YoloV4TinyConfig, device: torch.device
) -> dict[str, float]:
    """mAP50 / mAP50-95 (low-threshold NMS 0.001 / 0.6) and precision / recall at the paper's operating
    point (NMS 0.5 / 0.4, conf > 0.5, IoU 0.5) on ``loader`` (no augmentation), class-agnostic.

    With more than one class also ``ap50_<name>`` per class (each kept detection labelled with its best
    class, matched to that class's boxes; NaN for a class without boxes) and ``map50_classes``, their mean
    over the classes with boxes."""
    model.eval()
    low: list[tuple[np.ndarray, np.ndarray]] = []
    paper: list[tuple[np.ndarray, np.ndarray]] = []
    gts: list[np.ndarray] = []
    low_cls: list[np.ndarray] = []
    gt_cls: list[np.ndarray] = []
    for images, targets in loader:
        out = decode(model(images.to(device)), model_cfg).float().cpu()
        for det, tgt in zip(out, targets, strict=True):
            best = det[:, 5:].max(1)
            scores = det[:, 4] * best.values
            cand = torch.nonzero(scores > 0.001).flatten()
            if len(cand) > 3000:
                cand = cand[torch.topk(scores[cand], 3000).indices]
            boxes, sc = det[cand, :4].numpy(), scores[cand].numpy()
            k = nms(boxes, sc, 0.001, 0.6)[:300]
            low.append((boxes[k], sc[k]))
            low_cls.append(best.indices[cand].numpy()[k])
            k = nms(boxes, sc, 0.5, 0.4)
            paper.append((boxes[k], sc[k]))
            gts.append(tgt[:, 1:5].numpy())
            gt_cls.append(tgt[:, 0].numpy())
    pr = precision_recall_at(paper, gts, conf=0.5, iou=0.5)
    metrics = {
        "map50": map50(low, gts),
        "map50_95": map50_95(low, gts),
        "precision": pr.precision,
        "recall": pr.recall,
    }
    if model_cfg.num_classes > 1:
        aps = []
        for c in range(model_cfg.num_classes):
            d, g = per_class(low, low_cls, gts, gt_cls, c)
            ap = map50(d, g)
            metrics[f"ap50_{_class_name(c)}"] = ap
            if math.isfinite(ap):
                aps.append(ap)
        metrics["map50_classes"] = float(np.mean(aps)) if aps else float("nan")
    return metrics


def _class_name(c: int) -> str:
    return CLASS_NAMES[c] if c < len(CLASS_NAMES) else f"class{c}"


# ---------------------------------------------------------------------------------------------------------
# Training


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _loader(ds: YoloDataset, cfg: DetectorTrainConfig, order: list[int] | None) -> DataLoader:
    return DataLoader(
        ds,
        batch_size=cfg.batch_size,
        sampler=order,
        shuffle=False,
        num_workers=cfg.num_workers,
        collate_fn=collate,
        drop_last=False,
        pin_memory=torch.cuda.is_available(),
    )


def _finite(x: float) -> float:
    return x if math.isfinite(x) else -1.0


def train(
    config: DetectorTrainConfig, resume: bool = False, max_epochs: int | None = None, progress: bool = True
) -> dict[str, Any]:
    """Train (or, with ``resume``, continue from ``<checkpoint_dir>/last.pt``) the detector.

    ``max_epochs`` stops once that many epochs (counted from the start of training) are done, without
    changing the LR schedule (which always spans ``config.epochs``).

    Returns ``{"metrics", "best_map50", "epoch", "last", "best", "anchors", "history"}``: the latest
    validation metrics, the best mAP50 so far, the number of completed epochs and the checkpoint paths.
    """
    cfg = config
    torch.set_num_threads(cfg.num_threads)
    device = _device(cfg.device)
    ckpt_dir = Path(cfg.checkpoint_dir)
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    last_path, best_path = ckpt_dir / "last.pt", ckpt_dir / "best.pt"

    train_ds = YoloDataset(cfg.data_dir, cfg.train_split, cfg, augment=True, seed=cfg.seed)
    val_ds = YoloDataset(cfg.data_dir, cfg.val_split, cfg, augment=False)
    state: dict[str, Any] | None = None
    if resume:
        if not last_path.exists():
            raise ValueError(f"resume: {last_path} does not exist")
        state = torch.load(last_path, map_location="cpu", weights_only=True)
        anchors = state["anchors"]
    elif cfg.init_weights is not None:
        init_path = Path(cfg.init_weights)
        if not init_path.is_file():
            raise ValueError(f"init_weights: file not found: {init_path}")
        verify_shipped(init_path)  # the shipped weights as a start: refused if they are not the shipped ones
        init = torch.load(init_path, map_location="cpu", weights_only=True)
        anchors = init["anchors"]
    elif cfg.anchors == "kmeans":
        anchors = kmeans_from_labels(train_ds, cfg.seed)
    else:
        anchors = [list(a) for a in cfg.anchors]

    model_cfg = YoloV4TinyConfig(
        num_classes=cfg.num_classes,
        input_size=cfg.input_size,
        width=cfg.width,
        anchors=None if anchors is None else tuple(tuple(a) for a in anchors),
    )
    assert model_cfg.anchors is not None  # __post_init__ sets them
    anchors = [list(a) for a in model_cfg.anchors]
    torch.manual_seed(cfg.seed)
    model = YoloV4Tiny(model_cfg).to(device)
    if state is None and cfg.init_weights is not None:
        try:
            model.load_state_dict(_init_state(init, cfg, init_path))
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[1:2] or [str(exc)]
            raise ValueError(
                f"init_weights: {init_path} does not fit the network: {first[0].strip()}"
            ) from None
    loss_fn = YoloLoss(model_cfg)
    optimizer = _optimizer(model, cfg)
    steps_per_epoch = math.ceil(len(train_ds) / cfg.batch_size)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, _lr_lambda(cfg, steps_per_epoch))
    ema = ModelEMA(model, cfg.ema_decay, cfg.ema_tau)
    start_epoch, best_map, history = 0, -1.0, []
    metrics: dict[str, float] = {}
    if state is not None:
        model.load_state_dict(state["train_model"])
        ema.ema.load_state_dict(state["model"])
        ema.updates = int(state["ema_updates"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start_epoch, best_map = int(state["epoch"]), float(state["best_map50"])
        history, metrics = list(state["history"]), dict(state["metrics"])

    val_loader = _loader(val_ds, cfg, None)
    end_epoch = cfg.epochs if max_epochs is None else min(cfg.epochs, max_epochs)
    config_dict = cfg.model_dump(mode="json")
    for epoch in range(start_epoch, end_epoch):
        model.train()
        train_ds.epoch = epoch
        g = torch.Generator().manual_seed(cfg.seed * 100_003 + epoch)
        order = torch.randperm(len(train_ds), generator=g).tolist()
        loader = _loader(train_ds, cfg, order)
        it: Any = loader
        if progress:
            from tqdm import tqdm

            it = tqdm(loader, desc=f"epoch {epoch + 1}/{cfg.epochs}", leave=False)
        sums = {"loss": 0.0, "box": 0.0, "obj": 0.0, "cls": 0.0}
        t0 = time.perf_counter()
        for images, targets in it:
            images = images.to(device, non_blocking=True)
            loss, parts = loss_fn(model(images), targets)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            optimizer.step()
            scheduler.step()
            ema.update(model)
            sums["loss"] += float(loss.detach())
            for k in ("box", "obj", "cls"):
                sums[k] += parts[k]
            if progress:
                it.set_postfix(
                    box=f"{parts['box']:.3f}",
                    obj=f"{parts['obj']:.3f}",
                    cls=f"{parts['cls']:.3f}",
                    lr=f"{scheduler.get_last_lr()[0]:.2e}",
                )
        n = max(1, len(loader))
        record: dict[str, Any] = {"epoch": epoch + 1, "seconds": time.perf_counter() - t0}
        record.update({f"train_{k}": v / n for k, v in sums.items()})
        is_best = False
        if (epoch + 1) % cfg.val_every == 0 or epoch + 1 == end_epoch:
            metrics = evaluate(ema.ema, val_loader, model_cfg, device)
            record.update(metrics)
            score = _finite(metrics.get("map50_classes", metrics["map50"]))  # per-class mean with classes
            if score > best_map or not best_path.exists():
                best_map, is_best = max(best_map, score), True
        history.append(record)
        if progress:
            shown = {k: round(v, 4) for k, v in record.items() if isinstance(v, float)}
            print(f"epoch {epoch + 1}/{cfg.epochs}: {shown}", flush=True)
        ckpt = {
            "model": ema.ema.state_dict(),
            "train_model": model.state_dict(),
            "ema_updates": ema.updates,
            "optimizer": optimizer.state_dict(),
            "scheduler": scheduler.state_dict(),
            "epoch": epoch + 1,
            "config": config_dict,
            "model_config": {
                "num_classes": model_cfg.num_classes,
                "input_size": model_cfg.input_size,
                "width": model_cfg.width,
            },
            "class_names": [_class_name(c) for c in range(model_cfg.num_classes)],
            "anchors": anchors,
            "metrics": dict(metrics),
            "best_map50": best_map,
            "history": history,
        }
        tmp = last_path.with_suffix(".tmp")
        torch.save(ckpt, tmp)
        tmp.replace(last_path)
        if is_best:
            torch.save(ckpt, best_path)
    return {
        "metrics": metrics,
        "best_map50": best_map,
        "epoch": end_epoch if end_epoch > start_epoch else start_epoch,
        "last": str(last_path),
        "best": str(best_path),
        "anchors": anchors,
        "history": history,
    }
