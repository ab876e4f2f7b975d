"""Onboard flight controller: ``rc`` velocity command -> attitude -> body rates -> motor speeds.

This is the firmware of each simulated drone, the part that a Tello or a QDrone runs itself; policies
only send it the ``rc`` command. The cascade:

1. **Velocity loop** (PI, world frame): the normalised ``rc`` command ``[lr, fb, ud, yaw]`` in [-1, 1] is
   turned into a velocity set-point in the heading frame (``fb`` along body x projected on the ground,
   ``lr`` to the right, ``ud`` up) scaled by the airframe's limits (1.0 = 100 cm/s and 100 deg/s for the
   Tello SDK's scale). The integrator holds position when the command is zero, as the Tello's downward
   vision system does.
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
from dataclasses import dataclass

import numpy as np

from marl_land.sim import aero
from marl_land.sim.airframe import Airframe


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the cascade, SI units.

    ``kp_vel`` (1/s) and ``ki_vel`` (1/s^2) act on velocity error per axis group (xy, z). The attitude loop
    is set by a natural frequency ``att_omega`` (rad/s) and damping ``att_zeta``; torques are
    ``-J (w^2 e_R + 2 zeta w e_Omega)``, i.e. a second-order response per axis.
    """

    kp_vel_xy: float = 3.0
    ki_vel_xy: float = 2.0
    kp_vel_z: float = 4.0
    ki_vel_z: float = 2.0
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
        self._J = np.asarray(airframe.inertia, dtype=float)
        self._mixer_inv = np.linalg.inv(airframe.mixer_matrix())
        # Feed-forward of the rotor drag the airframe will meet at the set-point speed (1/s), so that the
        # integrator only mops up model error instead of lagging behind every speed change.
        self._drag_ff = (
            aero.rotor_drag_coefficient(
                airframe.kf, airframe.rotor_radius, airframe.rotor_drag_kappa,
                4.0 * airframe.hover_rotor_speed(gravity),
            )
            / airframe.mass
        )
        self.reset(0.0)

    def reset(self, yaw: float) -> None:
        """Clear the integrators and hold heading ``yaw`` (rad)."""
        self._integral = np.zeros(3)
        self.yaw_setpoint = yaw
        self.last_velocity_setpoint = np.zeros(3)

    def velocity_setpoint(self, rc: np.ndarray, yaw: float) -> tuple[np.ndarray, float]:
        """World-frame velocity set-point (m/s) and yaw-rate set-point (rad/s, ENU) for an ``rc`` command."""
        af = self.airframe
        lr, fb, ud, yaw_cmd = (min(1.0, max(-1.0, float(c))) for c in rc)
        c, s = math.cos(yaw), math.sin(yaw)
        vx_h, vy_h = fb * af.max_speed_xy, -lr * af.max_speed_xy  # heading frame: x forward, y left
        v = np.array([c * vx_h - s * vy_h, s * vx_h + c * vy_h, ud * af.max_speed_z])
        # Tello convention: positive yaw turns clockwise seen from above, i.e. negative about ENU z.
        return v, -yaw_cmd * af.max_yaw_rate

    def compute(
        self,
        rc: np.ndarray,
        rotation: np.ndarray,
        velocity: np.ndarray,
        body_rates: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """Rotor-speed commands (rad/s, shape (4,)) for one control period.

        Args:
            rc: normalised command ``[lr, fb, ud, yaw]`` in [-1, 1].
            rotation: body-to-world rotation matrix (3x3).
            velocity: world-frame velocity, m/s.
            body_rates: angular velocity in the body frame, rad/s.
            dt: control period, s.
        """
        af, g = self.airframe, self.gains
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        v_sp, yaw_rate_sp = self.velocity_setpoint(rc, yaw)
        self.last_velocity_setpoint = v_sp
        self.yaw_setpoint = _wrap(self.yaw_setpoint + yaw_rate_sp * dt)

        # 1. Velocity loop -> desired acceleration (world), gravity compensated.
        err = v_sp - velocity
        self._integral = np.clip(self._integral + err * dt, -g.integral_limit, g.integral_limit)
        acc = np.array(
            [
                g.kp_vel_xy * err[0] + g.ki_vel_xy * self._integral[0] + self._drag_ff * v_sp[0],
                g.kp_vel_xy * err[1] + g.ki_vel_xy * self._integral[1] + self._drag_ff * v_sp[1],
                g.kp_vel_z * err[2] + g.ki_vel_z * self._integral[2] + self.gravity,
            ]
        )
        # Keep some vertical acceleration (never command free fall) and limit the tilt this implies.
        acc[2] = max(acc[2], 0.3 * self.gravity)
        horiz = math.hypot(acc[0], acc[1])
        max_horiz = acc[2] * math.tan(af.max_tilt)
        if horiz > max_horiz:
            acc[:2] *= max_horiz / horiz
        force = af.mass * acc

        # 2. Attitude: desired body z along the force, heading from the yaw set-point.
        b3 = force / np.linalg.norm(force)
        b1c = np.array([math.cos(self.yaw_setpoint), math.sin(self.yaw_setpoint), 0.0])
        b2 = np.cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        r_des = np.column_stack((np.cross(b2, b3), b2, b3))
        e_mat = r_des.T @ rotation - rotation.T @ r_des
        e_r = 0.5 * np.array([e_mat[2, 1], e_mat[0, 2], e_mat[1, 0]])
        rate_des = rotation.T @ r_des @ np.array([0.0, 0.0, yaw_rate_sp])
        e_w = body_rates - rate_des
        w2 = np.array([g.att_omega, g.att_omega, g.yaw_omega]) ** 2
        two_zw = 2.0 * g.att_zeta * np.array([g.att_omega, g.att_omega, g.yaw_omega])
        torque = -self._J * (w2 * e_r + two_zw * e_w) + np.cross(body_rates, self._J * body_rates)
        thrust = float(force @ rotation[:, 2])
        return self.mix(thrust, torque)

    def mix(self, thrust: float, torque: np.ndarray) -> np.ndarray:
        """Rotor speeds (rad/s) for collective ``thrust`` (N) and body ``torque`` (N m), within limits."""
        af = self.airframe
        f_max = af.kf * af.max_rotor_speed**2
        f_min = af.kf * af.min_rotor_speed**2
        thrust = min(max(thrust, 4 * f_min), 4 * f_max)
        forces = self._mixer_inv @ np.array([thrust, torque[0], torque[1], torque[2]])
        if forces.max() > f_max or forces.min() < f_min:
            # Saturated: drop yaw first, then scale roll/pitch around the collective.
            forces = self._mixer_inv @ np.array([thrust, torque[0], torque[1], 0.0])
            mean = thrust / 4.0
            dev = forces - mean
            room = min(
                (f_max - mean) / dev.max() if dev.max() > 0 else math.inf,
                (f_min - mean) / dev.min() if dev.min() < 0 else math.inf,
            )
            if room < 1.0:
                forces = mean + dev * max(room, 0.0)
        return np.sqrt(np.clip(forces, f_min, f_max) / af.kf)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
