"""The drones' own cameras in the paper lab: geometry against pupil-apriltags, and sensor effects."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from pupil_apriltags import Detector

from marl_land.config import load_world
from marl_land.sim.camera import project_points
from marl_land.sim.tags import apriltag_to_opencv_pixels, tag_corners_world
from marl_land.sim.world import World


@pytest.fixture(scope="module")
def detector() -> Detector:
    return Detector(families="tag36h11", quad_decimate=1.0, refine_edges=True)


def _detections(detector: Detector, image: np.ndarray) -> dict[int, np.ndarray]:
    gray = image if image.ndim == 2 else np.ascontiguousarray(image.mean(axis=2).astype(np.uint8))
    return {d.tag_id: apriltag_to_opencv_pixels(d.corners) for d in detector.detect(gray)}


def _expected(world: World, name: str) -> dict[int, np.ndarray]:
    cam = world.cameras[name]
    T = cam.T_world_camera(world.T_world_body(name))
    tags = [(t.id, t.size, t.position, p.getQuaternionFromEuler(t.rpy)) for t in world.spec.tags]
    pad = world.spec.site("level_1")
    pad_pos = (pad.position[0], pad.position[1], pad.position[2] + pad.thickness + 5e-4)
    tags.append((pad.tag_id, pad.tag_size, pad_pos, p.getQuaternionFromEuler((0, 0, pad.yaw))))
    K = cam.render_intrinsics.K
    return {i: project_points(K, T, tag_corners_world(s, pos, q)) for i, s, pos, q in tags}


def test_level2_sees_all_six_board_tags_where_k_rt_puts_them(detector):
    with World() as world:
        # Hover pose at the start, 1 m up, facing the board.
        quad = world.drones["level_2"]
        x, y, _ = quad.position
        p.resetBasePositionAndOrientation(
            quad.body_id,
            (x, y, 1.0),
            p.getQuaternionFromEuler((0, 0, np.pi / 2)),
            physicsClientId=world.client,
        )
        quad.read_state()
        found = _detections(detector, world.render_camera("level_2"))
        expected = _expected(world, "level_2")
    assert set(range(6)) <= set(found)
    for tag_id in range(6):
        np.testing.assert_allclose(found[tag_id], expected[tag_id], atol=1.0)  # all 4 corners, same order


def test_level1_down_camera_sees_tag6_where_k_rt_puts_it(detector):
    with World() as world:
        quad = world.drones["level_1"]
        pad = world.spec.site("level_1").position
        p.resetBasePositionAndOrientation(
            quad.body_id,
            (pad[0] + 0.1, pad[1] - 0.05, 1.2),
            p.getQuaternionFromEuler((0.05, -0.03, 0.4)),
            physicsClientId=world.client,
        )
        quad.read_state()
        image = world.render_camera("level_1")
        assert image.ndim == 2 and image.dtype == np.uint8  # OV7251: monochrome
        found = _detections(detector, image)
        expected = _expected(world, "level_1")
    assert 6 in found
    np.testing.assert_allclose(found[6], expected[6], atol=1.0)


def _noisy_world(seed: int) -> World:
    spec = load_world("paper_lab")
    drones = dict(spec.drones)
    cam = drones["level_2"].camera
    cam = cam.model_copy(update={"effects": cam.effects.model_copy(update={"noise_std": 6.0})})
    drones["level_2"] = drones["level_2"].model_copy(update={"camera": cam})
    return World(spec.model_copy(update={"drones": drones}), seed=seed)


def test_camera_noise_from_the_world_file_is_seeded():
    with World() as clean, _noisy_world(3) as a, _noisy_world(3) as b, _noisy_world(4) as c:
        ref = clean.render_camera("level_2").astype(float)
        img_a, img_b, img_c = (w.render_camera("level_2") for w in (a, b, c))
    np.testing.assert_array_equal(img_a, img_b)
    assert not np.array_equal(img_a, img_c)
    assert np.std(img_a.astype(float) - ref) == pytest.approx(6.0, rel=0.25)  # clipping trims a little
