"""Camera and drone pose from detected AprilTag corners (``s p = K [R | t] P_w``, OpenCV solvePnP).

Frames: world ENU (z up), metres, radians; body FLU; camera OpenCV (x right, y down, z forward); pixels in
the OpenCV convention (pixel (0, 0) is the centre of the top-left pixel), as :class:`TagDetection` gives
them. ``T_a_b`` maps frame-b coordinates to frame a.

Solvers:

* one tag: ``SOLVEPNP_IPPE_SQUARE`` in the tag's own frame. A single planar square has two poses that
  explain its corners almost equally well (the classic flip ambiguity, acute for small or far tags);
  both are computed and the one closer in attitude to a prior fix is kept, or else the one with the
  lower reprojection error. Then ``solvePnPRefineLM``, kept only if it stays with the chosen solution.
* several tags: ``SOLVEPNP_SQPNP`` (globally optimal, needs no initial guess, fine with the planar
  board) on all corners in world coordinates, then ``solvePnPRefineLM``; or, with ``ransac=True``,
  ``solvePnPRansac`` (AP3P samples) first to pick the inlier corners, then SQPnP and LM on those, so that
  a misdetected tag or corner does not drag the fix.

The camera pose becomes the drone's through the extrinsic: ``T_world_body = T_world_camera @
inv(T_body_camera)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from marl_land.geometry import (
    finite_array,
    invert_pose,
    matrix_to_rpy,
    pose,
    rotation_angle,
    tag_corners_local,
)

__all__ = ["NO_FIX", "Localizer", "PoseFix"]

# IPPE_SQUARE wants the square's corners as (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2) (OpenCV's
# SolvePnPMethod docs): top-left, top-right, bottom-right, bottom-left, i.e. the documented
# (BL, BR, TR, TL) order reversed.
_IPPE_ORDER = [3, 2, 1, 0]

SUSPECT_RMSE_PX = 0.5
"""A multi-tag SQPnP solution fitting worse than this (RMS, pixels) is checked against IPPE's planar
solutions, which replace it when they fit at least twice as well (a wrong basin)."""
# solvePnPRefineLM's default stop (20 iterations, FLT_EPSILON change) leaves SQPnP's own ~1e-3 m slack
# in some wide-angle views; a tighter stop costs a few more iterations on 24 points.
_LM_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-12)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class PoseFix:
    """The drone's pose from one image's tags, or the absence of one (``ok=False``, see ``reason``).

    Attributes:
        ok: Whether this is a fix; when False the arrays are NaN and the counts are what was available.
        position: (3,) body origin in the world, metres.
        rotation: (3, 3) body -> world rotation.
        rpy: (3,) roll, pitch, yaw of ``rotation``, radians (extrinsic x-y-z, as PyBullet).
        yaw: ``rpy[2]``, radians (heading of body +x from world +x, counter-clockwise).
        reprojection_rmse_px: RMS distance between the detected corners (RANSAC inliers) and the
            reprojected tag map, pixels.
        n_points: Corners used by the final solution.
        n_tags: Known tags among the detections.
        method: Solver path: ``"ippe_square+lm"`` (or ``"ippe_square"`` when the refinement was not
            kept), ``"sqpnp+lm"`` or ``"ransac+sqpnp+lm"``; ``""`` if no fix.
        T_world_camera: (4, 4) camera (optical frame) pose in the world.
        tag_ids: Ids of the tags used.
        reason: Why there is no fix (``""`` when ``ok``).
    """

    ok: bool
    position: np.ndarray
    rotation: np.ndarray
    rpy: np.ndarray
    yaw: float
    reprojection_rmse_px: float
    n_points: int
    n_tags: int
    method: str
    T_world_camera: np.ndarray
    tag_ids: tuple[int, ...] = ()
    reason: str = ""

    def __post_init__(self) -> None:
        for name in ("position", "rotation", "rpy", "T_world_camera"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def T_world_body(self) -> np.ndarray:
        """(4, 4) body pose in the world (NaN when there is no fix)."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, self.position
        return T

    @classmethod
    def failure(cls, reason: str, n_points: int = 0, n_tags: int = 0) -> PoseFix:
        """A "no fix" value saying why."""
        nan3, nan33 = np.full(3, np.nan), np.full((3, 3), np.nan)
        return cls(
            ok=False,
            position=nan3,
            rotation=nan33,
            rpy=nan3,
            yaw=math.nan,
            reprojection_rmse_px=math.nan,
            n_points=n_points,
            n_tags=n_tags,
            method="",
            T_world_camera=np.full((4, 4), np.nan),
            reason=reason,
        )


#: A generic "no fix" value (``ok=False``), e.g. the prior before the first fix.
NO_FIX: PoseFix = PoseFix.failure("no fix yet")


def _square_frame(tag_id: int, corners: np.ndarray) -> tuple[float, np.ndarray]:
    """Edge length and ``T_world_tag`` of a tag from its 4 world corners (documented order)."""
    size = float(np.linalg.norm(corners[1] - corners[0]))
    if not size > 1e-9:
        raise ValueError(f"tag_map[{tag_id}]: degenerate corners")
    x = (corners[1] - corners[0]) / size
    y = corners[3] - corners[0]
    y = y - x * float(x @ y)
    y /= np.linalg.norm(y)
    T = pose(np.column_stack([x, y, np.cross(x, y)]), corners.mean(axis=0))
    rebuilt = tag_corners_local(size) @ T[:3, :3].T + T[:3, 3]
    if np.abs(rebuilt - corners).max() > 1e-6 * max(1.0, size):
        raise ValueError(
            f"tag_map[{tag_id}] is not a square with corners in the documented order "
            "(bottom-left, bottom-right, top-right, top-left of the tag)"
        )
    return size, T


class Localizer:
    """Drone pose from AprilTag detections and a map of where the tags are.

    Args:
        K: 3x3 camera matrix of the images the detections come from, pixels.
        dist: OpenCV distortion coefficients (4, 5, 8, 12 or 14 numbers), or None for none.
        T_body_camera: 4x4 pose of the camera's optical frame in the body frame, metres.
        tag_map: ``{id: (4, 3)}`` world corners of each known tag, metres, in the order of
            :func:`marl_land.geometry.tag_corners_local` (see :func:`marl_land.geometry.tag_map`).
        min_tags: Fewest known tags for a fix.
        ransac: Use ``solvePnPRansac`` with several tags (robust to outlier corners).
        ransac_reprojection_px: RANSAC inlier threshold, pixels.
        ransac_iterations, ransac_confidence: RANSAC parameters.
        max_rmse_px: Reject a solution whose reprojection RMS error exceeds this (pixels); None: never.
    """

    def __init__(
        self,
        K: np.ndarray,
        dist: np.ndarray | None,
        T_body_camera: np.ndarray,
        tag_map: Mapping[int, np.ndarray],
        min_tags: int = 1,
        ransac: bool = False,
        ransac_reprojection_px: float = 3.0,
        ransac_iterations: int = 200,
        ransac_confidence: float = 0.999,
        max_rmse_px: float | None = 5.0,
    ) -> None:
        self.K = finite_array("K", K, (3, 3))
        if not (self.K[0, 0] > 0 and self.K[1, 1] > 0 and np.allclose(self.K[2], [0.0, 0.0, 1.0])):
            raise ValueError("K must be a camera matrix: fx, fy > 0 and last row 0 0 1")
        if dist is None:
            self.dist = np.zeros(5)
        else:
            d = np.asarray(dist, dtype=np.float64).ravel()
            if d.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(d)):
                raise ValueError(f"dist must be 4, 5, 8, 12 or 14 finite coefficients, got {d.size}")
            self.dist = d
        T = finite_array("T_body_camera", T_body_camera, (4, 4))
        R = T[:3, :3]
        if not (np.allclose(T[3], [0, 0, 0, 1]) and np.allclose(R.T @ R, np.eye(3), atol=1e-6)):
            raise ValueError(
                "T_body_camera must be a rigid transform (orthonormal rotation, last row 0 0 0 1)"
            )
        if np.linalg.det(R) < 0:
            raise ValueError("T_body_camera must be a proper rotation (det +1), not a reflection")
        self.T_body_camera = T
        self._T_camera_body = invert_pose(T)
        if not isinstance(tag_map, Mapping) or not tag_map:
            raise ValueError("tag_map must be a non-empty mapping {id: (4, 3) world corners}")
        self.tag_map: dict[int, np.ndarray] = {}
        self._squares: dict[int, tuple[float, np.ndarray]] = {}
        for tag_id, corners in tag_map.items():
            if isinstance(tag_id, bool) or not isinstance(tag_id, (int, np.integer)):
                raise ValueError(f"tag_map keys must be integer tag ids, got {tag_id!r}")
            c = finite_array(f"tag_map[{tag_id}]", corners, (4, 3))
            self.tag_map[int(tag_id)] = c
            self._squares[int(tag_id)] = _square_frame(int(tag_id), c)
        if isinstance(min_tags, bool) or not isinstance(min_tags, (int, np.integer)) or min_tags < 1:
            raise ValueError(f"min_tags must be an integer >= 1, got {min_tags!r}")
        self.min_tags = int(min_tags)
        self.ransac = bool(ransac)
        self.ransac_reprojection_px = float(ransac_reprojection_px)
        if not (math.isfinite(self.ransac_reprojection_px) and self.ransac_reprojection_px > 0):
            raise ValueError(f"ransac_reprojection_px must be positive, got {ransac_reprojection_px!r}")
        if (
            isinstance(ransac_iterations, bool)
            or not isinstance(ransac_iterations, int)
            or ransac_iterations < 1
        ):
            raise ValueError(f"ransac_iterations must be a positive integer, got {ransac_iterations!r}")
        self.ransac_iterations = ransac_iterations
        if not 0.0 < float(ransac_confidence) < 1.0:
            raise ValueError(f"ransac_confidence must be in (0, 1), got {ransac_confidence!r}")
        self.ransac_confidence = float(ransac_confidence)
        if max_rmse_px is not None and not (math.isfinite(float(max_rmse_px)) and float(max_rmse_px) > 0):
            raise ValueError(f"max_rmse_px must be positive or None, got {max_rmse_px!r}")
        self.max_rmse_px = None if max_rmse_px is None else float(max_rmse_px)

    # ------------------------------------------------------------------------------------------ public
    def locate(self, detections: Iterable[object], prior: PoseFix | None = None) -> PoseFix:
        """The drone pose from one image's detections.

        Args:
            detections: :class:`~marl_land.perception.apriltag.TagDetection` (or any objects with ``id``
                and (4, 2) ``corners`` in the documented order, OpenCV pixels). Unknown ids are ignored;
                an id detected twice is ambiguous and ignored too.
            prior: A recent fix (e.g. the previous frame's) to resolve the single-tag ambiguity;
                ignored when None or not ``ok``.

        Returns:
            A :class:`PoseFix`; ``ok=False`` with a ``reason`` when there is none.

        Raises:
            ValueError: ``detections`` is not an iterable of objects with an integer ``id`` and finite
                (4, 2) ``corners``, or ``prior`` is not a PoseFix.
        """
        if prior is not None and not isinstance(prior, PoseFix):
            raise ValueError(f"prior must be a PoseFix or None, got {type(prior).__name__}")
        observed = self._parse(detections)
        counts: dict[int, int] = {}
        for tag_id, _ in observed:
            counts[tag_id] = counts.get(tag_id, 0) + 1
        known = sorted(
            ((i, c) for i, c in observed if i in self.tag_map and counts[i] == 1), key=lambda ic: ic[0]
        )
        if len(known) < self.min_tags or not known:
            why = "no known tag detected" if not known else f"{len(known)} known tags, need {self.min_tags}"
            return PoseFix.failure(why, 4 * len(known), len(known))
        ids = tuple(i for i, _ in known)
        obj = np.concatenate([self.tag_map[i] for i in ids])
        img = np.concatenate([c for _, c in known])
        try:
            if len(known) == 1:
                rvec, tvec, inliers, method = self._single(ids[0], img, prior)
            else:
                rvec, tvec, inliers, method = self._multi(obj, img)
        except cv2.error as exc:  # degenerate input (e.g. all corners on a line)
            return PoseFix.failure(
                f"solvePnP failed: {str(exc).strip().splitlines()[-1]}", len(img), len(ids)
            )
        if rvec is None or tvec is None:  # both or neither
            return PoseFix.failure(method, len(img), len(ids))
        proj, _ = cv2.projectPoints(obj[inliers], rvec, tvec, self.K, self.dist)
        rmse = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img[inliers]) ** 2, axis=1))))
        if self.max_rmse_px is not None and not rmse <= self.max_rmse_px:
            return PoseFix.failure(
                f"reprojection RMS error {rmse:.2f} px exceeds max_rmse_px {self.max_rmse_px}",
                len(inliers),
                len(ids),
            )
        T_world_camera = invert_pose(pose(cv2.Rodrigues(rvec)[0], tvec.ravel()))
        return self._fix(T_world_camera, rmse, len(inliers), len(ids), method, ids)

    # --------------------------------------------------------------------------------------- internals
    @staticmethod
    def _parse(detections: Iterable[object]) -> list[tuple[int, np.ndarray]]:
        if isinstance(detections, (str, bytes, np.ndarray)) or not isinstance(detections, Iterable):
            raise ValueError(
                f"detections must be an iterable of tag detections, got {type(detections).__name__}"
            )
        out = []
        for k, d in enumerate(detections):
            tag_id, corners = getattr(d, "id", None), getattr(d, "corners", None)
            if isinstance(tag_id, bool) or not isinstance(tag_id, (int, np.integer)) or corners is None:
                raise ValueError(
                    f"detections[{k}] must have an integer id and corners, got {type(d).__name__}"
                )
            out.append((int(tag_id), finite_array(f"detections[{k}].corners", corners, (4, 2))))
        return out

    def _fix(
        self,
        T_world_camera: np.ndarray,
        rmse: float,
        n_points: int,
        n_tags: int,
        method: str,
        ids: tuple[int, ...],
    ) -> PoseFix:
        T_world_body = T_world_camera @ self._T_camera_body
        rpy = matrix_to_rpy(T_world_body[:3, :3])
        return PoseFix(
            ok=True,
            position=T_world_body[:3, 3],
            rotation=T_world_body[:3, :3],
            rpy=rpy,
            yaw=float(rpy[2]),
            reprojection_rmse_px=rmse,
            n_points=n_points,
            n_tags=n_tags,
            method=method,
            T_world_camera=T_world_camera,
            tag_ids=ids,
        )

    def _single(
        self, tag_id: int, img: np.ndarray, prior: PoseFix | None
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray, str]:
        """IPPE_SQUARE in the tag frame; returns the pose of the WORLD frame in the camera (rvec, tvec)."""
        size, T_world_tag = self._squares[tag_id]
        local = tag_corners_local(size)[_IPPE_ORDER]
        n, rvecs, tvecs, errors = cv2.solvePnPGeneric(
            local, img[_IPPE_ORDER], self.K, self.dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        if n == 0:
            return None, None, np.arange(4), "IPPE_SQUARE found no solution"
        # Each candidate as T_camera_world, so that both paths end in world coordinates.
        T_tag_world = invert_pose(T_world_tag)
        cands = [
            pose(cv2.Rodrigues(r)[0], t.ravel()) @ T_tag_world for r, t in zip(rvecs, tvecs, strict=True)
        ]
        if prior is not None and prior.ok:
            # The flip ambiguity is a rotation of the tag; the prior's attitude tells the two apart.
            def attitude_gap(T_camera_world: np.ndarray) -> float:
                R_world_body = (invert_pose(T_camera_world) @ self._T_camera_body)[:3, :3]
                return rotation_angle(R_world_body, prior.rotation)

            k = min(range(len(cands)), key=lambda i: attitude_gap(cands[i]))
        else:
            k = int(np.argmin(np.asarray(errors).ravel()))
        best = cands[k]
        obj = self.tag_map[tag_id]
        rvec, tvec = cv2.Rodrigues(best[:3, :3])[0], best[:3, 3].reshape(3, 1)
        rvec_lm, tvec_lm = cv2.solvePnPRefineLM(
            obj, img, self.K, self.dist, rvec.copy(), tvec.copy(), _LM_CRITERIA
        )
        # LM lowers the reprojection error (~10 % smaller pose errors on noisy corners), but from the
        # worse-fitting IPPE solution it can slide into the other one's basin, undoing the choice: keep
        # the refinement only if it stays nearer the chosen candidate.
        R_lm = cv2.Rodrigues(rvec_lm)[0]
        if all(rotation_angle(R_lm, best[:3, :3]) <= rotation_angle(R_lm, c[:3, :3]) for c in cands):
            return rvec_lm, tvec_lm, np.arange(4), "ippe_square+lm"
        return rvec, tvec, np.arange(4), "ippe_square"

    def _multi(
        self, obj: np.ndarray, img: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray, str]:
        inliers = np.arange(len(obj))
        method = "sqpnp+lm"
        if self.ransac:
            ok, _, _, inl = cv2.solvePnPRansac(
                obj,
                img,
                self.K,
                self.dist,
                iterationsCount=self.ransac_iterations,
                reprojectionError=self.ransac_reprojection_px,
                confidence=self.ransac_confidence,
                # AP3P minimal samples (4 points): with any other flag OpenCV samples 5 points for EPnP,
                # which on our coplanar corners seen obliquely misses the consensus (16 of 300 exact,
                # noise-free random views ended with under half the inliers; none with AP3P).
                flags=cv2.SOLVEPNP_AP3P,
            )
            if not ok or inl is None or len(inl) < 6:
                return None, None, inliers, "RANSAC found no consensus"
            # Only the inlier set is kept: the pose OpenCV returns with it comes from EPnP on the inliers,
            # which the same oblique views spoil (7 px RMS on exact data) beyond what LM repairs.
            inliers = np.sort(inl.ravel())
            method = "ransac+sqpnp+lm"
        ok, rvec, tvec = cv2.solvePnP(obj[inliers], img[inliers], self.K, self.dist, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            return None, None, inliers, "SQPnP found no solution"
        rvec, tvec = cv2.solvePnPRefineLM(
            obj[inliers], img[inliers], self.K, self.dist, rvec, tvec, _LM_CRITERIA
        )
        rmse = self._rmse(obj[inliers], img[inliers], rvec, tvec)
        if rmse > SUSPECT_RMSE_PX:
            # SQPnP can settle in the wrong basin for a planar board seen at a grazing angle (exact,
            # noise-free views: 6 px RMS in one of some 10^4, 1.2 px on a 120 deg lens, 5 m off); IPPE
            # solves the planar case in closed form and gives both of its solutions. Taken only when it
            # fits at least twice as well, so a fix SQPnP gets right (IPPE then finds the same minimum)
            # stays bit for bit the same.
            better = self._planar(obj[inliers], img[inliers])
            if better is not None and self._rmse(obj[inliers], img[inliers], *better) < 0.5 * rmse:
                rvec, tvec = better
                method = method.replace("sqpnp", "ippe")
        return rvec, tvec, inliers, method

    def _rmse(self, obj: np.ndarray, img: np.ndarray, rvec: np.ndarray, tvec: np.ndarray) -> float:
        proj, _ = cv2.projectPoints(obj, rvec, tvec, self.K, self.dist)
        return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))

    def _planar(self, obj: np.ndarray, img: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The better of IPPE's two solutions, refined by LM, for coplanar ``obj``; None if not coplanar."""
        centred = obj - obj.mean(axis=0)
        if np.linalg.svd(centred, compute_uv=False)[-1] > 1e-6 * max(1.0, float(np.abs(centred).max())):
            return None
        try:
            n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, self.K, self.dist, flags=cv2.SOLVEPNP_IPPE)
        except cv2.error:
            return None
        refined = [
            cv2.solvePnPRefineLM(obj, img, self.K, self.dist, r.copy(), t.copy(), _LM_CRITERIA)
            for r, t in zip(rvecs[:n], tvecs[:n], strict=True)
        ]
        return min(refined, key=lambda rt: self._rmse(obj, img, *rt)) if refined else None
