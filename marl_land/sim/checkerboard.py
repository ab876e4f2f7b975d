"""A printed checkerboard calibration target and rendered calibration views of it.

Board geometry
--------------
A :class:`Checkerboard` has ``cols x rows`` INNER corners (OpenCV's ``patternSize``), so
``(cols + 1) x (rows + 1)`` squares of side ``square`` metres, with a white margin of ``margin_squares``
squares all round (``findChessboardCornersSB`` wants roughly one square of white border). The top-left
square of the upright print is black, as in OpenCV's ``pattern.png``.

Board frame
-----------
Like the tag frame (:mod:`marl_land.sim.tags`): origin at the centre of the board, x to the right and y up
as seen by a viewer facing the printed side, z out of the printed side towards that viewer.
:meth:`Checkerboard.object_points` lists the inner corners row by row from the top-left one, left to
right, top row first. That is the order ``cv2.findChessboardCorners`` reports for an upright board whose
``cols + rows`` is odd (the default 9 x 6), and the canonical order of
:func:`marl_land.perception.calibration.find_corners` (which also puts ``findChessboardCornersSB``'s
output, reversed for such boards, in it); verified by tests/perception/test_calibration.py.

Calibration views
-----------------
:func:`render_calibration_views` imitates a person waving the board in front of a drone's camera: random
distances, positions across the whole image and tilts of 15-40 deg leaning every way (about both board
axes), as Zhang's method needs. The camera is the drone's own :class:`~marl_land.sim.camera.Camera`
(same intrinsics at the render resolution, renderer, grayscale setting and sensor effects as
:class:`~marl_land.sim.world.World` builds), rendering in a private PyBullet client that holds only a
neutral floor and the board.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

from marl_land.config import CameraSpec, WorldSpec, load_world
from marl_land.sim.camera import Camera, ImageEffects, Intrinsics
from marl_land.sim.renderer import RendererChoice, forget_client
from marl_land.sim.tags import _write_atomic, textured_quad  # the shared write-then-rename helper
from marl_land.sim.world import World, camera_intrinsics, camera_mount

__all__ = [
    "Checkerboard",
    "calibration_poses",
    "checkerboard_cache_dir",
    "create_checkerboard_body",
    "render_board_views",
    "render_calibration_views",
]

# Bump when the generated files change, so that stale cache entries are never reused.
_CACHE_VERSION = 1

# Where the camera sits while the board is waved in front of it: high above the floor, so that even a
# down-looking camera (Level I) sees the board well before the floor.
_T_WORLD_BODY = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 3.0], [0, 0, 0, 1.0]])
_FLOOR_RGBA = (0.55, 0.55, 0.52, 1.0)

# Board facing the camera upright: board x = camera x (right), board y = camera -y (up), board z = camera
# -z (towards the camera). R_camera_board of a fronto-parallel board.
_R_FACING = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Checkerboard:
    """A planar checkerboard target.

    Attributes:
        cols, rows: Inner corners per row and per column (OpenCV ``patternSize = (cols, rows)``).
        square: Side of one square, metres.
        margin_squares: White margin around the squares, in squares.
        pixels_per_square: Texture resolution, pixels per square (edges fall on texel boundaries).
    """

    cols: int = 9
    rows: int = 6
    square: float = 0.06
    margin_squares: int = 1
    pixels_per_square: int = 40

    def __post_init__(self) -> None:
        for name, minimum in (("cols", 2), ("rows", 2), ("margin_squares", 0), ("pixels_per_square", 2)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
                raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
            object.__setattr__(self, name, int(value))
        try:
            ok = math.isfinite(float(self.square)) and float(self.square) > 0.0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"square must be a positive finite length in metres, got {self.square!r}")
        object.__setattr__(self, "square", float(self.square))

    @property
    def pattern(self) -> tuple[int, int]:
        """OpenCV ``patternSize``: (inner corners per row, inner corners per column)."""
        return (self.cols, self.rows)

    @property
    def size(self) -> tuple[float, float]:
        """Printed width and height including the margin, metres."""
        m = 2 * self.margin_squares
        return ((self.cols + 1 + m) * self.square, (self.rows + 1 + m) * self.square)

    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame, metres, shape (cols * rows, 3), z = 0.

        Row by row from the top-left inner corner of the upright board: left to right, then downwards
        (x increasing along a row, y decreasing from row to row).
        """
        c, r = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        x = (c.ravel() - (self.cols - 1) / 2.0) * self.square
        y = ((self.rows - 1) / 2.0 - r.ravel()) * self.square
        return np.column_stack([x, y, np.zeros_like(x)])

    def outline(self, margin: bool = True) -> np.ndarray:
        """Corners of the printed sheet (``margin=True``) or of its squares alone, board frame, m, (4, 3).

        Order: bottom-left, bottom-right, top-right, top-left as seen facing the printed side.
        """
        w, h = self.size if margin else ((self.cols + 1) * self.square, (self.rows + 1) * self.square)
        return np.array(
            [[-w / 2, -h / 2, 0.0], [w / 2, -h / 2, 0.0], [w / 2, h / 2, 0.0], [-w / 2, h / 2, 0.0]]
        )

    def image(self) -> np.ndarray:
        """The upright print as a uint8 grayscale image (0 black, 255 white), top-left square black."""
        n = self.pixels_per_square
        nx, ny = self.cols + 1, self.rows + 1
        # One pixel per square, then an exact integer upscale: edges land on texel boundaries.
        squares = np.where((np.add.outer(np.arange(ny), np.arange(nx)) % 2) == 0, 0, 255).astype(np.uint8)
        squares = np.repeat(np.repeat(squares, n, axis=0), n, axis=1)
        pad = self.margin_squares * n
        return cv2.copyMakeBorder(squares, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)

    def mesh(self) -> Path:
        """Path of a unit textured quad OBJ showing the board (written, with MTL and PNG, on first use).

        The quad spans [-0.5, 0.5]^2 in the board's x-y plane (scale it by :attr:`size` with
        ``meshScale``), front face towards +z, UVs laid out as in :func:`marl_land.sim.tags.tag_mesh`, so a
        viewer on the +z side sees :meth:`image` upright and unmirrored. File names carry a hash of the
        image: PyBullet caches mesh textures by file name, so different boards must not share one.
        """
        img = self.image()
        digest = hashlib.sha1(f"{_CACHE_VERSION}|{img.shape}|".encode() + img.tobytes()).hexdigest()[:16]
        cache = checkerboard_cache_dir()
        stem = f"checkerboard_{self.cols}x{self.rows}_{digest}"
        png = cache / f"{stem}.png"
        if not png.exists():
            ok, encoded = cv2.imencode(".png", img)
            if not ok:
                raise RuntimeError(f"cv2.imencode failed for {png.name}")
            _write_atomic(png, encoded.tobytes())  # the PNG before the quad that refers to it
        return textured_quad(png, material="board")


def checkerboard_cache_dir() -> Path:
    """Directory for generated checkerboard textures and meshes, per user, under the system temp dir."""
    user = os.environ.get("USER") or (str(os.getuid()) if hasattr(os, "getuid") else "user")
    path = Path(tempfile.gettempdir()) / f"marl_land_checkerboards_{user}" / f"v{_CACHE_VERSION}"
    path.mkdir(parents=True, exist_ok=True)
    return path


def create_checkerboard_body(client: int, board: Checkerboard, T_world_board: np.ndarray) -> int:
    """Create a massless, collision-free textured quad showing ``board``.

    The texture comes with the mesh (MTL ``map_Kd``), not ``p.changeVisualShape(textureUniqueId=...)``,
    for the EGL reason given in :func:`marl_land.sim.tags.create_tag_body`.

    Args:
        client: PyBullet physics client id.
        board: The target.
        T_world_board: 4x4 pose of the board frame in the world, metres.

    Returns:
        PyBullet body id.
    """
    w, h = board.size
    shape = p.createVisualShape(
        p.GEOM_MESH,
        fileName=str(board.mesh()),
        meshScale=[w, h, 1.0],
        rgbaColor=[1.0, 1.0, 1.0, 1.0],
        physicsClientId=client,
    )
    if shape < 0:
        raise RuntimeError("PyBullet could not create the checkerboard's visual shape")
    position, quaternion = _position_quaternion(T_world_board)
    return p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=shape,
        basePosition=position,
        baseOrientation=quaternion,
        physicsClientId=client,
    )


# ------------------------------------------------------------------------------------------ helpers
def _position_quaternion(T: np.ndarray) -> tuple[list[float], list[float]]:
    """Position and (x, y, z, w) quaternion of a rigid 4x4 transform (Shepperd's method)."""
    R = np.asarray(T, dtype=np.float64)[:3, :3]
    tr = np.trace(R)
    # Divide by the largest of the four candidate terms, for accuracy near 180 deg rotations.
    if tr > max(R[0, 0], R[1, 1], R[2, 2]):
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
    return [float(x) for x in np.asarray(T)[:3, 3]], [float(x) for x in q]


def _axis_angle(axis: Sequence[float], angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` radians about the unit vector ``axis`` (Rodrigues' formula)."""
    x, y, z = axis
    Kx = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * Kx + (1.0 - math.cos(angle)) * (Kx @ Kx)


def _camera_spec(
    source: CameraSpec | WorldSpec | World | str | Path, drone: str
) -> tuple[CameraSpec, RendererChoice | None]:
    """The camera spec of ``drone`` in ``source`` and the world's renderer (None for a bare CameraSpec)."""
    if isinstance(source, CameraSpec):
        return source, None
    spec = source.spec if isinstance(source, World) else source
    if not isinstance(spec, WorldSpec):
        spec = load_world(spec)
    if drone not in spec.drones:
        raise ValueError(f"unknown drone {drone!r}; the world has {', '.join(sorted(spec.drones))}")
    return spec.drones[drone].camera, spec.renderer


def _render_intrinsics(spec: CameraSpec) -> Intrinsics:
    """The intrinsics of the images a World renders for this camera spec (as :class:`Camera` scales them)."""
    intr = camera_intrinsics(spec)
    return intr if spec.render_resolution is None else intr.scaled(*spec.render_resolution)


# ------------------------------------------------------------------------------------------- views
def calibration_poses(
    intrinsics: Intrinsics,
    board: Checkerboard,
    n_views: int,
    rng: np.random.Generator,
    tilt_deg: tuple[float, float] = (15.0, 40.0),
    max_roll_deg: float = 15.0,
    width_fraction: tuple[float, float] = (0.5, 0.9),
) -> list[np.ndarray]:
    """Random board poses ``T_camera_board`` (4x4, OpenCV camera frame, metres) with every square in view.

    View k tilts the board out of the fronto-parallel pose by an angle drawn from ``tilt_deg`` about an
    in-plane axis whose direction is drawn from the k-th of ``n_views`` equal sectors of the circle, so
    the views lean every way (about both board axes, up to the full tilt about either) instead of
    clustering near fronto-parallel, where Zhang's method cannot separate focal length from distance.
    The board is then rolled in its plane by up to ``max_roll_deg`` and placed at a distance where it
    spans ``width_fraction`` of the image width, centred on a uniformly drawn pixel. Poses whose squares
    come closer than 2 px to the image border are drawn again; the white margin may leave the image (the
    detectors cope), which lets the corners reach further into the image corners, where distortion is
    otherwise unconstrained.

    Args:
        intrinsics: Intrinsics of the rendered images.
        board: The target.
        n_views: Number of poses.
        rng: Random generator (all randomness comes from it).
        tilt_deg: Range of the out-of-plane tilt, degrees.
        max_roll_deg: Bound of the in-plane roll, degrees.
        width_fraction: Range of the board's apparent width as a fraction of the image width.
    """
    if isinstance(n_views, bool) or not isinstance(n_views, (int, np.integer)) or n_views < 1:
        raise ValueError(f"n_views must be a positive integer, got {n_views!r}")
    K = intrinsics.K
    K_inv = np.linalg.inv(K)
    w, h = intrinsics.size
    outline = board.outline(margin=False)
    poses: list[np.ndarray] = []
    for k in range(n_views):
        for _attempt in range(10_000):
            tilt = math.radians(rng.uniform(*tilt_deg))
            phi = 2.0 * math.pi * (k + rng.uniform()) / n_views
            roll = math.radians(rng.uniform(-max_roll_deg, max_roll_deg))
            depth = intrinsics.fx * board.size[0] / (rng.uniform(*width_fraction) * w)
            u, v = rng.uniform(-0.5, w - 0.5), rng.uniform(-0.5, h - 0.5)
            T = np.eye(4)
            T[:3, :3] = (
                _R_FACING
                @ _axis_angle((0.0, 0.0, 1.0), roll)
                @ _axis_angle((math.cos(phi), math.sin(phi), 0.0), tilt)
            )
            T[:3, 3] = depth * (K_inv @ [u, v, 1.0])
            cam = outline @ T[:3, :3].T + T[:3, 3]
            if np.any(cam[:, 2] < 0.1):
                continue
            uv = cam[:, :2] / cam[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
            if np.all((uv >= 2.0) & (uv <= [w - 3.0, h - 3.0])):
                poses.append(T)
                break
        else:  # pragma: no cover - only with absurd width_fraction / tilt settings
            raise RuntimeError("could not place the board inside the image; reduce width_fraction")
    return poses


def render_board_views(
    source: CameraSpec | WorldSpec | World | str | Path,
    poses: Sequence[np.ndarray],
    drone: str = "level_2",
    board: Checkerboard | None = None,
    seed: int = 0,
    renderer: RendererChoice | None = None,
) -> tuple[list[np.ndarray], np.ndarray, tuple[int, int]]:
    """Render the board at given poses with a drone's camera.

    Args:
        source: A camera spec, or a world (spec, :class:`World`, name or path) whose ``drone`` camera to use.
        poses: Board poses ``T_camera_board`` (4x4, OpenCV camera frame, metres).
        drone: Which drone's camera, when ``source`` is a world.
        board: The target (default :class:`Checkerboard()`).
        seed: Seeds the camera's sensor noise, if its spec has any.
        renderer: ``"auto"``, ``"gl"``, ``"tiny"`` or ``"egl"``; default: the world's renderer (``"auto"`` for
            a bare camera spec).

    Returns:
        ``(images, K, image_size)``: grayscale uint8 HxW images (RGB cameras converted with
        cv2 RGB2GRAY), the TRUE 3x3 camera matrix of the rendered images (pixels, OpenCV convention) and
        their (width, height).
    """
    spec, world_renderer = _camera_spec(source, drone)
    board = board or Checkerboard()
    renderer = renderer or world_renderer or "auto"
    fx = spec.effects
    client = p.connect(p.DIRECT)
    try:
        # The camera first: PyBullet's EGL plugin (renderer "egl") only draws bodies created after it.
        camera = Camera(
            client,
            camera_intrinsics(spec),
            camera_mount(spec),
            near=spec.near,
            far=spec.far,
            grayscale=spec.grayscale,
            renderer=renderer,
            render_size=spec.render_resolution,
            effects=ImageEffects(fx.noise_std, fx.blur_sigma_px, fx.exposure),
            rng=np.random.default_rng(seed),
        )
        floor = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[15, 15, 0.001], rgbaColor=list(_FLOOR_RGBA), physicsClientId=client
        )
        p.createMultiBody(0, -1, floor, [0, 0, 0], physicsClientId=client)
        T_world_camera = camera.T_world_camera(_T_WORLD_BODY)
        images: list[np.ndarray] = []
        body = -1
        for T_camera_board in poses:
            T = np.asarray(T_camera_board, dtype=np.float64)
            if T.shape != (4, 4):
                raise ValueError(f"each pose must be a 4x4 transform, got shape {T.shape}")
            if body < 0:
                body = create_checkerboard_body(client, board, T_world_camera @ T)
            else:
                position, quaternion = _position_quaternion(T_world_camera @ T)
                p.resetBasePositionAndOrientation(body, position, quaternion, physicsClientId=client)
            image = camera.render(_T_WORLD_BODY)
            images.append(image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))
        intr = camera.render_intrinsics
        return images, intr.K, intr.size
    finally:
        p.disconnect(physicsClientId=client)
        forget_client(client)  # PyBullet reuses client ids


def render_calibration_views(
    camera_spec_or_world: CameraSpec | WorldSpec | World | str | Path,
    drone: str = "level_2",
    n_views: int = 20,
    seed: int = 0,
    board: Checkerboard | None = None,
    renderer: RendererChoice | None = None,
) -> tuple[list[np.ndarray], np.ndarray, tuple[int, int]]:
    """Render ``n_views`` views of a checkerboard waved in front of a drone's camera.

    Deterministic for a seed: the poses come from :func:`calibration_poses` with
    ``np.random.default_rng(seed)``, and the sensor noise (if the camera spec has any) from a generator
    spawned from it.

    Args:
        camera_spec_or_world: A camera spec, or a world (spec, :class:`World`, name or path).
        drone: Which drone's camera, when a world is given (``"level_1"`` or ``"level_2"``).
        n_views: Number of views.
        seed: Random seed.
        board: The target (default :class:`Checkerboard()`: 9 x 6 inner corners, 0.06 m squares).
        renderer: ``"auto"``, ``"gl"``, ``"tiny"`` or ``"egl"``; default: the world's renderer.

    Returns:
        ``(images, K_true, image_size)`` as :func:`render_board_views` returns them.
    """
    spec, _ = _camera_spec(camera_spec_or_world, drone)
    board = board or Checkerboard()
    rng = np.random.default_rng(seed)
    noise_seed = int(rng.spawn(1)[0].integers(2**63))
    poses = calibration_poses(_render_intrinsics(spec), board, n_views, rng)
    return render_board_views(camera_spec_or_world, poses, drone, board, noise_seed, renderer)
