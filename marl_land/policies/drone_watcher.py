"""Seeing the drones of higher priority in the front image: the detector and its boxes (a lander part).

:meth:`DroneWatcher.detect` gives the kept detections of a new frame: the YOLOv4-tiny detector with the
paper's NMS (confidence 0.5, IoU 0.4; loaded on first use, :class:`~marl_land.detection.detector.Detector`),
or, with ``detector: oracle``, the TRUE boxes read from the PRIVILEGED observation key :data:`ORACLE_KEY`.
The boxes are sorted by confidence (highest first), passed through the runner's perception faults where set,
and each has a class (:attr:`DroneWatcher.classes`): the detector's own where it names classes (a
two-class network: ``level_1`` or ``tello``), the watched drone's airframe class for an oracle row, else
:data:`DEFAULT_CLASS`. A rule that follows drones below the paper's threshold asks for them
(``low_confidence``): they come as :attr:`DroneWatcher.low_boxes` and start no wait.

Boxes are ``[x, y, w, h]`` with ``(x, y)`` the centre, image pixels.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from marl_land import assets
from marl_land.detection.yolo_config import CLASS_NAMES
from marl_land.policies.base import Detection, PerceptionFaults

if TYPE_CHECKING:
    from marl_land.policies.lander_spec import DetectingLanderParams, LanderSpec

__all__ = ["DEFAULT_CLASS", "ORACLE_KEY", "ClassifyingDetector", "DetectFn", "DroneWatcher"]

DETECTOR_THREADS = 1
"""Intra-op threads of the YOLO forward: an episode runs on one core (the runner's rule; several episodes
fly at once, one per core), as the learned policy runs torch."""

ORACLE_KEY = "oracle_bbox"
"""PRIVILEGED observation key for ``detector: oracle``: float32 (5,) ``[x, y, w, h, visible]``, Level I's
TRUE box in this drone's current image (pixels, centre form) and 1.0 if it is in view, else 0.0 (the
box is then ignored); (K, 5), one such row per higher-priority drone (highest first), for a drone that
waits for K > 1. Ground truth that a real drone never has: it exists to separate detector errors
from decision errors when evaluating a rule. The environment provides it only when built with
``oracle_bbox=True``."""

DetectFn = Callable[[np.ndarray], list[Detection]]
"""A detector: RGB uint8 image (H, W, 3) -> kept detections (after NMS)."""

DEFAULT_CLASS = CLASS_NAMES[0]
"""``"level_1"``: the class of a box whose detector names none (a one-class detector, an injected callable,
a fault's false positive, an oracle row of a drone with no detector class): Level I's, the class the paper
trained."""


@runtime_checkable
class ClassifyingDetector(Protocol):
    """A detector that also names each box's class (:class:`~marl_land.detection.detector.Detector`)."""

    @property
    def class_names(self) -> tuple[str, ...]: ...

    def detect_with_classes(self, image: np.ndarray) -> list[tuple[np.ndarray, float, int]]: ...


class DroneWatcher:
    """The detections of the current frame (module docstring).

    :param spec: the static spec (``higher_classes``, ``image_size``).
    :param params: the detector's parameters (``detector``, ``weights``, thresholds, ``detector_backend``).
    :param detector: a callable image -> ``[(box, confidence)]`` replacing the YOLO detector (tests, other
        detectors); by default the YOLO detector is loaded on first use.
    :param low_confidence: keep boxes below ``conf_threshold`` down to this confidence as
        :attr:`low_boxes` (the NMS then runs at it); None: the paper's NMS alone. An injected detector is not
        told: its boxes under ``conf_threshold`` become :attr:`low_boxes` too.
    """

    def __init__(
        self,
        spec: LanderSpec,
        params: DetectingLanderParams,
        detector: DetectFn | ClassifyingDetector | None = None,
        low_confidence: float | None = None,
    ) -> None:
        self.spec = spec
        self.params = params
        self.detector = detector
        self.low_confidence = low_confidence
        self.reset()

    def reset(self) -> None:
        """No detections (the loaded detector is kept)."""
        self.boxes: list[Detection] = []
        self.classes: list[str] = []
        """The class of each of :attr:`boxes` (aligned; :data:`DEFAULT_CLASS` where none is known)."""
        self.low_boxes: list[tuple[np.ndarray, float, str]] = []
        """``(box, confidence, class)`` kept below ``conf_threshold``, down to ``low_confidence``."""

    def clear(self) -> list[Detection]:
        """No detections on this frame (a blank or frozen picture); returns the empty :attr:`boxes`."""
        self.boxes, self.classes, self.low_boxes = [], [], []
        return self.boxes

    def detect(
        self, observation: Mapping[str, np.ndarray], t: float, faults: PerceptionFaults | None = None
    ) -> list[Detection]:
        """The kept detections of this observation's frame (module docstring), also kept as :attr:`boxes`.

        :param t: the policy's time, s (the faults').
        :raises ValueError: ``detector: oracle`` and the observation has no :data:`ORACLE_KEY`.
        """
        params = self.params
        found: list[tuple[np.ndarray, float, str]]
        if params.detector == "oracle":
            if ORACLE_KEY not in observation:
                raise ValueError(
                    f"detector: oracle needs the env built with oracle_bbox=True (the observation has no "
                    f"{ORACLE_KEY!r} key; it has {sorted(observation)})"
                )
            o = np.asarray(observation[ORACLE_KEY], dtype=float)
            if o.shape[-1:] != (5,) or o.ndim > 2:
                raise ValueError(f"{ORACLE_KEY} must be [x, y, w, h, visible] rows, got shape {o.shape}")
            classes = self.spec.higher_classes
            found = [
                (row[:4].astype(np.float32), 1.0, classes[i] if i < len(classes) else DEFAULT_CLASS)
                for i, row in enumerate(o.reshape(-1, 5))
                if row[4] > 0.5
            ]
        else:
            image = observation["image"]
            if image.shape[2] == 1:  # the detector was trained on RGB
                image = np.repeat(image, 3, axis=2)
            detector = self.load()
            if isinstance(detector, ClassifyingDetector):
                names = detector.class_names
                found = [(b, c, names[k]) for b, c, k in detector.detect_with_classes(image)]
            else:
                found = [(b, c, DEFAULT_CLASS) for b, c in detector(image)]
        # Highest confidence first: the rules use the best box when NMS keeps several.
        found = _by_confidence(found)
        if faults is not None:
            # A fault returns boxes, not classes: a box it kept keeps its class; one it made up, the default.
            kept = faults.boxes(t, [(b, c) for b, c, _ in found], self.spec.image_size)
            found = _by_confidence([(b, c, _class_of(b, found)) for b, c in kept])
        if self.low_confidence is not None:
            # The NMS ran at the lower threshold; what it kept above conf_threshold is exactly what it
            # keeps at conf_threshold (greedy NMS in score order: lower boxes suppress none above them).
            self.low_boxes = [f for f in found if f[1] < params.conf_threshold]
            found = [f for f in found if f[1] >= params.conf_threshold]
        self.boxes = [(b, c) for b, c, _ in found]
        self.classes = [k for _, _, k in found]
        return self.boxes

    def load(self) -> DetectFn | ClassifyingDetector:
        """The detector, loaded on first use: the agent's weights, or the shipped ones for the drones it
        waits for (:func:`~marl_land.detection.detector.shipped_weights`)."""
        if self.detector is None:
            from marl_land.detection import Detector  # torch: imported only when a detector is needed
            from marl_land.detection.detector import shipped_weights

            params = self.params
            path: Path | None = None  # the shipped one-class network (Detector.load's default)
            if params.weights is not None:
                path = Path(params.weights).expanduser()
                if not path.is_absolute():
                    path = assets.data_dir("agents") / path
            elif any(c != DEFAULT_CLASS for c in self.spec.higher_classes):
                path = shipped_weights(self.spec.higher_classes)  # it waits for a Tello: two classes
            low = self.low_confidence
            self.detector = Detector.load(
                path,
                backend=params.detector_backend,
                threads=DETECTOR_THREADS,
                conf_threshold=params.conf_threshold if low is None else min(low, params.conf_threshold),
                iou_threshold=params.iou_threshold,
            )
        return self.detector

    @property
    def backend(self) -> str | None:
        """Runtime of the YOLO detector once loaded (``"torch"`` / ``"onnx"``); None before the first
        detection, with ``detector: oracle``, or for an injected detector that does not say."""
        backend = getattr(self.detector, "backend", None)
        return backend if isinstance(backend, str) else None


def _by_confidence(found: Sequence[tuple[Any, float, str]]) -> list[tuple[np.ndarray, float, str]]:
    """Detections with their classes as float32 boxes, highest confidence first (a stable sort)."""
    return sorted(((np.asarray(b, dtype=np.float32), float(c), k) for b, c, k in found), key=lambda d: -d[1])


def _class_of(box: Any, found: Sequence[tuple[np.ndarray, float, str]]) -> str:
    """The class of the detection in ``found`` whose box is ``box``; :data:`DEFAULT_CLASS` for a new box."""
    return next((k for b, _, k in found if np.array_equal(b, box)), DEFAULT_CLASS)
