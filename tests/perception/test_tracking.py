"""The constant-velocity Kalman filter of the tracks (``marl_land.perception.tracking``)."""

from __future__ import annotations

import numpy as np

from marl_land.perception.tracking import ConstantVelocityKF


def test_constant_velocity_kf_follows_a_moving_target():
    kf = ConstantVelocityKF(accel_std=0.5)
    R = np.eye(3) * 0.02**2
    kf.start(np.zeros(3), R)
    rng = np.random.default_rng(1)
    v = np.array([0.3, -0.2, 0.0])
    for k in range(1, 150):
        kf.predict(0.02)
        kf.update(v * 0.02 * k + rng.normal(0, 0.02, 3), R)
    assert np.allclose(kf.velocity, v, atol=0.05)
    assert np.allclose(kf.P, kf.P.T)
