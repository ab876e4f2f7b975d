"""marl_land.geometry against PyBullet's own rotation functions and the world file; the layering rule."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_land import geometry as g
from marl_land.config import load_world
from marl_land.sim import camera as sim_camera
from marl_land.sim import tags as sim_tags
from marl_land.sim import world as sim_world
from marl_land.sim.camera import Intrinsics
from marl_land.sim.world import World

FAST = settings(max_examples=80, deadline=None)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
# Away from gimbal lock, where roll and yaw are separable.
pitch_ok = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)
rpy_st = st.tuples(angle, pitch_ok, angle)
quat_st = st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)


def pb_matrix(q) -> np.ndarray:
    return np.array(p.getMatrixFromQuaternion(list(q))).reshape(3, 3)


# ------------------------------------------------------------------------------------------ rotations
@FAST
@given(rpy_st)
def test_rpy_to_matrix_is_pybullets_euler_convention(rpy) -> None:
    np.testing.assert_allclose(g.rpy_to_matrix(rpy), pb_matrix(p.getQuaternionFromEuler(rpy)), atol=1e-12)


@FAST
@given(rpy_st)
def test_matrix_to_rpy_inverts_and_matches_pybullet(rpy) -> None:
    R = g.rpy_to_matrix(rpy)
    back = g.matrix_to_rpy(R)
    np.testing.assert_allclose(g.rpy_to_matrix(back), R, atol=1e-12)
    np.testing.assert_allclose(_wrapped(back - np.asarray(rpy)), 0.0, atol=1e-6)  # +pi and -pi are one angle
    if abs(rpy[1]) < math.pi / 2 - 0.01:  # PyBullet snaps pitch to +-pi/2 within ~0.0045 rad of it
        pb = p.getEulerFromQuaternion(p.getQuaternionFromEuler(rpy))
        np.testing.assert_allclose(_wrapped(back - np.asarray(pb)), 0.0, atol=1e-6)


def _wrapped(angles: np.ndarray) -> np.ndarray:
    return (angles + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_matrix_to_rpy_at_gimbal_lock_still_rebuilds_the_matrix(pitch: float) -> None:
    R = g.rpy_to_matrix((0.3, pitch, -1.1))
    rpy = g.matrix_to_rpy(R)
    assert rpy[0] == 0.0 and rpy[1] == pytest.approx(pitch)
    np.testing.assert_allclose(g.rpy_to_matrix(rpy), R, atol=1e-9)


@FAST
@given(quat_st)
def test_quaternion_to_matrix_matches_pybullet(q) -> None:
    # PyBullet normalises too; a non-unit quaternion must give the same rotation.
    np.testing.assert_allclose(g.quaternion_to_matrix(q), pb_matrix(q / np.linalg.norm(q)), atol=1e-12)
    R = g.quaternion_to_matrix(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


@FAST
@given(rpy_st, rpy_st)
def test_rotation_angle(rpy_a, rpy_b) -> None:
    Ra, Rb = g.rpy_to_matrix(rpy_a), g.rpy_to_matrix(rpy_b)
    assert g.rotation_angle(Ra, Ra) == pytest.approx(0.0, abs=1e-7)
    assert g.rotation_angle(Ra, Ra @ g.rpy_to_matrix((0.0, 0.0, 0.25))) == pytest.approx(0.25)
    assert g.rotation_angle(Ra, Rb) == pytest.approx(g.rotation_angle(Rb, Ra), abs=1e-9)
    assert 0.0 <= g.rotation_angle(Ra, Rb) <= math.pi


@FAST
@given(rpy_st, st.tuples(*[st.floats(-10, 10)] * 3))
def test_pose_and_invert_pose(rpy, t) -> None:
    T = g.pose(g.rpy_to_matrix(rpy), t)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    np.testing.assert_allclose(T @ g.invert_pose(T), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(g.invert_pose(g.invert_pose(T)), T, atol=1e-12)
    np.testing.assert_allclose(g.invert_pose(T), np.linalg.inv(T), atol=1e-12)


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: g.rpy_to_matrix((0.0, 0.0)), "rpy"),
        (lambda: g.rpy_to_matrix((0.0, float("nan"), 0.0)), "rpy"),
        (lambda: g.quaternion_to_matrix((0.0, 0.0, 0.0, 0.0)), "quaternion"),
        (lambda: g.quaternion_to_matrix((0.0, 0.0, 1.0)), "quaternion"),
        (lambda: g.matrix_to_rpy(np.eye(4)), "R"),
        (lambda: g.pose(np.eye(3), (0.0, 0.0)), "t"),
        (lambda: g.invert_pose(np.eye(3)), "T"),
        (lambda: g.tag_corners_local(-1.0), "tag_size"),
        (lambda: g.tag_corners_world(0.1, (0, 0, 0), (0, 0, 0, 0)), "quaternion"),
    ],
)
def test_bad_input_names_the_field(call, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        call()


# ---------------------------------------------------------------------------------- moved, re-exported
def test_sim_modules_re_export_the_moved_names() -> None:
    assert sim_tags.tag_corners_local is g.tag_corners_local
    assert sim_tags.tag_corners_world is g.tag_corners_world
    assert sim_camera.MOUNT_TO_OPTICAL is g.MOUNT_TO_OPTICAL
    assert sim_world.camera_mount is g.camera_mount
    assert not g.MOUNT_TO_OPTICAL.flags.writeable


@FAST
@given(st.floats(0.01, 2.0), st.tuples(*[st.floats(-5, 5)] * 3), quat_st)
def test_tag_corners_world_matches_the_pybullet_formula(size, position, q) -> None:
    expected = g.tag_corners_local(size) @ pb_matrix(q / np.linalg.norm(q)).T + np.asarray(position)
    np.testing.assert_allclose(g.tag_corners_world(size, position, q), expected, atol=1e-12)


# -------------------------------------------------------------------------------------------- cameras
def _old_camera_mount(spec) -> np.ndarray:
    """What sim.world.camera_mount computed before it moved (PyBullet's rotations)."""
    T = np.eye(4)
    T[:3, :3] = pb_matrix(p.getQuaternionFromEuler(spec.mount.rpy)) @ g.MOUNT_TO_OPTICAL
    T[:3, 3] = spec.mount.position
    return T


@pytest.fixture(scope="module")
def paper_lab():
    return load_world("paper_lab")


@FAST
@given(rpy_st, st.tuples(*[st.floats(-0.3, 0.3)] * 3))
def test_camera_mount_matches_the_pybullet_version(paper_lab, rpy, position) -> None:
    cam = paper_lab.drones["level_1"].camera
    cam = cam.model_copy(update={"mount": cam.mount.model_copy(update={"rpy": rpy, "position": position})})
    np.testing.assert_allclose(g.camera_mount(cam), _old_camera_mount(cam), atol=1e-12)


def test_camera_mounts_of_the_paper_lab(paper_lab) -> None:
    front = g.camera_mount(paper_lab.drones["level_2"].camera)
    # Tello front camera: optical z along body +x, image right along body -y, image down along body -z.
    np.testing.assert_allclose(front[:3, :3], [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-12)
    np.testing.assert_allclose(front[:3, 3], [0.049, 0.0, 0.0])
    down = g.camera_mount(paper_lab.drones["level_1"].camera)
    np.testing.assert_allclose(down[:3, 2], [0, 0, -1], atol=1e-12)  # looks down
    np.testing.assert_allclose(down[:3, 1], [-1, 0, 0], atol=1e-12)  # image top towards body +x


@FAST
@given(
    st.integers(16, 2000),
    st.integers(16, 2000),
    st.floats(10.0, 170.0),
    st.sampled_from(["diagonal", "horizontal", "vertical"]),
    st.floats(0.2, 2.0),
)
def test_nominal_and_render_K_match_intrinsics(paper_lab, w, h, fov, axis, scale) -> None:
    rw, rh = max(8, round(w * scale)), max(8, round(h * scale))
    cam = paper_lab.drones["level_2"].camera.model_copy(
        update={"resolution": (w, h), "fov_deg": fov, "fov_axis": axis, "render_resolution": (rw, rh)}
    )
    nominal = Intrinsics.from_fov(w, h, fov, axis=axis)
    K, size = g.nominal_K(cam)
    np.testing.assert_allclose(K, nominal.K, rtol=1e-14, atol=1e-12)
    assert size == (w, h)
    K, size = g.render_K(cam)
    np.testing.assert_allclose(K, nominal.scaled(rw, rh).K, rtol=1e-14, atol=1e-12)
    assert size == (rw, rh)
    K, size = g.render_K(cam.model_copy(update={"render_resolution": None}))
    np.testing.assert_allclose(K, nominal.K, rtol=1e-14, atol=1e-12)


# ----------------------------------------------------------------------------------------------- tags
def _body_corners(world: World, body: int, size: float) -> np.ndarray:
    pos, q = p.getBasePositionAndOrientation(body, physicsClientId=world.client)
    return g.tag_corners_local(size) @ pb_matrix(q).T + np.asarray(pos)


def test_tag_map_and_pad_tag_match_the_built_world() -> None:
    with World("paper_lab") as world:
        spec = world.spec
        tmap = g.tag_map(spec)
        assert list(tmap) == [0, 1, 2, 3, 4, 5]
        for t, body in zip(spec.tags, world.tag_bodies, strict=True):
            np.testing.assert_allclose(tmap[t.id], _body_corners(world, body, t.size), atol=1e-6)
            expected = sim_tags.tag_corners_world(t.size, t.position, p.getQuaternionFromEuler(t.rpy))
            np.testing.assert_allclose(tmap[t.id], expected, atol=1e-12)
        pad = g.pad_tag_corners(spec)
        np.testing.assert_allclose(
            pad,
            _body_corners(world, world.pad_tag_bodies["level_1"], spec.site("level_1").tag_size),
            atol=1e-6,
        )
        np.testing.assert_allclose(
            g.render_K(spec.drones["level_2"].camera)[0], world.cameras["level_2"].render_intrinsics.K
        )
        for name in ("level_1", "level_2"):
            np.testing.assert_array_equal(
                g.camera_mount(spec.drones[name].camera), world.cameras[name].T_body_camera
            )
            np.testing.assert_allclose(
                g.nominal_K(spec.drones[name].camera)[0], world.cameras[name].intrinsics.K
            )


def test_tag_map_geometry_of_the_paper_lab(paper_lab) -> None:
    tmap = g.tag_map(paper_lab, ids=range(6))
    # Tag 0, upper left of the board (x = -0.5, z = 1.35), 1 mm proud of the face at y = 4.5, facing -y.
    np.testing.assert_allclose(
        tmap[0],
        [[-0.65, 4.499, 1.2], [-0.35, 4.499, 1.2], [-0.35, 4.499, 1.5], [-0.65, 4.499, 1.5]],
        atol=1e-12,
    )
    assert list(g.tag_map(paper_lab, ids=[4, 1])) == [1, 4]
    # Tag 6 lies face up on the pad (centre (0, 3.1)): z = thickness + 0.5 mm, 0.3 m square.
    pad = g.pad_tag_corners(paper_lab)
    np.testing.assert_allclose(pad[:, 2], 0.005 + g.PAD_TAG_LIFT)
    np.testing.assert_allclose(
        pad[:, :2], [[-0.15, 2.95], [0.15, 2.95], [0.15, 3.25], [-0.15, 3.25]], atol=1e-12
    )
    with pytest.raises(ValueError, match=r"\[6, 9\]"):
        g.tag_map(paper_lab, ids=[0, 6, 9])


def test_pad_tag_corners_follow_pad_yaw(paper_lab) -> None:
    l1 = paper_lab.drones["level_1"]
    yawed = l1.model_copy(update={"site": l1.site.model_copy(update={"yaw": math.pi / 2})})
    spec = paper_lab.model_copy(update={"drones": {**paper_lab.drones, "level_1": yawed}})
    pad = g.pad_tag_corners(spec)
    # Yawed 90 deg: the tag's x axis (BL -> BR) points along world +y.
    np.testing.assert_allclose(pad[1] - pad[0], [0.0, 0.3, 0.0], atol=1e-12)


# ------------------------------------------------------------------------------------------- layering
def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_geometry_is_numpy_only() -> None:
    # perception imports geometry, so geometry must not pull in the simulator (tests/test_layering.py checks
    # the perception package itself).
    bad = {n for n in _imports(Path(g.__file__)) if n.startswith(("marl_land.sim", "pybullet", "cv2"))}
    assert not bad, f"geometry.py imports {sorted(bad)}"


# ------------------------------------------------------------------------------------ tags in view
def _facing_tag(distance: float, size: float = 0.3) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """A tag in the plane z = distance of an identity camera (optical axis +z), centred on the axis."""
    h = size / 2
    corners = np.array([[-h, h, distance], [h, h, distance], [h, -h, distance], [-h, -h, distance]])
    return {7: corners}, np.eye(4)


K_TEST = np.array([[400.0, 0.0, 239.5], [0.0, 400.0, 179.5], [0.0, 0.0, 1.0]])


@FAST
@given(st.floats(0.5, 20.0), st.floats(0.05, 1.0))
def test_tag_edges_in_view_is_focal_times_size_over_distance(distance, size) -> None:
    corners, T = _facing_tag(distance, size)
    edges = g.tag_edges_in_view(corners, K_TEST, (480, 360), T)
    expected = 400.0 * size / distance
    if expected < 355:  # wholly inside the 360 px high image
        assert edges[7] == pytest.approx(expected, rel=1e-9)
    elif expected > 358:  # a corner within the 1 px margin or outside (in between: where the centre falls)
        assert 7 not in edges


def test_tag_edges_in_view_drops_tags_behind_cut_or_outside() -> None:
    corners, T = _facing_tag(2.0)
    behind = np.diag([1.0, 1.0, -1.0, 1.0])  # turned round (a reflection is enough to put z < 0)
    assert g.tag_edges_in_view(corners, K_TEST, (480, 360), behind) == {}
    # Shift the camera so that the tag's right edge lands just past the image's right border.
    shift = np.eye(4)
    u_right = 239.5 + 400.0 * 0.15 / 2.0
    shift[0, 3] = -(480 - 0.5 - u_right + 0.2) * 2.0 / 400.0
    assert g.tag_edges_in_view(corners, K_TEST, (480, 360), shift) == {}
    assert 7 in g.tag_edges_in_view(corners, K_TEST, (480, 360), shift, margin_px=-1.0)


def test_tag_edges_in_view_judges_each_tag_of_a_map_alone() -> None:
    near, T = _facing_tag(2.0)
    far, _ = _facing_tag(8.0)
    outside = {3: near[7] + np.array([5.0, 0.0, 0.0])}  # 5 m to the right at 2 m: far outside the image
    behind = {4: near[7] * np.array([1.0, 1.0, -1.0])}
    tags = {1: near[7], 2: far[7], **outside, **behind}
    edges = g.tag_edges_in_view(tags, K_TEST, (480, 360), T)
    assert set(edges) == {1, 2}
    assert edges[1] == g.tag_edges_in_view(near, K_TEST, (480, 360), T)[7]
    assert edges[2] == pytest.approx(edges[1] / 4.0, rel=1e-9)
    assert g.tag_edges_in_view({}, K_TEST, (480, 360), T) == {}
