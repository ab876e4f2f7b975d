"""Tag images, corner order, the detector's pixel convention and textured tag bodies."""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
import pytest
from pupil_apriltags import Detector

from marl_land.sim import tags


@pytest.fixture(scope="module")
def detector() -> Detector:
    return Detector(families="tag36h11", quad_decimate=1.0)


@pytest.fixture()
def client():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(physicsClientId=c)


def black_square_corners_px(pixels_per_cell: int, quiet_zone_cells: int) -> np.ndarray:
    """Image corners (OpenCV pixel convention) of the black square of an upright tag_image: BL, BR, TR, TL."""
    lo = quiet_zone_cells * pixels_per_cell - 0.5  # outer edge of the first black pixel
    hi = lo + 8 * pixels_per_cell
    return np.array([[lo, hi], [hi, hi], [hi, lo], [lo, lo]])


@pytest.mark.parametrize("tag_id", [0, 1, 6, 123, 586])
@pytest.mark.parametrize(("pixels_per_cell", "quiet_zone_cells"), [(16, 1), (10, 2)])
def test_tag_image_decodes_upright_in_documented_corner_order(
    detector: Detector, tag_id: int, pixels_per_cell: int, quiet_zone_cells: int
) -> None:
    img = tags.tag_image(tag_id, pixels_per_cell=pixels_per_cell, quiet_zone_cells=quiet_zone_cells)
    side = (8 + 2 * quiet_zone_cells) * pixels_per_cell
    assert img.dtype == np.uint8 and img.shape == (side, side)
    assert set(np.unique(img)) == {0, 255}
    # The quiet zone is white and the 1-cell border black.
    q = quiet_zone_cells * pixels_per_cell
    assert np.all(img[:q] == 255) and np.all(img[:, -q:] == 255)
    assert np.all(img[q : q + pixels_per_cell, q:-q] == 0)

    dets = detector.detect(img)
    assert [(d.tag_id, d.hamming) for d in dets] == [(tag_id, 0)]
    corners = tags.apriltag_to_opencv_pixels(dets[0].corners)
    # Corner 0 at the image's bottom-left, then bottom-right, top-right, top-left: a marker image in any
    # other orientation (e.g. OpenCV's raw one) puts corner 0 elsewhere and fails here.
    np.testing.assert_allclose(corners, black_square_corners_px(pixels_per_cell, quiet_zone_cells), atol=0.5)


def test_raw_opencv_marker_is_rotated_180_from_apriltag_canonical(detector: Detector) -> None:
    # Why tag_image rotates: OpenCV's generateImageMarker draws tag36h11 upside down relative to the
    # AprilTag library, whose decoder then reports corner 0 at the top-right. If a future OpenCV changes
    # this, the test above fails and this one tells why.
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    raw = cv2.copyMakeBorder(
        cv2.aruco.generateImageMarker(dictionary, 6, 128), 16, 16, 16, 16, cv2.BORDER_CONSTANT, value=255
    )
    np.testing.assert_array_equal(np.rot90(raw, 2), tags.tag_image(6))
    (det,) = detector.detect(raw)
    corners = tags.apriltag_to_opencv_pixels(det.corners)
    np.testing.assert_allclose(corners, np.roll(black_square_corners_px(16, 1), 2, axis=0), atol=0.5)


def test_detector_reports_pixel_centres_at_half_integers(detector: Detector) -> None:
    """Warp a tag to known sub-pixel corners (anti-aliased by 8x supersampling) and detect it."""
    ppc, s = 32, 8
    img = tags.tag_image(3, pixels_per_cell=ppc)
    src = black_square_corners_px(ppc, 1).astype(np.float32)
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(6):
        truth = np.array([[90, 300], [300, 300], [300, 90], [90, 90]]) + rng.uniform(-25, 25, (4, 2))
        # A point u (OpenCV convention) of the final image is (u + 0.5) * s - 0.5 in the supersampled one.
        H = cv2.getPerspectiveTransform(src, ((truth + 0.5) * s - 0.5).astype(np.float32))
        big = cv2.warpPerspective(img, H, (400 * s, 400 * s), flags=cv2.INTER_LINEAR, borderValue=255)
        small = cv2.resize(big, (400, 400), interpolation=cv2.INTER_AREA)
        (det,) = detector.detect(small)
        errors.append(det.corners - truth)
    np.testing.assert_allclose(np.mean(errors, axis=(0, 1)), [tags.APRILTAG_PIXEL_OFFSET] * 2, atol=0.08)
    # After conversion the detector is accurate to well under a pixel on clean images.
    assert np.abs(np.array(errors) - tags.APRILTAG_PIXEL_OFFSET).max() < 0.3


def test_tag_corners_local_order_and_size() -> None:
    s = 0.3
    c = tags.tag_corners_local(s)
    np.testing.assert_allclose(c, [[-0.15, -0.15, 0], [0.15, -0.15, 0], [0.15, 0.15, 0], [-0.15, 0.15, 0]])
    # Counter-clockwise seen from +z (the viewer): positive signed area.
    x, y = c[:, 0], c[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(s * s)


def test_tag_corners_world_vertical_and_flat() -> None:
    s = 0.2
    # Upright on a wall facing -y (rpy = [pi/2, 0, 0], as in the world files): x stays right, y goes up.
    q = p.getQuaternionFromEuler([np.pi / 2, 0.0, 0.0])
    c = tags.tag_corners_world(s, [1.0, 4.0, 2.0], q)
    np.testing.assert_allclose(
        c, [[0.9, 4.0, 1.9], [1.1, 4.0, 1.9], [1.1, 4.0, 2.1], [0.9, 4.0, 2.1]], atol=1e-12
    )
    # Flat on the floor, yawed 90 deg: tag x -> world y, tag y -> world -x.
    q = p.getQuaternionFromEuler([0.0, 0.0, np.pi / 2])
    c = tags.tag_corners_world(s, [0.0, 0.0, 0.01], q)
    np.testing.assert_allclose(
        c, [[0.1, -0.1, 0.01], [0.1, 0.1, 0.01], [-0.1, 0.1, 0.01], [-0.1, -0.1, 0.01]], atol=1e-12
    )


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: tags.tag_image(-1), "tag_id"),
        (lambda: tags.tag_image(587), "tag_id"),
        (lambda: tags.tag_image(2.0), "tag_id"),  # type: ignore[arg-type]
        (lambda: tags.tag_image(True), "tag_id"),  # type: ignore[arg-type]
        (lambda: tags.tag_image(0, family="tag16h5"), "family"),
        (lambda: tags.tag_image(0, pixels_per_cell=0), "pixels_per_cell"),
        (lambda: tags.tag_image(0, quiet_zone_cells=-1), "quiet_zone_cells"),
        (lambda: tags.tag_corners_local(0.0), "tag_size"),
        (lambda: tags.tag_corners_local(float("nan")), "tag_size"),
        (lambda: tags.tag_corners_world(0.1, [0, 0], [0, 0, 0, 1]), "position"),
        (lambda: tags.tag_corners_world(0.1, [0, 0, 0], [0, 0, 1]), "quaternion"),
        (lambda: tags.tag_png(600), "tag_id"),
    ],
)
def test_bad_input_names_the_field(call, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        call()


def test_create_tag_body_bad_input_names_the_field(client: int) -> None:
    q = [0.0, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="tag_id"):
        tags.create_tag_body(client, 999, 0.2, [0, 0, 0], q)
    with pytest.raises(ValueError, match="tag_size"):
        tags.create_tag_body(client, 1, -0.2, [0, 0, 0], q)
    with pytest.raises(ValueError, match="quaternion"):
        tags.create_tag_body(client, 1, 0.2, [0, 0, 0], [0, 0, 1])
    assert p.getNumBodies(physicsClientId=client) == 0


def test_cached_files_are_complete_and_consistent() -> None:
    obj = tags.tag_mesh(42, quiet_zone_cells=2)
    png = tags.tag_png(42, quiet_zone_cells=2)
    assert obj.parent == png.parent
    assert Path(tempfile.gettempdir()) in obj.parents
    written = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    np.testing.assert_array_equal(written, tags.tag_image(42, quiet_zone_cells=2))
    lines = obj.read_text().splitlines()
    assert sum(ln.startswith("v ") for ln in lines) == 4
    assert sum(ln.startswith("vt ") for ln in lines) == 4
    assert sum(ln.startswith("f ") for ln in lines) == 2
    mtl = obj.parent / next(ln.split()[1] for ln in lines if ln.startswith("mtllib"))
    assert f"map_Kd {png.name}" in mtl.read_text()
    # A second call reuses the files.
    assert tags.tag_mesh(42, quiet_zone_cells=2) == obj


def test_create_tag_body_is_a_massless_visual_quad(client: int) -> None:
    size, quiet = 0.24, 1
    body = tags.create_tag_body(client, 5, size, [0.5, 1.0, 0.2], p.getQuaternionFromEuler([0.1, 0.2, 0.3]))
    other = tags.create_tag_body(client, 5, size, [0.0, 0.0, 0.001], [0, 0, 0, 1], quiet_zone_cells=quiet)
    assert body >= 0 and other > body
    assert p.getDynamicsInfo(body, -1, physicsClientId=client)[0] == 0.0
    assert p.getCollisionShapeData(body, -1, physicsClientId=client) == ()
    (shape,) = p.getVisualShapeData(body, physicsClientId=client)
    assert shape[2] == p.GEOM_MESH
    side = size * (8 + 2 * quiet) / 8
    np.testing.assert_allclose(shape[3], [side, side, 1.0])
    pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=client)
    np.testing.assert_allclose(pos, [0.5, 1.0, 0.2])
    expected = p.getQuaternionFromEuler([0.1, 0.2, 0.3])
    np.testing.assert_allclose(abs(np.dot(quat, expected)), 1.0, atol=1e-9)
