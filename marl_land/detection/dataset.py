"""Synthetic, automatically labelled images of Level I seen by Level II's front camera.

No labelled flight images can be downloaded here, so the detector's data comes from the simulator (the
paper labelled real frames by hand, Section II-B). Each image is rendered by Level II's own camera
(:class:`~marl_land.sim.camera.Camera`, the paper lab's intrinsics at the render size) with:

* Level II's body at a random pose in the flight area (camera 0.3-2.5 m up, any heading, roll and
  pitch within +-10 deg) -- hidden, since a camera does not see its own drone;
* Level I at a random distance (0.5-6 m) and image position (extended 10 % beyond the frame so that some
  instances are cut by the border), from on the ground to 3 m up, level on the ground and tilted up to
  30 deg in flight, any heading; or, for ``negative_fraction`` of the frames, out of view;
* random floor colour, light (direction, ambient, diffuse and specular), up to six distractor boxes and
  cylinders of random size and colour (from a pool drawn once from the seed, or drawn per image with
  ``distractor_shapes="per_image"``), and camera noise, blur and exposure;
* the renderer (``renderers``: the world's ``auto`` by default, or a mix such as ``gl`` and ``tiny``
  drawn per image), recorded per image in the COCO file;
* for ``pad_view_fraction`` of the frames (hard negatives), Level I's pad with Level I out of view, seen by
  a level camera 0.2-1.8 m up on the start side, as Level II sees it before Level I arrives: the pad's
  tag on its white square is the false positive the mission-like positives (Level I on its pad) teach;
* for ``link_fraction`` of the frames, the picture as a flight delivers it through the Tello's video link
  (:mod:`marl_land.envs.video_link`, the documented H.264 bitrate): the last of :data:`LINK_FRAMES`
  frames rendered along a short camera motion that ends at the image's pose, coded in order after a key
  frame; in half of them a burst of 1-3 earlier frames is lost, so that the rest decode against missing
  references and the decoder's error concealment smears them, as after a Wi-Fi dropout (the labels are
  the last frame's scene, the truth the runner scores against);
* for ``tello_fraction`` of the frames (a random stream of its own, so ``0``, the default, reproduces the
  datasets made before the option existed), a Tello (``worlds/models/tello.urdf``, class 1) seen by a
  level camera: flying 0.3-2 m up at 0.5-4 m, or resting on the floor or on a landing zone; alone (Level I
  out of view) or, for ``tello_with_level1`` of them, together with Level I (each labelled with its class).

**Labels come from geometry**: the segmentation buffer gives Level I's visible pixels (and the Tello's),
and the label is their tight box in the paper's centre form ``[x, y, w, h]`` (pixels, pixel centres at
integers, so a box spanning columns ``u0..u1`` has ``x = (u0 + u1) / 2`` and ``w = u1 - u0 + 1``). **Rule
for small or hidden instances**: a placement whose visible box (of either drone) is under ``min_box_px``
(4 px) wide or high, or that shows fewer than ``min_visible_px`` (16) pixels, is drawn again, so every
frame is a clean positive or a clean negative. Instances touching the image border are kept and flagged
``truncated``.

Output (``out_dir``): ``images/<split>/NNNNNN.png``, ``labels/<split>/NNNNNN.txt`` (YOLO: ``class cx cy w h``
normalised to the image size; class 0 Level I, 1 the Tello: :data:`CLASS_NAMES`),
``annotations/<split>.json`` (COCO: ``bbox`` is ``[x_min, y_min, w, h]`` in pixels, COCO's own convention;
category ``class + 1``), and ``data.yaml`` (the YOLO data file). Image ``i`` depends only on
``(seed, i)``: the result is identical for any number of workers. Propellers are drawn as discs, so rotor
speed does not change the appearance.

This module renders, so it imports the simulator; the detector at run time (``detector.py``) never does.

Size: over 600 lines for one job, the training images: most of it is the scene sampler, whose
placement helpers (camera, Level I, the Tellos, distractors, the link's artefacts) share one PyBullet scene
and one draw order, so that a sample is the same for the same seed.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pybullet as p
from tqdm import tqdm

from marl_land.config import VideoLinkSpec, load_world
from marl_land.detection.yolo_config import CLASS_NAMES
from marl_land.envs.video_link import VideoLink
from marl_land.sim.airframe import Airframe
from marl_land.sim.camera import Camera, ImageEffects, Lighting, apply_image_effects
from marl_land.sim.quadrotor import Quadrotor
from marl_land.sim.renderer import resolve_renderer
from marl_land.sim.world import World

__all__ = ["CLASS_NAMES", "TELLO_CLASS", "DatasetConfig", "Sample", "generate"]

TELLO_CLASS = 1
"""The Tello's class (:data:`CLASS_NAMES`: class ``i`` of the YOLO labels is COCO category ``i + 1``)."""
LINK_FRAMES = 8
"""Frames coded per video-link image (``link_fraction``): a key frame, then P-frames up to the image."""
LINK_SPEED, LINK_YAW_RATE = 0.4, 0.6
"""Largest camera speed (m/s) and yaw rate (rad/s) over a video-link image's frames: Level II's cruise
speed and a turn towards the board."""
_TRIES, _ROUNDS = 50, 5
"""Placements tried per camera pose, and camera poses per image, before an image fails."""


@dataclass(frozen=True)
class DatasetConfig:
    """What to generate. Lengths in metres, angles in degrees."""

    n_images: int = 5000
    seed: int = 0
    split: str = "train"
    world: str = "paper_lab"
    negative_fraction: float = 0.15
    distance: tuple[float, float] = (0.5, 6.0)
    level1_max_height: float = 3.0
    camera_height: tuple[float, float] = (0.3, 2.5)
    max_tilt_deg: float = 30.0
    frame_margin: float = 0.10
    """Level I's image position is drawn up to this fraction beyond the frame (partly out-of-frame views)."""
    max_distractors: int = 6
    mission_fraction: float = 0.0
    """Fraction of positive frames posed as in the landing mission: Level I on or above its pad, seen by a
    level camera 0.8-4 m away on the start side, as Level II sees it while waiting (drawn from a separate
    random stream, so ``0`` reproduces datasets made before the option existed)."""
    min_box_px: int = 4
    min_visible_px: int = 16
    renderers: tuple[str, ...] = ("auto",)
    """Renderers image i is drawn with, one picked per image from a stream of its own (so a single renderer
    reproduces datasets made before the option existed): ``("gl", "tiny")`` mixes the fast renderer's and
    the reference's shading, so that a detector trained on it holds on both (see marl_land.sim.renderer)."""
    distractor_shapes: str = "pool"
    """``"pool"``: the distractors are a fixed pool of shapes drawn from the seed, placed and coloured per
    image; ``"per_image"``: each image draws its own shapes (kind, size) too, so no shape recurs."""
    pad_view_fraction: float = 0.0
    """Fraction of the frames that are negatives of Level I's empty pad seen from Level II's side (a level
    camera 0.2-1.8 m up, 0.8-4 m away on the start side, heading at the pad give or take 30 deg; Level I out
    of view): before Level I arrives or after it has taken off, Level II looks at the pad's tag alone.
    Drawn from a separate random stream, so ``0`` reproduces the datasets made before the option existed;
    a frame with a Tello is never one of them."""
    link_fraction: float = 0.0
    """Fraction of the frames passed through the Tello's video link as in flight (module docstring): H.264
    at the documented bitrate after a short camera motion, half of them after a burst of lost frames (drawn
    from a separate random stream, so ``0`` reproduces the datasets made before the option existed)."""
    tello_fraction: float = 0.0
    """Fraction of the frames showing a Tello (class 1), seen by a level camera (drawn from a separate
    random stream, so ``0`` reproduces datasets made before the option existed)."""
    tello_with_level1: float = 0.5
    """Fraction of the Tello frames that show Level I too (the others keep Level I out of view)."""
    tello_rest_fraction: float = 0.3
    """Fraction of the Tello frames with the Tello resting (motors off): half on the floor, half on a
    landing zone of the world (on the floor where the world has none)."""
    tello_distance: tuple[float, float] = (0.5, 4.0)
    """Horizontal distance from the camera to the Tello, m (a zone view: 0.8-4 m)."""
    tello_height: tuple[float, float] = (0.3, 2.0)
    """Height of a flying Tello's bottom above the floor, m."""

    def __post_init__(self) -> None:
        if self.n_images < 1:
            raise ValueError(f"n_images must be >= 1, got {self.n_images}")
        if not 0.0 <= self.mission_fraction <= 1.0:
            raise ValueError(f"mission_fraction must be in [0, 1], got {self.mission_fraction}")
        for name in (
            "pad_view_fraction",
            "link_fraction",
            "tello_fraction",
            "tello_with_level1",
            "tello_rest_fraction",
        ):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0 < self.tello_distance[0] < self.tello_distance[1]:
            raise ValueError(
                f"tello_distance must be (near, far) with 0 < near < far, got {self.tello_distance}"
            )
        if not 0 <= self.tello_height[0] <= self.tello_height[1]:
            raise ValueError(
                f"tello_height must be (low, high) with 0 <= low <= high, got {self.tello_height}"
            )
        if not 0.0 <= self.negative_fraction <= 1.0:
            raise ValueError(f"negative_fraction must be in [0, 1], got {self.negative_fraction}")
        if not 0 < self.distance[0] < self.distance[1]:
            raise ValueError(f"distance must be (near, far) with 0 < near < far, got {self.distance}")
        if not self.split.isidentifier():
            raise ValueError(f"split must be a plain name like 'train', got {self.split!r}")
        bad = [r for r in self.renderers if r not in ("auto", "gl", "tiny")]
        if not self.renderers or bad:
            raise ValueError(
                f"renderers must be a non-empty list of auto, gl, tiny; got {list(self.renderers)}"
            )
        if self.distractor_shapes not in ("pool", "per_image"):
            raise ValueError(
                f"distractor_shapes must be 'pool' or 'per_image', got {self.distractor_shapes!r}"
            )


@dataclass(frozen=True)
class Sample:
    """One generated image's metadata (ground truth)."""

    index: int
    file: str
    width: int
    height: int
    box: tuple[float, float, float, float] | None
    """Level I's visible box ``[x, y, w, h]`` (centre form, pixels), None for a negative."""
    visible_px: int
    truncated: bool
    distance_m: float | None
    renderer: str = ""
    """The renderer that drew the image (``gl`` or ``tiny``)."""
    tello_box: tuple[float, float, float, float] | None = None
    """The Tello's visible box (class 1), None when the frame has no Tello."""
    tello_visible_px: int = 0
    tello_truncated: bool = False
    tello_distance_m: float | None = None
    pad_view: bool = False
    """A hard negative of Level I's empty pad (``pad_view_fraction``)."""
    link: str = ""
    """How the image was delivered (``link_fraction``): ``""`` rendered, ``"coded"`` through the H.264 link,
    ``"lost"`` through the link after a burst of lost frames (error concealment)."""


class _Renderer:
    """One worker's scene: the paper lab with Level II hidden, Level I movable, a pool of distractors."""

    def __init__(self, cfg: DatasetConfig) -> None:
        self.cfg = cfg
        self.world = World(load_world(cfg.world))
        w = self.world
        c = w.client
        self.camera = w.cameras["level_2"]
        self.camera.effects = None  # effects are drawn per image below
        # One camera per renderer asked for, all drawing this world (PyBullet's client) with its intrinsics.
        self.cameras = {
            name: Camera(
                c,
                self.camera.intrinsics,
                self.camera.T_body_camera,
                near=self.camera.near,
                far=self.camera.far,
                grayscale=self.camera.grayscale,
                renderer=name,
                render_size=self.camera.render_intrinsics.size,
            )
            for name in dict.fromkeys(resolve_renderer(r) for r in cfg.renderers)
        }
        self.renderer_names = [resolve_renderer(r) for r in cfg.renderers]
        self.level1 = w.drones["level_1"].body_id
        self.pad_tag = w.pad_tag_bodies["level_1"]
        self.bottom = w.drones["level_1"].airframe.bottom
        # Level II carries the camera but must not appear in its own images.
        p.resetBasePositionAndOrientation(
            w.drones["level_2"].body_id, (200, 200, -50), (0, 0, 0, 1), physicsClientId=c
        )
        # A pool of distractor shapes (boxes and cylinders, 0.2-1.5 m), the same in every worker.
        pool_rng = np.random.default_rng([cfg.seed, 2**31])
        self.distractors = [
            self._distractor(k, pool_rng.uniform(0.2, 1.5, 3), cylinder=bool(k % 2))
            for k in range(2 * cfg.max_distractors)
        ]
        area = w.spec.flight_area or (-3.0, 3.0, -1.0, 4.0)
        self.area = area
        i = self.camera.render_intrinsics
        self.K, self.size = i.K, (i.width, i.height)
        # The Tello to be seen (class 1), loaded as the world loads its drones, last (so that the other
        # bodies keep their ids) and only when asked for (so that the scene is the one before the option).
        self.tello: int | None = None
        if cfg.tello_fraction > 0:
            airframe = Airframe.from_urdf("tello")
            self.tello = Quadrotor(c, airframe, (260.0, 260.0, 0.0), 0.0).body_id
            self.tello_bottom = airframe.bottom
            self._park_tello()
            self.zones = [
                (np.asarray(d.site.position, dtype=float), float(d.site.radius))
                for d in w.spec.drones.values()
                if d.site.kind == "zone"
            ]
        # The Tello's video link at the documented figures, without random loss (the lost frame is chosen)
        # or delay (a still image has none); the bitrate refers to the nominal size, as in flight.
        video = VideoLinkSpec(drop_prob=0.0, burst_prob=0.0, latency=0.0, jitter=0.0)
        spec2 = w.spec.drones["level_2"].camera
        self.link = VideoLink(video, self.camera.intrinsics.size, i.size, spec2.rate_hz)
        # Half the field of view's tangents (horizontal, vertical) at the render size.
        self.tan_half = (self.size[0] / 2 / self.K[0, 0], self.size[1] / 2 / self.K[1, 1])

    def _park_tello(self) -> None:
        if self.tello is not None:
            p.resetBasePositionAndOrientation(
                self.tello, (260, 260, -50), (0, 0, 0, 1), physicsClientId=self.world.client
            )

    def _new_distractor_shapes(self, rng: np.random.Generator) -> None:
        """Replace the distractor bodies with new ones: kind (box or cylinder) and size (0.2-1.5 m)."""
        c = self.world.client
        for body, _ in self.distractors:
            p.removeBody(body, physicsClientId=c)
        self.distractors = []
        for k in range(2 * self.cfg.max_distractors):
            size = rng.uniform(0.2, 1.5, 3)
            self.distractors.append(self._distractor(k, size, cylinder=bool(rng.uniform() < 0.5)))

    def _distractor(self, k: int, size: np.ndarray, cylinder: bool) -> tuple[int, float]:
        """A distractor body parked out of view: a box of ``size`` (m) or a cylinder of diameter ``size[0]``
        and length ``size[2]``; returns ``(body id, height)``."""
        c = self.world.client
        if cylinder:
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=size[0] / 2, length=size[2], physicsClientId=c)
        else:
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(size / 2), physicsClientId=c)
        body = p.createMultiBody(0, -1, vis, [300 + k, 300, -50], physicsClientId=c)
        return body, float(size[2])

    def close(self) -> None:
        self.world.close()

    def sample(self, index: int, out_dir: Path) -> Sample:
        cfg, c = self.cfg, self.world.client
        rng = np.random.default_rng([cfg.seed, index])
        mission_rng = np.random.default_rng([cfg.seed, index, 1])
        mission = mission_rng.uniform() < cfg.mission_fraction
        extra_rng = np.random.default_rng([cfg.seed, index, 2])  # renderer and per-image shapes
        renderer = self.renderer_names[int(extra_rng.integers(len(self.renderer_names)))]
        camera = self.cameras[renderer]
        # The Tello's own stream: whether it is in the frame, how, and where.
        tello_rng = np.random.default_rng([cfg.seed, index, 3])
        tello = self.tello is not None and tello_rng.uniform() < cfg.tello_fraction
        T_body = self._camera_body_pose(rng)
        # The empty pad's own stream (drawn after the Tello's: a Tello frame is never a pad view).
        pad_rng = np.random.default_rng([cfg.seed, index, 4])
        pad_view = not tello and pad_rng.uniform() < cfg.pad_view_fraction
        if pad_view:
            T_body = self._view_of(pad_rng, self._pad_top())
        if tello:
            with_level1 = bool(tello_rng.uniform() < cfg.tello_with_level1)
            r = tello_rng.uniform()
            tello_mode = (
                "flying" if r >= cfg.tello_rest_fraction
                else "floor" if r < cfg.tello_rest_fraction / 2 or not self.zones
                else "zone"
            )  # fmt: skip
            T_body = self._level_camera(tello_rng, T_body)
        T_cam = self.camera.T_world_camera(T_body)
        self._scenery(rng, T_cam, extra_rng)
        lighting = Lighting(
            direction=tuple(rng.normal(size=3) * (1, 1, 0.5) + (0, 0, 1.2)),
            ambient=float(rng.uniform(0.4, 0.8)),
            diffuse=float(rng.uniform(0.2, 0.6)),
            specular=float(rng.uniform(0.0, 0.2)),
        )
        negative = rng.uniform() < cfg.negative_fraction
        if tello:
            negative = not with_level1  # a Tello alone: Level I out of view
        negative = negative or pad_view
        mission = mission and not negative
        tello_found: tuple[tuple[float, float, float, float], tuple[int, int, int, int]] | None = None
        tello_visible, tello_distance = 0, None
        for attempt in range(_TRIES * _ROUNDS):
            if pad_view and attempt:
                # The last view hid the pad's tag (a distractor in front of it): another view, new scenery.
                T_body = self._view_of(pad_rng, self._pad_top())
                T_cam = self.camera.T_world_camera(T_body)
                self._scenery(rng, T_cam, extra_rng)
            elif attempt and attempt % _TRIES == 0 and not mission:
                # A camera pose from which no placement shows what the image needs (a level camera the
                # floor Tello never enters, say): draw another. Only after a whole round of tries, so that
                # every image the first round finds stays as it was.
                T_body = self._camera_body_pose(rng)
                if tello:
                    T_body = self._level_camera(tello_rng, T_body)
                T_cam = self.camera.T_world_camera(T_body)
                self._scenery(rng, T_cam, extra_rng)
            if mission:
                T_body, distance = self._mission_pose(mission_rng)
            if tello and tello_mode == "zone":
                on_zone = self._tello_on_zone(tello_rng)
                if not mission:  # a level camera looking at the zone, as the next drone sees it
                    T_body = self._view_of(tello_rng, on_zone)
                    T_cam = self.camera.T_world_camera(T_body)
            if not mission:
                distance = self._place_level1(rng, T_cam, negative)
            if tello:
                cam_pos = self.camera.T_world_camera(T_body)
                if tello_mode == "zone":
                    tello_distance = float(np.linalg.norm(on_zone - cam_pos[:3, 3]))
                else:
                    tello_distance = self._place_tello(tello_rng, cam_pos, on_floor=tello_mode == "floor")
            image, seg = camera.render_with_mask(T_body, lighting)
            n_px, found = self._visible(seg, self.level1)
            if tello:
                assert self.tello is not None  # tello is drawn only when the Tello was loaded
                tello_visible, tello_found = self._visible(seg, self.tello)
                if tello_found is None:
                    continue
            if pad_view and self._visible(seg, self.pad_tag)[1] is None:
                continue  # a pad view shows the pad's tag (the small-instance rule's size, at least)
            if negative and n_px == 0:
                box, visible = None, 0
                break
            if not negative and found is not None:
                (box, (u0, u1, v0, v1)), visible = found, n_px
                break
        else:
            raise RuntimeError(
                f"image {index}: no valid placement of Level I (or the Tello) in {_TRIES * _ROUNDS} tries"
            )
        effects = ImageEffects(
            noise_std=float(rng.uniform(0.0, 8.0)),
            blur_sigma_px=float(rng.choice([0.0, rng.uniform(0.3, 1.5)])),
            exposure=float(rng.uniform(0.65, 1.35)),
        )
        image = apply_image_effects(image, effects, rng)
        link_rng = np.random.default_rng([cfg.seed, index, 5])
        link = ""
        if link_rng.uniform() < cfg.link_fraction:
            image, link = self._through_link(link_rng, camera, T_body, lighting, effects, image)
        name = f"{index:06d}"
        cv2.imwrite(
            str(out_dir / "images" / cfg.split / f"{name}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        )
        width, height = self.size
        truncated = box is not None and bool(u0 == 0 or v0 == 0 or u1 == width - 1 or v1 == height - 1)
        tello_box = tello_found[0] if tello_found is not None else None
        tello_truncated = False
        if tello_found is not None:
            t0, t1, s0, s1 = tello_found[1]
            tello_truncated = bool(t0 == 0 or s0 == 0 or t1 == width - 1 or s1 == height - 1)
        with open(out_dir / "labels" / cfg.split / f"{name}.txt", "w", encoding="utf-8") as f:
            for cls, b in ((0, box), (TELLO_CLASS, tello_box)):
                if b is not None:
                    x, y, w, h = b
                    f.write(f"{cls} {x / width:.6f} {y / height:.6f} {w / width:.6f} {h / height:.6f}\n")
        p.resetBasePositionAndOrientation(self.level1, (250, 250, -50), (0, 0, 0, 1), physicsClientId=c)
        self._park_tello()
        return Sample(
            index, f"images/{cfg.split}/{name}.png", width, height, box, visible, truncated,
            None if negative else round(distance, 3), renderer, tello_box,
            tello_visible if tello_box is not None else 0, tello_truncated,
            None if tello_distance is None else round(tello_distance, 3), pad_view, link,
        )  # fmt: skip

    def _through_link(
        self,
        rng: np.random.Generator,
        camera: Camera,
        T_body: np.ndarray,
        lighting: Lighting,
        effects: ImageEffects,
        image: np.ndarray,
    ) -> tuple[np.ndarray, str]:
        """``image`` (the frame at ``T_body``, effects applied) as the video link delivers it after
        :data:`LINK_FRAMES` - 1 frames along a straight camera motion and a turn (the scene stands still);
        in half the draws a burst of 1-3 of the middle frames is lost (never the first or the last).
        Returns the image and :attr:`Sample.link`."""
        dt = 1.0 / self.link.rate_hz
        v = rng.uniform(-1.0, 1.0, 3) * (1.0, 1.0, 0.3)
        v *= LINK_SPEED * rng.uniform() / max(float(np.linalg.norm(v)), 1e-9)
        yaw_rate = rng.uniform(-LINK_YAW_RATE, LINK_YAW_RATE)
        start, n_lost = int(rng.integers(1, LINK_FRAMES - 3)), int(rng.integers(1, 4))
        lost = range(start, start + n_lost) if rng.uniform() < 0.5 else range(0)
        self.link.reset(rng)
        out: np.ndarray | None = None
        for k in range(LINK_FRAMES):
            back = (LINK_FRAMES - 1 - k) * dt  # s before the image's frame
            if back == 0.0:
                frame = image
            else:
                T = T_body.copy()
                c, s = math.cos(-yaw_rate * back), math.sin(-yaw_rate * back)
                T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ T_body[:3, :3]
                T[:3, 3] = T_body[:3, 3] - v * back
                frame = apply_image_effects(camera.render(T, lighting), effects, rng)
            got = self.link.send(frame, lost=k in lost)
            out = None if got is None else got[0]
        # The last frame is never the lost one, and the key frame (the first) always decodes.
        assert out is not None
        return out, "lost" if len(lost) else "coded"

    def _visible(
        self, seg: np.ndarray, body: int
    ) -> tuple[int, tuple[tuple[float, float, float, float], tuple[int, int, int, int]] | None]:
        """``body``'s visible pixel count and, unless the small/hidden-instance rule rejects it, its box
        ``[x, y, w, h]`` with the extreme columns and rows ``(u0, u1, v0, v1)``."""
        cfg = self.cfg
        ys, xs = np.nonzero(seg == body)
        if xs.size < cfg.min_visible_px:
            return int(xs.size), None
        u0, u1, v0, v1 = xs.min(), xs.max(), ys.min(), ys.max()
        if u1 - u0 + 1 < cfg.min_box_px or v1 - v0 + 1 < cfg.min_box_px:
            return int(xs.size), None
        box = ((u0 + u1) / 2, (v0 + v1) / 2, float(u1 - u0 + 1), float(v1 - v0 + 1))
        return int(xs.size), (box, (int(u0), int(u1), int(v0), int(v1)))

    # ------------------------------------------------------------------------------------------ poses
    def _camera_body_pose(self, rng: np.random.Generator) -> np.ndarray:
        x0, x1, y0, y1 = self.area
        pos = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(*self.cfg.camera_height))
        rpy = (
            math.radians(rng.uniform(-10, 10)),
            math.radians(rng.uniform(-10, 10)),
            rng.uniform(-math.pi, math.pi),
        )
        T = np.eye(4)
        T[:3, :3] = np.asarray(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(rpy))).reshape(3, 3)
        T[:3, 3] = pos
        return T

    @staticmethod
    def _body_pose(position: Any, rpy: tuple[float, float, float]) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = np.asarray(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(rpy))).reshape(3, 3)
        T[:3, 3] = position
        return T

    def _level_camera(self, rng: np.random.Generator, T_body: np.ndarray) -> np.ndarray:
        """The camera of a Tello frame: ``T_body``'s place and heading, 0.2-1.8 m up, level to within a few
        degrees (as a drone hovering or waiting sees)."""
        yaw = math.atan2(T_body[1, 0], T_body[0, 0])
        rpy = (math.radians(rng.uniform(-5, 5)), math.radians(rng.uniform(-8, 8)), yaw)
        return self._body_pose((T_body[0, 3], T_body[1, 3], rng.uniform(0.2, 1.8)), rpy)

    def _place_tello(self, rng: np.random.Generator, T_cam: np.ndarray, on_floor: bool) -> float:
        """The Tello somewhere across the frame of a level camera: flying (``tello_height`` above the floor,
        within the vertical field of view) or resting on the floor (where a level camera sees the floor),
        ``tello_distance`` away horizontally. Returns the distance from the camera, m."""
        cfg = self.cfg
        m, width = cfg.frame_margin, self.size[0]
        u = rng.uniform(-m * width, (1 + m) * width)
        ray = T_cam[:3, :3] @ np.linalg.solve(self.K, [u, self.K[1, 2], 1.0])
        ahead = ray[:2] / (np.linalg.norm(ray[:2]) + 1e-9)
        cam = T_cam[:3, 3]
        near, far = cfg.tello_distance
        tan_v = self.tan_half[1]
        if on_floor:
            z = self.tello_bottom
            near = min(max(near, (cam[2] - z) / (0.9 * tan_v)), far)
            dh, tilt = rng.uniform(near, far), 0.0
        else:
            dh, tilt = rng.uniform(near, far), math.radians(15)
            lo, hi = (self.tello_bottom + h for h in cfg.tello_height)
            lo_v, hi_v = max(lo, cam[2] - dh * tan_v * (1 + m)), min(hi, cam[2] + dh * tan_v * (1 + m))
            z = rng.uniform(lo_v, hi_v) if lo_v < hi_v else rng.uniform(lo, hi)
        rpy = (
            float(np.clip(rng.normal(0, tilt / 2.5), -tilt, tilt)) if tilt else 0.0,
            float(np.clip(rng.normal(0, tilt / 2.5), -tilt, tilt)) if tilt else 0.0,
            rng.uniform(-math.pi, math.pi),
        )
        pos = (float(cam[0] + dh * ahead[0]), float(cam[1] + dh * ahead[1]), float(z))
        assert self.tello is not None
        p.resetBasePositionAndOrientation(
            self.tello, pos, p.getQuaternionFromEuler(rpy), physicsClientId=self.world.client
        )
        return float(np.linalg.norm(np.subtract(pos, cam)))

    def _tello_on_zone(self, rng: np.random.Generator) -> np.ndarray:
        """The Tello resting (level, any heading) inside one of the world's landing zones; its position."""
        centre, radius = self.zones[int(rng.integers(len(self.zones)))]
        r, a = radius * 0.6 * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        # The zone's marking is a 2 mm disc lifted 1.2 mm: its top is 2.2 mm above the floor.
        pos = np.array([centre[0] + r * math.cos(a), centre[1] + r * math.sin(a),
                        centre[2] + 0.0022 + self.tello_bottom])  # fmt: skip
        q = p.getQuaternionFromEuler((0.0, 0.0, rng.uniform(-math.pi, math.pi)))
        assert self.tello is not None
        p.resetBasePositionAndOrientation(self.tello, tuple(pos), q, physicsClientId=self.world.client)
        return pos

    def _view_of(self, rng: np.random.Generator, target: np.ndarray) -> np.ndarray:
        """A level camera 0.2-1.8 m up on the start side of ``target`` (bearing within 60 deg of -y), far
        enough to see it below the horizon, 0.8-4 m, heading at it give or take 30 deg; its body pose."""
        h = rng.uniform(0.2, 1.8)
        near = max(0.8, (h - target[2]) / (0.9 * self.tan_half[1]))
        d = rng.uniform(near, max(near, 4.0))
        bearing = -math.pi / 2 + rng.uniform(-math.pi / 3, math.pi / 3)
        cam = np.array([target[0] + d * math.cos(bearing), target[1] + d * math.sin(bearing), h])
        yaw = math.atan2(target[1] - cam[1], target[0] - cam[0]) + rng.uniform(-0.5, 0.5)
        return self._body_pose(cam, (math.radians(rng.uniform(-5, 5)), math.radians(rng.uniform(-8, 8)), yaw))

    def _pad_top(self) -> np.ndarray:
        """The centre of the top of Level I's pad, world frame, m."""
        pad = self.world.spec.site("level_1")
        assert pad.kind == "pad"
        return np.array([pad.position[0], pad.position[1], pad.position[2] + pad.thickness])

    def _mission_pose(self, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Level I on or over its pad and a level camera looking roughly at it from the start side, as
        Level II sees it while waiting; returns the camera's body pose and the distance, m."""
        c = self.world.client
        pad = self.world.spec.site("level_1")
        assert pad.kind == "pad"
        xy = np.asarray(pad.position[:2]) + np.clip(rng.normal(0.0, 0.12, 2), -0.3, 0.3)
        if rng.uniform() < 0.4:  # resting on the pad, motors off
            z, tilt = pad.position[2] + pad.thickness + self.bottom, 0.0
        else:
            z, tilt = pad.position[2] + pad.thickness + self.bottom + rng.uniform(0.02, 1.8), math.radians(8)
        rpy = (rng.normal(0, tilt / 2.5) if tilt else 0.0, rng.normal(0, tilt / 2.5) if tilt else 0.0,
               rng.uniform(-math.pi, math.pi))  # fmt: skip
        target = np.array([xy[0], xy[1], z])
        p.resetBasePositionAndOrientation(
            self.level1, tuple(target), p.getQuaternionFromEuler(rpy), physicsClientId=c
        )
        # The camera: 0.8-4 m away, from the start side (bearing within 60 deg of -y), 0.3-1.8 m up, level
        # to within a few degrees, heading at Level I give or take 35 deg (anywhere across the frame).
        d, bearing = rng.uniform(0.8, 4.0), -math.pi / 2 + rng.uniform(-math.pi / 3, math.pi / 3)
        cam = np.array([xy[0] + d * math.cos(bearing), xy[1] + d * math.sin(bearing), rng.uniform(0.3, 1.8)])
        yaw = math.atan2(target[1] - cam[1], target[0] - cam[0]) + rng.uniform(-0.6, 0.6)
        cam_rpy = (math.radians(rng.uniform(-5, 5)), math.radians(rng.uniform(-8, 8)), yaw)
        T = np.eye(4)
        T[:3, :3] = np.asarray(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(cam_rpy))).reshape(3, 3)
        T[:3, 3] = cam
        return T, float(np.linalg.norm(target - cam))

    def _place_level1(self, rng: np.random.Generator, T_cam: np.ndarray, negative: bool) -> float:
        cfg, c = self.cfg, self.world.client
        width, height = self.size
        if negative:
            # Out of view: behind the camera, or beyond the far end of the range.
            d = rng.uniform(1.0, 8.0)
            direction = T_cam[:3, :3] @ np.array([rng.uniform(-1, 1), rng.uniform(-0.5, 0.5), -1.0])
        else:
            m = cfg.frame_margin
            u = rng.uniform(-m * width, (1 + m) * width)
            v = rng.uniform(-m * height, (1 + m) * height)
            ray = np.linalg.solve(self.K, [u, v, 1.0])
            direction = T_cam[:3, :3] @ (ray / np.linalg.norm(ray))
            d = rng.uniform(*cfg.distance)
        point = T_cam[:3, 3] + d * direction / np.linalg.norm(direction)
        on_ground = point[2] <= self.bottom
        z = self.bottom if on_ground else min(point[2], cfg.level1_max_height)
        tilt = 0.0 if on_ground else math.radians(cfg.max_tilt_deg)
        rpy = (
            float(np.clip(rng.normal(0, tilt / 2.5), -tilt, tilt)) if tilt else 0.0,
            float(np.clip(rng.normal(0, tilt / 2.5), -tilt, tilt)) if tilt else 0.0,
            rng.uniform(-math.pi, math.pi),
        )
        pos = (float(point[0]), float(point[1]), float(z))
        p.resetBasePositionAndOrientation(self.level1, pos, p.getQuaternionFromEuler(rpy), physicsClientId=c)
        return float(np.linalg.norm(np.subtract(pos, T_cam[:3, 3])))

    def _scenery(self, rng: np.random.Generator, T_cam: np.ndarray, shape_rng: np.random.Generator) -> None:
        c = self.world.client
        if self.cfg.distractor_shapes == "per_image":
            self._new_distractor_shapes(shape_rng)
        floor = [*(rng.uniform(0.25, 0.85) * rng.uniform(0.8, 1.2, 3)).clip(0, 1), 1.0]
        p.changeVisualShape(self.world.floor_id, -1, rgbaColor=floor, physicsClientId=c)
        n = int(rng.integers(0, self.cfg.max_distractors + 1))
        chosen = set(rng.choice(len(self.distractors), size=n, replace=False).tolist()) if n else set()
        for k, (body, height) in enumerate(self.distractors):
            if k not in chosen:
                p.resetBasePositionAndOrientation(body, (300 + k, 300, -50), (0, 0, 0, 1), physicsClientId=c)
                continue
            # Somewhere 1-9 m in front of the camera, standing on the floor.
            ahead = T_cam[:3, 2] * (1, 1, 0)
            ahead /= np.linalg.norm(ahead) + 1e-9
            side = np.array([-ahead[1], ahead[0], 0.0])
            xy = T_cam[:3, 3] + ahead * rng.uniform(1.0, 9.0) + side * rng.uniform(-4.0, 4.0)
            q = p.getQuaternionFromEuler((0, 0, rng.uniform(0, math.pi)))
            p.resetBasePositionAndOrientation(
                body, (float(xy[0]), float(xy[1]), height / 2), q, physicsClientId=c
            )
            p.changeVisualShape(body, -1, rgbaColor=[*rng.uniform(0.05, 0.95, 3), 1.0], physicsClientId=c)


def _worker(args: tuple[DatasetConfig, str, list[int]]) -> list[dict[str, Any]]:
    cfg, out, indices = args
    renderer = _Renderer(cfg)
    try:
        return [asdict(renderer.sample(i, Path(out))) for i in indices]
    finally:
        renderer.close()


def _chunks(n: int, size: int) -> Iterator[list[int]]:
    for start in range(0, n, size):
        yield list(range(start, min(n, start + size)))


def generate(
    cfg: DatasetConfig, out_dir: str | Path, workers: int = 1, progress: bool = True
) -> dict[str, Any]:
    """Render ``cfg.n_images`` labelled images into ``out_dir`` (see the module docstring).

    Returns a summary (counts of positives, negatives, truncated boxes, and box-size quantiles in pixels).
    """
    out = Path(out_dir)
    for sub in ("images", "labels"):
        (out / sub / cfg.split).mkdir(parents=True, exist_ok=True)
    (out / "annotations").mkdir(parents=True, exist_ok=True)
    jobs = [(cfg, str(out), chunk) for chunk in _chunks(cfg.n_images, 25)]
    samples: list[dict[str, Any]] = []
    bar = tqdm(total=cfg.n_images, desc=f"dataset {cfg.split}", unit="img", disable=not progress)
    if workers <= 1:
        for job in jobs:
            samples += _worker(job)
            bar.update(len(job[2]))
    else:
        with mp.get_context("spawn").Pool(workers) as pool:
            for chunk in pool.imap_unordered(_worker, jobs):
                samples += chunk
                bar.update(len(chunk))
    bar.close()
    samples.sort(key=lambda s: s["index"])
    _write_coco(out / "annotations" / f"{cfg.split}.json", samples, cfg)
    _write_data_yaml(out, cfg.split)
    boxes = np.array([s["box"] for s in samples if s["box"] is not None]).reshape(-1, 4)
    tellos = sum(s["tello_box"] is not None for s in samples)
    summary = {
        "out_dir": str(out),
        "split": cfg.split,
        "images": len(samples),
        "positives": int(len(boxes)),
        "negatives": sum(s["box"] is None and s["tello_box"] is None for s in samples),
        "truncated": int(sum(s["truncated"] for s in samples)),
        "renderers": {
            r: sum(s["renderer"] == r for s in samples) for r in sorted({s["renderer"] for s in samples})
        },
        "box_height_px_quantiles": (
            {q: round(float(np.quantile(boxes[:, 3], q / 100)), 1) for q in (5, 50, 95)} if len(boxes) else {}
        ),
    }
    if cfg.pad_view_fraction > 0:
        summary["pad_views"] = sum(s["pad_view"] for s in samples)
    if cfg.link_fraction > 0:
        summary["link"] = {k: sum(s["link"] == k for s in samples) for k in ("coded", "lost")}
    if cfg.tello_fraction > 0:  # ``positives`` counts Level I's boxes, these the Tello's
        heights = np.array([s["tello_box"][3] for s in samples if s["tello_box"] is not None])
        summary["tello"] = int(tellos)
        summary["tello_with_level1"] = sum(
            s["tello_box"] is not None and s["box"] is not None for s in samples
        )
        summary["tello_box_height_px_quantiles"] = (
            {q: round(float(np.quantile(heights, q / 100)), 1) for q in (5, 50, 95)} if len(heights) else {}
        )
    return summary


def _write_coco(path: Path, samples: list[dict[str, Any]], cfg: DatasetConfig) -> None:
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for s in samples:
        images.append(
            {"id": s["index"], "file_name": s["file"], "width": s["width"], "height": s["height"],
             "renderer": s["renderer"], "pad_view": s["pad_view"], "link": s["link"]}
        )  # fmt: skip
        for category, prefix in ((1, ""), (1 + TELLO_CLASS, "tello_")):
            if s[f"{prefix}box"] is None:
                continue
            x, y, w, h = s[f"{prefix}box"]
            annotations.append(
                {
                    "id": len(annotations) + 1,
                    "image_id": s["index"],
                    "category_id": category,
                    # COCO's convention: pixel i covers [i, i + 1), bbox = [x_min, y_min, w, h].
                    "bbox": [x - (w - 1) / 2, y - (h - 1) / 2, w, h],
                    "area": w * h,
                    "iscrowd": 0,
                    "attributes": {"truncated": s[f"{prefix}truncated"],
                                   "visible_px": s[f"{prefix}visible_px"],
                                   "distance_m": s[f"{prefix}distance_m"]},
                }
            )  # fmt: skip
    coco = {
        "info": {"description": "marl_land synthetic Level I (and Tello) dataset", "config": asdict(cfg)},
        "images": images,
        "annotations": annotations,
        "categories": [{"id": i + 1, "name": n} for i, n in enumerate(CLASS_NAMES)],
    }
    path.write_text(json.dumps(coco), encoding="utf-8")


def _write_data_yaml(out: Path, split: str) -> None:
    """The YOLO data file, listing every split generated so far."""
    splits = sorted(q.name for q in (out / "images").iterdir() if q.is_dir())
    lines = [f"path: {out.resolve()}"] + [f"{s}: images/{s}" for s in splits]
    lines += ["names:", *(f"  {i}: {n}" for i, n in enumerate(CLASS_NAMES))]
    (out / "data.yaml").write_text("\n".join(lines) + "\n", encoding="utf-8")
