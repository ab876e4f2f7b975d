"""What each drone's own sensors report: the observation a policy gets.

=================  ===============  =================================================================
key                shape, dtype     meaning
=================  ===============  =================================================================
``"image"``        (H, W, C) uint8  the drone's own camera at its render size (C = 1 mono, 3 RGB),
                                    captured at the camera's ``rate_hz``, delivered ``latency`` s later
                                    and held until the next one arrives
``"image_stamp"``  (1,) float32     simulated time at which the held image was *captured*, s (a policy
                                    sees a new frame when it changes)
``"imu"``          (9,) float32     body-frame velocity (FLU, m/s), roll, pitch, yaw (rad, ENU),
                                    body rates (rad/s)
``"height"``       (1,) float32     downward range sensor (ToF): lowest collider to the surface
                                    below, m, clipped to 0..10 (10: no return)
``"baro"``         (1,) float32     barometric altitude above the take-off point, m
=================  ===============  =================================================================

The velocity in ``"imu"`` is what the Tello's state stream (``vgx, vgy, vgz``) and the QDrone's estimator
report. Each drone's ``sensors`` (world file, or the scenario's ``sensors: documented``) gives the errors
of what it reads (:mod:`marl_land.envs.sensor_models`: IMU and attitude, range, barometer; the velocity
drifts with the firmware's flow estimate, :mod:`marl_land.sim.estimator`); without them every reading is
the truth. Nothing else -- no position, no other drone's state -- reaches a policy. A scenario's sensor
faults (camera blackout, frozen frame, IMU bias, ToF dropout: :mod:`marl_land.envs.faults`) change what
is delivered while they act.

Each captured frame also records, as ground truth for evaluation only, the tight box of each other
drone's visible pixels in it (:attr:`Sensors.frame_boxes`): from the renderer's segmentation mask, so
occlusion and truncation are exact, with the detector dataset's rule (at least 4 px wide and high and 16
visible pixels, else ``None``). With rendering off (``render=False``, for fast learning) images are black
and the box is the projection of each other drone's collision bounds, clipped to the image.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, cast

import numpy as np
import pybullet as p
from gymnasium import spaces

from marl_land.envs.faults import acting
from marl_land.envs.sensor_models import Baro, Imu, Range
from marl_land.envs.video_link import VideoLink, motion_blur
from marl_land.geometry import image_box
from marl_land.sim.world import RANGE_MAX, World

IMU_SIZE = 9
MIN_BOX_PX = 4
"""A true box narrower or lower than this (pixels) counts as not in view (the dataset's rule)."""
MIN_VISIBLE_PX = 16
"""Fewer visible pixels of the drone than this count as not in view (the dataset's rule)."""

Box = tuple[float, float, float, float]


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
            "baro": spaces.Box(-np.inf, np.inf, (1,), np.float32),
        }
    )


def mask_box(mask: np.ndarray, body_id: int) -> Box | None:
    """Tight ``[x, y, w, h]`` box (centre, pixels) of the pixels of ``body_id`` in a segmentation mask."""
    hit = mask == body_id
    if np.count_nonzero(hit) < MIN_VISIBLE_PX:
        return None
    # The extreme columns and rows with a hit: the box of np.nonzero's coordinates, ~10x faster (no
    # coordinate arrays; 0.5 ms -> 0.05 ms on a 480x360 mask, once per Level II frame).
    cols, rows = np.flatnonzero(hit.any(axis=0)), np.flatnonzero(hit.any(axis=1))
    u0, u1, v0, v1 = int(cols[0]), int(cols[-1]), int(rows[0]), int(rows[-1])
    w, h = u1 - u0 + 1, v1 - v0 + 1
    if w < MIN_BOX_PX or h < MIN_BOX_PX:
        return None
    # Pixel centres at integers: a box covering pixels u0..u1 spans u0 - 0.5 .. u1 + 0.5.
    return ((u0 + u1) / 2, (v0 + v1) / 2, float(w), float(h))


def projected_box(world: World, camera: str, target: str) -> Box | None:
    """Box of ``target``'s collision bounds projected into ``camera``'s image, clipped to it; ``None``
    when any corner is behind the camera or the clipped box is under :data:`MIN_BOX_PX`."""
    lo, hi = p.getAABB(world.drones[target].body_id, physicsClientId=world.client)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    cam = world.cameras[camera]
    intr = cam.render_intrinsics
    T = world.T_world_body(camera) @ cam.T_body_camera
    # The unchecked projection (camera.project_points' input checks cost more than this).
    return image_box(corners, intr.K, (intr.width, intr.height), T, MIN_BOX_PX)


class Sensors:
    """The sensor suite of one drone: captures its camera at the camera's rate, reads IMU and height.

    Args:
        world: the simulated world (ground truth stays inside this class).
        name: the drone's name in the world.
        latency: delay between capturing a frame and delivering it, s (the video link and decoding). Until
            the first frame is due, the first captured frame is delivered.
        render: render the camera; ``False`` delivers black frames on the same schedule (fast, for
            learning from non-image features).
        track: the other drones whose true boxes are recorded with each frame (:attr:`frame_boxes`); none:
            the frame is rendered without a segmentation mask.
        faults: the episode's drawn sensor faults of this drone (:mod:`marl_land.envs.faults`: blackout,
            frozen frame, IMU bias, ToF dropout), applied to what :meth:`observe` delivers.

    The drone's sensor models come from its world spec (``sensors``; the env applies the scenario's
    setting to it). A rendered frame is blurred by its motion, then sent over the video link (H.264,
    loss, delay); the blur comes after the camera's own effects (pixel noise), a simplification. A frame
    lost on the link is never delivered: the policy keeps the one it has. Without rendering the link has
    no codec (loss and delay stay; the decoder's own losses, a P-frame without its key frame, do not occur).
    """

    def __init__(
        self,
        world: World,
        name: str,
        latency: float = 0.0,
        render: bool = True,
        track: tuple[str, ...] = (),
        faults: list[dict[str, Any]] | None = None,
    ) -> None:
        if not (math.isfinite(latency) and latency >= 0.0):
            raise ValueError(f"latency must be a finite number >= 0 s, got {latency!r}")
        self.world = world
        self.name = name
        self.latency = float(latency)
        self.render = bool(render)
        self.track = tuple(track)
        self.faults = list(faults or [])
        spec = world.spec.drones[name]
        self.period = 1.0 / spec.camera.rate_hz
        # gymnasium's Dict types its items as plain Spaces; the image's is a Box.
        space = cast(spaces.Box, observation_space(world, name)["image"])
        self._black = np.zeros(space.shape, np.uint8)
        models = spec.sensors
        # One stream per model, spawned from the world's seed only for the models a drone has.
        self.imu_model = None if models.imu is None else Imu(models.imu, world.rng.spawn(1)[0])
        self.range_model = None if models.range is None else Range(models.range, world.rng.spawn(1)[0])
        self.baro_model = None if models.baro is None else Baro(models.baro, world.rng.spawn(1)[0])
        self.blur = models.motion_blur
        self.link: VideoLink | None = None
        if models.video is not None:
            cam = spec.camera
            render_size = cam.render_resolution or cam.resolution
            # Unrendered (black) frames hold no picture to compress: the link keeps its loss and delay and
            # skips the codec (2.4 ms a Tello frame, about half of an unrendered training step's cost).
            video = models.video if self.render else models.video.model_copy(update={"bitrate_kbps": None})
            self.link = VideoLink(video, cam.resolution, render_size, cam.rate_hz)
            self._link_rng = world.rng.spawn(1)[0]
        self._z0 = float(world.drones[name].position[2])  # the barometer's zero: the take-off point
        self.reset()

    def reset(self) -> None:
        """Forget all frames; the next :meth:`observe` captures a new one."""
        # (capture stamp, delivery time, image, true boxes of `track`) of the frames captured and not yet
        # superseded at delivery.
        self._frames: deque[tuple[float, float, np.ndarray, dict[str, Box | None]]] = deque()
        if self.link is not None:
            self.link.reset(self._link_rng)
        self._next_frame = -math.inf
        self._frozen: np.ndarray | None = None  # the picture a frozen_frame fault repeats
        self._read_at = -math.inf  # when the IMU, range and barometer were last read
        self._readings: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _capture(self) -> None:
        world, name = self.world, self.name
        boxes: dict[str, Box | None] = {}
        if self.render:
            cam = world.cameras[name]
            if not self.track:
                image = cam.render(world.T_world_body(name), world.lighting)
            else:
                image, mask = cam.render_with_mask(world.T_world_body(name), world.lighting)
                boxes = {other: mask_box(mask, world.drones[other].body_id) for other in self.track}
            image = image[:, :, None] if image.ndim == 2 else image
        else:
            image = self._black
            boxes = {other: projected_box(world, name, other) for other in self.track}
        delay = self.latency
        if self.render and self.blur is not None:
            image = motion_blur(image, self._camera_rates(), cam.render_intrinsics.K, self.blur.exposure)
        if self.link is not None:
            sent = self.link.send(image)
            if sent is None:  # lost on the link: the policy keeps the frame it has
                if not self._frames:  # nothing received yet: the stream shows black until a frame comes
                    self._frames.append((world.time, world.time, self._black, dict.fromkeys(self.track)))
                return
            image, link_delay = sent
            delay += link_delay
        self._frames.append((world.time, world.time + delay, image, boxes))

    def _camera_rates(self) -> np.ndarray:
        """The camera's angular velocity in its optical frame (OpenCV), rad/s."""
        quad = self.world.drones[self.name]
        return self.world.cameras[self.name].T_body_camera[:3, :3].T @ quad.body_rates

    def _delivered(self) -> tuple[float, float, np.ndarray, dict[str, Box | None]]:
        """The newest frame delivered by now (older ones are dropped); before the first delivery, the first
        frame captured."""
        now = self.world.time + 1e-9
        while len(self._frames) > 1 and self._frames[1][1] <= now:
            self._frames.popleft()
        return self._frames[0]

    @property
    def frame_stamp(self) -> float | None:
        """Capture time of the image last delivered, s (``None`` before the first)."""
        return self._delivered()[0] if self._frames else None

    @property
    def frame_boxes(self) -> dict[str, Box | None]:
        """Ground truth: each tracked drone's box in the image last delivered (``None``: not in view)."""
        return dict(self._delivered()[3]) if self._frames else dict.fromkeys(self.track)

    def observe(self) -> dict[str, np.ndarray]:
        """The drone's observation now (captures a frame if one is due)."""
        world = self.world
        # A small tolerance: control ticks do not fall exactly on frame times in floating point.
        if world.time >= self._next_frame - 1e-9:
            self._capture()
            self._next_frame = max(self._next_frame + self.period, world.time)
        stamp, _, image, _ = self._delivered()
        if world.time != self._read_at or self._readings is None:
            self._readings = self._read(world.time - self._read_at)
            self._read_at = world.time
        imu, height, baro = (a.copy() for a in self._readings)
        if self.faults:
            image = self._faulty(image, imu, height)
        return {
            "image": image.copy(),  # a held frame is returned again: callers may keep or edit each one
            "image_stamp": np.array([stamp], dtype=np.float32),
            "imu": imu,
            "height": height,
            "baro": baro,
        }

    def _read(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """IMU, range and barometer now, ``dt`` s after the previous reading (``inf`` for the first)."""
        world, name = self.world, self.name
        dt = 0.0 if not math.isfinite(dt) else dt
        quad = world.drones[name]
        r = quad.rotation_matrix
        velocity = np.asarray(quad.velocity)
        drift = world.estimators.get(name)
        if drift is not None and quad.airborne:
            velocity = velocity + drift.velocity  # the reported velocity is the firmware's estimate
        v_body = r.T @ velocity
        rates = quad.body_rates
        roll = math.atan2(r[2, 1], r[2, 2])
        pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
        yaw = math.atan2(r[1, 0], r[0, 0])
        imu = np.array([*v_body, roll, pitch, yaw, *rates], dtype=np.float64)
        if self.imu_model is not None:
            self.imu_model.apply(imu, dt)
        if self.range_model is None:
            reading = world.bottom_clearance(name)
        else:
            footprint = world.range_footprint(name, self.range_model.half_angle)
            reading = self.range_model.read(footprint, quad.airframe.bottom)
        altitude = float(quad.position[2]) - self._z0
        if self.baro_model is not None:
            altitude = self.baro_model.read(altitude, dt)
        return (
            imu.astype(np.float32),
            np.array([reading], dtype=np.float32),
            np.array([altitude], dtype=np.float32),
        )

    def _faulty(self, image: np.ndarray, imu: np.ndarray, height: np.ndarray) -> np.ndarray:
        """Apply the sensor faults acting now (``imu`` and ``height`` in place); returns the image."""
        t = self.world.time
        if acting(self.faults, t, "frozen_frame"):
            if self._frozen is None:
                self._frozen = image  # the frame delivered at the onset
            image = self._frozen
        else:
            self._frozen = None
        if acting(self.faults, t, "camera_blackout"):
            image = self._black
        for fault in acting(self.faults, t, "imu_bias"):
            imu[0:3] += np.asarray(fault["velocity_bias"], np.float32)
            imu[3:6] += np.asarray(fault["attitude_bias"], np.float32)
        if acting(self.faults, t, "tof_dropout"):
            height[0] = RANGE_MAX
        return image
