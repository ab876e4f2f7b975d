"""Inference: an RGB image in, Level I's boxes out, filtered with the paper's NMS.

``Detector.load(path=None)`` reads a checkpoint written by :mod:`marl_land.detection.train` (the shipped
``agents/weights/level1_yolov4tiny.pt`` when ``path`` is None) with ``torch.load(weights_only=True)``;
calling the detector on an RGB uint8 image returns ``[(box, confidence), ...]`` with ``box`` the paper's
``[x, y, w, h]`` (centre, pixels of the given image) and ``confidence = objectness * class score``,
after ``nms(conf_threshold=0.5, iou_threshold=0.4)`` (the paper's values, configurable).

Classes: the NMS is class-agnostic, as the paper's (a drone is a drone, whatever its airframe); each kept
detection's class is its best class score's (``0`` Level I, ``1`` the Tello for a 2-class network,
:attr:`Detector.class_names`). The call keeps its ``(box, confidence)`` pairs; the classes of the last call
are :attr:`Detector.last_classes`, and :meth:`Detector.detect_with_classes` returns
``(box, confidence, class)`` triples. A 1-class network's detections are all class 0.

One call: letterbox to the network's input size (as in training), forward, decode, map back to image pixels,
cut the boxes to the image (the labels are the visible part of a drone), NMS. Two backends run the forward:
``"torch"`` (the checkpoint's ``nn.Module``, eval mode, no grad) and ``"onnx"`` (ONNX Runtime on the ``.onnx``
file that ``marl-land detector export`` writes beside the weights; see :mod:`marl_land.detection.export`).
Preprocessing and NMS are the same code for both; the decode is :func:`~marl_land.detection.yolo.decode` for
torch and the same float32 arithmetic in numpy (:func:`~marl_land.detection.yolo_config.decode_numpy`) for
ONNX Runtime, which therefore never imports torch. The backends differ only by float rounding (the forward's,
and the last bit of ``exp``).

``backend="auto"`` (the default) picks ONNX Runtime when it is installed and the ``.onnx`` file beside the
checkpoint was exported from it (and runs at the requested ``input_size``), and torch otherwise, with a
warning when an export is there but cannot be used (stale, unreadable). ``Detector.backend`` says which one
runs. ONNX Runtime: ~1.7x faster per call than torch on the 2-core development machine, and no torch import
(about 1.5 s) in a process that only runs the detector.

The ``.onnx`` file records the SHA-256 of the checkpoint file it was exported from and the network's
configuration (input size, classes, width, anchors) in its ``metadata_props``. Loading it beside a
checkpoint whose hash differs is an error (re-export), so a stale export is never run silently.

A shipped file (``.pt`` or ``.onnx`` of ``agents/weights/``) is checked against the weights manifest
before it is read (:func:`marl_land.weights.verify_shipped`): one that differs is refused by every backend,
``"auto"`` included (no fallback to the other runtime: the install is broken).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from marl_land import assets
from marl_land.detection.boxes import clip_to_image
from marl_land.detection.letterbox import letterbox
from marl_land.detection.nms import nms
from marl_land.detection.yolo_config import CLASS_NAMES, YoloV4TinyConfig, decode_numpy
from marl_land.weights import WeightsMismatchError, verify_shipped
from marl_land.weights import sha256 as cached_sha256

if TYPE_CHECKING:  # torch is imported only by the torch backend
    from marl_land.detection.yolo import YoloV4Tiny

SHIPPED_WEIGHTS = "weights/level1_yolov4tiny.pt"
"""The shipped weights, relative to ``agents/``: one class, Level I (the paper's detector)."""
SHIPPED_DRONES_WEIGHTS = "weights/drones_yolov4tiny.pt"
"""The shipped two-class weights (``level_1``, ``tello``), relative to ``agents/``: for a drone that must
see a Tello (``agents/weights/MODEL_CARD.md``, "Other drones")."""

Backend = Literal["torch", "onnx"]
BACKENDS: tuple[Backend, ...] = ("torch", "onnx")
BackendChoice = Literal["auto", "torch", "onnx"]
"""What :meth:`Detector.load` accepts: a backend, or ``"auto"`` (ONNX Runtime when usable, else torch)."""

ONNX_INPUT = "images"
"""Name of the ONNX graph's input: ``(1, 3, S, S)`` float32 RGB in ``[0, 1]``."""
ONNX_OUTPUTS = ("out32", "out16")
"""Names of the ONNX graph's outputs: the raw head maps of :meth:`YoloV4Tiny.forward`, stride 32 first."""
META_SHA256 = "marl_land.checkpoint_sha256"
META_CONFIG = "marl_land.model_config"
META_EPOCH = "marl_land.checkpoint_epoch"
ONNX_THREADS = 2
"""ONNX Runtime intra-op threads when :meth:`Detector.load` is not told (``threads=None``): the 2 cores of
the CI / development machines. An episode's policy asks for 1 (one core per episode, as the runner runs
torch)."""


def resolve_weights(path: str | Path | None) -> Path:
    """The checkpoint file ``path`` names, or the shipped one when None (not checked for existence)."""
    return Path(path) if path is not None else assets.data_dir("agents") / SHIPPED_WEIGHTS


def shipped_weights(classes: Iterable[str] = ()) -> Path:
    """The shipped checkpoint for a drone that must see drones of these classes (:data:`CLASS_NAMES`
    names): the one-class network when every one is Level I's, the two-class network otherwise."""
    one_class = all(c == CLASS_NAMES[0] for c in classes)
    return assets.data_dir("agents") / (SHIPPED_WEIGHTS if one_class else SHIPPED_DRONES_WEIGHTS)


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes (identifies the checkpoint an ONNX file was exported from)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def config_to_json(config: YoloV4TinyConfig) -> str:
    """What the ONNX metadata keeps of a network configuration (enough to decode its outputs)."""
    assert config.anchors is not None  # __post_init__ sets them
    return json.dumps(
        {
            "num_classes": config.num_classes,
            "input_size": config.input_size,
            "width": config.width,
            "anchors": [list(a) for a in config.anchors],
        }
    )


def preprocess(image: np.ndarray, size: int) -> tuple[np.ndarray, float, tuple[int, int]]:
    """Letterbox an RGB uint8 ``(H, W, 3)`` image for the network (shared by both backends).

    Returns ``(x, ratio, (pad_x, pad_y))``: ``x`` a C-contiguous float32 ``(1, 3, size, size)`` array in
    ``[0, 1]``, and :func:`~marl_land.detection.letterbox.letterbox`'s transform (input pixel ``(u, v)`` lands
    at ``(u * ratio + pad_x, v * ratio + pad_y)``).
    """
    boxed, ratio, pad = letterbox(image, size)
    x = np.ascontiguousarray(boxed.transpose(2, 0, 1)[None], dtype=np.float32)
    x /= np.float32(255.0)
    return x, ratio, pad


def _require_onnxruntime() -> Any:
    """The ``onnxruntime`` module, or the ValueError that says how to install it."""
    try:
        import onnxruntime
    except ImportError:
        raise ValueError("backend 'onnx' needs onnxruntime: pip install onnxruntime") from None
    return onnxruntime


def _has_onnxruntime() -> bool:
    """Whether ONNX Runtime can be imported (``backend="auto"`` uses it then)."""
    try:
        _require_onnxruntime()
    except ValueError:
        return False
    return True


class OnnxForward:
    """The network's forward in ONNX Runtime: ``(1, 3, S, S)`` float32 -> the two raw head maps (numpy).

    CPU provider, ``threads`` intra-op threads (None: :data:`ONNX_THREADS`) without spin-waiting,
    sequential execution (one small graph: parallel branches would only add scheduling overhead on two
    cores).
    """

    def __init__(self, file: Path, threads: int | None = None) -> None:
        ort = _require_onnxruntime()
        self.threads = ONNX_THREADS if threads is None else _check_threads(threads)
        options = ort.SessionOptions()
        options.intra_op_num_threads = self.threads
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        # No busy-waiting between calls: on two cores a spinning pool steals the CPU that rendering, physics
        # or torch (its own pool) need next; measured no slower per call for this network.
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            self.session = ort.InferenceSession(str(file), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own Fail / InvalidProtobuf / ... types
            raise ValueError(
                f"{file}: not a loadable ONNX model ({_first_sentence(exc)}); re-export it with "
                "`marl-land detector export`"
            ) from None
        self.file = file
        self.metadata: dict[str, str] = dict(self.session.get_modelmeta().custom_metadata_map)
        inputs = self.session.get_inputs()
        self.input_shape = tuple(inputs[0].shape)
        if [i.name for i in inputs] != [ONNX_INPUT]:
            raise ValueError(f"{file}: expected one input {ONNX_INPUT!r}, got {[i.name for i in inputs]}")

    def __call__(self, x: np.ndarray) -> list[np.ndarray]:
        return self.session.run(list(ONNX_OUTPUTS), {ONNX_INPUT: x})


class Detector:
    """YOLOv4-tiny detector of Level I with the paper's NMS.

    Args:
        model: the network (its weights loaded) for the torch backend, or an :class:`OnnxForward`.
        config: its configuration (input size, anchors, classes).
        conf_threshold, iou_threshold: the NMS of the paper (0.5, 0.4).
        max_candidates: top-scoring raw boxes kept before NMS (bounds its cost on noisy frames).
    """

    def __init__(
        self,
        model: YoloV4Tiny | OnnxForward,
        config: YoloV4TinyConfig,
        conf_threshold: float = 0.5,
        iou_threshold: float = 0.4,
        max_candidates: int = 300,
    ) -> None:
        self.backend: Backend = "onnx" if isinstance(model, OnnxForward) else "torch"
        """The runtime of the forward: ``"torch"`` or ``"onnx"`` (what ``backend="auto"`` chose)."""
        self.model = model if isinstance(model, OnnxForward) else model.eval()
        self.config = config
        self.conf_threshold = conf_threshold
        self.iou_threshold = iou_threshold
        self.max_candidates = max_candidates
        self.last_classes: np.ndarray = np.zeros(0, dtype=np.int64)
        """The class of each detection the last call returned (int64, aligned with its list)."""

    @property
    def class_names(self) -> tuple[str, ...]:
        """The network's class names, class ``i`` first (``("level_1",)`` or ``("level_1", "tello")``)."""
        c = self.config.num_classes
        return tuple(CLASS_NAMES[i] if i < len(CLASS_NAMES) else f"class{i}" for i in range(c))

    @classmethod
    def load(
        cls,
        path: str | Path | None = None,
        backend: BackendChoice = "auto",
        input_size: int | None = None,
        threads: int | None = None,
        **kwargs: Any,
    ) -> Detector:
        """Load a training checkpoint (``best.pt`` / ``last.pt``) or the shipped weights.

        The network runs at the checkpoint's ``inference_size`` when it has one (the letterbox size chosen
        on a validation split, see ``agents/weights/MODEL_CARD.md``), else at its training size;
        ``input_size`` (a multiple of 32) overrides it for the torch backend. An ONNX model runs at the size
        it was exported at.

        With ``backend="onnx"`` the forward runs in ONNX Runtime on the ``.onnx`` file beside the
        checkpoint (same stem), or on ``path`` itself when it ends in ``.onnx`` (then a checkpoint of the
        same stem beside it, if any, is checked against it too).

        With ``backend="auto"`` (the default) it is ``"onnx"`` when onnxruntime is installed and either
        ``path`` ends in ``.onnx`` or the ``.onnx`` file beside the checkpoint was exported from it and runs
        at ``input_size`` (when one is given); otherwise ``"torch"``. An export beside the checkpoint that
        cannot be used (exported from another checkpoint, unreadable, without marl_land metadata) falls
        back to torch with a ``RuntimeWarning`` naming the problem; a missing one silently. The choice is
        :attr:`backend`.

        ``threads``: intra-op threads of the forward. ONNX Runtime: the session's (None:
        :data:`ONNX_THREADS`). torch: its thread pool is process-wide, so a number given is applied with
        ``torch.set_num_threads`` (None leaves torch's setting as it is).

        Raises:
            ValueError: missing file, not a marl_land checkpoint, or weights that do not fit the network
                described in it (class count, anchors, width) -- naming the file and the problem; for
                ``"onnx"`` also: onnxruntime not installed, no ``.onnx`` file (run
                ``marl-land detector export``), or one exported from another checkpoint (re-export).
            WeightsMismatchError: a shipped file (the checkpoint or its export) that is not the one the
                weights manifest lists (:func:`marl_land.weights.verify_shipped`), with any backend.
        """
        choices = ("auto", *BACKENDS)
        if backend not in choices:
            raise ValueError(f"unknown detector backend {backend!r}; expected one of {', '.join(choices)}")
        if input_size is not None:
            _check_input_size("input_size", input_size)
        if threads is not None:
            _check_threads(threads)
        file = resolve_weights(path)
        explicit = path is not None
        if backend == "auto":
            if file.suffix == ".onnx":
                backend = "onnx"  # torch cannot read it: the errors are those of backend="onnx"
            else:
                det = cls._auto_onnx(file, explicit, input_size, threads, **kwargs)
                if det is not None:
                    return det
                backend = "torch"
        if backend == "onnx":
            det = cls._load_onnx(file, explicit, threads, **kwargs)
            if input_size is not None and input_size != det.config.input_size:
                raise ValueError(
                    f"input_size {input_size}: the ONNX model runs at {det.config.input_size} (its export "
                    "size); re-export from a checkpoint with that inference_size"
                )
            return det
        if file.suffix == ".onnx":
            raise ValueError(f"{file}: an ONNX file needs backend='onnx'")
        model, config = cls._load_checkpoint(file, explicit=explicit)
        if input_size is not None:
            config = dataclasses.replace(config, input_size=int(input_size))
        if threads is not None:
            import torch

            torch.set_num_threads(threads)
        return cls(model, config, **kwargs)

    @classmethod
    def _auto_onnx(
        cls, file: Path, explicit: bool, input_size: int | None, threads: int | None, **kwargs: Any
    ) -> Detector | None:
        """``backend="auto"``: the ONNX Runtime detector of checkpoint ``file`` if usable, else None."""
        if not (_has_onnxruntime() and file.is_file() and file.with_suffix(".onnx").is_file()):
            return None  # no runtime or no export: torch, silently (a missing checkpoint errors there)
        try:
            det = cls._load_onnx(file, explicit, threads, **kwargs)
        except WeightsMismatchError:
            raise  # a shipped file that is not the shipped one: refused, whichever runtime would read it
        except ValueError as exc:
            warnings.warn(f"detector: {exc}; running the torch backend instead", RuntimeWarning, stacklevel=3)
            return None
        if input_size is not None and input_size != det.config.input_size:
            return None  # a size other than the export's: only torch runs it
        return det

    @staticmethod
    def _load_checkpoint(file: Path, explicit: bool) -> tuple[YoloV4Tiny, YoloV4TinyConfig]:
        if not file.is_file():
            hint = "" if explicit else " (none ship yet: train with `marl-land detector train`)"
            raise ValueError(f"detector weights not found: {file}{hint}")
        verify_shipped(file)
        import torch

        from marl_land.detection.yolo import YoloV4Tiny

        try:
            ckpt = torch.load(file, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises several types for a corrupt or foreign file
            raise ValueError(
                f"{file}: not a loadable weights file ({_first_sentence(exc)}): not a torch checkpoint, or a "
                "corrupt one; use one written by `marl-land detector train` (or the shipped weights)"
            ) from None
        if not isinstance(ckpt, dict) or not {"model", "model_config", "anchors"} <= set(ckpt):
            raise ValueError(
                f"{file}: not a marl_land detector checkpoint (needs model, model_config, anchors)"
            )
        config = _config_from(ckpt["model_config"], ckpt["anchors"], file)
        model = YoloV4Tiny(config)
        if ckpt.get("inference_size") is not None:
            size = ckpt["inference_size"]
            _check_input_size(f"{file}: inference_size", size)
            config = dataclasses.replace(config, input_size=int(size))
        try:
            model.load_state_dict(ckpt["model"])
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[1:2] or [str(exc)]
            raise ValueError(f"{file}: weights do not fit the network in it: {first[0].strip()}") from None
        return model, config

    @classmethod
    def _load_onnx(cls, file: Path, explicit: bool, threads: int | None, **kwargs: Any) -> Detector:
        if file.suffix == ".onnx":
            onnx_file, weights = file, file.with_suffix(".pt")
            check = weights.is_file()  # a bare .onnx (deployment without the checkpoint) is trusted
        else:
            if not file.is_file():
                hint = "" if explicit else " (none ship yet: train with `marl-land detector train`)"
                raise ValueError(f"detector weights not found: {file}{hint}")
            onnx_file, weights, check = file.with_suffix(".onnx"), file, True
        # A missing runtime is reported first: exporting a file would not help without it.
        _require_onnxruntime()
        if not onnx_file.is_file():
            raise ValueError(
                f"ONNX model not found: {onnx_file} (make it: marl-land detector export --weights {weights})"
            )
        verify_shipped(onnx_file)
        if check:
            verify_shipped(weights)
        forward = OnnxForward(onnx_file, threads)
        meta = forward.metadata
        if META_SHA256 not in meta or META_CONFIG not in meta:
            raise ValueError(
                f"{onnx_file}: no marl_land metadata (not written by `marl-land detector export`): "
                f"re-export with `marl-land detector export --weights {weights}`"
            )
        if check:
            digest = cached_sha256(weights)  # hashed once per process (verify_shipped's cache)
            if digest != meta[META_SHA256]:
                raise ValueError(
                    f"{onnx_file} was exported from another checkpoint than {weights} (sha256 "
                    f"{meta[META_SHA256][:12]}... != {digest[:12]}...): re-export with "
                    f"`marl-land detector export --weights {weights}`"
                )
        mc = json.loads(meta[META_CONFIG])
        config = _config_from(mc, mc["anchors"], onnx_file)
        s = config.input_size
        if forward.input_shape != (1, 3, s, s):
            raise ValueError(f"{onnx_file}: input shape {forward.input_shape} != (1, 3, {s}, {s})")
        return cls(forward, config, **kwargs)

    def _check_image(self, image: np.ndarray) -> None:
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
            raise ValueError(f"image must be a uint8 numpy array, got {getattr(image, 'dtype', type(image))}")
        if image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < 8:
            raise ValueError(f"image must be RGB of shape (H, W, 3) with H, W >= 8, got {image.shape}")

    def candidates(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw boxes of an RGB uint8 image before NMS: the ``max_candidates`` highest-scoring ones.

        Returns ``(boxes, scores)``: float64 ``(K, 4)`` ``[x, y, w, h]`` in the image's pixels, cut to the
        image (a candidate wholly outside it is dropped), and ``(K,)`` confidences (objectness * class
        score), in decreasing score order.
        """
        boxes, scores, _ = self.candidates_with_classes(image)
        return boxes, scores

    def candidates_with_classes(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`candidates` and the int64 ``(K,)`` class of each (its best class score's)."""
        self._check_image(image)
        x, ratio, (pad_x, pad_y) = preprocess(image, self.config.input_size)
        if isinstance(self.model, OnnxForward):
            det = decode_numpy(self.model(x), self.config)[0]
            boxes, scores, classes = _top_candidates(det, self.max_candidates)
        else:
            boxes, scores, classes = self._torch_candidates(x)
        # Back to the image's pixels (the inverse of the letterbox).
        boxes[:, 0] = (boxes[:, 0] - pad_x) / ratio
        boxes[:, 1] = (boxes[:, 1] - pad_y) / ratio
        boxes[:, 2:] /= ratio
        # Cut to the image, as the labels are: the network's regression is unbounded, and for a drone
        # cut by the border it reaches past the edge, which costs the box its IoU with the visible part
        # (on fresh 600-image test splits, recall +0.004 and mAP50 +0.006 on average; detector model
        # card). A candidate left without area (wholly outside) is dropped.
        h, w = image.shape[:2]
        boxes = clip_to_image(boxes, (w, h))
        inside = (boxes[:, 2] > 0.0) & (boxes[:, 3] > 0.0)
        return boxes[inside], scores[inside], classes[inside]

    def _torch_candidates(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forward, decode and top-k in torch: float64 ``(K, 4)`` letterbox boxes, ``(K,)`` scores and
        int64 ``(K,)`` classes."""
        import torch

        from marl_land.detection.yolo import decode

        assert not isinstance(self.model, OnnxForward)  # the torch backend's
        with torch.no_grad():
            det = decode(self.model(torch.from_numpy(x)), self.config)[0]
            best = det[:, 5:].max(1)
            scores = det[:, 4] * best.values
            keep = torch.topk(scores, min(self.max_candidates, scores.numel())).indices
            return (
                det[keep, :4].double().numpy(),
                scores[keep].double().numpy(),
                best.indices[keep].numpy().astype(np.int64),
            )

    def detect_with_classes(self, image: np.ndarray) -> list[tuple[np.ndarray, float, int]]:
        """Kept detections of an RGB uint8 image with their classes: ``[(box, confidence, class)]``, the
        same boxes and order as a call (class-agnostic NMS), class ``i`` named ``class_names[i]``."""
        boxes, scores, classes = self.candidates_with_classes(image)
        kept = nms(boxes, scores, self.conf_threshold, self.iou_threshold)
        self.last_classes = classes[kept].astype(np.int64)
        return [(boxes[i].astype(np.float32), float(scores[i]), int(classes[i])) for i in kept]

    def __call__(self, image: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """Kept detections of an RGB uint8 image (H, W, 3): ``[(box [x, y, w, h] pixels, confidence)]``.

        Their classes are in :attr:`last_classes` afterwards."""
        return [(box, conf) for box, conf, _ in self.detect_with_classes(image)]


def _top_candidates(det: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``k`` highest-scoring rows of decoded ``(N, 5 + C)`` float32 detections, as torch.topk picks
    them: float64 ``(k, 4)`` letterbox boxes, ``(k,)`` scores (objectness * best class score) and int64
    ``(k,)`` classes (the best class), best first (ties by lower index: torch leaves their order
    unspecified)."""
    cls_scores = det[:, 5:]
    classes = cls_scores.argmax(1)
    scores = det[:, 4] * cls_scores.max(1)
    keep = np.argsort(-scores, kind="stable")[: min(k, scores.size)]
    return det[keep, :4].astype(np.float64), scores[keep].astype(np.float64), classes[keep].astype(np.int64)


def _first_sentence(exc: BaseException) -> str:
    """``Type: first sentence of the message``, on one line: torch and onnxruntime explain a file they cannot
    read in paragraphs, and a user error is one line."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    text = lines[0] if lines else ""
    cut = text.find(". ")
    text = text[: cut + 1] if cut >= 0 else text
    if len(text) > 160:
        text = text[:157].rstrip() + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _check_threads(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"threads must be a positive integer, got {value!r}")
    return value


def _check_input_size(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 32 or value % 32:
        raise ValueError(f"{name} must be a positive multiple of 32 (the network's stride), got {value!r}")


def _config_from(mc: dict[str, Any], anchors: Any, file: Path) -> YoloV4TinyConfig:
    """Network configuration from a checkpoint's (or ONNX metadata's) ``model_config`` and anchors."""
    if len(anchors) != 6 or any(len(a) != 2 or min(a) <= 0 for a in anchors):
        raise ValueError(f"{file}: anchors must be six positive (w, h) pairs, got {anchors!r}")
    return YoloV4TinyConfig(
        num_classes=int(mc["num_classes"]),
        input_size=int(mc["input_size"]),
        width=float(mc["width"]),
        anchors=tuple((float(w), float(h)) for w, h in anchors),
    )
