"""Rigid-body geometry shared by the simulator and perception (numpy only, no PyBullet).

:mod:`marl_land.sim` renders a scene and :mod:`marl_land.perception` measures it; both need the same
rotations, camera mounts and tag corners. They live here so that perception never imports the simulator.

Conventions
-----------
* World frame ENU (z up), metres, radians. Quaternions ``(x, y, z, w)`` as in PyBullet.
* ``rpy`` is roll, pitch, yaw applied as EXTRINSIC rotations about world x, then y, then z (PyBullet's
  ``getQuaternionFromEuler``), i.e. ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
* ``T_a_b`` is the 4x4 homogeneous transform mapping coordinates in frame b to frame a.
* Camera (optical) frame OpenCV: x right, y down, z forward. Pixel (0, 0) is the centre of the top-left
  pixel.
* Tag frame and corner order: see :func:`tag_corners_local` (and :mod:`marl_land.sim.tags`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

if TYPE_CHECKING:  # config pulls in pydantic/yaml; geometry only reads attributes of the specs
    from marl_land.config import CameraSpec, WorldSpec

__all__ = [
    "MOUNT_TO_OPTICAL",
    "PAD_TAG_LIFT",
    "camera_mount",
    "image_box",
    "pinhole",
    "scale_K",
    "invert_pose",
    "matrix_to_rpy",
    "nominal_K",
    "pad_tag_corners",
    "pose",
    "quaternion_to_matrix",
    "render_K",
    "rotation_angle",
    "rpy_to_matrix",
    "tag_corners_local",
    "tag_corners_world",
    "tag_map",
]

#: A short vector of numbers (a position, a velocity, an ``rpy``, a quaternion): a sequence of floats or a
#: 1-D array. The functions that take one read it with ``np.asarray``.
Vector: TypeAlias = Sequence[float] | np.ndarray

#: Rotation from a ROS-style camera mount frame (x forward, y left, z up) to the OpenCV optical frame
#: (x right, y down, z forward): ``T_body_camera[:3, :3] = R_body_mount @ MOUNT_TO_OPTICAL``.
MOUNT_TO_OPTICAL: np.ndarray = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
MOUNT_TO_OPTICAL.setflags(write=False)

#: Height of the pad tag's quad above the pad's top face, m (as built by ``sim.world``): proud of the
#: face so that the two do not z-fight.
PAD_TAG_LIFT: float = 5e-4


# ----------------------------------------------------------------------------------------- validation
def _vector(name: str, value: Vector, n: int) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {n} finite numbers, got {value!r}")
    return v


def finite_array(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` with finite entries; else a ValueError naming ``name``."""
    try:
        M = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a {'x'.join(map(str, shape))} array of numbers") from None
    if M.shape != shape or not np.all(np.isfinite(M)):
        raise ValueError(f"{name} must be a finite {'x'.join(map(str, shape))} array, got shape {M.shape}")
    return M


def check_tag_size(tag_size: float) -> None:
    try:
        ok = math.isfinite(float(tag_size)) and float(tag_size) > 0.0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"tag_size must be a positive finite length in metres, got {tag_size!r}")


# ------------------------------------------------------------------------------------------ rotations
def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi), rad."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def rpy_to_matrix(rpy: Vector) -> np.ndarray:
    """Rotation matrix (3x3, frame -> world) of roll, pitch, yaw in radians (extrinsic x-y-z, the
    convention of PyBullet's ``getQuaternionFromEuler``)."""
    r, pch, y = _vector("rpy", rpy, 3)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(pch), math.sin(pch), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (radians) of a rotation matrix, inverse of :func:`rpy_to_matrix`.

    Ranges: roll and yaw in [-pi, pi], pitch in [-pi/2, pi/2]. At pitch = +-pi/2 (gimbal lock) roll and
    yaw are not separable: roll is returned as 0 and yaw carries the whole rotation about z.
    """
    M = finite_array("R", R, (3, 3))
    sp = -M[2, 0]
    if abs(sp) >= 1.0 - 1e-12:
        # Only yaw - roll (pitch +pi/2) or yaw + roll (pitch -pi/2) is defined; put it all in yaw.
        pitch = math.copysign(math.pi / 2.0, sp)
        yaw = math.atan2(-M[0, 1], M[1, 1])
        return np.array([0.0, pitch, yaw])
    return np.array(
        [math.atan2(M[2, 1], M[2, 2]), math.asin(max(-1.0, min(1.0, sp))), math.atan2(M[1, 0], M[0, 0])]
    )


def quaternion_to_matrix(q: Vector) -> np.ndarray:
    """Rotation matrix (3x3) of a quaternion ``(x, y, z, w)`` (normalised first; it must be non-zero)."""
    v = _vector("quaternion", q, 4)
    n = float(np.linalg.norm(v))
    if not n > 1e-12:
        raise ValueError("quaternion must be non-zero")
    x, y, z, w = v / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (radians, in [0, pi]) of the rotation taking ``R_a`` to ``R_b`` (both 3x3)."""
    a, b = finite_array("R_a", R_a, (3, 3)), finite_array("R_b", R_b, (3, 3))
    # The arctan2 form keeps full precision near 0 and pi, where arccos of the trace does not.
    D = a.T @ b
    sin_part = 0.5 * np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
    return float(math.atan2(sin_part, 0.5 * (np.trace(D) - 1.0)))


# ----------------------------------------------------------------------------------------- transforms
def pose(R: np.ndarray, t: Vector) -> np.ndarray:
    """4x4 homogeneous transform ``T_a_b`` from the rotation ``R`` (3x3, b -> a) and translation ``t``
    (origin of b in a, metres)."""
    T = np.eye(4)
    T[:3, :3] = finite_array("R", R, (3, 3))
    T[:3, 3] = _vector("t", t, 3)
    return T


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform (``T_b_a`` from ``T_a_b``), using ``R^T`` rather than a general
    matrix inverse so that the result stays exactly rigid."""
    M = finite_array("T", T, (4, 4))
    inv = np.eye(4)
    inv[:3, :3] = M[:3, :3].T
    inv[:3, 3] = -M[:3, :3].T @ M[:3, 3]
    return inv


# ---------------------------------------------------------------------------------------------- tags
def tag_corners_local(tag_size: float) -> np.ndarray:
    """Corners of the black square in the tag frame, metres, shape (4, 3).

    Tag frame: origin at the centre, x right and y up for a viewer facing the printed side, z towards that
    viewer. Order: bottom-left, bottom-right, top-right, top-left as seen facing the printed side, i.e.
    ``(-s/2, -s/2), (s/2, -s/2), (s/2, s/2), (-s/2, s/2)``, which is the order pupil-apriltags reports for
    an upright tag (and the order of :class:`marl_land.perception.apriltag.TagDetection` corners).
    """
    check_tag_size(tag_size)
    h = tag_size / 2.0
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


def tag_corners_world(tag_size: float, position: Vector, quaternion: Vector) -> np.ndarray:
    """Corners of the black square in the world frame (ENU, metres), shape (4, 3), in the order of
    :func:`tag_corners_local`.

    Args:
        tag_size: Black-square edge, metres.
        position: Tag centre in the world, metres.
        quaternion: World-from-tag rotation, (x, y, z, w).
    """
    pos = _vector("position", position, 3)
    rotation = quaternion_to_matrix(quaternion)
    return tag_corners_local(tag_size) @ rotation.T + pos


def _corners_rpy(tag_size: float, position: Vector, rpy: Vector) -> np.ndarray:
    return tag_corners_local(tag_size) @ rpy_to_matrix(rpy).T + _vector("position", position, 3)


def tag_map(world_spec: WorldSpec, ids: Iterable[int] | None = None) -> dict[int, np.ndarray]:
    """World coordinates of the corners of the tags stuck on the boards (``world_spec.tags``).

    Args:
        world_spec: The world.
        ids: Tag ids to include (e.g. ``range(6)`` for the paper lab's board); ``None``: every board tag.
            The pad tag is not a board tag: see :func:`pad_tag_corners`.

    Returns:
        ``{id: (4, 3) array}``: corners in world metres, in the order of :func:`tag_corners_local`,
        sorted by id.

    Raises:
        ValueError: an id in ``ids`` is not a board tag of this world.
    """
    by_id = {t.id: t for t in world_spec.tags}
    wanted = sorted(by_id) if ids is None else sorted({int(i) for i in ids})
    missing = [i for i in wanted if i not in by_id]
    if missing:
        raise ValueError(
            f"ids {missing} are not board tags of world {world_spec.name!r} (it has {sorted(by_id)})"
        )
    return {i: _corners_rpy(by_id[i].size, by_id[i].position, by_id[i].rpy) for i in wanted}


def pad_tag_corners(world_spec: WorldSpec, drone: str | None = None) -> np.ndarray:
    """World corners (4, 3), metres, of the tag on the pad of ``drone`` (None: the highest-priority
    drone's, Level I's).

    The tag lies face up on the pad's top face (``pad.position`` z + ``pad.thickness`` +
    :data:`PAD_TAG_LIFT`), centred on the pad and yawed by ``pad.yaw``, as ``sim.world`` builds it.

    Raises:
        ValueError: the drone lands in a zone (no tag).
    """
    drone = drone or world_spec.names[0]
    pad = world_spec.site(drone)
    if pad.kind != "pad":
        raise ValueError(f"{drone} lands in a zone: it has no pad tag")
    x, y, z = pad.position
    return _corners_rpy(pad.tag_size, (x, y, z + pad.thickness + PAD_TAG_LIFT), (0.0, 0.0, pad.yaw))


# -------------------------------------------------------------------------------------------- cameras
def camera_mount(spec: CameraSpec) -> np.ndarray:
    """``T_body_camera`` (4x4) of a camera spec: the OpenCV optical frame in the body frame (FLU, metres).

    ``spec.mount.rpy`` rotates the camera away from looking along body +x (see
    :class:`marl_land.config.MountSpec`).
    """
    return pose(rpy_to_matrix(spec.mount.rpy) @ MOUNT_TO_OPTICAL, spec.mount.position)


def _fov_K(width: int, height: int, fov_deg: float, axis: str) -> np.ndarray:
    # Same formula as sim.camera.Intrinsics.from_fov: image extent between outer pixel edges, principal
    # point at the image centre in the OpenCV pixel convention.
    extents = {"diagonal": math.hypot(width, height), "horizontal": float(width), "vertical": float(height)}
    if axis not in extents:
        raise ValueError(f"fov_axis must be one of {sorted(extents)}, got {axis!r}")
    f = 0.5 * extents[axis] / math.tan(math.radians(fov_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def nominal_K(spec: CameraSpec) -> tuple[np.ndarray, tuple[int, int]]:
    """Ideal pinhole camera matrix (3x3, pixels) at the NOMINAL sensor resolution, and (width, height).

    Equal to ``sim.world.camera_intrinsics(spec).K``.
    """
    w, h = spec.resolution
    return _fov_K(w, h, spec.fov_deg, spec.fov_axis), (int(w), int(h))


def pinhole(
    K: np.ndarray, T_world_camera: np.ndarray, points_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``K [R | t]``: the one pinhole projection of the project (no input checks: callers check theirs).

    Args:
        K: 3x3 camera matrix, px.
        T_world_camera: 4x4 pose of the OpenCV optical frame (x right, y down, z forward) in the world, m.
        points_world: (N, 3) world points, m.

    Returns:
        ``(uv (N, 2) px, depth (N,) m)``: pixel coordinates (OpenCV convention) and the camera-frame z of
        each point; ``uv`` is meaningless where ``depth <= 0`` (behind the camera), which callers mask.
    """
    R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
    pc = (np.asarray(points_world, dtype=np.float64) - t) @ R  # world -> camera: R^T (p - t), row-wise
    uvw = pc @ np.asarray(K, dtype=np.float64).T
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = uvw[:, :2] / uvw[:, 2:3]
    return uv, pc[:, 2]


def image_box(
    points_world: np.ndarray,
    K: np.ndarray,
    image_size: tuple[int, int],
    T_world_camera: np.ndarray,
    min_px: float = 4.0,
) -> tuple[float, float, float, float] | None:
    """The box ``[x, y, w, h]`` (centre form, px, clipped to the image's pixel edges) of world points
    (N, 3, m) seen by a camera at ``T_world_camera`` with ``K``; None when a point is behind the camera or
    the clipped box is under ``min_px`` wide or high."""
    uv, depth = pinhole(K, T_world_camera, points_world)
    if (depth <= 0.0).any():
        return None
    width, height = image_size
    u0, v0 = np.clip(uv.min(0), -0.5, (width - 0.5, height - 0.5))
    u1, v1 = np.clip(uv.max(0), -0.5, (width - 0.5, height - 0.5))
    if u1 - u0 < min_px or v1 - v0 < min_px:
        return None
    return (float(u0 + u1) / 2, float(v0 + v1) / 2, float(u1 - u0), float(v1 - v0))


def scale_K(K: np.ndarray, size: tuple[int, int], new_size: tuple[int, int]) -> np.ndarray:
    """The camera matrix of the same camera imaged at ``new_size`` instead of ``size`` (width, height; same
    field of view). Pixel edges scale, pixel centres do not: ``c' = (c + 0.5) s - 0.5``."""
    sx, sy = new_size[0] / size[0], new_size[1] / size[1]
    return np.array(
        [
            [K[0, 0] * sx, 0.0, (K[0, 2] + 0.5) * sx - 0.5],
            [0.0, K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5],
            [0.0, 0.0, 1.0],
        ],
        dtype=np.float64,
    )


def render_K(spec: CameraSpec) -> tuple[np.ndarray, tuple[int, int]]:
    """Camera matrix (3x3, pixels) of the images the simulator actually RENDERS, and (width, height).

    The nominal camera rescaled to ``spec.render_resolution`` (pixel edges scale, pixel centres do not:
    ``c' = (c + 0.5) s - 0.5``), equal to ``Camera.render_intrinsics.K`` of the world's camera. This is
    the ground-truth K; a real drone uses a calibrated one.
    """
    K, (w, h) = nominal_K(spec)
    if spec.render_resolution is None:
        return K, (w, h)
    rw, rh = spec.render_resolution
    return scale_K(K, (w, h), (rw, rh)), (int(rw), int(rh))


def tag_edges_in_view(
    corners: Mapping[int, np.ndarray],
    K: np.ndarray,
    image_size: tuple[int, int],
    T_world_camera: np.ndarray,
    margin_px: float = 1.0,
) -> dict[int, float]:
    """The shortest image edge of each tag wholly in view of a pinhole camera (no distortion, no occlusion).

    What a tag detector can at best find in the frame: a tag counts when its four corners lie in front of
    the camera and at least ``margin_px`` inside the image; its size is its shortest projected edge, px
    (small or grazing tags fail to decode; callers threshold it).

    Args:
        corners: ``{id: (4, 3) world corners}`` (e.g. :func:`tag_map`), m.
        K: 3x3 camera matrix of the image, px.
        image_size: ``(width, height)``, px.
        T_world_camera: 4x4 pose of the OpenCV optical frame (x right, y down, z forward) in the world.
        margin_px: how far inside the image border every corner must be, px.

    Returns:
        ``{id: shortest edge px}`` of the tags wholly in view (the others are absent).
    """
    width, height = image_size
    if not corners:
        return {}
    ids = list(corners)
    # All tags in one projection (the emulated training env asks for every new frame).
    uv, depth = pinhole(K, T_world_camera, np.concatenate([corners[i] for i in ids]))
    uv, depth = uv.reshape(len(ids), 4, 2), depth.reshape(len(ids), 4)
    with np.errstate(invalid="ignore"):  # uv is NaN or inf at depth 0; such tags are out anyway
        inside = (
            (depth > 1e-6).all(axis=1)
            & (uv >= margin_px - 0.5).all(axis=(1, 2))
            & (uv[..., 0] <= width - 0.5 - margin_px).all(axis=1)
            & (uv[..., 1] <= height - 0.5 - margin_px).all(axis=1)
        )
        edges = np.linalg.norm(uv - np.roll(uv, 1, axis=1), axis=2).min(axis=1)
    return {int(ids[k]): float(edges[k]) for k in np.flatnonzero(inside)}
