"""Zhang calibration from rendered checkerboard views: accuracy against the true K, corner order, YAML."""

from __future__ import annotations

import dataclasses
import json
import math

import cv2
import numpy as np
import pytest
import yaml

from marl_land import assets, calibrate_job
from marl_land.config import load_world
from marl_land.perception.calibration import Calibration, calibrate, errors_vs_truth, find_corners
from marl_land.sim.camera import project_points
from marl_land.sim.checkerboard import (
    Checkerboard,
    _render_intrinsics,
    calibration_poses,
    render_board_views,
    render_calibration_views,
)
from marl_land.sim.world import World, camera_intrinsics

DRONES = ("level_1", "level_2")
N_VIEWS = 12  # enough for 1 % with margin (20 in the shipped calibrations); keeps the file fast
BOARD = Checkerboard()


@pytest.fixture(scope="module")
def world_spec():
    return load_world("paper_lab")


@pytest.fixture(scope="module")
def views(world_spec) -> dict[str, tuple[list[np.ndarray], np.ndarray, tuple[int, int]]]:
    return {d: render_calibration_views(world_spec, d, N_VIEWS, seed=0) for d in DRONES}


@pytest.fixture(scope="module")
def calibrations(views) -> dict[str, Calibration]:
    return {
        d: calibrate(imgs, BOARD.object_points(), BOARD.pattern, size, camera=d)
        for d, (imgs, _, size) in views.items()
    }


def _project(K: np.ndarray, T_camera_board: np.ndarray, points_board: np.ndarray) -> np.ndarray:
    # project_points wants the camera pose in the points' frame: here the board frame.
    return project_points(K, np.linalg.inv(T_camera_board), points_board)


def _pose(roll_deg: float = 0.0, tilt_x_deg: float = 0.0, depth: float = 1.0) -> np.ndarray:
    """T_camera_board: the board upright and facing the camera on its axis, rolled then tilted."""
    r, t = math.radians(roll_deg), math.radians(tilt_x_deg)
    Rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
    Rx = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ Rz @ Rx
    T[:3, 3] = [0.0, 0.0, depth]
    return T


# ------------------------------------------------------------------------------------------ accuracy
@pytest.mark.parametrize("drone", DRONES)
@pytest.mark.slow
def test_calibration_recovers_the_true_intrinsics(views, calibrations, drone: str) -> None:
    _, K_true, size = views[drone]
    cal = calibrations[drone]
    err = errors_vs_truth(cal, K_true)
    assert cal.image_size == size
    assert cal.n_views >= N_VIEWS - 1, cal.rejected_views
    assert abs(err["fx"]["rel_err"]) < 0.01 and abs(err["fy"]["rel_err"]) < 0.01, err
    assert err["cx"]["abs_err"] < 3.0 and err["cy"]["abs_err"] < 3.0, err
    assert cal.rms_px < 0.5
    # An ideal pinhole: the estimated distortion moves no point of the central 80 % of the image (where the
    # corners were) by a pixel; k3 is fixed by default so that the image corners do not bend much either.
    w, h = size
    xs, ys = np.linspace(0.1 * (w - 1), 0.9 * (w - 1), 17), np.linspace(0.1 * (h - 1), 0.9 * (h - 1), 13)
    grid = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 1, 2)
    undist = cv2.undistortPoints(grid.astype(np.float64), cal.K, cal.dist, P=cal.K).reshape(-1, 2)
    assert np.abs(undist - grid.reshape(-1, 2)).max() < 1.0


def test_views_use_the_drones_camera_at_render_resolution(world_spec, views) -> None:
    with World(world_spec) as world:
        rendered = {d: world.cameras[d].render_intrinsics for d in DRONES}
    for d in DRONES:
        imgs, K, size = views[d]
        np.testing.assert_array_equal(K, rendered[d].K)
        assert size == rendered[d].size == tuple(world_spec.drones[d].camera.render_resolution)
        assert len(imgs) == N_VIEWS
        assert all(im.dtype == np.uint8 and im.shape == (size[1], size[0]) for im in imgs)
    # Level II renders 960x720 at half size: 480x360; Level I 640x480 at 320x240.
    assert views["level_2"][2] == (480, 360) and views["level_1"][2] == (320, 240)


def test_scaled_calibration_matches_the_nominal_camera(world_spec, calibrations) -> None:
    spec = world_spec.drones["level_2"].camera
    nominal = camera_intrinsics(spec)
    full = calibrations["level_2"].scaled(*nominal.size)
    assert full.image_size == nominal.size
    err = errors_vs_truth(full, nominal.K)
    assert abs(err["fx"]["rel_err"]) < 0.01 and abs(err["fy"]["rel_err"]) < 0.01
    back = full.scaled(*calibrations["level_2"].image_size)
    np.testing.assert_allclose(back.K, calibrations["level_2"].K, atol=1e-9)


# --------------------------------------------------------------------------------------- corner order
def test_object_points_follow_opencvs_detection_order_for_an_upright_board(world_spec) -> None:
    obj = BOARD.object_points()
    # Top-left first, along the top row (x increasing), then downwards (y decreasing).
    assert obj.shape == (54, 3) and np.all(obj[:, 2] == 0.0)
    assert obj[0, 0] < obj[1, 0] and obj[0, 1] == obj[8, 1] and obj[9, 1] < obj[0, 1]
    pose = _pose(depth=1.1)
    (img,), K, _ = render_board_views(world_spec, [pose], "level_2")
    truth = _project(K, pose, obj)
    assert truth[0, 0] < truth[8, 0] and truth[0, 1] < truth[9, 1]  # top-left of the image first
    ok, raw = cv2.findChessboardCorners(img, BOARD.pattern)
    assert ok
    raw = cv2.cornerSubPix(
        img, raw, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-3)
    )
    np.testing.assert_allclose(raw.reshape(-1, 2), truth, atol=1.0)
    # findChessboardCornersSB starts at the other end of such a board; find_corners undoes that.
    ok, sb = cv2.findChessboardCornersSB(img, BOARD.pattern)
    assert ok
    np.testing.assert_allclose(sb.reshape(-1, 2)[::-1], truth, atol=1.0)
    for method in ("sb", "classic", "auto"):
        np.testing.assert_allclose(find_corners(img, BOARD.pattern, method), truth, atol=1.0)


@pytest.mark.parametrize(("roll", "tilt"), [(180.0, 0.0), (90.0, 30.0), (-150.0, -35.0), (20.0, 40.0)])
def test_find_corners_tracks_the_board_not_the_image(world_spec, roll: float, tilt: float) -> None:
    # A board turned upside down or sideways: the canonical order stays attached to the board.
    pose = _pose(roll, tilt, depth=1.2)
    (img,), K, _ = render_board_views(world_spec, [pose], "level_2")
    truth = _project(K, pose, BOARD.object_points())
    for method in ("sb", "classic"):
        found = find_corners(img, BOARD.pattern, method)
        assert found is not None, method
        np.testing.assert_allclose(found, truth, atol=1.0, err_msg=method)


def test_corners_of_the_calibration_views_lie_where_k_rt_puts_them(world_spec, views) -> None:
    imgs, K, _ = views["level_1"]
    # render_calibration_views draws its poses so (see its docstring).
    intr = _render_intrinsics(world_spec.drones["level_1"].camera)
    poses = calibration_poses(intr, BOARD, N_VIEWS, np.random.default_rng(0))
    obj = BOARD.object_points()
    errors = [
        find_corners(im, BOARD.pattern) - _project(K, T, obj) for im, T in zip(imgs, poses, strict=True)
    ]
    assert np.abs(np.concatenate(errors)).max() < 1.5
    assert np.sqrt(np.mean(np.concatenate(errors) ** 2)) < 0.3


def test_find_corners_accepts_rgb_and_reports_missing_boards(views) -> None:
    img = views["level_2"][0][0]
    rgb = np.repeat(img[:, :, None], 3, axis=2)
    np.testing.assert_array_equal(find_corners(rgb, BOARD.pattern), find_corners(img, BOARD.pattern))
    assert find_corners(np.full_like(img, 200), BOARD.pattern) is None
    with pytest.raises(ValueError, match="uint8"):
        find_corners(img.astype(np.float32), BOARD.pattern)


# ---------------------------------------------------------------------------------------- refusals
def test_too_few_views_is_a_value_error(views) -> None:
    imgs, _, size = views["level_1"]
    with pytest.raises(ValueError, match="at least 5 usable views.*got 4 of 4"):
        calibrate(imgs[:4], BOARD.object_points(), BOARD.pattern, size)
    blank = [np.full_like(imgs[0], 128)] * 3
    with pytest.raises(ValueError, match=r"got 4 of 7.*board not found"):
        calibrate(imgs[:4] + blank, BOARD.object_points(), BOARD.pattern, size)
    with pytest.raises(ValueError, match="image_size"):
        calibrate(imgs, BOARD.object_points(), BOARD.pattern, (size[0] + 1, size[1]))


def test_views_without_a_board_are_rejected_and_reported(views) -> None:
    imgs, _, size = views["level_1"]
    cal = calibrate(imgs[:6] + [np.full_like(imgs[0], 128)], BOARD.object_points(), BOARD.pattern, size)
    assert cal.n_views == 6 and cal.rejected_views == {6: "board not found"}


@pytest.mark.slow
def test_a_view_with_inconsistent_corners_is_rejected_as_an_outlier(views) -> None:
    imgs, K, size = views["level_2"]
    # Bend view 2 with a wave no homography can follow: the board is still found, its corners move by
    # up to 4 px inconsistently with any pose.
    h, w = imgs[2].shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    bent = cv2.remap(imgs[2], xs + 4.0 * np.sin(ys / 9.0), ys, cv2.INTER_LINEAR, borderValue=255)
    assert find_corners(bent, BOARD.pattern) is not None
    cal = calibrate([*imgs[:2], bent, *imgs[3:]], BOARD.object_points(), BOARD.pattern, size)
    assert list(cal.rejected_views) == [2] and "reprojection outlier" in cal.rejected_views[2]
    assert cal.n_views == N_VIEWS - 1 and cal.rms_px < 0.5
    assert abs(errors_vs_truth(cal, K)["fx"]["rel_err"]) < 0.01


# ------------------------------------------------------------------------------------ determinism
def test_rendered_views_are_deterministic_for_a_seed(world_spec) -> None:
    a, Ka, _ = render_calibration_views(world_spec, "level_1", 3, seed=7)
    b, Kb, _ = render_calibration_views(world_spec, "level_1", 3, seed=7)
    c, _, _ = render_calibration_views(world_spec, "level_1", 3, seed=8)
    np.testing.assert_array_equal(np.stack(a), np.stack(b))
    np.testing.assert_array_equal(Ka, Kb)
    assert not np.array_equal(np.stack(a), np.stack(c))


# ------------------------------------------------------------------------------------------- YAML
def test_yaml_round_trip(tmp_path, calibrations) -> None:
    cal = dataclasses.replace(
        calibrations["level_2"],
        rejected_views={3: "board not found", 11: 'odd "reason": yes'},
        notes='rendered: "quotes", colons: and\na newline',
    )
    path = cal.to_yaml(tmp_path / "sub" / "cal.yaml", header="Produced by: a test\nsecond line")
    text = path.read_text()
    assert text.startswith("# Produced by: a test\n# second line\n")
    data = yaml.safe_load(text)  # plain YAML, units in the keys
    assert set(data) >= {"camera", "image_size_px", "K_px", "dist", "rms_reprojection_px", "n_views"}
    back = Calibration.from_yaml(path)
    np.testing.assert_array_equal(back.K, cal.K)  # repr() floats read back exactly
    np.testing.assert_array_equal(back.dist, cal.dist)
    for field in ("image_size", "rms_px", "n_views", "camera", "notes", "rejected_views", "std_px"):
        assert getattr(back, field) == getattr(cal, field), field


def test_from_yaml_errors_name_the_file(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera: x\nK_px: [[1, 0, 0], [0, 1, 0]]\ndist: [0, 0, 0, 0, 0]\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: missing keys: image_size_px"):
        Calibration.from_yaml(bad)
    bad.write_text(
        "image_size_px: [4, 3]\nK_px: [[1, 0]]\ndist: [0, 0, 0, 0, 0]\nrms_reprojection_px: 0\nn_views: 5\n"
    )
    with pytest.raises(ValueError, match=r"bad\.yaml: K must be"):
        Calibration.from_yaml(bad)


# -------------------------------------------------------------------------------------------- job
def test_job_runs_saves_and_reports(tmp_path) -> None:
    out = tmp_path / "l1.yaml"
    res = calibrate_job.run(camera="level_1", n_views=8, seed=3, save=out)
    json.dumps(res)  # JSON-serialisable for --json
    assert res["camera"] == "level_1" and res["image_size"] == [320, 240] and res["n_views_used"] >= 7
    assert res["saved_to"] == str(out) and set(res["fx"]) == {"est", "true", "err", "abs_err", "rel_err"}
    assert abs(res["fx"]["rel_err"]) < 0.02 and len(res["dist"]) == 5
    text = out.read_text()
    assert text.startswith(
        f"# Produced by: marl-land calibrate --camera level_1 --views 8 --seed 3 --save {out}"
    )
    np.testing.assert_allclose(Calibration.from_yaml(out).K, res["K"])
    report = calibrate_job.format_report(res)
    assert "RMS reprojection error" in report and "fx:" in report and "cy:" in report


def test_job_unknown_camera_names_the_allowed_ones() -> None:
    with pytest.raises(ValueError, match="unknown camera 'level_3'; allowed: level_1, level_2"):
        calibrate_job.run(camera="level_3")


@pytest.mark.parametrize("drone", DRONES)
def test_shipped_calibrations_load_and_match_the_simulated_cameras(world_spec, drone: str) -> None:
    path = assets.data_dir("agents") / "calibration" / f"paper_lab_{drone}.yaml"
    assert path.read_text().startswith(f"# Produced by: marl-land calibrate --camera {drone} --views 20")
    cal = Calibration.from_yaml(path)
    true = _render_intrinsics(world_spec.drones[drone].camera)
    assert cal.camera == drone and cal.image_size == true.size and cal.n_views >= 18
    err = errors_vs_truth(cal, true.K)
    assert abs(err["fx"]["rel_err"]) < 0.01 and abs(err["fy"]["rel_err"]) < 0.01
