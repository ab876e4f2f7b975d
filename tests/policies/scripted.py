"""Synthetic flights for the Level II rules' tests: a scripted detector, observations at the control rate,
ideal boxes of Level I seen from a hover point."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from marl_land.geometry import pose, rpy_to_matrix
from marl_land.policies.base import Policy
from marl_land.policies.lander import LanderSpec
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.tracking_lander import TrackingLander, TrackingLanderParams

DT = 1.0 / 48.0


CAMERA_PERIOD = 1.0 / 30.0


HOVER = (0.6, 1.5, 0.7)  # Level II hovering at its start, facing the board (+y)


class ScriptedDetector:
    """A fake detector: returns ``self.boxes`` (a list of (box, confidence)) and counts its calls."""

    def __init__(self) -> None:
        self.boxes: list[tuple[np.ndarray, float]] = []
        self.calls = 0

    def __call__(self, image: np.ndarray) -> list[tuple[np.ndarray, float]]:
        assert image.dtype == np.uint8 and image.shape == (360, 480, 3)
        self.calls += 1
        return [(np.asarray(b, dtype=np.float32), c) for b, c in self.boxes]


class Feed:
    """Synthetic observations at the control rate, with a new frame every camera period."""

    def __init__(self, height: float = HOVER[2], yaw: float = math.pi / 2) -> None:
        self.tick = 0
        self.height = height
        self.velocity_body = np.zeros(3)
        self.yaw = yaw
        self.image = np.zeros((360, 480, 3), np.uint8)
        self.extra: dict[str, np.ndarray] = {}

    def __call__(self) -> dict[str, np.ndarray]:
        t = self.tick * DT
        stamp = math.floor(t / CAMERA_PERIOD + 1e-9) * CAMERA_PERIOD
        self.tick += 1
        imu = np.array([*self.velocity_body, 0.0, 0.0, self.yaw, 0.0, 0.0, 0.0], np.float32)
        return {
            "image": self.image,
            "image_stamp": np.array([stamp], np.float32),
            "imu": imu,
            "height": np.array([self.height], np.float32),
            **self.extra,
        }


def paper(spec: LanderSpec, **params: object) -> tuple[PaperLander, ScriptedDetector]:
    detector = ScriptedDetector()
    return PaperLander(spec, PaperLanderParams(**params), detector=detector), detector


def fly(policy: Policy, feed: Feed, seconds: float) -> list[np.ndarray]:
    return [policy.act(feed()) for _ in range(round(seconds / DT))]


def until_state(policy: PaperLander, feed: Feed, state: str) -> np.ndarray:
    """Act until ``policy`` reaches ``state`` (a new frame comes within two control periods)."""
    for _ in range(3):
        action = policy.act(feed())
        if policy.state == state:
            return action
    raise AssertionError(f"still {policy.state!r}, expected {state!r}")


def camera_pose(spec: LanderSpec, yaw: float = math.pi / 2) -> np.ndarray:
    return pose(rpy_to_matrix([0.0, 0.0, yaw]), HOVER) @ spec.T_body_camera


def box_of(spec: LanderSpec, gear: np.ndarray, width: float = 0.39, yaw: float = math.pi / 2) -> np.ndarray:
    """The ideal (pinhole) box of Level I seen from :data:`HOVER` at heading ``yaw``: its bottom centre is
    the image of the ``gear`` point (world, m) and its bottom corners' rays subtend the angle of ``width``
    at its range."""
    T_cw = np.linalg.inv(camera_pose(spec, yaw))
    pc = T_cw[:3, :3] @ gear + T_cw[:3, 3]
    u, v, _ = spec.K @ (pc / pc[2])
    angle = 2.0 * math.atan(width / 2.0 / np.linalg.norm(pc))
    K_inv = np.linalg.inv(spec.K)

    def subtended(w: float) -> float:
        a, b = K_inv @ [u - w / 2, v, 1.0], K_inv @ [u + w / 2, v, 1.0]
        return math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))

    lo, hi = 0.0, 480.0
    for _ in range(60):  # bisection: the pixel width that subtends exactly that angle
        lo, hi = ((lo + hi) / 2, hi) if subtended((lo + hi) / 2) < angle else (lo, (lo + hi) / 2)
    w = (lo + hi) / 2
    h = 0.5 * w
    return np.array([u, v - h / 2, w, h])


def tracker(spec: LanderSpec, **params: object) -> tuple[TrackingLander, ScriptedDetector]:
    detector = ScriptedDetector()
    # The test's spec has no distortion: the synthetic boxes are ideal pinhole projections.
    flat = dataclasses.replace(spec, dist=np.zeros(5))
    return TrackingLander(flat, TrackingLanderParams(**params), detector=detector), detector


def cut_by_border(box: np.ndarray) -> np.ndarray:
    """The part of an ideal box inside a 480 px wide image (a box the side border cuts)."""
    x, y, w, h = box
    left, right = max(x - w / 2.0, 0.0), min(x + w / 2.0, 479.0)
    return np.array([(left + right) / 2.0, y, right - left, h])


class ClassifyingScriptedDetector(ScriptedDetector):
    """A two-class fake: ``self.boxes`` rows are (box, confidence, class index)."""

    class_names = ("level_1", "tello")

    def detect_with_classes(self, image: np.ndarray) -> list[tuple[np.ndarray, float, int]]:
        self.calls += 1
        return [(np.asarray(b, dtype=np.float32), c, k) for b, c, k in self.boxes]
