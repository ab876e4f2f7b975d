"""TagDetector: corner order and pixel convention of both backends, on synthetic and rendered images."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pupil_apriltags
import pybullet as p
import pytest

from marl_land.geometry import tag_map
from marl_land.perception import apriltag
from marl_land.perception.apriltag import TagDetection, TagDetector
from marl_land.sim import tags
from marl_land.sim.camera import project_points
from marl_land.sim.world import World

# (backend, OpenCV refinement): every corner path the module has.
CONFIGS = [("pupil", "apriltag"), ("opencv", "apriltag"), ("opencv", "subpix")]
IDS = [f"{b}-{r}" if b == "opencv" else b for b, r in CONFIGS]


@pytest.fixture(scope="module", params=CONFIGS, ids=IDS)
def detector(request) -> TagDetector:
    backend, refinement = request.param
    return TagDetector(backend, opencv_refinement=refinement)


def black_square_px(ppc: int, quiet: int) -> np.ndarray:
    """Black-square corners of an upright tags.tag_image, OpenCV pixels, documented order (BL, BR, TR, TL)."""
    lo = quiet * ppc - 0.5
    hi = lo + 8 * ppc
    return np.array([[lo, hi], [hi, hi], [hi, lo], [lo, lo]])


def warped_tag(tag_id: int, truth: np.ndarray, size: int = 400, ss: int = 8) -> np.ndarray:
    """A tag whose black-square corners (documented order) land at ``truth`` (OpenCV pixels), rendered
    anti-aliased by ``ss`` x supersampling."""
    ppc = 32
    src = black_square_px(ppc, 1).astype(np.float32)
    # A point u of the final image is (u + 0.5) * ss - 0.5 in the supersampled one.
    H = cv2.getPerspectiveTransform(src, ((truth + 0.5) * ss - 0.5).astype(np.float32))
    big = cv2.warpPerspective(
        tags.tag_image(tag_id, pixels_per_cell=ppc), H, (size * ss, size * ss), borderValue=255
    )
    return cv2.resize(big, (size, size), interpolation=cv2.INTER_AREA)


# ----------------------------------------------------------------------------------- synthetic images
def test_corner_order_and_pixel_convention_on_synthetic_tags(detector: TagDetector) -> None:
    rng = np.random.default_rng(1)
    upright = np.array([[90.0, 300.0], [300.0, 300.0], [300.0, 90.0], [90.0, 90.0]])
    errors = []
    for k in range(8):
        # np.roll turns the tag by k * 90 deg in the image: corner 0 (the tag's bottom-left) moves with it.
        truth = np.roll(upright, k % 4, axis=0) + rng.uniform(-25, 25, (4, 2))
        (det,) = detector.detect(warped_tag(7, truth))
        assert det.id == 7 and det.hamming == 0
        errors.append(det.corners - truth)
        # The centre is where the diagonals cross.
        H = cv2.getPerspectiveTransform(
            tags.tag_corners_local(2.0)[:, :2].astype(np.float32), truth.astype(np.float32)
        )
        c = H @ [0.0, 0.0, 1.0]
        np.testing.assert_allclose(det.center, c[:2] / c[2], atol=0.3)
    errors = np.array(errors)
    # Corner order: any permutation would put corners ~200 px off. Pixel convention: no mean offset.
    assert np.abs(errors).max() < 0.4
    np.testing.assert_allclose(errors.mean(axis=(0, 1)), [0.0, 0.0], atol=0.1)


@pytest.mark.parametrize("backend", ["pupil", "opencv"])
def test_upright_tag_image_gives_documented_order(backend: str) -> None:
    img = tags.tag_image(5, pixels_per_cell=10, quiet_zone_cells=3)
    (det,) = TagDetector(backend).detect(img)
    np.testing.assert_allclose(det.corners, black_square_px(10, 3), atol=0.5)


def test_raw_opencv_corner_order_is_tag_br_bl_tl_tr() -> None:
    # What OPENCV_CORNER_ORDER undoes. OpenCV 5 reworked AprilTag corner handling (opencv/opencv#28823);
    # if a release changes the order again this fails first, naming the cause.
    img = tags.tag_image(5, pixels_per_cell=10, quiet_zone_cells=3)
    aruco = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), cv2.aruco.DetectorParameters()
    )
    corners, ids, _ = aruco.detectMarkers(img)
    assert ids.ravel().tolist() == [5]
    raw = corners[0].reshape(4, 2)
    bl, br, tr, tl = black_square_px(10, 3)
    np.testing.assert_allclose(
        raw, [br, bl, tl, tr], atol=1.0, err_msg=f"OpenCV {cv2.__version__} corner order changed"
    )
    np.testing.assert_allclose(raw[list(apriltag.OPENCV_CORNER_ORDER)], [bl, br, tr, tl], atol=1.0)


@pytest.mark.parametrize("backend", ["pupil", "opencv"])
def test_hamming_counts_flipped_bits(backend: str) -> None:
    ppc, quiet = 16, 1
    img = tags.tag_image(3, pixels_per_cell=ppc, quiet_zone_cells=quiet)
    for n_flips, (row, col) in enumerate([(4, 4), (6, 3)], start=1):
        # Data cells are 2..7 of the 10-cell image (quiet zone, black border, 6 x 6 bits).
        cell = img[row * ppc : (row + 1) * ppc, col * ppc : (col + 1) * ppc]
        cell[...] = 255 - cell
        (det,) = TagDetector(backend).detect(img)
        assert (det.id, det.hamming) == (3, n_flips)
    assert TagDetector(backend, max_hamming=1).detect(img) == []


def test_two_tags_sorted_by_id_and_filtered() -> None:
    img = np.hstack([tags.tag_image(9), tags.tag_image(2)])
    for backend in ("pupil", "opencv"):
        assert [d.id for d in TagDetector(backend).detect(img)] == [2, 9]
        assert [d.id for d in TagDetector(backend, ids=[9, 40]).detect(img)] == [9]


def test_tag_cut_by_the_image_edge_is_dropped() -> None:
    # The black square's left edge 3 px outside the image: OpenCV still decodes the tag, but snaps its
    # left corners to the wrong place, ~8 px inside the image.
    truth = np.array([[-3.0, 250.0], [200.0, 250.0], [200.0, 40.0], [-3.0, 40.0]])
    img = warped_tag(11, truth, size=300)
    (cut,) = TagDetector("opencv", margin_cells=None).detect(img)
    assert cut.id == 11 and np.abs(cut.corners - truth).max() > 5.0
    assert TagDetector("opencv").detect(img) == []


# ------------------------------------------------------------------------------------- rendered views
def _place(world: World, position, rpy) -> None:
    quad = world.drones["level_2"]
    p.resetBasePositionAndOrientation(
        quad.body_id, position, p.getQuaternionFromEuler(rpy), physicsClientId=world.client
    )
    quad.read_state()


def _view(r: float, bearing_deg: float, z: float, yaw_off_deg: float, roll_deg: float, pitch_deg: float):
    """Body pose at horizontal range r from the board centre (0, 4.5), bearing from its normal (-y)."""
    b = math.radians(bearing_deg)
    x, y = r * math.sin(b), 4.5 - r * math.cos(b)
    yaw = math.atan2(4.5 - y, -x) + math.radians(yaw_off_deg)
    return (x, y, z), (math.radians(roll_deg), math.radians(pitch_deg), yaw)


VIEWS = {
    "4.5m": ((0.5, 0.0, 1.0), (0.0, 0.0, math.pi / 2)),  # facing the board squarely, the pad in view too
    "1.5m": _view(1.5, 10, 1.0, 3, 2, -2),
    "2.5m": _view(2.5, -25, 0.9, 5, 3, 3),
    "3.5m": _view(3.5, 30, 1.3, -5, 2, -3),
}
# 1 m off the board: tags 0 and 3 out of view, tag 1 cut by the image's top edge.
CLIPPED = _view(1.0, -30, 1.0, 0, 0, 0)


@pytest.fixture(scope="module")
def rendered() -> dict[str, tuple[np.ndarray, dict[int, np.ndarray]]]:
    """name -> (RGB image, {id: K [R|t] projections of the board tags' corners})."""
    out = {}
    with World("paper_lab") as world:
        cam = world.cameras["level_2"]
        board = tag_map(world.spec)
        for name, (position, rpy) in VIEWS.items():
            _place(world, position, rpy)
            T_world_camera = cam.T_world_camera(world.T_world_body("level_2"))
            expected = {
                i: project_points(cam.render_intrinsics.K, T_world_camera, c) for i, c in board.items()
            }
            out[name] = (world.render_camera("level_2"), expected)
    return out


@pytest.fixture(scope="module")
def clipped() -> tuple[np.ndarray, dict[int, np.ndarray]]:
    with World("paper_lab") as world:
        cam = world.cameras["level_2"]
        _place(world, *CLIPPED)
        T_world_camera = cam.T_world_camera(world.T_world_body("level_2"))
        board = tag_map(world.spec)
        expected = {i: project_points(cam.render_intrinsics.K, T_world_camera, c) for i, c in board.items()}
        return world.render_camera("level_2"), expected


def test_rendered_tag_cut_by_the_image_edge_is_dropped(clipped) -> None:
    image, expected = clipped
    assert expected[1][:, 1].min() < -10.0  # tag 1's top corners are above the image
    every = {d.id: d for d in TagDetector("pupil", margin_cells=None).detect(image)}
    assert 1 in every and np.abs(every[1].corners - expected[1]).max() > 2.0  # a guessed corner
    for backend in ("pupil", "opencv"):
        found = TagDetector(backend).detect(image)
        assert [d.id for d in found] == [2, 4, 5]
        for d in found:
            np.testing.assert_allclose(d.corners, expected[d.id], atol=1.0)


@pytest.mark.parametrize("view", list(VIEWS))
def test_rendered_views_both_backends_agree_with_k_rt(rendered, view: str) -> None:
    image, expected = rendered[view]
    assert image.shape == (360, 480, 3)
    # The board's tags (the pad's tag 6 may be in view too, lower down).
    pupil = [d for d in TagDetector("pupil").detect(image) if d.id in expected]
    opencv = [d for d in TagDetector("opencv").detect(image) if d.id in expected]
    assert [d.id for d in pupil] == [d.id for d in opencv] == [0, 1, 2, 3, 4, 5]
    for a, b in zip(pupil, opencv, strict=True):
        np.testing.assert_allclose(a.corners, b.corners, atol=1.0)  # same corners, same order
        for d in (a, b):
            np.testing.assert_allclose(d.corners, expected[d.id], atol=1.0)
            assert d.hamming == 0
        assert a.decision_margin > 20.0 and math.isnan(b.decision_margin)
        np.testing.assert_allclose(a.center, b.center, atol=1.0)


def test_rgb_grey_and_strided_images_give_the_same_detections(rendered) -> None:
    image, _ = rendered["1.5m"]
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    strided = np.zeros((grey.shape[0], 2 * grey.shape[1]), np.uint8)
    strided[:, ::2] = grey
    strided = strided[:, ::2]
    assert not strided.flags.c_contiguous
    det = TagDetector("pupil")
    ref = det.detect(grey)
    for other in (det.detect(image), det.detect(strided)):
        assert [d.id for d in other] == [d.id for d in ref]
        for a, b in zip(ref, other, strict=True):
            np.testing.assert_array_equal(a.corners, b.corners)


# ---------------------------------------------------------------------------------------- edge cases
@pytest.mark.parametrize("backend", ["pupil", "opencv"])
@pytest.mark.parametrize(
    "image",
    [np.full((360, 480), 128, np.uint8), np.full((120, 160, 3), 200, np.uint8), np.zeros((2, 2), np.uint8),
     np.zeros((1, 500), np.uint8)],
    ids=["grey", "rgb", "2x2", "1x500"],
)  # fmt: skip
def test_no_tag_gives_empty_list(backend: str, image: np.ndarray) -> None:
    # Tiny images never reach pupil-apriltags, which segfaults on a decimated height under 3 px.
    assert TagDetector(backend, quad_decimate=2.0).detect(image) == []


@pytest.mark.parametrize(
    ("image", "message"),
    [
        ([[0, 1], [2, 3]], "numpy array"),
        (np.zeros((50, 50), np.float32), "uint8"),
        (np.zeros((50, 50), np.int16), "uint8"),
        (np.zeros(50, np.uint8), "shape"),
        (np.zeros((50, 50, 4), np.uint8), "shape"),
        (np.zeros((50, 50, 1), np.uint8), "shape"),
        (np.zeros((2, 50, 50, 3), np.uint8), "shape"),
        (np.zeros((0, 50), np.uint8), "empty"),
        (np.zeros((50, 0, 3), np.uint8), "empty"),
    ],
)
def test_bad_images_raise_value_error(image, message: str) -> None:
    for backend in ("pupil", "opencv"):
        with pytest.raises(ValueError, match=message):
            TagDetector(backend).detect(image)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"backend": "zbar"}, "backend"),
        ({"family": "tag16h5"}, "family"),
        ({"quad_decimate": 0.0}, "quad_decimate"),
        ({"quad_sigma": -1.0}, "quad_sigma"),
        ({"nthreads": 0}, "nthreads"),
        ({"max_hamming": -1}, "max_hamming"),
        ({"ids": [1, -2]}, "ids"),
        ({"margin_cells": -1.0}, "margin_cells"),
        ({"opencv_refinement": "contour"}, "opencv_refinement"),
    ],
)
def test_bad_detector_arguments(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        TagDetector(**kwargs)


def test_tag_detection_is_immutable_and_validated() -> None:
    d = TagDetection(1, np.zeros((4, 2)), np.zeros(2), 0, 50.0)
    with pytest.raises(ValueError):
        d.corners[0, 0] = 1.0
    with pytest.raises(AttributeError):
        d.id = 2  # type: ignore[misc]
    with pytest.raises(ValueError, match="corners"):
        TagDetection(1, np.zeros((3, 2)), np.zeros(2), 0, 1.0)
    with pytest.raises(ValueError, match="center"):
        TagDetection(1, np.zeros((4, 2)), np.array([0.0, np.nan]), 0, 1.0)


def test_pupil_binding_workarounds_are_in_place() -> None:
    det = TagDetector("pupil", decode_sharpening=0.25)
    # The binding would have stored int(0.25) == 0.
    assert det._pupil.tag_detector_ptr.contents.decode_sharpening == 0.25
    # Detectors free their families before the detector otherwise (use after free, heap corruption).
    assert pupil_apriltags.Detector.__del__ is apriltag._pupil_del_families_last
    for _ in range(3):
        TagDetector("pupil").detect(tags.tag_image(1))
