"""AprilTag detection with pupil-apriltags (default) or OpenCV's aruco module, in one convention.

Whatever the backend, a :class:`TagDetection` reports

* pixel coordinates in the OpenCV convention: pixel (0, 0) is the CENTRE of the top-left pixel, u right,
  v down (pupil-apriltags' origin is the top-left pixel's corner: its coordinates are shifted by
  :data:`PUPIL_PIXEL_OFFSET`);
* the four corners of the tag's black square in the order of
  :func:`marl_land.geometry.tag_corners_local`: the tag's own bottom-left, bottom-right, top-right,
  top-left (tag frame x right, y up, seen facing the printed side). For an upright tag that is the
  image's bottom-left, bottom-right, top-right, top-left, counter-clockwise on screen; the order
  follows the tag, not the image, when the tag is rotated.

Corner orders as measured (tests/perception/test_apriltag.py checks them on synthetic and rendered images):

* pupil-apriltags 1.0.4 already reports the documented order (:data:`PUPIL_CORNER_ORDER`, identity).
* OpenCV 5.1 reports its own marker order, clockwise from the marker's top-left, but its tag36h11 codes
  are rotated 180 deg against the AprilTag library's, so its corners are the tag's bottom-right,
  bottom-left, top-left, top-right (:data:`OPENCV_CORNER_ORDER`). OpenCV 5 changed AprilTag corner
  handling (opencv/opencv#28823); should a release change it again, the tests fail rather than this
  module silently returning permuted corners.
* OpenCV's corner refinements differ in pixel convention: ``CORNER_REFINE_SUBPIX`` reports OpenCV pixel
  coordinates, ``CORNER_REFINE_APRILTAG`` (the AprilTag quad fit) the AprilTag ones, 0.5 px off
  (:data:`OPENCV_PIXEL_OFFSET`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
import pupil_apriltags

__all__ = [
    "OPENCV_CORNER_ORDER",
    "OPENCV_PIXEL_OFFSET",
    "PUPIL_CORNER_ORDER",
    "PUPIL_PIXEL_OFFSET",
    "Backend",
    "OpenCVRefinement",
    "TagDetection",
    "TagDetector",
]

Backend = Literal["pupil", "opencv"]
OpenCVRefinement = Literal["subpix", "apriltag"]

#: Index into pupil-apriltags' corners giving the documented order (it already is).
PUPIL_CORNER_ORDER: tuple[int, int, int, int] = (0, 1, 2, 3)
#: pupil-apriltags pixel coordinates minus OpenCV-convention ones of the same point.
PUPIL_PIXEL_OFFSET: float = 0.5
#: Index into OpenCV 5.1's corners (tag BR, BL, TL, TR) giving the documented order (BL, BR, TR, TL).
OPENCV_CORNER_ORDER: tuple[int, int, int, int] = (1, 0, 3, 2)
#: OpenCV pixel coordinates minus OpenCV-convention ones, per corner refinement (measured).
OPENCV_PIXEL_OFFSET: dict[str, float] = {"subpix": 0.0, "apriltag": 0.5}

# family -> OpenCV dictionary. Only tag36h11 has its corner order verified (and world files allow only it).
_OPENCV_DICTIONARIES: dict[str, int] = {"tag36h11": cv2.aruco.DICT_APRILTAG_36h11}
# Cells across the black square (data bits plus the 1-cell black border).
_CELLS: dict[str, int] = {"tag36h11": 8}
_OPENCV_REFINEMENT: dict[str, int] = {
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}


def _pupil_del_families_last(self: pupil_apriltags.Detector) -> None:
    """``pupil_apriltags.Detector.__del__`` made memory-safe.

    pupil-apriltags 1.0.4 frees its tag families (``tag36h11_destroy``) before the detector, whose
    ``apriltag_detector_destroy`` then calls ``quick_decode_uninit`` on each freed family and writes into
    it: heap corruption on every destroyed Detector (valgrind: invalid write in quick_decode_uninit),
    seen as random aborts at interpreter exit. Detaching the families first
    (``apriltag_detector_clear_families``, idempotent) leaves the detector nothing freed to touch.
    """
    ptr = getattr(self, "tag_detector_ptr", None)
    if ptr is not None and getattr(self, "libc", None) is not None:
        self.libc.apriltag_detector_clear_families.restype = None
        self.libc.apriltag_detector_clear_families(ptr)
    _PUPIL_DEL(self)


# Patched in place, not in a subclass: every Detector in the process (tests and users create their own)
# has the bug. Idempotent across reloads of this module.
_PUPIL_DEL = getattr(
    pupil_apriltags.Detector.__del__, "_marl_land_original", pupil_apriltags.Detector.__del__
)
_pupil_del_families_last._marl_land_original = _PUPIL_DEL  # type: ignore[attr-defined]
pupil_apriltags.Detector.__del__ = _pupil_del_families_last

# The black square in tag units, documented order: the tag centre is the image of (0, 0) through the
# homography from it, i.e. where the diagonals cross (as pupil-apriltags reports its centres).
_UNIT_SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]], dtype=np.float32)


@dataclass(frozen=True, eq=False)
class TagDetection:
    """One decoded tag in one image (pixels, OpenCV convention; see the module docstring).

    Attributes:
        id: Tag id in its family.
        corners: (4, 2) float64 (u, v) of the black square's corners, in the documented order
            (tag bottom-left, bottom-right, top-right, top-left), read-only.
        center: (2,) float64 image of the tag centre (where the diagonals cross), read-only.
        hamming: Bits corrected to decode the id (0 = exact code).
        decision_margin: pupil-apriltags' decoding margin (average grey-level distance of the data bits
            from the threshold; higher is better); NaN for the OpenCV backend, which has none.
    """

    id: int
    corners: np.ndarray
    center: np.ndarray
    hamming: int
    decision_margin: float

    def __post_init__(self) -> None:
        corners = np.array(self.corners, dtype=np.float64)
        center = np.array(self.center, dtype=np.float64)
        if corners.shape != (4, 2) or not np.all(np.isfinite(corners)):
            raise ValueError(f"corners must be a finite (4, 2) array, got shape {corners.shape}")
        if center.shape != (2,) or not np.all(np.isfinite(center)):
            raise ValueError(f"center must be a finite (2,) array, got shape {center.shape}")
        corners.setflags(write=False)
        center.setflags(write=False)
        # object.__setattr__ because the dataclass is frozen.
        object.__setattr__(self, "id", int(self.id))
        object.__setattr__(self, "corners", corners)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "hamming", int(self.hamming))
        object.__setattr__(self, "decision_margin", float(self.decision_margin))


def _to_gray(image: object) -> np.ndarray:
    """Validate an image and return it as a C-contiguous HxW uint8 array (RGB converted to luma)."""
    if not isinstance(image, np.ndarray):
        raise ValueError(f"image must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"image must have dtype uint8, got {image.dtype}")
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(f"image must be HxW grey or HxWx3 RGB, got shape {image.shape}")
    if image.size == 0:
        raise ValueError(f"image is empty (shape {image.shape})")
    # Both backends read raw rows: hand them a C-contiguous buffer (a copy only when needed).
    image = np.ascontiguousarray(image)
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image


def _positive(name: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return x


def _non_negative_int(name: str, value: int, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _centre(corners: np.ndarray) -> np.ndarray:
    """Image of the tag centre: the homography of the unit square applied to its origin."""
    H = cv2.getPerspectiveTransform(_UNIT_SQUARE, corners.astype(np.float32))
    c = H @ np.array([0.0, 0.0, 1.0])
    return c[:2] / c[2]


class TagDetector:
    """Detect AprilTags in grey or RGB uint8 images.

    Args:
        backend: ``"pupil"`` (pupil-apriltags, the AprilTag 3 library; default) or ``"opencv"``
            (``cv2.aruco.ArucoDetector`` with the AprilTag dictionary).
        family: Tag family; only ``"tag36h11"``.
        quad_decimate: Decimation of the image for quad detection (pupil, and OpenCV's ``"apriltag"``
            refinement). 1.0 (none) by default rather than pupil's 2.0: at the simulator's 480x360 render
            the board's tags are only ~20-70 px wide, and decimation costs range and corner accuracy.
        quad_sigma: Gaussian blur sigma (pixels) before quad detection (pupil).
        refine_edges: Snap quad edges to strong gradients (pupil).
        decode_sharpening: Sharpening of the decoded bit image (pupil). Set as a float on the detector
            after construction: pupil-apriltags 1.0.4's binding casts it to int (0.25 -> 0).
        nthreads: Worker threads (pupil).
        max_hamming: Drop detections that needed more bit corrections (pupil corrects up to 2).
        ids: Keep only these tag ids (None: all).
        margin_cells: Drop a tag unless each corner lies at least this many tag cells (the black square's
            edge / 8, and at least 1 px) inside the image, i.e. unless the white quiet zone around it is in
            view. A tag cut by the image edge can still decode, with its hidden corners extrapolated or
            snapped to the wrong edge (measured: 4.4 px off for pupil in a render, 8.5 px for OpenCV on a
            tag cut by 3 px), which would spoil the pose. None: keep every tag.
        opencv_refinement: OpenCV corner refinement, ``"apriltag"`` (``CORNER_REFINE_APRILTAG``, the
            AprilTag quad fit; default: the more accurate on the simulator's aliased renders, median PnP
            error 4 mm against 19 mm) or ``"subpix"`` (``CORNER_REFINE_SUBPIX``: the more accurate on
            anti-aliased images).
    """

    def __init__(
        self,
        backend: Backend = "pupil",
        family: str = "tag36h11",
        quad_decimate: float = 1.0,
        quad_sigma: float = 0.0,
        refine_edges: bool = True,
        decode_sharpening: float = 0.25,
        nthreads: int = 1,
        max_hamming: int = 2,
        ids: Iterable[int] | None = None,
        margin_cells: float | None = 0.5,
        opencv_refinement: OpenCVRefinement = "apriltag",
    ) -> None:
        if backend not in ("pupil", "opencv"):
            raise ValueError(f"backend must be 'pupil' or 'opencv', got {backend!r}")
        if family not in _OPENCV_DICTIONARIES:
            raise ValueError(f"family must be one of {sorted(_OPENCV_DICTIONARIES)}, got {family!r}")
        if opencv_refinement not in _OPENCV_REFINEMENT:
            raise ValueError(
                f"opencv_refinement must be one of {sorted(_OPENCV_REFINEMENT)}, got {opencv_refinement!r}"
            )
        self.backend: Backend = backend
        self.family = family
        self.quad_decimate = _positive("quad_decimate", quad_decimate)
        if not (math.isfinite(float(quad_sigma)) and float(quad_sigma) >= 0.0):
            raise ValueError(f"quad_sigma must be a non-negative finite number, got {quad_sigma!r}")
        self.quad_sigma = float(quad_sigma)
        if not (math.isfinite(float(decode_sharpening)) and float(decode_sharpening) >= 0.0):
            raise ValueError(
                f"decode_sharpening must be a non-negative finite number, got {decode_sharpening!r}"
            )
        self.decode_sharpening = float(decode_sharpening)
        self.refine_edges = bool(refine_edges)
        self.nthreads = _non_negative_int("nthreads", nthreads, 1)
        self.max_hamming = _non_negative_int("max_hamming", max_hamming)
        self.ids: frozenset[int] | None = (
            None if ids is None else frozenset(_non_negative_int("ids", i) for i in ids)
        )
        if margin_cells is not None and not (
            math.isfinite(float(margin_cells)) and float(margin_cells) >= 0.0
        ):
            raise ValueError(
                f"margin_cells must be a non-negative finite number or None, got {margin_cells!r}"
            )
        self.margin_cells = None if margin_cells is None else float(margin_cells)
        self.opencv_refinement: OpenCVRefinement = opencv_refinement
        if backend == "pupil":
            self._pupil = pupil_apriltags.Detector(
                families=family,
                nthreads=self.nthreads,
                quad_decimate=self.quad_decimate,
                quad_sigma=self.quad_sigma,
                refine_edges=int(self.refine_edges),
            )
            # The binding's int() cast would turn 0.25 into 0; the C field is a double.
            self._pupil.tag_detector_ptr.contents.decode_sharpening = self.decode_sharpening
        else:
            self._dictionary = cv2.aruco.getPredefinedDictionary(_OPENCV_DICTIONARIES[family])
            params = cv2.aruco.DetectorParameters()
            params.cornerRefinementMethod = _OPENCV_REFINEMENT[opencv_refinement]
            params.aprilTagQuadDecimate = self.quad_decimate
            params.aprilTagQuadSigma = self.quad_sigma
            self._params = params
            self._aruco = cv2.aruco.ArucoDetector(self._dictionary, params)

    @property
    def min_image_side(self) -> int:
        """Images narrower or shorter than this (pixels) cannot hold a decodable tag (8 cells plus a
        1-cell quiet zone at >= 1 px per cell, after decimation) and give ``[]`` without running the
        backend. This also keeps pupil-apriltags 1.0.4 away from images whose decimated height is under
        3 px, on which it crashes (segmentation fault)."""
        return max(10, math.ceil(10 * self.quad_decimate))

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        """Detect tags in ``image``.

        Args:
            image: HxW grey or HxWx3 RGB, uint8 (any strides; copied when not C-contiguous).

        Returns:
            The detections, sorted by id (then by centre, should an id appear twice); ``[]`` when none.

        Raises:
            ValueError: ``image`` is not a numpy uint8 array, has the wrong number of dimensions or
                channels, or is empty.
        """
        gray = _to_gray(image)
        if min(gray.shape) < self.min_image_side:
            return []
        found = self._detect_pupil(gray) if self.backend == "pupil" else self._detect_opencv(gray)
        kept = [d for d in found if d.hamming <= self.max_hamming and (self.ids is None or d.id in self.ids)]
        if self.margin_cells is not None:
            kept = [d for d in kept if self._quiet_zone_in_view(d, gray.shape)]
        return sorted(kept, key=lambda d: (d.id, float(d.center[0]), float(d.center[1])))

    def _quiet_zone_in_view(self, d: TagDetection, shape: tuple[int, ...]) -> bool:
        edges = np.linalg.norm(d.corners - np.roll(d.corners, -1, axis=0), axis=1)
        margin = max(1.0, self.margin_cells * float(edges.mean()) / _CELLS[self.family])  # type: ignore[operator]
        # The image spans [-0.5, W - 0.5] x [-0.5, H - 0.5] in the OpenCV pixel convention.
        lo = -0.5 + margin
        hi = np.array([shape[1] - 0.5, shape[0] - 0.5]) - margin
        return bool(np.all(d.corners >= lo) and np.all(d.corners <= hi))

    def _detect_pupil(self, gray: np.ndarray) -> list[TagDetection]:
        order = list(PUPIL_CORNER_ORDER)
        return [
            TagDetection(
                id=r.tag_id,
                corners=np.asarray(r.corners, dtype=np.float64)[order] - PUPIL_PIXEL_OFFSET,
                center=np.asarray(r.center, dtype=np.float64) - PUPIL_PIXEL_OFFSET,
                hamming=r.hamming,
                decision_margin=r.decision_margin,
            )
            for r in self._pupil.detect(gray)
        ]

    def _detect_opencv(self, gray: np.ndarray) -> list[TagDetection]:
        corners_list, ids, _ = self._aruco.detectMarkers(gray)
        if ids is None:
            return []
        offset = OPENCV_PIXEL_OFFSET[self.opencv_refinement]
        out = []
        for raw, tag_id in zip(corners_list, ids.ravel(), strict=True):
            raw_corners = np.asarray(raw, dtype=np.float64).reshape(4, 2)
            corners = raw_corners[list(OPENCV_CORNER_ORDER)] - offset
            out.append(
                TagDetection(
                    id=int(tag_id),
                    corners=corners,
                    center=_centre(corners),
                    hamming=self._opencv_hamming(gray, raw_corners - offset, int(tag_id)),
                    decision_margin=math.nan,
                )
            )
        return out

    def _opencv_hamming(self, gray: np.ndarray, raw_corners: np.ndarray, tag_id: int) -> int:
        """Bit errors of the decoded code, which ArucoDetector does not return.

        Samples the cells as ArucoDetector does (perspective removal at ``perspectiveRemovePixelPerCell``
        pixels per cell, each cell's margin of ``perspectiveRemoveIgnoredMarginPerCell`` ignored, Otsu
        threshold), then asks the dictionary for the distance to the id over the four rotations. The
        corners are in OpenCV's own order (clockwise from its marker top-left), so the warp is a
        rotation of the canonical marker, never a mirror image.
        """
        p = self._params
        cells = self._dictionary.markerSize + 2 * p.markerBorderBits
        ppc = int(p.perspectiveRemovePixelPerCell)
        side = cells * ppc
        # Corner points are pixel-edge positions of the warped image: -0.5 and side - 0.5.
        dst = np.array([[-0.5, -0.5], [side - 0.5, -0.5], [side - 0.5, side - 0.5], [-0.5, side - 0.5]])
        H = cv2.getPerspectiveTransform(raw_corners.astype(np.float32), dst.astype(np.float32))
        warped = cv2.warpPerspective(gray, H, (side, side), flags=cv2.INTER_NEAREST)
        margin = int(round(ppc * p.perspectiveRemoveIgnoredMarginPerCell))
        blocks = warped.reshape(cells, ppc, cells, ppc)[:, margin : ppc - margin, :, margin : ppc - margin]
        means = blocks.mean(axis=(1, 3))
        threshold, _ = cv2.threshold(warped, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        b = p.markerBorderBits
        bits = (means[b : cells - b, b : cells - b] > threshold).astype(np.uint8)
        return int(self._dictionary.getDistanceToId(bits, tag_id, True))
