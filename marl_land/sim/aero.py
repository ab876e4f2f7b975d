"""Aerodynamic effects beyond rotor thrust and torque, as pure functions.

Every function takes plain floats (SI units) and returns floats, so that it can be unit-tested against
hand-computed values and called from the 240 Hz physics loop without numpy's per-call overhead on
3-vectors. Models, and why these rather than gym-pybullet-drones' Crazyflie fits:

* **Ground effect** -- Cheeseman & Bennett (1955): a rotor at height ``h`` above the ground produces
  ``T_IGE / T_OGE = 1 / (1 - (r / 4h)^2)``. It depends only on the rotor radius ``r``, so it holds for the
  80 g Tello and the 1 kg Level I alike (Shi et al.'s ``C = 11.37`` was fitted on a Crazyflie).
  The model diverges as ``h -> r/4``; it is valid down to ``h ~ r/2``, where it is clipped (+33 %).
* **Rotor drag** -- a rotor translating edgewise tilts its thrust backwards (blade flapping, induced
  drag), a force proportional to the airspeed and to thrust over tip speed: ``D = kappa * sum_i(T_i /
  (w_i r)) * v = kappa * kf / r * sum_i(w_i) * v``. This is Forster's (2015) ``-K_D sum(w) v`` form with
  the coefficient expressed in rotor quantities; ``kappa = 7.0`` reproduces his identified Crazyflie
  ``K_D,xy``, and the ``kf / r`` factor scales it to other rotors.
* **Parasitic drag** of the body: ``0.5 rho Cd A |v| v`` per axis group.
* **Downwash** -- momentum theory instead of a Crazyflie fit (whose Gaussian width goes negative 0.69 m
  below the rotor): an upper drone of thrust ``T`` and total disc area ``A`` accelerates air to
  ``2 v_i`` in the far wake, ``v_i = sqrt(T / (2 rho A))``. Below it the wake is a round turbulent jet with a
  Gaussian profile ``w(r) = w_c exp(-(r/b)^2)`` whose width grows linearly, ``b = R0 + s dz``
  (``R0 = sqrt(A/pi)``, spreading rate ``s``), while its momentum flux ``rho pi b^2 w_c^2 / 2 = T`` is
  conserved. The lower drone feels the jet as a drag force on its own rotor discs: ``Cd / 2`` times the
  momentum flux they intercept (:func:`downwash_force`). Both drones' sizes and the upper one's thrust
  enter, so the ~12x mass difference is honoured: Level I 0.5 m above the Tello pushes it down with about
  1 N (more than its weight), the Tello 0.5 m above Level I with 0.4 N (4 % of Level I's weight).
* **Wind** -- steady vector plus gusts, an Ornstein-Uhlenbeck process per axis (exactly discretised), a
  simple stand-in for the Dryden spectrum's first-order shaping; plus discrete gusts
  (:func:`discrete_gust`), the "1 - cosine" shape of MIL-F-8785C, a scenario's ``gust`` fault.
"""

from __future__ import annotations

import math

import numpy as np

AIR_DENSITY = 1.225
"""Sea-level ISA air density, kg/m^3."""

GROUND_EFFECT_MIN_HEIGHT_RATIO = 0.5
"""Heights below this many rotor radii are clipped: the Cheeseman-Bennett model is not valid lower."""

JET_SPREADING_RATE = 0.1
"""Growth of the downwash jet's Gaussian radius per metre below the rotor (round turbulent jets spread
at about 0.09-0.11; Pope, *Turbulent Flows*, ch. 5)."""

ROTOR_DISC_DRAG_COEFFICIENT = 1.0
"""Drag coefficient of a rotor disc in axial flow (a loaded actuator disc behaves like a porous plate)."""


def ground_effect_factor(height: float, rotor_radius: float) -> float:
    """Thrust multiplier of one rotor at ``height`` (m, rotor plane above the ground), >= 1.

    Cheeseman-Bennett ``1 / (1 - (r / 4h)^2)``, with ``h`` clipped below at
    ``GROUND_EFFECT_MIN_HEIGHT_RATIO * r`` (max factor 4/3).
    """
    h_min = GROUND_EFFECT_MIN_HEIGHT_RATIO * rotor_radius
    h = height if height > h_min else h_min  # a conditional, not max(): this runs 4x per drone per update
    ratio = rotor_radius / (4.0 * h)
    return 1.0 / (1.0 - ratio * ratio)


def rotor_drag_coefficient(kf: float, rotor_radius: float, kappa: float, rotor_speed_sum: float) -> float:
    """Linear rotor-drag coefficient, N per m/s of in-plane airspeed.

    Args:
        kf: thrust coefficient, N s^2 (thrust ``kf w^2``).
        rotor_radius: m.
        kappa: dimensionless drag factor (7.0 reproduces Forster's Crazyflie identification).
        rotor_speed_sum: sum of the rotor speeds, rad/s.
    """
    return kappa * kf / rotor_radius * rotor_speed_sum


def parasitic_drag(
    v_rel: tuple[float, float, float], cd_area_xy: float, cd_area_z: float, rho: float = AIR_DENSITY
) -> tuple[float, float, float]:
    """Body drag force (N, world frame) for the body's velocity relative to the air ``v_rel`` (m/s).

    Horizontal and vertical components use their own ``Cd * A`` (m^2); the body is taken as upright,
    which is within a few percent for the tilts a landing flight uses.
    """
    vx, vy, vz = v_rel
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    kxy = -0.5 * rho * cd_area_xy * speed
    return (kxy * vx, kxy * vy, -0.5 * rho * cd_area_z * speed * vz)


def induced_velocity(thrust: float, disc_area: float, rho: float = AIR_DENSITY) -> float:
    """Hover induced velocity at the rotor disc, m/s: ``sqrt(T / (2 rho A))`` (momentum theory)."""
    if thrust <= 0.0:
        return 0.0
    return math.sqrt(thrust / (2.0 * rho * disc_area))


def jet_radius(disc_area: float, dz: float, spreading_rate: float = JET_SPREADING_RATE) -> float:
    """Gaussian radius (m) of the wake ``dz`` below rotors of area ``disc_area``: ``sqrt(A/pi) + s dz``."""
    return math.sqrt(disc_area / math.pi) + spreading_rate * dz


def downwash_velocity(
    thrust: float,
    disc_area: float,
    dz: float,
    d_xy: float,
    rho: float = AIR_DENSITY,
    spreading_rate: float = JET_SPREADING_RATE,
) -> float:
    """Downward air speed (m/s, >= 0) of an upper drone's wake at a point ``dz`` below and ``d_xy`` aside.

    Args:
        thrust: total thrust of the upper drone, N.
        disc_area: total rotor disc area of the upper drone, m^2.
        dz: vertical distance below the upper drone's rotor plane, m; points above (``dz <= 0``) see none.
        d_xy: horizontal distance from the upper drone's axis, m.
    """
    if dz <= 0.0 or thrust <= 0.0:
        return 0.0
    b = jet_radius(disc_area, dz, spreading_rate)
    # Momentum flux of a Gaussian jet: rho * pi * b^2 * w_c^2 / 2 = T. At dz = 0 this gives w_c = 2 v_i.
    w_centre = math.sqrt(2.0 * thrust / (rho * math.pi * b * b))
    return w_centre * math.exp(-((d_xy / b) ** 2))


def downwash_force(
    thrust: float,
    disc_area: float,
    lower_disc_area: float,
    dz: float,
    d_xy: float,
    spreading_rate: float = JET_SPREADING_RATE,
    cd: float = ROTOR_DISC_DRAG_COEFFICIENT,
) -> float:
    """Downward force (N, >= 0) of an upper drone's wake on a lower drone's rotor discs.

    The force is ``cd / 2`` times the wake momentum flux that the lower discs intercept (a plate in a stream
    feels ``0.5 cd rho A w^2`` for a flux ``rho A w^2``), so it never exceeds the upper drone's thrust however
    large the lower drone. The lower discs are taken as one disc of equal area, radius ``R``; the flux
    profile ``rho w^2`` is Gaussian with ``1/e`` radius ``b / sqrt(2)``. The centred intercept is exact,
    ``T (1 - exp(-2 R^2 / b^2))``; an offset ``d`` multiplies it by ``exp(-2 d^2 / (b^2 + 2 R^2))``, the
    convolution with a Gaussian of the disc's second moment.

    Args:
        thrust: total thrust of the upper drone, N.
        disc_area: total rotor disc area of the upper drone, m^2 (sets the wake's initial radius).
        lower_disc_area: total rotor disc area of the lower drone, m^2.
        dz: vertical distance of the lower rotor plane below the upper one, m.
        d_xy: horizontal distance between the two drones' axes, m.
    """
    if dz <= 0.0 or thrust <= 0.0:
        return 0.0
    b2 = jet_radius(disc_area, dz, spreading_rate) ** 2
    r2 = lower_disc_area / math.pi
    captured = (1.0 - math.exp(-2.0 * r2 / b2)) * math.exp(-2.0 * d_xy * d_xy / (b2 + 2.0 * r2))
    return 0.5 * cd * thrust * captured


class Gusts:
    """Wind gusts: an Ornstein-Uhlenbeck process per world axis, exactly discretised.

    Args:
        std: stationary standard deviation of each horizontal component, m/s (vertical gets half,
            as near the ground vertical turbulence is weaker).
        time_constant: correlation time, s.
        rng: the source of randomness (seeded by the world, so runs are reproducible).
    """

    _BLOCK = 512  # normal deviates drawn per numpy call: one call per step would cost more than the step

    def __init__(self, std: float, time_constant: float, rng: np.random.Generator) -> None:
        if std < 0 or time_constant <= 0:
            raise ValueError("gust std must be >= 0 and time_constant > 0")
        self._sigma = (std, std, 0.5 * std)
        self._tau = time_constant
        self._rng = rng
        self._normals: list[list[float]] = []
        self._next = 0
        self.value: tuple[float, float, float] = (0.0, 0.0, 0.0)
        if std > 0:
            n = self._normal()
            self.value = (self._sigma[0] * n[0], self._sigma[1] * n[1], self._sigma[2] * n[2])

    def _normal(self) -> list[float]:
        if self._next >= len(self._normals):
            self._normals = self._rng.standard_normal((self._BLOCK, 3)).tolist()
            self._next = 0
        self._next += 1
        return self._normals[self._next - 1]

    def step(self, dt: float) -> tuple[float, float, float]:
        """Advance by ``dt`` seconds and return the gust velocity (m/s, world frame)."""
        sx, sy, sz = self._sigma
        if sx == 0.0:
            return self.value
        a = math.exp(-dt / self._tau)
        b = math.sqrt(1.0 - a * a)
        n = self._normal()
        x, y, z = self.value
        self.value = (a * x + b * sx * n[0], a * y + b * sy * n[1], a * z + b * sz * n[2])
        return self.value


def discrete_gust(t: float, start: float, duration: float, peak: float) -> float:
    """The "1 - cosine" discrete gust (MIL-F-8785C, 3.7.5): ``peak / 2 * (1 - cos(2 pi (t - start) /
    duration))`` from ``start`` for ``duration`` s, else 0; peak at the middle, smooth at both ends.
    Velocities in m/s, times in s."""
    if duration <= 0.0 or not start <= t < start + duration:
        return 0.0
    return 0.5 * peak * (1.0 - math.cos(2.0 * math.pi * (t - start) / duration))
