"""Aerodynamic models against hand-computed values and physical properties."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from marl_land.sim import aero


def test_ground_effect_matches_cheeseman_bennett_by_hand():
    # r = 0.0381 m (Tello) at h = 0.05 m: (r / 4h)^2 = (0.0381 / 0.2)^2 = 0.0362903; 1 / (1 - that) = 1.037657
    assert aero.ground_effect_factor(0.05, 0.0381) == pytest.approx(1.037657, rel=1e-5)
    # Level I r = 0.0889 m at h = 0.1 m: (0.0889 / 0.4)^2 = 0.0493951 -> 1.051962
    assert aero.ground_effect_factor(0.1, 0.0889) == pytest.approx(1.051962, rel=1e-5)


def test_ground_effect_is_clipped_at_half_a_radius():
    r = 0.05
    assert aero.ground_effect_factor(0.0, r) == pytest.approx(4.0 / 3.0)
    assert aero.ground_effect_factor(-1.0, r) == aero.ground_effect_factor(r / 2, r)


@given(st.floats(0.01, 0.2), st.floats(0.001, 5.0), st.floats(0.001, 5.0))
def test_ground_effect_raises_thrust_and_fades_with_height(r, h1, h2):
    lo, hi = sorted((h1, h2))
    assert aero.ground_effect_factor(lo, r) >= aero.ground_effect_factor(hi, r) >= 1.0


def test_ground_effect_is_negligible_far_from_the_ground():
    assert aero.ground_effect_factor(3.0, 0.0889) == pytest.approx(1.0, abs=1e-4)


def test_rotor_drag_coefficient_reproduces_forster_crazyflie_value():
    # Crazyflie: kf = 3.16e-10 N/rpm^2, r = 0.0231 m, hover 14468 rpm per rotor. Forster's K_D,xy is
    # 9.1785e-7 N per (rpm * m/s); so the linear coefficient at hover is 9.1785e-7 * 4 * 14468 N/(m/s).
    kf_si = 3.16e-10 * (60 / (2 * math.pi)) ** 2  # N / (rad/s)^2
    w_sum = 4 * 14468 * 2 * math.pi / 60  # rad/s
    expected = 9.1785e-7 * 4 * 14468
    assert aero.rotor_drag_coefficient(kf_si, 0.0231, 7.0, w_sum) == pytest.approx(expected, rel=0.02)


def test_parasitic_drag_by_hand():
    # 0.5 * 1.225 * 0.01 * |v| * v with v = (3, 4, 0): |v| = 5 -> (-0.091875, -0.1225, 0)
    fx, fy, fz = aero.parasitic_drag((3.0, 4.0, 0.0), 0.01, 0.02, 1.225)
    assert (fx, fy, fz) == pytest.approx((-0.091875, -0.1225, 0.0))
    assert aero.parasitic_drag((0.0, 0.0, -2.0), 0.01, 0.02, 1.225)[2] == pytest.approx(0.049)


def test_induced_velocity_momentum_theory():
    # T = 9.81 N over 4 discs of r = 0.0889 m: A = 0.099315 m^2; v_i = sqrt(9.81 / (2 * 1.225 * A)) = 6.350
    area = 4 * math.pi * 0.0889**2
    assert aero.induced_velocity(9.81, area) == pytest.approx(6.3497, rel=1e-4)
    assert aero.induced_velocity(0.0, area) == 0.0


def test_downwash_starts_at_twice_the_induced_velocity():
    area = 4 * math.pi * 0.0889**2
    w0 = aero.downwash_velocity(9.81, area, dz=1e-9, d_xy=0.0)
    assert w0 == pytest.approx(2 * aero.induced_velocity(9.81, area), rel=1e-6)


def test_downwash_conserves_momentum_flux():
    # Integrate rho * w^2 over the plane dz below: must equal the thrust at every depth.
    thrust, area = 9.81, 4 * math.pi * 0.0889**2
    r = np.linspace(0.0, 3.0, 30001)
    for dz in (0.2, 0.5, 2.0):
        w = np.array([aero.downwash_velocity(thrust, area, dz, ri) for ri in r])
        flux = np.trapezoid(aero.AIR_DENSITY * w**2 * 2 * np.pi * r, r)
        assert flux == pytest.approx(thrust, rel=1e-3)


@given(st.floats(0.05, 5.0), st.floats(0.0, 2.0), st.floats(0.0, 2.0))
def test_downwash_decays_with_lateral_offset(dz, a, b):
    lo, hi = sorted((a, b))
    area = 4 * math.pi * 0.0889**2
    assert aero.downwash_velocity(9.81, area, dz, lo) >= aero.downwash_velocity(9.81, area, dz, hi)


def test_no_downwash_above_the_rotor_or_without_thrust():
    area = 4 * math.pi * 0.0889**2
    assert aero.downwash_velocity(9.81, area, dz=-0.1, d_xy=0.0) == 0.0
    assert aero.downwash_velocity(0.0, area, dz=0.5, d_xy=0.0) == 0.0


A_L1, A_TELLO = 4 * math.pi * 0.0889**2, 4 * math.pi * 0.0381**2


def test_downwash_force_centred_by_hand():
    # Level I (9.81 N, A = 0.099315) 0.5 m above a Tello (A = 0.018242): b = sqrt(A/pi) + 0.1 * 0.5 = 0.22780,
    # R^2 = A_tello / pi = 0.0058064; 2 R^2 / b^2 = 0.22379; captured = 1 - exp(-0.22379) = 0.20051;
    # F = 0.5 * 9.81 * 0.20051 = 0.98352 N, more than the Tello's 0.785 N weight.
    assert aero.downwash_force(9.81, A_L1, A_TELLO, 0.5, 0.0) == pytest.approx(0.98352, rel=1e-4)
    # Reverse: the Tello's 0.785 N wake on Level I's much larger discs is nearly all captured.
    f = aero.downwash_force(0.785, A_TELLO, A_L1, 0.5, 0.0)
    assert f == pytest.approx(0.5 * 0.785, rel=0.03)
    assert f < 0.05 * 9.81


@given(
    st.floats(0.1, 20.0), st.floats(1e-3, 1.0), st.floats(1e-3, 1.0), st.floats(0.01, 5.0), st.floats(0, 3)
)
def test_downwash_force_never_exceeds_half_the_upper_thrust(thrust, a_up, a_low, dz, d):
    assert 0.0 <= aero.downwash_force(thrust, a_up, a_low, dz, d) <= 0.5 * thrust


@given(st.floats(0.05, 5.0), st.floats(0.0, 2.0), st.floats(0.0, 2.0))
def test_downwash_force_decays_with_lateral_offset(dz, a, b):
    lo, hi = sorted((a, b))
    near = aero.downwash_force(9.81, A_L1, A_TELLO, dz, lo)
    assert near >= aero.downwash_force(9.81, A_L1, A_TELLO, dz, hi)


def test_no_downwash_force_above_the_rotor():
    assert aero.downwash_force(9.81, A_L1, A_TELLO, -0.2, 0.0) == 0.0


def test_gusts_are_reproducible_and_have_the_requested_spread():
    a = aero.Gusts(1.0, 0.5, np.random.default_rng(3))
    b = aero.Gusts(1.0, 0.5, np.random.default_rng(3))
    xs = np.array([a.step(0.01) for _ in range(20000)])
    ys = np.array([b.step(0.01) for _ in range(20000)])
    np.testing.assert_array_equal(xs, ys)
    assert xs[:, 0].std() == pytest.approx(1.0, rel=0.25)
    assert xs[:, 2].std() == pytest.approx(0.5, rel=0.25)
    # Correlated over its time constant: lag-1 autocorrelation = exp(-dt / tau) = 0.980
    x = xs[:, 0]
    assert np.corrcoef(x[:-1], x[1:])[0, 1] == pytest.approx(math.exp(-0.01 / 0.5), abs=0.01)


def test_zero_gusts_stay_zero():
    g = aero.Gusts(0.0, 1.0, np.random.default_rng(0))
    assert g.step(0.1) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        aero.Gusts(-1.0, 1.0, np.random.default_rng(0))
