"""Camera calibration from checkerboard images: Zhang's method (``cv2.calibrateCamera``), as on a real drone.

Only images and the board's geometry come in; nothing here knows the simulator (the views are rendered
by :mod:`marl_land.sim.checkerboard`, glued together in :mod:`marl_land.calibrate_job`).

Conventions
-----------
* Pixels follow OpenCV: pixel (0, 0) is the CENTRE of the top-left pixel, u right, v down. ``K`` maps
  camera-frame points (OpenCV frame: x right, y down, z forward, metres) to pixels of images of
  :attr:`Calibration.image_size`; ``dist`` is OpenCV's ``(k1, k2, p1, p2, k3)`` (dimensionless, acting on
  normalised image coordinates).
* Board: ``pattern = (cols, rows)`` inner corners (OpenCV ``patternSize``). :func:`find_corners` returns
  them in one canonical order whichever OpenCV detector found them: row by row, starting at the inner
  corner next to the board's BLACK outer corner square, with rows running so that the grid is not mirrored
  (for an upright board with a black top-left square: left to right, top row first, the order of
  ``cv2.findChessboardCorners``). That start is unambiguous only when ``cols + rows`` is odd (e.g. 9 x 6);
  for other patterns the 180 deg ambiguity is left as the detector resolved it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from marl_land.yaml_io import load_yaml

__all__ = ["Calibration", "calibrate", "errors_vs_truth", "find_corners"]

# Fewer views than this do not constrain Zhang's method reliably (each view gives 2 constraints on the 5
# intrinsics, plus distortion); calibrate() refuses rather than return a meaningless K.
MIN_VIEWS = 5

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)


# --------------------------------------------------------------------------------------- calibration
@dataclass
class Calibration:
    """Result of a camera calibration.

    Attributes:
        K: 3x3 camera matrix, pixels, for images of ``image_size``.
        dist: OpenCV distortion ``(k1, k2, p1, p2, k3)``, dimensionless.
        image_size: (width, height) of the calibrated images, pixels.
        rms_px: RMS reprojection error over all corners of the views used, pixels.
        n_views: Number of views used.
        camera: Name of the camera (e.g. ``"level_2"``).
        notes: Where the calibration comes from (free text).
        rejected_views: Input views left out, index -> reason (board not found, or a reprojection outlier).
        std_px: Standard deviations of fx, fy, cx, cy estimated by OpenCV, pixels (None if unknown).
    """

    K: np.ndarray
    dist: np.ndarray
    image_size: tuple[int, int]
    rms_px: float
    n_views: int
    camera: str = ""
    notes: str = ""
    rejected_views: dict[int, str] = field(default_factory=dict)
    std_px: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        self.K = np.array(self.K, dtype=np.float64)
        if self.K.shape != (3, 3) or not np.all(np.isfinite(self.K)):
            raise ValueError(f"K must be a finite 3x3 matrix, got shape {self.K.shape}")
        self.dist = np.array(self.dist, dtype=np.float64).ravel()
        if self.dist.shape != (5,) or not np.all(np.isfinite(self.dist)):
            raise ValueError(f"dist must be 5 finite numbers (k1, k2, p1, p2, k3), got {self.dist.shape}")
        size = tuple(int(v) for v in self.image_size)
        if len(size) != 2 or min(size) <= 0:
            raise ValueError(f"image_size must be (width, height) in pixels, got {self.image_size!r}")
        self.image_size = (size[0], size[1])
        self.rms_px = float(self.rms_px)
        self.n_views = int(self.n_views)
        self.rejected_views = {int(i): str(why) for i, why in dict(self.rejected_views).items()}
        if self.std_px is not None:
            fx, fy, cx, cy = (float(v) for v in self.std_px)
            self.std_px = (fx, fy, cx, cy)

    @property
    def fx(self) -> float:
        """Focal length along u, pixels."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length along v, pixels."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point u, pixels."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point v, pixels."""
        return float(self.K[1, 2])

    def scaled(self, width: int, height: int) -> Calibration:
        """The same calibration for images resampled to ``width x height`` (e.g. the nominal sensor size).

        Focal lengths scale with the image; pixel centres do not (``u' = (u + 0.5) s - 0.5``). Distortion
        acts on normalised coordinates and is unchanged; the RMS error is scaled by the mean scale factor.
        """
        if min(width, height) <= 0:
            raise ValueError(f"width and height must be positive, got {width}x{height}")
        sx, sy = width / self.image_size[0], height / self.image_size[1]
        K = self.K.copy()
        K[0, 0], K[0, 1], K[1, 1] = K[0, 0] * sx, K[0, 1] * sx, K[1, 1] * sy
        K[0, 2], K[1, 2] = (K[0, 2] + 0.5) * sx - 0.5, (K[1, 2] + 0.5) * sy - 0.5
        std = None
        if self.std_px is not None:
            f, g, c, d = self.std_px
            std = (f * sx, g * sy, c * sx, d * sy)
        return Calibration(
            K, self.dist.copy(), (width, height), self.rms_px * math.sqrt(sx * sy), self.n_views,
            self.camera, self.notes, dict(self.rejected_views), std,
        )  # fmt: skip

    # ------------------------------------------------------------------------------------------ YAML
    def to_yaml(self, path: str | Path, header: str = "") -> Path:
        """Write a plain, human-readable YAML file (units in the key names); returns the path.

        Args:
            path: Output file; parent folders are created.
            header: Text written first as ``#`` comment lines (e.g. the command that produced the file).
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)

        def num(x: float) -> str:
            return repr(float(x))  # shortest text that reads back to the same float

        K = self.K
        lines = [f"# {line}".rstrip() for line in header.splitlines()]
        lines += [
            "# Camera calibration (Zhang's method, cv2.calibrateCamera). Pixel (0, 0) is the centre of the",
            "# top-left pixel (OpenCV); K, rms and std refer to images of image_size_px.",
            f"camera: {json.dumps(self.camera)}",
            f"image_size_px: [{self.image_size[0]}, {self.image_size[1]}]  # width, height",
            "K_px:  # [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]",
            *(f"  - [{num(K[i, 0])}, {num(K[i, 1])}, {num(K[i, 2])}]" for i in range(3)),
            f"dist: [{', '.join(num(d) for d in self.dist)}]  # k1, k2, p1, p2, k3 (OpenCV, dimensionless)",
            f"rms_reprojection_px: {num(self.rms_px)}",
            f"n_views: {self.n_views}",
            "rejected_views: {"
            + ", ".join(f"{i}: {json.dumps(why)}" for i, why in sorted(self.rejected_views.items()))
            + "}  # view index: reason",
        ]
        if self.std_px is not None:
            lines.append(f"std_px: [{', '.join(num(s) for s in self.std_px)}]  # of fx, fy, cx, cy")
        lines.append(f"notes: {json.dumps(self.notes)}")  # a JSON string is a YAML string
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return path

    @classmethod
    def from_yaml(cls, path: str | Path) -> Calibration:
        """Read a file written by :meth:`to_yaml`; problems raise one ``ValueError`` naming the file."""
        path = Path(path)
        data = load_yaml(path)
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a mapping at the top level")
        missing = [
            k for k in ("image_size_px", "K_px", "dist", "rms_reprojection_px", "n_views") if k not in data
        ]
        if missing:
            raise ValueError(f"{path}: missing keys: {', '.join(missing)}")
        try:
            return cls(
                K=data["K_px"],
                dist=data["dist"],
                image_size=tuple(data["image_size_px"]),
                rms_px=data["rms_reprojection_px"],
                n_views=data["n_views"],
                camera=str(data.get("camera") or ""),
                notes=str(data.get("notes") or ""),
                rejected_views=data.get("rejected_views") or {},
                std_px=data.get("std_px"),
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: {exc}") from None


# --------------------------------------------------------------------------------------------- corners
def _gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3, 4)):
        raise ValueError(f"image must be a uint8 HxW, HxWx3 or HxWx4 array, got {img.dtype} {img.shape}")
    if img.ndim == 3:
        code = {1: None, 3: cv2.COLOR_RGB2GRAY, 4: cv2.COLOR_RGBA2GRAY}[img.shape[2]]
        img = img[:, :, 0] if code is None else cv2.cvtColor(img, code)
    return np.ascontiguousarray(img)


def _check_pattern(pattern: Sequence[int]) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in pattern)
    except (TypeError, ValueError):
        raise ValueError(f"pattern must be (cols, rows) inner corners, got {pattern!r}") from None
    if cols < 2 or rows < 2:
        raise ValueError(f"pattern must have at least 2 x 2 inner corners, got {pattern!r}")
    return cols, rows


def _sample(gray: np.ndarray, point: np.ndarray) -> float:
    """Bilinear grey level at a sub-pixel point (clamped to the image)."""
    h, w = gray.shape
    x, y = float(np.clip(point[0], 0, w - 1)), float(np.clip(point[1], 0, h - 1))
    return float(cv2.getRectSubPix(gray, (1, 1), (x, y))[0, 0])


def _canonical_order(gray: np.ndarray, corners: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
    """Reorder detected corners (N, 2) to the canonical order of the module docstring.

    OpenCV's two detectors disagree: for a 9 x 6 board ``findChessboardCornersSB`` starts at the corner by
    the WHITE outer square, ``findChessboardCorners`` at the black one (measured in
    tests/perception/test_calibration.py), so the order is fixed here from the image itself.
    """
    cols, rows = pattern
    grid = corners.reshape(rows, cols, 2)
    # Unmirror: a board seen from its printed side has row step x column step > 0 with v down.
    a, b = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    if a[0] * b[1] - a[1] * b[0] < 0:
        grid = grid[::-1]
    if (cols + rows) % 2 == 1:
        # The outer square diagonally beyond corner 0 against its neighbour along the first row: the
        # two have opposite colours; the canonical start is the black one.
        c0, a, b = grid[0, 0], grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
        corner_square = _sample(gray, c0 - 0.5 * a - 0.5 * b)
        beside = _sample(gray, c0 + 0.5 * a - 0.5 * b)
        if corner_square > beside:
            grid = grid[::-1, ::-1]
    return np.ascontiguousarray(grid.reshape(-1, 2))


def find_corners(
    image: np.ndarray, pattern: Sequence[int], method: Literal["auto", "sb", "classic"] = "auto"
) -> np.ndarray | None:
    """Find the inner corners of a checkerboard.

    Args:
        image: uint8 image, grayscale HxW or RGB HxWx3.
        pattern: (cols, rows) inner corners, OpenCV's ``patternSize``.
        method: ``"sb"``: ``cv2.findChessboardCornersSB`` (sector-based, sub-pixel accurate on its own);
            ``"classic"``: ``cv2.findChessboardCorners`` + ``cv2.cornerSubPix``; ``"auto"``: SB, then the
            classic detector if SB finds nothing.

    Returns:
        (cols * rows, 2) float64 pixel coordinates (OpenCV convention) in the canonical order of the module
        docstring, or None when the whole board is not found.
    """
    gray = _gray(image)
    pat = _check_pattern(pattern)
    if method not in ("auto", "sb", "classic"):
        raise ValueError(f"method must be 'auto', 'sb' or 'classic', got {method!r}")
    found = None
    if method in ("auto", "sb"):
        ok, c = cv2.findChessboardCornersSB(
            gray, pat, flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY
        )
        found = c if ok else None
    if found is None and method in ("auto", "classic"):
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, c = cv2.findChessboardCorners(gray, pat, flags=flags)
        if ok:
            # Half-window ~ a third of the smallest square spacing: large enough to average the edge
            # gradients, small enough never to reach a neighbouring corner.
            grid = c.reshape(pat[1], pat[0], 2)
            spacing = min(
                np.linalg.norm(np.diff(grid, axis=1), axis=2).min(),
                np.linalg.norm(np.diff(grid, axis=0), axis=2).min(),
            )
            half = int(np.clip(spacing / 3.0, 2, 11))
            found = cv2.cornerSubPix(gray, c, (half, half), (-1, -1), _SUBPIX_CRITERIA)
    if found is None:
        return None
    return _canonical_order(gray, found.reshape(-1, 2).astype(np.float64), pat)


# ------------------------------------------------------------------------------------------- calibrate
def calibrate(
    images: Sequence[np.ndarray],
    object_points: np.ndarray,
    pattern: Sequence[int],
    image_size: Sequence[int],
    flags: int = cv2.CALIB_FIX_K3,
    camera: str = "",
    notes: str = "",
    min_views: int = MIN_VIEWS,
    outlier_px: float = 1.0,
) -> Calibration:
    """Calibrate a camera from checkerboard images with ``cv2.calibrateCamera`` (Zhang's method).

    Views whose board is not found are left out; so are views whose own RMS reprojection error exceeds
    ``max(outlier_px, 3 x the median view's)`` after a first calibration (a detector that latched onto the
    wrong edge for a few corners), and the camera is calibrated again without them, as one would by hand.

    Args:
        images: uint8 images (grayscale or RGB) of a planar checkerboard, all of ``image_size``.
        object_points: (cols * rows, 3) inner corners in the board frame, metres, z = 0, in the canonical
            order of :func:`find_corners`.
        pattern: (cols, rows) inner corners.
        image_size: (width, height) of the images, pixels.
        flags: ``cv2.CALIB_*`` flags. The default estimates fx, fy, cx, cy, k1, k2, p1, p2 and fixes k3 = 0,
            OpenCV's advice for lenses of moderate distortion: a free k3 fits the corners' noise and bends
            the image corners, where the board rarely reaches, by pixels (pass 0 to estimate it).
        camera: Camera name stored in the result.
        notes: Free text stored in the result (where the images come from).
        min_views: Fewest usable views to calibrate from.
        outlier_px: Per-view RMS reprojection error (pixels) below which a view is never an outlier.

    Returns:
        The :class:`Calibration`; views left out are in ``rejected_views`` with the reason.

    Raises:
        ValueError: bad inputs, or fewer than ``min_views`` usable views.
    """
    cols, rows = _check_pattern(pattern)
    obj = np.asarray(object_points, dtype=np.float64)
    if obj.shape != (cols * rows, 3) or not np.allclose(obj[:, 2], 0.0):
        raise ValueError(
            f"object_points must be ({cols * rows}, 3) planar points with z = 0, got {obj.shape}"
        )
    try:
        width, height = (int(v) for v in image_size)
    except (TypeError, ValueError):
        raise ValueError(f"image_size must be (width, height), got {image_size!r}") from None
    found: dict[int, np.ndarray] = {}
    rejected: dict[int, str] = {}
    for i, image in enumerate(images):
        shape = np.asarray(image).shape[:2]
        if shape != (height, width):
            raise ValueError(f"image {i} is {shape[1]}x{shape[0]}, expected image_size {width}x{height}")
        corners = find_corners(image, (cols, rows))
        if corners is None:
            rejected[i] = "board not found"
        else:
            found[i] = corners.astype(np.float32)

    def enough(n_used: int) -> None:
        if n_used < min_views:
            n_total = len(found) + len(rejected)
            raise ValueError(
                f"calibration needs at least {min_views} usable views of the whole {cols}x{rows} board; got "
                f"{n_used} of {n_total} (rejected: {rejected or 'none'})"
            )

    def solve(ids: list[int]) -> tuple:
        enough(len(ids))
        # OpenCV takes None for the initial cameraMatrix and distCoeffs; its stubs do not allow it.
        return cv2.calibrateCameraExtended(  # type: ignore[call-overload]
            [obj.astype(np.float32)] * len(ids),
            [found[i] for i in ids],
            (width, height),
            None,
            None,
            flags=flags,
        )

    ids = sorted(found)
    rms, K, dist, _, _, std_intr, _, per_view = solve(ids)
    per_view = per_view.ravel()
    limit = max(float(outlier_px), 3.0 * float(np.median(per_view)))
    outliers = {i: e for i, e in zip(ids, per_view, strict=True) if e > limit}
    if outliers:
        rejected.update(
            {i: f"reprojection outlier ({e:.2f} px rms > {limit:.2f})" for i, e in outliers.items()}
        )
        ids = [i for i in ids if i not in outliers]
        rms, K, dist, _, _, std_intr, _, _ = solve(ids)
    std = std_intr.ravel()
    return Calibration(
        K=K,
        dist=np.asarray(dist).ravel()[:5],
        image_size=(width, height),
        rms_px=rms,
        n_views=len(ids),
        camera=camera,
        notes=notes,
        rejected_views=dict(sorted(rejected.items())),
        std_px=(std[0], std[1], std[2], std[3]),
    )


def errors_vs_truth(cal: Calibration, K_true: np.ndarray) -> dict[str, dict[str, float]]:
    """Calibrated fx, fy, cx, cy against the true camera matrix of the same image size.

    Returns:
        ``{"fx": {"est", "true", "err", "abs_err", "rel_err"}, "fy": ..., "cx": ..., "cy": ...}`` with
        ``err = est - true`` (pixels, signed), ``abs_err = |err|`` and ``rel_err = err / true`` (signed
        fraction).
    """
    K_true = np.asarray(K_true, dtype=np.float64)
    if K_true.shape != (3, 3):
        raise ValueError(f"K_true must be 3x3, got shape {K_true.shape}")
    out: dict[str, dict[str, Any]] = {}
    for name, (i, j) in {"fx": (0, 0), "fy": (1, 1), "cx": (0, 2), "cy": (1, 2)}.items():
        est, true = float(cal.K[i, j]), float(K_true[i, j])
        err = est - true
        out[name] = {
            "est": est,
            "true": true,
            "err": err,
            "abs_err": abs(err),
            "rel_err": err / true if true else math.inf,
        }
    return out
