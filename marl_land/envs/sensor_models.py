"""Errors of the sensors behind a drone's observation: IMU and attitude estimator, range sensor, barometer.

Each model turns the truth into what the drone's own sensor reports, with the errors a Tello or a QDrone
has (parameters, and the parts they are taken from or the assumptions where none is published, in
:class:`marl_land.config.SensorsSpec`'s models). :class:`~marl_land.envs.sensors.Sensors` applies them; a
drone without a model reads the truth, as the first version did. Every model draws from its own
generator, spawned from the episode's world seed, so an episode stays a function of its seed.

=================  =============================================================================
model              what it does to the observation
=================  =============================================================================
:class:`Imu`       ``"imu"``: white noise on the velocity (whose drift is the firmware's flow
                   estimate, :mod:`marl_land.sim.estimator`); roll and pitch off by a first-order
                   Gauss-Markov error; body rates with a random-walk bias and white noise; yaw
                   integrates the z-rate bias (no magnetometer heading indoors)
:class:`Range`     ``"height"``: a cone of rays; no return beyond the maximum range, over an edge
                   (the footprint is not one plane) or at random; otherwise noisy
:class:`Baro`      ``"baro"``: pressure altitude with white noise and a random-walk reference
=================  =============================================================================

A reading a sensor cannot make (no return) is :data:`~marl_land.sim.world.RANGE_MAX`, as a
``tof_dropout`` fault gives.
"""

from __future__ import annotations

import math

import numpy as np

from marl_land.config import BaroSpec, ImuSpec, RangeSpec
from marl_land.sim.estimator import gauss_markov
from marl_land.sim.world import RANGE_MAX


class Imu:
    """The ``"imu"`` observation's errors: ``[vx, vy, vz, roll, pitch, yaw, p, q, r]`` (body FLU m/s,
    rad, rad/s).

    Args:
        spec: noise and bias parameters.
        rng: this model's random stream.
    """

    def __init__(self, spec: ImuSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.gyro_bias = spec.gyro_bias_std * rng.standard_normal(3)
        self.tilt_error = spec.tilt_error_std * rng.standard_normal(2)
        self.yaw_error = 0.0  # the heading is zeroed at power-on; the bias makes it drift from there

    def apply(self, imu: np.ndarray, dt: float) -> None:
        """Add the errors to the true ``imu`` (in place), ``dt`` s after the previous sample."""
        s, rng = self.spec, self.rng
        if dt > 0.0:
            self.gyro_bias = self.gyro_bias + s.gyro_bias_walk * math.sqrt(dt) * rng.standard_normal(3)
            self.tilt_error = gauss_markov(self.tilt_error, s.tilt_error_std, s.tilt_error_time, dt, rng)
            if s.yaw_drift:
                self.yaw_error += float(self.gyro_bias[2]) * dt
        rate_sigma = s.gyro_noise_density * math.sqrt(1.0 / dt) if dt > 0.0 else 0.0
        imu[0:2] += s.velocity_noise_std * rng.standard_normal(2)
        imu[2] += s.vertical_velocity_noise_std * rng.standard_normal()
        imu[3:5] += self.tilt_error
        imu[5] = math.remainder(float(imu[5]) + self.yaw_error, 2.0 * math.pi)
        imu[6:9] += self.gyro_bias + rate_sigma * rng.standard_normal(3)


class Range:
    """The downward range sensor behind ``"height"``.

    Args:
        spec: range limits, noise and edge rule.
        rng: this model's random stream.
    """

    def __init__(self, spec: RangeSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.half_angle = math.radians(spec.fov_deg) / 2.0

    def read(self, footprint: list[float], bottom: float) -> float:
        """The reading, m from the lowest collider, given the footprint's ray lengths from the centre of
        mass (:meth:`marl_land.sim.world.World.range_footprint`: axis, then +x, -x, +y, -y rim rays) and
        the lowest collider's depth below the centre of mass, m."""
        s = self.spec
        centre = footprint[0]
        if centre >= RANGE_MAX or centre - bottom > s.max_range or self.rng.uniform() < s.dropout_prob:
            return RANGE_MAX
        if self.half_angle > 0.0 and not self._planar(footprint):
            return RANGE_MAX
        distance = max(0.0, centre - bottom)
        sigma = math.hypot(s.noise_std, s.noise_fraction * distance)
        return min(RANGE_MAX, max(s.min_range, distance + sigma * float(self.rng.standard_normal())))

    def _planar(self, footprint: list[float]) -> bool:
        """Whether the footprint is one plane: for rays at +-theta from the axis in one plane through
        it, a plane at axial distance ``d`` gives ``1/d+ + 1/d- = 2 cos(theta) / d`` whatever its tilt."""
        centre = footprint[0]
        expect = 2.0 * math.cos(self.half_angle) / centre
        for a, b in ((footprint[1], footprint[2]), (footprint[3], footprint[4])):
            if a >= RANGE_MAX or b >= RANGE_MAX:
                return False
            if abs((1.0 / a + 1.0 / b) / expect - 1.0) > self.spec.edge_tolerance:
                return False
        return True


class Baro:
    """The barometer behind ``"baro"``: altitude above the take-off point, m.

    Args:
        spec: noise and drift.
        rng: this model's random stream.
    """

    def __init__(self, spec: BaroSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.offset = 0.0  # the reference is zeroed at power-on; room pressure moves it from there

    def read(self, altitude: float, dt: float) -> float:
        """The reading for a true altitude of ``altitude`` m, ``dt`` s after the previous one."""
        s = self.spec
        if dt > 0.0:
            self.offset += s.drift_walk * math.sqrt(dt) * float(self.rng.standard_normal())
        return altitude + self.offset + s.noise_std * float(self.rng.standard_normal())
