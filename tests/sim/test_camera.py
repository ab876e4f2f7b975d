"""Pinhole camera maths, exact PyBullet rendering (checked with AprilTag corners) and image effects."""

from __future__ import annotations

import math
import warnings

import cv2
import numpy as np
import pybullet as p
import pybullet_data
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pupil_apriltags import Detector

from marl_land.sim import camera as cam_mod
from marl_land.sim import renderer as rend_mod
from marl_land.sim import tags
from marl_land.sim.camera import (
    MOUNT_TO_OPTICAL,
    Camera,
    ImageEffects,
    Intrinsics,
    apply_image_effects,
    look_at,
    pose_matrix,
    project_points,
    projection_matrix,
    view_matrix,
)

# ------------------------------------------------------------------------------------------ helpers
FAST = settings(max_examples=60, deadline=None)

intrinsics_st = st.builds(
    Intrinsics,
    width=st.integers(16, 2000),
    height=st.integers(16, 2000),
    fx=st.floats(50.0, 3000.0),
    fy=st.floats(50.0, 3000.0),
    cx=st.floats(-50.0, 2000.0),
    cy=st.floats(-50.0, 2000.0),
)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return pose_matrix(rng.uniform(-3, 3, 3), q / np.linalg.norm(q))


def body_pose(position, rpy) -> np.ndarray:
    return pose_matrix(position, p.getQuaternionFromEuler(rpy))


def mount(position, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """T_body_camera for a camera on an x-forward body, tilted by ``rpy`` (like world.camera_mount)."""
    T = np.eye(4)
    T[:3, :3] = pose_matrix([0, 0, 0], p.getQuaternionFromEuler(rpy))[:3, :3] @ MOUNT_TO_OPTICAL
    T[:3, 3] = position
    return T


# ------------------------------------------------------------------------------------------ intrinsics
def test_from_fov_axes_and_centre() -> None:
    i = Intrinsics.from_fov(960, 720, 82.6)
    assert (i.cx, i.cy) == (479.5, 359.5)
    assert i.fx == i.fy == pytest.approx(600.0 / math.tan(math.radians(41.3)))
    assert i.fov_deg("diagonal") == pytest.approx(82.6)
    assert i.fov_deg("horizontal") == pytest.approx(70.2, abs=0.1)  # DJI Tello's other published number
    h = Intrinsics.from_fov(640, 480, 60.0, axis="horizontal")
    assert h.fov_deg("horizontal") == pytest.approx(60.0) and h.fx == pytest.approx(
        320 / math.tan(math.pi / 6)
    )
    v = Intrinsics.from_fov(640, 480, 45.0, axis="vertical")
    assert v.fov_deg("vertical") == pytest.approx(45.0)
    np.testing.assert_array_equal(i.K, [[i.fx, 0, 479.5], [0, i.fy, 359.5], [0, 0, 1]])
    assert i.K.dtype == np.float64 and i.size == (960, 720)


def test_scaled_matches_fov_at_the_other_resolution() -> None:
    # Half resolution of a centred camera is the same field of view at the smaller size.
    half = Intrinsics.from_fov(960, 720, 82.6).scaled(480, 360)
    ref = Intrinsics.from_fov(480, 360, 82.6)
    for name in ("fx", "fy", "cx", "cy"):
        assert getattr(half, name) == pytest.approx(getattr(ref, name))
    assert half.size == (480, 360)


@FAST
@given(intrinsics_st, st.integers(8, 1500), st.integers(8, 1500))
def test_scaled_round_trip_and_pixel_edges(intr: Intrinsics, w: int, h: int) -> None:
    back = intr.scaled(w, h).scaled(intr.width, intr.height)
    for name in ("fx", "fy", "cx", "cy"):
        assert getattr(back, name) == pytest.approx(getattr(intr, name), rel=1e-9, abs=1e-9)
    # The same ray lands on corresponding positions: image edges (-0.5, W - 0.5) map onto each other.
    s = intr.scaled(w, h)
    X, Y = 0.3, -0.2
    u, v = intr.fx * X + intr.cx, intr.fy * Y + intr.cy
    assert s.fx * X + s.cx == pytest.approx((u + 0.5) * w / intr.width - 0.5, rel=1e-9, abs=1e-9)
    assert s.fy * Y + s.cy == pytest.approx((v + 0.5) * h / intr.height - 0.5, rel=1e-9, abs=1e-9)


# ------------------------------------------------------------------------------------------ matrices
@FAST
@given(intrinsics_st, st.sampled_from(["tiny", "egl", "gl"]), st.integers(0, 2**32 - 1))
def test_projection_matrix_maps_camera_points_to_K_pixels(intr: Intrinsics, renderer: str, seed: int) -> None:
    near, far = 0.05, 50.0
    P = np.array(projection_matrix(intr, near, far, renderer)).reshape(4, 4, order="F")
    rng = np.random.default_rng(seed)
    pts = np.c_[rng.uniform(-2, 2, (20, 2)), rng.uniform(0.1, 40, 20)]  # OpenCV camera frame
    clip = np.c_[pts[:, 0], -pts[:, 1], -pts[:, 2], np.ones(20)] @ P.T  # OpenGL eye = (X, -Y, -Z)
    ndc = clip[:, :3] / clip[:, 3:]
    ox, oy = {"tiny": (0.0, 1.0), "egl": (0.5, 0.5), "gl": (0.5, 0.5)}[renderer]
    # Where the renderer shades image pixel (u, v): window x = u + ox, window y (up) = H - v - oy.
    u = (ndc[:, 0] + 1) * intr.width / 2 - ox
    v = intr.height - (ndc[:, 1] + 1) * intr.height / 2 - oy
    expected = pts @ intr.K.T
    np.testing.assert_allclose(np.c_[u, v], expected[:, :2] / expected[:, 2:], rtol=1e-9, atol=1e-6)
    # Depth: near and far planes map to -1 and +1.
    z = np.array([[0, 0, -near, 1], [0, 0, -far, 1]]) @ P.T
    np.testing.assert_allclose(z[:, 2] / z[:, 3], [-1.0, 1.0])


@pytest.mark.parametrize(
    ("eye", "target", "up"),
    [
        ((0, 0, 1), (0, 2, 1), (0, 0, 1)),
        ((1, -2, 3), (0.2, 0.5, 0.1), (0, 0, 1)),
        ((0, 0, 2), (0, 0, 0), (0, 1, 0)),
    ],
)
def test_view_matrix_matches_pybullet_look_at(eye, target, up) -> None:
    ours = np.array(view_matrix(look_at(eye, target, up)))
    np.testing.assert_allclose(ours, p.computeViewMatrix(eye, target, up), atol=1e-6)


def test_look_at_points_the_optical_axis_and_keeps_up_up() -> None:
    T = look_at((1.0, -2.0, 1.5), (0.0, 1.0, 0.5))
    K = Intrinsics.from_fov(640, 480, 90.0).K
    centre = project_points(K, T, np.array([0.0, 1.0, 0.5]))
    np.testing.assert_allclose(centre, [319.5, 239.5], atol=1e-9)
    above = project_points(K, T, np.array([0.0, 1.0, 0.9]))
    assert above[1] < centre[1]  # world up is image up (smaller v)
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_mount_to_optical_is_the_front_camera_rotation() -> None:
    assert np.linalg.det(MOUNT_TO_OPTICAL) == pytest.approx(1.0)
    np.testing.assert_array_equal(MOUNT_TO_OPTICAL @ [0, 0, 1], [1, 0, 0])  # optical axis = forward
    np.testing.assert_array_equal(MOUNT_TO_OPTICAL @ [1, 0, 0], [0, -1, 0])  # image right = body right
    np.testing.assert_array_equal(MOUNT_TO_OPTICAL @ [0, 1, 0], [0, 0, -1])  # image down = body down


@FAST
@given(intrinsics_st, st.integers(0, 2**32 - 1))
def test_project_points_matches_cv2(intr: Intrinsics, seed: int) -> None:
    rng = np.random.default_rng(seed)
    T = random_pose(rng)
    cam_pts = np.c_[rng.uniform(-3, 3, (15, 2)), rng.uniform(0.2, 30, 15)]
    world = cam_pts @ T[:3, :3].T + T[:3, 3]
    R_cw = T[:3, :3].T
    t_cw = -R_cw @ T[:3, 3]
    ref, _ = cv2.projectPoints(world, cv2.Rodrigues(R_cw)[0], t_cw, intr.K, None)
    np.testing.assert_allclose(project_points(intr.K, T, world), ref.reshape(-1, 2), rtol=1e-7, atol=1e-6)


def test_project_points_behind_camera_is_nan_and_single_point_shape() -> None:
    K = Intrinsics.from_fov(100, 100, 90.0).K
    T = np.eye(4)
    uv = project_points(K, T, np.array([[0, 0, 1.0], [0, 0, 0.0], [0.1, 0.2, -1.0]]))
    assert uv.shape == (3, 2)
    np.testing.assert_allclose(uv[0], [49.5, 49.5])
    assert np.isnan(uv[1:]).all()
    assert project_points(K, T, np.array([0.0, 0.0, 2.0])).shape == (2,)


# ------------------------------------------------------------------------------------------ bad input
ok_intr = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: Intrinsics(0, 48, 50, 50, 31.5, 23.5), "width"),
        (lambda: Intrinsics(64.5, 48, 50, 50, 31.5, 23.5), "width"),
        (lambda: Intrinsics(64, -1, 50, 50, 31.5, 23.5), "height"),
        (lambda: Intrinsics(64, 48, 0.0, 50, 31.5, 23.5), "fx"),
        (lambda: Intrinsics(64, 48, 50, float("inf"), 31.5, 23.5), "fy"),
        (lambda: Intrinsics(64, 48, 50, 50, float("nan"), 23.5), "cx"),
        (lambda: Intrinsics(64, 48, 50, 50, 31.5, "a"), "cy"),
        (lambda: Intrinsics.from_fov(64, 48, 180.0), "fov_deg"),
        (lambda: Intrinsics.from_fov(64, 48, -5.0), "fov_deg"),
        (lambda: Intrinsics.from_fov(64, 48, 60.0, axis="width"), "axis"),
        (lambda: ok_intr.scaled(0, 10), "width"),
        (lambda: projection_matrix(ok_intr, 0.0, 10.0), "near"),
        (lambda: projection_matrix(ok_intr, 1.0, 0.5), "far"),
        (lambda: projection_matrix(ok_intr, 0.1, 10.0, "opengl"), "renderer"),  # type: ignore[arg-type]
        (lambda: view_matrix(np.eye(3)), "T_world_camera"),
        (lambda: view_matrix(np.diag([1.0, 1.0, -1.0, 1.0])), "T_world_camera"),
        (lambda: project_points(np.eye(4), np.eye(4), np.zeros((1, 3))), "K"),
        (lambda: project_points(ok_intr.K, np.eye(4), np.zeros((2, 2))), "points_world"),
        (lambda: look_at((0, 0, 1), (0, 0, 1)), "target"),
        (lambda: look_at((0, 0, 1), (0, 0, 0)), "up"),
        (lambda: ImageEffects(noise_std=-1.0), "noise_std"),
        (lambda: ImageEffects(blur_sigma_px=float("nan")), "blur_sigma_px"),
        (lambda: ImageEffects(exposure=-0.1), "exposure"),
        (lambda: apply_image_effects(np.zeros((4, 4)), ImageEffects(), np.random.default_rng()), "image"),
        (lambda: Camera(0, ok_intr, np.eye(3)), "T_body_camera"),
        (lambda: Camera(0, ok_intr, np.eye(4), render_size=(0, 10)), "render_size"),
        (lambda: Camera(0, ok_intr, np.eye(4), near=1.0, far=0.5), "far"),
        (lambda: Camera(0, ok_intr, np.eye(4), renderer="vulkan"), "renderer"),  # type: ignore[arg-type]
        (lambda: Camera(0, (64, 48), np.eye(4)), "intrinsics"),  # type: ignore[arg-type]
    ],
)
def test_bad_input_names_the_field(call, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        call()


# ------------------------------------------------------------------------------------------ rendering
BOARD_TAGS = {  # id -> centre; 0.3 m tags on an upright board facing -y (like worlds/paper_lab.yaml)
    0: (-0.5, 2.999, 1.35),
    1: (0.0, 2.999, 1.35),
    2: (0.5, 2.999, 1.35),
    3: (-0.5, 2.999, 0.85),
    4: (0.0, 2.999, 0.85),
    5: (0.5, 2.999, 0.85),
}
BOARD_Q = p.getQuaternionFromEuler([math.pi / 2, 0.0, 0.0])
GROUND_TAG = (6, (0.0, 0.0, 0.002), p.getQuaternionFromEuler([0.0, 0.0, 0.4]))  # flat, yawed
TAG_SIZE = 0.3

FRONT_BODY = body_pose((0.15, 1.05, 1.1), (0.03, -0.02, math.pi / 2 + 0.06))  # facing +y, slightly off
FRONT_MOUNT = mount((0.049, 0.0, 0.0))
DOWN_BODY = body_pose((0.05, -0.08, 1.0), (0.02, 0.03, 0.5))
DOWN_MOUNT = mount((0.0, 0.0, -0.045), (0.0, math.pi / 2, 0.0))  # pitched down 90 deg
DOWN_INTR = Intrinsics(640, 480, 415.0, 425.0, 300.0, 262.0)  # off-centre principal point, fx != fy


@pytest.fixture(scope="module")
def scene():
    """A plane, an upright board with six tags facing the front camera, and a tag on the floor."""
    c = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
    p.loadURDF("plane.urdf", physicsClientId=c)
    board = p.createVisualShape(
        p.GEOM_BOX, halfExtents=[0.85, 0.01, 0.55], rgbaColor=[1, 1, 1, 1], physicsClientId=c
    )
    p.createMultiBody(0, -1, board, [0.0, 3.01, 1.1], physicsClientId=c)
    for tag_id, pos in BOARD_TAGS.items():
        tags.create_tag_body(c, tag_id, TAG_SIZE, pos, BOARD_Q)
    tag_id, pos, q = GROUND_TAG
    tags.create_tag_body(c, tag_id, TAG_SIZE, pos, q)
    yield c
    p.disconnect(physicsClientId=c)


@pytest.fixture(scope="module")
def detector() -> Detector:
    return Detector(families="tag36h11", quad_decimate=1.0)


def needs(renderer: str) -> str:
    """``renderer``, or skip the test where it cannot run here (gl without an OpenGL context)."""
    if renderer == "gl":
        from marl_land.sim.gl import gl_available

        ok, why = gl_available()
        if not ok:
            pytest.skip(f"gl renderer unavailable: {why}")
    return renderer


def true_corners(tag_id: int) -> np.ndarray:
    if tag_id == GROUND_TAG[0]:
        return tags.tag_corners_world(TAG_SIZE, GROUND_TAG[1], GROUND_TAG[2])
    return tags.tag_corners_world(TAG_SIZE, BOARD_TAGS[tag_id], BOARD_Q)


def corner_errors(camera: Camera, T_world_body: np.ndarray, detector: Detector, image: np.ndarray) -> dict:
    """Detected minus projected corners (px, same order) for every tag found."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    K = camera.render_intrinsics.K
    T_wc = camera.T_world_camera(T_world_body)
    return {
        d.tag_id: tags.apriltag_to_opencv_pixels(d.corners) - project_points(K, T_wc, true_corners(d.tag_id))
        for d in detector.detect(gray)
    }


def assert_corners_match(errors: dict, expected_ids: set[int]) -> None:
    assert set(errors) == expected_ids
    worst = max(float(np.abs(e).max()) for e in errors.values())
    assert worst < 1.0, {k: np.round(v, 2).tolist() for k, v in errors.items()}
    # No systematic offset either (a half-pixel convention slip would show here).
    assert np.abs(np.mean(list(errors.values()), axis=(0, 1))).max() < 0.3


@pytest.mark.parametrize(
    ("intr", "render_size"),
    [
        (Intrinsics.from_fov(480, 360, 82.6), None),
        (Intrinsics.from_fov(960, 720, 82.6), (480, 360)),  # Tello 720p, rendered at half size
    ],
    ids=["480x360", "960x720-rendered-480x360"],
)
@pytest.mark.parametrize("renderer", ["tiny", "gl"])
def test_front_camera_tag_corners_match_projection(
    scene: int, detector: Detector, intr, render_size, renderer: str
) -> None:
    camera = Camera(scene, intr, FRONT_MOUNT, render_size=render_size, renderer=needs(renderer))
    image = camera.render(FRONT_BODY)
    assert image.shape == (360, 480, 3) and image.dtype == np.uint8
    assert camera.render_intrinsics.size == (480, 360)
    assert_corners_match(corner_errors(camera, FRONT_BODY, detector, image), set(BOARD_TAGS))


@pytest.mark.parametrize("render_size", [None, (320, 240)], ids=["640x480", "rendered-320x240"])
@pytest.mark.parametrize("renderer", ["tiny", "gl"])
def test_down_camera_grayscale_off_centre_corners_match_projection(
    scene: int, detector: Detector, render_size, renderer: str
) -> None:
    camera = Camera(
        scene, DOWN_INTR, DOWN_MOUNT, grayscale=True, render_size=render_size, renderer=needs(renderer)
    )
    image = camera.render(DOWN_BODY)
    w, h = render_size or DOWN_INTR.size
    assert image.shape == (h, w) and image.dtype == np.uint8
    assert_corners_match(corner_errors(camera, DOWN_BODY, detector, image), {GROUND_TAG[0]})


def test_render_intrinsics_scale_the_principal_point_with_pixel_centres() -> None:
    camera = Camera(0, DOWN_INTR, np.eye(4), render_size=(320, 240))
    r = camera.render_intrinsics
    assert (r.fx, r.fy, r.cx, r.cy) == pytest.approx((207.5, 212.5, 149.75, 130.75))


def test_grayscale_is_cv2_luma_of_rgb(scene: int) -> None:
    T = look_at((0.3, 1.5, 1.2), (0.0, 3.0, 1.1))
    intr = Intrinsics.from_fov(96, 72, 70.0)
    rgb = Camera(scene, intr, np.eye(4)).render(T)
    gray = Camera(scene, intr, np.eye(4), grayscale=True).render(T)
    assert gray.shape == (72, 96) and gray.dtype == np.uint8
    np.testing.assert_array_equal(gray, cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    assert gray.std() > 10  # the tags are there, not a blank frame


def test_egl_fallback_warns_once_and_renders_with_tinyrenderer(monkeypatch) -> None:
    monkeypatch.setattr(rend_mod, "_egl_probe", lambda: (False, "disabled by the test"))
    c = p.connect(p.DIRECT)
    try:
        p.createMultiBody(
            0,
            -1,
            p.createVisualShape(p.GEOM_SPHERE, radius=0.2, physicsClientId=c),
            [0, 3, 1.1],
            physicsClientId=c,
        )
        intr = Intrinsics.from_fov(64, 48, 70.0)
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            first = Camera(c, intr, np.eye(4), renderer="egl")
            Camera(c, intr, np.eye(4), renderer="egl")
        messages = [str(w.message) for w in record if issubclass(w.category, RuntimeWarning)]
        assert len(messages) == 1 and "TinyRenderer" in messages[0] and "disabled by the test" in messages[0]
        with pytest.warns(RuntimeWarning, match="disabled by the test"):
            assert cam_mod.enable_egl(c) is False
        assert first.renderer == "tiny"
        assert first.render(look_at((0, 1.5, 1.1), (0, 3, 1.1))).shape == (48, 64, 3)
    finally:
        p.disconnect(physicsClientId=c)
        cam_mod.forget_client(c)


@pytest.mark.slow
def test_egl_plugin_refuses_a_client_that_already_holds_bodies(scene: int) -> None:
    """The plugin never draws bodies created before it was loaded: loading it then would render a blank
    world without a word, so it is refused with a warning instead."""
    if not rend_mod._egl_probe()[0]:
        pytest.skip("EGL plugin unavailable")
    with pytest.warns(RuntimeWarning, match="already holds"):
        assert cam_mod.enable_egl(scene) is False
    assert cam_mod.client_renderer(scene) == "tiny"


@pytest.mark.slow
def test_egl_renders_exact_corners_when_available(detector: Detector) -> None:
    """The OpenGL pixel-centre convention, checked where an EGL driver (GPU or Mesa) exists."""
    c = p.connect(p.DIRECT)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            if not cam_mod.enable_egl(c):
                pytest.skip("EGL unavailable")
        assert cam_mod.client_renderer(c) == "egl"
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        p.loadURDF("plane.urdf", physicsClientId=c)  # a texture loaded before the tags' (EGL id bug)
        for tag_id, pos in BOARD_TAGS.items():
            tags.create_tag_body(c, tag_id, TAG_SIZE, pos, BOARD_Q)
        camera = Camera(
            c, Intrinsics.from_fov(960, 720, 82.6), FRONT_MOUNT, renderer="egl", render_size=(480, 360)
        )
        assert camera.renderer == "egl"
        image = camera.render(FRONT_BODY)
        assert_corners_match(corner_errors(camera, FRONT_BODY, detector, image), set(BOARD_TAGS))
    finally:
        p.disconnect(physicsClientId=c)
        cam_mod.forget_client(c)


# ------------------------------------------------------------------------------------------ effects
@pytest.fixture()
def pattern() -> np.ndarray:
    rng = np.random.default_rng(3)
    return np.kron(rng.integers(40, 215, (12, 16), dtype=np.uint8), np.ones((4, 4), np.uint8))


def test_zero_effects_return_an_identical_copy(pattern: np.ndarray) -> None:
    out = apply_image_effects(pattern, ImageEffects(), np.random.default_rng(0))
    np.testing.assert_array_equal(out, pattern)
    assert out is not pattern and out.dtype == np.uint8


def test_noise_has_the_requested_std_and_is_seeded() -> None:
    flat = np.full((200, 200), 128, np.uint8)
    fx = ImageEffects(noise_std=6.0)
    a = apply_image_effects(flat, fx, np.random.default_rng(7))
    b = apply_image_effects(flat, fx, np.random.default_rng(7))
    c = apply_image_effects(flat, fx, np.random.default_rng(8))
    assert a.dtype == np.uint8 and a.shape == flat.shape
    assert a.astype(float).std() == pytest.approx(6.0, rel=0.05)
    assert abs(a.astype(float).mean() - 128) < 0.2
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_blur_exposure_and_clipping(pattern: np.ndarray) -> None:
    rng = np.random.default_rng(0)
    blurred = apply_image_effects(pattern, ImageEffects(blur_sigma_px=1.5), rng)
    np.testing.assert_array_equal(blurred, cv2.GaussianBlur(pattern, (0, 0), 1.5))
    assert (
        np.abs(np.diff(blurred.astype(float), axis=1)).mean()
        < np.abs(np.diff(pattern.astype(float), axis=1)).mean()
    )
    brighter = apply_image_effects(np.array([[100, 200]], np.uint8), ImageEffects(exposure=1.5), rng)
    np.testing.assert_array_equal(brighter, [[150, 255]])
    rgb = np.dstack([pattern] * 3)
    assert apply_image_effects(rgb, ImageEffects(noise_std=2.0, blur_sigma_px=1.0), rng).shape == rgb.shape


def test_camera_applies_effects_reproducibly(scene: int) -> None:
    T = look_at((0.3, 1.5, 1.2), (0.0, 3.0, 1.1))
    intr = Intrinsics.from_fov(96, 72, 70.0)
    fx = ImageEffects(noise_std=4.0, blur_sigma_px=0.8, exposure=0.9)
    clean = Camera(scene, intr, np.eye(4), grayscale=True).render(T)
    a = Camera(scene, intr, np.eye(4), grayscale=True, effects=fx, rng=np.random.default_rng(5)).render(T)
    b = Camera(scene, intr, np.eye(4), grayscale=True, effects=fx, rng=np.random.default_rng(5)).render(T)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, apply_image_effects(clean, fx, np.random.default_rng(5)))
    assert not np.array_equal(a, clean)
