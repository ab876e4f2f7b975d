"""What each drone's own sensors report: the observation a policy gets.

=================  ===============  =================================================================
key                shape, dtype     meaning
=================  ===============  =================================================================
``"image"``        (H, W, C) uint8  the drone's own camera at its render size (C = 1 mono, 3 RGB),
                                    rendered at the camera's ``rate_hz`` and held in between
``"image_stamp"``  (1,) float32     simulated time at which the held image was captured, s
``"imu"``          (9,) float32     body-frame velocity (FLU, m/s), roll, pitch, yaw (rad, ENU),
                                    body rates (rad/s)
``"height"``       (1,) float32     downward range sensor (ToF): lowest collider to the surface
                                    below, m, clipped to 0..10
=================  ===============  =================================================================

The velocity in ``"imu"`` is what the Tello's state stream (``vgx, vgy, vgz``) and the QDrone's estimator
report; it is ideal here (no noise or bias yet). Nothing else -- no position, no other drone's state --
reaches a policy.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from marl_land.sim.world import RANGE_MAX, World

IMU_SIZE = 9


def observation_space(world: World, name: str) -> spaces.Dict:
    """The observation space of drone ``name`` in ``world`` (see the module table)."""
    intr = world.cameras[name].render_intrinsics
    channels = 1 if world.cameras[name].grayscale else 3
    return spaces.Dict(
        {
            "image": spaces.Box(0, 255, (intr.height, intr.width, channels), np.uint8),
            "image_stamp": spaces.Box(0.0, np.inf, (1,), np.float32),
            "imu": spaces.Box(-np.inf, np.inf, (IMU_SIZE,), np.float32),
            "height": spaces.Box(0.0, RANGE_MAX, (1,), np.float32),
        }
    )


class Sensors:
    """The sensor suite of one drone: renders its camera at the camera's rate and reads IMU and height.

    Args:
        world: the simulated world (ground truth stays inside this class).
        name: ``"level_1"`` or ``"level_2"``.
    """

    def __init__(self, world: World, name: str) -> None:
        self.world = world
        self.name = name
        self.period = 1.0 / world.spec.drones[name].camera.rate_hz
        self.reset()

    def reset(self) -> None:
        """Forget the held frame; the next :meth:`observe` renders a new one."""
        self._image: np.ndarray | None = None
        self._stamp = 0.0
        self._next_frame = -math.inf

    def observe(self) -> dict[str, np.ndarray]:
        """The drone's observation now (renders a frame if one is due)."""
        world, name = self.world, self.name
        # A small tolerance: control ticks do not fall exactly on frame times in floating point.
        if world.time >= self._next_frame - 1e-9:
            image = world.render_camera(name)
            self._image = image[:, :, None] if image.ndim == 2 else image
            self._stamp = world.time
            self._next_frame = max(self._next_frame + self.period, world.time)
        quad = world.drones[name]
        r = quad.rotation_matrix
        v_body = r.T @ np.asarray(quad.velocity)
        rates = quad.body_rates
        roll = math.atan2(r[2, 1], r[2, 2])
        pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
        yaw = math.atan2(r[1, 0], r[0, 0])
        imu = np.array([*v_body, roll, pitch, yaw, *rates], dtype=np.float32)
        height = np.array([world.bottom_clearance(name)], dtype=np.float32)
        assert self._image is not None
        return {
            "image": self._image,
            "image_stamp": np.array([self._stamp], dtype=np.float32),
            "imu": imu,
            "height": height,
        }
