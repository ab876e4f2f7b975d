"""The Tello twin: an experiment's world paced to wall time, its SDK drone driven over UDP.

:class:`TelloTwin` builds the experiment's environment as the runner does (:mod:`marl_land.runner.episode`),
flies every drone but one with its agent file's policy, and gives the remaining one (the *SDK drone*, by
default the experiment's compared drone: Level II, the Tello) to whoever speaks the Tello SDK to it:

* port 8889 (:data:`COMMAND_PORT`): commands in, replies out from the same port
  (:mod:`marl_land.tello.protocol`, :mod:`marl_land.tello.firmware`);
* the client's port 8890: the state string at 10 Hz (:data:`STATE_HZ`) from the simulated IMU, ToF and
  barometer;
* the client's port 11111, after ``streamon``: the SDK drone's camera (its sensor, rendered at 960x720 with
  the camera's rate, noise and latency) as H.264 (:mod:`marl_land.tello.video`).

Clocks (:mod:`marl_land.tello.clock`): with ``clock="wall"`` (a real Tello's) the world is paced to wall time
and a loaded machine makes it fall behind its client; with ``clock="sim"`` it is paced the same way, but the
client it starts keeps the simulation's time (:meth:`TelloTwin.client_env`), every video frame is sent (the
world waits for the encoder instead of dropping frames) and the state goes out at 10 Hz of simulated time:
a starved machine slows the client with the world. The command log's ``wall`` column is the client's clock.

The client is whoever sent ``command`` last (as on the real drone). Threads: one receives commands (bad
datagrams are answered or dropped right there), one sends the state, one encodes and sends the video; the
simulation runs in the thread that calls :meth:`TelloTwin.run` (PyBullet and the renderer are used from it
only) and sleeps so that simulated time runs ``realtime_factor`` times as fast as wall time.

Everything the run records comes from the environment's ``infos`` (ground truth) and is scored by the
runner's own metrics; the twin adds ``tello/commands.jsonl`` (every command with the drone's true pose when
it arrived and when it was answered) and ``tello/video.csv`` (each video frame's render time and size).
"""

from __future__ import annotations

import contextlib
import json
import math
import queue
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from marl_land.geometry import rpy_to_matrix
from marl_land.runner.experiment import Resolved, Variant
from marl_land.tello.clock import CLOCKS, SharedClock, client_env
from marl_land.tello.firmware import Firmware, Reading
from marl_land.tello.protocol import MAX_DATAGRAM, Command, parse, state_string
from marl_land.tello.video import VIDEO_PORT, Encoder, packets

COMMAND_PORT = 8889
STATE_PORT = 8890
STATE_HZ = 10.0
VIDEO_SIZE = (960, 720)
"""The Tello's 720p video, width x height, pixels."""
TEMPERATURE_C = (60, 63)
"""``templ`` / ``temph``: reported constant (the twin does not model the Tello's heating), deg C."""
SERIAL = "0TQZMARLLAND1"
MAX_LAG_S = 0.25
"""Wall-clock debt the pacing makes up by running faster than ``realtime_factor``, s; beyond it the
simulation falls behind instead (a burst of catch-up would run the drone faster than real time)."""
G = 9.81


@dataclass
class Flight:
    """What a finished session returns: the run's metrics and where its files went."""

    metrics: dict[str, Any]
    run_dir: Path | None
    sim_time: float
    wall_time: float
    state_packets: int
    video_frames: int


def twin_world(resolved: Resolved, drone: str) -> Resolved:
    """``resolved`` with ``drone``'s camera rendered at the Tello's 960x720 (its sensor then is the video)."""
    world = resolved.world
    cam = world.drones[drone].camera.model_copy(update={"render_resolution": VIDEO_SIZE})
    drones = dict(world.drones)
    drones[drone] = world.drones[drone].model_copy(update={"camera": cam})
    return Resolved(
        resolved.spec, world.model_copy(update={"drones": drones}), resolved.variants, resolved.source
    )


class TelloTwin:
    """A session of the twin; see the module docstring.

    Args:
        resolved: the experiment (``runner.experiment.resolve``); its first variant's agents fly the other
            drones.
        drone: the SDK drone's name (default: the experiment's compared drone).
        realtime_factor: simulated seconds per wall-clock second (1.0: real time).
        seed: the episode's seed (default: the experiment's).
        bind: the address to serve on ("" = all of this network namespace's addresses).
        max_time: stop after this much simulated time, s (``None``: until :meth:`stop`).
        video: record the run's overview + camera video (``videos/*.mp4`` of the run directory).
        clock: ``"wall"`` (real time, as a real Tello) or ``"sim"`` (the client follows the simulated
            clock; see the module docstring).
    """

    def __init__(
        self,
        resolved: Resolved,
        drone: str | None = None,
        realtime_factor: float = 1.0,
        seed: int | None = None,
        bind: str = "",
        max_time: float | None = None,
        video: bool = True,
        clock: str = "wall",
    ) -> None:
        if not (math.isfinite(realtime_factor) and realtime_factor > 0):
            raise ValueError(f"--realtime-factor must be a positive number, got {realtime_factor!r}")
        if clock not in CLOCKS:
            raise ValueError(f"--clock must be one of {', '.join(CLOCKS)}, got {clock!r}")
        self.drone = drone or resolved.spec.compared[0]
        if self.drone not in resolved.world.drones:
            raise ValueError(
                f"no drone {self.drone!r} in world {resolved.world.name} ({resolved.world.names})"
            )
        self.base = resolved
        self.resolved = twin_world(resolved, self.drone)
        self.variant: Variant = resolved.variants[0]
        self.realtime_factor = float(realtime_factor)
        self.seed = resolved.spec.seed if seed is None else int(seed)
        self.max_time = max_time
        self.record_video = video
        self.clock_mode = clock
        control_dt = 1.0 / resolved.world.physics.control_hz
        self.clock = SharedClock(self.realtime_factor, control_dt) if clock == "sim" else None
        self._sim_now: float | None = None  # simulated time once the session runs (read by the threads)
        self.firmware = Firmware()
        self._stop = threading.Event()
        self._client: str | None = None
        self._lock = threading.Lock()
        self._state_text: str | None = None
        self._frames: queue.Queue[tuple[int, np.ndarray, float] | None] = queue.Queue(maxsize=6)
        self._commands: queue.Queue[tuple[Command, tuple[str, int], float]] = queue.Queue()
        self.command_log: list[dict[str, Any]] = []
        self.video_log: list[tuple[int, float, float, int]] = []
        """Per video frame sent: index, simulated capture time (s), wall time after render (s), bytes."""
        self.state_packets = 0
        self.dropped_frames = 0
        self.ready = threading.Event()
        self.cmd_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.cmd_sock.bind((bind, COMMAND_PORT))
        self.cmd_sock.settimeout(0.2)
        self.cmd_sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.out_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.out_sock.bind((bind, STATE_PORT))
        self.video_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.video_sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)

    # ----------------------------------------------------------------------------------- network side
    def stop(self) -> None:
        """Ask the session to end (thread-safe); :meth:`run` returns after its current step."""
        self._stop.set()

    def client_env(self, base: dict[str, str] | None = None) -> dict[str, str] | None:
        """The environment for the client command (``clock="sim"``: one that follows the twin's clock;
        None: the caller's own)."""
        return None if self.clock is None else client_env(self.clock.path, base)

    def client_time(self) -> float:
        """Now on the client's clock, epoch seconds (the wall clock, or the twin's simulated one)."""
        return time.time() if self.clock is None else self.clock.now(self._sim_now)

    def _wait_client_time(self, until: float) -> None:
        """Sleep until the client's clock reads ``until`` (or the session stops)."""
        while not self._stop.is_set():
            left = until - self.client_time()
            if left <= 0:
                return
            time.sleep(min(left, 0.005) if self.clock is not None else left)

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                data, sender = self.cmd_sock.recvfrom(MAX_DATAGRAM)
            except TimeoutError:
                continue
            except OSError:
                return
            try:
                parsed = parse(data)
            except Exception:  # noqa: BLE001 - a datagram never stops the twin
                parsed = "error"
            if parsed is None:
                continue
            if isinstance(parsed, str):
                with contextlib.suppress(OSError):
                    self.cmd_sock.sendto(parsed.encode(), sender)
                continue
            if parsed.name == "command":
                self._client = sender[0]
            self._commands.put((parsed, sender, self.client_time()))

    def _send_state(self) -> None:
        period = 1.0 / STATE_HZ
        next_t = self.client_time()
        while not self._stop.is_set():
            next_t += period
            with self._lock:
                text, client = self._state_text, self._client
            if text is not None and client is not None:
                with contextlib.suppress(OSError):
                    self.out_sock.sendto(text.encode(), (client, STATE_PORT))
                    self.state_packets += 1
            self._wait_client_time(next_t)

    def _send_video(self) -> None:
        encoder = Encoder(*VIDEO_SIZE)
        try:
            while True:
                item = self._frames.get()
                if item is None:
                    return
                index, image, rendered = item
                data = encoder.encode(image)
                client = self._client
                if client is None or not data:
                    continue
                for chunk in packets(data):
                    with contextlib.suppress(OSError):
                        self.video_sock.sendto(chunk, (client, VIDEO_PORT))
                self.video_log.append((index, *self._stamps.pop(index, (math.nan,)), rendered, len(data)))
        finally:
            encoder.close()

    # ------------------------------------------------------------------------------------------ flight
    def run(self, run_dir: Path | None = None) -> Flight:
        """Fly the session until :meth:`stop` (or ``max_time``); write ``run_dir`` (if given) and return
        the flight's metrics."""
        from marl_land.envs.landing import LandingEnv
        from marl_land.policies.registry import build_policy
        from marl_land.runner.episode import EpisodeLog, episode_metrics, short, video_frame

        resolved, spec = self.resolved, self.resolved.spec
        world = resolved.world
        names, first, sdk = world.names, world.names[0], self.drone
        control_dt = 1.0 / world.physics.control_hz
        policies = {
            d: build_policy(agent, world, control_dt, d)
            for d, agent in self.variant.agents.items()
            if d != sdk
        }
        env = LandingEnv(
            world=world,
            scenario=spec.scenario,
            reward=spec.env.reward,
            max_cycles=2**31 - 1,
            render_mode="rgb_array" if (self.record_video and run_dir is not None) else None,
            render_cameras=True,
        )
        writer = None
        threads = [
            threading.Thread(target=self._receive, name="tello-commands", daemon=True),
            threading.Thread(target=self._send_state, name="tello-state", daemon=True),
            threading.Thread(target=self._send_video, name="tello-video", daemon=True),
        ]
        self._stamps: dict[int, tuple[float]] = {}
        try:
            for pol in policies.values():
                pol.reset(self.seed)
            obs, infos = env.reset(seed=self.seed)
            sim = env.sim
            assert sim is not None
            quad = sim.drones[sdk]
            yaw0 = self._yaw(quad)
            z0 = quad.position[2]
            last_info = dict(infos)
            log = EpisodeLog(list(names))
            events: list[dict[str, Any]] = []
            activity_s: dict[str, float] = {}
            last_stamp = -1.0
            frame_index = 0
            prev_v = np.asarray(quad.velocity, float)
            accel = np.zeros(3)
            if self.record_video and run_dir is not None:
                import imageio.v2 as imageio

                from marl_land.runner.rundir import video_path

                path = video_path(run_dir, self.variant.name, 0)
                path.parent.mkdir(parents=True, exist_ok=True)
                writer = imageio.get_writer(path, fps=spec.video_fps, macro_block_size=2)
            next_video_t = 0.0
            self._update_state(quad, yaw0, z0, accel, obs[sdk])
            for t in threads:
                t.start()
            self.ready.set()
            wall0 = start = time.perf_counter()  # wall0: the pacing's reference; start: for the figures
            session_start: float | None = None
            while not self._stop.is_set():
                now = sim.time
                if self.max_time is not None and now >= self.max_time - 1e-9:
                    break
                # Commands that arrived, in order, with the true pose at arrival.
                while True:
                    try:
                        cmd, sender, wall = self._commands.get_nowait()
                    except queue.Empty:
                        break
                    self.firmware.submit(cmd, sender)
                    self._log_command(cmd.text, None, now, wall, quad)
                fw = self.firmware
                fw.can_take_off = sdk in env.agents
                rc = fw.step(self._reading(quad, now), self._reads(quad, sim, yaw0, z0))
                if fw.kill_requested:
                    fw.kill_requested = False
                    if quad.mode == "flying":
                        quad.kill()
                        events.append({"time": now, "type": "emergency", "drone": sdk})
                for reply_to, text in fw.replies:
                    # The firmware answers the senders it was given: the UDP addresses submitted above.
                    with contextlib.suppress(OSError):
                        self.cmd_sock.sendto(text.encode(), cast("tuple[str, int]", reply_to))
                    self._log_command(None, text, now, self.client_time(), quad)
                fw.replies.clear()
                if fw.sdk_mode and session_start is None:
                    session_start = time.perf_counter()
                if not fw.sdk_mode:
                    # The world starts with the SDK session (the client's `command`): a flight's timeline
                    # does not depend on how long the twin and its client took to start.
                    time.sleep(0.005)
                    wall0 = time.perf_counter() - sim.time / self.realtime_factor
                    if self.clock is not None:
                        self.clock.publish(None)
                    continue
                if self.clock is not None and self._sim_now is None:
                    self.clock.start_session(sim.time)
                self._sim_now = sim.time
                activity_s[fw.activity] = activity_s.get(fw.activity, 0.0) + control_dt
                # The other drones' policies see their own observations only, as in an episode.
                actions = {a: policies[a].act(obs[a]) for a in env.agents if a != sdk}
                if sdk in env.agents:
                    actions[sdk] = np.asarray(rc, np.float32)
                focus_info = last_info[sdk]
                t_info = float(focus_info["time"])
                if writer is not None and t_info + 1e-9 >= next_video_t:
                    next_video_t += 1.0 / spec.video_fps
                    cam = np.ascontiguousarray(obs[sdk]["image"])
                    overview = env.render()
                    assert overview is not None  # render_mode is rgb_array whenever there is a writer
                    writer.append_data(video_frame(overview, cam))
                log.t.append(t_info)
                for name in names:
                    log.pos[name].append(list(last_info[name]["pose"]["position"]))
                    log.vel[name].append(list(last_info[name]["velocity"]))
                    log.flying[name].append(last_info[name]["mode"] == "flying")
                log.state.append(fw.activity)
                log.f.append(math.nan)
                log.box.append([math.nan] * 4)
                truth = focus_info["true_boxes"].get(first) if sdk != first else None
                log.true_box.append(list(truth) if truth is not None else [math.nan] * 4)
                log.separation.append(focus_info["separation"]["xyz"])
                log.l1_airborne.append(bool(focus_info.get("higher_airborne")))
                log.intrusion.append(sum(bool(last_info[n].get("in_safety_cylinder")) for n in names[1:]))
                if env.agents:
                    obs_new, _, _, _, infos = env.step(actions)
                    if infos:
                        events.extend(next(iter(infos.values()))["events"])
                    last_info.update(infos)
                    obs = {**obs, **obs_new}
                else:  # every episode ended (the SDK drone landed last): the world goes on for the client
                    sim.step({})
                if sdk not in env.agents:
                    obs[sdk] = env.sensors[sdk].observe()
                v = np.asarray(quad.velocity, float)
                accel = (v - prev_v) / control_dt
                prev_v = v
                self._update_state(quad, yaw0, z0, accel, obs[sdk])
                stamp = float(obs[sdk]["image_stamp"][0])
                if stamp != last_stamp:
                    last_stamp = stamp
                    if fw.streaming:
                        self._stamps[frame_index] = (stamp,)
                        if not self._queue_frame((frame_index, obs[sdk]["image"], time.time())):
                            self.dropped_frames += 1
                            self._stamps.pop(frame_index, None)
                        frame_index += 1
                self._sim_now = sim.time
                if self.clock is not None:
                    self.clock.publish(sim.time)
                ahead = wall0 + sim.time / self.realtime_factor - time.perf_counter()
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -MAX_LAG_S:  # too slow (a loaded machine): fall behind, do not race to catch up
                    wall0 -= ahead + MAX_LAG_S
            wall = time.perf_counter() - (session_start or start)
            sim_time = sim.time
            metrics = episode_metrics(
                resolved,
                last_info,
                log,
                events,
                activity_s,
                None,
                {"frames": 0, "hits": 0, "misses": 0, "false_positives": 0},
            )
            key = short(sdk)
            if any(e["type"] == "emergency" for e in events):
                metrics[f"{key}_crashed"] = True
                metrics["success"] = False
            metrics.update(
                {
                    "variant": self.variant.name,
                    "policy": "tello-sdk",
                    "cell": self.variant.cell,
                    "episode": 0,
                    "seed": self.seed,
                    "scenario": env.drawn,
                    "level2_sees_level1_s": None,
                    "sigma_px": None,
                    "detector_backend": None,
                    "sim_time_s": round(sim_time, 4),
                    "wall_time_s": round(wall, 2),
                    "realtime_factor": round(sim_time / wall, 4) if wall > 0 else None,
                    "tello": {
                        "drone": sdk,
                        "state_packets": self.state_packets,
                        "video_frames": len(self.video_log),
                        "dropped_frames": self.dropped_frames,
                        "battery_pct": round(self.firmware.battery, 2),
                        "clock": self.clock_mode,
                    },
                }
            )
            flight = Flight(metrics, run_dir, sim_time, wall, self.state_packets, len(self.video_log))
            if run_dir is not None:
                self._write(run_dir, metrics, log)
            return flight
        finally:
            self._stop.set()
            with contextlib.suppress(queue.Full):
                self._frames.put(None, timeout=1.0)
            for t in threads:
                if t.is_alive():
                    t.join(timeout=2.0)
            for s in (self.cmd_sock, self.out_sock, self.video_sock):
                s.close()
            if self.clock is not None:
                self.clock.close()
            if writer is not None:
                writer.close()
            env.close()

    def _queue_frame(self, item: tuple[int, np.ndarray, float]) -> bool:
        """Hand a frame to the encoder thread; False if it was dropped. On the wall clock a frame that finds
        six waiting is dropped (the link of a starved Tello); on the simulated clock the world waits."""
        if self.clock is None:
            try:
                self._frames.put_nowait(item)
            except queue.Full:
                return False
            return True
        while not self._stop.is_set():
            try:
                self._frames.put(item, timeout=0.1)
            except queue.Full:
                continue
            return True
        return False

    def _log_command(self, text: str | None, reply: str | None, sim_t: float, wall: float, quad: Any) -> None:
        x, y, z = quad.position
        self.command_log.append(
            {
                "time": round(sim_t, 5),
                "wall": round(wall, 4),
                **({"command": text} if text is not None else {"reply": reply}),
                "position": [round(x, 5), round(y, 5), round(z, 5)],
                "yaw": round(self._yaw(quad), 6),
                "mode": quad.mode,
            }
        )

    @staticmethod
    def _yaw(quad: Any) -> float:
        r = quad.rotation
        return math.atan2(r[3], r[0])

    def _reading(self, quad: Any, now: float) -> Reading:
        wz = quad.angular_velocity[2]
        return Reading(now, tuple(quad.position), tuple(quad.velocity), self._yaw(quad), wz, quad.mode)

    def _telemetry(
        self, quad: Any, yaw0: float, z0: float, accel: np.ndarray, reading: dict[str, np.ndarray]
    ) -> dict[str, float]:
        """The state fields (Tello units: deg, dm/s, cm, %, m, s, 0.001 g) from the simulated sensors.

        Attitude, velocity, ToF and barometer are the drone's own observation (``reading``: its
        ``"imu"``, ``"height"`` and ``"baro"``, with the world's sensor errors where it has them,
        :mod:`marl_land.envs.sensor_models`). Attitude: Tello convention (pitch nose up > 0, roll right
        down > 0, yaw clockwise from the power-on heading, deg). Velocities ``vg*``: the heading frame
        (x forward, y right, z down), dm/s. Accelerations ``ag*``: specific force in body FRD, 0.001 g
        (-1000 on ``agz`` at rest), from the true motion.
        """
        imu = np.asarray(reading["imu"], float)
        roll, pitch, yaw = (float(a) for a in imu[3:6])
        # The body velocity (FLU) back to the heading frame through the reported roll and pitch.
        fwd, left, vz = rpy_to_matrix((roll, pitch, 0.0)) @ imu[0:3]
        r = quad.rotation_matrix
        specific = r.T @ (accel + np.array([0.0, 0.0, G]))  # FLU
        frd = (specific[0], -specific[1], -specific[2])
        tof = float(reading["height"][0])
        fw = self.firmware
        return {
            "pitch": -math.degrees(pitch),
            "roll": math.degrees(roll),
            "yaw": -math.degrees((yaw - yaw0 + math.pi) % (2 * math.pi) - math.pi),
            "vgx": fwd * 10.0,
            "vgy": -left * 10.0,
            "vgz": -vz * 10.0,
            "templ": TEMPERATURE_C[0],
            "temph": TEMPERATURE_C[1],
            "tof": tof * 100.0,
            "h": (quad.position[2] - z0) * 100.0,
            "bat": math.ceil(fw.battery) if fw.battery > 0 else 0,
            "baro": float(reading["baro"][0]) + z0,
            "time": fw.flight_time,
            "agx": frd[0] / G * 1000.0,
            "agy": frd[1] / G * 1000.0,
            "agz": frd[2] / G * 1000.0,
        }

    def _update_state(
        self, quad: Any, yaw0: float, z0: float, accel: np.ndarray, reading: dict[str, np.ndarray]
    ) -> None:
        self._telemetry_now = self._telemetry(quad, yaw0, z0, accel, reading)
        text = state_string(self._telemetry_now)
        with self._lock:
            self._state_text = text

    def _reads(self, quad: Any, sim: Any, yaw0: float, z0: float) -> dict[str, str]:
        t = self._telemetry_now
        fw = self.firmware
        return {
            "battery?": str(int(t["bat"])),
            "speed?": str(round(fw.speed * 100)),
            "time?": str(round(fw.flight_time)),
            "height?": str(round(t["h"])),
            "temp?": str(round(sum(TEMPERATURE_C) / 2)),
            "attitude?": f"pitch:{round(t['pitch'])};roll:{round(t['roll'])};yaw:{round(t['yaw'])};",
            "baro?": str(round(t["baro"])),
            "tof?": f"{round(t['tof'] * 10)}mm",
            "wifi?": "90",
            "sdk?": "20",
            "sn?": SERIAL,
        }

    def _write(self, run_dir: Path, metrics: dict[str, Any], log: Any) -> None:
        from marl_land.runner import provenance
        from marl_land.runner.report import write_report
        from marl_land.runner.rundir import (
            PROVENANCE_KEY,
            append_episode,
            read_episodes,
            trajectory_path,
            write_config,
        )

        run_dir.mkdir(parents=True, exist_ok=True)
        here = provenance.collect(self.base.world.renderer)
        write_config(run_dir, {**self.base.to_dict(), PROVENANCE_KEY: here})
        traj = trajectory_path(run_dir, self.variant.name, 0)
        traj.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(traj, **log.arrays())
        append_episode(run_dir, {**metrics, PROVENANCE_KEY: here["digest"]})
        tello = run_dir / "tello"
        tello.mkdir(exist_ok=True)
        with open(tello / "commands.jsonl", "w", encoding="utf-8") as f:
            for row in self.command_log:
                f.write(json.dumps(row) + "\n")
        with open(tello / "video.csv", "w", encoding="utf-8") as f:
            f.write("frame,capture_time_s,render_wall_s,bytes\n")
            for index, stamp, wall, size in self.video_log:
                f.write(f"{index},{stamp:.5f},{wall:.6f},{size}\n")
        write_report(self.base, run_dir, read_episodes(run_dir), provenance=[here])
