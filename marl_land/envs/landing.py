"""The landing scene of the paper as a PettingZoo environment: N prioritized drones, no communication.

In the paper's lab (``worlds/paper_lab.yaml``) Level I (heavy, high priority) lands on the pad with
AprilTag 6; Level II (light, low priority) lands in its zone beside the pad, which it must not do while
Level I is still coming down. A world file may list more drones (``worlds/three_drones.yaml``: Level I and
two Tellos): the agents are the world's drones, in priority order, and each lower-priority drone must not
land while a higher-priority one flies. No communication: each agent observes only its own sensors
(:mod:`marl_land.envs.sensors`); the ground truth is in ``infos``.

====================  ==========================================================================
Import                ``from marl_land import parallel_env, env``
Agents                the world's drones, highest priority first (paper lab: ``["level_1", "level_2"]``);
                      ``env.unwrapped.priority`` (paper lab: ``{level_1: 1, level_2: 2}``)
Parallel API          yes (``parallel_env``); AEC through ``parallel_to_aec`` (``env``)
Action shape          ``(4,)`` float32 in [-1, 1]: the Tello ``rc`` command ``[lr, fb, ud, yaw]``
                      (1.0 = 100 cm/s right / forward / up, 100 deg/s yaw); out-of-range values clip
Observation           ``Dict``: ``"image"`` each drone's camera at its render size (paper lab: level_1
                      (240, 320, 1) uint8 mono down camera, level_2 (360, 480, 3) uint8 RGB front);
                      ``"image_stamp"`` (1,) capture time s; ``"imu"`` (9,) float32 body velocity
                      m/s, roll/pitch/yaw rad, body rates rad/s; ``"height"`` (1,) float32 m;
                      ``"baro"`` (1,) float32 m above the take-off point. With sensor models
                      (``sensors`` of a drone, or the scenario's ``sensors``) they carry the
                      sensors' errors (:mod:`marl_land.envs.sensor_models`).
                      With ``oracle_bbox=True`` every drone of role ``level_2`` (one landing in a
                      zone) also gets ``"oracle_bbox"`` (PRIVILEGED): ``[x, y, w, h, visible]`` (5,)
                      of the drone above it, or (K, 5), one row per higher-priority drone, highest
                      first, where K > 1.
Step                  one control period (``physics.control_hz``, 48 Hz: 1/48 s)
====================  ==========================================================================

Dynamics: both drones start resting on the ground (motors off). An ``ud`` command above 0.2 starts the
motors and takes off; centred sticks hold position (the firmware's vision positioning); touch-down is
physical: descend until contact, and the firmware cuts the motors (:mod:`marl_land.sim.quadrotor`). A drone
that has flown and rests with its motors off has *landed*. An agent without an action in a step gets zeros
(it hovers, or stays down).

Rewards (weights: :class:`~marl_land.config.RewardSpec`, the ``reward`` argument):

* ``progress`` x the decrease of the 3D distance from the drone to its own landing site (a pad's tag, a
  zone's centre), m, every step (potential-based, so it does not change the optimum);
* ``landed_on_target`` / ``landed_off_target`` once, on landing inside / outside its own site;
* ``crash`` once, on a crash (tilt beyond 90 deg, hard impact) or on leaving the arena;
* ``contact`` to both agents on each new contact between two drones;
* ``intrusion`` per second a drone is inside the *safety cylinder* of an airborne drone of higher priority:
  within ``safety_radius`` horizontally and below that drone's height + ``safety_above`` (its downwash
  column);
* ``time`` per second until the drone is down.

Termination: landed (after having flown higher than 0.1 m), crashed, or out of the arena
(``flight_area`` widened by 2 m, or higher than 6 m).
Truncation: ``max_cycles`` steps. A terminated agent leaves ``env.agents``; its drone stays where it is.

``infos[agent]`` (ground truth for evaluation; never given to policies; ``"privileged": True`` marks it):
``"time"`` s; ``"pose"`` ``{"position": xyz m, "quaternion": xyzw}``; ``"velocity"`` m/s (world);
``"mode"`` firmware mode; ``"camera"`` ``{"K": 3x3 as rendered, "T_world_camera": 4x4, "stamp": s}`` of the
delivered image; ``"landed"``, ``"crashed"``, ``"on_target"``, ``"out_of_bounds"``, ``"contact_with_other"``
(touching any drone now) and ``"touching"`` (their names); ``"separations"`` ``{other: {"xyz", "xy"}}`` m
to each other drone and ``"separation"`` to the nearest; ``"other_airborne"`` (any other drone flying);
``"higher_airborne"`` (the higher-priority drones flying, names); ``"true_boxes"`` ``{other: [x, y, w, h] |
None}``: each other drone's true box in the image this drone observes (centre form, pixels, from the
segmentation mask; ``None``: out of view); ``"events"``: the world events of this step (take-off, landed,
contact, crash; :mod:`marl_land.sim.world`); ``"reward_terms"``; ``"faults"``: the names of the
scenario's faults acting on this drone now (:mod:`marl_land.envs.faults`); for a drone below the
highest priority also ``"in_safety_cylinder"``; for a drone of role ``level_2`` also ``"level_1_bbox"``
(the highest-priority drone's true box, the paper's Level I); and for the lowest-priority drone, at reset
and in the step that ends its episode, the episode's ``"scenario"`` as drawn.

Arguments (all keyword): ``world`` (name, path or :class:`~marl_land.config.WorldSpec`, default
``"paper_lab"``), ``scenario`` (:class:`~marl_land.config.ScenarioSpec` or mapping: start jitter, the
highest-priority drone's take-off delay, wind, gusts, image noise and latency, camera rates, sensor models
(``sensors: world | ideal | documented``), faults: :mod:`marl_land.envs.faults`), ``reward``
(:class:`~marl_land.config.RewardSpec` or mapping), ``max_cycles`` (default 4320: 90 s), ``render_mode``
(``None``, ``"rgb_array"``: an overview frame; ``"human"``: the PyBullet GUI, opened on the first
:meth:`render`), ``render_cameras`` (``False``: black images, for learning from other features; about 30x
faster), ``oracle_bbox`` (add the higher-priority drones' true boxes to the observation of each drone of
role ``level_2``).

Version history: v0 -- first release; v0, roles as data -- the agents are the world file's drones (the
paper lab's are unchanged), infos gain the per-pair keys, the unused ``agents`` argument is gone.
"""

from __future__ import annotations

import copy
import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

if TYPE_CHECKING:
    from pydantic import BaseModel

from marl_land.config import (
    RewardSpec,
    ScenarioSpec,
    WorldSpec,
    load_world,
)
from marl_land.envs.faults import SENSOR_KINDS, acting, of_drone
from marl_land.envs.scenario import apply_scenario, draw_scenario
from marl_land.envs.sensors import Box, Sensors, observation_space
from marl_land.sim.world import World

ARENA_MARGIN = 2.0
"""A drone farther than this outside the world's ``flight_area`` is out of the arena, m."""
ARENA_CEILING = 6.0
"""A drone higher than this is out of the arena, m."""
_ZERO_RC = np.zeros(4)
FLOWN_CLEARANCE = 0.1
"""A drone has flown (and can then land) once its height sensor read more than this while flying, m."""


def _spec(value: object, model: type[BaseModel], what: str) -> Any:
    if value is None:
        return model()
    if isinstance(value, model):
        return value
    if isinstance(value, Mapping):
        from pydantic import ValidationError

        from marl_land.config import format_error

        try:
            return model.model_validate(dict(value))
        except ValidationError as err:
            raise ValueError(format_error(what, err)) from None
    raise ValueError(f"{what}: expected a mapping or {model.__name__}, got {type(value).__name__}")


class LandingEnv(ParallelEnv, EzPickle):
    """The world's drones, each with its landing site, no communication. See the module docstring for the
    spaces, rewards, terminations, ``infos`` and arguments."""

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "name": "marl_land_landing_v0",
        "is_parallelizable": True,
        "render_fps": 30,
    }

    def __init__(
        self,
        world: str | Path | WorldSpec = "paper_lab",
        scenario: ScenarioSpec | Mapping[str, Any] | None = None,
        reward: RewardSpec | Mapping[str, Any] | None = None,
        max_cycles: int = 4320,
        render_mode: str | None = None,
        render_cameras: bool = True,
        oracle_bbox: bool = False,
    ) -> None:
        EzPickle.__init__(self, world, scenario, reward, max_cycles, render_mode, render_cameras, oracle_bbox)
        if render_mode not in (None, "human", "rgb_array"):
            raise ValueError(f"render_mode: expected None, 'human' or 'rgb_array', got {render_mode!r}")
        if not isinstance(max_cycles, int) or isinstance(max_cycles, bool) or max_cycles < 1:
            raise ValueError(f"max_cycles: expected a positive integer, got {max_cycles!r}")
        self.world_spec = world if isinstance(world, WorldSpec) else load_world(world)
        self.scenario = _spec(scenario, ScenarioSpec, "scenario")
        self.reward_spec = _spec(reward, RewardSpec, "reward")
        self.max_cycles = max_cycles
        self.render_mode = render_mode
        self.render_cameras = bool(render_cameras)
        self.oracle_bbox = bool(oracle_bbox)
        names = self.world_spec.names
        self.possible_agents = list(names)
        self.agents: list[str] = []
        self.priority = self.world_spec.priority
        """Drone -> priority (1: highest), from the world file."""
        self._first = names[0]  # the highest priority: the paper's Level I
        # The zone drones below the first watch the drones above them: their oracle rows and level_1_bbox.
        self._watchers = [n for n in names[1:] if self.world_spec.drones[n].role == "level_2"]
        # Spaces do not depend on the episode (cameras and rates only change the content).
        with World(self.world_spec) as probe:
            self.control_dt = probe.control_dt
            self._obs_spaces = {name: observation_space(probe, name) for name in names}
        if self.oracle_bbox:
            for name in self._watchers:
                rows = len(self.world_spec.higher(name))
                self._obs_spaces[name] = spaces.Dict(
                    {
                        **self._obs_spaces[name].spaces,
                        "oracle_bbox": spaces.Box(
                            -np.inf, np.inf, (5,) if rows == 1 else (rows, 5), np.float32
                        ),
                    }
                )
        self._action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self._action_spaces = {name: self._action_space for name in names}
        self.np_random = np.random.default_rng()
        self.sim: World | None = None
        self._viewer: World | None = None

    # ------------------------------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Dict:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_spaces[agent]

    # ------------------------------------------------------------------------------------------- reset
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, Any]]]:
        """Start an episode: draw the scenario, build the world afresh (so an episode depends only on its
        seed), and return the first observations and infos. ``options`` is unused."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.drawn = draw_scenario(self.world_spec, self.scenario, self.np_random)
        if self.sim is not None:
            self.sim.close()
        self.episode_world = apply_scenario(self.world_spec, self.scenario, self.drawn)
        self.sim = World(self.episode_world, seed=self.drawn["world_seed"])
        latency = self.drawn["image_latency"]
        names = self.possible_agents
        faults = self.drawn["faults"]
        self.sensors = {
            name: Sensors(
                self.sim,
                name,
                latency,
                self.render_cameras,
                track=tuple(n for n in names if n != name),
                faults=of_drone(faults, name, SENSOR_KINDS),
            )
            for name in names
        }
        for gust in (f for f in faults if f["happens"] and f["kind"] == "gust"):
            self.sim.add_gust(gust["start"], gust["end"] - gust["start"], gust["peak"])
        self._command_loss = {name: of_drone(faults, name, frozenset({"command_loss"})) for name in names}
        self._delivered: dict[str, np.ndarray] = {}
        self.agents = list(self.possible_agents)
        self._ending_now: set[str] = set()
        self.num_cycles = 0
        self._events_seen = 0
        self._flown = dict.fromkeys(names, False)
        self._distance = {name: self._site_distance(name) for name in names}
        observations = {name: self._observe(name) for name in self.agents}
        infos = {name: self._info(name, [], {}) for name in self.agents}
        return observations, infos

    # -------------------------------------------------------------------------------------------- step
    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Advance one control period with each live agent's action (missing: zeros)."""
        if self.sim is None or not self.agents:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset()")
        sim, rs = self.sim, self.reward_spec
        commands: dict[str, np.ndarray] = {}
        for name in self.agents:
            a = actions.get(name)
            if a is None:
                continue
            a = np.asarray(a, dtype=np.float64).reshape(-1)
            if a.shape != (4,) or not np.isfinite(a).all():
                raise ValueError(f"action of {name}: expected 4 finite numbers, got {actions[name]!r}")
            commands[name] = np.clip(a, -1.0, 1.0)
        if sim.time < self.drawn["level1_takeoff_delay"]:
            commands.pop(self._first, None)  # motors held off: its mission has not started
        for name in self.agents:
            if acting(self._command_loss[name], sim.time):
                # Not delivered: the firmware flies on with the last rc it received (zeros: none yet).
                commands[name] = self._delivered.get(name, _ZERO_RC)
            self._delivered[name] = commands.get(name, _ZERO_RC)
        sim.step(commands)
        self.num_cycles += 1
        events = sim.events[self._events_seen :]
        self._events_seen = len(sim.events)
        contact = any(e["type"] == "contact" for e in events)
        dt = sim.control_dt
        rewards, terminations, truncations, infos, observations = {}, {}, {}, {}, {}
        for name in self.agents:
            quad = sim.drones[name]
            # Landing counts only after a real flight: motors spun up and cut again on the spot is no landing.
            if not self._flown[name] and quad.mode == "flying":
                self._flown[name] = sim.bottom_clearance(name) > FLOWN_CLEARANCE
            terms: dict[str, float] = {}
            distance = self._site_distance(name)
            terms["progress"] = rs.progress * (self._distance[name] - distance)
            self._distance[name] = distance
            landed = self._flown[name] and quad.mode == "landed"
            crashed = quad.mode == "crashed"
            out = self._out_of_bounds(name)
            if landed:
                terms["landed"] = rs.landed_on_target if sim.on_target(name) else rs.landed_off_target
            if crashed or out:
                terms["crash"] = rs.crash
            if contact:
                terms["contact"] = rs.contact
            if self._in_safety_cylinder(name):
                terms["intrusion"] = rs.intrusion * dt
            terms["time"] = rs.time * dt
            rewards[name] = float(sum(terms.values()))
            terminations[name] = bool(landed or crashed or out)
            truncations[name] = self.num_cycles >= self.max_cycles and not terminations[name]
            self._ending_now = {name} if terminations[name] or truncations[name] else set()
            observations[name] = self._observe(name)
            infos[name] = self._info(name, events, terms)
        self.agents = [n for n in self.agents if not (terminations[n] or truncations[n])]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------------------------ observations
    def _observe(self, name: str) -> dict[str, np.ndarray]:
        obs = self.sensors[name].observe()
        if self.oracle_bbox and name in self._watchers:
            boxes = self.sensors[name].frame_boxes
            rows = [
                [*b, 1.0] if b else [0, 0, 0, 0, 0.0]
                for b in (boxes[o] for o in self.episode_world.higher(name))
            ]
            obs["oracle_bbox"] = np.array(rows[0] if len(rows) == 1 else rows, np.float32)
        return obs

    def _site_distance(self, name: str) -> float:
        assert self.sim is not None
        site = self.episode_world.site(name)
        top = site.thickness if site.kind == "pad" else 0.0
        centre = site.position
        x, y, z = self.sim.drones[name].position
        return math.dist(
            (x, y, z - self.sim.drones[name].airframe.bottom), (centre[0], centre[1], centre[2] + top)
        )

    def _out_of_bounds(self, name: str) -> bool:
        assert self.sim is not None
        x, y, z = self.sim.drones[name].position
        area = self.episode_world.flight_area
        if z > ARENA_CEILING:
            return True
        if area is None:
            return False
        x0, x1, y0, y1 = area
        m = ARENA_MARGIN
        return not (x0 - m <= x <= x1 + m and y0 - m <= y <= y1 + m)

    def _in_safety_cylinder(self, name: str) -> bool:
        """Whether ``name`` is inside the safety cylinder of an airborne drone of higher priority."""
        assert self.sim is not None
        x2, y2, z2 = self.sim.drones[name].position
        rs = self.reward_spec
        for upper in self.episode_world.higher(name):
            quad = self.sim.drones[upper]
            if quad.mode != "flying":
                continue
            x1, y1, z1 = quad.position
            if math.hypot(x2 - x1, y2 - y1) < rs.safety_radius and z2 < z1 + rs.safety_above:
                return True
        return False

    def _ending(self, name: str) -> bool:
        """Whether this step ends ``name``'s episode (set by :meth:`step` before the infos are built)."""
        return name in self._ending_now

    def _info(self, name: str, events: list[dict[str, Any]], terms: dict[str, float]) -> dict[str, Any]:
        sim = self.sim
        assert sim is not None
        quad = sim.drones[name]
        cam = sim.cameras[name]
        sensors = self.sensors[name]
        stamp = sensors.frame_stamp
        stamp = sim.time if stamp is None else float(stamp)
        touching = sim.touching(name)
        x, y, z = quad.position
        separations = {}
        for other in self.possible_agents:
            if other != name:
                ox, oy, oz = sim.drones[other].position
                separations[other] = {
                    "xyz": math.dist((x, y, z), (ox, oy, oz)),
                    "xy": math.hypot(x - ox, y - oy),
                }
        boxes = sensors.frame_boxes
        higher = self.episode_world.higher(name)
        info: dict[str, Any] = {
            "privileged": True,
            "time": round(sim.time, 9),
            "pose": {"position": np.array(quad.position), "quaternion": np.array(quad.quaternion)},
            "velocity": np.array(quad.velocity),
            "mode": quad.mode,
            "camera": {
                "K": cam.render_intrinsics.K.copy(),
                # Composed directly: both poses are rigid by construction (the checked path costs ~0.2 ms).
                "T_world_camera": sim.T_world_body(name) @ cam.T_body_camera,
                "stamp": stamp,
            },
            "landed": bool(self._flown[name] and quad.mode == "landed"),
            "crashed": quad.mode == "crashed",
            "on_target": sim.on_target(name),
            "out_of_bounds": self._out_of_bounds(name),
            "contact_with_other": bool(touching),
            "touching": touching,
            "separations": separations,
            "separation": min(separations.values(), key=lambda d: d["xyz"]),
            "other_airborne": any(sim.drones[o].mode == "flying" for o in separations),
            "higher_airborne": [o for o in higher if sim.drones[o].mode == "flying"],
            "true_boxes": {o: None if b is None else list(b) for o, b in boxes.items()},
            "events": [dict(e) for e in events],
            "reward_terms": dict(terms),
            "faults": [
                f["name"] for f in acting(self.drawn["faults"], sim.time) if f["drone"] in (name, None)
            ],
        }
        if higher:
            info["in_safety_cylinder"] = self._in_safety_cylinder(name)
        if name in self._watchers:
            box: Box | None = boxes[self._first]
            info["level_1_bbox"] = None if box is None else list(box)
        if name == self.possible_agents[-1] and (
            not sim.time or name not in self.agents or self._ending(name)
        ):
            info["scenario"] = copy.deepcopy(self.drawn)  # at reset and at the episode's end only
        return info

    # ------------------------------------------------------------------------------------------ render
    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: an overview frame (480x640x3 uint8) of the drones, their sites and the tags.
        ``"human"``: show the scene in the PyBullet GUI (opened on the first call)."""
        if self.render_mode is None:
            import warnings

            warnings.warn("render() called with render_mode=None; pass render_mode='rgb_array'", stacklevel=2)
            return None
        if self.sim is None:
            raise RuntimeError("render() called before reset()")
        if self.render_mode == "rgb_array":
            return self.sim.render_overview()
        self._show()
        return None

    def _show(self) -> None:
        """Mirror the drones' poses into a GUI copy of the scene (never stepped: physics stays headless)."""
        assert self.sim is not None
        if self._viewer is None:
            if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
                raise RuntimeError(
                    "render_mode='human' needs a display (DISPLAY is not set); use 'rgb_array'"
                )
            self._viewer = World(self.episode_world, gui=True)
        for name in self.possible_agents:
            quad, ghost = self.sim.drones[name], self._viewer.drones[name]
            p.resetBasePositionAndOrientation(
                ghost.body_id, quad.position, quad.quaternion, physicsClientId=self._viewer.client
            )

    def close(self) -> None:
        """Disconnect the PyBullet clients (idempotent)."""
        for world in (self.sim, self._viewer):
            if world is not None:
                world.close()
        self.sim = self._viewer = None
        self.agents = []


def parallel_env(**kwargs: Any) -> LandingEnv:
    """The landing scene as a PettingZoo ``ParallelEnv`` (arguments: see the module docstring)."""
    return LandingEnv(**kwargs)


def env(**kwargs: Any) -> Any:
    """The landing scene as a PettingZoo AEC env (``parallel_to_aec`` with the usual wrappers)."""
    aec = parallel_to_aec(LandingEnv(**kwargs))
    aec = wrappers.ClipOutOfBoundsWrapper(aec)
    return wrappers.OrderEnforcingWrapper(aec)


raw_env = LandingEnv
