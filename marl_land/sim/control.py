"""Onboard flight controller: ``rc`` velocity command -> attitude -> body rates -> motor speeds.

This is the firmware of each simulated drone, the part that a Tello or a QDrone runs itself; policies
only send it the ``rc`` command. The cascade:

1. **Velocity loop** (PI, world frame): the normalised ``rc`` command ``[lr, fb, ud, yaw]`` in [-1, 1] is
   turned into a velocity set-point in the heading frame (``fb`` along body x projected on the ground,
   ``lr`` to the right, ``ud`` up) scaled by the airframe's limits (1.0 = 100 cm/s and 100 deg/s for the
   Tello SDK's scale). With the sticks centred (horizontal pair, or up/down, within ``HOLD_DEADBAND``) the
   firmware holds position instead, as the Tello's downward vision system and the QDrone's position
   controller do: the set-point becomes ``kp_pos`` times the error to the point where the drone comes to
   rest (its position plus its braking distance when the sticks were released). The position and
   velocity it works on are the firmware's estimate: the truth plus, for a drone with optical-flow
   positioning (``sensors.position_estimate``), the drifting error of :mod:`marl_land.sim.estimator`.
   A policy never sees either.
2. **Attitude loop**: the desired acceleration fixes the thrust direction (tilt limited), the integrated yaw
   rate the heading; the geometric SO(3) controller of Lee, Leok & McClamroch (2010) gives body torques
   from the attitude and rate errors, with gains set from the airframe's inertia and a chosen bandwidth,
   so both airframes get the same closed-loop dynamics shape without hand tuning per mass.
3. **Mixer**: collective thrust and torques -> per-rotor thrust (X layout) -> rotor speeds, clipped to
   the motor limits. When the motors saturate, yaw authority is given up first.

Rates, in Hz, are those of ``physics.control_hz`` (48 by default): the controller runs once per control
period and the motor lag and rigid-body dynamics run at the physics rate in between.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from marl_land.geometry import Vector, wrap_angle
from marl_land.sim import aero
from marl_land.sim.airframe import Airframe

HOLD_DEADBAND = 0.01
"""``|rc|`` below which a stick counts as centred and the firmware holds position on that axis."""


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the cascade, SI units.

    ``kp_vel`` (1/s) and ``ki_vel`` (1/s^2) act on velocity error per axis group (xy, z). The attitude loop
    is set by a natural frequency ``att_omega`` (rad/s) and damping ``att_zeta``; torques are
    ``-J (w^2 e_R + 2 zeta w e_Omega)``, i.e. a second-order response per axis.
    """

    # Chosen with ``marl-land bench control``: < 5 % overshoot and < 1 s settling on both airframes.
    kp_vel_xy: float = 2.5
    ki_vel_xy: float = 0.4
    kp_vel_z: float = 3.0
    ki_vel_z: float = 0.5
    kp_pos: float = 1.2
    """Position-hold gain with centred sticks, 1/s."""
    att_omega: float = 14.0
    att_zeta: float = 0.9
    yaw_omega: float = 5.0
    integral_limit: float = 2.0
    """Bound on each velocity integrator, m/s * s, against wind-up while saturated or in contact."""


class VelocityController:
    """Cascaded velocity/attitude controller of one airframe (see module docstring).

    Args:
        airframe: the physical parameters (mass, inertia, rotor layout, limits).
        gains: loop gains; defaults suit both shipped airframes.
        gravity: m/s^2.
    """

    def __init__(self, airframe: Airframe, gains: ControllerGains | None = None, gravity: float = 9.81):
        self.airframe = airframe
        self.gains = gains or ControllerGains()
        self.gravity = gravity
        self._J = tuple(float(j) for j in airframe.inertia)
        self._mixer_inv = np.linalg.inv(airframe.mixer_matrix()).tolist()
        self._f_max = airframe.kf * airframe.max_rotor_speed**2
        self._f_min = airframe.kf * airframe.min_rotor_speed**2
        self._tan_max_tilt = math.tan(airframe.max_tilt)
        # Feed-forward of the rotor drag the airframe will meet at the set-point speed (1/s), so that the
        # integrator only mops up model error instead of lagging behind every speed change.
        self._drag_ff = (
            aero.rotor_drag_coefficient(
                airframe.kf,
                airframe.rotor_radius,
                airframe.rotor_drag_kappa,
                4.0 * airframe.hover_rotor_speed(gravity),
            )
            / airframe.mass
        )
        self.reset(0.0)

    def reset(self, yaw: float) -> None:
        """Clear the integrators and hold heading ``yaw`` (rad)."""
        self._integral = (0.0, 0.0, 0.0)
        self._hold_xy: tuple[float, float] | None = None
        self._hold_z: float | None = None
        self.yaw_setpoint = yaw
        self.last_velocity_setpoint = (0.0, 0.0, 0.0)

    def velocity_setpoint(self, rc: Vector, yaw: float) -> tuple[tuple[float, float, float], float]:
        """World-frame velocity set-point (m/s) and yaw-rate set-point (rad/s, ENU) for an ``rc`` command."""
        af = self.airframe
        lr, fb, ud, yaw_cmd = _clamp(rc[0], 1.0), _clamp(rc[1], 1.0), _clamp(rc[2], 1.0), _clamp(rc[3], 1.0)
        c, s = math.cos(yaw), math.sin(yaw)
        vx_h, vy_h = fb * af.max_speed_xy, -lr * af.max_speed_xy  # heading frame: x forward, y left
        v = (c * vx_h - s * vy_h, s * vx_h + c * vy_h, ud * af.max_speed_z)
        # Tello convention: positive yaw turns clockwise seen from above, i.e. negative about ENU z.
        return v, -yaw_cmd * af.max_yaw_rate

    def compute(
        self,
        rc: Vector,
        position: Sequence[float],
        rotation: Sequence[float],
        velocity: Sequence[float],
        angular_velocity: Sequence[float],
        dt: float,
    ) -> list[float]:
        """Rotor-speed commands (rad/s, 4 values in rotor order) for one control period.

        Args:
            rc: normalised command ``[lr, fb, ud, yaw]`` in [-1, 1].
            position: world-frame position, m (for position hold with centred sticks).
            rotation: body-to-world rotation matrix, row-major, 9 values (as ``p.getMatrixFromQuaternion``).
            velocity: world-frame velocity, m/s.
            angular_velocity: world-frame angular velocity, rad/s (as ``p.getBaseVelocity``).
            dt: control period, s.

        Written with scalar arithmetic: on 3-vectors, numpy's per-call overhead (``np.cross`` ~ 10 us)
        would cost more than the whole law.
        """
        af, g = self.airframe, self.gains
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = rotation
        yaw = math.atan2(r3, r0)
        v_sp, yaw_rate_sp = self.velocity_setpoint(rc, yaw)
        self.yaw_setpoint = wrap_angle(self.yaw_setpoint + yaw_rate_sp * dt)
        vx, vy, vz = velocity
        v_sp = self._position_hold(rc, position, (vx, vy, vz), v_sp)
        self.last_velocity_setpoint = v_sp

        # 1. Velocity loop -> desired acceleration (world), gravity compensated.
        lim = g.integral_limit
        ex, ey, ez = v_sp[0] - vx, v_sp[1] - vy, v_sp[2] - vz
        ix, iy, iz = self._integral
        ix, iy, iz = _clamp(ix + ex * dt, lim), _clamp(iy + ey * dt, lim), _clamp(iz + ez * dt, lim)
        self._integral = (ix, iy, iz)
        ax = g.kp_vel_xy * ex + g.ki_vel_xy * ix + self._drag_ff * v_sp[0]
        ay = g.kp_vel_xy * ey + g.ki_vel_xy * iy + self._drag_ff * v_sp[1]
        # Keep some vertical acceleration (never command free fall) and limit the tilt this implies.
        az = max(g.kp_vel_z * ez + g.ki_vel_z * iz + self.gravity, 0.3 * self.gravity)
        horiz = math.hypot(ax, ay)
        max_horiz = az * self._tan_max_tilt
        if horiz > max_horiz:
            ax, ay = ax * max_horiz / horiz, ay * max_horiz / horiz
        fx, fy, fz = af.mass * ax, af.mass * ay, af.mass * az

        # 2. Attitude: desired body z along the force, heading from the yaw set-point (Lee et al.).
        n = math.sqrt(fx * fx + fy * fy + fz * fz)
        b3x, b3y, b3z = fx / n, fy / n, fz / n
        c1x, c1y = math.cos(self.yaw_setpoint), math.sin(self.yaw_setpoint)
        b2x, b2y, b2z = -b3z * c1y, b3z * c1x, b3x * c1y - b3y * c1x  # b3 x b1c
        n = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
        b2x, b2y, b2z = b2x / n, b2y / n, b2z / n
        b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
        # R_d = [b1 b2 b3]; M = R_d^T R; e_R = vee(M - M^T) / 2.
        m01 = b1x * r1 + b1y * r4 + b1z * r7
        m02 = b1x * r2 + b1y * r5 + b1z * r8
        m10 = b2x * r0 + b2y * r3 + b2z * r6
        m12 = b2x * r2 + b2y * r5 + b2z * r8
        m20 = b3x * r0 + b3y * r3 + b3z * r6
        m21 = b3x * r1 + b3y * r4 + b3z * r7
        erx, ery, erz = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)
        # Body rates from world rates (R^T w); the desired rate is the yaw rate about world z, in body axes.
        wx, wy, wz = angular_velocity
        px, py, pz = r0 * wx + r3 * wy + r6 * wz, r1 * wx + r4 * wy + r7 * wz, r2 * wx + r5 * wy + r8 * wz
        ewx, ewy, ewz = px - r6 * yaw_rate_sp, py - r7 * yaw_rate_sp, pz - r8 * yaw_rate_sp
        jx, jy, jz = self._J
        ka, da = g.att_omega**2, 2.0 * g.att_zeta * g.att_omega
        ky, dy = g.yaw_omega**2, 2.0 * g.att_zeta * g.yaw_omega
        # Gyroscopic term w x J w keeps fast yaw from coupling into roll and pitch.
        tx = -jx * (ka * erx + da * ewx) + (py * jz * pz - pz * jy * py)
        ty = -jy * (ka * ery + da * ewy) + (pz * jx * px - px * jz * pz)
        tz = -jz * (ky * erz + dy * ewz) + (px * jy * py - py * jx * px)
        thrust = fx * r2 + fy * r5 + fz * r8  # project on the current body z
        return self.mix(thrust, (tx, ty, tz))

    def _position_hold(
        self,
        rc: Vector,
        position: Sequence[float],
        velocity: tuple[float, float, float],
        v_sp: tuple[float, float, float],
    ) -> tuple[float, float, float]:
        """Replace the velocity set-point by position hold on the axes whose sticks are centred."""
        g, af = self.gains, self.airframe
        x, y, z = position
        vx, vy, vz = velocity
        sx, sy, sz = v_sp
        if abs(rc[0]) < HOLD_DEADBAND and abs(rc[1]) < HOLD_DEADBAND:
            if self._hold_xy is None:  # sticks just released: hold where the drone will come to rest
                self._hold_xy = (x + vx / g.kp_vel_xy, y + vy / g.kp_vel_xy)
            sx, sy = g.kp_pos * (self._hold_xy[0] - x), g.kp_pos * (self._hold_xy[1] - y)
            n = math.hypot(sx, sy)
            if n > af.max_speed_xy:
                sx, sy = sx * af.max_speed_xy / n, sy * af.max_speed_xy / n
        else:
            self._hold_xy = None
        if abs(rc[2]) < HOLD_DEADBAND:
            if self._hold_z is None:
                self._hold_z = z + vz / g.kp_vel_z
            sz = min(max(g.kp_pos * (self._hold_z - z), -af.max_speed_z), af.max_speed_z)
        else:
            self._hold_z = None
        return (sx, sy, sz)

    def mix(self, thrust: float, torque: Sequence[float]) -> list[float]:
        """Rotor speeds (rad/s) for collective ``thrust`` (N) and body ``torque`` (N m), within limits."""
        f_max, f_min = self._f_max, self._f_min
        thrust = 4.0 * f_min if thrust < 4.0 * f_min else 4.0 * f_max if thrust > 4.0 * f_max else thrust
        tx, ty, tz = torque
        forces = [a * thrust + b * tx + c * ty + d * tz for a, b, c, d in self._mixer_inv]
        if max(forces) > f_max or min(forces) < f_min:
            # Saturated: drop yaw first, then scale roll/pitch around the collective.
            mean = thrust / 4.0
            dev = [b * tx + c * ty for _, b, c, _ in self._mixer_inv]
            hi, lo = max(dev), min(dev)
            room = min(
                (f_max - mean) / hi if hi > 0 else math.inf, (f_min - mean) / lo if lo < 0 else math.inf
            )
            scale = min(1.0, max(room, 0.0))
            forces = [mean + d * scale for d in dev]
        kf = self.airframe.kf
        return [math.sqrt((f_min if f < f_min else f_max if f > f_max else f) / kf) for f in forces]


def _clamp(x: float, limit: float) -> float:
    """``x`` clipped to [-limit, limit] (cheaper than min(max()) on the hot path)."""
    x = float(x)
    return -limit if x < -limit else (limit if x > limit else x)
