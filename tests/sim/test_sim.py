"""The physics core: airframes, controller, flight, contact events, aerodynamic effects, determinism."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from marl_land.bench.control import STEP_SIZE, STEP_TOLERANCE, hover_then_step, step_metrics
from marl_land.config import load_world
from marl_land.scripted import waypoint_rc, yaw_of
from marl_land.sim.airframe import Airframe
from marl_land.sim.control import VelocityController
from marl_land.sim.world import World

DRONES = ("level_1", "level_2")


def fly_to(world: World, name: str, target, seconds: float) -> None:
    quad = world.drones[name]
    for _ in range(int(seconds / world.control_dt)):
        world.step({name: waypoint_rc(quad.position, yaw_of(quad.quaternion), target, max_rc=0.8)})


def place_hovering(world: World, name: str, position) -> None:
    """Teleport a drone to ``position`` in hover: motors at hover speed, controller holding zero velocity."""
    quad = world.drones[name]
    p.resetBasePositionAndOrientation(quad.body_id, position, (0, 0, 0, 1), physicsClientId=world.client)
    p.resetBaseVelocity(quad.body_id, (0, 0, 0), (0, 0, 0), physicsClientId=world.client)
    quad.read_state()
    quad.mode = "flying"
    quad.controller.reset(0.0)
    w = quad.airframe.hover_rotor_speed(world.spec.physics.gravity)
    quad.rotor_speeds = [w] * 4
    quad.rotor_commands = [w] * 4


# ------------------------------------------------------------------------------------------ airframes
def test_airframes_match_their_documented_derivations():
    tello, l1 = Airframe.from_urdf("tello"), Airframe.from_urdf("level1_quad")
    assert tello.mass == pytest.approx(0.080)
    assert l1.mass / tello.mass == pytest.approx(12.5)  # the ~12x mass difference of the paper's pair
    assert tello.thrust_to_weight() == pytest.approx(2.2, rel=1e-3)
    assert l1.thrust_to_weight() == pytest.approx(2.0, rel=1e-3)
    assert tello.hover_rotor_speed() == pytest.approx(1369.5, rel=1e-3)  # 13080 rpm, as in the URDF comment
    assert l1.hover_rotor_speed() == pytest.approx(889.3, rel=1e-3)
    assert tello.rotor_radius == pytest.approx(3 * 0.0254 / 2)
    assert tello.bottom == pytest.approx(0.0205)  # half the 41 mm height
    assert l1.bottom == pytest.approx(0.14)  # landing-gear feet


def test_mixer_inverts_exactly():
    af = Airframe.from_urdf("tello")
    ctrl = VelocityController(af)
    hover = af.mass * 9.81
    speeds = np.array(ctrl.mix(hover, (1e-4, -2e-4, 1e-5)))
    wrench = af.mixer_matrix() @ (af.kf * speeds**2)
    np.testing.assert_allclose(wrench, [hover, 1e-4, -2e-4, 1e-5], rtol=1e-9, atol=1e-12)


def test_mixer_saturation_keeps_collective_thrust_and_gives_up_yaw_first():
    af = Airframe.from_urdf("tello")
    ctrl = VelocityController(af)
    thrust = 2.0 * af.mass * 9.81
    speeds = np.array(ctrl.mix(thrust, (0.0, 0.0, 0.05)))  # an impossible yaw torque
    assert speeds.max() <= af.max_rotor_speed + 1e-9
    assert (af.kf * speeds**2).sum() == pytest.approx(thrust, rel=1e-9)


# --------------------------------------------------------------------------------------------- flight
@pytest.mark.parametrize("name", DRONES)
def test_hovers_within_2cm_of_set_height_for_10s(name):
    with World() as world:
        start = world.drones[name].position
        fly_to(world, name, (start[0], start[1], 1.0), 6.0)
        zs = []
        for _ in range(int(10.0 / world.control_dt)):
            world.step({name: (0.0, 0.0, 0.0, 0.0)})
            zs.append(world.drones[name].position[2])
        zs = np.array(zs)
        assert np.abs(zs - 1.0).max() < 0.02
        assert world.drones[name].mode == "flying"


@pytest.mark.parametrize("name", DRONES)
@pytest.mark.parametrize("axis", [0, 2], ids=["forward", "up"])
def test_velocity_step_settles_within_documented_tolerance(name, axis):
    with World() as world:
        t, v, sp = hover_then_step(world, name, axis)
    m = step_metrics(t, v, sp)
    assert sp == pytest.approx(STEP_SIZE)
    # Documented in bench/control.py and docs/physics.md: within +-5 % of the set-point within 1.5 s
    # and after.
    assert m["settling_time_s"] < 1.5
    assert m["overshoot_pct"] < 10.0
    assert m["steady_state_error_mps"] < STEP_TOLERANCE * sp


def test_yaw_command_turns_clockwise_like_a_tello():
    with World() as world:
        quad = world.drones["level_2"]
        fly_to(world, "level_2", (0.5, 0.0, 1.0), 4.0)
        yaw0 = yaw_of(quad.quaternion)
        for _ in range(int(1.0 / world.control_dt)):
            world.step({"level_2": (0.0, 0.0, 0.0, 0.5)})  # +yaw = clockwise seen from above
        turned = (yaw_of(quad.quaternion) - yaw0 + math.pi) % (2 * math.pi) - math.pi
        assert -math.radians(55) < turned < -math.radians(35)  # ~50 deg/s for about 1 s


def test_rc_lr_moves_right_and_fb_forward_in_the_heading_frame():
    with World() as world:
        quad = world.drones["level_2"]  # faces +y (the tags); its right is +x
        fly_to(world, "level_2", (0.5, 0.0, 1.0), 4.0)
        x0, y0, _ = quad.position
        for _ in range(int(1.5 / world.control_dt)):
            world.step({"level_2": (0.5, 0.0, 0.0, 0.0)})
        assert quad.position[0] - x0 > 0.4 and abs(quad.position[1] - y0) < 0.05
        x0, y0, _ = quad.position
        for _ in range(int(1.5 / world.control_dt)):
            world.step({"level_2": (0.0, 0.5, 0.0, 0.0)})
        assert quad.position[1] - y0 > 0.4


def test_landed_drone_with_zero_command_stays_down():
    with World() as world:
        for _ in range(int(2.0 / world.control_dt)):
            world.step()
        for quad in world.drones.values():
            assert quad.mode == "landed"
            assert quad.position[2] == pytest.approx(quad.airframe.bottom, abs=2e-3)
            assert max(quad.rotor_speeds) == 0.0
        assert [e for e in world.events if e["type"] == "takeoff"] == []


@pytest.mark.parametrize("name", DRONES)
def test_motors_off_falls_and_comes_to_rest_on_the_ground(name):
    with World() as world:
        quad = world.drones[name]
        start = quad.position
        fly_to(world, name, (start[0], start[1], 1.0), 5.0)
        assert quad.position[2] > 0.9
        quad.kill()
        for _ in range(int(3.0 / world.control_dt)):
            world.step()
        assert quad.position[2] == pytest.approx(quad.airframe.bottom, abs=5e-3)
        assert np.linalg.norm(quad.velocity) < 0.01
        assert max(quad.rotor_speeds) < 1.0
        # A 1 m drop hits at ~4 m/s, beyond both airframes' crash speed.
        crash = [e for e in world.events if e["type"] == "crash" and e["drone"] == name]
        assert crash and crash[0]["reason"] == "impact" and crash[0]["speed"] > 3.5


@pytest.mark.parametrize("name", DRONES)
def test_touch_down_is_physical_and_reports_the_surface(name):
    with World() as world:
        quad = world.drones[name]
        site = (
            world.spec.site("level_1").position if name == "level_1" else world.spec.site("level_2").position
        )
        fly_to(world, name, (site[0], site[1], 0.6), 8.0)
        for _ in range(int(4.0 / world.control_dt)):
            rc = waypoint_rc(quad.position, yaw_of(quad.quaternion), (site[0], site[1], quad.position[2]))
            rc[2] = -0.4
            world.step({name: rc})
            if quad.mode == "landed":
                break
        landed = [e for e in world.events if e["type"] == "landed" and e["drone"] == name]
        assert len(landed) == 1
        assert landed[0]["surface"] == ("pad" if name == "level_1" else "ground")
        assert landed[0]["on_target"]
        surface_z = world.spec.site("level_1").thickness if name == "level_1" else 0.0
        assert quad.position[2] == pytest.approx(surface_z + quad.airframe.bottom, abs=3e-3)


def test_drone_drone_contact_is_an_event():
    with World() as world:
        place_hovering(world, "level_1", (0.0, 1.0, 1.0))
        place_hovering(world, "level_2", (0.6, 1.0, 1.0))
        for _ in range(int(3.0 / world.control_dt)):
            world.step({"level_2": (0.0, -0.8, 0.0, 0.0)})  # placed facing +x: backwards is towards level_1
            if any(e["type"] == "contact" for e in world.events):
                break
        contacts = [e for e in world.events if e["type"] == "contact"]
        assert contacts, "flying one drone into the other must produce a contact event"
        assert len(contacts[0]["position"]) == 3


# ------------------------------------------------------------------------------- aerodynamic effects
def _sink_under(world: World, offset_xy: float) -> tuple[float, float]:
    """Level II 0.5 m below Level I, ``offset_xy`` aside: (downwash force on it, N; max altitude loss, m)."""
    place_hovering(world, "level_1", (0.0, 1.0, 1.5))
    place_hovering(world, "level_2", (offset_xy, 1.0, 1.0))
    force, loss = 0.0, 0.0
    for _ in range(int(1.0 / world.control_dt)):
        world.step()
        force = max(force, world.drones["level_2"].last_downwash)
        loss = max(loss, 1.0 - world.drones["level_2"].position[2])
    return force, loss


def test_downwash_on_level2_below_level1_is_measurable_and_decays_with_lateral_offset():
    results = []
    for offset in (0.0, 0.15, 0.3, 0.6, 1.2):
        with World() as world:
            results.append(_sink_under(world, offset))
    forces = [f for f, _ in results]
    assert forces[0] > 0.3  # a large share of the Tello's 0.785 N weight
    assert all(a > b for a, b in zip(forces, forces[1:], strict=False))  # decays with lateral offset
    assert forces[-1] < 1e-3 * forces[0]
    # and the Tello's controller cannot fully reject it: it is pushed down, more when right below.
    assert results[0][1] > 0.03
    assert results[0][1] > 3 * results[-1][1]


def test_tello_wake_on_level1_is_small_and_nothing_blows_upwards():
    with World() as world:
        place_hovering(world, "level_2", (0.0, 1.0, 1.5))
        place_hovering(world, "level_1", (0.0, 1.0, 1.0))
        world.step()  # the wake uses the upper drone's thrust of the previous force update
        world.step()
        # The 80 g Tello's wake on the 1 kg drone: real, but under 5 % of its weight.
        assert 0.0 < world.drones["level_1"].last_downwash < 0.05 * 9.81
        assert world.drones["level_2"].last_downwash == 0.0


def test_ground_effect_lowers_hover_rotor_speed_near_the_ground():
    speeds = {}
    for height in (0.03, 1.0):
        with World() as world:
            quad = world.drones["level_2"]
            fly_to(world, "level_2", (0.5, 0.0, quad.airframe.bottom + height + 0.02), 5.0)
            vals = []
            for _ in range(int(2.0 / world.control_dt)):
                world.step()
                vals.append(np.mean(quad.rotor_speeds))
            speeds[height] = np.mean(vals)
    assert speeds[0.03] < 0.98 * speeds[1.0]


def _trajectory(seed: int, force_update: str = "control", gusts: float = 0.8) -> np.ndarray:
    spec = load_world("paper_lab")
    physics = spec.physics.model_copy(
        update={
            "force_update": force_update,
            "wind": spec.physics.wind.model_copy(update={"steady": (0.3, 0.0, 0.0), "gust_std": gusts}),
        }
    )
    traj = []
    with World(spec.model_copy(update={"physics": physics}), seed=seed) as world:
        for k in range(int(4.0 / world.control_dt)):
            cmds = {}
            for name, quad in world.drones.items():
                start = world.spec.drones[name].start.position
                target = (start[0], start[1] + (0.5 if k > 150 else 0.0), 1.0)
                cmds[name] = waypoint_rc(quad.position, yaw_of(quad.quaternion), target)
            world.step(cmds)
            traj.append([v for q in world.drones.values() for v in (*q.position, *q.quaternion)])
    return np.array(traj)


def test_same_seed_gives_identical_trajectories_and_another_seed_differs():
    a, b, c = _trajectory(7), _trajectory(7), _trajectory(8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3


def test_force_update_per_control_period_matches_per_physics_step():
    # Holding the exactly averaged wrench through the sub-steps must fly like updating it at 240 Hz.
    coarse, fine = _trajectory(1, "control", gusts=0.0), _trajectory(1, "physics", gusts=0.0)
    pos_idx = [0, 1, 2, 7, 8, 9]
    assert np.abs(coarse[:, pos_idx] - fine[:, pos_idx]).max() < 0.01
