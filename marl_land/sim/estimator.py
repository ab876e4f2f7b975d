"""The firmware's drifting horizontal state estimate: optical-flow positioning, as a Tello has it.

A Tello holds position and tracks velocity commands on its downward vision positioning system, not on
the truth: the firmware drives its *estimate* to the set-point, so the drone itself wanders by the
estimate's error, and the velocity it reports (``vgx, vgy``, the ``"imu"`` observation) is the same
estimate. :class:`FlowDrift` is that error, world frame, horizontal:

* a velocity error ``u``: first-order Gauss-Markov (correlation time ``velocity_time``);
* a position error ``e`` with ``de/dt = u - e / position_time``: the leaky integral of ``u`` (flow
  positioning re-finds the features it tracked, so the error does not grow without bound as pure
  dead reckoning would).

Its stationary spread is ``drift_std`` at ``height_ref`` (for a leaky integrator of a Gauss-Markov input,
``var(e) = sigma_u^2 tau_u tau_e^2 / (tau_u + tau_e)``, which fixes ``sigma_u``), scaled by the height
above ground (flow measures angles; their height scale is the error's), never below ``min_height``'s.
The parameters and their sources are :class:`marl_land.config.PositionEstimateSpec`'s.
"""

from __future__ import annotations

import math

import numpy as np

from marl_land.config import PositionEstimateSpec


def gauss_markov(x: np.ndarray, sigma: float, tau: float, dt: float, rng: np.random.Generator) -> np.ndarray:
    """One step of ``dt`` s of a first-order Gauss-Markov process with stationary standard deviation
    ``sigma`` and correlation time ``tau`` s (exact discretisation)."""
    a = math.exp(-dt / tau)
    return a * x + sigma * math.sqrt(1.0 - a * a) * rng.standard_normal(x.shape)


class FlowDrift:
    """Error of one drone's optical-flow position and velocity estimate (world frame, x and y).

    Args:
        spec: drift parameters.
        rng: the only source of randomness (one stream per drone, from the world's seed).
    """

    def __init__(self, spec: PositionEstimateSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        tu, te = spec.velocity_time, spec.position_time
        # The velocity error's spread that gives the position error its stationary drift_std.
        self.sigma_u = spec.drift_std * math.sqrt((tu + te) / (tu * te * te))
        # The position estimate starts at the truth (the firmware's origin is where it powers on); the
        # velocity error starts in its stationary distribution, as flow estimates on the ground too.
        self.velocity_error = self.sigma_u * rng.standard_normal(2)
        self.position_error = np.zeros(2)
        self._u = self.velocity_error * (spec.min_height / spec.height_ref)

    def step(self, dt: float, height: float) -> None:
        """Advance the error by ``dt`` s at ``height`` m above the ground (scales the spread)."""
        s = self.spec
        scale = max(height, s.min_height) / s.height_ref
        # Exact discretisation of the Gauss-Markov velocity error, then the leaky integral (Euler: dt is
        # the control period, two orders below both time constants).
        self.velocity_error = gauss_markov(self.velocity_error, self.sigma_u, s.velocity_time, dt, self.rng)
        self._u = u = scale * self.velocity_error
        self.position_error = self.position_error + (u - self.position_error / s.position_time) * dt

    @property
    def velocity(self) -> tuple[float, float, float]:
        """Velocity error of the estimate now, world frame, m/s (zero vertical: the height is ToF's)."""
        u = self._u
        return (float(u[0]), float(u[1]), 0.0)

    @property
    def position(self) -> tuple[float, float, float]:
        """Position error of the estimate now, world frame, m (zero vertical)."""
        e = self.position_error
        return (float(e[0]), float(e[1]), 0.0)
