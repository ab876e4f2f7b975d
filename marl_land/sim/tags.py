"""AprilTag images, tag geometry and textured tag quads for PyBullet.

Size convention (the AprilTag one, used everywhere in marl_land)
-----------------------------------------------------------------
``tag_size`` is the edge length, in metres, of the tag's BLACK square, i.e. the distance between the
outer black/white transitions. For tag36h11 that square is 8 cells wide: a 1-cell black border around
6x6 data bits, so one cell is ``tag_size / 8``. Around it the printed image carries a white quiet zone of
``quiet_zone_cells`` cells (default 1), so the textured quad is ``tag_size * (8 + 2q) / 8`` wide.

Tag frame
---------
Origin at the tag centre; x to the right and y up as seen by a viewer facing the printed side; z out of
the printed side, towards that viewer. Corners are ordered as pupil-apriltags reports them for an upright
tag (verified by tests/sim/test_tags.py): bottom-left, bottom-right, top-right, top-left, i.e.
``(-s/2, -s/2), (s/2, -s/2), (s/2, s/2), (-s/2, s/2)``, counter-clockwise as seen by the viewer.

(pupil-apriltags' own ``estimate_tag_pose`` uses another frame, x right, y down, z into the tag; this
module does not use it.)

Pixel convention of the detector
--------------------------------
pupil-apriltags reports pixel coordinates whose origin is the top-left CORNER of the image (pixel centres
at ``i + 0.5``), whereas marl_land uses OpenCV's (pixel (0, 0) is the centre of the top-left pixel).
Subtract :data:`APRILTAG_PIXEL_OFFSET` from detected corners/centres before comparing them with
:func:`marl_land.sim.camera.project_points` or feeding them to ``cv2.solvePnP``.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

# Tag geometry lives in the neutral marl_land.geometry (perception needs it without PyBullet); re-exported
# here so that this module's API is unchanged.
from marl_land.geometry import check_tag_size, tag_corners_local, tag_corners_world

__all__ = [
    "APRILTAG_PIXEL_OFFSET",
    "FAMILIES",
    "apriltag_to_opencv_pixels",
    "create_tag_body",
    "tag_cache_dir",
    "tag_corners_local",
    "tag_corners_world",
    "tag_image",
    "tag_mesh",
    "tag_png",
]

#: pupil-apriltags pixel coordinates minus OpenCV pixel coordinates of the same point (measured on
#: synthetic images in tests/sim/test_tags.py).
APRILTAG_PIXEL_OFFSET: float = 0.5

# family -> (OpenCV dictionary, number of ids, cells across the black square incl. its border)
FAMILIES: dict[str, tuple[int, int, int]] = {
    "tag36h11": (cv2.aruco.DICT_APRILTAG_36h11, 587, 8),
}

# OpenCV draws AprilTag dictionaries rotated by 180 deg relative to the AprilTag library's canonical
# image (bit_x/bit_y layout of tag36h11.c): rotate back so that corners come out in the documented order.
_OPENCV_TO_APRILTAG_ROT90 = 2

# Bump when the generated files change, so that stale cache entries are never reused.
_CACHE_VERSION = 1


def _family(family: str) -> tuple[int, int, int]:
    try:
        return FAMILIES[family]
    except KeyError:
        raise ValueError(f"family must be one of {sorted(FAMILIES)}, got {family!r}") from None


def _check_tag_id(tag_id: int, family: str) -> None:
    n_ids = _family(family)[1]
    if isinstance(tag_id, bool) or not isinstance(tag_id, (int, np.integer)) or not 0 <= tag_id < n_ids:
        raise ValueError(f"tag_id must be an integer in 0..{n_ids - 1} for {family}, got {tag_id!r}")


def _check_positive_int(name: str, value: int, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _vector(name: str, value: Sequence[float], n: int) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {n} finite numbers, got {value!r}")
    return v


def tag_image(
    tag_id: int, family: str = "tag36h11", pixels_per_cell: int = 16, quiet_zone_cells: int = 1
) -> np.ndarray:
    """Upright image of one AprilTag, as it is printed.

    Args:
        tag_id: Tag id (0..586 for tag36h11).
        family: Tag family; only ``"tag36h11"``.
        pixels_per_cell: Image pixels per tag cell (tag_size / 8 for tag36h11).
        quiet_zone_cells: Width of the white margin around the black square, in cells.

    Returns:
        uint8 grayscale image (0 black, 255 white) of side ``(8 + 2 * quiet_zone_cells) * pixels_per_cell``,
        in the AprilTag library's canonical orientation: pupil-apriltags decodes it as ``tag_id`` with
        corners bottom-left, bottom-right, top-right, top-left of the image.
    """
    dictionary_id, _, cells = _family(family)
    _check_tag_id(tag_id, family)
    _check_positive_int("pixels_per_cell", pixels_per_cell, 1)
    _check_positive_int("quiet_zone_cells", quiet_zone_cells, 0)
    dictionary = cv2.aruco.getPredefinedDictionary(dictionary_id)
    marker = cv2.aruco.generateImageMarker(dictionary, int(tag_id), cells * pixels_per_cell)
    marker = np.ascontiguousarray(np.rot90(marker, _OPENCV_TO_APRILTAG_ROT90))
    pad = quiet_zone_cells * pixels_per_cell
    return cv2.copyMakeBorder(marker, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


def tag_cache_dir() -> Path:
    """Directory for generated textures and meshes: under the system temp dir, keyed by user and by a hash
    of the generator version, so that concurrent processes share files that are written atomically."""
    key = hashlib.sha1(f"{_CACHE_VERSION}|{cv2.__version__}".encode()).hexdigest()[:12]
    user = os.environ.get("USER") or (str(os.getuid()) if hasattr(os, "getuid") else "user")
    path = Path(tempfile.gettempdir()) / f"marl_land_tags_{user}" / key
    path.mkdir(parents=True, exist_ok=True)
    return path


def _write_atomic(path: Path, data: bytes) -> None:
    # Write-then-rename: a concurrent reader sees either no file or the whole file, never a partial one.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def tag_png(
    tag_id: int, family: str = "tag36h11", quiet_zone_cells: int = 1, pixels_per_cell: int = 16
) -> Path:
    """Path of the PNG of :func:`tag_image` in the cache directory (written on first use)."""
    _check_tag_id(tag_id, family)
    _check_positive_int("quiet_zone_cells", quiet_zone_cells, 0)
    _check_positive_int("pixels_per_cell", pixels_per_cell, 1)
    path = tag_cache_dir() / f"{family}_{int(tag_id):05d}_q{quiet_zone_cells}_p{pixels_per_cell}.png"
    if not path.exists():
        ok, encoded = cv2.imencode(".png", tag_image(tag_id, family, pixels_per_cell, quiet_zone_cells))
        if not ok:
            raise RuntimeError(f"cv2.imencode failed for {path.name}")
        _write_atomic(path, encoded.tobytes())
    return path


def tag_mesh(tag_id: int, family: str = "tag36h11", quiet_zone_cells: int = 1) -> Path:
    """Path of a unit textured quad OBJ showing one tag (written, with its MTL and PNG, on first use).

    The quad spans [-0.5, 0.5]^2 in the x-y plane of the tag frame (scale it by the printed side with
    ``meshScale``), front face (counter-clockwise) towards +z. Its UVs cover the whole texture the OpenGL
    way (v = 0 at the image's bottom row; both PyBullet renderers flip the image rows on load), so a
    viewer on the +z side sees the PNG upright and unmirrored. There is no back face: at the same depth
    as the front face it would z-fight with it (TinyRenderer draws the later triangle on depth ties).
    """
    return textured_quad(tag_png(tag_id, family, quiet_zone_cells), material="tag")


def textured_quad(png: Path, material: str) -> Path:
    """Write (once) the MTL and OBJ of a unit quad textured with ``png``, next to it; return the OBJ path.

    The quad spans [-0.5, 0.5]^2 in its x-y plane (scale it with ``meshScale``), front face towards +z, UVs
    covering the whole texture so that a viewer on the +z side sees the PNG upright and unmirrored.
    """
    mtl, obj = png.with_suffix(".mtl"), png.with_suffix(".obj")
    if not obj.exists():
        # The MTL first and the OBJ last: another process only ever finds an OBJ whose files exist.
        _write_atomic(mtl, f"newmtl {material}\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd {png.name}\n".encode())
        obj_text = "\n".join(
            [
                f"# marl_land {png.stem}: unit quad, front face +z, UVs cover the whole texture",
                f"mtllib {mtl.name}",
                "v -0.5 -0.5 0.0",
                "v 0.5 -0.5 0.0",
                "v 0.5 0.5 0.0",
                "v -0.5 0.5 0.0",
                "vt 0.0 0.0",
                "vt 1.0 0.0",
                "vt 1.0 1.0",
                "vt 0.0 1.0",
                "vn 0.0 0.0 1.0",
                f"usemtl {material}",
                "f 1/1/1 2/2/1 3/3/1",
                "f 1/1/1 3/3/1 4/4/1",
            ]
        )
        _write_atomic(obj, (obj_text + "\n").encode())
    return obj


def create_tag_body(
    client: int,
    tag_id: int,
    tag_size: float,
    position: Sequence[float],
    quaternion: Sequence[float],
    quiet_zone_cells: int = 1,
    family: str = "tag36h11",
) -> int:
    """Create a massless, collision-free textured quad showing one AprilTag.

    The quad includes the white quiet zone, so it is ``tag_size * (8 + 2 * quiet_zone_cells) / 8`` wide.
    Place it slightly (~1 mm) in front of the board or pad it sits on, to avoid z-fighting.

    The texture comes with the mesh (MTL ``map_Kd``) rather than through
    ``p.changeVisualShape(textureUniqueId=p.loadTexture(...))``: PyBullet's EGL renderer maps public
    texture ids to the wrong GL textures once any other texture (e.g. plane.urdf's) is loaded
    (bullet3 discussion #3419, PR #4805), while mesh textures render correctly with both renderers.
    PyBullet caches mesh textures by file name, and there is one file per (family, id, quiet zone), so
    each tag image is decoded once per process however many bodies show it. No shape ids are cached
    here, so nothing goes stale after ``p.resetSimulation`` or a reconnection that reuses a client id.

    Args:
        client: PyBullet physics client id.
        tag_id: Tag id.
        tag_size: Black-square edge, metres (see the module docstring).
        position: Tag centre in the world frame, metres.
        quaternion: World-from-tag rotation, (x, y, z, w); the printed side faces the tag's +z.
        quiet_zone_cells: White margin around the black square, in cells.
        family: Tag family.

    Returns:
        PyBullet body id.
    """
    _check_tag_id(tag_id, family)
    check_tag_size(tag_size)
    _check_positive_int("quiet_zone_cells", quiet_zone_cells, 0)
    cells = _family(family)[2]
    side = tag_size * (cells + 2 * quiet_zone_cells) / cells
    shape = p.createVisualShape(
        p.GEOM_MESH,
        fileName=str(tag_mesh(tag_id, family, quiet_zone_cells)),
        meshScale=[side, side, 1.0],
        rgbaColor=[1.0, 1.0, 1.0, 1.0],
        physicsClientId=client,
    )
    if shape < 0:
        raise RuntimeError(f"PyBullet could not create the visual shape of {family} tag {tag_id}")
    return p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=shape,
        basePosition=_vector("position", position, 3).tolist(),
        baseOrientation=_vector("quaternion", quaternion, 4).tolist(),
        physicsClientId=client,
    )


def apriltag_to_opencv_pixels(points: np.ndarray) -> np.ndarray:
    """Convert pixel coordinates reported by pupil-apriltags to marl_land's OpenCV convention."""
    return np.asarray(points, dtype=np.float64) - APRILTAG_PIXEL_OFFSET
