"""Faults of an episode: drawn from the scenario (``scenario.faults``), then applied where each one acts.

Each fault of :class:`~marl_land.config.ScenarioSpec` ``faults`` is drawn once per episode, after every
other draw of the scenario (so a cell with a fault and a cell without fly the same starts, wind and
seeds): whether it happens (``probability``), its onset and duration, and its kind's magnitudes. The
drawn list is the episode's ``scenario["faults"]`` (in ``infos`` and ``episodes.jsonl``); ``infos[agent]
["faults"]`` names those acting on a drone at each step (ground truth, like the rest of ``infos``).

=================  ===========  ==================================================================
kind               acts in      what the drone observes or does while it lasts
=================  ===========  ==================================================================
camera_blackout    sensors      ``"image"`` all 0; ``"image_stamp"`` advances (the stream goes on)
frozen_frame       sensors      ``"image"`` repeats the frame delivered at the onset, pixel for
                                pixel; ``"image_stamp"`` advances (a decoder showing its last
                                picture: a client cannot tell it from a still scene by the stamps)
imu_bias           sensors      ``"imu"`` body velocity + a horizontal bias (m/s), roll, pitch, yaw
                                each + a bias (rad, random sign): a step, for ``duration``
tof_dropout        sensors      ``"height"`` reads :data:`~marl_land.sim.world.RANGE_MAX` (no return)
command_loss       actuation    its commands are not delivered: the firmware flies on with the last
                                ``rc`` it received (the Tello SDK's ``rc`` sets the sticks until the
                                next one)
gust               the air      every drone: a horizontal wind, "1 - cosine" profile (MIL-F-8785C's
                                discrete gust) of the drawn peak speed over ``duration``
detector_outage    perception   the policy's drone detector returns no boxes
false_positives    perception   the detector returns extra boxes, each fixed in the image (a few
                                pixels of jitter per frame), of a drawn size and confidence
pnp_loss           perception   the policy's tag localisation returns no fix
=================  ===========  ==================================================================

Sensor and actuation faults are applied by the environment (:class:`~marl_land.envs.sensors.Sensors`,
:class:`~marl_land.envs.landing.LandingEnv`), the gust by the world
(:meth:`~marl_land.sim.world.World.add_gust`). Perception runs inside a policy, so its faults are
injected by whoever flies the policy (the runner does):
:class:`~marl_land.perception.faults.PerceptionFaults` wraps a policy's detector output and PnP fix
through the seam the Level II landers have (``perception_faults``); the policy's logic never reads the
schedule.

The environment's ``infos`` keep the truth of a faulty frame as the scene's: ``true_boxes`` are what the
camera would have shown.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from marl_land.config import FaultSpec, WorldSpec

SENSOR_KINDS = frozenset({"camera_blackout", "frozen_frame", "imu_bias", "tof_dropout"})
"""Faults the sensors apply."""
PERCEPTION_KINDS = frozenset({"detector_outage", "false_positives", "pnp_loss"})
"""Faults injected into a policy's perception (not by the environment)."""
WORLD_KINDS = frozenset({"gust"})
"""Faults of the air, for every drone (no ``drone``)."""


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    """A uniform draw from ``[low, high]``, without consuming the generator when the range is a point
    (the scenario draws of :mod:`marl_land.envs.landing` use it too)."""
    lo, hi = bounds
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def draw_faults(
    world: WorldSpec, faults: dict[str, FaultSpec], rng: np.random.Generator
) -> list[dict[str, Any]]:
    """One episode's faults, in the scenario's order: ``{"name", "kind", "drone", "happens", "start",
    "end"}`` (s from the episode's start) plus the kind's drawn values. Every fault takes the same draws
    whether it happens or not, so a probability changes nothing else."""
    drawn = []
    for name, fault in faults.items():
        happens = bool(rng.uniform() < fault.probability)
        start = _uniform(rng, fault.onset)
        end = start + _uniform(rng, fault.duration)
        one: dict[str, Any] = {
            "name": name,
            "kind": fault.kind,
            "drone": None if fault.kind in WORLD_KINDS else (fault.drone or world.names[-1]),
            "happens": happens,
            "start": start,
            "end": end,
        }
        if fault.kind == "false_positives":
            one["boxes"] = fault.boxes
            one["size_px"] = list(fault.size_px)
            one["confidence"] = list(fault.confidence)
            one["seed"] = int(rng.integers(2**31))
        elif fault.kind == "imu_bias":
            speed, heading = _uniform(rng, fault.velocity_bias), float(rng.uniform(-math.pi, math.pi))
            one["velocity_bias"] = [speed * math.cos(heading), speed * math.sin(heading), 0.0]
            one["attitude_bias"] = [
                _uniform(rng, fault.attitude_bias) * (1.0 if rng.uniform() < 0.5 else -1.0) for _ in range(3)
            ]
        elif fault.kind == "gust":
            speed, heading = _uniform(rng, fault.speed), float(rng.uniform(-math.pi, math.pi))
            one["peak"] = [speed * math.cos(heading), speed * math.sin(heading), 0.0]
        drawn.append(one)
    return drawn


def acting(faults: list[dict[str, Any]], t: float, kind: str | None = None) -> list[dict[str, Any]]:
    """The faults of a drawn list that happen and act at time ``t`` (s), optionally of one ``kind``."""
    return [f for f in faults if f["happens"] and f["start"] <= t < f["end"] and kind in (None, f["kind"])]


def of_drone(faults: list[dict[str, Any]], drone: str, kinds: frozenset[str]) -> list[dict[str, Any]]:
    """The drawn faults of ``kinds`` that happen to ``drone``."""
    return [f for f in faults if f["happens"] and f["drone"] == drone and f["kind"] in kinds]
