"""One simulated quadrotor: its PyBullet body, motors, aerodynamics and firmware modes.

At each force update (every control period by default, or every physics step; see
``physics.force_update``) :meth:`Quadrotor.apply_forces` advances the four first-order motors towards
their commanded speeds and applies the resulting wrench, averaged exactly over the interval: the sum of the
rotor thrusts ``kf w_i^2`` (times the ground-effect factor of each rotor's height) acting at the rotor
positions, their drag torques ``km w_i^2``, rotor drag, body drag and the downwash of the other drone.
Forces at the rotor positions are applied as their resultant at the centre of mass plus the moment they
make about it (``sum r_i x F_i``): the same rigid-body wrench with two PyBullet calls instead of eight,
which keeps the simulator fast enough for reinforcement learning (see ``marl-land bench physics``).

Per control step (48 Hz) :meth:`Quadrotor.control` runs the firmware: the mode logic below and the
:class:`~marl_land.sim.control.VelocityController`.

Modes::

    landed  --(rc up/down > 0.2)-->  flying  --(rc up/down < 0, bottom within 1 cm of a surface,
    (motors stopped)                         |  |vz| < 0.25 m/s)--> landed   (motors cut on contact)
                                             +--(tilt > 90 deg or impact > crash_speed)--> crashed
    off: motors killed on request (tests, failures); crashed: motors stopped, for good.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pybullet as p

from marl_land.geometry import Vector
from marl_land.sim import aero
from marl_land.sim.airframe import ROTOR_SPIN, Airframe
from marl_land.sim.control import ControllerGains, VelocityController

Mode = Literal["landed", "flying", "off", "crashed"]
_WORLD_FRAME = p.WORLD_FRAME

TAKEOFF_THRESHOLD = 0.2
"""``rc`` up/down above which a landed drone starts its motors and climbs."""
TOUCHDOWN_HEIGHT = 0.01
"""Bottom clearance (m, height sensor) under which a descending drone is resting and cuts its motors."""
MOTOR_CUT_SPEED = 0.25
"""Vertical speed (m/s) under which a descending drone near a surface cuts its motors: the firmware's
"landed" (a policy's, from its own observation, is ``marl_land.policies.flight.resting``)."""


class Quadrotor:
    """A quadrotor body in a PyBullet client.

    Args:
        client: PyBullet physics client id.
        airframe: physical parameters (see :mod:`marl_land.sim.airframe`).
        position: start position of the centre of mass, world frame, m. ``z`` is raised if needed so that
            the lowest collider does not start inside the ground.
        yaw: start heading, rad (ENU, 0 = body x along world x).
        gains: controller gains (default :class:`ControllerGains`).
        gravity: m/s^2.
    """

    def __init__(
        self,
        client: int,
        airframe: Airframe,
        position: tuple[float, float, float],
        yaw: float,
        gains: ControllerGains | None = None,
        gravity: float = 9.81,
    ) -> None:
        self.client = client
        self.airframe = airframe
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
        # Never let Bullet put a drone to sleep: external forces do not wake a sleeping body, so a drone
        # resting on the ground for 2 s would otherwise ignore its motors at take-off.
        p.changeDynamics(
            self.body_id,
            -1,
            linearDamping=0.0,
            angularDamping=0.0,
            lateralFriction=0.8,
            restitution=0.05,
            activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
            physicsClientId=client,
        )
        self.controller = VelocityController(airframe, gains, gravity)
        self._lag_cache: dict[float, tuple[float, float, float]] = {}
        self._rotors = [
            (float(r[0]), float(r[1]), s) for r, s in zip(airframe.rotor_positions, ROTOR_SPIN, strict=True)
        ]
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
    def control(
        self,
        rc: Vector,
        bottom_clearance: float,
        dt: float,
        position_error: Sequence[float] = (0.0, 0.0, 0.0),
        velocity_error: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Run the firmware for one control period: mode logic, then the controller.

        Args:
            rc: normalised ``[lr, fb, ud, yaw]`` in [-1, 1].
            bottom_clearance: the height sensor's reading, m from the lowest collider to the surface below.
            dt: control period, s.
            position_error, velocity_error: error of the firmware's state estimate, world frame (m, m/s;
                :mod:`marl_land.sim.estimator`): the controller holds and tracks the estimate, so the
                drone moves by the error.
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
            and abs(self.velocity[2]) < MOTOR_CUT_SPEED
        ):
            self.mode = "landed"
        if self.mode == "flying":
            position, velocity = self.position, self.velocity
            if any(position_error) or any(velocity_error):
                position = tuple(a + b for a, b in zip(position, position_error, strict=True))
                velocity = tuple(a + b for a, b in zip(velocity, velocity_error, strict=True))
            self.rotor_commands = self.controller.compute(
                rc, position, self.rotation, velocity, self.angular_velocity, dt
            )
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
        duration: float,
        wind: tuple[float, float, float],
        downwash: float,
        drag: bool,
        ground_effect: bool,
        rho: float,
    ) -> None:
        """Advance the motors by ``duration`` seconds and apply the wrench they make over it.

        PyBullet holds an external force through all the internal sub-steps of one ``stepSimulation``
        call, so the wrench applied is the exact time average over ``duration`` of the lagging motors'
        thrust and torque: with ``w(t) = c + (w0 - c) exp(-t / tau)``, the mean of ``w^2`` is
        ``c^2 + 2 c (w0 - c) m1 + (w0 - c)^2 m2``, ``m1 = tau/T (1 - e^(-T/tau))``,
        ``m2 = tau/(2T) (1 - e^(-2T/tau))``. The impulse delivered is therefore the same as integrating
        the motors at any finer rate. Aerodynamic terms use the state at the start of the interval.

        Args:
            duration: time until the next force update, s (one physics step, or one control period).
            wind: air velocity at the drone, world frame, m/s.
            downwash: downward force of the other drone's wake on this one, N.
            drag: whether rotor and body drag are on.
            ground_effect: whether ground effect is on.
            rho: air density, kg/m^3.
        """
        af = self.airframe
        decay, m1, m2 = self._lag_coefficients(duration)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = self.rotation
        rotor_z = self.position[2] + r8 * af.rotor_height
        use_ge = ground_effect and r8 > 0.0
        kf, radius = af.kf, af.rotor_radius
        thrust = tau_x = tau_y = yaw_sum = speed_sum = 0.0
        speeds = []
        for (x, y, spin), c, w0 in zip(self._rotors, self.rotor_commands, self.rotor_speeds, strict=True):
            d = w0 - c
            speeds.append(c + d * decay)
            mean_w2 = c * c + 2.0 * c * d * m1 + d * d * m2
            f = kf * mean_w2
            if use_ge:
                f *= aero.ground_effect_factor(rotor_z + r6 * x + r7 * y, radius)
            thrust += f
            tau_x += y * f
            tau_y -= x * f
            yaw_sum -= spin * mean_w2
            speed_sum += c + d * m1
        self.rotor_speeds = speeds
        tau_z = af.km * yaw_sum
        self.thrust = thrust

        vx, vy, vz = self.velocity
        ax, ay, az = vx - wind[0], vy - wind[1], vz - wind[2]
        fbx = fby = fx = fy = fz = 0.0
        if drag:
            k = aero.rotor_drag_coefficient(kf, radius, af.rotor_drag_kappa, speed_sum)
            # Rotor drag opposes the in-plane (body x, y) airspeed.
            fbx = -k * (r0 * ax + r3 * ay + r6 * az)
            fby = -k * (r1 * ax + r4 * ay + r7 * az)
            fx, fy, fz = aero.parasitic_drag((ax, ay, az), af.cd_area_xy, af.cd_area_z, rho)
        fdw = self.last_downwash = downwash
        force = (
            r0 * fbx + r1 * fby + r2 * thrust + fx,
            r3 * fbx + r4 * fby + r5 * thrust + fy,
            r6 * fbx + r7 * fby + r8 * thrust + fz - fdw,
        )
        self.last_force = force
        cid = self.client
        p.applyExternalForce(self.body_id, -1, force, self.position, _WORLD_FRAME, physicsClientId=cid)
        torque = (
            r0 * tau_x + r1 * tau_y + r2 * tau_z,
            r3 * tau_x + r4 * tau_y + r5 * tau_z,
            r6 * tau_x + r7 * tau_y + r8 * tau_z,
        )
        p.applyExternalTorque(self.body_id, -1, torque, _WORLD_FRAME, physicsClientId=cid)

    def _lag_coefficients(self, duration: float) -> tuple[float, float, float]:
        """``(exp(-T/tau), m1, m2)`` of the motor-lag average over ``T = duration`` (cached)."""
        cached = self._lag_cache.get(duration)
        if cached is None:
            tau = self.airframe.motor_tau
            e1, e2 = math.exp(-duration / tau), math.exp(-2.0 * duration / tau)
            cached = (e1, tau / duration * (1.0 - e1), tau / (2.0 * duration) * (1.0 - e2))
            self._lag_cache[duration] = cached
        return cached
