"""Localizer: exact recovery from projected tag maps, rendered paper-lab frames, outliers, bad input."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pybullet as p
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from marl_land import geometry as g
from marl_land.bench.perception import pnp_figures
from marl_land.config import load_world
from marl_land.perception import NO_FIX, Localizer, PoseFix, TagDetection, TagDetector
from marl_land.sim.camera import Intrinsics, look_at
from marl_land.sim.world import World

SPEC = load_world("paper_lab")
BOARD = g.tag_map(SPEC)
T_BODY_CAMERA = g.camera_mount(SPEC.drones["level_2"].camera)
BOARD_CENTRE = np.array([0.0, 4.5, 1.1])
# Distortion-free cameras: the render K, the nominal Tello K, non-square pixels off-centre, a wide lens.
KS = [
    g.render_K(SPEC.drones["level_2"].camera)[0],
    g.nominal_K(SPEC.drones["level_2"].camera)[0],
    np.array([[700.0, 0.0, 300.0], [0.0, 650.0, 260.0], [0.0, 0.0, 1.0]]),
    Intrinsics.from_fov(640, 480, 120.0).K,
]
EXACT = settings(max_examples=40, deadline=None)


def detections_from(T_world_camera: np.ndarray, K: np.ndarray, ids=None) -> list[TagDetection]:
    """Exact projections (cv2.projectPoints) of the board tags, as detections in the documented order."""
    T_cw = g.invert_pose(T_world_camera)
    rvec = cv2.Rodrigues(T_cw[:3, :3])[0]
    out = []
    for tag_id in sorted(BOARD) if ids is None else ids:
        uv, _ = cv2.projectPoints(BOARD[tag_id], rvec, T_cw[:3, 3], K, None)
        uv = uv.reshape(4, 2)
        out.append(TagDetection(tag_id, uv, uv.mean(axis=0), 0, math.nan))
    return out


def random_body_pose(rng: np.random.Generator, r_range=(0.8, 6.0)) -> np.ndarray:
    """T_world_body of a front camera somewhere in front of the board, looking roughly at it."""
    r, bearing = rng.uniform(*r_range), math.radians(rng.uniform(-50, 50))
    eye = BOARD_CENTRE + [r * math.sin(bearing), -r * math.cos(bearing), rng.uniform(-0.8, 1.2)]
    target = BOARD_CENTRE + [rng.uniform(-0.5, 0.5), 0.0, rng.uniform(-0.3, 0.3)]
    roll = np.eye(4)
    roll[:3, :3] = g.rpy_to_matrix((0.0, 0.0, rng.uniform(-0.4, 0.4)))  # about the optical axis
    return look_at(eye, target) @ roll @ g.invert_pose(T_BODY_CAMERA)


def assert_pose(
    fix: PoseFix, T_world_body: np.ndarray, tol: float, mount: np.ndarray = T_BODY_CAMERA
) -> None:
    assert fix.ok, fix.reason
    np.testing.assert_allclose(fix.position, T_world_body[:3, 3], atol=tol)
    assert g.rotation_angle(fix.rotation, T_world_body[:3, :3]) < tol
    np.testing.assert_allclose(fix.T_world_body, T_world_body, atol=tol)
    np.testing.assert_allclose(fix.T_world_camera, T_world_body @ mount, atol=tol)
    np.testing.assert_allclose(fix.rpy, g.matrix_to_rpy(fix.rotation))
    assert fix.yaw == fix.rpy[2]


# ---------------------------------------------------------------------------------------- exact data
@EXACT
@given(st.integers(0, 2**32 - 1), st.sampled_from(range(len(KS))))
@example(seed=43664, k=2)  # a grazing view where SQPnP settles at 6 px RMS: IPPE recovers it
@example(seed=306764, k=3)  # SQPnP's wrong basin at only 1.2 px RMS on the 120 deg lens, 5 m off
def test_all_tags_exact_projections_recover_the_pose(seed: int, k: int) -> None:
    T = random_body_pose(np.random.default_rng(seed))
    fix = Localizer(KS[k], None, T_BODY_CAMERA, BOARD).locate(detections_from(T @ T_BODY_CAMERA, KS[k]))
    assert_pose(fix, T, 1e-6)
    assert (fix.n_tags, fix.n_points, fix.tag_ids) == (6, 24, (0, 1, 2, 3, 4, 5))
    assert fix.method in ("sqpnp+lm", "ippe+lm")
    assert fix.reprojection_rmse_px < 1e-6


@EXACT
@given(st.integers(0, 2**32 - 1), st.sampled_from(range(len(KS))), st.sampled_from(sorted(BOARD)))
def test_single_tag_ippe_recovers_the_pose(seed: int, k: int, tag_id: int) -> None:
    T = random_body_pose(np.random.default_rng(seed), r_range=(0.5, 3.0))
    fix = Localizer(KS[k], None, T_BODY_CAMERA, BOARD).locate(
        detections_from(T @ T_BODY_CAMERA, KS[k], [tag_id])
    )
    assert_pose(fix, T, 1e-6)
    assert (fix.n_tags, fix.n_points, fix.tag_ids) == (1, 4, (tag_id,))
    assert fix.method.startswith("ippe_square")


@EXACT
@given(st.integers(0, 2**32 - 1), st.sampled_from(range(len(KS))))
@example(seed=1592881, k=0)  # SQPnP on the inliers settles in the wrong basin: IPPE recovers it
def test_ransac_on_exact_data_and_a_random_mount(seed: int, k: int) -> None:
    rng = np.random.default_rng(seed)
    mount = g.pose(g.rpy_to_matrix(rng.uniform(-0.3, 0.3, 3)) @ g.MOUNT_TO_OPTICAL, rng.uniform(-0.1, 0.1, 3))
    # random_body_pose aims the paper-lab camera; re-express the body for the other mount.
    T = random_body_pose(rng) @ T_BODY_CAMERA @ g.invert_pose(mount)
    fix = Localizer(KS[k], None, mount, BOARD, ransac=True).locate(detections_from(T @ mount, KS[k]))
    assert_pose(fix, T, 1e-6, mount)
    assert fix.method in ("ransac+sqpnp+lm", "ransac+ippe+lm") and fix.n_points == 24


def test_prior_picks_between_the_two_single_tag_solutions() -> None:
    """A far, nearly frontal tag: IPPE's second solution is a mirror-like flip; a prior selects it."""
    loc = Localizer(KS[0], None, T_BODY_CAMERA, BOARD)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(10):
        T = random_body_pose(rng, r_range=(2.0, 4.0))
        dets = detections_from(T @ T_BODY_CAMERA, KS[0], [1])
        # The two IPPE solutions, as body poses.
        size, T_world_tag = loc._squares[1]
        order = [3, 2, 1, 0]
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            g.tag_corners_local(size)[order],
            dets[0].corners[order],
            KS[0],
            None,
            flags=cv2.SOLVEPNP_IPPE_SQUARE,
        )
        bodies = [
            T_world_tag @ g.invert_pose(g.pose(cv2.Rodrigues(r)[0], t.ravel())) @ g.invert_pose(T_BODY_CAMERA)
            for r, t in zip(rvecs, tvecs, strict=True)
        ]
        wrong = max(bodies, key=lambda B: g.rotation_angle(B[:3, :3], T[:3, :3]))
        if g.rotation_angle(wrong[:3, :3], T[:3, :3]) < math.radians(3.0):
            continue
        truth_prior = loc.locate(dets)
        assert_pose(truth_prior, T, 1e-6)
        assert_pose(loc.locate(dets, prior=truth_prior), T, 1e-6)
        rpy = g.matrix_to_rpy(wrong[:3, :3])
        wrong_prior = PoseFix(
            True, wrong[:3, 3], wrong[:3, :3], rpy, rpy[2], 0.0, 4, 1, "test", wrong @ T_BODY_CAMERA
        )
        flipped = loc.locate(dets, prior=wrong_prior)
        assert flipped.ok
        assert g.rotation_angle(flipped.rotation, wrong[:3, :3]) < g.rotation_angle(
            flipped.rotation, T[:3, :3]
        )
        assert loc.locate(dets, prior=NO_FIX).ok  # a failed prior is ignored
        checked += 1
    assert checked >= 5


# ------------------------------------------------------------------------------------ rendered frames
def _view(r: float, bearing_deg: float, z: float, yaw_off_deg: float, roll_deg: float, pitch_deg: float):
    b = math.radians(bearing_deg)
    x, y = r * math.sin(b), 4.5 - r * math.cos(b)
    yaw = math.atan2(4.5 - y, -x) + math.radians(yaw_off_deg)
    return (x, y, z), (math.radians(roll_deg), math.radians(pitch_deg), yaw)


_L2_START = SPEC.drones["level_2"].start
START = ((_L2_START.position[0], _L2_START.position[1], 1.0), (0.0, 0.0, _L2_START.yaw))  # hovering at 1 m
VIEWS = {"1.2m": _view(1.2, 0, 1.1, 0, 0, 0), "1.5m": _view(1.5, 10, 1.0, 3, 2, -2),
         "2.5m": _view(2.5, -25, 0.9, 5, 3, 3), "3.5m": _view(3.5, 30, 1.3, -5, 2, -3)}  # fmt: skip


@pytest.fixture(scope="module")
def frames() -> dict[str, tuple[np.ndarray, list[TagDetection], np.ndarray]]:
    """name -> (true T_world_body, pupil detections, render K) of Level II's camera in the paper lab."""
    out = {}
    detector = TagDetector("pupil")
    with World("paper_lab") as world:
        quad, cam = world.drones["level_2"], world.cameras["level_2"]
        for name, (position, rpy) in {"start": START, **VIEWS}.items():
            p.resetBasePositionAndOrientation(
                quad.body_id, position, p.getQuaternionFromEuler(rpy), physicsClientId=world.client
            )
            quad.read_state()
            T = world.T_world_body("level_2")
            out[name] = (T, detector.detect(world.render_camera("level_2")), cam.render_intrinsics.K)
    return out


def _errors(fix: PoseFix, T: np.ndarray) -> tuple[float, float]:
    yaw_err = (fix.yaw - g.matrix_to_rpy(T[:3, :3])[2] + math.pi) % (2 * math.pi) - math.pi
    return float(np.linalg.norm(fix.position - T[:3, 3])), abs(math.degrees(yaw_err))


@pytest.mark.parametrize("view", list(VIEWS))
def test_rendered_views_within_3_cm_and_1_deg(frames, view: str) -> None:
    T, dets, K = frames[view]
    fix = Localizer(K, None, T_BODY_CAMERA, BOARD).locate(dets)
    assert fix.ok and fix.n_tags == 6 and fix.reprojection_rmse_px < 1.0
    pos_err, yaw_err = _errors(fix, T)
    assert pos_err < 0.03 and yaw_err < 1.0


def test_rendered_start_pose(frames) -> None:
    """Level II's start pose (hovering 1 m above its start point, 3.0 m from the board, facing it).

    The paper lab's start is 3.0 m from the board for this: at 4.5 m the 480x360 render makes the tags
    23 px wide, TinyRenderer does not anti-alias (edges parallel to the pixel grid quantise to whole pixels,
    corner errors up to 0.6 px), and the lateral/yaw trade-off of a board subtending 16 deg turned that
    into 9.3 cm and 1.1 deg.
    """
    T, dets, K = frames["start"]
    fix = Localizer(K, None, T_BODY_CAMERA, BOARD).locate(dets)
    assert fix.ok and fix.n_tags == 6 and fix.reprojection_rmse_px < 1.0
    pos_err, yaw_err = _errors(fix, T)
    assert pos_err < 0.03 and yaw_err < 1.0


def test_outlier_corners_need_ransac(frames) -> None:
    T, dets, K = frames["2.5m"]
    # Tag 4 reported with its corners one step out of order (a decoding of the wrong rotation).
    bad = [
        TagDetection(d.id, np.roll(d.corners, 1, axis=0), d.center, 0, math.nan) if d.id == 4 else d
        for d in dets
    ]
    plain = Localizer(K, None, T_BODY_CAMERA, BOARD, max_rmse_px=None).locate(bad)
    assert _errors(plain, T)[0] > 0.05
    assert not Localizer(K, None, T_BODY_CAMERA, BOARD).locate(bad).ok  # rejected by max_rmse_px
    fix = Localizer(K, None, T_BODY_CAMERA, BOARD, ransac=True).locate(bad)
    assert fix.ok and fix.method == "ransac+sqpnp+lm" and fix.n_points == 20
    pos_err, yaw_err = _errors(fix, T)
    assert pos_err < 0.03 and yaw_err < 1.0


def test_single_rendered_tag_with_the_render_k(frames) -> None:
    T, dets, K = frames["1.2m"]
    fix = Localizer(K, None, T_BODY_CAMERA, {4: BOARD[4]}).locate(dets)
    assert fix.ok and fix.n_tags == 1 and fix.method.startswith("ippe_square")
    assert _errors(fix, T)[0] < 0.05


# ------------------------------------------------------------------------------------------ no fixes
def test_too_few_or_unknown_tags_give_no_fix(frames) -> None:
    T, dets, K = frames["1.5m"]
    loc = Localizer(K, None, T_BODY_CAMERA, BOARD, min_tags=2)
    one = loc.locate(dets[:1])
    assert not one.ok and "need 2" in one.reason and one.n_tags == 1
    assert np.all(np.isnan(one.position)) and math.isnan(one.yaw)
    unknown = Localizer(K, None, T_BODY_CAMERA, {7: BOARD[0]}).locate(dets)
    assert not unknown.ok and "no known tag" in unknown.reason
    assert not loc.locate([]).ok
    # An id seen twice is ambiguous and dropped; the rest still fixes.
    twice = [dets[0], dets[0], *dets[1:3]]
    fix = loc.locate(twice)
    assert fix.ok and fix.tag_ids == (dets[1].id, dets[2].id)


def test_no_fix_value() -> None:
    assert not NO_FIX.ok and NO_FIX.reason
    assert np.all(np.isnan(NO_FIX.T_world_body[:3]))
    with pytest.raises(ValueError):
        NO_FIX.position[0] = 0.0  # read-only


# ------------------------------------------------------------------------------------------- bad input
def _square() -> dict[int, np.ndarray]:
    return {0: BOARD[0]}


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"K": np.eye(2)}, "K"),
        ({"K": np.diag([-1.0, 1.0, 1.0])}, "K"),
        ({"K": np.full((3, 3), np.nan)}, "K"),
        ({"dist": np.zeros(3)}, "dist"),
        ({"T_body_camera": np.eye(3)}, "T_body_camera"),
        ({"T_body_camera": np.diag([2.0, 1.0, 1.0, 1.0])}, "T_body_camera"),
        ({"T_body_camera": np.diag([-1.0, 1.0, 1.0, 1.0])}, "T_body_camera"),
        ({"tag_map": {}}, "tag_map"),
        ({"tag_map": {0: np.zeros((3, 3))}}, "tag_map"),
        ({"tag_map": {0: BOARD[0][[0, 2, 1, 3]]}}, "tag_map"),  # crossed, not a square in order
        ({"tag_map": {0: BOARD[0] * [1.0, 1.0, 2.0]}}, "tag_map"),  # a rectangle
        ({"tag_map": {"a": BOARD[0]}}, "tag_map"),
        ({"min_tags": 0}, "min_tags"),
        ({"ransac_reprojection_px": 0.0}, "ransac_reprojection_px"),
        ({"max_rmse_px": -1.0}, "max_rmse_px"),
    ],
)
def test_bad_localizer_arguments(kwargs: dict, field: str) -> None:
    args = {"K": KS[0], "dist": None, "T_body_camera": T_BODY_CAMERA, "tag_map": _square(), **kwargs}
    with pytest.raises(ValueError, match=field):
        Localizer(**args)


class _Fake:
    def __init__(self, id, corners) -> None:  # noqa: A002 - mirrors TagDetection's field
        self.id, self.corners = id, corners


@pytest.mark.parametrize(
    ("detections", "prior", "message"),
    [
        (None, None, "iterable"),
        (np.zeros((4, 2)), None, "iterable"),
        ([object()], None, r"detections\[0\]"),
        ([_Fake(0, np.zeros((3, 2)))], None, "corners"),
        ([_Fake(0, np.full((4, 2), np.nan))], None, "corners"),
        ([_Fake("0", np.zeros((4, 2)))], None, "id"),
        ([], "not a fix", "prior"),
    ],
)
def test_bad_locate_input(detections, prior, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Localizer(KS[0], None, T_BODY_CAMERA, _square()).locate(detections, prior=prior)


def test_pnp_figures_runs_on_a_few_views() -> None:
    # The benchmark proper is 200 views (python -m marl_land.bench.perception); this only checks its shape.
    out = pnp_figures(n_views=4, seed=1)
    assert out["n_views"] == 4 and out["K"] == "true render K" and out["image_size"] == [480, 360]
    assert set(out["pnp_position_error_m"]) == {"median", "p95"} and set(out["pnp_yaw_error_deg"]) == {
        "median",
        "p95",
    }
    assert list(out["detection_rate_by_range"]) == ["1-2 m", "2-3 m", "3-4 m"]
    assert sum(b["views"] for b in out["detection_rate_by_range"].values()) == 4
    assert out["fix_rate"] == 1.0 and out["pnp_position_error_m"]["median"] < 0.05
    assert pnp_figures(n_views=1, K=KS[0])["K"] == "given K"
