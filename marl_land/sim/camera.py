"""Pinhole cameras for PyBullet whose images are geometrically exact.

Conventions
-----------
* World frame: ENU, z up, metres, radians. Quaternions (x, y, z, w) as in PyBullet.
* Camera frame: OpenCV, x right, y down, z forward (the optical axis). ``T_a_b`` is the 4x4 homogeneous
  transform that maps coordinates in frame b to frame a (so ``T_world_camera`` is the camera pose).
* Image: origin top-left, u right, v down; pixel (0, 0) is the CENTRE of the top-left pixel, so the image
  spans [-0.5, W - 0.5] x [-0.5, H - 0.5] (OpenCV). A camera-frame point (X, Y, Z) images at
  ``u = fx X / Z + cx``, ``v = fy Y / Z + cy``.

Exactness
---------
:func:`projection_matrix` builds the OpenGL frustum directly from fx, fy, cx, cy and the renderer's pixel
sampling positions, so that rendered images agree with :func:`project_points` (``K [R | t]``) to the
rasteriser's aliasing (under ~0.5 px). The renderers sample differently (measured in
tests/sim/test_camera.py, and read from bullet3's sources):

* TinyRenderer shades pixel (u, v) at OpenGL window coordinates (u, H - 1 - v): it tests integer
  positions (``our_gl.cpp``) and then flips the rows of its buffer.
* OpenGL (``gl``, and PyBullet's EGL plugin) shades pixel (u, v) at (u + 0.5, H - v - 0.5), the usual
  pixel centres.

The backends themselves (``gl``, ``tiny``, ``egl``, and ``auto``) are in :mod:`marl_land.sim.renderer`.
A loaded EGL plugin takes over *every* ``getCameraImage`` call of its client, ER_TINY_RENDERER included;
:class:`Camera` asks the backend which renderer draws and picks the matrix accordingly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
import pybullet as p

# MOUNT_TO_OPTICAL (mount frame x forward -> OpenCV optical frame) lives in the neutral marl_land.geometry;
# re-exported here so that this module's API is unchanged.
from marl_land.geometry import MOUNT_TO_OPTICAL, pinhole, scale_K
from marl_land.sim.renderer import (
    PIXEL_SAMPLE_OFFSET,
    Lighting,
    Renderer,
    RendererChoice,
    backend_for,
    client_renderer,
    enable_egl,
    forget_client,
    resolve_renderer,
)

__all__ = [
    "MOUNT_TO_OPTICAL",
    "Camera",
    "ImageEffects",
    "Frame",
    "Intrinsics",
    "Lighting",
    "Renderer",
    "apply_image_effects",
    "client_renderer",
    "enable_egl",
    "forget_client",
    "look_at",
    "pose_matrix",
    "project_points",
    "projection_matrix",
    "view_matrix",
]

FovAxis = Literal["diagonal", "horizontal", "vertical"]


# ----------------------------------------------------------------------------------------- validation
def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _finite(name: str, value: object, *, positive: bool = False, non_negative: bool = False) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x) or (positive and x <= 0.0) or (non_negative and x < 0.0):
        kind = "positive " if positive else "non-negative " if non_negative else ""
        raise ValueError(f"{name} must be a {kind}finite number, got {value!r}")
    return x


def _transform(name: str, T: object) -> np.ndarray:
    """Validate a rigid 4x4 transform (float64 copy). Runs for every rendered frame, so it avoids numpy's
    slower helpers (allclose, det) for the same tests."""
    M = np.array(T, dtype=np.float64)
    if M.shape != (4, 4) or not np.isfinite(M).all():
        raise ValueError(f"{name} must be a finite 4x4 homogeneous transform, got shape {M.shape}")
    R = M[:3, :3]
    if np.abs(M[3] - _LAST_ROW).max() > 1e-8 or np.abs(R.T @ R - _I3).max() > 1e-6:
        raise ValueError(f"{name} must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0.0:
        raise ValueError(f"{name} must be a proper rotation (det +1), not a reflection")
    return M


_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_I3 = np.eye(3)


def _renderer(name: str, renderer: str) -> str:
    if renderer not in PIXEL_SAMPLE_OFFSET:
        raise ValueError(f"{name} must be one of {sorted(PIXEL_SAMPLE_OFFSET)}, got {renderer!r}")
    return renderer


# ----------------------------------------------------------------------------------------- intrinsics
@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention: pixel (0, 0) is the centre of the top-left pixel).

    Attributes:
        width, height: Image size, pixels.
        fx, fy: Focal lengths, pixels.
        cx, cy: Principal point, pixels.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        # object.__setattr__ because the dataclass is frozen; normalises numpy scalars to Python types.
        object.__setattr__(self, "width", _positive_int("width", self.width))
        object.__setattr__(self, "height", _positive_int("height", self.height))
        object.__setattr__(self, "fx", _finite("fx", self.fx, positive=True))
        object.__setattr__(self, "fy", _finite("fy", self.fy, positive=True))
        object.__setattr__(self, "cx", _finite("cx", self.cx))
        object.__setattr__(self, "cy", _finite("cy", self.cy))

    @property
    def K(self) -> np.ndarray:
        """3x3 camera matrix (float64)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height), pixels."""
        return (self.width, self.height)

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float, axis: FovAxis = "diagonal") -> Intrinsics:
        """Square-pixel intrinsics with the principal point at the image centre.

        Args:
            width, height: Image size, pixels.
            fov_deg: Full field of view across ``axis``, degrees, in (0, 180). The image extent is measured
                between outer pixel edges (``width`` pixels across, not ``width - 1``).
            axis: ``"diagonal"``, ``"horizontal"`` or ``"vertical"``.
        """
        width = _positive_int("width", width)
        height = _positive_int("height", height)
        fov = _finite("fov_deg", fov_deg, positive=True)
        if fov >= 180.0:
            raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg!r}")
        extents = {
            "diagonal": math.hypot(width, height),
            "horizontal": float(width),
            "vertical": float(height),
        }
        if axis not in extents:
            raise ValueError(f"axis must be one of {sorted(extents)}, got {axis!r}")
        f = 0.5 * extents[axis] / math.tan(math.radians(fov) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera imaged at another resolution (same field of view).

        Pixel edges scale, pixel centres do not: a point at u maps to ``(u + 0.5) * s - 0.5``.
        """
        width = _positive_int("width", width)
        height = _positive_int("height", height)
        K = scale_K(self.K, (self.width, self.height), (width, height))
        return Intrinsics(width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2])

    def fov_deg(self, axis: FovAxis = "diagonal") -> float:
        """Full field of view across ``axis``, degrees, for a centred principal point."""
        if axis == "horizontal":
            return math.degrees(2.0 * math.atan(0.5 * self.width / self.fx))
        if axis == "vertical":
            return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))
        if axis == "diagonal":
            return math.degrees(
                2.0 * math.atan(math.hypot(0.5 * self.width / self.fx, 0.5 * self.height / self.fy))
            )
        raise ValueError(f"axis must be 'diagonal', 'horizontal' or 'vertical', got {axis!r}")


# ------------------------------------------------------------------------------------------- matrices
def projection_matrix(
    intr: Intrinsics, near: float, far: float, renderer: Renderer = "tiny"
) -> tuple[float, ...]:
    """OpenGL projection matrix (16 floats, column-major, for ``p.getCameraImage``) from intrinsics.

    Built from fx, fy, cx, cy (an off-centre frustum), not from a field of view and an aspect ratio, so
    that camera point (X, Y, Z) renders at ``u = fx X / Z + cx``, ``v = fy Y / Z + cy`` in the returned
    image (row 0 at the top), with the renderer's pixel sampling positions accounted for.

    Args:
        intr: Intrinsics of the rendered image (its size is the ``getCameraImage`` size).
        near, far: Clipping distances along the optical axis, metres, ``0 < near < far``.
        renderer: Renderer that will draw the image (``"gl"``, ``"tiny"`` or ``"egl"``); see the module
            docstring.
    """
    near = _finite("near", near, positive=True)
    far = _finite("far", far, positive=True)
    if far <= near:
        raise ValueError(f"far must be greater than near, got near={near}, far={far}")
    ox, oy = PIXEL_SAMPLE_OFFSET[_renderer("renderer", renderer)]
    w, h = intr.width, intr.height
    # NDC of the pixel sample: x_ndc = 2 (u + ox) / W - 1, y_ndc = 1 - 2 (v + oy) / H, with eye coordinates
    # (X, -Y, -Z) and w_clip = Z. Solving for the matrix entries gives the terms below.
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * intr.fx / w
    P[0, 2] = 1.0 - 2.0 * (intr.cx + ox) / w
    P[1, 1] = 2.0 * intr.fy / h
    P[1, 2] = 2.0 * (intr.cy + oy) / h - 1.0
    P[2, 2] = -(far + near) / (far - near)
    P[2, 3] = -2.0 * far * near / (far - near)
    P[3, 2] = -1.0
    return tuple(float(x) for x in P.flatten(order="F"))


# OpenGL eye frame (x right, y up, z backwards) from OpenCV camera frame: flip y and z.
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def _invert_rigid(T: np.ndarray) -> np.ndarray:
    inv = np.eye(4)
    inv[:3, :3] = T[:3, :3].T
    inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return inv


def view_matrix(T_world_camera: np.ndarray) -> tuple[float, ...]:
    """PyBullet/OpenGL view matrix (16 floats, column-major) for an OpenCV-convention camera pose.

    Args:
        T_world_camera: 4x4 pose of the OpenCV camera frame in the world frame (metres).
    """
    T = _transform("T_world_camera", T_world_camera)
    V = _GL_FROM_CV @ _invert_rigid(T)
    return tuple(float(x) for x in V.flatten(order="F"))


def project_points(K: np.ndarray, T_world_camera: np.ndarray, points_world: np.ndarray) -> np.ndarray:
    """Project world points to pixels with ``K [R | t]``.

    Args:
        K: 3x3 camera matrix, pixels.
        T_world_camera: 4x4 pose of the OpenCV camera frame in the world, metres.
        points_world: (N, 3) or (3,) points in the world frame, metres.

    Returns:
        (N, 2) (or (2,)) pixel coordinates (u, v), OpenCV convention. Points on or behind the camera plane
        (Z <= 0) give NaN. Points outside the image are still projected.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be a 3x3 camera matrix, got shape {K.shape}")
    T = _transform("T_world_camera", T_world_camera)
    pts = np.asarray(points_world, dtype=np.float64)
    single = pts.ndim == 1
    if pts.shape[-1:] != (3,) or pts.ndim > 2:
        raise ValueError(f"points_world must have shape (N, 3) or (3,), got {pts.shape}")
    projected, depth = pinhole(K, T, pts.reshape(-1, 3))
    uv = np.where((depth > 0.0)[:, None], projected, np.nan)
    return uv[0] if single else uv


def look_at(
    eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """OpenCV-convention camera pose looking from ``eye`` at ``target`` (world frame, metres).

    The camera z axis points at the target, x to the right and y down, with ``up`` appearing upwards in
    the image (``up`` must not be parallel to the viewing direction; use e.g. ``up=(0, 1, 0)`` for a
    camera looking straight down).

    Returns:
        4x4 ``T_world_camera``.
    """
    eye_v = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye_v
    norm = np.linalg.norm(forward)
    if not norm > 1e-12:
        raise ValueError("target must differ from eye")
    z = forward / norm
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if not np.linalg.norm(x) > 1e-9:
        raise ValueError("up must not be parallel to the viewing direction (target - eye)")
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye_v
    return T


def pose_matrix(position: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """4x4 ``T_world_frame`` from a position (metres) and a quaternion (x, y, z, w), e.g. from
    ``p.getBasePositionAndOrientation``."""
    T = np.eye(4)
    T[:3, :3] = np.array(p.getMatrixFromQuaternion(list(map(float, quaternion)))).reshape(3, 3)
    T[:3, 3] = np.asarray(position, dtype=np.float64)
    return T


# ------------------------------------------------------------------------------------- image effects
@dataclass(frozen=True)
class ImageEffects:
    """Sensor effects applied to rendered images, in this order: blur, exposure gain, noise.

    Attributes:
        noise_std: Standard deviation of additive Gaussian noise, grey levels (0-255 scale).
        blur_sigma_px: Gaussian blur sigma, pixels of the rendered image (0: none).
        exposure: Multiplicative gain on intensities (1: unchanged).
    """

    noise_std: float = 0.0
    blur_sigma_px: float = 0.0
    exposure: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_std", _finite("noise_std", self.noise_std, non_negative=True))
        object.__setattr__(
            self, "blur_sigma_px", _finite("blur_sigma_px", self.blur_sigma_px, non_negative=True)
        )
        object.__setattr__(self, "exposure", _finite("exposure", self.exposure, non_negative=True))

    @property
    def is_identity(self) -> bool:
        """True when the effects leave an image unchanged."""
        return self.noise_std == 0.0 and self.blur_sigma_px == 0.0 and self.exposure == 1.0


def apply_image_effects(image: np.ndarray, effects: ImageEffects, rng: np.random.Generator) -> np.ndarray:
    """Blur (cv2.GaussianBlur), then gain, then Gaussian noise, then clip to uint8.

    Args:
        image: uint8 image, HxW or HxWxC.
        effects: The effects.
        rng: Source of the noise (only drawn from when ``noise_std > 0``).

    Returns:
        A new uint8 image of the same shape.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError(f"image must be a uint8 numpy array, got {getattr(image, 'dtype', type(image))}")
    if effects.is_identity:
        return image.copy()
    out = image
    if effects.blur_sigma_px > 0.0:
        out = cv2.GaussianBlur(out, (0, 0), sigmaX=effects.blur_sigma_px, borderType=cv2.BORDER_REFLECT_101)
    if effects.exposure == 1.0 and effects.noise_std == 0.0:
        return out
    f = out.astype(np.float32)
    if effects.exposure != 1.0:
        f *= np.float32(effects.exposure)
    if effects.noise_std > 0.0:
        f += rng.standard_normal(f.shape, dtype=np.float32) * np.float32(effects.noise_std)
    return np.clip(np.rint(f), 0.0, 255.0).astype(np.uint8)


# -------------------------------------------------------------------------------------------- camera
@dataclass(frozen=True)
class Frame:
    """One rendered camera frame.

    Attributes:
        image: uint8 HxWx3 RGB, or HxW for a grayscale camera, with the camera's effects applied.
        mask: Body id seen at each pixel (int32 HxW, -1 for none), or None when not asked for.
        depth: Distance along the optical axis (camera z) of the surface seen at each pixel, metres
            (float32 HxW, ``inf`` where nothing is), or None when not asked for.
    """

    image: np.ndarray
    mask: np.ndarray | None = None
    depth: np.ndarray | None = None


class Camera:
    """A pinhole camera rigidly mounted on a body, rendering a PyBullet client's scene.

    Args:
        client: PyBullet physics client id.
        intrinsics: Nominal intrinsics (the real sensor's resolution).
        T_body_camera: 4x4 pose of the OpenCV optical frame in the body frame, metres (see
            :data:`MOUNT_TO_OPTICAL` for building it from a x-forward mount).
        near, far: Clipping distances, metres.
        grayscale: Return HxW luma images (cv2 RGB2GRAY) instead of HxWx3 RGB.
        renderer: ``"auto"``, ``"gl"``, ``"tiny"`` or ``"egl"`` (see :mod:`marl_land.sim.renderer`;
            ``MARL_LAND_RENDERER`` overrides it). ``"egl"`` falls back to TinyRenderer with one warning
            when the plugin cannot be loaded into ``client``.
        render_size: (width, height) to render at instead of the nominal size, e.g. half resolution for
            speed; images then have this size and :attr:`render_intrinsics` describes them.
        effects: Sensor effects applied to each image (None: none).
        rng: Random generator for the noise (default: a fresh ``np.random.default_rng()``).
    """

    def __init__(
        self,
        client: int,
        intrinsics: Intrinsics,
        T_body_camera: np.ndarray,
        near: float = 0.05,
        far: float = 50.0,
        grayscale: bool = False,
        renderer: RendererChoice = "auto",
        render_size: tuple[int, int] | None = None,
        effects: ImageEffects | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics must be an Intrinsics, got {type(intrinsics).__name__}")
        if effects is not None and not isinstance(effects, ImageEffects):
            raise ValueError(f"effects must be an ImageEffects or None, got {type(effects).__name__}")
        self.client = int(client)
        self.intrinsics = intrinsics
        self.T_body_camera = _transform("T_body_camera", T_body_camera)
        self.near = _finite("near", near, positive=True)
        self.far = _finite("far", far, positive=True)
        projection_matrix(intrinsics, self.near, self.far)  # validates near < far
        self.grayscale = bool(grayscale)
        if render_size is None:
            self._render_intrinsics = intrinsics
        else:
            if len(render_size) != 2:
                raise ValueError(f"render_size must be (width, height), got {render_size!r}")
            rw = _positive_int("render_size[0]", render_size[0])
            rh = _positive_int("render_size[1]", render_size[1])
            self._render_intrinsics = intrinsics.scaled(rw, rh)
        self.effects = effects
        self.rng = rng if rng is not None else np.random.default_rng()
        self._choice = resolve_renderer(renderer)
        self._backend = backend_for(self.client, self._choice)
        self._projection: dict[str, tuple[float, ...]] = {}

    @property
    def render_intrinsics(self) -> Intrinsics:
        """Intrinsics of the images :meth:`render` returns (nominal ones scaled to ``render_size``)."""
        return self._render_intrinsics

    @property
    def renderer(self) -> Renderer:
        """The renderer actually drawing this camera's images (``gl``, ``tiny`` or ``egl``)."""
        if self._choice != "gl" and self._backend.name != client_renderer(self.client):
            # The EGL plugin is a property of the client: loaded after this camera was made, it draws
            # every PyBullet render of the client from then on.
            self._backend = backend_for(self.client, client_renderer(self.client))
        return self._backend.name

    def T_world_camera(self, T_world_body: np.ndarray) -> np.ndarray:
        """4x4 pose of the optical frame in the world, given the body pose ``T_world_body`` (4x4)."""
        return _transform("T_world_body", T_world_body) @ self.T_body_camera

    def projection(self) -> tuple[float, ...]:
        """The OpenGL projection matrix used for the current renderer (16 floats, column-major)."""
        renderer = self.renderer
        if renderer not in self._projection:
            self._projection[renderer] = projection_matrix(
                self._render_intrinsics, self.near, self.far, renderer
            )
        return self._projection[renderer]

    def render(self, T_world_body: np.ndarray, lighting: Lighting | None = None) -> np.ndarray:
        """Render the camera image for the body pose ``T_world_body`` (4x4, world frame, metres).

        Args:
            T_world_body: pose of the body the camera is mounted on.
            lighting: The light (direction, colour, coefficients); None: the renderer's default.

        Returns:
            uint8 image of :attr:`render_intrinsics` size: HxWx3 RGB, or HxW when ``grayscale``.
        """
        return self.render_frame(T_world_body, lighting).image

    def render_with_mask(
        self, T_world_body: np.ndarray, lighting: Lighting | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`render`, plus the per-pixel id of the body seen there (int32 HxW, -1 for none)."""
        frame = self.render_frame(T_world_body, lighting, segmentation=True)
        assert frame.mask is not None
        return frame.image, frame.mask

    def render_frame(
        self,
        T_world_body: np.ndarray,
        lighting: Lighting | None = None,
        segmentation: bool = False,
        depth: bool = False,
    ) -> Frame:
        """Render one :class:`Frame`: the image, and the segmentation mask and depth when asked for.

        The ``gl`` renderer writes body ids in the same pass as colours; TinyRenderer pays extra for them.
        """
        intr = self._render_intrinsics
        T_world_camera = _transform("T_world_body", T_world_body) @ self.T_body_camera
        rgb, mask, zbuf = self._backend.draw(
            intr.width,
            intr.height,
            view_matrix(T_world_camera),
            self.projection(),
            lighting,
            segmentation=segmentation,
            depth=depth,
        )
        image = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if self.grayscale else np.ascontiguousarray(rgb)
        if self.effects is not None:
            image = apply_image_effects(image, self.effects, self.rng)
        metric = None
        if zbuf is not None:
            # OpenGL window depth d in [0, 1] back to eye depth:
            # z_ndc = 2 d - 1, Z = 2 n f / (f + n - z_ndc (f - n)).
            n, f = self.near, self.far
            z_ndc = 2.0 * zbuf.astype(np.float64) - 1.0
            with np.errstate(divide="ignore"):
                metric = (2.0 * n * f / (f + n - z_ndc * (f - n))).astype(np.float32)
            metric[zbuf >= 1.0] = np.inf
        return Frame(image, mask, metric)
