"""Velocity-step response of each airframe's onboard controller: rise time, overshoot, settling, error.

Each drone takes off alone in the world, hovers at 1 m, then gets a step of the ``rc`` command
(forward ``fb = 0.5``, i.e. 0.5 m/s, and separately up ``ud = 0.5``). The response of the body velocity
along the commanded axis gives:

* ``rise_time_s``: 10 % to 90 % of the set-point;
* ``overshoot_pct``: peak above the set-point, % of it;
* ``settling_time_s``: after the step, when the response enters the +-5 % band for good;
* ``steady_state_error_mps``: mean ``|error|`` over the last second of the step (4-5 s after it).
"""

from __future__ import annotations

import math

import numpy as np

from marl_land.scripted import waypoint_rc, yaw_of
from marl_land.sim.world import World

STEP_DURATION = 5.0
STEP_SIZE = 0.5
STEP_TOLERANCE = 0.05
"""Settling band, a fraction of the set-point."""


def hover_then_step(world: World, name: str, axis: int) -> tuple[np.ndarray, np.ndarray, float]:
    quad = world.drones[name]
    start = np.array(quad.position)
    target = start + [0.0, 0.0, 1.0]
    for _ in range(int(6.0 / world.control_dt)):  # climb and settle
        world.step({name: waypoint_rc(quad.position, yaw_of(quad.quaternion), target, max_rc=0.8)})
    for _ in range(int(2.0 / world.control_dt)):
        world.step({name: np.zeros(4)})
    rc = np.zeros(4)
    rc[1 if axis == 0 else 2] = STEP_SIZE
    t, v = [], []
    t0 = world.time
    for _ in range(int(STEP_DURATION / world.control_dt)):
        world.step({name: rc})
        body_v = quad.rotation_matrix.T @ np.asarray(quad.velocity)
        t.append(world.time - t0)
        v.append(body_v[0] if axis == 0 else quad.velocity[2])
    return np.array(t), np.array(v), STEP_SIZE * quad.airframe.max_speed_xy


def step_metrics(t: np.ndarray, v: np.ndarray, setpoint: float) -> dict[str, float]:
    """Rise time, overshoot, settling time (5 % band) and steady-state error of a step response."""
    frac = v / setpoint
    t10 = t[np.argmax(frac >= 0.1)]
    t90 = t[np.argmax(frac >= 0.9)] if (frac >= 0.9).any() else math.nan
    outside = np.nonzero(np.abs(frac - 1.0) > STEP_TOLERANCE)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] + 1 < len(t):
        settle = float(t[outside[-1] + 1])
    else:
        settle = math.nan  # still outside the band at the end: never settled
    last = t >= t[-1] - 1.0
    return {
        "rise_time_s": round(float(t90 - t10), 3),
        "overshoot_pct": round(float(max(0.0, frac.max() - 1.0) * 100), 2),
        "settling_time_s": round(float(settle), 3),
        "steady_state_error_mps": round(float(np.abs(v[last] - setpoint).mean()), 4),
    }


def run(world_name: str = "paper_lab") -> dict[str, dict[str, dict[str, float]]]:
    """Step metrics per drone and axis: ``{drone: {"forward": {...}, "up": {...}}}``."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for name in ("level_1", "level_2"):
        out[name] = {}
        for axis, label in ((0, "forward"), (2, "up")):
            with World(world_name) as world:
                # Fly alone: park the other drone's controller (it stays landed with zero commands).
                t, v, sp = hover_then_step(world, name, axis)
            out[name][label] = step_metrics(t, v, sp)
    return out
