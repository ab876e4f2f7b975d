"""The simulated scene: a :class:`~marl_land.config.WorldSpec` built in PyBullet and stepped.

:class:`World` owns one PyBullet client (``DIRECT`` unless a GUI is asked for), the static scene (floor,
tag boards, tags, each drone's landing site: a pad with its tag or a zone marking), one :class:`Quadrotor`
body per drone of the world file (two in the paper's lab, any number >= 2) and their cameras.
:meth:`World.step` advances one control period: the firmware of each drone turns its ``rc`` command into
motor commands, then ``physics_hz / control_hz`` rigid-body steps run with all aerodynamic
effects. Forces are updated once per control period (``physics.force_update = "control"``, PyBullet holding
them through its sub-steps) or before every physics step (``"physics"``); contact checks follow each update.

Everything here is ground truth. The environment decides what an agent may observe; this module knows
nothing of policies, perception or learning.

Events (``World.events``, appended in time order, each a dict with ``"time"`` in s and ``"type"``):

* ``"contact"`` -- two drones touched (``"drones"``: their names, in priority order; ``"position"``: a
  contact point, world frame).
* ``"landed"`` -- a drone cut its motors resting on a surface (``"drone"``, ``"surface"``: ``"ground"``,
  ``"pad"``, ``"board"`` or another drone's name; ``"position"``: its centre of mass, world frame;
  ``"on_target"``: inside its own site, pad or zone).
* ``"crash"`` -- tilt beyond 90 deg or an impact faster than the airframe's ``crash_speed``
  (``"drone"``, ``"reason"``, ``"speed"``).
* ``"takeoff"`` -- a drone started its motors (``"drone"``).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p

from marl_land.config import CameraSpec, PadSpec, WorldSpec, load_world
from marl_land.geometry import Vector, camera_mount
from marl_land.sim import aero
from marl_land.sim.airframe import Airframe
from marl_land.sim.camera import (
    Camera,
    ImageEffects,
    Intrinsics,
    Lighting,
    look_at,
    pose_matrix,
)
from marl_land.sim.control import ControllerGains
from marl_land.sim.estimator import FlowDrift
from marl_land.sim.quadrotor import Quadrotor
from marl_land.sim.renderer import c_stdout_to_stderr, enable_egl, forget_client, resolve_renderer
from marl_land.sim.tags import create_tag_body

CONTACT_TOLERANCE = 1e-3
"""Contact points farther apart than this (m) are Bullet's look-ahead margin, not touching."""
_ZERO_RC = (0.0, 0.0, 0.0, 0.0)
RANGE_MAX = 10.0
"""Range of the downward height sensor, m."""


def _touching(contacts: tuple) -> list:
    """The contact points that touch or penetrate (field 8 is the signed distance, m)."""
    return [c for c in contacts if c[8] <= CONTACT_TOLERANCE]


# camera_mount(spec) -> T_body_camera comes from marl_land.geometry (shared with perception, no PyBullet) and
# stays importable from here.


def camera_intrinsics(spec: CameraSpec) -> Intrinsics:
    """Nominal intrinsics (at ``spec.resolution``) of a camera spec; ideal pinhole, no distortion."""
    w, h = spec.resolution
    return Intrinsics.from_fov(w, h, spec.fov_deg, axis=spec.fov_axis)


class World:
    """A PyBullet scene built from a world spec.

    Args:
        spec: a :class:`WorldSpec`, or the name/path of a world file.
        seed: seeds the wind gusts (PyBullet itself is deterministic).
        gui: open the PyBullet GUI instead of a headless client.
        gains: controller gains per drone name (defaults otherwise).
    """

    def __init__(
        self,
        spec: WorldSpec | str | Path = "paper_lab",
        seed: int = 0,
        gui: bool = False,
        gains: dict[str, ControllerGains] | None = None,
    ) -> None:
        self.spec = spec if isinstance(spec, WorldSpec) else load_world(spec)
        phys = self.spec.physics
        self.physics_dt = 1.0 / phys.physics_hz
        self.control_dt = 1.0 / phys.control_hz
        self.substeps = phys.physics_hz // phys.control_hz
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        self._closed = False
        c = self.client
        p.resetSimulation(physicsClientId=c)
        self.renderer = resolve_renderer(self.spec.renderer)
        """The renderer drawing this world's cameras (``gl``, ``tiny`` or ``egl``; ``auto`` resolved)."""
        # PyBullet's EGL plugin only draws bodies created after it was loaded.
        if self.renderer == "egl" and not enable_egl(c):
            self.renderer = "tiny"
        # In "control" mode one stepSimulation call runs all the rigid-body sub-steps of a control period
        # with the forces held; in "physics" mode each call is one physics step.
        per_call = self.substeps if phys.force_update == "control" else 1
        self.calls_per_control = self.substeps // per_call
        """``stepSimulation`` calls per control period (1, or ``substeps`` with per-step forces)."""
        self.force_dt = per_call * self.physics_dt
        """Interval between force updates, s."""
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.force_dt,
            numSubSteps=per_call,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        p.setGravity(0.0, 0.0, -phys.gravity, physicsClientId=c)
        self._surfaces: dict[int, str] = {}
        self._build_scene()
        gains = gains or {}
        self.drones: dict[str, Quadrotor] = {}
        self.cameras: dict[str, Camera] = {}
        self.names = self.spec.names
        """The drone names, highest priority first."""
        for name in self.names:
            ds = self.spec.drones[name]
            quad = Quadrotor(
                c,
                Airframe.from_urdf(ds.airframe),
                ds.start.position,
                ds.start.yaw,
                gains.get(name),
                phys.gravity,
            )
            self.drones[name] = quad
            self._surfaces[quad.body_id] = name
        # One seed drives everything random: gusts first, then each camera's noise stream.
        self.rng = np.random.default_rng(seed)
        camera_rngs = dict(zip(self.names, self.rng.spawn(len(self.names)), strict=True))
        for name in self.names:
            cam = self.spec.drones[name].camera
            fx = cam.effects
            self.cameras[name] = Camera(
                c,
                camera_intrinsics(cam),
                camera_mount(cam),
                near=cam.near,
                far=cam.far,
                grayscale=cam.grayscale,
                renderer=self.renderer,
                render_size=cam.render_resolution,
                effects=ImageEffects(fx.noise_std, fx.blur_sigma_px, fx.exposure),
                rng=camera_rngs[name],
            )
        self.gusts = aero.Gusts(phys.wind.gust_std, phys.wind.gust_time_constant, self.rng)
        # Spawning leaves the gusts' and cameras' streams as they were: a world without sensor models
        # draws exactly what it drew before they existed.
        self.estimators: dict[str, FlowDrift] = {
            name: FlowDrift(estimate, self.rng.spawn(1)[0])
            for name in self.names
            if (estimate := self.spec.drones[name].sensors.position_estimate) is not None
        }
        """Drone name -> the error of its firmware's optical-flow estimate (:mod:`marl_land.sim.estimator`);
        drones without one fly on the truth."""
        self.time = 0.0
        # An explicit light, inside the range the detector's synthetic data is drawn from (PyBullet's
        # implicit default light lies outside it, and the detector then misses Level I more often).
        self.lighting = Lighting()
        self.events: list[dict[str, Any]] = []
        self._in_contact = dict.fromkeys(self.names, False)
        # For the contact checks after every force update: body id -> drone, drone -> priority rank.
        self._drone_of_body = {quad.body_id: name for name, quad in self.drones.items()}
        self._rank = {name: i for i, name in enumerate(self.names)}
        self._touching_pairs: set[tuple[str, str]] = set()
        self.wind = tuple(phys.wind.steady)
        self._gusts: list[tuple[float, float, tuple[float, float, float]]] = []
        for quad in self.drones.values():
            quad.read_state()

    def add_gust(self, start: float, duration: float, peak: tuple[float, float, float] | list[float]) -> None:
        """Add a discrete gust (:func:`~marl_land.sim.aero.discrete_gust`, "1 - cosine") to the wind:
        from ``start`` for ``duration`` s (simulated time), ``peak`` the world-frame velocity at its
        middle, m/s. A scenario's ``gust`` fault (:mod:`marl_land.envs.faults`)."""
        if not (math.isfinite(start) and math.isfinite(duration) and duration > 0) or len(peak) != 3:
            raise ValueError(
                f"gust: expected finite start, duration > 0 and a 3-vector, got {start, duration, peak}"
            )
        self._gusts.append((float(start), float(duration), (float(peak[0]), float(peak[1]), float(peak[2]))))

    # ------------------------------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        c, s = self.client, self.spec
        plane_col = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        floor_vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[15, 15, 0.001], rgbaColor=[*s.floor_color, 1], physicsClientId=c
        )
        self.floor_id = p.createMultiBody(0, plane_col, floor_vis, [0, 0, 0], physicsClientId=c)
        p.changeDynamics(self.floor_id, -1, lateralFriction=0.8, physicsClientId=c)
        self._surfaces[self.floor_id] = "ground"
        for board in s.boards:
            w, h, t = board.size
            q = p.getQuaternionFromEuler(board.rpy)
            # The position is the face centre; the box extends behind the face (board -z).
            offset = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3) @ [0, 0, -t / 2]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[w / 2, h / 2, t / 2], physicsClientId=c)
            vis = p.createVisualShape(
                p.GEOM_BOX, halfExtents=[w / 2, h / 2, t / 2], rgbaColor=[*board.color, 1], physicsClientId=c
            )
            body = p.createMultiBody(0, col, vis, list(np.add(board.position, offset)), q, physicsClientId=c)
            self._surfaces[body] = "board"
        self.tag_bodies = [
            create_tag_body(c, t.id, t.size, t.position, p.getQuaternionFromEuler(t.rpy)) for t in s.tags
        ]
        self.site_bodies: dict[str, int] = {}
        """Drone name -> the body of its landing site (a pad's tile or a zone's marking)."""
        self.pad_tag_bodies: dict[str, int] = {}
        """Drone name -> the tag body at the centre of its pad (drones landing on a pad)."""
        for name, drone in s.drones.items():
            site = drone.site
            if site.kind == "pad":
                self.site_bodies[name], self.pad_tag_bodies[name] = self._build_pad(site)
            else:
                zx, zy, zz = site.position
                zone_vis = p.createVisualShape(
                    p.GEOM_CYLINDER,
                    radius=site.radius,
                    length=0.002,
                    rgbaColor=[0.2, 0.45, 0.85, 1],
                    physicsClientId=c,
                )
                self.site_bodies[name] = p.createMultiBody(
                    0, -1, zone_vis, [zx, zy, zz + 0.0012], physicsClientId=c
                )

    def _build_pad(self, pad: PadSpec) -> tuple[int, int]:
        """A pad's tile (a surface drones land on) and its tag; returns their body ids."""
        c = self.client
        (pw, pl), th = pad.size, pad.thickness
        q = p.getQuaternionFromEuler([0, 0, pad.yaw])
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[pw / 2, pl / 2, th / 2], physicsClientId=c)
        vis = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[pw / 2, pl / 2, th / 2],
            rgbaColor=[0.97, 0.97, 0.97, 1],
            physicsClientId=c,
        )
        x, y, z = pad.position
        body = p.createMultiBody(0, col, vis, [x, y, z + th / 2], q, physicsClientId=c)
        p.changeDynamics(body, -1, lateralFriction=0.8, physicsClientId=c)
        self._surfaces[body] = "pad"
        return body, create_tag_body(c, pad.tag_id, pad.tag_size, (x, y, z + th + 5e-4), q)

    # ---------------------------------------------------------------------------------------- stepping
    def step(self, commands: Mapping[str, Vector] | None = None) -> None:
        """Advance one control period.

        Args:
            commands: normalised ``rc`` command ``[lr, fb, ud, yaw]`` in [-1, 1] per drone name; a drone
                without one gets zeros (hover if flying, stay down if landed).
        """
        commands = commands or {}
        for name, quad in self.drones.items():
            rc = commands.get(name, _ZERO_RC)
            # One isfinite on the sum catches any NaN or infinity (inf - inf is NaN too).
            if len(rc) != 4 or not math.isfinite(sum(rc)):
                raise ValueError(f"command for {name}: expected 4 finite numbers, got {rc!r}")
            was = quad.mode
            # The firmware reads its height sensor only to detect touch-down while descending.
            clearance = self.bottom_clearance(name) if quad.mode == "flying" and rc[2] < 0 else RANGE_MAX
            drift = self.estimators.get(name)
            if drift is None:
                quad.control(rc, clearance, self.control_dt)
            else:
                # The firmware flies its estimate; the height above the floor scales the flow's error.
                drift.step(self.control_dt, quad.position[2])
                quad.control(rc, clearance, self.control_dt, drift.position, drift.velocity)
            if quad.mode != was:
                self._on_mode_change(name, was)
        for _ in range(self.calls_per_control):
            self._advance()

    def _advance(self) -> None:
        """Update the forces, then step the physics by one force interval (one or several sub-steps)."""
        phys = self.spec.physics
        eff = phys.effects
        dt = self.force_dt
        gust = self.gusts.step(dt)
        wind = (self.wind[0] + gust[0], self.wind[1] + gust[1], self.wind[2] + gust[2])
        for start, duration, peak in self._gusts:
            k = aero.discrete_gust(self.time, start, duration, 1.0)
            if k:
                wind = (wind[0] + k * peak[0], wind[1] + k * peak[1], wind[2] + k * peak[2])
        quads = [self.drones[n] for n in self.names]
        downwash = [0.0] * len(quads)
        if eff.downwash:
            # Each drone in every other's wake; a wake uses the upper drone's thrust of the previous update.
            for i, lower in enumerate(quads):
                x2, y2, z2 = lower.position
                for upper in quads:
                    if upper is lower:
                        continue
                    x1, y1, z1 = upper.position
                    d_xy = math.hypot(x2 - x1, y2 - y1)
                    dz = z1 + upper.airframe.rotor_height - (z2 + lower.airframe.rotor_height)  # > 0: above
                    downwash[i] += aero.downwash_force(
                        upper.thrust, upper.airframe.disc_area, lower.airframe.disc_area, dz, d_xy
                    )
        for quad, dw in zip(quads, downwash, strict=True):
            quad.apply_forces(dt, wind, dw, eff.drag, eff.ground_effect, phys.air_density)
        pre_velocity = {n: q.velocity for n, q in zip(self.names, quads, strict=True)}
        p.stepSimulation(physicsClientId=self.client)
        self.time += dt
        for quad in quads:
            quad.read_state()
        self._check_contacts(pre_velocity)

    def _check_contacts(self, pre_velocity: dict[str, tuple[float, float, float]]) -> None:
        c = self.client
        contacts = {
            n: _touching(p.getContactPoints(bodyA=self.drones[n].body_id, physicsClientId=c))
            for n in self.names
        }
        pairs: dict[tuple[str, str], tuple] = {}
        for name, points in contacts.items():
            for k in points:
                other = self._drone_of_body.get(k[2])
                if other is not None and self._rank[other] > self._rank[name]:
                    pairs.setdefault((name, other), k)
        for pair, k in pairs.items():
            if pair not in self._touching_pairs:
                self.events.append(
                    {"time": self.time, "type": "contact", "drones": list(pair), "position": list(k[5])}
                )
        self._touching_pairs = set(pairs)
        for name, quad in self.drones.items():
            if quad.mode == "crashed":
                continue
            if quad.rotation[8] < 0.0:
                self._crash(name, "tilt beyond 90 deg", 0.0)
                continue
            now = bool(contacts[name])
            if now and not self._in_contact[name]:
                speed = math.sqrt(sum(v * v for v in pre_velocity[name]))
                if speed > quad.airframe.crash_speed:
                    self._crash(name, "impact", speed)
            self._in_contact[name] = now

    def _crash(self, name: str, reason: str, speed: float) -> None:
        self.drones[name].crash()
        self.events.append(
            {"time": self.time, "type": "crash", "drone": name, "reason": reason, "speed": speed}
        )

    def _on_mode_change(self, name: str, was: str) -> None:
        quad = self.drones[name]
        if quad.mode == "flying" and was == "landed":
            self.events.append({"time": self.time, "type": "takeoff", "drone": name})
        elif quad.mode == "landed":
            surface = self.surface_below(name)
            self.events.append(
                {
                    "time": self.time,
                    "type": "landed",
                    "drone": name,
                    "surface": surface,
                    "position": list(quad.position),
                    "on_target": self.on_target(name),
                }
            )

    # ---------------------------------------------------------------------------------------- sensors
    def bottom_clearance(self, name: str) -> float:
        """Height-sensor reading of a drone (m): from its lowest collider straight down to a surface.

        A downward ray, as a ToF sensor sees: it hits the pad, the other drone or the floor. It starts at
        the centre of mass, inside the drone's own collider, which Bullet's ray test does not report.
        :data:`RANGE_MAX` when nothing is within range.
        """
        quad = self.drones[name]
        x, y, z = quad.position
        hit = p.rayTest((x, y, z), (x, y, z - RANGE_MAX), physicsClientId=self.client)[0]
        return RANGE_MAX if hit[0] < 0 else max(0.0, hit[2] * RANGE_MAX - quad.airframe.bottom)

    def range_footprint(self, name: str, half_angle: float) -> list[float]:
        """What a downward range sensor's footprint meets: the lengths (m, from the drone's centre of mass)
        of five rays, the sensor's axis (body -z: it tilts with the drone) and four on its rim at
        ``half_angle`` rad from it (body +x, -x, +y, -y); :data:`RANGE_MAX` for a ray that meets nothing."""
        quad = self.drones[name]
        origin = np.asarray(quad.position)
        r = quad.rotation_matrix
        s, c = math.sin(half_angle), math.cos(half_angle)
        axes = np.array([(0.0, 0.0, -1.0), (s, 0.0, -c), (-s, 0.0, -c), (0.0, s, -c), (0.0, -s, -c)])
        ends = origin + RANGE_MAX * (axes @ r.T)
        hits = p.rayTestBatch([origin.tolist()] * 5, ends.tolist(), physicsClientId=self.client)
        return [RANGE_MAX if hit[0] < 0 else hit[2] * RANGE_MAX for hit in hits]

    def surface_below(self, name: str) -> str:
        """Name of what the drone rests on (its contacts first, else the surface under it)."""
        quad = self.drones[name]
        contacts = _touching(p.getContactPoints(bodyA=quad.body_id, physicsClientId=self.client))
        for contact in sorted(contacts, key=lambda c: c[8]):
            if contact[2] in self._surfaces:
                return self._surfaces[contact[2]]
        x, y, z = quad.position
        hit = p.rayTest([x, y, z], [x, y, z - RANGE_MAX], physicsClientId=self.client)[0]
        return self._surfaces.get(hit[0], "ground")

    def on_target(self, name: str) -> bool:
        """Whether the drone's centre is over its own landing site (inside its pad's tile or zone's disc)."""
        x, y, _ = self.drones[name].position
        site = self.spec.site(name)
        if site.kind == "pad":
            c, s = math.cos(-site.yaw), math.sin(-site.yaw)
            dx, dy = x - site.position[0], y - site.position[1]
            lx, ly = c * dx - s * dy, s * dx + c * dy
            return abs(lx) <= site.size[0] / 2 and abs(ly) <= site.size[1] / 2
        return math.dist((x, y), site.position[:2]) <= site.radius

    @property
    def drones_touching(self) -> bool:
        """Whether any two drones touched at the last contact check (after the last physics step)."""
        return bool(self._touching_pairs)

    def touching(self, name: str) -> list[str]:
        """The drones ``name`` touched at the last contact check."""
        return [b if a == name else a for a, b in self._touching_pairs if name in (a, b)]

    def T_world_body(self, name: str) -> np.ndarray:
        """Ground-truth pose of a drone's body frame, 4x4."""
        quad = self.drones[name]
        return pose_matrix(quad.position, quad.quaternion)

    def render_camera(self, name: str) -> np.ndarray:
        """Render a drone's own camera (uint8, HxWx3 RGB or HxW grayscale) under :attr:`lighting`."""
        return self.cameras[name].render(self.T_world_body(name), self.lighting)

    def render_overview(
        self,
        width: int = 640,
        height: int = 480,
        eye: tuple[float, float, float] | None = None,
        target: tuple[float, float, float] | None = None,
        fov_deg: float = 60.0,
    ) -> np.ndarray:
        """An RGB overview frame of the scene from a fixed external camera (uint8 HxWx3).

        By default it looks at the landing sites (their centroid) from behind and to the left of the drones'
        starts.
        """
        if target is None:
            sites = np.array([d.site.position for d in self.spec.drones.values()])
            cx, cy = sites[:, :2].mean(axis=0)
            target = (float(cx), float(cy) - 0.4, 0.5)
        if eye is None:
            eye = (target[0] - 2.6, target[1] - 3.6, 2.4)
        intr = Intrinsics.from_fov(width, height, fov_deg, axis="horizontal")
        cam = Camera(self.client, intr, np.eye(4), near=0.05, far=40.0, renderer=self.renderer)
        return cam.render(look_at(eye, target), self.lighting)

    # ------------------------------------------------------------------------------------------ admin
    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if not self._closed:
            # PyBullet's EGL plugin prints its teardown on C's stdout (kept off the CLI's --json output).
            with c_stdout_to_stderr() if self.renderer == "egl" else contextlib.nullcontext():
                p.disconnect(physicsClientId=self.client)
            forget_client(self.client)  # PyBullet reuses client ids; drop the renderer state kept for it
            self._closed = True

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()
