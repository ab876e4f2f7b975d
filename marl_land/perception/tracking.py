"""Following a drone seen by the camera: a constant-velocity Kalman filter and the track it lives in.

The filter estimates a drone's world position and velocity (metres, m/s; world frame ENU) from position
measurements with their covariance (a rule back-projects a detected box's point through its own pose,
``PoseEstimator.pixel_rays``). No simulator, no policy: the inputs are what the drone
computes itself.

Written out with numpy because no library fits: a 6-state linear filter is some 30 lines, SciPy and
filterpy are not dependencies, and OpenCV's ``cv2.KalmanFilter`` has no gating or per-update measurement
noise without as much glue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ConstantVelocityKF", "Track"]


class ConstantVelocityKF:
    """Linear Kalman filter on ``[x, y, z, vx, vy, vz]`` (m, m/s) with white-acceleration process noise.

    Args:
        accel_std: process noise, m/s^2.
        initial_speed_std: velocity uncertainty of a new track, m/s.
    """

    def __init__(self, accel_std: float, initial_speed_std: float = 1.0) -> None:
        self.accel_std = accel_std
        self.initial_speed_std = initial_speed_std
        self.x = np.zeros(6)
        self.P = np.eye(6)
        self.initialised = False

    def start(self, z: np.ndarray, R: np.ndarray) -> None:
        """A new track at position ``z`` (3,) with covariance ``R`` (3, 3), at rest but unsure of it."""
        self.x = np.concatenate([z, np.zeros(3)])
        self.P = np.zeros((6, 6))
        self.P[:3, :3] = R
        self.P[3:, 3:] = np.eye(3) * self.initial_speed_std**2
        self.initialised = True

    def predict(self, dt: float) -> None:
        F = np.eye(6)
        F[:3, 3:] = np.eye(3) * dt
        q = self.accel_std**2
        Q = np.zeros((6, 6))
        Q[:3, :3] = np.eye(3) * q * dt**4 / 4
        Q[:3, 3:] = Q[3:, :3] = np.eye(3) * q * dt**3 / 2
        Q[3:, 3:] = np.eye(3) * q * dt**2
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def mahalanobis2(self, z: np.ndarray, R: np.ndarray) -> float:
        """Squared Mahalanobis distance of a position measurement from the prediction."""
        y = z - self.x[:3]
        return float(y @ np.linalg.solve(self.P[:3, :3] + R, y))

    def update(self, z: np.ndarray, R: np.ndarray) -> None:
        S = self.P[:3, :3] + R
        K = np.linalg.solve(S, self.P[:3, :]).T  # P H^T S^-1, with H = [I 0] and S symmetric
        self.x = self.x + K @ (z - self.x[:3])
        self.P = self.P - K @ self.P[:3, :]
        self.P = 0.5 * (self.P + self.P.T)  # keep it symmetric against round-off

    @property
    def position(self) -> np.ndarray:
        return self.x[:3]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[3:]

    @property
    def speed_std(self) -> float:
        """Largest standard deviation of a velocity component, m/s."""
        return float(math.sqrt(max(np.diag(self.P)[3:])))


@dataclass
class Track:
    """One drone followed by a tracking rule (``policies/tracking_lander.py``): its filter and what the
    decision needs."""

    kf: ConstantVelocityKF
    last_update: float = -math.inf
    """Time of the last accepted measurement, s."""
    rest_for: float = 0.0
    """How long the drone has been at rest on a site, s."""
    status: str = "none"
    """``none`` (never started), ``tracking``, ``lost`` or ``done`` (the drone has landed)."""
    rejected: int = 0
    """Measurements rejected by the gate."""
    rejected_in_a_row: int = 0
    """Measurements rejected by the gate since the last accepted one (``restart_after``)."""
    measurement: np.ndarray | None = None
    """The last measurement compared with it (accepted or not), world frame, m."""
    down: np.ndarray | None = None
    """The down point of the last accepted box (``down_sigmas``; None: its size says the drone is up),
    world x, y, m."""
    site: int | None = None
    """The site it rested on (an index into the rule's sites), once done; while lost, the site
    it was lost near (``rebirth_on_site``), if any."""
