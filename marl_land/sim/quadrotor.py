"""One simulated quadrotor: its PyBullet body, motors, aerodynamics and firmware modes.

Per physics step (240 Hz by default) :meth:`Quadrotor.apply_forces` advances the four first-order motors
towards their commanded speeds and applies the resulting wrench: the sum of the rotor thrusts
``kf w_i^2`` (times the ground-effect factor of each rotor's height) acting at the rotor positions, their
drag torques ``km w_i^2``, rotor drag, body drag and the downwash of the other drone. Forces at the rotor
positions are applied as their resultant force at the centre of mass plus the moment they make about it
(``sum r_i x F_i``), which is the same rigid-body wrench with two PyBullet calls instead of eight; this
keeps the simulator fast enough for reinforcement learning (see ``marl-land bench physics``).

Per control step (48 Hz) :meth:`Quadrotor.control` runs the firmware: the mode logic below and the
:class:`~marl_land.sim.control.VelocityController`.

Modes::

    landed  --(rc up/down > 0.2)-->  flying  --(rc up/down < 0, bottom within 3 cm of a surface,
    (motors stopped)                         |  |vz| < 0.25 m/s)--> landed   (motors cut on contact)
                                             +--(tilt > 90 deg or impact > crash_speed)--> crashed
    off: motors killed on request (tests, failures); crashed: motors stopped, for good.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import pybullet as p

from marl_land.sim import aero
from marl_land.sim.airframe import ROTOR_SPIN, Airframe
from marl_land.sim.control import ControllerGains, VelocityController

Mode = Literal["landed", "flying", "off", "crashed"]

TAKEOFF_THRESHOLD = 0.2
"""``rc`` up/down above which a landed drone starts its motors and climbs."""
TOUCHDOWN_HEIGHT = 0.03
"""Bottom clearance (m, from the height sensor) under which a descending drone cuts its motors."""
TOUCHDOWN_SPEED = 0.25
"""Vertical speed (m/s) under which a drone near a surface is considered resting on it."""


class Quadrotor:
    """A quadrotor body in a PyBullet client.

    Args:
        client: PyBullet physics client id.
        airframe: physical parameters (see :mod:`marl_land.sim.airframe`).
        position: start position of the centre of mass, world frame, m. ``z`` is raised if needed so that
            the lowest collider does not start inside the ground.
        yaw: start heading, rad (ENU, 0 = body x along world x).
        physics_dt: physics step, s.
        gains: controller gains (default :class:`ControllerGains`).
        gravity: m/s^2.
    """

    def __init__(
        self,
        client: int,
        airframe: Airframe,
        position: tuple[float, float, float],
        yaw: float,
        physics_dt: float,
        gains: ControllerGains | None = None,
        gravity: float = 9.81,
    ) -> None:
        self.client = client
        self.airframe = airframe
        self.physics_dt = physics_dt
        self.gravity = gravity
        x, y, z = position
        z = max(z, airframe.bottom + 1e-4)
        self.body_id = p.loadURDF(
            str(airframe.urdf_path),
            [x, y, z],
            p.getQuaternionFromEuler([0.0, 0.0, yaw]),
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        # Quadrotors fly in air, not treacle: no artificial damping; contacts need some friction.
        p.changeDynamics(
            self.body_id, -1, linearDamping=0.0, angularDamping=0.0, lateralFriction=0.8,
            restitution=0.05, physicsClientId=client,
        )
        self.controller = VelocityController(airframe, gains, gravity)
        self._alpha = 1.0 - math.exp(-physics_dt / airframe.motor_tau)
        self._rotor_xy = [tuple(r[:2]) for r in airframe.rotor_positions]
        self.mode: Mode = "landed"
        self.rotor_speeds = [0.0, 0.0, 0.0, 0.0]
        self.rotor_commands = [0.0, 0.0, 0.0, 0.0]
        self.thrust = 0.0
        """Total rotor thrust of the last physics step, N (ground effect included)."""
        self.last_force = (0.0, 0.0, 0.0)
        """Total aerodynamic force of the last physics step, world frame, N (for inspection and tests)."""
        self.last_downwash = 0.0
        self.read_state()

    # ------------------------------------------------------------------------------------------- state
    def read_state(self) -> None:
        """Cache position, orientation, rotation matrix and velocities from PyBullet."""
        c = self.client
        self.position, self.quaternion = p.getBasePositionAndOrientation(self.body_id, physicsClientId=c)
        self.velocity, self.angular_velocity = p.getBaseVelocity(self.body_id, physicsClientId=c)
        self.rotation = p.getMatrixFromQuaternion(self.quaternion, physicsClientId=c)  # row-major 3x3

    @property
    def rotation_matrix(self) -> np.ndarray:
        """Body-to-world rotation, 3x3."""
        return np.asarray(self.rotation, dtype=float).reshape(3, 3)

    @property
    def body_rates(self) -> np.ndarray:
        """Angular velocity in the body frame, rad/s."""
        return self.rotation_matrix.T @ np.asarray(self.angular_velocity)

    @property
    def airborne(self) -> bool:
        return self.mode == "flying"

    # ------------------------------------------------------------------------------------- firmware
    def control(self, rc: np.ndarray, bottom_clearance: float, dt: float) -> None:
        """Run the firmware for one control period: mode logic, then the controller.

        Args:
            rc: normalised ``[lr, fb, ud, yaw]`` in [-1, 1].
            bottom_clearance: the height sensor's reading, m from the lowest collider to the surface below.
            dt: control period, s.
        """
        ud = float(rc[2])
        if self.mode == "landed" and ud > TAKEOFF_THRESHOLD:
            self.mode = "flying"
            r = self.rotation
            self.controller.reset(math.atan2(r[3], r[0]))
        if (
            self.mode == "flying"
            and ud < 0.0
            and bottom_clearance <= TOUCHDOWN_HEIGHT
            and abs(self.velocity[2]) < TOUCHDOWN_SPEED
        ):
            self.mode = "landed"
        if self.mode == "flying":
            cmd = self.controller.compute(
                rc, self.rotation_matrix, np.asarray(self.velocity), self.body_rates, dt
            )
            self.rotor_commands = [float(w) for w in cmd]
        else:
            self.rotor_commands = [0.0, 0.0, 0.0, 0.0]

    def kill(self) -> None:
        """Stop the motors now (they spin down with their time constant) and stay off."""
        self.mode = "off"
        self.rotor_commands = [0.0, 0.0, 0.0, 0.0]

    def crash(self) -> None:
        self.mode = "crashed"
        self.rotor_commands = [0.0, 0.0, 0.0, 0.0]

    # --------------------------------------------------------------------------------------- physics
    def apply_forces(
        self,
        wind: tuple[float, float, float],
        downwash_w: float,
        drag: bool,
        ground_effect: bool,
        rho: float,
    ) -> None:
        """Advance the motors one physics step and apply this step's wrench (uses the cached state).

        Args:
            wind: air velocity at the drone, world frame, m/s.
            downwash_w: downward air speed of the other drone's wake at this drone, m/s.
            drag: whether rotor and body drag are on.
            ground_effect: whether ground effect is on.
            rho: air density, kg/m^3.
        """
        af = self.airframe
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = self.rotation
        px, py, pz = self.position
        alpha = self._alpha
        kf = af.kf
        rotor_z = pz + r8 * af.rotor_height
        upright = r8 > 0.0
        thrust = tau_x = tau_y = yaw_sum = speed_sum = 0.0
        speeds = self.rotor_speeds
        cmds = self.rotor_commands
        for i in range(4):
            w = speeds[i] + alpha * (cmds[i] - speeds[i])  # exact first-order lag over one step
            speeds[i] = w
            w2 = w * w
            x, y = self._rotor_xy[i]
            f = kf * w2
            if ground_effect and upright:
                f *= aero.ground_effect_factor(rotor_z + r6 * x + r7 * y, af.rotor_radius)
            thrust += f
            tau_x += y * f
            tau_y -= x * f
            yaw_sum -= ROTOR_SPIN[i] * w2
            speed_sum += w
        tau_z = af.km * yaw_sum
        self.thrust = thrust

        vx, vy, vz = self.velocity
        ax, ay, az = vx - wind[0], vy - wind[1], vz - wind[2]
        fbx = fby = 0.0
        fx = fy = fz = 0.0
        if drag:
            c = aero.rotor_drag_coefficient(kf, af.rotor_radius, af.rotor_drag_kappa, speed_sum)
            # Rotor drag opposes the in-plane (body x, y) airspeed.
            fbx = -c * (r0 * ax + r3 * ay + r6 * az)
            fby = -c * (r1 * ax + r4 * ay + r7 * az)
            fx, fy, fz = aero.parasitic_drag((ax, ay, az), af.cd_area_xy, af.cd_area_z, rho)
        fdw = aero.downwash_force(downwash_w, af.disc_area, rho) if downwash_w > 0.0 else 0.0
        self.last_downwash = fdw
        force = (
            r0 * fbx + r1 * fby + r2 * thrust + fx,
            r3 * fbx + r4 * fby + r5 * thrust + fy,
            r6 * fbx + r7 * fby + r8 * thrust + fz - fdw,
        )
        self.last_force = force
        c = self.client
        p.applyExternalForce(self.body_id, -1, force, self.position, p.WORLD_FRAME, physicsClientId=c)
        torque = (
            r0 * tau_x + r1 * tau_y + r2 * tau_z,
            r3 * tau_x + r4 * tau_y + r5 * tau_z,
            r6 * tau_x + r7 * tau_y + r8 * tau_z,
        )
        p.applyExternalTorque(self.body_id, -1, torque, p.WORLD_FRAME, physicsClientId=c)
